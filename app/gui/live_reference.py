"""The live reference: a progressive ray-traced ground truth of the frame on screen, and the
signed error of Alchemy AO against it.

:class:`app.analysis.reference.Reference` traces a few rays per pixel per pass from the same
G-buffer positions the shaders read, in a background thread (Embree releases the GIL), so
the artist watches it converge. It runs only while a reference view is on screen and the
frame is still (paused while the artist drags: the CPU goes to the previews), and restarts
when the camera, r, the normals or the render size change; σ, k and the rest do not change
the truth, only the error map.

Falloff: ``alchemy`` (Zhukov's obscurance with the talk's g, u = r/π: the truth that Alchemy
AO implies, docs/algorithms.md §5b). The error view is Alchemy's filtered AO − reference on
[−0.25, 0.25]: red where Alchemy is too dark, blue where it is too light.
"""

from __future__ import annotations

import os
import threading
from dataclasses import dataclass

import numpy as np

from app.algorithms import PRIMARY

FALLOFF = PRIMARY.truth  # the live reference is the primary method's truth
RAYS_PER_PASS = 2
RAYS_TARGET = 64
ERROR_RANGE = 0.25
ERROR_LEGEND = f"{PRIMARY.short} − reference, ±0.25: red too dark · blue too light"
# Tracing threads: all cores but one, which stays with the GUI and llvmpipe.
THREADS = max(1, (os.cpu_count() or 2) - 1)


@dataclass
class Snapshot:
    key: tuple
    mean: np.ndarray  # (h, w) float32 A_ref, row 0 = top, sky = 1
    mask: np.ndarray  # (h, w) bool scene pixels
    rays: int
    stderr: float  # mean per-pixel standard error over the scene pixels
    version: int


class LiveReference:
    def __init__(self, rays_target: int = RAYS_TARGET, rays_per_pass: int = RAYS_PER_PASS):
        self.rays_target = rays_target
        self.rays_per_pass = rays_per_pass
        self.key: tuple | None = None
        self.error: str | None = None
        self.paused = threading.Event()
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._snapshot: Snapshot | None = None
        self._thread: threading.Thread | None = None
        self._tracers: dict[int, object] = {}
        self._version = 0

    def _tracer(self, scene):
        from app.analysis.reference import Tracer

        t = self._tracers.get(id(scene))
        if t is None:
            self._tracers.clear()  # one scene at a time
            t = self._tracers[id(scene)] = Tracer(scene)
        return t

    def start(self, key: tuple, scene, pipeline) -> None:
        """Begin a new reference for ``pipeline``'s last frame (call on the GUI thread: it
        reads the G-buffer back)."""
        from app.analysis.reference import Reference

        self.stop()
        self.key = key
        self.error = None
        try:
            position, normal = pipeline.read_gbuffer(crop=True)
            normals = "gbuffer" if pipeline.params["normals"] == "face" else "hit"
            ref = Reference(
                scene,
                position,
                normal,
                pipeline.frame.view,
                float(pipeline.params["r"]),
                FALLOFF,
                normals=normals,
                threads=THREADS,
                tracer=self._tracer(scene),
            )
        except Exception as exc:  # Embree missing, a degenerate frame: say so, keep going
            self.error = f"reference: {type(exc).__name__}: {exc}"
            return
        stop = self._stop = threading.Event()
        self._thread = threading.Thread(
            target=self._run, args=(ref, key, stop), name="aostudio-reference", daemon=True
        )
        self._thread.start()

    def _run(self, ref, key: tuple, stop: threading.Event) -> None:
        try:
            while not stop.is_set() and ref.rays_done < self.rays_target:
                if self.paused.is_set():
                    stop.wait(0.05)
                    continue
                ref.step(self.rays_per_pass)
                mean = ref.mean(FALLOFF)
                err = ref.stderr(FALLOFF)
                se = float(err[ref.mask].mean()) if ref.mask.any() else 0.0
                with self._lock:
                    if stop.is_set():
                        return
                    self._version += 1
                    self._snapshot = Snapshot(
                        key, mean, ref.mask.copy(), ref.rays_done, se, self._version
                    )
        except Exception as exc:
            self.error = f"reference: {type(exc).__name__}: {exc}"

    def snapshot(self) -> Snapshot | None:
        with self._lock:
            s = self._snapshot
        return s if s is not None and s.key == self.key else None

    def stop(self) -> None:
        self._stop.set()
        with self._lock:
            self._snapshot = None
        self.key = None

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()


def reference_image(snap: Snapshot) -> np.ndarray:
    """(h, w, 3) uint8: A_ref as sRGB-encoded grey, as composite.frag shows raw/filtered A."""
    a = np.clip(snap.mean.astype(np.float64), 0.0, 1.0)
    srgb = np.where(a <= 0.0031308, 12.92 * a, 1.055 * a ** (1 / 2.4) - 0.055)
    g = np.clip(srgb * 255.0 + 0.5, 0, 255).astype(np.uint8)
    return np.repeat(g[..., None], 3, axis=2)


def error_image(estimate: np.ndarray, snap: Snapshot) -> np.ndarray:
    """(h, w, 3) uint8 signed error map, no colour bar (so it lines up with the other views
    in the A/B wipe; the view's legend says what the colours mean)."""
    from app.analysis.heatmap import signed_error_map

    return signed_error_map(estimate, snap.mean, snap.mask, ERROR_RANGE, colour_bar=False)
