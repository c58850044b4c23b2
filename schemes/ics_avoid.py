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

Fallback (nothing admissible): the kernel control whose first predicted
collision comes latest: the first failing time of its transition if that
fails, else ``dt`` plus the latest first-failure time over the maneuvers of
E(s') (ties: the larger transition clearance).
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
        ordered = [int(i) for i in order if valid[i]]
        pos = 0
        sizes = [1, 4, 16]
        while pos < len(ordered):
            size = sizes.pop(0) if sizes else len(ordered)
            group = ordered[pos: pos + size]
            pos += len(group)
            # candidates the pre-pass already certified need no full check
            first_pre = next((g for g in group if pre_best[g][1] > checker.margin), None)
            upto = group if first_pre is None else group[: group.index(first_pre)]
            verdicts = dict(zip(upto, checker.check_many(np.array([nxt[g] for g in upto]).reshape(-1, 4), w1)))
            for g in group:
                evaluated += 1
                if g in verdicts:
                    v = verdicts[g]
                    if v.is_ics:
                        continue
                    witness, clearance = v.witness, v.clearance
                else:
                    j, c = pre_best[g]
                    witness, clearance = quick[j], c
                self._hint = checker.maneuvers.tail(witness)  # type: ignore[arg-type]
                return Decision(cands[g].copy(), True, len(cands), evaluated, min(float(tc[g]), clearance), witness)
        # best effort: the kernel control whose first predicted collision comes latest
        pool = np.nonzero(is_kernel)[0]
        k = checker.latest_collision(s, cands[pool], world)
        self._hint = None
        return Decision(cands[pool[k]].copy(), False, len(cands), evaluated + len(pool), float(tc[pool[k]]))
