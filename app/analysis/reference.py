"""World-space ray-traced ground truth for the screen-space estimators (docs/algorithms.md §5, §5b).

At every visible pixel of a rendered frame, rays start from the G-buffer position that the
screen-space shaders read (so silhouettes match pixel for pixel), offset by ε along the
geometric normal, and go into the scene's triangles (Embree through ``embreex``), cut at r.

Definitions (§5b). For a falloff f and a ray weighting w (cosine or uniform over the
hemisphere of the geometric normal n̂), with t the distance to the first hit:

    O_f = E_w[ f(t) · [t < r] ],   A_f = 1 − O_f ∈ [0, 1].

The falloffs (:data:`FALLOFFS`), each the truth that one estimator implies:

- ``ao`` (cosine, f = 1): plain binary near-field AO within r; the analytic cases of §5
  (plane → 1, floor at distance x from a wall → 1 − (acos c − c·√(1 − c²))/π, c = min(1, x/r)).
- ``alchemy`` (cosine, f = g): Zhukov's obscurance with the talk's falloff
  g(t) = u·t·max(u, t)⁻², which rises linearly to 1 at t = u and falls as u/t beyond; max g = 1,
  so g needs no further normalisation. The talk sets σ = π·u, so u = σ/π; the truth must not
  move with the σ under test (σ is what calibration fits), so u is fixed by the reference:
  by default u = r/π, the talk's σ = r read as π·u. The shipped σ = SIGMA_PER_R·r
  (app.params) is the least-squares fit of the estimator to this fixed truth.
  g(0) = 0: a contact occluder contributes nothing (A_g → 1 at a crease, A_ao → ½).
- ``hbao`` (uniform, f = 1 − (t/r)²): HBAO integrates (sin h − sin t)·W over azimuth, which is
  the solid angle (not the cosine-weighted one) below the horizon, attenuated by
  W = 1 − (dist/R)²; per ray that is the uniform-hemisphere obscurance with W at the hit.
- ``vo`` (uniform, f = 1 − (t/r)³): volumetric obscurance of a sphere of radius r centred on P
  (λ = 0), with everything beyond the first hit along a ray counted as occupied and the
  half-space behind the surface solid: A = 2(1 − VO) = E_uniform[(min(t, r)/r)³].

Falloffs that share a weighting are accumulated from the same rays (``ao`` with ``alchemy``,
``hbao`` with ``vo``), so asking for one also gives the other.

Sampling. Ray j (0, 1, 2 … across passes) at a pixel uses the R2 low-discrepancy point
frac(s + (j+1)·(1/φ₂, 1/φ₂²)), φ₂ the plastic number, with a per-pixel Cranley–Patterson shift
s drawn from ``numpy.random.default_rng(seed)`` over the whole (h, w) grid: reproducible, and
the same N rays whatever the pass split. With ``seeding="position"`` the shift comes instead
from a hash of the world-space cube of side ``cell`` that the pixel's surface point lies in
(:func:`position_shifts`), so a point keeps its rays while the camera moves (the motion
command's truth); the cache key then holds the seeding and the cell. Directions: Malley's
method (cosine) or cos θ = u₁ (uniform) in an orthonormal basis from n̂ (Duff et al. 2017).
Origin P + ε·n̂ with ε = 10⁻⁴ × the scene diagonal by default, tfar = r: a flat plane gives
exactly A = 1.

Normals. ``normals="gbuffer"`` takes n̂ from the G-buffer: with the pipeline's
``normals = "face"`` (the default) that is the geometric normal, on the camera's side. With
``normals = "interpolated"`` use ``normals="hit"``: n̂ is then the geometric normal of the
triangle that a primary ray from the eye through P hits, turned towards the eye
(:func:`reference_for` picks this by itself).

Alpha. Triangles of glTF MASK materials are tested like the G-buffer shader does
(factor·alpha/255 < cutoff ⇒ transparent; nearest texel, repeat wrap): a ray that lands on a
transparent texel goes on through it. BLEND is opaque, as in the G-buffer.

Standard error: the naive per-pixel estimate √(var/N) of the ray values. For the QMC sampler it
is 3–4× pessimistic (§5b), a safe stopping rule. Sky pixels (position w = 0) get A = 1,
standard error 0 and ``mask = False``.

Cache: results are saved as ``.npz`` under ``$AOSTUDIO_CACHE/reference/`` (default
``~/.cache/aostudio/reference/``), keyed by the scene's content hash, the G-buffer itself, the
view and projection matrices, the size, r, the weighting, u, N, seed, ε, the normal source and
:data:`SAMPLER_VERSION`. Bump the version whenever a change alters the numbers. Entries are
written atomically and checked by content when read: the key it was written for, every array's
shape and dtype, finite sums within [0, N]. One that fails (truncated, empty, arrays missing
or of the wrong length, NaN sums, another :data:`CACHE_FORMAT`, copied under another key) is
reported in one warning and recomputed.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import threading
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

__all__ = [
    "FALLOFFS",
    "SAMPLER_VERSION",
    "SEEDINGS",
    "Falloff",
    "Reference",
    "ReferenceResult",
    "Tracer",
    "cache_dir",
    "compute",
    "reference_for",
]

SAMPLER_VERSION = 2
# The layout of a cache entry (the arrays in the .npz); an entry of another layout, or none,
# is recomputed.
CACHE_FORMAT = 2  # 2: the entry records its key
PLASTIC = 1.32471795724474602596  # φ₂, the root of x³ = x + 1
R2_ALPHA = (1.0 / PLASTIC, 1.0 / PLASTIC**2)
EPSILON_FRACTION = 1e-4  # ε = EPSILON_FRACTION × scene diagonal
CHUNK_RAYS = 1 << 19  # rays per Embree call (≈ 6 MB per float32 (n, 3) array)
MAX_ALPHA_LAYERS = 32  # transparent texels a ray may pass through before it counts as a miss


# --------------------------------------------------------------------------------------------
# Falloffs
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Falloff:
    """f(t) for hits t < r, as float32 values in [0, 1]; ``weighting`` = cosine | uniform."""

    name: str
    weighting: str
    f: Callable[[np.ndarray, float, float], np.ndarray]
    doc: str


def _f_binary(t, r, u):
    return np.ones_like(t)


def _f_alchemy(t, r, u):
    m = np.maximum(t, np.float32(u))
    return (np.float32(u) * t) / (m * m)


def _f_hbao(t, r, u):
    q = t * np.float32(1.0 / r)
    return np.float32(1.0) - q * q


def _f_vo(t, r, u):
    q = t * np.float32(1.0 / r)
    return np.float32(1.0) - q * q * q


FALLOFFS: dict[str, Falloff] = {
    "ao": Falloff("ao", "cosine", _f_binary, "binary near-field AO within r"),
    "alchemy": Falloff("alchemy", "cosine", _f_alchemy, "g(t) = u·t·max(u, t)⁻², u = σ/π"),
    "hbao": Falloff("hbao", "uniform", _f_hbao, "uniform solid angle, W = 1 − (t/r)²"),
    "vo": Falloff("vo", "uniform", _f_vo, "uniform solid angle, 1 − (t/r)³ (sphere volume)"),
}


# One trace per weighting gives every falloff of that weighting; these are the ones traced (and
# cached), so a second falloff of the same family costs nothing.
TRACED_AS = {"cosine": "alchemy", "uniform": "hbao"}


def traced_as(falloff: str) -> str:
    """The falloff whose trace also yields ``falloff`` (the same weighting)."""
    if falloff not in FALLOFFS:
        raise ValueError(f"falloff {falloff!r}: must be one of {', '.join(FALLOFFS)}")
    return TRACED_AS[FALLOFFS[falloff].weighting]


def _family(falloff: str) -> tuple[str, ...]:
    if falloff not in FALLOFFS:
        raise ValueError(f"falloff {falloff!r}: must be one of {', '.join(FALLOFFS)}")
    w = FALLOFFS[falloff].weighting
    return tuple(n for n, f in FALLOFFS.items() if f.weighting == w)


# --------------------------------------------------------------------------------------------
# Embree
# --------------------------------------------------------------------------------------------


class Tracer:
    """The scene's triangles in one Embree BVH; first-hit distances along rays.

    Thread-safe for concurrent :meth:`distances` calls (Embree's scene is read-only after the
    first commit; ``embreex`` releases the GIL while it traces)."""

    def __init__(self, scene):
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh

        self._scene = rtcore_scene.EmbreeScene()
        self._geoms = []
        self._masked: dict[int, object] = {}
        for m in scene.meshes:
            if len(m.indices) == 0:
                continue
            gid = len(self._geoms)
            self._geoms.append(
                TriangleMesh(
                    self._scene,
                    np.ascontiguousarray(m.positions, np.float32),
                    np.ascontiguousarray(m.indices, np.int32),
                )
            )
            if m.alpha is not None:
                self._masked[gid] = m
        self.triangles = sum(len(m.indices) for m in scene.meshes)
        # Commit now, on one thread, before any concurrent use.
        one = np.zeros((1, 3), np.float32)
        self._scene.run(one, np.array([[0, 0, 1]], np.float32), dists=np.ones(1, np.float32))

    def distances(self, origins: np.ndarray, directions: np.ndarray, tfar: float) -> np.ndarray:
        """(n,) float32 distance to the first opaque hit, ``tfar`` where there is none."""
        dists = np.full(len(origins), tfar, np.float32)  # Embree writes into this array
        if not self._masked:
            return self._scene.run(origins, directions, dists=dists, query="DISTANCE")
        return self._trace_masked(origins, directions, dists)["tfar"]

    def first_hits(self, origins, directions, tfar: np.ndarray) -> dict[str, np.ndarray]:
        """The first opaque hits: ``tfar`` (n,), ``geomID`` (n,) (−1 = none), ``Ng`` (n, 3)."""
        dists = np.array(tfar, np.float32)
        if not self._masked:
            return self._scene.run(origins, directions, dists=dists, query="INTERSECT", output=True)
        return self._trace_masked(origins, directions, dists)

    def _trace_masked(self, origins, directions, tfar) -> dict[str, np.ndarray]:
        """Trace through transparent texels of alpha-masked meshes, up to MAX_ALPHA_LAYERS."""
        n = len(origins)
        out = {
            "tfar": tfar.copy(),
            "geomID": np.full(n, -1, np.int32),
            "Ng": np.zeros((n, 3), np.float32),
        }
        todo = np.arange(n)
        start = np.zeros(n, np.float32)
        for _ in range(MAX_ALPHA_LAYERS):
            o = origins[todo] + directions[todo] * start[todo, None]
            hit = self._scene.run(
                np.ascontiguousarray(o, np.float32),
                np.ascontiguousarray(directions[todo], np.float32),
                dists=(tfar[todo] - start[todo]).astype(np.float32),
                query="INTERSECT",
                output=True,
            )
            is_hit = hit["geomID"] >= 0
            clear = np.zeros(len(todo), bool)
            for gid, mesh in self._masked.items():
                sel = np.flatnonzero(is_hit & (hit["geomID"] == gid))
                if len(sel):
                    clear[sel] = _transparent(
                        mesh, hit["primID"][sel], hit["u"][sel], hit["v"][sel]
                    )
            final = is_hit & ~clear
            idx = todo[final]
            out["tfar"][idx] = start[idx] + hit["tfar"][final]
            out["geomID"][idx] = hit["geomID"][final]
            out["Ng"][idx] = hit["Ng"][final]
            # Step just past the transparent texel and go on.
            t = start[todo[clear]] + hit["tfar"][clear]
            todo = todo[clear]
            start[todo] = t + np.float32(1e-6) * np.maximum(t, np.float32(1))
            todo = todo[start[todo] < tfar[todo]]
            if not len(todo):
                break
        return out


def _transparent(mesh, prim: np.ndarray, bu: np.ndarray, bv: np.ndarray) -> np.ndarray:
    """The G-buffer's alpha test at barycentrics (u, v) of triangles ``prim``: True = discard."""
    a = mesh.alpha
    if a.texture is None:
        return np.full(len(prim), a.factor < a.cutoff)
    tri = mesh.indices[prim]
    uv = (
        (1 - bu - bv)[:, None] * mesh.uv[tri[:, 0]]
        + bu[:, None] * mesh.uv[tri[:, 1]]
        + bv[:, None] * mesh.uv[tri[:, 2]]
    )
    h, w = a.texture.shape[:2]
    x = np.floor((uv[:, 0] - np.floor(uv[:, 0])) * w).astype(np.int64) % w
    y = np.floor((uv[:, 1] - np.floor(uv[:, 1])) * h).astype(np.int64) % h
    return a.factor * a.texture[y, x].astype(np.float32) / 255.0 < a.cutoff


# --------------------------------------------------------------------------------------------
# Geometry helpers
# --------------------------------------------------------------------------------------------


def _camera_to_world(view: np.ndarray):
    view = np.asarray(view, np.float64)
    R, t = view[:3, :3], view[:3, 3]
    return R.T, -R.T @ t  # rotation camera → world, eye position


def _rotation_to(k: np.ndarray) -> np.ndarray:
    """An orthonormal (3, 3) Q with Q @ k = +z."""
    k = k / np.linalg.norm(k)
    a = np.cross(k, [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    return np.stack([a, np.cross(k, a), k])


# Duff et al.'s basis jumps where n̂·k changes sign (k = +z in the paper). Rotating k off the
# axes keeps the floors and walls of real scenes (normals along ±x, ±y, ±z) far from that jump,
# so a normal that wobbles by float round-off keeps its basis and its rays.
_BASIS_Q = _rotation_to(np.array([1.0, 2.0, 3.0]))


def _basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tangent T and bitangent B with (T, B, n) orthonormal (Duff et al. 2017, in a frame
    rotated by :data:`_BASIS_Q`), (m, 3) each."""
    x, y, z = (n @ _BASIS_Q.T).T
    sign = np.where(z >= 0, 1.0, -1.0)
    a = -1.0 / (sign + z)
    b = x * y * a
    T = np.stack([1.0 + sign * x * x * a, sign * b, -sign * x], 1)
    B = np.stack([b, sign + y * y * a, -y], 1)
    return T @ _BASIS_Q, B @ _BASIS_Q


def _r2(j0: int, k: int) -> tuple[np.ndarray, np.ndarray]:
    """R2 points j0 … j0+k−1 without shift: (k,) float64 each."""
    j = np.arange(j0 + 1, j0 + k + 1, dtype=np.float64)
    return np.modf(j * R2_ALPHA[0])[0], np.modf(j * R2_ALPHA[1])[0]


def _directions(u1: np.ndarray, c: np.ndarray, s: np.ndarray, T, B, N, weighting: str):
    """(m, k, 3) float32 directions from u₁ (m, k) and cos/sin of the azimuth (m, k)."""
    if weighting == "cosine":  # Malley: uniform on the disk, projected up
        rho = np.sqrt(u1)
        z = np.sqrt(np.float32(1) - u1)
    else:  # uniform solid angle: cos θ uniform in [0, 1)
        z = u1
        rho = np.sqrt(np.maximum(np.float32(1) - u1 * u1, np.float32(0)))
    local = np.stack([rho * c, rho * s, z], axis=-1)  # (m, k, 3) in the (T, B, n) frame
    return np.matmul(local, np.stack([T, B, N], axis=1))  # (m, k, 3) @ (m, 3, 3)


# The two ways a pixel's rays are seeded: by its pixel (a fixed random grid over the image,
# the default) or by the surface point it shows (a hash of the world-space cell it lies in),
# so that a point keeps its rays from frame to frame while the camera moves (app/analysis/
# motion.py: the truth's own flicker is then its noise along the path, not a new draw).
SEEDINGS = ("pixel", "position")


def _mix64(x: np.ndarray) -> np.ndarray:
    """splitmix64's finaliser on uint64 (wrapping arithmetic): a well-mixed 64-bit hash."""
    x = x ^ (x >> np.uint64(30))
    x = x * np.uint64(0xBF58476D1CE4E5B9)
    x = x ^ (x >> np.uint64(27))
    x = x * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))


def position_shifts(P: np.ndarray, cell: float, seed: int = 0) -> np.ndarray:
    """(m, 2) float64 in [0, 1): the Cranley–Patterson shift and the azimuth turn of the rays
    at world points ``P`` (m, 3), from a hash of the ``cell``-sized cube each lies in. Points in
    one cube share their rays; a point seen again from another camera gets the same ones."""
    k = np.floor(np.asarray(P, np.float64) / float(cell)).astype(np.int64).view(np.uint64)
    with np.errstate(over="ignore"):
        h = _mix64(np.uint64(seed) + np.uint64(0x9E3779B97F4A7C15))
        for i in range(3):
            h = _mix64(h ^ (k[:, i] + np.uint64(0x9E3779B97F4A7C15) * np.uint64(i + 1)))
        a = _mix64(h ^ np.uint64(1))
    # The top 53 bits of each word as a double in [0, 1).
    return np.stack([(h >> np.uint64(11)), (a >> np.uint64(11))], 1) * (2.0**-53)


# --------------------------------------------------------------------------------------------
# Progressive accumulation
# --------------------------------------------------------------------------------------------


class Reference:
    """Progressive ray-traced truth for one frame.

    ``position``, ``normal``: camera-space (h, w, 4) float32 from ``Pipeline.read_gbuffer``
    (w = 1 on geometry); ``view``: the frame's (4, 4) world → camera matrix (``FrameInfo.view``);
    ``r``: the radius (m); ``falloff``: a key of :data:`FALLOFFS`; ``u``: Alchemy's g
    parameter (m, default r/π); ``epsilon``: the origin offset (m, default 10⁻⁴ × diagonal);
    ``normals``: "gbuffer" (face-normal G-buffer) or "hit" (primary-ray triangle normals).

    ``step(rays)`` traces that many more rays at every scene pixel; ``mean()`` is A (h, w)
    float32 in [0, 1], ``stderr()`` its per-pixel standard error, ``rays_done`` the count."""

    def __init__(
        self,
        scene,
        position: np.ndarray,
        normal: np.ndarray,
        view: np.ndarray,
        r: float,
        falloff: str = "ao",
        *,
        u: float | None = None,
        seed: int = 0,
        epsilon: float | None = None,
        normals: str = "gbuffer",
        threads: int = 2,
        tracer: Tracer | None = None,
        seeding: str = "pixel",
        cell: float | None = None,
    ):
        position = np.asarray(position)
        normal = np.asarray(normal)
        if position.ndim != 3 or position.shape[2] != 4 or normal.shape != position.shape:
            raise ValueError(
                f"reference: position {position.shape} and normal {normal.shape} must both be "
                "(h, w, 4) camera-space arrays from Pipeline.read_gbuffer()"
            )
        if not (math.isfinite(r) and r > 0):
            raise ValueError(f"reference: r = {r}: must be a finite radius > 0 (m)")
        if normals not in ("gbuffer", "hit"):
            raise ValueError(f"reference: normals = {normals!r}: must be 'gbuffer' or 'hit'")
        if seeding not in SEEDINGS:
            raise ValueError(f"reference: seeding = {seeding!r}: must be one of {SEEDINGS}")
        if seeding == "position" and not (cell is not None and math.isfinite(cell) and cell > 0):
            raise ValueError(f"reference: cell = {cell}: position seeding needs a cell > 0 (m)")
        self.seeding = seeding
        self.cell = float(cell) if seeding == "position" else None
        self.family = _family(falloff)
        self.falloff = falloff
        self.weighting = FALLOFFS[falloff].weighting
        self.r = float(r)
        self.u = float(r / math.pi if u is None else u)
        if not (math.isfinite(self.u) and self.u > 0):
            raise ValueError(f"reference: u = {u}: must be > 0 (m); Alchemy's u = σ/π")
        self.seed = int(seed)
        self.epsilon = float(EPSILON_FRACTION * scene.diagonal if epsilon is None else epsilon)
        self.normals = normals
        self.threads = max(1, int(threads))
        self.shape = position.shape[:2]
        h, w = self.shape

        self.mask = (position[..., 3] != 0) & np.isfinite(position[..., :3]).all(-1)
        self.tracer = tracer or Tracer(scene)
        R, eye = _camera_to_world(view)
        P = position[self.mask][:, :3].astype(np.float64) @ R.T + eye
        if normals == "hit":
            N = self._hit_normals(P, eye, normal[self.mask][:, :3] @ R.T)
        else:
            N = normal[self.mask][:, :3].astype(np.float64) @ R.T
        length = np.linalg.norm(N, axis=1, keepdims=True)
        N = np.where(length > 1e-12, N / np.maximum(length, 1e-30), [0.0, 0.0, 1.0])
        T, B = _basis(N)
        self._P = np.ascontiguousarray(P + self.epsilon * N, np.float32)
        self._T = T.astype(np.float32)
        self._B = B.astype(np.float32)
        self._N = N.astype(np.float32)
        if seeding == "position":
            shift = position_shifts(P, self.cell, self.seed)
        else:
            shift = np.random.default_rng(self.seed).random((h, w, 2))[self.mask]
        self._s1 = shift[:, 0].astype(np.float32)
        phi = 2.0 * math.pi * shift[:, 1]
        self._cs = np.cos(phi).astype(np.float32)
        self._ss = np.sin(phi).astype(np.float32)
        m = len(self._P)
        self._sum = {f: np.zeros(m, np.float64) for f in self.family}
        self._sum2 = {f: np.zeros(m, np.float64) for f in self.family}
        self.rays_done = 0
        self.trace_seconds = 0.0

    @property
    def pixels(self) -> int:
        return len(self._P)

    def _hit_normals(self, P: np.ndarray, eye: np.ndarray, fallback: np.ndarray) -> np.ndarray:
        v = P - eye
        dist = np.linalg.norm(v, axis=1)
        d = v / np.maximum(dist, 1e-30)[:, None]
        hit = self.tracer.first_hits(
            np.repeat(eye[None].astype(np.float32), len(P), 0),
            d.astype(np.float32),
            (dist * 1.001 + self.epsilon).astype(np.float32),
        )
        Ng = hit["Ng"].astype(np.float64)
        ok = (hit["geomID"] >= 0) & (np.linalg.norm(Ng, axis=1) > 0)
        N = np.where(ok[:, None], Ng, fallback)
        # On the eye's side, as the G-buffer's face normals are.
        return np.where((np.sum(N * v, axis=1) > 0)[:, None], -N, N)

    # -- tracing -------------------------------------------------------------------------
    def step(self, rays: int, progress: Callable[[int], None] | None = None) -> None:
        """Trace ``rays`` more rays at every scene pixel; ``progress(n)`` after every n rays."""
        rays = int(rays)
        if rays < 1:
            raise ValueError(f"reference: step({rays}): rays must be >= 1")
        m = self.pixels
        if m == 0:
            self.rays_done += rays
            return
        b1, b2 = _r2(self.rays_done, rays)
        cb, sb = (
            np.cos(2 * np.pi * b2).astype(np.float32),
            np.sin(2 * np.pi * b2).astype(np.float32),
        )
        b1 = b1.astype(np.float32)
        per = max(1, CHUNK_RAYS // rays)
        chunks = [(a, min(a + per, m)) for a in range(0, m, per)]
        t0 = time.perf_counter()
        lock = threading.Lock()
        errors: list[BaseException] = []
        it = iter(chunks)

        def worker():
            while not errors:
                with lock:
                    c = next(it, None)
                if c is None:
                    return
                try:
                    self._chunk(c[0], c[1], b1, cb, sb)
                except BaseException as e:  # re-raised on the calling thread
                    errors.append(e)
                    return
                if progress is not None:
                    with lock:
                        progress((c[1] - c[0]) * rays)

        n = min(self.threads, len(chunks))
        if n == 1:
            worker()
        else:
            workers = [threading.Thread(target=worker, daemon=True) for _ in range(n)]
            for t in workers:
                t.start()
            for t in workers:
                t.join()
        if errors:
            raise errors[0]
        self.trace_seconds += time.perf_counter() - t0
        self.rays_done += rays

    def _chunk(self, a: int, b: int, b1, cb, sb) -> None:
        k = len(b1)
        u1 = self._s1[a:b, None] + b1[None, :]
        u1 -= np.floor(u1)
        cs, ss = self._cs[a:b, None], self._ss[a:b, None]
        c = cs * cb[None, :] - ss * sb[None, :]  # cos(φ_pixel + φ_j)
        s = ss * cb[None, :] + cs * sb[None, :]
        d = _directions(u1, c, s, self._T[a:b], self._B[a:b], self._N[a:b], self.weighting)
        o = np.repeat(self._P[a:b], k, axis=0)
        t = self.tracer.distances(o, d.reshape(-1, 3), np.float32(self.r)).reshape(b - a, k)
        hit = t < np.float32(self.r)
        for name in self.family:
            v = FALLOFFS[name].f(t, self.r, self.u)
            v = np.where(hit, np.clip(v, 0, 1), np.float32(0))
            self._sum[name][a:b] += v.sum(axis=1, dtype=np.float64)
            self._sum2[name][a:b] += (v * v).sum(axis=1, dtype=np.float64)

    # -- results -------------------------------------------------------------------------
    def _scatter(self, values: np.ndarray, sky: float) -> np.ndarray:
        out = np.full(self.shape, sky, np.float32)
        out[self.mask] = values
        return out

    def mean(self, falloff: str | None = None) -> np.ndarray:
        """A (h, w) float32 in [0, 1]; sky = 1."""
        name = self._name(falloff)
        if self.rays_done == 0:
            return self._scatter(np.ones(self.pixels, np.float32), 1.0)
        obscurance = self._sum[name] / self.rays_done
        return self._scatter(np.clip(1.0 - obscurance, 0.0, 1.0).astype(np.float32), 1.0)

    def stderr(self, falloff: str | None = None) -> np.ndarray:
        """(h, w) float32 naive standard error of A (inf before 2 rays; sky = 0)."""
        name = self._name(falloff)
        n = self.rays_done
        if n < 2:
            return self._scatter(np.full(self.pixels, np.inf, np.float32), 0.0)
        mean = self._sum[name] / n
        var = np.maximum(self._sum2[name] / n - mean * mean, 0.0) * (n / (n - 1))
        return self._scatter(np.sqrt(var / n).astype(np.float32), 0.0)

    def _name(self, falloff: str | None) -> str:
        name = falloff or self.falloff
        if name not in self.family:
            raise ValueError(
                f"reference: falloff {name!r} was not accumulated here; this one has "
                f"{', '.join(self.family)} (the {self.weighting}-weighted falloffs)"
            )
        return name

    # -- state (for the cache) -----------------------------------------------------------
    def state(self) -> dict[str, np.ndarray]:
        out = {"rays_done": np.array(self.rays_done), "mask": self.mask}
        for f in self.family:
            out[f"sum_{f}"] = self._sum[f]
            out[f"sum2_{f}"] = self._sum2[f]
        return out

    def load_state(self, state) -> None:
        """Take the sums of a cache entry, checked by content first (this accumulator is left
        as it was when a check fails): the same frame's mask, an integer ray count >= 1, and
        per falloff float64 arrays of one value per scene pixel, finite, with 0 <= sum2 <=
        sum <= N (each ray adds a value in [0, 1])."""
        mask = np.asarray(state["mask"])
        if mask.dtype != bool or mask.shape != self.mask.shape:
            raise ValueError(f"mask is {mask.dtype} {mask.shape}, expected bool {self.mask.shape}")
        if not np.array_equal(mask, self.mask):
            raise ValueError("reference: cached state is for another frame")
        rays = np.asarray(state["rays_done"])
        if rays.shape != () or rays.dtype.kind not in "iu" or int(rays) < 1:
            raise ValueError(f"rays_done = {rays!r}: expected an integer >= 1")
        n = int(rays)
        slack = 1e-9 * n + 1e-9  # float64 rounding of n additions
        sums, sums2 = {}, {}
        for f in self.family:
            want = self._sum[f].shape
            for name, into in ((f"sum_{f}", sums), (f"sum2_{f}", sums2)):
                a = np.asarray(state[name])
                if a.dtype != np.float64 or a.shape != want:
                    raise ValueError(f"{name} is {a.dtype} {a.shape}, expected float64 {want}")
                if not np.isfinite(a).all():
                    raise ValueError(f"{name} holds NaN or infinite values")
                into[f] = a
            if (
                (sums2[f] < -slack).any()
                or (sums2[f] > sums[f] + slack).any()
                or (sums[f] > n + slack).any()
            ):
                raise ValueError(f"sum_{f} / sum2_{f} outside 0 <= sum2 <= sum <= {n} rays")
        for f in self.family:
            self._sum[f], self._sum2[f] = sums[f].copy(), sums2[f].copy()
        self.rays_done = n


# --------------------------------------------------------------------------------------------
# The blocking, cached call
# --------------------------------------------------------------------------------------------


@dataclass
class ReferenceResult:
    """A ray-traced truth. ``A``, ``stderr``: (h, w) float32; ``mask``: (h, w) bool scene
    pixels; ``seconds``: the tracing time when it was computed (kept in the cache);
    ``maps``: (A, stderr) of every falloff accumulated from the same rays."""

    A: np.ndarray
    stderr: np.ndarray
    mask: np.ndarray
    falloff: str
    r: float
    u: float
    rays: int
    seconds: float
    from_cache: bool
    path: Path | None
    maps: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)

    def get(self, falloff: str) -> tuple[np.ndarray, np.ndarray]:
        """(A, stderr) for another falloff of the same weighting (see :data:`FALLOFFS`)."""
        if falloff not in self.maps:
            raise ValueError(
                f"reference: {falloff!r} not computed with these rays (have "
                f"{', '.join(self.maps)}); compute(..., falloff={falloff!r})"
            )
        return self.maps[falloff]


def cache_dir() -> Path:
    """``$AOSTUDIO_CACHE/reference``, else ``$XDG_CACHE_HOME/aostudio/reference``, else
    ``~/.cache/aostudio/reference``."""
    root = os.environ.get("AOSTUDIO_CACHE")
    if root:
        return Path(root).expanduser() / "reference"
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "aostudio" / "reference"


def key_fields(scene, view, proj, ref: Reference, rays: int) -> dict:
    """What a cached truth depends on besides the G-buffer: the scene, the camera, the rays and
    the sampler (the depth-buffer truth's key adds its own fields to these)."""
    return {
        "sampler": SAMPLER_VERSION,
        "scene": scene.content_hash(),
        "size": list(ref.shape),
        "view": np.asarray(view, np.float64).round(12).tolist(),
        "proj": None if proj is None else np.asarray(proj, np.float64).round(12).tolist(),
        "r": repr(ref.r),
        "weighting": ref.weighting,
        "u": repr(ref.u),
        "rays": int(rays),
        "seed": ref.seed,
        "epsilon": repr(ref.epsilon),
        "normals": ref.normals,
        # Only where it is not the per-pixel default, so the earlier entries stay valid.
        **({"seeding": ref.seeding, "cell": repr(ref.cell)} if ref.seeding != "pixel" else {}),
    }


def digest(meta: dict, position: np.ndarray, normal: np.ndarray) -> str:
    """The cache key: a hash of ``meta`` and the G-buffer it was traced from."""
    h = hashlib.sha1()
    h.update(json.dumps(meta, sort_keys=True).encode())
    h.update(np.ascontiguousarray(position, np.float32).tobytes())
    h.update(np.ascontiguousarray(normal, np.float32).tobytes())
    return h.hexdigest()


def _key(scene, position, normal, view, proj, ref: Reference, rays: int) -> str:
    return digest(key_fields(scene, view, proj, ref, rays), position, normal)


def load_cached(path: Path, ref, rays: int, what: str) -> float | None:
    """Fill the accumulator ``ref`` (Reference, or the depth-buffer truth's) from the cache
    entry at ``path`` if it holds ``rays`` rays per pixel → its trace seconds. Else None: no
    entry, or one that cannot serve (truncated, empty, foreign, another ray count: any defect
    means recompute), which is said in one warning naming ``what`` and the file. After a
    failed load ``ref`` may hold part of the entry: start from a fresh one."""
    if not path.is_file():
        return None
    try:
        seconds = _load(path, ref)
        if ref.rays_done == int(rays):
            return seconds
        raise ValueError(f"it holds {ref.rays_done} rays per pixel, not {int(rays)}")
    except Exception as e:
        why = str(e).splitlines()[0] if str(e) else type(e).__name__
        warnings.warn(
            f"{path}: unreadable {what} cache ({type(e).__name__}: {why}); recomputing",
            stacklevel=3,  # the caller of compute()
        )
        return None


# A trace expected to take longer than this says so once when no progress bar is shown.
ESTIMATE_AFTER_S = 20.0


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def trace_to(ref, rays: int, pass_rays: int, desc: str, progress, each_pass=None) -> None:
    """Step an accumulator (Reference, or the depth-buffer truth's) to ``rays`` rays per pixel
    in passes of ``pass_rays``, with a progress bar (``progress``: None = only on a terminal;
    it shows the rate and the time left) and ``each_pass(rays_done, rays)`` after each pass
    (the GUI's progress and cancel). Without a bar, a trace that the first pass says will
    take longer than :data:`ESTIMATE_AFTER_S` says how long, once, on stderr."""
    bar = tqdm(
        total=max(1, ref.pixels * int(rays)),
        desc=desc,
        file=sys.stderr,
        disable=None if progress is None else not progress,  # None: off unless a terminal
        unit="ray",
        unit_scale=True,  # 1.2M/4.5M [00:01<00:02, 1.1Mray/s]
        dynamic_ncols=True,
    )
    pass_rays = max(1, int(pass_rays))
    told = not bar.disable
    try:
        while ref.rays_done < rays:
            t0, before = time.perf_counter(), ref.rays_done
            ref.step(min(pass_rays, rays - ref.rays_done), progress=bar.update)
            if not told and ref.rays_done > before:
                told = True
                per_ray = (time.perf_counter() - t0) / (ref.rays_done - before)
                left = per_ray * (int(rays) - ref.rays_done)
                if left > ESTIMATE_AFTER_S:
                    print(
                        f"{desc}: about {_duration(left)} to go "
                        f"({ref.rays_done} of {int(rays)} rays/pixel done; Ctrl-C stops it)",
                        file=sys.stderr,
                    )
            if each_pass is not None:
                each_pass(ref.rays_done, int(rays))
    finally:
        bar.close()


def compute(
    scene,
    position: np.ndarray,
    normal: np.ndarray,
    view: np.ndarray,
    r: float,
    falloff: str = "ao",
    rays: int = 256,
    *,
    proj: np.ndarray | None = None,
    u: float | None = None,
    pass_rays: int = 16,
    seed: int = 0,
    epsilon: float | None = None,
    normals: str = "gbuffer",
    threads: int = 2,
    cache: bool = True,
    progress: bool | None = None,
    each_pass: Callable[[int, int], None] | None = None,
    seeding: str = "pixel",
    cell: float | None = None,
) -> ReferenceResult:
    """The reference at ``rays`` rays per pixel (see :class:`Reference` for the arguments),
    loaded from the cache when it is there, else traced in passes of ``pass_rays`` with a
    progress bar on stderr (``progress``: default when stderr is a terminal) and saved.
    ``each_pass(rays_done, rays)`` is called on the calling thread after every pass; an
    exception it raises stops the trace there (nothing is saved)."""
    if int(rays) < 1:
        raise ValueError(f"reference: rays = {rays}: must be >= 1 ray per pixel")

    def make(tracer=None) -> Reference:
        return Reference(
            scene,
            position,
            normal,
            view,
            r,
            falloff,
            u=u,
            seed=seed,
            epsilon=epsilon,
            normals=normals,
            threads=threads,
            tracer=tracer,
            seeding=seeding,
            cell=cell,
        )

    ref = make()
    path = None
    if cache:
        path = cache_dir() / f"{_key(scene, position, normal, view, proj, ref, rays)}.npz"
        seconds = load_cached(path, ref, rays, "reference")
        if seconds is not None:
            return _result(ref, seconds, True, path)
        if path.is_file():
            ref = make(ref.tracer)  # a fresh accumulator; keep the built BVH
    desc = f"reference {falloff} {ref.shape[1]}x{ref.shape[0]} {rays} rays"
    trace_to(ref, rays, pass_rays, desc, progress, each_pass)
    if path is not None:
        _save(path, ref, ref.trace_seconds)
    return _result(ref, ref.trace_seconds, False, path)


def _result(ref: Reference, seconds: float, cached: bool, path) -> ReferenceResult:
    maps = {f: (ref.mean(f), ref.stderr(f)) for f in ref.family}
    A, se = maps[ref.falloff]
    return ReferenceResult(
        A, se, ref.mask, ref.falloff, ref.r, ref.u, ref.rays_done, seconds, cached, path, maps
    )


def _load(path: Path, ref: Reference) -> float:
    """Fill ``ref`` from a cache entry; returns its tracing time. Raises on any defect."""
    with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as z:  # closed on any error
        version = int(z["format"]) if "format" in z.files else None
        if version != CACHE_FORMAT:
            raise ValueError(f"cache format {version}, expected {CACHE_FORMAT}")
        key = str(z["key"][()]) if "key" in z.files else None
        if key != path.stem:  # copied or renamed: the truth of another frame or setting
            raise ValueError(f"written for key {key}, not {path.stem}")
        ref.load_state(z)
        seconds = float(z["seconds"])
    if not math.isfinite(seconds) or ref.rays_done < 1:
        raise ValueError("damaged entry")
    return seconds


def _save(path: Path, ref: Reference, seconds: float) -> None:
    """Write a cache entry atomically (app/fileio.py): a reader never sees half of one."""
    from app.fileio import atomic_write

    def write(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            np.savez(
                fh,
                format=np.array(CACHE_FORMAT),
                key=np.array(path.stem),
                seconds=np.array(seconds),
                **ref.state(),
            )

    try:
        atomic_write(path, write)
    except OSError as e:
        warnings.warn(
            f"{path}: cannot write the reference cache ({e}); set AOSTUDIO_CACHE to a writable "
            "folder",
            stacklevel=3,
        )


def reference_for(
    pipeline, r: float | None = None, falloff: str = "ao", rays: int = 256, **kw
) -> ReferenceResult:
    """:func:`compute` for a pipeline's last rendered frame (cropped to its visible pixels).

    ``r`` defaults to the pipeline's r. The normals come from the G-buffer when it holds face
    normals, else from primary-ray hits."""
    if pipeline.frame is None:
        raise RuntimeError("reference: render() a frame before computing its reference")
    position, normal = pipeline.read_gbuffer(crop=True)
    kw.setdefault("normals", "gbuffer" if pipeline.params["normals"] == "face" else "hit")
    return compute(
        pipeline.scene,
        position,
        normal,
        pipeline.frame.view,
        pipeline.params["r"] if r is None else r,
        falloff,
        rays,
        proj=pipeline.frame.proj,
        **kw,
    )
