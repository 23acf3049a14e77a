"""The analyses that follow the frame on screen, stepped once per GUI frame: the live
reference (and the Reference and Error views, the speed-against-accuracy points), the error
decomposition while its section is open, and the In motion path while its section is open.

GL work happens here, on the GUI thread, at the start of a frame (app.gui.studio); the traces
run in the models' own threads (app.gui.live_reference, app.gui.decomposition,
app.gui.motion_view).
"""

from __future__ import annotations

from collections.abc import Callable

from app.algorithms import PRIMARY
from app.gui import decomposition, dialogs, live_reference, motion_view
from app.gui.renderer import algos_for


class LiveAnalyses:
    """The three live analyses of the document ``session`` shown in ``viewer``; failures go
    to ``error`` (each once)."""

    def __init__(self, session, viewer, ui: dialogs.UiState, error: Callable[[str], None]):
        self.session = session
        self.viewer = viewer
        self.ui = ui
        self.error = error
        self.ctx = None
        self.interacting = False
        self.live = live_reference.LiveReference()
        # The "Where the error comes from" panel: its model, whether it is open (the panel
        # sets it each frame) and the last failure it showed.
        self.decomposition = decomposition.LiveDecomposition(rays=self.live.rays_target)
        self.decomposition_open = False
        self._decomposition_error: str | None = None
        # The "In motion" section: its model, whether it is open, the last failure shown.
        self.motion = motion_view.LiveMotion()
        self.motion_open = False
        self._motion_error: str | None = None
        self._ref_shown: tuple | None = None  # (snapshot version, full frames) on screen

    def step(self, ctx, interacting: bool) -> None:
        """This frame's share of the work; ``interacting``: a drag or an edit is going on."""
        self.ctx, self.interacting = ctx, interacting
        self._reference_frame()
        self._decomposition_frame()
        self._motion_frame()

    @property
    def busy(self) -> bool:
        """Work remains: the window must not idle."""
        return self.live.running or self.decomposition.busy or self.motion.busy

    def release(self) -> None:
        self.live.stop()
        self.decomposition.release()
        self.motion.release()

    def _reference_frame(self) -> None:
        """Keep the live reference and its error map in step with the frame on screen."""
        live, r, v = self.live, self.session.renderer, self.viewer
        wanted = {"reference", "error"} & set(self.viewer.state.visible())
        if not wanted and not self.decomposition_open:  # the panel needs the reference too
            if live.key is not None:
                live.stop()
            return
        if self.interacting:
            live.paused.set()
        else:
            live.paused.clear()
        if not r.settled or self.interacting:
            return  # restart once the new frame is on screen at full resolution
        key = self._reference_key()
        if key != live.key:
            live.start(key, self.session.scene, r.full)
            for view in ("reference", "error"):
                r.drop(view)
            self._ref_shown = None
            if live.error:
                self.error(live.error)
        snap = live.snapshot()
        if snap is None:
            v.titles["reference"] = "Reference (ray-traced): tracing…"
            return
        v.titles["reference"] = (
            f"Reference (ray-traced): {snap.rays}/{live.rays_target} rays/px, "
            f"std. error {snap.stderr:.3f}"
        )
        v.titles["error"] = f"Error: Alchemy − reference ({snap.rays} rays/px)"
        v.legends["error"] = live_reference.ERROR_LEGEND
        shown = (snap.version, r.frames_rendered["full"])
        if shown != self._ref_shown:
            # CPU images, written when the reference or the frame changed, not per frame; the
            # full frame's AO is read back once per full frame.
            r.upload("reference", live_reference.reference_image(snap))
            if self._estimate is None or self._estimate[0] != (id(r), shown[1]):
                self._estimate = ((id(r), shown[1]), r.read_ao("filtered"))
            estimate = self._estimate[1]
            if "error" in wanted:
                r.upload("error", live_reference.error_image(estimate, snap))
            self._ref_shown = shown
            self._speed_vs_accuracy(key, estimate, snap)

    _estimate: tuple | None = None  # ((renderer, full frames), its filtered AO read back)

    def _reference_key(self) -> tuple:
        """What the live reference of the frame on screen depends on (a change restarts it)."""
        p, r = self.session.renderer.good_params, self.session.renderer
        return (
            self.session.camera(),
            p.r,
            p.normals,
            p.depth,
            p.guard_band,
            r.size,
            id(self.session.scene),
        )

    def _decomposition_frame(self) -> None:
        """Step the error decomposition of the frame on screen while its panel is open: GL
        work here (at most one converged-estimate rotation a frame), traces in its thread."""
        d, r = self.decomposition, self.session.renderer
        if not self.decomposition_open:
            d.suspend()
            return
        req = decomposition.Request(
            self._reference_key(),
            self.session.scene,
            self.session.camera(),
            r.good_params,
            r.size,
            d.algos,
        )
        go = r.settled and not self.interacting and self.live.key == req.ref_key
        d.update(req, self.live.snapshot(), self.ctx, r.programs, go=go)
        if self.live.error and d.stage == "waiting":
            d.status = f"no reference to wait for: {self.live.error}"
        if d.error and d.error != self._decomposition_error:
            self.error(d.error)
        self._decomposition_error = d.error

    def _motion_frame(self) -> None:
        """Play the In motion path while its section is open: one frame of it per GUI frame
        (app/gui/motion_view.py), at the live parameters from the camera on screen."""
        m, r = self.motion, self.session.renderer
        if not self.motion_open:
            m.pause()
            return
        extra = self.ui.extra
        req = motion_view.Request(
            self.session.scene,
            self.session.camera(),
            r.good_params,
            r.size,
            extra.get("motion_path", motion_view.DEFAULT_PATH),
            int(extra.get("motion_frames", motion_view.DEFAULT_FRAMES)),
            algos_for(self.viewer.state.primary()),
        )
        if self.interacting or not r.settled:
            return  # a drag changes the frame every frame: the path restarts when it ends
        m.update(req, self.ctx, r.programs)
        if m.error and m.error != self._motion_error:
            self.error(m.error)
        self._motion_error = m.error

    def _speed_vs_accuracy(self, key: tuple, estimate, snap) -> None:
        """One point per parameter set tried on this frame: AO + filter ms at full size
        (llvmpipe wall time) against RMSE to the live reference (scene pixels)."""
        from app.analysis.metrics import rmse

        if self.accuracy_key != key:
            self.accuracy_key, self.accuracy_points = key, {}
        t = self.session.renderer.full_times_ms
        me = PRIMARY.name  # the live reference is its truth
        ms = t.get(f"{me}.ao", 0.0) + t.get(f"{me}.filter", 0.0)
        p = self.session.renderer.good_params
        pkey = p
        prev = self.accuracy_points.get(pkey)
        if prev is not None and prev[0] > 0:
            ms = ms or prev[0]  # keep the time measured when this set was rendered
        label = f"s={p.s} B={p.max_bands} R={p.filter_radius} σ={p.sigma:.3g} k={p.k:.3g}"
        self.accuracy_points[pkey] = (ms, rmse(estimate, snap.mean, snap.mask), label, snap.rays)

    accuracy_key: tuple | None = None

    accuracy_points: dict = {}
