"""``python -m proofs check FILE [FILE ...]``: check certificate logs and saved certificates with the
independent checker only (:mod:`proofs.audit`; the log format is :mod:`safety.audit`'s).

Each FILE is a certificate log (JSON Lines, its first line a header) or, with ``--world`` and
``--robot``, one saved certificate (JSON). One line per rejected or uncertified record
(``FILE:LINE: status: reason``), then a summary per file. Exit status: 0 when every record of every
file is accepted, 1 otherwise, 2 for a usage error (a missing file, a bad option).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from safety.errors import InvalidInputError

from .audit import CHAIN_ATOL, FileReport, Finding, parse_scheduler, check_log, check_single

MAX_JOBS = 256


def _jobs(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of processes from 1 to {MAX_JOBS}, got {text!r}") from None
    if not 1 <= n <= MAX_JOBS:
        raise argparse.ArgumentTypeError(f"expected a number of processes from 1 to {MAX_JOBS}, got {text!r}")
    return n


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m proofs", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)
    c = sub.add_parser("check", help="check certificate logs or saved certificates", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    c.add_argument("files", nargs="+", type=Path, metavar="FILE")
    c.add_argument("--world", type=Path, help="a single certificate's world model (JSON, WorldModel.to_dict)")
    c.add_argument("--robot", type=Path, help="a single certificate's robot (JSON, robot.to_dict)")
    c.add_argument("--json", type=Path, metavar="REPORT", help="also write a machine-readable report here")
    c.add_argument("--jobs", type=_jobs, default=1, help="check a log's records in N processes (default 1)")
    c.add_argument("--scheduler", metavar="ADDRESS",
                   help="check on a Dask cluster: tcp://HOST:PORT, or local:N for a LocalCluster of N workers")
    c.add_argument("--allow-open", action="store_true",
                   help="accept a log without its end record (a run still being written)")
    c.add_argument("--chain-tolerance", type=_tolerance, default=CHAIN_ATOL, metavar="T",
                   help=f"how far a step's state may be from the previous step's next state, in m and m/s (default "
                        f"{CHAIN_ATOL:g}: states from the robot's model; a robot logging measured states needs its "
                        "own tolerance)")
    c.add_argument("--no-chain", action="store_true", help="do not check that consecutive steps chain")
    c.add_argument("--notion", choices=("ics", "passive"), default="ics",
                   help="a single certificate's notion (default ics; a log's is in its header)")
    return p


def _tolerance(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a tolerance from 0 to 1e3, got {text!r}") from None
    if not 0.0 <= x <= 1e3:
        raise argparse.ArgumentTypeError(f"expected a tolerance from 0 to 1e3, got {text!r}")
    return x


def _is_log(path: Path) -> bool:
    with path.open("rb") as f:
        head = f.read(4096)
    return b'"kind"' in head.split(b"\n", 1)[0] and b'"header"' in head.split(b"\n", 1)[0]


def _is_certificate(path: Path) -> bool:
    with path.open("rb") as f:
        head = f.read(4096)
    return b'"format"' in head and b'"ics-' in head


def main(argv: list[str] | None = None) -> int:
    p = _parser()
    a = p.parse_args(argv)
    if (a.world is None) != (a.robot is None):
        p.error("--world and --robot go together (a single certificate needs both)")
    if a.jobs > 1 and a.scheduler is not None:
        p.error("--jobs and --scheduler: choose one")
    if a.scheduler is not None:
        try:
            parse_scheduler(a.scheduler)
        except InvalidInputError as e:
            p.error(str(e))
    for f in [*a.files, *(x for x in (a.world, a.robot) if x is not None)]:
        if not f.is_file():
            p.error(f"cannot read {f}: no such file")
    reports: list[FileReport] = []
    for f in a.files:
        try:
            if _is_log(f):
                rep = check_log(f, jobs=a.jobs, scheduler=a.scheduler, allow_open=a.allow_open, chain=not a.no_chain,
                                chain_tolerance=a.chain_tolerance)
            elif a.world is not None:
                rep = check_single(f, a.world, a.robot, notion=a.notion)
            elif _is_certificate(f):
                p.error(f"{f} is a single certificate: checking it needs --world and --robot")
            else:           # neither a log nor a certificate: nothing of it is accepted
                rep = FileReport(str(f), findings=[Finding(1, "rejected", "not a certificate log (its first line is "
                                                                      "not a header); a single certificate needs "
                                                                      "--world and --robot")])
        except InvalidInputError as e:
            p.error(str(e))     # the Dask scheduler unreachable, or its workers on another version
        except OSError as e:
            p.error(f"cannot read {f}: {e.strerror or e}")
        reports.append(rep)
        for x in rep.findings:
            print(f"{f}:{x.line}: {x.status}: {x.reason}")
        print(f"{f}: {rep.steps} records, {rep.accepted} accepted, "
              f"{sum(x.status == 'rejected' for x in rep.findings)} rejected, "
              f"{sum(x.status == 'uncertified' for x in rep.findings)} uncertified"
              + ("" if rep.ok else " - NOT ACCEPTED"))
    ok = all(r.ok for r in reports)
    if a.json is not None:
        try:
            a.json.write_text(json.dumps({"ok": ok, "files": [r.to_dict() for r in reports]}, indent=1),
                              encoding="utf-8")
        except OSError as e:
            p.error(f"cannot write the report {a.json}: {e.strerror or e}")
    print("all records accepted" if ok else "some records are not accepted")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
