"""Alchemy AO pass: the raw estimate A and the samples taken per pixel (shader LOD)."""

from __future__ import annotations

import numpy as np

from app.derived import spiral_steps
from app.passes.targets import AOPass


def defines(params) -> dict:
    """The table's defines (RADIUS_CUTOFF among them), and K_IS_ONE: alchemy.frag's variant
    without the pow when k = 1 (llvmpipe runs both sides of a uniform branch; the value of A
    is the same)."""
    return {
        "SAMPLES": params["s"],
        "MAX_BANDS": params["max_bands"],
        "LOD": int(params["lod"]),
        "RADIUS_CUTOFF": int(bool(params["radius_cutoff"])),
        "K_IS_ONE": int(float(params["k"]) == 1.0),
    }


def uniforms(
    params, proj_scale: float, size: tuple[int, int], px_scale: float = 1.0, rotation: float = 0.0
) -> dict:
    """Every uniform of alchemy.frag from the parameter table, in one place (the pixel ray,
    ``u_ray``, comes from the frame: AOPass.run). ``px_scale`` = output height / 720 converts
    the table's "px at 720p" radii to this frame's pixels."""
    return {
        "u_size_px": tuple(size),
        "u_sigma": float(params["sigma"]),
        "u_k": float(params["k"]),
        "u_beta": float(params["beta"]),
        "u_epsilon": float(params["epsilon"]),
        "u_r": float(params["r"]),
        "u_proj_scale": float(proj_scale),
        "u_r_min_px": float(params["r_min_px"]) * px_scale,
        "u_r_full_px": float(params["r_full_px"]) * px_scale,
        "u_r_max_px": float(params["r_max_px"]) * px_scale,
        "u_rotation": float(rotation),  # φ₀ (rad): a frame's offset (Pipeline.render)
        "u_no_unroll": 0,  # the loop's bound hidden from the compiler (see the shader)
        "u_spiral": spiral_steps(params["s"], params["max_bands"]),
    }


def io_words(z: np.ndarray, spp: np.ndarray) -> float:
    """Mean 32-bit words read and written per pixel by alchemy.frag, from its input z and its
    samples-per-pixel output (both at the pass's size): z_C (1) everywhere; where it takes
    samples (spp > 0) the octahedral n̂ (1) and one z per tap (spp); writes (A, z) and spp
    (3). Taps off the frame are counted though not fetched (only in the guard band's edge)."""
    spp = np.asarray(spp, np.float64)
    return float(np.mean(1.0 + (spp > 0) + spp + 3.0))


class AlchemyPass(AOPass):
    """Alchemy AO (docs/algorithms.md §1): ``ao`` = (A, z), ``spp`` = samples taken (the LOD
    view)."""

    fragment = "alchemy.frag"
    rotation = 0.0  # φ₀ (rad), added to every pixel's rotation: a frame's offset (Pipeline.render)

    def defines(self, params) -> dict:
        return defines(params)

    def uniforms(self, params, proj_scale: float, proj_info, px_scale: float) -> dict:
        return uniforms(params, proj_scale, self.size, px_scale, rotation=self.rotation)

    io_words = staticmethod(io_words)
