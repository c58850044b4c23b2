"""Closed-loop runs for the scheme tests, with a time-consistent world (model = truth).

Collisions are counted in continuous time with the benchmark simulator's exact
per-period contact test (:func:`benchmarks.simulate.period_contacts`).
"""

from __future__ import annotations

import numpy as np

import safety as S
from benchmarks.simulate import period_contacts


def run(scheme, world: S.WorldModel, start, goal, steps: int) -> dict:
    robot = scheme.robot
    scheme.reset()
    s = np.array(start, float)
    contacts = 0
    in_contact = np.zeros(len(world.obstacles), bool)
    wall_in = False
    no_adm = 0
    first_hit = None
    for k in range(steps):
        d = scheme.decide(s, goal, world)
        u = np.asarray(d.control, float)
        assert u.shape == (2,) and np.hypot(*u) <= robot.a_max * (1 + 1e-9)
        no_adm += not d.admissible
        hits, wall = period_contacts(s, u, robot.dt, robot.radius, world)
        new = int((hits & ~in_contact).sum()) + int(wall and not wall_in)
        if new and first_hit is None:
            first_hit = k
        contacts += new
        s = robot.step(s, u)
        world = world.shifted(robot.dt)
        in_contact = np.array([np.hypot(*(o.position(0.0) - s[:2])) < robot.radius + o.radius for o in world.obstacles],
                              dtype=bool)
        ws = world.workspace
        r = robot.radius
        wall_in = ws is not None and bool(min(s[0] - r - ws.xmin, s[1] - r - ws.ymin,
                                              ws.xmax - s[0] - r, ws.ymax - s[1] - r) < 0)
    return {"collisions": contacts, "no_admissible": no_adm, "first_hit": first_hit, "final": s}


def witness_control(checker: S.ICSChecker, state, witness) -> np.ndarray:
    """The first control of maneuver ``witness`` from ``state`` (zero for a robot at rest whose
    witness is to stay at rest): the control the kernel theorem (T6) says is admissible."""
    plan = checker.maneuvers.plan(checker.robot, state)
    i = checker.maneuvers.index(witness)
    return plan.controls[0, i] if plan.n_periods[i] else np.zeros(2)
