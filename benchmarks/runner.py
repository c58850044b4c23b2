"""Benchmark runner: the grid of (scheme, t_F, seed) runs, resumable, results as data
(docs/contract.md §9, §11); the same for the recorded crowds (:class:`CrowdSpec`, docs/contract.md §15).

Each finished run is written atomically to ``OUT/runs/<scheme>_tf<t_F>_seed<seed>.json``;
an interrupted sweep started again skips the runs already there (nothing lost
or duplicated). ``results.json`` and ``results.csv`` are then rebuilt from the
run files. A run depends only on (scheme, t_F, seed, config), never on the
number of workers. The runs whose trajectories are plotted keep them in their files;
if such a run was made earlier without one, it is run again, recording.

A crowd run (:class:`CrowdSpec`) is fixed by (data file, scheme, notion, t_F, seed) and the settings
of its folder; its key holds the first 8 hex digits of the data file's SHA-256, so a changed file is
never mistaken for the one its earlier runs were made on.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import secrets
import sys
import re
import time
from collections.abc import Collection
from dataclasses import dataclass
from pathlib import Path

from safety.errors import InvalidInputError

from typing import TYPE_CHECKING

from .crowd import CROWD_FIELDS
from .report import CELL
from .scenario import BenchmarkConfig, make_scenario
from .simulate import simulate
from .user import is_user_spec, spec_filename, user_scheme

if TYPE_CHECKING:
    from .indoor import IndoorConfig

__all__ = ["RunSpec", "CrowdSpec", "make_scheme", "scenario_of", "run_grid", "write_atomic", "to_csv", "package_version",
           "FIELDS", "CROWD_CSV_FIELDS", "CROWD_EXTRA_FIELDS", "Interrupted",
           "provenance", "AXES", "AXIS_FIELDS"]

FIELDS = ["scheme", "t_f", "seed", *CELL, "duration", "collisions", "obstacle_collisions", "wall_collisions",
          "goals_reached", "distance", "steps", "no_admissible_steps", "decision_ms_median", "decision_ms_p99"]


def _num(v: float) -> str:
    """A number in a run's key: ``"inf"``, the short ``%g`` form when it gives the number back exactly
    (``5``, ``1.5``), else the shortest exact form (``2.0000001``); ``-0`` is ``0``. Two different
    values never share a key, and one value has one key."""
    if isinstance(v, float) and math.isinf(v):
        return "inf"
    if isinstance(v, int) and not isinstance(v, bool):
        return str(v)
    x = float(v) + 0.0
    short = f"{x:g}"
    return short if float(short) == x else repr(x)


#: the grid's axes beyond scheme, t_F and seed (``--obstacles``, ``--speed``, ``--robot``): the
#: configuration fields a run may set for itself, and the tag each puts in a run's key
AXES = {"obstacles": "n", "speed_min": "vmin", "speed_max": "vmax", "robot_model": ""}
#: the parameters every record carries (their values for that run), beyond the simulator's fields
AXIS_FIELDS = list(CELL)


@dataclass(frozen=True)
class RunSpec:
    """One run of the paper's (or the indoor) grid: ``scheme`` at ``t_f`` on the world of ``seed`` for
    ``duration`` s; ``axes``: the configuration fields this run sets differently from the sweep's
    (:data:`AXES`: the number of obstacles, their speed range, the robot model), as sorted pairs."""

    scheme: str
    t_f: float
    seed: int
    duration: float
    axes: tuple[tuple[str, object], ...] = ()

    @property
    def key(self) -> str:
        tags = "".join(f"_{AXES[k]}{_num(v)}" if isinstance(v, (int, float)) else f"_{v}" for k, v in self.axes)
        return f"{spec_filename(self.scheme)}_tf{_num(self.t_f)}_seed{self.seed}{tags}"

    def config(self, config: "BenchmarkConfig | IndoorConfig") -> "BenchmarkConfig | IndoorConfig":
        """The sweep's configuration with this run's axes set."""
        import dataclasses
        return dataclasses.replace(config, **dict(self.axes)) if self.axes else config  # type: ignore[arg-type]

    def run(self, config: "BenchmarkConfig | IndoorConfig", record_trajectory: bool) -> dict:
        """The run's record (with its ``"trajectory"`` if asked)."""
        return _run_one(self, self.config(config), record_trajectory)


#: what a crowd run's record holds beyond :data:`benchmarks.crowd.CROWD_FIELDS`: the scene's label, the
#: data file's SHA-256, the ``--max-radius-extra`` of its folder, the package version that made it, and
#: the part of ``collisions_admissible_no_violation`` with the robot moving (the passive notion's bug
#: detector: it promises nothing once the robot is at rest, docs/contract.md §12.2)
CROWD_EXTRA_FIELDS = ["scene", "data_sha256", "max_radius_extra", "package_version",
                      "active_collisions_admissible_no_violation"]
#: the columns of a crowd sweep's results.csv
CROWD_CSV_FIELDS = CROWD_FIELDS + CROWD_EXTRA_FIELDS


def package_version() -> str:
    """The installed version of ``ics-safety`` (provenance of a result), or ``"unknown"``."""
    from importlib import metadata
    try:
        return metadata.version("ics-safety")
    except metadata.PackageNotFoundError:   # pragma: no cover - run from a bare checkout
        return "unknown"


#: the libraries whose versions a result's provenance records (None: not installed)
PROVENANCE_LIBRARIES = ("numpy", "numba", "scipy", "clarabel", "matplotlib", "tqdm", "dask", "distributed", "pyrvo",
                        "cvxpy", "casadi", "shapely")


def _git_commit() -> tuple[str | None, bool | None]:
    """The commit of the checkout the package runs from, and whether tracked files differ from it;
    (None, None) for an installed copy or without git."""
    import subprocess
    root = Path(__file__).resolve().parent.parent
    if not (root / ".git").exists():
        return None, None
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5, check=True).stdout.strip() != ""
    except (OSError, subprocess.SubprocessError):
        return None, None
    return head or None, dirty


def provenance(executor: dict | None = None, argv: list[str] | None = None) -> dict:
    """Where a result comes from (results.json's ``"provenance"``, docs/contract.md §16): the package's
    version and git commit (when run from a checkout; ``git_dirty``: tracked files changed since),
    Python, the key libraries' versions, the machine (platform, CPU count) and how the runs were
    executed, with the command line."""
    import platform
    from importlib import metadata
    libs: dict[str, str | None] = {}
    for name in PROVENANCE_LIBRARIES:
        try:
            libs[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            libs[name] = None
    commit, dirty = _git_commit()
    return {"package": "ics-safety", "version": package_version(), "git_commit": commit, "git_dirty": dirty,
            "python": platform.python_version(), "implementation": platform.python_implementation(),
            "platform": platform.platform(), "machine": platform.machine(), "cpu_count": os.cpu_count(),
            "libraries": libs, "executor": executor or {},
            "argv": list(sys.argv[1:] if argv is None else argv)}


_WARM: set[tuple] = set()   # the kinds of crowd run this process has warmed up (CrowdSpec.run)


@dataclass(frozen=True)
class CrowdSpec:
    """One recorded-crowd run (docs/contract.md §15): ``scheme`` on the obsmat file ``path`` (labelled
    ``scene``, content hash ``sha256``) with knowledge horizon ``t_f`` (0: the tracker), ``seed``
    (start time and first goal), ``duration``; the disks grow at ``growth`` m/s up to ``max_radius``
    (None: uncapped). ``notion`` is ICS-AVOID's (``"ics"`` or ``"passive"``), None for the other
    schemes, which take none; ``max_radius_extra`` is the folder's setting, kept in the record; ``route``
    the task's route (:data:`benchmarks.crowd.ROUTES`)."""

    scene: str
    path: str
    sha256: str
    scheme: str
    notion: str | None
    t_f: float
    seed: int
    duration: float
    growth: float
    max_radius: float | None
    max_radius_extra: float
    route: str = "standing"

    @property
    def variant(self) -> str:
        """The scheme, with ICS-AVOID's notion: ``"ICS-AVOID passive"``, ``"TVDW"``."""
        return self.scheme + (f" {self.notion}" if self.notion else "")

    @property
    def key(self) -> str:
        name = re.sub(r"[^A-Za-z0-9.-]", "-", self.scene)
        variant = spec_filename(self.scheme) + (f"-{self.notion}" if self.notion else "")
        return f"{name}.{self.sha256[:8]}_{variant}_tf{_num(self.t_f)}_seed{self.seed}"

    def run(self, config: object, record_trajectory: bool) -> dict:
        """The run's record: :data:`benchmarks.crowd.CROWD_FIELDS` (``notion`` None for a scheme without
        one), then :data:`CROWD_EXTRA_FIELDS`, ``"events"`` (each contact episode) and, if asked,
        ``"trajectory"`` ``[(t, x, y)]``. ``config`` is unused (the spec holds everything)."""
        from . import crowd
        recording = crowd._load_cached(self.path)      # once per process and file
        warm = (self.scheme, self.notion, self.t_f > 0.0, math.isinf(self.t_f), self.growth > 0.0,
                self.max_radius is None, self.route)
        if warm not in _WARM:
            # the first decisions of a process load (or compile) the numba kernels: not decision time
            crowd.run_episode(recording, self.scheme, self.t_f, self.seed, duration=0.2, notion=self.notion or "ics",
                              growth=self.growth, max_radius=self.max_radius, route=self.route)
            _WARM.add(warm)
        run = crowd.run_episode(recording, self.scheme, self.t_f, self.seed, duration=self.duration,
                                notion=self.notion or "ics", growth=self.growth, max_radius=self.max_radius,
                                route=self.route, record_trajectory=record_trajectory)
        rec = run.record()
        rec["notion"] = self.notion
        rec.update({"scene": self.scene, "data_sha256": self.sha256, "max_radius_extra": self.max_radius_extra,
                    "package_version": package_version(),
                    "active_collisions_admissible_no_violation": sum(
                        bool(e["active"] and e["seen"] and e["admissible"] and not e["violated"]) for e in run.events)})
        rec["events"] = run.events
        if record_trajectory:
            rec["trajectory"] = run.trajectory
        return rec


def make_scheme(name: str, config: "BenchmarkConfig | IndoorConfig", t_f: float):
    """The scheme ``name`` for the robot of ``config``; NLVO's ``t_H = t_F`` (paper §V); a user's
    ``module:factory`` as ``factory(robot, t_f)`` (:mod:`benchmarks.user`)."""
    from schemes import CBFQP, DWA, MPC, ORCA, ICSAvoid, NLVO, TVDW
    robot = config.robot()
    if is_user_spec(name):
        return user_scheme(name, robot, t_f)
    if name == "TVDW":
        return TVDW(robot)
    if name == "NLVO":
        return NLVO(robot, t_horizon=config.nlvo_horizon_full if math.isinf(t_f) else t_f)
    if name == "ICS-AVOID":
        return ICSAvoid(robot)
    if name == "DWA":
        return DWA(robot)
    if name == "CBF-QP":
        return CBFQP(robot)  # type: ignore[arg-type]
    if name == "ORCA":
        return ORCA(robot)  # type: ignore[arg-type]
    if name == "MPC":
        return MPC(robot)  # type: ignore[arg-type]
    raise InvalidInputError("scheme", name, "one of TVDW, NLVO, ICS-AVOID, ORCA, CBF-QP, DWA, MPC, or module:factory")


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically: a temporary file in the same folder, fsync, then
    ``os.replace``; readers see the old file or the new one, never a part.

    The file gets the mode of any new file, ``0o666`` less the umask (``0o644`` under the usual
    ``022``): the temporary file is created with that mode and the kernel applies the umask, so the
    umask is never read (reading it means setting it, a race with other threads).
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)
    for _ in range(100):
        tmp = path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp"
        try:
            fd = os.open(tmp, flags, 0o666)
            break
        except FileExistsError:   # pragma: no cover - 48 random bits
            continue
    else:  # pragma: no cover
        raise FileExistsError(f"no free temporary name next to {path}")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    _fsync_dir(path.parent)


def _fsync_dir(folder: Path) -> None:
    """Make a rename in ``folder`` durable (POSIX); a no-op where folders cannot be opened."""
    try:
        dfd = os.open(folder, os.O_RDONLY)
    except OSError:   # pragma: no cover - e.g. Windows
        return
    try:
        os.fsync(dfd)
    except OSError:   # pragma: no cover - some file systems refuse
        pass
    finally:
        os.close(dfd)


def scenario_of(config, seed: int):
    """The scenario of ``seed`` under ``config``: the paper's (:class:`BenchmarkConfig`) or the indoor
    one (:class:`benchmarks.indoor.IndoorConfig`)."""
    if getattr(config, "scenario", "paper") == "indoor":
        from .indoor import make_indoor_scenario
        return make_indoor_scenario(config, seed)  # type: ignore[arg-type]
    return make_scenario(config, seed)


def _run_one(spec: RunSpec, config: "BenchmarkConfig | IndoorConfig", record_trajectory: bool) -> dict:
    scenario = scenario_of(config, spec.seed)
    res = simulate(make_scheme(spec.scheme, config, spec.t_f), scenario, spec.t_f, spec.duration,
                   record=record_trajectory)
    rec = res.record()
    rec.update({k: getattr(config, k) for k in AXIS_FIELDS})
    if record_trajectory:
        rec["trajectory"] = res.trajectory
        rec["decision_times_ms"] = res.decision_times_ms
    return rec


class Interrupted(Exception):
    """A sweep stopped by Ctrl-C (SIGINT): ``done`` of ``total`` runs are in ``out/runs`` (the finished
    ones, none lost); the same command resumes it."""

    def __init__(self, done: int, total: int, out: Path):
        super().__init__(f"interrupted: {done} of {total} runs are finished and kept in {out / 'runs'}; "
                         "run the same command again to resume")
        self.done, self.total, self.out = done, total, out


class _Sigint:
    """The sweep's SIGINT handler: it records the interrupt (``hit``), which the sweep acts on at its
    next safe point (before taking the next finished run: none is lost); while a run executes in
    this process (``asynchronous``) it raises KeyboardInterrupt at once, ending that run."""

    def __init__(self) -> None:
        self.hit = False
        self.asynchronous = False

    def __call__(self, signum, frame) -> None:
        first = not self.hit
        self.hit = True
        if first and self.asynchronous:
            raise KeyboardInterrupt


def run_grid(specs: list, config: "BenchmarkConfig | IndoorConfig | None", out: Path, workers: int = 2,
             progress: bool | str | None = None, trajectory_of: str | Collection[str] | None = None,
             scheduler: str | None = None, verbose: bool = False, failures: list | None = None) -> list[dict]:
    """Run every spec (:class:`RunSpec` or :class:`CrowdSpec`) not already in ``out/runs``, in this process,
    ``workers`` processes or on the Dask cluster ``scheduler`` (:class:`benchmarks.executor.Execution`);
    return the records of ``specs`` that exist, in ``specs`` order.

    Only the records of ``trajectory_of`` (a key, or a collection of keys) have a ``"trajectory"``;
    one is recorded if its run file has none. A run that raises does not stop the others: its
    traceback goes to ``out/failed/<key>.txt`` and, with ``failures`` (a list), a
    :class:`benchmarks.executor.Failure` is appended there; without it, the first failure is raised
    as a ``RuntimeError`` once the other runs are done. The first Ctrl-C stops the sweep, keeping
    every finished run, and raises :class:`Interrupted`. ``progress``: ``"bar"``, ``"lines"``,
    ``False`` (none) or None (a bar on a terminal, plain lines otherwise).
    """
    import signal
    import threading
    from .executor import Execution, Failure, Progress, kernels_cached
    runs = out / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    failed_dir = out / "failed"
    wanted = set() if trajectory_of is None else {trajectory_of} if isinstance(trajectory_of, str) \
        else set(trajectory_of)

    def missing(s) -> bool:
        f = runs / f"{s.key}.json"
        if not f.exists():
            return True
        # the trajectory wanted may be of a run made earlier without one: run it again, recording
        return s.key in wanted and not json.loads(f.read_text()).get("trajectory")

    unique = list(dict.fromkeys(specs))
    todo = [s for s in unique if missing(s)]
    mode = ("bar" if sys.stderr.isatty() else "lines") if progress is None or progress is True else \
        (progress or "off")
    bar = Progress(len(unique), len(unique) - len(todo), mode=str(mode), verbose=verbose)
    if todo and not kernels_cached():
        bar.line("compiling kernels (first run only: they are cached for the next ones)")
    fails: list = []
    guard = _Sigint()
    main = threading.current_thread() is threading.main_thread()
    t_run = time.perf_counter()

    def save(spec, outcome) -> None:
        if isinstance(outcome, Failure):
            fails.append(outcome)
            write_atomic(failed_dir / f"{spec.key}.txt", f"{outcome.error}\n\n{outcome.traceback}")
        else:
            write_atomic(runs / f"{spec.key}.json", json.dumps(outcome, sort_keys=True))
            (failed_dir / f"{spec.key}.txt").unlink(missing_ok=True)
        nonlocal t_run
        now = time.perf_counter()
        bar.advance(spec.key, outcome, now - t_run if ex.mode == "inline" else None)
        t_run = now

    ex = Execution(todo, config, wanted, workers=workers, scheduler=scheduler)
    old = None
    try:
        if main:
            old = signal.signal(signal.SIGINT, guard)
        try:
            ex.start()
            for spec, outcome in ex.outcomes(lambda: guard.hit, guard):
                save(spec, outcome)
        except KeyboardInterrupt:
            guard.hit = True
            for spec, outcome in ex.stop():      # finished while we stopped: kept too
                if not isinstance(outcome, Failure):
                    write_atomic(runs / f"{spec.key}.json", json.dumps(outcome, sort_keys=True))
            done = sum((runs / f"{s.key}.json").exists() for s in unique)
            bar.close()
            raise Interrupted(done, len(unique), out) from None
        finally:
            ex.close()
    finally:
        bar.close()
        if main:
            signal.signal(signal.SIGINT, old if old is not None else signal.default_int_handler)
    if fails and failures is None:
        raise RuntimeError(f"run {fails[0].key} failed: {fails[0].error}\n{fails[0].traceback}")
    if failures is not None:
        failures.extend(fails)
    records = []
    for s in specs:
        f = runs / f"{s.key}.json"
        if f.exists():
            r = json.loads(f.read_text())
            if s.key not in wanted:
                r.pop("trajectory", None)   # kept by runs plotted in earlier sweeps; not needed here
                r.pop("decision_times_ms", None)
            records.append(r)
    return records


def to_csv(records: list[dict], fields: list[str] | None = None) -> str:
    """``records`` as CSV with the columns ``fields`` (default :data:`FIELDS`, the paper's); other keys
    are left out."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=FIELDS if fields is None else fields, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in records:
        w.writerow(r)
    return buf.getvalue()
