"""Separable cross-bilateral reconstruction (docs/algorithms.md §2): horizontal, then vertical."""

from __future__ import annotations

import moderngl

from app.derived import gauss_weights
from app.gl.programs import ProgramCache
from app.passes.targets import FullscreenPass, float_texture


def defines(params) -> dict:
    return {"FILTER_RADIUS": params["filter_radius"]}


def uniforms(params, size, axis, proj_info) -> dict:
    return {
        "u_size_px": tuple(size),
        "u_proj_info": tuple(proj_info),
        "u_axis": axis,
        "u_step": int(params["filter_step"]),
        "u_edge_sharpness": float(params["edge_sharpness"]),
        "u_filter_normals": bool(params["filter_normals"]),
        "u_gauss": gauss_weights(params["filter_radius"]),
    }


class BilateralPass:
    """Output ``ao`` (RG32F: filtered A, z): after H then V."""

    def __init__(self, ctx: moderngl.Context, programs: ProgramCache):
        self.ctx = ctx
        self.programs = programs
        self.quad = FullscreenPass(ctx)
        self.size = (0, 0)
        self.tmp = self.ao = self.fbo_h = self.fbo_v = None

    def resize(self, size) -> None:
        if size == self.size:
            return
        self.release()
        self.size = size
        self.tmp = float_texture(self.ctx, size, 2)
        self.ao = float_texture(self.ctx, size, 2)
        self.fbo_h = self.ctx.framebuffer([self.tmp])
        self.fbo_v = self.ctx.framebuffer([self.ao])

    def program(self, params):
        return self.programs.get("fullscreen.vert", "bilateral.frag", defines(params))

    def run(self, ao_in, position, normal, params, proj_info, finish=None) -> None:
        """``finish`` (optional callable) runs between H and V, for per-axis timing."""
        prog = self.program(params)
        position.use(1)
        normal.use(2)
        for src, fbo, axis in ((ao_in, self.fbo_h, (1, 0)), (self.tmp, self.fbo_v, (0, 1))):
            src.use(0)
            prog.set(
                {
                    "t_ao": 0,
                    "t_position": 1,
                    "t_normal": 2,
                    **uniforms(params, self.size, axis, proj_info),
                }
            )
            fbo.use()
            self.quad.draw(prog.program)
            if finish is not None and axis == (1, 0):
                finish()

    def release(self) -> None:
        for obj in (self.fbo_h, self.fbo_v, self.tmp, self.ao):
            if obj is not None:
                obj.release()
        self.tmp = self.ao = self.fbo_h = self.fbo_v = None
        self.size = (0, 0)
