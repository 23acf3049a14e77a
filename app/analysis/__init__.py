"""The measuring wing: ground truth, metrics, timing, comparisons and searches.

It calls the pipeline (or takes what the pipeline read back), never the other way round:
``reference`` (world-space ray-traced truth, progressive, cached), ``metrics`` (masked RMSE,
SSIM, FLIP, gain calibration), ``heatmap`` (signed error maps with a colour bar), ``bench``
(time per pass), ``compare`` (every method against the truth on one frame), ``sweep`` and
``tune`` (the speed/accuracy trade and the cheapest settings), ``stability`` (the matrix of
extremes).
"""

# Interleaved timing rounds of sweep and tune (app/analysis/sweep.py's module doc). Here, not
# in sweep.py, so that the commands' --help can show it without importing the pipeline. Nine,
# not five: on the gear stage at 640x360 the same grid in opposite orders gave different
# cheap ends of the front at 5 rounds and the same front at 9 (docs/speed-accuracy.md).
ROUNDS = 9

# Frames of rotated patterns averaged into a method's converged estimate (app/analysis/
# errors.py's module doc); here for the same reason as ROUNDS.
ROTATIONS = 16

# Rays per pixel a command may ask of a truth (errors' --rays): the standard error is below
# 0.002 there (σ ≤ 0.5 per ray), nothing is left to learn, and the cap stops a typo running
# for days. Here for the same reason as ROUNDS.
MAX_RAYS = 1 << 16

# Rays per pixel of the world truth in each frame of a motion path (app/analysis/motion.py and
# `motion --rays`); here for the same reason as ROUNDS.
MOTION_RAYS = 64
