"""The command line's shared options: scene, camera, size, preset and ``--set``, and the
argparse types behind them. Every subcommand takes its scene options from here and hands
them to :mod:`app.frontend`, so no command imports :mod:`app.cli`."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np

from app import DEFAULT_SCENE, ROOT
from app.frontend import UsageError, load_scene_arg, resolve_camera, resolve_params
from app.params import TABLE

__all__ = [
    "UsageError",
    "add_executor_options",
    "add_results_options",
    "add_scene_options",
    "check_executor_options",
    "has_display",
    "parse_size",
    "scene_setup",
]


# The GPU works in float32: a coordinate or length past this is infinite there.
FLOAT32_MAX = float(np.finfo(np.float32).max)


def parse_vec3(text: str) -> tuple[float, float, float]:
    try:
        parts = [float(x) for x in text.split(",")]
    except ValueError:
        parts = []
    if len(parts) != 3 or not all(np.isfinite(parts)):
        raise argparse.ArgumentTypeError(f"{text!r}: expected X,Y,Z, e.g. 3,2,5")
    if max(abs(x) for x in parts) > FLOAT32_MAX:
        raise argparse.ArgumentTypeError(
            f"{text!r}: beyond float32's range (±{FLOAT32_MAX:.3g}), where the shaders work"
        )
    return tuple(parts)


# How far a length given on the command line may reach, in scene diagonals: past it the
# float32 depth of the scene has no precision left, and a thickness no longer differs from
# an infinite one.
MAX_SCENE_LENGTHS = 1e4


def check_lengths(args, scene) -> None:
    """--thickness within what the scene's scale allows (the camera: app.frontend)."""
    t = getattr(args, "thickness", None)
    most = MAX_SCENE_LENGTHS * scene.diagonal
    if t is not None and t > most:
        raise UsageError(
            f"--thickness {t:g}: beyond what the scene's scale allows (at most {most:.4g} m, "
            f"{MAX_SCENE_LENGTHS:g} × the {scene.diagonal:.4g} m diagonal of {scene.name})"
        )


def parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected WxH, e.g. 1280x720") from None
    if w < 1 or h < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: width and height must be >= 1")
    return w, h


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def add_scene_options(
    p: argparse.ArgumentParser, scene_required: bool = False, default_size=(1280, 720)
) -> None:
    p.add_argument(
        "scene",
        nargs=None if scene_required else "?",
        default=None,
        help=f"glTF scene (.gltf/.glb); default {DEFAULT_SCENE.relative_to(ROOT)}",
    )
    cam = p.add_argument_group("camera (default: the file's camera 0, else fit to bounds)")
    cam.add_argument("--camera", type=int, metavar="N", help="use the glTF camera with index N")
    cam.add_argument("--look-from", type=parse_vec3, metavar="X,Y,Z", help="eye position (m)")
    cam.add_argument(
        "--look-at",
        type=parse_vec3,
        metavar="X,Y,Z",
        help="target point (m; default the scene centre); up is +Y",
    )
    cam.add_argument("--fov", type=float, metavar="DEG", help="vertical field of view, degrees")
    p.add_argument(
        "--size",
        type=parse_size,
        default=tuple(default_size),
        metavar="WxH",
        help="output size in px, without the guard band (default {}x{})".format(*default_size),
    )
    p.add_argument("--preset", type=Path, metavar="FILE", help="preset JSON to start from")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="set a parameter by its paper symbol (repeatable); "
        "names: " + ", ".join(q.name for q in TABLE) + ", samples_per_band",
    )


def add_results_options(
    p: argparse.ArgumentParser,
    folder: str = "output folder",
    replaced: str = "the earlier results in --out (their files that this run does not write "
    "again are removed)",
) -> None:
    """``--out DIR`` and ``--force`` of a command that fills a results folder
    (app/fileio.py ResultsFolder: earlier results are refused unless ``--force``); ``folder``
    and ``replaced`` are their help texts' words for what the command writes."""
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help=folder)
    p.add_argument("--force", action="store_true", help="replace " + replaced)


def camera_of(args, scene):
    """The camera that the scene options in ``args`` ask for."""
    return resolve_camera(
        scene,
        args.size,
        index=args.camera,
        look_from=args.look_from,
        look_at=args.look_at,
        fov=args.fov,
    )


def params_of(args, scene, say=print, camera=None):
    """The parameters that ``--preset`` and ``--set`` in ``args`` layer over the scene."""
    return resolve_params(scene, args.preset, args.set, say=say, camera=camera)


def scene_setup(args, say=print):
    """(scene, camera, params) for the scene options in ``args``: the one path every command
    takes, camera before parameters so that the notices see its near and far planes."""
    scene = load_scene_arg(args.scene)
    check_lengths(args, scene)
    camera = camera_of(args, scene)
    return scene, camera, params_of(args, scene, say=say, camera=camera)


def add_executor_options(p: argparse.ArgumentParser) -> None:
    """Where batch work over a library runs (app/batch/executor.py)."""
    p.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="local Dask worker processes (default: one per core); 1 = in this process",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="send the work to an existing Dask cluster (tcp://host:8786)",
    )


def check_executor_options(args) -> None:
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers}: must be >= 1")
    if args.workers is not None and args.scheduler is not None:
        raise UsageError("--workers and --scheduler: give one (the cluster has its own workers)")
