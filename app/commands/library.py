"""A scene library on the command line: ``--scenes GLOB`` → one scene per task on the executor
(app/batch/executor.py). Shared by stability, sweep and tune; each owns its task and report.

A command that times passes (sweep, tune) runs each scene's points round-robin on one worker,
so its timings compare within a scene; across scenes they compare only where the workers had
the same share of the cores, which :func:`timing_note` says in the report.
"""

from __future__ import annotations

import glob
import math
import os
from pathlib import Path


def add_library_options(p, command: str, writes: str) -> None:
    """--scenes GLOB and the executor's --workers / --scheduler, in one group."""
    from app.commands.options import add_executor_options

    lib = p.add_argument_group(
        "a scene library (the camera, size, preset and --set options apply to each scene)"
    )
    lib.add_argument(
        "--scenes",
        metavar="GLOB",
        help=f"run {command} on every .gltf/.glb the glob matches (** for subfolders; quote it), "
        f"one scene per task on the executor; {writes}",
    )
    add_executor_options(lib)


def library_scenes(args) -> tuple[list[Path], dict[Path, str]]:
    """(paths, labels) of ``--scenes GLOB``: sorted, resolved; a UsageError for a glob with
    no scene, a scene given beside it, or bad executor options."""
    from app.batch.manifest import SCENE_SUFFIXES, scene_labels
    from app.commands.options import UsageError, check_executor_options

    check_executor_options(args)
    if args.scene is not None:
        raise UsageError(f"{args.scene} and --scenes {args.scenes}: give one scene or a glob")
    paths = sorted(
        Path(p).resolve()
        for p in glob.glob(args.scenes, recursive=True)
        if Path(p).suffix.lower() in SCENE_SUFFIXES and Path(p).is_file()
    )
    if not paths:
        raise UsageError(f"--scenes {args.scenes}: matches no .gltf/.glb file; check the glob")
    return paths, scene_labels(paths)


def refuse_executor_without_library(args) -> None:
    from app.commands.options import UsageError

    if args.workers is not None or args.scheduler is not None:
        raise UsageError("--workers and --scheduler go with --scenes GLOB (a library)")


def threads_here() -> str:
    """On a worker: the share of the cores llvmpipe takes (LP_NUM_THREADS; 'all' unset)."""
    from app.batch.executor import cores

    return os.environ.get("LP_NUM_THREADS") or f"all ({cores()})"


def timing_note(description: str, workers: int, threads: set[str]) -> str:
    """What the timings of a library run compare with (for the report and the JSON)."""
    share = ", ".join(sorted(threads)) or "— (no scene ran)"
    lead = description  # a local cluster's description names its share already
    if "LP_NUM_THREADS" not in description:
        lead += f": {workers} worker(s) × LP_NUM_THREADS={share}"
    text = (
        f"{lead}. Each scene's points were timed round-robin on one worker, so times compare "
        "within a scene"
    )
    if workers > 1:
        text += (
            "; the workers ran side by side and shared the machine, so absolute times are "
            "not one machine's alone: for those, run with --workers 1"
        )
    return text + "."


def finite(x):
    """``x`` with every NaN/Inf float made None (JSON has no NaN)."""
    if isinstance(x, dict):
        return {str(k): finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [finite(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def num(v, fmt: str) -> str:
    """A number for a table; a dash for a missing or non-finite one."""
    return "—" if v is None or not math.isfinite(v) else format(v, fmt)


def scene_task(label: str, path: str, fields: dict, work) -> tuple[str, object, dict]:
    """On a worker: set the scene at ``path`` up as ``aostudio CMD SCENE`` with ``fields``
    would, then ``work(ctx, scene, camera, params, args, say)``. Returns (label, its result,
    info: seconds, what it said, warnings, the worker's LP_NUM_THREADS); a scene that cannot
    be set up or worked on comes back as (label, None, {"error": why})."""
    import argparse
    import time

    from app.batch.render import caught_warnings, worker_context
    from app.commands.options import scene_setup

    args = argparse.Namespace(scene=path, **fields)
    said: list[str] = []
    ctx = worker_context()
    t0 = time.perf_counter()
    with ctx:
        try:
            (scene, camera, base), warned = caught_warnings(scene_setup, args, say=said.append)
            result = work(ctx, scene, camera, base, args, said.append)
        except Exception as exc:  # noqa: BLE001 (one broken scene must not end the library)
            return label, None, {"error": failure(exc), "scene": path}
    info = {
        "scene": path,
        "seconds": time.perf_counter() - t0,
        "said": said,
        "warnings": warned,
        "threads": threads_here(),
    }
    return label, result, info


def failure(exc: BaseException) -> str:
    """One line for a scene that failed: a user's error (a bad option for this scene, a bad
    file) as the CLI would say it; anything else with its type, as a bug is."""
    from app.commands.options import UsageError
    from app.fileio import InputError, OutputError

    text = str(exc).strip().splitlines()
    text = text[0] if text else ""
    if isinstance(exc, (UsageError, InputError, OutputError)):
        return text
    return f"{type(exc).__name__}: {text}"


def run_scenes(args, task, jobs: list, command: str, line) -> tuple[dict, str, int, set]:
    """``task`` over ``jobs`` (one per scene) on the executor of --workers / --scheduler;
    ``line(result, info)``: what to print for a scene done. Returns (label → (result, info),
    the executor's description, its workers, the LP_NUM_THREADS the workers had)."""
    import sys

    from app.batch.executor import executor

    done: dict[str, tuple] = {}
    print(f"{command} on {len(jobs)} scenes…", flush=True)
    with executor(args.workers, args.scheduler) as ex:
        for label, result, info in ex.map(task, jobs, command):
            done[label] = (result, info)
            if result is None:
                print(f"{label}: failed: {info['error']}", flush=True)
            else:
                print(f"{label}: {line(result, info)}", flush=True)
                for said in info["said"]:  # the truths it used: from the cache or traced
                    print(f"  {label}: {said.strip()}", file=sys.stderr, flush=True)
            for message in info.get("warnings", ()):
                print(f"aostudio: warning: {label}: {message}", file=sys.stderr, flush=True)
        where, workers = ex.description, ex.workers
    threads = {info["threads"] for result, info in done.values() if result is not None}
    return done, where, workers, threads
