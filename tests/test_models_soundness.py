"""An independent adversary of the unicycle and car ICS checks (docs/contract.md §13).

Nothing here integrates a path with the library: the maneuver's controls are re-derived from the
definition of :class:`safety.TurningBrakes` (its docstring), the ODE (x' = v cos th, y' = v sin th,
th' = omega or v tan(delta) / L, v' = a, v saturating at 0) is integrated by this file's own RK4 at
``dt / 400`` (split at a stop inside a period), and every disk of the footprint is compared with
every obstacle disk at those fine times; the local minima that come near the certified value are
refined in continuous time (bounded scalar minimisation of the same flow); the rest phase is taken
to infinity exactly (a linear piece of an obstacle's motion against a resting disk is a convex
function of time, also with a growing capped radius; a closed periodic path is revisited with the
largest radius). The obstacles' own motion is read from ``prediction.positions`` and the growth law
``r(t) = min(r + g t, max_radius)``.

1. properties (Hypothesis) of ``check`` (also ``at_period`` 1 and 3, other ``substeps``, the
   passive notion), ``maneuver_clearance`` and ``transition_clearance``: every certified value is a
   lower bound of the true clearance (obstacles and walls) found by the dense simulation, within
   the simulator's own error ``TOL``; the sharpest form moves an obstacle (or a wall) so that it
   grazes the simulated path, or passes a resting disk, at a chosen clearance, so that the bound
   must be tight; and ``kernel`` is the set of first controls of the definition;
2. IPOPT (CasADi) minimum distances along a certified witness, the robot given by a CVODES
   integrator of the ODE, against the certificate (and against this file's simulator);
3. hand-built adversarial cases that a check of the samples alone would certify wrongly, each
   also moved a little away so that it must be certified (the tests fail both ways).

The one inconsistency found (passive notion, a robot at rest outside the workspace:
``transition_clearance`` said +inf) is fixed; its test is the last one.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import assume, event, example, given, settings, strategies as st
from numba import njit
from scipy.optimize import minimize_scalar

import safety as S
from safety import strategies as sst

#: the dense simulator's own error [m] (RK4 at dt/400 is ~1e-12; the refinement converges to 1e-12 s)
TOL = 1e-7
#: RK4 steps per control period
N_FINE = 400


# ---------------------------------------------------------------------------------------------
# the simulator
# ---------------------------------------------------------------------------------------------
@njit(cache=False)
def _rhs(s, a, c, car, L):
    # the caller splits a period at a stop, so v(t) = v + a t >= 0 on every piece integrated
    v = s[3]
    out = np.empty(4)
    out[0] = v * math.cos(s[2])
    out[1] = v * math.sin(s[2])
    out[2] = v * math.tan(c) / L if car else c
    out[3] = a
    return out


@njit(cache=False)
def _rk4(s0, a, c, T, n, car, L):
    """States (n+1, 4) at ``T i / n`` under the held control (a, c), classic RK4."""
    out = np.empty((n + 1, 4))
    out[0] = s0
    h = T / n
    s = s0.copy()
    for i in range(n):
        k1 = _rhs(s, a, c, car, L)
        k2 = _rhs(s + 0.5 * h * k1, a, c, car, L)
        k3 = _rhs(s + 0.5 * h * k2, a, c, car, L)
        k4 = _rhs(s + h * k3, a, c, car, L)
        s = s + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        out[i + 1] = s
    return out


def _is_car(robot) -> bool:
    return isinstance(robot, S.Bicycle)


def _offsets(robot) -> np.ndarray:
    if _is_car(robot) and robot.footprint_offsets is not None:
        return np.array(robot.footprint_offsets, float)
    return np.zeros(1)


def _cmax(robot) -> float:
    return robot.steer_max if _is_car(robot) else robot.omega_max


def turn_rate(robot, fam: S.TurningBrakes, j: int) -> float:
    """``c_j`` from the family's definition (docstring of safety/turning.py)."""
    c = 0.0 if fam.turns == 1 else -_cmax(robot) + 2.0 * _cmax(robot) * j / (fam.turns - 1)
    assert c == pytest.approx(fam.rate(robot, j), abs=1e-15)
    return c


class Path:
    """A dense simulation: ``t`` (G,) from the path's start, states ``X`` (G, 4), the periods as
    (start time, start state, a, c, duration) for evaluation at any time, the stop time."""

    def __init__(self, robot, state):
        self.robot = robot
        self.car = _is_car(robot)
        self.L = robot.wheelbase if self.car else 1.0
        self.t = [np.zeros(1)]
        self.X = [np.asarray(state, float)[None, :].copy()]
        self.periods: list[tuple[float, np.ndarray, float, float, float]] = []
        self.now = 0.0

    @property
    def state(self) -> np.ndarray:
        return self.X[-1][-1]

    def hold(self, a: float, c: float, T: float) -> np.ndarray:
        """Apply ``(a, c)`` for ``T``; returns the end state (v snapped to 0 when it lands there)."""
        s = self.state.copy()
        v = s[3]
        pieces = [(a, c, T)]
        if a < 0.0 and v + a * T < 0.0 and v / -a < T * (1.0 - 1e-9):
            ts = v / -a                                     # the speed saturates inside the period
            pieces = [(a, c, ts), (0.0, c, T - ts)]
        for (aa, cc, TT) in pieces:
            n = max(2, self._steps(s, aa, cc, TT))
            Y = _rk4(s, aa, cc, TT, n, self.car, self.L)
            if pieces[0][2] != T and aa < 0.0:
                Y[-1, 3] = 0.0                              # the stop
            self.periods.append((self.now, s.copy(), aa, cc, TT))
            self.t.append(self.now + np.linspace(0.0, TT, n + 1)[1:])
            self.X.append(Y[1:])
            self.now += TT
            s = Y[-1].copy()
        if abs(s[3]) <= 1e-12 * max(abs(v), abs(a) * T, 1e-300):
            s[3] = 0.0                                      # landed at rest (the last brake period)
            self.X[-1][-1, 3] = 0.0
        return s

    def _steps(self, s, a, c, T) -> int:
        """RK4 steps for a piece: at least N_FINE per period, and at most 5 mrad of turn per step."""
        vtop = max(s[3], s[3] + a * T, 0.0)
        rate = abs(vtop * math.tan(c) / self.L) if self.car else abs(c)
        return max(1, int(math.ceil(N_FINE * T / self.robot.dt)), int(math.ceil(rate * T / 5e-3)))

    def at(self, t: float) -> np.ndarray:
        """The state at time ``t`` in [0, now] by the same RK4 (step <= dt / N_FINE)."""
        for (t0, s0, a, c, T) in self.periods:
            if t <= t0 + T:
                tau = min(max(t - t0, 0.0), T)
                if tau == 0.0:
                    return s0.copy()
                return _rk4(s0, a, c, tau, self._steps(s0, a, c, tau), self.car, self.L)[-1]
        return self.state.copy()

    def done(self):
        self.tt = np.concatenate(self.t)
        self.XX = np.concatenate(self.X)
        return self


def simulate_maneuver(robot, fam: S.TurningBrakes, state, maneuver) -> Path:
    """Maneuver ``(j, k)`` from its definition: ``k`` periods of ``(0, c_j)``, then
    ``(-min(a_max, v/dt), c_j)`` per period until ``v = 0``, then rest."""
    j, k = maneuver
    c = turn_rate(robot, fam, j)
    p = Path(robot, state)
    for _ in range(k):
        p.hold(0.0, c, robot.dt)
    guard = 0
    while p.state[3] > 0.0:
        v = p.state[3]
        p.hold(-min(robot.a_max, v / robot.dt), c, robot.dt)
        guard += 1
        assert guard <= 100000
    return p.done()


def simulate_control(robot, state, control) -> Path:
    p = Path(robot, state)
    p.hold(float(control[0]), float(control[1]), robot.dt)
    return p.done()


def centres(robot, X: np.ndarray) -> np.ndarray:
    """Disk centres (..., D, 2) of states X (..., 4)."""
    o = _offsets(robot)
    c, s = np.cos(X[..., 2:3]), np.sin(X[..., 2:3])
    return np.stack([X[..., 0:1] + o * c, X[..., 1:2] + o * s], axis=-1)


# ---------------------------------------------------------------------------------------------
# true clearances
# ---------------------------------------------------------------------------------------------
def radius(o, t):
    """``r(t) = min(r + g t, max_radius)`` (docs/contract.md §12.1), vectorised."""
    t = np.asarray(t, float)
    r = o.radius + o.growth * t
    return r if o.max_radius is None else np.minimum(r, o.max_radius)


def _ray_distance(p, b, w) -> float:
    """Exact inf over s >= 0 of |p - (b + w s)| (the direction normalised first: a tiny velocity
    still sweeps the whole ray)."""
    q = np.asarray(p, float) - np.asarray(b, float)
    U = float(np.hypot(*w))
    if U == 0.0:
        return float(np.hypot(*q))
    e = np.asarray(w, float) / U
    s = max(0.0, float(q @ e))
    return float(np.hypot(*(q - s * e)))


def _segment_distance(p, a, b) -> float:
    ab = b - a
    den = float(ab @ ab)
    s = 0.0 if den == 0.0 else min(1.0, max(0.0, float((p - a) @ ab) / den))
    return float(np.hypot(*(p - a - s * ab)))


def _linear_piece_min(p, o, ta: float, tb: float, ba, w) -> float:
    """Exact inf over t in [ta, tb] (tb may be inf) of ``f(t) = |p - (ba + w (t - ta))| - r(t)``.

    ``f`` is convex on the piece (the norm of an affine map minus the concave ``r(t) = min(r + g t,
    cap)``), so its least value is at an end, at the kink ``tc`` where the cap is reached, or at a
    stationary point of one of its two smooth branches (closed forms below, clamped to the branch)."""
    p, ba, w = (np.asarray(q, float) for q in (p, ba, w))
    z0 = p - ba
    U = float(np.hypot(*w))
    g, r0 = float(o.growth), float(o.radius)
    cap = o.max_radius if g > 0.0 else r0
    assert cap is not None
    with np.errstate(over="ignore", divide="ignore"):
        tc = (cap - r0) / g if g > 0.0 else -math.inf      # r(t) = cap from tc on
    tc = max(tc, 0.0) if g > 0.0 else -math.inf

    def f(t: float) -> float:
        if math.isinf(t):
            return math.inf if U > 0.0 else float(np.hypot(*z0)) - cap
        rr = min(r0 + g * t, cap)
        with np.errstate(over="ignore", invalid="ignore"):
            d = float(np.hypot(*(z0 - w * (t - ta))))
        return d - rr

    cands = [ta, tb]
    if ta < tc < tb:
        cands.append(tc)
    if U > 0.0:
        e = w / U
        tau0 = float(z0 @ e) / U                            # closest approach of the centres
        perp = float(np.hypot(*(z0 - e * float(z0 @ e))))
        lo, hi = max(ta, tc), tb                            # the capped branch: |z| least at tau0
        if lo <= hi:
            cands.append(min(max(ta + tau0, lo), hi))
        lo, hi = ta, min(tb, tc)                            # the growing branch: f' = U^2 (tau - tau0) / |z| - g
        if g > 0.0 and lo <= hi and U > g:
            q = g / U
            den = U * math.sqrt((1.0 - q) * (1.0 + q))
            lag = 0.0 if perp == 0.0 else (perp * q / den if den > 0.0 else math.inf)
            cands.append(min(max(ta + tau0 + lag, lo), hi))
    return min(f(t) for t in cands)


def rest_clearance(robot, stops: np.ndarray, o, t_stop: float) -> float:
    """Exact inf over t >= t_stop of the clearance between the resting disks ``stops`` (D, 2) and
    obstacle ``o`` (model time)."""
    best = math.inf
    for p in stops:
        if isinstance(o, S.LinearPrediction):
            d = _linear_piece_min(p, o, t_stop, math.inf, o.positions([t_stop])[0], o.velocity)
        elif isinstance(o, S.SampledPrediction):
            T, P = o.times, o.samples
            d = math.inf
            for i in range(len(T) - 1):
                if T[i + 1] <= t_stop:
                    continue
                ta = max(T[i], t_stop)
                w = (P[i + 1] - P[i]) / (T[i + 1] - T[i])
                d = min(d, _linear_piece_min(p, o, ta, T[i + 1], o.positions([ta])[0], w))
            ta = max(T[-1], t_stop)
            d = min(d, _linear_piece_min(p, o, ta, math.inf, o.positions([ta])[0], o.tail_velocity))
        elif isinstance(o, S.PeriodicPrediction):
            rmax = o.radius if o.growth == 0.0 else o.max_radius
            if o.speed == 0.0:
                d = float(np.hypot(*(p - o.positions([0.0])[0]))) - rmax
            else:                 # every point of the closed path is visited again and again
                V = np.vstack([o.vertices, o.vertices[:1]])
                d = min(_segment_distance(p, V[i], V[i + 1]) for i in range(len(V) - 1)) - rmax
        else:  # pragma: no cover
            raise AssertionError(type(o))
        best = min(best, d - robot.radius)
    return best


class Truth:
    """The true clearance of a dense path against a world (model time ``t0`` at the path's start):
    ``moving`` (obstacles, fine samples refined near ``floor``), ``walls`` and ``rest`` (exact)."""

    def __init__(self, robot, path: Path, world: S.WorldModel, t0: float = 0.0, rest: bool = True,
                 floor: float = -math.inf):
        self.robot, self.path, self.world, self.t0 = robot, path, world, t0
        r = robot.radius
        C = centres(robot, path.XX)                                      # (G, D, 2)
        t = path.tt
        h = robot.dt / N_FINE
        o_abs = np.abs(_offsets(robot))
        # the robot's fastest disk (a crude bound for choosing what to refine only)
        vtop = float(path.XX[:, 3].max()) if len(t) else 0.0
        rate = vtop * math.tan(_cmax(robot)) / robot.wheelbase if self.car else robot.omega_max
        Ltop = vtop + rate * float(o_abs.max())
        self.moving = math.inf
        self.where = None
        # the passive notion: nothing to check for a maneuver without a moving phase (a robot at rest
        # that stays at rest: a collision then is not the robot's, docs/contract.md §12.2)
        obstacles = world.obstacles if (rest or path.periods) else ()
        for i, o in enumerate(obstacles):
            B = o.positions(t0 + t)
            cl = np.hypot(C[..., 0] - B[:, None, 0], C[..., 1] - B[:, None, 1]) - r - radius(o, t0 + t)[:, None]
            slack = (Ltop + o.speed_bound + o.growth) * h
            for d in range(C.shape[1]):
                g = int(np.argmin(cl[:, d]))
                val = float(cl[g, d])
                # refine every local minimum that might dip below the floor between samples
                col = cl[:, d]
                loc = np.nonzero((col <= np.roll(col, 1)) & (col <= np.roll(col, -1)) & (col < floor + slack))[0]
                for g2 in loc[np.argsort(col[loc])][:8]:
                    val = min(val, self._refine(lambda s, tt, i=i, d=d: self._pair(s, tt, i, d), int(g2)))
                if val < self.moving:
                    self.moving, self.where = val, ("obstacle", i, "disk", d, float(t[g]))
        self.walls = math.inf
        ws = world.workspace
        if ws is not None:
            sides = [C[..., 0] - r - ws.xmin, C[..., 1] - r - ws.ymin, ws.xmax - C[..., 0] - r, ws.ymax - C[..., 1] - r]
            for k, col2 in enumerate(sides):
                for d in range(C.shape[1]):
                    col = col2[:, d]
                    val = float(col.min())
                    loc = np.nonzero((col <= np.roll(col, 1)) & (col <= np.roll(col, -1)) & (col < floor + Ltop * h))[0]
                    for g2 in loc[np.argsort(col[loc])][:8]:
                        val = min(val, self._refine(lambda s, tt, k=k, d=d: self._wall(s, k, d), int(g2)))
                    self.walls = min(self.walls, val)
        self.rest = math.inf
        if rest:
            stops = centres(robot, path.XX[-1])
            for o in world.obstacles:
                self.rest = min(self.rest, rest_clearance(robot, stops, o, t0 + path.now))
        self.value = min(self.moving, self.walls, self.rest)

    @property
    def car(self) -> bool:
        return _is_car(self.robot)

    def _pair(self, s, tt, i, d) -> float:
        o = self.world.obstacles[i]
        c = centres(self.robot, s)[d]
        b = o.positions([self.t0 + tt])[0]
        return float(np.hypot(*(c - b))) - self.robot.radius - float(radius(o, self.t0 + tt))

    def _wall(self, s, k, d) -> float:
        ws, r = self.world.workspace, self.robot.radius
        c = centres(self.robot, s)[d]
        return [c[0] - r - ws.xmin, c[1] - r - ws.ymin, ws.xmax - c[0] - r, ws.ymax - c[1] - r][k]

    def _refine(self, f, g: int) -> float:
        t = self.path.tt
        lo, hi = t[max(g - 1, 0)], t[min(g + 1, len(t) - 1)]
        if not hi > lo:
            return math.inf
        fun = lambda tt: f(self.path.at(tt), tt)     # noqa: E731
        res = minimize_scalar(fun, bounds=(lo, hi), method="bounded", options={"xatol": 1e-13})
        return float(res.fun)


def describe(robot, world, state, extra="") -> str:
    return f"robot={robot!r}\nworld={world.to_dict()!r}\nstate={list(map(float, state))!r} {extra}"


def test_the_simulator_agrees_with_a_closed_form_circle():
    """Self-check of the adversary: a cruise at constant (v, omega) is a circle of radius v / omega
    (closed form), and a straight brake from v stops after exactly the sum of the period distances."""
    robot = S.Unicycle(0.5, 2.0, 1.5, 0.1, 3.0)
    p = Path(robot, [1.0, 2.0, 0.3, 2.0])
    for _ in range(7):
        p.hold(0.0, 1.5, 0.1)
    p.done()
    R = 2.0 / 1.5
    cx, cy = 1.0 - R * math.sin(0.3), 2.0 + R * math.cos(0.3)
    th = 0.3 + 1.5 * p.tt
    want = np.stack([cx + R * np.sin(th), cy - R * np.cos(th)], axis=1)
    assert np.abs(p.XX[:, :2] - want).max() < 1e-11
    fam = S.TurningBrakes(1, 0)
    q = simulate_maneuver(robot, fam, [0.0, 0.0, 0.0, 2.7], (0, 0))
    v, dist = 2.7, 0.0
    while v > 0:
        a = min(2.0, v / 0.1)
        dist += v * 0.1 - 0.5 * a * 0.01
        v = 0.0 if v <= 0.2 else v - 0.2
    assert q.XX[-1, 0] == pytest.approx(dist, abs=1e-11) and q.XX[-1, 3] == 0.0 and len(q.periods) == 14
    # a car on a steady turn: a circle of radius L / tan(delta) about the rear axle
    car = S.Bicycle(0.5, 2.5, 1.0, 0.6, 0.2, 3.0, footprint=(-1.0, 0.0, 3.0))
    p = Path(car, [0.0, 0.0, 0.0, 2.0])
    for _ in range(5):
        p.hold(0.0, 0.6, 0.2)
    p.done()
    R = 2.5 / math.tan(0.6)
    th = 2.0 * p.tt / R
    assert np.abs(p.XX[:, 0] - R * np.sin(th)).max() < 1e-11
    assert np.abs(p.XX[:, 1] - R * (1 - np.cos(th))).max() < 1e-11
    # a stop inside a period: the path is split there, the speed never reverses
    p = simulate_control(car, [0.0, 0.0, 0.0, 0.15], [-1.0, 0.0])
    assert p.XX[:, 3].min() == 0.0 and p.XX[-1, 0] == pytest.approx(0.15 ** 2 / 2, abs=1e-12)
    assert len(p.periods) == 2 and p.periods[1][0] == pytest.approx(0.15)


def test_the_exact_rest_phase_agrees_with_brute_force():
    """Self-check of the adversary's rest phase: the closed-form least clearance of a linear piece
    (with a growing capped radius) is never above a dense brute-force scan, and close to it."""
    rng = np.random.default_rng(7)
    for it in range(300):
        g = [0.0, rng.uniform(0.0, 3.0), rng.uniform(0.05, 0.3)][it % 3]
        r0 = rng.uniform(0.2, 2.0)
        cap = r0 + rng.uniform(0.0, 3.0)
        w = rng.normal(size=2) * rng.choice([0.0, 0.3, 1.0, 3.0])
        o = S.LinearPrediction(rng.uniform(-5, 5, 2), w, r0, g, cap if g > 0 else None)
        p = rng.uniform(-5, 5, 2)
        ta = rng.uniform(0.0, 5.0)
        tb = ta + rng.uniform(0.0, 10.0) if it % 2 else math.inf
        got = _linear_piece_min(p, o, ta, tb, o.positions([ta])[0], w)
        U2 = float(w @ w)
        tau0 = float((p - o.positions([ta])[0]) @ w) / U2 if U2 > 0 else 0.0
        tc = (cap - r0) / g if g > 0 else 0.0
        T = np.linspace(ta, ta + max(60.0, tc + 10.0, tau0 + 10.0) if math.isinf(tb) else tb, 200001)
        brute = float((np.hypot(*(p - o.positions(T)).T) - radius(o, T)).min())
        if math.isinf(tb) and U2 == 0.0:
            brute = min(brute, float(np.hypot(*(p - o.position0)) - o.rest_radius))
        assert got <= brute + 1e-12
        assert got >= brute - (float(np.sqrt(U2)) + g) * (T[1] - T[0]), (it, got, brute)


# ---------------------------------------------------------------------------------------------
# 1. properties
# ---------------------------------------------------------------------------------------------
# -- adversarial worlds: an obstacle moved so that it grazes the simulated path -------------------
def translated(o, dv) -> S.Prediction:
    """``o`` moved rigidly by ``dv`` (its whole motion), same radius and growth law."""
    d = o.to_dict()
    key = {"linear": "position", "sampled": "positions", "periodic": "vertices"}[d["kind"]]
    d[key] = (np.asarray(d[key], float) + np.asarray(dv, float)).tolist()
    return S.prediction_from_dict(d)


def closest(robot, path: Path, o, t0: float):
    """(clearance, time, unit vector from the obstacle's centre to the disk) at the fine sample of
    least clearance between obstacle ``o`` and any disk of the path."""
    C = centres(robot, path.XX)
    B = o.positions(t0 + path.tt)
    diff = C - B[:, None, :]
    cl = np.hypot(diff[..., 0], diff[..., 1]) - robot.radius - radius(o, t0 + path.tt)[:, None]
    g, d = np.unravel_index(int(np.argmin(cl)), cl.shape)
    u = diff[g, d] / max(float(np.hypot(*diff[g, d])), 1e-300)
    return float(cl[g, d]), float(path.tt[g]), u


def fastest_disk(robot, path: Path) -> float:
    """A bound on the speed of every disk along the path [m/s] (v + |theta'| |offset|)."""
    vtop = float(path.XX[:, 3].max())
    rate = vtop * math.tan(_cmax(robot)) / robot.wheelbase if _is_car(robot) else robot.omega_max
    return vtop + rate * float(np.abs(_offsets(robot)).max())


def grazed(robot, path: Path, world: S.WorldModel, t0: float, which: int, gap: float, wall: int | None,
           relative: float = 0.0, substeps: int = S.DEFAULT_SUBSTEPS, alone: bool = False):
    """``world`` with obstacle ``which`` moved so that its least clearance to the path is ``gap``
    plus ``relative`` times the slack of the Lipschitz bound, ``(L + w) h / 2`` (at a fine sample;
    it may dip a little lower between samples), and as workspace a box whose side ``wall`` (0..3:
    xmin, ymin, xmax, ymax) is ``gap`` (plus ``relative L h / 2``) from the path's extreme disk, the
    others 50 m away (None: no workspace). ``alone``: drop the other obstacles."""
    obs = list(world.obstacles)
    h = robot.dt / substeps
    L = fastest_disk(robot, path)
    if obs:
        i = which % len(obs)
        c, _, u = closest(robot, path, obs[i], t0)
        want = gap + relative * 0.5 * h * (L + obs[i].speed_bound + obs[i].growth)
        obs[i] = translated(obs[i], (c - want) * u)
        if alone:                             # the grazing obstacle only
            obs = [obs[i]]
    gap = gap + relative * 0.5 * h * L
    ws = None                                 # the workspace is only the grazing wall's
    if wall is not None:
        C = centres(robot, path.XX).reshape(-1, 2)
        r = robot.radius
        lo = C.min(axis=0) - r - 50.0
        hi = C.max(axis=0) + r + 50.0
        box = [lo[0], lo[1], hi[0], hi[1]]
        box[wall] = (C[:, wall % 2].min() - r - gap) if wall < 2 else (C[:, wall % 2].max() + r + gap)
        ws = S.Workspace(*box)
    return S.WorldModel(obs, ws)


def rest_grazed(robot, path: Path, world: S.WorldModel, t0: float, which: int, gap: float, lag: float):
    """``world`` with its ``which``-th linear obstacle moved so that it passes a resting disk at a
    clearance ``gap`` at ``lag`` after the stop (its closest approach: the rest phase decides)."""
    obs = list(world.obstacles)
    lin = [i for i, o in enumerate(obs) if isinstance(o, S.LinearPrediction)]
    if not lin:
        return world
    i = lin[which % len(lin)]
    o = obs[i]
    stops = centres(robot, path.XX[-1])
    p = stops[which % len(stops)]
    tc = t0 + path.now + lag
    U = float(np.hypot(*o.velocity))
    n = np.array([-o.velocity[1], o.velocity[0]]) / U if U > 0.0 else np.array([1.0, 0.0])
    target = p + (robot.radius + float(radius(o, tc)) + gap) * n
    obs[i] = translated(o, target - o.positions([tc])[0])
    return S.WorldModel(obs, world.workspace)


GAPS = st.sampled_from([0.0, 1e-3]) | st.floats(0.0, 0.3)
#: the clearance of a grazing obstacle in units of the Lipschitz bound's slack (0: ``gap`` alone)
RELATIVE = st.just(0.0) | st.floats(0.8, 2.5)


FAMILIES = st.builds(S.TurningBrakes, st.sampled_from([1, 3, 5, 9]), st.integers(0, 10))
ROBOTS = sst.unicycles() | sst.bicycles()
WORLDS = (sst.worlds() | sst.worlds(growth=(0.0, 1.5)) | sst.worlds(max_obstacles=6, kinds=("linear",), walls=True)
          | sst.worlds(region=(-4.0, -4.0, 4.0, 4.0), max_speed=15.0, radius=(0.1, 1.0)))


def _assert_below_truth(robot, world, state, bound, truth: Truth, what: str):
    assert truth.value >= bound - TOL, (
        f"{what}: certified {bound!r} but the dense simulation reaches {truth.value!r} (moving {truth.moving!r} "
        f"at {truth.where}, walls {truth.walls!r}, rest {truth.rest!r})\n" + describe(robot, world, state))


SUBSTEPS = st.sampled_from([S.DEFAULT_SUBSTEPS, 1, 2, 7])


@settings(max_examples=600, deadline=None)
@given(ROBOTS, WORLDS, FAMILIES, st.sampled_from([0, 1]), SUBSTEPS, st.data())
def test_a_certified_witness_never_collides(robot, world, fam, at, substeps, data):
    state = data.draw(sst.states(robot, world))
    chk = S.ICSChecker(robot, fam, substeps=substeps)
    v = chk.check(state, world, at_period=at)
    event("ICS" if v.is_ics else "certified")
    if v.is_ics:
        return
    assert v.clearance > chk.margin
    path = simulate_maneuver(robot, fam, state, v.witness)
    truth = Truth(robot, path, world, t0=at * robot.dt, floor=v.clearance)
    _assert_below_truth(robot, world, state, v.clearance, truth, f"check(at_period={at}) witness {v.witness}")
    assert truth.value > 0.0 and truth.walls > 0.0


@settings(max_examples=200, deadline=None)
@given(ROBOTS, sst.worlds(growth=(0.0, 2.0), uncapped=True) | sst.worlds(), FAMILIES, st.data())
def test_a_passive_witness_never_collides_while_moving(robot, world, fam, data):
    state = data.draw(sst.states(robot, world))
    chk = S.ICSChecker(robot, fam, notion="passive")
    v = chk.check(state, world)
    if v.is_ics:
        return
    path = simulate_maneuver(robot, fam, state, v.witness)
    truth = Truth(robot, path, world, rest=False, floor=v.clearance)
    _assert_below_truth(robot, world, state, v.clearance, truth, f"passive witness {v.witness}")


@settings(max_examples=400, deadline=None)
@given(ROBOTS, WORLDS, FAMILIES, st.data())
def test_every_maneuver_clearance_is_a_lower_bound(robot, world, fam, data):
    state = data.draw(sst.states(robot, world))
    chk = S.ICSChecker(robot, fam)
    for m in data.draw(st.lists(st.sampled_from(fam.maneuvers), min_size=1, max_size=3, unique=True)):
        c = chk.maneuver_clearance(state, m, world)
        path = simulate_maneuver(robot, fam, state, m)
        truth = Truth(robot, path, world, floor=c)
        _assert_below_truth(robot, world, state, c, truth, f"maneuver_clearance{m}")


@settings(max_examples=500, deadline=None)
@given(ROBOTS, WORLDS, SUBSTEPS, st.none() | st.tuples(st.integers(0, 5), GAPS, st.none() | st.integers(0, 3),
                                                       RELATIVE, st.booleans()), st.data())
def test_every_transition_clearance_is_a_lower_bound(robot, world, substeps, graze, data):
    state = data.draw(sst.states(robot, world))
    if data.draw(st.booleans()):
        state[3] = 0.0                                 # at rest: also the exact window clearance
    u = data.draw(sst.controls(robot))
    chk = S.ICSChecker(robot, S.TurningBrakes(3, 1), substeps=substeps)
    path = simulate_control(robot, state, u)
    if graze is not None:                              # an obstacle (and a wall) grazing the period's path
        which, gap, wall, rel, alone = graze
        world = grazed(robot, path, world, 0.0, which, gap, wall, rel, substeps, alone)
    c = chk.transition_clearance(state, u, world)
    truth = Truth(robot, path, world, rest=False, floor=c)
    _assert_below_truth(robot, world, state, c, truth, f"transition_clearance({list(u)})")


@settings(max_examples=1500, deadline=None)
@given(ROBOTS, WORLDS, FAMILIES, st.sampled_from([0, 1, 3]), st.integers(0, 5), GAPS,
       st.none() | st.integers(0, 3), SUBSTEPS, st.sampled_from(["ics", "passive"]),
       st.none() | st.sampled_from([0.0, 1.0]) | st.floats(0.0, 2.0), RELATIVE, st.booleans(), st.data())
def test_grazing_obstacles_and_walls(robot, world, fam, at, which, gap, wall, substeps, notion, lag, rel, alone,
                                     data):
    """The sharpest form of property 1: an obstacle (and a wall) is moved to graze the dense path of
    a maneuver at a clearance ``gap`` of 0 to 0.3 m, so that the certified bound must be tight and a
    wrong speed bound, offset, time alignment or growth shows up; or (``lag``) a linear obstacle
    passes a resting disk at ``gap``, ``lag`` periods after the stop."""
    state = data.draw(sst.states(robot, world))
    m = data.draw(st.sampled_from(fam.maneuvers))
    path = simulate_maneuver(robot, fam, state, m)
    t0 = at * robot.dt
    if lag is None:
        w2 = grazed(robot, path, world, t0, which, gap, wall, rel, substeps, alone)
    else:
        w2 = rest_grazed(robot, path, world, t0, which, gap, lag * robot.dt)
    chk = S.ICSChecker(robot, fam, substeps=substeps, notion=notion)
    rest = notion == "ics"
    if at == 0:
        c = chk.maneuver_clearance(state, m, w2)
        event("maneuver certified" if c > chk.margin else "maneuver refused")
        _assert_below_truth(robot, w2, state, c, Truth(robot, path, w2, rest=rest, floor=c),
                            f"grazed maneuver_clearance{m} ({notion})")
    v = chk.check(state, w2, hint=m, at_period=at)
    if v.is_ics:
        return
    event("hint certified" if v.witness == m else "another witness")
    if v.witness != m:
        path = simulate_maneuver(robot, fam, state, v.witness)
    truth = Truth(robot, path, w2, t0=t0, rest=rest, floor=v.clearance)
    _assert_below_truth(robot, w2, state, v.clearance, truth,
                        f"grazed check(at_period={at}, {notion}) witness {v.witness}")
    assert truth.value > 0.0


# ---------------------------------------------------------------------------------------------
# 2. IPOPT minimum distances along a certified witness (CasADi, CVODES integrator of the ODE)
# ---------------------------------------------------------------------------------------------
_SOLVERS: dict = {}


def _casadi_solver(robot):
    """(F, S): ``F`` the CVODES flow over a scaled time (``p = (a, c, T)``: the state ``T`` after
    ``x0``); ``S`` IPOPT minimising the squared distance between a disk (offset ``P[6]``) and a
    linear obstacle (``b0 + w tau``) over ``tau`` in one period."""
    car = _is_car(robot)
    key = ("car", robot.wheelbase) if car else ("unicycle",)
    got = _SOLVERS.get(key)
    if got is None:
        x = ca.SX.sym("x", 4)
        p = ca.SX.sym("p", 3)
        th_dot = x[3] * ca.tan(p[1]) / robot.wheelbase if car else p[1]
        ode = p[2] * ca.vertcat(x[3] * ca.cos(x[2]), x[3] * ca.sin(x[2]), th_dot, p[0])
        F = ca.integrator("F", "cvodes", {"x": x, "p": p, "ode": ode}, 0.0, 1.0,
                          {"abstol": 1e-13, "reltol": 1e-13})
        tau = ca.MX.sym("tau")
        P = ca.MX.sym("P", 11)                  # x0 (4), a, c, offset, b0 (2), w (2)
        xf = F(x0=P[0:4], p=ca.vertcat(P[4], P[5], tau))["xf"]
        cen = xf[0:2] + P[6] * ca.vertcat(ca.cos(xf[2]), ca.sin(xf[2]))
        rel = cen - (P[7:9] + P[9:11] * tau)
        solver = ca.nlpsol("S", "ipopt", {"x": tau, "p": P, "f": ca.sumsqr(rel)},
                           {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-14,
                            "ipopt.bound_relax_factor": 0.0, "ipopt.hessian_approximation": "limited-memory"})
        got = _SOLVERS[key] = (F, solver)
    return got


def ipopt_minima(robot, fam, state, maneuver, world, t0=0.0):
    """For each period of the maneuver (controls re-derived from the definition, start states by the
    CVODES flow), the least clearance of every disk to every (linear) obstacle: IPOPT from three
    starts, and the period's ends. Returns the overall least clearance."""
    F, solver = _casadi_solver(robot)
    j, k = maneuver
    c = turn_rate(robot, fam, j)
    dt = robot.dt
    x = np.asarray(state, float).copy()
    best = math.inf
    p = 0
    while p < k or x[3] > 0.0:
        a = 0.0 if p < k else -min(robot.a_max, x[3] / dt)
        for o in world.obstacles:
            R = robot.radius + o.radius
            b0 = o.positions([t0 + p * dt])[0]
            for off in _offsets(robot):
                P = list(x) + [a, c, off] + list(b0) + list(o.velocity)
                for start in (0.1 * dt, 0.5 * dt, 0.9 * dt):
                    # whatever IPOPT's status, its point is in [0, dt] and its value is attained
                    sol = solver(x0=start, p=P, lbx=0.0, ubx=dt)
                    tau, f = float(sol["x"]), float(sol["f"])
                    assert 0.0 <= tau <= dt and math.isfinite(f)
                    best = min(best, math.sqrt(max(f, 0.0)) - R)
        xn = np.array(F(x0=ca.DM(list(x)), p=ca.DM([a, c, dt]))["xf"]).ravel()
        if abs(xn[3]) <= 1e-12 * max(abs(x[3]), abs(a) * dt, 1e-300):
            xn[3] = 0.0       # landed at rest: the rule of Path.hold (a random CI run found a cruise at
            #                   5e-324 m/s that Path.hold snapped to rest and this loop braked once more)
        x = xn
        p += 1
        assert p <= 400
    return best, p


@settings(max_examples=40, deadline=None)
@given(sst.unicycles(a_max=(2.0, 5.0), dt=(0.15, 0.25), v_max=(0.5, 3.0)) |
       sst.bicycles(a_max=(2.0, 5.0), dt=(0.15, 0.25), v_max=(0.5, 3.0)),
       st.builds(S.WorldModel, st.lists(sst.linear_predictions(radius=(0.3, 1.5)), min_size=1, max_size=2)),
       st.floats(0.0, 0.4), st.data())
def test_ipopt_minimum_distance_is_never_below_the_certificate(robot, world, gap, data):
    fam = S.TurningBrakes(5, 3)
    state = data.draw(sst.states(robot, world))
    m = data.draw(st.sampled_from(fam.maneuvers))
    # make it tight: one obstacle grazes the maneuver's dense path (this file's simulator) at ``gap``
    w2 = grazed(robot, simulate_maneuver(robot, fam, state, m), world, 0.0, 0, gap, None)
    chk = S.ICSChecker(robot, fam)
    v = chk.check(state, w2, hint=m)
    event("ICS" if v.is_ics else "certified")
    if v.is_ics:
        return
    low, n = ipopt_minima(robot, fam, state, v.witness, w2)
    assert n == len(simulate_maneuver(robot, fam, state, v.witness).periods)
    assert low >= v.clearance - 1e-7, (low, v.clearance, describe(robot, w2, state, str(v.witness)))
    # and the two simulators agree: the dense (global) minimum is at most IPOPT's (local) one
    dense = Truth(robot, simulate_maneuver(robot, fam, state, v.witness), w2, rest=False, floor=low)
    assert dense.moving <= low + 1e-7


# ---------------------------------------------------------------------------------------------
# 3. hand-built adversarial cases
# ---------------------------------------------------------------------------------------------
def disk_clearances(robot, path: Path, o, times=None, t0=0.0) -> np.ndarray:
    """Clearance (G, D) of each disk to obstacle ``o`` at ``times`` (default: the fine samples)."""
    if times is None:
        t, X = path.tt, path.XX
    else:
        t = np.asarray(times, float)
        X = np.array([path.at(float(q)) for q in t])
    C = centres(robot, X)
    B = o.positions(t0 + t)
    return np.hypot(C[..., 0] - B[:, None, 0], C[..., 1] - B[:, None, 1]) - robot.radius - radius(o, t0 + t)[:, None]


def grid(robot, path: Path, substeps=S.DEFAULT_SUBSTEPS) -> np.ndarray:
    """The checker's sample times ``g dt / substeps`` over the moving phase."""
    return np.linspace(0.0, path.now, int(round(path.now / robot.dt)) * substeps + 1)


def _both_ways(robot, fam, state, m, hit_world, clear_world, *, notion="ics"):
    """``m`` collides under ``hit_world`` (dense simulation) and is not certified; under
    ``clear_world`` it is certified, truthfully. Returns the two truths."""
    chk = S.ICSChecker(robot, fam, notion=notion)
    path = simulate_maneuver(robot, fam, state, m)
    rest = notion == "ics"
    hit = Truth(robot, path, hit_world, rest=rest, floor=0.0)
    assert hit.value < -TOL, hit.value                                   # it really collides
    c_hit = chk.maneuver_clearance(state, m, hit_world)
    assert c_hit <= chk.margin, c_hit                                    # and is not certified
    v = chk.check(state, hit_world, hint=m)
    assert v.witness != m
    ok = Truth(robot, path, clear_world, rest=rest, floor=0.0)
    c_ok = chk.maneuver_clearance(state, m, clear_world)
    assert c_ok > chk.margin, c_ok                                       # the test can fail both ways
    assert ok.value >= c_ok - TOL
    v = chk.check(state, clear_world, hint=m)
    assert not v.is_ics and v.witness == m
    return hit, ok


def test_unicycle_arc_grazes_an_obstacle_between_two_samples():
    """A static obstacle just outside the circle of a turning unicycle, touching it 1 mm deep at a
    time half-way between two of the checker's samples: every sample clears it."""
    robot = S.Unicycle(0.5, 2.0, 1.0, 0.2, 2.0)
    fam = S.TurningBrakes(3, 5)
    m = (2, 5)                                        # c = +omega_max: a left circle of radius v / omega = 2
    state = np.array([0.0, 0.0, 0.0, 2.0])
    t_star = 0.525                                    # between the samples 0.5 and 0.55 (h = 0.05)
    phi = 1.0 * t_star
    P = np.array([2.0 * math.sin(phi), 2.0 - 2.0 * math.cos(phi)])
    n = np.array([math.sin(phi), -math.cos(phi)])     # outward normal of the circle at P
    R = 0.5 + 0.5
    make = lambda depth: S.WorldModel([S.LinearPrediction(P + n * (R - depth), (0.0, 0.0), 0.5)])   # noqa: E731
    hit_world, clear_world = make(1e-3), make(-0.2)
    path = simulate_maneuver(robot, fam, state, m)
    o = hit_world.obstacles[0]
    assert disk_clearances(robot, path, o, grid(robot, path)).min() > 5e-4   # a sampling-only check certifies it
    hit, ok = _both_ways(robot, fam, state, m, hit_world, clear_world)
    assert hit.moving == pytest.approx(-1e-3, abs=1e-9)                      # 1 mm deep, at t*
    assert hit.where[-1] == pytest.approx(t_star, abs=robot.dt / N_FINE)


def test_car_cut_in_inside_the_turn_hits_with_the_rear_disk_only():
    """Off-tracking: on a steady left turn the rear-axle disk runs on a circle of radius L / tan(delta)
    = 3 m, the front disk (4 m ahead) on one of 5 m. An obstacle inside the turn is touched by the
    rear disk only - between two samples - while the front disk clears it by metres."""
    L = 2.5
    steer = math.atan(L / 3.0)
    robot = S.Bicycle(0.5, L, 2.0, steer, 0.2, 2.0, footprint=(0.0, 4.0))
    fam = S.TurningBrakes(3, 5)
    m = (2, 5)
    state = np.array([0.0, 0.0, 0.0, 2.0])
    rate = 2.0 / 3.0                                  # theta' = v / R_turn
    t_star = 0.525
    phi = rate * t_star
    centre = np.array([0.0, 3.0])
    rear = centre + 3.0 * np.array([math.sin(phi), -math.cos(phi)])
    inward = (centre - rear) / 3.0
    R = 0.5 + 0.4
    make = lambda depth: S.WorldModel([S.LinearPrediction(rear + inward * (R - depth), (0.0, 0.0), 0.4)])  # noqa: E731
    hit_world, clear_world = make(1e-4), make(-0.25)
    path = simulate_maneuver(robot, fam, state, m)
    o = hit_world.obstacles[0]
    cl = disk_clearances(robot, path, o)
    assert cl[:, 0].min() < -5e-5 and cl[:, 1].min() > 2.0       # the rear disk collides, the front clears
    assert disk_clearances(robot, path, o, grid(robot, path)).min() > 0.0   # and no sample shows it
    # (a check of the front disk alone would certify it: the footprint's rear disk must fail it)
    hit, ok = _both_ways(robot, fam, state, m, hit_world, clear_world)
    assert hit.where[1] == 0 and hit.where[3] == 0


def test_car_rear_overhang_swings_out_into_an_obstacle():
    """Rear swing: turning left, a disk 1 m behind the rear axle moves right (outwards) first, by
    ~0.2 m, into an obstacle that the car's other disks and its straight-line sweep clear."""
    robot = S.Bicycle(0.6, 2.0, 2.0, 0.7, 0.2, 2.0, footprint=(-1.0, 1.0, 3.0))
    fam = S.TurningBrakes(3, 5)
    m = (2, 5)
    state = np.array([0.0, 0.0, 0.0, 2.0])
    Rt = robot.wheelbase / math.tan(0.7)
    swing = Rt - math.hypot(Rt, 1.0)                 # the lowest y of the rear disk's circle (< 0)
    R = 0.6 + 0.4
    make = lambda depth: S.WorldModel([S.LinearPrediction((0.0, swing - (R - depth)), (0.0, 0.0), 0.4)])  # noqa: E731
    hit_world, clear_world = make(2e-3), make(-0.25)
    path = simulate_maneuver(robot, fam, state, m)
    o = hit_world.obstacles[0]
    cl = disk_clearances(robot, path, o)
    assert cl[:, 0].min() == pytest.approx(-2e-3, abs=1e-6)          # the rear disk swings into it
    assert cl[:, 1:].min() > 0.3                                     # the others clear it
    assert cl[0, 0] > 0.0                                            # and it starts clear
    # the straight-line sweep of the rear disk (no turn) clears it too
    straight = simulate_maneuver(robot, fam, state, (1, 5))
    assert disk_clearances(robot, straight, o)[:, 0].min() > 0.1
    _both_ways(robot, fam, state, m, hit_world, clear_world)


_CAR_OFFSETS, _CAR_RADIUS = S.car_footprint(4.0, 1.8, 0.75)


@pytest.mark.parametrize("robot", [S.Unicycle(0.5, 2.0, 1.0, 0.2, 3.0),
                                   S.Bicycle(_CAR_RADIUS, 2.7, 2.0, 0.5, 0.2, 3.0, footprint=_CAR_OFFSETS)],
                         ids=["unicycle", "car"])
def test_a_wall_exactly_at_the_braking_distance(robot):
    """Straight at 2.7 m/s towards the wall x = xmax: the brake's stop (7 periods, the last one
    at -v/dt = -1.5 m/s^2) puts the front disk exactly on the wall (not certified: clearance 0), 1 um into it
    (ICS), or 5 cm before it (certified)."""
    fam = S.TurningBrakes(1, 0)
    state = np.array([0.0, 5.0, 0.0, 2.7])
    path = simulate_maneuver(robot, fam, state, (0, 0))
    assert len(path.periods) == 7 and path.periods[-1][2] == pytest.approx(-1.5)
    front = float(centres(robot, path.XX[-1])[:, 0].max())
    chk = S.ICSChecker(robot, fam)
    for gap, certified in ((0.0, False), (-1e-6, False), (0.05, True)):
        world = S.WorldModel([], S.Workspace(-20.0, -20.0, front + robot.radius + gap, 20.0))
        truth = Truth(robot, path, world, floor=0.0)
        assert truth.walls == pytest.approx(gap, abs=1e-9)
        c = chk.maneuver_clearance(state, (0, 0), world)
        v = chk.check(state, world)
        assert (c > chk.margin) == certified and v.is_ics == (not certified), (gap, c)
        if certified:
            assert truth.value >= v.clearance - TOL and v.clearance > 0.04    # the last intervals' slack


def _static(p, r, **kw):
    return S.LinearPrediction(p, (0.0, 0.0), r, **kw)


@pytest.mark.parametrize("case", ["at rest", "driving away", "obstacle leaving", "car rear disk"])
def test_a_robot_starting_in_contact_is_ics(case):
    """Touching an obstacle at t = 0 (centre distance exactly r_A + r_i) is a collision at t = 0:
    no maneuver can be certified under the "ics" notion, whatever it does next; 10 cm apart, the
    same state is certified (at rest: by the exact rest clearance)."""
    uni = S.Unicycle(0.5, 2.0, 1.0, 0.2, 3.0)
    car = S.Bicycle(0.5, 2.5, 2.0, 0.6, 0.2, 3.0, footprint=(-1.0, 1.0, 3.0))
    robot, state, make = {
        "at rest": (uni, [0.0, 0.0, 0.3, 0.0], lambda g: [_static((1.0 + g, 0.0), 0.5)]),
        "driving away": (uni, [0.0, 0.0, math.pi, 2.0], lambda g: [_static((1.0 + g, 0.0), 0.5)]),
        "obstacle leaving": (uni, [0.0, 0.0, 0.0, 0.0],
                             lambda g: [S.LinearPrediction((0.0, 1.0 + g), (0.0, 3.0), 0.5)]),
        # the rear disk (offset -1: centre (-1, 0)) touches an obstacle behind; the car drives away
        "car rear disk": (car, [0.0, 0.0, 0.0, 1.0], lambda g: [_static((-2.0 - g, 0.0), 0.5)]),
    }[case]
    fam = S.TurningBrakes(9, 10)
    chk = S.ICSChecker(robot, fam)
    touching = S.WorldModel(make(0.0))
    assert Truth(robot, simulate_maneuver(robot, fam, state, (4, 0)), touching).value <= 1e-15
    v = chk.check(state, touching)
    assert v.is_ics, v
    assert all(chk.maneuver_clearance(state, m, touching) <= chk.margin for m in fam.maneuvers)
    apart = S.WorldModel(make(0.1))
    v = chk.check(state, apart)
    assert not v.is_ics
    truth = Truth(robot, simulate_maneuver(robot, fam, state, v.witness), apart, floor=v.clearance)
    assert truth.value >= v.clearance - TOL
    if case == "at rest":
        assert v.clearance == pytest.approx(0.1, abs=1e-12)


def test_a_growing_disk_collides_in_the_moving_phase_only_by_growing():
    """Straight past a static disk whose radius grows at 1 m/s from 0.3 m: the robot passes it at
    1.5 m (clear at the pass, r(0.5) = 0.8), but the disk keeps growing behind it and reaches the
    robot (4 cm deep at t = 0.9 s) before it stops when capped at 1.2 m; capped at 0.9 m it never
    does. A check that ignores
    the growth (or takes r(0)) certifies both."""
    robot = S.Unicycle(0.5, 2.0, 1.0, 0.2, 3.0)
    fam = S.TurningBrakes(1, 3)
    state = np.array([0.0, 0.0, 0.0, 2.0])
    hit = S.WorldModel([_static((1.0, 1.5), 0.3, growth=1.0, max_radius=1.2)])
    ok = S.WorldModel([_static((1.0, 1.5), 0.3, growth=1.0, max_radius=0.9)])
    for notion in ("ics", "passive"):
        h, _ = _both_ways(robot, fam, state, (0, 3), hit, ok, notion=notion)
        assert h.moving < -0.02 and h.where[-1] > 0.8           # after the pass, while still moving
    path = simulate_maneuver(robot, fam, state, (0, 3))
    assert disk_clearances(robot, path, _static((1.0, 1.5), 0.3)).min() > 0.4


def test_a_growing_disk_swallows_the_resting_robot_later():
    """The brake stops at (1, 0) after 1 s, 2 m from a static disk growing at 0.2 m/s from 0.3 m:
    clear while moving and at the stop (r(1) = 0.5), but capped at 1.6 m it reaches the resting
    robot at t = 6 s: not certified under "ics", certified under "passive"; capped at 1.4 m the rest
    clearance is exactly 0.1 m and "ics" certifies it."""
    robot = S.Unicycle(0.5, 2.0, 1.0, 0.2, 3.0)
    fam = S.TurningBrakes(1, 0)
    state = np.array([0.0, 0.0, 0.0, 2.0])
    hit = S.WorldModel([_static((1.0, 2.0), 0.3, growth=0.2, max_radius=1.6)])
    ok = S.WorldModel([_static((1.0, 2.0), 0.3, growth=0.2, max_radius=1.4)])
    h, good = _both_ways(robot, fam, state, (0, 0), hit, ok)
    assert h.moving > 0.5 and h.rest == pytest.approx(-0.1, abs=1e-12)
    assert good.rest == pytest.approx(0.1, abs=1e-12)
    assert S.ICSChecker(robot, fam).check(state, ok).clearance == pytest.approx(0.1, abs=1e-9)
    passive = S.ICSChecker(robot, fam, notion="passive")
    c = passive.maneuver_clearance(state, (0, 0), hit)
    moving = Truth(robot, simulate_maneuver(robot, fam, state, (0, 0)), hit, rest=False)
    assert c > passive.margin and moving.value >= c - TOL


@settings(max_examples=60, deadline=None)
@given(ROBOTS, FAMILIES, st.data())
def test_the_kernel_is_the_set_of_first_controls_of_the_definition(robot, fam, data):
    """``kernel(s)`` against the definition: the first control of every ``(j, k)`` - ``(0, c_j)`` for
    ``k >= 1``, ``(-min(a_max, v/dt), c_j)`` for ``k = 0`` - as a set, each in the control box."""
    state = data.draw(sst.states(robot, S.WorldModel([])))
    K = S.ICSChecker(robot, fam).kernel(state)
    v = float(state[3])
    want = set()
    for (j, k) in fam.maneuvers:
        a = 0.0 if (k > 0 or v == 0.0) else -min(robot.a_max, v / robot.dt)
        want.add((a, turn_rate(robot, fam, j)))
    got = {(float(a), float(c)) for a, c in K}
    assert len(got) == len(K) and got == want
    assert all(robot.control_ok(np.array(u)) for u in K)


def test_passive_transition_at_rest_outside_the_workspace_is_not_certified():
    robot = S.Unicycle(0.5, 2.0, 1.0, 0.2, 3.0)
    world = S.WorldModel([], S.Workspace(-10.0, -10.0, 10.0, 10.0))
    state = np.array([9.8, 0.0, 0.3, 0.0])                # the disk reaches x = 10.3: 0.3 m beyond the wall
    chk = S.ICSChecker(robot, S.TurningBrakes(), notion="passive")
    path = simulate_control(robot, state, [0.0, 0.5])
    truth = Truth(robot, path, world, rest=False)
    assert truth.walls == pytest.approx(-0.3, abs=1e-12)
    assert chk.maneuver_clearance(state, (4, 0), world) == pytest.approx(-0.3, abs=1e-12)
    assert chk.check(state, world).is_ics
    c = chk.transition_clearance(state, [0.0, 0.5], world)
    assert c <= truth.value + TOL, c                       # it said inf
    from proofs import ReferenceChecker
    assert ReferenceChecker(robot, notion="passive").transition_clearance(state, [0.0, 0.5], world) == pytest.approx(c)
    # the point mass, the same way (both engines and the reference)
    pm = S.PointMass(0.5, 2.0, 0.2, 3.0)
    for compiled in (True, False):
        got = S.ICSChecker(pm, notion="passive", compiled=compiled).transition_clearance([9.8, 0.0, 0.0, 0.0], [0.0, 0.0], world)
        assert got == pytest.approx(-0.3, abs=1e-12)
    assert ReferenceChecker(pm, notion="passive").transition_clearance([9.8, 0.0, 0.0, 0.0], [0.0, 0.0], world) == \
        pytest.approx(-0.3, abs=1e-12)


# ---------------------------------------------------------------------------------------------
# 4. the shared refutation of the heading models (safety._bodies_kernel._body_covered, T8)
# ---------------------------------------------------------------------------------------------
def _reach(robot, state, t, off):
    """``(q_d(t), r_d(t))``: the centre and radius of the disk that holds the disk at offset ``off``
    of every maneuver at time ``t`` (T8, heading models): ``q = p0 + (v0 t + o) e0``, ``r = (a + v0
    om) t^2 / 2 + |o| min(om t, 2)``, ``om`` the fastest turn at ``v0`` (the family's largest ``|c|``)."""
    v0, th0, a = float(state[3]), float(state[2]), robot.a_max
    c = _cmax(robot)
    om = abs(v0 * math.tan(c) / robot.wheelbase) if _is_car(robot) else abs(c)
    e0 = np.array([math.cos(th0), math.sin(th0)])
    q = np.asarray(state[:2], float) + (v0 * t + off) * e0
    return q, 0.5 * (a + v0 * om) * t * t + abs(off) * min(om * t, 2.0), om


@settings(max_examples=60, deadline=None)
@given(ROBOTS, st.sampled_from([1, 3, 5, 9]), st.integers(0, 6), st.floats(0.0, 1.0), st.floats(-math.pi, math.pi))
def test_every_heading_maneuver_stays_in_its_reach_disk(robot, turns, k, frac, th):
    """The lemma behind the heading models' shared refutation, on this file's own dense RK4 paths
    (not the library's flows): at every simulated time ``t`` - and at rest, three periods past the
    stop - every disk of every maneuver ``(j, k)`` is within ``r_d(t)`` of ``q_d(t)``
    (:func:`_reach`), and no maneuver is at rest before ``v0 / a_max``."""
    fam = S.TurningBrakes(turns, k)
    state = np.array([1.0, -2.0, th, frac * robot.v_max])
    offs = _offsets(robot)
    for mv in fam.maneuvers:
        path = simulate_maneuver(robot, fam, state, mv)
        t = np.concatenate([path.tt, path.now + np.arange(1, 31) * robot.dt / 10])
        X = np.concatenate([path.XX, np.broadcast_to(path.XX[-1], (30, 4))])
        cen = centres(robot, X)
        _, _, om = _reach(robot, state, 0.0, 0.0)
        e0 = np.array([math.cos(th), math.sin(th)])
        for d, off in enumerate(offs):
            q = state[None, :2] + (state[3] * t + off)[:, None] * e0[None, :]
            r = 0.5 * (robot.a_max + state[3] * om) * t * t + abs(off) * np.minimum(om * t, 2.0)
            gap = np.hypot(*(cen[:, d] - q).T)
            assert np.all(gap <= r * (1 + 1e-9) + 1e-9), (mv, d, float(np.max(gap - r)))
        assert path.now >= state[3] / robot.a_max * (1 - 1e-9)       # at rest no sooner than v0 / a


@settings(max_examples=150, deadline=None)
@given(ROBOTS, st.sampled_from(["ics", "passive"]), st.floats(0.05, 3.0), st.floats(-math.pi, math.pi),
       st.floats(0.0, 1.0), st.floats(0, 2 * np.pi), st.floats(0.0, 4.0), st.floats(0, 2 * np.pi),
       st.floats(0.3, 2.0), st.floats(-0.5, 0.05), st.floats(0.0, 0.8), st.booleans(), st.integers(0, 1),
       st.integers(0, 2), st.sampled_from([(3, 2), (5, 4), (1, 0)]))
def test_the_heading_refutation_refutes_only_what_every_maneuver_fails(robot, notion, t_star, th, frac, o_ang, o_speed,
                                                                       side, o_rad, off, growth, early, at, disk, shape):
    """``_body_covered`` says "every maneuver fails" only for a state in ICS_E: one obstacle passes
    ``q_d(t*)`` so that the reach disk of disk ``d`` is inside its disk (less the margin) give or
    take ``off`` metres; whenever the test fires, the vectorised engine (no shortcut) refutes every
    maneuver of the family one by one, and both engines' checks are ICS_E - from model time 0 or one
    period later. With ``early`` the passive notion's limit is probed (``t*`` past the earliest
    stop). The latest-failure rule must not take the shortcut: its latest first-failure time over
    E(s) is the vectorised engine's."""
    from safety import _bodies_kernel as BK
    fam = S.TurningBrakes(*shape)
    offs = _offsets(robot)
    d = disk % len(offs)
    a, dt = robot.a_max, robot.dt
    v0 = frac * robot.v_max
    if early and v0 > 0:
        t_star = v0 / a * (1.0 + t_star / 3.0)
    state = np.array([0.0, 0.0, th, v0])
    g = 0.0 if notion == "ics" else growth
    margin = S.DEFAULT_MARGIN
    t0 = at * dt
    q, r, om = _reach(robot, state, t_star, float(offs[d]))
    need = robot.radius + o_rad + g * (t0 + t_star) + margin - r
    assume(need > 0.0)
    b_star = q + (need - off) * np.array([np.cos(side), np.sin(side)]) if need - off > 0 else q
    vo = o_speed * np.array([np.cos(o_ang), np.sin(o_ang)])
    b0 = b_star - vo * (t0 + t_star)
    cap = None if g == 0.0 else o_rad + 5.0
    world = S.WorldModel([S.LinearPrediction(b0, vo, o_rad, growth=g, max_radius=cap),
                          S.LinearPrediction([30.0, 30.0], [-1.0, -1.0], 0.5)])
    chk = S.ICSChecker(robot, fam, notion=notion)
    m = chk.substeps
    periods = chk._periods(v0)
    B, w, R, rho, Rr = chk._compiled_world(world, periods + at, at)[:5]
    G = min(periods * m + 1, B.shape[1] - at * m)
    fired = BK._body_covered(0.0, 0.0, th, v0, a, om, offs, dt / m, at * m, G, B, R, rho, Rr, margin, np.arange(2), 2)
    event("fired" if fired else "not fired")
    if not fired:
        return
    vec = S.ICSChecker(robot, fam, notion=notion, compiled=False)
    shifted = world.shifted(t0) if at else world
    for mv in fam.maneuvers:
        assert vec.maneuver_clearance(state, tuple(mv), shifted) <= margin, mv
    assert vec.check(state, world, at_period=at).is_ics and chk.check(state, world, at_period=at).is_ics
    if at == 0:
        plan = fam.plan(robot, state)
        late = vec.failure_times(plan, world)[plan.admitted].max()
        assert chk._check_body_compiled(state, world, None, 0, latest=True) == pytest.approx(late, abs=1e-9)


@pytest.mark.parametrize("robot", [S.Unicycle(0.3, 2.0, 1.5, 0.1, 3.0),
                                   S.Bicycle(1.12, 2.5, 2.0, 0.5, 0.1, 3.0, footprint=(-0.08, 1.25, 2.58))],
                         ids=["unicycle", "car"])
def test_the_heading_refutation_fires_on_a_head_on_obstacle(robot):
    """A deterministic case the refutation must take (so the property above cannot pass by never
    firing): at 2 m/s straight ahead, a 1.5 m disk closing at 2 m/s from 3 m ahead of the front disk
    (every maneuver of the family is refuted, by either engine); from 12 m it does not fire."""
    from safety import _bodies_kernel as BK
    chk, vec = S.ICSChecker(robot), S.ICSChecker(robot, compiled=False)
    offs = _offsets(robot)
    front = float(offs.max())
    s = np.array([0.0, 0.0, 0.0, 2.0])
    _, _, om = _reach(robot, s, 0.0, 0.0)
    for x0, expect in ((front + 3.0, True), (front + 12.0, False)):
        world = S.WorldModel([S.LinearPrediction([x0, 0.0], [-2.0, 0.0], 1.5)])
        B, w, R, rho, Rr = chk._compiled_world(world, 30)[:5]
        got = BK._body_covered(0.0, 0.0, 0.0, 2.0, robot.a_max, om, offs, robot.dt / chk.substeps, 0,
                               20 * chk.substeps + 1, B, R, rho, Rr, chk.margin, np.arange(1), 1)
        assert got == expect
        if expect:
            assert chk.check(s, world).is_ics and vec.check(s, world).is_ics
            assert chk.check(s, world).evaluated == len(chk.maneuvers.maneuvers)


@settings(max_examples=200, deadline=None)
@given(ROBOTS, st.floats(0.0, 1.0), st.floats(-math.pi, math.pi), st.integers(1, 60) | st.integers(200, 1500),
       st.integers(0, 2),
       st.sampled_from([0, 1]), st.floats(0, 2 * np.pi), st.floats(0.2, 3.0) | st.floats(3.0, 40.0), st.floats(0.0, 0.5),
       st.sampled_from(["ics", "passive"]), st.booleans())
@example(S.Bicycle(1.12, 2.5, 2.0, 0.5, 0.1, 3.0, footprint=(-1.2, 1.2)), 1.0, 0.3, 92, 1, 0, 0.3, 20.0, 0.0,
         "ics", False)                   # the front disk turned by 1.5 rad: the offset's term is |o| min(om t, 2)
def test_the_heading_refutation_is_the_reach_disk(robot, frac, th, g_star, disk, at, side, R_i, rho_i, notion, inside):
    """``_body_covered`` tests exactly the reach disk of the lemma above (so, with it, a smaller disk -
    no turn term, no offset term - or a grid column off by ``g0``, fails here): one obstacle, present
    only at grid column ``g0 + g*`` (far away at every other column), holds the reach disk of disk
    ``d`` at ``t* = g* h`` with 2e-6 m to spare (it must fire) or leaves 1e-5 m of it outside (it must
    not, unless it holds another disk's); under the passive notion it fires only when ``t* < v0 / a``."""
    from safety import _bodies_kernel as BK
    offs = _offsets(robot)
    d = disk % len(offs)
    m = S.DEFAULT_SUBSTEPS
    h = robot.dt / m
    state = np.array([0.5, -1.5, th, frac * robot.v_max])
    t_star = g_star * h
    q, r, om = _reach(robot, state, t_star, float(offs[d]))
    margin = S.DEFAULT_MARGIN
    g0 = at * m
    G = g_star + 5
    B = np.full((1, g0 + G, 2), 1e3)
    rho = np.full((1, g0 + G), rho_i)
    R = np.array([R_i])
    Rr = np.array([-np.inf if notion == "passive" else R_i + rho_i])
    dist = R_i + rho_i + margin - r - (2e-6 if inside else -1e-5)
    assume(dist > 1e-3)
    B[0, g0 + g_star] = q + dist * np.array([math.cos(side), math.sin(side)])
    fired = BK._body_covered(state[0], state[1], th, state[3], robot.a_max, om, offs, h, g0, G, B, R, rho, Rr, margin,
                             np.arange(1), 1)
    moving = state[3] > 0 and t_star < state[3] / robot.a_max * (1 - 1e-9)
    others = []                    # another disk of the footprint may be held by the same obstacle
    for e, off in enumerate(offs):
        if e != d:
            qe, re, _ = _reach(robot, state, t_star, float(off))
            gap = float(np.hypot(*(B[0, g0 + g_star] - qe))) + re - rho_i - R_i - (margin - 1e-6)
            assume(abs(gap) > 1e-7)
            others.append(gap <= 0.0)
    assert fired == ((inside or any(others)) and (notion == "ics" or moving))
