"""Numpy float32 oracles of the VO and HBAO shaders, for tests only (as tests/oracle.py).

They read the G-buffer back from the GPU (GL row order: row 0 = bottom, index [y, x]) and
evaluate shaders/vo.frag and shaders/hbao.frag in float32 with the same tap positions, so that
a mismatch points at the shader. Pixels where float rounding could move a tap to the
neighbouring pixel (a tap within ``AMBIGUOUS_PX`` of a pixel edge) or flip a threshold are
reported in a mask and left out of exact comparisons.
"""

from __future__ import annotations

import math

import numpy as np

from app.passes.vo import disk_samples

from oracle import AMBIGUOUS_PX, march_start, position_from_z, rotation

f32 = np.float32
TWO_PI = f32(6.28318530717958647692)


def _dot(a, b):
    return np.sum(a * b, axis=-1, dtype=f32)


def _normalize(v):
    """v/|v| in float32 (NaN for v = 0, where the callers select something else)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return (v / np.sqrt(_dot(v, v))[..., None]).astype(f32)


def _edge(q):
    """True where a tap coordinate lies within AMBIGUOUS_PX of a pixel edge."""
    frac = q - np.floor(q)
    return np.any((frac < AMBIGUOUS_PX) | (frac > 1 - AMBIGUOUS_PX), axis=-1)


# --- Volumetric Obscurance -------------------------------------------------------------------


def vo_line(omega, anchor, surface, Ce, R, C, n_C):
    """lib/vo_core.glsl's vo_line over arrays: (o, o_p, 2h, invalid), each (m,) float32."""
    w = Ce - anchor
    along = _dot(omega, w)
    perp = np.cross(w, omega).astype(f32)
    h2 = R * R - _dot(perp, perp)
    hit = h2 > 0
    h = np.sqrt(np.where(hit, h2, 0)).astype(f32)
    two_h = f32(2) * h
    s_near, s_far = along - h, along + h
    a = _dot(n_C, omega)
    b = _dot(n_C, C - anchor)
    with np.errstate(divide="ignore", invalid="ignore"):
        s_p = b / a
        o_p = np.where(
            a < 0,
            np.clip(s_far - s_p, 0, two_h),
            np.where(a > 0, np.clip(s_p - s_near, 0, two_h), np.where(b > 0, two_h, 0)),
        ).astype(f32)
    o = np.where(surface, np.clip(s_far, 0, two_h), 0).astype(f32)
    invalid = surface & (s_near > R)
    z = f32(0)
    out = np.stack([np.where(hit, o, z), np.where(hit, o_p, z), np.where(hit, two_h, z)], 1)
    # |s_near − R| tiny: the threshold may fall either way in the shader.
    near_threshold = hit & surface & (np.abs(s_near - R) < f32(1e-4) * R)
    return out.astype(f32), hit & invalid, near_threshold


def vo(position: np.ndarray, normal: np.ndarray, params, proj_info):
    """Raw A, samples per pixel and the ambiguity mask of vo.frag, each (h, w), GL rows."""
    h, w, _ = position.shape
    size = (w, h)
    ys, xs = np.mgrid[0:h, 0:w]
    xs, ys = xs.ravel(), ys.ravel()
    C4 = position.reshape(-1, 4)
    n_all = normal.reshape(-1, 4)[:, :3]
    A = np.ones(h * w, f32)
    spp = np.zeros(h * w, f32)
    ambiguous = np.zeros(h * w, bool)
    R, lam = f32(params["vo_R"]), f32(params["vo_lambda"])
    valid = (C4[:, 3] != 0) & (C4[:, 2] < 0)
    Ce_all = (C4[:, :3] + (lam * R) * n_all).astype(f32)
    valid &= Ce_all[:, 2] < 0
    idx = np.flatnonzero(valid)
    C, n_C, Ce = C4[idx, :3], n_all[idx], Ce_all[idx]
    phi = rotation(xs[idx], ys[idx]).astype(np.float64)
    c, s = np.cos(phi).astype(f32), np.sin(phi).astype(f32)
    p00, p11, p20, p21 = (f32(v) for v in proj_info)
    pxy, pzw = np.array([p00, p11], f32), np.array([p20, p21], f32)
    sz = np.array(size, f32)
    sums = np.zeros((len(idx), 3), f32)
    amb = np.zeros(len(idx), bool)
    for ux, uy in disk_samples(params["vo_samples"]):
        u = np.stack([c * ux - s * uy, s * ux + c * uy], 1).astype(f32)
        offset = np.concatenate([R * u, np.zeros((len(idx), 1), f32)], 1)
        taps, bad = [], []
        for sign in (f32(1), f32(-1)):
            X = (Ce + sign * offset).astype(f32)
            ndc = (-pxy * X[:, :2]) / X[:, 2:3] - pzw
            S = (ndc + f32(1)) * f32(0.5) * sz
            amb |= _edge(S)
            Q = np.floor(S).astype(np.int64)
            inside = (Q[:, 0] >= 0) & (Q[:, 1] >= 0) & (Q[:, 0] < w) & (Q[:, 1] < h)
            Qc = np.clip(Q, 0, [w - 1, h - 1])
            P = position[Qc[:, 1], Qc[:, 0]]
            surface = P[:, 3] != 0
            minus_one = np.full(len(Qc), -1, f32)
            sky_dir = _normalize(position_from_z(Qc[:, 0], Qc[:, 1], minus_one, size, proj_info))
            omega = np.where(surface[:, None], _normalize(P[:, :3]), sky_dir)
            anchor = np.where(surface[:, None], P[:, :3], omega * _dot(omega, Ce)[:, None])
            tap, invalid, near = vo_line(omega, anchor.astype(f32), surface, Ce, R, C, n_C)
            tap[~inside] = 0
            invalid &= inside
            if params["vo_pairs"]:
                amb |= near & inside
            taps.append(tap)
            bad.append(invalid)
        a, b = taps
        if params["vo_pairs"]:
            reject = bad[0] | bad[1]
            a[reject, 0] = a[reject, 1]
            b[reject, 0] = b[reject, 1]
        sums += a + b
    occupied, plane, total = sums[:, 0], sums[:, 1], sums[:, 2]
    free = total - plane
    contrast = f32(params["vo_contrast"])
    with np.errstate(divide="ignore", invalid="ignore"):
        a_raw = f32(1) - contrast * (occupied - plane) / free
    a_out = np.where(a_raw > 0, np.minimum(a_raw, 1), 0).astype(f32)
    a_out = np.where(free > f32(1e-6) * total, a_out, f32(1))
    A[idx] = a_out
    spp[idx] = params["vo_samples"]
    ambiguous[idx] = amb
    return A.reshape(h, w), spp.reshape(h, w), ambiguous.reshape(h, w)


# --- HBAO ------------------------------------------------------------------------------------


def hbao_noise(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """lib/hbao_core.glsl's hbao_noise: (rotation, jitter) in [0, 1), float32."""
    u = np.uint32
    hsh = (x.astype(u) * u(73856093)) ^ (y.astype(u) * u(19349663))
    hsh ^= hsh >> u(16)
    hsh *= u(0x7FEB352D)
    hsh ^= hsh >> u(15)
    hsh *= u(0x846CA68B)
    hsh ^= hsh >> u(16)
    return (hsh & u(0xFFFF)).astype(f32) / f32(65536), (hsh >> u(16)).astype(f32) / f32(65536)


def hbao_tangent(P, n, omega, size, proj_info):
    """lib/hbao_core.glsl's hbao_tangent over arrays (m, 3)."""
    pxy = np.array(proj_info[:2], f32)
    e2 = (omega / (np.array(size, f32) * pxy)).astype(f32)
    e = np.concatenate([e2, np.zeros((len(e2), 1), f32)], 1)
    T = np.cross(n, np.cross(P, e).astype(f32)).astype(f32)
    g = T[:, :2] * (-P[:, 2:3]) + P[:, :2] * T[:, 2:3]
    flip = _dot(g, e2) < 0
    return np.where(flip[:, None], -T, T).astype(f32)


def elevation(v: np.ndarray) -> np.ndarray:
    """lib/hbao_core.glsl's hbao_elevation: (m, 2) float32 (cos, sin); (1, 0) for v = 0."""
    e = np.stack([np.sqrt(_dot(v[:, :2], v[:, :2])), v[:, 2]], 1).astype(f32)
    length = np.sqrt(_dot(e, e))
    with np.errstate(divide="ignore", invalid="ignore"):
        unit = (e / length[:, None]).astype(f32)
    return np.where((length > 0)[:, None], unit, np.array([1, 0], f32))


def start_sin(t_k: np.ndarray, bias: np.float32) -> np.ndarray:
    """lib/hbao_core.glsl's hbao_start_sin."""
    cb, sb = f32(math.cos(bias)), f32(math.sin(bias))
    c = t_k[:, 0] * cb - t_k[:, 1] * sb
    s = t_k[:, 1] * cb + t_k[:, 0] * sb
    return np.where(c >= 0, s, f32(1)).astype(f32)


def shifted_sin(s_j, t_j, t_k) -> np.ndarray:
    """lib/hbao_core.glsl's hbao_shifted_sin: sin(s_j − t_j + t_k) clamped to ±90°."""
    dx = s_j[:, 0] * t_j[:, 0] + s_j[:, 1] * t_j[:, 1]
    dy = s_j[:, 1] * t_j[:, 0] - s_j[:, 0] * t_j[:, 1]
    rx = dx * t_k[:, 0] - dy * t_k[:, 1]
    ry = dx * t_k[:, 1] + dy * t_k[:, 0]
    return np.where(rx >= 0, np.clip(ry, -1, 1), np.sign(ry)).astype(f32)


def hbao(position: np.ndarray, normal: np.ndarray, params, proj_scale, proj_info, px_scale=1.0):
    """Raw A, samples per pixel and the ambiguity mask of hbao.frag, each (h, w), GL rows."""
    h, w, _ = position.shape
    size = (w, h)
    R = f32(params["hbao_R"])
    xs, ys, P4, valid, r_px, (A, spp, ambiguous) = march_start(
        position, R, params["hbao_max_radius_px"], proj_scale, px_scale
    )
    inv_R2 = f32(1.0 / (float(params["hbao_R"]) ** 2))
    n_dir, n_steps = params["hbao_directions"], params["hbao_steps"]
    bias = f32(math.radians(params["hbao_angle_bias"]))
    atten, contrast = f32(params["hbao_attenuation"]), f32(params["hbao_contrast"])
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        steps = np.minimum(f32(n_steps), r_px)
        # steps crosses an integer (the early-out at 1, or the loop's cut when r′ < N_s).
        amb_all = valid & (np.abs(steps - np.round(steps)) < 1e-4) & (r_px < n_steps + 0.5)
    valid &= steps >= 1
    idx = np.flatnonzero(valid)
    P, n = P4[idx, :3], normal.reshape(-1, 4)[idx, :3]
    steps, r_px = steps[idx], r_px[idx]
    delta = (r_px / (steps + f32(1))).astype(f32)
    u1, u2 = hbao_noise(xs[idx], ys[idx])
    alpha = (u1 * TWO_PI / f32(n_dir)).astype(f32)
    px = np.stack([xs[idx], ys[idx]], 1)
    total = np.zeros(len(idx), f32)
    amb = amb_all[idx].copy()
    taken = np.zeros(len(idx), np.int64)
    sz = np.array(size, f32)
    for k in range(n_dir):
        theta = (TWO_PI * f32(k) / f32(n_dir) + alpha).astype(np.float64)
        omega = np.stack([np.cos(theta), np.sin(theta)], 1).astype(f32)
        q_start = (u2 * delta)[:, None] * omega + f32(0.5)
        q_stride = delta[:, None] * omega + f32(0.5)
        amb |= _edge(q_start) | _edge(q_stride)
        start, stride = np.floor(q_start), np.floor(q_stride)
        t_k = elevation(hbao_tangent(P, n, omega, sz, proj_info))
        sin_h = start_sin(t_k, bias)
        ao = np.zeros(len(idx), f32)
        for j in range(1, n_steps + 1):
            live = f32(j) <= steps
            if not live.any():
                break
            taken += live
            Q = px + (start + f32(j) * stride).astype(np.int64)
            inside = live & (Q[:, 0] >= 0) & (Q[:, 1] >= 0) & (Q[:, 0] < w) & (Q[:, 1] < h)
            Qc = np.clip(Q, 0, [w - 1, h - 1])
            S = position[Qc[:, 1], Qc[:, 0]]
            v = (S[:, :3] - P).astype(f32)
            vv = _dot(v, v)
            ok = inside & (S[:, 3] != 0) & (vv < R * R) & (vv > 0)
            amb |= inside & (S[:, 3] != 0) & (np.abs(vv - R * R) < f32(1e-5) * R * R)
            t_j = elevation(hbao_tangent(P, n, (Q - px).astype(f32), sz, proj_info))
            sin_s = shifted_sin(elevation(v), t_j, t_k)
            up = ok & (sin_s > sin_h)
            gain = (f32(1) - atten * vv * inv_R2) * (sin_s - sin_h)
            ao = np.where(up, ao + gain, ao).astype(f32)
            sin_h = np.where(up, sin_s, sin_h).astype(f32)
        total += ao
    a_raw = f32(1) - contrast / (f32(1) - np.sin(np.float64(bias)).astype(f32)) * total / f32(n_dir)
    A[idx] = np.where(a_raw > 0, np.minimum(a_raw, 1), 0)
    spp[idx] = taken
    ambiguous[idx] = amb
    return A.reshape(h, w), spp.reshape(h, w), ambiguous.reshape(h, w)
