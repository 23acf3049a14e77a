"""aostudio sweep --scenes GLOB --out DIR: the sweep over a scene library, one scene per task on
the executor (app/batch/executor.py).

Each worker sweeps its scene as ``aostudio sweep SCENE`` would (truths from the shared
reference cache, traced there when missing), with its share of the cores; every point of a
scene is scored and timed round-robin on that one worker, so the scene's timings compare with
each other. DIR/<scene>/ gets the usual points.csv, points.json and pareto.png, and
DIR/index.html, DIR/index.md and DIR/index.json every scene's Pareto front, with the workers ×
threads per worker the times were taken on. Exit status 1 when a scene could not be swept
(named in one line; the others are still written).
"""

from __future__ import annotations

import dataclasses
import html
import json
import math
import sys

from app.commands.library import num

OUTPUTS = ("index.html", "index.md", "index.json", "*/points.csv", "*/points.json", "*/pareto.png")
# The scene options a worker needs to set its scene up as `aostudio sweep SCENE` would.
SCENE_ARGS = ("camera", "look_from", "look_at", "fov", "size", "preset", "set")
RUN_ARGS = (
    "rays",
    "calibration_rays",
    "no_calibration",
    "repeat",
    "rounds",
    "metric",
    "truth",
    "thickness",
)


def sweep_task(job: tuple) -> tuple[str, object, dict]:
    """On a worker: (label, SweepResult without its views, info) for one scene
    (app/commands/library.py scene_task)."""
    from app.commands.library import scene_task

    label, path, fields, run, algos, grid = job

    def work(ctx, scene, camera, base, args, say):
        from app.analysis import sweep

        result = sweep.run_sweep(
            ctx,
            scene,
            camera,
            tuple(args.size),
            base,
            algos,
            grid,
            rays=run["rays"],
            calibration_rays=run["calibration_rays"],
            calibrate=not run["no_calibration"],
            repeat=run["repeat"],
            rounds=run["rounds"],
            metric=run["metric"],
            truth=run["truth"],
            thickness=run["thickness"],
            progress=False,
            say=say,
        )
        # The views hold the truths' images: the points are what the report needs.
        return dataclasses.replace(result, views=[])

    label, result, info = scene_task(label, path, fields, work)
    if result is not None:
        result.meta["lp_num_threads"] = info["threads"]
    return label, result, info


def run_library(args, algos, grid) -> int:
    from app.analysis import sweep
    from app.commands.library import finite, library_scenes, run_scenes, timing_note
    from app.fileio import ResultsFolder, atomic_write_text

    paths, labels = library_scenes(args)
    folder = ResultsFolder(args.out, "sweep", OUTPUTS, force=args.force)
    folder.check()
    fields = {k: getattr(args, k) for k in SCENE_ARGS}
    run = {k: getattr(args, k) for k in RUN_ARGS}
    jobs = [(labels[p], str(p), fields, run, tuple(algos), grid) for p in paths]

    def line(result, info) -> str:
        for algo, combo, why in result.skipped:
            print(f"  {result.meta['scene']}: skipped {algo} {combo}: {why}", file=sys.stderr)
        front = sum(p.front for p in result.points)
        return f"{len(result.points)} points, {front} on the front ({info['seconds']:.0f} s)"

    done, where, workers, threads = run_scenes(args, sweep_task, jobs, "sweep", line)
    timing = timing_note(where, workers, threads)
    rows = []
    with folder.writing() as written:
        for label in (labels[p] for p in paths):
            result, info = done[label]
            if result is not None:
                result.meta.update(
                    executor=where, workers=workers, timing_comparable=timing, library=args.scenes
                )
                sweep.write_outputs(result, folder.path / label)
            rows.append(scene_row(label, result, info, args.metric))
        doc = {
            "scenes": args.scenes,
            "executor": where,
            "workers": workers,
            "threads_per_worker": sorted(threads),
            "timing": timing,
            "metric": args.metric,
            "grid": {k: list(v) for k, v in grid.items()},
            "algos": list(algos),
            "size": list(args.size),
            "rows": rows,
        }
        atomic_write_text(
            folder.path / "index.json", json.dumps(finite(doc), indent=1, allow_nan=False) + "\n"
        )
        atomic_write_text(folder.path / "index.md", index_markdown(doc))
        atomic_write_text(folder.path / "index.html", index_html(doc))
    folder.finish(written)
    bad = [r for r in rows if r["error"]]
    print(timing)
    print(f"{len(rows) - len(bad)} of {len(rows)} scenes swept")
    print(args.out / "index.html")
    return 1 if bad else 0


def scene_row(label: str, result, info: dict, metric: str) -> dict:
    """One scene of the index: its front by time (algo, settings, cost and its IQR, error)."""
    if result is None:
        return {"scene": label, "path": info.get("scene"), "error": info["error"], "front": []}
    front = sorted((p for p in result.points if p.front), key=lambda p: p.time_ms)
    return {
        "scene": label,
        "path": info["scene"],
        "error": None,
        "points": len(result.points),
        "skipped": len(result.skipped),
        "seconds": info["seconds"],
        "renderer": result.meta["renderer"],
        "lp_num_threads": info["threads"],
        "front": [
            {
                "algo": p.algo,
                "settings": dict(p.settings),
                "label": p.label(),
                "time_ms": p.time_ms,
                "time_q1_ms": p.cost_interval()[0],
                "time_q3_ms": p.cost_interval()[1],
                "error": p.error(metric),
            }
            for p in front
        ],
    }


def _head(doc) -> str:
    w, h = doc["size"]
    return (
        f"`--scenes {doc['scenes']}` · {w}x{h} · {', '.join(doc['algos'])} · error: {doc['metric']}"
    )


def index_markdown(doc) -> str:
    lines = ["# Sweep over a scene library", "", _head(doc), "", doc["timing"], ""]
    for row in doc["rows"]:
        name = row["scene"]
        if row["error"]:
            lines += [f"## {name}", "", f"not swept: {row['error']}", ""]
            continue
        lines += [
            f"## [{name}]({name}/points.csv)",
            "",
            f"{row['points']} points ({row['skipped']} skipped), {len(row['front'])} on the "
            f"front; {row['seconds']:.0f} s on LP_NUM_THREADS={row['lp_num_threads']}",
            "",
            f"![]({name}/pareto.png)",
            "",
            f"| algo | time ms | IQR ms | {doc['metric']} | settings |",
            "|---|---|---|---|---|",
        ]
        for p in row["front"]:
            lines.append(
                f"| {p['algo']} | {num(p['time_ms'], '.2f')} | {num(p['time_q1_ms'], '.2f')}–"
                f"{num(p['time_q3_ms'], '.2f')} | {num(p['error'], '.4f')} | {p['label']} |"
            )
        lines.append("")
    return "\n".join(lines)


_CSS = """
body { font: 14px/1.4 system-ui, sans-serif; margin: 1.5em; color: #222; }
table { border-collapse: collapse; margin: .5em 0 1.5em; }
td, th { border: 1px solid #ccc; padding: 3px 6px; text-align: left; }
th { background: #f0f0f0; } td.n { text-align: right; font-variant-numeric: tabular-nums; }
.scene { display: flex; gap: 1.5em; align-items: flex-start; flex-wrap: wrap; }
.scene img { width: 560px; border: 1px solid #ccc; }
.note { color: #555; max-width: 60em; } .bad { color: #b3261e; }
"""


def index_html(doc) -> str:
    esc = html.escape
    w, h = doc["size"]
    body = [
        "<h1>Sweep over a scene library</h1>",
        f"<p><code>--scenes {esc(doc['scenes'])}</code> · {w}×{h} · "
        f"{esc(', '.join(doc['algos']))} · error: {esc(doc['metric'])}</p>",
        f"<p class=note>{esc(doc['timing'])}</p>",
        "<table><tr><th>scene<th>points<th>front<th>cheapest on the front<th>most accurate"
        "<th>seconds</tr>",
    ]
    for row in doc["rows"]:
        name = esc(row["scene"])
        if row["error"]:
            body.append(f"<tr><td>{name}<td colspan=5 class=bad>{esc(row['error'])}</tr>")
            continue
        f = row["front"]
        cheap = f"{f[0]['algo']} {f[0]['label']} ({num(f[0]['time_ms'], '.2f')} ms)" if f else "—"
        best = min(
            f, key=lambda p: p["error"] if p["error"] is not None else math.inf, default=None
        )
        acc = f"{best['algo']} {best['label']} ({num(best['error'], '.4f')})" if best else "—"
        body.append(
            f'<tr><td><a href="#{name}">{name}</a><td class=n>{row["points"]}'
            f"<td class=n>{len(f)}<td>{esc(cheap)}<td>{esc(acc)}"
            f"<td class=n>{row['seconds']:.0f}</tr>"
        )
    body.append("</table>")
    for row in doc["rows"]:
        name = esc(row["scene"])
        body.append(f'<h2 id="{name}">{name}</h2>')
        if row["error"]:
            body.append(f"<p class=bad>not swept: {esc(row['error'])}</p>")
            continue
        body.append(
            f"<p>{row['points']} points ({row['skipped']} skipped) · {esc(row['renderer'])}, "
            f"LP_NUM_THREADS={esc(str(row['lp_num_threads']))} · "
            f'<a href="{name}/points.csv">points.csv</a> · '
            f'<a href="{name}/points.json">points.json</a></p>'
        )
        trs = "".join(
            f"<tr><td>{esc(p['algo'])}<td class=n>{num(p['time_ms'], '.2f')}"
            f"<td class=n>{num(p['time_q1_ms'], '.2f')}–{num(p['time_q3_ms'], '.2f')}"
            f"<td class=n>{num(p['error'], '.4f')}<td>{esc(p['label'])}</tr>"
            for p in row["front"]
        )
        body.append(
            f'<div class=scene><a href="{name}/pareto.png"><img src="{name}/pareto.png" '
            f'alt="Pareto plot of {name}"></a><table><tr><th>algo<th>time ms<th>IQR ms'
            f"<th>{esc(doc['metric'])}<th>settings</tr>{trs}</table></div>"
        )
    return (
        "<!doctype html><html><head><meta charset=utf-8><title>sweep: library</title>"
        f"<style>{_CSS}</style></head><body>" + "\n".join(body) + "</body></html>\n"
    )
