"""Alchemy AO against its neighbours and the truth, on one frame: the ``compare`` command.

Every screen-space method renders from the same G-buffer; the world-space reference traces
rays from the same positions. Each method is scored against the truth with the falloff it
implies (each registry entry's ``truth``, app/algorithms.py: Alchemy ↔ g, VO ↔ its sphere,
HBAO ↔ 1 − (t/r)²) and against
binary AO, as shipped and calibrated: a gain fitted on a second view (the camera orbited by
``CALIBRATION_ORBIT_DEG``) and applied to the main view: how much of the error a better tone
would remove.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from app.algorithms import ALGOS, PRIMARY, REGISTRY
from app.analysis import heatmap, metrics, reference
from app.analysis.bench import time_passes
from app.camera import Camera
from app.fileio import atomic_write_text
from app.pipeline import Pipeline
from app.views import caption, grid, write_png

CALIBRATION_ORBIT_DEG = 25.0


@dataclass
class MethodResult:
    algo: str
    raw: np.ndarray
    filtered: np.ndarray
    truth: str
    shipped: metrics.Metrics
    calibrated: metrics.Metrics
    gain: float
    shipped_ao: metrics.Metrics
    times: dict = field(default_factory=dict)


def orbit(camera: Camera, degrees: float) -> Camera:
    """The camera turned about the vertical axis through its target."""
    eye, target = np.asarray(camera.position), np.asarray(camera.target)
    a = math.radians(degrees)
    rot = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
    return replace(camera, position=tuple(target + rot @ (eye - target)))


def modulate(env: np.ndarray, ao: np.ndarray) -> np.ndarray:
    """sRGB (h, w, 3) uint8 image × linear A (h, w): the lit view for any AO map."""
    c = env.astype(np.float64) / 255.0
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4) * ao[..., None]
    out = np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * np.power(lin, 1 / 2.4) - 0.055)
    return np.round(np.clip(out, 0, 1) * 255).astype(np.uint8)


def grey(a: np.ndarray) -> np.ndarray:
    """Linear A (h, w) as an sRGB grey image, as the composite shader shows AO."""
    a = np.clip(a, 0, 1)
    s = np.where(a <= 0.0031308, 12.92 * a, 1.055 * np.power(a, 1 / 2.4) - 0.055)
    return np.repeat(np.round(s * 255).astype(np.uint8)[..., None], 3, axis=2)


def _references(pipe: Pipeline, rays: int, progress: bool) -> dict[str, reference.ReferenceResult]:
    """Every weighting the methods' truths need (cosine: ao + alchemy; uniform: hbao + vo),
    from one trace each."""
    out = {}
    needed = ("ao", *(REGISTRY[a].truth for a in ALGOS))
    for falloff in dict.fromkeys(reference.traced_as(f) for f in needed):
        res = reference.reference_for(
            pipe, falloff=falloff, rays=rays, progress=None if progress else False
        )
        out[falloff] = res
    return out


def _truth(refs, falloff: str):
    return refs[reference.traced_as(falloff)].get(falloff)


def _common(refs) -> reference.ReferenceResult:
    """The trace of binary AO, the truth common to every method (its mask and stderr)."""
    return refs[reference.traced_as("ao")]


def run_compare(
    ctx,
    scene,
    camera: Camera,
    size,
    params,
    out_dir: Path,
    *,
    rays: int = 256,
    calibration_rays: int = 64,
    repeat: int = 3,
    programs=None,
    say=print,
):
    """Render every method and the reference, write the sheet, error maps and metrics.json;
    return the metrics dict (also written)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    pipe = Pipeline(ctx, scene, size, params, programs=programs)
    try:
        say(f"timing {', '.join(ALGOS)} at {size[0]}x{size[1]} ({repeat} runs)…")
        timing = time_passes(pipe, camera, ALGOS, repeat=repeat, warmup=1)
        # Calibration view first (its targets are overwritten by the main view after).
        cal_cam = orbit(camera, CALIBRATION_ORBIT_DEG)
        pipe.render(cal_cam, algos=ALGOS)
        say(f"reference for the calibration view ({calibration_rays} rays/pixel)…")
        cal_refs = _references(pipe, calibration_rays, progress=True)
        gains = {}
        for a in ALGOS:
            truth, _ = _truth(cal_refs, REGISTRY[a].truth)
            gains[a] = metrics.fit_gain(
                pipe.read_ao("filtered", algo=a), truth, _common(cal_refs).mask
            )

        pipe.render(camera, algos=ALGOS)
        say(f"reference for the main view ({rays} rays/pixel)…")
        refs = _references(pipe, rays, progress=True)
        mask = _common(refs).mask
        env = pipe.image("env")
        results = []
        for a in ALGOS:
            raw, filt = pipe.read_ao("raw", algo=a), pipe.read_ao("filtered", algo=a)
            truth, _ = _truth(refs, REGISTRY[a].truth)
            ao_truth, _ = _truth(refs, "ao")
            results.append(
                MethodResult(
                    a,
                    raw,
                    filt,
                    REGISTRY[a].truth,
                    metrics.evaluate(filt, truth, mask),
                    metrics.evaluate(filt, truth, mask, gain=gains[a]),
                    float(gains[a]),
                    metrics.evaluate(filt, ao_truth, mask),
                    {
                        k.split(".", 1)[1]: v.as_dict()
                        for k, v in timing.passes.items()
                        if k.startswith(a + ".")
                    },
                )
            )
        doc = {
            "scene": scene.name,
            "size": list(size),
            "renderer": timing.renderer,
            "timing": timing.method,
            "gbuffer_ms": timing.passes["gbuffer"].as_dict(),
            "reference": {
                "rays_per_pixel": rays,
                "r": float(params["r"]),
                "seconds": float(sum(r.seconds for r in refs.values())),
                # None with 1 ray (no spread to estimate) or no scene pixel: JSON has no inf.
                "median_stderr": _finite_or_none(np.median(_common(refs).stderr[mask])),
            },
            "calibration": {
                "view": f"camera orbited {CALIBRATION_ORBIT_DEG:g}° about its target",
                "rays_per_pixel": calibration_rays,
            },
            "methods": {},
        }
        for res in results:
            s, c = res.shipped.as_dict(), res.calibrated.as_dict()
            doc["methods"][res.algo] = {
                "truth": res.truth,
                "rmse": s["rmse"],
                "mae": s["mae"],
                "signed_error": s["signed"],
                "psnr": s["psnr"],
                "ssim": s["ssim"],
                "time_ms": res.times,
                "shipped": s,
                "calibrated": c,
                "against_binary_ao": res.shipped_ao.as_dict(),
            }
        _write_pictures(out_dir, env, results, refs, mask, pipe)
        text = json.dumps(doc, indent=2, allow_nan=False)
        atomic_write_text(out_dir / "metrics.json", text + "\n")
        say(table(doc))
        return doc
    finally:
        pipe.release()


def _finite_or_none(x) -> float | None:
    x = float(x)
    return x if np.isfinite(x) else None


def _error_legend(shape) -> np.ndarray:
    """The sheet's key for its bar-less error maps: estimate − truth from −0.25 to +0.25."""
    h, w = shape[:2]
    ramp = np.tile(np.linspace(-0.25, 0.25, w), (h, 1))
    return heatmap.signed_error_map(ramp, np.zeros_like(ramp), colour_bar=False)


def _write_pictures(out_dir, env, results, refs, mask, pipe) -> None:
    """sheet.png: rows lit / AO / signed error (bars left out; the first column is their key)
    and, per method, error_<method>.png with its colour bar."""
    ref_a, ref_se = _truth(refs, PRIMARY.truth)
    ref_rays = refs[reference.traced_as(PRIMARY.truth)].rays

    def err_tile(est, truth_name):
        return heatmap.signed_error_map(est, _truth(refs, truth_name)[0], mask, colour_bar=False)

    cols_lit = [caption(env, "Environment only")]
    cols_ao = [caption(grey(np.ones(env.shape[:2])), "(no AO)")]
    cols_err = [
        caption(
            _error_legend(env.shape), "Error key: −0.25 … +0.25", "red = too dark, blue = too light"
        )
    ]
    for res in results:
        label = REGISTRY[res.algo].title
        if REGISTRY[res.algo].primary:  # its unfiltered AO too
            short = REGISTRY[res.algo].short
            cols_lit.append(caption(modulate(env, res.raw), f"{short} raw"))
            cols_ao.append(caption(grey(res.raw), f"{short} raw: A"))
            cols_err.append(caption(err_tile(res.raw, res.truth), f"{short} raw − truth"))
        cols_lit.append(caption(modulate(env, res.filtered), f"{label} (filtered)"))
        cols_ao.append(
            caption(
                grey(res.filtered),
                f"{label}: A",
                f"RMSE {res.shipped.rmse:.3f} · calibrated {res.calibrated.rmse:.3f}",
            )
        )
        cols_err.append(
            caption(err_tile(res.filtered, res.truth), f"{label} − truth ({res.truth})")
        )
        err = heatmap.signed_error_map(res.filtered, _truth(refs, res.truth)[0], mask)
        write_png(err, out_dir / f"error_{res.algo}.png")
    cols_lit.append(caption(modulate(env, ref_a), "Reference (ray traced)"))
    cols_ao.append(
        caption(grey(ref_a), f"Reference: A ({PRIMARY.short} falloff)", f"{ref_rays} rays/pixel")
    )
    se = heatmap.value_map(ref_se, mask, colour_bar=False)
    cols_err.append(
        caption(
            se, "Reference standard error", f"0 … {ref_se[mask].max():.3f}" if mask.any() else ""
        )
    )
    tiles = cols_lit + cols_ao + cols_err
    h = max(t.shape[0] for t in tiles)
    w = max(t.shape[1] for t in tiles)
    tiles = [np.pad(t, ((0, h - t.shape[0]), (0, w - t.shape[1]), (0, 0))) for t in tiles]
    sheet = grid(tiles, cols=len(cols_lit))
    write_png(
        caption(
            sheet,
            f"{pipe.scene.name} · {pipe.size[0]}×{pipe.size[1]} · r = {pipe.params['r']:.3g} m",
        ),
        out_dir / "sheet.png",
    )
    write_png(grey(ref_a), out_dir / "reference.png")
    write_png(
        heatmap.value_map(ref_se, mask, title="standard error"), out_dir / "reference_stderr.png"
    )


def table(doc: dict) -> str:
    """The metrics as a terminal table."""
    head = (
        f"{'method':8s} {'truth':8s} {'ao ms':>8s} {'filt ms':>8s} {'RMSE':>7s} "
        f"{'cal.RMSE':>8s} {'gain':>6s} {'signed':>7s} {'SSIM':>6s} {'PSNR':>6s}"
    )
    lines = [
        f"{doc['scene']} {doc['size'][0]}x{doc['size'][1]} on {doc['renderer']}",
        f"G-buffer {doc['gbuffer_ms']['median_ms']:.1f} ms; reference "
        f"{doc['reference']['rays_per_pixel']} rays/px in "
        f"{doc['reference']['seconds']:.1f} s",
        head,
        "-" * len(head),
    ]
    for name, m in doc["methods"].items():
        t = m["time_ms"]
        lines.append(
            f"{name:8s} {m['truth']:8s} {t['ao']['median_ms']:8.1f} "
            f"{t['filter']['median_ms']:8.1f} {m['rmse']:7.4f} "
            f"{m['calibrated']['rmse']:8.4f} {m['calibrated']['gain']:6.3f} "
            f"{m['signed_error']:+7.4f} {m['ssim']:6.3f} "
            f"{(m['psnr'] if m['psnr'] is not None else float('inf')):6.2f}"
        )
    return "\n".join(lines)
