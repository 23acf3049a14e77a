"""app.scene: glTF → GL-free Scene (no GL needed)."""

from __future__ import annotations

import base64
import io
import json
import math
import re
import shutil
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import app
from app.camera import perspective
from app.scene import AlphaMask, Mesh, Scene, SceneError, SceneWarning, load_scene

SCENES = app.SAMPLE_SCENE_DIR


def _entries() -> list[Path]:
    if not SCENES.is_dir():
        return []
    return sorted(
        p
        for d in SCENES.iterdir()
        if d.is_dir()
        for p in d.iterdir()
        if p.suffix.lower() in (".gltf", ".glb")
    )


ENTRIES = _entries()


def _scenes_dir() -> Path:
    if not SCENES.is_dir():
        pytest.fail(
            f"sample scenes not found at {SCENES}: they ship with the repository",
            pytrace=False,
        )
    return SCENES


def _scene_path(name: str) -> Path:
    p = _scenes_dir() / name
    if not p.is_file():
        pytest.fail(f"sample scene {p} is missing", pytrace=False)
    return p


_cache: dict[Path, Scene] = {}


def _load(path: Path) -> Scene:
    if path not in _cache:
        _cache[path] = load_scene(path)
    return _cache[path]


def _readme_triangles() -> dict[str, tuple[int, int]]:
    """Scene folder → (unique, instanced) triangles, from the table in assets/scenes/README.md."""
    text = (_scenes_dir() / "README.md").read_text(encoding="utf-8")
    rows = [
        [c.strip() for c in line.strip().strip("|").split("|")]
        for line in text.splitlines()
        if line.startswith("|")
    ]
    header = rows[0]
    entry_col = header.index("Entry file")
    tri_col = next(i for i, h in enumerate(header) if h.startswith("Triangles"))
    out = {}
    for r in rows[2:]:
        entry = r[entry_col].strip("`")
        unique, instanced = (int(x.replace(",", "")) for x in r[tri_col].split("/"))
        out[entry.split("/")[0]] = (unique, instanced)
    return out


# --------------------------------------------------------------------------------------------
# Synthetic glTF files
# --------------------------------------------------------------------------------------------


def _data_uri(blob: bytes, mime: str = "application/octet-stream") -> str:
    return f"data:{mime};base64," + base64.b64encode(blob).decode()


def _png_uri(rgba: np.ndarray) -> str:
    buf = io.BytesIO()
    Image.fromarray(rgba, "RGBA").save(buf, format="PNG")
    return _data_uri(buf.getvalue(), "image/png")


def _gltf(
    positions,
    indices=None,
    normals=None,
    uv=None,
    mode=None,
    material=None,
    nodes=None,
    cameras=None,
    images=None,
) -> dict:
    """A one-mesh, one-primitive glTF with its buffer embedded as a data URI."""
    blob = bytearray()
    views, accessors = [], []

    def add(arr, ctype, typ, target):
        arr = np.ascontiguousarray(arr)
        while len(blob) % 4:
            blob.append(0)
        views.append(
            {"buffer": 0, "byteOffset": len(blob), "byteLength": arr.nbytes, "target": target}
        )
        blob.extend(arr.tobytes())
        acc = {"bufferView": len(views) - 1, "componentType": ctype, "count": len(arr), "type": typ}
        if typ == "VEC3" and arr.dtype == np.float32:
            finite = arr[np.isfinite(arr).all(axis=1)]
            if len(finite):
                acc["min"] = finite.min(axis=0).tolist()
                acc["max"] = finite.max(axis=0).tolist()
        accessors.append(acc)
        return len(accessors) - 1

    attrs = {"POSITION": add(np.asarray(positions, np.float32), 5126, "VEC3", 34962)}
    if normals is not None:
        attrs["NORMAL"] = add(np.asarray(normals, np.float32), 5126, "VEC3", 34962)
    if uv is not None:
        attrs["TEXCOORD_0"] = add(np.asarray(uv, np.float32), 5126, "VEC2", 34962)
    prim: dict = {"attributes": attrs}
    if indices is not None:
        prim["indices"] = add(np.asarray(indices, np.uint32).reshape(-1), 5125, "SCALAR", 34963)
    if mode is not None:
        prim["mode"] = mode
    g: dict = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": nodes if nodes is not None else [{"mesh": 0, "name": "node0"}],
        "meshes": [{"name": "m", "primitives": [prim]}],
        "buffers": [{"byteLength": len(blob), "uri": _data_uri(bytes(blob))}],
        "bufferViews": views,
        "accessors": accessors,
    }
    if material is not None:
        prim["material"] = 0
        g["materials"] = [material]
    if images is not None:
        g["images"] = [{"uri": u} for u in images]
        g["textures"] = [{"source": i} for i in range(len(images))]
    if cameras is not None:
        g["cameras"] = cameras
    if nodes is not None and not any(n.get("mesh") == 0 for n in nodes):
        g["scenes"] = [{"nodes": list(range(len(nodes)))}]
    return g


def _write(tmp_path: Path, g: dict, name: str = "t.gltf") -> Path:
    p = tmp_path / name
    p.write_text(json.dumps(g))
    return p


TRI = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]  # counter-clockwise seen from +z


def _quiet_load(path: Path) -> Scene:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a synthetic clean file must not warn
        return load_scene(path)


# --------------------------------------------------------------------------------------------
# Every sample scene
# --------------------------------------------------------------------------------------------


def test_sample_scenes_present():
    d = _scenes_dir()
    folders = [p for p in d.iterdir() if p.is_dir() and p.name != "LICENSES"]
    assert folders, f"no scene folders in {d}"
    for f in folders:
        entries = [p for p in f.iterdir() if p.suffix.lower() in (".gltf", ".glb")]
        assert len(entries) == 1, f"{f}: expected one .gltf/.glb entry file, found {entries}"
    assert set(_readme_triangles()) == {f.name for f in folders}


@pytest.mark.parametrize("entry", ENTRIES or [None], ids=lambda p: p.parent.name if p else "none")
def test_sample_scene_loads(entry, recwarn):
    _scenes_dir()
    s = _load(entry)
    assert isinstance(s, Scene) and s.meshes
    assert s.path == entry and s.name == entry.stem
    for m in s.meshes:
        assert isinstance(m, Mesh)
        n = len(m.positions)
        assert m.positions.dtype == np.float32 and m.positions.shape == (n, 3)
        assert m.normals.dtype == np.float32 and m.normals.shape == (n, 3)
        assert m.indices.dtype == np.uint32 and m.indices.ndim == 2 and m.indices.shape[1] == 3
        assert np.isfinite(m.positions).all(), m.name
        assert np.isfinite(m.normals).all(), m.name
        np.testing.assert_allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-4)
        assert len(m.indices) > 0 and int(m.indices.max()) < n, m.name
        if m.uv is not None:
            assert m.alpha is not None and m.alpha.texture is not None
            assert m.uv.dtype == np.float32 and m.uv.shape == (n, 2)
    assert s.bounds.shape == (2, 3) and s.bounds.dtype == np.float64
    assert np.isfinite(s.bounds).all() and (s.bounds[1] >= s.bounds[0]).all()
    all_pos = np.concatenate([m.positions[np.unique(m.indices)] for m in s.meshes])
    np.testing.assert_allclose(s.bounds[0], all_pos.min(axis=0), rtol=1e-6)
    np.testing.assert_allclose(s.bounds[1], all_pos.max(axis=0), rtol=1e-6)
    assert s.diagonal == pytest.approx(float(np.linalg.norm(s.bounds[1] - s.bounds[0])))
    _, instanced = _readme_triangles()[entry.parent.name]
    assert s.triangle_count == instanced
    # The one line a clean file may give: what the file uses that AO does not model.
    said = [str(w.message) for w in recwarn if issubclass(w.category, SceneWarning)]
    assert len(said) <= 1 and all(": not applied (AO does not model them): " in w for w in said)


@pytest.mark.parametrize("entry", ENTRIES or [None], ids=lambda p: p.parent.name if p else "none")
def test_sample_scene_load_is_fast_and_quiet(entry, capfd):
    _scenes_dir()
    load_scene(entry)  # warm (imports, OS file cache)
    t = time.perf_counter()
    load_scene(entry)
    dt = time.perf_counter() - t
    assert dt < 1.5, f"{entry.name} took {dt:.2f}s"
    out, err = capfd.readouterr()
    assert out == "" and err == "", (out, err)


def test_toycar_bounds():
    s = _load(_scene_path("ToyCar/ToyCar.gltf"))
    size = s.bounds[1] - s.bounds[0]
    np.testing.assert_allclose(size, [0.073, 0.029, 0.074], atol=1.5e-3)
    assert s.diagonal == pytest.approx(float(np.linalg.norm(size)))


def test_samplebuilding_nan_normals_are_repaired():
    import trimesh

    p = _scene_path("SampleBuilding/SampleBuilding.gltf")
    # The premise: the file really has NaN normals (validator: 336 NaN floats in one accessor),
    # and trimesh passes them through untouched in its cache.
    raw = trimesh.load(p, force="scene", process=False)
    nan_floats = sum(
        int((~np.isfinite(g._cache["vertex_normals"])).sum()) for g in raw.geometry.values()
    )
    assert nan_floats == 336
    s = _load(p)
    for m in s.meshes:
        assert np.isfinite(m.normals).all()
        np.testing.assert_allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-4)
    # Mesh instancing: 11,132 unique triangles become 23,388 in the scene.
    assert s.triangle_count == 23388


def test_sample_scene_normals_come_from_the_file():
    import trimesh

    p = _scene_path("ToyCar/ToyCar.gltf")
    raw = trimesh.load(p, force="scene", process=False)
    s = _load(p)
    by_name = {m.name: m for m in s.meshes}
    for node in raw.graph.nodes_geometry:
        matrix, gname = raw.graph[node]
        n = raw.geometry[gname]._cache["vertex_normals"] @ np.linalg.inv(matrix[:3, :3])
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        np.testing.assert_allclose(by_name[node].normals, n, atol=1e-5)


def test_content_hash_is_stable():
    p = _scene_path("GlassVaseFlowers/GlassVaseFlowers.gltf")
    a, b = load_scene(p).content_hash(), load_scene(p).content_hash()
    assert a == b and re.fullmatch(r"[0-9a-f]{40}", a)
    assert a != _load(_scene_path("ToyCar/ToyCar.gltf")).content_hash()


def test_default_camera():
    car = _load(_scene_path("ToyCar/ToyCar.gltf"))
    assert car.default_camera(1.0) == car.cameras[0]
    helmet = _load(_scene_path("SciFiHelmet/SciFiHelmet.gltf"))
    assert helmet.cameras == []
    cam = helmet.default_camera(16 / 9)
    assert cam.name == "fit"
    assert np.allclose(cam.target, (helmet.bounds[0] + helmet.bounds[1]) / 2)


# --------------------------------------------------------------------------------------------
# Alpha masks
# --------------------------------------------------------------------------------------------


def test_glassvaseflowers_alpha_mask():
    s = _load(_scene_path("GlassVaseFlowers/GlassVaseFlowers.gltf"))
    masked = [m for m in s.meshes if m.alpha is not None]
    opaque = [m for m in s.meshes if m.alpha is None]
    assert len(masked) == 2  # the Flowers mesh, instanced on two nodes
    assert len(opaque) == 2  # the BLEND vase and the transmission vase count as opaque
    for m in opaque:
        assert m.uv is None
    for m in masked:
        a = m.alpha
        assert isinstance(a, AlphaMask)
        assert a.cutoff == 0.5 and a.factor == 1.0
        assert m.double_sided
        t = a.texture
        assert t is not None and t.dtype == np.uint8 and t.shape == (1024, 1024)
        cut = a.cutoff * 255
        assert (t < cut).any() and (t >= cut).any()
        assert m.uv is not None and m.uv.dtype == np.float32 and m.uv.shape == (len(m.positions), 2)
        assert m.uv.min() >= -1e-3 and m.uv.max() <= 1 + 1e-3
        # Sampling at the triangle centroids (glTF convention: row = v·h) hits both cut-out and
        # solid texels; at the leaf cards' centres most samples are solid.
        c = m.uv[m.indices].mean(axis=1)
        h, w = t.shape
        texel = t[
            np.clip((c[:, 1] * h).astype(int), 0, h - 1),
            np.clip((c[:, 0] * w).astype(int), 0, w - 1),
        ]
        assert (texel >= cut).mean() > 0.5
    # The two instances share one texture array.
    assert masked[0].alpha.texture is masked[1].alpha.texture


def test_uv_convention_matches_texture_rows(tmp_path):
    # Image: top half opaque, bottom half transparent (row 0 = top as stored in the PNG).
    rgba = np.zeros((8, 4, 4), np.uint8)
    rgba[..., :3] = 200
    rgba[:4, :, 3] = 255
    uv = [[0.1, 0.1], [0.9, 0.1], [0.1, 0.3]]  # glTF: small v = top of the image
    mat = {
        "alphaMode": "MASK",
        "alphaCutoff": 0.25,
        "doubleSided": True,
        "pbrMetallicRoughness": {
            "baseColorTexture": {"index": 0},
            "baseColorFactor": [1, 1, 1, 0.75],
        },
    }
    g = _gltf(TRI, [0, 1, 2], uv=uv, material=mat, images=[_png_uri(rgba)])
    s = _quiet_load(_write(tmp_path, g))
    (m,) = s.meshes
    assert m.alpha.cutoff == 0.25 and m.alpha.factor == 0.75 and m.double_sided
    np.testing.assert_array_equal(m.alpha.texture, rgba[..., 3])
    np.testing.assert_allclose(m.uv, uv, atol=1e-6)  # as in the file, not flipped
    h = m.alpha.texture.shape[0]
    rows = (m.uv[:, 1] * h).astype(int)
    assert (m.alpha.texture[rows, 0] == 255).all()


def test_mask_without_texture_and_opaque_modes(tmp_path):
    mat = {"alphaMode": "MASK", "pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 0.2]}}
    s = _quiet_load(_write(tmp_path, _gltf(TRI, [0, 1, 2], material=mat)))
    assert s.meshes[0].alpha == AlphaMask(texture=None, factor=pytest.approx(0.2), cutoff=0.5)
    assert s.meshes[0].uv is None
    for mode in ("BLEND", "OPAQUE"):
        mat = {"alphaMode": mode, "pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 0.2]}}
        p = _write(tmp_path, _gltf(TRI, [0, 1, 2], material=mat))
        if mode == "BLEND":  # named, once: drawn opaque
            with pytest.warns(SceneWarning, match=r"not applied.*BLEND alpha on 1 material"):
                s = load_scene(p)
        else:
            s = _quiet_load(p)
        assert s.meshes[0].alpha is None and s.meshes[0].uv is None


def test_texture_transform_is_baked_into_uv(tmp_path):
    rgba = np.full((4, 4, 4), 255, np.uint8)
    rgba[0, 0, 3] = 0
    mat = {
        "alphaMode": "MASK",
        "pbrMetallicRoughness": {
            "baseColorTexture": {
                "index": 0,
                "extensions": {"KHR_texture_transform": {"offset": [0.5, 0.25], "scale": [2, 2]}},
            }
        },
    }
    g = _gltf(
        TRI, [0, 1, 2], uv=[[0, 0], [0.25, 0], [0, 0.25]], material=mat, images=[_png_uri(rgba)]
    )
    (m,) = _quiet_load(_write(tmp_path, g)).meshes
    np.testing.assert_allclose(m.uv, [[0.5, 0.25], [1.0, 0.25], [0.5, 0.75]], atol=1e-6)


# --------------------------------------------------------------------------------------------
# Normals and transforms
# --------------------------------------------------------------------------------------------


def test_file_normals_are_kept(tmp_path):
    # Deliberately not the face normal: the loader must use the file's, not recompute.
    normals = [[1, 0, 0], [0, 1, 0], [0, 0.6, 0.8]]
    s = _quiet_load(_write(tmp_path, _gltf(TRI, [0, 1, 2], normals=normals)))
    np.testing.assert_allclose(s.meshes[0].normals, normals, atol=1e-6)


def test_missing_normals_are_computed(tmp_path):
    quad = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]
    s = _quiet_load(_write(tmp_path, _gltf(quad, [0, 1, 2, 0, 2, 3])))
    np.testing.assert_allclose(s.meshes[0].normals, [[0, 0, 1]] * 4, atol=1e-6)


def test_invalid_normals_are_recomputed_individually(tmp_path):
    pos = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5], [5, 5, 5], [5, 5, 5]]
    nan = float("nan")
    normals = [[1, 0, 0], [nan, nan, nan], [0, 0, 0], [0, 1, 0], [nan, 0, 0], [0, 0, 0]]
    # Second triangle is zero-area: its invalid normals have no face normal to fall back on.
    s = _quiet_load(_write(tmp_path, _gltf(pos, [0, 1, 2, 3, 4, 5], normals=normals)))
    n = s.meshes[0].normals
    assert np.isfinite(n).all()
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-6)
    np.testing.assert_allclose(n[0], [1, 0, 0], atol=1e-6)  # valid: kept
    np.testing.assert_allclose(n[1], [0, 0, 1], atol=1e-6)  # NaN: face normal
    np.testing.assert_allclose(n[2], [0, 0, 1], atol=1e-6)  # zero: face normal
    np.testing.assert_allclose(n[3], [0, 1, 0], atol=1e-6)  # valid, on a zero-area triangle
    assert len(s.meshes[0].indices) == 2  # zero-area triangles stay


def test_zero_area_without_normals_gets_fallback(tmp_path):
    s = _quiet_load(_write(tmp_path, _gltf([[1, 1, 1]] * 3, [0, 1, 2])))
    np.testing.assert_allclose(s.meshes[0].normals, [[0, 1, 0]] * 3)


def test_node_transforms_and_instancing(tmp_path):
    q = [0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4)]  # 90° about +z
    nodes = [
        {"name": "parent", "translation": [10, 0, 0], "children": [1, 2]},
        {"name": "a", "mesh": 0, "rotation": q, "scale": [2, 1, 1]},
        {"name": "b", "mesh": 0, "matrix": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 5, 1]},
    ]
    normals = [[1, 1, 0]] * 3
    g = _gltf(TRI, [0, 1, 2], normals=np.array(normals) / math.sqrt(2), nodes=nodes)
    g["scenes"] = [{"nodes": [0]}]
    s = _quiet_load(_write(tmp_path, g))
    assert [m.name for m in s.meshes] == ["a", "b"]
    a, b = s.meshes
    # a: scale x by 2, then rotate 90° about z, then translate (10, 0, 0).
    np.testing.assert_allclose(a.positions, [[10, 0, 0], [10, 2, 0], [9, 0, 0]], atol=1e-6)
    # Normals use the inverse-transpose: (1,1,0) → scale⁻¹ (0.5,1,0) → rotate (−1,0.5,0).
    np.testing.assert_allclose(a.normals, [np.array([-1, 0.5, 0]) / math.sqrt(1.25)] * 3, atol=1e-6)
    np.testing.assert_allclose(b.positions, np.array(TRI) + [10, 0, 5], atol=1e-6)
    np.testing.assert_allclose(s.bounds, [[9, 0, 0], [11, 2, 5]], atol=1e-6)


def test_mirrored_node_flips_winding(tmp_path):
    nodes = [{"name": "mirror", "mesh": 0, "scale": [-1, 1, 1]}]
    s = _quiet_load(_write(tmp_path, _gltf(TRI, [0, 1, 2], nodes=nodes)))
    m = s.meshes[0]
    p = m.positions[m.indices[0]].astype(float)
    face_n = np.cross(p[1] - p[0], p[2] - p[0])
    # Mirroring in x keeps the front face towards +z; counter-clockwise winding is preserved.
    assert face_n[2] > 0
    np.testing.assert_allclose(m.normals, [[0, 0, 1]] * 3, atol=1e-6)
    s2 = _quiet_load(
        _write(tmp_path, _gltf(TRI, [0, 1, 2], normals=[[1, 0, 0]] * 3, nodes=nodes), "n.gltf")
    )
    np.testing.assert_allclose(s2.meshes[0].normals, [[-1, 0, 0]] * 3, atol=1e-6)


def test_nan_positions_drop_triangles_with_warning(tmp_path):
    nan = float("nan")
    pos = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [nan, 0, 0], [0, 0, 1]]
    p = _write(tmp_path, _gltf(pos, [0, 1, 2, 0, 3, 4, 1, 2, 4]))
    with pytest.warns(SceneWarning, match=r"t\.gltf.*mesh 'm'.*dropped 1 triangles") as rec:
        s = load_scene(p)
    assert all(w.filename == __file__ for w in rec)
    m = s.meshes[0]
    assert len(m.indices) == 2 and len(m.positions) == 4
    assert np.isfinite(m.positions).all()
    assert int(m.indices.max()) < len(m.positions)


def test_strips_and_non_indexed(tmp_path):
    quad = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]]
    s = _quiet_load(_write(tmp_path, _gltf(quad, mode=5)))  # TRIANGLE_STRIP, no indices
    assert s.triangle_count == 2
    s = _quiet_load(_write(tmp_path, _gltf(TRI)))  # TRIANGLES, no indices
    assert s.triangle_count == 1


# --------------------------------------------------------------------------------------------
# Cameras
# --------------------------------------------------------------------------------------------


def test_toycar_cameras():
    s = _load(_scene_path("ToyCar/ToyCar.gltf"))
    assert len(s.cameras) == 8
    assert [c.name for c in s.cameras] == [f"Camera00{i}" for i in range(1, 9)]
    centre = (s.bounds[0] + s.bounds[1]) / 2
    pts = np.concatenate([m.positions for m in s.meshes])[::37].astype(np.float64)
    pts_h = np.c_[pts, np.ones(len(pts))]
    for cam in s.cameras:
        assert np.isfinite(cam.position).all() and np.isfinite(cam.target).all()
        assert 10.0 < cam.fov_y < 90.0
        assert cam.near == pytest.approx(0.001) and cam.far == pytest.approx(2.0)
        assert np.linalg.norm(cam.up) == pytest.approx(1.0)
        # Within half a metre of a 7 cm car, and looking at it.
        assert np.linalg.norm(np.asarray(cam.position) - centre) < 0.5
        clip = perspective(cam.fov_y, 16 / 9, cam.near, cam.far) @ cam.view_matrix()
        c = clip @ np.append(centre, 1.0)
        assert c[3] > 0, cam.name  # in front of the camera
        ndc = c[:3] / c[3]
        assert (np.abs(ndc[:2]) < 1.0).all(), (cam.name, ndc)
        h = pts_h @ clip.T
        inside = (h[:, 3] > 0) & (np.abs(h[:, :3] / h[:, 3:]) <= 1).all(axis=1)
        assert inside.mean() > 0.25, (cam.name, inside.mean())


def test_camera_hierarchy_and_types(tmp_path):
    q = [0.0, math.sin(math.pi / 4), 0.0, math.cos(math.pi / 4)]  # 90° about +y: −z → −x
    nodes = [
        {"name": "geo", "mesh": 0},
        {"name": "rig", "translation": [0, 0, 10], "children": [2, 3]},
        {"name": "cam", "camera": 0, "translation": [5, 0, 0], "rotation": q},
        {"name": "ortho", "camera": 1},
        {"name": "nofar", "camera": 2, "translation": [0, 0, 5]},
    ]
    cameras = [
        {
            "type": "perspective",
            "name": "P",
            "perspective": {"yfov": 0.5, "znear": 0.1, "zfar": 100},
        },
        {"type": "orthographic", "orthographic": {"xmag": 1, "ymag": 1, "znear": 0.1, "zfar": 10}},
        {"type": "perspective", "perspective": {"yfov": 1.0, "znear": 0.01}},
    ]
    g = _gltf(TRI, [0, 1, 2], nodes=nodes, cameras=cameras)
    g["scenes"] = [{"nodes": [0, 1, 4]}]
    with pytest.warns(SceneWarning, match="orthographic") as rec:
        s = load_scene(_write(tmp_path, g))
    assert all(w.filename == __file__ for w in rec)
    assert len(s.cameras) == 2
    p, nofar = s.cameras
    assert p.name == "P"
    np.testing.assert_allclose(p.position, [5, 0, 10], atol=1e-9)
    d = np.asarray(p.target) - np.asarray(p.position)
    np.testing.assert_allclose(d / np.linalg.norm(d), [-1, 0, 0], atol=1e-9)
    np.testing.assert_allclose(p.up, [0, 1, 0], atol=1e-9)
    assert p.fov_y == pytest.approx(math.degrees(0.5)) and (p.near, p.far) == (0.1, 100)
    assert nofar.name == "nofar" and math.isinf(nofar.far) and nofar.near == 0.01
    d = np.asarray(nofar.target) - np.asarray(nofar.position)
    np.testing.assert_allclose(d / np.linalg.norm(d), [0, 0, -1], atol=1e-9)
    assert s.default_camera() == p


def test_mesh_on_camera_node_and_its_children_are_kept(tmp_path):
    # trimesh's own graph drops the first camera node (and a mesh on it) and disconnects its
    # children; the loader walks the node tree itself.
    cams = [{"type": "perspective", "perspective": {"yfov": 0.5, "znear": 0.1}}]
    nodes = [
        {"name": "cm", "camera": 0, "mesh": 0, "children": [1]},
        {"name": "child", "mesh": 0, "translation": [0, 0, 1]},
    ]
    g = _gltf(TRI, [0, 1, 2], nodes=nodes, cameras=cams)
    s = _quiet_load(_write(tmp_path, g))
    assert [m.name for m in s.meshes] == ["cm", "child"]
    np.testing.assert_allclose(s.meshes[1].positions[:, 2], 1.0)
    assert len(s.cameras) == 1


# --------------------------------------------------------------------------------------------
# Errors
# --------------------------------------------------------------------------------------------


def _raises(path: Path, match: str) -> SceneError:
    with pytest.raises(SceneError) as ei:
        load_scene(path)
    msg = str(ei.value)
    assert msg.startswith(f"{path}: "), msg
    assert re.search(match, msg), msg
    return ei.value


def test_error_missing_file(tmp_path):
    _raises(tmp_path / "nope.gltf", "file not found")


def test_error_wrong_suffix(tmp_path):
    p = tmp_path / "model.obj"
    p.write_text("v 0 0 0\n")
    _raises(p, r"unsupported file type '\.obj'.*\.gltf or \.glb")


def test_error_text_renamed_glb(tmp_path):
    p = tmp_path / "fake.glb"
    p.write_text("hello, I am not a glTF")
    _raises(p, "not a binary glTF.*magic")
    p.write_text(json.dumps(_gltf(TRI)))
    _raises(p, "not a binary glTF.*rename it to .gltf")


def test_error_not_json(tmp_path):
    p = tmp_path / "garbage.gltf"
    p.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\xff\xfe")
    _raises(p, "not a glTF")


def test_error_malformed_json(tmp_path):
    text = json.dumps(_gltf(TRI))
    p = tmp_path / "cut.gltf"
    p.write_text(text[: len(text) // 2])
    _raises(p, r"malformed JSON \(line 1, column \d+")
    p.write_text(json.dumps({"hello": "world"}))
    _raises(p, "not a glTF")


def test_error_gltf1(tmp_path):
    g = _gltf(TRI)
    g["asset"]["version"] = "1.0"
    _raises(_write(tmp_path, g), "version 1.0 is not supported")


def test_error_missing_bin(tmp_path):
    src = _scene_path("GlassVaseFlowers/GlassVaseFlowers.gltf")
    shutil.copy(src, tmp_path / src.name)
    e = _raises(tmp_path / src.name, "missing buffer file 'GlassVaseFlowers.bin'")
    assert "copy it next to the .gltf" in str(e)


def test_error_missing_mask_image(tmp_path):
    src = _scene_path("GlassVaseFlowers/GlassVaseFlowers.gltf")
    for f in (src, src.with_suffix(".bin")):
        shutil.copy(f, tmp_path / f.name)
    _raises(tmp_path / src.name, "missing image file 'shrub_sorrel_01_color_1k.png'.*MASK")


def test_missing_unused_image_only_warns(tmp_path):
    src = _scene_path("GlassVaseFlowers/GlassVaseFlowers.gltf")
    for f in (src, src.with_suffix(".bin"), src.parent / "shrub_sorrel_01_color_1k.png"):
        shutil.copy(f, tmp_path / f.name)
    with pytest.warns(SceneWarning, match="missing image.*'shrub_sorrel_01_normal_1k.jpg'"):
        s = load_scene(tmp_path / src.name)
    assert s.triangle_count == 14036
    assert sum(m.alpha is not None for m in s.meshes) == 2


def test_error_points_only(tmp_path):
    g = _gltf([[0, 0, 0], [1, 0, 0], [0, 1, 0]], mode=0)
    _raises(_write(tmp_path, g), "no triangles")


def test_error_lines_only(tmp_path):
    g = _gltf([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], mode=1)
    _raises(_write(tmp_path, g), "no triangles")


def test_error_no_meshes(tmp_path):
    g = {"asset": {"version": "2.0"}, "scenes": [{"nodes": [0]}], "nodes": [{"name": "empty"}]}
    _raises(_write(tmp_path, g), "no triangles")


def test_error_dangling_accessor_names_the_field(tmp_path):
    g = _gltf(TRI, [0, 1, 2])
    g["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = 99  # no such accessor
    _raises(_write(tmp_path, g), r"mesh 0 primitive 0 'POSITION' is 99, but the file has 2 acc")


def test_error_missing_decoder(tmp_path, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "DracoPy", None)  # as if it were not installed
    g = _gltf(TRI, [0, 1, 2])
    prim = g["meshes"][0]["primitives"][0]
    g["accessors"].append({"componentType": 5126, "count": 3, "type": "VEC3"})
    prim["attributes"]["POSITION"] = len(g["accessors"]) - 1
    prim["extensions"] = {
        "KHR_draco_mesh_compression": {"bufferView": 0, "attributes": {"POSITION": 0}}
    }
    g["extensionsUsed"] = ["KHR_draco_mesh_compression"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _raises(_write(tmp_path, g), "needs the module 'DracoPy'.*pip install DracoPy")


def test_error_corrupt_draco(tmp_path):
    g = _gltf(TRI, [0, 1, 2])
    prim = g["meshes"][0]["primitives"][0]
    prim["extensions"] = {
        "KHR_draco_mesh_compression": {"bufferView": 0, "attributes": {"POSITION": 0}}
    }
    g["extensionsUsed"] = ["KHR_draco_mesh_compression"]
    _raises(_write(tmp_path, g), "KHR_draco_mesh_compression data does not decode")


def test_error_unknown_required_extension(tmp_path):
    g = _gltf(TRI, [0, 1, 2])
    g["extensionsUsed"] = g["extensionsRequired"] = ["EXT_made_up_geometry"]
    _raises(_write(tmp_path, g), "requires extension EXT_made_up_geometry, which this loader")


def test_error_malformed_structure(tmp_path):
    cams = [{"type": "perspective", "perspective": "not an object"}]
    nodes = [{"name": "geo", "mesh": 0}, {"name": "cam", "camera": 0}]
    g = _gltf(TRI, [0, 1, 2], nodes=nodes, cameras=cams)
    g["scenes"] = [{"nodes": [0, 1]}]
    e = _raises(_write(tmp_path, g), r"camera 0 \('cam'\): type 'perspective' without")
    assert "Traceback" not in str(e)


def test_no_scenes_uses_root_nodes(tmp_path):
    nodes = [
        {"name": "child", "mesh": 0, "translation": [0, 0, 1]},
        {"name": "parent", "translation": [0, 2, 0], "children": [0]},
    ]
    g = _gltf(TRI, [0, 1, 2], nodes=nodes)
    del g["scenes"], g["scene"]
    s = load_scene(_write(tmp_path, g))
    (m,) = s.meshes
    np.testing.assert_allclose(m.positions, np.array(TRI) + [0, 2, 1], atol=1e-6)


def test_triangle_fan(tmp_path):
    quad = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]
    s = _quiet_load(_write(tmp_path, _gltf(quad, [0, 1, 2, 3], mode=6)))
    # glTF 2.0 §3.7.2.1: triangle i = (v[i+1], v[i+2], v[0]), counter-clockwise kept
    np.testing.assert_array_equal(s.meshes[0].indices, [[1, 2, 0], [2, 3, 0]])
