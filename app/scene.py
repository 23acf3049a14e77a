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
- Texture convention (glTF's): ``uv`` is the mask's TEXCOORD_n (``texCoord``, default 0) as in
  the file, origin at the top-left of the image, v pointing down; ``AlphaMask.texture`` row 0
  is the top row of the image as stored, so texel = (u·w, v·h). Uploading ``texture`` row 0
  first to GL and sampling with ``uv`` unchanged is therefore correct.
  ``KHR_texture_transform`` on the mask's baseColorTexture is baked into ``uv``.
- ``uv`` is not None exactly when ``alpha`` is not None and ``alpha.texture`` is not None; a MASK
  texture without an alpha channel counts as no texture (only ``factor`` matters then), and so
  does a KTX2 (``KHR_texture_basisu``) one, which there is no decoder for (named).
  The masked test is ``factor · texture/255 < cutoff`` ⇒ discard.
- BLEND and OPAQUE materials are treated as opaque (``alpha`` None); BLEND is named.
- Only images that an alpha mask needs are read and decoded: a GLB's BIN chunk and .bin files
  are memory-mapped, so textures that share the buffer cost nothing.
- Cameras: ``cameras`` lists the file's usable cameras in glTF index order (``camera_ids``
  gives each one's index; :meth:`Scene.file_camera` looks one up by glTF index, with a one-line
  reason for an orthographic camera or one on no node, in ``camera_refused``). Each is placed
  by the first node in file order that uses it; it looks down its local −z with +y up.
  ``target`` lies on the view ray at the depth of the scene centre. ``far`` is ``inf`` when the
  file has no ``zfar``.
- Geometry is decoded by :mod:`app.gltf_data`, our own reader of the glTF JSON and buffers, not
  by trimesh: trimesh's loader decodes every image of a file and ignores sparse accessors,
  morph weights, skins, GPU instancing and fans, and refuses quantized and meshopt files.
  Built here from that: morph targets at the rest weights (mesh ``weights``, overridden by the
  node's), skins posed by their joints' world transforms (the mesh node's own transform is
  ignored, as the spec says), ``EXT_mesh_gpu_instancing`` (one Mesh per node and primitive,
  its instances concatenated). ``bounds`` cover the vertices that triangles reference.
  ``content_hash`` covers geometry, masks and sidedness, not names or cameras.
- Problems that do not stop loading (dropped NaN triangles, skipped points and lines, unused
  missing images) and the features not applied (animations, ``KHR_materials_*``, lights, BLEND,
  orthographic cameras, other extensions used) are reported with ``warnings.warn``
  (:class:`SceneWarning`) at the end of the load, naming the file: each line once, the
  per-primitive ones folded into one line with a count, the features not applied in one line.
  Problems that do stop it raise :class:`SceneError`: "<path>: <reason>[; <fix>]", naming the
  entry and field for a broken index, a node cycle or JSON nested too deep.
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import io
import json
import math
import re
import struct
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import unquote

import numpy as np

from app.camera import Camera, fit_to_bounds
from app.fileio import InputError, read_limited
from app.gltf_data import DataError, GltfData, check_fields, glb_bin_chunk, triangles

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
    # glTF camera index of each entry of ``cameras`` (None: they are 0, 1, 2, ...), and why
    # each of the file's other cameras cannot be used (orthographic, on no node, ...).
    camera_ids: list[int] | None = None
    camera_refused: dict[int, str] = field(default_factory=dict)

    def file_camera(self, index: int) -> Camera:
        """The file's camera with glTF index ``index``; LookupError with a one-line reason."""
        ids = self.camera_ids if self.camera_ids is not None else list(range(len(self.cameras)))
        if index in ids:
            return self.cameras[ids.index(index)]
        if index in self.camera_refused:
            raise LookupError(f"--camera {index}: {self.camera_refused[index]}")
        n = len(ids) + len(self.camera_refused)
        if not ids:
            valid = "none: the file has no usable camera"
        elif ids == list(range(len(ids))):
            valid = f"0..{len(ids) - 1}"
        else:
            valid = ", ".join(map(str, ids))
        raise LookupError(f"--camera {index}: {self.name} has {n} camera(s) (valid: {valid})")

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
        if suffix == ".glb":  # the header and the JSON chunk only: the BIN chunk is mapped later
            size = path.stat().st_size
            if size > MAX_SCENE_BYTES:
                raise InputError(
                    f"is larger than a scene may be ({MAX_SCENE_BYTES:,} bytes): {size:,} bytes"
                )
            with open(path, "rb") as f:
                data = f.read(20)
                if len(data) == 20 and data[:4] == _GLB_MAGIC:
                    data += f.read(min(struct.unpack_from("<I", data, 12)[0], size))
        else:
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
    except RecursionError as e:
        raise SceneError(
            path,
            f"JSON nested deeper than this reader follows (over {_depth_hint(text)} levels, "
            "e.g. in 'extras'; a glTF needs a handful)",
            "remove the deep nesting from the file",
        ) from e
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


def _depth_hint(text: bytes) -> int:
    """A lower bound of the JSON's nesting depth (brackets outside strings ignored as noise)."""
    a = np.frombuffer(text, dtype=np.uint8)
    step = (np.isin(a, (91, 123)).astype(np.int64)) - np.isin(a, (93, 125))
    return int(np.cumsum(step).max()) if len(a) else 0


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
            if _meshopt_fallback(buf):
                continue  # EXT_meshopt_compression's placeholder: never read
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
    _check_structure(path, gltf)


def _meshopt_fallback(buf) -> bool:
    ext = (buf.get("extensions") or {}) if isinstance(buf, dict) else {}
    return any(
        isinstance(ext.get(k), dict) and ext[k].get("fallback")
        for k in ("EXT_meshopt_compression", "KHR_meshopt_compression")
    )


def _glb_bin_length(path: Path) -> int | None:
    """Length of a GLB's BIN chunk (None when it has none), read from the chunk headers."""
    chunk = glb_bin_chunk(path)
    if chunk is None:
        return None
    offset, length = chunk
    return max(0, min(length, path.stat().st_size - offset))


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
        if uri is None and _meshopt_fallback(buf):
            continue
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


def _quat_matrices(q: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations of (n, 4) quaternions (x, y, z, w), normalised first; a zero or
    non-finite one is the identity."""
    q = np.asarray(q, dtype=np.float64).reshape(-1, 4)
    x, y, z, w = q.T
    with np.errstate(all="ignore"):
        n = np.sqrt(x * x + y * y + z * z + w * w)
    ok = np.isfinite(n) & (n > 0)
    n = np.where(ok, n, 1.0)
    unit = (x, y, z, w)
    x, y, z, w = (np.where(ok, c / n, d) for c, d in zip(unit, (0.0, 0.0, 0.0, 1.0), strict=True))
    return np.stack(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    ).transpose(2, 0, 1)


def _quat_matrix(q) -> np.ndarray:
    return _quat_matrices(np.asarray(q, dtype=np.float64))[0]


def _node_local_matrix(node: dict) -> np.ndarray:
    if "matrix" in node:
        return np.asarray(node["matrix"], dtype=np.float64).reshape(4, 4).T  # column-major
    m = np.eye(4)
    rs = _quat_matrix(node.get("rotation", (0.0, 0.0, 0.0, 1.0)))
    m[:3, :3] = rs * np.asarray(node.get("scale", (1.0, 1.0, 1.0)), dtype=np.float64)
    m[:3, 3] = np.asarray(node.get("translation", (0.0, 0.0, 0.0)), dtype=np.float64)
    return m


def _index_ok(value, length: int) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and 0 <= value < length


def _check_graph(path: Path, gltf: dict) -> None:
    """The indices that tie the file together: the scene, its nodes, their children (a tree:
    one parent each, no cycle), meshes, cameras, skins, and the accessors primitives name.
    One line naming the entry and the field, instead of an IndexError or a silent skip."""
    counts = {
        k: len(gltf.get(k) or [])
        for k in (
            "scenes",
            "nodes",
            "meshes",
            "cameras",
            "skins",
            "accessors",
            "materials",
            "bufferViews",
        )
    }
    for k in counts:
        if not isinstance(gltf.get(k, []), list):
            raise SceneError(path, f"'{k}' is not a list")

    def bad(where: str, field: str, value, kind: str) -> SceneError:
        n = counts[kind]
        valid = f"0..{n - 1}" if n else "none"
        return SceneError(
            path,
            f"{where} '{field}' is {value!r}, but the file has {n} {kind} (valid: {valid})",
            "check the file with the Khronos glTF-Validator",
        )

    if "scene" in gltf and not _index_ok(gltf["scene"], counts["scenes"]):
        raise bad("the file's", "scene", gltf["scene"], "scenes")
    for si, sc in enumerate(gltf.get("scenes") or []):
        for r in (sc or {}).get("nodes", []) if isinstance(sc, dict) else []:
            if not _index_ok(r, counts["nodes"]):
                raise bad(f"scene {si}", "nodes", r, "nodes")
    parent: dict[int, int] = {}
    for ni, node in enumerate(gltf.get("nodes") or []):
        if not isinstance(node, dict):
            raise SceneError(path, f"node {ni} is not an object")
        for c in node.get("children", []) or []:
            if not _index_ok(c, counts["nodes"]):
                raise bad(f"node {ni}", "children", c, "nodes")
            if c in parent or c == ni:
                raise SceneError(
                    path,
                    f"node {c} is a child of node {parent.get(c, ni)} and of node {ni} (the "
                    "nodes must form trees: one parent each, no cycle)",
                    "check the file with the Khronos glTF-Validator",
                )
            parent[c] = ni
        for key, kind in (("mesh", "meshes"), ("camera", "cameras"), ("skin", "skins")):
            if key in node and not _index_ok(node[key], counts[kind]):
                raise bad(f"node {ni}", key, node[key], kind)
    for start in parent:  # a cycle: every node of it has a parent, so walk up from each
        seen, n = set(), start
        while n in parent:
            if n in seen:
                raise SceneError(
                    path,
                    f"node {n} is its own ancestor (a cycle in 'children')",
                    "check the file with the Khronos glTF-Validator",
                )
            seen.add(n)
            n = parent[n]
    for ki, skin in enumerate(gltf.get("skins") or []):
        for j in (skin or {}).get("joints", []):
            if not _index_ok(j, counts["nodes"]):
                raise bad(f"skin {ki}", "joints", j, "nodes")
        if "inverseBindMatrices" in skin and not _index_ok(
            skin["inverseBindMatrices"], counts["accessors"]
        ):
            raise bad(f"skin {ki}", "inverseBindMatrices", skin["inverseBindMatrices"], "accessors")
    for mi, m in enumerate(gltf.get("meshes") or []):
        for pi, p in enumerate((m or {}).get("primitives", [])):
            where = f"mesh {mi} primitive {pi}"
            attrs = list((p.get("attributes") or {}).items())
            for t in p.get("targets", []) or []:
                attrs += [(f"targets.{k}", v) for k, v in t.items()]
            if "indices" in p:
                attrs.append(("indices", p["indices"]))
            for name, acc in attrs:
                if not _index_ok(acc, counts["accessors"]):
                    raise bad(where, name, acc, "accessors")
            if "material" in p and not _index_ok(p["material"], counts["materials"]):
                raise bad(where, "material", p["material"], "materials")
            draco = (p.get("extensions") or {}).get("KHR_draco_mesh_compression")
            if isinstance(draco, dict) and not _index_ok(
                draco.get("bufferView"), counts["bufferViews"]
            ):
                raise bad(
                    where,
                    "KHR_draco_mesh_compression.bufferView",
                    draco.get("bufferView"),
                    "bufferViews",
                )
    for ni, node in enumerate(gltf.get("nodes") or []):
        inst = (node.get("extensions") or {}).get("EXT_mesh_gpu_instancing")
        for name, acc in ((inst.get("attributes") or {}) if isinstance(inst, dict) else {}).items():
            if not _index_ok(acc, counts["accessors"]):
                raise bad(f"node {ni}", f"EXT_mesh_gpu_instancing.{name}", acc, "accessors")
    for ai, acc in enumerate(gltf.get("accessors") or []):
        sparse = acc.get("sparse") if isinstance(acc, dict) else None
        for part in ("indices", "values") if isinstance(sparse, dict) else ():
            v = (sparse.get(part) or {}).get("bufferView")
            if not _index_ok(v, counts["bufferViews"]):
                raise bad(f"accessor {ai}", f"sparse.{part}.bufferView", v, "bufferViews")
    for ii, img in enumerate(gltf.get("images") or []):
        if isinstance(img, dict) and "bufferView" in img:
            if not _index_ok(img["bufferView"], counts["bufferViews"]):
                raise bad(f"image {ii}", "bufferView", img["bufferView"], "bufferViews")


def _node_world_matrices(gltf: dict) -> dict[int, np.ndarray]:
    """World matrix of every node reachable from the default scene's roots, in depth-first
    file order (the graph was checked to be a forest by :func:`_check_graph`)."""
    nodes = gltf.get("nodes", [])
    scenes = gltf.get("scenes", [])
    if scenes:
        roots = scenes[gltf.get("scene", 0)].get("nodes", [])
    else:  # no scenes: every node that is nobody's child is a root
        children = {c for n in nodes for c in n.get("children", [])}
        roots = [i for i in range(len(nodes)) if i not in children]
    world: dict[int, np.ndarray] = {}
    stack = [(r, np.eye(4)) for r in reversed(roots)]
    while stack:
        idx, parent = stack.pop()
        if idx in world:
            continue
        with np.errstate(over="ignore", invalid="ignore"):
            m = parent @ _node_local_matrix(nodes[idx])
        world[idx] = m
        stack.extend((c, m) for c in reversed(nodes[idx].get("children", [])))
    return world


def _any_node_world(gltf: dict, world: dict[int, np.ndarray], ni: int) -> np.ndarray:
    """World matrix of node ``ni`` even outside the scene (a skin's joints may be)."""
    nodes = gltf["nodes"]
    parent = {c: i for i, n in enumerate(nodes) for c in n.get("children", [])}
    chain: list[int] = []
    n: int | None = ni
    while n is not None and n not in world:
        chain.append(n)
        n = parent.get(n)
    m = world[n] if n is not None else np.eye(4)
    for k in reversed(chain):
        m = m @ _node_local_matrix(nodes[k])
    return m


def _parse_cameras(
    path: Path,
    gltf: dict,
    world: dict[int, np.ndarray],
    centre: np.ndarray,
    diagonal: float,
    notes: _Notes,
) -> tuple[list[Camera], list[int], dict[int, str]]:
    """The file's cameras in glTF camera-index order, each placed by the first node (in file
    order) that uses it: (cameras, their glTF indices, {index: why it cannot be used})."""
    cams = gltf.get("cameras", [])
    nodes = gltf.get("nodes", [])
    placed: dict[int, int] = {}
    for ni in sorted(world):
        ci = nodes[ni].get("camera")
        if ci is not None and ci not in placed:
            placed[ci] = ni
    result, ids, refused = [], [], {}
    for ci, cam in enumerate(cams):
        label = (cam or {}).get("name") or f"camera{ci}"
        if ci not in placed:
            refused[ci] = f"camera {ci} ('{label}') is not on any node of the scene"
            continue
        ni = placed[ci]
        node = nodes[ni]
        label = cam.get("name") or node.get("name") or f"camera{ci}"
        kind = cam.get("type")
        if kind == "orthographic":
            refused[ci] = (
                f"camera {ci} ('{label}') is orthographic; only perspective cameras render"
            )
            notes.feature(f"orthographic camera {ci} ('{label}', --camera {ci} is refused)")
            continue
        if kind != "perspective" or not isinstance(cam.get("perspective"), dict):
            raise SceneError(
                path,
                f"camera {ci} ('{label}'): type {kind!r} without a '{kind}' object",
                "check the file with the Khronos glTF-Validator",
            )
        persp = cam["perspective"]
        yfov = float(persp.get("yfov", float("nan")))
        if not (0.0 < yfov < math.pi):
            refused[ci] = f"camera {ci} ('{label}') has invalid yfov {yfov}"
            notes.line(f"camera '{label}' has invalid yfov {yfov}; skipped")
            continue
        m = world[ni]
        pos = m[:3, 3]
        back, up = m[:3, 2], m[:3, 1]
        nb, nu = np.linalg.norm(back), np.linalg.norm(up)
        if not (np.isfinite(pos).all() and nb > 0 and nu > 0 and np.isfinite([nb, nu]).all()):
            refused[ci] = f"camera {ci} ('{label}') has a degenerate transform"
            notes.line(f"camera '{label}' has a degenerate transform; skipped")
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
        ids.append(ci)
    return result, ids, refused


# --------------------------------------------------------------------------------------------
# What the loader tells the user: once per file
# --------------------------------------------------------------------------------------------


class _Notes:
    """Warnings of one load, emitted together at its end: each distinct line once, the
    per-primitive ones folded into one line with a count, the features not applied in one."""

    def __init__(self):
        self.lines: list[str] = []
        self.per_prim: dict[str, list[tuple[str, int]]] = {}
        self.features: list[str] = []

    def line(self, text: str) -> None:
        if text not in self.lines:
            self.lines.append(text)

    def prim(self, what: str, label: str, n: int = 1) -> None:
        """``what`` with ``{n}`` for the count, e.g. "dropped {n} triangles with NaN"."""
        self.per_prim.setdefault(what, []).append((label, n))

    def feature(self, text: str) -> None:
        if text not in self.features:
            self.features.append(text)

    def emit(self, path: Path) -> None:
        out = list(self.lines)
        for what, hits in self.per_prim.items():
            total = sum(n for _, n in hits)
            if len(hits) == 1:
                out.append(f"mesh '{hits[0][0]}': {what.format(n=total)}")
            else:
                names = ", ".join(f"'{label}'" for label, _ in hits[:3])
                more = f" and {len(hits) - 3} more" if len(hits) > 3 else ""
                out.append(f"{what.format(n=total)} in {len(hits)} primitives ({names}{more})")
        if self.features:
            out.append("not applied (AO does not model them): " + ", ".join(self.features))
        for text in out:
            warnings.warn(f"{path}: {text}", SceneWarning, stacklevel=3)


# Extensions this loader applies, or that only concern what AO never reads (lights, materials'
# shading, texture formats of textures that are not alpha masks) and are named when used.
_APPLIED = {
    "KHR_draco_mesh_compression",
    "EXT_meshopt_compression",
    "KHR_meshopt_compression",
    "KHR_mesh_quantization",
    "EXT_mesh_gpu_instancing",
    "KHR_texture_transform",
    "EXT_texture_webp",
    "KHR_texture_basisu",  # only a KTX2 mask matters to AO, and that one is named where used
}
_HARMLESS_PREFIXES = (
    "KHR_materials_",
    "KHR_texture_",
    "EXT_texture_",
    "KHR_lights_",
    "EXT_lights_",
)


def _check_extensions(path: Path, gltf: dict, notes: _Notes) -> None:
    for ext in gltf.get("extensionsRequired", []) or []:
        if ext not in _APPLIED and not str(ext).startswith(_HARMLESS_PREFIXES):
            raise SceneError(
                path,
                f"requires extension {ext}, which this loader does not implement",
                "re-export the file without it",
            )
    for ext in gltf.get("extensionsUsed", []) or []:
        if ext not in _APPLIED:
            notes.feature(str(ext))
    anims = len(gltf.get("animations") or [])
    if anims:
        notes.feature(f"{anims} animation{'s' if anims > 1 else ''} (the rest pose is drawn)")
    blend = sum(
        1
        for m in gltf.get("materials") or []
        if isinstance(m, dict) and m.get("alphaMode") == "BLEND"
    )
    if blend:
        notes.feature(f"BLEND alpha on {blend} material{'s' if blend > 1 else ''} (drawn opaque)")


# --------------------------------------------------------------------------------------------
# Primitives → local-frame triangles (decoded by app.gltf_data)
# --------------------------------------------------------------------------------------------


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
    joints: np.ndarray | None = None  # (N, 4k) int, for a skinned node
    weights: np.ndarray | None = None  # (N, 4k) float
    bad_indices: str = ""  # which indices point past the vertices, when some do


def _decode_primitive(data: GltfData, prim: dict, morph: tuple[float, ...], need: set[str]):
    """{attribute: (N, c) float64} for POSITION, NORMAL and ``need``, morph targets applied,
    and the (M, 3) triangles."""
    attrs = prim.get("attributes") or {}
    draco = (prim.get("extensions") or {}).get("KHR_draco_mesh_compression")
    decoded: dict[str, np.ndarray] = {}
    faces = None
    if isinstance(draco, dict):
        decoded, faces = data.draco(draco, attrs)

    def attr(name: str, as_float: bool = True) -> np.ndarray | None:
        if name in decoded:
            return decoded[name]
        return data.accessor(attrs[name], as_float) if name in attrs else None

    out = {"POSITION": attr("POSITION")[:, :3], "NORMAL": attr("NORMAL")}
    if out["NORMAL"] is not None:
        out["NORMAL"] = out["NORMAL"][:, :3]
    for name in need:
        out[name] = attr(name, as_float=not name.startswith("JOINTS_"))
    for target, w in zip(prim.get("targets") or [], morph, strict=False):
        if not w:
            continue
        for name in ("POSITION", "NORMAL"):
            if name in target and out[name] is not None:
                delta = data.typed(target[name], ("VEC3",), f"a morph target's {name}")
                if len(delta) != len(out[name]):
                    raise DataError(
                        f"accessor {target[name]} (a morph target's {name}) has {len(delta)} "
                        f"elements; the primitive has {len(out[name])} vertices"
                    )
                out[name] = out[name] + w * delta
    if faces is None:
        ind = data.accessor(prim["indices"], as_float=False)[:, 0] if "indices" in prim else None
        faces = triangles(prim.get("mode", 4), ind, len(out["POSITION"]))
    return out, faces


def _image_bytes(path: Path, gltf: dict, data: GltfData, idx: int) -> tuple[bytes, str]:
    img = gltf["images"][idx]
    if "bufferView" in img:
        return bytes(data.view(img["bufferView"])), img.get("mimeType", "")
    uri = img["uri"]
    if uri.startswith("data:"):
        head, _, payload = uri.partition(",")
        blob = base64.b64decode(payload) if ";base64" in head else unquote(payload).encode()
        return blob, head[5:].split(";")[0]
    return _local_file(path, uri, f"image {idx}").read_bytes(), img.get("mimeType", "")


def _mask_texture(path, gltf, data, idx, label, mat_index, cache, notes) -> np.ndarray | None:
    """(h, w) alpha of image ``idx`` (decoded once per file), None without an alpha channel
    or when it is KTX2 (no decoder here: the cutoff then sees baseColorFactor only)."""
    if idx in cache:
        return cache[idx]
    from PIL import Image

    blob, mime = _image_bytes(path, gltf, data, idx)
    if mime == "image/ktx2" or blob[:8] == b"\xabKTX 20\xbb":
        notes.feature(
            f"KHR_texture_basisu alpha mask of material {mat_index} (no KTX2 decoder: its "
            "cutoff tests baseColorFactor only)"
        )
        cache[idx] = None
        return None
    try:
        with Image.open(io.BytesIO(blob)) as im:
            im.load()
            cache[idx] = _alpha_channel(im)
    except Exception as e:  # Pillow raises many kinds on a broken image
        raise SceneError(
            path,
            f"mesh '{label}': cannot decode its alpha texture (image {idx}: "
            f"{type(e).__name__}: {e})",
            "store it as PNG",
        ) from e
    return cache[idx]


def _prepare(path, gltf, data, key, label, alphas, notes, skinned: bool) -> _Prepared:
    mi, pi, morph = key
    prim = gltf["meshes"][mi]["primitives"][pi]
    mat_index = prim.get("material")
    info = gltf["materials"][mat_index] if mat_index is not None else {}
    pbr = info.get("pbrMetallicRoughness") or {}
    mode = info.get("alphaMode", "OPAQUE")
    tex_info = pbr.get("baseColorTexture") if mode == "MASK" else None
    image = _image_index(gltf, tex_info)
    uv_name = f"TEXCOORD_{int(tex_info.get('texCoord', 0))}" if image is not None else None
    attrs = prim.get("attributes") or {}
    need = set()
    if uv_name is not None and uv_name in attrs:
        need.add(uv_name)
    if skinned:
        need |= {a for a in attrs if a.startswith(("JOINTS_", "WEIGHTS_"))}
    arrays, faces = _decode_primitive(data, prim, morph, need)
    positions, normals = arrays["POSITION"], arrays["NORMAL"]
    if normals is not None and normals.shape != positions.shape:
        normals = None

    n = len(positions)
    bad_v = ~np.isfinite(positions).all(axis=1)
    n_nan = 0
    bad_indices = ""
    draco = (prim.get("extensions") or {}).get("KHR_draco_mesh_compression")
    bad_f = ((faces < 0) | (faces >= n)).any(axis=1)
    n_range = int(bad_f.sum())
    keep = None
    if bad_f.any() or bad_v.any():
        if bad_v.any():
            bad_f |= bad_v[np.clip(faces, 0, max(n - 1, 0))].any(axis=1)
        n_nan = int(bad_f.sum()) - n_range
        if n_nan and n_nan < len(faces):  # all of them: the caller says so (skip or error)
            notes.prim("dropped {n} triangles with non-finite positions", label, n_nan)
        if n_range:
            notes.prim("dropped {n} triangles with out-of-range indices", label, n_range)
            source = (
                f"accessor {prim['indices']} (its indices)"
                if "indices" in prim and not isinstance(draco, dict)
                else "its Draco data"
            )
            bad_indices = (
                f"mesh {mi} primitive {pi}: {source} has index {int(faces.max())}, but its "
                f"POSITION has {n} vertices"
            )
        faces = faces[~bad_f]
        keep = ~bad_v
        remap = np.cumsum(keep) - 1
        faces = remap[faces]
        positions = positions[keep]
        normals = normals[keep] if normals is not None else None

    def kept(a):
        return a[keep] if a is not None and keep is not None else a

    alpha, uv = None, None
    if mode == "MASK":
        factor = float((pbr.get("baseColorFactor") or (1.0, 1.0, 1.0, 1.0))[3])
        cutoff = float(info.get("alphaCutoff", 0.5))
        texture = None
        if image is not None:
            texture = _mask_texture(path, gltf, data, image, label, mat_index, alphas, notes)
        if texture is not None:
            if uv_name not in arrays or arrays[uv_name] is None:
                notes.prim(f"MASK texture without {uv_name}; treated as opaque", label)
                texture, mode = None, "OPAQUE"
            else:
                uv = _texture_transform(arrays[uv_name][:, :2].copy(), tex_info)
                uv = kept(uv)
        if mode == "MASK":
            alpha = AlphaMask(texture=texture, factor=factor, cutoff=cutoff)
    joints = weights = None
    if skinned and "JOINTS_0" in arrays and "WEIGHTS_0" in arrays:
        sets = sorted(
            a[7:] for a in arrays if a.startswith("JOINTS_") and f"WEIGHTS_{a[7:]}" in arrays
        )
        joints = kept(np.concatenate([arrays[f"JOINTS_{s}"][:, :4] for s in sets], axis=1))
        weights = kept(np.concatenate([arrays[f"WEIGHTS_{s}"][:, :4] for s in sets], axis=1))
    return _Prepared(
        positions,
        faces,
        normals,
        uv,
        alpha,
        bool(info.get("doubleSided", False)),
        n_nan,
        joints,
        weights,
        bad_indices,
    )


def _skin_pose(path, gltf, data, world, skin_index, prep: _Prepared, node_world) -> _Prepared:
    """The primitive posed by its skin: each vertex by Σ w·(joint's world · inverse bind), the
    mesh node's own transform ignored (glTF 2.0 §3.7.3), normals by the inverse-transpose."""
    skin = gltf["skins"][skin_index]
    joints = skin.get("joints") or []
    jm = np.stack([_any_node_world(gltf, world, j) for j in joints]) if joints else np.eye(4)[None]
    if "inverseBindMatrices" in skin:
        ibm = data.accessor(skin["inverseBindMatrices"]).reshape(-1, 4, 4).transpose(0, 2, 1)
        if len(ibm) < len(jm):
            raise SceneError(path, f"skin {skin_index}: fewer inverseBindMatrices than joints")
        jm = jm @ ibm[: len(jm)]
    j, w = prep.joints, prep.weights
    if j.min(initial=0) < 0 or j.max(initial=0) >= len(jm):
        raise SceneError(path, f"skin {skin_index}: a JOINTS_n value is past its {len(jm)} joints")
    total = w.sum(axis=1)
    ok = total > 0
    w = np.where(ok[:, None], w / np.where(ok, total, 1.0)[:, None], 0.0)
    mats = np.einsum("vk,vkij->vij", w, jm[j])
    mats[~ok] = node_world  # no weights: the node's own transform
    p = np.einsum("vij,vj->vi", mats[:, :3, :3], prep.positions) + mats[:, :3, 3]
    normals = prep.normals
    if normals is not None:
        with np.errstate(all="ignore"):
            inv_t = np.linalg.pinv(mats[:, :3, :3]).transpose(0, 2, 1)
        normals = np.einsum("vij,vj->vi", inv_t, normals)
    return _Prepared(p, prep.faces, normals, prep.uv, prep.alpha, prep.double_sided, prep.nonfinite)


def _instance_matrices(data: GltfData, node: dict) -> np.ndarray | None:
    """(n, 4, 4) local matrices of ``EXT_mesh_gpu_instancing`` (T·R·S per instance)."""
    ext = (node.get("extensions") or {}).get("EXT_mesh_gpu_instancing")
    if not isinstance(ext, dict):
        return None
    attrs = ext.get("attributes") or {}
    types = {"TRANSLATION": "VEC3", "ROTATION": "VEC4", "SCALE": "VEC3"}
    arrays = {
        k: data.typed(v, (types[k],), f"EXT_mesh_gpu_instancing {k}")
        for k, v in attrs.items()
        if k in types
    }
    if not arrays:
        return None
    n = min(len(a) for a in arrays.values())
    t = arrays.get("TRANSLATION", np.zeros((n, 3)))[:n]
    q = arrays.get("ROTATION", np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)))[:n]
    s = arrays.get("SCALE", np.ones((n, 3)))[:n]
    r = _quat_matrices(q)
    m = np.tile(np.eye(4), (n, 1, 1))
    m[:, :3, :3] = r * s[:, None, :]
    m[:, :3, 3] = t
    return m


def _instanced(prep: _Prepared, mats: np.ndarray) -> _Prepared:
    """The primitive placed by each of ``mats`` (k, 4, 4), as one primitive: positions and
    normals (inverse-transpose) transformed at once, mirrored instances' winding flipped."""
    k, v = len(mats), len(prep.positions)
    a, t = mats[:, :3, :3], mats[:, :3, 3]
    with np.errstate(over="ignore", invalid="ignore"):
        pos = prep.positions @ a.transpose(0, 2, 1) + t[:, None, :]
        det = np.linalg.det(a)
    flip = (det < 0)[:, None, None]
    faces = np.where(flip, prep.faces[None][..., [0, 2, 1]], prep.faces[None])
    faces = faces + (np.arange(k, dtype=np.int64) * v)[:, None, None]
    normals = None
    if prep.normals is not None:
        with np.errstate(all="ignore"):
            inv_t = np.linalg.pinv(a).transpose(0, 2, 1)
            normals = (prep.normals @ inv_t.transpose(0, 2, 1)).reshape(-1, 3)
    uv = np.tile(prep.uv, (k, 1)) if prep.uv is not None else None
    return _Prepared(
        pos.reshape(-1, 3),
        faces.reshape(-1, 3),
        normals,
        uv,
        prep.alpha,
        prep.double_sided,
        prep.nonfinite,
    )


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
    repairs, skips and the features not applied are reported as :class:`SceneWarning`, each
    once per file."""
    path = Path(path)
    gltf = _read_gltf_json(path)
    notes = _Notes()
    try:
        check_fields(gltf)
        _check_external_files(path, gltf)
        _check_graph(path, gltf)
        _check_extensions(path, gltf, notes)
        scene = _build_scene(path, gltf, notes)
    except SceneError:
        raise
    except DataError as e:
        raise SceneError(path, str(e), "check the file with the Khronos glTF-Validator") from e
    except MemoryError as e:
        raise SceneError(path, "too large to load into this machine's memory") from e
    except ImportError as e:  # a decoder dependency missing from this install
        raise SceneError(
            path,
            f"compressed geometry needs the module {e.name!r}, which is not installed",
            f"pip install {'DracoPy' if e.name == 'DracoPy' else e.name}",
        ) from e
    except (KeyError, IndexError, TypeError, ValueError, AttributeError) as e:
        # A structurally broken file (wrong types, dangling indices) that got past the checks.
        raise SceneError(
            path,
            f"malformed glTF ({type(e).__name__}: {e})",
            "check the file with the Khronos glTF-Validator",
        ) from e
    notes.emit(path)
    return scene


_SURFACE_MODES = (4, 5, 6)
# Instancing multiplies memory: a bound so that a small file cannot ask for terabytes.
_MAX_INSTANCED_TRIANGLES = 50_000_000
_EYE = np.eye(4)


def _build_scene(path: Path, gltf: dict, notes: _Notes) -> Scene:
    data = GltfData(path, gltf)
    world = _node_world_matrices(gltf)
    nodes = gltf.get("nodes", [])
    mesh_defs = gltf.get("meshes", [])
    prepared: dict[tuple, _Prepared | None] = {}
    alphas: dict[int, np.ndarray | None] = {}
    meshes: list[Mesh] = []
    used: dict[str, int] = {}
    skipped_modes: dict[str, int] = {}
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
        mdef = mesh_defs[mi]
        prims = mdef.get("primitives", [])
        base = node.get("name") or mdef.get("name") or f"node{ni}"
        weights = tuple(float(w) for w in (node.get("weights") or mdef.get("weights") or ()))
        skinned = "skin" in node
        instances = _instance_matrices(data, node)
        for pi, prim in enumerate(prims):
            mode = prim.get("mode", 4)
            if mode not in _SURFACE_MODES:
                name = _MODE_NAMES.get(mode, f"mode-{mode} (no such glTF mode; 0..6)")
                skipped_modes[name] = skipped_modes.get(name, 0) + 1
                continue
            if "POSITION" not in (prim.get("attributes") or {}):
                notes.prim("a primitive without POSITION; skipped", base)
                continue
            label = base if len(prims) == 1 else f"{base}[{pi}]"
            used[label] = used.get(label, 0) + 1
            if used[label] > 1:
                label = f"{label}#{used[label]}"
            key = (mi, pi, weights if prim.get("targets") else (), skinned)
            if key not in prepared:  # named after the glTF mesh: shared by its nodes
                mname = mdef.get("name") or f"mesh{mi}"
                mlabel = mname if len(prims) == 1 else f"{mname}[{pi}]"
                prep = _prepare(path, gltf, data, key[:3], mlabel, alphas, notes, skinned)
                prepared[key] = prep
            prep = prepared[key]
            if not len(prep.faces):
                continue
            place = matrix
            if skinned and prep.joints is not None:
                prep = _skin_pose(path, gltf, data, world, node["skin"], prep, matrix)
                place = np.eye(4)
            if instances is None:
                meshes.append(_world_mesh(path, prep, place, label))
            elif len(instances):
                total = len(instances) * len(prep.faces)
                if total > _MAX_INSTANCED_TRIANGLES:
                    raise SceneError(
                        path,
                        f"node {ni} ('{base}'): EXT_mesh_gpu_instancing draws {len(instances)} "
                        f"× {len(prep.faces)} = {total} triangles, more than the "
                        f"{_MAX_INSTANCED_TRIANGLES} this tool draws",
                        "lower the instance count",
                    )
                meshes.append(_world_mesh(path, _instanced(prep, place @ instances), _EYE, label))
    for name, count in skipped_modes.items():
        notes.line(f"{count} {name} primitive{'s' if count > 1 else ''} skipped (not surfaces)")

    nan_only = sorted(
        {
            repr(mesh_defs[k[0]].get("name") or f"mesh{k[0]}")
            for k, p in prepared.items()
            if p.nonfinite and not len(p.faces)
        }
    )
    if meshes and nan_only:
        notes.line(f"mesh {', '.join(nan_only)}: every triangle has NaN or Inf positions; skipped")
    if not meshes:
        if nan_only:
            raise SceneError(
                path,
                f"no finite geometry: every triangle of mesh {', '.join(nan_only)} "
                "has NaN or Inf positions",
                "export the file again",
            )
        bad = [p.bad_indices for p in prepared.values() if p.bad_indices]
        if bad:  # the per-primitive warning would never be shown: this error says it
            more = f" (and {len(bad) - 1} more primitives)" if len(bad) > 1 else ""
            raise SceneError(
                path,
                f"no triangles to render: every triangle has an index past its vertices; "
                f"{bad[0]}{more}",
                "the file is damaged; check it with the Khronos glTF-Validator",
            )
        if skipped_modes:
            what = f" (the file has only {', '.join(skipped_modes)} primitives)"
        elif prepared:
            what = " (its triangle meshes are empty)"
        elif mesh_defs:
            what = " (no node of the scene uses its meshes)"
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
        pts = m.positions[referenced] if not referenced.all() else m.positions
        lo = np.minimum(lo, pts.min(axis=0))
        hi = np.maximum(hi, pts.max(axis=0))
    bounds = np.stack([lo, hi]).astype(np.float64)
    with np.errstate(over="ignore"):
        diag = float(np.linalg.norm(hi - lo))
    if not math.isfinite(diag):
        raise SceneError(
            path,
            f"the scene's size is not finite ({diag:g} m)",
            "fix the node transforms or the geometry",
        )
    cameras, ids, refused = _parse_cameras(path, gltf, world, (lo + hi) / 2.0, diag, notes)
    return Scene(
        path=path,
        name=path.stem,
        meshes=meshes,
        cameras=cameras,
        bounds=bounds,
        camera_ids=ids,
        camera_refused=refused,
    )
