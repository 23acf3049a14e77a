"""The GUI's "Where the error comes from" panel, its GUI-free model
(app/gui/decomposition.py), on the test suite's EGL context: it waits for the live reference,
renders the converged estimate one rotation per step, traces the truths in a thread, and
gives the parts of ``aostudio errors`` (errors.decompose) on the same frame."""

from __future__ import annotations

import time

import numpy as np
import pytest

from app.analysis import errors
from app.gui import decomposition, live_reference
from app.params import Params
from app.synthetic import wall_on_floor

SIZE = (96, 54)
RAYS = 8
ROTATIONS = 4


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("AOSTUDIO_CACHE", str(tmp_path / "cache"))


@pytest.fixture
def frame(make_pipeline):
    """The wall-on-floor frame, its live reference converged at RAYS rays/px."""
    scene, cam = wall_on_floor()
    params = Params({"normals": "face", "r": 1.0})
    pipe = make_pipeline(scene, SIZE, params)
    pipe.render(cam)
    live = live_reference.LiveReference(rays_target=RAYS)
    key = ("test", cam, SIZE)
    live.start(key, scene, pipe)
    t0 = time.time()
    while (s := live.snapshot()) is None or s.rays < RAYS:
        assert live.error is None, live.error
        assert time.time() - t0 < 60, "the live reference did not converge"
        time.sleep(0.02)
    yield scene, cam, params, pipe, live, key
    live.stop()


def request(scene, cam, params, key, **kw) -> decomposition.Request:
    return decomposition.Request(key, scene, cam, params, SIZE, **kw)


def run(model, req, snap, ctx, programs, timeout=120.0) -> int:
    """Step the model as the GUI does, once per frame, until it is done; the GL steps."""
    steps = 0
    t0 = time.time()
    while model.stage not in ("done", "failed"):
        model.update(req, snap, ctx, programs)
        steps += 1
        assert time.time() - t0 < timeout, f"stuck at {model.stage}: {model.status}"
        if model.stage == "tracing":
            time.sleep(0.01)
    return steps


def test_waits_for_the_reference_to_converge(ctx, programs, frame):
    scene, cam, params, pipe, live, key = frame
    model = decomposition.LiveDecomposition(rays=64, rotations=ROTATIONS, cache=False)
    model.update(request(scene, cam, params, key), live.snapshot(), ctx, programs)
    assert model.stage == "waiting"
    assert model.status == f"waiting for the reference to converge ({RAYS}/64 rays)"
    model.update(request(scene, cam, params, key), None, ctx, programs)
    assert model.status == "waiting for the reference to converge (0/64 rays)"
    assert model.result is None
    model.release()


def test_parts_add_up_and_match_aostudio_errors(ctx, programs, frame, make_pipeline):
    scene, cam, params, pipe, live, key = frame
    model = decomposition.LiveDecomposition(rays=RAYS, rotations=ROTATIONS, cache=False)
    req = request(scene, cam, params, key)
    steps = run(model, req, live.snapshot(), ctx, programs)
    assert model.stage == "done", model.error
    # One GL step renders the frame, then one rotation per step (and one to finish).
    assert steps >= 1 + ROTATIONS
    res = model.result
    assert res.world_from_live, "Alchemy's world truth should be the live reference's"
    m = res.methods["alchemy"]
    assert set(m.maps) == set(decomposition.MAPS)
    total = sum(m.maps[p] for p in errors.PARTS)
    assert np.max(np.abs(total - m.maps["total"])) <= 1e-5
    assert sum(m.stats[p]["share"] for p in errors.PARTS) == pytest.approx(1.0, abs=1e-9)

    # The command's own decomposition of the same frame, from scratch.
    cli_pipe = make_pipeline(scene, SIZE, params)
    dec = errors.decompose(
        cli_pipe, cam, ("alchemy",), rays=RAYS, rotations=ROTATIONS, say=lambda *a: None
    )
    ref = dec.methods["alchemy"]
    np.testing.assert_array_equal(res.mask, dec.mask)
    for part in decomposition.MAPS:
        np.testing.assert_allclose(m.maps[part], ref.maps[part], rtol=0, atol=1e-6, err_msg=part)
        for stat in ("rmse", "mean", "p99", "share"):
            assert m.stats[part][stat] == pytest.approx(ref.stats[part][stat], abs=1e-5), (
                part,
                stat,
            )
    # The thumbnails are in the Error view's colours, with the sky grey.
    img = model.image("alchemy", "total")
    assert img.shape == (SIZE[1], SIZE[0], 3) and img.dtype == np.uint8
    tex = model.texture(ctx, "alchemy", "noise")
    assert tex.size == SIZE and model.texture(ctx, "alchemy", "noise") is tex
    model.release()


def test_a_parameter_change_invalidates_and_recomputes(ctx, programs, frame):
    scene, cam, params, pipe, live, key = frame
    model = decomposition.LiveDecomposition(rays=RAYS, rotations=ROTATIONS, cache=False)
    run(model, request(scene, cam, params, key), live.snapshot(), ctx, programs)
    before = model.result.methods["alchemy"]
    darker = params.replace(sigma=params.sigma * 3)
    req = request(scene, cam, darker, key)
    model.update(req, live.snapshot(), ctx, programs, go=False)  # still dragging
    assert model.result is None and model.stage == "waiting"
    assert model.status == "waiting for the frame to settle"
    run(model, req, live.snapshot(), ctx, programs)
    after = model.result.methods["alchemy"]
    # σ changes the estimate (C, R, F), not the truths.
    np.testing.assert_array_equal(after.world, before.world)
    np.testing.assert_array_equal(after.screen, before.screen)
    assert after.stats["total"]["mean"] < before.stats["total"]["mean"] - 0.01
    # A snapshot of another frame (the camera moved, the live reference restarted) waits.
    moved = request(scene, cam, params, ("another frame",))
    model.update(moved, live.snapshot(), ctx, programs)
    assert model.stage == "waiting" and model.result is None
    model.release()


def test_a_change_while_tracing_cancels_the_thread(ctx, programs, frame):
    scene, cam, params, pipe, live, key = frame
    model = decomposition.LiveDecomposition(rays=RAYS, rotations=ROTATIONS, cache=False)
    req = request(scene, cam, params, key)
    while model.stage != "tracing":
        model.update(req, live.snapshot(), ctx, programs)
    thread = model._thread
    model.update(request(scene, cam, params.replace(k=2.0), key), live.snapshot(), ctx, programs)
    # Started afresh: the frame for the new k rendered (the reference is still converged).
    assert model.stage == "rendering" and model._thread is None
    thread.join(timeout=60)
    assert not thread.is_alive()
    assert model.result is None
    model.release()


def test_a_failure_is_a_message_not_an_exception(ctx, programs, frame, monkeypatch):
    scene, cam, params, pipe, live, key = frame

    def broken(*args, **kw):
        raise RuntimeError("no rays today")

    monkeypatch.setattr(decomposition.screen_truth, "compute", broken)
    model = decomposition.LiveDecomposition(rays=RAYS, rotations=ROTATIONS, cache=False)
    run(model, request(scene, cam, params, key), live.snapshot(), ctx, programs)
    assert model.stage == "failed"
    assert model.error == "error decomposition: RuntimeError: no rays today"
    assert model.result is None
    model.release()


def test_vo_and_hbao_get_their_own_truths(ctx, programs, frame):
    scene, cam, params, pipe, live, key = frame
    model = decomposition.LiveDecomposition(rays=RAYS, rotations=2, cache=False)
    req = request(scene, cam, params, key, algos=("alchemy", "vo", "hbao"))
    run(model, req, live.snapshot(), ctx, programs)
    assert model.stage == "done", model.error
    for a, m in model.result.methods.items():
        assert m.truth == {"alchemy": "alchemy", "vo": "vo", "hbao": "hbao"}[a]
        assert m.sum_error <= 1e-9
    assert not np.array_equal(
        model.result.methods["vo"].world, model.result.methods["alchemy"].world
    )
    model.release()
