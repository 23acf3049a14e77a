"""The checks a case can state, each returning an :class:`Outcome` (pass, FAIL or n/a)."""

from __future__ import annotations

import math

import numpy as np

from app.algorithms import REGISTRY
from app.analysis.stability.model import (
    MIN_GEOMETRY_PX,
    Frame,
    Outcome,
    not_applicable,
    notices_for,
    radius_of,
    view_depth,
)

# --- checks ----------------------------------------------------------------------------------


def fmt(x: float) -> str:
    return f"{x:.3g}"


def plane_within(tol: float, per_algo: dict | None = None):
    """Flat-plane error (raw and filtered) at most ``tol`` (or ``per_algo[algo]``) on the
    first frame."""

    def check(frames, algo, inputs):
        tol_ = (per_algo or {}).get(algo, tol)
        f = frames[0]
        geo = f.geometry
        if geo.sum() < 0.2 * geo.size:
            return Outcome(False, f"the plane covers only {geo.mean():.0%} of the frame")
        err = max(float(np.abs(1 - a[geo]).max()) for a in (f.raw, f.filtered))
        return Outcome(err <= tol_, f"max |1 − A| = {fmt(err)} (≤ {tol_:g})", err)

    return check


def plane_darkens(min_mean: float, min_worst: float):
    """The first frame's plane is darker than A = 1: mean and worst darkening of raw A."""

    def check(frames, algo, inputs):
        f = frames[0]
        dark = 1.0 - f.raw[f.geometry]
        mean, worst = float(dark.mean()), float(dark.max())
        ok = mean >= min_mean and worst >= min_worst
        return Outcome(
            ok,
            f"mean 1 − A = {fmt(mean)} (≥ {min_mean:g}), worst {fmt(worst)} (≥ {min_worst:g})",
            mean,
        )

    return check


def all_equal(value: float = 1.0, tol: float = 0.0):
    """Every pixel (raw and filtered, guard band included) within ``tol`` of ``value``."""

    def check(frames, algo, inputs):
        err = max(float(np.nanmax(np.abs(a - value))) for f in frames for a in (f.raw_full,))
        err = max(err, *(float(np.nanmax(np.abs(f.filtered_full - value))) for f in frames))
        return Outcome(err <= tol, f"max |A − {value:g}| = {fmt(err)} (≤ {tol:g})", err)

    return check


def no_geometry(f: Frame) -> Outcome | None:
    """n/a when frame ``f`` shows fewer than MIN_GEOMETRY_PX pixels of geometry (the view, or
    its clip planes, leave nothing to measure), else None."""
    cam = f.setup.camera
    if not cam.near < cam.far:  # e.g. near 1 m on a scene whose far plane is 5 cm away
        return not_applicable(
            f"the near plane ({cam.near:g} m) is not in front of the far "
            f"plane ({cam.far:g} m): no view"
        )
    n = int(f.geometry.sum())
    if n >= MIN_GEOMETRY_PX:
        return None
    what = "no geometry" if n == 0 else f"only {n} px of geometry"
    return not_applicable(
        f"{what} in view between near {cam.near:g} m and far {cam.far:g} m: nothing to compare"
    )


def no_common_geometry(a: Frame, b: Frame) -> Outcome | None:
    """n/a when frames ``a`` and ``b`` share fewer than MIN_GEOMETRY_PX geometry pixels."""
    for f in (a, b):
        out = no_geometry(f)
        if out is not None:
            return out
    n = int((a.geometry & b.geometry).sum())
    if n >= MIN_GEOMETRY_PX:
        return None
    return not_applicable(f"only {n} px have geometry in both {a.setup.label} and the reference")


def close_to_reference(mean_tol: float, max_tol: float | None = None, which="filtered"):
    """Frame 0 against frame 1 (the reference) on pixels with geometry in both."""

    def check(frames, algo, inputs):
        a, b = frames[0], frames[1]
        na = no_common_geometry(a, b)
        if na is not None:
            return na
        both = a.geometry & b.geometry
        d = np.abs(getattr(a, which) - getattr(b, which))[both]
        mean, worst = float(d.mean()), float(d.max())
        ok = mean <= mean_tol and (max_tol is None or worst <= max_tol)
        bound = f"≤ {mean_tol:g}" + ("" if max_tol is None else f"; max ≤ {max_tol:g}")
        return Outcome(
            ok,
            f"vs {b.setup.label}: mean |ΔA| = {fmt(mean)}, max {fmt(worst)} ({bound})",
            mean,
        )

    return check


def noticed_or_close(mean_tol: float):
    """Either the table warned about frame 0's setup, or it matches frame 1 (reference)."""
    ref = close_to_reference(mean_tol)

    def check(frames, algo, inputs):
        out = ref(frames, algo, inputs)
        notes = notices_for(frames[0].setup, view_depth(frames))
        if not out.applies:
            return out
        if out.ok:
            return Outcome(True, out.measured + ("; notice given" if notes else ""), out.value)
        if notes:
            return Outcome(True, out.measured + "; outside it, and the table warns", out.value)
        return Outcome(False, out.measured + "; and no notice warned of it", out.value)

    return check


def ordered(direction: int, tol: float = 1e-6, which="raw"):
    """Pixelwise order across the frames: direction −1 = A never rises from frame to frame."""

    def check(frames, algo, inputs):
        worst = 0.0
        for a, b in zip(frames, frames[1:], strict=False):
            diff = (getattr(b, which) - getattr(a, which)) * direction
            worst = min(worst, float(np.nanmin(diff)))
        labels = " ≥ " if direction < 0 else " ≤ "
        text = labels.join(f.setup.label for f in frames)
        return Outcome(worst >= -tol, f"A({text}) pixelwise; worst violation {fmt(-worst)}", worst)

    return check


def mean_at_least(bound: float, frac: float | None = None):
    def check(frames, algo, inputs):
        f = frames[0]
        na = no_geometry(f)  # sky is A = 1: a mean over it would pass for nothing
        if na is not None:
            return na
        a = f.filtered[f.geometry]
        mean = float(a.mean())
        if frac is None:
            return Outcome(mean >= bound, f"mean A = {mean:.4f} (≥ {bound:g})", mean)
        share = float((f.raw[f.geometry] >= bound).mean())
        return Outcome(
            share >= frac,
            f"{share:.2%} of px have raw A ≥ {bound:g} (≥ {frac:.0%}); mean {mean:.4f}",
            share,
        )

    return check


def full_samples():
    """Every geometry pixel took the algorithm's full sample count (the radius saturated)."""

    def check(frames, algo, inputs):
        f = frames[0]
        na = no_geometry(f)
        if na is not None:
            return na
        p = f.setup.params
        full = REGISTRY[algo].sample_count(p)
        spp = f.spp[f.geometry]
        share = float((spp == full).mean())
        return Outcome(share == 1.0, f"{share:.2%} of geometry px took all {full} samples", share)

    return check


def filtered_equals_raw():
    def check(frames, algo, inputs):
        f = frames[0]
        err = float(np.abs(f.filtered_full - f.raw_full).max())
        return Outcome(err == 0.0, f"max |filtered − raw| = {fmt(err)} (= 0)", err)

    return check


MIN_CLAMP_PX = 16  # r′_max below which clamp_holds cannot see the wall occlude (HBAO: 13.5 px)


def clamp_holds(margin_px: float = 2.0, tol: float = 1e-3):
    """r′ ≤ r′_max near the near plane, seen on screen: no floor pixel farther than
    r′_max + margin from the wall is darker than 1 − tol (with taps out to r′ it would be),
    while some within reach are (the wall really occludes)."""
    from scipy import ndimage

    def check(frames, algo, inputs):
        knob = REGISTRY[algo].max_radius_px
        f = frames[0]
        if knob is None:
            return Outcome(True, f"{algo} has no projected-radius clamp: finiteness only")
        r_max = float(f.setup.params[knob]) * f.setup.size[1] / 720.0
        world = f.world(full=True)
        geo = f.position_full[..., 3] != 0
        wall = geo & (world[..., 1] > 1e-3)
        floor = geo & ~wall
        dist = ndimage.distance_transform_edt(~wall)
        far = floor & (dist > r_max + margin_px)
        near = floor & (dist <= r_max)
        d_min = float(-f.position_full[..., 2][geo].max())
        unclamped = f.proj_scale * radius_of(algo, f.setup.params) / max(d_min, 1e-30)
        if far.sum() < 20 or near.sum() < 20:
            return Outcome(False, f"setup: {far.sum()} far / {near.sum()} near floor px")
        dark_far = float((1 - f.raw_full[far]).max())
        dark_near = float((1 - f.raw_full[near]).max())
        if dark_far <= tol and dark_near <= 0.05 and r_max < MIN_CLAMP_PX:
            # A few px of reach hold too few taps to show the wall occluding (HBAO's and
            # GTAO's steps): that says nothing of the clamp, which held.
            return not_applicable(
                f"r′_max = {r_max:.1f} px at this size: too few px within reach to see the wall "
                f"occlude (within it up to {fmt(dark_near)}); the clamp held (beyond it ≤ "
                f"{fmt(dark_far)}); run at a size where r′_max ≥ {MIN_CLAMP_PX} px"
            )
        ok = dark_far <= tol and dark_near > 0.05
        return Outcome(
            ok,
            f"r′ unclamped up to {unclamped:.0f} px, r′_max = {r_max:.1f} px: floor beyond "
            f"r′_max darkened by ≤ {fmt(dark_far)} (≤ {tol:g}); within it up to "
            f"{fmt(dark_near)} (> 0.05)",
            dark_far,
        )

    return check


# The crease patch measured under a tilting camera: floor points 0.05..0.5 m from the wall.
CREASE_PATCH = (0.05, 0.5)


def crease_mean(f: Frame) -> float:
    w = f.world()
    m = (
        f.geometry
        & (np.abs(w[..., 1]) < 1e-3)
        & (w[..., 0] > CREASE_PATCH[0])
        & (w[..., 0] < CREASE_PATCH[1])
        & (np.abs(w[..., 2]) < 1.0)
    )
    return float(f.filtered[m].mean()) if m.sum() >= 10 else math.nan


# Each method's bound is its registry entry's tilt_bound (measured over 10°..70° at 128×72,
# 160×90 and 320×180, llvmpipe). Past 70° every method brightens (0.66 at 85°): the 10 m wall
# is then seen edge-on and the screen holds almost none of it.
TILT_BOUND = {a.name: a.tilt_bound for a in REGISTRY.values()}


def tilt_consistent():
    def check(frames, algo, inputs):
        means = [crease_mean(f) for f in frames]
        if any(math.isnan(m) for m in means):
            return Outcome(False, "the crease patch is not visible in every tilt")
        spread = max(means) - min(means)
        bound = TILT_BOUND.get(algo, 0.1)
        text = ", ".join(f"{f.setup.label} {m:.3f}" for f, m in zip(frames, means, strict=True))
        return Outcome(
            spread <= bound, f"crease mean A {text}: spread {spread:.3f} (≤ {bound:g})", spread
        )

    return check


EDGE_REF_GUARD = 256  # px at 720p: as wide as the largest r′_max default, so no tap leaves it
EDGE_BOUND = 0.06  # measured at the default 20 px: Alchemy +0.024..0.036, HBAO +0.020..0.027
# A guard band moves every pixel's sample pattern (the rotation hashes read the pixel), so the
# frames differ by noise even far from the edge: the interior's mean A shifted by up to 0.014
# between them (SteampunkRobot, Alchemy, 160×90). Only an edge bias above this shows.
EDGE_NOISE = 0.01
# Share of the frame's border pixels that must be geometry for the edge to be measured: fewer,
# and the object does not reach the edge (off-frame taps would find nothing either way).
EDGE_MIN_SHARE = 0.01


def frame_border(shape) -> np.ndarray:
    """(h, w) bool: the outermost row and column on every side."""
    m = np.zeros(shape, bool)
    m[0] = m[-1] = True
    m[:, 0] = m[:, -1] = True
    return m


def edge_strip(f: Frame) -> np.ndarray:
    h, w = f.filtered.shape
    e = max(2, h // 18)
    m = np.zeros((h, w), bool)
    m[:, :e] = m[:, -e:] = m[:e] = m[-e:] = True
    return m & f.geometry


def edge_bias():
    """Mean signed A − A_ref (filtered) on the frame's edge strip: frames = [default guard,
    no guard, reference guard]. Off-frame taps count as unoccluded, so edges come out light."""

    def check(frames, algo, inputs):
        ref = frames[2]
        g = frames[0].setup.params["guard_band"]
        if g == 0:
            return not_applicable("the scene's guard band is 0: nothing to compare with none")
        border = frame_border(ref.geometry.shape)
        touching = int((border & ref.geometry).sum())
        if touching < max(1.0, EDGE_MIN_SHARE * border.sum()):
            return not_applicable(
                f"the object never reaches the frame edge ({touching} of {border.sum()} "
                "border px are geometry)"
            )
        bias = []
        for f in frames[:2]:
            m = edge_strip(f) & ref.geometry  # not empty: the border is part of the strip
            bias.append(float((f.filtered - ref.filtered)[m].mean()))
        text = (
            f"edge bias {bias[0]:+.4f} with g = {g} px at 720p, {bias[1]:+.4f} with none "
            f"(≤ {EDGE_BOUND:g})"
        )
        better = not REGISTRY[algo].guard_lowers_edge_bias or bias[0] < bias[1]
        if not better and bias[1] <= EDGE_NOISE:
            better = True
            text += f"; with none it is within the {EDGE_NOISE:g} noise: nothing to remove"
        return Outcome(bias[0] <= EDGE_BOUND and better, text, bias[0])

    return check
