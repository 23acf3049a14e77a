"""app/derived.py: the constants the passes upload and the presets export."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app import derived


@pytest.mark.parametrize("n,tau", [(9, 2), (11, 3), (12, 5), (16, 7), (19, 7), (20, 9), (32, 7)])
def test_spiral_turns_are_the_minimum_discrepancy_table(n, tau):
    """The pairs docs/algorithms.md §1 and the table's comment list (SAO / G3D)."""
    assert derived.spiral_turns(n) == tau


def test_spiral_turns_clamp_outside_the_table():
    assert derived.spiral_turns(0) == derived.spiral_turns(1) == 1
    assert derived.spiral_turns(10_000) == derived.SPIRAL_TURNS[-1]


@pytest.mark.parametrize(
    "s,bands,want", [(12, 3, [4, 8, 12]), (9, 3, [3, 6, 9]), (10, 3, [4, 8, 10])]
)
def test_band_sizes_are_ceil_s_over_b(s, bands, want):
    assert derived.band_sample_counts(s, bands) == want
    assert derived.samples_per_band(s, bands) == math.ceil(s / bands)


@pytest.mark.parametrize("radius", range(0, 9))
def test_gauss_weights_sum_to_one_across_both_sides(radius):
    g = np.array(derived.gauss_weights(radius))
    assert len(g) == radius + 1
    assert abs(g[0] + 2 * g[1:].sum() - 1.0) < 1e-8
    assert np.all(np.diff(g) < 0) or radius == 0
    # 9 significant digits: what float32 needs, and what the engine JSON carries.
    assert all(float(f"{w:.9g}") == w for w in g)
