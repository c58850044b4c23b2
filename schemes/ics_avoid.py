"""ICS-AVOID (Martinez-Gomez & Fraichard 2009, [10]; paper §II.C).

Candidates: the shared sampled controls **plus** ``Kernel(s)`` (SPEC §6). A
control ``u`` is admissible if the transition ``s -> s' = step(s, u)`` is
certified collision-free and ``s'`` is not in ``ICS_E`` under the model seen
from ``t0 + dt`` (``world.shifted(dt)``): the scheme reasons over an infinite
horizon. Candidates are tried in objective order and the first admissible one
is taken; by the kernel theorem some candidate is admissible whenever ``s`` is
outside ``ICS_E`` and the model is time-consistent.

Speed-ups that keep the meaning: all transitions are checked at once; each ICS
check runs compiled with early exit (:mod:`safety._kernel`) and tries the tail of
the last witness first (warm start).

Fallback (nothing admissible): the kernel control whose first predicted
collision comes latest: the first failing time of its transition if that
fails, else ``dt`` plus the latest first-failure time over the maneuvers of
E(s') (ties: the larger transition clearance).
"""

from __future__ import annotations

import numpy as np

from safety import BrakingManeuvers, ICSChecker, PointMass, WorldModel
from safety.checker import DEFAULT_MARGIN

from .base import Decision, Scheme

__all__ = ["ICSAvoid"]


class ICSAvoid(Scheme):
    name = "ICS-AVOID"

    def __init__(self, robot: PointMass, maneuvers: BrakingManeuvers | None = None, *,
                 substeps: int = 4, margin: float = DEFAULT_MARGIN, **kw):
        super().__init__(robot, **kw)
        self.checker = ICSChecker(robot, maneuvers, substeps=substeps, margin=margin)
        self._hint: tuple[int, int] | None = None

    def reset(self) -> None:
        self._hint = None

    def decide(self, state: object, goal: object, world: WorldModel) -> Decision:
        s, g = self._inputs(state, goal, world)
        robot, checker = self.robot, self.checker
        kernel = checker.kernel(s)
        cands = self.ordered(s, g, kernel)
        tc = checker.transitions_clearance(s, cands, world)
        v1 = s[2:][None, :] + cands * robot.dt
        speed_ok = np.hypot(*v1.T) <= (np.inf if robot.v_max is None else robot.v_max * (1 + 1e-9))
        valid = (tc > checker.margin) & speed_ok
        w1 = world.shifted(robot.dt)
        evaluated = 0
        for i in np.nonzero(valid)[0]:
            evaluated += 1
            verdict = checker.check(robot.step(s, cands[i]), w1, hint=self._hint)
            if not verdict.is_ics:
                self._hint = checker.maneuvers.tail(verdict.witness)  # type: ignore[arg-type]
                return Decision(cands[i].copy(), True, len(cands), evaluated, min(float(tc[i]), verdict.clearance),
                                verdict.witness)
        # best effort: the kernel control whose first predicted collision comes latest
        k = checker.latest_collision(s, kernel, world)
        self._hint = None
        u = kernel[k].copy()
        return Decision(u, False, len(cands), evaluated + len(kernel),
                        float(checker.transitions_clearance(s, u[None, :], world)[0]))
