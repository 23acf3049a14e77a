"""aostudio regress: shader regression tests over a scene library (docs/regress.md).

    aostudio regress record MANIFEST --out BASELINE [--shaders DIR] [executor options]
    aostudio regress check MANIFEST --baseline BASELINE [--shaders DIR] --out REPORT
                          [executor options]

executor options: [--workers N | --scheduler ADDRESS] [--no-cache] [--force]

check exits 0 when every case is within tolerance, 1 when some are not (each named on one
line of stdout), 2 on bad input. record exits 1 when some case could not be rendered (named
the same way; the rest is recorded). Both write their folder only after every render is done,
through app/fileio.py ResultsFolder: a Ctrl-C leaves BASELINE and REPORT as they were.
"""

from __future__ import annotations

import sys
from pathlib import Path

BASELINE_OUTPUTS = ("baseline.json", "images/*.npy")
REPORT_OUTPUTS = ("report.json", "report.html", "images/*.png")


def register(sub) -> None:
    from app.commands.options import add_executor_options

    p = sub.add_parser(
        "regress",
        help="shader regression tests: record a baseline of a scene library, check against it",
        description="Render every case of a manifest (scenes × cameras × presets × methods × "
        "sizes × views) with the shipped shaders or a modified copy (--shaders DIR), and "
        "record a baseline or check against one. Cases run on Dask distributed: a local "
        "cluster of one worker per core by default, --scheduler for an existing cluster, "
        "--workers 1 in this process.",
    )
    verbs = p.add_subparsers(dest="verb", metavar="record|check")
    rec = verbs.add_parser("record", help="render every case and store it as the baseline")
    rec.add_argument("manifest", type=Path, metavar="MANIFEST", help=".toml or .json manifest")
    rec.add_argument("--out", type=Path, required=True, metavar="BASELINE", help="folder")
    chk = verbs.add_parser("check", help="render every case and compare it with the baseline")
    chk.add_argument("manifest", type=Path, metavar="MANIFEST", help=".toml or .json manifest")
    chk.add_argument("--baseline", type=Path, required=True, metavar="BASELINE")
    chk.add_argument("--out", type=Path, required=True, metavar="REPORT", help="report folder")
    for q in (rec, chk):
        q.add_argument(
            "--shaders",
            type=Path,
            metavar="DIR",
            help="a modified copy of shaders/ to render with (default: the shipped shaders)",
        )
        add_executor_options(q)
        q.add_argument(
            "--no-cache",
            action="store_true",
            help="render every case, even those an earlier run rendered from the same inputs",
        )
        q.add_argument(
            "--force", action="store_true", help="replace earlier results in the --out folder"
        )
    rec.set_defaults(func=run_record)
    chk.set_defaults(func=run_check)
    p.set_defaults(func=lambda _args: _no_verb(p))


def _no_verb(p) -> int:
    p.print_help()
    return 2


def _common(args):
    """(manifest, shaders) for either verb; bad input raises (exit 2)."""
    from app.batch import manifest as manifest_mod
    from app.batch.render import read_shaders
    from app.commands.options import check_executor_options

    check_executor_options(args)
    return manifest_mod.load(args.manifest), read_shaders(args.shaders)


def _render(args, manifest, shaders):
    """Render every unit; (results, renderer, executor description, tool)."""
    from app.batch.executor import executor
    from app.batch.regress import render_all, tasks_for
    from app.batch.render import renderer
    from app.presets import generator

    tool = generator()
    n = len(manifest.units)
    print(
        f"{args.manifest}: {n} renders, {len(manifest.case_ids)} cases; shaders "
        f"{shaders.origin} ({shaders.digest[:12]})"
    )
    with executor(args.workers, args.scheduler) as ex:
        names = sorted(set(ex.run_everywhere(renderer)))
        name = names[0] if len(names) == 1 else " | ".join(names)
        if len(names) > 1:
            print(f"notice: the workers differ in renderer ({name}); images may differ with it")
        tasks = tasks_for(manifest, shaders, name, tool)
        results = render_all(tasks, ex, use_cache=not args.no_cache)
        return results, name, ex.description, tool


def _error_line(unit_id: str, res) -> str:
    from app.batch.regress import brief

    return f"FAIL {unit_id}: {res.error_kind} error: {brief(res.error)}"


def run_record(args) -> int:
    from app.batch.store import write_baseline
    from app.fileio import ResultsFolder

    manifest, shaders = _common(args)
    folder = ResultsFolder(args.out, "regress record", BASELINE_OUTPUTS, force=args.force)
    folder.check()
    results, name, where, tool = _render(args, manifest, shaders)
    ordered = [results[u.id] for u in manifest.units]
    meta = {
        "generator": tool,
        "manifest": str(args.manifest),
        "shaders": shaders.origin,
        "shader_hash": shaders.digest,
        "renderer": name,
        "executor": where,
    }
    with folder.writing() as written:
        write_baseline(folder.path, meta, ordered)
    folder.finish(written)
    bad = [r for r in ordered if r.error is not None]
    for r in bad:
        print(_error_line(r.unit_id, r))
    print(f"{args.out / 'baseline.json'}: {len(ordered) - len(bad)} of {len(ordered)} recorded")
    return 1 if bad else 0


def run_check(args) -> int:
    from app.batch.regress import judge
    from app.batch.report import write_report
    from app.batch.store import read_baseline
    from app.commands.options import UsageError
    from app.fileio import ResultsFolder

    manifest, shaders = _common(args)
    baseline = read_baseline(args.baseline)
    if manifest.units and not any(u.id in baseline["units"] for u in manifest.units):
        # A wrong folder, not N regressions: every case would read 'missing' with exit 1.
        origin = baseline.get("manifest", "another manifest")
        raise UsageError(
            f"--baseline {args.baseline}: holds none of the {len(manifest.units)} renders of "
            f"{args.manifest} (it was recorded from {origin}); "
            "record a baseline with this manifest, or give the baseline recorded from it"
        )
    if args.out.resolve() == args.baseline.resolve():
        raise UsageError(f"--out {args.out}: is the baseline; give the report its own folder")
    folder = ResultsFolder(args.out, "regress check", REPORT_OUTPUTS, force=args.force)
    folder.check()
    results, name, where, tool = _render(args, manifest, shaders)
    cases = judge(manifest, baseline, args.baseline, results)
    meta = {
        "tool": tool,
        "manifest": str(args.manifest),
        "baseline": str(args.baseline),
        "baseline_shader_hash": baseline.get("shader_hash", ""),
        "baseline_renderer": baseline.get("renderer"),
        "shaders": shaders.origin,
        "shader_hash": shaders.digest,
        "renderer": name,
        "executor": where,
        "rendered": sum(1 for r in results.values() if not r.cached),
        "from_cache": sum(1 for r in results.values() if r.cached),
    }
    if baseline.get("renderer") and baseline.get("renderer") != name:
        print(f"notice: the baseline was rendered by {baseline['renderer']}, this run by {name}")
    with folder.writing() as written:
        doc = write_report(folder.path, cases, meta)
    folder.finish(written)
    failing = [c for c in cases if not c.passed]
    for c in failing:
        print(c.line())
    s = doc["summary"]
    print(
        f"{s['cases']} cases: {s['pass']} pass, {s['fail']} fail, {s['error']} error, "
        f"{s['missing']} missing; {args.out / 'report.html'}",
        file=sys.stdout,
    )
    return 1 if failing else 0
