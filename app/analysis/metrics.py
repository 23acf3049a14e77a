"""Accuracy of an AO estimate against a ray-traced truth (docs/algorithms.md §5, §5b).

Every metric is taken over a boolean ``mask`` of scene pixels (no sky; crop the guard band
off first, or pass ``guard`` to :func:`scene_mask`). Images are (h, w) float A in [0, 1].

- RMSE, the primary accuracy number; nRMSE = RMSE / std(truth); MAE.
- Mean signed error, mean(estimate − truth): negative = the estimate over-darkens.
- p99 |error|; PSNR = 10·log10(1 / MSE) dB (peak 1; inf when the images are equal).
- SSIM (Wang, Bovik, Sheikh, Simoncelli 2004): Gaussian window σ = 1.5 px, 11 × 11 taps,
  K₁ = 0.01, K₂ = 0.03, dynamic range 1, population (not sample) moments; the map is
  averaged over the mask. SSIM is dominated by Monte-Carlo noise in the truth (a 16-ray
  reference scores 0.85), so read it next to RMSE.
- FLIP (Andersson et al. 2020, ``flip-evaluator``), LDR, the AO taken as linear luminance
  (as the AO views show it), 67 pixels per degree; the mean of its error map over the mask.
  It tracks systematic, visible error.

Pixels outside the mask are set to the truth before the windowed metrics (SSIM, FLIP), so
the sky and the guard band add nothing to them.

Calibration: a tone that does not match the integral is error a gain removes, so each method
is also reported after one least-squares gain γ. The model is what a change of strength does
to first order (exactly, for Alchemy with k = 1 and no clamping, where 1 − A ∝ σ):

    A_γ = clip(1 − γ·(1 − A), 0, 1),   γ* = argmin Σ_mask (1 − γ(1 − A) − T)²
                                           = Σ (1 − A)(1 − T) / Σ (1 − A)².

Fit γ* on one view (:func:`fit_gain`, which also pools several), then :func:`apply_gain` on
the others: for Alchemy, σ* = γ*·σ is the calibrated strength.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
from scipy import ndimage

__all__ = [
    "Metrics",
    "apply_gain",
    "evaluate",
    "fit_gain",
    "flip",
    "mae",
    "mean_signed_error",
    "nrmse",
    "p99_abs_error",
    "psnr",
    "rmse",
    "scene_mask",
    "ssim",
    "ssim_map",
]

SSIM_SIGMA = 1.5
SSIM_RADIUS = 5  # 11 × 11 window
SSIM_K1, SSIM_K2 = 0.01, 0.03
FLIP_PPD = 67.0


def scene_mask(position: np.ndarray, guard: int = 0) -> np.ndarray:
    """(h, w) bool: pixels with geometry (G-buffer position w ≠ 0), ``guard`` px off the edge."""
    m = np.asarray(position)[..., 3] != 0
    if guard > 0:
        m[:guard] = m[-guard:] = False
        m[:, :guard] = m[:, -guard:] = False
    return m


def _pair(estimate, truth, mask):
    e = np.asarray(estimate, np.float64)
    t = np.asarray(truth, np.float64)
    if e.shape != t.shape or e.ndim != 2:
        raise ValueError(f"metrics: estimate {e.shape} and truth {t.shape} must be equal (h, w)")
    m = np.isfinite(t) if mask is None else np.asarray(mask, bool)
    if m.shape != e.shape:
        raise ValueError(f"metrics: mask {m.shape} must match the images {e.shape}")
    if not m.any():
        raise ValueError("metrics: the mask selects no pixel (no geometry in view?)")
    return e, t, m


def _err(estimate, truth, mask) -> np.ndarray:
    e, t, m = _pair(estimate, truth, mask)
    return e[m] - t[m]


def rmse(estimate, truth, mask=None) -> float:
    return float(np.sqrt(np.mean(_err(estimate, truth, mask) ** 2)))


def nrmse(estimate, truth, mask=None) -> float:
    """RMSE / std(truth) over the mask; nan where the truth is constant."""
    _, t, m = _pair(estimate, truth, mask)
    sd = float(np.std(t[m]))
    return rmse(estimate, truth, m) / sd if sd > 0 else math.nan


def mae(estimate, truth, mask=None) -> float:
    return float(np.mean(np.abs(_err(estimate, truth, mask))))


def mean_signed_error(estimate, truth, mask=None) -> float:
    """mean(estimate − truth): negative = the estimate is too dark (over-darkening)."""
    return float(np.mean(_err(estimate, truth, mask)))


def p99_abs_error(estimate, truth, mask=None) -> float:
    return float(np.percentile(np.abs(_err(estimate, truth, mask)), 99))


def psnr(estimate, truth, mask=None, peak: float = 1.0) -> float:
    """10·log10(peak² / MSE) in dB; inf when the images agree exactly."""
    mse = float(np.mean(_err(estimate, truth, mask) ** 2))
    return math.inf if mse == 0 else 10.0 * math.log10(peak * peak / mse)


def _outside_to_truth(estimate, truth, mask):
    e, t, m = _pair(estimate, truth, mask)
    return np.where(m, e, t), t, m


def ssim_map(x: np.ndarray, y: np.ndarray, data_range: float = 1.0) -> np.ndarray:
    """(h, w) float64 SSIM of two (h, w) images, Gaussian window (module doc); edges reflect."""
    x = np.asarray(x, np.float64)
    y = np.asarray(y, np.float64)
    trunc = SSIM_RADIUS / SSIM_SIGMA

    def g(a):
        return ndimage.gaussian_filter(a, SSIM_SIGMA, truncate=trunc, mode="reflect")

    c1 = (SSIM_K1 * data_range) ** 2
    c2 = (SSIM_K2 * data_range) ** 2
    mx, my = g(x), g(y)
    vx = g(x * x) - mx * mx
    vy = g(y * y) - my * my
    cxy = g(x * y) - mx * my
    return ((2 * mx * my + c1) * (2 * cxy + c2)) / ((mx * mx + my * my + c1) * (vx + vy + c2))


def ssim(estimate, truth, mask=None) -> float:
    """Mean SSIM over the mask (pixels outside it take the truth's value first)."""
    e, t, m = _outside_to_truth(estimate, truth, mask)
    return float(np.mean(ssim_map(e, t)[m]))


def flip(estimate, truth, mask=None, ppd: float = FLIP_PPD) -> float:
    """Mean LDR FLIP error over the mask, AO as linear luminance (0 = identical)."""
    import flip_evaluator

    e, t, m = _outside_to_truth(estimate, truth, mask)

    def rgb(a):
        return np.ascontiguousarray(np.repeat(np.clip(a, 0, 1)[..., None], 3, 2), np.float32)

    err, _, _ = flip_evaluator.evaluate(
        rgb(t), rgb(e), "LDR", inputsRGB=False, applyMagma=False, parameters={"ppd": ppd}
    )
    return float(np.mean(np.asarray(err)[..., 0][m]))


# -- calibration ------------------------------------------------------------------------------


def _stack(images) -> list[np.ndarray]:
    if isinstance(images, np.ndarray) and images.ndim == 2:
        return [images]
    return list(images)


def fit_gain(
    estimate: np.ndarray | Sequence[np.ndarray],
    truth: np.ndarray | Sequence[np.ndarray],
    mask: np.ndarray | Sequence[np.ndarray] | None = None,
) -> float:
    """γ* = Σ(1 − A)(1 − T) / Σ(1 − A)² over the mask (module doc); several views pool.

    Raises ValueError when the estimate has no obscurance to scale (A = 1 everywhere)."""
    es, ts = _stack(estimate), _stack(truth)
    ms = [None] * len(es) if mask is None else _stack(mask)
    if not (len(es) == len(ts) == len(ms)):
        raise ValueError("fit_gain: give as many truths and masks as estimates")
    num = den = 0.0
    for e, t, m in zip(es, ts, ms, strict=True):
        e, t, m = _pair(e, t, m)
        a, b = 1.0 - e[m], 1.0 - t[m]
        num += float(np.dot(a, b))
        den += float(np.dot(a, a))
    if den <= 0:
        raise ValueError(
            "fit_gain: the estimate is 1 (no obscurance) on every masked pixel, so no gain "
            "can be fitted; check r and σ"
        )
    return num / den


def apply_gain(estimate: np.ndarray, gain: float) -> np.ndarray:
    """clip(1 − γ·(1 − A), 0, 1) as float32, same shape."""
    e = np.asarray(estimate, np.float32)
    return np.clip(1.0 - np.float32(gain) * (1.0 - e), 0.0, 1.0).astype(np.float32)


# -- all of them --------------------------------------------------------------------------------


@dataclass(frozen=True)
class Metrics:
    """One estimate against one truth over ``pixels`` masked pixels; ``gain`` is the γ
    applied first (None = as shipped). ``flip`` is nan when not computed."""

    rmse: float
    nrmse: float
    mae: float
    signed: float
    p99: float
    psnr: float
    ssim: float
    flip: float
    pixels: int
    gain: float | None = None

    def as_dict(self) -> dict:
        """JSON-safe: nan and inf become None."""
        out = {}
        for k, v in asdict(self).items():
            out[k] = None if isinstance(v, float) and not math.isfinite(v) else v
        return out

    def row(self) -> str:
        """One line for a terminal table."""
        cal = "shipped" if self.gain is None else f"γ={self.gain:.3g}"
        return (
            f"{cal:>10s}  rmse {self.rmse:.4f}  nrmse {self.nrmse:.3f}  mae {self.mae:.4f}  "
            f"signed {self.signed:+.4f}  p99 {self.p99:.3f}  psnr {self.psnr:5.2f} dB  "
            f"ssim {self.ssim:.4f}  flip {self.flip:.4f}"
        )


def evaluate(
    estimate: np.ndarray,
    truth: np.ndarray,
    mask: np.ndarray | None = None,
    *,
    gain: float | None = None,
    with_flip: bool = True,
) -> Metrics:
    """Every metric of ``estimate`` (after ``apply_gain(estimate, gain)`` when a gain is
    given) against ``truth`` over ``mask``."""
    e = np.asarray(estimate, np.float32) if gain is None else apply_gain(estimate, gain)
    _, t, m = _pair(e, truth, mask)
    return Metrics(
        rmse=rmse(e, t, m),
        nrmse=nrmse(e, t, m),
        mae=mae(e, t, m),
        signed=mean_signed_error(e, t, m),
        p99=p99_abs_error(e, t, m),
        psnr=psnr(e, t, m),
        ssim=ssim(e, t, m),
        flip=flip(e, t, m) if with_flip else math.nan,
        pixels=int(m.sum()),
        gain=None if gain is None else float(gain),
    )
