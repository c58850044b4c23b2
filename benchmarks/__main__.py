"""``python -m benchmarks``: reproduce and extend Table I of the paper (docs/contract.md §9).

With no arguments: TVDW, NLVO and ICS-AVOID x t_F in {1, 3, 5} s x 5 seeds x
120 s, on both cores, results in ``results/``. ``--quick`` is a short smoke run
(1 seed, 10 s, t_F 1 and 5 s) in ``results/quick/``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

from safety.errors import InvalidInputError

from . import plots
from .report import report
from .runner import RunSpec, run_grid, to_csv, write_atomic
from .scenario import BenchmarkConfig, make_scenario

SCHEME_NAMES = ("TVDW", "NLVO", "ICS-AVOID")

#: Upper limits of the options (documented in ``--help``): beyond them a sweep is a typo, not a plan.
MAX_RUNS = 1000          # seeds per scheme and t_F
MAX_DURATION = 3600.0    # s per run (the paper's runs are 120 s)
MAX_TF = 600.0           # s, finite knowledge horizons ('inf' is allowed)
MAX_WORKERS = 64
MAX_SEED = 2 ** 32 - 1   # the last seed, seed + runs - 1
DT = BenchmarkConfig().dt  # the control period: shortest duration and t_F

QUICK = {"runs": 1, "duration": 10.0, "tf": [1.0, 5.0], "out": Path("results") / "quick"}
FULL = {"runs": 5, "duration": 120.0, "tf": [1.0, 3.0, 5.0], "out": Path("results")}

EPILOG = f"""\
limits (anything else is refused with exit status 2, see docs/contract.md §11):
  --runs 1..{MAX_RUNS}; --workers 1..{MAX_WORKERS}; --seed >= 0 with seed + runs - 1 <= 2**32 - 1;
  --duration from one control period ({DT:g} s) to {MAX_DURATION:g} s, a whole number of periods;
  --tf from {DT:g} s to {MAX_TF:g} s, or 'inf'; --out a folder (made if missing), not a file.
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


def _tf(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers or 'inf', got {text!r}") from None
    if math.isinf(x) and x > 0:
        return x
    if not (DT <= x <= MAX_TF):
        raise argparse.ArgumentTypeError(f"expected a horizon from {DT:g} to {MAX_TF:g} s or 'inf', got {text!r}")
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
                   help=f"knowledge horizons t_F in s (default 1 3 5; {DT:g} to {MAX_TF:g}); 'inf' = full knowledge")
    p.add_argument("--schemes", nargs="+", default=list(SCHEME_NAMES), choices=SCHEME_NAMES)
    p.add_argument("--seed", type=_bounded(int, 0, MAX_SEED, "a seed from 0 to 2**32 - 1"), default=0,
                   help="first seed (runs use seed, seed+1, ...; default 0)")
    p.add_argument("--workers", type=_bounded(int, 1, MAX_WORKERS, f"a number of processes from 1 to {MAX_WORKERS}"),
                   default=2, help=f"processes (default 2: both cores; at most {MAX_WORKERS})")
    p.add_argument("--out", type=Path, help="output folder (default results/, with --quick results/quick/)")
    p.add_argument("--quick", action="store_true", help="smoke run: 1 seed, 10 s, t_F 1 and 5, in results/quick/")
    p.add_argument("--no-plots", action="store_true", help="skip the plots (and remove old ones in --out)")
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
    base = QUICK if a.quick else FULL
    for k, v in base.items():
        if getattr(a, k) is None:
            setattr(a, k, v)
    if a.seed + a.runs - 1 > MAX_SEED:
        p.error(f"argument --seed: the last seed, seed + runs - 1 = {a.seed + a.runs - 1}, exceeds 2**32 - 1")
    a.schemes, dup_s = _unique(a.schemes)
    a.tf, dup_t = _unique(a.tf)
    dups = ([f"--schemes {' '.join(dup_s)}"] if dup_s else []) + \
           ([f"--tf {' '.join(_tf_text(t) for t in dup_t)}"] if dup_t else [])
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
    config = BenchmarkConfig(duration=a.duration)
    out: Path = a.out
    _check_out(p, out, config.to_dict())
    if a.duplicates:
        print(f"note: repeated values dropped: {', '.join(a.duplicates)}", file=sys.stderr)
    settings = {"config": config.to_dict(), "schemes": a.schemes,
                "t_f": ["inf" if math.isinf(t) else t for t in a.tf], "seeds": [a.seed + i for i in range(a.runs)]}
    write_atomic(out / "config.json", json.dumps(settings, indent=1))
    specs = [RunSpec(sc, t, a.seed + i, a.duration) for sc in a.schemes for t in a.tf for i in range(a.runs)]
    finite = [t for t in a.tf if not math.isinf(t)]
    traj_tf = max(finite) if finite else a.tf[0]
    traj_scheme = "ICS-AVOID" if "ICS-AVOID" in a.schemes else a.schemes[0]
    traj_key = RunSpec(traj_scheme, traj_tf, a.seed, a.duration).key
    records = run_grid(specs, config, out, workers=a.workers, trajectory_of=traj_key)
    lean = [{k: v for k, v in r.items() if k != "trajectory"} for r in records]
    write_atomic(out / "results.json", json.dumps({"settings": settings, "runs": lean}, indent=1, sort_keys=True))
    write_atomic(out / "results.csv", to_csv(lean))
    text = report(lean, {**config.to_dict(), "runs": a.runs})
    write_atomic(out / "report.md", text)
    print(text)
    if a.no_plots:
        removed = plots.remove_plots(out)
        print("plots: skipped (--no-plots)" + (f"; removed the old ones ({len(removed)})" if removed else ""))
    elif not plots.available():
        plots.remove_plots(out)
        print("plots: skipped, they need matplotlib: pip install 'ics-safety[plots]'", file=sys.stderr)
    else:
        traj = next(r for s, r in zip(specs, records) if s.key == traj_key)
        made = plots.plot_all(lean, make_scenario(config, a.seed), traj, out, slice_tf=traj_tf)
        print("plots: " + ", ".join(str(q) for q in made))
    print(f"results: {out / 'results.json'}, {out / 'results.csv'}, {out / 'report.md'}")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except InvalidInputError as e:
        raise SystemExit(f"error: {e}")
