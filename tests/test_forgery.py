"""The certificate checker fails closed (docs/contract.md §8, §11): forged certificates - NaN
fields, a margin the forger picks, another robot, absurd sizes, loose types - are rejected, and a
fuzz of mutated certificates is accepted only when a dense simulation confirms the claim."""

import copy
import dataclasses
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import safety as S
from proofs import CertificateRejected, ReferenceChecker, check_certificate
from proofs.reference import Path, _maneuver_path

from tests.truth import true_clearance

ROBOT = S.PointMass(0.5, 3.0, 0.1, 5.0)
CHECK = S.ICSChecker(ROBOT)
BOX = S.Workspace(-20, -20, 20, 20)


def _forged(state, control, witness, world, robot=ROBOT, **numbers):
    """A certificate whose times, next state and shapes are right for ``control`` then ``witness``
    from ``state`` in ``world``, and whose numbers are ``numbers`` (default NaN everywhere)."""
    fam = S.BrakingManeuvers()
    first = Path(robot, tuple(state))
    first.push(*control)
    tail, _ = _maneuver_path(robot, fam, first.end, witness[0], witness[1])
    m = 4
    P = len(first.periods) + len(tail.periods)
    G = P * m + 1
    times = np.array([p * robot.dt + i * robot.dt / m for p in range(P) for i in range(m)] + [P * robot.dt])
    N = len(world.obstacles)
    nan = math.nan
    fields = dict(robot=robot, directions=16, swerve_steps=10, substeps=m, notion="ics", margin=1e-6,
                  state=np.array(state, float), control=np.array(control, float), next_state=np.array(first.end),
                  witness=tuple(witness), world_digest=world.digest(), times=times,
                  robot_speed_bounds=np.full(G - 1, nan), obstacle_speed_bounds=np.full((N, G - 1), nan),
                  distances=np.full((N, G), nan), rest_point=np.array(tail.end[:2]),
                  rest_distances=np.full(N, nan), wall_clearance=nan, clearance=1.0)
    fields.update(numbers)
    return S.Certificate(**fields)


# ---------------------------------------------------------------- 1. NaN forgery
ICS_WORLD = S.WorldModel([S.LinearPrediction([2, 0], [0, 0], 1.0)], BOX)
ICS_STATE = (0.0, 0.0, 4.0, 0.0)          # brakes into the obstacle: a true ICS


def test_the_reproducer_state_is_a_true_ics():
    assert CHECK.check(ICS_STATE, ICS_WORLD).is_ics
    assert ReferenceChecker(ROBOT).check(ICS_STATE, ICS_WORLD).is_ics


def test_nan_certificate_object_is_rejected():
    forged = _forged(ICS_STATE, (-3.0, 0.0), (0, 0), ICS_WORLD)
    with pytest.raises(CertificateRejected):
        check_certificate(forged, ICS_WORLD, ROBOT)


@pytest.mark.parametrize("spelling", ["NaN", '"nan"', "null", "Infinity", "-Infinity", '"inf"'])
def test_nan_certificate_json_is_refused(spelling):
    forged = _forged(ICS_STATE, (-3.0, 0.0), (0, 0), ICS_WORLD)
    d = forged.to_dict()
    text = json.dumps(d, allow_nan=True).replace("NaN", spelling)
    with pytest.raises(S.InvalidInputError):
        cert = S.Certificate.from_json(text)
        check_certificate(cert, ICS_WORLD, ROBOT)   # never reached: parsing refuses it


@pytest.mark.parametrize("field", ["robot_speed_bounds", "obstacle_speed_bounds", "distances", "rest_distances",
                                   "wall_clearance", "clearance", "margin"])
def test_one_nan_field_in_an_honest_certificate_is_rejected(field):
    world = S.WorldModel([S.LinearPrediction([8, 0], [0, 0], 1.0)], BOX)
    honest = S.certify(CHECK, (0, 0, 1, 0), (0, 0), world)
    assert honest.ok
    check_certificate(honest, world, ROBOT)
    value = getattr(honest, field)
    bad = np.full_like(value, np.nan) if isinstance(value, np.ndarray) else math.nan
    with pytest.raises(CertificateRejected):
        check_certificate(dataclasses.replace(honest, **{field: bad}), world, ROBOT)


# ---------------------------------------------------------------- 2. the forger picks the margin
def test_a_margin_below_the_floor_and_an_overlap_within_tolerance_are_rejected():
    # a robot at rest overlapping a static obstacle by 1.5e-9 m
    d = ROBOT.radius + 1.0 - 1.5e-9
    world = S.WorldModel([S.LinearPrediction([d, 0], [0, 0], 1.0)], BOX)
    assert CHECK.check((0, 0, 0, 0), world).is_ics
    for margin, claim in ((0.0, 1e-10), (1e-6, 2e-6), (1e-3, 1.0)):
        forged = _forged((0, 0, 0, 0), (0, 0), (0, 0), world, margin=margin, clearance=claim,
                         robot_speed_bounds=np.zeros(0), obstacle_speed_bounds=np.zeros((1, 0)),
                         distances=np.array([[d]]), rest_distances=np.array([d]), wall_clearance=10.0,
                         times=np.array([0.0]))
        with pytest.raises(CertificateRejected):
            check_certificate(forged, world, ROBOT)


def test_the_checker_uses_its_own_distances_not_the_claimed_ones():
    """A claim within the agreement tolerance cannot move the verdict: the bound uses recomputed numbers."""
    world = S.WorldModel([S.LinearPrediction([8, 0], [0, 0], 1.0)], BOX)
    honest = S.certify(CHECK, (0, 0, 1, 0), (0, 0), world)
    assert honest.ok
    nudged = dataclasses.replace(honest, distances=honest.distances + 0.5e-9 * np.maximum(1, honest.distances),
                                 clearance=honest.clearance)
    check_certificate(nudged, world, ROBOT)      # tolerated as a report, but ...
    lie = dataclasses.replace(nudged, clearance=honest.clearance + 1e-7)
    with pytest.raises(CertificateRejected):     # ... the claim is confirmed by recomputed numbers only
        check_certificate(lie, world, ROBOT)


# ---------------------------------------------------------------- 3. whose robot
def test_checking_needs_the_robot():
    world = S.WorldModel([S.LinearPrediction([8, 0], [0, 0], 1.0)], BOX)
    honest = S.certify(CHECK, (0, 0, 1, 0), (0, 0), world)
    with pytest.raises(S.InvalidInputError, match="robot"):
        check_certificate(honest, world)
    check_certificate(honest, world, trust_certificate_robot=True)    # the explicit opt-in
    tiny = S.PointMass(1e-9, 3.0, 0.1, 5.0)
    other = S.certify(S.ICSChecker(tiny), (0, 0, 1, 0), (0, 0), world)
    with pytest.raises(CertificateRejected, match="robot"):
        check_certificate(other, world, ROBOT)
    with pytest.raises(S.InvalidInputError):
        check_certificate(honest, world, trust_certificate_robot="yes")   # only True opts in


# ---------------------------------------------------------------- 4. magnitudes
def test_large_magnitudes_are_refused_not_misjudged():
    with pytest.raises(S.InvalidInputError, match="prediction.position"):
        S.LinearPrediction([-60191522229.91693, -79855999471.83315], [0.601915222287191, 0.7985599947273602], 1.0)
    for X in (1e5, 1e153, 1e300):
        with pytest.raises(S.InvalidInputError, match="prediction"):
            S.SampledPrediction([0, 1], [[X, 0], [-X, 0]], 1.0, tail_velocity=[0, 0])
    with pytest.raises(S.InvalidInputError, match="state"):
        CHECK.check([1e11, 0, 0, 0], S.WorldModel([]))
    with pytest.raises(S.InvalidInputError, match="prediction.velocity"):
        S.LinearPrediction([0, 0], [1e3, 0], 1.0)
    with pytest.raises(S.InvalidInputError, match="workspace"):
        S.Workspace(-1e6, 0, 1, 1)
    with pytest.raises(S.InvalidInputError, match="state"):     # maneuvers of ~1e6 periods
        S.ICSChecker(S.PointMass(0.5, 1e-3, 0.01)).check([0, 0, 50, 0], S.WorldModel([]))


def test_the_edge_of_the_valid_range_still_agrees_with_the_reference():
    """At the largest coordinates accepted, both engines and the reference give the same verdicts on
    states bisected to the ICS boundary (the rounding there is far below the margin)."""
    ref = ReferenceChecker(ROBOT)
    X = S.limits.MAX_COORDINATE - 50.0
    world = S.WorldModel([S.LinearPrediction([X + 6.0, X], [-2.0, 0.3], 1.0),
                          S.SampledPrediction([0, 1, 2], [[X - 4, X + 3], [X - 3, X + 2], [X - 3, X + 1]], 0.8)])
    lo, hi = 0.0, 5.0    # speed along +x from (X, X): safe at 0, ICS at 5
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if ref.check((X, X, mid, 0.0), world).is_ics:
            hi = mid
        else:
            lo = mid
    for v in np.linspace(lo - 1e-6, hi + 1e-6, 9):
        s = (X, X, float(v), 0.0)
        want = ref.check(s, world).is_ics
        assert CHECK.check(s, world).is_ics == want
        assert S.ICSChecker(ROBOT, compiled=False).check(s, world).is_ics == want


# ---------------------------------------------------------------- 8. robustness of the readers
def _honest():
    world = S.WorldModel([S.LinearPrediction([8, 0], [-0.5, 0], 1.0)], BOX)
    c = S.certify(CHECK, (0, 0, 1, 0), (0.5, 0), world)
    assert c.ok
    return c, world


@pytest.mark.parametrize("field,value", [
    ("state", np.array(1.0)), ("state", np.zeros((2, 2))), ("distances", np.zeros(3)), ("times", np.array(0.0)),
    ("control", ["1", "0"]), ("state", [True, 0, 1, 0]), ("margin", True), ("margin", "1e-6"),
    ("clearance", 10 ** 400), ("substeps", 4.0), ("witness", (1.5, 2)), ("witness", (0,)), ("robot", "robot"),
    ("obstacle_speed_bounds", np.zeros(5)), ("distances", np.zeros((1, 10 ** 6))), ("world_digest", None),
])
def test_malformed_certificate_objects_are_rejected(field, value):
    c, world = _honest()
    with pytest.raises(CertificateRejected):
        check_certificate(dataclasses.replace(c, **{field: value}), world, ROBOT)


@pytest.mark.parametrize("text", [
    '{"format": "ics-certificate/2", "margin": ' + "1" * 400 + "}",
    "[" * 100000 + "]" * 100000,
    '{"format": "ics-certificate/2"}',
    "null", "3", '"text"',
])
def test_malformed_certificate_json_gets_a_clear_error(text):
    with pytest.raises(S.InvalidInputError):
        S.Certificate.from_json(text)


def test_every_record_field_is_parsed_strictly():
    c, world = _honest()
    good = c.to_dict()
    S.Certificate.from_dict(copy.deepcopy(good))
    bad_values = {"substeps": [4.0, True, "4"], "directions": [10 ** 9, -1], "margin": [None, "0.1", [1e-6]],
                  "state": [[0, 0, 1], [[0, 0, 1, 0]], None, "0 0 1 0"], "witness": [[0, 0, 0], "00"],
                  "clearance": ["nan", "Infinity", None], "times": [[], "t"], "world_digest": ["x" * 64, 3],
                  "robot": [{"radius": 0.5}, None], "distances": [[[0.0]]]}
    for key, values in bad_values.items():
        for v in values:
            d = copy.deepcopy(good)
            d[key] = v
            with pytest.raises(S.InvalidInputError):
                S.Certificate.from_dict(d)
    d = copy.deepcopy(good)
    d["extra"] = 1
    with pytest.raises(S.InvalidInputError, match="unknown"):
        S.Certificate.from_dict(d)


# ---------------------------------------------------------------- the fuzz
WORLD = S.WorldModel([S.LinearPrediction([6.0, 1.0], [-1.0, 0.0], 1.0),
                      S.SampledPrediction([0, 1, 2], [[2, 7], [3, 6], [3, 5]], 0.8),
                      S.PeriodicPrediction([[10, 2], [14, 2], [14, 8]], 2.0, 1.0)],
                     S.Workspace(-5, -5, 20, 12))


def _dense_clearance(robot, cert, world):
    """An independent estimate of the true clearance of "control, then witness": the transition
    sampled densely, the witness by the dense-and-polished ground truth of tests/truth.py."""
    s, u = np.array(cert.state, float), np.array(cert.control, float)
    ts = np.linspace(0.0, robot.dt, 401)
    P = s[None, :2] + s[None, 2:] * ts[:, None] + 0.5 * u[None, :] * ts[:, None] ** 2
    best = np.inf
    for o in world.obstacles:
        best = min(best, float((np.hypot(*(P - o.positions(ts)).T) - robot.radius - o.radius).min()))
    ws = world.workspace
    if ws is not None:
        best = min(best, float(min((P[:, 0] - ws.xmin).min(), (P[:, 1] - ws.ymin).min(), (ws.xmax - P[:, 0]).min(),
                                   (ws.ymax - P[:, 1]).min())) - robot.radius)
    s1 = robot.step(s, u)
    return min(best, true_clearance(robot, S.BrakingManeuvers(), s1, cert.witness, world.shifted(robot.dt)))


NASTY = [math.nan, math.inf, -math.inf, None, "nan", "1.0", True, 10 ** 400, [], [[1.0]], 0.0, -1.0, 1e300]


@st.composite
def _mutations(draw):
    """A list of (key path, new value) edits of a certificate record."""
    keys = ["margin", "clearance", "wall_clearance", "state", "control", "next_state", "witness", "times",
            "robot_speed_bounds", "obstacle_speed_bounds", "distances", "rest_point", "rest_distances", "substeps",
            "directions", "swerve_steps", "robot"]
    edits = []
    for _ in range(draw(st.integers(1, 3))):
        key = draw(st.sampled_from(keys))
        how = draw(st.sampled_from(["nasty", "nudge", "scale"]))
        edits.append((key, how, draw(st.sampled_from(NASTY)), draw(st.sampled_from([1e-12, 1e-9, 1e-6, 1e-3, 0.1, 1.0])),
                      draw(st.booleans()), draw(st.integers(0, 10 ** 6))))
    return edits


def _apply(d, edit):
    key, how, nasty, delta, sign, where = edit
    node = d[key]
    delta = delta if sign else -delta
    if isinstance(node, dict):                       # the robot record
        f = sorted(node)[where % len(node)]
        node[f] = nasty if how == "nasty" else (node[f] + delta if isinstance(node[f], float) else nasty)
        return
    if how == "nasty":
        if isinstance(node, list) and node and where % 2:
            flat = node
            while isinstance(flat[where % len(flat)], list) and flat[where % len(flat)]:
                flat = flat[where % len(flat)]
            flat[where % len(flat)] = nasty
        else:
            d[key] = nasty
        return
    if isinstance(node, list):
        flat = node
        while flat and isinstance(flat[where % len(flat)], list):
            flat = flat[where % len(flat)]
        if flat and isinstance(flat[where % len(flat)], float):
            i = where % len(flat)
            flat[i] = flat[i] + delta if how == "nudge" else flat[i] * (1 + delta)
    elif isinstance(node, bool) or node is None:
        d[key] = nasty
    elif isinstance(node, (int, float)):
        try:
            d[key] = node + delta if how == "nudge" else node * (1 + delta)
        except OverflowError:                        # a huge integer planted by an earlier edit
            d[key] = nasty


@settings(max_examples=300)
@given(st.sampled_from([(0.0, 0.0, 1.0, 0.5), (1.0, 4.0, 0.0, -1.0), (3.0, -1.0, 2.0, 1.0), (0.0, 0.0, 0.0, 0.0)]),
       st.sampled_from([(0.0, 0.0), (1.0, 0.5), (-2.0, 1.0), (0.0, -3.0)]), _mutations(), st.booleans())
def test_fuzz_mutated_certificates_are_accepted_only_when_true(state, control, edits, as_json):
    honest = S.certify(CHECK, state, control, WORLD)
    if not honest.ok:
        return
    d = honest.to_dict()
    for e in edits:
        _apply(d, e)
    try:
        if as_json:
            cert = S.Certificate.from_json(json.dumps(d, allow_nan=True, default=str))
        else:
            cert = S.Certificate.from_dict(d)
    except S.InvalidInputError:
        return                                   # refused while parsing: closed
    except Exception as e:                       # anything else is a defect of the reader
        raise AssertionError(f"the reader raised {type(e).__name__}: {e}")
    # also the object route: the same fields with any value at all, straight into the checker
    try:
        check_certificate(cert, WORLD, ROBOT)
    except CertificateRejected:
        return
    true = _dense_clearance(ROBOT, cert, WORLD)
    assert true > 0.0, f"accepted a colliding certificate (true clearance {true})"
    assert cert.clearance <= true + 1e-6, f"accepted clearance {cert.clearance} above the true {true}"


@settings(max_examples=200)
@given(st.sampled_from(["robot_speed_bounds", "obstacle_speed_bounds", "distances", "rest_distances", "times",
                        "state", "control", "next_state", "rest_point"]),
       st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300]), st.integers(0, 10 ** 6))
def test_fuzz_objects_with_non_finite_entries_are_rejected(field, value, where):
    c, world = _honest()
    arr = np.array(getattr(c, field), dtype=float)
    if arr.size == 0:
        return
    flat = arr.reshape(-1)
    flat[where % flat.size] = value
    bad = dataclasses.replace(c, **{field: arr})
    if field in ("robot_speed_bounds", "obstacle_speed_bounds") and value in (math.inf, 1e300):
        with pytest.raises(CertificateRejected):     # a huge Lipschitz constant: the bound fails
            check_certificate(bad, world, ROBOT)
        return
    with pytest.raises(CertificateRejected):
        check_certificate(bad, world, ROBOT)


@settings(max_examples=80)
@given(st.floats(-9_950.0, 9_930.0), st.floats(-9_950.0, 9_930.0), st.data())
def test_engines_agree_with_the_reference_anywhere_in_the_valid_range(x0, y0, data):
    """T9 as a property: worlds and states placed anywhere in the valid range (up to its edge) get the
    same verdicts from both engines and the reference; and one step outside it is refused."""
    from safety import strategies as sst
    region = (x0, y0, x0 + 20.0, y0 + 20.0)
    robot = data.draw(sst.robots())
    world = data.draw(sst.worlds(region=region, max_speed=6.0))
    s = data.draw(sst.states(robot, world, region=region))
    want = ReferenceChecker(robot).check(s, world).is_ics
    assert S.ICSChecker(robot).check(s, world).is_ics == want
    assert S.ICSChecker(robot, compiled=False).check(s, world).is_ics == want
    far = data.draw(st.floats(1.0001, 1e6)) * S.limits.MAX_COORDINATE
    with pytest.raises(S.InvalidInputError):
        S.ICSChecker(robot).check([far, s[1], s[2], s[3]], world)
    with pytest.raises(S.InvalidInputError):
        S.LinearPrediction([far, 0.0], [0.0, 0.0], 1.0)
