"""The optimal mode's cost J of candidate changes (docs/planner.md, rule 4): exact integrals of
jerk^2 and acceleration^2 plus weighted T, and the free parameter that minimises it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .batches import WIDTH
from .params import PlannerParams
from .polynomial import derivative_matrix

FloatArray = NDArray[np.float64]

_D2 = derivative_matrix(WIDTH, 2)
_D3 = derivative_matrix(WIDTH, 3)


def _cost(lon: FloatArray, lat: FloatArray, T: FloatArray, params: PlannerParams) -> FloatArray:
    """J of the optimal mode: exact integrals of jerk^2 and acceleration^2 plus weighted T."""
    j = np.arange(WIDTH)
    e = j[:, None] + j[None, :] + 1  # exponents of T in int_0^T t^i t^j dt
    h = np.power(T[:, None, None], e) / e  # (k, W, W)

    def quad(c: FloatArray) -> FloatArray:
        return np.einsum("ki,kij,kj->k", c, h, c)

    jerk = quad(lon @ _D3.T) + quad(lat @ _D3.T)
    acc = quad(lon @ _D2.T) + quad(lat @ _D2.T)
    return jerk + params.cost_w_acc * acc + params.cost_w_time * T


def _cost_argmin(
    x4: FloatArray, b: FloatArray, y: FloatArray, T: FloatArray, params: PlannerParams
) -> FloatArray:
    """The u minimising J(x4 + u b) of each candidate: J is quadratic in u, so exactly
    -<b, x4> / <b, b> in J's bilinear form (0 where b = 0)."""
    j = np.arange(WIDTH)
    e = j[:, None] + j[None, :] + 1
    h = np.power(T[:, None, None], e) / e
    m = np.einsum("ia,kab,jb->kij", _D3, h, _D3) + params.cost_w_acc * np.einsum(
        "ia,kab,jb->kij", _D2, h, _D2
    )
    bb = np.einsum("ki,kij,kj->k", b, m, b)
    bx = np.einsum("ki,kij,kj->k", b, m, x4)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(bb > 0, -bx / bb, 0.0)
