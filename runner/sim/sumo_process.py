"""SUMO's command line and its process: the options every run gives sumo or sumo-gui, where the
binary is, the traci backend's subprocess, and the errors of a start that failed. The simulation
itself is started and driven through :class:`runner.sim.sumo_adapter.SumoAdapter`, the one module
that talks to SUMO.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import IO


class SumoStartError(RuntimeError):
    """SUMO (as a traci subprocess) ended before it accepted the connection."""


class GuiUnavailable(SumoStartError):
    """sumo-gui could not start: no usable display."""


BACKENDS = ("libsumo", "traci")


@dataclasses.dataclass(frozen=True, slots=True)
class SumoOptions:
    """What :meth:`runner.sim.sumo_adapter.SumoAdapter.start` gives SUMO besides the network
    and route files (its keyword arguments).

    Parameters
    ----------
    step_length
        [s] simulation step.
    seed
        SUMO's random seed; the same seed gives the same run with either backend.
    backend
        ``"libsumo"`` (in-process, fast) or ``"traci"`` (a SUMO subprocess; needed for the GUI).
    gui
        Run ``sumo-gui`` (only with ``backend="traci"``).
    fcd_file
        If given, write floating car data (x, y, angle, speed, lane, posLat) of every
        vehicle to this file.
    ssm_vehicle
        Id of the vehicle (added later) whose SSM device is read with
        :meth:`~runner.sim.sumo_adapter.SumoAdapter.ssm_min_ttc`; given, the SSM measures are
        configured. The device itself comes from the vehicle's type (``<param
        key="has.ssm.device" value="true"/>``, as the route file's ``ego`` type has it), not
        from ``--device.ssm.explicit``: libsumo keeps the explicit ids of the first simulation
        of a process for all later ones.
    ssm_range
        [m] detection range of the SSM device.
    extra_args
        Further SUMO command line arguments, appended last.
    gui_quit_on_end
        With ``gui``: close the window when the run ends; False leaves it open
        (:meth:`~runner.sim.sumo_adapter.SumoAdapter.close` then returns without waiting for it).
    collision_check
        Let SUMO check for collisions (contact only: ``--collision.action warn
        --collision.mingap-factor 0``), read with
        :meth:`~runner.sim.sumo_adapter.SumoAdapter.collisions`. Off by default
        (``--collision.action none``): the check is about half of SUMO's step in this
        project's traffic, it changes nothing in the traffic (a "warn" collision only
        records), and the runner's own overlap check finds every contact SUMO finds and the
        ones across the lane line that SUMO misses (docs/sumo-probes.md).
    """

    step_length: float
    seed: int
    backend: str = "libsumo"
    gui: bool = False
    fcd_file: str | os.PathLike[str] | None = None
    ssm_vehicle: str | None = None
    ssm_range: float = 100.0
    extra_args: Sequence[str] = ()
    gui_quit_on_end: bool = True
    collision_check: bool = False

    def __post_init__(self) -> None:
        if self.backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {self.backend!r}")
        if self.gui and self.backend != "traci":
            raise ValueError("gui=True needs backend='traci' (the PyPI libsumo has no GUI)")
        if self.step_length <= 0.0:
            raise ValueError(f"step_length must be > 0 s, got {self.step_length}")

    def command_line(
        self, net_file: str | os.PathLike[str], route_file: str | os.PathLike[str]
    ) -> list[str]:
        """SUMO's command line on the network and route file with these options."""
        args = [
            _sumo_binary(self.gui),
            "--net-file", str(net_file),
            "--route-files", str(route_file),
            "--step-length", num(self.step_length),
            "--seed", str(int(self.seed)),
            "--time-to-teleport", "-1",
            "--no-step-log", "true",
            "--no-warnings", "true",
            "--duration-log.disable", "true",
        ]  # fmt: skip
        if self.collision_check:
            # contact only, recorded and kept: the default 'teleport' hides the moved ego's crashes
            args += ["--collision.action", "warn", "--collision.mingap-factor", "0"]
        else:
            args += ["--collision.action", "none"]
        if self.fcd_file is not None:
            args += [
                "--fcd-output", str(self.fcd_file),
                "--fcd-output.attributes", "x,y,angle,speed,lane,posLat",
            ]  # fmt: skip
        # every vehicle of the ego type has an SSM device; its report file is not wanted
        args += ["--device.ssm.file", os.devnull]
        if self.ssm_vehicle is not None:
            args += [
                "--device.ssm.measures", "TTC DRAC PET",
                "--device.ssm.range", num(self.ssm_range),
            ]  # fmt: skip
        if self.gui:
            # sumo-gui's own --delay is not applied to steps that traci asks for:
            # runner.views.gui paces the run itself
            args += ["--start", "true", "--window-size", "1000,700"]
            args += ["--quit-on-end", "true" if self.gui_quit_on_end else "false"]
        args += [str(a) for a in self.extra_args]
        return args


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


def num(x: float) -> str:
    """A float as SUMO is given it on a command line or in an attribute: exactly (``repr``)."""
    return repr(float(x))


def launch(args: list[str], port: int) -> tuple[subprocess.Popen, IO[bytes]]:
    """Start SUMO as a subprocess that waits for traci on ``port``; the process and the file
    that collects its stderr (the caller closes it).

    SUMO gets a session of its own, so that Ctrl-C in the terminal reaches only lcsim (which
    then ends SUMO itself) instead of killing SUMO in the middle of a traci message.
    """
    err = tempfile.TemporaryFile()
    proc = subprocess.Popen(
        [*args, "--remote-port", str(port)],
        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=err, start_new_session=True,
    )  # fmt: skip
    return proc, err


def start_failure(err: IO[bytes], error: Exception, gui: bool) -> SumoStartError:
    """The error of a SUMO subprocess that ended before it accepted the connection, with SUMO's
    own first line of complaint on ``err`` (its stderr), else ``error``'s."""
    err.seek(0)
    said = [ln.strip() for ln in err.read().decode(errors="replace").splitlines()]
    said = [ln for ln in said if ln and not ln.startswith("Fontconfig")]
    what = said[0] if said else f"{type(error).__name__}: {error}"
    if gui:
        return GuiUnavailable(f"sumo-gui could not start: {what}")
    return SumoStartError(f"SUMO could not start: {what}")


def kill(proc: subprocess.Popen) -> None:
    """End the SUMO subprocess at once and wait for it."""
    if proc.poll() is None:
        proc.kill()
    proc.wait()
