"""Offscreen rendering speed: frames per second at 640 x 480 for OSMesa and for EGL, and the
wall time to render a 60 s experiment to MP4 (target >= 30 frames/s on 2 cores, no GPU).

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
    if sys.argv[1] == "video":
        sc = scenarios.get("regulation")
        traj = loop.run(sc, baselines.make("empc", sc), plant="twin", duration_s=60.0)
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
        line = f"render[{backend}] 640x480: {res['fps']:6.1f} frames/s (target 30: " \
               f"{'met' if res['fps'] >= 30 else 'NOT met'})"
        if "video_s" in res:
            line += f"; 60 s regulation to MP4 (1800 frames): {res['video_s']:.1f} s wall"
        print(line, flush=True)
