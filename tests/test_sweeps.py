"""Sweeps (docs/contract.md §16): the grid on a real Dask cluster (a scheduler and two workers started
here, no mock) gives the local run's records; a run that raises is reported with its traceback and
does not stop the others; the first Ctrl-C (a real SIGINT to a child process) keeps every finished
run and exits within 2 s with one line saying how to resume; progress and provenance."""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from benchmarks.__main__ import main
from benchmarks.executor import Failure, Progress, kernels_cached

ROOT = Path(__file__).resolve().parent.parent

#: a user scheme that raises at t_F = 5 s (the failure a sweep must survive); importable by the workers
FLAKY = '''
from schemes import TVDW


class Flaky:
    def __init__(self, robot, t_f):
        self.inner = TVDW(robot)
        self.t_f = t_f

    def decide(self, state, goal, world):
        if self.t_f == 5.0:
            raise ValueError("flaky scheme: t_F = 5 is refused")
        return self.inner.decide(state, goal, world)


def make(robot, t_f):
    return Flaky(robot, t_f)
'''


def _grid(out: Path, *extra: str) -> list[str]:
    return ["--runs", "2", "--duration", "3", "--tf", "1", "5", "--schemes", "TVDW", "ICS-AVOID", "--no-plots",
            "--out", str(out), *extra]


def _runs(out: Path) -> dict:
    d = json.loads((out / "results.json").read_text())
    return {(r["scheme"], str(r["t_f"]), r["seed"]): {k: v for k, v in r.items() if not k.startswith("decision_ms")}
            for r in d["runs"]}


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A Dask scheduler and two single-threaded workers on localhost, each its own process (the `dask`
    command-line tools), the workers able to import the test's user scheme."""
    from distributed import Client
    mods = tmp_path_factory.mktemp("mods")
    (mods / "flaky_scheme.py").write_text(FLAKY)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(mods), str(ROOT), os.environ.get("PYTHONPATH", "")])}
    dask = str(Path(sys.executable).parent / "dask")
    sched_file = tmp_path_factory.mktemp("sched") / "scheduler.json"
    # port 0: the scheduler takes a free port itself and writes its address to the file (no race)
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(sched_file)], env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)]
    try:
        deadline = time.time() + 60
        while not sched_file.exists() or not sched_file.read_text().strip().endswith("}"):
            assert procs[0].poll() is None and time.time() < deadline
            time.sleep(0.2)
        addr = json.loads(sched_file.read_text())["address"]
        for _ in range(2):
            procs.append(subprocess.Popen([dask, "worker", "--scheduler-file", str(sched_file), "--nthreads", "1",
                                           "--no-dashboard"], env=env,
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        with Client(addr, timeout=30) as c:
            c.wait_for_workers(2, timeout=60)
            assert len(c.scheduler_info()["workers"]) == 2
        yield addr, mods
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:   # pragma: no cover
                p.kill()


def test_a_real_dask_cluster_gives_the_local_records_and_resumes(cluster, tmp_path, capsys):
    addr, _ = cluster
    assert main(_grid(tmp_path / "local", "--workers", "1")) == 0
    assert main(_grid(tmp_path / "dask", "--scheduler", addr)) == 0
    local, dask = _runs(tmp_path / "local"), _runs(tmp_path / "dask")
    assert len(local) == 8 and local == dask            # bit-identical records, timings aside
    prov = json.loads((tmp_path / "dask" / "results.json").read_text())["provenance"]
    assert prov["executor"] == {"scheduler": addr}
    # resumable exactly as a local sweep: a deleted run is made again (on the cluster), the rest reused
    victim = sorted((tmp_path / "dask" / "runs").glob("ICS-AVOID_tf5_seed1.json"))[0]
    kept = {f.name: f.stat().st_mtime_ns for f in (tmp_path / "dask" / "runs").iterdir() if f != victim}
    victim.unlink()
    assert main(_grid(tmp_path / "dask", "--scheduler", addr)) == 0
    assert {f.name: f.stat().st_mtime_ns for f in (tmp_path / "dask" / "runs").iterdir() if f.name in kept} == kept
    assert _runs(tmp_path / "dask") == local
    capsys.readouterr()


def test_a_run_that_raises_on_a_worker_is_reported_and_the_others_finish(cluster, tmp_path, capsys, monkeypatch):
    addr, mods = cluster
    monkeypatch.syspath_prepend(str(mods))
    args = ["--runs", "2", "--duration", "2", "--tf", "1", "5", "--schemes", "flaky_scheme:make", "TVDW", "--no-plots",
            "--out", str(tmp_path / "r"), "--scheduler", addr]
    assert main(args) == 1
    err = capsys.readouterr().err
    assert "ValueError: flaky scheme: t_F = 5 is refused" in err and "Traceback" in err and "flaky_scheme.py" in err
    d = json.loads((tmp_path / "r" / "results.json").read_text())
    assert sorted(f["key"] for f in d["failed"]) == ["flaky_scheme~make_tf5_seed0", "flaky_scheme~make_tf5_seed1"]
    assert all("flaky_scheme.py" in f["traceback"] for f in d["failed"])
    assert sorted((r["scheme"], r["t_f"], r["seed"]) for r in d["runs"]) == [
        ("TVDW", 1.0, 0), ("TVDW", 1.0, 1), ("TVDW", 5.0, 0), ("TVDW", 5.0, 1),
        ("flaky_scheme:make", 1.0, 0), ("flaky_scheme:make", 1.0, 1)]
    assert (tmp_path / "r" / "failed" / "flaky_scheme~make_tf5_seed0.txt").read_text().startswith("ValueError")
    assert "## Failed runs" in (tmp_path / "r" / "report.md").read_text()


def test_a_failing_run_in_local_processes_is_reported_too(tmp_path, capsys, monkeypatch):
    (tmp_path / "flaky_scheme.py").write_text(FLAKY)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")]))
    args = ["--runs", "1", "--duration", "2", "--tf", "1", "5", "--schemes", "flaky_scheme:make", "--no-plots",
            "--out", str(tmp_path / "r")]
    for workers in ("1", "2"):
        assert main(args + ["--workers", workers]) == 1
        err = capsys.readouterr().err
        assert "ValueError: flaky scheme: t_F = 5 is refused" in err and "flaky_scheme.py" in err
        d = json.loads((tmp_path / "r" / "results.json").read_text())
        assert [r["t_f"] for r in d["runs"]] == [1.0] and len(d["failed"]) == 1


#: a user scheme whose process dies (not an exception) at t_F = 5 s
DIES = '''
import os
from schemes import TVDW


def make(robot, t_f):
    if t_f == 5.0:
        os._exit(3)
    return TVDW(robot)
'''


def test_a_run_that_kills_its_process_fails_alone(tmp_path, capsys, monkeypatch):
    (tmp_path / "dies_scheme.py").write_text(DIES)
    monkeypatch.syspath_prepend(str(tmp_path))
    args = ["--runs", "3", "--duration", "2", "--tf", "1", "5", "--schemes", "dies_scheme:make", "--no-plots",
            "--workers", "2", "--out", str(tmp_path / "r")]
    assert main(args) == 1
    capsys.readouterr()
    d = json.loads((tmp_path / "r" / "results.json").read_text())
    assert sorted(f["key"] for f in d["failed"]) == [f"dies_scheme~make_tf5_seed{i}" for i in range(3)]
    assert all("BrokenProcessPool" in f["error"] for f in d["failed"])
    assert sorted(r["seed"] for r in d["runs"]) == [0, 1, 2] and {r["t_f"] for r in d["runs"]} == {1.0}


# ------------------------------------------------------------------ Ctrl-C

def _interrupt(tmp_path: Path, *extra: str, group: bool = True) -> tuple[subprocess.CompletedProcess, float, Path]:
    """Start a sweep in a child process, send SIGINT once its first run file is there (to the whole
    process group, as a terminal's Ctrl-C does, or to the child alone); the child's result and how
    long it took to exit after the signal."""
    out = tmp_path / "r"
    args = [sys.executable, "-m", "benchmarks", "--runs", "4", "--duration", "20", "--tf", "1", "5",
            "--schemes", "TVDW", "ICS-AVOID", "--no-plots", "--out", str(out), *extra]
    p = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True)
    deadline = time.time() + 300
    while not (out / "runs").is_dir() or not any((out / "runs").glob("*.json")):
        assert p.poll() is None, p.communicate()
        assert time.time() < deadline
        time.sleep(0.05)
    t = time.perf_counter()
    os.killpg(p.pid, signal.SIGINT) if group else os.kill(p.pid, signal.SIGINT)
    o, e = p.communicate(timeout=60)
    return subprocess.CompletedProcess(args, p.returncode, o, e), time.perf_counter() - t, out


@pytest.mark.parametrize("extra, group", [((), True), (("--workers", "1"), False), (("--scheduler", "local:2"), True)],
                         ids=["processes-ctrl-c", "one-process-sigint", "local-cluster-ctrl-c"])
def test_ctrl_c_keeps_the_finished_runs_exits_within_2_s_and_resumes(tmp_path, extra, group):
    res, took, out = _interrupt(tmp_path, *extra, group=group)
    assert res.returncode == 130, res.stderr
    assert took < 2.0, took
    assert "Traceback" not in res.stderr and "KeyboardInterrupt" not in res.stderr, res.stderr
    last = res.stderr.strip().splitlines()[-1]
    assert "run the same command again to resume" in last
    kept = {f.name: f.read_text() for f in (out / "runs").glob("*.json")}
    assert 1 <= len(kept) < 16
    assert f"{len(kept)} of 16 runs" in last
    for text in kept.values():
        json.loads(text)                                  # whole files only
    assert not list((out / "runs").glob(".*.tmp"))
    # resume: only the missing runs are made; the kept files are untouched
    p = subprocess.run([sys.executable, "-m", "benchmarks", *res.args[3:]], cwd=ROOT, capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 0, p.stderr
    assert {f.name: f.read_text() for f in (out / "runs").glob("*.json") if f.name in kept} == kept
    assert len(json.loads((out / "results.json").read_text())["runs"]) == 16


# ------------------------------------------------------------------ progress, provenance

def test_progress_when_redirected_prints_plain_lines_with_rate_and_eta():
    buf = io.StringIO()
    p = Progress(4, 1, mode="lines", stream=buf, every=0.0)
    p.advance("a", {"collisions": 0, "goals_reached": 2})
    p.advance("b", Failure("b", "ValueError: x", "tb"))
    p.advance("c", {"collisions": 1, "goals_reached": 2})
    p.close()
    lines = buf.getvalue().splitlines()
    assert lines[0].startswith("progress: 2/4 runs (50%)") and "runs/min" in lines[0] and "ETA" in lines[0]
    assert "run b FAILED: ValueError: x" in lines
    assert lines[-1].startswith("progress: 4/4 runs (100%)") and "1 failed" in lines[-1] and "ETA" not in lines[-1]
    assert "\r" not in buf.getvalue()


def test_progress_bar_and_verbose_lines():
    buf = io.StringIO()
    p = Progress(2, 0, mode="bar", verbose=True, stream=buf)
    p.advance("TVDW_tf1_seed0", {"collisions": 3, "goals_reached": 1}, 1.25)
    p.close()
    text = buf.getvalue()
    assert "run TVDW_tf1_seed0: 3 collisions, 1 goals reached (1.2 s)" in text
    assert "1/2" in text and "run" in text                # tqdm's counter


def test_the_compiling_line_depends_on_numba_s_cache(tmp_path, monkeypatch):
    import safety
    fake = tmp_path / "safety"
    (fake / "__pycache__").mkdir(parents=True)
    monkeypatch.setattr(safety, "__file__", str(fake / "__init__.py"))
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    assert not kernels_cached()
    (fake / "__pycache__" / "_kernel.check-12.py311.nbi").write_bytes(b"")
    assert kernels_cached()


def test_results_json_records_provenance(tmp_path, capsys):
    assert main(["--runs", "1", "--duration", "1", "--tf", "1", "--schemes", "TVDW", "--no-plots", "--workers", "1",
                 "--out", str(tmp_path)]) == 0
    capsys.readouterr()
    d = json.loads((tmp_path / "results.json").read_text())
    prov = d["provenance"]
    import numpy
    import platform
    from benchmarks.runner import package_version
    assert prov["version"] == package_version() and prov["package"] == "ics-safety"
    assert prov["python"] == platform.python_version() and prov["cpu_count"] == os.cpu_count()
    assert prov["libraries"]["numpy"] == numpy.__version__ and "numba" in prov["libraries"]
    assert prov["executor"] == {"workers": 1}
    assert "--duration" in prov["argv"]
    if (ROOT / ".git").exists():
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True).stdout
        assert prov["git_commit"] == head.strip() and isinstance(prov["git_dirty"], bool)
    assert d["settings"]["config"]["duration"] == 1.0 and d["settings"]["seeds"] == [0]
    assert d["failed"] == []


def test_a_sweep_over_obstacles_and_speeds_records_every_parameter_and_plots_them(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    out = tmp_path / "r"
    args = ["--runs", "2", "--duration", "2", "--tf", "1", "inf", "--schemes", "TVDW", "ICS-AVOID", "--obstacles", "5", "23",
            "--speed", "1", "10", "2", "4", "--animate", "--workers", "2", "--out", str(out)]
    assert main(args) == 0
    capsys.readouterr()
    d = json.loads((out / "results.json").read_text())
    runs = d["runs"]
    assert len(runs) == 2 * 2 * 2 * 2 * 2                         # schemes x t_F x seeds x obstacles x speeds
    cells = {(r["robot_model"], r["obstacles"], r["speed_min"], r["speed_max"]) for r in runs}
    assert cells == {("point", n, lo, hi) for n in (5, 23) for lo, hi in ((1.0, 10.0), (2.0, 4.0))}
    assert d["settings"]["axes"] == {"robot_model": ["point"], "obstacles": [5, 23], "speed": [[1.0, 10.0], [2.0, 4.0]]}
    # each cell is its own world: the 5-obstacle runs are not the 23-obstacle ones
    files = sorted(f.name for f in (out / "runs").glob("TVDW_tf1_seed0*.json"))
    assert files == ["TVDW_tf1_seed0.json", "TVDW_tf1_seed0_n5.json", "TVDW_tf1_seed0_n5_vmax4_vmin2.json",
                     "TVDW_tf1_seed0_vmax4_vmin2.json"]
    for name in ("trajectories.png", "decision_times.png", "collisions_vs_tf.png", "collisions_vs_obstacles.png",
                 "collisions_vs_speed.png", "animation.gif"):
        assert (out / name).is_file(), name
    assert not (out / "collisions_vs_robot.png").exists()         # not swept
    text = (out / "report.md").read_text()
    assert "## Sweep: collisions per run" in text and "robot point, 5 obstacles, speeds 2-4 m/s" in text
    # the paper's numbers only beside the paper's settings, and 2 s runs are not the paper's
    assert "(paper" not in text and "(5)" not in text
    from PIL import Image
    with Image.open(out / "animation.gif") as im:
        assert im.n_frames == 21                                 # t = 0, 0.1, ..., 2 s
    head = (out / "results.csv").read_text().splitlines()[0]
    assert head.startswith("scheme,t_f,seed,robot_model,obstacles,speed_min,speed_max,duration")


def test_paper_numbers_only_with_the_paper_settings():
    from benchmarks.report import report
    from benchmarks.scenario import BenchmarkConfig
    recs = [{"scheme": "TVDW", "t_f": 1.0, "seed": i, "collisions": 3, "goals_reached": 1, "distance": 1.0,
             "no_admissible_steps": 0, "decision_ms_median": 1.0, "decision_ms_p99": 2.0, "robot_model": "point",
             "obstacles": 23, "speed_min": 1.0, "speed_max": 10.0} for i in range(5)]
    paper = BenchmarkConfig().to_dict()
    assert "3 (5)" in report(recs, paper)
    assert "(5)" not in report(recs, {**paper, "duration": 60.0})
    assert "(5)" not in report([{**r, "obstacles": 40} for r in recs], paper)
    assert "(5)" not in report([{**r, "robot_model": "unicycle"} for r in recs], {**paper, "robot_model": "unicycle"})


def test_scheduler_options_are_checked(capsys, tmp_path):
    for bad, what in ((["--scheduler", "local:0"], "local:N"), (["--scheduler", "local", "--workers", "2"], "not with --workers")):
        with pytest.raises(SystemExit) as e:
            main(["--out", str(tmp_path), *bad])
        assert e.value.code == 2
        assert what in capsys.readouterr().err


class _Spec:
    """A stand-in run: returns a record, or raises KeyboardInterrupt (an interrupt during the run)."""

    def __init__(self, key: str, interrupt: bool = False):
        self.key, self.interrupt = key, interrupt

    def run(self, config, record_trajectory):
        if self.interrupt:
            raise KeyboardInterrupt
        return {"collisions": 0, "goals_reached": 1, "key": self.key}


def test_the_sigint_handler_is_restored_and_an_interrupt_keeps_what_finished(tmp_path):
    from benchmarks.runner import Interrupted, run_grid
    before = signal.getsignal(signal.SIGINT)
    assert run_grid([_Spec("a"), _Spec("b")], None, tmp_path, workers=1, progress=False) == [
        {"collisions": 0, "goals_reached": 1, "key": "a"}, {"collisions": 0, "goals_reached": 1, "key": "b"}]
    assert signal.getsignal(signal.SIGINT) is before
    specs = [_Spec("c"), _Spec("d", interrupt=True), _Spec("e")]
    with pytest.raises(Interrupted) as e:
        run_grid(specs, None, tmp_path / "i", workers=1, progress=False)
    assert (e.value.done, e.value.total) == (1, 3) and "run the same command again" in str(e.value)
    assert sorted(f.name for f in (tmp_path / "i" / "runs").iterdir()) == ["c.json"]
    assert signal.getsignal(signal.SIGINT) is before


def test_keys_tell_every_cell_apart():
    from benchmarks.runner import RunSpec
    a = RunSpec("TVDW", 5.0, 0, 10.0, (("speed_max", 10.0), ("speed_min", 2.0)))
    b = RunSpec("TVDW", 5.0, 0, 10.0, (("speed_max", 10.0), ("speed_min", 2.0000001)))
    assert a.key == "TVDW_tf5_seed0_vmax10_vmin2" and a.key != b.key
    assert RunSpec("TVDW", 1.0000001, 0, 10.0).key != RunSpec("TVDW", 1.0, 0, 10.0).key
    assert RunSpec("TVDW", 5.0, 0, 10.0, (("speed_min", -0.0),)).key == RunSpec("TVDW", 5.0, 0, 10.0, (("speed_min", 0.0),)).key
