"""The one parameter table: symbol, label, unit, range, default, uniform or define.

Everything that takes a parameter reads this table: uniform upload, shader defines, `--set`
validation, presets and the GUI sliders. Names are the paper's symbols (`sigma`, `k`, `beta`,
`epsilon`, `r`, `s`); English lives in ``label`` and ``doc``.

Scale. The estimator (docs/algorithms.md §1) is not scale-free: σ stands for π·u, a length, and ε is
added to v·v, an area. The talk's σ = 1, ε = 10⁻⁵ suit a metre-scale scene with r ≈ 1 m. Our
scenes span 7 cm to 37 m, so when neither a preset nor ``--set`` gives them, r, σ and ε come
from the scene (:func:`scene_defaults`): r = R_FRACTION × bounding-box diagonal, σ = 0.25·L
(SIGMA_PER_R, fitted to the ray-traced truth), ε = 10⁻⁵·(L/1 m)² with L that r. Scaling a
scene by λ then leaves its AO unchanged.
β multiplies the depth d (the term is v·n̂ − β·d), so it is already scale-free.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from app import derived

# The default obscurance radius as a fraction of the scene's bounding-box diagonal.
R_FRACTION = 0.03
# The lengths r, vo_R and hbao_R may take (m): scenes from a micrometre (r ≈ 5e-8 m) to beyond
# 1e8 m across (r ≈ 5e6 m) keep their 3 % default. The bounds keep float32 finite in the
# shaders: at R_MAX, v·v ≈ 1e18 and ε = 1e-5·r² ≈ 1e13; at R_MIN, 1/R² = 1e24 and ε = 1e-29,
# both far inside float32's 1.2e-38 .. 3.4e38.
R_MIN = 1e-12
R_MAX = 1e9
# Largest s the shaders support (the spiral-turn table in passes/alchemy.py covers 1..96).
MAX_SAMPLES = 96
MAX_BANDS = 8
# Largest sample counts the VO and HBAO shaders are offered (their loops unroll by define).
MAX_VO_SAMPLES = 64
MAX_HBAO_DIRECTIONS = 32
MAX_HBAO_STEPS = 32
MAX_GTAO_SLICES = 16
MAX_GTAO_STEPS = 16
# The noise patterns over time (the ``noise`` entry) and the default turn per frame: the golden
# angle 360°·(2 − φ), which keeps any run of consecutive frames' turns evenly spread.
NOISE_PATTERNS = ("fixed", "rotated")
GOLDEN_ANGLE_DEG = 360.0 * (2.0 - (1.0 + math.sqrt(5.0)) / 2.0)
# AO resolution scales the pipeline offers (app/passes/upsample.py).
AO_SCALES = (1.0, 0.5)


# The shipped strength and guard as multiples of r: σ stands for π·u, a length, and ε is added to
# v·v, an area, so both scale with r (module doc). The ratios come from the fit in
# docs/speed-accuracy.md ("The shipped default").
# σ/r = 0.25: the least-squares fit of Alchemy (k = 1) to its own falloff g (u = r/π, as compare
# and sweep score it) over the eleven repository scenes, benchmarks/fit_default.py; the talk's
# σ = r was about four times too strong for that normalised integral.
SIGMA_PER_R = 0.25
EPSILON_PER_R2 = 1e-5


class ParamError(ValueError):
    """A parameter name or value that the table refuses; the message says why and what fits."""


# How a number is spelled in --set and the GUI's fields: ASCII digits, an optional sign,
# point and exponent. float() alone also takes '１２' (full-width), ' 12 ' and '1_2'.
_NUMBER = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?", re.ASCII)


def _as_given(value: Any) -> str:
    """A value as the user gave it, for a message: never rounded into the range it breaks."""
    if isinstance(value, str):
        return value
    if isinstance(value, float):
        short = f"{value:g}"
        return short if float(short) == value else repr(value)  # repr: exact, shortest
    return str(value)


@dataclass(frozen=True, kw_only=True)
class Param:
    name: str  # the paper's symbol in ASCII: the key in Python, JSON and GLSL (u_<name>)
    symbol: str  # as printed in the talk (Greek where it is Greek)
    label: str  # English, for the GUI and error messages
    unit: str = ""  # "" for dimensionless
    default: Any
    lo: float | None = None
    hi: float | None = None
    kind: str = "uniform"  # "uniform" | "define" (a define recompiles the shader)
    type: type = float  # float | int | bool | str (str = one of ``choices``)
    # The only values allowed: the names of a str parameter, or the few numbers a numeric one
    # takes where a range is not enough (ao_scale: 1 or 0.5).
    choices: tuple = ()
    step: int | None = None  # an int must be lo + a multiple of step (vo_samples: pairs)
    group: str = "artist"  # artist | engine | gbuffer | filter | view  (the talk's split)
    stage: str = "alchemy"  # the pass that consumes it
    log: bool = False  # slider on a log scale
    doc: str = ""
    lo_open: bool = False  # True: value must be > lo, not >=
    # The preset section the entry is written in (app/presets.py: "ao", "lod", "gbuffer",
    # "filter"); None = tool state, kept in workspaces and never in an engine's preset.
    section: str | None = None
    # Follows the obscurance radius r unless a layer gives it: value = c·r^n for
    # ``per_r = (c, n)``, clamped into [lo, hi] (σ is a length ∝ r, ε an area ∝ r², every
    # method's own radius = r). None: independent of r. R_FOLLOWERS and follow_r read it.
    per_r: tuple[float, int] | None = None

    def range_text(self) -> str:
        if self.type is bool:
            return "true or false"
        if self.type is str:
            return "one of " + ", ".join(self.choices)
        if self.choices:
            unit = f" ({self.unit})" if self.unit else ""
            return "one of " + ", ".join(f"{c:g}" for c in self.choices) + unit
        lo = "-inf" if self.lo is None else f"{self.lo:g}"
        hi = "inf" if self.hi is None else f"{self.hi:g}"
        left = "(" if self.lo_open else "["
        kind = "an integer" if self.type is int else "a number"
        if self.step == 2:
            kind = "an even integer"
        elif self.step:
            kind = f"an integer in steps of {self.step}"
        return f"{kind} in {left}{lo}, {hi}]" + (f" ({self.unit})" if self.unit else "")

    def coerce(self, value: Any, where: str = "") -> Any:
        """Check and convert one value; raise ParamError naming the parameter and the range."""
        at = f"{where}{self.name}"
        given = _as_given(value)
        if self.type is bool:
            if isinstance(value, bool):
                return value
            if isinstance(value, str) and value.lower() in ("1", "true", "yes", "on"):
                return True
            if isinstance(value, str) and value.lower() in ("0", "false", "no", "off"):
                return False
            raise ParamError(f"{at} = {value!r}: must be true or false")
        if self.type is str:
            if isinstance(value, str) and value in self.choices:
                return value
            raise ParamError(f"{at} = {value!r}: must be {self.range_text()}")
        if isinstance(value, bool):
            raise ParamError(f"{at} = {value!r}: must be {self.range_text()}")
        if isinstance(value, str):
            if not _NUMBER.fullmatch(value):
                raise ParamError(f"{at} = {value!r}: must be {self.range_text()}")
            value = float(value)
        if not isinstance(value, int | float) or not math.isfinite(value):
            raise ParamError(f"{at} = {value!r}: must be {self.range_text()}")
        if self.type is int:
            if float(value) != int(value):
                raise ParamError(f"{at} = {value!r}: must be {self.range_text()}")
            value = int(value)
        else:
            value = float(value)
        if self.choices and value not in self.choices:
            raise ParamError(f"{at} = {given}: must be {self.range_text()}")
        if self.step and (value - int(self.lo or 0)) % self.step:
            raise ParamError(f"{at} = {given}: must be {self.range_text()}")
        too_low = self.lo is not None and (value <= self.lo if self.lo_open else value < self.lo)
        too_high = self.hi is not None and value > self.hi
        if too_low or too_high:
            bound = ">" if self.lo_open else ">="
            if too_low and self.hi is None:
                must = f"must be {bound} {self.lo:g}"
            else:
                must = f"must be {self.range_text()}"
            unit = f" ({self.unit})" if self.unit and "(" not in must else ""
            raise ParamError(f"{at} = {given}: {must}{unit}")
        return value


TABLE: tuple[Param, ...] = (
    # --- Alchemy AO, artist parameters (the talk's blue) ---------------------------------
    Param(
        name="r",
        symbol="r",
        label="Obscurance radius",
        unit="m",
        default=1.0,
        lo=0.0,
        hi=R_MAX,
        lo_open=True,
        log=True,
        doc="World-space radius of the sampling disk. Larger captures more scales, costs more "
        "cache misses. Default from the scene: R_FRACTION × bounding-box diagonal.",
        section="ao",
    ),
    Param(
        name="sigma",
        symbol="σ",
        label="Strength",
        unit="m",
        default=SIGMA_PER_R * 1.0,  # for the table's r = 1 m, as every scene default is
        lo=0.0,
        hi=SIGMA_PER_R * R_MAX,
        log=False,
        doc="Strength multiplier σ (= π·u). Higher = darker shadowing, lower = lighter. σ = 0 "
        "gives A = 1. A length: scene default 0.25·L (SIGMA_PER_R), L the scene's default r.",
        section="ao",
        per_r=(SIGMA_PER_R, 1),
    ),
    Param(
        name="k",
        symbol="k",
        label="Contrast",
        unit="",
        default=1.0,
        lo=0.01,
        hi=100.0,
        log=True,
        doc="Contrast exponent k. Higher = sharper obscurance transition, lower = blurrier.",
        section="ao",
    ),
    # --- Alchemy AO, engine parameters (the talk's grey) ---------------------------------
    Param(
        name="beta",
        symbol="β",
        label="Shadow bias",
        unit="× depth",
        default=1e-4,
        lo=0.0,
        hi=1.0,
        group="engine",
        log=True,
        doc="Bias β: the term is v·n̂ − β·d (d the depth). Too high = offset obscurance, too "
        "low = self-shadowing (16-bit depth round-off).",
        section="ao",
    ),
    Param(
        name="epsilon",
        symbol="ε",
        label="Divide-by-zero guard",
        unit="m²",
        default=1e-5,
        lo=0.0,
        hi=1e14,
        group="engine",
        log=True,
        doc="Added to v·v in the denominator. Scene default 1e-5·(L/1 m)².",
        section="ao",
        per_r=(EPSILON_PER_R2, 2),
    ),
    Param(
        name="s",
        symbol="s",
        label="Samples per pixel",
        unit="",
        default=12,
        lo=1,
        hi=MAX_SAMPLES,
        kind="define",
        type=int,
        group="engine",
        doc="Samples per pixel at full LOD (s = samples per band × bands). Higher = less "
        "variance, lower = faster. Recompiles the shader.",
        section="lod",
    ),
    Param(
        name="max_bands",
        symbol="B",
        label="Maximum bands",
        unit="",
        default=3,
        lo=1,
        hi=MAX_BANDS,
        kind="define",
        type=int,
        group="engine",
        doc="Shader LOD: samples are grouped into bands; each pixel evaluates 1..B bands by "
        "its projected radius r′. Samples per band = ceil(s / B).",
        section="lod",
    ),
    Param(
        name="lod",
        symbol="LOD",
        label="Shader LOD",
        unit="",
        default=True,
        kind="define",
        type=bool,
        group="engine",
        doc="Choose the band count per pixel from r′ (off = every pixel takes all s samples, "
        "as on D3D9 which could not branch).",
        section="lod",
    ),
    Param(
        name="r_min_px",
        symbol="r′_min",
        label="LOD cut-off radius",
        unit="px at 720p",
        default=3.0,
        lo=0.0,
        hi=1024.0,
        group="engine",
        doc="Below this projected radius no samples are taken (A = 1), fading in over 1 px.",
        section="lod",
    ),
    Param(
        name="r_full_px",
        symbol="r′_full",
        label="LOD full radius",
        unit="px at 720p",
        default=64.0,
        lo=1.0,
        hi=8192.0,
        group="engine",
        doc="Projected radius at which all B bands are evaluated: bands = ceil(B·r′/r′_full).",
        section="lod",
    ),
    Param(
        name="r_max_px",
        symbol="r′_max",
        label="Near-plane radius clamp",
        unit="px at 720p",
        default=256.0,
        lo=1.0,
        hi=16384.0,
        group="engine",
        doc="r′ ← min(r′, r′_max): the talk's clamp very close to the near plane.",
        section="lod",
    ),
    Param(
        name="radius_cutoff",
        symbol="H(r−‖v‖)",
        label="Radius cut-off",
        unit="",
        default=False,
        kind="define",
        type=bool,
        group="engine",
        doc="Multiply each sample by H(r − ‖v‖), the earlier form of the estimator.",
        section="ao",
    ),
    Param(
        name="noise",
        symbol="φ(t)",
        label="Noise pattern",
        unit="",
        default="fixed",
        type=str,
        choices=NOISE_PATTERNS,
        group="engine",
        stage="noise",
        doc="The per-pixel rotation of every method's sample pattern over time: fixed = the "
        "talk's per-pixel hash, the same every frame (fixed to the screen); rotated = the hash "
        "turned by noise_step more every frame, for an engine whose temporal resolve averages "
        "frames (without one it flickers: aostudio motion).",
        section="ao",
    ),
    Param(
        name="noise_step",
        symbol="Δφ",
        label="Noise rotation per frame",
        unit="°/frame",
        default=GOLDEN_ANGLE_DEG,
        lo=0.0,
        hi=360.0,
        group="engine",
        stage="noise",
        doc="With noise = rotated: how far the pattern turns each frame (frame f adds f·Δφ to "
        "every pixel's rotation). The golden angle 137.5° visits the turns evenly over any run "
        "of frames; ignored when noise = fixed.",
        section="ao",
    ),
    Param(
        name="ao_scale",
        symbol="s_AO",
        label="AO resolution scale",
        unit="× resolution",
        default=1.0,
        lo=0.5,
        hi=1.0,
        choices=AO_SCALES,
        group="engine",
        stage="upsample",
        doc="1 = AO and filter at full resolution; 0.5 = on a half-size copy of the G-buffer "
        "(one texel per 2×2, nearest/farthest on a checkerboard), then a depth-aware upsample "
        "to full resolution: about 4× fewer AO and filter pixels. Only 1 and 0.5.",
        section="lod",
    ),
    # --- G-buffer --------------------------------------------------------------------------
    Param(
        name="normals",
        symbol="n̂",
        label="Normals",
        unit="",
        default="face",
        kind="define",
        type=str,
        choices=("face", "interpolated"),
        group="gbuffer",
        stage="gbuffer",
        doc="Face (geometric) normals avoid the banding that interpolated normals cause.",
        section="gbuffer",
    ),
    Param(
        name="depth",
        symbol="z",
        label="Depth precision",
        unit="",
        default="z32f",
        kind="define",
        type=str,
        choices=("z32f", "d32f", "d24", "d16"),
        group="gbuffer",
        stage="gbuffer",
        doc="What the AO reads its camera-space z from: z32f = linear z in float32; d32f / d24 "
        "/ d16 = z reconstructed from a 32-bit float / 24-bit / 16-bit depth buffer value.",
        section="gbuffer",
    ),
    Param(
        name="guard_band",
        symbol="g",
        label="Guard band",
        unit="px at 720p",
        default=20,
        lo=0,
        hi=256,
        type=int,
        group="gbuffer",
        stage="gbuffer",
        doc="Extra pixels rendered per side and cropped for display; scaled with height.",
        section="gbuffer",
    ),
    # --- Cross-bilateral reconstruction (§2) -----------------------------------------------
    Param(
        name="filter_radius",
        symbol="R",
        label="Filter radius",
        unit="taps",
        default=6,
        lo=0,
        hi=8,
        kind="define",
        type=int,
        group="filter",
        stage="bilateral",
        doc="Taps per side: width 2R+1 (4, 5, 6 → 9, 11, 13 px). 0 turns the filter off.",
        section="filter",
    ),
    Param(
        name="filter_step",
        symbol="h",
        label="Filter step",
        unit="px",
        default=1,
        lo=1,
        hi=4,
        type=int,
        group="filter",
        stage="bilateral",
        doc="Pixel distance between filter taps.",
        section="filter",
    ),
    Param(
        name="edge_sharpness",
        symbol="E",
        label="Edge sharpness",
        unit="",
        default=1.0,
        lo=0.0,
        hi=100.0,
        group="filter",
        stage="bilateral",
        doc="Depth weight max(0, 1 − E·100·|n̂_C·(P_t − C)|/d): at E = 1 a tap 1 % of the depth "
        "off the centre's tangent plane gets no weight.",
        section="filter",
    ),
    Param(
        name="filter_normals",
        symbol="w_n",
        label="Normal-aware filter",
        unit="",
        default=False,
        kind="define",
        type=bool,
        group="filter",
        stage="bilateral",
        doc="Also weight taps by max(0, 1 − E·(1 − n̂_t·n̂_C)). A define: llvmpipe runs both "
        "sides of a uniform branch, so a switched-off normal fetch still cost one per tap.",
        section="filter",
    ),
    # --- Composite -------------------------------------------------------------------------
    Param(
        name="albedo",
        symbol="ρ",
        label="Albedo",
        unit="",
        default=0.8,
        lo=0.0,
        hi=1.0,
        group="view",
        stage="composite",
        doc="Base albedo of every surface under the sky/ground environment light.",
    ),
    # --- Volumetric Obscurance (Loos & Sloan 2010, line samples; docs/algorithms.md §3) ---------
    Param(
        name="vo_R",
        symbol="R",
        label="VO sphere radius",
        unit="m",
        default=1.0,
        lo=0.0,
        hi=R_MAX,
        lo_open=True,
        log=True,
        group="vo",
        stage="vo",
        doc="Radius R of the sphere whose occupied volume is measured. Scene default: the "
        "same as r (R_FRACTION × bounding-box diagonal).",
        per_r=(1.0, 1),
    ),
    Param(
        name="vo_samples",
        symbol="N",
        label="VO line samples",
        unit="",
        default=12,
        lo=2,
        hi=MAX_VO_SAMPLES,
        kind="define",
        step=2,
        type=int,
        group="vo",
        stage="vo",
        doc="Line samples per pixel, in symmetric pairs (u, −u): an even number. Higher = "
        "less noise, lower = faster. Recompiles the shader.",
    ),
    Param(
        name="vo_lambda",
        symbol="λ",
        label="VO normal offset",
        unit="× R",
        default=0.25,
        lo=0.0,
        hi=0.5,
        group="vo",
        stage="vo",
        doc="The sphere's centre sits λ·R above the surface along n̂. 0 = centred on the "
        "surface; higher = less self-occlusion on curved surfaces, the contact shadow moves "
        "out from the crease.",
    ),
    Param(
        name="vo_contrast",
        symbol="c",
        label="VO contrast",
        unit="",
        default=2.5,
        lo=0.0,
        hi=10.0,
        group="vo",
        stage="vo",
        doc="Strength: A = 1 − c·(VO − VO_p)/(1 − VO_p), VO_p the tangent plane's own volume. "
        "c = 1 is the paper's mapping (A = 2·(1 − VO) on a plane facing the camera); the "
        "default 2.5 (with λ = 0.25) darkens the default scene as much as the ray-traced AO.",
    ),
    Param(
        name="vo_pairs",
        symbol="pairs",
        label="VO pair rejection",
        unit="",
        default=True,
        type=bool,
        group="vo",
        stage="vo",
        doc="When either sample of a pair (u, −u) sees a surface in front of its whole chord "
        "(an occluder outside the sphere), count the pair as the tangent plane: fewer haloes.",
    ),
    # --- HBAO (Bavoil, Sainz, Dimitrov 2008; docs/algorithms.md §4) ------------------------------
    Param(
        name="hbao_R",
        symbol="R",
        label="HBAO radius",
        unit="m",
        default=1.0,
        lo=R_MIN,
        hi=R_MAX,
        log=True,
        group="hbao",
        stage="hbao",
        doc="World-space radius of influence R: samples farther than R from P are ignored. "
        "Scene default: the same as r. At least R_MIN = 1e-12 m (scene_defaults' floor), so "
        "the shader's 1/R² stays finite in float32.",
        per_r=(1.0, 1),
    ),
    Param(
        name="hbao_directions",
        symbol="N_d",
        label="HBAO directions",
        unit="",
        default=8,
        lo=1,
        hi=MAX_HBAO_DIRECTIONS,
        kind="define",
        type=int,
        group="hbao",
        stage="hbao",
        doc="Screen directions marched per pixel (8–16 typical). Recompiles the shader.",
    ),
    Param(
        name="hbao_steps",
        symbol="N_s",
        label="HBAO steps",
        unit="",
        default=4,
        lo=1,
        hi=MAX_HBAO_STEPS,
        kind="define",
        type=int,
        group="hbao",
        stage="hbao",
        doc="Steps per direction at most (4–8 typical); fewer where the radius covers fewer "
        "pixels. Recompiles the shader.",
    ),
    Param(
        name="hbao_angle_bias",
        symbol="θ_b",
        label="HBAO angle bias",
        unit="°",
        default=30.0,
        lo=0.0,
        hi=80.0,
        group="hbao",
        stage="hbao",
        doc="Added to the tangent angle: the horizon starts θ_b above the surface. Higher = "
        "less self-occlusion on tessellated surfaces, weaker creases.",
    ),
    Param(
        name="hbao_attenuation",
        symbol="a",
        label="HBAO attenuation",
        unit="",
        default=1.0,
        lo=0.0,
        hi=1.0,
        group="hbao",
        stage="hbao",
        doc="Falloff W(r) = 1 − a·r²/R²: 1 fades samples to 0 at R, 0 = no falloff.",
    ),
    Param(
        name="hbao_contrast",
        symbol="c",
        label="HBAO contrast",
        unit="",
        default=2.0,
        lo=0.0,
        hi=10.0,
        group="hbao",
        stage="hbao",
        doc="Strength: A = 1 − c/(1 − sin θ_b) · mean horizon occlusion. NVIDIA's sample used "
        "1.25; the default 2.0 darkens the default scene as much as the ray-traced AO.",
    ),
    Param(
        name="hbao_max_radius_px",
        symbol="r′_max",
        label="HBAO max radius",
        unit="px at 720p",
        default=128.0,
        lo=1.0,
        hi=8192.0,
        group="hbao",
        stage="hbao",
        doc="The projected radius is clamped to this many pixels (near the camera); scaled "
        "with height like the guard band.",
    ),
    # --- GTAO (Jimenez, Wu, Pesce, Jarabo 2016; XeGTAO; docs/algorithms.md §4b) ---------------
    Param(
        name="gtao_R",
        symbol="R",
        label="GTAO radius",
        unit="m",
        default=1.0,
        lo=R_MIN,
        hi=R_MAX,
        log=True,
        group="gtao",
        stage="gtao",
        doc="World-space radius: the hemisphere's visibility is measured within R (the `ao` "
        "truth's radius). Scene default: the same as r. At least R_MIN = 1e-12 m.",
        per_r=(1.0, 1),
    ),
    Param(
        name="gtao_slices",
        symbol="N_φ",
        label="GTAO slices",
        unit="",
        default=3,
        lo=1,
        hi=MAX_GTAO_SLICES,
        kind="define",
        type=int,
        group="gtao",
        stage="gtao",
        doc="Slices per pixel: screen directions over half a turn, each searched on both "
        "sides (XeGTAO: 2 medium, 3 high, 9 ultra). Recompiles the shader.",
    ),
    Param(
        name="gtao_steps",
        symbol="N_s",
        label="GTAO steps per side",
        unit="",
        default=3,
        lo=1,
        hi=MAX_GTAO_STEPS,
        kind="define",
        type=int,
        group="gtao",
        stage="gtao",
        doc="Depth taps per side of each slice at most (XeGTAO: 2–3); fewer where the radius "
        "covers fewer pixels. Taps per pixel = slices × 2 × steps. Recompiles the shader.",
    ),
    Param(
        name="gtao_falloff",
        symbol="f",
        label="GTAO falloff range",
        unit="× R",
        default=0.2,
        lo=0.0,
        hi=1.0,
        group="gtao",
        stage="gtao",
        doc="A tap's weight fades from 1 at (1 − f)·R to 0 at R. 0 = a hard edge at R (the "
        "`ao` truth's); XeGTAO ships 0.615, softer and less noisy.",
    ),
    Param(
        name="gtao_thickness",
        symbol="τ",
        label="GTAO thickness heuristic",
        unit="",
        default=0.0,
        lo=0.0,
        hi=1.0,
        group="gtao",
        stage="gtao",
        doc="A tap below the current horizon pulls it down by τ of the way: 0 = every "
        "occluder is infinitely thick (the plain maximum); higher = thin objects shadow less "
        "of what lies behind them.",
    ),
    Param(
        name="gtao_contrast",
        symbol="c",
        label="GTAO contrast",
        unit="",
        default=1.0,
        lo=0.0,
        hi=10.0,
        group="gtao",
        stage="gtao",
        doc="Strength: A = 1 − c·(1 − V), V the estimated cosine-weighted visibility. c = 1 "
        "is V itself, the estimate of the ray-traced `ao` truth.",
    ),
    Param(
        name="gtao_max_radius_px",
        symbol="r′_max",
        label="GTAO max radius",
        unit="px at 720p",
        default=128.0,
        lo=1.0,
        hi=8192.0,
        group="gtao",
        stage="gtao",
        doc="The projected radius is clamped to this many pixels (near the camera); scaled "
        "with height like the guard band.",
    ),
)

BY_NAME: Mapping[str, Param] = MappingProxyType({p.name: p for p in TABLE})
# Convenience names accepted by --set and presets, resolved into table entries: the talk's
# "samples/band" sets s = samples_per_band × max_bands.
SAMPLES_PER_BAND = Param(
    name="samples_per_band",
    symbol="s/B",
    label="Samples per band",
    default=4,
    lo=1,
    hi=MAX_SAMPLES,
    type=int,
    group="engine",
    doc="The talk's samples/band: sets s = samples_per_band × max_bands.",
)
ALIASES = {"samples_per_band": "s"}


def names() -> list[str]:
    return [p.name for p in TABLE]


def lookup(name: str) -> Param:
    try:
        return BY_NAME[name]
    except KeyError:
        valid = ", ".join(names() + list(ALIASES))
        raise ParamError(f"unknown parameter {name!r}; valid names: {valid}") from None


class Params(Mapping):
    """An immutable, validated set of values for every parameter in the table.

    ``Params({"sigma": 2})`` fills the rest from the table's defaults and checks every value.
    """

    __slots__ = ("_values",)

    def __init__(self, values: Mapping[str, Any] | None = None):
        full = {p.name: p.default for p in TABLE}
        for key, value in resolve_aliases(values or {}, full).items():
            full[key] = lookup(key).coerce(value)
        if full["max_bands"] > full["s"]:
            raise ParamError(
                f"max_bands = {full['max_bands']} > s = {full['s']}: every band needs at least "
                "one sample; lower max_bands or raise s"
            )
        object.__setattr__(self, "_values", MappingProxyType(full))

    def __setattr__(self, key, value):
        raise AttributeError("Params is immutable; use replace()")

    def __reduce__(self):
        # Pickled as its values (batch tasks carry parameters to Dask workers and back).
        return (Params, (dict(self._values),))

    def __getitem__(self, key):
        return self._values[key]

    def __iter__(self):
        return iter(self._values)

    def __len__(self):
        return len(self._values)

    def __getattr__(self, key):
        if key.startswith("_"):  # _values itself, before __init__ has set it
            raise AttributeError(key)
        try:
            return self._values[key]
        except KeyError:
            raise AttributeError(key) from None

    def __eq__(self, other):
        return isinstance(other, Params) and dict(self._values) == dict(other._values)

    def __hash__(self):
        # Immutable, so hashable: a parameter set keys caches (timings, compiled programs).
        return hash(tuple(self._values.values()))

    def __repr__(self):
        return f"Params({dict(self._values)!r})"

    def replace(self, **changes) -> Params:
        return Params({**self._values, **resolve_aliases(changes, self)})

    def defines(self, stage: str) -> dict[str, Any]:
        return {p.name: self[p.name] for p in TABLE if p.kind == "define" and p.stage == stage}

    @property
    def samples_per_band(self) -> int:
        return derived.samples_per_band(self.s, self.max_bands)

    def diff(self, other: Params) -> dict[str, tuple[Any, Any]]:
        return {n: (self[n], other[n]) for n in self if self[n] != other[n]}


def resolve_aliases(changes: Mapping[str, Any], base: Mapping[str, Any]) -> dict[str, Any]:
    """Turn convenience names into table entries: samples_per_band = s / max_bands."""
    out = dict(changes)
    if "samples_per_band" in out:
        spb = SAMPLES_PER_BAND.coerce(out.pop("samples_per_band"))
        bands = lookup("max_bands").coerce(out.get("max_bands", base.get("max_bands", 1)))
        out["s"] = spb * bands
    for key in out:
        lookup(key)
    return out


def parse_assignments(items: Iterable[str]) -> dict[str, Any]:
    """Parse ``NAME=VALUE`` strings (the CLI's --set); values are checked by the table."""
    out: dict[str, Any] = {}
    for item in items:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ParamError(f"--set {item!r}: expected NAME=VALUE, e.g. --set sigma=1.5")
        if name not in ALIASES:  # the value as typed: 'face ' is not the table's 'face'
            value = lookup(name).coerce(value)
        out[name] = value
    return out


# What follows r unless given: every entry with ``per_r`` (σ, ε and each method's own radius:
# every method measures the same neighbourhood as Alchemy's r unless told otherwise). A new
# method's radius joins by ``per_r=(1.0, 1)`` in its entry; nothing here names it.
R_FOLLOWERS = tuple(p.name for p in TABLE if p.per_r is not None)


def follow_r(r: float) -> dict[str, float]:
    """Every :data:`R_FOLLOWERS` entry for an obscurance radius r (m), c·r^n clamped into its
    range: the values that keep A unchanged when a scene and its r are scaled together."""
    out = {}
    for p in TABLE:
        if p.per_r is not None:
            c, n = p.per_r
            lo = -math.inf if p.lo is None else p.lo
            hi = math.inf if p.hi is None else p.hi
            out[p.name] = min(max(c * r**n, lo), hi)
    return out


def scene_defaults(diagonal: float) -> dict[str, float]:
    """r and what follows it for a scene whose bounding box has this diagonal (metres):
    r = R_FRACTION × diagonal (at least R_MIN), then :func:`follow_r`."""
    r = max(R_FRACTION * diagonal, R_MIN)
    return {"r": r, **follow_r(r)}


def over(base: Mapping[str, Any], changes: Mapping[str, Any]) -> Params:
    """``changes`` over ``base``. When the changes move r, each of :data:`R_FOLLOWERS` that
    they do not give and that still has the value following ``base``'s r follows the new r;
    one that was edited stays. The one rule behind every layering of defaults."""
    base = base if isinstance(base, Params) else Params(base)
    changes = resolve_aliases(changes, {**base, **changes})
    out = Params({**base, **changes})
    if "r" not in changes:
        return out
    old, new = follow_r(base.r), follow_r(out.r)
    moved = {
        k: new[k]
        for k in R_FOLLOWERS
        if k not in changes and math.isclose(base[k], old[k], rel_tol=1e-9)
    }
    return out.replace(**moved)


def layered(diagonal: float, *layers: Mapping[str, Any]) -> Params:
    """Table < scene (:func:`scene_defaults`) < each of ``layers`` in turn (a preset, then
    ``--set``): later layers win, and whatever no layer gives among :data:`R_FOLLOWERS`
    follows the final r (:func:`over`), so ``--set r=0.5`` alone keeps the look that
    r = 0.5 m has. The CLI, the GUI and the stability matrix all layer through here."""
    table = {p.name: p.default for p in TABLE}
    given: dict[str, Any] = {}
    for layer in layers:
        given.update(resolve_aliases(layer, {**table, **given}))
    return over(scene_defaults(diagonal), given)


def with_r(params: Params, r: float) -> Params:
    """``params`` with a new r and whatever still follows r following it (the r slider)."""
    return over(params, {"r": r})


def px_scale(height: int) -> float:
    """Pixel-sized parameters ("px at 720p") are scaled by height/720, so a preview at a
    reduced resolution, or a 4K frame, keeps the look of the 720p frame they were tuned on."""
    return height / 720.0


def guard_band_px(params: Mapping[str, Any], height: int) -> int:
    """g in pixels for an output ``height``: the table's value is per 720 rows."""
    return int(round(params["guard_band"] * px_scale(height)))


# --- Notices: legal combinations that the shaders cannot make stable ------------------------
# Depth bits behind each emulated depth mode: a standard (not reversed) float depth buffer
# has float32's 24-bit mantissa next to d = 1, no finer than d24. z32f stores linear z.
DEPTH_BITS = {"d16": 16, "d24": 24, "d32f": 24}
# Round-off of a depth buffer grows as d²/(near·2^bits); it beats the bias β·d beyond
# d_safe = DEPTH_SAFE_K·β·near·2^bits. K measured on a flat plane (Alchemy, 160×90 and 320×180,
# app/analysis/stability.py): 16-bit, β = 1e-4, near 0.5 m is exact out to the 129 m where the
# LOD stops sampling; near 0.2 m darkens it by up to 0.02.
DEPTH_SAFE_K = 64.0
# A plane seen at a grazing angle hides most of that round-off; surfaces with relief do not.
# There the depth step δ(d) = d²·(1/near − 1/far)/2^bits left over after the bias, δ − β·d,
# measured against the AO radius r bounds the shift of A: on the ten scenes of assets/scenes
# and the gear stage (d16/d24/d32f, near 1e-4 m to the file's, finite and infinite far, all
# three algorithms, 160×90), mean |ΔA| vs z32f stayed under 0.9·(δ − β·d)/r at the distance
# 99 % of the view's geometry lies within with σ = r (0.32 with the fitted σ default), so
# under DEPTH_STEP_TOL·r it stays under the 0.01 the stability matrix allows (every measured
# shift above 0.004 was flagged).
DEPTH_STEP_TOL = 0.01


def notices(
    params: Mapping[str, Any],
    near: float | None = None,
    far: float | None = None,
    fov_y: float | None = None,
    depth: float | None = None,
) -> list[str]:
    """Warnings, one sentence each with the fix, for combinations that stay finite but give
    wrong AO (the talk's 16-bit self-shadowing); [] when there is nothing to say.

    ``near``/``far`` (m) and ``fov_y`` (degrees) are the camera's; without ``near`` only
    camera-free checks run. The AO is sampled out to d_far = min(far, the depth where r′ falls
    under r′_min = r·720/(2·tan(fov_y/2)·r_min_px), when the LOD is on, ``depth``).

    ``depth`` (m): how far the view's geometry reaches (the stability matrix passes the
    distance 99 % of it lies within), when the caller knows it. Then surfaces with relief are
    checked as well (:data:`DEPTH_STEP_TOL`), which a small object with a tiny near plane
    needs; without it only the flat-plane rule (:data:`DEPTH_SAFE_K`) runs, so leave it None
    for a view of one lone plane."""
    out = []
    bits = DEPTH_BITS.get(params["depth"])
    beta = float(params["beta"])
    if bits == 16 and beta < 1e-4:
        out.append(
            f"depth=d16 with beta={beta:g}: below the talk's 1e-4 the 16-bit round-off "
            "shadows flat surfaces; set beta >= 1e-4"
        )
    if bits is None or near is None or not near > 0:
        return out
    d_far = math.inf if far is None else float(far)
    if fov_y is not None and params["lod"] and params["r_min_px"] > 0:
        t = math.tan(math.radians(fov_y) / 2.0)
        d_far = min(d_far, params["r"] * 720.0 / (2.0 * t * params["r_min_px"]))
    if depth is not None and depth > 0:
        d_far = min(d_far, float(depth))
    other = "depth=d24" if bits == 16 else "depth=z32f"
    # Relief first: where it fires it is the stronger statement (it needs ``depth``).
    inv_far = 0.0 if far is None or not math.isfinite(far) or far <= near else 1.0 / far
    if depth is not None and depth > 0 and math.isfinite(d_far):
        d, r = d_far, float(params["r"])
        step = d * d * (1.0 / near - inv_far) / 2.0**bits
        if step - beta * d > DEPTH_STEP_TOL * r:
            allowed = DEPTH_STEP_TOL * r + beta * d  # the step that would still be fine
            near_min = 1.0 / (allowed * 2.0**bits / (d * d) + inv_far)
            beta_min = (step - DEPTH_STEP_TOL * r) / d
            out.append(
                f"depth={params['depth']} with near = {near:g} m and beta = {beta:g}: at "
                f"{d:.3g} m, as far as the view has geometry, the depth round-off ({step:.2g} m) "
                f"exceeds the bias by {(step - beta * d) / r:.2g} r (r = {r:.3g} m; fine up to "
                f"{DEPTH_STEP_TOL:g} r), so surfaces with relief shadow themselves; set "
                f"near >= {near_min:.3g} m or beta >= {beta_min:.3g} or {other}"
            )
            return out
    d_safe = DEPTH_SAFE_K * beta * near * 2.0**bits
    if d_safe < d_far:
        scale = DEPTH_SAFE_K * 2.0**bits
        fixes = [f"near >= {d_far / (scale * beta):.3g} m" if beta > 0 else None]
        fixes += [f"beta >= {d_far / (scale * near):.3g}"]
        fixes += [other]
        reach = "all depths" if math.isinf(d_far) else f"{d_far:.3g} m"
        where = f"beyond {d_safe:.3g} m" if beta > 0 else "at every depth (beta = 0)"
        out.append(
            f"depth={params['depth']} with near = {near:g} m and beta = {beta:g}: the depth "
            f"round-off outgrows the bias {where}, short of the {reach} where AO is sampled, "
            "so surfaces shadow themselves there; set " + " or ".join(f for f in fixes if f)
        )
    return out
