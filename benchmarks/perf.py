"""``python -m benchmarks.perf``: performance figures of docs/contract.md §10, measured in one process.

* one ICS check, fast engine and reference checker side by side on the same
  states (23 obstacles near the robot, docs/contract.md §9 robot), with the ratio, the
  agreement of the verdicts and the share of states in ICS_E;
* the decision time of each scheme on states taken from a real benchmark run
  (t_F = 5 s), median and p99;
* the safety filter's latency on such states, for a nominal that is admissible
  and for one that must be corrected;
* one ICS check for each robot model (point mass, unicycle, car; docs/contract.md §13) on the same
  worlds and positions (a unicycle or car state takes the point mass's heading and speed), with the
  ratio to the point mass;
* the ICS check on a 4000 x 4000 cell building map (static polygons, docs/contract.md §14), alone
  and with 23 moving obstacles;
* ICS-AVOID among recorded people (UCY students03, ~40-60 present, docs/contract.md §15): the
  time of building the tracker model (t_F = 0, growth) plus deciding, per period of a closed
  loop, for both notions.

Timings are ``time.perf_counter`` around each call; medians over many states (for
the ICS check, each state's time is the median over several passes, see ``_timed``).
Every decision and filter call gets a freshly built model, as in a run, so it pays
for preparing the model (grid, packed traces).
Prints a table and writes ``perf.json`` (``--out``).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from numba import njit

import safety as S
from safety._kernel import norm
from proofs import ReferenceChecker

from typing import TYPE_CHECKING

from .runner import make_scheme, scenario_of, write_atomic
from .scenario import BenchmarkConfig, make_scenario, world_model

if TYPE_CHECKING:
    from .indoor import IndoorConfig


def _states_near(world: S.WorldModel, n: int, rng, v_max: float) -> list[np.ndarray]:
    out: list[np.ndarray] = []
    while len(out) < n:
        o = world.obstacles[rng.integers(len(world.obstacles))]
        p = o.position(0.0) + rng.normal(0.0, 3.0, 2)
        if not (1.0 < p[0] < 99.0 and 1.0 < p[1] < 99.0):
            continue
        a = rng.uniform(0, 2 * np.pi)
        out.append(np.array([*p, *(rng.uniform(0, v_max) * np.array([np.cos(a), np.sin(a)]))]))
    return out


def _timed(fn, states, passes: int) -> np.ndarray:
    """Seconds per call for each state: the median over ``passes`` passes over all the states (a
    pass is one call per state, in order), which removes the timer's and the machine's spikes."""
    out = np.empty((passes, len(states)))
    for p in range(passes):
        for i, s in enumerate(states):
            t0 = time.perf_counter()
            fn(s)
            out[p, i] = time.perf_counter() - t0
    return np.median(out, axis=0)


def ics_check_figures(config: BenchmarkConfig, world: S.WorldModel, states, ref_states: int,
                      ref_passes: int = 1) -> dict:
    """The fast engine (5 passes), the vectorised numpy engine (3) and the reference checker
    (``ref_passes``) on the same states; each engine in its own loop (interleaving them pollutes caches)."""
    robot = config.robot()
    fast, ref = S.ICSChecker(robot), ReferenceChecker(robot)
    vec = S.ICSChecker(robot, compiled=False)          # the vectorised numpy engine, as a baseline
    fast.check(states[0], world)                         # compile (or load the cached machine code)
    tf = _timed(lambda s: fast.check(s, world), states, 5)
    tv = _timed(lambda s: vec.check(s, world), states, 3)
    tr = _timed(lambda s: ref.check(s, world), states[:ref_states], ref_passes)
    agree = sum(fast.check(s, world).is_ics == ref.check(s, world).is_ics for s in states[:ref_states])
    ics = sum(fast.check(s, world).is_ics for s in states)
    fast_same = np.median(tf[:ref_states])
    return {"states": len(states), "fast_us_median": 1e6 * float(np.median(tf)), "fast_us_p99": 1e6 * float(np.percentile(tf, 99)),
            "reference_states": ref_states, "reference_passes": ref_passes, "reference_us_median": 1e6 * float(np.median(tr)),
            "fast_us_median_same_states": 1e6 * float(fast_same), "speedup_median": float(np.median(tr) / fast_same),
            "verdicts_agree": int(agree), "ics_share": ics / len(states),
            "numpy_us_median": 1e6 * float(np.median(tv)), "compiled_over_numpy": float(np.median(tv) / np.median(tf))}


@njit(cache=True)
def _interval_tests(path, B, w, R, speed, h, reps):
    """``reps`` passes of T1's interval bound ``(d_g + d_{g+1} - (S_g + w_i) h) / 2 - R_i`` over every
    sample interval ``g`` of ``path`` (G, 2) and every obstacle ``i`` of ``B`` (N, G, 2): the unit cost
    of one interval test, streamed (each distance computed once, by the engine's own
    :func:`safety._kernel.norm`, as the engine does). Returns the
    least bound (so the work cannot be optimised away)."""
    least = np.inf
    for _ in range(reps):
        for i in range(B.shape[0]):
            d0 = norm(path[0, 0] - B[i, 0, 0], path[0, 1] - B[i, 0, 1])
            for g in range(path.shape[0] - 1):
                d1 = norm(path[g + 1, 0] - B[i, g + 1, 0], path[g + 1, 1] - B[i, g + 1, 1])
                least = min(least, 0.5 * (d0 + d1 - (speed[g] + w[i]) * h) - R[i])
                d0 = d1
        least += 0.0 * least
    return least


def check_cost_bound(config: BenchmarkConfig, world: S.WorldModel, states, check_us_median: float) -> dict:
    """The lower bound on one ICS check's cost (docs/choices.md, "The lower bound on one check"), on
    ``world`` and ``states`` (those of the one-check figure):

    * a certified state needs at least one test per obstacle (a proof that the witness clears it
      must read that obstacle's prediction; one bound over one interval, however long, is the least)
      - ``N`` tests; a state in ICS_E at least one (a single test can refute every maneuver at once:
      the disk every maneuver's position lies in at some time, ``p + v t`` give or take
      ``a_max t^2 / 2``, inside an obstacle);
    * the cost of one test: T1's interval bound streamed in a compiled loop (:func:`_interval_tests`,
      a 129-sample path against the world's ``N`` obstacles), in ns;
    * the engine: the one-check figure's median (``check_us_median``, Python call included) and
      ``check_many``'s time per state on the same states (one compiled call), against the bound's
      median over the states."""
    robot = config.robot()
    checker = S.ICSChecker(robot)
    N, K = len(world.obstacles), len(checker.maneuvers.maneuvers)
    m = checker.substeps
    h = robot.dt / m
    G = 32 * m + 1
    times = np.arange(G) * h
    B = world.centres(times)
    path = np.stack([50.0 + 1.5 * times, 50.0 + 0.5 * times], axis=1)
    speed = np.full(G - 1, float(np.hypot(1.5, 0.5)))
    w = np.array([o.speed_bound for o in world.obstacles], float)
    R = np.array([robot.radius + o.radius for o in world.obstacles], float)
    _interval_tests(path, B, w, R, speed, h, 1)                         # compile or load
    reps = 200
    runs = []
    for _ in range(5):
        t0 = time.perf_counter()
        _interval_tests(path, B, w, R, speed, h, reps)
        runs.append((time.perf_counter() - t0) / (reps * N * (G - 1)))
    ns = 1e9 * float(np.median(runs))
    X = np.array(states)
    verdicts = checker.check_many(X, world)
    ics = np.array([v.is_ics for v in verdicts])
    tests = np.where(ics, 1, N)
    bound_us = 1e-3 * ns * tests
    per = []
    for _ in range(3):
        t0 = time.perf_counter()
        checker.check_many(X, world)
        per.append((time.perf_counter() - t0) / len(X))
    batch_us = 1e6 * float(np.median(per))
    return {"states": len(X), "obstacles": N, "maneuvers": K, "ns_per_interval_test": ns,
            "bound_us_median": float(np.median(bound_us)), "bound_us_certified": 1e-3 * ns * N,
            "bound_us_ics": 1e-3 * ns, "ics_share": float(ics.mean()),
            "check_us_median": check_us_median, "check_many_us_per_state": batch_us,
            "check_over_bound": check_us_median / float(np.median(bound_us)),
            "check_many_over_bound": batch_us / float(np.mean(bound_us))}


def model_figures(world: S.WorldModel, states, passes: int = 3) -> dict:
    """The fast ICS check of each robot model of the benchmark (``--robot``) on the same states: the point
    mass's ``(x, y, vx, vy)``, the unicycle's and the car's ``(x, y, atan2(vy, vx), |v|)``; median, p99,
    the ICS_E share, and the ratio of the medians to the point mass's (the paper's robot)."""
    out: dict = {}
    base = None
    for model in ("point", "unicycle", "car"):
        robot = BenchmarkConfig(robot_model=model).robot()
        chk = S.ICSChecker(robot)
        sts = states if model == "point" else [np.array([s[0], s[1], np.arctan2(s[3], s[2]), np.hypot(s[2], s[3])])
                                                for s in states]
        chk.check(sts[0], world)                           # compile (or load the cached machine code)
        t = _timed(lambda s: chk.check(s, world), sts, passes)
        med = float(np.median(t))
        base = med if base is None else base
        out[model] = {"us_median": 1e6 * med, "us_p99": 1e6 * float(np.percentile(t, 99)),
                      "ics_share": sum(chk.check(s, world).is_ics for s in sts) / len(sts), "over_point": med / base}
    return out


def building_grid(cells: int = 4000, room: int = 160, wall: int = 4, door: int = 24) -> np.ndarray:
    """A ``cells x cells`` occupancy grid of square rooms (``room`` cells apart, walls ``wall`` cells
    thick) with a doorway of ``door`` cells in the middle of every wall: the large map of the perf
    figures (0.05 m cells: 200 m x 200 m, 8 m rooms, 1.2 m doorways)."""
    occ = np.zeros((cells, cells), bool)
    for k in range(0, cells, room):
        occ[k:k + wall, :] = True
        occ[:, k:k + wall] = True
    for k in range(room // 2, cells, room):
        for j in range(0, cells, room):
            occ[max(0, j - wall // 2): j + wall, k: k + door] = False
            occ[k: k + door, max(0, j - wall // 2): j + wall] = False
    return occ


def map_figures(states: int, seed: int) -> dict:
    """The ICS check (point mass of the crowd benchmark) on the 4000 x 4000 cell building map of
    :func:`building_grid`, alone and with 23 linear obstacles in it, states in free space; and the
    time to merge the grid into rectangles (docs/contract.md §14). Compiled, and the vectorised
    engine (``compiled=False``) on the same states."""
    from safety.maps import occupancy_map
    t0 = time.perf_counter()
    m = occupancy_map(building_grid(), 0.05)
    build = time.perf_counter() - t0
    rng = np.random.default_rng(seed)
    robot = S.PointMass(0.3, 2.0, 0.1, 1.5)
    ws = S.Workspace(0.0, 0.0, 200.0, 200.0)
    alone = S.WorldModel(m.polygons, ws)
    movers = [S.LinearPrediction(rng.uniform(10, 190, 2), rng.uniform(-1.5, 1.5, 2), 0.3) for _ in range(23)]
    mixed = S.WorldModel(movers + m.polygons, ws)
    sts: list[np.ndarray] = []
    while len(sts) < states:
        p = rng.uniform(2.0, 198.0, 2)
        if all(q.signed_distances([p])[0] > 0.5 for q in m.polygons if np.all(np.abs(q.box_lo - p) < 20)):
            sts.append(np.array([*p, *rng.uniform(-1.0, 1.0, 2)]))
    out: dict = {"rectangles": len(m.polygons), "merge_s": build}
    for name, w in (("map", alone), ("map_and_23_movers", mixed)):
        chk, vec = S.ICSChecker(robot), S.ICSChecker(robot, compiled=False)
        t = _timed(lambda s: chk.check(s, w), sts, 3)
        tv = _timed(lambda s: vec.check(s, w), sts, 3)
        out[name] = {"us_median": 1e6 * float(np.median(t)), "us_p99": 1e6 * float(np.percentile(t, 99)),
                     "vectorised_us_median": 1e6 * float(np.median(tv)),
                     "ics_share": sum(chk.check(s, w).is_ics for s in sts) / len(sts),
                     "verdicts_agree": sum(chk.check(s, w).is_ics == vec.check(s, w).is_ics for s in sts)}
    return out


def indoor_figures(seed: int, steps: int, t_f: float = 5.0) -> dict:
    """The indoor scenario (docs/contract.md §14): states of a real ICS-AVOID run on the office map
    with its people (t_F = 5 s); on each, with a fresh world model as in a run, the ICS check
    (compiled, and the vectorised engine) and each scheme's decision."""
    from .indoor import IndoorConfig
    cfg = IndoorConfig()
    sc, samples = _run_states(cfg, seed, t_f, steps)
    robot = cfg.robot()
    out: dict = {"polygons": len(sc.statics), "people": len(sc.obstacles), "steps": len(samples)}
    chk, vec = S.ICSChecker(robot), S.ICSChecker(robot, compiled=False)
    for name, c in (("check", chk), ("check_vectorised", vec)):
        ts = []
        for st, goal, k in samples:
            model = world_model(sc.truth(k * robot.dt), t_f)
            t0 = time.perf_counter()
            c.check(st, model)
            ts.append(time.perf_counter() - t0)
        us = 1e6 * np.array(ts)
        out[name] = {"us_median": float(np.median(us)), "us_p99": float(np.percentile(us, 99))}
    out.update(decision_figures(cfg, seed, t_f, steps, ("TVDW", "NLVO", "ICS-AVOID")))
    return out


def scaling_figures(seed: int, steps: int) -> dict:
    """ICS-AVOID decision time vs the number of obstacles (t_F = 5 s) and vs t_F (23 obstacles)."""
    out: dict[str, dict] = {"obstacles": {}, "t_f": {}}
    for n in (5, 23, 50, 100, 200):
        cfg = BenchmarkConfig(obstacles=n)
        out["obstacles"][n] = decision_figures(cfg, seed, 5.0, steps, ("ICS-AVOID",))["ICS-AVOID"]
    for t_f in (1.0, 3.0, 5.0, 10.0, float("inf")):
        key = "inf" if t_f == float("inf") else t_f
        out["t_f"][key] = decision_figures(BenchmarkConfig(), seed, t_f, steps, ("ICS-AVOID",))["ICS-AVOID"]
    return out


def _run_states(config: "BenchmarkConfig | IndoorConfig", seed: int, t_f: float, steps: int) -> tuple:
    """The scenario of ``seed`` (the paper's or the indoor one) and ``steps`` (state, goal, period) of an
    ICS-AVOID run in it."""
    sc = scenario_of(config, seed)
    robot = config.robot()
    driver = make_scheme("ICS-AVOID", config, t_f)
    s, gi = sc.start.copy(), 0
    samples = []
    for k in range(steps):
        model = world_model(sc.truth(k * robot.dt), t_f)
        goal = sc.goals[gi]
        samples.append((s.copy(), goal, k))
        s = robot.step(s, driver.decide(s, goal, model).control)
        if np.hypot(*(s[:2] - goal)) <= config.goal_tolerance:
            gi += 1
    return sc, samples


def decision_figures(config: "BenchmarkConfig | IndoorConfig", seed: int, t_f: float, steps: int, schemes) -> dict:
    """States from a real ICS-AVOID run; every scheme decides on the same (state, goal, model)."""
    sc, samples = _run_states(config, seed, t_f, steps)
    robot = config.robot()
    out = {}
    for name in schemes:
        scheme = make_scheme(name, config, t_f)
        ts = []
        for st, goal, k in samples:
            # a fresh model, as in a run: the decision pays for preparing it (grid, packed traces)
            model = world_model(sc.truth(k * robot.dt), t_f)
            t0 = time.perf_counter()
            scheme.decide(st, goal, model)
            ts.append(time.perf_counter() - t0)
        ms = 1e3 * np.array(ts)
        out[name] = {"ms_median": float(np.median(ms)), "ms_p99": float(np.percentile(ms, 99)), "steps": len(ms)}
    return out


def filter_figures(config: BenchmarkConfig, seed: int, t_f: float, steps: int) -> dict:
    """Safety-filter latency on states of a real ICS-AVOID run, with two nominal controllers:
    a goal seeker (mostly admissible) and one aiming at the nearest obstacle (often corrected)."""
    sc = make_scenario(config, seed)
    robot = config.robot()
    driver = make_scheme("ICS-AVOID", config, t_f)
    filt = S.SafetyFilter(S.ICSChecker(robot))
    s, gi = sc.start.copy(), 0
    kept: list[float] = []
    corrected: list[float] = []
    in_ics = 0
    filt.filter(s, np.zeros(2), world_model(sc.truth(0.0), t_f))     # build the convex program once
    filt._program()
    for k in range(steps):
        model = world_model(sc.truth(k * robot.dt), t_f)
        goal = sc.goals[gi]
        c = np.array([o.position(0.0) for o in model.obstacles])
        near = c[np.argmin(np.hypot(*(c - s[:2]).T))] - s[:2]
        for nominal in (robot.a_max * (goal - s[:2]) / max(np.hypot(*(goal - s[:2])), 1e-9),
                        robot.a_max * near / max(np.hypot(*near), 1e-9)):
            fresh = world_model(sc.truth(k * robot.dt), t_f)     # each call prepares its own model
            t0 = time.perf_counter()
            res = filt.filter(s, nominal, fresh)
            dt = time.perf_counter() - t0
            if res.certificate is None:
                in_ics += 1
            else:
                (corrected if res.modified else kept).append(dt)
        s = robot.step(s, driver.decide(s, goal, model).control)
        if np.hypot(*(s[:2] - goal)) <= config.goal_tolerance:
            gi += 1
    f = lambda xs: {"calls": len(xs), "ms_median": 1e3 * float(np.median(xs)) if xs else None,
                    "ms_p99": 1e3 * float(np.percentile(xs, 99)) if xs else None}
    return {"nominal_admissible": f(kept), "corrected": f(corrected), "in_ics_e": in_ics}


def crowd_figures(scene: str, steps: int, growth: float = 0.5, start: float = 20.0) -> dict:
    """ICS-AVOID in a closed loop among the people of ``scene`` (t_F = 0, ``growth`` m/s; the ICS
    notion capped at radius + 0.5 m): each period's model building + decision time, median and p99
    [ms], and the number of people in the model."""
    from .crowd import PERSON_RADIUS, crowd_model, crowd_robot, load_scene, make_crowd_scheme, shuttle_goals
    rec = load_scene(scene)
    robot = crowd_robot()
    goals = shuttle_goals(rec).goals
    out: dict = {}
    for notion in ("passive", "ics"):
        scheme = make_crowd_scheme("ICS-AVOID", robot, 0.0, notion=notion)
        cap = None if notion == "passive" else PERSON_RADIUS + 0.5
        s = np.array([goals[0][0], goals[0][1], 0.0, 0.0])
        gi = 1
        ms, people, no_adm = [], [], 0
        for k in range(steps):
            t = start + k * robot.dt
            t0 = time.perf_counter()
            model = crowd_model(rec, t, 0.0, growth, cap)
            dec = scheme.decide(s, goals[gi], model)
            ms.append((time.perf_counter() - t0) * 1e3)
            people.append(len(model.obstacles))
            no_adm += not dec.admissible
            s = robot.step(s, np.asarray(dec.control, float))
            if float(np.hypot(*(s[:2] - goals[gi]))) <= 0.5:
                gi = 1 - gi
        out[notion] = {"ms_median": float(np.median(ms)), "ms_p99": float(np.percentile(ms, 99)),
                       "people_median": float(np.median(people)), "steps": steps, "no_admissible": no_adm}
    return out


#: what the first call in a fresh environment runs (a child process, numba's cache empty)
FIRST_CALL = """
import time
t0 = time.perf_counter()
import numpy as np
import safety as S
from schemes import ICSAvoid
t1 = time.perf_counter()
robot = S.PointMass(0.5, 3.0, 0.1, 5.0)
world = S.WorldModel([S.LinearPrediction([20.0, 20.0], [-1.0, 0.5], 1.0)], S.Workspace(0, 0, 100, 100))
S.ICSChecker(robot).check([10.0, 10.0, 1.0, 0.0], world)
t2 = time.perf_counter()
ICSAvoid(robot).decide([10.0, 10.0, 1.0, 0.0], [50.0, 50.0], world)
t3 = time.perf_counter()
print(t1 - t0, t2 - t1, t3 - t2)
"""


def first_call_figures() -> dict:
    """The first ICS check and the first ICS-AVOID decision of a fresh process: with numba's cache
    empty (``NUMBA_CACHE_DIR`` a new folder: every kernel compiled), with the cache that run left,
    and with a new cache filled only by ``python -m schemes.precompile`` (what an editable install
    runs in its build step, setup.py; its own time is ``precompile_s``). Seconds for the imports,
    the first check, the first decision, and the process's wall time."""
    import os
    import subprocess
    import sys
    import tempfile
    out: dict = {}

    def first(cache: str) -> dict:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        t = time.perf_counter()
        p = subprocess.run([sys.executable, "-c", FIRST_CALL], env=env, capture_output=True, text=True, check=True)
        wall = time.perf_counter() - t
        imp, check, decide = map(float, p.stdout.split())
        return {"imports_s": imp, "first_check_s": check, "first_decide_s": decide, "process_s": wall}

    with tempfile.TemporaryDirectory() as cache:
        out["empty_cache"] = first(cache)
        out["warm_cache"] = first(cache)
    with tempfile.TemporaryDirectory() as cache:
        t = time.perf_counter()
        subprocess.run([sys.executable, "-m", "schemes.precompile"], env={**os.environ, "NUMBA_CACHE_DIR": cache},
                       capture_output=True, text=True, check=True)
        precompile_s = time.perf_counter() - t
        out["after_install_precompile"] = {**first(cache), "precompile_s": precompile_s}
    return out


def goals_figures(seed: int, steps: int, inf_obstacles: int = 200, inf_steps: int = 300) -> dict:
    """The speed goals of docs/contract.md §17, measured: ICS-AVOID against ORCA on the same states
    of a paper-preset run (t_F = 5 s), interleaved (the two alternate which goes first), each with a
    fresh model; where ICS-AVOID's time goes (preparing the fresh model for the compiled engine, the
    compiled scan, the rest); its decisions at full knowledge among ``inf_obstacles`` obstacles;
    ``check_many`` throughput on the run's states (in the run's order: warm-started, the default)
    and on states near obstacles, with one thread per core (the default) and with one thread,
    medians of seven calls."""
    cfg = BenchmarkConfig()
    sc, samples = _run_states(cfg, seed, 5.0, steps)
    robot = cfg.robot()
    ics, orca = make_scheme("ICS-AVOID", cfg, 5.0), make_scheme("ORCA", cfg, 5.0)
    from safety import _kernel
    chk = ics.checker
    parts: dict[str, list[float]] = {"prepare": [], "scan": []}
    real_cw, real_fa = chk._compiled_world, _kernel.first_admissible

    def cw(*a, **k):
        t = time.perf_counter()
        r = real_cw(*a, **k)
        parts["prepare"].append(time.perf_counter() - t)
        return r

    def fa(*a, **k):
        t = time.perf_counter()
        r = real_fa(*a, **k)
        parts["scan"].append(time.perf_counter() - t)
        return r
    ti: list[float] = []
    to: list[float] = []
    chk._compiled_world = cw                                    # type: ignore[method-assign]
    _kernel.first_admissible = fa                               # type: ignore[assignment]
    try:
        for n, (st, goal, k) in enumerate(samples):
            for name in (("ORCA", "ICS") if n % 2 else ("ICS", "ORCA")):
                model = world_model(sc.truth(k * robot.dt), 5.0)
                t0 = time.perf_counter()
                (ics if name == "ICS" else orca).decide(st, goal, model)
                (ti if name == "ICS" else to).append(time.perf_counter() - t0)
    finally:
        del chk._compiled_world
        _kernel.first_admissible = real_fa
    mi, mo = 1e3 * np.array(ti), 1e3 * np.array(to)
    res: dict = {"ics_vs_orca": {"states": len(samples), "ics_ms_median": float(np.median(mi)),
                                 "ics_ms_p99": float(np.percentile(mi, 99)), "orca_ms_median": float(np.median(mo)),
                                 "orca_ms_p99": float(np.percentile(mo, 99)),
                                 "ratio_median": float(np.median(mi) / np.median(mo)),
                                 "prepare_ms_median": 1e3 * float(np.median(parts["prepare"])),
                                 "scan_ms_median": 1e3 * float(np.median(parts["scan"]))}}
    big = BenchmarkConfig(obstacles=inf_obstacles)
    res[f"inf_{inf_obstacles}"] = decision_figures(big, seed, float("inf"), inf_steps, ("ICS-AVOID",))["ICS-AVOID"]
    checker = S.ICSChecker(robot)
    w = world_model(sc.truth(30.0), 5.0)
    run_states = np.array([s for s, _, _ in samples])
    near = np.array(_states_near(w, 2000, np.random.default_rng(seed + 1), float(robot.v_max or 5.0)))
    from safety.checker import _cores
    thr = {}
    for label, X in (("run_states", run_states), ("near_obstacles", near)):
        checker.check_many(X[:4], w)
        rec: dict = {"states": len(X), "threads": _cores()}
        for key, threads in (("states_per_s", None), ("states_per_s_one_thread", 1)):
            rates = []
            for _ in range(7):
                t0 = time.perf_counter()
                checker.check_many(X, w, threads=threads)
                rates.append(len(X) / (time.perf_counter() - t0))
            rec[key] = float(np.median(rates))
        thr[label] = rec
    res["check_many"] = thr
    return res


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.perf", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--states", type=int, default=2000)
    p.add_argument("--reference-states", type=int, default=200)
    p.add_argument("--steps", type=int, default=600, help="decision samples from one benchmark run")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=Path("results"))
    p.add_argument("--crowd-steps", type=int, default=600,
                   help="closed-loop periods of ICS-AVOID on students03 per notion (0: skip)")
    p.add_argument("--map-states", type=int, default=100,
                   help="states of the ICS check on the 4000 x 4000 cell map (0: skip)")
    p.add_argument("--indoor-steps", type=int, default=400,
                   help="states of an ICS-AVOID run on the indoor office map (0: skip)")
    p.add_argument("--scaling-steps", type=int, default=150,
                   help="decisions per point of the obstacle-count and t_F sweeps (0: skip them)")
    p.add_argument("--goals-steps", type=int, default=1200,
                   help="states of the speed goals (ICS-AVOID against ORCA, interleaved; 0: skip them and the "
                        "first-call and check_many figures)")
    p.add_argument("--no-first-call", action="store_true",
                   help="skip the first call with an empty numba cache (a child process compiles every kernel)")
    a = p.parse_args(argv)
    cfg = BenchmarkConfig()
    rng = np.random.default_rng(a.seed)
    robot = cfg.robot()
    # (1) 23 linear obstacles in 100 m x 100 m, states near them
    lin = S.WorldModel([S.LinearPrediction(rng.uniform(5, 95, 2), rng.uniform(1, 10) * (lambda a: np.array([np.cos(a), np.sin(a)]))(rng.uniform(0, 2 * np.pi)), 1.0)
                        for _ in range(23)], cfg.workspace())
    vmax = float(robot.v_max or 5.0)         # the benchmark robot is capped
    res = {"linear_23": ics_check_figures(cfg, lin, _states_near(lin, a.states, rng, vmax), a.reference_states, 3)}
    # (2) the benchmark's t_F = 5 s world model
    sc = make_scenario(cfg, a.seed)
    bw = world_model(sc.truth(30.0), 5.0)
    bstates = _states_near(bw, a.states, rng, vmax)
    res["benchmark_tf5"] = ics_check_figures(cfg, bw, bstates, a.reference_states)
    res["check_bound_tf5"] = check_cost_bound(cfg, bw, bstates, res["benchmark_tf5"]["fast_us_median"])
    res["models_tf5"] = model_figures(bw, bstates)
    res["decisions_tf5"] = decision_figures(cfg, a.seed, 5.0, a.steps,
                                            ("TVDW", "NLVO", "ICS-AVOID", "ORCA", "CBF-QP", "DWA", "MPC"))
    res["filter_tf5"] = filter_figures(cfg, a.seed, 5.0, a.steps // 2)
    if a.scaling_steps > 0:
        res["scaling"] = scaling_figures(a.seed, a.scaling_steps)
    if a.map_states > 0:
        res["map_4000"] = map_figures(a.map_states, a.seed)
    if a.indoor_steps > 0:
        res["indoor"] = indoor_figures(a.seed, a.indoor_steps)
    if a.crowd_steps > 0:
        res["crowd_students03"] = crowd_figures("students03", a.crowd_steps)
    if a.goals_steps > 0:
        res["goals"] = goals_figures(a.seed, a.goals_steps, inf_steps=max(a.goals_steps // 4, 20))
        if not a.no_first_call:
            res["first_call"] = first_call_figures()
    print("| ICS check | fast median (us) | fast p99 (us) | numpy engine median (us) | reference median (us) "
          "| fast / reference | verdicts agree | ICS_E share |")
    print("|---|---|---|---|---|---|---|---|")
    for k in ("linear_23", "benchmark_tf5"):
        r = res[k]
        print(f"| {k} | {r['fast_us_median']:.0f} | {r['fast_us_p99']:.0f} | {r['numpy_us_median']:.0f} | "
              f"{r['reference_us_median']:.0f} | {r['speedup_median']:.1f}x | {r['verdicts_agree']}/{r['reference_states']} "
              f"| {r['ics_share']:.1%} |")
    print()
    r = res["check_bound_tf5"]
    print(f"lower bound on one check (benchmark t_F = 5 s world, {r['obstacles']} obstacles, {r['maneuvers']} "
          f"maneuvers): one interval test {r['ns_per_interval_test']:.1f} ns; a certified state >= N tests = "
          f"{r['bound_us_certified']:.3f} us, a state in ICS_E >= 1 test = {r['bound_us_ics']:.3f} us; median bound "
          f"{r['bound_us_median']:.3f} us; the engine's check {r['check_us_median']:.0f} us median = "
          f"{r['check_over_bound']:.0f}x the bound; check_many {r['check_many_us_per_state']:.1f} us per state = "
          f"{r['check_many_over_bound']:.0f}x the states' mean bound")
    print()
    print("| ICS check by robot model (benchmark t_F = 5 s world, same positions) | median (us) | p99 (us) "
          "| ICS_E share | median / point mass |")
    print("|---|---|---|---|---|")
    for k, r in res["models_tf5"].items():
        print(f"| {k} | {r['us_median']:.0f} | {r['us_p99']:.0f} | {r['ics_share']:.1%} | {r['over_point']:.2f}x |")
    print()
    print("| decision (t_F = 5 s, the same states of a real run, one process) | median (ms) | p99 (ms) "
          "| median / ICS-AVOID's |")
    print("|---|---|---|---|")
    base = res["decisions_tf5"]["ICS-AVOID"]["ms_median"]
    for k, r in res["decisions_tf5"].items():
        print(f"| {k} | {r['ms_median']:.2f} | {r['ms_p99']:.2f} | {r['ms_median'] / base:.2f} |")
    print()
    print("| safety filter (t_F = 5 s) | calls | median (ms) | p99 (ms) |")
    print("|---|---|---|---|")
    for k in ("nominal_admissible", "corrected"):
        r = res["filter_tf5"][k]
        if r["calls"]:
            print(f"| {k} | {r['calls']} | {r['ms_median']:.2f} | {r['ms_p99']:.2f} |")
    print(f"(state in ICS_E, best effort: {res['filter_tf5']['in_ics_e']} calls)")
    if "scaling" in res:
        print()
        print("| ICS-AVOID decision vs | value | median (ms) | p99 (ms) |")
        print("|---|---|---|---|")
        for axis in ("obstacles", "t_f"):
            for k, r in res["scaling"][axis].items():
                print(f"| {axis} | {k} | {r['ms_median']:.2f} | {r['ms_p99']:.2f} |")
    if "map_4000" in res:
        r = res["map_4000"]
        print()
        print(f"| ICS check on a 4000 x 4000 cell map ({r['rectangles']} rectangles, merged in {r['merge_s']:.2f} s) "
              "| median (us) | p99 (us) | vectorised median (us) | ICS_E share | verdicts agree |")
        print("|---|---|---|---|---|---|")
        for k in ("map", "map_and_23_movers"):
            print(f"| {k} | {r[k]['us_median']:.0f} | {r[k]['us_p99']:.0f} | {r[k]['vectorised_us_median']:.0f} | "
                  f"{r[k]['ics_share']:.1%} | {r[k]['verdicts_agree']}/{a.map_states} |")
    if "indoor" in res:
        r = res["indoor"]
        print()
        print(f"| indoor office ({r['polygons']} polygons, {r['people']} people, t_F = 5 s, {r['steps']} states of a run) "
              "| median | p99 |")
        print("|---|---|---|")
        for k in ("check", "check_vectorised"):
            print(f"| ICS {k} (us) | {r[k]['us_median']:.0f} | {r[k]['us_p99']:.0f} |")
        for k in ("TVDW", "NLVO", "ICS-AVOID"):
            print(f"| {k} decision (ms) | {r[k]['ms_median']:.2f} | {r[k]['ms_p99']:.2f} |")
    if "crowd_students03" in res:
        print()
        print("| ICS-AVOID on students03 (t_F = 0, growth 0.5 m/s), model + decision | median (ms) | p99 (ms) "
              "| people (median) | no admissible |")
        print("|---|---|---|---|---|")
        for k, r in res["crowd_students03"].items():
            print(f"| {k} | {r['ms_median']:.2f} | {r['ms_p99']:.2f} | {r['people_median']:.0f} | "
                  f"{r['no_admissible']}/{r['steps']} |")
    if "goals" in res:
        g = res["goals"]["ics_vs_orca"]
        print()
        print(f"| speed goals (docs/contract.md §17) | median | p99 |")
        print("|---|---|---|")
        print(f"| ICS-AVOID decision, t_F = 5 s, {g['states']} states, interleaved with ORCA (ms) | "
              f"{g['ics_ms_median']:.3f} | {g['ics_ms_p99']:.2f} |")
        print(f"| ORCA (pyrvo) decision, the same states (ms) | {g['orca_ms_median']:.3f} | {g['orca_ms_p99']:.2f} |")
        print(f"| ICS-AVOID / ORCA, medians | {g['ratio_median']:.2f}x | |")
        print(f"| of ICS-AVOID's decision: preparing the fresh model (ms) | {g['prepare_ms_median']:.3f} | |")
        print(f"| of ICS-AVOID's decision: the compiled scan (ms) | {g['scan_ms_median']:.3f} | |")
        k = [x for x in res["goals"] if x.startswith("inf_")][0]
        r = res["goals"][k]
        print(f"| ICS-AVOID decision, t_F = inf, {k[4:]} obstacles (ms) | {r['ms_median']:.2f} | {r['ms_p99']:.2f} |")
        for label, r in res["goals"]["check_many"].items():
            print(f"| check_many, {label} ({r['states']} states): states per second, {r['threads']} threads "
                  f"(one thread) | {r['states_per_s']:.0f} ({r['states_per_s_one_thread']:.0f}) | |")
        for label, r in res.get("first_call", {}).items():
            extra = f" (the precompile itself: {r['precompile_s']:.1f} s)" if "precompile_s" in r else ""
            print(f"| first call, {label.replace('_', ' ')}: imports + first check + first decision (s) | "
                  f"{r['imports_s']:.2f} + {r['first_check_s']:.2f} + {r['first_decide_s']:.2f} | process "
                  f"{r['process_s']:.2f} s{extra} |")
    write_atomic(a.out / "perf.json", json.dumps(res, indent=1))
    print(f"\nwritten: {a.out / 'perf.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
