"""The GUI's one adapter to :mod:`app.presets` and :mod:`app.workspace`: load, save, export for
the engine, workspace.

Everything the GUI does with files goes through these few functions, so a change in the
preset module's API is adapted here only. Errors come out as :class:`StoreError` (the preset
module's messages name the file, the JSON path and the fix); :class:`NotOurs` is the one the
GUI answers with a confirmation: the file exists and another program wrote it.

- A preset holds only what the engine needs (``scope: engine``, every field resolved). The
  GUI-only values (albedo, the VO and HBAO settings) are tool state: loading a preset keeps
  their current values, and they are saved in the workspace.
- The workspace (``*.aoworkspace.json``) holds the session: scene, render size, camera, every
  parameter, the preset file in use, and the view layout (``gui``).
"""

from __future__ import annotations

import shutil
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from app import DEFAULT_SCENE, PRESET_DIR, presets, workspace
from app.params import ParamError, Params
from app.scene import sample_scenes

WORKSPACE_SUFFIX = workspace.WORKSPACE_SUFFIX
TOOL_STATE = presets.TOOL_STATE  # parameters that never go into a preset


class StoreError(ValueError):
    """A preset or workspace file that could not be read or written; says which and why."""


class NotOurs(StoreError):
    """Saving would replace a file Alchemy AO Studio did not write: ask, then ``force``."""

    def __init__(self, message: str, path: Path):
        super().__init__(message)
        self.path = path


def load_preset(
    path: str | Path, base: Mapping[str, Any], say: Callable[[str], Any] | None = None
) -> tuple[Params, presets.Preset]:
    """The preset's values over ``base`` (what the fields the preset omits keep: the scene's
    r, σ, ε and the current tool state); migration notices go to ``say``."""
    try:
        preset = presets.load(path)
        params = preset.params(dict(base))
    except (presets.PresetError, ParamError) as exc:
        raise StoreError(str(exc)) from None
    for note in preset.notices:
        if say is not None:
            say(note)
    return params, preset


def _save(doc, path: Path, force: bool) -> Path:
    try:
        return presets.save(doc, path, force=force).path
    except presets.OverwriteRefused as exc:
        raise NotOurs(str(exc), path) from None
    except (presets.PresetError, ParamError) as exc:
        raise StoreError(str(exc)) from None


def save_preset(
    params: Params,
    path: str | Path,
    force: bool = False,
    like: presets.Preset | None = None,
) -> Path:
    """Write the engine preset for ``params`` (atomic, the old file kept as a numbered
    NAME.N.bak), with the name, source and comment of the preset it was loaded from
    (``like``)."""
    meta = {}
    if like is not None:
        meta = {"name": like.name, "source": like.source, "comment": like.comment}
    try:
        doc = presets.document(params, "engine", **meta)
    except presets.PresetError as exc:
        raise StoreError(f"{path}: {exc}") from None
    return _save(doc, Path(path), force)


def export_engine(params: Params, path: str | Path, force: bool = False) -> Path:
    """What the engine reads: the resolved engine preset (no tool state, no metadata)."""
    return _save(params, Path(path), force)


def save_workspace(
    path: str | Path,
    *,
    params: Params,
    scene: Path | None,
    camera,
    size: tuple[int, int],
    preset_file: Path | None,
    gui: dict[str, Any],
    force: bool = False,
) -> Path:
    ws = workspace.Workspace(
        params=params,
        scene=scene,
        camera=camera,
        size=tuple(size),
        preset_file=preset_file,
        gui=gui,
    )
    try:
        return workspace.save_workspace(ws, path, force=force).path
    except presets.OverwriteRefused as exc:
        raise NotOurs(str(exc), Path(path)) from None
    except (presets.PresetError, ParamError) as exc:
        raise StoreError(str(exc)) from None


def load_workspace(path: str | Path) -> workspace.Workspace:
    """``.params`` (every parameter), ``.scene``, ``.camera`` (or None), ``.size``,
    ``.preset_file`` and ``.gui`` (the view layout)."""
    try:
        return workspace.load_workspace(path)
    except (presets.PresetError, ParamError) as exc:
        raise StoreError(str(exc)) from None


def known_scenes() -> list[Path]:
    """Scenes to offer in the open dialog and the Sample scenes menu: the default one and the
    sample scenes shipped in assets/scenes."""
    return [DEFAULT_SCENE, *sample_scenes()]


def known_presets() -> list[Path]:
    return sorted(PRESET_DIR.glob("*.json")) if PRESET_DIR.is_dir() else []


def native_dialogs_available() -> bool:
    """portable-file-dialogs needs one of these helpers on Linux."""
    if sys.platform != "linux":
        return True
    return any(shutil.which(x) for x in ("zenity", "kdialog", "matedialog", "qarma"))
