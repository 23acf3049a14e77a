"""Text in the pictures stays readable: a legend never sits over a curve, a caption that is too
long for its tile shrinks or ends in an ellipsis rather than running off the edge."""

from __future__ import annotations

import numpy as np

from app.analysis.plot import plot_curves
from app.views import caption


def test_a_curve_near_the_top_right_is_not_hidden_under_the_legend():
    red = (230, 20, 20)
    series = [("first, near the top", red, [1.0] * 5, False)] + [
        (f"series number {k}", (20, 20 + 40 * k, 200), [0.9 - 0.1 * k] * 5, False) for k in range(4)
    ]
    img = plot_curves(series, size=(640, 300)).astype(int)
    is_red = (img[..., 0] > 200) & (img[..., 1] < 60) & (img[..., 2] < 60)
    row = int(np.argmax(is_red.sum(1)))
    cols = np.flatnonzero(is_red[row])
    gap = cols.max() - cols.min() + 1 - len(cols)
    assert gap <= 2, f"the red curve's row {row} has {gap} px hidden"


def test_a_long_caption_fits_its_tile():
    tile = np.zeros((90, 160, 3), np.uint8)
    out = caption(tile, "Volumetric Obscurance: worst pair, frames 4 and 5" * 2, "sub" * 40)
    bar = out[: out.shape[0] - 90]
    lit = np.flatnonzero((bar.max(2) > 120).any(0))
    assert lit.max() < 160 - 3, "caption text runs to the tile's edge"
    assert lit.max() > 100, "caption text is there"
