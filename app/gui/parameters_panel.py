"""The parameters panel, generated from the table (app/params.py through app.gui.param_ui), and
the preset header above it (title, dirty marker, undo/redo, save, open).

Widget ids are stable and readable for the ImGui test engine: a parameter's widget is
``###<name>`` (``//Parameters/###sigma``), whatever its label shows.
"""

from __future__ import annotations

from imgui_bundle import imgui

from app.gui import param_ui
from app.gui.dialogs import default_preset_path
from app.gui.style import ERROR_RED, LEFT_W
from app.params import AO_SCALES, Param, ParamError

SLIDER_W = 190.0


ARTIST_BLUE = (0.20, 0.38, 0.66, 1.0)


ENGINE_GREY = (0.36, 0.36, 0.40, 1.0)


CHANGED = (1.0, 0.82, 0.35, 1.0)


def preset_header(app) -> None:
    doc = app.session.doc
    imgui.text("Preset:")
    imgui.same_line()
    if doc.dirty:
        imgui.text_colored(CHANGED, doc.title)
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip("Unsaved changes: " + ", ".join(doc.changed_names()))
    else:
        imgui.text(doc.title)
    imgui.begin_disabled(not doc.can_undo())
    if imgui.button("Undo"):
        app.session.undo()
    imgui.end_disabled()
    imgui.same_line()
    imgui.begin_disabled(not doc.can_redo())
    if imgui.button("Redo"):
        app.session.redo()
    imgui.end_disabled()
    imgui.same_line()
    if imgui.button("Save"):
        app.session.save_preset()
    imgui.same_line()
    if imgui.button("Save as…"):
        app.ui.ask_path("save_as", default_preset_path(app))
    imgui.same_line()
    if imgui.button("Open…"):
        app.ui.ask_path("open_preset", default_preset_path(app))


def draw(app) -> None:
    for group, title, params in param_ui.groups():
        colour = ARTIST_BLUE if group == "artist" else ENGINE_GREY
        imgui.push_style_color(imgui.Col_.header, colour)
        flags = imgui.TreeNodeFlags_.default_open if group in param_ui.OPEN_GROUPS else 0
        if group == "engine":
            flags = imgui.TreeNodeFlags_.default_open
        is_open = imgui.collapsing_header(f"{title}###group_{group}", flags)
        imgui.pop_style_color()
        if not is_open:
            continue
        for p in params:
            _param_widget(app, p)
        if group == "artist":
            if imgui.small_button("r, σ, ε from the scene"):
                app.session.scene_defaults_rse()
            if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
                imgui.set_tooltip(
                    "r = 3 % of the scene's bounding-box diagonal; σ and ε scaled with r "
                    "(app/params.py, scene_defaults)"
                )


# Numeric parameters that take only a few values: a combo, not a slider of refusals.
DISCRETE = {"ao_scale": AO_SCALES}


def _fmt(v) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def _param_widget(app, p: Param) -> None:
    params = app.session.params
    v = params[p.name]
    default = param_ui.default_for(p, app.session.sd)
    changed = v != app.session.doc.saved[p.name]
    text = param_ui.label(p) + param_ui.widget_id(p)
    imgui.set_next_item_width(SLIDER_W)
    if changed:
        imgui.push_style_color(imgui.Col_.text, CHANGED)
    if p.name in DISCRETE:
        edited, nv = False, v
        if imgui.begin_combo(text, _fmt(v)):
            for c in DISCRETE[p.name]:
                if imgui.selectable(_fmt(c), c == v)[0] and c != v:
                    edited, nv = True, c
            imgui.end_combo()
    elif p.type is float:
        rng = param_ui.slider_range(p, default)
        lo, hi = min(rng.lo, v), max(rng.hi, v)
        flags = imgui.SliderFlags_.no_round_to_format
        if rng.log:
            flags |= imgui.SliderFlags_.logarithmic
        edited, nv = imgui.slider_float(text, float(v), lo, hi, "%.4g", flags)
    elif p.type is int:
        rng = param_ui.slider_range(p, default)
        edited, nv = imgui.slider_int(text, int(v), int(min(rng.lo, v)), int(max(rng.hi, v)))
    elif p.type is bool:
        edited, nv = imgui.checkbox(text, bool(v))
    else:
        edited, nv = False, v
        if imgui.begin_combo(text, str(v)):
            for c in p.choices:
                if imgui.selectable(c, c == v)[0] and c != v:
                    edited, nv = True, c
            imgui.end_combo()
    if changed:
        imgui.pop_style_color()
    active = imgui.is_item_active()
    if edited:
        try:
            new = params.replace(**{p.name: nv})
        except ParamError as exc:
            app.ui.param_error = (p.name, str(exc))
        else:
            app.ui.param_error = None
            app.session.edit(new, final=not active)
    if imgui.is_item_deactivated_after_edit():
        app.session.doc.commit()
    if not active and imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
        imgui.set_tooltip(param_ui.tooltip(p, app.session.sd))
    if imgui.begin_popup_context_item(f"menu_{p.name}"):
        if imgui.menu_item_simple(f"Reset {p.symbol} to the default ({_fmt(default)})"):
            _set(app, p, default)
        saved = app.session.doc.saved[p.name]
        if imgui.menu_item_simple(f"Revert {p.symbol} to the saved value ({_fmt(saved)})"):
            _set(app, p, saved)
        imgui.end_popup()
    if app.ui.param_error and app.ui.param_error[0] == p.name:
        imgui.push_text_wrap_pos(LEFT_W - 10)
        imgui.text_colored(ERROR_RED, app.ui.param_error[1])
        imgui.pop_text_wrap_pos()


def _set(app, p: Param, value) -> None:
    try:
        app.session.edit(app.session.params.replace(**{p.name: value}), final=True)
    except ParamError as exc:
        app.ui.param_error = (p.name, str(exc))
