"""The studio's panels: menus, the parameters panel generated from the table, the views window
with its toolbar, timings, messages, and the modal dialogs (unsaved changes, file paths).

Widget ids are stable and readable for the ImGui test engine: a parameter's widget is
``###<name>`` (``//Parameters/###sigma``), whatever its label shows.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from imgui_bundle import imgui, implot

from app import PRESET_DIR
from app.algorithms import ALGOS, PRIMARY, REGISTRY
from app.analysis.errors import COMBINED, PART_COLOURS, PART_TITLES, PARTS
from app.gui import param_ui, store
from app.gui.decomposition import MAPS
from app.gui.renderer import PREVIEW_SCALES, VIEWS
from app.params import AO_SCALES, Param, ParamError

LEFT_W = 410.0
SLIDER_W = 190.0
RENDER_SIZES = ((640, 360), (960, 540), (1280, 720), (1920, 1080))
ERROR_RED = (1.0, 0.45, 0.40, 1.0)
ARTIST_BLUE = (0.20, 0.38, 0.66, 1.0)
ENGINE_GREY = (0.36, 0.36, 0.40, 1.0)
CHANGED = (1.0, 0.82, 0.35, 1.0)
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


# --- the frame -------------------------------------------------------------------------
def draw(app):
    """All panels for one frame; returns the views' input (or None before the scene)."""
    if not app.ready:
        imgui.text("Loading…")
        return None
    _shortcuts(app)
    _main_menu(app)
    vp = imgui.get_main_viewport()  # its work area already leaves out the main menu bar
    x, y = vp.work_pos.x, vp.work_pos.y
    w, h = vp.work_size.x, vp.work_size.y
    left = min(LEFT_W, w * 0.4)
    imgui.set_next_window_pos((x, y))
    imgui.set_next_window_size((left, h))
    imgui.begin("Parameters", None, WINDOW_FLAGS)
    _preset_header(app)
    _parameters(app)
    _timings(app)
    _decomposition(app)
    _motion(app)
    _messages(app)
    imgui.end()
    imgui.set_next_window_pos((x + left, y))
    imgui.set_next_window_size((w - left, h))
    imgui.begin(
        "Views",
        None,
        WINDOW_FLAGS | imgui.WindowFlags_.no_scrollbar | imgui.WindowFlags_.no_scroll_with_mouse,
    )
    _toolbar(app)
    _banner(app)
    status_h = imgui.get_text_line_height_with_spacing() * 2 + 6
    imgui.begin_child(
        "viewport",
        (0, -status_h),
        0,
        imgui.WindowFlags_.no_scrollbar | imgui.WindowFlags_.no_scroll_with_mouse,
    )
    r = app.renderer
    p = app.params
    lod = (p.samples_per_band, p.max_bands, p.lod, p.s)
    inp = app.viewer.draw(r.textures, r.pixel, lod)
    imgui.end_child()
    _status(app)
    imgui.end()
    _modals(app)
    return inp


# --- menus and shortcuts -------------------------------------------------------------------
def _shortcuts(app) -> None:
    io = imgui.get_io()
    if io.want_text_input:
        return
    ctrl, shift = io.key_ctrl, io.key_shift

    def pressed(key) -> bool:
        return imgui.is_key_pressed(key, False)

    if ctrl and pressed(imgui.Key.z):
        app.redo() if shift else app.undo()
    elif ctrl and pressed(imgui.Key.y):
        app.redo()
    elif ctrl and pressed(imgui.Key.s):
        app.ui.ask_path("save_as", _default_preset_path(app)) if shift else app.save_preset()
    elif ctrl and pressed(imgui.Key.o):
        app.ui.ask_path("open_scene", str(app.scene_path))
    elif ctrl and pressed(imgui.Key.p):
        app.ui.ask_path("open_preset", _default_preset_path(app))
    elif pressed(imgui.Key.f5):
        app.reload_shaders()
    elif pressed(imgui.Key.f12):
        app.request_screenshot(Path("aostudio-window.png").resolve())


def _default_preset_path(app) -> str:
    return str(app.doc.path or (PRESET_DIR / "my_preset.json"))


def _main_menu(app) -> float:
    if not imgui.begin_main_menu_bar():
        return 0.0
    h = imgui.get_window_height()
    ui = app.ui
    if imgui.begin_menu("File"):
        if imgui.menu_item_simple("Open scene…", "Ctrl+O"):
            ui.ask_path("open_scene", str(app.scene_path))
        if imgui.begin_menu("Sample scenes"):
            for path in store.known_scenes():
                if imgui.menu_item_simple(
                    path.parent.name if path.parent.name != "assets" else path.stem
                ):
                    app.open_scene(path)
            imgui.end_menu()
        imgui.separator()
        if imgui.menu_item_simple("Open preset…", "Ctrl+P"):
            ui.ask_path("open_preset", _default_preset_path(app))
        if imgui.menu_item_simple("Save preset", "Ctrl+S"):
            app.save_preset()
        if imgui.menu_item_simple("Save preset as…", "Ctrl+Shift+S"):
            ui.ask_path("save_as", _default_preset_path(app))
        if imgui.menu_item_simple("Export for the engine…"):
            stem = app.doc.path.stem if app.doc.path else "preset"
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
        if imgui.menu_item_simple("Undo", "Ctrl+Z", False, app.doc.can_undo()):
            app.undo()
        if imgui.menu_item_simple("Redo", "Ctrl+Y", False, app.doc.can_redo()):
            app.redo()
        imgui.separator()
        if imgui.menu_item_simple("r, σ, ε from the scene's size"):
            app.scene_defaults_rse()
        if imgui.menu_item_simple("Reset every parameter"):
            app.reset_params()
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
                if imgui.menu_item_simple(f"{s[0]}×{s[1]}", "", tuple(app.renderer.size) == s):
                    app.set_render_size(s)
            imgui.end_menu()
        imgui.end_menu()
    if imgui.begin_menu("Camera"):
        if imgui.menu_item_simple("Reset to fit the scene", "F"):
            app.reset_camera()
        if imgui.menu_item_simple("Start camera"):
            app.use_start_camera()
        if app.scene.cameras:
            imgui.separator_text("Cameras in the file")
            ids = app.scene.camera_ids or range(len(app.scene.cameras))  # the glTF index
            for i, (ci, cam) in enumerate(zip(ids, app.scene.cameras, strict=True)):
                if imgui.menu_item_simple(f"{ci}: {cam.name or 'camera'}##cam{i}"):
                    app.use_file_camera(i)
        imgui.separator()
        imgui.text_disabled("Left-drag orbit · right-drag pan · wheel dolly")
        imgui.text_disabled("W A S D fly · Q E down/up · Shift faster")
        imgui.text_disabled("Ctrl+wheel pixel zoom · middle-drag moves the zoom")
        imgui.end_menu()
    imgui.text_disabled(f"   {app.scene_path.name if app.scene_path else ''}  ·  {app.doc.title}")
    imgui.end_main_menu_bar()
    return h


# --- parameters ----------------------------------------------------------------------
def _preset_header(app) -> None:
    doc = app.doc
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
        app.undo()
    imgui.end_disabled()
    imgui.same_line()
    imgui.begin_disabled(not doc.can_redo())
    if imgui.button("Redo"):
        app.redo()
    imgui.end_disabled()
    imgui.same_line()
    if imgui.button("Save"):
        app.save_preset()
    imgui.same_line()
    if imgui.button("Save as…"):
        app.ui.ask_path("save_as", _default_preset_path(app))
    imgui.same_line()
    if imgui.button("Open…"):
        app.ui.ask_path("open_preset", _default_preset_path(app))


def _parameters(app) -> None:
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
                app.scene_defaults_rse()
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
    params = app.params
    v = params[p.name]
    default = param_ui.default_for(p, app.sd)
    changed = v != app.doc.saved[p.name]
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
            app.edit(new, final=not active)
    if imgui.is_item_deactivated_after_edit():
        app.doc.commit()
    if not active and imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
        imgui.set_tooltip(param_ui.tooltip(p, app.sd))
    if imgui.begin_popup_context_item(f"menu_{p.name}"):
        if imgui.menu_item_simple(f"Reset {p.symbol} to the default ({_fmt(default)})"):
            _set(app, p, default)
        saved = app.doc.saved[p.name]
        if imgui.menu_item_simple(f"Revert {p.symbol} to the saved value ({_fmt(saved)})"):
            _set(app, p, saved)
        imgui.end_popup()
    if app.ui.param_error and app.ui.param_error[0] == p.name:
        imgui.push_text_wrap_pos(LEFT_W - 10)
        imgui.text_colored(ERROR_RED, app.ui.param_error[1])
        imgui.pop_text_wrap_pos()


def _set(app, p: Param, value) -> None:
    try:
        app.edit(app.params.replace(**{p.name: value}), final=True)
    except ParamError as exc:
        app.ui.param_error = (p.name, str(exc))


# --- timings and messages ------------------------------------------------------------------
PASS_LABELS = {
    "gbuffer": "G-buffer",
    "downsample": "Half-size G-buffer",
    "ao": "AO",
    "filter": "filter",
    "composite": "Views (composite)",
}


def pass_label(key: str) -> str:
    """Pass names for people: "alchemy.ao" → "Alchemy AO" (FrameInfo.times_ms keys)."""

    algo, _, stage = key.rpartition(".")
    if not algo:
        return PASS_LABELS.get(key, key)
    return f"{(REGISTRY[algo].short if algo in REGISTRY else algo)} {PASS_LABELS.get(stage, stage)}"


def composite_share(frames) -> float | None:
    """Composite ms over frame ms, summed over the frames of ``frames`` (Studio.frame_log
    rows) that rendered or composited something; None when none did."""
    rows = [f for f in frames if f[2] or f[4] > 0]
    total = sum(f[0] for f in rows)
    return sum(f[4] for f in rows) / total if rows and total > 0 else None


def _timings(app) -> None:
    if not imgui.collapsing_header("Timings###timings", imgui.TreeNodeFlags_.default_open):
        return
    r = app.renderer
    st = r.stats
    imgui.text_wrapped(app.renderer_name)
    imgui.text(
        f"{app.fps():5.1f} fps   frame on screen: {st.which or '-'} {st.size[0]}×{st.size[1]}"
    )
    if imgui.begin_table("passes", 2, imgui.TableFlags_.borders_inner_v):
        if "gbuffer" not in st.times_ms and st.which:
            imgui.table_next_row()
            imgui.table_next_column()
            imgui.text("G-buffer")
            imgui.table_next_column()
            imgui.text_disabled("  reused")
        for key, ms in st.times_ms.items():
            imgui.table_next_row()
            imgui.table_next_column()
            imgui.text(pass_label(key))
            imgui.table_next_column()
            imgui.text(f"{ms:7.1f} ms")
        for label, ms in (("Views (composite)", st.composite_ms), ("Total render", st.total_ms)):
            imgui.table_next_row()
            imgui.table_next_column()
            imgui.text(label)
            imgui.table_next_column()
            imgui.text(f"{ms:7.1f} ms")
        imgui.end_table()
    share = composite_share(app.frame_log[-60:])
    if share is not None:
        imgui.text_disabled(f"Composite: {100 * share:.1f} % of the frame time (frames rendered)")
    fp = app.frame_parts
    if fp:
        imgui.text_disabled(
            f"This frame: render {fp['render']:.1f} · panels {fp['ui']:.1f} · "
            f"warm-up {fp['warm']:.1f} ms (+ ImGui drawing, swap)"
        )
    s = PREVIEW_SCALES[r.preview_scale_index]
    pw, ph = r.preview_size()
    imgui.text_disabled(f"Preview while interacting: 1/{round(1 / s)} = {pw}×{ph}")
    hist = [h for h in app.pass_history if h[0] == "preview"][-120:]
    if hist and implot.begin_plot("##pass_ms", (-1, 120)):
        fit = implot.AxisFlags_.auto_fit
        implot.setup_axes("preview frames", "ms", fit, fit)
        implot.setup_legend(
            implot.Location_.north, implot.LegendFlags_.outside | implot.LegendFlags_.horizontal
        )
        import numpy as np

        xs = np.arange(len(hist), dtype=np.float64)
        for key in dict.fromkeys(k for h in hist for k in h[1]):
            ys = np.array([h[1].get(key, 0.0) for h in hist], dtype=np.float64)
            implot.plot_line(pass_label(key), xs, ys)
        implot.end_plot()
    _speed_vs_accuracy(app)


def _speed_vs_accuracy(app) -> None:
    """Each parameter set tried on this frame while the live reference was on screen: its AO
    + filter time at full size against its RMSE to the reference. (The sweep's Pareto front
    from `aostudio sweep` results would be plotted on the same axes.)"""
    points = list(app.accuracy_points.items())
    if not points:
        imgui.text_disabled("Speed vs accuracy: show the Reference or Error view to plot")
        imgui.text_disabled("each parameter set you try (ms vs RMSE to the reference).")
        return
    import numpy as np

    imgui.text("Speed vs accuracy on this frame")
    if implot.begin_plot("##speed_accuracy", (-1, 150)):
        fit = implot.AxisFlags_.auto_fit
        implot.setup_axes("AO + filter ms (full size)", "RMSE", fit, fit)
        implot.setup_legend(
            implot.Location_.north, implot.LegendFlags_.outside | implot.LegendFlags_.horizontal
        )
        xs = np.array([v[0] for _, v in points], dtype=np.float64)
        ys = np.array([v[1] for _, v in points], dtype=np.float64)
        implot.plot_scatter("tried", xs, ys)
        now = app.accuracy_points.get(app.renderer.good_params)
        if now is not None:
            implot.plot_scatter("now", np.array([now[0]]), np.array([now[1]]))
        implot.end_plot()
    now = app.accuracy_points.get(app.renderer.good_params)
    if now is not None:
        imgui.text_disabled(f"now: {now[2]}: {now[0]:.1f} ms, RMSE {now[1]:.4f} ({now[3]} rays)")


# --- where the error comes from ------------------------------------------------------------
DECOMPOSITION_TIP = (
    "aostudio errors for the frame on screen (app/analysis/errors.py): the filtered AO's\n"
    "error against the world truth, split into four parts that add up to it per pixel.\n"
    "Computed once the live reference has converged; recomputed when the camera, a\n"
    "parameter, the render size or the scene changes."
)
SLOW_METHODS_TIP = (
    "The converged estimate renders at the table's maximum samples, one rotation per frame:\n"
    "at 1280×720 on llvmpipe about 0.6 s (Alchemy), 0.8 s (VO) and 8 s (HBAO) a frame;\n"
    "GTAO (16 slices × 2 × 16 steps) 0.57 s at 480×270, HBAO 0.62 s there."
)


def _rgba(rgb) -> int:
    return imgui.IM_COL32(int(rgb[0]), int(rgb[1]), int(rgb[2]), 255)


def _decomposition(app) -> None:
    """Where the error comes from: aostudio errors' parts for the frame on screen, once the
    live reference has converged (the model: app/gui/decomposition.py)."""
    d = app.decomposition
    app.decomposition_open = imgui.collapsing_header("Where the error comes from###decomposition")
    if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
        imgui.set_tooltip(DECOMPOSITION_TIP)
    if not app.decomposition_open:
        return
    imgui.text("Methods:")
    for a in ALGOS:
        imgui.same_line()
        imgui.begin_disabled(REGISTRY[a].primary)
        changed, on = imgui.checkbox(f"{REGISTRY[a].short}###decomp_{a}", a in d.algos)
        imgui.end_disabled()
        if changed:
            d.set_algos([x for x in d.algos if x != a] + ([a] if on else []))
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip(SLOW_METHODS_TIP)
    if d.stage != "done" or d.result is None:
        if d.stage == "failed":
            imgui.push_text_wrap_pos(0)
            imgui.text_colored(ERROR_RED, d.error or "failed")
            imgui.pop_text_wrap_pos()
            return
        imgui.progress_bar(d.progress, (-1, 0), f"{100 * d.progress:.0f} %")
        imgui.push_text_wrap_pos(0)
        imgui.text_disabled(d.status or "waiting for the reference to converge")
        imgui.pop_text_wrap_pos()
        return
    res = d.result
    shown = app.ui.extra.get("decomposition_algo", PRIMARY.name)
    if shown not in res.methods:
        shown = next(iter(res.methods))
    if len(res.methods) > 1:
        for i, a in enumerate(res.methods):
            if i:
                imgui.same_line()
            if imgui.radio_button(f"{REGISTRY[a].short}###decomp_show_{a}", a == shown):
                shown = a
        app.ui.extra["decomposition_algo"] = shown
    m = res.methods[shown]
    _parts_table(m.stats)
    _share_bar(m.stats)
    _part_thumbnails(app, d, shown, m.stats)
    imgui.push_text_wrap_pos(0)
    imgui.text_disabled(
        f"{REGISTRY[shown].short} vs its truth ({m.truth}); {d.status}. Maps ±0.25: red too "
        "dark · blue too light (the Error view's key)."
    )
    imgui.pop_text_wrap_pos()


def _parts_table(stats: dict) -> None:
    flags = imgui.TableFlags_.borders_inner_h | imgui.TableFlags_.sizing_stretch_prop
    if not imgui.begin_table("decomposition_parts", 5, flags):
        return
    for name, weight in (("part", 2.2), ("RMSE", 1.0), ("mean", 1.1), ("p99", 1.0), ("share", 1.0)):
        imgui.table_setup_column(name, imgui.TableColumnFlags_.width_stretch, weight)
    imgui.table_headers_row()
    rows = [(p, PART_TITLES[p][0], PART_TITLES[p][1]) for p in MAPS]
    rows += [(k, k, " + ".join(PART_TITLES[q][0] for q in v)) for k, v in COMBINED.items()]
    for key, name, what in rows:
        s = stats[key]
        combined = key in COMBINED
        imgui.table_next_row()
        imgui.table_next_column()
        if key in PART_COLOURS:
            c = PART_COLOURS[key]
            imgui.color_button(
                f"##swatch_{key}",
                imgui.ImVec4(c[0] / 255, c[1] / 255, c[2] / 255, 1.0),
                imgui.ColorEditFlags_.no_tooltip,
                (10, 10),
            )
            imgui.same_line()
        (imgui.text_disabled if combined else imgui.text)(name)
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip(f"{name} = {what}")
        for cell in (
            f"{s['rmse']:.4f}",
            f"{s['mean']:+.4f}",
            f"{s['p99']:.3f}",
            f"{100 * s['share']:+.0f} %" if key != "total" else "100 %",
        ):
            imgui.table_next_column()
            (imgui.text_disabled if combined else imgui.text)(cell)
    imgui.end_table()


def _share_bar(stats: dict, height: float = 14.0) -> None:
    """The parts' shares of the total's mean square, stacked (adding up to 1): positive ones
    right of 0, negative ones (a part that cancels others) left of it; the total marked."""
    width = imgui.get_content_region_avail().x
    dl = imgui.get_window_draw_list()
    x0, y0 = imgui.get_cursor_screen_pos()
    y0 += 2
    values = [stats[p]["share"] for p in PARTS]
    pos = sum(v for v in values if v > 0)
    neg = sum(v for v in values if v < 0)
    span = max(pos - neg, 1.0, 1e-12)
    scale = width / span
    zero = x0 + scale * (-neg)
    right = left = zero
    for p, v in zip(PARTS, values, strict=True):
        colour = _rgba(PART_COLOURS[p])
        if v > 0:
            dl.add_rect_filled((right, y0), (right + v * scale, y0 + height), colour)
            right += v * scale
        elif v < 0:
            dl.add_rect_filled((left + v * scale, y0), (left, y0 + height), colour)
            left += v * scale
    dl.add_line((zero, y0 - 2), (zero, y0 + height + 2), imgui.IM_COL32(170, 170, 180, 255))
    xt = zero + scale
    dl.add_line((xt, y0 - 3), (xt, y0 + height + 3), imgui.IM_COL32(240, 240, 240, 255), 2.0)
    imgui.dummy((width, height + 4))
    if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
        imgui.set_tooltip(
            "Share of the total's mean square, mean(part·total)/mean(total²): the shares add "
            "up to 1 (white mark); a negative share cancels others (the filter removing noise)."
        )
    imgui.text_disabled(f"shares of the MSE: parts {neg:+.2f} and {pos:+.2f}, total 1")


def _part_thumbnails(app, d, algo: str, stats: dict) -> None:
    """The total and the four parts as signed maps, in the Error view's colours; hover one
    for a larger view."""
    n = len(MAPS)
    spacing = imgui.get_style().item_spacing.x
    w = (imgui.get_content_region_avail().x - spacing * (n - 1)) / n
    h = w * d.result.mask.shape[0] / d.result.mask.shape[1]
    for i, part in enumerate(MAPS):
        tex = d.texture(app.ctx, algo, part)
        if tex is None:
            return
        if i:
            imgui.same_line()
        imgui.begin_group()
        imgui.image(imgui.ImTextureRef(tex.glo), (w, h), (0, 1), (1, 0))
        lo = imgui.get_item_rect_min()
        app.ui.extra.setdefault("decomposition_thumbs", {})[part] = (lo.x, lo.y, w, h)
        imgui.text_disabled(PART_TITLES[part][0])
        imgui.end_group()
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            s = stats[part]
            name, what = PART_TITLES[part]
            imgui.begin_tooltip()
            imgui.text(f"{REGISTRY[algo].short}: {name} = {what}")
            imgui.text_disabled(
                f"RMSE {s['rmse']:.4f} · mean {s['mean']:+.4f} · p99 {s['p99']:.3f}"
            )
            big = min(480.0, tex.size[0])
            imgui.image(imgui.ImTextureRef(tex.glo), (big, big * h / w), (0, 1), (1, 0))
            imgui.end_tooltip()


MOTION_TIP = (
    "aostudio motion for the live parameters: play a camera path from the camera on screen, "
    "one frame per window frame, and see each frame's Flicker view, |A_t - A_t-1| at the same "
    "surface point (reprojected through the two cameras and the G-buffer z; grey: off screen, "
    "disoccluded or sky). Once the path has played: flicker (RMS, p99 of the change) and view "
    "dependence (deviation over frames at points seen in half of them). Any change drops them."
)
MOTION_AMOUNTS = {"orbit": ("°", 20.0, 1.0, 90.0), "pan": ("°", 10.0, 1.0, 60.0)}


def _motion(app) -> None:
    """In motion: play a camera path at the live parameters (the model:
    app/gui/motion_view.py), the Flicker view of the latest frame and the path's figures."""
    from app.gui.motion_view import DEFAULT_FRAMES, PATHS

    m, extra = app.motion, app.ui.extra
    app.motion_open = imgui.collapsing_header("In motion###motion")
    if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
        imgui.set_tooltip(MOTION_TIP)
    if not app.motion_open:
        return
    kind = extra.get("motion_kind", PATHS[0])
    imgui.set_next_item_width(90)
    changed, i = imgui.combo("###motion_kind", PATHS.index(kind), list(PATHS))
    if changed:
        kind = extra["motion_kind"] = PATHS[i]
    imgui.same_line()
    unit, default, lo, hi = MOTION_AMOUNTS.get(kind, ("", None, 0.0, 0.0))
    if default is not None:
        amount = float(extra.get(f"motion_{kind}", default))
        imgui.set_next_item_width(110)
        _, amount = imgui.slider_float("###motion_amount", amount, lo, hi, f"%.0f{unit} total")
        extra[f"motion_{kind}"] = amount
        extra["motion_path"] = f"{kind}:{amount:g}"
    else:
        extra["motion_path"] = kind  # dolly: a quarter of the way to the target; static
        imgui.text_disabled("a quarter of the way in" if kind == "dolly" else "the same camera")
    imgui.same_line()
    imgui.set_next_item_width(-1)
    frames = int(extra.get("motion_frames", DEFAULT_FRAMES))
    _, frames = imgui.slider_int("###motion_frames", frames, 2, 48, "%d frames")
    extra["motion_frames"] = frames
    if imgui.button("Pause###motion_play" if m.playing else "Play###motion_play"):
        m.pause() if m.playing else m.play()
    imgui.same_line()
    if imgui.button("Step###motion_step"):
        m.step()
    imgui.same_line()
    if imgui.button("Restart###motion_restart"):
        m.restart()
    imgui.same_line()
    imgui.text(f"frame {m.frames_done}/{frames}")
    if m.error:
        imgui.push_text_wrap_pos(0)
        imgui.text_colored(ERROR_RED, m.error)
        imgui.pop_text_wrap_pos()
    _motion_figures(m)
    algo = PRIMARY.name if m.run is None else m.run.algos[0]
    width = imgui.get_content_region_avail().x
    for which, title in (("flicker", "Flicker: |A_t − A_{t−1}|"), ("lit", "Lit")):
        tex = m.texture(app.ctx, algo, which)
        if tex is None:
            continue
        w, h = tex.size
        imgui.text_disabled(f"{title} · {REGISTRY[algo].short} · frame {m.frames_done}")
        imgui.image(imgui.ImTextureRef(tex.glo), (width, width * h / w), (0, 1), (1, 0))
        extra.setdefault("motion_images", {})[which] = tuple(imgui.get_item_rect_min()) + (w, h)


def _motion_figures(m) -> None:
    """The path's figures per method, once its last frame is in."""
    if m.summary is None:
        imgui.text_disabled("play the path for its figures" if not m.playing else "playing…")
        return
    flags = imgui.TableFlags_.borders_inner_h | imgui.TableFlags_.sizing_stretch_prop
    if imgui.begin_table("motion_figures", 4, flags):
        for name in ("method", "flicker RMS", "p99", "view dep."):
            imgui.table_setup_column(name)
        imgui.table_headers_row()
        for a, fig in m.summary["methods"].items():
            imgui.table_next_row()
            cells = (REGISTRY[a].short, fig["flicker"]["rms"], fig["flicker"]["p99"])
            cells += (fig["view_dependence"]["rms"],)
            for c in cells:
                imgui.table_next_column()
                imgui.text(c if isinstance(c, str) else "-" if c is None else f"{c:.4f}")
        imgui.end_table()
    rep = m.summary["reprojection"]
    if rep["points"]:
        imgui.push_text_wrap_pos(0)
        imgui.text_disabled(
            f"co-visible {100 * rep['covisible_fraction']:.0f} % of {rep['points']} pixel "
            f"pairs ({rep['off_screen']} off screen, {rep['disoccluded']} disoccluded)"
        )
        imgui.pop_text_wrap_pos()


def _messages(app) -> None:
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


# --- the views window ----------------------------------------------------------------------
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


def _toolbar(app) -> None:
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


def _banner(app) -> None:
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


def _status(app) -> None:
    r = app.renderer
    st = r.stats
    passes = " · ".join(f"{pass_label(k)} {ms:.1f}" for k, ms in st.times_ms.items())
    state = "refining…" if not r.settled else ("interacting" if app.interacting else "still")
    imgui.text(
        f"{app.fps():5.1f} fps · {st.which} {st.size[0]}×{st.size[1]} · {passes} ms · "
        f"views {st.composite_ms:.1f} ms · {state}"
    )
    mean = r.mean("filtered") if r.still else None  # a read-back: once per still frame
    extra = f"mean filtered A (as shown) {mean:.4f}" if mean is not None else ""
    imgui.text_disabled(f"{app.renderer_name}   {extra}   {app.viewer.hover_text}")


# --- modals --------------------------------------------------------------------------------
def _modals(app) -> None:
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
                if app.save_preset():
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
        app.open_scene(p)
    elif kind == "open_preset":
        app.guarded(lambda: app.load_preset(p), f"Load {p.name}")
    elif kind in ("save_as", "export"):
        action = (
            (lambda: app.save_preset(p)) if kind == "save_as" else (lambda: app.export_engine(p))
        )
        if p.exists() and p != app.doc.path:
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
        app.guarded(lambda: app.load_workspace(p), f"Load workspace {p.name}")
    elif kind == "save_workspace":
        app.save_workspace(p)
