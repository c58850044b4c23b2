"""Hand-solvable worlds whose ICS status is known in closed form; ICS ⊆ ICS_E."""

import math

import numpy as np
import pytest

import safety as S
from proofs import ReferenceChecker
from tests.truth import true_clearance

R = S.PointMass(0.5, 2.0, 0.1, 5.0)
FAM = S.BrakingManeuvers(16, 10)
CHECKERS = [S.ICSChecker(R, FAM), ReferenceChecker(R, FAM)]


def _wall_world(delta: float, v: float):
    """Robot at x = 0 moving +x at v = n a dt; wall at x_max = v^2/(2a) + r + delta.

    Any control needs at least v^2 / (2 a) metres to cancel the x-velocity
    (|u_x| <= a_max), so the state is an ICS iff delta < 0; the discrete brake
    stops after exactly v^2/(2a) when v/(a dt) is an integer, so for delta > margin
    the brake is a witness.
    """
    db = v * v / (2 * R.a_max)
    return S.WorldModel([], S.Workspace(-50.0, -50.0, db + R.radius + delta, 50.0))


@pytest.mark.parametrize("checker", CHECKERS, ids=["fast", "reference"])
@pytest.mark.parametrize("n", [1, 7, 20])
def test_wall_ahead_farther_than_braking_distance_is_safe(checker, n):
    v = n * R.a_max * R.dt
    world = _wall_world(1e-3, v)
    verdict = checker.check([0.0, 0.0, v, 0.0], world)
    assert not verdict.is_ics
    assert verdict.clearance <= 1e-3 + 1e-9  # the wall is the binding constraint


@pytest.mark.parametrize("checker", CHECKERS, ids=["fast", "reference"])
@pytest.mark.parametrize("n", [1, 7, 20])
@pytest.mark.parametrize("delta", [-1e-3, -0.5, 0.0])
def test_wall_closer_than_braking_distance_is_ics(checker, n, delta):
    """delta < 0: a true ICS, so it must be in ICS_E; delta = 0 touches the wall: not certified (margin)."""
    v = n * R.a_max * R.dt
    assert checker.check([0.0, 0.0, v, 0.0], _wall_world(delta, v)).is_ics


@pytest.mark.parametrize("checker", CHECKERS, ids=["fast", "reference"])
def test_state_in_collision_is_ics(checker):
    world = S.WorldModel([S.LinearPrediction([1.0, 0.0], [0.0, 0.0], 1.0)])
    assert checker.check([0.0, 0.0, 0.0, 0.0], world).is_ics
    outside = S.WorldModel([], S.Workspace(0.0, 0.0, 10.0, 10.0))
    assert checker.check([0.2, 5.0, 0.0, 0.0], outside).is_ics


@pytest.mark.parametrize("checker", CHECKERS, ids=["fast", "reference"])
def test_head_on_obstacle_too_close_is_ics(checker):
    """Gap g = 0.05 m closing at 10 m/s: contact within T = 5 ms, in which the robot moves at most
    a T^2 / 2 = 2.5e-5 m << g: every control trajectory collides (a true ICS)."""
    world = S.WorldModel([S.LinearPrediction([1.5 + 0.05, 0.0], [-10.0, 0.0], 1.0)])
    assert checker.check([0.0, 0.0, 0.0, 0.0], world).is_ics


@pytest.mark.parametrize("checker", CHECKERS, ids=["fast", "reference"])
def test_head_on_obstacle_far_away_is_not_ics(checker):
    """Obstacle 30 m away at 1 m/s: sidestepping 3 m takes 2 s (swerve 1 s at 2 m/s^2, brake 1 s);
    the brake alone fails (the obstacle's ray runs through the robot), so a swerve must be found."""
    world = S.WorldModel([S.LinearPrediction([30.0, 0.0], [-1.0, 0.0], 1.0)])
    s = [0.0, 0.0, 0.0, 0.0]
    assert checker.maneuver_clearance(s, (0, 0), world) < 0
    v = checker.check(s, world)
    assert not v.is_ics and v.witness[1] >= 1
    assert true_clearance(R, FAM, s, v.witness, world, horizon_after_stop=100.0) > 0


@pytest.mark.parametrize("checker", CHECKERS, ids=["fast", "reference"])
def test_empty_world_every_state_is_safe(checker):
    v = checker.check([3.0, -2.0, 4.0, 1.0], S.WorldModel([]))
    assert not v.is_ics and v.witness == (0, 0) and v.clearance == math.inf
