"""The Timings section: the passes of the frame on screen, the preview's pass history, and
speed against accuracy on this frame."""

from __future__ import annotations

from imgui_bundle import imgui, implot

from app.algorithms import REGISTRY
from app.gui.renderer import PREVIEW_SCALES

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
    """Composite ms over frame ms, summed over the frames of ``frames`` (FrameStats.log
    rows) that rendered or composited something; None when none did."""
    rows = [f for f in frames if f[2] or f[4] > 0]
    total = sum(f[0] for f in rows)
    return sum(f[4] for f in rows) / total if rows and total > 0 else None


def draw(app) -> None:
    if not imgui.collapsing_header("Timings###timings", imgui.TreeNodeFlags_.default_open):
        return
    r = app.session.renderer
    st = r.stats
    imgui.text_wrapped(app.renderer_name)
    imgui.text(
        f"{app.frames.fps():5.1f} fps   "
        f"frame on screen: {st.which or '-'} {st.size[0]}×{st.size[1]}"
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
    share = composite_share(app.frames.log[-60:])
    if share is not None:
        imgui.text_disabled(f"Composite: {100 * share:.1f} % of the frame time (frames rendered)")
    fp = app.frames.parts
    if fp:
        imgui.text_disabled(
            f"This frame: render {fp['render']:.1f} · panels {fp['ui']:.1f} · "
            f"warm-up {fp['warm']:.1f} ms (+ ImGui drawing, swap)"
        )
    s = PREVIEW_SCALES[r.preview_scale_index]
    pw, ph = r.preview_size()
    imgui.text_disabled(f"Preview while interacting: 1/{round(1 / s)} = {pw}×{ph}")
    hist = [h for h in app.frames.pass_history if h[0] == "preview"][-120:]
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
    points = list(app.analyses.accuracy_points.items())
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
        now = app.analyses.accuracy_points.get(app.session.renderer.good_params)
        if now is not None:
            implot.plot_scatter("now", np.array([now[0]]), np.array([now[1]]))
        implot.end_plot()
    now = app.analyses.accuracy_points.get(app.session.renderer.good_params)
    if now is not None:
        imgui.text_disabled(f"now: {now[2]}: {now[0]:.1f} ms, RMSE {now[1]:.4f} ({now[3]} rays)")
