"""The fast ICS checker and Safe Control Kernel (SPEC §4-6).

Meaning (the reference checker, :mod:`proofs.reference`, states it plainly):
a maneuver ``e`` from ``s`` is *certified* when its clearance lower bound
``c(e) > margin``, where ``c(e)`` is the least of

* **moving phase** ``[0, t_stop]`` sampled at ``h = dt / substeps``: on each
  sample interval ``[t_g, t_g+1]`` the centre distance ``d(t) = |p(t) - b_i(t)|`` is
  Lipschitz with ``L = max(|v(t_g)|, |v(t_g+1)|) + w_i`` (robot speed is convex on a
  constant-acceleration piece, so its endpoint maximum bounds it), hence

  .. math::  \\min_{[t_g, t_{g+1}]} d \\ge (d_g + d_{g+1} - L h) / 2 ,

  minus ``r_A + r_i``;
* **rest phase** ``[t_stop, inf)``: the exact distance from ``p_stop`` to the
  obstacle's trace ``{ b_i(t) : t >= t_stop }`` minus ``r_A + r_i``;
* **walls**: the exact extreme coordinates of the piecewise-quadratic path
  (period endpoints and the vertex of each parabola) against the workspace
  shrunk by ``r_A``.

``s`` is in ``ICS_E`` when no maneuver of E(s) is certified (SPEC §4). The fast
engine integrates all maneuvers at once, culls obstacles that provably pass
every interval, and stops at the first chunk of maneuvers holding a certified
one (the hint, e.g. last period's witness tail, is tried first). It must agree
with the reference on every input (``tests/test_differential.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _validate as V
from .errors import InvalidInputError
from .maneuvers import BrakingManeuvers, ManeuverPlan
from .robot import PointMass
from .world import WorldModel

__all__ = ["ICSChecker", "Verdict", "DEFAULT_MARGIN", "DEFAULT_SUBSTEPS"]

#: Clearance a certificate must exceed, in metres: absorbs floating-point
#: rounding (~1e-13 m at 100 m coordinates) with orders of magnitude to spare.
DEFAULT_MARGIN = 1e-6
#: Samples per control period for the Lipschitz bound (h = dt / substeps).
DEFAULT_SUBSTEPS = 4


@dataclass(frozen=True)
class Verdict:
    """Result of an ICS check.

    ``is_ics``: no maneuver of E(s) is certified (``s`` in ICS_E; an ICS or not,
    but never a false "safe"). ``witness``: a certified maneuver ``(j, k)`` when
    ``is_ics`` is False. ``clearance``: a certified lower bound, in metres, on
    the witness's clearance for all ``t >= 0`` (``-inf`` when ``is_ics``).
    ``evaluated``: how many maneuvers were examined.
    """

    is_ics: bool
    witness: tuple[int, int] | None
    clearance: float
    evaluated: int = 0


@dataclass(frozen=True)
class _Frame:
    """Per-check data shared by all chunks: the sample grid and obstacle positions on it."""

    times: np.ndarray        # (G,)
    obs_pos: np.ndarray      # (N, G, 2)
    w: np.ndarray            # (N,)
    R: np.ndarray            # (N,) r_A + r_i


class ICSChecker:
    """Fast ICS checker over the maneuver family ``maneuvers`` (SPEC §4-6).

    ``substeps`` samples per period for the Lipschitz bound; ``margin`` [m] the
    clearance a certified maneuver must exceed.
    """

    def __init__(self, robot: PointMass, maneuvers: BrakingManeuvers | None = None, *,
                 substeps: int = DEFAULT_SUBSTEPS, margin: float = DEFAULT_MARGIN, chunk: int = 16):
        if not isinstance(robot, PointMass):
            raise InvalidInputError("robot", robot, "a PointMass")
        maneuvers = BrakingManeuvers() if maneuvers is None else maneuvers
        if not isinstance(maneuvers, BrakingManeuvers):
            raise InvalidInputError("maneuvers", maneuvers, "a BrakingManeuvers")
        self.robot = robot
        self.maneuvers = maneuvers
        self.substeps = V.integer("substeps", substeps, minimum=1)
        self.margin = V.real("margin", margin, nonnegative=True)
        self.chunk = V.integer("chunk", chunk, minimum=1)

    # -- public ----------------------------------------------------------
    def check(self, state: object, world: WorldModel, hint: tuple[int, int] | None = None) -> Verdict:
        """Is ``state`` in ICS_E under ``world``? A witness and its clearance if not."""
        s = self.robot.state(state)
        _check_world(world)
        plan = self.maneuvers.plan(self.robot, s)
        order = list(np.nonzero(plan.admitted)[0])
        if hint is not None:
            h = self.maneuvers.index(hint)
            if plan.admitted[h]:
                order.remove(h)
                order.insert(0, h)
        frame = self._frame(world, int(plan.n_periods.max()))
        done = 0
        sizes = [1, self.chunk]
        while done < len(order):
            size = sizes[0] if sizes else len(order)
            if sizes:
                sizes.pop(0)
            idx = np.array(order[done: done + size])
            done += len(idx)
            clr = self._clearances(plan, idx, world, frame)
            best = int(np.argmax(clr))
            if clr[best] > self.margin:
                return Verdict(False, tuple(int(x) for x in plan.ids[idx[best]]), float(clr[best]), done)
        return Verdict(True, None, float("-inf"), done)

    def maneuver_clearance(self, state: object, maneuver: tuple[int, int], world: WorldModel) -> float:
        """The clearance lower bound ``c(e)`` of one maneuver (``-inf`` if not in E(s))."""
        s = self.robot.state(state)
        _check_world(world)
        i = self.maneuvers.index(maneuver)
        plan = self.maneuvers.plan(self.robot, s)
        if not plan.admitted[i]:
            return float("-inf")
        frame = self._frame(world, int(plan.n_periods[i]))
        return float(self._clearances(plan, np.array([i]), world, frame)[0])

    def transition_clearance(self, state: object, control: object, world: WorldModel) -> float:
        """Clearance lower bound of one period under ``control`` (the moving-phase bound on ``[0, dt]``)."""
        s = self.robot.state(state)
        u = self.robot.control(control)
        _check_world(world)
        return float(self.transitions_clearance(s, u[None, :], world)[0])

    def transitions_clearance(self, state: np.ndarray, controls: np.ndarray, world: WorldModel) -> np.ndarray:
        """:meth:`transition_clearance` for many controls ``(C, 2)`` at once (no validation)."""
        from .robot import zoh_step
        C = controls.shape[0]
        p0 = np.tile(state[:2], (C, 1))
        v0 = np.tile(state[2:], (C, 1))
        p1, v1 = zoh_step(p0, v0, controls, self.robot.dt)
        starts = np.stack([np.hstack([p0, v0]), np.hstack([p1, v1])])
        frame = self._frame(world, 1)
        plan = ManeuverPlan(ids=np.zeros((C, 2), int), starts=starts, controls=controls[None], n_periods=np.ones(C, int),
                            admitted=np.ones(C, bool), stops=p1)
        return self._clearances(plan, np.arange(C), world, frame, rest=False)

    def plan_clearances(self, plan: ManeuverPlan, world: WorldModel, rest: bool = True) -> np.ndarray:
        """Clearance lower bounds of every row of ``plan`` (no early exit); ``rest=False`` drops the
        rest phase, i.e. truncates the look-ahead at each row's stop (TVDW's ``t_B``)."""
        _check_world(world)
        n = plan.n_periods.shape[0]
        frame = self._frame(world, int(plan.n_periods.max()) if n else 0)
        return self._clearances(plan, np.arange(n), world, frame, rest=rest)

    def best_clearance(self, state: object, world: WorldModel) -> float:
        """``max`` over E(s) of ``c(e)`` (all maneuvers, no early exit): how close ``s`` is to leaving ICS_E."""
        s = self.robot.state(state)
        _check_world(world)
        plan = self.maneuvers.plan(self.robot, s)
        idx = np.nonzero(plan.admitted)[0]
        frame = self._frame(world, int(plan.n_periods.max()))
        return float(self._clearances(plan, idx, world, frame).max())

    def kernel(self, state: object) -> np.ndarray:
        """``Kernel(s)``: first controls of all maneuvers in E(s), shape (n, 2) (SPEC §6)."""
        return self.maneuvers.kernel(self.robot, state)

    # -- engine -----------------------------------------------------------
    def _frame(self, world: WorldModel, periods: int) -> _Frame:
        m, dt = self.substeps, self.robot.dt
        h = dt / m
        t = (np.arange(periods)[:, None] * dt + np.arange(m)[None, :] * h).ravel()
        t = np.append(t, periods * dt)
        obs = world.obstacles
        if obs:
            pos = np.stack([o.positions(t) for o in obs])
        else:
            pos = np.zeros((0, t.shape[0], 2))
        w = np.array([o.speed_bound for o in obs], dtype=float)
        R = self.robot.radius + np.array([o.radius for o in obs], dtype=float)
        return _Frame(t, pos, w, R)

    def _clearances(self, plan: ManeuverPlan, idx: np.ndarray, world: WorldModel, frame: _Frame,
                    rest: bool = True) -> np.ndarray:
        """``c(e)`` for maneuvers ``idx`` of ``plan`` (exactly the meaning in the module docstring)."""
        m, dt = self.substeps, self.robot.dt
        h = dt / m
        n = plan.n_periods[idx]                       # (C,)
        P = int(n.max()) if len(idx) else 0
        C = len(idx)
        clr = np.full(C, np.inf)
        # robot samples on the grid: (C, G, 2) and speeds (C, G)
        G = P * m + 1
        if P > 0:
            st = plan.starts[:P, idx]                 # (P, C, 4)
            u = plan.controls[:P, idx]                # (P, C, 2)
            tau = np.arange(m) * h                    # (m,)
            pos = (st[:, :, None, :2] + st[:, :, None, 2:] * tau[None, None, :, None]
                   + 0.5 * u[:, :, None, :] * (tau * tau)[None, None, :, None])   # (P, C, m, 2)
            vel = st[:, :, None, 2:] + u[:, :, None, :] * tau[None, None, :, None]
            pos = np.concatenate([pos.transpose(1, 0, 2, 3).reshape(C, P * m, 2),
                                  plan.starts[P, idx][:, None, :2]], axis=1)
            vel = np.concatenate([vel.transpose(1, 0, 2, 3).reshape(C, P * m, 2),
                                  plan.starts[P, idx][:, None, 2:]], axis=1)
            speed = np.hypot(vel[..., 0], vel[..., 1])
            # samples past a maneuver's stop repeat the stop (masked out below)
            live = np.arange(G - 1)[None, :] < (n * m)[:, None]          # (C, G-1) intervals
            lspeed = np.maximum(speed[:, :-1], speed[:, 1:])              # (C, G-1)
            N = frame.obs_pos.shape[0]
            if N:
                B = frame.obs_pos[:, :G]                                  # (N, G, 2)
                # broad phase: |p - b| >= |b - p0| - rho on every sample
                p0 = plan.starts[0, idx[0], :2]
                rho = float(np.max(np.hypot(pos[..., 0] - p0[0], pos[..., 1] - p0[1])))
                dB = np.hypot(B[..., 0] - p0[0], B[..., 1] - p0[1]).min(axis=1) - rho   # (N,)
                lmax = float(lspeed.max()) + frame.w
                lower = dB - 0.5 * lmax * h - frame.R                                      # (N,)
                near = lower <= self.margin
                if np.any(~near):
                    clr = np.minimum(clr, lower[~near].min())
                ni = np.nonzero(near)[0]
                if len(ni):
                    diff = pos[:, None, :, :] - B[None, ni, :, :]                  # (C, n, G, 2)
                    d = np.hypot(diff[..., 0], diff[..., 1])
                    L = lspeed[:, None, :] + frame.w[None, ni, None]
                    bound = 0.5 * (d[..., :-1] + d[..., 1:] - L * h) - frame.R[None, ni, None]
                    bound = np.where(live[:, None, :], bound, np.inf)
                    clr = np.minimum(clr, bound.min(axis=(1, 2)))
            clr = np.minimum(clr, self._walls(plan, idx, world))
        elif world.workspace is not None:
            clr = np.minimum(clr, self._walls(plan, idx, world))
        if rest:
            stops = plan.stops[idx]
            t_stop = n * dt
            for i, o in enumerate(world.obstacles):
                clr = np.minimum(clr, o.trace_distances(stops, t_stop) - frame.R[i])
        return clr

    def _walls(self, plan: ManeuverPlan, idx: np.ndarray, world: WorldModel) -> np.ndarray:
        ws = world.workspace
        if ws is None:
            return np.full(len(idx), np.inf)
        dt, r = self.robot.dt, self.robot.radius
        st = plan.starts[:, idx]                              # (P+1, C, 4)
        lo = st[:, :, :2].min(axis=0)                         # endpoints (incl. the stop)
        hi = st[:, :, :2].max(axis=0)
        P = plan.controls.shape[0]
        if P:
            u = plan.controls[:, idx]                         # (P, C, 2)
            p, v = st[:-1, :, :2], st[:-1, :, 2:]
            with np.errstate(divide="ignore", invalid="ignore"):
                tv = np.where(u != 0.0, -v / np.where(u != 0.0, u, 1.0), -1.0)
            inside = (tv > 0.0) & (tv < dt)
            x = np.where(inside, p + v * tv + 0.5 * u * tv * tv, p)
            lo = np.minimum(lo, x.min(axis=0))
            hi = np.maximum(hi, x.max(axis=0))
        return np.minimum.reduce([lo[:, 0] - r - ws.xmin, lo[:, 1] - r - ws.ymin,
                                  ws.xmax - hi[:, 0] - r, ws.ymax - hi[:, 1] - r])


def _check_world(world: object) -> None:
    if not isinstance(world, WorldModel):
        raise InvalidInputError("world", world, "a WorldModel")
