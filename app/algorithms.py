"""The screen-space AO methods, one registry entry each: everything that differs between them.

Anything that branches on a method's name reads its :class:`Algorithm` here instead: the
pipeline (which pass to run), the comparison, sweep and tuner (which truth to score against,
which parameter is the method's gain, what the tuner may vary), the stability matrix (which
parameters are its radius and sample counts, its bounds), the GUI and the plots (title,
colour, which views it has), the benchmarks (its settings at a sample budget). No other module
names a method: tests/test_registry.py fails on a method's name as a string literal outside
this file, the method's pass, its shader and the tests. Adding a method is one entry here plus
its pass, shader and parameters (docs/architecture.md walks through it).

Sits between the passes and the pipeline: it names each method's pass class, and imports
nothing above :mod:`app.passes`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from app.params import TABLE, Param
from app.passes.alchemy import AlchemyPass
from app.passes.gtao import GTAOPass
from app.passes.hbao import HBAOPass
from app.passes.targets import AOPass
from app.passes.vo import VOPass

# The filter and the AO resolution apply to every method; the tuner varies them for each.
SHARED_LATTICE: Mapping[str, tuple] = MappingProxyType(
    {"filter_radius": (0, 2, 3, 4, 5, 6), "ao_scale": (0.5, 1.0)}
)


@dataclass(frozen=True, kw_only=True)
class Algorithm:
    name: str  # the key in --algo, JSON and the pipeline's pass names ("<name>.ao")
    title: str  # for sheets, plots and reports
    short: str  # for the GUI's compact labels
    colour: tuple[int, int, int]  # sRGB, for plots
    pass_class: type[AOPass]  # its AO pass (app/passes/); the bilateral filter is shared
    stage: str  # the parameter table's ``stage`` of the method's own entries
    truth: str  # the reference falloff (app.analysis.reference.FALLOFFS) it is scored against
    # The tone parameters the tuner fits: the first is the gain a calibration γ scales
    # (1 − A ∝ it before clamping); any after it are refined by factors once the gain is fitted
    # (Alchemy's contrast k).
    tone: tuple[str, ...]
    radius: str  # its world-space radius (m)
    samples: tuple[str, ...]  # its sample-count entries (pushed to their maximum together)
    # Samples per pixel where every sample is taken (the radius saturated, the LOD at its top):
    # what its ``spp`` output reads there.
    sample_count: Callable[[Mapping], int]
    # The settings that spend n samples per pixel (benchmarks/run.py's matched budgets, n in
    # 4, 8, 16, 24).
    at_budget: Callable[[int], dict]
    max_radius_px: str | None  # its projected-radius clamp ("px at 720p"), None if none
    lattice: Mapping[str, tuple] = field(default_factory=dict)  # what the tuner may vary
    # The studio's own method (exactly one: Alchemy): the default of every --algo, the GUI's
    # unprefixed views, the method a sheet's reference column and the GUI's error view show.
    primary: bool = False
    # Its ``spp`` output is the shader LOD's band map (the "lod" view and --view lod): Alchemy's
    # bands. The others' spp counts samples but has no legend of bands to show.
    lod_view: bool = False
    # An engine preset (app/presets.py) holds its settings: tune writes one for it.
    preset: bool = False
    # The stability matrix's per-method bounds (app/analysis/stability/): the tilt check's
    # spread of crease mean A over 10°..70°, the least render size of the half-resolution
    # scene check (None: the slide size), the flat plane's |1 − A| at d16 with β = 1e-4 and
    # through the half-resolution path (None: the shared PLANE_TOL), and the near-plane case's
    # world radius (m).
    tilt_bound: float = 0.1
    half_res_size: tuple[int, int] | None = None
    plane_tol_d16: float | None = None
    plane_tol_half: float | None = None
    near_plane_r: float = 1.0
    # Whether a guard band must lower its edge bias below the no-guard frame's (False where
    # off-frame samples are already handled by the estimator itself: VO's pair rejection).
    guard_lowers_edge_bias: bool = True
    # The talk's consistency claim compares Alchemy with it (VO, "Alchemy beats VO").
    talk_rival: bool = False

    @property
    def gain(self) -> str:
        """The tone parameter a calibration gain γ scales."""
        return self.tone[0]

    @property
    def params(self) -> tuple[Param, ...]:
        """The table entries that belong to this method alone."""
        return tuple(p for p in TABLE if p.stage == self.stage)

    @property
    def tune_space(self) -> dict[str, tuple]:
        """Every cost parameter the tuner may vary, with its lattice."""
        return {**self.lattice, **SHARED_LATTICE}


def _hbao_budget(n: int) -> dict:
    """N_d·N_s = n: 4 directions of n/4 steps, and 8 × 3 for 24 (NVIDIA's sample's shape)."""
    if n == 24:
        return {"hbao_directions": 8, "hbao_steps": 3}
    return {"hbao_directions": 4, "hbao_steps": max(1, n // 4)}


def _gtao_budget(n: int) -> dict:
    """N_φ·2·N_s = n: XeGTAO's 3 steps per side where n allows, else 2 (then 4, 1)."""
    for steps in (3, 2, 4, 1):
        if n % (2 * steps) == 0:
            return {"gtao_slices": n // (2 * steps), "gtao_steps": steps}
    return {"gtao_slices": max(1, n // 6), "gtao_steps": 3}


REGISTRY: Mapping[str, Algorithm] = MappingProxyType(
    {
        a.name: a
        for a in (
            Algorithm(
                name="alchemy",
                title="Alchemy AO",
                short="Alchemy",
                colour=(31, 119, 180),
                pass_class=AlchemyPass,
                stage="alchemy",
                truth="alchemy",
                tone=("sigma", "k"),
                radius="r",
                samples=("s",),
                sample_count=lambda p: p["s"],
                at_budget=lambda n: {"s": n},
                max_radius_px="r_max_px",
                lattice={"s": (3, 4, 6, 8, 9, 12, 16, 20, 24, 32), "max_bands": (1, 2, 3, 4)},
                primary=True,
                lod_view=True,
                preset=True,
                # Measured over 10°..70° at 128×72, 160×90 and 320×180 (llvmpipe): 0.06–0.14.
                tilt_bound=0.15,
                # Within 0.008 of full resolution at 320×180 (0.017 with σ = r).
                half_res_size=(320, 180),
                # A 5 cm radius, whose unclamped r′ spans the frame near the camera.
                near_plane_r=0.05,
            ),
            Algorithm(
                name="vo",
                title="Volumetric Obscurance",
                short="VO",
                colour=(230, 120, 20),
                pass_class=VOPass,
                stage="vo",
                truth="vo",
                tone=("vo_contrast",),
                radius="vo_R",
                samples=("vo_samples",),
                sample_count=lambda p: p["vo_samples"],
                at_budget=lambda n: {"vo_samples": n},
                max_radius_px=None,
                lattice={"vo_samples": (4, 6, 8, 12, 16, 24, 32)},
                # Measured over 10°..70° at 128×72, 160×90 and 320×180 (llvmpipe): 0.16–0.27.
                tilt_bound=0.30,
                # ≤ 0.012 at 640×360 on the eleven repository scenes, 0.023 at 320×180.
                half_res_size=(640, 360),
                # VO has no bias β: its 16-bit flat plane (near 0.5 m) measured 2.6e-3..3.6e-3.
                plane_tol_d16=1e-2,
                # Its calibration reads the 16-bit normal, which the half-size copy keeps.
                plane_tol_half=3e-3,
                guard_lowers_edge_bias=False,
                talk_rival=True,
            ),
            Algorithm(
                name="hbao",
                title="HBAO",
                short="HBAO",
                colour=(44, 160, 44),
                pass_class=HBAOPass,
                stage="hbao",
                truth="hbao",
                tone=("hbao_contrast",),
                radius="hbao_R",
                samples=("hbao_directions", "hbao_steps"),
                sample_count=lambda p: p["hbao_directions"] * p["hbao_steps"],
                at_budget=_hbao_budget,
                max_radius_px="hbao_max_radius_px",
                lattice={"hbao_directions": (4, 6, 8, 12, 16), "hbao_steps": (2, 3, 4, 6, 8)},
                # Measured over 10°..70° at 128×72, 160×90 and 320×180 (llvmpipe): 0.04–0.09.
                tilt_bound=0.10,
                # ≤ 0.007 at 640×360; at 320×180 its 2–5 px half-resolution r′ takes fewer,
                # coarser steps (+0.062 on JapaneseTemple), as full-resolution 160×90 does.
                half_res_size=(640, 360),
            ),
            Algorithm(
                name="gtao",
                title="GTAO",
                short="GTAO",
                colour=(214, 39, 40),
                pass_class=GTAOPass,
                stage="gtao",
                # Cosine-weighted binary visibility within R: the `ao` truth itself.
                truth="ao",
                tone=("gtao_contrast",),
                radius="gtao_R",
                samples=("gtao_slices", "gtao_steps"),
                sample_count=lambda p: p["gtao_slices"] * 2 * p["gtao_steps"],
                at_budget=_gtao_budget,
                max_radius_px="gtao_max_radius_px",
                lattice={"gtao_slices": (1, 2, 3, 4, 6, 9), "gtao_steps": (1, 2, 3, 4, 6)},
                # Crease spread over 10°..70°: 0.026 (160×90, gear stage and JapaneseTemple):
                # the generic tilt bound 0.1 holds. Half resolution at 640×360 shifts mean A
                # by 0.003 (gear stage), 0.001 (JapaneseTemple), 0.005 (SciFiHelmet); at
                # 320×180 JapaneseTemple moves past 0.02, as HBAO does: its steps are whole
                # pixels of the half-size target.
                half_res_size=(640, 360),
            ),
        )
    }
)
# The screen-space AO methods a frame can run, in the order sheets and reports show them.
ALGOS: tuple[str, ...] = tuple(REGISTRY)
# The studio's own method: the default wherever a method is chosen.
PRIMARY: Algorithm = next(a for a in REGISTRY.values() if a.primary)
assert sum(a.primary for a in REGISTRY.values()) == 1, "exactly one primary method"


def get(name: str) -> Algorithm:
    """The registry entry for ``name``; a ValueError lists the valid names."""
    try:
        return REGISTRY[name]
    except KeyError:
        raise ValueError(f"algorithm {name!r}: must be one of {', '.join(ALGOS)}") from None


def owner_of(param_name: str) -> str | None:
    """The method a table entry belongs to, or None when it applies to every method."""
    stage = next((p.stage for p in TABLE if p.name == param_name), None)
    return next((a.name for a in REGISTRY.values() if a.stage == stage), None)


def lod_views() -> tuple[str, ...]:
    """The methods whose spp is the shader LOD's band map (the "lod" view)."""
    return tuple(a.name for a in REGISTRY.values() if a.lod_view)


def owners(*param_names: str) -> tuple[str, ...]:
    """The methods that own any of these table entries (a stability case about a method's own
    parameter runs on that method)."""
    mine = {owner_of(n) for n in param_names}
    return tuple(a for a in ALGOS if a in mine)
