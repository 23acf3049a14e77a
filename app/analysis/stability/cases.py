"""The case table: every extreme the matrix runs, with what must hold there."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

from app import params as P
from app.algorithms import ALGOS, REGISTRY, owners
from app.analysis.stability.checks import (
    EDGE_BOUND,
    EDGE_REF_GUARD,
    all_equal,
    clamp_holds,
    close_to_reference,
    edge_bias,
    filtered_equals_raw,
    fmt,
    full_samples,
    mean_at_least,
    no_geometry,
    noticed_or_close,
    ordered,
    plane_darkens,
    plane_within,
    tilt_consistent,
)
from app.analysis.stability.model import (
    Case,
    Inputs,
    Outcome,
    Setup,
    radius_changes,
    synthetic_params,
)
from app.analysis.stability.scenes import (
    bad_vertices,
    empty_scene,
    huge_triangle,
    near_plane_scene,
    poison_gbuffer,
    room,
    tilt_cameras,
)
from app.camera import Camera
from app.synthetic import flat_plane, wall_on_floor

# --- the cases -------------------------------------------------------------------------------

# Tolerances, stated once (measured on llvmpipe at the small targets; see the report).
PLANE_TOL = 1e-3  # flat plane at z32f / d32f / d24, and at d16 with β ≥ 1e-4 and near ≥ 0.5 m
# A method's own flat-plane bounds (app/algorithms.py): at d16 (plane_tol_d16: VO has no bias
# β) and through the half-resolution path (plane_tol_half: VO's tangent-plane calibration reads
# the 16-bit octahedral normal, about 3e-5 per component, up to 1.3e-3 on a grazing plane).
D16_TOLS = {a.name: a.plane_tol_d16 for a in REGISTRY.values() if a.plane_tol_d16 is not None}
HALF_TOLS = {a.name: a.plane_tol_half for a in REGISTRY.values() if a.plane_tol_half is not None}
GAME_NEAR = 0.5  # a game-like near plane (m) for the talk's 16-bit slide
SLIDE_SIZE = (320, 180)


def _plane(inputs, near=GAME_NEAR, size=None, **changes) -> Setup:
    scene, cam = inputs.synthetic("plane", flat_plane)
    cam = replace(cam, near=near)
    return Setup(
        scene,
        cam,
        synthetic_params(0.5, **changes),
        size or inputs.size,
        _label(changes),
        plane=True,
    )


def _slide(inputs, depth="d16", **changes) -> Setup:
    """The talk's 16-bit slide: a flat plane at no less than 320×180, where enough pixels
    lie at 2–5 m for β = 0's round-off to show whatever the matrix's target size."""
    w, h = inputs.size
    size = (w, h) if h >= SLIDE_SIZE[1] else SLIDE_SIZE
    return _plane(inputs, size=size, depth=depth, **changes)


def _label(changes: dict) -> str:
    return (
        ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in changes.items())
        or "defaults"
    )


def _scene(inputs, label=None, camera=None, size=None, **changes) -> Setup:
    return Setup(
        inputs.scene,
        camera or inputs.camera,
        inputs.params.replace(**changes),
        size or inputs.size,
        label or _label(changes),
    )


def _crease(inputs, camera=None, label=None, **changes) -> Setup:
    scene, cam = inputs.synthetic("crease", wall_on_floor)
    return Setup(
        scene,
        camera or cam,
        synthetic_params(1.0, **changes),
        inputs.size,
        label or _label(changes),
    )


def _pair(variant: Callable[[Inputs, str], Setup], reference: Callable[[Inputs, str], Setup]):
    def setups(inputs, algo):
        return [variant(inputs, algo), reference(inputs, algo)]

    return setups


def _one(build: Callable[[Inputs, str], Setup]):
    return lambda inputs, algo: [build(inputs, algo)]


def _clip(near=None, far=None, depth="d24"):
    def variant(inputs, algo):
        cam = inputs.camera
        cam = replace(
            cam,
            near=near if near is not None else cam.near,
            far=far if far is not None else cam.far,
        )
        return _scene(
            inputs, f"near={cam.near:g}, far={cam.far:g}, {depth}", camera=cam, depth=depth
        )

    def reference(inputs, algo):
        s = variant(inputs, algo)
        return replace(s, params=s.params.replace(depth="z32f"), label="z32f, same clip planes")

    return _pair(variant, reference)


def _radius_scale(factor):
    def build(inputs, algo):
        r = factor * max(inputs.scene.diagonal, 1e-6)
        return _scene(inputs, f"{REGISTRY[algo].radius} = {r:.3g} m", **radius_changes(algo, r))

    return build


def _max_samples(inputs, algo, fraction=1.0):
    changes = {}
    for n in REGISTRY[algo].samples:
        v = max(int(P.BY_NAME[n].lo), int(P.BY_NAME[n].hi * fraction))
        step = P.BY_NAME[n].step or 1  # VO's samples come in pairs
        changes[n] = v + (-(v - int(P.BY_NAME[n].lo)) % step)
    return _scene(inputs, **changes)


def _half_samples(inputs, algo):
    return _max_samples(inputs, algo, 0.5)


def _min_samples(inputs, algo):
    # Every count the method has, and those the tuner varies with them (Alchemy's bands).
    a = REGISTRY[algo]
    changes = {n: int(P.BY_NAME[n].lo) for n in (*a.samples, *a.lattice)}
    return _scene(inputs, **changes)


def _own_extremes(inputs, algo):
    """One frame per end of each of the method's own numeric table entries (lo and hi; an
    open lo is left out), the others at the scene's values: every method's parameter space at
    its corners, read from the registry and the table, so a new method is covered too."""
    out = []
    for p in REGISTRY[algo].params:
        if p.type not in (int, float) or p.lo is None or p.hi is None or p.choices:
            continue
        for v in (() if p.lo_open else (p.lo,)) + (p.hi,):
            v = int(v) if p.type is int else float(v)
            try:
                out.append(_scene(inputs, f"{p.name}={v:g}", **{p.name: v}))
            except P.ParamError:
                pass  # a combination the table refuses (max_bands > s): not a frame
    return out


def _gain_zero(inputs, algo):
    return _scene(inputs, **{REGISTRY[algo].gain: 0.0})


def _defaults(inputs, algo):
    return _scene(inputs, "scene defaults")


def _near_clamp(inputs, algo):
    scene, cam = inputs.synthetic("near", near_plane_scene)
    h = inputs.size[1]
    # The registry's near_plane_r: Alchemy a 5 cm radius, whose unclamped r′ spans the frame
    # near the camera; HBAO and VO ignore samples farther than R in the world, so they get
    # R = 1 m (the wall in reach).
    r = REGISTRY[algo].near_plane_r
    changes = {"sigma": 1.0, "epsilon": 1e-8}
    knob = REGISTRY[algo].max_radius_px
    if knob is not None:
        changes[knob] = (h / 4.0) * 720.0 / h  # r′_max = a quarter of the frame height
    return Setup(scene, cam, synthetic_params(r, **changes), inputs.size, "touching the near plane")


def _grazing_plane(inputs, algo):
    """A plane seen at 89.9° from its normal at the centre of the frame (0.1° below the
    horizon) from 1 cm up; r scaled so the grazing pixels still take samples."""
    scene, _ = inputs.synthetic("plane", flat_plane)
    h = 0.01
    dist = h / math.tan(math.radians(0.1))
    cam = Camera((0.0, h, 0.0), (0.0, 0.0, -dist), fov_y=20.0, near=0.002, far=1000.0)
    return Setup(scene, cam, synthetic_params(0.5), inputs.size, "89.9° at the centre", plane=True)


def _grazing_wall(inputs, algo):
    """Looking along the wall of the crease scene, 0.1° off its plane."""
    scene, _ = inputs.synthetic("crease", wall_on_floor)
    d = 6.0
    off = d * math.tan(math.radians(0.1))
    cam = Camera((off, 1.0, 6.0), (0.0, 1.0, 0.0), fov_y=50.0, near=0.05, far=100.0)
    return Setup(scene, cam, synthetic_params(1.0), inputs.size, "along the wall, 0.1° off")


def _tilts(inputs, algo):
    scene, _ = inputs.synthetic("crease", wall_on_floor)
    return [Setup(scene, c, synthetic_params(1.0), inputs.size, c.name) for c in tilt_cameras()]


def _room(inputs, algo):
    scene, cam = inputs.synthetic("room", room)
    return Setup(scene, cam, synthetic_params(1.0), inputs.size, "inside a closed box")


def _bad_vertices(inputs, algo):
    dirty, clean, cam = inputs.synthetic("bad", bad_vertices)
    return [
        Setup(dirty, cam, synthetic_params(1.0), inputs.size, "with bad triangles"),
        Setup(clean, cam, synthetic_params(1.0), inputs.size, "clean scene"),
    ]


def _huge(inputs, algo):
    scene, cam = inputs.synthetic("huge", huge_triangle)
    return Setup(scene, cam, synthetic_params(1.0), inputs.size, "1e6 and 1e30 m triangles")


def _poisoned(inputs, algo):
    scene, cam = inputs.synthetic("crease", wall_on_floor)
    return Setup(
        scene,
        cam,
        synthetic_params(1.0),
        inputs.size,
        "NaN/Inf in the G-buffer",
        poison=poison_gbuffer,
    )


def _edge_frames(inputs, algo):
    g = int(inputs.params["guard_band"])
    return [
        _scene(inputs, f"g = {g}"),
        _scene(inputs, "g = 0", guard_band=0),
        _scene(inputs, f"g = {EDGE_REF_GUARD}", guard_band=EDGE_REF_GUARD),
    ]


def _empty(inputs, algo):
    _, cam = inputs.synthetic("crease", wall_on_floor)
    return Setup(empty_scene(), cam, synthetic_params(1.0), inputs.size, "no meshes")


def _tiny_target(inputs, algo):
    return _scene(inputs, "1×1", size=(1, 1))


def _large_target(inputs, algo):
    return _scene(inputs, f"{inputs.large_size[0]}×{inputs.large_size[1]}", size=inputs.large_size)


def _large_reference(inputs, algo):
    w, h = inputs.large_size
    small = max(1, round(inputs.size[1] * w / h)), inputs.size[1]
    return _scene(inputs, f"{small[0]}×{small[1]}", size=small)


def _large_check(mean_tol: float):
    def check(frames, algo, inputs):
        a, b = frames
        na = no_geometry(a) or no_geometry(b)  # two sizes: no pixelwise overlap to take
        if na is not None:
            return na
        ma = float(a.filtered[a.geometry].mean())
        mb = float(b.filtered[b.geometry].mean())
        d = abs(ma - mb)
        return Outcome(
            d <= mean_tol,
            f"mean A {ma:.4f} vs {mb:.4f} at {b.setup.label}: |Δ| = {fmt(d)} (≤ {mean_tol:g})",
            d,
        )

    return check


# The smallest target at which "AO at half resolution keeps the full-resolution level" is
# asked. Every method reads whole pixels within r′, so once the half-resolution target leaves
# r′ only a few px wide, A follows the pixel size rather than the upsampler. HBAO marches
# N = min(N_s, r′) whole-pixel steps: at 320×180 its half-resolution target is 160×90, r′ there
# is 2–5 px, and the fewer, coarser steps raise A by up to 0.062 (JapaneseTemple 0.923 vs
# 0.861), much as full-resolution HBAO at 160×90 does by itself (0.915): the half-resolution
# path reproduces the method at its own pixel size. At 640×360 the eleven repository scenes
# shift by ≤ 0.007 (HBAO) and ≤ 0.012 (VO, 0.023 at 320×180); Alchemy stays within 0.008 at
# 320×180 (0.017 with σ = r).
# Each method's size is its registry entry's half_res_size (None: SLIDE_SIZE).
HALF_RES_SIZE = {a.name: a.half_res_size or SLIDE_SIZE for a in REGISTRY.values()}


def _at_least_half_res_size(setups):
    """The same frames at no less than HALF_RES_SIZE[algo] (a half-resolution AO at 64×36
    measures the target size, not the upsampler)."""

    def build(inputs, algo):
        least = HALF_RES_SIZE.get(algo, SLIDE_SIZE)
        size = inputs.size if inputs.size[1] >= least[1] else least
        return [replace(s, size=size) for s in setups(inputs, algo)]

    return build


def _scene_pair(variant_changes: dict, label=None):
    return _pair(lambda i, a: _scene(i, label, **variant_changes), _defaults)


def _sweep(name, values):
    def setups(inputs, algo):
        return [_scene(inputs, f"{name}={v:g}", **{name: v}) for v in values]

    return setups


# The cases about one method's own parameters run on the method that owns them.
ALCH = owners("sigma", "k", "beta", "epsilon", "s", "max_bands", "r_full_px")
VO = owners("vo_lambda", "vo_pairs")
HBAO = owners("hbao_angle_bias", "hbao_contrast", "hbao_attenuation")
# Their rows' group in the report: the table's group of the method's own entries.
VO_GROUP = P.BY_NAME["vo_lambda"].group
HBAO_GROUP = P.BY_NAME["hbao_contrast"].group
# r′ clamps to r′_max only where a method has that clamp.
CLAMPED = tuple(a for a in ALGOS if REGISTRY[a].max_radius_px is not None)
UNCLAMPED = tuple(a for a in ALGOS if a not in CLAMPED)


def _tols_text(tols) -> str:
    return "; ".join(f"{REGISTRY[a].short} ≤ {t:g}" for a, t in tols.items())


def _names(algos) -> str:
    return ", ".join(REGISTRY[a].short for a in algos)


CASES: tuple[Case, ...] = (
    # --- depth precision (the talk's bias slide) --------------------------------------------
    Case(
        "plane z32f",
        "depth",
        f"flat plane A = 1 (|1 − A| ≤ {PLANE_TOL:g})",
        _one(lambda i, a: _plane(i, depth="z32f")),
        plane_within(PLANE_TOL),
    ),
    Case(
        "plane d32f",
        "depth",
        f"flat plane A = 1 (|1 − A| ≤ {PLANE_TOL:g})",
        _one(lambda i, a: _plane(i, depth="d32f")),
        plane_within(PLANE_TOL),
    ),
    Case(
        "plane d24",
        "depth",
        f"flat plane A = 1 (|1 − A| ≤ {PLANE_TOL:g})",
        _one(lambda i, a: _plane(i, depth="d24")),
        plane_within(PLANE_TOL),
    ),
    Case(
        "plane d16, β = 1e-4",
        "depth",
        f"near 0.5 m: flat plane A = 1 (|1 − A| ≤ {PLANE_TOL:g}; {_tols_text(D16_TOLS)}: no "
        "bias β), the talk's β = 1e-4 slide",
        _one(lambda i, a: _slide(i, beta=1e-4)),
        plane_within(PLANE_TOL, D16_TOLS),
        thumb_view="raw_x10",
    ),
    Case(
        "plane d16, β = 1e-3",
        "depth",
        f"near 0.5 m: flat plane A = 1 (≤ {PLANE_TOL:g})",
        _one(lambda i, a: _slide(i, beta=1e-3)),
        plane_within(PLANE_TOL),
        ALCH,
    ),
    Case(
        "plane d16, β = 0",
        "depth",
        "near 0.5 m: the plane self-shadows (the talk's β = 0 slide): measurably darker "
        "(thumbnail: raw A at 10× contrast)",
        _one(lambda i, a: _slide(i, beta=0.0)),
        plane_darkens(5e-4, 0.01),
        ALCH,
        thumb_view="raw_x10",
    ),
    Case(
        "plane d16, near 0.05 m",
        "depth",
        "β = 1e-4 cannot hide 16-bit steps with a 5 cm near plane: the table warns",
        _pair(
            lambda i, a: _slide(i, near=0.05),
            lambda i, a: replace(_slide(i, near=0.05, depth="z32f"), label="z32f"),
        ),
        noticed_or_close(1e-3),
        ALCH,
        thumb_view="raw_x10",
    ),
    Case(
        "scene d32f",
        "depth",
        "matches z32f (mean |ΔA| ≤ 0.01) or the table warns",
        _pair(lambda i, a: _scene(i, depth="d32f"), _defaults),
        noticed_or_close(0.01),
    ),
    Case(
        "scene d24",
        "depth",
        "matches z32f (mean |ΔA| ≤ 0.01) or the table warns",
        _pair(lambda i, a: _scene(i, depth="d24"), _defaults),
        noticed_or_close(0.01),
    ),
    Case(
        "scene d16",
        "depth",
        "matches z32f (mean |ΔA| ≤ 0.01) or the table warns",
        _pair(lambda i, a: _scene(i, depth="d16"), _defaults),
        noticed_or_close(0.01),
    ),
    # --- clip planes (24-bit depth, as hardware has) -----------------------------------------
    Case(
        "near 1e-4 m",
        "clip",
        "d24: matches z32f (mean |ΔA| ≤ 0.01) or the table warns",
        _clip(near=1e-4),
        noticed_or_close(0.01),
    ),
    Case(
        "near 1 m",
        "clip",
        "d24: matches z32f (mean |ΔA| ≤ 0.01) or the table warns",
        _clip(near=1.0),
        noticed_or_close(0.01),
    ),
    Case(
        "far 10 m",
        "clip",
        "d24: matches z32f (mean |ΔA| ≤ 0.01) or the table warns",
        _clip(far=10.0),
        noticed_or_close(0.01),
    ),
    Case(
        "far 1e5 m",
        "clip",
        "d24: matches z32f (mean |ΔA| ≤ 0.01) or the table warns",
        _clip(far=1e5),
        noticed_or_close(0.01),
    ),
    Case(
        "far ∞",
        "clip",
        "d24: matches z32f (mean |ΔA| ≤ 0.01) or the table warns",
        _clip(far=math.inf),
        noticed_or_close(0.01),
    ),
    Case(
        "near 1e-4, far 1e5, d16",
        "clip",
        "finite; matches z32f or the table warns",
        _clip(near=1e-4, far=1e5, depth="d16"),
        noticed_or_close(0.01),
    ),
    Case(
        "near 1e-4, far ∞, d16",
        "clip",
        "finite; matches z32f or the table warns",
        _clip(near=1e-4, far=math.inf, depth="d16"),
        noticed_or_close(0.01),
    ),
    Case(
        "near 1e-4, far ∞, d32f",
        "clip",
        "finite; matches z32f or the table warns",
        _clip(near=1e-4, far=math.inf, depth="d32f"),
        noticed_or_close(0.01),
    ),
    Case(
        "touching the near plane",
        "clip",
        "r′ ≤ r′_max: no floor px beyond r′_max of the wall is darkened (≤ 1e-3)",
        _one(_near_clamp),
        clamp_holds(),
    ),
    # --- radius --------------------------------------------------------------------------
    Case(
        "radius 1e-4 × scene",
        "radius",
        "the radius covers < 1 px: raw A ≥ 0.999 on ≥ 99 % of px",
        _one(_radius_scale(1e-4)),
        mean_at_least(0.999, frac=0.99),
    ),
    Case(
        "radius 1e3 × scene",
        "radius",
        "r′ clamps to r′_max everywhere: every geometry px takes all samples",
        _one(_radius_scale(1e3)),
        full_samples(),
        CLAMPED,
    ),
    Case(
        "radius 1e3 × scene (no r′ clamp)",
        "radius",
        "finite and in [0, 1]",
        _one(_radius_scale(1e3)),
        None,
        UNCLAMPED,
    ),
    # --- the estimator's engine and artist parameters (Alchemy) ------------------------------
    Case(
        "ε = 0",
        "estimator",
        "mean |ΔA| ≤ 0.005 vs the scene's ε",
        _scene_pair({"epsilon": 0.0}),
        close_to_reference(0.005),
        ALCH,
    ),
    Case(
        "ε = 1e-12",
        "estimator",
        "mean |ΔA| ≤ 0.005 vs the scene's ε",
        _scene_pair({"epsilon": 1e-12}),
        close_to_reference(0.005),
        ALCH,
    ),
    Case(
        "β = 0",
        "estimator",
        "finite; self-shadowing allowed (mean |ΔA| ≤ 0.05)",
        _scene_pair({"beta": 0.0}),
        close_to_reference(0.05),
        ALCH,
    ),
    Case(
        "β = 1",
        "estimator",
        "offset obscurance: v·n̂ must exceed d, so A ≥ 0.999 on average",
        _one(lambda i, a: _scene(i, beta=1.0)),
        mean_at_least(0.999),
        ALCH,
    ),
    Case(
        "σ = 0",
        "estimator",
        "A = 1 exactly, raw and filtered",
        _one(lambda i, a: _scene(i, sigma=0.0)),
        all_equal(1.0),
        ALCH,
    ),
    Case(
        "σ = 0, ε = 0, β = 0",
        "estimator",
        "A = 1 exactly, even with 0/0 terms",
        _one(lambda i, a: _scene(i, sigma=0.0, epsilon=0.0, beta=0.0, lod=False)),
        all_equal(1.0),
        ALCH,
    ),
    Case(
        "σ = 1, 10, 100",
        "estimator",
        "A never rises as σ grows (pixelwise, raw)",
        _sweep("sigma", (1.0, 10.0, 100.0)),
        ordered(-1),
        ALCH,
    ),
    Case(
        "k = 0.01, 1, 100",
        "estimator",
        "A never rises as k grows (pixelwise, raw)",
        _sweep("k", (0.01, 1.0, 100.0)),
        ordered(-1),
        ALCH,
    ),
    Case("s = 1", "samples", "finite and in [0, 1]", _one(_min_samples), None),
    Case(
        "s = max",
        "samples",
        "the estimate converges: mean |ΔA| ≤ 0.02 vs half the maximum samples",
        _pair(_max_samples, _half_samples),
        close_to_reference(0.02),
    ),
    Case(
        "lod off, 8 bands",
        "samples",
        "every geometry px takes all s = 96 samples",
        _one(lambda i, a: _scene(i, s=96, max_bands=8, lod=False)),
        full_samples(),
        ALCH,
    ),
    Case(
        "r′_min = 1024 px",
        "samples",
        "no px reaches r′_min: A = 1 exactly",
        _one(lambda i, a: _scene(i, r_min_px=1024.0)),
        all_equal(1.0),
        ALCH,
    ),
    Case(
        "r′_full = 1 px, r′_max = 1 px",
        "samples",
        "finite and in [0, 1]",
        _one(lambda i, a: _scene(i, r_full_px=1.0, r_max_px=1.0, r_min_px=0.0)),
        None,
        ALCH,
    ),
    # --- VO and HBAO parameters -------------------------------------------------------------
    Case(
        "VO λ = 0.5, no pairs",
        VO_GROUP,
        "finite and in [0, 1]",
        _one(lambda i, a: _scene(i, vo_lambda=0.5, vo_pairs=False)),
        None,
        VO,
    ),
    Case(
        "HBAO θ_b = 0°, 80°",
        HBAO_GROUP,
        "finite and in [0, 1]",
        _sweep("hbao_angle_bias", (0.0, 80.0)),
        None,
        HBAO,
    ),
    Case(
        "HBAO c = 0",
        HBAO_GROUP,
        "A = 1 exactly",
        _one(lambda i, a: _scene(i, hbao_contrast=0.0)),
        all_equal(1.0),
        HBAO,
    ),
    Case(
        "HBAO c = 1, 10",
        HBAO_GROUP,
        "A never rises as c grows (pixelwise, raw)",
        _sweep("hbao_contrast", (1.0, 10.0)),
        ordered(-1),
        HBAO,
    ),
    Case(
        "HBAO a = 0, r′_max = 1 px",
        HBAO_GROUP,
        "finite and in [0, 1]",
        _one(lambda i, a: _scene(i, hbao_attenuation=0.0, hbao_max_radius_px=1.0)),
        None,
        HBAO,
    ),
    # --- every method's own parameters (from the registry and the table) ------------------------
    Case(
        "own parameters at their ends",
        "parameters",
        "finite and in [0, 1] with each of the method's own table entries at its lo and at its hi",
        _own_extremes,
        None,
    ),
    Case(
        "gain = 0",
        "parameters",
        "the method's gain (σ, or its contrast c) at 0: A = 1 exactly",
        _one(_gain_zero),
        all_equal(1.0),
    ),
    # --- filter and guard band ----------------------------------------------------------------
    Case(
        "filter R = 0",
        "filter",
        "the filter is off: filtered = raw exactly",
        _one(lambda i, a: _scene(i, filter_radius=0)),
        filtered_equals_raw(),
    ),
    Case(
        "filter R = 8, h = 4, E = 0",
        "filter",
        "finite and in [0, 1]",
        _one(lambda i, a: _scene(i, filter_radius=8, filter_step=4, edge_sharpness=0.0)),
        None,
    ),
    Case(
        "filter E = 100, normals",
        "filter",
        "finite and in [0, 1]",
        _one(lambda i, a: _scene(i, edge_sharpness=100.0, filter_normals=True)),
        None,
    ),
    Case(
        "screen edge, guard band",
        "filter",
        f"edge strip brighter than with a {EDGE_REF_GUARD} px guard by ≤ {EDGE_BOUND:g}; "
        "less than with no guard band ("
        + _names(a for a in ALGOS if REGISTRY[a].guard_lowers_edge_bias)
        + ")",
        _edge_frames,
        edge_bias(),
    ),
    Case(
        "interpolated normals",
        "filter",
        "finite and in [0, 1]",
        _one(lambda i, a: _scene(i, normals="interpolated")),
        None,
    ),
    # --- geometry and views ------------------------------------------------------------------
    Case(
        "grazing plane 89.9°",
        "view",
        f"flat plane A = 1 (|1 − A| ≤ {PLANE_TOL:g})",
        _one(_grazing_plane),
        plane_within(PLANE_TOL),
    ),
    Case("grazing wall 89.9°", "view", "finite and in [0, 1]", _one(_grazing_wall), None),
    Case(
        "crease, camera tilting 10°..70°",
        "view",
        "more consistent intensity with angle: crease mean A spread ≤ the stated bound",
        _tilts,
        tilt_consistent(),
        strip=True,
    ),
    Case("camera inside geometry", "geometry", "finite and in [0, 1]", _one(_room), None),
    Case(
        "degenerate / NaN / Inf vertices",
        "geometry",
        "bad triangles drop out: same A as the clean scene (max |ΔA| ≤ 1e-6)",
        _bad_vertices,
        close_to_reference(1e-6, 1e-6),
    ),
    Case("vertices at 1e6 and 1e30 m", "geometry", "finite and in [0, 1]", _one(_huge), None),
    Case(
        "NaN/Inf fed into the G-buffer",
        "geometry",
        "AO and filter output finite in [0, 1]",
        _one(_poisoned),
        None,
        poisoned=True,
    ),
    Case(
        "empty scene", "geometry", "nothing occludes: A = 1 exactly", _one(_empty), all_equal(1.0)
    ),
    # --- targets -----------------------------------------------------------------------------
    Case(
        "1×1 target",
        "target",
        "every tap leaves the 1-px frame: A = 1 exactly",
        _one(_tiny_target),
        all_equal(1.0),
    ),
    Case(
        "large target",
        "target",
        "finite; mean A within 0.03 of the same view at the small size",
        _pair(_large_target, _large_reference),
        _large_check(0.03),
        large=True,
    ),
)

if "ao_scale" in P.BY_NAME:  # AO at half resolution, upsampled (where the pipeline has it)
    CASES += (
        Case(
            "plane, AO at half resolution",
            "target",
            f"flat plane A = 1 (|1 − A| ≤ {PLANE_TOL:g}; {_tols_text(HALF_TOLS)}, its "
            "calibration reads the 16-bit normal) through downsample and upsample",
            _one(lambda i, a: _plane(i, ao_scale=0.5)),
            plane_within(PLANE_TOL, HALF_TOLS),
        ),
        Case(
            "scene, AO at half resolution",
            "target",
            "at ≥ "
            + ", ".join(f"{w}×{h} ({REGISTRY[a].short})" for a, (w, h) in HALF_RES_SIZE.items())
            + " (r′ must span enough pixels), keeps the full-resolution level: "
            "|Δ mean A| ≤ 0.02",
            _at_least_half_res_size(_scene_pair({"ao_scale": 0.5})),
            _large_check(0.02),
        ),
        Case(
            "1×1 target, AO at half resolution",
            "target",
            "A = 1 exactly",
            _one(lambda i, a: replace(_tiny_target(i, a), params=i.params.replace(ao_scale=0.5))),
            all_equal(1.0),
        ),
    )

BY_NAME = {c.name: c for c in CASES}
