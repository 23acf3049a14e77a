"""Perspective cameras: look-at, projection, fit-to-bounds, guard-band widening (numpy only).

Conventions (docs/algorithms.md §0): camera space is right-handed, the camera looks down −z, +y is
up; a visible point has z_C < 0 and distance d = −z_C. Matrices are numpy (4, 4) float64 in
row-major maths convention (``p_clip = P @ V @ p_world``); transpose when uploading to GLSL.

The look-at and projection matrices are pyrr's (``pyrr.matrix44``), transposed: pyrr writes
them for row vectors (``p @ M``), the transpose of the column-vector matrices used here.
tests/test_camera.py pins both against the analytic OpenGL matrices.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from pyrr import matrix44

UP = np.array([0.0, 1.0, 0.0])


@dataclass(frozen=True)
class Camera:
    """A pinhole camera. ``fov_y`` is the vertical field of view in degrees; ``near``/``far``
    in metres (``far = inf`` selects an infinite far plane)."""

    position: tuple[float, float, float]
    target: tuple[float, float, float]
    fov_y: float = 45.0
    near: float = 0.05
    far: float = 500.0
    up: tuple[float, float, float] = (0.0, 1.0, 0.0)
    name: str = ""

    def view_matrix(self) -> np.ndarray:
        """World → camera (4, 4): camera at the origin looking down −z."""
        return look_at(np.asarray(self.position), np.asarray(self.target), np.asarray(self.up))

    def with_clip(self, near: float, far: float) -> Camera:
        return replace(self, near=near, far=far)


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray = UP) -> np.ndarray:
    """World → camera (4, 4) for an eye looking at ``target``: rows s, u, −f (side, up,
    forward) and the translation −R·eye (``gluLookAt``)."""
    eye = np.asarray(eye, dtype=np.float64)
    target = np.asarray(target, dtype=np.float64)
    f = target - eye
    n = np.linalg.norm(f)
    if not np.isfinite(n) or n == 0.0:
        raise ValueError("camera: look-at target coincides with the eye position")
    f /= n
    up = np.asarray(up, dtype=np.float64)
    if abs(float(np.dot(f, up / np.linalg.norm(up)))) > 0.999999:
        # Looking straight up or down: any perpendicular up vector will do.
        up = np.array([0.0, 0.0, -1.0]) if f[1] < 0 else np.array([0.0, 0.0, 1.0])
    return matrix44.create_look_at(eye, target, up, dtype=np.float64).T


def perspective(
    fov_y_deg: float, aspect: float, near: float, far: float, widen: tuple[float, float] = (1, 1)
) -> np.ndarray:
    """OpenGL projection (4, 4). ``widen`` = (sx, sy) ≥ 1 enlarges the frustum's half-extents
    by those factors, used for the guard band so the inner pixels keep their exact rays."""
    top = near * math.tan(math.radians(fov_y_deg) / 2.0)
    right = top * aspect * widen[0]
    top *= widen[1]
    # pyrr has no infinite far plane (its -(f+n)/(f-n) is nan at f = inf): build the matrix
    # with any finite far plane and put in the limit f → inf of the depth row ourselves.
    finite_far = 2.0 * near if math.isinf(far) else far
    m = matrix44.create_perspective_projection_from_bounds(
        -right, right, -top, top, near, finite_far, dtype=np.float64
    ).T
    if math.isinf(far):
        m[2, 2] = -1.0
        m[2, 3] = -2.0 * near
    return m


# How far from a scene's centre an eye (or a target) may be, in scene diagonals: past it the
# float32 depth of the scene has no precision left.
MAX_EYE_DISTANCE = 1e4


def proj_scale(fov_y_deg: float, height_px: int) -> float:
    """Pixels per metre at unit distance: H_px / (2·tan(fovy/2)) (docs/algorithms.md §0)."""
    return height_px / (2.0 * math.tan(math.radians(fov_y_deg) / 2.0))


def fit_to_bounds(bounds: np.ndarray, fov_y: float = 45.0, aspect: float = 16 / 9) -> Camera:
    """A camera that sees the whole bounding box from a raised three-quarter view."""
    lo, hi = np.asarray(bounds, dtype=np.float64)
    centre = (lo + hi) / 2.0
    radius = max(float(np.linalg.norm(hi - lo)) / 2.0, 1e-30)  # any size: scenes are 1 µm+
    direction = np.array([0.55, 0.45, 0.70])
    direction /= np.linalg.norm(direction)
    half = math.radians(fov_y) / 2.0
    half = min(half, math.atan(math.tan(half) * aspect))
    dist = radius / math.sin(half) * 1.02
    eye = centre + direction * dist
    return Camera(
        position=tuple(eye),
        target=tuple(centre),
        fov_y=fov_y,
        near=max(dist - radius, dist * 1e-3) * 0.5,
        far=(dist + radius) * 1.5,
        name="fit",
    )


def clip_planes_for(camera: Camera, bounds: np.ndarray) -> Camera:
    """Tighten near/far to the scene bounds (for depth precision) without clipping it."""
    lo, hi = np.asarray(bounds, dtype=np.float64)
    corners = np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )
    v = camera.view_matrix()
    d = -(corners @ v[:3, :3].T + v[:3, 3])[:, 2]
    diag = float(np.linalg.norm(hi - lo))
    far = max(float(d.max()) * 1.05, diag * 1e-3)
    near = max(float(d.min()) * 0.9, far * 1e-4)
    return camera.with_clip(near, far)
