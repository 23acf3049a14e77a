"""Preset files: the JSON that the game engine reads, ⇄ parameter values from the one table.

A preset (format ``alchemy-ao-preset``, version 2; docs/presets.md is the reader's spec)::

    {"format": "alchemy-ao-preset", "version": 2, "scope": "engine",
     "name": "...", "source": "where the numbers come from", "comment": "...",
     "generator": {"tool": "alchemy-ao-studio", "version": "0.1.0"},
     "algorithm": {"name": "alchemy-ao", "version": 1, "paper": "..."},
     "ao": {"r": 0.5, "sigma": 0.5, "k": 1.0, ...}, "lod": {...}, "gbuffer": {...},
     "filter": {...}, "derived": {...}, "extensions": {...}}

- Names, units, ranges, defaults and the section each field sits in come from
  :data:`app.params.TABLE` (``Param.section``); this module derives the layout
  (:data:`SECTIONS`) from it. The JSON Schema and the field table in docs/presets.md are
  generated from the same table by :mod:`app.preset_schema`; ``aostudio preset schema
  --write`` rewrites both and a test checks that the committed files match.
- ``scope``: ``"engine"`` files hold every field, resolved (what ``aostudio preset export``
  writes and what an engine reads); ``"profile"`` files hold any subset and are layered over
  the scene's r, σ, ε and the table's defaults (the shipped platform profiles).
- ``derived`` holds numbers computed from the others by the passes' own functions (samples per
  band, spiral turns τ, filter taps and weights), so an engine needs none of our code.
- Unknown fields are refused; ``extensions`` is the one free object, kept but never read.
- Version 1 (``{"params": {flat}}``) is migrated with a notice; newer versions are refused.
- Every error is a :class:`PresetError` naming the file, the JSON path, the value and what is
  allowed: ``presets/x.json: ao.r = -1: must be a number in (0, 1e+06] (m)``.
- Saving (:func:`save`) writes a temporary file in the same folder, fsyncs and renames; it
  refuses to replace a file the tool did not write (no ``generator`` field of ours), or a
  read-only one, unless ``force``, and keeps the previous file as a numbered backup
  ``NAME.N.bak`` (a new one each save; any other file is never overwritten, and only backups
  of files the tool wrote are pruned, to the last :data:`KEEP_BACKUPS`).

Tool state (scene, camera, window, view) is not in a preset: it lives in a workspace file
(``*.aoworkspace.json``, :mod:`app.workspace`), which embeds an engine preset read by this
module. This module imports neither :mod:`app.workspace` nor :mod:`app.preset_schema`.
"""

from __future__ import annotations

import codecs
import json
import math
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from glob import escape as glob_escape
from pathlib import Path
from typing import Any

from app import PRESET_DIR
from app.derived import band_sample_counts, gauss_weights, samples_per_band, spiral_turns
from app.fileio import InputError, OutputError, atomic_write_bytes, read_limited
from app.params import (
    ALIASES,
    BY_NAME,
    MAX_BANDS,
    SAMPLES_PER_BAND,
    TABLE,
    Param,
    ParamError,
    Params,
    over,
    resolve_aliases,
    scene_defaults,
)

FORMAT = "alchemy-ao-preset"
VERSION = 2
TOOL = "alchemy-ao-studio"
SCOPES = ("engine", "profile")
BACKUP_SUFFIX = ".bak"
# Numbered backups NAME.1.bak, NAME.2.bak…: a save never overwrites one, and only the oldest
# of those holding a file the tool wrote are removed beyond this many.
KEEP_BACKUPS = 5

# The estimator these numbers are for. Bump ``version`` when the shaders' maths changes so that
# a parameter means something else; a reader refuses a newer one.
ALGORITHM = {
    "name": "alchemy-ao",
    "version": 1,
    "paper": "M. McGuire, B. Osman, M. Bukowski, P. Hennessy: The Alchemy Screen-Space Ambient "
    "Obscurance Algorithm, HPG 2011",
}

# The file's layout, from the table's ``section`` of each entry: sections in the order of their
# first entry, fields in table order. Every entry of the stages that make the Alchemy AO image
# (ENGINE_STAGES) has a section; the rest of the table (section None: the view's albedo, the VO
# and HBAO comparison methods) is tool state, kept in workspaces, never in the engine's file.
# r's stage is the estimator's.
ENGINE_STAGES = ("gbuffer", BY_NAME["r"].stage, "noise", "bilateral", "upsample")


def _layout() -> dict[str, tuple[str, ...]]:
    out: dict[str, list[str]] = {}
    for p in TABLE:
        if p.section is not None:
            out.setdefault(p.section, []).append(p.name)
    return {sec: tuple(names) for sec, names in out.items()}


SECTIONS: dict[str, tuple[str, ...]] = _layout()
SECTION_OF = {name: sec for sec, names in SECTIONS.items() for name in names}
EXPORTED = tuple(SECTION_OF)
TOOL_STATE = tuple(p.name for p in TABLE if p.section is None)
# The scene-scaled entries (r, σ, ε): a profile leaves them to the scene unless it sets them.
SCENE_SCALED = tuple(n for n in scene_defaults(1.0) if n in SECTION_OF)
TEXT_FIELDS = ("name", "source", "comment")
TOP_ORDER = (
    "format",
    "version",
    "scope",
    *TEXT_FIELDS,
    "generator",
    "algorithm",
    *SECTIONS,
    "derived",
    "extensions",
)
REQUIRED_TOP = ("format", "version", "scope", "algorithm")
# The JSON type of a field of each table type: what the loader requires of its value (no "1.5"
# strings for numbers, :func:`field_value`) and what the schema states (app/preset_schema.py).
JSON_TYPES = {bool: "boolean", str: "string", int: "integer", float: "number"}


class PresetError(ValueError):
    """A preset or workspace file that cannot be read or written; the message says where/why."""


class OverwriteRefused(PresetError):
    """Saving would replace a file the tool did not write: confirm (GUI) or --force (CLI)."""

    def __init__(self, message: str, path: Path):
        super().__init__(message)
        self.path = path


# -- derived numbers ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Derived:
    name: str
    inputs: tuple[str, ...]
    compute: Callable[[Mapping[str, Any]], Any]
    schema: dict
    doc: str


def _band_samples(v):
    return band_sample_counts(v["s"], v["max_bands"])


def _spiral_turns(v):
    return [spiral_turns(n) for n in _band_samples(v)]


def _gauss(v):
    return gauss_weights(v["filter_radius"])


_INT_LIST = {"type": "array", "minItems": 1, "maxItems": MAX_BANDS}
DERIVED: tuple[Derived, ...] = (
    Derived(
        "samples_per_band",
        ("s", "max_bands"),
        lambda v: samples_per_band(v["s"], v["max_bands"]),
        {"type": "integer", "minimum": 1, "maximum": BY_NAME["s"].hi},
        'ceil(s / B): the talk\'s "samples/band".',
    ),
    Derived(
        "band_samples",
        ("s", "max_bands"),
        _band_samples,
        {**_INT_LIST, "items": {"type": "integer", "minimum": 1, "maximum": BY_NAME["s"].hi}},
        "n_b = min(s, b·samples_per_band) taps when b = 1..B bands are evaluated.",
    ),
    Derived(
        "spiral_turns",
        ("s", "max_bands"),
        _spiral_turns,
        {**_INT_LIST, "items": {"type": "integer", "minimum": 1}},
        "τ for each n_b: alchemy.frag's u_spiral[b − 1] turns by Δ = 2π·τ/n_b per tap.",
    ),
    Derived(
        "filter_width",
        ("filter_radius",),
        lambda v: 2 * v["filter_radius"] + 1,
        {"type": "integer", "minimum": 1, "maximum": 2 * BY_NAME["filter_radius"].hi + 1},
        '2R + 1 taps per pass: the talk\'s "filter pixel width" (at step h = 1).',
    ),
    Derived(
        "filter_gauss",
        ("filter_radius",),
        _gauss,
        {
            "type": "array",
            "minItems": 1,
            "maxItems": BY_NAME["filter_radius"].hi + 1,
            "items": {"type": "number", "minimum": 0, "maximum": 1},
        },
        "Normalised spatial weights g_s(t), t = 0..R (the define FILTER_GAUSS, float[R + 1]).",
    ),
)
DERIVED_BY_NAME = {d.name: d for d in DERIVED}


def derived_values(values: Mapping[str, Any]) -> dict[str, Any]:
    """Every derived entry whose inputs are in ``values``."""
    return {d.name: d.compute(values) for d in DERIVED if all(n in values for n in d.inputs)}


# -- the preset in memory ----------------------------------------------------------------------
@dataclass(frozen=True)
class Preset:
    """A preset as read: ``values`` maps table names to checked values (every exported entry
    for ``scope == "engine"``, a subset for a profile). ``notices`` are migration messages."""

    values: dict[str, Any]
    scope: str = "profile"
    name: str = ""
    source: str = ""
    comment: str = ""
    extensions: dict[str, Any] = field(default_factory=dict)
    generator: dict[str, str] | None = None
    notices: tuple[str, ...] = ()
    path: Path | None = None

    def params(self, base: Mapping[str, Any] | None = None) -> Params:
        """The table's defaults < ``base`` (e.g. the scene's r, σ, ε) < this preset; a preset
        that sets r but not σ or ε moves them with r (:func:`app.params.over`)."""
        return over(base or {}, self.values)


def generator() -> dict[str, str]:
    try:
        from importlib.metadata import version

        v = version(TOOL)
    except Exception:  # not installed: a checkout's pyproject.toml says
        import tomllib

        from app import ROOT

        try:
            v = tomllib.loads((ROOT / "pyproject.toml").read_text("utf-8"))["project"]["version"]
        except (OSError, KeyError, ValueError):
            v = "0+unknown"
    return {"tool": TOOL, "version": v}


def document(
    values: Mapping[str, Any],
    scope: str = "engine",
    *,
    name: str = "",
    source: str = "",
    comment: str = "",
    extensions: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The JSON object for ``values``. ``engine``: ``values`` must be complete (a Params);
    ``profile``: only the entries given are written. Tool-only entries are left out."""
    if scope not in SCOPES:
        raise PresetError(f"scope = {scope!r}: must be one of {', '.join(SCOPES)}")
    if scope == "engine":
        missing = [n for n in EXPORTED if n not in values]
        if missing:
            raise PresetError(f"an engine preset needs every field; missing {missing}")
    checked = {}
    for key, value in values.items():
        if key in TOOL_STATE:
            continue
        if key not in SECTION_OF:
            raise PresetError(f"{key!r} is not a preset field; valid: {', '.join(EXPORTED)}")
        try:
            checked[key] = BY_NAME[key].coerce(value, where=f"{SECTION_OF[key]}.")
        except ParamError as exc:
            raise PresetError(str(exc)) from None
    try:
        Params(checked)
    except ParamError as exc:
        raise PresetError(str(exc)) from None
    doc: dict[str, Any] = {"format": FORMAT, "version": VERSION, "scope": scope}
    for key, text in (("name", name), ("source", source), ("comment", comment)):
        if text:
            doc[key] = text
    doc["generator"] = generator()
    doc["algorithm"] = dict(ALGORITHM)
    for sec, names in SECTIONS.items():
        part = {n: checked[n] for n in names if n in checked}
        if part:
            doc[sec] = part
    derived = derived_values(checked)
    if derived:
        doc["derived"] = derived
    if extensions:
        doc["extensions"] = dict(extensions)
    return doc


def preset_document(preset: Preset, **overrides) -> dict[str, Any]:
    """The document that writes ``preset`` back (metadata and extensions kept)."""
    kw = dict(
        scope=preset.scope,
        name=preset.name,
        source=preset.source,
        comment=preset.comment,
        extensions=preset.extensions,
    )
    kw.update(overrides)
    return document(preset.values, **kw)


def dumps(doc: Mapping[str, Any]) -> str:
    """JSON text: UTF-8-ready, 2-space indent, keys in the documented order, newline at end."""
    ordered = {k: doc[k] for k in TOP_ORDER if k in doc}
    ordered.update({k: v for k, v in doc.items() if k not in ordered})
    try:
        text = format_json(ordered) + "\n"
        text.encode("utf-8")
    except (ValueError, TypeError, RecursionError, UnicodeEncodeError) as exc:
        raise PresetError(f"cannot write this preset as JSON: {exc}") from None
    return text


def format_json(value: Any, indent: str = "") -> str:
    """JSON with 2-space indent, but arrays of plain numbers/strings on one line."""
    inner = indent + "  "

    def scalar(v: Any) -> str:
        return json.dumps(v, ensure_ascii=False, allow_nan=False)

    if isinstance(value, dict):
        if not value:
            return "{}"
        items = [f"{inner}{scalar(str(k))}: {format_json(v, inner)}" for k, v in value.items()]
        return "{\n" + ",\n".join(items) + "\n" + indent + "}"
    if isinstance(value, list | tuple):
        if all(not isinstance(v, dict | list | tuple) for v in value):
            return "[" + ", ".join(scalar(v) for v in value) + "]"
        items = [inner + format_json(v, inner) for v in value]
        return "[\n" + ",\n".join(items) + "\n" + indent + "]"
    return scalar(value)


# -- reading -----------------------------------------------------------------------------------
class _Refused(ValueError):
    """Raised inside json.loads hooks; the message is shown as is."""


def _no_constants(name: str):
    raise _Refused(f"{name} is not valid JSON; write a finite number")


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise _Refused(f"the number {text[:24]} is too large for a 64-bit float")
    return value


def _checked_int(text: str) -> int:
    try:
        value = int(text)
        float(value)
    except (ValueError, OverflowError):
        raise _Refused(
            f"the integer {text[:24]}… ({len(text)} digits) is too large for a 64-bit float"
        ) from None
    return value


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise _Refused(f'duplicate key "{key}" in one object; keep one')
        out[key] = value
    return out


def _show(value: Any) -> str:
    """A JSON value as the user wrote it, shortened."""
    try:
        text = json.dumps(value, ensure_ascii=False, allow_nan=True)
    except (ValueError, TypeError, RecursionError):
        text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _json_type(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true/false"
    if isinstance(value, int | float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return "an array"
    return "an object"


def decode_json(data: bytes | str, where: str) -> Any:
    """Bytes → JSON value with the rules of docs/presets.md (UTF-8, a UTF-8 BOM is skipped, no
    NaN/Infinity, finite 64-bit numbers, no duplicate keys). Raises PresetError."""
    if isinstance(data, bytes):
        for bom, enc in (
            (codecs.BOM_UTF32_LE, "UTF-32"),
            (codecs.BOM_UTF32_BE, "UTF-32"),
            (codecs.BOM_UTF16_LE, "UTF-16"),
            (codecs.BOM_UTF16_BE, "UTF-16"),
        ):
            if data.startswith(bom):
                raise PresetError(f"{where}: the file is {enc} text; save it as UTF-8")
        if data.startswith(codecs.BOM_UTF8):
            data = data[len(codecs.BOM_UTF8) :]
        if b"\x00" in data[:4]:
            raise PresetError(
                f"{where}: the file has NUL bytes (UTF-16 or UTF-32 text?); save it as UTF-8"
            )
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError as exc:
            bad = data[exc.start]
            raise PresetError(
                f"{where}: not UTF-8 text (byte 0x{bad:02x} at offset {exc.start}; Latin-1 or "
                "Windows-1252?); save the file as UTF-8"
            ) from None
    else:
        text = data.removeprefix("\ufeff")
    try:
        return json.loads(
            text,
            parse_constant=_no_constants,
            parse_float=_finite_float,
            parse_int=_checked_int,
            object_pairs_hook=_unique_keys,
        )
    except _Refused as exc:
        raise PresetError(f"{where}: {exc}") from None
    except json.JSONDecodeError as exc:
        # json's "Unterminated string starting at", "Invalid control character at": the
        # position follows.
        msg = exc.msg.removesuffix(" at").removesuffix(" starting")
        raise PresetError(
            f"{where}: not valid JSON: {msg} at line {exc.lineno} column {exc.colno}"
        ) from None
    except RecursionError:
        raise PresetError(f"{where}: not a preset: the JSON is nested too deeply") from None
    except ValueError as exc:  # e.g. a control character in a string
        raise PresetError(f"{where}: not valid JSON: {exc}") from None


def _text(value: Any, path: str, where: str) -> str:
    if not isinstance(value, str):
        raise PresetError(f"{where}: {path} = {_show(value)}: must be a string")
    try:
        value.encode("utf-8")
    except UnicodeEncodeError:
        raise PresetError(
            f"{where}: {path}: contains an unpaired UTF-16 surrogate escape; remove it"
        ) from None
    return value


def _object(value: Any, path: str, where: str, what: str = "") -> dict:
    if not isinstance(value, dict):
        hint = f" of {what}" if what else ""
        raise PresetError(
            f"{where}: {path} = {_show(value)}: must be a JSON object{hint}, not "
            f"{_json_type(value)}"
        )
    return value


def _only(obj: Mapping, allowed, path: str, where: str) -> None:
    unknown = [k for k in obj if k not in allowed]
    if unknown:
        at = f"{path}." if path else ""
        raise PresetError(
            f"{where}: unknown field {at}{unknown[0]}; allowed here: {', '.join(allowed)}"
            + ("" if path else ' (put engine-specific data under "extensions")')
        )


def json_type_ok(json_type: str, value: Any) -> bool:
    """JSON Schema's ``type`` keyword for a decoded value: "integer" is a number with no
    fraction (1.0 too), and true/false is no number."""
    if json_type == "boolean":
        return isinstance(value, bool)
    if json_type == "string":
        return isinstance(value, str)
    if isinstance(value, bool):
        return False
    if json_type == "integer":
        return isinstance(value, int) or (isinstance(value, float) and value.is_integer())
    if json_type == "number":
        return isinstance(value, int | float)
    raise ValueError(f"json_type_ok: unsupported type {json_type!r}")


def field_value(param: Param, value: Any, path: str, where: str) -> Any:
    """One JSON value for a table entry: the JSON type the schema states for it
    (:data:`JSON_TYPES`: no "1.5" strings for numbers), then the table's range check
    (:meth:`app.params.Param.coerce`, the one that ``--set`` uses too)."""
    if not json_type_ok(JSON_TYPES[param.type], value):
        raise PresetError(
            f"{where}: {path} = {_show(value)}: must be {param.range_text()}, not "
            f"{_json_type(value)}"
        )
    try:
        return param.coerce(value, where=path[: -len(param.name)])
    except ParamError as exc:
        raise PresetError(f"{where}: {exc}") from None
    except OverflowError:
        raise PresetError(f"{where}: {path} = {_show(value)}: too large") from None


def _check_json(value: Any, path: str, where: str) -> Any:
    try:
        json.dumps(value, ensure_ascii=False, allow_nan=False).encode("utf-8")
    except (ValueError, TypeError, RecursionError, UnicodeEncodeError) as exc:
        raise PresetError(f"{where}: {path}: cannot be written back as JSON ({exc})") from None
    return value


def _check_version(doc: dict, where: str) -> int:
    if "format" not in doc:
        raise PresetError(
            f'{where}: not an Alchemy AO preset: no "format" field (expected "format": "{FORMAT}")'
        )
    if doc["format"] != FORMAT:
        raise PresetError(f'{where}: format = {_show(doc["format"])}: expected "{FORMAT}"')
    if "version" not in doc:
        raise PresetError(f'{where}: no "version" field; add "version": {VERSION}')
    version = doc["version"]
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise PresetError(f"{where}: version = {_show(version)}: must be a positive integer")
    if version > VERSION:
        raise PresetError(
            f"{where}: format version {version} is newer than this tool reads (1..{VERSION}); "
            "update Alchemy AO Studio"
        )
    return version


def parse(data: bytes | str, where: str = "<preset>") -> Preset:
    """A preset from its bytes (or text); ``where`` names it in error messages."""
    doc = _object(decode_json(data, where), "(top level)", where, "preset fields")
    return from_document(doc, where)


def from_document(doc: Mapping[str, Any], where: str = "<preset>") -> Preset:
    """A preset from a decoded JSON object (any version); raises PresetError."""
    doc = _object(doc, "(top level)", where, "preset fields")
    version = _check_version(doc, where)
    if version == 1:
        return _migrate_v1(doc, where)
    _only(doc, TOP_ORDER, "", where)
    for key in REQUIRED_TOP:
        if key not in doc:
            raise PresetError(f'{where}: no "{key}" field; see docs/presets.md')
    scope = doc["scope"]
    if scope not in SCOPES:
        raise PresetError(f"{where}: scope = {_show(scope)}: must be one of {', '.join(SCOPES)}")
    texts = {k: _text(doc[k], k, where) for k in TEXT_FIELDS if k in doc}
    gen = None
    if "generator" in doc:
        gen = _object(doc["generator"], "generator", where)
        _only(gen, ("tool", "version"), "generator", where)
        for key in ("tool", "version"):
            if key not in gen:
                raise PresetError(f'{where}: generator has no "{key}"')
            _text(gen[key], f"generator.{key}", where)
    algo = _object(doc["algorithm"], "algorithm", where)
    _only(algo, tuple(ALGORITHM), "algorithm", where)
    for key in ("name", "version"):
        if key not in algo:
            raise PresetError(f'{where}: algorithm has no "{key}"')
    if algo["name"] != ALGORITHM["name"]:
        raise PresetError(
            f"{where}: algorithm.name = {_show(algo['name'])}: this tool reads "
            f'"{ALGORITHM["name"]}" presets'
        )
    av = algo["version"]
    if not isinstance(av, int) or isinstance(av, bool) or av < 1:
        raise PresetError(f"{where}: algorithm.version = {_show(av)}: must be a positive integer")
    if av > ALGORITHM["version"]:
        raise PresetError(
            f"{where}: algorithm.version = {av} is newer than this tool's "
            f"({ALGORITHM['version']}); update Alchemy AO Studio"
        )
    if av < ALGORITHM["version"]:  # pragma: no cover - there is only version 1 so far
        raise PresetError(f"{where}: algorithm.version = {av}: no longer supported")
    if "paper" in algo:
        _text(algo["paper"], "algorithm.paper", where)

    values: dict[str, Any] = {}
    for sec, names in SECTIONS.items():
        if sec not in doc:
            if scope == "engine":
                raise PresetError(f'{where}: an engine preset needs the "{sec}" section')
            continue
        part = _object(doc[sec], sec, where, "NAME: value")
        _only(part, names, sec, where)
        for name in names:
            if name in part:
                values[name] = field_value(BY_NAME[name], part[name], f"{sec}.{name}", where)
            elif scope == "engine":
                raise PresetError(
                    f"{where}: {sec}.{name} is missing; an engine preset holds every field "
                    '(or use "scope": "profile")'
                )
    _cross_check(values, where)

    if "derived" in doc:
        part = _object(doc["derived"], "derived", where)
        _check_derived(part, values, where)
        missing = [d.name for d in DERIVED if d.name not in part]
        if scope == "engine" and missing:
            raise PresetError(
                f"{where}: derived.{missing[0]} is missing; an engine preset holds every derived "
                "value (re-export it with `aostudio preset export --from FILE --out FILE`)"
            )
    elif scope == "engine":
        raise PresetError(
            f'{where}: an engine preset needs the "derived" section; re-export it with '
            "`aostudio preset export --from FILE --out FILE`"
        )
    ext = {}
    if "extensions" in doc:
        ext = _check_json(_object(doc["extensions"], "extensions", where), "extensions", where)
    return Preset(
        values=values,
        scope=scope,
        extensions=dict(ext),
        generator=dict(gen) if gen else None,
        **texts,
    )


def _cross_check(values: Mapping[str, Any], where: str) -> None:
    try:
        Params(values)
    except ParamError as exc:
        names = [n for n in ("max_bands", "s") if n in values] or ["max_bands"]
        paths = " / ".join(f"{SECTION_OF[n]}.{n}" for n in names)
        raise PresetError(f"{where}: {paths}: {exc}") from None


def _check_derived(part: Mapping[str, Any], values: Mapping[str, Any], where: str) -> None:
    _only(part, tuple(DERIVED_BY_NAME), "derived", where)
    for key, given in part.items():
        d = DERIVED_BY_NAME[key]
        missing = [f"{SECTION_OF[n]}.{n}" for n in d.inputs if n not in values]
        if missing:
            raise PresetError(
                f"{where}: derived.{key} is computed from {', '.join(missing)}, which this "
                "preset does not set; remove it or set them"
            )
        want = d.compute(values)
        if not _same_number(given, want):
            raise PresetError(
                f"{where}: derived.{key} = {_show(given)}: must be {_show(want)} (computed from "
                f"{', '.join(f'{SECTION_OF[n]}.{n}' for n in d.inputs)}); remove the derived "
                "section and the tool recomputes it"
            )


def _same_number(a: Any, b: Any) -> bool:
    if isinstance(b, list):
        return isinstance(a, list) and len(a) == len(b) and all(map(_same_number, a, b))
    if isinstance(a, bool) or not isinstance(a, int | float):
        return False
    if isinstance(b, int):
        return a == b
    return math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-12)


def _migrate_v1(doc: dict, where: str) -> Preset:
    """Version 1: {"format", "version": 1, "params": {flat NAME: value}, "comment"}."""
    _only(doc, ("format", "version", "params", "comment"), "", where)
    comment = _text(doc["comment"], "comment", where) if "comment" in doc else ""
    params = _object(doc.get("params", {}), "params", where, "NAME: value")
    values: dict[str, Any] = {}
    dropped = []
    for name, value in params.items():
        if name in ALIASES:
            values[name] = field_value(SAMPLES_PER_BAND, value, f"params.{name}", where)
            continue
        if name not in BY_NAME:
            valid = ", ".join([p.name for p in TABLE] + list(ALIASES))
            raise PresetError(f"{where}: unknown field params.{name}; valid: {valid}")
        checked = field_value(BY_NAME[name], value, f"params.{name}", where)
        if name in TOOL_STATE:
            dropped.append(name)
        else:
            values[name] = checked
    try:
        values = resolve_aliases(values, {**Params(), **values})
    except ParamError as exc:
        raise PresetError(f"{where}: {exc}") from None
    _cross_check(values, where)
    notice = (
        f"{where}: format version 1 read and migrated to version {VERSION} (a profile; the "
        "flat params now sit in sections " + ", ".join(SECTIONS) + ")"
    )
    if dropped:
        notice += (
            f"; {', '.join(dropped)}: tool state (workspaces keep it), not preset fields: ignored"
        )
    notice += (
        f". To rewrite the file: aostudio preset export --profile --from {where} "
        f"--out {where} --force"
    )
    return Preset(values=values, scope="profile", comment=comment, notices=(notice,))


# The largest preset or workspace file read (a preset is a few KB; the cap leaves room for a
# long comment and stops /dev/zero or a wrong file from filling memory).
MAX_PRESET_BYTES = 64 << 20


def read_preset_bytes(path: Path, what: str = "preset") -> bytes:
    """A preset's (or workspace's) bytes: a regular file of at most MAX_PRESET_BYTES."""
    try:
        return read_limited(path, MAX_PRESET_BYTES, what)
    except InputError as exc:
        raise PresetError(f"{path}: {exc}") from None
    except OSError as exc:
        raise PresetError(f"{path}: cannot read the {what} ({exc.strerror or exc})") from None


def load(path: str | Path) -> Preset:
    """Read and check one preset file (any supported version)."""
    path = Path(path)
    data = read_preset_bytes(path)
    return replace(parse(data, str(path)), path=path)


def load_values(path: str | Path, say: Callable[[str], Any] | None = None) -> dict[str, Any]:
    """The parameter values a preset sets (checked, not merged with defaults); migration
    notices go to ``say`` when it is given."""
    preset = load(path)
    if say is not None:
        for note in preset.notices:
            say(note)
    return dict(preset.values)


# -- writing -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Saved:
    path: Path
    backup: Path | None  # where the previous file was kept, if there was one


def written_by_tool(path: str | Path, fmt: str | None = None) -> bool:
    """True when ``path`` is JSON with our ``generator`` field (and ``fmt``, if given)."""
    try:
        doc = json.loads(Path(path).read_bytes().decode("utf-8-sig"))
    except (OSError, ValueError, RecursionError):
        return False
    if not isinstance(doc, dict) or (fmt is not None and doc.get("format") != fmt):
        return False
    gen = doc.get("generator")
    return isinstance(gen, dict) and gen.get("tool") == TOOL


def backups(path: str | Path) -> list[Path]:
    """The numbered backups ``NAME.N.bak`` of ``path``, oldest first."""
    path = Path(path)
    found = []
    for p in path.parent.glob(f"{glob_escape(path.name)}.*{BACKUP_SUFFIX}"):
        n = p.name[len(path.name) + 1 : -len(BACKUP_SUFFIX)]
        if n.isdigit():
            found.append((int(n), p))
    return [p for _, p in sorted(found)]


def backup_path(path: str | Path) -> Path:
    """The next free numbered backup of ``path``: ``NAME.N.bak``, N one past the highest."""
    path = Path(path)
    have = backups(path)
    n = int(have[-1].name[len(path.name) + 1 : -len(BACKUP_SUFFIX)]) + 1 if have else 1
    while True:
        candidate = path.with_name(f"{path.name}.{n}{BACKUP_SUFFIX}")
        if not os.path.lexists(candidate):
            return candidate
        n += 1


def _prune_backups(path: Path, fmt: str) -> None:
    """Keep the last KEEP_BACKUPS backups of files we wrote; never touch any other."""
    ours = [p for p in backups(path) if written_by_tool(p, fmt)]
    for old in ours[:-KEEP_BACKUPS]:
        try:
            old.unlink()
        except OSError:
            pass


def _read_only(mode: int) -> bool:
    return not mode & 0o222


def save_bytes(data: bytes, path: str | Path, fmt: str, force: bool = False) -> Saved:
    """Write ``data`` to ``path`` safely: refuse to replace a file that is not ours (same
    ``fmt``, our generator) or that is read-only, unless ``force``; keep the old file as a
    new numbered backup ``NAME.N.bak``."""
    path = Path(path)
    backup = None
    try:
        if path.is_dir():
            raise PresetError(f"{path}: is a folder; give a file name")
        if path.exists():
            mode = os.stat(path).st_mode & 0o777
            if not force and not written_by_tool(path, fmt):
                raise OverwriteRefused(
                    f"{path}: exists and was not written by Alchemy AO Studio (no generator "
                    f'field of ours, or not a "{fmt}" file); pass --force to replace it (the '
                    f"old file is kept as {backup_path(path).name})",
                    path,
                )
            if not force and _read_only(mode):
                raise OverwriteRefused(
                    f"{path}: is read-only (mode {mode:03o}); pass --force to replace it (the "
                    f"old file is kept as {backup_path(path).name})",
                    path,
                )
            old = path.read_bytes()
            if old == data:
                return Saved(path, None)
            backup = backup_path(path)
            atomic_write_bytes(backup, old, mode)
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            mode = 0o644
        try:
            atomic_write_bytes(path, data, mode)
        except BaseException:
            if backup is not None:  # nothing changed: no new backup either
                backup.unlink(missing_ok=True)
            raise
        _prune_backups(path, fmt)
    except OSError as exc:
        why = exc.why if isinstance(exc, OutputError) else (exc.strerror or str(exc))
        kept = "the previous file is unchanged" if path.exists() else "nothing was written"
        raise PresetError(f"{path}: could not save ({why}); {kept}") from None
    return Saved(path, backup)


def save(doc: Mapping[str, Any] | Preset | Params, path: str | Path, force: bool = False) -> Saved:
    """Save a preset document (or a Preset, or a complete Params as an engine preset).
    The text is read back through :func:`parse` before anything touches the disk."""
    if isinstance(doc, Preset):
        doc = preset_document(doc)
    elif isinstance(doc, Params):
        doc = document(doc, "engine")
    text = dumps(doc)
    parse(text, str(path))  # never write what we cannot read back
    return save_bytes(text.encode("utf-8"), path, FORMAT, force)


def shipped_presets() -> list[Path]:
    """The platform profiles in presets/ (not the schema folder, not backups)."""
    return sorted(PRESET_DIR.glob("*.json"))
