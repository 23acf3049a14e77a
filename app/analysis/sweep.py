"""The speed/accuracy trade: a grid of settings, each timed and scored against the truth.

For every algorithm and every combination of the grid's values that applies to it, one point:

- **time**, measured round-robin once every point is scored (:func:`interleaved`): scoring
  renders each point ``warmup`` untimed frames (1) on the main view and one on the
  calibration view, which also warms it up (shaders compiled, targets allocated); then
  ``rounds`` rounds (5 by default), each of which times every point for ``repeat`` frames
  (1) with :func:`app.analysis.bench.time_passes`, in the grid's order. Every point's
  samples are then one round apart, at the same moments of each round as its neighbours',
  and slow drift of the machine (other jobs on shared cores, clocks) lands on every point
  alike instead of on whichever points the grid lists last. (Reversing every other round
  would put the first and last points' samples in adjacent pairs, where one burst of load
  hits two of them.) The point's cost ``time_ms`` is the sum of the medians, over its
  ``rounds × repeat`` timed frames, of the algorithm's own passes: AO and filter, and at
  ``ao_scale = 0.5`` the half-resolution copy (``downsample``) and the upsample. Its
  **spread**: ``time_min_ms``, ``time_max_ms`` and the quartiles ``time_q1_ms``,
  ``time_q3_ms`` (numpy's linear interpolation between order statistics), each taken per
  pass over the same frames and summed over the passes like the medians, so
  ``time_min_ms ≤ time_q1_ms ≤ time_ms ≤ time_q3_ms ≤ time_max_ms``; ``time_iqr_ms`` =
  q3 − q1, the interquartile range; ``time_samples_ms`` the per-frame totals as timed.
  The G-buffer is shared by every algorithm and every setting, so it is reported apart
  (``gbuffer_ms``, its median), not in the cost.
- **error** of the filtered AO against the truth of the falloff the method implies (each
  registry entry's ``truth``, app/algorithms.py, as in the ``compare`` command): RMSE,
  SSIM, mean signed error (negative = too dark), MAE, PSNR over the scene pixels, *as
  shipped*; and *calibrated*: after one gain γ (:func:`app.analysis.metrics.fit_gain`) fitted
  on a second view, the camera orbited by :data:`CALIBRATION_ORBIT_DEG` about its target, and
  applied to the main view (for Alchemy γ·σ is then the calibrated strength).

Which truth (``truth``, :data:`TRUTHS`): ``"world"`` (the default), the world-space reference
(:func:`app.analysis.reference.reference_for`: rays against the scene's triangles), or
``"screen"``, the depth-buffer truth (:func:`app.analysis.screen_truth.screen_truth_for`: the
same rays marched against the G-buffer as a height field of thickness T, by default
T = r, ``thickness`` to set it). The world truth scores the picture a method should give; the
depth-buffer truth what it could give from what the screen holds, so the screen-space part of
the error (occluders hidden or off screen) is not counted. The estimator's own bias at
convergence is in both, and no setting removes it (app/analysis/errors.py); the noise and the
filter that the settings trade are the same against either, so the two fronts differ mostly
by their floor, not by how much s or R buys (docs/speed-accuracy.md). Every view is scored
against the same kind, the calibration view included.

The truth is traced once per view from the *base* settings' G-buffer, at the base r (a grid
over r asks "how close does a smaller, cheaper r get to the look of this r?"), and cached on
disk (:func:`app.analysis.reference.compute`: scene hash, camera, G-buffer, r, rays, seed;
the depth-buffer truth beside it, keyed by T as well), so a second sweep of the same scene and
camera reuses it.

Grid names come from the parameter table (:mod:`app.params`); each applies to the algorithm
whose stage consumes it (``s``, ``max_bands``, ``r``, ``sigma`` … to Alchemy, ``vo_*`` to VO,
``hbao_*`` to HBAO) and the rest (``filter_radius``, ``ao_scale``, ``depth`` …) to all.

The Pareto front (:func:`pareto_front`), over all algorithms together and per algorithm,
where two costs count as different only where their spreads do not overlap. A point's cost
interval is its interquartile range [q1, q3]. b dominates a when b is at least as accurate
and *clearly* faster (b's interval entirely below a's: q3_b < q1_a), or when the intervals
overlap (equally fast within the spread) and b is more accurate; a point that is clearly
faster is never dominated by a slower one, however accurate. The front is built from the
most accurate point down: a point joins it unless a point already on it dominates it. (Costs
that overlap are not transitive, so "dominated by any point" could drop a whole stretch of
cheap points each overlapping a slightly slower, more accurate one; built this way, every
point off the front is dominated by one on it, and no front point by another.) A point with
no spread (one timed frame) has the interval [t, t], and the rule is then the plain one: no
worse in both, better in one.

Outputs (:func:`write_outputs`): ``points.csv``, ``points.json``, ``pareto.png``
(:func:`app.analysis.plot.plot_pareto`, drawn with Pillow, the spreads as horizontal error
bars, the truth named in its title) and the front as a text table (:func:`front_table`). The
truth is recorded in ``points.json`` (``"truth_source"``: world | screen, ``"thickness"``: T in
m or null; ``"truth"`` keeps the falloff each method is scored against) and in the last two
columns of ``points.csv`` (``truth``, ``thickness``).
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from app.algorithms import ALGOS, REGISTRY, owner_of
from app.analysis import (
    ROUNDS,  # interleaved timing rounds per point (module doc)
    metrics,
    motion,
    reference,
    screen_truth,
)
from app.analysis.bench import time_passes
from app.analysis.plot import plot_pareto
from app.camera import Camera
from app.fileio import atomic_write, atomic_write_text
from app.params import ALIASES, SAMPLES_PER_BAND, ParamError, Params, lookup
from app.pipeline import Pipeline

CALIBRATION_ORBIT_DEG = 25.0
# The error axis of the front: RMSE as shipped or calibrated, or the flicker along a short
# orbit (app/analysis/motion.py flicker_of: RMS of A_t − A_{t−1} at co-visible points).
METRICS = ("rmse", "calibrated_rmse", "flicker")
TRUTHS = ("world", "screen")  # the world-space reference, the depth-buffer truth (module doc)
TRUTH_TITLES = {"world": "world truth", "screen": "depth-buffer truth"}
# Short names for the plot's labels of front points.
SHORT = {
    "filter_radius": "R",
    "ao_scale": "×",
    "max_bands": "B",
    "vo_samples": "N",
    "hbao_directions": "dirs",
    "hbao_steps": "steps",
    "samples_per_band": "spb",
}


# -- the grid ---------------------------------------------------------------------------------
def algo_of(name: str) -> str | None:
    """The algorithm a table entry (or alias) belongs to, or None when it applies to all."""
    name = ALIASES.get(name, name)
    lookup(name)  # an unknown name says what is valid
    return owner_of(name)


def parse_grid(items: Sequence[str]) -> dict[str, list[Any]]:
    """``["s=6,12", "filter_radius=2,4"]`` → ``{"s": [6, 12], "filter_radius": [2, 4]}``,
    each value checked by the table (``samples_per_band`` as in ``--set``)."""
    grid: dict[str, list[Any]] = {}
    for item in items:
        name, sep, values = item.partition("=")
        name = name.strip()
        if not sep or not name or not values.strip():
            raise ParamError(f"--grid {item!r}: expected NAME=v1,v2,... e.g. --grid s=6,9,12")
        if name in grid:
            raise ParamError(f"--grid {name}: given twice; list every value in one --grid")
        if name in ALIASES:  # samples_per_band: checked like --set does, resolved per point
            param = SAMPLES_PER_BAND
        else:
            param = lookup(name)
        out = []
        for v in values.split(","):
            v = v.strip()
            if not v:
                raise ParamError(f"--grid {item!r}: an empty value; write NAME=v1,v2")
            out.append(param.coerce(v, where="--grid "))
        grid[name] = list(dict.fromkeys(out))
    return grid


def combinations(grid: Mapping[str, Sequence[Any]], algo: str) -> list[dict[str, Any]]:
    """Every combination of the grid's dimensions that apply to ``algo`` ([{}] if none)."""
    dims = [(n, vs) for n, vs in grid.items() if algo_of(n) in (None, algo)]
    if not dims:
        return [{}]
    names = [n for n, _ in dims]
    return [
        dict(zip(names, combo, strict=True)) for combo in itertools.product(*[v for _, v in dims])
    ]


# -- the truth ----------------------------------------------------------------------------------
@dataclass
class View:
    """One camera with the truth of every falloff the algorithms need (``truth[falloff]``:
    (h, w) float32 A) over ``mask``; ``refs`` the reference results (``from_cache`` etc.);
    ``kind`` which truth (:data:`TRUTHS`), ``thickness`` its T (m) for the screen's."""

    name: str
    camera: Camera
    truth: dict[str, np.ndarray]
    mask: np.ndarray
    refs: dict[str, reference.ReferenceResult]
    kind: str = "world"
    thickness: float | None = None


def check_truth(truth: str, thickness: float | None = None) -> None:
    """A ValueError unless ``truth`` is one of :data:`TRUTHS` and ``thickness`` (the screen
    truth's only) is None or a length > 0."""
    if truth not in TRUTHS:
        raise ValueError(f"truth {truth!r}: must be one of {', '.join(TRUTHS)}")
    if thickness is None:
        return
    if truth != "screen":
        raise ValueError(f"thickness {thickness:g}: only the screen (depth-buffer) truth has one")
    if not (math.isfinite(thickness) and thickness > 0):
        raise ValueError(f"thickness {thickness}: must be a length > 0 (m)")


def truth_thickness(truth: str, r: float, thickness: float | None = None) -> float | None:
    """The T the depth-buffer truth is marched with (``thickness``, else the default for r);
    None for the world truth."""
    if truth != "screen":
        return None
    return screen_truth.default_thickness(r) if thickness is None else float(thickness)


def truth_label(truth: str, thickness: float | None = None) -> str:
    """The truth named for titles and messages: world truth, depth-buffer truth (T = …)."""
    if truth == "screen" and thickness is not None:
        return f"{TRUTH_TITLES[truth]} (T = {thickness:.3g} m)"
    return TRUTH_TITLES[truth]


def orbit(camera: Camera, degrees: float) -> Camera:
    """The camera turned about the vertical (+Y) axis through its target."""
    eye, target = np.asarray(camera.position, float), np.asarray(camera.target, float)
    a = math.radians(degrees)
    rot = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
    return replace(camera, position=tuple(float(x) for x in target + rot @ (eye - target)))


def make_view(
    pipe: Pipeline,
    name: str,
    camera: Camera,
    algos: Sequence[str],
    rays: int,
    progress=None,
    *,
    truth: str = "world",
    thickness: float | None = None,
) -> View:
    """Render ``camera`` with the pipeline's current (base) settings and trace (or load) the
    ``truth`` (:data:`TRUTHS`) for ``algos`` at the base r: the world reference, or the
    depth-buffer truth of thickness ``thickness`` (default T for the base r)."""
    check_truth(truth, thickness)
    pipe.render(camera, algos=tuple(algos))
    T = truth_thickness(truth, pipe.params["r"], thickness)
    refs: dict[str, reference.ReferenceResult] = {}
    maps: dict[str, np.ndarray] = {}
    for a in algos:
        falloff = REGISTRY[a].truth
        trace = reference.traced_as(falloff)
        if trace not in refs:
            if truth == "screen":
                # Looked up on the module when called, so a test can stand a known truth in.
                refs[trace] = screen_truth.screen_truth_for(
                    pipe, falloff=trace, rays=rays, thickness=T, progress=progress
                )
            else:
                refs[trace] = reference.reference_for(
                    pipe, falloff=trace, rays=rays, progress=progress
                )
        maps[falloff] = refs[trace].get(falloff)[0]
    mask = next(iter(refs.values())).mask
    if not mask.any():
        raise ValueError(f"view {name!r}: the camera sees no geometry; choose another camera")
    return View(name, camera, maps, mask, refs, truth, T)


# -- one point ----------------------------------------------------------------------------------
@dataclass
class Point:
    """One algorithm at one setting: cost (ms) with its spread, shipped and calibrated error."""

    algo: str
    settings: dict[str, Any]
    time_ms: float  # the algorithm's passes, sum of medians (module doc)
    time_min_ms: float
    time_max_ms: float
    gbuffer_ms: float
    passes: dict[str, float]  # median ms per pass of this algorithm
    shipped: metrics.Metrics
    calibrated: metrics.Metrics | None = None
    gain: float | None = None
    front: bool = False  # on the front of every algorithm together
    algo_front: bool = False  # on this algorithm's own front
    extra: dict[str, Any] = field(default_factory=dict)
    time_q1_ms: float = math.nan  # quartiles of the cost (module doc); NaN: not measured
    time_q3_ms: float = math.nan
    time_samples_ms: list[float] = field(default_factory=list)  # per-frame totals, as timed

    def error(self, metric: str = "rmse") -> float:
        if metric == "rmse":
            return self.shipped.rmse
        if metric == "calibrated_rmse":
            return self.calibrated.rmse if self.calibrated is not None else math.nan
        if metric == "flicker":
            v = self.extra.get("flicker_rms")
            return math.nan if v is None else float(v)
        raise ValueError(f"metric {metric!r}: must be one of {', '.join(METRICS)}")

    def cost_interval(self) -> tuple[float, float]:
        """[q1, q3] of the cost: what the front compares (module doc); [t, t] without them."""
        if math.isfinite(self.time_q1_ms) and math.isfinite(self.time_q3_ms):
            return self.time_q1_ms, self.time_q3_ms
        return self.time_ms, self.time_ms

    def label(self) -> str:
        return ", ".join(f"{k}={_fmt(v)}" for k, v in self.settings.items()) or "(base)"

    def short_label(self) -> str:
        # A name without a short form keeps its '=': 'gtao_slices1' reads as one word.
        return " ".join(
            f"{SHORT[k]}{_fmt(v)}" if k in SHORT else f"{k}={_fmt(v)}"
            for k, v in self.settings.items()
        )

    def as_dict(self) -> dict[str, Any]:
        return {
            "algo": self.algo,
            "settings": dict(self.settings),
            "time_ms": self.time_ms,
            "time_min_ms": self.time_min_ms,
            "time_max_ms": self.time_max_ms,
            "time_q1_ms": self.time_q1_ms,
            "time_q3_ms": self.time_q3_ms,
            "time_iqr_ms": self.time_q3_ms - self.time_q1_ms,
            "time_samples_ms": list(self.time_samples_ms),
            "gbuffer_ms": self.gbuffer_ms,
            "passes_ms": dict(self.passes),
            "shipped": self.shipped.as_dict(),
            "calibrated": None if self.calibrated is None else self.calibrated.as_dict(),
            "gain": self.gain,
            "front": self.front,
            "algo_front": self.algo_front,
            **self.extra,
        }


def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def algo_time(timing, algo: str) -> tuple[float, float, float, dict[str, float]]:
    """(median, min, max, per-pass medians) of ``algo``'s own passes in a Timing (ms);
    min and max are sums of the per-pass extremes."""
    names = [n for n in timing.passes if n.startswith(algo + ".") or n == "downsample"]
    med = sum(timing.passes[n].median_ms for n in names)
    lo = sum(timing.passes[n].min_ms for n in names)
    hi = sum(timing.passes[n].max_ms for n in names)
    return med, lo, hi, {n: timing.passes[n].median_ms for n in names}


@dataclass(frozen=True)
class Cost:
    """A setting's cost over its timed frames (ms): each statistic taken per pass and summed
    over the algorithm's own passes (module doc); ``samples`` the per-frame totals."""

    median: float
    min: float
    max: float
    q1: float
    q3: float
    passes: dict[str, float]  # per-pass medians
    samples: tuple[float, ...]
    gbuffer: float = math.nan  # median of the G-buffer pass, when timed

    @property
    def iqr(self) -> float:
        return self.q3 - self.q1

    def interval(self) -> tuple[float, float]:
        return self.q1, self.q3


def own_passes(names, algo: str) -> list[str]:
    """The passes of a frame that are ``algo``'s cost (its own, and the shared half-size copy)."""
    return [n for n in names if n.startswith(algo + ".") or n == "downsample"]


def cost_of(frames: Sequence[Mapping[str, float]], algo: str) -> Cost:
    """The :class:`Cost` of ``algo`` from timed frames (each: pass name → ms)."""
    if not frames:
        raise ValueError("cost_of: no timed frames")
    names = own_passes(dict.fromkeys(n for f in frames for n in f), algo)
    per = {n: np.array([f[n] for f in frames if n in f], dtype=float) for n in names}
    q1 = q3 = 0.0
    for v in per.values():
        a, b = np.percentile(v, [25, 75])
        q1, q3 = q1 + float(a), q3 + float(b)
    g = [f["gbuffer"] for f in frames if "gbuffer" in f]
    return Cost(
        median=sum(float(np.median(v)) for v in per.values()),
        min=sum(float(v.min()) for v in per.values()),
        max=sum(float(v.max()) for v in per.values()),
        q1=q1,
        q3=q3,
        passes={n: float(np.median(v)) for n, v in per.items()},
        samples=tuple(float(sum(f.get(n, 0.0) for n in names)) for f in frames),
        gbuffer=float(np.median(g)) if g else math.nan,
    )


def interleaved(
    n: int,
    time_one: Callable[[int], Sequence[Mapping[str, float]]],
    rounds: int,
    on_visit: Callable[[int, int], Any] | None = None,
) -> list[list[Mapping[str, float]]]:
    """Time ``n`` settings round-robin: each of ``rounds`` rounds calls ``time_one(i)`` (the
    timed frames of setting i) once for every i, in order; returns each setting's frames, in
    the order timed. ``on_visit(round, i)`` is called before each visit (progress)."""
    if rounds < 1:
        raise ValueError(f"rounds = {rounds}: must be >= 1")
    frames: list[list[Mapping[str, float]]] = [[] for _ in range(n)]
    for k in range(rounds):
        for i in range(n):
            if on_visit is not None:
                on_visit(k, i)
            frames[i].extend(time_one(i))
    return frames


def score(
    pipe: Pipeline,
    algo: str,
    params: Params,
    main: View,
    calibration: View | None = None,
    *,
    warmup: int = 1,
    settings: Mapping[str, Any] | None = None,
) -> Point:
    """Render ``algo`` at ``params`` (``warmup`` frames, at least 1, on the main view) and
    score the last frame; the cost is left NaN, for :func:`interleaved` to measure."""
    pipe.set_params(params)
    for _ in range(max(1, warmup)):
        pipe.render(main.camera, algos=(algo,))
    est = pipe.read_ao("filtered", algo=algo)
    truth = main.truth[REGISTRY[algo].truth]
    shipped = metrics.evaluate(est, truth, main.mask, with_flip=False)
    calibrated = gain = None
    if calibration is not None:
        pipe.render(calibration.camera, algos=(algo,))
        cal_est = pipe.read_ao("filtered", algo=algo)
        try:
            gain = metrics.fit_gain(
                cal_est, calibration.truth[REGISTRY[algo].truth], calibration.mask
            )
            calibrated = metrics.evaluate(est, truth, main.mask, gain=gain, with_flip=False)
        except ValueError:  # no obscurance at all to scale
            gain, calibrated = None, shipped
    nan = math.nan
    return Point(algo, dict(settings or {}), nan, nan, nan, nan, {}, shipped, calibrated, gain)


def set_cost(point: Point, cost: Cost) -> Point:
    """Write a measured :class:`Cost` into the point."""
    point.time_ms, point.time_min_ms, point.time_max_ms = cost.median, cost.min, cost.max
    point.time_q1_ms, point.time_q3_ms = cost.q1, cost.q3
    point.time_samples_ms = list(cost.samples)
    point.passes = dict(cost.passes)
    point.gbuffer_ms = cost.gbuffer
    return point


def timed_frames(pipe: Pipeline, camera: Camera, algo: str, repeat: int) -> list[dict[str, float]]:
    """``repeat`` timed frames of ``algo`` at the pipeline's current settings, no warm-up
    (each: pass name → ms, from :func:`app.analysis.bench.time_passes`)."""
    out = []
    for _ in range(repeat):
        timing = time_passes(pipe, camera, (algo,), repeat=1, warmup=0)
        out.append({name: t.median_ms for name, t in timing.passes.items()})
    return out


# -- the Pareto front ---------------------------------------------------------------------------
def dominates(b: tuple[float, float, float], a: tuple[float, float, float]) -> bool:
    """Whether b = (lo, hi, error) dominates a (module doc): b at least as accurate and
    clearly faster (hi_b < lo_a), or of overlapping cost and more accurate."""
    b_lo, b_hi, b_err = b
    a_lo, a_hi, a_err = a
    if b_err > a_err:
        return False
    if b_hi < a_lo:  # clearly faster, at least as accurate
        return True
    overlap = not a_hi < b_lo  # (and not b_hi < a_lo, checked above)
    return overlap and b_err < a_err


def pareto_front(
    points: Sequence[tuple[float, float]],
    spreads: Sequence[tuple[float, float]] | None = None,
) -> list[int]:
    """Indices of the front, in order of time: minimise both coordinates of (time, error).

    ``spreads``: each point's cost interval (lo, hi), e.g. [q1, q3]; two costs differ only
    where their intervals do not overlap (:func:`dominates`, module doc). The front is built
    from the most accurate point down (ties: the lower time first), and a point joins it
    unless a point already on it dominates it. Dominance through overlapping spreads is not
    transitive (a and b of overlapping cost, b and c too, a clearly faster than c), so
    "dominated by any point" could leave a range of budgets with no front point; the front
    built this way is the one set whose points dominate every point off it and none of each
    other. Without spreads (or where one is NaN) a point's interval is [time, time]: a
    dominates b when a is no worse in both and better in one, and the front is exactly the
    non-dominated points. Equal points are both kept; points with a NaN time or error are
    never on the front."""
    ok = [i for i, (t, e) in enumerate(points) if not (math.isnan(t) or math.isnan(e))]
    box = {}
    for i in ok:
        t, e = points[i]
        lo, hi = (t, t) if spreads is None else spreads[i]
        if math.isnan(lo) or math.isnan(hi):
            lo, hi = t, t
        box[i] = (min(lo, t), max(hi, t), e)
    front: list[int] = []
    for i in sorted(ok, key=lambda i: (points[i][1], points[i][0], i)):
        if not any(dominates(box[j], box[i]) for j in front):
            front.append(i)
    return sorted(front, key=lambda i: (points[i][0], points[i][1], i))


def mark_fronts(points: Sequence[Point], metric: str = "rmse") -> list[int]:
    """Set ``front`` (all algorithms) and ``algo_front`` on each point; return the front.
    Costs are compared by their spreads (:meth:`Point.cost_interval`, module doc)."""
    xy = [(p.time_ms, p.error(metric)) for p in points]
    spreads = [p.cost_interval() for p in points]
    front = pareto_front(xy, spreads)
    for i, p in enumerate(points):
        p.front = i in front
        p.algo_front = False
    for algo in {p.algo for p in points}:
        idx = [i for i, p in enumerate(points) if p.algo == algo]
        for j in pareto_front([xy[i] for i in idx], [spreads[i] for i in idx]):
            points[idx[j]].algo_front = True
    return front


# -- progress -----------------------------------------------------------------------------------
def progress_bar(
    total: int, label: str = "sweep", enabled: bool | None = None, stream=None, unit="point"
):
    """A one-line tqdm bar on stderr: ``label: 25%|##   | 3/12 [00:20<01:00]  current``; shown
    when ``enabled``, or, when it is None, when the stream is a terminal. Set the current item
    with ``set_postfix_str``, count with ``update()``, end with ``close()``."""
    return tqdm(
        total=max(1, total),
        desc=label,
        file=stream or sys.stderr,
        disable=None if enabled is None else not enabled,  # None: off unless a terminal
        unit=unit,
        dynamic_ncols=True,
    )


# -- the sweep ----------------------------------------------------------------------------------
@dataclass
class SweepResult:
    points: list[Point]
    front: list[int]
    skipped: list[tuple[str, dict, str]]  # (algo, settings, why)
    views: list[View]
    meta: dict[str, Any]
    metric: str = "rmse"


def run_sweep(
    ctx,
    scene,
    camera: Camera,
    size: tuple[int, int],
    base: Params,
    algos: Sequence[str],
    grid: Mapping[str, Sequence[Any]],
    *,
    rays: int = 64,
    calibration_rays: int = 32,
    calibrate: bool = True,
    repeat: int = 1,
    warmup: int = 1,
    rounds: int = ROUNDS,
    metric: str = "rmse",
    truth: str = "world",
    thickness: float | None = None,
    programs=None,
    progress: bool | None = None,
    timer: Callable[[str, Params], float] | None = None,
    say: Callable[[str], Any] = print,
) -> SweepResult:
    """Every point of the grid for every algorithm (module doc): all scored first, then timed
    in ``rounds`` interleaved rounds of ``repeat`` frames per point, scored against ``truth``
    (world | screen; ``thickness``: the screen truth's T, default r). ``timer(algo, params)
    -> ms`` replaces the measured cost of one frame (a cost model for tests)."""
    check_truth(truth, thickness)
    if repeat < 1 or rounds < 1:
        raise ValueError(f"repeat = {repeat}, rounds = {rounds}: each must be >= 1")
    if metric not in METRICS:
        raise ValueError(f"metric {metric!r}: must be one of {', '.join(METRICS)}")
    if metric == "calibrated_rmse" and not calibrate:
        raise ValueError("metric calibrated_rmse needs the calibration view (calibrate=True)")
    bad = [a for a in algos if a not in ALGOS]
    if bad or not algos:
        raise ValueError(f"algos {tuple(algos)!r}: each must be one of {', '.join(ALGOS)}")
    for name in grid:
        algo = algo_of(name)
        if algo is not None and algo not in algos:
            raise ValueError(
                f"--grid {name}: applies to {algo} only, which is not among --algo "
                f"{','.join(algos)}; add it or drop the grid"
            )
    todo, skipped = [], []
    for a in algos:
        for combo in combinations(grid, a):
            try:
                todo.append((a, combo, base.replace(**combo)))
            except ParamError as exc:
                skipped.append((a, combo, str(exc)))
    if not todo:
        raise ValueError("the grid has no valid combination: " + "; ".join(s[2] for s in skipped))
    pipe = Pipeline(ctx, scene, size, base, programs=programs)
    try:
        ref_progress = None if progress is None else bool(progress)
        T = truth_thickness(truth, base.r, thickness)
        say(
            f"truth: {truth_label(truth, T)}, {rays} rays/pixel at r = {base.r:.4g} m "
            f"({size[0]}x{size[1]})"
        )
        how = {"truth": truth, "thickness": T}
        views = [make_view(pipe, "main", camera, algos, rays, ref_progress, **how)]
        if calibrate:
            views.append(
                make_view(
                    pipe,
                    f"calibration (orbit {CALIBRATION_ORBIT_DEG:g}°)",
                    orbit(camera, CALIBRATION_ORBIT_DEG),
                    algos,
                    calibration_rays,
                    ref_progress,
                    **how,
                )
            )
        for v in views:
            for name, r in v.refs.items():
                how = "from the cache" if r.from_cache else f"traced in {r.seconds:.1f} s"
                say(f"  {v.name}: reference {name} ({r.rays} rays) {how}")
        bar = progress_bar(len(todo) * (1 + rounds), "sweep", progress, unit="step")
        probe = motion.probe_cameras(scene, camera) if metric == "flicker" else None
        points = []
        for a, combo, params in todo:
            bar.set_postfix_str(
                f"score {a} {', '.join(f'{k}={_fmt(v)}' for k, v in combo.items())}"
            )
            points.append(
                score(
                    pipe,
                    a,
                    params,
                    views[0],
                    views[1] if calibrate else None,
                    warmup=warmup,
                    settings=combo,
                )
            )
            if metric == "flicker":  # along the probe path, at the point's settings
                bar.set_postfix_str(f"flicker {a} {points[-1].label()}")
                f = motion.flicker_of(pipe, probe, a)
                points[-1].extra.update(flicker_rms=f["rms"], flicker_p99=f["p99"])
            bar.update()

        def time_one(i: int) -> list[dict[str, float]]:
            a, _, params = todo[i]
            if timer is not None:
                return [{f"{a}.ao": float(timer(a, params))} for _ in range(repeat)]
            pipe.set_params(params)
            return timed_frames(pipe, views[0].camera, a, repeat)

        def visit(k: int, i: int) -> None:
            bar.set_postfix_str(f"time, round {k + 1}/{rounds}")
            bar.update()

        for p, frames in zip(points, interleaved(len(todo), time_one, rounds, visit), strict=True):
            set_cost(p, cost_of(frames, p.algo))
        bar.close()
        from app.gl.context import is_software, renderer_name

        meta = {
            "scene": scene.name,
            "size": list(size),
            "renderer": renderer_name(ctx),
            "timing": "model (timer=)"
            if timer is not None
            else ("wall+finish" if is_software(ctx) else "gl_time_elapsed"),
            "repeat": repeat,
            "warmup": warmup,
            "rounds": rounds,
            "timing_order": "interleaved: every point scored (warm-up), then rounds of "
            "`repeat` timed frames per point, each round in the grid's order",
            "time": "sum of the medians of the algorithm's own passes (AO, filter; at "
            "ao_scale 0.5 also downsample and upsample), G-buffer excluded",
            "spread": "time_min_ms, time_max_ms, time_q1_ms, time_q3_ms: min, max, quartiles "
            "(numpy linear) of each pass over the point's rounds x repeat frames, summed over "
            "the passes; time_iqr_ms = q3 - q1; time_samples_ms: per-frame totals as timed",
            "front_rule": "costs differ only where the [q1, q3] intervals do not overlap: a "
            "point is dominated by one at least as accurate and clearly faster (q3 below its "
            "q1), or of overlapping cost and more accurate",
            "metric": metric,
            "flicker": motion.probe_description() if metric == "flicker" else None,
            "grid": {k: list(v) for k, v in grid.items()},
            "algos": list(algos),
            "camera": {
                "position": list(camera.position),
                "target": list(camera.target),
                "fov_y": camera.fov_y,
            },
            "reference": {
                v.name: {
                    name: {
                        "rays": r.rays,
                        "r": r.r,
                        "from_cache": r.from_cache,
                        "seconds": r.seconds,
                        "path": None if r.path is None else str(r.path),
                        **({"thickness": T} if truth == "screen" else {}),
                    }
                    for name, r in v.refs.items()
                }
                for v in views
            },
            # The falloff each method is scored against ("truth", as before --truth existed),
            # which truth that is (world | screen) and its T (m; the screen's only).
            "truth": {a: REGISTRY[a].truth for a in ALGOS},
            "truth_source": truth,
            "thickness": T,
            "calibration": (
                f"gain fitted on the camera orbited {CALIBRATION_ORBIT_DEG:g}° about its target "
                f"({calibration_rays} rays/pixel), applied to the main view"
                if calibrate
                else None
            ),
        }
        front = mark_fronts(points, metric)
        return SweepResult(points, front, skipped, views, meta, metric)
    finally:
        pipe.release()


# -- outputs ------------------------------------------------------------------------------------
def _finite(x):
    return None if x is None or (isinstance(x, float) and not math.isfinite(x)) else x


CSV_FIELDS = (
    "algo",
    "settings",
    "time_ms",
    "time_min_ms",
    "time_max_ms",
    "gbuffer_ms",
    "rmse",
    "ssim",
    "signed",
    "mae",
    "psnr",
    "gain",
    "calibrated_rmse",
    "calibrated_ssim",
    "calibrated_signed",
    "front",
    "algo_front",
    # Added with the interleaved timing; after the older columns, which scripts rely on.
    "time_q1_ms",
    "time_q3_ms",
    "time_iqr_ms",
    "time_frames",
    # Added with --truth: the truth every row is scored against and its T (m, screen only).
    "truth",
    "thickness",
)
# Appended with --metric flicker only (the older columns keep their places): RMS and p99 of
# A_t − A_{t−1} along the probe path.
FLICKER_FIELDS = ("flicker_rms", "flicker_p99")


def csv_rows(result: SweepResult) -> tuple[list[str], list[dict[str, Any]]]:
    dims = list(result.meta["grid"])
    pass_cols = sorted({k.split(".", 1)[-1] for p in result.points for k in p.passes})
    thickness = result.meta.get("thickness")
    fields = list(CSV_FIELDS[:2]) + dims + list(CSV_FIELDS[2:6])
    fields += [f"{c}_ms" for c in pass_cols] + list(CSV_FIELDS[6:])
    flicker = any(k in p.extra for p in result.points for k in FLICKER_FIELDS)
    fields += list(FLICKER_FIELDS) if flicker else []
    rows = []
    for p in result.points:
        row = {
            "algo": p.algo,
            "settings": p.label(),
            **{d: _fmt(p.settings[d]) if d in p.settings else "" for d in dims},
            "time_ms": f"{p.time_ms:.4g}",
            "time_min_ms": f"{p.time_min_ms:.4g}",
            "time_max_ms": f"{p.time_max_ms:.4g}",
            "gbuffer_ms": f"{p.gbuffer_ms:.4g}",
            "rmse": f"{p.shipped.rmse:.5f}",
            "ssim": f"{p.shipped.ssim:.5f}",
            "signed": f"{p.shipped.signed:+.5f}",
            "mae": f"{p.shipped.mae:.5f}",
            "psnr": f"{p.shipped.psnr:.3f}",
            "gain": "" if p.gain is None else f"{p.gain:.4f}",
            "calibrated_rmse": "" if p.calibrated is None else f"{p.calibrated.rmse:.5f}",
            "calibrated_ssim": "" if p.calibrated is None else f"{p.calibrated.ssim:.5f}",
            "calibrated_signed": "" if p.calibrated is None else f"{p.calibrated.signed:+.5f}",
            "front": int(p.front),
            "algo_front": int(p.algo_front),
            "time_q1_ms": f"{p.time_q1_ms:.4g}",
            "time_q3_ms": f"{p.time_q3_ms:.4g}",
            "time_iqr_ms": f"{p.time_q3_ms - p.time_q1_ms:.4g}",
            "time_frames": len(p.time_samples_ms),
            "truth": result.meta.get("truth_source", "world"),
            "thickness": "" if thickness is None else f"{thickness:.4g}",
            **{
                k: "" if p.extra.get(k) is None else f"{p.extra[k]:.5f}"
                for k in (FLICKER_FIELDS if flicker else ())
            },
        }
        for c in pass_cols:
            key = next((k for k in p.passes if k.split(".", 1)[-1] == c), None)
            row[f"{c}_ms"] = "" if key is None else f"{p.passes[key]:.4g}"
        rows.append(row)
    return fields, rows


def write_outputs(result: SweepResult, out_dir: Path, title: str | None = None) -> dict[str, Path]:
    """points.csv, points.json and pareto.png in ``out_dir``; returns their paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {
        "csv": out_dir / "points.csv",
        "json": out_dir / "points.json",
        "png": out_dir / "pareto.png",
    }
    fields, rows = csv_rows(result)

    def write_csv(tmp: str) -> None:
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            w = csv.DictWriter(fh, fieldnames=fields)
            w.writeheader()
            w.writerows(rows)

    atomic_write(paths["csv"], write_csv)  # a full disk leaves the previous file intact
    doc = {
        **result.meta,
        "points": [_json_safe(p.as_dict()) for p in result.points],
        "front": result.front,
        "skipped": [{"algo": a, "settings": s, "why": why} for a, s, why in result.skipped],
    }
    atomic_write_text(paths["json"], json.dumps(_json_safe(doc), indent=1, allow_nan=False) + "\n")
    m = result.meta
    against = truth_label(m.get("truth_source", "world"), m.get("thickness"))
    plot_pareto(
        result.points,
        paths["png"],
        metric=result.metric,
        # The truth before the renderer, whose long name a narrow title cuts off.
        title=title
        or f"{m['scene']} · {m['size'][0]}×{m['size'][1]} · vs the {against} · {m['renderer']}",
    )
    return paths


def _json_safe(x):
    if isinstance(x, dict):
        return {str(k): _json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_json_safe(v) for v in x]
    if isinstance(x, float):
        return _finite(x)
    if isinstance(x, np.generic):
        return _json_safe(x.item())
    return x


def points_from_json(doc: Mapping[str, Any]) -> list[Point]:
    """The points of a ``points.json`` (:func:`write_outputs`), to re-plot or re-rank them
    without measuring again; fronts are not marked (call :func:`mark_fronts`)."""

    def m(d):
        if d is None:
            return None
        v = {
            k: (math.nan if d.get(k) is None else d[k])
            for k in metrics.Metrics.__dataclass_fields__
        }
        v["pixels"] = int(d.get("pixels") or 0)
        v["gain"] = d.get("gain")
        return metrics.Metrics(**v)

    def num(p, k):
        return math.nan if p.get(k) is None else p[k]

    return [
        Point(
            p["algo"],
            dict(p["settings"]),
            p["time_ms"],
            p["time_min_ms"],
            p["time_max_ms"],
            num(p, "gbuffer_ms"),
            dict(p.get("passes_ms") or {}),
            m(p["shipped"]),
            m(p.get("calibrated")),
            p.get("gain"),
            time_q1_ms=num(p, "time_q1_ms"),  # absent from files before the spreads
            time_q3_ms=num(p, "time_q3_ms"),
            time_samples_ms=list(p.get("time_samples_ms") or []),
            extra={k: p[k] for k in FLICKER_FIELDS if p.get(k) is not None},
        )
        for p in doc["points"]
    ]


def front_table(points: Sequence[Point], metric: str = "rmse", which: str = "front") -> str:
    """The points with ``which`` (front | algo_front) set, as a terminal table by time, with
    each cost's interquartile range and min–max (the spread the front compares: module doc)."""
    rows = sorted((p for p in points if getattr(p, which)), key=lambda p: p.time_ms)
    head = (
        f"{'algo':8s} {'time ms':>9s} {'IQR (q1-q3)':>13s} {'min-max':>13s} {'RMSE':>7s} "
        f"{'cal.RMSE':>8s} {'SSIM':>6s} {'signed':>7s}"
        + (f" {'flicker':>7s}" if metric == "flicker" else "")
        + "  settings"
    )
    lines = [head, "-" * max(len(head), 72)]
    for p in rows:
        cal = "" if p.calibrated is None else f"{p.calibrated.rmse:.4f}"
        q1, q3 = p.cost_interval()
        lines.append(
            f"{p.algo:8s} {p.time_ms:9.2f} {q1:6.1f}-{q3:<6.1f} "
            f"{p.time_min_ms:6.1f}-{p.time_max_ms:<6.1f} "
            f"{p.shipped.rmse:7.4f} {cal:>8s} {p.shipped.ssim:6.3f} {p.shipped.signed:+7.4f}"
            + (f" {p.error('flicker'):7.4f}" if metric == "flicker" else "")
            + f"  {p.label()}"
        )
    return "\n".join(lines)
