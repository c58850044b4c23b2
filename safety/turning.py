"""Turning-brake maneuvers: the evasive set E(s) of the unicycle and the car (docs/contract.md §13).

``TurningBrakes(turns, cruise_steps)``: ``c_j = -c_max + 2 c_max j / (turns - 1)``, ``j = 0 ..
turns-1`` (``turns`` odd, so ``j = (turns-1)/2`` is straight; ``c_0 = 0`` when ``turns = 1``), and
maneuver ``(j, k)``, ``k = 0 .. cruise_steps``:

1. *cruise*: hold ``(0, c_j)`` for ``k`` periods (constant speed, turning);
2. *brake*: hold ``(-min(a_max, v / dt), c_j)`` each period until ``v = 0`` (the last period lands
   exactly at rest);
3. rest forever.

The speed never increases, so every maneuver respects ``v_max`` from a state within it: E(s) is the
whole family. *Closed under tails*: one period into ``(j, k)`` the rest is ``(j, k-1)``, and the
rest of ``(j, 0)`` is ``(j, 0)`` (:meth:`TurningBrakes.tail`). ``Kernel(s)`` is the set of first
controls (docs/contract.md §6).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _validate as V
from . import limits as LIM
from .errors import InvalidInputError
from .maneuvers import ManeuverPlan
from .model import HeadingModel

__all__ = ["TurningBrakes", "MAX_TURNS"]

Maneuver = tuple[int, int]
#: The most turning rates in one family.
MAX_TURNS = 255


@dataclass(frozen=True)
class TurningBrakes:
    """The family ``(j, k)`` of turning brakes (module docstring): ``turns`` odd in ``1 ..
    MAX_TURNS``, ``cruise_steps`` in ``0 .. MAX_SWERVE_STEPS``. Raises :class:`InvalidInputError`
    otherwise."""

    turns: int = 9
    cruise_steps: int = 10

    def __post_init__(self) -> None:
        t = V.integer("maneuvers.turns", self.turns, minimum=1, maximum=MAX_TURNS)
        if t % 2 == 0:
            raise InvalidInputError("maneuvers.turns", t, "an odd number (so that straight is included)")
        object.__setattr__(self, "turns", t)
        object.__setattr__(self, "cruise_steps", V.integer("maneuvers.cruise_steps", self.cruise_steps, minimum=0,
                                                           maximum=LIM.MAX_SWERVE_STEPS))
        mid = (t - 1) // 2
        js = [mid] + [j for j in range(t) if j != mid]        # straight first, then the turns in order
        ids = [(j, 0) for j in js] + [(j, k) for k in range(1, self.cruise_steps + 1) for j in js]
        object.__setattr__(self, "_ids", tuple(ids))
        object.__setattr__(self, "_index", {m: i for i, m in enumerate(ids)})

    @property
    def maneuvers(self) -> tuple[Maneuver, ...]:
        """All ``(j, k)``: the brakes ``(j, 0)`` first (straight first), then by ``k``
        (``turns * (cruise_steps + 1)`` maneuvers)."""
        return self._ids  # type: ignore[attr-defined]

    def validate(self, maneuver: object) -> Maneuver:
        """``maneuver`` as a member ``(j, k)`` (a pair of integers in range); raises
        :class:`InvalidInputError` otherwise."""
        pair = tuple(maneuver) if isinstance(maneuver, (tuple, list, np.ndarray)) else None
        if pair is None or len(pair) != 2 or not all(
                isinstance(x, (int, np.integer)) and not isinstance(x, (bool, np.bool_)) for x in pair):
            raise InvalidInputError("maneuver", maneuver, "a pair (j, k) of integers")
        m = (int(pair[0]), int(pair[1]))
        if m not in self._index:  # type: ignore[attr-defined]
            raise InvalidInputError("maneuver", maneuver,
                                    f"(j, k) with 0 <= j < {self.turns}, 0 <= k <= {self.cruise_steps}")
        return m

    def index(self, maneuver: Maneuver) -> int:
        """The row of ``maneuver`` in :attr:`maneuvers` (validated)."""
        return self._index[self.validate(maneuver)]  # type: ignore[attr-defined]

    def tail(self, maneuver: Maneuver) -> Maneuver:
        """What remains after one period: ``(j, k-1)``, and ``(j, 0)`` for a brake."""
        j, k = self.validate(maneuver)
        return (j, max(k - 1, 0))

    def rate(self, robot: HeadingModel, j: int) -> float:
        """``c_j = -c_max + 2 c_max j / (turns - 1)`` (0 when ``turns = 1``)."""
        if self.turns == 1:
            return 0.0
        return -robot.c_max + 2.0 * robot.c_max * j / (self.turns - 1)

    def rates(self, robot: HeadingModel) -> NDArray[np.float64]:
        """``c_j`` for ``j = 0 .. turns-1``."""
        return np.array([self.rate(robot, j) for j in range(self.turns)])

    @staticmethod
    def brake_accel(robot: HeadingModel, v: float) -> float:
        """``-min(a_max, v / dt)`` (0 at rest), as :func:`plan_rows` computes it."""
        return -min(robot.a_max, v / robot.dt) if v > 0.0 else 0.0

    def first_control(self, robot: HeadingModel, state: NDArray[np.float64], maneuver: Maneuver) -> NDArray[np.float64]:
        """The first control of ``maneuver`` from ``state`` (no validation)."""
        j, k = maneuver
        a = 0.0 if k > 0 else self.brake_accel(robot, float(state[3]))
        return np.array([a, self.rate(robot, j)])

    def plan(self, robot: HeadingModel, state: ArrayLike) -> ManeuverPlan:
        """Integrate every maneuver from ``state`` with the model's step (vectorised over maneuvers).
        Raises :class:`InvalidInputError` for a bad state."""
        s = robot.state(state)
        ids = np.array(self.maneuvers, dtype=int)
        return plan_rows(robot, s, self.rates(robot)[ids[:, 0]], ids[:, 1], ids)

    def controls(self, robot: HeadingModel, state: ArrayLike, maneuver: Maneuver) -> NDArray[np.float64]:
        """The control sequence of ``maneuver`` from ``state``: shape (n, 2), one row per moving period."""
        plan = self.plan(robot, state)
        i = self.index(maneuver)
        return plan.controls[: plan.n_periods[i], i].copy()

    def kernel(self, robot: HeadingModel, state: ArrayLike) -> NDArray[np.float64]:
        """``Kernel(s)``: the distinct first controls of E(s), shape (n, 2): each brake
        ``(-min(a_max, v/dt), c_j)``, then each cruise ``(0, c_j)`` (at rest they coincide)."""
        s = robot.state(state)
        c = self.rates(robot)
        order = [(self.turns - 1) // 2] + [j for j in range(self.turns) if j != (self.turns - 1) // 2]
        a = self.brake_accel(robot, float(s[3]))
        out = [[a, c[j]] for j in order]
        if self.cruise_steps >= 1 and a != 0.0:
            out += [[0.0, c[j]] for j in order]
        return np.array(out)


def plan_rows(robot: HeadingModel, state: NDArray[np.float64], rates: NDArray[np.float64], ks: NDArray[np.int_],
              ids: NDArray[np.int_] | None = None, first: NDArray[np.float64] | None = None) -> ManeuverPlan:
    """For each row m: ``first[m]`` (if given) for one period, then cruise ``(0, rates[m])`` for
    ``ks[m]`` periods, then brake ``(-min(a_max, v/dt), rates[m])`` to rest. ``state`` one state (4,)
    or one per row. Every period is :meth:`HeadingModel.step_rows` (no validation, a hot path)."""
    M = rates.shape[0]
    st = np.array(np.broadcast_to(np.asarray(state, float), (M, 4)))
    dt, amax = robot.dt, robot.a_max
    extra = 0 if first is None else 1
    vtop = float(st[:, 3].max()) if M else 0.0
    if first is not None and M:
        vtop = max(vtop, float((st[:, 3] + np.abs(first[:, 0]) * dt).max()))
    cap = extra + (int(ks.max()) if M else 0) + int(math.ceil(vtop / (amax * dt))) + 2
    starts = np.empty((cap + 1, M, 4))
    controls = np.zeros((cap, M, 2))
    starts[0] = st
    n_periods = np.zeros(M, dtype=int)
    period = 0
    while True:
        v = st[:, 3]
        if first is not None and period == 0:
            u = first.copy()
            moving = np.ones(M, bool)
        else:
            kk = ks + extra
            cruising = kk > period
            braking = ~cruising & (v > 0.0)
            moving = cruising | braking
            if not moving.any():
                break
            a = np.where(cruising, 0.0, np.where(braking, -np.minimum(amax, v / dt), 0.0))
            u = np.stack([a, np.where(moving, rates, 0.0)], axis=1)
            last = braking & (v <= amax * dt)
        nxt = robot.step_rows(st, u)
        if not (first is not None and period == 0):
            nxt[last, 3] = 0.0
        st = np.where(moving[:, None], nxt, st)
        n_periods += moving
        controls[period] = np.where(moving[:, None], u, 0.0)
        period += 1
        starts[period] = st
    S = starts[: period + 1]
    return ManeuverPlan(ids=np.zeros((M, 2), int) if ids is None else ids, starts=S, controls=controls[:period],
                        n_periods=n_periods, admitted=np.ones(M, bool), stops=S[-1, :, :2].copy())
