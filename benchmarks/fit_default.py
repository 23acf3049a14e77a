"""Fit the shipped Alchemy strength σ/r (app.params.SIGMA_PER_R) over the repository's scenes.

    .venv/bin/python benchmarks/fit_default.py [--size 320x180] [--rays 128] [--k 1,2]
        [--truth alchemy|ao]

What. For each scene (the ten in assets/scenes and the gear stage) two views: the scene's
default camera (the file's camera 0 where it has one, as the CLI takes it) and that camera
orbited by 25° about its target (app.analysis.compare.CALIBRATION_ORBIT_DEG). Each view gets
the ray-traced truth (app.analysis.reference, ``--rays`` rays per pixel, cached on disk) with
the falloff that ``compare`` and ``sweep`` score Alchemy against: Alchemy's own g with
u = r/π (``--truth ao``: binary AO within r instead). Alchemy is rendered at the scene
defaults (r = 3 % of the bounding-box diagonal, ε, s, filter …) with σ = c·r, and its filtered
A is scored by the RMSE pooled over the scene's two views.

How.

- Every scene's RMSE is tabulated on a geometric grid of c = σ/r (0.08 … 1.2, steps of 2 %),
  then refined (bounded Brent in log c). The *calibrated* RMSE of a scene is at its own best c
  (rendered, not a gain applied afterwards, so the clamp max(0, ·) is honoured). The fitted
  gain γ (metrics.fit_gain at the old default c = 1, as ``compare`` fits it) is printed beside
  it: for k = 1 it would be the best c but for the clamp, which at c = 1 caps the darkest
  pixels, so γ comes out 5–30 % above it.
- The fit: c minimising the mean over a set of scenes of MSE(c) / MSE(best c of that scene),
  so every scene counts by its excess over its own floor (the target is a ratio of RMSEs), not
  by its size or its floor. The shipped value is the fit over all eleven scenes, rounded to two
  significant digits.
- Out of sample, two ways. Half split: c fitted on every other scene in alphabetical order
  (FIT_SET, five scenes), rounded likewise, and scored on the six others (the gear stage among
  them). Leave one out (LOO): c fitted on the ten other scenes, unrounded, scores the eleventh.
- k: for each ``--k`` value, c is refitted on the half split's fit set at that k and the
  held-out scenes are scored against the k = 1 calibrated floor (k > 1 helps only if it lowers
  that).

Prints progress to stderr, then Markdown tables: per scene (gain, best σ/r, RMSE at σ = r, at
the shipped value and calibrated, the half-split and LOO ratios), k, and candidate values.
Takes about 3 minutes on 2 shared cores under llvmpipe at 320×180, 128 rays, ``--k 1,2``
(about 6000 Alchemy renders of 15–40 ms; tracing the 22 views takes 20 s the first time and
is cached on disk after that); each further k adds about a minute.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import minimize_scalar

from app import DEFAULT_SCENE, ROOT
from app.algorithms import PRIMARY
from app.analysis import metrics, reference
from app.analysis.compare import CALIBRATION_ORBIT_DEG, orbit
from app.analysis.tune import pooled_rmse
from app.gl.context import create_context, renderer_name
from app.gl.programs import ProgramCache
from app.params import Params, scene_defaults
from app.pipeline import Pipeline
from app.scene import load_scene

OLD_SIGMA_PER_R = 1.0  # σ = r, the default before this fit
G = PRIMARY.truth  # the falloff g that σ is fitted to (the method whose default this is)
# Every other scene in alphabetical order; the rest and the gear stage are held out.
FIT_SET = ("ArmorKnight", "Ingenuity", "JapaneseTemple", "SampleBuilding", "SteampunkRobot")
GRID = tuple(float(x) for x in np.geomspace(0.08, 1.2, 138))  # ≈ 2 % steps
LOG_BOUNDS = (math.log(0.02), math.log(3.0))


def say(*a) -> None:
    print(*a, file=sys.stderr, flush=True)


def scene_paths() -> list[Path]:
    root = ROOT / "assets" / "scenes"
    out = []
    for d in sorted(p for p in root.iterdir() if p.is_dir() and p.name != "LICENSES"):
        out += sorted(d.glob(f"{d.name}.gltf")) + sorted(d.glob(f"{d.name}.glb"))
    return out + [DEFAULT_SCENE]


class SceneFit:
    """One scene, two views, its truth; renders Alchemy at any σ/r and k (cached)."""

    def __init__(self, ctx, programs, path: Path, size, rays: int, truth: str):
        self.scene = load_scene(path)
        self.name = self.scene.name if path != DEFAULT_SCENE else "gear_stage"
        self.base = Params(scene_defaults(self.scene.diagonal))
        self.r = float(self.base.r)
        cam0 = self.scene.default_camera(size[0] / size[1])
        self.cameras = [cam0, orbit(cam0, CALIBRATION_ORBIT_DEG)]
        self.pipes, self.truths, self.masks = [], {G: [], "ao": []}, []
        self.trace_s, self.cached = 0.0, True
        for cam in self.cameras:
            pipe = Pipeline(ctx, self.scene, size, self.base, programs=programs)
            pipe.render(cam)
            res = reference.reference_for(pipe, falloff=G, rays=rays, progress=None)
            self.trace_s += res.seconds
            self.cached &= res.from_cache
            for f in self.truths:
                self.truths[f].append(res.get(f)[0])
            self.masks.append(res.mask)
            self.pipes.append(pipe)
        self.truth = truth
        self._cache: dict[tuple, list[np.ndarray]] = {}

    def release(self) -> None:
        for p in self.pipes:
            p.release()

    def estimates(self, c: float, k: float = 1.0) -> list[np.ndarray]:
        key = (round(c, 12), k)
        if key not in self._cache:
            params = self.base.replace(sigma=min(c * self.r, 100.0), k=k)
            out = []
            for pipe, cam in zip(self.pipes, self.cameras, strict=True):
                pipe.set_params(params)
                pipe.render(cam, reuse_gbuffer=True)
                out.append(pipe.read_ao("filtered"))
            self._cache[key] = out
        return self._cache[key]

    def rmse(self, c: float, k: float = 1.0) -> float:
        return pooled_rmse(self.estimates(c, k), self.truths[self.truth], self.masks)[0]

    def gain(self, c: float = OLD_SIGMA_PER_R, truth: str | None = None) -> float:
        return metrics.fit_gain(self.estimates(c), self.truths[truth or self.truth], self.masks)

    def best(self, k: float = 1.0) -> tuple[float, float]:
        """(best c, its RMSE): the grid's minimum, refined by bounded Brent in log c."""
        errs = [self.rmse(c, k) for c in GRID]
        i = int(np.argmin(errs))
        lo = math.log(GRID[i - 1]) if i > 0 else LOG_BOUNDS[0]
        hi = math.log(GRID[i + 1]) if i + 1 < len(GRID) else LOG_BOUNDS[1]
        res = minimize_scalar(
            lambda x: self.rmse(math.exp(x), k),
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": 2e-3},
        )
        if res.fun < errs[i]:
            return math.exp(res.x), float(res.fun)
        return GRID[i], errs[i]


def fit_c(fits: list[SceneFit], floors: dict[str, float], k: float = 1.0) -> float:
    """c minimising mean_i MSE_i(c) / floor_i² over ``fits`` (module doc)."""

    def objective(c: float) -> float:
        return float(np.mean([(f.rmse(c, k) / floors[f.name]) ** 2 for f in fits]))

    vals = [objective(c) for c in GRID]
    i = int(np.argmin(vals))
    lo = math.log(GRID[i - 1]) if i > 0 else LOG_BOUNDS[0]
    hi = math.log(GRID[i + 1]) if i + 1 < len(GRID) else LOG_BOUNDS[1]
    res = minimize_scalar(
        lambda x: objective(math.exp(x)), bounds=(lo, hi), method="bounded", options={"xatol": 2e-3}
    )
    return math.exp(res.x) if res.fun < vals[i] else GRID[i]


def round_sig(x: float, digits: int = 2) -> float:
    return float(f"{x:.{digits - 1}e}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="320x180")
    ap.add_argument("--rays", type=int, default=128)
    ap.add_argument("--k", default="1,2", help="contrast exponents to try (comma list)")
    ap.add_argument("--truth", default=G, choices=(G, "ao"))
    args = ap.parse_args(argv)
    size = tuple(int(v) for v in args.size.lower().split("x"))
    ks = [float(v) for v in args.k.split(",")]
    if 1.0 not in ks:
        ks.insert(0, 1.0)

    t0 = time.perf_counter()
    ctx = create_context()
    programs = ProgramCache(ctx)
    paths = scene_paths()
    fits: list[SceneFit] = []
    try:
        for i, path in enumerate(paths, 1):
            t = time.perf_counter()
            say(f"[{i}/{len(paths)}] {path.stem}: truth at {args.rays} rays/pixel, 2 views …")
            f = SceneFit(ctx, programs, path, size, args.rays, args.truth)
            fits.append(f)
            say(
                f"    r = {f.r:.4g} m; {'cached' if f.cached else f'traced in {f.trace_s:.0f} s'}"
                f" ({time.perf_counter() - t:.0f} s)"
            )

        # Every scene's own best c at k = 1: its calibrated floor.
        best: dict[str, tuple[float, float]] = {}
        for i, f in enumerate(fits, 1):
            say(f"[{i}/{len(fits)}] {f.name}: RMSE over {len(GRID)} values of σ/r …")
            best[f.name] = f.best()
        floors = {n: b[1] for n, b in best.items()}

        fit_set = [f for f in fits if f.name in FIT_SET]
        say("fitting σ/r on the fit set …")
        c_fit = fit_c(fit_set, floors)
        c_half = round_sig(c_fit)
        loo = {}
        for i, f in enumerate(fits, 1):
            say(f"[{i}/{len(fits)}] leave-one-out: fitting without {f.name} …")
            loo[f.name] = fit_c([g for g in fits if g is not f], floors)
        c_all = fit_c(fits, floors)
        c_ship = round_sig(c_all)

        ktab = []
        for k in ks:
            say(f"k = {k:g}: fitting σ/r on the fit set …")
            ck = c_fit if k == 1.0 else fit_c(fit_set, floors, k)
            ratios = [f.rmse(ck, k) / floors[f.name] for f in fits if f.name not in FIT_SET]
            ktab.append((k, ck, float(np.mean(ratios)), float(np.max(ratios))))

        from app import params as app_params

        print(f"\nAlchemy σ/r fit: {size[0]}x{size[1]}, {args.rays} rays/pixel, 2 views per scene")
        print(f"truth: {args.truth} ({'g, u = r/π' if args.truth == G else 'binary'})")
        print(f"renderer: {renderer_name(ctx)}")
        print(f"all {len(fits)} scenes: σ/r = {c_all:.4f} → shipped {c_ship:g}")
        print(f"half split, fit set ({len(fit_set)} scenes): σ/r = {c_fit:.4f} → {c_half:g}")
        print(f"app.params.SIGMA_PER_R = {app_params.SIGMA_PER_R:g}")
        print()
        print(
            "| scene | r (m) | gain γ at σ = r | best σ/r | shipped RMSE, σ = r "
            f"| shipped RMSE, σ = {c_ship:g}·r | calibrated RMSE | ratio "
            f"| half split | ratio at σ = {c_half:g}·r | LOO σ/r | LOO ratio |"
        )
        print("|---|---|---|---|---|---|---|---|---|---|---|---|")
        ratios_out, loo_ratios = [], []
        for f in fits:
            cb, eb = best[f.name]
            old, new = f.rmse(OLD_SIGMA_PER_R), f.rmse(c_ship)
            lr = f.rmse(loo[f.name]) / eb
            loo_ratios.append(lr)
            inside = f.name in FIT_SET
            half = f.rmse(c_half) / eb
            if not inside:
                ratios_out.append(half)
            print(
                f"| {f.name} | {f.r:.3g} | {f.gain():.3f} | {cb:.3f} | {old:.4f} | {new:.4f} "
                f"| {eb:.4f} | {new / eb:.3f} | {'in' if inside else 'out'} | {half:.3f} "
                f"| {loo[f.name]:.3f} | {lr:.3f} |"
            )
        print()
        print(
            f"half split, held out: ratio mean {np.mean(ratios_out):.3f}, "
            f"worst {np.max(ratios_out):.3f}; LOO mean {np.mean(loo_ratios):.3f}, "
            f"worst {np.max(loo_ratios):.3f}"
        )
        other = "ao" if args.truth == G else G
        gains = [f.gain(truth=other) for f in fits]
        print(
            f"gain at σ = r against the other truth ({other}): median {np.median(gains):.3f} "
            f"(range {min(gains):.3f} … {max(gains):.3f})"
        )
        print()
        print("| k | σ/r fitted on the fit set | held-out RMSE / k = 1 floor: mean | worst |")
        print("|---|---|---|---|")
        for k, ck, mean, worst in ktab:
            print(f"| {k:g} | {ck:.3f} | {mean:.3f} | {worst:.3f} |")
        print()
        print("| σ/r | held out: mean ratio | worst | all scenes: mean ratio | worst |")
        print("|---|---|---|---|---|")
        for name, c in (
            (f"{c_ship:g} (all scenes, shipped)", c_ship),
            (f"{c_half:g} (half split's fit set)", c_half),
            ("1/π", 1 / math.pi),
            ("1 (old)", OLD_SIGMA_PER_R),
        ):
            every = {f.name: f.rmse(c) / floors[f.name] for f in fits}
            out = [v for n, v in every.items() if n not in FIT_SET]
            print(
                f"| {name} | {np.mean(out):.3f} | {max(out):.3f} "
                f"| {np.mean(list(every.values())):.3f} | {max(every.values()):.3f} |"
            )
        renders = sum(len(f._cache) * len(f.pipes) for f in fits)
        print(f"\n{renders} renders; {time.perf_counter() - t0:.0f} s in all")
    finally:
        for f in fits:
            f.release()
    return 0


if __name__ == "__main__":
    sys.exit(main())
