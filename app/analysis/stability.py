"""Numerical stability at the extremes: a matrix of named cases, run for every algorithm.

Each :class:`Case` builds one or more frames (scene, camera, parameters, target size), states
in one line what must hold there, and checks it on what the GPU returned. For every case and
every algorithm the runner records:

- finiteness and range: every raw and filtered AO pixel (guard band included) is finite and in
  [0, 1], and the G-buffer position/normal it read is finite (``nonfinite``, ``out_of_range``);
- min / max of A over all of the case's frames, and the mean of the first frame's filtered A
  over its geometry (all pixels when it has none);
- the flat-plane error, max |1 − A| (raw and filtered) on frames whose only geometry is a
  plane, where A = 1 is the truth;
- the case's own expectation (``measured`` says the number it found) and a verdict:
  ``pass``, ``n/a`` (finite and in range, but the expectation cannot apply to this scene or
  view, e.g. no geometry reaches the frame edge or none survives the clip planes: ``measured``
  says why), ``FAIL`` (a NaN/Inf, a value outside [0, 1] or a broken expectation) or
  ``error`` (an exception; its message is kept);
- a thumbnail of the first frame's filtered A (grey; sky pale blue; NaN/Inf magenta;
  out of range red).

Cases that the talk names are reproduced: 16-bit depth round-off without bias (the bias
slide, with a game-like 0.5 m near plane), offset obscurance with β too high, the radius
clamp near the near plane (checked on screen: no pixel farther than r′_max from an occluder
is darkened), wrong values at the screen edge (the guard band), and "more consistent
intensity with angle" (a fixed crease under a tilting camera). Where the table predicts
trouble (:func:`app.params.notices`), the case records the notice and checks that either the
notice was given or the output matches its 32-bit linear-z reference. The notices see how far
the view's geometry reaches (:func:`view_depth`), as :func:`app.params.notices` allows.

The matrix calls the pipeline and never the other way round. Images are (h, w) float32, row 0
at the top, guard band cropped unless a name says ``_full``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from app import params as P
from app.camera import Camera
from app.params import Params
from app.scene import Mesh, Scene
from app.synthetic import box, flat_plane, make_scene, wall_on_floor

# --- algorithms and their knobs ------------------------------------------------------------


def algorithms() -> tuple[str, ...]:
    """The AO algorithms the pipeline offers (Alchemy alone before VO and HBAO existed)."""
    import app.pipeline

    return tuple(getattr(app.pipeline, "ALGOS", ("alchemy",)))


@dataclass(frozen=True)
class Knobs:
    """Which table entries play the roles the issue names, for one algorithm."""

    radius: str  # world-space radius (m)
    samples: tuple[str, ...]  # sample-count entries, pushed to their table maximum together
    max_radius_px: str | None  # the projected-radius clamp ("px at 720p"), None if it has none


KNOBS = {
    "alchemy": Knobs("r", ("s",), "r_max_px"),
    "vo": Knobs("vo_R", ("vo_samples",), None),
    "hbao": Knobs("hbao_R", ("hbao_directions", "hbao_steps"), "hbao_max_radius_px"),
}


def radius_changes(algo: str, value: float) -> dict:
    return {KNOBS[algo].radius: float(value)}


def radius_of(algo: str, params: Params) -> float:
    return float(params[KNOBS[algo].radius])


def synthetic_params(r: float = 1.0, **changes) -> Params:
    """Parameters for the synthetic metre-scale scenes: every radius r, σ = r, ε = 1e-5·r²."""
    base = {"r": r, "sigma": min(r, 100.0), "epsilon": min(1e-5 * r * r, 1.0)}
    base.update({KNOBS[a].radius: r for a in ("vo", "hbao")})
    return Params({**base, **changes})


# --- what a case renders and what comes back -----------------------------------------------


@dataclass
class Setup:
    """One frame of a case."""

    scene: Scene
    camera: Camera
    params: Params
    size: tuple[int, int]
    label: str = ""
    plane: bool = False  # the only geometry is one plane: A = 1 is the truth there
    # Called with the G-buffer pass right after it ran (before the AO pass): overwrite texels
    # to feed NaN/Inf straight into the AO and filter shaders.
    poison: Callable | None = None


@dataclass
class Frame:
    """What the pipeline returned for one :class:`Setup` and one algorithm."""

    setup: Setup
    raw: np.ndarray  # (h, w) float32, guard band cropped
    filtered: np.ndarray
    raw_full: np.ndarray  # (H, W) with the guard band
    filtered_full: np.ndarray
    position: np.ndarray  # (h, w, 4) camera space, w = 1 on geometry
    position_full: np.ndarray  # (H, W, 4)
    normal_full: np.ndarray
    spp: np.ndarray  # (h, w) samples taken
    view: np.ndarray  # (4, 4) world → camera
    proj_scale: float
    guard: int

    @property
    def geometry(self) -> np.ndarray:
        return self.position[..., 3] != 0

    def world(self, full: bool = False) -> np.ndarray:
        pos = self.position_full if full else self.position
        inv = np.linalg.inv(self.view)
        with np.errstate(invalid="ignore", over="ignore"):
            return pos[..., :3] @ inv[:3, :3].T + inv[:3, 3]


@dataclass
class Outcome:
    ok: bool
    measured: str
    value: float | None = None
    applies: bool = True  # False: the expectation cannot apply here (``measured`` says why)


def not_applicable(why: str) -> Outcome:
    """The case's expectation cannot apply to this scene or view; ``why`` says what is missing."""
    return Outcome(True, why, None, applies=False)


# Fewer geometry pixels than this and a mean over them says nothing (a sliver at the frame edge,
# a few px left between the clip planes).
MIN_GEOMETRY_PX = 10


@dataclass(frozen=True)
class Case:
    """A named point of the matrix. ``setups(inputs, algo)`` builds the frames; ``check``
    turns them into an :class:`Outcome` (None: finiteness and range only)."""

    name: str
    group: str
    expect: str
    setups: Callable[[Inputs, str], list[Setup]]
    check: Callable[[list[Frame], str, Inputs], Outcome] | None = None
    algos: tuple[str, ...] | None = None  # None: every algorithm
    large: bool = False  # a big target: skipped by ``run_matrix(..., large=False)``
    poisoned: bool = False  # the case writes NaN/Inf into the G-buffer itself: not counted
    strip: bool = False  # thumbnail of every frame side by side
    thumb_view: str = "filtered"  # raw / raw_x10 where the filter would hide what it shows


@dataclass
class Inputs:
    """The matrix's context: the user's scene and view, the small target size, the large
    target size."""

    scene: Scene
    camera: Camera
    params: Params  # table defaults with the scene's r, σ, ε
    size: tuple[int, int] = (160, 90)
    large_size: tuple[int, int] = (4096, 4096)
    _cache: dict = field(default_factory=dict, repr=False)

    def synthetic(self, name: str, build: Callable[[], tuple[Scene, Camera]]):
        if name not in self._cache:
            self._cache[name] = build()
        return self._cache[name]


@dataclass
class Result:
    case: str
    group: str
    algo: str
    expect: str
    verdict: str  # pass | n/a | FAIL | error
    measured: str = ""
    a_min: float = math.nan
    a_max: float = math.nan
    a_mean: float = math.nan
    nonfinite: int = 0  # NaN/Inf AO pixels (raw + filtered, guard band included)
    gbuffer_nonfinite: int = 0  # NaN/Inf values in the G-buffer the AO read
    out_of_range: int = 0  # finite AO pixels outside [0, 1]
    plane_error: float | None = None  # max |1 − A| on plane frames
    seconds: float = 0.0
    notices: list[str] = field(default_factory=list)
    error: str = ""
    value: float | None = None  # the check's headline number (e.g. a spread or an error)
    thumb: np.ndarray | None = field(default=None, repr=False)
    size: tuple[int, int] = (0, 0)


# --- rendering -------------------------------------------------------------------------------


class _Renderer:
    """Pipelines for the setups of a run, reused while scene and size stay the same."""

    def __init__(self, ctx, programs=None):
        from app.gl.programs import ProgramCache

        self.ctx = ctx
        self.programs = programs or ProgramCache(ctx)
        self._pipe = None
        self._key = None

    def pipeline(self, setup: Setup):
        from app.pipeline import Pipeline

        key = (id(setup.scene), tuple(setup.size))
        if self._pipe is not None and self._key == key:
            self._pipe.set_params(setup.params)
            return self._pipe
        self.release()
        self._pipe = Pipeline(self.ctx, setup.scene, setup.size, setup.params, self.programs)
        self._key = key
        return self._pipe

    def render(self, setup: Setup, algo: str) -> Frame:
        pipe = self.pipeline(setup)
        if setup.poison is not None:
            original = pipe.gbuffer.run

            def run(*args, **kw):
                original(*args, **kw)
                setup.poison(pipe.gbuffer)

            pipe.gbuffer.run = run
            try:
                info = _render(pipe, setup.camera, algo)
            finally:
                del pipe.gbuffer.run
        else:
            info = _render(pipe, setup.camera, algo)
        pos_full, nrm_full = pipe.read_gbuffer(crop=False)
        g = pipe.guard
        crop = (slice(g, -g), slice(g, -g)) if g else (slice(None), slice(None))
        raw_full = _read(pipe, "raw", algo)
        filt_full = _read(pipe, "filtered", algo)
        spp = _read_spp(pipe, algo)
        frame = Frame(  # the cropped arrays are views: a large target is gigabytes
            setup,
            raw_full[crop],
            filt_full[crop],
            raw_full,
            filt_full,
            pos_full[crop],
            pos_full,
            nrm_full,
            spp,
            info.view,
            info.proj_scale,
            g,
        )
        if setup.size[0] * setup.size[1] > 4_000_000:
            self.release()  # do not keep gigabytes of targets around
        return frame

    def release(self) -> None:
        if self._pipe is not None:
            self._pipe.release()
        self._pipe = self._key = None


def _multi_algo(pipe) -> bool:
    import inspect

    return "algos" in inspect.signature(pipe.render).parameters


def _render(pipe, camera, algo):
    if _multi_algo(pipe):
        return pipe.render(camera, algos=(algo,))
    if algo != "alchemy":
        raise ValueError(f"this pipeline renders Alchemy only, not {algo!r}")
    return pipe.render(camera)


def _read(pipe, which, algo):
    if _multi_algo(pipe):
        return pipe.read_ao(which, crop=False, algo=algo)
    return pipe.read_ao(which, crop=False)


def _read_spp(pipe, algo):
    if _multi_algo(pipe):
        return pipe.read_spp(crop=True, algo=algo)
    return pipe.read_spp(crop=True)


# --- the runner ------------------------------------------------------------------------------


def run_case(renderer: _Renderer, case: Case, inputs: Inputs, algo: str) -> Result:
    t0 = time.perf_counter()
    res = Result(case.name, case.group, algo, case.expect, "error")
    try:
        setups = case.setups(inputs, algo)
        res.size = tuple(setups[0].size)
        frames = [renderer.render(s, algo) for s in setups]
        res.notices = _notices_for(setups[0], view_depth(frames))
        _measure(res, frames)
        if case.poisoned:
            res.gbuffer_nonfinite = 0
        outcome = case.check(frames, algo, inputs) if case.check else Outcome(True, "")
        res.measured = outcome.measured
        res.value = outcome.value
        clean = res.nonfinite == 0 and res.gbuffer_nonfinite == 0 and res.out_of_range == 0
        # Finiteness and range always apply: n/a only where they hold.
        res.verdict = "pass" if clean and outcome.ok else "FAIL"
        if clean and not outcome.applies:
            res.verdict = "n/a"
        if not clean:
            bad = []
            if res.nonfinite:
                bad.append(f"{res.nonfinite} NaN/Inf AO px")
            if res.gbuffer_nonfinite:
                bad.append(f"{res.gbuffer_nonfinite} NaN/Inf G-buffer values")
            if res.out_of_range:
                bad.append(f"{res.out_of_range} px outside [0, 1]")
            res.measured = "; ".join([*bad, res.measured]).strip("; ")
        res.thumb = thumbnail(frames if case.strip else frames[:1], view=case.thumb_view)
    except Exception as exc:  # a crash is a result of the matrix, not the end of it
        res.verdict = "error"
        res.error = f"{type(exc).__name__}: {exc}"
        res.measured = res.error
        renderer.release()
    res.seconds = time.perf_counter() - t0
    return res


def run_matrix(
    ctx,
    inputs: Inputs,
    cases: Sequence[Case] | None = None,
    algos: Sequence[str] | None = None,
    large: bool = True,
    programs=None,
    progress: Callable[[int, int, Result], None] | None = None,
) -> list[Result]:
    """Every case for every algorithm it applies to; ``progress(i, n, result)`` after each."""
    cases = list(CASES if cases is None else cases)
    if not large:
        cases = [c for c in cases if not c.large]
    algos = tuple(algos or algorithms())
    jobs = [(c, a) for c in cases for a in algos if c.algos is None or a in c.algos]
    renderer = _Renderer(ctx, programs)
    results = []
    try:
        for i, (case, algo) in enumerate(jobs, 1):
            res = run_case(renderer, case, inputs, algo)
            results.append(res)
            if progress is not None:
                progress(i, len(jobs), res)
    finally:
        renderer.release()
    return results


def view_depth(frames: Sequence[Frame], quantile: float = 99.0) -> float | None:
    """How far the view's geometry reaches (m): the distance ``quantile`` % of its pixels lie
    within (a few stray far pixels do not count), read from the first frame with linear z
    (exact; a 16-bit frame rounds far points onto the far plane), else the first frame. None
    without geometry, or when the frames are of a lone plane (:func:`app.params.notices` then
    keeps to its flat-plane rule)."""
    if not frames or frames[0].setup.plane:
        return None
    f = next((f for f in frames if f.setup.params["depth"] == "z32f"), frames[0])
    d = -f.position[..., 2][f.geometry]
    d = d[np.isfinite(d) & (d > 0)]
    return float(np.percentile(d, quantile)) if d.size else None


def _notices_for(setup: Setup, depth: float | None = None) -> list[str]:
    notices = getattr(P, "notices", None)
    if notices is None:
        return []
    cam = setup.camera
    return list(notices(setup.params, near=cam.near, far=cam.far, fov_y=cam.fov_y, depth=depth))


def _measure(res: Result, frames: list[Frame]) -> None:
    lo, hi, bad, out, gbad, plane = math.inf, -math.inf, 0, 0, 0, None
    for f in frames:
        for a in (f.raw_full, f.filtered_full):
            finite = np.isfinite(a)
            bad += int((~finite).sum())
            v = a[finite]
            out += int(((v < 0) | (v > 1)).sum())
            if v.size:
                lo, hi = min(lo, float(v.min())), max(hi, float(v.max()))
        gbad += int((~np.isfinite(f.position_full)).sum() + (~np.isfinite(f.normal_full)).sum())
        if f.setup.plane and f.geometry.any():  # over finite pixels: the NaN count has the rest
            vals = np.concatenate([a[f.geometry] for a in (f.raw, f.filtered)])
            vals = vals[np.isfinite(vals)]
            e = float(np.abs(1.0 - vals).max()) if vals.size else math.nan
            plane = e if plane is None else max(plane, e)
    first = frames[0]
    sel = first.filtered[first.geometry] if first.geometry.any() else first.filtered.ravel()
    sel = sel[np.isfinite(sel)]
    res.a_min, res.a_max = lo, hi
    res.a_mean = float(sel.mean()) if sel.size else math.nan
    res.nonfinite, res.out_of_range, res.gbuffer_nonfinite = bad, out, gbad
    res.plane_error = plane


def summary(results: Sequence[Result]) -> dict[str, int]:
    out = {"pass": 0, "n/a": 0, "FAIL": 0, "error": 0}
    for r in results:
        out[r.verdict] = out.get(r.verdict, 0) + 1
    return out


# --- thumbnails ------------------------------------------------------------------------------

SKY_RGB = (176, 196, 222)
NAN_RGB = (255, 0, 255)
OUT_RGB = (255, 40, 40)
THUMB_H = 90


def ao_image(a: np.ndarray, geometry: np.ndarray | None = None) -> np.ndarray:
    """(h, w, 3) uint8: grey = A (linear), sky pale blue, NaN/Inf magenta, out of range red."""
    finite = np.isfinite(a)
    v = np.where(finite, a, 0.0)
    img = np.repeat((np.clip(v, 0, 1) * 255 + 0.5).astype(np.uint8)[..., None], 3, axis=2)
    if geometry is not None:
        img[~geometry & finite & (v == 1.0)] = SKY_RGB
    img[finite & ((v < 0) | (v > 1))] = OUT_RGB
    img[~finite] = NAN_RGB
    return img


def thumbnail(frames: Sequence[Frame], height: int = THUMB_H, view: str = "filtered"):
    """(h, w, 3) uint8: each frame's A (``view`` = raw | filtered | raw_x10, the raw A at 10×
    contrast) scaled to ``height`` rows
    (tiny targets blown up with nearest pixels, large ones box-filtered down), side by side."""
    from PIL import Image

    tiles = []
    for f in frames:
        if view == "raw_x10":  # 1 − 10·(1 − A): the talk's slides over-darken the same way
            a = np.clip(1.0 - 10.0 * (1.0 - f.raw), 0.0, 1.0)
        else:
            a = getattr(f, view)
        img = Image.fromarray(ao_image(a, f.geometry))
        h = height if img.height <= 8 else min(height, img.height)
        w = min(max(1, round(img.width * h / img.height)), 4 * height)
        resample = Image.NEAREST if h >= img.height else Image.BOX
        tiles.append(np.asarray(img.resize((w, h), resample)))
    h = max(t.shape[0] for t in tiles)
    sep = np.full((h, 2, 3), 40, np.uint8)
    row = []
    for t in tiles:
        if t.shape[0] < h:
            t = np.concatenate([t, np.full((h - t.shape[0], t.shape[1], 3), 40, np.uint8)])
        row += [t, sep]
    return np.concatenate(row[:-1], axis=1)


# --- checks ----------------------------------------------------------------------------------


def _fmt(x: float) -> str:
    return f"{x:.3g}"


def plane_within(tol: float, per_algo: dict | None = None):
    """Flat-plane error (raw and filtered) at most ``tol`` (or ``per_algo[algo]``) on the
    first frame."""

    def check(frames, algo, inputs):
        tol_ = (per_algo or {}).get(algo, tol)
        f = frames[0]
        geo = f.geometry
        if geo.sum() < 0.2 * geo.size:
            return Outcome(False, f"the plane covers only {geo.mean():.0%} of the frame")
        err = max(float(np.abs(1 - a[geo]).max()) for a in (f.raw, f.filtered))
        return Outcome(err <= tol_, f"max |1 − A| = {_fmt(err)} (≤ {tol_:g})", err)

    return check


def plane_darkens(min_mean: float, min_worst: float):
    """The first frame's plane is darker than A = 1: mean and worst darkening of raw A."""

    def check(frames, algo, inputs):
        f = frames[0]
        dark = 1.0 - f.raw[f.geometry]
        mean, worst = float(dark.mean()), float(dark.max())
        ok = mean >= min_mean and worst >= min_worst
        return Outcome(
            ok,
            f"mean 1 − A = {_fmt(mean)} (≥ {min_mean:g}), worst {_fmt(worst)} (≥ {min_worst:g})",
            mean,
        )

    return check


def all_equal(value: float = 1.0, tol: float = 0.0):
    """Every pixel (raw and filtered, guard band included) within ``tol`` of ``value``."""

    def check(frames, algo, inputs):
        err = max(float(np.nanmax(np.abs(a - value))) for f in frames for a in (f.raw_full,))
        err = max(err, *(float(np.nanmax(np.abs(f.filtered_full - value))) for f in frames))
        return Outcome(err <= tol, f"max |A − {value:g}| = {_fmt(err)} (≤ {tol:g})", err)

    return check


def no_geometry(f: Frame) -> Outcome | None:
    """n/a when frame ``f`` shows fewer than MIN_GEOMETRY_PX pixels of geometry (the view, or
    its clip planes, leave nothing to measure), else None."""
    cam = f.setup.camera
    if not cam.near < cam.far:  # e.g. near 1 m on a scene whose far plane is 5 cm away
        return not_applicable(
            f"the near plane ({cam.near:g} m) is not in front of the far "
            f"plane ({cam.far:g} m): no view"
        )
    n = int(f.geometry.sum())
    if n >= MIN_GEOMETRY_PX:
        return None
    what = "no geometry" if n == 0 else f"only {n} px of geometry"
    return not_applicable(
        f"{what} in view between near {cam.near:g} m and far {cam.far:g} m: nothing to compare"
    )


def no_common_geometry(a: Frame, b: Frame) -> Outcome | None:
    """n/a when frames ``a`` and ``b`` share fewer than MIN_GEOMETRY_PX geometry pixels."""
    for f in (a, b):
        out = no_geometry(f)
        if out is not None:
            return out
    n = int((a.geometry & b.geometry).sum())
    if n >= MIN_GEOMETRY_PX:
        return None
    return not_applicable(f"only {n} px have geometry in both {a.setup.label} and the reference")


def close_to_reference(mean_tol: float, max_tol: float | None = None, which="filtered"):
    """Frame 0 against frame 1 (the reference) on pixels with geometry in both."""

    def check(frames, algo, inputs):
        a, b = frames[0], frames[1]
        na = no_common_geometry(a, b)
        if na is not None:
            return na
        both = a.geometry & b.geometry
        d = np.abs(getattr(a, which) - getattr(b, which))[both]
        mean, worst = float(d.mean()), float(d.max())
        ok = mean <= mean_tol and (max_tol is None or worst <= max_tol)
        bound = f"≤ {mean_tol:g}" + ("" if max_tol is None else f"; max ≤ {max_tol:g}")
        return Outcome(
            ok, f"vs {b.setup.label}: mean |ΔA| = {_fmt(mean)}, max {_fmt(worst)} ({bound})", mean
        )

    return check


def noticed_or_close(mean_tol: float):
    """Either the table warned about frame 0's setup, or it matches frame 1 (reference)."""
    ref = close_to_reference(mean_tol)

    def check(frames, algo, inputs):
        out = ref(frames, algo, inputs)
        notes = _notices_for(frames[0].setup, view_depth(frames))
        if not out.applies:
            return out
        if out.ok:
            return Outcome(True, out.measured + ("; notice given" if notes else ""), out.value)
        if notes:
            return Outcome(True, out.measured + "; outside it, and the table warns", out.value)
        return Outcome(False, out.measured + "; and no notice warned of it", out.value)

    return check


def ordered(direction: int, tol: float = 1e-6, which="raw"):
    """Pixelwise order across the frames: direction −1 = A never rises from frame to frame."""

    def check(frames, algo, inputs):
        worst = 0.0
        for a, b in zip(frames, frames[1:], strict=False):
            diff = (getattr(b, which) - getattr(a, which)) * direction
            worst = min(worst, float(np.nanmin(diff)))
        labels = " ≥ " if direction < 0 else " ≤ "
        text = labels.join(f.setup.label for f in frames)
        return Outcome(worst >= -tol, f"A({text}) pixelwise; worst violation {_fmt(-worst)}", worst)

    return check


def mean_at_least(bound: float, frac: float | None = None):
    def check(frames, algo, inputs):
        f = frames[0]
        na = no_geometry(f)  # sky is A = 1: a mean over it would pass for nothing
        if na is not None:
            return na
        a = f.filtered[f.geometry]
        mean = float(a.mean())
        if frac is None:
            return Outcome(mean >= bound, f"mean A = {mean:.4f} (≥ {bound:g})", mean)
        share = float((f.raw[f.geometry] >= bound).mean())
        return Outcome(
            share >= frac,
            f"{share:.2%} of px have raw A ≥ {bound:g} (≥ {frac:.0%}); mean {mean:.4f}",
            share,
        )

    return check


def full_samples():
    """Every geometry pixel took the algorithm's full sample count (the radius saturated)."""

    def check(frames, algo, inputs):
        f = frames[0]
        na = no_geometry(f)
        if na is not None:
            return na
        p = f.setup.params
        full = {
            "alchemy": p["s"],
            "vo": p["vo_samples"],
            "hbao": p["hbao_directions"] * p["hbao_steps"],
        }[algo]
        spp = f.spp[f.geometry]
        share = float((spp == full).mean())
        return Outcome(share == 1.0, f"{share:.2%} of geometry px took all {full} samples", share)

    return check


def filtered_equals_raw():
    def check(frames, algo, inputs):
        f = frames[0]
        err = float(np.abs(f.filtered_full - f.raw_full).max())
        return Outcome(err == 0.0, f"max |filtered − raw| = {_fmt(err)} (= 0)", err)

    return check


def clamp_holds(margin_px: float = 2.0, tol: float = 1e-3):
    """r′ ≤ r′_max near the near plane, seen on screen: no floor pixel farther than
    r′_max + margin from the wall is darker than 1 − tol (with taps out to r′ it would be),
    while some within reach are (the wall really occludes)."""
    from scipy import ndimage

    def check(frames, algo, inputs):
        knob = KNOBS[algo].max_radius_px
        f = frames[0]
        if knob is None:
            return Outcome(True, f"{algo} has no projected-radius clamp: finiteness only")
        r_max = float(f.setup.params[knob]) * f.setup.size[1] / 720.0
        world = f.world(full=True)
        geo = f.position_full[..., 3] != 0
        wall = geo & (world[..., 1] > 1e-3)
        floor = geo & ~wall
        dist = ndimage.distance_transform_edt(~wall)
        far = floor & (dist > r_max + margin_px)
        near = floor & (dist <= r_max)
        d_min = float(-f.position_full[..., 2][geo].max())
        unclamped = f.proj_scale * radius_of(algo, f.setup.params) / max(d_min, 1e-30)
        if far.sum() < 20 or near.sum() < 20:
            return Outcome(False, f"setup: {far.sum()} far / {near.sum()} near floor px")
        dark_far = float((1 - f.raw_full[far]).max())
        dark_near = float((1 - f.raw_full[near]).max())
        ok = dark_far <= tol and dark_near > 0.05
        return Outcome(
            ok,
            f"r′ unclamped up to {unclamped:.0f} px, r′_max = {r_max:.1f} px: floor beyond "
            f"r′_max darkened by ≤ {_fmt(dark_far)} (≤ {tol:g}); within it up to "
            f"{_fmt(dark_near)} (> 0.05)",
            dark_far,
        )

    return check


# The crease patch measured under a tilting camera: floor points 0.05..0.5 m from the wall.
CREASE_PATCH = (0.05, 0.5)


def crease_mean(f: Frame) -> float:
    w = f.world()
    m = (
        f.geometry
        & (np.abs(w[..., 1]) < 1e-3)
        & (w[..., 0] > CREASE_PATCH[0])
        & (w[..., 0] < CREASE_PATCH[1])
        & (np.abs(w[..., 2]) < 1.0)
    )
    return float(f.filtered[m].mean()) if m.sum() >= 10 else math.nan


# Measured over 10°..70° at 128×72, 160×90 and 320×180 (llvmpipe): Alchemy 0.06–0.14,
# VO 0.16–0.27, HBAO 0.04–0.09. Past 70° every method brightens (0.66 at 85°): the 10 m wall
# is then seen edge-on and the screen holds almost none of it.
TILT_BOUND = {"alchemy": 0.15, "vo": 0.30, "hbao": 0.10}


def tilt_consistent():
    def check(frames, algo, inputs):
        means = [crease_mean(f) for f in frames]
        if any(math.isnan(m) for m in means):
            return Outcome(False, "the crease patch is not visible in every tilt")
        spread = max(means) - min(means)
        bound = TILT_BOUND.get(algo, 0.1)
        text = ", ".join(f"{f.setup.label} {m:.3f}" for f, m in zip(frames, means, strict=True))
        return Outcome(
            spread <= bound, f"crease mean A {text}: spread {spread:.3f} (≤ {bound:g})", spread
        )

    return check


EDGE_REF_GUARD = 256  # px at 720p: as wide as the largest r′_max default, so no tap leaves it
EDGE_BOUND = 0.06  # measured at the default 20 px: Alchemy +0.024..0.036, HBAO +0.020..0.027
# A guard band moves every pixel's sample pattern (the rotation hashes read the pixel), so the
# frames differ by noise even far from the edge: the interior's mean A shifted by up to 0.014
# between them (SteampunkRobot, Alchemy, 160×90). Only an edge bias above this shows.
EDGE_NOISE = 0.01
# Share of the frame's border pixels that must be geometry for the edge to be measured: fewer,
# and the object does not reach the edge (off-frame taps would find nothing either way).
EDGE_MIN_SHARE = 0.01


def frame_border(shape) -> np.ndarray:
    """(h, w) bool: the outermost row and column on every side."""
    m = np.zeros(shape, bool)
    m[0] = m[-1] = True
    m[:, 0] = m[:, -1] = True
    return m


def edge_strip(f: Frame) -> np.ndarray:
    h, w = f.filtered.shape
    e = max(2, h // 18)
    m = np.zeros((h, w), bool)
    m[:, :e] = m[:, -e:] = m[:e] = m[-e:] = True
    return m & f.geometry


def edge_bias():
    """Mean signed A − A_ref (filtered) on the frame's edge strip: frames = [default guard,
    no guard, reference guard]. Off-frame taps count as unoccluded, so edges come out light."""

    def check(frames, algo, inputs):
        ref = frames[2]
        g = frames[0].setup.params["guard_band"]
        if g == 0:
            return not_applicable("the scene's guard band is 0: nothing to compare with none")
        border = frame_border(ref.geometry.shape)
        touching = int((border & ref.geometry).sum())
        if touching < max(1.0, EDGE_MIN_SHARE * border.sum()):
            return not_applicable(
                f"the object never reaches the frame edge ({touching} of {border.sum()} "
                "border px are geometry)"
            )
        bias = []
        for f in frames[:2]:
            m = edge_strip(f) & ref.geometry  # not empty: the border is part of the strip
            bias.append(float((f.filtered - ref.filtered)[m].mean()))
        text = (
            f"edge bias {bias[0]:+.4f} with g = {g} px at 720p, {bias[1]:+.4f} with none "
            f"(≤ {EDGE_BOUND:g})"
        )
        better = algo == "vo" or bias[0] < bias[1]
        if not better and bias[1] <= EDGE_NOISE:
            better = True
            text += f"; with none it is within the {EDGE_NOISE:g} noise: nothing to remove"
        return Outcome(bias[0] <= EDGE_BOUND and better, text, bias[0])

    return check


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
    from app.passes.targets import read_float

    pos = read_float(gbuffer.position).copy()
    nrm = read_float(gbuffer.normal).copy()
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
    gbuffer.position.write(np.ascontiguousarray(pos).tobytes())
    gbuffer.normal.write(np.ascontiguousarray(nrm).tobytes())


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


# --- the cases -------------------------------------------------------------------------------

# Tolerances, stated once (measured on llvmpipe at the small targets; see the report).
PLANE_TOL = 1e-3  # flat plane at z32f / d32f / d24, and at d16 with β ≥ 1e-4 and near ≥ 0.5 m
VO_D16_TOL = 1e-2  # VO has no bias: its 16-bit flat plane (near 0.5 m) measured 2.6e-3..3.6e-3
GAME_NEAR = 0.5  # a game-like near plane (m) for the talk's 16-bit slide
SLIDE_SIZE = (320, 180)


def _plane(inputs, near=GAME_NEAR, size=None, **changes) -> Setup:
    scene, cam = inputs.synthetic("plane", flat_plane)
    cam = replace(cam, near=near)
    return Setup(
        scene,
        cam,
        synthetic_params(0.5, **changes),
        size or inputs.size,
        _label(changes),
        plane=True,
    )


def _slide(inputs, depth="d16", **changes) -> Setup:
    """The talk's 16-bit slide: a flat plane at no less than 320×180, where enough pixels
    lie at 2–5 m for β = 0's round-off to show whatever the matrix's target size."""
    w, h = inputs.size
    size = (w, h) if h >= SLIDE_SIZE[1] else SLIDE_SIZE
    return _plane(inputs, size=size, depth=depth, **changes)


def _label(changes: dict) -> str:
    return (
        ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in changes.items())
        or "defaults"
    )


def _scene(inputs, label=None, camera=None, size=None, **changes) -> Setup:
    return Setup(
        inputs.scene,
        camera or inputs.camera,
        inputs.params.replace(**changes),
        size or inputs.size,
        label or _label(changes),
    )


def _crease(inputs, camera=None, label=None, **changes) -> Setup:
    scene, cam = inputs.synthetic("crease", wall_on_floor)
    return Setup(
        scene,
        camera or cam,
        synthetic_params(1.0, **changes),
        inputs.size,
        label or _label(changes),
    )


def _pair(variant: Callable[[Inputs, str], Setup], reference: Callable[[Inputs, str], Setup]):
    def setups(inputs, algo):
        return [variant(inputs, algo), reference(inputs, algo)]

    return setups


def _one(build: Callable[[Inputs, str], Setup]):
    return lambda inputs, algo: [build(inputs, algo)]


def _clip(near=None, far=None, depth="d24"):
    def variant(inputs, algo):
        cam = inputs.camera
        cam = replace(
            cam,
            near=near if near is not None else cam.near,
            far=far if far is not None else cam.far,
        )
        return _scene(
            inputs, f"near={cam.near:g}, far={cam.far:g}, {depth}", camera=cam, depth=depth
        )

    def reference(inputs, algo):
        s = variant(inputs, algo)
        return replace(s, params=s.params.replace(depth="z32f"), label="z32f, same clip planes")

    return _pair(variant, reference)


def _radius_scale(factor):
    def build(inputs, algo):
        r = factor * max(inputs.scene.diagonal, 1e-6)
        return _scene(inputs, f"{KNOBS[algo].radius} = {r:.3g} m", **radius_changes(algo, r))

    return build


def _max_samples(inputs, algo, fraction=1.0):
    changes = {}
    for n in KNOBS[algo].samples:
        v = max(int(P.BY_NAME[n].lo), int(P.BY_NAME[n].hi * fraction))
        changes[n] = v + (v % 2 if n == "vo_samples" else 0)  # VO samples come in pairs
    return _scene(inputs, **changes)


def _half_samples(inputs, algo):
    return _max_samples(inputs, algo, 0.5)


def _min_samples(inputs, algo):
    changes = {n: int(P.BY_NAME[n].lo) for n in KNOBS[algo].samples}
    if algo == "alchemy":
        changes["max_bands"] = 1
    return _scene(inputs, **changes)


def _defaults(inputs, algo):
    return _scene(inputs, "scene defaults")


def _near_clamp(inputs, algo):
    scene, cam = inputs.synthetic("near", near_plane_scene)
    h = inputs.size[1]
    # Alchemy: a 5 cm radius, whose unclamped r′ spans the frame near the camera; HBAO and
    # VO ignore samples farther than R in the world, so they get R = 1 m (the wall in reach).
    r = 0.05 if algo == "alchemy" else 1.0
    changes = {"sigma": 1.0, "epsilon": 1e-8}
    knob = KNOBS[algo].max_radius_px
    if knob is not None:
        changes[knob] = (h / 4.0) * 720.0 / h  # r′_max = a quarter of the frame height
    return Setup(scene, cam, synthetic_params(r, **changes), inputs.size, "touching the near plane")


def _grazing_plane(inputs, algo):
    """A plane seen at 89.9° from its normal at the centre of the frame (0.1° below the
    horizon) from 1 cm up; r scaled so the grazing pixels still take samples."""
    scene, _ = inputs.synthetic("plane", flat_plane)
    h = 0.01
    dist = h / math.tan(math.radians(0.1))
    cam = Camera((0.0, h, 0.0), (0.0, 0.0, -dist), fov_y=20.0, near=0.002, far=1000.0)
    return Setup(scene, cam, synthetic_params(0.5), inputs.size, "89.9° at the centre", plane=True)


def _grazing_wall(inputs, algo):
    """Looking along the wall of the crease scene, 0.1° off its plane."""
    scene, _ = inputs.synthetic("crease", wall_on_floor)
    d = 6.0
    off = d * math.tan(math.radians(0.1))
    cam = Camera((off, 1.0, 6.0), (0.0, 1.0, 0.0), fov_y=50.0, near=0.05, far=100.0)
    return Setup(scene, cam, synthetic_params(1.0), inputs.size, "along the wall, 0.1° off")


def _tilts(inputs, algo):
    scene, _ = inputs.synthetic("crease", wall_on_floor)
    return [Setup(scene, c, synthetic_params(1.0), inputs.size, c.name) for c in tilt_cameras()]


def _room(inputs, algo):
    scene, cam = inputs.synthetic("room", room)
    return Setup(scene, cam, synthetic_params(1.0), inputs.size, "inside a closed box")


def _bad_vertices(inputs, algo):
    dirty, clean, cam = inputs.synthetic("bad", bad_vertices)
    return [
        Setup(dirty, cam, synthetic_params(1.0), inputs.size, "with bad triangles"),
        Setup(clean, cam, synthetic_params(1.0), inputs.size, "clean scene"),
    ]


def _huge(inputs, algo):
    scene, cam = inputs.synthetic("huge", huge_triangle)
    return Setup(scene, cam, synthetic_params(1.0), inputs.size, "1e6 and 1e30 m triangles")


def _poisoned(inputs, algo):
    scene, cam = inputs.synthetic("crease", wall_on_floor)
    return Setup(
        scene,
        cam,
        synthetic_params(1.0),
        inputs.size,
        "NaN/Inf in the G-buffer",
        poison=poison_gbuffer,
    )


def _edge_frames(inputs, algo):
    g = int(inputs.params["guard_band"])
    return [
        _scene(inputs, f"g = {g}"),
        _scene(inputs, "g = 0", guard_band=0),
        _scene(inputs, f"g = {EDGE_REF_GUARD}", guard_band=EDGE_REF_GUARD),
    ]


def _empty(inputs, algo):
    _, cam = inputs.synthetic("crease", wall_on_floor)
    return Setup(empty_scene(), cam, synthetic_params(1.0), inputs.size, "no meshes")


def _tiny_target(inputs, algo):
    return _scene(inputs, "1×1", size=(1, 1))


def _large_target(inputs, algo):
    return _scene(inputs, f"{inputs.large_size[0]}×{inputs.large_size[1]}", size=inputs.large_size)


def _large_reference(inputs, algo):
    w, h = inputs.large_size
    small = max(1, round(inputs.size[1] * w / h)), inputs.size[1]
    return _scene(inputs, f"{small[0]}×{small[1]}", size=small)


def _large_check(mean_tol: float):
    def check(frames, algo, inputs):
        a, b = frames
        na = no_geometry(a) or no_geometry(b)  # two sizes: no pixelwise overlap to take
        if na is not None:
            return na
        ma = float(a.filtered[a.geometry].mean())
        mb = float(b.filtered[b.geometry].mean())
        d = abs(ma - mb)
        return Outcome(
            d <= mean_tol,
            f"mean A {ma:.4f} vs {mb:.4f} at {b.setup.label}: |Δ| = {_fmt(d)} (≤ {mean_tol:g})",
            d,
        )

    return check


# The smallest target at which "AO at half resolution keeps the full-resolution level" is
# asked. Every method reads whole pixels within r′, so once the half-resolution target leaves
# r′ only a few px wide, A follows the pixel size rather than the upsampler. HBAO marches
# N = min(N_s, r′) whole-pixel steps: at 320×180 its half-resolution target is 160×90, r′ there
# is 2–5 px, and the fewer, coarser steps raise A by up to 0.062 (JapaneseTemple 0.923 vs
# 0.861), much as full-resolution HBAO at 160×90 does by itself (0.915): the half-resolution
# path reproduces the method at its own pixel size. At 640×360 the eleven repository scenes
# shift by ≤ 0.007 (HBAO) and ≤ 0.012 (VO, 0.023 at 320×180); Alchemy stays within 0.008 at
# 320×180 (0.017 with σ = r).
HALF_RES_SIZE = {"alchemy": (320, 180), "vo": (640, 360), "hbao": (640, 360)}


def _at_least_half_res_size(setups):
    """The same frames at no less than HALF_RES_SIZE[algo] (a half-resolution AO at 64×36
    measures the target size, not the upsampler)."""

    def build(inputs, algo):
        least = HALF_RES_SIZE.get(algo, SLIDE_SIZE)
        size = inputs.size if inputs.size[1] >= least[1] else least
        return [replace(s, size=size) for s in setups(inputs, algo)]

    return build


def _scene_pair(variant_changes: dict, label=None):
    return _pair(lambda i, a: _scene(i, label, **variant_changes), _defaults)


def _sweep(name, values):
    def setups(inputs, algo):
        return [_scene(inputs, f"{name}={v:g}", **{name: v}) for v in values]

    return setups


ALCH = ("alchemy",)
VO = ("vo",)
HBAO = ("hbao",)

CASES: tuple[Case, ...] = (
    # --- depth precision (the talk's bias slide) --------------------------------------------
    Case(
        "plane z32f",
        "depth",
        f"flat plane A = 1 (|1 − A| ≤ {PLANE_TOL:g})",
        _one(lambda i, a: _plane(i, depth="z32f")),
        plane_within(PLANE_TOL),
    ),
    Case(
        "plane d32f",
        "depth",
        f"flat plane A = 1 (|1 − A| ≤ {PLANE_TOL:g})",
        _one(lambda i, a: _plane(i, depth="d32f")),
        plane_within(PLANE_TOL),
    ),
    Case(
        "plane d24",
        "depth",
        f"flat plane A = 1 (|1 − A| ≤ {PLANE_TOL:g})",
        _one(lambda i, a: _plane(i, depth="d24")),
        plane_within(PLANE_TOL),
    ),
    Case(
        "plane d16, β = 1e-4",
        "depth",
        f"near 0.5 m: flat plane A = 1 (|1 − A| ≤ {PLANE_TOL:g}; VO, which has no β: "
        f"≤ {VO_D16_TOL:g}), the talk's β = 1e-4 slide",
        _one(lambda i, a: _slide(i, beta=1e-4)),
        plane_within(PLANE_TOL, {"vo": VO_D16_TOL}),
        thumb_view="raw_x10",
    ),
    Case(
        "plane d16, β = 1e-3",
        "depth",
        f"near 0.5 m: flat plane A = 1 (≤ {PLANE_TOL:g})",
        _one(lambda i, a: _slide(i, beta=1e-3)),
        plane_within(PLANE_TOL),
        ALCH,
    ),
    Case(
        "plane d16, β = 0",
        "depth",
        "near 0.5 m: the plane self-shadows (the talk's β = 0 slide): measurably darker "
        "(thumbnail: raw A at 10× contrast)",
        _one(lambda i, a: _slide(i, beta=0.0)),
        plane_darkens(5e-4, 0.01),
        ALCH,
        thumb_view="raw_x10",
    ),
    Case(
        "plane d16, near 0.05 m",
        "depth",
        "β = 1e-4 cannot hide 16-bit steps with a 5 cm near plane: the table warns",
        _pair(
            lambda i, a: _slide(i, near=0.05),
            lambda i, a: replace(_slide(i, near=0.05, depth="z32f"), label="z32f"),
        ),
        noticed_or_close(1e-3),
        ALCH,
        thumb_view="raw_x10",
    ),
    Case(
        "scene d32f",
        "depth",
        "matches z32f (mean |ΔA| ≤ 0.01) or the table warns",
        _pair(lambda i, a: _scene(i, depth="d32f"), _defaults),
        noticed_or_close(0.01),
    ),
    Case(
        "scene d24",
        "depth",
        "matches z32f (mean |ΔA| ≤ 0.01) or the table warns",
        _pair(lambda i, a: _scene(i, depth="d24"), _defaults),
        noticed_or_close(0.01),
    ),
    Case(
        "scene d16",
        "depth",
        "matches z32f (mean |ΔA| ≤ 0.01) or the table warns",
        _pair(lambda i, a: _scene(i, depth="d16"), _defaults),
        noticed_or_close(0.01),
    ),
    # --- clip planes (24-bit depth, as hardware has) -----------------------------------------
    Case(
        "near 1e-4 m",
        "clip",
        "d24: matches z32f (mean |ΔA| ≤ 0.01) or the table warns",
        _clip(near=1e-4),
        noticed_or_close(0.01),
    ),
    Case(
        "near 1 m",
        "clip",
        "d24: matches z32f (mean |ΔA| ≤ 0.01) or the table warns",
        _clip(near=1.0),
        noticed_or_close(0.01),
    ),
    Case(
        "far 10 m",
        "clip",
        "d24: matches z32f (mean |ΔA| ≤ 0.01) or the table warns",
        _clip(far=10.0),
        noticed_or_close(0.01),
    ),
    Case(
        "far 1e5 m",
        "clip",
        "d24: matches z32f (mean |ΔA| ≤ 0.01) or the table warns",
        _clip(far=1e5),
        noticed_or_close(0.01),
    ),
    Case(
        "far ∞",
        "clip",
        "d24: matches z32f (mean |ΔA| ≤ 0.01) or the table warns",
        _clip(far=math.inf),
        noticed_or_close(0.01),
    ),
    Case(
        "near 1e-4, far 1e5, d16",
        "clip",
        "finite; matches z32f or the table warns",
        _clip(near=1e-4, far=1e5, depth="d16"),
        noticed_or_close(0.01),
    ),
    Case(
        "near 1e-4, far ∞, d16",
        "clip",
        "finite; matches z32f or the table warns",
        _clip(near=1e-4, far=math.inf, depth="d16"),
        noticed_or_close(0.01),
    ),
    Case(
        "near 1e-4, far ∞, d32f",
        "clip",
        "finite; matches z32f or the table warns",
        _clip(near=1e-4, far=math.inf, depth="d32f"),
        noticed_or_close(0.01),
    ),
    Case(
        "touching the near plane",
        "clip",
        "r′ ≤ r′_max: no floor px beyond r′_max of the wall is darkened (≤ 1e-3)",
        _one(_near_clamp),
        clamp_holds(),
    ),
    # --- radius --------------------------------------------------------------------------
    Case(
        "radius 1e-4 × scene",
        "radius",
        "the radius covers < 1 px: raw A ≥ 0.999 on ≥ 99 % of px",
        _one(_radius_scale(1e-4)),
        mean_at_least(0.999, frac=0.99),
    ),
    Case(
        "radius 1e3 × scene",
        "radius",
        "r′ clamps to r′_max everywhere: every geometry px takes all samples",
        _one(_radius_scale(1e3)),
        full_samples(),
        ("alchemy", "hbao"),
    ),
    Case(
        "radius 1e3 × scene (VO)",
        "radius",
        "finite and in [0, 1]",
        _one(_radius_scale(1e3)),
        None,
        VO,
    ),
    # --- the estimator's engine and artist parameters (Alchemy) ------------------------------
    Case(
        "ε = 0",
        "estimator",
        "mean |ΔA| ≤ 0.005 vs the scene's ε",
        _scene_pair({"epsilon": 0.0}),
        close_to_reference(0.005),
        ALCH,
    ),
    Case(
        "ε = 1e-12",
        "estimator",
        "mean |ΔA| ≤ 0.005 vs the scene's ε",
        _scene_pair({"epsilon": 1e-12}),
        close_to_reference(0.005),
        ALCH,
    ),
    Case(
        "β = 0",
        "estimator",
        "finite; self-shadowing allowed (mean |ΔA| ≤ 0.05)",
        _scene_pair({"beta": 0.0}),
        close_to_reference(0.05),
        ALCH,
    ),
    Case(
        "β = 1",
        "estimator",
        "offset obscurance: v·n̂ must exceed d, so A ≥ 0.999 on average",
        _one(lambda i, a: _scene(i, beta=1.0)),
        mean_at_least(0.999),
        ALCH,
    ),
    Case(
        "σ = 0",
        "estimator",
        "A = 1 exactly, raw and filtered",
        _one(lambda i, a: _scene(i, sigma=0.0)),
        all_equal(1.0),
        ALCH,
    ),
    Case(
        "σ = 0, ε = 0, β = 0",
        "estimator",
        "A = 1 exactly, even with 0/0 terms",
        _one(lambda i, a: _scene(i, sigma=0.0, epsilon=0.0, beta=0.0, lod=False)),
        all_equal(1.0),
        ALCH,
    ),
    Case(
        "σ = 1, 10, 100",
        "estimator",
        "A never rises as σ grows (pixelwise, raw)",
        _sweep("sigma", (1.0, 10.0, 100.0)),
        ordered(-1),
        ALCH,
    ),
    Case(
        "k = 0.01, 1, 100",
        "estimator",
        "A never rises as k grows (pixelwise, raw)",
        _sweep("k", (0.01, 1.0, 100.0)),
        ordered(-1),
        ALCH,
    ),
    Case("s = 1", "samples", "finite and in [0, 1]", _one(_min_samples), None),
    Case(
        "s = max",
        "samples",
        "the estimate converges: mean |ΔA| ≤ 0.02 vs half the maximum samples",
        _pair(_max_samples, _half_samples),
        close_to_reference(0.02),
    ),
    Case(
        "lod off, 8 bands",
        "samples",
        "every geometry px takes all s = 96 samples",
        _one(lambda i, a: _scene(i, s=96, max_bands=8, lod=False)),
        full_samples(),
        ALCH,
    ),
    Case(
        "r′_min = 1024 px",
        "samples",
        "no px reaches r′_min: A = 1 exactly",
        _one(lambda i, a: _scene(i, r_min_px=1024.0)),
        all_equal(1.0),
        ALCH,
    ),
    Case(
        "r′_full = 1 px, r′_max = 1 px",
        "samples",
        "finite and in [0, 1]",
        _one(lambda i, a: _scene(i, r_full_px=1.0, r_max_px=1.0, r_min_px=0.0)),
        None,
        ALCH,
    ),
    # --- VO and HBAO parameters -------------------------------------------------------------
    Case(
        "VO λ = 0.5, no pairs",
        "vo",
        "finite and in [0, 1]",
        _one(lambda i, a: _scene(i, vo_lambda=0.5, vo_pairs=False)),
        None,
        VO,
    ),
    Case(
        "HBAO θ_b = 0°, 80°",
        "hbao",
        "finite and in [0, 1]",
        _sweep("hbao_angle_bias", (0.0, 80.0)),
        None,
        HBAO,
    ),
    Case(
        "HBAO c = 0",
        "hbao",
        "A = 1 exactly",
        _one(lambda i, a: _scene(i, hbao_contrast=0.0)),
        all_equal(1.0),
        HBAO,
    ),
    Case(
        "HBAO c = 1, 10",
        "hbao",
        "A never rises as c grows (pixelwise, raw)",
        _sweep("hbao_contrast", (1.0, 10.0)),
        ordered(-1),
        HBAO,
    ),
    Case(
        "HBAO a = 0, r′_max = 1 px",
        "hbao",
        "finite and in [0, 1]",
        _one(lambda i, a: _scene(i, hbao_attenuation=0.0, hbao_max_radius_px=1.0)),
        None,
        HBAO,
    ),
    # --- filter and guard band ----------------------------------------------------------------
    Case(
        "filter R = 0",
        "filter",
        "the filter is off: filtered = raw exactly",
        _one(lambda i, a: _scene(i, filter_radius=0)),
        filtered_equals_raw(),
    ),
    Case(
        "filter R = 8, h = 4, E = 0",
        "filter",
        "finite and in [0, 1]",
        _one(lambda i, a: _scene(i, filter_radius=8, filter_step=4, edge_sharpness=0.0)),
        None,
    ),
    Case(
        "filter E = 100, normals",
        "filter",
        "finite and in [0, 1]",
        _one(lambda i, a: _scene(i, edge_sharpness=100.0, filter_normals=True)),
        None,
    ),
    Case(
        "screen edge, guard band",
        "filter",
        f"edge strip brighter than with a {EDGE_REF_GUARD} px guard by ≤ {EDGE_BOUND:g}; "
        "less than with no guard band (Alchemy, HBAO)",
        _edge_frames,
        edge_bias(),
    ),
    Case(
        "interpolated normals",
        "filter",
        "finite and in [0, 1]",
        _one(lambda i, a: _scene(i, normals="interpolated")),
        None,
    ),
    # --- geometry and views ------------------------------------------------------------------
    Case(
        "grazing plane 89.9°",
        "view",
        f"flat plane A = 1 (|1 − A| ≤ {PLANE_TOL:g})",
        _one(_grazing_plane),
        plane_within(PLANE_TOL),
    ),
    Case("grazing wall 89.9°", "view", "finite and in [0, 1]", _one(_grazing_wall), None),
    Case(
        "crease, camera tilting 10°..70°",
        "view",
        "more consistent intensity with angle: crease mean A spread ≤ the stated bound",
        _tilts,
        tilt_consistent(),
        strip=True,
    ),
    Case("camera inside geometry", "geometry", "finite and in [0, 1]", _one(_room), None),
    Case(
        "degenerate / NaN / Inf vertices",
        "geometry",
        "bad triangles drop out: same A as the clean scene (max |ΔA| ≤ 1e-6)",
        _bad_vertices,
        close_to_reference(1e-6, 1e-6),
    ),
    Case("vertices at 1e6 and 1e30 m", "geometry", "finite and in [0, 1]", _one(_huge), None),
    Case(
        "NaN/Inf fed into the G-buffer",
        "geometry",
        "AO and filter output finite in [0, 1]",
        _one(_poisoned),
        None,
        poisoned=True,
    ),
    Case(
        "empty scene", "geometry", "nothing occludes: A = 1 exactly", _one(_empty), all_equal(1.0)
    ),
    # --- targets -----------------------------------------------------------------------------
    Case(
        "1×1 target",
        "target",
        "every tap leaves the 1-px frame: A = 1 exactly",
        _one(_tiny_target),
        all_equal(1.0),
    ),
    Case(
        "large target",
        "target",
        "finite; mean A within 0.03 of the same view at the small size",
        _pair(_large_target, _large_reference),
        _large_check(0.03),
        large=True,
    ),
)

if "ao_scale" in P.BY_NAME:  # AO at half resolution, upsampled (where the pipeline has it)
    CASES += (
        Case(
            "plane, AO at half resolution",
            "target",
            f"flat plane A = 1 (|1 − A| ≤ {PLANE_TOL:g}) through downsample and upsample",
            _one(lambda i, a: _plane(i, ao_scale=0.5)),
            plane_within(PLANE_TOL),
        ),
        Case(
            "scene, AO at half resolution",
            "target",
            "at ≥ 320×180 (VO and HBAO, which need r′ to span more pixels: ≥ 640×360), keeps "
            "the full-resolution level: |Δ mean A| ≤ 0.02",
            _at_least_half_res_size(_scene_pair({"ao_scale": 0.5})),
            _large_check(0.02),
        ),
        Case(
            "1×1 target, AO at half resolution",
            "target",
            "A = 1 exactly",
            _one(lambda i, a: replace(_tiny_target(i, a), params=i.params.replace(ao_scale=0.5))),
            all_equal(1.0),
        ),
    )

BY_NAME = {c.name: c for c in CASES}
