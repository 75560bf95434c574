"""The exported controller step against the Python controller in the loop; export and partition CLI."""

import ctypes
import warnings

import numpy as np
import pytest

from controllers.codegen.build import CLaw, compile_c
from controllers.mpqp.plot import area, slice_polygons
from heli_twin import deploy, loop, scenarios
from heli_twin.params import HeliParams
from heli_twin.run import main
from heli_twin.sensors import quantize


def _step_functions(ex, so, prefix):
    real = ctypes.c_double

    obs = ex.controller.observer
    state = ("z", real * 6) if obs is None else ("a", real * obs.na)

    class Ctrl(ctypes.Structure):
        _fields_ = [state, ("u", real * 2), ("k", ctypes.c_long), ("region", ctypes.c_int)]

    law = CLaw(so, prefix, ex.law.p, ex.law.m)
    vec = ctypes.POINTER(real)
    init = law.function(f"{prefix}_init", None, ctypes.POINTER(Ctrl), vec, vec)
    step = law.function(f"{prefix}_step", ctypes.c_int, ctypes.POINTER(Ctrl), vec, vec, vec)
    return Ctrl, init, step


@pytest.mark.parametrize("name", ["regulation", "tracking"])
def test_c_controller_step_reproduces_the_loop(name, tmp_path):
    """A whole run on the lab twin (encoders; the offset-free law with its Kalman filter and the
    thrust-projection map): the C step fed the same encoder angles gives the Python controller's
    motor voltages to 1e-9 V."""
    # designed on the paper's model (the laws the loop tests solve already), run on the lab rig;
    # the tracking law with the set point held (the default's preview: the test below)
    from heli_twin.baselines import MPCDesign

    ex = deploy.export(name, tmp_path, prefix=f"step_{name}", design=HeliParams.profile("paper"),
                       mpc_design=MPCDesign(preview=None))
    so = compile_c([ex.source], tmp_path / f"{name}.so")
    lab = HeliParams.profile("lab")
    sc = scenarios.get(name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        traj = loop.run(sc, ex.controller, plant="twin", profile=lab)
    Ctrl, init, step = _step_functions(ex, so, f"step_{name}")
    counts = np.array(lab.encoder_counts, dtype=float)
    angles = quantize(traj.x[:, :3], counts)
    r3 = ctypes.c_double * 3
    c, volts = Ctrl(), (ctypes.c_double * 2)()
    init(ctypes.byref(c), r3(*quantize(np.array(sc.x0[:3]), counts)), r3(*sc.x0[3:]))
    out = np.empty((len(traj.t), 2))
    for k in range(len(traj.t)):
        step(ctypes.byref(c), r3(*angles[k]), r3(*traj.ref[k]), volts)
        out[k] = volts[0], volts[1]
    assert np.abs(out - traj.volts).max() <= 1e-9
    assert np.ptp(traj.volts) > 1.0  # the run exercised the law


@pytest.mark.parametrize("kw", [dict(preview="window", horizon=2), dict(preview="ramp", horizon=2),
                                dict(preview="ramp", horizon=6, blocks=(1, 5), block_offsets=True,
                                     constraint_horizon=1)])
def test_c_step_of_a_preview_law_reads_the_coming_reference(kw, tmp_path):
    """The tracking law with a reference preview (and a 3 s law: offset blocking, constraint
    horizon 1, 53 regions): the C step, given the reference of the coming stages at every sample, gives the
    Python controller's voltages to 1e-9 V over a whole run."""
    from heli_twin.baselines import MPCDesign

    design = MPCDesign(**kw)
    ex = deploy.export("tracking", tmp_path, prefix="prev", mpc_design=design)  # designed on the lab rig
    assert "#define prev_N_PREVIEW" in ex.header.read_text()
    so = compile_c([ex.source], tmp_path / "prev.so")
    lab = HeliParams.profile("lab")
    sc = scenarios.get("tracking")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        traj = loop.run(sc, ex.controller, plant="twin", profile=lab, duration_s=30.0)
    Ctrl, init, step = _step_functions(ex, so, "prev")
    counts = np.array(lab.encoder_counts, dtype=float)
    angles = quantize(traj.x[:, :3], counts)
    steps = ex.controller.preview_steps
    ts = ex.controller.period_s
    rows = ctypes.c_double * (3 * steps)
    r3 = ctypes.c_double * 3
    c, volts = Ctrl(), (ctypes.c_double * 2)()
    init(ctypes.byref(c), r3(*quantize(np.array(sc.x0[:3]), counts)), r3(*sc.x0[3:]))
    out = np.empty((len(traj.t), 2))
    for k, t in enumerate(traj.t):
        coming = np.concatenate([sc.reference(t + j * ts) for j in range(1, steps + 1)])
        step(ctypes.byref(c), r3(*angles[k]), rows(*coming), volts)
        out[k] = volts[0], volts[1]
    assert np.abs(out - traj.volts).max() <= 1e-9
    assert np.ptp(traj.volts) > 1.0


def test_export_cli_writes_header_and_source(tmp_path, capsys):
    assert main(["export", "regulation", "--out", str(tmp_path), "--float", "--prefix", "heli"]) == 0
    out = capsys.readouterr().out
    assert (tmp_path / "heli.h").stat().st_size > 1000 and (tmp_path / "heli.c").stat().st_size > 10_000
    assert "heli.h" in out and "bytes of float data" in out
    header = (tmp_path / "heli.h").read_text()
    assert "typedef float heli_real;" in header and "int heli_step(heli_ctrl *c" in header
    compile_c([tmp_path / "heli.c"], tmp_path / "heli.so")  # strict flags, float build too
    assert main(["export", "hover", "--out", str(tmp_path)]) == 2
    assert main(["export", "tracking", "--prefix", "9lives", "--out", str(tmp_path)]) == 2
    assert "identifier" in capsys.readouterr().err


def test_partition_slice_areas_match_located_points(reg_empc):
    """The area share of each region in the slice equals the share of sampled slice points that
    locate puts in it."""
    sol = reg_empc.solution
    dims = (0, 2)  # eps, lambda
    fixed = 0.5 * (sol.problem.theta_lb + sol.problem.theta_ub)
    fixed[3] = np.radians(5.0)  # eps_dot = 5 deg/s: a slice with several regions
    polys = slice_polygons(sol, dims, fixed)
    assert len(polys) >= 3
    lb, ub = sol.problem.theta_lb, sol.problem.theta_ub
    total = (ub[0] - lb[0]) * (ub[2] - lb[2])
    share = {r: area(poly) / total for r, poly in polys}
    rng = np.random.default_rng(0)
    n = 40_000
    counts = {}
    theta = fixed.copy()
    for x, y in zip(rng.uniform(lb[0], ub[0], n), rng.uniform(lb[2], ub[2], n)):
        theta[0], theta[2] = x, y
        r = sol.locate(theta)
        counts[r] = counts.get(r, 0) + 1
    for r, s in share.items():
        assert abs(counts.get(r, 0) / n - s) <= 4 * np.sqrt(s * (1 - s) / n) + 1e-3, (r, s)
    assert abs(counts.get(-1, 0) / n - (1 - sum(share.values()))) <= 0.01


def test_partition_cli(tmp_path, capsys):
    out = tmp_path / "p.png"
    assert main(["partition", "regulation", "--dims", "eps,lambda", "--at", "eps_dot=5",
                 "--out", str(out)]) == 0
    assert out.stat().st_size > 20_000
    assert main(["partition", "regulation", "--dims", "eps,eps"]) == 2
    assert main(["partition", "regulation", "--dims", "eps,speed"]) == 2
    assert main(["partition", "regulation", "--dims", "eps,lambda", "--at", "eps_dot=500"]) == 2
    err = capsys.readouterr().err
    assert "outside the law's box" in err and "lambda_dot" in err
