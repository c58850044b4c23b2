"""Checking certificate logs and saved certificates (``python -m proofs check``; the log format is
:mod:`safety.audit`'s).

Only the independent checker decides (:func:`proofs.check_certificate`; the fast engine is never
called), and everything fails closed: a line that is not valid JSON, a record with a missing,
extra or loosely typed field, a truncated last line, a certificate for another robot or world, a
step whose state does not continue the previous step's next state (a replaced step), a step number
out of sequence (a deleted or reordered line), a ``map`` whose id is not its content's digest - each
is a **rejection** with its line number and reason. A step with a refusal instead of a certificate
is **uncertified** (reported too: the run had a period without a proof). A log without its ``end``
record is reported (it was not closed: a crash, or a run still going) unless ``allow_open``.

The continuity of a log: step ``k + 1``'s state must be the next state of step ``k`` - the verified
certificate's (the independent checker recomputes it), or for an uncertified step the robot's step
as this package computes it (its own flows, :mod:`proofs.models`) - to within ``1e-9`` relative plus
``1e-8 m`` (the flows of two implementations agree to rounding; a replaced state moves by far more).

Checks of the step records are independent of each other, so they run in parallel processes
(``jobs``) or on a Dask cluster (``scheduler``) in chunks; the report is assembled in line order
afterwards, so it is the same in every mode.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import re
from collections.abc import Iterator
from contextlib import contextmanager
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from safety.audit import LOG_FORMAT, MAX_REFUSAL
from safety.body_certificate import BodyCertificate
from safety.certify import Certificate, strict_json
from safety.errors import InvalidInputError
from safety.model import HeadingModel, robot_from_dict
from safety.robot import PointMass
from safety.turning import TurningBrakes
from safety.world import WorldModel

from .certificates import CertificateRejected, check_certificate

__all__ = ["Finding", "FileReport", "check_log", "check_single", "CHAIN_RTOL", "CHAIN_ATOL", "MAX_LINE_BYTES"]

CHAIN_RTOL, CHAIN_ATOL = 1e-9, 1e-8
#: the longest line read as a record (a certificate of thousands of obstacles fits)
MAX_LINE_BYTES = 64 << 20
_STEP_KEYS = {"kind", "step", "state", "control", "world", "map", "certificate", "refusal"}
_MAP_KEYS = {"kind", "id", "statics", "workspace"}
_HEADER_KEYS = {"kind", "format", "robot", "notion", "package", "version"}
_END_KEYS = {"kind", "steps"}


@dataclass(frozen=True)
class Finding:
    """One reported line: ``status`` ``"rejected"`` or ``"uncertified"`` (or ``"log"`` for the log as
    a whole: no end record), ``line`` (1-based; 0 for the whole file), ``reason`` in words."""

    line: int
    status: str
    reason: str


@dataclass
class FileReport:
    """The result of checking one file: step records, accepted ones, and the findings in line order."""

    file: str
    steps: int = 0
    accepted: int = 0
    findings: list[Finding] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.findings and self.accepted == self.steps

    def to_dict(self) -> dict:
        return {"file": self.file, "steps": self.steps, "accepted": self.accepted, "ok": self.ok,
                "findings": [{"line": f.line, "status": f.status, "reason": f.reason} for f in self.findings]}


def _keys(rec: dict, want: set, what: str) -> None:
    if set(rec) != want:
        extra, missing = sorted(map(str, set(rec) - want)), sorted(want - set(rec))
        raise InvalidInputError(what, f"missing {missing}, unknown {extra}", "exactly the format's keys")


def _floats(name: str, x: object, n: int) -> list[float]:
    if not (type(x) is list and len(x) == n and all(type(v) in (int, float) and math.isfinite(v) for v in x)):
        raise InvalidInputError(name, x, f"a list of {n} finite numbers")
    return [float(v) for v in x]


def _next_state(robot: Any, s: list[float], u: list[float]) -> list[float]:
    """The robot's step under ``u`` from ``s``, by this package's own flows (the point mass's closed
    form; the heading models' :class:`proofs.models.HeadingReference`)."""
    dt = robot.dt
    if isinstance(robot, PointMass):
        return [s[0] + s[2] * dt + 0.5 * u[0] * dt * dt, s[1] + s[3] * dt + 0.5 * u[1] * dt * dt,
                s[2] + u[0] * dt, s[3] + u[1] * dt]
    from .models import BodyPath, HeadingReference
    ref = HeadingReference(robot, TurningBrakes(1, 0), 1, 1e-6, "ics")
    st = ref.state(s)
    path = BodyPath(st, end=st)
    ref._push(path, u[0], u[1], [])
    return list(path.end)


def _check_step(line: int, rec: object, maps: dict, robot_rec: dict, notion: str) -> tuple:
    """Check one step record (certificates under ``notion``). Returns ``(line, status, reason, step,
    state, next_state)``: status ``"ok"``, ``"rejected"`` or ``"uncertified"``; ``step``/``state``/
    ``next_state`` None when unreadable."""
    try:
        robot = robot_from_dict(robot_rec)
        if not isinstance(rec, dict):
            raise InvalidInputError("step record", type(rec).__name__, "a JSON object")
        _keys(rec, _STEP_KEYS, "step record")
        step = rec["step"]
        if type(step) is not int or not 0 <= step < 2 ** 53:
            raise InvalidInputError("step", step, "a whole number >= 0")
        s = _floats("state", rec["state"], 4)
        u = _floats("control", rec["control"], 2)
        w = rec["world"]
        if not (isinstance(w, dict) and set(w) == {"obstacles"}):
            raise InvalidInputError("world", w if not isinstance(w, dict) else sorted(w), "{'obstacles': [...]}")
        mid = rec["map"]
        if not (isinstance(mid, str) and mid in maps):
            raise InvalidInputError("map", mid, "the id of a map record earlier in the log")
        mp = maps[mid]
        wd: dict = {"obstacles": w["obstacles"], "workspace": mp["workspace"]}
        if mp["statics"]:
            wd["statics"] = mp["statics"]
        world = WorldModel.from_dict(wd)
        cert_rec, refusal = rec["certificate"], rec["refusal"]
        if (cert_rec is None) == (refusal is None):
            raise InvalidInputError("certificate/refusal", None, "exactly one of a certificate and a refusal")
    except InvalidInputError as e:
        return line, "rejected", f"unreadable step record: {e}", None, None, None
    if refusal is not None:
        if not (isinstance(refusal, str) and 0 < len(refusal) <= MAX_REFUSAL):
            return line, "rejected", f"refusal is not a text of 1 to {MAX_REFUSAL} characters", step, s, None
        try:
            nxt = _next_state(robot, s, u)
        except (InvalidInputError, ValueError) as e:
            return line, "rejected", f"the robot's step from this state cannot be computed: {e}", step, s, None
        return line, "uncertified", f"no certificate for step {step}: {refusal}", step, s, nxt
    try:
        cls = BodyCertificate if isinstance(robot, HeadingModel) else Certificate
        cert = cls.from_dict(cert_rec)
    except InvalidInputError as e:
        return line, "rejected", f"unreadable certificate: {e}", step, s, None
    if not (list(map(float, cert.state)) == s and list(map(float, cert.control)) == u):
        return line, "rejected", ("the certificate is for another state or control than the step's "
                                  f"(state {cert.state.tolist()}, control {cert.control.tolist()})"), step, s, None
    try:
        verified = check_certificate(cert, world, robot, notion=notion)
    except CertificateRejected as e:
        return line, "rejected", f"certificate rejected: {e}", step, s, None
    return line, "ok", "", step, s, [float(x) for x in verified.next_state]


def _check_chunk(items: list, maps: dict, robot_rec: dict, notion: str) -> list:
    """:func:`_check_step` on each ``(line, raw bytes)`` of a chunk (a worker's unit of work)."""
    return [_check_step(line, strict_json(f"line {line}", raw, MAX_LINE_BYTES), maps, robot_rec, notion)
            for line, raw in items]


_SHARED: tuple = ()       # (maps, robot_rec, notion) of a worker process (set once by its initializer)


def _init_worker(maps: dict, robot_rec: dict, notion: str) -> None:
    global _SHARED
    _SHARED = (maps, robot_rec, notion)


def _check_shared(items: list) -> list:
    return _check_chunk(items, *_SHARED)


def _close(a: list[float], b: list[float], atol: float) -> bool:
    return all(abs(x - y) <= CHAIN_RTOL * max(1.0, abs(y)) + atol for x, y in zip(a, b))


def _read_lines(path: Path) -> tuple[list[tuple[int, bytes]], bool]:
    """(line number, bytes) of every line, and whether the last one lacks its newline."""
    data = path.read_bytes()
    truncated = bool(data) and not data.endswith(b"\n")
    raw = data.split(b"\n")
    if not truncated:
        raw = raw[:-1]
    return [(i + 1, b) for i, b in enumerate(raw)], truncated


def check_log(path: str | Path, *, jobs: int = 1, scheduler: str | None = None, allow_open: bool = False,
              chunk: int = 64, chain: bool = True, chain_tolerance: float = CHAIN_ATOL) -> FileReport:
    """Check the certificate log at ``path`` (module docstring); ``jobs`` processes, or the Dask
    cluster at ``scheduler`` (``"local"`` / ``"local:N"`` starts a LocalCluster of N workers, else a
    scheduler address). ``chain``: check that each step continues the previous one, to within
    ``chain_tolerance`` (plus 1e-9 relative) in every state component - the default suits a log whose
    states come from the robot's model (a simulation, or a log of predicted states); a robot that
    logs measured states needs its sensors' and actuators' tolerance, or ``chain=False``."""
    p = Path(path)
    rep = FileReport(str(p))
    lines, truncated = _read_lines(p)
    if not lines:
        rep.findings.append(Finding(0, "rejected", "empty file: no header"))
        return rep
    first_line, first = lines[0]
    try:
        head = strict_json("header", first, MAX_LINE_BYTES)
        if not isinstance(head, dict) or head.get("kind") != "header":
            raise InvalidInputError("header", type(head).__name__ if not isinstance(head, dict) else head.get("kind"),
                                    "a header record first")
        _keys(head, _HEADER_KEYS, "header")
        if head["format"] != LOG_FORMAT:
            raise InvalidInputError("header.format", head["format"], repr(LOG_FORMAT))
        robot_rec = robot_from_dict(head["robot"]).to_dict()
        if robot_rec != head["robot"]:
            raise InvalidInputError("header.robot", head["robot"], "a robot record as the library writes it")
        notion = head["notion"]
        if notion not in ("ics", "passive"):
            raise InvalidInputError("header.notion", notion, "'ics' or 'passive'")
        if head["package"] != "ics-safety" or not (isinstance(head["version"], str) and 0 < len(head["version"]) <= 64):
            raise InvalidInputError("header.package/version", [head["package"], head["version"]],
                                    "'ics-safety' and a version text")
    except InvalidInputError as e:
        rep.findings.append(Finding(first_line, "rejected", f"bad header: {e}"))
        rep.steps = sum(1 for _, b in lines[1:] if b'"step"' in b)
        return rep
    maps: dict[str, dict] = {}
    tasks: list[tuple[int, object]] = []
    early: dict[int, Finding] = {}
    end_at: tuple[int, int] | None = None        # (line, steps) of the last end record
    first_step_line = 0                           # the line of the first step record, readable or not
    steps_before_end = 0
    for n, raw in lines[1:]:
        if truncated and n == lines[-1][0]:
            early[n] = Finding(n, "rejected", "truncated last line (no newline: a crash while it was written?)")
            if b'"kind":"step"' in raw.replace(b" ", b""):
                rep.steps += 1
            continue
        try:
            rec = strict_json(f"line {n}", raw, MAX_LINE_BYTES)
            if not isinstance(rec, dict) or not isinstance(rec.get("kind"), str):
                raise InvalidInputError("record", type(rec).__name__, "a JSON object with a 'kind'")
        except InvalidInputError as e:
            early[n] = Finding(n, "rejected", f"unreadable line: {e}")
            if b'"kind":"step"' in raw.replace(b" ", b""):
                rep.steps += 1                        # a step record, unreadable: counted, never accepted
                first_step_line = first_step_line or n
            continue
        kind = rec["kind"]
        if kind == "step":
            rep.steps += 1
            first_step_line = first_step_line or n
            if end_at is not None:
                end_at = None                         # a log continued after it was closed
            if isinstance(rec.get("map"), str) and rec["map"] not in maps:
                early[n] = Finding(n, "rejected", f"the step names map {rec['map'][:16]}..., which no valid map "
                                                  "record before it defines")
                continue
            tasks.append((n, raw))                    # parsed again where it is checked (memory stays flat)
        elif kind == "map":
            try:
                _keys(rec, _MAP_KEYS, "map record")
                body = {"statics": rec["statics"], "workspace": rec["workspace"]}
                digest = hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":"),
                                                   allow_nan=False).encode()).hexdigest()
                if rec["id"] != digest:
                    raise InvalidInputError("map.id", rec["id"], f"the SHA-256 of the map's content ({digest})")
                if not isinstance(rec["statics"], list):
                    raise InvalidInputError("map.statics", type(rec["statics"]).__name__, "a list of polygons")
                maps[digest] = body
            except InvalidInputError as e:
                early[n] = Finding(n, "rejected", f"bad map record: {e}")
        elif kind == "end":
            try:
                _keys(rec, _END_KEYS, "end record")
                if type(rec["steps"]) is not int:
                    raise InvalidInputError("end.steps", rec["steps"], "a whole number")
                end_at = (n, rec["steps"])
                steps_before_end = rep.steps
            except InvalidInputError as e:
                early[n] = Finding(n, "rejected", f"bad end record: {e}")
        elif kind == "header":
            early[n] = Finding(n, "rejected", "a second header (two logs joined?)")
        else:
            early[n] = Finding(n, "rejected", f"unknown record kind {kind!r}")
    # the step records, checked independently (in parallel when asked), then put back in line order
    chunks = [tasks[i:i + chunk] for i in range(0, len(tasks), chunk)]
    results: list = []
    if scheduler is not None:
        results = _on_dask(chunks, maps, robot_rec, notion, scheduler)
    elif jobs > 1 and len(chunks) > 1:
        with ProcessPoolExecutor(max_workers=jobs, initializer=_init_worker, initargs=(maps, robot_rec, notion)) as pool:
            for part in pool.map(_check_shared, chunks):
                results.extend(part)
    else:
        for c in chunks:
            results.extend(_check_chunk(c, maps, robot_rec, notion))
    found: dict[int, Finding] = dict(early)
    prev = None                     # (step, next_state) of the previous readable step
    for line, status, reason, step, state, nxt in results:
        if status == "ok":
            rep.accepted += 1
        else:
            found[line] = Finding(line, status, reason)
        if step is None:
            prev = None
            continue
        why = None
        if line == first_step_line:
            if step != 0:
                why = f"the first step is step {step}; a log starts at step 0 (records lost at its start?)"
        elif prev is not None:
            if step != prev[0] + 1:
                why = f"step {step} follows step {prev[0]} (a deleted, repeated or reordered record?)"
            elif chain and prev[1] is not None and not _close(state, prev[1], chain_tolerance):
                why = (f"step {step} does not continue step {prev[0]}: its state is {state}, the previous step leads "
                       f"to {prev[1]} (a replaced step?)")
        if why is not None:
            if status == "ok":
                rep.accepted -= 1
            old = found.get(line)
            found[line] = Finding(line, "rejected", why if old is None else f"{old.reason}; and {why}")
        prev = (step, nxt)
    if rep.steps == 0:
        found[0] = Finding(0, "log", "the log holds no step: nothing is certified")
    if end_at is None and not allow_open:
        found[0] = Finding(0, "log", "no end record after the last step: the log was not closed (a crash, or a run "
                                     "still being written; records after the last fsync may be lost)")
    elif end_at is not None and end_at[1] != steps_before_end:
        found[end_at[0]] = Finding(end_at[0], "rejected", f"the end record counts {end_at[1]} steps, the log holds "
                                                          f"{steps_before_end} before it (records lost or added)")
    rep.findings = [found[k] for k in sorted(found)]
    return rep


def parse_scheduler(scheduler: str) -> int | None:
    """Workers of a ``"local"`` / ``"local:N"`` scheduler (N >= 1), or None for an address."""
    m = re.fullmatch(r"local(?::(\d+))?", scheduler)
    if m is None:
        return None
    n = int(m.group(1)) if m.group(1) else 2
    if not 1 <= n <= 256:
        raise InvalidInputError("scheduler", scheduler, "local:N with 1 <= N <= 256 workers")
    return n


@contextmanager
def dask_client(scheduler: str) -> Iterator:
    """A Dask client for ``scheduler``: an address such as ``tcp://HOST:PORT``, or ``local[:N]`` for a
    LocalCluster of N single-threaded worker processes (started here, closed on exit). The workers
    must run this very version of the package (their results are the caller's): checked first. An
    unreachable scheduler, a bad ``local:N`` or other versions are an :class:`InvalidInputError`.
    Shared by ``python -m proofs check`` and the benchmark's sweeps (docs/contract.md §8, §16)."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:                      # pragma: no cover - the dask extra
        raise InvalidInputError("scheduler", scheduler, "Dask installed (pip install 'ics-safety[dask]')") from None
    n = parse_scheduler(scheduler)
    cluster = None
    if n is not None:
        # the worker processes start with SIGINT ignored (inherited, and then Python installs no handler of
        # its own): a Ctrl-C at the terminal reaches the whole process group, and only this process decides
        import signal
        import threading
        main = threading.current_thread() is threading.main_thread()
        old = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
        try:
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                                   silence_logs=logging.ERROR)
        finally:
            if main:
                signal.signal(signal.SIGINT, old)
    try:
        try:
            client = Client(cluster if cluster is not None else scheduler, timeout=10)
        except (OSError, ValueError, TypeError) as e:
            raise InvalidInputError("scheduler", scheduler, f"a reachable Dask scheduler ({type(e).__name__}: {e})") from None
        with client:
            mine = _version()
            theirs = set(client.run(_version).values())
            if theirs != {mine}:
                raise InvalidInputError("scheduler", scheduler, f"workers running ics-safety {mine} (they run "
                                        f"{', '.join(sorted(theirs)) or 'nothing'})")
            yield client
    finally:
        if cluster is not None:
            cluster.close()


def _on_dask(chunks: list, maps: dict, robot_rec: dict, notion: str, scheduler: str) -> list:
    """The chunks checked on a Dask cluster (:func:`dask_client`); the results in the chunks' order."""
    with dask_client(scheduler) as client:
        shared = client.scatter([maps, robot_rec, notion], broadcast=True)
        data = client.scatter(chunks)              # the raw lines go to the workers as data, not in the graph
        futs = client.map(_check_chunk, data, maps=shared[0], robot_rec=shared[1], notion=shared[2], pure=False)
        out: list = []
        for part in client.gather(futs):
            out.extend(part)
        return out


def _version() -> str:
    import safety
    return str(safety.__version__)


def check_single(cert_path: str | Path, world_path: str | Path, robot_path: str | Path,
                 notion: str = "ics") -> FileReport:
    """Check one saved certificate (JSON) against a world model and a robot (JSON records), under
    ``notion``."""
    rep = FileReport(str(cert_path), steps=1)
    try:
        robot = robot_from_dict(strict_json("robot", Path(robot_path).read_bytes()))
        world = WorldModel.from_dict(strict_json("world", Path(world_path).read_bytes()))
        d = strict_json("certificate", Path(cert_path).read_bytes())
        cls = BodyCertificate if isinstance(robot, HeadingModel) else Certificate
        if isinstance(d, dict) and str(d.get("format", "")).startswith("ics-body") != (cls is BodyCertificate):
            raise InvalidInputError("certificate.format", d.get("format"), f"a certificate for a {type(robot).__name__}")
        cert = cls.from_dict(d)
    except InvalidInputError as e:
        rep.findings.append(Finding(1, "rejected", f"unreadable: {e}"))
        return rep
    try:
        check_certificate(cert, world, robot, notion=notion)
        rep.accepted = 1
    except CertificateRejected as e:
        rep.findings.append(Finding(1, "rejected", f"certificate rejected: {e}"))
    return rep
