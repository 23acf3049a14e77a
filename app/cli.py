"""aostudio: the command line, the only place where everything meets.

aostudio                      the GUI when a display exists, else the default sheet
aostudio render SCENE [camera options] [--size WxH] [--preset FILE] [--set NAME=VALUE ...]
                [--view env|raw|filtered|lit|lod|full|sheet] [--algo ...] --out FILE
aostudio gui | compare | bench | sweep | tune | stability | preset | params   (see --help)
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

from app.algorithms import ALGOS, REGISTRY
from app.commands.options import UsageError, add_scene_options, has_display, scene_setup
from app.params import TABLE, ParamError

VIEWS = ("env", "raw", "filtered", "lit", "lod", "full", "sheet")
# The methods render can run (app/algorithms.py), and the ray-traced truth.
RENDER_ALGOS = (*ALGOS, "reference")
# Further subcommands, each a module with register(subparsers) that sets ``func`` (their scene
# options come from app.commands.options, which sits on app.frontend).
COMMAND_MODULES: list[str] = [
    "app.commands.preset",
    "app.commands.gui",
    "app.commands.stability",
    "app.commands.bench",
    "app.commands.compare",
    "app.commands.sweep",
    "app.commands.tune",
]


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="aostudio",
        description="Alchemy AO Studio: Alchemy screen-space ambient obscurance "
        "(McGuire et al., HPG 2011) on glTF scenes, with the real GLSL shaders.",
    )
    sub = ap.add_subparsers(dest="command")
    r = sub.add_parser("render", help="render one view (or the sheet) to .png or .npy")
    add_scene_options(r)
    r.add_argument(
        "--view",
        choices=VIEWS,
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
        choices=RENDER_ALGOS,
        default="alchemy",
        help="AO method (default alchemy); reference = the ray-traced truth within r",
    )
    r.add_argument(
        "--falloff",
        choices=("ao", *(REGISTRY[a].truth for a in ALGOS)),
        default="ao",
        help="for --algo reference: binary AO (default) or the obscurance a method implies",
    )
    r.add_argument(
        "--rays", type=int, default=256, metavar="N", help="for --algo reference: rays per pixel"
    )
    r.set_defaults(func=cmd_render)
    sub.add_parser("params", help="list every parameter with unit, range and default").set_defaults(
        func=cmd_params
    )
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return ap


def cmd_render(args) -> int:
    from app.gl.context import create_context
    from app.pipeline import Pipeline

    out: Path = args.out
    ext = out.suffix.lower()
    if ext not in (".png", ".npy"):
        raise UsageError(f"--out {out}: the extension must be .png or .npy")
    view = args.view or ("sheet" if ext == ".png" else "filtered")
    if ext == ".npy" and view not in ("raw", "filtered", "lod"):
        raise UsageError(f"--view {view} with .npy: choose raw, filtered or lod")
    if view == "lod" and args.algo != "alchemy":
        raise UsageError(f"--view lod with --algo {args.algo}: the shader LOD is Alchemy's")
    if args.algo == "reference" and view == "full":
        raise UsageError("--view full with --algo reference: the truth has no guard band")
    if args.rays < 1:
        raise UsageError(f"--rays {args.rays}: must be >= 1")
    scene, camera, params = scene_setup(args)
    ctx = create_context()
    try:
        pipe = Pipeline(ctx, scene, args.size, params)
        algo = "alchemy" if args.algo == "reference" else args.algo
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
    from app.views import sheet, view_image, write_npy, write_png

    out, algo = args.out, args.algo
    if ext == ".npy":
        arr = pipe.read_spp() if view == "lod" else pipe.read_ao(view, algo=algo)
        write_npy(arr, out)
    elif view == "sheet":
        title = f"{scene.name} · {args.size[0]}×{args.size[1]} · {algo} · r = {params.r:.3g} m"
        if algo == "alchemy":
            title += f" · σ = {params.sigma:.3g} · k = {params.k:g} · s = {params.s}"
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


def cmd_params(_args) -> int:
    for p in TABLE:
        print(
            f"{p.name:15s} {p.symbol:9s} {p.label:28s} default {p.default!s:8s} "
            f"{p.range_text()}  [{p.group}, {p.kind}]"
        )
    return 0


def cmd_default() -> int:
    """No arguments: the GUI when there is a display, else the default scene's sheet."""
    out = (Path("out") / "sheet.png").resolve()
    if has_display():
        from app.commands.gui import cmd_gui, parse_args

        return cmd_gui(parse_args([]))
    args = build_parser().parse_args(["render", "--view", "sheet", "--out", str(out)])
    return cmd_render(args)


def main(argv: list[str] | None = None) -> int:
    from app.gl.context import GLUnavailable
    from app.gl.programs import ShaderCompileError
    from app.presets import PresetError
    from app.scene import SceneError

    argv = sys.argv[1:] if argv is None else argv
    try:
        if not argv:
            return cmd_default()
        parser = build_parser()
        args = parser.parse_args(argv)
        if getattr(args, "func", None) is None:
            parser.print_help()
            return 2
        return args.func(args)
    except (
        UsageError,
        ParamError,
        PresetError,
        SceneError,
        GLUnavailable,
        ShaderCompileError,
        ValueError,
    ) as exc:
        print(f"aostudio: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
