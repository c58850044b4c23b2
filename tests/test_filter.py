"""docs/contract.md §8: the safety filter for other code's controllers."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import safety as S
from benchmarks.simulate import period_contacts
from proofs import check_certificate
from safety import strategies as sst

ROBOT = S.PointMass(0.5, 3.0, 0.1, 5.0)


def _aim_at_nearest(state, world, a_max):
    """An adversarial nominal controller: full acceleration at the nearest obstacle."""
    if not world.obstacles:
        return np.array([a_max, 0.0])
    c = np.array([o.position(0.0) for o in world.obstacles])
    d = c[np.argmin(np.hypot(*(c - state[:2]).T))] - state[:2]
    return a_max * d / max(float(np.hypot(*d)), 1e-9)


@settings(max_examples=60)
@given(sst.robots(v_max=(1.0, 6.0), allow_no_cap=False), st.data())
def test_filter_returns_the_nominal_when_admissible_and_only_checked_certificates(robot, data):
    world = data.draw(sst.worlds(max_obstacles=4, max_speed=robot.v_max))
    checker = S.ICSChecker(robot, S.BrakingManeuvers(8, 4))
    filt = S.SafetyFilter(checker, rings=2, directions=8)
    s = data.draw(sst.states(robot, world))
    u = data.draw(sst.controls(robot) | st.just(_aim_at_nearest(s, world, robot.a_max)))
    res = filt.filter(s, u, world)
    nominal = S.certify(checker, s, u, world)
    if nominal.ok:
        assert not res.modified and np.array_equal(res.control, u)
        assert res.certificate is not None and res.nominal is None
    else:
        assert res.modified and res.nominal is not None and res.nominal.reason == nominal.reason
    if nominal.ok:
        pass    # certified (ICS_E is conservative: an admissible control can exist even from a state in it)
    elif checker.check(s, world).is_ics:
        assert res.certificate is None and "ICS_E" in res.reason
    else:
        assert res.certificate is not None, "outside ICS_E the filter always certifies (kernel theorem)"
    if res.certificate is not None:
        assert np.array_equal(res.certificate.control, res.control)
        check_certificate(res.certificate, world, robot=robot)
    assert np.hypot(*res.control) <= robot.a_max * (1 + 1e-9)


@settings(max_examples=40, deadline=None)
@given(sst.robots(v_max=(1.0, 6.0), allow_no_cap=False), st.data())
def test_the_filter_decides_alike_on_either_engine(robot, data):
    """The filter on the vectorised engine (``compiled=False``: its pool scan checks transitions and
    next states in numpy, its certificates are built in numpy) and on the compiled one (one compiled
    scan of the pool, the compiled certificate builder): each certificate is accepted, and away from
    the margin both return the same control."""
    world = data.draw(sst.worlds(max_obstacles=4, max_speed=robot.v_max))
    s = data.draw(sst.states(robot, world))
    u = data.draw(sst.controls(robot) | st.just(_aim_at_nearest(s, world, robot.a_max)))
    got = []
    for compiled in (True, False):
        checker = S.ICSChecker(robot, S.BrakingManeuvers(8, 4), compiled=compiled)
        res = S.SafetyFilter(checker, rings=2, directions=8).filter(s, u, world)
        if res.certificate is not None:
            check_certificate(res.certificate, world, robot=robot)
        got.append(res)
    fast, slow = got
    near_margin = any(r.certificate is not None and r.certificate.clearance < 1e-3 for r in got)
    if not near_margin:
        assert (fast.certificate is None) == (slow.certificate is None)
        if fast.certificate is not None:
            assert np.array_equal(fast.control, slow.control) and fast.modified == slow.modified


def test_filtered_adversarial_controller_never_collides():
    """Closed loop, time-consistent model (linear and periodic obstacles, walls), the nominal
    controller aiming at the nearest obstacle: zero collisions in continuous time."""
    rng = np.random.default_rng(3)
    checker = S.ICSChecker(ROBOT)
    filt = S.SafetyFilter(checker)
    modified = 0
    for trial in range(6):
        obs = [S.LinearPrediction(rng.uniform(0, 30, 2), rng.uniform(-4, 4, 2), 1.0) for _ in range(3)]
        obs += [S.PeriodicPrediction(rng.uniform(2, 28, (5, 2)), rng.uniform(1, 6), 1.0, rng.uniform(0, 50)) for _ in range(2)]
        world = S.WorldModel(obs, S.Workspace(0, 0, 30, 30))
        while True:
            s = np.array([*rng.uniform(2, 28, 2), 0.0, 0.0])
            if not checker.check(s, world).is_ics:
                break
        for k in range(150):
            res = filt.filter(s, _aim_at_nearest(s, world, ROBOT.a_max), world)
            assert res.certificate is not None, (trial, k, res.reason)
            modified += res.modified
            hits, wall = period_contacts(s, res.control, ROBOT.dt, ROBOT.radius, world)
            assert not hits.any() and not wall, (trial, k)
            s = ROBOT.step(s, res.control)
            world = world.shifted(ROBOT.dt)
    assert modified > 50   # the filter really had to intervene


def _dense_nearest(checker, s, u, world, rings=12, directions=48):
    g = [np.zeros(2)] + [ROBOT.a_max * i / rings * np.array([np.cos(t), np.sin(t)])
                         for i in range(1, rings + 1) for t in 2 * np.pi * np.arange(directions) / directions]
    g = np.vstack([np.array(g), checker.kernel(s)])
    tc = checker.transitions_clearance(s, g, world)
    ok = (tc > checker.margin) & (np.hypot(*(s[2:] + g * ROBOT.dt).T) <= ROBOT.v_max * (1 + 1e-9))
    idx = np.nonzero(ok)[0]
    verdicts = checker.check_many(np.array([ROBOT.step(s, g[i]) for i in idx]), world.shifted(ROBOT.dt))
    adm = [g[i] for i, v in zip(idx, verdicts) if not v.is_ics]
    return min(float(np.hypot(*(a - u))) for a in adm)


def test_filter_is_nearly_as_close_as_a_dense_search():
    """Documented tolerance (docs/choices.md): the filtered control is at most 0.1 a_max farther
    from the nominal than the nearest admissible control of a dense 12 x 48 polar search."""
    rng = np.random.default_rng(1)
    checker = S.ICSChecker(ROBOT)
    filt = S.SafetyFilter(checker)
    gaps = []
    while len(gaps) < 12:
        obs = [S.LinearPrediction(rng.uniform(0, 20, 2), rng.uniform(-5, 5, 2), rng.uniform(0.5, 1.5)) for _ in range(4)]
        world = S.WorldModel(obs, S.Workspace(0, 0, 20, 20))
        o = obs[rng.integers(4)]
        s = np.r_[o.position0 + rng.normal(0, 2.5, 2), rng.uniform(-3, 3, 2)]
        if np.hypot(*s[2:]) > 5.0:
            continue
        u = _aim_at_nearest(s, world, ROBOT.a_max)
        res = filt.filter(s, u, world)
        if not res.modified or res.certificate is None:
            continue
        gaps.append(float(np.hypot(*(res.control - u))) - _dense_nearest(checker, s, u, world))
    assert max(gaps) <= 0.1 * ROBOT.a_max, gaps
    assert np.median(gaps) <= 0.05 * ROBOT.a_max, gaps


def test_filter_in_ics_e_gives_a_documented_best_effort():
    world = S.WorldModel([S.LinearPrediction([0.3, 0.0], [0.0, 0.0], 1.0)])
    res = S.SafetyFilter(S.ICSChecker(ROBOT)).filter([0.0, 0.0, 1.0, 0.0], [3.0, 0.0], world)
    assert res.certificate is None and res.modified and "ICS_E" in res.reason
    assert np.hypot(*res.control) <= ROBOT.a_max * (1 + 1e-9)


def test_filter_bad_input():
    f = S.SafetyFilter(S.ICSChecker(ROBOT))
    with pytest.raises(S.InvalidInputError, match="u_nominal"):
        f.filter([0, 0, 0, 0], [np.nan, 0], S.WorldModel([]))
    with pytest.raises(S.InvalidInputError, match="checker"):
        S.SafetyFilter("checker")
    with pytest.raises(S.InvalidInputError, match="rings"):
        S.SafetyFilter(S.ICSChecker(ROBOT), rings=0)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-3, 3)), max_size=12),
       st.tuples(st.floats(-6, 6), st.floats(-6, 6)))
def test_the_projection_solves_the_stated_program(rows, target):
    """The filter's direct Clarabel form = ``min |u - u_nom|^2  s.t. |u| <= a_max, A u <= b`` stated
    in cvxpy (feasible instances: u = 0 satisfies A u <= b when b >= 0)."""
    import cvxpy as cp
    filt = S.SafetyFilter(S.ICSChecker(ROBOT))
    A = np.array([r[:2] for r in rows]).reshape(-1, 2)
    b = np.abs(np.array([r[2] for r in rows]))
    u = cp.Variable(2)
    cons = [cp.norm(u, 2) <= ROBOT.a_max] + ([A @ u <= b] if len(b) else [])
    cp.Problem(cp.Minimize(cp.sum_squares(u - np.array(target))), cons).solve(solver="CLARABEL")
    got = filt._solve(np.array(target), A, b)
    assert got is not None
    # both interior-point solutions, to the solvers' tolerance (the certifier then decides)
    assert np.allclose(got, u.value, atol=1e-3)
    assert np.hypot(*got) <= ROBOT.a_max + 1e-6 and np.all(A @ got <= b + 1e-6)
    f = lambda x: float(np.sum((x - np.array(target)) ** 2))
    assert abs(f(got) - f(u.value)) <= 1e-5 * (1 + f(u.value))


def _paths_numpy(robot, checker, s, u0, witness, eps=1e-4):
    """The projection's linearisation written in numpy, step by step (robot.step, integrate, the
    samples at (i dt) / m): what the compiled filter_paths must give bit for bit."""
    from safety.maneuvers import integrate
    j, k = witness
    us = np.array([u0, u0 + [eps, 0.0], u0 + [0.0, eps]])
    paths = []
    for u in us:
        s1 = robot.step(s, u) if robot.control_ok(u) else robot.step(s, u0)
        plan = integrate(robot, s1, robot.a_max * checker.maneuvers._units[[j]], np.array([k]))
        m, dt = checker.substeps, robot.dt
        tau = np.arange(m) * dt / m
        starts = np.vstack([s[None], plan.starts[:-1, 0]])
        ctrls = np.vstack([u[None], plan.controls[:, 0]])
        P = starts[:, None, :2] + starts[:, None, 2:] * tau[None, :, None] + 0.5 * ctrls[:, None, :] * (tau ** 2)[None, :, None]
        paths.append(np.vstack([P.reshape(-1, 2), plan.starts[-1, 0, :2][None]]))
    G = min(len(p) for p in paths)
    P0 = paths[0][:G]
    return P0, np.stack([(paths[1][:G] - P0) / eps, (paths[2][:G] - P0) / eps], axis=2)


@given(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.floats(0.0, 2 * np.pi),
       st.floats(0.0, 1.0), st.integers(0, 7), st.integers(0, 4), st.sampled_from([3, 4, 7]))
def test_the_projections_compiled_paths_are_the_numpy_steps_bit_for_bit(vx, vy, px, angle, frac, j, k, m):
    """``SafetyFilter._constraints``' paths (u0 and its two finite-difference controls, each for one
    period then the witness, sampled, then the stop) come from one compiled call; they must be the
    numpy steps' values exactly - also where a difference control leaves the bound (``|u0|`` at
    ``a_max``: that row's next state is u0's) and at rest."""
    from safety._kernel import filter_paths
    robot = S.PointMass(0.5, 3.0, 0.1, 5.0)
    checker = S.ICSChecker(robot, S.BrakingManeuvers(8, 4), substeps=m)
    fam = checker.maneuvers
    witness = (j, k) if k >= 1 else (0, 0)
    s = np.array([px, 1.0, vx, vy]) if frac > 0.1 else np.array([px, 1.0, 0.0, 0.0])
    u0 = robot.a_max * frac * np.array([np.cos(angle), np.sin(angle)])
    if frac == 1.0:
        u0 = robot.a_max * np.array([1.0, 0.0])          # on the bound: u0 + eps e_x is outside it
    want_P0, want_J = _paths_numpy(robot, checker, s, u0, witness)
    jj, kk = fam.validate(witness)
    us = np.array([u0, u0 + [1e-4, 0.0], u0 + [0.0, 1e-4]])
    ok = np.array([robot.control_ok(u) for u in us])
    ux0, uy0 = (robot.a_max * fam._units[jj]).tolist()
    P0, J = filter_paths(s, us, ok, ux0, uy0, kk, robot.a_max, robot.dt, robot.v_max * (1.0 + 1e-9),
                         checker.substeps, 1e-4)
    assert P0.tobytes() == want_P0.tobytes() and J.tobytes() == want_J.tobytes()


@settings(max_examples=60, deadline=None)
@given(sst.robots(v_max=(1.0, 6.0), allow_no_cap=False), st.booleans(), st.data())
def test_the_projections_path_bounds_are_its_certificates(robot, compiled, data):
    """``certify._path_bounds`` gives the sample times and the robot's speed bounds that the
    certificate of the same control and witness holds, bit for bit, on either engine, read-only."""
    from safety.certify import _path_bounds
    world = data.draw(sst.worlds(max_obstacles=4, max_speed=robot.v_max))
    checker = S.ICSChecker(robot, S.BrakingManeuvers(8, 4), compiled=compiled)
    s = data.draw(sst.states(robot, world))
    u = data.draw(sst.controls(robot))
    c = S.certify(checker, s, u, world)
    if not c.ok:
        return
    times, speeds = _path_bounds(checker, c.state, c.control, c.witness, world)
    assert times.tobytes() == c.times.tobytes() and speeds.tobytes() == c.robot_speed_bounds.tobytes()
    assert not times.flags.writeable and not speeds.flags.writeable


def test_a_correction_whose_certificate_fails_falls_back_to_the_one_before(monkeypatch):
    """Only the returned control is certified: when the nearest admissible control's certificate
    is refused (certify's rounding corner case, forced here), the filter returns the certificate of
    the admissible control found before it, which the checker accepts, and never a refused one."""
    import safety.filter as F
    robot = S.PointMass(0.5, 3.0, 0.1, 5.0)
    checker = S.ICSChecker(robot, S.BrakingManeuvers(8, 4))
    world = S.WorldModel([S.LinearPrediction([3.0, 0.3], [0.0, 0.0], 0.8),      # standing disks
                          S.LinearPrediction([3.0, -2.5], [0.0, 0.0], 0.5)])
    s = np.array([0.0, 0.0, 3.0, 0.0])
    u = np.array([3.0, 0.0])                      # straight at the first disk: corrected
    free = S.SafetyFilter(checker).filter(s, u, world)
    assert free.modified and free.certificate is not None
    real = F._certify
    calls = []

    def refuse_the_first_of_the_chain(chk, st_, ctl, wld, hint):
        calls.append(ctl.copy())
        if len(calls) == 2:                       # call 1: the nominal; call 2: the chain's nearest
            return S.Refusal("transition_collides", "forced by the test", 0.0)
        return real(chk, st_, ctl, wld, hint)
    monkeypatch.setattr(F, "_certify", refuse_the_first_of_the_chain)
    res = S.SafetyFilter(checker).filter(s, u, world)
    assert len(calls) >= 3 and np.array_equal(calls[1], free.control)
    assert res.certificate is not None and not np.array_equal(res.control, free.control)
    assert np.array_equal(res.certificate.control, res.control)
    check_certificate(res.certificate, world, robot=robot)
    d = lambda x: float(np.hypot(*(x - u)))
    assert d(res.control) >= d(free.control)      # the one before is no nearer the nominal
