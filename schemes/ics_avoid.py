"""ICS-AVOID (Martinez-Gomez & Fraichard 2009, [10]; paper §II.C).

Candidates: the shared sampled controls **plus** ``Kernel(s)`` (docs/contract.md §6). A
control ``u`` is admissible if the transition ``s -> s' = step(s, u)`` is
certified collision-free and ``s'`` is not in ``ICS_E`` under the model seen
from ``t0 + dt`` (the same model from time ``dt``: ``check(..., at_period=1)``, which
is ``world.shifted(dt)`` without re-basing): the scheme reasons over an infinite
horizon. Candidates are tried in objective order and the first admissible one
is taken; by the kernel theorem some candidate is admissible whenever ``s`` is
outside ``ICS_E`` and the model is time-consistent.

Speed-ups that keep the meaning: the whole scan - transitions and next-state
checks, candidate after candidate - is one compiled call
(:meth:`safety.ICSChecker.first_admissible`); each ICS check exits at its first
certified maneuver, tries the tail of the last witness first (warm start), and
after a failed first maneuver leaves out obstacles no maneuver can come near
(broad phase, T8).

Fallback (nothing admissible): the kernel control whose first predicted
collision comes latest: the first failing time of its transition if that
fails, else ``dt`` plus the latest first-failure time over the maneuvers of
E(s') (ties: the larger transition clearance). For a unicycle or car the
ranking also takes the shared candidates: their kernel holds no motion at all
once they are at rest (every turning brake from rest stays put), and a robot
that may only stay put cannot leave the path of what is coming
(docs/choices.md "Robot models").
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from safety import BrakingManeuvers, HeadingModel, ICSChecker, PointMass, TurningBrakes, WorldModel
from safety.checker import DEFAULT_MARGIN

from .base import Decision, Scheme, next_speeds

__all__ = ["ICSAvoid"]


class ICSAvoid(Scheme):
    """ICS-AVOID (Martinez-Gomez & Fraichard 2009, [10]; paper §II.C; module docstring): a candidate
    control is admissible if the transition is certified collision-free and the next state is not in
    ICS_E; the candidates include the Safe Control Kernel, so one is admissible whenever the state is
    outside ICS_E under a time-consistent model (docs/contract.md §6-7).

    ``robot``: a point mass, unicycle or car; ``maneuvers``: the family E (default: the robot's, :class:`BrakingManeuvers`
    or :class:`TurningBrakes`); ``substeps``, ``margin`` [m],
    ``compiled``: as for :class:`ICSChecker`; the other keywords as for :class:`Scheme`. Raises
    :class:`InvalidInputError` for a bad parameter."""

    name = "ICS-AVOID"

    def __init__(self, robot: "PointMass | HeadingModel", maneuvers: "BrakingManeuvers | TurningBrakes | None" = None, *,
                 substeps: int = 4, margin: float = DEFAULT_MARGIN, compiled: bool = True, notion: str = "ics", **kw):
        super().__init__(robot, **kw)
        # notion "passive": next states need only be passively safe (docs/contract.md §12.2)
        self.checker = ICSChecker(robot, maneuvers, substeps=substeps, margin=margin, compiled=compiled,
                                  notion=notion)
        self._hint: tuple[int, int] | None = None

    def reset(self) -> None:
        """See :meth:`Scheme.reset`: forgets the last witness (the warm-start hint)."""
        self._hint = None

    def decide(self, state: ArrayLike, goal: ArrayLike, world: WorldModel) -> Decision:
        """See :meth:`Scheme.decide`. Admissible: transition certified and next state (at model time
        ``dt``) outside ICS_E; the tail of the witness is remembered as the next decision's hint.
        ``clearance``: the smaller of the transition's and the witness's [m]; ``witness``: the
        maneuver certifying the next state. Fallback: the kernel control whose first predicted
        collision comes latest."""
        s, g = self._inputs(state, goal, world)
        robot, checker = self.robot, self.checker
        fam = checker.maneuvers
        # s is validated already: the family's unvalidated Kernel(s) (exactly its kernel's rows)
        kernel = fam.kernel_of(robot, s) if type(fam) is BrakingManeuvers else checker.kernel(s)  # type: ignore[arg-type]
        cands, src = self.ordered_with_source(s, g, kernel)
        scores = np.where(src >= 0, np.nan, 0.0)      # the fallback's ranking, filled in by the scan
        got = checker.first_admissible(s, cands, world, hint=self._hint, scores=scores)
        if got is not None:
            i, verdict, tci, evaluated = got
            if i >= 0:
                self._hint = checker.maneuvers.tail(verdict.witness)  # type: ignore[arg-type, union-attr]
                return Decision(cands[i].copy(), True, len(cands), evaluated, min(tci, verdict.clearance),  # type: ignore[union-attr]
                                verdict.witness)  # type: ignore[union-attr]
            ks = np.full(len(kernel), np.nan)
            ks[src[src >= 0]] = scores[src >= 0]
            return self._fallback(s, kernel, world, len(cands), evaluated, ks)
        # the same scan in Python (a world the compiled engine cannot take)
        tc = checker.transitions_clearance(s, cands, world)
        speed_ok = next_speeds(robot, s, cands) <= (np.inf if robot.v_max is None else robot.v_max * (1 + 1e-9))
        valid = (tc > checker.margin) & speed_ok
        evaluated = 0
        for i in map(int, np.nonzero(valid)[0]):
            evaluated += 1
            verdict = checker.check(robot.step(s, cands[i]), world, hint=self._hint, at_period=1)
            if not verdict.is_ics:
                self._hint = checker.maneuvers.tail(verdict.witness)  # type: ignore[arg-type]
                return Decision(cands[i].copy(), True, len(cands), evaluated, min(float(tc[i]), verdict.clearance),
                                verdict.witness)
        return self._fallback(s, kernel, world, len(cands), evaluated)

    def _fallback(self, s: np.ndarray, kernel: np.ndarray, world: WorldModel, n: int, evaluated: int,
                  scores: np.ndarray | None = None) -> Decision:
        """Best effort: the kernel control (for a heading model: or shared candidate) whose first
        predicted collision comes latest."""
        checker = self.checker
        if checker.body:
            kernel = np.unique(np.vstack([kernel, self.candidates(s)]), axis=0)
            scores = None
        k = checker.latest_collision(s, kernel, world, scores)
        self._hint = None
        u = kernel[k].copy()
        return Decision(u, False, n, evaluated + len(kernel),
                        float(checker.transitions_clearance(s, u[None, :], world)[0]))
