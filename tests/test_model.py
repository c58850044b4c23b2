"""Robot, workspace and predictions: the model of docs/contract.md §3."""

import dataclasses
import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar
from hypothesis import given, settings, strategies as st

import safety as S
from safety import strategies as sst


def test_step_is_exact_zero_order_hold():
    r = S.PointMass(0.5, 3.0, 0.1, 5.0)
    s = r.step([1.0, 2.0, 0.5, -1.0], [3.0, 0.0])
    assert s == pytest.approx([1.0 + 0.05 + 0.015, 2.0 - 0.1, 0.8, -1.0], abs=1e-15)


def test_step_lands_exactly_at_rest_when_velocity_cancels():
    r = S.PointMass(0.5, 4.0, 0.1)
    v = np.array([0.3, 0.1])
    u = -v / 0.1
    s = r.step([0, 0, *v], u)
    assert s[2] == 0.0 and s[3] == 0.0


def test_step_refuses_control_over_a_max():
    r = S.PointMass(0.5, 3.0, 0.1)
    with pytest.raises(S.InvalidInputError, match="control"):
        r.step([0, 0, 0, 0], [3.0, 0.1])


def test_values_are_immutable():
    r = S.PointMass(0.5, 3.0, 0.1)
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.radius = 1.0  # type: ignore[misc]
    p = S.LinearPrediction([0, 0], [1, 0], 1.0)
    with pytest.raises(ValueError):
        p.position0[0] = 5.0


@given(sst.predictions(max_speed=6.0), st.lists(st.floats(0, 30), min_size=2, max_size=20))
def test_speed_bound_is_a_lipschitz_constant(pred, ts):
    t = np.array(sorted(ts))
    b = pred.positions(t)
    moved = np.hypot(*np.diff(b, axis=0).T)
    assert np.all(moved <= pred.speed_bound * np.diff(t) + 1e-9)


@given(sst.predictions(), st.floats(0, 10), st.lists(st.floats(0, 20), min_size=1, max_size=10))
def test_shifted_prediction_is_the_same_motion(pred, dt, ts):
    t = np.array(ts)
    sh = pred.shifted(dt)
    assert np.allclose(sh.positions(t), pred.positions(t + dt), atol=1e-9)
    # the re-based first sample b(dt) is interpolated, so the first segment's speed may exceed the
    # true one by its rounding (a few ulps of the coordinates) over its duration - nothing more
    slack = 1e-12
    if isinstance(sh, S.SampledPrediction) and sh.times.shape[0] > 1:
        slack += 8 * np.spacing(float(np.abs(pred.samples).max()) + 1.0) / sh.times[1]
    assert sh.speed_bound <= pred.speed_bound + slack


@given(sst.worlds(max_obstacles=6), st.lists(st.floats(0, 40), min_size=1, max_size=30))
def test_compiled_centres_are_each_predictions_own_positions_bit_for_bit(world, ts):
    """``WorldModel.centres`` evaluates the built-in kinds in compiled code (the fast engine's grid);
    it must give exactly what each prediction's ``positions`` gives."""
    for t in (np.sort(np.array(ts)), np.array(ts)):   # rising times (swept) and any order (searched)
        want = np.stack([o.positions(t) for o in world.obstacles]) if world.obstacles else np.zeros((0, len(t), 2))
        assert world.centres(t).tobytes() == want.tobytes()
    assert world._cache["motion"] is not None         # the compiled path was taken


@given(st.integers(1, 60), st.integers(1, 8), st.floats(0.05, 0.5), st.integers(0, 2**32 - 1))
def test_compiled_centres_on_a_grid_through_the_knots_bit_for_bit(n, m, dt, seed):
    """The engine's grid ``p dt + i h`` (``h = dt / m``) lands on sampled knots at multiples of
    ``dt`` (a benchmark's predictions), past ``t_F`` and on repeated times: the compiled sweep gives
    exactly each prediction's ``positions`` there too."""
    rng = np.random.default_rng(seed)
    knots = np.arange(n) * dt
    obs = [S.SampledPrediction(knots, np.cumsum(rng.normal(0.0, 0.1, (n, 2)), axis=0), 0.5,
                               tail_velocity=rng.normal(0.0, 1.0, 2)) for _ in range(3)]
    w = S.WorldModel(obs + [S.LinearPrediction([1.0, -2.0], [0.5, 0.25], 0.4)])
    P = n + 3
    h = dt / m
    t = np.append((np.arange(P)[:, None] * dt + np.arange(m)[None, :] * h).ravel(), P * dt)
    t = np.sort(np.concatenate([t, t[::3]]))            # repeated times: still rising
    assert np.all(np.diff(t) >= 0.0) and np.any(np.diff(t) == 0.0)
    want = np.stack([o.positions(t) for o in w.obstacles])
    assert w.centres(t).tobytes() == want.tobytes()


def test_a_subclassed_prediction_is_evaluated_by_its_own_method():
    class Wobbly(S.LinearPrediction):
        def positions(self, times):
            return super().positions(times) + 0.1
    w = S.WorldModel([Wobbly([0, 0], [1, 0], 1.0), S.LinearPrediction([0, 0], [1, 0], 1.0)])
    c = w.centres(np.array([0.0, 1.0]))
    assert w._cache["motion"] is None                 # not the compiled path
    assert np.array_equal(c[0], c[1] + 0.1)


@given(sst.predictions(), st.tuples(st.floats(-5, 25), st.floats(-5, 25)), st.floats(0, 8))
def test_trace_distance_is_exact(pred, point, t0):
    """Exact distance to {b(t): t >= t0}: never above the truth, and equal to it.

    Truth: dense samples (step 2.5e-4 s at <= 6 m/s, so within 1.5 mm) over the
    known part; beyond, the motion is linear, |p - b(t)| is convex in t and a
    bounded Brent search finds its minimum; a periodic trace is the whole path,
    sampled densely by arc length.
    """
    p = np.array(point)
    d = float(pred.trace_distances(p[None, :], np.array([t0]))[0])
    if isinstance(pred, S.PeriodicPrediction):
        if pred.speed == 0.0:
            pts = pred.positions(np.zeros(1))
        else:
            pts = pred.arc_points(np.linspace(0.0, pred.length, 400001))
        gap = 0.5 * pred.length / 400000
        truth = float(np.hypot(*(pts - p).T).min())
    else:
        t_lin = t0 if isinstance(pred, S.LinearPrediction) else max(t0, pred.horizon)
        ts = np.linspace(t0, t_lin, max(2, int((t_lin - t0) / 2.5e-4)))
        truth = float(np.hypot(*(pred.positions(ts) - p).T).min())
        gap = 6.0 * 2.5e-4
        f = lambda t: float(np.hypot(*(pred.position(t) - p)))
        vel = pred.velocity if isinstance(pred, S.LinearPrediction) else pred.tail_velocity
        speed = float(np.hypot(*vel))
        span = 10.0 * (f(t_lin) + 1.0) / max(speed, 1e-300)  # past the closest approach
        if speed == 0.0:
            truth = min(truth, f(t_lin))       # at rest from t_lin on
        elif span < 1e300:
            res = minimize_scalar(f, bounds=(t_lin, t_lin + span), method="bounded",
                                  options={"xatol": 1e-12 * span, "maxiter": 2000})
            truth = min(truth, res.fun, f(t_lin))
        else:
            # so slow that the closest approach lies beyond any representable time: the trace is
            # still the whole ray, whose distance is plain geometry (direction vel / |vel|)
            o, dirn = pred.position(t_lin), np.asarray(vel) / speed
            q = p - o
            truth = min(truth, float(np.hypot(*(q - max(0.0, float(q @ dirn)) * dirn))))
        gap = max(gap, 1e-6)
    assert d <= truth + 1e-9
    assert truth <= d + gap


@pytest.mark.parametrize("speed", [2.585740550142861e-217, 4.6080473e-148, 1e-300, 1.283391229504907e-309])
def test_trace_of_a_very_slow_obstacle_is_still_the_whole_ray(speed):
    """|v|^2 underflows to 0 here, yet the obstacle does reach (1, 0) eventually: distance 0, not 1.
    (Found by Hypothesis in CI; the reference and the fast engine both handle it.)"""
    pred = S.LinearPrediction([0.0, 0.0], [speed, 0.0], 1.0)
    assert float(pred.trace_distances(np.array([[1.0, 0.0]]), np.array([0.0]))[0]) == 0.0
    world = S.WorldModel([pred])
    r = S.PointMass(0.5, 3.0, 0.1)
    assert S.ICSChecker(r).maneuver_clearance([1.0, 0.0, 0.0, 0.0], (0, 0), world) < 0
    from proofs import ReferenceChecker
    assert ReferenceChecker(r).maneuver_clearance([1.0, 0.0, 0.0, 0.0], (0, 0), world) < 0


def test_sampled_prediction_interpolates_then_extrapolates():
    p = S.SampledPrediction([0, 1, 2], [[0, 0], [1, 0], [1, 1]], 0.5)
    assert p.positions(np.array([0.5, 1.5, 4.0])) == pytest.approx(np.array([[0.5, 0], [1, 0.5], [1, 3]]))
    assert p.speed_bound == 1.0 and p.horizon == 2.0
    assert float(p.trace_distances(np.array([[3.0, 10.0]]), np.array([0.0]))[0]) == pytest.approx(2.0)


def test_periodic_prediction_goes_round_at_constant_speed():
    p = S.PeriodicPrediction([[0, 0], [2, 0], [2, 2], [0, 2]], speed=1.0, radius=0.5, phase=1.0)
    assert p.length == 8.0
    assert p.positions(np.array([0.0, 1.0, 2.0, 8.0])) == pytest.approx(np.array([[1, 0], [2, 0], [2, 1], [1, 0]]))
    assert float(p.trace_distances(np.array([[1.0, 1.0]]), np.array([50.0]))[0]) == pytest.approx(1.0)


@given(sst.worlds())
def test_world_model_round_trips_through_dict(world):
    again = S.WorldModel.from_dict(world.to_dict())
    assert again.to_dict() == world.to_dict() and again.digest() == world.digest()


def test_public_surfaces_are_declared():
    import proofs
    import schemes
    from safety import strategies
    for mod in (S, proofs, schemes, strategies):
        assert mod.__all__ and all(hasattr(mod, name) for name in mod.__all__), mod.__name__
    # the math core imports no plotting, CLI or executor code
    import sys
    import subprocess
    code = ("import sys, safety, proofs, schemes; bad = [m for m in ('matplotlib', 'argparse', 'concurrent.futures', "
            "'benchmarks') if m in sys.modules]; print(bad)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "[]", out


@given(sst.worlds(max_obstacles=6, kinds=("linear", "sampled")))
def test_packed_traces_from_the_motion_arrays_equal_the_generic_packing(world):
    """The fast engine packs linear and sampled traces straight from the model's motion arrays;
    the result must equal packing each prediction's ``trace_pieces``."""
    from safety.checker import _Pack
    if not world.obstacles:
        return
    world.centres(np.zeros(1))
    fast = _Pack.build(world)
    world._cache["motion"] = None       # forces the generic packing
    slow = _Pack.build(world)
    for name in fast.__dataclass_fields__:
        a, b = getattr(fast, name), getattr(slow, name)
        assert a.shape == b.shape and a.dtype.kind == b.dtype.kind and np.array_equal(a, b), name


@given(sst.worlds(max_obstacles=6), st.floats(0, 10))
def test_speed_bounds_from_t0_compiled_equal_each_predictions(world, t0):
    from safety.checker import _speeds_from
    world.centres(np.zeros(1))           # the motion arrays, for the compiled pass
    assert np.array_equal(_speeds_from(world, t0), np.array([o.speed_bound_from(t0) for o in world.obstacles], float))


@settings(max_examples=60)
@given(st.integers(0, 10_000), st.integers(3, 400), st.floats(0.0, 50.0), st.floats(0.0, 20.0))
def test_compiled_rest_distances_with_chunked_boxes_are_exact(seed, vertices, enough, t0):
    """The compiled rest-phase distance (T2) with its chunk and super-chunk boxes: exact (against each
    prediction's own trace_distances) when the distance is at most ``enough``; otherwise a lower
    bound above ``enough`` - on closed paths of up to 400 edges (many boxes) and sampled traces."""
    from safety import _kernel
    rng = np.random.default_rng(seed)
    obs = []
    for _ in range(4):
        ang = np.sort(rng.uniform(0, 2 * np.pi, vertices))
        rad = rng.uniform(5, 30, vertices)
        c = rng.uniform(20, 80, 2)
        pts = c + np.stack([rad * np.cos(ang), rad * np.sin(ang)], 1)
        obs.append(S.PeriodicPrediction(pts, rng.uniform(0.5, 5.0), 1.0, phase=rng.uniform(0, 10)))
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 0.5, min(vertices, 60)))])
    steps = rng.uniform(-5.0, 5.0, (len(t) - 1, 2)) * np.diff(t)[:, None]      # below 8 m/s
    obs.append(S.SampledPrediction(t, rng.uniform(30, 70, 2) + np.vstack([np.zeros(2), np.cumsum(steps, 0)]), 1.0))
    world = S.WorldModel(obs)
    chk = S.ICSChecker(S.PointMass(0.5, 3.0, 0.1, 5.0))
    trace = chk._compiled_world(world, 10)[-1]
    for p in rng.uniform(0, 100, (20, 2)):
        exact = _kernel.rest_distances(float(p[0]), float(p[1]), t0, *trace)
        for i, o in enumerate(obs):
            ref = float(o.trace_distances(p[None, :], np.array([t0]))[0])
            assert exact[i] == pytest.approx(ref, abs=1e-9)
            got = _kernel._trace_distance(i, float(p[0]), float(p[1]), t0, enough, *trace)
            if ref <= enough:
                assert got == exact[i]                      # the same arithmetic, nothing left out
            else:
                assert enough < got <= ref + 1e-9
            # the verdict's early exit (qR, qm): stops at a distance d with d - qR <= qm, never misses one
            R, margin = 0.5, enough - 0.5
            quick = _kernel._trace_distance(i, float(p[0]), float(p[1]), t0, R + margin, *trace, R, margin)
            if got - R <= margin:
                assert quick - R <= margin and quick >= exact[i]
            else:
                assert quick == got
            # a later trace is a part of an earlier one: never nearer (the closed-form stop point's
            # proof of a rest failure uses a time no earlier than the stop, safety._kernel.check_kernel)
            later = _kernel.rest_distances(float(p[0]), float(p[1]), t0 + 1.7, *trace)
            assert later[i] >= exact[i] - 1e-9
        # the verdict form (first failure, last failing obstacle first) against the clearance
        Rr = np.full(len(obs), 0.7)
        clear = _kernel._rest_clearance(float(p[0]), float(p[1]), t0, Rr, 1e-6, *trace)
        for hot in (-1, 0, len(obs) - 1):
            fails, c = _kernel._rest_fails(float(p[0]), float(p[1]), t0, Rr, 1e-6, np.array([hot]), *trace)
            assert fails == (not clear > 1e-6)
            if not fails:
                assert c == clear


def _fresh(world):
    return S.WorldModel(list(world.obstacles) + list(world.statics), world.workspace)


def _same_bits(a, b) -> bool:
    """Equal arrays (or nested tuples of them, and scalars) bit for bit, dtypes and shapes included."""
    if isinstance(a, tuple) or isinstance(b, tuple):
        return type(a) is type(b) and len(a) == len(b) and all(_same_bits(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    return type(a) is type(b) and (a == b or (a != a and b != b))


@settings(max_examples=150)
@given(st.one_of(sst.worlds(max_obstacles=7, kinds=("linear", "sampled")),
                 sst.worlds(max_obstacles=7, kinds=("linear", "sampled"), growth=(0.0, 1.5), uncapped=True),
                 sst.worlds(max_obstacles=7), sst.worlds(max_obstacles=7, growth=(0.0, 1.5), uncapped=True),
                 sst.worlds(max_obstacles=5, max_polygons=2)),
       st.integers(1, 90), st.sampled_from(["ics", "passive"]), st.sampled_from([0.05, 0.1, 0.25]))
def test_the_fresh_models_compiled_preparation_is_the_stepwise_one_bit_for_bit(world, periods, notion, dt):
    """ICSChecker._prepare_fresh (one compiled pass, safety._kernel.prepare_world) fills the model's
    cache with what _frame, _Pack.build, _compiled_world and _speeds_from compute step by step: the
    grid, the centres, the speed bounds, the radii's growth, the packed traces, the kernel's trace
    data (chunk boxes included) and the speed bounds from dt on - every array bit for bit, for every
    built-in kind (periodic ones against their own trace_pieces, moving or not)."""
    from safety import checker as CK
    chk = S.ICSChecker(S.PointMass(0.4, 2.0, dt, 3.0), notion=notion)
    from safety import _kernel as K
    fast, slow = _fresh(world), _fresh(world)
    calls = []
    real_pw = K.prepare_world
    K.prepare_world = lambda *a: calls.append(1) or real_pw(*a)
    try:
        got = chk._compiled_world(fast, periods)
    finally:
        K.prepare_world = real_pw
    w_fast = CK._speeds_from(fast, chk.robot.dt)
    real = CK.ICSChecker._prepare_fresh
    CK.ICSChecker._prepare_fresh = lambda self, w, p: None
    try:
        want = chk._compiled_world(slow, periods)
        w_slow = CK._speeds_from(slow, chk.robot.dt)
    finally:
        CK.ICSChecker._prepare_fresh = real
    assert _same_bits(got, want) and _same_bits(w_fast, w_slow)
    for key in slow._cache:
        if key == "static index" or (isinstance(key, tuple) and key[0] == "static"):
            continue
        a, b = fast._cache.get(key), slow._cache[key]
        if isinstance(b, CK._Pack):
            assert isinstance(a, CK._Pack)
            a, b = dataclasses.astuple(a), dataclasses.astuple(b)
        assert _same_bits(a, b), key
    taken = bool(world.obstacles)
    assert len(calls) == (1 if taken else 0)      # the compiled preparation ran exactly where it applies


@settings(max_examples=200)
@given(st.one_of(sst.worlds(max_obstacles=12, max_speed=6.0),
                 sst.worlds(max_obstacles=8, growth=(0.0, 1.5), uncapped=True)), st.data())
def test_the_boxed_broad_phase_is_the_broad_phase_bit_for_bit(world, data):
    """safety._kernel.cull_boxed (the scans' and batches' broad phase: a box bound per obstacle over
    the checks' window, a sample bound only where the box cannot decide) keeps the same obstacles, in
    the same order, and reports the same least bound of those left out as cull, bit for bit - with
    growing radii, boxes over a longer window than the check reads, any margin."""
    from safety import _kernel
    if not world.obstacles:
        return
    robot = S.PointMass(0.3, 2.0, 0.1, data.draw(st.sampled_from([1.5, 4.0])))
    periods = data.draw(st.integers(2, 30))
    B, w, R, rho = S.ICSChecker(robot)._compiled_world(world, periods + 1)[:4]
    g0 = data.draw(st.integers(0, 4))
    G = min(periods * 4 + 1, B.shape[1] - g0)
    Gw = data.draw(st.integers(G, B.shape[1] - g0))
    wb = _kernel.window_boxes(B, rho, g0, Gw)
    o = data.draw(st.sampled_from(list(world.obstacles)))
    p = o.position(0.0) + np.array(data.draw(st.tuples(st.floats(-6, 6), st.floats(-6, 6))))
    S_, D_ = _kernel.reach(data.draw(st.floats(0.0, 1.5)), robot.a_max, robot.dt, robot.v_max, data.draw(st.integers(0, 8)))
    margin = data.draw(st.sampled_from([1e-6, 0.05, 1.0, -0.5]))
    act1, act2 = np.full(len(R), -1), np.full(len(R), -1)
    n1, low1 = _kernel.cull(float(p[0]), float(p[1]), S_, D_, g0, G, B, w, R, rho, margin, 0.025, act1)
    n2, low2 = _kernel.cull_boxed(float(p[0]), float(p[1]), S_, D_, g0, G, B, w, R, rho, margin, 0.025, act2, wb)
    assert n1 == n2 and np.array_equal(act1, act2)
    assert np.float64(low1).tobytes() == np.float64(low2).tobytes()


@settings(max_examples=200)
@given(st.one_of(sst.worlds(max_obstacles=12, max_speed=8.0), sst.worlds(max_obstacles=8, growth=(0.0, 1.5)),
                 sst.worlds(max_obstacles=6, max_polygons=2)), st.data())
def test_the_resting_window_clearance_with_its_broad_phase_is_exact(world, data):
    """A robot at rest staying at rest (ICS-AVOID's scan): stationary_clearance with the broad phase of
    the compiled engine's grid (centres at t = 0, speed plus growth bounds, rest radii) gives the
    value without it, bit for bit - obstacles taken nearest bound first, the far ones left out."""
    from safety.checker import stationary_clearance
    if not world.obstacles:
        return
    robot = S.PointMass(0.3, 2.0, data.draw(st.sampled_from([0.1, 0.5, 2.0])), 3.0)
    chk = S.ICSChecker(robot)
    B, w, R, rho, Rr = chk._compiled_world(world, 4)[:5]
    o = data.draw(st.sampled_from(list(world.obstacles)))
    p = o.position(0.0) + np.array(data.draw(st.tuples(st.floats(-8, 8), st.floats(-8, 8))))
    plain = stationary_clearance(robot, p, world, robot.dt)
    fast = stationary_clearance(robot, p, world, robot.dt, (B[:, 0], w, Rr))
    assert np.float64(plain).tobytes() == np.float64(fast).tobytes()
