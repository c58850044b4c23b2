"""The scheme interface and what all schemes share (SPEC §7).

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

from safety import PointMass, WorldModel
from safety import _validate as V
from safety.errors import InvalidInputError

__all__ = ["Scheme", "Decision", "candidate_controls", "objective", "preferred_velocity"]


@dataclass(frozen=True)
class Decision:
    """What a scheme decided: ``control`` (|control| <= a_max); ``admissible`` False when it fell
    back to best effort; ``candidates`` in its set, ``evaluated`` of them tested; ``clearance`` the
    scheme's own clearance figure for the chosen control; ``witness`` (ICS-AVOID) the maneuver
    certifying the next state."""

    control: np.ndarray
    admissible: bool
    candidates: int
    evaluated: int
    clearance: float
    witness: tuple[int, int] | None = None


def candidate_controls(robot: PointMass, rings: int = 3, directions: int = 16) -> np.ndarray:
    """``u = 0`` plus ``rings x directions`` controls on circles of radius ``a_max i / rings``."""
    out = [np.zeros(2)]
    for i in range(1, rings + 1):
        rad = robot.a_max * i / rings
        for j in range(directions):
            th = 2 * np.pi * (j + 0.5 * (i % 2)) / directions   # staggered rings
            out.append(rad * np.array([np.cos(th), np.sin(th)]))
    return np.array(out)


def preferred_velocity(robot: PointMass, state: np.ndarray, goal: np.ndarray, speed: float) -> np.ndarray:
    """``v_pref = speed unit(goal - p)`` (zero at the goal)."""
    d = goal - state[:2]
    n = float(np.hypot(*d))
    return np.zeros(2) if n == 0.0 else speed * d / n


def objective(robot: PointMass, state: np.ndarray, controls: np.ndarray, v_pref: np.ndarray) -> np.ndarray:
    """Cost of each control: ``|v + u dt - v_pref|`` (lower is better)."""
    v1 = state[2:][None, :] + controls * robot.dt
    return np.hypot(*(v1 - v_pref[None, :]).T)


class Scheme(ABC):
    """A collision-avoidance scheme: ``decide(state, goal, world) -> Decision``."""

    name: str = "scheme"

    def __init__(self, robot: PointMass, *, rings: int = 3, directions: int = 16, speed: float | None = None):
        if not isinstance(robot, PointMass):
            raise InvalidInputError("robot", robot, "a PointMass")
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
        """Forget any memory between decisions (a new run)."""

    def _inputs(self, state: object, goal: object, world: object) -> tuple[np.ndarray, np.ndarray]:
        s = self.robot.state(state)
        g = V.array("goal", goal, (2,))
        if not isinstance(world, WorldModel):
            raise InvalidInputError("world", world, "a WorldModel")
        return s, g

    def candidates(self, state: np.ndarray) -> np.ndarray:
        """The shared candidate set, less controls whose next speed exceeds ``v_max``."""
        c = self._candidates
        if self.robot.v_max is not None:
            v1 = state[2:][None, :] + c * self.robot.dt
            keep = np.hypot(*v1.T) <= self.robot.v_max * (1 + 1e-9)
            if keep.any():
                c = c[keep]
            else:  # over the cap already: keep the ones that slow down the most
                c = c[np.argsort(np.hypot(*v1.T))[:1]]
        return c

    def ordered(self, state: np.ndarray, goal: np.ndarray, extra: np.ndarray | None = None) -> np.ndarray:
        """The candidates (plus ``extra`` controls), best objective first (stable order on ties)."""
        return self.ordered_with_source(state, goal, extra)[0]

    def ordered_with_source(self, state: np.ndarray, goal: np.ndarray,
                            extra: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`ordered`, and for each row the index of the ``extra`` control it is (-1: a shared one)."""
        base = self.candidates(state)
        c = base if extra is None else np.vstack([base, extra])
        cost = objective(self.robot, state, c, preferred_velocity(self.robot, state, goal, self.speed))
        perm = np.argsort(cost, kind="stable")
        return c[perm], np.where(perm >= len(base), perm - len(base), -1)

    @abstractmethod
    def decide(self, state: object, goal: object, world: WorldModel) -> Decision:
        """Choose the control for the next period."""
