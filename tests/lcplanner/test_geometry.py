"""Oriented-rectangle overlap (separating axis theorem) against hand-computed cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lcplanner.geometry import (
    rectangle_corners,
    rectangles_overlap,
    sat_separation,
    vehicle_center,
)


def overlap(ca, ha, la, wa, cb, hb, lb, wb):
    return bool(rectangles_overlap(ca, ha, la, wa, cb, hb, lb, wb))


def test_parallel_side_by_side_in_adjacent_lanes_do_not_overlap():
    # two 1.8 m wide cars centred 3.6 m apart: 1.8 m of free space between their sides
    sep = sat_separation((0.0, 0.0), 0.0, 5.0, 1.8, (0.0, 3.6), 0.0, 5.0, 1.8)
    assert sep == pytest.approx(1.8)
    assert not overlap((0.0, 0.0), 0.0, 5.0, 1.8, (0.0, 3.6), 0.0, 5.0, 1.8)


def test_parallel_same_lane_overlap_depth():
    # centres 4 m apart, each 5 m long: the bodies overlap by 1 m along the road
    sep = sat_separation((0.0, 0.0), 0.0, 5.0, 1.8, (4.0, 0.0), 0.0, 5.0, 1.8)
    assert sep == pytest.approx(-1.0)
    assert overlap((0.0, 0.0), 0.0, 5.0, 1.8, (4.0, 0.0), 0.0, 5.0, 1.8)


def test_touching_counts_as_overlap_and_tol_widens_it():
    # bumper to bumper: centres exactly one length apart
    assert sat_separation((0.0, 0.0), 0.0, 5.0, 1.8, (5.0, 0.0), 0.0, 5.0, 1.8) == 0.0
    assert overlap((0.0, 0.0), 0.0, 5.0, 1.8, (5.0, 0.0), 0.0, 5.0, 1.8)
    assert not overlap((0.0, 0.0), 0.0, 5.0, 1.8, (5.5, 0.0), 0.0, 5.0, 1.8)
    assert rectangles_overlap((0.0, 0.0), 0.0, 5.0, 1.8, (5.5, 0.0), 0.0, 5.0, 1.8, tol=0.6)


def test_separated_along_the_road():
    # 10 m between centres, 5 m long each: 5 m free between bumpers
    assert sat_separation((0.0, 0.0), 0.0, 5.0, 2.0, (10.0, 0.0), 0.0, 5.0, 2.0) == pytest.approx(
        5.0
    )


def test_rotated_square_corner_reaches_into_the_other():
    # a 2 x 2 square rotated 45 deg has a corner sqrt(2) from its centre; placed with its centre
    # 2.3 m from the edge of an axis-aligned 2 x 2 square at the origin (edge at x = 1), its corner
    # reaches x = 1 + 2.3 - sqrt(2) = 1.886 > 1: no overlap; at 1.3 m it reaches 0.886 < 1: overlap
    h = math.pi / 4
    far = sat_separation((0.0, 0.0), 0.0, 2.0, 2.0, (1.0 + 2.3, 0.0), h, 2.0, 2.0)
    assert far == pytest.approx(2.3 - math.sqrt(2))
    assert overlap((0.0, 0.0), 0.0, 2.0, 2.0, (1.0 + 1.3, 0.0), h, 2.0, 2.0)


def test_rotated_case_only_a_rotated_axis_separates():
    # Two 4 x 1 bars at +45 deg, side by side along their common normal, 1.5 m apart centre to
    # centre: their sides are 0.5 m apart. Along x and y their projections overlap, so an
    # axis-aligned check would call this a collision; the rotated width axis separates them.
    h = math.pi / 4
    n = np.array([-math.sin(h), math.cos(h)])
    cb = 1.5 * n
    sep = sat_separation((0.0, 0.0), h, 4.0, 1.0, cb, h, 4.0, 1.0)
    assert sep == pytest.approx(0.5)
    assert not overlap((0.0, 0.0), h, 4.0, 1.0, cb, h, 4.0, 1.0)
    # the axis-aligned boxes of the two bars do overlap
    ca_box = rectangle_corners((0.0, 0.0), h, 4.0, 1.0)
    cb_box = rectangle_corners(cb, h, 4.0, 1.0)
    assert ca_box[:, 0].max() > cb_box[:, 0].min() and ca_box[:, 1].max() > cb_box[:, 1].min()


def test_perpendicular_cross_overlaps():
    # a T-bone: a 5 x 2 car across the road, its nose 0.5 m into the side of a 5 x 2 car along it
    assert sat_separation((0.0, 0.0), 0.0, 5.0, 2.0, (0.0, 3.0), math.pi / 2, 5.0, 2.0) == (
        pytest.approx(-0.5)
    )


def test_symmetric_in_its_two_arguments():
    rng = np.random.default_rng(1)
    ca, cb = rng.normal(size=(200, 2)) * 3, rng.normal(size=(200, 2)) * 3
    ha, hb = rng.uniform(-np.pi, np.pi, (2, 200))
    la, wa, lb, wb = rng.uniform(0.5, 5, (4, 200))
    np.testing.assert_allclose(
        sat_separation(ca, ha, la, wa, cb, hb, lb, wb),
        sat_separation(cb, hb, lb, wb, ca, ha, la, wa),
        atol=1e-12,
    )


def test_agrees_with_a_brute_force_point_test_and_bounds_the_distance():
    # Overlap iff a corner of one lies inside the other or their edges cross; for random pairs
    # compare with dense sampling of the boundary: a sampled boundary point of b inside a (or of
    # a inside b) proves overlap; a positive separation must not exceed the sampled distance.
    rng = np.random.default_rng(7)
    n = 400
    ca, cb = rng.normal(size=(n, 2)) * 2.5, rng.normal(size=(n, 2)) * 2.5
    ha, hb = rng.uniform(-np.pi, np.pi, (2, n))
    la, lb = rng.uniform(1, 5, (2, n))
    wa, wb = rng.uniform(0.5, 2, (2, n))
    sep = sat_separation(ca, ha, la, wa, cb, hb, lb, wb)
    s = np.linspace(0, 1, 60, endpoint=False)

    def boundary(c, h, length, width):
        k = rectangle_corners(c, h, length, width)  # (4, 2)
        return np.concatenate([k[i] + s[:, None] * (k[(i + 1) % 4] - k[i]) for i in range(4)])

    def inside(p, c, h, length, width):
        d = p - c
        u = np.array([math.cos(h), math.sin(h)])
        q = np.array([-math.sin(h), math.cos(h)])
        return (np.abs(d @ u) <= length / 2) & (np.abs(d @ q) <= width / 2)

    for i in range(n):
        pa = boundary(ca[i], ha[i], la[i], wa[i])
        pb = boundary(cb[i], hb[i], lb[i], wb[i])
        hit = (
            inside(pb, ca[i], ha[i], la[i], wa[i]).any()
            or inside(pa, cb[i], hb[i], lb[i], wb[i]).any()
        )
        if hit:
            assert sep[i] <= 1e-9
        else:
            dist = np.min(np.linalg.norm(pa[:, None, :] - pb[None, :, :], axis=-1))
            assert sep[i] <= dist + 1e-9
            if sep[i] <= 0:
                # separation <= 0 without a sampled hit: a graze finer than the sampling
                assert dist < 0.2


def test_broadcasts_over_neighbours_and_time():
    # ego at 20 times against 3 neighbours: shape (3, 20)
    t = np.linspace(0, 2, 20)
    ego = np.stack((30.0 * t, np.zeros_like(t)), axis=-1)  # (20, 2)
    nb = np.array([[30.0, 0.0], [0.0, 3.6], [-50.0, 0.0]])[:, None, :]  # (3, 1, 2)
    out = rectangles_overlap(ego, 0.0, 5.0, 1.8, nb, 0.0, 5.0, 1.8)
    assert out.shape == (3, 20)
    assert out[0].any() and not out[1].any() and not out[2].any()


def test_vehicle_center_is_half_a_length_behind_the_front_bumper():
    np.testing.assert_allclose(vehicle_center(10.0, 2.0, 0.0, 5.0), [7.5, 2.0])
    np.testing.assert_allclose(vehicle_center(10.0, 2.0, math.pi / 2, 4.0), [10.0, 0.0], atol=1e-12)
