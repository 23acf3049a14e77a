"""AO at half resolution (ao_scale = 0.5): the half-size G-buffer copy and the depth-aware
upsample against numpy oracles, the Alchemy shader on the copy against its oracle, the flat
plane, and the gear stage against full resolution and against the ray-traced truth."""

from __future__ import annotations

import numpy as np
import pytest

from app import DEFAULT_SCENE
from app.analysis.metrics import rmse
from app.analysis.reference import reference_for
from app.params import ParamError, Params, scene_defaults
from app.passes.gbuffer import proj_info
from app.passes.targets import read_float, read_normal
from app.passes.upsample import half_proj_info, half_size
from app.pipeline import ALGOS, pass_names
from app.scene import load_scene
from app.synthetic import flat_plane, wall_on_floor

import oracle


@pytest.fixture(scope="module")
def gear():
    return load_scene(DEFAULT_SCENE)


def position_from_z(x, y, z, size, info):
    """lib/depth.glsl's position_from_z for pixel centres (x, y) (GL rows), float64."""
    ndc_x = 2.0 * x / size[0] - 1.0
    ndc_y = 2.0 * y / size[1] - 1.0
    return np.stack([-z * (ndc_x + info[2]) / info[0], -z * (ndc_y + info[3]) / info[1], z], -1)


def downsample_oracle(pos, nrm, enc, info_half):
    """numpy model of downsample.frag, GL rows: the half-resolution (H/2, W/2) z, the copied
    stored normal values (H/2, W/2, 2) and where the point was moved onto the pixel's ray.
    ``pos``, ``nrm``: the full-resolution points and decoded normals the shaders see;
    ``enc``: the full-resolution stored normal values."""
    fh, fw = pos.shape[:2]
    hw, hh = half_size((fw, fh))
    out_z = np.zeros((hh, hw))
    out_e = np.zeros((hh, hw, 2), np.float32)
    moved = np.zeros((hh, hw), bool)
    for j in range(hh):
        for i in range(hw):
            nearest = (i + j) % 2 == 0
            best, best_d = None, None
            for dy in (0, 1):
                for dx in (0, 1):
                    y, x = 2 * j + dy, 2 * i + dx
                    if x >= fw or y >= fh or pos[y, x, 3] == 0 or not -pos[y, x, 2] > 0:
                        continue
                    d = -pos[y, x, 2]
                    if best is None or (d < best_d if nearest else d > best_d):
                        best, best_d = (y, x), d
            if best is None:
                y, x = min(2 * j, fh - 1), min(2 * i, fw - 1)
                out_z[j, i], out_e[j, i] = pos[y, x, 2], enc[y, x]
                continue
            P, n = pos[best].astype(np.float64), nrm[best].astype(np.float64)
            ray = position_from_z(i + 0.5, j + 0.5, -1.0, (hw, hh), info_half)
            t = n[:3] @ P[:3] / (n[:3] @ ray)
            out_z[j, i] = P[2]
            if t > 0 and abs(t + P[2]) <= 0.1 * -P[2]:
                out_z[j, i], moved[j, i] = -t, True
            out_e[j, i] = enc[best]
    return out_z, out_e, moved


def upsample_oracle(value_lo, pos_lo, pos, nrm, edge_sharpness):
    """numpy model of upsample.frag (u_mode 0): (H, W) values, GL rows."""
    fh, fw = pos.shape[:2]
    hh, hw = pos_lo.shape[:2]
    out = np.ones((fh, fw))

    def plane(q, C, n_C, inv_d):
        P = pos_lo[q[1], q[0]]
        if P[3] == 0 or not P[2] < 0:
            return 3.0e38
        return abs(n_C @ (P[:3] - C)) * inv_d

    for y in range(fh):
        for x in range(fw):
            if pos[y, x, 3] == 0:
                continue
            C, n_C = pos[y, x, :3].astype(np.float64), nrm[y, x, :3].astype(np.float64)
            inv_d = 1.0 / -C[2]
            u = (np.array([x, y]) + 0.5) * 0.5 - 0.5
            base = np.floor(u).astype(int)
            f = u - base
            s = ws = 0.0
            for oy in (0, 1):
                for ox in (0, 1):
                    q = np.clip(base + (ox, oy), 0, (hw - 1, hh - 1))
                    b = (f[0] if ox else 1 - f[0]) * (f[1] if oy else 1 - f[1])
                    w_d = 1.0 - edge_sharpness * 100.0 * plane(q, C, n_C, inv_d)
                    w = b * w_d if w_d > 0 else 0.0
                    s += w * value_lo[q[1], q[0]]
                    ws += w
            if ws > 1e-6:
                out[y, x] = s / ws
                continue
            home = np.clip(np.array([x, y]) // 2, 0, (hw - 1, hh - 1))
            best, best_t = home, plane(home, C, n_C, inv_d)
            for k in range(9):
                q = np.clip(home + (k % 3 - 1, k // 3 - 1), 0, (hw - 1, hh - 1))
                t = plane(q, C, n_C, inv_d)
                if t + 1e-4 < best_t:
                    best, best_t = q, t
            out[y, x] = value_lo[best[1], best[0]]
    return out


def test_ao_scale_takes_only_one_and_one_half():
    assert Params({"ao_scale": 0.5}).ao_scale == 0.5
    with pytest.raises(ParamError, match="ao_scale = 0.75: must be one of 1, 0.5"):
        Params({"ao_scale": 0.75})
    with pytest.raises(ParamError, match="ao_scale = 0.25"):
        Params({"ao_scale": 0.25})


def test_half_projection_maps_half_pixels_onto_the_full_frame():
    info = (1.2, 2.1, 0.05, -0.03)
    for full in ((100, 60), (101, 61)):
        hw, hh = half_size(full)
        half = half_proj_info(info, full)
        # Half-resolution pixel i spans full pixels 2i .. 2i + 2: the same ray at x_f = 2·x_h.
        for xh, yh in ((0.0, 0.0), (0.5, 0.5), (hw, hh), (7.25, 3.5)):
            a = position_from_z(xh, yh, -3.0, (hw, hh), half)
            b = position_from_z(2 * xh, 2 * yh, -3.0, full, info)
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("size", [(96, 54), (97, 55)], ids=["even", "odd"])
def test_half_gbuffer_copy_and_upsample_match_their_oracles(make_pipeline, size):
    scene, cam = wall_on_floor()
    params = Params({"r": 1.0, "ao_scale": 0.5, "filter_radius": 2})
    pipe = make_pipeline(scene, size, params)
    info = pipe.render(cam, timed=True)
    assert set(info.times_ms) == set(pass_names(("alchemy",), 0.5))
    full = pipe.full_size
    assert pipe.ao_size == half_size(full) == pipe.alchemy.size == pipe.bilateral.size
    pos, nrm = (a[::-1] for a in pipe.read_gbuffer())  # GL rows
    info_half = half_proj_info(proj_info(info.proj), full)
    want_z, want_e, moved = downsample_oracle(pos, nrm, read_normal(pipe.gbuffer.normal), info_half)
    got_z = read_float(pipe.downsample.z)[..., 0]
    np.testing.assert_array_equal(read_normal(pipe.downsample.normal), want_e)
    np.testing.assert_allclose(got_z, want_z, rtol=2e-5, atol=1e-6)
    # Most copied points were slid onto their half-resolution pixel's centre ray (the rest:
    # grazing, their own z kept).
    geo = got_z != 0
    assert geo.mean() > 0.5 and moved[geo].mean() > 0.95
    got_p, got_n = pipe.downsample.camera_space()

    # The Alchemy shader on the copy, with r′ per metre and the px radii halved.
    raw_lo = read_float(pipe.alchemy.ao)[..., 0]
    want_raw, _, ambiguous = oracle.alchemy(
        got_p, got_n, params, 0.5 * info.proj_scale, 0.5 * pipe.size[1] / 720
    )
    ok = ~ambiguous
    assert ok.mean() > 0.97 and (raw_lo[ok] < 0.9).mean() > 0.05
    assert np.abs(raw_lo - want_raw)[ok].max() < 1e-4

    # The upsample of the filtered half-resolution AO, against its oracle.
    filtered_lo = read_float(pipe.bilateral.ao)[..., 0]
    want_up = upsample_oracle(filtered_lo, got_p, pos, nrm, params["edge_sharpness"])
    got_up = pipe.read_ao("filtered", crop=False)[::-1]
    assert got_up.shape == (full[1], full[0])
    assert np.abs(got_up - want_up).max() < 1e-5
    # Depth edges stay: some full-resolution pixels took the fallback (their 2×2 missed them)
    # or a one-sided blend; and every value is finite and in [0, 1].
    assert np.isfinite(got_up).all() and got_up.min() >= 0 and got_up.max() <= 1
    assert np.abs(got_up - filtered_lo.repeat(2, 0).repeat(2, 1)[: full[1], : full[0]]).max() > 0


@pytest.mark.parametrize("size", [(160, 90), (161, 91)], ids=["even", "odd"])
def test_flat_plane_stays_one_at_half_resolution(make_pipeline, size):
    scene, cam = flat_plane()
    pipe = make_pipeline(
        scene, size, Params({"r": 1.0, "vo_R": 1.0, "hbao_R": 1.0, "ao_scale": 0.5})
    )
    pipe.render(cam, algos=ALGOS)
    plane = pipe.read_gbuffer(crop=True)[0][..., 3] != 0
    assert plane.mean() > 0.3
    for a in ALGOS:
        for which in ("raw", "filtered"):
            got = pipe.read_ao(which, algo=a)
            assert got.shape == (size[1], size[0])
            # Alchemy and HBAO give 1 to rounding. VO's tangent-plane calibration meets the
            # view rays at grazing angles, where the crossing moves with n̂: with the 16-bit
            # octahedral normal (within 2e-5) it leaves up to 8e-5 at full resolution and
            # 6e-4 here, the copy's points slid along that normal's plane (measured at 160×90;
            # with float32 normals both were 1e-5).
            tol = 1e-3 if a == "vo" else 2e-5
            assert np.abs(1.0 - got).max() < tol, f"{a} {which}: min A = {got.min()}"
        for view in ("raw", "filtered", "lit", "full"):
            assert pipe.image(view, algo=a).shape[2] == 3
    assert pipe.read_spp().shape == (size[1], size[0])


def test_half_resolution_matches_full_resolution_on_the_gear_stage(make_pipeline, gear):
    """Measured at 320×180 (Alchemy, scene defaults, σ = 0.25·r): filtered A at half vs full
    resolution differs by RMSE 0.029, and the half-resolution AO is about as close to the
    ray-traced truth (RMSE 0.071 vs 0.064 at full resolution; 32 rays per pixel); their
    correlation is 0.90. Bounds: 0.10, +0.02 and 0.88. (At the old default σ = r, with its
    clamped black creases common to both: 0.082, 0.191 vs 0.185, correlation 0.92.)"""
    size = (320, 180)
    base = Params(scene_defaults(gear.diagonal))
    full = make_pipeline(gear, size, base)
    half = make_pipeline(gear, size, base.replace(ao_scale=0.5))
    cam = gear.cameras[0]
    full.render(cam)
    half.render(cam)
    ref = reference_for(full, falloff="alchemy", rays=32, cache=False)
    f, h = full.read_ao("filtered"), half.read_ao("filtered")
    m = ref.mask
    assert m.mean() > 0.3
    diff = rmse(h, f, m)
    assert 0.01 < diff < 0.10, f"half vs full RMSE {diff:.4f}"
    e_full, e_half = rmse(f, ref.A, m), rmse(h, ref.A, m)
    assert e_half < e_full + 0.02, f"half {e_half:.4f} vs full {e_full:.4f}"
    # The upsampled image keeps the full-resolution structure: correlation with full res.
    assert np.corrcoef(f[m], h[m])[0, 1] > 0.88
