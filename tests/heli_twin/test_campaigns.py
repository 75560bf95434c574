"""Campaigns on Dask: determinism across worker counts, resume, faults, an external scheduler with
a worker killed mid-run, bad options before any work, the design grid's limits."""

import csv
import dataclasses
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from controllers.errors import InvalidInputError
from heli_twin.campaigns import engine, make
from heli_twin.campaigns.robustness import SAMPLED, SPREADS, sample
from heli_twin.params import HeliParams

ROOT = Path(__file__).resolve().parents[2]
WALL = ("_wall_s", "_us", "_ns")
SMALL = dict(cases=3, duration_s=2.0, scenarios=["regulation", "interference"], controllers=["pid", "empc"])


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return [{k: v for k, v in r.items() if not k.endswith(WALL)} for r in rows]


def _cli(*argv, timeout=300, env=None):
    return subprocess.run([sys.executable, "-m", "heli_twin.run", *argv], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT, env=env)


def test_sampling_comes_from_seed_and_case_alone():
    lab = HeliParams.profile("lab")
    a, b, c = sample(4, 17, lab), sample(4, 17, lab), sample(4, 18, lab)
    assert a == b and a != c
    assert set(a) == set(SAMPLED)
    draws = [sample(0, i, lab) for i in range(400)]
    m_w = np.array([d["m_w_kg"] for d in draws]) / lab.m_w
    l_a = np.array([d["l_a_m"] for d in draws]) / lab.l_a
    lag = np.array([d["motor_tau_s"] for d in draws])
    assert 0.9 <= m_w.min() < 0.92 and 1.08 < m_w.max() <= 1.1  # +-10 %, and the range is used
    assert 0.98 <= l_a.min() and l_a.max() <= 1.02
    assert SPREADS["wide"].lag_s[0] <= lag.min() and lag.max() <= SPREADS["wide"].lag_s[1]
    real = [sample(0, i, lab, "realistic") for i in range(400)]
    m_f = np.array([d["m_f_kg"] for d in real]) / lab.m_f
    k_f = np.array([d["k_f_n_per_v"] for d in real]) / lab.k_f
    lag = np.array([d["motor_tau_s"] for d in real])
    assert 0.99 <= m_f.min() < 0.992 and 1.008 < m_f.max() <= 1.01  # +-1 %
    assert 0.95 <= k_f.min() < 0.96 and 1.04 < k_f.max() <= 1.05  # +-5 %
    assert 0.05 <= lag.min() < 0.06 and 0.14 < lag.max() <= 0.15


def test_one_and_two_workers_write_identical_rows_and_resume_runs_the_rest(tmp_path):
    camp = make("robustness", **SMALL)
    one, two = tmp_path / "one", tmp_path / "two"
    s1 = engine.execute(camp, one, workers=1, progress=False)
    s2 = engine.execute(camp, two, workers=2, progress=False)
    assert s1["workers"] == 1 and s2["workers"] == 2
    rows = _rows(one / "results.csv")
    assert len(rows) == 3 * 2 * 2 and rows == _rows(two / "results.csv")
    assert [int(r["case"]) for r in rows] == sorted(int(r["case"]) for r in rows)
    # seed 0's case 2 has a counterweight side heavier than the helicopter's (T_g < 0): no rig
    assert [r["status"] for r in rows] == ["ok"] * 8 + ["invalid_plant"] * 4, [r["error"] for r in rows]
    assert "T_g" in rows[-1]["error"] and rows[-1]["passed"] == ""
    assert (one / "results.parquet").stat().st_size > 1000
    assert (one / "robustness.png").stat().st_size > 10_000
    import pyarrow.parquet as pq

    table = pq.read_table(one / "results.parquet")
    assert table.num_rows == len(rows) and "eps_iae_deg_s" in table.column_names
    # interrupted after case 0, with a torn line of case 1: resume runs cases 1 and 2 only
    text = (one / "results.csv").read_text().splitlines()
    case0 = [line for line in text[1:] if line.startswith("0,")]
    (one / "results.csv").write_text("\n".join([text[0], *case0, "1,0,4,0,regul"]) + "\n")
    s3 = engine.execute(camp, one, workers=1, resume=True, progress=False)
    assert s3["from_disk"] == 1 and s3["ran_now"] == 2
    assert _rows(one / "results.csv") == rows


def test_a_failing_run_is_recorded_and_the_campaign_goes_on(tmp_path):
    # a law sampled at 0.0033 s is no whole number of 2 ms samples: the loop raises for it
    camp = make("design", ts_s=[0.5, 0.0033], horizons=[1], problems=["regulation"], duration_s=2.0)
    engine.execute(camp, tmp_path, workers=1, progress=False)
    rows = _rows(tmp_path / "results.csv")
    assert [r["status"] for r in rows] == ["ok", "error"]
    assert "whole multiple" in rows[1]["error"]
    raw = list(csv.DictReader(open(tmp_path / "results.csv")))
    assert int(rows[0]["regions"]) > 10 and float(raw[0]["tree_eval_median_us"]) > 0
    # the case's Ts is the set-point law's too: its law is the 0.5 s regulation law, not the 0.25 s default
    from heli_twin import baselines, scenarios

    at_half = baselines.make("empc", scenarios.get("regulation"), design=baselines.MPCDesign(hold_ts_s=None))
    assert int(rows[0]["regions"]) == at_half.n_regions
    # a law past its region limit is recorded as such, not dropped
    limited = make("design", ts_s=[0.5], horizons=[1], problems=["regulation"], max_regions=3, duration_s=2.0)
    engine.execute(limited, tmp_path / "lim", workers=1, progress=False)
    (row,) = _rows(tmp_path / "lim" / "results.csv")
    assert row["status"] == "limit" and "max_regions=3" in row["limit_reason"]


def test_the_design_grid_gains_blocking_and_preview_axes():
    camp = make("design", ts_s=[0.5], horizons=[1, 2, 4], problems=["regulation", "tracking"],
                blockings=["none", "first", "1+3"], previews=["none", "ramp"])
    grid = [(c["problem"], c["horizon"], c["blocking"], c["preview"]) for c in camp.cases()]
    # a preview only where the set point moves (a ramp from N 2: a line needs two set points);
    # "first" only where it blocks (N 4: 1+3, as the pattern, which is a case of its own name); a
    # pattern only at the horizon it sums to
    assert grid == [("regulation", 1, "none", "none"), ("regulation", 2, "none", "none"),
                    ("regulation", 4, "none", "none"), ("regulation", 4, "first", "none"),
                    ("regulation", 4, "1+3", "none"),
                    ("tracking", 1, "none", "none"),
                    ("tracking", 2, "none", "none"), ("tracking", 2, "none", "ramp"),
                    ("tracking", 4, "none", "none"), ("tracking", 4, "none", "ramp"),
                    ("tracking", 4, "first", "none"), ("tracking", 4, "first", "ramp"),
                    ("tracking", 4, "1+3", "none"), ("tracking", 4, "1+3", "ramp")]
    with pytest.raises(InvalidInputError, match="joined by"):
        make("design", blockings=["1-3"])
    with pytest.raises(InvalidInputError, match="none, window or ramp"):
        make("design", previews=["future"])


def test_the_design_grid_gains_a_constraint_horizon_axis():
    camp = make("design", ts_s=[0.5], horizons=[1, 2, 6], problems=["regulation"],
                blockings=["none", "1+1+4"], constraint_horizons=["all", "2"])
    grid = [(c["horizon"], c["blocking"], c["constraint_horizon"]) for c in camp.cases()]
    # a constraint horizon only where it is shorter than the horizon
    assert grid == [(1, "none", "all"), (2, "none", "all"), (6, "none", "all"), (6, "none", "2"),
                    (6, "1+1+4", "all"), (6, "1+1+4", "2")]
    for bad in ("0", "two"):
        with pytest.raises(InvalidInputError, match="all or a number of stages"):
            make("design", constraint_horizons=[bad])
    # offset blocking: "o" before the pattern, only where the first block is one stage
    camp = make("design", ts_s=[0.5], horizons=[4], problems=["regulation"],
                blockings=["none", "o1+3", "o2+2", "ofirst"])
    assert [c["blocking"] for c in camp.cases()] == ["none", "o1+3", "ofirst"]
    row = camp.error_rows(camp.cases()[1], RuntimeError("x"))[0]
    assert row["blocks"] == "o1+3"


@pytest.mark.parametrize("argv, message", [
    (["--cases", "0"], "must be a whole number > 0"),
    (["--scheduler", "tcp://127.0.0.1:9"], "cannot reach the Dask scheduler"),
    (["--out", "{blocker}/x"], "cannot write the campaign's results"),
    (["--limit", "5"], "--limit is an option of the design campaign"),
    (["--spreads", "narrow"], "unknown spreads 'narrow'; choose one of wide, realistic"),
    (["--ts", "0.5,1"], "--ts of the robustness campaign is one sampling time"),
    (["--horizon", "6", "--blocks", "1,2"], "they must sum to N"),
    (["--horizons", "1,2"], "options of the design campaign"),
])
def test_bad_options_fail_before_any_work_with_one_line(tmp_path, argv, message):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    argv = [a.replace("{blocker}", str(blocker)) for a in argv]
    out = [] if "--out" in argv else ["--out", str(tmp_path / "out")]
    t0 = time.perf_counter()
    proc = _cli("campaign", "robustness", *argv, *out, timeout=120)
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], proc.stderr
    assert not (tmp_path / "out" / "results.csv").exists()
    assert time.perf_counter() - t0 < 60


def _start(cmd, log):
    return subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, cwd=ROOT, start_new_session=True)


def test_external_scheduler_with_a_worker_killed_mid_run(tmp_path):
    dask = str(Path(sys.executable).parent / "dask")
    sched_file = tmp_path / "scheduler.json"
    log = open(tmp_path / "dask.log", "w")
    procs = [_start([dask, "scheduler", "--port", "0", "--no-dashboard", "--scheduler-file", str(sched_file)],
                    log)]
    try:
        for _ in range(300):
            if sched_file.exists() and sched_file.stat().st_size > 0:
                break
            time.sleep(0.1)
        import json

        address = json.loads(sched_file.read_text())["address"]
        for name in ("w1", "w2"):
            procs.append(_start([dask, "worker", address, "--nworkers", "1", "--nthreads", "1", "--name",
                                 name, "--no-dashboard"], log))
        out = tmp_path / "out"
        camp = _cli_process(["campaign", "robustness", "--cases", "6", "--duration", "6", "--scenarios",
                             "regulation", "--controllers", "pid,lqr", "--scheduler", address,
                             "--out", str(out)])
        # once the first case is on disk, kill one worker (its running case is Dask's to run again)
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < 240:
            if (out / "results.csv").exists() and len((out / "results.csv").read_text().splitlines()) > 1:
                break
            time.sleep(0.05)
        os.killpg(procs[1].pid, signal.SIGKILL)
        stdout, stderr = camp.communicate(timeout=300)
        assert camp.returncode == 0, stderr[-3000:]
        rows = _rows(out / "results.csv")
        assert sorted({int(r["case"]) for r in rows}) == list(range(6)) and len(rows) == 12
        assert {r["status"] for r in rows} <= {"ok", "invalid_plant"}
        assert sum(r["status"] == "ok" for r in rows) >= 6
        assert "6 cases run now" in stdout
    finally:
        for p in procs:
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        log.close()


def _cli_process(argv):
    return subprocess.Popen([sys.executable, "-m", "heli_twin.run", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=ROOT)


def test_calibrate_identifies_the_case_rig_and_reports_its_errors():
    """The --calibrate step of one case: a rig with a lag and a heavier counterweight, a 30 s
    excitation; the row's accuracy columns against the case's truth."""
    from heli_twin.campaigns.robustness import calibrate
    from heli_twin.identify.experiment import Experiment

    lab = HeliParams.profile("lab")
    rig = lab.replace(m_w=lab.m_w * 1.02, k_f=lab.k_f * 0.95, motor_tau_s=0.08)
    params, row = calibrate(lab, rig, 3, Experiment(seed=3, duration_s=30))
    assert row["id_error"] == "", row["id_error"]
    assert params.t_g == pytest.approx(rig.t_g, rel=0.01)
    assert abs(row["id_t_g_err_pct"]) < 1.0 and abs(row["id_tau_err_pct"]) < 5.0
    assert row["id_tau_err_pct"] == pytest.approx(100 * (params.motor_tau_s / 0.08 - 1), abs=1e-9)
    assert params.m_w == rig.m_w  # the weighed counterweight, as measured
    assert row["id_t_g_Nm"] == params.t_g and row["id_motor_tau_s"] == params.motor_tau_s
    assert row["id_t_g_err_pct"] == pytest.approx(100 * (row["id_t_g_Nm"] / rig.t_g - 1), abs=1e-9)


def test_robustness_runs_the_mpc_design_it_is_given():
    """``mpc_design`` (the CLI's --horizon, --ts, --blocks, ...) is the design of the campaign's MPC
    laws on every case, rebuilt from plain options on each worker and named in each row."""
    from heli_twin import baselines, scenarios

    camp = make("robustness", cases=1, duration_s=2.0, scenarios=["regulation"], controllers=["empc", "pid"],
                mpc_design={"ts_s": 1.0, "hold_ts_s": None})  # as --ts 1 gives: every law at 1 s
    sc = scenarios.get("regulation")
    assert camp.mpc_design(sc) == baselines.MPCDesign(ts_s=1.0, hold_ts_s=None)
    assert camp.mpc_design(sc).period_of(sc.tracking) == 1.0
    assert make("robustness", **camp.options).mpc_design(sc) == camp.mpc_design(sc)  # as a worker has it
    rows = {r["controller"]: r for r in camp.run_case(camp.cases()[0])}
    assert rows["empc"]["status"] == "ok" and rows["empc"]["mpc_design"] == "Ts 1 s"
    assert rows["pid"]["mpc_design"] == ""
    default = make("robustness", cases=1, scenarios=["regulation"], controllers=["empc"])
    assert default.mpc_design(sc) == baselines.DEFAULT_DESIGN and default.options["mpc_design"] is None
    with pytest.raises(InvalidInputError, match="MPCDesign fields"):
        make("robustness", mpc_design={"horizont": 2})
    with pytest.raises(InvalidInputError, match="preview"):  # checked on the nominal rig's spec
        make("robustness", scenarios=["tracking"], mpc_design={"preview": "ramp", "horizon": 1})


def test_the_difference_voltage_weight_ends_the_push_limit_cycle():
    """Case 36 of the realistic spreads (seed 0: K_f 2.5 % above nominal): at the paper's 0.5 s hold
    and with the paper's weight on the difference voltage (r_diff 0.05) the push leaves pitch
    swinging into the stops (32 deg) with inputs that alternate from one hold to the next; 0.25
    holds it within 25 deg, and so does the default law (0.25 at a 0.25 s hold); the law's input
    weight is 0.05 on the sum voltage and 0.25 on the difference."""
    from heli_twin import baselines, scenarios
    from heli_twin.mpc_problems import regulation_spec
    from heli_twin.weights import DIFF, SUM

    sc = scenarios.get("interference")
    spec = baselines.mpc_spec(sc, HeliParams.profile("lab"))
    assert np.allclose(spec.R, 0.05 * SUM + 0.25 * DIFF) and np.allclose(spec.R @ [1, 1], [0.05, 0.05])
    tracking = baselines.mpc_spec(scenarios.get("tracking"), HeliParams.profile("lab"))
    assert np.allclose(tracking.R, 0.05 * np.eye(2))  # the tracking laws keep the paper's R on Delta u
    swing = {}
    for label, fields in (("0.05 at 0.5 s", {"r_diff": 0.05, "hold_ts_s": 0.5}),
                          ("0.25 at 0.5 s", {"hold_ts_s": 0.5}), ("default", None)):
        camp = make("robustness", cases=37, seed=0, spreads="realistic", scenarios=["interference"],
                    controllers=["empc"], mpc_design=fields)
        (row,) = camp.run_case(camp.cases()[36])
        assert row["status"] == "ok" and row["mpc_design"] == {
            "0.05 at 0.5 s": "Ts 0.5 s r_diff 0.05", "0.25 at 0.5 s": "Ts 0.5 s", "default": "default"}[label]
        swing[label] = row["p_max_abs_deg"]
    assert swing["0.05 at 0.5 s"] > 31.5 and swing["0.25 at 0.5 s"] < 25.0 and swing["default"] < 25.0, swing
    with pytest.raises(InvalidInputError, match="r_diff"):
        baselines.MPCDesign(r_diff=-1.0)
    for bad in (0.0, -0.25, True, "0.25"):
        with pytest.raises(InvalidInputError, match="hold_ts_s must be a sampling time"):
            baselines.MPCDesign(hold_ts_s=bad)
    with pytest.raises(InvalidInputError, match="r_diff is an option of the offset-free laws"):
        dataclasses.replace(baselines.MPCDesign.paper(), r_diff=0.1)  # refused, not ignored
    with pytest.raises(InvalidInputError, match="r_diff is an option of the offset-free laws"):
        regulation_spec(HeliParams.profile("lab"), r_diff=0.25)  # the paper's law keeps R = 0.05 I
