"""CasADi cross-checks (docs/contract.md §8): closed-form maneuvers = integrated ODE of eq. (4);
IPOPT minimum distances are never below the certified clearance."""

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import safety as S
from safety import strategies as sst


def _integrator(dt: float):
    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u", 2)
    ode = ca.vertcat(x[2], x[3], u[0], u[1])          # paper eq. (4), mass normalised
    return ca.integrator("F", "cvodes", {"x": x, "p": u, "ode": ode}, 0.0, dt,
                         {"abstol": 1e-12, "reltol": 1e-12})


@settings(max_examples=25)
@given(sst.robots(), st.data())
def test_closed_form_maneuvers_equal_the_integrated_ode(robot, data):
    s = data.draw(sst.states(robot, S.WorldModel([])))
    fam = S.BrakingManeuvers(16, 10)
    m = data.draw(st.sampled_from(fam.maneuvers))
    plan = fam.plan(robot, s)
    i = fam.index(m)
    n = plan.n_periods[i]
    F = _integrator(robot.dt)
    x = ca.DM(list(s))
    for p in range(n):
        u = plan.controls[p, i]
        assert float(np.hypot(*u)) <= robot.a_max * (1 + 1e-12)
        x = F(x0=x, p=ca.DM(list(u)))["xf"]
        assert np.allclose(np.array(x).ravel(), plan.starts[p + 1, i], atol=1e-8)
    if plan.admitted[i] and robot.v_max is not None and m[1] > 0:
        # v_max along the whole path, at fine times within each period
        for p in range(n):
            v0, u = plan.starts[p, i, 2:], plan.controls[p, i]
            tau = np.linspace(0, robot.dt, 21)
            assert np.all(np.hypot(*(v0[None] + u[None] * tau[:, None]).T) <= robot.v_max * (1 + 1e-9))


def _ipopt_min_distance(p0, v0, u, b0, w, T):
    """min over tau in [0, T] of |p0 + v0 tau + u tau^2/2 - (b0 + w tau)|, by IPOPT from 5 starts."""
    tau = ca.SX.sym("tau")
    rel = ca.DM(list(p0 - b0)) + ca.DM(list(v0 - w)) * tau + 0.5 * ca.DM(list(u)) * tau ** 2
    solver = ca.nlpsol("S", "ipopt", {"x": tau, "f": ca.sumsqr(rel)},
                       {"ipopt.print_level": 0, "print_time": 0, "ipopt.tol": 1e-14, "ipopt.sb": "yes"})
    best = np.inf
    for start in np.linspace(0, T, 5):
        sol = solver(x0=start, lbx=0.0, ubx=T)
        best = min(best, float(np.sqrt(float(sol["f"]))))
    return best


@settings(max_examples=30)
@given(sst.robots(v_max=(1.0, 6.0), allow_no_cap=False),
       sst.worlds(max_obstacles=3, kinds=("linear",), walls=False, max_speed=8.0), st.data())
def test_ipopt_minimum_distance_is_never_below_the_certificate(robot, world, data):
    checker = S.ICSChecker(robot)
    s = data.draw(sst.states(robot, world))
    v = checker.check(s, world)
    if v.is_ics:
        return
    plan = checker.maneuvers.plan(robot, s)
    i = checker.maneuvers.index(v.witness)
    for o in world.obstacles:
        R = robot.radius + o.radius
        for p in range(plan.n_periods[i]):
            st0 = plan.starts[p, i]
            t0 = p * robot.dt
            d = _ipopt_min_distance(st0[:2], st0[2:], plan.controls[p, i], o.position(t0), o.velocity, robot.dt)
            assert v.clearance <= d - R + 1e-9
