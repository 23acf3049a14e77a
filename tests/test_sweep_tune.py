"""sweep and tune: well-formed outputs on a tiny grid at 160×90, the Pareto front is
non-dominated (costs compared by their spreads), timing interleaved over rounds gives the
same front whichever order the grid lists its values in while a machine drifts, tune
honours its budget and its target on the gear stage and takes the more accurate of settings
of overlapping cost, the cached reference is reused by a second run, and with --truth screen
both score every view against the depth-buffer truth and say so."""

from __future__ import annotations

import csv
import itertools
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from app import DEFAULT_SCENE, presets
from app.analysis import metrics, plot, reference, screen_truth, sweep, tune
from app.analysis.metrics import rmse
from app.cli import main
from app.params import ParamError, Params, scene_defaults
from app.scene import load_scene

SIZE = (160, 90)


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("AOSTUDIO_CACHE", str(tmp_path / "cache"))


@pytest.fixture(scope="module")
def gear():
    return load_scene(DEFAULT_SCENE)


@pytest.fixture
def trace_calls(monkeypatch):
    """Counts Reference.step calls (each traces rays)."""
    calls = []
    step = reference.Reference.step

    def counting(self, rays, progress=None):
        calls.append(rays)
        return step(self, rays, progress)

    monkeypatch.setattr(reference.Reference, "step", counting)
    return calls


# -- the Pareto front ---------------------------------------------------------------------------
def dominated(a, b) -> bool:
    """b dominates a."""
    return b[0] <= a[0] and b[1] <= a[1] and (b[0] < a[0] or b[1] < a[1])


coord = st.one_of(st.integers(0, 6).map(float), st.floats(0, 10, allow_nan=False))


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(coord, st.one_of(coord, st.just(math.nan))), max_size=30))
def test_pareto_front_is_exactly_the_non_dominated_points(points):
    front = sweep.pareto_front(points)
    finite = [i for i, p in enumerate(points) if not any(math.isnan(x) for x in p)]
    want = {i for i in finite if not any(dominated(points[i], points[j]) for j in finite)}
    assert set(front) == want
    assert len(front) == len(set(front))
    times = [points[i][0] for i in front]
    errors = [points[i][1] for i in front]
    assert times == sorted(times) and errors == sorted(errors, reverse=True)


def interval_dominated(a, b) -> bool:
    """b = (lo, hi, error) dominates a: at least as accurate and clearly faster, or of
    overlapping cost and more accurate (app/analysis/sweep.py)."""
    if b[2] > a[2]:
        return False
    if b[1] < a[0]:
        return True
    return not a[1] < b[0] and b[2] < a[2]


spread_point = st.tuples(
    st.integers(0, 12).map(float),  # median
    st.integers(0, 3).map(float),  # below the median
    st.integers(0, 3).map(float),  # above it
    st.one_of(st.integers(0, 5).map(float), st.floats(0, 1, allow_nan=False)),  # error
)


@settings(max_examples=300, deadline=None)
@given(st.lists(spread_point, max_size=25))
def test_pareto_front_with_spreads_dominates_every_other_point_and_none_of_its_own(raw):
    xy = [(t, e) for t, _, _, e in raw]
    spreads = [(t - below, t + above) for t, below, above, _ in raw]
    box = [(lo, hi, e) for (lo, hi), (_, e) in zip(spreads, xy, strict=True)]
    front = sweep.pareto_front(xy, spreads)
    assert len(front) == len(set(front))
    off = set(range(len(raw))) - set(front)
    # Every point off the front is dominated by a point on it; no front point by another.
    assert all(any(interval_dominated(box[i], box[j]) for j in front) for i in off)
    assert not any(interval_dominated(box[i], box[j]) for i in front for j in front if i != j)
    # Along the front (by median cost) the error never rises, and two front points of
    # overlapping cost are equally accurate.
    assert [xy[i][0] for i in front] == sorted(xy[i][0] for i in front)
    errors = [xy[i][1] for i in front]
    assert errors == sorted(errors, reverse=True)
    for i, j in itertools.combinations(front, 2):
        if not (box[i][1] < box[j][0] or box[j][1] < box[i][0]):
            assert xy[i][1] == xy[j][1]
    # Zero-width spreads are the plain rule.
    assert sweep.pareto_front(xy, [(t, t) for t, _ in xy]) == sweep.pareto_front(xy)


def test_overlapping_costs_count_as_equal_and_the_more_accurate_wins():
    # (median, error) and IQRs: a and b overlap, b is more accurate; c is clearly slower
    # than a but not than b; d clearly faster than all, less accurate.
    xy = [(10.0, 0.05), (10.6, 0.04), (12.0, 0.03), (6.0, 0.09)]
    iqr = [(9.5, 10.5), (10.0, 11.5), (11.0, 13.0), (5.5, 6.5)]
    assert sweep.pareto_front(xy) == [3, 0, 1, 2]  # the medians alone: all four
    # With spreads: c beats b (overlap, more accurate), b beats a; a is clearly faster than
    # c, but the front is built from c down, and b, off it, does not remove a.
    assert sweep.pareto_front(xy, iqr) == [3, 0, 2]
    # Without c, b is on the front, and a (of overlapping cost, less accurate) is not.
    assert sweep.pareto_front(xy[:2] + xy[3:], iqr[:2] + iqr[3:]) == [2, 1]
    # Equal error within the spread: both stay (neither is clearly faster).
    assert sweep.pareto_front([(10.0, 0.05), (10.5, 0.05)], [(9, 11), (10, 12)]) == [0, 1]


def test_interleaved_timing_visits_every_setting_once_a_round():
    order = []
    frames = sweep.interleaved(3, lambda i: order.append(i) or [{"x.ao": float(i)}], 4)
    assert order == [0, 1, 2] * 4
    assert [len(f) for f in frames] == [4, 4, 4]
    frames = [{"a.ao": 1.0, "a.filter": 10.0, "gbuffer": 5.0}, {"a.ao": 3.0, "a.filter": 12.0}]
    frames += [{"a.ao": 2.0, "a.filter": 20.0, "b.ao": 99.0}]
    c = sweep.cost_of(frames, "a")
    assert c.median == 2.0 + 12.0 and c.min == 11.0 and c.max == 23.0
    assert c.q1 == pytest.approx(1.5 + 11.0) and c.q3 == pytest.approx(2.5 + 16.0)
    assert c.samples == (11.0, 15.0, 22.0) and c.gbuffer == 5.0
    assert c.min <= c.q1 <= c.median <= c.q3 <= c.max


def true_cost(p: Params) -> float:
    """A cost model: s costs 30 % per doubling, the filter radius next to nothing (and a
    wider one a little less: within any machine's noise, but not within a drift's)."""
    return 10.0 * 1.3 ** math.log2(p.s / 4) - 0.03 * p.filter_radius


def drifting_timer(frames: int):
    """``true_cost`` on a machine that slows down by 30 % over the run (call ``t`` of
    ``frames``), with a 1 % jitter."""
    calls = [0]

    def timer(algo, p: Params) -> float:
        t = calls[0]
        calls[0] += 1
        return true_cost(p) * (1.0 + 0.3 * t / frames) * (1.0 + 0.01 * math.sin(12.9898 * t))

    return timer


def test_the_same_sweep_in_both_grid_orders_gives_the_same_front_on_a_drifting_machine(gear):
    from app.gl.context import create_context

    base = Params(scene_defaults(gear.diagonal))
    orders = (
        {"s": [4, 8, 16], "filter_radius": [2, 6]},
        {"s": [16, 8, 4], "filter_radius": [6, 2]},
    )
    ctx = create_context()

    def fronts(rounds, repeat):
        """(front by spreads, front by medians alone) of a sweep, for each grid order."""
        out = []
        for grid in orders:
            res = sweep.run_sweep(
                ctx,
                gear,
                gear.cameras[0],
                SIZE,
                base,
                ("alchemy",),
                grid,
                rays=8,
                calibrate=False,
                rounds=rounds,
                repeat=repeat,
                timer=drifting_timer(6 * rounds * repeat),
                progress=False,
                say=lambda *_: None,
            )
            assert res.meta["rounds"] == rounds and res.meta["timing"] == "model (timer=)"
            assert all(len(p.time_samples_ms) == rounds * repeat for p in res.points)
            label = [p.label() for p in res.points]
            plain = sweep.pareto_front([(p.time_ms, p.shipped.rmse) for p in res.points])
            out.append((sorted(label[i] for i in res.front), sorted(label[i] for i in plain)))
        return out

    try:
        (fwd, fwd_plain), (rev, rev_plain) = fronts(rounds=5, repeat=1)
        # The old measurement: every frame of a point before the next point (3 frames).
        (seq, seq_plain), (seq_rev, seq_rev_plain) = fronts(rounds=1, repeat=3)
    finally:
        ctx.release()
    # Interleaved, with costs compared by their spreads: the same front in both orders, the
    # most accurate filter radius at each s (the radii differ by less than the spread).
    assert fwd == rev
    assert fwd == sorted(f"s={s}, filter_radius=2" for s in (4, 8, 16))
    # The old sequential timing follows the grid's order, whichever rule reads it ...
    assert seq_plain != seq_rev_plain and seq != seq_rev
    # ... and interleaving alone, read by the medians, still does (the drift within a round).
    assert fwd_plain != rev_plain


class PlotPoint:
    def __init__(self, algo, e, **times):
        self.algo, self.e, self.front, self.algo_front = algo, e, True, True
        self.__dict__.update(times)

    def error(self, metric="rmse"):
        return self.e

    def short_label(self):
        return ""


def test_the_pareto_plot_draws_each_cost_spread_as_horizontal_error_bars(tmp_path):
    spread = dict(time_ms=10.0, time_min_ms=6.0, time_q1_ms=8.0, time_q3_ms=12.0, time_max_ms=16.0)
    points = [
        PlotPoint("alchemy", 0.05, **spread),
        PlotPoint("vo", 0.08, time_ms=2.0, time_min_ms=2.0, time_max_ms=2.0),  # no spread
    ]
    plot.plot_pareto(points, tmp_path / "p.png")
    img = np.asarray(Image.open(tmp_path / "p.png").convert("RGB")).astype(int)

    def rows(algo):
        """Pixels of the algorithm's colour per row, around its dot's row (-3 … +3)."""
        n = (np.abs(img - np.array(plot.COLOURS[algo])).sum(-1) == 0)[:, :800].sum(1)
        y = int(n.argmax())
        return [int(n[y + d]) for d in range(-3, 4)]

    a = rows("alchemy")
    # The thin whisker spans min–max (10 ms), the thick bar q1–q3 (4 ms) two rows either
    # side, and beyond that only the end ticks and the dot remain.
    assert a[3] > 250
    assert 0.3 * a[3] < a[1] < 0.6 * a[3] and a[5] == pytest.approx(a[1], abs=2)
    assert a[0] < 20 and a[6] < 20
    assert max(rows("vo")) < 20, "a point without a spread has no bar"


def test_grid_names_apply_to_their_algorithm():
    grid = sweep.parse_grid(["s=4,8", "vo_samples=6,12", "filter_radius=2,4", "ao_scale=1,0.5"])
    assert grid == {
        "s": [4, 8],
        "vo_samples": [6, 12],
        "filter_radius": [2, 4],
        "ao_scale": [1.0, 0.5],
    }
    alch = sweep.combinations(grid, "alchemy")
    assert len(alch) == 8 and all(set(c) == {"s", "filter_radius", "ao_scale"} for c in alch)
    assert all(
        set(c) == {"vo_samples", "filter_radius", "ao_scale"}
        for c in sweep.combinations(grid, "vo")
    )
    assert len(sweep.combinations(grid, "hbao")) == 4
    assert sweep.combinations({}, "hbao") == [{}]
    assert sweep.parse_grid(["samples_per_band=2,3"]) == {"samples_per_band": [2, 3]}
    with pytest.raises(ParamError, match="unknown parameter 'spp'"):
        sweep.parse_grid(["spp=1,2"])
    with pytest.raises(ParamError, match=r"--grid s = 200"):
        sweep.parse_grid(["s=4,200"])
    with pytest.raises(ParamError, match="expected NAME=v1,v2"):
        sweep.parse_grid(["s"])


# -- sweep ------------------------------------------------------------------------------------
SWEEP_ARGS = [
    "sweep",
    "--size",
    "160x90",
    "--algo",
    "alchemy,hbao",
    "--grid",
    "s=4,8",
    "--grid",
    "hbao_directions=4,8",
    "--grid",
    "ao_scale=1,0.5",
    "--rays",
    "8",
    "--calibration-rays",
    "8",
    "--repeat",
    "1",
    "--rounds",
    "2",
]


def test_sweep_writes_points_plot_and_front_and_reuses_the_reference(
    tmp_path, capsys, trace_calls, gear
):
    out = tmp_path / "sweep"
    assert main([*SWEEP_ARGS, "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert trace_calls, "the first sweep traces its reference"
    rows = list(csv.DictReader(open(out / "points.csv", encoding="utf-8")))
    assert len(rows) == 8 and {r["algo"] for r in rows} == {"alchemy", "hbao"}
    assert {
        "s",
        "hbao_directions",
        "ao_scale",
        "time_ms",
        "rmse",
        "ssim",
        "signed",
        "calibrated_rmse",
        "front",
        "upsample_ms",
        "time_min_ms",
        "time_max_ms",
        "time_q1_ms",
        "time_q3_ms",
        "time_iqr_ms",
        "time_frames",
    } <= set(rows[0])
    # The older columns keep their places; the spread's new ones come after them, then the
    # truth's (world by default: no thickness).
    assert list(rows[0])[-6:] == [
        "time_q1_ms",
        "time_q3_ms",
        "time_iqr_ms",
        "time_frames",
        "truth",
        "thickness",
    ]
    assert {(r["truth"], r["thickness"]) for r in rows} == {("world", "")}
    doc = json.loads((out / "points.json").read_text())
    assert doc["truth_source"] == "world" and doc["thickness"] is None
    assert doc["truth"]["alchemy"] == "alchemy"
    assert doc["size"] == [160, 90] and doc["renderer"] and doc["repeat"] == 1
    assert doc["rounds"] == 2 and "interleaved" in doc["timing_order"]
    assert not any(r["from_cache"] for v in doc["reference"].values() for r in v.values())
    pts = doc["points"]
    assert len(pts) == 8
    for p, r in zip(pts, rows, strict=True):
        s, c = p["shipped"], p["calibrated"]
        assert p["time_ms"] > 0 and 0 < s["rmse"] < 1 and -1 < s["ssim"] <= 1
        assert abs(s["signed"]) <= s["rmse"] + 1e-12 and 0 < c["rmse"] < 1
        assert float(r["rmse"]) == pytest.approx(s["rmse"], abs=1e-5)
        assert (p["settings"]["ao_scale"] == 0.5) == ("upsample" in str(p["passes_ms"]))
        lo, q1, t, q3, hi = (p[f"time_{k}ms"] for k in ("min_", "q1_", "", "q3_", "max_"))
        assert 0 < lo <= q1 <= t <= q3 <= hi and p["time_iqr_ms"] == pytest.approx(q3 - q1)
        assert len(p["time_samples_ms"]) == 2 and int(r["time_frames"]) == 2
        assert float(r["time_q1_ms"]) == pytest.approx(q1, rel=1e-3)
    # The front is what pareto_front says of the points, costs compared by their IQRs, and
    # each is on it in the CSV; read back from the JSON, the same front.
    xy = [(p["time_ms"], p["shipped"]["rmse"]) for p in pts]
    iqr = [(p["time_q1_ms"], p["time_q3_ms"]) for p in pts]
    assert sorted(doc["front"]) == sorted(sweep.pareto_front(xy, iqr))
    back = sweep.points_from_json(doc)
    assert sorted(sweep.mark_fronts(back)) == sorted(doc["front"])
    assert [int(r["front"]) for r in rows] == [int(i in doc["front"]) for i in range(8)]
    assert "Pareto front" in printed and printed.count("\n") >= 3 + len(doc["front"])
    img = np.asarray(Image.open(out / "pareto.png").convert("RGB"))
    assert img.shape == (600, 960, 3)
    for algo in ("alchemy", "hbao"):
        colour = np.array(plot.COLOURS[algo])
        assert (np.abs(img.astype(int) - colour).sum(-1) == 0).sum() > 50, algo
    assert (np.abs(img.astype(int) - np.array(plot.COLOURS["vo"])).sum(-1) == 0).sum() < 50

    # One point checked independently: render its setting and score it against the cache.
    first = pts[0]
    base = Params(scene_defaults(gear.diagonal)).replace(**first["settings"])
    from app.gl.context import create_context
    from app.pipeline import Pipeline

    ctx = create_context()
    try:
        pipe = Pipeline(ctx, gear, SIZE, base)
        pipe.render(gear.cameras[0], algos=(first["algo"],))
        ref = reference.reference_for(pipe, r=base.r, falloff="alchemy", rays=8, progress=False)
        assert ref.from_cache
        got = rmse(pipe.read_ao("filtered", algo=first["algo"]), ref.A, ref.mask)
        pipe.release()
    finally:
        ctx.release()
    assert got == pytest.approx(first["shipped"]["rmse"], abs=1e-6)

    # The second run reuses every reference: nothing is traced.
    trace_calls.clear()
    assert main([*SWEEP_ARGS, "--out", str(tmp_path / "again")]) == 0
    assert trace_calls == []
    again = json.loads((tmp_path / "again" / "points.json").read_text())
    assert all(r["from_cache"] for v in again["reference"].values() for r in v.values())
    assert [p["shipped"]["rmse"] for p in again["points"]] == [p["shipped"]["rmse"] for p in pts]


def test_sweep_refuses_a_grid_for_an_algorithm_not_swept(tmp_path, capsys):
    code = main(
        [
            "sweep",
            "--size",
            "160x90",
            "--algo",
            "alchemy",
            "--grid",
            "vo_samples=4",
            "--out",
            str(tmp_path),
        ]
    )
    assert code == 2
    assert "applies to vo only" in capsys.readouterr().err


# -- tune -------------------------------------------------------------------------------------
SPACE = {"s": (3, 6, 12), "filter_radius": (0, 2), "max_bands": (1,), "ao_scale": (1.0,)}


def model_cost(p: Params) -> float:
    """A deterministic cost model (tests never assert on measured time)."""
    return 0.5 * p.s + 1.0 * p.filter_radius


def brute_force(ctx, programs, gear, base):
    cams = tune.tune_cameras(gear, gear.cameras[0], 2)
    ev = tune.Evaluator(
        ctx, gear, SIZE, base, "alchemy", cams, rays=8, programs=programs, timer=model_cost
    )
    try:
        names = list(SPACE)
        return [ev(dict(zip(names, c, strict=True))) for c in itertools.product(*SPACE.values())]
    finally:
        ev.release()


def run_tune(ctx, programs, gear, base, **kw):
    return tune.tune(
        ctx,
        gear,
        gear.cameras[0],
        SIZE,
        base,
        views=2,
        space=SPACE,
        rays=8,
        repeat=1,
        programs=programs,
        say=lambda *_: None,
        **kw,
    )


def test_tune_honours_its_budget_and_its_target_on_the_gear_stage(ctx, programs, gear):
    base = Params(scene_defaults(gear.diagonal))
    every = brute_force(ctx, programs, gear, base)
    assert len({round(e.error, 6) for e in every}) == 6, "the settings must differ in error"

    budget = 4.5  # the model admits s=3 R=0, s=6 R=0, s=3 R=2
    res = run_tune(ctx, programs, gear, base, budget_ms=budget, timer=model_cost)
    feasible = [e for e in every if model_cost(e.params) <= budget]
    best = min(feasible, key=lambda e: e.error)
    assert res.shipped.met and res.shipped.time_ms <= budget
    assert res.shipped.evaluation.settings == best.settings
    assert res.shipped.error == pytest.approx(best.error, abs=1e-7)
    assert res.fitted.met and res.fitted.time_ms <= budget
    # The fit lowers the error it is verified at (rendered with the fitted σ, k).
    assert res.fitted.error < res.shipped.error
    assert res.fitted.tone is not None and set(res.fitted.tone.values) == {"sigma", "k"}

    # A target between the best and the worst shipped error: the cheapest setting meeting it.
    errors = sorted(e.error for e in every)
    target = (errors[2] + errors[3]) / 2
    res = run_tune(ctx, programs, gear, base, target_error=target, timer=model_cost)
    meeting = [e for e in every if e.error <= target]
    cheapest = min(meeting, key=lambda e: (model_cost(e.params), e.error))
    assert res.shipped.met and res.shipped.error <= target
    assert res.shipped.evaluation.settings == cheapest.settings
    assert res.fitted.met and res.fitted.error <= target
    assert res.fitted.time_ms <= res.shipped.time_ms

    # The fitted answer, rendered on its own, meets the target over the same views.
    check = tune.Evaluator(
        ctx,
        gear,
        SIZE,
        res.fitted.params,
        "alchemy",
        tune.tune_cameras(gear, gear.cameras[0], 2),
        rays=8,
        programs=programs,
        timer=model_cost,
    )
    try:
        err, _, _ = check.scores(res.fitted.params)
    finally:
        check.release()
    assert err == pytest.approx(res.fitted.error, abs=1e-6) and err <= target

    # An impossible budget is reported as not met, with the cheapest setting.
    res = run_tune(ctx, programs, gear, base, budget_ms=0.1, timer=model_cost)
    assert not res.shipped.met and res.shipped.evaluation.settings["s"] == 3


def test_tune_calls_a_setting_cheaper_only_where_the_spreads_do_not_overlap():
    base = Params(scene_defaults(1.0))

    def ev(name, median, q1, q3, error):
        return tune.Evaluation(
            {"name": name}, base, median, error, error, time_q1_ms=q1, time_q3_ms=q3
        )

    a = ev("a", 10.0, 9.0, 11.0, 0.06)
    b = ev("b", 10.5, 10.0, 11.5, 0.05)  # overlaps a, more accurate
    c = ev("c", 25.0, 24.0, 26.0, 0.01)
    d = ev("d", 19.8, 18.0, 22.0, 0.045)
    evs = [a, b, c, d]
    name = {id(e): e.settings["name"] for e in evs}
    # A target every setting meets: the cheapest is b, not a (a is no faster within the
    # spread and less accurate); on the medians alone it would be a.
    assert tune.choose(evs, "target", 0.065, False) is b
    assert min(evs, key=tune.objective("target", 0.065, False)) is a
    assert [name[id(e)] for e in tune.ranked(evs, "target", 0.065, False)] == list("badc")
    # A budget none fits: the cheapest again, b. A budget: the most accurate within it, by
    # the median (d at 19.8 ms of 20).
    assert tune.choose(evs, "budget", 5.0, False) is b
    assert tune.choose(evs, "budget", 20.0, False) is d
    # Missing a target: the most accurate.
    assert tune.choose(evs, "target", 0.001, False) is c
    # Without spreads, equal costs: the more accurate; the one clearly cheaper otherwise.
    flat = [
        tune.Evaluation({"n": i}, base, t, e, e) for i, (t, e) in enumerate([(5, 0.2), (5, 0.1)])
    ]
    assert tune.choose(flat, "target", 1.0, False) is flat[1]
    flat[1].time_ms = 5.01
    assert tune.choose(flat, "target", 1.0, False) is flat[0]
    # The report carries the spread.
    d_json = b.as_dict()
    assert d_json["time_q1_ms"] == 10.0 and d_json["time_iqr_ms"] == pytest.approx(1.5)


def test_tune_command_writes_presets_from_a_platform_start(tmp_path, capsys):
    out = tmp_path / "t.json"
    code = main(
        [
            "tune",
            "--size",
            "160x90",
            "--platform",
            "geforce460se-d3d9",
            "--budget-ms",
            "1000",
            "--views",
            "2",
            "--rays",
            "8",
            "--repeat",
            "1",
            "--rounds",
            "2",
            "--space",
            "s=4,8",
            "--space",
            "filter_radius=2,5",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    printed = capsys.readouterr().out
    assert "as shipped" in printed and "fitted sigma=" in printed
    fitted = presets.load(out)
    shipped = presets.load(tmp_path / "t.shipped-tone.json")
    platform = presets.load(presets.PRESET_DIR / "geforce460se-d3d9.json")
    for p in (fitted, shipped):
        assert p.scope == "engine"
        assert p.values["lod"] is False  # the platform's D3D9 constraint stays
        assert p.values["max_bands"] == platform.values["max_bands"]
        assert p.values["s"] in (4, 8) and p.values["filter_radius"] in (2, 5)
        note = p.extensions["org.alchemy-ao-studio.tune"]
        assert note["met"] and note["time_ms"] <= 1000 and 0 < note["rmse"] < 1
    report = json.loads((tmp_path / "t.report.json").read_text())
    assert report["start"] == {"s": 4, "filter_radius": 5}
    assert len(report["evaluations"]) == 4
    # Every setting and both answers report the cost's spread over the interleaved frames.
    assert report["rounds"] == 2 and report["repeat"] == 1 and "overlap" in report["cost_rule"]
    for e in [*report["evaluations"], report["fitted"], report["shipped"]]:
        lo, q1, t, q3, hi = (e[f"time_{k}ms"] for k in ("min_", "q1_", "", "q3_", "max_"))
        assert 0 < lo <= q1 <= t <= q3 <= hi and e["time_iqr_ms"] == pytest.approx(q3 - q1)
        assert len(e["time_samples_ms"]) == 2
    assert report["fitted"]["error"] <= report["shipped"]["error"]


# -- --truth world|screen ---------------------------------------------------------------------
@pytest.fixture
def known_truth(monkeypatch):
    """A known depth-buffer truth stood in for screen_truth_for: A a ramp from 0.3 (left) to 1
    (right) over the G-buffer's scene pixels, every falloff alike; the world reference may not
    be asked for. Returns the calls' (falloff, rays, thickness)."""
    calls = []

    def fake(pipe, r=None, falloff="ao", rays=256, *, thickness=None, **kw):
        mask, A = ramp_truth(pipe)
        calls.append((falloff, rays, thickness))
        se = np.zeros_like(A)
        return screen_truth.ScreenTruthResult(
            A,
            se,
            mask,
            falloff,
            pipe.params["r"],
            0.0,
            rays,
            0.0,
            False,
            None,
            {f: (A, se) for f in reference.FALLOFFS},
            thickness=thickness,
        )

    def no_world(*a, **kw):
        raise AssertionError("--truth screen asked for the world reference")

    monkeypatch.setattr(screen_truth, "screen_truth_for", fake)
    monkeypatch.setattr(reference, "reference_for", no_world)
    return calls


def ramp_truth(pipe):
    position, _ = pipe.read_gbuffer(crop=True)
    mask = position[..., 3] != 0
    h, w = mask.shape
    return mask, np.tile(np.linspace(0.3, 1.0, w, dtype=np.float32), (h, 1))


def render_filtered(scene, params, cameras):
    """(filtered AO, the ramp truth's mask and A) of Alchemy at ``params`` for each camera,
    in a context of its own (the CLI has made and released one on this thread)."""
    from app.gl.context import create_context
    from app.pipeline import Pipeline

    ctx = create_context()
    try:
        pipe = Pipeline(ctx, scene, SIZE, params)
        out = []
        for cam in cameras:
            pipe.render(cam, algos=("alchemy",))
            out.append((pipe.read_ao("filtered", algo="alchemy"), *ramp_truth(pipe)))
        pipe.release()
    finally:
        ctx.release()
    return out


def test_sweep_truth_screen_scores_every_view_against_the_depth_buffer_truth(
    tmp_path, known_truth, gear
):
    out = tmp_path / "screen"
    args = ["sweep", "--size", "160x90", "--algo", "alchemy", "--grid", "s=4,8"]
    args += ["--rays", "8", "--calibration-rays", "4", "--rounds", "1", "--truth", "screen"]
    assert main([*args, "--thickness", "0.3", "--out", str(out)]) == 0
    # The main view and the calibration view, each against the depth-buffer truth of T.
    assert known_truth == [("alchemy", 8, 0.3), ("alchemy", 4, 0.3)]
    doc = json.loads((out / "points.json").read_text())
    assert doc["truth_source"] == "screen" and doc["thickness"] == 0.3
    assert all(r["thickness"] == 0.3 for v in doc["reference"].values() for r in v.values())
    rows = list(csv.DictReader(open(out / "points.csv", encoding="utf-8")))
    assert list(rows[0])[-2:] == ["truth", "thickness"]
    assert {(r["truth"], r["thickness"]) for r in rows} == {("screen", "0.3")}
    # Each point's errors, shipped and calibrated, are those against the known truth.
    cams = [gear.cameras[0], sweep.orbit(gear.cameras[0], sweep.CALIBRATION_ORBIT_DEG)]
    for p in doc["points"]:
        params = Params(scene_defaults(gear.diagonal)).replace(**p["settings"])
        (est, mask, A), (cal, cal_mask, cal_A) = render_filtered(gear, params, cams)
        assert p["shipped"]["rmse"] == pytest.approx(rmse(est, A, mask), abs=1e-6)
        gain = metrics.fit_gain(cal, cal_A, cal_mask)
        want = metrics.evaluate(est, A, mask, gain=gain, with_flip=False).rmse
        assert p["gain"] == pytest.approx(gain, rel=1e-6)
        assert p["calibrated"]["rmse"] == pytest.approx(want, abs=1e-6)


def test_sweep_truth_screen_marches_the_depth_buffer_and_reuses_its_cache(
    tmp_path, trace_calls, gear
):
    args = ["sweep", "--size", "160x90", "--algo", "alchemy", "--grid", "s=4,8"]
    args += ["--rays", "4", "--no-calibration", "--rounds", "1"]
    assert main([*args, "--truth", "screen", "--out", str(tmp_path / "screen")]) == 0
    assert trace_calls, "the depth-buffer truth is marched"
    doc = json.loads((tmp_path / "screen" / "points.json").read_text())
    r = scene_defaults(gear.diagonal)["r"]
    assert doc["truth_source"] == "screen" and doc["thickness"] == pytest.approx(r)  # T = r
    (ref,) = doc["reference"]["main"].values()
    assert "screen_truth" in ref["path"] and not ref["from_cache"]
    # The first point, rendered on its own and scored against the cached depth-buffer truth.
    first = doc["points"][0]
    from app.gl.context import create_context
    from app.pipeline import Pipeline

    ctx = create_context()
    try:
        base = Params(scene_defaults(gear.diagonal)).replace(**first["settings"])
        pipe = Pipeline(ctx, gear, SIZE, base)
        pipe.render(gear.cameras[0], algos=("alchemy",))
        trace_calls.clear()
        truth = screen_truth.screen_truth_for(pipe, falloff="alchemy", rays=4, progress=False)
        assert truth.from_cache and trace_calls == []
        got = rmse(pipe.read_ao("filtered", algo="alchemy"), truth.A, truth.mask)
        pipe.release()
    finally:
        ctx.release()
    assert got == pytest.approx(first["shipped"]["rmse"], abs=1e-6)
    # The world run of the same grid is scored against another truth; a second screen run
    # marches nothing.
    assert main([*args, "--out", str(tmp_path / "world")]) == 0
    world = json.loads((tmp_path / "world" / "points.json").read_text())
    assert world["truth_source"] == "world"
    assert world["points"][0]["shipped"]["rmse"] != pytest.approx(first["shipped"]["rmse"])
    trace_calls.clear()
    assert main([*args, "--truth", "screen", "--out", str(tmp_path / "again")]) == 0
    assert trace_calls == []
    again = json.loads((tmp_path / "again" / "points.json").read_text())
    assert [p["shipped"]["rmse"] for p in again["points"]] == [
        p["shipped"]["rmse"] for p in doc["points"]
    ]


def test_tune_truth_screen_scores_its_views_against_the_depth_buffer_truth(
    tmp_path, capsys, known_truth, gear
):
    out = tmp_path / "t.json"
    code = main(
        [
            "tune",
            "--size",
            "160x90",
            "--budget-ms",
            "1000",
            "--views",
            "2",
            "--rays",
            "8",
            "--rounds",
            "1",
            "--space",
            "s=4,8",
            "--space",
            "filter_radius=2",
            "--no-k",
            "--truth",
            "screen",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    assert "depth-buffer truth" in capsys.readouterr().out
    r = scene_defaults(gear.diagonal)["r"]
    assert known_truth == [("alchemy", 8, pytest.approx(r))] * 2  # each view, T = r
    report = json.loads((tmp_path / "t.report.json").read_text())
    assert report["truth"] == "screen" and report["thickness"] == pytest.approx(r)
    assert "depth-buffer truth" in report["error"]
    for p in (presets.load(out), presets.load(tmp_path / "t.shipped-tone.json")):
        note = p.extensions["org.alchemy-ao-studio.tune"]
        assert note["truth"] == "screen" and note["thickness"] == pytest.approx(r)
        assert "depth-buffer truth" in p.source
    # Every setting's pooled error is the one against the known truth of its two views.
    cams = tune.tune_cameras(gear, gear.cameras[0], 2)
    for e in report["evaluations"]:
        params = Params(scene_defaults(gear.diagonal)).replace(**e["settings"])
        views = render_filtered(gear, params, cams)
        d = np.concatenate([est[m].astype(np.float64) - A[m] for est, m, A in views])
        assert e["error"] == pytest.approx(math.sqrt(float(d @ d) / d.size), abs=1e-6)


@pytest.mark.parametrize("command", ["sweep", "tune"])
@pytest.mark.parametrize(
    "flags, message",
    [
        (["--truth", "sky"], "aostudio: error: --truth sky: must be world or screen"),
        (["--truth", "screen", "--thickness", "-1"], "--thickness -1.0: must be a length > 0"),
        (["--thickness", "0.2"], "--thickness 0.2: only the depth-buffer truth has a thickness"),
    ],
)
def test_a_bad_truth_exits_2_with_one_line(tmp_path, capsys, command, flags, message):
    args = ["sweep", "--grid", "s=4"] if command == "sweep" else ["tune", "--budget-ms", "5"]
    out = tmp_path / ("sweep" if command == "sweep" else "t.json")
    assert main([*args, *flags, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
    assert not out.exists()
    with pytest.raises(ValueError, match="truth 'sky': must be one of world, screen"):
        sweep.check_truth("sky")
