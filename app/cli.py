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
    "app.commands.render",
    "app.commands.params",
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


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="aostudio",
        description="Alchemy AO Studio: Alchemy screen-space ambient obscurance "
        "(McGuire et al., HPG 2011) on glTF scenes, with the real GLSL shaders.",
    )
    sub = ap.add_subparsers(dest="command")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return ap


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
    return args.func(args)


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
