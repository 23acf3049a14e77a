"""Camera maths (app/camera.py, built on pyrr): the projection and look-at matrices are the
analytic OpenGL ones (gluPerspective, gluLookAt) in the column-vector convention
``p_clip = P @ V @ p_world``, to 1e-12 relative, the infinite far plane and the guard band's
widened frustum included."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.camera import Camera, look_at, perspective

RTOL = 1e-12


def gl_perspective(fov_y_deg, aspect, near, far, widen=(1.0, 1.0)):
    """gluPerspective written out, with the frustum's half-extents widened by ``widen``."""
    f = 1.0 / math.tan(math.radians(fov_y_deg) / 2.0)
    if math.isinf(far):  # the limit far → ∞
        c, d = -1.0, -2.0 * near
    else:
        c, d = (far + near) / (near - far), 2.0 * far * near / (near - far)
    return np.array(
        [
            [f / (aspect * widen[0]), 0.0, 0.0, 0.0],
            [0.0, f / widen[1], 0.0, 0.0],
            [0.0, 0.0, c, d],
            [0.0, 0.0, -1.0, 0.0],
        ]
    )


def gl_look_at(eye, target, up):
    """gluLookAt written out: rows side, up, −forward; translation −R·eye."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    f = (target - eye) / np.linalg.norm(target - eye)
    s = np.cross(f, up)
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    rot = np.array([s, u, -f])
    m = np.eye(4)
    m[:3, :3] = rot
    m[:3, 3] = -rot @ eye
    return m


def assert_close(got, want):
    """Entry by entry to RTOL of the largest entry in the same row (a row is one output
    coordinate; an entry that should be 0 must be 0 to that scale)."""
    err = np.abs(got - want) / np.abs(want).max(axis=1, keepdims=True)
    assert (err <= RTOL).all(), f"relative error {err.max():.3g}:\n{got}\n!=\n{want}"


@pytest.mark.parametrize(
    "fov,aspect,near,far,widen",
    [
        (45.0, 16 / 9, 0.05, 500.0, (1.0, 1.0)),
        (60.0, 1.0, 1e-4, 1e4, (1.0, 1.0)),
        (90.0, 0.5, 2.0, 3.0, (1.0, 1.0)),
        (52.5, 16 / 9, 0.1, 100.0, (1.0625, 1.1111)),  # the guard band's widened frustum
        (45.0, 16 / 9, 0.05, math.inf, (1.0, 1.0)),  # infinite far plane
        (30.0, 4 / 3, 1e-3, math.inf, (1.05, 1.08)),
    ],
)
def test_perspective_is_the_gl_matrix(fov, aspect, near, far, widen):
    m = perspective(fov, aspect, near, far, widen)
    assert m.shape == (4, 4) and m.dtype == np.float64
    assert_close(m, gl_perspective(fov, aspect, near, far, widen))


def test_perspective_maps_near_and_far_to_the_clip_cube():
    m = perspective(45.0, 16 / 9, 0.5, 50.0)
    for d, ndc in ((0.5, -1.0), (50.0, 1.0)):
        clip = m @ np.array([0.0, 0.0, -d, 1.0])
        assert clip[2] / clip[3] == pytest.approx(ndc, abs=1e-12)
    inf = perspective(45.0, 16 / 9, 0.5, math.inf)
    clip = inf @ np.array([0.0, 0.0, -1e12, 1.0])
    assert clip[2] / clip[3] == pytest.approx(1.0, abs=1e-11) and clip[2] / clip[3] < 1.0
    top = m @ np.array([0.0, 0.5 * math.tan(math.radians(22.5)), -0.5, 1.0])
    assert top[1] / top[3] == pytest.approx(1.0, abs=1e-12)


def test_look_at_is_the_gl_matrix():
    rng = np.random.default_rng(7)
    up = (0.0, 1.0, 0.0)
    for _ in range(200):
        eye = rng.normal(size=3) * 10 ** rng.uniform(-2, 2)
        target = eye + rng.normal(size=3) * 10 ** rng.uniform(-2, 2)
        assert_close(look_at(eye, target, up), gl_look_at(eye, target, up))
    cam = Camera((9.0, 5.0, 9.0), (0.0, 1.0, 0.0), up=(0.0, 0.0, 1.0))
    assert_close(cam.view_matrix(), gl_look_at(cam.position, cam.target, cam.up))


def test_look_at_puts_the_target_down_minus_z_and_keeps_a_rotation():
    eye, target = np.array([3.0, 2.0, -4.0]), np.array([-1.0, 0.5, 2.0])
    m = look_at(eye, target)
    p = m @ np.append(target, 1.0)
    dist = np.linalg.norm(target - eye)
    np.testing.assert_allclose(p, [0.0, 0.0, -dist, 1.0], atol=1e-12)
    np.testing.assert_allclose(m[:3, :3] @ m[:3, :3].T, np.eye(3), atol=1e-14)
    assert np.linalg.det(m[:3, :3]) == pytest.approx(1.0)
    np.testing.assert_array_equal(m[3], [0.0, 0.0, 0.0, 1.0])


def test_look_at_straight_down_or_up_picks_a_perpendicular_up():
    for target in ((0.0, -5.0, 0.0), (0.0, 5.0, 0.0)):
        m = look_at((0.0, 0.0, 0.0), target)
        assert np.isfinite(m).all()
        np.testing.assert_allclose(m[:3, :3] @ m[:3, :3].T, np.eye(3), atol=1e-14)
        np.testing.assert_allclose(m[:3, :3] @ np.array(target), [0, 0, -5.0], atol=1e-12)
    with pytest.raises(ValueError, match="coincides with the eye"):
        look_at((1.0, 2.0, 3.0), (1.0, 2.0, 3.0))
