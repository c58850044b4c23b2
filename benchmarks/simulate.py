"""Closed-loop simulator of the benchmark (docs/contract.md §9).

Each control period ``[t, t + dt]``: build the scheme's world model from the
truth (:func:`benchmarks.scenario.world_model`), time ``decide``, apply the
control with the exact zero-order-hold step, and count collisions against the
**true** motion in continuous time: the exact minimum distance between the
robot's quadratic piece and each obstacle's piecewise-linear motion
(:func:`safety.exact.min_distance`) and the exact extremes of the piece against
the walls. A contact *episode* is counted once, when it begins: contact during
a period that did not already hold at the period's start. The robot passes
through (no physics). Two episodes with the same obstacle that both begin and
end inside one 0.1 s period count as one (documented in docs/choices.md). The
static polygons of a map count as walls, exactly too (:func:`static_contact`):
``wall_collisions`` counts the contact episodes with the walls and polygons together.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numba import njit

from safety.exact import min_distance
from safety.model import HeadingModel
from safety.static import statics_clearance
from safety.world import _motion
from schemes import Scheme

from .scenario import Scenario, world_model

__all__ = ["RunResult", "simulate", "period_contacts", "period_violations", "body_period_contacts", "static_contact"]

#: The contact detector of the unicycle and the car resolves time down to this [s]: an interval still
#: undecided at that width counts as a contact (a graze deeper than about ``speed * 1e-7`` m).
CONTACT_TIME_RESOLUTION = 1e-7

#: An excess of the true disk over the model's disk [m] counted as a model violation (the rounding of
#: re-evaluating the same motion is ~1e-14 m).
VIOLATION_TOL = 1e-9


@dataclass
class RunResult:
    scheme: str
    t_f: float
    seed: int
    duration: float
    collisions: int
    obstacle_collisions: int
    wall_collisions: int
    goals_reached: int
    distance: float
    steps: int
    no_admissible_steps: int
    decision_ms_median: float
    decision_ms_p99: float
    #: steps in which some obstacle's true disk left the disk the model promised for that period
    #: (docs/contract.md §12.3)
    model_violations: int = 0
    #: contacts in a step whose decision was admissible with no violation by that obstacle: a bug of
    #: the guarantee for ICS-AVOID and TVDW (whose admissible transitions are certified), 0 for them;
    #: only informative for NLVO (its admissibility tests the straight line, not the actual path)
    collisions_admissible_no_violation: int = 0
    trajectory: list | None = None     # [(t, x, y)] when recorded
    collision_times: list | None = None
    #: steps in which the scheme reported each :attr:`schemes.Decision.events` kind ("fallback",
    #: "relaxed", "clipped", "failed"); in the record only when the scheme reported any
    scheme_events: dict | None = None
    #: each decision's time [ms], when recorded (not in :meth:`record`: the histogram's data)
    decision_times_ms: list | None = None

    def record(self) -> dict:
        d = dict(self.__dict__)
        d.pop("trajectory")
        d.pop("decision_times_ms")
        if not d.get("scheme_events"):
            d.pop("scheme_events")
        d["t_f"] = "inf" if math.isinf(self.t_f) else self.t_f
        return d


def _wall_clearance(p0, v0, u, dt, r, ws) -> float:
    xs = [p0, p0 + v0 * dt + 0.5 * u * dt * dt]
    for ax in range(2):
        if u[ax] != 0.0:
            tv = -v0[ax] / u[ax]
            if 0.0 < tv < dt:
                q = p0.copy()
                q[ax] = p0[ax] + v0[ax] * tv + 0.5 * u[ax] * tv * tv
                xs.append(q)
    X = np.array(xs)
    return float(min(X[:, 0].min() - r - ws.xmin, X[:, 1].min() - r - ws.ymin,
                     ws.xmax - X[:, 0].max() - r, ws.ymax - X[:, 1].max() - r))


def _real_roots(coeffs) -> np.ndarray:
    """The real parts of every root of the polynomial ``coeffs`` (highest power first; leading zeros
    allowed): a superset of its real roots, which is all a candidate-time list needs."""
    c = np.trim_zeros(np.asarray(coeffs, float), "f")
    if len(c) < 2:
        return np.zeros(0)
    return np.roots(c).real


def static_contact(p0: np.ndarray, v0: np.ndarray, u: np.ndarray, dt: float, radius: float, statics) -> bool:
    """Does a disk of ``radius`` centred on ``p(t) = p0 + v0 t + u t^2 / 2`` touch a polygon of ``statics``
    during ``[0, dt]`` (exact)? Outside at ``t = 0``, the path can only reach a polygon through its
    boundary, so the question is whether ``min_t dist(p(t), edge) < radius`` for some edge. That
    distance is piecewise smooth in ``t``; its minimum is at ``0``, ``dt``, a critical point of a piece
    or a change of piece, all roots of low-degree polynomials: ``(p - a) . p' = 0`` (cubic: nearest to
    an end point ``a``), ``n . (p - a) = 0`` and its derivative (quadratic and linear: the edge's line),
    and ``e . (p - a) in {0, |e|^2}`` (quadratics: the foot of the perpendicular leaves the edge). The
    distance is evaluated exactly at every such time in ``[0, dt]``."""
    reach = float(np.hypot(*v0)) * dt + 0.5 * float(np.hypot(*u)) * dt * dt
    sd0 = float(statics_clearance(tuple(statics), p0[None], radius + reach + 1.0)[0])
    if sd0 < radius:
        return True
    if sd0 >= radius + reach:
        return False                       # the path stays within reach of p0: never closer than sd0 - reach
    for poly in statics:
        gap = np.maximum(np.maximum(poly.box_lo - p0 - reach, p0 - reach - poly.box_hi), 0.0)
        if float(np.hypot(*gap)) >= radius:
            continue                       # the path's box is that far from the polygon's box
        A, Bv = poly.edges
        for a, b in zip(A, Bv):
            e = b - a
            w = p0 - a
            n = np.array([-e[1], e[0]])
            ts = [np.array([0.0, dt])]
            for end in (a, b):
                ww = p0 - end
                ts.append(_real_roots([0.5 * (u @ u), 1.5 * (v0 @ u), ww @ u + v0 @ v0, ww @ v0]))
            ts.append(_real_roots([0.5 * (n @ u), n @ v0, n @ w]))
            ts.append(_real_roots([n @ u, n @ v0]))
            ts.append(_real_roots([0.5 * (e @ u), e @ v0, e @ w]))
            ts.append(_real_roots([0.5 * (e @ u), e @ v0, e @ w - e @ e]))
            t = np.clip(np.concatenate(ts), 0.0, dt)
            P = p0[None] + v0[None] * t[:, None] + 0.5 * u[None] * (t * t)[:, None]
            s = np.clip(((P - a) @ e) / (e @ e), 0.0, 1.0)
            R = P - a - s[:, None] * e
            if float(np.hypot(R[:, 0], R[:, 1]).min()) < radius:
                return True
    return False


def period_contacts(state: np.ndarray, u: np.ndarray, dt: float, radius: float, truth) -> tuple[np.ndarray, bool]:
    """Which obstacles (bool array) and whether the walls - the workspace's and the static polygons -
    are touched during ``[0, dt]`` (exact)."""
    p0, v0 = state[:2], state[2:]
    hits = np.zeros(len(truth.obstacles), dtype=bool)
    reach = float(np.hypot(*v0)) * dt + 0.5 * float(np.hypot(*u)) * dt * dt
    c = truth.centres(np.zeros(1))[:, 0]
    gaps = np.hypot(c[:, 0] - p0[0], c[:, 1] - p0[1])
    for i, o in enumerate(truth.obstacles):
        R = radius + o.radius
        if gaps[i] - reach - o.speed_bound * dt >= R:
            continue   # cannot meet within the period
        d, _ = min_distance(p0, v0, u, o, 0.0, dt)
        hits[i] = d < R
    wall = truth.workspace is not None and _wall_clearance(p0, v0, u, dt, radius, truth.workspace) < 0.0
    if not wall and truth.statics:
        wall = static_contact(p0, v0, u, dt, radius, truth.statics)
    return hits, wall


def body_period_contacts(robot: HeadingModel, state: np.ndarray, u: np.ndarray, truth) -> tuple[np.ndarray, bool]:
    """:func:`period_contacts` for a unicycle or car, in continuous time by interval refinement: on an
    interval ``[t0, t1]`` every disk ``d`` and obstacle ``i`` have the distance bound
    ``(d(t0) + d(t1) - (L_d + w_i)(t1 - t0)) / 2 - R_i - eps`` (T1, with the model's position error
    ``eps``); an interval is clear when that is ``>= 0``, a contact when a computed distance is below
    ``R_i - eps``, and split in two otherwise, down to :data:`CONTACT_TIME_RESOLUTION` (undecided
    then: a contact). Walls the same way with each coordinate's Lipschitz bound, and the static
    polygons with their signed distance's (1)."""
    dt = robot.dt
    v0 = float(state[3])
    v1 = max(0.0, v0 + float(u[0]) * dt)
    V = max(v0, v1)
    offs = np.abs(np.asarray(robot.offsets, float))
    Ld = V + float(robot.rate_bound(np.array(V), np.array(float(u[1])))) * offs          # (D,)
    eps = robot.error_per_period(V)

    def centres(ts: np.ndarray) -> np.ndarray:                                           # (T, D, 2)
        X, Y, TH, _ = robot.advance(state[0], state[1], state[2], state[3], u[0], u[1], ts)
        return robot.footprint(np.asarray(X), np.asarray(Y), np.asarray(TH))

    N = len(truth.obstacles)
    hits = np.zeros(N, dtype=bool)
    ts = np.linspace(0.0, dt, 17)
    P = centres(ts)
    reach = float(Ld.max()) * dt + float(np.abs(offs).max()) + eps
    c0 = truth.centres(np.zeros(1))[:, 0]
    ref = state[:2]
    for i, o in enumerate(truth.obstacles):
        R = robot.radius + o.radius
        if math.hypot(c0[i, 0] - ref[0], c0[i, 1] - ref[1]) - reach - o.speed_bound * dt >= R:
            continue
        w = o.speed_bound
        stack = [(ts, P)]
        while stack and not hits[i]:
            tt, PP = stack.pop()
            b = o.positions(tt)                                                          # (T, 2)
            d = np.hypot(PP[..., 0] - b[:, None, 0], PP[..., 1] - b[:, None, 1])          # (T, D)
            if (d < R - eps).any():
                hits[i] = True
                break
            h = np.diff(tt)[:, None]
            lb = 0.5 * (d[:-1] + d[1:] - (Ld[None, :] + w) * h) - R - eps                # (T-1, D)
            bad = np.nonzero((lb < 0.0).any(axis=1))[0]
            for g in bad:
                if tt[g + 1] - tt[g] <= CONTACT_TIME_RESOLUTION:
                    hits[i] = True
                    break
                sub = np.linspace(tt[g], tt[g + 1], 5)
                stack.append((sub, centres(sub)))
    wall = False
    ws = truth.workspace
    statics = truth.statics
    if ws is not None or statics:
        r = robot.radius + eps
        pad = r + reach + 1.0           # signed distances capped here (min(sd, pad)): a lower bound, never deciding
        stack = [(ts, P)]
        while stack and not wall:
            tt, PP = stack.pop()
            gap = np.full(PP.shape[:-1], np.inf)                                          # (T, D)
            if ws is not None:
                gap = np.minimum.reduce([PP[..., 0] - r - ws.xmin, PP[..., 1] - r - ws.ymin,
                                         ws.xmax - PP[..., 0] - r, ws.ymax - PP[..., 1] - r])
            if statics:         # the signed distance is 1-Lipschitz: the same bound as a wall's
                gap = np.minimum(gap, statics_clearance(statics, PP.reshape(-1, 2), pad).reshape(gap.shape) - r)
            if (gap < 0.0).any():
                wall = True
                break
            h = np.diff(tt)[:, None]
            lb = 0.5 * (gap[:-1] + gap[1:] - Ld[None, :] * h)
            for g in np.nonzero((lb < 0.0).any(axis=1))[0]:
                if tt[g + 1] - tt[g] <= CONTACT_TIME_RESOLUTION:
                    wall = True
                    break
                sub = np.linspace(tt[g], tt[g + 1], 5)
                stack.append((sub, centres(sub)))
    return hits, wall


@njit(cache=True, fastmath=False)
def _velocity_changes(dt, kind, first, count, xp, par):
    """Every time in ``(0, dt)`` at which some built-in prediction of a model changes velocity (the
    ``breakpoints`` of each: a sampled one's knots, a periodic one's vertex crossings)."""
    out = []
    for i in range(kind.shape[0]):
        a = first[i]
        n = count[i]
        if kind[i] == 1:
            for k in range(a, a + n):
                if 0.0 < xp[k] < dt:
                    out.append(xp[k])
        elif kind[i] == 2 and par[i, 1] > 0.0:
            phase, speed, length = par[i, 0], par[i, 1], par[i, 2]
            s0 = phase
            s1 = phase + speed * dt
            for m in range(math.floor(s0 / length), math.floor(s1 / length) + 1):
                for k in range(a, a + n - 1):
                    arc = m * length + xp[k]
                    if s0 < arc < s1:
                        out.append((arc - phase) / speed)
    return np.array(out, dtype=np.float64)


def _growth_law(world) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r = np.array([o.radius for o in world.obstacles], dtype=float)
    g = np.array([o.growth for o in world.obstacles], dtype=float)
    cap = np.array([np.inf if o.max_radius is None else o.max_radius for o in world.obstacles], dtype=float)
    return r, g, cap


def period_violations(model, truth, dt: float) -> np.ndarray:
    """Which obstacles' true disks leave the model's disks during ``[0, dt]`` (bool array): the
    excess ``|b_true(t) - b_model(t)| + r_true(t) - r_model(t)`` is convex between the motions'
    breakpoints and the growth's cap (a convex norm of a piecewise-linear difference, less a concave
    radius), so its maximum is at those times - computed there exactly, counted above
    :data:`VIOLATION_TOL`."""
    mt, mm = _motion(truth), _motion(model)
    if mt is not None and mm is not None:
        # the built-in kinds: every obstacle at once, on the union of all their velocity changes and
        # cap times (more times than each needs: its own maxima are among them)
        rt, gt, ct = _growth_law(truth)
        rm, gm, cm = _growth_law(model)
        with np.errstate(divide="ignore", invalid="ignore"):
            caps = np.concatenate([(ct - rt) / gt, (cm - rm) / gm])
        caps = caps[np.isfinite(caps) & (caps > 0.0) & (caps < dt)]
        ts = np.unique(np.concatenate([[0.0, dt], caps, _velocity_changes(dt, mt[0], mt[1], mt[2], mt[3], mt[6]),
                                       _velocity_changes(dt, mm[0], mm[1], mm[2], mm[3], mm[6])]))
        gap = np.hypot(*np.moveaxis(truth.centres(ts) - model.centres(ts), -1, 0))          # (N, T)
        excess = gap + (np.minimum(rt[:, None] + gt[:, None] * ts[None], ct[:, None])
                        - np.minimum(rm[:, None] + gm[:, None] * ts[None], cm[:, None]))
        return excess.max(axis=1) > VIOLATION_TOL if len(ts) else np.zeros(len(truth.obstacles), bool)
    return _violations_each(model, truth, dt)


def _violations_each(model, truth, dt: float) -> np.ndarray:
    """:func:`period_violations` obstacle by obstacle, through each prediction's own methods (any
    kind; the definition the vectorised path is tested against)."""
    out = np.zeros(len(truth.obstacles), dtype=bool)
    for i, (o, q) in enumerate(zip(truth.obstacles, model.obstacles)):
        cuts = [0.0, dt]
        for pred in (o, q):
            b = pred.breakpoints(0.0, dt)
            cuts += [] if b is None else list(b)
            if pred.growth > 0.0 and pred.max_radius is not None:
                tc = (pred.max_radius - pred.radius) / pred.growth
                if 0.0 < tc < dt:
                    cuts.append(tc)
        ts = np.array(sorted(set(cuts)))
        if o.breakpoints(0.0, dt) is None or q.breakpoints(0.0, dt) is None:
            ts = np.linspace(0.0, dt, 201)   # not piecewise linear: a fine grid (never for built-ins)
        gap = np.hypot(*(o.positions(ts) - q.positions(ts)).T)
        excess = gap + np.array([o.radius_at(t) - q.radius_at(t) for t in ts])
        out[i] = float(excess.max()) > VIOLATION_TOL
    return out


def simulate(scheme: Scheme, scenario: Scenario, t_f: float, duration: float | None = None,
             record: bool = False) -> RunResult:
    """Run ``scheme`` on ``scenario`` with knowledge horizon ``t_f`` for ``duration`` seconds."""
    c = scenario.config
    robot = c.robot()
    body = isinstance(robot, HeadingModel)
    dt = robot.dt
    T = c.duration if duration is None else duration
    steps = int(round(T / dt))
    scheme.reset()
    s = scenario.start.copy()
    goal_i = 0
    goals = scenario.goals
    in_contact = np.zeros(len(scenario.obstacles), dtype=bool)
    violations = bug = 0
    wall_contact = False
    n_obs = n_wall = 0
    no_adm = 0
    dist = 0.0
    times = []
    traj = [(0.0, float(s[0]), float(s[1]))] if record else None
    ctimes = []
    events: dict[str, int] = {}
    truth = scenario.truth(0.0)
    radii = np.array([o.radius for o in truth.obstacles], dtype=float)
    for k in range(steps):
        t = k * dt
        model = world_model(truth, t_f)
        goal = goals[goal_i % len(goals)]
        t0 = time.perf_counter()
        dec = scheme.decide(s, goal, model)
        times.append(time.perf_counter() - t0)
        u = np.asarray(dec.control, float)
        if body:                      # the box of the unicycle's or car's controls
            u = np.clip(u, [-robot.a_max, -robot.c_max], [robot.a_max, robot.c_max])  # type: ignore[union-attr]
        else:
            nu = float(np.hypot(*u))
            if nu > robot.a_max:
                u = u * (robot.a_max / nu)
        no_adm += not dec.admissible
        for e in dec.events:
            events[e] = events.get(e, 0) + 1
        if body:
            hits, wall = body_period_contacts(robot, s, u, truth)  # type: ignore[arg-type]
        else:
            hits, wall = period_contacts(s, u, dt, robot.radius, truth)
        new = hits & ~in_contact
        n_obs += int(new.sum())
        violated = period_violations(model, truth, dt)
        violations += bool(violated.any())
        if dec.admissible:      # the walls are static: never a violation
            bug += int((new & ~violated).sum()) + int(wall and not wall_contact)
        if wall and not wall_contact:
            n_wall += 1
        if new.any() or (wall and not wall_contact):
            ctimes.append(round(t, 6))
        s1 = robot.step(s, u)
        # contact status at the period's end, for the next period's "already in contact"
        truth1 = scenario.truth(t + dt)
        c1 = truth1.centres(np.zeros(1))[:, 0]
        ws = truth1.workspace
        assert ws is not None                  # the paper's workspace is closed
        r = robot.radius
        if body:
            disks = robot.footprint(np.array([s1[0]]), np.array([s1[1]]), np.array([s1[2]]))[0]  # type: ignore[union-attr]
        else:
            disks = s1[None, :2]
        in_contact = np.zeros(len(radii), dtype=bool)
        for q in disks:
            in_contact |= np.hypot(c1[:, 0] - q[0], c1[:, 1] - q[1]) < robot.radius + radii
        wall_contact = bool(min(min(q[0] - r - ws.xmin, q[1] - r - ws.ymin, ws.xmax - q[0] - r, ws.ymax - q[1] - r)
                                for q in disks) < 0)
        if truth1.statics and not wall_contact:
            wall_contact = bool(statics_clearance(truth1.statics, np.asarray(disks, float), r + 1.0).min() < r)
        if body:
            # the reference point's path length: v is linear until it saturates at 0
            a, v0 = float(u[0]), float(s[3])
            stop = v0 / -a if a < 0.0 else math.inf
            dist += v0 * v0 / (2 * -a) if stop < dt else float(v0 + s1[3]) * 0.5 * dt
        else:
            # path length: |v0 + u tau| integrated (Simpson, 8 panels: exact enough for a report)
            tau = np.linspace(0.0, dt, 9)
            sp = np.hypot(*(s[2:][None] + u[None] * tau[:, None]).T)
            dist += float(dt / 24 * (sp[0] + 4 * sp[1:-1:2].sum() + 2 * sp[2:-1:2].sum() + sp[-1]))
        s, truth = s1, truth1
        if traj is not None:
            traj.append((round(t + dt, 6), float(s[0]), float(s[1])))
        if float(np.hypot(*(s[:2] - goal))) <= c.goal_tolerance:
            goal_i += 1
    ms = np.array(times) * 1e3
    return RunResult(scheme.name, t_f, scenario.seed, T, n_obs + n_wall, n_obs, n_wall, goal_i, round(dist, 6), steps,
                     no_adm, float(np.median(ms)), float(np.percentile(ms, 99)), violations, bug, traj, ctimes,
                     dict(sorted(events.items())), [round(float(x), 4) for x in ms] if record else None)
