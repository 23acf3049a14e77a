"""The cheapest settings a scene requires: a narrowing search over the cost parameters.

``tune`` answers one of two questions for one algorithm, over several views of a scene:

- ``target_error = E``: the cheapest settings whose error is at most E;
- ``budget_ms = X``: the most accurate settings whose AO cost is at most X ms.

**Cost and error.** The cost of a setting is measured as in :mod:`app.analysis.sweep`: the sum
of the medians of the algorithm's own passes (AO, filter; at ``ao_scale = 0.5`` also the
half-resolution copy and the upsample), G-buffer excluded, on the first view, with its spread
(min, max, quartiles q1 and q3, per pass and summed). Each search step scores its new
neighbours (the ``warmup`` frames), then times them together with the current best in
``rounds`` interleaved rounds (app.analysis.ROUNDS, 9) of ``repeat`` frames (1), each round
timing every one of them once, so that slow drift of the machine lands on all of them alike.
The error is the RMSE of the filtered AO against the truth of the method's own falloff (its
registry entry's ``truth``), pooled over every scene pixel of every view:
sqrt(Σ (A − T)² / Σ N). The truth is traced once per view at the base r and cached on disk:
by default (``truth="world"``) the world-space reference, with ``truth="screen"`` the
depth-buffer truth of thickness T (default r; :mod:`app.analysis.screen_truth`), which leaves
out what the screen cannot know (app/analysis/sweep.py).

**Costs compared by their spreads.** As on the sweep's front, two costs differ only where
their interquartile ranges [q1, q3] do not overlap; among settings of overlapping cost the
more accurate one counts as the cheaper (:func:`cheapest`: the lowest-median point of the
front of the candidates, :func:`app.analysis.sweep.pareto_front`). Whether a setting is
within a budget is its median against the budget.

**The space** (:data:`SPACE`, or ``space=`` / ``--space NAME=v1,v2``): the parameters that
cost time, each on a lattice of values: Alchemy's s, B (max_bands), the filter radius R and
the AO resolution scale; VO's sample count; HBAO's directions and steps. Everything else stays
at the base values (the scene's r, σ, ε, or a ``--platform`` profile from ``presets/``, which
also gives the starting point).

**The search** (:func:`narrowing_search`), in the manner of XeGTAO's auto-tune (a grid around
the current best that narrows): from the start, evaluate the neighbours at ±step lattice
positions in each dimension and in each pair of dimensions moved in opposite directions (so
the search can trade samples for filter width along the budget's edge); move to the best;
when none is better, halve the steps; stop at step 1 with no better neighbour, or after
``max_evals`` settings; never move back to a setting already stood on (better, with costs
compared by spreads, is not transitive). Better (:func:`choose`) means, for a budget: within
the budget first, then the lower error (over the budget: the :func:`cheapest`); for a
target: meeting the target first, then the :func:`cheapest` (missing it: the lower error).
When both searches are done, the finalists (:func:`finalists`: for a budget, the settings
whose q1 is within it; for a target, those meeting it) are timed again together in
interleaved rounds, and the answers are chosen from those timings.

**Steady as well** (``max_flicker = X``, ``--max-flicker X``): every setting is also rendered
along a short orbit from the first view and its flicker measured (the RMS of A_t − A_{t−1} at
co-visible points, :func:`app.analysis.motion.flicker_of`, as ``sweep --metric flicker``);
only settings of flicker ≤ X meet either question, and when none does, the one nearest to
meeting both (:func:`shortfall`) is the answer. The fitted tone moves the flicker with it, so
the fitted answer's flicker is measured again at its tone.

**Tone: with and without a fit.** σ and k (Alchemy), or the contrast c (VO, HBAO), do not
change the cost; they set the global tone, which the truth may want darker or lighter. Every
setting is scored twice: *shipped* (tone as given) and *fitted*: after the least-squares gain γ
pooled over the views (metrics.fit_gain); for every method 1 − A is proportional to σ or c
before clamping, so γ·σ (γ·c) is that fit. The two searches share the measurements. The fitted
winner is then verified by rendering it with σ ← γ·σ (c ← γ·c); for Alchemy a narrowing
search over k follows (steps of ×2 while they help, then ×√2, then ×⁴√2; σ refitted at each
k), each step kept only where it lowers the verified error by at least :data:`K_GAIN` (1 %).
Both answers are reported.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from app.algorithms import ALGOS, PRIMARY, REGISTRY, owner_of
from app.algorithms import get as get_algorithm
from app.analysis import metrics, motion
from app.analysis.sweep import (
    ROUNDS,
    View,
    check_truth,
    cost_of,
    interleaved,
    make_view,
    orbit,
    pareto_front,
    timed_frames,
    truth_label,
    truth_thickness,
)
from app.camera import Camera
from app.params import ALIASES, BY_NAME, ParamError, Params
from app.pipeline import Pipeline

# The lattice of each cost parameter, per algorithm (app/algorithms.py: Algorithm.tune_space).
SPACE: dict[str, dict[str, tuple]] = {a: REGISTRY[a].tune_space for a in ALGOS}
ORBIT_STEP_DEG = 25.0
# The k search moves only for a relative drop of the verified error of at least this much: as
# k grows with σ refitted, (1 − σX)^k tends to exp(−kσX), and the last percent is not worth a
# k of 90 and a σ of 0.001 in an artist's preset.
K_GAIN = 0.01


# -- views ------------------------------------------------------------------------------------
def tune_cameras(scene, camera: Camera, n: int, use_file_cameras: bool = True) -> list[Camera]:
    """``n`` views: the file's first n cameras when it has that many (and ``camera`` is its
    camera 0 or unspecified), else ``camera`` and its orbits about the vertical through its
    target by ±25°, ±50°, …"""
    if n < 1:
        raise ValueError(f"views = {n}: must be >= 1")
    if use_file_cameras and len(scene.cameras) >= n and n > 1:
        return list(scene.cameras[:n])
    out = [camera]
    k = 1
    while len(out) < n:
        for sign in (1, -1):
            if len(out) < n:
                out.append(orbit(camera, sign * k * ORBIT_STEP_DEG))
        k += 1
    return out


# -- one evaluation ---------------------------------------------------------------------------
@dataclass
class Evaluation:
    """One setting of the cost parameters: its cost with its spread, its error shipped and
    fitted."""

    settings: dict[str, Any]
    params: Params | None  # None: the table refused the combination (``invalid`` says why)
    time_ms: float = math.nan
    error: float = math.nan  # pooled RMSE, tone as shipped
    fitted_error: float = math.nan  # pooled RMSE after the pooled gain
    gain: float = math.nan
    invalid: str = ""
    per_view: list[float] = field(default_factory=list)
    # The spread of the cost (app.analysis.sweep: per pass over the timed frames, summed).
    time_min_ms: float = math.nan
    time_max_ms: float = math.nan
    time_q1_ms: float = math.nan
    time_q3_ms: float = math.nan
    time_samples_ms: list[float] = field(default_factory=list)  # per-frame totals, as timed
    timings: int = 0  # how many times it was timed (the incumbent is timed again per step)
    flicker: float = math.nan  # flicker RMS along the probe path (only with max_flicker)

    def cost_interval(self) -> tuple[float, float]:
        """[q1, q3] of the cost, compared as the sweep's front does; [t, t] without them."""
        if math.isfinite(self.time_q1_ms) and math.isfinite(self.time_q3_ms):
            return self.time_q1_ms, self.time_q3_ms
        return self.time_ms, self.time_ms

    def set_cost(self, cost) -> None:
        """Write a measured :class:`app.analysis.sweep.Cost`."""
        self.time_ms, self.time_min_ms, self.time_max_ms = cost.median, cost.min, cost.max
        self.time_q1_ms, self.time_q3_ms = cost.q1, cost.q3
        self.time_samples_ms = list(cost.samples)
        self.timings += 1

    def as_dict(self) -> dict[str, Any]:
        def f(x):
            return None if isinstance(x, float) and not math.isfinite(x) else x

        return {
            "settings": dict(self.settings),
            "time_ms": f(self.time_ms),
            "time_min_ms": f(self.time_min_ms),
            "time_max_ms": f(self.time_max_ms),
            "time_q1_ms": f(self.time_q1_ms),
            "time_q3_ms": f(self.time_q3_ms),
            "time_iqr_ms": f(self.time_q3_ms - self.time_q1_ms),
            "time_samples_ms": [f(x) for x in self.time_samples_ms],
            "timings": self.timings,
            "error": f(self.error),
            "fitted_error": f(self.fitted_error),
            "gain": f(self.gain),
            "per_view_error": [f(x) for x in self.per_view],
            "flicker": f(self.flicker),
            **({"invalid": self.invalid} if self.invalid else {}),
        }


def pooled_rmse(estimates, truths, masks, gain: float | None = None) -> tuple[float, list]:
    """sqrt(Σ (A − T)² / Σ N) over every view's mask, and each view's own RMSE."""
    sse = n = 0.0
    each = []
    for e, t, m in zip(estimates, truths, masks, strict=True):
        a = e if gain is None else metrics.apply_gain(e, gain)
        d = a[m].astype(np.float64) - t[m]
        sse += float(d @ d)
        n += d.size
        each.append(math.sqrt(float(d @ d) / d.size))
    return math.sqrt(sse / n), each


class Evaluator:
    """Measures settings of one algorithm on several views; remembers every answer.

    :meth:`evaluate_many` scores new settings, then times them (and any ``retime``) together
    in ``rounds`` interleaved rounds of ``repeat`` frames on view 0 (module doc); calling the
    evaluator with one setting is a batch of one. ``timer(params) -> ms`` replaces the
    measured cost of one frame (a cost model for tests); by default the cost is timed.
    ``truth``: world | screen, the truth each view is scored against (``thickness``: the
    screen truth's T, default r)."""

    def __init__(
        self,
        ctx,
        scene,
        size,
        base: Params,
        algo: str,
        cameras: Sequence[Camera],
        *,
        rays: int = 64,
        repeat: int = 1,
        warmup: int = 1,
        rounds: int = ROUNDS,
        truth: str = "world",
        thickness: float | None = None,
        programs=None,
        timer: Callable[[Params], float] | None = None,
        progress: bool | None = None,
        on_eval: Callable[[Evaluation], Any] | None = None,
        max_flicker: float | None = None,
    ):
        get_algorithm(algo)  # a ValueError naming the valid ones
        check_truth(truth, thickness)
        self.truth = truth
        self.thickness = truth_thickness(truth, base.r, thickness)
        if repeat < 1 or rounds < 1:
            raise ValueError(f"repeat = {repeat}, rounds = {rounds}: each must be >= 1")
        self.algo, self.base, self.size = algo, base, tuple(size)
        self.repeat, self.warmup, self.rounds, self.timer = repeat, warmup, rounds, timer
        self.on_eval = on_eval
        self.cameras = list(cameras)
        self.pipes = [Pipeline(ctx, scene, size, base, programs=programs) for _ in self.cameras]
        self.views: list[View] = []
        try:
            for i, (pipe, cam) in enumerate(zip(self.pipes, self.cameras, strict=True)):
                self.views.append(
                    make_view(
                        pipe,
                        f"view {i}",
                        cam,
                        (algo,),
                        rays,
                        progress,
                        truth=truth,
                        thickness=self.thickness,
                    )
                )
        except BaseException:
            self.release()
            raise
        self.cache: dict[tuple, Evaluation] = {}
        self.renders = 0
        # With a flicker limit every setting is also rendered along the probe path from view 0
        # (app/analysis/motion.py flicker_of).
        self.max_flicker = max_flicker
        self.probe = None if max_flicker is None else motion.probe_cameras(scene, self.cameras[0])

    def flicker(self, params: Params) -> float:
        """Flicker RMS of ``params`` along the probe path (NaN without a flicker limit)."""
        if self.probe is None:
            return math.nan
        self.pipes[0].set_params(params)
        self.renders += len(self.probe) + 1
        return float(motion.flicker_of(self.pipes[0], self.probe, self.algo)["rms"])

    @property
    def truth_key(self) -> str:
        return REGISTRY[self.algo].truth

    def release(self) -> None:
        for p in self.pipes:
            p.release()
        self.pipes = []

    def _render_all(self, params: Params, warm_first: bool = False) -> list[np.ndarray]:
        """Filtered AO of every view at ``params``; ``warm_first``: view 0 rendered
        ``warmup`` times (at least once), its warm-up before it is timed."""
        ests = []
        for i, (pipe, view) in enumerate(zip(self.pipes, self.views, strict=True)):
            pipe.set_params(params)
            if i == 0 and warm_first:
                for _ in range(max(1, self.warmup)):
                    pipe.render(view.camera, algos=(self.algo,))
                    self.renders += 1
            else:
                # The G-buffer of this view is still in place: only AO and filter run.
                pipe.render(view.camera, algos=(self.algo,), reuse_gbuffer=True)
                self.renders += 1
            ests.append(pipe.read_ao("filtered", algo=self.algo))
        return ests

    def _frames(self, params: Params) -> list[dict[str, float]]:
        """``repeat`` timed frames of ``params`` on view 0 (or of the cost model)."""
        if self.timer is not None:
            return [{f"{self.algo}.ao": float(self.timer(params))} for _ in range(self.repeat)]
        pipe = self.pipes[0]
        pipe.set_params(params)
        self.renders += self.repeat
        return timed_frames(pipe, self.views[0].camera, self.algo, self.repeat)

    def time_together(self, evaluations: Sequence[Evaluation]) -> None:
        """Time these evaluations round-robin (app.analysis.sweep.interleaved) and replace
        their costs, so that they are compared under the same drift of the machine."""
        evs = list({id(e): e for e in evaluations if e.params is not None}.values())
        if not evs:
            return
        frames = interleaved(len(evs), lambda i: self._frames(evs[i].params), self.rounds)
        for ev, fr in zip(evs, frames, strict=True):
            ev.set_cost(cost_of(fr, self.algo))

    def scores(self, params: Params) -> tuple[float, float, list[float]]:
        """(pooled RMSE, pooled gain, per-view RMSE) of ``params``, not timed."""
        ests = self._render_all(params)
        truths = [v.truth[self.truth_key] for v in self.views]
        masks = [v.mask for v in self.views]
        err, each = pooled_rmse(ests, truths, masks)
        try:
            gain = metrics.fit_gain(ests, truths, masks)
        except ValueError:
            gain = math.nan
        return err, gain, each

    def _score(self, settings: Mapping[str, Any]) -> Evaluation:
        try:
            params = self.base.replace(**settings)
        except ParamError as exc:
            return Evaluation(dict(settings), None, invalid=str(exc))
        ests = self._render_all(params, warm_first=True)
        truths = [v.truth[self.truth_key] for v in self.views]
        masks = [v.mask for v in self.views]
        err, each = pooled_rmse(ests, truths, masks)
        try:
            gain = metrics.fit_gain(ests, truths, masks)
            fitted, _ = pooled_rmse(ests, truths, masks, gain)
        except ValueError:  # no obscurance to scale
            gain, fitted = math.nan, err
        ev = Evaluation(dict(settings), params, math.nan, err, fitted, gain, per_view=each)
        ev.flicker = self.flicker(params)
        return ev

    @staticmethod
    def key_of(settings: Mapping[str, Any]) -> tuple:
        return tuple(sorted(settings.items()))

    def evaluate_many(
        self, batch: Sequence[Mapping[str, Any]], retime: Sequence[Evaluation] = ()
    ) -> list[Evaluation]:
        """The evaluations of ``batch``: the settings not yet measured are scored (their
        warm-up), then timed together with ``retime`` in interleaved rounds."""
        out, new = [], []
        for settings in batch:
            key = self.key_of(settings)
            if key not in self.cache:
                self.cache[key] = self._score(settings)
                new.append(self.cache[key])
            out.append(self.cache[key])
        if new:
            self.time_together([*new, *retime])
            for ev in new:
                if self.on_eval is not None and ev.params is not None:
                    self.on_eval(ev)
        return out

    def __call__(self, settings: Mapping[str, Any]) -> Evaluation:
        return self.evaluate_many([settings])[0]


# -- the search -------------------------------------------------------------------------------
def steady(ev: Evaluation, max_flicker: float | None) -> bool:
    """Within the flicker limit (always, without one)."""
    return max_flicker is None or ev.flicker <= max_flicker


def shortfall(ev: Evaluation, mode: str, limit: float, fitted: bool, max_flicker) -> float:
    """How far a setting is from meeting the question, as a ratio ≥ 1 where it misses: the
    largest of cost/budget (or error/target) and flicker/limit."""
    err = ev.fitted_error if fitted else ev.error
    worst = (ev.time_ms if mode == "budget" else err) / limit
    if max_flicker is not None:
        worst = max(worst, ev.flicker / max_flicker if max_flicker > 0 else math.inf)
    return worst


def objective(
    mode: str, limit: float, fitted: bool, max_flicker: float | None = None
) -> Callable[[Evaluation], tuple]:
    """A sort key (smaller is better) of an Evaluation for ``mode`` = budget | target, on the
    medians alone; recorded in the search trace. The choices are made by :func:`choose`,
    which compares costs by their spreads. With ``max_flicker`` a setting that flickers more
    meets neither question; among those, the nearest to meeting them (:func:`shortfall`)."""

    def err(ev):
        return ev.fitted_error if fitted else ev.error

    def key(ev: Evaluation) -> tuple:
        if ev.params is None or not math.isfinite(ev.time_ms) or not math.isfinite(err(ev)):
            return (2, math.inf, math.inf)
        if max_flicker is not None:
            if not math.isfinite(ev.flicker):
                return (2, math.inf, math.inf)
            if not steady(ev, max_flicker):
                return (1, shortfall(ev, mode, limit, fitted, max_flicker), ev.time_ms)
        if mode == "budget":
            if ev.time_ms <= limit:
                return (0, err(ev), ev.time_ms)
            return (1, ev.time_ms, err(ev))
        if err(ev) <= limit:
            return (0, ev.time_ms, err(ev))
        return (1, err(ev), ev.time_ms)

    if mode not in ("budget", "target"):
        raise ValueError(f"mode {mode!r}: must be budget or target")
    return key


def meets(
    ev: Evaluation, mode: str, limit: float, fitted: bool, max_flicker: float | None = None
) -> bool:
    return objective(mode, limit, fitted, max_flicker)(ev)[0] == 0


def cheapest(evs: Sequence[Evaluation], fitted: bool) -> Evaluation:
    """The cheapest of ``evs`` with costs compared by their spreads: the point of lowest
    median cost on their front (:func:`app.analysis.sweep.pareto_front`: a setting is beaten
    by one at least as accurate and clearly cheaper, or of overlapping cost and more
    accurate), so among settings of overlapping cost the more accurate is taken."""

    def err(ev):
        return ev.fitted_error if fitted else ev.error

    front = pareto_front([(e.time_ms, err(e)) for e in evs], [e.cost_interval() for e in evs])
    return evs[front[0]]


def choose(
    evs: Sequence[Evaluation],
    mode: str,
    limit: float,
    fitted: bool,
    max_flicker: float | None = None,
) -> Evaluation | None:
    """The best of ``evs`` for the question (module doc), or None when none is usable. A
    budget: within it (median cost ≤ budget) the most accurate; over it, the
    :func:`cheapest`. A target: meeting it, the :func:`cheapest`; missing it, the most
    accurate. With ``max_flicker`` only the settings within it meet either; when none does,
    the one nearest to meeting both (:func:`shortfall`)."""
    key = objective(mode, limit, fitted, max_flicker)

    def err(ev):
        return ev.fitted_error if fitted else ev.error

    usable = [e for e in evs if key(e)[0] < 2]
    if not usable:
        return None
    ok = [e for e in usable if key(e)[0] == 0]
    if not ok and max_flicker is not None:
        return min(
            usable, key=lambda e: (shortfall(e, mode, limit, fitted, max_flicker), e.time_ms)
        )
    if mode == "budget":
        return min(ok, key=lambda e: (err(e), e.time_ms)) if ok else cheapest(usable, fitted)
    return cheapest(ok, fitted) if ok else min(usable, key=lambda e: (err(e), e.time_ms))


def finalists(
    evs: Sequence[Evaluation], mode: str, limit: float, max_flicker: float | None = None
) -> list[Evaluation]:
    """The settings whose costs decide the answer, for either tone: a budget, those whose
    cost may be within it (q1 ≤ budget; none: every usable one, the cheapest is chosen); a
    target, those meeting it as shipped or with the gain estimate; with ``max_flicker``,
    only those within it as well."""
    usable = [e for e in evs if e.params is not None and math.isfinite(e.time_ms)]
    usable = [e for e in usable if steady(e, max_flicker)]
    if mode == "budget":
        return [e for e in usable if e.cost_interval()[0] <= limit] or usable
    return [e for e in usable if min(e.error, e.fitted_error) <= limit]


def ranked(
    evs: Sequence[Evaluation],
    mode: str,
    limit: float,
    fitted: bool,
    max_flicker: float | None = None,
) -> list[Evaluation]:
    """The usable ``evs`` best first: :func:`choose`, then :func:`choose` of the rest, …"""
    rest, out = list(evs), []
    while (best := choose(rest, mode, limit, fitted, max_flicker)) is not None:
        out.append(best)
        rest = [e for e in rest if e is not best]
    return out


def snap(values: Sequence, v) -> int:
    """The lattice index nearest to ``v``."""
    try:
        return list(values).index(v)
    except ValueError:
        return int(np.argmin([abs(float(x) - float(v)) for x in values]))


@dataclass
class SearchTrace:
    best: Evaluation
    steps: list[dict[str, Any]]  # one per move or narrowing: settings, key, step sizes
    evaluated: int


def narrowing_search(
    evaluate: Callable[[Mapping[str, Any]], Evaluation],
    lattice: Mapping[str, Sequence],
    start: Mapping[str, Any],
    key: Callable[[Evaluation], tuple],
    max_evals: int = 60,
    *,
    pick: Callable[[Sequence[Evaluation]], Evaluation | None] | None = None,
    evaluate_many: Callable[..., list[Evaluation]] | None = None,
) -> SearchTrace:
    """Pattern search on the lattice (module doc); ``evaluate`` is cached by the caller.

    ``pick(evaluations)``: the best of the incumbent and its neighbours (default: the
    smallest ``key``); the search moves when it is not the incumbent, never back to a
    setting it has already moved away from (with costs compared by their spreads, "better"
    is not transitive). ``evaluate_many(batch, retime=[incumbent])``: evaluates one step's
    neighbours together and times the incumbent again with them (Evaluator.evaluate_many)."""
    dims = [d for d in lattice if len(lattice[d]) > 0]
    if not dims:
        raise ValueError("tune: the search space is empty")
    if pick is None:

        def pick(evs):
            return min(evs, key=key)

    idx = {d: snap(lattice[d], start.get(d, lattice[d][0])) for d in dims}
    steps = {d: max(1, (len(lattice[d]) - 1) // 2) for d in dims}
    seen: set[tuple] = set()
    visited: set[tuple] = set()  # settings the search has stood on

    def at(ix):
        return {d: lattice[d][ix[d]] for d in dims}

    def pos(ix):
        return tuple(ix[d] for d in dims)

    seen.add(pos(idx))
    best = evaluate(at(idx))
    visited.add(pos(idx))
    trace = [{"settings": at(idx), "key": list(key(best)), "steps": dict(steps)}]
    while len(seen) < max_evals:
        moves = []
        for d in dims:
            for sgn in (1, -1):
                moves.append({d: sgn * steps[d]})
        for i, d1 in enumerate(dims):
            for d2 in dims[i + 1 :]:
                for sgn in (1, -1):
                    moves.append({d1: sgn * steps[d1], d2: -sgn * steps[d2]})
        candidates = []
        for mv in moves:
            ix = dict(idx)
            for d, delta in mv.items():
                ix[d] = min(max(ix[d] + delta, 0), len(lattice[d]) - 1)
            if ix != idx and ix not in candidates and pos(ix) not in visited:
                candidates.append(ix)
        batch = []
        for ix in candidates:
            if pos(ix) not in seen:
                if len(seen) >= max_evals:
                    continue
                seen.add(pos(ix))
            batch.append(ix)
        if evaluate_many is not None:
            evs = evaluate_many([at(ix) for ix in batch], retime=[best])
        else:
            evs = [evaluate(at(ix)) for ix in batch]
        chosen = pick([best, *evs])
        if chosen is not None and chosen is not best:
            idx, best = batch[next(k for k, e in enumerate(evs) if e is chosen)], chosen
            visited.add(pos(idx))
            trace.append({"settings": at(idx), "key": list(key(best)), "steps": dict(steps)})
            continue
        if all(s == 1 for s in steps.values()):
            break
        steps = {d: max(1, s // 2) for d, s in steps.items()}
        trace.append({"settings": at(idx), "key": list(key(best)), "steps": dict(steps)})
    return SearchTrace(best, trace, len(seen))


# -- the tone fit -----------------------------------------------------------------------------
@dataclass
class Tone:
    values: dict[str, float]  # σ and k, or the contrast
    error: float  # verified pooled RMSE (rendered with these values)
    per_view: list[float]
    renders: int


def fit_tone(evaluator: Evaluator, ev: Evaluation, refine_k: bool = True) -> Tone:
    """Render ``ev`` with its gain folded into σ (or c), verify; then narrow the method's further
    tone parameters (Alchemy's k) by factors."""
    algo = evaluator.algo
    name = REGISTRY[algo].gain
    hi = BY_NAME[name].hi
    start_renders = evaluator.renders
    p0 = ev.params

    def with_tone(params: Params, **values) -> Params | None:
        try:
            return params.replace(**values)
        except ParamError:
            return None

    def fit_at(params: Params) -> tuple[Params, float, list[float]]:
        """σ (c) ← γ·σ at these params, then the verified error."""
        _, gain, _ = evaluator.scores(params)
        if math.isfinite(gain) and gain > 0:
            fitted = with_tone(params, **{name: min(hi, params[name] * gain)})
            if fitted is not None:
                params = fitted
        err, _, each = evaluator.scores(params)
        return params, err, each

    if math.isfinite(ev.gain) and ev.gain > 0:
        first = with_tone(p0, **{name: min(hi, p0[name] * ev.gain)}) or p0
    else:
        first = p0
    err, _, each = evaluator.scores(first)
    best = (first, err, each)
    if err > ev.error:  # the fit made it worse (clamping): keep the shipped tone
        best = (p0, ev.error, ev.per_view)
    for extra in REGISTRY[algo].tone[1:] if refine_k else ():  # Alchemy's k
        x_lo, x_hi = BY_NAME[extra].lo, BY_NAME[extra].hi
        for factor in (2.0, math.sqrt(2.0), 2.0**0.25):
            for _ in range(8):  # move by this factor while it helps, then narrow
                improved = None
                for x in (best[0][extra] / factor, best[0][extra] * factor):
                    if not x_lo <= x <= x_hi:
                        continue
                    trial = with_tone(best[0], **{extra: x})
                    if trial is None:
                        continue
                    got = fit_at(trial)
                    # Only what is needed: it moves for a gain of at least K_GAIN of the error.
                    if got[1] < (improved or best)[1] * (1.0 - K_GAIN):
                        improved = got
                if improved is None:
                    break
                best = improved
    params = best[0]
    values = {n: params[n] for n in REGISTRY[algo].tone}
    return Tone(values, best[1], best[2], evaluator.renders - start_renders)


# -- the whole question -----------------------------------------------------------------------
@dataclass
class Answer:
    """One answer: the chosen settings, its cost and error, and whether it meets the limit."""

    fitted: bool
    evaluation: Evaluation
    params: Params
    time_ms: float
    error: float  # verified: rendered with ``params``
    met: bool
    tone: Tone | None = None
    trace: SearchTrace | None = None
    flicker: float = math.nan  # verified along the probe path (with a flicker limit)

    def as_dict(self) -> dict[str, Any]:
        return {
            "fitted": self.fitted,
            "flicker": self.flicker if math.isfinite(self.flicker) else None,
            "settings": dict(self.evaluation.settings),
            "time_ms": self.time_ms,
            **{
                k: v
                for k, v in self.evaluation.as_dict().items()
                if k.startswith("time_") and k != "time_ms"
            },
            "error": self.error,
            "met": self.met,
            "shipped_error": self.evaluation.error,
            "gain_estimate_error": self.evaluation.fitted_error,
            "gain": None if not math.isfinite(self.evaluation.gain) else self.evaluation.gain,
            "tone": None if self.tone is None else dict(self.tone.values),
            "per_view_error": (
                self.tone.per_view if self.tone is not None else self.evaluation.per_view
            ),
            "search_steps": None if self.trace is None else len(self.trace.steps),
        }


@dataclass
class TuneResult:
    algo: str
    mode: str
    limit: float
    shipped: Answer
    fitted: Answer
    evaluations: list[Evaluation]
    views: list[View]
    lattice: dict[str, tuple]
    start: dict[str, Any]
    meta: dict[str, Any] = field(default_factory=dict)


def lattice_for(algo: str, space: Mapping[str, Sequence] | None, base: Params) -> dict:
    """The search space: ``space`` (names of this algorithm's or common cost parameters),
    else :data:`SPACE`; each value checked by the table."""
    if not space:
        return {d: tuple(v) for d, v in SPACE[algo].items()}
    out = {}
    for name, values in space.items():
        owner = owner_of(ALIASES.get(name, name))
        if owner not in (None, algo):
            raise ValueError(f"--space {name}: a {owner} parameter; tune runs {algo}")
        out[name] = tuple(sorted(dict.fromkeys(values), key=lambda v: float(v)))
    return out


def tune(
    ctx,
    scene,
    camera: Camera,
    size,
    base: Params,
    *,
    algo: str = PRIMARY.name,
    budget_ms: float | None = None,
    target_error: float | None = None,
    views: int = 3,
    space: Mapping[str, Sequence] | None = None,
    rays: int = 64,
    repeat: int = 1,
    warmup: int = 1,
    rounds: int = ROUNDS,
    max_evals: int = 60,
    refine_k: bool = True,
    truth: str = "world",
    thickness: float | None = None,
    programs=None,
    timer: Callable[[Params], float] | None = None,
    progress: bool | None = None,
    say: Callable[[str], Any] = print,
    max_flicker: float | None = None,
) -> TuneResult:
    """Search (module doc); exactly one of ``budget_ms`` and ``target_error``; every view
    scored against ``truth`` (world | screen; ``thickness``: the screen truth's T).
    ``max_flicker``: also require a flicker RMS along the probe path (app/analysis/motion.py
    flicker_of, from view 0) of at most this much."""
    check_truth(truth, thickness)
    if max_flicker is not None and not (math.isfinite(max_flicker) and max_flicker > 0):
        raise ValueError(f"tune: max_flicker = {max_flicker!r}: must be a positive number")
    if (budget_ms is None) == (target_error is None):
        raise ValueError("tune: give exactly one of budget_ms and target_error")
    mode, limit = ("budget", budget_ms) if budget_ms is not None else ("target", target_error)
    if not (limit > 0 and math.isfinite(limit)):
        raise ValueError(f"tune: the {mode} must be a positive number, not {limit!r}")
    lattice = lattice_for(algo, space, base)
    start = {d: base[d] if d in base else lattice[d][0] for d in lattice}
    cams = tune_cameras(scene, camera, views)
    T = truth_thickness(truth, base.r, thickness)
    say(
        f"tune {algo}: {len(cams)} views, {truth_label(truth, T)} at {rays} rays/pixel, "
        f"r = {base.r:.4g} m"
    )
    count = [0]

    def tick(ev: Evaluation) -> None:
        count[0] += 1
        text = ", ".join(
            f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in ev.settings.items()
        )
        q1, q3 = ev.cost_interval()
        flick = f"  flicker {ev.flicker:.4f}" if max_flicker is not None else ""
        say(
            f"  [{count[0]:3d}] {text:44s} {ev.time_ms:8.2f} ms (IQR {q1:.2f}-{q3:.2f})  "
            f"RMSE {ev.error:.4f}  fitted {ev.fitted_error:.4f}{flick}"
        )

    evaluator = Evaluator(
        ctx,
        scene,
        size,
        base,
        algo,
        cams,
        rays=rays,
        repeat=repeat,
        warmup=warmup,
        rounds=rounds,
        truth=truth,
        thickness=T,
        programs=programs,
        timer=timer,
        progress=progress,
        on_eval=tick,
        max_flicker=max_flicker,
    )
    try:
        traces = {}
        for fitted in (False, True):
            say(f"search {'with' if fitted else 'without'} the tone fit ({mode} {limit:g})")
            traces[fitted] = narrowing_search(
                evaluator,
                lattice,
                start,
                objective(mode, limit, fitted, max_flicker),
                max_evals,
                pick=lambda evs, f=fitted: choose(evs, mode, limit, f, max_flicker),
                evaluate_many=evaluator.evaluate_many,
            )
        # The choice is made among settings timed together: the finalists of both searches
        # (both share the cache) are timed again in interleaved rounds, so that the drift of
        # the machine during the search does not decide between them.
        pool = list(evaluator.cache.values())
        last = finalists(pool, mode, limit, max_flicker)
        if len(last) > 1:
            say(f"timing {len(last)} finalists together ({evaluator.rounds} interleaved rounds)")
            evaluator.time_together(last)
        answers = {}
        best = choose(pool, mode, limit, False, max_flicker) or traces[False].best
        answers[False] = Answer(
            False,
            best,
            best.params or base,
            best.time_ms,
            best.error,
            meets(best, mode, limit, False, max_flicker),
            None,
            traces[False],
            best.flicker,
        )
        # Verify the fitted winner by rendering it with the fitted tone; in target mode, when
        # the verified error misses the target, the runners-up (up to 5) in turn.
        chosen = None
        for cand in ranked(pool, mode, limit, True, max_flicker)[:5]:
            tone = fit_tone(evaluator, cand, refine_k)
            params = cand.params.replace(**tone.values)
            ok = cand.time_ms <= limit if mode == "budget" else tone.error <= limit
            # The tone moves the flicker with it (1 − A scales): verified at the fitted tone.
            flicker = evaluator.flicker(params)
            ok = ok and (max_flicker is None or flicker <= max_flicker)
            if chosen is None or ok:
                chosen = (cand, tone, params, ok, flicker)
            if ok or (mode == "budget" and max_flicker is None):
                break
        if chosen is None:
            raise ValueError("tune: no setting of the space could be rendered")
        cand, tone, params, ok, flicker = chosen
        answers[True] = Answer(
            True, cand, params, cand.time_ms, tone.error, ok, tone, traces[True], flicker
        )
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
            "cost": "sum of the medians of the algorithm's own passes on view 0, G-buffer excluded",
            "spread": "time_min_ms, time_max_ms, time_q1_ms, time_q3_ms: min, max, quartiles "
            "(numpy linear) of each pass over the setting's rounds x repeat frames, summed over "
            "the passes; time_samples_ms: per-frame totals of its last timing",
            "cost_rule": "costs differ only where the [q1, q3] intervals do not overlap; among "
            "settings of overlapping cost the more accurate counts as the cheaper (sweep front)",
            "finalists": len(last),
            "error": f"RMSE of filtered A vs the {truth_label(truth, T)} "
            f"({REGISTRY[algo].truth} falloff), pooled over the views",
            # Which truth the errors are against, and its T (m; the screen's only).
            "truth": truth,
            "thickness": T,
            "max_flicker": max_flicker,
            "flicker": None if max_flicker is None else motion.probe_description(),
            "rays": rays,
            "evaluations": len(evaluator.cache),
            "renders": evaluator.renders,
            "views": [
                {
                    "position": list(v.camera.position),
                    "target": list(v.camera.target),
                    "fov_y": v.camera.fov_y,
                    "reference_from_cache": {n: r.from_cache for n, r in v.refs.items()},
                }
                for v in evaluator.views
            ],
        }
        return TuneResult(
            algo,
            mode,
            float(limit),
            answers[False],
            answers[True],
            list(evaluator.cache.values()),
            evaluator.views,
            lattice,
            start,
            meta,
        )
    finally:
        evaluator.release()


def summary(result: TuneResult) -> str:
    """The two answers as a terminal table."""
    unit = "ms budget" if result.mode == "budget" else "RMSE target"
    if result.meta.get("max_flicker") is not None:
        unit += f" and flicker at most {result.meta['max_flicker']:g}"
    lines = [
        f"{result.algo} on {result.meta['scene']} {result.meta['size'][0]}x"
        f"{result.meta['size'][1]} ({result.meta['renderer']}): {result.limit:g} {unit}, "
        f"{result.meta['evaluations']} settings measured over {len(result.views)} views, "
        f"vs the {truth_label(result.meta.get('truth', 'world'), result.meta.get('thickness'))}",
        f"{'tone':22s} {'time ms':>8s} {'IQR (q1-q3)':>13s} {'RMSE':>7s} {'flicker':>7s} "
        f"{'met':>4s}  settings",
    ]
    for ans in (result.shipped, result.fitted):
        settings = ", ".join(
            f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
            for k, v in ans.evaluation.settings.items()
        )
        if ans.tone is not None:
            tone = "fitted " + ", ".join(f"{k}={v:.3g}" for k, v in ans.tone.values.items())
        else:
            tone = "as shipped"
        q1, q3 = ans.evaluation.cost_interval()
        flick = f"{ans.flicker:7.4f}" if math.isfinite(ans.flicker) else f"{'-':>7s}"
        lines.append(
            f"{tone:22s} {ans.time_ms:8.2f} {q1:6.2f}-{q3:<6.2f} {ans.error:7.4f} {flick} "
            f"{'yes' if ans.met else 'NO':>4s}  {settings}"
        )
    return "\n".join(lines)
