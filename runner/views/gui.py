"""Watching a run in sumo-gui: the view follows the ego, its colour shows the planner's phase, the
current planned trajectory is drawn as a polygon, the run is paced near real time, and
screenshots can be saved every few steps.

The hooks only draw (colours, one polyline, the camera) and wait: they change nothing SUMO
simulates, so a run watched in sumo-gui gives the same trace as one without it. Everything goes
through :class:`runner.sim.sumo_adapter.SumoAdapter`.
"""

from __future__ import annotations

import dataclasses
import time as wallclock
from pathlib import Path
from typing import Any

import numpy as np

from runner.views.charts import NEIGHBOUR, PHASE_COLOURS

VIEW_WIDTH = 160.0  # [m] of road across the view: the cars readable, the plan ahead in sight
PLAN_LINE = "lcsim_plan"  # polygon id of the planned trajectory
PLAN_RGBA = (255, 127, 14, 255)  # runner.views.charts.PLAN
PLAN_DT = 0.1  # [s] sampling of the drawn trajectory


def rgba(hex_colour: str) -> tuple[int, int, int, int]:
    """``"#rrggbb"`` as a 0..255 RGBA tuple."""
    h = hex_colour.lstrip("#")
    return (int(h[0:2], 16), int(h[2:4], 16), int(h[4:6], 16), 255)


@dataclasses.dataclass
class GuiView:
    """Options and state of the sumo-gui view of one run.

    Parameters
    ----------
    delay
        [ms] least wall time of one simulation step while the run is shown (None: the step
        length, i.e. real time). sumo-gui's own ``--delay`` does not act on steps that traci
        asks for, so the run is paced here. The warm-up before the actors are placed is not
        paced.
    screenshots
        Folder for PNG screenshots of the view (None: none), one every ``screenshot_every``
        steps, named after the step they show (``step_000020.png``: after 20 steps of the run).
    screenshot_every
        Steps between screenshots.
    quit_on_end
        Close the window when the run ends; False leaves it open for the user to close.
    """

    delay: float | None = None
    screenshots: Path | None = None
    screenshot_every: int = 20
    quit_on_end: bool = False
    _phase: str = dataclasses.field(default="", init=False)
    _drawn: Any = dataclasses.field(default=None, init=False)  # the manoeuvre drawn
    _steps: int = dataclasses.field(default=0, init=False)
    _due: float = dataclasses.field(default=0.0, init=False)
    shots: list[Path] = dataclasses.field(default_factory=list, init=False)

    def start(self, loop: Any) -> None:
        """After the actors are placed: follow the ego, colour the named actors."""
        from runner.sim.actors import EGO_ID

        sim = loop.sim
        sim.gui_schema("real world")
        sim.gui_follow(EGO_ID, VIEW_WIDTH)
        on_road = {v.id for v in loop.neighbours}
        for vid, colour in NEIGHBOUR.items():
            if vid in on_road:
                sim.set_colour(vid, rgba(colour))
        if self.screenshots is not None:
            self.screenshots.mkdir(parents=True, exist_ok=True)
        self._show(loop)
        self._due = wallclock.perf_counter()

    def update(self, loop: Any) -> None:
        """After every step of the run."""
        self._steps += 1
        self._show(loop)
        step_s = (loop.dt * 1000.0 if self.delay is None else self.delay) / 1000.0
        self._due += step_s
        wait = self._due - wallclock.perf_counter()
        if wait > 0:
            wallclock.sleep(wait)
        else:  # behind (slow machine): do not try to catch up
            self._due = wallclock.perf_counter()

    def _show(self, loop: Any) -> None:
        from runner.sim.actors import EGO_ID

        sim = loop.sim
        phase = loop.state.phase.value
        if phase != self._phase:
            sim.set_colour(EGO_ID, rgba(PHASE_COLOURS[phase]))
            self._phase = phase
        m = loop.state.manoeuvre
        if m is not self._drawn:
            if m is None:
                sim.remove_line(PLAN_LINE)
            else:
                t = np.append(np.arange(m.t0, m.t_end, PLAN_DT), m.t_end)
                s = m.at(t)
                sim.draw_line(PLAN_LINE, list(zip(s.x, s.y, strict=True)), PLAN_RGBA)
            self._drawn = m
        nxt = self._steps + 1
        if self.screenshots is not None and nxt % self.screenshot_every == 0:
            # SUMO draws it at the end of the next step: it shows the state after that step
            shot = self.screenshots / f"step_{nxt:06d}.png"
            sim.screenshot(shot)
            self.shots.append(shot)
