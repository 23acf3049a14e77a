"""The GUI's rendering: app.pipeline.Pipeline at preview and full resolution, view textures.

No imgui here (it runs on any moderngl context, the tests' EGL one included). Every frame goes
through :class:`app.pipeline.Pipeline` exactly as ``aostudio render`` does: same shaders, same
parameters, same camera → the same AO.

Responsiveness on a software rasteriser: a full 1280×720 frame takes ~0.5 s on llvmpipe, so
while the artist drags a slider or the camera (``interacting``), or for ``SETTLE_S`` after the
last change, a *preview* pipeline renders at a reduced scale of the render size, chosen from
``PREVIEW_SCALES`` to keep a preview frame near ``PREVIEW_BUDGET_MS`` but never under
``MIN_PREVIEW_PX`` (480×270 at 16:9); once things are still, the *full* pipeline renders once
at the render size (refinement). A render size no larger than that has no preview: the full
pipeline renders every change, and each frame is already the final one. Nothing renders while
nothing changes.

Defines that recompile (s, max_bands, lod, filter_radius, normals, depth): the ProgramCache
keeps every compiled variant, and in idle frames :meth:`Renderer.warm_step` renders a tiny
frame with the next untried neighbour variant (s ± 1, the other normals, …) on a spare
pipeline of the preview size, because llvmpipe JIT-compiles a program per framebuffer size on
its first draw (≈80–130 ms measured): the artist's next step is then already compiled.

While only parameters change (a slider drag), the pipelines keep their G-buffer
(``Pipeline.render(..., reuse_gbuffer=True)``: same camera, targets and G-buffer defines give a
bit-identical G-buffer), which is most of a small preview's cost on llvmpipe (83 k triangles).

The views never leave the GPU: each view on screen is composited (app/passes/composite.py,
the same pass as ``aostudio render``'s images) into its own RGBA8 texture, which ImGui draws
as it is (GL rows: row 0 is the bottom, so the viewer flips V). Nothing is read back per
frame: one pixel for the mouse readout, a whole view only on request (:meth:`read_image`:
tests, the mean in the status line once a frame is settled). The live reference and its error
map are CPU images; :meth:`upload` writes them once each time they change.

Errors (a parameter set the pipeline refuses, a shader that does not compile after an edit on
disk) never propagate: :attr:`Renderer.error` holds the message, the last good frame stays in
the textures, and rendering goes on with the last good parameters (the camera stays live).
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import moderngl
import numpy as np

from app.algorithms import ALGOS, PRIMARY, REGISTRY
from app.camera import Camera
from app.gl.programs import ProgramCache, ShaderCompileError
from app.gl.shader_source import ShaderSourceError
from app.gui.param_ui import define_neighbours, defines_key
from app.params import TABLE, ParamError, Params
from app.passes.composite import VIEW_TITLES, VIEWS_PER_PASS
from app.pipeline import Pipeline

PREVIEW_SCALES = (1 / 8, 1 / 6, 1 / 4, 1 / 3, 1 / 2)
PREVIEW_BUDGET_MS = 45.0
SETTLE_S = 0.25  # still for this long after the last change → render at full resolution
WARM_AFTER_S = 0.8  # still for this long → compile neighbour variants, one per frame
MIN_PREVIEW_PX = 270  # the preview's shorter side never goes below this (480×270 at 16:9)

RENDER_ERRORS = (ShaderCompileError, ShaderSourceError, ParamError, ValueError, moderngl.Error)

# --- the views ---------------------------------------------------------------------------
# A view is one composite of one algorithm's last frame. The primary method (Alchemy AO) has the
# composite pass's views; every other method of the registry adds its raw, filtered and lit AO
# (and its "lod" band map where its entry has ``lod_view``). The live ray-traced reference and
# its error map (app.gui.live_reference) are views of
# the pseudo-algorithm "reference": the studio uploads their images, the renderer never
# composites them. Every view's texture is in GL row order (row 0 = bottom).
OTHER_ALGO_VIEWS = ("raw", "filtered", "lit")
# Views that show no AO: their image follows from the camera and the parameters of these stages
# only (app.params.TABLE's ``stage``). While only AO or filter parameters change (σ dragged),
# the texture they have is this frame's image already (perhaps at a higher resolution, from the
# last full frame) and is not composited again.
AO_FREE_VIEWS = {"env"}
AO_FREE_STAGES = ("gbuffer", "composite")


@dataclass(frozen=True)
class ViewSpec:
    key: str  # "lit" (the primary method) or "<algo>.lit"
    title: str
    algo: str  # one of app.pipeline.ALGOS
    view: str  # one of app.passes.composite.VIEWS


def _view_specs() -> dict[str, ViewSpec]:
    out = {v: ViewSpec(v, t, PRIMARY.name, v) for v, t in VIEW_TITLES.items()}
    for a in ALGOS:
        if a == PRIMARY.name:
            continue
        name = REGISTRY[a].short
        for v in (*OTHER_ALGO_VIEWS, *(("lod",) if REGISTRY[a].lod_view else ())):
            out[f"{a}.{v}"] = ViewSpec(f"{a}.{v}", f"{name}: {VIEW_TITLES[v]}", a, v)
    out["reference"] = ViewSpec("reference", "Reference (ray-traced)", "reference", "reference")
    out["error"] = ViewSpec("error", f"Error: {PRIMARY.short} − reference", "reference", "error")
    return out


SPECS: dict[str, ViewSpec] = _view_specs()
VIEWS: dict[str, str] = {k: s.title for k, s in SPECS.items()}


def algos_for(views: Iterable[str]) -> tuple[str, ...]:
    """The algorithms a frame must run to show these views (the primary method always)."""
    wanted = {PRIMARY.name} | {SPECS[v].algo for v in views if v in SPECS}
    return tuple(a for a in ALGOS if a in wanted)


def image(pipe: Pipeline, view: str) -> np.ndarray:
    """(h, w, 3) uint8 sRGB, row 0 = top, of one view of ``pipe``'s last frame (a read-back:
    for tests and comparisons; the GUI composites into textures, :meth:`Renderer.update`)."""
    spec = SPECS[view]
    return pipe.image(spec.view, algo=spec.algo)


def view_size(pipe: Pipeline, view: str) -> tuple[int, int]:
    return pipe.view_size(SPECS[view].view)


@dataclass
class FrameStats:
    """What the frame on screen came from, and what it cost (ms, wall time after finish)."""

    which: str = ""  # "preview" | "full"
    size: tuple[int, int] = (0, 0)
    times_ms: dict[str, float] = field(default_factory=dict)
    composite_ms: float = 0.0
    total_ms: float = 0.0
    at: float = 0.0  # time.perf_counter() when it was rendered
    algos: tuple[str, ...] = (PRIMARY.name,)


class Renderer:
    def __init__(
        self,
        ctx: moderngl.Context,
        scene,
        size: tuple[int, int],
        params: Params,
        programs: ProgramCache | None = None,
        clock: Callable[[], float] = time.perf_counter,
    ):
        self.ctx = ctx
        self.scene = scene
        self.size = (int(size[0]), int(size[1]))
        self.clock = clock
        self._own_programs = programs is None
        self.programs = programs or ProgramCache(ctx)
        self.good_params = params
        self.full = Pipeline(ctx, scene, self.size, params, self.programs)
        self.preview: Pipeline | None = None
        self.warm: Pipeline | None = None
        self.preview_scale_index = 2
        # What ImGui draws: view → its RGBA8 texture (GL rows), a colour attachment of one of
        # self._targets (composited on the GPU) or an uploaded CPU image (the reference).
        self.textures: dict[str, moderngl.Texture] = {}
        self.versions: dict[str, int] = {}  # view → bumped each time its texture changes
        self._targets: dict[tuple[str, tuple[int, int]], tuple] = {}  # (view, size) → tex, fbo
        self._uploaded: dict[str, np.ndarray] = {}  # the CPU images of uploaded views
        self._read_cache: dict[str, tuple[int, np.ndarray]] = {}  # view → (version, image)
        self._pixel_cache: tuple | None = None  # (view, version, x, y) → rgb
        self._view_keys: dict[str, tuple | None] = {}  # view → _input_key of its image
        self._shown_key: tuple | None = None  # (camera, params, algos) of the frame on screen
        self.shown: Pipeline | None = None
        self.stats = FrameStats()
        self.error: str | None = None
        self._failed: Params | None = None
        self._want: tuple[Camera, Params] | None = None
        self._full_key: tuple | None = None
        self._preview_key: tuple | None = None
        self._last_change = -1e9
        self._quiet = False
        self._warmed: set[tuple] = set()
        self._warm_queue: list[Params] = []
        self._warm_for: tuple | None = None
        self._composited: set[str] = set()
        self.frames_rendered = {"preview": 0, "full": 0}
        self.update_composite_ms = 0.0  # composite time of the last update()
        self.full_times_ms: dict[str, float] = {}

    # -- configuration -------------------------------------------------------------------
    @property
    def preview_scale(self) -> float:
        return PREVIEW_SCALES[self.preview_scale_index]

    def preview_size(self) -> tuple[int, int]:
        return self._preview_dims(self.preview_scale_index)

    def _preview_dims(self, index: int) -> tuple[int, int]:
        s = PREVIEW_SCALES[index]
        w, h = self.size
        k = min(1.0, max(s, MIN_PREVIEW_PX / max(1, min(w, h))))
        return (max(1, round(w * k)), max(1, round(h * k)))

    def resize(self, size: tuple[int, int]) -> None:
        size = (int(size[0]), int(size[1]))
        if size == self.size:
            return
        self.full.resize(size)  # raises ValueError with the reason for an impossible size
        self.size = size
        self._full_key = self._preview_key = None
        for p in (self.preview, self.warm):
            if p is not None:
                p.release()
        self.preview = self.warm = None
        self._forget_warm()

    # -- the per-frame policy ------------------------------------------------------------
    def update(
        self,
        camera: Camera,
        params: Params,
        views: Iterable[str],
        interacting: bool,
        algos: Iterable[str] | None = None,
    ) -> str:
        """Render what is needed for this frame; returns "full", "preview" or "" (nothing).

        ``views`` are the views to composite and upload (those on screen); ``algos`` the
        algorithms the frame must run (default: what ``views`` need). A view whose algorithm
        the frame on screen did not run keeps its last image."""
        views = list(views)
        algos = tuple(algos) if algos is not None else algos_for(views)
        self.update_composite_ms = 0.0
        now = self.clock()
        if self._want is None or self._want[0] != camera or self._want[1] != params:
            self._last_change = now
        self._want = (camera, params, algos)
        self._quiet = now - self._last_change >= SETTLE_S
        if self._failed is not None and params == self._failed:
            params = self.good_params  # keep rendering the camera with the last good values
        elif self._failed is not None:
            self._failed = None
            self.error = None
        key = (camera, params, algos)
        first = self.shown is None
        settled = not interacting and (first or now - self._last_change >= SETTLE_S)
        did = ""
        if not _covers(self._full_key, key) and (settled or self.preview_size() == self.size):
            did = self._render("full", self.full, key, now)
        elif not _covers(self._full_key, key) and not _covers(self._preview_key, key):
            if self.preview is None:
                try:
                    self.preview = Pipeline(
                        self.ctx, self.scene, self.preview_size(), params, self.programs
                    )
                except RENDER_ERRORS as exc:
                    self._fail(params, exc)
            if self.preview is not None:
                did = self._render("preview", self.preview, key, now)
        self._composite(views)
        return did

    def _render(self, which: str, pipe: Pipeline, key: tuple, now: float) -> str:
        camera, params, algos = key
        t0 = self.clock()
        try:
            if pipe.params != params:
                pipe.set_params(params)
            frame = pipe.render(camera, timed=True, algos=algos, reuse_gbuffer=True)
        except RENDER_ERRORS as exc:
            self._fail(params, exc)
            return ""
        finally:
            _screen(self.ctx)
        self.good_params = params
        if which == "full":
            self.full_times_ms = dict(frame.times_ms)  # of the last full-resolution frame
            self._full_key = key
        else:
            self._preview_key = key
        self.shown = pipe
        self._shown_key = key
        self._composited = set()
        self.stats = FrameStats(which, pipe.size, dict(frame.times_ms), 0.0, 0.0, now, algos)
        self.stats.total_ms = (self.clock() - t0) * 1e3
        self.frames_rendered[which] += 1
        if which == "preview":
            self._adapt_preview(self.stats.total_ms, self.stats.times_ms.get("gbuffer", 0.0))
        return which

    def _fail(self, params: Params, exc: Exception) -> None:
        self._failed = params
        self.error = f"{type(exc).__name__}: {exc}"
        for pipe in (self.full, self.preview):
            if pipe is not None and pipe.params != self.good_params:
                try:
                    pipe.set_params(self.good_params)
                except RENDER_ERRORS:
                    pass

    def _adapt_preview(self, ms: float, gbuffer_ms: float) -> None:
        """One step down when a preview frame is over budget, one up when well under. The
        G-buffer's cost is mostly per triangle: when it dominates, a smaller preview would not
        be faster, only blurrier, so the scale stays."""
        i = self.preview_scale_index
        pixel_bound = ms - gbuffer_ms > 0.4 * ms
        if ms > PREVIEW_BUDGET_MS * 1.3 and i > 0 and pixel_bound:
            i -= 1
        elif ms < PREVIEW_BUDGET_MS * 0.45 and i < len(PREVIEW_SCALES) - 1:
            i += 1
        if i != self.preview_scale_index and self._preview_dims(i) != self.preview_size():
            self.preview_scale_index = i
            # Resized at the next preview frame (targets re-allocated, JIT per size).
            if self.preview is not None:
                self.preview.resize(self.preview_size())
            self._preview_key = None
            self._forget_warm()

    def _composite(self, views: Iterable[str]) -> None:
        """Composite each view not yet composited for the frame on screen into its texture,
        on the GPU (no read-back); timed around ``ctx.finish()`` like the passes."""
        if self.shown is None:
            return
        done = self._composited
        ran = self.shown.frame.algos if self.shown.frame is not None else ()
        todo = [v for v in views if v not in done and v in SPECS and SPECS[v].algo in ran]
        if not todo:
            return
        self.ctx.finish()
        t0 = self.clock()
        # Views of one algorithm and size go through one composite pass, up to
        # VIEWS_PER_PASS at a time (the full frame, a size of its own, alone).
        groups: dict[tuple, list[str]] = {}
        for v in todo:
            key = self._input_key(v)
            if key is not None and self._view_keys.get(v) == key and v in self.textures:
                done.add(v)  # the image it shows is this frame's (σ dragged: env stays)
                continue
            spec = SPECS[v]
            alone = (v,) if spec.view == "full" else ()
            groups.setdefault((spec.algo, view_size(self.shown, v), alone), []).append(v)
        for (algo, size, _), group in groups.items():
            for i in range(0, len(group), VIEWS_PER_PASS):
                self._composite_group(algo, size, group[i : i + VIEWS_PER_PASS])
        self.ctx.finish()
        ms = (self.clock() - t0) * 1e3
        self.stats.composite_ms += ms
        self.update_composite_ms += ms

    def _composite_group(self, algo: str, size, group: list[str]) -> None:
        """One composite pass for views of ``algo`` at ``size`` into their textures."""
        try:
            targets = [self._target(v, size) for v in group]
            if len(group) == 1 and SPECS[group[0]].view == "full":
                self.shown.image("full", algo=algo, target=targets[0][1])
            else:
                views = [SPECS[v].view for v in group]
                self.shown.images(views, [tex for tex, _ in targets], algo=algo)
        except RENDER_ERRORS as exc:
            self.error = f"{', '.join(VIEWS.get(v, v) for v in group)}: {exc}"
            return
        finally:
            _screen(self.ctx)
        for v, (tex, _) in zip(group, targets, strict=True):
            self._show(v, tex)
            self._view_keys[v] = self._input_key(v)
            self._composited.add(v)

    def _input_key(self, view: str) -> tuple | None:
        """What an AO-free view's image follows from (None: everything, re-composite)."""
        if view not in AO_FREE_VIEWS or self._shown_key is None:
            return None
        camera, params, _ = self._shown_key
        return (camera, tuple((p.name, params[p.name]) for p in TABLE if p.stage in AO_FREE_STAGES))

    def _target(self, view: str, size: tuple[int, int]) -> tuple:
        """The RGBA8 texture and framebuffer a view is composited into at this size. One per
        (view, size): the preview and the full frame keep theirs (llvmpipe specialises its
        rasteriser per framebuffer size, so re-allocating on every switch would cost)."""
        t = self._targets.get((view, size))
        if t is None:
            live = self._live_sizes(view)
            for k in [k for k in self._targets if k[0] == view and k[1] not in live]:
                self._release_target(k)
            tex = self.ctx.texture(size, 4, dtype="f1")
            tex.repeat_x = tex.repeat_y = False
            t = self._targets[(view, size)] = (tex, self.ctx.framebuffer([tex]))
            _screen(self.ctx)
        return t

    def _live_sizes(self, view: str) -> set[tuple[int, int]]:
        return {view_size(p, view) for p in (self.full, self.preview) if p is not None}

    def _release_target(self, key: tuple) -> None:
        tex, fbo = self._targets.pop(key)
        if self.textures.get(key[0]) is tex:
            del self.textures[key[0]]
            self._view_keys.pop(key[0], None)
        fbo.release()
        tex.release()

    def _show(self, view: str, tex: moderngl.Texture) -> None:
        self.textures[view] = tex
        self.versions[view] = self.versions.get(view, 0) + 1

    def upload(self, view: str, img: np.ndarray) -> None:
        """Show ``img`` ((h, w, 3) uint8, row 0 = top) as ``view`` (for views the renderer does
        not composite itself: the live reference). Call it when the image changes: it writes
        the texture every time."""
        h, w, _ = img.shape
        tex = self.textures.get(view)
        if view not in self._uploaded or tex is None or tex.size != (w, h):
            self.drop(view)
            tex = self.ctx.texture((w, h), 3, dtype="f1")
            tex.repeat_x = tex.repeat_y = False
        tex.write(np.ascontiguousarray(img[::-1]).tobytes())  # GL rows, as the composites
        self._uploaded[view] = img
        self._show(view, tex)

    def drop(self, view: str) -> None:
        """Forget an uploaded view (the reference when its frame changes)."""
        if view in self._uploaded:
            self._uploaded.pop(view)
            tex = self.textures.pop(view, None)
            if tex is not None:
                tex.release()
        self._read_cache.pop(view, None)

    @property
    def settled(self) -> bool:
        """The frame on screen is the full-resolution one for the latest request."""
        if self._want is None:
            return False
        camera, params, algos = self._want
        return _covers(self._full_key, (camera, self._effective(params), algos))

    @property
    def still(self) -> bool:
        """Settled, and the last update() came SETTLE_S or more after the last change (no edit
        in flight; a slow frame does not make its own change look old)."""
        return self.settled and self._quiet

    def is_gpu_view(self, view: str) -> bool:
        """The texture shown for ``view`` is one the composite pass renders into (not an
        upload)."""
        tex = self.textures.get(view)
        return tex is not None and any(t is tex for t, _ in self._targets.values())

    def _effective(self, params: Params) -> Params:
        return self.good_params if self._failed is not None and params == self._failed else params

    # -- idle work -----------------------------------------------------------------------
    def warm_step(self, camera: Camera) -> Params | None:
        """In an idle frame, compile and JIT one neighbour define variant at the preview size.

        Returns the variant warmed, or None when there was nothing (or no time) to do."""
        if not self.settled or self.clock() - self._last_change < WARM_AFTER_S:
            return None
        current = self.good_params
        if self._warm_for != defines_key(current):
            self._warm_for = defines_key(current)
            self._warm_queue = [current, *define_neighbours(current)]
        while self._warm_queue:
            q = self._warm_queue.pop(0)
            k = defines_key(q)
            if k in self._warmed:
                continue
            self._warmed.add(k)
            if self.warm is None:
                self.warm = Pipeline(self.ctx, self.scene, self.preview_size(), q, self.programs)
            try:
                self.warm.set_params(q)
                self.warm.render(
                    camera,
                    algos=self._want[2] if self._want else (PRIMARY.name,),
                    reuse_gbuffer=True,
                )
                self.ctx.finish()
            except RENDER_ERRORS:
                pass
            finally:
                _screen(self.ctx)
            return q
        return None

    def _forget_warm(self) -> None:
        self._warmed.clear()
        self._warm_for = None
        if self.warm is not None:
            self.warm.release()
            self.warm = None

    def neighbours_pending(self) -> int:
        return sum(1 for q in self._warm_queue if defines_key(q) not in self._warmed)

    # -- reading back --------------------------------------------------------------------
    def read_ao(self, which: str = "filtered", algo: str = PRIMARY.name) -> np.ndarray:
        """(h, w) float32 AO of the last *full-resolution* frame (what the CLI writes)."""
        return self.full.read_ao(which, algo=algo)

    def read_image(self, view: str) -> np.ndarray | None:
        """(h, w, 3) uint8 sRGB, row 0 = top, of a view as on screen (None if it is not yet):
        a read-back of its texture, once per change (tests, the settled frame's mean)."""
        if view in self._uploaded:
            return self._uploaded[view]
        tex = self.textures.get(view)
        if tex is None:
            return None
        version = self.versions.get(view, 0)
        cached = self._read_cache.get(view)
        if cached is None or cached[0] != version:
            w, h = tex.size
            img = np.frombuffer(tex.read(), np.uint8).reshape(h, w, tex.components)
            cached = self._read_cache[view] = (version, np.ascontiguousarray(img[::-1, :, :3]))
        return cached[1]

    def pixel(self, view: str, x: int, y: int) -> tuple[int, int, int] | None:
        """The sRGB bytes of one texel of a view as on screen, (x, y) from the top left: a
        one-pixel read of its framebuffer, repeated only when the pixel or the view changes."""
        version = self.versions.get(view)
        if version is None:
            return None
        key = (view, version, x, y)
        if self._pixel_cache is not None and self._pixel_cache[0] == key:
            return self._pixel_cache[1]
        if view in self._uploaded:
            rgb = tuple(int(c) for c in self._uploaded[view][y, x])
        else:
            tex = self.textures[view]
            fbo = next(f for t, f in self._targets.values() if t is tex)
            gy = tex.size[1] - 1 - y
            data = fbo.read(viewport=(x, gy, 1, 1), components=3)
            rgb = tuple(data[:3])
            _screen(self.ctx)
        self._pixel_cache = (key, rgb)
        return rgb

    def mean(self, view: str) -> float | None:
        """Mean pixel value in [0, 1] of a view as on screen (None if not composited yet); it
        reads the view back (once per change of the view)."""
        img = self.read_image(view)
        return None if img is None else float(img.mean() / 255.0)

    # -- shaders on disk changed -----------------------------------------------------------
    def reload_shaders(self) -> None:
        """Rebuild the pipelines on a fresh program cache; on failure keep the old ones."""
        programs = ProgramCache(self.ctx)
        try:
            full = Pipeline(self.ctx, self.scene, self.size, self.good_params, programs)
        except RENDER_ERRORS as exc:
            programs.release()
            self.error = f"shaders not reloaded, the last good ones stay: {exc}"
            _screen(self.ctx)
            return
        old = (self.full, self.preview, self.warm, self.programs)
        self.full, self.preview, self.warm, self.programs = full, None, None, programs
        for p in old[:3]:
            if p is not None:
                p.release()
        if self._own_programs:
            old[3].release()
        self._own_programs = True
        self._full_key = self._preview_key = None
        self._forget_warm()
        self.error = None
        _screen(self.ctx)

    def release(self) -> None:
        for p in (self.full, self.preview, self.warm):
            if p is not None:
                p.release()
        for key in list(self._targets):
            self._release_target(key)
        for view in list(self._uploaded):
            self.drop(view)
        self.textures.clear()
        if self._own_programs:
            self.programs.release()
        _screen(self.ctx)


class Transfers:
    """Counts the image transfers between CPU and GPU that go through moderngl (reads of
    textures, framebuffers and buffers; texture and buffer writes) while the ``with`` block
    runs, from any thread: ``calls`` lists them by name. For tests: a steady GUI frame makes
    none. (ImGui's own font and vertex uploads are not moderngl's and are not counted.)"""

    METHODS = {
        moderngl.Texture: ("read", "read_into", "write"),
        moderngl.Framebuffer: ("read", "read_into"),
        moderngl.Buffer: ("read", "read_into", "read_chunks", "read_chunks_into", "write"),
    }

    def __init__(self) -> None:
        self.calls: list[str] = []
        self.callers: list[str] = []  # "file:line function" of the code that made each call
        self._saved: list[tuple] = []

    def __enter__(self) -> Transfers:
        for cls, names in self.METHODS.items():
            for name in names:
                original = cls.__dict__[name]
                self._saved.append((cls, name, original))
                setattr(cls, name, self._counted(f"{cls.__name__}.{name}", original))
        return self

    def _counted(self, label: str, original):
        calls, callers = self.calls, self.callers

        def counted(obj, *args, **kwargs):
            calls.append(label)
            frames = traceback.extract_stack(limit=4)[:-1]
            callers.append(
                " < ".join(f"{Path(f.filename).name}:{f.lineno} {f.name}" for f in frames[::-1])
            )
            return original(obj, *args, **kwargs)

        return counted

    def __exit__(self, *exc) -> None:
        for cls, name, original in reversed(self._saved):
            setattr(cls, name, original)
        self._saved.clear()


def _covers(have: tuple | None, want: tuple) -> bool:
    """The frame ``have`` (camera, params, algos) serves the request ``want``."""
    return (
        have is not None
        and have[0] == want[0]
        and have[1] == want[1]
        and set(want[2]) <= set(have[2])
    )


def _screen(ctx: moderngl.Context) -> None:
    """Bind the window's framebuffer again (ImGui draws into whatever is bound)."""
    if ctx.screen is not None:
        ctx.screen.use()
