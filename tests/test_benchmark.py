"""docs/contract.md §9: scenario generator, continuous-time collision counter, runner, report."""

import json
import math
import os

import numpy as np
import pytest

import safety as S
from benchmarks.__main__ import main, parse_args
from benchmarks.report import PAPER, findings, mean_ci, table_i
from benchmarks.runner import RunSpec, run_grid
from benchmarks.scenario import PATH_TOLERANCE, BenchmarkConfig, Scenario, bspline_points, make_scenario, world_model
from benchmarks.simulate import period_contacts, simulate
from schemes import Decision, Scheme

CFG = BenchmarkConfig()


@pytest.fixture(scope="module")
def scenario():
    return make_scenario(CFG, 3)


def test_obstacle_paths_follow_their_b_splines_and_stay_inside(scenario):
    assert len(scenario.obstacles) == 23
    for o, ctrl in zip(scenario.obstacles, scenario.splines):
        assert ctrl.shape == (10, 2)
        dense = bspline_points(ctrl, 450)
        # every point of the true spline is within the tolerance (+ the sampling's own chord error) of the path
        d = o.trace_distances(dense, np.zeros(len(dense)))
        assert d.max() <= PATH_TOLERANCE + 2e-3
        r = o.radius
        assert np.all(o.vertices >= r) and np.all(o.vertices <= CFG.size - r)   # the disk stays in the workspace
        assert 1.0 <= o.speed <= 10.0


def test_obstacle_speed_is_truly_constant(scenario):
    rng = np.random.default_rng(0)
    for o in scenario.obstacles:
        t = np.sort(rng.uniform(0, 200, 50))
        # arc length travelled = speed x time, exactly (modulo the path length)
        s0 = (o.phase + o.speed * t) % o.length
        p = o.positions(t)
        cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(np.vstack([o.vertices, o.vertices[:1]]), axis=0).T))])
        closed = np.vstack([o.vertices, o.vertices[:1]])
        q = np.stack([np.interp(s0, cum, closed[:, 0]), np.interp(s0, cum, closed[:, 1])], 1)
        assert np.allclose(p, q, atol=1e-9)
        # and over short steps with no vertex crossed, |b(t + d) - b(t)| = speed d
        step = 1e-4
        moved = np.hypot(*(o.positions(t + step) - p).T)
        straight = np.array([len(o.breakpoints(a, a + step)) == 0 for a in t])
        assert np.allclose(moved[straight], o.speed * step, rtol=1e-6)


def test_same_seed_same_scenario_and_start_is_not_ics():
    a, b = make_scenario(CFG, 5), make_scenario(CFG, 5)
    assert all(np.array_equal(x.vertices, y.vertices) and x.phase == y.phase for x, y in zip(a.obstacles, b.obstacles))
    assert np.array_equal(a.goals, b.goals) and np.array_equal(a.start, b.start)
    assert not S.ICSChecker(CFG.robot()).check(a.start, a.truth(0.0)).is_ics
    assert np.all(a.start[2:] == 0.0)
    c = make_scenario(CFG, 6)
    assert not np.array_equal(a.goals, c.goals)


@pytest.mark.parametrize("t_f", [1.0, 3.0, 5.0])
def test_world_model_is_the_truth_up_to_t_f_then_linear(scenario, t_f):
    truth = scenario.truth(12.3)
    model = world_model(truth, t_f)
    t = np.linspace(0, t_f, 777)
    for o, m in zip(truth.obstacles, model.obstacles):
        assert np.allclose(m.positions(t), o.positions(t), atol=1e-9)
        assert m.horizon == pytest.approx(t_f)
        assert np.hypot(*m.tail_velocity) == pytest.approx(o.speed, rel=1e-6)
        late = m.positions(np.array([t_f + 1.0, t_f + 2.0]))
        assert np.allclose(late[1] - late[0], m.tail_velocity)
    assert world_model(truth, math.inf) is truth


@pytest.mark.parametrize("t_f", [0.05, 1.0, 5.0, 37.0])
def test_world_model_is_built_exactly_as_the_predictions_define_it(scenario, t_f):
    """world_model's compiled construction = the plain one from PeriodicPrediction's own methods
    (vertex crossings, positions, tail from a difference over eps, speed bound), bit for bit."""
    for t in (0.0, 12.3, 77.7):
        truth = scenario.truth(t)
        for o, m in zip(truth.obstacles, world_model(truth, t_f).obstacles):
            times = np.concatenate([[0.0], o.breakpoints(0.0, t_f), [t_f]])
            eps = min(1e-6, 0.5 * (t_f - times[-2]))
            pos = o.positions(times)
            tail = (pos[-1] - o.position(t_f - eps)) / eps
            tail = tail * (o.speed / max(float(np.hypot(*tail)), 1e-300))
            plain = S.SampledPrediction(times, pos, o.radius, tail)
            assert np.array_equal(m.times, plain.times) and np.array_equal(m.samples, plain.samples)
            assert np.array_equal(m.tail_velocity, plain.tail_velocity) and m.speed_bound == plain.speed_bound


class Constant(Scheme):
    name = "constant"

    def __init__(self, robot, control):
        super().__init__(robot)
        self.u = np.asarray(control, float)

    def decide(self, state, goal, world):
        return Decision(self.u.copy(), True, 1, 1, 0.0)


def _custom(obstacles, start, duration=5.0):
    cfg = BenchmarkConfig(duration=duration)
    return Scenario(cfg, 0, tuple(obstacles), (), np.array([[90.0, 90.0]]), np.array(start, float))


def test_grazing_contact_between_two_periods_is_counted():
    """A 10 m/s obstacle passes 1.49 m from the resting robot (R = 1.5): contact for 35 ms,
    inside [2.0, 2.1] s; at every period boundary the distance exceeds R."""
    y = 50.0 + 1.49
    x0 = 50.0 - 10.0 * 2.05
    path = [[x0, y], [x0 + 4000.0, y], [x0 + 2000.0, y + 3000.0]]
    obs = S.PeriodicPrediction(path, 10.0, 1.0, 0.0)
    sc = _custom([obs], [50.0, 50.0, 0.0, 0.0])
    ends = np.arange(0, 5.01, 0.1)
    assert np.hypot(*(obs.positions(ends) - [50.0, 50.0]).T).min() > 1.5
    res = simulate(Constant(CFG.robot(), [0.0, 0.0]), sc, math.inf)
    assert res.collisions == 1 and res.obstacle_collisions == 1
    assert res.collision_times == [2.0]


def test_a_long_overlap_is_counted_once():
    still = S.PeriodicPrediction([[50.0, 50.0], [50.5, 50.0]], 0.0, 1.0)
    res = simulate(Constant(CFG.robot(), [0.0, 0.0]), _custom([still], [50.0, 50.0, 0.0, 0.0]), math.inf)
    assert res.collisions == 1
    # a robot that drives into the wall and stays in contact: one wall episode
    res = simulate(Constant(CFG.robot(), [3.0, 0.0]), _custom([], [97.0, 50.0, 0.0, 0.0], duration=3.0), math.inf)
    assert res.wall_collisions == 1 and res.collisions == 1


def test_period_contacts_is_exact_for_a_fast_crossing():
    world = S.WorldModel([S.LinearPrediction([-5.0, 0.9999], [100.0, 0.0], 0.5)])  # passes 0.9999 m < R = 1 m
    hits, wall = period_contacts(np.array([0.0, 0.0, 0.0, 0.0]), np.zeros(2), 0.1, 0.5, world)
    assert hits[0] and not wall
    miss = S.WorldModel([S.LinearPrediction([-5.0, 1.0001], [100.0, 0.0], 0.5)])
    assert not period_contacts(np.zeros(4), np.zeros(2), 0.1, 0.5, miss)[0][0]


def _strip(records):
    return [{k: v for k, v in r.items() if not k.startswith("decision_ms")} for r in records]


def test_runs_are_deterministic_and_independent_of_workers(tmp_path):
    specs = [RunSpec(sc, tf, seed, 2.0) for sc in ("TVDW", "ICS-AVOID") for tf in (1.0, 5.0) for seed in (0, 1)]
    a = run_grid(specs, CFG, tmp_path / "a", workers=1, progress=False)
    b = run_grid(specs, CFG, tmp_path / "b", workers=2, progress=False)
    assert _strip(a) == _strip(b)
    assert [r["scheme"] for r in a] == [s.scheme for s in specs]


def test_an_interrupted_sweep_resumes_without_losing_or_duplicating(tmp_path):
    specs = [RunSpec("NLVO", 1.0, seed, 1.0) for seed in range(4)]
    run_grid(specs[:2], CFG, tmp_path, workers=1, progress=False)
    files = sorted((tmp_path / "runs").iterdir())
    stamps = {f.name: os.stat(f).st_mtime_ns for f in files}
    recs = run_grid(specs, CFG, tmp_path, workers=1, progress=False)
    assert len(recs) == 4 and sorted(r["seed"] for r in recs) == [0, 1, 2, 3]
    for f in files:
        assert os.stat(f).st_mtime_ns == stamps[f.name]            # finished runs untouched
    assert len(list((tmp_path / "runs").iterdir())) == 4          # no leftovers or duplicates


def test_report_layout_and_statistics():
    recs = [{"scheme": s, "t_f": t, "seed": i, "collisions": c, "goals_reached": 1, "distance": 1.0,
             "no_admissible_steps": 0, "decision_ms_median": 1.0, "decision_ms_p99": 2.0}
            for s, c0 in (("TVDW", 5), ("ICS-AVOID", 0)) for t in (1.0, 3.0) for i, c in enumerate([c0, c0 + 1, c0 + 2])]
    text = table_i(recs)
    # rows labelled by seed (0, 1, 2 as in the JSON), the paper's run i beside our i-th seed
    assert "| TVDW | 0 | 5 (5) | 5 (6) |" in text and "|  | 1 | 6 (12) | 6 (4) |" in text
    assert "**6.0** [3.5, 9.5] (9.2)" in text
    m, h = mean_ci([1.0, 2.0, 3.0])
    assert m == 2.0 and h == pytest.approx(4.302652729911275 / math.sqrt(3))
    f = findings(recs)
    assert "fewest collisions at every t_F: yes" in f and "TVDW has the most collisions at every t_F: yes" in f
    assert "TVDW 6.0 (+5.0 on each of the 3 seeds: more, separated)" in f      # no spread: no interval shown
    assert PAPER["ICS-AVOID"][3.0] == [0, 0, 0, 0, 0]
    assert "(" not in table_i(recs, paper_numbers=False).split("\n\n")[0].replace("(s)", "")


def test_intervals_never_go_below_zero_and_one_run_has_none():
    from scipy.stats import chi2, t
    from benchmarks.report import fmt_interval, interval
    # n = 1: no interval at all
    assert interval([3]) == (3.0, None, None) and fmt_interval([3]) == "3.0"
    # all zeros: not [0, 0] but the exact Poisson upper bound, chi2(0.975; 2) / 2n
    m, lo, hi = interval([0] * 5)
    assert (m, lo) == (0.0, 0.0) and hi == pytest.approx(chi2.ppf(0.975, 2) / 10) and hi == pytest.approx(0.7378, abs=1e-4)
    # one large outlier: Student t would go below zero; truncated at 0, and never narrower than Poisson
    vals = [0, 0, 0, 0, 7]
    m, lo, hi = interval(vals)
    st = t.ppf(0.975, 4) * float(np.std(vals, ddof=1)) / math.sqrt(5)
    assert m - st < 0 and lo == 0.0 and hi == pytest.approx(max(m + st, chi2.ppf(0.975, 16) / 10))
    # counts with no spread: the Poisson width, not zero width
    m, lo, hi = interval([4, 4, 4])
    assert lo == pytest.approx(chi2.ppf(0.025, 24) / 6) and hi == pytest.approx(chi2.ppf(0.975, 26) / 6) and lo < 4 < hi
    # a non-count quantity: Student t, truncated at 0
    m, lo, hi = interval([0.1, 0.2, 0.1], count=False)
    assert lo == 0.0 and hi == pytest.approx(m + t.ppf(0.975, 2) * np.std([0.1, 0.2, 0.1], ddof=1) / math.sqrt(3))
    for vals in ([0, 1], [2, 0, 0], [0, 0, 0, 0, 0, 0, 0, 30], [1]):
        _, lo, _ = interval(vals)
        assert lo is None or lo >= 0.0


def _versus_text(base, other):
    from benchmarks.report import _group, _versus
    g = _group(base + other)
    return _versus(g, base[0]["scheme"], other[0]["scheme"], base[0]["t_f"])


def _rec(scheme, t, seed, c):
    return {"scheme": scheme, "t_f": t, "seed": seed, "collisions": c, "goals_reached": 1, "distance": 1.0,
            "no_admissible_steps": 0, "decision_ms_median": 1.0, "decision_ms_p99": 2.0}


def test_findings_respect_ties_pairing_and_the_number_of_runs():
    from benchmarks.report import paired
    # ties: the same mean is a tie, not a win
    tie = [_rec("NLVO", 5.0, i, 0) for i in range(5)] + [_rec("ICS-AVOID", 5.0, i, 0) for i in range(5)]
    f = findings(tie)
    assert "NLVO and ICS-AVOID tied at 0.0 per run" in f and "ICS-AVOID 0.0 (+0.0 on each of the 5 seeds: the same)" in f
    # one run separates nothing
    one = [_rec("TVDW", 1.0, 0, 9), _rec("ICS-AVOID", 1.0, 0, 0)]
    assert "not separated with 1 run" in findings(one) and "tied with 1 run" not in findings(one)
    # paired by seed: the same shift on every world is separated although the means' intervals overlap
    a = [_rec("A", 1.0, i, c) for i, c in enumerate([0, 10, 20, 30, 40, 50])]
    b = [_rec("B", 1.0, i, c + 1) for i, c in enumerate([0, 10, 20, 30, 40, 50])]
    n, m, lo, hi, sep = paired(a, b)
    assert (n, m, lo, hi, sep) == (6, 1.0, None, None, True)    # no spread: no interval, separated
    assert paired(a[:2], b[:2])[4] and not paired(a[:1], b[:1])[4]
    # monotone: more agreement never weakens the verdict (3 equal differences vs 3 that differ a little)
    c = [_rec("C", 1.0, i, x) for i, x in enumerate([5, 5, 6])]
    z = [_rec("Z", 1.0, i, 0) for i in range(3)]
    e = [_rec("E", 1.0, i, 5) for i in range(3)]
    assert paired(z, c)[4] and paired(z, e)[4]
    # the verdict follows the sign: fewer is not "more"
    assert "fewer, separated" in _versus_text(b, a) and "more, separated" in _versus_text(a, b)
    # unpaired seeds are left out of the comparison
    assert paired(a, [_rec("B", 1.0, 99, 3)])[0] == 0
    noisy = [_rec("B", 1.0, i, c + d) for i, (c, d) in enumerate(zip([0, 10, 20, 30, 40, 50], [3, -1, 2, 0, 4, -2]))]
    n, m, lo, hi, sep = paired(a, noisy)
    assert lo < 0 < hi and not sep
    text = findings(a + noisy)
    assert "not separated with 6 runs" in text


def test_cli_validates_and_runs(tmp_path, capsys):
    for bad in (["--tf", "-1"], ["--runs", "0"], ["--schemes", "RVO"], ["--tf", "soon"]):
        with pytest.raises(SystemExit):
            parse_args(bad)
    assert parse_args(["--tf", "inf"]).tf == [math.inf]
    out = tmp_path / "res"
    main(["--runs", "1", "--duration", "1", "--tf", "1", "--schemes", "TVDW", "--no-plots", "--out", str(out),
          "--workers", "1"])
    text = capsys.readouterr().out
    assert "Table I" in text and "| TVDW | 1 |" in text
    data = json.loads((out / "results.json").read_text())
    assert data["runs"][0]["scheme"] == "TVDW" and (out / "results.csv").read_text().startswith("scheme,t_f,seed")
    # another configuration in the same folder is refused, not mixed
    with pytest.raises(SystemExit):
        main(["--runs", "1", "--duration", "2", "--tf", "1", "--schemes", "TVDW", "--no-plots", "--out", str(out)])


def test_plots_are_made(tmp_path, scenario):
    from benchmarks import plots
    recs = [{"scheme": "TVDW", "t_f": 1.0, "seed": 3, "collisions": 2, "goals_reached": 1,
             "trajectory": [(0.0, 10.0, 10.0), (0.1, 10.5, 10.2)], "collision_times": [0.1]}]
    plots.workspace(scenario, tmp_path / "w.png")
    plots.ics_slice(scenario, tmp_path / "i.png", 0.0, (3.0, 0.0), 5.0, resolution=8)
    plots.trajectory(scenario, recs[0], tmp_path / "t.png")
    plots.collisions_vs_tf(recs, tmp_path / "c.png")
    for n in ("w", "i", "t", "c"):
        assert (tmp_path / f"{n}.png").stat().st_size > 10_000


def test_model_violations_and_the_bug_detector():
    """docs/contract.md §12.3: the simulator counts model violations (the truth leaving the disks the
    model promised for the period) and contacts in a certified step with no violation - a bug of the
    guarantee. The paper's model is the truth on [t, t + t_F], so it never violates (t_F >= dt); a
    "Constant" scheme that claims admissibility while driving into an obstacle is caught."""
    from schemes import ICSAvoid, TVDW
    sc = make_scenario(CFG, 1)
    for scheme in (ICSAvoid(CFG.robot()), TVDW(CFG.robot())):
        for t_f in (1.0, math.inf):
            res = simulate(scheme, sc, t_f, duration=20.0)
            assert res.model_violations == 0
            assert res.collisions_admissible_no_violation == 0
    liar = simulate(Constant(CFG.robot(), [3.0, 0.0]), _custom([], [97.0, 50.0, 0.0, 0.0], duration=3.0), math.inf)
    assert liar.collisions_admissible_no_violation == 1          # the wall, "admissibly"
    still = S.PeriodicPrediction([[52.0, 50.0], [52.5, 50.0]], 0.0, 1.0)
    liar = simulate(Constant(CFG.robot(), [3.0, 0.0]), _custom([still], [48.0, 50.0, 0.0, 0.0], duration=2.0), math.inf)
    assert liar.obstacle_collisions == 1 and liar.collisions_admissible_no_violation == 1


def test_period_violations_is_exact():
    from benchmarks.simulate import period_violations
    truth = S.WorldModel([S.LinearPrediction([0, 0], [1.0, 0.0], 0.5)])
    same = S.WorldModel([S.LinearPrediction([0, 0], [1.0, 0.0], 0.5)])
    assert not period_violations(same, truth, 0.1).any()
    off = S.WorldModel([S.LinearPrediction([0, 0], [0.9, 0.0], 0.5)])               # 1 cm off at t = dt
    assert period_violations(off, truth, 0.1).all()
    grown = S.WorldModel([S.LinearPrediction([0, 0], [0.9, 0.0], 0.5, growth=0.11)])  # the disk absorbs it
    assert not period_violations(grown, truth, 0.1).any()
    turn = S.WorldModel([S.SampledPrediction([0, 0.05, 1.0], [[0, 0], [0.05, 0], [0.05, 0.95]], 0.5)])
    late = S.WorldModel([S.SampledPrediction([0, 0.05, 1.0], [[0, 0], [0.05, 0], [1.0, 0.0]], 0.5)])
    assert period_violations(late, turn, 0.1).all()        # they part at the knot inside the period


@pytest.mark.parametrize("seed", range(6))
def test_period_violations_vectorised_equals_each(seed):
    """The all-obstacles-at-once path equals the per-obstacle definition (breakpoints of each), on
    random truths and perturbed, growing models of every built-in kind."""
    from benchmarks.simulate import _violations_each, period_violations
    rng = np.random.default_rng(seed)
    sc = make_scenario(CFG, seed)
    for t in (0.0, 7.3, 41.0):
        truth = sc.truth(t)
        for t_f in (1.0, math.inf):
            model = world_model(truth, t_f)
            assert not period_violations(model, truth, 0.1).any()
            from safety.strategies import uncertain
            bent = S.WorldModel([uncertain(o, float(rng.uniform(0, 0.3)) * (i % 2), None)
                                 if i % 3 else S.LinearPrediction(o.position(0.0) + rng.normal(0, 1e-3, 2),
                                                                  rng.normal(0, 5, 2), o.radius)
                                 for i, o in enumerate(model.obstacles)], model.workspace)
            assert np.array_equal(period_violations(bent, truth, 0.1), _violations_each(bent, truth, 0.1))
