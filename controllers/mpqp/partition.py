"""The regions a walk found as the flat arrays of :class:`ExplicitSolution`, in one canonical order.

A serial walk holds its regions as objects; a walk on a cluster gets them back from the
workers as batches of these arrays (:func:`from_objects` on each worker).  Both end
here as one set of arrays (all half-spaces stacked with offsets, laws, padded active sets), sorted by
active set (lexicographic, as Python orders tuples), so that serial and parallel walks give
the same arrays without building 10^5 region objects on the client.
"""

from __future__ import annotations

import numpy as np

from controllers.mpqp.region import CriticalRegion

#: the arrays with one entry (row) per region; A, b and kind have one row per half-space
PER_REGION = ("F", "g", "active", "active_len", "center", "radius")
#: per half-space: >= 0 the primal constraint behind it, -1 - k the multiplier of member k
PER_ROW = ("A", "b", "kind")


def from_objects(regions: list[CriticalRegion], n: int, p: int) -> dict[str, np.ndarray]:
    """The solution arrays of ``regions`` (laws of n inputs, p parameters), in their order."""
    counts = [r.A.shape[0] for r in regions]
    width = max([len(r.active) for r in regions], default=0)
    active = np.full((len(regions), max(width, 1)), -1, dtype=np.int64)
    for i, r in enumerate(regions):
        active[i, :len(r.active)] = r.active
    return {
        "A": np.vstack([r.A for r in regions]) if regions else np.zeros((0, p)),
        "b": np.concatenate([r.b for r in regions]) if regions else np.zeros(0),
        "kind": (np.concatenate([r.kind for r in regions]).astype(np.int64) if regions
                 else np.zeros(0, dtype=np.int64)),
        "offsets": np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
        "F": np.array([r.F for r in regions]).reshape(len(regions), n, p),
        "g": np.array([r.g for r in regions]).reshape(len(regions), n),
        "active": active,
        "active_len": np.array([len(r.active) for r in regions], dtype=np.int64),
        "center": np.array([r.center for r in regions]).reshape(len(regions), p),
        "radius": np.array([r.radius for r in regions], dtype=float),
    }


def concat(parts: list[dict[str, np.ndarray]], n: int, p: int) -> dict[str, np.ndarray]:
    """One set of solution arrays from several (regions in the order of the parts)."""
    parts = [part for part in parts if len(part["offsets"]) > 1] or parts[:1]
    if not parts:
        return from_objects([], n, p)
    width = max(part["active"].shape[1] for part in parts)
    out = {"A": np.vstack([part["A"] for part in parts]), "b": np.concatenate([part["b"] for part in parts]),
           "kind": np.concatenate([part["kind"] for part in parts])}
    ends = np.cumsum([part["offsets"][-1] for part in parts])
    starts = np.concatenate([[0], ends[:-1]])
    out["offsets"] = np.concatenate([[0]] + [part["offsets"][1:] + at for part, at in zip(parts, starts)]
                                    ).astype(np.int64)
    out["active"] = np.vstack([np.pad(part["active"], ((0, 0), (0, width - part["active"].shape[1])),
                                      constant_values=-1) for part in parts])
    for name in PER_REGION:
        if name != "active":
            out[name] = np.concatenate([part[name] for part in parts])
    return out


def take(arrays: dict[str, np.ndarray], order: np.ndarray) -> dict[str, np.ndarray]:
    """The regions ``order`` (indices) of ``arrays``, in that order."""
    offsets = arrays["offsets"]
    lens = np.diff(offsets)[order]
    starts = offsets[:-1][order]
    new_offsets = np.concatenate([[0], np.cumsum(lens)]).astype(np.int64)
    rows = np.repeat(starts - new_offsets[:-1], lens) + np.arange(new_offsets[-1])
    out = {name: arrays[name][rows] for name in PER_ROW}
    out["offsets"] = new_offsets
    for name in PER_REGION:
        out[name] = arrays[name][order]
    return out


def canonical(arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``arrays`` sorted by active set, lexicographically (padding -1 sorts before any member,
    as a tuple's end does), each active set once."""
    active = arrays["active"]
    order = np.lexsort(active.T[::-1]) if active.shape[0] else np.zeros(0, dtype=np.int64)
    if order.size > 1:  # a region found twice (a task run again) is kept once
        first = np.concatenate([[True], np.any(active[order[1:]] != active[order[:-1]], axis=1)])
        order = order[first]
    return take(arrays, order)


def active_sets(arrays: dict[str, np.ndarray]) -> list[tuple[int, ...]]:
    """Each region's active set as a tuple (sorted, as the walk keys them)."""
    return [tuple(row[:k]) for row, k in zip(arrays["active"].tolist(), arrays["active_len"].tolist())]


def region_violations(A: np.ndarray, b: np.ndarray, region_of_row: np.ndarray, n_regions: int,
                      theta: np.ndarray) -> np.ndarray:
    """The largest slack A theta - b of each region's rows (stacked, ``region_of_row`` says whose)."""
    out = np.full(n_regions, -np.inf)
    np.maximum.at(out, region_of_row, A @ theta - b)
    return out
