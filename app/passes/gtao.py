"""GTAO pass (Jimenez, Wu, Pesce, Jarabo 2016; Intel's XeGTAO; docs/algorithms.md §4b).

Same contract as the Alchemy pass: ``ao`` (RG32F: A in [0, 1], camera-space z, 0 for sky) and
``spp`` (R32F: taps taken, slices × 2 sides × steps), so the shared bilateral filter runs on
it unchanged.
"""

from __future__ import annotations

from app.passes import hbao
from app.passes.targets import AOPass

# The falloff range f is at least this (× R) in the shader: f = 0 is a hard edge at R, and
# 1/(f·R) must stay finite (R ≥ 1e-12 m: 1/(1e-6·1e-12) = 1e18, inside float32).
MIN_FALLOFF = 1e-6


def defines(params) -> dict:
    return {"GTAO_SLICES": params["gtao_slices"], "GTAO_STEPS": params["gtao_steps"]}


def uniforms(
    params,
    proj_scale: float,
    size: tuple[int, int],
    proj_info,
    px_scale: float = 1.0,
    rotation: float = 0.0,
) -> dict:
    """Every uniform of gtao.frag from the parameter table, in one place. ``px_scale`` =
    output height / 720 converts the table's "px at 720p" radius to this frame's pixels."""
    R = float(params["gtao_R"])
    f = max(float(params["gtao_falloff"]), MIN_FALLOFF)
    return {
        **hbao.march_uniforms(
            R, params["gtao_max_radius_px"], proj_scale, size, proj_info, px_scale, rotation
        ),
        "u_falloff_mul": 1.0 / (f * R),
        "u_thickness": float(params["gtao_thickness"]),
        "u_contrast": float(params["gtao_contrast"]),
    }


class GTAOPass(AOPass):
    """GTAO (docs/algorithms.md §4b): ``ao`` = (A, z), ``spp`` = taps taken."""

    fragment = "gtao.frag"
    rotation = 0.0  # φ₀ (rad), added to every pixel's slice angle (Pipeline.render)

    def defines(self, params) -> dict:
        return defines(params)

    def uniforms(self, params, proj_scale: float, proj_info, px_scale: float) -> dict:
        return uniforms(params, proj_scale, self.size, proj_info, px_scale, rotation=self.rotation)

    # The same words as HBAO's march: z_C everywhere; where it samples, n̂ and one z per tap
    # (those off the frame counted, though not fetched); writes (A, z) and spp.
    io_words = staticmethod(hbao.io_words)
