"""``lcsim figures``: the paper's figures 3 to 9 regenerated from :mod:`lcplanner`, one figure
of a real SUMO run of the same scenario (the executed trajectory over the planned one), and the
order study (fig. 11, :mod:`runner.views.order_study`: what the quintic's d and the sextic's a6
buy).

The paper's figures survive only as captions; what each shows is read from the text around them
(section III-D and IV). The scenario is the project's default (the paper's concrete scenario):
v_i = 27.778 m/s, v_B = 30.558 m/s, v_t = 36.111 m/s, D_r = 40 m, D_s = 3 m, w = 3.6 m.

Two choices the paper leaves open, made here and printed in every title:

- **T.** Eq. 9 gives T = 26.7 s for this scenario, far outside measured lane changes (3 to 8 s) and
  the planner's ``[t_min, t_max]``. The figures use the duration the behaviour planner itself
  chooses in that case: the shortest T on its grid (``t_min``, ``t_min + t_step``, ...) whose
  trajectory meets every acceleration and comfort limit; for the default scenario T = 6.25 s,
  where the quartic's peak x'' = 1.5 (v_t - v_i) / T reaches a_max = 2 m/s^2.
- **a6.** The sextic's free term is ``a6 t^3 (t - T)^3`` (docs/errata.md); it peaks at
  a6 (T/2)^6 and adds up to about 0.375 a6 T^4 to x''. The paper's a6 = 0.01 m/s^6 adds 5.7 m/s^2
  at T = 6.25 s and breaks both a_max and a_min (at eq. 9's T it would move x by 57 km): it is
  stated in the caption, not drawn. Figures 4, 6 and 8 show a family of a6 around 0 on the scale
  where it matters, each curve marked where it breaks a limit.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from lcplanner import (
    InfeasibleManeuver,
    LaneChangeTrajectory,
    Limits,
    lane_change_distance,
    lane_change_duration,
    plan_lane_change,
)
from runner.config import ConfigError, Scenario, load_scenario
from runner.results import add_command, out_path
from runner.views import charts, order_study
from runner.views.charts import EGO, NEIGHBOUR, PLAN, limit_line, new_figure, save, style
from runner.views.sumo_run import fig_sumo_run

DEFAULT_OUT = Path("results/figures")
DT = 0.01  # [s] sampling step of the planner figures
VEHICLE_LENGTH = 5.0  # [m] as in runner.sim.traffic (drawn in the path figures)
VEHICLE_WIDTH = 1.8  # [m]
#: File names, in order; deterministic so that results/ and the README can link them.
FILES = {
    3: "fig3_acc_lon5_lat5.png",
    4: "fig4_acc_lon6_lat5_a6.png",
    5: "fig5_path_lon5_lat5.png",
    6: "fig6_path_lon6_lat5_a6.png",
    7: "fig7_lateral_vs_time_lon6_lat5.png",
    8: "fig8_longitudinal_vs_time_lon6_lat5_a6.png",
    9: "fig9_path_lat7.png",
    11: order_study.FILE,
}
SUMO_FILE = "fig10_sumo_run_executed_vs_planned.png"


@dataclasses.dataclass(frozen=True, slots=True)
class Setup:
    """The scenario of the planner figures and the two choices made for them."""

    vi: float  # [m/s]
    vt: float  # [m/s]
    vB: float  # [m/s]
    Dr: float  # [m]
    Ds: float  # [m]
    w: float  # [m]
    T: float  # [s] duration used
    T_eq9: float  # [s] eq. 9's answer (NaN where it has none)
    a6_paper: float  # [m/s^6]
    a6_family: tuple[float, ...]  # [m/s^6]
    limits: Limits

    @property
    def d(self) -> float:
        """[m] eq. 10's distance at T."""
        return float(lane_change_distance(self.T, self.vi, self.vt))

    def trajectory(self, lon: int, lat: int, a6: float = 0.0) -> LaneChangeTrajectory:
        return plan_lane_change(self.vi, self.vt, self.T, self.w, lon, lat, a6)

    def scenario_text(self) -> str:
        return (
            f"$v_i$ = {self.vi:.2f} → $v_t$ = {self.vt:.2f} m/s, T = {self.T:.2f} s, "
            f"d = {self.d:.1f} m (eq. 10), w = {self.w:g} m"
        )

    def t_note(self) -> str:
        eq9 = f"eq. 9 gives {self.T_eq9:.1f} s" if math.isfinite(self.T_eq9) else "eq. 9 undefined"
        return f"T: planner's shortest feasible duration ({eq9})"


def setup_from(sc: Scenario) -> Setup:
    """The figures' scenario from a validated Scenario: its speeds, gaps and planner limits."""
    p = sc.planner
    vi, vt, vB = sc.ego.speed, sc.ego.target_speed, sc.lead.speed
    try:
        t9 = lane_change_duration(sc.lead.gap, p.safety_distance, vi, vt, vB)
    except InfeasibleManeuver:
        t9 = math.nan
    limits = p.limits
    T = math.nan
    if p.t_min <= t9 <= p.t_max and plan_lane_change(vi, vt, t9, 3.6, 6, 5, 0.0).check(limits).ok:
        T = t9
    else:
        for t in p.t_grid(p.t_min):
            if plan_lane_change(vi, vt, float(t), 3.6, 6, 5, 0.0).check(limits).ok:
                T = float(t)
                break
    if not math.isfinite(T):
        raise ConfigError(
            f"no duration in [{p.t_min:g}, {p.t_max:g}] s meets the limits for v_i = {vi:g}, "
            f"v_t = {vt:g} m/s: nothing to draw",
            key="ego.target_speed",
        )
    # a6 on the scale where it matters: 0.375 a6 T^4 is its contribution to x''
    unit = 10.0 ** math.floor(math.log10(1.0 / (0.375 * T**4)))
    family = tuple(round(k * unit, 12) for k in (-3, -2, -1, 0, 1))
    return Setup(vi, vt, vB, sc.lead.gap, p.safety_distance, 3.6, T, t9, p.a6, family, limits)


# --- the planner figures ----------------------------------------------------------------------


def _breaks(traj: LaneChangeTrajectory, limits: Limits) -> str:
    report = traj.check(limits, dt=DT)
    return (
        "" if report.ok else " (breaks " + ", ".join(v.constraint for v in report.violations) + ")"
    )


def _a6_label(a6: float) -> str:
    return "$a_6$ = 0" if a6 == 0 else f"$a_6$ = {a6:+.0e}".replace("e-0", "e-")


def _a6_colours(family: tuple[float, ...]) -> list:
    """a6 = 0 in black, negative values in blues, positive in purples (red is for the limits)."""
    from matplotlib import colormaps

    neg = sorted((a for a in family if a < 0), reverse=True)
    pos = sorted(a for a in family if a > 0)
    blues, purples = colormaps["Blues"], colormaps["Purples"]
    out: list[Any] = []  # a colour: a name or an RGBA tuple
    for a in family:
        if a == 0:
            out.append("k")
        elif a < 0:
            out.append(blues(0.45 + 0.5 * neg.index(a) / max(len(neg) - 1, 1)))
        else:
            out.append(purples(0.55 + 0.4 * pos.index(a) / max(len(pos) - 1, 1)))
    return out


def _paper_a6_note(s: Setup) -> str:
    k = s.trajectory(6, 5, s.a6_paper).sample(DT)
    return (
        f"paper's $a_6$ = {s.a6_paper:g} m/s$^6$ not drawn: x'' would span "
        f"{k.ax.min():.1f} … {k.ax.max():.1f} m/s$^2$ at this T"
    )


def _two_panels(height: float, sharex: bool = False):
    """A figure of the paper's width, ``height`` [in] high, with two panels one above the other:
    ``(figure, top, bottom)``."""
    fig = new_figure(6.4, height)
    top, bottom = fig.subplots(2, 1, sharex=sharex)
    return fig, top, bottom


def _a6_family(s: Setup) -> list[tuple[Any, Any, str, str]]:
    """The 6th-order trajectories of the a6 family (with the 5th-order y(t)): per a6 its
    samples, its colour (:func:`_a6_colours`), its line style (dashed where it breaks a limit)
    and its label."""
    out = []
    for a6, c in zip(s.a6_family, _a6_colours(s.a6_family), strict=True):
        traj = s.trajectory(6, 5, a6)
        breaks = _breaks(traj, s.limits)
        out.append((traj.sample(DT), c, "--" if breaks else "-", _a6_label(a6) + breaks))
    return out


def _lat_limits(ax, s: Setup) -> None:
    """Dotted lines at the comfort limit of |y''|, if there is one."""
    if s.limits.lat_acc_max is not None:
        for v in (s.limits.lat_acc_max, -s.limits.lat_acc_max):
            ax.axhline(v, color="#7f7f7f", ls=":", lw=0.9)


def _acc_limits(ax, s: Setup, fa: bool = True) -> None:
    limit_line(
        ax,
        s.limits.a_max,
        f"$a_{{max}}$ = {s.limits.a_max:g} m/s²" + (" (x'', $f_a$)" if fa else ""),
    )
    limit_line(ax, s.limits.a_min, f"$a_{{min}}$ = {s.limits.a_min:g} m/s² (x'')")
    _lat_limits(ax, s)


def fig3(s: Setup):
    """Fig. 3: x'', y'' and f_a of the 5th-order x(t) with the 5th-order y(t)."""
    k = s.trajectory(5, 5).sample(DT)
    fig = new_figure(6.4, 3.8)
    ax = fig.add_subplot()
    ax.plot(k.t, k.ax, color=EGO, label="longitudinal x''(t)")
    ax.plot(k.t, k.ay, color=PLAN, label="lateral y''(t)")
    ax.plot(k.t, k.fa, color="k", ls="-.", lw=1.2, label="$f_a = \\sqrt{x''^2 + y''^2}$ (eq. 11)")
    _acc_limits(ax, s)
    ax.set_xlabel("time since the start of the lane change t [s]")
    ax.set_ylabel("acceleration [m/s²]")
    ax.set_ylim(s.limits.a_min - 0.6, s.limits.a_max + 0.8)
    ax.set_xlim(0, s.T)
    ax.legend(loc="lower left", ncols=1, framealpha=0.9)
    ax.text(
        0.99, 0.30, f"dotted: |y''| comfort limit {s.limits.lat_acc_max:g} m/s² (UN R79)\n"
        "with d from eq. 10 the quintic x(t) equals the quartic",
        transform=ax.transAxes, ha="right", va="bottom", fontsize=7, color="#555555",
    )  # fmt: skip
    ax.set_title(
        "Fig. 3 – Longitudinal and lateral acceleration, 5th-order x(t), 5th-order y(t)\n"
        f"{s.scenario_text()}\n{s.t_note()}"
    )
    return fig


def fig4(s: Setup):
    """Fig. 4: the same for the 6th-order x(t), as a family of a6."""
    fig, top, bottom = _two_panels(5.6, sharex=True)
    lat = None
    for k, c, ls, label in _a6_family(s):
        top.plot(k.t, k.ax, color=c, ls=ls, label=label)
        bottom.plot(k.t, k.fa, color=c, ls=ls)
        lat = k
    assert lat is not None
    bottom.plot(lat.t, lat.ay, color=PLAN, lw=2.0, label="lateral y''(t), the same for every $a_6$")
    _acc_limits(top, s, fa=False)
    limit_line(bottom, s.limits.a_max, f"$a_{{max}}$ = {s.limits.a_max:g} m/s² ($f_a$)")
    _lat_limits(bottom, s)
    top.set_ylabel("longitudinal x'' [m/s²]")
    bottom.set_ylabel("$f_a$ (eq. 11), lateral y'' [m/s²]")
    bottom.set_xlabel("time since the start of the lane change t [s]")
    top.set_ylim(s.limits.a_min - 0.6, s.limits.a_max + 1.6)
    bottom.set_ylim(-1.0, s.limits.a_max + 1.6)
    top.set_xlim(0, s.T)
    top.legend(
        loc="lower left", fontsize=7.5, title="x''(t); dashed: breaks a limit", title_fontsize=7.5
    )
    bottom.legend(loc="upper left", fontsize=7.5)
    top.set_title("(a) longitudinal acceleration", loc="left", fontsize=8.5)
    bottom.set_title(
        "(b) combined acceleration $f_a$ (colours as in (a)) and lateral acceleration",
        loc="left",
        fontsize=8.5,
    )
    fig.suptitle(
        "Fig. 4 – Longitudinal and lateral acceleration, 6th-order x(t), 5th-order y(t), "
        "family of $a_6$ [m/s$^6$]\n"
        f"{s.scenario_text()}\n{s.t_note()}\n{_paper_a6_note(s)}",
        fontsize=9,
    )
    return fig


def _road(ax, s: Setup, x0: float, x1: float) -> None:
    """Lane markings in the figures' frame: the ego starts at y = 0, the centre of its lane."""
    for y, ls in ((-s.w / 2, "-"), (s.w / 2, "--"), (1.5 * s.w, "-")):
        ax.plot([x0, x1], [y, y], color="#999999", ls=ls, lw=1.0, zorder=0)
    ax.axhline(s.w, color="#cccccc", ls=":", lw=0.8, zorder=0)


def _car(ax, x_front: float, y: float, colour: str, label: str | None = None, alpha=0.35) -> None:
    from matplotlib.patches import Rectangle

    ax.add_patch(
        Rectangle(
            (x_front - VEHICLE_LENGTH, y - VEHICLE_WIDTH / 2), VEHICLE_LENGTH, VEHICLE_WIDTH,
            facecolor=colour, edgecolor=colour, alpha=alpha, label=label, zorder=3,
        )
    )  # fmt: skip


def _path_axes(ax, s: Setup, x_end: float) -> None:
    x0, x1 = -20.0, x_end + 45.0
    _road(ax, s, x0, x1)
    # B, in the ego's lane, at the start and at T (front bumper D_r + length ahead of the ego's)
    b0 = s.Dr + VEHICLE_LENGTH
    _car(ax, 0.0, 0.0, EGO, "ego E at t = 0 and t = T")
    _car(ax, b0, 0.0, NEIGHBOUR["lead"], "lead car B at t = 0 and t = T")
    _car(ax, b0 + s.vB * s.T, 0.0, NEIGHBOUR["lead"])
    ax.set_xlim(x0, x1)
    ax.set_ylim(-s.w / 2 - 0.4, 1.5 * s.w + 0.4)
    ax.set_xlabel("longitudinal position x [m]")
    ax.set_ylabel("lateral position y [m]")


def fig5(s: Setup):
    """Fig. 5: the path y(x) of the 5th-order x(t) with the 5th-order y(t)."""
    k = s.trajectory(5, 5).sample(DT)
    fig = new_figure(6.4, 3.2)
    ax = fig.add_subplot()
    _path_axes(ax, s, float(k.x[-1]))
    ax.plot(k.x, k.y, color=EGO, label="lane-change path y(x)")
    _car(ax, float(k.x[-1]), float(k.y[-1]), EGO)
    ax.legend(loc="upper left", fontsize=7.5)
    ax.set_title(
        "Fig. 5 – Lane-change path, 5th-order x(t), 5th-order y(t)\n"
        f"{s.scenario_text()}\n$v_B$ = {s.vB:.2f} m/s, $D_r$ = {s.Dr:g} m; {s.t_note()}"
    )
    return fig


def fig6(s: Setup):
    """Fig. 6: the path y(x) of the 6th-order x(t), a family of a6, with a zoom on the middle."""
    fig, top, bottom = _two_panels(5.4)
    end = 0.0
    for k, c, ls, label in _a6_family(s):
        top.plot(k.x, k.y, color=c, ls=ls, lw=1.2)
        bottom.plot(k.x, k.y, color=c, ls=ls, label=label)
        end = float(k.x[-1])
    _path_axes(top, s, end)
    top.legend(loc="upper left", fontsize=7.5)
    mid = s.trajectory(6, 5).evaluate(s.T / 2)
    xm = float(mid.x[0])
    bottom.set_xlim(xm - 25, xm + 25)
    bottom.set_ylim(s.w / 2 - 1.2, s.w / 2 + 1.2)
    bottom.axhline(s.w / 2, color="#999999", ls="--", lw=1.0, zorder=0)
    bottom.set_xlabel("longitudinal position x [m]")
    bottom.set_ylabel("lateral position y [m]")
    bottom.legend(
        loc="upper left", fontsize=7.5, title="dashed: breaks a limit", title_fontsize=7.5
    )
    top.set_title("(a) whole manoeuvre", loc="left", fontsize=8.5)
    bottom.set_title(
        "(b) zoom on the lane marking: $a_6$ < 0 moves the path down the road, $a_6$ > 0 back\n"
        "(x shifts by $-a_6 (T/2)^6$ at t = T/2; y(t) is the same)",
        loc="left",
        fontsize=8.5,
    )
    fig.suptitle(
        "Fig. 6 – Lane-change path, 6th-order x(t), 5th-order y(t), family of $a_6$ [m/s$^6$]\n"
        f"{s.scenario_text()}\n{s.t_note()}",
        fontsize=9,
    )
    return fig


def fig7(s: Setup):
    """Fig. 7: lateral displacement y(t) (and y'(t)) of the 6th-order trajectory."""
    k = s.trajectory(6, 5).sample(DT)
    fig = new_figure(6.4, 3.6)
    ax = fig.add_subplot()
    ax.plot(k.t, k.y, color=EGO, label="lateral displacement y(t)")
    ax.axhline(s.w, color="#999999", ls="--", lw=1.0)
    ax.annotate(
        f"w = {s.w:g} m (target lane centre)", xy=(0.02, s.w), xycoords=("axes fraction", "data"),
        xytext=(0, 3), textcoords="offset points", fontsize=7.5, color="#555555",
    )  # fmt: skip
    ax.axhline(s.w / 2, color="#bbbbbb", ls=":", lw=1.0)
    ax.set_xlabel("time since the start of the lane change t [s]")
    ax.set_ylabel("lateral displacement y [m]")
    ax.set_xlim(0, s.T)
    ax.set_ylim(-0.2, s.w + 0.6)
    right = ax.twinx()
    right.plot(k.t, k.vy, color=PLAN, ls="--", label="lateral speed y'(t)")
    right.set_ylabel("lateral speed y' [m/s]", color=PLAN)
    right.grid(False)
    right.spines["right"].set_visible(True)
    right.set_ylim(0, 1.25 * float(k.vy.max()))
    lines = ax.get_lines()[:1] + right.get_lines()
    ax.legend(
        lines,
        [str(ln.get_label()) for ln in lines],
        loc="upper left",
        bbox_to_anchor=(0.0, 0.8),
        fontsize=7.5,
    )
    ax.set_title(
        "Fig. 7 – Lateral displacement against time, 6th-order x(t), 5th-order y(t)\n"
        f"{s.scenario_text()}\ny(t) does not depend on $a_6$; {s.t_note()}"
    )
    return fig


def fig8(s: Setup):
    """Fig. 8: longitudinal displacement x(t) of the 6th-order trajectory, and the effect of a6."""
    fig, top, bottom = _two_panels(5.2, sharex=True)
    base = s.trajectory(6, 5).sample(DT)
    family = _a6_family(s)
    for k, c, ls, label in family:
        top.plot(k.t, k.x, color=c, ls=ls, lw=1.2)
        bottom.plot(k.t, k.x - base.x, color=c, ls=ls, label=label)
    t = base.t
    top.plot(t, s.vi * t, color="#999999", ls=":", lw=1.0, label=f"constant $v_i$ = {s.vi:.2f} m/s")
    b_rear = s.Dr + s.vB * t
    top.plot(
        t, b_rear, color=NEIGHBOUR["lead"], lw=1.4, label=f"rear of B ($v_B$ = {s.vB:.2f} m/s)"
    )
    top.plot(
        t,
        b_rear - s.Ds,
        color=NEIGHBOUR["lead"],
        ls="--",
        lw=1.0,
        label=f"rear of B − $D_s$ ({s.Ds:g} m)",
    )
    top.plot([], [], color=family[len(family) // 2][1], label="ego x(t) for the $a_6$ of (b)")
    top.set_ylabel("longitudinal displacement x [m]")
    top.legend(loc="upper left", fontsize=7.5)
    bottom.set_ylabel("x(t) − x(t; $a_6$ = 0) [m]")
    bottom.set_xlabel("time since the start of the lane change t [s]")
    bottom.set_xlim(0, s.T)
    bottom.legend(loc="upper right", fontsize=7, title="dashed: breaks a limit", title_fontsize=7)
    top.set_title("(a) the ego's x(t) and lead car B (the ego changes lane before reaching it)",
                  loc="left", fontsize=8.5)  # fmt: skip
    bottom.set_title("(b) what $a_6$ changes: $a_6 t^3 (t - T)^3$, zero at both ends", loc="left",
                     fontsize=8.5)  # fmt: skip
    fig.suptitle(
        "Fig. 8 – Longitudinal displacement against time, 6th-order x(t), "
        "family of $a_6$ [m/s$^6$]\n"
        f"{s.scenario_text()}\n{s.t_note()}",
        fontsize=9,
    )
    return fig


def fig9(s: Setup):
    """Fig. 9: the path with the 7th-order y(t), against the 5th-order one; y'' and y'''."""
    fig, top, bottom = _two_panels(5.4)
    sept = s.trajectory(6, 7)
    quin = s.trajectory(6, 5)
    k7, k5 = sept.sample(DT), quin.sample(DT)
    _path_axes(top, s, float(k7.x[-1]))
    top.plot(k7.x, k7.y, color=EGO, label="7th-order y(t)" + _breaks(sept, s.limits))
    top.plot(k5.x, k5.y, color="#999999", ls="--", lw=1.1, label="5th-order y(t), for comparison")
    _car(top, float(k7.x[-1]), float(k7.y[-1]), EGO)
    top.legend(loc="upper left", fontsize=7.5)
    bottom.plot(k7.t, k7.ay, color=EGO, label="y''(t), 7th order")
    bottom.plot(k5.t, k5.ay, color=EGO, ls="--", lw=1.0, label="y''(t), 5th order")
    right = bottom.twinx()
    right.plot(k7.t, k7.jy, color=PLAN, label="y'''(t), 7th order")
    right.plot(k5.t, k5.jy, color=PLAN, ls="--", lw=1.0, label="y'''(t), 5th order")
    right.grid(False)
    right.spines["right"].set_visible(True)
    right.set_ylabel("lateral jerk y''' [m/s³]", color=PLAN)
    bottom.set_ylabel("lateral acceleration y'' [m/s²]", color=EGO)
    bottom.set_xlabel("time since the start of the lane change t [s]")
    bottom.set_xlim(0, s.T)
    lim = 1.15 * max(np.abs(k7.ay).max(), np.abs(k5.ay).max())
    bottom.set_ylim(-lim, lim)
    jl = 1.15 * max(np.abs(k7.jy).max(), np.abs(k5.jy).max())
    right.set_ylim(-jl, jl)
    lines = bottom.get_lines() + right.get_lines()
    bottom.legend(lines, [ln.get_label() for ln in lines], loc="lower left", fontsize=7, ncols=2)
    top.set_title("(a) path y(x), 6th-order x(t) with $a_6$ = 0", loc="left", fontsize=8.5)
    bottom.set_title(
        "(b) the septic also starts and ends with zero lateral jerk, at the price of a higher peak "
        "y''",
        loc="left",
        fontsize=8.5,
    )
    fig.suptitle(
        "Fig. 9 – Lane-change path with a 7th-order lateral polynomial\n"
        f"{s.scenario_text()}\n{s.t_note()}",
        fontsize=9,
    )
    return fig


PLANNER_FIGURES = {
    3: fig3, 4: fig4, 5: fig5, 6: fig6, 7: fig7, 8: fig8, 9: fig9, 11: order_study.fig11,
}  # fmt: skip


# --- the SUMO run -----------------------------------------------------------------------------


def write_figures(
    out: Path | None,
    overrides: list[str] | tuple[str, ...] = (),
    sumo: bool = True,
    progress: Callable[[int, int, Path], None] | None = None,
) -> list[Path]:
    """Write figures 3 to 9 and 11 (and the SUMO run's figure 10) of the default scenario to
    ``out``; ``progress(k, n, path)`` is called before the k-th of the n figures is made.

    The scenario is validated, and its figures' set-up computed, before the output folder is
    made: bad input leaves no folder behind (``out=None``: the ``--out`` default of the command).
    """
    sc = load_scenario(None, list(overrides))
    s = setup_from(sc)
    out = charts.out_dir(DEFAULT_OUT if out is None else out)
    n = len(PLANNER_FIGURES) + (1 if sumo else 0)
    tell = progress or (lambda k, n, path: None)
    written = []
    with style():
        for k, (number, make) in enumerate(PLANNER_FIGURES.items(), 1):
            tell(k, n, out / FILES[number])
            written.append(save(make(s), out / FILES[number]))
        if sumo:
            from runner.sim.simulation import run_scenario

            tell(n, n, out / SUMO_FILE)
            try:
                result = run_scenario(sc)
            except Exception as e:  # the planner figures stand; the run's failure is one line
                raise SumoRunFailed(" ".join(f"{type(e).__name__}: {e}".split())) from None
            written.append(save(fig_sumo_run(result, sc), out / SUMO_FILE))
    return written


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``lcsim figures``."""
    p = add_command(
        subparsers,
        "figures",
        main,
        help="the paper's figures 3 to 9 from the planner, a SUMO run against its plan, and the "
        "order study (PNG)",
        description=(
            "Regenerate the paper's figures 3 to 9 (accelerations, paths and displacements of "
            "the 5th-, 6th- and 7th-order trajectories) from lcplanner for the default scenario, "
            "and one figure of a real SUMO run of it: the executed trajectory over the planned "
            "one, with the neighbours' paths and the acceleration limits; fig. 11, the order "
            "study: the shortest feasible T per order, the peak f_a against T, and the "
            "clearance to an obstacle against a6."
        ),
        epilog="Example: lcsim figures --out results/figures",
    )
    p.add_argument("--out", type=out_path, default=DEFAULT_OUT, metavar="DIR",
                   help=f"output folder (default: {DEFAULT_OUT}/)")  # fmt: skip
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override one key of the default scenario (repeatable)")  # fmt: skip
    p.add_argument("--no-sumo", action="store_true", help="only the planner figures (no SUMO run)")
    p.add_argument("--quiet", action="store_true", help="print nothing on success (no progress)")
    return p


def main(args: argparse.Namespace) -> int:
    """Handler of ``lcsim figures``."""

    def progress(k: int, n: int, path: Path) -> None:
        # one line as each figure begins (the order study takes seconds): stderr, so that
        # stdout is the list of files written
        print(f"[{k}/{n}] {path.name}", file=sys.stderr, flush=True)

    try:
        written = write_figures(
            args.out, args.overrides, sumo=not args.no_sumo,
            progress=None if args.quiet else progress,
        )  # fmt: skip
        if not args.quiet:
            for path in written:
                print(path)
    except SumoRunFailed as e:
        sys.stderr.write(f"lcsim: error: the SUMO run of fig. 10 failed: {e}\n")
        return 1
    return 0


class SumoRunFailed(RuntimeError):
    """The SUMO run behind fig. 10 raised; its message is one line."""
