"""Alchemy AO pass: the raw estimate A and the samples taken per pixel (shader LOD)."""

from __future__ import annotations

from app.derived import band_sample_counts, spiral_turns
from app.passes.targets import AOPass


def defines(params) -> dict:
    return {"SAMPLES": params["s"], "MAX_BANDS": params["max_bands"], "LOD": int(params["lod"])}


def uniforms(params, proj_scale: float, size: tuple[int, int], px_scale: float = 1.0) -> dict:
    """Every uniform of alchemy.frag from the parameter table, in one place. ``px_scale`` =
    output height / 720 converts the table's "px at 720p" radii to this frame's pixels."""
    return {
        "u_size_px": tuple(size),
        "u_sigma": float(params["sigma"]),
        "u_k": float(params["k"]),
        "u_beta": float(params["beta"]),
        "u_epsilon": float(params["epsilon"]),
        "u_r": float(params["r"]),
        "u_radius_cutoff": bool(params["radius_cutoff"]),
        "u_proj_scale": float(proj_scale),
        "u_r_min_px": float(params["r_min_px"]) * px_scale,
        "u_r_full_px": float(params["r_full_px"]) * px_scale,
        "u_r_max_px": float(params["r_max_px"]) * px_scale,
        "u_tau": [
            float(spiral_turns(n)) for n in band_sample_counts(params["s"], params["max_bands"])
        ],
    }


class AlchemyPass(AOPass):
    """Alchemy AO (docs/algorithms.md §1): ``ao`` = (A, z), ``spp`` = samples taken (the LOD
    view)."""

    fragment = "alchemy.frag"

    def defines(self, params) -> dict:
        return defines(params)

    def uniforms(self, params, proj_scale: float, proj_info, px_scale: float) -> dict:
        return uniforms(params, proj_scale, self.size, px_scale)
