"""The indoor scenario (docs/contract.md §14): the shipped ROS map is what the code draws and reads
back exactly; people's routes stay in free space (exact, and against shapely); the point mass's
exact contact detector against polygons (against dense simulation); the compiled signed distances
against their numpy definition; the CLI end to end; ICS-AVOID's closed loop among walls and people."""

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import safety as S
from benchmarks import indoor
from benchmarks.__main__ import main
from benchmarks.runner import make_scheme
from benchmarks.simulate import period_contacts, simulate, static_contact
from safety import strategies as sst
from safety.static import signed_distances, statics_clearance

shapely = pytest.importorskip("shapely")
from shapely.geometry import LineString, Point, Polygon  # noqa: E402


def test_the_shipped_map_files_are_exactly_what_the_code_draws(tmp_path):
    pgm, yml = indoor.write_office(tmp_path)
    assert pgm.read_bytes() == (indoor.MAP_DIR / "office.pgm").read_bytes()
    assert yml.read_text() == (indoor.MAP_DIR / "office.yaml").read_text()


def test_the_map_reads_back_exactly_the_drawn_cells():
    occ = indoor.draw_office()
    m = indoor.office_map()
    assert np.array_equal(m.occupied, occ)
    # the polygons cover exactly the occupied cells: every cell centre's signed distance says so
    H, W = occ.shape
    xc = (np.arange(W) + 0.5) * indoor.RESOLUTION
    yc = (H - 1 - np.arange(H) + 0.5) * indoor.RESOLUTION
    X, Y = np.meshgrid(xc, yc)
    sd = statics_clearance(tuple(m.polygons), np.stack([X.ravel(), Y.ravel()], 1)).reshape(H, W)
    assert np.array_equal(sd < 0, occ)
    assert 10 <= len(m.polygons) <= 200                     # merged into rectangles, not cell by cell


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_people_stay_in_free_space_and_the_robot_starts_outside_ics(seed):
    c = indoor.IndoorConfig()
    sc = indoor.make_indoor_scenario(c, seed)
    union = shapely.union_all([Polygon(q.vertices) for q in sc.statics])
    assert len(sc.obstacles) == c.obstacles and sc.statics
    for o in sc.obstacles:
        loop = np.vstack([o.vertices, o.vertices[:1]])
        for u, v in zip(loop[:-1], loop[1:]):
            assert indoor.segment_clearance(u, v, sc.statics) >= c.person_clearance
        assert LineString(loop).distance(union) >= c.person_clearance - 1e-9
        assert c.speed_min <= o.speed <= c.speed_max
    assert union.distance(Point(sc.start[:2])) >= c.spot_clearance - 1e-9
    assert not S.ICSChecker(c.robot()).check(sc.start, sc.truth(0.0)).is_ics
    # each goal is in sight of the one before (the robot's route)
    prev = sc.start[:2]
    for g in sc.goals[:30]:
        assert LineString([prev, g]).distance(union) >= c.robot_radius + indoor.SIGHT_MARGIN - 1e-9
        prev = g


@settings(max_examples=60, deadline=None, derandomize=True)
@given(sst.static_polygons(), st.tuples(st.floats(-5, 25), st.floats(-5, 25)),
       st.tuples(st.floats(-5, 25), st.floats(-5, 25)))
def test_segment_clearance_equals_shapely(poly, p, q):
    shp = Polygon(poly.vertices)
    got = indoor.segment_clearance(np.array(p), np.array(q), (poly,))
    if shp.contains(Point(p)):
        assert got == -1.0
    else:
        assert abs(got - LineString([p, q]).distance(shp.exterior)) <= 1e-9


@settings(max_examples=80, deadline=None, derandomize=True)
@given(sst.static_polygons(), st.lists(st.tuples(st.floats(-5, 25), st.floats(-5, 25)), min_size=1, max_size=30),
       st.sampled_from([None, 0.25, 1.0, 5.0]))
def test_compiled_signed_distances_are_the_numpy_definition(poly, pts, pad):
    other = S.StaticPolygon(poly.vertices + 7.5)
    P = np.array(pts, float)
    want = np.minimum(signed_distances(P, *poly.edges), signed_distances(P, *other.edges))
    got = statics_clearance((poly, other), P, pad)
    assert np.array_equal(got, want if pad is None else np.minimum(want, pad))


def _dense_min(p0, v0, u, dt, poly, n=4001):
    t = np.linspace(0.0, dt, n)
    P = p0[None] + v0[None] * t[:, None] + 0.5 * u[None] * (t * t)[:, None]
    return float(np.min(poly.signed_distances(P)))


@settings(max_examples=150, deadline=None, derandomize=True)
@given(sst.static_polygons(), st.tuples(st.floats(0, 20), st.floats(0, 20)), st.tuples(st.floats(-4, 4), st.floats(-4, 4)),
       st.tuples(st.floats(-3, 3), st.floats(-3, 3)), st.floats(0.05, 1.0))
def test_static_contact_is_exact_against_dense_simulation(poly, p0, v0, u, r):
    p0, v0, u, dt = np.array(p0), np.array(v0), np.array(u), 0.5
    got = static_contact(p0, v0, u, dt, r, (poly,))
    dense = _dense_min(p0, v0, u, dt, poly)
    speed = float(np.hypot(*v0)) + float(np.hypot(*u)) * dt
    slack = speed * dt / 4000          # what the dense grid can miss between its samples
    if dense < r - 1e-12:
        assert got                     # the dense simulation found a contact
    if dense - slack > r + 1e-12:
        assert not got                 # clear everywhere, even between the dense samples


def test_static_contact_catches_a_graze_between_samples_and_a_corner_cut():
    sq = S.StaticPolygon([[0, 0], [1, 0], [1, 1], [0, 1]])
    # a straight pass 0.3 m above the square, centre radius 0.3 + 1e-9: touches only at the top edge
    assert static_contact(np.array([-2.0, 1.3]), np.array([4.0, 0.0]), np.zeros(2), 1.0, 0.3 + 1e-9, (sq,))
    assert not static_contact(np.array([-2.0, 1.3]), np.array([4.0, 0.0]), np.zeros(2), 1.0, 0.3 - 1e-9, (sq,))
    # a parabola passing the corner (1, 1) between any coarse samples: decided to 1e-5 m either way
    p0, v0, u = np.array([0.0, 2.0]), np.array([4.0, -2.0]), np.array([0.0, 4.0])   # y(t) = 2 - 2t + 2t^2
    d = _dense_min(p0, v0, u, 1.0, sq, n=1_000_001)          # within 5e-6 m of the true least distance
    assert static_contact(p0, v0, u, 1.0, d + 1e-5, (sq,)) and not static_contact(p0, v0, u, 1.0, d - 1e-5, (sq,))
    # inside at the start is a contact; period_contacts reports it as a wall
    world = S.WorldModel([sq], None)
    _, wall = period_contacts(np.array([0.5, 0.5, 0.0, 0.0]), np.zeros(2), 0.1, 0.1, world)
    assert wall


def test_indoor_cli_end_to_end_and_refusals(tmp_path, capsys):
    out = tmp_path / "ind"
    assert main(["--scenario", "indoor", "--runs", "1", "--duration", "3", "--tf", "1", "--no-plots",
                 "--out", str(out), "--workers", "1"]) == 0
    data = json.loads((out / "results.json").read_text())
    assert data["settings"]["config"]["scenario"] == "indoor"
    assert {r["scheme"] for r in data["runs"]} == {"TVDW", "NLVO", "ICS-AVOID"}
    for r in data["runs"]:
        assert r["collisions"] == r["obstacle_collisions"] + r["wall_collisions"]
    text = (out / "report.md").read_text()
    assert "Walls and moving obstacles apart" in text and "(paper" not in text.lower().replace("no paper values", "")
    for bad in (["--robot", "car"], ["--growth", "0.5"], ["--data", "x.txt"], ["--notion", "ics"]):
        with pytest.raises(SystemExit) as e:
            main(["--scenario", "indoor", *bad, "--out", str(tmp_path / "x")])
        assert e.value.code == 2


@pytest.mark.parametrize("model", ["point", "unicycle"])
def test_ics_avoid_indoor_closed_loop_is_collision_free_and_admissible_steps_are_safe(model):
    c = indoor.IndoorConfig(robot_model=model)
    sc = indoor.make_indoor_scenario(c, 3)
    r = simulate(make_scheme("ICS-AVOID", c, 3.0), sc, 3.0, duration=15.0)
    assert r.collisions == 0 and r.collisions_admissible_no_violation == 0
    assert r.goals_reached >= 2


def test_the_performance_script_runs_and_writes_every_figure(tmp_path, capsys):
    """python -m benchmarks.perf on tiny settings: every section, the indoor office and the large map
    included, runs and lands in perf.json (the figures themselves are measured, never asserted)."""
    from benchmarks import perf
    assert perf.main(["--states", "20", "--reference-states", "3", "--steps", "10", "--scaling-steps", "0",
                      "--crowd-steps", "0", "--map-states", "3", "--indoor-steps", "10", "--goals-steps", "8",
                      "--no-first-call", "--out", str(tmp_path)]) == 0
    res = json.loads((tmp_path / "perf.json").read_text())
    assert res["goals"]["ics_vs_orca"]["states"] == 8 and res["goals"]["check_many"]["run_states"]["states_per_s"] > 0
    assert res["map_4000"]["map"]["verdicts_agree"] == 3
    b = res["check_bound_tf5"]           # the lower bound on one check: N tests certified, 1 in ICS_E
    assert b["states"] == 20 and b["ns_per_interval_test"] > 0
    assert b["bound_us_certified"] == pytest.approx(b["obstacles"] * b["ns_per_interval_test"] * 1e-3)
    assert {"check", "check_vectorised", "TVDW", "NLVO", "ICS-AVOID"} <= set(res["indoor"])
    assert "indoor office" in capsys.readouterr().out
