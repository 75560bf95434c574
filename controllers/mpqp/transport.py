"""What the walk on a Dask cluster moves between the client and its workers, as a few flat arrays.

Pickling expansions as objects costs the client about 10 us per small array and the
Dask comm thread a copy of every byte, on the client that the workers wait for.  So:

- :func:`pack_task` / :func:`unpack_task`: the active sets a task expands and the news of the
  walk that its worker has not had yet, client to worker;
- :func:`pack` / :func:`unpack`: what the walk needs back of a task (whether each set built a
  region, the active sets found that the worker did not know of, the stalled points, the summed
  counts), worker to client;
- the regions themselves are not packed here: they stay on the worker that built them, as the
  flat arrays of :mod:`controllers.mpqp.partition`, until the walk ends, and then travel once
  (most of the bytes of a walk; the walk itself never looks at them).

Active sets travel as the smallest unsigned type that holds every constraint index (one
byte per member below 256 constraints).  Multipliers, row kinds and the points across
facets stay on the worker: only the expansion itself, or a retry there, needs them.
"""

from __future__ import annotations

import pickle

import numpy as np


def member_dtype(q: int) -> type:
    """The smallest unsigned integer type that holds the indices of ``q`` constraints."""
    return np.uint8 if q <= 1 << 8 else np.uint16 if q <= 1 << 16 else np.uint32


def _sets(sets: list[tuple[int, ...]], dtype) -> tuple[np.ndarray, np.ndarray]:
    """Active sets as (flat members, offsets)."""
    sizes = np.fromiter((len(s) for s in sets), dtype=np.int64, count=len(sets))
    flat = np.fromiter((a for s in sets for a in s), dtype=dtype, count=int(sizes.sum()))
    return flat, np.concatenate([[0], np.cumsum(sizes)]).astype(np.int32)


def _unsets(flat: np.ndarray, offsets: np.ndarray) -> list[tuple[int, ...]]:
    members = flat.tolist()
    bounds = offsets.tolist()
    return [tuple(members[a:b]) for a, b in zip(bounds[:-1], bounds[1:])]


def pack_task(items: list[tuple[int, ...]], news: list[tuple[tuple[int, ...], int]], dtype) -> bytes:
    """A task's active sets to expand and the walk's news for its worker (active sets with their
    state: asked, built a region, built none), as one pickle of flat arrays."""
    arrays = {"news_states": np.fromiter((state for _, state in news), dtype=np.int8, count=len(news))}
    arrays["sets"], arrays["offsets"] = _sets(items, dtype)
    arrays["news_sets"], arrays["news_offsets"] = _sets([active for active, _ in news], dtype)
    return pickle.dumps(arrays, protocol=4)


def unpack_task(blob: bytes) -> tuple[list[tuple[int, ...]], list[tuple[tuple[int, ...], int]]]:
    """(items, news) of :func:`pack_task`."""
    arrays = pickle.loads(blob)
    news = list(zip(_unsets(arrays["news_sets"], arrays["news_offsets"]), arrays["news_states"].tolist()))
    return _unsets(arrays["sets"], arrays["offsets"]), news


def pack(built: list[bool], found: list[tuple[int, ...]], stalled: list[np.ndarray], stats: dict,
         process: str, p: int, dtype) -> bytes:
    """What the walk merges of a task: whether each active set built a region, the active sets
    found that its worker did not know of, the stalled points, the summed counts and the worker
    process's name, as one pickle of flat arrays (no regions)."""
    arrays = {"built": np.array(built, dtype=bool), "stalled": np.array(stalled).reshape(len(stalled), p)}
    arrays["found_sets"], arrays["found_offsets"] = _sets(found, dtype)
    return pickle.dumps((arrays, stats, process), protocol=4)


def unpack(blob: bytes):
    """(built, found, stalled, stats, process) of :func:`pack`."""
    arrays, stats, process = pickle.loads(blob)
    return (arrays["built"].tolist(), _unsets(arrays["found_sets"], arrays["found_offsets"]),
            list(arrays["stalled"]), stats, process)
