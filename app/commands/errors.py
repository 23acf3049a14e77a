"""aostudio errors: split each method's error into what the screen cannot know, the
estimator's bias, noise and the filter.

    aostudio errors SCENE [camera options] [--size WxH] [--preset FILE] [--set NAME=VALUE ...]
                    [--algo alchemy,vo,hbao] [--rays N] [--thickness T] --out DIR

Writes DIR/errors.json (per method: total, screen_space, estimator, noise and filter, each with
rmse, mean and p99; the thickness T and the settings) and DIR/errors.png (the signed error maps
and stacked bars), and prints the table. See app/analysis/errors.py for what each part is. A
folder that holds earlier results is refused before any work unless ``--force``
(app/fileio.py ResultsFolder).
"""

from __future__ import annotations

from app.analysis import MAX_RAYS, ROTATIONS  # light: the package's __init__ only

# What errors writes into its folder (how earlier results are recognised).
OUTPUTS = ("errors.json", "errors.png")
DEFAULT_SIZE = (320, 180)
DEFAULT_RAYS = 128


def register(sub) -> None:
    from app.algorithms import ALGOS
    from app.commands.options import add_results_options, add_scene_options

    every = ",".join(ALGOS)  # the registry's methods
    p = sub.add_parser(
        "errors",
        help="where the error comes from: screen space, estimator, noise, filter",
        description="For each method, split the filtered AO's error against the ray-traced "
        "world truth into four parts that add up to it per pixel: screen_space (a truth "
        "from the depth buffer alone − the world truth), estimator (the method converged: "
        "maximum samples, many rotations, no filter − the depth-buffer truth), noise (raw "
        "− converged) and filter (filtered − raw). Writes errors.json and errors.png to "
        "--out and prints the table.",
    )
    add_scene_options(p, default_size=DEFAULT_SIZE)
    p.add_argument(
        "--algo",
        default=every,
        metavar="A,B",
        help="methods, comma-separated (default: every method, " + every + ")",
    )
    p.add_argument(
        "--rays",
        type=int,
        default=DEFAULT_RAYS,
        metavar="N",
        help=f"rays per pixel of both truths (default {DEFAULT_RAYS}, at most {MAX_RAYS})",
    )
    p.add_argument(
        "--thickness",
        type=float,
        default=None,
        metavar="T",
        help="depth-buffer truth: solid thickness behind each pixel, m (default T = r)",
    )
    p.add_argument(
        "--rotations",
        type=int,
        default=ROTATIONS,
        metavar="N",
        help=f"frames averaged for the converged estimate (default {ROTATIONS})",
    )
    add_results_options(p)
    p.set_defaults(func=run)


def run(args) -> int:
    import json
    import math

    from app.commands.bench import parse_algos
    from app.commands.options import UsageError, scene_setup
    from app.fileio import ResultsFolder, atomic_write_text

    algos = parse_algos(args.algo)
    if not 1 <= args.rays <= MAX_RAYS:
        raise UsageError(
            f"--rays {args.rays}: must be in [1, {MAX_RAYS}] rays per pixel (past {MAX_RAYS} the "
            "standard error is below 0.002)"
        )
    if args.rotations < 2:
        raise UsageError(f"--rotations {args.rotations}: must be >= 2")
    if args.thickness is not None and not (math.isfinite(args.thickness) and args.thickness > 0):
        raise UsageError(f"--thickness {args.thickness}: must be a length > 0 (m)")
    folder = ResultsFolder(args.out, "errors", OUTPUTS, force=args.force)
    folder.check()
    scene, camera, params = scene_setup(args)

    from app.analysis import errors
    from app.gl.context import create_context
    from app.pipeline import Pipeline
    from app.views import write_png

    ctx = create_context()
    try:
        pipe = Pipeline(ctx, scene, args.size, params)
        try:
            dec = errors.decompose(
                pipe,
                camera,
                algos,
                rays=args.rays,
                thickness=args.thickness,
                rotations=args.rotations,
                progress=None,
            )
        finally:
            pipe.release()
    finally:
        ctx.release()
    doc = errors.summary(dec, scene=scene.name, size=args.size, params=params)
    w, h = args.size
    title = (
        f"{scene.name} · {w}×{h} · r = {dec.r:.3g} m · T = {dec.thickness:.3g} m · "
        f"{dec.rays} rays/pixel"
    )
    with folder.writing() as written:
        write_png(errors.picture(dec, title), folder.path / "errors.png")
        atomic_write_text(folder.path / "errors.json", json.dumps(doc, indent=2) + "\n")
    folder.finish(written)
    print(errors.table(doc))
    print(args.out / "errors.png")
    print(args.out / "errors.json")
    return 0
