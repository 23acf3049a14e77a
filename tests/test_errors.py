"""The error decomposition (app/analysis/errors.py), the depth-buffer truth it rests on
(app/analysis/screen_truth.py) and the ``errors`` command."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from PIL import Image

from app import cli
from app.algorithms import ALGOS
from app.analysis import errors, reference, screen_truth
from app.camera import Camera
from app.params import Params
from app.synthetic import flat_plane, wall_on_floor

SIZE = (96, 54)


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    """Every test gets its own empty cache folder."""
    monkeypatch.setenv("AOSTUDIO_CACHE", str(tmp_path / "cache"))


def quiet(*args, **kw):
    pass


def rendered(make_pipeline, scene, cam, r, size=SIZE, algos=("alchemy",), **params):
    pipe = make_pipeline(scene, size, Params({"normals": "face", "r": r, **params}))
    pipe.render(cam, algos=algos)
    return pipe


def wall_ao(x, r):
    """Binary cosine-weighted AO of a floor point at distance x from an infinite wall
    (docs/algorithms.md §5b)."""
    c = np.minimum(1.0, np.asarray(x) / r)
    return 1.0 - (np.arccos(c) - c * np.sqrt(1.0 - c * c)) / math.pi


def plane_camera():
    return Camera((0.0, 2.0, 0.0), (0.0, 1.0, -5.0), fov_y=50.0, near=0.05, far=500.0)


# --- the depth-buffer truth -------------------------------------------------------------------


@pytest.mark.parametrize("falloff", ["alchemy", "hbao"])
def test_depth_truth_is_exactly_one_on_a_plane(make_pipeline, falloff):
    scene, _ = flat_plane()
    pipe = rendered(make_pipeline, scene, plane_camera(), r=1.0)
    res = screen_truth.reference_for(pipe, falloff=falloff, rays=16, cache=False)
    world = reference.reference_for(pipe, falloff=falloff, rays=16, cache=False)
    assert isinstance(res, reference.ReferenceResult) and res.thickness == 1.0
    np.testing.assert_array_equal(res.mask, world.mask)
    assert res.mask.any() and not res.mask.all(), "the view should show the plane and the sky"
    for name, (A, se) in res.maps.items():
        assert (A == 1.0).all(), f"{name}: min A = {A.min()}"
        assert (se == 0.0).all()


def test_depth_truth_matches_the_closed_form_at_a_wall(make_pipeline):
    """Floor points at distance x < r from a wall whose rays stay on screen (2 r′ from the
    frame's edges): binary AO within 3 standard errors + ε/r (the origin offset) + 0.005 (the
    1-px march) per pixel, and within 0.01 on average."""
    r = 1.0
    scene, cam = wall_on_floor()
    pipe = rendered(make_pipeline, scene, cam, r, size=(128, 72))
    res = screen_truth.reference_for(pipe, falloff="ao", rays=256, cache=False)
    pos, _ = pipe.read_gbuffer(crop=True)
    inv = np.linalg.inv(pipe.frame.view)
    P = pos[..., :3].astype(np.float64) @ inv[:3, :3].T + inv[:3, 3]
    h, w = res.mask.shape
    r_px = pipe.frame.proj_scale * r / np.where(res.mask, -pos[..., 2], 1.0)
    yy, xx = np.mgrid[0:h, 0:w]
    inner = (xx > 2 * r_px) & (xx < w - 1 - 2 * r_px) & (yy > 2 * r_px) & (yy < h - 1 - 2 * r_px)
    floor = res.mask & inner & (np.abs(P[..., 1]) < 1e-4) & (P[..., 0] > 0.01)
    x = P[..., 0][floor]
    for lo, hi in ((0.01, 0.2), (0.2, 0.5), (0.5, 0.9), (1.1, 3.0)):
        assert ((x > lo) & (x < hi)).sum() >= 20, f"too few pixels at {lo} < x < {hi}"
    want = wall_ao(x, r)
    got = res.A[floor].astype(np.float64)
    se = res.stderr[floor].astype(np.float64)
    eps = reference.EPSILON_FRACTION * scene.diagonal
    bad = np.abs(got - want) > 3 * se + eps / r + 0.005
    assert not bad.any(), f"x = {x[bad][:5]}, A = {got[bad][:5]}, want {want[bad][:5]}"
    assert np.abs(got - want)[x < 0.9 * r].mean() < 0.01
    assert (got[x > 1.05 * r] == 1.0).all()


def test_depth_truth_is_cached_under_its_own_key(make_pipeline):
    scene, cam = wall_on_floor()
    pipe = rendered(make_pipeline, scene, cam, 1.0)
    first = screen_truth.reference_for(pipe, falloff="alchemy", rays=8)
    again = screen_truth.reference_for(pipe, falloff="alchemy", rays=8)
    thinner = screen_truth.reference_for(pipe, falloff="alchemy", rays=8, thickness=0.25)
    assert not first.from_cache and again.from_cache and not thinner.from_cache
    assert first.path.parent == screen_truth.cache_dir() != reference.cache_dir()
    assert len({first.path, thinner.path}) == 2
    np.testing.assert_array_equal(first.A, again.A)
    assert thinner.thickness == 0.25
    # The same frame's world truth does not take the depth truth's entry, nor the reverse.
    world = reference.reference_for(pipe, falloff="alchemy", rays=8)
    assert not world.from_cache
    # A broken entry is recomputed, with one warning.
    first.path.write_bytes(b"not an npz")
    with pytest.warns(UserWarning, match="unreadable screen-truth cache"):
        healed = screen_truth.reference_for(pipe, falloff="alchemy", rays=8)
    assert not healed.from_cache
    np.testing.assert_array_equal(healed.A, first.A)


# --- the decomposition --------------------------------------------------------------------------


def test_parts_add_up_to_the_total(make_pipeline):
    scene, cam = wall_on_floor()
    pipe = rendered(make_pipeline, scene, cam, 1.0)
    dec = errors.decompose(pipe, cam, rays=8, rotations=4, say=quiet, progress=False)
    assert set(dec.methods) == set(ALGOS)
    for name, m in dec.methods.items():
        total = m.filtered - m.world
        np.testing.assert_allclose(m.maps["total"], total, atol=1e-12)
        parts = sum(m.maps[p] for p in errors.PARTS)
        assert np.abs(parts - total).max() <= 1e-5, name
        assert m.sum_error <= 1e-5
        for part, s in m.stats.items():
            assert all(math.isfinite(v) for v in s.values()), (name, part, s)
        shares = sum(m.stats[p]["share"] for p in errors.PARTS)
        assert shares == pytest.approx(1.0, abs=1e-9)
        means = sum(m.stats[p]["mean"] for p in errors.PARTS)
        assert means == pytest.approx(m.stats["total"]["mean"], abs=1e-9)
        combined = m.stats["bias"]["mean"] + m.stats["residual"]["mean"]
        assert combined == pytest.approx(m.stats["total"]["mean"], abs=1e-9)


def test_noise_falls_with_samples_while_the_screen_space_part_stays(make_pipeline):
    """A floor next to a wall: from s = 4 to s = 16 the noise part's RMSE falls (by at least
    a quarter); the screen-space part, which no setting of the method touches, does not move."""
    scene, cam = wall_on_floor()
    decs = {}
    for s in (4, 16):
        pipe = rendered(make_pipeline, scene, cam, 1.0, s=s)
        decs[s] = errors.decompose(
            pipe, cam, ("alchemy",), rays=16, rotations=8, say=quiet, progress=False
        )
    lo, hi = decs[4].methods["alchemy"], decs[16].methods["alchemy"]
    assert hi.stats["noise"]["rmse"] < 0.75 * lo.stats["noise"]["rmse"]
    np.testing.assert_array_equal(hi.maps["screen_space"], lo.maps["screen_space"])
    # The converged estimate does not depend on the shipped s either.
    assert np.abs(hi.converged - lo.converged).max() < 1e-6


def test_an_open_plane_has_no_screen_space_error(make_pipeline):
    scene, _ = flat_plane()
    cam = plane_camera()
    pipe = rendered(make_pipeline, scene, cam, 1.0)
    dec = errors.decompose(pipe, cam, rays=8, rotations=2, say=quiet, progress=False)
    for name, m in dec.methods.items():
        assert np.abs(m.maps["screen_space"][dec.mask]).max() <= 1e-6, name
        assert m.stats["screen_space"]["rmse"] <= 1e-6


def test_converged_estimate_is_rotation_averaged_and_restores_the_parameters(make_pipeline):
    scene, cam = wall_on_floor()
    pipe = rendered(make_pipeline, scene, cam, 1.0)
    shipped = pipe.params
    offsets = errors.rotation_offsets(8)
    assert ((offsets > 0) & (offsets < 2 * math.pi)).all() and len(set(offsets)) == 8
    assert errors.converged_params(shipped, "hbao")["hbao_directions"] == 32
    C, se = errors.converged_estimate(pipe, cam, "alchemy", rotations=8)
    assert pipe.params == shipped
    assert np.isfinite(C).all() and ((C >= 0) & (C <= 1)).all()
    # A rotation offset moves the shipped pattern; averaging many leaves little noise.
    pipe.render(cam)
    raw0 = pipe.read_ao("raw")
    pipe.render(cam, rotation=1.0)
    assert np.abs(pipe.read_ao("raw") - raw0).max() > 0.05
    pipe.render(cam, rotation=0.0)
    np.testing.assert_array_equal(pipe.read_ao("raw"), raw0)
    assert float(np.sqrt(np.mean(se**2))) < 0.02


# --- the command -------------------------------------------------------------------------------


def test_errors_command_writes_the_contract(gl, tmp_path, capsys):
    out = tmp_path / "err"
    argv = [
        "errors",
        "--size",
        "64x36",
        "--algo",
        "alchemy,hbao",
        "--rays",
        "8",
        "--rotations",
        "2",
        "--thickness",
        "0.25",
        "--out",
        str(out),
    ]
    assert cli.main(argv) == 0, capsys.readouterr().err
    stdout = capsys.readouterr().out
    doc = json.loads((out / "errors.json").read_text())
    assert doc["thickness"] == 0.25
    assert set(doc["methods"]) == {"alchemy", "hbao"}
    for name, m in doc["methods"].items():
        for part in ("total", "screen_space", "estimator", "noise", "filter"):
            for key in ("rmse", "mean", "p99"):
                assert isinstance(m[part][key], float) and math.isfinite(m[part][key])
        parts = sum(m[p]["mean"] for p in ("screen_space", "estimator", "noise", "filter"))
        assert parts == pytest.approx(m["total"]["mean"], abs=1e-9)
        assert name in stdout
    for key in ("size", "rays", "r", "params", "seconds"):
        assert key in doc
    with Image.open(out / "errors.png") as im:
        assert im.format == "PNG" and im.size[0] > 6 * 64 and im.size[1] > 2 * 36
    # Earlier results are not overwritten without --force.
    assert cli.main(argv) != 0
    assert "--force" in capsys.readouterr().err
    assert cli.main([*argv, "--force"]) == 0


def test_errors_command_refuses_bad_numbers(gl, tmp_path, capsys):
    for flag, value in (("--rays", "0"), ("--thickness", "-1"), ("--rotations", "1")):
        argv = ["errors", "--size", "32x18", flag, value, "--out", str(tmp_path / "x")]
        assert cli.main(argv) == 2, flag
        assert flag in capsys.readouterr().err
