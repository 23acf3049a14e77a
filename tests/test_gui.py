"""The tuning GUI: its GUI-free parts here, its GL renderer on the session's EGL context, and the
window itself in a subprocess under an Xvfb this module starts.

Why a subprocess: this process holds a standalone EGL context (conftest.py), and a GLX window
made current on the same thread after it kills the process (moderngl-notes.md). The
subprocess, ``python -m app.commands.gui_selftest``, drives the real window with the ImGui test
engine and writes ``results.json``, screenshots and AO read-backs that the tests below check. In CI
(CI=true) a missing Xvfb fails these tests; elsewhere they are skipped with the reason.
"""

from __future__ import annotations

import json
import math
import os
import select
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from app import ROOT
from app.camera import Camera
from app.gui import param_ui, store
from app.gui.document import Document
from app.gui.orbit import Orbit, camera_from_json
from app.params import TABLE, ParamError, Params, scene_defaults

GUI_SIZE = (480, 270)  # render size for the GUI run (the window stays 1280×800)
WINDOW = (1280, 800)


# --- the parameter panel's specs ----------------------------------------------------------
@pytest.mark.parametrize("diagonal", [0.07, 17.4, 370.0])
def test_every_parameter_gets_a_valid_widget(diagonal):
    sd = scene_defaults(diagonal)
    grouped = [p for _, _, ps in param_ui.groups() for p in ps]
    assert [p.name for p in grouped] == sorted(
        (p.name for p in TABLE), key=[q.name for q in TABLE].index
    )
    for p in TABLE:
        assert p.symbol in param_ui.label(p) and p.label in param_ui.label(p)
        tip = param_ui.tooltip(p, sd)
        assert p.doc in tip and p.range_text() in tip
        if p.kind == "define":
            assert "recompiles" in tip
        if p.type in (int, float):
            d = param_ui.default_for(p, sd)
            rng = param_ui.slider_range(p, d)
            assert rng.lo < rng.hi
            assert rng.lo <= d <= rng.hi, (p.name, rng, d)
            # both ends are values the table accepts (a slider never offers an invalid one)
            p.coerce(int(rng.lo) if p.type is int else rng.lo)
            p.coerce(int(rng.hi) if p.type is int else rng.hi)
            if rng.log:
                assert rng.lo > 0


def test_scene_scaled_parameters_say_so():
    sd = scene_defaults(17.4)
    tip = param_ui.tooltip(next(p for p in TABLE if p.name == "sigma"), sd)
    assert f"Default: {sd['sigma']:.4g} for this scene" in tip


def test_artist_and_engine_parameters_are_grouped_apart():
    groups = {g: [p.name for p in ps] for g, _, ps in param_ui.groups()}
    assert {"r", "sigma", "k"} <= set(groups["artist"])
    assert {"beta", "epsilon", "s"} <= set(groups["engine"])
    assert not {"beta", "epsilon", "s"} & set(groups["artist"])


def test_define_neighbours_are_one_define_away():
    base = Params()
    seen = set()
    for q in param_ui.define_neighbours(base):
        diff = base.diff(q)
        assert len(diff) == 1, diff
        (name,) = diff
        assert next(p for p in TABLE if p.name == name).kind == "define"
        seen.add(name)
        assert param_ui.defines_key(q) != param_ui.defines_key(base)
    assert {"s", "max_bands", "filter_radius", "normals", "depth", "lod"} <= seen


# --- undo / redo / dirty -------------------------------------------------------------
def test_a_drag_is_one_undo_step_and_dirty_follows_the_file():
    p0 = Params()
    doc = Document(p0)
    assert not doc.dirty and not doc.can_undo()
    for sigma in (1.1, 1.2, 1.3):  # a drag: live edits, then the release commits
        doc.edit(p0.replace(sigma=sigma), final=False)
    doc.commit()
    assert doc.dirty and doc.params.sigma == 1.3
    doc.edit(doc.params.replace(k=2.0))
    assert doc.undo() and doc.params.k == 1.0 and doc.params.sigma == 1.3
    assert doc.undo() and doc.params == p0 and not doc.dirty
    assert not doc.undo()
    assert doc.redo() and doc.params.sigma == 1.3
    doc.saved_as(Path("x.json"))
    assert not doc.dirty and doc.title == "x.json"
    doc.edit(doc.params.replace(k=3.0))
    assert doc.title == "x.json *" and doc.changed_names() == ["k"]
    doc.edit(doc.params.replace(s=16))  # a new edit drops the redo branch
    assert not doc.can_redo()


def test_loading_a_preset_is_undoable():
    doc = Document(Params())
    doc.loaded(Params({"sigma": 2.0}), Path("p.json"))
    assert doc.path == Path("p.json") and not doc.dirty
    assert doc.undo() and doc.params == Params()


# --- the camera controller ---------------------------------------------------------------
BOUNDS = np.array([[-2.0, 0.0, -2.0], [2.0, 3.0, 2.0]])


def test_orbit_starts_exactly_at_the_given_camera():
    cam = Camera(
        (4.6, 3.2, 5.6), (0.2, 0.9, 0.2), fov_y=40.0, near=0.1, far=math.inf, up=(0.1, 1, 0)
    )
    o = Orbit.from_camera(cam, BOUNDS)
    assert o.camera() is cam  # no move yet: the CLI's camera, roll and clip planes included
    np.testing.assert_allclose(o.eye(), cam.position, atol=1e-12)


def test_orbit_pan_dolly_fly():
    o = Orbit.from_camera(Camera((0.0, 1.0, 5.0), (0.0, 1.0, 0.0)), BOUNDS)
    o.orbit(100, 0)
    assert o.start is None
    assert abs(np.linalg.norm(o.eye() - o.target) - 5.0) < 1e-9  # orbit keeps the distance
    assert o.yaw == pytest.approx(-100 * math.radians(0.4))
    o.orbit(0, 1e6)
    assert o.pitch <= math.radians(89.0)  # never over the pole
    t0 = o.target.copy()
    r, u, f = o.axes()
    o.pan(10, 0, 500)
    assert np.dot(o.target - t0, f) == pytest.approx(0, abs=1e-12)
    assert np.dot(o.target - t0, r) < 0  # dragging right moves the scene right
    d0 = o.distance
    o.dolly(1)
    assert o.distance == pytest.approx(0.9 * d0)
    t1 = o.target.copy()
    o.fly(1.0, 0, 0, seconds=1.0)
    assert np.dot(o.target - t1, o.axes()[2]) > 0
    cam = o.camera()
    assert 0 < cam.near < cam.far
    back = camera_from_json(o.to_json())
    assert back == cam


# --- the preset adapter ----------------------------------------------------------------
def test_store_round_trip_and_clear_errors(tmp_path):
    p = Params({"sigma": 2.5, "s": 16, "albedo": 0.5})
    path = store.save_preset(p, tmp_path / "a.json")
    loaded, _ = store.load_preset(path, {"albedo": 0.3})
    assert loaded == p.replace(albedo=0.3)  # tool state is not in a preset: the base keeps it
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "alchemy-ao-preset", "version": 1, "params": {"k": "a lot"}}')
    with pytest.raises(store.StoreError, match=r"bad\.json.*k"):
        store.load_preset(bad, Params())
    foreign = tmp_path / "foreign.json"
    foreign.write_text("{}")
    with pytest.raises(store.NotOurs):
        store.save_preset(p, foreign)
    assert foreign.read_text() == "{}"
    store.save_preset(p, foreign, force=True)
    cam = Camera((1.0, 2.0, 3.0), (0.0, 0.0, 0.0), fov_y=50.0, name="c")
    ws = store.save_workspace(
        tmp_path / "w.aoworkspace.json",
        params=p,
        scene=tmp_path / "s.glb",
        camera=cam,
        size=(320, 180),
        preset_file=path,
        gui={"views": {"layout": "single"}},
    )
    back = store.load_workspace(ws)
    assert back.camera == cam and back.params == p and back.size == (320, 180)
    assert back.gui == {"views": {"layout": "single"}} and back.preset_file.resolve() == path
    with pytest.raises(store.StoreError, match="workspace"):
        store.load_workspace(path)  # a preset is not a workspace


# --- the renderer on the session's EGL context -----------------------------------------------
class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_renderer_previews_while_interacting_then_refines_to_the_cli_frame(
    ctx, programs, make_pipeline
):
    from app.gui.renderer import SETTLE_S, Renderer
    from app.synthetic import wall_on_floor

    scene, cam = wall_on_floor()
    params = Params(scene_defaults(scene.diagonal))
    clock = Clock()
    r = Renderer(ctx, scene, (960, 540), params, programs, clock=clock)
    try:
        assert r.update(cam, params, ["filtered"], interacting=False) == "full"  # first frame
        dark = params.replace(sigma=params.sigma * 4)
        assert r.update(cam, dark, ["filtered"], interacting=True) == "preview"
        assert r.stats.size == r.preview_size() == (480, 270)  # never under 480×270
        assert "gbuffer" not in r.stats.times_ms or r.frames_rendered["preview"] == 1
        assert r.update(cam, dark, ["filtered"], interacting=True) == ""  # nothing changed
        assert not r.settled
        clock.t += SETTLE_S + 0.01
        assert r.update(cam, dark, ["filtered"], interacting=False) == "full"
        assert r.settled
        ours = r.read_ao("filtered")
        ref = make_pipeline(scene, (960, 540), dark)
        ref.render(cam)
        np.testing.assert_array_equal(ours, ref.read_ao("filtered"))
        assert r.mean("filtered") < 1.0
    finally:
        r.release()


def test_a_render_size_no_larger_than_the_preview_renders_every_change_in_full(ctx, programs):
    from app.gui.renderer import Renderer
    from app.synthetic import wall_on_floor

    scene, cam = wall_on_floor()
    params = Params(scene_defaults(scene.diagonal))
    r = Renderer(ctx, scene, (480, 270), params, programs, clock=Clock())
    try:
        assert r.update(cam, params, ["filtered"], interacting=False) == "full"
        dark = params.replace(sigma=params.sigma * 4)
        assert r.update(cam, dark, ["filtered"], interacting=True) == "full"
        assert r.settled and r.preview is None  # the frame is already the final one
        assert r.update(cam, dark, ["filtered"], interacting=False) == ""
    finally:
        r.release()


def test_renderer_keeps_the_last_good_frame_when_a_shader_fails(ctx, programs, monkeypatch):
    from app.gl.programs import ShaderCompileError
    from app.gui.renderer import Renderer
    from app.synthetic import wall_on_floor

    scene, cam = wall_on_floor()
    params = Params(scene_defaults(scene.diagonal))
    clock = Clock()
    r = Renderer(ctx, scene, (96, 54), params, programs, clock=clock)
    try:
        r.update(cam, params, ["filtered"], interacting=False)
        good = r.read_image("filtered").copy()
        real_get = programs.get

        def failing(vertex, fragment, defines=None):
            if defines and defines.get("SAMPLES") == 17:
                raise ShaderCompileError("alchemy.frag:1: error: broken on purpose")
            return real_get(vertex, fragment, defines)

        monkeypatch.setattr(programs, "get", failing)
        bad = params.replace(s=17)
        assert r.update(cam, bad, ["filtered"], interacting=False) == ""
        assert "broken on purpose" in r.error
        assert r.good_params == params
        np.testing.assert_array_equal(r.read_image("filtered"), good)  # the last good frame stays
        back = params.replace(s=13)
        assert r.update(cam, back, ["filtered"], interacting=False) == "full"  # no preview
        assert r.error is None and r.good_params == back
    finally:
        r.release()


def test_views_are_gpu_textures_and_frames_transfer_nothing(ctx, programs):
    """The views are composited into textures on the GPU and shown as they are: no read-back
    and no upload while σ is dragged or while nothing changes; one texel for the readout."""
    from app.gui.renderer import Renderer, Transfers, image
    from app.synthetic import wall_on_floor

    scene, cam = wall_on_floor()
    params = Params(scene_defaults(scene.diagonal))
    views = ["env", "raw", "filtered", "lit", "lod", "full"]
    r = Renderer(ctx, scene, (960, 540), params, programs, clock=Clock())
    try:
        assert r.update(cam, params, views, interacting=False) == "full"
        for v in views:
            assert r.is_gpu_view(v)
            np.testing.assert_array_equal(r.read_image(v), image(r.shown, v))  # bit for bit
        dragged = [params.replace(sigma=params.sigma * (1.5 + i)) for i in range(4)]
        with Transfers() as moved:
            for p in dragged:
                assert r.update(cam, p, views[:4], interacting=True) == "preview"
        with Transfers() as still:
            for _ in range(4):
                assert r.update(cam, dragged[-1], views[:4], interacting=True) == ""
        assert moved.calls == [] and still.calls == []
        # raw, filtered and lit follow σ at the preview size; env shows no AO: it keeps the
        # full frame's image instead of being composited again
        assert r.textures["raw"].size == r.textures["lit"].size == r.preview_size()
        assert r.textures["env"].size == (960, 540)
        np.testing.assert_array_equal(r.read_image("env"), image(r.full, "env"))
        np.testing.assert_array_equal(r.read_image("lit"), image(r.shown, "lit"))
        with Transfers() as probe:
            rgb = [r.pixel("lit", 10, 20) for _ in range(3)]
        assert probe.calls == ["Framebuffer.read"]  # one texel, read once
        assert rgb[0] == tuple(int(c) for c in r.read_image("lit")[20, 10])
    finally:
        r.release()


def test_reused_gbuffer_gives_the_same_ao(make_pipeline):
    from app.synthetic import wall_on_floor

    scene, cam = wall_on_floor()
    params = Params(scene_defaults(scene.diagonal))
    a = make_pipeline(scene, (96, 54), params)
    a.render(cam)
    a.set_params(params.replace(sigma=params.sigma * 3))
    frame = a.render(cam, timed=True, reuse_gbuffer=True)
    assert "gbuffer" not in frame.times_ms
    b = make_pipeline(scene, (96, 54), params.replace(sigma=params.sigma * 3))
    b.render(cam)
    np.testing.assert_array_equal(a.read_ao("filtered"), b.read_ao("filtered"))
    moved = Camera((cam.position[0] + 0.5, *cam.position[1:]), cam.target, cam.fov_y)
    frame = a.render(moved, timed=True, reuse_gbuffer=True)
    assert "gbuffer" in frame.times_ms  # a new camera always redraws it


# --- the window (subprocess, Xvfb) ----------------------------------------------------------
def _missing(what: str) -> None:
    if os.environ.get("CI"):
        pytest.fail(f"CI needs {what} for the GUI tests (scripts/test.sh installs xvfb xauth)")
    pytest.skip(f"{what} is not installed (apt-get install xvfb)")


@pytest.fixture(scope="module")
def xdisplay():
    """A private Xvfb, its display number read from -displayfd."""
    exe = shutil.which("Xvfb")
    if exe is None:
        _missing("Xvfb")
    rfd, wfd = os.pipe()
    proc = subprocess.Popen(
        [
            exe,
            "-displayfd",
            str(wfd),
            "-screen",
            "0",
            f"{WINDOW[0]}x{WINDOW[1]}x24",
            "-nolisten",
            "tcp",
        ],
        pass_fds=(wfd,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(wfd)
    number = b""
    while not number.endswith(b"\n"):
        ready, _, _ = select.select([rfd], [], [], 30.0)
        chunk = os.read(rfd, 16) if ready else b""
        if not chunk:
            proc.kill()
            pytest.fail("Xvfb did not report a display number within 30 s")
        number += chunk
    os.close(rfd)
    yield f":{number.decode().strip()}"
    proc.terminate()
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()


def _env(display: str | None) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    if display:
        env["DISPLAY"] = display
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env["AOSTUDIO_NATIVE_DIALOGS"] = "0"
    return env


@pytest.fixture(scope="module")
def gui(xdisplay, tmp_path_factory) -> dict:
    """Run the GUI once under the test engine; every test below reads what it recorded."""
    out = tmp_path_factory.mktemp("gui")
    size = f"{GUI_SIZE[0]}x{GUI_SIZE[1]}"
    proc = subprocess.run(
        [sys.executable, "-m", "app.commands.gui_selftest", "--out", str(out), "--size", size],
        env=_env(xdisplay),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    results_file = out / "results.json"
    res = json.loads(results_file.read_text()) if results_file.exists() else {}
    if proc.returncode != 0 or not res.get("ok"):
        tail = (proc.stdout + proc.stderr)[-4000:]
        pytest.fail(
            f"the GUI run failed (exit {proc.returncode}) after steps {res.get('steps')}:\n"
            f"{res.get('failure', '')}\n{tail}"
        )
    res["out"] = out
    return res


def test_gui_opens_the_default_scene_with_the_clis_parameters(gui):
    start = gui["start"]
    assert Path(start["scene"]).name == "gear_stage.glb"
    assert start["size"] == list(GUI_SIZE)
    from app.scene import load_scene

    sd = scene_defaults(load_scene(start["scene"]).diagonal)
    assert start["params"] == dict(Params(sd))
    assert "llvmpipe" in gui["renderer"] or gui["renderer"]


def test_dragging_sigma_up_darkens_the_ao_view(gui):
    assert gui["sigma_after"] > gui["sigma_before"] * 1.5
    assert gui["mean_after_drag"] < gui["start_mean_filtered"] - 0.02
    assert gui["dirty_after_drag"]


def test_undo_and_redo_of_the_drag(gui):
    assert gui["sigma_after_undo"] == gui["sigma_before"]
    assert gui["sigma_after_redo"] == gui["sigma_after"]


def test_switching_views(gui):
    assert gui["layout"] == "single" and gui["main_view"] == "raw"
    assert gui["mean_raw"] < gui["mean_after_drag"]  # raw AO is darker than filtered-lit
    assert gui["wipe"] == [True, "lit", "raw"]
    assert gui["zoom"] == 8.0
    g = round(20 * GUI_SIZE[1] / 720)  # the guard band at this height
    assert gui["full_view_size"] == [GUI_SIZE[0] + 2 * g, GUI_SIZE[1] + 2 * g]


def test_saved_preset_reads_back(gui):
    from app import presets

    assert gui["doc_path"] == gui["saved_path"] and not gui["dirty_after_save"]
    values = presets.load_values(gui["saved_path"])
    at_save = gui["params_at_save"]
    assert set(values) == set(presets.EXPORTED)  # an engine preset: every engine field
    assert values == {k: at_save[k] for k in presets.EXPORTED}


def test_broken_preset_shows_the_error_and_keeps_the_parameters(gui):
    banner = gui["broken_banner"]
    assert "broken.json" in banner and "sigma" in banner and "previous parameters stay" in banner
    assert gui["params_after_broken"] == gui["params_before_broken"]


def test_broken_gltf_shows_the_error_and_keeps_the_scene(gui):
    assert "broken.glb" in gui["bad_gltf_banner"]
    assert gui["scene_after_bad_gltf"] == gui["scene_before_bad_gltf"]


def test_unsaved_edits_ask_before_they_are_lost(gui):
    assert gui["dirty_after_k"] and gui["k_edited"] == 2.5
    assert gui["confirm_shown"]
    assert gui["k_after_cancel"] == 2.5  # cancel keeps the edit
    assert gui["k_after_discard"] == 1.0 and not gui["dirty_after_reload"]


def test_camera_moves_and_the_workspace_keeps_it(gui):
    assert gui["fly_forward"] > 0.1
    assert abs(gui["yaw_change"]) > 0.1
    ws = store.load_workspace(gui["workspace"])
    assert ws.camera == camera_from_json(gui["camera_after_reset"])
    assert ws.camera.name == "fit"


def test_the_views_on_screen_are_the_gpu_composites_and_nothing_is_read_back(gui):
    # mouse resting on a view, nothing changing; then σ changed in every frame
    assert gui["still_frames_transfers"] == [], gui["still_frames_transfer_callers"]
    assert gui["sigma_frames_transfers"] == [], gui["sigma_frames_transfer_callers"]
    assert gui["sigma_frames_rendered"] >= 15
    assert gui["drawn_views"] == sorted(["env", "raw", "filtered", "lit"])
    assert all(gui["drawn_are_gpu_views"].values()), gui["drawn_are_gpu_views"]
    assert all(gui["gpu_view_is_the_composite"].values()), gui["gpu_view_is_the_composite"]
    assert " px (" in gui["hover_text"] and "rgb" in gui["hover_text"]


def test_the_lod_key_shows_the_colours_of_the_lod_view(gui):
    shot = np.asarray(Image.open(gui["shot_lod"]).convert("RGB"))
    swatches = gui["lod_swatches"]
    key = {tuple(rgb) for _, _, rgb in swatches}
    for x, y, rgb in swatches:
        assert tuple(int(c) for c in shot[int(y), int(x)]) == tuple(rgb)  # as drawn
    shown = {tuple(c) for c in gui["lod_view_colours"]}
    assert len(shown - {(0, 0, 0)}) >= 1
    assert shown <= key  # every colour in the view is in its key, black (0 samples) included


def test_the_decomposition_panel_shows_the_parts_once_the_reference_converges(gui):
    """ "Where the error comes from": opened in the grid (no reference view on screen), it waits
    for the live reference's 64 rays/px, then shows aostudio errors' parts of this frame."""
    first = gui["decomposition_first_status"]
    assert first.startswith("waiting for the reference to converge (") and first.endswith(
        "/64 rays)"
    )
    assert gui["decomposition_stage"] == "done", gui["decomposition_error"]
    assert gui["decomposition_error"] is None and gui["decomposition_banner"] is None
    assert gui["decomposition_reference_rays"] == 64
    assert gui["decomposition_world_from_live"]  # the live reference is the world truth
    assert gui["decomposition_params_are_the_start"]
    assert gui["decomposition_size"] == list(GUI_SIZE)
    stats = gui["decomposition_stats"]
    parts = ("screen_space", "estimator", "noise", "filter")
    assert gui["decomposition_sum_error"] <= 1e-5
    assert sum(stats[p]["share"] for p in parts) == pytest.approx(1.0, abs=1e-9)
    assert sum(stats[p]["mean"] for p in parts) == pytest.approx(stats["total"]["mean"], abs=1e-9)
    assert 0 < stats["total"]["rmse"] < 0.25
    # The total's map is the Error view's image; each thumbnail's texture holds its map.
    assert gui["decomposition_total_is_error_view"]
    assert all(gui["decomposition_textures"].values()), gui["decomposition_textures"]
    # In the screenshot: five thumbnails side by side, in the error key's reds and blues.
    shot = np.asarray(Image.open(gui["shot_decomposition"]).convert("RGB")).astype(int)
    thumbs = gui["decomposition_thumbs"]
    assert list(thumbs) == ["total", *parts]
    for part, (x, y, w, h) in thumbs.items():
        tile = shot[int(y) + 1 : int(y + h) - 1, int(x) + 1 : int(x + w) - 1]
        assert tile.std() > 10, part
    reds = sum(
        int((t[..., 0] > t[..., 2] + 60).sum())
        for t in (shot[int(y) : int(y + h), int(x) : int(x + w)] for x, y, w, h in thumbs.values())
    )
    assert reds > 20
    # An edit drops the result at once (recomputed for the new parameters).
    stage, dropped = gui["decomposition_after_edit"]
    assert dropped and stage in ("waiting", "rendering")


def test_screenshots_show_the_window(gui):
    shots = sorted(Path(gui["out"]).glob("*.png"))
    assert len(shots) >= 10
    for shot in shots:
        img = np.asarray(Image.open(shot).convert("RGB"))
        assert img.shape == (WINDOW[1], WINDOW[0], 3)
        assert img.std() > 20  # not a blank frame
    # The start screenshot shows the AO views: the right part holds bright rendered pixels.
    start = np.asarray(Image.open(gui["shot_start"]).convert("L"), dtype=np.float32)
    assert (start[150:700, 450:1250] > 200).mean() > 0.3


def _cli_ao(tmp_path: Path, *args: str) -> np.ndarray:
    out = tmp_path / "cli.npy"
    size = f"{GUI_SIZE[0]}x{GUI_SIZE[1]}"
    subprocess.run(
        [sys.executable, "-m", "app.cli", "render", *args, "--size", size, "--view", "filtered"]
        + ["--out", str(out)],
        env=_env(None),
        cwd=ROOT,
        check=True,
        capture_output=True,
        timeout=300,
    )
    return np.load(out)


def test_gui_and_cli_give_identical_ao(gui, tmp_path):
    """The GUI's full-resolution read-back vs `aostudio render` with the preset it saved."""
    cam = gui["end_state"]["camera"]
    start_cam = gui["start"]["camera"]
    assert cam == start_cam  # the CLI's default camera: the GUI had not moved it yet
    gui_ao = np.load(gui["end_ao"])
    cli_ao = _cli_ao(tmp_path, "--preset", gui["saved_path"])
    assert gui_ao.shape == (GUI_SIZE[1], GUI_SIZE[0])
    assert np.abs(gui_ao - cli_ao).max() <= 1e-6
    assert gui_ao.std() > 0.05  # a real AO image, not a constant


def test_gui_start_frame_matches_a_headless_pipeline(gui, make_pipeline):
    from app.scene import load_scene

    scene = load_scene(gui["start"]["scene"])
    pipe = make_pipeline(scene, GUI_SIZE, Params(gui["start"]["params"]))
    pipe.render(camera_from_json(gui["start"]["camera"]))
    np.testing.assert_allclose(np.load(gui["start_ao"]), pipe.read_ao("filtered"), atol=1e-6)


def test_screenshot_without_any_display(tmp_path):
    """`aostudio gui --screenshot` with no X at all: GLFW's null platform and EGL."""
    out = tmp_path / "window.png"
    proc = subprocess.run(
        [sys.executable, "-m", "app.cli", "gui", "--size", "160x90", "--window", "800x500"]
        + ["--screenshot", str(out)],
        env=_env(None),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape == (500, 800, 3) and img.std() > 20


def test_gui_without_a_display_says_how_to_get_one():
    from app.cli import main

    env_backup = {k: os.environ.pop(k) for k in ("DISPLAY", "WAYLAND_DISPLAY") if k in os.environ}
    try:
        assert main(["gui"]) == 2
    finally:
        os.environ.update(env_backup)


def test_bad_set_value_is_refused_before_any_window():
    with pytest.raises(ParamError):
        Params({"sigma": -1})


def test_the_motion_section_plays_a_path_and_shows_its_flicker(gui):
    """In motion (app/gui/motion_view.py): Play renders the path one frame per window frame
    (the window stays live), shows the Flicker view and, at the end, the figures; an edit
    drops them."""
    assert gui["motion_error"] is None
    assert gui["motion_frames_done"] == 12 and gui["motion_figures"]
    assert set(gui["motion_frame_steps"]) <= {0, 1}
    fig = next(iter(gui["motion_figures"].values()))
    assert 0 < fig["flicker"]["rms"] < 0.2 and fig["view_dependence"]["rms"] is not None
    assert set(gui["motion_images"]) == {"flicker", "lit"}
    assert gui["motion_after_edit"] == [True, 0]
    assert Path(gui["shot_motion"]).is_file()
