"""The recorded-crowd benchmark (docs/contract.md §15; benchmarks/crowd.py): loading and validating
obsmat files, the truth, the world models (t_F = 0 sees no future, t_F > 0 is the recorded future),
the shuttle task, the exact contact / violation / path computations, and short episodes."""

from __future__ import annotations

import gzip
import json
import math
from pathlib import Path

import numpy as np
import pytest

import safety
from benchmarks import crowd as C
from safety import InvalidInputError, LinearPrediction, SampledPrediction
from schemes import Decision

ROOT = Path(__file__).resolve().parents[1]


def rows_text(rows) -> str:
    """obsmat text (``frame id x z y vx vz vy``) of ``rows`` = [(frame, id, x, y), ...]."""
    return "".join(f"  {f:.6e}  {i:.6e}  {x:.6e}  0.000000e+00  {y:.6e}  0.000000e+00  0.000000e+00  0.000000e+00\n"
                   for f, i, x, y in rows)


def write(tmp_path: Path, name: str, rows=None, text: str | None = None) -> Path:
    p = tmp_path / name
    p.write_text(rows_text(rows) if text is None else text)
    return p


# person 1: frames 0, 10, 20 at x = 0, 1, 3 (y = 0); person 2: frames 10, 20, 30 at y = 5, 5, 6 (x = 2)
ROWS = [(0, 1, 0.0, 0.0), (10, 1, 1.0, 0.0), (10, 2, 2.0, 5.0), (20, 1, 3.0, 0.0), (20, 2, 2.0, 5.0),
        (30, 2, 2.0, 6.0)]


# -- the shipped data ------------------------------------------------------------------------

def test_shipped_data_and_attribution():
    total = 0
    for name, fn in C.SCENES.items():
        p = C.scene_path(name)
        assert p.parent == ROOT / "benchmarks" / "data" and p.is_file()
        total += p.stat().st_size
        with open(p, "rb") as f:
            assert f.read(2) == b"\x1f\x8b"
    assert total < 1.2e6
    readme = (ROOT / "benchmarks" / "data" / "README.md").read_text()
    for text in ("Lerner", "Chrysanthou", "Lischinski", "Crowds by Example", "Computer Graphics Forum 26(3), 2007",
                 "OpenTraj", "free for use provided the authors are credited"):
        assert text in readme
    # the project reads only its own copies, inside the package
    assert C.DATA_DIR == ROOT / "benchmarks" / "data"


@pytest.mark.parametrize("name,people", [("zara01", 148), ("zara02", 204), ("students03", 428)])
def test_shipped_scenes_load(name, people):
    rec = C.load_scene(name)
    assert len(rec) == people and rec.source == C.SCENES[name]
    assert all(np.all(np.diff(t) > 0) for t in rec.times)
    assert rec.end - rec.start > 200.0
    with pytest.raises(InvalidInputError, match="scene"):
        C.load_scene("eth")


# -- loading -----------------------------------------------------------------------------------

def test_plain_and_gzip_by_magic_not_name(tmp_path):
    text = rows_text(ROWS)
    plain = write(tmp_path, "plain.gz", text=text)                  # a .gz name, plain content
    gz = tmp_path / "compressed.txt"                                 # a .txt name, gzip content
    gz.write_bytes(gzip.compress(text.encode()))
    a, b = C.load_obsmat(plain), C.load_obsmat(gz)
    for r in (a, b):
        assert r.ids == (1, 2)
        assert np.array_equal(r.times[0], [0.0, 0.4, 0.8]) and np.array_equal(r.times[1], [0.4, 0.8, 1.2])
        assert np.array_equal(r.positions[0], [[0, 0], [1, 0], [3, 0]])
        assert np.array_equal(r.first, [0.0, 0.4]) and np.array_equal(r.last, [0.8, 1.2])
        assert r.speed[0] == pytest.approx(5.0) and r.speed[1] == pytest.approx(2.5)
        assert not r.times[0].flags.writeable and not r.positions[0].flags.writeable
    assert a.source == "plain.gz" and b.source == "compressed.txt"
    # blank lines are skipped, rows of one person may be interleaved with others'
    c = C.load_obsmat(write(tmp_path, "blank.txt", text="\n" + text.replace("\n", "\n\n", 2) + "\n  \n"))
    assert np.array_equal(c.positions[1], a.positions[1])


GOOD = rows_text(ROWS).splitlines(keepends=True)


def bad(lines_before: int, row: str) -> str:
    return "".join(GOOD[:lines_before]) + row + "".join(GOOD[lines_before:])


@pytest.mark.parametrize("text,line,what", [
    (bad(2, "1 2 3 4 5 6 7\n"), 3, "8 whitespace-separated numbers"),
    (bad(2, "1 2 3 4 5 6 7 8 9\n"), 3, "not 9 fields"),
    (bad(1, "40 3 abc 0 1 0 0 0\n"), 2, "column 3 \\(x\\)"),
    (bad(1, "40 3 1,5 0 1 0 0 0\n"), 2, "a number"),
    (bad(3, "40 3 nan 0 1 0 0 0\n"), 4, "NaN"),
    (bad(3, "40 3 1 0 NaN 0 0 0\n"), 4, "column 5 \\(y\\)"),
    (bad(3, "40 3 1 0 1 0 inf 0\n"), 4, "finite"),
    (bad(3, "40 3 1 0 1 0 1e999 0\n"), 4, "finite"),
    (bad(3, "40 3.5 1 0 1 0 0 0\n"), 4, "whole number"),
    (bad(6, "20 2 2 0 5 0 0 0\n"), 7, "after person 2's previous one, 30 \\(line 6\\)"),   # repeated frame
    (bad(6, "5 1 2 0 5 0 0 0\n"), 7, "after person 1's previous one, 20"),              # going back
    (bad(6, "40 2 2 0 5e4 0 0 0\n"), 7, "coordinate"),
    (bad(6, "31 2 2 0 100 0 0 0\n"), 7, "speed"),
])
def test_bad_files_name_the_line(tmp_path, text, line, what):
    for p in (write(tmp_path, "bad.txt", text=text), tmp_path / "bad_gz"):
        if p.name == "bad_gz":
            p.write_bytes(gzip.compress(text.encode()))
        with pytest.raises(InvalidInputError, match=f"{p.name}: line {line}") as e:
            C.load_obsmat(p)
        assert e.match(what)


def test_empty_and_corrupt_files(tmp_path):
    for name, data in (("empty.txt", b""), ("blank.txt", b"\n  \n\t\n"), ("empty_gz", gzip.compress(b""))):
        p = tmp_path / name
        p.write_bytes(data)
        with pytest.raises(InvalidInputError, match=f"{name}.*no data rows"):
            C.load_obsmat(p)
    p = tmp_path / "cut.gz"
    p.write_bytes(gzip.compress(rows_text(ROWS).encode())[:40])
    with pytest.raises(InvalidInputError, match="cut.gz.*gzip"):
        C.load_obsmat(p)
    p = tmp_path / "binary.txt"
    p.write_bytes(b"\x00\xff\xfe 1 2 3 4 5 6 7\n")
    with pytest.raises(InvalidInputError, match="binary.txt: line 1, column 1"):
        C.load_obsmat(p)
    with pytest.raises(FileNotFoundError):
        C.load_obsmat(tmp_path / "missing.txt")


# -- the truth ----------------------------------------------------------------------------

def test_interpolation_and_presence_by_hand(tmp_path):
    r = C.load_obsmat(write(tmp_path, "a.txt", ROWS))
    # person 1 (index 0): x = 0 at 0 s, 1 at 0.4 s, 3 at 0.8 s
    assert np.allclose(r.position(0, 0.2), [0.5, 0.0])
    assert np.allclose(r.position(0, 0.6), [2.0, 0.0])
    assert np.allclose(r.position(0, 0.8), [3.0, 0.0])
    # person 2 (index 1): y = 5 until 0.8 s, then 6 at 1.2 s
    assert np.allclose(r.position(1, 1.0), [2.0, 5.5])
    # presence: closed intervals [first, last]
    assert r.present(0.0).tolist() == [0]
    assert r.present(0.39).tolist() == [0]
    assert r.present(0.4).tolist() == [0, 1]
    assert r.present(0.8).tolist() == [0, 1]
    assert r.present(0.81).tolist() == [1]
    assert r.present(1.21).tolist() == []
    with pytest.raises(InvalidInputError, match="person 2 exists"):
        r.position(1, 0.3)
    idx, pos = r.positions_at(0.6)
    assert idx.tolist() == [0, 1] and np.allclose(pos, [[2.0, 0.0], [2.0, 5.0]])


# -- the world models --------------------------------------------------------------------------

def test_tracker_model_by_hand(tmp_path):
    r = C.load_obsmat(write(tmp_path, "a.txt", ROWS))
    m = C.crowd_model(r, 0.6, 0.0)
    assert m.workspace is None and len(m.obstacles) == 2
    a, b = m.obstacles
    assert type(a) is LinearPrediction and a.radius == C.PERSON_RADIUS == 0.3
    assert np.allclose(a.position0, [2.0, 0.0])
    # displacement over the last 0.4 s: b(0.6) - b(0.2) = (2 - 0.5) / 0.4
    assert np.allclose(a.velocity, [3.75, 0.0])
    assert np.allclose(b.position0, [2.0, 5.0]) and np.allclose(b.velocity, 0.0)  # seen for 0.2 s < 0.4 s
    # a person seen for exactly 0.4 s gets a velocity
    m = C.crowd_model(r, 1.2, 0.0)
    assert np.allclose(m.obstacles[0].velocity, [0.0, 2.5])
    assert C.crowd_model(r, 5.0, 0.0).obstacles == ()
    ws = safety.Workspace(-10, -10, 10, 10)
    assert C.crowd_model(r, 0.6, 0.0, workspace=ws).workspace is ws
    # the files' velocity columns are never used
    text = "".join(line.rsplit(None, 3)[0] + " 9.5 0 -7.25\n" for line in rows_text(ROWS).splitlines())
    r2 = C.load_obsmat(write(tmp_path, "v.txt", text=text))
    for t_f in (0.0, 1.0):
        assert C.crowd_model(r2, 0.6, t_f).to_dict() == C.crowd_model(r, 0.6, t_f).to_dict()


def perturbed_future(t: float, rows):
    """``rows`` with every sample after time ``t`` moved (frames > 25 t), plus a sample at ``t`` itself
    holding the truth there - the same truth up to ``t``, another future."""
    out = [row for row in rows if row[0] / 25 <= t]
    for i in sorted({row[1] for row in rows}):
        own = [row for row in rows if row[1] == i]
        later = [row for row in own if row[0] / 25 > t]
        if not later:
            continue
        earlier = [row for row in own if row[0] / 25 <= t]
        if earlier and earlier[-1][0] / 25 < t:     # insert the truth at t (interpolated)
            f0, _, x0, y0 = earlier[-1]
            f1, _, x1, y1 = later[0]
            w = (25 * t - f0) / (f1 - f0)
            out.append((25 * t, i, x0 + w * (x1 - x0), y0 + w * (y1 - y0)))
        for f, _, x, y in later:
            out.append((f, i, x + 0.7 + 0.01 * f, y - 1.3))
    return sorted(out, key=lambda row: (row[1], row[0]))


@pytest.mark.parametrize("t", [6.0, 10.4, 10.5, 17.3])
def test_tracker_model_reads_no_future(tmp_path, t):
    rec = C.load_scene("zara01")
    rows = []
    for i, ts, ps in zip(rec.ids, rec.times, rec.positions):
        keep = ts <= 30.0
        rows += [(round(25 * tt), i, float(x), float(y)) for tt, (x, y) in zip(ts[keep], ps[keep])]
    a = C.load_obsmat(write(tmp_path, "a.txt", text="".join(
        f"{float(f)!r} {i} {x!r} 0 {y!r} 0 0 0\n" for f, i, x, y in rows)))
    b = C.load_obsmat(write(tmp_path, "b.txt", text="".join(
        f"{float(f)!r} {i} {x!r} 0 {y!r} 0 0 0\n" for f, i, x, y in perturbed_future(t, rows))))
    ma, mb = C.crowd_model(a, t, 0.0), C.crowd_model(b, t, 0.0)
    assert len(ma.obstacles) == len(mb.obstacles) >= 3
    for oa, ob in zip(ma.obstacles, mb.obstacles):
        assert np.allclose(oa.position0, ob.position0, rtol=0, atol=1e-12)
        assert np.allclose(oa.velocity, ob.velocity, rtol=0, atol=1e-11)
    # and the future did change: the recorded-future models differ
    fa, fb = C.crowd_model(a, t, 3.0), C.crowd_model(b, t, 3.0)
    assert any(not np.allclose(x.positions(np.array([2.0])), y.positions(np.array([2.0])))
               for x, y in zip(fa.obstacles, fb.obstacles))


@pytest.mark.parametrize("t_f", [0.1, 1.0, 3.0, 5.0, math.inf])
def test_recorded_future_model_is_the_truth(t_f):
    rec = C.load_scene("zara02")
    for t in (20.0, 33.37, 101.1):
        m = C.crowd_model(rec, t, t_f)
        idx = rec.present(t)
        assert len(m.obstacles) == len(idx) > 0
        for o, i in zip(m.obstacles, idx):
            assert type(o) is SampledPrediction and o.times[0] == 0.0 and np.all(np.diff(o.times) > 0)
            end = min(t + t_f, rec.last[i])
            assert o.horizon == pytest.approx(end - t, abs=1e-9)          # cut at the last sample
            tau = np.linspace(0.0, end - t, 57)
            truth = np.array([rec.position(i, min(t + x, rec.last[i])) for x in tau])
            assert np.allclose(o.positions(tau), truth, rtol=0, atol=1e-9)
            # then the linear tail with the velocity of the true segment ending at the cut
            ts, ps = rec.times[i], rec.positions[i]
            j = min(max(int(np.searchsorted(ts, end - 1e-9)) - 1, 0), len(ts) - 2)
            v = (ps[j + 1] - ps[j]) / (ts[j + 1] - ts[j])
            assert np.allclose(o.tail_velocity, v, rtol=0, atol=1e-12)
            later = o.positions(np.array([o.horizon + 2.0]))[0]
            assert np.allclose(later, o.samples[-1] + 2.0 * v, atol=1e-9)


def test_fast_build_equals_validated_constructor():
    rec = C.load_scene("students03")
    for t_f in (0.5, 3.0):
        m = C.crowd_model(rec, 77.7, t_f)
        for o in m.obstacles:
            ref = SampledPrediction(o.times, o.samples, o.radius, o.tail_velocity)
            assert o.to_dict() == ref.to_dict() and o.speed_bound == ref.speed_bound
            assert m.digest()   # serialisable, as certificates need


def test_growth_is_passed_only_when_nonzero(tmp_path):
    r = C.load_obsmat(write(tmp_path, "a.txt", ROWS))
    assert C.crowd_model(r, 0.6, 0.0, growth=0.0, max_radius=1.0).obstacles[0].radius == 0.3
    for t_f in (0.0, 1.0):
        cls = LinearPrediction if t_f == 0.0 else SampledPrediction
        try:
            m = C.crowd_model(r, 0.6, t_f, growth=0.5, max_radius=1.0)
        except InvalidInputError as e:     # the installed safety has no growth yet: a clear error
            assert "growth" in str(e) and "§12.1" in str(e) and cls.__name__ in str(e)
        else:                              # it has: the keywords reached the prediction
            assert getattr(m.obstacles[0], "growth", None) == 0.5
    for bad_kw in ({"growth": -1.0}, {"growth": math.nan}, {"growth": True}, {"max_radius": 0.1},
                   {"max_radius": math.inf}):
        with pytest.raises(InvalidInputError):
            C.crowd_model(r, 0.6, 0.0, **bad_kw)
    for bad_tf in (-1.0, math.nan, "3", None, 2e3):
        with pytest.raises(InvalidInputError, match="t_f"):
            C.crowd_model(r, 0.6, bad_tf)
    with pytest.raises(InvalidInputError, match="Recording"):
        C.crowd_model("zara01", 0.6, 0.0)


# -- the task ------------------------------------------------------------------------------------

def test_shuttle_goals_across_the_walking_direction(tmp_path):
    rng = np.random.default_rng(3)
    rows = []
    for i in range(40):                     # everyone walks along +x or -x, at y in [-3, 5]
        y0 = rng.uniform(-3.0, 5.0)
        sign = 1.0 if i % 2 else -1.0
        x0 = -10.0 * sign + rng.uniform(-1, 1)
        for k in range(30):
            rows.append((10 * k + i, i, x0 + sign * 0.5 * k, y0 + 0.01 * rng.standard_normal()))
    r = C.load_obsmat(write(tmp_path, "walk.txt", rows))
    s = C.shuttle_goals(r)
    assert abs(s.direction[1]) < 0.02 and abs(abs(s.direction[0]) - 1.0) < 1e-3
    (ax, ay), (bx, by) = s.goals
    assert abs(ax - bx) < 0.2 and abs(ax - s.centre[0]) < 0.1          # on the perpendicular through the centre
    mid = np.vstack([(p[1:] + p[:-1]) / 2 for p in r.positions])       # walking segments' midpoints
    near = np.abs(mid[:, 0] - s.centre[0]) <= C.GOAL_BAND
    lo, hi = np.quantile(mid[near, 1], C.GOAL_QUANTILES)
    assert sorted([ay, by]) == pytest.approx([lo, hi], abs=0.05)
    assert -3.0 < min(ay, by) < max(ay, by) < 5.0 and max(ay, by) - min(ay, by) > 4.0
    assert s.dwell == (0.0, 0.0)
    # someone standing for a long time on the lower goal: it moves away from them, across
    y_low = min(ay, by)
    stand = [(10 * k, 99, s.centre[0] + 0.2, y_low) for k in range(60)]
    r2 = C.load_obsmat(write(tmp_path, "stand.txt", rows + stand))
    s2 = C.shuttle_goals(r2)
    g_low = min(s2.goals, key=lambda g: g[1])
    assert abs(g_low[1] - y_low) > C.DWELL_RADIUS - 0.2 - 0.05 and max(s2.dwell) <= C.DWELL_MAX
    assert abs(g_low[0] - s2.centre[0]) < 0.2
    # everyone on one line: no shuttle across it; nobody walking: no direction
    flat = C.load_obsmat(write(tmp_path, "flat.txt", [(10 * k, 1, 0.5 * k, 0.0) for k in range(30)]))
    with pytest.raises(InvalidInputError, match="goals"):
        C.shuttle_goals(flat)
    still = C.load_obsmat(write(tmp_path, "still.txt", [(10 * k, i, i, 0.0) for k in range(3) for i in range(3)]))
    with pytest.raises(InvalidInputError, match="nobody walks"):
        C.shuttle_goals(still)


@pytest.mark.parametrize("name", list(C.SCENES))
def test_shipped_goals_inside_the_scene(name):
    rec = C.load_scene(name)
    s = C.shuttle_goals(rec)
    P = np.vstack(rec.positions)
    for g in s.goals:
        assert np.all(P.min(0) < g) and np.all(g < P.max(0))
    d = np.subtract(*s.goals)
    assert abs(float(d @ np.array(s.direction))) < 1e-9 and float(np.hypot(*d)) > 3.0
    assert max(s.dwell) <= C.DWELL_MAX                 # nobody stands on a goal for long


# -- exact pieces -----------------------------------------------------------------------------

def test_arc_length_exact():
    rng = np.random.default_rng(0)
    for _ in range(200):
        v0, u = rng.normal(0, 1.5, 2), rng.normal(0, 2.0, 2) * rng.integers(0, 2)
        if rng.random() < 0.2:
            v0 = -u * rng.uniform(0, 0.1)          # through zero speed
        tau = np.linspace(0, 0.1, 20001)
        sp = np.hypot(*(v0[None] + u[None] * tau[:, None]).T)
        ref = float(np.sum((sp[1:] + sp[:-1]) / 2) * (tau[1] - tau[0]))
        assert C._arc_length(v0, u, 0.1) == pytest.approx(ref, rel=1e-6, abs=1e-12)


def _growth_supported() -> bool:
    r = C.load_scene("zara01")
    try:
        C.crowd_model(r, 50.0, 0.0, growth=0.1)
    except InvalidInputError:
        return False
    return True


GROWTH = ((0.0, 0.4, 0.6), (2.0, 0.2, None)) if _growth_supported() else ()


def test_period_contacts_and_violations_against_a_fine_grid():
    rec = C.load_scene("students03")
    robot = C.crowd_robot()
    R = robot.radius + C.PERSON_RADIUS
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(60):
        t = float(rng.uniform(rec.start + 1, rec.end - 1))
        idx, pos = rec.positions_at(t)
        if len(idx) == 0:
            continue
        j = rng.integers(len(idx))
        p = pos[j] + rng.normal(0, 0.8, 2)         # the robot near someone
        s = np.array([*p, *rng.normal(0, 0.8, 2)])
        u = rng.normal(0, 1.0, 2)
        for t_f, g, cap in ((0.0, 0.0, None), (3.0, 0.0, None)) + GROWTH:
            model, mi = C._build_model(rec, t, t_f, g, cap, None, C.PERSON_RADIUS)
            contacts, violated, clear = C._period(rec, s, u, t, 0.1, R, model, mi, math.inf)
            tau = np.linspace(0.0, 0.1, 2001)
            rp = s[:2][None] + s[2:][None] * tau[:, None] + 0.5 * u[None] * tau[:, None] ** 2
            grid_min = math.inf
            for i in np.nonzero((rec.first <= t + 0.1) & (rec.last >= t))[0]:
                live = (t + tau >= rec.first[i]) & (t + tau <= rec.last[i])
                b = C._interp(rec.times[i], rec.positions[i], t + tau[live])
                d = np.hypot(*(rp[live] - b).T).min()
                grid_min = min(grid_min, d - R)
                if abs(d - R) > 1e-4:                                # away from grazing
                    assert (int(i) in contacts) == (d < R)
                if i in mi:
                    o = model.obstacles[int(np.nonzero(mi == i)[0][0])]
                    r_model = C._model_radius(tau[live], C.PERSON_RADIUS, g, cap)
                    err = (np.hypot(*(b - o.positions(tau[live])).T) + C.PERSON_RADIUS - r_model).max()
                    if err > 1e-6 or err < -1e-3 or (g == 0.0 and err < 1e-12):   # (the grid may miss a knot)
                        assert (int(i) in violated) == (err > 1e-9)
                    if t_f == 3.0:
                        assert int(i) not in violated             # the recorded future holds
            assert clear <= grid_min + 1e-12 and clear >= grid_min - 1e-4
            checked += 1
    assert checked > 50


def test_growth_reaches_the_model_and_the_violation_test():
    if not GROWTH:
        pytest.skip("the installed safety takes no growth yet (docs/contract.md §12.1)")
    rec = C.load_scene("zara01")
    m = C.crowd_model(rec, 50.0, 0.0, growth=0.5, max_radius=1.0)
    assert all(o.growth == 0.5 and o.max_radius == 1.0 for o in m.obstacles)
    a = C.run_episode(rec, C.BASELINE, 0.0, 0, duration=10.0).record()
    b = C.run_episode(rec, C.BASELINE, 0.0, 0, duration=10.0, growth=0.5, max_radius=1.0).record()
    assert b["growth"] == 0.5 and b["max_radius"] == 1.0
    assert 0 <= b["model_violations"] < a["model_violations"]     # larger promised disks hold more often


# -- episodes -------------------------------------------------------------------------------------

def check_record(rec: dict):
    assert list(rec) == C.CROWD_FIELDS
    json.loads(json.dumps(rec, allow_nan=False))
    assert rec["scenario"] == "crowd" and rec["data"] == "UCY_zara01_obsmat.txt.gz"
    assert rec["collisions"] == rec["active_collisions"] + rec["passive_collisions"]
    assert rec["active_collisions"] == rec["active_collisions_seen"] + rec["active_collisions_unseen"]
    assert rec["passive_collisions"] == rec["passive_collisions_seen"] + rec["passive_collisions_unseen"]
    assert rec["collisions_with_unseen"] == rec["active_collisions_unseen"] + rec["passive_collisions_unseen"]
    assert 0 <= rec["model_violations"] <= rec["steps"] and 0 <= rec["no_admissible_steps"] <= rec["steps"]
    assert rec["decision_ms_median"] > 0 and rec["decision_ms_p99"] >= rec["decision_ms_median"]
    assert rec["distance"] >= 0 and rec["people_max"] >= rec["people_mean"] >= 0
    assert (rec["time_per_goal"] is None) == (rec["goals_reached"] == 0)


@pytest.mark.parametrize("scheme", ["ICS-AVOID", C.BASELINE])
def test_short_episode_returns_every_field(scheme):
    rec = C.load_scene("zara01")
    run = C.run_episode(rec, scheme, 0.0, 3, duration=8.0, record_trajectory=True)
    r = run.record()
    check_record(r)
    assert r["scheme"] == scheme and r["t_f"] == 0.0 and r["notion"] == "ics" and r["seed"] == 3
    assert r["steps"] == 80 and r["duration"] == 8.0
    assert r["goals_reached"] >= 1 and r["distance"] > 3.0
    assert len(run.trajectory) == 81
    # the robot starts at rest at one goal, at a start time of the recording
    goals = np.array(C.shuttle_goals(rec).goals)
    assert np.min(np.hypot(*(goals - run.trajectory[0][1:]).T)) == 0.0
    assert rec.start <= r["start_time"] <= rec.end - 8.0
    # the same seed, the same run; another seed, another start
    again = C.run_episode(rec, scheme, 0.0, 3, duration=8.0).record()
    timing = ("decision_ms_median", "decision_ms_p99", "route_ms_median")
    assert {k: v for k, v in again.items() if k not in timing} == {k: v for k, v in r.items() if k not in timing}
    assert C.run_episode(rec, scheme, 0.0, 4, duration=2.0).record()["start_time"] != r["start_time"]
    # from a path, as the CLI will call it
    r2 = C.run_crowd(C.scene_path("zara01"), scheme, 0.0, 3, duration=8.0)
    assert r2["collisions"] == r["collisions"] and r2["distance"] == r["distance"]


def test_baseline_drives_straight_and_tf_only_changes_the_model():
    rec = C.load_scene("zara01")
    a = C.run_episode(rec, C.BASELINE, 0.0, 1, duration=10.0, record_trajectory=True)
    b = C.run_episode(rec, C.BASELINE, 3.0, 1, duration=10.0, record_trajectory=True)
    assert a.trajectory == b.trajectory                      # it ignores the model
    assert a.record()["model_violations"] > 0 == b.record()["model_violations"]
    assert a.record()["no_admissible_steps"] == 0


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ics_avoid_never_collides_when_admissible_and_the_model_holds(seed):
    """An admissible ICS-AVOID control certifies the transition against the model; when the truth
    stays inside the model's disks for the step, a contact with a seen person is a bug."""
    for scene in ("students03", "zara02"):
        run = C.run_episode(C.load_scene(scene), "ICS-AVOID", 3.0, seed, duration=6.0)
        r = run.record()
        assert r["model_violations"] == 0
        bugs = [e for e in run.events if e["seen"] and e["admissible"] and not e["violated"]]
        assert bugs == [] and r["collisions_admissible_no_violation"] == 0, bugs


def stay(robot, t_f):
    class Stay:
        name = "STAY"

        def decide(self, state, goal, world):
            return Decision(np.zeros(2), False, 1, 1, 0.0)
    return Stay()


def test_passive_and_unseen_collisions(tmp_path):
    """A robot at rest at its first goal: a person walking through it is a passive contact with a
    seen person; one appearing on top of it during a step is unseen (a ghost at each goal)."""
    goals = ((0.0, 0.0), (10.0, 0.0))
    walker = [(200 + 10 * k, 1, -4.0 + 0.5 * k, 0.0) for k in range(37)]   # through both goals, 1.25 m/s
    ghosts = [(25 * 20.05, 3, 0.0, 0.0), (25 * 20.45, 3, 0.1, 0.0),        # appear at 20.05 s, between decisions
              (25 * 20.05, 4, 10.0, 0.0), (25 * 20.45, 4, 10.1, 0.0)]
    rec = C.load_obsmat(write(tmp_path, "scene.txt", walker + ghosts))
    for seed in (0, 1, 2):
        run = C.run_episode(rec, stay, 0.0, seed, duration=1000.0, goals=goals)
        r = run.record()
        assert r["start_time"] == 8.0 and r["steps"] == 144          # from the recording's start to its end
        assert r["scheme"] == "STAY" and r["goals_reached"] == 0 and r["distance"] == 0.0
        assert r["active_collisions"] == 0
        assert r["passive_collisions_seen"] == 1 and r["passive_collisions_unseen"] == 1, run.events
        assert r["collisions_with_unseen"] == 1 and r["no_admissible_steps"] == r["steps"]
        assert r["collisions_admissible_no_violation"] == 0
        assert r["min_distance"] == pytest.approx(-0.6)
        assert [e["person"] for e in run.events] in ([1, 3], [1, 4])


def test_schemes_by_name_and_bad_arguments():
    robot = C.crowd_robot()
    assert (robot.radius, robot.a_max, robot.dt, robot.v_max) == (0.3, 2.0, 0.1, 1.5)
    assert C.make_crowd_scheme("NLVO", robot, 3.0).t_horizon == 3.0
    assert C.make_crowd_scheme("NLVO", robot, 0.0).t_horizon == C.NLVO_HORIZON
    assert C.make_crowd_scheme("NLVO", robot, math.inf).t_horizon == C.NLVO_HORIZON
    assert C.make_crowd_scheme("TVDW", robot, 0.0).name == "TVDW"
    assert isinstance(C.make_crowd_scheme(C.BASELINE, robot, 0.0), C.NoAvoidance)
    with pytest.raises(InvalidInputError, match="scheme"):
        C.make_crowd_scheme("RVO", robot, 0.0)         # not a scheme (ORCA now is one)
    with pytest.raises(InvalidInputError, match="notion"):
        C.make_crowd_scheme("ICS-AVOID", robot, 0.0, notion="optimistic")
    try:
        s = C.make_crowd_scheme("ICS-AVOID", robot, 0.0, notion="passive")
    except InvalidInputError as e:          # the installed schemes have no notion yet: a clear error
        assert "notion" in str(e) and "§12.2" in str(e)
    else:
        assert s is not None
    rec = C.load_scene("zara01")
    for kw in ({"seed": -1}, {"seed": 1.5}, {"duration": 0.0}, {"t_f": -1.0}, {"growth": -0.1}):
        args = {"seed": 0, "t_f": 0.0, **kw}
        with pytest.raises(InvalidInputError):
            C.run_episode(rec, C.BASELINE, args.pop("t_f"), args.pop("seed"), **args)


# -- the route around standing people ----------------------------------------------------------

def test_route_is_straight_when_nobody_stands_in_the_way():
    p, g = np.array([-3.0, 0.0]), np.array([3.0, 0.0])
    assert np.array_equal(C.route(np.zeros((0, 2)), p, g), [p, g])
    aside = np.array([[0.0, C.ROUTE_BLOCK + 1e-6]])              # just clear of the segment
    assert np.array_equal(C.route(aside, p, g), [p, g])
    assert np.array_equal(C.route_waypoint(aside, p, g), g)
    behind = np.array([[3.0 + C.ROUTE_BLOCK + 1e-6, 0.0]])        # beyond the goal, on the line
    assert np.array_equal(C.route(behind, p, g), [p, g])


@pytest.mark.parametrize("d", [1.5, 3.0, 4.5])
def test_route_around_one_person_is_near_the_shortest_path(d):
    """Closed form: from p to g, both at distance d from a disk of radius B on their midpoint, the
    shortest path is tangent - arc - tangent, 2 sqrt(d^2 - B^2) + B (pi - 2 acos(B / d)); the grid's
    8-connected route is at least that (less the cells it may cut) and at most 1 / cos(22.5 deg) of it
    plus a cell at each end. It keeps B (less a cell's half-diagonal) from the person and goes round one side."""
    B, h = C.ROUTE_BLOCK, C.ROUTE_CELL
    p, g = np.array([-d, 0.0]), np.array([d, 0.0])
    path = C.route(np.array([[0.0, 0.0]]), p, g)
    assert np.array_equal(path[0], p) and np.array_equal(path[-1], g)
    length = float(np.hypot(*np.diff(path, axis=0).T).sum())
    shortest = 2 * math.sqrt(d * d - B * B) + B * (math.pi - 2 * math.acos(B / d))
    assert shortest - 2 * h <= length <= shortest / math.cos(math.pi / 8) + 2 * h, (length, shortest)
    assert np.hypot(*path[1:-1].T).min() >= B - h * math.sqrt(2) / 2
    side = np.sign(path[1:-1, 1][np.abs(path[1:-1, 1]) > h])
    assert len(side) and (side == side[0]).all()
    w = C.route_waypoint(np.array([[0.0, 0.0]]), p, g)
    along = np.hypot(*np.diff(path, axis=0).T).cumsum()
    k = next(i for i, x in enumerate(along) if x >= C.ROUTE_LOOKAHEAD)
    assert np.array_equal(w, path[k + 1]) and abs(w[1]) > 0.0


def test_route_through_a_wall_of_standing_people_goes_round_its_end():
    wall = np.array([[0.0, y] for y in np.arange(-2.0, 2.01, 0.5)])   # standing shoulder to shoulder, x = 0
    path = C.route(wall, [-2.0, 0.0], [2.0, 0.0])
    gaps = np.hypot(path[1:-1, None, 0] - wall[None, :, 0], path[1:-1, None, 1] - wall[None, :, 1]).min(axis=1)
    assert gaps.min() >= C.ROUTE_BLOCK - C.ROUTE_CELL
    crossing = path[np.argmin(np.abs(path[:, 0]))]
    assert abs(crossing[1]) >= 2.0 + C.ROUTE_BLOCK - C.ROUTE_CELL     # past the wall's end


def test_route_from_inside_the_blocked_region_leaves_it_first():
    person = np.array([[0.0, 0.0]])
    path = C.route(person, [0.3, 0.0], [5.0, 0.0])
    r = np.hypot(*path.T)
    out = int(np.argmax(r >= C.ROUTE_BLOCK))
    assert out > 0 and (np.diff(r[:out + 1]) > 0).all()            # straight out, then on
    assert (r[out:] >= C.ROUTE_BLOCK - C.ROUTE_CELL).all()


def test_standing_people_are_the_slow_ones_seen_from_the_past(tmp_path):
    # person 1 stands at (0, 0); person 2 walks at 1 m/s along y = 3; person 3 stands, then walks from 10 s
    rows = [(25 * k / 5, 1, 0.0, 0.0) for k in range(0, 101)]
    rows += [(25 * k / 5, 2, -5.0 + k / 5, 3.0) for k in range(0, 101)]
    rows += [(25 * k / 5, 3, 4.0 + max(0.0, k / 5 - 10.0), -2.0) for k in range(0, 101)]
    rec = C.load_obsmat(write(tmp_path, "s.txt", sorted(rows)))
    assert np.allclose(C.standing_people(rec, 5.0), [[0.0, 0.0], [4.0, -2.0]])
    assert np.allclose(C.standing_people(rec, 10.0), [[0.0, 0.0], [4.0, -2.0]])   # 3 starts now: not yet seen
    assert np.allclose(C.standing_people(rec, 15.0), [[0.0, 0.0]])


def test_the_route_gets_a_local_scheme_past_people_standing_between_the_goals(tmp_path):
    """Two people stand for the whole recording on the line between the goals: steering straight at
    the goal, ICS-AVOID passive stops in front of them and reaches nothing; along the route it shuttles
    (and the records say which route; the baseline always goes straight)."""
    goals = ((-4.0, 0.0), (4.0, 0.0))
    rows = [(25 * k / 5, i, 0.0, y) for k in range(0, 301) for i, y in ((1, -0.35), (2, 0.35))]
    rec = C.load_obsmat(write(tmp_path, "wall.txt", sorted(rows)))
    kw = dict(duration=40.0, goals=goals, notion="passive", growth=0.5)
    straight = C.run_episode(rec, "ICS-AVOID", 0.0, 0, route="straight", **kw).record()
    routed = C.run_episode(rec, "ICS-AVOID", 0.0, 0, **kw).record()
    assert straight["route"] == "straight" and straight["route_ms_median"] is None
    assert routed["route"] == "standing" and routed["route_ms_median"] > 0
    assert straight["goals_reached"] == 0 and straight["collisions"] == 0
    assert routed["goals_reached"] >= 4 and routed["collisions"] == 0 and routed["no_admissible_steps"] == 0
    base = C.run_episode(rec, C.BASELINE, 0.0, 0, duration=40.0, goals=goals).record()
    assert base["route"] == "straight" and base["active_collisions"] >= 1
    with pytest.raises(InvalidInputError, match="route"):
        C.run_episode(rec, "ICS-AVOID", 0.0, 0, route="planner", **kw)
