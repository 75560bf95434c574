"""The walk's rounds and the certificate's matching on threads of one process
(:mod:`controllers.mpqp.threads`): the partition and the certificate of one thread, a limit
that stops the threads, clear errors for a bad ``threads``, and the cycle collector paused
while a solve runs (its passes held the GIL the threads share)."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from controllers.errors import InvalidInputError, SolveLimitError
from controllers.mpqp import certificate as cert_module
from controllers.mpqp import random_mpqp, solve, threads
from controllers.mpqp import solver as solver_module
from controllers.mpqp.expand import Expander
from controllers.mpqp.threads import Pool, default_threads, resolve


@pytest.fixture
def small_chunks(monkeypatch):
    """Chunks of 4 sets, rounds of 8 and more threaded, matching ranges of 16 regions: the
    threaded paths on a problem of a few hundred regions."""
    monkeypatch.setattr(threads, "CHUNK", 4)
    monkeypatch.setattr(solver_module, "MIN_ITEMS", 8)
    monkeypatch.setattr(cert_module, "MATCH_REGIONS", 16)


def test_threads_give_the_partition_and_certificate_of_one_thread(small_chunks, monkeypatch):
    """Seed 12 of the random class (708 regions) on two threads: the same regions in the same
    order (digest, arrays), the same certificate counts; and both threads expanded sets."""
    prob = random_mpqp(12)
    one = solve(prob, progress=False, threads=1)
    names: set[str] = set()
    expand = Expander.expand

    def recording(self, active, retry_at=(), skip=None):
        names.add(threading.current_thread().name)
        return expand(self, active, retry_at, skip)

    monkeypatch.setattr(Expander, "expand", recording)
    two = solve(prob, progress=False, threads=2)
    assert len(one) == len(two) > 600
    assert one.digest == two.digest
    for name in ("A", "b", "offsets", "F", "g", "active", "center"):
        assert np.array_equal(getattr(one, name), getattr(two, name)), name
    assert one.info["certificate"] == two.info["certificate"] and two.info["complete"] is True
    assert one.info["threads"] == 1 and two.info["threads"] == 2
    assert len({n for n in names if n.startswith("mpqp")}) == 2  # both pool threads took chunks


def test_a_time_limit_stops_the_threads(small_chunks):
    """A limit that falls inside a threaded round raises SolveLimitError, and the solve leaves
    no thread of its pool running."""
    before = {t.ident for t in threading.enumerate()}
    with pytest.raises(SolveLimitError, match="time_limit_s"):
        solve(random_mpqp(14), progress=False, threads=2, time_limit_s=0.3)
    left = [t for t in threading.enumerate() if t.ident not in before and t.name.startswith("mpqp")]
    assert left == []


def test_a_pool_gives_results_in_order_and_stops_on_an_error():
    """Results come back in the order submitted; an ``after`` that raises stops the run (the
    calls not begun are not made) and the error reaches the caller."""
    pool = Pool(2)
    seen: list[int] = []
    pool.run(lambda k: k * k, list(range(50)), seen.append)
    assert seen == [k * k for k in range(50)]
    made: list[int] = []

    def call(k):
        made.append(k)
        time.sleep(0.002)
        return k

    def after(k):
        if k == 3:
            raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        pool.run(call, list(range(2000)), after)
    pool.close()
    assert pool.stop.is_set() and 4 <= len(made) < 100  # 2000 calls would take 2 s


@pytest.mark.parametrize("bad", [0, -1, 1.5, "2", True])
def test_a_bad_thread_count_is_refused_with_what_to_pass(bad):
    with pytest.raises(InvalidInputError, match="threads must be a positive int"):
        resolve(bad)


def test_the_default_is_the_cores_available_at_most_four():
    assert resolve(None) == default_threads()
    assert 1 <= default_threads() <= threads.MAX_DEFAULT
    assert resolve(3) == 3


@pytest.mark.parametrize("enabled", [True, False])
def test_the_cycle_collector_is_off_during_a_solve_and_as_before_after(enabled, monkeypatch):
    """The walk runs without Python's cycle collector (its full passes over every region kept
    held the GIL), and the caller's setting comes back after the solve, also when it raises."""
    import gc

    seen: list[bool] = []
    expand = Expander.expand

    def recording(self, active, retry_at=(), skip=None):
        seen.append(gc.isenabled())
        return expand(self, active, retry_at, skip)

    monkeypatch.setattr(Expander, "expand", recording)
    was = gc.isenabled()
    try:
        gc.enable() if enabled else gc.disable()
        sol = solve(random_mpqp(12), progress=False, threads=1)
        assert len(sol) > 600 and seen and not any(seen)
        assert gc.isenabled() is enabled
        with pytest.raises(SolveLimitError):
            solve(random_mpqp(14), progress=False, threads=1, time_limit_s=0.05)
        assert gc.isenabled() is enabled
    finally:
        gc.enable() if was else gc.disable()
