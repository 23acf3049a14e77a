"""glTF → a GL-free Scene holding only what AO needs.

Contract (used by the GPU passes):

- ``Scene.meshes``: list of :class:`Mesh`, already in world space (node transforms flattened).
- ``Mesh.positions``: (N, 3) float32, world space, metres (glTF units).
- ``Mesh.normals``:   (N, 3) float32, unit length, finite everywhere (taken from the file when
  valid, recomputed per vertex from area-weighted face normals where missing or non-finite).
- ``Mesh.indices``:   (M, 3) uint32 triangles; zero-area triangles may remain (harmless).
- ``Mesh.uv``:        (N, 2) float32 or None (only kept for alpha-masked meshes).
- ``Mesh.alpha``:     :class:`AlphaMask` or None. Only glTF ``alphaMode: MASK`` is modelled.
- ``Scene.cameras``:  list of :class:`app.camera.Camera` from the file, in file order.
- ``Scene.bounds``:   (2, 3) float64 min/max corner over all meshes.

Details:

- One :class:`Mesh` per (scene-graph node, glTF primitive): an instanced glTF mesh appears once
  per node that uses it, named after the node (``name[i]`` for primitive i of a multi-primitive
  mesh). Meshes come in depth-first node order from the file's scene roots.
  A node whose matrix has a negative determinant (mirroring) gets its triangle winding flipped,
  so counter-clockwise stays front-facing; normals go through the inverse-transpose.
- Texture convention (glTF's, *not* trimesh's): ``uv`` is TEXCOORD_0 as in the file, origin at
  the top-left of the image, v pointing down; ``AlphaMask.texture`` row 0 is the top row of the
  image as stored, so texel = (u·w, v·h). Uploading ``texture`` row 0 first to GL and sampling
  with ``uv`` unchanged is therefore correct. (trimesh flips v on load; we undo that.)
  ``KHR_texture_transform`` on the mask's baseColorTexture is baked into ``uv``.
- ``uv`` is not None exactly when ``alpha`` is not None and ``alpha.texture`` is not None; a MASK
  texture without an alpha channel counts as no texture (only ``factor`` matters then).
  The masked test is ``factor · texture/255 < cutoff`` ⇒ discard.
- BLEND and OPAQUE materials are treated as opaque (``alpha`` None).
- Cameras: perspective camera nodes reachable from the file's scene, in node order; the glTF
  camera looks down its local −z with +y up. ``target`` lies on the view ray at the depth of
  the scene centre. ``far`` is ``inf`` when the file has no ``zfar``.
- Geometry is decoded by trimesh (``process=False``, vertices as in the file); node transforms
  come from our own walk of the glTF node tree (trimesh's graph drops the first camera node,
  any mesh on it, and its children's link to the root), falling back to trimesh's graph if its
  geometry names cannot be matched to the file's primitives. ``bounds`` cover the vertices
  that triangles reference. ``content_hash`` covers geometry, masks and sidedness, not names
  or cameras.
- Problems that do not stop loading (dropped NaN triangles, orthographic cameras, unused missing
  images, trimesh warnings) are reported with ``warnings.warn`` (:class:`SceneWarning`), naming
  the file. Problems that do stop it raise :class:`SceneError`: "<path>: <reason>[; <fix>]".
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import json
import logging
import math
import re
import struct
import warnings
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import unquote

import numpy as np

from app.camera import Camera, fit_to_bounds
from app.fileio import InputError, read_limited
from app.interrupts import deferred, shielded

__all__ = [
    "AlphaMask",
    "Mesh",
    "Scene",
    "SceneError",
    "SceneWarning",
    "load_scene",
    "sample_scenes",
]

_GLB_MAGIC = b"glTF"
_CHUNK_JSON = 0x4E4F534A
_CHUNK_BIN = 0x004E4942
# Bytes per component (componentType) and components per element (type) of an accessor.
_COMPONENT_BYTES = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}
_TYPE_COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
_MODE_NAMES = {
    0: "POINTS",
    1: "LINES",
    2: "LINE_LOOP",
    3: "LINE_STRIP",
    4: "TRIANGLES",
    5: "TRIANGLE_STRIP",
    6: "TRIANGLE_FAN",
}
# Primitive modes trimesh 5.x turns into geometry (others it skips silently).
_TRIMESH_MODES = (0, 1, 4, 5)
_UNSUPPORTED_REQUIRED = {
    "EXT_meshopt_compression": "re-export it without meshopt compression",
    "KHR_mesh_quantization": "re-export it with float positions/normals (no quantization)",
}


class SceneError(Exception):
    """Loading failed. The message is ``"<path>: <reason>[; <fix>]"``."""

    def __init__(self, path: Path | str, reason: str, fix: str | None = None):
        self.path = Path(path)
        self.reason = reason
        self.fix = fix
        super().__init__(f"{path}: {reason}" + (f"; {fix}" if fix else ""))


class SceneWarning(UserWarning):
    """Something in the file was skipped or repaired; the scene still loaded."""


@dataclass
class AlphaMask:
    """glTF ``alphaMode: MASK``: a fragment is discarded when ``factor·texture/255 < cutoff``."""

    texture: np.ndarray | None  # (h, w) uint8 alpha of baseColorTexture; row 0 = top of image
    factor: float  # baseColorFactor[3]
    cutoff: float  # alphaCutoff (glTF default 0.5)


@dataclass
class Mesh:
    name: str
    positions: np.ndarray  # (N, 3) float32 world space
    normals: np.ndarray  # (N, 3) float32 unit, finite
    indices: np.ndarray  # (M, 3) uint32
    uv: np.ndarray | None  # (N, 2) float32 TEXCOORD_0, glTF convention (v down); masked only
    alpha: AlphaMask | None
    double_sided: bool

    @property
    def triangle_count(self) -> int:
        return int(len(self.indices))


@dataclass
class Scene:
    path: Path | None
    name: str
    meshes: list[Mesh]
    cameras: list[Camera]
    bounds: np.ndarray  # (2, 3) float64

    @property
    def triangle_count(self) -> int:
        return sum(len(m.indices) for m in self.meshes)

    @property
    def diagonal(self) -> float:
        """Length of the bounding-box diagonal (metres)."""
        return float(np.linalg.norm(self.bounds[1] - self.bounds[0]))

    @property
    def centre(self) -> np.ndarray:
        return (self.bounds[0] + self.bounds[1]) / 2.0

    def content_hash(self) -> str:
        """SHA-1 hex digest of everything that affects AO (arrays, masks, sidedness).

        Stable across runs and machines (little-endian bytes of the float32/uint32 arrays)."""
        h = hashlib.sha1()

        def arr(a: np.ndarray | None, dtype: str) -> None:
            if a is None:
                h.update(b"none;")
                return
            a = np.ascontiguousarray(a, dtype=dtype)
            h.update(f"{dtype}{a.shape};".encode())
            h.update(a.tobytes())

        h.update(f"meshes={len(self.meshes)};".encode())
        for m in self.meshes:
            arr(m.positions, "<f4")
            arr(m.normals, "<f4")
            arr(m.indices, "<u4")
            arr(m.uv, "<f4")
            if m.alpha is None:
                h.update(b"opaque;")
            else:
                h.update(struct.pack("<dd", m.alpha.factor, m.alpha.cutoff))
                arr(m.alpha.texture, "u1")
            h.update(b"ds1;" if m.double_sided else b"ds0;")
        return h.hexdigest()

    def default_camera(self, aspect: float = 16 / 9) -> Camera:
        """The file's first camera if it has one, else a camera that frames the bounds."""
        if self.cameras:
            return self.cameras[0]
        return fit_to_bounds(self.bounds, aspect=aspect)


# --------------------------------------------------------------------------------------------
# Reading the glTF JSON ourselves (validation, cameras, materials, which primitives have normals)
# --------------------------------------------------------------------------------------------


# The largest .gltf/.glb (and external buffer) read: the whole file is held in memory.
MAX_SCENE_BYTES = 2 << 30


def _read_gltf_json(path: Path) -> dict:
    if not path.exists():
        raise SceneError(path, "file not found", "check the path")
    if not path.is_file():
        kind = "a folder" if path.is_dir() else "a device, FIFO or socket"
        raise SceneError(path, f"is {kind}, not a regular file", "give a .gltf or .glb file")
    suffix = path.suffix.lower()
    if suffix not in (".gltf", ".glb"):
        raise SceneError(path, f"unsupported file type '{path.suffix}'", "expected .gltf or .glb")
    try:
        data = read_limited(path, MAX_SCENE_BYTES, "scene")
    except InputError as e:
        raise SceneError(path, str(e)) from None
    except OSError as e:
        raise SceneError(path, f"cannot read file ({e.strerror or e})") from e

    if suffix == ".glb":
        if data[:4] != _GLB_MAGIC:
            raise SceneError(
                path,
                f"not a binary glTF (magic {data[:4]!r}, expected {_GLB_MAGIC!r})",
                "if it is a JSON glTF, rename it to .gltf" if data.lstrip()[:1] == b"{" else None,
            )
        if len(data) < 20:
            raise SceneError(path, "truncated GLB (shorter than its 20-byte header)")
        version, _length, chunk_len, chunk_type = struct.unpack_from("<4I", data, 4)
        if version != 2:
            raise SceneError(path, f"GLB version {version} is not supported", "use glTF 2.0")
        if chunk_type != _CHUNK_JSON:
            raise SceneError(path, "GLB's first chunk is not JSON")
        if 20 + chunk_len > len(data):
            raise SceneError(path, "truncated GLB (JSON chunk runs past the end of the file)")
        text = data[20 : 20 + chunk_len]
    else:
        if data[:4] == _GLB_MAGIC:
            raise SceneError(path, "file is a binary glTF", "rename it to .glb")
        text = data

    try:
        gltf = json.loads(text.decode("utf-8-sig"))
    except UnicodeDecodeError as e:
        raise SceneError(path, f"not a glTF (not UTF-8 JSON text: {e.reason})") from e
    except json.JSONDecodeError as e:
        raise SceneError(
            path,
            f"malformed JSON (line {e.lineno}, column {e.colno}: "
            f"{e.msg.removesuffix(' at').removesuffix(' starting')})",
        ) from e
    if not isinstance(gltf, dict) or not ("asset" in gltf or "meshes" in gltf):
        raise SceneError(path, "not a glTF (JSON without 'asset' or 'meshes')")
    version = str((gltf.get("asset") or {}).get("version", "2.0"))
    if not version.startswith("2"):
        raise SceneError(path, f"glTF version {version} is not supported", "convert it to 2.0")
    return gltf


def _local_file(path: Path, uri: str, what: str = "a") -> Path | None:
    """The local file a relative URI names (None for data URIs). ``what`` names the entry
    ("buffer 0", "image 2") in the error for a URI outside the scene's folder."""
    if not isinstance(uri, str):
        raise SceneError(path, f"{what} uri {uri!r} is not a string")
    if uri.startswith("data:"):
        return None
    if re.match(r"^[a-zA-Z][a-zA-Z0-9+.-]+://", uri):
        raise SceneError(
            path, f"remote URI '{uri}' is not supported", "download it beside the file"
        )
    name = unquote(uri)
    folder = path.parent.resolve()
    if (
        Path(name).is_absolute()
        or re.match(r"^[a-zA-Z]:[\\/]", name)
        or not (folder / name).resolve().is_relative_to(folder)
    ):
        raise SceneError(
            path,
            f"{what} uri '{uri}' points outside the scene's folder (only files in {path.parent} "
            "or below it are read)",
            "copy the file next to the .gltf and give its name as the uri",
        )
    for candidate in (path.parent / name, path.parent / uri):
        if candidate.is_file():
            return candidate
    return path.parent / unquote(uri)


def _image_index(gltf: dict, texture_info: dict | None) -> int | None:
    if not isinstance(texture_info, dict) or "index" not in texture_info:
        return None
    try:
        tex = gltf["textures"][texture_info["index"]]
    except (KeyError, IndexError, TypeError):
        return None
    source = tex.get("source")
    for ext in (tex.get("extensions") or {}).values():
        if isinstance(ext, dict) and "source" in ext and source is None:
            source = ext["source"]
    return source


def _mask_image_indices(gltf: dict) -> set[int]:
    """Images that the alpha test needs: baseColorTexture of MASK materials."""
    needed = set()
    for mat in gltf.get("materials", []):
        if mat.get("alphaMode") == "MASK":
            info = (mat.get("pbrMetallicRoughness") or {}).get("baseColorTexture")
            idx = _image_index(gltf, info)
            if idx is not None:
                needed.add(idx)
    return needed


def _check_external_files(path: Path, gltf: dict) -> None:
    for i, buf in enumerate(gltf.get("buffers", [])):
        uri = buf.get("uri")
        if uri is None:
            if path.suffix.lower() != ".glb" or i != 0:
                raise SceneError(path, f"buffer {i} has no uri")
            continue
        local = _local_file(path, uri, f"buffer {i}")
        if local is not None and not local.is_file():
            if local.exists():  # a FIFO or a device: trimesh would block or read forever
                raise SceneError(path, f"buffer {i} '{uri}' is not a regular file")
            raise SceneError(
                path,
                f"missing buffer file '{uri}' (expected at {local})",
                "copy it next to the .gltf",
            )
        if local is not None and local.stat().st_size > MAX_SCENE_BYTES:
            raise SceneError(
                path,
                f"buffer {i} '{uri}' is larger than a scene may be ({MAX_SCENE_BYTES:,} bytes)",
            )
    needed = _mask_image_indices(gltf)
    unused_missing = []
    for i, img in enumerate(gltf.get("images", [])):
        uri = img.get("uri")
        local = _local_file(path, uri, f"image {i}") if uri is not None else None
        if local is None or local.is_file():
            continue
        if i in needed:
            raise SceneError(
                path,
                f"missing image file '{uri}' (expected at {local}), the alpha mask of a "
                "MASK material",
                "copy it next to the .gltf",
            )
        unused_missing.append(f"'{uri}'")
    if unused_missing:
        warnings.warn(
            f"{path}: missing image(s) {', '.join(unused_missing)} ignored (AO does not use them)",
            SceneWarning,
            stacklevel=3,
        )
    for ext in gltf.get("extensionsRequired", []) or []:
        if ext in _UNSUPPORTED_REQUIRED:
            raise SceneError(
                path, f"requires unsupported extension {ext}", _UNSUPPORTED_REQUIRED[ext]
            )
    _check_structure(path, gltf)


def _glb_bin_length(path: Path) -> int | None:
    """Length of a GLB's BIN chunk (None when it has none), read from the chunk headers."""
    with open(path, "rb") as f:
        head = f.read(20)
        json_len = struct.unpack_from("<I", head, 12)[0]
        f.seek(20 + json_len)
        chunk = f.read(8)
    if len(chunk) < 8:
        return None
    length, kind = struct.unpack("<2I", chunk)
    if kind != _CHUNK_BIN:
        return None
    return max(0, min(length, path.stat().st_size - 28 - json_len))


def _data_uri_length(uri: str) -> int | None:
    head, _, payload = uri.partition(",")
    if ";base64" not in head:
        return len(unquote(payload).encode("latin-1", "replace"))
    try:
        return len(base64.b64decode(payload))
    except (binascii.Error, ValueError):
        return None


def _accessor_users(gltf: dict) -> dict[int, str]:
    """accessor index → what reads it ("POSITION of mesh 'name'"), for error messages."""
    users: dict[int, str] = {}
    for mi, m in enumerate(gltf.get("meshes") or []):
        if not isinstance(m, dict):
            continue
        label = m.get("name", mi)
        for p in m.get("primitives") or []:
            if not isinstance(p, dict):
                continue
            for attr, acc in (p.get("attributes") or {}).items():
                if isinstance(acc, int):
                    users.setdefault(acc, f"{attr} of mesh '{label}'")
            if isinstance(p.get("indices"), int):
                users.setdefault(p["indices"], f"the indices of mesh '{label}'")
    return users


def _check_structure(path: Path, gltf: dict) -> None:
    """Buffers as long as they say, buffer views inside their buffers, accessors inside their
    views: trimesh would fail on these with an AssertionError or read garbage. Entries with
    the wrong JSON types are left to the loader (its error is wrapped by load_scene)."""
    buffers = gltf.get("buffers") or []
    views = gltf.get("bufferViews") or []
    accessors = gltf.get("accessors") or []
    if not all(isinstance(x, list) for x in (buffers, views, accessors)):
        return
    declared: list[int | None] = []
    for i, buf in enumerate(buffers):
        length = buf.get("byteLength") if isinstance(buf, dict) else None
        if not isinstance(length, int) or isinstance(length, bool):
            declared.append(None)
            continue
        declared.append(length)
        uri = buf.get("uri")
        if uri is None:
            actual = _glb_bin_length(path) if path.suffix.lower() == ".glb" else None
            where = "the GLB's binary chunk"
        elif uri.startswith("data:"):
            actual = _data_uri_length(uri)
            where = "its data URI"
        else:
            local = _local_file(path, uri, f"buffer {i}")
            actual = local.stat().st_size if local is not None and local.is_file() else None
            where = f"'{uri}'"
        if uri is None and actual is None and length > 0:
            raise SceneError(
                path,
                f"buffer {i} needs {length} bytes but the GLB has no binary chunk",
                "the file is truncated; export or download it again",
            )
        if actual is not None and actual < length:
            raise SceneError(
                path,
                f"buffer {i} ({where}) has {actual} bytes, fewer than its byteLength {length}",
                "the file is truncated; export or download it again",
            )
    view_len: list[int | None] = []
    for i, view in enumerate(views):
        try:
            b = view["buffer"]
            off = int(view.get("byteOffset", 0))
            length = int(view["byteLength"])
        except (KeyError, TypeError, ValueError, AttributeError):
            view_len.append(None)
            continue
        if not isinstance(b, int) or not 0 <= b < len(buffers):
            raise SceneError(
                path, f"bufferView {i} names buffer {b!r}, but the file has {len(buffers)}"
            )
        view_len.append(length)
        size = declared[b]
        if size is not None and (off < 0 or length < 0 or off + length > size):
            raise SceneError(
                path,
                f"bufferView {i} (bytes {off}..{off + length}) runs past the end of buffer {b} "
                f"({size} bytes)",
                "check the file with the Khronos glTF-Validator",
            )
    users = _accessor_users(gltf)
    for i, acc in enumerate(accessors):
        if not isinstance(acc, dict) or "bufferView" not in acc:
            continue  # sparse-only or malformed: left to the loader
        v = acc["bufferView"]
        who = f" ({users[i]})" if i in users else ""
        if not isinstance(v, int) or not 0 <= v < len(views):
            raise SceneError(
                path, f"accessor {i}{who} names bufferView {v!r}, but the file has {len(views)}"
            )
        try:
            count = int(acc["count"])
            elem = _COMPONENT_BYTES[acc["componentType"]] * _TYPE_COMPONENTS[acc["type"]]
            off = int(acc.get("byteOffset", 0))
            stride = int(views[v].get("byteStride") or elem)
        except (KeyError, TypeError, ValueError, AttributeError):
            continue
        if count <= 0 or view_len[v] is None:
            continue
        need = off + stride * (count - 1) + elem
        if need > view_len[v]:
            raise SceneError(
                path,
                f"accessor {i}{who}: {count} × {acc['type']} needs {need} bytes of bufferView "
                f"{v}, which has {view_len[v]}",
                "the file is damaged; check it with the Khronos glTF-Validator",
            )


def _trimesh():
    """trimesh, imported so that a Ctrl-C during the import is not lost: trimesh catches
    BaseException around its optional imports, so the interrupt is held until it is done."""
    import sys

    if "trimesh" not in sys.modules:
        with deferred():
            import trimesh  # noqa: F401
    import trimesh

    return trimesh


def _primitive_keys(gltf: dict) -> dict[str, tuple[int, int]]:
    """trimesh geometry name → (mesh index, primitive index), by replaying trimesh 5.x's naming
    (``util.unique_name`` per primitive, in file order). Verified by the caller."""
    unique_name = _trimesh().util.unique_name

    names: dict[str, tuple[int, int]] = {}
    counts: dict = {}
    for mi, m in enumerate(gltf.get("meshes", [])):
        for pi, p in enumerate(m.get("primitives", [])):
            name = unique_name(m.get("name", "GLTF"), names, counts=counts)
            if p.get("mode", 4) in _TRIMESH_MODES:
                names[name] = (mi, pi)
    return names


def _verified_keys(gltf: dict, tm) -> dict[str, tuple[int, int]]:
    """:func:`_primitive_keys`, checked against the geometry trimesh actually produced
    (every name present with the primitive's vertex count); {} when they disagree."""
    keys = _primitive_keys(gltf)
    accessors = gltf.get("accessors", [])
    for name, (mi, pi) in keys.items():
        geom = tm.geometry.get(name)
        prim = gltf["meshes"][mi]["primitives"][pi]
        try:
            count = accessors[prim["attributes"]["POSITION"]]["count"]
        except (KeyError, IndexError, TypeError):
            return {}
        if geom is None or len(getattr(geom, "vertices", ())) != count:
            return {}
    return keys


def _quat_matrix(q) -> np.ndarray:
    x, y, z, w = (float(c) for c in q)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if n == 0.0 or not math.isfinite(n):
        return np.eye(3)
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _node_local_matrix(node: dict) -> np.ndarray:
    if "matrix" in node:
        return np.asarray(node["matrix"], dtype=np.float64).reshape(4, 4).T  # column-major
    m = np.eye(4)
    rs = _quat_matrix(node.get("rotation", (0.0, 0.0, 0.0, 1.0)))
    m[:3, :3] = rs * np.asarray(node.get("scale", (1.0, 1.0, 1.0)), dtype=np.float64)
    m[:3, 3] = np.asarray(node.get("translation", (0.0, 0.0, 0.0)), dtype=np.float64)
    return m


def _node_world_matrices(gltf: dict) -> dict[int, np.ndarray]:
    """World matrix of every node reachable from the default scene's roots (first visit wins)."""
    nodes = gltf.get("nodes", [])
    scenes = gltf.get("scenes", [])
    if scenes:
        scene = scenes[gltf.get("scene", 0)] if gltf.get("scene", 0) < len(scenes) else scenes[0]
        roots = scene.get("nodes", [])
    else:  # no scenes: every node that is nobody's child is a root
        children = {c for n in nodes for c in n.get("children", [])}
        roots = [i for i in range(len(nodes)) if i not in children]
    world: dict[int, np.ndarray] = {}
    stack = [(r, np.eye(4)) for r in reversed(roots)]
    while stack:
        idx, parent = stack.pop()
        if idx in world or not (0 <= idx < len(nodes)):
            continue
        with np.errstate(over="ignore", invalid="ignore"):
            m = parent @ _node_local_matrix(nodes[idx])
        world[idx] = m
        stack.extend((c, m) for c in reversed(nodes[idx].get("children", [])))
    return world


def _parse_cameras(
    path: Path, gltf: dict, world: dict[int, np.ndarray], centre: np.ndarray, diagonal: float
) -> list[Camera]:
    cams = gltf.get("cameras", [])
    nodes = gltf.get("nodes", [])
    result = []
    for ni in sorted(world):
        node = nodes[ni]
        if "camera" not in node:
            continue
        try:
            cam = cams[node["camera"]]
        except (IndexError, TypeError):
            warnings.warn(
                f"{path}: node {ni} names a missing camera; skipped", SceneWarning, stacklevel=4
            )
            continue
        label = cam.get("name") or node.get("name") or f"camera{node['camera']}"
        if cam.get("type") != "perspective" or "perspective" not in cam:
            warnings.warn(
                f"{path}: camera '{label}' is {cam.get('type', 'untyped')}, only perspective "
                "cameras are supported; skipped",
                SceneWarning,
                stacklevel=4,
            )
            continue
        persp = cam["perspective"]
        yfov = float(persp.get("yfov", float("nan")))
        if not (0.0 < yfov < math.pi):
            warnings.warn(
                f"{path}: camera '{label}' has invalid yfov {yfov}; skipped",
                SceneWarning,
                stacklevel=4,
            )
            continue
        m = world[ni]
        pos = m[:3, 3]
        back, up = m[:3, 2], m[:3, 1]
        nb, nu = np.linalg.norm(back), np.linalg.norm(up)
        if not (np.isfinite(pos).all() and nb > 0 and nu > 0 and np.isfinite([nb, nu]).all()):
            warnings.warn(
                f"{path}: camera '{label}' has a degenerate transform; skipped",
                SceneWarning,
                stacklevel=4,
            )
            continue
        fwd = -back / nb
        depth = float(np.dot(centre - pos, fwd))
        if not depth > 0.0:
            depth = max(float(np.linalg.norm(centre - pos)), diagonal / 2.0)
        znear = float(persp.get("znear", 0.0))
        if not (znear > 0.0 and math.isfinite(znear)):
            znear = diagonal * 1e-3  # scale-free: a 1 µm scene gets a 1 nm near plane
        zfar = float(persp["zfar"]) if "zfar" in persp else math.inf
        if not zfar > znear:
            zfar = math.inf
        result.append(
            Camera(
                position=tuple(float(c) for c in pos),
                target=tuple(float(c) for c in pos + fwd * depth),
                fov_y=math.degrees(yfov),
                near=znear,
                far=zfar,
                up=tuple(float(c) for c in up / nu),
                name=str(label),
            )
        )
    return result


# --------------------------------------------------------------------------------------------
# trimesh
# --------------------------------------------------------------------------------------------


class _Collect(logging.Handler):
    def __init__(self):
        super().__init__(level=logging.WARNING)
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append(record)


@contextmanager
def _quiet_trimesh():
    """Keep trimesh's logger off the console during a load; yields the collected records."""
    logger = logging.getLogger("trimesh")
    saved = logger.handlers[:], logger.propagate
    collect = _Collect()
    logger.handlers = [collect]
    logger.propagate = False
    try:
        yield collect.records
    finally:
        logger.handlers, logger.propagate = saved


def _trimesh_load(path: Path):
    trimesh = _trimesh()

    with _quiet_trimesh() as records:
        try:
            with shielded():  # its loaders catch BaseException too: keep Ctrl-C working
                tm = trimesh.load(str(path), force="scene", process=False)
        except SceneError:
            raise
        except Exception as e:  # trimesh raises anything from KeyError to AssertionError
            detail = str(e) or type(e).__name__
            raise SceneError(
                path,
                f"trimesh could not load it ({type(e).__name__}: {detail})",
                "check the file with the Khronos glTF-Validator",
            ) from e
    messages = [rec.getMessage() for rec in records]
    if any("didn't decode" in m for m in messages):
        raise SceneError(
            path,
            "compressed geometry could not be decoded (trimesh: " + "; ".join(messages) + ")",
            "pip install DracoPy, or re-export it without mesh compression",
        )
    for msg in messages:
        warnings.warn(f"{path}: trimesh: {msg}", SceneWarning, stacklevel=3)
    return tm


def _alpha_channel(img) -> np.ndarray | None:
    """(h, w) uint8 alpha of a PIL image, row 0 = top; None when it has no alpha."""
    if img is None:
        return None
    if "A" in img.getbands():
        a = img.getchannel("A")
    elif "transparency" in img.info:
        a = img.convert("RGBA").getchannel("A")
    else:
        return None
    return np.ascontiguousarray(np.asarray(a, dtype=np.uint8))


def _texture_transform(uv: np.ndarray, info: dict) -> np.ndarray:
    tt = (info.get("extensions") or {}).get("KHR_texture_transform")
    if not isinstance(tt, dict):
        return uv
    ox, oy = tt.get("offset", (0.0, 0.0))
    sx, sy = tt.get("scale", (1.0, 1.0))
    r = float(tt.get("rotation", 0.0))
    c, s = math.cos(r), math.sin(r)
    su, sv = uv[:, 0] * sx, uv[:, 1] * sy
    return np.stack([c * su + s * sv + ox, -s * su + c * sv + oy], axis=1)


@dataclass
class _Prepared:
    """One glTF primitive in its local frame, float64/int64, bad triangles already dropped."""

    positions: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None  # from the file, unvalidated
    uv: np.ndarray | None
    alpha: AlphaMask | None
    double_sided: bool
    nonfinite: int = 0  # triangles dropped for NaN/Inf positions


def _material_info(gltf: dict, key: tuple[int, int] | None) -> dict | None:
    if key is None:
        return None
    try:
        prim = gltf["meshes"][key[0]]["primitives"][key[1]]
        return gltf["materials"][prim["material"]] if "material" in prim else {}
    except (KeyError, IndexError, TypeError):
        return None


def _prepare(path: Path, gltf: dict, geom, key: tuple[int, int] | None, label: str, alphas):
    positions = np.asarray(geom.vertices, dtype=np.float64)
    faces = np.asarray(geom.faces, dtype=np.int64).reshape(-1, 3)
    # trimesh keeps the file's NORMAL accessor only in its cache (reading
    # ``geom.vertex_normals`` would silently compute new ones when it is absent).
    normals = None
    if "vertex_normals" in geom._cache:
        normals = np.asarray(geom._cache["vertex_normals"], dtype=np.float64)
        if normals.shape != positions.shape:
            normals = None

    n = len(positions)
    bad_v = ~np.isfinite(positions).all(axis=1)
    n_nan = 0
    bad_f = ((faces < 0) | (faces >= n)).any(axis=1)
    n_range = int(bad_f.sum())
    if bad_v.any():
        bad_f |= bad_v[np.clip(faces, 0, max(n - 1, 0))].any(axis=1)
    if bad_f.any() or bad_v.any():
        n_nan = int(bad_f.sum()) - n_range
        if n_nan and n_nan < len(faces):  # all of them: the caller says so (skip or error)
            warnings.warn(
                f"{path}: mesh '{label}': dropped {n_nan} triangles with non-finite positions",
                SceneWarning,
                stacklevel=5,
            )
        if n_range:
            warnings.warn(
                f"{path}: mesh '{label}': dropped {n_range} triangles with out-of-range indices",
                SceneWarning,
                stacklevel=5,
            )
        faces = faces[~bad_f]
        keep = ~bad_v
        remap = np.cumsum(keep) - 1
        faces = remap[faces]
        positions = positions[keep]
        normals = normals[keep] if normals is not None else None
    else:
        keep = None

    mat = getattr(getattr(geom, "visual", None), "material", None)
    info = _material_info(gltf, key)
    if info is not None:
        pbr = info.get("pbrMetallicRoughness") or {}
        mode = info.get("alphaMode", "OPAQUE")
        double_sided = bool(info.get("doubleSided", False))
        factor = float((pbr.get("baseColorFactor") or (1.0, 1.0, 1.0, 1.0))[3])
        cutoff = float(info.get("alphaCutoff", 0.5))
        tex_info = pbr.get("baseColorTexture")
    else:  # fall back to trimesh's material (baseColorFactor is quantised to uint8 there)
        mode = getattr(mat, "alphaMode", None) or "OPAQUE"
        double_sided = bool(getattr(mat, "doubleSided", False))
        bcf = getattr(mat, "baseColorFactor", None)
        factor = float(bcf[3]) / 255.0 if bcf is not None and len(bcf) > 3 else 1.0
        cut = getattr(mat, "alphaCutoff", None)
        cutoff = float(cut) if cut is not None else 0.5
        tex_info = {"index": 0} if getattr(mat, "baseColorTexture", None) is not None else None

    alpha, uv = None, None
    if mode == "MASK":
        texture = None
        if tex_info is not None:
            img = getattr(mat, "baseColorTexture", None)
            if img is None:
                raise SceneError(
                    path,
                    f"mesh '{label}': the MASK material's baseColorTexture could not be decoded",
                    "store it as PNG",
                )
            if id(img) not in alphas:
                try:
                    alphas[id(img)] = _alpha_channel(img)
                except Exception as e:
                    raise SceneError(
                        path,
                        f"mesh '{label}': cannot decode its alpha texture "
                        f"({type(e).__name__}: {e})",
                        "store it as PNG",
                    ) from e
            texture = alphas[id(img)]
        if texture is not None:
            tm_uv = getattr(geom.visual, "uv", None)
            if tex_info.get("texCoord", 0) != 0:
                warnings.warn(
                    f"{path}: mesh '{label}': mask uses TEXCOORD_"
                    f"{tex_info.get('texCoord')}, only TEXCOORD_0 is read; treated "
                    "as opaque",
                    SceneWarning,
                    stacklevel=5,
                )
                texture, mode = None, "OPAQUE"
            elif tm_uv is None or len(tm_uv) != n:
                warnings.warn(
                    f"{path}: mesh '{label}': MASK texture without TEXCOORD_0; treated as opaque",
                    SceneWarning,
                    stacklevel=5,
                )
                texture, mode = None, "OPAQUE"
            else:
                uv = np.asarray(tm_uv, dtype=np.float64)[:, :2].copy()
                uv[:, 1] = 1.0 - uv[:, 1]  # undo trimesh's flip: back to glTF (v down)
                uv = _texture_transform(uv, tex_info)
                if keep is not None:
                    uv = uv[keep]
        if mode == "MASK":
            alpha = AlphaMask(texture=texture, factor=factor, cutoff=cutoff)
    return _Prepared(positions, faces, normals, uv, alpha, double_sided, n_nan)


def _world_mesh(path: Path, prep: _Prepared, matrix: np.ndarray, name: str) -> Mesh:
    m = np.asarray(matrix, dtype=np.float64)
    a, t = m[:3, :3], m[:3, 3]
    with np.errstate(over="ignore", invalid="ignore"):
        pos = prep.positions @ a.T + t
        finite = np.isfinite(pos.astype(np.float32)).all()
    if not finite:
        raise SceneError(
            path,
            f"node '{name}': its transform takes the mesh out of float range (world positions "
            "become Inf or NaN)",
            "fix the node's matrix or scale (and its parents')",
        )
    faces = prep.faces
    with np.errstate(over="ignore", invalid="ignore"):
        det = float(np.linalg.det(a))
    if det < 0.0:
        faces = faces[:, [0, 2, 1]]

    n = len(pos)
    normals = np.zeros((n, 3))
    valid = np.zeros(n, dtype=bool)
    if prep.normals is not None:
        local = prep.normals
        with np.errstate(invalid="ignore", over="ignore", divide="ignore", under="ignore"):
            ok = np.isfinite(local).all(axis=1) & (np.linalg.norm(local, axis=1) > 1e-6)
            try:
                nmat = np.linalg.inv(a).T
            except np.linalg.LinAlgError:
                nmat = np.linalg.pinv(a).T
            nw = np.where(ok[:, None], local, 0.0) @ nmat.T
            length = np.linalg.norm(nw, axis=1)
            ok &= np.isfinite(length) & (length > 0.0)
        if ok.all():  # the common case: no boolean indexing
            normals = nw / length[:, None]
        else:
            normals[ok] = nw[ok] / length[ok, None]
        valid = ok

    if not valid.all():
        # Area-weighted face normals (|cross| = 2·area) summed onto each corner, scaled to the
        # mesh's extent first so that a huge or tiny scene neither overflows nor underflows.
        span = float(np.abs(pos).max()) if len(pos) else 1.0
        q = pos / span if span > 0 else pos
        p0, p1, p2 = q[faces[:, 0]], q[faces[:, 1]], q[faces[:, 2]]
        fn = np.cross(p1 - p0, p2 - p0)
        acc = np.zeros((n, 3))
        for c in range(3):
            np.add.at(acc, faces[:, c], fn)
        bad = ~valid
        length = np.linalg.norm(acc[bad], axis=1)
        good = np.isfinite(length) & (length > np.finfo(np.float64).tiny)
        idx = np.flatnonzero(bad)
        normals[idx[good]] = acc[idx[good]] / length[good, None]
        valid[idx[good]] = True
        if not valid.all():
            mean = normals[valid].sum(axis=0)
            ln = float(np.linalg.norm(mean))
            fallback = mean / ln if ln > 1e-12 and math.isfinite(ln) else np.array([0.0, 1, 0])
            normals[~valid] = fallback

    return Mesh(
        name=name,
        positions=pos.astype(np.float32),
        normals=normals.astype(np.float32),
        indices=faces.astype(np.uint32),
        uv=prep.uv.astype(np.float32) if prep.uv is not None else None,
        alpha=prep.alpha,
        double_sided=prep.double_sided,
    )


def _natural_key(s: str):
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", s)]


def sample_scenes() -> list[Path]:
    """The entry files of the sample scenes shipped in assets/scenes, one per folder, sorted
    by folder name."""
    from app import SAMPLE_SCENE_DIR

    if not SAMPLE_SCENE_DIR.is_dir():
        return []
    return [
        p
        for d in sorted(SAMPLE_SCENE_DIR.iterdir())
        if d.is_dir()
        for p in sorted(d.iterdir())
        if p.suffix.lower() in (".gltf", ".glb")
    ]


def load_scene(path: str | Path) -> Scene:
    """Load a .gltf/.glb into a world-space :class:`Scene`.

    Raises :class:`SceneError` ("<path>: <reason>[; <fix>]") when the file cannot be used;
    repairs and skips are reported as :class:`SceneWarning`."""
    path = Path(path)
    gltf = _read_gltf_json(path)
    try:
        _check_external_files(path, gltf)
        tm = _trimesh_load(path)
        return _build_scene(path, gltf, tm)
    except SceneError:
        raise
    except (KeyError, IndexError, TypeError, ValueError, AttributeError) as e:
        # A structurally broken file (wrong types, dangling indices) that got past trimesh.
        raise SceneError(
            path,
            f"malformed glTF ({type(e).__name__}: {e})",
            "check the file with the Khronos glTF-Validator",
        ) from e


def _build_scene(path: Path, gltf: dict, tm) -> Scene:
    trimesh = _trimesh()

    for mi, m in enumerate(gltf.get("meshes", [])):
        for p in m.get("primitives", []):
            mode = p.get("mode", 4)
            if mode not in _TRIMESH_MODES + (2, 3):  # loops/strips of lines are not surfaces
                warnings.warn(
                    f"{path}: mesh '{m.get('name', mi)}': {_MODE_NAMES.get(mode, mode)} "
                    "primitive not supported; skipped",
                    SceneWarning,
                    stacklevel=3,
                )

    keys = _verified_keys(gltf, tm)
    world = _node_world_matrices(gltf)
    prepared: dict[str, _Prepared] = {}
    alphas: dict[int, np.ndarray | None] = {}

    def prepared_for(gname: str) -> _Prepared | None:
        geom = tm.geometry.get(gname)
        if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
            return None
        if gname not in prepared:
            prepared[gname] = _prepare(path, gltf, geom, keys.get(gname), gname, alphas)
        return prepared[gname] if len(prepared[gname].faces) else None

    instances: list[tuple[str, np.ndarray, str]] = []  # (mesh name, world matrix, geometry)
    if keys:
        # Our own walk of the node tree, in depth-first file order. trimesh's graph drops the
        # first camera node together with any mesh on it and disconnects that node's children.
        by_prim = {v: k for k, v in keys.items()}
        nodes = gltf.get("nodes", [])
        used: dict[str, int] = {}
        for ni, matrix in world.items():
            node = nodes[ni]
            if "mesh" not in node:
                continue
            if not np.isfinite(matrix).all():
                raise SceneError(
                    path,
                    f"node '{node.get('name', ni)}' has a non-finite transform (NaN or Inf in "
                    "its matrix, translation, rotation or scale, or a parent's, or their "
                    "product overflows)",
                    "fix the node's transform",
                )
            mi = node["mesh"]
            if not (isinstance(mi, int) and 0 <= mi < len(gltf.get("meshes", []))):
                continue
            prims = gltf["meshes"][mi].get("primitives", [])
            base = node.get("name") or gltf["meshes"][mi].get("name") or f"node{ni}"
            for pi in range(len(prims)):
                gname = by_prim.get((mi, pi))
                if gname is None:
                    continue
                label = base if len(prims) == 1 else f"{base}[{pi}]"
                used[label] = used.get(label, 0) + 1
                if used[label] > 1:
                    label = f"{label}#{used[label]}"
                instances.append((label, matrix, gname))
    else:
        # Fallback (a trimesh whose geometry naming we could not replay): trimesh's graph.
        for node in tm.graph.nodes_geometry:
            try:
                matrix, gname = tm.graph[node]
            except Exception as e:
                warnings.warn(
                    f"{path}: node '{node}' skipped, trimesh has no transform for it ({e})",
                    SceneWarning,
                    stacklevel=3,
                )
                continue
            instances.append((str(node), matrix, gname))
        instances.sort(key=lambda x: _natural_key(x[0]))
    meshes = []
    for label, matrix, gname in instances:
        prep = prepared_for(gname)
        if prep is not None:
            meshes.append(_world_mesh(path, prep, matrix, label))

    nan_only = sorted(g for g, p in prepared.items() if p.nonfinite and not len(p.faces))
    if meshes and nan_only:
        warnings.warn(
            f"{path}: mesh {', '.join(map(repr, nan_only))}: every triangle has NaN or Inf "
            "positions; skipped",
            SceneWarning,
            stacklevel=3,
        )
    if not meshes:
        if nan_only:
            raise SceneError(
                path,
                f"no finite geometry: every triangle of mesh {', '.join(map(repr, nan_only))} "
                "has NaN or Inf positions",
                "export the file again",
            )
        kinds = sorted({type(g).__name__ for g in tm.geometry.values()})
        others = [k for k in kinds if k != "Trimesh"]
        if others and "Trimesh" not in kinds:
            what = f" (the file has only {', '.join(others)})"
        elif kinds:
            what = " (its triangle meshes are empty, or no node of the scene uses them)"
        else:
            what = ""
        raise SceneError(
            path,
            f"no triangles to render{what}",
            "AO needs triangle meshes; points and lines are not supported",
        )

    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for m in meshes:
        referenced = np.zeros(len(m.positions), dtype=bool)
        referenced[m.indices.ravel()] = True
        used = m.positions[referenced] if not referenced.all() else m.positions
        lo = np.minimum(lo, used.min(axis=0))
        hi = np.maximum(hi, used.max(axis=0))
    bounds = np.stack([lo, hi]).astype(np.float64)
    with np.errstate(over="ignore"):
        diag = float(np.linalg.norm(hi - lo))
    if not math.isfinite(diag):
        raise SceneError(
            path,
            f"the scene's size is not finite ({diag:g} m)",
            "fix the node transforms or the geometry",
        )
    cameras = _parse_cameras(path, gltf, world, (lo + hi) / 2.0, diag)
    return Scene(path=path, name=path.stem, meshes=meshes, cameras=cameras, bounds=bounds)
