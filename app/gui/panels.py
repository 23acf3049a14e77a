"""The studio's frame of windows: the left column (preset, parameters, timings, the error
decomposition, in motion, messages), the views window (toolbar, banner, the view area, status)
and the modal dialogs, each drawn by its own module."""

from __future__ import annotations

from imgui_bundle import imgui

from app.gui import (
    decomposition_panel,
    dialogs,
    menus,
    messages,
    motion_panel,
    parameters_panel,
    timings_panel,
    views_panel,
)
from app.gui.style import LEFT_W

WINDOW_FLAGS = (
    imgui.WindowFlags_.no_move
    | imgui.WindowFlags_.no_resize
    | imgui.WindowFlags_.no_collapse
    | imgui.WindowFlags_.no_saved_settings
    | imgui.WindowFlags_.no_bring_to_front_on_focus
    # The window clears to the panels' colour (studio.BACKGROUND): drawing a blended
    # background over the whole window costs ~20 ms a frame on llvmpipe.
    | imgui.WindowFlags_.no_background
)


def draw(app):
    """All panels for one frame; returns the views' input (or None before the scene)."""
    if not app.ready:
        imgui.text("Loading…")
        return None
    menus.shortcuts(app)
    menus.main_menu(app)
    vp = imgui.get_main_viewport()  # its work area already leaves out the main menu bar
    x, y = vp.work_pos.x, vp.work_pos.y
    w, h = vp.work_size.x, vp.work_size.y
    left = min(LEFT_W, w * 0.4)
    imgui.set_next_window_pos((x, y))
    imgui.set_next_window_size((left, h))
    imgui.begin("Parameters", None, WINDOW_FLAGS)
    parameters_panel.preset_header(app)
    parameters_panel.draw(app)
    timings_panel.draw(app)
    decomposition_panel.draw(app)
    motion_panel.draw(app)
    messages.draw_log(app)
    imgui.end()
    imgui.set_next_window_pos((x + left, y))
    imgui.set_next_window_size((w - left, h))
    imgui.begin(
        "Views",
        None,
        WINDOW_FLAGS | imgui.WindowFlags_.no_scrollbar | imgui.WindowFlags_.no_scroll_with_mouse,
    )
    views_panel.toolbar(app)
    messages.draw_banner(app)
    status_h = imgui.get_text_line_height_with_spacing() * 2 + 6
    imgui.begin_child(
        "viewport",
        (0, -status_h),
        0,
        imgui.WindowFlags_.no_scrollbar | imgui.WindowFlags_.no_scroll_with_mouse,
    )
    r = app.session.renderer
    p = app.session.params
    lod = (p.samples_per_band, p.max_bands, p.lod, p.s)
    inp = app.viewer.draw(r.textures, r.pixel, lod)
    imgui.end_child()
    views_panel.status(app)
    imgui.end()
    dialogs.draw(app)
    return inp
