"""Runs the cases: one pipeline per scene and size, every algorithm, the measures and the
verdict of each case."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence

import numpy as np

from app.algorithms import ALGOS
from app.analysis.stability.cases import CASES
from app.analysis.stability.model import (
    Case,
    Frame,
    Inputs,
    Outcome,
    Result,
    Setup,
    notices_for,
    view_depth,
)
from app.analysis.stability.thumbs import thumbnail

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


def _render(pipe, camera, algo):
    return pipe.render(camera, algos=(algo,))


def _read(pipe, which, algo):
    return pipe.read_ao(which, crop=False, algo=algo)


def _read_spp(pipe, algo):
    return pipe.read_spp(crop=True, algo=algo)


# --- the runner ------------------------------------------------------------------------------


def run_case(renderer: _Renderer, case: Case, inputs: Inputs, algo: str) -> Result:
    t0 = time.perf_counter()
    res = Result(case.name, case.group, algo, case.expect, "error")
    try:
        setups = case.setups(inputs, algo)
        res.size = tuple(setups[0].size)
        frames = [renderer.render(s, algo) for s in setups]
        res.notices = notices_for(setups[0], view_depth(frames))
        measure(res, frames)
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
    algos = tuple(algos or ALGOS)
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


def measure(res: Result, frames: list[Frame]) -> None:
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
