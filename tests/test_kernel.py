"""docs/contract.md §6: the Safe Control Kernel theorem and its corollary, as properties over random worlds."""

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st

import safety as S
from proofs import ReferenceChecker
from safety import strategies as sst
from tests.closed_loop import witness_control
from benchmarks.simulate import period_contacts


@settings(max_examples=150)
@given(sst.robots(), sst.worlds(max_speed=8.0), st.data())
def test_kernel_theorem(robot, world, data):
    """s outside ICS_E with witness e => first control u of e is in Kernel(s), the transition is
    collision-free and s' = step(s, u) is outside ICS_E under the shifted (time-consistent) model,
    with the tail of e as witness - each checked by the reference checker."""
    fam = S.BrakingManeuvers(data.draw(st.integers(1, 16)), data.draw(st.integers(0, 8)))
    checker = S.ICSChecker(robot, fam)
    ref = ReferenceChecker(robot, fam)
    s = data.draw(sst.states(robot, world))
    v = checker.check(s, world)
    if v.is_ics:
        return
    u = witness_control(checker, s, v.witness)
    kernel = checker.kernel(s)
    assert np.any(np.all(np.abs(kernel - u) <= 1e-12, axis=1)), "first control of the witness is in Kernel(s)"
    assert ref.transition_clearance(s, u, world) > ref.margin
    assert checker.transition_clearance(s, u, world) > checker.margin
    s1 = robot.step(s, u)
    w1 = world.shifted(robot.dt)
    assert ref.maneuver_clearance(s1, fam.tail(v.witness), w1) > ref.margin, "the tail of e is certified at s'"
    assert not ref.check(s1, w1).is_ics
    assert not checker.check(s1, w1).is_ics


@settings(max_examples=20)
@given(sst.robots(v_max=(2.0, 6.0), allow_no_cap=False),
       sst.worlds(max_obstacles=4, max_speed=6.0, kinds=("linear", "periodic")), st.data())
def test_following_the_kernel_never_collides(robot, world, data):
    """Corollary (motion safety): from a state outside ICS_E, always applying the first control of the
    current witness keeps the robot collision-free, checked on the true (time-consistent) motion."""
    checker = S.ICSChecker(robot)
    s = data.draw(sst.states(robot, world))
    v = checker.check(s, world)
    if v.is_ics:
        return
    for _ in range(60):
        assert not v.is_ics
        u = witness_control(checker, s, v.witness)
        # the true motion over this period, exactly (quadratic robot piece vs piecewise-linear obstacles)
        hits, wall = period_contacts(s, u, robot.dt, robot.radius, world)
        assert not hits.any() and not wall
        s = robot.step(s, u)
        world = world.shifted(robot.dt)
        v = checker.check(s, world, hint=checker.maneuvers.tail(v.witness))


def test_kernel_theorem_from_rest_when_staying_at_rest_is_the_witness():
    """Found by Hypothesis: at rest, the only witness is to stay at rest (a fast obstacle passes
    1.118 m away, R = 1.0625). The witness was certified by the exact rest phase, but the transition
    u = 0 was checked with the Lipschitz bound (L h / 2 = 0.5 m > 0.056 m) and refused. A resting
    robot's transition is now checked exactly on the window, so the theorem holds; certify issues
    an all-at-rest certificate that the independent checker accepts."""
    from proofs import check_certificate
    robot = S.PointMass(0.75, 1.0, 0.25)
    fam = S.BrakingManeuvers(1, 0)
    world = S.WorldModel([S.LinearPrediction((0.0, 2.0), (0.0, 0.0), 1.0),
                          S.LinearPrediction((0.5, 1.0), (4.0, 0.0), 0.3125)])
    s = np.zeros(4)
    for checker in (S.ICSChecker(robot, fam), ReferenceChecker(robot, fam)):
        v = checker.check(s, world)
        assert not v.is_ics and v.witness == (0, 0)
        assert checker.transition_clearance(s, np.zeros(2), world) > checker.margin
    cert = S.certify(S.ICSChecker(robot, fam), s, np.zeros(2), world)
    assert cert.ok and len(cert.times) == 1
    check_certificate(cert, world, robot=robot)


@given(st.lists(st.tuples(st.floats(-6, 6), st.integers(-320, 300)), min_size=6, max_size=6), st.floats(1e-3, 1.0))
def test_the_compiled_rest_snap_screen_decides_as_zoh_step(parts, dt):
    """The compiled dynamics screen the rest rule ``|v'| <= 1e-12 (|v| + |u| dt)`` before calling
    hypot; the decision must be zoh_step's (numpy's hypot) at every magnitude, subnormal to huge."""
    from safety._kernel import snaps
    vx, vy, ux, uy, dx, dy = (m * 10.0 ** e for m, e in parts)
    nvx, nvy = vx + dx, vy + dy            # any v', also one nearly cancelling v
    want = bool(np.hypot(nvx, nvy) <= 1e-12 * (np.hypot(vx, vy) + np.hypot(ux, uy) * dt))
    assert snaps(vx, vy, ux, uy, nvx, nvy, dt) == want


@settings(max_examples=400)
@given(st.floats(-1e4, 1e4), st.floats(-1e4, 1e4), st.floats(0, 2 * np.pi),
       st.one_of(st.integers(1, 1000).map(float), st.floats(1e-9, 1000.0)),
       st.sampled_from([0.0, 1e-15, -1e-15, 1e-9, -1e-9]), st.floats(1e-3, 1e3), st.floats(1e-3, 10.0))
def test_the_closed_form_stop_point_holds_the_iterated_one(px, py, ang, ratio, nudge, a, dt):
    """The compiled check proves a rest failure cheaply from braking's closed form (safety._kernel.
    _stop_ball): the iterated stop point (zoh_step's arithmetic, rest snap included) lies within a tenth
    of STOP_BALL of it, and braking takes at most the periods it bounds - within the limits (at most
    MAX_PERIODS periods and MAX_HORIZON seconds, speeds up to MAX_SPEED), at speeds that are whole
    multiples of ``a dt`` (and an ulp or so off), where the period count is decided by rounding."""
    from safety import limits as LIM
    from safety._kernel import STOP_BALL, _stop_ball, _stop_point
    s = ratio * (1.0 + nudge) * a * dt
    assume(0.0 < s <= LIM.MAX_SPEED and (ratio + 1) * dt <= LIM.MAX_HORIZON)
    vx, vy = s * np.cos(ang), s * np.sin(ang)
    assume(vx != 0.0 or vy != 0.0)
    qx, qy, n = _stop_ball(px, py, vx, vy, a, dt)
    x, y, periods, fine = _stop_point(px, py, vx, vy, 0, 0.0, 0.0, a, dt, 1, 10 ** 9, 0)
    assert fine and periods <= n
    assert np.hypot(x - qx, y - qy) <= STOP_BALL / 10, (x - qx, y - qy)


@settings(max_examples=400)
@given(st.floats(0.0, 3.0), st.floats(0, 2 * np.pi), st.integers(0, 4), st.floats(0.0, 3.0), st.floats(0.0, 6.0),
       st.floats(0, 2 * np.pi), st.floats(0.1, 1.0), st.floats(-8.0, 3.0), st.floats(-0.2, 0.2), st.booleans())
def test_a_rest_probe_proves_only_genuine_rest_failures(speed, ang, k, t0, o_speed, o_ang, o_rad, when, off, latest):
    """safety._kernel._rest_probe (a remembered rest failure, tested at braking's closed-form stop
    point) says "fails" only when the maneuver's iterated stop point really is within the margin of
    the obstacle's trace after the real stop time: one linear obstacle passes the closed-form stop
    point at distance ``r_rest + off`` at a time before, at or after the stop (``when``, in periods
    from the stop), so a probe that used an earlier time or a looser radius would be caught."""
    from safety import _kernel
    robot = S.PointMass(0.3, 2.0, 0.1, None)
    a, dt, m = robot.a_max, robot.dt, 4
    px, py, vx, vy = 10.0, 20.0, speed * np.cos(ang), speed * np.sin(ang)
    if speed > 0:
        qx, qy, n = _kernel._stop_ball(px, py, vx, vy, a, dt)
    else:
        qx, qy, n = px, py, 0
    t_stop = t0 + (k + n) * dt
    tau = max(t_stop + when * dt, 0.0)
    vo = o_speed * np.array([np.cos(o_ang), np.sin(o_ang)])
    r_rest = robot.radius + o_rad
    b_tau = np.array([qx, qy]) + (r_rest + off) * np.array([-np.sin(o_ang), np.cos(o_ang)])
    world = S.WorldModel([S.LinearPrediction(b_tau - vo * tau, vo, o_rad)])
    chk = S.ICSChecker(robot)
    cw = chk._compiled_world(world, k + n + 30)
    Rr, trace = cw[4], cw[-1]
    G = (k + n + 20) * m
    margin = 1e-6
    best_t = (k + n + 1) * dt if latest else -np.inf
    got = _kernel._rest_probe(px, py, vx, vy, k, a, dt, m, G, t0, latest, best_t, Rr, margin, 0, *trace)
    x, y, periods, fine = _kernel._stop_point(px, py, vx, vy, k, 0.0, 0.0, a, dt, m, G, k)
    d = float(world.obstacles[0].trace_distances(np.array([[x, y]]), np.array([t0 + periods * dt]))[0])
    if got:
        assert fine and d - Rr[0] <= margin, (d - Rr[0], x - qx, y - qy)
        assert not latest or periods * dt <= best_t
    elif d - Rr[0] <= -0.01 and tau >= t0 + (k + n + 1) * dt and not latest:
        raise AssertionError("a clear rest failure on the trace after the stop was not proved")


@settings(max_examples=200)
@given(sst.robots(), sst.worlds(max_speed=8.0), st.data())
def test_certify_accepts_the_witness_first_control(robot, world, data):
    """The first control of a state's witness is admissible (T6), so certify must issue a certificate
    for it without any hint - and the independent checker must accept it. Found by a newcomer:
    certificates carried only global obstacle speed bounds while the next-state check bounds speeds
    from dt on, so about 1 state in 100 was refused ("transition_collides")."""
    from proofs import check_certificate
    checker = S.ICSChecker(robot)
    s = data.draw(sst.states(robot, world))
    v = checker.check(s, world)
    if v.is_ics:
        return
    u = witness_control(checker, s, v.witness)
    cert = S.certify(checker, s, u, world)
    assert cert.ok, (cert.reason, cert.message)
    check_certificate(cert, world, robot)


def _boundary_states(robot, world, base, direction, n=40):
    """States ``base + x direction`` bisected to the ICS_E boundary (x in [0, 1], base safe, base +
    direction in ICS_E): the last safe and the first ICS_E point, ~1e-16 apart."""
    checker = S.ICSChecker(robot)
    lo, hi = 0.0, 1.0
    for _ in range(n):
        mid = 0.5 * (lo + hi)
        if checker.check(base + mid * direction, world).is_ics:
            hi = mid
        else:
            lo = mid
    return base + lo * direction


#: A bound on how much re-basing the predictions (``world.shifted(dt)``) can lower a clearance bound
#: through rounding, anywhere in the valid range (``safety.limits``: < 1e-7 m); T6 (re-based form).
REBASE_ROUNDING = 1e-7


@settings(max_examples=80)
@given(sst.robots(v_max=(3.0, 8.0), allow_no_cap=False), sst.worlds(max_speed=6.0), st.data())
def test_kernel_theorem_at_bisected_boundary_states(robot, world, data):
    """T6 at states within ~1e-16 m of the margin (a newcomer found the re-based form failing there):
    - exact form: at the last safe state, the witness's first control is admissible with the next
      state checked at model time dt (``at_period=1``, the form ICS-AVOID and the filter use);
    - re-based form: with ``world.shifted(dt)`` the next state is outside ICS_E whenever the witness
      clears the margin by more than the re-basing rounding (at the boundary itself it may not: the
      checker is then conservative, never optimistic)."""
    checker = S.ICSChecker(robot)
    drawn = data.draw(sst.states(robot, world))
    base = np.array([drawn[0], drawn[1], 0.0, 0.0])      # at rest, then faster along one heading
    if checker.check(base, world).is_ics:
        return
    ang = data.draw(st.floats(0.0, 2 * np.pi))
    direction = np.array([0.0, 0.0, np.cos(ang), np.sin(ang)]) * robot.v_max   # T6 needs |v| <= v_max
    if not checker.check(base + direction, world).is_ics:
        return
    s = _boundary_states(robot, world, base, direction)
    v = checker.check(s, world)
    assert not v.is_ics
    u = witness_control(checker, s, v.witness)
    got = checker.first_admissible(s, u[None, :], world)
    assert got is not None and got[0] == 0, "the witness's first control is admissible (exact form of T6)"
    s1 = robot.step(s, u)
    assert not checker.check(s1, world, at_period=1).is_ics
    if v.clearance > checker.margin + REBASE_ROUNDING:
        assert not checker.check(s1, world.shifted(robot.dt)).is_ics


@settings(max_examples=200)
@given(sst.robots(), st.data())
def test_the_kernel_is_its_definition_row_by_row(robot, data):
    """Kernel(s): the brake control, then u_j for each direction whose one-period swerve keeps
    |v| <= v_max (speed_ok), in direction order - the vectorised construction equals that loop bit
    for bit."""
    fam = S.BrakingManeuvers(data.draw(st.integers(1, 24)), data.draw(st.integers(0, 4)))
    s = np.asarray(data.draw(sst.states(robot, S.WorldModel([]))), float)
    want = [fam.brake_control(robot, s[2:])]
    if fam.swerve_steps >= 1:
        for j in range(fam.directions):
            u = fam.swerve_control(robot, j)
            if robot.speed_ok(float(np.hypot(*(s[2:] + u * robot.dt)))):
                want.append(u)
    got = fam.kernel(robot, s)
    assert got.shape == (len(want), 2) and np.array_equal(got, np.array(want))


@settings(max_examples=200)
@given(sst.robots(), st.floats(0.0, 1.0), st.floats(0, 2 * np.pi), st.integers(1, 8), st.data())
def test_every_maneuver_stays_in_the_reach_disk(robot, frac, ang, m, data):
    """The lemma behind the shared refutation (safety._kernel._covered, T8): at every time ``t`` -
    each substep of every period, and at rest after the stop - every maneuver of E(s) lies within
    ``a_max t^2 / 2`` of ``p + v t``; and no maneuver is at rest before ``|v| / a_max``. A disk a
    little smaller (a swerve at ``a_max`` reaches its edge in the first period) or an earlier stop
    fails this test."""
    vmax = robot.v_max if robot.v_max is not None else 8.0
    s = np.array([3.0, -2.0, frac * vmax * np.cos(ang), frac * vmax * np.sin(ang)])
    plan = S.BrakingManeuvers().plan(robot, s)
    a, dt = robot.a_max, robot.dt
    tau = np.arange(m + 1) * dt / m
    P = plan.controls.shape[0]
    speed0 = float(np.hypot(s[2], s[3]))
    for i in range(plan.ids.shape[0]):
        n = int(plan.n_periods[i])
        for p in range(P + 3):                     # three periods at rest past the longest maneuver
            t = p * dt + tau
            if p < n:
                st0, u = plan.starts[p, i], plan.controls[p, i]
                pos = st0[None, :2] + st0[None, 2:] * tau[:, None] + 0.5 * u[None, :] * (tau ** 2)[:, None]
            else:
                pos = np.broadcast_to(plan.stops[i], (m + 1, 2))
            line = s[None, :2] + s[None, 2:] * t[:, None]
            gap = np.hypot(*(pos - line).T)
            assert np.all(gap <= 0.5 * a * t * t * (1 + 1e-9) + 1e-9), (i, p, float(np.max(gap - 0.5 * a * t * t)))
        assert n * dt >= speed0 / a * (1 - 1e-9)      # at rest no sooner than |v| / a_max


@settings(max_examples=120)
@given(sst.robots(), st.sampled_from(["ics", "passive"]), st.floats(0.05, 3.0), st.floats(0, 2 * np.pi),
       st.floats(0.0, 1.0), st.floats(0, 2 * np.pi), st.floats(0.0, 4.0), st.floats(0, 2 * np.pi),
       st.floats(0.3, 2.0), st.floats(-0.5, 0.05), st.floats(0.0, 0.8), st.booleans(), st.integers(0, 1),
       st.sampled_from(["none", "linear", "sampled", "periodic"]))
def test_the_shared_refutation_refutes_only_what_every_maneuver_fails(robot, notion, t_star, ang, frac, o_ang,
                                                                      o_speed, side, o_rad, off, growth, early,
                                                                      at, extra):
    """safety._kernel._covered (T8) says "every maneuver fails" only for a state in ICS_E: one
    obstacle passes ``p + v t*`` at time ``t*`` so that the reach disk ``a t*^2 / 2`` is inside its
    disk (less the margin) give or take ``off`` metres; whenever the test fires, the vectorised
    engine (no shortcut, an independent code path) refutes every maneuver of the family one by one,
    and the compiled check's verdict is the same - from model time 0 or one period later (grid
    column ``m``), beside a second obstacle of another kind. With ``early`` the passive notion's limit
    is probed: ``t*`` beyond the earliest stop, where a resting robot may be hit without fault. The
    latest-failure rule (the schemes' fallback) must not take the shortcut: its latest first-failure
    time over E(s) is the vectorised engine's."""
    from safety import _kernel
    a, dt = robot.a_max, robot.dt
    vmax = robot.v_max if robot.v_max is not None else 8.0
    v = frac * vmax * np.array([np.cos(ang), np.sin(ang)])
    p = np.array([0.0, 0.0])
    if early and frac > 0:
        t_star = float(np.hypot(*v)) / a * (1.0 + t_star / 3.0)
    g = 0.0 if notion == "ics" else growth
    margin = S.DEFAULT_MARGIN
    t0 = at * dt                                   # the state's model time
    reach_r = 0.5 * a * t_star ** 2
    need = robot.radius + o_rad + g * (t0 + t_star) + margin - reach_r   # |c - b| at which the disk just fits
    assume(need > 0.0)
    c = p + v * t_star
    b_star = c + (need - off) * np.array([np.cos(side), np.sin(side)]) if need - off > 0 else c
    vo = o_speed * np.array([np.cos(o_ang), np.sin(o_ang)])
    b0 = b_star - vo * (t0 + t_star)              # b(model time 0)
    assume(np.hypot(*(b0 + vo * t0 - p)) > robot.radius + o_rad + g * t0 + 1e-3)   # not touching at the start
    cap = None if g == 0.0 else o_rad + 5.0
    obstacles = [S.LinearPrediction(b0, vo, o_rad, growth=g, max_radius=cap)]
    far = np.array([25.0 * np.cos(side + 2.0), 25.0 * np.sin(side + 2.0)])
    if extra == "linear":
        obstacles.append(S.LinearPrediction(far, -0.05 * far, 0.5))
    elif extra == "sampled":
        obstacles.append(S.SampledPrediction([0.0, 1.0, 2.0], np.array([far, 0.9 * far, 0.8 * far]), 0.5))
    elif extra == "periodic":
        obstacles.append(S.PeriodicPrediction(np.array([far, far + [3.0, 0.0], far + [0.0, 3.0]]), speed=1.0, radius=0.5))
    world = S.WorldModel(obstacles)
    chk = S.ICSChecker(robot, notion=notion)
    s = np.array([*p, *v])
    periods = chk._periods(float(np.hypot(*v)))
    m = chk.substeps
    cw = chk._compiled_world(world, periods + at + 2, at)
    B, w, R, rho, Rr = cw[:5]
    G = periods * m + 1
    N = len(obstacles)
    fired = _kernel._covered(s[0], s[1], s[2], s[3], a, dt / m, at * m, G, B, R, rho, Rr, margin, np.arange(N), N)
    if not fired:
        return
    vec = S.ICSChecker(robot, notion=notion, compiled=False)
    shifted = world.shifted(t0) if at else world
    for mv in chk.maneuvers.maneuvers:
        assert vec.maneuver_clearance(s, tuple(mv), shifted) <= margin, mv
    assert vec.check(s, world, at_period=at).is_ics and chk.check(s, world, at_period=at).is_ics
    if at == 0:
        plan = chk.maneuvers.plan(robot, s)
        late = vec.failure_times(plan, world)[plan.admitted].max()
        assert chk._check_compiled(s, world, None, latest=True) == pytest.approx(late, abs=1e-9)


def test_the_shared_refutation_fires_on_a_head_on_obstacle():
    """A deterministic case the refutation must take (so the property above cannot pass by never
    firing): a robot at 2 m/s (a_max 2) meets a 1 m disk closing at 2 m/s from 2 m ahead;
    the check is ICS_E by either engine; with the obstacle 6 m away (nearest approach of the disk
    around p + v t: 2 m at t = 2 s) the test does not fire."""
    from safety import _kernel
    robot = S.PointMass(0.3, 2.0, 0.1, 3.0)
    chk, vec = S.ICSChecker(robot), S.ICSChecker(robot, compiled=False)
    s = np.array([0.0, 0.0, 2.0, 0.0])
    for x0, expect in ((2.0, True), (6.0, False)):
        world = S.WorldModel([S.LinearPrediction([x0, 0.0], [-2.0, 0.0], 1.0)])
        B, w, R, rho, Rr = chk._compiled_world(world, 30)[:5]
        got = _kernel._covered(0.0, 0.0, 2.0, 0.0, 2.0, 0.1 / chk.substeps, 0, 20 * chk.substeps + 1, B, R, rho, Rr,
                               chk.margin, np.arange(1), 1)
        assert got == expect
        if expect:
            assert chk.check(s, world).is_ics and vec.check(s, world).is_ics
