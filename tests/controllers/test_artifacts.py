"""Saved artifacts: atomic writes, verified search trees, cache paths, the region limit."""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from controllers import artifact
from controllers.errors import ArtifactError, RegionLimitError, SolverError
from controllers.explicit import ExplicitMPC
from controllers.mpqp import solve
from controllers.mpqp.tree import SearchTree
from heli_twin.mpc_problems import regulation_spec
from tests.controllers.conftest import random_problem


def test_write_is_atomic_when_interrupted(tmp_path, monkeypatch):
    path = artifact.write(tmp_path / "a.npz", "s/1", {"x": np.arange(3.0)}, "thing")
    good = path.read_bytes()

    def broken(fh, **arrays):
        fh.write(b"half an archive")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(np, "savez_compressed", broken)
    with pytest.raises(ArtifactError, match="No space left"):
        artifact.write(path, "s/1", {"x": np.zeros(3)}, "thing")
    assert path.read_bytes() == good  # the old file is untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.npz"]  # no temporary left behind


def test_two_processes_writing_one_solution_never_tear_it(tmp_path):
    """Two writers replace the same file over and over while a reader loads it: every load succeeds."""
    writer = textwrap.dedent("""
        import sys
        from tests.controllers.conftest import random_problem
        from controllers.mpqp import solve
        sol = solve(random_problem(int(sys.argv[2])), progress=False)
        for _ in range(25):
            sol.save(sys.argv[1])
    """)
    path = tmp_path / "shared.npz"
    solve(random_problem(0), progress=False).save(path)
    env = dict(os.environ, PYTHONPATH=os.getcwd())
    procs = [subprocess.Popen([sys.executable, "-c", writer, str(path), str(seed)], env=env)
             for seed in (0, 1)]
    from controllers.mpqp import ExplicitSolution

    loads = 0
    while any(p.poll() is None for p in procs):
        ExplicitSolution.load(path)  # raises on a torn file
        loads += 1
    assert all(p.wait() == 0 for p in procs) and loads > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["shared.npz"]


def test_cache_path_without_suffix_is_reused(tmp_path):
    first = ExplicitMPC(regulation_spec(), cache=tmp_path / "law")
    again = ExplicitMPC(regulation_spec(), cache=tmp_path / "law")
    assert not first.from_cache and again.from_cache
    assert first.cache_path == tmp_path / "law.npz" and (tmp_path / "law.tree.npz").exists()
    by_digest = ExplicitMPC(regulation_spec(), cache_dir=tmp_path / "dir")
    assert by_digest.cache_path.name.startswith("mpqp-") and by_digest.cache_path.exists()


def test_tampered_tree_is_refused_and_rebuilt(tmp_path, caplog):
    ExplicitMPC(regulation_spec(), cache=tmp_path / "law.npz")
    tree_path = tmp_path / "law.tree.npz"
    with np.load(tree_path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    manifest = json.loads(str(arrays["manifest"]))
    assert manifest["schema"] == "heli-twin.search-tree/8" and len(manifest["arrays_sha256"]) == 64
    arrays["node_ab"] = arrays["node_ab"] * 1.001
    np.savez_compressed(tree_path, **arrays)
    again = ExplicitMPC(regulation_spec(), cache=tmp_path / "law.npz")
    sol = again.solution
    with pytest.raises(ArtifactError, match="checksum"):
        SearchTree.load(_tampered_copy(tree_path, arrays), sol, again.m)
    assert again.from_cache and "from_cache" not in again.tree.stats  # solution reused, tree rebuilt
    assert "rebuilding the search tree" in caplog.text
    reloaded = SearchTree.load(tree_path, sol, again.m)  # the rebuilt tree was saved, verified
    assert reloaded.stats["from_cache"]
    with pytest.raises(ArtifactError, match="another problem"):
        SearchTree.load(tree_path, sol, again.m + 1)
    # the same problem's regions in another order (a re-solve): the tree's indices are refused
    from controllers.mpqp import ExplicitSolution

    order = np.arange(len(sol))[::-1]
    regions = [sol.region(int(i)) for i in order]
    arrays = {"A": np.vstack([r["A"] for r in regions]), "b": np.concatenate([r["b"] for r in regions]),
              "kind": np.concatenate([r["kind"] for r in regions]),
              "offsets": np.concatenate([[0], np.cumsum([len(r["b"]) for r in regions])]).astype(np.int64),
              "F": sol.F[order], "g": sol.g[order], "active": sol.active[order],
              "active_len": sol.active_len[order], "center": sol.center[order], "radius": sol.radius[order]}
    shuffled = ExplicitSolution(sol.problem, arrays=arrays)
    with pytest.raises(ArtifactError, match="another solution"):
        SearchTree.load(tree_path, shuffled, again.m)


def _tampered_copy(path, arrays):
    out = path.with_name("tampered.npz")
    np.savez_compressed(out, **arrays)
    return out


def test_max_regions_raises_a_solver_error():
    with pytest.raises(RegionLimitError, match="max_regions=2") as info:
        solve(random_problem(0), max_regions=2, progress=False)
    assert isinstance(info.value, SolverError)
