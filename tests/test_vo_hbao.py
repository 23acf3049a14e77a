"""Volumetric Obscurance and HBAO: shaders against numpy oracles, analytic cases, the shared
filter, the pipeline's algorithm selection, and every sample scene."""

from __future__ import annotations

import itertools

import numpy as np
import oracle_vo_hbao
import pytest

from app.algorithms import REGISTRY
from app.camera import Camera
from app.params import ParamError, Params, px_scale, scene_defaults
from app.passes import hbao, vo
from app.passes.gbuffer import proj_info
from app.pipeline import ALGOS
from app.scene import load_scene
from app.synthetic import box, flat_plane, make_scene, wall_on_floor

import oracle
from conftest import gl_rows, helmet_camera, helmet_shader_and_oracle, sample_scene_files

# Every method beside the primary one (its own tests: test_alchemy.py): the crease and the
# shared-filter tests pick a new registry entry up by themselves.
SCREEN_SPACE = tuple(a for a in ALGOS if not REGISTRY[a].primary)


def radii(value: float) -> dict:
    """Every non-primary method's own radius at ``value`` (m)."""
    return {REGISTRY[a].radius: value for a in SCREEN_SPACE}


def run_oracle(algo, pipe, params):
    pos, nrm = (gl_rows(a) for a in pipe.read_gbuffer())
    info = proj_info(pipe.frame.proj)
    if algo == "vo":
        return oracle_vo_hbao.vo(pos, nrm, params, info)
    return oracle_vo_hbao.hbao(
        pos, nrm, params, pipe.frame.proj_scale, info, px_scale(pipe.size[1])
    )


@pytest.mark.parametrize(
    "algo,changes",
    [
        ("vo", {}),
        ("vo", {"vo_pairs": False, "vo_lambda": 0.0, "vo_contrast": 1.0}),
        ("vo", {"vo_samples": 6, "vo_lambda": 0.5, "normals": "interpolated"}),
        ("vo", {"vo_samples": 16, "vo_R": 0.6, "vo_contrast": 4.0}),
        ("hbao", {}),
        ("hbao", {"hbao_directions": 4, "hbao_steps": 8, "hbao_angle_bias": 0.0}),
        ("hbao", {"hbao_attenuation": 0.0, "hbao_contrast": 1.0, "normals": "interpolated"}),
        ("hbao", {"hbao_directions": 16, "hbao_steps": 6, "hbao_max_radius_px": 12.0}),
    ],
    ids=[
        "vo",
        "vo-nopairs-l0",
        "vo-6-l05-interp",
        "vo-16-R06",
        "hbao",
        "hbao-4x8-nobias",
        "hbao-noatt-interp",
        "hbao-16x6-maxpx",
    ],
)
def test_shader_matches_numpy_oracle_on_a_real_scene(make_pipeline, helmet, algo, changes):
    params = Params({**scene_defaults(helmet.diagonal), "vo_R": 0.25, "hbao_R": 0.25, **changes})
    pipe = make_pipeline(helmet, (192, 108), params)
    shader, spp, want, want_spp, check = helmet_shader_and_oracle(
        pipe, helmet, algo, lambda: run_oracle(algo, pipe, params)
    )
    err = np.abs(shader - want)[check]
    assert err.max() < 1e-4, f"max |shader − oracle| = {err.max():.3g}"
    np.testing.assert_array_equal(spp[check], want_spp[check])


@pytest.mark.parametrize(
    "algo,changes",
    [
        ("vo", {}),
        ("vo", {"vo_lambda": 0.0, "vo_pairs": False}),
        ("vo", {"vo_lambda": 0.5, "vo_contrast": 10.0}),
        ("hbao", {}),
        ("hbao", {"hbao_contrast": 10.0, "hbao_steps": 8, "hbao_directions": 16}),
        ("hbao", {"hbao_angle_bias": 0.0, "hbao_attenuation": 0.0}),
    ],
    ids=["vo", "vo-l0", "vo-l05-c10", "hbao", "hbao-c10", "hbao-nobias"],
)
def test_flat_plane_is_unoccluded(make_pipeline, algo, changes):
    scene, cam = flat_plane()
    params = Params({"vo_R": 0.5, "hbao_R": 0.5, **changes})
    pipe = make_pipeline(scene, (320, 180), params)
    pipe.render(cam, algos=(algo,))
    pos, _ = pipe.read_gbuffer(crop=True)
    floor = pos[..., 3] != 0
    assert floor.mean() > 0.5
    for which in ("raw", "filtered"):
        a = pipe.read_ao(which, algo=algo)
        assert np.abs(a[floor] - 1.0).max() < 1e-3, which
        assert np.all(a[~floor] == 1.0)
    assert pipe.read_spp(algo=algo)[floor].mean() > 4, "the plane was really sampled"


def floor_bins(pipe, algo, edges):
    """Mean filtered A of the floor (y = 0) in bins of world x (the wall is at x = 0)."""
    pos, _ = pipe.read_gbuffer(crop=True)
    inv = np.linalg.inv(pipe.frame.view)
    world = pos[..., :3] @ inv[:3, :3].T + inv[:3, 3]
    on_floor = (pos[..., 3] != 0) & (np.abs(world[..., 1]) < 1e-3)
    a = pipe.read_ao("filtered", algo=algo)
    out = []
    for lo, hi in edges:
        m = on_floor & (world[..., 0] >= lo) & (world[..., 0] < hi)
        assert m.sum() > 50
        out.append(float(a[m].mean()))
    return out


@pytest.mark.parametrize("algo", SCREEN_SPACE)
def test_crease_darker_than_open_floor(make_pipeline, algo):
    scene, cam = wall_on_floor()
    pipe = make_pipeline(scene, (320, 180), Params(radii(1.0)))
    pipe.render(cam, algos=(algo,))
    near, mid, far = floor_bins(pipe, algo, [(0, 0.15), (0.4, 0.6), (1.5, 3.0)])
    assert near < far - 0.2, (near, far)
    assert near < mid < far, "A rises with the distance from the wall"
    # Both measure only within R: beyond it the floor is a plane again.
    assert far > 0.999


def test_vo_contrast_one_matches_the_papers_plane_mapping_at_a_crease(make_pipeline):
    """c = 1, λ = 0: A at the crease is 2·(1 − VO) ≈ ½ (VO = ¾ of a sphere at a 90° crease),
    within what 12 line samples and a slanted view give."""
    scene, cam = wall_on_floor()
    params = Params({"vo_R": 1.0, "vo_lambda": 0.0, "vo_contrast": 1.0, "vo_pairs": False})
    pipe = make_pipeline(scene, (320, 180), params)
    pipe.render(cam, algos=("vo",))
    (near,) = floor_bins(pipe, "vo", [(0, 0.1)])
    assert 0.45 < near < 0.7, near


def floating_slab():
    """A 2 m slab floating 1 m above a floor, seen from above: the floor next to it is not
    occluded within R = 0.3 m, but its depth is 1 m in front of the floor's spheres."""
    floor = box((-10, -0.5, -10), (10, 0, 10), "floor")
    slab = box((-1, 1.0, -1), (1, 1.1, 1), "slab")
    cam = Camera(
        (1.0, 6.0, 0.0), (1.0, 0.0, 0.0), fov_y=40.0, near=0.1, far=50.0, up=(0.0, 0.0, -1.0)
    )
    return make_scene([floor, slab], "floating-slab"), cam


def test_pair_rejection_removes_the_halo_of_a_floating_occluder(make_pipeline):
    scene, cam = floating_slab()
    halo = {}
    for pairs in (False, True):
        pipe = make_pipeline(scene, (240, 240), Params({"vo_R": 0.3, "vo_pairs": pairs}))
        pipe.render(cam, algos=("vo", "hbao"))
        pos, _ = pipe.read_gbuffer(crop=True)
        inv = np.linalg.inv(pipe.frame.view)
        world = pos[..., :3] @ inv[:3, :3].T + inv[:3, 3]
        ring = (np.abs(world[..., 1]) < 1e-3) & (np.abs(world[..., 0]) > 1.0)
        ring &= (np.abs(world[..., 0]) < 1.12) & (np.abs(world[..., 2]) < 0.8)
        assert ring.sum() > 50
        halo[pairs] = pipe.read_ao("raw", algo="vo")[ring].mean()
        # HBAO ignores samples beyond R: no halo with or without VO's pairs.
        assert pipe.read_ao("raw", algo="hbao")[ring].min() > 0.999
    assert halo[False] < 0.8, "without pairs the slab darkens the floor beside it"
    assert halo[True] > 0.99, "pairs with a sample far in front of its chord are rejected"


@pytest.mark.parametrize("algo", SCREEN_SPACE)
def test_shared_bilateral_filter_runs_on_each_algorithm(make_pipeline, helmet, algo):
    params = Params({**scene_defaults(helmet.diagonal), **radii(0.25)})
    pipe = make_pipeline(helmet, (160, 90), params)
    pipe.render(helmet_camera(helmet), algos=("alchemy", algo))
    pos, nrm = (gl_rows(a) for a in pipe.read_gbuffer())
    raw = gl_rows(pipe.read_ao("raw", crop=False, algo=algo))
    info = proj_info(pipe.frame.proj)
    h = oracle.bilateral_axis(raw, pos, nrm, params, (1, 0), info)
    want = oracle.bilateral_axis(h, pos, nrm, params, (0, 1), info)
    got = gl_rows(pipe.read_ao("filtered", crop=False, algo=algo))
    assert np.abs(got - want).max() < 1e-5
    assert np.abs(got - raw).max() > 0.05, "the filter changed something"
    # Alchemy's own outputs are untouched by the other algorithm's passes.
    assert not np.array_equal(pipe.read_ao("raw", algo="alchemy"), pipe.read_ao("raw", algo=algo))


def test_render_selects_algorithms_and_times_each_pass(make_pipeline):
    scene, cam = wall_on_floor()
    pipe = make_pipeline(scene, (96, 54), Params(radii(1.0)))
    info = pipe.render(cam, timed=True, algos=ALGOS)
    assert info.algos == ALGOS
    want = {"gbuffer"} | {f"{a}.{p}" for a in ALGOS for p in ("ao", "filter")}
    assert set(info.times_ms) == want
    assert all(t > 0 for t in info.times_ms.values())
    for a in ALGOS:
        for view in ("raw", "filtered", "lit", "full"):
            img = pipe.image(view, algo=a)
            assert img.dtype == np.uint8 and img.shape[2] == 3
    assert pipe.image("lod").shape == (54, 96, 3)
    with pytest.raises(ValueError, match="Alchemy"):
        pipe.image("lod", algo="vo")
    # The default frame runs Alchemy only; asking for VO then names the fix.
    pipe.render(cam)
    with pytest.raises(RuntimeError, match=r"algos=\(\.\.\., 'vo'\)"):
        pipe.read_ao(algo="vo")
    with pytest.raises(ValueError, match="must be one of"):
        pipe.render(cam, algos=("ssao",))
    with pytest.raises(ValueError, match="must be one of"):
        pipe.read_ao(algo="ssao")


def test_guard_band_change_resizes_every_active_algorithm(make_pipeline):
    scene, cam = wall_on_floor()
    pipe = make_pipeline(scene, (96, 54), Params(radii(1.0)))
    pipe.render(cam, algos=ALGOS)
    pipe.set_params(pipe.params.replace(guard_band=60))
    pipe.render(cam, algos=ALGOS)
    for a in ALGOS:
        assert pipe.ao_passes[a].size == pipe.full_size == pipe.filters[a].size
        assert pipe.read_ao(algo=a).shape == (54, 96)


def test_radii_follow_the_scene_default_r():
    d = scene_defaults(12.0)
    assert d["vo_R"] == d["hbao_R"] == d["r"]
    assert {"r", "sigma", "epsilon"} <= set(d)


def test_vo_samples_come_in_pairs():
    with pytest.raises(ParamError, match="even"):
        Params({"vo_samples": 7})
    u = vo.disk_samples(12)
    assert u.shape == (6, 2) and u.dtype == np.float32
    assert np.all(np.hypot(u[:, 0], u[:, 1]) < 1.0)
    # The pairs (u, −u) fill the disk evenly: equal-area rings and distinct angles.
    r2 = np.sort(np.hypot(u[:, 0], u[:, 1]) ** 2)
    np.testing.assert_allclose(r2, (np.arange(6) + 0.5) / 6, atol=1e-6)


@pytest.mark.parametrize("path", sample_scene_files(), ids=lambda p: p.parent.name)
def test_finite_and_in_range_on_every_sample_scene(make_pipeline, path):
    scene = load_scene(path)
    pipe = make_pipeline(scene, (96, 54), Params(scene_defaults(scene.diagonal)))
    pipe.render(scene.default_camera(96 / 54), algos=ALGOS)
    for a in ALGOS:
        for which in ("raw", "filtered"):
            x = pipe.read_ao(which, crop=False, algo=a)
            assert np.isfinite(x).all(), (a, which)
            assert x.min() >= 0.0 and x.max() <= 1.0, (a, which)


VO_SETS = [Params({"vo_samples": n}) for n in (2, 4, 12, 16, 32, 64)]
HBAO_SETS = [
    Params({"hbao_directions": d, "hbao_steps": s})
    for d, s in itertools.product((1, 4, 8, 32), (1, 4, 8, 32))
]


@pytest.mark.parametrize("params", VO_SETS, ids=lambda p: f"n{p.vo_samples}")
def test_vo_compiles_for_every_define_set(programs, params):
    prog = programs.get("fullscreen.vert", "vo.frag", vo.defines(params))
    prog.set(vo.uniforms(params, (64, 32), (1.0, 1.0, 0.0, 0.0)))


@pytest.mark.parametrize("params", HBAO_SETS, ids=lambda p: f"d{p.hbao_directions}-s{p.hbao_steps}")
def test_hbao_compiles_for_every_define_set(programs, params):
    prog = programs.get("fullscreen.vert", "hbao.frag", hbao.defines(params))
    prog.set(hbao.uniforms(params, 600.0, (64, 32), (1.0, 1.0, 0.0, 0.0)))
