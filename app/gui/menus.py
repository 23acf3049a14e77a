"""The studio's main menu bar (File, Edit, View, Camera) and its keyboard shortcuts."""

from __future__ import annotations

from pathlib import Path

from imgui_bundle import imgui

from app.gui import store
from app.gui.dialogs import default_preset_path
from app.gui.renderer import VIEWS

RENDER_SIZES = ((640, 360), (960, 540), (1280, 720), (1920, 1080))


def shortcuts(app) -> None:
    io = imgui.get_io()
    if io.want_text_input:
        return
    ctrl, shift = io.key_ctrl, io.key_shift

    def pressed(key) -> bool:
        return imgui.is_key_pressed(key, False)

    if ctrl and pressed(imgui.Key.z):
        app.session.redo() if shift else app.session.undo()
    elif ctrl and pressed(imgui.Key.y):
        app.session.redo()
    elif ctrl and pressed(imgui.Key.s):
        app.ui.ask_path("save_as", default_preset_path(app)) if shift else app.session.save_preset()
    elif ctrl and pressed(imgui.Key.o):
        app.ui.ask_path("open_scene", str(app.session.scene_path))
    elif ctrl and pressed(imgui.Key.p):
        app.ui.ask_path("open_preset", default_preset_path(app))
    elif pressed(imgui.Key.f5):
        app.reload_shaders()
    elif pressed(imgui.Key.f12):
        app.request_screenshot(Path("aostudio-window.png").resolve())


def main_menu(app) -> float:
    if not imgui.begin_main_menu_bar():
        return 0.0
    h = imgui.get_window_height()
    ui = app.ui
    if imgui.begin_menu("File"):
        if imgui.menu_item_simple("Open scene…", "Ctrl+O"):
            ui.ask_path("open_scene", str(app.session.scene_path))
        if imgui.begin_menu("Sample scenes"):
            for path in store.known_scenes():
                if imgui.menu_item_simple(
                    path.parent.name if path.parent.name != "assets" else path.stem
                ):
                    app.session.open_scene(path)
            imgui.end_menu()
        imgui.separator()
        if imgui.menu_item_simple("Open preset…", "Ctrl+P"):
            ui.ask_path("open_preset", default_preset_path(app))
        if imgui.menu_item_simple("Save preset", "Ctrl+S"):
            app.session.save_preset()
        if imgui.menu_item_simple("Save preset as…", "Ctrl+Shift+S"):
            ui.ask_path("save_as", default_preset_path(app))
        if imgui.menu_item_simple("Export for the engine…"):
            stem = app.session.doc.path.stem if app.session.doc.path else "preset"
            ui.ask_path("export", str(Path(stem + ".engine.json").resolve()))
        imgui.separator()
        if imgui.menu_item_simple("Load workspace…"):
            ui.ask_path("load_workspace", ui.workspace_path)
        if imgui.menu_item_simple("Save workspace (camera, views)…"):
            ui.ask_path("save_workspace", ui.workspace_path)
        imgui.separator()
        if imgui.menu_item_simple("Reload shaders", "F5"):
            app.reload_shaders()
        if imgui.menu_item_simple("Screenshot of the window", "F12"):
            app.request_screenshot(Path("aostudio-window.png").resolve())
        imgui.separator()
        if imgui.menu_item_simple("Quit"):
            app.quit()
        imgui.end_menu()
    if imgui.begin_menu("Edit"):
        if imgui.menu_item_simple("Undo", "Ctrl+Z", False, app.session.doc.can_undo()):
            app.session.undo()
        if imgui.menu_item_simple("Redo", "Ctrl+Y", False, app.session.doc.can_redo()):
            app.session.redo()
        imgui.separator()
        if imgui.menu_item_simple("r, σ, ε from the scene's size"):
            app.session.scene_defaults_rse()
        if imgui.menu_item_simple("Reset every parameter"):
            app.session.reset_params()
        imgui.end_menu()
    if imgui.begin_menu("View"):
        st = app.viewer.state
        if imgui.menu_item_simple("Grid", "", st.layout == "grid"):
            st.layout = "grid"
        if imgui.menu_item_simple("Single view with thumbnails", "", st.layout == "single"):
            st.layout = "single"
        if imgui.menu_item_simple("A/B wipe", "", st.wipe):
            st.wipe = not st.wipe
            st.layout = "single"
        imgui.separator()
        if imgui.begin_menu("Views in the grid"):
            for v, title in VIEWS.items():
                if imgui.menu_item_simple(title, "", v in st.grid):
                    st.grid = [x for x in st.grid if x != v] if v in st.grid else st.grid + [v]
            imgui.end_menu()
        if imgui.begin_menu("Render size"):
            for s in RENDER_SIZES:
                if imgui.menu_item_simple(
                    f"{s[0]}×{s[1]}", "", tuple(app.session.renderer.size) == s
                ):
                    app.session.set_render_size(s)
            imgui.end_menu()
        imgui.end_menu()
    if imgui.begin_menu("Camera"):
        if imgui.menu_item_simple("Reset to fit the scene", "F"):
            app.session.reset_camera()
        if imgui.menu_item_simple("Start camera"):
            app.session.use_start_camera()
        if app.session.scene.cameras:
            imgui.separator_text("Cameras in the file")
            ids = app.session.scene.camera_ids or range(
                len(app.session.scene.cameras)
            )  # the glTF index
            for i, (ci, cam) in enumerate(zip(ids, app.session.scene.cameras, strict=True)):
                if imgui.menu_item_simple(f"{ci}: {cam.name or 'camera'}##cam{i}"):
                    app.session.use_file_camera(i)
        imgui.separator()
        imgui.text_disabled("Left-drag orbit · right-drag pan · wheel dolly")
        imgui.text_disabled("W A S D fly · Q E down/up · Shift faster")
        imgui.text_disabled("Ctrl+wheel pixel zoom · middle-drag moves the zoom")
        imgui.end_menu()
    s = app.session
    imgui.text_disabled(f"   {s.scene_path.name if s.scene_path else ''}  ·  {s.doc.title}")
    imgui.end_main_menu_bar()
    return h
