"""``python -m benchmarks --scenario crowd`` (docs/contract.md §15) end to end, kept fast (2-3 s runs, one
seed, one process): on a shipped scene and on a user's own obsmat file (plain and gzip), every output
written and every field recorded, the data's attribution printed, bad values as one-line errors (exit 2),
and a second invocation resuming instead of re-running."""

from __future__ import annotations

import csv
import gzip
import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import benchmarks.__main__ as cli
from tests.test_cli import _error_line          # the same argparse-error reader
import benchmarks.plots as plots
import benchmarks.runner as runner
from benchmarks import crowd as C
from benchmarks.__main__ import main, parse_args
from benchmarks.report import GROWTH_WHY

ROOT = Path(__file__).resolve().parents[1]
VARIANTS = ["TVDW", "NLVO", "ICS-AVOID passive", "ICS-AVOID ics", "BASELINE"]


def obsmat_text(seed: int = 3) -> str:
    """A tiny synthetic crowd: 40 people walking along +x or -x at y in [-3, 5], 12 s (obsmat rows)."""
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(40):
        y0 = rng.uniform(-3.0, 5.0)
        sign = 1.0 if i % 2 else -1.0
        x0 = -10.0 * sign + rng.uniform(-1, 1)
        for k in range(30):
            rows.append((10 * k + i, i, x0 + sign * 0.5 * k, y0 + 0.01 * rng.standard_normal()))
    return "".join(f"  {f:.6e}  {i:.6e}  {x:.6e}  0.000000e+00  {y:.6e}  0.000000e+00  0.000000e+00  0.000000e+00\n"
                   for f, i, x, y in rows)


def crowd_args(out: Path, *extra: str, duration: str = "2") -> list[str]:
    return ["--scenario", "crowd", "--runs", "1", "--duration", duration, "--workers", "1", "--out", str(out), *extra]




def check_outputs(out: Path, scenes: list[str], variants: list[str]) -> list[dict]:
    """Every output is there and consistent; the records (from results.json)."""
    for name in ("config.json", "results.json", "results.csv", "report.md"):
        assert (out / name).is_file(), name
    data = json.loads((out / "results.json").read_text())
    runs = data["runs"]
    assert data["provenance"]["version"] == runner.package_version() != ""
    assert data["settings"]["scenario"] == "crowd" and data["settings"]["schemes"] == variants
    assert len(runs) == len(scenes) * len(variants)
    assert len(list((out / "runs").glob("*.json"))) == len(runs)
    for r in runs:
        assert set(C.CROWD_FIELDS) <= set(r) and set(runner.CROWD_EXTRA_FIELDS) <= set(r)
        assert "trajectory" not in r and "events" not in r
        assert r["scenario"] == "crowd" and r["scene"] in scenes and len(r["data_sha256"]) == 64
        assert r["collisions"] == r["active_collisions"] + r["passive_collisions"]
        assert 0 <= r["active_collisions_admissible_no_violation"] <= r["collisions_admissible_no_violation"]
        json.dumps(r, allow_nan=False)
        # the notion is ICS-AVOID's only; the cap applies under the ics notion (and to the other schemes)
        if r["scheme"] == "ICS-AVOID":
            assert r["notion"] in ("ics", "passive")
        else:
            assert r["notion"] is None
        if r["growth"] > 0:
            expect = None if r["notion"] == "passive" else C.PERSON_RADIUS + r["max_radius_extra"]
            assert r["max_radius"] == pytest.approx(expect) if expect else r["max_radius"] is None
    assert sorted({r["scene"] for r in runs}) == sorted(scenes)
    table = list(csv.DictReader(io.StringIO((out / "results.csv").read_text())))
    assert list(table[0]) == runner.CROWD_CSV_FIELDS and len(table) == len(runs)
    text = (out / "report.md").read_text()
    for sc in scenes:
        assert f"## {sc} (" in text
    for v in variants:
        assert f"| {v} | " in text
    assert "Reference: " in text and "## Check" in text
    if plots.available():
        for sc in scenes:
            assert (out / f"scene_{sc}.png").is_file()
        assert (out / plots.CROWD_COLLISIONS_FILE).is_file()
    return runs


# ------------------------------------------------------------------ end to end

def test_a_shipped_scene_end_to_end_with_the_attribution(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(crowd_args(out, "--data", str(C.scene_path("zara01")))) == 0
    cap = capsys.readouterr()
    runs = check_outputs(out, ["zara01"], VARIANTS)
    assert {r["data"] for r in runs} == {"UCY_zara01_obsmat.txt.gz"}
    assert {(r["t_f"], r["growth"], r["duration"]) for r in runs} == {(0.0, 0.5, 2.0)}
    # the shipped data's source and terms, in the run's output and in the report
    for text in (cap.out, (out / "report.md").read_text()):
        assert "Crowds by Example" in text and "Lerner" in text and "free for use provided the authors are credited" in text
    assert "1/2 a t^2" in (out / "report.md").read_text()          # why the growth is 0.5 m/s


def test_without_data_the_three_shipped_scenes(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(crowd_args(out, "--schemes", "BASELINE", "--no-plots", duration="1")) == 0
    runs = json.loads((out / "results.json").read_text())["runs"]
    assert [r["scene"] for r in runs] == ["zara01", "zara02", "students03"]
    assert "Crowds by Example" in capsys.readouterr().out
    assert not list(out.glob("*.png"))


def test_a_user_file_plain_and_gzip(tmp_path, capsys):
    text = obsmat_text()
    plain = tmp_path / "walk.txt"
    plain.write_text(text)
    packed = tmp_path / "hall.obsmat"                    # gzip whatever the name
    packed.write_bytes(gzip.compress(obsmat_text(seed=4).encode()))
    out = tmp_path / "r"
    assert main(crowd_args(out, "--data", str(plain), str(packed), duration="3")) == 0
    cap = capsys.readouterr()
    runs = check_outputs(out, ["walk", "hall.obsmat"], VARIANTS)
    assert {r["data"] for r in runs} == {"walk.txt", "hall.obsmat"}
    assert all(r["steps"] == 30 for r in runs)
    assert "Crowds by Example" not in cap.out and "Crowds by Example" not in (out / "report.md").read_text()
    # the same file again (another path, same bytes) is the same scene: dropped with a note
    copy = tmp_path / "copy.txt"
    copy.write_text(text)
    assert main(crowd_args(out, "--data", str(plain), str(copy), "--schemes", "BASELINE", "--no-plots",
                           duration="3")) == 0
    assert "repeated values dropped: --data" in capsys.readouterr().err
    assert len(json.loads((out / "results.json").read_text())["runs"]) == 1


# ------------------------------------------------------------------ bad values: one line, exit 2

def _bad_files(tmp_path: Path) -> dict[str, Path]:
    (tmp_path / "corrupt.txt").write_text("1 2 3 4\n")
    (tmp_path / "corrupt.gz").write_bytes(gzip.compress(obsmat_text().encode())[:200])
    (tmp_path / "still.txt").write_text("".join(f"{10 * k} {i} {i}.0 0 0.0 0 0 0\n" for k in range(3) for i in range(3)))
    return {"missing": tmp_path / "nope.txt", "corrupt": tmp_path / "corrupt.txt",
            "corrupt_gzip": tmp_path / "corrupt.gz", "nobody_walks": tmp_path / "still.txt", "folder": tmp_path}


BAD = [
    (["--growth", "-1"], "--growth"),
    (["--growth", "nan"], "--growth"),
    (["--max-radius-extra", "-0.1"], "--max-radius-extra"),
    (["--notion", "optimistic"], "--notion"),
    (["--route", "planner"], "--route"),
    (["--tf", "0.05"], "--tf"),
    (["--quick"], "--quick"),
    (["--data", "missing"], "--data"),
    (["--data", "corrupt"], "--data"),
    (["--data", "corrupt_gzip"], "--data"),
    (["--data", "nobody_walks"], "--data"),
    (["--data", "folder"], "--data"),
]


@pytest.mark.parametrize("bad,option", BAD, ids=[" ".join(b) for b, _ in BAD])
def test_a_bad_value_is_a_one_line_error_with_exit_status_2(tmp_path, capsys, bad, option):
    files = _bad_files(tmp_path)
    bad = [str(files[b]) if b in files else b for b in bad]
    with pytest.raises(SystemExit) as e:
        main(crowd_args(tmp_path / "r", "--no-plots", *bad))
    assert e.value.code == 2
    line = _error_line(capsys.readouterr().err)
    assert f"argument {option}" in line
    if option == "--data":
        assert str(Path(bad[-1])) in line                # names the file
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("bad,option", [
    (["--data", "x.txt"], "--data"), (["--notion", "passive"], "--notion"), (["--growth", "0.5"], "--growth"),
    (["--max-radius-extra", "1"], "--max-radius-extra"), (["--schemes", "BASELINE"], "--schemes"),
    (["--tf", "0"], "--tf"), (["--route", "straight"], "--route"),
], ids=lambda x: " ".join(x) if isinstance(x, list) else x)
def test_crowd_options_with_the_paper_scenario_are_refused(tmp_path, capsys, bad, option):
    with pytest.raises(SystemExit) as e:
        main(["--runs", "1", "--duration", "1", "--workers", "1", "--out", str(tmp_path / "r"), *bad])
    assert e.value.code == 2
    assert f"argument {option}" in _error_line(capsys.readouterr().err)
    assert not (tmp_path / "r").exists()


def test_a_missing_file_from_the_shell_exits_2_without_traceback(tmp_path):
    p = subprocess.run([sys.executable, "-m", "benchmarks", *crowd_args(tmp_path / "r", "--data",
                                                                         str(tmp_path / "nope.txt"))],
                       cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and p.stdout == ""
    assert "nope.txt" in _error_line(p.stderr)


# ------------------------------------------------------------------ resume

def test_a_second_invocation_resumes_and_refuses_other_settings(tmp_path, monkeypatch, capsys):
    ran: list[str] = []
    from benchmarks import executor
    real = executor.run_safely

    def counting(spec, config, record_trajectory):
        ran.append(spec.key)
        return real(spec, config, record_trajectory)

    monkeypatch.setattr(executor, "run_safely", counting)
    out = tmp_path / "r"
    args = crowd_args(out, "--data", str(C.scene_path("zara02")), "--schemes", "ICS-AVOID", "BASELINE",
                      "--notion", "passive", "--no-plots")
    assert main(args) == 0
    assert len(ran) == 2
    first = json.loads((out / "results.json").read_text())["runs"]
    ran.clear()
    assert main(args) == 0
    assert ran == []                                        # nothing run again
    assert json.loads((out / "results.json").read_text())["runs"] == first
    # more seeds, another notion: only the new runs
    assert main(args[:3] + ["2"] + args[4:] + ["--notion", "passive", "ics"]) == 0
    assert sorted(ran) == sorted(["zara02.c3e8ba52_ICS-AVOID-ics_tf0_seed0", "zara02.c3e8ba52_ICS-AVOID-ics_tf0_seed1",
                                  "zara02.c3e8ba52_ICS-AVOID-passive_tf0_seed1", "zara02.c3e8ba52_BASELINE_tf0_seed1"])
    capsys.readouterr()
    # another growth in the same folder: refused, naming it, nothing touched
    before = (out / "config.json").read_text()
    with pytest.raises(SystemExit) as e:
        main(args + ["--growth", "0.2"])
    assert e.value.code == 2
    assert "growth: 0.5 there, 0.2 now" in _error_line(capsys.readouterr().err)
    assert (out / "config.json").read_text() == before
    # another route too: the records say which route made them
    assert {r["route"] for r in first} == {"standing", "straight"}          # ICS-AVOID routed, the baseline straight
    with pytest.raises(SystemExit) as e:
        main(args + ["--route", "straight"])
    assert e.value.code == 2
    assert "route: standing there, straight now" in _error_line(capsys.readouterr().err)
    assert (out / "config.json").read_text() == before
    # a paper sweep into a crowd folder is another configuration too
    with pytest.raises(SystemExit) as e:
        main(["--runs", "1", "--duration", "1", "--workers", "1", "--out", str(out), "--no-plots"])
    assert e.value.code == 2 and "another configuration" in _error_line(capsys.readouterr().err)


def test_the_plotted_run_gets_its_trajectory_when_resumed(tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "r"
    base = crowd_args(out, "--data", str(C.scene_path("zara01")), "--notion", "ics")
    assert main(base + ["--schemes", "ICS-AVOID", "TVDW", "--no-plots"]) == 0
    # now with passive too: the plotted run is ICS-AVOID passive, which gets its trajectory
    assert main(base[:-1] + ["passive", "ics", "--schemes", "ICS-AVOID", "TVDW"]) == 0
    saved = {f.name: json.loads(f.read_text()) for f in (out / "runs").iterdir()}
    with_traj = sorted(k for k, v in saved.items() if v.get("trajectory"))
    # the ics run keeps the trajectory it was plotted with in the first sweep
    assert with_traj == ["zara01.69430225_ICS-AVOID-ics_tf0_seed0.json", "zara01.69430225_ICS-AVOID-passive_tf0_seed0.json"]
    shown = saved["zara01.69430225_ICS-AVOID-passive_tf0_seed0.json"]
    assert len(shown["trajectory"]) == 21 and "events" in shown
    assert (out / "scene_zara01.png").is_file()


# ------------------------------------------------------------------ the report from records alone

def test_the_report_from_records():
    from benchmarks.report import crowd_report
    base = {k: 0 for k in C.CROWD_FIELDS}
    base.update(scenario="crowd", data="a.txt", t_f=0.0, growth=0.5, seed=0, steps=100, duration=10.0,
                min_distance=0.25, decision_ms_median=1.0, decision_ms_p99=2.0, scene="a", max_radius_extra=0.5,
                active_collisions_admissible_no_violation=0)
    recs = [dict(base, scheme="ICS-AVOID", notion="passive", passive_collisions=3, collisions=3,
                 collisions_admissible_no_violation=3, no_admissible_steps=10),
            dict(base, scheme="ICS-AVOID", notion="passive", seed=1, passive_collisions=1, collisions=1,
                 collisions_admissible_no_violation=1, min_distance=-0.1),
            dict(base, scheme="BASELINE", notion=None, active_collisions=7, collisions=7, min_distance=None)]
    settings = {"config": {"robot": {"radius": 0.3, "a_max": 2.0, "v_max": 1.5, "dt": 0.1}, "growth": 0.5,
                           "max_radius_extra": 0.5, "person_radius": 0.3, "duration": 10.0, "velocity_window": 0.4},
                "seeds": [0, 1], "t_f": [0.0], "schemes": ["ICS-AVOID passive", "BASELINE"],
                "scenes": [{"scene": "a", "file": "a.txt", "people": 3, "start": 0.0, "end": 12.0, "sha256": "0" * 64,
                            "shipped": False}]}
    text = crowd_report(recs, settings)
    assert "| ICS-AVOID passive | 0 | 2 | 0.0 [0.0, 1.8] | 2.0 [0.0, 14.7] | 0.0 | 0 | 0.0 | 5.0 | -0.10 | 1.00 | 2.00 |" in text
    assert "| BASELINE | 0 | 1 | 7.0 | 0.0 | 0.0 | 0 | 0.0 | 0.0 | - | 1.00 | 2.00 |" in text
    assert "7.0 collisions per run (7.0 active, 0.0 passive)" in text
    assert "ICS-AVOID passive 0 while moving (4 at rest), BASELINE 0." in text
    assert "Crowds by Example" not in text and GROWTH_WHY in text


# ------------------------------------------------------------------ defaults and help

def test_defaults_and_the_paper_preset_unchanged():
    a = parse_args(["--scenario", "crowd"])
    assert (a.out, a.runs, a.duration, a.tf) == (Path("results") / "crowd", 5, 120.0, [0.0])
    assert a.schemes == ["TVDW", "NLVO", "ICS-AVOID", "BASELINE"] and a.notion == ["passive", "ics"]
    assert (a.growth, a.max_radius_extra, a.data, a.route) == (0.5, 0.5, None, "standing")
    a = parse_args(["--scenario", "crowd", "--tf", "0", "-0", "inf", "3", "--notion", "ics", "ics"])
    assert a.tf == [0.0, float("inf"), 3.0] and a.notion == ["ics"]
    assert "--tf 0" in a.duplicates and "--notion ics" in a.duplicates
    p = parse_args([])
    assert p.scenario == "paper" and p.schemes == list(cli.SCHEME_NAMES) and p.out == Path("results")
    assert (p.runs, p.duration, p.tf) == (5, 120.0, [1.0, 3.0, 5.0])
    assert p.growth is None and p.data is None and p.notion is None and p.route is None


def test_help_says_why_the_growth_is_half_a_metre_per_second(capsys):
    with pytest.raises(SystemExit) as e:
        parse_args(["--help"])
    assert e.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert " ".join(GROWTH_WHY.split()) in text
    assert "docs/contract.md §15" in text and "--scenario crowd" in text and "results/crowd" in text
