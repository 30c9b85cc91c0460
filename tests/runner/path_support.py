"""The executed path of a run's trace, for tests that state how the ego's body moved."""

from __future__ import annotations

import numpy as np


def max_heading(trace: dict) -> float:
    """[rad] the largest |heading| of the ego's path between trace rows, over the steps where it
    moved (more than 1 mm): how far its body turned off the road."""
    x, y = np.asarray(trace["x"], float), np.asarray(trace["y"], float)
    dx, dy = np.diff(x), np.diff(y)
    moving = np.hypot(dx, dy) > 1e-3
    return float(np.abs(np.arctan2(dy[moving], dx[moving])).max())
