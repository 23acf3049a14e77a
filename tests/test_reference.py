"""The ray-traced reference against analytic values, its convergence, its cache, alpha masks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.analysis import reference
from app.analysis.reference import FALLOFFS, Reference, Tracer, compute, reference_for
from app.camera import Camera
from app.params import Params
from app.scene import AlphaMask, Mesh
from app.synthetic import flat_plane, make_scene, quad, wall_on_floor

SIZE = (96, 54)


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    """Every test gets its own empty cache folder."""
    monkeypatch.setenv("AOSTUDIO_CACHE", str(tmp_path / "cache"))


def rendered(make_pipeline, scene, cam, r, size=SIZE, **params):
    pipe = make_pipeline(scene, size, Params({"normals": "face", "r": r, **params}))
    pipe.render(cam)
    return pipe


def world_positions(pipe) -> np.ndarray:
    pos, _ = pipe.read_gbuffer(crop=True)
    inv = np.linalg.inv(pipe.frame.view)
    return pos[..., :3].astype(np.float64) @ inv[:3, :3].T + inv[:3, 3]


def wall_ao(x, r):
    """Binary cosine-weighted AO of a floor point at distance x from an infinite wall."""
    c = np.minimum(1.0, np.asarray(x) / r)
    return 1.0 - (np.arccos(c) - c * np.sqrt(1.0 - c * c)) / math.pi


def test_analytic_formula_matches_the_documented_values():
    # docs/algorithms.md §5b: d = 0.25, r = 1 → 0.657481; d = 0.5 → 0.804499; crease ½; x ≥ r → 1.
    assert wall_ao(0.25, 1.0) == pytest.approx(0.657481, abs=1e-6)
    assert wall_ao(0.5, 1.0) == pytest.approx(0.804499, abs=1e-6)
    assert wall_ao(0.0, 1.0) == pytest.approx(0.5)
    assert wall_ao(1.5, 1.0) == 1.0


@pytest.mark.parametrize("falloff", list(FALLOFFS))
def test_flat_plane_is_exactly_one_and_sky_is_masked(make_pipeline, falloff):
    scene, _ = flat_plane()
    cam = Camera((0.0, 2.0, 0.0), (0.0, 1.0, -5.0), fov_y=50.0, near=0.05, far=500.0)
    pipe = rendered(make_pipeline, scene, cam, r=50.0)
    res = reference_for(pipe, falloff=falloff, rays=16, cache=False)
    pos, _ = pipe.read_gbuffer(crop=True)
    sky = pos[..., 3] == 0
    assert sky.any() and (~sky).mean() > 0.3, "the view should show the plane and the sky"
    np.testing.assert_array_equal(res.mask, ~sky)
    assert (res.A == 1.0).all(), f"min A = {res.A.min()}"
    assert (res.stderr == 0.0).all()
    assert res.A.dtype == np.float32 and res.A.shape == (SIZE[1], SIZE[0])


def test_wall_on_floor_matches_the_closed_form(make_pipeline):
    r = 1.0
    scene, cam = wall_on_floor()
    pipe = rendered(make_pipeline, scene, cam, r)
    res = reference_for(pipe, falloff="ao", rays=512, cache=False)
    P = world_positions(pipe)
    # Floor points in front of the wall (distance x to it) and wall points (distance y to the
    # floor): the same closed form. Keep away from the far ends of the 40 m wall.
    floor = res.mask & (np.abs(P[..., 1]) < 1e-4) & (P[..., 0] > 0.01) & (np.abs(P[..., 2]) < 15)
    wall = res.mask & (np.abs(P[..., 0]) < 1e-4) & (P[..., 1] > 0.01) & (np.abs(P[..., 2]) < 15)
    dist = np.where(floor, P[..., 0], P[..., 1])
    pick = floor | wall
    x = dist[pick]
    for lo, hi in ((0.01, 0.2), (0.2, 0.5), (0.5, 0.9), (1.1, 3.0)):
        assert ((x > lo) & (x < hi)).sum() >= 20, f"too few pixels at {lo} < x < {hi}"
    want = wall_ao(x, r)
    got = res.A[pick].astype(np.float64)
    se = res.stderr[pick].astype(np.float64)
    # The offset origin P + ε·n̂ (ε = 1e-4 × 57 m) moves a point by ε/r ≈ 0.6 %: allowed on top.
    eps = reference.EPSILON_FRACTION * scene.diagonal
    tol = 3 * se + eps / r
    bad = np.abs(got - want) > tol
    assert not bad.any(), (
        f"{bad.sum()} pixels off: x = {x[bad][:5]}, A = {got[bad][:5]}, want {want[bad][:5]}"
    )
    # Stronger than 3σ (the naive σ is pessimistic for QMC): the bias is small on average.
    occluded = x < 0.9 * r
    assert np.abs(got - want)[occluded].mean() < 0.01
    assert (got[x > 1.05 * r] == 1.0).all()


def test_standard_error_falls_as_one_over_sqrt_n_and_error_follows(make_pipeline):
    """What is asserted: the naive per-pixel standard error halves from N = 64 to 256
    (median ratio 2 ± 0.2), and the true error against the closed form falls at least as
    fast (QMC converges faster than 1/√N)."""
    r = 1.0
    scene, cam = wall_on_floor()
    pipe = rendered(make_pipeline, scene, cam, r)
    P = world_positions(pipe)
    pos, nrm = pipe.read_gbuffer(crop=True)
    ref = Reference(scene, pos, nrm, pipe.frame.view, r, "ao")
    ref.step(64)
    se64, a64 = ref.stderr(), ref.mean()
    ref.step(192)  # progressive: 64 + 192 = 256
    se256, a256 = ref.stderr(), ref.mean()
    assert ref.rays_done == 256
    floor = ref.mask & (np.abs(P[..., 1]) < 1e-4) & (P[..., 0] > 0.02) & (P[..., 0] < 0.8)
    floor &= np.abs(P[..., 2]) < 15
    assert floor.sum() > 100
    ratio = se64[floor] / se256[floor]
    assert np.median(ratio) == pytest.approx(2.0, abs=0.2)
    want = wall_ao(P[..., 0][floor], r)
    rms64 = np.sqrt(np.mean((a64[floor] - want) ** 2))
    rms256 = np.sqrt(np.mean((a256[floor] - want) ** 2))
    assert rms256 < rms64 / 1.8, f"rms error {rms64:.4f} at 64 rays, {rms256:.4f} at 256"
    # The same 256 rays in one pass give the same answer (up to float64 summation order).
    once = Reference(scene, pos, nrm, pipe.frame.view, r, "ao")
    once.step(256)
    np.testing.assert_allclose(once.mean(), a256, atol=1e-6)


def test_seeded_and_reproducible(make_pipeline):
    scene, cam = wall_on_floor()
    pipe = rendered(make_pipeline, scene, cam, 1.0)
    pos, nrm = pipe.read_gbuffer(crop=True)

    def run(seed, threads=2):
        ref = Reference(
            scene, pos, nrm, pipe.frame.view, 1.0, "alchemy", seed=seed, threads=threads
        )
        ref.step(8)
        return ref.mean()

    a = run(0)
    np.testing.assert_array_equal(a, run(0, threads=1))
    assert not np.array_equal(a, run(1))


def test_cache_reuses_the_result_and_keys_what_matters(make_pipeline, monkeypatch):
    scene, cam = wall_on_floor()
    pipe = rendered(make_pipeline, scene, cam, 1.0)
    calls = []
    original = Tracer.distances

    def counting(self, *a):
        calls.append(1)
        return original(self, *a)

    monkeypatch.setattr(Tracer, "distances", counting)
    first = reference_for(pipe, falloff="ao", rays=16)
    assert calls and not first.from_cache and first.path.is_file()
    assert str(first.path).startswith(str(reference.cache_dir()))
    n = len(calls)
    again = reference_for(pipe, falloff="ao", rays=16)
    assert len(calls) == n and again.from_cache
    np.testing.assert_array_equal(again.A, first.A)
    np.testing.assert_array_equal(again.stderr, first.stderr)
    assert again.seconds == first.seconds
    # Alchemy's g comes from the same rays: the same file serves it.
    g = reference_for(pipe, falloff="alchemy", rays=16)
    assert len(calls) == n and g.from_cache and g.path == first.path
    np.testing.assert_array_equal(g.A, first.get("alchemy")[0])
    # A new radius, ray count or seed is a new reference.
    for kw in ({"r": 0.5}, {"rays": 8}, {"seed": 3}):
        before = len(calls)
        res = reference_for(pipe, **{"falloff": "ao", "rays": 16, **kw})
        assert len(calls) > before and not res.from_cache, kw


def test_hit_normals_agree_with_face_normals(make_pipeline):
    scene, cam = wall_on_floor()
    pipe = rendered(make_pipeline, scene, cam, 1.0)
    pos, nrm = pipe.read_gbuffer(crop=True)
    a = compute(scene, pos, nrm, pipe.frame.view, 1.0, "ao", 32, cache=False)
    # Wreck the G-buffer normals: "hit" must not read them.
    b = compute(scene, pos, -nrm, pipe.frame.view, 1.0, "ao", 32, cache=False, normals="hit")
    same = np.abs(a.A - b.A) < 1e-6
    assert same.mean() > 0.99, f"{1 - same.mean():.2%} of pixels differ"


def test_interpolated_normal_pipeline_uses_hit_normals(make_pipeline, monkeypatch):
    scene, cam = wall_on_floor()
    pipe = rendered(make_pipeline, scene, cam, 1.0, normals="interpolated")
    seen = {}
    original = reference.compute

    def spy(*a, **kw):
        seen.update(kw)
        return original(*a, **kw)

    monkeypatch.setattr(reference, "compute", spy)
    reference_for(pipe, rays=2, cache=False)
    assert seen["normals"] == "hit"


def _card(alpha: AlphaMask, y: float = 1.0) -> Mesh:
    """A 2 × 2 m horizontal card at height y facing up, uv (0, 0) at x = −1, z = −1."""
    m = quad([(-1, y, 1), (1, y, 1), (1, y, -1), (-1, y, -1)], "card")
    uv = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], np.float32)
    return Mesh("card", m.positions, m.normals, m.indices, uv, alpha, True)


def test_alpha_masked_triangles_let_rays_through_transparent_texels():
    tex = np.zeros((4, 4), np.uint8)
    tex[:, 2:] = 255  # right half of the image (u > 0.5, x > 0) opaque
    floor = quad([(-5, 0, 5), (5, 0, 5), (5, 0, -5), (-5, 0, -5)], "floor")
    scene = make_scene([floor, _card(AlphaMask(tex, 1.0, 0.5))], "card")
    tracer = Tracer(scene)
    o = np.array([[-0.5, 2, 0], [0.5, 2, 0], [-0.5, 2, 0.7]], np.float32)
    d = np.tile(np.float32([0, -1, 0]), (3, 1))
    t = tracer.distances(o, d, np.float32(10))
    np.testing.assert_allclose(t, [2.0, 1.0, 2.0], atol=1e-5)
    hits = tracer.first_hits(o, d, np.full(3, 10, np.float32))
    np.testing.assert_allclose(hits["tfar"], [2.0, 1.0, 2.0], atol=1e-5)
    # A card whose factor is under the cut-off is gone; an opaque one blocks everywhere.
    for factor, want in ((0.4, 2.0), (1.0, 1.0)):
        s = make_scene([floor, _card(AlphaMask(None, factor, 0.5))], "card")
        np.testing.assert_allclose(Tracer(s).distances(o, d, np.float32(10)), want, atol=1e-5)


def test_bad_arguments_say_what_to_fix(make_pipeline):
    scene, cam = flat_plane()
    pos = np.zeros((4, 4, 4), np.float32)
    view = np.eye(4)
    with pytest.raises(ValueError, match="falloff 'gtao'"):
        Reference(scene, pos, pos, view, 1.0, "gtao")
    with pytest.raises(ValueError, match=r"\(h, w, 4\)"):
        Reference(scene, pos[..., :3], pos, view, 1.0)
    with pytest.raises(ValueError, match="r = -1"):
        Reference(scene, pos, pos, view, -1.0)
    ref = Reference(scene, pos, pos, view, 1.0, "ao")
    with pytest.raises(ValueError, match="hbao"):
        ref.mean("hbao")


def test_basis_is_orthonormal_and_right_handed():
    rng = np.random.default_rng(0)
    n = rng.normal(size=(500, 3))
    n = np.vstack([n / np.linalg.norm(n, axis=1, keepdims=True), np.eye(3), -np.eye(3)])
    T, B = reference._basis(n)
    np.testing.assert_allclose(np.cross(T, B), n, atol=1e-12)
    np.testing.assert_allclose(np.einsum("ij,ij->i", T, n), 0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(T, axis=1), 1, atol=1e-12)


@pytest.mark.parametrize("weighting", ["cosine", "uniform"])
def test_directions_follow_their_density(weighting):
    """Mean cos θ over the hemisphere: 2/3 for cosine weighting, 1/2 for uniform."""
    b1, b2 = reference._r2(0, 4096)
    u1 = b1.astype(np.float32)[None]
    c, s = np.cos(2 * np.pi * b2)[None], np.sin(2 * np.pi * b2)[None]
    N = np.array([[0.0, 1.0, 0.0]])
    T, B = reference._basis(N)
    d = reference._directions(u1, c, s, T, B, N, weighting)[0]
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1, atol=1e-5)
    assert (d[:, 1] > 0).all()
    want = 2 / 3 if weighting == "cosine" else 1 / 2
    assert d[:, 1].mean() == pytest.approx(want, abs=2e-3)
    assert np.abs(d[:, [0, 2]].mean(0)).max() < 2e-3


def test_a_broken_cache_file_is_recomputed_with_a_warning(make_pipeline):
    scene, cam = wall_on_floor()
    pipe = rendered(make_pipeline, scene, cam, 1.0)
    first = reference_for(pipe, rays=4)
    first.path.write_bytes(b"not an npz")
    with pytest.warns(UserWarning, match="unreadable reference cache"):
        again = reference_for(pipe, rays=4)
    assert not again.from_cache
    np.testing.assert_array_equal(again.A, first.A)
    assert reference_for(pipe, rays=4).from_cache  # rewritten


def test_progress_bar_reaches_100_percent_on_stderr(make_pipeline, capsys):
    scene, cam = wall_on_floor()
    pipe = rendered(make_pipeline, scene, cam, 1.0)
    reference_for(pipe, rays=8, pass_rays=4, cache=False, progress=True)
    err = capsys.readouterr().err
    assert "reference ao 96x54 8 rays" in err and "100%" in err and err.endswith("\n")
