"""Every registry method (Alchemy AO, VO, HBAO, GTAO) at matched sample budgets and matched error.

    PYTHONPATH=. python3 benchmarks/run.py [--sizes 1280x720,640x360] [--rays 64] [--repeat 3]
        [--scenes gear,SampleBuilding,SDMacrossCityDiorama] [--out benchmarks/RESULTS.md]

For each scene (the default gear stage and two sample scenes) and each size, in one run:

- every method on a ladder of sample budgets N = 4, 8, 16, 24 per pixel (each registry
  entry's ``at_budget``): Alchemy s = N (the shipped 3 LOD bands; fewer where r′ is small),
  VO N line samples, HBAO 4 directions × N/4 steps (8 × 3 for 24), GTAO slices × 2 sides ×
  steps (1 × 2, 2 × 2, 4 × 2, 4 × 3), each with the shared filter at R = 6 (13 px, shipped)
  and R = 2 (5 px); everything else at the scene defaults (r = 3 % of the diagonal,
  σ = 0.25·r);
- every point of a scene and size timed round-robin with app.analysis.bench.time_profiles (1
  warm-up round, then ``--repeat`` rounds of one frame of each point, so drift on a shared
  machine lands on all points alike; the median per pass, and the min-max over the rounds)
  and scored against the ray-traced truth of its own falloff
  (each registry entry's truth, app/algorithms.py) at ``--rays`` rays per pixel (cached on
  disk): RMSE as shipped and after one gain fitted on the same view (calibrated);
- **matched budget**: the AO pass and AO + filter times at equal N (R = 6), as ratios to
  Alchemy;
- **matched error**: E = the largest of the methods' best calibrated RMSE over N × R (the
  finest error all reach); the AO + filter time each method needs to reach E, interpolated
  linearly along its own Pareto front (time vs calibrated RMSE), as ratios; once against each
  method's own falloff and once against one common truth, binary AO within r;
- **the same millisecond**: at each method's cheapest setting (its fastest point), every
  method's calibrated RMSE at that AO + filter time, interpolated along its own front.

Writes the tables to ``--out`` (Markdown, with date, machine and renderer), a Pareto plot per
scene and size to ``--plots`` (default out/benchmarks/), and prints the tables. The whole run
takes about 5 to 8 minutes on 2 cores under llvmpipe (64 rays per pixel, 3 timed frames; the
references are cached, so a second run is a minute shorter); ``--sizes 640x360`` alone about
2 minutes. Fewer ``--rays`` or ``--repeat`` make it faster.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from app import DEFAULT_SCENE, SAMPLE_SCENE_DIR  # noqa: E402
from app.algorithms import ALGOS, PRIMARY, REGISTRY  # noqa: E402
from app.analysis import metrics, plot, reference, sweep  # noqa: E402
from app.analysis.bench import time_profiles  # noqa: E402
from app.gl.context import create_context, is_software, renderer_name  # noqa: E402
from app.params import Params, scene_defaults  # noqa: E402
from app.pipeline import Pipeline  # noqa: E402
from app.scene import load_scene  # noqa: E402

SCENES = {
    "gear": DEFAULT_SCENE,
    "SampleBuilding": SAMPLE_SCENE_DIR / "SampleBuilding" / "SampleBuilding.gltf",
    "SDMacrossCityDiorama": SAMPLE_SCENE_DIR / "SDMacrossCityDiorama" / "SDMacrossCityDiorama.glb",
}
BUDGETS = (4, 8, 16, 24)
FILTER_RADII = (6, 2)  # the shipped R = 6 (13 px), and R = 2 (5 px)


def ladder(algo: str, n: int) -> dict:
    """The settings that spend ``n`` samples per pixel (the registry entry's ``at_budget``)."""
    return REGISTRY[algo].at_budget(n)


def machine() -> str:
    model = "unknown CPU"
    try:
        for line in open("/proc/cpuinfo", encoding="utf-8"):
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{os.cpu_count()} cores (nproc), {model}, {platform.system()} {platform.release()}"


def time_at_error(points, e: float, key: str = "cal_rmse") -> float:
    """The time at error ``e`` interpolated along the points' own front (time, error)."""
    xy = [(p["time_ms"], p[key]) for p in points]
    front = [xy[i] for i in sweep.pareto_front(xy)]
    if not front or e < front[-1][1] - 1e-12:
        return math.nan
    if e >= front[0][1]:
        return front[0][0]
    for (t0, e0), (t1, e1) in zip(front, front[1:], strict=False):
        if e1 <= e <= e0:
            return t0 + (t1 - t0) * (e0 - e) / (e0 - e1) if e0 > e1 else t1
    return front[-1][0]


def error_at_time(points, t: float, key: str = "cal_rmse") -> float:
    """The error at time ``t`` interpolated along the points' own front (time, error): NaN
    when ``t`` is under the front's cheapest time (the method cannot run that fast), the front's
    best error beyond its dearest point."""
    xy = [(p["time_ms"], p[key]) for p in points]
    front = [xy[i] for i in sweep.pareto_front(xy)]
    if not front or t < front[0][0]:
        return math.nan
    for (t0, e0), (t1, e1) in zip(front, front[1:], strict=False):
        if t0 <= t <= t1:
            return e0 + (e1 - e0) * (t - t0) / (t1 - t0) if t1 > t0 else min(e0, e1)
    return front[-1][1]


def same_millisecond(rows, key: str) -> dict[str, dict]:
    """At each method's cheapest setting (its fastest point, ms): that time and every method's
    error at that time along its own front ("what does the same millisecond buy")."""
    out = {}
    for a in ALGOS:
        mine = [r for r in rows if r["algo"] == a]
        cheapest = min(mine, key=lambda r: r["time_ms"])
        t = cheapest["time_ms"]
        errs = {b: error_at_time([r for r in rows if r["algo"] == b], t, key) for b in ALGOS}
        out[a] = {"time_ms": t, "settings": cheapest["settings"], "errors": errs}
    return out


def pareto_png(rows, key: str, png: Path, title: str) -> Path:
    """time vs calibrated RMSE (``key``: against the own falloff or binary AO) of every row,
    with each method's front and the front of all (app.analysis.plot.plot_pareto)."""
    pts = []
    for r in rows:
        nan = math.nan
        m = metrics.Metrics(r["rmse"], nan, nan, r["signed"], nan, nan, r["ssim"], nan, 0)
        c = metrics.Metrics(r[key], nan, nan, 0.0, nan, nan, nan, nan, 0)
        pts.append(
            sweep.Point(
                r["algo"],
                {"N": r["n"], "R": r["R"]},
                r["time_ms"],
                r["time_min_ms"],
                r["time_max_ms"],
                r["gbuffer_ms"],
                {},
                m,
                c,
                r["gain"],
            )
        )
    sweep.mark_fronts(pts, "calibrated_rmse")
    return plot.plot_pareto(pts, png, metric="calibrated_rmse", title=title)


def run_case(ctx, scene, size, rays, repeat, plots: Path, log) -> dict:
    base = Params(scene_defaults(scene.diagonal))
    camera = scene.default_camera(size[0] / size[1])
    pipe = Pipeline(ctx, scene, size, base)
    try:
        t0 = time.perf_counter()
        view = sweep.make_view(pipe, "main", camera, ALGOS, rays, progress=False)
        log(
            f"  truth {rays} rays/px: {time.perf_counter() - t0:.1f} s "
            f"({'cache' if all(r.from_cache for r in view.refs.values()) else 'traced'})"
        )
        rows, profiles = [], []
        for n, radius in ((n, radius) for radius in FILTER_RADII for n in BUDGETS):
            for algo in ALGOS:
                settings = {**ladder(algo, n), "filter_radius": radius}
                params = base.replace(**settings)
                pipe.set_params(params)
                pipe.render(camera, algos=(algo,))
                est = pipe.read_ao("filtered", algo=algo)
                truth = view.truth[REGISTRY[algo].truth]
                shipped = metrics.evaluate(est, truth, view.mask, with_flip=False)
                gain = metrics.fit_gain(est, truth, view.mask)
                cal = metrics.evaluate(est, truth, view.mask, gain=gain, with_flip=False)
                # The same image against one common truth: binary AO within r.
                ao = view.refs[reference.traced_as("ao")].get("ao")[0]
                cal_ao = metrics.evaluate(
                    est, ao, view.mask, gain=metrics.fit_gain(est, ao, view.mask), with_flip=False
                )
                profiles.append((params, (algo,)))
                rows.append(
                    {
                        "algo": algo,
                        "n": n,
                        "R": radius,
                        "settings": settings,
                        "rmse": shipped.rmse,
                        "cal_rmse": cal.rmse,
                        "gain": gain,
                        "cal_rmse_ao": cal_ao.rmse,
                        "ssim": shipped.ssim,
                        "signed": shipped.signed,
                    }
                )
        # Every point timed round-robin (one frame of each per round), so the ratios compare
        # points measured in the same minutes; each point's spread is its min-max over rounds.
        t0 = time.perf_counter()
        timed = time_profiles(
            pipe, camera, [p for p, _ in profiles], [a for _, a in profiles], repeat, warmup=1
        )
        log(f"  timed {len(rows)} points x {repeat} rounds: {time.perf_counter() - t0:.0f} s")
        for r, (timing, _io) in zip(rows, timed, strict=True):
            algo = r["algo"]
            total, lo, hi, passes = sweep.algo_time(timing, algo)
            r.update(
                ao_ms=passes[f"{algo}.ao"],
                time_ms=total,
                time_min_ms=lo,
                time_max_ms=hi,
                gbuffer_ms=timing.passes["gbuffer"].median_ms,
            )
            log(
                f"  {algo:8s} N={r['n']:2d} R={r['R']} ao {r['ao_ms']:7.1f} ms  ao+filter "
                f"{total:7.1f} ms ({lo:.1f}-{hi:.1f})  RMSE {r['rmse']:.4f}  "
                f"cal {r['cal_rmse']:.4f}"
            )
        # Pareto plots of this case from the same points: against each method's own falloff,
        # and against binary AO, the truth common to all (read a vertical line there as what
        # the same millisecond buys every method); the rows themselves as JSON beside them.
        plots.mkdir(parents=True, exist_ok=True)
        tag = f"{scene.name}_{size[0]}x{size[1]}"
        what = f"{scene.name} · {size[0]}×{size[1]} · N = 4, 8, 16, 24 · filter R = 2, 6"
        png = pareto_png(rows, "cal_rmse", plots / f"pareto_{tag}.png", what)
        pareto_png(
            rows,
            "cal_rmse_ao",
            plots / f"pareto_ao_{tag}.png",
            what + " · vs binary AO (common truth)",
        )
        (plots / f"rows_{tag}.json").write_text(json.dumps(rows, indent=1), encoding="utf-8")
        return {"rows": rows, "renderer": renderer_name(ctx), "png": png}
    finally:
        pipe.release()


def tables(scene_name: str, size, case) -> list[str]:
    """The matched-budget and matched-error tables of one scene and size, for every method of
    the registry (ratios to the primary method, Alchemy)."""
    rows = case["rows"]
    by = {(r["algo"], r["n"]): r for r in rows if r["R"] == FILTER_RADII[0]}
    first, others = PRIMARY.name, [a for a in ALGOS if a != PRIMARY.name]
    short = {a: REGISTRY[a].short for a in ALGOS}
    me = short[first]
    out = [f"### {scene_name} at {size[0]}×{size[1]}", ""]
    out.append(
        f"Matched sample budget (N samples per pixel, filter R = {FILTER_RADII[0]}; ms are "
        f"medians; ratio = method / {me}):"
    )
    out.append("")
    cols = (
        ["N"]
        + [f"{short[a]} AO ms" for a in ALGOS]
        + [f"{short[a]}/{me} AO" for a in others]
        + [f"{me} AO+filter ms"]
        + [f"{short[a]}/{me} AO+filter" for a in others]
        + ["cal. RMSE " + " / ".join(short[a] for a in ALGOS)]
    )
    out.append("| " + " | ".join(cols) + " |")
    out.append("|" + "---|" * len(cols))
    for n in BUDGETS:
        r = {a: by[(a, n)] for a in ALGOS}
        cells = (
            [str(n)]
            + [f"{r[a]['ao_ms']:.1f}" for a in ALGOS]
            + [f"{r[a]['ao_ms'] / r[first]['ao_ms']:.2f}" for a in others]
            + [f"{r[first]['time_ms']:.1f}"]
            + [f"{r[a]['time_ms'] / r[first]['time_ms']:.2f}" for a in others]
            + [" / ".join(f"{r[a]['cal_rmse']:.4f}" for a in ALGOS)]
        )
        out.append("| " + " | ".join(cells) + " |")
    out += [
        "",
        f"Matched error: E = the largest of the {len(ALGOS)} methods' best calibrated RMSE "
        f"over N × R (the finest error all {len(ALGOS)} reach); the AO + filter time each "
        "needs to reach E, interpolated along its own front (time vs calibrated RMSE):",
        "",
    ]
    cols = (
        ["truth", "E", "best RMSE " + " / ".join(short[a] for a in ALGOS)]
        + [f"{short[a]} ms" for a in ALGOS]
        + [f"{short[a]}/{me}" for a in others]
    )
    out.append("| " + " | ".join(cols) + " |")
    out.append("|" + "---|" * len(cols))
    for key, label in (("cal_rmse", "own falloff"), ("cal_rmse_ao", "binary AO (common)")):
        best = {a: min(r[key] for r in rows if r["algo"] == a) for a in ALGOS}
        e = max(best.values())
        t = {a: time_at_error([r for r in rows if r["algo"] == a], e, key) for a in ALGOS}
        cells = (
            [label, f"{e:.4f}", " / ".join(f"{best[a]:.4f}" for a in ALGOS)]
            + [f"{t[a]:.1f}" for a in ALGOS]
            + [f"{t[a] / t[first]:.2f}" for a in others]
        )
        out.append("| " + " | ".join(cells) + " |")
    out += [
        "",
        "What the same millisecond buys: at each method's cheapest setting (its fastest point "
        "over N × R, AO + filter ms), every method's calibrated RMSE at that time, "
        "interpolated along its own front (— = it cannot run that fast):",
        "",
    ]
    cols = ["truth", "at the cheapest of", "ms"] + [f"{short[a]} RMSE" for a in ALGOS]
    cols += ["best at that time"]
    out.append("| " + " | ".join(cols) + " |")
    out.append("|" + "---|" * len(cols))
    for key, label in (("cal_rmse", "own falloff"), ("cal_rmse_ao", "binary AO (common)")):
        for a, at in same_millisecond(rows, key).items():
            errs = at["errors"]
            ranked = [b for b in ALGOS if not math.isnan(errs[b])]
            best = min(ranked, key=lambda b: errs[b]) if ranked else "—"
            cells = [label, short[a], f"{at['time_ms']:.1f}"]
            cells += ["—" if math.isnan(errs[b]) else f"{errs[b]:.4f}" for b in ALGOS]
            cells.append(short.get(best, best))
            out.append("| " + " | ".join(cells) + " |")
    shipped = " / ".join(f"{min(r['rmse'] for r in rows if r['algo'] == a):.4f}" for a in ALGOS)
    out += [
        "",
        f"Best RMSE as shipped ({' / '.join(short[a] for a in ALGOS)}): {shipped}; G-buffer "
        f"{rows[0]['gbuffer_ms']:.1f} ms (shared, not counted).",
        "",
    ]
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1280x720,640x360")
    ap.add_argument("--scenes", default=",".join(SCENES))
    ap.add_argument("--rays", type=int, default=64)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "RESULTS.md")
    ap.add_argument("--plots", type=Path, default=ROOT / "out" / "benchmarks")
    ap.add_argument("--title", default="", help="a heading for this machine's table")
    args = ap.parse_args(argv)
    sizes = [tuple(int(v) for v in s.lower().split("x")) for s in args.sizes.split(",")]
    names = [s.strip() for s in args.scenes.split(",") if s.strip()]
    for n in names:
        if n not in SCENES:
            ap.error(f"--scenes {n}: choose from {', '.join(SCENES)}")

    def log(text):
        print(text, file=sys.stderr, flush=True)

    t_start = time.perf_counter()
    load_start = os.getloadavg()
    ctx = create_context()
    try:
        renderer = renderer_name(ctx)
        method = "wall+finish" if is_software(ctx) else "gl_time_elapsed"
        body = []
        for name in names:
            scene = load_scene(SCENES[name])
            for size in sizes:
                log(f"{scene.name} {size[0]}x{size[1]}")
                case = run_case(ctx, scene, size, args.rays, args.repeat, args.plots, log)
                body += tables(scene.name, size, case)
    finally:
        ctx.release()
    minutes = (time.perf_counter() - t_start) / 60
    head = [
        f"## {args.title or 'Benchmark'}: {datetime.date.today().isoformat()}",
        "",
        f"- Machine: {machine()}",
        f"- Renderer: {renderer} (timing: {method}, every pass finished before and after; "
        f"all points of a scene and size round-robin: 1 warm-up round, then the median of "
        f"{args.repeat} rounds of one frame each)",
        f"- Truth: {args.rays} rays per pixel (each method against its own falloff); "
        "calibrated = one gain fitted on the same view",
        f"- Run: `PYTHONPATH=. python3 benchmarks/run.py --sizes {args.sizes} --rays "
        f"{args.rays} --repeat {args.repeat}` in {minutes:.1f} min, every ratio from this "
        f"one run; 1-minute load average {load_start[0]:.1f} at the start, "
        f"{os.getloadavg()[0]:.1f} at the end (other processes on the same cores slow some "
        "passes: read the ratios and the spread between neighbouring rows, not one number)",
        "",
    ]
    text = "\n".join(head + body)
    print(text)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    preamble = (
        "# Benchmarks: " + " vs ".join(REGISTRY[a].title for a in ALGOS) + "\n\n"
        "Written by `benchmarks/run.py` (its docstring says what is measured). Times are AO "
        "cost per frame on this machine; on llvmpipe (a CPU rasteriser) they rank the methods "
        "but are not GPU times.\n\n"
    )
    old = args.out.read_text(encoding="utf-8") if args.out.exists() else ""
    # Keep other machines' sections (e.g. a GPU's); replace this renderer's.
    sections = [s for s in old.split("\n## ")[1:] if renderer not in s]
    kept = "".join("\n## " + s.rstrip() + "\n" for s in sections)
    args.out.write_text(preamble + text + "\n" + kept, encoding="utf-8")
    log(f"wrote {args.out} ({minutes:.1f} min)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
