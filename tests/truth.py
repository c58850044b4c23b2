"""Ground truth for the tests: dense evaluation plus local refinement of minimum distances.

The certified clearance is a *lower* bound; these helpers compute (a close
upper estimate of) the true clearance of a path, so a test can assert
``certified <= true``: sample very densely, then polish every local minimum
with a bounded scalar minimiser (the distance is smooth between breakpoints).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar

import safety as S


def true_clearance(robot: S.PointMass, fam: S.BrakingManeuvers, state, maneuver, world: S.WorldModel,
                   horizon_after_stop: float = 400.0, density: int = 200) -> float:
    """min over t in [0, t_stop + horizon] of the clearance of maneuver's path (dense + polished),
    and, after the stop, the exact trace distance (checked against dense samples elsewhere)."""
    plan = fam.plan(robot, state)
    i = fam.index(maneuver)
    n = int(plan.n_periods[i])
    t_stop = n * robot.dt
    best = np.inf
    if n:
        ts = np.linspace(0.0, t_stop, n * density + 1)
        P = fam.positions(robot, state, maneuver, ts)
        for o in world.obstacles:
            R = robot.radius + o.radius
            d = np.hypot(*(P - o.positions(ts)).T)
            best = min(best, d.min() - R)
            for g in np.nonzero((d[1:-1] <= d[:-2]) & (d[1:-1] <= d[2:]))[0] + 1:
                f = lambda t, o=o: float(np.hypot(*(fam.positions(robot, state, maneuver, [t])[0] - o.position(t))))
                res = minimize_scalar(f, bounds=(ts[g - 1], ts[g + 1]), method="bounded", options={"xatol": 1e-12})
                best = min(best, res.fun - R)
        if world.workspace is not None:
            ws, r = world.workspace, robot.radius
            best = min(best, (P[:, 0] - r - ws.xmin).min(), (P[:, 1] - r - ws.ymin).min(),
                       (ws.xmax - P[:, 0] - r).min(), (ws.ymax - P[:, 1] - r).min())
    stop = plan.stops[i]
    for o in world.obstacles:
        R = robot.radius + o.radius
        ts = np.linspace(t_stop, t_stop + horizon_after_stop, 20001)
        d = np.hypot(*(stop - o.positions(ts)).T)
        best = min(best, d.min() - R)
    if world.workspace is not None and not n:
        ws, r = world.workspace, robot.radius
        best = min(best, stop[0] - r - ws.xmin, stop[1] - r - ws.ymin, ws.xmax - stop[0] - r, ws.ymax - stop[1] - r)
    return float(best)
