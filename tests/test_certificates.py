"""docs/contract.md §8: certificates round-trip through JSON and every false claim is rejected."""

import dataclasses
import json

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import safety as S
from proofs import CertificateRejected, ReferenceChecker, check_certificate
from safety import strategies as sst

ROBOT = S.PointMass(0.5, 3.0, 0.1, 5.0)
CHECK = S.ICSChecker(ROBOT)
WORLD = S.WorldModel([S.LinearPrediction([8.0, 5.0], [-1.0, 0.0], 1.0),
                      S.SampledPrediction([0, 1, 2], [[2, 9], [3, 8], [3, 7]], 0.8),
                      S.PeriodicPrediction([[12, 2], [16, 2], [16, 8]], 2.0, 1.0)],
                     S.Workspace(0, 0, 20, 12))
STATE = np.array([5.0, 5.0, 1.5, 0.5])
CONTROL = np.array([0.5, -1.0])


@pytest.fixture(scope="module")
def cert():
    c = S.certify(CHECK, STATE, CONTROL, WORLD)
    assert isinstance(c, S.Certificate), c
    return c


def test_certificate_is_accepted_and_self_checks(cert):
    check_certificate(cert, WORLD, ROBOT)
    cert.check(WORLD, robot=ROBOT)
    assert cert.clearance > cert.margin


def test_json_round_trip_is_exact(cert):
    text = cert.to_json()
    back = S.Certificate.from_json(text)
    assert back.to_json() == text
    for f in dataclasses.fields(cert):
        a, b = getattr(cert, f.name), getattr(back, f.name)
        if isinstance(a, np.ndarray):
            assert a.dtype == b.dtype and np.array_equal(a, b)
        else:
            assert a == b
    check_certificate(back, WORLD, ROBOT)
    json.loads(text)  # standard JSON (no NaN / Infinity tokens)


def _tampered(cert, path, value):
    d = json.loads(cert.to_json())
    node = d
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value(node[path[-1]]) if callable(value) else value
    return S.Certificate.from_dict(d)


TAMPERINGS = [
    (("state", 0), lambda x: x + 0.01),
    (("state", 3), lambda x: x - 0.2),
    (("control", 0), lambda x: x + 0.01),
    (("control",), [4.0, 0.0]),
    (("next_state", 1), lambda x: x + 1e-6),
    (("witness",), lambda w: [(w[0] + 1) % 16, max(w[1], 1)]),
    (("witness",), lambda w: [w[0], min(w[1] + 1, 10)] if w[1] < 10 else [w[0], 0]),
    (("witness",), [3, 11]),
    (("margin",), -1.0),
    (("margin",), lambda m: 1e3),
    (("clearance",), lambda c: c + 0.5),
    (("robot", "radius"), lambda r: r + 5.0),
    (("robot", "a_max"), lambda a: a * 0.5),
    (("robot", "dt"), lambda d: d * 1.1),
    (("robot", "v_max"), 0.1),
    (("substeps",), 1),
    (("distances", 0, 3), lambda x: x + 0.5),
    (("distances", 2, 0), lambda x: x - 1e-3),
    (("obstacle_speed_bounds", 0, 5), 0.0),
    (("robot_speed_bounds", 2), 0.0),
    (("rest_distances", 1), lambda x: x + 100.0),
    (("rest_point", 0), lambda x: x + 0.1),
    (("wall_clearance",), lambda x: x + 100.0),
    (("times", 3), lambda x: x + 1e-3),
    (("world_digest",), "0" * 64),
]


@pytest.mark.parametrize("path,value", TAMPERINGS, ids=[".".join(map(str, p)) for p, _ in TAMPERINGS])
def test_tampered_certificate_is_rejected(cert, path, value):
    bad = _tampered(cert, path, value)
    with pytest.raises(CertificateRejected):
        check_certificate(bad, WORLD, ROBOT)


def test_certificate_for_another_world_or_robot_is_rejected(cert):
    other = S.WorldModel(WORLD.obstacles[:2], WORLD.workspace)
    with pytest.raises(CertificateRejected, match="digest"):
        check_certificate(cert, other, ROBOT)
    with pytest.raises(CertificateRejected, match="robot"):
        check_certificate(cert, WORLD, robot=S.PointMass(0.6, 3.0, 0.1, 5.0))


def test_refusals_say_why():
    assert S.certify(CHECK, STATE, [3.5, 0.0], WORLD).reason == "control_bound"
    assert S.certify(CHECK, [5, 5, 4.9, 0], [3.0, 0.0], WORLD).reason == "speed_bound"
    hit = S.WorldModel([S.LinearPrediction([5.2, 5.0], [0.0, 0.0], 1.0)])
    assert S.certify(CHECK, STATE, CONTROL, hit).reason == "transition_collides"
    wall = S.WorldModel([], S.Workspace(0, 0, 5.5 + 0.8, 10))
    r = S.certify(CHECK, [5.0, 5.0, 3.0, 0.0], [3.0, 0.0], wall)
    assert r.reason == "next_state_ics" and not r.ok


@settings(max_examples=60)
@given(sst.robots(), sst.worlds(max_speed=8.0), st.data())
def test_every_certificate_is_accepted_and_a_stronger_claim_is_not(robot, world, data):
    checker = S.ICSChecker(robot)
    s = data.draw(sst.states(robot, world))
    u = data.draw(sst.controls(robot))
    c = S.certify(checker, s, u, world)
    if not c.ok:
        return
    check_certificate(c, world, robot=robot)
    # the claim is at least the reference's bound of the same path with global speed bounds when
    # the robot moves (per-interval bounds are tighter, never looser); claiming more is false
    ref = ReferenceChecker(robot, checker.maneuvers)
    if not (s[2] == 0.0 and s[3] == 0.0):
        global_bound = min(ref.transition_clearance(s, u, world),
                           ref.maneuver_clearance(c.next_state, c.witness, world.shifted(robot.dt)))
        assert c.clearance >= global_bound - 1e-9
    if c.clearance == float("inf"):  # an empty, unbounded world: no claim can be stronger
        return
    lie = dataclasses.replace(c, clearance=c.clearance + data.draw(st.floats(1e-6, 10.0)))
    with pytest.raises(CertificateRejected):
        check_certificate(lie, world, robot)


@given(sst.worlds(max_obstacles=5))
def test_the_digest_is_the_canonical_form_written_fast(world):
    """WorldModel.digest writes the built-in kinds' bytes directly; they must be exactly the
    generic canonical encoder's (the definition), before and after a JSON round trip."""
    assert world.digest() == world._digest_generic()
    again = S.WorldModel.from_dict(json.loads(json.dumps(world.to_dict())))
    assert again.digest() == world.digest()


@given(st.one_of(sst.worlds(max_obstacles=6), sst.worlds(max_obstacles=6, growth=(0.0, 1.0), uncapped=True)))
def test_the_compiled_digest_bytes_are_each_predictions_canonical_form(world):
    """Without growth keys, a model of the built-in kinds has its digest's bytes written in one
    compiled pass from its motion arrays; they must be exactly the generic encoder's, obstacle by
    obstacle (with growth keys the pass is not taken)."""
    from safety.world import _canonical, _motion_bytes, _raw
    fast = _motion_bytes(world)
    plain = all(o.growth == 0.0 and o.max_radius is None for o in world.obstacles)
    assert (fast is not None) == plain
    if fast is not None:
        want: list = []
        for o in world.obstacles:
            _canonical(_raw(o), want)
        assert fast.tobytes() == b"".join(want)


def test_the_digest_binds_every_number_and_shape():
    """One ulp of one sample, a sign of zero, one more sample, another kind with the same numbers or
    the same obstacles in another order: each gives another digest (the compiled bytes included)."""
    t = np.arange(12) * 0.1
    xy = np.stack([np.linspace(0.0, 3.0, 12), np.zeros(12)], axis=1)
    base = [S.SampledPrediction(t, xy, 0.5), S.LinearPrediction([1.0, 2.0], [0.0, 0.5], 0.4),
            S.PeriodicPrediction([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0]], speed=1.0, radius=0.3)]
    ref = S.WorldModel(base).digest()
    assert ref == S.WorldModel(base)._digest_generic()
    bumped = xy.copy()
    bumped[7, 0] = np.nextafter(bumped[7, 0], np.inf)
    signed = xy.copy()
    signed[0, 1] = -0.0
    longer = (np.arange(13) * 0.1, np.vstack([xy, [[3.5, 0.0]]]))
    others = [[S.SampledPrediction(t, bumped, 0.5)] + base[1:], [S.SampledPrediction(t, signed, 0.5)] + base[1:],
              [S.SampledPrediction(*longer, 0.5)] + base[1:], base[::-1],
              [base[0], S.LinearPrediction([1.0, 2.0], [0.0, 0.5], np.nextafter(0.4, 1.0)), base[2]],
              [base[0], base[1], S.PeriodicPrediction([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0]], 1.0, 0.3, phase=1e-9)],
              [base[0], S.SampledPrediction([0.0], [[1.0, 2.0]], 0.4, tail_velocity=[0.0, 0.5]), base[2]]]
    digests = {S.WorldModel(o).digest() for o in others}
    assert ref not in digests and len(digests) == len(others)
    for o in others:
        w = S.WorldModel(o)
        assert w.digest() == w._digest_generic()


def _fields_identical(a, b):
    """The field of ``a`` and ``b`` (certificates) that differs, bit for bit, or None."""
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            if x is None or y is None or x.shape != y.shape or x.dtype != y.dtype or not np.array_equal(x, y) \
                    or x.flags.writeable or y.flags.writeable:
                return f.name
        elif type(x) is not type(y) or (x != y and not (x != x and y != y)):
            return f.name
    return None


@settings(max_examples=150, deadline=None)
@given(sst.robots(), sst.worlds(max_speed=8.0, growth=(0.0, 1.0)) | sst.worlds(max_speed=8.0, walls=True)
       | sst.worlds(max_obstacles=0) | sst.worlds(max_obstacles=3, max_polygons=2), st.sampled_from(["ics", "passive"]),
       st.booleans(), st.data())
def test_the_compiled_certificate_is_the_numpy_one_bit_for_bit(robot, world, notion, resting, data):
    """build_certificate's compiled path (safety._kernel.cert_path, cert_bounds) gives every field of
    the numpy builder's certificate bit for bit - path samples, speed bounds, distances, the least
    bound, walls, rest distances, the clearance - for any witness, also a robot at rest staying
    at rest with the brake (one sample) and a world without obstacles; every array read-only; and
    check_certificate accepts it whenever it is issued."""
    from safety.certify import _build_certificate_numpy, build_certificate
    chk = S.ICSChecker(robot, notion=notion)
    s = np.array(data.draw(sst.states(robot, world)), float)
    if resting:
        s[2:] = 0.0
        u = np.zeros(2) if data.draw(st.booleans()) else np.array(data.draw(sst.controls(robot)), float)
    else:
        u = np.array(data.draw(sst.controls(robot)), float)
    mv = data.draw(st.sampled_from(chk.maneuvers.maneuvers))
    fast = build_certificate(chk, s, u, tuple(mv), world)
    slow = _build_certificate_numpy(chk, s, u, tuple(mv), world)
    assert _fields_identical(fast, slow) is None, _fields_identical(fast, slow)
    c = S.certify(chk, s, u, world)
    if c.ok:
        check_certificate(c, world, robot, notion=notion)
