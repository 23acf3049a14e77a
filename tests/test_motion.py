"""In motion (app/analysis/motion.py, app/analysis/reproject.py, app/camera_path.py): camera
paths, reprojection against its closed form, and the flicker and view-dependence figures on
paths whose answer is known. Tiny frames (96×54): the figures are per pixel pair, not per
image size."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from app import synthetic
from app.algorithms import ALGOS
from app.camera import Camera, proj_scale
from app.camera_path import PathError, cameras, parse_path, resolved_amount

SIZE = (96, 54)


@pytest.fixture(autouse=True)
def own_cache(tmp_path, monkeypatch):
    """Truths traced here go to a cache of the test's own."""
    monkeypatch.setenv("AOSTUDIO_CACHE", str(tmp_path / "cache"))


def motion_doc(make_pipeline, scene, cam, path, frames, rays=0, seeding="position", **values):
    from app.analysis import motion
    from app.params import layered

    params = layered(scene.diagonal, values)
    cams = cameras(parse_path(path), cam, frames, scene.bounds)
    pipe = make_pipeline(scene, SIZE, params)
    run = motion.run_motion(pipe, cams, ALGOS, rays=rays, keep=False, seeding=seeding)
    return run.summary()


# -- camera paths -------------------------------------------------------------------------------
def test_paths_start_at_the_camera_and_move_as_named():
    start = Camera((3.0, 2.0, 4.0), (0.0, 0.5, 0.0), fov_y=40.0)
    dist = np.linalg.norm(np.subtract(start.position, start.target))
    orbit = cameras(parse_path("orbit:20"), start, 5)
    assert orbit[0] == start and len(orbit) == 5
    for c in orbit:  # the eye stays at its distance and height, the target stays
        assert np.linalg.norm(np.subtract(c.position, c.target)) == pytest.approx(dist)
        assert c.position[1] == pytest.approx(2.0) and c.target == start.target
    a0 = math.atan2(start.position[0], start.position[2])
    a1 = math.atan2(orbit[-1].position[0], orbit[-1].position[2])
    assert math.degrees(a1 - a0) == pytest.approx(20.0)
    dolly = cameras(parse_path("dolly:1.5"), start, 4)
    moved = np.linalg.norm(np.subtract(dolly[-1].position, start.position))
    assert moved == pytest.approx(1.5)
    assert np.linalg.norm(np.subtract(dolly[-1].position, start.target)) == pytest.approx(
        dist - 1.5
    )
    pan = cameras(parse_path("pan:10"), start, 3)
    assert all(c.position == start.position for c in pan)
    f0 = np.subtract(start.target, start.position)
    f1 = np.subtract(pan[-1].target, pan[-1].position)
    angle = math.degrees(math.acos(np.dot(f0, f1) / np.linalg.norm(f0) / np.linalg.norm(f1)))
    # About +Y: the horizontal part of the view direction turns by 10°.
    assert angle == pytest.approx(10.0 * np.linalg.norm(f0[[0, 2]]) / np.linalg.norm(f0), abs=0.5)
    assert cameras(parse_path("static"), start, 3) == [start] * 3
    assert resolved_amount(parse_path("dolly"), start) == pytest.approx(0.25 * dist)


def test_path_files_and_bad_paths_say_what_to_fix(tmp_path):
    start = Camera((3.0, 2.0, 4.0), (0.0, 0.0, 0.0))
    f = tmp_path / "path.json"
    f.write_text(
        json.dumps(
            {
                "cameras": [
                    {"look_from": [3, 2, 4], "look_at": [0, 0, 0]},
                    {"look_from": [3, 2, 3], "look_at": [0, 0, 0], "fov": 30},
                ]
            }
        )
    )
    cams = cameras(parse_path(str(f)), start, 24)
    assert len(cams) == 2 and cams[1].fov_y == 30 and cams[0].fov_y == start.fov_y
    f.write_text('{"cameras": [{"look_from": [3, 2], "look_at": [0, 0, 0]}]}')
    with pytest.raises(PathError, match=r"cameras\[0\]\.look_from"):
        cameras(parse_path(str(f)), start, 24)
    for text, words in (
        ("spin", "must be orbit"),
        ("orbit:x", "not a number"),
        ("static:3", "no amount"),
    ):
        with pytest.raises(PathError, match=words):
            parse_path(text)
    with pytest.raises(PathError, match="reaches the target"):
        cameras(parse_path("dolly:100"), start, 4)
    with pytest.raises(PathError, match="--frames 0"):
        cameras(parse_path("orbit"), start, 0)


# -- reprojection -----------------------------------------------------------------------------
def wall_and_box():
    """A wall at z = −5 facing +z, a 1 m box 2.5–3.5 m in front of the eye."""
    wall = synthetic.quad([(-20, -20, -5), (20, -20, -5), (20, 20, -5), (-20, 20, -5)], "wall")
    box = synthetic.box((-0.5, -0.5, -3.5), (0.5, 0.5, -2.5), "box")
    return synthetic.make_scene([wall, box], "wall-and-box")


def test_reprojection_matches_the_closed_form_and_counts_what_it_drops(make_pipeline):
    from app.analysis import reproject

    scene = wall_and_box()
    dx = 0.3  # the camera slides sideways by dx: a point at depth D moves f·dx/D px
    before = Camera((0.0, 0.0, 0.0), (0.0, 0.0, -1.0), fov_y=50.0, near=0.5, far=50.0)
    after = Camera((dx, 0.0, 0.0), (dx, 0.0, -1.0), fov_y=50.0, near=0.5, far=50.0)
    pipe = make_pipeline(scene, SIZE)
    geo = {}
    for name, cam in (("before", before), ("after", after)):
        pipe.render(cam)
        pos, nrm = pipe.read_gbuffer(crop=True)
        geo[name] = reproject.frame_geometry(pos, nrm, cam)
    g1, g0 = geo["after"], geo["before"]
    m = reproject.match(g1.P[g1.mask], g1.N[g1.mask], g0)
    rows, cols = np.nonzero(g1.mask)
    seen = -(g1.P[g1.mask] @ after.view_matrix()[:3, :3].T + after.view_matrix()[:3, 3])[:, 2]
    # The closed form takes the scene's depths, not the G-buffer's: the wall at 5 m, the box's
    # front face (the only face this camera sees) at 2.5 m.
    depth = np.where(seen > 4.0, 5.0, 2.5)
    assert np.allclose(seen, depth, rtol=1e-4)
    shift = proj_scale(50.0, SIZE[1]) * dx / depth
    closed_x, closed_y = cols + shift, rows.astype(float)
    on = m.valid
    assert on.mean() > 0.8
    assert np.max(np.abs(m.x[on] - closed_x[on])) < 0.5
    assert np.max(np.abs(m.y[on] - closed_y[on])) < 0.5
    # Off screen: the wall's pixels whose closed-form position leaves the frame on the right.
    wall = depth > 4.9
    expected_off = int(np.sum(wall & (closed_x > SIZE[0] - 0.5)))
    assert expected_off > 0
    assert abs(int(m.off_screen.sum()) - expected_off) <= SIZE[1]  # one column of rounding
    # Disoccluded: wall pixels that the box hid in the frame before.
    box_before = np.zeros(g0.mask.shape, bool)
    box_before[g0.mask] = g0.P[g0.mask][:, 2] > -3.6
    xi = np.clip(np.round(closed_x).astype(int), 0, SIZE[0] - 1)
    hidden = wall & ~m.off_screen & box_before[rows, xi]
    assert hidden.sum() > 10
    dis = m.disoccluded
    assert dis.sum() > 0.8 * hidden.sum()
    assert np.mean(hidden[dis]) > 0.8  # what it drops is what the box hid
    c = m.counts()
    assert c["points"] == c["covisible"] + c["off_screen"] + c["disoccluded"]
    # A camera that does not move maps every pixel onto itself, exactly.
    same = reproject.match(g0.P[g0.mask], g0.N[g0.mask], g0)
    assert same.valid.all()
    assert np.array_equal(same.sample(g0.P[..., 2])[:10], g0.P[g0.mask][:10, 2])


# -- the figures on known paths -------------------------------------------------------------------
def test_a_static_path_reads_zero_flicker_and_view_dependence(make_pipeline):
    scene, cam = synthetic.wall_on_floor()
    doc = motion_doc(make_pipeline, scene, cam, "static", 3, rays=4)
    for algo in ALGOS:
        m = doc["methods"][algo]
        assert m["flicker"]["rms"] == 0.0 and m["flicker"]["p99"] == 0.0, algo
        assert m["raw_flicker"]["rms"] == 0.0, algo
        assert m["view_dependence"]["rms"] == 0.0 and m["view_dependence"]["p99"] == 0.0, algo
        assert m["covisible_fraction"] == 1.0
        assert len(m["rmse_per_frame"]) == 3 and len(set(m["rmse_per_frame"])) == 1
    assert doc["truth"]["flicker"]["rms"] == 0.0


# Flicker of A = 1 on an open plane, approached by a dolly: every method gives 1 on a plane.
PLANE_FLICKER = 1e-4


def test_an_open_plane_along_a_dolly_stays_steady(make_pipeline):
    scene, cam = synthetic.flat_plane()
    doc = motion_doc(make_pipeline, scene, cam, "dolly:1", 4)
    assert doc["reprojection"]["covisible_fraction"] > 0.9
    for algo in ALGOS:
        f = doc["methods"][algo]["flicker"]
        assert f["count"] > 0 and f["rms"] < PLANE_FLICKER and f["p99"] < PLANE_FLICKER, algo


def test_a_pattern_turned_every_frame_flickers_more_than_the_fixed_one(make_pipeline):
    scene, cam = synthetic.wall_on_floor()
    # Still: the fixed pattern is 0; the turning one is not (no temporal resolve here).
    still = motion_doc(make_pipeline, scene, cam, "static", 3, noise="rotated")
    # A slow orbit (0.5° a frame): the fixed pattern stays nearly put on the surface.
    fixed = motion_doc(make_pipeline, scene, cam, "orbit:1", 3)
    turned = motion_doc(make_pipeline, scene, cam, "orbit:1", 3, noise="rotated")
    for algo in ALGOS:
        assert still["methods"][algo]["raw_flicker"]["rms"] > 1e-3, algo
        assert still["methods"][algo]["view_dependence"]["rms"] > 1e-3, algo
        f, t = fixed["methods"][algo], turned["methods"][algo]
        assert t["raw_flicker"]["rms"] > 1.2 * f["raw_flicker"]["rms"], algo
        assert t["flicker"]["rms"] > f["flicker"]["rms"], algo


# The world truth's own flicker, 32 rays per pixel, 5° a frame about a wall-floor crease at
# 96×54 (measured 0.014; its per-pixel standard error is larger): below TRUTH_FLICKER.
TRUTH_RAYS = 32
TRUTH_FLICKER = 0.025


def test_the_truths_own_flicker_is_small(make_pipeline):
    scene, cam = synthetic.wall_on_floor()
    doc = motion_doc(make_pipeline, scene, cam, "orbit:10", 3, rays=TRUTH_RAYS)
    truth = doc["truth"]
    assert truth["rays"] == TRUTH_RAYS and truth["seeding"] == "position"
    for falloff, t in truth["by_falloff"].items():
        assert 0 < t["flicker"]["rms"] < TRUTH_FLICKER, falloff
    for algo in ALGOS:
        m = doc["methods"][algo]
        assert len(m["rmse_per_frame"]) == 3 and all(0 < e < 0.5 for e in m["rmse_per_frame"])


def test_truth_rays_seeded_by_position_follow_the_surface():
    from app.analysis.reference import position_shifts

    P = np.array([[0.10, 0.20, 0.30], [0.11, 0.21, 0.31], [0.90, 0.20, 0.30]])
    s = position_shifts(P, 0.25)
    assert np.array_equal(s[0], s[1])  # one cell, one set of rays
    assert not np.array_equal(s[0], s[2])
    assert np.all((s >= 0) & (s < 1))
    assert np.array_equal(position_shifts(P + 0.01, 0.25)[0], s[0])  # the same point again


def test_motion_command_writes_its_three_outputs(tmp_path):
    from app.cli import main

    out = tmp_path / "m"
    rc = main(
        ["motion", "--path", "static", "--frames", "2", "--size", "48x27", "--rays", "2"]
        + ["--algo", ",".join(ALGOS), "--out", str(out)]
    )
    assert rc == 0
    doc = json.loads((out / "motion.json").read_text())
    assert doc["frames"] == 2 and doc["path"]["kind"] == "static"
    for algo in ALGOS:
        m = doc["methods"][algo]
        assert {"flicker", "view_dependence", "rmse_per_frame", "covisible_fraction"} <= set(m)
        assert set(m["flicker"]) >= {"rms", "p99"} and m["flicker"]["rms"] == 0.0
    assert set(doc["truth"]["flicker"]) >= {"rms", "p99"}
    from PIL import Image

    with Image.open(out / "motion_anim.png") as im:
        assert im.n_frames == 2
    assert (out / "motion.png").stat().st_size > 0
    assert main(["motion", "--path", "static", "--frames", "2", "--out", str(out)]) != 0


# -- flicker as part of the trade: sweep --metric flicker, tune --max-flicker -------------------
def test_sweep_ranks_settings_by_their_flicker(ctx, programs, tmp_path):
    from app.analysis import sweep
    from app.params import layered

    scene, cam = synthetic.wall_on_floor()
    res = sweep.run_sweep(
        ctx,
        scene,
        cam,
        SIZE,
        layered(scene.diagonal),
        ("alchemy",),
        {"filter_radius": [0, 6]},
        rays=4,
        calibrate=False,
        rounds=1,
        metric="flicker",
        timer=lambda algo, p: 1.0 + p.filter_radius,  # a cost model: tests never time
        programs=programs,
        progress=False,
        say=lambda *_: None,
    )
    by_r = {p.settings["filter_radius"]: p for p in res.points}
    # The filter averages the per-pixel pattern, so the wide one flickers less.
    assert 0 < by_r[6].error("flicker") < 0.7 * by_r[0].error("flicker")
    assert by_r[0].front and by_r[6].front  # cheaper vs steadier: both on the front
    paths = sweep.write_outputs(res, tmp_path)
    text = paths["csv"].read_text()
    assert "flicker_rms" in text.splitlines()[0]
    back = sweep.points_from_json(json.loads(paths["json"].read_text()))
    assert [p.error("flicker") for p in back] == pytest.approx(
        [p.error("flicker") for p in res.points]
    )


def test_tune_meets_a_flicker_limit_beside_its_target(ctx, programs):
    from app.analysis import tune
    from app.params import layered

    scene, cam = synthetic.wall_on_floor()
    base = layered(scene.diagonal)
    space = {"s": (3, 12), "filter_radius": (0, 6), "max_bands": (1,), "ao_scale": (1.0,)}

    def cost(p):
        return 0.5 * p.s + 1.0 * p.filter_radius

    def run(**kw):
        return tune.tune(
            ctx,
            scene,
            cam,
            SIZE,
            base,
            views=1,
            space=space,
            rays=4,
            rounds=1,
            refine_k=False,
            programs=programs,
            timer=cost,
            say=lambda *_: None,
            target_error=1.0,  # every setting meets it: the flicker limit decides
            **kw,
        )

    free = run()
    assert free.shipped.evaluation.settings == {
        "s": 3,
        "filter_radius": 0,
        "max_bands": 1,
        "ao_scale": 1.0,
    }
    assert math.isnan(free.shipped.flicker)
    ev = tune.Evaluator(
        ctx,
        scene,
        SIZE,
        base,
        "alchemy",
        [cam],
        rays=4,
        programs=programs,
        timer=cost,
        max_flicker=1.0,
    )
    try:
        flick = {
            (s, r): ev({"s": s, "filter_radius": r, "max_bands": 1, "ao_scale": 1.0}).flicker
            for s in (3, 12)
            for r in (0, 6)
        }
    finally:
        ev.release()
    limit = (min(flick.values()) + flick[(3, 0)]) / 2
    steady = {k: f for k, f in flick.items() if f <= limit}
    assert (3, 0) not in steady and steady
    res = run(max_flicker=limit)
    got = res.shipped.evaluation.settings
    assert res.shipped.met and res.shipped.flicker <= limit
    assert (got["s"], got["filter_radius"]) == min(
        steady, key=lambda k: cost(base.replace(s=k[0], filter_radius=k[1]))
    )
    assert res.fitted.flicker <= limit or not res.fitted.met


def test_a_run_steps_one_frame_at_a_time_and_shows_its_latest_flicker(make_pipeline):
    """What a GUI needs: one frame per call, the latest pair's |ΔA| map, stop at any frame."""
    from app.analysis import motion

    scene, cam = synthetic.wall_on_floor()
    cams = cameras(parse_path("orbit:4"), cam, 3, scene.bounds)
    run = motion.MotionRun(make_pipeline(scene, SIZE), cams, ALGOS, rays=0, keep=False)
    run.step()
    assert run.frames_done == 1 and not run.done and run.flicker_map(ALGOS[0]) is None
    run.step()
    heat, covis = run.flicker_map(ALGOS[0])
    assert heat.shape == (SIZE[1], SIZE[0]) and covis.mean() > 0.5
    assert np.all(heat[~covis] == 0) and heat[covis].max() > 0
    rms = math.sqrt(float(np.mean(heat[covis] ** 2)))
    assert rms == pytest.approx(run.summary()["methods"][ALGOS[0]]["flicker"]["rms"])
    img = motion.flicker_image(heat, covis)
    assert img.shape[0] == SIZE[1] and img.shape[1] > SIZE[0]  # the key beside it
