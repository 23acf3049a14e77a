"""The one rendering API that the CLI, the GUI, the benchmarks and the tests call.

Owns the passes and their targets: glTF Scene → G-buffer → AO (Alchemy, and on request
Volumetric Obscurance and HBAO) → bilateral H, V → composite views. Every algorithm reads the
same G-buffer with the same guard band and goes through the same filter (its own targets,
the same filter parameters). ``set_params`` decides what changes: defines recompile (through
the program cache, so switching back is free), everything else is a uniform.

The G-buffer is lean, as an engine has it: camera-space z (R32F) and an octahedral normal
(RG16), and every pass rebuilds its points from z; ``read_gbuffer`` rebuilds them on the CPU
with the same formula (app/passes/camera_space.py), and ``io_words_per_pixel`` counts the
32-bit words each pass of the last frame read and wrote per pixel.

``ao_scale = 0.5`` runs every AO and filter pass on a half-size copy of the G-buffer and
upsamples the filtered AO to full resolution with depth awareness (app/passes/upsample.py);
the frame then also times "downsample" and "<algo>.upsample", and read_ao / read_spp / image
return full-resolution images as before (raw AO and samples per pixel are upsampled when they
are read, outside the timed frame).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import moderngl
import numpy as np

from app.algorithms import ALGOS, PRIMARY, REGISTRY
from app.camera import Camera, perspective, proj_scale
from app.gl.programs import ProgramCache
from app.params import Params, guard_band_px, px_scale
from app.passes import bilateral
from app.passes.bilateral import BilateralPass
from app.passes.composite import VIEWS, CompositePass
from app.passes.gbuffer import GBufferPass, SceneBuffers, proj_info
from app.passes.targets import read_float
from app.passes.upsample import (
    DownsamplePass,
    UpsamplePass,
    downsample_io_words,
    half_proj_info,
    half_size,
    upsample_io_words,
)

# The screen-space AO algorithms a frame can run (app/algorithms.py's registry). The choice is a
# render() argument, not a parameter; PRIMARY (Alchemy) is the default and always allocated.
__all__ = ["ALGOS", "FrameInfo", "Pipeline", "pass_names"]


def pass_names(algos=(PRIMARY.name,), ao_scale: float = 1.0) -> tuple[str, ...]:
    """The keys of FrameInfo.times_ms for a frame of these algorithms (at half resolution,
    ``ao_scale = 0.5``, also "downsample" and "<algo>.upsample")."""
    if ao_scale == 1.0:
        return ("gbuffer", *(f"{a}.{stage}" for a in algos for stage in ("ao", "filter")))
    stages = ("ao", "filter", "upsample")
    return ("gbuffer", "downsample", *(f"{a}.{stage}" for a in algos for stage in stages))


PASSES = pass_names()


@dataclass
class FrameInfo:
    """What one render used: sizes in px, the camera matrices, the algorithms run, wall times
    in ms per pass (keys :func:`pass_names`: "gbuffer", "<algo>.ao", "<algo>.filter"; measured
    around ``ctx.finish()``, valid on llvmpipe; only when ``timed=True``)."""

    size: tuple[int, int]
    full_size: tuple[int, int]
    guard: int
    view: np.ndarray
    proj: np.ndarray
    proj_scale: float
    times_ms: dict[str, float] = field(default_factory=dict)
    algos: tuple[str, ...] = (PRIMARY.name,)
    ao_scale: float = 1.0


def _check_lod(view: str, algo: str) -> None:
    """The "lod" view shows a shader LOD's bands: only a method with ``lod_view`` has one."""
    if view == "lod" and algo in REGISTRY and not REGISTRY[algo].lod_view:
        has = " and ".join(a.short for a in REGISTRY.values() if a.lod_view)
        raise ValueError(f"view 'lod' with algo {algo!r}: the shader LOD is {has}'s only")


class Pipeline:
    def __init__(
        self,
        ctx: moderngl.Context,
        scene,
        size: tuple[int, int],
        params: Params | None = None,
        programs: ProgramCache | None = None,
    ):
        self.ctx = ctx
        self.scene = scene
        self.programs = programs or ProgramCache(ctx)
        self.params = params or Params()
        self.buffers = SceneBuffers(ctx, scene)
        self.gbuffer = GBufferPass(ctx, self.programs)
        self.ao_passes = {a: REGISTRY[a].pass_class(ctx, self.programs) for a in ALGOS}
        self.alchemy = self.ao_passes[PRIMARY.name]  # the primary method's pass and filter
        self.bilateral = BilateralPass(ctx, self.programs)
        self.filters = {a: BilateralPass(ctx, self.programs) for a in ALGOS if a != PRIMARY.name}
        self.filters[PRIMARY.name] = self.bilateral
        # Algorithms whose targets exist; the others allocate theirs on first use.
        self.active: list[str] = [PRIMARY.name]
        self.composite = CompositePass(ctx, self.programs)
        # ao_scale = 0.5: the half-size G-buffer copy and one upsampler per algorithm.
        self.downsample = DownsamplePass(ctx, self.programs)
        self.upsamplers = {a: UpsamplePass(ctx, self.programs) for a in ALGOS}
        self._upsampled: set[tuple[str, str]] = set()  # (algo, output) filled for this frame
        self.size = (0, 0)
        self.frame: FrameInfo | None = None
        self.resize(size)

    # -- configuration ------------------------------------------------------------------
    @property
    def guard(self) -> int:
        return guard_band_px(self.params, self.size[1])

    @property
    def full_size(self) -> tuple[int, int]:
        g = self.guard
        return (self.size[0] + 2 * g, self.size[1] + 2 * g)

    @property
    def half(self) -> bool:
        """True when AO runs at half resolution (``ao_scale = 0.5``)."""
        return self.params["ao_scale"] != 1.0

    @property
    def ao_size(self) -> tuple[int, int]:
        """The AO and filter targets' size: the full size, or its half (rounded up)."""
        return half_size(self.full_size) if self.half else self.full_size

    def resize(self, size: tuple[int, int]) -> None:
        w, h = int(size[0]), int(size[1])
        if w < 1 or h < 1:
            raise ValueError(f"image size {w}x{h}: both sides must be at least 1 px")
        self.size = (w, h)
        self._resize_targets()

    def _resize_targets(self) -> None:
        full = self.full_size
        limit = self.ctx.info.get("GL_MAX_TEXTURE_SIZE", 16384)
        if max(full) > limit:
            raise ValueError(
                f"image size {self.size[0]}x{self.size[1]} with a {self.guard} px guard band "
                f"needs {full[0]}x{full[1]}, over this driver's maximum texture size {limit}"
            )
        self.gbuffer.resize(full)
        ao_size = self.ao_size
        for a in self.active:
            self.ao_passes[a].resize(ao_size)
            self.filters[a].resize(ao_size)
        if self.half:
            self.downsample.resize(ao_size)
            for a in self.active:
                self.upsamplers[a].resize(full)
        self._upsampled.clear()

    def set_params(self, params: Params) -> None:
        old = (self.guard, self.ao_size)
        self.params = params
        if (self.guard, self.ao_size) != old:
            self._resize_targets()
        # Compile now (cached) so a bad define set fails here, not mid-frame.
        for a in self.active:
            self.ao_passes[a].program(params)
        self.bilateral.program(params)

    def _activate(self, algos) -> tuple[str, ...]:
        """Check the algorithm names and make sure their targets exist."""
        algos = (algos,) if isinstance(algos, str) else tuple(algos)
        bad = [a for a in algos if a not in ALGOS]
        if bad or not algos:
            raise ValueError(f"algos = {algos!r}: each must be one of {', '.join(ALGOS)}")
        algos = tuple(dict.fromkeys(algos))
        for a in algos:
            if a not in self.active:
                self.active.append(a)
            self.ao_passes[a].resize(self.ao_size)
            self.filters[a].resize(self.ao_size)
            if self.half:
                self.upsamplers[a].resize(self.full_size)
        if self.half:
            self.downsample.resize(self.ao_size)
        return algos

    # -- rendering ----------------------------------------------------------------------
    def matrices(self, camera: Camera) -> tuple[np.ndarray, np.ndarray, float]:
        w, h = self.size
        fw, fh = self.full_size
        view = camera.view_matrix()
        # Widen the frustum so the inner w×h pixels keep exactly the rays of a w×h render.
        proj = perspective(camera.fov_y, w / h, camera.near, camera.far, (fw / w, fh / h))
        return view, proj, proj_scale(camera.fov_y, h)

    _gbuffer_serial = 0  # counts G-buffer passes: a new one means new z and normals

    def render(
        self,
        camera: Camera,
        timed: bool = False,
        algos=(PRIMARY.name,),
        gpu_timer=None,
        reuse_gbuffer: bool = False,
        rotation: float = 0.0,
        frame: int = 0,
    ) -> FrameInfo:
        """Run the G-buffer once, then each algorithm's AO and filter (``algos``: names from
        :data:`ALGOS`) for ``camera``; the targets then hold this frame.

        ``reuse_gbuffer``: skip the G-buffer pass when this pipeline's last one had the same
        camera, targets and G-buffer defines (the GUI while a slider is dragged; the G-buffer
        is then bit-identical, and ``times_ms`` has no "gbuffer" entry).

        ``rotation``: φ₀ (rad), added to every pixel's rotation of the AO patterns in this
        frame (Alchemy's spiral, VO's disk, HBAO's directions); 0 is the shipped frame. A
        converged estimate averages frames over several (app/analysis/errors.py).

        ``frame``: the frame's index along a camera path (app/analysis/motion.py); with the
        parameter ``noise = rotated`` the patterns turn by ``noise_step`` per frame, and with
        ``noise = fixed`` (the default) it changes nothing."""
        algos = self._activate(algos)
        view, proj, scale = self.matrices(camera)
        times: dict[str, float] = {}

        def step(name, fn):
            if timed and gpu_timer is not None:
                times[name] = gpu_timer(fn)  # GL timer query on a real GPU (analysis.bench)
            elif timed:
                self.ctx.finish()
                t0 = time.perf_counter()
                fn()
                self.ctx.finish()
                times[name] = (time.perf_counter() - t0) * 1e3
            else:
                fn()

        p = self.params
        g = self.gbuffer
        # Leave the caller's framebuffer bound: moderngl re-binds ctx.fbo when it creates a
        # framebuffer, which is a GL error once a released pipeline's target was left current.
        previous = self.ctx.fbo
        gkey = (camera, self.full_size, id(g.z), p.defines("gbuffer"))
        if not (reuse_gbuffer and getattr(self, "_gbuffer_key", None) == gkey):
            step("gbuffer", lambda: g.run(self.buffers, view, proj, camera.near, camera.far, p))
            self._gbuffer_serial += 1  # what the composite's kept environment term follows
        self._gbuffer_key = gkey
        px = px_scale(self.size[1])
        full_info = info = proj_info(proj)
        self._upsampled.clear()
        z, normal, ao_scale = g.z, g.normal, 1.0
        if self.half:
            # Half-size G-buffer copy; pixel-sized quantities (r′ per metre, the "px at 720p"
            # radii) shrink with the pixels, and the projection spans the half frame.
            ds = self.downsample
            info = half_proj_info(info, self.full_size)
            step("downsample", lambda: ds.run(g.z, g.normal, full_info, info))
            z, normal, ao_scale = ds.z, ds.normal, 0.5
        ao_px, ao_proj_scale = px * ao_scale, scale * ao_scale
        # What the AO and filter passes of this frame read, for io_words_per_pixel and
        # floor_steps.
        self._inputs = (z, normal, info, ao_proj_scale, ao_px, full_info)
        for a in algos:
            ao, filt = self.ao_passes[a], self.filters[a]
            ao.rotation = float(rotation)
            ao.frame = int(frame)
            step(
                f"{a}.ao",
                lambda ao=ao: ao.run(z, normal, p, ao_proj_scale, info, ao_px),
            )
            step(
                f"{a}.filter",
                lambda ao=ao, filt=filt: filt.run(ao.ao, normal, p, info),
            )
            if self.half:
                step(f"{a}.upsample", lambda a=a: self._upsample(a, "filtered"))
        _rebind(previous)
        self.frame = FrameInfo(
            self.size, self.full_size, self.guard, view, proj, scale, times, algos, ao_scale
        )
        return self.frame

    def _upsample(self, algo: str, which: str):
        """The full-resolution texture of ``algo``'s ``which`` (filtered | raw | spp) at half
        resolution, upsampled once per frame."""
        up = self.upsamplers[algo]
        if (algo, which) not in self._upsampled:
            src = {
                "filtered": self.filters[algo].ao,
                "raw": self.ao_passes[algo].ao,
                "spp": self.ao_passes[algo].spp,
            }[which]
            previous = self.ctx.fbo
            _, _, lo_info, _, _, full_info = self._inputs
            up.run(
                which,
                src,
                self.downsample.z,
                self.gbuffer.z,
                self.gbuffer.normal,
                self.params,
                lo_info,
                full_info,
                sky_value=0.0 if which == "spp" else 1.0,
                nearest=which == "spp",
            )
            _rebind(previous)
            self._upsampled.add((algo, which))
        return up.texture(which)

    def _output(self, algo: str, which: str):
        """The full-resolution texture of ``algo``'s output ``which`` for the last frame."""
        if self.half and self.frame is not None and algo in self.frame.algos:
            return self._upsample(algo, which)
        return {
            "filtered": self.filters[algo].ao,
            "raw": self.ao_passes[algo].ao,
            "spp": self.ao_passes[algo].spp,
        }[which]

    # -- read-back (row 0 = top of the image, as in the PNGs) ----------------------------
    def _crop(self, a: np.ndarray, crop: bool) -> np.ndarray:
        a = a[::-1]
        if crop and self.guard:
            g = self.guard
            a = a[g:-g, g:-g]
        return np.ascontiguousarray(a)

    def _rendered(self, algo: str) -> None:
        """Refuse to read an algorithm's targets that the last frame did not fill."""
        if algo not in ALGOS:
            raise ValueError(f"algo = {algo!r}: must be one of {', '.join(ALGOS)}")
        if algo == PRIMARY.name and (self.frame is None or algo in self.frame.algos):
            return  # (a test may fill the primary method's targets by hand)
        if self.frame is None or algo not in self.frame.algos:
            ran = "no frame yet" if self.frame is None else f"the last frame ran {self.frame.algos}"
            raise RuntimeError(
                f"no {algo} output: {ran}; render(camera, algos=(..., {algo!r})) first"
            )

    def read_ao(self, which: str = "filtered", crop: bool = True, algo: str = PRIMARY.name):
        """(h, w) float32 A in [0, 1] of ``algo``; ``which`` = raw | filtered."""
        self._rendered(algo)
        if which not in ("raw", "filtered"):
            raise ValueError(f"which = {which!r}: must be raw or filtered")
        return self._crop(read_float(self._output(algo, which))[..., 0], crop)

    def read_spp(self, crop: bool = True, algo: str = PRIMARY.name) -> np.ndarray:
        """(h, w) float32 samples taken per pixel by ``algo``."""
        self._rendered(algo)
        return self._crop(read_float(self._output(algo, "spp"))[..., 0], crop)

    def read_gbuffer(self, crop: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Camera-space (h, w, 4) position and normal, float32; w = 1 on geometry (z ≠ 0),
        position and normal 0 on sky. The G-buffer holds only z and the octahedral normal:
        the points are rebuilt from z on the CPU with the shaders' formula, and the normals
        decoded from the same bits (app/passes/camera_space.py), so they are what the
        shaders see."""
        pos, nrm = self.gbuffer.camera_space()
        return self._crop(pos, crop), self._crop(nrm, crop)

    def io_words_per_pixel(self) -> dict[str, float]:
        """For each pass of the last frame (the keys of its ``times_ms``, :func:`pass_names`),
        the mean number of 32-bit words it read plus wrote per output pixel, counted from the
        formats and the fetches its shader does (each pass module's ``io_words``): the AO
        passes from the samples per pixel they took, the filter from the taps on the frame.
        The G-buffer counts its three words written per covered pixel at one layer (no
        overdraw, clear or vertex fetch). Read back from the targets: call outside timing."""
        if self.frame is None:
            raise RuntimeError("render() a frame before counting its IO")
        z_in, _, _, _, _, _ = self._inputs
        z_full = read_float(self.gbuffer.z)[..., 0]
        with np.errstate(invalid="ignore"):
            covered = float(np.mean(z_full != 0))
        out = {"gbuffer": GBufferPass.IO_WORDS * covered}
        if self.half:
            out["downsample"] = downsample_io_words(self.full_size)
        z_ao = read_float(z_in)[..., 0]
        for a in self.frame.algos:
            ao = self.ao_passes[a]
            out[f"{a}.ao"] = ao.io_words(z_ao, read_float(ao.spp)[..., 0])
            out[f"{a}.filter"] = bilateral.io_words(read_float(ao.ao)[..., 1], self.params)
            if self.half:
                out[f"{a}.upsample"] = upsample_io_words(z_full)
        return out

    def floor_steps(self) -> dict[str, tuple]:
        """For each AO and filter pass of the last frame, ``(run, floor)``: two callables that
        run the pass again on the same inputs, and its FETCH_ONLY floor (the same fetches and
        writes without the arithmetic, into targets of its own), for ``aostudio bench
        --floor``. Neither is timed here; each leaves the caller's framebuffer bound."""
        if self.frame is None:
            raise RuntimeError("render() a frame before timing its floors")
        z, normal, info, scale, px, _ = self._inputs
        p = self.params
        out: dict[str, tuple] = {}

        def bound(fn):
            def call():
                previous = self.ctx.fbo
                fn()
                _rebind(previous)

            return call

        for a in self.frame.algos:
            ao, filt = self.ao_passes[a], self.filters[a]
            out[f"{a}.ao"] = (
                bound(lambda ao=ao: ao.run(z, normal, p, scale, info, px)),
                bound(lambda ao=ao: ao.run(z, normal, p, scale, info, px, fetch_only=True)),
            )
            out[f"{a}.filter"] = (
                bound(lambda ao=ao, f=filt: f.run(ao.ao, normal, p, info)),
                bound(lambda ao=ao, f=filt: f.run(ao.ao, normal, p, info, fetch_only=True)),
            )
        return out

    def view_size(self, view: str) -> tuple[int, int]:
        """(w, h) of a view's image: the render size, or with the guard band for ``full``."""
        return self.full_size if view == "full" else self.size

    def image(self, view: str, algo: str = PRIMARY.name, target=None) -> np.ndarray | None:
        """(h, w, 3) uint8 sRGB of one view of the last frame (``full`` keeps the guard);
        raw, filtered, lit and full show ``algo``'s AO (lod: only a method with ``lod_view``).

        ``target``: a caller-owned RGBA8 framebuffer of :meth:`view_size` to composite into on
        the GPU instead; nothing is read back and None is returned (the GUI's views)."""
        if view not in VIEWS:
            raise ValueError(f"unknown view {view!r}; valid: {', '.join(VIEWS)}")
        if self.frame is None:
            raise RuntimeError("render() a frame before asking for its image")
        _check_lod(view, algo)
        previous = self.ctx.fbo
        img = self.composite.run(view, target=target, **self._composite_inputs(algo))
        _rebind(previous)
        return img

    def _composite_inputs(self, algo: str) -> dict:
        """What the composite pass reads of the last frame for ``algo``'s views."""
        self._rendered(algo)
        g = self.gbuffer
        return {
            "ao_raw": self._output(algo, "raw"),
            "ao_filtered": self._output(algo, "filtered"),
            "z": g.z,
            "normal": g.normal,
            "spp": self._output(algo, "spp"),
            "guard": self.guard,
            "camera_to_world": self.frame.view[:3, :3].T,
            "params": self.params,
            "env_key": self._gbuffer_serial,
        }

    def images(self, views, textures, algo: str = PRIMARY.name) -> None:
        """Composite several views of the last frame of one size (not ``full``) in one pass,
        each into its caller-owned RGBA8 texture (the GUI's views; CompositePass.run_views):
        the same images as :meth:`image` gives one by one."""
        for view in views:
            if view not in VIEWS or view == "full":
                raise ValueError(f"view {view!r}: one of {', '.join(VIEWS)} but full")
        if self.frame is None:
            raise RuntimeError("render() a frame before asking for its images")
        for view in views:
            _check_lod(view, algo)
        previous = self.ctx.fbo
        self.composite.run_views(views, textures, **self._composite_inputs(algo))
        _rebind(previous)

    def release(self) -> None:
        # Park the context on a framebuffer that outlives us: moderngl re-binds the bound
        # framebuffer after creating the next one, a GL error if that one was deleted.
        _parking_framebuffer(self.ctx).use()
        for p in (
            self.gbuffer,
            *self.ao_passes.values(),
            *self.filters.values(),
            self.composite,
            self.downsample,
            *self.upsamplers.values(),
        ):
            p.release()
        self.buffers.release()


def _parking_framebuffer(ctx: moderngl.Context) -> moderngl.Framebuffer:
    if not isinstance(ctx.extra, dict):
        ctx.extra = {}
    fbo = ctx.extra.get("aostudio.parking")
    if fbo is None:
        fbo = ctx.extra["aostudio.parking"] = ctx.simple_framebuffer((1, 1))
    return fbo


def _rebind(fbo) -> None:
    """Bind the caller's framebuffer again, unless it was released meanwhile."""
    if fbo is not None and not isinstance(fbo.mglo, moderngl.InvalidObject):
        fbo.use()
