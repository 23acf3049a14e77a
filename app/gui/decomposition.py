"""Where the error comes from, in the GUI: ``aostudio errors``'s decomposition
(app/analysis/errors.py) of the frame on screen, once the live reference has converged.

The parts are the command's, computed by the same functions on the same inputs:
total = F − W, screen_space = S − W, estimator = C − S, noise = R − C, filter = F − R, with
W the world truth, S the depth-buffer truth (app/analysis/screen_truth.py, T = r), C the
method's converged estimate (``errors.converged_steps``), R and F its raw and filtered AO at
the current parameters; each part's RMSE, signed mean, p99 and share come from
``errors.method_errors``. Both truths use the live reference's ray count (64 rays/px).

No imgui here (the tests drive it on their EGL context). The work comes in stages, none of
which holds the window for long:

1. ``waiting``: until the live reference (app/gui/live_reference.py) holds its ray target
   for this frame.
2. ``rendering`` (the GUI thread: GL): a pipeline of its own, at the render size and sharing
   the renderer's program cache, renders the frame (R, F, the G-buffer, bit-identical to the
   one the live reference traced), then the converged estimate, **one rotation per GUI
   frame** (at 1280×720 on llvmpipe: Alchemy ≈ 0.6 s, VO ≈ 0.8 s, HBAO ≈ 8 s a rotation).
3. ``tracing`` (a background thread): the world truth and the depth-buffer truth of each
   method's ray weighting, through ``reference.compute`` and ``screen_truth.compute`` (cached
   as for ``aostudio errors``). Alchemy's world truth is the live reference's own result: the
   same :class:`app.analysis.reference.Reference` (same G-buffer, seed, sampler and ε) at the
   same ray count, so it is not traced again unless its pixels do not match.
4. ``done`` (or ``failed``, with :attr:`LiveDecomposition.error`: never an exception).

A change of the camera, any parameter, the render size, the scene or the methods asked for
(:attr:`Request.key`) drops the result and cancels the work in flight (the thread stops after
its current pass of rays); the live reference restarts by its own rule (live_analyses.py).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import numpy as np

from app.algorithms import ALGOS, PRIMARY, REGISTRY
from app.analysis import errors, reference, screen_truth
from app.analysis.heatmap import signed_error_map
from app.gui import live_reference
from app.pipeline import Pipeline

MAPS = ("total", *errors.PARTS)  # the rows of the table and the thumbnails, in this order
PASS_RAYS = (
    4  # rays per pixel per pass of the truths' traces: how often progress (and a cancel) is seen
)


@dataclass(frozen=True)
class Request:
    """What the panel asks for this frame. ``ref_key`` is the live reference's key for this
    frame (live_analyses.py), whose snapshot must reach the ray target first."""

    ref_key: tuple
    scene: object
    camera: object
    params: object
    size: tuple[int, int]
    algos: tuple[str, ...] = (PRIMARY.name,)

    @property
    def key(self) -> tuple:
        return (self.camera, self.params, tuple(self.size), id(self.scene), self.algos)


@dataclass
class Result:
    methods: dict[str, errors.MethodErrors]
    mask: np.ndarray
    rays: int
    rotations: int
    thickness: float
    world_from_live: bool  # Alchemy's world truth is the live reference's converged result
    seconds: dict = field(default_factory=dict)


class Cancelled(Exception):
    """The request changed while its truths were traced."""


def _screen(ctx) -> None:
    """Bind the window's framebuffer again (ImGui draws into whatever is bound)."""
    if ctx.screen is not None:
        ctx.screen.use()


class LiveDecomposition:
    def __init__(
        self,
        rays: int = live_reference.RAYS_TARGET,
        rotations: int = errors.ROTATIONS,
        threads: int = live_reference.THREADS,
        cache: bool = True,
    ):
        self.rays = int(rays)
        self.rotations = int(rotations)
        self.threads = int(threads)
        self.cache = cache
        self.algos: tuple[str, ...] = (PRIMARY.name,)  # the methods asked for (the panel's ticks)
        self.key: tuple | None = None
        self.stage = "idle"  # idle | waiting | rendering | tracing | done | failed
        self.status = ""
        self.progress = 0.0
        self.result: Result | None = None
        self.error: str | None = None
        self._pipe: Pipeline | None = None
        self._pipe_for: tuple | None = None  # (scene, program cache) it was made for
        self._job: dict | None = None
        self._lock = threading.Lock()
        self._cancel = threading.Event()
        self._thread: threading.Thread | None = None
        self._textures: dict[tuple[str, str], object] = {}
        self._textures_ctx = None

    # -- state -----------------------------------------------------------------------------
    @property
    def busy(self) -> bool:
        """Work in flight (the window should keep redrawing)."""
        return self.stage in ("waiting", "rendering", "tracing")

    def set_algos(self, algos) -> None:
        self.algos = tuple(a for a in ALGOS if a in set(algos) | {PRIMARY.name})

    def reset(self) -> None:
        """Drop the result and cancel what is in flight."""
        self._cancel_work()
        self.key = None
        self.stage = "idle"
        self.status = ""
        self.progress = 0.0
        self.result = None
        self.error = None
        self._drop_textures()

    def suspend(self) -> None:
        """The panel is closed: stop the work in flight (a finished result stays) and free
        the pipeline's targets."""
        if self.stage != "done":
            self.reset()
        if self._pipe is not None:
            self._pipe.release()
            self._pipe = None

    # -- the per-frame step (GUI thread) ---------------------------------------------------
    def update(self, req: Request, snapshot, ctx, programs=None, go: bool = True) -> None:
        """Advance by one GUI frame's worth. ``snapshot``: the live reference's latest
        (``LiveReference.snapshot()``); ``go``: False while the frame is not settled (or the
        artist drags): a changed request still drops the old result, nothing else runs.
        Never raises: a failure is :attr:`error` and the ``failed`` stage."""
        try:
            key = (req.key, id(programs))  # reloaded shaders: a new program cache
            if key != self.key:
                self.reset()
                self.key = key
                self.stage = "waiting"
            if not go:
                if self.stage in ("waiting", "rendering"):
                    self.status = "waiting for the frame to settle"
                return
            if self.stage == "waiting":
                self._wait(req, snapshot, ctx, programs)
            elif self.stage == "rendering":
                self._render_step(ctx)
            elif self.stage == "tracing":
                self._collect()
        except Exception as exc:  # a shader, a read-back, a size: say so, keep the window
            self._fail(f"{type(exc).__name__}: {exc}")
        finally:
            if ctx is not None and self.stage in ("rendering", "tracing"):
                _screen(ctx)

    def _fail(self, text: str) -> None:
        self._cancel_work()
        self.stage = "failed"
        self.error = f"error decomposition: {text}"
        self.status = self.error

    def _wait(self, req: Request, snapshot, ctx, programs) -> None:
        n = snapshot.rays if snapshot is not None and snapshot.key == req.ref_key else 0
        if n < self.rays:
            self.status = f"waiting for the reference to converge ({n}/{self.rays} rays)"
            self.progress = n / self.rays
            return
        pipe = self._pipeline(ctx, req, programs)
        pipe.set_params(req.params)
        pipe.render(req.camera, algos=req.algos)
        raw = {a: pipe.read_ao("raw", algo=a).astype(np.float64) for a in req.algos}
        filtered = {a: pipe.read_ao("filtered", algo=a).astype(np.float64) for a in req.algos}
        full = pipe.read_gbuffer(crop=False)
        crop = pipe.read_gbuffer(crop=True)
        frame = pipe.frame
        steps = [
            (a, errors.converged_steps(pipe, req.camera, a, self.rotations)) for a in req.algos
        ]
        self._job = {
            "req": req,
            "raw": raw,
            "filtered": filtered,
            "full": full,
            "crop": crop,
            "guard": frame.guard,
            "view": frame.view,
            "proj": frame.proj,
            "live": (snapshot.mean.copy(), snapshot.mask.copy()),
            "steps": steps,
            "converged": {},
            "frames": 0,
            "t0": time.perf_counter(),
        }
        self.stage = "rendering"
        self.progress = 0.0
        self.status = "rendering the frame"

    def _render_step(self, ctx) -> None:
        job = self._job
        a, steps = job["steps"][0]
        t0 = time.perf_counter()
        try:
            k = next(steps)
        except StopIteration as done:
            job["steps"].pop(0)
            job["converged"][a] = (*done.value, job.get(f"secs_{a}", 0.0))
            if not job["steps"]:
                self._start_tracing()
            return
        job[f"secs_{a}"] = job.get(f"secs_{a}", 0.0) + time.perf_counter() - t0
        job["frames"] += 1
        n = len(job["req"].algos) * self.rotations
        self.progress = job["frames"] / n
        self.status = (
            f"converged estimate: {REGISTRY[a].short}, rotation {k}/{self.rotations} "
            "(maximum samples, one per frame)"
        )

    # -- the truths (background thread) ----------------------------------------------------
    def _start_tracing(self) -> None:
        job = self._job
        self._cancel = cancel = threading.Event()
        self.stage = "tracing"
        self.progress = 0.0
        self.status = "tracing the truths…"
        job["done"] = None
        self._thread = threading.Thread(
            target=self._trace, args=(job, cancel), name="aostudio-decomposition", daemon=True
        )
        self._thread.start()

    def _trace(self, job: dict, cancel: threading.Event) -> None:
        try:
            out = self._truths(job, cancel)
        except Cancelled:
            return
        except Exception as exc:
            out = exc
        with self._lock:
            if not cancel.is_set():
                job["done"] = out

    def _truths(self, job: dict, cancel: threading.Event) -> Result:
        req = job["req"]
        p = req.params
        r = float(p["r"])
        T = screen_truth.default_thickness(r)
        normals = "gbuffer" if p["normals"] == "face" else "hit"
        traced = tuple(dict.fromkeys(reference.traced_as(REGISTRY[a].truth) for a in req.algos))
        live_mean, live_mask = job["live"]
        # The live reference traces this falloff's weighting; its rays are the world truth's.
        live_family = reference.traced_as(live_reference.FALLOFF)
        stages = [("screen", f) for f in traced] + [
            ("world", f) for f in traced if f != live_family
        ]
        seconds: dict[str, float] = {}

        def run(i: int, what: str, f: str, fn):
            weighting = reference.FALLOFFS[f].weighting
            title = "depth-buffer truth" if what == "screen" else "world truth"

            def each_pass(done: int, rays: int) -> None:
                if cancel.is_set():
                    raise Cancelled()
                self.progress = (i + done / rays) / len(stages)
                self.status = f"{title} ({weighting}): {done}/{rays} rays"

            if cancel.is_set():
                raise Cancelled()
            self.status = f"{title} ({weighting})…"
            t0 = time.perf_counter()
            res = fn(each_pass)
            seconds[f"{what}_{weighting}"] = time.perf_counter() - t0
            return res

        kw = dict(
            rays=self.rays,
            normals=normals,
            threads=self.threads,
            cache=self.cache,
            progress=False,
            pass_rays=PASS_RAYS,
        )
        pos, nrm = job["crop"]
        world, screen = {}, {}
        for i, (what, f) in enumerate(stages):
            if what == "screen":
                screen[f] = run(
                    i,
                    what,
                    f,
                    lambda cb, f=f: screen_truth.compute(
                        req.scene,
                        *job["full"],
                        job["guard"],
                        job["view"],
                        job["proj"],
                        r,
                        f,
                        thickness=T,
                        each_pass=cb,
                        **kw,
                    ),
                )
            else:
                world[f] = run(i, what, f, lambda cb, f=f: self._world(job, r, f, cb, kw))
        mask = next(iter(screen.values())).mask
        world_from_live = live_family in traced and np.array_equal(live_mask, mask)
        if live_family in traced:
            if world_from_live:
                world[live_family] = {live_reference.FALLOFF: live_mean}
            else:  # not the frame the live reference traced: trace its rays here
                world[live_family] = run(
                    len(stages) - 1,
                    "world",
                    live_family,
                    lambda cb: self._world(job, r, live_family, cb, kw),
                )
        methods = {}
        for a in req.algos:
            truth = REGISTRY[a].truth
            f = reference.traced_as(truth)
            C, C_se, secs = job["converged"][a]
            methods[a] = errors.method_errors(
                a,
                world[f][truth],
                screen[f].get(truth)[0],
                C,
                C_se,
                job["raw"][a],
                job["filtered"][a],
                mask,
                secs,
            )
        seconds["converged"] = float(sum(c[2] for c in job["converged"].values()))
        seconds["total"] = time.perf_counter() - job["t0"]
        return Result(methods, mask, self.rays, self.rotations, T, world_from_live, seconds)

    def _world(self, job: dict, r: float, f: str, each_pass, kw) -> dict:
        pos, nrm = job["crop"]
        res = reference.compute(
            job["req"].scene,
            pos,
            nrm,
            job["view"],
            r,
            f,
            proj=job["proj"],
            each_pass=each_pass,
            **kw,
        )
        return {name: A for name, (A, _se) in res.maps.items()}

    def _collect(self) -> None:
        with self._lock:
            out = self._job["done"] if self._job is not None else None
        if out is None:
            return
        if isinstance(out, Exception):
            self._fail(f"{type(out).__name__}: {out}")
            return
        self.result = out
        self.stage = "done"
        self.progress = 1.0
        self.status = (
            f"{out.rays} rays/px, {out.rotations} rotations, T = {out.thickness:.3g} m; "
            f"{out.seconds['total']:.1f} s"
        )
        self._job = None

    def _cancel_work(self) -> None:
        self._cancel.set()
        self._job = None
        self._thread = None

    @property
    def tracing(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    # -- the pipeline and the thumbnails (GUI thread) ----------------------------------------
    def _pipeline(self, ctx, req: Request, programs) -> Pipeline:
        want = (req.scene, programs)
        if self._pipe is not None and (
            self._pipe_for is None
            or self._pipe_for[0] is not req.scene
            or self._pipe_for[1] is not programs
        ):
            self._pipe.release()
            self._pipe = None
        if self._pipe is None:
            self._pipe = Pipeline(ctx, req.scene, req.size, req.params, programs)
            self._pipe_for = want
        elif self._pipe.size != tuple(req.size):
            self._pipe.resize(req.size)
        return self._pipe

    def image(self, algo: str, part: str) -> np.ndarray:
        """(h, w, 3) uint8 signed map of one part of the result, row 0 = top, in the Error
        view's colours (±live_reference.ERROR_RANGE: red too dark, blue too light)."""
        m = self.result.methods[algo].maps[part]
        return signed_error_map(
            m, np.zeros_like(m), self.result.mask, live_reference.ERROR_RANGE, colour_bar=False
        )

    def texture(self, ctx, algo: str, part: str):
        """The GL texture of :meth:`image` (GL rows: row 0 = bottom), uploaded once."""
        if self.result is None or algo not in self.result.methods:
            return None
        key = (algo, part)
        tex = self._textures.get(key)
        if tex is None:
            img = self.image(algo, part)
            h, w, _ = img.shape
            tex = ctx.texture((w, h), 3, np.ascontiguousarray(img[::-1]).tobytes(), dtype="f1")
            tex.repeat_x = tex.repeat_y = False
            self._textures[key] = tex
            self._textures_ctx = ctx
            _screen(ctx)
        return tex

    def _drop_textures(self) -> None:
        for tex in self._textures.values():
            tex.release()
        self._textures.clear()

    def release(self) -> None:
        self.reset()
        if self._pipe is not None:
            self._pipe.release()
            self._pipe = None
