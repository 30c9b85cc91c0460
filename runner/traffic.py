"""The per-run SUMO route file: vehicle types, the one route and the background flows.

The ego, the lead car B and the target-lane actors are not in this file: the adapter adds them
with ``SumoAdapter.add_vehicle`` at exact positions once the background has warmed up. Their
types are here so that the route file is the one place where vehicle dimensions and dynamics are
written.

Background vehicles arrive as a Poisson process on each lane (one ``<flow>`` per lane with
``period="exp(rate)"``), depart at the start of the edge at their desired speed, and draw their
desired speed from a normal distribution clipped at two standard deviations (``speedFactor`` of
the lane limit).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from xml.sax.saxutils import quoteattr

from .network import EDGE_ID, N_LANES, ROUTE_ID, SPEED_LIMIT

EGO_TYPE = "ego"
LEAD_TYPE = "lead"
ACTOR_TYPE = "actor"
BACKGROUND_TYPE = "background"

VEHICLE_LENGTH = 5.0  # [m] every type (SUMO's passenger default)
VEHICLE_WIDTH = 1.8  # [m] every type
# The controlled types may drive up to this speed; their desired speed is set per vehicle with
# SumoAdapter.set_max_speed, on top of speedFactor 2 that lifts the lane limit out of the way.
CONTROLLED_MAX_SPEED = 70.0  # [m/s]
CONTROLLED_SPEED_FACTOR = 2.0
MIN_SPEED_FACTOR = 0.1  # lower clip of the background's speedFactor distribution


def _num(x: float) -> str:
    """Fixed text for a float: the same number always gives the same characters."""
    text = f"{float(x):.6f}".rstrip("0").rstrip(".")
    return "0" if text in ("", "-0") else text


def _vtype(type_id: str, params: dict[str, str] | None = None, /, **attrs: str) -> str:
    body = " ".join(f"{k}={quoteattr(v)}" for k, v in attrs.items())
    if not params:
        return f'    <vType id="{type_id}" {body}/>'
    inner = "".join(
        f"\n        <param key={quoteattr(k)} value={quoteattr(v)}/>" for k, v in params.items()
    )
    return f'    <vType id="{type_id}" {body}>{inner}\n    </vType>'


def background_speed_factor(speed_mean: float, speed_dev: float) -> str:
    """SUMO distribution text of the background's speedFactor.

    Parameters
    ----------
    speed_mean
        [m/s] mean desired speed of the background traffic.
    speed_dev
        [-] standard deviation of the desired speed relative to ``speed_mean``.

    Returns
    -------
    str
        ``normc(mean, dev, lo, hi)`` of the factor on the lane limit, clipped at two standard
        deviations.
    """
    if speed_mean <= 0.0:
        raise ValueError(f"speed_mean must be > 0 m/s, got {speed_mean}")
    if not 0.0 <= speed_dev < 1.0:
        raise ValueError(f"speed_dev must be in [0, 1), got {speed_dev}")
    mean = speed_mean / SPEED_LIMIT
    dev = speed_dev * mean
    lo = max(MIN_SPEED_FACTOR, mean - 2.0 * dev)
    hi = mean + 2.0 * dev
    return f"normc({_num(mean)},{_num(dev)},{_num(lo)},{_num(hi)})"


def write_routes(
    path: str | os.PathLike[str],
    *,
    flow_per_lane: float | Sequence[float],
    speed_mean: float = 30.0,
    speed_dev: float = 0.1,
    end_time: float,
    begin_time: float = 0.0,
    sigma: float = 0.5,
    ego_accel: float = 2.6,
    ego_decel: float = 4.5,
    ego_lc_model: str = "LC2013",
) -> Path:
    """Write the route file of one run.

    Parameters
    ----------
    path
        File to write (overwritten).
    flow_per_lane
        [veh/h] background demand per lane: one number for every lane, or one per lane
        (index 0 = right lane). 0 writes no flow for that lane.
    speed_mean
        [m/s] mean desired speed of the background.
    speed_dev
        [-] standard deviation of the background's desired speed relative to ``speed_mean``.
    end_time
        [s] the flows stop departing at this simulation time.
    begin_time
        [s] the flows start departing at this simulation time.
    sigma
        [-] Krauss driver imperfection of the background (0 = perfect driver).
    ego_accel, ego_decel
        [m/s^2] the ego's acceleration and comfortable deceleration when SUMO drives it (the
        planner's a_max and -a_min, so that car following keeps the same limits).
    ego_lc_model
        SUMO's lane-change model of the ego: ``"LC2013"`` or ``"SL2015"`` (the latter needs
        SUMO's sublane model, ``--lateral-resolution``).

    Returns
    -------
    Path
        ``path``. The text depends only on the arguments.
    """
    if isinstance(flow_per_lane, int | float):
        flows = [float(flow_per_lane)] * N_LANES
    else:
        flows = [float(f) for f in flow_per_lane]
    if len(flows) != N_LANES:
        raise ValueError(f"flow_per_lane needs {N_LANES} values, got {len(flows)}")
    if any(f < 0.0 for f in flows):
        raise ValueError(f"flow_per_lane must be >= 0 veh/h, got {flows}")
    if end_time <= begin_time:
        raise ValueError(f"end_time ({end_time}) must be after begin_time ({begin_time})")
    if not 0.0 <= sigma <= 1.0:
        raise ValueError(f"sigma must be in [0, 1], got {sigma}")
    if ego_lc_model not in ("LC2013", "SL2015"):
        raise ValueError(f"ego_lc_model must be 'LC2013' or 'SL2015', got {ego_lc_model!r}")
    if ego_accel <= 0.0 or ego_decel <= 0.0:
        raise ValueError(f"ego_accel and ego_decel must be > 0, got {ego_accel}, {ego_decel}")

    size = {"length": _num(VEHICLE_LENGTH), "width": _num(VEHICLE_WIDTH)}
    controlled = {
        **size,
        "vClass": "passenger",
        "maxSpeed": _num(CONTROLLED_MAX_SPEED),
        "speedFactor": _num(CONTROLLED_SPEED_FACTOR),
        "sigma": "0",
    }
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        "<!-- written by runner.traffic.write_routes -->",
        '<routes xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" '
        'xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/routes_file.xsd">',
        # IDM: its acceleration is continuous in the state, so the hand-over from a trajectory
        # back to car following does not jump in acceleration (Krauss switches to full accel).
        # The SSM device comes with the type: libsumo keeps --device.ssm.explicit of the first
        # simulation of a process for every later one (docs/sumo-probes.md).
        _vtype(
            EGO_TYPE,
            {"has.ssm.device": "true"},
            **controlled,
            carFollowModel="IDM",
            accel=_num(ego_accel),
            decel=_num(ego_decel),
            laneChangeModel=ego_lc_model,
        ),
        _vtype(LEAD_TYPE, **controlled),
        # scripted target-lane actors may accelerate as hard as the scenario asks (up to the
        # 5 m/s^2 that target.lag_accel allows); SUMO's default 2.6 m/s^2 would cap them
        _vtype(ACTOR_TYPE, **controlled, accel="5"),
        _vtype(
            BACKGROUND_TYPE,
            **size,
            vClass="passenger",
            speedFactor=background_speed_factor(speed_mean, speed_dev),
            sigma=_num(sigma),
        ),
        f'    <route id="{ROUTE_ID}" edges="{EDGE_ID}"/>',
    ]
    for lane, rate in enumerate(flows):
        if rate == 0.0:
            continue
        lines.append(
            f'    <flow id="bg{lane}" type="{BACKGROUND_TYPE}" route="{ROUTE_ID}" '
            f'begin="{_num(begin_time)}" end="{_num(end_time)}" '
            f'period="exp({_num(rate / 3600.0)})" departLane="{lane}" departPos="base" '
            f'departSpeed="desired"/>'
        )
    lines.append("</routes>")
    out = Path(path)
    out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return out
