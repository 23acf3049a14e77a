"""Workspace files (``*.aoworkspace.json``): tool state, never read by an engine.

A workspace reopens a session: scene, render size, camera, every parameter, the preset file in
use and the GUI's layout. The engine's part of the parameters is stored as an embedded engine
preset (:mod:`app.presets`, read and checked by the same code); the rest of the table (the
view's albedo, the VO and HBAO settings: :data:`app.presets.TOOL_STATE`) under
``tool_params``. Saving follows :func:`app.presets.save` (temporary file, fsync, rename,
numbered ``NAME.N.bak`` backups, the ``--force`` rule) and every error is a
:class:`app.presets.PresetError`.

This module reads :mod:`app.presets`; the preset module never imports it.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from app.params import BY_NAME, Params

# The preset module's JSON readers and writers, shared so that a workspace is read by the same
# rules (and with the same messages) as a preset.
from app.presets import (
    TOOL_STATE,
    PresetError,
    Saved,
    _check_json,
    _object,
    _only,
    _show,
    _text,
    decode_json,
    document,
    field_value,
    format_json,
    from_document,
    generator,
    read_preset_bytes,
    save_bytes,
)

WORKSPACE_FORMAT = "alchemy-ao-workspace"
WORKSPACE_VERSION = 1
WORKSPACE_SUFFIX = ".aoworkspace.json"
_WS_TOP = (
    "format",
    "version",
    "generator",
    "scene",
    "size",
    "camera",
    "preset_file",
    "preset",
    "tool_params",
    "gui",
)
_CAMERA_KEYS = ("position", "target", "up", "fov_y", "near", "far", "name")


@dataclass(frozen=True)
class Workspace:
    """What the tool needs to reopen a session; an engine never reads it.

    ``params`` holds every table entry: the exported ones go into the embedded engine preset
    (``preset``, with ``name``/``source``/``comment``), the rest (albedo, the VO and HBAO
    settings) into ``tool_params``. ``gui`` is free JSON for the GUI (view mode, layout,
    window). Paths are stored relative to the workspace file's folder."""

    params: Params
    scene: Path | None = None
    camera: Any = None  # app.camera.Camera | None
    size: tuple[int, int] = (1280, 720)
    preset_file: Path | None = None  # the preset this session reads from / exports to
    name: str = ""
    source: str = ""
    comment: str = ""
    gui: dict[str, Any] = field(default_factory=dict)


def _rel(path: Path | None, base: Path) -> str | None:
    if path is None:
        return None
    try:
        return os.path.relpath(Path(path).resolve(), base.resolve())
    except ValueError:  # another drive (Windows)
        return str(Path(path).resolve())


def camera_json(camera) -> dict[str, Any]:
    """A Camera as JSON (``far`` = null for an infinite far plane)."""
    return {
        "position": [float(x) for x in camera.position],
        "target": [float(x) for x in camera.target],
        "up": [float(x) for x in camera.up],
        "fov_y": float(camera.fov_y),
        "near": float(camera.near),
        "far": None if math.isinf(camera.far) else float(camera.far),
        "name": camera.name,
    }


def workspace_document(ws: Workspace, path: str | Path) -> dict[str, Any]:
    base = Path(path).parent
    return {
        "format": WORKSPACE_FORMAT,
        "version": WORKSPACE_VERSION,
        "generator": generator(),
        "scene": _rel(ws.scene, base),
        "size": [int(ws.size[0]), int(ws.size[1])],
        "camera": None if ws.camera is None else camera_json(ws.camera),
        "preset_file": _rel(ws.preset_file, base),
        "preset": document(ws.params, "engine", name=ws.name, source=ws.source, comment=ws.comment),
        "tool_params": {n: ws.params[n] for n in TOOL_STATE},
        "gui": dict(ws.gui),
    }


def save_workspace(ws: Workspace, path: str | Path, force: bool = False) -> Saved:
    """Save like :func:`save` (temporary file, fsync, rename, backup, --force rule)."""
    path = Path(path)
    try:
        data = (format_json(workspace_document(ws, path)) + "\n").encode("utf-8")
    except (ValueError, TypeError, RecursionError, UnicodeEncodeError) as exc:
        raise PresetError(f"{path}: cannot write this workspace as JSON: {exc}") from None
    parse_workspace(data, path)  # never write what we cannot read back
    return save_bytes(data, path, WORKSPACE_FORMAT, force)


def load_workspace(path: str | Path) -> Workspace:
    path = Path(path)
    return parse_workspace(read_preset_bytes(path, "workspace"), path)


def _vec3(value: Any, path: str, where: str) -> tuple[float, float, float]:
    ok = (
        isinstance(value, list)
        and len(value) == 3
        and all(isinstance(x, int | float) and not isinstance(x, bool) for x in value)
    )
    if not ok:
        raise PresetError(f"{where}: {path} = {_show(value)}: must be an array of 3 numbers")
    return (float(value[0]), float(value[1]), float(value[2]))


def _number(value: Any, path: str, where: str, lo: float, hi: float, open_lo=False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise PresetError(f"{where}: {path} = {_show(value)}: must be a number")
    if value < lo or (open_lo and value == lo) or value > hi:
        left = "(" if open_lo else "["
        raise PresetError(f"{where}: {path} = {_show(value)}: must be in {left}{lo:g}, {hi:g}]")
    return float(value)


def _camera(c: Any, where: str):
    from app.camera import Camera

    c = _object(c, "camera", where)
    _only(c, _CAMERA_KEYS, "camera", where)
    for key in ("position", "target"):
        if key not in c:
            raise PresetError(f'{where}: camera has no "{key}"')
    far = c.get("far", 500.0)
    near = _number(c.get("near", 0.05), "camera.near", where, 0.0, 1e9, open_lo=True)
    return Camera(
        _vec3(c["position"], "camera.position", where),
        _vec3(c["target"], "camera.target", where),
        fov_y=_number(c.get("fov_y", 45.0), "camera.fov_y", where, 0.01, 179.0),
        near=near,
        far=math.inf if far is None else _number(far, "camera.far", where, near, 1e12, True),
        up=_vec3(c.get("up", [0.0, 1.0, 0.0]), "camera.up", where),
        name=_text(c.get("name", ""), "camera.name", where),
    )


def parse_workspace(data: bytes | str, path: str | Path) -> Workspace:
    """A workspace from its bytes; ``path`` names it and anchors its relative paths."""
    path = Path(path)
    where = str(path)
    doc = _object(decode_json(data, where), "(top level)", where, "workspace fields")
    if doc.get("format") != WORKSPACE_FORMAT:
        raise PresetError(
            f'{where}: format = {_show(doc.get("format"))}: expected "{WORKSPACE_FORMAT}"'
        )
    version = doc.get("version")
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise PresetError(f"{where}: version = {_show(version)}: must be a positive integer")
    if version > WORKSPACE_VERSION:
        raise PresetError(
            f"{where}: workspace version {version} is newer than this tool reads "
            f"({WORKSPACE_VERSION}); update Alchemy AO Studio"
        )
    _only(doc, _WS_TOP, "", where)
    if "preset" not in doc:
        raise PresetError(f'{where}: no "preset" field (the preset being tuned)')
    preset = from_document(_object(doc["preset"], "preset", where), f"{where}: preset")
    tool = _object(doc.get("tool_params", {}), "tool_params", where, "NAME: value")
    _only(tool, TOOL_STATE, "tool_params", where)
    values = dict(preset.values)
    for name, value in tool.items():
        values[name] = field_value(BY_NAME[name], value, f"tool_params.{name}", where)
    size = doc.get("size", [1280, 720])
    ok = (
        isinstance(size, list)
        and len(size) == 2
        and all(isinstance(x, int) and not isinstance(x, bool) and 1 <= x <= 16384 for x in size)
    )
    if not ok:
        raise PresetError(f"{where}: size = {_show(size)}: must be [width, height] in 1..16384")

    def file_field(key: str) -> Path | None:
        value = doc.get(key)
        return None if value is None else path.parent / _text(value, key, where)

    return Workspace(
        params=Params(values),
        scene=file_field("scene"),
        camera=None if doc.get("camera") is None else _camera(doc["camera"], where),
        size=(size[0], size[1]),
        preset_file=file_field("preset_file"),
        name=preset.name,
        source=preset.source,
        comment=preset.comment,
        gui=dict(_check_json(_object(doc.get("gui", {}), "gui", where), "gui", where)),
    )
