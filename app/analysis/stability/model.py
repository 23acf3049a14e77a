"""The matrix's vocabulary: a case, the frames it sets up, what came back, the verdict."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from app import params as P
from app.algorithms import REGISTRY
from app.camera import Camera
from app.params import Params
from app.scene import Scene

# --- the roles a method's parameters play (its registry entry) ------------------------------


def radius_changes(algo: str, value: float) -> dict:
    return {REGISTRY[algo].radius: float(value)}


def radius_of(algo: str, params: Params) -> float:
    return float(params[REGISTRY[algo].radius])


def synthetic_params(r: float = 1.0, **changes) -> Params:
    """Parameters for the synthetic metre-scale scenes, layered like every frame's
    (app.params.over): r, and what follows it, with the talk's strength σ = 1 per metre of r,
    four times the shipped σ/r, so that any spurious shadow shows."""
    return P.over(Params(), {"r": r, "sigma": r, **changes})


# --- what a case renders and what comes back -----------------------------------------------


@dataclass
class Setup:
    """One frame of a case."""

    scene: Scene
    camera: Camera
    params: Params
    size: tuple[int, int]
    label: str = ""
    plane: bool = False  # the only geometry is one plane: A = 1 is the truth there
    # Called with the G-buffer pass right after it ran (before the AO pass): overwrite texels
    # to feed NaN/Inf straight into the AO and filter shaders.
    poison: Callable | None = None


@dataclass
class Frame:
    """What the pipeline returned for one :class:`Setup` and one algorithm."""

    setup: Setup
    raw: np.ndarray  # (h, w) float32, guard band cropped
    filtered: np.ndarray
    raw_full: np.ndarray  # (H, W) with the guard band
    filtered_full: np.ndarray
    position: np.ndarray  # (h, w, 4) camera space, w = 1 on geometry
    position_full: np.ndarray  # (H, W, 4)
    normal_full: np.ndarray
    spp: np.ndarray  # (h, w) samples taken
    view: np.ndarray  # (4, 4) world → camera
    proj_scale: float
    guard: int

    @property
    def geometry(self) -> np.ndarray:
        return self.position[..., 3] != 0

    def world(self, full: bool = False) -> np.ndarray:
        pos = self.position_full if full else self.position
        inv = np.linalg.inv(self.view)
        with np.errstate(invalid="ignore", over="ignore"):
            return pos[..., :3] @ inv[:3, :3].T + inv[:3, 3]


@dataclass
class Outcome:
    ok: bool
    measured: str
    value: float | None = None
    applies: bool = True  # False: the expectation cannot apply here (``measured`` says why)


def not_applicable(why: str) -> Outcome:
    """The case's expectation cannot apply to this scene or view; ``why`` says what is missing."""
    return Outcome(True, why, None, applies=False)


# Fewer geometry pixels than this and a mean over them says nothing (a sliver at the frame edge,
# a few px left between the clip planes).
MIN_GEOMETRY_PX = 10


@dataclass(frozen=True)
class Case:
    """A named point of the matrix. ``setups(inputs, algo)`` builds the frames; ``check``
    turns them into an :class:`Outcome` (None: finiteness and range only)."""

    name: str
    group: str
    expect: str
    setups: Callable[[Inputs, str], list[Setup]]
    check: Callable[[list[Frame], str, Inputs], Outcome] | None = None
    algos: tuple[str, ...] | None = None  # None: every algorithm
    large: bool = False  # a big target: skipped by ``run_matrix(..., large=False)``
    poisoned: bool = False  # the case writes NaN/Inf into the G-buffer itself: not counted
    strip: bool = False  # thumbnail of every frame side by side
    thumb_view: str = "filtered"  # raw / raw_x10 where the filter would hide what it shows


@dataclass
class Inputs:
    """The matrix's context: the user's scene and view, the small target size, the large
    target size."""

    scene: Scene
    camera: Camera
    params: Params  # table defaults with the scene's r, σ, ε
    size: tuple[int, int] = (160, 90)
    large_size: tuple[int, int] = (4096, 4096)
    _cache: dict = field(default_factory=dict, repr=False)

    def synthetic(self, name: str, build: Callable[[], tuple[Scene, Camera]]):
        if name not in self._cache:
            self._cache[name] = build()
        return self._cache[name]


@dataclass
class Result:
    case: str
    group: str
    algo: str
    expect: str
    verdict: str  # pass | n/a | FAIL | error
    measured: str = ""
    a_min: float = math.nan
    a_max: float = math.nan
    a_mean: float = math.nan
    nonfinite: int = 0  # NaN/Inf AO pixels (raw + filtered, guard band included)
    gbuffer_nonfinite: int = 0  # NaN/Inf values in the G-buffer the AO read
    out_of_range: int = 0  # finite AO pixels outside [0, 1]
    plane_error: float | None = None  # max |1 − A| on plane frames
    seconds: float = 0.0
    notices: list[str] = field(default_factory=list)
    error: str = ""
    value: float | None = None  # the check's headline number (e.g. a spread or an error)
    thumb: np.ndarray | None = field(default=None, repr=False)
    size: tuple[int, int] = (0, 0)


def view_depth(frames: Sequence[Frame], quantile: float = 99.0) -> float | None:
    """How far the view's geometry reaches (m): the distance ``quantile`` % of its pixels lie
    within (a few stray far pixels do not count), read from the first frame with linear z
    (exact; a 16-bit frame rounds far points onto the far plane), else the first frame. None
    without geometry, or when the frames are of a lone plane (:func:`app.params.notices` then
    keeps to its flat-plane rule)."""
    if not frames or frames[0].setup.plane:
        return None
    f = next((f for f in frames if f.setup.params["depth"] == "z32f"), frames[0])
    d = -f.position[..., 2][f.geometry]
    d = d[np.isfinite(d) & (d > 0)]
    return float(np.percentile(d, quantile)) if d.size else None


def notices_for(setup: Setup, depth: float | None = None) -> list[str]:
    notices = getattr(P, "notices", None)
    if notices is None:
        return []
    cam = setup.camera
    return list(notices(setup.params, near=cam.near, far=cam.far, fov_y=cam.fov_y, depth=depth))
