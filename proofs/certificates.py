"""The independent certificate checker (SPEC §8).

``check_certificate(cert, world)`` accepts a :class:`safety.Certificate` only
if every claim in it follows from the robot, state, control and world model
alone, recomputed here with :mod:`proofs.reference` (never the fast engine):

1. the parameters are sane and ``|control| <= a_max``; ``next_state = step(state, control)``;
2. the witness ``e(j, k)`` from ``next_state`` respects ``v_max`` and ``a_max``;
3. the sample times are the grid of "control, then witness", from 0 to its stop;
4. each claimed centre distance equals the recomputed one, each claimed speed
   bound is at least the recomputed speed (robot per interval, obstacle ``w_i``);
5. the claimed rest-phase distances and wall clearance are at most the exact
   recomputed ones;
6. with those numbers, every interval's Lipschitz bound, every rest distance
   and the wall clearance are at least the claimed ``clearance`` (less the
   radii), and ``clearance > margin >= 0``;
7. the world model is the one certified (SHA-256 digest).

Any failure raises :class:`CertificateRejected` with the reason.
"""

from __future__ import annotations

import math

from safety.errors import SafetyError
from safety.robot import PointMass
from safety.maneuvers import BrakingManeuvers
from safety.world import WorldModel

from .reference import Path, RawObstacle, _dist, _maneuver_path, path_clearance

__all__ = ["check_certificate", "CertificateRejected"]

#: Agreement required between a claimed and a recomputed number, in metres
#: (or m/s): far above rounding (~1e-13), far below anything physical.
TOL = 1e-9


class CertificateRejected(SafetyError):
    """The certificate does not prove what it claims; the message says which claim fails."""


def _reject(msg: str) -> None:
    raise CertificateRejected(msg)


def check_certificate(cert: object, world: WorldModel, robot: PointMass | None = None) -> None:
    """Accept ``cert`` (return None) or raise :class:`CertificateRejected` with the reason.

    ``robot``, if given, must equal the certificate's robot (so a certificate
    for another robot is not accepted for yours).
    """
    from safety.certify import Certificate

    if not isinstance(cert, Certificate):
        _reject(f"not a Certificate: {type(cert).__name__}")
    if not isinstance(world, WorldModel):
        _reject("world must be a WorldModel")
    rb = cert.robot
    if robot is not None and robot != rb:
        _reject(f"certificate is for robot {rb}, not {robot}")
    # 7. the world
    if cert.world_digest != world.digest():
        _reject("world model digest differs: the certificate was made for another world model")
    # 1. parameters
    for name in ("radius", "a_max", "dt"):
        x = getattr(rb, name)
        if not (isinstance(x, float) and math.isfinite(x) and x > 0):
            _reject(f"robot.{name} = {x!r} is not a positive number")
    if not (math.isfinite(cert.margin) and cert.margin >= 0.0):
        _reject(f"margin = {cert.margin!r} must be >= 0")
    if cert.substeps < 1 or cert.directions < 1 or cert.swerve_steps < 0:
        _reject("substeps, directions or swerve_steps out of range")
    s = [float(x) for x in cert.state]
    u = [float(x) for x in cert.control]
    if len(s) != 4 or len(u) != 2 or not all(math.isfinite(x) for x in s + u):
        _reject("state or control malformed")
    if math.hypot(*u) > rb.a_max * (1 + 1e-9):
        _reject(f"|control| = {math.hypot(*u)} exceeds a_max = {rb.a_max}")
    first = Path(rb, tuple(s))  # type: ignore[arg-type]
    first.push(u[0], u[1])
    if any(abs(a - float(b)) > TOL for a, b in zip(first.end, cert.next_state)) or len(cert.next_state) != 4:
        _reject(f"next_state {list(cert.next_state)} is not step(state, control) = {list(first.end)}")
    if rb.v_max is not None and math.hypot(first.end[2], first.end[3]) > rb.v_max * (1 + 1e-9):
        _reject("the control drives the speed above v_max")
    # 2. the witness
    j, k = cert.witness
    if not (0 <= k <= cert.swerve_steps and (k == 0 or 0 <= j < cert.directions)):
        _reject(f"witness {cert.witness} is not in the maneuver family")
    fam = BrakingManeuvers(cert.directions, cert.swerve_steps)
    tail, admitted = _maneuver_path(rb, fam, first.end, 0 if k == 0 else j, k)
    if not admitted:
        _reject(f"witness {cert.witness} exceeds v_max: it is not in E(next_state)")
    full = Path(rb, tuple(s))  # type: ignore[arg-type]
    resting = s[2] == 0.0 and s[3] == 0.0 and u[0] == 0.0 and u[1] == 0.0 and not tail.periods
    # a robot at rest that stays at rest forever: no moving period at all, the rest phase starts at 0
    full.periods = [] if resting else first.periods + tail.periods
    full.end = tail.end
    for (_, _, _, _, ux, uy) in full.periods:
        if math.hypot(ux, uy) > rb.a_max * (1 + 1e-9):
            _reject("a control of the path exceeds a_max")
    # 3. the grid
    m, dt = cert.substeps, rb.dt
    h = dt / m
    samples = []
    for p, (x, y, vx, vy, ux, uy) in enumerate(full.periods):
        for i in range(m):
            tau = i * h
            samples.append((p * dt + tau, x + vx * tau + 0.5 * ux * tau * tau, y + vy * tau + 0.5 * uy * tau * tau,
                            math.hypot(vx + ux * tau, vy + uy * tau)))
    samples.append((full.t_stop, full.end[0], full.end[1], math.hypot(full.end[2], full.end[3])))
    G = len(samples)
    times = [float(t) for t in cert.times]
    if len(times) != G or any(abs(a - b[0]) > TOL for a, b in zip(times, samples)):
        _reject(f"sample times are not the grid of control + witness {cert.witness} ({G} samples from 0 to {full.t_stop})")
    obstacles = [RawObstacle(o) for o in world.obstacles]
    N = len(obstacles)
    if len(cert.obstacle_speed_bounds) != N or len(cert.rest_distances) != N or len(cert.distances) != N:
        _reject(f"the certificate speaks of {len(cert.distances)} obstacles, the world has {N}")
    if len(cert.robot_speed_bounds) != G - 1:
        _reject("one robot speed bound per sample interval is required")
    # 4. distances and Lipschitz constants
    lr = [float(x) for x in cert.robot_speed_bounds]
    for g in range(G - 1):
        if lr[g] < max(samples[g][3], samples[g + 1][3]) - TOL:
            _reject(f"robot speed bound {lr[g]} on interval {g} is below the robot's speed there")
    claim = float(cert.clearance)
    if not claim > cert.margin:
        _reject(f"claimed clearance {claim} is not above the margin {cert.margin}")
    ex, ey = full.end[0], full.end[1]
    if abs(float(cert.rest_point[0]) - ex) > TOL or abs(float(cert.rest_point[1]) - ey) > TOL:
        _reject(f"rest point {list(cert.rest_point)} is not where the witness stops ({ex}, {ey})")
    for i, ob in enumerate(obstacles):
        w = float(cert.obstacle_speed_bounds[i])
        if w < ob.w - TOL:
            _reject(f"obstacle {i}: claimed speed bound {w} is below its speed {ob.w}")
        R = rb.radius + ob.radius
        d = [float(x) for x in cert.distances[i]]
        if len(d) != G:
            _reject(f"obstacle {i}: {len(d)} distances for {G} samples")
        for g, (t, x, y, _) in enumerate(samples):
            true = _dist(x, y, *ob.at(t))
            if abs(true - d[g]) > TOL:
                _reject(f"obstacle {i}: distance at t = {t} claimed {d[g]}, recomputed {true}")
        for g in range(G - 1):
            bound = 0.5 * (d[g] + d[g + 1] - (lr[g] + w) * h) - R
            if bound < claim - TOL:
                _reject(f"obstacle {i}: Lipschitz bound {bound} on [{samples[g][0]}, {samples[g + 1][0]}] "
                        f"is below the claimed clearance {claim}")
        # 5. rest phase
        rd = float(cert.rest_distances[i])
        true = ob.trace_distance(ex, ey, full.t_stop)
        if rd > true + TOL:
            _reject(f"obstacle {i}: rest distance claimed {rd}, exact {true}")
        if rd - R < claim - TOL:
            _reject(f"obstacle {i}: rest clearance {rd - R} is below the claimed clearance {claim}")
    if world.workspace is not None:
        walls = path_clearance(rb, full, WorldModel([], world.workspace), m, rest=False)
        wc = float(cert.wall_clearance)
        if wc > walls + TOL:
            _reject(f"wall clearance claimed {wc}, exact {walls}")
        if wc < claim - TOL:
            _reject(f"wall clearance {wc} is below the claimed clearance {claim}")
