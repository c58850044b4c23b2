"""Honest futures (docs/contract.md §12): uncertain (growing) predictions and the passive notion,
in both engines, the reference checker, certificates and the independent checker."""

import json

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import safety as S
from proofs import CertificateRejected, ReferenceChecker, check_certificate
from safety import strategies as sst
from tests.closed_loop import witness_control

ROBOT = S.PointMass(0.3, 2.0, 0.1, 1.5)
REST_ONLY = S.BrakingManeuvers(1, 0)      # E(s) = {brake}: from rest, "stay at rest forever"


def _engines(robot, fam=None, notion="ics"):
    return (S.ICSChecker(robot, fam, notion=notion), S.ICSChecker(robot, fam, notion=notion, compiled=False),
            ReferenceChecker(robot, fam, notion=notion))


# ---------------------------------------------------------------- the growth law
def test_growth_law_shift_and_serialisation():
    o = S.LinearPrediction([1, 2], [0.5, 0], 0.3, growth=0.5, max_radius=1.0)
    assert o.radius_at(0.0) == 0.3 and o.radius_at(0.4) == pytest.approx(0.5) and o.radius_at(9.0) == 1.0
    assert o.rest_radius == 1.0
    sh = o.shifted(1.0)
    assert sh.radius == pytest.approx(0.8) and sh.growth == 0.5 and sh.max_radius == 1.0
    for t in (0.0, 0.3, 5.0):       # time-consistent: r'(t) = r(t + dt)
        assert sh.radius_at(t) == pytest.approx(o.radius_at(t + 1.0))
    w = S.WorldModel([o, S.SampledPrediction([0, 1], [[0, 0], [1, 0]], 0.3, growth=0.2),
                      S.PeriodicPrediction([[0, 0], [3, 0], [3, 3]], 1.0, 0.3, growth=0.1, max_radius=2.0),
                      S.LinearPrediction([5, 5], [0, 0], 0.5)])
    back = S.WorldModel.from_dict(json.loads(json.dumps(w.to_dict())))
    assert back.digest() == w.digest() == w._digest_generic()
    assert [(b.growth, b.max_radius) for b in back.obstacles] == [(o.growth, o.max_radius) for o in w.obstacles]
    assert "growth" not in w.obstacles[3].to_dict()      # a certain prediction's record is unchanged
    other = S.WorldModel([S.LinearPrediction([1, 2], [0.5, 0], 0.3, growth=0.5, max_radius=1.01)] + list(w.obstacles[1:]))
    assert other.digest() != w.digest()                  # the digest binds the growth law


@pytest.mark.parametrize("call,field", [
    (lambda: S.LinearPrediction([0, 0], [0, 0], 0.5, growth=-1.0), "prediction.growth"),
    (lambda: S.LinearPrediction([0, 0], [0, 0], 0.5, growth=0.1, max_radius=0.4), "prediction.max_radius"),
    (lambda: S.LinearPrediction([0, 0], [0, 0], 0.5, growth=float("nan")), "prediction.growth"),
    (lambda: S.SampledPrediction([0, 1], [[0, 0], [1, 0]], 0.5, growth=True), "prediction.growth"),
    (lambda: S.PeriodicPrediction([[0, 0], [1, 0]], 1.0, 0.5, growth=0.1, max_radius="2"), "prediction.max_radius"),
    (lambda: S.ICSChecker(ROBOT, notion="safe"), "notion"),
    (lambda: ReferenceChecker(ROBOT, notion="ICS"), "notion"),
])
def test_bad_growth_or_notion_is_refused(call, field):
    with pytest.raises(S.InvalidInputError) as e:
        call()
    assert e.value.field == field


def test_uncapped_growth_under_ics_says_why_nothing_can_be_certified():
    world = S.WorldModel([S.LinearPrediction([50, 50], [0, 0], 0.3, growth=0.1)])
    for checker in (S.ICSChecker(ROBOT), S.ICSChecker(ROBOT, compiled=False)):
        with pytest.raises(S.InvalidInputError, match="max_radius") as e:
            checker.check([0, 0, 0, 0], world)
        assert "passive" in str(e.value)
    with pytest.raises(S.InvalidInputError, match="max_radius"):
        ReferenceChecker(ROBOT).check([0, 0, 0, 0], world)
    # the passive notion certifies what it can: far from the person, moving is safe
    for checker in _engines(ROBOT, notion="passive"):
        assert not checker.check([0, 0, 1.0, 0], world).is_ics
    # ICS-AVOID's compiled scan refuses it too, whatever it scans - also when nothing is usable -
    # and, as check does, names a state out of the valid range first
    scan = S.ICSChecker(ROBOT)
    for controls in ([[0.0, 0.0], [1.0, 0.0]], [[1e6, 0.0]]):
        with pytest.raises(S.InvalidInputError, match="max_radius"):
            scan.first_admissible(np.array([0.0, 0.0, 0.0, 0.0]), np.array(controls), world)
    for call in (lambda: scan.check([0, 0, 1e3, 0], world),
                 lambda: scan.first_admissible(np.array([0.0, 0.0, 1e3, 0.0]), np.zeros((1, 2)), world)):
        with pytest.raises(S.InvalidInputError, match="state"):
            call()


# ---------------------------------------------------------------- closed-form worlds
@pytest.mark.parametrize("gap,want_ics", [(0.01, False), (-0.01, True)])
def test_a_growing_disk_reaches_a_resting_robot_only_after_its_cap(gap, want_ics):
    """A static person 2 m away whose disk grows at 1 m/s up to a cap: resting forever is safe iff
    the distance exceeds r_A + cap (the disk takes ~1.7 s to get there - long after any sample
    window a sampled check would look at)."""
    cap = 2.0 - ROBOT.radius - gap
    world = S.WorldModel([S.LinearPrediction([2.0, 0.0], [0, 0], 0.3, growth=1.0, max_radius=cap)])
    for checker in _engines(ROBOT, REST_ONLY):
        assert checker.check([0, 0, 0, 0], world).is_ics is want_ics
    for checker in _engines(ROBOT, REST_ONLY, notion="passive"):   # at rest: passively safe always
        assert not checker.check([0, 0, 0, 0], world).is_ics


def test_a_passive_witness_whose_only_contact_comes_after_the_stop():
    """Braking from 1 m/s stops at x = 0.25 m at t = 0.5 s; an obstacle reaches that point at t ~ 3 s:
    under the ICS notion the brake collides (at rest), under the passive notion it is safe."""
    world = S.WorldModel([S.LinearPrediction([0.25, 6.0], [0.0, -2.0], 0.5)])
    state = [0.0, 0.0, 1.0, 0.0]
    fam = S.BrakingManeuvers(1, 0)
    for checker in _engines(ROBOT, fam):
        assert checker.check(state, world).is_ics
    for checker in _engines(ROBOT, fam, notion="passive"):
        v = checker.check(state, world)
        assert not v.is_ics and v.witness == (0, 0)


# ---------------------------------------------------------------- properties
@settings(max_examples=150)
@given(sst.robots(), sst.worlds(max_speed=6.0, growth=(0.05, 1.0), uncapped=True), st.sampled_from(["ics", "passive"]),
       st.data())
def test_fast_engines_equal_the_reference_with_growth(robot, world, notion, data):
    if notion == "ics" and any(o.growth > 0 and o.max_radius is None for o in world.obstacles):
        notion = "passive"
    fam = S.BrakingManeuvers(data.draw(st.integers(1, 12)), data.draw(st.integers(0, 6)))
    fast, vec, ref = _engines(robot, fam, notion)
    s = data.draw(sst.states(robot, world))
    want = ref.check(s, world)
    for engine in (fast, vec):
        got = engine.check(s, world)
        assert got.is_ics == want.is_ics
        if not got.is_ics:
            assert ref.maneuver_clearance(s, got.witness, world) > ref.margin
            assert got.clearance <= ref.maneuver_clearance(s, got.witness, world) + 1e-9
    at = data.draw(st.integers(1, 3))          # a later start is the shifted model, growth included
    assert fast.check(s, world, at_period=at).is_ics == ref.check(s, world, t0=at * robot.dt).is_ics


def _dense_clearance(robot, fam, state, maneuver, world, notion, horizon=60.0):
    """min over dense times of |p(t) - b(t)| - r_A - r(t): the moving phase, and (ics) a long rest."""
    plan = fam.plan(robot, state)
    i = fam.index(maneuver)
    t_stop = int(plan.n_periods[i]) * robot.dt
    if notion == "passive" and t_stop == 0.0:
        return np.inf           # at rest from the start: nothing that happens is the robot's
    ts = np.linspace(0.0, t_stop, max(2, int(t_stop / robot.dt) * 400 + 1))
    if notion == "ics":
        ts = np.concatenate([ts, np.linspace(t_stop, t_stop + horizon, 60001)])
    P = fam.positions(robot, state, maneuver, ts)
    best = np.inf
    for o in world.obstacles:
        r = np.array([o.radius_at(t) for t in ts])
        best = min(best, float((np.hypot(*(P - o.positions(ts)).T) - robot.radius - r).min()))
    return best


@settings(max_examples=60)
@given(sst.robots(), sst.worlds(max_speed=5.0, growth=(0.05, 1.0), uncapped=True, walls=False),
       st.sampled_from(["ics", "passive"]), st.data())
def test_every_witness_clears_the_growing_disks_in_dense_simulation(robot, world, notion, data):
    if notion == "ics" and any(o.growth > 0 and o.max_radius is None for o in world.obstacles):
        notion = "passive"
    checker = S.ICSChecker(robot, notion=notion)
    s = data.draw(sst.states(robot, world))
    v = checker.check(s, world)
    if v.is_ics:
        return
    assert _dense_clearance(robot, checker.maneuvers, s, v.witness, world, notion) > 0.0


@settings(max_examples=100)
@given(sst.robots(), sst.worlds(max_speed=6.0, growth=(0.0, 1.0)), st.data())
def test_passive_ics_is_inside_ics(robot, world, data):
    """p-ICS_E ⊆ ICS_E: whatever the ICS notion certifies, the passive notion certifies too."""
    s = data.draw(sst.states(robot, world))
    if not S.ICSChecker(robot).check(s, world).is_ics:
        assert not S.ICSChecker(robot, notion="passive").check(s, world).is_ics
        assert not ReferenceChecker(robot, notion="passive").check(s, world).is_ics


@settings(max_examples=120)
@given(sst.robots(), sst.worlds(max_speed=6.0, growth=(0.0, 1.0), uncapped=True), st.sampled_from(["ics", "passive"]),
       st.data())
def test_kernel_theorem_for_both_notions_with_growth(robot, world, notion, data):
    """T6 for either notion (T11): the first control of the witness is admissible, and the next state
    is certified at model time dt and under the shifted model (growth carried to r(dt))."""
    if notion == "ics" and any(o.growth > 0 and o.max_radius is None for o in world.obstacles):
        notion = "passive"
    checker = S.ICSChecker(robot, notion=notion)
    ref = ReferenceChecker(robot, notion=notion)
    s = data.draw(sst.states(robot, world))
    v = checker.check(s, world)
    if v.is_ics:
        return
    u = witness_control(checker, s, v.witness)
    got = checker.first_admissible(s, u[None, :], world)
    assert got is not None and got[0] == 0
    s1 = robot.step(s, u)
    assert not checker.check(s1, world, at_period=1).is_ics
    assert not ref.check(s1, world, t0=robot.dt).is_ics
    if v.clearance > checker.margin + 1e-7:
        assert not checker.check(s1, world.shifted(robot.dt)).is_ics
    cert = S.certify(checker, s, u, world)
    assert cert.ok and cert.notion == notion
    check_certificate(S.Certificate.from_json(cert.to_json()), world, robot, notion=notion)


# ---------------------------------------------------------------- certificates
def test_certificates_record_their_notion_and_the_checker_refuses_the_other():
    world = S.WorldModel([S.LinearPrediction([0.25, 6.0], [0.0, -2.0], 0.5, growth=0.2, max_radius=1.0)])
    passive = S.ICSChecker(ROBOT, S.BrakingManeuvers(1, 0), notion="passive")
    cert = S.certify(passive, [0, 0, 1.0, 0], [-2.0, 0.0], world)
    assert cert.ok and cert.notion == "passive"
    check_certificate(cert, world, ROBOT, notion="passive")
    with pytest.raises(CertificateRejected, match="notion"):
        check_certificate(cert, world, ROBOT)                 # the ICS notion was asked for
    d = json.loads(cert.to_json())
    d["notion"] = "ics"                                       # relabelled: the rest phase collides
    with pytest.raises(CertificateRejected):
        check_certificate(S.Certificate.from_dict(d), world, ROBOT)
    d["notion"] = "safe"
    with pytest.raises(S.InvalidInputError, match="notion"):
        S.Certificate.from_dict(d)


def test_a_certificate_for_a_growing_world_is_not_a_certificate_for_a_slower_growth():
    far = S.WorldModel([S.LinearPrediction([3.0, 0.0], [0, 0], 0.3, growth=0.5, max_radius=2.0)])
    cert = S.certify(S.ICSChecker(ROBOT), [0, 0, 0.5, 0], [0, 0], far)
    assert cert.ok
    check_certificate(cert, far, ROBOT)
    grown = S.WorldModel([S.LinearPrediction([3.0, 0.0], [0, 0], 0.3, growth=0.5, max_radius=2.9)])
    with pytest.raises(CertificateRejected, match="digest"):
        check_certificate(cert, grown, ROBOT)


def test_the_checker_itself_accounts_for_growth():
    """A certificate computed as if the disk did not grow (its digest patched to the growing world)
    must be rejected by the independent checker's own numbers."""
    import dataclasses
    still = S.WorldModel([S.LinearPrediction([1.6, 0.0], [0, 0], 0.3)])
    growing = S.WorldModel([S.LinearPrediction([1.6, 0.0], [0, 0], 0.3, growth=1.0, max_radius=1.5)])
    cert = S.certify(S.ICSChecker(ROBOT), [0, 0, 0.5, 0], [-1.0, 0], still)
    assert cert.ok
    forged = dataclasses.replace(cert, world_digest=growing.digest())
    with pytest.raises(CertificateRejected):
        check_certificate(forged, growing, ROBOT)


@settings(max_examples=60)
@given(sst.robots(), sst.worlds(max_speed=5.0, growth=(0.0, 1.0), walls=False, kinds=("linear", "sampled")),
       st.sampled_from(["ics", "passive"]), st.data())
def test_containment_form_of_the_kernel_theorem(robot, world, notion, data):
    """T12: when the model at the next period is contained in the previous one (every disk, at every
    time, inside the old one: here a centre offset |delta| with smaller radius, growth and cap), the
    tail of the witness stays collision-free against it - checked by dense simulation."""
    checker = S.ICSChecker(robot, notion=notion)
    s = data.draw(sst.states(robot, world))
    v = checker.check(s, world)
    if v.is_ics:
        return
    u = witness_control(checker, s, v.witness)
    s1 = robot.step(s, u)
    shifted = world.shifted(robot.dt)
    inner = []
    for o in shifted.obstacles:
        shrink = data.draw(st.floats(0.0, 0.9)) * o.radius
        ang = data.draw(st.floats(0.0, 2 * np.pi))
        delta = shrink * np.array([np.cos(ang), np.sin(ang)])
        d = o.to_dict()
        if d["kind"] == "linear":
            d["position"] = (np.array(d["position"]) + delta).tolist()
        else:
            d["positions"] = (np.array(d["positions"]) + delta).tolist()
        d["radius"] = o.radius - shrink
        if o.growth > 0:
            d["growth"] = o.growth * data.draw(st.floats(0.0, 1.0))
            d["max_radius"] = max(d["radius"], o.max_radius - shrink)
        inner.append(S.prediction_from_dict(d))
    contained = S.WorldModel(inner, shifted.workspace)
    for t in np.linspace(0.0, 30.0, 61):      # the containment itself
        for a, b in zip(contained.obstacles, shifted.obstacles):
            assert np.hypot(*(a.position(t) - b.position(t))) + a.radius_at(t) <= b.radius_at(t) + 1e-9
    tail = checker.maneuvers.tail(v.witness)
    assert _dense_clearance(robot, checker.maneuvers, s1, tail, contained, notion) > 0.0


@settings(max_examples=30)
@given(sst.robots(v_max=(2.0, 5.0), allow_no_cap=False),
       sst.worlds(max_obstacles=4, max_speed=3.0, kinds=("linear", "periodic"), walls=True, radius=(0.3, 0.8)),
       st.sampled_from(["ics", "passive"]), st.floats(0.05, 0.5), st.data())
def test_closed_loop_under_contained_models_never_collides(robot, truth, notion, growth, data):
    """ICS-AVOID (either notion) driven by models that are the truth with growing disks, rebuilt each
    period (so each model is contained in the previous one shifted: same centres, a smaller radius):
    by T12 no collision for the ICS notion, and none while moving for the passive one - counted
    exactly against the true motion."""
    from benchmarks.simulate import period_contacts
    from schemes import ICSAvoid

    def model(world):
        return S.WorldModel([sst.uncertain(o, growth, o.radius + 0.5 if notion == "ics" else None)
                             for o in world.obstacles], world.workspace)

    scheme = ICSAvoid(robot, notion=notion)
    s = data.draw(sst.non_ics_states(scheme.checker, model(truth)))
    goal = np.array(data.draw(st.tuples(st.floats(2.0, 18.0), st.floats(2.0, 18.0))))
    for _ in range(80):
        dec = scheme.decide(s, goal, model(truth))
        u = np.asarray(dec.control, float)
        hits, wall = period_contacts(s, u, robot.dt, robot.radius, truth)
        moving = bool(np.any(s[2:]) or np.any(u))
        if notion == "ics" or moving:
            assert dec.admissible, "the kernel theorem under containment: always an admissible control"
            assert not hits.any() and not wall
        s = robot.step(s, u)
        truth = truth.shifted(robot.dt)


def test_schemes_that_do_not_rest_take_uncapped_growth():
    """TVDW looks only up to its braking stop and the transition/plan bounds have no rest phase: an
    uncapped growing disk is fine for them (only a check that rests forever must refuse it)."""
    from schemes import TVDW
    world = S.WorldModel([S.LinearPrediction([4.0, 0.0], [-0.5, 0.0], 0.3, growth=0.5)])
    d = TVDW(ROBOT).decide([0.0, 0.0, 0.5, 0.0], [8.0, 0.0], world)
    assert d.control.shape == (2,)
    assert S.ICSChecker(ROBOT).transition_clearance([0, 0, 0.5, 0], [0, 0], world) > 0


def test_the_compiled_decisions_refuse_states_outside_the_valid_range_as_check_does():
    from schemes import TVDW, ICSAvoid
    slow = S.PointMass(0.5, a_max=0.01, dt=0.01, v_max=5.0)          # braking from 1 m/s: 10,000 periods
    world = S.WorldModel([S.LinearPrediction([50.0, 0.0], [0.0, 0.0], 0.5)])
    for call in (lambda: S.ICSChecker(slow).check([0, 0, 1, 0], world),
                 lambda: ICSAvoid(slow).decide([0, 0, 1, 0], [10, 0], world),
                 lambda: ICSAvoid(slow, compiled=False).decide([0, 0, 1, 0], [10, 0], world),
                 lambda: TVDW(slow).decide([0, 0, 1, 0], [10, 0], world)):
        with pytest.raises(S.InvalidInputError, match="state"):
            call()
