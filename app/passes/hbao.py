"""HBAO pass (Bavoil, Sainz, Dimitrov 2008; NVIDIA's HBAO shader; docs/algorithms.md §4).

Same contract as the Alchemy pass: ``ao`` (RG32F: A in [0, 1], camera-space z, 0 for sky) and
``spp`` (R32F: samples marched), so the shared bilateral filter runs on it unchanged.
"""

from __future__ import annotations

import math

from app.passes.targets import AOPass


def defines(params) -> dict:
    return {"HBAO_DIRECTIONS": params["hbao_directions"], "HBAO_STEPS": params["hbao_steps"]}


def uniforms(
    params, proj_scale: float, size: tuple[int, int], proj_info, px_scale: float = 1.0
) -> dict:
    """Every uniform of hbao.frag from the parameter table, in one place. ``px_scale`` =
    output height / 720 converts the table's "px at 720p" radius to this frame's pixels."""
    R = float(params["hbao_R"])
    return {
        "u_size_px": tuple(size),
        "u_proj_info": tuple(proj_info),
        "u_proj_scale": float(proj_scale),
        "u_R": R,
        "u_inv_R2": 1.0 / (R * R),
        "u_angle_bias_rad": math.radians(params["hbao_angle_bias"]),
        "u_attenuation": float(params["hbao_attenuation"]),
        "u_contrast": float(params["hbao_contrast"]),
        "u_max_radius_px": float(params["hbao_max_radius_px"]) * px_scale,
    }


class HBAOPass(AOPass):
    """HBAO (docs/algorithms.md §4): ``ao`` = (A, z), ``spp`` = samples marched."""

    fragment = "hbao.frag"

    def defines(self, params) -> dict:
        return defines(params)

    def uniforms(self, params, proj_scale: float, proj_info, px_scale: float) -> dict:
        return uniforms(params, proj_scale, self.size, proj_info, px_scale)
