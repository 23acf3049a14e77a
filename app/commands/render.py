"""aostudio render: one view of a frame (or the comparison sheet) to .png or .npy.

aostudio render SCENE [camera options] [--size WxH] [--preset FILE] [--set NAME=VALUE ...]
                [--view env|raw|filtered|lit|lod|full|sheet] [--algo ...] --out FILE
"""

from __future__ import annotations

from pathlib import Path


def render_algos() -> tuple[str, ...]:
    """The methods render can run (app/algorithms.py), and the ray-traced truth."""
    from app.algorithms import ALGOS

    return (*ALGOS, "reference")


def render_views() -> tuple[str, ...]:
    """The composite pass's views (app/passes/composite.py), and the comparison sheet."""
    from app.passes.composite import VIEWS

    return (*VIEWS, "sheet")


def register(sub) -> None:
    from app.algorithms import ALGOS, PRIMARY, REGISTRY
    from app.commands.options import add_scene_options

    r = sub.add_parser("render", help="render one view (or the sheet) to .png or .npy")
    add_scene_options(r)
    r.add_argument(
        "--view",
        choices=render_views(),
        default=None,
        help="what to write (default: sheet for .png, filtered for .npy); .npy "
        "takes raw, filtered or lod (samples per pixel)",
    )
    r.add_argument(
        "--out",
        type=Path,
        required=True,
        metavar="FILE",
        help=".png image or .npy float32 H×W array (row 0 = top)",
    )
    r.add_argument(
        "--algo",
        choices=render_algos(),
        default=PRIMARY.name,
        help=f"AO method (default {PRIMARY.name}); reference = the ray-traced truth within r",
    )
    r.add_argument(
        "--falloff",
        choices=tuple(dict.fromkeys(("ao", *(REGISTRY[a].truth for a in ALGOS)))),  # GTAO's is "ao"
        default="ao",
        help="for --algo reference only: binary AO (default) or the obscurance a method implies",
    )
    r.add_argument(
        "--rays", type=int, default=256, metavar="N", help="for --algo reference: rays per pixel"
    )
    r.set_defaults(func=cmd_render)


def cmd_render(args) -> int:
    from app.algorithms import PRIMARY, REGISTRY, lod_views
    from app.commands.options import UsageError, scene_setup
    from app.fileio import check_output
    from app.gl.context import create_context
    from app.pipeline import Pipeline

    out: Path = args.out
    ext = out.suffix.lower()
    if ext not in (".png", ".npy"):
        raise UsageError(f"--out {out}: the extension must be .png or .npy")
    view = args.view or ("sheet" if ext == ".png" else "filtered")
    if ext == ".npy" and view not in ("raw", "filtered", "lod"):
        raise UsageError(f"--view {view} with .npy: choose raw, filtered or lod")
    if view == "lod" and args.algo != "reference" and not REGISTRY[args.algo].lod_view:
        has = " and ".join(REGISTRY[a].short for a in lod_views())
        raise UsageError(f"--view lod with --algo {args.algo}: the shader LOD is {has}'s")
    if args.algo == "reference" and view == "full":
        raise UsageError("--view full with --algo reference: the truth has no guard band")
    if args.rays < 1:
        raise UsageError(f"--rays {args.rays}: must be >= 1")
    if args.falloff != "ao" and args.algo != "reference":
        raise UsageError(
            f"--falloff {args.falloff} with --algo {args.algo}: the falloff is the ray-traced "
            "truth's; add --algo reference, or drop --falloff"
        )
    w, h = args.size
    check_output(out, "--out", need=w * h * 4 + 128 if ext == ".npy" else w * h)
    scene, camera, params = scene_setup(args)
    ctx = create_context()
    try:
        pipe = Pipeline(ctx, scene, args.size, params)
        algo = PRIMARY.name if args.algo == "reference" else args.algo
        pipe.render(camera, algos=(algo,))
        if args.algo == "reference":
            write_reference(pipe, args, view, ext)
        else:
            write_outputs(pipe, args, scene, params, view, ext)
    finally:
        ctx.release()
    print(out)
    return 0


def write_outputs(pipe, args, scene, params, view: str, ext: str) -> None:
    from app.algorithms import REGISTRY
    from app.params import BY_NAME
    from app.views import sheet, view_image, write_npy, write_png

    out, algo = args.out, args.algo
    if ext == ".npy":
        arr = pipe.read_spp(algo=algo) if view == "lod" else pipe.read_ao(view, algo=algo)
        write_npy(arr, out)
    elif view == "sheet":
        title = f"{scene.name} · {args.size[0]}×{args.size[1]} · {algo} · r = {params.r:.3g} m"
        a = REGISTRY[algo]
        for name in dict.fromkeys((a.radius, *a.tone, *a.samples)):
            if name != "r":  # already in the title
                title += f" · {BY_NAME[name].symbol} = {params[name]:.3g}"
        write_png(sheet(pipe, title, algo=algo), out)
    else:
        write_png(view_image(pipe, view, algo=algo), out)


def write_reference(pipe, args, view: str, ext: str) -> None:
    """The ray-traced truth for the frame's visible pixels (cached on disk)."""
    from app.analysis.compare import grey, modulate
    from app.analysis.reference import reference_for
    from app.views import caption, grid, write_npy, write_png

    ref = reference_for(pipe, falloff=args.falloff, rays=args.rays)
    a = ref.A
    if ext == ".npy":
        write_npy(a, args.out)
        return
    env = pipe.image("env")
    images = {"env": env, "raw": grey(a), "filtered": grey(a), "lit": modulate(env, a)}
    if view == "sheet":
        tiles = [
            caption(env, "Environment only"),
            caption(grey(a), f"Reference ({args.falloff}), {ref.rays} rays/pixel"),
            caption(modulate(env, a), "Environment × reference"),
        ]
        write_png(grid(tiles, cols=3), args.out)
    else:
        write_png(images[view], args.out)
