import json

from heli_twin.run import main


def test_scenario_run_writes_plot_and_json(tmp_path, capsys):
    out = tmp_path / "r"
    rc = main(["regulation", "--controller", "pid", "--plant", "linear", "--duration", "3",
               "--no-video", "--out", str(out), "--json", str(out / "m.json")])
    assert rc == 0
    m = json.loads((out / "m.json").read_text())
    assert m["scenario"] == "regulation" and m["controller"] == "pid" and m["plant"] == "linear"
    for axis in ("elevation", "pitch", "travel"):
        assert set(m["axes"][axis]) == {"overshoot_deg", "settling_time_s", "max_offset_deg", "iae",
                                          "late_offset_deg", "rms_error_deg", "steps"}
    assert {"u_peak_abs_V", "clip_count", "constraint_violations", "controller_time_us", "sim_time_s",
            "wall_time_s"} <= set(m)
    assert (out / "regulation_pid.png").stat().st_size > 10_000


def _fails_cleanly(argv, capsys, *needles):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("\n") == 1
    for n in needles:
        assert n in err, err


def test_bad_inputs_exit_2_before_simulating(tmp_path, capsys):
    _fails_cleanly(["hover"], capsys, "regulation", "tracking", "all")
    _fails_cleanly(["regulation", "--controller", "fuzzy"], capsys, "empc", "pid")
    _fails_cleanly(["regulation", "--plant", "rig"], capsys, "linear", "twin")
    _fails_cleanly(["regulation", "--duration", "0", "--no-video"], capsys, "positive")
    _fails_cleanly(["regulation", "--duration", "nan", "--no-video"], capsys, "positive")
    blocker = tmp_path / "file"
    blocker.write_text("x")
    _fails_cleanly(["regulation", "--no-video", "--out", str(blocker / "sub")], capsys, "cannot write")
    _fails_cleanly(["regulation", "--gl", "vulkan"], capsys, "osmesa")


def test_video_options_and_gif(tmp_path, capsys):
    import imageio.v2 as imageio

    out = tmp_path / "v"
    assert main(["regulation", "--plant", "linear", "--duration", "1", "--fps", "10", "--size", "160x120",
                 "--out", str(out)]) == 0
    rd = imageio.get_reader(out / "regulation_empc.mp4")
    frames = [f for f in rd]
    assert len(frames) == 10 and frames[0].shape == (120, 160, 3)
    assert main(["regulation", "--plant", "linear", "--duration", "0.5", "--fps", "8", "--size", "96x64",
                 "--gif", "--camera", "follow", "--out", str(out)]) == 0
    assert (out / "regulation_empc.gif").stat().st_size > 1000


def test_bad_video_options_exit_2(capsys):
    _fails_cleanly(["regulation", "--size", "big"], capsys, "WIDTHxHEIGHT")
    _fails_cleanly(["regulation", "--fps", "0"], capsys, "--fps")
    _fails_cleanly(["regulation", "--camera", "drone"], capsys, "follow")


def test_gl_option_takes_effect_in_a_fresh_process(tmp_path):
    """--gl picks the backend before mujoco is imported (a fresh process, as a user runs it)."""
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    for backend in ("egl", "osmesa"):
        proc = subprocess.run([sys.executable, "-m", "heli_twin.run", "regulation", "--gl", backend,
                               "--plant", "linear", "--duration", "0.5", "--fps", "4", "--size", "64x48",
                               "--out", str(tmp_path / backend)], env=env, capture_output=True, text=True,
                              timeout=300)
        assert proc.returncode == 0, proc.stderr[-1000:]
        assert (tmp_path / backend / "regulation_empc.mp4").stat().st_size > 0


def test_design_flags_run_a_preview_law_and_refuse_bad_combinations(tmp_path, capsys):
    out = tmp_path / "p"
    assert main(["tracking", "--profile", "lab", "--preview", "--duration", "3", "--no-video",
                 "--out", str(out), "--json", str(out / "m.json")]) == 0
    m = json.loads((out / "m.json").read_text())
    assert m["axes"]["travel"]["rms_error_deg"] > 0
    capsys.readouterr()
    for argv, message in ((["regulation", "--preview"], "option of the tracking laws"),
                          (["tracking", "--blocks", "1,2", "--horizon", "4"], "must sum to N"),
                          (["tracking", "--design", "paper", "--preview"], "offset-free laws"),
                          (["tracking", "--blocks", "1,x"], "whole numbers"),
                          (["tracking", "--ts", "-1"], "positive number of seconds"),
                          (["tracking", "--block-offsets"], "needs --blocks"),
                          (["tracking", "--blocks", "2,4", "--block-offsets"], "first is one stage"),
                          (["tracking", "--horizon", "4", "--constraint-horizon", "5"],
                           "longer than the horizon"),
                          (["tracking", "--constraint-horizon", "0"], "whole number of stages"),
                          (["regulation", "--design", "paper", "--r-diff", "0.1"], "paper's R = 0.05 I"),
                          (["regulation", "--r-diff", "0"], "r_diff must be a weight > 0")):
        assert main([*argv, "--no-video", "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and message in err, err
