"""The GUI's In motion section (app/gui/motion_view.py), driven without a window: one frame of
the path per update, the Flicker view, the figures once the path is in (the command's own),
and any change drops them."""

from __future__ import annotations

import numpy as np
import pytest

from app import synthetic
from app.algorithms import PRIMARY
from app.analysis import motion
from app.camera_path import cameras, parse_path
from app.gui import motion_view
from app.params import layered
from app.pipeline import Pipeline

SIZE = (96, 54)


def test_the_path_plays_one_frame_per_update_and_any_change_drops_it(ctx, programs):
    scene, cam = synthetic.wall_on_floor()
    params = layered(scene.diagonal)
    req = motion_view.Request(scene, cam, params, SIZE, "orbit:4", 3)
    m = motion_view.LiveMotion()
    try:
        m.update(req, ctx, programs)
        assert m.frames_done == 0 and not m.busy  # nothing until asked
        m.step()
        m.update(req, ctx, programs)
        assert m.frames_done == 1 and not m.playing
        assert m.image(PRIMARY.name, "flicker") is None  # no pair yet
        assert m.image(PRIMARY.name, "lit").shape == (SIZE[1], SIZE[0], 3)
        m.play()
        m.update(req, ctx, programs)
        assert m.frames_done == 2 and m.playing and m.summary is None
        img = m.image(PRIMARY.name, "flicker")
        assert img.shape[0] == SIZE[1] and img.shape[1] > SIZE[0]  # the map and its key
        tex = m.texture(ctx, PRIMARY.name, "flicker")
        assert tex.size == (img.shape[1], img.shape[0])
        m.update(req, ctx, programs)
        assert m.frames_done == 3 and not m.playing and m.summary is not None
        # The figures are the command's for the same path and parameters.
        pipe = Pipeline(ctx, scene, SIZE, params, programs=programs)
        try:
            cams = cameras(parse_path("orbit:4"), cam, 3, scene.bounds)
            ref = motion.run_motion(pipe, cams, (PRIMARY.name,), rays=0, keep=False).summary()
        finally:
            pipe.release()
        got, want = m.summary["methods"][PRIMARY.name], ref["methods"][PRIMARY.name]
        assert got["flicker"]["rms"] == pytest.approx(want["flicker"]["rms"], abs=1e-9)
        assert got["view_dependence"]["rms"] == pytest.approx(want["view_dependence"]["rms"])
        # A parameter change drops the path and its figures.
        m.update(
            motion_view.Request(scene, cam, params.replace(s=4), SIZE, "orbit:4", 3), ctx, programs
        )
        assert m.summary is None and m.frames_done == 0 and m.image(PRIMARY.name, "lit") is None
        # A bad path is one line, never an exception.
        m.step()
        m.update(motion_view.Request(scene, cam, params, SIZE, "spin", 3), ctx, programs)
        assert m.error and "spin" in m.error and not m.busy
    finally:
        m.release()


def test_a_large_render_plays_its_path_smaller():
    assert motion_view.path_size((320, 180)) == (320, 180)
    w, h = motion_view.path_size((1280, 720))
    assert w == motion_view.MAX_WIDTH and h == 360
    assert np.isclose(w / h, 1280 / 720)
