"""The studio's document: the scene on screen and its defaults, the camera, the parameters
being edited (app.gui.document: undo/redo, dirty marker, preset path) and the renderer that
shows them, with every action a panel, a shortcut or a drop takes on them (open a scene, load,
save and export presets, save and load a workspace).

It draws nothing: an action that must ask first leaves a :class:`~app.gui.dialogs.Confirm` or a
path dialog in the panels' state (``ui``), and reports through ``say`` and ``error`` (the
studio's message log).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

from app import PRESET_DIR
from app.camera import fit_to_bounds
from app.gui import dialogs, store
from app.gui.document import Document
from app.gui.orbit import Orbit
from app.gui.renderer import Renderer
from app.gui.viewer import Viewer, ViewerState
from app.params import Params, over, scene_defaults, with_r
from app.scene import SceneError, load_scene

SCENE_EXTS = (".gltf", ".glb")


class Session:
    """What the artist edits, and the actions on it. ``ui`` is the panels' state (dialogs),
    ``viewer`` the view area (a workspace keeps its views)."""

    def __init__(
        self,
        ui: dialogs.UiState,
        viewer: Viewer,
        say: Callable[[str], None],
        error: Callable[[str], None],
    ):
        self.ui = ui
        self.viewer = viewer
        self.say = say
        self.error = error
        self.ctx = None
        self.scene = None
        self.scene_path: Path | None = None
        self.sd: dict = {}
        self.renderer: Renderer | None = None
        self.doc: Document | None = None
        self.orbit: Orbit | None = None
        self.start_camera = None

    def start(self, ctx, scene, path: Path, camera, size, params: Params, preset) -> None:
        """The first scene, on the studio's GL context, at render size ``size``."""
        self.ctx = ctx
        self.set_scene(scene, path, camera)
        self.renderer = Renderer(ctx, scene, tuple(size), params)
        self.doc = Document(params, path=Path(preset) if preset else None)

    @property
    def params(self) -> Params:
        return self.doc.params

    def camera(self):
        return self.orbit.camera()

    def set_scene(self, scene, path: Path, camera) -> None:
        self.scene = scene
        self.scene_path = path
        self.sd = scene_defaults(scene.diagonal)
        self.start_camera = camera
        self.orbit = Orbit.from_camera(camera, scene.bounds)
        self.say(
            f"scene {path.name}: {scene.triangle_count} triangles, {len(scene.cameras)} cameras"
        )

    def edit(self, params: Params, final: bool = True) -> None:
        # An edit of r moves σ, ε, vo_R and hbao_R where they still follow it (app.params.over).
        changed = {k: v for k, v in params.items() if v != self.params[k]}
        self.doc.edit(over(self.params, changed) if "r" in changed else params, final)

    def undo(self) -> None:
        if not self.doc.undo():
            self.say("nothing to undo")

    def redo(self) -> None:
        if not self.doc.redo():
            self.say("nothing to redo")

    def reset_params(self) -> None:
        self.doc.edit(Params(self.sd), final=True)
        self.say("every parameter back to its default (undo with Ctrl+Z)")

    def scene_defaults_rse(self) -> None:
        self.doc.edit(self.params.replace(**self.sd), final=True)
        self.say("r, σ, ε set from the scene's size")

    def reset_camera(self) -> None:
        w, h = self.renderer.size
        cam = fit_to_bounds(self.scene.bounds, self.orbit.fov_y, w / h)
        self.orbit = Orbit.from_camera(cam, self.scene.bounds)

    def use_file_camera(self, i: int) -> None:
        self.orbit = Orbit.from_camera(self.scene.cameras[i], self.scene.bounds)

    def use_start_camera(self) -> None:
        self.orbit = Orbit.from_camera(self.start_camera, self.scene.bounds)

    def set_render_size(self, size: tuple[int, int]) -> None:
        try:
            self.renderer.resize(size)
        except ValueError as exc:
            self.error(str(exc))

    def guarded(self, action: Callable[[], None], what: str) -> None:
        """Run ``action`` now if nothing is unsaved, else after the artist confirms."""
        if self.doc.dirty:
            self.ui.confirm = dialogs.Confirm(
                f"The parameters have unsaved changes ({', '.join(self.doc.changed_names())}).\n"
                f"{what} anyway?",
                action,
            )
        else:
            action()

    def open_scene(self, path: str | Path) -> bool:
        """Load a glTF; on failure keep the current scene and say why."""
        path = Path(path)
        try:
            scene = load_scene(path)
        except SceneError as exc:
            self.error(f"{exc} (the current scene stays)")
            return False
        except Exception as exc:  # trimesh raises what it likes on broken files
            self.error(f"{path}: cannot load the scene ({type(exc).__name__}: {exc})")
            return False
        # An r still at the old scene's default follows the new scene, and with it whatever
        # still follows r (app.params.over); an edited r stays, and so does what was edited.
        params = self.params
        if math.isclose(params.r, self.sd.get("r", math.nan), rel_tol=1e-9):
            params = with_r(params, scene_defaults(scene.diagonal)["r"])
        try:
            renderer = Renderer(self.ctx, scene, self.renderer.size, params)
        except Exception as exc:
            self.error(f"{path}: cannot upload the scene ({exc})")
            return False
        self.renderer.release()
        self.renderer = renderer
        self.set_scene(
            scene, path, scene.default_camera(self.renderer.size[0] / self.renderer.size[1])
        )
        if params != self.params:
            self.doc.edit(params, final=True)
        return True

    def preset_base(self) -> dict:
        """What a preset's missing fields keep: the scene's r, σ, ε, the table's defaults and
        the current tool state (albedo, VO, HBAO: never in a preset)."""
        base = dict(Params(self.sd))
        base.update({n: self.params[n] for n in store.TOOL_STATE})
        return base

    def load_preset(self, path: str | Path) -> bool:
        """Load a preset; on failure keep the current parameters and show the file, the
        field and the fix."""
        path = Path(path)
        try:
            params, preset = store.load_preset(path, self.preset_base(), say=self.say)
        except store.StoreError as exc:
            self.error(f"{exc} (the previous parameters stay)")
            return False
        self.doc.loaded(params, path)
        self.preset_meta = preset
        self.say(f"preset {path} loaded")
        return True

    preset_meta = None

    def _saving(self, what: str, write: Callable[[bool], Path], done: Callable[[Path], None]):
        """Write; a file another program wrote is replaced only after the artist agrees."""
        try:
            out = write(False)
        except store.NotOurs as exc:

            def forced() -> None:
                try:
                    done(write(True))
                except store.StoreError as exc2:
                    self.error(str(exc2))

            self.ui.confirm = dialogs.Confirm(
                f"{exc}\nReplace it? (the old file is kept as a numbered backup NAME.N.bak)",
                forced,
                yes="Replace it",
                offer_save=False,
            )
            return False
        except store.StoreError as exc:
            self.error(f"{what}: {exc}")
            return False
        done(out)
        return True

    def save_preset(self, path: str | Path | None = None) -> bool:
        path = Path(path) if path else self.doc.path
        if path is None:
            self.ui.ask_path("save_as", str(PRESET_DIR / "my_preset.json"))
            return False
        params = self.params

        def done(out: Path) -> None:
            if self.params == params:  # (not edited while a confirmation was open)
                self.doc.saved_as(out)
            self.say(f"preset saved to {out}")

        return self._saving(
            "save preset",
            lambda force: store.save_preset(params, path, force, like=self.preset_meta),
            done,
        )

    def export_engine(self, path: str | Path) -> bool:
        params = self.params
        return self._saving(
            "export",
            lambda force: store.export_engine(params, path, force),
            lambda out: self.say(f"engine preset exported to {out}"),
        )

    def save_workspace(self, path: str | Path) -> bool:
        path = Path(path)
        st = self.viewer.state

        def write(force: bool) -> Path:
            return store.save_workspace(
                path,
                params=self.params,
                scene=self.scene_path,
                camera=self.camera(),
                size=self.renderer.size,
                preset_file=self.doc.path,
                gui={"views": st.to_json()},
                force=force,
            )

        def done(out: Path) -> None:
            self.ui.workspace_path = str(out)
            self.say(f"workspace saved to {out}")

        return self._saving("save workspace", write, done)

    def load_workspace(self, path: str | Path) -> bool:
        """Scene, render size, camera, parameters and views of a saved session."""
        try:
            ws = store.load_workspace(path)
            views = ViewerState.from_json(dict(ws.gui).get("views", {}))
        except (store.StoreError, TypeError, ValueError) as exc:
            self.error(f"{path}: not a usable workspace ({exc})")
            return False
        if ws.scene and Path(ws.scene).resolve() != Path(self.scene_path).resolve():
            if not self.open_scene(ws.scene):
                return False
        self.set_render_size(ws.size)
        self.doc.loaded(ws.params, ws.preset_file)
        if ws.camera is not None:
            self.orbit = Orbit.from_camera(ws.camera, self.scene.bounds)
        self.viewer.state = views
        self.ui.workspace_path = str(path)
        self.say(f"workspace {path} loaded")
        return True

    def on_drop(self, paths: list[str]) -> None:
        for p in paths:
            ext = Path(p).suffix.lower()
            if ext in SCENE_EXTS:
                self.open_scene(p)
            elif ext == ".json":
                self.guarded(lambda p=p: self.load_preset(p), f"Load {Path(p).name}")
            else:
                self.error(f"{p}: drop a .gltf/.glb scene or a .json preset")

    def release(self) -> None:
        if self.renderer is not None:
            self.renderer.release()
            self.renderer = None
