"""What the studio's panels share of their look: the left column's width, the error colour."""

from __future__ import annotations

LEFT_W = 410.0


ERROR_RED = (1.0, 0.45, 0.40, 1.0)
