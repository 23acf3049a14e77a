"""aostudio tune: the cheapest settings meeting an error target, or the most accurate within a
time budget, over several views; written as a preset.

    aostudio tune [SCENE] (--budget-ms X | --target-error E) [--max-flicker X] [--platform NAME]
                  [camera options] [--size WxH] [--algo alchemy|vo|hbao] [--views N]
                  [--space NAME=v1,v2 ...] [--preset FILE] [--set ...] [--rays N]
                  [--rounds N] [--repeat N] [--max-evals N] [--out FILE] [--force]
                  [--truth world|screen [--thickness T]]

See app/analysis/tune.py for the search. For Alchemy, ``--out`` (default
out/tuned-<scene>.json) gets an engine preset (docs/presets.md) of the answer with the tone
fit, ``<out stem>.shipped-tone.json`` the answer without it, and ``<out stem>.report.json``
every setting measured. VO and HBAO are not preset fields, so for them ``--out`` gets a plain
JSON of the values. ``ao_scale`` is not a preset field either: a half-resolution answer is
recorded under the preset's ``extensions``. The three files are replaced together or not at
all (app/fileio.py ``together``). Exit status 1 when neither answer meets the goal
(the files are still written, with ``"met": false``). ``--scenes GLOB --out DIR`` tunes
each scene of a library instead (app/commands/tune_library.py).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from app.analysis import ROUNDS  # light: the package's __init__ only


def register(sub) -> None:
    from app.algorithms import ALGOS, PRIMARY
    from app.commands.options import add_scene_options
    from app.commands.sweep import add_truth_options

    p = sub.add_parser(
        "tune",
        help="search the cheapest settings meeting --target-error, or the most accurate "
        "within --budget-ms; write a preset",
        description="A narrowing search over the parameters that cost time (samples, bands, "
        "filter radius, AO resolution scale), each setting timed and scored against the "
        "cached ray-traced truth over several views; answered with and without a fit of the "
        "tone (sigma and k, or the contrast).",
    )
    add_scene_options(p)
    goal = p.add_mutually_exclusive_group(required=True)
    goal.add_argument(
        "--budget-ms",
        type=float,
        metavar="X",
        help="AO cost limit per frame in ms (AO + filter [+ down/upsample], G-buffer excluded, "
        "as measured on this machine at --size)",
    )
    goal.add_argument(
        "--target-error",
        type=float,
        metavar="E",
        help="largest RMSE against the truth (--truth), pooled over the views",
    )
    p.add_argument(
        "--max-flicker",
        type=float,
        metavar="X",
        help="also require the flicker (RMS of A_t - A_t-1 at co-visible points along a short "
        "orbit from the first view, as sweep --metric flicker measures it) to be at most X",
    )
    p.add_argument(
        "--platform",
        metavar="NAME",
        help="start from the shipped preset presets/NAME.json (e.g. geforce580-medium, "
        "xbox360); its other fields stay fixed",
    )
    p.add_argument("--algo", default=PRIMARY.name, choices=ALGOS)
    p.add_argument(
        "--views",
        type=int,
        default=3,
        metavar="N",
        help="views scored: the file's first N cameras, else the camera and its orbits "
        "±25°, ±50°... (default 3)",
    )
    p.add_argument(
        "--space",
        action="append",
        default=[],
        metavar="NAME=v1,v2",
        help="the lattice of one cost parameter (repeatable; replaces the default space: "
        "s, max_bands, filter_radius, ao_scale for alchemy)",
    )
    p.add_argument(
        "--rays",
        type=int,
        default=64,
        metavar="N",
        help="reference rays per pixel per view (default 64; cached on disk)",
    )
    p.add_argument(
        "--rounds",
        type=int,
        default=ROUNDS,
        metavar="N",
        help="interleaved timing rounds: the settings of a search step (and at the end the "
        f"finalists) are each timed once per round (default {ROUNDS})",
    )
    p.add_argument(
        "--repeat",
        type=int,
        default=1,
        metavar="N",
        help="timed frames per setting in each round, after 1 warm-up (default 1)",
    )
    p.add_argument(
        "--max-evals",
        type=int,
        default=60,
        metavar="N",
        help="settings measured per search at most (default 60)",
    )
    p.add_argument("--no-k", action="store_true", help="fit sigma only, not k (Alchemy)")
    add_truth_options(p)
    p.add_argument(
        "--out",
        type=Path,
        metavar="FILE",
        help="preset to write (default out/tuned-<scene>.json); with --scenes, the folder DIR",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="replace --out even when another tool wrote it (with --scenes: the earlier run "
        "in DIR)",
    )
    from app.commands.library import add_library_options

    add_library_options(
        p,
        "the tune",
        "--out DIR gets DIR/tuned-<scene>.json (and its two siblings) per scene and "
        "DIR/summary.md, DIR/summary.json the answers",
    )
    p.set_defaults(func=run)


def platform_file(name: str) -> Path:
    from app import PRESET_DIR
    from app.commands.options import UsageError

    path = PRESET_DIR / f"{name.removesuffix('.json')}.json"
    if not path.is_file():
        shipped = sorted(p.stem for p in PRESET_DIR.glob("*.json"))
        raise UsageError(
            f"--platform {name}: no presets/{path.name}; shipped: {', '.join(shipped)}"
        )
    return path


def sibling(path: Path, suffix: str) -> Path:
    return path.with_name(f"{path.stem}{suffix}")


def outputs(out: Path) -> list[Path]:
    """The three files tune writes: the answer, its shipped-tone twin and the report."""
    return [out, sibling(out, ".shipped-tone.json"), sibling(out, ".report.json")]


def _ours(path: Path) -> bool:
    """Whether tune (or another of our tools) wrote ``path``: a preset or JSON with our
    generator, or the plain JSON and report of a tune from before they carried it."""
    import json

    from app import presets

    if presets.written_by_tool(path):
        return True
    try:
        doc = json.loads(path.read_bytes().decode("utf-8-sig"))
    except (OSError, ValueError, RecursionError):
        return False
    return isinstance(doc, dict) and (
        {"algo", "values", "tune"} <= doc.keys() or {"algo", "mode", "evaluations"} <= doc.keys()
    )


def check_outputs(out: Path, algo: str, force: bool) -> None:
    """Before the search: every file tune will write can be written, and none that exists is
    another tool's or read-only unless ``force`` (the rule presets.save applies at the end)."""
    import os

    from app.commands.options import UsageError
    from app.fileio import check_output

    for path in outputs(out):
        what = "--out" if path == out else f"--out {out}: its sibling"
        check_output(path, what)
        if force or not path.exists():
            continue
        if not _ours(path):
            raise UsageError(
                f"{what} {path}: exists and was not written by Alchemy AO Studio; pass --force "
                "to replace it, or choose another --out"
            )
        mode = os.stat(path).st_mode & 0o777
        if not mode & 0o222:
            raise UsageError(
                f"{what} {path}: is read-only (mode {mode:03o}); pass --force to replace it"
            )


def run(args) -> int:
    from app import DEFAULT_SCENE
    from app.analysis import sweep, tune
    from app.commands.options import UsageError, scene_setup
    from app.commands.sweep import check_truth_options
    from app.gl.context import create_context

    check_truth_options(args)
    if args.platform:
        if args.preset is not None:
            raise UsageError("--platform and --preset: give one starting point")
        args.preset = platform_file(args.platform)
    for flag, value in (
        ("--views", args.views),
        ("--rays", args.rays),
        ("--repeat", args.repeat),
        ("--rounds", args.rounds),
        ("--max-evals", args.max_evals),
    ):
        if value < 1:
            raise UsageError(f"{flag} {value}: must be >= 1")
    limit = args.budget_ms if args.budget_ms is not None else args.target_error
    if not 0 < limit < math.inf:
        flag = "--budget-ms" if args.budget_ms is not None else "--target-error"
        raise UsageError(f"{flag} {limit}: must be a finite number > 0")
    if args.max_flicker is not None and not 0 < args.max_flicker < math.inf:
        raise UsageError(f"--max-flicker {args.max_flicker}: must be a finite number > 0")
    space = sweep.parse_grid(args.space) if args.space else None
    if args.scenes is not None:
        if args.out is None:
            raise UsageError(
                f"--scenes {args.scenes}: give --out DIR, the folder for one preset per scene "
                "and the summary"
            )
        from app.commands.tune_library import run_library

        how = {
            "algo": args.algo,
            "budget_ms": args.budget_ms,
            "target_error": args.target_error,
            "views": args.views,
            "space": space,
            "rays": args.rays,
            "repeat": args.repeat,
            "rounds": args.rounds,
            "max_evals": args.max_evals,
            "refine_k": not args.no_k,
            "truth": args.truth,
            "thickness": args.thickness,
            "max_flicker": args.max_flicker,
        }
        return run_library(args, how, write_results)
    from app.commands.library import refuse_executor_without_library

    refuse_executor_without_library(args)
    # The scene's name is its file's stem (app/scene.py): the default --out is known now, so
    # every output is checked before the search, not after it.
    stem = Path(args.scene).stem if args.scene else DEFAULT_SCENE.stem
    out = args.out or Path("out") / f"tuned-{stem}.json"
    check_outputs(out, args.algo, args.force)
    from app.fileio import exclusive, together

    # A second tune into the same --out refuses at once, not after its search.
    with exclusive(out):

        def say(text: str) -> None:
            print(text, file=sys.stderr)

        scene, camera, base = scene_setup(args, say=say)
        ctx = create_context()
        try:
            result = tune.tune(
                ctx,
                scene,
                camera,
                args.size,
                base,
                algo=args.algo,
                budget_ms=args.budget_ms,
                target_error=args.target_error,
                views=args.views,
                space=space,
                rays=args.rays,
                repeat=args.repeat,
                rounds=args.rounds,
                max_evals=args.max_evals,
                refine_k=not args.no_k,
                truth=args.truth,
                thickness=args.thickness,
                say=say,
                max_flicker=args.max_flicker,
            )
        finally:
            ctx.release()
        print(tune.summary(result))
        with together():  # the three files are all of this run, or all of the previous one
            written = write_results(result, out, args, force=args.force)
        for path in written:
            print(path)
        return 0 if result.fitted.met or result.shipped.met else 1


def write_results(result, out: Path, args=None, force: bool = False) -> list[Path]:
    """The answers as presets (Alchemy) or plain JSON, and the report; returns the paths."""
    from app import presets
    from app.algorithms import REGISTRY, SHARED_LATTICE, owner_of
    from app.fileio import atomic_write_text

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    goal = (
        f"budget {result.limit:g} ms"
        if result.mode == "budget"
        else f"target RMSE {result.limit:g}"
    )
    m = result.meta
    against = {"world": "ray-traced truth", "screen": "depth-buffer truth"}[m.get("truth", "world")]
    if m.get("thickness") is not None:
        against += f" (T = {m['thickness']:.3g} m)"
    written = []
    for ans, path in ((result.fitted, out), (result.shipped, sibling(out, ".shipped-tone.json"))):
        tone = "tone fitted" if ans.fitted else "tone as shipped"
        note = {
            "mode": result.mode,
            "limit": result.limit,
            "met": ans.met,
            "time_ms": ans.time_ms,
            "time_q1_q3_ms": [ans.evaluation.time_q1_ms, ans.evaluation.time_q3_ms],
            "rmse": ans.error,
            "tone": tone,
            "ao_scale": ans.params["ao_scale"],
            "size": m["size"],
            "renderer": m["renderer"],
            "views": len(result.views),
            "truth": m.get("truth", "world"),
            "thickness": m.get("thickness"),
        }
        if REGISTRY[result.algo].preset:  # an engine preset holds its settings
            platform = getattr(args, "platform", None) if args is not None else None
            doc = presets.document(
                ans.params,
                "engine",
                name=f"tuned {m['scene']} ({goal}, {tone})",
                source=(
                    f"aostudio tune on {m['scene']} at {m['size'][0]}x{m['size'][1]} on "
                    f"{m['renderer']}"
                    + (f", starting from presets/{platform}.json" if platform else "")
                    + f": {goal}; {len(result.views)} views; AO cost {ans.time_ms:.3g} ms "
                    f"(AO + filter, median of {m['rounds'] * m['repeat']} interleaved frames), "
                    f"RMSE {ans.error:.4f} vs the {against}"
                ),
                comment=(
                    "AO at half resolution (ao_scale 0.5, see extensions)."
                    if ans.params["ao_scale"] != 1.0
                    else ""
                ),
                extensions={"org.alchemy-ao-studio.tune": note},
            )
            presets.save(doc, path, force=force)
        else:
            values = {
                k: ans.params[k]
                for k in ans.params
                if owner_of(k) == result.algo or k in SHARED_LATTICE
            }
            doc = {"algo": result.algo, "values": values, "tune": note}
            doc["generator"] = presets.generator()
            atomic_write_text(path, json.dumps(doc, indent=2) + "\n")
        written.append(path)
    report = {
        "algo": result.algo,
        "mode": result.mode,
        "limit": result.limit,
        **m,
        "lattice": {k: list(v) for k, v in result.lattice.items()},
        "start": result.start,
        "fitted": result.fitted.as_dict(),
        "shipped": result.shipped.as_dict(),
        "evaluations": [e.as_dict() for e in result.evaluations],
        "generator": presets.generator(),
    }
    rpath = sibling(out, ".report.json")
    atomic_write_text(rpath, json.dumps(report, indent=1, default=str) + "\n")
    written.append(rpath)
    return written
