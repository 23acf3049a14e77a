"""The regression manifest: which scenes, cameras, presets, methods, sizes and views make the
cases, and how far each may move (docs/regress.md is the user's account of the format).

TOML (``.toml``, read with the standard library's tomllib) or JSON (``.json``). Top-level keys
give every scene's defaults; a ``[[scenes]]`` entry may override any of them::

    format = "aostudio-regress"      # optional marker
    version = 1
    sizes = ["160x90"]
    methods = ["alchemy", "vo", "hbao"]   # default: every method of app.algorithms
    views = ["raw", "filtered", "lit"]
    presets = ["default", "xbox360"]      # shipped profiles (presets/NAME.json) or files
    cameras = ["default"]                 # "default", a glTF index, or {look_from, look_at, fov}
    set = ["s=8"]                         # NAME=VALUE over every case

    [[scenes]]
    path = "../assets/scenes/*/*.gl*"     # a file or a glob, relative to the manifest

    [tolerance]                           # global; [[tolerance.cases]] override by match
    rmse = 0.002
    max_abs = 0.05
    threshold = 0.01
    fraction = 0.001

Paths are relative to the manifest's folder. Every mistake is a :class:`ManifestError`: one
line naming the file, the field and the fix.
"""

from __future__ import annotations

import fnmatch
import glob
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from app import PRESET_DIR
from app.algorithms import ALGOS
from app.params import ParamError, parse_assignments

FORMAT = "aostudio-regress"
VERSION = 1
VIEWS = ("raw", "filtered", "lit")
SCENE_SUFFIXES = (".gltf", ".glb")
FLOAT32_MAX = 3.4028234663852886e38
MAX_SIDE = 4096  # px: a regression case is a thumbnail of a level, not a poster
MAX_CASES = 100_000  # renders per manifest: a bound, so a stray glob cannot run for days
TOP_KEYS = {"format", "version", "scenes", "tolerance", "sizes", "methods", "views", "presets"}
TOP_KEYS |= {"cameras", "set"}
SCENE_KEYS = {"path", "sizes", "methods", "views", "presets", "cameras", "set"}
TOLERANCE_KEYS = ("rmse", "max_abs", "threshold", "fraction")
DEFAULT_TOLERANCE = {"rmse": 0.002, "max_abs": 0.05, "threshold": 0.01, "fraction": 0.001}


class ManifestError(ValueError):
    """A mistake in the manifest; the message names the file, the field and the fix."""


@dataclass(frozen=True)
class CameraSpec:
    """How a case's camera is chosen: the file's camera ``index``, an eye ``look_from``
    looking at ``look_at``, or the default (the file's camera 0, else a fit to the bounds)."""

    index: int | None = None
    look_from: tuple[float, float, float] | None = None
    look_at: tuple[float, float, float] | None = None
    fov: float | None = None

    @property
    def label(self) -> str:
        if self.index is not None:
            return f"cam{self.index}"
        if self.look_from is not None:
            return "from(" + ",".join(f"{x:g}" for x in self.look_from) + ")"
        return "default"

    def as_dict(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if v is not None}


@dataclass(frozen=True)
class Tolerance:
    rmse: float
    max_abs: float
    threshold: float  # |ΔA| that counts a pixel as changed
    fraction: float  # of the pixels allowed over ``threshold``

    def as_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass(frozen=True)
class Unit:
    """One render: a scene, camera, preset, method and size; its views are the cases."""

    scene: Path
    scene_label: str
    camera: CameraSpec
    preset: Path | None
    preset_label: str
    method: str
    size: tuple[int, int]
    views: tuple[str, ...]
    sets: tuple[str, ...] = ()

    @property
    def id(self) -> str:
        w, h = self.size
        return f"{self.scene_label}/{self.camera.label}/{self.preset_label}/{self.method}/{w}x{h}"

    def case_id(self, view: str) -> str:
        return f"{self.id}/{view}"


@dataclass
class Manifest:
    path: Path
    units: list[Unit]
    tolerance: Tolerance
    overrides: list[tuple[str, dict]] = field(default_factory=list)  # (match, fields)

    @property
    def case_ids(self) -> list[str]:
        return [u.case_id(v) for u in self.units for v in u.views]

    def tolerance_for(self, case_id: str) -> Tolerance:
        """The global tolerance, with every matching ``[[tolerance.cases]]`` entry applied in
        the order the manifest lists them (a later one wins)."""
        values = self.tolerance.as_dict()
        for match, fields in self.overrides:
            if fnmatch.fnmatchcase(case_id, match):
                values.update(fields)
        return Tolerance(**values)


def _fail(where: Path, field_name: str, problem: str, fix: str) -> ManifestError:
    return ManifestError(f"{where}: {field_name}: {problem}; {fix}")


def _read(path: Path) -> dict:
    suffix = path.suffix.lower()
    if suffix not in (".toml", ".json"):
        raise ManifestError(f"{path}: a manifest is .toml or .json; rename it or convert it")
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise ManifestError(f"{path}: no such manifest; check the path") from None
    except OSError as exc:
        raise ManifestError(f"{path}: cannot read the manifest ({exc.strerror})") from None
    if len(data) > 4 << 20:
        raise ManifestError(f"{path}: {len(data):,} bytes is too large for a manifest; use globs")
    try:
        text = data.decode("utf-8-sig")
        doc = tomllib.loads(text) if suffix == ".toml" else json.loads(text)
    except UnicodeDecodeError:
        raise ManifestError(f"{path}: not UTF-8 text; save it as UTF-8") from None
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise ManifestError(f"{path}: not valid {suffix[1:].upper()} ({exc}); fix it") from None
    if not isinstance(doc, dict):
        raise ManifestError(f"{path}: the top level must be a table/object of fields")
    return doc


def _list(value, where: Path, name: str) -> list:
    if isinstance(value, list | tuple):
        return list(value)
    return [value]


def _sizes(value, where: Path, name: str) -> list[tuple[int, int]]:
    out = []
    for i, item in enumerate(_list(value, where, name)):
        try:
            if isinstance(item, str):
                w, h = (int(x) for x in item.lower().split("x"))
            elif isinstance(item, list) and len(item) == 2:
                w, h = int(item[0]), int(item[1])
            else:
                raise ValueError
        except (ValueError, TypeError):
            raise _fail(where, f"{name}[{i}]", f"{item!r} is not a size", 'write "WxH"') from None
        if not (1 <= w <= MAX_SIDE and 1 <= h <= MAX_SIDE):
            raise _fail(
                where, f"{name}[{i}]", f"{w}x{h} is out of range", f"each side 1..{MAX_SIDE} px"
            )
        out.append((w, h))
    return out


def _choices(value, where: Path, name: str, allowed) -> list[str]:
    out = []
    for i, item in enumerate(_list(value, where, name)):
        if item not in allowed:
            raise _fail(where, f"{name}[{i}]", f"{item!r} is unknown", f"one of {list(allowed)}")
        out.append(item)
    if not out:  # an empty list would render nothing and pass; leaving it out means all
        raise _fail(where, name, "[] names none", f"list some of {list(allowed)} or leave it out")
    return list(dict.fromkeys(out))


def _vec3(value, where: Path, name: str) -> tuple[float, float, float]:
    ok = isinstance(value, list) and len(value) == 3
    ok = ok and all(
        isinstance(x, int | float) and not isinstance(x, bool) and abs(x) <= FLOAT32_MAX
        for x in value
    )  # beyond float32 the shaders see infinity
    if not ok:
        raise _fail(
            where, name, f"{value!r} is not a point", "write [X, Y, Z] in metres, within float32"
        )
    return tuple(float(x) for x in value)


def _cameras(value, where: Path, name: str) -> list[CameraSpec]:
    out = []
    for i, item in enumerate(_list(value, where, name)):
        at = f"{name}[{i}]"
        if item == "default":
            out.append(CameraSpec())
        elif isinstance(item, int) and not isinstance(item, bool):
            if item < 0:
                raise _fail(where, at, f"{item} is negative", "glTF camera indices start at 0")
            out.append(CameraSpec(index=item))
        elif isinstance(item, dict):
            extra = set(item) - {"look_from", "look_at", "fov"}
            if extra or "look_from" not in item:
                raise _fail(
                    where,
                    at,
                    f"fields {sorted(item)}",
                    "give look_from and optionally look_at, fov",
                )
            fov = item.get("fov")
            if fov is not None and not (isinstance(fov, int | float) and 0.01 <= fov <= 179):
                raise _fail(where, f"{at}.fov", f"{fov!r}", "a vertical angle in [0.01, 179]°")
            out.append(
                CameraSpec(
                    look_from=_vec3(item["look_from"], where, f"{at}.look_from"),
                    look_at=_vec3(item["look_at"], where, f"{at}.look_at")
                    if "look_at" in item
                    else None,
                    fov=float(fov) if fov is not None else None,
                )
            )
        else:
            raise _fail(
                where, at, f"{item!r}", 'use "default", a glTF camera index or {look_from = [...]}'
            )
    return out


def _presets(value, where: Path, name: str) -> list[tuple[Path | None, str]]:
    """(file, label) per entry: a shipped profile's name, a file relative to the manifest, or
    "none" (the table defaults and the scene's r alone)."""
    out = []
    for i, item in enumerate(_list(value, where, name)):
        at = f"{name}[{i}]"
        if not isinstance(item, str) or not item:
            raise _fail(where, at, f"{item!r}", "give a shipped profile's name or a preset file")
        if item == "none":
            out.append((None, "none"))
            continue
        shipped = PRESET_DIR / f"{item}.json"
        if "/" not in item and not item.endswith(".json") and shipped.is_file():
            out.append((shipped, item))
            continue
        path = (where.parent / item).resolve()
        if not path.is_file():
            names = sorted(p.stem for p in PRESET_DIR.glob("*.json"))
            raise _fail(where, at, f"{item!r} is no preset file", f"shipped profiles: {names}")
        out.append((path, path.stem))
    return out


def _sets(value, where: Path, name: str) -> list[str]:
    out = []
    for i, item in enumerate(_list(value, where, name)):
        if not isinstance(item, str) or "=" not in item:
            raise _fail(where, f"{name}[{i}]", f"{item!r}", 'write "NAME=VALUE", e.g. "s=8"')
        try:  # here, not in every render: one line before the work, not a failure per case
            parse_assignments([item])
        except ParamError as e:
            raise _fail(
                where, f"{name}[{i}]", str(e), "`aostudio params` lists the ranges"
            ) from None
        out.append(item)
    return out


def _tolerance_fields(doc, where: Path, name: str, allow_match: bool) -> dict:
    if not isinstance(doc, dict):
        raise _fail(where, name, f"{doc!r}", "a table of " + ", ".join(TOLERANCE_KEYS))
    allowed = set(TOLERANCE_KEYS) | ({"match"} if allow_match else {"cases"})
    extra = set(doc) - allowed
    if extra:
        raise _fail(where, f"{name}.{sorted(extra)[0]}", "unknown field", f"use {sorted(allowed)}")
    out = {}
    for k in TOLERANCE_KEYS:
        if k in doc:
            v = doc[k]
            ok = isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            if not ok or v < 0 or (k == "fraction" and v > 1):
                rng = "[0, 1]" if k == "fraction" else ">= 0"
                raise _fail(where, f"{name}.{k}", f"{v!r}", f"a number {rng}")
            out[k] = float(v)
    return out


def _scene_files(pattern: str, where: Path, at: str) -> list[Path]:
    full = str(where.parent / pattern) if not Path(pattern).is_absolute() else pattern
    if glob.has_magic(pattern):
        found = sorted(Path(p).resolve() for p in glob.glob(full, recursive=True))
        found = [p for p in found if p.suffix.lower() in SCENE_SUFFIXES and p.is_file()]
        if not found:
            raise _fail(where, at, f"{pattern!r} matches no .gltf/.glb file", "check the glob")
        return found
    path = Path(full).resolve()
    if path.is_dir():
        raise _fail(
            where, at, f"{pattern!r} is a folder", f'give its scenes as a glob, "{pattern}/*.gl*"'
        )
    if not path.is_file():
        raise _fail(where, at, f"{pattern!r}: no such file", "paths are relative to the manifest")
    if path.suffix.lower() not in SCENE_SUFFIXES:
        raise _fail(where, at, f"{pattern!r} is not .gltf or .glb", "give a glTF scene")
    return [path]


def scene_labels(paths: list[Path]) -> dict[Path, str]:
    """Each scene's name in case ids: its file stem, or more of its path where stems repeat."""
    by_stem: dict[str, list[Path]] = {}
    for p in paths:
        by_stem.setdefault(p.stem, []).append(p)
    out = {}
    for stem, group in by_stem.items():
        if len(group) == 1:
            out[group[0]] = stem
            continue
        depth = 1
        while depth < 32 and len({"_".join(p.parts[-depth - 1 : -1]) for p in group}) < len(group):
            depth += 1
        for p in group:
            out[p] = "_".join([*p.parts[-depth - 1 : -1], stem])
    return out


def load(path: str | Path) -> Manifest:
    """Read and check a manifest; expand its globs into render units."""
    where = Path(path)
    doc = _read(where)
    extra = set(doc) - TOP_KEYS
    if extra:
        raise _fail(where, sorted(extra)[0], "unknown field", f"the fields are {sorted(TOP_KEYS)}")
    if "format" in doc and doc["format"] != FORMAT:
        raise _fail(where, "format", f"{doc['format']!r}", f'write "{FORMAT}"')
    if doc.get("version", VERSION) != VERSION:
        raise _fail(where, "version", f"{doc['version']!r}", f"this tool reads version {VERSION}")
    scenes = doc.get("scenes")
    if not isinstance(scenes, list) or not scenes:
        what = "missing or empty" if not scenes else f"{scenes!r} is not a list"
        raise _fail(where, "scenes", what, 'add [[scenes]] entries with path = "..."')

    def fields(entry: dict, at: str) -> dict:
        def get(key, default):
            return entry.get(key, doc.get(key, default))

        return {
            "sizes": _sizes(get("sizes", ["160x90"]), where, f"{at}sizes"),
            "methods": _choices(get("methods", list(ALGOS)), where, f"{at}methods", ALGOS),
            "views": _choices(get("views", list(VIEWS)), where, f"{at}views", VIEWS),
            "presets": _presets(get("presets", ["none"]), where, f"{at}presets"),
            "cameras": _cameras(get("cameras", ["default"]), where, f"{at}cameras"),
            "sets": _sets(get("set", []), where, f"{at}set"),
        }

    entries = []
    for i, entry in enumerate(scenes):
        at = f"scenes[{i}]"
        if isinstance(entry, str):
            entry = {"path": entry}
        if not isinstance(entry, dict) or not isinstance(entry.get("path"), str):
            raise _fail(where, at, "no path", 'give path = "scene.glb" (or a glob)')
        extra = set(entry) - SCENE_KEYS
        if extra:
            raise _fail(
                where, f"{at}.{sorted(extra)[0]}", "unknown field", f"use {sorted(SCENE_KEYS)}"
            )
        files = _scene_files(entry["path"], where, f"{at}.path")
        entries.append((files, fields(entry, f"{at}.")))
    labels = scene_labels(list(dict.fromkeys(p for files, _ in entries for p in files)))
    units: dict[str, Unit] = {}
    for files, f in entries:
        for scene in files:
            for cam in f["cameras"]:
                for preset, plabel in f["presets"]:
                    for method in f["methods"]:
                        for size in f["sizes"]:
                            u = Unit(
                                scene, labels[scene], cam, preset, plabel, method, size,
                                tuple(f["views"]), tuple(f["sets"]),
                            )  # fmt: skip
                            units.setdefault(u.id, u)  # a scene two globs match: once
                            if len(units) > MAX_CASES:
                                raise _fail(
                                    where, "scenes", f"more than {MAX_CASES:,} renders",
                                    "split the library into several manifests",
                                )  # fmt: skip
    tol = doc.get("tolerance", {})
    base = {**DEFAULT_TOLERANCE, **_tolerance_fields(tol, where, "tolerance", False)}
    overrides = []
    for i, case in enumerate(_list(tol.get("cases", []), where, "tolerance.cases")):
        at = f"tolerance.cases[{i}]"
        fields_ = _tolerance_fields(case, where, at, True)
        match = case.get("match") if isinstance(case, dict) else None
        if not isinstance(match, str) or not match:
            raise _fail(where, f"{at}.match", "missing", 'give match = "*/hbao/*" (a case-id glob)')
        overrides.append((match, fields_))
    return Manifest(where, list(units.values()), Tolerance(**base), overrides)
