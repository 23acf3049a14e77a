"""The composite pass keeps the lit views' environment term per G-buffer (ENV_LINEAR /
ENV_FROM_TEXTURE in composite.frag): the kept term must give the image the direct path gives,
and must never be served for a G-buffer, ρ or size it was not drawn for."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from app.frontend import load_scene_arg, resolve_camera, resolve_params


@pytest.fixture(scope="module")
def stage():
    scene = load_scene_arg(None)  # the gear stage: geometry, sky and grazing floor
    size = (192, 108)
    camera = resolve_camera(scene, size)
    params = resolve_params(scene, None, [], say=lambda *a, **k: None, camera=camera)
    return scene, size, camera, params


def direct(pipe, view: str) -> np.ndarray:
    """The view rebuilt from the normals (no kept term), as before the cache existed."""
    g = pipe.gbuffer
    return pipe.composite.run(
        view,
        ao_raw=pipe._output("alchemy", "raw"),
        ao_filtered=pipe._output("alchemy", "filtered"),
        z=g.z,
        normal=g.normal,
        spp=pipe._output("alchemy", "spp"),
        guard=pipe.guard,
        camera_to_world=pipe.frame.view[:3, :3].T,
        params=pipe.params,
    )


def assert_same_image(got: np.ndarray, want: np.ndarray, what: str = "") -> None:
    """Two programs that do the same float arithmetic (the kept weight against the normal
    decoded again, several views in one pass against one each) give the same image. Exact
    here; on another CPU the compiler may contract a multiply-add in one program and not in
    the other, so the bound is one 8-bit step at no more than 0.1 % of the pixels. A stale or
    misplaced view differs by far more (the camera move below: most pixels, many steps)."""
    assert got.shape == want.shape, what
    d = np.abs(got.astype(np.int16) - want.astype(np.int16))
    assert d.max() <= 1, f"{what}: off by {d.max()} steps"
    assert (d > 0).mean() <= 1e-3, f"{what}: {(d > 0).mean():.2%} of the pixels differ"


@pytest.mark.parametrize("view", ["lit", "full"])
def test_the_kept_environment_gives_the_direct_image(make_pipeline, stage, view):
    scene, size, camera, params = stage
    pipe = make_pipeline(scene, size, params)
    pipe.render(camera)
    kept = pipe.image(view)
    assert pipe.composite._env is not None  # it went through the kept term
    assert_same_image(kept, direct(pipe, view), view)
    sky = pipe.read_gbuffer()[0][..., 3] == 0
    assert 0.05 < sky.mean() < 0.95  # the frame has both, so both branches are compared


def test_the_environment_weight_is_the_formula(make_pipeline, stage):
    """w = ½ + ½·n_y of the world normal on geometry, −1 on sky; the lit view's L is then
    ρ·mix(L_g, L_s, w)."""
    scene, size, camera, params = stage
    pipe = make_pipeline(scene, size, params)
    frame = pipe.render(camera)
    tex = pipe.composite.environment_weight(
        pipe.gbuffer.z, pipe.gbuffer.normal, frame.view[:3, :3].T, key="t"
    )
    w = np.frombuffer(tex.read(), np.float32).reshape(tex.size[1], tex.size[0])[::-1]
    pos, nrm = pipe.read_gbuffer()
    geo = pos[..., 3] != 0
    n_world = nrm[..., :3] @ frame.view[:3, :3]  # camera → world: Vᵀ·n, row vectors
    want = np.clip(0.5 + 0.5 * n_world[..., 1], 0, 1)
    assert np.abs(w[geo] - want[geo]).max() < 2e-5  # 16-bit normals, float32
    assert np.all(w[~geo] == -1.0)
    assert 0.0 <= w[geo].min() and w[geo].max() <= 1.0


def test_the_kept_term_follows_the_gbuffer_albedo_and_size(make_pipeline, stage):
    scene, size, camera, params = stage
    pipe = make_pipeline(scene, size, params)
    pipe.render(camera)
    first = pipe.image("lit")

    # σ dragged: the G-buffer is reused, the kept term too, and the image is a fresh one's.
    darker = params.replace(sigma=params["sigma"] * 4)
    pipe.set_params(darker)
    serial = pipe._gbuffer_serial
    pipe.render(camera, reuse_gbuffer=True)
    assert pipe._gbuffer_serial == serial  # kept: the case the kept term is for
    got = pipe.image("lit")
    fresh = make_pipeline(scene, size, darker)
    fresh.render(camera)
    np.testing.assert_array_equal(got, fresh.image("lit"))  # the same programs: exact
    assert np.mean(got.astype(float)) < np.mean(first.astype(float)) - 1.0  # σ shows

    # ρ changed (the same G-buffer): the kept weight serves, ρ applies as it is read.
    pale = darker.replace(albedo=0.3)
    pipe.set_params(pale)
    pipe.render(camera, reuse_gbuffer=True)
    got = pipe.image("lit")
    assert_same_image(got, direct(pipe, "lit"), "rho changed")

    # The camera moved: a new G-buffer, a new term.
    moved = replace(camera, position=tuple(np.asarray(camera.position) * 0.8))
    pipe.render(moved, reuse_gbuffer=True)
    assert_same_image(pipe.image("lit"), direct(pipe, "lit"), "camera moved")

    # Resized: a term of the new size.
    pipe.resize((160, 90))
    pipe.render(resolve_camera(scene, (160, 90)))
    img = pipe.image("lit")
    assert img.shape[:2] == (90, 160)
    assert_same_image(img, direct(pipe, "lit"), "resized")


def test_srgb_encoding_matches_the_exact_curve(ctx, programs):
    """composite.frag's polynomial sRGB encoding against the exact curve, on a ramp of every
    16-bit step of A through the raw view: each byte is the exactly rounded one except where
    the exact value lies within 0.01 of a step of a rounding boundary, and never off by more
    than one step."""
    from app.params import Params
    from app.passes.composite import CompositePass
    from app.passes.targets import float_texture

    w, h = 256, 256
    a = (np.arange(w * h, dtype=np.float64) / (w * h - 1)).reshape(h, w)
    ao = float_texture(ctx, (w, h), 2)
    ao.write(np.stack([a, -np.ones_like(a)], -1).astype(np.float32).tobytes())
    z = float_texture(ctx, (w, h), 1)
    z.write(np.full((h, w), -1.0, np.float32).tobytes())
    nrm = ctx.texture((w, h), 2, dtype="nu2")
    spp = float_texture(ctx, (w, h), 1)
    comp = CompositePass(ctx, programs)
    previous = ctx.fbo  # bound again below: the pass's own target is released with it
    try:
        img = comp.run(
            "raw",
            ao_raw=ao,
            ao_filtered=ao,
            z=z,
            normal=nrm,
            spp=spp,
            guard=0,
            camera_to_world=np.eye(3),
            params=Params(),
        )[::-1, :, 0].astype(np.float64)  # row 0 = top: back to the texture's rows
    finally:
        previous.use()
        comp.release()
        for t in (ao, z, nrm, spp):
            t.release()
    a32 = a.astype(np.float32).astype(np.float64)
    exact = 255.0 * np.where(a32 <= 0.0031308, 12.92 * a32, 1.055 * a32 ** (1 / 2.4) - 0.055)
    off = np.abs(img - np.round(exact))
    assert off.max() <= 1.0
    near_boundary = np.abs(exact - np.floor(exact) - 0.5) < 0.01
    assert np.all(off[~near_boundary] == 0)
    assert off.mean() < 1e-3


@pytest.mark.parametrize(
    "views", [["raw", "filtered", "lit"], ["env", "lod", "lit", "raw"], ["filtered"]]
)
def test_views_in_one_pass_are_the_views_one_by_one(make_pipeline, stage, ctx, views):
    scene, size, camera, params = stage
    pipe = make_pipeline(scene, size, params)
    pipe.render(camera)
    w, h = pipe.view_size(views[0])
    textures = [ctx.texture((w, h), 4, dtype="f1") for _ in views]
    try:
        pipe.images(views, textures)
        assert ctx.error == "GL_NO_ERROR", "images"
        for view, tex in zip(views, textures, strict=True):
            got = np.frombuffer(tex.read(), np.uint8).reshape(h, w, 4)[::-1, :, :3]
            assert_same_image(got, pipe.image(view), view)
            assert_same_image(got, direct(pipe, view), view)
    finally:
        for t in textures:
            t.release()


def test_views_in_one_pass_refuse_what_one_pass_cannot_draw(make_pipeline, stage, ctx):
    scene, size, camera, params = stage
    pipe = make_pipeline(scene, size, params)
    pipe.render(camera)
    tex = [ctx.texture(pipe.view_size("raw"), 4, dtype="f1") for _ in range(5)]
    try:
        with pytest.raises(ValueError, match="1 to 4"):
            pipe.images(["raw", "filtered", "lit", "env", "lod"], tex)
        with pytest.raises(ValueError, match="but full"):
            pipe.images(["raw", "full"], tex[:2])
        with pytest.raises(ValueError, match="targets"):
            small = ctx.texture((8, 8), 4, dtype="f1")
            pipe.images(["raw"], [small])
    finally:
        for t in tex:
            t.release()
