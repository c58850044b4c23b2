"""``python -m benchmarks``: reproduce and extend Table I of the paper (SPEC §9).

With no arguments: TVDW, NLVO and ICS-AVOID x t_F in {1, 3, 5} s x 5 seeds x
120 s, on both cores, results in ``results/``. ``--quick`` is a short smoke run.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from safety.errors import InvalidInputError

from .report import report
from .runner import RunSpec, run_grid, to_csv, write_atomic
from .scenario import BenchmarkConfig, make_scenario

SCHEME_NAMES = ("TVDW", "NLVO", "ICS-AVOID")


def _tf(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--tf takes numbers or 'inf', got {text!r}") from None
    if not (x > 0):
        raise argparse.ArgumentTypeError(f"--tf must be > 0, got {text!r}")
    return x


def _positive(kind):
    def parse(text: str):
        try:
            x = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a positive {kind.__name__}, got {text!r}") from None
        if not x > 0:
            raise argparse.ArgumentTypeError(f"expected a positive {kind.__name__}, got {text!r}")
        return x
    return parse


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--runs", type=_positive(int), default=5, help="seeds per scheme and t_F (default 5)")
    p.add_argument("--duration", type=_positive(float), default=120.0, help="seconds per run (default 120)")
    p.add_argument("--tf", type=_tf, nargs="+", default=[1.0, 3.0, 5.0], help="knowledge horizons t_F in s; 'inf' = full knowledge")
    p.add_argument("--schemes", nargs="+", default=list(SCHEME_NAMES), choices=SCHEME_NAMES)
    p.add_argument("--seed", type=int, default=0, help="first seed (runs use seed, seed+1, ...)")
    p.add_argument("--workers", type=_positive(int), default=2, help="processes (default 2: both cores)")
    p.add_argument("--out", type=Path, default=Path("results"), help="output folder (default results/)")
    p.add_argument("--quick", action="store_true", help="smoke run: 1 seed, 10 s, t_F 1 and 5")
    p.add_argument("--no-plots", action="store_true", help="skip the plots")
    a = p.parse_args(argv)
    if a.quick:
        a.runs, a.duration, a.tf = 1, 10.0, [1.0, 5.0]
    return a


def main(argv=None) -> int:
    a = parse_args(argv)
    config = BenchmarkConfig(duration=a.duration)
    out: Path = a.out
    settings = {"config": config.to_dict(), "schemes": a.schemes,
                "t_f": ["inf" if math.isinf(t) else t for t in a.tf], "seeds": [a.seed + i for i in range(a.runs)]}
    cfg_file = out / "config.json"
    if cfg_file.exists():
        old = json.loads(cfg_file.read_text())
        if old.get("config") != settings["config"]:
            raise SystemExit(f"error: {out} holds runs made with another configuration; use another --out")
    write_atomic(cfg_file, json.dumps(settings, indent=1))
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
    if not a.no_plots:
        from .plots import plot_all
        traj = next((r for r in records if RunSpec(r["scheme"], float(r["t_f"]), r["seed"], r["duration"]).key == traj_key), None)
        made = plot_all(lean, make_scenario(config, a.seed), traj, out, slice_tf=traj_tf)
        print("plots: " + ", ".join(str(p) for p in made))
    print(f"results: {out / 'results.json'}, {out / 'results.csv'}, {out / 'report.md'}")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except InvalidInputError as e:
        raise SystemExit(f"error: {e}")
