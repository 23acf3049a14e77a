"""Pictures from a rendered frame: labelled views, the comparison sheet, the LOD legend.

Images are (h, w, 3) uint8 sRGB with row 0 at the top. Pillow draws the labels.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont
from PIL.PngImagePlugin import PngInfo

from app.algorithms import PRIMARY
from app.fileio import TOOL, atomic_write
from app.passes import composite
from app.passes.composite import VIEW_TITLES

SHEET_VIEWS = ("env", "raw", "filtered", "lit")


def srgb_bytes(rgb) -> tuple[int, ...]:
    """Linear RGB in [0, 1] → the 8-bit sRGB numbers composite.frag writes for it (its
    srgb_encode, then the RGBA8 target's rounding to the nearest of 255 steps)."""
    out = []
    for c in rgb:
        c = min(max(float(c), 0.0), 1.0)
        e = 12.92 * c if c < 0.0031308 else 1.055 * c ** (1.0 / 2.4) - 0.055
        out.append(int(e * 255.0 + 0.5))
    return tuple(out)


# The LOD legend's swatches (here and in the GUI): composite.LOD_PALETTE's linear values as the
# LOD view shows them, sRGB-encoded (band 1, linear (0.10, 0.30, 0.90), is (89, 149, 243)).
LOD_PALETTE = [srgb_bytes(rgb) for rgb in composite.LOD_PALETTE]


@functools.cache
def _font(size: int) -> ImageFont.ImageFont:
    # imgui-bundle (a dependency) ships Roboto, which has the Greek of σ, β, ε, τ; Pillow's
    # built-in font does not.
    import imgui_bundle

    path = Path(imgui_bundle.__file__).parent / "assets" / "fonts" / "Roboto" / "Roboto-Regular.ttf"
    try:
        return ImageFont.truetype(str(path), size)
    except OSError:
        return ImageFont.load_default(size=size)


def caption(img: np.ndarray, text: str, sub: str = "") -> np.ndarray:
    """Put a caption bar above ``img``."""
    h, w, _ = img.shape
    size = max(12, min(28, w // 28))
    bar = size + 10 + (size if sub else 0)
    out = Image.new("RGB", (w, h + bar), (24, 24, 28))
    out.paste(Image.fromarray(img), (0, bar))
    d = ImageDraw.Draw(out)
    text, font = _fitted(d, text, size, w - 12)
    d.text((6, 4), text, fill=(240, 240, 240), font=font)
    if sub:
        sub, font = _fitted(d, sub, int(size * 0.75), w - 12)
        d.text((6, 4 + size + 2), sub, fill=(170, 170, 180), font=font)
    return np.asarray(out)


def _fitted(d, text: str, size: int, width: int, smallest: int = 9):
    """(text, font) that fit ``width`` px: a smaller font first, then an ellipsis (a caption
    cut off at the tile's edge reads as another word)."""
    while size > smallest and d.textlength(text, font=_font(size)) > width:
        size -= 1
    font = _font(size)
    if d.textlength(text, font=font) > width:
        while text and d.textlength(text + "…", font=font) > width:
            text = text[:-1]
        text += "…"
    return text, font


def grid(images: Sequence[np.ndarray], cols: int = 2, pad: int = 4) -> np.ndarray:
    rows = (len(images) + cols - 1) // cols
    h = max(i.shape[0] for i in images)
    w = max(i.shape[1] for i in images)
    out = np.full((rows * h + (rows + 1) * pad, cols * w + (cols + 1) * pad, 3), 12, np.uint8)
    for k, img in enumerate(images):
        r, c = divmod(k, cols)
        y, x = pad + r * (h + pad), pad + c * (w + pad)
        out[y : y + img.shape[0], x : x + img.shape[1]] = img
    return out


def lod_legend(img: np.ndarray, spb: int, bands: int, lod: bool) -> np.ndarray:
    """Append a key: black = 0 samples, one colour per band count (spb·b samples)."""
    h, w, _ = img.shape
    size = max(12, min(22, w // 36))
    key = Image.new("RGB", (w, size + 12), (24, 24, 28))
    d = ImageDraw.Draw(key)
    x = 6
    entries = [((0, 0, 0), "0")] if lod else []
    entries += [(LOD_PALETTE[b - 1], str(min(spb * b, 10**6))) for b in range(1, bands + 1)]
    for colour, label in entries:
        d.rectangle([x, 6, x + size, 6 + size], fill=colour, outline=(200, 200, 200))
        d.text((x + size + 4, 5), label, fill=(240, 240, 240), font=_font(size))
        x += size + 12 + int(d.textlength(label, font=_font(size)))
    d.text((x + 8, 5), "samples per pixel", fill=(170, 170, 180), font=_font(size))
    return np.concatenate([img, np.asarray(key)], axis=0)


def view_image(pipeline, view: str, algo: str = PRIMARY.name) -> np.ndarray:
    """One view of the pipeline's last frame, with the LOD key where it needs one."""
    img = pipeline.image(view, algo=algo)
    if view == "lod":
        p = pipeline.params
        img = lod_legend(img, p.samples_per_band, p.max_bands, p.lod)
    return img


def sheet(
    pipeline, title: str = "", views: Sequence[str] = SHEET_VIEWS, algo: str = PRIMARY.name
) -> np.ndarray:
    """The labelled 2×2 comparison sheet of the last frame."""
    tiles = [caption(view_image(pipeline, v, algo), VIEW_TITLES[v]) for v in views]
    body = grid(tiles, cols=2)
    if title:
        body = caption(body, title)
    return body


# Every PNG we write says so in a text chunk, so that `aostudio` with no arguments can tell its
# own earlier sheet from a file it must not overwrite (:func:`written_by_us`).
PNG_SOFTWARE = ("Software", TOOL)


def write_png(img: np.ndarray, path: str | Path) -> Path:
    """Write atomically (temporary file in the same folder, then rename), marked as ours."""
    info = PngInfo()
    info.add_text(*PNG_SOFTWARE)
    return atomic_write(
        path,
        lambda tmp: Image.fromarray(np.ascontiguousarray(img)).save(
            tmp, format="PNG", pnginfo=info
        ),
    )


def written_by_us(path: str | Path) -> bool:
    """True when ``path`` is a PNG whose Software text chunk names this tool."""
    try:
        with Image.open(path) as im:
            return im.format == "PNG" and im.text.get(PNG_SOFTWARE[0]) == PNG_SOFTWARE[1]
    except (OSError, ValueError, SyntaxError):
        return False


def write_npy(array: np.ndarray, path: str | Path) -> Path:
    """float32 array, written atomically."""

    def write(tmp: str) -> None:
        with open(tmp, "wb") as f:
            np.save(f, np.ascontiguousarray(array, dtype=np.float32))

    return atomic_write(path, write)
