"""aostudio: the command line, the only place where everything meets.

aostudio                      the GUI when a display exists, else the default sheet
aostudio render SCENE [camera options] [--size WxH] [--preset FILE] [--set NAME=VALUE ...]
                [--view env|raw|filtered|lit|lod|full|sheet] [--algo ...] --out FILE
aostudio gui | compare | bench | sweep | tune | stability | preset | params   (see --help)
"""

from __future__ import annotations

import argparse
import errno
import importlib
import os
import sys
from pathlib import Path

# Only the standard library at the top: `from app.cli import main` must be quick, so that a
# Ctrl-C at any moment reaches main()'s handler (rc 130, one line) rather than an import.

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
    "app.commands.errors",
    "app.commands.motion",
    "app.commands.regress",
]
# Where `aostudio` with no arguments writes the default scene's sheet (relative to the
# current folder).
DEFAULT_OUT = Path("out") / "sheet.png"


def render_algos() -> tuple[str, ...]:
    """The methods render can run (app/algorithms.py), and the ray-traced truth."""
    from app.algorithms import ALGOS

    return (*ALGOS, "reference")


def render_views() -> tuple[str, ...]:
    """The composite pass's views (app/passes/composite.py), and the comparison sheet."""
    from app.passes.composite import VIEWS

    return (*VIEWS, "sheet")


def build_parser() -> argparse.ArgumentParser:
    from app.algorithms import ALGOS, PRIMARY, REGISTRY
    from app.commands.options import add_scene_options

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
        choices=("ao", *(REGISTRY[a].truth for a in ALGOS)),
        default="ao",
        help="for --algo reference only: binary AO (default) or the obscurance a method implies",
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


def cmd_params(_args) -> int:
    from app.params import TABLE

    for p in TABLE:
        print(
            f"{p.name:15s} {p.symbol:9s} {p.label:28s} default {p.default!s:8s} "
            f"{p.range_text()}  [{p.group}, {p.kind}]"
        )
    return 0


def default_out(out: Path = DEFAULT_OUT, say=print) -> Path:
    """``out``, unless a file there is not a PNG of ours: then the first free (or ours)
    ``NAME-2.png``, ``NAME-3.png``… beside it, saying so. Never replaces another's file, nor
    writes through a symbolic link (into whatever folder it points to)."""
    from app.views import written_by_us

    def taken(p: Path) -> bool:
        if p.is_symlink():
            return True
        return p.exists() and not (p.is_file() and written_by_us(p))

    candidate, n = out, 1
    while taken(candidate):
        n += 1
        candidate = out.with_name(f"{out.stem}-{n}{out.suffix}")
    if candidate != out:
        why = "is a symbolic link" if out.is_symlink() else "was not written by aostudio"
        say(f"{out} {why}; writing {candidate} instead")
    return candidate


def cmd_default() -> int:
    """No arguments: the GUI when there is a display, else the default scene's sheet."""
    from app.commands.options import has_display

    if has_display():
        from app.commands.gui import cmd_gui, parse_args

        return cmd_gui(parse_args([]))
    # absolute, not resolve(): a link at out/sheet.png must not take the sheet elsewhere
    out = default_out(Path(os.path.abspath(DEFAULT_OUT)))
    args = build_parser().parse_args(["render", "--view", "sheet", "--out", str(out)])
    return cmd_render(args)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Warnings as one line of their message: never our source file and line."""
    print(f"aostudio: warning: {message}", file=sys.stderr if file is None else file)


def _dispatch(argv: list[str]) -> int:
    from app.batch.executor import TaskFailed
    from app.commands.options import UsageError
    from app.fileio import OutputError
    from app.gl.context import GLUnavailable
    from app.gl.programs import ShaderCompileError
    from app.params import ParamError
    from app.presets import PresetError
    from app.scene import SceneError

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
        OutputError,
        GLUnavailable,
        ShaderCompileError,
        TaskFailed,
        ValueError,
    ) as exc:
        print(f"aostudio: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a file we did not expect to fail: still one line, no traceback
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"aostudio: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2


class _Stdout:
    """sys.stdout for the length of a command: a write or flush that fails (a full disk, a
    closed pipe) names standard output, and a stdout closed from the start (``>&-``), where
    Python drops every print silently and exits 0, fails the first print: status 2 and one
    line, as coreutils' "write error"."""

    def __init__(self, inner):
        self.inner = inner

    def _failed(self, exc: OSError) -> OSError:
        why = exc.strerror or str(exc)
        return OSError(exc.errno, f"{why}; the output was lost", "standard output")

    def write(self, text: str) -> int:
        if self.inner is None:
            raise self._failed(OSError(errno.EBADF, "closed (>&-)"))
        try:
            return self.inner.write(text)
        except OSError as exc:
            raise self._failed(exc) from None

    def flush(self) -> None:
        if self.inner is None:
            return
        try:
            self.inner.flush()
        except OSError as exc:
            raise self._failed(exc) from None

    def isatty(self) -> bool:
        return self.inner is not None and self.inner.isatty()

    def __getattr__(self, name):
        return getattr(self.inner, name)


def main(argv: list[str] | None = None) -> int:
    """The command line. Ctrl-C ends any command with status 130 and SIGTERM with 143, one
    line each and no traceback; outputs are written atomically, so they are as they were."""
    import warnings

    from app.interrupts import Terminated, handlers

    argv = sys.argv[1:] if argv is None else argv
    code = 0
    shown = warnings.showwarning
    warnings.showwarning = _show_warning
    stdout = sys.stdout
    sys.stdout = _Stdout(stdout)
    try:
        with handlers():
            code = _dispatch(argv)
            try:
                sys.stdout.flush()
            except OSError as exc:
                print(f"aostudio: error: standard output: {exc.strerror}", file=sys.stderr)
                code = 2
        return code
    except KeyboardInterrupt:
        print("aostudio: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print("aostudio: terminated", file=sys.stderr)
        return 143
    finally:
        warnings.showwarning = shown
        sys.stdout = stdout
        if stdout is not None and code == 2:
            try:
                stdout.flush()
            except (OSError, ValueError):  # what is left goes nowhere, not into an exit error
                try:
                    os.dup2(os.open(os.devnull, os.O_WRONLY), stdout.fileno())
                except (OSError, ValueError):
                    pass
        fileio = sys.modules.get("app.fileio")
        if fileio is not None:  # a results folder the command left unfinished: the old run stays
            fileio.abandon_all()


if __name__ == "__main__":
    sys.exit(main())
