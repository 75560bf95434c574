"""The five commands of the README's quick start, and the rig files --params reads."""

import json

import pytest

from heli_twin.identify.logs import read_log
from heli_twin.params import HeliParams, load_rig, save_rig
from heli_twin.run import main

LAB = HeliParams.profile("lab")


@pytest.fixture(scope="module")
def identified(tmp_path_factory):
    """excite --simulate on a rig file of a heavier counterweight, then identify its log."""
    folder = tmp_path_factory.mktemp("identify")
    true = folder / "true.json"
    true.write_text(json.dumps({"m_w": 1.95, "k_f": 0.125, "motor_tau_s": 0.08}))  # a plain JSON over lab
    assert main(["excite", "--profile", "lab", "--simulate", "--params", str(true), "--duration", "40",
                 "--out", str(folder / "excite")]) == 0
    rig = folder / "rig.json"
    assert main(["identify", str(folder / "excite" / "log.csv"), "--profile", "lab", "--out", str(rig),
                 "--measured", "m_w=1.95", "--plot", str(folder / "fit.png")]) == 0
    return folder, load_rig(true), rig


def test_excite_writes_the_schedule_the_step_and_the_log(identified):
    folder, _, _ = identified
    ex = folder / "excite"
    assert (ex / "schedule.csv").stat().st_size > 0 and (ex / "excite_step.py").stat().st_size > 0
    log = read_log(ex / "log.csv")
    assert log.duration_s == pytest.approx(46.0, abs=0.01)  # 6 s of lift-off, 40 s of excitation


def test_identify_recovers_the_rig_file_it_was_simulated_from(identified, capsys):
    folder, true, rig_path = identified
    rig = load_rig(rig_path)
    assert rig.t_g == pytest.approx(true.t_g, rel=0.01)
    assert rig.k_f == pytest.approx(true.k_f, rel=0.01)
    assert rig.motor_tau_s == pytest.approx(true.motor_tau_s, rel=0.05)
    doc = json.loads(rig_path.read_text())
    t_g = doc["identification"]["estimates"]["T_g"]
    assert t_g["low"] < true.t_g < t_g["high"]
    assert (folder / "fit.png").stat().st_size > 10_000
    assert HeliParams.from_dict(rig.to_dict()) == rig  # the rig round-trips exactly


def test_the_step_the_rig_runs_gives_the_loops_voltages(identified):
    """excite_step.py (standalone, designed on lab) fed the logged angles of the heavier
    counterweight's rig gives the logged voltages, through the trim to that rig's T_g."""
    import importlib.util

    folder, true, _ = identified
    spec = importlib.util.spec_from_file_location("excite_step", folder / "excite" / "excite_step.py")
    step = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(step)
    log = read_log(folder / "excite" / "log.csv")
    for k in range(0, step.TRIM_K + 1500):
        v = step.step(k, log.angles[k])
        assert v == pytest.approx(tuple(log.volts[k]), abs=1e-6), k
    assert step.TRIM == pytest.approx(true.t_g / LAB.t_g * LAB.k_f / true.k_f, rel=0.13)  # the nearest


def test_every_command_runs_on_the_identified_rig(identified, tmp_path):
    _, _, rig = identified
    assert main(["regulation", "--params", str(rig), "--plant", "linear", "--duration", "5", "--no-video",
                 "--controller", "lqr", "--out", str(tmp_path), "--json", str(tmp_path / "m.json")]) == 0
    assert json.loads((tmp_path / "m.json").read_text())["profile"] == "rig.json"
    assert main(["fidelity", "--params", str(rig)]) == 0
    assert main(["export", "regulation", "--params", str(rig), "--out", str(tmp_path / "c")]) == 0
    header = (tmp_path / "c" / "empc_regulation.h").read_text()
    assert f"empc_regulation_V_OP {float.hex(load_rig(rig).v_op)}" in header  # designed on the rig


@pytest.mark.parametrize("content, message", [
    ({"m_f": -0.7}, "m_f must be > 0"),
    ({"m_w": 3.5}, "T_g = g (m_t L_a - m_w L_w) > 0"),
    ({"mass_of_the_moon": 1.0}, "unknown HeliParams field"),
])
def test_a_file_that_is_no_rig_is_refused_with_one_line(tmp_path, capsys, content, message):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(content))
    assert main(["fidelity", "--params", str(path)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_a_rig_file_edited_by_hand_fails_its_digest(tmp_path, capsys):
    path = save_rig(LAB.replace(m_w=1.9), tmp_path / "rig.json")
    assert load_rig(path) == LAB.replace(m_w=1.9)
    doc = json.loads(path.read_text())
    doc["params"]["m_w"] = 1.8
    path.write_text(json.dumps(doc))
    assert main(["fidelity", "--params", str(path)]) == 2
    assert "digest" in capsys.readouterr().err


def test_campaigns_take_the_rig_file_as_their_nominal(tmp_path):
    from heli_twin.campaigns import make
    from heli_twin.campaigns.cli import options
    from heli_twin.run import build_parser

    path = save_rig(LAB.replace(k_f=0.12), tmp_path / "rig.json")
    args = build_parser().parse_args(["campaign", "robustness", "--params", str(path), "--cases", "2"])
    campaign = make("robustness", **options(args))
    assert campaign.nominal == LAB.replace(k_f=0.12)


def test_bad_excite_and_identify_arguments_exit_2(tmp_path, capsys):
    assert main(["excite", "--duration", "5", "--out", str(tmp_path)]) == 2
    assert "at least 20 s" in capsys.readouterr().err
    assert main(["identify", str(tmp_path / "none.csv")]) == 2
    assert "no log at" in capsys.readouterr().err
    (tmp_path / "l.csv").write_text("t [s],V_f [V]\n0,1\n")
    assert main(["identify", str(tmp_path / "l.csv"), "--measured", "m_w"]) == 2
    assert "NAME=VALUE" in capsys.readouterr().err
