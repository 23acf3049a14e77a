"""Volumetric Obscurance pass (Loos & Sloan 2010, line samples; docs/algorithms.md §3).

Same contract as the Alchemy pass: ``ao`` (RG32F: A in [0, 1], camera-space z, 0 for sky) and
``spp`` (R32F: line samples taken), so the shared bilateral filter runs on it unchanged.
"""

from __future__ import annotations

import math

import numpy as np

from app.gl.shader_source import array_literal
from app.passes.camera_space import pixel_ray
from app.passes.targets import AOPass

GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0  # 1/φ, the golden ratio's fractional part


def disk_samples(n: int) -> np.ndarray:
    """(n/2, 2) float32 unit-disk points u_i; the shader adds their mirrors −u_i.

    A half-disk Fibonacci set: equal-area radii √((i + ½)/m) and angles π·frac(i/φ), so the
    n points of the pairs cover the disk evenly (a low-discrepancy set) [choice].
    """
    if n < 2 or n % 2:
        raise ValueError(f"vo_samples = {n}: VO samples come in pairs (u, −u); use an even n ≥ 2")
    m = n // 2
    i = np.arange(m, dtype=np.float64)
    radius = np.sqrt((i + 0.5) / m)
    angle = math.pi * ((i * GOLDEN) % 1.0)
    return np.stack([radius * np.cos(angle), radius * np.sin(angle)], 1).astype(np.float32)


def defines(params) -> dict:
    """VO_SAMPLES, and VO_DISK: the disk points of that count (a constant array, see
    shader_source.array_literal)."""
    return {
        "VO_SAMPLES": params["vo_samples"],
        "VO_DISK": array_literal(disk_samples(params["vo_samples"])),
    }


def uniforms(params, size: tuple[int, int], proj_info, rotation: float = 0.0) -> dict:
    """Every uniform of vo.frag from the parameter table, in one place."""
    return {
        "u_size_px": tuple(size),
        "u_proj_info": tuple(proj_info),
        "u_ray": pixel_ray(proj_info, size),
        "u_R": float(params["vo_R"]),
        "u_lambda": float(params["vo_lambda"]),
        "u_contrast": float(params["vo_contrast"]),
        "u_pairs": bool(params["vo_pairs"]),
        "u_rotation": float(rotation),  # φ₀ (rad): a frame's offset (Pipeline.render)
    }


def io_words(z: np.ndarray, spp: np.ndarray) -> float:
    """Mean 32-bit words read and written per pixel by vo.frag, from its input z and its
    samples-per-pixel output: z_C (1) everywhere; on geometry (z < 0) the octahedral n̂ (1),
    and one z per line sample taken (spp); writes (A, z) and spp (3). Samples off the frame
    are counted though not fetched (only in the guard band's edge)."""
    z = np.asarray(z)
    spp = np.asarray(spp, np.float64)
    with np.errstate(invalid="ignore"):
        geometry = z < 0
    return float(np.mean(1.0 + geometry + spp + 3.0))


class VOPass(AOPass):
    """Volumetric Obscurance (docs/algorithms.md §3): ``ao`` = (A, z), ``spp`` = line samples."""

    fragment = "vo.frag"
    rotation = 0.0  # φ₀ (rad), added to every pixel's rotation: a frame's offset (Pipeline.render)

    def defines(self, params) -> dict:
        return defines(params)

    def uniforms(self, params, proj_scale: float, proj_info, px_scale: float) -> dict:
        return uniforms(params, self.size, proj_info, rotation=self.rotation)

    io_words = staticmethod(io_words)
