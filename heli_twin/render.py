"""Headless videos of a Trajectory (OSMesa offscreen rendering, EGL as the fallback).

The trajectory is replayed at real time: one frame every 1/fps seconds of
simulated time, the rig posed from the recorded state (and ADS offset), thrust
arrows scaled by the motor voltages, the push drawn while it acts, a translucent
ghost of the rig at the reference angles (when the reference moves, as in
tracking), and an overlay with time, eps, p, lambda, their references and both
voltages.  Every ``mujoco.Renderer`` is closed (a ``with`` block).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from controllers.errors import ArtifactError, InvalidInputError, RenderError
from heli_twin import gl
from heli_twin.params import HeliParams

WIDTH, HEIGHT, FPS = 640, 480, 30
ARROW_M_PER_V = 0.04  #: thrust arrow length per volt of motor voltage [m]
GHOST_RGBA = (0.25, 0.55, 1.0, 0.3)  #: colour of the reference ghost (translucent blue)
FORMATS = (".mp4", ".gif")


def check_backend(backend: str | None = None) -> str:
    """Select and check the OpenGL backend (clear error if its library is missing)."""
    return gl.choose(backend)


def _font():
    from PIL import ImageFont

    try:
        return ImageFont.truetype("DejaVuSansMono.ttf", 14)
    except OSError:
        return ImageFont.load_default()


class RigRenderer:
    """Poses the twin from recorded states and renders frames (use as a context manager)."""

    def __init__(self, params: HeliParams, width: int = WIDTH, height: int = HEIGHT,
                 camera: str = "fixed", backend: str | None = None) -> None:
        check_backend(backend)
        import mujoco

        from heli_twin.model import RigPose
        from heli_twin.studio import studio_model

        if width < 16 or height < 16:
            raise InvalidInputError(f"video size must be at least 16 x 16 pixels, got {width} x {height}")
        self.params = params
        # what drawing needs: a model (the scene dressed for a software rasterizer) and its data
        self.model = studio_model(params)
        self.data = mujoco.MjData(self.model)
        self._pose = RigPose(self.model)
        self.model.vis.global_.offwidth = max(int(self.model.vis.global_.offwidth), width)
        self.model.vis.global_.offheight = max(int(self.model.vis.global_.offheight), height)
        self.model.vis.quality.offsamples = 0  # multisampling costs most under OSMesa
        cam_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if cam_id < 0:
            names = [self.model.camera(i).name for i in range(self.model.ncam)]
            raise InvalidInputError(f"unknown camera {camera!r}; cameras: {', '.join(names)}")
        self.camera = camera
        try:
            self._renderer = mujoco.Renderer(self.model, height=height, width=width)
        except Exception as exc:  # the GL context could not be made
            raise RenderError(f"cannot create an offscreen {gl.choose(None)} context: {exc}") from None
        self._font = _font()
        self._mujoco = mujoco
        self._sites = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, s)
                       for s in ("thrust_front", "thrust_back")]
        self._body_site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "body")
        self._ghost_data = mujoco.MjData(self.model)
        self._ghost_option = mujoco.MjvOption()
        self._ghost_perturb = mujoco.MjvPerturb()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:
        r = getattr(self, "_renderer", None)
        if r is not None:
            r.close()
            self._renderer = None

    def pose(self, x: np.ndarray, ads_m: float = 0.0) -> None:
        """Pose the rig at [eps, p, lambda, ...] (rad) with the ADS carriage at ``ads_m`` (m)."""
        self._pose.pose(self.data, x, ads_m)

    def frame(self, x: np.ndarray, volts=(0.0, 0.0), ads_m: float = 0.0, push: np.ndarray | None = None,
              lines: list[str] | None = None, ghost: np.ndarray | None = None) -> np.ndarray:
        """One RGB frame (H x W x 3, uint8) of the rig at state ``x``; ``ghost`` [eps, p, lambda]
        (rad) also draws a translucent copy of the moving rig at those angles (the reference)."""
        self.pose(x, ads_m)
        r = self._renderer
        r.update_scene(self.data, camera=self.camera)
        scene = r.scene
        if ghost is not None:
            self._add_ghost(scene, ghost, ads_m)
        for site, v in zip(self._sites, volts):
            axis = self.data.site_xmat[site].reshape(3, 3)[:, 2]
            origin = self.data.site_xpos[site] + 0.025 * axis  # from the top of the shroud
            self._arrow(scene, origin, origin + axis * ARROW_M_PER_V * float(v),
                        (0.1, 0.8, 0.2, 1) if v >= 0 else (0.9, 0.2, 0.1, 1))
        if push is not None and np.any(push):
            origin = self.data.site_xpos[self._body_site]
            tq = np.asarray(push[3:], dtype=float)
            # the push as an arrow along the push torque's tangential direction at the body
            lever = origin - np.array([0.0, 0.0, self.data.site_xpos[self._body_site][2]])
            direction = np.cross(tq, lever)
            n = np.linalg.norm(direction)
            if n > 0:
                self._arrow(scene, origin - 0.25 * direction / n, origin, (1.0, 0.1, 0.9, 1), width=0.02)
        img = r.render()
        if lines:
            img = self._overlay(img, lines)
        return img

    def _add_ghost(self, scene, angles, ads_m: float) -> None:
        """Append the moving bodies' geoms, posed at ``angles``, in the ghost colour."""
        mj = self._mujoco
        self._pose.pose(self._ghost_data, angles, ads_m)
        first = scene.ngeom
        mj.mjv_addGeoms(self.model, self._ghost_data, self._ghost_option, self._ghost_perturb,
                        int(mj.mjtCatBit.mjCAT_DYNAMIC), scene)
        for i in range(first, scene.ngeom):
            scene.geoms[i].rgba[:] = GHOST_RGBA
            scene.geoms[i].segid = -1  # not selectable, and no second identity in the scene

    def _arrow(self, scene, start, end, rgba, width: float = 0.012) -> None:
        mj = self._mujoco
        if scene.ngeom >= scene.maxgeom or np.linalg.norm(end - start) < 1e-4:
            return
        g = scene.geoms[scene.ngeom]
        mj.mjv_initGeom(g, mj.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3), np.zeros(9),
                        np.asarray(rgba, dtype=np.float32))
        mj.mjv_connector(g, mj.mjtGeom.mjGEOM_ARROW, width, np.asarray(start, float), np.asarray(end, float))
        scene.ngeom += 1

    def _overlay(self, img: np.ndarray, lines: list[str]) -> np.ndarray:
        """The text box drawn into ``img`` (only the box goes through PIL, not the whole frame)."""
        from PIL import Image, ImageDraw

        h = 17
        box_h, box_w = min(5 + h * len(lines), img.shape[0] - 4), min(297, img.shape[1] - 4)
        pil = Image.new("RGB", (box_w, box_h), (0, 0, 0))
        draw = ImageDraw.Draw(pil)
        for i, text in enumerate(lines):
            draw.text((5, 2 + h * i), text, fill=(255, 255, 255), font=self._font)
        out = np.array(img)  # the renderer's buffer is reused by the next frame
        out[4:4 + box_h, 4:4 + box_w] = np.asarray(pil)
        return out


def _push_at(traj, t: float) -> np.ndarray | None:
    """The push wrench to draw at time ``t`` (while it acts and 0.3 s after), from the scenario."""
    push = traj.scenario.push if traj.scenario is not None else None
    if push is not None and push.start_s <= t < push.start_s + push.duration_s + 0.3 \
            and push.start_s < traj.duration_s:
        return push.wrench
    return None


def _rig_params(traj) -> HeliParams:
    """The rig a trajectory was recorded on (its stored HeliParams)."""
    if traj.params is None:
        raise InvalidInputError("this trajectory carries no rig (Trajectory.params is None); record it "
                                "with loop.run or give params=HeliParams(...)")
    return traj.params


def _draws_ghost(traj, ghost: bool | None) -> bool:
    """``ghost`` if given, else whether the reference of ``traj`` changes (tracking)."""
    if ghost is not None:
        return bool(ghost)
    ref = np.asarray(traj.ref, dtype=float)
    return bool(len(ref) and np.ptp(ref, axis=0).max() > 1e-9)


def _frame_at(rr: RigRenderer, traj, t: float, title: str, has_ads: bool,
              ghost: bool = False) -> np.ndarray:
    """The frame of ``traj`` at simulated time ``t`` (the last sample at or before it)."""
    i = min(int(np.searchsorted(traj.t, t + 1e-12, side="right") - 1), len(traj.t) - 1)
    x, ref, v = traj.x[i], traj.ref[i], traj.volts[i]
    deg = np.degrees
    lines = [f"{title}  t = {t:6.2f} s",
             f"eps {deg(x[0]):7.2f} deg  ref {deg(ref[0]):6.1f}",
             f"p   {deg(x[1]):7.2f} deg",
             f"lam {deg(x[2]):7.2f} deg  ref {deg(ref[2]):6.1f}",
             f"V_f {v[0]:6.2f} V   V_b {v[1]:6.2f} V"]
    push = _push_at(traj, t)
    if push is not None:
        lines.append("PUSH")
    if has_ads:
        lines.append(f"ADS {traj.ads[i] * 100:6.2f} cm")
    return rr.frame(x, v, float(traj.ads[i]), push, lines, ghost=ref[:3] if ghost else None)


def frames(traj, fps: int = FPS, width: int = WIDTH, height: int = HEIGHT, camera: str = "fixed",
           backend: str | None = None, title: str = "", ghost: bool | None = None):
    """Yield the video frames of ``traj`` (one per 1/fps s of simulated time); ``ghost`` draws
    the reference as a translucent rig (default: when the reference moves)."""
    if fps <= 0 or not math.isfinite(fps):
        raise InvalidInputError(f"fps must be a positive number, got {fps!r}")
    n = max(1, int(math.floor(traj.duration_s * fps + 1e-9)))
    has_ads = _rig_params(traj).ads_installed
    ghost = _draws_ghost(traj, ghost)
    with RigRenderer(_rig_params(traj), width, height, camera, backend) as rr:
        for k in range(n):
            yield _frame_at(rr, traj, k / fps, title, has_ads, ghost)


def video(traj, path: str | Path, *, fps: int = FPS, width: int = WIDTH, height: int = HEIGHT,
          camera: str = "fixed", backend: str | None = None, side_by_side=None,
          poster: str | Path | None = None, poster_frame: int | None = None,
          ghost: bool | None = None) -> Path:
    """Write ``traj`` as MP4 (H.264) or GIF at ``path``; ``side_by_side`` another Trajectory
    (the two are rendered next to each other); ``poster`` also saves one frame as PNG (by default
    the middle one); ``ghost`` draws the reference as a translucent rig (default: when the
    reference moves, as in tracking)."""
    import imageio.v2 as imageio

    path = Path(path)
    if path.suffix not in FORMATS:
        raise InvalidInputError(f"video format must be one of {FORMATS}, got {path.suffix!r}")
    check_backend(backend)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "wb"):
            pass
    except OSError as exc:
        raise ArtifactError(f"cannot write the video to {path}: {exc.strerror}") from None
    title = str(traj.meta.get("controller", "")).upper()
    streams = [frames(traj, fps, width, height, camera, backend, title, ghost)]
    if side_by_side is not None:
        streams.append(frames(side_by_side, fps, width, height, camera, backend,
                              str(side_by_side.meta.get("controller", "")).upper(), ghost))
    if path.suffix == ".mp4":
        # x264's veryfast preset: a third of the medium preset's encoding time at this size, the
        # same quality target (the files are ~20 % larger)
        writer = imageio.get_writer(path, fps=fps, codec="libx264", quality=7, macro_block_size=8,
                                    ffmpeg_log_level="error", pixelformat="yuv420p",
                                    output_params=["-preset", "veryfast"])
    else:
        writer = imageio.get_writer(path, mode="I", duration=1000.0 / fps, loop=0)
    poster_at = poster_frame if poster_frame is not None else int(traj.duration_s * fps) // 2
    with writer:
        for count, parts in enumerate(zip(*streams)):
            img = np.concatenate(parts, axis=1) if len(parts) > 1 else parts[0]
            writer.append_data(img)
            if poster is not None and count == poster_at:
                Path(poster).parent.mkdir(parents=True, exist_ok=True)
                imageio.imwrite(poster, img)
    return path


def poster(traj, path: str | Path, t: float | None = None, *, width: int = WIDTH, height: int = HEIGHT,
           camera: str = "fixed", backend: str | None = None, title: str = "",
           ghost: bool | None = None) -> Path:
    """One PNG frame of ``traj`` at time ``t`` (default: middle), rendered on its own; ``ghost``
    as for :func:`video`."""
    import imageio.v2 as imageio

    path = Path(path)
    t = float(traj.t[len(traj.t) // 2]) if t is None else float(t)
    if not 0.0 <= t < traj.duration_s:
        raise InvalidInputError(f"t={t} s is outside the trajectory (0 to {traj.duration_s:g} s)")
    with RigRenderer(_rig_params(traj), width, height, camera, backend) as rr:
        img = _frame_at(rr, traj, t, title, _rig_params(traj).ads_installed, _draws_ghost(traj, ghost))
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        imageio.imwrite(path, img)
    except OSError as exc:
        raise ArtifactError(f"cannot write the poster to {path}: {exc.strerror}") from None
    return path
