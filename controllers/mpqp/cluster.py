"""The region walk on a Dask cluster, pipelined: the client keeps the walk's state (which
active sets are known), the workers expand active sets and keep the regions they build.

Whenever a task comes back its results are merged and the active sets found so far go out at
once, so that the workers never wait for the slowest task of a round.  What a task returns is
what the walk needs: whether each set built a region, the neighbours' active sets and the
guess points (:mod:`controllers.mpqp.transport`).  The regions stay in the worker's process,
under the solve's own token, and travel once when the walk ends (:meth:`Cluster.gather`); a
region whose worker was lost meanwhile is built again on the client (a region is a pure
function of its active set).
"""

from __future__ import annotations

import logging
import uuid

import numpy as np

from controllers.mpqp import partition, transport
from controllers.mpqp.expand import Expander, Expansion
from controllers.mpqp.region import build_region

MIN_CHUNK, MAX_CHUNK = 256, 2048  #: active sets per task

#: Dask settings of the solver's own LocalCluster, whose scheduler shares the client's process and
#: whose workers share the machine:
#: - no statistical profiler (it samples the task thread every 10 ms under the GIL);
#: - no work stealing (tasks have no data to move: the scheduler places each on the least busy
#:   worker);
#: - the event-loop tick and the memory monitor at 1 s instead of 20 ms and 100 ms;
#: - the workers' environment without MALLOC_TRIM_THRESHOLD_=65536: an expansion allocates and
#:   frees small arrays by the thousand, and a heap trimmed back at every 64 KiB cost the
#:   workers 8-10 % of their CPU on the Ts 0.05 N 5 law (single-threaded BLAS stays).
QUIET = {"distributed.worker.profile.enabled": False, "distributed.scheduler.work-stealing": False,
         "distributed.admin.tick.interval": "1s", "distributed.worker.memory.monitor-interval": "1s",
         "distributed.nanny.pre-spawn-environ": {"OMP_NUM_THREADS": 1, "MKL_NUM_THREADS": 1,
                                                 "OPENBLAS_NUM_THREADS": 1}}

#: on a worker: solve token -> the packed regions its tasks built (taken by :func:`_take`)
_STORE: dict[str, list[bytes]] = {}


#: on a worker: solve token -> (the active sets it was given to expand, those that built a region)
_SEEN: dict[str, tuple[set, set]] = {}


def _expand_task(expander: Expander, token: str, items: bytes) -> bytes:
    """A chunk's expansions on a worker: its regions into the store, the rest back."""
    p, dtype = expander.prob.p, transport.member_dtype(expander.prob.q)
    items = transport.unpack_items(items)
    results = [expander.expand(active, points) for active, points in items]
    regions = [res.region for res in results if res.region is not None]
    if regions:
        _STORE.setdefault(token, []).append(transport.pack_regions(regions, p, dtype))
    asked, built = _SEEN.setdefault(token, (set(), set()))
    asked.update(active for active, _ in items)
    built.update(region.active for region in regions)
    return transport.pack([_unseen(res, asked, built) for res in results], p, dtype)


def _unseen(res: Expansion, asked: set, built: set) -> Expansion:
    """``res`` (changed in place) without what the walk would do nothing with, as far as this
    worker knows: a solved active set that was expanded already (or is being expanded), a guess
    whose set built a region.  (A guess of a set that built none stays: its point is a retry.)
    On the Ts 0.05 N 5 law, 2 workers: a quarter of the guesses and a third of the solved sets."""
    keep = [i for i, g in enumerate(res.guesses) if g not in built]
    if len(keep) < len(res.guesses):
        res.guesses, res.guess_points = [res.guesses[i] for i in keep], res.guess_points[keep]
    res.exact = [e for e in res.exact if e not in asked]
    return res


def _take(token: str) -> list[bytes]:
    """The regions this worker built for the solve ``token`` (the store and the worker's record
    of the solve let them go)."""
    _SEEN.pop(token, None)
    return _STORE.pop(token, [])


class Cluster:
    """A solve's use of a Dask cluster: its own ``LocalCluster`` of ``workers`` processes, or the
    one behind ``client``."""

    def __init__(self, expander: Expander, workers: int | None, client) -> None:
        self.expander, self.client, self._own = expander, client, None
        if client is None:
            import dask
            from dask.distributed import Client, LocalCluster

            with dask.config.set(QUIET):
                self._own = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                         dashboard_address=None, silence_logs=logging.ERROR)
            self.client = Client(self._own, direct_to_workers=True)
        self.n_workers = max(1, len(self.client.scheduler_info()["workers"]))
        self.token = uuid.uuid4().hex
        # a key of its own (hash=False): the same problem solved again on this client must not
        # share the key of the last solve's copy, which Dask drops when that solve lets it go
        self.remote = self.client.scatter(expander, broadcast=True, hash=False)

    def pipeline(self, walk, check) -> None:
        """Walk until nothing is left to expand (``walk``: a :class:`controllers.mpqp.solver._Walk`;
        ``check(k)`` raises when k more regions break a limit)."""
        from dask.distributed import as_completed

        prob = self.expander.prob
        dtype = transport.member_dtype(prob.q)
        done = as_completed()
        sent: dict = {}

        def submit() -> None:
            items = walk.take_round()
            size = int(np.clip(len(items) // (2 * self.n_workers) + 1, MIN_CHUNK, MAX_CHUNK))
            for a in range(0, len(items), size):
                part = items[a:a + size]
                future = self.client.submit(_expand_task, self.remote, self.token,
                                            transport.pack_items(part, prob.p, dtype), pure=False)
                sent[future.key] = part
                done.add(future)

        submit()
        for future in done:
            part = sent.pop(future.key)
            walk.merge_parts(part, *transport.unpack(self.client.gather(future, direct=True)))
            check(0)
            if walk.next and (len(sent) < 2 * self.n_workers or len(walk.next) >= MAX_CHUNK):
                submit()

    def gather(self, walk) -> None:
        """Bring the regions the workers built since the last call into ``walk.batches`` (flat
        arrays); build again on the client any that a lost worker took with it."""
        prob = self.expander.prob
        workers = list(self.client.scheduler_info()["workers"])
        futures = [self.client.submit(_take, self.token, workers=[w], allow_other_workers=False, pure=False)
                   for w in workers]
        for blobs in self.client.gather(futures, direct=True):
            walk.batches.extend(partition.from_packed(transport.unpack_regions(blob), prob.n, prob.p)
                                for blob in blobs)
        found = len(walk.regions) + sum(len(batch["radius"]) for batch in walk.batches)
        if found < walk.count:  # a worker was lost with its regions
            have = {reg.active for reg in walk.regions}
            for batch in walk.batches:
                have.update(partition.active_sets(batch))
            for active, state in walk.known.items():
                if state >= 0 and active not in have:
                    walk.regions.append(build_region(prob, active, self.expander.dirs))

    def close(self) -> None:
        if self._own is not None:
            self.client.close()
            self._own.close()
        else:  # a cluster that goes on: let go of what this solve left on its workers
            self.client.run(_take, self.token)
