"""aostudio preset: validate, export, diff presets, and regenerate the schema and the doc table.

aostudio preset validate FILE...
aostudio preset export [--from FILE] [--set NAME=VALUE ...] [--scene SCENE] [--profile]
                       [--name TEXT] [--source TEXT] [--comment TEXT] --out FILE [--force]
aostudio preset diff A B
aostudio preset schema [--write | --check]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from app import ROOT
from app import preset_schema as S
from app import presets as P
from app.params import (
    BY_NAME,
    R_FRACTION,
    ParamError,
    Params,
    layered,
    over,
    parse_assignments,
    resolve_aliases,
)

DOC_PATH = ROOT / "docs" / "presets.md"


def register(subparsers) -> None:
    top = subparsers.add_parser(
        "preset",
        help="validate, export and compare preset files (the JSON the engine reads)",
        description="Preset files: see docs/presets.md.",
    )
    sub = top.add_subparsers(dest="preset_command")
    top.set_defaults(func=lambda _a: (top.print_help(), 2)[1])

    v = sub.add_parser("validate", help="check preset files; exit 1 if any is invalid")
    v.add_argument("files", nargs="+", type=Path, metavar="FILE")
    v.set_defaults(func=cmd_validate)

    e = sub.add_parser(
        "export",
        help="write a preset: an engine preset (every field, resolved) or a --profile",
        description="Precedence: table defaults < the scene's r, sigma, epsilon (--scene) < "
        "--from < --set. Refuses to replace a file the tool did not write, or a read-only one, "
        "unless --force; keeps the old file as a numbered backup FILE.N.bak.",
    )
    e.add_argument("--from", dest="src", type=Path, metavar="FILE", help="preset to start from")
    e.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="set a parameter by its paper symbol (repeatable); samples_per_band is accepted",
    )
    e.add_argument(
        "--scene",
        type=Path,
        metavar="SCENE",
        help="glTF scene whose size gives r, sigma, epsilon when they are not set",
    )
    e.add_argument(
        "--profile",
        action="store_true",
        help="write a platform profile: every field except the scene-scaled r, sigma, epsilon "
        "(unless --from/--set give them)",
    )
    e.add_argument("--name", help="the preset's name")
    e.add_argument("--source", help="where the numbers come from")
    e.add_argument("--comment", help="free text")
    e.add_argument("--out", type=Path, required=True, metavar="FILE", help="preset to write")
    e.add_argument(
        "--force",
        action="store_true",
        help="replace a file the tool did not write, or a read-only one",
    )
    e.set_defaults(func=cmd_export)

    d = sub.add_parser("diff", help="show the fields where two presets differ (exit 1 if any)")
    d.add_argument("a", type=Path, metavar="A")
    d.add_argument("b", type=Path, metavar="B")
    d.set_defaults(func=cmd_diff)

    s = sub.add_parser(
        "schema",
        help="print the JSON Schema; --write regenerates the schema file and the doc's table",
    )
    g = s.add_mutually_exclusive_group()
    g.add_argument(
        "--write",
        action="store_true",
        help=f"rewrite {S.SCHEMA_PATH.relative_to(ROOT)} and the field table in "
        f"{DOC_PATH.relative_to(ROOT)}",
    )
    g.add_argument("--check", action="store_true", help="exit 1 if either is out of date")
    s.set_defaults(func=cmd_schema)


def _summary(preset: P.Preset) -> str:
    v = preset.values
    bits = [preset.scope, f"{len(v)} fields"]
    if preset.name:
        bits.insert(0, repr(preset.name))
    if "s" in v and "max_bands" in v:
        spb = P.derived_values(v)["samples_per_band"]
        bits.append(f"s = {v['s']} = {spb} × {v['max_bands']} band(s)")
    if "filter_radius" in v:
        bits.append(f"filter {2 * v['filter_radius'] + 1} taps")
    return ", ".join(bits)


def cmd_validate(args) -> int:
    bad = 0
    for path in args.files:
        try:
            preset = P.load(path)
        except P.PresetError as exc:
            print(f"{exc}", file=sys.stderr)
            bad += 1
            continue
        for note in preset.notices:
            print(f"notice: {note}", file=sys.stderr)
        print(f"{path}: ok ({_summary(preset)})")
    if bad:
        print(f"{bad} of {len(args.files)} preset(s) invalid", file=sys.stderr)
    return 1 if bad else 0


def _scene_diagonal(path: Path) -> float:
    from app.scene import load_scene

    return load_scene(path).diagonal


def export_document(
    src: Path | None = None,
    assignments: list[str] = (),
    scene: Path | None = None,
    profile: bool = False,
    name: str | None = None,
    source: str | None = None,
    comment: str | None = None,
    say=lambda text: print(text, file=sys.stderr),
) -> dict:
    """The document ``preset export`` writes. Precedence: table defaults < the scene's
    r, σ, ε < ``src`` < ``assignments`` (NAME=VALUE); notices go to ``say``."""
    base: P.Preset | None = None
    given: dict = {}
    if src is not None:
        base = P.load(src)
        for note in base.notices:
            say(f"notice: {note}")
        given.update(base.values)
    sets = parse_assignments(assignments)
    for key in sets:
        if key in P.TOOL_STATE:
            say(f"notice: --set {key}: tool state (kept in workspaces), not a preset field")
    try:
        Params({**given, **sets})  # check --set against what it lands on
    except ParamError as exc:
        raise P.PresetError(f"--set: {exc}") from None
    if "samples_per_band" in sets:
        sets = resolve_aliases(sets, {**Params(given), **sets})
    given.update(sets)

    origin = []
    if base is not None:
        origin.append(base.source or f"from {src}")
    if assignments:
        origin.append(" ".join(f"--set {a}" for a in assignments))
    unset = [n for n in P.SCENE_SCALED if n not in given]
    scope = "profile" if profile else "engine"
    params = Params(given)
    if unset and scope == "engine":
        # The one layering (app.params.layered): what is unset follows r, and r, when unset
        # too, comes from the scene; with no scene, from the table's metre-scale r = 1 m.
        followers = [n for n in unset if n != "r"]
        if scene is not None:
            diagonal = _scene_diagonal(scene)
            params = layered(diagonal, given)
            if "r" in unset:
                origin.append(
                    f"r = {params.r:.4g} m ({100 * R_FRACTION:g} % of the {diagonal:.4g} m "
                    f"diagonal of {scene})"
                )
        elif "r" in unset:
            params = over(Params(), given)
            how = ", ".join(f"{n} = {params[n]:g}" for n in unset)
            say(
                f"notice: {', '.join(unset)} not set: using the table defaults ({how}; "
                "metre-scale values). Pass --scene SCENE to scale them to a scene, or "
                "--set them."
            )
            origin.append(f"{', '.join(unset)}: table defaults")
            followers = []
        else:
            params = over(Params(), given)
        if followers:
            origin.append(f"{', '.join(followers)} follow r = {params.r:.4g} m")
    if scope == "engine":
        values = {n: params[n] for n in P.EXPORTED}
    else:
        values = {n: params[n] for n in P.EXPORTED if n not in P.SCENE_SCALED or n in given}
    keep = base or P.Preset(values={})
    return P.document(
        values,
        scope,
        name=name if name is not None else keep.name,
        source=source if source is not None else "; ".join(o.rstrip(". ") for o in origin),
        comment=comment if comment is not None else keep.comment,
        extensions=keep.extensions,
    )


def cmd_export(args) -> int:
    from app.fileio import check_output

    check_output(args.out, "--out")
    doc = export_document(
        args.src,
        args.set,
        args.scene,
        args.profile,
        args.name if args.name is not None else None,
        args.source,
        args.comment,
    )
    if "name" not in doc:
        doc["name"] = args.out.stem
    saved = P.save(doc, args.out, force=args.force)
    kept = f"; the previous file is kept as {saved.backup}" if saved.backup else ""
    scope = doc["scope"]
    print(f"{saved.path}: wrote a{'n' if scope == 'engine' else ''} {scope} preset{kept}")
    return 0


# A diff line shows at most this many characters of one value (a 50 MB comment is elided).
DIFF_WIDTH = 120


def elide(text: str, width: int = DIFF_WIDTH) -> str:
    """``text`` cut to about ``width`` characters, saying how long it was."""
    if len(text) <= width:
        return text
    keep = max(8, width - 40)
    return f"{text[: keep - 12]}…{text[-12:]} ({len(text):,} characters)"


def _json_short(value) -> str:
    """JSON of ``value`` for a diff line; a long string is cut before it is encoded (no 50 MB
    line is built), with its real length."""
    if isinstance(value, str) and len(value) > DIFF_WIDTH:
        head = json.dumps(value[: DIFF_WIDTH - 40], ensure_ascii=False)[:-1]
        tail = json.dumps(value[-12:], ensure_ascii=False)[1:]
        return f"{head}…{tail} ({len(value):,} characters)"
    return elide(json.dumps(value, ensure_ascii=False))


def _fmt(name: str, value) -> str:
    if value is None:
        return "(not set)"
    unit = BY_NAME[name].unit if name in BY_NAME else ""
    text = _json_short(value)
    return f"{text} {unit}" if unit and not isinstance(value, bool | str) else text


def cmd_diff(args) -> int:
    a, b = P.load(args.a), P.load(args.b)
    for note in a.notices + b.notices:
        print(f"notice: {note}", file=sys.stderr)
    rows = []
    for name in P.EXPORTED:
        va, vb = a.values.get(name), b.values.get(name)
        if va != vb or type(va) is not type(vb):
            p = BY_NAME[name]
            path = f"{P.SECTION_OF[name]}.{name}"
            rows.append(f"{path:24s} {p.symbol:9s} {_fmt(name, va)}  →  {_fmt(name, vb)}")
    meta = []
    for key in ("scope", "name", "source", "comment", "extensions"):
        va, vb = getattr(a, key), getattr(b, key)
        if va != vb:
            meta.append(f"{key:24s} {_json_short(va)}  →  {_json_short(vb)}")
    print(f"--- {args.a}\n+++ {args.b}")
    for line in rows:
        print(line)
    if meta:
        print("metadata:" if rows else "same parameters; metadata:")
        for line in meta:
            print(f"  {line}")
    elif not rows:
        print("same parameters")
    return 1 if rows else 0


EXAMPLE_ARGS = ("--set", "r=0.5", "--set", "sigma=0.5", "--set", "epsilon=2.5e-6")


def example_document() -> dict:
    """The engine preset shown in docs/presets.md: ``preset export --from
    presets/geforce580-high.json`` with :data:`EXAMPLE_ARGS` (r, σ, ε set)."""
    sets = [a for a in EXAMPLE_ARGS if a != "--set"]
    return export_document(P.PRESET_DIR / "geforce580-high.json", sets, say=lambda _t: None)


def generated_files() -> dict[Path, str]:
    """What ``preset schema --write`` writes: the schema file and docs/presets.md."""
    doc = S.doc_with_tables(DOC_PATH.read_text(encoding="utf-8"))
    example = "```json\n" + P.dumps(example_document()) + "```\n"
    doc = S.replace_block(doc, "example", example)
    return {S.SCHEMA_PATH: S.schema_text(), DOC_PATH: doc}


def cmd_schema(args) -> int:
    if not (args.write or args.check):
        sys.stdout.write(S.schema_text())
        return 0
    stale = []
    for path, text in generated_files().items():
        old = path.read_text(encoding="utf-8") if path.exists() else None
        if old == text:
            continue
        stale.append(path)
        if args.write:
            path.parent.mkdir(parents=True, exist_ok=True)
            P.atomic_write_bytes(path, text.encode("utf-8"))
            print(f"{path.relative_to(ROOT)}: updated")
    if args.check and stale:
        for path in stale:
            print(f"{path.relative_to(ROOT)}: out of date", file=sys.stderr)
        print("run: aostudio preset schema --write", file=sys.stderr)
        return 1
    if not stale:
        print("schema and doc table are up to date")
    return 0
