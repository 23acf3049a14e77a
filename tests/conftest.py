"""One EGL context for the whole test run, with GL error checks around every test that uses it.

In CI (CI=true) a missing EGL fails the run; elsewhere GL tests are skipped with the reason.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from app import SAMPLE_SCENE_DIR


@pytest.fixture(scope="session")
def gl():
    from app.gl.context import GLUnavailable, create_context
    from app.gl.programs import ProgramCache

    try:
        ctx = create_context()
    except GLUnavailable as exc:
        if os.environ.get("CI"):
            pytest.fail(f"CI needs EGL: {exc}")
        pytest.skip(str(exc))
    # A bound framebuffer, as moderngl's own tests do: some drivers misreport without one.
    fbo = ctx.simple_framebuffer((2, 2))
    fbo.use()
    yield ctx, ProgramCache(ctx)
    fbo.release()
    ctx.release()


@pytest.fixture
def ctx(gl):
    ctx, _ = gl
    # Make the session context current: a test may have created (e.g. through the CLI) and
    # released another standalone context on this thread.
    with ctx:
        assert ctx.error == "GL_NO_ERROR", "GL error left over from an earlier test"
        yield ctx
        assert ctx.error == "GL_NO_ERROR"


@pytest.fixture
def programs(gl, ctx):
    return gl[1]


@pytest.fixture
def make_pipeline(ctx, programs):
    """make_pipeline(scene, size, params) → Pipeline sharing the session's program cache."""
    from app.pipeline import Pipeline

    made = []

    def make(scene, size=(160, 90), params=None):
        p = Pipeline(ctx, scene, size, params, programs=programs)
        made.append(p)
        return p

    yield make
    for p in made:
        p.release()


def sample_scene_files() -> list[Path]:
    """The ten sample scenes in assets/scenes; the suite covers every one of them."""
    from app.scene import sample_scenes

    files = sample_scenes()
    if len(files) != 10:
        raise FileNotFoundError(f"expected the 10 sample scenes in {SAMPLE_SCENE_DIR}")
    return files


def sample_scene(name: str) -> Path:
    """The entry file of one sample scene, by folder name (e.g. "SciFiHelmet")."""
    (path,) = [p for p in sample_scene_files() if p.parent.name == name]
    return path


def gl_rows(a):
    """Pipeline read-backs are top-down; the oracles work in GL rows (bottom-up)."""
    return a[::-1]


@pytest.fixture(scope="session")
def helmet():
    """SciFiHelmet: a real scene with crevices at several scales, for the oracle tests."""
    from app.scene import load_scene

    return load_scene(sample_scene("SciFiHelmet"))


def helmet_camera(scene):
    """A three-quarter view of the helmet with clip planes fitted to it."""
    import numpy as np

    from app.camera import Camera, clip_planes_for

    c = scene.centre
    cam = Camera(tuple(c + np.array([1.6, 0.9, 2.4])), tuple(c), fov_y=45.0)
    return clip_planes_for(cam, scene.bounds)


def helmet_shader_and_oracle(pipe, helmet, algo: str, oracle):
    """Render ``algo`` on the helmet and compute ``oracle()`` (its numpy oracle's A, spp and
    ambiguity mask on the same G-buffer): the shader's raw A and spp, the oracle's, and the
    pixels to compare, GL rows; after checking that the frame makes a real test (helmet in
    view, real occlusion, few ambiguous pixels)."""
    pipe.render(helmet_camera(helmet), algos=(algo,))
    shader = gl_rows(pipe.read_ao("raw", crop=False, algo=algo))
    spp = gl_rows(pipe.read_spp(crop=False, algo=algo))
    want, want_spp, ambiguous = oracle()
    geometry = gl_rows(pipe.read_gbuffer()[0])[..., 3] != 0
    assert geometry.mean() > 0.2, "the camera should see the helmet"
    assert (shader[geometry] < 0.9).mean() > 0.03, "the test needs real occlusion, not A = 1"
    check = ~ambiguous
    assert check.mean() > 0.97, f"too many ambiguous pixels: {1 - check.mean():.3%}"
    return shader, spp, want, want_spp, check
