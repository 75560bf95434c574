"""The scene the videos are drawn in: the twin's scene, dressed for a software rasterizer.

Under OSMesa (llvmpipe) texture sampling costs more than the geometry: with the gradient
skybox and the checkered table of ``models/heli3dof/scene.xml`` a bare 640 x 480 frame renders
at 142 frames/s, without them at 184 (88 against 132 on a loaded machine).  The videos
therefore draw the table in a flat colour with a grid of thin boxes and two flat walls behind
it (186 frames/s), which keeps the floor's depth cues.  Only the renderer's model is dressed:
the simulated model keeps the scene as it is (static geoms cost every physics step), and so
does the interactive viewer.
"""

from __future__ import annotations

import copy

import mujoco

from heli_twin.model import load_spec
from heli_twin.params import HeliParams

TABLE_RGBA = (0.55, 0.45, 0.35, 1.0)
GRID_RGBA = (0.75, 0.72, 0.68, 1.0)
WALL_RGBA = (0.25, 0.35, 0.45, 1.0)
GRID_STEP_M = 0.25  #: spacing of the table's grid lines [m]
HALF_SIZE_M = 1.5  #: half the side of the table (the scene's plane) [m]

_MODELS: dict = {}  #: params -> compiled dressed model


def dress(spec: mujoco.MjSpec) -> None:
    """Swap the skybox and the table texture for flat colours, a grid and two walls."""
    for tex in list(spec.textures):
        if tex.type == mujoco.mjtTexture.mjTEXTURE_SKYBOX:
            spec.delete(tex)
    table = spec.material("tabletop")
    table.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = ""
    table.rgba = TABLE_RGBA
    world = spec.worldbody
    n = int(HALF_SIZE_M / GRID_STEP_M)
    for k in range(-n, n + 1):
        c = k * GRID_STEP_M
        for size, pos in (([HALF_SIZE_M, 0.003, 0.0005], [0.0, c, 0.0006]),
                          ([0.003, HALF_SIZE_M, 0.0005], [c, 0.0, 0.0006])):
            _visual(world.add_geom(), mujoco.mjtGeom.mjGEOM_BOX, size, pos, GRID_RGBA)
    for pos, euler in (([0.0, HALF_SIZE_M, HALF_SIZE_M], [1.5707963, 0.0, 0.0]),
                       ([-HALF_SIZE_M, 0.0, HALF_SIZE_M], [0.0, 1.5707963, 0.0])):
        wall = world.add_geom()
        _visual(wall, mujoco.mjtGeom.mjGEOM_PLANE, [HALF_SIZE_M, HALF_SIZE_M, 0.05], pos, WALL_RGBA)
        wall.alt.type = mujoco.mjtOrientation.mjORIENTATION_EULER
        wall.alt.euler = euler


def _visual(geom, kind, size, pos, rgba) -> None:
    geom.type, geom.size, geom.pos, geom.rgba = kind, size, pos, rgba
    geom.contype = geom.conaffinity = 0  # drawn only


def studio_model(params: HeliParams) -> mujoco.MjModel:
    """The dressed scene compiled for ``params`` (a copy of this process's compiled one)."""
    model = _MODELS.get(params)
    if model is None:
        spec = load_spec(params)
        dress(spec)
        model = _MODELS[params] = spec.compile()
    return copy.copy(model)
