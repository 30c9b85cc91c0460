"""Fig. 10 of ``lcsim figures``: a real SUMO run of the default scenario, the executed trajectory
over the planned one, the accelerations against the limits and the gaps to the neighbours.

It draws a finished :class:`runner.sim.simulation.RunResult`; nothing here touches SUMO.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lcplanner.observation import Decision, DecisionKind
from runner.config import Scenario
from runner.views.charts import EGO, LIMIT, NEIGHBOUR, PLAN, limit_line, new_figure

_PHASE_COLOURS = {"change": "#cfe2f3", "change_back": "#fde0c5", "abort": "#f4cccc"}


def _phase_spans(time: np.ndarray, phase: list[str]) -> list[tuple[str, float, float]]:
    spans: list[tuple[str, float, float]] = []
    start = 0
    for i in range(1, len(phase) + 1):
        if i == len(phase) or phase[i] != phase[start]:
            spans.append((phase[start], float(time[start]), float(time[i - 1])))
            start = i
    return spans


def fig_sumo_run(result: Any, sc: Scenario):
    """The executed trajectory over the planned one, the neighbours' paths, the limits.

    ``result`` is a finished :class:`runner.sim.simulation.RunResult`; nothing here touches SUMO.
    """
    tr = result.trace
    s = result.summary
    t = np.asarray(tr["time"], float)
    x = np.asarray(tr["x"], float)
    y = np.asarray(tr["y"], float)
    px = np.asarray(tr["planned_x"], float)
    py = np.asarray(tr["planned_y"], float)
    phase = [str(p) for p in tr["phase"]]
    acting = np.array([p in _PHASE_COLOURS for p in phase])
    spans = [sp for sp in _phase_spans(t, phase) if sp[0] in _PHASE_COLOURS]
    fig = new_figure(7.2, 8.0)
    a, b, c = fig.subplots(3, 1, height_ratios=[1.25, 1, 1])
    # (a) paths
    if acting.any():
        i0, i1 = int(np.argmax(acting)), len(acting) - 1 - int(np.argmax(acting[::-1]))
        xlo, xhi = x[max(i0 - 40, 0)], x[min(i1 + 60, len(x) - 1)]
    else:
        xlo, xhi = x[0], x[-1]
    lw = 3.6
    for yy, ls in ((-lw, "-"), (0.0, "--"), (lw, "-")):
        a.axhline(yy, color="#999999", ls=ls, lw=1.0, zorder=0)
    a.plot(x, y, color=EGO, lw=2.2, label="ego, executed (SUMO)")
    a.plot(px, py, color=PLAN, ls="--", lw=1.4, label="ego, planned (polynomial)")
    names = {
        "lead": "B (lead, ego's lane)",
        "target_lead": "target-lane lead",
        "target_lag": "target-lane lag",
    }
    for vid, xy in getattr(result, "actor_paths", {}).items():
        if np.isfinite(xy).any():
            a.plot(
                xy[:, 0],
                xy[:, 1],
                color=NEIGHBOUR[vid],
                lw=1.4,
                label=names[vid] + " (front bumper)",
            )
    # where everybody is every 5 s: markers at the same instants
    every_5s = np.flatnonzero(np.isclose(np.mod(t + 1e-6, 5.0), 0.0, atol=1e-3))
    marks = [i for i in every_5s if xlo <= x[i] <= xhi]
    a.plot(x[marks], y[marks], "o", color=EGO, ms=4)
    for i in marks:
        a.annotate(f"{t[i]:.0f} s", (x[i], y[i]), xytext=(0, 5), textcoords="offset points",
                   ha="center", fontsize=6.5, color=EGO)  # fmt: skip
    for vid, xy in getattr(result, "actor_paths", {}).items():
        ok = [i for i in marks if np.isfinite(xy[i]).all()]
        a.plot(xy[ok, 0], xy[ok, 1], "s", color=NEIGHBOUR[vid], ms=3.5)
    a.set_xlim(xlo, xhi)
    a.set_ylim(-lw - 0.3, lw + 1.6)
    a.set_xlabel("x along the road [m]")
    a.set_ylabel("y [m] (lane marking at 0)")
    a.legend(loc="upper right", fontsize=7, ncols=2)
    a.set_title("(a) paths y(x); markers: positions at the same instants, every 5 s", loc="left",
                fontsize=8.5)  # fmt: skip
    # (b) accelerations against time, with the limits
    p = sc.planner
    for name, t0, t1 in spans:
        for axis in (b, c):
            axis.axvspan(t0, t1, color=_PHASE_COLOURS[name], zorder=0, lw=0)
    lon = np.asarray(tr["lon_acc"], float)
    lat = np.asarray(tr["lat_acc"], float)
    b.plot(t, lon, color=EGO, label="x'' executed (SUMO's acceleration)")
    b.plot(t, lat, color=PLAN, lw=1.1, label="y'' executed (from y, finite differences)")
    limit_line(b, p.a_max, f"$a_{{max}}$ = {p.a_max:g} m/s²")
    limit_line(b, p.a_min, f"$a_{{min}}$ = {p.a_min:g} m/s²")
    lo_i = int(np.argmin(lon))
    if lon[lo_i] < p.a_min - 0.05:
        b.annotate(
            f"min x'' = {lon[lo_i]:.1f} m/s² at {t[lo_i]:.1f} s\n"
            "(SUMO's car following, after the hand-over)",
            (t[lo_i], lon[lo_i]), xytext=(12, 4), textcoords="offset points", fontsize=7,
            color=LIMIT, arrowprops={"arrowstyle": "-", "color": LIMIT, "lw": 0.8},
        )  # fmt: skip
    b.set_ylabel("acceleration [m/s²]")
    b.set_ylim(min(p.a_min - 1.0, float(np.nanmin(lon)) - 0.8), p.a_max + 1.5)
    b.set_xlim(t[0], t[-1])
    b.legend(loc="upper center", fontsize=7)
    b.set_title("(b) executed accelerations; shaded: lane change (blue), change back (orange)",
                loc="left", fontsize=8.5)  # fmt: skip
    # (c) gaps
    for col, colour, label in (
        ("gap_lead", NEIGHBOUR["lead"], "to the leader in the ego's lane"),
        ("gap_target_lead", NEIGHBOUR["target_lead"], "to the leader in the other lane"),
        ("gap_target_lag", NEIGHBOUR["target_lag"], "to the follower in the other lane"),
    ):
        c.plot(t, np.asarray(tr[col], float), color=colour, lw=1.2, label=label)
    limit_line(c, p.safety_distance, f"$D_s$ = {p.safety_distance:g} m", color="k")
    c.axhline(0.0, color="#999999", lw=0.8)
    c.set_ylim(-15, min(160.0, p.sensing_range + 10))
    c.set_xlim(t[0], t[-1])
    c.set_xlabel("time since the actors were placed [s]")
    c.set_ylabel("gap, bumper to bumper [m]")
    c.legend(loc="upper right", fontsize=7)
    c.set_title(
        "(c) gaps to the nearest vehicles in range, lanes relative to the ego's current one "
        "(as the planner sees them)",
        loc="left", fontsize=8.5,
    )  # fmt: skip
    # how the first change was chosen, from its decision record (the run's summary says it in
    # words): eq. 9, or which fallback, and whether the sextic fell back to a6 = 0
    first = next((m for ph, m in result.manoeuvres if ph == "change"), None)
    decision = first.decision if first is not None else Decision()
    how = "T from eq. 9" if decision.kind is DecisionKind.EQ9 else "T: " + decision.label
    a6 = f", a6 = {p.a6:g}" if p.lon_order == 6 else ""
    if p.lon_order == 6 and p.mode == "paper" and decision.a6 == 0.0 and p.a6 != 0.0:
        a6 = f", a6 = 0 (no safe candidate with the paper's {p.a6:g})"
    fig.suptitle(
        f"SUMO run of the default scenario (seed {sc.scenario.seed}, "
        f"{sc.traffic.flow:g} veh/h/lane): executed trajectory against the planned one\n"
        f"x(t) order {p.lon_order}, y(t) order {p.lat_order}, "
        f"T = {s.get('planned_lc_duration_s') or float('nan'):.2f} s ({how}){a6}\n"
        f"status: {s.get('status')}; $v_i$ = {sc.ego.speed:.2f}, $v_B$ = {sc.lead.speed:.2f}, "
        f"$v_t$ = {sc.ego.target_speed:.2f} m/s, $D_r$ = {sc.lead.gap:g} m",
        fontsize=9,
    )
    return fig


# --- command ----------------------------------------------------------------------------------
