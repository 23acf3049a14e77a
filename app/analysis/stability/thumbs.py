"""Thumbnails of a case's first frame: grey A, sky pale blue, NaN/Inf magenta, out of range red."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from app.analysis.stability.model import Frame

# --- thumbnails ------------------------------------------------------------------------------

SKY_RGB = (176, 196, 222)
NAN_RGB = (255, 0, 255)
OUT_RGB = (255, 40, 40)
THUMB_H = 90


def ao_image(a: np.ndarray, geometry: np.ndarray | None = None) -> np.ndarray:
    """(h, w, 3) uint8: grey = A (linear), sky pale blue, NaN/Inf magenta, out of range red."""
    finite = np.isfinite(a)
    v = np.where(finite, a, 0.0)
    img = np.repeat((np.clip(v, 0, 1) * 255 + 0.5).astype(np.uint8)[..., None], 3, axis=2)
    if geometry is not None:
        img[~geometry & finite & (v == 1.0)] = SKY_RGB
    img[finite & ((v < 0) | (v > 1))] = OUT_RGB
    img[~finite] = NAN_RGB
    return img


def thumbnail(frames: Sequence[Frame], height: int = THUMB_H, view: str = "filtered"):
    """(h, w, 3) uint8: each frame's A (``view`` = raw | filtered | raw_x10, the raw A at 10×
    contrast) scaled to ``height`` rows
    (tiny targets blown up with nearest pixels, large ones box-filtered down), side by side."""
    from PIL import Image

    tiles = []
    for f in frames:
        if view == "raw_x10":  # 1 − 10·(1 − A): the talk's slides over-darken the same way
            a = np.clip(1.0 - 10.0 * (1.0 - f.raw), 0.0, 1.0)
        else:
            a = getattr(f, view)
        img = Image.fromarray(ao_image(a, f.geometry))
        h = height if img.height <= 8 else min(height, img.height)
        w = min(max(1, round(img.width * h / img.height)), 4 * height)
        resample = Image.NEAREST if h >= img.height else Image.BOX
        tiles.append(np.asarray(img.resize((w, h), resample)))
    h = max(t.shape[0] for t in tiles)
    sep = np.full((h, 2, 3), 40, np.uint8)
    row = []
    for t in tiles:
        if t.shape[0] < h:
            t = np.concatenate([t, np.full((h - t.shape[0], t.shape[1], 3), 40, np.uint8)])
        row += [t, sep]
    return np.concatenate(row[:-1], axis=1)
