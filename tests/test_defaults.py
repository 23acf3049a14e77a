"""Defaults that follow the user: table < scene < preset < --set, one layering for every front
end, and σ, ε, vo_R, hbao_R following r wherever r comes from."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from app import frontend, presets
from app import params as P
from app.camera import Camera
from app.params import Params, layered, over, scene_defaults, with_r
from app.synthetic import box, make_scene


def big_floor_with_wall(scale: float = 1.0):
    """A 200 m floor (diagonal 283 m: scene r = 8.5 m) with a wall at x = 0 facing +x."""
    s = scale
    floor = box((-100 * s, -0.5 * s, -100 * s), (100 * s, 0, 100 * s), "floor")
    wall = box((-0.5 * s, 0, -100 * s), (0, 3 * s, 100 * s), "wall")
    cam = Camera((1.2 * s, 0.8 * s, 1.2 * s), (0.2 * s, 0, -0.2 * s), fov_y=50.0)
    cam = Camera(cam.position, cam.target, fov_y=50.0, near=0.02 * s, far=400.0 * s)
    return make_scene([floor, wall], "floor-and-wall"), cam


# -- the layering itself (no GL) ----------------------------------------------------------------
def test_r_alone_moves_everything_that_follows_it():
    p = layered(283.0, {"r": 0.5})
    assert p.r == 0.5 and p.vo_R == 0.5 and p.hbao_R == 0.5
    assert math.isclose(p.sigma, P.SIGMA_PER_R * 0.5)
    assert math.isclose(p.epsilon, P.EPSILON_PER_R2 * 0.25)
    scene = layered(283.0)
    assert math.isclose(scene.r, 0.03 * 283.0) and math.isclose(
        scene.sigma, P.SIGMA_PER_R * scene.r
    )


def test_a_given_follower_stays_and_later_layers_win():
    preset = {"r": 0.5, "sigma": 2.0}
    p = layered(283.0, preset, {"r": 0.25})
    assert p.r == 0.25 and p.sigma == 2.0  # σ was given: it stays
    assert math.isclose(p.epsilon, P.EPSILON_PER_R2 * 0.25**2) and p.vo_R == 0.25
    assert layered(283.0, {"vo_R": 3.0}, {"r": 0.5}).vo_R == 3.0
    assert layered(10.0, {"s": 8}, {"samples_per_band": 2}).s == 6  # B from the table (3)


def test_over_is_what_the_gui_and_presets_use():
    base = Params(scene_defaults(10.0))
    moved = with_r(base, 2.0)
    assert moved.r == 2.0 and math.isclose(moved.sigma, P.SIGMA_PER_R * 2.0)
    edited = with_r(base.replace(sigma=0.01), 2.0)
    assert edited.sigma == 0.01 and math.isclose(edited.epsilon, P.EPSILON_PER_R2 * 4.0)
    assert over(base, {"k": 2.0}) == base.replace(k=2.0)  # no r, nothing moves


def test_a_preset_setting_r_moves_sigma_and_epsilon_with_it(tmp_path):
    doc = presets.document({"r": 0.5, "k": 1.5}, "profile")
    path = tmp_path / "r.json"
    path.write_text(json.dumps(doc), encoding="utf-8")
    p = presets.load(path).params(scene_defaults(283.0))
    assert p.r == 0.5 and p.k == 1.5 and math.isclose(p.sigma, P.SIGMA_PER_R * 0.5)
    said = []
    q = frontend.resolve_params(SimpleNamespace(diagonal=283.0), path, [], say=said.append)
    assert q == p and said[0].startswith("r = 0.5 m (from --set/--preset)")


@pytest.mark.parametrize("scale", [1e-3, 1.0, 1e3])
def test_follow_r_scales_lengths_and_areas(scale):
    a, b = P.follow_r(0.5), P.follow_r(0.5 * scale)
    assert math.isclose(b["sigma"] / a["sigma"], scale)
    assert math.isclose(b["epsilon"] / a["epsilon"], scale**2)


# -- on the GPU ----------------------------------------------------------------------------------
def floor_ao(make_pipeline, scene, cam, params, distances, scale=1.0):
    """Filtered A on the floor at each distance (m, before ``scale``) from the wall."""
    pipe = make_pipeline(scene, (320, 180), params)
    pipe.render(cam)
    pos, _ = pipe.read_gbuffer(crop=True)
    inv = np.linalg.inv(pipe.frame.view)
    world = pos[..., :3] @ inv[:3, :3].T + inv[:3, 3]
    a = pipe.read_ao("filtered")
    on_floor = (pos[..., 3] != 0) & (np.abs(world[..., 1]) < 1e-3 * scale)
    out = []
    for d in distances:
        band = on_floor & (np.abs(world[..., 0] - d * scale) < 0.02 * scale)
        assert band.sum() > 20, f"too few floor pixels {d} m from the wall"
        out.append(float(a[band].mean()))
    assert np.isfinite(a).all() and a.min() >= 0 and a.max() <= 1
    return out


def test_setting_r_alone_keeps_the_floor_by_a_wall_between_black_and_white(make_pipeline):
    """The report: on a 200 m floor, --set r=0.5 kept σ = 8.5 m and rendered A = 0 at 0.1 m
    and 0.25 m from the wall (binary-AO truth 0.63 and 0.80)."""
    scene, cam = big_floor_with_wall()
    params = frontend.resolve_params(scene, None, ["r=0.5"], say=lambda _: None, camera=cam)
    near, mid, far = floor_ao(make_pipeline, scene, cam, params, (0.1, 0.25, 0.9))
    assert 0.15 < near < 0.95 and 0.3 < mid < 0.98, (near, mid)
    assert near < mid < far and far > 0.97
    # What the old layering gave (σ from the scene's own r) is black there: the test can fail.
    stale = params.replace(sigma=scene_defaults(scene.diagonal)["sigma"])
    assert floor_ao(make_pipeline, scene, cam, stale, (0.1,))[0] < 0.05


def test_ao_is_invariant_when_scene_and_r_scale_together(make_pipeline):
    got = []
    for scale in (1.0, 40.0):
        scene, cam = big_floor_with_wall(scale)
        params = layered(scene.diagonal, {"r": 0.5 * scale})
        got.append(floor_ao(make_pipeline, scene, cam, params, (0.1, 0.25, 0.5), scale))
    assert np.allclose(got[0], got[1], atol=2e-3), got


def test_the_cli_notices_depth_round_off_at_a_tiny_near_plane():
    """The relief rule (app.params.notices with ``depth``) fires for d24 at near 1e-4 m from
    the front end too, not only in the stability matrix; at the file's own near it is quiet."""
    from dataclasses import replace

    from app.scene import load_scene

    from conftest import sample_scene

    scene = load_scene(sample_scene("Ingenuity"))
    cam = frontend.resolve_camera(scene, (320, 180))
    assert 0 < frontend.geometry_reach(scene, cam) <= cam.far
    said: list[str] = []
    frontend.resolve_params(scene, None, ["depth=d24"], say=said.append, camera=cam)
    assert not [s for s in said if s.startswith("notice:")]
    frontend.resolve_params(
        scene, None, ["depth=d24"], say=said.append, camera=replace(cam, near=1e-4)
    )
    (note,) = [s for s in said if s.startswith("notice:")]
    assert "depth=d24 with near = 0.0001 m" in note and "depth=z32f" in note
