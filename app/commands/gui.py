"""``aostudio gui [SCENE] [camera options] [--size WxH] [--preset FILE] [--set NAME=VALUE ...]
[--window WxH] [--screenshot FILE]``: the artist tuning GUI.

The scene, parameters and camera are resolved exactly as ``aostudio render`` resolves them
(:mod:`app.frontend`), so the first frame in the
window is the frame ``render`` writes. ``--screenshot FILE`` renders until the views have
settled at full resolution, writes a PNG of the whole window and exits. Without an X or Wayland
display, ``--screenshot`` runs on GLFW's null platform with an EGL context (no window at all).

A script gets a clear failure, not a wrong image: with ``--screenshot`` the file is checked
before the window opens (app/fileio.py), and a scene, preset or camera that fails to load
ends the command with status 2 and the reason (the interactive GUI falls back to the default
scene or parameters instead, and says so in the window).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from app.commands.options import UsageError, add_scene_options, has_display, parse_size


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "gui",
        help="open the tuning GUI (live views, sliders in the paper's terms, presets)",
        description="The artist tuning GUI. Needs a display, except with --screenshot.",
    )
    add_scene_options(p)
    p.add_argument(
        "--window",
        type=parse_size,
        default=(1280, 800),
        metavar="WxH",
        help="window size in screen pixels (default 1280x800)",
    )
    p.add_argument(
        "--screenshot",
        type=Path,
        metavar="FILE",
        help="render until the views settle, write a PNG of the window, and exit",
    )
    p.set_defaults(func=cmd_gui)


def parse_args(argv: list[str]) -> argparse.Namespace:
    """``aostudio gui`` options alone (for ``aostudio`` with no arguments and the GUI self-test)."""
    ap = argparse.ArgumentParser(prog="aostudio")
    register(ap.add_subparsers(dest="command"))
    return ap.parse_args(["gui", *argv])


def cmd_gui(args: argparse.Namespace) -> int:
    if args.screenshot is not None:
        from app.fileio import check_output

        if args.screenshot.suffix.lower() != ".png":
            raise UsageError(f"--screenshot {args.screenshot}: the file must end in .png")
        w, h = args.window
        check_output(args.screenshot, "--screenshot", need=w * h)
        args.preloaded_scene = _checked_inputs(args)
    if not has_display():
        if args.screenshot is None:
            raise UsageError(
                "aostudio gui needs a display (DISPLAY or WAYLAND_DISPLAY is not set). Run it "
                "on a desktop, or under `xvfb-run -a aostudio gui ...`; `aostudio gui "
                "--screenshot FILE` and `aostudio render` work without one."
            )
        from app.gui.platform import use_null_platform

        use_null_platform()
    from app.gui.studio import run

    return run(args)


def _checked_inputs(args: argparse.Namespace):
    """For a scripted screenshot: load the scene and resolve the preset, ``--set`` and camera
    the way ``render`` does, so that any mistake is an error (exit 2) rather than a fallback.
    Returns the scene, for the studio to use."""
    from app.frontend import load_scene_arg, resolve_camera, resolve_params

    scene = load_scene_arg(args.scene)
    camera = resolve_camera(
        scene, tuple(args.size), args.camera, args.look_from, args.look_at, args.fov
    )
    resolve_params(scene, args.preset, args.set, say=lambda _text: None, camera=camera)
    return scene
