"""Where a sweep's runs are made (docs/contract.md §16): in this process, in worker processes on this
machine, or on a Dask cluster. A run depends only on its spec and the sweep's configuration, so the
records are the same in every mode (decision times aside).

:class:`Execution` hands out ``(spec, outcome)`` pairs as runs finish, in the order they finish: the
outcome is the run's record (a dict), or a :class:`Failure` with the traceback of a run that raised
(on a worker or here) - the other runs go on. :meth:`Execution.stop` is the first Ctrl-C: it stops
handing out runs, returns the ones that finished but were not handed out yet (nothing finished is
lost) and ends the workers at once (a run cut short is simply not finished; it is made again on
resume).

A run whose worker process dies breaks the pool: its other runs are then made again one at a time,
each in a fresh single-process pool, so only the run that kills its process fails.

Progress (:class:`Progress`) is on stderr: a tqdm bar with rate and ETA on a terminal, plain lines
every few seconds when stderr is redirected, one line per run with ``verbose``.
"""

from __future__ import annotations

import os
import sys
import time
import traceback
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

__all__ = ["Failure", "Execution", "Progress", "run_safely", "kernels_cached", "POLL"]

#: how often (s) a wait for finished runs looks up: the latency of a Ctrl-C on a Dask cluster
POLL = 0.1


@dataclass(frozen=True)
class Failure:
    """A run that raised: its key, the error (``"Type: message"``) and the traceback's text."""

    key: str
    error: str
    traceback: str

    def to_dict(self) -> dict:
        return {"key": self.key, "error": self.error, "traceback": self.traceback}


def run_safely(spec: Any, config: Any, record_trajectory: bool) -> "dict | Failure":
    """``spec.run(config, record_trajectory)``, or the :class:`Failure` it raised (any ``Exception``;
    an interrupt is not a failure and propagates). Runs on the workers, so it must stay importable."""
    try:
        return spec.run(config, record_trajectory)
    except Exception as e:      # a failing run is reported, never the end of the sweep
        return Failure(spec.key, f"{type(e).__name__}: {e}", traceback.format_exc())


def _failure_of(spec: Any, e: BaseException, tb: str | None = None) -> Failure:
    """A run whose worker failed around it (a killed process, a lost Dask worker)."""
    text = tb if tb is not None else "".join(traceback.format_exception(type(e), e, e.__traceback__))
    return Failure(spec.key, f"{type(e).__name__}: {e}", text)


def _quiet_worker() -> None:
    """A worker process ignores SIGINT: a Ctrl-C at the terminal reaches the whole process group,
    and the sweep's own process decides what happens (:meth:`Execution.stop`)."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class Execution:
    """The runs ``todo`` (specs with ``key`` and ``run(config, record_trajectory)``) made in this
    process (``workers <= 1`` or a single run, no scheduler), in ``workers`` processes, or on the Dask
    cluster ``scheduler`` (``tcp://HOST:PORT``, or ``local[:N]`` for a LocalCluster of N processes;
    :func:`proofs.audit.dask_client`). A spec's key in ``wanted`` records its trajectory.

    :meth:`start` hands the runs out, :meth:`outcomes` yields ``(spec, record | Failure)`` as they
    finish, :meth:`stop` ends them early, :meth:`close` releases the pool or the cluster.
    """

    def __init__(self, todo: list, config: Any, wanted: set[str], workers: int = 2, scheduler: str | None = None):
        self.todo, self.config, self.wanted = list(todo), config, wanted
        self.workers, self.scheduler = workers, scheduler
        self._stack = ExitStack()
        self._pool: ProcessPoolExecutor | None = None
        self._client: Any = None
        self._pending: dict = {}          # future -> spec, not handed out yet
        self._next = 0                    # inline mode: the next spec to run
        self._isolated = False            # the pool broke: runs are now made one by one, each alone

    @property
    def mode(self) -> str:
        if self.scheduler is not None:
            return "dask"
        return "inline" if self.workers <= 1 or len(self.todo) <= 1 else "pool"

    def start(self) -> None:
        """Hand out the runs (to the pool, or to the cluster: the configuration scattered once). An
        interrupt or error on the way stops what was handed out and closes the cluster."""
        try:
            if self.mode == "pool":
                self._pool = ProcessPoolExecutor(max_workers=min(self.workers, len(self.todo)), initializer=_quiet_worker)
                for s in self.todo:
                    self._pending[self._pool.submit(run_safely, s, self.config, s.key in self.wanted)] = s
            elif self.mode == "dask":
                from proofs.audit import dask_client
                client = self._stack.enter_context(dask_client(self.scheduler))  # type: ignore[arg-type]
                self._client = client
                config = client.scatter(self.config, broadcast=True) if self.config is not None else None
                for s in self.todo:
                    f = client.submit(run_safely, s, config, s.key in self.wanted, pure=False,
                                      key=f"run-{s.key}-{os.getpid()}-{time.monotonic_ns()}")
                    self._pending[f] = s
        except BaseException:
            self.stop()
            self.close()
            raise

    def close(self) -> None:
        """Let the pool finish (nothing is pending after :meth:`stop` or a complete sweep) and close the
        cluster."""
        try:
            if self._pool is not None:
                self._pool.shutdown(wait=True, cancel_futures=True)
                self._pool = None
        finally:
            self._stack.close()

    def outcomes(self, stop: "Callable[[], bool] | None" = None, live: Any = None) -> Iterator[tuple[Any, "dict | Failure"]]:
        """``(spec, outcome)`` for every run, as each finishes. ``stop()`` is asked before each run is
        taken (true: ``KeyboardInterrupt`` is raised there, with nothing taken, so a finished run is
        never lost between here and the caller); ``live.asynchronous`` is set while a run executes
        in this process (an interrupt may then end it at once)."""
        if self.mode == "inline":
            while self._next < len(self.todo):
                if stop is not None and stop():
                    raise KeyboardInterrupt
                s = self.todo[self._next]
                if live is not None:
                    live.asynchronous = True
                try:
                    out = run_safely(s, self.config, s.key in self.wanted)
                finally:
                    if live is not None:
                        live.asynchronous = False
                self._next += 1
                yield s, out
            return
        broken: list = []          # runs of a pool whose process died: each is made again alone
        while self._pending or broken:
            if not self._pending:
                # one run at a time in a fresh single-process pool: a run that kills its process again
                # fails alone, the others are made (docs/choices.md "A worker process that dies")
                self._isolate(broken.pop(0))
            for f in self._ready(POLL):
                if stop is not None and stop():
                    raise KeyboardInterrupt
                spec = self._pending.pop(f)
                out = self._outcome(f, spec)
                if isinstance(out, Failure) and out.error.startswith("BrokenProcessPool") and not self._isolated:
                    broken.append(spec)
                    continue
                yield spec, out
            if stop is not None and stop():
                raise KeyboardInterrupt

    def _isolate(self, spec: Any) -> None:
        """Submit ``spec`` alone to a new single-process pool (the old one is broken)."""
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
        self._isolated = True
        self._pool = ProcessPoolExecutor(max_workers=1, initializer=_quiet_worker)
        self._pending[self._pool.submit(run_safely, spec, self.config, spec.key in self.wanted)] = spec

    def _ready(self, timeout: float) -> list:
        if self._pool is not None:
            finished, _ = wait(list(self._pending), timeout=timeout, return_when=FIRST_COMPLETED)
            return list(finished)
        done = [f for f in self._pending if f.done()]
        if not done:
            time.sleep(timeout)
        return done

    def _outcome(self, f: Any, spec: Any, timeout: float | None = None) -> "dict | Failure":
        try:
            if self._client is not None and f.status == "error":
                e = f.exception()
                return _failure_of(spec, e, "".join(traceback.format_exception(type(e), e, f.traceback())))
            return f.result(timeout=timeout)
        except Exception as e:            # a lost Dask worker, a cancelled task, a process of the pool that died
            return _failure_of(spec, e)    # (BrokenProcessPool: outcomes() makes those runs again, each alone)

    def stop(self) -> list[tuple[Any, "dict | Failure"]]:
        """Stop: the runs that finished but were not handed out, then every worker ended (the pool's
        processes terminated; the Dask tasks cancelled and the client closed on exit)."""
        if self.mode == "inline":
            return []
        finished = [(s, self._outcome(f, s, timeout=0.5)) for f, s in list(self._pending.items())
                    if f.done() and not f.cancelled() and (self._client is None or f.status == "finished")]
        rest = [f for f in self._pending if not f.done()]
        self._pending = {}
        if self._pool is not None:
            procs = list(getattr(self._pool, "_processes", {}).values())   # the pool has no public kill
            self._pool.shutdown(wait=False, cancel_futures=True)
            for p in procs:
                p.terminate()
            for p in procs:
                p.join(timeout=1.0)
            self._pool = None
        elif self._client is not None:
            try:
                self._client.cancel(rest, force=True)
            except Exception:            # pragma: no cover - the cluster went away: nothing left to cancel
                pass
        return finished


def kernels_cached() -> bool:
    """Whether the compiled kernels of :mod:`safety` are in numba's cache (else the first run of each
    process compiles them: tens of seconds on a fresh install)."""
    import safety
    roots = [Path(safety.__file__).parent / "__pycache__"]
    if os.environ.get("NUMBA_CACHE_DIR"):
        roots.append(Path(os.environ["NUMBA_CACHE_DIR"]))
    return any(any(r.rglob("_kernel*.nbi")) for r in roots if r.is_dir())


class Progress:
    """A sweep's progress on ``stream`` (stderr): ``mode`` ``"bar"`` (tqdm: runs, rate, ETA; plain lines
    if tqdm is missing), ``"lines"`` (a plain line every ``every`` seconds and at the end: for
    redirected output) or ``"off"``; ``verbose`` adds a line per finished run."""

    def __init__(self, total: int, done: int, mode: str = "lines", verbose: bool = False,
                 stream: TextIO | None = None, every: float = 10.0):
        self.total, self.done, self.first = total, done, done
        self.verbose, self.every = verbose, every
        self.stream = stream if stream is not None else sys.stderr
        self.t0 = self.last = time.perf_counter()
        self.failed = 0
        self.bar: Any = None
        if mode == "bar":
            try:
                from tqdm import tqdm
                self.bar = tqdm(total=total, initial=done, unit="run", file=self.stream, dynamic_ncols=True,
                                smoothing=0.1)
            except ImportError:       # pragma: no cover - tqdm comes with the plots extra
                mode = "lines"
        self.mode = mode

    def line(self, text: str) -> None:
        """One line of text that does not break the bar."""
        if self.mode == "off" and not self.verbose:
            return
        if self.bar is not None:
            self.bar.write(text, file=self.stream)
        else:
            self.stream.write(text + "\n")
            self.stream.flush()

    def _status(self) -> str:
        el = time.perf_counter() - self.t0
        new = self.done - self.first
        rate = new / el if el > 0 else 0.0
        left = self.total - self.done
        eta = f", ETA {_clock(left / rate)}" if rate > 0 and left else ""
        fails = f", {self.failed} failed" if self.failed else ""
        return (f"{self.done}/{self.total} runs ({100.0 * self.done / max(self.total, 1):.0f}%), "
                f"{rate * 60:.1f} runs/min, {_clock(el)} elapsed{eta}{fails}")

    def advance(self, key: str, outcome: "dict | Failure", seconds: float | None = None) -> None:
        self.done += 1
        if isinstance(outcome, Failure):
            self.failed += 1
            if self.mode != "off" or self.verbose:
                self.line(f"run {key} FAILED: {outcome.error}")
        elif self.verbose:
            what = ", ".join(f"{outcome[k]} {k.replace('_', ' ')}" for k in ("collisions", "goals_reached")
                             if k in outcome)
            self.line(f"run {key}: {what}" + (f" ({seconds:.1f} s)" if seconds is not None else ""))
        if self.bar is not None:
            self.bar.update(1)
        elif self.mode == "lines":
            now = time.perf_counter()
            if now - self.last >= self.every or self.done == self.total:
                self.last = now
                self.line("progress: " + self._status())

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def _clock(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60}:{s % 60:02d}"
