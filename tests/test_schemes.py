"""docs/contract.md §7: the three schemes, fairly compared; ICS-AVOID complete and motion-safe."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import safety as S
import schemes
from proofs import ReferenceChecker
from safety import strategies as sst
from tests.closed_loop import run

ROBOT = S.PointMass(0.5, 3.0, 0.1, 5.0)


# ------------------------------------------------------------------ ICS-AVOID completeness (docs/contract.md §6, §7)
@settings(max_examples=120)
@given(sst.robots(v_max=(1.0, 6.0), allow_no_cap=False), st.data())
def test_ics_avoid_finds_an_admissible_control_from_every_non_ics_state(robot, data):
    """Whenever s is outside ICS_E, decide() is admissible, its transition is collision-free and the
    next state is outside ICS_E - each re-checked by the reference checker."""
    world = data.draw(sst.worlds(max_obstacles=5, max_speed=robot.v_max))
    scheme = schemes.ICSAvoid(robot, S.BrakingManeuvers(data.draw(st.integers(4, 16)), data.draw(st.integers(1, 8))))
    s = data.draw(sst.states(robot, world))
    goal = np.array(data.draw(st.tuples(st.floats(0, 20), st.floats(0, 20))))
    if scheme.checker.check(s, world).is_ics:
        return
    d = scheme.decide(s, goal, world)
    assert d.admissible
    assert np.hypot(*d.control) <= robot.a_max * (1 + 1e-9)
    ref = ReferenceChecker(robot, scheme.checker.maneuvers)
    assert ref.transition_clearance(s, d.control, world) > ref.margin
    s1 = robot.step(s, d.control)
    assert robot.speed_ok(float(np.hypot(*s1[2:])))
    w1 = world.shifted(robot.dt)
    assert not ref.check(s1, w1).is_ics
    assert ref.maneuver_clearance(s1, d.witness, w1) > ref.margin


# ------------------------------------------------------------------ compiled scans = their vectorised definitions
@settings(max_examples=150)
@given(sst.robots(v_max=(1.0, 6.0), allow_no_cap=False), st.data())
def test_compiled_scans_decide_as_the_vectorised_schemes(robot, data):
    """Each scheme's compiled scan (first admissible candidate, early exits, broad phase) takes the
    decision of its plain vectorised code, on random worlds and states."""
    world = data.draw(sst.worlds(max_obstacles=5, max_speed=robot.v_max))
    s = data.draw(sst.states(robot, world))
    goal = np.array(data.draw(st.tuples(st.floats(0, 20), st.floats(0, 20))))
    fam = S.BrakingManeuvers(data.draw(st.integers(4, 16)), data.draw(st.integers(1, 6)))
    t_h = data.draw(st.floats(0.3, 4.0))
    for make in (lambda c: schemes.TVDW(robot, compiled=c), lambda c: schemes.NLVO(robot, t_h, compiled=c),
                 lambda c: schemes.ICSAvoid(robot, fam, compiled=c)):
        fast, plain = make(True).decide(s, goal, world), make(False).decide(s, goal, world)
        assert fast.admissible == plain.admissible
        assert np.array_equal(fast.control, plain.control), (fast, plain)
        if fast.admissible:
            assert fast.clearance > 1e-6 and plain.clearance > 1e-6


# ------------------------------------------------------------------ motion safety in closed loop (corollary)
def _random_world(rng, n, size, kinds=("linear", "periodic")):
    obs = []
    for _ in range(n):
        p = rng.uniform(0, size, 2)
        if rng.choice(kinds) == "linear":
            obs.append(S.LinearPrediction(p, rng.uniform(-6, 6, 2), rng.uniform(0.5, 1.5)))
        else:
            obs.append(S.PeriodicPrediction(rng.uniform(1.5, size - 1.5, (6, 2)), rng.uniform(1, 8),
                                            rng.uniform(0.5, 1.5), rng.uniform(0, 100)))
    return S.WorldModel(obs, S.Workspace(0, 0, size, size))


def test_ics_avoid_never_collides_with_a_time_consistent_model():
    """24 random closed worlds (linear and periodic obstacles, walls), 1000 steps each: 24,000 steps
    with zero collisions counted in continuous time, from starts outside ICS_E."""
    rng = np.random.default_rng(7)
    steps = 0
    for trial in range(24):
        world = _random_world(rng, 6, 40.0)
        scheme = schemes.ICSAvoid(ROBOT)
        while True:
            start = np.array([*rng.uniform(2, 38, 2), 0.0, 0.0])
            if not scheme.checker.check(start, world).is_ics:
                break
        goals = rng.uniform(5, 35, (2, 2))
        out = run(scheme, world, start, goals[0], 500)
        out2 = run(scheme, world.shifted(50.0), out["final"], goals[1], 500)
        assert out["collisions"] == 0 and out2["collisions"] == 0, (trial, out, out2)
        assert out["no_admissible"] == 0 and out2["no_admissible"] == 0, (trial, out, out2)
        steps += 1000
    assert steps == 24000


# ------------------------------------------------------------------ the comparison means something
HEAD_ON = S.WorldModel([S.LinearPrediction([60.0, 0.0], [-10.0, 0.0], 1.0)])
CORRIDOR = S.WorldModel([S.LinearPrediction([80.0, 0.0], [-8.0, 0.0], 1.0)], S.Workspace(-5.0, -3.0, 100.0, 3.0))


@pytest.mark.parametrize("world,goal,steps", [(HEAD_ON, (60.0, 0.0), 120), (CORRIDOR, (90.0, 0.0), 150)],
                         ids=["head-on", "corridor"])
def test_tvdw_and_nlvo_collide_where_ics_avoid_does_not(world, goal, steps):
    """The robot starts at rest at the origin; its goal lies straight ahead, and so does an obstacle
    rushing at it (10 m/s in the open; 8 m/s in a 6 m corridor). The model is exact.

    * TVDW collides: a velocity is admissible if braking straight from it meets nothing within the
      braking time t_B (<= 1.8 s at 5 m/s). "Can I stop in time?" is the wrong question against an
      obstacle that keeps coming, and the look-ahead is truncated at t_B, so when the danger enters
      the window every candidate is forbidden and the fallback cannot escape (docs/contract.md §7; paper §III).
    * NLVO with t_H = t_F = 1 s collides: at a closing speed of 13-15 m/s the obstacle enters the
      1 s horizon 13-15 m away; moving 1.5 m sideways from a straight course takes 1 s at 3 m/s^2,
      so it is already too late. Nothing beyond t_H is looked at (paper §II.B, §III).
    * ICS-AVOID does not: it reasons to infinity on the same model, and the state from which no
      sidestep remains is an ICS, which it never enters (paper §II.C).
    """
    hits = {}
    for sc in (schemes.TVDW(ROBOT), schemes.NLVO(ROBOT, t_horizon=1.0), schemes.ICSAvoid(ROBOT)):
        hits[sc.name] = run(sc, world, [0.0, 0.0, 0.0, 0.0], np.array(goal), steps)["collisions"]
    assert hits["TVDW"] >= 1
    assert hits["NLVO"] >= 1
    assert hits["ICS-AVOID"] == 0


# ------------------------------------------------------------------ TVDW and NLVO on their own terms
def test_dynamic_window_extent():
    s = np.array([0.0, 0.0, 4.5, 0.0])
    for sc in (schemes.TVDW(ROBOT), schemes.NLVO(ROBOT, 1.0), schemes.ICSAvoid(ROBOT)):
        v1 = s[2:] + sc.candidates(s) * ROBOT.dt
        assert np.all(np.hypot(*(v1 - s[2:]).T) <= ROBOT.a_max * ROBOT.dt + 1e-12)   # |v - v_c| <= a dt
        assert np.all(np.hypot(*v1.T) <= ROBOT.v_max * (1 + 1e-9))                    # |v| <= v_max
    full = schemes.TVDW(ROBOT).candidates(np.zeros(4))
    assert len(full) == 1 + 3 * 16
    assert np.isclose(np.hypot(*full.T).max(), ROBOT.a_max)          # the window's rim is included
    # over the cap, only slowing controls remain
    assert np.all(np.hypot(*(s[2:] + schemes.TVDW(ROBOT).candidates(np.array([0, 0, 5.0, 0])) * 0.1).T) <= 5.0 + 1e-9)


def _unit(deg):
    return np.array([math.cos(math.radians(deg)), math.sin(math.radians(deg))])


def test_nlvo_cone_of_a_static_disk():
    """Disk at distance 10 m, R = r_A + r_B = 1.5 m: the velocity obstacle is the cone of half-angle
    asin(0.15) = 8.63 deg, cut at |v| t_H >= 10 - 1.5."""
    w = S.WorldModel([S.LinearPrediction([10.0, 0.0], [0.0, 0.0], 1.0)])
    s = np.zeros(4)
    nl5, nl1 = schemes.NLVO(ROBOT, 5.0), schemes.NLVO(ROBOT, 1.0)
    V = np.array([5 * _unit(0), 5 * _unit(8.0), 5 * _unit(9.5), 5 * _unit(-8.0), 5 * _unit(-9.5), 5 * _unit(180)])
    c5 = nl5.velocity_clearances(s, V, w)
    assert list(c5 > nl5.margin) == [False, False, True, False, True, True]
    # t_H = 1 s: at 5 m/s the disk (8.5 m away) is beyond the horizon, so every velocity is admissible
    assert np.all(nl1.velocity_clearances(s, V, w) > nl1.margin)
    # just inside / just outside the horizon along the axis: 8.5 m at v = 8.6 m/s vs 8.4 m/s for t_H = 1
    fast = S.PointMass(0.5, 3.0, 0.1, 20.0)
    c = schemes.NLVO(fast, 1.0).velocity_clearances(s, np.array([[8.6, 0.0], [8.3, 0.0]]), w)
    assert c[0] <= 0 and c[1] > 0


def test_nlvo_cone_of_a_linearly_moving_disk():
    """For a disk moving at w, v is forbidden iff v - w is in the static cone (relative motion)."""
    wv = np.array([0.0, 2.0])
    w = S.WorldModel([S.LinearPrediction([10.0, 0.0], wv, 1.0)])
    nl = schemes.NLVO(ROBOT, 5.0)
    V = wv[None, :] + 4 * np.array([_unit(0), _unit(8.0), _unit(9.5), _unit(-9.5)])
    assert list(nl.velocity_clearances(np.zeros(4), V, w) > nl.margin) == [False, False, True, True]


def test_tvdw_ignores_what_happens_after_the_robot_stops():
    """An obstacle that reaches the stopping point only after t_B is invisible to TVDW, not to ICS-AVOID."""
    s = np.array([0.0, 0.0, 3.0, 0.0])
    stop = S.BrakingManeuvers().plan(ROBOT, s).stops[0]
    w = S.WorldModel([S.LinearPrediction([stop[0], -30.0], [0.0, 3.0], 1.0)])   # arrives after ~10 s
    d = schemes.TVDW(ROBOT).decide(s, np.array([0.0, 0.0]), w)
    assert d.admissible
    ics = schemes.ICSAvoid(ROBOT)
    assert ics.checker.maneuver_clearance(s, (0, 0), w) <= ics.checker.margin


# ------------------------------------------------------------------ fallbacks
@pytest.mark.parametrize("make", [lambda: schemes.TVDW(ROBOT), lambda: schemes.NLVO(ROBOT, 3.0),
                                  lambda: schemes.ICSAvoid(ROBOT)], ids=["TVDW", "NLVO", "ICS-AVOID"])
def test_fallback_returns_a_valid_control_and_says_so(make):
    """Inside an obstacle nothing is admissible: a valid best-effort control, admissible = False."""
    w = S.WorldModel([S.LinearPrediction([0.2, 0.0], [0.0, 0.0], 1.0)], S.Workspace(-10, -10, 10, 10))
    d = make().decide([0.0, 0.0, 1.0, 0.0], [5.0, 5.0], w)
    assert not d.admissible
    assert d.control.shape == (2,) and np.all(np.isfinite(d.control))
    assert np.hypot(*d.control) <= ROBOT.a_max * (1 + 1e-9)
    assert d.evaluated >= 1 and d.candidates >= 1


def test_same_candidates_and_objective_for_all():
    s = np.array([3.0, 4.0, 1.0, -1.0])
    t, n, i = schemes.TVDW(ROBOT), schemes.NLVO(ROBOT, 3.0), schemes.ICSAvoid(ROBOT)
    assert np.array_equal(t.candidates(s), n.candidates(s)) and np.array_equal(t.candidates(s), i.candidates(s))
    empty = S.WorldModel([])
    goal = np.array([20.0, 4.0])
    # with nothing around, all three choose the same control: the best of the shared objective
    controls = [sc.decide(s, goal, empty).control for sc in (t, n, i)]
    assert np.allclose(controls[0], controls[1]) and np.allclose(controls[0], controls[2])


def test_scheme_bad_input():
    with pytest.raises(S.InvalidInputError, match="speed"):
        schemes.TVDW(S.PointMass(0.5, 3.0, 0.1))
    with pytest.raises(S.InvalidInputError, match="t_horizon"):
        schemes.NLVO(ROBOT, t_horizon=0.0)
    with pytest.raises(S.InvalidInputError, match="goal"):
        schemes.ICSAvoid(ROBOT).decide([0, 0, 0, 0], [math.nan, 0], S.WorldModel([]))
    with pytest.raises(S.InvalidInputError, match="world"):
        schemes.TVDW(ROBOT).decide([0, 0, 0, 0], [1, 0], None)


def test_fallback_ranking_is_the_same_compiled_when_walls_fail_from_the_start():
    """Found by a random run: a robot starting outside the workspace (x < r_A) with nothing
    admissible; the compiled scan dated a candidate's failure by an obstacle interval later in the
    period instead of the walls failing at its start, so its fallback differed from the vectorised
    one. Walls are now checked first in each period (a wall failure dates from the period's start)."""
    robot = S.PointMass(0.71875, 1.0, 0.25, 1.0)
    world = S.WorldModel([S.LinearPrediction((0.0, 0.0), (0.0, 0.0), 2.0)], S.Workspace(0, 0, 20, 20))
    s, goal, fam = np.array([0.0, 2.75, 0.0, 0.0]), np.array([0.0, 0.0]), S.BrakingManeuvers(4, 1)
    fast = schemes.ICSAvoid(robot, fam).decide(s, goal, world)
    plain = schemes.ICSAvoid(robot, fam, compiled=False).decide(s, goal, world)
    assert not fast.admissible and np.array_equal(fast.control, plain.control)


def _bits(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


@settings(max_examples=300)
@given(sst.robots(), st.data())
def test_the_compiled_ordering_and_kernel_are_the_vectorised_ones_bit_for_bit(robot, data):
    """Scheme.ordered_with_source (schemes._kernels.order_point_mass) and Kernel(s)
    (BrakingManeuvers.kernel: safety._kernel.kernel_point_mass) are one compiled pass each for the point mass: the same controls in the
    same order as the vectorised definitions (candidates under v_max, the objective, a stable sort;
    the brake and the swerves under v_max), bit for bit - ties included (a goal on the robot gives
    every candidate of one speed the same cost)."""
    from safety.robot import BOUND_RTOL
    fam = S.BrakingManeuvers(data.draw(st.integers(1, 12)), data.draw(st.integers(0, 4)))
    s = data.draw(sst.states(robot, S.WorldModel([])))
    goal = s[:2] if data.draw(st.booleans()) else np.array([data.draw(st.floats(-50, 50)), data.draw(st.floats(-50, 50))])
    sch = schemes.ICSAvoid(robot, fam, rings=data.draw(st.integers(1, 4)), directions=data.draw(st.integers(1, 20)),
                   speed=data.draw(st.floats(0.1, 10.0)) if robot.v_max is None or data.draw(st.booleans()) else None)
    # Kernel(s) by its vectorised definition: the brake control, then the swerves under v_max
    brake = fam.brake_control(robot, s[2:])
    u = robot.a_max * fam._units
    v1 = s[2:][None, :] + u * robot.dt
    keep = np.ones(len(u), bool) if robot.v_max is None else np.hypot(v1[:, 0], v1[:, 1]) <= robot.v_max * (1.0 + BOUND_RTOL)
    want_k = np.vstack([brake[None, :], u[keep]]) if fam.swerve_steps >= 1 else brake[None, :]
    got_k = fam.kernel(robot, s)
    assert _bits(got_k, want_k) and _bits(fam.kernel_of(robot, s), want_k)
    import schemes.base as SB
    for extra in (None, want_k):
        got = sch.ordered_with_source(s, goal, extra)
        real, SB.PointMass = SB.PointMass, type("NotPointMass", (), {})   # the vectorised path
        try:
            want = sch.ordered_with_source(s, goal, extra)
        finally:
            SB.PointMass = real
        assert _bits(got[0], want[0]) and _bits(got[1], want[1])
