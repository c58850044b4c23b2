"""Braking-maneuver sets (docs/contract.md §4): shapes, bounds, closure under tails."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st

import safety as S
from proofs import ReferenceChecker
from safety import strategies as sst

FAM = S.BrakingManeuvers(16, 10)


def test_family_order_and_size():
    assert FAM.maneuvers[0] == (0, 0)
    assert len(FAM.maneuvers) == 1 + 16 * 10
    assert FAM.tail((3, 1)) == (0, 0) and FAM.tail((3, 4)) == (3, 3) and FAM.tail((0, 0)) == (0, 0)


def test_brake_from_integer_multiple_of_a_dt_stops_at_v2_over_2a():
    r = S.PointMass(0.5, 2.0, 0.1)
    v = 7 * 2.0 * 0.1
    u = FAM.controls(r, [0, 0, v, 0], (0, 0))
    assert len(u) == 7 and np.allclose(u, [[-2.0, 0.0]] * 7)
    stop = FAM.positions(r, [0, 0, v, 0], (0, 0), [100.0])[0]
    assert stop == pytest.approx([v * v / (2 * 2.0), 0.0], abs=1e-12)


def test_last_brake_period_is_partial_and_lands_at_rest():
    r = S.PointMass(0.5, 2.0, 0.1)
    plan = FAM.plan(r, [0, 0, 0.5, 0])   # 0.5 = 2 * 0.2 + 0.1: two full periods, then 0.1 m/s
    n = plan.n_periods[0]
    assert n == 3
    assert plan.controls[2, 0] == pytest.approx([-1.0, 0.0])
    assert np.all(plan.starts[n, 0, 2:] == 0.0)


@given(sst.robots(), st.data())
def test_every_maneuver_is_a_bounded_zero_order_hold_sequence(robot, data):
    world = S.WorldModel([])
    s = data.draw(sst.states(robot, world))
    fam = S.BrakingManeuvers(data.draw(st.integers(1, 16)), data.draw(st.integers(0, 6)))
    plan = fam.plan(robot, s)
    for i, m in enumerate(fam.maneuvers):
        n = plan.n_periods[i]
        u = plan.controls[:n, i]
        assert np.all(np.hypot(*u.T) <= robot.a_max * (1 + 1e-12))
        assert np.all(plan.starts[n, i, 2:] == 0.0), "a maneuver ends exactly at rest"
        # integrating the controls with PointMass.step reproduces the plan bit for bit
        x = np.array(s)
        for p in range(n):
            x = robot.step(x, u[p])
            assert np.array_equal(x, plan.starts[p + 1, i])
        speeds = np.hypot(*plan.starts[1: n + 1, i, 2:].T)
        if plan.admitted[i] and robot.v_max is not None and m != (0, 0):
            assert np.all(speeds <= robot.v_max * (1 + 1e-9))
        # the brake part never speeds up
        k = m[1]
        assert np.all(np.diff(np.hypot(*plan.starts[k: n + 1, i, 2:].T)) <= 1e-12)


@given(sst.robots(), st.data())
def test_speed_cap_check_at_period_ends_is_exact(robot, data):
    """|v(t)| is convex on a constant-acceleration piece: dense samples never exceed the endpoints."""
    s = data.draw(sst.states(robot, S.WorldModel([])))
    plan = FAM.plan(robot, s)
    i = data.draw(st.integers(0, len(FAM.maneuvers) - 1))
    n = plan.n_periods[i]
    for p in range(n):
        v0, u = plan.starts[p, i, 2:], plan.controls[p, i]
        tau = np.linspace(0, robot.dt, 101)
        sp = np.hypot(*(v0[None] + u[None] * tau[:, None]).T)
        ends = max(np.hypot(*v0), np.hypot(*plan.starts[p + 1, i, 2:]))
        assert sp.max() <= ends + 1e-12


@given(sst.robots(), st.data())
def test_closed_under_tails(robot, data):
    """After one period of e(j, k) the rest is tail(e) from the new state, bit for bit (docs/contract.md §4)."""
    s = data.draw(sst.states(robot, S.WorldModel([])))
    fam = S.BrakingManeuvers(data.draw(st.integers(1, 16)), data.draw(st.integers(0, 10)))
    m = data.draw(st.sampled_from(fam.maneuvers))
    plan = fam.plan(robot, s)
    i = fam.index(m)
    assume(plan.admitted[i])
    n = plan.n_periods[i]
    if n == 0:
        assert fam.plan(robot, s).n_periods[0] == 0
        return
    u0 = plan.controls[0, i]
    s1 = robot.step(s, u0)
    tail = fam.tail(m)
    plan1 = fam.plan(robot, s1)
    i1 = fam.index(tail)
    assert plan1.admitted[i1], "the tail is in E(s')"
    assert plan1.n_periods[i1] == n - 1
    assert np.array_equal(plan1.controls[: n - 1, i1], plan.controls[1:n, i])
    assert np.array_equal(plan1.starts[: n, i1], plan.starts[1: n + 1, i])
    # the reference integrates the same maneuver independently: same path
    ref = ReferenceChecker(robot, fam)
    path, ok = ref.maneuver_path(s, m)
    assert ok and len(path.periods) == n
    assert np.allclose([q[4:] for q in path.periods], plan.controls[:n, i], atol=1e-12)


def test_kernel_holds_the_first_control_of_every_maneuver():
    r = S.PointMass(0.5, 3.0, 0.1, 5.0)
    s = [0, 0, 4.9, 0.0]
    ker = FAM.kernel(r, s)
    plan = FAM.plan(r, s)
    firsts = {tuple(np.round(plan.controls[0, i], 12)) for i in range(len(FAM.maneuvers)) if plan.admitted[i]}
    assert firsts == {tuple(np.round(u, 12)) for u in ker}
    assert len(ker) < 17  # directions with a positive x component are capped by v_max


def test_positions_closed_form_matches_plan():
    r = S.PointMass(0.5, 3.0, 0.1, 5.0)
    s = [1.0, 2.0, 1.0, -2.0]
    plan = FAM.plan(r, s)
    i = FAM.index((5, 3))
    t = np.arange(plan.n_periods[i] + 1) * r.dt
    assert np.allclose(FAM.positions(r, s, (5, 3), t), plan.starts[: len(t), i, :2], atol=1e-12)


@settings(max_examples=300)
@given(sst.robots(), st.data())
def test_one_row_integration_is_the_vectorised_one_bit_for_bit(robot, data):
    """integrate() runs a single row compiled (certificates, the filter); it must give exactly the
    vectorised result (here: the same row twice, which takes the vectorised path)."""
    from safety.maneuvers import integrate
    s = data.draw(sst.states(robot, S.WorldModel([])))
    u = np.array([data.draw(sst.controls(robot))])
    k = np.array([data.draw(st.integers(0, 8))])
    one = integrate(robot, s, u, k)
    two = integrate(robot, np.vstack([s, s]), np.vstack([u, u]), np.concatenate([k, k]))
    assert np.array_equal(one.starts[:, 0], two.starts[:, 0]) and np.array_equal(one.controls[:, 0], two.controls[:, 0])
    assert one.n_periods[0] == two.n_periods[0] and one.admitted[0] == two.admitted[0]
    assert np.array_equal(one.stops[0], two.stops[0])


@given(sst.robots(), st.data())
def test_kernel_controls_are_the_maneuvers_first_controls_bit_for_bit(robot, data):
    """Kernel(s) = the first controls of E(s), exactly as integrate() applies them (so the kernel
    theorem's witness is the very path that was certified)."""
    fam = S.BrakingManeuvers(8, 3)
    s = data.draw(sst.states(robot, S.WorldModel([])))
    plan = fam.plan(robot, s)
    brake = fam.index((0, 0))
    want = plan.controls[0, brake] if plan.n_periods[brake] else np.zeros(2)
    assert np.array_equal(fam.kernel(robot, s)[0], want)
