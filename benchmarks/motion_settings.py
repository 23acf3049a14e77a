"""Which settings drive flicker: the motion figures of every method at the shipped defaults and
with one setting changed at a time, on repository scenes along one camera path.

    PYTHONPATH=. python3 benchmarks/motion_settings.py [--scenes A,B] [--size 320x180]
                 [--path orbit:20] [--frames 12] [--only s,lod,...]

Prints a markdown table per scene (flicker RMS and view dependence RMS of each method, ratio
to the shipped defaults) for docs/speed-accuracy.md "In motion". No truth is traced (flicker
and view dependence need none), so a run takes a minute or two per scene on llvmpipe.
"""

from __future__ import annotations

import argparse
import sys
import time

from app.algorithms import ALGOS, REGISTRY
from app.analysis import motion
from app.camera_path import cameras, parse_path
from app.commands.options import parse_size
from app.frontend import load_scene_arg, resolve_camera, resolve_params
from app.gl.context import create_context, renderer_name
from app.pipeline import Pipeline

# One change at a time from the shipped defaults (the list: s, B, the LOD fade, r′
# clamps, filter R, ao_scale, the pattern).
CHANGES = (
    {},
    {"s": 4},
    {"s": 24},
    {"max_bands": 1},
    {"lod": False},
    {"r_min_px": 0.0},
    {"r_min_px": 8.0},
    {"r_max_px": 32.0},
    {"hbao_max_radius_px": 32.0},
    {"filter_radius": 0},
    {"filter_radius": 3},
    {"ao_scale": 0.5},
    {"noise": "rotated"},
    {"vo_samples": 24},
    {"hbao_directions": 16},
)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default="assets/gear_stage.glb,assets/scenes/ToyCar/ToyCar.gltf")
    ap.add_argument("--size", type=parse_size, default=(320, 180))
    ap.add_argument("--path", default="orbit:20")
    ap.add_argument("--frames", type=int, default=12)
    ap.add_argument(
        "--only", default="", metavar="A,B", help="only the changes of these parameters"
    )
    args = ap.parse_args()
    only = set(filter(None, args.only.split(",")))
    changes = [c for c in CHANGES if not c or not only or set(c) & only]
    ctx = create_context()
    print(f"renderer: {renderer_name(ctx)}; {args.path}, {args.frames} frames, {args.size}")
    for path in args.scenes.split(","):
        scene = load_scene_arg(path)
        cam = resolve_camera(scene, args.size)
        base = resolve_params(scene, say=lambda s: None, camera=cam)
        cams = cameras(parse_path(args.path), cam, args.frames, scene.bounds)
        pipe = Pipeline(ctx, scene, args.size, base)
        rows, ref = [], None
        t0 = time.perf_counter()
        for change in changes:
            pipe.set_params(base.replace(**change))
            run = motion.run_motion(pipe, cams, ALGOS, rays=0, keep=False, progress=False)
            doc = run.summary()
            figs = {
                a: (m["flicker"]["rms"], m["view_dependence"]["rms"])
                for a, m in doc["methods"].items()
            }
            ref = ref or figs
            rows.append((change, figs))
            print(f"  {change or 'shipped'}: {figs}", file=sys.stderr)
        pipe.release()
        print(f"\n### {scene.name} ({time.perf_counter() - t0:.0f} s)\n")
        head = " | ".join(
            f"{REGISTRY[a].short} flicker (×) | {REGISTRY[a].short} view dep." for a in ALGOS
        )
        print(f"| setting | {head} |")
        print("|---" * (1 + 2 * len(ALGOS)) + "|")
        for change, figs in rows:
            name = ", ".join(f"{k} = {v}" for k, v in change.items()) or "shipped defaults"
            cells = []
            for a in ALGOS:
                f, v = figs[a]
                ratio = f"{f / ref[a][0]:.2f}" if ref[a][0] > 0 else "-"
                cells.append(f"{f:.4f} ({ratio})")
                cells.append(f"{v:.4f}")
            print(f"| {name} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
