"""A numpy float32 oracle of shaders/gtao.frag, for tests only (as tests/oracle_vo_hbao.py).

It reads the G-buffer back from the GPU (GL row order: row 0 = bottom, index [y, x]) and
evaluates lib/gtao_core.glsl's formula with the same taps, so that a mismatch points at the
shader. Pixels where float rounding could move a tap to the neighbouring pixel (a tap within
``AMBIGUOUS_PX`` of a pixel edge) or cut the step count differently are reported in a mask and
left out of exact comparisons.
"""

from __future__ import annotations

import numpy as np

from oracle import AMBIGUOUS_PX, march_start, rotation

f32 = np.float32
PI = f32(3.14159265358979323846)
HALF_PI = f32(1.57079632679489661923)


def _dot(a, b):
    return np.sum(a * b, axis=-1, dtype=f32)


def jitter(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """lib/gtao_core.glsl's gtao_jitter (interleaved gradient noise), float32."""
    t = (f32(0.06711056) * x.astype(f32) + f32(0.00583715) * y.astype(f32)).astype(f32)
    t = (t - np.floor(t)).astype(f32)
    u = (f32(52.9829189) * t).astype(f32)
    return (u - np.floor(u)).astype(f32)


def slice_frame(V, n, omega):
    """gtao_slice over arrays: (angle n, |n̂_p|, cos n), each (m,)."""
    d = np.concatenate([omega, np.zeros((len(omega), 1), f32)], 1)
    ortho = (d - _dot(d, V)[:, None] * V).astype(f32)
    axis = np.cross(ortho, V).astype(f32)
    axis = (axis / np.sqrt(_dot(axis, axis))[:, None]).astype(f32)
    n_p = (n - axis * _dot(n, axis)[:, None]).astype(f32)
    length = np.sqrt(_dot(n_p, n_p)).astype(f32)
    with np.errstate(divide="ignore", invalid="ignore"):
        cos_n = np.where(length > 0, np.clip(_dot(n_p, V) / length, -1, 1), f32(1)).astype(f32)
    sign = np.where(_dot(ortho, n_p) < 0, f32(-1), f32(1))
    return (sign * np.arccos(cos_n)).astype(f32), length, cos_n


def arc(h, n, cos_n):
    """gtao_arc: ¼(cos n + 2h sin n − cos(2h − n))."""
    return (f32(0.25) * (cos_n + f32(2) * h * np.sin(n) - np.cos(f32(2) * h - n))).astype(f32)


def gtao(position: np.ndarray, normal: np.ndarray, params, proj_scale, px_scale=1.0, rot=0.0):
    """Raw A, taps per pixel and the ambiguity mask of gtao.frag, each (h, w), GL rows.
    ``position``/``normal``: Pipeline.read_gbuffer() in GL rows (the shaders' points)."""
    h, w, _ = position.shape
    R = f32(params["gtao_R"])
    xs, ys, P4, valid, r_px, (A, spp, ambiguous) = march_start(
        position, R, params["gtao_max_radius_px"], proj_scale, px_scale
    )
    f = max(float(params["gtao_falloff"]), 1e-6)
    mul = f32(1.0 / (f * float(params["gtao_R"])))
    tau, contrast = f32(params["gtao_thickness"]), f32(params["gtao_contrast"])
    n_slices, n_steps = params["gtao_slices"], params["gtao_steps"]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        steps_f = np.minimum(f32(n_steps), r_px)
        # r′ crosses an integer below N_s: the early-out at 1 or the step count's cut.
        amb_all = valid & (np.abs(r_px - np.round(r_px)) < 1e-4) & (r_px < n_steps + 0.5)
    valid &= r_px >= 1
    idx = np.flatnonzero(valid)
    C = P4[idx, :3]
    n = normal.reshape(-1, 4)[idx, :3]
    V = (-C / np.sqrt(_dot(C, C))[:, None]).astype(f32)
    steps = steps_f[idx].astype(np.int64)
    r_px = r_px[idx]
    phi0 = (rotation(xs[idx], ys[idx]) + f32(rot)).astype(f32)
    xi = jitter(xs[idx], ys[idx])
    px = np.stack([xs[idx], ys[idx]], 1)
    amb = amb_all[idx].copy()
    taken = np.zeros(len(idx), np.int64)
    sums = np.zeros((len(idx), 2), f32)
    for i in range(n_slices):
        phi = (phi0 + PI * f32(i) / f32(n_slices)).astype(f32)
        omega = np.stack([np.cos(phi.astype(np.float64)), np.sin(phi.astype(np.float64))], 1)
        omega = omega.astype(f32)
        ang, length, cos_n = slice_frame(V, n, omega)
        hz = {0: np.zeros(len(idx), f32), 1: np.zeros(len(idx), f32)}
        for j in range(n_steps):
            live = j < steps
            if not live.any():
                break
            with np.errstate(divide="ignore", invalid="ignore"):
                s = ((f32(j) + xi) / steps.astype(f32)).astype(f32)
            dist_px = np.maximum(s * s * r_px, f32(1)).astype(f32)
            q = (dist_px[:, None] * omega + f32(0.5)).astype(f32)
            amb |= live & _edge(q)
            off = np.floor(q).astype(np.int64)
            for side in (0, 1):
                taken += live
                Q = px + (off if side else -off)
                inside = live & (Q[:, 0] >= 0) & (Q[:, 1] >= 0) & (Q[:, 0] < w) & (Q[:, 1] < h)
                Qc = np.clip(Q, 0, [w - 1, h - 1])
                S = position[Qc[:, 1], Qc[:, 0]]
                v = (S[:, :3] - C).astype(f32)
                dist = np.sqrt(_dot(v, v)).astype(f32)
                ok = inside & (S[:, 3] != 0) & (S[:, 2] < 0) & (dist > 0)
                with np.errstate(divide="ignore", invalid="ignore"):
                    wgt = np.clip((R - dist) * mul, 0, 1).astype(f32)
                    sin_e = (_dot(v, n) / dist).astype(f32)
                hs = (wgt * sin_e).astype(f32)
                new = np.where(hs > hz[side], hs, hz[side] + (hs - hz[side]) * tau)
                hz[side] = np.where(ok, new, hz[side]).astype(f32)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv_len = np.where(length > 0, f32(1) / length, f32(0)).astype(f32)
        e0 = np.minimum(np.arcsin(np.clip(hz[0] * inv_len, 0, 1)), HALF_PI - ang).astype(f32)
        e1 = np.minimum(np.arcsin(np.clip(hz[1] * inv_len, 0, 1)), HALF_PI + ang).astype(f32)
        h0 = (ang - HALF_PI + e0).astype(f32)
        h1 = (ang + HALF_PI - e1).astype(f32)
        visible = arc(h0, ang, cos_n) + arc(h1, ang, cos_n)
        opened = (cos_n + ang * np.sin(ang)).astype(f32)
        sums += (length[:, None] * np.stack([visible, opened], 1)).astype(f32)
    with np.errstate(divide="ignore", invalid="ignore"):
        vis = np.where(sums[:, 1] > 0, sums[:, 0] / sums[:, 1], f32(1)).astype(f32)
    vis = np.where(vis > 0, np.minimum(vis, 1), np.where(vis <= 0, f32(0), f32(1)))
    a_raw = (f32(1) - contrast * (f32(1) - vis)).astype(f32)
    A[idx] = np.where(a_raw > 0, np.minimum(a_raw, 1), 0)
    spp[idx] = taken
    ambiguous[idx] = amb
    return A.reshape(h, w), spp.reshape(h, w), ambiguous.reshape(h, w)


def _edge(q):
    """True where a tap coordinate lies within AMBIGUOUS_PX of a pixel edge."""
    frac = q - np.floor(q)
    return np.any((frac < AMBIGUOUS_PX) | (frac > 1 - AMBIGUOUS_PX), axis=-1)
