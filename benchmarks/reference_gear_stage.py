"""Time the ray-traced reference on the gear stage and score Alchemy AO against it.

    PYTHONPATH=. python3 benchmarks/reference_gear_stage.py [--size 640x360] [--rays 256]
        [--out out/reference_gear_stage] [--no-cache]

Two views: the file's camera ("main") and a second one ("side"). For each it renders Alchemy
AO at the scene defaults (app.params.scene_defaults), traces the reference (binary AO and
Alchemy's g from the same rays), and writes PNGs: the reference A_g and A_ao, their standard
error maps, Alchemy filtered, and the signed error maps. It prints the tracing time and the
metrics of Alchemy filtered against A_g and A_ao, as shipped and calibrated (the gain fitted on
"main", applied to "side", and the other way round).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from app import DEFAULT_SCENE
from app.algorithms import PRIMARY
from app.analysis import heatmap, metrics
from app.analysis.reference import reference_for
from app.camera import Camera, clip_planes_for
from app.gl.context import create_context
from app.params import Params, scene_defaults
from app.pipeline import Pipeline
from app.scene import load_scene
from app.views import grid, write_png


def grey(a: np.ndarray) -> np.ndarray:
    """A as the AO views show it: linear luminance, sRGB-encoded."""
    a = np.clip(a, 0, 1)
    s = np.where(a <= 0.0031308, 12.92 * a, 1.055 * np.power(a, 1 / 2.4) - 0.055)
    return np.repeat(np.round(s * 255).astype(np.uint8)[..., None], 3, 2)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="640x360")
    ap.add_argument("--rays", type=int, default=256)
    ap.add_argument("--out", type=Path, default=Path("out/reference_gear_stage"))
    ap.add_argument("--no-cache", action="store_true")
    args = ap.parse_args(argv)
    size = tuple(int(v) for v in args.size.lower().split("x"))

    scene = load_scene(DEFAULT_SCENE)
    params = Params(scene_defaults(scene.diagonal))
    views = {
        "main": scene.cameras[0],
        "side": clip_planes_for(Camera((-5.2, 2.4, 3.6), (0.4, 0.6, -0.2), 45.0), scene.bounds),
    }
    pipe = Pipeline(create_context(), scene, size, params)
    print(
        f"{scene.name}: {scene.triangle_count} triangles, r = {params.r:.4g} m, "
        f"σ = {params.sigma:.4g}, {size[0]}x{size[1]}, {args.rays} rays/pixel"
    )
    frames = {}
    for name, cam in views.items():
        pipe.render(cam)
        t0 = time.perf_counter()
        ref = reference_for(
            pipe, falloff=PRIMARY.truth, rays=args.rays, cache=not args.no_cache, progress=True
        )
        wall = time.perf_counter() - t0
        how = "loaded from cache" if ref.from_cache else "traced"
        rays = int(ref.mask.sum()) * args.rays
        print(
            f"[{name}] reference {how}: tracing {ref.seconds:.2f} s "
            f"({rays / max(ref.seconds, 1e-9) / 1e6:.1f} Mrays/s over {ref.mask.sum()} scene "
            f"pixels), call {wall:.2f} s"
        )
        A_ao, se_ao = ref.get("ao")
        est = pipe.read_ao("filtered")
        frames[name] = dict(
            est=est,
            raw=pipe.read_ao("raw"),
            g=ref.A,
            se_g=ref.stderr,
            ao=A_ao,
            se_ao=se_ao,
            mask=ref.mask,
            lit=pipe.image("lit"),
        )
        for key, se in (("g", ref.stderr), ("ao", se_ao)):
            m = ref.mask
            print(
                f"  stderr A_{key}: median {np.median(se[m]):.4f}, p99 "
                f"{np.percentile(se[m], 99):.4f}, max {se[m].max():.4f}"
            )

    args.out.mkdir(parents=True, exist_ok=True)
    for name, f in frames.items():
        m = f["mask"]
        tiles = [
            heatmap.label(grey(f["est"]), "Alchemy filtered", "scene defaults"),
            heatmap.label(grey(f["g"]), "reference A_g", f"{args.rays} rays, u = r/π"),
            heatmap.label(grey(f["ao"]), "reference A_ao", f"{args.rays} rays, binary within r"),
            heatmap.label(heatmap.value_map(f["se_g"], m, title="std. error"), "stderr A_g"),
        ]
        write_png(grid(tiles, cols=2), args.out / f"{name}_sheet.png")
        write_png(grey(f["g"]), args.out / f"{name}_reference_g.png")
        write_png(grey(f["ao"]), args.out / f"{name}_reference_ao.png")
        write_png(
            heatmap.value_map(f["se_ao"], m, title="std. error"), args.out / f"{name}_stderr_ao.png"
        )

    print("\nAlchemy filtered vs the reference (fit the gain on one view, apply to the other):")
    for truth in ("g", "ao"):
        gains = {n: metrics.fit_gain(f["est"], f[truth], f["mask"]) for n, f in frames.items()}
        for name, f in frames.items():
            other = "side" if name == "main" else "main"
            shipped = metrics.evaluate(f["est"], f[truth], f["mask"])
            cal = metrics.evaluate(f["est"], f[truth], f["mask"], gain=gains[other])
            print(f"  A_{truth} [{name}]  {shipped.row()}")
            print(f"  A_{truth} [{name}]  {cal.row()}  (fitted on {other})")
            maps = [
                heatmap.label(
                    heatmap.signed_error_map(f["est"], f[truth], f["mask"]),
                    f"Alchemy − A_{truth}",
                    f"shipped: rmse {shipped.rmse:.3f}",
                ),
                heatmap.label(
                    heatmap.signed_error_map(
                        metrics.apply_gain(f["est"], gains[other]), f[truth], f["mask"]
                    ),
                    f"γ·Alchemy − A_{truth}",
                    f"γ = {gains[other]:.3g} (from {other}): rmse {cal.rmse:.3f}",
                ),
            ]
            write_png(grid(maps, cols=2), args.out / f"{name}_error_{truth}.png")
    print(f"\nwrote {args.out}/", file=sys.stderr)
    pipe.release()
    return 0


if __name__ == "__main__":
    sys.exit(main())
