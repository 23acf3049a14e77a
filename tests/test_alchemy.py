"""The Alchemy AO shader against the numpy oracle and against analytic cases."""

from __future__ import annotations

import numpy as np
import pytest

from app.camera import Camera
from app.params import Params, scene_defaults
from app.passes.gbuffer import proj_info
from app.synthetic import depth_step, flat_plane, wall_on_floor

import oracle
from conftest import gl_rows, helmet_camera


@pytest.mark.parametrize(
    "changes",
    [
        {"lod": False},
        {"lod": True, "r_full_px": 40.0},
        {"lod": False, "radius_cutoff": True, "s": 9, "max_bands": 1, "k": 2.5},
        {"lod": False, "s": 16, "max_bands": 2, "beta": 0.01, "normals": "interpolated"},
    ],
    ids=["nolod", "lod", "cutoff-k", "s16-beta-interp"],
)
def test_shader_matches_numpy_oracle_on_a_real_scene(make_pipeline, helmet, changes):
    params = Params({**scene_defaults(helmet.diagonal), "r": 0.25, "sigma": 0.5, **changes})
    pipe = make_pipeline(helmet, (192, 108), params)
    info = pipe.render(helmet_camera(helmet))
    pos, nrm = (gl_rows(a) for a in pipe.read_gbuffer())
    shader = gl_rows(pipe.read_ao("raw", crop=False))
    spp = gl_rows(pipe.read_spp(crop=False))
    want, want_spp, ambiguous = oracle.alchemy(
        pos, nrm, params, info.proj_scale, pipe.size[1] / 720
    )
    geometry = pos[..., 3] != 0
    assert geometry.mean() > 0.2, "the camera should see the helmet"
    assert (shader[geometry] < 0.9).mean() > 0.05, "the test needs real occlusion, not A = 1"
    check = ~ambiguous
    assert check.mean() > 0.97, f"too many ambiguous pixels: {1 - check.mean():.3%}"
    err = np.abs(shader - want)[check]
    assert err.max() < 1e-4, f"max |shader − oracle| = {err.max():.3g}"
    np.testing.assert_array_equal(spp[check], want_spp[check])


def test_flat_plane_is_unoccluded(make_pipeline):
    scene, cam = flat_plane()
    pipe = make_pipeline(scene, (320, 180), Params({"r": 0.5, "sigma": 1.0}))
    pipe.render(cam)
    pos, _ = pipe.read_gbuffer(crop=True)
    floor = pos[..., 3] != 0
    assert floor.mean() > 0.5
    for which in ("raw", "filtered"):
        a = pipe.read_ao(which)
        assert np.abs(a[floor] - 1.0).max() < 1e-3, which
        assert np.all(a[~floor] == 1.0)


def test_sigma_zero_gives_one(make_pipeline):
    scene, cam = wall_on_floor()
    pipe = make_pipeline(scene, (160, 90), Params({"r": 1.0, "sigma": 0.0}))
    pipe.render(cam)
    assert np.all(pipe.read_ao("raw", crop=False) == 1.0)


def crease_ao(make_pipeline, **changes):
    scene, cam = wall_on_floor()
    pipe = make_pipeline(scene, (160, 90), Params({"r": 1.0, "lod": False, **changes}))
    pipe.render(cam)
    return pipe.read_ao("raw")


@pytest.mark.parametrize(
    "name,values", [("sigma", [0.1, 0.5, 1.0, 2.0, 8.0]), ("k", [0.25, 0.5, 1.0, 2.0, 4.0])]
)
def test_monotone_non_increasing_on_a_crease(make_pipeline, name, values):
    maps = [crease_ao(make_pipeline, **{name: v}) for v in values]
    for lo, hi in zip(maps, maps[1:], strict=False):
        assert np.all(hi <= lo + 1e-6), f"A rose when {name} increased"
    # and it really darkens somewhere (the crease)
    assert (maps[0] - maps[-1]).max() > 0.2


def test_crease_darker_than_open_floor(make_pipeline):
    scene, cam = wall_on_floor()
    pipe = make_pipeline(scene, (320, 180), Params({"r": 1.0, "lod": False}))
    pipe.render(cam)
    pos, _ = pipe.read_gbuffer(crop=True)
    inv = np.linalg.inv(pipe.frame.view)
    world = pos[..., :3] @ inv[:3, :3].T + inv[:3, 3]
    a = pipe.read_ao("filtered")
    on_floor = (pos[..., 3] != 0) & (np.abs(world[..., 1]) < 1e-3)
    near = on_floor & (world[..., 0] < 0.15)
    far = on_floor & (world[..., 0] > 1.5)
    assert near.sum() > 50 and far.sum() > 50
    assert a[near].mean() < a[far].mean() - 0.2
    # Without H(r − ‖v‖) the wall still reaches past r with a 1/‖v‖ falloff: faint, not zero.
    assert a[far].mean() > 0.995


def test_near_plane_clamp_bounds_the_radius(make_pipeline):
    """r′ ≤ r′_max: with a huge r every pixel's radius is clamped, and A stays finite."""
    scene, cam = wall_on_floor()
    params = Params({"r": 1e3, "r_max_px": 40.0, "lod": False})
    pipe = make_pipeline(scene, (160, 90), params)
    pipe.render(cam)
    pos, nrm = (gl_rows(a) for a in pipe.read_gbuffer())
    # The oracle with r′ clamped at 40 px reproduces the shader: the clamp is applied.
    want, _, amb = oracle.alchemy(pos, nrm, params, pipe.frame.proj_scale, pipe.size[1] / 720)
    got = gl_rows(pipe.read_ao("raw", crop=False))
    assert np.abs(got - want)[~amb].max() < 1e-4
    assert np.isfinite(got).all() and got.min() >= 0 and got.max() <= 1


def test_bilateral_keeps_a_depth_step_sharp_and_smooths_a_plane(make_pipeline):
    scene, cam = depth_step(1.0)
    params = Params({"r": 0.3, "sigma": 0.5, "s": 6, "max_bands": 1, "lod": False})
    pipe = make_pipeline(scene, (240, 240), params)
    pipe.render(cam)
    pos, nrm = pipe.read_gbuffer()
    raw = pipe.read_ao("raw", crop=False)
    # Replace the AO input by a known pattern: 0 on the slab, noisy 1 ± 0.2 on the floor.
    inv = np.linalg.inv(pipe.frame.view)
    world = pos[..., :3] @ inv[:3, :3].T + inv[:3, 3]
    slab = (pos[..., 3] != 0) & (world[..., 1] > 0.5)
    rng = np.random.default_rng(1)
    noise = np.clip(0.8 + 0.2 * rng.standard_normal(raw.shape), 0, 1).astype(np.float32)
    pattern = np.where(slab, 0.0, noise).astype(np.float32)
    z = np.where(pos[..., 3] != 0, pos[..., 2], 0).astype(np.float32)
    pipe.alchemy.ao.write(np.stack([pattern, z], -1)[::-1].tobytes())
    info = proj_info(pipe.frame.proj)
    g = pipe.gbuffer
    pipe.bilateral.run(pipe.alchemy.ao, g.normal, params, info)
    out = pipe.read_ao("filtered", crop=False)
    floor = (pos[..., 3] != 0) & ~slab
    # No bleeding across the 1 m step: slab stays 0, floor next to it gets no slab darkness.
    assert np.abs(out[slab]).max() < 1e-6
    assert out[floor].std() < 0.35 * pattern[floor].std(), "noise on the plane is smoothed"
    assert abs(out[floor].mean() - pattern[floor].mean()) < 0.02
    # Against the oracle of both axes.
    h = oracle.bilateral_axis(pattern[::-1], pos[::-1], nrm[::-1], params, (1, 0), info)
    v = oracle.bilateral_axis(h, pos[::-1], nrm[::-1], params, (0, 1), info)
    assert np.abs(v[::-1] - out).max() < 1e-5


def test_lod_bands_follow_projected_radius(make_pipeline):
    scene, cam = flat_plane()
    params = Params({"r": 0.5, "s": 12, "max_bands": 3, "lod": True, "r_full_px": 60.0})
    pipe = make_pipeline(scene, (320, 180), params)
    pipe.render(cam)
    spp = pipe.read_spp()
    values = set(np.unique(spp).tolist())
    assert values <= {0.0, 4.0, 8.0, 12.0}
    assert {4.0, 8.0, 12.0} <= values, values
    # Nearer pixels (lower rows on a floor seen from above) take at least as many samples.
    pos, _ = pipe.read_gbuffer(crop=True)
    d = -pos[..., 2]
    geo = pos[..., 3] != 0
    assert (
        spp[geo & (d < np.percentile(d[geo], 10))].mean()
        >= spp[geo & (d > np.percentile(d[geo], 90))].mean()
    )


@pytest.mark.parametrize("depth", ["z32f", "d32f", "d24", "d16"])
def test_depth_precision_keeps_ao_finite(make_pipeline, depth):
    scene, cam = wall_on_floor()
    pipe = make_pipeline(scene, (160, 90), Params({"r": 1.0, "depth": depth}))
    pipe.render(cam)
    for which in ("raw", "filtered"):
        a = pipe.read_ao(which, crop=False)
        assert np.isfinite(a).all() and a.min() >= 0.0 and a.max() <= 1.0


def test_16_bit_depth_without_bias_self_shadows_and_bias_fixes_it(make_pipeline):
    """The talk's bias slide: β = 0 at 16-bit depth darkens a flat plane; β = 1e-4 does not.

    With a game-like 0.5 m near plane: a 16-bit hyperbolic depth's step grows as d²/near, so
    with a 1 cm near plane no small β can hide it (measured: 3 % mean darkening at β = 1e-4)."""
    scene, cam = flat_plane()
    cam = Camera(cam.position, cam.target, cam.fov_y, near=0.5, far=200.0)

    def plane_error(beta):
        pipe = make_pipeline(
            scene,
            (320, 180),
            # The talk's σ = 1 (σ = 2r here): the slide's strength, darker than our default.
            Params({"r": 0.5, "sigma": 1.0, "depth": "d16", "beta": beta, "lod": False}),
        )
        pipe.render(cam)
        pos, _ = pipe.read_gbuffer(crop=True)
        a = pipe.read_ao("raw")
        floor = (pos[..., 3] != 0) & (-pos[..., 2] < 20)
        return 1.0 - a[floor].mean(), 1.0 - a[floor].min()

    mean0, worst0 = plane_error(0.0)
    assert mean0 > 0.002 and worst0 > 0.05, "β = 0 at 16-bit depth must show self-occlusion"
    mean1, worst1 = plane_error(1e-4)
    assert worst1 < 1e-3


@pytest.mark.parametrize(
    "s,bands,bound", [(12, 3, 2e-4), (16, 2, 3e-4), (9, 1, 2e-4), (96, 8, 1e-3)]
)
def test_the_shaders_spiral_walk_is_the_spiral(s, bands, bound):
    """alchemy.frag walks the spiral: one sin and cos of the pixel's φ, turned by Δ/2 for tap 0
    and by Δ = 2π·τ_n/n for each next tap (app/derived.py spiral_steps, as float32 2×2
    rotations). Tap i of n must lie at max(0.75, α_i·r′)·(cos θ_i, sin θ_i), θ_i = 2π·τ_n·α_i + φ
    (docs/algorithms.md §1; spiral_taps, the oracle's taps), to float32 round-off, for every φ
    the hash gives: measured at r′ = 256 px, 1.0e-4 px for s = 12 up to 6.8e-4 px for s = 96.
    (The earlier per-tap cos(θ_i) of a float32 θ_i near 10⁴ rad was off by up to ulp(θ)/2 =
    4.9e-4 rad, 0.12 px at that radius.)"""
    from app.derived import band_sample_counts, spiral_steps, spiral_taps, spiral_turns

    f32 = np.float32
    steps, taps = spiral_steps(s, bands), spiral_taps(s, bands)
    assert steps.shape == (bands, 4) and steps.dtype == np.float32
    assert np.abs(np.hypot(steps[:, ::2], steps[:, 1::2]) - 1).max() < 1e-6
    phi = np.unique(oracle.rotation(np.arange(64)[:, None], np.arange(64)[None, :]))
    assert len(phi) > 500
    c, sn = np.cos(phi.astype(np.float64)).astype(f32), np.sin(phi.astype(np.float64)).astype(f32)
    r_px = np.full(len(phi), 256.0, f32)
    for b, n in enumerate(band_sample_counts(s, bands)):
        assert not taps[b * s + n : (b + 1) * s].any(), "rows past n_b are unused"
        cd, sd, ch, sh = steps[b]
        dx, dy = c * ch - sn * sh, sn * ch + c * sh  # alchemy_spiral_start
        r_step = r_px / f32(n)
        for i in range(n):
            radius = np.maximum(f32(0.75), (f32(i) + f32(0.5)) * r_step)  # alchemy_tap_offset
            walk = np.stack([radius * dx, radius * dy], 1)
            alpha = (i + 0.5) / n
            theta = 2 * np.pi * spiral_turns(n) * alpha + phi.astype(np.float64)
            exact = max(0.75, alpha * 256.0) * np.stack([np.cos(theta), np.sin(theta)], 1)
            assert np.abs(walk - exact).max() < bound, (n, i)
            # the oracle's taps (the precomputed rows rotated by φ) agree as closely
            rows = np.repeat(taps[b * s + i][None], len(phi), 0)
            assert np.abs(oracle.tap_offsets(rows, phi, r_px) - exact).max() < 2e-4
            dx, dy = (dx * cd - dy * sd).astype(f32), (dy * cd + dx * sd).astype(f32)
