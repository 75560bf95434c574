"""What the walk on a Dask cluster moves between the client and its workers, as a few flat arrays.

Pickling expansions as objects costs the client about 10 us per small array and the
Dask comm thread a copy of every byte, on the client that the workers wait for.  So:

- :func:`pack_items` / :func:`unpack_items`: the active sets a task expands, with the guess
  points that ride along, client to worker;
- :func:`pack` / :func:`unpack`: what the walk needs back of a task's expansions (whether
  each built a region, the guessed and solved active sets, the guess points, the stalled
  points, the summed counts), worker to client;
- :func:`pack_regions` / :func:`unpack_regions`: the regions themselves (rows, law, centre,
  radius), which stay on the worker that built them until the walk ends and then travel
  once (about 60 % of the bytes of a walk; the walk itself never looks at them).

Active sets travel as the smallest unsigned type that holds every constraint index (one
byte per member below 256 constraints).  Multipliers, row kinds and facet points stay on
the worker: only the expansion itself needed them.
"""

from __future__ import annotations

import pickle

import numpy as np

from controllers.mpqp.expand import Expansion, flatten
from controllers.mpqp.region import CriticalRegion

_NONE = np.zeros(0)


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


def pack_items(items, p: int, dtype) -> bytes:
    """A task's (active set, retry points) items as one pickle of flat arrays."""
    counts = np.fromiter((len(points) for _, points in items), dtype=np.int32, count=len(items))
    points = [pt for _, pts in items for pt in pts]
    arrays = {"counts": counts, "points": np.array(points, dtype=float).reshape(len(points), p)}
    arrays["sets"], arrays["offsets"] = _sets([active for active, _ in items], dtype)
    return pickle.dumps(arrays, protocol=4)


def unpack_items(blob: bytes) -> list[tuple[tuple[int, ...], list[np.ndarray]]]:
    arrays = pickle.loads(blob)
    ends = np.cumsum(arrays["counts"]).tolist()
    points = arrays["points"]
    starts = [0] + ends[:-1]
    return [(active, [points[i] for i in range(a, b)])
            for active, a, b in zip(_unsets(arrays["sets"], arrays["offsets"]), starts, ends)]


def pack(results: list[Expansion], p: int, dtype) -> bytes:
    """What the walk merges of ``results``, as one pickle of flat arrays (no regions)."""
    guesses, guess_points, exact, stalled, stats = flatten(results, p)
    arrays = {
        "built": np.array([r.region is not None for r in results], dtype=bool),
        "guess_points": guess_points,
        "stalled": np.array(stalled).reshape(len(stalled), p),
    }
    arrays["guess_sets"], arrays["guess_offsets"] = _sets(guesses, dtype)
    arrays["exact_sets"], arrays["exact_offsets"] = _sets(exact, dtype)
    return pickle.dumps((arrays, stats), protocol=4)


def unpack(blob: bytes):
    """(built, guesses, guess_points, exact, stalled, stats) of :func:`pack`'s expansions, as
    :meth:`controllers.mpqp.solver._Walk.merge_parts` takes them: whether each built a region,
    every guess with its point, every QP's active set, the stalled points, the summed counts."""
    arrays, stats = pickle.loads(blob)
    return (arrays["built"].tolist(), _unsets(arrays["guess_sets"], arrays["guess_offsets"]),
            arrays["guess_points"], _unsets(arrays["exact_sets"], arrays["exact_offsets"]),
            list(arrays["stalled"]), stats)


def pack_regions(regions: list[CriticalRegion], p: int, dtype) -> bytes:
    """``regions`` (rows, law, centre, radius, active set) as one pickle of flat arrays."""
    arrays = {
        "rows": np.fromiter((reg.A.shape[0] for reg in regions), dtype=np.int32, count=len(regions)),
        "A": np.vstack([reg.A for reg in regions]) if regions else np.zeros((0, p)),
        "b": np.concatenate([reg.b for reg in regions]) if regions else _NONE,
        "F": np.array([reg.F for reg in regions]) if regions else _NONE,
        "g": np.array([reg.g for reg in regions]) if regions else _NONE,
        "center": np.array([reg.center for reg in regions]).reshape(len(regions), p),
        "radius": np.array([reg.radius for reg in regions], dtype=float),
    }
    arrays["sets"], arrays["offsets"] = _sets([reg.active for reg in regions], dtype)
    return pickle.dumps(arrays, protocol=4)


def unpack_regions(blob: bytes) -> dict[str, np.ndarray]:
    """:func:`pack_regions`' arrays (for :func:`controllers.mpqp.partition.from_packed`)."""
    return pickle.loads(blob)
