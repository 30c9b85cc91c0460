"""Candidate changes as paths, checked in batches: sampled ego paths of coefficient rows
(:func:`ego_paths`), the :class:`Scene` they are checked against, the first clear one
(:func:`first_clear`), and the binding constraint's text. Shared by the change search
(:mod:`lcplanner.candidates`) and the replans (:mod:`lcplanner.replans`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray

from .batches import WIDTH
from .clearance import EPS, EgoPath, Traffic, min_clearance, reach_text
from .constraints import CONSTRAINTS
from .observation import EgoState
from .params import PlannerParams
from .polynomial import derivative_matrix, vandermonde

FloatArray = NDArray[np.float64]

_D1 = derivative_matrix(WIDTH, 1)


def ego_paths(
    lon: FloatArray, lat: FloatArray, T: FloatArray, x0: float, y0: float, dt: float
) -> EgoPath:
    """Sampled ego paths of candidates with coefficient rows ``lon``, ``lat`` (k, W).

    Parameters
    ----------
    lon, lat
        Coefficient rows of x(t) and y(t), ascending powers, padded to ``WIDTH``.
    T
        [s] ``(k,)`` durations; samples beyond a candidate's T are marked invalid.
    x0, y0
        [m] added to x(t) and y(t) (the start of displacement polynomials).
    dt
        [s] sampling step, from 0 to the longest T.
    """
    tau = np.arange(0.0, float(T.max()) + 0.5 * dt, dt)
    p = vandermonde(tau, WIDTH).T  # (W, m)
    return EgoPath(
        tau,
        x0 + lon @ p,
        y0 + lat @ p,
        (lon @ _D1.T) @ p,
        (lat @ _D1.T) @ p,
        tau[None, :] <= T[:, None] + EPS,
    )


@dataclasses.dataclass(frozen=True, slots=True)
class Scene:
    """What candidate paths are checked against: the predicted traffic, the ego now, the lane
    the candidates drive to and the planner's parameters (:func:`min_clearance`'s)."""

    traffic: Traffic
    ego: EgoState
    to_lane: int
    params: PlannerParams

    def clearance(
        self, lon: FloatArray, lat: FloatArray, T: FloatArray
    ) -> tuple[FloatArray, NDArray[np.int_], NDArray[np.int_], EgoPath]:
        """:func:`min_clearance` of the candidate rows (displacements from the ego's position
        now, :func:`ego_paths`): ``(sep, who, when, path)``."""
        path = ego_paths(lon, lat, T, self.ego.x, self.ego.y, self.params.check_dt)
        sep, who, when = min_clearance(path, self.traffic, self.ego, self.to_lane, self.params)
        return sep, who, when, path


def binding_text(excess: FloatArray, T: FloatArray, members: NDArray[np.int_]) -> str:
    """The constraint whose breach is smallest for the least-bad candidate among ``members``.

    ``excess`` is :attr:`~lcplanner.batches.CandidateBatch.excess` (one column per
    :data:`~lcplanner.constraints.CONSTRAINTS`), ``T`` [s] the candidates' durations.
    """
    ex = excess[members]
    i = int(np.argmin(ex.max(axis=1)))
    j = int(np.argmax(ex[i]))
    return f"{CONSTRAINTS[j]} by {ex[i, j]:.3g} at best (T = {T[members[i]]:.2f} s)"


def first_clear(
    order: NDArray[np.int_],
    lon: FloatArray,
    lat: FloatArray,
    T: FloatArray,
    scene: Scene,
    chunk: int = 8,
) -> tuple[int | None, float, str]:
    """The first candidate in ``order`` that enters no safety-critical area (chunks of 8).

    Parameters
    ----------
    order
        Indices into ``lon``, ``lat`` and ``T``, best first.
    lon, lat, T
        The candidates' coefficient rows (displacements from the ego's position now) and
        durations [s].
    scene
        What the paths are checked against.
    chunk
        Candidates sampled at a time.

    Returns
    -------
    tuple
        ``(index, clearance [m], "")`` of the first clear candidate, or ``(None, -inf, text)``
        naming the area the first candidate reached.
    """
    blocker = ""
    for start in range(0, order.size, chunk):
        ids = order[start : start + chunk]
        sep, who, when, path = scene.clearance(lon[ids], lat[ids], T[ids])
        good = np.flatnonzero(sep > scene.params.clearance_buffer)
        if good.size:
            return int(ids[good[0]]), float(sep[good[0]]), ""
        if not blocker:
            blocker = reach_text(scene.traffic, int(who[0]), float(path.tau[when[0]]))
    return None, -math.inf, blocker


__all__ = ["Scene", "binding_text", "ego_paths", "first_clear"]
