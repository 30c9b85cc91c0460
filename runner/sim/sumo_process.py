"""SUMO's command line: the arguments every run gives sumo or sumo-gui, and where the binary is,
and the errors of a start that failed. The simulation itself is started and driven through
:class:`runner.sim.sumo_adapter.SumoAdapter`, the one module that talks to SUMO.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path


class SumoStartError(RuntimeError):
    """SUMO (as a traci subprocess) ended before it accepted the connection."""


class GuiUnavailable(SumoStartError):
    """sumo-gui could not start: no usable display."""


def _sumo_binary(gui: bool) -> str:
    name = "sumo-gui" if gui else "sumo"
    try:
        import sumo

        candidate = Path(sumo.SUMO_HOME) / "bin" / name
        if candidate.is_file():
            return str(candidate)
    except ImportError:
        pass
    return name


def _num(x: float) -> str:
    return repr(float(x))


def command_line(
    net_file: str | os.PathLike[str],
    route_file: str | os.PathLike[str],
    *,
    step_length: float,
    seed: int,
    gui: bool = False,
    fcd_file: str | os.PathLike[str] | None = None,
    ssm_vehicle: str | None = None,
    ssm_range: float = 100.0,
    extra_args: Sequence[str] = (),
    gui_quit_on_end: bool = True,
    collision_check: bool = False,
) -> list[str]:
    """SUMO's command line for :meth:`runner.sim.sumo_adapter.SumoAdapter.start` (whose
    parameters these are)."""
    args = [
        _sumo_binary(gui),
        "--net-file", str(net_file),
        "--route-files", str(route_file),
        "--step-length", _num(step_length),
        "--seed", str(int(seed)),
        "--time-to-teleport", "-1",
        "--no-step-log", "true",
        "--no-warnings", "true",
        "--duration-log.disable", "true",
    ]  # fmt: skip
    if collision_check:
        # contact only, recorded and kept: the default 'teleport' hides the moved ego's crashes
        args += ["--collision.action", "warn", "--collision.mingap-factor", "0"]
    else:
        args += ["--collision.action", "none"]
    if fcd_file is not None:
        args += [
            "--fcd-output", str(fcd_file),
            "--fcd-output.attributes", "x,y,angle,speed,lane,posLat",
        ]  # fmt: skip
    # every vehicle of the ego type has an SSM device; its report file is not wanted
    args += ["--device.ssm.file", os.devnull]
    if ssm_vehicle is not None:
        args += [
            "--device.ssm.measures", "TTC DRAC PET",
            "--device.ssm.range", _num(ssm_range),
        ]  # fmt: skip
    if gui:
        # sumo-gui's own --delay is not applied to steps that traci asks for: runner.views.gui
        # paces the run itself
        args += ["--start", "true", "--window-size", "1000,700"]
        args += ["--quit-on-end", "true" if gui_quit_on_end else "false"]
    args += [str(a) for a in extra_args]
    return args
