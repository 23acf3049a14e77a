"""aostudio compare: Alchemy, VO, HBAO and the ray-traced truth on one frame.

    aostudio compare SCENE [camera options] [--size WxH] [--preset FILE] [--set ...]
                     [--rays N] --out DIR

Writes DIR/sheet.png (environment only, Alchemy raw, each method filtered and the reference,
lit and as AO, with signed error maps), DIR/error_<method>.png, DIR/reference.png and
DIR/metrics.json, and prints the metrics table. A folder that holds earlier results is
refused before any work unless ``--force``; the new run is built beside DIR and swapped in
whole (app/fileio.py ResultsFolder).
"""

from __future__ import annotations

# What compare writes into its folder (how earlier results are recognised).
OUTPUTS = (
    "sheet.png",
    "error_*.png",
    "reference.png",
    "reference_stderr.png",
    "metrics.json",
)


def register(sub) -> None:
    from app.commands.options import add_results_options, add_scene_options

    p = sub.add_parser("compare", help="Alchemy vs VO vs HBAO vs the ray-traced reference")
    add_scene_options(p, default_size=(640, 360))
    p.add_argument(
        "--rays",
        type=int,
        default=256,
        metavar="N",
        help="reference rays per pixel for the main view (default 256)",
    )
    p.add_argument(
        "--calibration-rays",
        type=int,
        default=64,
        metavar="N",
        help="rays per pixel for the calibration view (default 64)",
    )
    p.add_argument(
        "--repeat", type=int, default=3, metavar="N", help="timed runs per pass (default 3)"
    )
    add_results_options(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from app.analysis.compare import run_compare
    from app.commands.options import UsageError, scene_setup
    from app.fileio import ResultsFolder
    from app.gl.context import create_context

    for flag, n in (
        ("--rays", args.rays),
        ("--calibration-rays", args.calibration_rays),
        ("--repeat", args.repeat),
    ):
        if n < 1:
            raise UsageError(f"{flag} {n}: must be >= 1")
    folder = ResultsFolder(args.out, "compare", OUTPUTS, force=args.force)
    folder.check()
    scene, camera, params = scene_setup(args)
    ctx = create_context()
    try:
        with folder.writing() as written:
            run_compare(
                ctx,
                scene,
                camera,
                args.size,
                params,
                folder.path,
                rays=args.rays,
                calibration_rays=args.calibration_rays,
                repeat=args.repeat,
            )
    finally:
        ctx.release()
    folder.finish(written)
    print(args.out / "sheet.png")
    print(args.out / "metrics.json")
    return 0
