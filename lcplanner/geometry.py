"""Oriented rectangles in the road plane: vehicle footprints and their overlap (separating axes).

Everything broadcasts: give scalars for one pair, or arrays (for example one row per neighbour and
one column per time sample) to check many pairs with one call. Centres are arrays whose last axis
holds ``(x, y)``. Headings are in radians, counter-clockwise from the road's +x axis. A vehicle's
``x`` in an observation is its FRONT bumper; :func:`vehicle_center` converts it.

The separating axis theorem: two convex polygons are disjoint exactly when some edge normal of one
of them separates their projections. For two rectangles the four candidate axes are the two
rectangles' own length and width directions. :func:`sat_separation` returns the largest gap
between the projections over those axes: positive when the rectangles are apart (and then a lower
bound of their Euclidean distance), zero when they touch, negative when they overlap.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def vehicle_center(
    front_x: ArrayLike, y: ArrayLike, heading: ArrayLike, length: ArrayLike
) -> FloatArray:
    """Centre ``(..., 2)`` of a vehicle whose front bumper is at ``(front_x, y)``.

    Parameters
    ----------
    front_x, y
        [m] position of the middle of the front bumper (``y`` is the centre line).
    heading
        [rad] direction the vehicle points in.
    length
        [m] bumper to bumper.
    """
    h = np.asarray(heading, dtype=float)
    half = 0.5 * np.asarray(length, dtype=float)
    cx = np.asarray(front_x, dtype=float) - half * np.cos(h)
    cy = np.asarray(y, dtype=float) - half * np.sin(h)
    cx, cy = np.broadcast_arrays(cx, cy)
    return np.stack((cx, cy), axis=-1)


def rectangle_corners(
    center: ArrayLike, heading: ArrayLike, length: ArrayLike, width: ArrayLike
) -> FloatArray:
    """Corners ``(..., 4, 2)`` of oriented rectangles, counter-clockwise from front left.

    Parameters
    ----------
    center
        [m] ``(..., 2)`` centres.
    heading
        [rad] direction of the length axis.
    length, width
        [m] full extents along and across ``heading``.
    """
    c = np.asarray(center, dtype=float)
    h = np.asarray(heading, dtype=float)[..., None]
    u = np.concatenate((np.cos(h), np.sin(h)), axis=-1)  # along
    p = np.concatenate((-np.sin(h), np.cos(h)), axis=-1)  # across, to the left
    hl = 0.5 * np.asarray(length, dtype=float)[..., None]
    hw = 0.5 * np.asarray(width, dtype=float)[..., None]
    corners = [c + hl * u + hw * p, c - hl * u + hw * p, c - hl * u - hw * p, c + hl * u - hw * p]
    return np.stack(np.broadcast_arrays(*corners), axis=-2)


def sat_separation(
    center_a: ArrayLike,
    heading_a: ArrayLike,
    length_a: ArrayLike,
    width_a: ArrayLike,
    center_b: ArrayLike,
    heading_b: ArrayLike,
    length_b: ArrayLike,
    width_b: ArrayLike,
) -> FloatArray:
    """Signed separation [m] of rectangles a and b along their best separating axis.

    ``> 0``: disjoint, and the Euclidean distance between them is at least this; ``0``: touching;
    ``< 0``: overlapping (for two axis-aligned rectangles, minus the smaller penetration depth).
    All arguments broadcast against each other (centres over all but their last axis).
    """
    ca = np.asarray(center_a, dtype=float)
    cb = np.asarray(center_b, dtype=float)
    dx = cb[..., 0] - ca[..., 0]
    dy = cb[..., 1] - ca[..., 1]
    ha = np.asarray(heading_a, dtype=float)
    hb = np.asarray(heading_b, dtype=float)
    ua = (np.cos(ha), np.sin(ha))
    ub = (np.cos(hb), np.sin(hb))
    la = 0.5 * np.asarray(length_a, dtype=float)
    wa = 0.5 * np.asarray(width_a, dtype=float)
    lb = 0.5 * np.asarray(length_b, dtype=float)
    wb = 0.5 * np.asarray(width_b, dtype=float)
    # cos and sin of the relative heading fix every cross projection of the unit axes
    c = np.abs(ua[0] * ub[0] + ua[1] * ub[1])
    s = np.abs(ua[0] * ub[1] - ua[1] * ub[0])
    # centre offset in a's frame and in b's frame
    da_u = dx * ua[0] + dy * ua[1]
    da_p = -dx * ua[1] + dy * ua[0]
    db_u = dx * ub[0] + dy * ub[1]
    db_p = -dx * ub[1] + dy * ub[0]
    gaps = (
        np.abs(da_u) - la - (lb * c + wb * s),  # a's length axis
        np.abs(da_p) - wa - (lb * s + wb * c),  # a's width axis
        np.abs(db_u) - lb - (la * c + wa * s),  # b's length axis
        np.abs(db_p) - wb - (la * s + wa * c),  # b's width axis
    )
    out = np.maximum(np.maximum(gaps[0], gaps[1]), np.maximum(gaps[2], gaps[3]))
    return np.asarray(out, dtype=float)


def rectangles_overlap(
    center_a: ArrayLike,
    heading_a: ArrayLike,
    length_a: ArrayLike,
    width_a: ArrayLike,
    center_b: ArrayLike,
    heading_b: ArrayLike,
    length_b: ArrayLike,
    width_b: ArrayLike,
    tol: float = 0.0,
) -> NDArray[np.bool_]:
    """Whether oriented rectangles a and b overlap (touching counts as overlapping).

    Parameters
    ----------
    center_a, center_b
        [m] ``(..., 2)`` centres (for a vehicle use :func:`vehicle_center`: its ``x`` is the front).
    heading_a, heading_b
        [rad] directions of the length axes.
    length_a, width_a, length_b, width_b
        [m] full extents.
    tol
        [m] rectangles closer than this also count as overlapping (0: only contact or overlap).

    Returns
    -------
    ndarray of bool
        The broadcast shape of the inputs; a 0-d array for scalar inputs.
    """
    sep = sat_separation(
        center_a, heading_a, length_a, width_a, center_b, heading_b, length_b, width_b
    )
    return np.asarray(sep <= tol)


__all__ = ["rectangle_corners", "rectangles_overlap", "sat_separation", "vehicle_center"]
