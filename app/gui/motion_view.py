"""The GUI's *In motion* section: ``aostudio motion``'s figures (app/analysis/motion.py) for the
live parameters, along a camera path that starts at the camera on screen.

No imgui here (the tests drive it on their EGL context). Play renders **one frame of the path
per GUI frame** (:meth:`LiveMotion.update`) with a pipeline of its own that shares the
renderer's program cache, so the window stays live between frames; Step renders one and
stops; Restart drops the path. Each frame shows its lit view and the *Flicker* view, the
|A_t − A_{t−1}| of that frame against the one before at co-visible points (its key beside it;
grey where a pixel is off screen, disoccluded or sky). When the last frame is in, the flicker
and view-dependence figures of the path are kept (:attr:`LiveMotion.summary`). Any change of
the camera, a parameter, the size, the scene, the path or the methods (:attr:`Request.key`)
drops the path and its figures; a path that was playing starts again from its first frame.
No truth is traced here (flicker and view dependence need none): the command reports the
truth's own flicker and the per-frame RMSE.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from app.algorithms import PRIMARY
from app.analysis import motion
from app.camera_path import KINDS, PathError, cameras, parse_path
from app.pipeline import Pipeline

PATHS = KINDS  # orbit, dolly, pan, static (a JSON path is the command's)
DEFAULT_PATH = "orbit:20"
DEFAULT_FRAMES = 12
MAX_WIDTH = 640  # the path renders at most this wide (the render size's aspect), for pace


@dataclass(frozen=True)
class Request:
    """What the panel asks for this frame: the path text (``orbit:20`` …) and its frames."""

    scene: object
    camera: object
    params: object
    size: tuple[int, int]
    path: str = DEFAULT_PATH
    frames: int = DEFAULT_FRAMES
    algos: tuple[str, ...] = (PRIMARY.name,)

    @property
    def key(self) -> tuple:
        return (
            self.camera,
            self.params,
            tuple(self.size),
            id(self.scene),
            self.path,
            self.frames,
            self.algos,
        )


def path_size(size: tuple[int, int]) -> tuple[int, int]:
    """The size a path renders at: the render size, reduced to :data:`MAX_WIDTH` wide."""
    w, h = int(size[0]), int(size[1])
    if w <= MAX_WIDTH:
        return w, h
    return MAX_WIDTH, max(1, round(h * MAX_WIDTH / w))


def _screen(ctx) -> None:
    """Bind the window's framebuffer again (ImGui draws into whatever is bound)."""
    if ctx.screen is not None:
        ctx.screen.use()


class LiveMotion:
    def __init__(self):
        self.playing = False
        self.run: motion.MotionRun | None = None
        self.summary: dict | None = None
        self.key: tuple | None = None
        self.error: str | None = None
        self._step = False
        self._pipe: Pipeline | None = None
        self._textures: dict = {}

    # -- what the panel asks -------------------------------------------------------------
    def play(self) -> None:
        if self.run is not None and self.run.done:
            self.restart()
        self.playing = True

    def pause(self) -> None:
        self.playing = False

    def step(self) -> None:
        """Render one more frame of the path on the next update, then stop."""
        if self.run is not None and self.run.done:
            self.restart()
        self.playing = False
        self._step = True

    def restart(self) -> None:
        self._drop()

    @property
    def busy(self) -> bool:
        """Frames are due (the window should keep refreshing)."""
        return self.playing or self._step

    @property
    def frames_done(self) -> int:
        return 0 if self.run is None else self.run.frames_done

    # -- the GUI frame ---------------------------------------------------------------------
    def update(self, req: Request, ctx, programs) -> None:
        """Keep in step with ``req`` and render the next frame of the path when one is due."""
        if req.key != self.key:
            step = self._step  # a Step asked for still renders, on the new path
            self._drop()
            self._step, self.key = step, req.key
        if not (self.playing or self._step):
            return
        self._step = False
        try:
            if self.run is None:
                self.error = None
                spec = parse_path(req.path)
                cams = cameras(spec, req.camera, req.frames, req.scene.bounds)
                size = path_size(req.size)
                if self._pipe is None or self._pipe.scene is not req.scene:
                    self._release_pipe()
                    self._pipe = Pipeline(ctx, req.scene, size, req.params, programs=programs)
                else:
                    self._pipe.resize(size)
                    self._pipe.set_params(req.params)
                self.run = motion.MotionRun(self._pipe, cams, req.algos, rays=0, keep=False)
            self.run.step()
            self._drop_textures()
            if self.run.done:
                self.playing = False
                self.summary = self.run.summary()
        except (PathError, ValueError, RuntimeError) as exc:
            self.error = f"In motion: {exc}"
            self.playing = False
        finally:
            _screen(ctx)

    # -- pictures --------------------------------------------------------------------------
    def image(self, algo: str, which: str) -> np.ndarray | None:
        """(h, w, 3) uint8 of the latest frame: ``which`` = lit | flicker (with its key)."""
        if self.run is None or not self.run.frames or algo not in self.run.algos:
            return None
        if which == "lit":
            return self.run.frames[-1].lit[algo]
        got = self.run.flicker_map(algo)
        return None if got is None else motion.flicker_image(*got)

    def texture(self, ctx, algo: str, which: str):
        """The GL texture of :meth:`image` (GL rows), uploaded once per frame of the path."""
        key = (algo, which, self.frames_done)
        tex = self._textures.get(key)
        if tex is None:
            img = self.image(algo, which)
            if img is None:
                return None
            h, w, _ = img.shape
            tex = ctx.texture((w, h), 3, np.ascontiguousarray(img[::-1]).tobytes(), dtype="f1")
            tex.repeat_x = tex.repeat_y = False
            self._textures[key] = tex
            _screen(ctx)
        return tex

    # -- lifetime --------------------------------------------------------------------------
    def _drop(self) -> None:
        self.run = None
        self.summary = None
        self._step = False
        self._drop_textures()

    def _drop_textures(self) -> None:
        for tex in self._textures.values():
            tex.release()
        self._textures.clear()

    def _release_pipe(self) -> None:
        if self._pipe is not None:
            self._pipe.release()
            self._pipe = None

    def release(self) -> None:
        self._drop()
        self._release_pipe()
        self.key = None
