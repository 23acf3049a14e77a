"""The depth-buffer truth: the world reference's rays, marched against the depth buffer alone.

A screen-space method knows only what the G-buffer holds. This truth asks the same question
as the world-space reference (:mod:`app.analysis.reference`) of that information: the same
rays (origins P + ε·n̂, the R2 sampler with its per-pixel Cranley–Patterson shift, Malley or
uniform directions, cut at r), the same falloffs and the same accumulators, but each ray is
tested against the depth buffer treated as a height field instead of the scene's triangles.
The world truth minus this one is what the screen cannot know (occluders hidden behind the
first surface or off screen); this one minus a method's converged estimate is the method's own
bias (app/analysis/errors.py).

The height field [choice]. Every pixel Q of the frame, guard band included, is a facet: the
part of its tangent plane (through its G-buffer point P_Q, normal n̂_Q) that its footprint
covers, and the space behind the facet is solid for a thickness T in depth (d = −z). A point
X that projects into pixel Q is inside when

    n̂_Q·(X − P_Q) ≤ 0   and   d_X − d_F ≤ T,

with d_X its depth and d_F the depth of the facet plane on X's view ray. Sky pixels are
empty. A point off the frame, or nearer than the near plane, is empty: off screen is
unoccluded, as the shaders treat it. The default thickness is T = r (``THICKNESS_PER_R``):
an object seen from the front is assumed at least as deep as the radius the rays reach; a
thinner one (a leaf, a railing) then casts a longer screen-space shadow than the world's,
and that shows up in the screen-space part. ``thickness`` sets another.

The march. Each ray's segment from its origin to min(r, the near plane) is projected to the
full frame and sampled at n = clamp(⌈its length in px⌉, 1, MAX_STEPS) points uniform in
screen space, k/n for k = 1..n (perspective-correct in t): one sample per pixel it crosses
up to MAX_STEPS, beyond which the steps grow past 1 px. At the first inside sample the hit
distance is the ray's crossing of that facet's plane, clamped between the previous sample
and this one (a ray that enters through a depth step, not through a facet, stops at the
sample). Vectorised over rays in numpy; the :class:`HeightField` plays the part of
:class:`reference.Tracer` inside :class:`reference.Reference`, so the sampling code is the
reference's own.

The call that mirrors :func:`reference.reference_for`:

    from app.analysis import screen_truth
    res = screen_truth.reference_for(pipe, falloff="alchemy", rays=128)   # thickness=T

returns a :class:`ScreenTruthResult`, a :class:`reference.ReferenceResult` (A, stderr, mask,
``get(falloff)`` for the other falloff of the weighting) with the thickness and step cap
added, for the pipeline's last frame, cropped like the world reference. Results are cached
beside the world reference's (``screen_truth/`` next to :func:`reference.cache_dir`), keyed
by what the world key holds plus the whole frame's G-buffer (the guard band is marched too),
the guard, T, the step cap and :data:`SCREEN_VERSION`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from app.analysis import reference

__all__ = [
    "MAX_STEPS",
    "SCREEN_VERSION",
    "THICKNESS_PER_R",
    "HeightField",
    "ScreenTruthResult",
    "cache_dir",
    "compute",
    "reference_for",
    "screen_truth_for",
]

SCREEN_VERSION = 1  # bump whenever a change alters the numbers
THICKNESS_PER_R = 1.0  # default T = THICKNESS_PER_R × r
MAX_STEPS = 128  # samples per ray at most: 1-px steps up to this many px of projected length


@dataclass
class ScreenTruthResult(reference.ReferenceResult):
    """A :class:`reference.ReferenceResult` of the depth-buffer truth, with its thickness T (m)
    and step cap."""

    thickness: float = 0.0
    max_steps: int = MAX_STEPS


def cache_dir() -> Path:
    """``screen_truth/`` beside the world reference's cache folder."""
    return reference.cache_dir().parent / "screen_truth"


def near_plane(proj: np.ndarray) -> float:
    """The near distance n of a perspective matrix (maths order; an infinite far plane too)."""
    p = np.asarray(proj, np.float64)
    n = p[2, 3] / (p[2, 2] - 1.0)
    if not (math.isfinite(n) and n > 0):
        raise ValueError(f"screen truth: cannot read a near plane from the projection (n = {n})")
    return float(n)


class HeightField:
    """The depth buffer of one frame as solid matter: a stand-in for :class:`reference.Tracer`.

    ``position``, ``normal``: the *whole* frame's camera-space (H, W, 4) arrays, guard band
    included, from ``Pipeline.read_gbuffer(crop=False)`` (row 0 at the top); ``view``, ``proj``:
    the frame's matrices; ``thickness``: T (m). :meth:`distances` takes world-space rays as
    the tracer does. :meth:`first_hits` (only for ``normals="hit"``) goes to the scene's
    triangles, through a tracer made on first use by ``tracer_factory``."""

    def __init__(
        self,
        position: np.ndarray,
        normal: np.ndarray,
        view: np.ndarray,
        proj: np.ndarray,
        thickness: float,
        *,
        max_steps: int = MAX_STEPS,
        tracer_factory=None,
    ):
        position = np.asarray(position)
        normal = np.asarray(normal)
        if position.ndim != 3 or position.shape[2] != 4 or normal.shape != position.shape:
            raise ValueError(
                f"screen truth: position {position.shape} and normal {normal.shape} must both "
                "be (H, W, 4) camera-space arrays from Pipeline.read_gbuffer(crop=False)"
            )
        if not (math.isfinite(thickness) and thickness > 0):
            raise ValueError(f"screen truth: thickness T = {thickness}: must be > 0 (m)")
        if int(max_steps) < 1:
            raise ValueError(f"screen truth: max_steps = {max_steps}: must be >= 1")
        self.thickness = float(thickness)
        self.max_steps = int(max_steps)
        self.shape = position.shape[:2]
        h, w = self.shape
        view = np.asarray(view, np.float64)
        self._R = view[:3, :3]  # world → camera rotation
        self._t = view[:3, 3]
        self._proj = np.asarray(proj, np.float64)
        self.near = near_plane(self._proj)
        self._tracer_factory = tracer_factory
        self._tracer = None
        p = self._proj
        if max(abs(p[0, 1]), abs(p[0, 3]), abs(p[1, 0]), abs(p[1, 3])) > 1e-9 * abs(p[0, 0]):
            raise ValueError("screen truth: the projection must be a perspective frustum")
        # GL order (row 0 at the bottom), so a window point S lies in pixel floor(S).
        P = position[::-1, :, :3].astype(np.float64)
        N = normal[::-1, :, :3].astype(np.float64)
        geometry = (position[::-1, :, 3] != 0) & np.isfinite(P).all(-1) & np.isfinite(N).all(-1)
        geometry &= P[..., 2] < 0
        P = np.where(geometry[..., None], P, [0.0, 0.0, -1.0])
        N = np.where(geometry[..., None], N, [0.0, 0.0, 1.0])
        N /= np.maximum(np.linalg.norm(N, axis=-1, keepdims=True), 1e-30)
        c = np.sum(N * P, axis=-1)  # n̂·P_Q: < 0 when the facet faces the camera
        # A facet that does not face the camera (interpolated normals at a silhouette) is
        # taken perpendicular to its view ray instead.
        dist = np.linalg.norm(P, axis=-1)
        away = ~(c < -1e-6 * dist)
        N[away] = -P[away] / dist[away, None]
        c[away] = -dist[away]
        # On its pixel's rays a plane n̂·X = c has an inverse depth 1/d = n̂·e(S)/c that is
        # affine in the window point S, with e(S) = ((ndc_x + P[2][0])/P[0][0],
        # (ndc_y + P[2][1])/P[1][1], −1) and ndc = 2S/size − 1 (docs/algorithms.md §0):
        # 1/d = 1/d_Q + a·(S_x − centre_x) + b·(S_y − centre_y), stored from the pixel's
        # lower-left corner: 1/d = w_Q + a·(S_x − x) + b·(S_y − y), w_Q = 1/d_Q − (a + b)/2.
        h, w = self.shape
        a = np.where(geometry, 2.0 * N[..., 0] / (w * p[0, 0] * c), 0.0)
        b = np.where(geometry, 2.0 * N[..., 1] / (h * p[1, 1] * c), 0.0)
        inv_d = np.where(geometry, -1.0 / P[..., 2] - 0.5 * (a + b), -1.0)  # sky: never behind
        self._inv_d = inv_d.astype(np.float32).ravel()
        self._a = a.astype(np.float32).ravel()
        self._b = b.astype(np.float32).ravel()
        self._size = np.array([w, h], np.float64)

    # -- the tracer's interface ----------------------------------------------------------
    def first_hits(self, origins, directions, tfar):
        """Primary-ray hits on the scene's triangles (``normals="hit"``)."""
        if self._tracer is None:
            if self._tracer_factory is None:
                raise ValueError(
                    "screen truth: normals='hit' needs the scene's triangles for the origins' "
                    "normals (pass tracer_factory)"
                )
            self._tracer = self._tracer_factory()
        return self._tracer.first_hits(origins, directions, tfar)

    def distances(self, origins: np.ndarray, directions: np.ndarray, tfar: float) -> np.ndarray:
        """(n,) float32 distance along each world-space ray to the first solid point of the
        height field, ``tfar`` where there is none within it."""
        tfar = np.float32(tfar)
        o = np.asarray(origins, np.float64) @ self._R.T + self._t  # camera space
        d = np.asarray(directions, np.float64) @ self._R.T
        out = np.full(len(o), tfar, np.float32)
        ray = self._segments(o, d, float(tfar))
        if ray is None:
            return out
        W = np.float32(self._size[0])
        last = len(self._inv_d) - 1
        T = np.float32(self.thickness)
        # Sorted by step count, the rays still stepping at step k are a prefix: [:carried].
        counts = ray["n"]
        alive = np.ones(len(counts), bool)  # no hit yet
        for k in range(1, int(counts[0]) + 1):
            carried = int(np.searchsorted(-counts, -k, side="right"))  # rays with n ≥ k
            if 2 * np.count_nonzero(alive[:carried]) < carried:  # drop the rays that hit
                ray = {key: v[alive] for key, v in ray.items()}
                counts = ray["n"]
                alive = np.ones(len(counts), bool)
                carried = int(np.searchsorted(-counts, -k, side="right"))
            if carried == 0:
                break
            live = alive[:carried]
            r = {key: v[:carried] for key, v in ray.items()}
            lam = np.float32(k) * r["inv_n"]
            sx = r["sx"] + lam * r["dx"]
            sy = r["sy"] + lam * r["dy"]
            qx, qy = np.floor(sx), np.floor(sy)
            q = np.clip((qy * W + qx).astype(np.intp), 0, last)
            w_f = (
                np.take(self._inv_d, q)
                + np.take(self._a, q) * (sx - qx)
                + np.take(self._b, q) * (sy - qy)
            )
            w_x = r["w0"] + lam * r["dw"]
            # Behind the facet (farther on the view ray) and within T of it.
            gap = w_f - w_x
            inside = live & (gap >= 0) & (gap <= T * w_x * w_f)
            if not inside.any():
                continue
            hit = np.flatnonzero(inside)
            h = {key: v[hit] for key, v in r.items()}
            qi, li = q[hit], lam[hit]
            a_f, b_f = np.take(self._a, qi), np.take(self._b, qi)
            # Where the ray meets this facet's plane (both inverse depths are linear in λ),
            # between the last sample and this one; then t = λ·a/(w0 + λ·dw).
            at0 = np.take(self._inv_d, qi) + a_f * (h["sx"] - qx[hit]) + b_f * (h["sy"] - qy[hit])
            with np.errstate(divide="ignore", invalid="ignore"):
                cross = (at0 - h["w0"]) / (h["dw"] - a_f * h["dx"] - b_f * h["dy"])
            cross = np.clip(np.where(np.isfinite(cross), cross, li), li - h["inv_n"], li)
            out[h["i"]] = cross * h["a"] / (h["w0"] + cross * h["dw"])
            alive[hit] = False
        return np.minimum(out, tfar)

    def _segments(self, o: np.ndarray, d: np.ndarray, tfar: float) -> dict | None:
        """The rays' segments on screen, as float32 arrays sorted by step count (most first):
        S = (sx, sy) + λ·(dx, dy), 1/depth = w0 + λ·dw, t/depth = λ·a, λ = k·inv_n for
        k = 1..n, where n stops before the segment leaves the frame; ``i`` the ray."""
        d0 = -o[:, 2]
        # The segment ends at tfar or where it would cross the near plane.
        t_end = np.full(len(o), tfar)
        toward = d[:, 2] > 0
        t_end[toward] = np.minimum(t_end[toward], (d0[toward] - self.near) / d[toward, 2])
        end = o + t_end[:, None] * d
        S0, S1 = self._project(o), self._project(end)
        dS = S1 - S0
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            w0, w1 = 1.0 / d0, 1.0 / -end[:, 2]
            steps = np.clip(np.ceil(np.linalg.norm(dS, axis=1)), 1, self.max_steps)
            # λ where the segment leaves the frame [0, W) × [0, H) (it starts inside or not at
            # all; a segment leaves a convex frame once): off screen is unoccluded.
            exit_ = np.full(len(o), np.inf)
            for axis in (0, 1):
                size = self._size[axis]
                gone = np.where(dS[:, axis] > 0, (size - S0[:, axis]) / dS[:, axis], np.inf)
                gone = np.where(dS[:, axis] < 0, -S0[:, axis] / dS[:, axis], gone)
                exit_ = np.minimum(exit_, gone)
            inside0 = (S0 >= 0).all(1) & (S0 < self._size).all(1)
            # The last k with k/n < λ_exit (strictly inside), at most n.
            n = np.minimum(steps, np.ceil(exit_ * steps) - 1)
            ok = (d0 > self.near) & (t_end > 0) & np.isfinite(S1).all(1) & np.isfinite(w1)
        idx = np.flatnonzero(ok & inside0 & (n >= 1))
        if not len(idx):
            return None
        idx = idx[np.argsort(-n[idx], kind="stable")]
        ray = {
            "sx": S0[idx, 0],
            "sy": S0[idx, 1],
            "dx": dS[idx, 0],
            "dy": dS[idx, 1],
            "w0": w0[idx],
            "dw": w1[idx] - w0[idx],
            "a": t_end[idx] * w1[idx],
            "inv_n": 1.0 / steps[idx],
        }
        ray = {key: v.astype(np.float32) for key, v in ray.items()}
        ray["n"] = n[idx].astype(np.int64)
        ray["i"] = idx
        return ray

    def _project(self, X: np.ndarray) -> np.ndarray:
        """(m, 2) window coordinates (px, GL order, the full frame) of camera-space points."""
        p = self._proj
        cw = -X[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            nx = (p[0, 0] * X[:, 0] + p[0, 2] * X[:, 2]) / cw
            ny = (p[1, 1] * X[:, 1] + p[1, 2] * X[:, 2]) / cw
        return np.stack([(nx + 1.0) * 0.5 * self._size[0], (ny + 1.0) * 0.5 * self._size[1]], 1)


# --------------------------------------------------------------------------------------------
# The blocking, cached call
# --------------------------------------------------------------------------------------------


def default_thickness(r: float) -> float:
    """T = THICKNESS_PER_R × r."""
    return THICKNESS_PER_R * float(r)


def _crop(a: np.ndarray, guard: int) -> np.ndarray:
    return np.ascontiguousarray(a[guard:-guard, guard:-guard] if guard else a)


def _key(scene, position, normal, guard, view, proj, ref, field: HeightField, rays) -> str:
    meta = {
        **reference.key_fields(scene, view, proj, ref, rays),
        "kind": "screen_truth",
        "version": SCREEN_VERSION,
        "full_size": list(position.shape[:2]),
        "guard": int(guard),
        "thickness": repr(field.thickness),
        "max_steps": field.max_steps,
    }
    return reference.digest(meta, position, normal)


def compute(
    scene,
    position: np.ndarray,
    normal: np.ndarray,
    guard: int,
    view: np.ndarray,
    proj: np.ndarray,
    r: float,
    falloff: str = "ao",
    rays: int = 256,
    *,
    thickness: float | None = None,
    max_steps: int = MAX_STEPS,
    u: float | None = None,
    pass_rays: int = 16,
    seed: int = 0,
    epsilon: float | None = None,
    normals: str = "gbuffer",
    threads: int = 2,
    cache: bool = True,
    progress: bool | None = None,
    each_pass: Callable[[int, int], None] | None = None,
) -> ScreenTruthResult:
    """The depth-buffer truth at ``rays`` rays per pixel of the frame's visible pixels.

    ``position``, ``normal``: the whole frame's (H, W, 4) G-buffer, guard band included
    (``Pipeline.read_gbuffer(crop=False)``); ``guard``: its width in px; the origins are the
    inner pixels, exactly the world reference's. ``thickness``: T (m, default
    :func:`default_thickness`). The rest as :func:`reference.compute`. Loaded from the cache
    when there, else marched in passes of ``pass_rays`` (progress bar on stderr) and saved;
    ``each_pass`` as for :func:`reference.compute`."""
    if int(rays) < 1:
        raise ValueError(f"screen truth: rays = {rays}: must be >= 1 ray per pixel")
    position = np.asarray(position)
    normal = np.asarray(normal)
    guard = int(guard)
    if guard < 0 or 2 * guard >= min(position.shape[:2]):
        raise ValueError(f"screen truth: guard = {guard} px does not fit {position.shape[:2]}")
    T = default_thickness(r) if thickness is None else float(thickness)

    def make_field() -> HeightField:
        return HeightField(
            position,
            normal,
            view,
            proj,
            T,
            max_steps=max_steps,
            tracer_factory=lambda: reference.Tracer(scene),
        )

    def make(field: HeightField) -> reference.Reference:
        return reference.Reference(
            scene,
            _crop(position, guard),
            _crop(normal, guard),
            view,
            r,
            falloff,
            u=u,
            seed=seed,
            epsilon=epsilon,
            normals=normals,
            threads=threads,
            tracer=field,
        )

    field = make_field()
    ref = make(field)
    path = None
    if cache:
        key = _key(scene, position, normal, guard, view, proj, ref, field, rays)
        path = cache_dir() / f"{key}.npz"
        seconds = reference.load_cached(path, ref, rays, "screen-truth")
        if seconds is not None:
            return _result(ref, field, seconds, True, path)
        if path.is_file():
            ref = make(field)  # a fresh accumulator
    desc = f"screen truth {falloff} {ref.shape[1]}x{ref.shape[0]} {rays} rays T={T:.3g}"
    reference.trace_to(ref, rays, pass_rays, desc, progress, each_pass)
    if path is not None:
        reference._save(path, ref, ref.trace_seconds)  # atomic, as the world reference's
    return _result(ref, field, ref.trace_seconds, False, path)


def _result(ref, field: HeightField, seconds: float, cached: bool, path) -> ScreenTruthResult:
    maps = {f: (ref.mean(f), ref.stderr(f)) for f in ref.family}
    A, se = maps[ref.falloff]
    return ScreenTruthResult(
        A,
        se,
        ref.mask,
        ref.falloff,
        ref.r,
        ref.u,
        ref.rays_done,
        seconds,
        cached,
        path,
        maps,
        thickness=field.thickness,
        max_steps=field.max_steps,
    )


def screen_truth_for(
    pipeline,
    r: float | None = None,
    falloff: str = "ao",
    rays: int = 256,
    *,
    thickness: float | None = None,
    **kw,
) -> ScreenTruthResult:
    """:func:`compute` for a pipeline's last rendered frame, called as
    :func:`reference.reference_for` is (same arguments and return type, plus ``thickness``):
    the whole frame is marched, the visible pixels are returned."""
    if pipeline.frame is None:
        raise RuntimeError("screen truth: render() a frame before computing its truth")
    position, normal = pipeline.read_gbuffer(crop=False)
    kw.setdefault("normals", "gbuffer" if pipeline.params["normals"] == "face" else "hit")
    return compute(
        pipeline.scene,
        position,
        normal,
        pipeline.frame.guard,
        pipeline.frame.view,
        pipeline.frame.proj,
        pipeline.params["r"] if r is None else r,
        falloff,
        rays,
        thickness=thickness,
        **kw,
    )


# The same name as the world reference's, so a caller can swap the module for the truth.
reference_for = screen_truth_for
