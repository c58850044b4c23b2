"""Braking-maneuver sets: the explicit evasive set E(s) (docs/contract.md §4).

For a state ``s``, ``E(s) = { e(j, k) }`` with ``j`` one of ``directions``
world-frame directions ``theta_j = 2 pi j / directions`` and ``k`` in
``0 .. swerve_steps``:

1. *swerve*: apply ``u_j = a_max (cos theta_j, sin theta_j)`` for ``k`` periods;
2. *brake*: each period apply ``u = -min(a_max, |v|/dt) v/|v|`` until ``v = 0``
   (the last period lands exactly at rest, so the maneuver is a zero-order-hold
   control sequence);
3. stay at rest forever.

``k = 0`` is the pure brake, written ``(0, 0)``. A maneuver belongs to E(s)
only if every period-end speed is ``<= v_max``; speed along a constant
acceleration piece is convex in time, so period endpoints are exact. The pure
brake never speeds up and is always in E(s).

E is *closed under tails*: one period into ``e(j, k)`` the rest is
``e(j, k-1)`` from the new state (``e(0, 0)`` when ``k = 1``), and the rest of a
brake is a brake (:meth:`BrakingManeuvers.tail`). ``Kernel(s)`` is the set of
first controls of E(s) (docs/contract.md §6, paper §II.C).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _validate as V
from . import limits as LIM
from .errors import InvalidInputError
from .robot import BOUND_RTOL, PointMass, zoh_step

__all__ = ["BrakingManeuvers", "ManeuverPlan", "integrate"]

Maneuver = tuple[int, int]


@dataclass(frozen=True)
class ManeuverPlan:
    """Every maneuver of E(s) for one state, integrated period by period.

    ``starts[p, m]`` is maneuver m's state at the start of period p and
    ``controls[p, m]`` its control there; ``n_periods[m]`` counts its moving
    periods (after them it rests at ``stops[m]``). ``admitted[m]`` says whether
    it respects ``v_max`` (belongs to E(s)). Rows are in :attr:`BrakingManeuvers.maneuvers` order.
    Units: states ``(x, y, vx, vy)`` in m and m/s, controls in m/s^2, stops in m.
    """

    ids: np.ndarray          # (M, 2) int: (j, k)
    starts: np.ndarray       # (P + 1, M, 4)
    controls: np.ndarray     # (P, M, 2)
    n_periods: np.ndarray    # (M,) int
    admitted: np.ndarray     # (M,) bool
    stops: np.ndarray        # (M, 2)


@dataclass(frozen=True)
class BrakingManeuvers:
    """The maneuver family ``e(j, k)``: ``directions`` >= 1, ``swerve_steps`` >= 0 (the explicit
    evasive set E(s) of docs/contract.md §4 and the paper's §II.C; module docstring).

    Raises :class:`InvalidInputError` unless both are integers in the valid range
    (``MAX_DIRECTIONS``, ``MAX_SWERVE_STEPS``)."""

    directions: int = 16
    swerve_steps: int = 10

    def __post_init__(self) -> None:
        object.__setattr__(self, "directions", V.integer("maneuvers.directions", self.directions, minimum=1,
                                                         maximum=LIM.MAX_DIRECTIONS))
        object.__setattr__(self, "swerve_steps", V.integer("maneuvers.swerve_steps", self.swerve_steps, minimum=0,
                                                           maximum=LIM.MAX_SWERVE_STEPS))
        units = np.array([[math.cos(2 * math.pi * j / self.directions), math.sin(2 * math.pi * j / self.directions)]
                          for j in range(self.directions)])
        units.setflags(write=False)
        object.__setattr__(self, "_units", units)
        ids = [(0, 0)] + [(j, k) for k in range(1, self.swerve_steps + 1) for j in range(self.directions)]
        object.__setattr__(self, "_ids", tuple(ids))
        object.__setattr__(self, "_index", {m: i for i, m in enumerate(ids)})

    # -- the family ---------------------------------------------------------
    @property
    def maneuvers(self) -> tuple[Maneuver, ...]:
        """All ``(j, k)``: the brake ``(0, 0)`` first, then by ``k``, then by ``j``
        (``1 + directions * swerve_steps`` maneuvers)."""
        return self._ids  # type: ignore[attr-defined]

    def validate(self, maneuver: object) -> Maneuver:
        """``maneuver`` as a member ``(j, k)`` of the family (``(0, 0)`` for any brake ``(j, 0)``);
        a pair of integers (``(1.5, 2)`` is refused, not truncated). Raises
        :class:`InvalidInputError` for anything else or a pair outside the family."""
        pair = tuple(maneuver) if isinstance(maneuver, (tuple, list, np.ndarray)) else None
        if pair is None or len(pair) != 2 or not all(
                isinstance(x, (int, np.integer)) and not isinstance(x, (bool, np.bool_)) for x in pair):
            raise InvalidInputError("maneuver", maneuver, "a pair (j, k) of integers")
        j, k = int(pair[0]), int(pair[1])
        m = (0, 0) if k == 0 else (j, k)
        if m not in self._index:  # type: ignore[attr-defined]
            raise InvalidInputError("maneuver", maneuver,
                                    f"(j, k) with 0 <= j < {self.directions}, 0 <= k <= {self.swerve_steps}")
        return m

    def index(self, maneuver: Maneuver) -> int:
        """The row of ``maneuver`` in :attr:`maneuvers` (and in a :class:`ManeuverPlan`), after
        :meth:`validate` (which raises :class:`InvalidInputError` for a non-member)."""
        return self._index[self.validate(maneuver)]  # type: ignore[attr-defined]

    def tail(self, maneuver: Maneuver) -> Maneuver:
        """The maneuver that remains after one period: ``(j, k-1)``, or the brake ``(0, 0)`` (E is
        closed under tails, docs/contract.md §4). Raises :class:`InvalidInputError` for a non-member."""
        j, k = self.validate(maneuver)
        return (0, 0) if k <= 1 else (j, k - 1)

    def swerve_control(self, robot: PointMass, j: int) -> NDArray[np.float64]:
        """``u_j = a_max (cos theta_j, sin theta_j)`` [m/s^2], ``theta_j = 2 pi j / directions``,
        shape (2,) (``j`` is not validated)."""
        return robot.a_max * self._units[j]  # type: ignore[attr-defined]

    @staticmethod
    def brake_control(robot: PointMass, velocity: NDArray[np.float64]) -> NDArray[np.float64]:
        """``-min(a_max, |v|/dt) v/|v|`` [m/s^2] for a ``velocity`` [m/s] of shape (2,) (zero at rest),
        computed as :func:`integrate` does (``-(c / |v|) v``), so it is bit for bit the first control
        of the brake maneuver (docs/contract.md §4). No validation."""
        s = float(np.hypot(velocity[0], velocity[1]))
        if s == 0.0:
            return np.zeros(2)
        c = min(robot.a_max, s / robot.dt)
        return -(c / s) * np.asarray(velocity, float)

    # -- integration -------------------------------------------------------
    def plan(self, robot: PointMass, state: ArrayLike) -> ManeuverPlan:
        """Integrate every maneuver of the family from ``state`` (vectorised over maneuvers) with the
        exact step of eq. (4). Raises :class:`InvalidInputError` for a malformed or out-of-range state."""
        s = robot.state(state)
        ids = np.array(self.maneuvers, dtype=int)
        u_sw = robot.a_max * self._units[ids[:, 0]]  # type: ignore[attr-defined]
        plan = integrate(robot, s, u_sw, ids[:, 1], ids)
        plan.admitted[0] = True  # the pure brake never speeds up
        return plan

    def controls(self, robot: PointMass, state: ArrayLike, maneuver: Maneuver) -> NDArray[np.float64]:
        """The zero-order-hold control sequence [m/s^2] of ``e(j, k)`` from ``state``: shape (n, 2), one
        row per moving period. Raises :class:`InvalidInputError` for a bad state or maneuver."""
        plan = self.plan(robot, state)
        i = self.index(maneuver)
        return plan.controls[: plan.n_periods[i], i].copy()

    def admitted(self, robot: PointMass, state: ArrayLike, maneuver: Maneuver) -> bool:
        """Whether ``e(j, k)`` is in E(s) (every period-end speed ``<= v_max``). Raises
        :class:`InvalidInputError` for a bad state or maneuver."""
        return bool(self.plan(robot, state).admitted[self.index(maneuver)])

    def positions(self, robot: PointMass, state: ArrayLike, maneuver: Maneuver,
                  times: ArrayLike) -> NDArray[np.float64]:
        """Closed-form robot centre [m] along ``e(j, k)`` at ``times >= 0`` [s] (rest after the stop):
        shape (n, 2). Raises :class:`InvalidInputError` for a bad state, maneuver or times (negative,
        not finite, not a 1-d array)."""
        t = V.array("times", times, (None,))
        if np.any(t < 0):
            raise InvalidInputError("times", t.tolist(), "times >= 0")
        plan = self.plan(robot, state)
        i = self.index(maneuver)
        n = int(plan.n_periods[i])
        per = np.minimum((t // robot.dt).astype(int), n)
        tau = np.where(per < n, t - per * robot.dt, 0.0)
        st = plan.starts[per, i]
        u = np.where((per < n)[:, None], plan.controls[np.minimum(per, max(n - 1, 0)), i] if n else 0.0, 0.0)
        return st[:, :2] + st[:, 2:] * tau[:, None] + 0.5 * u * (tau * tau)[:, None]

    def kernel(self, robot: PointMass, state: ArrayLike) -> NDArray[np.float64]:
        """``Kernel(s)``: the first controls [m/s^2] of all maneuvers in E(s) (docs/contract.md §6;
        paper §II.C), shape (n, 2).

        The brake control first, then ``u_j`` for each direction whose one-period
        swerve respects ``v_max`` (if ``e(j, k)`` is in E(s) for some k >= 1, so is ``e(j, 1)``).
        Raises :class:`InvalidInputError` for a malformed or out-of-range state.
        """
        return self.kernel_of(robot, robot.state(state))

    def kernel_of(self, robot: PointMass, s: NDArray[np.float64]) -> NDArray[np.float64]:
        """:meth:`kernel` for a state ``s`` already validated (a (4,) float array; the schemes' hot
        path): one compiled pass (:func:`safety._kernel.kernel_point_mass`) - the brake control
        ``-(min(a_max, |v| / dt) / |v|) v`` as :meth:`brake_control` computes it, then ``a_max u_j`` for each
        direction whose next speed ``hypot(v + a_max u_j dt) <= v_max (1 + BOUND_RTOL)`` (robot.speed_ok)."""
        from ._kernel import kernel_point_mass
        return kernel_point_mass(s, robot.a_max, robot.dt, -1.0 if robot.v_max is None else
                                 robot.v_max * (1.0 + BOUND_RTOL), self._units, self.swerve_steps)  # type: ignore[attr-defined]


def integrate(robot: PointMass, state: NDArray[np.float64], u_first: NDArray[np.float64], ks: NDArray[np.int_],
              ids: NDArray[np.int_] | None = None) -> ManeuverPlan:
    """Integrate, for each row m, "apply ``u_first[m]`` for ``ks[m]`` periods, then brake to rest".

    ``state`` is one state (4,) shared by all rows or one per row (M, 4). This is
    ``e(j, k)`` for ``u_first = u_j``; with ``ks = 1`` and arbitrary controls it is
    TVDW's "reach the candidate velocity, then brake" (docs/contract.md §7).
    ``admitted[m]``: every period-end speed of the first phase is ``<= v_max``.
    The periods are integrated one by one with :func:`zoh_step` (T5 needs the
    same arithmetic as :meth:`PointMass.step`). No validation (a hot path).
    """
    M = u_first.shape[0]
    if M == 1 and np.ndim(state) == 1:   # one row (certificates, the filter): compiled, same arithmetic
        from ._kernel import integrate_one
        st = np.asarray(state, float)
        k = int(ks[0])
        speed1 = float(np.hypot(st[2], st[3]))
        cap = k + int(np.ceil((speed1 + robot.a_max * robot.dt * k) / (robot.a_max * robot.dt))) + 2
        vcap1 = -1.0 if robot.v_max is None else robot.v_max * (1.0 + 1e-9)
        starts, controls, n, adm = integrate_one(float(st[0]), float(st[1]), float(st[2]), float(st[3]),
                                                 float(u_first[0, 0]), float(u_first[0, 1]), k, robot.a_max,
                                                 robot.dt, vcap1, cap)
        return ManeuverPlan(ids=np.zeros((1, 2), int) if ids is None else ids, starts=starts[:, None, :],
                            controls=controls[:, None, :], n_periods=np.array([n]), admitted=np.array([adm]),
                            stops=starts[-1:, :2].copy())
    st0 = np.broadcast_to(np.asarray(state, float), (M, 4))
    p = st0[:, :2].copy()
    v = st0[:, 2:].copy()
    dt, a = robot.dt, robot.a_max
    speed = np.hypot(v[:, 0], v[:, 1])
    kmax = int(ks.max()) if M else 0
    # at most kmax swerve periods, then ceil(speed / (a dt)) brake periods (+1 for rounding)
    smax = float(speed.max()) + a * dt * kmax if M else 0.0
    cap = kmax + int(np.ceil(smax / (a * dt))) + 2
    starts = np.empty((cap + 1, M, 4))
    controls = np.empty((cap, M, 2))
    starts[0, :, :2], starts[0, :, 2:] = p, v
    n_periods = np.zeros(M, dtype=int)
    admitted = np.ones(M, dtype=bool)
    vcap = None if robot.v_max is None else robot.v_max * (1.0 + 1e-9)
    period = 0
    while True:
        swerving = ks > period
        braking = ~swerving & (speed > 0.0)
        moving = swerving | braking
        if not moving.any():
            break
        safe = np.where(speed > 0.0, speed, 1.0)
        c = np.minimum(a, speed / dt)
        u = np.where(swerving[:, None], u_first, np.where(braking[:, None], -(c / safe)[:, None] * v, 0.0))
        last = braking & (speed <= a * dt)
        p, v = zoh_step(p, v, u, dt)
        v[last] = 0.0
        n_periods += moving
        speed = np.hypot(v[:, 0], v[:, 1])
        if vcap is not None:
            admitted &= ~swerving | (speed <= vcap)
        controls[period] = u
        period += 1
        starts[period, :, :2], starts[period, :, 2:] = p, v
    st = starts[: period + 1]
    return ManeuverPlan(ids=np.zeros((M, 2), int) if ids is None else ids, starts=st, controls=controls[:period],
                        n_periods=n_periods, admitted=admitted, stops=st[-1, :, :2].copy())
