"""Error pictures: a signed error heat map and a standard-error map, each with a colour bar.

Images are (h, w, 3) uint8 with row 0 at the top, like the pipeline's views. The signed map
shows estimate − truth on ColorBrewer's RdBu (reversed), symmetric about 0: red = the
estimate is too dark (over-darkening: haloes, floating shadows), white = right, blue = too
light (missed occlusion). Pixels outside the mask (sky, guard band) are flat grey.
"""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw

from app.views import _font, caption

__all__ = ["DIVERGING", "SEQUENTIAL", "colour_map", "label", "signed_error_map", "value_map"]

# ColorBrewer RdBu, 11 classes, from red (−) through white (0) to blue (+).
DIVERGING = np.array(
    [
        [103, 0, 31],
        [178, 24, 43],
        [214, 96, 77],
        [244, 165, 130],
        [253, 219, 199],
        [247, 247, 247],
        [209, 229, 240],
        [146, 197, 222],
        [67, 147, 195],
        [33, 102, 172],
        [5, 48, 97],
    ],
    np.float64,
)
# viridis at 9 stops, dark (low) to light (high).
SEQUENTIAL = np.array(
    [
        [68, 1, 84],
        [71, 45, 123],
        [59, 82, 139],
        [44, 114, 142],
        [33, 145, 140],
        [40, 174, 128],
        [94, 201, 98],
        [173, 220, 48],
        [253, 231, 37],
    ],
    np.float64,
)
OUTSIDE = (96, 96, 104)
BACKGROUND = (24, 24, 28)
TEXT = (240, 240, 240)
DIM = (170, 170, 180)


def colour_map(x: np.ndarray, stops: np.ndarray) -> np.ndarray:
    """Map x ∈ [0, 1] (clipped; nan → 0) to (…, 3) uint8 by linear interpolation of stops."""
    x = np.nan_to_num(np.clip(np.asarray(x, np.float64), 0.0, 1.0))
    pos = x * (len(stops) - 1)
    i = np.minimum(np.floor(pos).astype(int), len(stops) - 2)
    f = (pos - i)[..., None]
    return np.round(stops[i] * (1 - f) + stops[i + 1] * f).astype(np.uint8)


def _with_bar(
    img: np.ndarray, stops: np.ndarray, lo: float, hi: float, ticks, title: str, ends=("", "")
) -> np.ndarray:
    """``img`` with a vertical colour bar on its right: ``hi`` at the top, ``lo`` at the
    bottom, tick labels, a title above and the words ``ends`` = (bottom, top) beside it."""
    h, w, _ = img.shape
    size = max(11, min(18, h // 22))
    font = _font(size)
    small = _font(max(10, int(size * 0.85)))
    bar_w = max(12, size)
    labels = [f"{t:+.2g}" if lo < 0 else f"{t:.2g}" for t in ticks]
    probe = ImageDraw.Draw(Image.new("RGB", (1, 1)))
    text_w = max([probe.textlength(s, font=font) for s in labels] + [0])
    end_w = max([probe.textlength(s, font=small) for s in ends] + [0])
    panel_w = int(12 + bar_w + 6 + text_w + 10 + end_w + 8)
    top, bottom = size + 14, h - size // 2 - 6
    out = Image.new("RGB", (w + panel_w, h), BACKGROUND)
    out.paste(Image.fromarray(np.ascontiguousarray(img)), (0, 0))
    d = ImageDraw.Draw(out)
    x0 = w + 12
    ramp = np.linspace(1.0, 0.0, max(2, bottom - top))  # top = hi
    strip = colour_map(ramp, stops)[:, None, :].repeat(bar_w, axis=1)
    out.paste(Image.fromarray(strip), (x0, top))
    d.rectangle([x0 - 1, top - 1, x0 + bar_w, top + strip.shape[0]], outline=DIM)
    span = hi - lo if hi != lo else 1.0
    for t, s in zip(ticks, labels, strict=True):
        y = top + (hi - t) / span * (strip.shape[0] - 1)
        d.line([x0 + bar_w, y, x0 + bar_w + 4, y], fill=DIM)
        d.text((x0 + bar_w + 6, y - size * 0.6), s, fill=TEXT, font=font)
    d.text((w + 6, 4), title, fill=TEXT, font=small)
    ex = x0 + bar_w + 6 + text_w + 10
    if ends[1]:
        d.text((ex, top), ends[1], fill=DIM, font=small)
    if ends[0]:
        d.text((ex, bottom - size), ends[0], fill=DIM, font=small)
    return np.asarray(out)


def signed_error_map(
    estimate: np.ndarray,
    truth: np.ndarray,
    mask: np.ndarray | None = None,
    vmax: float = 0.25,
    colour_bar: bool = True,
    title: str = "estimate − truth",
    ends: tuple[str, str] = ("too dark", "too light"),
) -> np.ndarray:
    """(h, w′, 3) uint8 map of estimate − truth over [−vmax, vmax] (clipped), with a bar
    titled ``title`` and the words ``ends`` = (negative, positive) beside it."""
    e = np.asarray(estimate, np.float64)
    t = np.asarray(truth, np.float64)
    if e.shape != t.shape or e.ndim != 2:
        raise ValueError(f"heat map: estimate {e.shape} and truth {t.shape} must be equal (h, w)")
    if not vmax > 0:
        raise ValueError(f"heat map: vmax = {vmax}: must be > 0")
    m = np.ones(e.shape, bool) if mask is None else np.asarray(mask, bool)
    img = colour_map(0.5 + 0.5 * (e - t) / vmax, DIVERGING)
    img[~m] = OUTSIDE
    if not colour_bar:
        return img
    ticks = [-vmax, -vmax / 2, 0.0, vmax / 2, vmax]
    return _with_bar(img, DIVERGING, -vmax, vmax, ticks, title, ends)


def value_map(
    values: np.ndarray,
    mask: np.ndarray | None = None,
    vmax: float | None = None,
    title: str = "",
    colour_bar: bool = True,
) -> np.ndarray:
    """(h, w′, 3) uint8 map of non-negative values on [0, vmax] (viridis), e.g. the
    reference's standard error; ``vmax`` defaults to the masked maximum."""
    v = np.asarray(values, np.float64)
    m = np.ones(v.shape, bool) if mask is None else np.asarray(mask, bool)
    finite = m & np.isfinite(v)
    if vmax is None:
        vmax = float(v[finite].max()) if finite.any() else 1.0
    vmax = vmax if vmax > 0 else 1.0
    img = colour_map(np.where(np.isfinite(v), v, vmax) / vmax, SEQUENTIAL)
    img[~m] = OUTSIDE
    if not colour_bar:
        return img
    ticks = list(np.linspace(0.0, vmax, 5))
    return _with_bar(img, SEQUENTIAL, 0.0, vmax, ticks, title)


def label(img: np.ndarray, text: str, sub: str = "") -> np.ndarray:
    """``img`` with a caption bar above it (the sheet's style, ``app.views.caption``)."""
    return caption(img, text, sub)
