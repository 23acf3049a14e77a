"""aostudio sweep: time and score a grid of settings; CSV, JSON, Pareto plot and front table.

    aostudio sweep SCENE [camera options] [--size WxH] --algo alchemy,vo,hbao
                   --grid NAME=v1,v2,... [--grid ...] --out DIR
                   [--preset FILE] [--set ...] [--rays N] [--calibration-rays N]
                   [--no-calibration] [--rounds N] [--repeat N]
                   [--metric rmse|calibrated_rmse|flicker] [--truth world|screen [--thickness T]]

See app/analysis/sweep.py for what is measured. Writes DIR/points.csv, DIR/points.json and
DIR/pareto.png, and prints the Pareto front. ``--scenes GLOB`` instead of SCENE sweeps a
library, one scene per task (app/commands/sweep_library.py).
"""

from __future__ import annotations

import sys

from app.analysis import ROUNDS  # light: the package's __init__ only


def register(sub) -> None:
    from app.algorithms import ALGOS
    from app.commands.options import add_results_options, add_scene_options

    every = ",".join(ALGOS)  # the registry's methods
    p = sub.add_parser(
        "sweep",
        help="time and score a grid of settings against the ray-traced truth; Pareto front",
        description="For every algorithm and every combination of the --grid values that "
        "applies to it: error of the filtered AO against the cached ray-traced reference "
        "(--truth world) or the depth-buffer truth (--truth screen) (RMSE, SSIM, signed "
        "error; as shipped and calibrated), and time per pass, measured "
        "round-robin over --rounds rounds after every point's warm-up (median, quartiles, "
        "min-max). Two costs count as different only where their interquartile ranges do "
        "not overlap. Writes points.csv, points.json and pareto.png to --out and prints the "
        "front.",
    )
    add_scene_options(p)
    p.add_argument(
        "--algo",
        default=every,
        metavar="A,B",
        help="algorithms, comma-separated (default: every method, " + every + ")",
    )
    p.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="NAME=v1,v2",
        help="values of one parameter (repeatable; the product is swept). Names from "
        "`aostudio params`: Alchemy's (s, samples_per_band, max_bands, r, sigma, k, ...) apply "
        "to alchemy, vo_* to vo, hbao_* to hbao, the rest (filter_radius, ao_scale, ...) to all",
    )
    add_results_options(p)
    p.add_argument(
        "--rays",
        type=int,
        default=64,
        metavar="N",
        help="reference rays per pixel for the main view (default 64; cached on disk)",
    )
    p.add_argument(
        "--calibration-rays",
        type=int,
        default=32,
        metavar="N",
        help="reference rays per pixel for the calibration view (default 32)",
    )
    p.add_argument(
        "--no-calibration",
        action="store_true",
        help="skip the calibration view (no calibrated errors)",
    )
    p.add_argument(
        "--rounds",
        type=int,
        default=ROUNDS,
        metavar="N",
        help="interleaved timing rounds: each times every point once, in the grid's order, "
        f"after one warm-up of each (default {ROUNDS})",
    )
    p.add_argument(
        "--repeat",
        type=int,
        default=1,
        metavar="N",
        help="timed frames per point in each round (default 1; a point gets rounds x repeat)",
    )
    p.add_argument(
        "--metric",
        choices=("rmse", "calibrated_rmse", "flicker"),
        default="rmse",
        help="the error axis of the front and the plot (default rmse, as shipped; flicker: "
        "RMS of A_t - A_t-1 at co-visible points, each point rendered along a short orbit "
        "from the camera, app/analysis/motion.py PROBE_ORBIT_DEG and PROBE_FRAMES)",
    )
    add_truth_options(p)
    from app.commands.library import add_library_options

    add_library_options(
        p,
        "the sweep",
        "DIR/<scene>/ gets each scene's points.csv, points.json and pareto.png, and "
        "DIR/index.html, index.md, index.json every scene's front",
    )
    p.set_defaults(func=run)


def add_truth_options(p) -> None:
    """--truth world|screen and --thickness T (shared by sweep and tune). --truth is checked
    by :func:`check_truth_options`, not by argparse, so a bad value is one line and status 2."""
    p.add_argument(
        "--truth",
        default="world",
        metavar="world|screen",
        help="what the error is measured against: world (default), the ray-traced reference "
        "against the scene's triangles; screen, the same rays marched against the depth "
        "buffer: what a screen-space method can know",
    )
    p.add_argument(
        "--thickness",
        type=float,
        default=None,
        metavar="T",
        help="with --truth screen: solid thickness behind each pixel, m (default T = r)",
    )


def check_truth_options(args) -> None:
    """A UsageError for a --truth other than world or screen, or a --thickness that is not a
    length > 0 or is given without --truth screen."""
    import math

    from app.commands.options import UsageError

    if args.truth not in ("world", "screen"):
        raise UsageError(f"--truth {args.truth}: must be world or screen")
    if args.thickness is None:
        return
    if not (math.isfinite(args.thickness) and args.thickness > 0):
        raise UsageError(f"--thickness {args.thickness}: must be a length > 0 (m)")
    if args.truth != "screen":
        raise UsageError(
            f"--thickness {args.thickness:g}: only the depth-buffer truth has a thickness; "
            "add --truth screen, or drop --thickness"
        )


# What sweep writes into its folder (how earlier results are recognised).
OUTPUTS = ("points.csv", "points.json", "pareto.png")


def run(args) -> int:
    from app.analysis import sweep
    from app.commands.bench import parse_algos
    from app.commands.options import UsageError, scene_setup
    from app.fileio import ResultsFolder
    from app.gl.context import create_context

    check_truth_options(args)
    algos = parse_algos(args.algo)
    if not args.grid:
        raise UsageError("sweep needs at least one --grid NAME=v1,v2 (e.g. --grid s=6,12,24)")
    for flag, value in (
        ("--repeat", args.repeat),
        ("--rounds", args.rounds),
        ("--rays", args.rays),
    ):
        if value < 1:
            raise UsageError(f"{flag} {value}: must be >= 1")
    if args.calibration_rays < 1:
        raise UsageError(f"--calibration-rays {args.calibration_rays}: must be >= 1")
    if args.metric == "calibrated_rmse" and args.no_calibration:
        raise UsageError(
            "--metric calibrated_rmse needs the calibration view; drop --no-calibration"
        )
    grid = sweep.parse_grid(args.grid)
    if args.scenes is not None:
        from app.commands.sweep_library import run_library

        return run_library(args, algos, grid)
    from app.commands.library import refuse_executor_without_library

    refuse_executor_without_library(args)
    folder = ResultsFolder(args.out, "sweep", OUTPUTS, force=args.force)
    folder.check()
    scene, camera, base = scene_setup(args)
    ctx = create_context()
    try:
        result = sweep.run_sweep(
            ctx,
            scene,
            camera,
            args.size,
            base,
            algos,
            grid,
            rays=args.rays,
            calibration_rays=args.calibration_rays,
            calibrate=not args.no_calibration,
            repeat=args.repeat,
            rounds=args.rounds,
            metric=args.metric,
            truth=args.truth,
            thickness=args.thickness,
            progress=None,
            say=lambda text: print(text, file=sys.stderr),
        )
    finally:
        ctx.release()
    with folder.writing() as written:
        paths = {k: folder.final(p) for k, p in sweep.write_outputs(result, folder.path).items()}
    folder.finish(written)
    m = result.meta
    for algo, combo, why in result.skipped:
        print(f"skipped {algo} {combo}: {why}", file=sys.stderr)
    print(
        f"{m['scene']} {m['size'][0]}x{m['size'][1]} on {m['renderer']}: {len(result.points)} "
        f"points; time = {m['time']}; median of {m['rounds'] * m['repeat']} frames per point "
        f"({m['rounds']} interleaved rounds of {m['repeat']}) after {m['warmup']} warm-up; "
        f"errors vs the {sweep.truth_label(m['truth_source'], m['thickness'])}"
    )
    print(
        f"Pareto front ({result.metric}, all algorithms; costs differ only where their "
        "interquartile ranges do not overlap):"
    )
    print(sweep.front_table(result.points, result.metric))
    for key in ("csv", "json", "png"):
        print(paths[key])
    return 0
