"""Certificates of the unicycle and the car checked independently (docs/contract.md §8, §13):
every certificate certify issues is accepted by proofs.check_certificate (also after JSON), and every
single-field tampering, a NaN anywhere, another robot, another notion or another world is rejected."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import proofs
import safety as S
from proofs import CertificateRejected
from safety import strategies as sst
from safety.body_certificate import BodyCertificate

UNI = S.Unicycle(0.3, 2.0, 1.5, 0.1, 1.5)
CAR = S.Bicycle(1.12, 2.5, 2.0, 0.5, 0.1, 3.0, footprint=(-0.08, 1.25, 2.58))
WORLD = S.WorldModel([S.LinearPrediction((9.0, 1.0), (-1.0, 0.0), 0.5),
                      S.SampledPrediction([0.0, 2.0, 4.0], [[-6.0, 8.0], [-6.0, 9.0], [-5.0, 10.0]], 0.4, (0.0, 0.5)),
                      S.PeriodicPrediction([[10, -10], [14, -10], [14, -6]], 1.0, 0.5, 0.0)],
                     S.Workspace(-20, -20, 20, 20))


def _cert(robot, state=(0.0, -3.0, 0.0, 1.0), control=(0.0, 0.1), notion="ics"):
    c = S.certify(S.ICSChecker(robot, notion=notion), list(state), list(control), WORLD)
    assert c.ok, c
    return c


@settings(max_examples=50, deadline=None)
@given(sst.unicycles() | sst.bicycles(), sst.worlds(max_obstacles=3), st.sampled_from(["ics", "passive"]), st.data())
def test_every_issued_certificate_is_accepted(robot, world, notion, data):
    chk = S.ICSChecker(robot, S.TurningBrakes(5, 4), notion=notion)
    s = data.draw(sst.states(robot, world))
    u = data.draw(sst.controls(robot))
    c = S.certify(chk, s, u, world)
    if not c.ok:
        return
    v = proofs.check_certificate(c, world, robot, notion=notion)
    assert v.clearance > chk.margin and v.witness == c.witness
    proofs.check_certificate(BodyCertificate.from_json(c.to_json()), world, robot, notion=notion)
    with pytest.raises(CertificateRejected):
        proofs.check_certificate(c, world, robot, notion="passive" if notion == "ics" else "ics")


def _tamper(c, field, f):
    return dataclasses.replace(c, **{field: f(getattr(c, field))})


def _bump(index, delta):
    def f(a):
        b = np.array(a, dtype=float).copy()
        b[index] += delta
        return b
    return f


@pytest.mark.parametrize("robot", [UNI, CAR], ids=["unicycle", "car"])
@pytest.mark.parametrize("field, change", [
    ("clearance", lambda x: x + 0.5),
    ("clearance", lambda x: float("nan")),
    ("margin", lambda x: 1e-9),
    ("margin", lambda x: float("nan")),
    ("state", _bump((0,), 0.2)),
    ("state", _bump((3,), 0.1)),
    ("state", _bump((2,), float("nan"))),
    ("control", _bump((1,), 0.05)),
    ("control", lambda u: np.array([10.0, 0.0])),
    ("next_state", _bump((1,), 1e-3)),
    ("witness", lambda w: (w[0], w[1] + 1)),
    ("witness", lambda w: (99, w[1])),
    ("times", _bump((3,), 1e-3)),
    ("distances", _bump((0, 0, 5), -1e-3)),
    ("distances", _bump((0, 1, 0), float("nan"))),
    ("disk_speed_bounds", _bump((0, 2), -0.5)),
    ("obstacle_speed_bounds", _bump((0, 1), -0.5)),
    ("rest_points", _bump((0, 0), 1e-3)),
    ("rest_distances", _bump((0, 0), 1e-3)),
    ("wall_clearance", lambda x: x + 1.0),
    ("turns", lambda t: t + 2),
    ("cruise_steps", lambda k: True),
    ("substeps", lambda m: m + 1),
    ("world_digest", lambda d: "0" * 64),
    ("notion", lambda n: "passive"),
    ("position_error", lambda e: float("nan")),
    ("robot", lambda r: dataclasses.replace(r, radius=r.radius * 0.5) if isinstance(r, S.Unicycle)
     else S.Bicycle(r.radius * 0.5, r.wheelbase, r.a_max, r.steer_max, r.dt, r.v_max, r.footprint_offsets)),
])
def test_single_field_tampering_is_rejected(robot, field, change):
    c = _cert(robot)
    bad = _tamper(c, field, change)
    with pytest.raises(CertificateRejected):
        proofs.check_certificate(bad, WORLD, robot)
    if field == "robot":       # the certificate's own robot, trusted: still another robot than the claim's numbers
        with pytest.raises(CertificateRejected):
            proofs.check_certificate(bad, WORLD, bad.robot)


@pytest.mark.parametrize("robot", [UNI, CAR], ids=["unicycle", "car"])
def test_other_robot_other_world_and_types(robot):
    c = _cert(robot)
    other = S.Unicycle(0.2, 2.0, 1.5, 0.1, 1.5) if robot is CAR else CAR
    with pytest.raises(CertificateRejected):
        proofs.check_certificate(c, WORLD, other)
    with pytest.raises(CertificateRejected):
        proofs.check_certificate(c, WORLD, S.PointMass(0.3, 2.0, 0.1, 1.5))
    moved = S.WorldModel(WORLD.obstacles[:2], WORLD.workspace)
    with pytest.raises(CertificateRejected):
        proofs.check_certificate(c, moved, robot)
    with pytest.raises(S.InvalidInputError):
        proofs.check_certificate(c, WORLD)                         # the robot must be named
    assert proofs.check_certificate(c, WORLD, trust_certificate_robot=True).ok

    class Sub(BodyCertificate):
        pass
    with pytest.raises(CertificateRejected):
        proofs.check_certificate(Sub(**{f.name: getattr(c, f.name) for f in dataclasses.fields(c)}), WORLD, robot)
    with pytest.raises(CertificateRejected):                   # a list where a tuple of offsets was
        proofs.check_certificate(dataclasses.replace(c, distances=c.distances.astype(object)), WORLD, robot)


def test_a_swapped_control_with_copied_claims_is_rejected():
    """A forger keeps a genuine certificate's numbers and swaps in another control (here: full throttle,
    full lock): the checker recomputes everything from the control and refuses."""
    c = _cert(CAR)
    forged = dataclasses.replace(c, control=np.array([2.0, -0.5]))
    with pytest.raises(CertificateRejected):
        proofs.check_certificate(forged, WORLD, CAR)


def test_at_rest_staying_at_rest_the_proof_is_the_rest_phase_alone():
    for robot in (UNI, CAR):
        c = _cert(robot, state=(0.0, -3.0, 0.3, 0.0), control=(0.0, 0.1))
        assert c.times.shape == (1,) and c.disk_speed_bounds.shape[1] == 0
        v = proofs.check_certificate(c, WORLD, robot)
        assert math.isclose(v.clearance, c.clearance, rel_tol=1e-9, abs_tol=1e-9)


def test_a_claimed_position_error_cannot_widen_the_checks():
    """(Found by review: the certificate's own position_error widened the agreement tolerance.) The
    checker recomputes the engine's bound; a unicycle certificate claiming 1e-3 m, with every
    position-derived claim moved by 0.9 mm, is rejected, and so is the claim alone."""
    c = _cert(UNI)
    with pytest.raises(CertificateRejected, match="position_error"):
        proofs.check_certificate(dataclasses.replace(c, position_error=1e-3), WORLD, UNI)
    shifted = dataclasses.replace(c, position_error=1e-3, next_state=c.next_state + np.array([9e-4, 0, 0, 0]),
                                  distances=c.distances + 9e-4, rest_points=c.rest_points + 9e-4,
                                  rest_distances=c.rest_distances + 9e-4, wall_clearance=c.wall_clearance + 9e-4)
    with pytest.raises(CertificateRejected):
        proofs.check_certificate(shifted, WORLD, UNI)
    car = _cert(CAR)
    with pytest.raises(CertificateRejected, match="position_error"):
        proofs.check_certificate(dataclasses.replace(car, position_error=car.position_error * 2), WORLD, CAR)


def test_empty_rows_are_read_strictly():
    """(Found by review: without obstacles, or with one sample, rows were not read.) Junk in an
    empty row, a margin below the floor or an even number of turns is refused when reading."""
    robot = UNI
    world = S.WorldModel([], WORLD.workspace)
    c = S.certify(S.ICSChecker(robot), [0.0, -3.0, 0.3, 0.0], [0.0, 0.1], world)
    d = c.to_dict()
    assert d["times"] == [0.0] and d["rest_distances"] == [[]]
    for bad in ({**d, "rest_distances": [["junk", None]]}, {**d, "disk_speed_bounds": [["junk", float("nan")]]},
                {**d, "obstacle_speed_bounds": [[]]}, {**d, "distances": [["anything", 1]]},
                {**d, "margin": -5.0}, {**d, "turns": 4}):
        with pytest.raises(S.InvalidInputError):
            BodyCertificate.from_dict(bad)
