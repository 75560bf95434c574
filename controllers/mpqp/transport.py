"""A chunk of expansions as a few flat arrays, for the trip from a Dask worker to the client.

Pickling the expansions as objects costs the client about 10 us per small array (a region
has five, a list of guesses more): seconds per hundred thousand regions, on the client that
the workers wait for.  :func:`pack` stacks what the client needs (each region's rows, law,
centre and radius; the guessed and solved active sets; the guess points; the stalled
points; the summed counts) into a handful of arrays; :func:`unpack` gives them back in the
form the walk merges, regions as views of the arrays.  Multipliers, row kinds and facet
points stay on the worker: only the expansion itself needed them.
"""

from __future__ import annotations

import pickle

import numpy as np

from controllers.mpqp.expand import Expansion, flatten
from controllers.mpqp.region import CriticalRegion

_NONE = np.zeros(0)


def _sets(sets: list[tuple[int, ...]]) -> tuple[np.ndarray, np.ndarray]:
    """Active sets as (flat members, offsets)."""
    sizes = np.fromiter((len(s) for s in sets), dtype=np.int64, count=len(sets))
    flat = np.fromiter((a for s in sets for a in s), dtype=np.int64, count=int(sizes.sum()))
    return flat, np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)


def _unsets(flat: np.ndarray, offsets: np.ndarray) -> list[tuple[int, ...]]:
    members = flat.tolist()
    bounds = offsets.tolist()
    return [tuple(members[a:b]) for a, b in zip(bounds[:-1], bounds[1:])]


def pack(results: list[Expansion], p: int) -> bytes:
    """``results`` as one pickle of flat arrays."""
    regions = [r.region for r in results if r.region is not None]
    rows = np.fromiter((reg.A.shape[0] for reg in regions), dtype=np.int64, count=len(regions))
    guesses, guess_points, exact, stalled, stats = flatten(results, p)
    arrays = {
        "has_region": np.array([r.region is not None for r in results], dtype=bool),
        "rows": rows,
        "A": np.vstack([reg.A for reg in regions]) if regions else np.zeros((0, p)),
        "b": np.concatenate([reg.b for reg in regions]) if regions else _NONE,
        "F": np.array([reg.F for reg in regions]) if regions else _NONE,
        "g": np.array([reg.g for reg in regions]) if regions else _NONE,
        "center": np.array([reg.center for reg in regions]).reshape(len(regions), p),
        "radius": np.array([reg.radius for reg in regions], dtype=float),
        "guess_points": guess_points,
        "stalled": np.array(stalled).reshape(len(stalled), p),
    }
    arrays["region_sets"], arrays["region_offsets"] = _sets([reg.active for reg in regions])
    arrays["guess_sets"], arrays["guess_offsets"] = _sets(guesses)
    arrays["exact_sets"], arrays["exact_offsets"] = _sets(exact)
    return pickle.dumps((arrays, stats), protocol=4)


def unpack(blob: bytes):
    """(regions, guesses, guess_points, exact, stalled, stats) of :func:`pack`'s expansions, as
    :meth:`controllers.mpqp.solver._Walk.merge_parts` takes them: one region or None per
    expansion (views of the flat arrays; no multipliers), every guess with its point, every
    QP's active set, the stalled points, the summed counts."""
    arrays, stats = pickle.loads(blob)
    region_sets = _unsets(arrays["region_sets"], arrays["region_offsets"])
    row_ends = np.cumsum(arrays["rows"]).tolist()
    A, b, F, g, center, radius = (arrays[k] for k in ("A", "b", "F", "g", "center", "radius"))
    regions = []
    k = lo = 0
    for has in arrays["has_region"].tolist():
        if not has:
            regions.append(None)
            continue
        hi = row_ends[k]
        regions.append(CriticalRegion(active=region_sets[k], A=A[lo:hi], b=b[lo:hi], F=F[k], g=g[k],
                                      lam_F=_NONE, lam_g=_NONE, center=center[k], radius=float(radius[k]),
                                      kind=_NONE))
        k, lo = k + 1, hi
    return (regions, _unsets(arrays["guess_sets"], arrays["guess_offsets"]), arrays["guess_points"],
            _unsets(arrays["exact_sets"], arrays["exact_offsets"]), list(arrays["stalled"]), stats)
