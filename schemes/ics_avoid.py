"""ICS-AVOID (Martinez-Gomez & Fraichard 2009, [10]; paper §II.C).

Candidates: the shared sampled controls **plus** ``Kernel(s)`` (SPEC §6). A
control ``u`` is admissible if the transition ``s -> s' = step(s, u)`` is
certified collision-free and ``s'`` is not in ``ICS_E`` under the model seen
from ``t0 + dt`` (``world.shifted(dt)``): the scheme reasons over an infinite
horizon. Candidates are tried in objective order and the first admissible one
is taken; by the kernel theorem some candidate is admissible whenever ``s`` is
outside ``ICS_E`` and the model is time-consistent.

Speed-ups that keep the meaning: all transitions are checked at once; the tail
of the last witness is tried first in each ICS check (warm start).

Fallback (nothing admissible): among the kernel controls with a certified
transition (or all kernel controls if none), the one whose next state has the
largest best-maneuver clearance ``max_e c(e)`` (closest to leaving ICS_E).
"""

from __future__ import annotations

import numpy as np

from safety import BrakingManeuvers, ICSChecker, PointMass, WorldModel
from safety.checker import DEFAULT_MARGIN

from .base import Decision, Scheme, objective, preferred_velocity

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
        sampled = self.candidates(s)
        cands = np.vstack([sampled, kernel])
        is_kernel = np.r_[np.zeros(len(sampled), bool), np.ones(len(kernel), bool)]
        order = np.argsort(objective(robot, s, cands, preferred_velocity(robot, s, g, self.speed)), kind="stable")
        tc = checker.transitions_clearance(s, cands, world)
        v1 = s[2:][None, :] + cands * robot.dt
        speed_ok = np.hypot(*v1.T) <= (np.inf if robot.v_max is None else robot.v_max * (1 + 1e-9))
        valid = (tc > checker.margin) & speed_ok
        w1 = world.shifted(robot.dt)
        nxt = {int(i): robot.step(s, cands[i]) for i in np.nonzero(valid)[0]}
        # warm start (a pre-pass, same meaning): the last witness's tail and the brake, for all candidates at once
        quick = [m for m in dict.fromkeys([self._hint or (0, 0), (0, 0)])]
        vi = np.array(sorted(nxt), dtype=int)
        pre = checker.screen(np.array([nxt[i] for i in vi]).reshape(-1, 4), w1, quick) if len(vi) else np.zeros((0, 1))
        pre_best = {int(i): (int(np.argmax(row)), float(np.max(row))) for i, row in zip(vi, pre)}
        evaluated = 0
        for i in order:
            i = int(i)
            if not valid[i]:
                continue
            evaluated += 1
            j, c = pre_best[i]
            if c > checker.margin:
                witness, clearance = quick[j], c
            else:
                verdict = checker.check(nxt[i], w1, hint=self._hint)
                if verdict.is_ics:
                    continue
                witness, clearance = verdict.witness, verdict.clearance
            self._hint = checker.maneuvers.tail(witness)  # type: ignore[arg-type]
            return Decision(cands[i].copy(), True, len(cands), evaluated, min(float(tc[i]), clearance), witness)
        # best effort: the kernel control whose next state is closest to leaving ICS_E
        pool = np.nonzero(is_kernel & valid)[0]
        if not len(pool):
            pool = np.nonzero(is_kernel)[0]
        states1 = np.array([robot.step(s, cands[i]) for i in pool])
        best = checker.screen(states1, w1, list(checker.maneuvers.maneuvers)).max(axis=1)
        scores = np.minimum(tc[pool], best)
        k = int(np.argmax(scores))
        self._hint = None
        return Decision(cands[pool[k]].copy(), False, len(cands), evaluated + len(pool), float(scores[k]))
