"""The screen-space AO methods, one registry entry each: everything that differs between them.

Anything that branches on a method's name reads its :class:`Algorithm` here instead: the
pipeline (which pass to run), the comparison, sweep and tuner (which truth to score against,
which parameter is the method's gain, what the tuner may vary), the stability matrix (which
parameters are its radius and sample counts), the GUI and the plots (title, colour). Adding a
fourth method is one entry here plus its pass and shader (docs/architecture.md walks through
it).

Sits between the passes and the pipeline: it names each method's pass class, and imports
nothing above :mod:`app.passes`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from app.params import TABLE, Param
from app.passes.alchemy import AlchemyPass
from app.passes.hbao import HBAOPass
from app.passes.targets import AOPass
from app.passes.vo import VOPass

# The filter and the AO resolution apply to every method; the tuner varies them for each.
SHARED_LATTICE: Mapping[str, tuple] = MappingProxyType(
    {"filter_radius": (0, 2, 3, 4, 5, 6), "ao_scale": (0.5, 1.0)}
)


@dataclass(frozen=True)
class Algorithm:
    name: str  # the key in --algo, JSON and the pipeline's pass names ("<name>.ao")
    title: str  # for sheets, plots and reports
    short: str  # for the GUI's compact labels
    colour: tuple[int, int, int]  # sRGB, for plots
    pass_class: type[AOPass]  # its AO pass (app/passes/); the bilateral filter is shared
    stage: str  # the parameter table's ``stage`` of the method's own entries
    truth: str  # the reference falloff (app.analysis.reference.FALLOFFS) it is scored against
    gain: str  # the tone parameter a calibration gain γ scales (1 − A ∝ it before clamping)
    radius: str  # its world-space radius (m)
    samples: tuple[str, ...]  # its sample-count entries (pushed to their maximum together)
    max_radius_px: str | None  # its projected-radius clamp ("px at 720p"), None if none
    lattice: Mapping[str, tuple] = field(default_factory=dict)  # what the tuner may vary

    @property
    def params(self) -> tuple[Param, ...]:
        """The table entries that belong to this method alone."""
        return tuple(p for p in TABLE if p.stage == self.stage)

    @property
    def tune_space(self) -> dict[str, tuple]:
        """Every cost parameter the tuner may vary, with its lattice."""
        return {**self.lattice, **SHARED_LATTICE}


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
                gain="sigma",
                radius="r",
                samples=("s",),
                max_radius_px="r_max_px",
                lattice={"s": (3, 4, 6, 8, 9, 12, 16, 20, 24, 32), "max_bands": (1, 2, 3, 4)},
            ),
            Algorithm(
                name="vo",
                title="Volumetric Obscurance",
                short="VO",
                colour=(230, 120, 20),
                pass_class=VOPass,
                stage="vo",
                truth="vo",
                gain="vo_contrast",
                radius="vo_R",
                samples=("vo_samples",),
                max_radius_px=None,
                lattice={"vo_samples": (4, 6, 8, 12, 16, 24, 32)},
            ),
            Algorithm(
                name="hbao",
                title="HBAO",
                short="HBAO",
                colour=(44, 160, 44),
                pass_class=HBAOPass,
                stage="hbao",
                truth="hbao",
                gain="hbao_contrast",
                radius="hbao_R",
                samples=("hbao_directions", "hbao_steps"),
                max_radius_px="hbao_max_radius_px",
                lattice={"hbao_directions": (4, 6, 8, 12, 16), "hbao_steps": (2, 3, 4, 6, 8)},
            ),
        )
    }
)
# The screen-space AO methods a frame can run, in the order sheets and reports show them.
ALGOS: tuple[str, ...] = tuple(REGISTRY)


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
