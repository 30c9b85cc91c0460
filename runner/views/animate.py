"""``lcsim animate RUN_DIR --out FILE.gif|FILE.mp4``: a bird's-eye animation of a finished run.

The camera follows the ego along the road (the road stays put across the frame): the road and its
lane markings, the ego coloured by the planner's phase, B and the target-lane pair labelled, every
background vehicle within the planner's sensing range, the current planned path ahead of the ego,
the neighbours' safety-critical areas as the planner sees them (computed by
:func:`lcplanner.clearance.safety_areas`, the planner's own rule), and a caption with time, phase,
speed, x'', y'' and the gaps.

It reads only the files ``lcsim run`` writes (``trace.csv``, ``neighbours.csv``,
``manoeuvres.csv``, ``scenario.toml``) and never touches SUMO. Frames are drawn with Pillow
(no matplotlib: a frame costs about a millisecond); a GIF is written by Pillow, an MP4 by the
ffmpeg that the ``imageio-ffmpeg`` package ships (``pip install 'lcsim[video]'``).

The lateral scale is stretched (``LATERAL_STRETCH``, said in the frame): at one scale a 7.2 m road
across a 230 m window is a thin line.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from lcplanner.behaviour import passing_lane
from lcplanner.clearance import safety_areas
from lcplanner.geometry import rectangle_corners, vehicle_center
from lcplanner.observation import (
    EgoState,
    Manoeuvre,
    Observation,
    Road,
    VehicleState,
)
from lcplanner.trajectory import LaneChangeTrajectory
from runner.config import ConfigError, Scenario, load_scenario
from runner.results import COEFF_WIDTH, add_command, check_out_file, out_path
from runner.road import LANE_WIDTH, N_LANES
from runner.sim.network import lane_center_y
from runner.views.charts import NEIGHBOUR, PHASE_COLOURS, PLAN
from runner.views.video import writer

BEHIND = 150.0  # [m] of road shown behind the ego's front (the sensing range)
AHEAD = 160.0  # [m] ... and ahead of it (the planned path of a change is about 150 m long)
LATERAL_STRETCH = 2.0  # y is drawn this many times larger than x
Y_SHOWN = 5.5  # [m] each side of the road's centre line
ACTING = ("change", "change_back", "abort")

ROAD = (178, 178, 178)
VERGE = (226, 236, 214)
MARKING = (255, 255, 255)
BACKGROUND_CAR = (250, 250, 250)
OUTLINE = (60, 60, 60)
AREA = (231, 76, 60)  # safety-critical areas, drawn translucent
AREA_ALPHA = 90
TEXT = (20, 20, 20)
COLLISION = (220, 0, 0)  # the collision's mark: the bodies' outlines and its caption
ROLE_COLOURS = {
    "B": NEIGHBOUR["lead"],
    "target_lead": NEIGHBOUR["target_lead"],
    "target_lag": NEIGHBOUR["target_lag"],
    "cut_in": "#ad494a",  # UN R157's actors ([cut_in], [cut_out]'s obstacle)
    "obstacle": "#e7ba52",
}
ROLE_LABELS = {
    "B": "B", "target_lead": "target lead", "target_lag": "target lag", "ego": "E",
    "cut_in": "cut-in", "obstacle": "obstacle",
}  # fmt: skip


def rgb(hex_colour: str) -> tuple[int, int, int]:
    """``"#rrggbb"`` as a 0..255 RGB tuple."""
    h = hex_colour.lstrip("#")
    return (int(h[0:2], 16), int(h[2:4], 16), int(h[4:6], 16))


@dataclasses.dataclass(frozen=True, slots=True)
class Camera:
    """World [m] to pixel mapping of one frame: x follows ``x_ego``, y is fixed to the road."""

    x_ego: float  # [m] the ego's front x at this frame
    width: int  # [px]
    height: int  # [px]
    top: int  # [px] height of the caption band above the road

    @property
    def sx(self) -> float:
        """[px/m] along the road."""
        return self.width / (BEHIND + AHEAD)

    @property
    def sy(self) -> float:
        """[px/m] across the road."""
        return self.sx * LATERAL_STRETCH

    def px(self, x: Any) -> Any:
        return (np.asarray(x, float) - (self.x_ego - BEHIND)) * self.sx

    def py(self, y: Any) -> Any:
        return self.top + (Y_SHOWN - np.asarray(y, float)) * self.sy

    def world(self, px: float, py: float) -> tuple[float, float]:
        """[m] the world point drawn at pixel ``(px, py)``."""
        return px / self.sx + self.x_ego - BEHIND, Y_SHOWN - (py - self.top) / self.sy


def font_px(width: int) -> int:
    """[px] caption font size for a frame width."""
    return max(9, round(width / 75))


def caption_px(width: int) -> int:
    """[px] height of the caption band (two lines) above the road."""
    return 2 * font_px(width) + 20


def frame_size(width: int) -> tuple[int, int]:
    """(width, height) [px] of the frames for a requested width (both multiples of 16, as video
    encoders want)."""
    w = max(16, int(round(width / 16.0)) * 16)
    sy = w / (BEHIND + AHEAD) * LATERAL_STRETCH
    h = int(math.ceil((caption_px(w) + 2 * Y_SHOWN * sy + font_px(w)) / 16.0)) * 16
    return w, h


# --- reading a run ------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Run:
    """A finished run as read from its folder."""

    scenario: Scenario
    trace: Any  # pandas DataFrame of trace.csv
    vehicles: dict[float, list[tuple]]  # run time -> rows of neighbours.csv (ego first)
    manoeuvres: list[tuple[float, str, Manoeuvre]]  # (decided at, phase, manoeuvre)
    # the vehicle the ego collided with (summary.csv's collision_with): the run ends at the
    # contact, its last trace row; "" for none
    collision: str = ""

    @property
    def end(self) -> float:
        """[s] run time of the last trace row."""
        return float(self.trace["time"].iloc[-1]) if len(self.trace) else 0.0


def read_run(run_dir: Path) -> Run:
    """Read ``lcsim run``'s files from ``run_dir``; a one-line ConfigError if one is missing."""
    import pandas as pd

    if run_dir.is_file():
        raise ConfigError(
            f"{run_dir}: is a file; RUN_DIR is the folder lcsim run --out wrote (lcsim sweep "
            "writes no trace to animate)",
            key="RUN_DIR",
        )
    if not run_dir.is_dir():
        raise ConfigError(f"{run_dir}: no such run folder", key="RUN_DIR")
    names = ("trace.csv", "neighbours.csv", "manoeuvres.csv", "scenario.toml")
    missing = [n for n in names if not (run_dir / n).is_file()]
    if missing:
        raise ConfigError(
            f"{run_dir}: no {', '.join(missing)} (written by lcsim run since the animate "
            "command exists: run it again)",
            key="RUN_DIR",
        )
    scenario = load_scenario(run_dir / "scenario.toml")
    try:
        trace = pd.read_csv(run_dir / "trace.csv", keep_default_na=True)
        nb = pd.read_csv(run_dir / "neighbours.csv", dtype={"id": str, "role": str})
        mn = pd.read_csv(run_dir / "manoeuvres.csv", dtype={"phase": str, "fallback": str})
    except (ValueError, OSError) as e:
        raise ConfigError(f"{run_dir}: unreadable result file ({e})", key="RUN_DIR") from None
    need = {"time", "x", "y", "speed", "phase", "lon_acc", "lat_acc", "gap_lead"}
    if not need <= set(trace.columns) or len(trace) == 0:
        raise ConfigError(f"{run_dir / 'trace.csv'}: not a trace of lcsim run", key="RUN_DIR")
    vehicles: dict[float, list[tuple]] = {}
    cols = ["time", "id", "role", "x", "y", "heading", "length", "width", "speed", "acc", "lane"]
    for row in nb[cols].itertuples(index=False, name=None):
        vehicles.setdefault(float(row[0]), []).append(row)
    manoeuvres = []
    for r in mn.to_dict("records"):
        lon = [r[f"lon_c{i}"] for i in range(COEFF_WIDTH) if not _nan(r[f"lon_c{i}"])]
        lat = [r[f"lat_c{i}"] for i in range(COEFF_WIDTH) if not _nan(r[f"lat_c{i}"])]
        traj = LaneChangeTrajectory.from_coefficients(lon, lat, float(r["duration"]))
        m = Manoeuvre(
            traj, float(r["t0"]), float(r["x0"]), float(r["y0"]), int(r["from_lane"]),
            int(r["to_lane"]),
        )  # fmt: skip
        manoeuvres.append((float(r["time"]), str(r["phase"]), m))
    collision = ""
    if (run_dir / "summary.csv").is_file():
        summary = pd.read_csv(run_dir / "summary.csv", dtype=str, keep_default_na=False)
        if len(summary) and summary["status"].iloc[0] == "collision":
            collision = str(summary["collision_with"].iloc[0]) or "?"
    return Run(scenario, trace, vehicles, manoeuvres, collision)


def _nan(v: Any) -> bool:
    return isinstance(v, float) and math.isnan(v)


# --- one frame ----------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, slots=True)
class Frame:
    """What one frame shows, in world terms (also what the tests check the pixels against)."""

    time: float  # [s] run time of the trace row drawn
    row: int  # index of that trace row
    ego: VehicleState
    others: tuple[tuple[VehicleState, str], ...]  # (state, role)
    manoeuvre: Manoeuvre | None  # the plan being driven, or None
    phase: str
    collision: str = ""  # the vehicle in contact with the ego in this frame (the run's last)


def frame_at(run: Run, i: int) -> Frame:
    """The frame of trace row ``i``."""
    tr = run.trace
    t = float(tr["time"].iloc[i])
    rows = run.vehicles.get(t, [])
    states = [(_state(r), str(r[2])) for r in rows]
    ego = next((s for s, role in states if role == "ego"), None)
    if ego is None:  # no neighbours row for this step: the ego from the trace
        ego = VehicleState(
            "ego", float(tr["x"].iloc[i]), float(tr["y"].iloc[i]), float(tr["speed"].iloc[i]),
            0.0, 5.0, 1.8, int(tr["lane"].iloc[i]),
        )  # fmt: skip
    others = tuple((s, role) for s, role in states if role != "ego")
    phase = str(tr["phase"].iloc[i])
    man = None
    if phase in ACTING:
        # the manoeuvre decided last before this row (a row shows the state after its step)
        for at, _, m in run.manoeuvres:
            if at < t - 1e-9:
                man = m
    last = i == len(tr) - 1 or i == -1
    return Frame(t, i, ego, others, man, phase, run.collision if last else "")


def _state(r: tuple) -> VehicleState:
    _, vid, _, x, y, heading, length, width, speed, acc, lane = r
    return VehicleState(
        str(vid), float(x), float(y), float(speed), float(acc), float(length), float(width),
        int(lane), float(heading),
    )  # fmt: skip


def areas_of(run: Run, fr: Frame) -> list[tuple[np.ndarray, str]]:
    """The neighbours' safety-critical areas as the planner sees them at this frame: corners
    ``(4, 2)`` [m] and the vehicle id, from :func:`lcplanner.clearance.safety_areas`."""
    params = run.scenario.planner
    home = run.scenario.ego.lane
    road = Road(lane_width=LANE_WIDTH, n_lanes=N_LANES, right_center=lane_center_y(0))
    e = fr.ego
    speed, lat_speed = e.speed, 0.0
    if fr.manoeuvre is not None:  # while acting the planner takes its state from the plan
        k = fr.manoeuvre.state_at(max(fr.time, fr.manoeuvre.t0))
        speed, lat_speed = k[2], k[3]
        dest = fr.manoeuvre.to_lane
    elif fr.phase == "keep_lane":
        passing = passing_lane(road, home)
        dest = e.lane if passing is None else passing
    elif fr.phase == "pass":
        dest = home
    else:
        dest = e.lane
    ego = EgoState(
        x=e.x, y=e.y, speed=speed, acc=e.acc, lat_speed=lat_speed, lat_acc=0.0, lat_jerk=0.0,
        length=e.length, width=e.width, lane=e.lane,
    )  # fmt: skip
    obs = Observation(
        time=fr.time, ego=ego, neighbours=tuple(s for s, _ in fr.others), road=road,
        target_speed=run.scenario.ego.target_speed, home_lane=home,
    )  # fmt: skip
    a = safety_areas(obs, dest, params)
    corners = rectangle_corners(a.center, a.heading, a.length, a.width)
    return [(corners[j], a.ids[j]) for j in range(len(a.ids))]


class Painter:
    """Draws frames of one size with Pillow."""

    def __init__(self, width: int) -> None:
        from PIL import ImageFont

        self.size = frame_size(width)
        self.font = ImageFont.load_default(size=font_px(self.size[0]))
        self.small = ImageFont.load_default(size=max(8, round(self.size[0] / 95)))

    def camera(self, fr: Frame) -> Camera:
        return Camera(fr.ego.x, *self.size, caption_px(self.size[0]))

    def draw(self, run: Run, fr: Frame):
        from PIL import Image, ImageDraw

        w, h = self.size
        cam = self.camera(fr)
        img = Image.new("RGB", (w, h), VERGE)
        d = ImageDraw.Draw(img)
        half = N_LANES * LANE_WIDTH / 2.0
        d.rectangle((0, cam.py(half), w, cam.py(-half)), fill=ROAD)
        x0 = cam.x_ego - BEHIND
        for yl in (-half, half):
            d.line((0, cam.py(yl), w, cam.py(yl)), fill=MARKING, width=2)
        # dashed lane lines fixed to the road (6 m dash, 12 m gap), so the road is seen to move
        for j in range(1, N_LANES):
            yl = -half + j * LANE_WIDTH
            start = math.floor(x0 / 18.0) * 18.0
            for xd in np.arange(start, x0 + BEHIND + AHEAD + 18.0, 18.0):
                d.line(
                    (cam.px(xd), cam.py(yl), cam.px(xd + 6.0), cam.py(yl)), fill=MARKING, width=2
                )
        # safety-critical areas, translucent, under the vehicles
        overlay = Image.new("RGBA", (w, h), (0, 0, 0, 0))
        od = ImageDraw.Draw(overlay)
        for corners, _ in areas_of(run, fr):
            od.polygon(_points(cam, corners), fill=(*AREA, AREA_ALPHA), outline=(*AREA, 200))
        img.paste(overlay, (0, 0), overlay)
        d = ImageDraw.Draw(img)
        # the planned path ahead of the ego: from now to the end of the manoeuvre
        m = fr.manoeuvre
        if m is not None and fr.time < m.t_end:
            t = np.append(np.arange(fr.time, m.t_end, 0.1), m.t_end)
            s = m.at(t)
            pts = list(zip(cam.px(s.x).tolist(), cam.py(s.y).tolist(), strict=True))
            if len(pts) > 1:
                d.line(pts, fill=rgb(PLAN), width=3)
        for v, role in fr.others:
            colour = rgb(ROLE_COLOURS[role]) if role in ROLE_COLOURS else BACKGROUND_CAR
            self._car(d, cam, v, colour)
            if role in ROLE_LABELS:
                self._label(d, cam, v, ROLE_LABELS[role])
        self._car(d, cam, fr.ego, rgb(PHASE_COLOURS.get(fr.phase, "#000000")))
        self._label(d, cam, fr.ego, "E")
        if fr.collision:
            for v in [fr.ego, *(v for v, _ in fr.others if v.id == fr.collision)]:
                centre = vehicle_center(v.x, v.y, v.heading, v.length)
                corners = rectangle_corners(centre, v.heading, v.length, v.width)
                d.polygon(_points(cam, corners), outline=COLLISION, width=3)
        self._caption(d, run, fr)
        return img

    def _car(self, d, cam: Camera, v: VehicleState, colour) -> None:
        centre = vehicle_center(v.x, v.y, v.heading, v.length)
        corners = rectangle_corners(centre, v.heading, v.length, v.width)
        d.polygon(_points(cam, corners), fill=colour, outline=OUTLINE)

    def _label(self, d, cam: Camera, v: VehicleState, text: str) -> None:
        x = float(cam.px(v.x - v.length / 2.0))
        y = float(cam.py(v.y + v.width / 2.0)) - 2
        d.text((x, y), text, fill=TEXT, font=self.small, anchor="md")

    def _caption(self, d, run: Run, fr: Frame) -> None:
        tr = run.trace.iloc[fr.row]
        gaps = "   ".join(
            f"{name} {_num(tr[col], '.1f')} m"
            for name, col in (
                ("lead", "gap_lead"),
                ("target lead", "gap_target_lead"),
                ("target lag", "gap_target_lag"),
            )
        )
        line1 = (
            f"t = {fr.time:6.2f} s    phase {fr.phase}    v = {_num(tr['speed'], '.1f')} m/s    "
            f"x'' = {_num(tr['lon_acc'], '+.2f')}   y'' = {_num(tr['lat_acc'], '+.2f')} m/s^2"
        )
        line2 = f"gaps: {gaps}"
        d.text((8, 6), line1, fill=TEXT, font=self.font)
        d.text((8, 6 + self.font.size + 6), line2, fill=TEXT, font=self.font)
        if fr.collision:
            d.text(
                (self.size[0] - 8, 12 + self.font.size), f"COLLISION with {fr.collision}",
                fill=COLLISION,
                font=self.font, anchor="ra",
            )  # fmt: skip
        note = (
            f"orange: planned path; red: safety-critical areas; lateral scale x{LATERAL_STRETCH:g}"
        )
        w, h = self.size
        d.text((w - 8, h - 4), note, fill=TEXT, font=self.small, anchor="rd")
        swatch_x = 8
        y = h - 4 - self.small.size
        for name, colour in PHASE_COLOURS.items():
            d.rectangle((swatch_x, y, swatch_x + 10, y + self.small.size - 2), fill=rgb(colour))
            d.text((swatch_x + 13, y - 1), name, fill=TEXT, font=self.small)
            swatch_x += 18 + int(d.textlength(name, font=self.small))


def _points(cam: Camera, corners: np.ndarray) -> list[tuple[float, float]]:
    return list(zip(cam.px(corners[:, 0]).tolist(), cam.py(corners[:, 1]).tolist(), strict=True))


def _num(v: Any, fmt: str) -> str:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return "-"
    return "-" if math.isnan(f) else format(f, fmt)


# --- the animation ------------------------------------------------------------------------------


def frame_rows(run: Run, fps: float, speed: float, start: float, end: float) -> np.ndarray:
    """Indices of the trace rows shown, one per frame: run time ``start + k speed / fps``."""
    times = run.trace["time"].to_numpy(float)
    n = int(math.floor((end - start) * fps / speed + 1e-9)) + 1
    want = start + np.arange(n) * speed / fps
    idx = np.clip(np.searchsorted(times, want - 1e-9), 0, times.size - 1)
    # the nearer of the two neighbouring rows
    prev = np.maximum(idx - 1, 0)
    nearer = np.abs(times[prev] - want) < np.abs(times[idx] - want)
    return np.where(nearer, prev, idx)


def animate(
    run_dir: Path | Run,
    out: Path,
    *,
    fps: float = 10.0,
    speed: float = 1.0,
    start: float | None = None,
    end: float | None = None,
    width: int = 960,
    progress: bool | None = None,
) -> int:
    """Write the animation of the run in ``run_dir`` to ``out`` (.gif or .mp4).

    Parameters
    ----------
    run_dir
        The folder ``lcsim run`` wrote, or the :class:`Run` read from it.
    fps
        Frames per second of the file.
    speed
        Speed-up: simulated seconds per second of the animation.
    start, end
        [s] run-time window (default: the whole run).
    width
        [px] frame width (rounded to a multiple of 16).
    progress
        Show a tqdm progress bar (None: only on a terminal).

    Returns
    -------
    int
        The number of frames written.
    """
    kind = out.suffix.lower()
    write = writer(kind, _colours())  # before any work: a missing extra fails at once
    run = run_dir if isinstance(run_dir, Run) else read_run(run_dir)
    # the run starts at t = 0; its trace's first row is the end of the first step, which the
    # frames before it show
    t_first = float(run.trace["time"].iloc[0])
    lo = t_first if start is None else start
    hi = run.end if end is None else end
    if not 0.0 <= lo <= run.end:
        raise ConfigError(f"--start {lo:g}: must be in [0, {run.end:g}] s (the run)", key="--start")
    if not lo < hi <= run.end + 1e-9:
        raise ConfigError(f"--end {hi:g}: must be in ({lo:g}, {run.end:g}] s", key="--end")
    rows = frame_rows(run, fps, speed, lo, hi)
    painter = Painter(width)
    from tqdm import tqdm

    frames = (painter.draw(run, frame_at(run, int(i))) for i in rows)
    bar = tqdm(
        frames, total=len(rows), unit="frame", desc="lcsim animate", disable=progress_off(progress)
    )
    write(out, bar, fps, painter.size)
    return len(rows)


def progress_off(progress: bool | None) -> bool | None:
    """tqdm's ``disable``: None lets tqdm show the bar only on a terminal."""
    return None if progress is None else not progress


def _colours() -> list[tuple[int, ...]]:
    """The colours a frame draws (a GIF's palette): the solid ones, the areas over road and
    verge."""
    solid: list[tuple[int, ...]] = [ROAD, VERGE, MARKING, BACKGROUND_CAR, OUTLINE, TEXT, rgb(PLAN)]
    solid += [rgb(c) for c in ROLE_COLOURS.values()] + [rgb(c) for c in PHASE_COLOURS.values()]
    a = AREA_ALPHA / 255.0
    for base in (ROAD, VERGE, MARKING, BACKGROUND_CAR, rgb(PLAN)):
        solid.append(tuple(round(b * (1 - a) + c * a) for b, c in zip(base, AREA, strict=True)))
    solid.append(tuple(round(b * 0.22 + c * 0.78) for b, c in zip(ROAD, AREA, strict=True)))
    return solid


# --- the command --------------------------------------------------------------------------------


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``lcsim animate``."""
    p = add_command(
        subparsers,
        "animate",
        main,
        help="a bird's-eye animation (GIF or MP4) of a finished lcsim run",
        description=(
            "Animate the run in RUN_DIR (the folder lcsim run wrote): the camera follows the "
            "ego, coloured by the planner's phase; B and the target-lane pair are labelled; the "
            "planned path and the neighbours' safety-critical areas are drawn; the caption gives "
            "time, phase, speed, x'', y'' and the gaps. GIF through Pillow; MP4 needs the video "
            "extra (pip install 'lcsim[video]')."
        ),
        epilog="Example: lcsim run --out out/ && lcsim animate out/ --out out/run.gif --speed 2",
    )
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="folder written by lcsim run")
    p.add_argument(
        "--out", type=out_path, required=True, metavar="FILE", help="FILE.gif or FILE.mp4"
    )
    p.add_argument("--fps", type=float, default=10.0, help="frames per second (default: 10)")
    p.add_argument(
        "--speed", type=float, default=1.0, help="speed-up: simulated s per s shown (default: 1)"
    )
    p.add_argument("--start", type=float, metavar="S", help="first run time shown [s]")
    p.add_argument("--end", type=float, metavar="S", help="last run time shown [s]")
    p.add_argument("--width", type=int, default=960, metavar="PX", help="frame width (default 960)")
    p.add_argument("--quiet", action="store_true", help="no progress bar, nothing printed")
    return p


def main(args: argparse.Namespace) -> int:
    """Handler of ``lcsim animate``."""
    if not 0.0 < args.fps <= 60.0:
        raise ConfigError(f"--fps {args.fps:g}: must be a number in (0, 60]", key="--fps")
    if not 0.0 < args.speed <= 100.0:
        raise ConfigError(f"--speed {args.speed:g}: must be a number in (0, 100]", key="--speed")
    if not 160 <= args.width <= 3840:
        raise ConfigError(f"--width {args.width}: must be an integer in [160, 3840]", key="--width")
    for name in ("start", "end"):
        v = getattr(args, name)
        if v is not None and not math.isfinite(v):
            raise ConfigError(f"--{name} {v}: must be a finite time in s", key=f"--{name}")
    out: Path = args.out
    writer(out.suffix.lower(), ())
    if out.is_dir():
        raise ConfigError(f"--out {out}: is a folder, not a file", key="--out")
    run = read_run(args.run_dir)  # bad input is refused before anything is made
    check_out_file(out)
    n = animate(
        run, out, fps=args.fps, speed=args.speed, start=args.start, end=args.end,
        width=args.width, progress=False if args.quiet else None,
    )  # fmt: skip
    if not args.quiet:
        print(f"wrote {out} ({n} frames, {args.fps:g} fps)")
    return 0
