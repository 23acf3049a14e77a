"""aostudio tune --scenes GLOB --out DIR: one tune per scene of a library, each a task on the
executor (app/batch/executor.py).

Each worker tunes its scene as ``aostudio tune SCENE`` would (the truths from the shared
reference cache, traced there when missing), with its share of the cores; every setting of a
scene is timed round-robin on that one worker, so the budget is met on that share.
DIR/tuned-<scene>.json gets each answer (with its .shipped-tone.json and .report.json
siblings, as the one-scene --out FILE), and DIR/summary.md, DIR/summary.json the per-scene
answers: cost, error, the chosen settings, with the workers × threads per worker the costs
were measured on. Exit status 1 when a scene's answers both miss the goal or it could not be
tuned (the others are still written).
"""

from __future__ import annotations

import dataclasses
import json

from app.commands.library import num

OUTPUTS = ("summary.md", "summary.json", "tuned-*.json")
SCENE_ARGS = ("camera", "look_from", "look_at", "fov", "size", "preset", "set")


def preset_name(label: str) -> str:
    return f"tuned-{label}.json"


def tune_task(job: tuple) -> tuple[str, object, dict]:
    """On a worker: (label, TuneResult with its views' images dropped, info) for one scene
    (app/commands/library.py scene_task)."""
    from app.commands.library import scene_task

    label, path, fields, how = job

    def work(ctx, scene, camera, base, args, say):
        from app.analysis import tune

        result = tune.tune(ctx, scene, camera, tuple(args.size), base, say=say, **how)
        # The views' truths and masks are images: the report needs their names and cameras.
        light = [dataclasses.replace(v, truth={}, mask=None, refs={}) for v in result.views]
        return dataclasses.replace(result, views=light)

    label, result, info = scene_task(label, path, fields, work)
    if result is not None:
        from app.analysis import tune

        result.meta["lp_num_threads"] = info["threads"]
        info["summary"] = tune.summary(result)
    return label, result, info


def run_library(args, how: dict, write_results) -> int:
    """``write_results(result, path, args)``: tune's own writer of one answer's files
    (app/commands/tune.py, which calls this: passed in, not imported back)."""
    from app.commands.library import finite, library_scenes, run_scenes, timing_note
    from app.fileio import ResultsFolder, atomic_write_text

    paths, labels = library_scenes(args)
    folder = ResultsFolder(args.out, "tune", OUTPUTS, force=args.force)
    folder.check()
    fields = {k: getattr(args, k) for k in SCENE_ARGS}
    jobs = [(labels[p], str(p), fields, how) for p in paths]
    done, where, workers, threads = run_scenes(
        args,
        tune_task,
        jobs,
        "tune",
        lambda _r, info: f"({info['seconds']:.0f} s) {info['summary']}",
    )
    timing = timing_note(where, workers, threads).replace("points", "settings")
    rows = []
    with folder.writing() as written:
        for label in (labels[p] for p in paths):
            result, info = done[label]
            if result is not None:
                result.meta.update(executor=where, workers=workers, timing_comparable=timing)
                write_results(result, folder.path / preset_name(label), args)
            rows.append(scene_row(label, result, info))
        doc = {
            "scenes": args.scenes,
            "algo": args.algo,
            "goal": goal_text(args),
            "size": list(args.size),
            "executor": where,
            "workers": workers,
            "threads_per_worker": sorted(threads),
            "timing": timing,
            "rows": rows,
        }
        atomic_write_text(
            folder.path / "summary.json", json.dumps(finite(doc), indent=1, allow_nan=False) + "\n"
        )
        atomic_write_text(folder.path / "summary.md", summary_markdown(doc))
    folder.finish(written)
    missed = [r["scene"] for r in rows if r["error"] or not any(a["met"] for a in r["answers"])]
    print(timing)
    print(f"{len(rows) - len(missed)} of {len(rows)} scenes met the goal")
    print(args.out / "summary.md")
    return 1 if missed else 0


def goal_text(args) -> str:
    goal = (
        f"AO cost at most {args.budget_ms:g} ms"
        if args.budget_ms is not None
        else f"RMSE at most {args.target_error:g}"
    )
    if args.max_flicker is not None:
        goal += f", flicker at most {args.max_flicker:g}"
    return goal


def scene_row(label: str, result, info: dict) -> dict:
    """One scene of the summary: its two answers (tone fitted, tone as shipped)."""
    if result is None:
        return {"scene": label, "path": info.get("scene"), "error": info["error"], "answers": []}
    answers = []
    for ans in (result.fitted, result.shipped):
        q1, q3 = ans.evaluation.cost_interval()
        answers.append(
            {
                "tone": "fitted" if ans.fitted else "as shipped",
                "tone_values": None if ans.tone is None else dict(ans.tone.values),
                "met": ans.met,
                "time_ms": ans.time_ms,
                "time_q1_ms": q1,
                "time_q3_ms": q3,
                "rmse": ans.error,
                "flicker": ans.flicker,
                "settings": dict(ans.evaluation.settings),
            }
        )
    return {
        "scene": label,
        "path": info["scene"],
        "error": None,
        "preset": preset_name(label),
        "shipped_tone_preset": preset_name(label).replace(".json", ".shipped-tone.json"),
        "evaluations": len(result.evaluations),
        "seconds": info["seconds"],
        "renderer": result.meta["renderer"],
        "lp_num_threads": info["threads"],
        "answers": answers,
    }


def _settings(values: dict) -> str:
    return ", ".join(
        f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in values.items()
    )


def summary_markdown(doc) -> str:
    w, h = doc["size"]
    lines = [
        "# Tune over a scene library",
        "",
        f"`--scenes {doc['scenes']}` · {doc['algo']} · {doc['goal']} · {w}x{h}",
        "",
        doc["timing"],
        "",
        "| scene | tone | met | AO cost ms | IQR ms | RMSE | settings | preset |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for row in doc["rows"]:
        if row["error"]:
            lines.append(f"| {row['scene']} | — | — | — | — | — | not tuned: {row['error']} | — |")
            continue
        for a, file in zip(
            row["answers"], (row["preset"], row["shipped_tone_preset"]), strict=True
        ):
            tone = a["tone"]
            if a["tone_values"]:
                tone += " (" + ", ".join(f"{k}={v:.3g}" for k, v in a["tone_values"].items()) + ")"
            lines.append(
                f"| {row['scene']} | {tone} | {'yes' if a['met'] else '**NO**'} | "
                f"{num(a['time_ms'], '.2f')} | {num(a['time_q1_ms'], '.2f')}–"
                f"{num(a['time_q3_ms'], '.2f')} | {num(a['rmse'], '.4f')} | "
                f"{_settings(a['settings'])} | [{file}]({file}) |"
            )
    return "\n".join(lines) + "\n"
