"""Numpy oracles of the shaders, for tests only: never a stand-in for the GLSL.

They read the G-buffer back from the GPU (GL row order: row 0 = bottom, index [y, x]) and
evaluate the same formulas in float32 with the same tap positions, so that a mismatch points
at the shader. Where a tap lands within ``AMBIGUOUS_PX`` of a pixel edge, float rounding
differences between drivers may pick the neighbouring pixel: such pixels are reported in a
mask and left out of exact comparisons.
"""

from __future__ import annotations

import numpy as np

from app.derived import band_sample_counts, spiral_taps
from app.passes.camera_space import pixel_ray
from app.passes.camera_space import position_from_z as _position_from_z

f32 = np.float32
AMBIGUOUS_PX = 1e-3
TWO_PI = f32(6.28318530717958647692)


def rotation(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """φ = 10·(((3x) XOR (y + x·y)) & 1023), as lib/noise.glsl."""
    h = ((3 * x) ^ (y + x * y)) & 1023
    return f32(10.0) * h.astype(f32)


def tap_offsets(taps: np.ndarray, phi: np.ndarray, r_px: np.ndarray) -> np.ndarray:
    """lib/alchemy_core.glsl's alchemy_tap_offset over arrays, float32: (m, 2) offsets in px
    of the (m, 3) spiral rows (cos θ′, sin θ′, α) rotated by the pixels' φ (m,), radius
    max(0.75, α·r′)."""
    phi = phi.astype(np.float64)
    c, s = np.cos(phi).astype(f32), np.sin(phi).astype(f32)
    dx = c * taps[:, 0] - s * taps[:, 1]
    dy = s * taps[:, 0] + c * taps[:, 1]
    radius = np.maximum(f32(0.75), taps[:, 2] * r_px)
    return (radius[:, None] * np.stack([dx, dy], 1)).astype(f32)


def march_start(position, R, max_radius_px, proj_scale, px_scale):
    """What hbao.frag and gtao.frag share before their march (app.passes.hbao.march_uniforms
    on the Python side): pixel columns and rows (h·w,), the (h·w, 4) points, whether each is
    geometry in front of the camera, and its radius in px r′ = min(proj_scale·R/d, the
    table's clamp (px at 720p) · px_scale), float32; with the outputs A = 1, spp = 0 and the
    ambiguity mask, as each pixel starts."""
    h, w, _ = position.shape
    ys, xs = np.mgrid[0:h, 0:w]
    xs, ys = xs.ravel(), ys.ravel()
    P4 = position.reshape(-1, 4)
    max_px = f32(float(max_radius_px) * px_scale)
    d = -P4[:, 2]
    valid = (P4[:, 3] != 0) & (d > 0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        r_px = np.minimum(f32(proj_scale) * f32(R) / d, max_px).astype(f32)
    outputs = (np.ones(h * w, f32), np.zeros(h * w, f32), np.zeros(h * w, bool))
    return xs, ys, P4, valid, r_px, outputs


def _alchemy_setup(position, params, proj_scale, px_scale):
    """The per-pixel part of alchemy.frag before its taps: (valid, r′, fade, bands, n,
    ambiguous), each (h·w,), GL row order."""
    h, w, _ = position.shape
    C4 = position.reshape(-1, 4)
    ambiguous = np.zeros(h * w, bool)
    d = -C4[:, 2]
    valid = (C4[:, 3] != 0) & (d > 0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        r_px = np.minimum(
            f32(proj_scale) * f32(params["r"]) / d, f32(params["r_max_px"] * px_scale)
        )
    valid &= r_px > 0
    B = params["max_bands"]
    counts = band_sample_counts(params["s"], B)
    fade = np.ones(h * w, f32)
    if params["lod"]:
        r_min = f32(params["r_min_px"] * px_scale)
        valid &= ~(r_px < r_min)
        fade = np.clip(r_px - r_min, 0, 1).astype(f32)
        x = np.where(valid, f32(B) * r_px / f32(params["r_full_px"] * px_scale), f32(1))
        bands = np.clip(np.ceil(x), 1, B).astype(int)
        ambiguous |= valid & (np.abs(x - np.round(x)) < 1e-4) & (x < B + 0.5)
        ambiguous |= valid & (np.abs(r_px - r_min) < 1e-4)
    else:
        bands = np.full(h * w, B)
    n = np.array(counts)[bands - 1]
    return valid, r_px, fade, bands, n, ambiguous


def alchemy_taps(position, params, proj_scale, px_scale=1.0):
    """alchemy.frag's taps, tap by tap: yields (i, idx, Q, inside, ambiguous) for tap i of the
    pixels ``idx`` (flat GL-row indices) that take it, Q their (m, 2) texels, ``inside`` on
    the frame, ``ambiguous`` within AMBIGUOUS_PX of a texel edge."""
    h, w, _ = position.shape
    ys, xs = np.mgrid[0:h, 0:w]
    xs, ys = xs.ravel(), ys.ravel()
    valid, r_px, _, bands, n, _ = _alchemy_setup(position, params, proj_scale, px_scale)
    spiral = spiral_taps(params["s"], params["max_bands"])
    phi = rotation(xs, ys)
    S = np.stack([xs, ys], 1).astype(f32) + f32(0.5)
    for i in range(params["s"]):
        m = valid & (i < n)
        if not m.any():
            break
        off = tap_offsets(spiral[(bands[m] - 1) * params["s"] + i], phi[m], r_px[m])
        q = S[m] + off
        frac = q - np.floor(q)
        amb = np.any((frac < AMBIGUOUS_PX) | (frac > 1 - AMBIGUOUS_PX), axis=1)
        Q = np.floor(q).astype(int)
        inside = (Q[:, 0] >= 0) & (Q[:, 1] >= 0) & (Q[:, 0] < w) & (Q[:, 1] < h)
        yield i, np.flatnonzero(m), Q, inside, amb


def alchemy(position: np.ndarray, normal: np.ndarray, params, proj_scale: float, px_scale=1.0):
    """Raw A, samples per pixel and the ambiguity mask, each (h, w), GL row order.
    ``px_scale`` = output height / 720 (the "px at 720p" radii)."""
    h, w, _ = position.shape
    C4 = position.reshape(-1, 4)
    n_C = normal.reshape(-1, 4)[:, :3]
    A = np.ones(h * w, f32)
    spp = np.zeros(h * w, f32)
    valid, _, fade, _, n, ambiguous = _alchemy_setup(position, params, proj_scale, px_scale)
    total = np.zeros(h * w, f32)
    beta, eps, r = f32(params["beta"]), f32(params["epsilon"]), f32(params["r"])
    for _, idx, Q, inside, amb in alchemy_taps(position, params, proj_scale, px_scale):
        P = np.zeros((len(idx), 4), f32)
        P[inside] = position[Q[inside, 1], Q[inside, 0]]
        use = inside & (P[:, 3] != 0)
        C = C4[idx, :3]
        v = P[:, :3] - C
        vv = np.sum(v * v, axis=1, dtype=f32)
        num = np.sum(v * n_C[idx], axis=1, dtype=f32) + C[:, 2] * beta
        ok = use & (num > 0)
        if params["radius_cutoff"]:
            ok &= vv < r * r
            amb = amb | (use & (np.abs(vv - r * r) < 1e-5 * r * r))
        with np.errstate(divide="ignore", invalid="ignore"):
            term = np.where(ok, num / (vv + eps), f32(0))
        total[idx] += term.astype(f32)
        ambiguous[idx] |= amb
    sigma, k = f32(params["sigma"]), f32(params["k"])
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        x = f32(1) - (f32(2) * sigma / n.astype(f32)) * total
        a = np.where(x > 0, np.power(np.minimum(x, 1), k), 0).astype(f32)
    A[valid] = (f32(1) + (a - f32(1)) * fade)[valid]
    spp[valid] = n[valid]
    return A.reshape(h, w), spp.reshape(h, w), ambiguous.reshape(h, w)


def alchemy_floor(position, encoded, params, proj_scale, px_scale=1.0):
    """What alchemy.frag's FETCH_ONLY floor writes in .x, (h, w), GL rows: where the pass
    takes samples, the stored normal's two values plus the z of every tap on the frame (sky
    z = 0); elsewhere 1. ``position``: the points rebuilt from z (read_gbuffer, GL rows; z
    in .z), ``encoded`` (h, w, 2): the stored normal values. Also the ambiguity mask."""
    h, w, _ = position.shape
    z = position[..., 2]
    total = np.ones(h * w, np.float64)
    valid, *_, ambiguous = _alchemy_setup(position, params, proj_scale, px_scale)
    total[valid] = encoded.reshape(-1, 2)[valid].sum(1)
    for _, idx, Q, inside, amb in alchemy_taps(position, params, proj_scale, px_scale):
        zq = np.zeros(len(idx))
        zq[inside] = z[Q[inside, 1], Q[inside, 0]]
        total[idx] += zq
        ambiguous[idx] |= amb
    return total.reshape(h, w), ambiguous.reshape(h, w)


def gauss(radius: int) -> np.ndarray:
    from app.derived import gauss_weights

    return np.array(gauss_weights(radius), f32)


def position_from_z(xs, ys, z, size, proj_info) -> np.ndarray:
    """lib/depth.glsl's reconstruction at the centres of pixels (xs, ys), float32, with the
    shaders' pixel ray (app/passes/camera_space.py)."""
    S = np.stack([np.asarray(xs, f32) + f32(0.5), np.asarray(ys, f32) + f32(0.5)], -1)
    return _position_from_z(S, np.asarray(z, f32), pixel_ray(proj_info, size))


def bilateral_axis(ao, position, normal, params, axis, proj_info) -> np.ndarray:
    """One axis of the cross-bilateral filter (bilateral.frag), GL row order; tap positions
    are rebuilt from their z as the shader does."""
    h, w = ao.shape
    R, step, E = params["filter_radius"], params["filter_step"], f32(params["edge_sharpness"])
    g = gauss(R)
    C = position[..., :3]
    sky = position[..., 3] == 0
    n_C = normal[..., :3]
    inv_d = f32(1) / np.maximum(-C[..., 2], f32(1e-30))
    total = g[0] * ao
    wsum = np.full((h, w), g[0], f32)
    ys, xs = np.mgrid[0:h, 0:w]
    for t in range(-R, R + 1):
        if t == 0:
            continue
        qx, qy = xs + axis[0] * t * step, ys + axis[1] * t * step
        inside = (qx >= 0) & (qy >= 0) & (qx < w) & (qy < h)
        qx, qy = np.clip(qx, 0, w - 1), np.clip(qy, 0, h - 1)
        P = position[qy, qx]
        ok = inside & (P[..., 3] != 0)
        P3 = position_from_z(qx, qy, P[..., 2], (w, h), proj_info)
        plane = np.abs(np.sum(n_C * (P3 - C), axis=-1)) * inv_d
        wt = g[abs(t)] * np.maximum(0, 1 - E * f32(100) * plane)
        if params["filter_normals"]:
            wt *= np.maximum(0, 1 - E * (1 - np.sum(normal[qy, qx, :3] * n_C, axis=-1)))
        wt = np.where(ok, wt, 0).astype(f32)
        total += wt * ao[qy, qx]
        wsum += wt
    out = np.clip(total / wsum, 0, 1).astype(f32)
    return np.where(sky | (R == 0), ao, out)


def bilateral_floor_axis(az, encoded, params, axis) -> np.ndarray:
    """What one axis of bilateral.frag's FETCH_ONLY floor writes in .x, (h, w), GL rows, from
    its (h, w, 2) input (a, z) and the stored normal values: on geometry (z finite, < 0) the
    normal's two values plus a + z of every tap on the frame (+ the tap's normal values with
    filter_normals); elsewhere the input a."""
    h, w, _ = az.shape
    R, step = params["filter_radius"], params["filter_step"]
    z = az[..., 1].astype(np.float64)
    with np.errstate(invalid="ignore"):
        geometry = (z < 0) & np.isfinite(z) & (R > 0)
    total = encoded.sum(-1).astype(np.float64)
    ys, xs = np.mgrid[0:h, 0:w]
    for t in range(-R, R + 1):
        if t == 0:
            continue
        qx, qy = xs + axis[0] * t * step, ys + axis[1] * t * step
        inside = (qx >= 0) & (qy >= 0) & (qx < w) & (qy < h)
        qx, qy = np.clip(qx, 0, w - 1), np.clip(qy, 0, h - 1)
        tap = az[qy, qx].sum(-1).astype(np.float64)
        if params["filter_normals"]:
            tap += encoded[qy, qx].sum(-1)
        total += np.where(inside, tap, 0.0)
    return np.where(geometry, total, az[..., 0])
