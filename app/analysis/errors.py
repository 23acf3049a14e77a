"""Where a method's error comes from: the ``errors`` command.

A screen-space method's filtered AO F differs from the world-space truth W (the ray-traced
reference, app/analysis/reference.py, with the falloff the method is scored against) for four
reasons that different settings buy down. With the depth-buffer truth S (the same rays against
the G-buffer alone, app/analysis/screen_truth.py), the method's converged estimate C (its own
shader, unfiltered, at its maximum sample counts and averaged over many rotations of its
pattern) and its raw output R at the shipped settings, per pixel:

    total        = F − W
    screen_space = S − W   what the screen cannot know: occluders hidden or off screen
    estimator    = C − S   the estimator's bias at convergence against what the screen holds
    noise        = R − C   the shipped sample count against convergence
    filter       = F − R   what the cross-bilateral filter changes

The four parts add up to the total exactly (a telescoping sum, evaluated in float64). Each is
summarised over the scene pixels (sky and guard band excluded) by its RMSE, its mean (signed:
negative = too dark) and the 99th percentile of its magnitude, and by its ``share`` of the
total's mean square, mean(part·total)/mean(total²): the shares add up to 1, and a negative
share is a part that cancels others (the filter removing noise).

Two sums are summarised as well (``COMBINED``): ``bias`` = screen_space + estimator = C − W,
which no sample count, band count, filter or AO resolution changes, and ``residual`` = noise +
filter = F − C, which is all that those settings trade.

The converged estimate [choice]: every sample-count parameter of the method (its registry
entry's ``samples``) at the table's maximum (Alchemy s = 96 with the same B, VO N = 64, HBAO
N_d = N_s = 32), the filter skipped, and the frame rendered ``ROTATIONS`` times with the
rotation offsets φ₀ = 2π·frac(k/φ), φ the golden ratio (Pipeline.render's ``rotation``):
equidistributed modulo any period, so also for HBAO's 2π/N_d and VO's π symmetry. Everything
else (σ, the bias β, the LOD cut-off and fade, the radius clamps, ao_scale) is as shipped, so
those stay in the estimator part. Half the difference of the even and odd rotations' means
estimates what noise is left in C (``converged_stderr``).

S and W come from the same rays, so their Monte-Carlo noise mostly cancels in the
screen-space part; the estimator part carries S's noise (``truth_stderr``).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field

import numpy as np
from PIL import Image, ImageDraw

from app.algorithms import ALGOS, REGISTRY
from app.analysis import ROTATIONS, heatmap, metrics, reference, screen_truth
from app.params import lookup
from app.views import _font, caption, grid

__all__ = [
    "COMBINED",
    "PARTS",
    "ROTATIONS",
    "Decomposition",
    "MethodErrors",
    "converged_estimate",
    "converged_params",
    "converged_steps",
    "decompose",
    "method_errors",
    "picture",
    "summary",
    "table",
]

PARTS = ("screen_space", "estimator", "noise", "filter")
# Sums of parts worth reading on their own: what no sample count or filter setting removes
# (C − W), and what s, B, R and the AO resolution trade between them (F − C).
COMBINED = {"bias": ("screen_space", "estimator"), "residual": ("noise", "filter")}
PART_TITLES = {
    "total": ("total", "filtered − world truth"),
    "screen_space": ("screen space", "depth truth − world truth"),
    "estimator": ("estimator", "converged − depth truth"),
    "noise": ("noise", "raw − converged"),
    "filter": ("filter", "filtered − raw"),
}
# Categorical colours of the parts in the bars (not the error key's red and blue).
PART_COLOURS = {
    "screen_space": (148, 103, 189),
    "estimator": (255, 152, 50),
    "noise": (120, 190, 90),
    "filter": (90, 170, 220),
}
GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0  # 1/φ


def rotation_offsets(count: int) -> np.ndarray:
    """φ₀_k = 2π·frac(k/φ), k = 1..count (rad): the converged estimate's frame offsets."""
    k = np.arange(1, int(count) + 1, dtype=np.float64)
    return 2.0 * math.pi * np.modf(k * GOLDEN)[0]


def converged_params(params, algo: str):
    """``params`` with every sample count of ``algo`` at the table's maximum."""
    entry = REGISTRY[algo]
    return params.replace(**{name: lookup(name).hi for name in entry.samples})


def converged_steps(pipe, camera, algo: str, rotations: int = ROTATIONS):
    """:func:`converged_estimate` one frame at a time: a generator that renders one rotation
    per ``next()`` and yields how many are done; its return value (``StopIteration.value``)
    is (C, stderr). The pipeline holds the shipped parameters between frames, so a caller
    (the GUI, one frame per redraw) may stop at any point."""
    if int(rotations) < 2:
        raise ValueError(f"errors: rotations = {rotations}: must be >= 2")
    shipped = pipe.params
    converged = converged_params(shipped, algo)
    halves = [None, None]
    for k, phi in enumerate(rotation_offsets(rotations)):
        pipe.set_params(converged)
        try:
            pipe.render(camera, algos=(algo,), reuse_gbuffer=True, rotation=float(phi))
            a = pipe.read_ao("raw", algo=algo).astype(np.float64)
        finally:
            pipe.set_params(shipped)
        halves[k % 2] = a if halves[k % 2] is None else halves[k % 2] + a
        yield k + 1
    n_even, n_odd = (rotations + 1) // 2, rotations // 2
    mean = (halves[0] + halves[1]) / rotations
    stderr = 0.5 * np.abs(halves[0] / n_even - halves[1] / n_odd)
    return mean, stderr


def converged_estimate(pipe, camera, algo: str, rotations: int = ROTATIONS):
    """(C, stderr): ``algo``'s unfiltered estimate at :func:`converged_params`, averaged over
    ``rotations`` frames (:func:`rotation_offsets`), (h, w) float64 each; stderr is half the
    difference of the even and odd frames' means. The pipeline's parameters are restored; its
    targets then hold the last of these frames."""
    steps = converged_steps(pipe, camera, algo, rotations)
    while True:
        try:
            next(steps)
        except StopIteration as done:
            return done.value


@dataclass
class MethodErrors:
    """One method's decomposition: the images (h, w) float64 and the stats of each part."""

    algo: str
    truth: str  # the reference falloff it is scored against
    world: np.ndarray
    screen: np.ndarray
    converged: np.ndarray
    raw: np.ndarray
    filtered: np.ndarray
    converged_stderr: np.ndarray
    seconds: float  # rendering the converged estimate
    maps: dict[str, np.ndarray] = field(default_factory=dict)  # "total" and the PARTS
    stats: dict[str, dict] = field(default_factory=dict)  # the maps' and COMBINED's

    @property
    def sum_error(self) -> float:
        """max |Σ parts − total| over every pixel (0 up to float64 rounding)."""
        s = sum(self.maps[p] for p in PARTS)
        return float(np.max(np.abs(s - self.maps["total"])))


@dataclass
class Decomposition:
    methods: dict[str, MethodErrors]
    mask: np.ndarray
    r: float
    thickness: float
    rays: int
    rotations: int
    world: dict  # weighting's traced falloff → reference.ReferenceResult
    screen: dict  # the same for screen_truth.ScreenTruthResult
    seconds: dict = field(default_factory=dict)


def _stats(part: np.ndarray, total: np.ndarray, mask: np.ndarray) -> dict:
    zero = np.zeros_like(part)
    e, t = part[mask], total[mask]
    mse = float(np.mean(t * t))
    return {
        "rmse": metrics.rmse(part, zero, mask),
        "mean": metrics.mean_signed_error(part, zero, mask),
        "p99": metrics.p99_abs_error(part, zero, mask),
        "share": float(np.mean(e * t) / mse) if mse > 0 else 0.0,
    }


def method_errors(
    algo: str, W, S, C, C_se, R, F, mask: np.ndarray, seconds: float = 0.0
) -> MethodErrors:
    """One method's :data:`PARTS` and their stats from its images (see the module's doc):
    the world truth W, the depth-buffer truth S (both of ``algo``'s truth falloff), the
    converged estimate C with its stderr, the raw R and filtered F AO, (h, w) each, and the
    scene pixels ``mask``. :func:`decompose` calls it; so does the GUI's panel."""
    W, S, C, R, F = (np.asarray(x, np.float64) for x in (W, S, C, R, F))
    m = MethodErrors(algo, REGISTRY[algo].truth, W, S, C, R, F, np.asarray(C_se), seconds)
    m.maps = {
        "total": F - W,
        "screen_space": S - W,
        "estimator": C - S,
        "noise": R - C,
        "filter": F - R,
    }
    m.stats = {k: _stats(v, m.maps["total"], mask) for k, v in m.maps.items()}
    for name, (p, q) in COMBINED.items():
        m.stats[name] = _stats(m.maps[p] + m.maps[q], m.maps["total"], mask)
    return m


def decompose(
    pipe,
    camera,
    algos=ALGOS,
    *,
    rays: int = 128,
    thickness: float | None = None,
    rotations: int = ROTATIONS,
    progress: bool | None = None,
    say=print,
) -> Decomposition:
    """Split each method's error on this frame into :data:`PARTS` (see the module's doc).

    ``rays``: per pixel, for both truths; ``thickness``: the depth-buffer truth's T (m,
    default screen_truth.default_thickness(r)). Leaves the pipeline holding the shipped frame
    (rotation 0) of every method in ``algos``."""
    algos = tuple(dict.fromkeys(algos))
    r = float(pipe.params["r"])
    T = screen_truth.default_thickness(r) if thickness is None else float(thickness)
    if not (math.isfinite(T) and T > 0):
        raise ValueError(f"errors: thickness T = {thickness}: must be > 0 (m)")
    pipe.render(camera, algos=algos[:1])
    if not (pipe.read_gbuffer(crop=True)[0][..., 3] > 0).any():  # before the long work
        raise ValueError(
            "errors: the camera sees no geometry (only sky); aim it at the scene (--look-at)"
        )
    seconds: dict[str, float] = {}
    converged = {}
    for a in algos:
        say(f"{a}: converged estimate ({rotations} rotations at maximum samples)…")
        t0 = time.perf_counter()
        converged[a] = (*converged_estimate(pipe, camera, a, rotations), time.perf_counter() - t0)
    pipe.render(camera, algos=algos)
    raw = {a: pipe.read_ao("raw", algo=a).astype(np.float64) for a in algos}
    filtered = {a: pipe.read_ao("filtered", algo=a).astype(np.float64) for a in algos}
    traced = tuple(dict.fromkeys(reference.traced_as(REGISTRY[a].truth) for a in algos))
    world, screen = {}, {}
    t0 = time.perf_counter()
    for f in traced:
        say(f"world truth ({reference.FALLOFFS[f].weighting}, {rays} rays/pixel)…")
        world[f] = reference.reference_for(pipe, falloff=f, rays=rays, progress=progress)
    seconds["world_truth"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    for f in traced:
        say(f"depth-buffer truth ({reference.FALLOFFS[f].weighting}, T = {T:.3g} m)…")
        screen[f] = screen_truth.reference_for(
            pipe, falloff=f, rays=rays, thickness=T, progress=progress
        )
    seconds["screen_truth"] = time.perf_counter() - t0
    mask = world[traced[0]].mask
    methods = {}
    for a in algos:
        truth = REGISTRY[a].truth
        f = reference.traced_as(truth)
        W = world[f].get(truth)[0].astype(np.float64)
        S = screen[f].get(truth)[0].astype(np.float64)
        C, C_se, secs = converged[a]
        methods[a] = method_errors(a, W, S, C, C_se, raw[a], filtered[a], mask, secs)
    seconds["converged"] = float(sum(c[2] for c in converged.values()))
    return Decomposition(methods, mask, r, T, int(rays), int(rotations), world, screen, seconds)


def summary(dec: Decomposition, *, scene: str = "", size=None, params=None) -> dict:
    """The errors.json document (its keys are the command's contract)."""
    mask = dec.mask
    doc = {
        "scene": scene,
        "size": list(size) if size is not None else [int(mask.shape[1]), int(mask.shape[0])],
        "r": dec.r,
        "thickness": dec.thickness,
        "thickness_per_r": dec.thickness / dec.r,
        "rays": dec.rays,
        "rotations": dec.rotations,
        "screen_truth": {
            "max_steps": screen_truth.MAX_STEPS,
            "version": screen_truth.SCREEN_VERSION,
        },
        "parts": {k: " = ".join(PART_TITLES[k]) for k in ("total", *PARTS)},
        "combined": {
            "bias": "screen_space + estimator = converged − world truth",
            "residual": "noise + filter = filtered − converged",
        },
        "methods": {},
        "seconds": {k: round(v, 3) for k, v in dec.seconds.items()},
    }
    if params is not None:
        doc["params"] = {k: v for k, v in dict(params).items()}
    for a, m in dec.methods.items():
        f = reference.traced_as(m.truth)
        w_se = dec.world[f].get(m.truth)[1][mask]
        s_se = dec.screen[f].get(m.truth)[1][mask]
        entry = {k: m.stats[k] for k in ("total", *PARTS)}
        entry.update(
            {
                "combined": {k: {"parts": list(v), **m.stats[k]} for k, v in COMBINED.items()},
                "truth": m.truth,
                "sum_error": m.sum_error,
                "converged": {name: int(lookup(name).hi) for name in REGISTRY[a].samples},
                "converged_stderr": float(np.sqrt(np.mean(m.converged_stderr[mask] ** 2))),
                "truth_stderr": {
                    "world": float(np.sqrt(np.mean(w_se.astype(np.float64) ** 2))),
                    "screen": float(np.sqrt(np.mean(s_se.astype(np.float64) ** 2))),
                },
                "seconds_converged": round(m.seconds, 3),
            }
        )
        doc["methods"][a] = entry
    json.dumps(doc, allow_nan=False)  # every number finite, or this raises
    return doc


def table(doc: dict) -> str:
    """errors.json as a terminal table: RMSE (mean) of each part."""
    cols = ("total", *PARTS)
    head = f"{'method':8s} " + " ".join(f"{c:>17s}" for c in cols)
    lines = [
        f"{doc['scene']} {doc['size'][0]}x{doc['size'][1]}, r = {doc['r']:.3g} m, "
        f"T = {doc['thickness']:.3g} m, {doc['rays']} rays/px; RMSE (mean)",
        head,
        "-" * len(head),
    ]
    for a, m in doc["methods"].items():
        cells = [f"{m[c]['rmse']:.4f} ({m[c]['mean']:+.4f})" for c in cols]
        lines.append(f"{a:8s} " + " ".join(f"{c:>17s}" for c in cells))
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# errors.png
# --------------------------------------------------------------------------------------------


def _key_tile(shape) -> np.ndarray:
    """The colour key of every map: −0.25 … +0.25, as compare's sheet shows it."""
    h, w = shape
    ramp = np.tile(np.linspace(-0.25, 0.25, w), (h, 1))
    return heatmap.signed_error_map(ramp, np.zeros_like(ramp), colour_bar=False)


def _bars(stats: dict, shape) -> np.ndarray:
    """Two stacked bars of the parts: their means (adding up to the total's mean) and their
    shares of the total's mean square (adding up to 1), each with the total marked."""
    h, w = shape
    img = Image.new("RGB", (w, h), heatmap.BACKGROUND)
    d = ImageDraw.Draw(img)
    size = max(10, min(16, h // 12))
    small = _font(max(9, int(size * 0.85)))
    rows = (
        ("mean", "mean (signed)", stats["total"]["mean"]),
        ("share", "share of MSE", 1.0),
    )
    x0, x1 = 8, w - 8
    band = (h - 2 * size - 10) // 2
    for i, (key, title, total) in enumerate(rows):
        top = 4 + i * band
        d.text((x0, top), title, fill=heatmap.TEXT, font=small)
        y0, y1 = top + size + 4, top + size + 4 + max(8, band // 3)
        values = [stats[p][key] for p in PARTS]
        pos = sum(v for v in values if v > 0)
        neg = sum(v for v in values if v < 0)
        span = max(pos - neg, abs(total), 1e-12)
        # Positive parts stack right of 0, negative ones left of it.
        zero = x0 + (x1 - x0) * (-neg) / span
        scale = (x1 - x0) / span
        right, left = zero, zero
        for p, v in zip(PARTS, values, strict=True):
            if v > 0:
                d.rectangle([right, y0, right + v * scale, y1], fill=PART_COLOURS[p])
                right += v * scale
            elif v < 0:
                d.rectangle([left + v * scale, y0, left, y1], fill=PART_COLOURS[p])
                left += v * scale
        d.line([zero, y0 - 3, zero, y1 + 3], fill=heatmap.DIM)
        xt = zero + total * scale
        d.line([xt, y0 - 5, xt, y1 + 5], fill=heatmap.TEXT, width=2)
        label = f"total {total:+.4f}" if key == "mean" else "total 1"
        d.text(
            (x0, y1 + 4), f"{label}; parts {neg:+.3g} and {pos:+.3g}", fill=heatmap.DIM, font=small
        )
    # Legend.
    x, y = x0, h - size - 6
    for p in PARTS:
        d.rectangle([x, y + 2, x + size - 2, y + size], fill=PART_COLOURS[p])
        name = PART_TITLES[p][0]
        d.text((x + size + 2, y), name, fill=heatmap.TEXT, font=small)
        x += size + 10 + int(d.textlength(name, font=small))
    return np.asarray(img)


def picture(dec: Decomposition, title: str = "") -> np.ndarray:
    """errors.png: a row per method: the total and the four signed error maps (compare's
    colour key, first column) and the stacked bars of the parts."""
    mask = dec.mask
    shape = mask.shape
    tiles = []
    for i, (a, m) in enumerate(dec.methods.items()):
        key = _key_tile(shape)
        tiles.append(
            caption(key, "Error key: −0.25 … +0.25", "red = too dark, blue = too light")
            if i == 0
            else caption(np.full_like(key, heatmap.BACKGROUND), REGISTRY[a].title, "")
        )
        for part in ("total", *PARTS):
            img = heatmap.signed_error_map(m.maps[part], np.zeros(shape), mask, colour_bar=False)
            s = m.stats[part]
            name, what = PART_TITLES[part]
            tiles.append(
                caption(
                    img,
                    f"{REGISTRY[a].short}: {name}",
                    f"{what} · RMSE {s['rmse']:.3f} · mean {s['mean']:+.3f}",
                )
            )
        tiles.append(caption(_bars(m.stats, shape), f"{REGISTRY[a].short}: the parts", ""))
    h = max(t.shape[0] for t in tiles)
    w = max(t.shape[1] for t in tiles)
    tiles = [np.pad(t, ((0, h - t.shape[0]), (0, w - t.shape[1]), (0, 0))) for t in tiles]
    sheet = grid(tiles, cols=2 + len(PARTS) + 1)
    return caption(sheet, title) if title else sheet
