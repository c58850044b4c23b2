"""SPEC §11: every public entry point rejects bad input with the library's own error, naming the field."""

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
