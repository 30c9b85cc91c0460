"""Clearance of ego paths from the neighbours' safety-critical areas (docs/planner.md, rules 5, 6).

The neighbours within sensing range as arrays and their predicted motion (:class:`Traffic`), the
sampled ego paths of candidates (:class:`EgoPath`), the signed separations of the ego's body from
the neighbours' grown rectangles (:func:`min_clearance`) and from their bodies
(:func:`first_contact`), and the per-step re-check of a manoeuvre being driven (:func:`profile`,
:func:`nobody_near`, :func:`remaining_clearance`).
"""

from __future__ import annotations

import bisect
import dataclasses
import math

import numpy as np
from numpy.typing import NDArray

from .geometry import sat_separation
from .kinematics import brake_to_stop, brake_to_stop_at
from .observation import EgoState, Manoeuvre, Observation, Profile, Road, VehicleState
from .params import PlannerParams

FloatArray = NDArray[np.float64]


EPS = 1e-9  # [s] and [m]: tolerance of time and position comparisons


@dataclasses.dataclass(frozen=True, slots=True)
class Traffic:
    """The neighbours within sensing range as arrays (one entry per vehicle)."""

    ids: tuple[str, ...]
    x: FloatArray  # [m] front bumper
    y: FloatArray
    v: FloatArray
    a: FloatArray
    length: FloatArray
    width: FloatArray
    heading: FloatArray
    lane: NDArray[np.int_]
    # ahead of the ego's front and braking: predicted braking whatever the prediction mode
    braking: NDArray[np.bool_] = dataclasses.field(default_factory=lambda: np.zeros(0, bool))
    # [m/s] lateral speed (a lane change under way) and [m] the y it is heading for, the
    # centre of the lane it moves into (predict_y)
    v_lat: FloatArray = dataclasses.field(default_factory=lambda: np.zeros(0))
    y_dest: FloatArray = dataclasses.field(default_factory=lambda: np.zeros(0))

    @staticmethod
    def of(obs: Observation, params: PlannerParams) -> Traffic:
        ex = obs.ego.x
        seen = [v for v in obs.neighbours if abs(v.x - ex) <= params.sensing_range]
        cols = (
            list(
                zip(
                    *((v.x, v.y, v.speed, v.acc, v.length, v.width, v.heading) for v in seen),
                    strict=True,
                )
            )
            or [()] * 7
        )
        x, y, speed, acc, length, width, heading = (np.asarray(c, dtype=float) for c in cols)
        lane = np.asarray([v.lane for v in seen], dtype=int)
        braking = np.asarray([v.x > ex and v.acc < 0.0 for v in seen], dtype=bool)
        v_lat = np.asarray([v.lat_speed for v in seen], dtype=float)
        goals = [_lateral_goal(obs.road, v, float(vl)) for v, vl in zip(seen, v_lat, strict=True)]
        y_dest = np.asarray(goals, dtype=float)
        return Traffic(
            tuple(v.id for v in seen), x, y, speed, acc, length, width, heading, lane, braking,
            v_lat.astype(float), y_dest.astype(float).reshape(len(seen)),
        )  # fmt: skip

    def predict_y(self, tau: FloatArray) -> FloatArray:
        """y ``(n, m)`` at times ``tau`` from now: a vehicle moving sideways (a lane change under
        way: SUMO's ``--lanechange.duration`` moves it at a constant lateral speed) keeps that
        speed until it reaches the centre of the lane it moves into, every other one keeps its
        y. Kept fixed, a car changing out of a lane was seen straddling the lane line for the
        whole horizon (the third set's draw 85 on the pre-filled road: the ego's braking back in
        its lane was taken to be reached from behind by a car that had long left that lane)."""
        y = self.y[:, None]
        if self.v_lat.size != self.y.size or not self.v_lat.any():
            return np.broadcast_to(y, (self.y.size, tau.size))
        moved = self.v_lat[:, None] * tau[None, :]
        room = (self.y_dest - self.y)[:, None]  # same sign as v_lat where it moves
        return y + np.where(np.abs(moved) < np.abs(room), moved, room)

    def predict(self, tau: FloatArray, mode: str) -> tuple[FloatArray, FloatArray]:
        """Front x and speed ``(n, m)`` at times ``tau`` from now.

        ``"cv"``: constant speed, except for a vehicle ahead of the ego that is braking
        (``braking``), predicted at its constant deceleration until it stops, as in ``"ca"``
        (a leader that brakes must be predicted as braking: issue 9).
        """
        v = self.v[:, None]
        t = tau[None, :]
        brakes = self.braking.size == self.v.size and bool(self.braking.any())
        if mode == "cv" and not brakes:
            return self.x[:, None] + v * t, np.broadcast_to(v, (v.shape[0], t.shape[1]))
        a = (self.a if mode != "cv" else np.where(self.braking, self.a, 0.0))[:, None]
        return brake_to_stop(self.x[:, None], v, a, t)  # stop at zero speed when braking


_LATERAL_MOVING = 0.05  # [m/s] below this lateral speed a vehicle is taken to keep its y


def _lateral_goal(road: Road, v: VehicleState, v_lat: float) -> float:
    """[m] the y a vehicle moving sideways at ``v_lat`` is heading for: the centre of its lane
    if it moves towards it, else of the next lane that way (the road's edge lanes at most)."""
    if abs(v_lat) < _LATERAL_MOVING:
        return v.y
    centre = road.center(v.lane)
    if (centre - v.y) * v_lat > 0.0:
        return centre
    step = 1 if v_lat > 0.0 else -1
    lane = min(max(v.lane + step, 0), road.n_lanes - 1)
    return road.center(lane) if lane != v.lane else centre


@dataclasses.dataclass(frozen=True, slots=True)
class EgoPath:
    """Ego kinematics of k candidates at m times ``tau`` from now (world frame)."""

    tau: FloatArray  # (m,)
    x: FloatArray  # (k, m) front bumper
    y: FloatArray
    vx: FloatArray
    vy: FloatArray
    valid: NDArray[np.bool_]  # (k, m) inside the candidate's duration


def min_clearance(
    path: EgoPath, traffic: Traffic, ego: EgoState, dest_lane: int, params: PlannerParams
) -> tuple[FloatArray, NDArray[np.int_], NDArray[np.int_]]:
    """Smallest signed separation [m] of each candidate from every safety-critical area.

    Parameters
    ----------
    path
        The k candidates' sampled paths.
    traffic
        The neighbours and their prediction.
    ego
        The ego now (its body's length and width, its rear).
    dest_lane
        The lane the candidates drive to: a vehicle behind the ego in any other lane gets no
        front growth.
    params
        Safety distance, time gap, lateral margin and prediction mode.

    Returns
    -------
    tuple
        ``(k,)`` minimum separations (inf when nothing is near) and the neighbour and time
        indices where each is reached.
    """
    k, m = path.x.shape
    out = _separations(path, traffic, ego, dest_lane, params, bare=False)
    if out is None:
        return np.full(k, np.inf), np.zeros(k, int), np.zeros(k, int)
    sep, idx = out
    flat = sep.reshape(k, -1)
    arg = flat.argmin(axis=1)
    best = flat[np.arange(k), arg]
    return best, idx[arg // m], arg % m


def first_contact(
    path: EgoPath, traffic: Traffic, ego: EgoState, dest_lane: int, params: PlannerParams
) -> FloatArray:
    """[s] for each candidate, the first time its body touches a neighbour's body (inf: never).

    Parameters as for :func:`min_clearance`; the bodies are not grown.
    """
    k, m = path.x.shape
    out = _separations(path, traffic, ego, dest_lane, params, bare=True)
    if out is None:
        return np.full(k, np.inf)
    hit = out[0].min(axis=1) <= 0.0  # (k, m)
    return np.where(hit.any(axis=1), path.tau[hit.argmax(axis=1)], np.inf)


def body_gap(
    path: EgoPath, traffic: Traffic, ego: EgoState, dest_lane: int, params: PlannerParams
) -> FloatArray:
    """[m] for each candidate, the smallest signed separation of its body from the neighbours'
    bodies (not grown; <= 0: contact; inf: nobody can come near).

    Parameters as for :func:`min_clearance`.
    """
    k, _ = path.x.shape
    out = _separations(path, traffic, ego, dest_lane, params, bare=True)
    if out is None:
        return np.full(k, np.inf)
    return out[0].min(axis=(1, 2))


def danger(
    path: EgoPath, traffic: Traffic, ego: EgoState, dest_lane: int, params: PlannerParams
) -> tuple[FloatArray, FloatArray]:
    """Ranking keys of candidates in a conflict: (first body contact time, area clearance).

    A later body contact (inf: none predicted) is better; between equals, the larger clearance.
    Parameters as for :func:`min_clearance`; returns two ``(k,)`` arrays, [s] and [m].
    """
    sep, _, _ = min_clearance(path, traffic, ego, dest_lane, params)
    return first_contact(path, traffic, ego, dest_lane, params), sep


def _separations(
    path: EgoPath,
    traffic: Traffic,
    ego: EgoState,
    dest_lane: int,
    params: PlannerParams,
    bare: bool,
) -> tuple[FloatArray, NDArray[np.int_]] | None:
    """Signed separations ``(k, n', m)`` from the areas (or, ``bare``, the bodies) of the
    neighbours that can come near, with their indices; ``None`` when none can."""
    k, m = path.x.shape
    n = len(traffic.ids)
    if n == 0:
        return None
    xf, vn = traffic.predict(path.tau, params.prediction)  # (n, m)
    ds, tg = (0.0, 0.0) if bare else (params.safety_distance, params.min_time_gap)
    # prune neighbours whose grown area cannot reach the ego's longitudinal envelope
    ve_hi = np.where(path.valid, path.vx, -np.inf).max(axis=0)
    ve_lo = np.where(path.valid, path.vx, np.inf).min(axis=0)
    ex_hi = np.where(path.valid, path.x, -np.inf).max(axis=0)
    ex_lo = np.where(path.valid, path.x, np.inf).min(axis=0) - ego.length
    rear_hi = ds + tg * np.maximum(ve_hi[None, :] - vn, 0.0)
    front_hi = ds + tg * np.maximum(vn - ve_lo[None, :], 0.0)
    n_rear = xf - traffic.length[:, None] - rear_hi
    n_front = xf + front_hi
    near = ((n_rear <= ex_hi[None, :] + 1.0) & (n_front >= ex_lo[None, :] - 1.0)).any(axis=1)
    idx = np.flatnonzero(near)
    if idx.size == 0:
        return None
    xf, vn = xf[idx], vn[idx]  # (n', m)
    ln = traffic.length[idx][:, None]
    wn = traffic.width[idx][:, None]
    hn = traffic.heading[idx][:, None]
    exempt = _exempt(traffic.lane[idx], traffic.x[idx], ego, dest_lane)[:, None]
    ve = path.vx[:, None, :]  # (k, 1, m)
    margin = 0.0 if bare else params.lateral_margin
    ncx, ncy, nlen, nwid = _grown(
        xf, traffic.predict_y(path.tau)[idx], vn, ln, wn, hn, ve, exempt, ds, tg, margin
    )
    he = np.arctan2(path.vy, path.vx)  # (k, m)
    half = 0.5 * ego.length
    ecx = path.x - half * np.cos(he)
    ecy = path.y - half * np.sin(he)
    sep = sat_separation(
        np.stack((ecx, ecy), axis=-1)[:, None],
        he[:, None],
        ego.length,
        ego.width,
        np.stack(np.broadcast_arrays(ncx, ncy), axis=-1),
        hn,
        nlen,
        nwid,
    )  # (k, n', m)
    return np.where(path.valid[:, None, :], sep, np.inf), idx


def _exempt(lane: NDArray[np.int_], x: FloatArray, ego: EgoState, dest_lane: int) -> NDArray:
    """A vehicle behind the ego in a lane the ego is leaving: no front growth (its duty)."""
    return (lane != dest_lane) & (x <= ego.rear)


def _grown(
    xf: FloatArray,
    y: FloatArray,
    vn: FloatArray,
    ln: FloatArray,
    wn: FloatArray,
    hn: FloatArray,
    ve: float | FloatArray,
    exempt: NDArray[np.bool_],
    ds: float,
    tg: float,
    margin: float,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Centre x, y, length and width of the neighbours' safety-critical areas (rule 5): each
    body grown at its rear by ``ds + tg max(ve - vn, 0)``, at its front (unless ``exempt``) by
    ``ds + tg max(vn - ve, 0)`` and by ``margin`` each side; everything broadcasts."""
    m_rear = ds + tg * np.maximum(ve - vn, 0.0)
    m_front = np.where(exempt, 0.0, ds + tg * np.maximum(vn - ve, 0.0))
    cos_n, sin_n = np.cos(hn), np.sin(hn)
    # centre of the grown rectangle: body centre shifted by half the difference of the growths
    shift = 0.5 * (m_front - m_rear) - 0.5 * ln
    ncx = xf + shift * cos_n
    ncy = y + shift * sin_n
    nlen = ln + m_rear + m_front
    nwid = wn + 2 * margin
    return ncx, ncy, nlen, nwid


@dataclasses.dataclass(frozen=True, slots=True)
class SafetyAreas:
    """The neighbours' safety-critical areas at one instant: oriented rectangles, one each."""

    ids: tuple[str, ...]
    center: FloatArray  # (n, 2) [m]
    heading: FloatArray  # (n,) [rad]
    length: FloatArray  # (n,) [m]
    width: FloatArray  # (n,) [m]


def safety_areas(obs: Observation, dest_lane: int, params: PlannerParams) -> SafetyAreas:
    """The safety-critical areas of the neighbours within sensing range as the clearance check
    grows them now, for an ego at ``obs.ego.speed`` driving to ``dest_lane`` (for drawing:
    ``lcsim animate``). The same rule as :func:`min_clearance` at time offset 0.

    Parameters
    ----------
    obs
        The ego and its neighbours.
    dest_lane
        The lane the ego drives to (a vehicle behind it in another lane gets no front growth).
    params
        Safety distance, time gap, lateral margin, sensing range.
    """
    tr = Traffic.of(obs, params)
    ego = obs.ego
    exempt = _exempt(tr.lane, tr.x, ego, dest_lane)
    cx, cy, ln, wd = _grown(
        tr.x, tr.y, tr.v, tr.length, tr.width, tr.heading, ego.speed, exempt,
        params.safety_distance, params.min_time_gap, params.lateral_margin,
    )  # fmt: skip
    center = np.stack((cx, cy), axis=-1).reshape(len(tr.ids), 2)
    return SafetyAreas(tr.ids, center, tr.heading, np.asarray(ln, float), np.asarray(wd, float))


def clear_text(sep: float) -> str:
    """``sep`` [m], a minimum clearance, for a reason: ``"nobody near"`` when it is inf."""
    return "nobody near" if math.isinf(sep) else f"min clearance {sep:.1f} m"


def reach_text(traffic: Traffic, i: int, t: float) -> str:
    """Which neighbour's (index ``i`` in ``traffic``) area is reached ``t`` [s] from now."""
    return f"the safety area of {traffic.ids[i]!r} reached at +{t:.1f} s"


def profile(man: Manoeuvre, dt: float) -> Profile:
    """The manoeuvre sampled every ``dt`` [s] (see :class:`Profile`; the planner keeps it).

    Returns
    -------
    Profile
        Samples at ``t0 + k dt`` and at ``t_end`` (simulation times).
    """
    t = np.append(man.t0 + np.arange(0.0, man.trajectory.duration, dt), man.t_end)
    s = man.at(t)
    return Profile(
        man,
        dt,
        t,
        s.x,
        s.y,
        s.vx,
        s.vy,
        tuple(t.tolist()),
        tuple(np.maximum.accumulate(s.vx[::-1])[::-1].tolist()),
        tuple(np.minimum.accumulate(s.vx[::-1])[::-1].tolist()),
        float(s.x[-1]),
        float(s.vx[-1]),
        float(man.trajectory.lon(man.trajectory.duration, 2)),
    )


def nobody_near(obs: Observation, man: Manoeuvre, prof: Profile, params: PlannerParams) -> bool:
    """True when no neighbour's safety-critical area can come within 1 m of the ego's body
    along the road during the rest of ``man`` (plain floats; constant-speed prediction only,
    a braking vehicle ahead at its constant deceleration until it stops).

    Conservative: the ego's x is bounded by its extreme speeds over the rest, each neighbour's
    growth by the largest speed difference. Anything it cannot rule out goes to the exact check.
    """
    if params.prediction != "cv":
        return False
    ego = obs.ego
    rem = man.t_end - obs.time
    k = min(bisect.bisect_right(prof.times, obs.time), len(prof.times) - 1)
    v_hi = max(ego.speed, prof.vx_max[k])
    v_lo = min(ego.speed, prof.vx_min[k])
    ds, tg, rng = params.safety_distance, params.min_time_gap, params.sensing_range
    front, rear = ego.x, ego.rear
    for v in obs.neighbours:
        x, speed, acc = v.x, v.speed, v.acc
        if abs(x - front) > rng:
            continue
        v_rear = x - v.length
        if v_rear >= front and acc < 0.0:  # ahead and braking, predicted braking
            # its travel s(t) is concave, the ego's at most v_hi t: the gap is least at 0 or rem
            travel = brake_to_stop_at(speed, acc, rem)[0]
            gap = v_rear - front + min(0.0, travel - v_hi * rem)
            grow = ds + tg * max(v_hi - max(speed + acc * rem, 0.0), 0.0)
        elif v_rear >= front:  # ahead: the gap shrinks at most at v_hi - v
            gap = v_rear - front + min(0.0, (speed - v_hi) * rem)
            grow = ds + tg * max(v_hi - speed, 0.0)
        elif x <= rear:  # behind: it closes at most at v - v_lo
            gap = rear - x + min(0.0, (v_lo - speed) * rem)
            grow = ds + tg * max(speed - v_lo, 0.0)
        else:
            return False
        if gap <= grow + 1.0:
            return False
    return True


def remaining_clearance(
    obs: Observation, man: Manoeuvre, prof: Profile, traffic: Traffic, params: PlannerParams
) -> tuple[float, str, EgoPath]:
    """Minimum clearance of the rest of ``man`` from now, who limits it, and the sampled path.

    Returns
    -------
    tuple
        ``(clearance [m], who limits it, path)``; the path is the ego now, then the manoeuvre's
        own samples (``prof``) after now.
    """
    ego = obs.ego
    k = int(np.searchsorted(prof.t, obs.time + 1e-9, side="right"))
    tau = np.concatenate(([0.0], prof.t[k:] - obs.time))
    path = EgoPath(
        tau,
        np.concatenate(([ego.x], prof.x[k:]))[None],
        np.concatenate(([ego.y], prof.y[k:]))[None],
        np.concatenate(([ego.speed], prof.vx[k:]))[None],
        np.concatenate(([ego.lat_speed], prof.vy[k:]))[None],
        np.ones((1, tau.size), bool),
    )
    sep, who, when = min_clearance(path, traffic, obs.ego, man.to_lane, params)
    if not np.isfinite(sep[0]):
        return math.inf, "nobody near", path
    return float(sep[0]), reach_text(traffic, int(who[0]), float(tau[when[0]])), path
