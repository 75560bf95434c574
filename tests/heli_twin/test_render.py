"""Rendering, run for real: OSMesa (make test installs libosmesa6) and EGL, each in its own
process because MuJoCo fixes the backend at import."""

import json
import os
import subprocess
import sys
import textwrap

import pytest

SCRIPT = textwrap.dedent("""
    import json, sys, numpy as np
    import imageio.v3 as iio
    from heli_twin import render, loop, scenarios, baselines
    out = {"backend": render.check_backend(None)}
    p = render.RigRenderer(render.HeliParams.profile("paper"))
    with p as rr:
        a = rr.frame(np.zeros(6), (3.9, 3.9))
        b = rr.frame(np.zeros(6), (3.9, 3.9))
        c = rr.frame(np.radians([20, 10, 40, 0, 0, 0]), (3.9, 3.9))
        bare = rr.frame(np.radians([-10, 5, 0, 0, 0, 0]))
        ghost = rr.frame(np.radians([-10, 5, 0, 0, 0, 0]), ghost=np.radians([10, 0, 30]))
        # the reference: MuJoCo's own pipeline (mj_forward poses bodies and cameras) at that pose
        import mujoco
        from heli_twin.model import paper_state_index
        d = mujoco.MjData(rr.model)
        d.qpos[paper_state_index(rr.model)[0]] = np.radians([-10, 5, 0])
        mujoco.mj_forward(rr.model, d)
        with mujoco.Renderer(rr.model, height=480, width=640) as plain:
            plain.update_scene(d, camera="fixed")
            truth = plain.render().copy()
    out["vs_mujoco"] = float(np.abs(bare.astype(int) - truth.astype(int)).mean())
    diff = np.abs(ghost.astype(int) - bare.astype(int)).sum(axis=2) > 30
    out["ghost_px"] = int(diff.sum())
    ys, xs = np.nonzero(diff)
    out["ghost_box"] = [int(xs.min()), int(xs.max()), int(ys.min()), int(ys.max())] if diff.any() else []
    out["spread"] = float(a.std())
    out["same"] = bool(np.array_equal(a, b))
    out["moved"] = float(np.abs(a.astype(int) - c.astype(int)).mean())
    out["shape"] = list(a.shape)
    sc = scenarios.get("regulation")
    traj = loop.run(sc, baselines.make("empc", sc), plant="linear", duration_s=2.0)
    path = render.video(traj, sys.argv[1], fps=15, width=320, height=240)
    frames = iio.imread(path, plugin="pyav") if False else None
    import imageio.v2 as imageio
    rd = imageio.get_reader(path)
    meta = rd.get_meta_data()
    n = sum(1 for _ in rd)
    first = rd.get_data(0)
    rd.close()
    out.update(frames=n, fps=meta["fps"], size=list(first.shape))
    print("RESULT" + json.dumps(out))
""")


def _run(backend, tmp_path):
    env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
    proc = subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path / f"v_{backend}.mp4")], env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    line = [x for x in proc.stdout.splitlines() if x.startswith("RESULT")][-1]
    return json.loads(line[len("RESULT"):])


@pytest.mark.parametrize("backend", ["osmesa", "egl"])
def test_frames_and_video(backend, tmp_path):
    res = _run(backend, tmp_path)
    assert res["backend"] == backend
    assert res["shape"] == [480, 640, 3]
    assert res["spread"] > 20  # not a blank frame
    assert res["same"]  # the same state renders the same frame twice
    assert res["moved"] > 2  # moving the arm changes the frame
    # framed by the scene's camera exactly as MuJoCo's own pipeline frames it (cameras posed)
    assert res["vs_mujoco"] < 0.5
    # the reference ghost is drawn, and inside the picture: not a sliver at an edge
    assert res["ghost_px"] > 2000
    x0, x1, y0, y1 = res["ghost_box"]
    assert x1 - x0 > 200 and 0 < x0 and x1 < 639 and y0 > 0
    assert res["frames"] == 30 and res["fps"] == 15 and res["size"] == [240, 320, 3]


def test_unwritable_path_and_unknown_backend(tmp_path):
    import numpy as np

    from controllers.errors import ArtifactError, UnknownNameError
    from heli_twin import gl, render
    from heli_twin.trajectory import Trajectory

    traj = Trajectory(np.arange(3) * 0.1, np.zeros((3, 6)), np.zeros((3, 3)), np.zeros((3, 2)),
                      np.zeros((3, 2)), np.zeros(3), np.zeros(1, dtype=np.int64), {},
                      params=render.HeliParams.profile("paper"))
    blocker = tmp_path / "f"
    blocker.write_text("x")
    with pytest.raises(ArtifactError, match="cannot write"):
        render.video(traj, blocker / "x" / "v.mp4")
    with pytest.raises(UnknownNameError, match="osmesa"):
        gl.choose("vulkan")
    with pytest.raises(ValueError, match="format"):
        render.video(traj, tmp_path / "v.avi")


def test_poster_is_one_frame_at_the_given_time(tmp_path):
    import imageio.v2 as imageio
    import numpy as np

    from heli_twin import render
    from heli_twin.trajectory import Trajectory

    t = np.arange(20) * 0.1
    x = np.zeros((20, 6))
    x[10:, 0] = np.radians(20.0)  # the arm rises at t = 1 s
    traj = Trajectory(t, x, np.zeros((20, 3)), np.zeros((20, 2)), np.full((20, 2), 3.9), np.zeros(20),
                      np.zeros(1, dtype=np.int64), {}, params=render.HeliParams.profile("paper"))
    before = imageio.imread(render.poster(traj, tmp_path / "a.png", t=0.5, width=320, height=240))
    after = imageio.imread(render.poster(traj, tmp_path / "b.png", t=1.5, width=320, height=240))
    assert before.shape == (240, 320, 3)
    assert np.abs(before.astype(int) - after.astype(int)).mean() > 0.5  # identical frames: 0
    with pytest.raises(ValueError, match="outside the trajectory"):
        render.poster(traj, tmp_path / "c.png", t=5.0)


def _frame_of(traj, t):
    from heli_twin import render

    with render.RigRenderer(render._rig_params(traj), 320, 240) as rr:
        return render._frame_at(rr, traj, t, "", render._rig_params(traj).ads_installed).astype(int)


def test_the_rig_of_the_trajectory_is_drawn():
    """A custom rig (a lighter counterweight) is drawn as itself, not as `paper`, and a 10 s ADS run
    (the ADS starts at 20 s) still shows its carriage: both come from Trajectory.params."""
    import numpy as np

    from heli_twin import baselines, loop, scenarios
    from heli_twin.params import HeliParams

    sc = scenarios.get("regulation")
    paper = loop.run(sc, baselines.make("pid", sc), plant="linear", duration_s=1.0)
    light = loop.run(sc, baselines.make("pid", sc), plant="linear",
                     profile=HeliParams.profile("paper", m_w=1.2), duration_s=1.0)
    same_state = light.__class__(**{**light.__dict__, "x": paper.x})  # only the rig differs
    assert np.abs(_frame_of(paper, 0.5) - _frame_of(same_state, 0.5)).mean() > 0.05
    ads = scenarios.get("ads")
    short = loop.run(ads, baselines.make("pid", ads), plant="linear", duration_s=10.0)
    assert short.params.ads_installed and not np.any(short.ads)
    bare = short.__class__(**{**short.__dict__, "params": short.params.replace(ads_installed=False)})
    assert np.abs(_frame_of(short, 5.0) - _frame_of(bare, 5.0)).mean() > 0.05
