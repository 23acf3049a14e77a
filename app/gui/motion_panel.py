"""The *In motion* section: a camera path played at the live parameters, its Flicker view and
figures (its model: app/gui/motion_view.py)."""

from __future__ import annotations

from imgui_bundle import imgui

from app.algorithms import PRIMARY, REGISTRY
from app.gui.style import ERROR_RED

MOTION_TIP = (
    "aostudio motion for the live parameters: play a camera path from the camera on screen, "
    "one frame per window frame, and see each frame's Flicker view, |A_t - A_t-1| at the same "
    "surface point (reprojected through the two cameras and the G-buffer z; grey: off screen, "
    "disoccluded or sky). Once the path has played: flicker (RMS, p99 of the change) and view "
    "dependence (deviation over frames at points seen in half of them). Any change drops them."
)


MOTION_AMOUNTS = {"orbit": ("°", 20.0, 1.0, 90.0), "pan": ("°", 10.0, 1.0, 60.0)}


def draw(app) -> None:
    """In motion: play a camera path at the live parameters (the model:
    app/gui/motion_view.py), the Flicker view of the latest frame and the path's figures."""
    from app.gui.motion_view import DEFAULT_FRAMES, PATHS

    m, extra = app.analyses.motion, app.ui.extra
    app.analyses.motion_open = imgui.collapsing_header("In motion###motion")
    if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
        imgui.set_tooltip(MOTION_TIP)
    if not app.analyses.motion_open:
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
