"""The reference checker for the heading models (unicycle, car): the plain meaning of their verdicts.

As :mod:`proofs.reference` for the point mass, nothing here calls the fast engine
(:mod:`safety._bodies`, :meth:`safety.model.HeadingModel.samples`, the models' ``advance`` /
``step`` / ``footprint``, :class:`safety.TurningBrakes`' plans and rates): the flows, the
maneuvers, the footprint, the sampling and the bounds are written again, one scalar at a time.
:class:`safety.Unicycle`, :class:`safety.Bicycle` and :class:`safety.TurningBrakes` are read only
for their fields; the predictions through :class:`proofs.reference.RawObstacle`.

**Model** (docs/contract.md §13). State ``(x, y, theta, v)``, control ``(a, c)`` held for a period
``dt``; the speed saturates, ``v(t) = max(0, v + a t)``: with ``a < 0`` the vehicle moves until
``t_s = v / -a`` and stands still afterwards (never reverses). A speed landing within
``REST_SNAP (v + |a| dt)`` of zero is exactly zero.

* *Unicycle* (``c = omega``): ``theta(t) = theta + omega t`` (the heading keeps turning after a
  stop inside the period), and with ``T = min(t, t_s)`` the exact position, in the body frame of
  the period's start (``z = omega T``),

  ``X = int_0^T (v + a s) cos(omega s) ds = (v + a T) sin z / omega + a (cos z - 1) / omega^2``,
  ``Y = int_0^T (v + a s) sin(omega s) ds = (v - (v + a T) cos z) / omega + a sin z / omega^2``,

  rotated by ``theta``. For ``|z| < 1/4`` those quotients cancel, so ``(X + i Y) / T =
  sum_n (i z)^n / n! (v / (n + 1) + a T / (n + 2))`` is summed instead (16 terms: the first one
  left out is below ``0.25^16 / 16! < 1e-22`` relative).
* *Car* (``c = delta``, curvature ``kappa = tan(delta) / L``): speed and heading exact,
  ``theta(t) = theta + kappa (v T + a T^2 / 2)``; the position
  ``p(t) = p + int_0^T f(s) ds``, ``f(s) = v(s) e^{i Phi(s)}`` (complex notation),
  ``v(s) = v + a s``, ``Phi(s) = theta + kappa (v s + a s^2 / 2)``, by composite three-point
  Gauss-Legendre quadrature (below).
* *Footprint*: disk ``d`` of radius ``r_A`` centred at ``p + o_d (cos theta, sin theta)``; its speed
  is at most ``v + |theta'| |o_d|`` (``|theta'| = |omega|`` or ``|kappa| v``).

**The car's quadrature and its error bound.** On each sample interval of a period (``[i h, (i+1)
h]`` clipped to the moving part ``[0, t_s]``, ``h = dt / substeps``) the integral is summed over
``q = ceil(PANELS_PER_PERIOD / substeps)`` Gauss-Legendre panels (3 nodes each), and the samples
are the running sums (each sample builds on the previous one; the next period starts from the
last). For a panel of width ``w`` and a smooth real ``g``, the 3-point rule's error is exactly
``w^7 (3!)^4 / (7 (6!)^3) g^(6)(xi) = w^7 g^(6)(xi) / 2016000`` for some ``xi`` in the panel
(the Gauss-Legendre remainder). Applied to the two coordinates of ``f`` separately (each with its
own ``xi``), the error vector is at most ``sqrt(2) w^7 / 2016000 * max |f^(6)|`` long.

``|f^(6)|`` by Cauchy's estimate: on the moving part the integrand is ``f(s) = (v + a s)
e^{i Phi(s)}`` (panels never cross the stop), which extends to an entire function of ``z``, so for
real ``s`` and any radius ``rho > 0``, ``|f^(6)(s)| <= 6! max_{|z - s| = rho} |f(z)| / rho^6``. On
that circle, with ``z = s + zeta``: ``|v(s) + a zeta| <= V + A rho`` (``V = v + max(a, 0) dt``, the
period's largest speed, ``A = |a|``) and, since ``Phi`` is a real quadratic, ``Phi(s + zeta) = Phi(s) + kappa v(s) zeta +
kappa a zeta^2 / 2`` with ``Phi(s)`` real, so ``|e^{i Phi}| = e^{-Im Phi} <= exp(K V rho + K A
rho^2 / 2)`` (``K = |kappa|``). Hence, for every ``rho > 0``,

``|f^(6)| <= M(rho) = 720 (V + A rho) exp(K V rho + K A rho^2 / 2) / rho^6``,

and the bound takes the least ``M(rho)`` over 17 radii ``rho* 2^(k/4)``, ``k = -8 .. 8``, around
``rho* = 12 / (K V + sqrt(K^2 V^2 + 24 K A))`` (where ``6 / rho = K V + K A rho``: the minimiser of
the exponential part); any radius gives a valid bound (they are evaluated in logarithms and capped
at ``1e100``, so a tiny curvature neither overflows nor divides by zero). When ``K = 0`` (or ``V = A = 0``) ``f`` is a
polynomial of degree 1 and the rule is exact: the bound is 0. A period's bound ``e_p`` is the sum
of the panels' bounds; a sample in period ``p`` is then within ``e_0 + .. + e_p`` of the exact
position (the heading and speed are exact, so the period-start states differ only by the
positions' errors, and the controls of a maneuver depend on speeds only). A path's ``eps`` is the
sum over its periods; it is subtracted from the clearance, as the fast engine subtracts its own.
(Rounding, a few ulps per panel, is the margin's: T9.)

Independence from the fast engine, on purpose: the car's positions there are Simpson sums from each
period's start with a Taylor-majorant bound (T13), here Gauss-Legendre running sums with a Cauchy
bound; the unicycle's closed form there is ``E_1, E_2`` with a series below ``|z| = 1/2``, here the
body-frame integrals above with a series below ``1/4``.

**Clearance of a path** (the bounds of :mod:`safety._bodies`, docs/contract.md §5, T1, T2, T10, T13).
Samples at ``t_g = g h``: each moving period's ``tau = i h``, ``i = 0 .. substeps-1``, then the
stop. With the disks' centres ``p_d(t_g)``, the least of

* *moving phase*: per interval, disk and obstacle, ``(d_g + d_{g+1} - (L_d + w_i + g_i) h) / 2 -
  (r_A + r_i)``, ``d_g = |p_d(t_g) - b_i(t0 + t_g)| - (r_i(t0 + t_g) - r_i)``, ``L_d`` the disk's
  speed bound on the interval (the larger endpoint speed, plus ``|theta'| |o_d|``);
* *walls*: per interval and disk, each coordinate between ``(x_g + x_{g+1} -/+ L_d h) / 2``, and each
  resting centre exactly, against the workspace shrunk by ``r_A``;
* *rest* (notion ``"ics"`` only): each resting centre's exact distance to each obstacle's trace
  after ``t0 + n dt``, less ``r_A`` + its largest radius;

minus ``eps``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from safety.bicycle import Bicycle
from safety.checker import Verdict
from safety.errors import InvalidInputError
from safety.limits import MAX_COORDINATE, MAX_HORIZON, MAX_PERIODS, MAX_SPEED
from safety.turning import TurningBrakes
from safety.unicycle import Unicycle
from safety.world import WorldModel

from .reference import INF, REST_SNAP, RawObstacle, _dist, polygons_signed_distance

__all__ = ["HeadingReference", "BodyPath", "unicycle_displacement", "car_displacement", "gl3_panel_bound",
           "PANELS_PER_PERIOD"]

#: below this ``|omega T|`` the unicycle's displacement is summed as a power series
SERIES_BELOW = 0.25
SERIES_TERMS = 16
#: Gauss-Legendre panels per control period for the car (at least one per sample interval)
PANELS_PER_PERIOD = 6
_GL_X = (-math.sqrt(0.6), 0.0, math.sqrt(0.6))
_GL_W = (5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0)
_GL_REMAINDER = 1.0 / 2016000.0          # (3!)^4 / (7 (6!)^3)


# ---------------------------------------------------------------- flows
def unicycle_displacement(v: float, a: float, th: float, w: float, T: float) -> tuple[float, float]:
    """``int_0^T (v + a s) (cos(th + w s), sin(th + w s)) ds`` [m] in closed form (module docstring),
    by its power series when ``|w T| < SERIES_BELOW``."""
    z = w * T
    if abs(z) < SERIES_BELOW:
        re = im = 0.0
        zn = 1.0                                 # z^n / n!
        for n in range(SERIES_TERMS):
            cn = zn * (v / (n + 1) + a * T / (n + 2))
            q = n % 4                            # i^n = 1, i, -1, -i
            if q == 0:
                re += cn
            elif q == 1:
                im += cn
            elif q == 2:
                re -= cn
            else:
                im -= cn
            zn = zn * z / (n + 1)
        X, Y = T * re, T * im
    else:
        sz, cz = math.sin(z), math.cos(z)
        vT = v + a * T
        X = vT * sz / w + a * (cz - 1.0) / (w * w)
        Y = (v - vT * cz) / w + a * sz / (w * w)
    c0, s0 = math.cos(th), math.sin(th)
    return c0 * X - s0 * Y, s0 * X + c0 * Y


def car_displacement(v: float, a: float, th: float, kappa: float, s0: float, s1: float,
                     panels: int) -> tuple[float, float]:
    """``int_{s0}^{s1} v(s) (cos Phi(s), sin Phi(s)) ds`` [m], ``v(s) = v + a s``, ``Phi(s) = th +
    kappa (v s + a s^2 / 2)`` (times from the period's start), by ``panels`` three-point
    Gauss-Legendre panels."""
    if s1 <= s0:
        return 0.0, 0.0
    w = (s1 - s0) / panels
    sx = sy = 0.0
    for p in range(panels):
        mid = s0 + (p + 0.5) * w
        for xg, wg in zip(_GL_X, _GL_W):
            s = mid + 0.5 * w * xg
            vs = v + a * s
            ph = th + kappa * (v * s + 0.5 * a * s * s)
            sx += wg * vs * math.cos(ph)
            sy += wg * vs * math.sin(ph)
    return 0.5 * w * sx, 0.5 * w * sy


def gl3_panel_bound(width: float, V: float, A: float, K: float) -> float:
    """A proven bound [m] on the error of one three-point Gauss-Legendre panel of ``width`` [s] for
    the car's position integral with speed ``<= V`` [m/s], ``|a| = A`` [m/s^2] and ``|kappa| = K``
    [1/m] (module docstring: the Gauss-Legendre remainder and Cauchy's estimate)."""
    if width <= 0.0 or K == 0.0 or (V == 0.0 and A == 0.0):
        return 0.0                               # f is linear (or zero): the rule is exact
    KV, KA = K * V, K * A
    den = KV + math.sqrt(KV * KV + 24.0 * KA)
    r0 = 12.0 / den if den > 12e-100 else 1e100
    # in logarithms: for a tiny curvature the radii are huge (r^6 would overflow) and the bound tiny;
    # radii are capped at 1e100 (any radius gives a valid bound)
    best = INF
    for k in range(-8, 9):
        r = min(r0 * 2.0 ** (k / 4.0), 1e100)
        best = min(best, math.log(720.0 * (V + A * r)) + KV * r + 0.5 * KA * r * r - 6.0 * math.log(r))
    log_bound = math.log(math.sqrt(2.0) * _GL_REMAINDER) + 7.0 * math.log(width) + best
    return math.exp(log_bound) if log_bound < 700.0 else INF


# ---------------------------------------------------------------- models, re-read from their fields
class _Flow:
    """A heading model re-read from its fields: ``radius``, ``a_max``, ``dt``, ``c_max``, disk offsets,
    and the flow of one period."""

    radius: float
    a_max: float
    dt: float
    c_max: float
    offsets: tuple[float, ...]

    def period(self, x: float, y: float, th: float, v: float, a: float, c: float,
               m: int) -> tuple[list[tuple[float, float, float, float]], tuple[float, float, float, float], float]:
        """The states at ``tau = i dt / m``, ``i = 0 .. m-1``, the state at ``dt`` (rest rule applied)
        and a bound on the positions' error added over the period."""
        raise NotImplementedError

    def rate(self, v: float, c: float) -> float:
        """``|theta'|`` at speed ``v`` under ``c``."""
        raise NotImplementedError

    @staticmethod
    def moving_time(v: float, a: float, tau: float) -> float:
        """``min(tau, t_s)``: the time spent moving within ``[0, tau]``."""
        if a < 0.0:
            return min(tau, v / -a)
        return tau

    @staticmethod
    def speed_at(v: float, a: float, tau: float) -> float:
        """``max(0, v + a tau)`` (0 from the stop on)."""
        if a < 0.0 and tau >= v / -a:
            return 0.0
        return max(v + a * tau, 0.0)

    def end_speed(self, v: float, a: float) -> float:
        """The speed after a whole period, with the rest rule."""
        v1 = self.speed_at(v, a, self.dt)
        if v1 <= REST_SNAP * (v + abs(a) * self.dt):
            v1 = 0.0
        return v1


class _UnicycleFlow(_Flow):
    def __init__(self, robot: Unicycle):
        self.radius, self.a_max, self.dt = float(robot.radius), float(robot.a_max), float(robot.dt)
        self.c_max = float(robot.omega_max)
        self.offsets = (0.0,)

    def state_at(self, x: float, y: float, th: float, v: float, a: float, w: float,
                 tau: float) -> tuple[float, float, float, float]:
        """The exact state ``tau`` after ``(x, y, th, v)`` under ``(a, omega = w)``."""
        T = self.moving_time(v, a, tau)
        dx, dy = unicycle_displacement(v, a, th, w, T)
        return (x + dx, y + dy, th + w * tau, self.speed_at(v, a, tau))

    def period(self, x: float, y: float, th: float, v: float, a: float, c: float,
               m: int) -> tuple[list[tuple[float, float, float, float]], tuple[float, float, float, float], float]:
        """See :meth:`_Flow.period` (closed form: no error)."""
        h = self.dt / m
        pts = [self.state_at(x, y, th, v, a, c, i * h) for i in range(m)]
        ex, ey, eth, _ = self.state_at(x, y, th, v, a, c, self.dt)
        return pts, (ex, ey, eth, self.end_speed(v, a)), 0.0

    def rate(self, v: float, c: float) -> float:
        """``|omega|``."""
        return abs(c)


class _CarFlow(_Flow):
    def __init__(self, robot: Bicycle):
        self.radius, self.a_max, self.dt = float(robot.radius), float(robot.a_max), float(robot.dt)
        self.c_max = float(robot.steer_max)
        self.L = float(robot.wheelbase)
        fp = robot.footprint_offsets
        self.offsets = (0.0,) if fp is None else tuple(float(o) for o in fp)

    def kappa(self, delta: float) -> float:
        """``tan(delta) / L``."""
        return math.tan(delta) / self.L

    def period(self, x: float, y: float, th: float, v: float, a: float, c: float,
               m: int) -> tuple[list[tuple[float, float, float, float]], tuple[float, float, float, float], float]:
        """See :meth:`_Flow.period`: running Gauss-Legendre sums over the sample intervals."""
        dt = self.dt
        h = dt / m
        k = self.kappa(c)
        ts = self.moving_time(v, a, dt)            # the moving part of the period
        q = -(-PANELS_PER_PERIOD // m)
        V, A, K = v + max(a, 0.0) * dt, abs(a), abs(k)
        pts = []
        px, py, err = x, y, 0.0
        for i in range(m + 1):
            tau = i * h if i < m else dt
            T = min(tau, ts)
            if i > 0:
                lo = min((i - 1) * h, ts)
                dx, dy = car_displacement(v, a, th, k, lo, T, q)
                px, py = px + dx, py + dy
                err += q * gl3_panel_bound((T - lo) / q, V, A, K)
            st = (px, py, th + k * (v * T + 0.5 * a * T * T), self.speed_at(v, a, tau))
            if i < m:
                pts.append(st)
        return pts, (st[0], st[1], st[2], self.end_speed(v, a)), err

    def rate(self, v: float, c: float) -> float:
        """``|v tan(delta)| / L``."""
        return abs(v * self.kappa(c))


def _flow(robot: object) -> _Flow:
    if isinstance(robot, Unicycle):
        return _UnicycleFlow(robot)
    if isinstance(robot, Bicycle):
        return _CarFlow(robot)
    raise InvalidInputError("robot", robot, "a Unicycle or Bicycle")


# ---------------------------------------------------------------- paths
@dataclass
class BodyPath:
    """A maneuver's path: ``periods[p] = (x, y, theta, v, a, c)`` at the start of period ``p`` (each
    ``dt`` long), then rest at ``end``; ``eps`` [m] bounds the error of every computed position (0 for
    the unicycle)."""

    start: tuple[float, float, float, float]
    periods: list[tuple[float, float, float, float, float, float]] = field(default_factory=list)
    end: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    eps: float = 0.0

    @property
    def n(self) -> int:
        """The number of moving periods."""
        return len(self.periods)


def _reduce(th: float) -> float:
    """A heading reduced to ``[-pi, pi]`` exactly (``math.fmod`` is exact; so is one correction by the
    double 2 pi): large headings would carry their rounding into every later position."""
    r = math.fmod(th, 2.0 * math.pi)
    if r > math.pi:
        r -= 2.0 * math.pi
    elif r < -math.pi:
        r += 2.0 * math.pi
    return r


def _footprint(flow: _Flow, x: float, y: float, th: float) -> list[tuple[float, float]]:
    c, s = math.cos(th), math.sin(th)
    return [(x + o * c, y + o * s) for o in flow.offsets]


class HeadingReference:
    """The reference ICS_E checker of a :class:`safety.Unicycle` or :class:`safety.Bicycle` over a
    :class:`safety.TurningBrakes` family (module docstring); :class:`proofs.ReferenceChecker`
    dispatches to it. No validation of ``substeps``, ``margin`` or ``notion`` (the caller's)."""

    def __init__(self, robot: Any, maneuvers: TurningBrakes, substeps: int, margin: float, notion: str):
        self.flow = _flow(robot)
        self.turns, self.cruise_steps = int(maneuvers.turns), int(maneuvers.cruise_steps)
        self.substeps, self.margin, self.notion = int(substeps), float(margin), notion
        mid = (self.turns - 1) // 2
        js = [mid] + [j for j in range(self.turns) if j != mid]
        #: the family's order: the brakes (straight first), then by cruise length
        self.order = [(j, 0) for j in js] + [(j, k) for k in range(1, self.cruise_steps + 1) for j in js]

    # -- inputs -------------------------------------------------------------
    def state(self, state: Any) -> tuple[float, float, float, float]:
        """``(x, y, theta, v)`` as floats, validated (finite, in the valid range, ``0 <= v``)."""
        try:
            items = list(state)
        except TypeError:
            raise InvalidInputError("state", state, "4 finite numbers (x, y, theta, v)") from None
        if len(items) != 4 or not all(isinstance(x, (int, float, np.integer, np.floating))
                                      and not isinstance(x, (bool, np.bool_)) for x in items):
            raise InvalidInputError("state", state, "4 finite numbers (x, y, theta, v)")
        s = tuple(float(x) for x in items)
        if all(math.isfinite(x) for x in s) and abs(s[2]) <= MAX_COORDINATE:
            s = (s[0], s[1], _reduce(s[2]), s[3])
        if not all(math.isfinite(x) for x in s):
            raise InvalidInputError("state", state, "4 finite numbers (x, y, theta, v)")
        if not (abs(s[0]) <= MAX_COORDINATE and abs(s[1]) <= MAX_COORDINATE and abs(s[2]) <= MAX_COORDINATE
                and 0.0 <= s[3] <= MAX_SPEED):
            raise InvalidInputError("state", list(s), "a state in the valid range with 0 <= v (docs/choices.md "
                                    "\"Limits\")")
        fl = self.flow
        P = self.cruise_steps + math.ceil(s[3] / (fl.a_max * fl.dt)) + 2
        if not (P <= MAX_PERIODS and P * fl.dt <= MAX_HORIZON):
            raise InvalidInputError("state", list(s), f"a state whose maneuvers take at most {MAX_PERIODS} periods "
                                    f"and {MAX_HORIZON:g} s")
        return s  # type: ignore[return-value]

    def _needs_rest(self, world: WorldModel) -> None:
        if self.notion == "ics" and any(o.growth > 0.0 and o.max_radius is None for o in world.obstacles):
            raise InvalidInputError("world.obstacles[i].max_radius", None, "a cap on a growing radius under "
                                    "notion='ics' (nothing resting forever can clear an unbounded disk)")

    def rate(self, j: int) -> float:
        """``c_j = -c_max + 2 c_max j / (turns - 1)`` (0 for a single turn)."""
        if self.turns == 1:
            return 0.0
        cm = self.flow.c_max
        return -cm + 2.0 * cm * j / (self.turns - 1)

    # -- paths --------------------------------------------------------------
    def _push(self, path: BodyPath, a: float, c: float, samples: list | None) -> None:
        """Append one period of ``(a, c)``; with ``samples``, also its sample states and the control."""
        x, y, th, v = path.end
        pts, nxt, err = self.flow.period(x, y, th, v, a, c, self.substeps)
        path.periods.append((x, y, th, v, a, c))
        path.end = (nxt[0], nxt[1], _reduce(nxt[2]), nxt[3])
        path.eps += err
        if samples is not None:
            samples.extend((st, c) for st in pts)

    def _maneuver(self, s: tuple[float, float, float, float], jk: tuple[int, int],
                  samples: list | None = None) -> BodyPath:
        j, k = jk
        c = self.rate(j)
        fl = self.flow
        path = BodyPath(s, end=s)
        for _ in range(k):                              # cruise: constant speed (also at rest: turning)
            self._push(path, 0.0, c, samples)
        while path.end[3] > 0.0:                        # brake until at rest
            v = path.end[3]
            self._push(path, -min(fl.a_max, v / fl.dt), c, samples)
            if v <= fl.a_max * fl.dt:                   # the last brake lands exactly at rest
                path.end = (path.end[0], path.end[1], path.end[2], 0.0)
        return path

    def maneuver_path(self, state: ArrayLike, maneuver: tuple[int, int]) -> BodyPath:
        """The path of ``(j, k)`` from ``state``: ``k`` periods of ``(0, c_j)``, then ``(-min(a_max,
        v / dt), c_j)`` until at rest. Raises :class:`InvalidInputError` for a bad state or maneuver."""
        s = self.state(state)
        jk = self._validate(maneuver)
        return self._maneuver(s, jk)

    def _validate(self, maneuver: Any) -> tuple[int, int]:
        try:
            j, k = (int(maneuver[0]), int(maneuver[1]))
            ok = len(maneuver) == 2 and (j, k) in self.order
        except (TypeError, ValueError, IndexError):
            ok = False
        if not ok:
            raise InvalidInputError("maneuver", maneuver, f"(j, k) with 0 <= j < {self.turns}, "
                                    f"0 <= k <= {self.cruise_steps}")
        return j, k

    # -- clearance ----------------------------------------------------------
    def _clearance(self, path: BodyPath, samples: list, world: WorldModel, t0: float, rest: bool) -> float:
        """``c(e)`` of a path from its sample states ``(state, held c)`` (module docstring)."""
        fl = self.flow
        m, dt, r = self.substeps, fl.dt, fl.radius
        h = dt / m
        ex, ey, eth, ev = path.end
        # the sample grid: (model time, disk centres, speed); the held c of each interval
        grid = []
        for g, (st, _) in enumerate(samples):
            p, i = divmod(g, m)
            grid.append((t0 + p * dt + i * h, _footprint(fl, st[0], st[1], st[2]), st[3]))
        rest_disks = _footprint(fl, ex, ey, eth)
        grid.append((t0 + path.n * dt, rest_disks, ev))
        held = [c for _, c in samples]
        D = len(fl.offsets)
        # each interval's disk speed bounds
        L = []
        for g in range(len(grid) - 1):
            vhi = max(grid[g][2], grid[g + 1][2])
            w = fl.rate(vhi, held[g])
            L.append([vhi + w * abs(o) for o in fl.offsets])
        best = INF
        for ob in (RawObstacle(o) for o in world.obstacles):
            R = r + ob.radius
            wob = ob.w_from(t0) + ob.g
            dist = []
            for t, disks, _ in grid:
                b = ob.at(t)
                grow = ob.radius_at(t) - ob.radius
                dist.append([_dist(px, py, b[0], b[1]) - grow for px, py in disks])
            for g in range(len(grid) - 1):
                for d in range(D):
                    best = min(best, 0.5 * (dist[g][d] + dist[g + 1][d] - (L[g][d] + wob) * h) - R)
            if rest:
                for px, py in rest_disks:
                    best = min(best, ob.trace_distance(px, py, t0 + path.n * dt) - r - ob.rest_radius())
        ws = world.workspace
        if ws is not None:
            for px, py in rest_disks:
                best = min(best, px - r - ws.xmin, py - r - ws.ymin, ws.xmax - px - r, ws.ymax - py - r)
            for g in range(len(grid) - 1):
                for d in range(D):
                    (ax, ay), (bx, by) = grid[g][1][d], grid[g + 1][1][d]
                    s = L[g][d] * h
                    best = min(best, 0.5 * (ax + bx - s) - r - ws.xmin, 0.5 * (ay + by - s) - r - ws.ymin,
                               ws.xmax - 0.5 * (ax + bx + s) - r, ws.ymax - 0.5 * (ay + by + s) - r)
        if world.statics:          # static polygons (T15): each disk's signed distance, 1-Lipschitz
            sd = [[polygons_signed_distance(world.statics, px, py) for px, py in disks] for _, disks, _ in grid]
            for g in range(len(grid) - 1):
                for d in range(D):
                    best = min(best, 0.5 * (sd[g][d] + sd[g + 1][d] - L[g][d] * h) - r)
            best = min(best, min(sd[-1]) - r)
        return best - path.eps

    def maneuver_clearance(self, state: ArrayLike, maneuver: tuple[int, int], world: WorldModel,
                           t0: float = 0.0) -> float:
        """``c(e(j, k))`` [m] from ``state`` reached at model time ``t0`` [s] (module docstring). Raises
        :class:`InvalidInputError` for a bad state or maneuver, an uncapped growing disk under notion
        ``"ics"``, or a prediction of a user-defined kind."""
        s = self.state(state)
        jk = self._validate(maneuver)
        self._needs_rest(world)
        samples: list = []
        path = self._maneuver(s, jk, samples)
        return self._clearance(path, samples, world, float(t0), rest=self.notion == "ics")

    def transition_path(self, state: ArrayLike, control: ArrayLike) -> BodyPath:
        """The one-period path under ``control = (a, c)`` from ``state`` (the rest rule applied, no
        last-brake rounding to rest). Raises :class:`InvalidInputError` for a bad state."""
        return self._transition(self.state(state), control, None)

    def _transition(self, s: tuple[float, float, float, float], control: Any, samples: list | None) -> BodyPath:
        path = BodyPath(s, end=s)
        self._push(path, float(control[0]), float(control[1]), samples)
        return path

    def transition_clearance(self, state: ArrayLike, control: ArrayLike, world: WorldModel) -> float:
        """Clearance bound [m] of one period under ``control = (a, c)`` (not checked against the
        bounds): the moving-phase and wall bounds; for a robot at rest that stays at rest (``v = 0``,
        ``a <= 0``: no disk moves) at least the exact window clearance of each disk under notion
        ``"ics"``, and ``inf`` under ``"passive"``."""
        s = self.state(state)
        samples: list = []
        path = self._transition(s, control, samples)
        a = path.periods[0][4]
        clr = self._clearance(path, samples, world, 0.0, rest=False)
        if s[3] == 0.0 and a <= 0.0:
            fl = self.flow
            r, T = fl.radius, fl.dt
            raw = [RawObstacle(o) for o in world.obstacles]
            ws = world.workspace
            still = INF
            for px, py in _footprint(fl, s[0], s[1], s[2]):
                for ob in raw if self.notion == "ics" else []:     # passive: the walls only
                    still = min(still, ob.window_distance(px, py, T) - r - ob.radius_at(T))
                if ws is not None:
                    still = min(still, px - r - ws.xmin, py - r - ws.ymin, ws.xmax - px - r, ws.ymax - py - r)
                still = min(still, polygons_signed_distance(world.statics, px, py) - r)
            clr = max(clr, still)
        return clr

    def check(self, state: ArrayLike, world: WorldModel, t0: float = 0.0) -> Verdict:
        """``state`` (reached at model time ``t0``) in ICS_E iff no maneuver has ``c(e) > margin``; the
        first certified one in the family's order is the witness."""
        n = 0
        for jk in self.order:
            n += 1
            c = self.maneuver_clearance(state, jk, world, t0)
            if c > self.margin:
                return Verdict(False, jk, c, n)
        return Verdict(True, None, -INF, n)
