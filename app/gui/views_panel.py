"""The views window's toolbar (grid or single view, A/B wipe, pixel zoom) and status line; the
view area itself is app.gui.viewer."""

from __future__ import annotations

from imgui_bundle import imgui

from app.gui.renderer import VIEWS
from app.gui.timings_panel import pass_label


def _view_combo(label: str, current: str, exclude: tuple[str, ...] = ()) -> str:
    out = current
    imgui.set_next_item_width(200)
    if imgui.begin_combo(label, VIEWS.get(current, current)):
        for v, title in VIEWS.items():
            if v in exclude:
                continue
            if imgui.selectable(title, v == current)[0]:
                out = v
        imgui.end_combo()
    return out


def toolbar(app) -> None:
    st = app.viewer.state
    if imgui.radio_button("Grid", st.layout == "grid"):
        st.layout = "grid"
    imgui.same_line()
    if imgui.radio_button("Single", st.layout == "single"):
        st.layout = "single"
    imgui.same_line()
    if st.layout == "single":
        st.main = _view_combo("View", st.main)
        imgui.same_line()
        _, st.wipe = imgui.checkbox("A/B wipe###wipe", st.wipe)
        if st.wipe:
            imgui.same_line()
            exclude = () if st.main == "full" else ("full",)
            st.wipe_b = _view_combo("B", st.wipe_b, exclude)
    else:
        if imgui.button("Views…"):
            imgui.open_popup("grid_views")
        if imgui.begin_popup("grid_views"):
            for v, title in VIEWS.items():
                on = v in st.grid
                if imgui.checkbox(f"{title}###grid_{v}", on)[0]:
                    st.grid = [x for x in st.grid if x != v] if on else st.grid + [v]
            imgui.end_popup()
    imgui.same_line()
    imgui.set_next_item_width(80)
    zooms = ("fit", 1, 2, 4, 8, 16, 32)
    cur = "fit" if st.zoom == 0 else f"{st.zoom:g}:1"
    if imgui.begin_combo("Zoom", cur):
        for z in zooms:
            name = "fit" if z == "fit" else f"{z}:1"
            if imgui.selectable(name, name == cur)[0]:
                st.zoom = 0.0 if z == "fit" else float(z)
                if z == "fit":
                    st.centre = (0.5, 0.5)
        imgui.end_combo()
    if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
        imgui.set_tooltip("Pixel zoom (nearest filtering from 1:1). Ctrl+wheel over a view.")


def status(app) -> None:
    r = app.session.renderer
    st = r.stats
    passes = " · ".join(f"{pass_label(k)} {ms:.1f}" for k, ms in st.times_ms.items())
    state = "refining…" if not r.settled else ("interacting" if app.interacting else "still")
    imgui.text(
        f"{app.frames.fps():5.1f} fps · {st.which} {st.size[0]}×{st.size[1]} · {passes} ms · "
        f"views {st.composite_ms:.1f} ms · {state}"
    )
    mean = r.mean("filtered") if r.still else None  # a read-back: once per still frame
    extra = f"mean filtered A (as shown) {mean:.4f}" if mean is not None else ""
    imgui.text_disabled(f"{app.renderer_name}   {extra}   {app.viewer.hover_text}")
