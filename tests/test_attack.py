"""Reproducers of a security review of ``proofs.check_certificate`` / ``Certificate.from_json``
(an independent attacker with its own exact simulator): each asserts the behaviour the contract
promises (docs/contract.md §8, proofs/THEOREMS.md T7/T9, docs/choices.md "Certificates and their
checker") and failed on the code before the fixes (F1 a forgery from plain JSON beyond the valid
range; F2 robot fields read one way and used another; F3 exceptions other than the library's;
F4 claims that are not what was checked; F5 work beyond the bound).
"""

import dataclasses
import json
import math
import time
from decimal import Decimal as D, localcontext

import numpy as np
import pytest

import safety as S
from proofs import CertificateRejected, check_certificate
from proofs.reference import Path, RawObstacle, _dist, _maneuver_path, path_clearance
from safety.maneuvers import BrakingManeuvers

OK_ERRORS = (CertificateRejected, S.InvalidInputError)


def _claims(robot, state, control, witness, world, *, m, directions, swerve, notion="ics", clearance=None):
    """A certificate whose every number is exactly what the checker recomputes (an honest report of
    the checker's own arithmetic), for any robot object."""
    s, u = tuple(map(float, state)), tuple(map(float, control))
    first = Path(robot, s)
    first.push(*u)
    j, k = witness
    tail, _ = _maneuver_path(robot, BrakingManeuvers(directions, swerve), first.end, 0 if k == 0 else j, k)
    resting = s[2] == 0.0 and s[3] == 0.0 and u == (0.0, 0.0) and not tail.periods
    periods = [] if resting else first.periods + tail.periods
    dt = float(robot.dt)
    h = dt / m
    smp = [(p * dt + i * h, x + vx * i * h + 0.5 * ux * (i * h) ** 2, y + vy * i * h + 0.5 * uy * (i * h) ** 2,
            math.hypot(vx + ux * i * h, vy + uy * i * h))
           for p, (x, y, vx, vy, ux, uy) in enumerate(periods) for i in range(m)]
    smp.append((len(periods) * dt, tail.end[0], tail.end[1], 0.0))
    G, N = len(smp), len(world.obstacles)
    lr = np.array([max(smp[g][3], smp[g + 1][3]) for g in range(G - 1)])
    dist, wob, rest = np.zeros((N, G)), np.zeros((N, G - 1)), np.zeros(N)
    for i, o in enumerate(world.obstacles):
        ob = RawObstacle(o)
        dist[i] = [_dist(x, y, *ob.at(t)) for t, x, y, _ in smp]
        wob[i] = [ob.w_on(smp[g][0], smp[g + 1][0]) + ob.g for g in range(G - 1)]
        rest[i] = ob.trace_distance(tail.end[0], tail.end[1], len(periods) * dt)
    walls = math.inf
    if world.workspace is not None:
        full = Path(robot, s)
        full.periods, full.end = periods, tail.end
        walls = path_clearance(robot, full, S.WorldModel([], world.workspace), m, rest=False)
    return S.Certificate(robot=robot, directions=directions, swerve_steps=swerve, substeps=m, notion=notion,
                         margin=1e-6, state=np.array(s), control=np.array(u), next_state=np.array(first.end),
                         witness=(j, k), world_digest=world.digest(), times=np.array([a[0] for a in smp]),
                         robot_speed_bounds=lr, obstacle_speed_bounds=wob, distances=dist,
                         rest_point=np.array(tail.end[:2]), rest_distances=rest, wall_clearance=walls,
                         clearance=1e-5 if clearance is None else clearance), tail


def _exact_rest_point(a_max, dt, state, control, swerve_u, k):
    """The rest point of 'control, then k swerves, then the brake' integrated exactly (60 digits):
    p' = p + v dt + u dt^2/2, v' = v + u dt; brake -min(a, |v|/dt) v/|v| until rest."""
    with localcontext() as ctx:
        ctx.prec = 60
        a, h = D(a_max), D(dt)
        x, y, vx, vy = map(D, state)
        ctrl = [tuple(map(D, control))] + [tuple(map(D, swerve_u))] * k
        n = 0
        while True:
            if ctrl:
                ux, uy = ctrl.pop(0)
            else:
                sp = (vx * vx + vy * vy).sqrt()
                if sp == 0:
                    break
                c = min(a, sp / h)
                ux, uy = -c * vx / sp, -c * vy / sp
            x, y = x + vx * h + ux * h * h / 2, y + vy * h + uy * h * h / 2
            vx, vy = vx + ux * h, vy + uy * h
            n += 1
            if not ctrl and (vx * vx + vy * vy).sqrt() <= D("1e-40"):
                vx = vy = D(0)
        return x, y, n


def _exact_ray_distance(px, py, p0, v, t0):
    with localcontext() as ctx:
        ctx.prec = 60
        ax, ay = D(p0[0]) + D(v[0]) * D(t0), D(p0[1]) + D(v[1]) * D(t0)
        vx, vy = D(v[0]), D(v[1])
        qx, qy = px - ax, py - ay
        s = max(D(0), (qx * vx + qy * vy) / (vx * vx + vy * vy))
        dx, dy = qx - s * vx, qy - s * vy
        return (dx * dx + dy * dy).sqrt()


# ------------------------------------------------------------------ F1: a JSON-clean forgery
def test_F1_uncapped_high_speed_witness_beyond_the_valid_range_is_accepted_but_collides():
    """v_max=None, a_max*dt = 1e4 m/s: the witness swerves to ~1e6 m/s (the engine refuses any swerve
    above MAX_SPEED = 100 m/s and any maneuver longer than MAX_HORIZON = 1e3 s; the checker checks
    neither), rests ~1e9 m away, where float64 rounding of the path (~6e-6 m) exceeds the margin."""
    a, dt, K, j, k = 1000.0, 9.99, 1024, 417, 100
    rb = S.PointMass(1.0, a, dt, None)
    s = (4023.0072974574377, -7053.313620638588, -69.29623891246725, -57.42379900818255)
    u = (-410.85336410611944, -910.6044768189339)
    obstacle = S.LinearPrediction([-9000.0, 9000.0], [-84.30360608877066, 53.785704424404166], 1.0)
    world = S.WorldModel([obstacle])
    cert, tail = _claims(rb, s, u, (j, k), world, m=8, directions=K, swerve=100, clearance=2e-6)
    cert = S.Certificate.from_json(cert.to_json())          # a plain, strictly parsed record
    th = 2 * math.pi * j / K
    ex, ey, n = _exact_rest_point(a, dt, s, u, (a * math.cos(th), a * math.sin(th)), k)
    true_rest_clearance = float(_exact_ray_distance(ex, ey, obstacle.position0, obstacle.velocity, n * dt)) - 2.0
    assert n == len(cert.times) // 8                          # same number of periods as the checker's path
    assert true_rest_clearance < 0                            # the true path's disks overlap (~ -2.9e-6 m)
    with pytest.raises(CertificateRejected):
        check_certificate(cert, world, rb)


# ------------------------------------------------------------------ F2: robot fields used raw
class _Liar(float):
    """float() says one thing, arithmetic uses the stored double."""

    def __new__(cls, real, shown):
        o = float.__new__(cls, real)
        o.shown = shown
        return o

    def __float__(self):
        return self.shown


def test_F2a_float_subclass_robot_radius_passes_the_same_robot_test_but_shrinks_the_disk():
    rb = S.PointMass(0.5, 3.0, 0.1, 5.0)
    world = S.WorldModel([S.LinearPrediction([0.8, 0.0], [0.0, 0.0], 0.5)])   # overlaps a resting robot by 0.2 m
    fake = S.PointMass(0.5, 3.0, 0.1, 5.0)
    object.__setattr__(fake, "radius", _Liar(1e-3, 0.5))
    cert, _ = _claims(fake, (0, 0, 0, 0), (0, 0), (0, 0), world, m=4, directions=16, swerve=10, clearance=0.29)
    with pytest.raises(CertificateRejected):
        check_certificate(cert, world, rb)


def test_F2b_numpy_float32_robot_radius_rounds_the_sum_of_radii_down():
    rb = S.PointMass(512.0, 3.0, 0.1, None)
    ulp_o = 2.0 ** -14
    q = 1000.0 - 3 * ulp_o
    r_o = q + 0.49 * ulp_o                      # float32(512 + r_o) = 1511.99976 < 512 + r_o = 1511.99985
    d = 512.0 + r_o - 0.1 * 2.0 ** -13          # centre distance below r_A + r_o: the disks overlap
    world = S.WorldModel([S.LinearPrediction([d, 0.0], [0.0, 0.0], r_o)])
    assert d - (512.0 + r_o) < 0
    fake = S.PointMass(512.0, 3.0, 0.1, None)
    object.__setattr__(fake, "radius", np.float32(512.0))
    cert, _ = _claims(fake, (0, 0, 0, 0), (0, 0), (0, 0), world, m=4, directions=16, swerve=10, clearance=1e-4)
    with pytest.raises(CertificateRejected):
        check_certificate(cert, world, rb)


# ------------------------------------------------------------------ F3: crashes
def test_F3a_from_json_deeply_nested_robot_field_raises_recursion_error():
    rb = S.PointMass(0.5, 3.0, 0.1, 5.0)
    w = S.WorldModel([S.LinearPrediction([8, 0], [0, 0], 1.0)])
    d = S.certify(S.ICSChecker(rb), (0, 0, 1, 0), (0, 0), w).to_dict()
    d["robot"]["radius"] = "@@"
    template = json.dumps(d)
    for depth in range(50, 1000, 1):
        text = template.replace('"@@"', "[" * depth + "]" * depth)
        try:
            S.Certificate.from_json(text)
        except S.InvalidInputError:
            continue          # only InvalidInputError is allowed (docs/choices.md "Fail closed")


def test_F3b_subnormal_a_max_divides_by_zero():
    with pytest.raises(S.InvalidInputError, match="robot.a_max"):   # now refused up front (a_max >= 1e-3)
        S.PointMass(0.5, 5e-324, 0.5, None)
    rb = S.PointMass(0.5, 1.0, 0.5, None)
    object.__setattr__(rb, "a_max", 5e-324)                         # forced past the constructor
    w = S.WorldModel([S.LinearPrediction([8, 0], [0, 0], 1.0)])
    cert = S.Certificate(robot=rb, directions=1, swerve_steps=0, substeps=1, notion="ics", margin=1e-6,
                         state=np.zeros(4), control=np.zeros(2), next_state=np.zeros(4), witness=(0, 0),
                         world_digest=w.digest(), times=np.zeros(1), robot_speed_bounds=np.zeros(0),
                         obstacle_speed_bounds=np.zeros((1, 0)), distances=np.array([[8.0]]),
                         rest_point=np.zeros(2), rest_distances=np.array([8.0]), wall_clearance=math.inf,
                         clearance=6.0)
    try:
        check_certificate(cert, w, rb)                              # the forced object: rejected
        raise AssertionError("accepted a robot whose a_max dt underflows")
    except OK_ERRORS:
        pass
    with pytest.raises(S.InvalidInputError):                        # and as JSON: refused on reading
        S.Certificate.from_json(cert.to_json())


def _honest():
    rb = S.PointMass(0.5, 3.0, 0.1, 5.0)
    w = S.WorldModel([S.LinearPrediction([8, 0], [0, 0], 1.0)], S.Workspace(-20, -20, 20, 20))
    return rb, w, S.certify(S.ICSChecker(rb), (0, 0, 1, 0), (0, 0), w)


class _Lying(list):
    def __len__(self):
        return self.n


class _BadFloat(float):
    def __float__(self):
        raise ZeroDivisionError("boom")


class _BadStr(str):
    __hash__ = str.__hash__

    def __eq__(self, other):
        raise KeyError("boom")


class _HugeLen(list):
    def __len__(self):
        return 2 ** 70


class _BadInt(int):
    def __int__(self):
        raise RuntimeError("boom")


def _lying(values, n):
    x = _Lying(values)
    x.n = n
    return x


@pytest.mark.parametrize("case", ["distances", "robot_speed_bounds", "rest_distances", "witness", "margin",
                                  "notion", "digest", "robot.dt", "times_len", "substeps"])
def test_F3c_python_objects_make_the_checker_raise_something_else(case):
    rb, w, c = _honest()
    G = len(c.times)
    if case == "distances":
        kw = dict(distances=[_lying(c.distances[0][:3].tolist(), G)])
    elif case == "robot_speed_bounds":
        kw = dict(robot_speed_bounds=_lying(c.robot_speed_bounds[:2].tolist(), G - 1))
    elif case == "rest_distances":
        kw = dict(rest_distances=_lying([], 1))
    elif case == "witness":
        kw = dict(witness=_lying([0], 2))
    elif case == "margin":
        kw = dict(margin=_BadFloat(1e-6))
    elif case == "notion":
        kw = dict(notion=_BadStr("ics"))
    elif case == "digest":
        kw = dict(world_digest=_BadStr(c.world_digest))
    elif case == "robot.dt":
        fake = S.PointMass(0.5, 3.0, 0.1, 5.0)
        object.__setattr__(fake, "dt", _BadFloat(0.1))
        kw = dict(robot=fake)
    elif case == "times_len":
        kw = dict(times=_HugeLen([]))
    else:
        kw = dict(substeps=_BadInt(4))
    try:
        check_certificate(dataclasses.replace(c, **kw), w, rb)
    except OK_ERRORS:
        pass


def test_F3d_a_field_is_read_past_its_declared_length():
    rb, w, c = _honest()

    class Endless(list):
        def __len__(self):
            return 4

        def __iter__(self):
            for i in range(10 ** 6):
                yield 0.0
            raise AssertionError("the checker read 10^6 items of a 4-item field (unbounded: memory exhaustion)")

    try:
        check_certificate(dataclasses.replace(c, state=Endless()), w, rb)
    except OK_ERRORS:
        pass


# ------------------------------------------------------------------ F4: accepted with wrong claims
def test_F4a_a_digest_that_says_equal_binds_any_world():
    rb, w, c = _honest()

    class AnyDigest(str):
        __hash__ = str.__hash__

        def __eq__(self, other):
            return True

    with pytest.raises(CertificateRejected):
        check_certificate(dataclasses.replace(c, world_digest=AnyDigest("0" * 64)), w, rb)


def test_F4b_times_that_are_not_the_grid_are_accepted():
    rb, w, c = _honest()
    cert = dataclasses.replace(c, times=_lying(c.times[:5].tolist(), len(c.times)))
    with pytest.raises(CertificateRejected):
        check_certificate(cert, w, rb)


def test_F4c_the_checked_object_can_answer_differently_afterwards():
    rb, w, c = _honest()

    class Flip(list):
        seen = 0

        def __iter__(self):
            Flip.seen += 1
            return iter([0.0, 0.0] if Flip.seen == 1 else [3.0, 0.0])

    cert = dataclasses.replace(c, control=Flip([0.0, 0.0]))
    try:
        check_certificate(cert, w, rb)
    except OK_ERRORS:
        return
    assert list(cert.control) == [0.0, 0.0], "accepted, but the consumer now reads another control"


# ------------------------------------------------------------------ F5: work budget
def test_F5_sampled_predictions_make_each_obstacle_sample_cost_O_samples():
    """MAX_CHECK_WORK assumes ~1 s per 1e6 obstacle-samples; with a valid 10,000-sample prediction one
    obstacle x 16k samples (1.6e4 obstacle-samples) takes ~10 s, i.e. 62 obstacles x 64k samples
    (within MAX_CHECK_WORK) take ~40 min."""
    ts = np.linspace(0, 1000, 10_000)
    obs = S.SampledPrediction(ts, np.stack([5000 + 10 * np.cos(ts / 50), 5000 + 10 * np.sin(ts / 50)], 1), 0.5)
    world = S.WorldModel([obs])
    rb = S.PointMass(0.5, 0.1, 1.0, None)
    s, u, m = (0.0, 0.0, 99.8, 0.0), (-0.1, 0.0), 16
    first = Path(rb, s)
    first.push(*u)
    tail, _ = _maneuver_path(rb, BrakingManeuvers(1, 0), first.end, 0, 0)
    per = first.periods + tail.periods
    h = rb.dt / m
    smp = [(p * rb.dt + i * h, x + vx * i * h + 0.5 * ux * (i * h) ** 2, y, math.hypot(vx + ux * i * h, vy))
           for p, (x, y, vx, vy, ux, uy) in enumerate(per) for i in range(m)]
    smp.append((len(per) * rb.dt, tail.end[0], tail.end[1], 0.0))
    T = np.array([a[0] for a in smp])
    X = np.array([a[1] for a in smp])
    Y = np.array([a[2] for a in smp])
    sp = np.array([a[3] for a in smp])
    B = world.centres(T)[0]
    cert = S.Certificate(robot=rb, directions=1, swerve_steps=0, substeps=m, notion="ics", margin=1e-6,
                         state=np.array(s), control=np.array(u), next_state=np.array(first.end), witness=(0, 0),
                         world_digest=world.digest(), times=T, robot_speed_bounds=np.maximum(sp[:-1], sp[1:]),
                         obstacle_speed_bounds=np.full((1, len(T) - 1), obs.speed_bound),
                         distances=np.hypot(X - B[:, 0], Y - B[:, 1])[None],
                         rest_point=np.array(tail.end[:2]),
                         rest_distances=obs.trace_distances(np.array([tail.end[:2]]), np.array([T[-1]])),
                         wall_clearance=math.inf, clearance=1e-3)
    t0 = time.perf_counter()
    try:
        check_certificate(cert, world, rb)
    except OK_ERRORS:
        pass                              # a rejection is closed too; it must be as fast
    elapsed = time.perf_counter() - t0
    budget = 2.0 * len(T) / 1e6 + 0.5      # the documented ~1 s per 1e6 obstacle-samples, doubled, + slack
    assert elapsed < budget, f"{len(T)} obstacle-samples took {elapsed:.1f} s (budget {budget:.2f} s)"
