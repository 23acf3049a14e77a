"""The default scene, assets/gear_stage.glb, and its generator scripts/make_gear_stage.py."""

from __future__ import annotations

import importlib.util
import json
import math
import struct
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

ROOT = Path(__file__).resolve().parents[1]
GLB = ROOT / "assets" / "gear_stage.glb"
SCRIPT = ROOT / "scripts" / "make_gear_stage.py"


@pytest.fixture(scope="module")
def gen():
    spec = importlib.util.spec_from_file_location("make_gear_stage", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["make_gear_stage"] = mod
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def scene() -> trimesh.Scene:
    return trimesh.load(GLB, force="scene")


def _read_glb(path: Path) -> tuple[dict, bytes]:
    data = path.read_bytes()
    magic, version, total = struct.unpack("<4sII", data[:12])
    assert magic == b"glTF" and version == 2 and total == len(data)
    length, kind = struct.unpack("<I4s", data[12:20])
    assert kind == b"JSON"
    gltf = json.loads(data[20 : 20 + length])
    bin_length, bin_kind = struct.unpack("<I4s", data[20 + length : 28 + length])
    assert bin_kind == b"BIN\x00"
    return gltf, data[28 + length : 28 + length + bin_length]


def _gltf_json(path: Path) -> dict:
    return _read_glb(path)[0]


def test_triangle_count(scene):
    tris = sum(len(g.faces) for g in scene.geometry.values())
    assert 50_000 <= tris <= 150_000


def test_bounds_span_metres(scene):
    bounds = np.asarray(scene.bounds)
    assert np.isfinite(bounds).all()
    extents = bounds[1] - bounds[0]
    assert 4.0 <= extents.max() <= 20.0
    assert bounds[0, 1] < 0.0 + 1e-6 < bounds[1, 1]  # floor at y = 0, stuff above it (+Y up)


def test_gears_span_centimetres_to_metres(gen, scene):
    radii = gen.gear_radii()
    assert len(radii) >= 20
    assert 0.005 <= min(radii.values()) <= 0.02  # centimetre-scale gears
    assert max(radii.values()) >= 1.0  # metre-scale gears
    # The smallest gear is really that small in the file.
    name = min(radii, key=radii.get)
    (key,) = [k for k in scene.geometry if k.startswith(f"gear_{name}_")]
    assert float(scene.geometry[key].extents.max()) < 0.05


def test_gltf_has_one_perspective_camera():
    gltf = _gltf_json(GLB)
    assert gltf["asset"]["version"] == "2.0"
    assert gltf["asset"]["generator"] == "scripts/make_gear_stage.py"
    cams = gltf["cameras"]
    assert len(cams) == 1 and cams[0]["type"] == "perspective"
    p = cams[0]["perspective"]
    assert 0.6 <= p["yfov"] <= 1.0 and abs(p["aspectRatio"] - 1.777) < 1e-3
    assert 0.0 < p["znear"] < p["zfar"]
    cam_nodes = [n for n in gltf["nodes"] if "camera" in n]
    assert len(cam_nodes) == 1
    # The camera (looking down its local -Z) is above the stage and looks at its centre.
    m = np.asarray(cam_nodes[0]["matrix"], dtype=np.float64).reshape(4, 4).T
    eye, forward = m[:3, 3], -m[:3, 2]
    assert eye[1] > 1.0
    to_centre = np.array([0.0, 0.5, 0.0]) - eye
    cos = forward @ to_centre / np.linalg.norm(to_centre)
    assert cos > math.cos(p["yfov"] / 2.0)


def test_glb_accessors_and_size():
    assert GLB.stat().st_size < 6_000_000
    gltf = _gltf_json(GLB)
    for mesh in gltf["meshes"]:
        for prim in mesh["primitives"]:
            pos = gltf["accessors"][prim["attributes"]["POSITION"]]
            assert pos["componentType"] == 5126 and "min" in pos and "max" in pos
            assert gltf["accessors"][prim["attributes"]["NORMAL"]]["componentType"] == 5126
            assert gltf["accessors"][prim["indices"]]["componentType"] == 5125


def test_normals_agree_with_winding(gen):
    for name, part in gen.build():
        assert np.allclose(np.linalg.norm(part.nrm, axis=1), 1.0), name
        a, b, c = (part.pos[part.idx[:, k]] for k in range(3))
        face = np.cross(b - a, c - a)
        face /= np.linalg.norm(face, axis=1, keepdims=True)
        dots = np.einsum("ij,ij->i", face, part.nrm[part.idx].mean(axis=1))
        assert dots.min() > 0.3, name


def test_gear_bodies_are_closed(gen):
    """A gear body (teeth, caps, hole) is watertight with outward winding."""
    for g in gen.GEARS[:: max(1, len(gen.GEARS) // 8)]:
        plain = gen.Gear(g.name, g.radius, g.teeth, g.thickness, g.centre, g.rot, g.phase, g.hole)
        part = gen.gear_part(plain)
        mesh = trimesh.Trimesh(part.pos, part.idx, process=True)
        assert mesh.is_watertight, g.name
        assert mesh.volume > 0.0, g.name


def test_build_is_deterministic(gen):
    first, second = gen.build(), gen.build()
    assert [n for n, _ in first] == [n for n, _ in second]
    for (name, p), (_, q) in zip(first, second, strict=True):
        assert np.array_equal(p.pos, q.pos), name
        assert np.array_equal(p.nrm, q.nrm), name
        assert np.array_equal(p.idx, q.idx), name


class _LastBitNoise:
    """numpy or math with sin, cos and arctan2 off by one ulp, as on another CPU's libm."""

    def __init__(self, module, rng):
        self._module, self._rng = module, rng

    def __getattr__(self, name):
        f = getattr(self._module, name)
        if name not in ("sin", "cos", "arctan2", "atan2"):
            return f

        def noisy(*args):
            y = np.asarray(f(*args), dtype=np.float64)
            step = self._rng.choice([-np.inf, np.inf], size=y.shape)
            out = np.nextafter(y, step)
            return float(out) if np.ndim(out) == 0 else out

        return noisy


def test_topology_survives_last_bit_noise(gen, monkeypatch):
    """The triangles do not depend on the last bit of sin, cos or arctan2 (which differ
    between Intel and AMD): with one-ulp noise on every call the indices stay the same and
    the positions move by float round-off only."""
    clean = gen.build()
    rng = np.random.default_rng(7)
    monkeypatch.setattr(gen, "np", _LastBitNoise(np, rng))
    monkeypatch.setattr(gen, "math", _LastBitNoise(math, rng))
    noisy = gen.build()
    assert [n for n, _ in clean] == [n for n, _ in noisy]
    for (name, p), (_, q) in zip(clean, noisy, strict=True):
        assert np.array_equal(p.idx, q.idx), f"{name}: topology moved with last-bit noise"
        assert np.allclose(p.pos, q.pos, rtol=0.0, atol=1e-9), name


def test_committed_glb_is_up_to_date(gen, tmp_path):
    """The committed asset is what the generator writes (floats to float32 round-off, since
    numpy's sin/cos may differ in the last bit between CPUs)."""
    out = tmp_path / "gear_stage.glb"
    gen.write_glb(gen.build(), out)
    hint = "assets/gear_stage.glb is stale: re-run python scripts/make_gear_stage.py"
    new_json, new_bin = _read_glb(out)
    old_json, old_bin = _read_glb(GLB)
    strip = [{k: v for k, v in a.items() if k not in ("min", "max")} for a in new_json["accessors"]]
    assert strip == [
        {k: v for k, v in a.items() if k not in ("min", "max")} for a in old_json["accessors"]
    ], hint
    for key in ("asset", "nodes", "meshes", "cameras", "materials", "bufferViews", "buffers"):
        assert new_json[key] == old_json[key], hint
    for acc in new_json["accessors"]:
        view = new_json["bufferViews"][acc["bufferView"]]
        sl = slice(view["byteOffset"], view["byteOffset"] + view["byteLength"])
        if acc["componentType"] == 5126:
            a = np.frombuffer(new_bin[sl], np.float32)
            b = np.frombuffer(old_bin[sl], np.float32)
            assert np.allclose(a, b, rtol=0.0, atol=1e-5), hint
        else:
            assert new_bin[sl] == old_bin[sl], hint
