"""The *Where the error comes from* section: aostudio errors' parts for the frame on screen (its
model: app/gui/decomposition.py)."""

from __future__ import annotations

from imgui_bundle import imgui

from app.algorithms import ALGOS, PRIMARY, REGISTRY
from app.analysis.errors import COMBINED, PART_COLOURS, PART_TITLES, PARTS
from app.gui.decomposition import MAPS
from app.gui.style import ERROR_RED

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


def draw(app) -> None:
    """Where the error comes from: aostudio errors' parts for the frame on screen, once the
    live reference has converged (the model: app/gui/decomposition.py)."""
    d = app.analyses.decomposition
    app.analyses.decomposition_open = imgui.collapsing_header(
        "Where the error comes from###decomposition"
    )
    if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
        imgui.set_tooltip(DECOMPOSITION_TIP)
    if not app.analyses.decomposition_open:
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
