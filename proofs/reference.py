"""The reference ICS checker: the plain, slow meaning of every verdict (docs/contract.md §4-5).

Nothing here calls the fast engine (:mod:`safety.checker`, :mod:`safety.maneuvers`,
the predictions' own evaluation methods): the dynamics, the braking maneuvers,
the evaluation of each prediction from its raw data, the distances to a trace,
the wall extremes and the Lipschitz bound are written again, one scalar at a
time, in plain Python, so that a bug in the fast engine cannot hide in both.
The library's value types (``PointMass``, the predictions, ``WorldModel``,
``Verdict``) are read only for their fields.

Definitions (proved sound in ``proofs/THEOREMS.md``):

* A maneuver's **trajectory** is the zero-order-hold sequence of (state,
  control) periods of docs/contract.md §4, integrated by eq. (4) of the paper.
* Its **clearance bound** ``c(e)`` is the least of: for every sample interval
  of length ``h = dt / substeps`` of the moving phase and every obstacle,
  ``(d_a + d_b - L h)/2 - (r_A + r_i)`` with ``L`` = the larger endpoint robot
  speed plus the obstacle's speed bound; for every obstacle, the exact distance
  from the resting point to the obstacle's trace after the stop, minus
  ``r_A + r_i``; the exact wall clearances of the path.
* ``e`` is **certified** iff ``c(e) > margin``; ``s`` is in **ICS_E** iff no
  maneuver of E(s) is certified.

The heading models (:class:`safety.Unicycle`, :class:`safety.Bicycle`, with the
:class:`safety.TurningBrakes` family) have their own reference in :mod:`proofs.models`, to
which :class:`ReferenceChecker` dispatches.
"""

from __future__ import annotations

import bisect
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from safety.limits import MAX_COORDINATE, MAX_PERIODS, MAX_SPEED, MAX_SUBSTEPS, MIN_MARGIN
from safety.checker import DEFAULT_MARGIN, DEFAULT_SUBSTEPS, Verdict
from safety.errors import InvalidInputError
from safety.bicycle import Bicycle
from safety.maneuvers import BrakingManeuvers
from safety.robot import PointMass
from safety.turning import TurningBrakes
from safety.unicycle import Unicycle
from safety.world import LinearPrediction, PeriodicPrediction, SampledPrediction, WorldModel

__all__ = ["ReferenceChecker", "Path", "RawObstacle"]

INF = float("inf")
REST_SNAP = 1e-12      # the dynamics' rest rule (docs/contract.md §3.1 as fixed in docs/choices.md)
SPEED_RTOL = 1e-9      # v_max slack


# ---------------------------------------------------------------- geometry
def _dist(ax: float, ay: float, bx: float, by: float) -> float:
    return math.hypot(ax - bx, ay - by)


def _point_segment(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    ux, uy = bx - ax, by - ay
    den = ux * ux + uy * uy
    s = 0.0 if den == 0.0 else max(0.0, min(1.0, ((px - ax) * ux + (py - ay) * uy) / den))
    return _dist(px, py, ax + s * ux, ay + s * uy)


def _point_ray(px: float, py: float, ax: float, ay: float, vx: float, vy: float) -> float:
    n = math.hypot(vx, vy)          # not vx*vx + vy*vy: that underflows for a tiny, non-zero speed
    if n == 0.0:
        return _dist(px, py, ax, ay)
    ux, uy = vx / n, vy / n
    s = max(0.0, (px - ax) * ux + (py - ay) * uy)
    return _dist(px, py, ax + s * ux, ay + s * uy)


# ---------------------------------------------------------------- predictions, from raw data
class RawObstacle:
    """One prediction re-read from its fields: position, speed bound, trace distance (m, m/s, s).
    Raises :class:`InvalidInputError` for anything but the three built-in prediction kinds."""

    def __init__(self, pred: object):
        self.radius = float(pred.radius)  # type: ignore[attr-defined]
        # the growth law r(t) = min(radius + g t, cap) (cap inf: unbounded), read from the raw fields
        self.g = float(getattr(pred, "growth", 0.0))
        cap = getattr(pred, "max_radius", None)
        self.cap = INF if cap is None else float(cap)
        if isinstance(pred, LinearPrediction):
            self.kind = "linear"
            self.p = [float(x) for x in pred.position0]
            self.v = [float(x) for x in pred.velocity]
            self.w = math.hypot(self.v[0], self.v[1])
        elif isinstance(pred, SampledPrediction):
            self.kind = "sampled"
            self.t = [float(x) for x in pred.times]
            self.q = [(float(a), float(b)) for a, b in pred.samples]
            self.v = [float(x) for x in pred.tail_velocity]
            self.seg_speed = [_dist(*self.q[i], *self.q[i + 1]) / (self.t[i + 1] - self.t[i])
                              for i in range(len(self.t) - 1)]
            self.w = max([math.hypot(self.v[0], self.v[1])] + self.seg_speed)
        elif isinstance(pred, PeriodicPrediction):
            self.kind = "periodic"
            self.q = [(float(a), float(b)) for a, b in pred.vertices]
            self.q.append(self.q[0])
            # arc lengths: compensated prefix sums of the edge lengths (a running sum drifts by a
            # rounding per edge; with the compensation each is within an ulp or so of the exact sum)
            self.cum = [0.0]
            total = comp = 0.0
            for i in range(len(self.q) - 1):
                e = _dist(*self.q[i], *self.q[i + 1])
                nxt = total + e
                comp += (total - nxt) + e if abs(total) >= abs(e) else (e - nxt) + total
                total = nxt
                self.cum.append(total + comp)
            self.length = self.cum[-1]
            self.speed = float(pred.speed)
            self.phase = float(pred.phase)
            self.w = self.speed
        else:
            raise InvalidInputError("world.obstacles[i]", pred, "a Linear, Sampled or Periodic prediction "
                                    "(the reference checker reads only these)")

    def w_from(self, t0: float) -> float:
        """A bound on the speed for ``t >= t0``: ``w`` but, for samples, only the segments still ahead
        (those ending after ``t0``) and the tail - what the model shifted to ``t0`` would bound."""
        if self.kind != "sampled" or t0 <= 0.0:
            return self.w
        w = math.hypot(self.v[0], self.v[1])
        for i, sp in enumerate(self.seg_speed):
            if self.t[i + 1] > t0:
                w = max(w, sp)
        return w

    def radius_at(self, t: float) -> float:
        """``min(radius + g t, cap)``: the disk's radius at model time ``t``."""
        return self.radius if self.g == 0.0 else min(self.radius + self.g * t, self.cap)

    def rest_radius(self) -> float:
        """The largest radius ever reached: what a robot resting forever must clear."""
        return self.radius if self.g == 0.0 else self.cap

    def w_on(self, ta: float, tb: float) -> float:
        """A bound on the speed during ``[ta, tb]``: the speeds of the pieces of motion that overlap it
        (for samples: the segments ``[t_i, t_i+1]`` meeting ``(ta, tb)`` and the tail once ``tb`` passes
        the last sample); the constant speed of the other kinds."""
        if self.kind != "sampled":
            return self.w
        w = math.hypot(self.v[0], self.v[1]) if tb > self.t[-1] else 0.0
        # the segments i with t[i] < tb and t[i + 1] > ta (found by bisection, then tested as stated)
        lo = max(0, bisect.bisect_right(self.t, ta) - 1)
        hi = min(len(self.seg_speed), bisect.bisect_left(self.t, tb))
        for i in range(lo, hi):
            if self.t[i] < tb and self.t[i + 1] > ta:
                w = max(w, self.seg_speed[i])
        return w

    def at(self, t: float) -> tuple[float, float]:
        """The centre ``b(t)`` [m] at model time ``t >= 0`` [s], evaluated from the raw data (linear
        motion, piecewise-linear samples then the tail, or arc length along the closed path)."""
        if self.kind == "linear":
            return (self.p[0] + self.v[0] * t, self.p[1] + self.v[1] * t)
        if self.kind == "sampled":
            tt, q = self.t, self.q
            if t >= tt[-1]:
                return (q[-1][0] + self.v[0] * (t - tt[-1]), q[-1][1] + self.v[1] * (t - tt[-1]))
            i = max(0, bisect.bisect_left(tt, t) - 1)       # the first i with tt[i + 1] >= t
            f = (t - tt[i]) / (tt[i + 1] - tt[i])
            return (q[i][0] + f * (q[i + 1][0] - q[i][0]), q[i][1] + f * (q[i + 1][1] - q[i][1]))
        s = math.fmod(self.phase + self.speed * t, self.length)
        # the first i with cum[i + 1] >= s (at most the last segment)
        i = min(max(0, bisect.bisect_left(self.cum, s) - 1), len(self.cum) - 2)
        seg = self.cum[i + 1] - self.cum[i]
        f = 0.0 if seg == 0.0 else (s - self.cum[i]) / seg
        q = self.q
        return (q[i][0] + f * (q[i + 1][0] - q[i][0]), q[i][1] + f * (q[i + 1][1] - q[i][1]))

    def window_distance(self, px: float, py: float, T: float) -> float:
        """Exact ``min_{0 <= t <= T} |p - b(t)|``: b is a polyline between its velocity changes."""
        cuts = [0.0, T]
        if self.kind == "sampled":
            cuts += [t for t in self.t if 0.0 < t < T]
        elif self.kind == "periodic" and self.speed > 0.0:
            s0, s1 = self.phase, self.phase + self.speed * T
            n = math.floor(s0 / self.length)
            while n * self.length <= s1:
                for c in self.cum[:-1]:
                    arc = n * self.length + c
                    if s0 < arc < s1:
                        cuts.append((arc - self.phase) / self.speed)
                n += 1
        cuts.sort()
        pts = [self.at(t) for t in cuts]
        return min(_point_segment(px, py, *pts[i], *pts[i + 1]) for i in range(len(pts) - 1))

    def trace_distance(self, px: float, py: float, t_start: float) -> float:
        """Exact ``inf_{t >= t_start} |p - b(t)|``."""
        if self.kind == "linear":
            a = self.at(t_start)
            return _point_ray(px, py, a[0], a[1], self.v[0], self.v[1])
        if self.kind == "sampled":
            tt, q = self.t, self.q
            a = self.at(max(t_start, tt[-1]))
            best = _point_ray(px, py, a[0], a[1], self.v[0], self.v[1])
            for i in range(len(tt) - 1):
                if tt[i + 1] > t_start:
                    s = self.at(max(tt[i], t_start))
                    best = min(best, _point_segment(px, py, s[0], s[1], q[i + 1][0], q[i + 1][1]))
            return best
        if self.speed == 0.0:
            return _dist(px, py, *self.at(0.0))
        return min(_point_segment(px, py, *self.q[i], *self.q[i + 1]) for i in range(len(self.q) - 1))


# ---------------------------------------------------------------- robot paths
class Path:
    """A zero-order-hold path: ``periods[p] = (x, y, vx, vy, ux, uy)`` at the start of period p, then rest at ``end``
    (m, m/s, m/s^2; one period lasts the robot's ``dt``)."""

    def __init__(self, robot: PointMass, state: tuple[float, float, float, float]):
        self.dt = float(robot.dt)
        self.periods: list[tuple[float, float, float, float, float, float]] = []
        self.end = tuple(float(x) for x in state)

    def push(self, ux: float, uy: float) -> None:
        """Append one period of control ``(ux, uy)`` [m/s^2]: the exact step of eq. (4) with the rest
        rule (``|v'| <= REST_SNAP (|v| + |u| dt)`` sets ``v' = 0``), one scalar at a time."""
        x, y, vx, vy = self.end
        dt = self.dt
        nx = x + vx * dt + 0.5 * ux * dt * dt
        ny = y + vy * dt + 0.5 * uy * dt * dt
        nvx, nvy = vx + ux * dt, vy + uy * dt
        scale = math.hypot(vx, vy) + math.hypot(ux, uy) * dt
        if math.hypot(nvx, nvy) <= REST_SNAP * scale:
            nvx = nvy = 0.0
        self.periods.append((x, y, vx, vy, ux, uy))
        self.end = (nx, ny, nvx, nvy)

    @property
    def t_stop(self) -> float:
        """When the path comes to rest [s]: the number of periods times ``dt``."""
        return len(self.periods) * self.dt


def _maneuver_path(robot: PointMass, fam: BrakingManeuvers, state, j: int, k: int) -> tuple[Path, bool]:
    """Integrate ``e(j, k)`` (docs/contract.md §4); also say whether it respects ``v_max``."""
    path = Path(robot, state)
    a, dt = float(robot.a_max), float(robot.dt)
    theta = 2.0 * math.pi * j / fam.directions
    ok = True
    for _ in range(k):
        path.push(a * math.cos(theta), a * math.sin(theta))
        if robot.v_max is not None and math.hypot(path.end[2], path.end[3]) > robot.v_max * (1 + SPEED_RTOL):
            ok = False
    while True:
        vx, vy = path.end[2], path.end[3]
        s = math.hypot(vx, vy)
        if s == 0.0:
            break
        c = min(a, s / dt)
        path.push(-c * vx / s, -c * vy / s)
        if s <= a * dt:  # the last brake period lands exactly at rest
            path.end = (path.end[0], path.end[1], 0.0, 0.0)
    return path, ok or k == 0


def path_clearance(robot: PointMass, path: Path, world: WorldModel, substeps: int, rest: bool = True,
                   t0: float = 0.0) -> float:
    """``c(e)`` of a path whose first period starts at model time ``t0`` (module docstring). With a
    growing obstacle the clearance ``d(t) - r_A - r_i(t)`` is Lipschitz with ``L + w_i + g_i`` and each
    sample uses the radius at its time (T10); the rest phase clears the largest radius ahead.
    ``rest=False``: the moving phase and walls only (the passive notion, or a transition)."""
    m = substeps
    h = path.dt / m
    r = float(robot.radius)
    obstacles = [RawObstacle(o) for o in world.obstacles]
    best = INF
    # samples: (time, x, y, speed); periods are split into m intervals of length h
    samples = []
    for p, (x, y, vx, vy, ux, uy) in enumerate(path.periods):
        for i in range(m):
            tau = i * h
            samples.append((t0 + p * path.dt + tau, x + vx * tau + 0.5 * ux * tau * tau,
                            y + vy * tau + 0.5 * uy * tau * tau, math.hypot(vx + ux * tau, vy + uy * tau)))
    ex, ey, evx, evy = path.end
    samples.append((t0 + len(path.periods) * path.dt, ex, ey, math.hypot(evx, evy)))
    for ob in obstacles:
        R = r + ob.radius
        w = ob.w_from(t0) + ob.g
        # each distance less the radius's growth at its time (0 without growth)
        d = [_dist(sx, sy, *ob.at(st)) - (ob.radius_at(st) - ob.radius) for st, sx, sy, _ in samples]
        for g in range(len(samples) - 1):
            L = max(samples[g][3], samples[g + 1][3]) + w
            best = min(best, 0.5 * (d[g] + d[g + 1] - L * h) - R)
        if rest:
            best = min(best, ob.trace_distance(ex, ey, t0 + path.t_stop) - r - ob.rest_radius())
    ws = world.workspace
    if ws is not None:
        xs, ys = [ex], [ey]
        for (x, y, vx, vy, ux, uy) in path.periods:
            xs.append(x)
            ys.append(y)
            for pos, vel, acc, out in ((x, vx, ux, xs), (y, vy, uy, ys)):
                if acc != 0.0:
                    tv = -vel / acc
                    if 0.0 < tv < path.dt:
                        out.append(pos + vel * tv + 0.5 * acc * tv * tv)
        best = min(best, min(xs) - r - ws.xmin, min(ys) - r - ws.ymin, ws.xmax - max(xs) - r, ws.ymax - max(ys) - r)
    if world.statics:
        # static polygons (T15): the signed distance is 1-Lipschitz; per interval with the larger
        # endpoint speed, and the resting point exactly
        sd = [polygons_signed_distance(world.statics, sx, sy) for _, sx, sy, _ in samples]
        for g in range(len(samples) - 1):
            L = max(samples[g][3], samples[g + 1][3])
            best = min(best, 0.5 * (sd[g] + sd[g + 1] - L * h) - r)
        best = min(best, sd[-1] - r)
    return best


def polygon_signed_distance(vertices: Any, px: float, py: float) -> float:
    """Signed distance of ``(px, py)`` to a closed polygon (its vertices' plain floats, read here): the
    distance to the nearest edge, negative inside (even-odd crossing count, half-open in y)."""
    vs = [(float(v[0]), float(v[1])) for v in vertices]
    n = len(vs)
    d = INF
    inside = False
    for k in range(n):
        ax, ay = vs[k]
        bx, by = vs[(k + 1) % n]
        d = min(d, _point_segment(px, py, ax, ay, bx, by))
        if (ay > py) != (by > py):
            x = ax + (py - ay) * (bx - ax) / (by - ay)
            if px < x:
                inside = not inside
    return -d if inside else d


def polygons_signed_distance(statics: Any, px: float, py: float) -> float:
    """The least signed distance of ``(px, py)`` over the static polygons (``inf`` without any)."""
    return min([polygon_signed_distance(p.vertices, px, py) for p in statics] + [INF])


class ReferenceChecker:
    """Slow, obviously correct ICS_E checker with the fast checker's interface (the meaning in the
    module docstring; docs/contract.md §4-5): the fast engine must agree with it on every input.

    A :class:`safety.Unicycle` or :class:`safety.Bicycle` (with a :class:`TurningBrakes` family,
    default ``TurningBrakes(9, 10)``) is checked by :class:`proofs.models.HeadingReference`, with the
    same methods (:meth:`maneuver_path` then gives a :class:`proofs.models.BodyPath`, always in E(s)).

    Raises :class:`InvalidInputError` for a robot that is not a :class:`PointMass`, Unicycle or
    Bicycle, a maneuver family that is not a :class:`BrakingManeuvers` (a :class:`TurningBrakes` for a
    heading model), ``substeps`` outside ``[1, MAX_SUBSTEPS]`` or a ``margin`` outside
    ``[MIN_MARGIN, 1e3]`` m."""

    def __init__(self, robot: PointMass | Unicycle | Bicycle,
                 maneuvers: BrakingManeuvers | TurningBrakes | None = None, *,
                 substeps: int = DEFAULT_SUBSTEPS, margin: float = DEFAULT_MARGIN, notion: str = "ics"):
        heading = isinstance(robot, (Unicycle, Bicycle))
        if not (heading or isinstance(robot, PointMass)):
            raise InvalidInputError("robot", robot, "a PointMass, Unicycle or Bicycle")
        if notion not in ("ics", "passive"):
            raise InvalidInputError("notion", notion, "'ics' or 'passive'")
        #: "ics": a maneuver must clear the obstacles forever; "passive": while the robot moves
        self.notion = notion
        #: the robot and its maneuver family (a PointMass with BrakingManeuvers, or a heading model with
        #: TurningBrakes: typed loosely, each branch reads its own)
        self.robot: Any = robot
        family = TurningBrakes if heading else BrakingManeuvers
        self.maneuvers: Any = family() if maneuvers is None else maneuvers
        if not isinstance(self.maneuvers, family):
            raise InvalidInputError("maneuvers", maneuvers, f"a {family.__name__}")
        if isinstance(substeps, bool) or not isinstance(substeps, int) or not 1 <= substeps <= MAX_SUBSTEPS:
            raise InvalidInputError("substeps", substeps, f"an integer in [1, {MAX_SUBSTEPS}]")
        if isinstance(margin, bool) or not isinstance(margin, (int, float)) or not MIN_MARGIN <= margin <= 1e3:
            raise InvalidInputError("margin", margin, f"a number in [{MIN_MARGIN:g}, 1e3]")
        self.substeps = int(substeps)
        self.margin = float(margin)
        #: the heading models' reference (proofs/models.py), or None for the point mass
        self._heading: Any = None
        if heading:
            from .models import HeadingReference
            self._heading = HeadingReference(robot, self.maneuvers, self.substeps, self.margin, notion)  # type: ignore[arg-type]

    def _state(self, state: Any) -> tuple[float, float, float, float]:
        try:
            items = list(state)
        except TypeError:
            raise InvalidInputError("state", state, "4 finite numbers (x, y, vx, vy)") from None
        if len(items) != 4 or not all(isinstance(x, (int, float, np.integer, np.floating))
                                      and not isinstance(x, (bool, np.bool_)) for x in items):
            raise InvalidInputError("state", state, "4 finite numbers (x, y, vx, vy)")
        s = tuple(float(x) for x in items)
        if not all(math.isfinite(x) for x in s):
            raise InvalidInputError("state", state, "4 finite numbers (x, y, vx, vy)")
        if not (abs(s[0]) <= MAX_COORDINATE and abs(s[1]) <= MAX_COORDINATE and math.hypot(s[2], s[3]) <= MAX_SPEED):
            raise InvalidInputError("state", list(s), "a state in the valid range (docs/choices.md \"Limits\")")
        return s  # type: ignore[return-value]

    def maneuver_path(self, state: ArrayLike, maneuver: tuple[int, int]) -> tuple[Path, bool]:
        """The path of ``e(j, k)`` from ``state`` (docs/contract.md §4: ``k`` swerve periods in direction
        ``theta_j``, then the brake to rest) and whether it respects ``v_max`` (belongs to E(s)).
        Raises :class:`InvalidInputError` for a malformed or out-of-range state, or one whose maneuvers
        take more than ``MAX_PERIODS`` periods."""
        if self._heading is not None:
            return self._heading.maneuver_path(state, maneuver), True    # E(s) is the whole family
        j, k = maneuver
        s = self._state(state)
        rb = self.robot
        if not math.hypot(s[2], s[3]) / (rb.a_max * rb.dt) + 2 * k + 2 <= MAX_PERIODS + 1:
            raise InvalidInputError("state", list(s), f"a state whose maneuvers take at most {MAX_PERIODS} periods")
        return _maneuver_path(rb, self.maneuvers, s, 0 if k == 0 else j, k)

    def maneuver_clearance(self, state: ArrayLike, maneuver: tuple[int, int], world: WorldModel,
                           t0: float = 0.0) -> float:
        """``c(e(j, k))`` [m] from ``state`` reached at model time ``t0`` [s], or ``-inf`` when ``e`` is
        not in E(s) (module docstring). Raises :class:`InvalidInputError` as :meth:`maneuver_path`,
        or for a prediction of a user-defined kind."""
        if self._heading is not None:
            return self._heading.maneuver_clearance(state, maneuver, world, t0)
        path, ok = self.maneuver_path(state, maneuver)
        if not ok:
            return -INF
        if self.notion == "ics" and any(o.growth > 0.0 and o.max_radius is None for o in world.obstacles):
            raise InvalidInputError("world.obstacles[i].max_radius", None, "a cap on a growing radius under "
                                    "notion='ics' (nothing resting forever can clear an unbounded disk)")
        return path_clearance(self.robot, path, world, self.substeps, rest=self.notion == "ics", t0=float(t0))

    def transition_clearance(self, state: ArrayLike, control: ArrayLike, world: WorldModel) -> float:
        """Clearance bound [m] of one period under ``control`` [m/s^2] (``control`` is not checked
        against ``a_max``); for a robot at rest that stays at rest, the larger of that and the exact
        distance to each obstacle's path during the period. Raises :class:`InvalidInputError` for a
        bad state or a prediction of a user-defined kind."""
        if self._heading is not None:
            return self._heading.transition_clearance(state, control, world)
        s = self._state(state)
        path = Path(self.robot, s)
        # ignores: ``control`` is read as given (no conversion, as always): ArrayLike also admits
        # scalars, which raise TypeError here
        path.push(float(control[0]), float(control[1]))  # type: ignore[index, arg-type]
        c = path_clearance(self.robot, path, world, self.substeps, rest=False)
        if s[2] == 0.0 and s[3] == 0.0 and float(control[0]) == 0.0 and float(control[1]) == 0.0:  # type: ignore[index, arg-type]
            r = float(self.robot.radius)
            T = float(self.robot.dt)
            raw = [RawObstacle(o) for o in world.obstacles]
            # the robot does not move: under the passive notion no obstacle during it is the robot's,
            # but it must be inside the workspace
            still = INF if self.notion == "passive" else \
                min([ob.window_distance(s[0], s[1], T) - r - ob.radius_at(T) for ob in raw] + [INF])
            ws = world.workspace
            if ws is not None:
                still = min(still, s[0] - r - ws.xmin, s[1] - r - ws.ymin, ws.xmax - s[0] - r, ws.ymax - s[1] - r)
            still = min(still, polygons_signed_distance(world.statics, s[0], s[1]) - r)
            c = max(c, still)
        return c

    def check(self, state: ArrayLike, world: WorldModel, t0: float = 0.0) -> Verdict:
        """``s`` (reached at model time ``t0`` [s]) in ICS_E iff no maneuver of E(s) has
        ``c(e) > margin``; the first certified one (in :attr:`BrakingManeuvers.maneuvers` order) is the
        witness. Raises :class:`InvalidInputError` as :meth:`maneuver_clearance`."""
        if self._heading is not None:
            return self._heading.check(state, world, t0)
        n = 0
        for jk in self.maneuvers.maneuvers:
            n += 1
            c = self.maneuver_clearance(state, jk, world, t0)
            if c > self.margin:
                return Verdict(False, jk, c, n)
        return Verdict(True, None, -INF, n)
