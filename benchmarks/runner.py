"""Benchmark runner: the grid of (scheme, t_F, seed) runs, resumable, results as data
(docs/contract.md §9, §11).

Each finished run is written atomically to ``OUT/runs/<scheme>_tf<t_F>_seed<seed>.json``;
an interrupted sweep started again skips the runs already there (nothing lost
or duplicated). ``results.json`` and ``results.csv`` are then rebuilt from the
run files. A run depends only on (scheme, t_F, seed, config), never on the
number of workers. The one run whose trajectory is plotted keeps it in its file;
if that run was made earlier without it, it is run again, recording.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import secrets
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

from safety.errors import InvalidInputError

from .scenario import BenchmarkConfig, make_scenario
from .simulate import simulate

__all__ = ["RunSpec", "make_scheme", "run_grid", "write_atomic", "FIELDS"]

FIELDS = ["scheme", "t_f", "seed", "duration", "collisions", "obstacle_collisions", "wall_collisions",
          "goals_reached", "distance", "steps", "no_admissible_steps", "decision_ms_median", "decision_ms_p99"]


@dataclass(frozen=True)
class RunSpec:
    scheme: str
    t_f: float
    seed: int
    duration: float

    @property
    def key(self) -> str:
        tf = "inf" if math.isinf(self.t_f) else f"{self.t_f:g}"
        return f"{self.scheme}_tf{tf}_seed{self.seed}"


def make_scheme(name: str, config: BenchmarkConfig, t_f: float):
    """The scheme ``name`` for the robot of ``config``; NLVO's ``t_H = t_F`` (paper §V)."""
    from schemes import ICSAvoid, NLVO, TVDW
    robot = config.robot()
    if name == "TVDW":
        return TVDW(robot)
    if name == "NLVO":
        return NLVO(robot, t_horizon=config.nlvo_horizon_full if math.isinf(t_f) else t_f)
    if name == "ICS-AVOID":
        return ICSAvoid(robot)
    raise InvalidInputError("scheme", name, "one of TVDW, NLVO, ICS-AVOID")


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


def _run_one(spec: RunSpec, config: BenchmarkConfig, record_trajectory: bool) -> dict:
    scenario = make_scenario(config, spec.seed)
    res = simulate(make_scheme(spec.scheme, config, spec.t_f), scenario, spec.t_f, spec.duration,
                   record=record_trajectory)
    rec = res.record()
    if record_trajectory:
        rec["trajectory"] = res.trajectory
    return rec


def run_grid(specs: list[RunSpec], config: BenchmarkConfig, out: Path, workers: int = 2,
             progress: bool | None = None, trajectory_of: str | None = None) -> list[dict]:
    """Run every spec not already in ``out/runs``; return all records in ``specs`` order.

    Only the record of ``trajectory_of`` (a :attr:`RunSpec.key`) has a ``"trajectory"``; it is
    recorded if its run file has none.
    """
    runs = out / "runs"
    runs.mkdir(parents=True, exist_ok=True)

    def missing(s: RunSpec) -> bool:
        f = runs / f"{s.key}.json"
        if not f.exists():
            return True
        # the trajectory wanted may be of a run made earlier without one: run it again, recording
        return s.key == trajectory_of and not json.loads(f.read_text()).get("trajectory")

    todo = [s for s in dict.fromkeys(specs) if missing(s)]
    show = sys.stderr.isatty() if progress is None else progress
    t0 = time.perf_counter()
    done = len(specs) - len(todo)

    def tick(name: str) -> None:
        if show:
            n = len(specs)
            bar = "#" * int(30 * done / max(n, 1))
            sys.stderr.write(f"\r[{bar:<30}] {done}/{n} runs  {time.perf_counter() - t0:6.1f}s  {name:<28}")
            sys.stderr.flush()

    def save(spec: RunSpec, rec: dict) -> None:
        write_atomic(runs / f"{spec.key}.json", json.dumps(rec, sort_keys=True))

    tick("")
    if workers <= 1 or len(todo) <= 1:
        for s in todo:
            save(s, _run_one(s, config, s.key == trajectory_of))
            done += 1
            tick(s.key)
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futs = {pool.submit(_run_one, s, config, s.key == trajectory_of): s for s in todo}
            for f in as_completed(futs):
                s = futs[f]
                save(s, f.result())
                done += 1
                tick(s.key)
    if show:
        sys.stderr.write("\n")
    records = [json.loads((runs / f"{s.key}.json").read_text()) for s in specs]
    for s, r in zip(specs, records):
        if s.key != trajectory_of:
            r.pop("trajectory", None)   # kept by runs plotted in earlier sweeps; not needed here
    return records


def to_csv(records: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=FIELDS, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in records:
        w.writerow(r)
    return buf.getvalue()
