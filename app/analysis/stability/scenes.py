"""Synthetic scenes and G-buffer poison for the extreme cases."""

from __future__ import annotations

import math

import numpy as np

from app.camera import Camera
from app.scene import Mesh, Scene
from app.synthetic import box, make_scene, wall_on_floor

# --- scenes ----------------------------------------------------------------------------------


def empty_scene() -> Scene:
    return Scene(None, "empty", [], [], np.zeros((2, 3)))


def room() -> tuple[Scene, Camera]:
    """A closed 6 × 3 × 6 m box seen from inside (its faces point outwards)."""
    scene = make_scene([box((-3, 0, -3), (3, 3, 3), "room")], "room")
    cam = Camera((0.5, 1.5, 0.5), (-3.0, 0.2, -3.0), fov_y=70.0, near=0.05, far=50.0)
    return scene, cam


def bad_vertices() -> tuple[Scene, Scene, Camera]:
    """The wall-on-floor scene plus a mesh of degenerate and NaN/Inf/huge triangles (built
    straight into Mesh objects; the glTF loader would drop the NaN ones), and the clean scene.
    """
    clean, cam = wall_on_floor()
    nan, inf = float("nan"), float("inf")
    tris = [
        [(1, 0.5, 0), (1, 0.5, 0), (1, 0.5, 0)],  # a point
        [(0.5, 0.2, 0.5), (1.5, 0.2, 0.5), (2.5, 0.2, 0.5)],  # collinear: zero area
        [(1, 1, 1), (2, 1, 1), (nan, 1, 1)],  # one NaN coordinate
        [(1, 1, -1), (2, 1, -1), (1.5, inf, -1)],  # +Inf
        [(0.5, 0.5, 0.5), (-inf, 0.5, 0.5), (0.5, 0.5, inf)],  # ±Inf
        [(nan, nan, nan)] * 3,
    ]
    pos = np.array(tris, np.float32).reshape(-1, 3)
    with np.errstate(invalid="ignore"):
        nrm = np.tile(np.array([0.0, 0.0, 1.0], np.float32), (len(pos), 1))
    nrm[6:9] = np.nan  # NaN normals on the NaN-coordinate triangle
    idx = np.arange(len(pos), dtype=np.uint32).reshape(-1, 3)
    bad = Mesh("bad", pos, nrm, idx, None, None, True)
    dirty = Scene(None, "bad-vertices", [*clean.meshes, bad], [], clean.bounds)
    return dirty, clean, cam


def huge_triangle() -> tuple[Scene, Camera]:
    """The wall-on-floor scene under two 'ceilings': a triangle reaching 1e6 m at y = 5 m and
    one reaching 1e30 m at y = 6 m. (llvmpipe draws the first; of the second it draws only a
    stray row of points some 1e23 m away at the horizon: float32 clipping at w ≈ 1e30.)"""
    clean, _ = wall_on_floor()
    pos = np.array(
        [
            (-1e6, 5, -1e6),
            (1e6, 5, -1e6),
            (0, 5, 1e6),
            (-1e30, 6, -1e30),
            (1e30, 6, -1e30),
            (0, 6, 1e30),
        ],
        np.float32,
    )
    nrm = np.tile(np.array([0.0, -1.0, 0.0], np.float32), (6, 1))
    idx = np.array([(0, 2, 1), (3, 5, 4)], np.uint32)
    ceiling = Mesh("ceilings", pos, nrm, idx, None, None, True)
    cam = Camera((3.0, 2.0, 3.0), (0.5, 2.2, -0.5), fov_y=80.0, near=0.05, far=100.0)
    return Scene(None, "huge-triangle", [*clean.meshes, ceiling], [], clean.bounds), cam


def poison_gbuffer(gbuffer) -> None:
    """Overwrite texels of the camera-space position/normal with NaN, ±Inf and 1e37, w = 1:
    what a driver that rasterised a NaN vertex, or a broken depth reconstruction, would leave.
    A third of the rows in the middle band of the frame, every 7th pixel."""
    pos, nrm = gbuffer.camera_space()  # the G-buffer stores z and the normal only
    h, w, _ = pos.shape
    ys, xs = np.mgrid[0:h, 0:w]
    band = (ys > h // 3) & (ys < 2 * h // 3)
    values = np.array([np.nan, np.inf, -np.inf, 1e37, -1e37], np.float32)
    pick = band & ((xs + 3 * ys) % 7 == 0)
    k = ((xs + ys) % len(values))[pick]
    for c in range(3):
        pos[..., c][pick] = values[(k + c) % len(values)]
    pos[..., 3][pick] = 1.0
    npick = band & ((xs + 5 * ys) % 11 == 0)
    nrm[..., :3][npick] = np.array([np.nan, 0.0, np.inf], np.float32)
    gbuffer.write_camera_space(pos, nrm)


def near_plane_scene() -> tuple[Scene, Camera]:
    """Floor and a tall wall; the camera 5 mm above the floor with a 1 cm near plane, so the
    floor crosses the near plane at the bottom of the frame and the wall fills the top."""
    floor = box((-20, -0.5, -20), (20, 0, 20), "floor")
    wall = box((-0.5, 0, -20), (0.0, 10.0, 20), "wall")
    scene = make_scene([floor, wall], "near-plane")
    cam = Camera((0.6, 0.005, 0.0), (0.0, 0.12, 0.0), fov_y=60.0, near=0.01, far=100.0)
    return scene, cam


def tilt_cameras(elevations=(10, 25, 40, 55, 70), distance=3.0) -> list[Camera]:
    """Cameras on an arc over the crease point (0, 0, 0) of :func:`wall_on_floor`, at
    azimuth 35° from the wall's normal, tilting from grazing to almost straight down."""
    cams = []
    az = math.radians(35.0)
    for e in elevations:
        el = math.radians(e)
        pos = (
            distance * math.cos(el) * math.cos(az),
            distance * math.sin(el),
            distance * math.cos(el) * math.sin(az),
        )
        cams.append(Camera(pos, (0.25, 0.0, 0.0), fov_y=50.0, near=0.05, far=100.0, name=f"{e}°"))
    return cams
