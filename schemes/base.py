"""The scheme interface and what all schemes share (docs/contract.md §7).

Every scheme receives the same world model, the same candidate controls
(:func:`candidate_controls`: a polar grid of ``|u| <= a_max``, the scheme's
"candidate-generation budget") and the same navigation objective
(:func:`objective`: the resulting velocity closest to
``v_pref = v_max unit(goal - p)``). Candidates are tried in objective order and
the first admissible one is taken, so the decision is the best admissible
candidate; only the admissibility test differs between schemes - the paper's
thesis (§III): how far, and how, each reasons about the future.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from safety import HeadingModel, PointMass, WorldModel
from safety import _validate as V
from safety.errors import InvalidInputError

from ._kernels import order_point_mass

__all__ = ["Scheme", "Decision", "candidate_controls", "objective", "preferred_velocity", "next_velocities",
           "next_speeds", "point_mass_only", "peer_module"]


@dataclass(frozen=True)
class Decision:
    """What a scheme decided (:meth:`Scheme.decide`): ``control`` [m/s^2] (|control| <= a_max);
    ``admissible`` False when it fell back to best effort (a step with "no admissible control",
    docs/contract.md §7); ``candidates`` in its set, ``evaluated`` of them tested; ``clearance`` [m]
    the scheme's own clearance figure for the chosen control; ``witness`` (ICS-AVOID) the maneuver
    certifying the next state; ``events``: what the scheme had to do beyond its own rule this step -
    ``"fallback"`` (nothing passed its test: a best effort), ``"relaxed"`` (a constraint was relaxed
    to make its program feasible), ``"clipped"`` (its output exceeded the robot's bounds and was
    cut back), ``"failed"`` (its solver did not converge) - counted per run by the benchmark."""

    control: np.ndarray
    admissible: bool
    candidates: int
    evaluated: int
    clearance: float
    witness: tuple[int, int] | None = None
    events: tuple[str, ...] = ()


_NO_EXTRA = np.zeros((0, 2))


def candidate_controls(robot: "PointMass | HeadingModel", rings: int = 3, directions: int = 16) -> NDArray[np.float64]:
    """``u = 0`` plus ``rings x directions`` controls [m/s^2] on circles of radius ``a_max i / rings``
    (odd rings rotated half a step): the candidate set every scheme shares, shape
    ``(1 + rings * directions, 2)`` (docs/contract.md §7). For a unicycle or car, the box grid
    ``a in {a_max i / rings : |i| <= rings}`` x ``c in {c_max (2 l / directions - 1)... }``:
    ``2 rings + 1`` accelerations times ``directions // 2 + 1`` evenly spaced values of the second
    control from ``-c_max`` to ``c_max`` (so 7 x 9 = 63 by default; straight included). No validation."""
    if isinstance(robot, HeadingModel):
        nc = directions // 2 + 1
        acc = robot.a_max * np.arange(-rings, rings + 1) / rings
        cs = np.linspace(-robot.c_max, robot.c_max, nc) if nc > 1 else np.zeros(1)
        # the zero control first (as for the point mass), then the grid
        grid = np.array([[a, c] for a in acc for c in cs if not (a == 0.0 and c == 0.0)])
        return np.vstack([np.zeros((1, 2)), grid])
    out = [np.zeros(2)]
    for i in range(1, rings + 1):
        rad = robot.a_max * i / rings
        for j in range(directions):
            th = 2 * np.pi * (j + 0.5 * (i % 2)) / directions   # staggered rings
            out.append(rad * np.array([np.cos(th), np.sin(th)]))
    return np.array(out)


def preferred_velocity(robot: "PointMass | HeadingModel", state: NDArray[np.float64], goal: NDArray[np.float64],
                       speed: float) -> NDArray[np.float64]:
    """``v_pref = speed unit(goal - p)`` [m/s] (zero at the goal), ``p`` the position of ``state``
    and ``goal`` [m] (docs/contract.md §7). No validation."""
    d = goal - state[:2]
    n = float(np.hypot(*d))
    return np.zeros(2) if n == 0.0 else speed * d / n


def next_velocities(robot: "PointMass | HeadingModel", state: NDArray[np.float64],
                    controls: NDArray[np.float64]) -> NDArray[np.float64]:
    """The world-frame velocity [m/s] one period after ``state`` under each control, shape (C, 2):
    ``v + u dt`` for the point mass, ``v' (cos theta', sin theta')`` of the model's step for a
    unicycle or car. No validation."""
    if isinstance(robot, HeadingModel):
        nxt = robot.step_rows(np.broadcast_to(state, (controls.shape[0], 4)).copy(), controls)
        return nxt[:, 3:4] * np.stack([np.cos(nxt[:, 2]), np.sin(nxt[:, 2])], axis=1)
    return state[2:][None, :] + controls * robot.dt


def next_speeds(robot: "PointMass | HeadingModel", state: NDArray[np.float64],
                controls: NDArray[np.float64]) -> NDArray[np.float64]:
    """The speed [m/s] one period after ``state`` under each control, shape (C,). No validation."""
    if isinstance(robot, HeadingModel):
        return np.maximum(state[3] + controls[:, 0] * robot.dt, 0.0)
    v1 = state[2:][None, :] + controls * robot.dt
    return np.hypot(v1[:, 0], v1[:, 1])


def objective(robot: "PointMass | HeadingModel", state: NDArray[np.float64], controls: NDArray[np.float64],
              v_pref: NDArray[np.float64]) -> NDArray[np.float64]:
    """Cost [m/s] of each control (rows of ``controls``): ``|v' - v_pref|`` with ``v'`` the velocity
    after one period (:func:`next_velocities`; ``v + u dt`` for the point mass), the shared
    navigation objective (lower is better; docs/contract.md §7). No validation.

    For a unicycle or car the speed in ``v'`` is at least ``a_max dt / 4`` (below any speed a
    candidate reaches from rest): at rest with the goal behind, every forward candidate points away
    and a turn in place (speed 0) would cost exactly what staying costs, so the robot never turned
    towards its goal; with that floor the turn towards the goal is the cheapest move."""
    if isinstance(robot, HeadingModel):
        nxt = robot.step_rows(np.broadcast_to(state, (controls.shape[0], 4)).copy(), controls)
        speed = np.maximum(nxt[:, 3], 0.25 * robot.a_max * robot.dt)
        v1 = speed[:, None] * np.stack([np.cos(nxt[:, 2]), np.sin(nxt[:, 2])], axis=1)
    else:
        v1 = next_velocities(robot, state, controls)
    return np.hypot(*(v1 - v_pref[None, :]).T)


def point_mass_only(robot: object, why: str) -> None:
    """Refuse a unicycle or car for a peer stated for the point mass (:class:`InvalidInputError`)."""
    if isinstance(robot, HeadingModel):
        raise InvalidInputError("robot", robot, f"a PointMass ({why})")


def peer_module(module: str, scheme: str):
    """Import a peer's solver ``module`` (the ``peers`` extra), or a clear :class:`InvalidInputError`."""
    import importlib
    try:
        return importlib.import_module(module)
    except ImportError:                 # pragma: no cover - the peers extra
        raise InvalidInputError(scheme, module, f"{module} installed (pip install 'ics-safety[peers]')") from None


class Scheme(ABC):
    """A collision-avoidance scheme: ``decide(state, goal, world) -> Decision`` (docs/contract.md §7;
    the paper's §II). ``rings`` x ``directions``: the shared candidate controls
    (:func:`candidate_controls`); ``speed`` [m/s]: the preferred speed (default ``v_max``).

    Raises :class:`InvalidInputError` for a robot that is not a :class:`PointMass`, a non-positive
    ``rings``, ``directions`` or ``speed``, or no ``speed`` for a robot without ``v_max``."""

    name: str = "scheme"

    def __init__(self, robot: "PointMass | HeadingModel", *, rings: int = 3, directions: int = 16,
                 speed: float | None = None):
        if not isinstance(robot, (PointMass, HeadingModel)):
            raise InvalidInputError("robot", robot, "a PointMass, Unicycle or Bicycle")
        self.robot = robot
        self.rings = V.integer("rings", rings, minimum=1)
        self.directions = V.integer("directions", directions, minimum=1)
        if speed is None:
            if robot.v_max is None:
                raise InvalidInputError("speed", None, "given when the robot has no v_max (the preferred speed)")
            speed = robot.v_max
        self.speed = V.real("speed", speed, positive=True)
        self._candidates = candidate_controls(robot, self.rings, self.directions)

    def reset(self) -> None:
        """Forget any memory between decisions (a new run). The base scheme keeps none."""

    def _inputs(self, state: ArrayLike, goal: ArrayLike,
                world: object) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        s = self.robot.state(state)
        g = V.array("goal", goal, (2,))
        if not isinstance(world, WorldModel):
            raise InvalidInputError("world", world, "a WorldModel")
        return s, g

    def candidates(self, state: NDArray[np.float64]) -> NDArray[np.float64]:
        """The shared candidate set [m/s^2], less controls whose next speed exceeds ``v_max`` (when all
        do, the one that slows down most). No validation."""
        c = self._candidates
        if self.robot.v_max is not None:
            sp = next_speeds(self.robot, state, c)
            keep = sp <= self.robot.v_max * (1 + 1e-9)
            if keep.any():
                c = c[keep]
            else:  # over the cap already: keep the ones that slow down the most
                c = c[np.argsort(sp)[:1]]
        return c

    def ordered(self, state: NDArray[np.float64], goal: NDArray[np.float64],
                extra: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """The candidates (plus ``extra`` controls), best :func:`objective` first (stable order on
        ties), shape (n, 2). No validation."""
        return self.ordered_with_source(state, goal, extra)[0]

    def ordered_with_source(self, state: NDArray[np.float64], goal: NDArray[np.float64],
                            extra: NDArray[np.float64] | None = None) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
        """:meth:`ordered`, and for each row the index of the ``extra`` control it is (-1: a shared one).
        For the point mass one compiled pass (:func:`schemes._kernels.order_point_mass`, the same
        arithmetic and the same stable order, bit for bit)."""
        robot = self.robot
        if type(robot) is PointMass:
            vcap = -1.0 if robot.v_max is None else robot.v_max * (1 + 1e-9)
            ex = _NO_EXTRA if extra is None else np.ascontiguousarray(extra, dtype=float)
            got, src = order_point_mass(state, goal, self.speed, robot.dt, vcap, self._candidates, ex)
            if got.shape[0]:
                return got, src
        base = self.candidates(state)
        c = base if extra is None else np.vstack([base, extra])
        cost = objective(self.robot, state, c, preferred_velocity(self.robot, state, goal, self.speed))
        perm = np.argsort(cost, kind="stable")
        return c[perm], np.where(perm >= len(base), perm - len(base), -1)

    @abstractmethod
    def decide(self, state: ArrayLike, goal: ArrayLike, world: WorldModel) -> Decision:
        """Choose the control for the next period from ``state`` (``(x, y, vx, vy)``, m and m/s)
        towards ``goal`` (``(x, y)``, m) under the world model ``world``: the candidate with the best
        objective that the scheme's admissibility test accepts, else a documented best effort
        (``Decision.admissible`` False). Raises :class:`InvalidInputError` for a malformed or
        out-of-range state or goal, or a world that is not a :class:`WorldModel`."""
