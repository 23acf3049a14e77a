"""The speed/accuracy plot of a sweep: time (x) against error (y), drawn with Pillow.

:func:`plot_pareto` draws the points of :func:`app.analysis.sweep.run_sweep` (or of a
``points.json`` read back by :func:`app.analysis.sweep.points_from_json`), one colour per
algorithm, with each algorithm's own Pareto front and the front of all of them. Each point's
cost spread is a horizontal error bar through its dot (the median): a thick bar over the
interquartile range ``time_q1_ms``–``time_q3_ms``, the range the front compares, and a thin
whisker with end ticks over ``time_min_ms``–``time_max_ms``. Points without a spread (one
timed frame, or files from before it was measured) have no bar. It reads only what
:class:`PlotPoint` names (the spread attributes optionally), so it does not import the
sweep.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Protocol

from app.algorithms import ALGOS, REGISTRY
from app.fileio import atomic_write


class PlotPoint(Protocol):
    """What the plot reads of a point (:class:`app.analysis.sweep.Point` has it). The spread,
    ``time_min_ms``, ``time_max_ms``, ``time_q1_ms`` and ``time_q3_ms``, is read when the
    point has it (NaN or missing: no bar)."""

    algo: str
    time_ms: float
    front: bool
    algo_front: bool

    def error(self, metric: str = "rmse") -> float: ...

    def short_label(self) -> str: ...


COLOURS = {a.name: a.colour for a in REGISTRY.values()}  # one per method (app/algorithms.py)


def nice_ticks(lo: float, hi: float, n: int = 6) -> list[float]:
    """Round tick values covering [lo, hi], about ``n`` of them (1, 2, 5 × 10^k steps)."""
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        hi = lo + 1.0 if math.isfinite(lo) else 1.0
        lo = hi - 1.0
    raw = (hi - lo) / max(1, n - 1)
    mag = 10 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw)
    start = math.floor(lo / step) * step
    ticks = []
    v = start
    while v <= hi + step * 1e-9:
        ticks.append(round(v, 12))
        v += step
    if ticks[-1] < hi:
        ticks.append(round(ticks[-1] + step, 12))
    return ticks


def spread(p) -> tuple[float, float, float, float] | None:
    """(min, q1, q3, max) of a point's cost, or None when it has no finite spread; a missing
    quartile pair falls back to the min–max alone."""

    def get(name):
        v = getattr(p, name, math.nan)
        return float(v) if v is not None else math.nan

    lo, hi = get("time_min_ms"), get("time_max_ms")
    q1, q3 = get("time_q1_ms"), get("time_q3_ms")
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        return None
    if not (math.isfinite(q1) and math.isfinite(q3)):
        q1 = q3 = get("time_ms")
    return lo, q1, q3, hi


def plot_pareto(
    points: Sequence[PlotPoint],
    path: Path,
    *,
    metric: str = "rmse",
    title: str = "",
    size: tuple[int, int] = (960, 600),
) -> Path:
    """time (x) vs error (y): one colour per algorithm, every point a dot at its median cost
    with its spread as a horizontal error bar (module doc); each algorithm's own front as a
    thin line, the front of all algorithms as a thick grey staircase with its points ringed
    in black; axes with ticks and a legend. PNG written to ``path``."""
    from PIL import Image, ImageDraw

    from app.views import _font

    W, H = size
    img = Image.new("RGB", size, (255, 255, 255))
    d = ImageDraw.Draw(img)
    f_small, f_label, f_title = _font(13), _font(15), _font(17)
    left, right, top, bottom = 78, 24, 46, 62
    x0, x1, y0, y1 = left, W - right, top, H - bottom  # plot box (y0 top)
    xy = [(p.time_ms, p.error(metric)) for p in points]
    bars = [spread(p) for p in points]
    good = [(t, e) for t, e in xy if math.isfinite(t) and math.isfinite(e)]
    ts = [t for t, _ in good] or [0.0, 1.0]
    ts += [b[3] for b, (t, e) in zip(bars, xy, strict=True) if b and math.isfinite(e)]
    es = [e for _, e in good] or [0.0, 1.0]
    xt = nice_ticks(0.0, max(ts) * 1.05, 9)
    e_lo, e_hi = min(es), max(es)
    pad = 0.06 * (e_hi - e_lo or max(e_hi, 1e-3))
    yt = nice_ticks(max(0.0, e_lo - pad), e_hi + pad)

    def X(t):
        return x0 + (t - xt[0]) / (xt[-1] - xt[0]) * (x1 - x0)

    def Y(e):
        return y1 - (e - yt[0]) / (yt[-1] - yt[0]) * (y1 - y0)

    grid_c, axis_c, text_c = (232, 232, 236), (60, 60, 60), (30, 30, 30)
    for t in xt:
        d.line([(X(t), y0), (X(t), y1)], fill=grid_c)
        label = f"{t:g}"
        d.text(
            (X(t) - d.textlength(label, font=f_small) / 2, y1 + 6), label, fill=text_c, font=f_small
        )
    for e in yt:
        d.line([(x0, Y(e)), (x1, Y(e))], fill=grid_c)
        label = f"{e:g}"
        d.text(
            (x0 - 8 - d.textlength(label, font=f_small), Y(e) - 7), label, fill=text_c, font=f_small
        )
    d.rectangle([x0, y0, x1, y1], outline=axis_c)
    xlabel = (
        "AO cost per frame, ms (AO + filter [+ down/upsample]): median, "
        "bars interquartile range (thick) and min–max (thin)"
    )
    d.text(
        ((x0 + x1 - d.textlength(xlabel, font=f_label)) / 2, H - 28),
        xlabel,
        fill=text_c,
        font=f_label,
    )
    ylabel = {
        "rmse": "RMSE vs ray-traced truth (as shipped)",
        "calibrated_rmse": "RMSE vs ray-traced truth (calibrated gain)",
        "flicker": "flicker: RMS of A_t − A_(t−1) along a short orbit",
    }[metric]
    tw = int(d.textlength(ylabel, font=f_label)) + 4
    lab = Image.new("RGB", (tw, 20), (255, 255, 255))
    ImageDraw.Draw(lab).text((2, 1), ylabel, fill=text_c, font=f_label)
    lab = lab.rotate(90, expand=True)
    img.paste(lab, (8, int((y0 + y1) / 2 - tw / 2)))
    if title:
        d.text((x0, 14), title, fill=text_c, font=f_title)

    # The overall front: a staircase (each step holds its error until the next point).
    front = [i for i, p in enumerate(points) if p.front]
    front.sort(key=lambda i: xy[i][0])
    if front:
        stair = []
        for k, i in enumerate(front):
            t, e = xy[i]
            stair.append((X(t), Y(e)))
            nxt = xy[front[k + 1]][0] if k + 1 < len(front) else xt[-1]
            stair.append((X(nxt), Y(e)))
        d.line(stair, fill=(150, 150, 150), width=3)
    for algo in ALGOS:
        own = sorted(
            (i for i, p in enumerate(points) if p.algo == algo and p.algo_front),
            key=lambda i: xy[i][0],
        )
        if len(own) > 1:
            d.line([(X(xy[i][0]), Y(xy[i][1])) for i in own], fill=COLOURS[algo], width=1)
    # The cost spreads: horizontal error bars under the dots.
    for i, p in enumerate(points):
        t, e = xy[i]
        if not (bars[i] and math.isfinite(t) and math.isfinite(e)):
            continue
        lo, q1, q3, hi = bars[i]
        c = COLOURS.get(p.algo, (100, 100, 100))
        y = Y(e)
        d.line([(X(lo), y), (X(hi), y)], fill=c, width=1)
        for end in (lo, hi):
            d.line([(X(end), y - 4), (X(end), y + 4)], fill=c, width=1)
        d.line([(X(q1), y), (X(q3), y)], fill=c, width=5)
    for i, p in enumerate(points):
        t, e = xy[i]
        if not (math.isfinite(t) and math.isfinite(e)):
            continue
        c = COLOURS.get(p.algo, (100, 100, 100))
        r = 6 if p.front else 4
        d.ellipse(
            [X(t) - r, Y(e) - r, X(t) + r, Y(e) + r],
            fill=c,
            outline=(0, 0, 0) if p.front else None,
            width=2 if p.front else 1,
        )
    # Labels of the front's points (short names: R = filter radius, × = AO scale, ...).
    # A label that would overlap an earlier one (or leave the box) is left out.
    boxes: list[tuple[float, float, float, float]] = []
    f_tiny = _font(11)
    for i in front:
        t, e = xy[i]
        text = points[i].short_label()
        if not text:
            continue
        for dx, dy in ((8, -18), (8, 4), (-8 - d.textlength(text, font=f_tiny), -18)):
            bx, by = X(t) + dx, Y(e) + dy
            box = (bx - 2, by - 1, bx + d.textlength(text, font=f_tiny) + 2, by + 14)
            inside = x0 < box[0] and box[2] < x1 and y0 < box[1] and box[3] < y1
            clear = all(
                box[2] < b[0] or b[2] < box[0] or box[3] < b[1] or b[3] < box[1] for b in boxes
            )
            if inside and clear:
                boxes.append(box)
                d.text((bx, by), text, fill=(70, 70, 70), font=f_tiny)
                break
    # Legend.
    present = [a for a in ALGOS if any(p.algo == a for p in points)]
    entries = [(REGISTRY[a].title, COLOURS[a], False) for a in present]
    entries.append(("Pareto front (all methods)", (150, 150, 150), True))
    if any(bars):
        entries.append(("cost: interquartile range, min–max", (90, 90, 90), "bar"))
    lw = max(int(d.textlength(t, font=f_small)) for t, _, _ in entries) + 40
    lx, ly = x1 - lw - 10, y0 + 10
    d.rectangle(
        [lx, ly, lx + lw, ly + 8 + 20 * len(entries)], fill=(255, 255, 255), outline=(200, 200, 200)
    )
    for k, (text, c, is_front) in enumerate(entries):
        cy = ly + 14 + 20 * k
        if is_front == "bar":
            d.line([(lx + 6, cy), (lx + 30, cy)], fill=c, width=1)
            for end in (lx + 6, lx + 30):
                d.line([(end, cy - 4), (end, cy + 4)], fill=c, width=1)
            d.line([(lx + 12, cy), (lx + 24, cy)], fill=c, width=5)
        elif is_front:
            d.line([(lx + 8, cy), (lx + 28, cy)], fill=c, width=3)
            d.ellipse([lx + 12, cy - 6, lx + 24, cy + 6], outline=(0, 0, 0), width=2)
        else:
            d.ellipse([lx + 13, cy - 5, lx + 23, cy + 5], fill=c)
        d.text((lx + 34, cy - 8), text, fill=text_c, font=f_small)
    # Atomic (app/fileio.py): a full disk or Ctrl-C leaves the previous plot intact.
    return atomic_write(path, lambda tmp: img.save(tmp, format="PNG", optimize=True))


def plot_curves(
    series: Sequence[tuple[str, tuple[int, int, int], Sequence[float], bool]],
    *,
    title: str = "",
    xlabel: str = "",
    ylabel: str = "",
    x0_value: int = 0,
    size: tuple[int, int] = (640, 300),
):
    """Lines over a frame index: ``series`` = (label, colour, values, dashed) each, value k at
    x = ``x0_value`` + k (NaN: a gap); axes with ticks and a legend. (h, w, 3) uint8."""
    import numpy as np
    from PIL import Image, ImageDraw

    from app.views import _font

    W, H = size
    img = Image.new("RGB", size, (255, 255, 255))
    d = ImageDraw.Draw(img)
    f_small, f_label = _font(12), _font(14)
    # The legend sits right of the axes, where no curve can run under it.
    lw = max([int(d.textlength(s, font=f_small)) for s, _, _, _ in series] + [0]) + 36
    x0, x1, y0, y1 = 64, W - 16 - lw - 8, 36, H - 44
    n = max([len(v) for _, _, v, _ in series] + [1])
    vals = [float(v) for _, _, vs, _ in series for v in vs if math.isfinite(float(v))]
    yt = nice_ticks(0.0, max(vals + [1e-6]) * 1.08, 6)
    xt = nice_ticks(x0_value, x0_value + max(n - 1, 1), min(8, max(2, n)))
    xt = [t for t in xt if float(t).is_integer()] or [x0_value]
    lo_x, hi_x = x0_value, x0_value + max(n - 1, 1)

    def X(k):
        return x0 + (k - lo_x) / (hi_x - lo_x) * (x1 - x0)

    def Y(v):
        return y1 - (v - yt[0]) / (yt[-1] - yt[0]) * (y1 - y0)

    grid_c, text_c = (232, 232, 236), (30, 30, 30)
    for t in yt:
        d.line([(x0, Y(t)), (x1, Y(t))], fill=grid_c)
        s = f"{t:g}"
        d.text((x0 - 6 - d.textlength(s, font=f_small), Y(t) - 7), s, fill=text_c, font=f_small)
    for t in xt:
        if lo_x <= t <= hi_x:
            s = f"{int(t)}"
            d.text((X(t) - d.textlength(s, font=f_small) / 2, y1 + 4), s, fill=text_c, font=f_small)
    d.rectangle([x0, y0, x1, y1], outline=(60, 60, 60))
    for _label, colour, values, dashed in series:
        pts = [(X(x0_value + k), Y(float(v))) for k, v in enumerate(values)]
        ok = [math.isfinite(float(v)) for v in values]
        for k in range(len(pts) - 1):
            if not (ok[k] and ok[k + 1]):
                continue
            if not dashed:
                d.line([pts[k], pts[k + 1]], fill=colour, width=2)
                continue
            (ax, ay), (bx, by) = pts[k], pts[k + 1]
            length = math.hypot(bx - ax, by - ay)
            for j in range(0, int(length), 10):  # 6 px dashes, 4 px gaps
                a, b = j / length, min(j + 6, length) / length
                d.line(
                    [
                        (ax + a * (bx - ax), ay + a * (by - ay)),
                        (ax + b * (bx - ax), ay + b * (by - ay)),
                    ],
                    fill=colour,
                    width=2,
                )
        for k, p in enumerate(pts):
            if ok[k]:
                d.ellipse([p[0] - 3, p[1] - 3, p[0] + 3, p[1] + 3], fill=colour)
    d.text((x0, 10), title, fill=text_c, font=f_label)
    d.text(
        ((x0 + x1 - d.textlength(xlabel, font=f_small)) / 2, H - 20),
        xlabel,
        fill=text_c,
        font=f_small,
    )
    if ylabel:
        tw = int(d.textlength(ylabel, font=f_small)) + 4
        lab = Image.new("RGB", (tw, 16), (255, 255, 255))
        ImageDraw.Draw(lab).text((2, 1), ylabel, fill=text_c, font=f_small)
        img.paste(lab.rotate(90, expand=True), (4, int((y0 + y1) / 2 - tw / 2)))
    lx, ly = x1 + 8, y0
    d.rectangle(
        [lx, ly, lx + lw, ly + 6 + 18 * len(series)], fill=(255, 255, 255), outline=(200, 200, 200)
    )
    for k, (label, colour, _, dashed) in enumerate(series):
        cy = ly + 12 + 18 * k
        if dashed:
            d.line([(lx + 6, cy), (lx + 12, cy)], fill=colour, width=2)
            d.line([(lx + 18, cy), (lx + 24, cy)], fill=colour, width=2)
        else:
            d.line([(lx + 6, cy), (lx + 24, cy)], fill=colour, width=2)
        d.text((lx + 30, cy - 7), label, fill=text_c, font=f_small)
    return np.asarray(img)
