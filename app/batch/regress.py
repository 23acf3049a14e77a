"""Shader regression tests over a scene library: render every unit of a manifest (through an
executor, skipping what the render cache already holds) and judge each case against a
baseline.

A case passes when its new image is within the manifest's tolerance of the baseline's:
RMSE, max |ΔA| and the fraction of values whose |ΔA| exceeds ``threshold`` (ΔA = new −
baseline; for the lit view the same on RGB in [0, 1]). A case fails when any is over, when its
shader does not compile (the compiler's message is its reason), or when the baseline lacks it.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from app.batch import store
from app.batch.executor import Executor
from app.batch.manifest import Manifest, Tolerance
from app.batch.render import ShaderSet, Task, UnitResult, render_unit, render_units, unpacked

PASS, FAIL, ERROR, MISSING = "pass", "fail", "error", "missing"
# Task sizes (see chunks): each task takes 1/(GUIDE × workers) of the renders left, between
# MIN_CHUNK (a cluster's round trip is milliseconds, a thumbnail render ~20 ms) and MAX_CHUNK
# (the progress bar and a Ctrl-C see each task end).
GUIDE = 2
MIN_CHUNK = 2
MAX_CHUNK = 32


def tasks_for(manifest: Manifest, shaders: ShaderSet, renderer: str, tool) -> list[Task]:
    texts: dict = {}
    out = []
    for unit in manifest.units:
        if unit.preset is not None and unit.preset not in texts:
            texts[unit.preset] = unit.preset.read_text(encoding="utf-8")
        text = texts.get(unit.preset) if unit.preset is not None else None
        key = store.unit_key(unit, shaders.digest, text, renderer, tool)
        out.append(Task(unit, shaders, text, key))
    return out


def render_all(
    tasks: list[Task],
    executor: Executor,
    use_cache: bool = True,
    progress=None,
    say: Callable[[str], None] = print,
) -> dict[str, UnitResult]:
    """Every task's result by unit id: from the cache where the key is there, else rendered
    on the executor (and then cached)."""
    results: dict[str, UnitResult] = {}
    todo = []
    for t in tasks:
        hit = store.cached(t.key, t.unit) if use_cache else None
        if hit is not None:
            results[t.unit.id] = hit
        else:
            todo.append(t)
    if results:
        say(
            f"{len(results)} of {len(tasks)} renders unchanged since an earlier run: from the cache"
        )
    if todo:
        say(f"rendering {len(todo)} on {executor.description}")
    if executor.workers == 1:
        done = ([r] for r in executor.map(render_unit, todo, "regress", progress=progress))
    else:
        done = executor.map(
            render_units, chunks(todo, executor.workers), "regress", progress=progress, weight=len
        )
    for batch in done:
        for res in batch:
            unpacked(res)
            if use_cache:
                store.store(res)
            results[res.unit_id] = res
    for message in dict.fromkeys(
        w for r in results.values() for w in r.provenance.get("scene_warnings", ())
    ):
        print(f"aostudio: warning: {message}", file=sys.stderr)
    return results


def chunks(tasks: list[Task], workers: int) -> list[list[Task]]:
    """Consecutive runs of tasks (the manifest's order keeps a scene's renders together, so a
    worker loads each scene of its run once), shrinking towards the end (guided
    self-scheduling): the scenes differ several-fold in cost per render, and equal chunks
    left one worker rendering the last heavy chunk while the other sat idle for a third of
    the run. A worker takes the next task when it is free, so small last tasks even it out."""
    out, i = [], 0
    while i < len(tasks):
        left = len(tasks) - i
        size = max(MIN_CHUNK, min(MAX_CHUNK, -(-left // (GUIDE * workers))))
        out.append(tasks[i : i + size])
        i += size
    return out


@dataclass
class CaseOutcome:
    id: str
    unit_id: str
    view: str
    status: str
    tolerance: Tolerance
    metrics: dict = field(default_factory=dict)
    reasons: list[str] = field(default_factory=list)
    error: str | None = None
    new: np.ndarray | None = None
    baseline: np.ndarray | None = None
    provenance: dict = field(default_factory=dict)  # of the new render

    @property
    def passed(self) -> bool:
        return self.status == PASS

    def line(self) -> str:
        """The one line a CI log shows for a failing case."""
        if self.status == ERROR:
            return f"FAIL {self.id}: {self.metrics.get('kind', 'render')} error: " + brief(
                self.error or ""
            )
        return f"FAIL {self.id}: " + "; ".join(self.reasons)


def brief(message: str, limit: int = 300) -> str:
    """A compiler's (or loader's) message on one line: what it was compiling, then the lines
    that say ``error``."""
    lines = [x.strip() for x in message.strip().splitlines() if x.strip()]
    errors = [x for x in lines[1:] if "error" in x.lower()]
    return " ".join(lines[:1] + (errors or lines[1:3]))[:limit]


def measure(new: np.ndarray, base: np.ndarray, tol: Tolerance) -> tuple[dict, list[str]]:
    """The errors of ``new`` against ``base`` and the reasons it is out of tolerance."""
    if new.shape != base.shape:
        return {}, [f"size {new.shape} differs from the baseline's {base.shape}"]
    d = new.astype(np.float64) - base.astype(np.float64)
    if not np.isfinite(d).all():
        return {}, ["the new image holds NaN or Inf"]
    ad = np.abs(d)
    m = {
        "rmse": float(math.sqrt(np.mean(d * d))),
        "max_abs": float(ad.max()) if ad.size else 0.0,
        "fraction": float(np.mean(ad > tol.threshold)) if ad.size else 0.0,
        "signed": float(np.mean(d)),
    }
    reasons = []
    if m["rmse"] > tol.rmse:
        reasons.append(f"RMSE {m['rmse']:.4g} > {tol.rmse:g}")
    if m["max_abs"] > tol.max_abs:
        reasons.append(f"max |ΔA| {m['max_abs']:.4g} > {tol.max_abs:g}")
    if m["fraction"] > tol.fraction:
        reasons.append(
            f"{100 * m['fraction']:.3g} % of pixels with |ΔA| > {tol.threshold:g} "
            f"(allowed {100 * tol.fraction:g} %)"
        )
    if reasons:
        reasons.append(f"mean ΔA {m['signed']:+.4g} ({'darker' if m['signed'] < 0 else 'lighter'})")
    return m, reasons


def judge(
    manifest: Manifest, baseline: dict, folder, results: dict[str, UnitResult]
) -> list[CaseOutcome]:
    units = baseline.get("units", {})
    out = []
    for unit in manifest.units:
        res = results[unit.id]
        entry = units.get(unit.id)
        for view in unit.views:
            cid = unit.case_id(view)
            tol = manifest.tolerance_for(cid)
            case = CaseOutcome(cid, unit.id, view, PASS, tol, provenance=res.provenance)
            if res.error is not None:
                case.status, case.error = ERROR, res.error
                case.metrics = {"kind": res.error_kind}
            else:
                case.new = res.images.get(view)
                if entry is None:
                    case.status = MISSING
                    case.reasons = ["not in the baseline: record it"]
                elif entry.get("error"):
                    case.status = MISSING
                    case.reasons = ["the baseline's render failed: record it again"]
                else:
                    case.baseline = store.baseline_image(folder, entry, view)
                    if case.baseline is None:
                        case.status = MISSING
                        case.reasons = [f"the baseline has no readable {view} image"]
                    else:
                        case.metrics, case.reasons = measure(case.new, case.baseline, tol)
                        case.status = FAIL if case.reasons else PASS
            out.append(case)
    return out
