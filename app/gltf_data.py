"""glTF buffers, buffer views and accessors → numpy arrays: the decoding we do ourselves.

trimesh's glTF reader (5.x) decodes every image of a file (seconds on a textured asset that AO
never looks at), and it ignores or refuses what exporters write by default: sparse accessors,
``KHR_mesh_quantization``'s normalized integers, ``EXT_meshopt_compression``, morph targets,
skins, ``EXT_mesh_gpu_instancing`` and ``TRIANGLE_FAN``. So geometry is read here, straight from
the glTF JSON and its buffers (``app.scene`` builds the scene from it):

- buffers: the GLB's BIN chunk, data URIs, files beside the .gltf (their lengths and ranges
  were checked by ``app.scene`` before anything is read);
- buffer views, with ``EXT_meshopt_compression`` decoded by meshoptimizer's own decoder (the
  ``meshopt`` binding), filters (octahedral, quaternion, exponential, colour) included;
- accessors: any component type and stride, ``normalized`` integers mapped to [-1, 1] / [0, 1]
  as the spec says, non-normalized integers taken as they are (quantized positions are scaled
  back by their node's transform), sparse substitution on top of the dense values (or zeros);
- ``KHR_draco_mesh_compression`` primitives, decoded by DracoPy (Google's Draco decoder);
- triangles from TRIANGLES, TRIANGLE_STRIP and TRIANGLE_FAN, indexed or not.
"""

from __future__ import annotations

import base64
import mmap
import os
import struct
from pathlib import Path
from urllib.parse import unquote

import numpy as np

_DTYPES = {5120: "<i1", 5121: "<u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
# normalized integer → float (glTF 2.0 §3.11): c / (2^(n-1) - 1), at least -1, if signed;
# c / (2^n - 1) if unsigned
_NORM = {5120: 127.0, 5121: 255.0, 5122: 32767.0, 5123: 65535.0, 5125: 4294967295.0}
_NCOMP = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
_CHUNK_BIN = 0x004E4942
# Sizes that only the JSON states (a decoded meshopt view, a sparse-only accessor): bounded.
_MAX_DECODED = 1 << 31
_MESHOPT_FILTERS = {
    "NONE": None,
    "OCTAHEDRAL": "OCTAHEDRAL",
    "QUATERNION": "QUATERNION",
    "EXPONENTIAL": "EXPONENTIAL",
    "COLOR": "COLOR",
}


class DataError(Exception):
    """A buffer, view or accessor cannot be decoded; the text names the entry."""


def _mapped(path: Path, offset: int, length: int | None):
    """The file's bytes [offset, offset + length) memory-mapped: only the pages the geometry
    reads are loaded, not the images that share the buffer."""
    with open(path, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        if size == 0:
            return b""
        mm = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
    end = size if length is None else min(size, offset + length)
    return memoryview(mm)[offset:end]


def glb_bin_chunk(path: Path) -> tuple[int, int] | None:
    """Where a GLB's BIN chunk starts and the length its header states, from the chunk
    headers (the file may be shorter); None when the file has no BIN chunk after its JSON."""
    with open(path, "rb") as f:
        head = f.read(20)
        json_len = struct.unpack_from("<I", head, 12)[0]
        f.seek(20 + json_len)
        chunk = f.read(8)
    if len(chunk) < 8:
        return None
    length, kind = struct.unpack("<2I", chunk)
    return (28 + json_len, length) if kind == _CHUNK_BIN else None


class GltfData:
    """Lazy, cached access to the binary data of one parsed glTF."""

    def __init__(self, path: Path, gltf: dict):
        self.path = path
        self.gltf = gltf
        self._buffers: dict[int, bytes] = {}
        self._views: dict[int, memoryview] = {}
        self._accessors: dict[tuple[int, bool], np.ndarray] = {}

    # -- buffers and views ---------------------------------------------------------------

    def buffer(self, i: int) -> bytes:
        if i not in self._buffers:
            buf = self.gltf["buffers"][i]
            uri = buf.get("uri")
            if uri is None:
                data = self._glb_bin() if self.path.suffix.lower() == ".glb" and i == 0 else None
                if data is None:  # meshopt's fallback buffer: never read when decoding
                    raise DataError(f"buffer {i} has no data")
            elif uri.startswith("data:"):
                head, _, payload = uri.partition(",")
                data = (
                    base64.b64decode(payload)
                    if ";base64" in head
                    else unquote(payload).encode("latin-1")
                )
            else:
                name = unquote(uri)
                p = self.path.parent / name
                data = _mapped(p if p.is_file() else self.path.parent / uri, 0, None)
            self._buffers[i] = data
        return self._buffers[i]

    def _glb_bin(self):
        chunk = glb_bin_chunk(self.path)
        return None if chunk is None else _mapped(self.path, *chunk)

    def view(self, i: int) -> memoryview:
        """The bytes of buffer view ``i`` (meshopt-decoded when it is compressed)."""
        if i not in self._views:
            v = self.gltf["bufferViews"][i]
            exts = v.get("extensions") or {}  # KHR_: the ratified name of the same layout
            mo = exts.get("EXT_meshopt_compression") or exts.get("KHR_meshopt_compression")
            if isinstance(mo, dict):
                self._views[i] = memoryview(self._meshopt(i, mo))
            else:
                off = int(v.get("byteOffset", 0))
                self._views[i] = memoryview(self.buffer(v["buffer"]))[
                    off : off + int(v["byteLength"])
                ]
        return self._views[i]

    def _meshopt(self, i: int, ext: dict) -> bytes:
        import meshopt  # meshoptimizer's decoder: EXT_meshopt_compression's reference codec

        off = int(ext.get("byteOffset", 0))
        src = bytes(memoryview(self.buffer(ext["buffer"]))[off : off + int(ext["byteLength"])])
        count, stride = int(ext["count"]), int(ext["byteStride"])
        length = int(self.gltf["bufferViews"][i]["byteLength"])
        if count * stride != length or length > _MAX_DECODED:  # a tiny file asking for TBs
            raise DataError(
                f"bufferView {i}: EXT_meshopt_compression count × byteStride = "
                f"{count * stride}, which must equal its byteLength {length} (at most "
                f"{_MAX_DECODED})"
            )
        mode, filt = ext.get("mode", "ATTRIBUTES"), ext.get("filter", "NONE")
        if mode not in ("ATTRIBUTES", "TRIANGLES", "INDICES") or filt not in _MESHOPT_FILTERS:
            raise DataError(
                f"bufferView {i}: EXT_meshopt_compression mode {mode!r} filter {filt!r}"
            )
        try:
            out = meshopt.decode_gltf_buffer(src, count, stride, mode, _MESHOPT_FILTERS[filt])
        except Exception as e:  # the decoder's own checks: corrupt or truncated data
            raise DataError(
                f"bufferView {i}: EXT_meshopt_compression data does not decode ({e})"
            ) from e
        return np.ascontiguousarray(out).tobytes()

    # -- accessors -------------------------------------------------------------------------

    def accessor(self, i: int, as_float: bool = True) -> np.ndarray:
        """Accessor ``i`` as a (count, components) array: float64 (normalized integers mapped
        to [-1, 1] or [0, 1]) when ``as_float``, else the stored integers as int64."""
        key = (i, as_float)
        if key not in self._accessors:
            self._accessors[key] = self._read_accessor(i, as_float)
        return self._accessors[key]

    def typed(self, i: int, types: tuple[str, ...], what: str, as_float: bool = True):
        """:meth:`accessor` for a use whose type the spec fixes (a morph target's POSITION is
        VEC3): another type would broadcast into the geometry silently, so it is refused."""
        typ = self.gltf["accessors"][i].get("type")
        if typ not in types:
            raise DataError(f"accessor {i} ({what}) is {typ!r}; the spec says {' or '.join(types)}")
        return self.accessor(i, as_float)

    def _read_accessor(self, i: int, as_float: bool) -> np.ndarray:
        acc = self.gltf["accessors"][i]
        ctype, typ, count = acc["componentType"], acc["type"], int(acc["count"])
        if ctype not in _DTYPES or typ not in _NCOMP:
            raise DataError(f"accessor {i}: componentType {ctype!r} / type {typ!r} unknown")
        if count < 0:
            raise DataError(f"accessor {i}: count {count} is negative")
        dtype, ncomp = np.dtype(_DTYPES[ctype]), _NCOMP[typ]
        if "bufferView" in acc:
            raw = self._strided(acc.get("bufferView"), acc, dtype, ncomp, count)
        else:  # zeros (a sparse-only accessor): the JSON alone sets its size, so bound it
            if count * ncomp * 8 > _MAX_DECODED:
                raise DataError(
                    f"accessor {i}: count {count} without a bufferView is more than this "
                    f"loader allocates ({_MAX_DECODED} bytes)"
                )
            raw = np.zeros((count, ncomp), dtype=dtype)
        sparse = acc.get("sparse")
        if isinstance(sparse, dict) and int(sparse.get("count", 0)) > 0:
            raw = raw.copy()
            n = int(sparse["count"])
            si, sv = sparse["indices"], sparse["values"]
            idx = self._plain(
                si["bufferView"], si.get("byteOffset", 0), _DTYPES[si["componentType"]], n
            )
            vals = self._plain(sv["bufferView"], sv.get("byteOffset", 0), dtype, n * ncomp)
            idx = idx.astype(np.int64)
            if len(idx) and (idx.min() < 0 or idx.max() >= count):
                raise DataError(f"accessor {i}: sparse index past its count {count}")
            raw[idx] = vals.reshape(n, ncomp)
        if not as_float:
            return raw.astype(np.int64)
        out = raw.astype(np.float64)
        if acc.get("normalized") and ctype in _NORM:
            out /= _NORM[ctype]
            if ctype in (5120, 5122):
                np.maximum(out, -1.0, out=out)
        return out

    def _strided(self, vi, acc: dict, dtype: np.dtype, ncomp: int, count: int) -> np.ndarray:
        view = self.view(vi)
        elem = dtype.itemsize * ncomp
        stride = int(self.gltf["bufferViews"][vi].get("byteStride") or elem)
        if stride < elem:  # elements would overlap: every value read from the wrong bytes
            raise DataError(
                f"bufferView {vi}: byteStride {stride} is less than one element of its accessor "
                f"({elem} bytes)"
            )
        off = int(acc.get("byteOffset", 0))
        if count == 0:
            return np.zeros((0, ncomp), dtype=dtype)
        need = off + stride * (count - 1) + elem
        if need > len(view):
            raise DataError(
                f"accessor needs {need} bytes of bufferView {vi}, which has {len(view)}"
            )
        if stride == elem:
            return np.frombuffer(view, dtype=dtype, count=count * ncomp, offset=off).reshape(
                count, ncomp
            )
        return (
            np.lib.stride_tricks.as_strided(
                np.frombuffer(view, dtype=np.uint8, count=need - off, offset=off).view(np.uint8),
                shape=(count, elem),
                strides=(stride, 1),
            )
            .copy()
            .view(dtype)
            .reshape(count, ncomp)
        )

    def _plain(self, vi: int, off, dtype, n: int) -> np.ndarray:
        view = self.view(vi)
        dtype = np.dtype(dtype)
        off = int(off)
        if off + n * dtype.itemsize > len(view):
            raise DataError(
                f"sparse data needs {off + n * dtype.itemsize} bytes of bufferView {vi}"
            )
        return np.frombuffer(view, dtype=dtype, count=n, offset=off)

    # -- Draco -------------------------------------------------------------------------------

    def draco(self, ext: dict, attributes: dict) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """A ``KHR_draco_mesh_compression`` primitive: its attributes (float64, normalized
        as the primitive's accessors say) and its triangle indices."""
        import DracoPy  # Google's Draco decoder: the extension's reference codec

        try:
            mesh = DracoPy.decode(bytes(self.view(ext["bufferView"])))
        except Exception as e:
            raise DataError(f"KHR_draco_mesh_compression data does not decode ({e})") from e
        out = {}
        for name, uid in (ext.get("attributes") or {}).items():
            att = mesh.get_attribute_by_unique_id(int(uid))
            if att is None:
                raise DataError(f"Draco data has no attribute {uid} ({name})")
            data = np.asarray(att["data"])
            data = data.reshape(len(data), -1)
            acc = self.gltf["accessors"][attributes[name]] if name in attributes else {}
            arr = data.astype(np.float64)
            ctype = acc.get("componentType")
            if acc.get("normalized") and data.dtype.kind in "iu" and ctype in _NORM:
                arr /= _NORM[ctype]
            out[name] = arr
        faces = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))), dtype=np.int64).reshape(-1, 3)
        return out, faces


def triangles(mode: int, indices: np.ndarray | None, count: int) -> np.ndarray:
    """(M, 3) triangles of a TRIANGLES (4), TRIANGLE_STRIP (5) or TRIANGLE_FAN (6) primitive,
    with the spec's winding (glTF 2.0 §3.7.2.1)."""
    idx = np.arange(count, dtype=np.int64) if indices is None else indices.reshape(-1)
    if mode == 4:
        return idx[: len(idx) // 3 * 3].reshape(-1, 3)
    n = len(idx) - 2
    if n <= 0:
        return np.zeros((0, 3), dtype=np.int64)
    i = np.arange(n)
    if mode == 5:  # p_i = {v_i, v_(i+(1+i%2)), v_(i+(2-i%2))}
        return np.stack([idx[i], idx[i + 1 + i % 2], idx[i + 2 - i % 2]], axis=1)
    return np.stack([idx[i + 1], idx[i + 2], np.full(n, idx[0])], axis=1)  # fan


# -- the JSON types of what the loader reads --------------------------------------------------
# A wrong type or length would otherwise surface as numpy's or Python's own words
# ("could not broadcast", "'str' object has no attribute") without the field; one check here,
# before anything is read, names it as a JSON path (``nodes[3].matrix``).


def _is_int(v) -> bool:
    return (isinstance(v, int) and not isinstance(v, bool)) or (
        isinstance(v, float) and v.is_integer()
    )


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _int_field(entry: dict, key: str, where: str, required: bool = False) -> None:
    if key not in entry:
        if required:
            raise DataError(f"{where}.{key} is missing")
        return
    v = entry[key]
    if not _is_int(v):
        raise DataError(f"{where}.{key} is {v!r}; it must be an integer")
    if v < 0:
        raise DataError(f"{where}.{key} is negative ({v:g}); it must be 0 or more")


def _numbers_field(entry: dict, key: str, where: str, length: int | None = None) -> None:
    if key not in entry:
        return
    v = entry[key]
    if not isinstance(v, list) or not all(_is_number(x) for x in v):
        what = "numbers" if length is None else f"{length} numbers"
        raise DataError(f"{where}.{key} is {_short(v)}; it must be a list of {what}")
    if length is not None and len(v) != length:
        raise DataError(
            f"{where}.{key} has {len(v)} element{'s' if len(v) != 1 else ''}; "
            f"it must be {length} numbers"
        )


def _number_field(entry: dict, key: str, where: str) -> None:
    if key in entry and not _is_number(entry[key]):
        raise DataError(f"{where}.{key} is {_short(entry[key])}; it must be a number")


def _short(v) -> str:
    text = repr(v)
    return text if len(text) <= 40 else text[:37] + "..."


def _entries(gltf: dict, key: str):
    """(where, entry) of each object of the top-level list ``key``."""
    for i, e in enumerate(gltf.get(key) or []):
        if not isinstance(e, dict):
            raise DataError(f"{key}[{i}] is {_short(e)}; it must be an object")
        yield f"{key}[{i}]", e


def _object(entry: dict, key: str, where: str) -> dict:
    v = entry.get(key)
    if v is None:
        return {}
    if not isinstance(v, dict):
        raise DataError(f"{where}.{key} is {_short(v)}; it must be an object")
    return v


def check_fields(gltf: dict) -> None:
    """Raise :class:`DataError` naming the first field the loader reads whose JSON type,
    length or sign is wrong (the indices between entries are ``app.scene``'s check)."""
    for key in ("buffers", "bufferViews", "accessors", "nodes", "meshes", "materials", "cameras"):
        if not isinstance(gltf.get(key, []), list):
            raise DataError(f"'{key}' is {_short(gltf[key])}; it must be a list")
    for where, buf in _entries(gltf, "buffers"):
        _int_field(buf, "byteLength", where, required=True)
        if "uri" in buf and not isinstance(buf["uri"], str):
            raise DataError(f"{where}.uri is {_short(buf['uri'])}; it must be a string")
    for where, v in _entries(gltf, "bufferViews"):
        _int_field(v, "buffer", where, required=True)
        _int_field(v, "byteLength", where, required=True)
        _int_field(v, "byteOffset", where)
        _int_field(v, "byteStride", where)
        exts = _object(v, "extensions", where)
        for name in ("EXT_meshopt_compression", "KHR_meshopt_compression"):
            mo = _object(exts, name, f"{where}.extensions")
            w = f"{where}.extensions.{name}"
            for k in ("buffer", "byteLength", "count", "byteStride") if mo else ():
                _int_field(mo, k, w, required=True)
            _int_field(mo, "byteOffset", w)
    for where, acc in _entries(gltf, "accessors"):
        _int_field(acc, "count", where, required=True)
        _int_field(acc, "byteOffset", where)
        for k in ("componentType", "type"):
            if k not in acc:
                raise DataError(f"{where}.{k} is missing")
        sparse = _object(acc, "sparse", where)
        if sparse:
            _int_field(sparse, "count", f"{where}.sparse", required=True)
            for part in ("indices", "values"):
                p = _object(sparse, part, f"{where}.sparse")
                if not p:
                    raise DataError(f"{where}.sparse.{part} is missing")
                _int_field(p, "byteOffset", f"{where}.sparse.{part}")
            ct = sparse["indices"].get("componentType")
            if ct not in (5121, 5123, 5125):
                raise DataError(
                    f"{where}.sparse.indices.componentType is {_short(ct)}; it must be 5121, "
                    "5123 or 5125 (unsigned byte, short or int)"
                )
    for where, node in _entries(gltf, "nodes"):
        for k, n in (("matrix", 16), ("translation", 3), ("rotation", 4), ("scale", 3)):
            _numbers_field(node, k, where, n)
        _numbers_field(node, "weights", where)
        _object(node, "extensions", where)
    for where, mesh in _entries(gltf, "meshes"):
        _numbers_field(mesh, "weights", where)
        prims = mesh.get("primitives", [])
        if not isinstance(prims, list):
            raise DataError(f"{where}.primitives is {_short(prims)}; it must be a list")
        for pi, p in enumerate(prims):
            pw = f"{where}.primitives[{pi}]"
            if not isinstance(p, dict):
                raise DataError(f"{pw} is {_short(p)}; it must be an object")
            _int_field(p, "mode", pw)
            _object(p, "attributes", pw)
            draco = _object(_object(p, "extensions", pw), "KHR_draco_mesh_compression", pw)
            for name, uid in _object(
                draco, "attributes", f"{pw}.extensions.KHR_draco_mesh_compression"
            ).items():
                if not _is_int(uid):
                    raise DataError(
                        f"{pw}.extensions.KHR_draco_mesh_compression.attributes.{name} is "
                        f"{_short(uid)}; it must be an integer (a Draco attribute id)"
                    )
            targets = p.get("targets", [])
            if not isinstance(targets, list) or not all(isinstance(t, dict) for t in targets):
                raise DataError(f"{pw}.targets is {_short(targets)}; it must be a list of objects")
    for where, mat in _entries(gltf, "materials"):
        pbr = _object(mat, "pbrMetallicRoughness", where)
        _numbers_field(pbr, "baseColorFactor", f"{where}.pbrMetallicRoughness", 4)
        _number_field(mat, "alphaCutoff", where)
        tex = _object(pbr, "baseColorTexture", f"{where}.pbrMetallicRoughness")
        tw = f"{where}.pbrMetallicRoughness.baseColorTexture"
        _int_field(tex, "texCoord", tw)
        tt = _object(_object(tex, "extensions", tw), "KHR_texture_transform", f"{tw}.extensions")
        tw += ".extensions.KHR_texture_transform"
        _numbers_field(tt, "offset", tw, 2)
        _numbers_field(tt, "scale", tw, 2)
        _number_field(tt, "rotation", tw)
    for where, cam in _entries(gltf, "cameras"):
        persp = cam.get("perspective")
        if isinstance(persp, dict):
            for k in ("yfov", "znear", "zfar", "aspectRatio"):
                _number_field(persp, k, f"{where}.perspective")
