"""Per-method facts live in app/algorithms.py: no other module names a method.

A method's name as a string literal ("hbao", "alchemy,vo", "vo.ao") outside the registry, the
method's own pass (app/passes/<name>.py), its shaders and the tests is a branch the registry
should hold: a new method would fall through it quietly. Read from the syntax tree, so prose
in comments and docstrings is free to name them. Three kinds of literal are not branches:
- the parameter table's ``stage=``/``group=`` values (app/params.py: the method's own entries),
- a falloff name (``falloff=`` and app/analysis/reference.py's FALLOFFS, where a truth is named
  for the method that implies it).
"""

from __future__ import annotations

import ast
import math
import re

import pytest

from app import ROOT, params
from app.algorithms import ALGOS, PRIMARY, REGISTRY, lod_views, owners

SCANNED = ("app", "benchmarks")
ALLOWED_FILES = {"app/algorithms.py", "app/analysis/reference.py"}
# Keywords whose string value names a stage, group or falloff rather than a method.
ALLOWED_KEYWORDS = {"app/params.py": {"stage", "group"}, "*": {"falloff"}}


def _own_files(name: str) -> set[str]:
    return {f"app/passes/{name}.py"}


def names_in(text: str, methods=ALGOS) -> bool:
    """True when a string literal's value is nothing but method names: "hbao", "alchemy,vo",
    "vo.ao" (a pass key), " hbao "."""
    parts = [p for p in re.split(r"[,\s]+", text.strip()) if p]
    return bool(parts) and all(p.split(".", 1)[0] in methods for p in parts)


def stray_literals(source: str, rel: str, methods=ALGOS) -> list[str]:
    """``rel:line: 'literal'`` for every string literal in ``source`` that names a method and
    is no allowed keyword's value. Docstrings are prose, so they are skipped."""
    tree = ast.parse(source)
    allowed_kw = ALLOWED_KEYWORDS["*"] | ALLOWED_KEYWORDS.get(rel, set())
    skip: set[int] = set()  # id() of Constant nodes that are allowed
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg in allowed_kw:
            skip.add(id(node.value))
        # ... and a dataclass field of that name's default (Param's ``stage``)
        if isinstance(node, ast.AnnAssign) and getattr(node.target, "id", None) in allowed_kw:
            skip.add(id(node.value))
        body = getattr(node, "body", None)
        if isinstance(node, ast.Module | ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                skip.add(id(body[0].value))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in skip:
            if names_in(node.value, methods):
                out.append(f"{rel}:{node.lineno}: {node.value!r}")
    # (f-strings' literal parts are Constants inside JoinedStr, which ast.walk visits too.)
    return out


def _files():
    for top in SCANNED:
        yield from sorted((ROOT / top).rglob("*.py"))


def test_no_method_name_outside_the_registry():
    allowed = set(ALLOWED_FILES)
    for name in ALGOS:
        allowed |= _own_files(name)
    found = []
    for path in _files():
        rel = path.relative_to(ROOT).as_posix()
        if rel in allowed:
            continue
        found += stray_literals(path.read_text(encoding="utf-8"), rel)
    assert not found, (
        "a method is named outside app/algorithms.py; give its entry a field instead:\n"
        + "\n".join(found)
    )


@pytest.mark.parametrize(
    "code",
    [
        'if algo == "hbao":\n    pass\n',
        'x = {"alchemy": 1}\n',
        'f(default="alchemy,vo,hbao")\n',
        't = times["vo.ao"]\n',
        'y = f"{a}" + "hbao"\n',
        'ALCH = ("alchemy",)\n',
    ],
)
def test_the_checker_finds_a_stray_branch(code):
    """Prove the scan can fail: each of these is a stray method name."""
    assert stray_literals(code, "app/somewhere.py")


@pytest.mark.parametrize(
    "code",
    [
        '"""Alchemy, VO and HBAO: prose in a docstring."""\n',
        "# alchemy in a comment\nx = 1\n",
        'reference_for(pipe, falloff="alchemy")\n',
        'x = "alchemy.frag is Alchemy\'s shader"\n',
    ],
)
def test_the_checker_leaves_prose_and_falloffs_alone(code):
    assert not stray_literals(code, "app/somewhere.py")


def test_the_scan_fails_on_a_stray_branch_in_a_real_module(tmp_path):
    """The whole scan, run over a copy of a real module with one stray branch added."""
    src = (ROOT / "app" / "pipeline.py").read_text(encoding="utf-8")
    assert not stray_literals(src, "app/pipeline.py")
    broken = src + '\n\ndef _stray(algo):\n    return algo == "' + ALGOS[-1] + '"\n'
    assert stray_literals(broken, "app/pipeline.py")


# --- what the entries say ---------------------------------------------------------------------
def test_exactly_one_primary_method():
    assert [a.name for a in REGISTRY.values() if a.primary] == [PRIMARY.name]
    assert PRIMARY.lod_view and PRIMARY.preset and PRIMARY.name in lod_views()


@pytest.mark.parametrize("name", ALGOS)
def test_every_entry_names_real_parameters(name):
    a = REGISTRY[name]
    own = {p.name for p in a.params}
    for field in (*a.tone, a.radius, *a.samples, *(a.lattice or {})):
        assert field in params.BY_NAME, f"{name}: {field} is not in the table"
    assert set(a.samples) <= own and a.gain == a.tone[0]
    if a.max_radius_px is not None:
        assert a.max_radius_px in own or a.max_radius_px in params.BY_NAME
    # Its radius follows r (params.R_FOLLOWERS), or is r itself.
    assert a.radius == "r" or a.radius in params.R_FOLLOWERS
    assert owners(*a.samples) == (name,)


@pytest.mark.parametrize("name", ALGOS)
def test_sample_count_and_budget_agree(name):
    """at_budget(n) spends n samples: sample_count of those settings reads n back."""
    a = REGISTRY[name]
    for n in (4, 8, 16, 24):
        p = params.Params().replace(**a.at_budget(n))
        assert a.sample_count(p) == n, (name, n, a.at_budget(n))


def test_follow_r_covers_every_method_radius_and_scales():
    """Every R_FOLLOWERS entry scales as c·r^n from its table entry (per_r); every method's own
    radius is among them, so a new method cannot forget it."""
    for a in REGISTRY.values():
        assert a.radius == "r" or a.radius in params.R_FOLLOWERS
    one, two = params.follow_r(1.0), params.follow_r(2.0)
    for name in params.R_FOLLOWERS:
        _, n = params.BY_NAME[name].per_r
        assert math.isclose(two[name] / one[name], 2.0**n), name


def test_a_new_method_radius_joins_follow_r_through_its_entry():
    """per_r on a (hypothetical) entry is all it takes: follow_r reads the table."""
    extra = params.Param(name="x_R", symbol="R", label="x", default=1.0, lo=0.0, per_r=(1.0, 1))
    table = params.TABLE + (extra,)
    old = params.TABLE
    try:
        params.TABLE = table
        assert params.follow_r(0.3)["x_R"] == pytest.approx(0.3)
    finally:
        params.TABLE = old


def test_the_registry_is_the_only_list_of_methods():
    """The commands' --algo defaults come from the registry."""
    from app.cli import build_parser

    ap = build_parser()
    sub = next(a for a in ap._actions if a.__class__.__name__ == "_SubParsersAction")
    for cmd in ("bench", "sweep", "errors"):
        act = next(a for a in sub.choices[cmd]._actions if "--algo" in a.option_strings)
        assert act.default == ",".join(ALGOS), cmd
    for cmd in ("render", "tune"):
        act = next(a for a in sub.choices[cmd]._actions if "--algo" in a.option_strings)
        assert act.default == PRIMARY.name


def test_benchmark_ladder_is_the_registry_budget():
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_run", ROOT / "benchmarks" / "run.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    for name in ALGOS:
        assert mod.ladder(name, 8) == REGISTRY[name].at_budget(8)


def test_stability_tables_follow_the_registry():
    from app.analysis.stability import cases, checks

    assert set(checks.TILT_BOUND) == set(ALGOS) == set(cases.HALF_RES_SIZE)
    for name in ALGOS:
        assert checks.TILT_BOUND[name] == REGISTRY[name].tilt_bound


def test_same_millisecond_interpolates_along_each_front():
    """benchmarks/run.py's "what the same millisecond buys": error at a time along a front."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_run", ROOT / "benchmarks" / "run.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    pts = [
        {"time_ms": 1.0, "cal_rmse": 0.10},
        {"time_ms": 3.0, "cal_rmse": 0.06},
        {"time_ms": 2.0, "cal_rmse": 0.20},  # dominated: off the front
    ]
    assert math.isnan(mod.error_at_time(pts, 0.5))
    assert mod.error_at_time(pts, 2.0) == pytest.approx(0.08)
    assert mod.error_at_time(pts, 9.0) == pytest.approx(0.06)
    rows = [{**p, "algo": a, "settings": {}} for a in ALGOS for p in pts]
    got = mod.same_millisecond(rows, "cal_rmse")
    assert set(got) == set(ALGOS)
    assert all(g["time_ms"] == 1.0 and g["errors"][a] == 0.10 for a, g in got.items())
