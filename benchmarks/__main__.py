"""``python -m benchmarks``: reproduce and extend Table I of the paper (docs/contract.md §9), or run the
schemes among recorded crowds (``--scenario crowd``, docs/contract.md §15).

With no arguments: TVDW, NLVO and ICS-AVOID x t_F in {1, 3, 5} s x 5 seeds x
120 s, on both cores, results in ``results/``. ``--quick`` is a short smoke run
(1 seed, 10 s, t_F 1 and 5 s) in ``results/quick/``.

``--scenario indoor``: an office floor shipped as a ROS map (rooms, a corridor, doorways, furniture),
people walking between its rooms, the robot driving between random goals in free space: TVDW,
NLVO, ICS-AVOID x t_F in {1, 3, 5} s x 5 seeds x 120 s, results in ``results/indoor/``.

``--scenario crowd``: a robot shuttles among real recorded pedestrians - the shipped UCY scenes
zara01, zara02 and students03, or any obsmat files given with ``--data`` (plain or gzip): TVDW,
NLVO, ICS-AVOID (notions passive and ics) and BASELINE (no avoidance) x t_F = 0 (a tracker's
model) x 5 seeds x 120 s, results in ``results/crowd/``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import sys
import textwrap
from pathlib import Path

from safety.errors import InvalidInputError

from . import crowd, plots
from .report import GROWTH_WHY, crowd_report, data_attribution, report
from .indoor import IndoorConfig
from .user import is_user_spec, load_factory
from .runner import (CROWD_CSV_FIELDS, CrowdSpec, Interrupted, RunSpec, provenance, run_grid, scenario_of, to_csv,
                     write_atomic)
from .scenario import BenchmarkConfig
from proofs.audit import parse_scheduler

SCHEME_NAMES = ("TVDW", "NLVO", "ICS-AVOID")
PEER_NAMES = ("ORCA", "CBF-QP", "DWA", "MPC")                                  # peers (docs/contract.md §16), on request
CROWD_SCHEME_NAMES = (*SCHEME_NAMES, crowd.BASELINE)   # the crowd adds the no-avoidance baseline
NOTIONS = ("passive", "ics")                           # ICS-AVOID's, docs/contract.md §12.2

#: Upper limits of the options (documented in ``--help``): beyond them a sweep is a typo, not a plan.
MAX_RUNS = 1000          # seeds per scheme and t_F
MAX_DURATION = 3600.0    # s per run (the paper's runs are 120 s)
MAX_TF = 600.0           # s, finite knowledge horizons ('inf' is allowed)
MAX_WORKERS = 64
MAX_SEED = 2 ** 32 - 1   # the last seed, seed + runs - 1
DT = BenchmarkConfig().dt  # the control period: shortest duration and t_F
MAX_GROWTH = 10.0        # m/s, --growth (a disk growing faster than any person walks or runs)
MAX_RADIUS_EXTRA = 100.0  # m, --max-radius-extra
MAX_OBSTACLES = 500      # --obstacles
MAX_SPEED = 50.0         # m/s, --speed

QUICK = {"runs": 1, "duration": 10.0, "tf": [1.0, 5.0], "out": Path("results") / "quick",
         "schemes": list(SCHEME_NAMES)}
FULL = {"runs": 5, "duration": 120.0, "tf": [1.0, 3.0, 5.0], "out": Path("results"), "schemes": list(SCHEME_NAMES)}
#: the crowd's defaults (docs/contract.md §15); the growth's reason is GROWTH_WHY
CROWD = {"runs": 5, "duration": 120.0, "tf": [0.0], "out": Path("results") / "crowd",
         "schemes": list(CROWD_SCHEME_NAMES), "notion": list(NOTIONS), "growth": 0.5, "max_radius_extra": 0.5,
         "route": crowd.ROUTES[0]}
CROWD_ONLY = ("data", "notion", "growth", "max_radius_extra", "route")   # options refused with --scenario paper/indoor
GRID_ONLY = ("robot", "obstacles", "speed")                        # options refused with --scenario crowd
#: the robot models of ``--robot`` (paper scenario; docs/choices.md "Robot models")
ROBOTS = ("point", "unicycle", "car")

EPILOG = f"""\
limits (anything else is refused with exit status 2, see docs/contract.md §11):
  --runs 1..{MAX_RUNS}; --workers 1..{MAX_WORKERS}; --seed >= 0 with seed + runs - 1 <= 2**32 - 1;
  --duration from one control period ({DT:g} s) to {MAX_DURATION:g} s, a whole number of periods;
  --tf from {DT:g} s to {MAX_TF:g} s, or 'inf' (crowd: also 0); --out a folder (made if missing), not a file.
repeated values (--schemes NLVO NLVO, --tf 1 1) are dropped, keeping the first of each,
with a note: a run is fixed by (scheme, t_F, seed), so a repeat would only count it twice.
--quick sets 1 seed, 10 s, t_F 1 and 5 s and --out results/quick; options given with it win.

OUT/runs/ keeps one file per finished run: started again with the same --out, a sweep skips
the runs already there (so an interrupted sweep resumes, and a larger one reuses them); a folder
holding runs of another configuration (e.g. another --duration) is refused, naming the settings
that differ. results.json, results.csv, report.md and the plots are re-made each time from
this invocation's runs; plots that are not made (--no-plots, no matplotlib) are removed rather
than left describing earlier results. Plots need matplotlib: pip install 'ics-safety[plots]'.
"""
EPILOG += "\n" + textwrap.fill(
    "Sweeps (docs/contract.md §16): the grid is schemes x --tf x seeds x --robot x --obstacles x --speed pairs (each "
    "record carries robot_model, obstacles, speed_min, speed_max). --scheduler tcp://HOST:PORT runs it on a Dask "
    "cluster (its workers need this package, the same version, and any module:factory scheme importable), "
    "--scheduler local[:N] on a LocalCluster of N processes; the records are those of a local run. A run that "
    "raises is reported with its traceback (OUT/failed/, results.json 'failed', exit status 1) and the others "
    "finish. Ctrl-C: the finished runs are kept, exit status 130, the same command resumes. Progress goes to "
    "stderr: a bar on a terminal, a line every 10 s otherwise, -v a line per run.", 96) + "\n"
EPILOG += "\n" + textwrap.fill(
    "--scenario indoor (docs/contract.md §14): the office map benchmarks/data/indoor/office.yaml (30 m x 20 m, a ROS "
    "map read with safety.load_ros_map), 10 people (0.3 m disks, 0.5 to 1.5 m/s) walking between its rooms on closed "
    "routes, the robot PointMass(0.3 m, a_max 2 m/s^2, v_max 1.5 m/s, dt 0.1 s) following routes between random goals "
    "(each waypoint a goal); the same options and defaults as the paper scenario (--quick too: results/indoor/quick), "
    "--robot point or unicycle (same disk and bounds, omega_max 1.5 rad/s; the car does not fit the doorways), "
    "--out results/indoor[/unicycle]; wall_collisions counts the map's polygons.", 96) + "\n"
EPILOG += "\n" + textwrap.fill(
    "--scenario crowd (docs/contract.md §15): the robot PointMass(0.3 m, a_max 2 m/s^2, v_max 1.5 m/s, dt 0.1 s) "
    "shuttles between two goals across the main walking direction of recorded people (0.3 m disks). Without "
    "--data, the shipped UCY scenes zara01, zara02 and students03 (their source and attribution are printed); "
    "--data takes any obsmat files (frame id x z y vx vz vy, plain or gzip). Defaults: --schemes TVDW NLVO "
    "ICS-AVOID BASELINE (BASELINE: no avoidance), --notion passive ics (ICS-AVOID is run under each; the other "
    "schemes take no notion and their records say null), --tf 0 (allowed here: a tracker's model, the current "
    "position and the velocity over the last 0.4 s; t_F > 0: the recorded future up to t + t_F), --runs 5 (the "
    "seed draws each run's start time and first goal), --duration 120, --out results/crowd.", 96) + "\n" + \
    textwrap.fill(f"--growth G (0..{MAX_GROWTH:g} m/s, default 0.5): each predicted disk grows as r + G t. Why 0.5: "
                  f"{GROWTH_WHY}. --max-radius-extra M (0..{MAX_RADIUS_EXTRA:g} m, default 0.5): under the ics "
                  "notion (and for TVDW and NLVO) the radius is capped at 0.3 + M (an uncapped disk swallows every "
                  "place to rest); passive runs are uncapped.", 96) + "\n" + \
    textwrap.fill(f"--route standing (default): each period the schemes steer to the point {crowd.ROUTE_LOOKAHEAD:g} m "
                  "along the shortest route around the people standing then (the robot's own planner; the baseline "
                  "goes straight); --route straight: to the goal itself. Why: people stand for minutes on the line "
                  "between zara02's goals, where a local scheme waits in front of them.", 96) + "\n" + \
    textwrap.fill("A crowd run is fixed by (data file, scheme, notion, t_F, seed); the settings of its folder are "
                  "--duration, --growth, --max-radius-extra and --route. --quick is for the paper scenario (a short crowd "
                  "run: --runs 1 --duration 10). Plots: scene_<scene>.png (one run per scene: ICS-AVOID passive "
                  "if run, the first t_F and seed) and collisions_per_scheme.png.", 96) + "\n"


def _tf(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers or 'inf', got {text!r}") from None
    if math.isinf(x) and x > 0:
        return x
    if x == 0.0:
        return 0.0        # the tracker model: --scenario crowd only (checked with the scenario)
    if not (DT <= x <= MAX_TF):
        raise argparse.ArgumentTypeError(f"expected a horizon from {DT:g} to {MAX_TF:g} s or 'inf' "
                                         f"(or 0 with --scenario crowd), got {text!r}")
    return x


def _bounded(kind, lo, hi, what: str):
    def parse(text: str):
        try:
            x = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if not (lo <= x <= hi):     # also refuses nan
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return x
    return parse


def _duration(text: str) -> float:
    x = _bounded(float, DT, MAX_DURATION, f"a duration from {DT:g} to {MAX_DURATION:g} s")(text)
    periods = x / DT
    if abs(periods - round(periods)) > 1e-9 * max(1.0, periods):
        raise argparse.ArgumentTypeError(f"expected a whole number of control periods ({DT:g} s), got {text!r}")
    return x


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__, epilog=EPILOG,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--runs", type=_bounded(int, 1, MAX_RUNS, f"a whole number of runs from 1 to {MAX_RUNS}"),
                   help=f"seeds per scheme and t_F (default 5; at most {MAX_RUNS})")
    p.add_argument("--duration", type=_duration,
                   help=f"seconds per run (default 120; {DT:g} to {MAX_DURATION:g}, whole control periods)")
    p.add_argument("--tf", type=_tf, nargs="+",
                   help=f"knowledge horizons t_F in s (default 1 3 5; {DT:g} to {MAX_TF:g}); 'inf' = full knowledge; "
                        "crowd: default 0, the tracker")
    p.add_argument("--schemes", nargs="+", metavar="SCHEME",
                   help="TVDW, NLVO, ICS-AVOID (the default), the peers ORCA, CBF-QP, DWA and MPC, crowd: also BASELINE (no avoidance, the "
                        "default there); or your own as module:factory, factory(robot, t_f) returning an object with "
                        "decide()")
    p.add_argument("--seed", type=_bounded(int, 0, MAX_SEED, "a seed from 0 to 2**32 - 1"), default=0,
                   help="first seed (runs use seed, seed+1, ...; default 0)")
    p.add_argument("--workers", type=_bounded(int, 1, MAX_WORKERS, f"a number of processes from 1 to {MAX_WORKERS}"),
                   default=None, help=f"processes on this machine (default 2: both cores; at most {MAX_WORKERS})")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run the grid on Dask (pip install 'ics-safety[dask]'): tcp://HOST:PORT of a running "
                        "scheduler (dask scheduler / dask worker; the workers need this package, the same version), "
                        "or local[:N] for a LocalCluster of N processes here (default 2); instead of --workers")
    p.add_argument("-v", "--verbose", action="store_true", help="a line per finished run")
    p.add_argument("--out", type=Path, help="output folder (default results/, with --quick results/quick/, crowd results/crowd/)")
    p.add_argument("--quick", action="store_true", help="smoke run: 1 seed, 10 s, t_F 1 and 5, in results/quick/")
    p.add_argument("--no-plots", action="store_true", help="skip the plots (and remove old ones in --out)")
    p.add_argument("--animate", action="store_true",
                   help="also write animation.gif: the trajectory run (ICS-AVOID, first seed, largest finite t_F) "
                        "with the obstacles, their predicted futures and the robot's braking reach")
    p.add_argument("--robot", choices=ROBOTS, default=None, nargs="+",
                   help="paper: the robot model(s), a grid axis, point (the paper's robot A, default), unicycle (omega_max 1.5 rad/s) or "
                        "car (a 4 m x 1.8 m kinematic bicycle, wheelbase 2.5 m, steer_max 0.5 rad, three disks); "
                        "the same a_max, v_max and dt; one model other than point: default --out results/ROBOT/")
    p.add_argument("--obstacles", type=_bounded(int, 1, MAX_OBSTACLES, f"a number of obstacles from 1 to {MAX_OBSTACLES}"),
                   nargs="+", metavar="N",
                   help="a grid axis: the numbers of moving obstacles (paper: default 23; indoor: people, default 10)")
    p.add_argument("--speed", type=_bounded(float, 0.0, MAX_SPEED, f"a speed from 0 to {MAX_SPEED:g} m/s"), nargs="+",
                   metavar="LO HI", help="a grid axis: the obstacles' speed ranges, pairs LO HI in m/s (speeds drawn "
                                         "uniformly in [LO, HI]; paper: default 1 10; indoor 0.5 1.5); e.g. 1 5 1 10")
    p.add_argument("--scenario", choices=("paper", "indoor", "crowd"), default="paper",
                   help="paper: the paper's random B-spline world (default); indoor: an office map with people walking "
                        "between rooms (§14); crowd: recorded pedestrians (§15)")
    p.add_argument("--data", type=Path, nargs="+", metavar="FILE",
                   help="crowd: obsmat files, plain or gzip (default: the shipped zara01, zara02, students03)")
    p.add_argument("--notion", nargs="+", choices=NOTIONS,
                   help="crowd: ICS-AVOID's notions, ics and/or passive (default passive ics: both)")
    p.add_argument("--growth", type=_bounded(float, 0.0, MAX_GROWTH, f"a growth from 0 to {MAX_GROWTH:g} m/s"),
                   help="crowd: growth of the predicted disks in m/s (default 0.5: see below)")
    p.add_argument("--max-radius-extra", type=_bounded(float, 0.0, MAX_RADIUS_EXTRA,
                                                       f"an extra radius from 0 to {MAX_RADIUS_EXTRA:g} m"),
                   help="crowd: the ics notion's cap on a grown disk = person radius + M (default 0.5 m)")
    p.add_argument("--route", choices=crowd.ROUTES,
                   help="crowd: steer along the route around standing people (standing, default) or straight at "
                        "the goal (straight)")
    return p


def _unique(values: list) -> tuple[list, list]:
    """``values`` without repeats (first occurrence kept, order kept), and the repeated values."""
    seen, keep, dup = set(), [], []
    for v in values:
        if v in seen:
            if v not in dup:
                dup.append(v)
        else:
            seen.add(v)
            keep.append(v)
    return keep, dup


def _tf_text(t: float) -> str:
    return "inf" if math.isinf(t) else f"{t:g}"


def _validate(p: argparse.ArgumentParser, a: argparse.Namespace) -> argparse.Namespace:
    a.notes = []
    if a.scheduler is not None:
        if a.workers is not None:
            p.error("argument --scheduler: not with --workers (the cluster's workers run the grid)")
        try:
            parse_scheduler(a.scheduler)
        except InvalidInputError as e:
            p.error(f"argument --scheduler: {e}")
    a.workers = 2 if a.workers is None else a.workers
    if a.animate and (a.no_plots or a.scenario == "crowd"):
        p.error("argument --animate: " + ("not with --no-plots" if a.no_plots else
                                          "only with --scenario paper or indoor"))
    robots = a.robot or []
    if any(r != "point" for r in robots):
        point_only = [n for n in a.schemes or [] if n in ("ORCA", "CBF-QP", "MPC")]
        if point_only:
            p.error(f"argument --schemes: {', '.join(point_only)} drive the point mass only (--robot "
                    f"{' '.join(robots)} needs TVDW, NLVO, ICS-AVOID, DWA or your own)")
    if a.speed is not None:
        if len(a.speed) % 2:
            p.error("argument --speed: expected pairs LO HI (an even number of values)")
        pairs = [(a.speed[i] + 0.0, a.speed[i + 1] + 0.0) for i in range(0, len(a.speed), 2)]   # -0 is 0
        bad = [f"{lo:g} {hi:g}" for lo, hi in pairs if lo > hi]
        if bad:
            p.error(f"argument --speed: each pair is LO HI with LO <= HI, got {', '.join(bad)}")
        a.speed = pairs
    for name in a.schemes or []:
        if name in CROWD_SCHEME_NAMES or name in PEER_NAMES:
            continue
        if not is_user_spec(name):
            p.error(f"argument --schemes: invalid choice {name!r} (choose from "
                    f"{', '.join(CROWD_SCHEME_NAMES + PEER_NAMES)}, or module:factory)")
        try:
            load_factory(name)
        except InvalidInputError as e:
            p.error(f"argument --schemes: {e}")
    if a.scenario in ("paper", "indoor"):
        for k in CROWD_ONLY:
            if getattr(a, k) is not None:
                p.error(f"argument --{k.replace('_', '-')}: only with --scenario crowd")
        if a.scenario == "indoor" and "car" in robots:
            p.error("argument --robot: --scenario indoor takes point or unicycle (the car's 4 m x 1.8 m body does "
                    "not fit the office's 1.6 m doorways)")
        if a.schemes is not None and crowd.BASELINE in a.schemes:
            p.error(f"argument --schemes: {crowd.BASELINE} (no avoidance) is for --scenario crowd only")
        if a.tf is not None and 0.0 in a.tf:
            p.error(f"argument --tf: expected a horizon from {DT:g} to {MAX_TF:g} s or 'inf', got '0' "
                    "(t_F = 0, the tracker model, is for --scenario crowd)")
        base = dict(QUICK if a.quick else FULL)
        if a.scenario == "indoor":
            base["out"] = Path("results") / "indoor" / ("quick" if a.quick else "") / (
                robots[0] if len(set(robots)) == 1 and robots[0] != "point" else "")
        elif len(set(robots)) == 1 and robots[0] != "point":
            base["out"] = base["out"] / robots[0]
    else:
        for k in GRID_ONLY:
            if getattr(a, k) is not None:
                p.error(f"argument --{k}: only with --scenario paper or indoor (the crowd benchmark's robot is the "
                        "point mass, its people are recorded)")
        if a.quick:
            p.error("argument --quick: only with --scenario paper or indoor (a short crowd run: --runs 1 --duration 10)")
        base = CROWD
    for k, v in base.items():
        if getattr(a, k) is None:
            setattr(a, k, v)
    if a.seed + a.runs - 1 > MAX_SEED:
        p.error(f"argument --seed: the last seed, seed + runs - 1 = {a.seed + a.runs - 1}, exceeds 2**32 - 1")
    a.schemes, dup_s = _unique(a.schemes)
    a.tf, dup_t = _unique(a.tf)
    dups = ([f"--schemes {' '.join(dup_s)}"] if dup_s else []) + \
           ([f"--tf {' '.join(_tf_text(t) for t in dup_t)}"] if dup_t else [])
    for k in GRID_ONLY:
        if getattr(a, k) is not None:
            keep, dup = _unique(getattr(a, k))
            setattr(a, k, keep)
            dups += [f"--{k} " + " ".join(f"{v[0]:g} {v[1]:g}" if isinstance(v, tuple) else str(v) for v in dup)] \
                if dup else []
    if a.scenario == "crowd":
        a.notion, dup_n = _unique(a.notion)
        dups += [f"--notion {' '.join(dup_n)}"] if dup_n else []
        if a.data is not None:
            keep, dup_d = _unique([Path(os.path.abspath(f)) for f in a.data])
            a.data = keep
            dups += [f"--data {' '.join(str(f) for f in dup_d)}"] if dup_d else []
        if "ICS-AVOID" not in a.schemes and a.notion != CROWD["notion"]:
            a.notes.append("--notion applies to ICS-AVOID only, which is not among --schemes")
    a.duplicates = dups
    return a


def parse_args(argv=None):
    """The options of ``argv``, validated (a bad value exits with status 2, as argparse does)."""
    p = _parser()
    return _validate(p, p.parse_args(argv))


def _differences(old: dict, new: dict) -> list[str]:
    keys = list(new) + [k for k in old if k not in new]
    missing = "(not set)"
    return [f"{k}: {old.get(k, missing)} there, {new.get(k, missing)} now" for k in keys
            if old.get(k, missing) != new.get(k, missing)]


def _check_out(p: argparse.ArgumentParser, out: Path, config: dict) -> None:
    """``out`` is (or can be made) a folder of runs of ``config``; otherwise a one-line error, exit 2."""
    if out.exists() and not out.is_dir():
        p.error(f"argument --out: {out} exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        p.error(f"argument --out: cannot make the folder {out}: {e.strerror or e}")
    if not os.access(out, os.W_OK | os.X_OK):
        p.error(f"argument --out: cannot write in the folder {out}")
    if (out / "runs").exists() and not (out / "runs").is_dir():
        p.error(f"argument --out: {out / 'runs'} must be the folder of runs, it is a file")
    if (out / "config.json").is_dir():
        p.error(f"argument --out: {out / 'config.json'} must be a file, it is a folder")
    cfg_file = out / "config.json"
    if cfg_file.exists():
        try:
            old = json.loads(cfg_file.read_text(encoding="utf-8"))
            old_config = old["config"]
            if not isinstance(old_config, dict):
                raise TypeError
        except (OSError, ValueError, KeyError, TypeError):
            p.error(f"argument --out: {cfg_file} is not a readable benchmark configuration; use another --out")
        diff = _differences(old_config, config)
        if diff:
            p.error(f"{out} holds runs made with another configuration ({'; '.join(diff)}); "
                    f"use another --out, or the same settings")


def main(argv=None) -> int:
    p = _parser()
    a = _validate(p, p.parse_args(argv))
    a.argv = list(sys.argv[1:] if argv is None else argv)
    if a.scenario == "crowd":
        return _main_crowd(p, a)
    return _main_paper(p, a)


def _main_paper(p: argparse.ArgumentParser, a: argparse.Namespace) -> int:
    """The paper scenario and the indoor one (the same grid of runs, records and report layout). The
    grid's axes (--robot, --obstacles, --speed) give each run the values it sets differently from the
    folder's configuration (a single --robot other than point is the folder's own robot)."""
    indoor = a.scenario == "indoor"
    robots = a.robot or ["point"]
    Cfg = IndoorConfig if indoor else BenchmarkConfig
    config: BenchmarkConfig | IndoorConfig = Cfg(duration=a.duration, robot_model=robots[0] if len(robots) == 1 else "point")
    out: Path = a.out
    _check_out(p, out, config.to_dict())
    if a.duplicates:
        print(f"note: repeated values dropped: {', '.join(a.duplicates)}", file=sys.stderr)
    cells = []
    for robot in robots:
        for n in a.obstacles or [config.obstacles]:
            for lo, hi in a.speed or [(config.speed_min, config.speed_max)]:
                want = {"robot_model": robot, "obstacles": n, "speed_min": float(lo), "speed_max": float(hi)}
                cells.append(tuple(sorted((k, v) for k, v in want.items() if getattr(config, k) != v)))
    settings = {"config": config.to_dict(), "schemes": a.schemes,
                "t_f": ["inf" if math.isinf(t) else t for t in a.tf], "seeds": [a.seed + i for i in range(a.runs)],
                "axes": {"robot_model": robots, "obstacles": a.obstacles or [config.obstacles],
                         "speed": [list(v) for v in a.speed or [(config.speed_min, config.speed_max)]]}}
    write_atomic(out / "config.json", json.dumps(settings, indent=1))
    specs = [RunSpec(sc, t, a.seed + i, a.duration, cell) for cell in cells for sc in a.schemes for t in a.tf
             for i in range(a.runs)]
    finite = [t for t in a.tf if not math.isinf(t)]
    traj_tf = max(finite) if finite else a.tf[0]
    traj_scheme = "ICS-AVOID" if "ICS-AVOID" in a.schemes else a.schemes[0]
    # a trajectory per scheme on the same world (the first cell, seed and the largest finite t_F)
    traj_specs = {sc: RunSpec(sc, traj_tf, a.seed, a.duration, cells[0]) for sc in a.schemes}
    by_key, failures, executor = _sweep(a, specs, config, out, {s.key for s in traj_specs.values()})
    lean = [{k: v for k, v in r.items() if k not in ("trajectory", "decision_times_ms")} for r in by_key.values()]
    write_atomic(out / "results.json", json.dumps({"settings": settings, "provenance": provenance(executor, a.argv), "runs": lean,
                                                   "failed": [f.to_dict() for f in failures]},
                                                  indent=1, sort_keys=True))
    write_atomic(out / "results.csv", to_csv(lean))
    text = report(lean, {**config.to_dict(), "runs": a.runs}) + _failed_section(failures)
    write_atomic(out / "report.md", text)
    print(text)
    if lean and _plots_wanted(a, out, plots.remove_plots):
        shown = traj_specs[traj_scheme].config(config)
        trajs = {sc: by_key[s.key] for sc, s in traj_specs.items() if s.key in by_key}
        made = plots.plot_all(lean, scenario_of(shown, a.seed), trajs.get(traj_scheme), out, slice_tf=traj_tf,
                              paper=plots_paper(shown), slice_velocity=(1.0, 0.0) if indoor else (3.0, 0.0),
                              trajectories_of=trajs, config=config.to_dict())
        if a.animate and traj_scheme in trajs:
            made.append(plots.animate(scenario_of(shown, a.seed), trajs[traj_scheme], out / "animation.gif"))
        print("plots: " + ", ".join(str(q) for q in made))
    print(f"results: {out / 'results.json'}, {out / 'results.csv'}, {out / 'report.md'}")
    return _report_failures(failures, out)


def plots_paper(config) -> bool:
    """Whether the paper's Table I values belong beside these runs (the paper's settings exactly)."""
    from .report import is_paper_setting
    return is_paper_setting({"scenario": getattr(config, "scenario", "paper"), **config.to_dict()})


def _sweep(a: argparse.Namespace, specs: list, config, out: Path, trajectory_of) -> tuple[dict, list, dict]:
    """Run the grid (:func:`benchmarks.runner.run_grid`) as the options say: the finished records by key,
    the failed runs (:class:`benchmarks.executor.Failure`) and the executor's provenance entry."""
    failures: list = []
    executor = {"scheduler": a.scheduler} if a.scheduler else {"workers": a.workers}
    records = run_grid(specs, config, out, workers=a.workers, scheduler=a.scheduler, trajectory_of=trajectory_of,
                       verbose=a.verbose, failures=failures)
    done = [s for s in specs if (out / "runs" / f"{s.key}.json").exists()]   # run_grid's records, in order
    return {s.key: r for s, r in zip(done, records)}, failures, executor


def _report_failures(failures: list, out: Path) -> int:
    """Each failed run's traceback on stderr (also in OUT/failed/); the exit status: 1 if any failed."""
    for f in failures:
        print(f"run {f.key} failed ({out / 'failed' / (f.key + '.txt')}):\n{f.traceback}", file=sys.stderr)
    if failures:
        print(f"{len(failures)} run(s) failed; the others are in the results. Fix the cause and run the same "
              "command again: only the failed runs are made.", file=sys.stderr)
    return 1 if failures else 0


def _failed_section(failures: list) -> str:
    if not failures:
        return ""
    return "\n\n## Failed runs\n\n" + "\n".join(f"- {f.key}: {f.error}" for f in failures) + \
        "\n\nTheir tracebacks are in failed/ beside this report; the tables above leave them out.\n"


def _plots_wanted(a: argparse.Namespace, out: Path, remove) -> bool:
    """Whether to draw the plots; if not (``--no-plots``, or no matplotlib), the old ones are removed
    (plots always describe the current results) and one line says why."""
    if a.no_plots:
        removed = remove(out)
        print("plots: skipped (--no-plots)" + (f"; removed the old ones ({len(removed)})" if removed else ""))
        return False
    if not plots.available():
        remove(out)
        print("plots: skipped, they need matplotlib: pip install 'ics-safety[plots]'", file=sys.stderr)
        return False
    return True


# ------------------------------------------------------------------------------------------ crowds

def _label(path: Path) -> str:
    """A scene's label from its file name: without ``.gz`` / ``.txt`` endings."""
    name = path.name
    for end in (".gz", ".txt"):
        if name.lower().endswith(end) and len(name) > len(end):
            name = name[: -len(end)]
    return name


def _crowd_scenes(p: argparse.ArgumentParser, a: argparse.Namespace) -> list[dict]:
    """The scenes of the sweep: each file read, hashed, loaded and given its goals, or a one-line error
    (exit 2) naming it. A file byte-identical to a shipped one is that scene (same label and runs)."""
    shipped = {hashlib.sha256(crowd.scene_path(n).read_bytes()).hexdigest(): n for n in crowd.SCENES}
    files = [crowd.scene_path(n) for n in crowd.SCENES] if a.data is None else list(a.data)
    scenes: list[dict] = []
    seen: dict[str, Path] = {}
    labels: set[str] = set()
    dt = crowd.crowd_robot().dt
    for f in files:
        try:
            digest = hashlib.sha256(f.read_bytes()).hexdigest()
            rec = crowd._load_cached(str(f))
        except OSError as e:
            p.error(f"argument --data: cannot read {f}: {e.strerror or e}")
        except InvalidInputError as e:
            p.error(f"argument --data: {e}")
        if digest in seen:
            a.duplicates.append(f"--data {f} (the same content as {seen[digest]})")
            continue
        seen[digest] = f
        try:
            goals = crowd.shuttle_goals(rec).goals
        except InvalidInputError as e:
            p.error(f"argument --data: {f}: no shuttle task across the walking direction ({e})")
        k_lo = math.ceil(rec.start / dt - 1e-9)
        if rec.end - k_lo * dt < dt - 1e-9:
            p.error(f"argument --data: {f} lasts less than one control period ({dt:g} s) from its first whole period")
        label = shipped.get(digest) or _label(f)
        if label in labels:
            label = f"{label}-{digest[:8]}"
        labels.add(label)
        scenes.append({"scene": label, "file": f.name, "path": os.path.abspath(f), "sha256": digest,
                       "shipped": digest in shipped, "people": len(rec), "start": rec.start, "end": rec.end,
                       "goals": [list(g) for g in goals], "recording": rec})
    return scenes


def _crowd_config(a: argparse.Namespace) -> dict:
    """The settings a crowd folder's runs share (a folder of other settings is refused)."""
    r = crowd.crowd_robot()
    return {"scenario": "crowd", "duration": a.duration, "growth": a.growth, "max_radius_extra": a.max_radius_extra,
            "route": a.route, "route_cell": crowd.ROUTE_CELL, "route_block": crowd.ROUTE_BLOCK,
            "route_border": crowd.ROUTE_BORDER, "route_penalty": crowd.ROUTE_PENALTY,
            "route_lookahead": crowd.ROUTE_LOOKAHEAD, "walking_speed": crowd.WALKING_SPEED,
            "robot": {"radius": r.radius, "a_max": r.a_max, "v_max": r.v_max, "dt": r.dt},
            "person_radius": crowd.PERSON_RADIUS, "velocity_window": crowd.VELOCITY_WINDOW,
            "goal_tolerance": crowd.GOAL_TOLERANCE, "nlvo_horizon": crowd.NLVO_HORIZON}


def _main_crowd(p: argparse.ArgumentParser, a: argparse.Namespace) -> int:
    scenes = _crowd_scenes(p, a)
    config = _crowd_config(a)
    out: Path = a.out
    _check_out(p, out, config)
    if a.duplicates:
        print(f"note: repeated values dropped: {', '.join(a.duplicates)}", file=sys.stderr)
    for note in a.notes:
        print(f"note: {note}", file=sys.stderr)
    variants = [(sc, n) for sc in a.schemes for n in (a.notion if sc == "ICS-AVOID" else [None])]
    names = [sc + (f" {n}" if n else "") for sc, n in variants]
    print("data: " + ", ".join(f"{s['scene']} ({s['file']}, {s['people']} people)" for s in scenes))
    if any(s["shipped"] for s in scenes):
        print("data attribution: " + data_attribution())
    settings = {"scenario": "crowd", "config": config,
                "scenes": [{k: v for k, v in s.items() if k not in ("recording", "path")} for s in scenes],
                "schemes": names, "t_f": ["inf" if math.isinf(t) else t for t in a.tf],
                "seeds": [a.seed + i for i in range(a.runs)]}
    write_atomic(out / "config.json", json.dumps(settings, indent=1))

    def spec(s: dict, scheme: str, notion: str | None, t_f: float, seed: int) -> CrowdSpec:
        capped = a.growth > 0.0 and notion != "passive"
        return CrowdSpec(s["scene"], s["path"], s["sha256"], scheme, notion, t_f, seed, a.duration, a.growth,
                         crowd.PERSON_RADIUS + a.max_radius_extra if capped else None, a.max_radius_extra, a.route)

    specs = [spec(s, sc, n, t, a.seed + i) for s in scenes for sc, n in variants for t in a.tf for i in range(a.runs)]
    shown = next((v for v in (("ICS-AVOID", "passive"), ("ICS-AVOID", "ics")) if v in variants), variants[0])
    traj_specs = {s["scene"]: spec(s, shown[0], shown[1], a.tf[0], a.seed) for s in scenes}
    by_key, failures, executor = _sweep(a, specs, None, out, {t.key for t in traj_specs.values()})
    lean = [{k: v for k, v in r.items() if k not in ("trajectory", "events")} for r in by_key.values()]
    write_atomic(out / "results.json", json.dumps({"settings": settings, "provenance": provenance(executor, a.argv), "runs": lean,
                                                   "failed": [f.to_dict() for f in failures]},
                                                  indent=1, sort_keys=True))
    write_atomic(out / "results.csv", to_csv(lean, CROWD_CSV_FIELDS))
    text = crowd_report(lean, settings) + _failed_section(failures)
    write_atomic(out / "report.md", text)
    print(text)
    if lean and _plots_wanted(a, out, plots.remove_crowd_plots):
        traj = {label: by_key[t.key] for label, t in traj_specs.items() if t.key in by_key}
        made = plots.crowd_plot_all(lean, scenes, traj, out, names)
        print("plots: " + ", ".join(str(q) for q in made))
    print(f"results: {out / 'results.json'}, {out / 'results.csv'}, {out / 'report.md'}")
    return _report_failures(failures, out)


if __name__ == "__main__":
    try:
        sys.exit(main())
    except InvalidInputError as e:
        raise SystemExit(f"error: {e}")
    except Interrupted as e:         # the first Ctrl-C during the runs: finished runs kept, one line
        print(f"\n{e}", file=sys.stderr)
        sys.exit(130)
    except KeyboardInterrupt:        # before or after the runs (setting up, the report, the plots)
        print("\ninterrupted (the finished runs are kept in the output folder's runs/; run the same command "
              "again to resume)", file=sys.stderr)
        sys.exit(130)
