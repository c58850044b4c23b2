"""Every layer for the unicycle and the car (docs/contract.md §13): the compiled engine equals the
vectorised one, certify and its record, the safety filter's box controls, the three schemes, the
closed loop without collisions under a time-consistent model, and ``--robot`` on the command line."""

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import safety as S
from safety import strategies as sst
from safety.body_certificate import BodyCertificate

ROBOTS = [S.Unicycle(0.3, 2.0, 1.5, 0.1, 1.5), S.Bicycle(*[1.12, 2.5, 2.0, 0.5, 0.1, 3.0], footprint=(-0.08, 1.25, 2.58))]
IDS = ["unicycle", "car"]
FAM = S.TurningBrakes(5, 4)


@settings(max_examples=120, deadline=None)
@given(sst.unicycles() | sst.bicycles(),
       sst.worlds(max_obstacles=3, kinds=("linear", "sampled", "periodic")), st.sampled_from(["ics", "passive"]),
       st.sampled_from([0, 1]), st.floats(0.0, 0.5), st.data())
def test_compiled_equals_vectorised(robot, world, notion, at, growth, data):
    """Both engines give the same verdict (away from the margin); every compiled witness is certified by
    the vectorised bound, whose clearance is at least the compiled one (a lower bound)."""
    if growth > 0.0:
        world = S.WorldModel([sst.uncertain(o, growth, o.radius + 1.0) for o in world.obstacles], world.workspace)
    fast = S.ICSChecker(robot, FAM, notion=notion)
    slow = S.ICSChecker(robot, FAM, notion=notion, compiled=False)
    s = data.draw(sst.states(robot, world))
    a, b = fast.check(s, world, at_period=at), slow.check(s, world, at_period=at)
    if a.is_ics != b.is_ics:
        near = [abs(slow.maneuver_clearance(s, m, world if at == 0 else world.shifted(robot.dt)) - slow.margin)
                for m in FAM.maneuvers]
        assert min(near) < 1e-7, (s, a, b)
    if not a.is_ics:
        w = world if at == 0 else world.shifted(robot.dt)
        exact = slow.maneuver_clearance(s, a.witness, w)
        assert exact >= a.clearance - 1e-7 and exact > slow.margin - 1e-7


@settings(max_examples=60, deadline=None)
@given(sst.unicycles() | sst.bicycles(), sst.worlds(max_obstacles=3, kinds=("linear", "sampled")), st.data())
def test_check_many_equals_check_and_first_admissible_equals_certify(robot, world, data):
    chk = S.ICSChecker(robot, FAM)
    states = [data.draw(sst.states(robot, world)) for _ in range(3)]
    assert [v.is_ics for v in chk.check_many(np.array(states), world)] == [chk.check(s, world).is_ics for s in states]
    s = states[0]
    controls = np.array([data.draw(sst.controls(robot)) for _ in range(4)])
    got = chk.first_admissible(s, controls, world)
    assert got is not None
    first = next((i for i, u in enumerate(controls) if S.certify(chk, s, u, world).ok), -1)
    assert got[0] == first or (got[0] >= 0 and S.certify(chk, s, controls[got[0]], world).ok)


@pytest.mark.parametrize("robot", ROBOTS, ids=IDS)
def test_certificate_record_round_trip_and_strict_reading(robot):
    world = S.WorldModel([S.LinearPrediction((9.0, 1.0), (-1.0, 0.0), 0.5), S.LinearPrediction((-6, 8.0), (0.0, 0.5), 0.4)],
                         S.Workspace(-20, -20, 20, 20))
    chk = S.ICSChecker(robot)
    cert = S.certify(chk, [0.0, -3.0, 0.0, 1.0], [0.0, 0.1], world)
    assert isinstance(cert, BodyCertificate) and cert.ok and cert.clearance > chk.margin
    assert cert.robot == robot and cert.turns == 9 and cert.cruise_steps == 10
    back = BodyCertificate.from_json(cert.to_json())
    assert back.to_dict() == cert.to_dict()
    d = cert.to_dict()
    D = len(robot.offsets)
    assert np.array(d["distances"]).shape[:2] == (D, 2) and np.array(d["rest_points"]).shape == (D, 2)
    for bad in ({**d, "clearance": float("nan")}, {**d, "extra": 1}, {**d, "robot": {**d["robot"], "v_max": -1}},
                {**d, "witness": [0.5, 1]}, {**d, "distances": d["distances"][:1] if D > 1 else []}):
        with pytest.raises(S.InvalidInputError):
            BodyCertificate.from_dict(bad)
    with pytest.raises(S.InvalidInputError):
        BodyCertificate.from_json(cert.to_json().replace(str(d["clearance"]), "NaN", 1))
    # the refusals say which test failed
    assert S.certify(chk, [0.0, -3.0, 0.0, 1.0], [robot.a_max * 1.01, 0.0], world).reason == "control_bound"
    assert S.certify(chk, [0.0, -3.0, 0.0, robot.v_max], [robot.a_max, 0.0], world).reason == "speed_bound"
    assert S.certify(chk, [7.0, 1.0, 0.0, 1.0], [0.0, 0.0], world).reason in ("transition_collides", "next_state_ics")


@settings(max_examples=25, deadline=None)
@given(st.sampled_from(ROBOTS), sst.worlds(max_obstacles=3, kinds=("linear",)), st.data())
def test_filter_returns_box_controls_with_a_certificate_whenever_the_state_is_not_ics(robot, world, data):
    chk = S.ICSChecker(robot)
    f = S.SafetyFilter(chk, rings=2, directions=8)
    s = data.draw(sst.states(robot, world))
    nominal = np.array([data.draw(st.floats(-5, 5)), data.draw(st.floats(-2, 2))])
    res = f.filter(s, nominal, world)
    assert robot.control_ok(res.control)
    if not chk.check(s, world).is_ics:
        assert res.certificate is not None and res.certificate.clearance > chk.margin
        assert np.array_equal(res.certificate.control, res.control)
    if res.certificate is not None and not res.modified:
        assert np.array_equal(res.control, nominal)


@pytest.mark.parametrize("robot", ROBOTS, ids=IDS)
def test_the_three_schemes_decide_box_controls(robot):
    from schemes import ICSAvoid, NLVO, TVDW
    world = S.WorldModel([S.LinearPrediction((8.0, 0.0), (-1.0, 0.0), 0.5)], S.Workspace(-20, -20, 20, 20))
    for sc in (ICSAvoid(robot), TVDW(robot), NLVO(robot)):
        d = sc.decide([0.0, -3.0, 0.0, 1.0], [10.0, 0.0], world)
        assert robot.control_ok(d.control), sc.name


@pytest.mark.parametrize("model", ["unicycle", "car"])
def test_closed_loop_ics_avoid_never_collides_under_a_time_consistent_model(model):
    """Full knowledge (t_F = inf) is time-consistent: every step has an admissible control (kernel
    theorem) and no collision happens, by the continuous-time contact detector."""
    from benchmarks.runner import make_scheme
    from benchmarks.scenario import BenchmarkConfig, make_scenario
    from benchmarks.simulate import simulate
    cfg = BenchmarkConfig(duration=8.0, robot_model=model)
    sc = make_scenario(cfg, 1)
    r = simulate(make_scheme("ICS-AVOID", cfg, math.inf), sc, math.inf)
    assert r.collisions == 0 and r.no_admissible_steps == 0 and r.distance > 1.0


@pytest.mark.parametrize("model", ["unicycle", "car"])
def test_contact_detector_finds_a_graze_between_samples(model):
    """The detector resolves a contact shorter than its first grid: a static obstacle just outside the
    arc of the turning robot's front disk at an off-grid time (at constant speed and turn every body
    point circles the same centre, so the closest approach is at that time) overlaps it by 0.1 mm and
    is found; 1 mm away it is not."""
    from benchmarks.simulate import body_period_contacts
    robot = ROBOTS[0] if model == "unicycle" else ROBOTS[1]
    s = np.array([0.0, 0.0, 0.0, 3.0 if model == "car" else 1.5])
    u = np.array([0.0, robot.c_max])
    kappa = u[1] / s[3] if model == "unicycle" else math.tan(u[1]) / robot.wheelbase
    icr = np.array([0.0, 1.0 / kappa])                            # the centre of every body point's circle
    X, Y, TH, _ = robot.advance(s[0], s[1], s[2], s[3], u[0], u[1], np.array([0.5 * robot.dt * 1.03]))
    c = robot.footprint(X, Y, TH)[0, -1]                          # the front disk at an off-grid time
    out = (c - icr) / np.hypot(*(c - icr))
    for gap, want in ((-1e-4, True), (1e-3, False)):
        centre = c + out * (robot.radius + 0.3 + gap)
        truth = S.WorldModel([S.LinearPrediction(tuple(centre), (0.0, 0.0), 0.3)])
        hits, wall = body_period_contacts(robot, s, u, truth)
        assert bool(hits[0]) == want and not wall


def test_cli_robot_option(tmp_path):
    from benchmarks.__main__ import main
    out = tmp_path / "u"
    assert main(["--robot", "unicycle", "--runs", "1", "--duration", "1", "--tf", "1", "--schemes", "ICS-AVOID",
                 "--workers", "1", "--no-plots", "--out", str(out)]) == 0
    cfg = json.loads((out / "config.json").read_text())["config"]
    assert cfg["robot_model"] == "unicycle" and cfg["omega_max"] == 1.5
    assert "no paper values: the settings are not the paper's" in (out / "report.md").read_text()
    with pytest.raises(SystemExit):
        main(["--robot", "boat", "--out", str(tmp_path / "x")])
    with pytest.raises(SystemExit):
        main(["--scenario", "crowd", "--robot", "car", "--out", str(tmp_path / "y")])


def test_filter_projection_from_a_robot_at_rest():
    """(A case Hypothesis found: the projection's linearisation took the certificate's one-sample grid of
    a robot at rest for the grid of the perturbed paths.) The car at rest beside an obstacle, a nominal
    that would drive it: a certified box control comes back."""
    car = ROBOTS[1]
    world = S.WorldModel([S.LinearPrediction((0.0, 3.0), (0.0, 0.0), 1.0)])
    res = S.SafetyFilter(S.ICSChecker(car), rings=2, directions=8).filter([0.0, 0.0, 0.0, 0.0], [0.5, 1.0], world)
    assert car.control_ok(res.control) and res.certificate is not None
    assert res.certificate.clearance > 0
