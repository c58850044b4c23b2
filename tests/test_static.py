"""Static polygons (docs/contract.md §14, first slice): the geometry against shapely, bad input, the
world model's record and digest, both engines against the reference, dense-simulation soundness with
exact polygon distances, a concave corner cut between samples, a wall at the braking distance, a robot
starting in contact, the kernel theorem with polygons, and the certificates of every model with them."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import proofs
import safety as S
from safety import strategies as sst
from safety.body_certificate import BodyCertificate
from safety.static import MAX_POLYGON_VERTICES

shapely = pytest.importorskip("shapely")
from shapely.geometry import Point, Polygon  # noqa: E402

PM = S.PointMass(0.5, 2.0, 0.1, 3.0)
UNI = S.Unicycle(0.5, 2.0, 1.5, 0.1, 3.0)
CAR = S.Bicycle(0.6, 2.5, 2.0, 0.5, 0.1, 3.0, footprint=(0.0, 1.5))


@settings(max_examples=100, deadline=None)
@given(sst.static_polygons(), st.lists(st.tuples(st.floats(-5, 25), st.floats(-5, 25)), min_size=1, max_size=20))
def test_signed_distance_equals_shapely(poly, pts):
    shp = Polygon(poly.vertices)
    assert shp.is_valid
    sd = poly.signed_distances(np.array(pts))
    for (x, y), d in zip(pts, sd):
        want = shp.exterior.distance(Point(x, y))
        assert abs(abs(d) - want) <= 1e-9
        if want > 1e-9:
            assert (d < 0) == shp.contains(Point(x, y))


@pytest.mark.parametrize("verts, why", [
    ([[0, 0], [2, 2], [2, 0], [0, 1]], "simple"),              # a bow tie with non-zero area
    ([[0, 0], [1, 0], [1, 1], [1, 0], [0, 1]], "simple"),      # a repeated vertex (edge folds back)
    ([[0, 0], [1, 0]], "3 to"),
    ([[0, 0], [1, 0], [2, 0]], "positive area"),
    ([[0, 0], [1, float("nan")], [0, 1]], "finite"),
    ([[0, 0], [1, "0"], [0, 1]], "real numbers"),
    ([[0, 0], [1e5, 0], [0, 1]], "magnitude"),
])
def test_bad_polygons_are_refused(verts, why):
    with pytest.raises(S.InvalidInputError) as e:
        S.StaticPolygon(verts)
    assert why in str(e.value)


def test_too_many_vertices_and_bad_records():
    n = MAX_POLYGON_VERTICES + 1
    circle = [[10 * math.cos(2 * math.pi * k / n), 10 * math.sin(2 * math.pi * k / n)] for k in range(n)]
    with pytest.raises(S.InvalidInputError):
        S.StaticPolygon(circle)
    with pytest.raises(S.InvalidInputError):
        S.WorldModel.from_dict({"obstacles": [], "workspace": None, "statics": [{"kind": "polygon"}]})
    with pytest.raises(S.InvalidInputError):
        S.WorldModel.from_dict({"obstacles": [], "workspace": None, "statics": "no"})


def test_world_record_and_digest():
    poly = S.StaticPolygon([[0, 0], [2, 0], [2, 2], [1, 1], [0, 2]])
    lin = S.LinearPrediction((5, 5), (1, 0), 0.5)
    w = S.WorldModel([lin, poly], S.Workspace(-10, -10, 10, 10))
    assert w.obstacles == (lin,) and w.statics == (poly,)
    back = S.WorldModel.from_dict(w.to_dict())
    assert back.statics == w.statics and back.digest() == w.digest() == w._digest_generic()
    plain = S.WorldModel([lin], S.Workspace(-10, -10, 10, 10))
    assert "statics" not in plain.to_dict() and plain.digest() != w.digest()
    moved = S.WorldModel([lin, S.StaticPolygon([[0, 0], [2, 0], [2, 2], [1, 1.0001], [0, 2]])], w.workspace)
    assert moved.digest() != w.digest()
    assert w.shifted(1.0).statics == (poly,)


@settings(max_examples=120, deadline=None)
@given(st.sampled_from([PM, UNI, CAR]), sst.worlds(max_obstacles=2, max_polygons=3), st.sampled_from(["ics", "passive"]),
       st.data())
def test_fast_equals_reference_with_polygons(robot, world, notion, data):
    fam = S.BrakingManeuvers(8, 3) if robot is PM else S.TurningBrakes(5, 3)
    fast = S.ICSChecker(robot, fam, notion=notion)
    ref = proofs.ReferenceChecker(robot, fam, notion=notion)
    s = data.draw(sst.states(robot, world))
    m = data.draw(st.sampled_from(fam.maneuvers))
    cf, cr = fast.maneuver_clearance(s, m, world), ref.maneuver_clearance(s, m, world)
    # the fast clearance is exact or a lower bound already above the margin (its broad phase)
    assert cf <= cr + 1e-7 * (1 + abs(cr)) or math.isinf(cr)
    assert (cf > fast.margin) == (cr > fast.margin) or abs(cr - fast.margin) < 1e-6
    u = data.draw(sst.controls(robot))
    tf, tr = fast.transition_clearance(s, u, world), ref.transition_clearance(s, u, world)
    assert tf <= tr + 1e-7 * (1 + abs(tr)) or math.isinf(tr)
    assert (tf > fast.margin) == (tr > fast.margin) or abs(tr - fast.margin) < 1e-6
    a, b = fast.check(s, world), ref.check(s, world)
    if a.is_ics != b.is_ics:
        near = min(abs(ref.maneuver_clearance(s, mm, world) - fast.margin) for mm in fam.maneuvers)
        assert near < 1e-6


def _dense_positions(robot, fam, s, maneuver, T, n=4000):
    """The robot's disk centres at n + 1 times on [0, T] along the maneuver (the models' own flows,
    checked against CasADi elsewhere), shape (n + 1, D, 2)."""
    times = np.linspace(0.0, T, n + 1)
    if robot is PM:
        return fam.positions(robot, s, maneuver, times)[:, None, :]
    plan = fam.plan(robot, s)
    i = fam.index(maneuver)
    k = int(plan.n_periods[i])
    per = np.minimum((times // robot.dt).astype(int), k)
    st_ = plan.starts[per, i]
    u = np.zeros((len(times), 2))
    if k:
        u = np.where((per < k)[:, None], plan.controls[np.minimum(per, k - 1), i], 0.0)
    tau = np.where(per < k, times - per * robot.dt, 0.0)
    X, Y, TH, _ = robot.advance(st_[:, 0], st_[:, 1], st_[:, 2], st_[:, 3], u[:, 0], u[:, 1], tau)
    return robot.footprint(X, Y, TH)


@settings(max_examples=80, deadline=None)
@given(st.sampled_from([PM, UNI, CAR]), sst.worlds(max_obstacles=0, max_polygons=4, walls=False), st.data())
def test_every_witness_clears_the_polygons_in_dense_simulation(robot, world, data):
    fam = S.BrakingManeuvers(8, 3) if robot is PM else S.TurningBrakes(5, 3)
    chk = S.ICSChecker(robot, fam)
    s = data.draw(sst.states(robot, world))
    v = chk.check(s, world)
    if v.is_ics or not world.statics:
        return
    shp = [Polygon(p.vertices) for p in world.statics]
    T = 12.0
    pos = _dense_positions(robot, fam, s, v.witness, T)
    worst = min(p.distance(Point(x, y)) - (1e9 if p.contains(Point(x, y)) else 0.0)
                for p in shp for q in pos[::10] for x, y in q)
    # exact polygon distances on a dense grid, the rest phase included (T covers every stop here)
    assert worst >= robot.radius - 1e-6


def test_a_concave_corner_cut_between_samples_is_not_certified():
    """A thin spike whose tip enters the straight path by 1 mm midway between two samples: every sample
    clears it, the path does not. The straight brake from (0, 0) at 3 m/s along x is refused; with the
    tip 6 cm lower it is certified."""
    fam = S.BrakingManeuvers(1, 0)
    chk = S.ICSChecker(PM, fam)
    s = [0.0, 0.0, 3.0, 0.0]
    h = PM.dt / 4
    x_mid = 3.0 * 2.5 * h - 0.5 * 2.0 * (2.5 * h) ** 2            # the centre midway between samples 2 and 3
    for dip, certified in ((0.001, False), (-0.06, True)):
        tip_y = -(PM.radius - dip)                                # the tip's depth under the path
        spike = S.StaticPolygon([[x_mid - 0.01, -3.0], [x_mid + 0.01, -3.0], [x_mid, tip_y]])
        world = S.WorldModel([spike])
        samples = fam.positions(PM, s, (0, 0), np.arange(0, 5) * h)
        assert np.all(spike.signed_distances(samples) > PM.radius)          # every sample clears
        assert (chk.maneuver_clearance(s, (0, 0), world) > chk.margin) == certified
        assert (proofs.ReferenceChecker(PM, fam).maneuver_clearance(s, (0, 0), world) > chk.margin) == certified


@pytest.mark.parametrize("robot", [PM, UNI, CAR], ids=["point", "unicycle", "car"])
def test_a_wall_exactly_at_the_braking_distance(robot):
    """Braking straight from 2 m/s at 2 m/s^2 stops after 1 m; a wall polygon touching the stopped
    disk is a collision (touching counts), 5 cm further it is clear."""
    s = [0.0, 0.0, 2.0, 0.0] if robot is PM else [0.0, 0.0, 0.0, 2.0]
    fam = S.BrakingManeuvers(1, 0) if robot is PM else S.TurningBrakes(1, 0)
    reach = 1.0 + robot.radius + (max(robot.offsets) if robot is not PM else 0.0)
    for gap, safe in ((0.0, False), (0.05, True)):
        x = reach + gap
        wall = S.StaticPolygon([[x, -5], [x + 1, -5], [x + 1, 5], [x, 5]])
        v = S.ICSChecker(robot, fam).check(s, S.WorldModel([wall]))
        assert v.is_ics != safe


@pytest.mark.parametrize("robot", [PM, UNI, CAR], ids=["point", "unicycle", "car"])
def test_a_robot_starting_in_contact_is_ics(robot):
    box = S.StaticPolygon([[0.2, -1], [3, -1], [3, 1], [0.2, 1]])      # the robot's disk at the origin overlaps it
    s = [0.0, 0.0, 0.0, 0.0]
    for notion in ("ics", "passive"):
        assert S.ICSChecker(robot, notion=notion).check(s, S.WorldModel([box])).is_ics
        assert S.ICSChecker(robot, notion=notion).transition_clearance(s, [0.0, 0.0], S.WorldModel([box])) < 0


@settings(max_examples=60, deadline=None)
@given(st.sampled_from([PM, UNI]), sst.worlds(max_obstacles=2, max_polygons=3, kinds=("linear",)), st.data())
def test_kernel_theorem_with_polygons(robot, world, data):
    fam = S.BrakingManeuvers(8, 3) if robot is PM else S.TurningBrakes(5, 3)
    chk = S.ICSChecker(robot, fam)
    s = data.draw(sst.states(robot, world))
    v = chk.check(s, world)
    if v.is_ics:
        return
    if robot is PM:
        plan = fam.plan(robot, s)
        u = plan.controls[0, fam.index(v.witness)] if plan.n_periods[fam.index(v.witness)] else np.zeros(2)
    else:
        u = fam.first_control(robot, s, v.witness)
    assert chk.transition_clearance(s, u, world) > chk.margin
    assert not chk.check(robot.step(s, u), world, hint=fam.tail(v.witness), at_period=1).is_ics


def test_point_mass_certificates_with_polygons_are_checked_independently():
    """The point mass's certificate records the centre's signed distance to the polygons at every
    sample; proofs.check_certificate recomputes them with its own polygon distances. Tampering with one,
    dropping them, or checking against another map is rejected."""
    import dataclasses
    poly = S.StaticPolygon([[5, -1], [6, -1], [6, 1], [5, 1]])
    world = S.WorldModel([poly, S.LinearPrediction((0.0, 6.0), (0.0, -0.5), 0.3)], S.Workspace(-10, -10, 10, 10))
    chk = S.ICSChecker(PM)
    cert = S.certify(chk, [0.0, 0.0, 2.0, 0.0], [0.0, 0.0], world)
    assert cert.ok and cert.static_distances is not None and len(cert.static_distances) == len(cert.times)
    v = proofs.check_certificate(cert, world, PM)
    assert v.clearance > chk.margin and np.allclose(v.static_distances, cert.static_distances)
    proofs.check_certificate(S.Certificate.from_json(cert.to_json()), world, PM)
    bumped = cert.static_distances.copy()
    bumped[3] += 0.01
    for bad in (dataclasses.replace(cert, static_distances=bumped), dataclasses.replace(cert, static_distances=None)):
        with pytest.raises(proofs.CertificateRejected):
            proofs.check_certificate(bad, world, PM)
    moved = S.WorldModel([S.StaticPolygon([[5, -1], [6, -1], [6, 1], [4.9, 1]]), world.obstacles[0]], world.workspace)
    with pytest.raises(proofs.CertificateRejected):
        proofs.check_certificate(cert, moved, PM)
    # the robot already overlapping the polygon: refused
    assert not S.certify(chk, [4.7, 0.0, 0.0, 0.0], [0.0, 0.0], world).ok
    # a certificate made without the polygons is not one for the map (its digest, and its fields)
    plain = S.certify(chk, [0.0, 0.0, 2.0, 0.0], [0.0, 0.0], S.WorldModel([world.obstacles[0]], world.workspace))
    with pytest.raises(proofs.CertificateRejected):
        proofs.check_certificate(plain, world, PM)


@pytest.mark.parametrize("robot", [UNI, CAR], ids=["unicycle", "car"])
def test_heading_model_certificates_with_polygons_are_checked_independently(robot):
    """The unicycle's and the car's certificates record every disk's signed distance to the polygons at
    every sample (the last: the resting disks); the checker recomputes them from its own flows and
    polygon distances. Tampering with one, dropping them, claiming them without polygons, or checking
    against another map is rejected; a control that brakes into a wall is refused."""
    import dataclasses
    poly = S.StaticPolygon([[6, -1], [7, -1], [7, 1], [6, 1]])
    world = S.WorldModel([poly, S.LinearPrediction((0.0, 6.0), (0.0, -0.5), 0.3)], S.Workspace(-10, -10, 10, 10))
    chk = S.ICSChecker(robot, S.TurningBrakes(5, 3))
    cert = S.certify(chk, [0.0, 0.0, 0.0, 2.0], [0.0, 0.0], world)
    assert cert.ok and cert.static_distances.shape == (len(robot.offsets), len(cert.times))
    v = proofs.check_certificate(cert, world, robot)
    assert v.clearance > chk.margin
    assert np.allclose(v.static_distances, cert.static_distances, atol=1e-7)
    again = BodyCertificate.from_json(cert.to_json())
    assert np.array_equal(again.static_distances, cert.static_distances)
    proofs.check_certificate(again, world, robot)
    bumped = cert.static_distances.copy()
    bumped[0, 2] += 0.01
    for bad in (dataclasses.replace(cert, static_distances=bumped), dataclasses.replace(cert, static_distances=None),
                dataclasses.replace(cert, static_distances=cert.static_distances[:, :-1]),
                dataclasses.replace(cert, static_distances=np.where(cert.static_distances > 3, np.nan,
                                                                      cert.static_distances))):
        with pytest.raises(proofs.CertificateRejected):
            proofs.check_certificate(bad, world, robot)
    d = cert.to_dict()
    d["static_distances"] = [[str(x) for x in row] for row in d["static_distances"]]
    with pytest.raises(S.InvalidInputError):
        BodyCertificate.from_dict(d)
    moved = S.WorldModel([S.StaticPolygon([[6, -1], [7, -1], [7, 1], [5.9, 1]]), world.obstacles[0]], world.workspace)
    with pytest.raises(proofs.CertificateRejected):
        proofs.check_certificate(cert, moved, robot)
    bare = S.WorldModel([world.obstacles[0]], world.workspace)
    forged = dataclasses.replace(S.certify(chk, [0.0, 0.0, 0.0, 2.0], [0.0, 0.0], bare), static_distances=cert.static_distances)
    with pytest.raises(proofs.CertificateRejected, match="without static polygons"):
        proofs.check_certificate(forged, bare, robot)
    # the checker's own T15 bound decides: the same certificate with a margin above its clearance fails
    alone = S.WorldModel([poly])
    c2 = S.certify(chk, [0.0, 0.0, 0.0, 2.0], [0.0, 0.0], alone)
    with pytest.raises(proofs.CertificateRejected, match="static polygons"):
        proofs.check_certificate(dataclasses.replace(c2, margin=c2.clearance + 0.05, clearance=c2.clearance + 0.06),
                                 alone, robot)
    # 4 m/s straight at the wall 6 m ahead (minus the footprint): every control brakes too late
    near = S.WorldModel([S.StaticPolygon([[4.0 + max(robot.offsets), -3], [5, -3], [5, 3], [4.0 + max(robot.offsets), 3]])])
    assert not S.certify(chk, [0.0, 0.0, 0.0, 4.0], [0.0, 0.0], near).ok


@settings(max_examples=25, deadline=None, derandomize=True)
@given(st.sampled_from([UNI, CAR]), sst.worlds(max_obstacles=1, max_polygons=3, kinds=("linear",)), st.data())
def test_heading_model_filter_with_polygons_returns_checked_certificates(robot, world, data):
    chk = S.ICSChecker(robot, S.TurningBrakes(3, 2))
    s = data.draw(sst.states(robot, world))
    res = S.SafetyFilter(chk).filter(s, data.draw(sst.controls(robot)), world)
    if res.certificate is not None:
        proofs.check_certificate(res.certificate, world, robot)


@settings(max_examples=40, deadline=None)
@given(sst.worlds(max_obstacles=2, max_polygons=3, kinds=("linear",)), st.data())
def test_point_mass_filter_with_polygons_returns_checked_certificates(world, data):
    chk = S.ICSChecker(PM, S.BrakingManeuvers(8, 3))
    s = data.draw(sst.states(PM, world))
    res = S.SafetyFilter(chk, rings=2, directions=8).filter(s, data.draw(sst.controls(PM)), world)
    if res.certificate is not None:
        proofs.check_certificate(res.certificate, world, PM)


def test_schemes_avoid_a_wall():
    from schemes import ICSAvoid, NLVO, TVDW
    wall = S.StaticPolygon([[5.0, -5], [6, -5], [6, 5], [5.0, 5]])
    world = S.WorldModel([wall], S.Workspace(-10, -10, 10, 10))
    for robot, s in ((PM, [0.0, 0.0, 3.0, 0.0]), (UNI, [0.0, 0.0, 0.0, 3.0])):
        for sc in (ICSAvoid(robot), TVDW(robot), NLVO(robot)):
            d = sc.decide(s, [8.0, 0.0], world)
            if sc.name != "NLVO":
                assert d.admissible and d.clearance > 0, sc.name


def test_a_polygon_cannot_change_after_it_is_checked():
    """(Found by an adversarial read: reassigning ``vertices`` left the engine, the digest and the
    certificate checker on different polygons.)"""
    p = S.StaticPolygon([[0, 0], [1, 0], [0, 1]])
    with pytest.raises(AttributeError):
        p.vertices = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 2.0]])
    with pytest.raises(ValueError):
        p.vertices[0, 0] = 5.0


@settings(max_examples=150, deadline=None, derandomize=True)
@given(st.sampled_from([PM, UNI, CAR]), sst.worlds(max_obstacles=3, max_polygons=4), st.sampled_from(["ics", "passive"]),
       st.data())
def test_compiled_engines_with_polygons_equal_the_vectorised_ones(robot, world, notion, data):
    """The compiled engines take the polygons (the point mass: a whole-period test, then interval
    bounds; the heading models: every disk's interval bounds, then the resting disks; T15): their
    verdicts, their latest-failure ranking, and ICS-AVOID's, TVDW's and NLVO's decisions are the
    vectorised engines'."""
    fam = S.BrakingManeuvers(8, 3) if robot is PM else S.TurningBrakes(5, 3)
    fast, plain = S.ICSChecker(robot, fam, notion=notion), S.ICSChecker(robot, fam, notion=notion, compiled=False)
    s = data.draw(sst.states(robot, world))
    a, b = fast.check(s, world), plain.check(s, world)
    if a.is_ics != b.is_ics:
        ref = proofs.ReferenceChecker(robot, fam, notion=notion)
        assert min(abs(ref.maneuver_clearance(s, m, world) - fast.margin) for m in fam.maneuvers) < 1e-6
        return
    if not a.is_ics:
        assert plain.maneuver_clearance(s, a.witness, world) > plain.margin
    controls = np.array([data.draw(sst.controls(robot)) for _ in range(3)])
    assert fast.latest_collision(s, controls, world) == plain.latest_collision(s, controls, world)
    import schemes
    goal = data.draw(st.tuples(st.floats(0, 20), st.floats(0, 20)))
    for make in (lambda c: schemes.ICSAvoid(robot, fam, compiled=c, notion=notion),
                 lambda c: schemes.TVDW(robot, compiled=c), lambda c: schemes.NLVO(robot, t_horizon=3.0, compiled=c)):
        d1, d2 = make(True).decide(s, goal, world), make(False).decide(s, goal, world)
        assert d1.admissible == d2.admissible and np.array_equal(d1.control, d2.control)


@pytest.mark.parametrize("robot", [PM, UNI, CAR], ids=["point", "unicycle", "car"])
def test_a_robot_at_rest_in_contact_with_a_polygon_is_ics_compiled_too(robot):
    box = S.StaticPolygon([[0.2, -1], [3, -1], [3, 1], [0.2, 1]])
    back = -1.0 - (max(robot.offsets) if robot is not PM else 0.0)
    for compiled in (True, False):
        chk = S.ICSChecker(robot, compiled=compiled)
        assert chk.check([0.0, 0.0, 0.0, 0.0], S.WorldModel([box])).is_ics
        assert not chk.check([back, 0.0, 0.0, 0.0], S.WorldModel([box])).is_ics


def test_the_certificate_checker_counts_polygon_edges_before_any_work():
    """Found by an attack: the size gate counted predictions only, so a polygon-only world let a forged
    certificate of ~13,000 samples make the checker compute every sample's distance to 10,000 edges
    (minutes) before comparing a claim. The gate now counts samples x edges and refuses at once."""
    import dataclasses
    import time
    from proofs.reference import Path, _maneuver_path
    polys = [S.StaticPolygon([[300 + 5 * (i % 20) + math.cos(2 * math.pi * k / 100),
                               300 + 5 * (i // 20) + math.sin(2 * math.pi * k / 100)] for k in range(100)])
             for i in range(100)]
    world = S.WorldModel(polys)
    robot = S.PointMass(0.5, 2.0, 0.1, None)
    tmpl = S.certify(S.ICSChecker(robot), [0.0, 0.0, 1.0, 0.0], [0.0, 0.0], world)
    m, k = 64, 100
    first = Path(robot, (0.0, 0.0, 0.0, 0.0))
    first.push(0.0, 0.0)
    tail, _ = _maneuver_path(robot, S.BrakingManeuvers(1, k), first.end, 0, k)
    P = len(first.periods) + len(tail.periods)
    G = P * m + 1
    times = np.array([p * robot.dt + i * robot.dt / m for p in range(P) for i in range(m)] + [P * robot.dt])
    cert = dataclasses.replace(tmpl, directions=1, swerve_steps=k, substeps=m, state=np.zeros(4), control=np.zeros(2),
                               next_state=np.array(first.end), witness=(0, k), times=times,
                               robot_speed_bounds=np.full(G - 1, 1e3), obstacle_speed_bounds=np.zeros((0, G - 1)),
                               distances=np.zeros((0, G)), rest_point=np.array(tail.end[:2]),
                               rest_distances=np.zeros(0), wall_clearance=math.inf, static_distances=np.zeros(G),
                               clearance=1.0)
    t0 = time.perf_counter()
    with pytest.raises(proofs.CertificateRejected, match="polygon edges"):
        proofs.check_certificate(cert, world, robot)
    assert time.perf_counter() - t0 < 5.0          # refused by the gate (it took ~100 s before)
    with pytest.raises(S.InvalidInputError, match="vertices in all"):
        S.WorldModel([polys[0]] * 2001)                        # 200,100 vertices


@pytest.mark.parametrize("robot", [PM, UNI, CAR], ids=["point", "unicycle", "car"])
def test_a_margin_above_a_metre_with_a_far_polygon(robot):
    """Found by an attack: the vectorised engines capped the polygons' distances at r + 1 m without the
    margin, so with a margin of 2 m every state was ICS however far the polygon (140 m here), and the
    compiled transition clearance at rest read 1.0 for 140.9. Both engines and the reference agree now."""
    far = S.WorldModel([S.StaticPolygon([[140, -1], [141, -1], [141, 1], [140, 1]])])
    fam = S.BrakingManeuvers(8, 3) if robot is PM else S.TurningBrakes(5, 3)
    s = [0.0, 0.0, 1.0, 0.0] if robot is PM else [0.0, 0.0, 0.0, 1.0]
    ref = proofs.ReferenceChecker(robot, fam, margin=2.0)
    assert not ref.check(s, far).is_ics
    for compiled in (True, False):
        chk = S.ICSChecker(robot, fam, margin=2.0, compiled=compiled)
        assert not chk.check(s, far).is_ics
        assert not chk.check([0.0, 0.0, 0.0, 0.0], far).is_ics
        assert chk.transition_clearance([0.0, 0.0, 0.0, 0.0], [0.0, 0.0], far) > 100.0
    assert S.certify(S.ICSChecker(robot, fam, margin=2.0), s, [0.0, 0.0], far).ok


def test_overlapping_polygons_give_the_least_signed_distance():
    """Found by an attack: inside one polygon (a negative best value) the broad phase skipped an
    overlapping polygon whose box holds the point, so the value was not the least one (-0.0024 for
    -0.883); verdicts were unaffected, clearances were not lower bounds of the reference's."""
    from safety.static import signed_distances, statics_clearance
    a = S.StaticPolygon([[0, 0], [4, 0], [4, 4], [0, 4]])
    b = S.StaticPolygon([[1, 1], [3, 1], [3, 3], [1, 3]])
    pts = np.array([[3.99, 2.0], [2.0, 2.0], [1.2, 2.9], [5.0, 5.0]])
    for order in ((a, b), (b, a)):
        want = np.minimum(signed_distances(pts, *a.edges), signed_distances(pts, *b.edges))
        for pad in (None, 0.5, 3.0):
            got = statics_clearance(order, pts, pad)
            assert np.array_equal(got, want if pad is None else np.minimum(want, pad))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-20, 20), st.floats(-20, 20), st.floats(0.05, 6.0), st.floats(0.05, 6.0)),
                min_size=1, max_size=40),
       st.lists(st.tuples(st.floats(-30, 30), st.floats(-30, 30)), min_size=1, max_size=30),
       st.sampled_from([0.01, 0.3, 1.0, 4.0, 50.0]))
def test_the_grid_broad_phase_is_exact_below_its_pad_and_writes_nothing(boxes, pts, pad):
    """The index's cells (many polygons, each listed in every cell its box meets, most in several):
    below ``pad`` the least signed distance over the polygons exactly, ``pad`` elsewhere - each polygon
    looked at once, in the first cell of the square that lists it - and the index is read-only and
    unchanged by queries (world models and threads share it: a query that wrote scratch into it, as
    a visit counter did, let one thread skip a polygon another had marked)."""
    from safety.static import StaticIndex, signed_distances
    polys = tuple(S.StaticPolygon([[x, y], [x + w, y], [x + w, y + h], [x, y + h]]) for x, y, w, h in boxes)
    index = StaticIndex(polys)
    arrays = [x for x in index.arrays if isinstance(x, np.ndarray)]
    assert arrays and all(not x.flags.writeable for x in arrays)
    before = [x.copy() for x in arrays]
    P = np.array(pts, float)
    want = np.min([signed_distances(P, *p.edges) for p in polys], axis=0)
    for _ in range(2):
        assert np.array_equal(index.query(P, pad), np.minimum(want, pad))
        assert np.array_equal(index.query(P), want)
    assert all(np.array_equal(x, y) for x, y in zip(arrays, before))
