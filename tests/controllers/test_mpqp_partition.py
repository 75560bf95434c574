"""The regions of a walk as flat arrays: objects and workers' batches give the same arrays, in the
canonical order (by active set, as Python sorts tuples), each region once."""

import numpy as np

from controllers.mpqp import partition, solve
from controllers.mpqp.region import build_region, ray_directions
from tests.controllers.test_mpqp_general import _condensed_di


def _regions():
    core = _condensed_di(5, np.eye(2), 1.0, 5.0, 1.0, 10.0).row_scaled()
    sol = solve(core, progress=False)
    dirs = ray_directions(core.p, np.random.default_rng(0))
    regions = [build_region(core, tuple(int(k) for k in sol.active[i, :sol.active_len[i]]), dirs)
               for i in range(len(sol))]
    return core, regions


def test_batches_and_objects_give_the_canonical_arrays():
    core, regions = _regions()
    n, p = core.n, core.p
    assert len(regions) > 10 and len({len(r.active) for r in regions}) > 1  # sets of several sizes
    rng = np.random.default_rng(1)
    shuffled = [regions[i] for i in rng.permutation(len(regions))]
    expected = partition.from_objects(sorted(regions, key=lambda r: r.active), n, p)
    half = len(shuffled) // 2
    batch = partition.from_objects(shuffled[half:], n, p)  # as a worker hands its regions back
    mixed = partition.concat([partition.from_objects(shuffled[:half], n, p), batch], n, p)
    got = partition.canonical(mixed)
    assert partition.active_sets(got) == sorted(r.active for r in regions)
    for name in ("A", "b", "offsets", "F", "g", "active", "active_len", "center", "radius"):
        assert np.array_equal(got[name], expected[name]), name
    # a region found twice (a task run again) is kept once
    twice = partition.canonical(partition.concat([mixed, batch], n, p))
    for name in ("A", "offsets", "F", "active"):
        assert np.array_equal(twice[name], expected[name]), name
