"""Constants derived from the parameter table: the spiral τ table, the spiral's taps, the band
sizes and the filter's Gaussian weights. Pure numbers (numpy only), so the passes that upload
them and the presets that export them for the engine share one definition."""

from __future__ import annotations

import math

import numpy as np

# Spiral turns τ giving minimum discrepancy for n taps, index n − 1 (SAO / G3D,
# AmbientOcclusion_AO.pix): 9 → 2, 11 → 3, 12 → 5, 16 → 7, 19 → 7, 20 → 9, 32 → 7
# (docs/algorithms.md §1; a test pins these pairs).
# fmt: off
SPIRAL_TURNS = (
    1, 1, 2, 3, 2, 5, 2, 3, 2, 3, 3, 5, 5, 3, 4, 7,
    5, 5, 7, 9, 8, 5, 5, 7, 7, 7, 8, 5, 8, 11, 12, 7,
    10, 13, 8, 11, 8, 7, 14, 11, 11, 13, 12, 13, 19, 17, 13, 11,
    18, 19, 11, 11, 14, 17, 21, 15, 16, 17, 18, 13, 17, 11, 17, 19,
    18, 25, 18, 19, 19, 29, 21, 19, 27, 31, 29, 21, 18, 17, 29, 31,
    31, 23, 18, 25, 26, 25, 23, 19, 34, 19, 27, 21, 25, 39, 29, 17,
    21, 27,
)
# fmt: on
# Significant digits of the exported Gaussian weights: float32 needs 9 to round-trip, and
# numpy's exp may differ in the last bit of a float64 between CPUs, which 17 digits would show.
GAUSS_DIGITS = 9


def spiral_turns(n: int) -> int:
    """τ for a spiral of n taps (n clamped to the table's 1..98)."""
    return SPIRAL_TURNS[min(max(n, 1), len(SPIRAL_TURNS)) - 1]


def samples_per_band(s: int, max_bands: int) -> int:
    """ceil(s / B): the talk's "samples/band"."""
    return math.ceil(s / max_bands)


def band_sample_counts(s: int, max_bands: int) -> list[int]:
    """Taps evaluated with b = 1..B bands: n_b = min(s, b·ceil(s/B))."""
    spb = samples_per_band(s, max_bands)
    return [min(s, b * spb) for b in range(1, max_bands + 1)]


def spiral_taps(s: int, max_bands: int) -> np.ndarray:
    """(B·s, 3) float32 rows (cos θ′_i, sin θ′_i, α_i): tap i of the n_b-tap spiral of b bands
    in row (b − 1)·s + i, with α_i = (i + ½)/n_b and θ′_i = 2π·τ_{n_b}·α_i, the tap's angle
    before the pixel's rotation φ (docs/algorithms.md §1); rows i ≥ n_b are 0. Rotating a row's
    direction by φ gives the spiral's (cos θ_i, sin θ_i), θ_i = θ′_i + φ: the spiral the shader
    walks with :func:`spiral_steps` (and the oracle's, exactly)."""
    rows = np.zeros((max_bands * s, 3), np.float64)
    for b, n in enumerate(band_sample_counts(s, max_bands)):
        alpha = (np.arange(n) + 0.5) / n
        theta = 2.0 * math.pi * spiral_turns(n) * alpha
        rows[b * s : b * s + n] = np.stack([np.cos(theta), np.sin(theta), alpha], 1)
    return rows.astype(np.float32)


def spiral_steps(s: int, max_bands: int) -> np.ndarray:
    """(B, 4) float32: per band count b, (cos Δ, sin Δ, cos Δ/2, sin Δ/2) with
    Δ = 2π·τ_{n_b}/n_b, the turn between successive taps of the n_b-tap spiral (θ′_0 = Δ/2).
    alchemy.frag's u_spiral: it turns the pixel's (cos φ, sin φ) by Δ/2 for tap 0 and by Δ
    for each next tap, so a tap costs a 2×2 rotation instead of a sin and a cos, and the
    divergent band count costs one uniform read per pixel, not per tap."""
    rows = []
    for n in band_sample_counts(s, max_bands):
        delta = 2.0 * math.pi * spiral_turns(n) / n
        rows.append((math.cos(delta), math.sin(delta), math.cos(delta / 2), math.sin(delta / 2)))
    return np.array(rows, np.float32)


def std_dev_px(radius: int) -> float:
    """The spatial Gaussian's deviation in taps: 3 for R = 4, 4 for R = 6 (SAO), linear."""
    return 0.5 * radius + 1.0


def gauss_weights(radius: int) -> list[float]:
    """g_s(t) for t = 0..R, normalised so g₀ + 2·Σ_{t≥1} g_t = 1 (to GAUSS_DIGITS digits)."""
    if radius == 0:
        return [1.0]
    g = np.exp(-0.5 * (np.arange(radius + 1) / std_dev_px(radius)) ** 2)
    g /= g[0] + 2.0 * g[1:].sum()
    return [float(f"{x:.{GAUSS_DIGITS}g}") for x in g]
