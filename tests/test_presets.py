"""Presets: the format, the schema, the shipped platform profiles, safe saving, round trips.

The independent reader (READER) uses only the standard library and the schema file: it runs in
an isolated interpreter (python -I) that cannot import ``app``.
"""

from __future__ import annotations

import codecs
import json
import math
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from app import DEFAULT_SCENE, PRESET_DIR, ROOT, cli, frontend
from app import preset_schema as S
from app import presets as P
from app import workspace as W
from app.camera import Camera, proj_scale
from app.commands import preset as preset_cmd
from app.params import BY_NAME, TABLE, Params, guard_band_px, px_scale, scene_defaults
from app.passes import alchemy, bilateral

# The talk's "Performance at 1280x720" table: samples/band, maximum bands, LOD, filter width.
TALK = {
    "xbox360.json": (3, 1, None, 11),  # the talk does not say whether the 360 used the LOD
    "geforce460se-d3d9.json": (4, 1, False, 11),  # "D3D9 doesn't branch ... no LOD"
    "geforce580-high.json": (4, 3, True, 13),
    "geforce580-medium.json": (3, 3, True, 13),
    "geforce580-low.json": (2, 3, True, 9),
}
SHIPPED = sorted([*TALK, "default.json"])
SCENE = scene_defaults(10.0)  # r, σ, ε of a 10 m scene, for tests that need no real scene
FUZZ = settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


def engine_doc(name: str = "geforce580-high.json", **changes) -> dict:
    values = {**SCENE, **P.load(PRESET_DIR / name).values, **changes}
    return P.document(Params(values), "engine", name="test", source="tests")


def profile_doc(name: str = "xbox360.json") -> dict:
    return json.loads((PRESET_DIR / name).read_text(encoding="utf-8"))


def encode(doc) -> bytes:
    return json.dumps(doc).encode("utf-8")


def parse_or_error(data, where="x.json"):
    """The loader's contract: a Preset or a PresetError, nothing else."""
    try:
        return P.parse(data, where)
    except P.PresetError as exc:
        assert str(exc).startswith(where), str(exc)
        return exc


# -- the independent reader: standard library + schema only ------------------------------------
READER = r'''
"""An engine's preset reader, using only the standard library and the schema file."""
import json
import math
import sys

ANNOTATIONS = {"$schema", "$id", "title", "description", "default", "x-symbol", "x-unit",
               "x-group", "x-shader", "x-scene-scaled", "x-from", "then"}


def _is_number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _type_ok(t, v):
    if t == "object":
        return isinstance(v, dict)
    if t == "array":
        return isinstance(v, list)
    if t == "string":
        return isinstance(v, str)
    if t == "boolean":
        return isinstance(v, bool)
    if t == "null":
        return v is None
    if t == "integer":
        return _is_number(v) and float(v).is_integer()
    if t == "number":
        return _is_number(v)
    raise ValueError("unsupported type " + t)


def _equal(a, b):  # JSON equality: 1 == 1.0, true != 1
    if isinstance(a, bool) or isinstance(b, bool):
        return type(a) is type(b) and a == b
    return type(a) is type(b) and a == b or (_is_number(a) and _is_number(b) and a == b)


def validate(v, s, path="$"):
    """The subset of JSON Schema 2020-12 that the preset schema uses; errors as strings."""
    errors = []
    for key, sub in s.items():
        if key in ANNOTATIONS:
            continue
        if key == "type":
            if not _type_ok(sub, v):
                errors.append(f"{path}: must be {sub}")
        elif key == "const":
            if not _equal(v, sub):
                errors.append(f"{path}: must be {sub!r}")
        elif key == "enum":
            if not any(_equal(v, e) for e in sub):
                errors.append(f"{path}: must be one of {sub!r}")
        elif key in ("minimum", "maximum", "exclusiveMinimum"):
            if _is_number(v) and (
                (key == "minimum" and v < sub)
                or (key == "maximum" and v > sub)
                or (key == "exclusiveMinimum" and v <= sub)
            ):
                errors.append(f"{path}: {key} {sub}")
        elif key == "required":
            if isinstance(v, dict):
                errors += [f"{path}.{k}: required" for k in sub if k not in v]
        elif key == "properties":
            if isinstance(v, dict):
                for k, ps in sub.items():
                    if k in v:
                        errors += validate(v[k], ps, f"{path}.{k}")
        elif key == "additionalProperties":
            if isinstance(v, dict):
                extra = [k for k in v if k not in s.get("properties", {})]
                if sub is False:
                    errors += [f"{path}.{k}: not allowed" for k in extra]
                else:
                    for k in extra:
                        errors += validate(v[k], sub, f"{path}.{k}")
        elif key == "items":
            if isinstance(v, list):
                for i, item in enumerate(v):
                    errors += validate(item, sub, f"{path}[{i}]")
        elif key in ("minItems", "maxItems"):
            if isinstance(v, list) and (len(v) < sub if key == "minItems" else len(v) > sub):
                errors.append(f"{path}: {key} {sub}")
        elif key == "allOf":
            for part in sub:
                errors += validate(v, part, path)
        elif key == "if":
            if not validate(v, sub, path):
                errors += validate(v, s.get("then", {}), path)
        else:
            raise ValueError("keyword outside the subset this reader supports: " + key)
    return errors


def _no_constants(name):
    raise ValueError(name + " is not JSON")


def read(path, schema):
    with open(path, encoding="utf-8") as f:
        doc = json.load(f, parse_constant=_no_constants)
    errors = validate(doc, schema)
    if errors:
        raise ValueError("; ".join(errors))
    if doc["scope"] != "engine":
        raise ValueError("an engine reads engine presets only")
    return doc


def shader_inputs(doc, width, height, fov_y_deg):
    """Defines and uniforms for alchemy.frag and bilateral.frag (docs/presets.md)."""
    ao, lod, gb, flt, der = (doc[k] for k in ("ao", "lod", "gbuffer", "filter", "derived"))
    px = height / 720.0
    g = int(round(gb["guard_band"] * px))  # Python's round: halves to even, as the spec says
    full = [width + 2 * g, height + 2 * g]
    return {
        "defines": {
            "SAMPLES": lod["s"],
            "MAX_BANDS": lod["max_bands"],
            "LOD": int(lod["lod"]),
            "RADIUS_CUTOFF": int(ao["radius_cutoff"]),
            "K_IS_ONE": int(float(ao["k"]) == 1.0),
            "FILTER_RADIUS": flt["filter_radius"],
            "FILTER_NORMALS": int(flt["filter_normals"]),
            "FILTER_GAUSS": "float[](" + ", ".join(map(repr, der["filter_gauss"])) + ")",
        },
        "alchemy": {
            "u_size_px": full,
            "u_sigma": float(ao["sigma"]),
            "u_k": float(ao["k"]),
            "u_beta": float(ao["beta"]),
            "u_epsilon": float(ao["epsilon"]),
            "u_r": float(ao["r"]),
            "u_proj_scale": height / (2.0 * math.tan(math.radians(fov_y_deg) / 2.0)),
            "u_r_min_px": float(lod["r_min_px"]) * px,
            "u_r_full_px": float(lod["r_full_px"]) * px,
            "u_r_max_px": float(lod["r_max_px"]) * px,
            "u_rotation": 0.0,
            "u_no_unroll": 0,
            "u_spiral": [
                [math.cos(d), math.sin(d), math.cos(d / 2), math.sin(d / 2)]
                for d in (
                    2.0 * math.pi * t / n
                    for t, n in zip(der["spiral_turns"], der["band_samples"], strict=True)
                )
            ],
        },
        "bilateral": {
            "u_size_px": full,
            "u_step": int(flt["filter_step"]),
            "u_edge_sharpness": float(flt["edge_sharpness"]),
        },
    }


if __name__ == "__main__":
    preset_path, schema_path, w, h, fov = sys.argv[1:]
    with open(schema_path, encoding="utf-8") as f:
        schema = json.load(f)
    try:
        doc = read(preset_path, schema)
    except ValueError as exc:
        print(exc, file=sys.stderr)
        sys.exit(1)
    print(json.dumps(shader_inputs(doc, int(w), int(h), float(fov))))
'''
_reader: dict = {}
exec(compile(READER, "READER", "exec"), _reader)
schema_errors = _reader["validate"]


def committed_schema() -> dict:
    return json.loads(S.SCHEMA_PATH.read_text(encoding="utf-8"))


def plain(d: dict) -> dict:
    return json.loads(json.dumps(d))


def app_shader_inputs(params: Params, width: int, height: int, fov: float) -> dict:
    g = guard_band_px(params, height)
    full = (width + 2 * g, height + 2 * g)
    u = alchemy.uniforms(params, proj_scale(fov, height), full, px_scale(height))
    b = bilateral.uniforms(params, full, (1, 0), (1.0, 1.0, 0.0, 0.0))
    del b["u_axis"], b["u_ray"]  # the frame's axis and pixel ray: not preset values
    u["u_spiral"] = u["u_spiral"].tolist()
    defines = {**alchemy.defines(params), **bilateral.defines(params)}
    return plain({"defines": defines, "alchemy": u, "bilateral": b})


# -- the layout, the schema and the doc come from the one table --------------------------------
def test_every_engine_parameter_has_exactly_one_place_and_tool_state_stays_out():
    placed = [n for names in P.SECTIONS.values() for n in names]
    assert len(placed) == len(set(placed))
    engine = {p.name for p in TABLE if p.stage in P.ENGINE_STAGES}
    assert set(placed) == engine, "place new table entries in presets.SECTIONS"
    assert set(P.TOOL_STATE) == {p.name for p in TABLE} - engine
    assert "albedo" in P.TOOL_STATE and set(P.SCENE_SCALED) == {"r", "sigma", "epsilon"}


def test_committed_schema_and_doc_tables_are_generated_from_the_table():
    for path, text in preset_cmd.generated_files().items():
        assert path.read_text(encoding="utf-8") == text, (
            f"{path.relative_to(ROOT)} is out of date: run aostudio preset schema --write"
        )
    doc = (ROOT / "docs" / "presets.md").read_text(encoding="utf-8")
    for p in TABLE:
        if p.name in P.SECTION_OF:
            assert f"`{P.SECTION_OF[p.name]}.{p.name}` | {p.symbol} |" in doc
    for d in P.DERIVED:
        assert f"`derived.{d.name}`" in doc


def test_schema_states_each_range_from_the_table():
    s = committed_schema()
    r = s["properties"]["ao"]["properties"]["r"]
    assert r["exclusiveMinimum"] == 0 and r["maximum"] == BY_NAME["r"].hi and r["x-unit"] == "m"
    assert s["properties"]["lod"]["properties"]["s"]["type"] == "integer"
    assert s["properties"]["gbuffer"]["properties"]["depth"]["enum"] == list(
        BY_NAME["depth"].choices
    )
    try:
        import jsonschema
    except ImportError:  # not a dependency: the stdlib validator below still runs
        return
    jsonschema.Draft202012Validator.check_schema(s)


# -- shipped presets ---------------------------------------------------------------------------
def test_shipped_presets_are_the_talks_table_and_say_where_numbers_come_from():
    assert sorted(p.name for p in P.shipped_presets()) == SHIPPED
    for name, (spb, bands, lod, width) in TALK.items():
        preset = P.load(PRESET_DIR / name)
        v = preset.values
        assert preset.scope == "profile" and not preset.notices
        assert v["s"] == spb * bands and v["max_bands"] == bands, name
        assert 2 * v["filter_radius"] + 1 == width, name
        if lod is not None:
            assert v["lod"] is lod, name
        assert "Performance at 1280x720" in preset.source, name
        assert not set(P.SCENE_SCALED) & set(v), f"{name}: r, σ, ε belong to the scene"
        assert set(v) == set(P.EXPORTED) - set(P.SCENE_SCALED), name
    default = P.load(PRESET_DIR / "default.json")
    assert default.source and Params(default.values) == Params()


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_preset_validates_against_the_schema(name):
    doc = profile_doc(name)
    assert schema_errors(doc, committed_schema()) == []
    try:
        import jsonschema
    except ImportError:
        return
    jsonschema.validate(doc, committed_schema(), cls=jsonschema.Draft202012Validator)


def test_validate_command_accepts_the_shipped_presets_and_names_a_bad_one(tmp_path, capsys):
    assert cli.main(["preset", "validate", *map(str, P.shipped_presets())]) == 0
    assert capsys.readouterr().out.count(": ok (") == len(SHIPPED)
    bad = tmp_path / "x.json"
    doc = profile_doc()
    doc["ao"]["r"] = -1
    bad.write_text(json.dumps(doc), encoding="utf-8")
    assert cli.main(["preset", "validate", str(PRESET_DIR / "default.json"), str(bad)]) == 1
    err = capsys.readouterr().err
    assert f"{bad}: ao.r = -1: must be a number in (0, 1e+09] (m)" in err


# -- errors: file, JSON path, value, what is allowed ------------------------------------------
def _set(doc, path, value):
    *head, last = path.split(".")
    node = doc
    for key in head:
        node = node[key]
    if value is _DELETE:
        del node[last]
    else:
        node[last] = value
    return doc


_DELETE = object()


@pytest.mark.parametrize(
    "path,value,message",
    [
        ("ao.r", -1, r"^x\.json: ao\.r = -1: must be a number in \(0, 1e\+09\] \(m\)$"),
        ("ao.r", "0.5", r'ao\.r = "0\.5": must be a number in \(0, 1e\+09\] \(m\), not a string'),
        (
            "ao.sigma",
            None,
            r"ao\.sigma = null: must be a number in \[0, 2\.5e\+08\] \(m\), not null",
        ),
        ("lod.lod", 1, r"lod\.lod = 1: must be true or false, not a number"),
        ("lod.s", 2.5, r"lod\.s = 2\.5: must be an integer in \[1, 96\]"),
        ("gbuffer.normals", "smooth", r"gbuffer\.normals = 'smooth': must be one of face"),
        ("filter.filter_radius", 9, r"filter\.filter_radius = 9: must be an integer in \[0, 8\]"),
        ("ao", [], r"ao = \[\]: must be a JSON object of NAME: value, not an array"),
        ("foo", 1, r"unknown field foo; allowed here: format, .*extensions.*\"extensions\""),
        ("ao.radius", 1, r"unknown field ao\.radius; allowed here: r, sigma"),
        ("ao.k", _DELETE, r"ao\.k is missing; an engine preset holds every field"),
        ("derived", _DELETE, r'needs the "derived" section'),
        ("derived.spiral_turns", [1, 1, 1], r"derived\.spiral_turns = \[1, 1, 1\]: must be \[3"),
        ("scope", "game", r'scope = "game": must be one of engine, profile'),
        ("format", "gltf", r'format = "gltf": expected "alchemy-ao-preset"'),
        ("version", 3, r"format version 3 is newer than this tool reads \(1\.\.2\); update"),
        ("version", "2", r'version = "2": must be a positive integer'),
        ("algorithm.version", 2, r"algorithm\.version = 2 is newer than this tool's \(1\)"),
        ("algorithm.name", "gtao", r'algorithm\.name = "gtao": this tool reads "alchemy-ao"'),
        ("comment", 5, r"comment = 5: must be a string"),
    ],
)
def test_errors_name_file_path_value_and_range(path, value, message):
    with pytest.raises(P.PresetError, match=message):
        P.parse(encode(_set(engine_doc(), path, value)), "x.json")


def test_cross_field_rule_max_bands_at_most_s():
    doc = engine_doc(s=4, max_bands=1)
    doc["lod"]["max_bands"] = 8
    del doc["derived"]
    doc["scope"] = "profile"
    with pytest.raises(P.PresetError, match=r"x\.json: lod\.max_bands / lod\.s: max_bands = 8 > s"):
        P.parse(encode(doc), "x.json")


def test_a_profile_may_be_partial_but_derived_needs_its_inputs():
    doc = {"format": P.FORMAT, "version": 2, "scope": "profile", "algorithm": P.ALGORITHM}
    assert P.parse(encode({**doc, "ao": {"k": 2}})).values == {"k": 2.0}
    with pytest.raises(P.PresetError, match=r"derived\.filter_width is computed from filter"):
        P.parse(encode({**doc, "derived": {"filter_width": 13}}))
    with pytest.raises(P.PresetError, match=r'no "algorithm" field'):
        P.parse(encode({k: v for k, v in doc.items() if k != "algorithm"}))


def test_version_1_is_migrated_with_a_notice_and_the_cli_prints_it(tmp_path):
    old = tmp_path / "old.json"
    v1 = {"sigma": 2, "samples_per_band": 2, "max_bands": 2, "albedo": 0.5, "vo_R": 2.0}
    old.write_text(json.dumps({"format": P.FORMAT, "version": 1, "params": v1}), "utf-8")
    preset = P.load(old)
    assert preset.values == {"sigma": 2.0, "s": 4, "max_bands": 2} and preset.scope == "profile"
    (note,) = preset.notices
    assert "format version 1 read and migrated to version 2" in note
    assert "albedo, vo_R: tool state" in note and "--force" in note
    said: list[str] = []
    scene = SimpleNamespace(diagonal=10.0)
    params = frontend.resolve_params(scene, old, ["k=3"], say=said.append)
    assert said[0] == note and params.s == 4 and params.k == 3.0 and params.sigma == 2.0
    assert params.r == SCENE["r"]  # not in the preset: the scene's
    with pytest.raises(P.PresetError, match=r"old\.json: params\.s = 0: must be an integer"):
        P.parse(encode({"format": P.FORMAT, "version": 1, "params": {"s": 0}}), str(old))


# -- the loader under fuzzing: always a Preset or a PresetError --------------------------------
json_leaves = (
    st.none()
    | st.booleans()
    | st.integers()
    | st.integers(min_value=-(10**30), max_value=10**30)
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.sampled_from([0, 1, -1, 0.5, 1e-5, 1e6, 1e308, 12.0, "face", "z32f", "", "engine"])
    | st.text(max_size=12)
)
json_values = st.recursive(
    json_leaves,
    lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=8), c, max_size=4),
    max_leaves=10,
)
KEYS = st.sampled_from(
    [*P.TOP_ORDER, *P.EXPORTED, *P.DERIVED_BY_NAME, "params", "x", "albedo", "tool", "name"]
)


@FUZZ
@given(st.binary(max_size=400))
def test_fuzz_random_bytes(data):
    parse_or_error(data)


@FUZZ
@given(json_values)
def test_fuzz_random_json_documents(value):
    parse_or_error(json.dumps(value).encode("utf-8"))


def mutate(data, doc):
    """Set, replace or delete one field somewhere in ``doc``."""
    node = doc
    while isinstance(node, dict) and node and data.draw(st.booleans()):
        key = data.draw(st.sampled_from(sorted(node)))
        if not isinstance(node[key], dict):
            break
        node = node[key]
    if not isinstance(node, dict):
        return doc
    op = data.draw(st.sampled_from(["set", "set", "delete"]))
    key = data.draw(KEYS | st.sampled_from(sorted(node) or ["x"]))
    if op == "delete":
        node.pop(key, None)
    else:
        node[key] = data.draw(json_values)
    return doc


@FUZZ
@given(st.data())
def test_fuzz_mutated_presets_agree_with_the_schema(data):
    """Loader accepts ⇒ schema accepts; schema refuses ⇒ loader refuses. The two rules the
    schema cannot state (max_bands ≤ s, derived values) are the only loader-only refusals."""
    doc = engine_doc() if data.draw(st.booleans()) else profile_doc()
    doc = mutate(data, doc)
    if data.draw(st.booleans()):
        doc = mutate(data, doc)
    result = parse_or_error(encode(doc))
    errors = schema_errors(doc, committed_schema())
    if isinstance(result, P.Preset):
        assert errors == [], errors
    elif not errors:
        assert "max_bands" in str(result) or "derived." in str(result), str(result)
    try:
        import jsonschema
    except ImportError:
        return
    v = jsonschema.Draft202012Validator(committed_schema())
    assert v.is_valid(doc) == (errors == []), (errors, doc)


CORRUPTIONS = [
    "{", "}", "[", "]", ",", ":", '"', "\\", "NaN", "Infinity", "-Infinity", "1e400",
    "9" * 400, "9" * 5000, '"\\ud800"', "\x00", "é", "\ufeff", "null", "true", "1e-400",
]  # fmt: skip
ENCODINGS = ["utf-8", "utf-8-sig", "utf-16", "utf-16-le", "utf-16-be", "utf-32", "latin-1"]


@FUZZ
@given(st.data())
def test_fuzz_corrupted_text_and_wrong_encodings(data):
    text = json.dumps(engine_doc(), ensure_ascii=False, indent=data.draw(st.sampled_from([0, 2])))
    for _ in range(data.draw(st.integers(0, 3))):
        i = data.draw(st.integers(0, len(text)))
        j = data.draw(st.integers(i, min(len(text), i + 8)))
        text = text[:i] + data.draw(st.sampled_from(CORRUPTIONS) | st.text(max_size=3)) + text[j:]
    enc = data.draw(st.sampled_from(ENCODINGS))
    parse_or_error(text.encode(enc, errors="replace"))


def _with_text(text: str) -> bytes:
    return text.encode("utf-8")


GOOD = json.dumps(engine_doc(), ensure_ascii=False)


@pytest.mark.parametrize(
    "data,message",
    [
        (_with_text(GOOD.replace('"k": 1.0', '"k": NaN')), r"NaN is not valid JSON; write a fin"),
        (_with_text(GOOD.replace('"k": 1.0', '"k": Infinity')), r"Infinity is not valid JSON"),
        (_with_text(GOOD.replace('"k": 1.0', '"k": -Infinity')), r"-Infinity is not valid JSON"),
        (_with_text(GOOD.replace('"k": 1.0', '"k": 1e400')), r"1e400 is too large for a 64-bit"),
        (_with_text(GOOD.replace('"s": 12', '"s": ' + "9" * 400)), r"\(400 digits\) is too large"),
        (_with_text(GOOD.replace('"s": 12', '"s": ' + "9" * 5000)), r"\(5000 digits\)"),
        (_with_text(GOOD.replace('"s": 12', '"s": 1e300')), r"lod\.s = 1e\+300: must be an int"),
        (_with_text("[" * 100_000 + "]" * 100_000), r"nested too deeply"),
        (_with_text(GOOD.replace('"k": 1.0', '"k": 1.0, "k": 2.0')), r'duplicate key "k"'),
        (GOOD.encode("utf-16"), r"the file is UTF-16 text; save it as UTF-8"),
        (GOOD.encode("utf-16-le"), r"NUL bytes \(UTF-16 or UTF-32 text\?\); save it as UTF-8"),
        (GOOD.encode("utf-32"), r"the file is UTF-32 text"),
        (
            GOOD.replace('"test"', '"café"').encode("latin-1"),
            r"not UTF-8 text \(byte 0xe9 at offset \d+; Latin-1 or Windows-1252\?\)",
        ),
        (_with_text(GOOD.replace('"test"', '"\\ud800"')), r"name: contains an unpaired UTF-16"),
        (_with_text(GOOD[:-1]), r"not valid JSON: Expecting .* line 1 column"),
        (b"", r"not valid JSON: Expecting value at line 1 column 1"),
        (_with_text("[1, 2]"), r"\(top level\) = \[1, 2\]: must be a JSON object"),
    ],
)
def test_bad_json_is_a_clear_preset_error(data, message):
    with pytest.raises(P.PresetError, match=message):
        P.parse(data, "x.json")


def test_a_utf8_byte_order_mark_is_skipped_and_deep_extensions_are_kept_or_refused(tmp_path):
    assert P.parse(codecs.BOM_UTF8 + GOOD.encode("utf-8")).values["s"] == 12
    doc = engine_doc()
    doc["extensions"] = {"a": json.loads("[" * 50 + "]" * 50)}
    P.save(doc, tmp_path / "deep.json")
    assert P.load(tmp_path / "deep.json").extensions == doc["extensions"]
    nested = GOOD[:-1] + ', "extensions": {"a": ' + "[" * 5000 + "]" * 5000 + "}}"
    with pytest.raises(P.PresetError, match="nested too deeply"):
        P.parse(nested.encode("utf-8"), "x.json")


# -- saving: atomic, never over someone else's file, with a backup ----------------------------
def files_in(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir()}


def test_save_refuses_a_file_the_tool_did_not_write_unless_forced_and_keeps_a_backup(tmp_path):
    path = tmp_path / "level.json"
    hand = b'{"ao": {"r": 2}}  // written by a person\n'
    path.write_bytes(hand)
    with pytest.raises(P.OverwriteRefused, match=r"level\.json: exists and was not written by"):
        P.save(engine_doc(), path)
    assert files_in(tmp_path) == {"level.json": hand}
    saved = P.save(engine_doc(), path, force=True)
    assert saved.backup == tmp_path / "level.json.1.bak" and saved.backup.read_bytes() == hand
    first = path.read_bytes()
    assert P.written_by_tool(path, P.FORMAT)
    saved = P.save(engine_doc(k=2.0), path)  # ours now: no --force needed, previous kept
    assert saved.backup == tmp_path / "level.json.2.bak"  # a new generation, numbered
    assert saved.backup.read_bytes() == first and P.load(path).values["k"] == 2.0
    assert P.save(engine_doc(k=2.0), path).backup is None  # unchanged: nothing to back up
    assert sorted(files_in(tmp_path)) == ["level.json", "level.json.1.bak", "level.json.2.bak"]
    ws = tmp_path / "a.aoworkspace.json"
    W.save_workspace(W.Workspace(Params(SCENE)), ws)
    with pytest.raises(P.OverwriteRefused):  # ours, but not a preset
        P.save(engine_doc(), ws)


def test_a_crash_between_write_and_rename_leaves_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / "level.json"
    P.save(engine_doc(), path)
    before = path.read_bytes()
    real_replace = os.replace

    def crash(src, dst):
        if Path(dst) == path:
            raise OSError(5, "simulated crash")
        real_replace(src, dst)

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(P.PresetError, match=r"could not save .*the previous file is unchanged"):
        P.save(engine_doc(k=3.0), path)
    assert path.read_bytes() == before
    assert sorted(files_in(tmp_path)) == ["level.json"]  # no temp file, no new backup left


def test_a_killed_process_between_write_and_rename_leaves_the_old_file(tmp_path):
    path = tmp_path / "level.json"
    P.save(engine_doc(), path)
    before = path.read_bytes()
    script = (
        "import os, sys, json\n"
        "from app import presets as P\n"
        "os.replace = lambda a, b: os._exit(9) if str(b) == sys.argv[1] else os.rename(a, b)\n"
        "P.save(json.loads(sys.argv[2]), sys.argv[1])\n"
    )
    doc = json.dumps(engine_doc(k=3.0))
    res = subprocess.run([sys.executable, "-c", script, str(path), doc], cwd=ROOT)
    assert res.returncode == 9
    assert path.read_bytes() == before
    assert P.load(path).values["k"] == 1.0


@FUZZ
@given(st.data())
def test_fuzz_save_writes_all_or_nothing(tmp_path_factory, data):
    folder = tmp_path_factory.mktemp("save")
    path = folder / "p.json"
    P.save(engine_doc(), path)
    before = files_in(folder)
    doc = mutate(data, engine_doc())
    try:
        P.save(doc, path)
    except P.PresetError:
        assert files_in(folder) == before
    else:
        assert P.load(path).values == P.from_document(doc).values
        assert sorted(files_in(folder)) in (["p.json"], ["p.json", "p.json.1.bak"])


def test_save_refuses_what_it_could_not_read_back(tmp_path):
    doc = engine_doc()
    doc["extensions"] = {"x": float("nan")}
    with pytest.raises(P.PresetError, match="cannot write this preset as JSON"):
        P.save(doc, tmp_path / "p.json")
    doc["extensions"] = {"x": "\ud800"}
    with pytest.raises(P.PresetError, match="cannot write"):
        P.save(doc, tmp_path / "p.json")
    assert list(tmp_path.iterdir()) == []


# -- an engine reads it with the standard library alone ----------------------------------------
@pytest.mark.parametrize("name", SHIPPED)
def test_independent_reader_reconstructs_the_shader_uniforms(tmp_path, name):
    params = P.load(PRESET_DIR / name).params(SCENE).replace(r=0.1 + 0.2, sigma=1 / 3)
    path = tmp_path / "engine.json"
    P.save(params, path)
    w, h, fov = 160, 90, 52.5  # g = 20·90/720 = 2.5 px: the round-half-even case
    res = subprocess.run(
        [sys.executable, "-I", "-c", READER, str(path), str(S.SCHEMA_PATH), str(w), str(h), "52.5"],
        capture_output=True,
        text=True,
        cwd="/",
    )
    assert res.returncode == 0, res.stderr
    got, want = json.loads(res.stdout), app_shader_inputs(params, w, h, fov)
    # The spiral's turns are float32 in the app, float64 in the reader: equal to float32.
    np.testing.assert_allclose(
        got["alchemy"].pop("u_spiral"), want["alchemy"].pop("u_spiral"), rtol=0, atol=1e-7
    )
    assert got == want


def test_independent_reader_refuses_what_the_schema_refuses(tmp_path):
    doc = engine_doc()
    doc["ao"]["r"] = 0
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc), encoding="utf-8")
    res = subprocess.run(
        [sys.executable, "-I", "-c", READER, str(path), str(S.SCHEMA_PATH), "16", "9", "45"],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 1 and "$.ao.r: exclusiveMinimum 0" in res.stderr


# -- the CLI: export, diff --------------------------------------------------------------------
def test_export_keeps_extensions_refuses_foreign_files_and_backs_up(tmp_path, capsys):
    src = tmp_path / "src.json"
    doc = engine_doc()
    doc["extensions"] = {"com.example.engine": {"pass": "ssao", "order": [1, 2]}}
    src.write_text(json.dumps(doc), encoding="utf-8")
    out = tmp_path / "out.json"
    out.write_text("my notes\n", encoding="utf-8")
    argv = ["preset", "export", "--from", str(src), "--set", "k=2", "--out", str(out)]
    assert cli.main(argv) == 2
    assert "pass --force to replace it" in capsys.readouterr().err
    assert out.read_text(encoding="utf-8") == "my notes\n"
    assert cli.main([*argv, "--force"]) == 0
    assert "kept as" in capsys.readouterr().out
    assert (tmp_path / "out.json.1.bak").read_text(encoding="utf-8") == "my notes\n"
    got = P.load(out)
    assert got.extensions == doc["extensions"] and got.values["k"] == 2.0
    assert {k: v for k, v in got.values.items() if k != "k"} == {
        k: v for k, v in P.from_document(doc).values.items() if k != "k"
    }


def test_export_without_a_scene_says_which_defaults_it_used(tmp_path, capsys):
    out = tmp_path / "e.json"
    assert cli.main(["preset", "export", "--set", "samples_per_band=2", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "r, sigma, epsilon not set: using the table defaults (r = 1, sigma = 0.25" in err
    got = P.load(out)
    assert got.scope == "engine" and got.values["s"] == 6 and got.values["r"] == 1.0
    assert "r, sigma, epsilon: table defaults" in got.source


def test_diff_lists_changed_fields_with_symbols_and_units(capsys):
    high, med = (str(PRESET_DIR / n) for n in ("geforce580-high.json", "geforce580-medium.json"))
    assert cli.main(["preset", "diff", high, med]) == 1
    out = capsys.readouterr().out
    assert "lod.s" in out and "12  →  9" in out and "filter.filter_radius" not in out
    assert cli.main(["preset", "diff", high, high]) == 0
    assert "same parameters" in capsys.readouterr().out


# -- workspaces: tool state ---------------------------------------------------------------------
def test_workspace_round_trip_keeps_camera_tool_params_and_gui(tmp_path):
    params = Params({**SCENE, "k": 2.0, "albedo": 0.5, "vo_R": 0.7})
    cam = Camera((9.0, 5.0, 9.0), (0.0, 1.0, 0.0), fov_y=40.0, near=0.1, far=math.inf)
    ws = W.Workspace(
        params,
        scene=DEFAULT_SCENE,
        camera=cam,
        size=(640, 360),
        preset_file=PRESET_DIR / "default.json",
        name="tuning",
        gui={"view": "filtered", "layout": [1, 2]},
    )
    path = tmp_path / ("session" + W.WORKSPACE_SUFFIX)
    W.save_workspace(ws, path)
    doc = json.loads(path.read_text(encoding="utf-8"))
    assert doc["camera"]["far"] is None and doc["tool_params"]["albedo"] == 0.5
    assert doc["preset"]["scope"] == "engine" and "albedo" not in json.dumps(doc["preset"])
    back = W.load_workspace(path)
    assert back.params == params and back.camera == cam and back.size == (640, 360)
    assert back.scene.resolve() == DEFAULT_SCENE and back.gui == ws.gui and back.name == "tuning"
    assert back.preset_file.resolve() == PRESET_DIR / "default.json"
    doc["camera"]["fov_y"] = 0
    path.write_text(json.dumps(doc), encoding="utf-8")
    with pytest.raises(P.PresetError, match=r"camera\.fov_y = 0: must be in \[0\.01, 179\]"):
        W.load_workspace(path)
    doc["camera"]["fov_y"], doc["version"] = 45, 2
    path.write_text(json.dumps(doc), encoding="utf-8")
    with pytest.raises(P.PresetError, match="workspace version 2 is newer"):
        W.load_workspace(path)


# -- round trip through render: bit-identical AO ----------------------------------------------
@pytest.fixture(scope="module")
def gear():
    from app.scene import load_scene

    return load_scene(DEFAULT_SCENE)


def test_every_shipped_preset_renders_and_round_trips_bit_identical(make_pipeline, gear, tmp_path):
    cam = gear.default_camera(16 / 9)
    pipe = None
    for name in SHIPPED:
        params = P.load(PRESET_DIR / name).params(scene_defaults(gear.diagonal))
        # Awkward floats: a lossy number format would change the AO. σ = r/3 explicitly (the
        # presets leave σ to the scene): dark enough for the obscurance check below whatever
        # the shipped SIGMA_PER_R.
        params = params.replace(r=params.r * (1 + 1e-9), sigma=params.r / 3)
        path = tmp_path / name
        P.save(P.document(params, "engine"), path)
        loaded = P.load(path).params()
        assert {n: loaded[n] for n in P.EXPORTED} == {n: params[n] for n in P.EXPORTED}
        if pipe is None:
            pipe = make_pipeline(gear, (160, 90), params)
        pipe.set_params(params)
        pipe.render(cam)
        raw, filtered, spp = pipe.read_ao("raw"), pipe.read_ao("filtered"), pipe.read_spp()
        pipe.set_params(loaded)
        pipe.render(cam)
        assert np.array_equal(pipe.read_ao("raw"), raw), name
        assert np.array_equal(pipe.read_ao("filtered"), filtered), name
        assert np.isfinite(filtered).all() and 0 <= filtered.min() and filtered.max() <= 1
        assert filtered.min() < 0.8, f"{name}: no obscurance at all on the gear stage"
        assert spp.max() == params.s, f"{name}: the preset's s did not reach the shader"


def test_cli_export_then_render_gives_the_same_ao_as_the_profile(gl, tmp_path, capsys):
    exported = tmp_path / "gear-low.json"
    profile = PRESET_DIR / "geforce580-low.json"
    argv = ["preset", "export", "--from", profile, "--scene", DEFAULT_SCENE, "--out", exported]
    assert cli.main([str(a) for a in argv]) == 0
    arrays = []
    for preset in (profile, exported):
        out = tmp_path / f"{preset.stem}.npy"
        argv = ["render", DEFAULT_SCENE, "--size", "160x90", "--preset", preset, "--out", out]
        assert cli.main([str(a) for a in [*argv, "--view", "raw"]]) == 0
        arrays.append(np.load(out))
    capsys.readouterr()
    assert np.array_equal(arrays[0], arrays[1])
