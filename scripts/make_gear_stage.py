"""Generate ``assets/gear_stage.glb``, the default scene: a steam-punk gear stage.

In the spirit of the test scene of the Alchemy AO talk (McGuire et al., HPG 2011): dense gears
with real teeth at scales from about a centimetre to metres, lying flat, standing upright,
stacked, meshing and leaning on each other, on a round stage platform with thin axles, rods,
railings, spokes and plates. Leaves open floor in the front and around the stage so that
unoccluded flat regions stay in view.

Units are metres, +Y is up. Everything is built with numpy (no shapely, no randomness), and the
binary glTF 2.0 file is written by a small writer below, with one perspective camera.

Usage::

    python scripts/make_gear_stage.py [OUTPUT.glb]
"""

from __future__ import annotations

import json
import math
import struct
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

GENERATOR = "scripts/make_gear_stage.py"
DEFAULT_OUTPUT = Path(__file__).resolve().parents[1] / "assets" / "gear_stage.glb"

STAGE_TOP = 0.30  # y of the stage platform's top face
STAGE_RADIUS = 4.0  # upper tier; the lower tier is STAGE_RADIUS + 0.3
FLOOR_HALF = 6.0  # the floor slab is 12 m x 12 m, top face at y = 0

# The camera: a raised three-quarter view from the front-right (+X, +Z) towards the stage.
CAMERA_EYE = (4.6, 3.2, 5.6)
CAMERA_TARGET = (-0.3, 0.6, -0.5)
CAMERA_YFOV = 0.8  # radians
CAMERA_ASPECT = 1.777
CAMERA_ZNEAR = 0.1
CAMERA_ZFAR = 100.0

# Gear tooth profile over one tooth period (fraction of the period, radius selector):
# 0 = root circle, 1 = tip circle, 2 = mid-flank (pushed outwards for a convex flank).
# The tooth is centred on fraction 0.5 and the gap on fraction 0.
_TOOTH_FRACTIONS = np.array([0.0, 0.1, 0.2, 0.262, 0.35, 0.5, 0.65, 0.738, 0.8, 0.9])
_TOOTH_LEVELS = np.array([0, 0, 0, 2, 1, 1, 1, 2, 0, 0])


# --------------------------------------------------------------------------------------------
# Mesh parts
# --------------------------------------------------------------------------------------------


@dataclass
class Part:
    """Triangles with per-vertex normals: positions (N, 3), normals (N, 3), indices (M, 3)."""

    pos: np.ndarray
    nrm: np.ndarray
    idx: np.ndarray


def _part(pos, nrm, idx) -> Part:
    """Make a part whose triangle winding agrees with its vertex normals (CCW seen from the
    side the normals point to)."""
    pos = np.asarray(pos, dtype=np.float64).reshape(-1, 3)
    nrm = np.asarray(nrm, dtype=np.float64).reshape(-1, 3)
    nrm = nrm / np.linalg.norm(nrm, axis=1, keepdims=True)
    idx = np.asarray(idx, dtype=np.int64).reshape(-1, 3).copy()
    a, b, c = pos[idx[:, 0]], pos[idx[:, 1]], pos[idx[:, 2]]
    geo = np.cross(b - a, c - a)
    want = nrm[idx[:, 0]] + nrm[idx[:, 1]] + nrm[idx[:, 2]]
    flip = np.einsum("ij,ij->i", geo, want) < 0.0
    idx[flip] = idx[flip][:, [0, 2, 1]]
    return Part(pos, nrm, idx)


def concat(parts: list[Part]) -> Part:
    pos, nrm, idx, base = [], [], [], 0
    for p in parts:
        pos.append(p.pos)
        nrm.append(p.nrm)
        idx.append(p.idx + base)
        base += len(p.pos)
    return Part(np.concatenate(pos), np.concatenate(nrm), np.concatenate(idx))


def transform(part: Part, rot: np.ndarray, trans) -> Part:
    """Rigid transform: p -> R p + t (R orthonormal, det +1, so normals rotate with it)."""
    rot = np.asarray(rot, dtype=np.float64)
    return Part(part.pos @ rot.T + np.asarray(trans, dtype=np.float64), part.nrm @ rot.T, part.idx)


def rot_axis(axis, angle: float) -> np.ndarray:
    """Rotation matrix about ``axis`` by ``angle`` radians (right-handed)."""
    k = np.asarray(axis, dtype=np.float64)
    k = k / np.linalg.norm(k)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * kx + (1.0 - math.cos(angle)) * (kx @ kx)


def rot_y_to(direction) -> np.ndarray:
    """A rotation taking local +Y to ``direction``."""
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    y = np.array([0.0, 1.0, 0.0])
    c = float(np.dot(y, d))
    if c > 1.0 - 1e-12:
        return np.eye(3)
    if c < -1.0 + 1e-12:
        return rot_axis((1.0, 0.0, 0.0), math.pi)
    return rot_axis(np.cross(y, d), math.acos(c))


# Orientations of a gear (local axis +Y, tooth profile in the local XZ plane).
FLAT = np.eye(3)
# Upright, axle along world Z: local x -> +X, local y -> +Z, local z -> -Y.
UPRIGHT_Z = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
# Upright, axle along world X: local x -> +Z, local y -> +X, local z -> +Y.
UPRIGHT_X = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])


def circle(radius: float, angles: np.ndarray) -> np.ndarray:
    return np.column_stack([radius * np.cos(angles), radius * np.sin(angles)])


def _segments(radius: float, lo: int = 12, hi: int = 128, chord: float = 0.02) -> int:
    return int(np.clip(math.ceil(2.0 * math.pi * radius / chord), lo, hi))


# Angles are compared on a grid of ANGLE_GRID rad. The topology then does not depend on the
# last bit of arctan2, which differs between CPUs (a tooth and a hole vertex at the same angle
# used to be ordered either way); a value would have to sit within an ulp of a half-grid point
# to flip, and test_topology_survives_last_bit_noise checks it does not.
ANGLE_GRID = 1e-9


def _snap(a: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(a) / ANGLE_GRID) * ANGLE_GRID


def _zipper(outer: np.ndarray, inner: np.ndarray) -> np.ndarray:
    """Triangulate the ring between two closed loops around the origin (both with increasing
    angle, any point counts): indices into vstack([outer, inner])."""
    n, q = len(outer), len(inner)
    two_pi = 2.0 * math.pi
    a0 = math.atan2(outer[0, 1], outer[0, 0])
    ao = np.mod(_snap(np.arctan2(outer[:, 1], outer[:, 0]) - a0), two_pi)
    ao[0] = 0.0
    ai = np.mod(_snap(np.arctan2(inner[:, 1], inner[:, 0]) - a0), two_pi)
    start = int(np.argmin(ai))
    order = np.roll(np.arange(q), -start)
    ai = np.unwrap(ai[order], period=two_pi)
    ao = np.append(ao, two_pi)
    ai = np.append(ai, ai[0] + two_pi)
    tris = []
    i = j = 0
    while i < n or j < q:
        if j == q or (i < n and ao[i + 1] <= ai[j + 1]):
            tris.append((i % n, (i + 1) % n, n + order[j % q]))
            i += 1
        else:
            tris.append((i % n, n + order[(j + 1) % q], n + order[j % q]))
            j += 1
    return np.array(tris, dtype=np.int64)


def _wall(ring: np.ndarray, y0: float, y1: float, sign: float, smooth: bool) -> Part:
    """The vertical wall of a closed loop; ``sign`` +1 faces away from the origin, -1 towards
    it. Smooth walls share vertices with radial normals; faceted walls get a flat normal and
    their own four vertices per quad (crisp tooth edges)."""
    n = len(ring)
    a = ring
    b = np.roll(ring, -1, axis=0)
    i = np.arange(n)
    if smooth:
        pos = np.concatenate(
            [
                np.column_stack([a[:, 0], np.full(n, y0), a[:, 1]]),
                np.column_stack([a[:, 0], np.full(n, y1), a[:, 1]]),
            ]
        )
        radial = np.column_stack([a[:, 0], np.zeros(n), a[:, 1]]) * sign
        nrm = np.concatenate([radial, radial])
        j = (i + 1) % n
        tris = np.concatenate([np.column_stack([i, j, n + j]), np.column_stack([i, n + j, n + i])])
        return _part(pos, nrm, tris)
    edge = b - a
    en = np.column_stack([edge[:, 1], -edge[:, 0]])  # perpendicular of the edge
    mid = (a + b) * 0.5
    en *= np.where(np.einsum("ij,ij->i", en, mid) * sign < 0.0, -1.0, 1.0)[:, None]
    quad = np.stack(
        [
            np.column_stack([a[:, 0], np.full(n, y0), a[:, 1]]),
            np.column_stack([b[:, 0], np.full(n, y0), b[:, 1]]),
            np.column_stack([b[:, 0], np.full(n, y1), b[:, 1]]),
            np.column_stack([a[:, 0], np.full(n, y1), a[:, 1]]),
        ],
        axis=1,
    )  # (n, 4, 3)
    nrm = np.repeat(np.column_stack([en[:, 0], np.zeros(n), en[:, 1]]), 4, axis=0)
    q = 4 * i
    tris = np.concatenate([np.column_stack([q, q + 1, q + 2]), np.column_stack([q, q + 2, q + 3])])
    return _part(quad.reshape(-1, 3), nrm, tris)


def extrude(
    outer: np.ndarray,
    y0: float,
    y1: float,
    inner: np.ndarray | None = None,
    smooth_outer: bool = False,
    smooth_inner: bool = True,
) -> Part:
    """Extrude a closed loop in the local XZ plane from y0 to y1.

    ``outer`` (P, 2) is star-shaped around the origin with strictly increasing angle. ``inner``
    (Q, 2), a smaller loop (any Q), makes a hole: the caps become a ring (zipper-triangulated)
    plus an inner wall. Without a hole the caps are fans from the centre.
    """
    outer = np.asarray(outer, dtype=np.float64)
    n = len(outer)
    parts: list[Part] = []
    for y, s in ((y1, 1.0), (y0, -1.0)):
        if inner is None:
            v2 = np.vstack([[0.0, 0.0], outer])
            i = np.arange(n)
            tris = np.column_stack([np.zeros(n, dtype=np.int64), i + 1, (i + 1) % n + 1])
        else:
            v2 = np.vstack([outer, inner])
            tris = _zipper(outer, np.asarray(inner, dtype=np.float64))
        pos = np.column_stack([v2[:, 0], np.full(len(v2), y), v2[:, 1]])
        nrm = np.tile([0.0, s, 0.0], (len(v2), 1))
        parts.append(_part(pos, nrm, tris))
    parts.append(_wall(outer, y0, y1, 1.0, smooth_outer))
    if inner is not None:
        parts.append(_wall(np.asarray(inner, dtype=np.float64), y0, y1, -1.0, smooth_inner))
    return concat(parts)


def cylinder(radius: float, y0: float, y1: float, segments: int | None = None) -> Part:
    seg = segments or _segments(radius)
    ang = np.linspace(0.0, 2.0 * math.pi, seg, endpoint=False)
    return extrude(circle(radius, ang), y0, y1, smooth_outer=True)


def tube(r_out: float, r_in: float, y0: float, y1: float, segments: int | None = None) -> Part:
    seg = segments or _segments(r_out)
    ang = np.linspace(0.0, 2.0 * math.pi, seg, endpoint=False)
    return extrude(circle(r_out, ang), y0, y1, inner=circle(r_in, ang), smooth_outer=True)


def rod(p0, p1, radius: float, segments: int | None = None) -> Part:
    """A capped cylinder from p0 to p1."""
    p0 = np.asarray(p0, dtype=np.float64)
    p1 = np.asarray(p1, dtype=np.float64)
    d = p1 - p0
    length = float(np.linalg.norm(d))
    return transform(cylinder(radius, 0.0, length, segments), rot_y_to(d), p0)


def box(size, centre=(0.0, 0.0, 0.0), rot: np.ndarray = FLAT) -> Part:
    """A box with flat faces, ``size`` = full extents in its local frame."""
    h = np.asarray(size, dtype=np.float64) * 0.5
    parts = []
    for axis in range(3):
        for s in (-1.0, 1.0):
            u, v = [k for k in range(3) if k != axis]
            corners = np.zeros((4, 3))
            corners[:, axis] = s * h[axis]
            corners[:, u] = np.array([-1.0, 1.0, 1.0, -1.0]) * h[u]
            corners[:, v] = np.array([-1.0, -1.0, 1.0, 1.0]) * h[v]
            nrm = np.zeros((4, 3))
            nrm[:, axis] = s
            parts.append(_part(corners, nrm, [[0, 1, 2], [0, 2, 3]]))
    return transform(concat(parts), rot, centre)


def torus_arc(
    big_r: float, small_r: float, y: float, a0: float, a1: float, nseg: int, nside: int = 10
) -> Part:
    """A rail: a tube of radius ``small_r`` swept around the Y axis at radius ``big_r`` from
    angle a0 to a1 (angles measured in the XZ plane, atan2(z, x)), open at both ends."""
    t = np.linspace(a0, a1, nseg + 1)
    s = np.linspace(0.0, 2.0 * math.pi, nside, endpoint=False)
    tt, ss = np.meshgrid(t, s, indexing="ij")
    radial = np.stack([np.cos(tt), np.zeros_like(tt), np.sin(tt)], axis=-1)
    up = np.array([0.0, 1.0, 0.0])
    nrm = radial * np.cos(ss)[..., None] + up * np.sin(ss)[..., None]
    centre = radial * big_r + up * y
    pos = centre + small_r * nrm
    i, j = np.meshgrid(np.arange(nseg), np.arange(nside), indexing="ij")
    i, j = i.ravel(), j.ravel()
    jn = (j + 1) % nside
    v00, v10 = i * nside + j, (i + 1) * nside + j
    v11, v01 = (i + 1) * nside + jn, i * nside + jn
    tris = np.concatenate([np.column_stack([v00, v10, v11]), np.column_stack([v00, v11, v01])])
    return _part(pos.reshape(-1, 3), nrm.reshape(-1, 3), tris)


# --------------------------------------------------------------------------------------------
# Gears
# --------------------------------------------------------------------------------------------


@dataclass
class Gear:
    """A spur gear. ``radius`` is the pitch radius; the module is 2·radius/teeth. Local frame:
    axle along +Y, the gear spans y in [-thickness/2, thickness/2]; ``rot`` and ``centre`` place
    it in the world. ``phase`` (radians, in the local XZ plane, angle atan2(z, x)) is where a
    tooth gap is centred."""

    name: str
    radius: float
    teeth: int
    thickness: float
    centre: tuple[float, float, float]
    rot: np.ndarray = field(default_factory=lambda: FLAT.copy())
    phase: float = 0.0
    hole: float = 0.0  # axle hole radius (0 = solid)
    spokes: int = 0  # > 0: a rim, a hub and this many spokes
    boss: float = 0.0  # > 0: hub bosses of this height on both faces
    boss_below: bool = True  # False: on the +Y face only (for gears lying on the stage)
    axle: tuple[float, float] | None = None  # (radius, half length) of an axle through it

    @property
    def module(self) -> float:
        return 2.0 * self.radius / self.teeth

    @property
    def tip_radius(self) -> float:
        return self.radius + self.module

    @property
    def root_radius(self) -> float:
        return self.radius - 1.25 * self.module

    def local_to_world(self, local) -> np.ndarray:
        return self.rot @ np.asarray(local, dtype=np.float64) + np.asarray(self.centre)


def tooth_profile(gear: Gear) -> tuple[np.ndarray, np.ndarray]:
    """The closed tooth outline (P, 2) in the local XZ plane, and its angles (P,)."""
    period = 2.0 * math.pi / gear.teeth
    k = np.arange(gear.teeth)[:, None]
    ang = (gear.phase + (k + _TOOTH_FRACTIONS[None, :]) * period).ravel()
    root, tip = gear.root_radius, gear.tip_radius
    levels = np.array([root, tip, root + 0.55 * (tip - root)])
    rad = np.tile(levels[_TOOTH_LEVELS], gear.teeth)
    return circle(1.0, ang) * rad[:, None], ang


def _hole(radius: float) -> np.ndarray:
    seg = _segments(radius, 12, 160, 0.03)
    return circle(radius, np.linspace(0.0, 2.0 * math.pi, seg, endpoint=False) + math.pi / seg)


def gear_part(gear: Gear) -> Part:
    """The gear's triangles in world space (teeth with flat normals, axle and hub smooth)."""
    prof, _ = tooth_profile(gear)
    t = gear.thickness * 0.5
    parts = []
    if gear.spokes:
        rim_in = gear.root_radius - max(0.09 * gear.radius, 2.0 * gear.module)
        hub = max(0.15 * gear.radius, gear.hole + 2.0 * gear.module)
        parts.append(extrude(prof, -t, t, inner=_hole(rim_in)))
        parts.append(tube(hub, gear.hole, -t, t, _segments(hub, 24, 64, 0.03)))
        width = max(0.06 * gear.radius, 1.5 * gear.module)
        length = rim_in - hub * 0.8 + 0.02 * gear.radius
        r_mid = (rim_in + hub * 0.8) * 0.5
        for k in range(gear.spokes):
            a = gear.phase + (k + 0.25) * 2.0 * math.pi / gear.spokes
            rot = rot_axis((0.0, 1.0, 0.0), -a)  # local x -> direction a in the XZ plane
            parts.append(
                box((length, 1.4 * t, width), (r_mid * math.cos(a), 0.0, r_mid * math.sin(a)), rot)
            )
    elif gear.hole > 0.0:
        parts.append(extrude(prof, -t, t, inner=_hole(gear.hole)))
    else:
        parts.append(extrude(prof, -t, t))
    if gear.boss > 0.0:
        r_boss = min(gear.hole * 2.2 + gear.module, 0.8 * gear.root_radius)
        seg = _segments(r_boss, 16, 64, 0.02)
        parts.append(tube(r_boss, gear.hole, t, t + gear.boss, seg))
        if gear.boss_below:
            parts.append(tube(r_boss, gear.hole, -t - gear.boss, -t, seg))
    if gear.axle is not None:
        r_axle, half = gear.axle
        parts.append(cylinder(r_axle, -half, half, _segments(r_axle, 12, 48, 0.015)))
    return transform(concat(parts), gear.rot, gear.centre)


def meshing(parent: Gear, angle: float, name: str, teeth: int, thickness: float, **kw) -> Gear:
    """A gear in the parent's plane, same module, meshing with it in direction ``angle``
    (profile angle in the parent's frame), tooth-in-gap so that the teeth interleave."""
    radius = parent.module * teeth / 2.0
    d = parent.radius + radius
    centre = parent.local_to_world((d * math.cos(angle), 0.0, d * math.sin(angle)))
    p_period = 2.0 * math.pi / parent.teeth
    c_period = 2.0 * math.pi / teeth
    delta = ((angle - parent.phase) / p_period) % 1.0  # parent's profile fraction at contact
    phase = angle + math.pi - (0.5 - delta) * c_period
    return Gear(name, radius, teeth, thickness, tuple(centre), parent.rot.copy(), phase, **kw)


def tooth_towards(gear: Gear, angle: float) -> float:
    """The phase that puts a tooth tip centred on profile angle ``angle``."""
    return angle - 0.5 * 2.0 * math.pi / gear.teeth


def _settle(gear: Gear, axis: int, value: float) -> None:
    """Move ``gear`` along world ``axis`` so that its lowest point on that axis is ``value``."""
    low = float(gear_part(gear).pos[:, axis].min())
    centre = list(gear.centre)
    centre[axis] += value - low
    gear.centre = tuple(centre)


def _tilted(name, radius, teeth, thickness, centre_xz, u, edge_back, edge_height, **kw) -> Gear:
    """A flat gear tilted so that its bottom face rests on the stage at its tip in direction
    ``u`` (horizontal unit vector) and on an edge ``edge_height`` high, ``edge_back`` behind its
    centre (in direction -u)."""
    tip = radius * (1.0 + 2.0 / teeth)
    half = thickness / 2.0
    lo, hi = 0.0, math.radians(60.0)
    for _ in range(60):  # bisection: the bottom face clears the edge by 2 mm
        tilt = 0.5 * (lo + hi)
        c, s_ = math.cos(tilt), math.sin(tilt)
        height = tip * s_ + half * c + edge_back * s_ / c - half / c
        lo, hi = (tilt, hi) if height < edge_height + 0.002 else (lo, tilt)
    normal = np.array([0.0, math.cos(tilt), 0.0]) + math.sin(tilt) * np.asarray(u, float)
    centre = tuple(float(c) for c in centre_xz)
    gear = Gear(name, radius, teeth, thickness, centre, rot_y_to(normal), **kw)
    _settle(gear, 1, STAGE_TOP)
    return gear


def _flat(name, radius, teeth, thickness, x, y_bottom, z, **kw) -> Gear:
    return Gear(name, radius, teeth, thickness, (x, y_bottom + thickness / 2.0, z), FLAT, **kw)


def _layout() -> list[Gear]:
    """All gears of the stage, hand placed (no randomness)."""
    top = STAGE_TOP
    gears: list[Gear] = []

    # --- A: the big upright spoked gear at the back, standing on a tooth, axle along Z.
    a = Gear("A", 1.6, 64, 0.16, (-0.8, 0.0, -1.8), UPRIGHT_Z, hole=0.06, spokes=6, boss=0.04)
    a.phase = tooth_towards(a, math.pi / 2.0)  # profile angle pi/2 points down (-Y)
    a.centre = (-0.8, top + a.tip_radius, -1.8)
    a.axle = (0.06, 0.46)
    gears.append(a)
    # B meshes with A to the right and rests on the stage.
    b_r, b_tip = 0.9, 0.9 + a.module
    s = (top + b_tip - a.centre[1]) / (a.radius + b_r)  # sin of the elevation of B from A
    b = meshing(a, math.asin(-s), "B", 36, 0.14, hole=0.05, boss=0.05, axle=(0.05, 0.22))
    gears.append(b)
    # C: a smaller gear on A's axle in front of it (compound gear).
    gears.append(
        Gear("C", 0.45, 18, 0.1, tuple(a.local_to_world((0, 0.22, 0))), UPRIGHT_Z, 0.1, hole=0.06)
    )
    # C2 meshes with C up and to the left, on a stub axle.
    gears.append(
        meshing(
            gears[-1], math.radians(-150), "C2", 10, 0.1, hole=0.03, boss=0.03, axle=(0.03, 0.12)
        )
    )

    # --- D: a big flat spoked gear at the front-left, with E and F stacked on it.
    d = _flat("D", 1.2, 60, 0.12, -1.5, top, 1.1, hole=0.05, spokes=5)
    gears.append(d)
    e = _flat("E", 0.6, 30, 0.1, -1.5, top + 0.12, 1.1, phase=0.05, hole=0.05)
    gears.append(e)
    gears.append(_flat("F", 0.3, 15, 0.08, -1.5, top + 0.22, 1.1, phase=0.11, hole=0.05))
    # G meshes with D on the stage; G2 meshes with G.
    g = meshing(d, math.radians(-50), "G", 24, 0.12, hole=0.03, axle=(0.03, 0.2))
    gears.append(g)
    gears.append(meshing(g, math.radians(-8), "G2", 14, 0.12, hole=0.02, axle=(0.02, 0.16)))

    # --- H: upright (axle along X) standing on D's rim.
    h = Gear("H", 0.7, 35, 0.1, (0, 0, 0), UPRIGHT_X, hole=0.04, boss=0.04)
    h.phase = tooth_towards(h, -math.pi / 2.0)  # local z -> +Y, so -pi/2 points down
    h.centre = (-2.6, top + 0.12 + h.tip_radius, 1.1)
    gears.append(h)

    # --- I: leaning back against A's front face.
    rot_i = rot_axis((1.0, 0.0, 0.0), math.radians(-25.0)) @ UPRIGHT_Z
    i_gear = Gear("I", 0.8, 40, 0.08, (0.65, 0.0, 0.0), rot_i, hole=0.04)
    _settle(i_gear, 1, top)  # on the stage
    _settle(i_gear, 2, a.centre[2] + a.thickness / 2.0 + 0.001)  # touching A's front face
    gears.append(i_gear)

    # --- J: upright (axle along X) at the right, a tooth touching B's front face.
    j = Gear("J", 0.55, 22, 0.1, (0, 0, 0), UPRIGHT_X, hole=0.04, boss=0.05)
    j.phase = tooth_towards(j, -math.pi / 2.0)
    j.centre = (2.2, top + j.tip_radius, -1.72 + j.tip_radius)
    gears.append(j)

    # --- K: a thin (6 mm) gear plate on the stage, partly tucked under A.
    gears.append(_flat("K", 0.9, 45, 0.006, -2.35, top, -1.05, phase=0.02, hole=0.03))

    # --- L: a pagoda of four flat gears on a vertical axle at the right.
    y = top
    for n_, (r, nt, th) in enumerate(
        [(0.5, 40, 0.07), (0.35, 28, 0.06), (0.225, 18, 0.05), (0.125, 10, 0.05)]
    ):
        gears.append(_flat(f"L{n_}", r, nt, th, 2.75, y, -0.25, phase=0.07 * n_, hole=0.025))
        y += th
    # M: meshes with L0 on the stage.
    gears.append(meshing(gears[-4], math.radians(150), "M", 24, 0.07, hole=0.02))

    # --- Upright gears in a row in front of B (small in front of big), axle along Z.
    x = 0.81
    for n_, (r, nt) in enumerate([(0.25, 20), (0.16, 16), (0.1, 12), (0.06, 12)]):
        g_ = Gear(f"R{n_}", r, nt, 0.05, (0, 0, 0), UPRIGHT_Z, hole=0.01)
        g_.phase = tooth_towards(g_, math.pi / 2.0)
        x += g_.tip_radius
        g_.centre = (x, top + g_.tip_radius, -1.45 + 0.07 * n_)
        x += g_.tip_radius + 0.015
        gears.append(g_)

    # --- S: a centimetre-scale flat gear train on the stage in front (module 1 cm / 5 mm).
    s0 = _flat("S0", 0.12, 24, 0.03, 0.85, top, 0.85, hole=0.008, axle=(0.006, 0.04))
    gears.append(s0)
    s1 = meshing(s0, math.radians(20), "S1", 12, 0.03, hole=0.006, axle=(0.005, 0.035))
    gears.append(s1)
    s2 = meshing(s0, math.radians(140), "S2", 16, 0.03, hole=0.006)
    gears.append(s2)
    s3 = meshing(s1, math.radians(-60), "S3", 10, 0.03)
    gears.append(s3)
    # Stacked small gears on S0 and S2.
    gears.append(_flat("S4", 0.05, 20, 0.02, 0.85, top + 0.03, 0.85, hole=0.008))
    gears.append(_flat("S5", 0.045, 18, 0.02, s2.centre[0], top + 0.03, s2.centre[2], phase=0.1))

    # --- T: tiny gears (module 3-4 mm) scattered on D's rim, E and K, and at A's foot.
    tiny = [
        ("T0", 0.03, 15, -1.5 + 1.095 * math.cos(0.6), top + 0.12, 1.1 + 1.095 * math.sin(0.6)),
        ("T1", 0.02, 10, -1.5 + 1.095 * math.cos(0.75), top + 0.12, 1.1 + 1.095 * math.sin(0.75)),
        ("T2", 0.04, 20, -1.5 + 0.45 * math.cos(-0.9), top + 0.22, 1.1 + 0.45 * math.sin(-0.9)),
        ("T3", 0.015, 10, -1.5 + 0.5 * math.cos(-1.2), top + 0.22, 1.1 + 0.5 * math.sin(-1.2)),
        ("T4", 0.06, 20, -2.1, top + 0.006, -0.75),
        ("T5", 0.03, 15, -2.0, top + 0.006, -0.62),
        ("T6", 0.05, 20, -0.55, top, -1.45),
        ("T7", 0.035, 14, -0.45, top, -1.5),
        ("T8", 0.025, 10, -0.62, top, -1.56),
        ("T9", 0.018, 12, 0.35, top + 0.12, 0.35),  # on P0
        ("T10", 0.08, 24, 0.2, top, 1.25),
        ("T11", 0.03, 12, 0.2, top + 0.025, 1.25),
    ]
    for n_, (name, r, nt, x_, y_, z_) in enumerate(tiny):
        th = 0.025 if r >= 0.05 else 0.015
        gears.append(_flat(name, r, nt, th, x_, y_, z_, phase=0.13 * n_, hole=0.004))
    # T12 meshes with T6 at A's foot; T13 and T14 mesh with T10.
    gears.append(meshing(gears[-6], math.radians(200), "T12", 12, 0.025))
    gears.append(meshing(gears[-3], math.radians(-30), "T13", 12, 0.025, hole=0.004))
    gears.append(meshing(gears[-4], math.radians(100), "T14", 16, 0.025, hole=0.004))

    # --- U: small upright gears on a thin shaft lying on the stage (front-left).
    for n_, (r, nt, xoff) in enumerate([(0.04, 16, 0.0), (0.028, 14, 0.12), (0.04, 16, 0.3)]):
        g_ = Gear(f"U{n_}", r, nt, 0.012, (0, 0, 0), UPRIGHT_X, phase=0.2 * n_, hole=0.004)
        g_.centre = (-0.55 + xoff, top + 0.045, 2.05)  # all on one shaft at 4.5 cm height
        gears.append(g_)
    # --- N: a spoked upright gear (axle along X) at the back-left, standing on the K plate.
    n_gear = Gear(
        "N", 1.0, 40, 0.12, (0, 0, 0), UPRIGHT_X, hole=0.04, spokes=4, boss=0.03, axle=(0.04, 0.3)
    )
    n_gear.phase = tooth_towards(n_gear, -math.pi / 2.0)
    n_gear.centre = (-3.0, top + 0.006 + n_gear.tip_radius, -0.9)
    gears.append(n_gear)

    # --- O: a flat gear tilted, one side on the stage and the other resting on D's rim.
    u = np.array([math.cos(math.radians(80)), 0.0, math.sin(math.radians(80))])
    o_off = 1.45  # centre distance from D
    o_centre = np.array([-1.5, 0.0, 1.1]) + o_off * u
    o_gear = _tilted("O", 0.4, 20, 0.05, o_centre, u, o_off - d.tip_radius, 0.12, phase=0.3)
    o_gear.hole = 0.03
    gears.append(o_gear)

    # --- P: a flat gear meshing with G, with a small upright gear standing on it.
    p0 = meshing(g, math.radians(50), "P0", 20, 0.12, hole=0.03, boss=0.03, boss_below=False)
    gears.append(p0)
    p1 = Gear(
        "P1",
        0.2,
        16,
        0.04,
        (0, 0, 0),
        rot_axis((0, 1, 0), math.radians(30)) @ UPRIGHT_Z,
        hole=0.01,
        boss=0.015,
    )
    p1.phase = tooth_towards(p1, math.pi / 2.0)
    p1.centre = (p0.centre[0] - 0.12, top + 0.12 + p1.tip_radius, p0.centre[2] + 0.05)
    gears.append(p1)

    # --- Q: an upright meshing pair (axle along Z), both resting on the stage.
    q0 = Gear("Q0", 0.4, 20, 0.08, (0, 0, 0), UPRIGHT_Z, hole=0.03, boss=0.03, axle=(0.03, 0.12))
    q0.phase = tooth_towards(q0, math.pi / 2.0)
    q0.centre = (1.2, top + q0.tip_radius, -0.7)
    gears.append(q0)
    q_tip = q0.module * 12 / 2.0 + q0.module
    elev = math.asin((q0.tip_radius - q_tip) / (q0.radius + q0.module * 6))
    gears.append(meshing(q0, math.pi - elev, "Q1", 12, 0.08, hole=0.02, axle=(0.02, 0.1)))

    # --- W: more centimetre gears by the pagoda, the row and J.
    for n_, (r, nt, x_, z_) in enumerate(
        [
            (0.05, 20, 1.6, 0.35),
            (0.03, 12, 1.62, 0.2),
            (0.07, 28, 1.6, -1.1),
            (0.025, 10, 1.7, -1.0),
            (0.04, 16, 2.3, 0.75),
        ]
    ):
        gears.append(_flat(f"W{n_}", r, nt, 0.015, x_, top, z_, phase=0.17 * n_, hole=0.004))

    # --- X: a big spoked upright gear behind B, its axle pointing at the stage centre.
    rad_dir = np.array([math.cos(math.radians(-60)), 0.0, math.sin(math.radians(-60))])
    x_gear = Gear(
        "X",
        1.2,
        48,
        0.12,
        (0, 0, 0),
        rot_y_to(rad_dir),
        hole=0.05,
        spokes=5,
        boss=0.03,
        axle=(0.05, 0.25),
    )
    # Local z of rot_y_to(rad_dir) is horizontal; find the profile angle pointing down.
    down = x_gear.rot.T @ np.array([0.0, -1.0, 0.0])
    x_gear.phase = tooth_towards(x_gear, math.atan2(down[2], down[0]))
    x_gear.centre = tuple(3.0 * rad_dir + np.array([0.0, top + x_gear.tip_radius, 0.0]))
    gears.append(x_gear)

    # --- Y: meshes with G in the middle of the stage, with Y1 stacked on it.
    y_gear = meshing(g, math.radians(-80), "Y", 18, 0.12, hole=0.03)
    gears.append(y_gear)
    gears.append(
        _flat(
            "Y1",
            0.18,
            18,
            0.06,
            y_gear.centre[0],
            top + 0.12,
            y_gear.centre[2],
            phase=0.2,
            hole=0.03,
            axle=(0.03, 0.12),
        )
    )

    # --- Z: meshes with N (same plane) and rests on the stage.
    z_tip = n_gear.module * 22 / 2.0 + n_gear.module
    sin_e = (top + z_tip - n_gear.centre[1]) / (n_gear.radius + n_gear.module * 11)
    gears.append(meshing(n_gear, math.asin(sin_e), "Z", 22, 0.12, hole=0.03, boss=0.04))

    # --- Coins: three gears stacked off-centre on the thin plate bridge.
    y = top + 0.068
    for n_, (r, nt, dx, dz) in enumerate(
        [(0.2, 20, 0.0, 0.0), (0.15, 18, 0.05, -0.04), (0.1, 14, 0.02, -0.08)]
    ):
        gears.append(
            _flat(f"Coin{n_}", r, nt, 0.02, -2.55 + dx, y, 2.45 + dz, phase=0.3 * n_, hole=0.01)
        )
        y += 0.02

    # --- AA/AB: an upright meshing pair (axle along Z) standing on the K plate.
    aa = Gear("AA", 0.45, 36, 0.06, (-1.9, 0.0, -1.25), UPRIGHT_Z, hole=0.02, boss=0.03)
    aa.phase = tooth_towards(aa, math.pi / 2.0)
    _settle(aa, 1, top + 0.006)
    gears.append(aa)
    ab_tip = aa.module * 7.0  # 12 teeth: pitch radius 6 modules, tip 7
    sin_e = (top + 0.006 + ab_tip - aa.centre[1]) / (aa.radius + aa.module * 6.0)
    gears.append(meshing(aa, math.pi - math.asin(-sin_e), "AB", 12, 0.06, hole=0.015))

    # --- V: a small gear tilted against the pagoda's lowest tier.
    l0 = next(g_ for g_ in gears if g_.name == "L0")
    u = np.array([math.cos(math.radians(100)), 0.0, math.sin(math.radians(100))])
    v_centre = np.array([l0.centre[0], 0.0, l0.centre[2]]) + (l0.tip_radius + 0.1) * u
    v_gear = _tilted("V", 0.18, 18, 0.03, v_centre, u, 0.1, l0.thickness)
    v_gear.hole = 0.01
    gears.append(v_gear)
    return gears


GEARS: list[Gear] = _layout()


def gear_radii() -> dict[str, float]:
    """Pitch radius (m) of every gear, by name."""
    return {g.name: g.radius for g in GEARS}


# --------------------------------------------------------------------------------------------
# The rest of the stage
# --------------------------------------------------------------------------------------------


def stage_part() -> Part:
    lower = cylinder(STAGE_RADIUS + 0.3, 0.0, STAGE_TOP - 0.15, 192)
    upper = cylinder(STAGE_RADIUS, STAGE_TOP - 0.15, STAGE_TOP, 192)
    return concat([lower, upper])


def floor_part(cells: int = 24) -> Part:
    """The floor slab; its top face is a grid so that no triangle is huge."""
    f = FLOOR_HALF
    slab = box((2 * f, 0.1, 2 * f), (0.0, -0.05, 0.0))
    keep = slab.nrm[:, 1] < 0.5  # drop the slab's own top face (4 vertices, 2 triangles)
    remap = np.cumsum(keep) - 1
    tris_kept = slab.idx[keep[slab.idx].all(axis=1)]
    slab = Part(slab.pos[keep], slab.nrm[keep], remap[tris_kept])
    g = np.linspace(-f, f, cells + 1)
    gx, gz = np.meshgrid(g, g, indexing="ij")
    pos = np.column_stack([gx.ravel(), np.zeros(gx.size), gz.ravel()])
    i, j = np.meshgrid(np.arange(cells), np.arange(cells), indexing="ij")
    v = (i * (cells + 1) + j).ravel()
    tris = np.concatenate(
        [
            np.column_stack([v, v + 1, v + cells + 2]),
            np.column_stack([v, v + cells + 2, v + cells + 1]),
        ]
    )
    top = _part(pos, np.tile([0.0, 1.0, 0.0], (len(pos), 1)), tris)
    return concat([slab, top])


def frame_part() -> Part:
    """A's axle pillars, the pagoda and U axles, the railing."""
    top = STAGE_TOP
    a = GEARS[0]
    parts = []
    ax, ay, az = a.centre
    for dz in (-0.36, 0.36):
        parts.append(box((0.14, ay - top + 0.08, 0.08), (ax, (ay + top + 0.08) / 2, az + dz)))
        parts.append(box((0.3, 0.03, 0.16), (ax, top + 0.015, az + dz)))  # foot plate
    # Pagoda axle and D's axle (vertical).
    parts.append(rod((2.75, top, -0.25), (2.75, top + 0.5, -0.25), 0.025))
    parts.append(rod((-1.5, top, 1.1), (-1.5, top + 0.62, 1.1), 0.05))
    parts.append(tube(0.09, 0.05, top + 0.3, top + 0.34, 48))  # collar on F
    parts[-1] = transform(parts[-1], FLAT, (-1.5, 0.0, 1.1))
    # Shaft through the U gears, lying on small V-blocks.
    parts.append(rod((-0.75, top + 0.045, 2.05), (-0.1, top + 0.045, 2.05), 0.004, 10))
    for x in (-0.7, -0.15):
        parts.append(box((0.02, 0.04, 0.05), (x, top + 0.02, 2.05)))
    # The railing round the back of the stage.
    r_rail, a0, a1 = STAGE_RADIUS - 0.15, math.radians(120), math.radians(340)
    n_posts = 23
    for k in range(n_posts):
        t = a0 + (a1 - a0) * k / (n_posts - 1)
        base = (r_rail * math.cos(t), top, r_rail * math.sin(t))
        parts.append(rod(base, (base[0], top + 1.0, base[2]), 0.02, 16))
    parts.append(torus_arc(r_rail, 0.02, top + 0.98, a0, a1, 240, 12))
    parts.append(torus_arc(r_rail, 0.01, top + 0.5, a0, a1, 240, 8))
    return concat(parts)


def rods_plates_part() -> Part:
    """Thin rods lying on the stage and thin plates propped up on blocks."""
    top = STAGE_TOP
    parts = [
        rod((0.9, top + 0.012, 0.3), (2.4, top + 0.012, 1.1), 0.012),
        rod((1.1, top + 0.036, 1.0), (1.73, top + 0.036, 0.44), 0.012),  # crosses the first
        rod((1.4, top + 0.008, 0.0), (1.7, top + 0.008, 1.3), 0.008),
        # A rod leaning from the stage onto the railing's top rail.
        rod((-2.0, top + 0.01, -2.2), (-2.55, top + 0.98, -2.72), 0.01),
    ]
    # A thin plate bridging two blocks (a 6 cm gap under it).
    for x in (-2.85, -2.25):
        parts.append(box((0.06, 0.06, 0.36), (x, top + 0.03, 2.45)))
    parts.append(box((0.7, 0.008, 0.45), (-2.55, top + 0.064, 2.45)))
    # A thin plate leaning against J.
    rot = rot_axis((0.0, 0.0, 1.0), math.radians(-18))
    parts.append(box((0.006, 0.7, 0.45), (2.2 + 0.15, top + 0.33, -0.95), rot))
    return concat(parts)


def build() -> list[tuple[str, Part]]:
    """All meshes of the scene, world space: (name, Part)."""
    meshes = [("floor", floor_part()), ("stage", stage_part())]
    for g in GEARS:
        meshes.append((f"gear_{g.name}_r{g.radius:.3f}", gear_part(g)))
    meshes.append(("frame_rail", frame_part()))
    meshes.append(("rods_plates", rods_plates_part()))
    return meshes


# --------------------------------------------------------------------------------------------
# glTF 2.0 binary writer
# --------------------------------------------------------------------------------------------


def look_at_matrix(eye, target, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """Camera-to-world (4, 4) for a glTF camera at ``eye`` looking at ``target`` (the camera
    looks down its local -Z with +Y up)."""
    eye = np.asarray(eye, dtype=np.float64)
    f = np.asarray(target, dtype=np.float64) - eye
    f /= np.linalg.norm(f)
    s = np.cross(f, np.asarray(up, dtype=np.float64))
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = s, u, -f, eye
    return m


def write_glb(meshes: list[tuple[str, Part]], path: Path) -> dict:
    """Write ``meshes`` and the camera to ``path``; returns the glTF JSON."""
    blob = bytearray()
    views, accessors, gl_meshes, nodes = [], [], [], []

    def add_view(data: bytes, target: int) -> int:
        while len(blob) % 4:
            blob.append(0)
        views.append(
            {"buffer": 0, "byteOffset": len(blob), "byteLength": len(data), "target": target}
        )
        blob.extend(data)
        return len(views) - 1

    for name, part in meshes:
        pos = np.ascontiguousarray(part.pos, dtype=np.float32)
        nrm = np.ascontiguousarray(part.nrm, dtype=np.float32)
        idx = np.ascontiguousarray(part.idx, dtype=np.uint32).ravel()
        attrs = {}
        for key, arr in (("POSITION", pos), ("NORMAL", nrm)):
            acc = {
                "bufferView": add_view(arr.tobytes(), 34962),
                "componentType": 5126,
                "count": len(arr),
                "type": "VEC3",
            }
            if key == "POSITION":
                acc["min"] = [float(v) for v in arr.min(axis=0)]
                acc["max"] = [float(v) for v in arr.max(axis=0)]
            accessors.append(acc)
            attrs[key] = len(accessors) - 1
        accessors.append(
            {
                "bufferView": add_view(idx.tobytes(), 34963),
                "componentType": 5125,
                "count": len(idx),
                "type": "SCALAR",
                "min": [int(idx.min())],
                "max": [int(idx.max())],
            }
        )
        gl_meshes.append(
            {
                "name": name,
                "primitives": [
                    {"attributes": attrs, "indices": len(accessors) - 1, "material": 0, "mode": 4}
                ],
            }
        )
        nodes.append({"name": name, "mesh": len(gl_meshes) - 1})

    cam = look_at_matrix(CAMERA_EYE, CAMERA_TARGET)
    nodes.append(
        {
            "name": "camera_main",
            "camera": 0,
            "matrix": [float(v) for v in cam.T.ravel()],  # glTF matrices are column-major
        }
    )
    while len(blob) % 4:
        blob.append(0)
    gltf = {
        "asset": {"version": "2.0", "generator": GENERATOR},
        "scene": 0,
        "scenes": [{"name": "gear_stage", "nodes": list(range(len(nodes)))}],
        "nodes": nodes,
        "meshes": gl_meshes,
        "cameras": [
            {
                "name": "main",
                "type": "perspective",
                "perspective": {
                    "yfov": CAMERA_YFOV,
                    "aspectRatio": CAMERA_ASPECT,
                    "znear": CAMERA_ZNEAR,
                    "zfar": CAMERA_ZFAR,
                },
            }
        ],
        "materials": [
            {
                "name": "grey",
                "pbrMetallicRoughness": {
                    "baseColorFactor": [0.8, 0.8, 0.8, 1.0],
                    "metallicFactor": 0.0,
                    "roughnessFactor": 0.8,
                },
                "alphaMode": "OPAQUE",
                "doubleSided": False,
            }
        ],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": len(blob)}],
    }
    js = json.dumps(gltf, separators=(",", ":")).encode("utf-8")
    js += b" " * (-len(js) % 4)
    total = 12 + 8 + len(js) + 8 + len(blob)
    out = bytearray(struct.pack("<4sII", b"glTF", 2, total))
    out += struct.pack("<I4s", len(js), b"JSON") + js
    out += struct.pack("<I4s", len(blob), b"BIN\x00") + blob
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(bytes(out))
    return gltf


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    path = Path(argv[0]) if argv else DEFAULT_OUTPUT
    meshes = build()
    write_glb(meshes, path)
    tris = sum(len(p.idx) for _, p in meshes)
    verts = sum(len(p.pos) for _, p in meshes)
    lo = np.min([p.pos.min(axis=0) for _, p in meshes], axis=0)
    hi = np.max([p.pos.max(axis=0) for _, p in meshes], axis=0)
    radii = [g.radius for g in GEARS]
    print(f"{path}: {len(meshes)} meshes, {len(GEARS)} gears, {tris} triangles, {verts} vertices")
    print(f"bounds {np.round(lo, 3).tolist()} .. {np.round(hi, 3).tolist()}")
    print(f"gear pitch radii {min(radii):.3f} .. {max(radii):.3f} m")
    print(f"size {path.stat().st_size / 1e6:.2f} MB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
