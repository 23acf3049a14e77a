"""Render targets: float and 16-bit normalised textures read with texelFetch (nearest,
clamped)."""

from __future__ import annotations

import math

import moderngl
import numpy as np

from app.passes.camera_space import pixel_ray


def float_texture(ctx: moderngl.Context, size: tuple[int, int], components: int):
    tex = ctx.texture(size, components, dtype="f4")
    tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
    tex.repeat_x = tex.repeat_y = False
    return tex


def normal_texture(ctx: moderngl.Context, size: tuple[int, int]):
    """RG16 UNORM: an octahedral normal in one 32-bit word (shaders/lib/normal.glsl). RG16 is
    a colour-renderable format every GL 3.3 driver must offer (RG16_SNORM need not be)."""
    tex = ctx.texture(size, 2, dtype="nu2")
    tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
    tex.repeat_x = tex.repeat_y = False
    return tex


def read_normal(tex: moderngl.Texture) -> np.ndarray:
    """(h, w, 2) float32 stored values k/65535 in [0, 1] of an RG16 target, GL order."""
    w, h = tex.size
    k = np.frombuffer(tex.read(), dtype=np.uint16).reshape(h, w, 2)
    return (k.astype(np.float32) / np.float32(65535.0)).astype(np.float32)


def read_float(tex: moderngl.Texture) -> np.ndarray:
    """(h, w, c) float32, row 0 = bottom (GL order); flip for image order."""
    w, h = tex.size
    data = np.frombuffer(tex.read(), dtype=np.float32)
    return data.reshape(h, w, tex.components)


def noise_uniforms(params, frame: int) -> dict:
    """u_frame and u_noise_step (rad per frame) of shaders/lib/noise.glsl: the pattern turns
    by ``noise_step`` degrees a frame when ``noise = rotated``, else stays fixed (step 0)."""
    step = math.radians(params["noise_step"]) if params["noise"] == "rotated" else 0.0
    return {"u_frame": max(0, int(frame)), "u_noise_step": float(step)}


class FullscreenPass:
    """Draws one triangle over the viewport from an empty vertex array."""

    def __init__(self, ctx: moderngl.Context):
        self.ctx = ctx
        self._vaos: dict[int, moderngl.VertexArray] = {}

    def draw(self, program: moderngl.Program) -> None:
        vao = self._vaos.get(program.glo)
        if vao is None:
            vao = self.ctx.vertex_array(program, [])
            self._vaos[program.glo] = vao
        vao.render(moderngl.TRIANGLES, vertices=3)

    def release_vaos(self) -> None:
        for vao in self._vaos.values():
            vao.release()
        self._vaos.clear()


class AOPass:
    """An AO estimator pass over the G-buffer (z and octahedral normal). Outputs ``ao``
    (RG32F: A in [0, 1] and the camera-space z, 0 for sky, which the bilateral filter reads)
    and ``spp`` (R32F: samples taken per pixel). Subclasses name their ``fragment`` shader and
    supply ``defines``, ``uniforms`` from the parameter table and ``io_words``.

    ``run(..., fetch_only=True)`` runs the shader's FETCH_ONLY variant, the IO floor: the same
    fetches and writes without the estimator, into targets of its own (``floor_ao``,
    ``floor_spp``) so the real outputs stay as they are."""

    fragment = ""
    frame = 0  # the frame's index along a camera path (Pipeline.render's ``frame``)

    def __init__(self, ctx: moderngl.Context, programs):
        self.ctx = ctx
        self.programs = programs
        self.quad = FullscreenPass(ctx)
        self.size = (0, 0)
        self.ao = self.spp = self.fbo = None
        self._floor = None

    def defines(self, params) -> dict:
        raise NotImplementedError

    @staticmethod
    def io_words(z: np.ndarray, spp: np.ndarray) -> float:
        """Mean 32-bit words read and written per output pixel, from the input z (0 sky) and
        the samples-per-pixel output of one run, both at the pass's size."""
        raise NotImplementedError

    def uniforms(self, params, proj_scale: float, proj_info, px_scale: float) -> dict:
        raise NotImplementedError

    def resize(self, size: tuple[int, int]) -> None:
        if size == self.size:
            return
        self.release()
        self.size = size
        self.ao = float_texture(self.ctx, size, 2)
        self.spp = float_texture(self.ctx, size, 1)
        self.fbo = self.ctx.framebuffer([self.ao, self.spp])

    def program(self, params, fetch_only: bool = False):
        defines = self.defines(params)
        if fetch_only:
            defines = {**defines, "FETCH_ONLY": 1}
        return self.programs.get("fullscreen.vert", self.fragment, defines)

    def floor_targets(self):
        """(ao, spp, fbo) of the FETCH_ONLY floor, made on first use."""
        if self._floor is None:
            ao = float_texture(self.ctx, self.size, 2)
            spp = float_texture(self.ctx, self.size, 1)
            self._floor = (ao, spp, self.ctx.framebuffer([ao, spp]))
        return self._floor

    def run(
        self,
        z,
        normal,
        params,
        proj_scale: float,
        proj_info,
        px_scale=1.0,
        fetch_only: bool = False,
    ) -> None:
        """``z``, ``normal``: the G-buffer's targets at this pass's size; ``proj_scale``: px
        per m at unit distance; ``proj_info``: lib/depth.glsl's; ``px_scale``: output height /
        720 for the "px at 720p" parameters; ``fetch_only``: run the IO floor instead."""
        prog = self.program(params, fetch_only)
        z.use(0)
        normal.use(1)
        values = self.uniforms(params, proj_scale, proj_info, px_scale)
        values["u_ray"] = pixel_ray(proj_info, self.size)
        # The pattern's turn over time (shaders/lib/noise.glsl), for a pass whose shader has it.
        values.update(
            {k: v for k, v in noise_uniforms(params, self.frame).items() if k in prog.declared}
        )
        prog.set({"t_z": 0, "t_normal": 1, **values})
        (self.floor_targets()[2] if fetch_only else self.fbo).use()
        self.quad.draw(prog.program)

    def release(self) -> None:
        for obj in (self.fbo, self.ao, self.spp, *(self._floor or ())):
            if obj is not None:
                obj.release()
        self.ao = self.spp = self.fbo = self._floor = None
        self.size = (0, 0)
