"""IO accounting and the IO floor: the words of IO each pass reads and writes per pixel
(counts, so tested exactly), the fetch-only floors fetch the texels their passes fetch, and
``aostudio bench --floor`` / ``--talk-table`` run and print what they should. No test asserts
on a time."""

from __future__ import annotations

import json

import numpy as np
import pytest

from app import DEFAULT_SCENE, cli
from app.algorithms import ALGOS
from app.camera import Camera
from app.params import Params, scene_defaults
from app.passes import alchemy, bilateral
from app.passes.targets import read_float, read_normal
from app.scene import load_scene
from app.synthetic import flat_plane

import oracle
from conftest import gl_rows, helmet_camera

SIZE = (64, 32)
# Every AO pass at full LOD on a frame of geometry only: Alchemy s = 12, VO 12 line samples,
# HBAO 8 directions × 4 steps, GTAO 3 slices × 2 sides × 3 steps (R large enough for every
# step under the 128 px·H/720 clamps).
FULL = {
    "guard_band": 0,
    "lod": False,
    "s": 12,
    "r": 1.0,
    "vo_samples": 12,
    "vo_R": 1.0,
    "hbao_directions": 8,
    "hbao_steps": 4,
    "hbao_R": 10.0,
    "gtao_slices": 3,
    "gtao_steps": 3,
    "gtao_R": 10.0,
    "filter_radius": 2,
    "filter_step": 1,
}


def sky_camera():
    """flat_plane's camera turned 30° up: nothing but sky in a 50° view."""
    _, cam = flat_plane()
    return Camera((0.0, 2.0, 0.0), (0.0, 4.0, -3.4641), fov_y=50.0, near=0.05, far=200.0)


def io_of(make_pipeline, camera, **changes):
    scene, _ = flat_plane()
    pipe = make_pipeline(scene, SIZE, Params({**FULL, **changes}))
    pipe.render(camera, algos=ALGOS)
    return pipe, pipe.io_words_per_pixel()


def test_words_per_pixel_where_every_pixel_takes_every_sample(make_pipeline):
    """z_C (1) + the octahedral n̂ (1) + one z per tap + (A, z) and spp written (3):
    Alchemy 1 + 1 + 12 + 3, VO 1 + 1 + 12 + 3, HBAO 1 + 1 + 8·4 + 3, GTAO 1 + 1 + 3·2·3 + 3.
    The old layout read a
    4-word position per tap and 4 words of normal: 11 + 4·12 = 59 for Alchemy."""
    _, cam = flat_plane()
    pipe, io = io_of(make_pipeline, cam)
    pos, _ = pipe.read_gbuffer()
    assert (pos[..., 3] != 0).all(), "the plane fills the frame"
    assert io["alchemy.ao"] == 17.0
    assert io["vo.ao"] == 17.0
    assert io["hbao.ao"] == 37.0
    assert io["gtao.ao"] == 23.0
    assert io["gbuffer"] == 3.0  # z, normal and depth written per pixel
    # The filter, R = 2 on 64×32: per axis (a, z) read and written (4), n̂_C (1) and (a, z) per
    # tap on the frame (2). Taps on the frame per row: 2 + 3 + 60·4 + 3 + 2 = 250 of 64 px,
    # per column 2 + 3 + 28·4 + 3 + 2 = 122 of 32 px.
    want = (5 + 2 * 250 / 64) + (5 + 2 * 122 / 32)
    assert want == 25.4375
    for a in ALGOS:
        assert io[f"{a}.filter"] == want
    # filter_normals reads each tap's normal too (a define: off, the shader reads none).
    _, io_n = io_of(make_pipeline, cam, filter_normals=True)
    assert io_n["alchemy.filter"] == (5 + 3 * 250 / 64) + (5 + 3 * 122 / 32)


def test_words_per_pixel_on_the_sky(make_pipeline):
    """Sky pixels read their z and write their outputs, nothing more: 1 + 3 per AO pass, and
    (a, z) read and written per filter axis."""
    pipe, io = io_of(make_pipeline, sky_camera())
    assert (pipe.read_gbuffer()[0][..., 3] == 0).all(), "nothing but sky"
    assert io["gbuffer"] == 0.0
    for a in ALGOS:
        assert io[f"{a}.ao"] == 4.0
        assert io[f"{a}.filter"] == 8.0


def test_alchemy_words_follow_the_lod_views_samples(make_pipeline):
    """With the LOD the tap count is the LOD view's mean samples per pixel (read_spp), and the
    normal is read only where samples are taken."""
    scene = load_scene(DEFAULT_SCENE)
    pipe = make_pipeline(scene, (160, 90), Params(scene_defaults(scene.diagonal)))
    pipe.render(scene.default_camera(160 / 90))
    spp = pipe.read_spp(crop=False).astype(np.float64)
    assert set(np.unique(spp)) <= {0.0, 4.0, 8.0, 12.0} and len(np.unique(spp)) >= 3
    want = 1.0 + (spp > 0).mean() + spp.mean() + 3.0
    assert pipe.io_words_per_pixel()["alchemy.ao"] == pytest.approx(want, rel=1e-12)
    assert alchemy.io_words(np.zeros((2, 2)), np.array([[0, 4], [8, 12]])) == 4 + 0.75 + 6


def test_geforce580_high_reads_at_most_20_words_per_pixel(make_pipeline):
    """The goal: at most 20 words per pixel for Alchemy at the GTX 580 high profile (s = 12),
    where the talk's table says 40; even at full LOD it is 1 + 1 + 12 + 3 = 17."""
    from app.commands.bench import full_lod_words, talk_presets
    from app.frontend import resolve_params

    (path,) = [p for p in talk_presets() if p.stem == "geforce580-high"]
    scene = load_scene(DEFAULT_SCENE)
    cam = scene.default_camera(160 / 90)
    params = resolve_params(scene, path, say=lambda *a: None, camera=cam)
    assert params["s"] == 12
    pipe = make_pipeline(scene, (160, 90), params)
    pipe.render(cam)
    assert pipe.io_words_per_pixel()["alchemy.ao"] <= full_lod_words(12) == 17 <= 20


def test_filter_words_count_the_taps_on_the_frame():
    z = -np.ones((4, 7))
    z[0, 0] = 0.0  # one sky pixel: (a, z) read and written per axis, no more
    params = {"filter_radius": 3, "filter_step": 2, "filter_normals": False}
    # step 2, R = 3: offsets ±2, ±4, ±6. Along 7 px: x = 0 reaches 2, 4, 6; x = 1 reaches 3,
    # 5; x = 2 reaches 0, 4, 6; … Along 4 px each pixel reaches one other.
    np.testing.assert_array_equal(bilateral.taps_on_frame(7, 3, 2), [3, 2, 3, 2, 3, 2, 3])
    np.testing.assert_array_equal(bilateral.taps_on_frame(4, 3, 2), [1, 1, 1, 1])
    geo = np.ones((4, 7))
    geo[0, 0] = 0
    h = 4 + geo * (1 + 2 * np.array([3, 2, 3, 2, 3, 2, 3])[None, :])
    v = 4 + geo * (1 + 2 * np.array([1, 1, 1, 1])[:, None])
    assert bilateral.io_words(z, params) == pytest.approx(h.mean() + v.mean(), rel=1e-12)
    assert bilateral.io_words(z, {**params, "filter_radius": 0}) == 8.0


def test_alchemy_floor_fetches_the_texels_the_pass_fetches(make_pipeline, helmet):
    """The FETCH_ONLY floor sums what it fetched: the centre's stored normal and the z at
    each tap. That sum, rebuilt from the oracle's taps, matches: same taps, same formats."""
    params = Params({**scene_defaults(helmet.diagonal), "r": 0.25})
    pipe = make_pipeline(helmet, (96, 54), params)
    info = pipe.render(helmet_camera(helmet))
    steps = pipe.floor_steps()
    _, floor = steps["alchemy.ao"]
    floor()
    ao, spp, _ = pipe.alchemy.floor_targets()
    got = read_float(ao)[..., 0]
    pos = gl_rows(pipe.read_gbuffer()[0])
    want, ambiguous = oracle.alchemy_floor(
        pos, read_normal(pipe.gbuffer.normal), params, info.proj_scale, pipe.size[1] / 720
    )
    ok = ~ambiguous
    assert ok.mean() > 0.97
    sampled = read_float(spp)[..., 0] > 0
    assert sampled.mean() > 0.3
    np.testing.assert_allclose(got[ok], want[ok], rtol=1e-5, atol=1e-4)
    # and it takes as many taps as the pass
    np.testing.assert_array_equal(read_float(spp), read_float(pipe.alchemy.spp))


@pytest.mark.parametrize("normals", [False, True])
def test_filter_floor_fetches_the_texels_the_filter_fetches(make_pipeline, helmet, normals):
    params = Params({**scene_defaults(helmet.diagonal), "filter_normals": normals})
    pipe = make_pipeline(helmet, (96, 54), params)
    pipe.render(helmet_camera(helmet))
    _, floor = pipe.floor_steps()["alchemy.filter"]
    floor()
    tmp, out, _, _ = pipe.bilateral._floor
    enc = read_normal(pipe.gbuffer.normal)
    h = oracle.bilateral_floor_axis(read_float(pipe.alchemy.ao), enc, params, (1, 0))
    np.testing.assert_allclose(read_float(tmp)[..., 0], h, rtol=1e-5, atol=1e-4)
    h_az = np.stack([read_float(tmp)[..., 0], read_float(tmp)[..., 1]], -1)
    v = oracle.bilateral_floor_axis(h_az, enc, params, (0, 1))
    np.testing.assert_allclose(read_float(out)[..., 0], v, rtol=1e-5, atol=1e-3)


HELMET_ARGS = ["--size", "64x36", "--repeat", "1", "--algo", "alchemy"]


def test_bench_floor_prints_each_pass_against_its_floor(gl, capsys):
    assert cli.main(["bench", *HELMET_ARGS, "--floor"]) == 0
    out = capsys.readouterr().out
    assert "IO floor" in out
    for name in ("alchemy.ao", "alchemy.filter"):
        (line,) = [r for r in out.splitlines() if r.startswith(name) and r.rstrip().endswith("x")]
        assert float(line.split()[-1].rstrip("x")) > 0
    assert "words/px" in out


def test_bench_talk_table_prints_the_shipped_presets_beside_the_talk(gl, capsys):
    from app.commands.bench import TALK_TABLE, talk_presets

    assert [p.stem for p in talk_presets()] == list(TALK_TABLE)
    assert cli.main(["bench", *HELMET_ARGS, "--talk-table"]) == 0
    out = capsys.readouterr().out
    assert "The talk's table" in out
    rows = {
        r.split()[0]: r for r in out.splitlines() if r.split()[:1] and r.split()[0] in TALK_TABLE
    }
    assert set(rows) == set(TALK_TABLE)
    # samples/band, bands, the talk's words, filter width: e.g. the GTX 580 high column
    assert "4 [4]" in rows["geforce580-high"] and "[40]" in rows["geforce580-high"]
    assert "13 [13]" in rows["geforce580-high"] and " 17 " in rows["geforce580-high"]
    assert "3 [3]   1 [1]" in rows["xbox360"] and "[28]" in rows["xbox360"]


def test_bench_json_with_floor_and_talk_table(gl, capsys):
    argv = ["bench", *HELMET_ARGS, "--floor", "--talk-table", "--json"]
    assert cli.main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc["floor"]) == {"alchemy.ao", "alchemy.filter"}
    for f in doc["floor"].values():
        assert f["ratio"] == pytest.approx(f["median_ms"] / f["floor_median_ms"])
        assert 0 < f["floor_min_ms"] <= f["floor_median_ms"] <= f["floor_max_ms"]
    rows = {r["preset"]: r for r in doc["talk_table"]}
    high = rows["geforce580-high"]
    assert (high["samples_per_band"], high["bands"], high["filter_width"]) == (4, 3, 13)
    assert high["talk"]["io_words_per_pixel"] == 40 and high["io_words_full_lod"] == 17
    assert 0 < high["io_words_per_pixel"] <= 17
    assert (
        rows["geforce580-low"]["filter_width"]
        == 9
        == rows["geforce580-low"]["talk"]["filter_width"]
    )
    assert rows["xbox360"]["talk"]["ao_ms"] == 2.3
    for r in doc["talk_table"]:
        assert r["ao_ms"]["median_ms"] > 0 and r["filter_ms"]["median_ms"] > 0


def test_time_profiles_renders_each_profile_with_its_own_algorithms(make_pipeline):
    """Round-robin timing of points of different methods (benchmarks/run.py): each profile
    times its own passes only, one sample per round."""
    from app.analysis.bench import time_profiles

    scene, cam = flat_plane()
    pipe = make_pipeline(scene, SIZE, Params({**FULL}))
    profiles = [Params({**FULL, "s": 4}), Params({**FULL, "vo_samples": 8})]
    timed = time_profiles(pipe, cam, profiles, [("alchemy",), ("vo",)], repeat=3, warmup=1)
    names = [sorted(n for n in t.passes if n != "gbuffer") for t, _ in timed]
    assert names == [["alchemy.ao", "alchemy.filter"], ["vo.ao", "vo.filter"]]
    assert all(t.passes["gbuffer"].runs == 3 for t, _ in timed)
    with pytest.raises(ValueError, match="2 algorithm tuples for 1 profiles"):
        time_profiles(pipe, cam, profiles[:1], [("alchemy",), ("vo",)], repeat=1)
