"""GTAO: the shader against its numpy oracle, and the analytic cases (an open plane reads 1;
the wall's closed form at high sample counts). The tests that loop over ALGOS (every sample
scene, the stability matrix, half resolution, the shared filter and the crease in
test_vo_hbao.py) cover it too."""

from __future__ import annotations

import numpy as np
import oracle_gtao
import pytest
from test_reference import wall_ao

from app.params import Params, px_scale, scene_defaults
from app.synthetic import flat_plane, wall_on_floor

from conftest import gl_rows, helmet_camera, helmet_shader_and_oracle

# Shader vs oracle, per pixel, on the pixels no float rounding can move a tap on: the two
# differ in acos/sin/cos of float32 arguments (llvmpipe vs numpy), which near cos n = 1 moves
# an angle by up to ~√(2·6e-8) ≈ 3.5e-4 rad; through the arcs that is under ORACLE_TOL in A.
ORACLE_TOL = 2e-3
# ... and on average far less: the mean |Δ| over those pixels (measured 1.5e-5 to 1.7e-5).
ORACLE_MEAN_TOL = 5e-5


def run_oracle(pipe, params):
    pos, nrm = (gl_rows(a) for a in pipe.read_gbuffer())
    return oracle_gtao.gtao(pos, nrm, params, pipe.frame.proj_scale, px_scale(pipe.size[1]))


@pytest.mark.parametrize(
    "changes",
    [
        {},
        {"gtao_slices": 4, "gtao_steps": 6, "gtao_falloff": 0.0, "gtao_thickness": 0.5},
        {"gtao_contrast": 3.0, "normals": "interpolated", "gtao_falloff": 0.615},
        {"gtao_slices": 8, "gtao_steps": 2, "gtao_max_radius_px": 12.0, "gtao_thickness": 1.0},
    ],
    ids=["default", "4x6-hard-thick05", "c3-interp-xe", "8x2-maxpx-thick1"],
)
def test_shader_matches_numpy_oracle_on_a_real_scene(make_pipeline, helmet, changes):
    params = Params({**scene_defaults(helmet.diagonal), "gtao_R": 0.25, **changes})
    pipe = make_pipeline(helmet, (192, 108), params)
    shader, spp, want, want_spp, check = helmet_shader_and_oracle(
        pipe, helmet, "gtao", lambda: run_oracle(pipe, params)
    )
    err = np.abs(shader - want)[check]
    assert err.max() < ORACLE_TOL, f"max |shader − oracle| = {err.max():.3g}"
    assert err.mean() < ORACLE_MEAN_TOL, f"mean |shader − oracle| = {err.mean():.3g}"
    np.testing.assert_array_equal(spp[check], want_spp[check])
    # Taps = slices × 2 × steps where r′ allows all of them.
    full = params["gtao_slices"] * 2 * params["gtao_steps"]
    assert 0 < spp.max() <= full and set(np.unique(spp)) <= set(range(0, full + 1, 2))


@pytest.mark.parametrize(
    "changes",
    [
        {},
        {"gtao_slices": 1, "gtao_steps": 1},
        {"gtao_slices": 9, "gtao_steps": 6, "gtao_falloff": 0.0, "gtao_contrast": 10.0},
        {"gtao_thickness": 1.0, "normals": "interpolated"},
    ],
    ids=["default", "1x1", "9x6-hard-c10", "thick1-interp"],
)
def test_open_plane_reads_one(make_pipeline, changes):
    """A tilted open plane: each slice's visible lobe is its open lobe, so V = 1 exactly
    (to rounding) at any slice count, the self-normalised sum's point (lib/gtao_core.glsl)."""
    scene, cam = flat_plane()
    pipe = make_pipeline(scene, (320, 180), Params({"gtao_R": 0.5, **changes}))
    pipe.render(cam, algos=("gtao",))
    pos, _ = pipe.read_gbuffer(crop=True)
    floor = pos[..., 3] != 0
    assert floor.mean() > 0.5
    for which in ("raw", "filtered"):
        a = pipe.read_ao(which, algo="gtao")
        assert np.abs(a[floor] - 1.0).max() < 1e-3, which
        assert np.all(a[~floor] == 1.0)
    assert pipe.read_spp(algo="gtao")[floor].mean() > 1, "the plane was really sampled"


# The floor beside the wall, hard edge at R (f = 0), c = 1, no r′ clamp: GTAO's integral is
# the closed form (docs/algorithms.md §5b) in the limit of many steps, since in each slice the
# wall's highest point within R is the horizon. With N steps per side the last tap inside R
# lies up to ~2/N of R short of it, so the horizon is found low and A comes out light:
# measured mean A − closed form +0.040, +0.025, +0.018 at N = 4, 8, 16 (4 or 16 slices alike;
# 320×180, llvmpipe). The bounds: at 16 × 16 the mean |ΔA| over the floor within 1.5 R and
# every distance bin's |Δ mean A|, and the bias shrinking by ≥ 1.5× from N = 4 to 16.
WALL_MEAN_TOL = 0.025
WALL_BIN_TOL = 0.05


def _wall_floor_error(make_pipeline, scene, cam, steps, slices=16):
    R = 1.0
    params = Params(
        {
            "gtao_R": R,
            "gtao_slices": slices,
            "gtao_steps": steps,
            "gtao_falloff": 0.0,
            "gtao_contrast": 1.0,
            "gtao_max_radius_px": 8192.0,
        }
    )
    pipe = make_pipeline(scene, (320, 180), params)
    pipe.render(cam, algos=("gtao",))
    pos, _ = pipe.read_gbuffer(crop=True)
    inv = np.linalg.inv(pipe.frame.view)
    world = pos[..., :3] @ inv[:3, :3].T + inv[:3, 3]
    floor = (pos[..., 3] != 0) & (np.abs(world[..., 1]) < 1e-3) & (np.abs(world[..., 2]) < 8)
    return pipe.read_ao("raw", algo="gtao"), world[..., 0], floor


def test_wall_matches_the_closed_form_at_high_sample_counts(make_pipeline):
    R = 1.0
    scene, cam = wall_on_floor()
    a, x, floor = _wall_floor_error(make_pipeline, scene, cam, steps=16)
    near = floor & (x > 0.02) & (x < 1.5 * R)
    assert near.sum() > 500
    err = a[near] - wall_ao(x[near], R)
    assert np.abs(err).mean() < WALL_MEAN_TOL, f"mean |A − closed form| = {np.abs(err).mean()}"
    for lo, hi in ((0.02, 0.2), (0.2, 0.5), (0.5, 0.9), (1.1, 1.5)):
        m = floor & (x > lo) & (x < hi)
        assert m.sum() > 50, (lo, hi)
        got, want = float(a[m].mean()), float(wall_ao(x[m], R).mean())
        assert abs(got - want) < WALL_BIN_TOL, f"{lo} < x < {hi}: A {got:.4f} vs {want:.4f}"
    a4, x4, floor4 = _wall_floor_error(make_pipeline, scene, cam, steps=4, slices=4)
    near4 = floor4 & (x4 > 0.02) & (x4 < 1.5 * R)
    bias4 = float((a4[near4] - wall_ao(x4[near4], R)).mean())
    assert bias4 > 1.5 * float(err.mean()) > 0, (bias4, float(err.mean()))


def test_fetch_only_floor_takes_the_same_taps(make_pipeline, helmet):
    """bench --floor's variant of gtao.frag (FETCH_ONLY) writes the same tap count per pixel
    as the real pass, into its own targets, and leaves the real outputs as they were."""
    from app.passes.targets import read_float

    params = Params({**scene_defaults(helmet.diagonal), "gtao_R": 0.25})
    pipe = make_pipeline(helmet, (160, 90), params)
    pipe.render(helmet_camera(helmet), algos=("gtao",))
    before = read_float(pipe.ao_passes["gtao"].ao).copy()
    run, floor = pipe.floor_steps()["gtao.ao"]
    floor()
    ao, spp, _ = pipe.ao_passes["gtao"].floor_targets()
    np.testing.assert_array_equal(read_float(spp), read_float(pipe.ao_passes["gtao"].spp))
    np.testing.assert_array_equal(read_float(pipe.ao_passes["gtao"].ao), before)
    assert read_float(spp).max() > 0
    # io_words: z_C, n̂ where it samples, one z per tap, 3 written.
    io = pipe.io_words_per_pixel()["gtao.ao"]
    s = read_float(pipe.ao_passes["gtao"].spp)[..., 0]
    assert io == pytest.approx(float(np.mean(1.0 + (s > 0) + s + 3.0)))


def test_bench_floor_and_io_words_for_gtao(gl, capsys):
    import json

    from app import cli

    from conftest import sample_scene

    argv = ["bench", str(sample_scene("SciFiHelmet")), "--size", "96x54", "--repeat", "2"]
    assert cli.main([*argv, "--algo", "gtao", "--floor", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc["floor"]) == {"gtao.ao", "gtao.filter"}
    assert doc["floor"]["gtao.ao"]["ratio"] > 0
    assert doc["passes"]["gtao.ao"]["io_words_per_pixel"] > 4.0
