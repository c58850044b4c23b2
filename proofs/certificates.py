"""The independent certificate checker (docs/contract.md §8).

``check_certificate(cert, world, robot)`` accepts a :class:`safety.Certificate` only
if every claim in it follows from the robot, state, control and world model
alone, recomputed here with :mod:`proofs.reference` (never the fast engine):

1. every field is re-read strictly from the object (exact types, finite numbers,
   exact shapes, sizes bounded before any work); the robot is the caller's;
2. the parameters are in the valid range, ``|control| <= a_max``, and
   ``next_state = step(state, control)``;
3. the witness ``e(j, k)`` from ``next_state`` is in the family and respects ``v_max``;
4. the sample times are the grid of "control, then witness", from 0 to its stop;
5. each claimed centre distance equals the recomputed one, each claimed speed
   bound is at least the recomputed speed on its interval (robot and obstacle);
6. the claimed rest-phase distances and wall clearance equal the exact ones (under the passive
   notion the rest phase is reported but not part of the claim);
7. **the verdict uses only this checker's numbers**: every interval's Lipschitz
   bound (with the recomputed distances and the larger of the claimed and the
   recomputed speeds), every exact rest clearance and the exact wall clearance
   must exceed the margin, which must be at least ``limits.MIN_MARGIN`` (the
   checker's floor: ten times the rounding bound of the valid range); the claimed
   ``clearance`` must exceed the margin and be confirmed by those numbers to
   within :data:`TOL`;
8. the world model is the one certified (SHA-256 digest).

It fails closed: every comparison is written so that a NaN fails it
(``if not (bound > margin): reject``), and anything it did not positively
verify raises :class:`CertificateRejected` with the reason.
"""

from __future__ import annotations

import math
from typing import NoReturn

import numpy as np

from safety import limits as LIM
from safety.certify import Certificate
from safety.errors import InvalidInputError, SafetyError
from safety.maneuvers import BrakingManeuvers
from safety.robot import PointMass
from safety.world import LinearPrediction, PeriodicPrediction, SampledPrediction, WorldModel

from .reference import Path, RawObstacle, _dist, _maneuver_path, path_clearance, polygons_signed_distance

__all__ = ["check_certificate", "CertificateRejected", "TOL"]

#: Relative agreement required between a claimed number and the recomputed one (of magnitude
#: ``max(1, |x|)``): far above rounding (~1e-13), far below anything physical. It only decides
#: whether a claim is *reported correctly*; the verdict itself rests on the recomputed numbers.
TOL = 1e-9

_BUILTIN = (LinearPrediction, SampledPrediction, PeriodicPrediction)


class CertificateRejected(SafetyError):
    """The certificate does not prove what it claims; the message says which claim fails (a
    :class:`safety.SafetyError`, raised by :func:`check_certificate`)."""


def _reject(msg: str) -> NoReturn:
    raise CertificateRejected(msg)


def _agrees(claim: float, true: float) -> bool:
    return abs(claim - true) <= TOL * max(1.0, abs(true))


# ---------------------------------------------------------------- strict reading of the object
# Exact types only: a subclass can redefine ``__float__``, ``__eq__``, ``__len__`` or ``__iter__`` and
# answer one thing to a check and another to the arithmetic. Everything read is converted to plain
# Python floats and ints first; the checker computes on those alone.
_FLOATS = (float, np.float64)
_INTS = (int, np.int64, np.int32)


def _num(name: str, x: object, *, unbounded: bool = False) -> float:
    """A finite real number (``+inf`` too when ``unbounded``), of an exact int or float type."""
    if type(x) not in _FLOATS and type(x) not in _INTS:
        _reject(f"{name} is a {type(x).__name__}, not a float or an int")
    if type(x) is int and not -(1 << 1023) < x < (1 << 1023):     # type: ignore[operator]
        _reject(f"{name} is an integer too large for a float")
    v = float(x)  # type: ignore[arg-type]
    if not (math.isfinite(v) or (unbounded and v == math.inf)):
        _reject(f"{name} = {v!r} is not a finite number")
    return v


def _int(name: str, x: object, lo: int, hi: int) -> int:
    if type(x) not in _INTS:
        _reject(f"{name} is a {type(x).__name__}, not an int")
    v = int(x)  # type: ignore[call-overload]
    if not (lo <= v <= hi):
        _reject(f"{name} = {v} is outside [{lo}, {hi}]")
    return v


def _str(name: str, x: object) -> str:
    if type(x) is not str:
        _reject(f"{name} is a {type(x).__name__}, not a str")
    return str.__str__(x)  # type: ignore[arg-type]


def _seq(name: str, x: object, n: int) -> list:
    """``x`` as a list of exactly ``n`` items: an exact list or tuple, or an exact float/int numpy
    array (whose first axis has ``n`` entries). Sizes are checked before anything is read."""
    if type(x) is np.ndarray:
        if not (x.ndim in (1, 2) and x.size <= LIM.MAX_CHECK_WORK):  # type: ignore[union-attr]
            _reject(f"{name} is an array of shape {x.shape}: not a vector or matrix of bounded size")  # type: ignore[union-attr]
        if x.dtype.kind not in "iuf":  # type: ignore[union-attr]
            _reject(f"{name} is not a sequence of {n} real numbers (an array of dtype {x.dtype}, {x.ndim}-d)")  # type: ignore[union-attr]
        if x.shape[0] != n:  # type: ignore[union-attr]
            _reject(f"{name} has {x.shape[0]} entries, {n} required")  # type: ignore[union-attr]
        return x.astype(np.float64).tolist() if x.ndim == 1 else [r for r in x.astype(np.float64)]  # type: ignore[union-attr]
    if type(x) not in (list, tuple):
        _reject(f"{name} is a {type(x).__name__}, not a list, tuple or array")
    if len(x) != n:  # type: ignore[arg-type]
        _reject(f"{name} has {len(x)} entries, {n} required")  # type: ignore[arg-type]
    return list(x)  # type: ignore[call-overload]


def _vec(name: str, x: object, n: int) -> list[float]:
    return [_num(f"{name}[{i}]", v) for i, v in enumerate(_seq(name, x, n))]


def _mat(name: str, x: object, rows: int, cols: int) -> list[list[float]]:
    return [_vec(f"{name}[{i}]", r, cols) for i, r in enumerate(_seq(name, x, rows))]


def _robot(name: str, rb: object) -> PointMass:
    """A fresh :class:`PointMass` built from the plain floats read off ``rb`` (exact type)."""
    if type(rb) is not PointMass:
        _reject(f"{name} is a {type(rb).__name__}, not a PointMass")
    values: dict[str, float | None] = {}
    for f in ("radius", "a_max", "dt"):
        values[f] = _num(f"{name}.{f}", getattr(rb, f))
    vmax = getattr(rb, "v_max")
    values["v_max"] = None if vmax is None else _num(f"{name}.v_max", vmax)
    try:
        fresh = PointMass(**values)  # type: ignore[arg-type]  # the constructor checks every range
    except InvalidInputError as e:
        _reject(f"{name}: {e}")
    if not fresh.a_max * fresh.dt > 0.0:
        _reject(f"{name}: a_max dt underflows")
    return fresh


def _same_robot(a: PointMass, b: PointMass) -> bool:
    if (a.v_max is None) != (b.v_max is None):
        return False
    pairs = [(a.radius, b.radius), (a.a_max, b.a_max), (a.dt, b.dt)]
    if a.v_max is not None:
        pairs.append((a.v_max, b.v_max))  # type: ignore[arg-type]
    return all(x == y for x, y in pairs)      # plain floats (fresh robots); NaN == NaN is False


def _common_fields(cert: object, notion: str) -> tuple[int, str, float, float]:
    """Both certificate formats' substeps, notion (the one asked for), margin (at least the floor) and
    claimed clearance (above the margin), read by exact type."""
    m = _int("substeps", getattr(cert, "substeps"), 1, LIM.MAX_SUBSTEPS)
    cert_notion = _str("notion", getattr(cert, "notion"))
    if not cert_notion == notion:
        _reject(f"the certificate was made under notion {cert_notion!r}; {notion!r} was asked for")
    margin = _num("margin", getattr(cert, "margin"))
    if not margin >= LIM.MIN_MARGIN:
        _reject(f"margin = {margin} is below the checker's floor {LIM.MIN_MARGIN:g} m (the rounding bound of the "
                "valid range, times ten)")
    claim = _num("clearance", getattr(cert, "clearance"), unbounded=True)
    if not claim > margin:
        _reject(f"claimed clearance {claim} is not above the margin {margin}")
    return m, cert_notion, margin, claim


def _world_ok(world: object) -> None:
    """The world is a :class:`WorldModel` of built-in prediction kinds only (exact types): the checker
    reads their raw data and nothing else."""
    if not isinstance(world, WorldModel):
        _reject("world must be a WorldModel")
    for i, o in enumerate(world.obstacles):
        if type(o) not in _BUILTIN:
            _reject(f"world obstacle {i} is a {type(o).__name__}: the independent checker reads only the built-in "
                    "kinds (LinearPrediction, SampledPrediction, PeriodicPrediction, exact types)")


# ---------------------------------------------------------------- the check
def check_certificate(cert: object, world: WorldModel, robot: PointMass | None = None, *, notion: str = "ics",
                      trust_certificate_robot: bool = False) -> "Certificate":
    """Accept ``cert`` - return the certificate as verified: a fresh :class:`safety.Certificate` of
    the plain numbers that were checked, arrays read-only (use it, not the object passed in, which
    may be anything) - or raise :class:`CertificateRejected` with the reason: every
    claim of the :class:`safety.Certificate` re-derived from the robot, state, control and ``world``
    alone by the rules of the module docstring (docs/contract.md §8), with :mod:`proofs.reference`
    and never the fast engine.

    ``robot``: the robot the certificate must be for (its parameters must equal the
    certificate's exactly). Checking needs it: a certificate names its own robot, and a forger
    can name any robot (a 1e-9 m disk is safe almost everywhere). Passing
    ``trust_certificate_robot=True`` instead accepts the certificate's own robot - an explicit
    opt-in for when the robot is known to be right by other means. Neither raises
    :class:`safety.InvalidInputError`.

    ``notion``: what the caller needs proved - ``"ics"`` (clear of every obstacle forever) or
    ``"passive"`` (clear while the robot moves, docs/contract.md §12.2). A certificate made under the
    other notion is rejected.
    """
    if notion not in ("ics", "passive"):
        raise InvalidInputError("notion", notion, "'ics' or 'passive'")
    if robot is None and trust_certificate_robot is not True:
        raise InvalidInputError("robot", None, "the robot the certificate is for (or trust_certificate_robot=True "
                                "to accept the robot the certificate names)")
    from safety.body_certificate import BodyCertificate
    if type(cert) is BodyCertificate:       # a unicycle's or car's (docs/contract.md §13)
        from .body_certificates import check_body_certificate
        return check_body_certificate(cert, world, robot, notion=notion,  # type: ignore[return-value]
                                      trust_certificate_robot=trust_certificate_robot)
    if type(cert) is not Certificate:
        _reject(f"not a Certificate: {type(cert).__name__}")
    assert isinstance(cert, Certificate)
    _world_ok(world)
    rb = _robot("certificate.robot", cert.robot)
    if robot is not None:
        mine = _robot("robot", robot)
        if not _same_robot(rb, mine):
            _reject(f"certificate is for robot {rb}, not {robot}")
    # 1. the fields, strictly
    directions = _int("directions", cert.directions, 1, LIM.MAX_DIRECTIONS)
    swerve_steps = _int("swerve_steps", cert.swerve_steps, 0, LIM.MAX_SWERVE_STEPS)
    m, cert_notion, margin, claim = _common_fields(cert, notion)
    s = _vec("state", cert.state, 4)
    u = _vec("control", cert.control, 2)
    claimed_next = _vec("next_state", cert.next_state, 4)
    wit = _seq("witness", cert.witness, 2)
    j = _int("witness[0]", wit[0], 0, LIM.MAX_DIRECTIONS)
    k = _int("witness[1]", wit[1], 0, LIM.MAX_SWERVE_STEPS)
    digest = _str("world_digest", cert.world_digest)
    N = len(world.obstacles)
    G_max = (LIM.MAX_PERIODS + 2) * m + 1
    times_raw = cert.times
    n_times = len(times_raw) if type(times_raw) in (list, tuple) or (    # type: ignore[arg-type]
        type(times_raw) is np.ndarray and times_raw.ndim == 1) else -1   # type: ignore[union-attr]
    # the work: every sample against every obstacle (positions by bisection), plus each obstacle's
    # knots (samples, vertices) once for its trace
    knots = sum(len(getattr(o, "times", getattr(o, "vertices", ()))) for o in world.obstacles)
    edges = sum(p.vertices.shape[0] for p in world.statics)      # each sample's distance to every edge
    if not (1 <= n_times <= G_max and n_times * (N + edges) + knots <= LIM.MAX_CHECK_WORK):
        _reject(f"the certificate has {n_times} sample times for {N} obstacles ({knots} knots) and {edges} polygon "
                f"edges: at most {G_max} samples and {LIM.MAX_CHECK_WORK} obstacle- and edge-samples and knots "
                "are checked")
    # 8. the world
    if not (digest == world._digest_generic()):   # the definition, from the raw predictions: no engine code
        _reject("world model digest differs: the certificate was made for another world model")
    # 2. parameters and the transition
    if not (abs(s[0]) <= LIM.MAX_COORDINATE and abs(s[1]) <= LIM.MAX_COORDINATE
            and math.hypot(s[2], s[3]) <= LIM.MAX_SPEED):
        _reject(f"state {s} is outside the valid range")
    if not math.hypot(*u) <= rb.a_max * (1 + 1e-9):
        _reject(f"|control| = {math.hypot(*u)} exceeds a_max = {rb.a_max}")
    first = Path(rb, tuple(s))  # type: ignore[arg-type]
    first.push(u[0], u[1])
    if not all(_agrees(c, t) for c, t in zip(claimed_next, first.end)):
        _reject(f"next_state {claimed_next} is not step(state, control) = {list(first.end)}")
    if rb.v_max is not None and not math.hypot(first.end[2], first.end[3]) <= rb.v_max * (1 + 1e-9):
        _reject("the control drives the speed above v_max")
    # 3. the witness, in the valid range (T9) before anything is integrated
    if not (k <= swerve_steps and (k == 0 or j < directions)):
        _reject(f"witness {(j, k)} is not in the maneuver family")
    top = math.hypot(first.end[2], first.end[3]) + k * rb.a_max * rb.dt
    if rb.v_max is None and not top <= LIM.MAX_SPEED:
        _reject(f"witness {(j, k)} swerves up to {top} m/s, above {LIM.MAX_SPEED:g} m/s: outside the valid range")
    if not (top / (rb.a_max * rb.dt) + k + 3 <= LIM.MAX_PERIODS + 2
            and (top / (rb.a_max * rb.dt) + k + 3) * rb.dt <= LIM.MAX_HORIZON + 2 * rb.dt):
        _reject(f"witness {(j, k)} from the next state takes more than {LIM.MAX_PERIODS} periods or "
                f"{LIM.MAX_HORIZON:g} s: outside the valid range")
    fam = BrakingManeuvers(directions, swerve_steps)
    tail, admitted = _maneuver_path(rb, fam, first.end, 0 if k == 0 else j, k)
    if not admitted:
        _reject(f"witness {(j, k)} exceeds v_max: it is not in E(next_state)")
    full = Path(rb, tuple(s))  # type: ignore[arg-type]
    resting = s[2] == 0.0 and s[3] == 0.0 and u[0] == 0.0 and u[1] == 0.0 and not tail.periods
    # a robot at rest that stays at rest forever: no moving period at all, the rest phase starts at 0
    full.periods = [] if resting else first.periods + tail.periods
    full.end = tail.end
    for (_, _, _, _, ux, uy) in full.periods:
        if not math.hypot(ux, uy) <= rb.a_max * (1 + 1e-9):
            _reject("a control of the path exceeds a_max")
    # 4. the grid
    dt = rb.dt
    h = dt / m
    samples = []
    for p, (x, y, vx, vy, ux, uy) in enumerate(full.periods):
        for i in range(m):
            tau = i * h
            samples.append((p * dt + tau, x + vx * tau + 0.5 * ux * tau * tau, y + vy * tau + 0.5 * uy * tau * tau,
                            math.hypot(vx + ux * tau, vy + uy * tau)))
    samples.append((full.t_stop, full.end[0], full.end[1], math.hypot(full.end[2], full.end[3])))
    G = len(samples)
    if not n_times == G:
        _reject(f"sample times are not the grid of control + witness {(j, k)} ({G} samples from 0 to {full.t_stop})")
    times = _vec("times", times_raw, G)
    if not all(_agrees(a, b[0]) for a, b in zip(times, samples)):
        _reject(f"sample times are not the grid of control + witness {(j, k)} ({G} samples from 0 to {full.t_stop})")
    distances = _mat("distances", cert.distances, N, G)
    wob = _mat("obstacle_speed_bounds", cert.obstacle_speed_bounds, N, G - 1)
    rest_claims = _vec("rest_distances", cert.rest_distances, N)
    lr = _vec("robot_speed_bounds", cert.robot_speed_bounds, G - 1)
    rest_point = _vec("rest_point", cert.rest_point, 2)
    wall_claim = _num("wall_clearance", cert.wall_clearance, unbounded=True)
    # 5. Lipschitz constants: never below the recomputed speeds; the larger one is used
    L_robot = []
    for g in range(G - 1):
        true = max(samples[g][3], samples[g + 1][3])
        if not lr[g] >= true - TOL * max(1.0, true):
            _reject(f"robot speed bound {lr[g]} on interval {g} is below the robot's speed there ({true})")
        L_robot.append(max(lr[g], true))
    ex, ey = full.end[0], full.end[1]
    if not (_agrees(rest_point[0], ex) and _agrees(rest_point[1], ey)):
        _reject(f"rest point {rest_point} is not where the witness stops ({ex}, {ey})")
    best = math.inf       # this checker's own clearance bound: the verdict rests on it alone
    out_d: list[list[float]] = []         # the numbers checked, returned in the verified certificate
    out_w: list[list[float]] = []
    out_rest: list[float] = []
    for i, o in enumerate(world.obstacles):
        ob = RawObstacle(o)
        R = rb.radius + ob.radius
        d = [_dist(x, y, *ob.at(t)) for (t, x, y, _) in samples]
        grow = [ob.radius_at(t) - ob.radius for (t, _, _, _) in samples]      # 0 without growth (T10)
        out_d.append(d)
        out_w.append([])
        for g in range(G):
            if not _agrees(distances[i][g], d[g]):
                _reject(f"obstacle {i}: distance at t = {samples[g][0]} claimed {distances[i][g]}, recomputed {d[g]}")
        for g in range(G - 1):
            true_w = ob.w_on(samples[g][0], samples[g + 1][0]) + ob.g    # the clearance's Lipschitz part
            if not wob[i][g] >= true_w - TOL * max(1.0, true_w):
                _reject(f"obstacle {i}: claimed speed bound {wob[i][g]} on interval {g} is below its speed there "
                        f"({true_w})")
            out_w[-1].append(max(wob[i][g], true_w))
            bound = 0.5 * ((d[g] - grow[g]) + (d[g + 1] - grow[g + 1]) - (L_robot[g] + out_w[-1][g]) * h) - R
            if not bound > margin:
                _reject(f"obstacle {i}: Lipschitz bound {bound} on [{samples[g][0]}, {samples[g + 1][0]}] "
                        f"is not above the margin {margin}")
            best = min(best, bound)
        # 6. rest phase
        true = ob.trace_distance(ex, ey, full.t_stop)
        out_rest.append(true)
        if not _agrees(rest_claims[i], true):
            _reject(f"obstacle {i}: rest distance claimed {rest_claims[i]}, exact {true}")
        if notion == "ics":     # the robot rests forever: clear of the largest radius ahead
            R_rest = rb.radius + ob.rest_radius()
            if not true - R_rest > margin:
                _reject(f"obstacle {i}: rest clearance {true - R_rest} is not above the margin {margin}")
            best = min(best, true - R_rest)
    if world.workspace is not None:
        walls = path_clearance(rb, full, WorldModel([], world.workspace), m, rest=False)
        if not _agrees(wall_claim, walls):
            _reject(f"wall clearance claimed {wall_claim}, exact {walls}")
        if not walls > margin:
            _reject(f"wall clearance {walls} is not above the margin {margin}")
        best = min(best, walls)
        wall_claim = walls
    elif not wall_claim == math.inf:
        _reject(f"wall clearance claimed {wall_claim} in a world without walls (inf)")
    # 6b. the static polygons (T15): this checker's own signed distances at every sample
    sd_raw = cert.static_distances
    out_sd: list[float] | None = None
    if world.statics:
        if sd_raw is None:
            _reject("the world holds static polygons but the certificate records no static distances")
        claims_sd = _vec("static_distances", sd_raw, G)
        out_sd = [polygons_signed_distance(world.statics, sx, sy) for (_, sx, sy, _) in samples]
        for g in range(G):
            if not _agrees(claims_sd[g], out_sd[g]):
                _reject(f"static distance at t = {samples[g][0]} claimed {claims_sd[g]}, recomputed {out_sd[g]}")
        r = rb.radius
        for g in range(G - 1):
            bound = 0.5 * (out_sd[g] + out_sd[g + 1] - L_robot[g] * h) - r
            if not bound > margin:
                _reject(f"static polygons: Lipschitz bound {bound} on [{samples[g][0]}, {samples[g + 1][0]}] is not "
                        f"above the margin {margin}")
            best = min(best, bound)
        c_rest = out_sd[-1] - r
        if not c_rest > margin:
            _reject(f"static polygons: the resting clearance {c_rest} is not above the margin {margin}")
        best = min(best, c_rest)
    elif sd_raw is not None:
        _reject("static distances claimed in a world without static polygons")
    if not best > margin:      # also catches a NaN that slipped through anything above
        _reject(f"the recomputed clearance {best} is not above the margin {margin}")
    if not (best >= claim - TOL * max(1.0, abs(best)) if math.isfinite(claim) else best == math.inf):
        _reject(f"claimed clearance {claim} exceeds the recomputed bound {best}")

    def ro(x: object) -> np.ndarray:
        a = np.array(x, dtype=np.float64)
        a.setflags(write=False)
        return a

    return Certificate(robot=rb, directions=directions, swerve_steps=swerve_steps, substeps=m, notion=cert_notion,
                       margin=margin, state=ro(s), control=ro(u), next_state=ro(first.end), witness=(j, k),
                       world_digest=digest, times=ro([t for (t, _, _, _) in samples]), robot_speed_bounds=ro(L_robot),
                       obstacle_speed_bounds=ro(out_w).reshape(N, G - 1), distances=ro(out_d).reshape(N, G),
                       rest_point=ro([ex, ey]), rest_distances=ro(out_rest), wall_clearance=wall_claim,
                       clearance=min(claim, best), static_distances=None if out_sd is None else ro(out_sd))
