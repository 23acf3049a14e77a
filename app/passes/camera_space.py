"""The CPU side of the G-buffer's lean layout: the pixel ray that rebuilds a camera-space
point from its z (shaders/lib/depth.glsl's ``position_from_z``) and the octahedral normal
(shaders/lib/normal.glsl), in float32 and in the shaders' operation order, so that what the
analysis code reads back is what the shaders see. Pure numpy."""

from __future__ import annotations

import numpy as np


def pixel_ray(info, size) -> tuple[float, float, float, float]:
    """The pixel ray of lib/depth.glsl's position_from_z for a ``size`` (W, H) frame with
    projection terms ``info`` (app/passes/gbuffer.py proj_info): P(S, z) = z·(ray.xy·S +
    ray.zw, 1) at pixel centre S, i.e. (−2/(W·P00), −2/(H·P11), (1 − P20)/P00, (1 − P21)/P11)."""
    p00, p11, p20, p21 = (float(v) for v in info)
    w, h = (float(v) for v in size)
    return (-2.0 / (w * p00), -2.0 / (h * p11), (1.0 - p20) / p00, (1.0 - p21) / p11)


def position_from_z(S: np.ndarray, z: np.ndarray, ray) -> np.ndarray:
    """lib/depth.glsl's position_from_z in float32, in the same operation order: (..., 3)
    camera-space points for pixel centres S (..., 2) and z (...)."""
    f32 = np.float32
    S = np.asarray(S, f32)
    z = np.asarray(z, f32)
    k = np.array(ray[:2], f32)
    c = np.array(ray[2:], f32)
    xy = (z[..., None] * (k * S + c)).astype(f32)
    return np.concatenate([xy, z[..., None]], -1).astype(f32)


def pixel_centres(h: int, w: int) -> np.ndarray:
    """(h, w, 2) float32 pixel centres (x + ½, y + ½), GL rows."""
    ys, xs = np.mgrid[0:h, 0:w]
    return (np.stack([xs, ys], -1) + 0.5).astype(np.float32)


def camera_space(z: np.ndarray, encoded: np.ndarray, info) -> tuple[np.ndarray, np.ndarray]:
    """(h, w, 4) float32 position and normal from the stored (h, w) z and (h, w, 2) normal
    values in [0, 1], GL rows; w = 1 where z ≠ 0 (geometry, NaN included), else 0 and the
    point and normal 0."""
    h, w = z.shape
    ray = pixel_ray(info, (w, h))
    geo = z != 0
    pos = np.zeros((h, w, 4), np.float32)
    with np.errstate(invalid="ignore", over="ignore"):
        pos[..., :3] = position_from_z(pixel_centres(h, w), z, ray)
        nrm = np.zeros((h, w, 4), np.float32)
        nrm[..., :3] = oct_decode(encoded)
    pos[..., 3] = geo
    nrm[..., 3] = geo
    pos[~geo] = 0.0
    nrm[~geo] = 0.0
    return pos, nrm


# lib/normal.glsl's OCT_SCALE: f ∈ [−1, 1] is stored as e = f·OCT_SCALE + OCT_SCALE, the
# 16-bit integer 32767 + 32767·f.
OCT_SCALE = np.float32(32767.0 / 65535.0)


def oct_encode(n: np.ndarray) -> np.ndarray:
    """lib/normal.glsl's oct_encode: (..., 3) unit normals → (..., 2) values in [0, 1]."""
    n = np.asarray(n, np.float32)
    with np.errstate(invalid="ignore", divide="ignore"):
        p = n[..., :2] / np.sum(np.abs(n), -1, keepdims=True)
        s = np.where(p >= 0, np.float32(1), np.float32(-1))
        folded = (1 - np.abs(p[..., ::-1])) * s
    p = np.where(n[..., 2:3] < 0, folded, p)
    return (p * OCT_SCALE + OCT_SCALE).astype(np.float32)


def oct_decode(e: np.ndarray) -> np.ndarray:
    """lib/normal.glsl's oct_decode: (..., 2) stored values → (..., 3) unit normals, float32."""
    f32 = np.float32
    f = (np.asarray(e, f32) * f32(1.0 / OCT_SCALE) - f32(1)).astype(f32)
    n = np.concatenate([f, (f32(1) - np.abs(f[..., :1]) - np.abs(f[..., 1:]))], -1)
    t = np.maximum(-n[..., 2:], f32(0))
    n[..., :2] += np.where(n[..., :2] >= 0, -t, t)
    with np.errstate(invalid="ignore", divide="ignore"):
        return (n / np.sqrt(np.sum(n * n, -1, keepdims=True))).astype(f32)


def write_camera_space(z_tex, normal_tex, position: np.ndarray, normal: np.ndarray) -> None:
    """Write (h, w, ≥3) GL-row camera-space points and normals into a z (R32F) and a normal
    (RG16) target: z from position[..., 2] (0 where position[..., 3] == 0, if given), the
    normal octahedral (a non-finite normal stores as (0, 0, 1): the format holds no NaN)."""
    position = np.asarray(position, np.float32)
    z = position[..., 2].copy()
    if position.shape[-1] > 3:
        z[position[..., 3] == 0] = 0.0
    n = np.asarray(normal, np.float32)[..., :3]
    bad = ~np.isfinite(n).all(-1) | (np.abs(n).sum(-1) == 0)
    n = np.where(bad[..., None], np.array([0, 0, 1], np.float32), n)
    e = np.clip(np.round(oct_encode(n) * 65535.0), 0, 65535).astype(np.uint16)
    z_tex.write(np.ascontiguousarray(z, np.float32).tobytes())
    normal_tex.write(np.ascontiguousarray(e).tobytes())
