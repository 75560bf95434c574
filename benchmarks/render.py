"""Offscreen rendering speed at 640 x 480 for OSMesa and for EGL: our frames (posed rig, thrust
arrows, overlay) per second as a ratio to a bare ``Renderer.render()`` of the same scene in the
same process, and a 60 s experiment to MP4 as a real-time factor.

Each backend runs in its own process: MuJoCo fixes the OpenGL backend at import.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

SCRIPT = textwrap.dedent("""
    import json, sys, time, tempfile, warnings
    import numpy as np
    from heli_twin import render, loop, scenarios, baselines
    warnings.simplefilter("ignore")
    out = {}
    with render.RigRenderer(render.HeliParams.profile("paper")) as rr:
        rr.frame(np.zeros(6), (3.9, 3.9), lines=["warm-up"])
        n = 150
        t0 = time.perf_counter()
        for k in range(n):
            rr.frame(np.radians([10 * np.sin(k / 20), 5, k, 0, 0, 0]), (3.9, 3.9), lines=["t"])
        out["fps"] = n / (time.perf_counter() - t0)
        r = rr._renderer
        t0 = time.perf_counter()
        for k in range(n):
            r.update_scene(rr.data, camera=rr.camera)
            r.render()
        out["bare_fps"] = n / (time.perf_counter() - t0)
    # the scene as models/heli3dof/scene.xml draws it (skybox, checkered table): what the videos
    # cost before heli_twin.studio dressed them
    import mujoco
    from heli_twin.model import compile_model
    m = compile_model(render.HeliParams.profile("paper"))
    m.vis.quality.offsamples = 0
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    with mujoco.Renderer(m, height=480, width=640) as r:
        r.update_scene(d, camera="fixed")
        r.render()
        t0 = time.perf_counter()
        for k in range(n):
            r.update_scene(d, camera="fixed")
            r.render()
        out["textured_fps"] = n / (time.perf_counter() - t0)
    if sys.argv[1] == "video":
        sc = scenarios.get("regulation")
        traj = loop.run(sc, baselines.make("empc", sc), plant="twin", duration_s=60.0)
        render.video(traj, tempfile.mkdtemp() + "/warm.mp4", fps=5)  # load ffmpeg outside the timing
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            render.video(traj, d + "/r.mp4")
            out["video_s"] = time.perf_counter() - t0
    print("RESULT" + json.dumps(out))
""")


def _run(backend: str, what: str) -> dict | None:
    env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
    proc = subprocess.run([sys.executable, "-c", SCRIPT, what], env=env, capture_output=True, text=True)
    lines = [x for x in proc.stdout.splitlines() if x.startswith("RESULT")]
    if proc.returncode != 0 or not lines:
        print(f"  {backend}: failed: {proc.stderr.strip().splitlines()[-1:]}")
        return None
    return json.loads(lines[-1][len("RESULT"):])


def main() -> None:
    for backend in ("osmesa", "egl"):
        res = _run(backend, "video" if backend == "osmesa" else "frames")
        if res is None:
            continue
        ratio = res["fps"] / res["bare_fps"]
        line = (f"render[{backend}] 640x480: {res['fps']:6.1f} frames/s = {ratio:4.2f}x a "
                f"bare Renderer.render() ({res['bare_fps']:.1f}/s, same run); "
                f"{res['fps'] / res['textured_fps']:4.2f}x a bare render of the textured scene.xml "
                f"({res['textured_fps']:.1f}/s)")
        if "video_s" in res:
            line += (f"; 60 s regulation to MP4 (1800 frames) in {res['video_s']:.1f} s = "
                     f"{60.0 / res['video_s']:.1f}x real time")
        print(line, flush=True)
