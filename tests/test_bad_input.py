"""docs/contract.md §11: every public entry point rejects bad input with the library's own error, naming the field."""

import math

import numpy as np
import pytest

import safety as S
from proofs import ReferenceChecker
from safety import strategies as sst

R = S.PointMass(0.5, 3.0, 0.1, 5.0)
W = S.WorldModel([S.LinearPrediction([5, 5], [0, 0], 1.0)], S.Workspace(0, 0, 10, 10))
C = S.ICSChecker(R)

BAD_CALLS = [
    (lambda: S.PointMass(0.0, 3, 0.1), "robot.radius"),
    (lambda: S.PointMass(-1, 3, 0.1), "robot.radius"),
    (lambda: S.PointMass(0.5, 0, 0.1), "robot.a_max"),
    (lambda: S.PointMass(0.5, 3, -0.1), "robot.dt"),
    (lambda: S.PointMass(0.5, math.nan, 0.1), "robot.a_max"),
    (lambda: S.PointMass(0.5, 3, math.inf), "robot.dt"),
    (lambda: S.PointMass(0.5, 3, 0.1, 0.0), "robot.v_max"),
    (lambda: S.PointMass("a", 3, 0.1), "robot.radius"),
    (lambda: S.Workspace(0, 0, 0, 10), "workspace.xmax"),
    (lambda: S.Workspace(0, 5, 10, 1), "workspace.ymax"),
    (lambda: S.Workspace(0, 0, math.nan, 1), "workspace.xmax"),
    (lambda: S.LinearPrediction([0, 0, 0], [1, 0], 1.0), "prediction.position"),
    (lambda: S.LinearPrediction([0, 0], [1, math.nan], 1.0), "prediction.velocity"),
    (lambda: S.LinearPrediction([0, 0], [1, 0], 0.0), "prediction.radius"),
    (lambda: S.SampledPrediction([0, 1, 1], [[0, 0]] * 3, 1.0), "prediction.times"),
    (lambda: S.SampledPrediction([0, 2, 1], [[0, 0]] * 3, 1.0), "prediction.times"),
    (lambda: S.SampledPrediction([0.5, 1], [[0, 0]] * 2, 1.0), "prediction.times"),
    (lambda: S.SampledPrediction([0, 1], [[0, 0]] * 3, 1.0), "prediction.positions"),
    (lambda: S.SampledPrediction([0, 1], [[0, 0], [1, 1]], 1.0, [math.inf, 0]), "prediction.tail_velocity"),
    (lambda: S.SampledPrediction([0], [[0, 0]], 1.0), "prediction.tail_velocity"),
    (lambda: S.PeriodicPrediction([[0, 0]], 1.0, 1.0), "prediction.vertices"),
    (lambda: S.PeriodicPrediction([[0, 0], [0, 0]], 1.0, 1.0), "prediction.vertices"),
    (lambda: S.PeriodicPrediction([[0, 0], [1, 0]], -1.0, 1.0), "prediction.speed"),
    (lambda: S.WorldModel([1, 2]), "world.obstacles[0]"),
    (lambda: S.WorldModel([], "box"), "world.workspace"),
    (lambda: S.BrakingManeuvers(0, 10), "maneuvers.directions"),
    (lambda: S.BrakingManeuvers(16, -1), "maneuvers.swerve_steps"),
    (lambda: S.BrakingManeuvers(16.5, 1), "maneuvers.directions"),
    (lambda: S.ICSChecker("robot"), "robot"),
    (lambda: S.ICSChecker(R, substeps=0), "substeps"),
    (lambda: S.ICSChecker(R, margin=-1.0), "margin"),
    (lambda: C.check([0, 0, 0], W), "state"),
    (lambda: C.check([0, 0, math.nan, 0], W), "state"),
    (lambda: C.check([0, 0, 0, 0], "world"), "world"),
    (lambda: C.check([1, 1, 0, 0], W, hint=(99, 1)), "maneuver"),
    (lambda: C.kernel([[0, 0, 0, 0]]), "state"),
    (lambda: S.certify(C, [1, 1, 0, 0], [math.inf, 0], W), "control"),
    (lambda: S.certify(C, [1, 1, 0, 0], [0, 0, 0], W), "control"),
    (lambda: S.certify("checker", [1, 1, 0, 0], [0, 0], W), "checker"),
    (lambda: S.Certificate.from_json("{"), "certificate JSON"),
    (lambda: S.Certificate.from_json('{"format": "other"}'), "certificate.format"),
    (lambda: S.prediction_from_dict({"kind": "spline"}), "prediction.kind"),
    (lambda: ReferenceChecker(R).check([0, 0, math.nan, 0], W), "state"),
    (lambda: sst.worlds(max_obstacles=-1), "max_obstacles"),
    (lambda: sst.robots(radius=(2.0, 1.0)), "radius"),
    (lambda: sst.worlds(region=(0, 0, -1, 5)), "region"),
    (lambda: sst.predictions(kinds=("spline",)), "kinds"),
    (lambda: sst.states("robot", W), "robot"),
]


@pytest.mark.parametrize("call,field", BAD_CALLS, ids=[f for _, f in BAD_CALLS])
def test_bad_input_raises_naming_the_field(call, field):
    with pytest.raises(S.SafetyError) as info:
        call()
    assert isinstance(info.value, S.InvalidInputError)
    assert field in str(info.value)


def test_state_in_collision_is_a_verdict_not_an_error():
    v = C.check([5.5, 5.0, 0.0, 0.0], W)
    assert v.is_ics and v.witness is None


def test_control_over_bound_is_a_refusal():
    r = S.certify(C, [1.5, 1.5, 0, 0], [3.1, 0], W)
    assert not r.ok and r.reason == "control_bound"


# ---------------------------------------------------------------- found by a newcomer and an attacker
NEW_BAD_CALLS = [
    # numbers are taken strictly: no numeric strings, no booleans, no truncation
    (lambda: C.check(["0", "0", "3", "0"], W), "state"),
    (lambda: C.check([True, 0, 3, 0], W), "state"),
    (lambda: C.check(np.array(["1", "1", "0", "0"]), W), "state"),
    (lambda: S.ICSChecker(R, compiled="false"), "compiled"),
    (lambda: C.check([1, 1, 0, 0], W, hint=(1.5, 2)), "maneuver"),
    (lambda: S.PointMass(True, 3, 0.1), "robot.radius"),
    # check_many validates as check does
    (lambda: C.check_many(np.array([[1, 1, 0, 0], [np.nan, 0, 0, 0]]), W), "states"),
    (lambda: C.check_many([[1, 1, 0, 0]] * 2 + [[1, 1, 0]], W), "states"),
    (lambda: C.check_many(np.zeros((3, 3)), W), "states"),
    (lambda: C.check_many(np.zeros((2, 4)), W, at_period=-1), "at_period"),
    # sane upper limits, refused at once instead of hanging or exhausting memory
    (lambda: S.BrakingManeuvers(10 ** 7, 10), "maneuvers.directions"),
    (lambda: S.BrakingManeuvers(16, 10 ** 6), "maneuvers.swerve_steps"),
    (lambda: S.ICSChecker(R, substeps=10 ** 9), "substeps"),
    (lambda: S.SafetyFilter(C, rings=10 ** 7), "rings"),
    (lambda: S.SafetyFilter(C, directions=10 ** 7), "directions"),
    (lambda: C.check([1, 1, 0, 0], W, at_period=10 ** 9), "at_period"),
    (lambda: S.PointMass(0.5, 3.0, 0.1, 10 ** 400), "robot.v_max"),
    (lambda: S.ICSChecker(R, margin=0.0), "margin"),               # below the floor of limits.MIN_MARGIN
    # shifted: one rule for every kind, and the field named
    (lambda: W.shifted(math.nan), "shifted(dt)"),
    (lambda: S.LinearPrediction([0, 0], [1, 0], 1.0).shifted(-1.0), "shifted(dt)"),
    (lambda: S.SampledPrediction([0, 1], [[0, 0], [1, 0]], 1.0).shifted(-1.0), "shifted(dt)"),
    (lambda: S.PeriodicPrediction([[0, 0], [1, 0]], 1.0, 1.0).shifted(math.inf), "shifted(dt)"),
    # serialised worlds are read strictly
    (lambda: S.WorldModel.from_dict({"obstacles": []}), "world"),
    (lambda: S.WorldModel.from_dict([]), "world"),
    (lambda: S.WorldModel.from_dict({"obstacles": [{"kind": "linear"}], "workspace": None}), "world.obstacles[0]"),
    (lambda: S.WorldModel.from_dict({"obstacles": "x", "workspace": None}), "world.obstacles"),
    (lambda: S.WorldModel.from_dict({"obstacles": [], "workspace": {"xmin": 0}}), "world.workspace"),
    (lambda: S.PointMass.from_dict({"radius": 0.5}), "robot"),
    (lambda: S.prediction_from_dict({"kind": "linear", "position": [0, 0], "velocity": [0, 0], "radius": 1,
                                     "extra": 1}), "prediction (linear)"),
]


@pytest.mark.parametrize("call,field", NEW_BAD_CALLS, ids=[f for _, f in NEW_BAD_CALLS])
def test_new_bad_input_is_refused_naming_the_field(call, field):
    with pytest.raises(S.InvalidInputError) as e:
        call()
    assert e.value.field.startswith(field), (e.value.field, field)


def test_messages_show_plain_numbers():
    with pytest.raises(S.InvalidInputError) as e:
        S.PointMass(np.float64(-1.0), 3.0, 0.1)
    assert "np.float64" not in str(e.value) and "-1.0" in str(e.value)
    with pytest.raises(S.InvalidInputError, match="at least 2 vertices"):
        S.PeriodicPrediction([[0, 0]], 1.0, 1.0)


def test_check_many_equals_check_and_takes_lists():
    states = [[1.0, 1.0, 0.5, 0.0], [3.9, 5.0, 2.0, 0.0], [8.0, 8.0, -1.0, 1.0]]
    got = C.check_many(states, W)
    assert [v.is_ics for v in got] == [C.check(s, W).is_ics for s in states]
    assert C.check_many([], W) == [] and C.check_many(np.zeros((0, 4)), W) == []


def test_user_defined_predictions_are_refused_by_certify_and_the_checker_up_front():
    from proofs import CertificateRejected, check_certificate

    class Drifting(S.Prediction):
        radius = 1.0
        speed_bound = 1.0

        def positions(self, times):
            t = np.asarray(times, float)
            return np.stack([5.0 + t, np.full_like(t, 5.0)], axis=1)

        def trace_distances(self, points, t_start):
            return np.array([abs(p[1] - 5.0) for p in np.asarray(points)])

        def shifted(self, dt):
            return self

        def to_dict(self):
            return {"kind": "drifting"}

    world = S.WorldModel([Drifting()], S.Workspace(0, 0, 20, 10))
    assert not C.check([1, 1, 0, 0], world).is_ics          # checking works for any prediction
    with pytest.raises(S.InvalidInputError, match=r"world.obstacles\[0\]"):
        S.certify(C, [1, 1, 0, 0], [0, 0], world)
    honest = S.certify(C, [1, 1, 0, 0], [0, 0], W)
    with pytest.raises(CertificateRejected, match="obstacle 0 is a Drifting") as e:
        check_certificate(honest, world, R)
    assert "world.obstacles[i]" not in str(e.value)
    with pytest.raises(S.InvalidInputError, match="prediction.kind"):
        S.WorldModel.from_dict(world.to_dict())


def test_filter_over_speed_gives_the_true_reason():
    robot = S.PointMass(0.5, 3.0, 0.1, 5.0)
    checker = S.ICSChecker(robot)
    empty = S.WorldModel([])
    assert not checker.check([0, 0, 8, 0], empty).is_ics       # the brake is collision-free ...
    res = S.SafetyFilter(checker).filter([0, 0, 8, 0], [0, 0], empty)
    assert res.certificate is None and "v_max" in res.reason and "ICS_E" not in res.reason
    assert np.allclose(res.control, [-3.0, 0.0])               # ... so it brakes
    ok = S.SafetyFilter(checker).filter([0, 0, 5.2, 0], [0, 0], empty)   # reducible within a period
    assert ok.certificate is not None


def test_no_overflow_warning_leaks_from_the_checker():
    import warnings
    world = S.WorldModel([S.SampledPrediction([0, 1e-300 * 0 + 1e-9, 1], [[0, 0], [1e-7, 0], [1e-7, 0]], 1.0)])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        C.check([5.0, 5.0, 1.0, 0.0], world)
        C.check([5.0, 5.0, 1.0, 0.0], world.shifted(0.5))
