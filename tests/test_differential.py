"""docs/contract.md §5: the fast engine's verdicts equal the reference checker's on every input.

Verdicts must be identical; the fast witness must be certified by the reference,
and the fast clearance must be a lower bound of the reference's c(e).
"""

import math

import numpy as np
from hypothesis import given, settings, strategies as st

import safety as S
from proofs import ReferenceChecker
from safety import strategies as sst


def _agree(robot, fam, world, s, hint=None, substeps=4, at=0):
    """Both fast engines - compiled (safety._kernel, with its broad phase and early exit) and
    vectorised numpy - against the reference, for ``s`` reached at model time ``at dt``."""
    ref = ReferenceChecker(robot, fam, substeps=substeps)
    t0 = at * robot.dt
    b = ref.check(s, world, t0=t0)
    for compiled in (True, False):
        fast = S.ICSChecker(robot, fam, substeps=substeps, compiled=compiled)
        a = fast.check(s, world, hint=hint, at_period=at)
        assert a.is_ics == b.is_ics, (compiled, s, a, b)
        if not a.is_ics:
            c = ref.maneuver_clearance(s, a.witness, world, t0)
            assert c > ref.margin
            assert a.clearance <= c + 1e-9
    return a


@settings(max_examples=400)
@given(sst.robots(), sst.worlds(max_obstacles=5, max_speed=8.0), st.data())
def test_fast_equals_reference(robot, world, data):
    fam = S.BrakingManeuvers(data.draw(st.integers(1, 16)), data.draw(st.integers(0, 6)))
    s = data.draw(sst.states(robot, world))
    hint = data.draw(st.none() | st.sampled_from(fam.maneuvers))
    _agree(robot, fam, world, s, hint, substeps=data.draw(st.integers(1, 6)), at=data.draw(st.integers(0, 3)))


def test_a_later_start_uses_the_speed_bound_still_ahead():
    """Regression (found by the compiled-vs-vectorised scheme property): an obstacle fast only in
    the past. At t0 = dt its speed bound is that of the segments still ahead - as on the shifted
    model - so the check at t0 and the check on the shifted model agree, with the reference."""
    robot = S.PointMass(0.3125, 1.0, 0.18359375, 3.0)
    fast_then_slow = S.SampledPrediction([0.0, 0.09375, 0.1796875, 0.25, 0.5],
                                         [[2.25, 0], [2.25, 0], [2.48632812, 0], [2.55664062, 0], [2.80664062, 0]],
                                         1.3125, [1.0, 0.0])
    assert fast_then_slow.speed_bound > 2.7 and fast_then_slow.speed_bound_from(robot.dt) == 1.0
    world = S.WorldModel([S.LinearPrediction((0.0, 0.0), (0.0, 0.0), 1.0), fast_then_slow])
    fam = S.BrakingManeuvers(4, 1)
    ref = ReferenceChecker(robot, fam)
    for s in ([4.25, 0, 0, 0], [4.266853332519531, 0.0, 0.18359375, 0.0], [4.4, 0.3, -0.5, 0.0]):
        for compiled in (True, False):
            fast = S.ICSChecker(robot, fam, compiled=compiled)
            a, b = fast.check(s, world, at_period=1), fast.check(s, world.shifted(robot.dt))
            assert a.is_ics == b.is_ics == ref.check(s, world, t0=robot.dt).is_ics
            t_a = fast._check_compiled(np.array(s, float), world, None, latest=True, at=1)
            t_b = fast._check_compiled(np.array(s, float), world.shifted(robot.dt), None, latest=True)
            assert t_a == t_b


@given(sst.sampled_predictions(), st.floats(0, 10))
def test_speed_bound_from_bounds_the_motion_still_ahead(pred, t0):
    t = t0 + np.linspace(0.0, 12.0, 2401)
    p = pred.positions(t)
    v = np.hypot(*np.diff(p, axis=0).T) / np.diff(t)
    w = pred.speed_bound_from(t0)
    assert w <= pred.speed_bound and np.all(v <= w * (1 + 1e-9) + 1e-9)
    assert abs(pred.shifted(t0).speed_bound - w) <= 1e-9 * (1 + w) + 8 * np.spacing(float(np.abs(pred.samples).max()) + 1.0) / max(1e-300, float(np.diff(pred.times).min()) if len(pred.times) > 1 else 1.0)


@settings(max_examples=200)
@given(sst.robots(), sst.worlds(max_obstacles=5, max_speed=8.0), st.data())
def test_a_later_start_is_the_shifted_model(robot, world, data):
    """check(s, world, at_period=n) answers check(s, world.shifted(n dt)) - the same question
    without re-basing the predictions - in both engines."""
    fam = S.BrakingManeuvers(data.draw(st.integers(1, 12)), data.draw(st.integers(0, 5)))
    s = data.draw(sst.states(robot, world))
    n = data.draw(st.integers(1, 4))
    shifted = world.shifted(n * robot.dt)
    for compiled in (True, False):
        fast = S.ICSChecker(robot, fam, compiled=compiled)
        a, b = fast.check(s, world, at_period=n), fast.check(s, shifted)
        assert a.is_ics == b.is_ics
        if not a.is_ics:
            assert ReferenceChecker(robot, fam).maneuver_clearance(s, a.witness, shifted) > fast.margin


def test_fast_equals_reference_on_many_benchmark_like_states():
    """2000 states near 8 obstacles of all kinds in a closed 40 m x 40 m box (seeded)."""
    rng = np.random.default_rng(12345)
    robot = S.PointMass(0.5, 3.0, 0.1, 5.0)
    fam = S.BrakingManeuvers(8, 4)
    ics = 0
    for trial in range(40):
        obs = []
        for _ in range(8):
            kind = rng.integers(3)
            p = rng.uniform(0, 40, 2)
            if kind == 0:
                obs.append(S.LinearPrediction(p, rng.uniform(-6, 6, 2), rng.uniform(0.5, 1.5)))
            elif kind == 1:
                t = np.concatenate([[0.0], np.sort(rng.uniform(0, 3, 4))])
                steps = rng.uniform(-6, 6, (4, 2)) * np.diff(t)[:, None]
                obs.append(S.SampledPrediction(t, np.vstack([p, p + np.cumsum(steps, axis=0)]), 1.0))
            else:
                obs.append(S.PeriodicPrediction(rng.uniform(0, 40, (5, 2)), rng.uniform(0, 8), 1.0, rng.uniform(0, 50)))
        world = S.WorldModel(obs, S.Workspace(0, 0, 40, 40))
        for _ in range(50):
            c = obs[rng.integers(len(obs))].position(0.0) + rng.normal(0, 3, 2)
            ang = rng.uniform(0, 2 * np.pi)
            s = np.array([*c, *(rng.uniform(0, 5) * np.array([np.cos(ang), np.sin(ang)]))])
            ics += _agree(robot, fam, world, s, at=int(rng.integers(0, 3))).is_ics
    assert 0 < ics < 2000  # both kinds of verdict were exercised


@settings(max_examples=150)
@given(sst.robots(), sst.worlds(max_obstacles=5, max_speed=8.0), st.data())
def test_batched_checks_equal_the_reference(robot, world, data):
    """check_many (vectorised across states, used by ICS-AVOID) gives the reference's verdicts."""
    fam = S.BrakingManeuvers(data.draw(st.integers(1, 12)), data.draw(st.integers(0, 5)))
    states = np.array([data.draw(sst.states(robot, world)) for _ in range(data.draw(st.integers(1, 5)))])
    fast = S.ICSChecker(robot, fam, compiled=False)    # the vectorised batch path
    ref = ReferenceChecker(robot, fam)
    for s, v in zip(states, fast.check_many(states, world, batch=data.draw(st.sampled_from([7, 1024])))):
        assert v.is_ics == ref.check(s, world).is_ics
        if not v.is_ics:
            assert ref.maneuver_clearance(s, v.witness, world) > ref.margin


@settings(max_examples=150)
@given(sst.robots(), sst.worlds(max_obstacles=5, max_speed=8.0), st.data())
def test_the_compiled_batch_equals_one_check_per_state(robot, world, data):
    """check_many's one compiled call for the batch gives, row by row, exactly what check gives
    (verdict, witness, clearance, maneuvers evaluated) - warm-started from the previous row's witness
    (the default) or cold (``warm=False``) -, at any model period, and the reference's verdicts. The
    batch repeats and perturbs its states, so that warm starts change witnesses and counts."""
    fam = S.BrakingManeuvers(data.draw(st.integers(1, 12)), data.draw(st.integers(0, 5)))
    base = [data.draw(sst.states(robot, world)) for _ in range(data.draw(st.integers(1, 8)))]
    states = np.array([b + data.draw(st.sampled_from([0.0, 1e-2, 0.3])) * np.array([1.0, -1.0, 0.0, 0.0])
                       for b in base for _ in range(data.draw(st.integers(1, 4)))])
    at = data.draw(st.integers(0, 3))
    warm = data.draw(st.booleans())
    batch = S.ICSChecker(robot, fam).check_many(states, world, at_period=at, warm=warm)
    one = S.ICSChecker(robot, fam)
    ref = ReferenceChecker(robot, fam)
    assert len(batch) == len(states)
    from safety.checker import WARM_BLOCK
    hint = None
    for c, (s, v) in enumerate(zip(states, batch)):
        if c % WARM_BLOCK == 0:
            hint = None                 # each block of WARM_BLOCK rows starts cold
        w = one.check(s, world, hint, at_period=at)
        assert (v.is_ics, v.witness, v.clearance, v.evaluated) == (w.is_ics, w.witness, w.clearance, w.evaluated)
        assert v == w and hash(v) == hash(w) and repr(v) == repr(w) and type(v) is S.Verdict
        hint = w.witness if warm else None
        if at == 0:
            assert v.is_ics == ref.check(s, world).is_ics


@settings(max_examples=25, deadline=None)
@given(sst.robots(), sst.worlds(max_obstacles=6, max_speed=8.0), st.sampled_from(["ics", "passive"]),
       st.integers(0, 2), st.integers(2, 5), st.data())
def test_a_batch_on_threads_equals_one_call(robot, world, notion, at, threads, data):
    """check_many on several threads (slices of the batch, each thread with its own probe memory)
    gives exactly what one call on the calling thread gives - verdict, witness, clearance, count -
    and each row what check gives; a batch of repeated and near-identical states too (the probe
    memory's hints then come from other slices)."""
    from safety.checker import PARALLEL_MIN, WARM_BLOCK
    base = np.array([data.draw(sst.states(robot, world)) for _ in range(data.draw(st.integers(4, 12)))])
    C = PARALLEL_MIN + data.draw(st.integers(0, 300))
    states = base[np.arange(C) % len(base)] + data.draw(st.sampled_from([0.0, 1e-3])) * np.sin(np.arange(C))[:, None]
    def t(v):
        return (v.is_ics, v.witness, v.clearance, v.evaluated)
    one = [t(v) for v in S.ICSChecker(robot, notion=notion).check_many(states, world, at_period=at, threads=1)]
    chk = S.ICSChecker(robot, notion=notion)
    for _ in range(2):                      # the second call starts from the hints the first kept
        many = [t(v) for v in chk.check_many(states, world, at_period=at, threads=threads)]
        assert many == one
    single = S.ICSChecker(robot, notion=notion)
    for c in range(0, C, 37):       # warm-started from the row before, except at a block's first row
        hint = None if c % WARM_BLOCK == 0 or one[c - 1][0] else one[c - 1][1]
        assert t(single.check(states[c], world, hint, at_period=at)) == one[c]
    cold = [t(v) for v in chk.check_many(states, world, at_period=at, threads=threads, warm=False)]
    for c in range(0, C, 41):
        assert t(single.check(states[c], world, at_period=at)) == cold[c]


@settings(max_examples=200)
@given(sst.robots(), st.lists(st.tuples(st.integers(0, 60), st.floats(0, 2 * np.pi), st.sampled_from([0, 1, -1]),
                                        st.floats(0.0, 1.0)), min_size=1, max_size=20))
def test_the_batch_period_counts_are_those_of_one_state(robot, rows):
    """The batch's period counts (vectorised, ``np.hypot``) are exactly the per-state ones
    (``math.hypot``), also at speeds that make the quotient under the ceiling an integer give or
    take an ulp (``n a dt`` in any direction), where the two hypots may differ in the last bit."""
    chk = S.ICSChecker(robot)
    vmax = robot.v_max if robot.v_max is not None else 20.0
    X = []
    for n, ang, ulp, frac in rows:
        sp = min(n * robot.a_max * robot.dt, vmax) if frac < 0.7 else frac * vmax
        sp = float(np.nextafter(sp, np.inf if ulp > 0 else -np.inf)) if ulp and sp > 0 else sp
        X.append([0.0, 0.0, sp * np.cos(ang), sp * np.sin(ang)])
    X = np.array(X)
    want = [chk._periods(math.hypot(float(vx), float(vy))) for vx, vy in X[:, 2:]]
    assert chk._periods_many(X).tolist() == want


def test_the_batch_names_the_first_row_out_of_range():
    import pytest
    robot = S.PointMass(0.5, 3.0, 0.1, 5.0)
    world = S.WorldModel([S.LinearPrediction([10.0, 0.0], [0.0, 1.0], 1.0)])
    states = np.zeros((4, 4))
    states[2, 0] = 2e4                                  # beyond MAX_COORDINATE
    with pytest.raises(S.InvalidInputError, match=r"states\[2\]"):
        S.ICSChecker(robot).check_many(states, world)
    # 1-ulp boundaries: numpy.hypot gives 100.0 where math.hypot (the per-state path) gives
    # 100.00000000000001 (speed limit), and a period count of 1000 where the per-state one is 1001
    for robot_b, row, why in ((S.PointMass(0.3, 50.0, 0.1, 100.0), [0.0, 0.0, 95.2424049790511, 30.477603150615753],
                               "speed"),
                              (S.PointMass(0.3, 1.0, 0.1, 100.0), [0.0, 0.0, 49.52763289594871, 84.33180645358037],
                               "periods")):
        with pytest.raises(S.InvalidInputError, match=why):
            S.ICSChecker(robot_b).check(row, world)
        with pytest.raises(S.InvalidInputError, match=why):
            S.ICSChecker(robot_b).check_many(np.array([[0.0, 0.0, 0.0, 0.0], row]), world)
    big = np.zeros((600, 4))                            # a large batch: the same rows, named
    big[450, 1] = -2e4
    with pytest.raises(S.InvalidInputError, match=r"states\[450\]"):
        S.ICSChecker(robot).check_many(big, world)
    big[450, 1] = 0.0
    for robot_b, row in ((S.PointMass(0.3, 50.0, 0.1, 100.0), [0.0, 0.0, 95.2424049790511, 30.477603150615753]),
                         (S.PointMass(0.3, 1.0, 0.1, 100.0), [0.0, 0.0, 49.52763289594871, 84.33180645358037])):
        big[300] = row
        with pytest.raises(S.InvalidInputError, match=r"states\[300\]"):
            S.ICSChecker(robot_b).check_many(big, world)
    fast = S.PointMass(0.5, 3.0, 0.1, None)             # uncapped: the swerves' top speed is checked
    st_fast = np.array([[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 99.99, 0.0]])
    with pytest.raises(S.InvalidInputError, match=r"swerves stay below"):
        S.ICSChecker(fast).check_many(st_fast, world)


@settings(max_examples=80)
@given(sst.robots(), sst.worlds(max_obstacles=4, max_speed=8.0), st.data())
def test_latest_failure_times_agree_between_engines(robot, world, data):
    """The best-effort rule (latest first collision over E(s')) is the same compiled or not."""
    fam = S.BrakingManeuvers(data.draw(st.integers(1, 8)), data.draw(st.integers(0, 4)))
    s = data.draw(sst.states(robot, world))
    controls = np.array([data.draw(sst.controls(robot)) for _ in range(3)])
    a = S.ICSChecker(robot, fam, compiled=True).latest_collision(s, controls, world)
    b = S.ICSChecker(robot, fam, compiled=False).latest_collision(s, controls, world)
    assert a == b


def test_borrowed_arrays_leave_the_callers_references_and_data_alone():
    """The compiled engine reads the model's arrays without reference counting
    (``safety._kernel.borrowed``: null meminfo, docs/choices.md "Borrowed arrays"): the data, shape
    and strides it sees are the caller's (an array, a read-only one, a nested tuple), and after
    checks, batches on two threads, scans, certificates and body checks every array the model holds
    has the reference count it had - a borrowed view that dropped a reference it never took, or
    kept one, changes it - and the results do not change when the calls are repeated."""
    import sys
    from numba import njit
    from safety._kernel import borrowed
    from safety.checker import PARALLEL_MIN

    @njit(cache=False)
    def seen(a, t):
        b, (c, k) = borrowed((a, t))
        return b.sum() + c.sum() + k, b.shape[0], b.strides[0], c.strides[1]

    a = np.arange(12.0)[::2]
    c = np.arange(6.0).reshape(2, 3)
    c.setflags(write=False)
    before = (sys.getrefcount(a), sys.getrefcount(c))
    for _ in range(50):
        assert seen(a, (c, 7)) == (a.sum() + c.sum() + 7, 6, 16, 8)
    assert (sys.getrefcount(a), sys.getrefcount(c)) == before

    world = S.WorldModel([S.LinearPrediction((4.0, 0.5 * i - 2.0), (-1.0, 0.1 * i), 0.4) for i in range(6)]
                         + [S.SampledPrediction([0.0, 1.0, 2.0], [[-3.0, 3.0], [-2.0, 2.0], [-2.0, 0.5]], 0.5,
                                                [0.3, -0.2])], S.Workspace(-10, -10, 10, 10))
    robot = S.PointMass(0.3, 2.0, 0.1, 1.5)
    rng = np.random.default_rng(3)
    states = np.column_stack([rng.uniform(-6, 6, (PARALLEL_MIN + 40, 2)), rng.uniform(-1, 1, (PARALLEL_MIN + 40, 2))])
    checker = S.ICSChecker(robot)
    bodies = [S.Unicycle(0.3, 2.0, 1.5, 0.1, 1.5), S.Bicycle(0.5, 2.5, 2.0, 0.5, 0.1, 3.0)]

    def calls():
        out = [checker.check(states[0], world), checker.check_many(states, world, threads=2),
               checker.first_admissible(states[1], np.array([[0.0, 0.0], [1.0, 0.5], [-2.0, 0.0]]), world),
               S.certify(checker, states[2], [0.5, 0.0], world).ok]
        for body in bodies:
            bc = S.ICSChecker(body)
            s = np.array([*states[3, :2], 0.3, 0.8])
            out += [bc.check(s, world), bc.first_admissible(s, np.array([[0.0, 0.0], [1.0, 0.2]]), world)]
        return out

    first = calls()
    arrays = [x for v in world._cache.values() for x in (v if isinstance(v, tuple) else (v,))
              for x in (x if isinstance(x, tuple) else (x,)) if isinstance(x, np.ndarray)]
    assert len(arrays) > 20
    counts = [sys.getrefcount(x) for x in arrays]
    for _ in range(5):
        assert calls() == first
    assert [sys.getrefcount(x) for x in arrays] == counts


def test_borrowed_nulls_every_meminfo_and_refuses_what_it_cannot_borrow():
    """``safety._kernel.borrowed`` gives every array of what it takes - an array, a read-only one, a
    tuple of arrays and numbers, a nested tuple, a named tuple - a null meminfo (so the engine counts no
    references on it), leaves the originals' meminfos alone, and refuses at compile time anything it
    cannot borrow (a list passed through unchanged would be released once too often)."""
    from collections import namedtuple

    import pytest
    from numba import njit
    from numba.core import types
    from numba.core.errors import TypingError
    from numba.extending import intrinsic
    from safety._kernel import borrowed

    @intrinsic
    def meminfo_of(typingctx, a):        # the array's meminfo pointer as an integer (0: none)
        def codegen(context, builder, sig, args):
            ary = context.make_array(sig.args[0])(context, builder, value=args[0])
            return builder.ptrtoint(ary.meminfo, context.get_value_type(types.intp))
        return types.intp(a), codegen

    Pair = namedtuple("Pair", "left right")

    @njit(cache=False)
    def pointers(a, c, pair):
        x, (y, k, (z, flag)), p = borrowed((a, (c, 3, (a[1:], True)), pair))
        return (meminfo_of(x), meminfo_of(y), meminfo_of(z), meminfo_of(p.left), meminfo_of(p.right),
                meminfo_of(a), meminfo_of(c), k + flag, x[2] + y[1, 1] + z[0] + p.right[0])

    a = np.arange(6.0)
    c = np.arange(4.0).reshape(2, 2)
    c.setflags(write=False)
    got = pointers(a, c, Pair(a, np.array([5.0])))
    assert got[:5] == (0, 0, 0, 0, 0)
    assert got[5] != 0 and got[6] != 0           # the originals keep theirs: the test can tell
    assert got[7:] == (4, 2.0 + 3.0 + 1.0 + 5.0)

    @njit(cache=False)
    def a_list(xs):
        return borrowed(xs)[0]

    with pytest.raises(TypingError, match="borrowed takes"):
        a_list([1.0, 2.0])

