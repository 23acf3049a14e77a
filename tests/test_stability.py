"""Numerical stability at the extremes: the matrix in CI, the fixes it needed, the
table's notices, the report command, and property tests on the oracles and the table."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import oracle_vo_hbao
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from app import DEFAULT_SCENE, ROOT, algorithms, cli
from app import params as P
from app.analysis import stability as S
from app.analysis.stability import cases as stability_cases
from app.camera import Camera, perspective
from app.commands.stability import summary_line
from app.derived import band_sample_counts
from app.frontend import resolve_camera
from app.params import TABLE, Params, notices, scene_defaults
from app.passes import alchemy as alchemy_pass
from app.passes import bilateral as bilateral_pass
from app.passes import hbao as hbao_pass
from app.passes import vo as vo_pass
from app.passes.gbuffer import proj_info
from app.scene import load_scene
from app.synthetic import box, flat_plane, make_scene, quad

import oracle

CI_SIZE = (128, 72)  # guard band 2 px
CI_LARGE = (1024, 1024)
ALGOS = algorithms.ALGOS


# --- the matrix, every case for every algorithm ---------------------------------------------


@pytest.fixture(scope="module")
def matrix(gl):
    ctx, programs = gl
    scene = load_scene(DEFAULT_SCENE)
    camera = scene.default_camera(CI_SIZE[0] / CI_SIZE[1])
    inputs = S.Inputs(scene, camera, Params(scene_defaults(scene.diagonal)), CI_SIZE, CI_LARGE)
    with ctx:
        assert ctx.error == "GL_NO_ERROR"
        results = S.run_matrix(ctx, inputs, programs=programs)
        assert ctx.error == "GL_NO_ERROR"
    return {(r.case, r.algo): r for r in results}


JOBS = [(c.name, a) for c in S.CASES for a in ALGOS if c.algos is None or a in c.algos]


@pytest.mark.parametrize("case,algo", JOBS, ids=[f"{c}-{a}" for c, a in JOBS])
def test_matrix_case(matrix, case, algo):
    r = matrix[(case, algo)]
    assert r.verdict == "pass", f"{case} ({algo}): {r.verdict}: {r.measured} {r.error}"
    assert r.nonfinite == 0 and r.gbuffer_nonfinite == 0 and r.out_of_range == 0
    assert 0.0 <= r.a_min <= r.a_max <= 1.0


def test_every_issue_case_is_in_the_matrix():
    groups = {c.group for c in S.CASES}
    assert {"depth", "clip", "radius", "estimator", "samples", "view", "geometry", "target"} <= (
        groups
    )
    names = " ".join(S.BY_NAME)
    for word in (
        "d16",
        "d24",
        "d32f",
        "near 1e-4",
        "near 1 m",
        "far 10 m",
        "far 1e5",
        "far ∞",
        "ε = 0",
        "ε = 1e-12",
        "β = 0",
        "β = 1",
        "σ = 0",
        "σ = 1, 10, 100",
        "k = 0.01",
        "s = 1",
        "s = max",
        "touching the near plane",
        "grazing",
        "inside geometry",
        "NaN",
        "empty scene",
        "1×1",
        "large target",
        "tilting",
    ):
        assert word in names, word


def test_the_talks_bias_slide_is_reproduced(matrix):
    """16-bit depth, game-like near plane: β = 0 darkens a flat plane, β = 1e-4 does not."""
    dark = matrix[("plane d16, β = 0", "alchemy")]
    clean = matrix[("plane d16, β = 1e-4", "alchemy")]
    assert dark.plane_error > 0.01 and dark.value > 5e-4
    assert clean.plane_error <= S.PLANE_TOL


def test_alchemy_is_more_consistent_with_angle_than_vo(matrix):
    """The talk's "more consistent intensity with angle" (vs Volumetric Obscurance)."""
    case = "crease, camera tilting 10°..70°"
    if "vo" not in ALGOS:
        pytest.skip("no VO in this pipeline")
    a, v = matrix[(case, "alchemy")].value, matrix[(case, "vo")].value
    assert a < v, f"crease spread: Alchemy {a:.3f}, VO {v:.3f}"


# --- the runner reports what it sees --------------------------------------------------------


def _frame(a: np.ndarray, plane=False) -> S.Frame:
    h, w = a.shape
    pos = np.zeros((h, w, 4), np.float32)
    pos[..., 2], pos[..., 3] = -1.0, 1.0
    scene, cam = flat_plane()
    setup = S.Setup(scene, cam, Params(), (w, h), plane=plane)
    return S.Frame(setup, a, a, a, a, pos, pos, pos, np.zeros_like(a), np.eye(4), 1.0, 0)


def test_measure_counts_nan_inf_and_out_of_range_pixels():
    a = np.ones((4, 5), np.float32)
    a[0, 0], a[1, 1], a[2, 2], a[3, 3] = np.nan, np.inf, -0.5, 0.25
    res = S.Result("x", "g", "alchemy", "", "pass")
    S.measure(res, [_frame(a, plane=True)])
    assert res.nonfinite == 2 * 2  # raw and filtered
    assert res.out_of_range == 2
    assert res.a_min == -0.5 and res.a_max == 1.0
    assert res.plane_error == pytest.approx(1.5)


def test_a_broken_expectation_or_a_crash_is_a_failure(gl):
    ctx, programs = gl
    scene, cam = flat_plane()

    def setups(inputs, algo):
        return [S.Setup(scene, cam, Params({"r": 0.5}), (32, 18), plane=True)]

    never = S.Case("never", "test", "impossible", setups, lambda f, a, i: S.Outcome(False, "no"))
    crash = S.Case("crash", "test", "raises", lambda i, a: [][0])
    inputs = S.Inputs(scene, cam, Params(), (32, 18))
    with ctx:
        out = S.run_matrix(ctx, inputs, [never, crash], ("alchemy",), programs=programs)
    assert [r.verdict for r in out] == ["FAIL", "error"]
    assert "IndexError" in out[1].error


def test_an_expectation_that_cannot_apply_never_hides_nan(gl):
    """n/a excuses the case's own expectation only: NaN/Inf in what the AO read still fails."""
    ctx, programs = gl
    scene, cam = flat_plane()
    case = S.Case(
        "n/a but poisoned",
        "test",
        "cannot apply",
        lambda i, a: [stability_cases._poisoned(i, a)],
        lambda f, a, i: S.not_applicable("nothing to measure"),
    )
    with ctx:
        (r,) = S.run_matrix(ctx, S.Inputs(scene, cam, Params(), (32, 18)), [case], ("alchemy",))
    assert r.verdict == "FAIL" and r.gbuffer_nonfinite > 0
    assert "NaN/Inf G-buffer values" in r.measured


# --- checks that cannot apply to a scene say n/a and why -------------------------------------

NA_SIZE = (48, 27)


def plane_200m():
    """A 200 m floor seen whole by the fitted camera, as `aostudio stability` frames a scene
    with no camera: nothing reaches the frame edge, and the near plane lies about 118 m out."""
    s = 100.0
    floor = quad([(-s, 0, s), (s, 0, s), (s, 0, -s), (-s, 0, -s)], "floor")
    scene = make_scene([floor], "plane-200m")
    return scene, resolve_camera(scene, NA_SIZE)


def test_checks_that_cannot_apply_to_a_200_m_plane_say_na_and_why(gl):
    """The tester's 200 m plane: 'edge bias +nan' and 'no geometry in common' were FAILs."""
    ctx, programs = gl
    scene, cam = plane_200m()
    assert cam.near > 10.0  # "far 10 m" then leaves no view at all
    inputs = S.Inputs(scene, cam, Params(scene_defaults(scene.diagonal)), NA_SIZE)
    cases = [S.BY_NAME[n] for n in ("screen edge, guard band", "far 10 m", "plane z32f")]
    with ctx:
        out = S.run_matrix(ctx, inputs, cases, ALGOS, programs=programs)
    by = {(r.case, r.algo): r for r in out}
    for algo in ALGOS:
        edge, far, plane = (by[(c.name, algo)] for c in cases)
        assert edge.verdict == "n/a", edge.measured
        assert "never reaches the frame edge" in edge.measured
        assert far.verdict == "n/a" and "not in front of the far plane" in far.measured
        for r in (edge, far):
            assert "nan" not in r.measured.lower() and r.value is None
            assert r.nonfinite == 0 and 0.0 <= r.a_min <= r.a_max <= 1.0  # still checked
        assert plane.verdict == "pass"  # a check that applies still runs
    counts = S.summary(out)
    assert counts == {"pass": len(ALGOS), "n/a": 2 * len(ALGOS), "FAIL": 0, "error": 0}
    n = len(out)
    assert (
        summary_line(out) == f"{n} checks: {len(ALGOS)} pass, {2 * len(ALGOS)} n/a, 0 FAIL, 0 error"
    )


def test_a_clip_plane_that_cuts_every_pixel_away_is_na(gl):
    """near 1 m in front of an object 0.3 m from the camera: nothing left to compare."""
    ctx, programs = gl
    scene = make_scene([box((-0.05, 0, -0.05), (0.05, 0.1, 0.05))], "small box")
    cam = Camera((0.2, 0.2, 0.2), (0.0, 0.05, 0.0), fov_y=50.0, near=0.01, far=5.0)
    inputs = S.Inputs(scene, cam, Params(scene_defaults(scene.diagonal)), NA_SIZE)
    with ctx:
        (r,) = S.run_matrix(ctx, inputs, [S.BY_NAME["near 1 m"]], ("alchemy",), programs=programs)
    assert r.verdict == "n/a"
    assert r.measured.startswith("no geometry in view between near 1 m and far 5 m")


def _edge_case(geometry, bias_guard, bias_none, guard_band=20.0):
    """edge_bias() on frames [default guard, none, reference]: A = 0.8 on the reference, and
    the other two lighter by the given bias everywhere."""
    h, w = geometry.shape
    pos = np.zeros((h, w, 4), np.float32)
    pos[..., 2] = -1.0
    pos[..., 3] = geometry
    scene, cam = flat_plane()
    frames = []
    for bias in (bias_guard, bias_none, 0.0):
        setup = S.Setup(scene, cam, Params({"guard_band": guard_band}), (w, h))
        a = np.full((h, w), 0.8 + bias, np.float32)
        frames.append(S.Frame(setup, a, a, a, a, pos, pos, pos, a * 0, np.eye(4), 1.0, 0))
    return S.edge_bias()(frames, "alchemy", None)


def test_the_edge_check_applies_only_where_geometry_reaches_the_frame_edge():
    h, w = 36, 64
    inside = np.zeros((h, w), bool)
    inside[3:-3, 3:-3] = True  # in the edge strip, but never on the border
    out = _edge_case(inside, 0.0, 0.0)
    assert not out.applies and "never reaches the frame edge (0 of 196 border px" in out.measured
    touching = np.ones((h, w), bool)
    # The guard band removes most of a visible edge bias: pass.
    out = _edge_case(touching, 0.02, 0.05)
    assert out.applies and out.ok and out.value == pytest.approx(0.02, abs=1e-6)
    # It makes a visible bias worse: FAIL.
    assert not _edge_case(touching, 0.05, 0.03).ok
    # Too light at the edge even with the guard band: FAIL.
    assert not _edge_case(touching, 0.07, 0.1).ok
    # Without a guard band the edge is within the noise: nothing to remove, no order asked.
    out = _edge_case(touching, 0.004, 0.002)
    assert out.ok and "noise" in out.measured
    # With no guard band in the scene's parameters there is nothing to compare.
    assert not _edge_case(touching, 0.0, 0.0, guard_band=0.0).applies


# --- the shader fixes the matrix needed -----------------------------------------------------


def test_depth_reconstruction_is_finite_with_a_tiny_near_and_a_huge_far(make_pipeline):
    """lib/depth.glsl: f − d(f − n) is 0 in float32 at d = 1 when n ≪ f (z = −inf); the
    rewritten f(1 − d) + d·n stays ≥ n. A 16-bit depth rounds distant points to d = 1."""
    scene, cam = flat_plane()
    cam = dataclasses.replace(cam, near=1e-4, far=1e5)
    pipe = make_pipeline(scene, (160, 90), Params({"r": 0.5, "depth": "d16"}))
    pipe.render(cam)
    pos, nrm = pipe.read_gbuffer()
    geo = pos[..., 3] != 0
    assert geo.mean() > 0.3
    assert np.isfinite(pos).all() and np.isfinite(nrm).all()
    # The points that rounded to d = 1 sit on the far plane, not at infinity.
    assert (-pos[..., 2][geo]).max() == pytest.approx(1e5, rel=1e-3)


@pytest.mark.parametrize("size", [(1, 1), (1, 3), (3, 1), (2, 2)])
def test_face_normals_face_the_camera_on_tiny_targets(make_pipeline, size):
    """gbuffer.frag: on a 1-px target llvmpipe's derivatives turned the face normal away from
    the eye, and VO read the plane's A as 0.43 instead of 1."""
    scene, cam = flat_plane()
    pipe = make_pipeline(scene, size, Params({"r": 0.5, "vo_R": 0.5, "guard_band": 0}))
    pipe.render(cam, algos=ALGOS)
    pos, nrm = pipe.read_gbuffer()
    geo = pos[..., 3] != 0
    assert geo.any()
    facing = np.sum(nrm[..., :3] * -pos[..., :3], axis=-1)
    assert (facing[geo] > 0).all()
    world_n = nrm[..., :3][geo] @ np.linalg.inv(pipe.frame.view)[:3, :3].T
    # The G-buffer keeps n̂ octahedral in two 16-bit floats: about 1e-4 of quantisation.
    np.testing.assert_allclose(world_n, np.tile([0, 1, 0], (geo.sum(), 1)), atol=1e-4)
    for algo in ALGOS:
        np.testing.assert_array_equal(pipe.read_ao("raw", algo=algo), 1.0)


def test_filter_skips_nan_and_inf_in_the_gbuffer(make_pipeline):
    """bilateral.frag: a centre or tap whose z is NaN/Inf counts as sky, and weights are
    written NaN-safe, so poisoned G-buffer texels never reach the filtered output."""
    scene, cam = flat_plane()
    pipe = make_pipeline(scene, (96, 54), Params({"r": 0.5, "edge_sharpness": 0.0}))
    original = pipe.gbuffer.run

    def run(*args, **kw):
        original(*args, **kw)
        S.poison_gbuffer(pipe.gbuffer)

    pipe.gbuffer.run = run
    pipe.render(cam)
    for which in ("raw", "filtered"):
        a = pipe.read_ao(which, crop=False)
        assert np.isfinite(a).all() and a.min() >= 0 and a.max() <= 1, which


def _mean_a(make_pipeline, scene, size, params, algo):
    cam = resolve_camera(scene, size)
    pipe = make_pipeline(scene, size, params)
    pipe.render(cam, algos=(algo,))
    pos, _ = pipe.read_gbuffer(crop=True)
    return float(pipe.read_ao("filtered", algo=algo)[pos[..., 3] != 0].mean())


def test_hbao_at_half_resolution_is_hbao_at_half_the_pixels(make_pipeline):
    """Why "scene, AO at half resolution" runs HBAO at >= 640x360 (HALF_RES_SIZE): at 320x180
    half-resolution HBAO is lighter than full resolution by more than the case's 0.02, yet
    within 0.015 of full-resolution HBAO at 160x90. The upsampler is not at fault: HBAO's
    whole-pixel steps change with the pixel size."""
    scene = load_scene(ROOT / "assets" / "scenes" / "JapaneseTemple" / "JapaneseTemple.glb")
    p = Params(scene_defaults(scene.diagonal))
    full = _mean_a(make_pipeline, scene, (320, 180), p, "hbao")
    half = _mean_a(make_pipeline, scene, (320, 180), p.replace(ao_scale=0.5), "hbao")
    small = _mean_a(make_pipeline, scene, (160, 90), p, "hbao")
    assert half - full > 0.03, (half, full)
    assert abs(half - small) < 0.015, (half, small)
    assert S.HALF_RES_SIZE["hbao"][1] >= 360


# --- the table's notices --------------------------------------------------------------------


def test_notices_warn_of_16_bit_self_shadowing_and_stay_quiet_otherwise():
    p = Params({"r": 0.5, "depth": "d16"})
    # The talk's setting (measured exact in the matrix): nothing to say.
    assert notices(p, near=0.5, far=200.0, fov_y=50.0) == []
    # A 5 cm near plane (measured: up to 0.35 darker) gets a notice naming a fix.
    (text,) = notices(p, near=0.05, far=200.0, fov_y=50.0)
    assert "depth=d16" in text and "near >=" in text and "depth=d24" in text
    # β below the talk's 1e-4 at 16 bits is flagged even without a camera.
    assert any("below the talk's 1e-4" in n for n in notices(p.replace(beta=0.0)))
    # Linear float z needs no bias; 24-bit depth with a normal near plane is fine.
    assert notices(p.replace(depth="z32f"), near=1e-4, far=math.inf, fov_y=50.0) == []
    assert notices(p.replace(depth="d24"), near=0.01, far=1e5, fov_y=50.0) == []
    assert notices(p.replace(depth="d24"), near=1e-4, far=1e5, fov_y=50.0)


def test_the_notices_predict_what_the_gpu_does(make_pipeline):
    """Below the predicted safe distance the plane darkens; above it, it is exact."""
    scene, cam = flat_plane()
    for near, warned in ((0.05, True), (0.5, False)):
        c = dataclasses.replace(cam, near=near, far=200.0)
        params = Params({"r": 0.5, "depth": "d16"})
        assert bool(notices(params, c.near, c.far, c.fov_y)) == warned
        pipe = make_pipeline(scene, (320, 180), params)
        pipe.render(c)
        pos, _ = pipe.read_gbuffer(crop=True)
        err = float((1 - pipe.read_ao("raw"))[pos[..., 3] != 0].max())
        assert (err > 0.01) == warned, (near, err)


SMALL_R = 0.0476  # Ingenuity's scene radius: 3 % of its 1.59 m diagonal


def test_notices_see_relief_on_a_small_object_with_a_tiny_near_plane():
    """d24 and d32f at near 1e-4 m on a 1.6 m object 2.2 m away: the flat-plane rule alone
    (no depth) is silent, and the tester measured mean |ΔA| 0.033 (d24) and 0.019 (d32f, far
    ∞) there; told how far the geometry reaches, the table warns."""
    p = Params({"r": SMALL_R, "depth": "d24"})
    view = {"near": 1e-4, "far": 4.36, "fov_y": 45.0}
    assert notices(p, **view) == []
    (text,) = notices(p, **view, depth=2.2)
    assert text.startswith("depth=d24 with near = 0.0001 m") and "relief" in text
    assert "near >=" in text and "beta >=" in text and "depth=z32f" in text
    (text,) = notices(p.replace(depth="d32f"), near=1e-4, far=math.inf, fov_y=45.0, depth=2.2)
    assert text.startswith("depth=d32f") and "relief" in text
    # Each fix it names silences it.
    near_fix = float(text.split("near >= ")[1].split(" m")[0])
    beta_fix = float(text.split("beta >= ")[1].split(" ")[0])
    d32f = p.replace(depth="d32f")
    assert notices(d32f, near=near_fix * 1.01, far=math.inf, fov_y=45.0, depth=2.2) == []
    assert notices(d32f.replace(beta=beta_fix * 1.01), near=1e-4, far=math.inf, depth=2.2) == []
    assert notices(p.replace(depth="z32f"), **view, depth=2.2) == []
    # The file's own near plane (0.66 m) and a 1 cm one are fine at 24 bits.
    assert notices(p, near=0.66, far=4.36, fov_y=45.0, depth=2.2) == []
    assert notices(p, near=0.01, far=4.36, fov_y=45.0, depth=2.2) == []


def test_the_relief_notice_covers_the_small_object_in_the_matrix(gl):
    """The matrix passes its own view depth to the table: on Ingenuity the two tiny-near cases
    that failed with no notice pass because the notice was given, and the output does differ
    from linear z there."""
    ctx, programs = gl
    scene = load_scene(ROOT / "assets" / "scenes" / "Ingenuity" / "Ingenuity.glb")
    cam = resolve_camera(scene, CI_SIZE)
    inputs = S.Inputs(scene, cam, Params(scene_defaults(scene.diagonal)), CI_SIZE)
    cases = [S.BY_NAME["near 1e-4 m"], S.BY_NAME["near 1e-4, far ∞, d32f"]]
    with ctx:
        out = S.run_matrix(ctx, inputs, cases, ("alchemy",), programs=programs)
    for r in out:
        assert r.verdict == "pass", r.measured
        assert len(r.notices) == 1 and "relief" in r.notices[0], r.notices
        assert r.value > 1e-3  # d24/d32f at near 1e-4 m really moves A
    # Without the view's depth the table would have said nothing on the finite-far case.
    d24 = inputs.params.replace(depth="d24")
    assert notices(d24, near=1e-4, far=cam.far, fov_y=cam.fov_y) == []


def test_render_prints_the_notices(gl, tmp_path, capsys):
    out = tmp_path / "a.npy"
    code = cli.main(["render", "--size", "32x18", "--set", "depth=d16", "--out", str(out)])
    assert code == 0
    stdout = capsys.readouterr().out
    assert "notice: depth=d16 with near = 0.1 m" in stdout


# --- the report command ---------------------------------------------------------------------


def test_stability_command_writes_a_report(gl, tmp_path, capsys):
    out = tmp_path / "stab"
    argv = [
        "stability",
        "--size",
        "48x27",
        "--large",
        "none",
        "--only",
        "plane z32f",
        "--only",
        "empty scene",
        "--only",
        "radius 1e3",
        "--out",
        str(out),
    ]
    code = cli.main(argv)
    stdout = capsys.readouterr().out
    assert code == 0, stdout
    md = (out / "report.md").read_text()
    assert "| plane z32f | alchemy | pass |" in md
    assert md.count("](thumbs/") == len(list((out / "thumbs").glob("*.png"))) > 3
    assert (out / "report.html").read_text().count("<tr>") > 3
    assert (out / "overview.png").stat().st_size > 0
    assert "checks:" in stdout and "0 FAIL" in stdout


def test_stability_command_exits_1_when_a_case_fails(gl, tmp_path, capsys, monkeypatch):
    bad = dataclasses.replace(
        S.BY_NAME["empty scene"], name="empty scene, wrong", check=S.all_equal(0.5)
    )
    monkeypatch.setattr(S, "CASES", (bad,))
    code = cli.main(
        [
            "stability",
            "--size",
            "32x18",
            "--large",
            "none",
            "--algos",
            "alchemy",
            "--out",
            str(tmp_path),
        ]
    )
    assert code == 1
    md = (tmp_path / "report.md").read_text()
    assert "## Failures" in md and "**FAIL**" in md
    capsys.readouterr()


def test_stability_command_counts_na_apart_and_exits_0(gl, tmp_path, capsys, monkeypatch):
    never = S.Case(
        "needs something",
        "test",
        "cannot apply here",
        S.BY_NAME["empty scene"].setups,
        lambda f, a, i: S.not_applicable("the view lacks it"),
    )
    monkeypatch.setattr(S, "CASES", (never, S.BY_NAME["empty scene"]))
    argv = ["stability", "--size", "32x18", "--large", "none", "--algos", "alchemy"]
    code = cli.main([*argv, "--out", str(tmp_path)])
    stdout = capsys.readouterr().out
    assert code == 0, stdout
    assert "2 checks: 1 pass, 1 n/a, 0 FAIL, 0 error" in stdout
    md = (tmp_path / "report.md").read_text()
    assert "## Failures" not in md
    assert "## Not applicable to this scene" in md and "*needs something* (alchemy): the view" in md
    assert "| needs something | alchemy | n/a |" in md
    assert '<td class="na">n/a</td>' in (tmp_path / "report.html").read_text()


# --- property tests: the oracles and the parameter table ------------------------------------


def _value(p):
    if p.type is bool:
        return st.booleans()
    if p.type is str:
        return st.sampled_from(p.choices)
    if p.type is int:
        return st.integers(int(p.lo), int(p.hi))
    lo, hi = p.lo, p.hi
    if p.lo_open or (p.log and lo == 0):
        # Log-uniform over the whole range, down to 1e-30 of the top, and the ends themselves.
        lo_pos = max(lo, hi * 1e-30) if lo == 0 else lo
        log = st.floats(math.log10(lo_pos), math.log10(hi)).map(lambda e: 10.0**e)
        ends = [hi] if p.lo_open else [lo, hi]
        return st.one_of(st.sampled_from(ends), log.map(lambda v: min(max(v, lo_pos), hi)))
    return st.one_of(st.sampled_from([lo, hi]), st.floats(lo, hi))


@st.composite
def any_params(draw) -> Params:
    """Any in-range value of every table entry (ends included), made consistent."""
    values = {p.name: draw(_value(p)) for p in TABLE}
    values["max_bands"] = min(values["max_bands"], values["s"])
    values["vo_samples"] -= values["vo_samples"] % 2
    if "ao_scale" in values:  # only the scales the pipeline offers
        values["ao_scale"] = draw(st.sampled_from(P.AO_SCALES))
    try:
        return Params(values)
    except P.ParamError:  # a cross-field rule added to the table after this test was written
        assume(False)


def _f32_finite(values) -> bool:
    for v in values.values():
        with np.errstate(over="ignore"):
            a = np.asarray(v, dtype=np.float64).astype(np.float32)
        if not np.isfinite(a).all():
            return False
    return True


@settings(max_examples=300, deadline=None)
@given(any_params(), st.floats(1.0, 1e4), st.integers(1, 4096))
def test_every_uniform_is_finite_in_float32_for_any_in_range_parameters(params, scale, h):
    size = (h + 7, h)
    info = proj_info(perspective(45.0, 16 / 9, 0.1, 100.0))
    px = h / 720.0
    groups = {
        "alchemy": alchemy_pass.uniforms(params, scale, size, px),
        "vo": vo_pass.uniforms(params, size, info),
        "hbao": hbao_pass.uniforms(params, scale, size, info, px),
        "bilateral": bilateral_pass.uniforms(params, size, (1, 0), info),
    }
    for name, values in groups.items():
        assert _f32_finite(values), f"{name}: {values}"


def _gbuffer(seed: int, h=10, w=14, log_depth=(-3.0, 4.0)):
    """A G-buffer as the GPU writes it (GL rows, camera space): per-pixel depths spread over
    seven decades, unit normals facing the camera, a random sky mask, depth steps."""
    rng = np.random.default_rng(seed)
    proj = perspective(float(rng.uniform(20, 100)), w / h, 0.01, 1e4)
    info = proj_info(proj)
    base = 10.0 ** rng.uniform(*log_depth)
    z = -(base * (1 + rng.uniform(-0.2, 0.2, (h, w))) * (1 + 9 * (rng.random((h, w)) < 0.1)))
    ys, xs = np.mgrid[0:h, 0:w]
    pos = np.zeros((h, w, 4), np.float32)
    pos[..., :3] = oracle.position_from_z(xs, ys, z.astype(np.float32), (w, h), info)
    pos[..., 3] = (rng.random((h, w)) > 0.15).astype(np.float32)
    pos[pos[..., 3] == 0] = 0
    n = rng.normal(size=(h, w, 3))
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    flip = np.sum(n * pos[..., :3], axis=-1) > 0
    n[flip] *= -1
    nrm = np.zeros((h, w, 4), np.float32)
    nrm[..., :3], nrm[..., 3] = n, 1.0
    return pos, nrm, info, float(proj[1, 1] * h / 2)


def _in_unit(a) -> bool:
    return bool(np.isfinite(a).all() and a.min() >= 0 and a.max() <= 1)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(any_params(), st.integers(0, 2**31 - 1), st.sampled_from([1 / 720, 0.1, 1.0, 6.0]))
def test_alchemy_and_filter_oracles_give_finite_a_in_unit_range(params, seed, px):
    pos, nrm, info, scale = _gbuffer(seed)
    A, spp, _ = oracle.alchemy(pos, nrm, params, scale, px)
    assert _in_unit(A)
    assert np.isin(spp, [0, *band_sample_counts(params["s"], params["max_bands"])]).all()
    if params["sigma"] == 0:
        assert (A == 1).all()
    with np.errstate(over="ignore"):  # E·100·plane overflows to inf at 1e4 m: weight 0
        h = oracle.bilateral_axis(A, pos, nrm, params, (1, 0), info)
        v = oracle.bilateral_axis(h, pos, nrm, params, (0, 1), info)
    assert _in_unit(h) and _in_unit(v)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(any_params(), st.integers(0, 2**31 - 1))
def test_vo_and_hbao_oracles_give_finite_a_in_unit_range(params, seed):
    pos, nrm, info, scale = _gbuffer(seed)
    a_vo = oracle_vo_hbao.vo(pos, nrm, params, info)[0]
    assert _in_unit(a_vo)
    a_hbao = oracle_vo_hbao.hbao(pos, nrm, params, scale, info, 1.0)[0]
    assert _in_unit(a_hbao)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(params=any_params(), near=st.sampled_from([1e-4, 0.05, 1.0]))
def test_the_shaders_give_finite_a_in_unit_range_for_any_in_range_parameters(gl, params, near):
    """The real GLSL, every algorithm, on the crease scene at 48×27."""
    from app.pipeline import Pipeline
    from app.synthetic import wall_on_floor

    ctx, programs = gl
    scene, cam = wall_on_floor()
    assume(params["guard_band"] <= 200)
    with ctx:
        pipe = Pipeline(ctx, scene, (48, 27), params, programs)
        try:
            pipe.render(Camera(cam.position, cam.target, cam.fov_y, near, cam.far), algos=ALGOS)
            for algo in ALGOS:
                for which in ("raw", "filtered"):
                    a = pipe.read_ao(which, crop=False, algo=algo)
                    assert _in_unit(a), (algo, which, float(np.nanmin(a)), float(np.nanmax(a)))
        finally:
            pipe.release()
        assert ctx.error == "GL_NO_ERROR"


def test_max_samples_constants_match_the_table():
    assert P.BY_NAME["s"].hi == P.MAX_SAMPLES
    for algo in ALGOS:
        for name in algorithms.REGISTRY[algo].samples:
            assert name in P.BY_NAME
