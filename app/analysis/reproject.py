"""Reprojection between the frames of a camera path: which surface point of one frame a pixel of
another shows, and whether that point is co-visible. Pure numpy.

A frame's geometry (:class:`FrameGeometry`) is its G-buffer as the shaders read it
(``Pipeline.read_gbuffer(crop=True)``: camera-space points rebuilt from z, the decoded
normals) taken to world space through the frame's camera. A world point P is mapped into a
frame by that frame's camera alone: camera space p = V·P, depth d = −p_z, and the pixel

    x = W/2 + f·p_x/d − ½,   y = H/2 − f·p_y/d − ½,   f = H / (2·tan(fov_y/2)),

with pixel (row i, column j) centred at (x, y) = (j, i), row 0 at the top (the read-backs'
order). The guard band widens the frustum so that the inner W×H pixels keep exactly these
rays (app/pipeline.py), so the formula is the pipeline's own.

The value at a mapped point is the bilinear blend of the four pixels around (x, y), clamped
at the border, over the taps that show the same surface (weights renormalised; a tap across
an edge would blend two surfaces); an offset under :data:`SNAP_PX` from a pixel centre is
that pixel itself, so that a camera that does not move maps every pixel onto itself exactly
(a static path then reads flicker 0, not round-off). The point is **co-visible** when the
nearest tap shows the same surface:

- **depth**: the point lies within :data:`DEPTH_TOL` × its depth of the tap's tangent plane,
  |n̂_tap·(P − P_tap)| ≤ DEPTH_TOL·d (the plane, not the depth, so that a surface seen at a
  grazing angle is not cut up; the bilateral filter's E = 1 uses the same 1 %);
- **normal**: n̂·n̂_tap ≥ cos :data:`NORMAL_TOL_DEG`.

A point that maps outside the frame (or behind its camera) is **off screen**; one inside that
fails either test is **disoccluded** (hidden, or newly seen, in the other frame). Both are
dropped from every figure and counted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from app.camera import Camera, proj_scale

DEPTH_TOL = 0.01  # × the point's depth: distance to the tap's tangent plane
NORMAL_TOL_DEG = 25.0  # largest angle between the normals of the same surface point
NORMAL_COS = math.cos(math.radians(NORMAL_TOL_DEG))
SNAP_PX = 1e-3  # a mapped offset closer than this to a pixel centre is that pixel


@dataclass
class FrameGeometry:
    """One frame's surface: world points ``P`` and unit normals ``N`` (h, w, 3) float64,
    ``mask`` (h, w) bool where there is geometry, the frame's ``camera`` and ``size`` (w, h)."""

    P: np.ndarray
    N: np.ndarray
    mask: np.ndarray
    camera: Camera
    size: tuple[int, int]

    @property
    def view(self) -> np.ndarray:
        return self.camera.view_matrix()


def frame_geometry(position: np.ndarray, normal: np.ndarray, camera: Camera) -> FrameGeometry:
    """The world-space surface of a frame from its cropped camera-space G-buffer
    (``Pipeline.read_gbuffer(crop=True)``: (h, w, 4), w = 1 on geometry)."""
    view = camera.view_matrix()
    R, t = view[:3, :3], view[:3, 3]
    eye = -R.T @ t
    mask = (position[..., 3] != 0) & np.isfinite(position[..., :3]).all(-1)
    P = position[..., :3].astype(np.float64) @ R + eye  # Rᵀ·p + eye, row-wise
    N = normal[..., :3].astype(np.float64) @ R
    length = np.linalg.norm(N, axis=-1, keepdims=True)
    N = N / np.maximum(length, 1e-30)
    h, w = mask.shape
    return FrameGeometry(P, N, mask, camera, (w, h))


def project(P: np.ndarray, camera: Camera, size: tuple[int, int]):
    """(x, y, d): the pixel coordinates (module doc) and depth of world points ``P`` (m, 3)
    in a ``size`` (w, h) frame of ``camera``; d ≤ 0 behind it."""
    view = camera.view_matrix()
    p = np.asarray(P, np.float64) @ view[:3, :3].T + view[:3, 3]
    w, h = size
    f = proj_scale(camera.fov_y, h)
    d = -p[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        x = w / 2.0 + f * p[:, 0] / d - 0.5
        y = h / 2.0 - f * p[:, 1] / d - 0.5
    return x, y, d


@dataclass
class Match:
    """Where ``m`` source points land in a target frame: ``idx`` (m, 4) flat pixel indices of
    the bilinear taps and their weights ``weight`` (m, 4), ``valid`` (m,) co-visible,
    ``off_screen`` and ``disoccluded`` (m,) the dropped ones, ``x``, ``y`` the mapped pixel
    coordinates."""

    idx: np.ndarray
    weight: np.ndarray
    valid: np.ndarray
    off_screen: np.ndarray
    disoccluded: np.ndarray
    x: np.ndarray
    y: np.ndarray

    def sample(self, image: np.ndarray) -> np.ndarray:
        """(m,) float64 bilinear values of a target-frame ``image`` (h, w) at the points;
        NaN where the point is not co-visible."""
        flat = np.asarray(image, np.float64).reshape(-1)
        out = np.sum(flat[self.idx] * self.weight, axis=1)
        out[~self.valid] = np.nan
        return out

    def counts(self) -> dict[str, int]:
        return {
            "points": int(len(self.valid)),
            "covisible": int(self.valid.sum()),
            "off_screen": int(self.off_screen.sum()),
            "disoccluded": int(self.disoccluded.sum()),
        }


def match(P: np.ndarray, N: np.ndarray, target: FrameGeometry) -> Match:
    """Map world points ``P`` with normals ``N`` (m, 3) into ``target`` and test each for
    co-visibility (module doc)."""
    P = np.asarray(P, np.float64).reshape(-1, 3)
    N = np.asarray(N, np.float64).reshape(-1, 3)
    w, h = target.size
    x, y, d = project(P, target.camera, target.size)
    on = (d > 0) & np.isfinite(x) & np.isfinite(y)
    on &= (x >= -0.5) & (x <= w - 0.5) & (y >= -0.5) & (y <= h - 0.5)
    xs = np.where(on, x, 0.0)
    ys = np.where(on, y, 0.0)
    # Snap offsets of round-off size onto the pixel itself (module doc).
    rx, ry = np.round(xs), np.round(ys)
    xs = np.where(np.abs(xs - rx) < SNAP_PX, rx, xs)
    ys = np.where(np.abs(ys - ry) < SNAP_PX, ry, ys)
    x0, y0 = np.floor(xs), np.floor(ys)
    fx, fy = xs - x0, ys - y0
    cols = np.stack([x0, x0 + 1, x0, x0 + 1], 1)
    rows = np.stack([y0, y0, y0 + 1, y0 + 1], 1)
    weight = np.stack([(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy], 1)
    cols = np.clip(cols, 0, w - 1).astype(np.int64)
    rows = np.clip(rows, 0, h - 1).astype(np.int64)
    idx = rows * w + cols
    used = weight > 0
    tP = target.P.reshape(-1, 3)[idx]  # (m, 4, 3)
    tN = target.N.reshape(-1, 3)[idx]
    geo = target.mask.reshape(-1)[idx]
    plane = np.abs(np.sum(tN * (P[:, None, :] - tP), axis=2))
    near = plane <= DEPTH_TOL * np.maximum(d, 0.0)[:, None]
    facing = np.sum(tN * N[:, None, :], axis=2) >= NORMAL_COS
    tap_ok = geo & near & facing & used
    # The nearest tap decides; the blend then takes only the taps of the same surface.
    nearest = np.argmax(weight, axis=1)
    ok = tap_ok[np.arange(len(P)), nearest]
    weight = np.where(tap_ok, weight, 0.0)
    total = weight.sum(axis=1, keepdims=True)
    weight = np.where(total > 0, weight / np.where(total > 0, total, 1.0), 0.0)
    valid = on & ok
    return Match(idx, weight, valid, ~on, on & ~ok, x, y)
