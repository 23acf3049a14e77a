"""Drive the studio with the ImGui test engine, as an artist would, and record what happened.

    python -m app.commands.gui_selftest --out DIR [--size WxH] [--bench-only]

Needs a display (the tests start Xvfb) or ``--null-platform`` (GLFW's null platform + EGL).
It runs in its own process: the test suite's other tests hold a standalone EGL context, and a
GLX window after that on the same thread kills the process (moderngl-notes.md).

Writes ``DIR/results.json`` (every value the tests assert on), screenshots ``DIR/NN_*.png``,
``DIR/ao_*.npy`` read back from the GUI's full-resolution pipeline, and the presets it saved.
The script never touches GL itself: it runs on the test engine's coroutine thread, and asks the
GUI thread for read-backs through :meth:`Studio.call_soon`.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import traceback
from pathlib import Path

from imgui_bundle import hello_imgui, imgui  # isort: skip  (imgui_bundle before glfw)
import numpy as np
from imgui_bundle.immapp import testing

from app.algorithms import PRIMARY

SETTLE_TIMEOUT_S = 60.0


class Script:
    def __init__(self, app, out: Path, bench: bool = False, bench_only: bool = False):
        self.app = app
        self.out = out
        self.bench = bench or bench_only
        self.bench_only = bench_only
        self.results: dict = {"steps": []}
        self.shots = 0

    # -- helpers -------------------------------------------------------------------------
    def step(self, name: str) -> None:
        self.results["steps"].append(name)
        print(f"selftest: {name}", flush=True)

    def settle(self, ctx, timeout: float = SETTLE_TIMEOUT_S) -> None:
        """Yield frames until the full-resolution frame for the current state is on screen."""
        t0 = time.time()
        ctx.yield_(2)
        while time.time() - t0 < timeout:
            r = self.app.session.renderer
            if r is not None and r.settled and not self.app.interacting:
                ctx.yield_(2)
                return
            ctx.yield_()
        raise AssertionError(f"the views did not settle within {timeout:.0f} s")

    def on_gui(self, ctx, fn):
        """Run ``fn`` on the GUI thread (GL work) and wait for it."""
        box = []
        ev = self.app.call_soon(lambda: box.append(fn()))
        t0 = time.time()
        while not ev.is_set():
            ctx.yield_()
            if time.time() - t0 > SETTLE_TIMEOUT_S:
                raise AssertionError("the GUI thread did not run the request")
        return box[0] if box else None

    def shot(self, ctx, name: str) -> str:
        self.shots += 1
        path = self.out / f"{self.shots:02d}_{name}.png"
        testing.capture(ctx, str(path))
        return str(path)

    def combo(self, ctx, combo: str, item: str) -> None:
        """Open a combo of the Views window and pick an item (by its label)."""
        ctx.item_click(f"//Views/{combo}")
        ctx.yield_()
        ctx.item_click(f"//$FOCUSED/{item}")
        ctx.yield_()

    def mean(self, ctx, view: str = "filtered") -> float:
        m = self.on_gui(
            ctx, lambda: self.app.session.renderer.mean(view)
        )  # a read-back: GUI thread
        assert m is not None, f"view {view} is not on screen"
        return m

    def save_ao(self, ctx, name: str) -> str:
        path = self.out / f"ao_{name}.npy"
        ao = self.on_gui(ctx, lambda: self.app.session.renderer.read_ao("filtered"))
        np.save(path, ao)
        return str(path)

    def state(self) -> dict:
        app = self.app
        return {
            "params": dict(app.session.params),
            "camera": app.session.orbit.to_json(),
            "size": list(app.session.renderer.size),
            "scene": str(app.session.scene_path),
        }

    # -- the run -------------------------------------------------------------------------
    def __call__(self, ctx) -> None:
        try:
            self.run(ctx)
        except BaseException:
            self.results["failure"] = traceback.format_exc()
            raise
        finally:
            self.results["fps"] = self.app.frames.summary()
            (self.out / "results.json").write_text(json.dumps(self.results, indent=2, default=str))

    def run(self, ctx) -> None:
        app, res = self.app, self.results
        engine_io = imgui.test_engine.get_io(hello_imgui.get_imgui_test_engine())
        engine_io.config_verbose_level = imgui.test_engine.TestVerboseLevel.warning
        engine_io.config_verbose_level_on_error = imgui.test_engine.TestVerboseLevel.info
        engine_io.config_watchdog_warning = 600.0
        engine_io.config_watchdog_kill_test = 900.0
        self.step("open the default scene")
        self.settle(ctx)
        res["start"] = self.state()
        res["renderer"] = app.renderer_name
        res["start_mean_filtered"] = self.mean(ctx)
        res["start_ao"] = self.save_ao(ctx, "start")
        res["shot_start"] = self.shot(ctx, "start")
        if self.bench:
            self.bench_drag(ctx)
        if self.bench_only:
            return

        self.step("the views are GPU textures: no read-back or upload in steady frames")
        self.gpu_views(ctx)

        self.step("drag the σ slider to the right")
        sigma0 = app.session.params.sigma
        ctx.item_drag_with_delta("//Parameters/###sigma", (45, 0))
        self.settle(ctx)
        res["sigma_before"], res["sigma_after"] = sigma0, app.session.params.sigma
        res["mean_after_drag"] = self.mean(ctx)
        res["dirty_after_drag"] = app.session.doc.dirty
        res["shot_sigma"] = self.shot(ctx, "sigma_dragged")

        self.step("undo and redo the drag")
        ctx.item_click("//Parameters/Undo")
        ctx.yield_(2)
        res["sigma_after_undo"] = app.session.params.sigma
        ctx.item_click("//Parameters/Redo")
        ctx.yield_(2)
        res["sigma_after_redo"] = app.session.params.sigma
        self.settle(ctx)

        self.step("switch views: single raw AO, A/B wipe, pixel zoom, LOD, guard band")
        ctx.item_click("//Views/Single")
        self.combo(ctx, "View", "Raw AO")
        self.settle(ctx)
        res["main_view"] = app.viewer.state.main
        res["layout"] = app.viewer.state.layout
        res["mean_raw"] = self.mean(ctx, "raw")
        res["shot_single_raw"] = self.shot(ctx, "single_raw")
        self.combo(ctx, "View", "Environment × filtered AO")
        ctx.item_click("//Views/###wipe")
        self.combo(ctx, "B", "Raw AO")
        self.settle(ctx)
        res["wipe"] = [app.viewer.state.wipe, app.viewer.state.main, app.viewer.state.wipe_b]
        res["shot_wipe"] = self.shot(ctx, "wipe_lit_vs_raw")
        self.combo(ctx, "Zoom", "8:1")
        ctx.yield_(3)
        res["zoom"] = app.viewer.state.zoom
        res["shot_zoom"] = self.shot(ctx, "zoom_8x")
        self.combo(ctx, "Zoom", "fit")
        ctx.item_click("//Views/###wipe")
        self.combo(ctx, "View", "Samples per pixel (shader LOD)")
        self.settle(ctx)
        res["shot_lod"] = self.shot(ctx, "lod")
        res["lod_swatches"] = app.viewer.lod_swatches
        lod = self.on_gui(ctx, lambda: app.session.renderer.read_image("lod"))
        res["lod_view_colours"] = np.unique(lod.reshape(-1, 3), axis=0).tolist()
        self.combo(ctx, "View", "Full frame with guard band")
        self.settle(ctx)
        res["full_view_size"] = list(app.session.renderer.textures["full"].size)
        res["shot_full"] = self.shot(ctx, "guard_band")
        ctx.item_click("//Views/Grid")
        self.settle(ctx)

        self.step("the live reference and its error map")
        ctx.item_click("//Views/Single")
        self.combo(ctx, "View", "Reference (ray-traced)")
        self.settle(ctx)
        t0 = time.time()
        while time.time() - t0 < SETTLE_TIMEOUT_S:
            snap = app.analyses.live.snapshot()
            if snap is not None and snap.rays >= 4 and "reference" in app.session.renderer.textures:
                break
            ctx.yield_()
        snap = app.analyses.live.snapshot()
        res["reference_rays"] = snap.rays if snap else 0
        res["reference_mean"] = float(snap.mean[snap.mask].mean()) if snap else None
        res["reference_error"] = app.analyses.live.error
        res["shot_reference"] = self.shot(ctx, "reference")
        ctx.item_click("//Views/###wipe")
        self.combo(ctx, "B", "Error: Alchemy − reference")
        ctx.yield_(3)
        self.settle(ctx)
        res["error_view"] = "error" in app.session.renderer.textures
        ctx.item_input_value("//Parameters/###s", 6)  # a cheaper variant: a second point
        self.settle(ctx)
        ctx.yield_(3)
        res["accuracy_points"] = [v[:2] for v in app.analyses.accuracy_points.values()]
        ctx.item_click("//Parameters/###group_engine")  # fold it: the timings and chart show
        box = ctx.item_info("//Views").rect_full
        ctx.mouse_move_to_pos((box.max.x - 40, box.min.y + 40))
        ctx.yield_(3)
        res["shot_error"] = self.shot(ctx, "reference_vs_error")
        ctx.item_click("//Parameters/###group_engine")
        ctx.item_click("//Views/###wipe")
        ctx.item_click("//Views/Grid")
        self.settle(ctx)

        self.step("where the error comes from: the decomposition once the reference converges")
        self.decomposition(ctx)

        self.step("in motion: play an orbit, the Flicker view and the path's figures")
        self.motion(ctx)

        self.step("save the preset as a file and read it back")
        saved = self.out / "tuned.json"
        ctx.item_click("//Parameters/Save as…")
        ctx.yield_(2)
        ctx.item_input_value("//$FOCUSED/###path", str(saved))  # types it and presses Enter
        ctx.yield_(3)
        res["saved_path"] = str(saved)
        res["doc_path"] = str(app.session.doc.path)
        res["dirty_after_save"] = app.session.doc.dirty
        res["params_at_save"] = dict(app.session.params)

        self.step("load a broken preset: the error shows, the parameters stay")
        broken = self.out / "broken.json"
        broken.write_text('{"format": "alchemy-ao-preset", "version": 1, "params": {"sigma": -1}}')
        before = dict(app.session.params)
        ctx.item_click("//Parameters/Open…")
        ctx.yield_(2)
        ctx.item_click("//$FOCUSED/###path")
        ctx.key_chars_replace(str(broken))
        ctx.item_click("//$FOCUSED/###path_ok")
        self.settle(ctx)
        res["broken_banner"] = app.banner
        res["params_after_broken"] = dict(app.session.params)
        res["params_before_broken"] = before
        res["shot_broken"] = self.shot(ctx, "broken_preset")
        ctx.item_click("//Views/###dismiss_error")

        self.step("drop a broken glTF: the error shows, the scene stays")
        bad = self.out / "broken.glb"
        bad.write_bytes(b"glTF\x02\x00\x00\x00garbage")
        scene_before = str(app.session.scene_path)
        self.on_gui(ctx, lambda: app.session.on_drop([str(bad)]))
        self.settle(ctx)
        res["bad_gltf_banner"] = app.banner
        res["scene_after_bad_gltf"] = str(app.session.scene_path)
        res["scene_before_bad_gltf"] = scene_before
        ctx.item_click("//Views/###dismiss_error")

        self.step("edit k, then open the saved preset: confirm, cancel, confirm, discard")
        ctx.item_input_value("//Parameters/###k", 2.5)
        ctx.yield_(2)
        res["k_edited"] = app.session.params.k
        res["dirty_after_k"] = app.session.doc.dirty
        ctx.item_click("//Parameters/Open…")
        ctx.yield_(2)
        ctx.item_input_value("//$FOCUSED/###path", str(saved))
        ctx.yield_(3)
        res["confirm_shown"] = app.ui.confirm is not None or imgui.is_popup_open(
            "###confirm", imgui.PopupFlags_.any_popup_id
        )
        res["shot_confirm"] = self.shot(ctx, "confirm_unsaved")
        ctx.item_click("//$FOCUSED/###confirm_cancel")
        ctx.yield_(2)
        res["k_after_cancel"] = app.session.params.k
        ctx.item_click("//Parameters/Open…")
        ctx.yield_(2)
        ctx.item_input_value("//$FOCUSED/###path", str(saved))
        ctx.yield_(3)
        ctx.item_click("//$FOCUSED/###confirm_yes")
        self.settle(ctx)
        res["k_after_discard"] = app.session.params.k
        res["dirty_after_reload"] = app.session.doc.dirty

        self.step("the GUI's AO for the saved preset and the start camera (vs the CLI)")
        res["end_state"] = self.state()
        res["end_ao"] = self.save_ao(ctx, "saved_preset")

        self.step("fly forward with W")
        box = ctx.item_info("//Views").rect_full
        centre = ((box.min.x + box.max.x) / 2, (box.min.y + box.max.y) / 2)
        ctx.mouse_move_to_pos(centre)
        target0 = list(app.session.orbit.target)
        ctx.key_down(imgui.Key.w)
        ctx.yield_(6)
        ctx.key_up(imgui.Key.w)
        self.settle(ctx)
        res["fly_moved"] = float(np.linalg.norm(np.subtract(app.session.orbit.target, target0)))
        res["fly_forward"] = float(
            np.dot(np.subtract(app.session.orbit.target, target0), app.session.orbit.axes()[2])
        )

        self.step("orbit, dolly and reset the camera")
        yaw0 = app.session.orbit.yaw
        ctx.mouse_move_to_pos(centre)
        ctx.mouse_drag_with_delta((80, -20))
        self.settle(ctx)
        res["yaw_change"] = app.session.orbit.yaw - yaw0
        res["shot_orbit"] = self.shot(ctx, "orbit")
        ctx.mouse_move_to_pos(centre)
        ctx.key_press(imgui.Key.f)
        self.settle(ctx)
        res["camera_after_reset"] = app.session.orbit.to_json()
        self.step("save the workspace with the camera")
        ws = self.out / "session.aoworkspace.json"
        self.on_gui(ctx, lambda: app.session.save_workspace(ws))
        res["workspace"] = str(ws)
        res["shot_end"] = self.shot(ctx, "end")
        res["messages"] = [m[:2] for m in app.messages]
        res["ok"] = True

    def decomposition(self, ctx) -> None:
        """Open the "Where the error comes from" panel in the grid (no reference view on
        screen: the panel starts the live reference itself), wait for the reference to
        converge and the parts to be computed, then edit k: the result is dropped."""
        from app.gui.live_reference import error_image

        app, res = self.app, self.results
        d = app.analyses.decomposition
        # At the start's parameters (undone at the end), for the screenshot in docs/gui.md.
        self.on_gui(ctx, lambda: app.session.doc.edit(app.session.doc.saved, final=True))
        self.settle(ctx)
        # Fold what is above the panel, so that the screenshot shows it.
        folds = ("###group_artist", "###group_engine", "###timings")
        for f in folds:
            ctx.item_click(f"//Parameters/{f}")
        ctx.item_click("//Parameters/###decomposition")
        ctx.yield_(3)
        res["decomposition_first_status"] = d.status
        t0 = time.time()
        while d.stage not in ("done", "failed") and time.time() - t0 < 300:
            snap = app.analyses.live.snapshot()
            if snap is not None and snap.rays < app.analyses.live.rays_target:
                res["decomposition_waiting_status"] = d.status
            ctx.yield_()
        res["decomposition_seconds"] = time.time() - t0
        res["decomposition_stage"] = d.stage
        res["decomposition_error"] = d.error
        res["decomposition_banner"] = app.banner
        if d.result is not None:
            snap = app.analyses.live.snapshot()
            res["decomposition_reference_rays"] = snap.rays if snap else 0
            res["decomposition_world_from_live"] = d.result.world_from_live
            m = d.result.methods[PRIMARY.name]
            res["decomposition_stats"] = m.stats
            res["decomposition_sum_error"] = m.sum_error
            res["decomposition_size"] = list(m.maps["total"].shape[::-1])
            res["decomposition_params_are_the_start"] = app.session.params == app.session.doc.saved

            def thumbnails():
                """The total's map is the Error view's image, bit for bit (same key, same
                F − W), and every thumbnail's texture holds its map."""
                total = d.image(PRIMARY.name, "total")
                view = error_image(
                    app.session.renderer.read_ao("filtered"), app.analyses.live.snapshot()
                )
                same = {}
                for part in ("total", "screen_space", "estimator", "noise", "filter"):
                    tex = d.texture(app.ctx, PRIMARY.name, part)
                    h, w = d.result.mask.shape
                    img = np.frombuffer(tex.read(), np.uint8).reshape(h, w, 3)[::-1]
                    same[part] = bool(np.array_equal(img, d.image(PRIMARY.name, part)))
                return bool(np.array_equal(total, view)), same

            res["decomposition_total_is_error_view"], res["decomposition_textures"] = self.on_gui(
                ctx, thumbnails
            )
        box = ctx.item_info("//Views").rect_full
        ctx.mouse_move_to_pos((box.max.x - 40, box.min.y + 40))
        ctx.yield_(3)
        res["shot_decomposition"] = self.shot(ctx, "decomposition")
        res["decomposition_thumbs"] = dict(app.ui.extra.get("decomposition_thumbs", {}))
        k0 = app.session.params.k
        self.on_gui(
            ctx, lambda: app.session.edit(app.session.params.replace(k=k0 * 1.5), final=True)
        )
        ctx.yield_(2)
        res["decomposition_after_edit"] = [d.stage, d.result is None]
        self.on_gui(ctx, app.session.undo)  # k
        self.on_gui(ctx, app.session.undo)  # back to the parameters of the steps before
        ctx.item_click("//Parameters/###decomposition")
        for f in folds:
            ctx.item_click(f"//Parameters/{f}")
        self.settle(ctx)

    def motion(self, ctx) -> None:
        """Open the In motion section with the parameters folded, play the default orbit to
        its end (one path frame per window frame), take the screenshot, then edit s: the
        figures are dropped."""
        app, res = self.app, self.results
        m = app.analyses.motion
        folds = ("###group_artist", "###group_engine", "###timings")
        for f in folds:
            ctx.item_click(f"//Parameters/{f}")
        ctx.item_click("//Parameters/###motion")
        ctx.yield_(3)
        ctx.item_click("//Parameters/###motion_play")
        t0 = time.time()
        frames = []
        while m.summary is None and not m.error and time.time() - t0 < 180:
            frames.append(m.frames_done)
            ctx.yield_()
        res["motion_seconds"] = time.time() - t0
        res["motion_error"] = m.error
        res["motion_frames_done"] = m.frames_done
        # Each window frame adds at most one frame of the path.
        res["motion_frame_steps"] = sorted(
            {b - a for a, b in zip(frames[:-1], frames[1:], strict=True)}
        )
        res["motion_figures"] = None if m.summary is None else m.summary["methods"]
        ctx.yield_(3)
        res["motion_images"] = dict(app.ui.extra.get("motion_images", {}))
        res["shot_motion"] = self.shot(ctx, "motion")
        s0 = app.session.params.s
        self.on_gui(
            ctx, lambda: app.session.edit(app.session.params.replace(s=max(3, s0 // 2)), final=True)
        )
        ctx.yield_(3)
        res["motion_after_edit"] = [m.summary is None, m.frames_done]
        self.on_gui(ctx, app.session.undo)
        ctx.item_click("//Parameters/###motion")
        for f in folds:
            ctx.item_click(f"//Parameters/{f}")
        self.settle(ctx)

    def gpu_views(self, ctx, n: int = 20) -> None:
        """Count moderngl's CPU↔GPU transfers during ``n`` still frames (the mouse resting on
        a view: its pixel readout reads one texel once) and during ``n`` frames that each
        change σ (a new preview each frame), and check that what ImGui draws are the
        composite pass's own textures, holding the composite's image bit for bit."""
        from app.gui.renderer import Transfers, image

        app, res = self.app, self.results
        box = ctx.item_info("//Views").rect_full
        (x, y), (w, h) = app.viewer.rects["lit"]
        ctx.mouse_move_to_pos((x + w / 3, y + h / 2))
        t0 = time.time()
        while not app.session.renderer.still and time.time() - t0 < SETTLE_TIMEOUT_S:
            ctx.yield_()  # the status line's mean reads the still frame back once
        ctx.yield_(3)
        with Transfers() as still:
            ctx.yield_(n)
        res["still_frames_transfers"] = still.calls
        res["still_frames_transfer_callers"] = still.callers
        res["hover_text"] = app.viewer.hover_text
        drawn = dict(app.viewer.drawn)
        r = app.session.renderer
        res["drawn_views"] = sorted(drawn)
        res["drawn_are_gpu_views"] = {
            v: glo == r.textures[v].glo and r.is_gpu_view(v) for v, glo in drawn.items()
        }

        def same_as_composite():
            return {
                v: bool(np.array_equal(r.read_image(v), image(r.shown, v)))
                for v in app.viewer.state.primary()
            }

        res["gpu_view_is_the_composite"] = self.on_gui(ctx, same_as_composite)
        ctx.mouse_move_to_pos((box.min.x - 200, box.min.y + 20))  # off the views
        ctx.yield_(2)
        sigma0 = app.session.params.sigma
        first = len(app.frames.log)
        with Transfers() as dragged:
            for i in range(n):
                app.call_soon(
                    lambda i=i: app.session.edit(
                        app.session.params.replace(sigma=sigma0 * (1 + 0.03 * i)), False
                    )
                )
                ctx.yield_()
        res["sigma_frames_transfers"] = dragged.calls
        res["sigma_frames_transfer_callers"] = dragged.callers
        res["sigma_frames_rendered"] = sum(1 for f in app.frames.log[first + 1 :] if f[2])
        self.on_gui(
            ctx, lambda: app.session.doc.edit(app.session.params.replace(sigma=sigma0), final=False)
        )
        self.settle(ctx)

    def _drag(self, ctx, start: tuple[float, float], step: tuple[float, float], n: int = 60):
        """Hold the left button at ``start`` and move ``step`` px per move, ``n`` moves."""
        app = self.app
        ctx.mouse_move_to_pos(start)
        ctx.mouse_down(0)
        first = len(app.frames.log)
        history = len(app.frames.pass_history)
        for i in range(n):
            ctx.mouse_teleport_to_pos((start[0] + step[0] * (i + 1), start[1] + step[1] * (i + 1)))
        frames = app.frames.log[first:]
        rendered = list(app.frames.pass_history)[history:]
        ctx.mouse_up(0)
        self.settle(ctx)
        return _drag_stats(frames, rendered)

    def _drag_each_frame(self, ctx, start, step, n: int = 60) -> dict:
        """As :meth:`_drag`, one mouse move per frame (a hand on a mouse moves it every frame;
        the test engine's own moves take two frames each)."""
        app = self.app
        no_yield = imgui.test_engine.TestOpFlags_.no_yield
        ctx.mouse_move_to_pos(start)
        ctx.mouse_down(0)
        ctx.yield_(2)
        first = len(app.frames.log)
        history = len(app.frames.pass_history)
        for i in range(n):
            pos = (start[0] + step[0] * (i + 1), start[1] + step[1] * (i + 1))
            ctx.mouse_teleport_to_pos(pos, no_yield)
            ctx.yield_()
        frames = app.frames.log[first + 1 :]
        rendered = list(app.frames.pass_history)[history:]
        ctx.mouse_up(0)
        self.settle(ctx)
        return _drag_stats(frames, rendered)

    def _each_frame(self, ctx, change, n: int = 40) -> dict:
        """Apply ``change(i)`` at the start of each of ``n`` frames (on the GUI thread)."""
        app = self.app
        first = len(app.frames.log)
        history = len(app.frames.pass_history)
        for i in range(n):
            app.call_soon(change, i)
            ctx.yield_()
        frames = [(f[0], True, *f[2:]) for f in app.frames.log[first + 1 :]]
        rendered = list(app.frames.pass_history)[history:]
        self.settle(ctx)
        return _drag_stats(frames, rendered)

    def bench_drag(self, ctx) -> None:
        """Frame times while the σ slider and the camera are dragged slowly, and when idle."""
        app = self.app
        self.step("measure: drag σ, then orbit the camera, 60 moves each; then idle")
        r = ctx.item_info("//Parameters/###sigma").rect_full
        y = (r.min.y + r.max.y) / 2
        x0 = r.min.x + (r.max.x - r.min.x) * 0.15
        slider = self._drag(ctx, (x0, y), (2, 0))
        self.on_gui(ctx, lambda: app.session.doc.edit(app.session.doc.saved, final=True))
        self.settle(ctx)
        slider_each_frame = self._drag_each_frame(ctx, (x0, y), (2, 0))
        box = ctx.item_info("//Views").rect_full
        centre = ((box.min.x + box.max.x) / 2, (box.min.y + box.max.y) / 2)
        orbit = self._drag(ctx, centre, (3, 0))
        # The test engine moves its mouse every other frame; a hand on a mouse moves it every
        # frame. The same drags with one change per frame:
        sigma0 = app.session.params.sigma
        sigma_each_frame = self._each_frame(
            ctx,
            lambda i: app.session.edit(
                app.session.params.replace(sigma=sigma0 * (1 + 0.02 * i)), False
            ),
        )
        orbit_each_frame = self._each_frame(ctx, lambda i: app.session.orbit.orbit(3, 0))
        t0 = time.time()
        while app.session.renderer.neighbours_pending() and time.time() - t0 < 30:
            ctx.yield_()  # the idle warm-up of neighbour shader variants, then measure idle
        t0 = time.time()
        idle_first = len(app.frames.log)
        while time.time() - t0 < 2.0:
            ctx.yield_()
        idle = [f[0] for f in app.frames.log[idle_first:] if not f[2]]
        self.results["bench"] = {
            "size": list(app.session.renderer.size),
            "window": list(app.args.window),
            "preview_size": list(app.session.renderer.preview_size()),
            "slider_drag": slider,
            "slider_drag_one_move_per_frame": slider_each_frame,
            "camera_drag": orbit,
            "sigma_change_every_frame": sigma_each_frame,
            "orbit_every_frame": orbit_each_frame,
            "idle_frames": len(idle),
            "idle_median_ms": float(np.median(idle)) if idle else None,
            "idle_fps": 1e3 / float(np.median(idle)) if idle else None,
        }
        # Back to the CLI's parameters and camera for the rest of the run.
        self.on_gui(ctx, lambda: app.session.doc.edit(app.session.doc.saved, final=True))
        self.on_gui(ctx, app.session.use_start_camera)
        self.settle(ctx)


def _drag_stats(frames, history) -> dict:
    """Frames while interacting (FrameStats.log rows): the frame rate, how often the view
    itself changed, at what size, and where a frame with a new view went: the passes, the
    composite, the rest of the render call (uploads), the panels, and ImGui's drawing plus the
    swap (the frame's remainder)."""
    during = [f for f in frames if f[1]]
    if not during:
        return {}
    ms = [f[0] for f in during]
    rendered = [f for f in during if f[2]]
    out = {
        "frames": len(during),
        "frames_with_a_new_view": len(rendered),
        "view_sizes": sorted({tuple(h[3]) for h in history}),
        "frame_median_ms": float(np.median(ms)),
        "fps": 1e3 / float(np.median(ms)),
        "frame_p90_ms": float(np.percentile(ms, 90)),
        "view_updates_per_s": len(rendered) / (sum(ms) / 1e3),
        "passes_median_ms": _median_passes(history),
    }
    if rendered:
        med = lambda i: float(np.median([f[i] for f in rendered]))  # noqa: E731
        out["new_view_frame_median_ms"] = med(0)
        out["new_view_frame_parts_median_ms"] = {
            "render (passes + composite)": med(3),
            "composite": med(4),
            "panels": med(5),
            "imgui drawing + swap": float(np.median([f[0] - f[3] - f[5] for f in rendered])),
        }
        out["composite_share_of_frame_time"] = sum(f[4] for f in rendered) / sum(
            f[0] for f in rendered
        )
    return out


def _median_passes(history) -> dict:
    """Median ms per pass, of the composite, and of the passes in total over the frames of
    the pass history (Studio.pass_history rows)."""
    if not history:
        return {}
    keys = dict.fromkeys(k for h in history for k in h[1])
    out = {k: float(np.median([h[1].get(k, 0.0) for h in history])) for k in keys}
    out["total"] = float(np.median([h[2] for h in history]))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m app.commands.gui_selftest")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--size", default="480x270", help="render size (the CLI's --size)")
    ap.add_argument("--window", default="1280x800")
    ap.add_argument("--bench", action="store_true", help="also measure a slow σ drag")
    ap.add_argument("--bench-only", action="store_true", help="only measure (the report)")
    ap.add_argument("--null-platform", action="store_true", help="GLFW null platform + EGL")
    ap.add_argument("scene", nargs="?")
    a = ap.parse_args(argv)
    from app.fileio import OutputError, check_folder, reason

    try:  # one line and status 2, as every command: a file or a read-only folder at --out
        check_folder(a.out, "--out")
        a.out.mkdir(parents=True, exist_ok=True)
    except OutputError as exc:
        print(f"selftest: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"selftest: error: --out {a.out}: {reason(exc)}", file=sys.stderr)
        return 2
    if a.null_platform:
        from app.gui.platform import use_null_platform

        use_null_platform()
    from app.commands.gui import parse_args
    from app.gui.studio import Studio

    gui_argv = ["--size", a.size, "--window", a.window] + ([a.scene] if a.scene else [])
    args = parse_args(gui_argv)
    app = Studio(args, testing=True)
    script = Script(app, a.out, bench=a.bench, bench_only=a.bench_only)
    try:
        testing.run(
            test_function=script, runner_params=app.runner_params(), add_ons_params=app.add_ons()
        )
    except Exception as exc:
        print(f"selftest: FAILED: {exc}", file=sys.stderr)
        return 1
    print(json.dumps(script.results.get("bench", {}), indent=1))
    print(f"selftest: ok, results in {a.out / 'results.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
