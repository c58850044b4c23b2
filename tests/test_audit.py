"""Certificate logs and ``python -m proofs check`` (the audit trail): a log of a few hundred filtered
steps is accepted; each single-field tampering of one record, a deleted line, a swapped pair, a
truncated last line, a record for another robot, a refusal, a bad map or end record are each
reported with the right line number and reason; exit codes; single certificates; the parallel and
Dask modes give the same report as one process; the writer continues a log and keeps a truncated line."""

import json
import subprocess
import sys

import numpy as np
import pytest

import safety as S
from proofs.__main__ import main
from proofs.audit import check_log

ROBOT = S.PointMass(0.5, 3.0, 0.1, 5.0)
WALL = S.StaticPolygon([[20, -3], [22, -3], [22, 3], [20, 3]])
STEPS = 240


def _world(t: float) -> S.WorldModel:
    return S.WorldModel([S.LinearPrediction([15.0 - 1.0 * t, 0.5], [-1.0, 0.0], 1.0),
                         S.LinearPrediction([-10.0, 8.0 - 0.5 * t], [0.0, -0.5], 0.8), WALL], S.Workspace(-50, -50, 50, 50))


def _write(path, steps=STEPS, robot=ROBOT, nominal=(3.0, 0.0)):
    filt = S.SafetyFilter(S.ICSChecker(robot))
    s = np.zeros(4)
    with S.CertificateLog(path, robot) as log:
        for k in range(steps):
            world = _world(k * robot.dt)
            res = filt.filter(s, list(nominal), world)
            if res.certificate is not None:
                log.append(s, res.control, world, certificate=res.certificate)
            else:
                log.append(s, res.control, world, refusal=res.reason)
            s = robot.step(s, res.control)
    return path


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    return _write(tmp_path_factory.mktemp("audit") / "run.jsonl")


def _lines(path):
    return path.read_text().splitlines()


def _save(path, lines):
    path.write_text("\n".join(lines) + "\n")
    return path


def _findings(path, **kw):
    return [(f.line, f.status, f.reason) for f in check_log(path, **kw).findings]


def test_a_filtered_run_is_accepted_and_the_cli_exits_0(log, capsys):
    rep = check_log(log)
    assert rep.ok and rep.steps == STEPS == rep.accepted
    lines = _lines(log)
    kinds = [json.loads(x)["kind"] for x in lines]
    assert kinds[0] == "header" and kinds[-1] == "end" and kinds.count("map") == 1 and kinds.count("step") == STEPS
    assert main(["check", str(log)]) == 0
    assert "240 records, 240 accepted, 0 rejected" in capsys.readouterr().out


def _tamper(path, tmp_path, line, edit, name="t.jsonl"):
    lines = _lines(path)
    rec = json.loads(lines[line - 1])
    edit(rec)
    lines[line - 1] = json.dumps(rec)
    return _save(tmp_path / name, lines)


L = 100   # the tampered line (a step record: line 1 header, line 2 map, steps from line 3)


@pytest.mark.parametrize("edit, why", [
    (lambda r: r["state"].__setitem__(0, r["state"][0] + 1e-3), "another state"),
    (lambda r: r["control"].__setitem__(1, r["control"][1] + 0.1), "another state or control"),
    (lambda r: r["world"]["obstacles"][0]["velocity"].__setitem__(0, -1.01), "digest differs"),
    (lambda r: r["certificate"].__setitem__("clearance", r["certificate"]["clearance"] + 1.0), "claimed clearance"),
    (lambda r: r["certificate"]["distances"][0].__setitem__(5, r["certificate"]["distances"][0][5] + 0.5), "distance"),
    (lambda r: r["certificate"]["static_distances"].__setitem__(3, r["certificate"]["static_distances"][3] + 0.5),
     "static distance"),
    (lambda r: r["certificate"].__setitem__("witness", [(r["certificate"]["witness"][0] + 3) % 16,
                                                        r["certificate"]["witness"][1] + 1]), "certificate rejected"),
    (lambda r: r["certificate"].__setitem__("margin", 1e-9), "margin"),
    (lambda r: r["certificate"].__setitem__("next_state", [0.0, 0.0, 0.0, 0.0]), "next_state"),
    (lambda r: r.__setitem__("map", "0" * 64), "map"),
    (lambda r: r.__setitem__("refusal", "also refused"), "exactly one"),
    (lambda r: r.__setitem__("extra", 1), "unknown ['extra']"),
    (lambda r: r.pop("world"), "missing ['world']"),
    (lambda r: r.__setitem__("state", [0.0, 0.0, float("nan"), 0.0]), "unreadable"),
    (lambda r: r.__setitem__("step", True), "whole number"),
])
def test_each_single_field_tampering_is_reported_at_its_line(log, tmp_path, edit, why):
    bad = _tamper(log, tmp_path, L, edit)
    found = _findings(bad)
    assert found and found[0][0] == L and found[0][1] == "rejected" and why in found[0][2], found
    assert all(line in (0, L, L + 1) for line, _, _ in found)
    assert main(["check", str(bad)]) == 1


def test_a_nan_written_into_a_line_is_rejected(log, tmp_path):
    lines = _lines(log)
    lines[L - 1] = lines[L - 1].replace('"clearance":', '"clearance":NaN,"x":', 1)
    found = _findings(_save(tmp_path / "nan.jsonl", lines))
    assert found[0][0] == L and "unreadable line" in found[0][2]


def test_a_changed_step_number_a_deleted_line_and_a_swapped_pair(log, tmp_path):
    bad = _tamper(log, tmp_path, L, lambda r: r.__setitem__("step", r["step"] + 5))
    found = _findings(bad)
    assert [f[0] for f in found] == [L, L + 1] and "follows step" in found[0][2] and "follows step" in found[1][2]
    lines = _lines(log)
    deleted = _save(tmp_path / "del.jsonl", lines[:L - 1] + lines[L:])
    found = _findings(deleted)
    # the line now at L is the step after the deleted one; the end record's count differs too
    assert found[0][0] == L and "follows step" in found[0][2]
    assert any("end record counts" in f[2] for f in found)
    swapped = lines[:]
    swapped[L - 1], swapped[L] = swapped[L], swapped[L - 1]
    found = _findings(_save(tmp_path / "swap.jsonl", swapped))
    assert [f[0] for f in found[:2]] == [L, L + 1] and all("follows step" in f[2] for f in found[:2])


def test_a_replaced_step_breaks_the_chain(log, tmp_path):
    """A step replaced by a genuine, valid certificate of another state: accepted alone, but it does
    not continue the previous step (and the next step does not continue it)."""
    lines = _lines(log)
    rec = json.loads(lines[L - 1])
    s = np.array(rec["state"]) + np.array([0.0, 0.05, 0.0, 0.0])
    world = _world(rec["step"] * ROBOT.dt)
    res = S.SafetyFilter(S.ICSChecker(ROBOT)).filter(s, [3.0, 0.0], world)
    rec.update(state=s.tolist(), control=res.control.tolist(), certificate=res.certificate.to_dict())
    lines[L - 1] = json.dumps(rec)
    found = _findings(_save(tmp_path / "rep.jsonl", lines))
    assert found[0][0] == L and "does not continue" in found[0][2] and "replaced" in found[0][2]
    assert found[1][0] == L + 1 and "does not continue" in found[1][2]


def test_a_truncated_last_line_and_a_log_never_closed(log, tmp_path):
    lines = _lines(log)
    cut = tmp_path / "cut.jsonl"
    cut.write_text("\n".join(lines[:-2]) + "\n" + lines[-2][:500])       # a crash while writing a step
    found = _findings(cut)
    assert (0, "log") == found[0][:2] and "not closed" in found[0][2]
    assert found[-1][0] == len(lines) - 1 and "truncated last line" in found[-1][2]
    assert main(["check", str(cut)]) == 1
    open_log = _save(tmp_path / "open.jsonl", lines[:-1])                 # no end record, nothing cut
    assert _findings(open_log)[0][0] == 0
    assert check_log(open_log, allow_open=True).ok
    assert main(["check", "--allow-open", str(open_log)]) == 0


def test_a_record_for_another_robot_and_a_bad_header(tmp_path, log):
    other = S.PointMass(0.4, 3.0, 0.1, 5.0)
    foreign = _write(tmp_path / "other.jsonl", steps=5, robot=other)
    lines = _lines(log)
    lines[L - 1] = _lines(foreign)[3]            # other robot's step 1, in place of ours
    found = _findings(_save(tmp_path / "mix.jsonl", lines))
    assert found[0][0] == L and "certificate is for robot" in found[0][2]
    for old, new in (('"radius":0.5', '"radius":-0.5'), ('"notion":"ics"', '"notion":"maybe"'),
                     ('"package":"ics-safety"', '"package":{"a":1}')):
        bad_head = _lines(log)
        bad_head[0] = bad_head[0].replace(old, new)
        found = _findings(_save(tmp_path / "head.jsonl", bad_head))
        assert found[0][0] == 1 and "bad header" in found[0][2] and not check_log(tmp_path / "head.jsonl").ok
    with pytest.raises(S.InvalidInputError, match="robot"):
        S.CertificateLog(log, other)              # continuing a log for another robot is refused


def test_a_tampered_map_and_end_record(log, tmp_path):
    bad = _tamper(log, tmp_path, 2, lambda r: r["statics"][0]["vertices"][0].__setitem__(0, 19.0))
    found = _findings(bad)
    assert found[0][0] == 2 and "bad map record" in found[0][2]
    assert len(found) == 1 + STEPS                 # every step names the map that is no longer there
    n = len(_lines(log))
    bad = _tamper(log, tmp_path, n, lambda r: r.__setitem__("steps", STEPS + 1), name="end.jsonl")
    assert _findings(bad) == [(n, "rejected", f"the end record counts {STEPS + 1} steps, the log holds {STEPS} before it "
                                              "(records lost or added)")]


def test_refusals_are_reported_uncertified_and_chain_by_the_robots_own_step(tmp_path):
    """A nominal control driving at a static wall: the filter brakes; a stop inside ICS_E is logged as a
    refusal (no certificate): the checker reports the step as uncertified and checks its chain with
    its own dynamics."""
    robot = S.PointMass(0.5, 3.0, 0.1, 5.0)
    path = tmp_path / "ref.jsonl"
    world = S.WorldModel([S.StaticPolygon([[1.0, -3], [2, -3], [2, 3], [1.0, 3]])], None)
    s = np.array([0.0, 0.0, 4.0, 0.0])            # 0.5 m from the wall at 4 m/s: in ICS_E
    with S.CertificateLog(path, robot) as log:
        for _ in range(3):
            log.append(s, [-3.0, 0.0], world, refusal="state in ICS_E: best effort")
            s = robot.step(s, np.array([-3.0, 0.0]))
    found = _findings(path)
    assert [f[:2] for f in found] == [(3, "uncertified"), (4, "uncertified"), (5, "uncertified")]
    assert "best effort" in found[0][2]
    lines = _lines(path)
    rec = json.loads(lines[3])
    rec["state"][0] += 0.01
    lines[3] = json.dumps(rec)
    found = _findings(_save(tmp_path / "ref2.jsonl", lines))
    assert any(f[0] == 4 and "does not continue" in f[2] for f in found)


def test_single_certificates_and_exit_codes(tmp_path, capsys):
    world = _world(0.0)
    cert = S.certify(S.ICSChecker(ROBOT), [0.0, 0.0, 1.0, 0.0], [0.5, 0.0], world)
    (tmp_path / "c.json").write_text(cert.to_json())
    (tmp_path / "w.json").write_text(json.dumps(world.to_dict()))
    (tmp_path / "r.json").write_text(json.dumps(ROBOT.to_dict()))
    args = ["check", str(tmp_path / "c.json"), "--world", str(tmp_path / "w.json"), "--robot", str(tmp_path / "r.json")]
    assert main(args) == 0
    d = cert.to_dict()
    d["clearance"] += 1.0
    (tmp_path / "c.json").write_text(json.dumps(d))
    assert main(args + ["--json", str(tmp_path / "rep.json")]) == 1
    rep = json.loads((tmp_path / "rep.json").read_text())
    assert rep["ok"] is False and rep["files"][0]["findings"][0]["line"] == 1
    (tmp_path / "c.json").write_text("{not json")
    assert main(args) == 1
    (tmp_path / "c.json").write_text(cert.to_json())          # a certificate without --world: a usage error
    capsys.readouterr()
    for bad in (["check", str(tmp_path / "missing.jsonl")], ["check", str(tmp_path / "c.json")],
                ["check", str(tmp_path / "c.json"), "--world", str(tmp_path / "w.json")], ["check", "x", "--jobs", "0"]):
        with pytest.raises(SystemExit) as e:
            main(bad)
        assert e.value.code == 2
    p = subprocess.run([sys.executable, "-m", "proofs", "check", str(tmp_path / "missing.jsonl")],
                       capture_output=True, text=True)
    assert p.returncode == 2 and "Traceback" not in p.stderr and "no such file" in p.stderr


def test_parallel_and_dask_modes_give_the_same_report(log, tmp_path):
    lines = _lines(log)
    lines[49] = lines[49].replace('"clearance":', '"clearance":1e3,"y":', 1)      # a bad line
    lines[150], lines[151] = lines[151], lines[150]                                 # a swapped pair
    bad = _save(tmp_path / "mixed.jsonl", lines)
    one = check_log(bad)
    two = check_log(bad, jobs=2, chunk=16)
    assert one.to_dict() == two.to_dict() and not one.ok and len(one.findings) >= 3
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        dask = check_log(bad, scheduler=cluster.scheduler_address, chunk=16)
    assert dask.to_dict() == one.to_dict()


def test_the_cli_prints_the_same_report_in_every_mode(log, tmp_path, capsys):
    lines = _lines(log)
    del lines[60]
    bad = _save(tmp_path / "gap.jsonl", lines)
    outs = []
    for extra in ([], ["--jobs", "2"], ["--scheduler", "local:2"]):
        assert main(["check", str(bad), *extra]) == 1
        outs.append(capsys.readouterr().out)
    assert outs[0] == outs[1] == outs[2] and f"{bad}:61: rejected: step" in outs[0]


def test_the_writer_continues_a_log_and_keeps_a_truncated_line(tmp_path):
    path = _write(tmp_path / "w.jsonl", steps=4)
    lines = _lines(path)
    path.write_text("\n".join(lines[:-1]) + "\n" + lines[-1][:5])        # a crash while writing the end record
    with S.CertificateLog(path, ROBOT) as log:
        s = np.array(json.loads(lines[-2])["certificate"]["next_state"])
        world = _world(4 * ROBOT.dt)
        res = S.SafetyFilter(S.ICSChecker(ROBOT)).filter(s, [3.0, 0.0], world)
        assert log.append(s, res.control, world, certificate=res.certificate) == 4
    found = _findings(path)
    assert found == [(len(lines), "rejected", found[0][2])] and "unreadable line" in found[0][2]
    assert check_log(path).steps == 5 and check_log(path).accepted == 5
    with pytest.raises(S.InvalidInputError):
        S.CertificateLog(path, ROBOT, fsync="sometimes")
    with pytest.raises(S.InvalidInputError):
        with S.CertificateLog(tmp_path / "x.jsonl", ROBOT) as log:
            log.append(np.zeros(4), np.zeros(2), _world(0.0))             # neither certificate nor refusal


def test_a_repeated_key_and_a_step_before_its_map_are_rejected(log, tmp_path):
    lines = _lines(log)
    lines[L - 1] = lines[L - 1].replace('{"kind":"step",', '{"kind":"step","state":[0,0,0,0],', 1)
    found = _findings(_save(tmp_path / "dup.jsonl", lines))
    assert found[0][0] == L and "appears twice" in found[0][2]
    lines = _lines(log)
    lines[1], lines[2] = lines[2], lines[1]          # the first step before the map it names
    found = _findings(_save(tmp_path / "order.jsonl", lines))
    assert found[0][0] == 2 and "no valid map record before it" in found[0][2]
    with pytest.raises(S.InvalidInputError, match="twice"):
        S.Certificate.from_json('{"format": "x", "format": "y"}')


def test_a_passive_run_is_checked_under_its_notion(tmp_path):
    """Found by review: every step of a passive-notion run was rejected (checked under 'ics'); the
    header now carries the notion, the writer refuses a certificate of another notion."""
    path = tmp_path / "passive.jsonl"
    filt = S.SafetyFilter(S.ICSChecker(ROBOT, notion="passive"))
    s = np.zeros(4)
    with S.CertificateLog(path, ROBOT, notion="passive") as log:
        for k in range(20):
            world = _world(k * ROBOT.dt)
            res = filt.filter(s, [3.0, 0.0], world)
            log.append(s, res.control, world, certificate=res.certificate)
            s = ROBOT.step(s, res.control)
    assert check_log(path).ok
    other = S.certify(S.ICSChecker(ROBOT), s, [0.0, 0.0], _world(2.0))
    with pytest.raises(S.InvalidInputError, match="notion"):
        with S.CertificateLog(tmp_path / "mixed.jsonl", ROBOT, notion="passive") as log:
            log.append(s, [0.0, 0.0], _world(2.0), certificate=other)
    with pytest.raises(S.InvalidInputError, match="notion"):
        S.CertificateLog(path, ROBOT)                # continuing a passive log as an ics one


def test_the_first_step_an_empty_log_and_a_crashed_run(log, tmp_path):
    """Found by review: a log whose first steps were cut (and the end count fixed) or renumbered was
    accepted, and so was a log of no step; a run that raised inside the with block was closed as if
    it had ended well."""
    lines = _lines(log)
    cut = lines[:2] + lines[5:-1] + ['{"kind":"end","steps":%d}' % (STEPS - 3)]
    found = _findings(_save(tmp_path / "cut.jsonl", cut))
    assert found[0][0] == 3 and "a log starts at step 0" in found[0][2]
    empty = _save(tmp_path / "empty.jsonl", [lines[0], '{"kind":"end","steps":0}'])
    assert _findings(empty)[0][:2] == (0, "log") and main(["check", str(empty)]) == 1
    crash = tmp_path / "crash.jsonl"
    with pytest.raises(RuntimeError):
        with S.CertificateLog(crash, ROBOT) as w:
            world = _world(0.0)
            res = S.SafetyFilter(S.ICSChecker(ROBOT)).filter(np.zeros(4), [1.0, 0.0], world)
            w.append(np.zeros(4), res.control, world, certificate=res.certificate)
            raise RuntimeError("the controller crashed")
    found = _findings(crash)
    assert [f[:2] for f in found] == [(0, "log")] and "not closed" in found[0][2]


def test_chain_tolerance_and_usage_errors(log, tmp_path, capsys):
    """A robot logging measured states sets --chain-tolerance (or --no-chain); schedulers: 'local',
    'local:N' start a cluster, anything else is an address ('localhost:8786' is one); a non-log file is
    a rejection, and the files after it are still checked; an unwritable --json is a usage error."""
    from proofs.audit import parse_scheduler
    lines = _lines(log)
    rec = json.loads(lines[L - 1])
    rec_cert = rec["certificate"]
    noisy = lines[:]
    # a measured state 1 mm off the model's next state: its certificate is genuine for that state
    s = np.array(rec["state"]) + np.array([1e-3, 0.0, 0.0, 0.0])
    world = _world(rec["step"] * ROBOT.dt)
    res = S.SafetyFilter(S.ICSChecker(ROBOT)).filter(s, rec_cert["control"], world)
    rec.update(state=s.tolist(), control=res.control.tolist(), certificate=res.certificate.to_dict())
    noisy[L - 1] = json.dumps(rec)
    bad = _save(tmp_path / "noisy.jsonl", noisy)
    strict = check_log(bad)
    assert not strict.ok and strict.findings[0].line == L and "does not continue" in strict.findings[0].reason
    assert check_log(bad, chain_tolerance=0.1).ok          # the model's error allowed: 10 cm, 10 cm/s
    assert main(["check", str(bad), "--no-chain"]) == 0
    assert main(["check", str(bad), "--chain-tolerance", "0.1"]) == 0
    assert parse_scheduler("local") == 2 and parse_scheduler("local:3") == 3 and parse_scheduler("localhost:8786") is None
    assert parse_scheduler("tcp://10.0.0.1:8786") is None
    for bad_s in ("local:0", "local:99999"):
        with pytest.raises(SystemExit) as e:
            main(["check", str(log), "--scheduler", bad_s])
        assert e.value.code == 2
    capsys.readouterr()
    junk = tmp_path / "junk.txt"
    junk.write_text("hello\n")
    assert main(["check", str(junk), str(log)]) == 1
    out = capsys.readouterr().out
    assert "not a certificate log" in out and f"{log}: {STEPS} records, {STEPS} accepted" in out
    with pytest.raises(SystemExit) as e:
        main(["check", str(log), "--json", str(tmp_path / "no" / "such" / "dir" / "r.json")])
    assert e.value.code == 2
