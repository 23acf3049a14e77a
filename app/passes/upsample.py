"""AO at half resolution (``ao_scale = 0.5``): a half-size G-buffer copy, and the depth-aware
upsample of the half-resolution AO back to full resolution.

- :class:`DownsamplePass` (``shaders/downsample.frag``): one full-resolution texel per 2×2
  block, nearest and farthest on a checkerboard; its normal copied, its point slid along its
  tangent plane onto the half-resolution pixel's centre ray (``z``: R32F, ``normal``: RG16
  octahedral, at :func:`half_size`: the G-buffer's own layout).
- :class:`UpsamplePass` (``shaders/upsample.frag``): joint bilateral upsample of a
  half-resolution value (its ``.r``) with the full-resolution G-buffer: bilinear weights times
  the bilateral filter's plane weight; RG32F outputs (value, full-resolution z) like the AO and
  filter targets, one per name (``filtered``, ``raw``, ``spp``).

Half-resolution pixel i covers full-resolution pixels 2i and 2i + 1 exactly; when the full
frame has an odd side the half frame reaches one full pixel past it, and
:func:`half_proj_info` widens the projection to match, so every shader's pixel ↔ camera-space
mapping (lib/depth.glsl) holds at half resolution unchanged.
"""

from __future__ import annotations

import moderngl
import numpy as np

from app.gl.programs import ProgramCache
from app.passes.camera_space import camera_space, pixel_ray
from app.passes.targets import (
    FullscreenPass,
    float_texture,
    normal_texture,
    read_float,
    read_normal,
)


def half_size(full: tuple[int, int]) -> tuple[int, int]:
    """ceil(W/2) × ceil(H/2): the half-resolution target for a full target of ``full`` px."""
    return ((int(full[0]) + 1) // 2, (int(full[1]) + 1) // 2)


def half_proj_info(info, full: tuple[int, int]) -> tuple[float, float, float, float]:
    """proj_info (lib/depth.glsl) of the half-resolution frame: it spans 2·half_size full
    pixels, a = 2·w_half/w_full ≥ 1 times the full frame's NDC width (likewise b for y), so
    ndc_full = a·(ndc_half + 1) − 1 and (P00, P11, P20, P21) → (P00/a, P11/b, (P20 + a − 1)/a,
    (P21 + b − 1)/b)."""
    hw, hh = half_size(full)
    a = 2.0 * hw / full[0]
    b = 2.0 * hh / full[1]
    p00, p11, p20, p21 = (float(x) for x in info)
    return (p00 / a, p11 / b, (p20 + a - 1.0) / a, (p21 + b - 1.0) / b)


def downsample_io_words(full: tuple[int, int]) -> float:
    """Mean 32-bit words per half-resolution pixel of downsample.frag for a full frame of
    ``full`` (W, H): the z of each full-resolution texel of its 2×2 block on the frame (4, fewer
    past an odd edge), the chosen normal (1), and the z and normal written (2)."""
    hw, hh = half_size(full)
    cols = np.minimum(2, full[0] - 2 * np.arange(hw))
    rows = np.minimum(2, full[1] - 2 * np.arange(hh))
    return float(np.mean(rows[:, None] * cols[None, :]) + 3.0)


def upsample_io_words(z: np.ndarray) -> float:
    """Mean 32-bit words per full-resolution pixel of upsample.frag (blend mode) from the
    full-resolution z: z (1) everywhere; on geometry n̂ (1) and z (1) and the value (2) of each
    of the 2×2; written (value, z) (2). The fallback's 10 more z and 1 more value on pixels
    that no neighbour matched are not counted (a bound from below)."""
    z = np.asarray(z)
    with np.errstate(invalid="ignore"):
        geometry = (z < 0) & np.isfinite(z)
    return float(np.mean(3.0 + geometry * 13.0))


class DownsamplePass:
    """Outputs ``z`` (R32F) and ``normal`` (RG16 octahedral), half size: the checkerboard
    copy, in the G-buffer's layout."""

    def __init__(self, ctx: moderngl.Context, programs: ProgramCache):
        self.ctx = ctx
        self.programs = programs
        self.quad = FullscreenPass(ctx)
        self.size = (0, 0)
        self.z = self.normal = self.fbo = None
        self.proj_info: tuple[float, float, float, float] | None = None  # of the last run

    def resize(self, size: tuple[int, int]) -> None:
        if size == self.size:
            return
        self.release()
        self.size = size
        self.z = float_texture(self.ctx, size, 1)
        self.normal = normal_texture(self.ctx, size)
        self.fbo = self.ctx.framebuffer([self.z, self.normal])

    def run(self, z, normal, full_proj_info, proj_info) -> None:
        """``z``, ``normal``: the full-resolution G-buffer; ``full_proj_info``: its frame's
        projection terms; ``proj_info``: the half-resolution frame's (:func:`half_proj_info`)."""
        prog = self.programs.get("fullscreen.vert", "downsample.frag")
        z.use(0)
        normal.use(1)
        self.proj_info = tuple(proj_info)
        prog.set(
            {
                "t_z": 0,
                "t_normal": 1,
                "u_full_size_px": tuple(z.size),
                "u_full_ray": pixel_ray(full_proj_info, z.size),
                "u_ray": pixel_ray(proj_info, self.size),
            }
        )
        self.fbo.use()
        self.quad.draw(prog.program)

    def camera_space(self) -> tuple[np.ndarray, np.ndarray]:
        """(h, w, 4) float32 camera-space position and normal of the copy, GL rows, rebuilt
        as the shaders rebuild them (app/passes/camera_space.py); w = 1 on geometry."""
        if self.proj_info is None:
            raise RuntimeError("run the downsample before reading camera-space points")
        return camera_space(read_float(self.z)[..., 0], read_normal(self.normal), self.proj_info)

    def release(self) -> None:
        for obj in (self.fbo, self.z, self.normal):
            if obj is not None:
                obj.release()
        self.z = self.normal = self.fbo = None
        self.size = (0, 0)


class UpsamplePass:
    """Full-size RG32F outputs (value, z), one per name, made on first use."""

    def __init__(self, ctx: moderngl.Context, programs: ProgramCache):
        self.ctx = ctx
        self.programs = programs
        self.quad = FullscreenPass(ctx)
        self.size = (0, 0)
        self.targets: dict[str, tuple[moderngl.Texture, moderngl.Framebuffer]] = {}

    def resize(self, size: tuple[int, int]) -> None:
        if size == self.size:
            return
        self.release()
        self.size = size

    def texture(self, name: str) -> moderngl.Texture:
        if name not in self.targets:
            tex = float_texture(self.ctx, self.size, 2)
            self.targets[name] = (tex, self.ctx.framebuffer([tex]))
        return self.targets[name][0]

    def run(
        self,
        name: str,
        value,
        z_lo,
        z,
        normal,
        params,
        lo_proj_info,
        proj_info,
        sky_value: float = 1.0,
        nearest: bool = False,
    ) -> moderngl.Texture:
        """Upsample ``value`` (half size, .r) into the output ``name``; returns that texture.
        ``z_lo``: the half-resolution z (DownsamplePass), ``z`` and ``normal``: the full
        G-buffer; ``lo_proj_info``, ``proj_info``: the two frames' projection terms."""
        tex = self.texture(name)
        prog = self.programs.get("fullscreen.vert", "upsample.frag")
        for unit, t in enumerate((value, z_lo, z, normal)):
            t.use(unit)
        prog.set(
            {
                "t_value": 0,
                "t_z_lo": 1,
                "t_z": 2,
                "t_normal": 3,
                "u_lo_size_px": tuple(z_lo.size),
                "u_lo_ray": pixel_ray(lo_proj_info, z_lo.size),
                "u_ray": pixel_ray(proj_info, z.size),
                "u_edge_sharpness": float(params["edge_sharpness"]),
                "u_sky_value": float(sky_value),
                "u_mode": int(bool(nearest)),
            }
        )
        self.targets[name][1].use()
        self.quad.draw(prog.program)
        return tex

    def release(self) -> None:
        for tex, fbo in self.targets.values():
            fbo.release()
            tex.release()
        self.targets.clear()
        self.size = (0, 0)
