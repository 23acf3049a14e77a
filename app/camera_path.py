"""Camera paths: the cameras of an animation that starts at the camera every command would use.

    orbit[:DEG]   the eye turns DEG degrees in total about the vertical (+Y) axis through the
                  view target (default ORBIT_DEG)
    dolly[:M]     the eye moves M metres in total towards the target (negative: away); default
                  DOLLY_FRACTION of the distance to the target
    pan[:DEG]     the eye stays, the view direction turns DEG degrees in total about +Y
                  (default PAN_DEG)
    static        the same camera every frame
    FILE.json     the cameras themselves: ``{"cameras": [{"look_from": [x, y, z], "look_at":
                  [x, y, z], "fov": DEG}, ...]}`` (or the bare list); ``fov`` is optional
                  (default the start camera's)

Frame i of N (0-based) is at the fraction i / (N − 1) of the path: frame 0 is the start
camera, the last frame the end of the path. Every frame keeps one near and far plane (an
engine's camera keeps its clip planes while it moves): with the scene's bounds, the tightest
pair that clips no frame (:func:`app.camera.clip_planes_for` over all frames), else the start
camera's. Numpy only (the core layer).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from app.camera import MAX_EYE_DISTANCE, Camera, clip_planes_for

KINDS = ("orbit", "dolly", "pan", "static")
ORBIT_DEG = 30.0
PAN_DEG = 20.0
DOLLY_FRACTION = 0.25  # of the start camera's distance to its target
MAX_FRAMES = 1000  # a bound on --frames and on a file's cameras
MAX_DEG = 3600.0
UNITS = {"orbit": "deg", "pan": "deg", "dolly": "m", "static": "", "file": ""}


class PathError(ValueError):
    """A path that cannot be built; the message names the path, the field and the fix."""


@dataclass(frozen=True)
class PathSpec:
    """What ``--path`` asked for: ``kind`` (one of :data:`KINDS` or "file"), ``amount`` (deg or
    m; None = the default), ``file`` for a JSON path and the text as given."""

    kind: str
    amount: float | None = None
    file: Path | None = None
    text: str = ""

    def describe(self, cameras: list[Camera]) -> dict:
        """The path for a results file: kind, amount (resolved), unit and each frame's camera."""
        return {
            "spec": self.text or self.kind,
            "kind": self.kind,
            "amount": resolved_amount(self, cameras[0]) if self.kind != "file" else None,
            "unit": UNITS[self.kind],
            "file": None if self.file is None else str(self.file),
            "cameras": [
                {
                    "look_from": [float(x) for x in c.position],
                    "look_at": [float(x) for x in c.target],
                    "fov": float(c.fov_y),
                    "near": float(c.near),
                    "far": float(c.far),
                }
                for c in cameras
            ],
        }


def parse_path(text: str) -> PathSpec:
    """``orbit``, ``orbit:20``, ``dolly:0.5``, ``pan:15``, ``static`` or a ``.json`` file."""
    text = str(text).strip()
    kind, sep, amount = text.partition(":")
    kind = kind.strip().lower()
    if kind in KINDS:
        if kind == "static":
            if sep:
                raise PathError(f"--path {text!r}: static takes no amount; write --path static")
            return PathSpec("static", None, text=text)
        value = None
        if sep:
            try:
                value = float(amount)
            except ValueError:
                value = math.nan
            unit = "degrees" if UNITS[kind] == "deg" else "metres"
            if not math.isfinite(value):
                raise PathError(
                    f"--path {text!r}: {amount!r} is not a number of {unit}; e.g. --path {kind}:20"
                )
            if UNITS[kind] == "deg" and abs(value) > MAX_DEG:
                raise PathError(f"--path {text!r}: at most {MAX_DEG:g} degrees in total")
        return PathSpec(kind, value, text=text)
    if text.lower().endswith(".json"):
        return PathSpec("file", None, Path(text), text=text)
    raise PathError(
        f"--path {text!r}: must be orbit[:DEG], dolly[:M], pan[:DEG], static or a .json file "
        "of cameras"
    )


def resolved_amount(spec: PathSpec, start: Camera) -> float:
    """The amount a path moves in total (deg or m), its default filled in."""
    if spec.kind == "static":
        return 0.0
    if spec.amount is not None:
        return float(spec.amount)
    if spec.kind == "orbit":
        return ORBIT_DEG
    if spec.kind == "pan":
        return PAN_DEG
    return DOLLY_FRACTION * _distance(start)


def _distance(cam: Camera) -> float:
    return float(np.linalg.norm(np.asarray(cam.target, float) - np.asarray(cam.position, float)))


def _turn_y(v: np.ndarray, degrees: float) -> np.ndarray:
    a = math.radians(degrees)
    c, s = math.cos(a), math.sin(a)
    return np.array([c * v[0] + s * v[2], v[1], -s * v[0] + c * v[2]])


def at(spec: PathSpec, start: Camera, t: float) -> Camera:
    """The camera at fraction ``t`` ∈ [0, 1] of a procedural path (not a file's)."""
    eye, target = np.asarray(start.position, float), np.asarray(start.target, float)
    amount = resolved_amount(spec, start)
    if spec.kind == "static":
        return start
    if spec.kind == "orbit":
        eye = target + _turn_y(eye - target, amount * t)
    elif spec.kind == "pan":
        target = eye + _turn_y(target - eye, amount * t)
    elif spec.kind == "dolly":
        d = _distance(start)
        eye = eye + (target - eye) / d * (amount * t)
    else:
        raise PathError(f"path kind {spec.kind!r}: a file's cameras are not procedural")
    return replace(
        start, position=tuple(float(x) for x in eye), target=tuple(float(x) for x in target)
    )


def load_cameras(path: Path, start: Camera) -> list[Camera]:
    """The cameras of a JSON path file (module doc); a PathError names the file and field."""
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise PathError(f"--path {path}: no such file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise PathError(f"--path {path}: cannot read it ({e})") from None
    except json.JSONDecodeError as e:
        raise PathError(f"--path {path}: not JSON (line {e.lineno}: {e.msg})") from None
    items = doc.get("cameras") if isinstance(doc, dict) else doc
    if not isinstance(items, list) or not items:
        raise PathError(
            f'--path {path}: expected a list of cameras under "cameras", e.g. '
            '{"cameras": [{"look_from": [3, 2, 5], "look_at": [0, 0, 0], "fov": 45}]}'
        )
    if len(items) > MAX_FRAMES:
        raise PathError(f"--path {path}: {len(items)} cameras; at most {MAX_FRAMES}")
    out = []
    for i, item in enumerate(items):
        where = f"--path {path}: cameras[{i}]"
        if not isinstance(item, dict):
            raise PathError(f"{where}: must be an object with look_from, look_at (and fov)")
        vec = {}
        for key in ("look_from", "look_at"):
            v = item.get(key)
            ok = isinstance(v, list) and len(v) == 3
            ok = ok and all(isinstance(x, int | float) and not isinstance(x, bool) for x in v)
            if not ok or not all(math.isfinite(x) for x in v):
                raise PathError(f"{where}.{key}: must be three finite numbers [x, y, z] (m)")
            vec[key] = tuple(float(x) for x in v)
        if np.allclose(vec["look_from"], vec["look_at"]):
            raise PathError(f"{where}: look_at equals look_from; the camera must look somewhere")
        fov = item.get("fov", start.fov_y)
        if isinstance(fov, bool) or not isinstance(fov, int | float) or not 0.01 <= fov <= 179:
            raise PathError(f"{where}.fov: {fov!r}: must be in [0.01, 179] degrees (vertical)")
        out.append(
            replace(start, position=vec["look_from"], target=vec["look_at"], fov_y=float(fov))
        )
    return out


def cameras(spec: PathSpec, start: Camera, frames: int, bounds=None) -> list[Camera]:
    """The path's cameras, one per frame (a file gives its own count), with one near and far
    plane for all of them (module doc)."""
    if spec.kind == "file":
        cams = load_cameras(spec.file, start)
    else:
        frames = int(frames)
        if not 1 <= frames <= MAX_FRAMES:
            raise PathError(f"--frames {frames}: must be in [1, {MAX_FRAMES}]")
        if spec.kind == "dolly" and resolved_amount(spec, start) >= _distance(start):
            raise PathError(
                f"--path {spec.text}: a dolly of {resolved_amount(spec, start):g} m reaches the "
                f"target {_distance(start):.3g} m away; use a shorter one"
            )
        view = np.asarray(start.target, float) - np.asarray(start.position, float)
        if (
            spec.kind in ("orbit", "pan")
            and resolved_amount(spec, start) != 0
            and math.hypot(view[0], view[2]) <= 1e-6 * float(np.linalg.norm(view))
        ):  # both turn about the vertical: a camera looking along it would not move
            raise PathError(
                f"--path {spec.text}: the camera looks straight {'down' if view[1] < 0 else 'up'}"
                f", along the vertical axis {spec.kind} turns about, so no frame would differ; "
                "tilt it (--look-from) or use dolly"
            )
        cams = [at(spec, start, i / (frames - 1) if frames > 1 else 0.0) for i in range(frames)]
    if bounds is None or spec.kind == "static":
        return cams
    lo, hi = np.asarray(bounds, np.float64)
    most = MAX_EYE_DISTANCE * float(np.linalg.norm(hi - lo))
    for i, c in enumerate(cams):
        for key, v in (("look_from", c.position), ("look_at", c.target)):
            far = math.dist(tuple(map(float, v)), tuple((lo + hi) / 2))  # inf, not a warning
            if not far <= most:  # before any maths on it overflows
                where = (
                    f"--path {spec.file}: cameras[{i}].{key}"
                    if spec.file
                    else f"--path {spec.text}"
                )
                raise PathError(
                    f"{where}: {far:.3g} m from the scene, beyond what its scale allows (at "
                    f"most {most:.4g} m, {MAX_EYE_DISTANCE:g} scene diagonals)"
                )
    fitted = [clip_planes_for(c, bounds) for c in cams]
    near = min(min(c.near for c in fitted), start.near)
    far = max(max(c.far for c in fitted), start.far)
    return [c.with_clip(near, far) for c in cams]
