"""Timing per pass, done right: warm-up, repeated runs, median and spread, device named.

On llvmpipe (and any software rasteriser) the GL timer query reads wrong, so each pass is
timed with ``time.perf_counter()`` around the pass and ``ctx.finish()`` (the pipeline's
``render(timed=True)``), finishing after every pass so llvmpipe cannot drop covered draws. On
a real GPU the same numbers come from GL_TIME_ELAPSED queries around each pass.

Beside the times: each pass's IO in 32-bit words per pixel (``Pipeline.io_words_per_pixel``),
the IO floor of each AO and filter pass (:func:`time_floors`: its FETCH_ONLY shader, the same
fetches and writes without the arithmetic, timed interleaved with the pass), and several
parameter sets timed interleaved on one frame (:func:`time_profiles`, for the talk's table).
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import moderngl

from app.algorithms import PRIMARY
from app.gl.context import is_software, renderer_name


@dataclass(frozen=True)
class PassTime:
    median_ms: float
    min_ms: float
    max_ms: float
    runs: int

    def as_dict(self) -> dict:
        return {"median_ms": self.median_ms, "min_ms": self.min_ms, "max_ms": self.max_ms}


@dataclass(frozen=True)
class Timing:
    renderer: str
    method: str  # "wall+finish" (software) or "gl_time_elapsed"
    size: tuple[int, int]
    passes: dict[str, PassTime]

    def as_json(self) -> dict:
        return {
            "renderer": self.renderer,
            "timing": self.method,
            "size": list(self.size),
            "passes": {k: v.as_dict() for k, v in self.passes.items()},
        }


class _GPUTimer:
    """GL_TIME_ELAPSED around each pass: patches the pipeline's step timing."""

    def __init__(self, ctx: moderngl.Context):
        self.ctx = ctx
        self.query = ctx.query(time=True)

    def __call__(self, fn) -> float:
        with self.query:
            fn()
        return self.query.elapsed / 1e6  # ns → ms


def pass_time(values: Sequence[float]) -> PassTime:
    """Median and min–max of repeated timings (ms)."""
    return PassTime(statistics.median(values), min(values), max(values), len(values))


def _timer(ctx: moderngl.Context) -> Callable[[Callable[[], None]], float]:
    """fn → ms: wall time around ctx.finish() on a software rasteriser (its timer query reads
    wrong), GL_TIME_ELAPSED on a GPU."""
    if not is_software(ctx):
        return _GPUTimer(ctx)

    def wall(fn) -> float:
        ctx.finish()
        t0 = time.perf_counter()
        fn()
        ctx.finish()
        return (time.perf_counter() - t0) * 1e3

    return wall


@dataclass(frozen=True)
class FloorTime:
    """One pass and its IO floor, timed interleaved in the same run."""

    real: PassTime
    floor: PassTime

    @property
    def ratio(self) -> float:
        """median(pass) / median(floor): 1 means the pass costs only its fetches and writes."""
        return self.real.median_ms / self.floor.median_ms

    def as_dict(self) -> dict:
        return {
            **self.real.as_dict(),
            "floor_median_ms": self.floor.median_ms,
            "floor_min_ms": self.floor.min_ms,
            "floor_max_ms": self.floor.max_ms,
            "ratio": self.ratio,
        }


def time_floors(pipe, camera, algos=(PRIMARY.name,), repeat: int = 5, warmup: int = 2):
    """Render one frame of ``algos``, then time each AO and filter pass again on its inputs
    and its FETCH_ONLY floor (``Pipeline.floor_steps``), alternating pass and floor (A, B,
    B, A, …) for ``repeat`` rounds after ``warmup`` untimed ones. → {name: FloorTime}."""
    if repeat < 1:
        raise ValueError(f"repeat = {repeat}: must be >= 1")
    pipe.render(camera, algos=algos)
    steps = pipe.floor_steps()
    timer = _timer(pipe.ctx)
    samples = {name: ([], []) for name in steps}
    for k in range(warmup + repeat):
        for name, (real, floor) in steps.items():
            order = ((0, real), (1, floor)) if k % 2 == 0 else ((1, floor), (0, real))
            for i, fn in order:
                ms = timer(fn)
                if k >= warmup:
                    samples[name][i].append(ms)
    return {
        name: FloorTime(pass_time(real), pass_time(floor))
        for name, (real, floor) in samples.items()
    }


def time_profiles(pipe, camera, profiles, algos=(PRIMARY.name,), repeat=5, warmup=1):
    """Time several parameter sets (``profiles``: Params) on one pipeline and camera,
    interleaved: each round renders every profile once, timed, so drift on a shared machine
    lands on every profile alike instead of on whichever came last. ``algos``: the algorithms
    every profile renders, or one tuple per profile. → one ``(Timing, io)`` per profile,
    ``io`` its ``Pipeline.io_words_per_pixel`` of the last round."""
    if repeat < 1:
        raise ValueError(f"repeat = {repeat}: must be >= 1")
    each = list(algos) if algos and not isinstance(algos[0], str) else [algos] * len(profiles)
    if len(each) != len(profiles):
        raise ValueError(f"{len(each)} algorithm tuples for {len(profiles)} profiles")
    software = is_software(pipe.ctx)
    timer = None if software else _GPUTimer(pipe.ctx)
    samples: list[dict[str, list[float]]] = [{} for _ in profiles]
    io: list[dict[str, float]] = [{} for _ in profiles]
    for k in range(warmup + repeat):
        for i, params in enumerate(profiles):
            pipe.set_params(params)
            if k < warmup:
                pipe.render(camera, algos=each[i])
                continue
            frame = pipe.render(camera, timed=True, algos=each[i], gpu_timer=timer)
            for name, ms in frame.times_ms.items():
                samples[i].setdefault(name, []).append(ms)
            if k == warmup + repeat - 1:
                io[i] = pipe.io_words_per_pixel()
    method = "wall+finish" if software else "gl_time_elapsed"
    return [
        (
            Timing(
                renderer_name(pipe.ctx),
                method,
                tuple(pipe.size),
                {n: pass_time(v) for n, v in samples[i].items()},
            ),
            io[i],
        )
        for i in range(len(profiles))
    ]


def time_passes(pipe, camera, algos=(PRIMARY.name,), repeat: int = 5, warmup: int = 2) -> Timing:
    """Render ``warmup`` untimed frames, then ``repeat`` timed ones; per pass the median and
    the min–max over the timed runs (ms)."""
    if repeat < 1:
        raise ValueError(f"repeat = {repeat}: must be >= 1")
    for _ in range(warmup):
        pipe.render(camera, algos=algos)
    pipe.ctx.finish()
    software = is_software(pipe.ctx)
    timer = None if software else _GPUTimer(pipe.ctx)
    samples: dict[str, list[float]] = {}
    for _ in range(repeat):
        frame = pipe.render(camera, timed=True, algos=algos, gpu_timer=timer)
        for name, ms in frame.times_ms.items():
            samples.setdefault(name, []).append(ms)
    passes = {name: pass_time(v) for name, v in samples.items()}
    return Timing(
        renderer_name(pipe.ctx),
        "wall+finish" if software else "gl_time_elapsed",
        tuple(pipe.size),
        passes,
    )
