"""What the studio said: the Messages log in the left column and the latest error's banner
above the views."""

from __future__ import annotations

from imgui_bundle import imgui

from app.gui.style import ERROR_RED


def draw_log(app) -> None:
    n_err = sum(1 for m in app.messages if m[0] == "error")
    if not imgui.collapsing_header(f"Messages ({n_err} errors)###messages"):
        return
    for level, text, _t in reversed(app.messages[-40:]):
        imgui.push_text_wrap_pos(0)
        if level == "error":
            imgui.text_colored(ERROR_RED, text)
        else:
            imgui.text_disabled(text)
        imgui.pop_text_wrap_pos()


def draw_banner(app) -> None:
    """The latest error, in red above the views, until dismissed (the log keeps them all)."""
    if not app.banner:
        return
    dl = imgui.get_window_draw_list()
    top = imgui.get_cursor_screen_pos()
    dl.channels_split(2)
    dl.channels_set_current(1)
    imgui.begin_group()
    if imgui.small_button("Dismiss###dismiss_error"):
        app.banner = None
    imgui.same_line()
    imgui.push_text_wrap_pos(0)
    imgui.text_colored((1.0, 0.88, 0.84, 1.0), app.banner or "")
    imgui.pop_text_wrap_pos()
    imgui.end_group()
    dl.channels_set_current(0)
    bottom = imgui.get_item_rect_max()
    right = top.x + imgui.get_content_region_avail().x
    dl.add_rect_filled(
        (top.x - 4, top.y - 3), (right, bottom.y + 3), imgui.IM_COL32(110, 24, 24, 255), 4
    )
    dl.channels_merge()
    imgui.dummy((0, 4))
