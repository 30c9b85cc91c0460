"""Every driver's compared metrics are measured the same way, from the trace (issue 25 item 10).

Before, the planner's ``lc_duration_s`` was its planned T (even of an aborted change) and its
lateral peaks its polynomial's, while SUMO's drivers' were measured from their traces: compare
put unlike numbers side by side. Here the lane change and the lateral peaks of a planner run and
of an LC2013 run are recomputed from their traces by this test's own reading of the trace, and
the plan is found in the ``planned_*`` columns, empty for SUMO's driver.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from runner.config import load_scenario
from runner.sim.network import lane_center_y

pytestmark = pytest.mark.sumo

TOL = 0.05  # [m] the measure's own: off the lane's centre, within the other's


def measured_change(trace) -> tuple[float, float, float]:
    t = np.asarray(trace["time"], float)
    x = np.asarray(trace["x"], float)
    y = np.asarray(trace["y"], float)
    home, other = lane_center_y(0), lane_center_y(1)
    i = max(int(np.argmax(np.abs(y - home) > TOL)) - 1, 0)
    arrived = np.abs(y[i:] - other) <= TOL
    if not arrived.any():
        return float(t[i]), math.nan, math.nan
    j = i + int(np.argmax(arrived))
    return float(t[i]), float(t[j] - t[i]), float(x[j] - x[i])


@pytest.fixture(scope="module")
def runs():
    from runner.sim.simulation import run_scenario

    sc = load_scenario(None, ["scenario.duration=25"])
    return {
        kind: run_scenario(sc.with_values({"ego.driver": kind})) for kind in ("planner", "lc2013")
    }


@pytest.mark.parametrize("kind", ["planner", "lc2013"])
def test_lane_change_and_lateral_peaks_come_from_the_trace(runs, kind):
    r = runs[kind]
    s = r.summary
    start, duration, distance = measured_change(r.trace)
    assert math.isfinite(duration), "the run changed lane"
    assert s["lc_start_s"] == pytest.approx(start, abs=1e-9)
    assert s["lc_duration_s"] == pytest.approx(duration, abs=1e-6)
    assert s["lc_distance_m"] == pytest.approx(distance, abs=1e-6)
    lat_acc = np.asarray(r.trace["lat_acc"], float)
    assert s["max_lat_acc"] == pytest.approx(np.abs(lat_acc).max())


def test_the_plan_is_in_its_own_columns_and_apart_from_the_measure(runs):
    p, lc = runs["planner"].summary, runs["lc2013"].summary
    first = next(m for phase, m in runs["planner"].manoeuvres if phase == "change")
    assert p["planned_lc_duration_s"] == first.trajectory.duration
    assert p["planned_max_lat_acc"] > 0.0 and p["planned_max_lat_jerk"] > 0.0
    # the measure starts and ends within 5 cm of the centres: shorter than the planned T
    assert p["lc_duration_s"] < p["planned_lc_duration_s"]
    for col in ("planned_lc_start_s", "planned_lc_duration_s", "planned_lc_distance_m",
                "planned_max_lat_acc", "planned_max_lat_jerk"):  # fmt: skip
        assert lc[col] is None, col
