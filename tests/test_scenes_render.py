"""Every sample scene renders with finite AO in [0, 1]; alpha-tested cards occlude only where
opaque; golden images of the default scene."""

from __future__ import annotations

import dataclasses
import os

import numpy as np
import pytest
from PIL import Image

from app import DEFAULT_SCENE, ROOT
from app.params import Params, scene_defaults
from app.scene import load_scene

from conftest import sample_scene, sample_scene_files

GOLDEN = ROOT / "tests" / "golden"
UPDATE = os.environ.get("AOSTUDIO_UPDATE_GOLDEN") == "1"


@pytest.mark.parametrize("path", sample_scene_files(), ids=lambda p: p.parent.name)
def test_sample_scene_renders_finite_ao_in_unit_range(make_pipeline, path):
    scene = load_scene(path)
    params = Params(scene_defaults(scene.diagonal))
    pipe = make_pipeline(scene, (128, 72), params)
    pipe.render(scene.default_camera(128 / 72))
    pos, nrm = pipe.read_gbuffer()
    assert np.isfinite(pos).all() and np.isfinite(nrm).all()
    geo = pos[..., 3] != 0
    assert geo.mean() > 0.02, "the default camera should see the scene"
    assert np.allclose(np.linalg.norm(nrm[geo][:, :3], axis=1), 1.0, atol=1e-4)
    for which in ("raw", "filtered"):
        a = pipe.read_ao(which, crop=False)
        assert np.isfinite(a).all(), which
        assert a.min() >= 0.0 and a.max() <= 1.0, which
    assert (
        pipe.read_ao("raw")[geo[pipe.guard : -pipe.guard, pipe.guard : -pipe.guard]] < 0.95
    ).any()


def test_alpha_masked_cards_occlude_only_where_opaque(make_pipeline):
    scene = load_scene(sample_scene("GlassVaseFlowers"))
    masked = [m for m in scene.meshes if m.alpha is not None]
    assert masked, "GlassVaseFlowers has MASK materials"
    opaque = dataclasses.replace(
        scene, meshes=[dataclasses.replace(m, alpha=None) for m in scene.meshes]
    )
    cam = scene.default_camera(1.0)
    cover = {}
    for label, sc in (("masked", scene), ("opaque", opaque)):
        pipe = make_pipeline(sc, (200, 200), Params(scene_defaults(sc.diagonal)))
        pipe.render(cam)
        pos, _ = pipe.read_gbuffer(crop=True)
        cover[label] = pos[..., 3] != 0
        assert np.isfinite(pipe.read_ao("filtered")).all()
    # The cut-outs let the background through: fewer covered pixels, and none gained.
    assert not np.any(cover["masked"] & ~cover["opaque"])
    lost = (cover["opaque"] & ~cover["masked"]).sum() / cover["opaque"].sum()
    # The flower cards are cut close to their petals: about 1 % of the covered pixels go.
    assert lost > 0.005, f"only {lost:.2%} of the card pixels were cut out"


def test_alpha_mask_follows_the_texture_texel_for_texel(make_pipeline):
    """A quad facing the camera with a 4×4 checkerboard alpha: uv (0, 0) is the image's top
    left (glTF), so the top-left quarter-square must be opaque and its right neighbour cut."""
    from app.camera import Camera
    from app.scene import AlphaMask, Mesh
    from app.synthetic import make_scene

    checker = (np.indices((4, 4)).sum(0) % 2 == 0).astype(np.uint8) * 255  # [0,0] opaque
    pos = np.array([(-1, 1, 0), (-1, -1, 0), (1, -1, 0), (1, 1, 0)], np.float32)
    uv = np.array([(0, 0), (0, 1), (1, 1), (1, 0)], np.float32)
    mesh = Mesh(
        "card",
        pos,
        np.tile([0, 0, 1], (4, 1)).astype(np.float32),
        np.array([(0, 1, 2), (0, 2, 3)], np.uint32),
        uv,
        AlphaMask(np.kron(checker, np.ones((16, 16), np.uint8)), 1.0, 0.5),
        True,
    )
    scene = make_scene([mesh], "checker-card")
    cam = Camera((0, 0, 2.0), (0, 0, 0), fov_y=53.13, near=0.1, far=10)  # quad fills view
    pipe = make_pipeline(scene, (64, 64), Params({"guard_band": 0}))
    pipe.render(cam)
    pos_vs, _ = pipe.read_gbuffer(crop=True)
    cover = pos_vs[..., 3] != 0
    cells = cover.reshape(4, 16, 4, 16)[:, 2:-2, :, 2:-2].mean(axis=(1, 3))
    np.testing.assert_array_equal(cells, checker / 255.0)


def _golden_pipeline(make_pipeline):
    scene = load_scene(DEFAULT_SCENE)
    pipe = make_pipeline(scene, (320, 180), Params(scene_defaults(scene.diagonal)))
    pipe.render(scene.default_camera(320 / 180))
    return pipe


def _compare(name: str, got: np.ndarray) -> None:
    """AO in [0, 1] vs a 16-bit PNG golden: mean |Δ| < 2e-3, < 0.5 % of pixels off by > 0.05,
    correlation > 0.999. AOSTUDIO_UPDATE_GOLDEN=1 rewrites the golden instead."""
    path = GOLDEN / f"{name}.png"
    q = np.round(np.clip(got, 0, 1) * 65535).astype(np.uint16)
    if UPDATE or not path.exists():
        if not UPDATE and os.environ.get("CI"):
            pytest.fail(f"{path} is missing; create it with AOSTUDIO_UPDATE_GOLDEN=1")
        path.parent.mkdir(parents=True, exist_ok=True)
        Image.fromarray(q).save(path)
        if not UPDATE:
            pytest.fail(f"{path} did not exist and was written; look at it and rerun")
        return
    want = np.asarray(Image.open(path)).astype(np.float64) / 65535.0
    assert want.shape == got.shape
    diff = np.abs(got - want)
    corr = np.corrcoef(got.ravel(), want.ravel())[0, 1]
    assert diff.mean() < 2e-3, f"{name}: mean |Δ| = {diff.mean():.2e}"
    assert (diff > 0.05).mean() < 0.005, f"{name}: {(diff > 0.05).mean():.2%} outliers"
    assert corr > 0.999, f"{name}: correlation {corr:.5f}"


def test_golden_default_scene(make_pipeline):
    pipe = _golden_pipeline(make_pipeline)
    _compare("gear_stage_raw", pipe.read_ao("raw"))
    _compare("gear_stage_filtered", pipe.read_ao("filtered"))
    spp = pipe.read_spp()
    assert set(np.unique(spp)) <= {0.0, 4.0, 8.0, 12.0}
