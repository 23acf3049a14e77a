"""Separable cross-bilateral reconstruction (docs/algorithms.md §2): horizontal, then vertical."""

from __future__ import annotations

import moderngl
import numpy as np

from app.derived import gauss_weights
from app.gl.programs import ProgramCache
from app.gl.shader_source import array_literal
from app.passes.camera_space import pixel_ray
from app.passes.targets import FullscreenPass, float_texture


def defines(params) -> dict:
    """FILTER_RADIUS, FILTER_NORMALS (w_n: a define, see its table entry) and FILTER_GAUSS,
    the weights g_s(t) of that radius (a constant array: see shader_source.array_literal)."""
    return {
        "FILTER_RADIUS": params["filter_radius"],
        "FILTER_NORMALS": int(bool(params["filter_normals"])),
        "FILTER_GAUSS": array_literal(gauss_weights(params["filter_radius"])),
    }


def uniforms(params, size, axis, proj_info) -> dict:
    return {
        "u_size_px": tuple(size),
        "u_ray": pixel_ray(proj_info, size),
        "u_axis": axis,
        "u_step": int(params["filter_step"]),
        "u_edge_sharpness": float(params["edge_sharpness"]),
    }


def taps_on_frame(length: int, radius: int, step: int) -> np.ndarray:
    """(length,) number of taps t = ±1..±R at p + t·h that fall inside [0, length)."""
    p = np.arange(length)[:, None]
    t = np.concatenate([np.arange(-radius, 0), np.arange(1, radius + 1)])[None, :] * step
    q = p + t
    return ((q >= 0) & (q < length)).sum(1)


def io_words(z: np.ndarray, params) -> float:
    """Mean 32-bit words read and written per pixel by both axes of bilateral.frag, from the
    (h, w) z of the AO target it filters (0 sky): per axis the centre (a, z) (2) and the
    written (A, z) (2) everywhere; on geometry (z finite, < 0, and R > 0) the octahedral n̂_C
    (1) and (a, z) per tap on the frame (2), + 1 for n̂_t with filter_normals."""
    z = np.asarray(z)
    h, w = z.shape
    R, step = int(params["filter_radius"]), int(params["filter_step"])
    with np.errstate(invalid="ignore"):
        geometry = (z < 0) & np.isfinite(z) & (R > 0)
    per_tap = 2 + int(bool(params["filter_normals"]))
    total = 0.0
    for taps in (taps_on_frame(w, R, step)[None, :], taps_on_frame(h, R, step)[:, None]):
        total += float(np.mean(4.0 + geometry * (1.0 + per_tap * taps)))
    return total


class BilateralPass:
    """Output ``ao`` (RG32F: filtered A, z): after H then V. ``run(..., fetch_only=True)`` runs
    the FETCH_ONLY floor (the same fetches and writes, no weights) into targets of its own."""

    def __init__(self, ctx: moderngl.Context, programs: ProgramCache):
        self.ctx = ctx
        self.programs = programs
        self.quad = FullscreenPass(ctx)
        self.size = (0, 0)
        self.tmp = self.ao = self.fbo_h = self.fbo_v = None
        self._floor = None

    def resize(self, size) -> None:
        if size == self.size:
            return
        self.release()
        self.size = size
        self.tmp = float_texture(self.ctx, size, 2)
        self.ao = float_texture(self.ctx, size, 2)
        self.fbo_h = self.ctx.framebuffer([self.tmp])
        self.fbo_v = self.ctx.framebuffer([self.ao])

    def program(self, params, fetch_only: bool = False):
        defs = defines(params)
        if fetch_only:
            defs["FETCH_ONLY"] = 1
        return self.programs.get("fullscreen.vert", "bilateral.frag", defs)

    def _targets(self, fetch_only: bool):
        if not fetch_only:
            return self.tmp, self.fbo_h, self.fbo_v
        if self._floor is None:
            tmp, out = float_texture(self.ctx, self.size, 2), float_texture(self.ctx, self.size, 2)
            self._floor = (tmp, out, self.ctx.framebuffer([tmp]), self.ctx.framebuffer([out]))
        tmp, _, fbo_h, fbo_v = self._floor
        return tmp, fbo_h, fbo_v

    def run(self, ao_in, normal, params, proj_info, finish=None, fetch_only=False) -> None:
        """``ao_in``: the AO pass's (A, z); ``normal``: the G-buffer's octahedral normals at
        this size. ``finish`` (optional callable) runs between H and V, for per-axis timing;
        ``fetch_only``: run the IO floor instead."""
        prog = self.program(params, fetch_only)
        tmp, fbo_h, fbo_v = self._targets(fetch_only)
        normal.use(1)
        for src, fbo, axis in ((ao_in, fbo_h, (1, 0)), (tmp, fbo_v, (0, 1))):
            src.use(0)
            prog.set(
                {
                    "t_ao": 0,
                    "t_normal": 1,
                    **uniforms(params, self.size, axis, proj_info),
                }
            )
            fbo.use()
            self.quad.draw(prog.program)
            if finish is not None and axis == (1, 0):
                finish()

    def release(self) -> None:
        for obj in (self.fbo_h, self.fbo_v, self.tmp, self.ao, *(self._floor or ())):
            if obj is not None:
                obj.release()
        self.tmp = self.ao = self.fbo_h = self.fbo_v = self._floor = None
        self.size = (0, 0)
