"""Generated C, compiled with the system compiler and checked against the Python law."""

import re
import warnings

import numpy as np
import pytest

from controllers.codegen import generate, harness
from controllers.codegen.build import CLaw, compile_c
from controllers.mpqp import FirstMoveLaw, clip_law, merge_law
from controllers.mpqp.tree import SearchTree

N_RANDOM = 100_000


@pytest.fixture(scope="module")
def built(reg_empc, track_empc, tmp_path_factory):
    """Per law: the controller, its FirstMoveLaw, and the double and float builds."""
    folder = tmp_path_factory.mktemp("c")
    out = {}
    for name, ctrl in (("reg", reg_empc), ("track", track_empc)):
        law = FirstMoveLaw.from_solution(ctrl.solution, ctrl.m)
        libs = {}
        for real in ("double", "float"):
            prefix = f"{name}_{real}"
            code = generate(law, ctrl.tree, prefix=prefix, real=real)
            _, src = code.write(folder)
            libs[real] = (CLaw(compile_c([src], folder / f"{prefix}.so"), prefix, law.p, law.m, real), src)
        out[name] = (ctrl, law, libs, folder)
    return out


def _python(ctrl, theta):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        du, r = ctrl.first_move(np.ascontiguousarray(theta))
    return r, du


def _facet_points(sol, eps):
    """Points on each facet's hyperplane near its region's centre, ``eps`` either side."""
    pts = []
    for i in range(len(sol)):
        reg = sol.region(i)
        for a, b in zip(reg["A"], reg["b"]):
            c = reg["center"] + (b - a @ reg["center"]) * a
            pts += [c + eps * a, c - eps * a]
    return np.clip(np.array(pts), sol.problem.theta_lb, sol.problem.theta_ub)


def _random(sol, n, seed):
    rng = np.random.default_rng(seed)
    return rng.uniform(sol.problem.theta_lb, sol.problem.theta_ub, size=(n, sol.problem.p))


def _compare(c_law, ctrl, pts):
    """(C regions, C moves, Python regions, Python moves) at the points."""
    out = [(*c_law(th), *_python(ctrl, th)) for th in pts]
    return (np.array([o[0] for o in out]), np.array([o[1] for o in out]),
            np.array([max(o[2], -1) for o in out]), np.array([o[3] for o in out]))


@pytest.mark.parametrize("name", ["reg", "track"])
def test_double_build_equals_python(built, name):
    ctrl, law, libs, _ = built[name]
    pts = np.vstack([_random(ctrl.solution, N_RANDOM, 0), _facet_points(ctrl.solution, 1e-9)])
    r_c, u_c, r_py, u_py = _compare(libs["double"][0], ctrl, pts)
    assert np.array_equal(r_c, r_py), np.nonzero(r_c != r_py)[0][:5]
    assert np.abs(u_c - u_py).max() <= 1e-12
    assert (r_c >= 0).mean() > 0.2  # the test exercises the regions, not only the fallback


def test_simd_and_portable_builds_agree_to_the_bit(built):
    """The SSE2 slack's lanes are the portable code's even and odd pairwise sums: the same bits
    (the float build has the portable code only)."""
    ctrl, law, libs, folder = built["track"]
    real = "double"
    assert "_mm_add_pd" in libs[real][1].read_text()  # the SSE2 path exists to be compared
    prefix = f"track_{real}"
    lib = compile_c([libs[real][1]], folder / f"{prefix}_portable.so", extra=(f"-D{prefix}_NO_SIMD",))
    portable = CLaw(lib, prefix, law.p, law.m, real)
    pts = np.vstack([_random(ctrl.solution, 20_000, 5), _facet_points(ctrl.solution, 1e-9)[:20_000]])
    for th in pts:
        r_a, u_a = libs[real][0](th)
        r_b, u_b = portable(th)
        assert r_a == r_b and np.array_equal(u_a, u_b), th


@pytest.mark.parametrize("name", ["reg", "track"])
def test_float_build_within_1e4_volt_away_from_facets(built, name):
    ctrl, law, libs, _ = built[name]
    sol = ctrl.solution
    keep = []
    for th in _random(sol, 30_000, 1):
        r = ctrl.tree.locate(th)
        if r >= 0:
            a, b = law.region(r)
            if np.max(a @ th - b, initial=-np.inf) <= -1e-5:  # at least 1e-5 from its facets
                keep.append(th)
    assert len(keep) > 3000
    _, u_f, _, u_py = _compare(libs["float"][0], ctrl, keep)
    assert np.abs(u_f - u_py).max() <= 1e-4


@pytest.mark.parametrize("name", ["reg", "track"])
def test_nan_and_inf_return_minus_one(built, name):
    ctrl, law, libs, _ = built[name]
    for real in ("double", "float"):
        for bad in (np.nan, np.inf, -np.inf):
            th = 0.5 * (ctrl.solution.problem.theta_lb + ctrl.solution.problem.theta_ub)
            th[law.p // 2] = bad
            r, u = libs[real][0](th)
            assert r == -1 and np.all(u == 0.0)


@pytest.mark.parametrize("name", ["reg", "track"])
def test_sanitizer_build_runs_clean(built, name):
    """-fsanitize=address,undefined on the same points: no report, the same answers."""
    ctrl, law, libs, folder = built[name]
    src = libs["double"][1]
    exe = harness.build(src.stem, src, folder, sanitize=True)
    pts = np.vstack([_random(ctrl.solution, 20_000, 2), _facet_points(ctrl.solution, 1e-9),
                     [np.full(law.p, np.nan)]])
    regions, us, _, stderr = harness.run(exe, pts, law.m, folder)
    assert stderr == ""
    for th, r, u in zip(pts[:2000], regions, us):
        r_c, u_c = libs["double"][0](th)
        assert r == r_c and np.array_equal(u, u_c)
    assert regions[-1] == -1


def test_generated_code_is_self_contained(built):
    _, law, libs, folder = built["track"]
    src = libs["double"][1].read_text()
    header = libs["double"][1].with_suffix(".h").read_text()
    # the compiler's SSE2 intrinsics where the target has them (the portable loop otherwise)
    assert re.findall(r"#include\s*[<\"]([^>\"]+)", src) == ["stdint.h", "track_double.h", "emmintrin.h"]
    assert "malloc" not in src and "math.h" not in src
    globals_ = re.findall(r"^(static const|static|\w[\w ]*\*?\s*\w+\s*\[)", src, flags=re.M)
    assert all(g == "static const" or g == "static" for g in globals_)
    for macro, value in (("N_THETA", law.p), ("N_U", law.m), ("N_REGIONS", len(law))):
        assert f"#define track_double_{macro} {value}" in header
    assert "int track_double_evaluate(const track_double_real *theta, track_double_real *u);" in header


@pytest.mark.parametrize("name", ["reg", "track"])
def test_reductions_keep_the_law(built, name):
    """Clipping, merging and both leave the first move unchanged at 10^5 points (1e-9 V)."""
    ctrl, law, libs, _ = built[name]
    pts = _random(ctrl.solution, N_RANDOM, 3)
    r0 = np.array([ctrl.tree.locate(th) for th in pts])
    feasible = r0 >= 0
    base = np.array([law.law_at(r, th) for r, th in zip(r0[feasible], pts[feasible])])
    for reduced in (clip_law(law), merge_law(law), merge_law(clip_law(law))):
        same = len(reduced) == len(law) and np.array_equal(reduced.A, law.A)
        tree = ctrl.tree if same else SearchTree.build(reduced, m=reduced.m)  # same regions: same tree
        assert len(reduced) <= len(law) and reduced.laws.shape[0] <= law.laws.shape[0]
        r = np.array([tree.locate(th) for th in pts])
        assert np.array_equal(r >= 0, feasible)
        moves = np.array([reduced.law_at(k, th) for k, th in zip(r[feasible], pts[feasible])])
        assert np.abs(moves - base).max() <= 1e-9


def test_law_sharing_groups_equal_first_moves(track_empc):
    law = FirstMoveLaw.from_solution(track_empc.solution, track_empc.m)
    sol = track_empc.solution
    assert law.laws.shape[0] < len(sol)  # some regions share a first move
    full = np.concatenate([sol.F[:, :2, :], sol.g[:, :2, None]], axis=2)
    np.testing.assert_allclose(law.laws[law.law_of], full, rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", ["reg", "track"])
def test_static_worst_case_bounds_the_rows_the_code_tests(built, name):
    """The instrumented build counts the half-space rows of each call: none exceeds the header's
    static bound, at random points in and beyond the box, on facets and in no region."""
    from controllers.codegen.worst_case import worst_case

    ctrl, law, libs, folder = built[name]
    src = libs["double"][1]
    bound = worst_case(ctrl.tree, law)
    assert f"#define {src.stem}_WORST_ROWS {bound['rows']} " in src.with_suffix(".h").read_text()
    exe = harness.build(src.stem, src, folder, count=True)
    sol = ctrl.solution
    lo, hi = sol.problem.theta_lb, sol.problem.theta_ub
    rng = np.random.default_rng(7)
    wide = rng.uniform(lo - 0.5 * (hi - lo), hi + 0.5 * (hi - lo), size=(20_000, law.p))  # clamped
    pts = np.vstack([_random(sol, 50_000, 3), _facet_points(sol, 1e-9), wide])
    regions, us, _, stderr, rows = harness.run(exe, pts, law.m, folder, count=True)
    assert stderr == "" and rows.min() >= 1
    assert rows.max() <= bound["rows"], (rows.max(), bound)
    assert rows.max() >= 0.2 * bound["rows"]  # the bound is of the code's own paths, not a loose cap
    # the clamped points get the law at the box's face: the Python tree clamps alike
    for th, r, u in zip(wide[:2000], regions[-20_000:], us[-20_000:]):
        r_py, u_py = _python(ctrl, th)
        assert r == max(r_py, -1) and np.abs(u - u_py).max() <= 1e-12


def _lifted(seed: int, k: int, p: int):
    """A random mpQP in k parameters read through p of them (theta enters only as B theta, B of k
    orthonormal rows): every region row lies in B's span."""
    from controllers.mpqp import MPQP, solve
    from controllers.mpqp.random_problems import random_mpqp

    base = random_mpqp(seed, n=4, p=k, q=14, style="dense")
    rng = np.random.default_rng(seed)
    b = np.linalg.qr(rng.standard_normal((p, k)))[0].T  # k x p, orthonormal rows
    prob = MPQP(base.H, b.T @ base.F, base.G, base.W, base.E @ b, np.full(p, -2.0), np.full(p, 2.0),
                c=base.c)
    return solve(prob, time_limit_s=60), b


@pytest.mark.parametrize("seed", [1, 4])
def test_rows_in_a_subspace_are_located_in_its_coordinates(seed, tmp_path):
    """A law whose rows span 3 of its 8 parameter dimensions (153 and 198 regions, a tree of
    leaves of 4 and some 700 nodes) is located in z = B theta (q = 3): the C code, the Python tree
    and the sequential search give one region and law at 20 000 points, and the counting build
    stays within the static bound, whose flops count rows of q + 1."""
    from controllers.codegen.worst_case import worst_case

    sol, b = _lifted(seed, 3, 8)
    assert len(sol) >= 100 and sol.info["complete"]
    law = FirstMoveLaw.from_solution(sol, sol.problem.n)
    tree = SearchTree.build(sol, leaf_size=4)
    assert tree.stats["nodes"] >= 300
    assert tree.q == 3 and np.abs(tree.basis @ tree.basis.T - np.eye(3)).max() < 1e-12
    assert np.abs(tree.basis.T @ tree.basis - b.T @ b).max() < 1e-9  # B's own span
    code = generate(law, tree, prefix="lifted")
    _, src = code.write(tmp_path)
    assert code.stats["row_coordinates"] == 3 and "lifted_dot(" in src.read_text()
    c_law = CLaw(compile_c([src], tmp_path / "lifted.so"), "lifted", law.p, law.m)
    pts = _random(sol, 20_000, seed)
    seq = np.array([sol.locate(th) for th in pts])
    assert (seq >= 0).mean() > 0.2
    for th, r_seq in zip(pts, seq):
        r_c, u_c = c_law(th)
        r_py, u_py = tree.evaluate(th)
        assert r_c == max(r_py, -1) and np.abs(u_c - u_py).max() <= 1e-12
        if r_seq >= 0:
            assert r_c >= 0 and np.abs(u_c - law.law_at(r_seq, th)).max() <= 1e-9
    exe = harness.build("lifted", src, tmp_path, count=True)
    _, _, _, stderr, rows = harness.run(exe, pts, law.m, tmp_path, count=True)
    bound = worst_case(tree, law)
    assert stderr == "" and rows.max() <= bound["rows"]
    assert bound["flops"] == 2 * 4 * bound["rows"] + 2 * 9 * (law.m + 3)


def test_side_by_side_times_laws_on_the_same_points(built, tmp_path):
    """Two builds of the regulation law (double, float) timed in one driver on the same points:
    each law's regions are its own library's, and each point's fastest time is ordered as figures
    of one distribution are; prefixes that clash or points of the wrong width are refused."""
    from controllers.codegen.side_by_side import side_by_side
    from controllers.errors import InvalidInputError

    ctrl, law, libs, _ = built["reg"]
    pts = _random(ctrl.solution, 3000, 11)
    # a third "law" of the same interface that answers region 7 everywhere: the answers stay apart
    decl = "int fake_evaluate(const fake_real *t, fake_real *u)"
    (tmp_path / "fake.h").write_text(f"#define fake_N_THETA {law.p}\n#define fake_N_U {law.m}\n"
                                     f"typedef double fake_real;\n{decl};\n")
    (tmp_path / "fake.c").write_text(f'#include "fake.h"\n{decl}\n'
                                     f"{{ int i; for (i = 0; i < {law.m}; ++i) u[i] = t[0]; return 7; }}\n")
    srcs = [libs["double"][1], libs["float"][1], tmp_path / "fake.c"]
    a, b, fake = side_by_side(srcs, pts, tmp_path, passes=2, chunk=700)
    assert (a.prefix, b.prefix, fake.prefix) == ("reg_double", "reg_float", "fake")
    assert np.all(fake.regions == 7)
    for timing, real in ((a, "double"), (b, "float")):
        own = np.array([libs[real][0](th)[0] for th in pts])
        assert np.array_equal(timing.regions, own) and np.unique(own).size > 5
        assert 0 <= timing.median_ns <= timing.p99_ns <= timing.p999_ns <= timing.max_ns < 1e7
    with pytest.raises(InvalidInputError, match="distinct prefixes"):
        side_by_side([srcs[0], srcs[0]], pts, tmp_path)
    with pytest.raises(InvalidInputError, match="n x"):
        side_by_side(srcs, pts[:, :-1], tmp_path)
