"""In motion: temporal coherence and viewer independence of each method along a camera path.

Every frame of the path (app/camera_path.py) is rendered with the shaders as shipped, every
method from the same G-buffer, the frame's index passed on (``Pipeline.render(frame=i)``, so
a ``noise = rotated`` pattern turns). The figures (each over the filtered AO, what a viewer
sees; ``raw_flicker`` over the AO pass's output):

- **flicker**: for each pair of consecutive frames (t − 1, t), every scene pixel of frame t is
  mapped into frame t − 1 through the two cameras and its G-buffer z, and A_{t−1} read there
  bilinearly (app/analysis/reproject.py); the pairs that are co-visible (depth and normal
  agree within the stated tolerances) give A_t − A_{t−1} at the same surface point. RMS and
  p99 of |A_t − A_{t−1}| over every co-visible pixel of every pair (``flicker``), and RMS per
  pair (``flicker_per_pair``). Off-screen and disoccluded pixels are dropped and counted.
- **view dependence**: the surface points are the scene pixels of the path's middle frame
  (the anchor); each is looked up in every frame the same way, and those co-visible in at
  least half the frames give the standard deviation over frames of A at that point
  (``view_dependence``: RMS and p99 of the per-point deviation), and each frame's mean
  signed error against the world truth (``signed_error_per_frame``; a method whose intensity
  drifts as the view turns shows it here).
- **the world truth's own flicker** at the same points, of the falloff each method is scored
  against (app/algorithms.py ``truth``): the truth is traced per frame with its rays seeded by
  surface position (app/analysis/reference.py ``seeding="position"``, cells of
  :data:`TRUTH_CELL_PX` × the anchor frame's median pixel footprint), so a point keeps its
  rays and what is left is the truth's Monte-Carlo noise along the path: the floor that a
  method's flicker is read against. Cached like every truth.
- **rmse_per_frame**: each method's RMSE against its truth per frame.

:class:`MotionRun` does the work one frame per :meth:`MotionRun.step` (a GUI can run it
between frames and drop it to cancel); :func:`run_motion` runs it to the end with a progress
bar. p99 comes from a histogram of |ΔA| with :data:`HIST_BINS` bins on [0, 1], no coarser
than the largest value seen, so it is exact to 1/HIST_BINS.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from tqdm import tqdm

from app.algorithms import ALGOS, REGISTRY
from app.analysis import MOTION_RAYS, heatmap, reference, reproject
from app.analysis.compare import grey
from app.analysis.plot import plot_curves
from app.camera import Camera, proj_scale
from app.views import caption, grid

HIST_BINS = 1 << 16
TRUTH_CELL_PX = 4.0  # truth's seeding cell, in pixel footprints of the anchor frame
MIN_SEEN = 0.5  # a point counts for view dependence when co-visible in this share of frames
ANIMATION_WIDTH = 320  # widest tile of the animation, px (larger frames are reduced)
DEFAULT_RAYS = MOTION_RAYS


class _Spread:
    """RMS, p99 and max of |values| pooled over many calls, in O(bins) memory."""

    def __init__(self):
        self.hist = np.zeros(HIST_BINS, np.int64)
        self.sum2 = 0.0
        self.n = 0
        self.max = 0.0

    def add(self, values: np.ndarray) -> None:
        v = np.abs(np.asarray(values, np.float64))
        v = v[np.isfinite(v)]
        if not len(v):
            return
        self.hist += np.bincount(
            np.minimum((v * HIST_BINS).astype(np.int64), HIST_BINS - 1), minlength=HIST_BINS
        )
        self.sum2 += float(np.dot(v, v))
        self.n += len(v)
        self.max = max(self.max, float(v.max()))

    def as_dict(self) -> dict:
        if self.n == 0:
            return {"rms": None, "p99": None, "max": None, "count": 0}
        k = int(np.searchsorted(np.cumsum(self.hist), math.ceil(0.99 * self.n)))
        p99 = min((k + 1) / HIST_BINS, self.max) if self.max > 0 else 0.0
        return {"rms": math.sqrt(self.sum2 / self.n), "p99": p99, "max": self.max, "count": self.n}


class _Welford:
    """Per-point mean and variance over frames (exactly 0 for equal values)."""

    def __init__(self, m: int):
        self.n = np.zeros(m, np.int64)
        self.mean = np.zeros(m, np.float64)
        self.m2 = np.zeros(m, np.float64)

    def add(self, values: np.ndarray) -> None:
        ok = np.isfinite(values)
        self.n[ok] += 1
        delta = np.where(ok, values - self.mean, 0.0)
        self.mean[ok] += delta[ok] / self.n[ok]
        self.m2[ok] += delta[ok] * (values[ok] - self.mean[ok])

    def std(self, min_count: int) -> np.ndarray:
        keep = self.n >= max(min_count, 1)
        return np.sqrt(np.maximum(self.m2[keep], 0.0) / self.n[keep])


def _spread_of(std: np.ndarray) -> dict:
    if not len(std):
        return {"rms": None, "p99": None, "points": 0}
    return {
        "rms": float(np.sqrt(np.mean(std * std))),
        "p99": float(np.percentile(std, 99)),
        "points": int(len(std)),
    }


@dataclass
class _Track:
    """What one estimate (a method, or a truth falloff) accumulates along the path."""

    flicker: _Spread = field(default_factory=_Spread)
    raw_flicker: _Spread = field(default_factory=_Spread)
    per_pair: list = field(default_factory=list)
    worst: tuple | None = None  # (rms, pair index t, |ΔA| map (h, w), co-visible mask)
    last: tuple | None = None  # the same for the latest pair
    anchor: _Welford | None = None
    rmse: list = field(default_factory=list)
    signed: list = field(default_factory=list)


@dataclass
class Frame:
    """One rendered frame: per method the filtered and raw A, the lit view; the truths."""

    index: int
    camera: Camera
    geometry: reproject.FrameGeometry
    filtered: dict[str, np.ndarray]
    raw: dict[str, np.ndarray]
    lit: dict[str, np.ndarray]
    truth: dict[str, np.ndarray]  # falloff → A


class MotionRun:
    """The motion measurement of ``algos`` along ``cameras`` on a pipeline, one frame per
    :meth:`step` (module doc). ``rays``: the truth's rays per pixel (0: no truth, and no
    rmse/signed error/truth flicker); ``keep``: keep each frame's images for the pictures."""

    def __init__(
        self,
        pipe,
        cameras: Sequence[Camera],
        algos: Sequence[str] = ALGOS,
        *,
        rays: int = DEFAULT_RAYS,
        keep: bool = True,
        progress: bool | None = None,
        seeding: str = "position",
    ):
        if not cameras:
            raise ValueError("motion: the path has no camera")
        bad = [a for a in algos if a not in REGISTRY]
        if bad or not algos:
            raise ValueError(f"motion: algos {list(algos)!r}: each must be one of {ALGOS}")
        self.pipe = pipe
        self.cameras = list(cameras)
        self.algos = tuple(dict.fromkeys(algos))
        self.rays = int(rays)
        self.keep = keep
        self.progress = progress
        self.seeding = seeding  # the truth's rays: by surface position (module doc) or pixel
        self.falloffs = tuple(dict.fromkeys(REGISTRY[a].truth for a in self.algos))
        self.frames_done = 0
        self.frames: list[Frame] = []  # kept frames (``keep``), else only the last
        self.counts = {"points": 0, "covisible": 0, "off_screen": 0, "disoccluded": 0}
        self.pair_counts: list[dict] = []
        self.tracks = {a: _Track() for a in self.algos}
        self.truth_tracks = {f: _Track() for f in self.falloffs} if self.rays > 0 else {}
        self.anchor_index = len(self.cameras) // 2
        self._anchor = None  # (P, N) of the anchor frame's scene pixels
        self.cell = None
        self._prev: Frame | None = None
        self.truth_seconds = 0.0
        self.truth_from_cache = 0

    @property
    def total(self) -> int:
        return len(self.cameras)

    @property
    def done(self) -> bool:
        return self.frames_done >= self.total

    # -- one frame --------------------------------------------------------------------------
    def _start(self) -> None:
        """The anchor frame's surface points (module doc) and the truth's seeding cell."""
        cam = self.cameras[self.anchor_index]
        self.pipe.render(cam, algos=self.algos[:1], frame=self.anchor_index)
        pos, nrm = self.pipe.read_gbuffer(crop=True)
        g = reproject.frame_geometry(pos, nrm, cam)
        if not g.mask.any():
            raise ValueError(
                f"motion: frame {self.anchor_index} of the path sees no geometry; "
                "choose another camera or path"
            )
        self._anchor = (g.P[g.mask], g.N[g.mask])
        for t in (*self.tracks.values(), *self.truth_tracks.values()):
            t.anchor = _Welford(len(self._anchor[0]))
        depth = -pos[..., 2][g.mask]
        footprint = float(np.median(depth)) / proj_scale(cam.fov_y, g.size[1])
        self.cell = TRUTH_CELL_PX * footprint

    def step(self) -> Frame:
        """Render and measure the next frame; returns it."""
        if self.done:
            raise RuntimeError("motion: every frame of the path is measured")
        if self._anchor is None:
            self._start()
        i = self.frames_done
        cam = self.cameras[i]
        pipe = self.pipe
        pipe.render(cam, algos=self.algos, frame=i)
        pos, nrm = pipe.read_gbuffer(crop=True)
        geo = reproject.frame_geometry(pos, nrm, cam)
        frame = Frame(
            i,
            cam,
            geo,
            {a: pipe.read_ao("filtered", algo=a) for a in self.algos},
            {a: pipe.read_ao("raw", algo=a) for a in self.algos},
            {a: pipe.image("lit", algo=a) for a in self.algos},
            self._truths(),
        )
        self._measure(frame)
        self._prev = frame
        if self.keep:
            self.frames.append(frame)
        else:
            self.frames = [frame]
        self.frames_done += 1
        return frame

    def flicker_map(self, algo: str) -> tuple[np.ndarray, np.ndarray] | None:
        """(|A_t − A_{t−1}| (h, w), co-visible mask) of ``algo`` for the latest pair of
        frames, 0 and False off the co-visible pixels; None before the second frame."""
        last = self.tracks[algo].last
        return None if last is None else (last[2], last[3])

    def _truths(self) -> dict[str, np.ndarray]:
        if self.rays <= 0:
            return {}
        out: dict[str, np.ndarray] = {}
        traced: dict[str, reference.ReferenceResult] = {}
        for f in self.falloffs:
            trace = reference.traced_as(f)
            if trace not in traced:
                res = reference.reference_for(
                    self.pipe,
                    falloff=trace,
                    rays=self.rays,
                    seeding=self.seeding,
                    cell=self.cell if self.seeding == "position" else None,
                    progress=False,
                )
                traced[trace] = res
                self.truth_seconds += res.seconds
                self.truth_from_cache += int(res.from_cache)
            out[f] = traced[trace].get(f)[0]
        return out

    def _measure(self, frame: Frame) -> None:
        geo = frame.geometry
        mask = geo.mask
        # Keyed apart: a method and the truth falloff it is scored against may share a name.
        estimates = {
            ("method", a): (self.tracks[a], frame.filtered[a], frame.raw[a]) for a in self.algos
        }
        estimates.update(
            {("truth", f): (self.truth_tracks[f], frame.truth[f], None) for f in self.truth_tracks}
        )
        # Flicker: frame t's pixels into frame t − 1.
        prev = self._prev
        if prev is not None:
            m = reproject.match(geo.P[mask], geo.N[mask], prev.geometry)
            c = m.counts()
            for k in self.counts:
                self.counts[k] += c[k]
            self.pair_counts.append(c)
            prev_images = {("method", a): (prev.filtered[a], prev.raw[a]) for a in self.algos}
            prev_images.update({("truth", f): (prev.truth[f], None) for f in self.truth_tracks})
            for name, (track, now, raw) in estimates.items():
                before, before_raw = prev_images[name]
                diff = now[mask].astype(np.float64) - m.sample(before)
                track.flicker.add(diff)
                ok = np.isfinite(diff)
                rms = float(np.sqrt(np.mean(diff[ok] ** 2))) if ok.any() else math.nan
                track.per_pair.append(rms)
                if raw is not None:
                    track.raw_flicker.add(raw[mask].astype(np.float64) - m.sample(before_raw))
                # |ΔA| of this pair as an image (the GUI's Flicker view, the worst pair's map).
                heat = np.zeros(mask.shape, np.float64)
                covis = np.zeros(mask.shape, bool)
                heat[mask] = np.where(ok, np.abs(diff), 0.0)
                covis[mask] = ok
                track.last = (rms, frame.index, heat, covis)
                if (
                    self.keep
                    and math.isfinite(rms)
                    and (track.worst is None or rms > track.worst[0])
                ):
                    track.worst = track.last
        # View dependence: the anchor's points in this frame.
        P, N = self._anchor
        am = reproject.match(P, N, geo)
        for _name, (track, now, _raw) in estimates.items():
            track.anchor.add(am.sample(now))
        # Against the truth, per frame.
        for a in self.algos:
            if not self.truth_tracks or not mask.any():
                continue
            e = frame.filtered[a][mask].astype(np.float64) - frame.truth[REGISTRY[a].truth][mask]
            self.tracks[a].rmse.append(float(np.sqrt(np.mean(e * e))))
            self.tracks[a].signed.append(float(np.mean(e)))

    # -- results ----------------------------------------------------------------------------
    def summary(self) -> dict:
        """motion.json's figures (the command adds the path and the settings)."""
        n = self.frames_done
        min_seen = max(1, math.ceil(MIN_SEEN * n))
        pts = self.counts["points"]
        covis = self.counts["covisible"] / pts if pts else None

        def of(track: _Track, with_raw: bool) -> dict:
            vd = _spread_of(track.anchor.std(min_seen)) if track.anchor is not None else {}
            out = {
                "flicker": track.flicker.as_dict(),
                # null, not NaN, for a pair with no co-visible point (JSON has no NaN).
                "flicker_per_pair": [v if math.isfinite(v) else None for v in track.per_pair],
                "view_dependence": {**vd, "signed_error_per_frame": track.signed},
                "worst_pair": None if track.worst is None else [track.worst[1] - 1, track.worst[1]],
            }
            if with_raw:
                out["raw_flicker"] = track.raw_flicker.as_dict()
            return out

        methods = {}
        for a in self.algos:
            t = self.tracks[a]
            methods[a] = {
                **of(t, True),
                "truth": REGISTRY[a].truth,
                "rmse_per_frame": t.rmse,
                "signed_error_per_frame": t.signed,
                "covisible_fraction": covis,
            }
        truth = None
        if self.truth_tracks:
            by = {f: of(t, False) for f, t in self.truth_tracks.items()}
            first = by[self.falloffs[0]]
            truth = {
                "flicker": first["flicker"],
                "falloff": self.falloffs[0],
                "by_falloff": by,
                "rays": self.rays,
                "seeding": self.seeding,
                "cell_m": self.cell,
                "seconds": self.truth_seconds,
                "frames_from_cache": self.truth_from_cache,
            }
        return {
            "frames": n,
            "methods": methods,
            "truth": truth,
            "reprojection": {
                "depth_tolerance": f"|n_tap·(P − P_tap)| <= {reproject.DEPTH_TOL:g} × depth",
                "normal_tolerance_deg": reproject.NORMAL_TOL_DEG,
                "snap_px": reproject.SNAP_PX,
                "pairs": max(0, n - 1),
                **self.counts,
                "covisible_fraction": covis,
                "per_pair": self.pair_counts,
            },
            "view_dependence_points": {
                "anchor_frame": self.anchor_index,
                "min_frames_seen": min_seen,
            },
        }


def run_motion(
    pipe,
    cameras: Sequence[Camera],
    algos: Sequence[str] = ALGOS,
    *,
    rays: int = DEFAULT_RAYS,
    keep: bool = True,
    progress: bool | None = None,
    each_frame: Callable[[Frame], None] | None = None,
    seeding: str = "position",
) -> MotionRun:
    """Run every frame of the path (a progress bar on stderr: ``progress`` None = only on a
    terminal); ``each_frame(frame)`` after each one."""
    run = MotionRun(pipe, cameras, algos, rays=rays, keep=keep, progress=progress, seeding=seeding)
    bar = tqdm(
        total=run.total,
        desc="motion",
        unit="frame",
        file=sys.stderr,
        disable=None if progress is None else not progress,
        dynamic_ncols=True,
    )
    try:
        while not run.done:
            frame = run.step()
            bar.update(1)
            if each_frame is not None:
                each_frame(frame)
    finally:
        bar.close()
    return run


# -- pictures -----------------------------------------------------------------------------------
def _gaps(values: list) -> list[float]:
    """motion.json's nulls (a pair with no co-visible point) as gaps in a curve."""
    return [math.nan if v is None else v for v in values]


def picture(run: MotionRun, doc: dict, title: str) -> np.ndarray:
    """motion.png: per-frame RMSE and per-pair flicker curves per method (the truth's flicker
    dashed), and per method the |ΔA| heat map of its worst pair, with a key."""
    methods = doc["methods"]
    truth = doc.get("truth")
    series_rmse = [
        (REGISTRY[a].title, REGISTRY[a].colour, m["rmse_per_frame"], False)
        for a, m in methods.items()
    ]
    series_flicker = [
        (REGISTRY[a].title, REGISTRY[a].colour, _gaps(m["flicker_per_pair"]), False)
        for a, m in methods.items()
    ]
    if truth:
        for f, t in truth["by_falloff"].items():
            # In the colour of the (first) method scored against it, dashed.
            colour = next(REGISTRY[a].colour for a in methods if REGISTRY[a].truth == f)
            series_flicker.append(
                (f"world truth ({f} falloff)", colour, _gaps(t["flicker_per_pair"]), True)
            )
    plots = []
    if any(m["rmse_per_frame"] for m in methods.values()):
        plots.append(
            plot_curves(
                series_rmse,
                title="RMSE vs the world truth per frame",
                xlabel="frame",
                ylabel="RMSE",
            )
        )
    plots.append(
        plot_curves(
            series_flicker,
            title="flicker: RMS of A_t − A_{t−1} at co-visible points, per pair",
            xlabel="pair (t − 1, t): t",
            ylabel="RMS |ΔA|",
            x0_value=1,
        )
    )
    worst = [(a, run.tracks[a].worst) for a in run.algos if run.tracks[a].worst is not None]
    tiles = []
    if worst:
        vmax = max(float(np.percentile(w[2][w[3]], 99.5)) if w[3].any() else 0.0 for _, w in worst)
        vmax = max(vmax, 1e-3)
        for a, (rms, t, heat, covis) in worst:
            img = heatmap.value_map(heat, covis, vmax=vmax, title="|A_t − A_{t−1}|")
            tiles.append(
                caption(
                    img,
                    f"{REGISTRY[a].title}: worst pair, frames {t - 1} and {t}",
                    f"RMS {rms:.4f} · grey: off screen, disoccluded or sky",
                )
            )
    rows = [_hstack(plots)]
    if tiles:
        rows.append(_hstack(tiles))
    return caption(_vstack(rows), title)


FLICKER_KEY_MAX = 0.1  # |ΔA| at the top of the Flicker view's key


def flicker_image(heat: np.ndarray, covis: np.ndarray, vmax: float = FLICKER_KEY_MAX):
    """A |ΔA| map (:meth:`MotionRun.flicker_map`) as a heat map with its key: (h, w′, 3)
    uint8, grey where the pixel is not co-visible (off screen, disoccluded or sky)."""
    return heatmap.value_map(heat, covis, vmax=vmax, title="|A_t − A_{t−1}|")


def _hstack(images: list[np.ndarray]) -> np.ndarray:
    h = max(i.shape[0] for i in images)
    padded = [np.pad(i, ((0, h - i.shape[0]), (0, 6), (0, 0)), constant_values=255) for i in images]
    return np.concatenate(padded, 1)


def _vstack(images: list[np.ndarray]) -> np.ndarray:
    w = max(i.shape[1] for i in images)
    padded = [np.pad(i, ((0, 6), (0, w - i.shape[1]), (0, 0)), constant_values=255) for i in images]
    return np.concatenate(padded, 0)


def _reduce(img: np.ndarray) -> np.ndarray:
    k = max(1, math.ceil(img.shape[1] / ANIMATION_WIDTH))
    return img[::k, ::k] if k > 1 else img


def animation_frames(run: MotionRun, title: str) -> list[np.ndarray]:
    """The side-by-side of the path: per method a column, lit above raw A, each frame
    labelled with its index and camera."""
    out = []
    for fr in run.frames:
        tiles = []
        for a in run.algos:
            tiles.append(caption(_reduce(fr.lit[a]), f"{REGISTRY[a].short}: lit"))
        for a in run.algos:
            tiles.append(caption(_reduce(grey(fr.raw[a])), f"{REGISTRY[a].short}: raw A"))
        sheet = grid(tiles, cols=len(run.algos))
        # The frame first: a narrow sheet clips the caption's end.
        out.append(caption(sheet, f"frame {fr.index} (0–{run.total - 1}) · {title}"))
    return out


def write_animation(frames: list[np.ndarray], path, ms_per_frame: int = 250):
    """An animated PNG (APNG, Pillow), looping, written atomically."""
    from PIL import Image

    from app.fileio import atomic_write

    images = [Image.fromarray(np.ascontiguousarray(f)) for f in frames]

    def write(tmp: str) -> None:
        images[0].save(
            tmp,
            format="PNG",
            save_all=True,
            append_images=images[1:],
            duration=ms_per_frame,
            loop=0,
        )

    return atomic_write(path, write)


def table(doc: dict) -> str:
    """The figures as a terminal table."""
    head = (
        f"{'method':8s} {'flicker rms':>11s} {'p99':>7s} {'raw rms':>8s} {'view dep':>9s} "
        f"{'p99':>7s} {'RMSE mean':>9s} {'signed range':>13s}"
    )
    lines = [head, "-" * len(head)]

    def f(v, w=7, p=4):
        return f"{v:{w}.{p}f}" if isinstance(v, int | float) else f"{'-':>{w}s}"

    for a, m in doc["methods"].items():
        rm = m["rmse_per_frame"]
        sg = m["signed_error_per_frame"]
        rng = f"{min(sg):+.4f}..{max(sg):+.4f}" if sg else "-"
        lines.append(
            f"{a:8s} {f(m['flicker']['rms'], 11)} {f(m['flicker']['p99'])} "
            f"{f(m['raw_flicker']['rms'], 8)} {f(m['view_dependence']['rms'], 9)} "
            f"{f(m['view_dependence']['p99'])} {f(sum(rm) / len(rm) if rm else None, 9)} "
            f"{rng:>13s}"
        )
    t = doc.get("truth")
    if t:
        lines.append(
            f"{'truth':8s} {f(t['flicker']['rms'], 11)} {f(t['flicker']['p99'])} "
            f"({t['falloff']}, {t['rays']} rays/pixel, seeded by {t['seeding']})"
        )
    r = doc["reprojection"]
    if r["points"]:
        lines.append(
            f"co-visible {100 * r['covisible_fraction']:.1f} % of {r['points']} pixel pairs; "
            f"dropped {r['off_screen']} off screen, {r['disoccluded']} disoccluded"
        )
    return "\n".join(lines)


# -- flicker as a figure of a setting (sweep --metric flicker, tune --max-flicker) -------------
# The probe path: an orbit of PROBE_ORBIT_DEG in total over PROBE_FRAMES frames (2° a frame)
# about the view's target, no truth: the flicker of the filtered AO alone.
PROBE_FRAMES = 5
PROBE_ORBIT_DEG = 8.0


def probe_cameras(scene, camera: Camera) -> list[Camera]:
    """The probe path's cameras from ``camera`` (its clip planes fitted over the path)."""
    from app.camera_path import cameras, parse_path

    return cameras(parse_path(f"orbit:{PROBE_ORBIT_DEG:g}"), camera, PROBE_FRAMES, scene.bounds)


def probe_description() -> str:
    return f"orbit {PROBE_ORBIT_DEG:g}° over {PROBE_FRAMES} frames, filtered A, no truth"


def flicker_of(pipe, cams: Sequence[Camera], algo: str) -> dict:
    """Flicker RMS and p99 of ``algo`` at the pipeline's current settings along ``cams``
    (:func:`probe_cameras`); the pipeline's targets then hold the path's last frame."""
    run = MotionRun(pipe, cams, (algo,), rays=0, keep=False)
    while not run.done:
        run.step()
    return run.summary()["methods"][algo]["flicker"]
