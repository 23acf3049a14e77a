"""What every front end does before it renders: load the scene, choose the camera, layer the
parameters. The CLI commands, the GUI and the batch tools all call these, so a frame set up
from the same inputs is the same frame everywhere.

Argparse-free: the CLI's options (app/commands/options.py) turn flags into these arguments.
Errors a user can fix raise :class:`UsageError` (one line, no traceback, exit 2 in the CLI).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from app import DEFAULT_SCENE
from app.camera import MAX_EYE_DISTANCE, Camera, clip_planes_for
from app.params import (
    BY_NAME,
    R_FRACTION,
    ParamError,
    Params,
    layered,
    notices,
    parse_assignments,
    scene_defaults,
)

Say = Callable[[str], None]


class UsageError(Exception):
    """A mistake in what the user asked for; the message says what and how to fix it."""


def load_scene_arg(path: str | Path | None):
    """The scene a front end was given, or the default gear stage; a scene without size (all
    of it at one point, e.g. a node scale of 0) is refused: r, σ and ε follow its size."""
    from app.scene import SceneError, load_scene

    path = Path(path) if path else DEFAULT_SCENE
    scene = load_scene(path)
    if not scene.diagonal > 0.0:
        raise SceneError(
            path,
            "the scene has no size: all of its geometry is at one point (a node scale of 0?), "
            "so there is nothing for AO to measure",
            "fix the node transforms or the geometry",
        )
    return scene


def resolve_params(
    scene,
    preset: str | Path | None = None,
    assignments: Iterable[str] = (),
    say: Say = print,
    camera: Camera | None = None,
) -> Params:
    """Table defaults < the scene's r (and what follows it) < ``preset`` < ``assignments``
    (``NAME=VALUE`` strings, the CLI's ``--set``), by :func:`app.params.layered`.

    Says the r used and where it came from, and the table's notices for risky combinations
    (with ``camera``, also those that depend on its near/far planes)."""
    from app import presets

    layers = []
    if preset is not None:
        layers.append(presets.load_values(Path(preset), say=say))
    layers.append(parse_assignments(assignments))
    given = {k for layer in layers for k in layer}
    try:
        params = layered(scene.diagonal, *layers)
    except ParamError as exc:
        if "r" in given or _default_r_fits(scene):
            raise  # the real reason (max_bands > s, a value out of its range), not the scale
        raise UsageError(scale_hint(scene, exc)) from None
    source = (
        "from --set/--preset"
        if "r" in given
        else (
            f"{100 * params.r / max(scene.diagonal, 1e-30):.3g} % of the "
            f"{scene.diagonal:.4g} m scene diagonal"
        )
    )
    say(
        f"r = {params.r:.4g} m ({source}); sigma = {params.sigma:.4g}, "
        f"epsilon = {params.epsilon:.3g}, s = {params.s} ({params.max_bands} bands)"
    )
    clip = {}
    if camera is not None:
        clip = {"near": camera.near, "far": camera.far, "fov_y": camera.fov_y}
        clip["depth"] = geometry_reach(scene, camera)
    for note in notices(params, **clip):
        say(f"notice: {note}")
    return params


def geometry_reach(scene, camera: Camera) -> float | None:
    """How far from the eye the scene's geometry can reach (m): the farthest corner of its
    bounds, no farther than the far plane. An upper bound of what the depth buffer holds,
    so the depth round-off notices (app.params.notices) err on the side of saying so."""
    bounds = getattr(scene, "bounds", None)
    if bounds is None:
        return None
    lo, hi = np.asarray(bounds, dtype=np.float64)
    corners = np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )
    reach = float(np.linalg.norm(corners - np.asarray(camera.position), axis=1).max())
    if not math.isfinite(reach):
        return None
    return min(reach, camera.far) if camera.far and math.isfinite(camera.far) else reach


def _default_r_fits(scene) -> bool:
    """Whether the scene's own r (and what follows it) fits the table."""
    try:
        Params(scene_defaults(scene.diagonal))
    except ParamError:
        return False
    return True


def scale_hint(scene, exc: Exception | None = None) -> str:
    """Why a scene's default r does not fit the table, and the ``--set r=`` that does."""
    spec = BY_NAME["r"]
    diag = scene.diagonal
    r = R_FRACTION * diag
    fit = min(r, spec.hi)  # r > 0 always (scene_defaults' floor): only the top can be hit
    detail = f" ({exc})" if exc is not None and "r =" not in str(exc) else ""
    return (
        f"{scene.name}: the scene is {diag:.4g} m across (bounding-box diagonal), so its "
        f"default r = {100 * R_FRACTION:g} % of that = {r:.4g} m is outside r's range "
        f"{spec.range_text()}{detail}; pass --set r=VALUE with a value in that range (e.g. "
        f"--set r={fit:.3g}), or rescale the scene"
    )


def resolve_camera(
    scene,
    size: Sequence[int],
    index: int | None = None,
    look_from: Sequence[float] | None = None,
    look_at: Sequence[float] | None = None,
    fov: float | None = None,
) -> Camera:
    """The file's camera ``index``; else an eye at ``look_from`` looking at ``look_at`` (the
    scene centre by default); else the file's camera 0 or a fit to the bounds. ``fov``
    (degrees, vertical) overrides any of them."""
    if index is not None:
        try:  # N is the glTF camera index, whatever cameras before it cannot be used
            cam = scene.file_camera(index)
        except LookupError as e:
            raise UsageError(e.args[0]) from None
    elif look_from is not None:
        centre = (np.asarray(scene.bounds[0]) + np.asarray(scene.bounds[1])) / 2
        far = float(np.linalg.norm(np.asarray(look_from, np.float64) - centre))
        most = MAX_EYE_DISTANCE * scene.diagonal
        if not far <= most:
            raise UsageError(
                f"--look-from {','.join(f'{x:g}' for x in look_from)}: {far:.3g} m from the "
                f"scene, beyond what its scale allows (at most {most:.4g} m, "
                f"{MAX_EYE_DISTANCE:g} × its {scene.diagonal:.4g} m diagonal: float32 depth "
                "has no precision left there)"
            )
        target = look_at or tuple(centre)
        cam = clip_planes_for(Camera(look_from, target, fov_y=fov or 45.0), scene.bounds)
    else:
        if look_at is not None:
            raise UsageError("--look-at needs --look-from")
        cam = scene.default_camera(size[0] / size[1])
    if fov is not None:
        if not 0.01 <= fov <= 179.0:
            raise UsageError(f"--fov {fov}: must be in [0.01, 179] degrees (vertical)")
        cam = replace(cam, fov_y=fov)
    return cam
