"""The solver on mpQPs it was not tuned on: random problems of the field's benchmark class, the
two shared cases where it used to drop whole regions, and the coverage certificate itself."""

from itertools import combinations
from pathlib import Path

import numpy as np
import pytest

from controllers.errors import IncompleteSolutionError, IncompleteSolutionWarning
from controllers.mpqp import MPQP, certificate_kernel, partition, solve
from controllers.mpqp import certificate as cert_module
from controllers.mpqp import solver as solver_module
from controllers.mpqp.certificate import Certifier, certify
from controllers.mpqp.random_problems import random_mpqp
from controllers.mpqp.region import build_region, ray_directions

DATA = Path(__file__).with_name("data")
#: PPOPT 1.6.12's region counts (combinatorial algorithm; its partition covers every feasible
#: parameter sampled); the solver found 6 and 1 before the per-row tolerances
SHARED = {"hole_p1": 9, "hole_p2": 5}


def load_case(name: str) -> MPQP:
    d = np.load(DATA / f"{name}.npz")
    return MPQP(d["H"], d["F"], d["G"], d["W"], d["E"], d["theta_lb"], d["theta_ub"], c=d["c"])


def small_problem(seed: int) -> MPQP:
    """A small problem of the class: n <= 4, p <= 4, q <= 12 + the sparse style's 2n bounds."""
    rng = np.random.default_rng(10_000 + seed)
    n, p = int(rng.integers(1, 5)), int(rng.integers(1, 5))
    style = ("dense", "sparse")[seed % 2]
    base = 2 * n if style == "sparse" else 0
    q = int(rng.integers(n + 1, 13)) + base
    return random_mpqp(seed, n=n, p=p, q=q, style=style)


def sample_points(prob: MPQP, sol, rng, m: int) -> np.ndarray:
    """Half uniform in the box, half around the regions found (where the feasible set is small,
    the box alone would sample few feasible points)."""
    pts = rng.uniform(prob.theta_lb, prob.theta_ub, (m, prob.p))
    if len(sol):
        centres = sol.center[rng.integers(len(sol), size=m // 2)]
        spread = np.ptp(sol.center, axis=0) + sol.radius.max()
        pts[m // 2:] = np.clip(centres + 0.2 * spread * rng.standard_normal(centres.shape), prob.theta_lb,
                               prob.theta_ub)
    return pts


def check_against_daqp(prob: MPQP, sol, rng, m: int = 2000) -> int:
    """Every sampled theta where daqp finds the QP feasible lies in a region whose law is daqp's
    optimum within 1e-8 (relative to the optimum's size); returns how many were feasible."""
    feasible = 0
    c = np.zeros(prob.n) if prob.c is None else prob.c
    for theta in sample_points(prob, sol, rng, m):
        u = _exact_with_c(prob, theta, c)
        if u is None:
            continue
        feasible += 1
        i = sol.locate(theta)
        assert i >= 0, f"feasible theta {theta.tolist()} lies in no region"
        law = sol.F[i] @ theta + sol.g[i]
        assert np.abs(law - u).max() <= 1e-8 * max(1.0, np.abs(u).max()), theta.tolist()
    return feasible


def _exact_with_c(prob: MPQP, theta: np.ndarray, c: np.ndarray):
    from qpsolvers import solve_qp

    return solve_qp(prob.H, prob.F.T @ theta + c, prob.G, prob.W + prob.E @ theta, solver="daqp",
                    primal_tol=1e-12, dual_tol=1e-12)


def enumerated_regions(prob: MPQP) -> int:
    """The distinct full-dimensional critical regions of every active set of at most n rows (a
    constraint written twice gives two sets with one region: counted once)."""
    core = prob.core().row_scaled()
    dirs = ray_directions(core.p, np.random.default_rng(0))
    found = set()
    for k in range(min(core.n, core.q) + 1):
        for active in combinations(range(core.q), k):
            region = build_region(core, active, dirs)
            if region is not None:
                rows = sorted(map(tuple, np.round(np.hstack([region.A, region.b[:, None]]), 7).tolist()))
                found.add((tuple(np.round(region.F, 7).ravel()), tuple(np.round(region.g, 7)), tuple(rows)))
    return len(found)


@pytest.mark.parametrize("name", sorted(SHARED))
def test_the_shared_cases_give_ppopt_regions_and_a_complete_certificate(name):
    prob = load_case(name)
    sol = solve(prob, strict=True)
    assert len(sol) == SHARED[name]
    assert sol.info["complete"] is True
    assert sol.info["unsettled"] == 0
    assert check_against_daqp(prob, sol, np.random.default_rng(0)) > 200


def test_random_problems_of_the_class_are_complete_and_exact():
    """60 small problems (half dense, half sparse integer with big-M bounds): each certified,
    each sampled against daqp, the tiny ones against an exhaustive enumeration of active sets."""
    enumerated = 0
    for seed in range(60):
        prob = small_problem(seed)
        sol = solve(prob, strict=True, time_limit_s=60)
        assert sol.info["complete"], (seed, sol.info["certificate"])
        check_against_daqp(prob, sol, np.random.default_rng(seed), m=2000)
        if prob.n <= 3 and prob.q <= 12:
            assert len(sol) == enumerated_regions(prob), seed
            enumerated += 1
    assert enumerated >= 10  # the enumeration check really ran


def test_the_certificate_finds_a_dropped_region():
    """Take a region out of a complete partition: the facets around the hole are unsettled, and
    each point reported lies on the dropped region's boundary."""
    prob = random_mpqp(2)  # n 3, p 1: regions are intervals
    sol = solve(prob)
    core = prob.core().row_scaled()
    arrays = {k: getattr(sol, k) for k in sol.ARRAYS}
    assert certify(core, arrays, 1e-6).complete
    for drop in range(len(sol)):
        keep = np.array([i for i in range(len(sol)) if i != drop])
        cert = certify(core, partition.take(arrays, keep), 1e-6)
        assert not cert.complete
        lo, hi = sol.offsets[drop], sol.offsets[drop + 1]
        for point in cert.unsettled_at:  # on the dropped region's boundary
            slack = sol.A[lo:hi] @ point - sol.b[lo:hi]
            assert slack.max() <= 1e-9 and slack.max() >= -1e-9


def test_a_walk_that_misses_crossings_is_repaired_or_reported(monkeypatch):
    """Make the walk cross no facet (every crossing 'finds nothing'): the certificate sees the
    unsettled facets and the solve goes on from beyond them to the full partition; with the
    repair, the thin pieces and the layer test switched off too, it warns, and ``strict`` raises."""
    prob = load_case("hole_p2")
    full = solve(prob)

    def no_crossings(self, active, retry_at=(), skip=None):
        out = original(self, active, retry_at, skip)
        out.guesses, out.exact = [], []
        out.guess_points = np.zeros((0, self.prob.p))
        return out

    original = solver_module.Expander.expand
    monkeypatch.setattr(solver_module.Expander, "expand", no_crossings)
    repaired = solve(prob)
    assert repaired.info["complete"] and len(repaired) == len(full)
    monkeypatch.setattr(solver_module, "_repair", lambda walk, arrays, cert: False)
    monkeypatch.setattr(solver_module, "_thin_pieces", lambda exp, walk: lambda facets, known: {})
    monkeypatch.setattr(solver_module, "_layer_questions", lambda exp, walk: None)  # it queues them too
    with pytest.warns(IncompleteSolutionWarning, match="not certified complete"):
        broken = solve(prob)
    assert not broken.info["complete"] and broken.info["unsettled"] > 0
    assert len(broken.info["unsettled_at"]) == broken.info["unsettled"]
    with pytest.raises(IncompleteSolutionError, match="unsettled_at"):
        solve(prob, strict=True)


def test_the_generator_is_a_pure_function_of_its_seed():
    a, b = random_mpqp(7), random_mpqp(7)
    assert a.digest == b.digest
    assert random_mpqp(8).digest != a.digest
    prob = random_mpqp(3, n=2, p=2, q=9, style="sparse")
    assert (prob.n, prob.p, prob.q) == (2, 2, 9)
    assert np.all(prob.theta_lb == -10) and np.all(prob.theta_ub == 10)


def test_a_dependent_working_set_in_the_polish_falls_back_instead_of_raising():
    """On seed 16 (n 5, p 7) a probe beyond an unsettled facet sends the polish onto a singular
    working set: it reports a stall (DAQP settles the point), never numpy's LinAlgError."""
    prob = random_mpqp(16)
    sol = solve(prob, time_limit_s=120)
    assert len(sol) > 1000
    assert check_against_daqp(prob, sol, np.random.default_rng(16), m=400) > 0


def test_laws_keep_their_digits_where_multipliers_are_large():
    """Seed 28 (sparse, |U| <= 1e7 bounds; n 7, p 2, q 50) has vertex regions whose multipliers
    are large: laws from the normal equations broke their own active rows by 2e-7 and differed
    from the QP by 2.6e-8. Solved from the whole KKT system they hold 1e-8 everywhere sampled."""
    prob = random_mpqp(28)
    sol = solve(prob, strict=True)
    assert check_against_daqp(prob, sol, np.random.default_rng(28)) > 500
    for i in range(len(sol)):  # every law meets its own active rows at its region's centre
        region = sol.region(i)
        act = list(region["active"])
        u = region["F"] @ region["center"] + region["g"]
        rhs = prob.W[act] + prob.E[act] @ region["center"]
        assert np.all(np.abs(prob.G[act] @ u - rhs) <= 1e-9 * np.maximum(1.0, np.abs(rhs))), i


def test_a_nearly_dependent_set_keeps_its_law_on_its_active_rows():
    """Seed 1 (dense, n 5, p 7, q 28): the set {19, 22, 24, 25, 27} builds a region of radius 4.5e-6
    whose multipliers' law reaches 1.8e11. LU leaves a residual of eps |K| |X|, which there reached
    the active rows of U: the stored law broke them by 5e-5 at the region's own centre (and by
    4e-4 ten units from it), its facets reached outside the feasible set, and five of them stayed
    unsettled. One step of iterative refinement brings the residual to 1e-10."""
    prob = random_mpqp(1).core().row_scaled()
    region = build_region(prob, (19, 22, 24, 25, 27), ray_directions(prob.p, np.random.default_rng(0)))
    assert region is not None and np.abs(region.lam_F).max() > 1e10
    act = list(region.active)
    u = region.F @ region.center + region.g
    assert np.abs(prob.G[act] @ u - prob.W[act] - prob.E[act] @ region.center).max() < 1e-9


def test_a_singular_kkt_system_falls_back_to_the_normal_equations(monkeypatch):
    """Where LU finds the whole KKT system singular (a set that passed the LICQ test by a hair:
    it happened on the Ts 0.05 N 5 law's thin pieces), the region is built from the normal
    equations instead of the solve failing with numpy's LinAlgError."""
    from controllers.mpqp import region_kernel

    prob = random_mpqp(6).core().row_scaled()
    sol = solve(random_mpqp(6), certify=False)
    active = tuple(int(k) for k in sol.active[0, :sol.active_len[0]])
    dirs = ray_directions(prob.p, np.random.default_rng(0))
    expected = build_region(prob, active, dirs)
    real = region_kernel.build
    calls = []

    def singular_when_precise(*args):
        calls.append(args[-1])
        if args[-1]:
            raise np.linalg.LinAlgError("Matrix is singular to machine precision.")
        return real(*args)

    monkeypatch.setattr(region_kernel, "build", singular_when_precise)
    region = build_region(prob, active, dirs)
    assert calls == [True, False] and region is not None
    np.testing.assert_allclose(region.F, expected.F, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(region.b, expected.b, rtol=1e-7, atol=1e-9)


def test_dropping_thin_pieces_reopens_only_the_rows_they_settled():
    """The matching says which rows a thin piece (a region at or past ``first_piece``) settled;
    when pieces are dropped, those rows and the LP stages' rows are open again, the others stand
    (a drop used to match every row of the partition again)."""
    prob = random_mpqp(5)
    sol = solve(prob)
    core = prob.core().row_scaled()
    arrays = {k: getattr(sol, k) for k in sol.ARRAYS}
    args = (core.GHi, core.HiF, core.GHiG, core.GHiF, core.W, core.E, core.theta_lb, core.theta_ub,
            *(arrays[k] for k in ("A", "b", "offsets", "kind", "active", "active_len")),
            cert_module.MATCH_TOL, 1e-6, np.ones(len(arrays["A"]), dtype=bool))
    how, none = certificate_kernel.match(*args, len(sol))  # no region is a piece
    same, every = certificate_kernel.match(*args, 0)  # every region is a piece
    c = cert_module
    assert np.array_equal(how, same) and (how == c.MATCHED).sum() > 10
    assert not none.any()
    assert every[how == c.MATCHED].all() and not every[how == c.RAY].any()
    certifier = Certifier(core, 1e-6)
    stages = np.array([c.MATCHED, c.MATCHED, c.EXCHANGED, c.RAY, c.BOUNDARY, c.COVERED, c.SLIVER,
                       c.UNSETTLED])
    certifier._rows = {(1, 2): (stages, np.array([True, False, True, False, False, False, False, False]))}
    reopened = certifier._without_pieces()[(1, 2)][0]
    assert reopened.tolist() == [0, c.MATCHED, 0, c.RAY, 0, 0, 0, 0]  # 0: unsettled
    # the kept stages (restored where the pieces were needed) are untouched
    assert c.UNSETTLED == 0 and stages[0] == c.MATCHED


_READY = """
import sys, warnings
import numba
from controllers.mpqp import solver
from controllers.mpqp.random_problems import random_mpqp

def ready():
    out = set()
    for name, mod in list(sys.modules.items()):
        if name.startswith("controllers."):
            for key, value in vars(mod).items():
                if isinstance(value, numba.core.registry.CPUDispatcher) and value.signatures:
                    out.add(value.py_func.__module__ + "." + value.py_func.__qualname__)
    return out

solver.compile_kernels()
before = ready()
warnings.simplefilter("ignore")
for seed in (0, 5, 16):
    solver.solve(random_mpqp(seed))
print(len(before), sorted(ready() - before))
"""


def test_a_time_limit_counts_the_solve_not_the_compiling_of_its_kernels(monkeypatch):
    """In a fresh process every kernel three random solves call is compiled (or loaded) by
    compile_kernels, before a limited solve's clock starts: a cold numba cache made the first
    solve of a process with time_limit_s=60 raise with 0 regions found."""
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-c", _READY], capture_output=True, text=True, timeout=600,
                          cwd=Path(__file__).resolve().parents[2])
    assert proc.returncode == 0, proc.stderr[-2000:]
    count, missed = proc.stdout.split(" ", 1)
    assert int(count) >= 6 and missed.strip() == "[]", proc.stdout
    calls = []
    monkeypatch.setattr(solver_module, "compile_kernels", lambda: calls.append(1))
    solve(random_mpqp(2), time_limit_s=30)
    solve(random_mpqp(2))
    assert calls == [1]  # the limited solve only


def test_a_big_m_problem_whose_start_point_stalled_proxsuite():
    """Seed 349 of the class (n 3, p 2, q 19, big-M rows of |W| 1e7): the QP at the start point
    went to proxsuite first, whose polish stalled (and DAQP's set failed the exact KKT check by
    round-off), and the solve raised SolverError ("badly scaled"); every QP of a solve now goes
    to the dual active-set method first, as the walk's do.  Its partition is the exhaustive
    enumeration's (PPOPT finds the same 35 regions)."""
    from controllers.mpqp.qp import QPOracle, dual_active_set
    from controllers.mpqp.solver import _start_point

    prob = random_mpqp(349)
    assert np.abs(prob.W).max() >= 1e6  # the big-M kind of the class
    sol = solve(prob, strict=True, time_limit_s=60)
    assert sol.info["complete"] and len(sol) == enumerated_regions(prob)
    assert check_against_daqp(prob, sol, np.random.default_rng(349), m=2000) > 300
    # the oracle's own paths (the online MPC's) agree there too: their KKT check solves the
    # whole KKT system, not the normal equations that left the right set 1e-11 off
    core = prob.core().row_scaled()
    theta0 = _start_point(core)
    exact = dual_active_set(core, theta0, ()).active
    oracle = QPOracle(core)
    assert oracle.solve_daqp(theta0).active == exact and oracle.solve(theta0).active == exact


def test_the_matching_looks_at_the_clock_between_ranges_of_regions(monkeypatch):
    """The certificate's matching runs MATCH_REGIONS regions a compiled call and calls ``check``
    (the solver's time limit) between the calls: the same stages as one call over every region,
    and a check every MATCH_REGIONS regions (one call over the 29 251 regions of seed 63 held a
    solve 10 s long past its limit by 0.8 to 3.6 s)."""
    prob = random_mpqp(12)
    sol = solve(prob, progress=False)
    core = prob.core().row_scaled()
    full = {k: getattr(sol, k) for k in sol.ARRAYS}
    todo = np.ones(len(full["A"]), dtype=bool)
    whole = certificate_kernel.match(
        core.GHi, core.HiF, core.GHiG, core.GHiF, core.W, core.E, core.theta_lb, core.theta_ub,
        *(full[k] for k in ("A", "b", "offsets", "kind", "active", "active_len")),
        cert_module.MATCH_TOL, 1e-6, todo, len(sol))
    calls = []
    certifier = Certifier(core, 1e-6, check=lambda: calls.append(1))
    certifier._first_piece = len(sol)
    monkeypatch.setattr(cert_module, "MATCH_REGIONS", 16)
    how, via = certifier._match(full, todo)
    assert np.array_equal(how, whole[0]) and np.array_equal(via, whole[1])
    assert (how == cert_module.MATCHED).sum() > 100
    assert len(calls) == -(-len(sol) // 16) and len(sol) > 600


def test_a_certificate_waits_for_the_regions_its_thin_pieces_queued(monkeypatch):
    """Where the first pass's thin pieces meet full regions the walk missed, the certificate
    stops before the LP stages (``deferred``) and the solve certifies again once the walk has
    built them: seed 61 (592 regions) gives the partition of a certificate that does not wait,
    with fewer rows sent to the LP stages, and a final certificate that is a verdict."""
    certs, lp_rows = [], []
    certify_pass, lp_stages = Certifier.certify, Certifier._lp_stages

    def spy_certify(self, arrays):
        certs.append(certify_pass(self, arrays))
        return certs[-1]

    def spy_lp(self, *args):
        lp_rows.append(1)
        return lp_stages(self, *args)

    monkeypatch.setattr(Certifier, "certify", spy_certify)
    monkeypatch.setattr(Certifier, "_lp_stages", spy_lp)
    waiting = solve(random_mpqp(61), progress=False, threads=1)
    waited = [c.deferred for c in certs]
    rows_waiting = len(lp_rows)
    certs.clear()
    lp_rows.clear()
    init = Certifier.__init__

    def no_pending(self, *args, **kwargs):
        init(self, *args, **kwargs)
        self.pending = None

    monkeypatch.setattr(Certifier, "__init__", no_pending)
    eager = solve(random_mpqp(61), progress=False, threads=1)
    assert waited[0] and not waited[-1] and not certs[-1].deferred
    assert waiting.info["complete"] is True and eager.info["complete"] is True
    assert waiting.digest == eager.digest and len(waiting) > 500
    assert rows_waiting < len(lp_rows)
