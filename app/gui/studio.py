"""The studio: imgui-bundle's runner around one moderngl context and the Renderer.

The recipe seen to work on llvmpipe: ``immapp.run(runner_params, AddOnsParams(
with_implot=True))``; the moderngl context is a plain ``moderngl.create_context()`` made in
``post_init`` on the runner's own GL context; ``show_gui`` renders into the pipeline's
framebuffers, binds the window's framebuffer again, and shows textures with ``imgui.image``.
Idling is on for artists (the window sleeps when nothing happens) and off for tests and
screenshots.

The GL work of a frame happens at its start, from the state the previous frame left (camera,
parameters, views on screen): the textures that ImGui then draws are never replaced under it.
Everything that can fail on the artist's input (a glTF, a preset, a shader) is caught and shown
as a message in the window; the last good state stays on screen.

Threads: the ImGui test engine runs its script on a coroutine thread. Nothing there touches GL;
:meth:`Studio.call_soon` queues work for the GUI thread.
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

# imgui_bundle first: it points pip's glfw at its own libglfw (one GLFW, not two), so the
# drop callback and the window hints below reach the runner's window.
from imgui_bundle import hello_imgui, imgui, immapp  # isort: skip

import moderngl
import numpy as np

from app import DEFAULT_SCENE
from app.frontend import UsageError, resolve_camera, resolve_params
from app.gui import dialogs, panels, store
from app.gui.frame_stats import FrameStats
from app.gui.live_analyses import LiveAnalyses
from app.gui.renderer import algos_for
from app.gui.session import Session
from app.gui.viewer import Viewer
from app.params import ParamError, Params, scene_defaults
from app.scene import SceneError, load_scene

WINDOW_TITLE = "Alchemy AO Studio"
FONT = (
    Path(__import__("imgui_bundle").__file__).parent
    / "assets"
    / "fonts"
    / "Roboto"
    / "Roboto-Regular.ttf"
)
FONT_PX = 15.0
# Merged after Roboto for what it lacks (‖ of H(r − ‖v‖), the combining hat of n̂).
FALLBACK_FONTS = (
    Path("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf"),
    Path("/usr/share/fonts/TTF/DejaVuSans.ttf"),
)
SCREENSHOT_TIMEOUT_S = 120.0
BACKGROUND = (0.059, 0.059, 0.067, 1.0)  # the window's clear colour = ImGui's dark WindowBg


class Studio:
    """The GUI application. ``args`` is the ``aostudio gui`` namespace (see app.commands.gui)."""

    def __init__(self, args: argparse.Namespace, *, testing: bool = False):
        self.args = args
        self.testing = testing
        self.native_dialogs = not testing and os.environ.get("AOSTUDIO_NATIVE_DIALOGS") != "0"
        self.ctx: moderngl.Context | None = None
        self.viewer = Viewer()
        self.messages: list[tuple[str, str, float]] = []  # (level, text, time)
        self.banner: str | None = None
        self.renderer_name = ""
        self.interacting = False
        self.frames = FrameStats()
        self.ready = False
        self.screenshot_path: Path | None = getattr(args, "screenshot", None)
        self.screenshot_written: Path | None = None
        self._screenshot_request: Path | None = None
        self._settled_frames = 0
        self._started = 0.0
        self._calls: list[tuple[Callable, threading.Event, list]] = []
        self._calls_lock = threading.Lock()
        self.ui = dialogs.UiState()
        # The document (scene, camera, parameters, renderer) and the actions on it.
        self.session = Session(self.ui, self.viewer, self.say, self.error)
        # The live reference, the error decomposition and the motion path of the frame on screen.
        self.analyses = LiveAnalyses(self.session, self.viewer, self.ui, self.error)
        self._drop_cb = None
        self.exit_code = 0

    # -- messages ------------------------------------------------------------------------
    def say(self, text: str) -> None:
        self.messages.append(("info", text, time.time()))

    def error(self, text: str) -> None:
        """Show a problem in the window (and on stderr); never raise."""
        self.messages.append(("error", text, time.time()))
        self.banner = text
        print(f"aostudio gui: {text}", file=sys.stderr)

    # -- runner --------------------------------------------------------------------------
    def runner_params(self) -> hello_imgui.RunnerParams:
        rp = hello_imgui.RunnerParams()
        rp.app_window_params.window_title = WINDOW_TITLE
        w, h = getattr(self.args, "window", None) or (1280, 800)
        rp.app_window_params.window_geometry.size = (int(w), int(h))
        rp.imgui_window_params.default_imgui_window_type = (
            hello_imgui.DefaultImGuiWindowType.no_default_window
        )
        rp.imgui_window_params.show_menu_bar = False
        rp.imgui_window_params.background_color = BACKGROUND
        rp.imgui_window_params.show_status_bar = False
        rp.fps_idling.enable_idling = not (self.testing or self.screenshot_path)
        rp.fps_idling.fps_idle = 12.0
        rp.ini_disable = True
        # No multisampling: Dear ImGui anti-aliases its own shapes, and the views are drawn
        # texel for texel. HelloImGui's default asks for 8 samples, which on llvmpipe made an
        # empty 1280x800 frame cost 38 ms instead of 6 (measured under Xvfb).
        rp.renderer_backend_options.open_gl_options.anti_aliasing_samples = 0
        rp.callbacks.post_init = self._guard(self._post_init)
        rp.callbacks.show_gui = self._guard(self._frame, recover=True)
        rp.callbacks.before_swap = self._guard(self._before_swap)
        rp.callbacks.before_exit = self._guard(self._before_exit)
        rp.callbacks.load_additional_fonts = self._load_fonts
        rp.callbacks.confirm_exit = self._confirm_exit
        return rp

    @staticmethod
    def add_ons() -> immapp.AddOnsParams:
        return immapp.AddOnsParams(with_implot=True)

    def run(self) -> int:
        immapp.run(self.runner_params(), self.add_ons())
        if (
            self.screenshot_path is not None
            and self.screenshot_written is None
            and not self._no_screenshot
        ):
            self._write_final_screenshot(self.screenshot_path)
        return self.exit_code

    def _guard(self, fn: Callable[[], None], recover: bool = False) -> Callable[[], None]:
        """An exception in a callback would end the runner: show it in the window instead.

        ``recover``: the frame may have left windows open; ImGui's error recovery closes them
        (a Begin without its End would abort the process)."""

        def call() -> None:
            state = None
            if recover:
                state = imgui.internal.ErrorRecoveryState()
                imgui.internal.error_recovery_store_state(state)
            try:
                fn()
            except Exception as exc:  # the last line of defence: report, keep running
                import traceback

                traceback.print_exc()
                if state is not None:
                    io = imgui.get_io()
                    asserting = io.config_error_recovery_enable_assert
                    io.config_error_recovery_enable_assert = False
                    imgui.internal.error_recovery_try_to_recover_state(state)
                    io.config_error_recovery_enable_assert = asserting
                self.error(f"internal error ({type(exc).__name__}: {exc}); the last state is kept")

        return call

    def _load_fonts(self) -> None:
        # Roboto has the Greek of σ, β, ε, τ and the primes of r′ (the bundle's DroidSans too;
        # Inconsolata does not). ImGui ≥ 1.92 builds glyphs on demand: no range list needed.
        if not FONT.is_file():
            hello_imgui.imgui_default_settings.load_default_font_with_font_awesome_icons()
            return
        hello_imgui.load_font(
            str(FONT), FONT_PX, hello_imgui.FontLoadingParams(inside_assets=False)
        )
        fallback = next((f for f in FALLBACK_FONTS if f.is_file()), None)
        if fallback is not None:
            merge = hello_imgui.FontLoadingParams(inside_assets=False, merge_to_last_font=True)
            hello_imgui.load_font(str(fallback), FONT_PX, merge)

    # -- start ---------------------------------------------------------------------------
    def _post_init(self) -> None:
        self._started = time.perf_counter()
        self.ctx = moderngl.create_context()
        info = self.ctx.info
        self.renderer_name = f"{info.get('GL_RENDERER', '?')} · GL {info.get('GL_VERSION', '?')}"
        self._open_initial_scene()
        self._install_drop()
        self.ready = True

    def _scripted_failure(self, text: str) -> None:
        """A screenshot is for a script: a fallback would be the wrong image with success.
        Say why, write nothing, exit with status 2."""
        self.error(text)
        self.exit_code = 2
        self._no_screenshot = True
        try:
            hello_imgui.get_runner_params().app_shall_exit = True
        except Exception:  # the runner has already ended (the final screenshot)
            pass

    _no_screenshot = False

    def _open_initial_scene(self) -> None:
        args = self.args
        path = Path(args.scene) if args.scene else DEFAULT_SCENE
        try:
            scene = getattr(args, "preloaded_scene", None) or load_scene(path)
        except SceneError as exc:
            if self.screenshot_path is not None:
                self._scripted_failure(str(exc))
            else:
                self.error(f"{exc}; showing the default scene instead")
            path = DEFAULT_SCENE
            scene = load_scene(path)
        self.session.sd = scene_defaults(scene.diagonal)
        # The CLI's own resolution: table defaults < scene r, σ, ε < preset < --set.
        try:
            params = resolve_params(scene, args.preset, args.set, say=self.say)
            preset = args.preset
        except (store.presets.PresetError, ParamError, UsageError) as exc:
            if self.screenshot_path is not None:
                self._scripted_failure(str(exc))
            else:
                self.error(f"{exc}; starting from the scene's defaults")
            params, preset = Params(self.session.sd), None
        try:
            camera = resolve_camera(
                scene, tuple(args.size), args.camera, args.look_from, args.look_at, args.fov
            )
        except (UsageError, ValueError) as exc:
            if self.screenshot_path is not None:
                self._scripted_failure(str(exc))
            else:
                self.error(f"{exc}; using the scene's default camera")
            camera = scene.default_camera(args.size[0] / args.size[1])
        self.session.start(self.ctx, scene, path, camera, args.size, params, preset)

    def _install_drop(self) -> None:
        """Drag and drop of .gltf/.glb (open) and .json (load preset) onto the window."""
        try:
            import glfw
            from imgui_bundle import glfw_utils

            lib = os.environ.get("PYGLFW_LIBRARY", "")
            if not lib or getattr(glfw.library.glfw, "_name", "") != lib:
                self.say("drag and drop is off: pip's glfw is not imgui-bundle's libglfw")
                return
            self._drop_cb = lambda _window, paths: self.call_soon(self.session.on_drop, list(paths))
            self._glfw_window = glfw_utils.glfw_window_hello_imgui()
            glfw.set_drop_callback(self._glfw_window, self._drop_cb)
        except Exception as exc:  # no glfw window (another backend): no drag and drop
            self.say(f"drag and drop is off ({exc})")

    # -- cross-thread calls (the test engine's script thread) ----------------------------
    def call_soon(self, fn: Callable, *args) -> threading.Event:
        ev = threading.Event()
        with self._calls_lock:
            self._calls.append((lambda: fn(*args), ev, []))
        return ev

    def _run_calls(self) -> None:
        with self._calls_lock:
            calls, self._calls = self._calls, []
        for fn, ev, _ in calls:
            try:
                fn()
            except Exception as exc:
                self.error(f"{type(exc).__name__}: {exc}")
            finally:
                ev.set()

    # -- the frame -----------------------------------------------------------------------
    def _frame(self) -> None:
        now = time.perf_counter()
        self.frames.begin(now, self.interacting, self._did)
        self._run_calls()
        self._did = ""
        t_render = time.perf_counter()
        if self.session.renderer is not None:
            st = self.viewer.state
            views = st.primary() if self.interacting else st.visible()
            self._did = self.session.renderer.update(
                self.session.camera(),
                self.session.params,
                views,
                self.interacting,
                algos_for(st.primary()),
            )
            if self._did:
                r = self.session.renderer
                self.frames.rendered(self._did, r.stats, r.update_composite_ms)
            if (
                self.session.renderer.error
                and self.session.renderer.error != self.ui.last_render_error
            ):
                self.ui.last_render_error = self.session.renderer.error
                self.error(self.session.renderer.error)
            elif not self.session.renderer.error:
                self.ui.last_render_error = None
            self.analyses.step(self.ctx, self.interacting)
        t_ui = time.perf_counter()
        inp = panels.draw(self)
        if inp is not None:
            self._apply_input(inp)
        self.interacting = imgui.is_any_item_active() or (inp is not None and inp.active)
        t_warm = time.perf_counter()
        if self.session.renderer is not None and not self.interacting and not self._did:
            self.session.renderer.warm_step(self.session.camera())
        t_end = time.perf_counter()
        # Where the frame's CPU time went (ms); ImGui's own drawing and the swap come after.
        self.frames.parts = {
            "render": (t_ui - t_render) * 1e3,
            "composite": self.session.renderer.update_composite_ms
            if self.session.renderer is not None
            else 0.0,
            "ui": (t_warm - t_ui) * 1e3,
            "warm": (t_end - t_warm) * 1e3,
        }
        if self.session.renderer is not None and (
            not self.session.renderer.settled or self.analyses.busy
        ):
            hello_imgui.request_refresh()
        self._screenshot_logic(now)
        self._update_title()

    _glfw_window = None
    _title = ""

    def _update_title(self) -> None:
        """The OS window title carries the scene, the preset and its dirty marker."""
        if self._glfw_window is None or self.session.doc is None:
            return
        title = f"{self.session.doc.title} · {self.session.scene_path.name} · {WINDOW_TITLE}"
        if title != self._title:
            import glfw

            glfw.set_window_title(self._glfw_window, title)
            self._title = title

    _did = ""

    def _apply_input(self, inp) -> None:
        o = self.session.orbit
        if inp.reset:
            self.session.reset_camera()
            return
        if inp.pick:
            self.viewer.state.main = inp.pick
        o.orbit(*inp.orbit)
        o.pan(*inp.pan, inp.view_height_px)
        o.dolly(inp.dolly)
        o.fly(*inp.fly, seconds=1.0, fast=inp.fast)

    # -- actions the panels call ---------------------------------------------------------
    def reload_shaders(self) -> None:
        self.session.renderer.reload_shaders()
        if self.session.renderer.error:
            self.error(self.session.renderer.error)
        else:
            self.say("shaders reloaded from disk")

    def request_screenshot(self, path: str | Path) -> None:
        self._screenshot_request = Path(path)

    def quit(self) -> None:
        self.session.guarded(self._exit_now, "Quit")

    def _exit_now(self) -> None:
        hello_imgui.get_runner_params().app_shall_exit = True

    def _confirm_exit(self) -> bool:
        # Called before NewFrame: no ImGui here. Ask in a modal when something is unsaved.
        if self.session.doc is not None and self.session.doc.dirty and not self.testing:
            self.call_soon(self.quit)
            return False
        return True

    # -- screenshots ---------------------------------------------------------------------
    def _screenshot_logic(self, now: float) -> None:
        if self.screenshot_path is None or self.screenshot_written is not None:
            return
        if self._no_screenshot:
            return
        r = self.session.renderer
        if r is not None and r.settled and not self.interacting:
            self._settled_frames += 1
        else:
            self._settled_frames = 0
        timed_out = now - self._started > SCREENSHOT_TIMEOUT_S
        if self._settled_frames >= 3 or timed_out:
            if timed_out:
                self.error("the views did not settle in time; writing the screenshot anyway")
            self._screenshot_request = self.screenshot_path
            self._exit_after_screenshot = True

    _exit_after_screenshot = False

    def _before_swap(self) -> None:
        if self._screenshot_request is None or self.ctx is None:
            return
        path, self._screenshot_request = self._screenshot_request, None
        io = imgui.get_io()
        w = int(io.display_size.x * io.display_framebuffer_scale.x)
        h = int(io.display_size.y * io.display_framebuffer_scale.y)
        data = self.ctx.screen.read(viewport=(0, 0, w, h), components=3)
        _ = self.ctx.error  # screen.read leaves a spurious GL error on some drivers
        img = np.frombuffer(data, np.uint8).reshape(h, w, 3)[::-1]
        if not self._write_screenshot(img, path):
            return
        self.screenshot_written = path
        print(path)
        if self._exit_after_screenshot:
            hello_imgui.get_runner_params().app_shall_exit = True

    def _write_final_screenshot(self, path: Path) -> None:
        img = hello_imgui.final_app_window_screenshot()
        if img is None or img.size == 0:
            self.error("no frame was drawn: no screenshot")
            self.exit_code = 1
            return
        if self._write_screenshot(np.ascontiguousarray(img[..., :3]), path):
            self.screenshot_written = path
            print(path)

    def _write_screenshot(self, img: np.ndarray, path: Path) -> bool:
        """Write the PNG; on failure say why once, and exit with status 2 instead of trying
        again every frame."""
        from app.views import write_png

        try:
            write_png(img, path)
        except OSError as exc:
            self._scripted_failure(f"--screenshot: {exc}")
            return False
        return True

    def _before_exit(self) -> None:
        self.analyses.release()
        self.session.release()


def run(args: argparse.Namespace) -> int:
    return Studio(args).run()
