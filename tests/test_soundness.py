"""docs/contract.md §5: a certified maneuver is collision-free for every t >= 0, not only at samples.

Property tests compare the certified clearance with the true clearance (dense
sampling polished by a bounded minimiser, tests/truth.py); adversarial worlds
put the danger exactly where a sampling checker would miss it.
"""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import safety as S
from proofs import ReferenceChecker
from safety import strategies as sst
from tests.truth import true_clearance

R = S.PointMass(0.5, 3.0, 0.1, 5.0)
FAM = S.BrakingManeuvers(16, 10)
CHECK = S.ICSChecker(R, FAM)
REF = ReferenceChecker(R, FAM)


@settings(max_examples=60)
@given(sst.robots(), sst.worlds(max_speed=8.0), st.data())
def test_witness_is_collision_free_in_continuous_time(robot, world, data):
    fam = S.BrakingManeuvers(data.draw(st.integers(1, 16)), data.draw(st.integers(0, 6)))
    checker = S.ICSChecker(robot, fam)
    s = data.draw(sst.states(robot, world))
    v = checker.check(s, world)
    if v.is_ics:
        return
    truth = true_clearance(robot, fam, s, v.witness, world)
    assert v.clearance <= truth + 1e-9
    assert truth > 0.0, "the witness must not touch any obstacle or wall"
    ref = ReferenceChecker(robot, fam).maneuver_clearance(s, v.witness, world)
    assert v.clearance <= ref + 1e-9 and ref <= truth + 1e-9


def _graze_world(t_star: float, speed: float, r_obs: float = 0.1):
    """A thin obstacle crossing the brake path of s = (0, 0, 4, 0) at time t_star, perpendicular, at `speed`."""
    x_star = 4.0 * t_star - 0.5 * 3.0 * t_star ** 2
    return S.WorldModel([S.LinearPrediction([x_star, -speed * t_star], [0.0, speed], r_obs)])


@pytest.mark.parametrize("t_star", [0.0125, 0.0375, 0.5125, 0.6874])
def test_obstacle_crossing_between_two_samples_is_caught(t_star):
    """The obstacle is at distance > r_A + r_i at every sample (h = 0.025 s) but hits the robot in between."""
    s = [0.0, 0.0, 4.0, 0.0]
    world = _graze_world(t_star, speed=100.0)
    h = R.dt / CHECK.substeps
    ts = np.arange(0, 1.4, h)
    d = np.hypot(*(FAM.positions(R, s, (0, 0), ts) - world.obstacles[0].positions(ts)).T)
    assert d.min() > 0.6, "no sample sees the collision"
    assert true_clearance(R, FAM, s, (0, 0), world) < 0.0, "yet the brake collides"
    assert CHECK.maneuver_clearance(s, (0, 0), world) <= CHECK.margin
    assert REF.maneuver_clearance(s, (0, 0), world) <= REF.margin
    v = CHECK.check(s, world)
    assert v.is_ics or true_clearance(R, FAM, s, v.witness, world) > 0.0


def test_fast_obstacle_crossing_the_path():
    s = [0.0, 0.0, 4.0, 0.0]
    world = _graze_world(0.3, speed=40.0, r_obs=0.3)
    assert true_clearance(R, FAM, s, (0, 0), world) < 0.0
    assert CHECK.maneuver_clearance(s, (0, 0), world) <= CHECK.margin
    # a 40 m/s obstacle sweeps the whole line the robot must cross: ICS_E is the expected
    # (conservative) verdict; a witness, if any, must be truly collision-free
    v = CHECK.check(s, world)
    assert v.is_ics or true_clearance(R, FAM, s, v.witness, world) > v.clearance - 1e-9 > 0




def _stop(s=(0.0, 0.0, 4.0, 0.0)):
    return FAM.plan(R, s).stops[0]


@pytest.mark.parametrize("kind", ["linear", "sampled", "periodic"])
def test_obstacle_arriving_long_after_the_robot_has_stopped(kind):
    """The obstacle is far during the whole moving phase and reaches the resting robot at t ~ 100 s."""
    s = [0.0, 0.0, 4.0, 0.0]
    p = _stop(s)
    if kind == "linear":
        o = S.LinearPrediction([p[0], p[1] - 100.0], [0.0, 1.0], 0.5)
    elif kind == "sampled":
        o = S.SampledPrediction([0.0, 2.0], [[p[0] - 60.0, p[1] - 60.0], [p[0] - 60.0, p[1] - 58.0]], 0.5,
                                tail_velocity=[0.6, 0.58 * 0.6 / 0.6])
    else:
        o = S.PeriodicPrediction([[p[0] - 50.0, p[1]], [p[0] + 50.0, p[1]], [p[0], p[1] + 60.0]], 1.0, 0.5, phase=150.0)
    world = S.WorldModel([o])
    if kind == "sampled":  # the tail must really pass through the stop point
        q = o.samples[-1]
        world = S.WorldModel([S.SampledPrediction(o.times, o.samples, 0.5, tail_velocity=(p - q) / 100.0)])
    ts = np.linspace(0, 3.0, 301)
    assert np.hypot(*(FAM.positions(R, s, (0, 0), ts) - world.obstacles[0].positions(ts)).T).min() > 20.0
    assert true_clearance(R, FAM, s, (0, 0), world, horizon_after_stop=1000.0) < 0.0
    assert CHECK.maneuver_clearance(s, (0, 0), world) <= CHECK.margin
    assert REF.maneuver_clearance(s, (0, 0), world) <= REF.margin
    v = CHECK.check(s, world)
    assert not v.is_ics and true_clearance(R, FAM, s, v.witness, world, horizon_after_stop=1000.0) > 0


def test_grazing_pass_of_exactly_the_margin_is_not_certified():
    """An obstacle whose closest approach is exactly r_A + r_i (touching, no overlap) is not certified: margin > 0."""
    s = [0.0, 0.0, 0.0, 0.0]
    world = S.WorldModel([S.LinearPrediction([-10.0, 1.5], [1.0, 0.0], 1.0)])
    assert CHECK.maneuver_clearance(s, (0, 0), world) == pytest.approx(0.0, abs=1e-12)
    assert CHECK.maneuver_clearance(s, (0, 0), world) <= CHECK.margin
