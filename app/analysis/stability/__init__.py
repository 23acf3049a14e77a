"""Numerical stability at the extremes: a matrix of named cases, run for every algorithm.

Each :class:`Case` builds one or more frames (scene, camera, parameters, target size), states
in one line what must hold there, and checks it on what the GPU returned. For every case and
every algorithm the runner records:

- finiteness and range: every raw and filtered AO pixel (guard band included) is finite and in
  [0, 1], and the G-buffer position/normal it read is finite (``nonfinite``, ``out_of_range``);
- min / max of A over all of the case's frames, and the mean of the first frame's filtered A
  over its geometry (all pixels when it has none);
- the flat-plane error, max |1 − A| (raw and filtered) on frames whose only geometry is a
  plane, where A = 1 is the truth;
- the case's own expectation (``measured`` says the number it found) and a verdict:
  ``pass``, ``n/a`` (finite and in range, but the expectation cannot apply to this scene or
  view, e.g. no geometry reaches the frame edge or none survives the clip planes: ``measured``
  says why), ``FAIL`` (a NaN/Inf, a value outside [0, 1] or a broken expectation) or
  ``error`` (an exception; its message is kept);
- a thumbnail of the first frame's filtered A (grey; sky pale blue; NaN/Inf magenta;
  out of range red).

Cases that the talk names are reproduced: 16-bit depth round-off without bias (the bias
slide, with a game-like 0.5 m near plane), offset obscurance with β too high, the radius
clamp near the near plane (checked on screen: no pixel farther than r′_max from an occluder
is darkened), wrong values at the screen edge (the guard band), and "more consistent
intensity with angle" (a fixed crease under a tilting camera). Where the table predicts
trouble (:func:`app.params.notices`), the case records the notice and checks that either the
notice was given or the output matches its 32-bit linear-z reference. The notices see how far
the view's geometry reaches (:func:`view_depth`), as :func:`app.params.notices` allows.

The matrix calls the pipeline and never the other way round. Images are (h, w) float32, row 0
at the top, guard band cropped unless a name says ``_full``.

The package: :mod:`.model` (cases, frames, outcomes), :mod:`.scenes` (synthetic scenes and
G-buffer poison), :mod:`.checks` (what a case can require), :mod:`.cases` (the table),
:mod:`.runner` (rendering and verdicts) and :mod:`.thumbs` (the pictures). Which parameters are
a method's radius, sample counts and clamp comes from its registry entry (app/algorithms.py).
"""

from app.analysis.stability.cases import BY_NAME, CASES, HALF_RES_SIZE, PLANE_TOL
from app.analysis.stability.checks import all_equal, edge_bias
from app.analysis.stability.model import (
    Case,
    Frame,
    Inputs,
    Outcome,
    Result,
    Setup,
    not_applicable,
    synthetic_params,
)
from app.analysis.stability.runner import measure, run_case, run_matrix, summary
from app.analysis.stability.scenes import poison_gbuffer
from app.analysis.stability.thumbs import thumbnail

__all__ = [
    "BY_NAME",
    "CASES",
    "HALF_RES_SIZE",
    "PLANE_TOL",
    "Case",
    "Frame",
    "Inputs",
    "Outcome",
    "Result",
    "Setup",
    "all_equal",
    "edge_bias",
    "measure",
    "not_applicable",
    "poison_gbuffer",
    "run_case",
    "run_matrix",
    "summary",
    "synthetic_params",
    "thumbnail",
]
