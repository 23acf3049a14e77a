"""How `aostudio regress check` scales with Dask workers: the same manifest rendered with 1
worker (in process) and with a local cluster of 2 workers, alternating, in one run.

    PYTHONPATH=. python3 benchmarks/regress_scaling.py [--manifest docs/regress-example.toml]
        [--workers 1,2] [--rounds 2] [--out benchmarks/regress_scaling.md]
        [--plot benchmarks/regress_scaling.png]

Each round renders every unit of the manifest once per worker count, without the render cache
(as `--no-cache`), after a warm-up that opens every worker's EGL context and loads nothing
else; the time is wall time around the rendering and its return to the client (what a check
spends beyond that, judging and writing the report, is the same for every worker count and
small). The cluster is started before its rounds and not timed. Each worker count gets
LP_NUM_THREADS = cores / workers (app/batch/executor.py), as regress gives it; the
in-process run gets every core, and (``--single-thread``, the default) is measured once more
with LP_NUM_THREADS=1 in a child process, since at thumbnail sizes llvmpipe's threads may not
pay: the note gives the speed-up against the faster 1-worker row too. Each worker's llvmpipe
threads are counted (/proc), not assumed. The load
average before and after each measurement is recorded: on a machine shared with other work
the numbers are noisy, and the note says so.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from app import ROOT
from app.analysis.plot import nice_ticks
from app.batch.executor import cores, open_executor
from app.batch.manifest import load
from app.batch.regress import render_all, tasks_for
from app.batch.render import llvmpipe_threads, read_shaders, renderer
from app.fileio import atomic_write_text
from app.presets import generator
from app.views import _font, write_png


def cpu_name() -> str:
    try:
        for line in open("/proc/cpuinfo", encoding="ascii", errors="replace"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "?"


def measure(manifest, workers: int, rounds: int):
    """(render times, load averages, executor, startup seconds: the cluster and its warm-up,
    the llvmpipe threads each worker runs)."""
    shaders = read_shaders()
    t0 = time.perf_counter()
    ex = open_executor(workers)
    try:
        name = sorted(set(ex.run_everywhere(renderer)))[0]
        startup = time.perf_counter() - t0
        # Counted, not assumed: each worker's rasterizer threads (its LP_NUM_THREADS share).
        threads = sorted(ex.run_everywhere(llvmpipe_threads))
        tasks = tasks_for(manifest, shaders, name, generator())
        times, loads = [], []
        for _ in range(rounds):
            before = os.getloadavg()
            t0 = time.perf_counter()
            results = render_all(tasks, ex, use_cache=False, progress=False, say=lambda _m: None)
            times.append(time.perf_counter() - t0)
            loads.append((before, os.getloadavg()))
            bad = [r for r in results.values() if r.error]
            if bad:
                raise SystemExit(
                    f"{len(bad)} renders failed, e.g. {bad[0].unit_id}: {bad[0].error}"
                )
        return times, loads, ex.description, startup, threads
    finally:
        ex.close()


def plot(rows, title: str, note: str, path: Path) -> None:
    """Renders per second against workers, one dot per round and the median as a bar."""
    w, h, left, bottom, top = max(640, 100 + 200 * len(rows)), 400, 70, 60, 50
    img = Image.new("RGB", (w, h), (24, 24, 28))
    d = ImageDraw.Draw(img)
    font, small = _font(15), _font(12)
    ticks = nice_ticks(0.0, max(max(r["rates"]) for r in rows) * 1.1)
    best = ticks[-1]
    plot_w, plot_h = w - left - 30, h - top - bottom
    d.text((left, 12), title, fill=(240, 240, 240), font=font)
    for v in ticks:
        y = top + plot_h - plot_h * v / best
        d.line([left, y, left + plot_w, y], fill=(50, 50, 58))
        d.text((8, y - 8), f"{v:g}", fill=(170, 170, 180), font=small)
    d.text((8, top - 22), "renders/s", fill=(170, 170, 180), font=small)
    slot = plot_w / len(rows)
    for i, r in enumerate(rows):
        cx = left + slot * (i + 0.5)
        med = statistics.median(r["rates"])
        y = top + plot_h - plot_h * med / best
        d.rectangle([cx - 40, y, cx + 40, top + plot_h], fill=(31, 119, 180))
        for v in r["rates"]:
            yy = top + plot_h - plot_h * v / best
            d.ellipse([cx - 4 + 50, yy - 4, cx + 4 + 50, yy + 4], fill=(240, 240, 240))
        d.text((cx - 40, y - 20), f"{med:.2f}/s ×{med / statistics.median(rows[0]['rates']):.2f}",
               fill=(240, 240, 240), font=small)  # fmt: skip
        t = "/".join(str(x) for x in sorted(set(r["threads"])))
        if r["workers"] == 1:
            label = f"1 (in process, {t} threads)"
        else:
            label = f"{r['workers']} workers × {t} thread(s)"
        d.text((cx - 60, top + plot_h + 8), label, fill=(240, 240, 240), font=small)
    d.text((left, h - 26), note, fill=(170, 170, 180), font=small)
    write_png(np.asarray(img), path)


def row_for(manifest, n: int, rounds: int) -> dict:
    print(f"{n} worker(s): {len(manifest.units)} renders × {rounds} rounds…", flush=True)
    times, loads, where, startup, threads = measure(manifest, n, rounds)
    print(f"  {where}: " + ", ".join(f"{t:.1f} s" for t in times), flush=True)
    rates = [len(manifest.units) / t for t in times]
    return {"workers": n, "times": times, "rates": rates, "loads": loads, "where": where} | {
        "startup": startup,
        "threads": threads,
    }


def single_thread_row(args) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "row.json"
        cmd = [sys.executable, __file__, "--manifest", str(args.manifest)]
        cmd += ["--rounds", str(args.rounds), "--child-json", str(out)]
        subprocess.run(cmd, check=True, env=os.environ | {"LP_NUM_THREADS": "1"})
        return json.loads(out.read_text(encoding="utf-8"))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--manifest", type=Path, default=ROOT / "docs" / "regress-example.toml")
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "regress_scaling.md")
    ap.add_argument("--plot", type=Path, default=ROOT / "benchmarks" / "regress_scaling.png")
    ap.add_argument(
        "--single-thread",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="also 1 worker in process with LP_NUM_THREADS=1 (in a child process: llvmpipe "
        "reads it once per process): at thumbnail sizes its threads may cost more than they "
        "give, and the speed-up against the faster of the two 1-worker rows is the honest one",
    )
    ap.add_argument("--child-json", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    manifest = load(args.manifest)
    if args.child_json is not None:  # the single-thread row, measured in this child
        row = row_for(manifest, 1, args.rounds)
        row["where"] = "in process, LP_NUM_THREADS=1 (a child process)"
        args.child_json.write_text(json.dumps(row), encoding="utf-8")
        return 0
    # The in-process run (1 worker) gets every core, as a user's shell would give it; the
    # cluster's workers get their share from the executor whatever this says.
    os.environ["LP_NUM_THREADS"] = str(cores())
    counts = [int(x) for x in args.workers.split(",")]
    rows = []
    for n in counts:
        rows.append(row_for(manifest, n, args.rounds))
        if n == 1 and args.single_thread and cores() > 1:
            rows.append(single_thread_row(args))
    base = statistics.median(rows[0]["times"])
    shown = args.manifest.resolve()
    shown = shown.relative_to(ROOT) if shown.is_relative_to(ROOT) else shown
    when = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    lines = [
        "# regress check: scaling with Dask workers",
        "",
        f"{when} · `{shown}` "
        f"({len(manifest.units)} renders, {len(manifest.case_ids)} cases) · {cpu_name()}, "
        f"{cores()} cores · {renderer()} · Python {platform.python_version()}",
        "",
        "Wall time to render every unit and return it to the client (no render cache), "
        f"{args.rounds} rounds per worker count after warm-up; start-up = starting the "
        "cluster and readying each worker (its EGL context, its imports), paid once per "
        "command; llvmpipe threads = the rasterizer threads counted in each worker process "
        "(/proc, after its context opened); load average (1 min) before → after each round. "
        "Other processes shared the machine: read the load average.",
        "",
        "| workers | executor | llvmpipe threads | start-up (s) | rounds (s) | median (s) "
        "| renders/s | speed-up | load avg |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        med = statistics.median(r["times"])
        la = ", ".join(f"{a[0]:.1f}→{b[0]:.1f}" for a, b in r["loads"])
        lines.append(
            f"| {r['workers']} | {r['where']} | {', '.join(map(str, r['threads']))} | "
            f"{r['startup']:.1f} | "
            f"{', '.join(f'{t:.1f}' for t in r['times'])} | "
            f"{med:.1f} | {len(manifest.units) / med:.2f} | ×{base / med:.2f} | {la} |"
        )
    ones = [r for r in rows if r["workers"] == 1]
    many = [r for r in rows if r["workers"] > 1]
    if len(ones) > 1 and many:
        fast = min(ones, key=lambda r: statistics.median(r["times"]))
        lines += [
            "",
            f"Against the faster 1-worker row ({fast['where']}, "
            f"{statistics.median(fast['times']):.1f} s): "
            + ", ".join(
                f"{r['workers']} workers ×"
                f"{statistics.median(fast['times']) / statistics.median(r['times']):.2f}"
                for r in many
            )
            + ".",
        ]
    peak = max(b[0] for r in rows for _a, b in r["loads"])
    if peak > cores():
        lines += [
            "",
            f"The machine was oversubscribed during the run (load average up to {peak:.1f} on "
            f"{cores()} cores, from other processes): each worker got well under a core, so "
            "the speed-up above says little about the engine; on an idle machine the workers "
            "each get their core. The cluster's first round also pays each worker's first "
            "scene loads and shader compiles (the in-process run pays them once).",
        ]
    text = "\n".join(lines) + "\n"
    atomic_write_text(args.out, text)
    loads = [b[0] for r in rows for a, b in r["loads"]]
    note = f"{cpu_name()[:40]}, {cores()} cores; load avg {min(loads):.1f}–{max(loads):.1f}"
    sizes = ", ".join(sorted({f"{u.size[0]}x{u.size[1]}" for u in manifest.units}))
    title = f"regress check, {len(manifest.units)} renders at {sizes} ({renderer().split()[0]})"
    plot(rows, title, note, args.plot)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
