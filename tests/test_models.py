"""Robot models (docs/contract.md §13): the unicycle's closed form and the car's quadrature against
the CasADi integrator of their ODEs, the car's proven error bound, control and speed bounds, closure
of TurningBrakes under tails, the kernel theorem, and bad input."""

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import safety as S
from safety import strategies as sst
from safety.bicycle import casadi_dynamics


def _cvodes(ode_of, dt):
    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u", 2)
    return ca.integrator("F", "cvodes", {"x": x, "p": u, "ode": ode_of(x, u)}, 0.0, dt,
                         {"abstol": 1e-13, "reltol": 1e-13})


def _unicycle_ode(x, u):
    return ca.vertcat(x[3] * ca.cos(x[2]), x[3] * ca.sin(x[2]), u[1], u[0])


def _exact(robot, s, u):
    """The ODE integrated by CVODES, split at the stop time when the speed saturates at 0."""
    if isinstance(robot, S.Unicycle):
        F = lambda T: _cvodes(_unicycle_ode, T)                       # noqa: E731
    else:
        f = casadi_dynamics(robot.wheelbase)
        F = lambda T: _cvodes(lambda x, uu: f(x, uu), T)              # noqa: E731
    a = u[0]
    T = robot.dt
    stop = s[3] / -a if a < 0 else math.inf
    if stop < T:
        x = np.array(F(stop)(x0=ca.DM(list(s)), p=ca.DM(list(u)))["xf"]).ravel()
        x[3] = 0.0
        if isinstance(robot, S.Unicycle):          # the heading keeps turning at rest
            x[2] += u[1] * (T - stop)
        return x
    return np.array(F(T)(x0=ca.DM(list(s)), p=ca.DM(list(u)))["xf"]).ravel()


@settings(max_examples=40, deadline=None)
@given(sst.unicycles() | sst.bicycles(), st.data())
def test_step_equals_the_integrated_ode(robot, data):
    s = data.draw(sst.states(robot, S.WorldModel([])))
    u = data.draw(sst.controls(robot))
    got = robot.step(s, u)
    want = _exact(robot, s, u)
    bound = robot.error_per_period(max(s[3], s[3] + u[0] * robot.dt))
    # the step reduces its heading to [-pi, pi] (the same heading as the ODE's, modulo 2 pi)
    assert abs(math.remainder(got[2] - want[2], 2 * math.pi)) <= 1e-9 and abs(got[3] - want[3]) <= 1e-9
    assert -math.pi <= got[2] <= math.pi
    assert math.hypot(got[0] - want[0], got[1] - want[1]) <= bound + 1e-9
    assert got[3] >= 0.0


def test_unicycle_closed_form_near_zero_turn_rate():
    u = S.Unicycle(0.3, 2.0, 1.5, 0.1, 1.5)
    for w in (0.0, 1e-12, 1e-8, 1e-4, 1e-2, 0.49 / 0.1, 0.51 / 0.1):
        got = u.step([1.0, 2.0, 0.3, 1.0], [0.5, min(w, 1.5)])
        want = _exact(u, np.array([1.0, 2.0, 0.3, 1.0]), np.array([0.5, min(w, 1.5)]))
        assert np.allclose(got, want, atol=1e-11, rtol=0)


def test_car_error_bound_covers_the_worst_case_and_is_not_vacuous():
    """A sharp turn at top speed: the quadrature error (vs CVODES at 1e-13) is below the proven
    bound, and the bound is below a micrometre (it only eats into the margin)."""
    car = S.Bicycle(1.0, 1.0, 5.0, 0.8, 0.25, 4.0)
    s, u = np.array([0.0, 0.0, 0.0, 4.0]), np.array([-5.0, 0.8])
    got = car.step(s, u)
    want = _exact(car, s, u)
    err = math.hypot(got[0] - want[0], got[1] - want[1])
    bound = car.error_per_period(4.0)
    assert err <= bound and bound < 1e-6


def test_saturation_stops_without_reversing():
    for robot in (S.Unicycle(0.3, 2.0, 1.5, 0.1, 1.5), S.Bicycle(1.0, 2.5, 2.0, 0.5, 0.1, 3.0)):
        s1 = robot.step([0.0, 0.0, 0.0, 0.05], [-2.0, 0.3])
        assert s1[3] == 0.0 and 0.0 < s1[0] < 0.05 * 0.1
        s2 = robot.step(s1, [-2.0, 0.3])
        assert s2[0] == s1[0] and s2[1] == s1[1] and s2[3] == 0.0


@settings(max_examples=40, deadline=None)
@given(sst.unicycles() | sst.bicycles(), st.data())
def test_turning_brakes_are_closed_under_tails(robot, data):
    fam = S.TurningBrakes(5, 4)
    s = data.draw(sst.states(robot, S.WorldModel([])))
    m = data.draw(st.sampled_from(fam.maneuvers))
    plan = fam.plan(robot, s)
    i = fam.index(m)
    n = int(plan.n_periods[i])
    if n == 0:
        return
    u = plan.controls[0, i]
    assert robot.control_ok(u)
    assert np.array_equal(u, fam.first_control(robot, s, m))
    s1 = robot.step(s, u)
    assert np.array_equal(s1, plan.starts[1, i])
    tail = fam.plan(robot, s1)
    t = fam.index(fam.tail(m))
    assert int(tail.n_periods[t]) == n - 1
    assert np.array_equal(tail.starts[: n, t], plan.starts[1: n + 1, i])
    # every control within the box, speeds never above the start, the last period lands at rest
    assert all(robot.control_ok(c) for c in plan.controls[:n, i])
    assert np.all(plan.starts[: n + 1, i, 3] <= s[3]) and plan.starts[n, i, 3] == 0.0


def test_family_meaning():
    u = S.Unicycle(0.3, 2.0, 1.5, 0.1, 1.5)
    fam = S.TurningBrakes(9, 10)
    assert len(fam.maneuvers) == 99 and fam.maneuvers[0] == (4, 0)
    assert fam.rate(u, 0) == -1.5 and fam.rate(u, 8) == 1.5 and fam.rate(u, 4) == 0.0
    c = fam.controls(u, [0, 0, 0, 1.0], (2, 3))
    assert np.allclose(c[:3], [[0.0, -0.75]] * 3)                 # cruise, turning at c_2
    assert np.allclose(c[3:], [[-2.0, -0.75]] * 5)                # brake 1.0 m/s at 2 m/s^2, still turning
    assert S.ICSChecker(u).maneuvers == S.TurningBrakes()


@settings(max_examples=60, deadline=None)
@given(sst.unicycles() | sst.bicycles(), sst.worlds(max_obstacles=3, kinds=("linear", "sampled")), st.data())
def test_kernel_theorem(robot, world, data):
    """s outside ICS_E (time-consistent model): the witness's first control is in Kernel(s), its
    transition is certified and the next state is outside ICS_E at model time dt."""
    chk = S.ICSChecker(robot, S.TurningBrakes(5, 4))
    s = data.draw(sst.states(robot, world))
    v = chk.check(s, world)
    if v.is_ics:
        return
    u = chk.maneuvers.first_control(robot, s, v.witness)
    assert any(np.array_equal(u, k) for k in chk.kernel(s))
    assert chk.transition_clearance(s, u, world) > chk.margin
    nxt = chk.check(robot.step(s, u), world, hint=chk.maneuvers.tail(v.witness), at_period=1)
    assert not nxt.is_ics


@pytest.mark.parametrize("make, field", [
    (lambda: S.Unicycle(-1, 2, 1.5, 0.1, 1.5), "unicycle.radius"),
    (lambda: S.Unicycle(0.3, 2, float("nan"), 0.1, 1.5), "unicycle.omega_max"),
    (lambda: S.Unicycle(0.3, 2, 1.5, 0.1, None), "unicycle.v_max"),
    (lambda: S.Unicycle(0.3, True, 1.5, 0.1, 1.5), "unicycle.a_max"),
    (lambda: S.Bicycle(1, 0, 2, 0.5, 0.1, 3), "car.wheelbase"),
    (lambda: S.Bicycle(1, 2.5, 2, 1.6, 0.1, 3), "car.steer_max"),
    (lambda: S.Bicycle(1, 2.5, 2, 0.5, 0.1, 3, footprint=()), "car.footprint"),
    (lambda: S.Bicycle(1, 2.5, 2, 0.5, 0.1, 3, footprint=(0.0, "1")), "car.footprint[1]"),
    (lambda: S.TurningBrakes(8, 3), "maneuvers.turns"),
    (lambda: S.TurningBrakes(9, -1), "maneuvers.cruise_steps"),
    (lambda: S.Unicycle(0.3, 2, 1.5, 0.1, 1.5).step([0, 0, 0, -1], [0, 0]), "state"),
    (lambda: S.Unicycle(0.3, 2, 1.5, 0.1, 1.5).step([0, 0, 0, 1], [0, 1.6]), "control"),
    (lambda: S.Bicycle(1, 2.5, 2, 0.5, 0.1, 3).step([0, 0, float("inf"), 1], [0, 0]), "state"),
    (lambda: S.ICSChecker(S.Unicycle(0.3, 2, 1.5, 0.1, 1.5), S.BrakingManeuvers()), "maneuvers"),
    (lambda: S.ICSChecker(S.PointMass(0.3, 2, 0.1), S.TurningBrakes()), "maneuvers"),
    (lambda: S.robot_from_dict({"model": "boat"}), "robot.model"),
    (lambda: S.robot_from_dict({**S.Unicycle(0.3, 2, 1.5, 0.1, 1.5).to_dict(), "extra": 1}), "robot"),
])
def test_bad_input(make, field):
    with pytest.raises(S.InvalidInputError) as e:
        make()
    assert e.value.field == field


@pytest.mark.parametrize("robot", [S.PointMass(0.3, 2.0, 0.1, 1.5), S.Unicycle(0.3, 2.0, 1.5, 0.1, 1.5),
                                   S.Bicycle(1.12, 2.5, 2.0, 0.5, 0.1, 3.0, footprint=(-0.08, 1.25, 2.58))])
def test_records_round_trip(robot):
    back = S.robot_from_dict(robot.to_dict())
    assert back == robot and type(back) is type(robot)
    assert S.model_name(robot) in ("point", "unicycle", "car")


def _rest_point_in_the_start_frame(robot, fam, s, jk):
    """The rest point of a unicycle maneuver, summed in the frame of the start heading with the heading
    offsets computed afresh each period (no rounding of a large heading carried along), math.fsum."""
    from safety.unicycle import e1e2
    plan = fam.plan(robot, s)
    i = fam.index(jk)
    n = int(plan.n_periods[i])
    th0 = float(s[2])
    c0, s0 = math.cos(th0), math.sin(th0)
    xs, ys, v = [float(s[0])], [float(s[1])], float(s[3])
    for p in range(n):
        a, c = (float(q) for q in plan.controls[p, i])
        T = min(robot.dt, v / -a) if a < 0 else robot.dt
        c1, s1, c2, s2 = (float(q) for q in e1e2(np.array(c * T)))
        re, im = v * c1 + a * T * c2, v * s1 + a * T * s2
        phi = c * robot.dt * p
        dx, dy = T * (math.cos(phi) * re - math.sin(phi) * im), T * (math.sin(phi) * re + math.cos(phi) * im)
        xs.append(c0 * dx - s0 * dy)
        ys.append(s0 * dx + c0 * dy)
        v = 0.0 if (p == n - 1 or T < robot.dt) else v + a * robot.dt
    return np.array([math.fsum(xs), math.fsum(ys)]), plan.starts[n, i, :2]


def test_a_large_heading_carries_no_rounding_into_the_positions():
    """(Found by review: headings near 1e4 rad were stepped at that magnitude, and their rounding, times
    a 58 km brake, moved the rest point by 5.6e-6 m - more than the margin.) Headings are reduced to
    [-pi, pi] exactly; the rest point of the longest brake stays within T9's 1e-7 m of a computation in
    the start heading's frame, and a state and its heading plus 2 pi k get the same verdicts."""
    robot = S.Unicycle(0.5, 0.1, 1e-6, 1.0, 100.0)
    fam = S.TurningBrakes(turns=3, cruise_steps=0)
    s = np.array([-9000.0, 0.0, 9999.5, 99.8])
    assert -math.pi <= robot.state(s)[2] <= math.pi
    accurate, engine = _rest_point_in_the_start_frame(robot, fam, robot.state(s), (2, 0))
    assert float(np.hypot(*(accurate - engine))) < 1e-7
    world = S.WorldModel([S.LinearPrediction((-6832.7, -378.5), (51.99, -2.37), 0.5)])
    a = S.ICSChecker(robot, fam).check(s, world)
    b = S.ICSChecker(robot, fam).check([s[0], s[1], float(robot.state(s)[2]), s[3]], world)
    assert a == b
