"""What the studio's frames cost: the window's frame rate, a log of every frame (its time,
whether the artist was interacting, what it rendered, where its CPU time went) and the passes
of the frames that rendered. The Timings section and the status line show it; the self-test
reads it (app/commands/gui_selftest.py)."""

from __future__ import annotations

import collections

import numpy as np

FPS_WINDOW_S = 1.0


class FrameStats:
    def __init__(self):
        self.times: collections.deque = collections.deque(maxlen=2000)
        # A row a frame: (frame ms, interacting, what it rendered, its render ms (passes,
        # composite, uploads), of which composite ms, the panels' ms)
        self.log: list[tuple[float, bool, str, float, float, float]] = []
        self.pass_history: collections.deque = collections.deque(maxlen=240)
        # Where the last frame's CPU time went (ms); ImGui's own drawing and the swap after.
        self.parts: dict = {}
        self._last = 0.0

    def begin(self, now: float, interacting: bool, did: str) -> None:
        """A frame starts at ``now``: log the one before (``did``: what it rendered)."""
        if self._last:
            dt = (now - self._last) * 1e3
            fp = self.parts
            self.log.append(
                (dt, interacting, did)
                + tuple(fp.get(k, 0.0) for k in ("render", "composite", "ui"))
            )
            del self.log[:-5000]
        self._last = now
        self.times.append(now)

    def rendered(self, did: str, stats, composite_ms: float) -> None:
        """The frame rendered ``did`` with the passes of ``stats`` (the renderer's FrameInfo)."""
        times = {**stats.times_ms, "composite": composite_ms}
        self.pass_history.append((did, times, stats.total_ms, stats.size))

    def fps(self) -> float:
        """Frames per second over the last second."""
        t = list(self.times)
        if len(t) < 2:
            return 0.0
        recent = [x for x in t if x >= t[-1] - FPS_WINDOW_S]
        if len(recent) < 2:
            recent = t[-2:]
        return (len(recent) - 1) / max(recent[-1] - recent[0], 1e-9)

    def summary(self) -> dict:
        """Median frame time → fps while interacting (previews) and while still."""

        def stat(rows):
            if not rows:
                return None
            ms = float(np.median([r[0] for r in rows]))
            return {"frames": len(rows), "median_ms": ms, "fps": 1e3 / ms}

        log = self.log[3:]
        return {
            "interacting": stat([r for r in log if r[1]]),
            "interacting_rendered": stat([r for r in log if r[1] and r[2]]),
            "idle": stat([r for r in log if not r[1] and not r[2]]),
        }
