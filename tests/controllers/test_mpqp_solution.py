"""The explicit solution equals the exact QP solution wherever the QP is feasible."""

import json
import zipfile

import numpy as np
import pytest

from controllers.errors import ArtifactError
from controllers.mpqp import MPQP, ExplicitSolution, solve
from controllers.mpqp.qp import QPStatus, dual_active_set
from controllers.mpqp.solution import GAP_TOL, SCHEMA
from tests.controllers.conftest import exact, random_problem
from tests.controllers.reference_qp import dual_active_set_py

N_POINTS = 10_000


def check_against_exact(sol: ExplicitSolution, n_points: int, seed: int = 0, points=None):
    prob = sol.problem
    rng = np.random.default_rng(seed)
    if points is None:
        points = rng.uniform(prob.theta_lb, prob.theta_ub, size=(n_points, prob.p))
    feasible = 0
    worst = 0.0
    for th in points:
        ref = exact(prob, th)
        got = sol.evaluate(th)
        if ref is None:
            if got is not None:
                # allowed only within GAP_TOL of the feasible set, and the law then barely
                # violates the constraints
                assert sol.nearest(th)[1] <= GAP_TOL, f"infeasible QP but evaluate gave {got} at {th}"
                viol = prob.G @ got - prob.W - prob.E @ th
                assert viol.max() <= 1e-5
            continue
        feasible += 1
        assert sol.locate(th) >= 0 or sol.nearest(th)[1] <= 1e-6, f"feasible theta in no region: {th}"
        assert got is not None
        worst = max(worst, float(np.abs(got - ref).max()))
    assert worst <= 1e-6, worst
    return feasible, worst


@pytest.mark.parametrize("index", range(3))
def test_random_problems_match_exact_solver(random_solutions, index):
    feasible, _ = check_against_exact(random_solutions[index], N_POINTS, seed=index)
    assert feasible > 100  # the test exercises the feasible set, not only its outside


def test_points_next_to_region_boundaries(random_solutions):
    """Points a hair inside and outside every facet of every region (weakly active places)."""
    sol = random_solutions[0]
    rng = np.random.default_rng(5)
    pts = []
    for i in range(len(sol)):
        reg = sol.region(i)
        for a, b in zip(reg["A"], reg["b"]):
            # a point on the facet's hyperplane near the region's centre, nudged both ways
            c = reg["center"] + (b - a @ reg["center"]) * a
            for eps in (1e-9, -1e-9, 1e-7, -1e-7):
                pts.append(c + eps * a + 1e-12 * rng.standard_normal(sol.problem.p))
    pts = np.clip(np.array(pts), sol.problem.theta_lb, sol.problem.theta_ub)
    check_against_exact(sol, 0, points=pts)


def test_paper_regulation_partition(reg_empc):
    sol = reg_empc.solution
    assert len(sol) == 25  # PPOPT 1.6.12 finds the same 25
    check_against_exact(sol, N_POINTS)


def test_paper_tracking_partition(track_empc):
    sol = track_empc.solution
    assert len(sol) == 1471  # PPOPT 1.6.12: 1471
    check_against_exact(sol, N_POINTS)


def test_tree_and_sequential_search_agree(track_empc):
    sol = track_empc.solution
    rng = np.random.default_rng(3)
    pts = rng.uniform(sol.problem.theta_lb, sol.problem.theta_ub, size=(N_POINTS, sol.problem.p))
    tree = track_empc.tree
    for th in pts:
        a, b = sol.locate_sequential(th), tree.locate(th)
        if a != b:  # two regions may share a boundary point: both must hold theta
            assert a >= 0 and b >= 0 and sol.violations(th)[b] <= 1e-9


def test_regions_do_not_overlap(random_solutions):
    """Interior points of each region lie in no other region (no overlap of positive volume)."""
    for sol in random_solutions:
        for i in range(len(sol)):
            v = sol.violations(sol.center[i])
            inside = np.nonzero(v <= -1e-9)[0]
            assert inside.tolist() == [i]


def test_region_data(random_solutions):
    sol = random_solutions[1]
    prob = sol.problem
    for i in range(len(sol)):
        reg = sol.region(i)
        np.testing.assert_allclose(np.linalg.norm(reg["A"], axis=1), 1.0, atol=1e-12)
        assert np.all(reg["A"] @ reg["center"] < reg["b"])  # interior point
        ref = exact(prob, reg["center"])
        np.testing.assert_allclose(reg["F"] @ reg["center"] + reg["g"], ref, atol=1e-8)
        slack = prob.W + prob.E @ reg["center"] - prob.G @ ref
        assert set(np.nonzero(slack < 1e-9)[0]) >= set(reg["active"])


def test_compiled_and_python_dual_active_set_agree():
    rng = np.random.default_rng(11)
    fails = 0
    for seed in range(5):
        prob = random_problem(100 + seed, n=4, p=3, q=12)
        for _ in range(100):
            th = rng.uniform(-1, 1, 3)
            a, b = dual_active_set(prob, th, ()), dual_active_set_py(prob, th, ())
            if QPStatus.STALLED in (a.status, b.status):
                fails += 1  # iteration limit / dependent set: the solver falls back to proxsuite
                continue
            if not a.optimal or not b.optimal:
                assert a.status is b.status is QPStatus.INFEASIBLE and exact(prob, th) is None
                continue
            np.testing.assert_allclose(a.u, b.u, atol=1e-9)
            np.testing.assert_allclose(a.u, exact(prob, th), atol=1e-7)
    assert fails <= 5


def test_save_load_round_trip_is_bit_exact(random_solutions, tmp_path):
    sol = random_solutions[0]
    path = sol.save(tmp_path / "sol.npz")
    back = ExplicitSolution.load(path, problem=sol.problem)
    for name in ExplicitSolution.ARRAYS:
        assert np.array_equal(getattr(back, name), getattr(sol, name)), name
        assert getattr(back, name).dtype == getattr(sol, name).dtype


def test_load_refuses_corrupted_other_schema_and_other_problem(random_solutions, tmp_path):
    sol = random_solutions[0]
    path = sol.save(tmp_path / "sol.npz")
    # another problem
    with pytest.raises(ArtifactError, match="another problem"):
        ExplicitSolution.load(path, problem=random_problem(99))
    # corrupted bytes
    bad = tmp_path / "bad.npz"
    data = bytearray(path.read_bytes())
    data[len(data) // 2:len(data) // 2 + 64] = b"\x00" * 64
    bad.write_bytes(bytes(data))
    with pytest.raises(ArtifactError):
        ExplicitSolution.load(bad)
    # another schema
    other = tmp_path / "other.npz"
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    manifest = json.loads(str(arrays["manifest"]))
    manifest["schema"] = "heli-twin.mpqp-solution/999"
    arrays["manifest"] = np.array(json.dumps(manifest))
    np.savez_compressed(other, **arrays)
    with pytest.raises(ArtifactError, match="schema"):
        ExplicitSolution.load(other)
    # tampered arrays
    arrays["manifest"] = np.array(json.dumps({**manifest, "schema": SCHEMA}))
    arrays["g"] = arrays["g"] + 1.0
    np.savez_compressed(other, **arrays)
    with pytest.raises(ArtifactError, match="checksum"):
        ExplicitSolution.load(other)
    with pytest.raises(ArtifactError, match="no explicit solution"):
        ExplicitSolution.load(tmp_path / "missing.npz")
    assert zipfile.is_zipfile(path)


def test_unwritable_path_is_a_clear_error(random_solutions, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(ArtifactError, match="cannot write"):
        random_solutions[0].save(blocker / "sub" / "sol.npz")


# --- degenerate problems (Ahmadi-Moshkenani et al. 2018 kinds of degeneracy) -------------------

def _check_degenerate(prob: MPQP, n_points: int = 3000):
    sol = solve(prob)
    assert len(sol) >= 1
    check_against_exact(sol, n_points, seed=1)
    return sol


def test_duplicated_constraints():
    # U <= 1 written twice, plus U >= theta - 1: duplicates must not create overlapping regions
    G = np.array([[1.0], [1.0], [-1.0]])
    W = np.array([1.0, 1.0, 1.0])
    E = np.array([[0.0], [0.0], [-1.0]])
    sol = _check_degenerate(MPQP(np.eye(1), np.array([[-1.0]]), G, W, E, [-3], [3]))
    assert len(sol) == 2  # theta <= 1: U = theta; 1 <= theta <= 2: U = 1; theta > 2: infeasible


def test_licq_failure_three_constraints_through_a_point():
    # in 2-D, U1 <= t, U2 <= t and U1 + U2 <= 2t meet in one point: three active, two variables
    G = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    W = np.zeros(3)
    E = np.array([[1.0], [1.0], [2.0]])
    F = np.array([[-1.0, -1.0]])  # pulls U towards (t, t)-ish: the corner is optimal for a range
    _check_degenerate(MPQP(np.eye(2), F * 2, G, W, E, [-2], [2]))


def test_weakly_active_constraint_on_a_full_dimensional_set():
    # min 1/2 (U - theta)^2  s.t.  U <= theta : tight everywhere, multiplier zero everywhere
    sol = _check_degenerate(MPQP(np.eye(1), np.array([[-1.0]]), np.array([[1.0]]), np.array([0.0]),
                                 np.array([[1.0]]), [-1], [1]))
    assert len(sol) == 1


def test_lower_dimensional_regions_are_not_returned():
    # two-parameter problem where a region degenerates to a line (t1 = t2): only full-dim regions
    G = np.array([[1.0], [-1.0]])
    W = np.zeros(2)
    E = np.array([[1.0, 0.0], [0.0, -1.0]])  # t2 <= U <= t1: feasible iff t2 <= t1
    sol = _check_degenerate(MPQP(np.eye(1), np.zeros((2, 1)), G, W, E, [-1, -1], [1, 1]))
    assert np.all(sol.radius > 1e-7)
