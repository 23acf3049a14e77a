"""Where regression images live: the content key of a render, the render cache that lets a
rerun skip what it already rendered, and the baseline folder.

The key of a unit hashes everything its image depends on: the scene's bytes (a .gltf with its
buffers and images), the camera, the preset's text, the ``set`` list, the method, size and
views, the shader sources, the renderer and the tool version. Same key, same image: a rerun
loads it from ``$AOSTUDIO_CACHE/regress`` (or ``~/.cache/aostudio/regress``) instead.

A baseline folder holds ``baseline.json`` (every unit: key, provenance, the files of its views
or its error) and ``images/*.npy`` (float32, lossless: A for raw and filtered, RGB in [0, 1]
for lit).
"""

from __future__ import annotations

import functools
import hashlib
import io
import json
import re
from pathlib import Path

import numpy as np

from app.analysis.reference import cache_dir as reference_cache_dir
from app.batch.manifest import Unit
from app.batch.render import UnitResult
from app.fileio import atomic_write, atomic_write_bytes, atomic_write_text

BASELINE_FORMAT = "aostudio-regress-baseline"
BASELINE_VERSION = 1
BASELINE_FILE = "baseline.json"
KEY_VERSION = 1  # bump when what a unit renders changes without its inputs changing


class BaselineError(ValueError):
    pass


@functools.cache
def _scene_digest(path: str, mtime_ns: int, size: int) -> str:
    """The scene file's bytes, and for a .gltf the files its buffers and images name."""
    p = Path(path)
    h = hashlib.sha256(p.read_bytes())
    if p.suffix.lower() == ".gltf":
        try:
            doc = json.loads(p.read_text(encoding="utf-8-sig"))
        except (OSError, ValueError):
            doc = {}
        uris = [
            x.get("uri")
            for k in ("buffers", "images")
            for x in (doc.get(k) or [])
            if isinstance(x, dict)
        ]
        for uri in sorted(u for u in uris if isinstance(u, str) and not u.startswith("data:")):
            f = p.parent / uri
            h.update(uri.encode() + b"\0")
            if f.is_file():
                h.update(f.read_bytes())
    return h.hexdigest()


def scene_digest(path: Path) -> str:
    st = path.stat()
    return _scene_digest(str(path), st.st_mtime_ns, st.st_size)


def unit_key(unit: Unit, shader_digest: str, preset_text: str | None, renderer: str, tool) -> str:
    doc = {
        "key": KEY_VERSION,
        "tool": tool,
        "scene": scene_digest(unit.scene),
        "camera": unit.camera.as_dict(),
        "preset": hashlib.sha256(preset_text.encode()).hexdigest() if preset_text else None,
        "set": list(unit.sets),
        "method": unit.method,
        "size": list(unit.size),
        "views": list(unit.views),
        "shaders": shader_digest,
        "renderer": renderer,
    }
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


# -- the render cache -----------------------------------------------------------------------------
def cache_dir() -> Path:
    return reference_cache_dir().parent / "regress"


def cached(key: str, unit: Unit) -> UnitResult | None:
    path = cache_dir() / f"{key}.npz"
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            prov = json.loads(bytes(z["provenance"]).decode())
            images = {v: np.array(z[f"view_{v}"], np.float32) for v in unit.views}
    except (OSError, ValueError, KeyError):
        return None  # unreadable: render again (and overwrite it)
    return UnitResult(unit.id, key, images, provenance=prov, cached=True)


def store(result: UnitResult) -> None:
    """Keep a successful render for the next run (best effort: a full disk only costs time)."""
    if result.error is not None or result.cached:
        return
    buf = io.BytesIO()
    arrays = {f"view_{v}": a for v, a in result.images.items()}
    prov = np.frombuffer(json.dumps(result.provenance).encode(), np.uint8)
    np.savez(buf, provenance=prov, **arrays)
    try:
        atomic_write_bytes(cache_dir() / f"{result.key}.npz", buf.getvalue())
    except OSError:
        pass


# -- the baseline folder --------------------------------------------------------------------------
def slug(text: str) -> str:
    """A file name for a case id: readable, and unique through a short hash of the id."""
    short = hashlib.sha1(text.encode()).hexdigest()[:8]
    return re.sub(r"[^A-Za-z0-9._-]+", "_", text.replace("/", "__"))[:150] + "-" + short


def write_npy(path: Path, array: np.ndarray) -> None:
    def write(tmp: str) -> None:
        with open(tmp, "wb") as f:
            np.save(f, np.ascontiguousarray(array, np.float32))

    atomic_write(path, write)


def write_baseline(folder: Path, doc: dict, results: list[UnitResult]) -> None:
    units = {}
    for res in results:
        entry = {"key": res.key, "provenance": res.provenance}
        if res.error is not None:
            entry["error"] = res.error
            entry["error_kind"] = res.error_kind
        else:
            entry["files"] = {}
            for view, img in res.images.items():
                name = f"images/{slug(f'{res.unit_id}/{view}')}.npy"
                write_npy(folder / name, img)
                entry["files"][view] = name
        units[res.unit_id] = entry
    doc = {"format": BASELINE_FORMAT, "version": BASELINE_VERSION, **doc, "units": units}
    atomic_write_text(folder / BASELINE_FILE, json.dumps(doc, indent=1, sort_keys=False) + "\n")


def read_baseline(folder: Path) -> dict:
    path = Path(folder) / BASELINE_FILE
    if not Path(folder).is_dir():
        raise BaselineError(f"--baseline {folder}: no such folder; record one with regress record")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise BaselineError(
            f"--baseline {folder}: no {BASELINE_FILE} in it; record one with `aostudio regress "
            "record MANIFEST --out DIR`"
        ) from None
    except (OSError, ValueError) as exc:
        raise BaselineError(f"{path}: unreadable ({exc}); record the baseline again") from None
    ok = isinstance(doc, dict) and doc.get("format") == BASELINE_FORMAT
    if not ok or not isinstance(doc.get("units"), dict):
        raise BaselineError(f"{path}: not a regression baseline; record one with regress record")
    if doc.get("version") != BASELINE_VERSION:
        raise BaselineError(
            f"{path}: baseline version {doc.get('version')!r}; this tool reads "
            f"{BASELINE_VERSION}: record it again"
        )
    return doc


def baseline_image(folder: Path, entry: dict, view: str) -> np.ndarray | None:
    name = (entry.get("files") or {}).get(view)
    if not isinstance(name, str):
        return None
    path = (Path(folder) / name).resolve()
    if not path.is_relative_to(Path(folder).resolve()):
        return None
    try:
        return np.load(path, allow_pickle=False).astype(np.float32)
    except (OSError, ValueError):
        return None
