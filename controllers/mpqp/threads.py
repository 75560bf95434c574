"""The walk's rounds and the certificate's matching on threads of this process.

Most of an expansion is one compiled call (:func:`controllers.mpqp.expand_kernel.expand`)
that releases the GIL, so threads expand the active sets of a round side by side while the
Python around each call (the region's object, the guesses' tuples) takes turns. The round is
cut into chunks of ``CHUNK`` sets, handed out in order; the results come back in the round's
order, and an expansion depends on its active set alone, so the partition is that of one
thread, region for region. Each thread has its own :class:`Expander` copy, because the QP
oracle's workspaces (proxsuite, DAQP) are not shared between threads. The certificate's
matching (:func:`controllers.mpqp.certificate_kernel.match_regions`, GIL released too) runs its
ranges of regions on the same threads: each range writes the rows of its own regions only.

Random problems of the field's class, two cores, one thread against two, interleaved (two runs
each, 2026-12-25): seed 63 17.4-20.3 s against 12.7-12.8 s, seed 9 9.5-9.8 s against 7.3-8.7 s,
seed 42 9.3-9.4 s against 7.0-8.1 s, the same partitions. Scale-out over processes and machines
is the Dask cluster's (:mod:`controllers.mpqp.cluster`), which these threads do not replace.
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import Future, ThreadPoolExecutor

from controllers.errors import InvalidInputError
from controllers.mpqp.expand import Expander, Expansion

CHUNK = 128  #: active sets a thread expands before it takes the next chunk of the round
MIN_ITEMS = 2 * CHUNK  #: a round of fewer sets is expanded on the calling thread
MAX_DEFAULT = 4  #: threads at most when the caller does not say (the Python part is serial)


def default_threads() -> int:
    """The threads a solve uses when not told: the cores this process may run on, at most
    ``MAX_DEFAULT``."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        cores = os.cpu_count() or 1
    return max(1, min(cores, MAX_DEFAULT))


def resolve(threads: int | None) -> int:
    """``threads`` checked (a positive int), or the default where None."""
    if threads is None:
        return default_threads()
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise InvalidInputError(f"threads must be a positive int (or None for the cores available, "
                                 f"at most {MAX_DEFAULT}); got {threads!r}")
    return threads


class Pool:
    """Threads of this process that run calls in order of submission (``run``); a call that
    raises, or an ``after`` that raises (a limit), stops the rest."""

    def __init__(self, threads: int) -> None:
        self.threads = threads
        self._executor: ThreadPoolExecutor | None = None
        self.stop = threading.Event()  #: set when a run is stopped: long calls may look at it

    def run(self, fn, items, after) -> None:
        """``fn(item)`` for each of ``items`` on the threads; ``after(result)`` on this thread
        for each result, in the items' order."""
        if self._executor is None:
            self._executor = ThreadPoolExecutor(self.threads, thread_name_prefix="mpqp")
        self.stop.clear()
        futures: list[Future] = [self._executor.submit(fn, item) for item in items]
        done = 0
        try:
            for future in futures:
                after(future.result())
                done += 1
        finally:
            if done < len(futures):  # stopped: the threads leave what they have not begun
                self.stop.set()
                for future in futures:
                    future.cancel()

    def close(self) -> None:
        if self._executor is not None:
            self.stop.set()
            self._executor.shutdown(wait=True, cancel_futures=True)
            self._executor = None


class ThreadedRounds:
    """Expands a round's active sets on the threads of ``pool`` (``expand``), in the round's order."""

    def __init__(self, expander: Expander, pool: Pool) -> None:
        self.expander, self.pool = expander, pool
        self._local = threading.local()

    def _mine(self) -> Expander:
        """This thread's expander (its own QP oracle)."""
        mine = getattr(self._local, "expander", None)
        if mine is None:
            mine = self._local.expander = self.expander.fork()
        return mine

    def _chunk(self, items, skip) -> list[Expansion]:
        exp, stop = self._mine(), self.pool.stop
        out = []
        for active, points in items:
            if stop.is_set():  # the caller stopped the round (a limit): leave the rest
                break
            out.append(exp.expand(active, points, skip))
        return out

    def expand(self, items, check, skip: set[int] | None = None) -> list[Expansion]:
        """The expansions of ``items`` ((active set, retry points) each), in order; ``check(k)``
        is called after each chunk with the regions built so far and may raise (a limit), which
        stops the threads after the set each is expanding. ``skip``: see :meth:`Expander.expand`
        (each thread adds the keys of the sets it builds; a set's add and lookup are atomic
        under the GIL)."""
        out: list[Expansion] = []
        built = 0

        def after(part: list[Expansion]) -> None:
            nonlocal built
            out.extend(part)
            built += sum(res.region is not None for res in part)
            check(built)

        chunks = [items[i:i + CHUNK] for i in range(0, len(items), CHUNK)]
        self.pool.run(lambda part: self._chunk(part, skip), chunks, after)
        return out
