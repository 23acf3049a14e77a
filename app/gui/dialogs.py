"""The studio's dialogs and what the panels keep between frames: the unsaved-changes
confirmation, the path dialogs (ImGui's or the desktop's), and :class:`UiState`."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from imgui_bundle import imgui

from app import PRESET_DIR
from app.gui import store


@dataclass
class Confirm:
    message: str
    action: Callable[[], object]
    yes: str = "Discard changes"
    offer_save: bool = True
    opened: bool = False


# kind → (title, button, suggestions, filters for native dialogs, save?)
PATH_KINDS = {
    "open_scene": ("Open scene", "Open", "scenes", ["glTF scenes", "*.gltf *.glb"], False),
    "open_preset": ("Open preset", "Open", "presets", ["Presets", "*.json"], False),
    "save_as": ("Save preset as", "Save", "presets", ["Presets", "*.json"], True),
    "export": ("Export preset for the engine", "Export", "presets", ["Presets", "*.json"], True),
    "load_workspace": ("Load workspace", "Load", "", ["Workspaces", "*.json"], False),
    "save_workspace": ("Save workspace", "Save", "", ["Workspaces", "*.json"], True),
}


@dataclass
class PathAsk:
    kind: str
    text: str = ""
    opened: bool = False
    native: object | None = None


@dataclass
class UiState:
    confirm: Confirm | None = None
    path_ask: PathAsk | None = None
    last_render_error: str | None = None
    workspace_path: str = "session.aoworkspace.json"
    param_error: tuple[str, str] | None = None  # (name, message) under that widget
    grid_popup: bool = False
    extra: dict = field(default_factory=dict)

    def ask_path(self, kind: str, default: str = "") -> None:
        self.path_ask = PathAsk(kind, default)


def default_preset_path(app) -> str:
    return str(app.session.doc.path or (PRESET_DIR / "my_preset.json"))


def draw(app) -> None:
    ui = app.ui
    if ui.confirm is not None and not ui.confirm.opened:
        imgui.open_popup("Unsaved changes###confirm")
        ui.confirm.opened = True
    if imgui.begin_popup_modal(
        "Unsaved changes###confirm", None, imgui.WindowFlags_.always_auto_resize
    )[0]:
        c = ui.confirm
        imgui.text(c.message if c else "")
        if imgui.button(f"{c.yes if c else 'OK'}###confirm_yes") and c:
            ui.confirm = None
            imgui.close_current_popup()
            c.action()
        if c and c.offer_save:
            imgui.same_line()
            if imgui.button("Save the preset first###confirm_save"):
                ui.confirm = None
                imgui.close_current_popup()
                if app.session.save_preset():
                    c.action()
        imgui.same_line()
        if imgui.button("Cancel###confirm_cancel"):
            ui.confirm = None
            imgui.close_current_popup()
        imgui.end_popup()
    _path_modal(app)


def _suggestions(app, which: str) -> list[str]:

    if which == "scenes":
        return [str(p) for p in store.known_scenes()]
    if which == "presets":
        return [str(p) for p in store.known_presets()]
    return []


def _path_modal(app) -> None:
    ui = app.ui
    ask = ui.path_ask
    if ask is None:
        return
    title, button, which, filters, saving = PATH_KINDS[ask.kind]

    if app.native_dialogs and store.native_dialogs_available():
        _native_dialog(app, ask, title, filters, saving)
        return
    name = f"{title}###path_dialog"
    if not ask.opened:
        imgui.open_popup(name)
        ask.opened = True
    imgui.set_next_window_size((760, 0))
    if imgui.begin_popup_modal(name, None, 0)[0]:
        imgui.text("Path (or drop a file onto the window):")
        imgui.set_next_item_width(-1)
        if imgui.is_window_appearing():
            imgui.set_keyboard_focus_here()
        enter, ask.text = imgui.input_text(
            "###path", ask.text, imgui.InputTextFlags_.enter_returns_true
        )
        for s in _suggestions(app, which)[:14]:
            if imgui.selectable(s, s == ask.text)[0]:
                ask.text = s
        if imgui.button(f"{button}###path_ok") or enter:
            ui.path_ask = None
            imgui.close_current_popup()
            _path_chosen(app, ask.kind, ask.text.strip())
        imgui.same_line()
        if imgui.button("Cancel###path_cancel"):
            ui.path_ask = None
            imgui.close_current_popup()
        imgui.end_popup()


def _native_dialog(app, ask: PathAsk, title: str, filters: list[str], saving: bool) -> None:
    from imgui_bundle import portable_file_dialogs as pfd

    if ask.native is None:
        ask.native = (pfd.save_file if saving else pfd.open_file)(title, ask.text, filters)
    if not ask.native.ready(0):
        return
    result = ask.native.result()
    app.ui.path_ask = None
    if isinstance(result, list):
        result = result[0] if result else ""
    if result:
        _path_chosen(app, ask.kind, result)


def _path_chosen(app, kind: str, path: str) -> None:
    if not path:
        return
    p = Path(path).expanduser()
    if kind == "open_scene":
        app.session.open_scene(p)
    elif kind == "open_preset":
        app.session.guarded(lambda: app.session.load_preset(p), f"Load {p.name}")
    elif kind in ("save_as", "export"):
        action = (
            (lambda: app.session.save_preset(p))
            if kind == "save_as"
            else (lambda: app.session.export_engine(p))
        )
        if p.exists() and p != app.session.doc.path:
            app.ui.confirm = Confirm(
                f"{p} exists and is not the preset being edited. Replace it?\n"
                f"(the old file is kept as a numbered backup, {p.name}.N.bak)",
                action,
                yes="Overwrite",
                offer_save=False,
            )
        else:
            action()
    elif kind == "load_workspace":
        app.session.guarded(lambda: app.session.load_workspace(p), f"Load workspace {p.name}")
    elif kind == "save_workspace":
        app.session.save_workspace(p)
