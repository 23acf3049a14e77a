"""The preset format's JSON Schema and the generated tables of docs/presets.md.

Both come from the one parameter table (:data:`app.params.TABLE`) through the layout of
:mod:`app.presets` (its sections, derived entries and top-level fields):

- :func:`schema` / :func:`schema_text`: the JSON Schema (draft 2020-12) of format version
  :data:`app.presets.VERSION`, committed as :data:`SCHEMA_PATH`.
- :func:`field_table_markdown` and :func:`shipped_table_markdown`: the reader's field table and
  the table of shipped platform profiles, spliced into docs/presets.md between generated-block
  markers (:func:`replace_block`, :func:`doc_with_tables`).

``aostudio preset schema --write`` rewrites both files (app/commands/preset.py) and a test
checks that the committed ones match. This module reads :mod:`app.presets`; the preset module
never imports it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from app import PRESET_DIR
from app.params import BY_NAME, Param, Params
from app.presets import (
    ALGORITHM,
    DERIVED,
    FORMAT,
    JSON_TYPES,
    REQUIRED_TOP,
    SCENE_SCALED,
    SCOPES,
    SECTION_OF,
    SECTIONS,
    VERSION,
    PresetError,
    derived_values,
    load,
    shipped_presets,
)

SCHEMA_PATH = PRESET_DIR / "schema" / f"ao-preset-{VERSION}.schema.json"
SCHEMA_ID = f"urn:alchemy-ao-studio:ao-preset:{VERSION}"


# -- JSON Schema and the reader's field table, both generated from the table -----------------
def field_schema(p: Param) -> dict[str, Any]:
    """One field's schema: its JSON type (:data:`app.presets.JSON_TYPES`, the type the loader
    requires), its range or choices from the table, and annotations (``x-...``)."""
    s: dict[str, Any] = {
        "title": f"{p.symbol}: {p.label}",
        "description": p.doc,
        "type": JSON_TYPES[p.type],
    }
    if p.type is str:
        s["enum"] = list(p.choices)
    elif p.choices:
        s["enum"] = [_num(c, p.type) for c in p.choices]
    elif p.type is not bool:
        if p.step:
            s["multipleOf"] = p.step
        if p.lo is not None:
            s["exclusiveMinimum" if p.lo_open else "minimum"] = _num(p.lo, p.type)
        if p.hi is not None:
            s["maximum"] = _num(p.hi, p.type)
    s["default"] = p.default
    s["x-symbol"] = p.symbol
    s["x-unit"] = p.unit
    s["x-group"] = p.group
    s["x-shader"] = "define" if p.kind == "define" else "uniform"
    if p.name in SCENE_SCALED:
        s["x-scene-scaled"] = True
    return s


def _num(x: float, t: type) -> int | float:
    return int(x) if t is int or float(x).is_integer() else float(x)


def schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of format version :data:`app.presets.VERSION`.

    It checks types, ranges and required fields. Two rules it cannot state are checked by the
    loader and documented: max_bands ≤ s, and derived values equal to what they derive from."""
    text = {"type": "string"}
    sections = {}
    for sec, names in SECTIONS.items():
        sections[sec] = {
            "type": "object",
            "additionalProperties": False,
            "properties": {n: field_schema(BY_NAME[n]) for n in names},
        }
    derived = {
        "type": "object",
        "description": "Computed by the tool from the fields named in each entry; a reader may "
        "use them instead of recomputing.",
        "additionalProperties": False,
        "properties": {
            d.name: {**d.schema, "description": d.doc, "x-from": list(d.inputs)} for d in DERIVED
        },
    }
    engine_then: dict[str, Any] = {
        "required": [*SECTIONS, "derived"],
        "properties": {sec: {"required": list(names)} for sec, names in SECTIONS.items()},
    }
    engine_then["properties"]["derived"] = {"required": [d.name for d in DERIVED]}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": SCHEMA_ID,
        "title": f"Alchemy AO preset, format version {VERSION}",
        "description": "Parameters of the Alchemy screen-space ambient obscurance estimator "
        "(McGuire et al., HPG 2011) for a game engine. Spec: docs/presets.md. Generated from "
        "app/params.py by `aostudio preset schema --write`; do not edit by hand.",
        "type": "object",
        "additionalProperties": False,
        "required": list(REQUIRED_TOP),
        "properties": {
            "format": {"const": FORMAT},
            "version": {"const": VERSION},
            "scope": {
                "enum": list(SCOPES),
                "description": "engine: every field present and resolved; profile: any subset, "
                "layered over the scene's r, sigma, epsilon and the defaults.",
            },
            "name": text,
            "source": {**text, "description": "Where the numbers come from."},
            "comment": text,
            "generator": {
                "type": "object",
                "additionalProperties": False,
                "required": ["tool", "version"],
                "properties": {"tool": text, "version": text},
                "description": "Written by the tool; marks a file it may overwrite.",
            },
            "algorithm": {
                "type": "object",
                "additionalProperties": False,
                "required": ["name", "version"],
                "properties": {
                    "name": {"const": ALGORITHM["name"]},
                    "version": {"const": ALGORITHM["version"]},
                    "paper": text,
                },
            },
            **sections,
            "derived": derived,
            "extensions": {
                "type": "object",
                "description": "Free engine-specific data, kept on re-export, never read by "
                "the tool. Use namespaced keys (com.example.thing).",
            },
        },
        "allOf": [{"if": {"properties": {"scope": {"const": "engine"}}}, "then": engine_then}],
    }


def schema_text() -> str:
    return json.dumps(schema(), indent=2, ensure_ascii=False) + "\n"


def _range(p: Param) -> str:
    if p.type is bool:
        return "true, false"
    if p.type is str:
        return ", ".join(f"`{c}`" for c in p.choices)
    lo = "−∞" if p.lo is None else f"{p.lo:g}"
    hi = "∞" if p.hi is None else f"{p.hi:g}"
    kind = "integer " if p.type is int else ""
    return f"{kind}{'(' if p.lo_open else '['}{lo}, {hi}]"


def _default(p: Param) -> str:
    d = json.dumps(p.default)
    if p.name in SCENE_SCALED:
        d += " (scene-scaled)"
    return f"`{d}`"


def field_table_markdown() -> str:
    """The reader's field table (docs/presets.md), from the parameter table."""
    esc = str.maketrans({"|": "\\|"})
    rows = [
        "| JSON path | Symbol | Meaning | Unit | Range | Default | Set by | Shader |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for sec, names in SECTIONS.items():
        for n in names:
            p = BY_NAME[n]
            shader = "define (recompile)" if p.kind == "define" else "uniform"
            rows.append(
                f"| `{sec}.{n}` | {p.symbol} | **{p.label}.** {p.doc.translate(esc)} | "
                f"{p.unit or '—'} | {_range(p)} | {_default(p)} | {p.group} | {shader} |"
            )
    rows += ["", "| JSON path | Meaning | From |", "|---|---|---|"]
    for d in DERIVED:
        src = ", ".join(f"`{SECTION_OF[n]}.{n}`" for n in d.inputs)
        rows.append(f"| `derived.{d.name}` | {d.doc.translate(esc)} | {src} |")
    return "\n".join(rows) + "\n"


def shipped_table_markdown(paths: list[Path] | None = None) -> str:
    """The doc's table of shipped presets, read from the files themselves."""
    rows = [
        "| File | Name | Samples/band × bands = s | LOD | Filter width (R) | Notes |",
        "|---|---|---|---|---|---|",
    ]
    for path in shipped_presets() if paths is None else paths:
        p = load(path)
        v = {**Params(p.values)}
        d = derived_values(v)
        rows.append(
            f"| [`{path.name}`](../presets/{path.name}) | {p.name} | "
            f"{d['samples_per_band']} × {v['max_bands']} = {v['s']} | "
            f"{'on' if v['lod'] else 'off'} | {d['filter_width']} ({v['filter_radius']}) | "
            f"{p.comment} |"
        )
    return "\n".join(rows) + "\n"


def _marker(tag: str, end: bool = False) -> str:
    if end:
        return f"<!-- {tag}:end -->"
    return f"<!-- {tag}:begin (generated by `aostudio preset schema --write`) -->"


def replace_block(text: str, tag: str, body: str) -> str:
    """``text`` with the part between the ``tag`` markers replaced by ``body``."""
    begin, end = _marker(tag), _marker(tag, end=True)
    head, sep, rest = text.partition(begin)
    _, sep2, tail = rest.partition(end)
    if not sep or not sep2:
        raise PresetError(f"the markers {begin!r} … {end!r} are missing")
    return f"{head}{begin}\n{body}{end}{tail}"


def doc_with_tables(doc_text: str) -> str:
    """docs/presets.md with its generated tables (fields, shipped presets) brought up to date."""
    doc_text = replace_block(doc_text, "fields", field_table_markdown())
    return replace_block(doc_text, "presets", shipped_table_markdown())
