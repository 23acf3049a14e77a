"""aostudio motion: flicker and view dependence of each method along a camera path.

    aostudio motion SCENE [camera options] [--algo A,B] [--path orbit[:DEG]|dolly[:M]|pan[:DEG]|
                   static|FILE.json] [--frames N] [--size WxH] [--preset FILE] [--set ...]
                   [--rays N] --out DIR [--force]

The path starts at the camera every other command would use (the camera options). Writes
DIR/motion.json (per method flicker, view dependence, RMSE per frame, co-visible fraction;
the truth's own flicker; see app/analysis/motion.py), DIR/motion.png (curves and the worst
pair's flicker heat maps) and DIR/motion_anim.png (an animated PNG: lit and raw A per
method, each frame labelled), and prints the table. A folder that holds earlier results is
refused before any work unless ``--force`` (app/fileio.py ResultsFolder).
"""

from __future__ import annotations

from app.analysis import MOTION_RAYS as DEFAULT_RAYS  # light: the package's __init__ only

# What motion writes into its folder (how earlier results are recognised).
OUTPUTS = ("motion.json", "motion.png", "motion_anim.png")
DEFAULT_SIZE = (320, 180)
DEFAULT_FRAMES = 24
DEFAULT_PATH = "orbit"


def register(sub) -> None:
    from app.commands.options import add_results_options, add_scene_options

    p = sub.add_parser(
        "motion",
        help="temporal coherence: flicker and view dependence along a camera path",
        description="Render every frame of a camera path for each method with the shaders "
        "as shipped; reproject each frame into the one before through the two cameras and "
        "the G-buffer z, keep the co-visible pixels (depth and normal agree) and report "
        "flicker (RMS and p99 of A_t - A_t-1 at the same surface point), view dependence "
        "(standard deviation over frames of A at points seen in at least half of them, and "
        "the per-frame mean signed error against the world truth), the world truth's own "
        "flicker (rays seeded by surface position) and each method's RMSE per frame. Writes "
        "motion.json, motion.png and motion_anim.png to --out and prints the table.",
    )
    add_scene_options(p, default_size=DEFAULT_SIZE)
    p.add_argument(
        "--algo",
        default=None,
        metavar="A,B",
        help="methods, comma-separated (default: every method)",
    )
    p.add_argument(
        "--path",
        default=DEFAULT_PATH,
        metavar="PATH",
        help="orbit[:DEG] (about the view target, DEG in total, default 30), dolly[:M] "
        "(towards the target, default a quarter of the way), pan[:DEG] (default 20), static, "
        'or a JSON file of cameras {"cameras": [{"look_from": [x,y,z], "look_at": '
        f'[x,y,z], "fov": DEG}}, ...]}} (default {DEFAULT_PATH})',
    )
    p.add_argument(
        "--frames",
        type=int,
        default=DEFAULT_FRAMES,
        metavar="N",
        help=f"frames along the path (default {DEFAULT_FRAMES}; a JSON path gives its own)",
    )
    p.add_argument(
        "--rays",
        type=int,
        default=DEFAULT_RAYS,
        metavar="N",
        help=f"rays per pixel of the world truth in each frame (default {DEFAULT_RAYS}; 0 = "
        "no truth: no RMSE, signed error or truth flicker)",
    )
    add_results_options(p)
    p.set_defaults(func=run)


def run(args) -> int:
    import json

    from app.algorithms import ALGOS
    from app.camera_path import MAX_FRAMES, PathError, cameras, parse_path
    from app.commands.bench import parse_algos
    from app.commands.options import UsageError, scene_setup
    from app.fileio import ResultsFolder, atomic_write_text

    algos = parse_algos(args.algo) if args.algo is not None else ALGOS
    if not 0 <= args.rays <= 1 << 16:
        raise UsageError(f"--rays {args.rays}: must be in [0, 65536] (0 = no truth)")
    try:
        spec = parse_path(args.path)
    except PathError as e:
        raise UsageError(str(e)) from None
    # One frame has no pair: no flicker, and a view dependence of 0 that measured nothing.
    if spec.kind != "file" and not 2 <= args.frames <= MAX_FRAMES:
        raise UsageError(f"--frames {args.frames}: must be in [2, {MAX_FRAMES}]")
    folder = ResultsFolder(args.out, "motion", OUTPUTS, force=args.force)
    folder.check()
    scene, camera, params = scene_setup(args)
    try:
        cams = cameras(spec, camera, args.frames, scene.bounds)
    except PathError as e:
        raise UsageError(str(e)) from None
    if len(cams) < 2:
        raise UsageError(f"--path {args.path}: 1 camera; a motion needs at least 2 (a pair)")

    from app.analysis import motion
    from app.gl.context import create_context
    from app.pipeline import Pipeline
    from app.views import write_png

    w, h = args.size
    print(
        f"motion {', '.join(algos)} on {scene.name} {w}x{h}: {spec.text or spec.kind} path, "
        f"{len(cams)} frames, truth {args.rays} rays/pixel"
    )
    ctx = create_context()
    try:
        pipe = Pipeline(ctx, scene, args.size, params)
        try:
            result = motion.run_motion(pipe, cams, algos, rays=args.rays, progress=None)
        finally:
            pipe.release()
    finally:
        ctx.release()
    doc = {
        "scene": scene.name,
        "size": [w, h],
        "path": spec.describe(cams),
        **result.summary(),
        "settings": {k: params[k] for k in params},
    }
    title = f"{scene.name} · {w}×{h} · {spec.text or spec.kind} · {len(cams)} frames"
    with folder.writing() as written:
        write_png(motion.picture(result, doc, title), folder.path / "motion.png")
        motion.write_animation(
            motion.animation_frames(result, title), folder.path / "motion_anim.png"
        )
        atomic_write_text(
            folder.path / "motion.json", json.dumps(doc, indent=2, allow_nan=False) + "\n"
        )
    folder.finish(written)
    print(motion.table(doc))
    for name in OUTPUTS:
        print(args.out / name)
    return 0
