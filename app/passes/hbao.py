"""HBAO pass (Bavoil, Sainz, Dimitrov 2008; NVIDIA's HBAO shader; docs/algorithms.md §4).

Same contract as the Alchemy pass: ``ao`` (RG32F: A in [0, 1], camera-space z, 0 for sky) and
``spp`` (R32F: samples marched), so the shared bilateral filter runs on it unchanged.
"""

from __future__ import annotations

import math

import numpy as np

from app.passes.camera_space import pixel_ray
from app.passes.targets import AOPass


def defines(params) -> dict:
    return {"HBAO_DIRECTIONS": params["hbao_directions"], "HBAO_STEPS": params["hbao_steps"]}


def uniforms(
    params,
    proj_scale: float,
    size: tuple[int, int],
    proj_info,
    px_scale: float = 1.0,
    rotation: float = 0.0,
) -> dict:
    """Every uniform of hbao.frag from the parameter table, in one place. ``px_scale`` =
    output height / 720 converts the table's "px at 720p" radius to this frame's pixels."""
    R = float(params["hbao_R"])
    return {
        **march_uniforms(
            R, params["hbao_max_radius_px"], proj_scale, size, proj_info, px_scale, rotation
        ),
        "u_inv_R2": 1.0 / (R * R),
        "u_angle_bias_rad": math.radians(params["hbao_angle_bias"]),
        "u_attenuation": float(params["hbao_attenuation"]),
        "u_contrast": float(params["hbao_contrast"]),
    }


def march_uniforms(
    R: float, max_radius_px, proj_scale: float, size, proj_info, px_scale: float, rotation: float
) -> dict:
    """The uniforms of a march in screen space out to the world radius ``R`` (hbao.frag, and
    gtao.frag, which marches the same way): the frame, its pixel ray and projection, R, the
    table's radius clamp (px at 720p) in this frame's pixels, the frame's rotation φ₀."""
    return {
        "u_size_px": tuple(size),
        "u_proj_info": tuple(proj_info),
        "u_ray": pixel_ray(proj_info, size),
        "u_proj_scale": float(proj_scale),
        "u_R": float(R),
        "u_max_radius_px": float(max_radius_px) * px_scale,
        "u_rotation": float(rotation),  # φ₀ (rad): a frame's offset (Pipeline.render)
        "u_no_unroll": 0,  # the loop's bound hidden from the compiler (see the shader)
    }


def io_words(z: np.ndarray, spp: np.ndarray) -> float:
    """Mean 32-bit words read and written per pixel by hbao.frag, from its input z and its
    samples-per-pixel output: z_C (1) everywhere; where it marches (spp > 0) the octahedral n̂
    (1) and one z per step (spp); writes (A, z) and spp (3). Steps off the frame are counted
    though not fetched (only in the guard band's edge)."""
    spp = np.asarray(spp, np.float64)
    return float(np.mean(1.0 + (spp > 0) + spp + 3.0))


class HBAOPass(AOPass):
    """HBAO (docs/algorithms.md §4): ``ao`` = (A, z), ``spp`` = samples marched."""

    fragment = "hbao.frag"
    rotation = 0.0  # φ₀ (rad), added to every pixel's rotation: a frame's offset (Pipeline.render)

    def defines(self, params) -> dict:
        return defines(params)

    def uniforms(self, params, proj_scale: float, proj_info, px_scale: float) -> dict:
        return uniforms(params, proj_scale, self.size, proj_info, px_scale, rotation=self.rotation)

    io_words = staticmethod(io_words)
