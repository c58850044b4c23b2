"""``python -m benchmarks`` as a new user meets it (docs/contract.md §9, §11): no matplotlib, a second
sweep in the same folder, plots of the current results only, bad values, repeated values, file modes."""

import json
import math
import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

import benchmarks.__main__ as cli
import benchmarks.plots as plots
import benchmarks.report as report
import benchmarks.runner as runner
from benchmarks.__main__ import main, parse_args
from benchmarks.runner import write_atomic

ROOT = Path(__file__).resolve().parents[1]


def tiny(out, *extra, tf=("1",), duration="1", schemes=("NLVO",)):
    """A one-run sweep (1 seed, 1 s, NLVO) into ``out``; ``extra`` options after it."""
    return ["--runs", "1", "--duration", duration, "--tf", *tf, "--schemes", *schemes, "--workers", "1",
            "--out", str(out), *extra]


def _error_line(err: str) -> str:
    """The argparse error line of ``err``: usage, then one ``prog: error: ...`` line, no traceback."""
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert lines[-1].startswith("python -m benchmarks: error: ")
    assert sum("error" in line for line in lines) == 1
    return lines[-1]


# ------------------------------------------------------------------ 1. no matplotlib

def test_without_matplotlib_the_results_are_written_and_one_line_says_how_to_get_plots(tmp_path, monkeypatch,
                                                                                        capsys):
    monkeypatch.setitem(sys.modules, "matplotlib", None)   # `import matplotlib` now fails
    out = tmp_path / "r"
    assert main(tiny(out)) == 0
    cap = capsys.readouterr()
    for name in ("results.json", "results.csv", "report.md", "config.json"):
        assert (out / name).is_file()
    assert json.loads((out / "results.json").read_text())["runs"][0]["scheme"] == "NLVO"
    hint = [line for line in (cap.out + cap.err).splitlines() if "[plots]" in line or line.startswith("plots")]
    assert len(hint) == 1 and "pip install 'ics-safety[plots]'" in hint[0]
    assert not list(out.glob("*.png"))
    assert not plots.available()


# ------------------------------------------------------------------ 2. another configuration, --quick's folder

def test_a_folder_of_another_configuration_is_refused_naming_what_differs(tmp_path, capsys):
    out = tmp_path / "r"
    main(tiny(out, "--no-plots"))
    before = (out / "config.json").read_text()
    capsys.readouterr()
    with pytest.raises(SystemExit) as e:
        main(tiny(out, "--no-plots", duration="2"))
    assert e.value.code == 2
    line = _error_line(capsys.readouterr().err)
    assert "another configuration" in line and "duration: 1.0 there, 2.0 now" in line
    assert (out / "config.json").read_text() == before       # nothing touched
    # other schemes, t_F or seeds in the same folder are the same configuration: runs are added
    assert main(tiny(out, "--no-plots", tf=("1", "3"))) == 0


def test_quick_has_its_own_folder_and_options_given_with_it_win(tmp_path):
    assert parse_args([]).out == Path("results")
    q = parse_args(["--quick"])
    assert (q.out, q.runs, q.duration, q.tf) == (Path("results") / "quick", 1, 10.0, [1.0, 5.0])
    assert parse_args(["--quick", "--out", str(tmp_path)]).out == tmp_path
    q = parse_args(["--quick", "--runs", "2", "--tf", "3"])
    assert (q.runs, q.duration, q.tf) == (2, 10.0, [3.0])


def test_quick_after_the_main_job_does_not_collide_with_it(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    main(["--runs", "1", "--duration", "1", "--tf", "1", "--schemes", "NLVO", "--workers", "1", "--no-plots"])
    main_cfg = (tmp_path / "results" / "config.json").read_text()
    assert main(["--quick", "--schemes", "NLVO", "--tf", "1", "--duration", "1", "--workers", "1",
                 "--no-plots"]) == 0
    assert json.loads((tmp_path / "results" / "quick" / "results.json").read_text())["runs"][0]["t_f"] == 1.0
    assert (tmp_path / "results" / "config.json").read_text() == main_cfg


# ------------------------------------------------------------------ 3. plots of the current results only

def test_every_plot_is_made_again_from_the_current_runs(tmp_path, monkeypatch):
    pytest.importorskip("matplotlib")
    drawn = {"trajectory": [], "ics_slice": []}
    real_traj, real_slice = plots.trajectory, plots.ics_slice

    def trajectory(scenario, record, path):
        drawn["trajectory"].append(record["t_f"])
        real_traj(scenario, record, path)

    def ics_slice(scenario, path, t, velocity, t_f, resolution=70, window=40.0):
        drawn["ics_slice"].append(t_f)
        real_slice(scenario, path, t, velocity, t_f, resolution=6, window=window)   # fast

    monkeypatch.setattr(plots, "trajectory", trajectory)
    monkeypatch.setattr(plots, "ics_slice", ics_slice)
    out = tmp_path / "r"
    assert main(tiny(out, tf=("1", "3"))) == 0
    assert drawn == {"trajectory": [3.0], "ics_slice": [3.0]}
    first = (out / "trajectory.png").read_bytes()
    # t_F = 1 s alone: its run exists already (made without a trajectory); the plot is of it, not of t_F = 3 s
    assert main(tiny(out, tf=("1",))) == 0
    assert drawn == {"trajectory": [3.0, 1.0], "ics_slice": [3.0, 1.0]}
    assert (out / "trajectory.png").read_bytes() != first
    for name in ("workspace.png", "ics_slice.png", "trajectory.png", "decision_times.png", "collisions_vs_tf.png"):
        assert (out / name).is_file()     # (trajectories.png needs two schemes, animation.gif --animate: test_sweeps)
    # plots that are not made are not left behind describing earlier results
    assert main(tiny(out, "--no-plots")) == 0
    assert not [name for name in plots.PLOT_FILES if (out / name).exists()]


def test_plot_all_leaves_no_stale_trajectory(tmp_path, monkeypatch):
    for name in ("workspace", "ics_slice", "collisions_vs_tf"):
        monkeypatch.setattr(plots, name, lambda *a, **k: None)
    (tmp_path / "trajectory.png").write_bytes(b"old")
    made = plots.plot_all([], None, {"t_f": 1.0}, tmp_path, slice_tf=1.0)   # no trajectory recorded
    assert not (tmp_path / "trajectory.png").exists()
    assert tmp_path / "trajectory.png" not in made


def test_the_plotted_run_gets_its_trajectory_when_resumed(tmp_path):
    specs = [runner.RunSpec("NLVO", t, 0, 1.0) for t in (1.0, 3.0)]
    cfg = cli.BenchmarkConfig(duration=1.0)
    first = runner.run_grid(specs, cfg, tmp_path, workers=1, progress=False, trajectory_of=specs[1].key)
    assert "trajectory" not in first[0] and len(first[1]["trajectory"]) == 11
    again = runner.run_grid(specs, cfg, tmp_path, workers=1, progress=False, trajectory_of=specs[0].key)
    assert len(again[0]["trajectory"]) == 11 and "trajectory" not in again[1]
    assert again[0]["collisions"] == first[0]["collisions"] and again[0]["steps"] == first[0]["steps"]


# ------------------------------------------------------------------ 4. bad values: one line, exit 2

BAD = [
    ["--seed", "-3"],
    ["--seed", str(2 ** 32 - 1), "--runs", "2"],          # the last seed out of range
    ["--seed", "1.5"],
    ["--duration", "0.05"],                               # shorter than one control period
    ["--duration", "0"],
    ["--duration", "0.15"],                               # not a whole number of periods
    ["--duration", "inf"],
    ["--duration", "nan"],
    ["--duration", "1e9"],
    ["--runs", "0"],
    ["--runs", "1000000"],
    ["--workers", "0"],
    ["--workers", "100000"],
    ["--tf", "5e-324"],
    ["--tf", "0"],
    ["--tf", "-inf"],
    ["--tf", "nan"],
    ["--tf", "1e9"],
    ["--schemes", "RVO"],
]


@pytest.mark.parametrize("bad", BAD, ids=" ".join)
def test_a_bad_value_is_a_one_line_error_with_exit_status_2(tmp_path, capsys, bad):
    argv = tiny(tmp_path / "r", "--no-plots")   # an option given again: argparse keeps the last value
    with pytest.raises(SystemExit) as e:
        main(argv + bad)
    assert e.value.code == 2
    line = _error_line(capsys.readouterr().err)
    assert f"argument {bad[0]}" in line
    assert not (tmp_path / "r" / "runs").exists()


def test_out_must_be_a_folder(tmp_path, capsys):
    f = tmp_path / "notes.txt"
    f.write_text("mine")
    for out in (f, f / "sub"):
        with pytest.raises(SystemExit) as e:
            main(tiny(out, "--no-plots"))
        assert e.value.code == 2
        assert "argument --out" in _error_line(capsys.readouterr().err)
    assert f.read_text() == "mine"
    d = tmp_path / "d"
    d.mkdir()
    (d / "runs").write_text("x")
    with pytest.raises(SystemExit) as e:
        main(tiny(d, "--no-plots"))
    assert e.value.code == 2 and "runs" in _error_line(capsys.readouterr().err)


def test_good_edge_values_are_accepted():
    a = parse_args(["--duration", "0.3", "--tf", "0.1", "600", "inf", "--runs", "1000", "--workers", "64",
                    "--seed", str(2 ** 32 - 1000)])
    assert a.duration == 0.3 and a.tf == [0.1, 600.0, math.inf] and a.runs == 1000 and a.workers == 64


def test_bad_value_from_the_shell_exits_2_without_traceback(tmp_path):
    p = subprocess.run([sys.executable, "-m", "benchmarks", *tiny(tmp_path / "r"), "--seed", "-3"],
                       cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    assert "--seed" in _error_line(p.stderr) and p.stdout == ""


# ------------------------------------------------------------------ 5. repeated values

def test_repeated_values_are_dropped_in_order_with_a_note(tmp_path, capsys):
    a = parse_args(["--schemes", "ICS-AVOID", "NLVO", "ICS-AVOID", "--tf", "3", "1", "3.0", "inf", "Inf"])
    assert a.schemes == ["ICS-AVOID", "NLVO"] and a.tf == [3.0, 1.0, math.inf]
    out = tmp_path / "r"
    assert main(tiny(out, "--no-plots", tf=("1", "1"), schemes=("NLVO", "NLVO"))) == 0
    err = capsys.readouterr().err
    notes = [line for line in err.splitlines() if "repeated" in line]
    assert notes == ["note: repeated values dropped: --schemes NLVO, --tf 1"]
    runs = json.loads((out / "results.json").read_text())["runs"]
    assert len(runs) == 1 and len(list((out / "runs").iterdir())) == 1
    assert "| NLVO | 1 | 1 |" in (out / "report.md").read_text()   # one run, no ± over copies of it


# ------------------------------------------------------------------ 6. file modes

@pytest.mark.skipif(os.name != "posix", reason="POSIX file modes")
@pytest.mark.parametrize("umask", [0o022, 0o027], ids=["umask022", "umask027"])
def test_result_files_have_the_mode_of_new_files(tmp_path, umask):
    old = os.umask(umask)
    try:
        out = tmp_path / "r"
        main(tiny(out, "--no-plots"))
        target = 0o666 & ~umask
        files = [out / n for n in ("config.json", "results.json", "results.csv", "report.md")]
        files += list((out / "runs").iterdir())
        for f in files:
            assert stat.S_IMODE(f.stat().st_mode) == target, f
        write_atomic(tmp_path / "x.txt", "a")
        assert stat.S_IMODE((tmp_path / "x.txt").stat().st_mode) == target
    finally:
        os.umask(old)


def test_write_atomic_replaces_whole_or_not_at_all(tmp_path):
    f = tmp_path / "a.json"
    write_atomic(f, "old ± 1\n")
    write_atomic(f, "new\n")
    assert f.read_text(encoding="utf-8") == "new\n"
    with pytest.raises(TypeError):
        write_atomic(f, 123)                      # fails while writing
    assert f.read_text() == "new\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json"]   # no temporary file left


# ------------------------------------------------------------------ SPEC -> docs/contract.md

def test_help_and_docstrings_cite_the_contract_not_the_spec(capsys):
    with pytest.raises(SystemExit) as e:
        parse_args(["--help"])
    assert e.value.code == 0
    text = capsys.readouterr().out
    assert "docs/contract.md §9" in text and "§11" in text
    assert "pip install 'ics-safety[plots]'" in text and "repeated values" in text
    for mod in (cli, runner, report, plots):
        assert "SPEC" not in (mod.__doc__ or "") and "STYLE" not in (mod.__doc__ or ""), mod.__name__
    assert "SPEC" not in text
