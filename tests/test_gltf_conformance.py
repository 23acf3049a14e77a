"""glTF conformance: one small file per feature exporters write, generated here (Draco and
meshopt encoded with the libraries the loader decodes with), each checked against an
independent numpy reading of the same JSON and buffers (world-space positions of the posed,
instanced, morphed mesh) and rendered through the CLI; broken files as fault tests.

Tolerances: 1e-5 m (float32 rounding of world positions) where the file stores floats or
integers exactly; Draco's 14-bit quantization: range / 2^14; meshopt's 8-bit octahedral
normals: 0.02 (one step of 1/127 on each of two components, renormalised)."""

from __future__ import annotations

import base64
import json
import math
import struct
import warnings
from pathlib import Path

import numpy as np
import pytest

from app import cli
from app.scene import SceneError, SceneWarning, load_scene

F32, U8, I8, I16, U16, U32 = 5126, 5121, 5120, 5122, 5123, 5125
_NP = {F32: np.float32, U8: np.uint8, I8: np.int8, I16: np.int16, U16: np.uint16, U32: np.uint32}
_TYPES = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4", 16: "MAT4"}
TOL = 1e-5


# --------------------------------------------------------------------------------------------
# Writing files
# --------------------------------------------------------------------------------------------


class Builder:
    """A glTF with one binary buffer, written as .glb (or .gltf with a data URI)."""

    def __init__(self):
        self.g: dict = {
            "asset": {"version": "2.0"},
            "scene": 0,
            "scenes": [{"nodes": []}],
            "nodes": [],
            "meshes": [],
            "accessors": [],
            "bufferViews": [],
            "buffers": [{"byteLength": 0}],
        }
        self.blob = bytearray()

    def view(self, data: bytes, buffer: int = 0, **extra) -> int:
        while len(self.blob) % 4:
            self.blob.append(0)
        self.g["bufferViews"].append(
            {"buffer": buffer, "byteOffset": len(self.blob), "byteLength": len(data), **extra}
        )
        self.blob.extend(data)
        return len(self.g["bufferViews"]) - 1

    def acc(self, arr, ctype=F32, normalized=False, bounds=True, data=True, **extra) -> int:
        """An accessor of ``arr``; ``data=False``: none of its bytes are written (Draco,
        sparse-only, or a view given in ``extra``)."""
        arr = np.asarray(arr)
        arr = arr.reshape(len(arr), -1)
        a = {"componentType": ctype, "count": len(arr), "type": _TYPES[arr.shape[1]], **extra}
        if data and "bufferView" not in extra:
            a["bufferView"] = self.view(np.ascontiguousarray(arr, _NP[ctype]).tobytes())
        if normalized:
            a["normalized"] = True
        if a["type"] == "VEC3" and bounds:
            a["min"] = arr.min(axis=0).tolist()
            a["max"] = arr.max(axis=0).tolist()
        self.g["accessors"].append(a)
        return len(self.g["accessors"]) - 1

    def mesh(self, prims: list[dict], **extra) -> int:
        self.g["meshes"].append({"primitives": prims, **extra})
        return len(self.g["meshes"]) - 1

    def node(self, root: bool = True, **fields) -> int:
        self.g["nodes"].append(fields)
        i = len(self.g["nodes"]) - 1
        if root:
            self.g["scenes"][0]["nodes"].append(i)
        return i

    def write(self, path: Path) -> Path:
        self.g["buffers"][0]["byteLength"] = len(self.blob)
        if path.suffix == ".gltf":
            uri = "data:application/octet-stream;base64," + base64.b64encode(self.blob).decode()
            self.g["buffers"][0]["uri"] = uri
            path.write_text(json.dumps(self.g))
            return path
        text = json.dumps(self.g).encode()
        text += b" " * (-len(text) % 4)
        blob = bytes(self.blob) + b"\0" * (-len(self.blob) % 4)
        out = b"glTF" + struct.pack("<2I", 2, 12 + 8 + len(text) + 8 + len(blob))
        out += struct.pack("<2I", len(text), 0x4E4F534A) + text
        out += struct.pack("<2I", len(blob), 0x004E4942) + blob
        path.write_bytes(out)
        return path


def _grid(n: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """An n×n height field on [0, 1]²: positions (n², 3), triangles (2(n-1)², 3)."""
    u, v = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    pos = np.stack([u.ravel(), 0.2 * np.sin(3 * u.ravel() + 2 * v.ravel()), v.ravel()], axis=1)
    i = np.arange(n * n).reshape(n, n)
    a, b, c, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel()
    faces = np.concatenate([np.stack([a, c, b], 1), np.stack([b, c, d], 1)])
    return pos.astype(np.float32), faces.astype(np.uint32)


# --------------------------------------------------------------------------------------------
# The independent reading (numpy on the JSON and the bytes; shares no code with app.scene)
# --------------------------------------------------------------------------------------------


def _read_glb(path: Path) -> tuple[dict, bytes]:
    data = path.read_bytes()
    jlen = struct.unpack_from("<I", data, 12)[0]
    g = json.loads(data[20 : 20 + jlen])
    blen = struct.unpack_from("<I", data, 20 + jlen)[0]
    return g, data[28 + jlen : 28 + jlen + blen]


def oracle_accessor(g: dict, blob: bytes, i: int) -> np.ndarray:
    a = g["accessors"][i]
    n = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}[a["type"]]
    dt = np.dtype(_NP[a["componentType"]]).newbyteorder("<")
    out = np.zeros((a["count"], n))
    if "bufferView" in a:
        v = g["bufferViews"][a["bufferView"]]
        stride = v.get("byteStride", dt.itemsize * n)
        base = v.get("byteOffset", 0) + a.get("byteOffset", 0)
        for k in range(a["count"]):
            out[k] = np.frombuffer(blob, dt, n, base + k * stride)
    if "sparse" in a:
        s = a["sparse"]
        iv, vv = (
            g["bufferViews"][s["indices"]["bufferView"]],
            g["bufferViews"][s["values"]["bufferView"]],
        )
        idx = np.frombuffer(blob, _NP[s["indices"]["componentType"]], s["count"], iv["byteOffset"])
        vals = np.frombuffer(blob, dt, s["count"] * n, vv["byteOffset"]).reshape(-1, n)
        out[idx.astype(int)] = vals
    if a.get("normalized"):
        info = np.iinfo(dt)
        out = np.maximum(out / info.max, -1.0)
    return out


def oracle_local(node: dict) -> np.ndarray:
    if "matrix" in node:
        return np.array(node["matrix"], float).reshape(4, 4).T
    x, y, z, w = node.get("rotation", [0, 0, 0, 1])
    r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    m = np.eye(4)
    m[:3, :3] = r @ np.diag(node.get("scale", [1, 1, 1]))
    m[:3, 3] = node.get("translation", [0, 0, 0])
    return m


def oracle_world(g: dict, ni: int) -> np.ndarray:
    parents = {c: p for p, n in enumerate(g["nodes"]) for c in n.get("children", [])}
    m = oracle_local(g["nodes"][ni])
    while ni in parents:
        ni = parents[ni]
        m = oracle_local(g["nodes"][ni]) @ m
    return m


def oracle_positions(path: Path, ni: int, pi: int = 0) -> np.ndarray:
    """World positions of primitive ``pi`` of node ``ni``: morphed by the node's (else the
    mesh's) weights, skinned by its joints, one block per GPU instance."""
    g, blob = _read_glb(path)
    node = g["nodes"][ni]
    mesh = g["meshes"][node["mesh"]]
    prim = mesh["primitives"][pi]
    p = oracle_accessor(g, blob, prim["attributes"]["POSITION"])
    weights = node.get("weights", mesh.get("weights", []))
    for t, w in zip(prim.get("targets", []), weights, strict=False):
        p = p + w * oracle_accessor(g, blob, t["POSITION"])
    ph = np.c_[p, np.ones(len(p))]
    if "skin" in node:
        skin = g["skins"][node["skin"]]
        ibm = oracle_accessor(g, blob, skin["inverseBindMatrices"]).reshape(-1, 4, 4)
        joints = oracle_accessor(g, blob, prim["attributes"]["JOINTS_0"]).astype(int)
        wts = oracle_accessor(g, blob, prim["attributes"]["WEIGHTS_0"])
        out = np.zeros_like(ph)
        for v in range(len(p)):
            for k in range(4):
                j = joints[v, k]
                jm = oracle_world(g, skin["joints"][j]) @ ibm[j].T
                out[v] += wts[v, k] * (jm @ ph[v])
        return out[:, :3]
    world = oracle_world(g, ni)
    inst = (node.get("extensions") or {}).get("EXT_mesh_gpu_instancing")
    if not inst:
        return (ph @ world.T)[:, :3]
    at = inst["attributes"]
    t, q, s = (oracle_accessor(g, blob, at[k]) for k in ("TRANSLATION", "ROTATION", "SCALE"))
    blocks = []
    for k in range(len(t)):
        m = oracle_local({"translation": t[k], "rotation": q[k], "scale": s[k]})
        blocks.append((ph @ (world @ m).T)[:, :3])
    return np.concatenate(blocks)


# --------------------------------------------------------------------------------------------
# The files, one per feature
# --------------------------------------------------------------------------------------------


def make_quantized(d: Path) -> Path:
    """KHR_mesh_quantization as gltfpack writes it: int16 positions scaled back by the node,
    int8 normalized normals, uint16 normalized UVs; sparse positions on top."""
    pos, faces = _grid()
    b = Builder()
    q = np.round(pos * 1000).astype(np.int16)
    nrm = np.tile([0, 127, 0], (len(pos), 1)).astype(np.int8)
    uv = np.round(pos[:, [0, 2]] * 65535).astype(np.uint16)
    attrs = {
        "POSITION": b.acc(q, I16),
        "NORMAL": b.acc(nrm, I8, normalized=True),
        "TEXCOORD_0": b.acc(uv, U16, normalized=True),
    }
    # sparse: vertex 7 raised by 0.3 m (300 quantized units)
    acc = b.g["accessors"][attrs["POSITION"]]
    raised = q[7].copy()
    raised[1] += 300
    acc["sparse"] = {
        "count": 1,
        "indices": {"bufferView": b.view(np.array([7], np.uint16).tobytes()), "componentType": U16},
        "values": {"bufferView": b.view(raised.astype(np.int16).tobytes())},
    }
    acc["max"] = np.maximum(acc["max"], raised).tolist()
    prim = {"attributes": attrs, "indices": b.acc(faces.ravel(), U32)}
    b.node(mesh=b.mesh([prim]), scale=[1e-3] * 3, translation=[0.5, 0, 0])
    # normalized uint16 positions on [0, 1], the node's matrix mapping them back (gltfpack -vpn)
    lo, span = pos.min(axis=0), np.ptp(pos, axis=0).max()
    un = np.round((pos - lo) / span * 65535).astype(np.uint16)
    prim = {"attributes": {"POSITION": b.acc(un, U16, normalized=True)}, "indices": prim["indices"]}
    matrix = np.eye(4) * span
    matrix[3] = [*lo, 1.0]  # column-major: the last four numbers are the translation
    b.node(mesh=b.mesh([prim]), matrix=matrix.ravel().tolist())
    b.g["extensionsUsed"] = b.g["extensionsRequired"] = ["KHR_mesh_quantization"]
    return b.write(d / "quantized.glb")


def make_morph(d: Path) -> Path:
    """Morph targets: a dense one and a sparse-only one (no bufferView), the mesh's default
    weights on one node, the node's own weights overriding them on another."""
    pos, faces = _grid()
    b = Builder()
    dense = np.tile([0.0, 0.5, 0.0], (len(pos), 1))
    sparse_acc = b.acc(np.zeros((len(pos), 3)), data=False, bounds=False)
    b.g["accessors"][sparse_acc]["sparse"] = {
        "count": 2,
        "indices": {
            "bufferView": b.view(np.array([3, 20], np.uint32).tobytes()),
            "componentType": U32,
        },
        "values": {"bufferView": b.view(np.array([[0, 1, 0], [0, -1, 0]], np.float32).tobytes())},
    }
    prim = {
        "attributes": {"POSITION": b.acc(pos)},
        "indices": b.acc(faces.ravel(), U32),
        "targets": [{"POSITION": b.acc(dense)}, {"POSITION": sparse_acc}],
    }
    m = b.mesh([prim], weights=[0.5, 1.0])
    b.node(name="default", mesh=m)
    b.node(name="override", mesh=m, weights=[1.0, -0.5], translation=[2, 0, 0])
    return b.write(d / "morph.glb")


def make_skin(d: Path) -> Path:
    """A 2-joint strip whose joint pose differs from its bind pose (the elbow turned 90°), the
    mesh node's own transform to be ignored; normalized uint8 weights."""
    n = 9
    x = np.linspace(0, 2, n)
    # the strip lies along x at y = 1, where the joints are bound: root (0, 1, 0), elbow (1, 1, 0)
    pos = np.concatenate([np.c_[x, np.ones(n), np.zeros(n)], np.c_[x, np.ones(n), np.ones(n)]])
    faces = np.array(
        [[i, i + n, i + 1] for i in range(n - 1)]
        + [[i + 1, i + n, i + n + 1] for i in range(n - 1)]
    )
    w1 = np.clip(pos[:, 0] - 0.5, 0, 1)  # blend over x in [0.5, 1.5]
    w8 = np.zeros((len(pos), 4), np.uint8)
    w8[:, 1] = np.round(w1 * 255)
    w8[:, 0] = 255 - w8[:, 1]  # sum exactly 255
    b = Builder()
    attrs = {
        "POSITION": b.acc(pos),
        "JOINTS_0": b.acc(np.tile([0, 1, 0, 0], (len(pos), 1)), U8),
        "WEIGHTS_0": b.acc(w8, U8, normalized=True),
    }
    mesh = b.mesh([{"attributes": attrs, "indices": b.acc(faces.ravel(), U32)}])
    half = math.sqrt(0.5)
    root = b.node(name="root", children=[1], translation=[0, 1, 0])
    b.node(root=False, name="elbow", translation=[1, 0, 0], rotation=[0, 0, half, half])
    ibm = np.stack([np.eye(4), np.eye(4)])
    ibm[0, :3, 3] = [0, -1, 0]  # inverse of the bind pose
    ibm[1, :3, 3] = [-1, -1, 0]
    skin_ibm = b.acc(ibm.transpose(0, 2, 1).reshape(2, 16))
    b.g["skins"] = [{"joints": [root, 1], "inverseBindMatrices": skin_ibm}]
    b.node(name="body", mesh=mesh, skin=0, translation=[100, 0, 0])
    return b.write(d / "skin.glb")


def make_instanced(d: Path) -> Path:
    """EXT_mesh_gpu_instancing: 125 instances with their own translation, rotation, scale."""
    pos, faces = _grid(3)
    b = Builder()
    rng = np.random.default_rng(3)
    t = np.stack(np.meshgrid(*[np.arange(5.0) * 2] * 3), -1).reshape(-1, 3)
    q = rng.normal(size=(125, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    s = rng.uniform(0.5, 1.5, size=(125, 3))
    mesh = b.mesh([{"attributes": {"POSITION": b.acc(pos)}, "indices": b.acc(faces.ravel(), U32)}])
    ext = {"attributes": {"TRANSLATION": b.acc(t), "ROTATION": b.acc(q), "SCALE": b.acc(s)}}
    b.node(mesh=mesh, translation=[0, 0, -3], extensions={"EXT_mesh_gpu_instancing": ext})
    b.g["extensionsUsed"] = ["EXT_mesh_gpu_instancing"]
    return b.write(d / "instanced.glb")


def make_fan(d: Path) -> Path:
    """TRIANGLE_FAN (a disc) and TRIANGLE_STRIP, non-indexed and indexed."""
    a = np.linspace(0, 2 * np.pi, 13)
    disc = np.c_[np.cos(a), np.zeros(13), np.sin(a)]
    disc = np.vstack([[0, 0, 0], disc[::-1]])  # counter-clockwise seen from +y
    b = Builder()
    strip = np.array([[0, 0, 2], [0, 0, 3], [1, 0, 2], [1, 0, 3], [2, 0, 2]], float)
    prims = [
        {"attributes": {"POSITION": b.acc(disc)}, "mode": 6},
        {"attributes": {"POSITION": b.acc(strip)}, "indices": b.acc(np.arange(5), U16), "mode": 5},
    ]
    b.node(mesh=b.mesh(prims))
    return b.write(d / "fan.glb")


def make_draco(d: Path, preserve_order: bool = True, shape=None, name=None, lift=0.5):
    import DracoPy

    pos, faces = shape or _grid(8)
    blob = DracoPy.encode(pos, faces, quantization_bits=14, preserve_order=preserve_order)
    uid = next(a["unique_id"] for a in DracoPy.decode(blob).attributes if a["attribute_type"] == 0)
    b = Builder()
    ext = {"bufferView": b.view(blob), "attributes": {"POSITION": uid}}
    p_acc = b.acc(pos, data=False)
    i_acc = b.acc(faces.ravel(), U32, data=False)
    prim = {"attributes": {"POSITION": p_acc}, "indices": i_acc}
    prim["extensions"] = {"KHR_draco_mesh_compression": ext}
    b.node(mesh=b.mesh([prim]), translation=[0, lift, 0])
    b.g["extensionsUsed"] = b.g["extensionsRequired"] = ["KHR_draco_mesh_compression"]
    name = name or ("draco.glb" if preserve_order else "draco_reordered.glb")
    return b.write(d / name), pos, faces


def _meshopt_view(b: Builder, rows: np.ndarray, count: int, stride: int, mode: str, filt=None, **v):
    """A bufferView compressed by meshoptimizer's encoder into buffer 0, its placeholder in
    buffer 1 (the fallback buffer without data, made on first use)."""
    import meshopt

    if len(b.g["buffers"]) == 1:
        ext = {"EXT_meshopt_compression": {"fallback": True}}
        b.g["buffers"].append({"byteLength": 0, "extensions": ext})
        b.g["extensionsUsed"] = b.g["extensionsRequired"] = ["EXT_meshopt_compression"]
    enc = meshopt.encode_gltf_buffer(rows, mode)
    while len(b.blob) % 4:
        b.blob.append(0)
    ext = {
        "buffer": 0,
        "byteOffset": len(b.blob),
        "byteLength": len(enc),
        "byteStride": stride,
        "count": count,
        "mode": mode,
    }
    if filt:
        ext["filter"] = filt
    b.blob.extend(enc)
    fallback = b.g["buffers"][1]
    b.g["bufferViews"].append(
        {
            "buffer": 1,
            "byteOffset": fallback["byteLength"],
            "byteLength": count * stride,
            **v,
            "extensions": {"EXT_meshopt_compression": ext},
        }
    )
    fallback["byteLength"] += count * stride
    return len(b.g["bufferViews"]) - 1


def make_meshopt(d: Path, shape=None, name: str = "meshopt.glb"):
    """EXT_meshopt_compression as gltfpack -cc writes it: attributes, octahedral normals,
    triangle indices, each view in a fallback buffer without data."""
    import meshopt

    pos, faces = shape or _grid(7)
    nrm = pos - [0.5, -1.0, 0.5]
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    b = Builder()
    n = len(pos)
    pv = _meshopt_view(b, pos.view(np.uint8).reshape(n, 12), n, 12, "ATTRIBUTES", byteStride=12)
    oct_rows = meshopt.encode_filter_oct(np.c_[nrm, np.zeros(n)].astype(np.float32), 4, 8)
    nv = _meshopt_view(b, oct_rows, n, 4, "ATTRIBUTES", "OCTAHEDRAL", byteStride=4)
    iv = _meshopt_view(b, faces.ravel().astype(np.uint32), faces.size, 4, "TRIANGLES")
    attrs = {
        "POSITION": b.acc(pos, bufferView=pv),
        "NORMAL": b.acc(nrm, I8, normalized=True, bounds=False, bufferView=nv),
    }
    if shape is not None:  # the variant of a shape: its normals computed, as the float file's
        del attrs["NORMAL"]
    prim = {"attributes": attrs, "indices": b.acc(faces.ravel(), U32, bufferView=iv)}
    b.node(mesh=b.mesh([prim]))
    return b.write(d / name), pos, faces, nrm


def make_meshopt_instanced(d: Path) -> Path:
    """gltfpack's instancing: EXPONENTIAL-filtered translations and positions, QUATERNION-
    filtered rotations (int16 normalized), INDICES-mode indices."""
    import meshopt

    pos, faces = _grid(4)
    rng = np.random.default_rng(5)
    k = 20
    t = rng.uniform(-3, 3, (k, 3)).astype(np.float32)
    q = rng.normal(size=(k, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    b = Builder()
    n = len(pos)
    pv = _meshopt_view(
        b, meshopt.encode_filter_exp(pos, 15), n, 12, "ATTRIBUTES", "EXPONENTIAL", byteStride=12
    )
    tv = _meshopt_view(b, meshopt.encode_filter_exp(t, 15), k, 12, "ATTRIBUTES", "EXPONENTIAL")
    qv = _meshopt_view(
        b, meshopt.encode_filter_quat(q.astype(np.float32), 8, 12), k, 8, "ATTRIBUTES", "QUATERNION"
    )
    iv = _meshopt_view(b, faces.ravel().astype(np.uint32), faces.size, 4, "INDICES")
    prim = {
        "attributes": {"POSITION": b.acc(pos, bufferView=pv)},
        "indices": b.acc(faces.ravel(), U32, bufferView=iv),
    }
    ext = {
        "attributes": {
            "TRANSLATION": b.acc(t, bufferView=tv),
            "ROTATION": b.acc(q, I16, normalized=True, bufferView=qv),
        }
    }
    b.node(mesh=b.mesh([prim]), extensions={"EXT_mesh_gpu_instancing": ext})
    b.g["extensionsUsed"] = [*b.g["extensionsUsed"], "EXT_mesh_gpu_instancing"]
    return b.write(d / "meshopt_instanced.glb")


# --------------------------------------------------------------------------------------------
# Each feature against the independent reading
# --------------------------------------------------------------------------------------------


def _quiet(path: Path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return load_scene(path)


def test_quantized_and_sparse(tmp_path):
    p = make_quantized(tmp_path)
    s = _quiet(p)
    m, un = s.meshes
    np.testing.assert_allclose(m.positions, oracle_positions(p, 0), atol=TOL)
    np.testing.assert_allclose(un.positions, oracle_positions(p, 1), atol=TOL)
    pos, _ = _grid()
    np.testing.assert_allclose(un.positions, pos, atol=2e-5)  # 16 bits over 1 m
    expect = pos + [0.5, 0, 0]
    expect[7, 1] += 0.3
    np.testing.assert_allclose(m.positions, expect, atol=1e-3)  # the float grid, to 1 mm
    np.testing.assert_allclose(m.normals, np.tile([0, 1, 0], (len(pos), 1)), atol=1e-6)


def test_morph_default_and_node_weights(tmp_path):
    p = make_morph(tmp_path)
    s = _quiet(p)
    a, b = s.meshes
    for m, ni in ((a, 0), (b, 1)):
        np.testing.assert_allclose(m.positions, oracle_positions(p, ni), atol=TOL)
    pos, _ = _grid()
    np.testing.assert_allclose(a.positions[0], pos[0] + [0, 0.25, 0], atol=TOL)  # 0.5 · dense
    np.testing.assert_allclose(a.positions[3], pos[3] + [0, 1.25, 0], atol=TOL)  # + sparse
    np.testing.assert_allclose(b.positions[20], pos[20] + [2, 1.0, 0], atol=TOL)  # 1 − (−0.5)


def test_skin_posed_by_joints(tmp_path):
    p = make_skin(tmp_path)
    s = _quiet(p)
    (m,) = s.meshes
    want = oracle_positions(p, 2)
    np.testing.assert_allclose(m.positions, want, atol=TOL)
    # the tip (x = 2, weight 1 on the elbow) turned 90° about z at the elbow (1, 1, 0)
    np.testing.assert_allclose(m.positions[8], [1, 2, 0], atol=1e-5)
    assert s.bounds[1][0] < 50  # the mesh node's translation (100 m) is ignored


def test_gpu_instancing(tmp_path):
    p = make_instanced(tmp_path)
    s = _quiet(p)
    (m,) = s.meshes
    want = oracle_positions(p, 0)
    assert len(m.positions) == len(want) == 125 * 9
    assert s.triangle_count == 125 * 8
    np.testing.assert_allclose(m.positions, want, atol=TOL)


def test_fan_and_strip(tmp_path):
    p = make_fan(tmp_path)
    s = _quiet(p)
    disc, strip = s.meshes
    assert disc.triangle_count == 12 and strip.triangle_count == 3
    for m, pi in ((disc, 0), (strip, 1)):
        np.testing.assert_allclose(m.positions, oracle_positions(p, 0, pi), atol=TOL)
    areas = []
    for m in (disc, strip):  # every triangle faces +y (counter-clockwise from above)
        q = m.positions[m.indices]
        up = np.cross(q[:, 1] - q[:, 0], q[:, 2] - q[:, 0])[:, 1]
        assert (up > 0).all()
        areas.append(0.5 * up.sum())
    # the fan covers the unit 12-gon once (area 6·sin 30° = 3), the strip its 1.5 m² band
    assert areas == pytest.approx([6 * math.sin(math.pi / 6), 1.5], rel=1e-6)


def test_draco(tmp_path):
    p, pos, faces = make_draco(tmp_path)
    (m,) = _quiet(p).meshes
    tol = 1.2 / 2**14  # range (≈1 m) over 14 bits
    np.testing.assert_allclose(m.positions, pos + [0, 0.5, 0], atol=tol)
    np.testing.assert_array_equal(m.indices, faces)


def test_draco_reordered(tmp_path):
    """Without preserve_order Draco permutes vertices and faces: the same surface, compared
    as sets (every vertex near a source vertex, the same triangle count and area)."""
    p, pos, faces = make_draco(tmp_path, preserve_order=False)
    (m,) = _quiet(p).meshes
    src = pos + [0, 0.5, 0]
    d = np.linalg.norm(m.positions[:, None] - src[None], axis=2).min(axis=1)
    assert d.max() < 1.2 / 2**14
    assert m.triangle_count == len(faces)

    def area(v, f):
        return (
            0.5
            * np.linalg.norm(
                np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1
            ).sum()
        )

    assert area(m.positions, m.indices) == pytest.approx(area(src, faces), rel=1e-3)


def test_meshopt_filters_and_instancing(tmp_path):
    """Decoded against what was encoded: exponential filter (15-bit mantissas: ~3e-5
    relative), quaternion filter (12 bits: ~1e-3 rad, so ≤ 2e-3 m on this 1.1 m patch; 6e-4
    measured), indices mode."""
    p = make_meshopt_instanced(tmp_path)
    (m,) = _quiet(p).meshes
    g, blob = _read_glb(p)
    pos, faces = _grid(4)
    rng = np.random.default_rng(5)
    t = rng.uniform(-3, 3, (20, 3)).astype(np.float32)
    q = rng.normal(size=(20, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    want = np.concatenate([pos @ _rot(qi).T + ti for qi, ti in zip(q, t, strict=True)])
    np.testing.assert_allclose(m.positions, want, atol=2e-3)
    assert m.triangle_count == 20 * len(faces)


def _rot(q) -> np.ndarray:
    return oracle_local({"rotation": list(q)})[:3, :3]


def _canonical(tri: np.ndarray) -> np.ndarray:
    """Each triangle rotated to start at its smallest index (same winding)."""
    tri = np.asarray(tri, dtype=np.int64)
    k = tri.argmin(axis=1)
    return np.stack([tri[np.arange(len(tri)), (k + j) % 3] for j in range(3)], axis=1)


def test_meshopt(tmp_path):
    p, pos, faces, nrm = make_meshopt(tmp_path)
    (m,) = _quiet(p).meshes
    np.testing.assert_allclose(m.positions, pos, atol=TOL)  # float attributes: lossless
    # the index codec may rotate a triangle's corners (winding kept): compare canonical forms
    np.testing.assert_array_equal(_canonical(m.indices), _canonical(faces))
    np.testing.assert_allclose(m.normals, nrm, atol=0.02)


# --------------------------------------------------------------------------------------------
# Cameras, images, what is named
# --------------------------------------------------------------------------------------------


def make_cameras(d: Path) -> Path:
    pos, faces = _grid()
    b = Builder()
    b.node(
        mesh=b.mesh(
            [{"attributes": {"POSITION": b.acc(pos)}, "indices": b.acc(faces.ravel(), U32)}]
        )
    )
    b.g["cameras"] = [
        {
            "type": "orthographic",
            "name": "iso",
            "orthographic": {"xmag": 1, "ymag": 1, "znear": 0.1, "zfar": 10},
        },
        {"type": "perspective", "name": "eye", "perspective": {"yfov": 0.8, "znear": 0.05}},
    ]
    b.node(camera=0, translation=[0.5, 3, 0.5], rotation=[-math.sqrt(0.5), 0, 0, math.sqrt(0.5)])
    b.node(camera=1, translation=[0.5, 0.5, 3])
    return b.write(d / "cameras.glb")


def test_camera_index_is_the_gltf_index(tmp_path):
    p = make_cameras(tmp_path)
    with pytest.warns(SceneWarning, match=r"not applied.*orthographic camera 0 \('iso'"):
        s = load_scene(p)
    assert [c.name for c in s.cameras] == ["eye"] and s.camera_ids == [1]
    assert s.file_camera(1).name == "eye"
    with pytest.raises(LookupError, match="camera 0 .*orthographic"):
        s.file_camera(0)


def test_images_decoded_only_for_alpha_masks(tmp_path):
    """Undecodable bytes as the base colour image: an opaque material never opens it (so a
    file's load costs what its geometry costs); a MASK material must, and says it cannot."""
    pos, faces = _grid()
    for mode in ("OPAQUE", "MASK"):
        b = Builder()
        b.g["images"] = [
            {"bufferView": b.view(b"\x89PNG-but-not-really" * 1000), "mimeType": "image/png"}
        ]
        b.g["textures"] = [{"source": 0}]
        b.g["materials"] = [
            {"alphaMode": mode, "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}
        ]
        uv = pos[:, [0, 2]]
        prim = {
            "attributes": {"POSITION": b.acc(pos), "TEXCOORD_0": b.acc(uv)},
            "indices": b.acc(faces.ravel(), U32),
            "material": 0,
        }
        b.node(mesh=b.mesh([prim]))
        p = b.write(tmp_path / f"{mode}.glb")
        if mode == "OPAQUE":
            assert _quiet(p).triangle_count == len(faces)
        else:
            with pytest.raises(SceneError, match="cannot decode its alpha texture"):
                load_scene(p)


def test_features_not_applied_are_one_line(tmp_path):
    pos, faces = _grid()
    b = Builder()
    b.g["materials"] = [{"alphaMode": "BLEND"}, {"alphaMode": "BLEND"}]
    prims = [
        {
            "attributes": {"POSITION": b.acc(pos)},
            "indices": b.acc(faces.ravel(), U32),
            "material": i,
        }
        for i in (0, 1)
    ]
    b.node(mesh=b.mesh(prims))
    b.g["animations"] = [{"channels": [], "samplers": []}]
    b.g["extensionsUsed"] = ["KHR_materials_clearcoat", "KHR_lights_punctual"]
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        load_scene(b.write(tmp_path / "f.glb"))
    lines = [str(w.message) for w in rec if issubclass(w.category, SceneWarning)]
    assert len(lines) == 1, lines
    for part in (
        "KHR_materials_clearcoat",
        "KHR_lights_punctual",
        "1 animation (the rest pose",
        "BLEND alpha on 2 materials",
    ):
        assert part in lines[0], lines[0]


def test_per_primitive_message_once_with_a_count(tmp_path):
    pos, faces = _grid(3)
    bad = pos.copy()
    bad[0, 0] = np.nan
    b = Builder()
    acc = b.acc(bad, bounds=False)
    ind = b.acc(faces.ravel(), U32)
    b.node(mesh=b.mesh([{"attributes": {"POSITION": acc}, "indices": ind} for _ in range(167)]))
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        s = load_scene(b.write(tmp_path / "nan.glb"))
    lines = [str(w.message) for w in rec if issubclass(w.category, SceneWarning)]
    assert len(lines) == 1 and len(lines[0]) < 300, lines
    assert "dropped 167 triangles with non-finite positions in 167 primitives" in lines[0]
    assert s.triangle_count == 167 * (len(faces) - 1)


# --------------------------------------------------------------------------------------------
# Through the CLI: each file renders; broken files are one line
# --------------------------------------------------------------------------------------------


def _cli(argv, capsys):
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        code = cli.main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.err


MAKERS = {
    "quantized": make_quantized,
    "morph": make_morph,
    "skin": make_skin,
    "instanced": make_instanced,
    "fan": make_fan,
    "draco": lambda d: make_draco(d)[0],
    "meshopt": lambda d: make_meshopt(d)[0],
    "meshopt_instanced": make_meshopt_instanced,
    "cameras": make_cameras,
}


@pytest.mark.parametrize("name", list(MAKERS))
def test_renders_through_the_cli(name, tmp_path, capsys):
    p = MAKERS[name](tmp_path)
    out = tmp_path / "ao.npy"
    argv = ["render", p, "--size", "32x18", "--out", out]
    if name == "cameras":
        argv += ["--camera", "1"]
    code, err = _cli(argv, capsys)
    assert code == 0, err
    ao = np.load(out)
    assert ao.shape == (18, 32) and np.isfinite(ao).all() and ao.min() >= 0 and ao.max() <= 1


def test_orthographic_camera_is_refused_in_one_line(tmp_path, capsys):
    p = make_cameras(tmp_path)
    code, err = _cli(
        ["render", p, "--size", "32x18", "--camera", "0", "--out", tmp_path / "a.npy"], capsys
    )
    lines = [ln for ln in err.strip().splitlines() if "warning" not in ln]
    assert code == 2 and len(lines) == 1, err
    assert "--camera 0" in lines[0] and "orthographic" in lines[0] and "Traceback" not in err


def _broken(tmp_path: Path, damage: str) -> Path:
    pos, faces = _grid(3)
    b = Builder()
    b.node(
        mesh=b.mesh(
            [{"attributes": {"POSITION": b.acc(pos)}, "indices": b.acc(faces.ravel(), U32)}]
        )
    )
    b.node(root=False, name="child")
    if damage == "scene":
        b.g["scene"] = 3
    elif damage == "child":
        b.g["nodes"][0]["children"] = [7]
    elif damage == "camera":
        b.g["nodes"][1]["camera"] = 2
        b.g["nodes"][0]["children"] = [1]
    elif damage == "cycle":
        b.g["nodes"][0]["children"] = [1]
        b.g["nodes"][1]["children"] = [0]
    elif damage == "extras":
        b.g["extras"] = "DEEP"
        p = b.write(tmp_path / "broken.gltf")
        p.write_text(p.read_text().replace('"DEEP"', "[" * 100_000 + "]" * 100_000))
        return p
    return b.write(tmp_path / "broken.glb")


@pytest.mark.parametrize(
    "damage, match",
    [
        ("scene", r"the file's 'scene' is 3, but the file has 1 scenes"),
        ("child", r"node 0 'children' is 7, but the file has 2 nodes"),
        ("camera", r"node 1 'camera' is 2, but the file has 0 cameras"),
        ("cycle", r"node \d is (a child of node \d and of node \d|its own ancestor)"),
        ("extras", r"JSON nested deeper than this reader follows \(over 100\d{3} levels"),
    ],
)
def test_broken_file_is_one_line(damage, match, tmp_path, capsys):
    p = _broken(tmp_path, damage)
    code, err = _cli(["render", p, "--size", "32x18", "--out", tmp_path / "a.npy"], capsys)
    lines = err.strip().splitlines()
    assert code != 0 and len(lines) == 1 and "Traceback" not in err, err
    assert str(p) in lines[0]
    import re

    assert re.search(match, lines[0]), lines[0]


def test_mask_texcoord_n_and_ktx2(tmp_path):
    """A MASK read through TEXCOORD_1; a KTX2-only (KHR_texture_basisu) mask loads, tested on
    baseColorFactor alone, and says so."""
    import io

    from PIL import Image

    pos, faces = _grid(3)
    rgba = np.zeros((4, 4, 4), np.uint8)
    rgba[..., 3] = 200
    png = io.BytesIO()
    Image.fromarray(rgba, "RGBA").save(png, "PNG")
    ktx2 = b"\xabKTX 20\xbb\r\n\x1a\n" + bytes(64)
    for kind in ("png", "ktx2"):
        b = Builder()
        if kind == "png":
            b.g["images"] = [{"bufferView": b.view(png.getvalue()), "mimeType": "image/png"}]
            b.g["textures"] = [{"source": 0}]
        else:
            b.g["images"] = [{"bufferView": b.view(ktx2), "mimeType": "image/ktx2"}]
            b.g["textures"] = [{"extensions": {"KHR_texture_basisu": {"source": 0}}}]
            b.g["extensionsUsed"] = b.g["extensionsRequired"] = ["KHR_texture_basisu"]
        info = {"index": 0, "texCoord": 1}
        pbr = {"baseColorTexture": info, "baseColorFactor": [1, 1, 1, 0.8]}
        b.g["materials"] = [{"alphaMode": "MASK", "pbrMetallicRoughness": pbr}]
        uv1 = pos[:, [2, 0]] * 0.5
        attrs = {"POSITION": b.acc(pos), "TEXCOORD_0": b.acc(pos[:, :2]), "TEXCOORD_1": b.acc(uv1)}
        prim = {"attributes": attrs, "indices": b.acc(faces.ravel(), U32), "material": 0}
        b.node(mesh=b.mesh([prim]))
        p = b.write(tmp_path / f"{kind}.glb")
        if kind == "png":
            (m,) = _quiet(p).meshes
            np.testing.assert_allclose(m.uv, uv1, atol=1e-7)
            assert m.alpha.texture is not None and int(m.alpha.texture.max()) == 200
        else:
            with pytest.warns(SceneWarning, match="not applied.*KHR_texture_basisu alpha mask"):
                (m,) = load_scene(p).meshes
            assert m.uv is None and m.alpha.texture is None
            assert m.alpha.factor == pytest.approx(0.8)


def test_points_beside_triangles_are_one_line(tmp_path):
    pos, faces = _grid(3)
    b = Builder()
    acc = b.acc(pos)
    prims = [{"attributes": {"POSITION": acc}, "indices": b.acc(faces.ravel(), U32)}]
    prims += [
        {"attributes": {"POSITION": acc}, "mode": 0},
        {"attributes": {"POSITION": acc}, "mode": 0},
    ]
    b.node(mesh=b.mesh(prims))
    with pytest.warns(SceneWarning, match=r"2 POINTS primitives skipped \(not surfaces\)") as rec:
        s = load_scene(b.write(tmp_path / "points.glb"))
    assert len(rec) == 1 and s.triangle_count == len(faces)


def test_instancing_is_bounded(tmp_path, monkeypatch):
    import app.scene

    monkeypatch.setattr(app.scene, "_MAX_INSTANCED_TRIANGLES", 999)
    with pytest.raises(SceneError, match=r"node 0 .*125 × 8 = 1000 triangles, more than the 999"):
        load_scene(make_instanced(tmp_path))


def test_variants_of_one_model_render_alike(tmp_path, capsys):
    """The same surface as floats, quantized int16, Draco and meshopt: AO within the issue's
    mean |ΔA| ≤ 2e-3 of the float file's (quantization moves vertices by ≤ 1e-4 m)."""
    u, v = np.meshgrid(np.linspace(0, 1, 24), np.linspace(0, 1, 24))
    pos, faces = _grid(24)
    pos[:, 1] = 0.2 * np.sin(12 * u.ravel()) * np.sin(12 * v.ravel())
    b = Builder()
    b.node(
        mesh=b.mesh(
            [{"attributes": {"POSITION": b.acc(pos)}, "indices": b.acc(faces.ravel(), U32)}]
        )
    )
    files = {"float": b.write(tmp_path / "float.glb")}
    b = Builder()
    q = np.round(pos * 10000).astype(np.int16)
    b.node(
        mesh=b.mesh(
            [{"attributes": {"POSITION": b.acc(q, I16)}, "indices": b.acc(faces.ravel(), U32)}]
        ),
        scale=[1e-4] * 3,
    )
    b.g["extensionsUsed"] = b.g["extensionsRequired"] = ["KHR_mesh_quantization"]
    files["quantized"] = b.write(tmp_path / "quantized.glb")
    files["draco"] = make_draco(tmp_path, False, (pos, faces), "draco_v.glb", lift=0.0)[0]
    files["meshopt"] = make_meshopt(tmp_path, (pos, faces), "meshopt_v.glb")[0]
    ao = {}
    for k, p in files.items():
        out = tmp_path / f"{k}.npy"
        argv = [
            "render",
            p,
            "--size",
            "64x36",
            "--look-from",
            "0.5,0.9,1.6",
            "--look-at",
            "0.5,0,0.5",
        ]
        code, err = _cli([*argv, "--set", "r=0.15", "--out", out], capsys)
        assert code == 0, err
        ao[k] = np.load(out)
    assert ao["float"].min() < 0.7  # the bumps do occlude: a test of something
    for k in ("quantized", "draco", "meshopt"):
        assert np.abs(ao[k] - ao["float"]).mean() <= 2e-3, k


def test_sizes_only_the_json_states_are_bounded(tmp_path):
    """A sparse-only accessor or a meshopt view claiming terabytes: one line, no allocation."""
    p = make_morph(tmp_path)
    g, blob = _read_glb(p)
    b = Builder()
    b.g, b.blob = g, bytearray(blob)
    b.g["accessors"][0]["count"] = 10**12  # the sparse-only morph target
    with pytest.raises(SceneError, match=r"accessor 0: count 1000000000000 without a bufferView"):
        load_scene(b.write(tmp_path / "huge.glb"))
    p = make_meshopt(tmp_path)[0]
    g, blob = _read_glb(p)
    b = Builder()
    b.g, b.blob = g, bytearray(blob)
    b.g["bufferViews"][0]["extensions"]["EXT_meshopt_compression"]["count"] = 10**12
    with pytest.raises(SceneError, match=r"bufferView 0: EXT_meshopt_compression count × byteS"):
        load_scene(b.write(tmp_path / "huge.glb"))
