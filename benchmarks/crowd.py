"""Recorded crowds: the real-world benchmark (docs/contract.md §15).

The robot shuttles between two goals across the walking direction of a scene of
real, recorded pedestrians (UCY "Crowds by Example": zara01, zara02, students03;
Lerner, Chrysanthou & Lischinski, Computer Graphics Forum 26(3), 2007; the files,
their format and attribution are in ``benchmarks/data/``). Nobody on this project
wrote or shaped that motion, and the schemes never see it: they see a world model
made each period from what a predictor or a tracker could know.

Entry points (the CLI's ``--scenario crowd`` calls :func:`run_crowd`):

- :func:`load_obsmat` ``(path) -> Recording``: any obsmat file, plain or gzip.
- :func:`load_scene` ``(name) -> Recording``: one of the shipped scenes (:data:`SCENES`).
- :func:`crowd_model` ``(recording, t, t_f, growth=0.0, max_radius=None, *, workspace=None)
  -> safety.WorldModel``: the model a scheme sees at time ``t``.
- :func:`shuttle_goals` ``(recording) -> Shuttle``: the two goals of the task.
- :func:`make_crowd_scheme` ``(scheme, robot, t_f, notion="ics")``: a scheme by name (or factory).
- :func:`run_episode` ``(recording, scheme, t_f, seed, *, duration=120.0, notion="ics", growth=0.0,
  max_radius=None, robot=None, record_trajectory=False) -> CrowdRun``; ``CrowdRun.record()`` is
  the run's flat, JSON-ready record (keys :data:`CROWD_FIELDS`).
- :func:`run_crowd` ``(data, scheme, t_f, seed, **kw) -> dict``: the same from a path, a scene
  name or a Recording, returning the record (what a process pool calls).

Choices (each a module constant, and docs/contract.md §15 for the rest):

- **Truth** (:class:`Recording`): a person exists on ``[first sample, last sample]`` (closed), and is
  at the piecewise-linear interpolation of their samples; time = frame / :data:`FRAME_RATE`
  (25/s). Disk radius :data:`PERSON_RADIUS` = 0.3 m. The files' velocity columns are read and
  validated but never used (OpenTraj computed them from neighbouring samples, future ones too).
- **Model at t** (:func:`crowd_model`): the people present at ``t``, in the order of
  :meth:`Recording.present`. ``t_f > 0``: a :class:`safety.SampledPrediction` of the recorded
  future on ``[t, min(t + t_f, last sample)]`` (times relative to ``t``; the recorded samples inside,
  the interpolated positions at both ends; a sample within :data:`KNOT_MERGE` of an end *is* that
  end), then the linear tail with the velocity of the true segment ending at the cut (zero for a
  person with a single sample); ``t_f = inf`` is the whole recorded future. ``t_f = 0``: a
  :class:`safety.LinearPrediction` from what a tracker has at ``t`` - the current true position
  ``b(t)`` and the velocity ``(b(t) - b(t - W)) / W`` over the last ``W`` = :data:`VELOCITY_WINDOW`
  = 0.4 s of the trajectory up to ``t`` (one sample interval of these recordings); zero for a
  person seen for less than ``W`` (``t - first < W - 1e-9``). Nothing after ``t`` is read
  (``b(t)`` between two samples is the truth at ``t``: what a sensor sees now).
  Workspace: ``None`` (the unbounded plane) by default - the recordings have no walls we could
  model (the static outline of zara01 is pixels, unused); a caller may pass a :class:`safety.Workspace`.
- **Uncertain disks** (docs/contract.md §12.1): with ``growth > 0`` the predictions
  get ``growth`` and ``max_radius`` keywords (radius ``min(r + g t, max_radius)``); with
  ``growth = 0`` nothing is passed, so the code works with the installed ``safety`` today, and
  :func:`_growth_kwargs` says clearly when the installed ``safety`` does not take them yet.
- **Task** (:func:`shuttle_goals`): the main walking direction ``e`` is the principal axis of all
  people's segment velocities (the top eigenvector of ``sum v v^T``, sign-free); the scene's centre
  ``c`` is the median of all samples in the frame ``(e, n)``, ``n`` perpendicular to ``e``. The goals
  lie on the perpendicular through ``c``, inside the region people walk through there: near the
  :data:`GOAL_QUANTILES` (10% / 90%) of ``(m - c) . n`` over the midpoints ``m`` of walking segments
  (at least :data:`WALKING_SPEED` = 0.3 m/s) within :data:`GOAL_BAND` = 2 m of that perpendicular -
  at the quantile itself unless people stand there: each goal is the point nearest its quantile
  (between the 1% and 50%, resp. 50% and 99% quantiles) where standing people spend at most
  :data:`DWELL_MAX` = 0.05 person-seconds per second within :data:`DWELL_RADIUS` = 1.1 m, if any
  (else the least dwelt): zara02 has people standing on its 10% quantile (one for ~100 s), and a
  goal under a standing person cannot be reached without contact. A goal within :data:`GOAL_TOLERANCE` = 0.5 m of the robot's centre at the
  end of a period is reached and the other one becomes the goal.
- **Route** (:func:`route`, ``route="standing"``, the default): the schemes are local - each steers to
  one point with the shared objective - and people stand for minutes on the line between the goals
  (zara02: a group of 2-6 in its middle), where a local scheme waits in front of them for ever (with
  the straight line ICS-AVOID passive reached 1-13 goals in 120 s in zara02 where the baseline reached
  29, standing still beside two people for 100 s). A deployed robot has a planner above its
  collision avoidance; so does this task: each period the schemes get the waypoint
  :data:`ROUTE_LOOKAHEAD` = 1 m along the shortest grid route around the people standing then
  (tracker velocity below :data:`WALKING_SPEED`), keeping :data:`ROUTE_BLOCK` = 0.9 m between centres
  (r_A + r_person + 0.3 m); walking people are left to the schemes. The route knows only the past
  (what the robot's own tracker has), for every ``t_F``. ``route="straight"`` steers to the goal
  itself (the task before this choice); the baseline always goes straight. A limit: the grid
  covers only the box of robot and goal grown by :data:`ROUTE_BORDER` = 3 m, so a standing group
  reaching past it is crossed through its penalised cells rather than gone round.
- **Episode** (:func:`run_episode`): the robot :func:`crowd_robot` (``PointMass(0.3, a_max=2.0,
  dt=0.1, v_max=1.5)``) starts at rest at the first goal. The run's seed draws (RNG
  ``numpy.random.default_rng([SEED_SALT, seed])``) which goal is first and the start time, a whole
  number of periods in ``[recording start, max(start, end - duration)]``; a draw whose first goal
  is within ``r_A + r_person +`` :data:`START_CLEARANCE` of a present person is drawn again (at
  most 100 draws; then the clearest one). The run lasts ``duration`` (120 s) or until the recording
  ends. Schemes (:func:`make_crowd_scheme`): TVDW, NLVO and ICS-AVOID built as
  ``benchmarks/runner.py`` builds them, NLVO with ``t_H = t_F``, or :data:`NLVO_HORIZON` = 5 s when
  ``t_F`` is 0 or infinite (``t_H`` must be positive and finite); "BASELINE" (:class:`NoAvoidance`)
  drives towards ``v_pref = v_max unit(goal - p)`` with ``u = clip((v_pref - v) / dt, a_max)`` and
  avoids nothing.
- **Truth over a period** (:func:`_period`): the robot's piece is quadratic and each person's motion
  piecewise linear, so the minimum distance over the part of the period where the person exists is
  exact (:func:`safety.exact.min_distance`, the computation behind ``benchmarks.simulate.period_contacts``,
  which cannot be reused as such: people appear and vanish inside a period). A contact episode is
  counted once, when it begins (contact during a period that did not hold at the period's start),
  as in ``benchmarks/simulate.py``. **Active**: the robot moves during that period; **passive**:
  it is at rest for the whole period (``v = 0`` and ``u = 0``). **Seen**: the person was in the
  model of the period's decision; **unseen**: they appeared during the period.
- **Model violation** (docs/contract.md §12.3): a step in which some modelled person's true disk left the disk
  the model promised, ``|b_true(t) - b_model(t)| + r > r_model(t)`` for some ``t`` of the period
  (while the person exists). Computed exactly: ``b_true - b_model`` is piecewise linear and
  ``r_model`` concave piecewise linear, so the excess is convex between the knots (the true
  samples, the model's breakpoints, the cap time and the period ends) and its maximum is at one;
  a violation is an excess above :data:`VIOLATION_TOL` = 1e-9 m (the rounding of the same
  interpolation done with absolute and with relative times is ~1e-15 m).
- **A bug detector**: ``collisions_admissible_no_violation`` counts contacts with a seen person
  during a step whose decision was admissible and whose model held for that person over the step.
  For ICS-AVOID (and TVDW, whose admissible control also certifies the transition) it must be 0; for
  NLVO (straight-line check, not the transition's parabola) and the baseline (checks nothing) it
  is only informative.
- **Path length** of a period: the exact arc length of the quadratic piece (closed form).
  **Decision time**: model building plus ``decide``, wall clock; the route's time is apart
  (``route_ms_median``).

The record (:data:`CROWD_FIELDS`, one flat dict per run): ``scheme``, ``scenario`` ("crowd"),
``data`` (file name), ``t_f`` (a number, or "inf"), ``notion``, ``growth``, ``max_radius`` (None:
unbounded), ``seed``, ``start_time`` [s of the recording], ``duration`` [s], ``steps``;
``collisions`` = ``active_collisions`` + ``passive_collisions``, each split into ``_seen`` /
``_unseen``, ``collisions_with_unseen`` (active + passive), ``collisions_admissible_no_violation``
(the bug detector above); ``model_violations`` (steps); ``goals_reached``, ``time_per_goal`` [s] and
``path_per_goal`` [m] (means over the goals reached, from the start or the previous goal; None if
none); ``distance`` [m]; ``no_admissible_steps`` (``Decision.admissible`` False); ``min_distance``
[m] the smallest robot-person *clearance* ``|p - b| - r_A - r_person`` over the run (negative: a
contact; None if nobody was ever near); ``people_mean`` / ``people_max`` (people in the models);
``decision_ms_median`` / ``decision_ms_p99``; ``route`` ("standing" or "straight") and
``route_ms_median`` (the route's time per period, None when straight). ``CrowdRun.events`` lists
each contact episode.
"""

from __future__ import annotations

import gzip
import inspect
import math
import os
import re
import statistics
import time
import zlib
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable

import numpy as np
from numpy.typing import ArrayLike

import safety
from safety import LinearPrediction, PointMass, SampledPrediction, WorldModel, Workspace
from safety import limits as LIM
from safety.errors import InvalidInputError
from safety.exact import min_distance
from schemes import SCHEMES, Decision, Scheme, preferred_velocity

from .user import is_user_spec, user_scheme

__all__ = [
    "FRAME_RATE", "PERSON_RADIUS", "VELOCITY_WINDOW", "GOAL_TOLERANCE", "GOAL_QUANTILES", "GOAL_BAND",
    "WALKING_SPEED", "DWELL_RADIUS", "DWELL_MAX",
    "START_CLEARANCE", "NLVO_HORIZON", "VIOLATION_TOL", "KNOT_MERGE", "DURATION", "SEED_SALT",
    "DATA_DIR", "SCENES", "CROWD_FIELDS", "BASELINE", "ROUTES", "ROUTE_CELL", "ROUTE_BLOCK", "ROUTE_BORDER",
    "ROUTE_PENALTY", "ROUTE_LOOKAHEAD",
    "Recording", "Shuttle", "CrowdRun", "NoAvoidance",
    "load_obsmat", "load_scene", "scene_path", "crowd_robot", "crowd_model", "shuttle_goals",
    "make_crowd_scheme", "run_episode", "run_crowd", "standing_people", "route", "route_waypoint",
]

FRAME_RATE = 25.0          # frames per second of the UCY / ETH recordings (time = frame / 25)
PERSON_RADIUS = 0.3        # m, every person's disk (docs/contract.md §15)
VELOCITY_WINDOW = 0.4      # s, the tracker's velocity: displacement over the last 0.4 s up to t
GOAL_TOLERANCE = 0.5       # m, a goal this close to the robot's centre (at a period's end) is reached
GOAL_QUANTILES = (0.1, 0.9)  # the goals' places across the main direction (quantiles of the samples)
GOAL_BAND = 2.0            # m, walking samples this close to the perpendicular through the centre place the goals
WALKING_SPEED = 0.3        # m/s, a segment at least this fast is walking, a slower one standing
DWELL_RADIUS = 1.1         # m, r_A + r_person + GOAL_TOLERANCE: a person standing this close blocks the goal
DWELL_MAX = 0.05           # standing person-seconds per second near a goal, at most (else the least dwelt spot)
START_CLEARANCE = 0.5      # m, free space (beyond r_A + r_person) around the first goal at the start
NLVO_HORIZON = 5.0         # s, NLVO's t_H when t_F is 0 or inf (else t_H = t_F, paper §V)
VIOLATION_TOL = 1e-9       # m, excess of the true disk over the model's disk counted as a violation
KNOT_MERGE = 1e-9          # s, a sample this close to a cut time is the cut (no tiny segments)
DURATION = 120.0           # s, one run (or until the recording ends)
SEED_SALT = 15_2007        # RNG: default_rng([SEED_SALT, seed]) (docs/contract.md §15; "Crowds by Example", 2007)
BASELINE = "BASELINE"      # the no-avoidance baseline's scheme name
ROUTES = ("standing", "straight")  # the task's routes: around standing people (default), or the straight line
ROUTE_CELL = 0.1           # m, the route grid's cell
ROUTE_BLOCK = 0.9          # m, r_A + r_person + 0.3: the route keeps a robot's centre this far from a standing person
ROUTE_BORDER = 3.0         # m, the grid covers the robot's and the goal's box grown by this
ROUTE_PENALTY = 50.0       # cost factor of a blocked cell (a route exists from inside one, and leaves it at once)
ROUTE_LOOKAHEAD = 1.0      # m, the waypoint: this far along the route (or the goal)

MAX_RECORDING_TIME = 1e6   # s, |frame| / 25 at most (11.6 days): keeps 1e-9 s time arithmetic exact enough
MAX_FILE_BYTES = 1 << 30   # 1 GiB of (decompressed) text at most
COLUMNS = ("frame", "id", "x", "z", "y", "vx", "vz", "vy")

#: the shipped data (benchmarks/data/README.md: source, format, attribution)
DATA_DIR = Path(__file__).resolve().parent / "data"
SCENES = {"zara01": "UCY_zara01_obsmat.txt.gz", "zara02": "UCY_zara02_obsmat.txt.gz",
          "students03": "UCY_students03_obsmat.txt.gz"}

#: the keys of :meth:`CrowdRun.record`, in CSV order
CROWD_FIELDS = [
    "scheme", "scenario", "data", "t_f", "notion", "growth", "max_radius", "seed", "start_time", "duration",
    "steps", "collisions", "active_collisions", "passive_collisions", "active_collisions_seen",
    "active_collisions_unseen", "passive_collisions_seen", "passive_collisions_unseen", "collisions_with_unseen",
    "collisions_admissible_no_violation", "model_violations", "goals_reached", "time_per_goal", "path_per_goal",
    "distance", "no_admissible_steps", "min_distance", "people_mean", "people_max",
    "decision_ms_median", "decision_ms_p99", "route", "route_ms_median",
]


# --------------------------------------------------------------------------------------------
# the recording (the truth)

@dataclass(frozen=True, eq=False)
class Recording:
    """Recorded people (the truth of a crowd run). Person ``i`` (ids sorted) has sample ``times[i]``
    [s] (strictly increasing) and ``positions[i]`` [m] ``(n_i, 2)`` = the obsmat ``(x, y)``; they exist on
    ``[first[i], last[i]]`` and move piecewise linearly between samples. ``speed[i]``: their largest
    segment speed [m/s] (a Lipschitz bound of the truth). ``source``: the file name. Arrays are
    read-only. Build with :func:`load_obsmat`."""

    source: str
    ids: tuple[int, ...]
    times: tuple[np.ndarray, ...]
    positions: tuple[np.ndarray, ...]
    first: np.ndarray
    last: np.ndarray
    speed: np.ndarray

    def __len__(self) -> int:
        return len(self.ids)

    @property
    def start(self) -> float:
        """The first sample time of the recording [s]."""
        return float(self.first.min())

    @property
    def end(self) -> float:
        """The last sample time of the recording [s]."""
        return float(self.last.max())

    def present(self, t: float) -> np.ndarray:
        """Indices of the people who exist at ``t`` (``first <= t <= last``), ascending."""
        return np.nonzero((self.first <= t) & (self.last >= t))[0]

    def position(self, i: int, t: float) -> np.ndarray:
        """Person ``i``'s true position [m] at ``t`` [s] (piecewise-linear interpolation of the samples);
        raises :class:`InvalidInputError` unless they exist at ``t``."""
        if not (self.first[i] <= t <= self.last[i]):
            raise InvalidInputError("t", t, f"a time when person {self.ids[i]} exists "
                                    f"([{self.first[i]:g}, {self.last[i]:g}] s)")
        return _interp(self.times[i], self.positions[i], np.array([float(t)]))[0]

    def positions_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """``(indices, positions (n, 2))`` of the people present at ``t``."""
        idx = self.present(t)
        if len(idx) == 0:
            return idx, np.zeros((0, 2))
        return idx, np.array([_interp(self.times[i], self.positions[i], np.array([t]))[0] for i in idx])


def _interp(ts: np.ndarray, ps: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Piecewise-linear interpolation of samples ``(ts, ps)`` at times ``t`` (inside the range)."""
    out = np.empty((t.shape[0], 2))
    out[:, 0] = np.interp(t, ts, ps[:, 0])
    out[:, 1] = np.interp(t, ts, ps[:, 1])
    return out


_NUMBER = re.compile(rb"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")


def _read_bytes(path: Path) -> bytes:
    """The file's bytes, gunzipped when it starts with the gzip magic ``1f 8b`` (whatever its name)."""
    with open(path, "rb") as f:
        magic = f.read(2)
    if magic == b"\x1f\x8b":
        try:
            with gzip.open(path, "rb") as g:
                data = g.read(MAX_FILE_BYTES + 1)
        except (OSError, EOFError, zlib.error) as e:
            raise InvalidInputError(str(path), f"a corrupt gzip stream ({e})", "a readable gzip file") from None
    else:
        with open(path, "rb") as f:
            data = f.read(MAX_FILE_BYTES + 1)
    if len(data) > MAX_FILE_BYTES:
        raise InvalidInputError(str(path), f"more than {MAX_FILE_BYTES} bytes of text",
                                f"an obsmat file of at most {MAX_FILE_BYTES} bytes")
    return data


def _token(path: Path, n: int, c: int, tok: bytes) -> float:
    where = f"{path}: line {n}, column {c + 1} ({COLUMNS[c]})"
    if _NUMBER.fullmatch(tok) is None:
        try:
            x = float(tok)       # only to say what is wrong with 'nan' / 'inf' spellings
        except ValueError:
            x = None
        if x is not None and math.isnan(x):
            raise InvalidInputError(where, tok.decode("utf-8", "replace"), "a number (NaN is not one)")
        if x is not None and math.isinf(x):
            raise InvalidInputError(where, tok.decode("utf-8", "replace"), "a finite number")
        raise InvalidInputError(where, tok.decode("utf-8", "replace"), "a number (e.g. 1.5e+00)")
    x = float(tok)
    if not math.isfinite(x):     # e.g. 1e999
        raise InvalidInputError(where, tok.decode(), "a finite number")
    return x


def load_obsmat(path: str | os.PathLike) -> Recording:
    """Read an obsmat file (plain text or gzip, told by its first bytes, not its name): rows
    ``frame id x z y vx vz vy`` (whitespace-separated numbers; blank lines are skipped), time =
    frame / :data:`FRAME_RATE`, one person per ``id``.

    Raises :class:`safety.InvalidInputError` naming the file and the line for: a row without
    exactly 8 fields, a field that is not a number, NaN or an infinite number, an id that is not a
    whole number, a coordinate beyond ``safety.limits.MAX_COORDINATE`` or a frame beyond
    ``MAX_RECORDING_TIME * FRAME_RATE``, a person's frame not after their previous one, a move
    faster than ``safety.limits.MAX_SPEED``; and naming the file for an empty file (no rows) or a
    corrupt gzip stream. ``OSError`` (e.g. a missing file) passes through."""
    p = Path(path)
    data = _read_bytes(p)
    rows: dict[int, list[tuple[float, float, float, int]]] = {}
    n_rows = 0
    max_frame = MAX_RECORDING_TIME * FRAME_RATE
    for n, raw in enumerate(data.splitlines(), start=1):
        toks = raw.split()
        if not toks:
            continue
        if len(toks) != 8:
            raise InvalidInputError(f"{p}: line {n}", raw.decode("utf-8", "replace").strip(),
                                    f"8 whitespace-separated numbers ({' '.join(COLUMNS)}), not {len(toks)} fields")
        frame, pid, x, _z, y, _vx, _vz, _vy = (_token(p, n, c, tok) for c, tok in enumerate(toks))
        if not abs(frame) <= max_frame:
            raise InvalidInputError(f"{p}: line {n}, column 1 (frame)", frame,
                                    f"a frame of magnitude <= {max_frame:g} ({MAX_RECORDING_TIME:g} s)")
        if pid != math.floor(pid) or abs(pid) > 2 ** 53:
            raise InvalidInputError(f"{p}: line {n}, column 2 (id)", pid, "a whole number (the person's id)")
        for c, v in ((2, x), (4, y)):
            if not abs(v) <= LIM.MAX_COORDINATE:
                raise InvalidInputError(f"{p}: line {n}, column {c + 1} ({COLUMNS[c]})", v,
                                        f"a coordinate of magnitude <= {LIM.MAX_COORDINATE:g} m "
                                        "(the valid range, docs/choices.md \"Limits\")")
        k = int(pid)
        seq = rows.setdefault(k, [])
        if seq:
            f0, x0, y0, n0 = seq[-1]
            if not frame > f0:
                raise InvalidInputError(f"{p}: line {n}, column 1 (frame)", frame,
                                        f"a frame after person {k}'s previous one, {f0:g} (line {n0}): each "
                                        "person's frames must increase")
            sp = math.hypot(x - x0, y - y0) / ((frame - f0) / FRAME_RATE)
            if not sp <= LIM.MAX_SPEED:
                raise InvalidInputError(f"{p}: line {n}", f"person {k} moving at {sp:.6g} m/s since line {n0}",
                                        f"a speed <= {LIM.MAX_SPEED:g} m/s (the valid range, docs/choices.md \"Limits\")")
        seq.append((frame, x, y, n))
        n_rows += 1
    if n_rows == 0:
        raise InvalidInputError(str(p), "a file with no data rows", "an obsmat file with at least one row")
    ids = tuple(sorted(rows))
    times, positions, first, last, speed = [], [], [], [], []
    for k in ids:
        a = np.array([r[:3] for r in rows[k]], dtype=float)
        ts = a[:, 0] / FRAME_RATE
        ps = np.ascontiguousarray(a[:, 1:3])
        if np.any(np.diff(ts) <= 0.0):   # pragma: no cover - frames increase, so do frame / 25 in floats
            raise InvalidInputError(str(p), f"person {k}", "sample times that increase")
        ts.setflags(write=False)
        ps.setflags(write=False)
        times.append(ts)
        positions.append(ps)
        first.append(ts[0])
        last.append(ts[-1])
        speed.append(float((np.hypot(*np.diff(ps, axis=0).T) / np.diff(ts)).max()) if len(ts) > 1 else 0.0)
    arrs = [np.array(v, dtype=float) for v in (first, last, speed)]
    for arr in arrs:
        arr.setflags(write=False)
    return Recording(p.name, ids, tuple(times), tuple(positions), *arrs)


def scene_path(name: str) -> Path:
    """The shipped file of scene ``name`` (a key of :data:`SCENES`)."""
    if name not in SCENES:
        raise InvalidInputError("scene", name, "one of " + ", ".join(SCENES))
    return DATA_DIR / SCENES[name]


def load_scene(name: str) -> Recording:
    """The shipped recording of scene ``name`` (``"zara01"``, ``"zara02"`` or ``"students03"``)."""
    return _load_cached(str(scene_path(name)))


@lru_cache(maxsize=16)
def _load_cached_key(path: str, size: int, mtime_ns: int) -> Recording:
    return load_obsmat(path)


def _load_cached(path: str) -> Recording:
    st = os.stat(path)
    return _load_cached_key(os.path.abspath(path), st.st_size, st.st_mtime_ns)


# --------------------------------------------------------------------------------------------
# the world model

def crowd_robot() -> PointMass:
    """The crowd benchmark's robot (docs/contract.md §15): ``PointMass(0.3, a_max=2.0, dt=0.1, v_max=1.5)``."""
    return PointMass(0.3, a_max=2.0, dt=0.1, v_max=1.5)


def _check_tf(t_f: object) -> float:
    if isinstance(t_f, bool) or not isinstance(t_f, (int, float, np.integer, np.floating)):
        raise InvalidInputError("t_f", t_f, "a number >= 0 [s] or inf")
    x = float(t_f)
    if not (x >= 0.0) or (math.isfinite(x) and x > LIM.MAX_TIME):     # NaN fails the first test
        raise InvalidInputError("t_f", x, f"a number from 0 to {LIM.MAX_TIME:g} s, or inf")
    return x


def _check_growth(growth: object, max_radius: object, radius: float) -> tuple[float, float | None]:
    if isinstance(growth, bool) or not isinstance(growth, (int, float, np.integer, np.floating)) \
            or not math.isfinite(float(growth)) or float(growth) < 0.0:
        raise InvalidInputError("growth", growth, "a finite number >= 0 [m/s]")
    if max_radius is not None:
        if isinstance(max_radius, bool) or not isinstance(max_radius, (int, float, np.integer, np.floating)) \
                or not math.isfinite(float(max_radius)) or not float(max_radius) >= radius:
            raise InvalidInputError("max_radius", max_radius, f"None or a finite number >= the radius {radius:g} m")
        max_radius = float(max_radius)
    return float(growth), max_radius


def _growth_kwargs(cls: type, growth: float, max_radius: float | None) -> dict:
    """The keywords of an uncertain (growing) disk for prediction class ``cls``: none when
    ``growth == 0``; else ``growth`` and ``max_radius``, if the installed ``safety`` takes them
    (docs/contract.md §12.1: named parameters of the constructor), or a clear
    :class:`InvalidInputError` if it does not yet."""
    if growth == 0.0:
        return {}
    params = inspect.signature(cls).parameters
    if not ("growth" in params and "max_radius" in params):
        raise InvalidInputError("growth", growth, f"0: the installed safety.{cls.__name__} takes no growth / max_radius "
                                f"yet (uncertain predictions, docs/contract.md §12.1, are planned; safety at "
                                f"{getattr(safety, '__file__', '?')})")
    return {"growth": growth, "max_radius": max_radius}


def _model_radius(tau: np.ndarray, radius: float, growth: float, max_radius: float | None) -> np.ndarray:
    """The radius the model promises at model times ``tau``: ``min(r + g tau, max_radius)``."""
    r = radius + growth * tau
    return r if max_radius is None else np.minimum(r, max_radius)


def _point(ts: np.ndarray, ps: np.ndarray, t: float) -> tuple[np.ndarray, int, int]:
    """Position at ``t`` (inside the samples' range) and the samples strictly before / after it:
    ``(b(t), lo, hi)`` with ``ts[:lo]`` before and ``ts[hi:]`` after ``t`` (a sample within
    :data:`KNOT_MERGE` of ``t`` *is* ``b(t)``: neither before nor after)."""
    n = len(ts)
    j = int(ts.searchsorted(t))                     # ts[j - 1] < t <= ts[j]
    if j < n and ts[j] - t <= KNOT_MERGE:
        return ps[j], j, j + 1
    if j > 0 and t - ts[j - 1] <= KNOT_MERGE:
        return ps[j - 1], j - 1, j
    if j == 0 or j == n:                            # outside the range: clamped (callers stay inside)
        k = 0 if j == 0 else n - 1
        return ps[k], j, j
    w = (t - ts[j - 1]) / (ts[j] - ts[j - 1])
    return ps[j - 1] + w * (ps[j] - ps[j - 1]), j, j


def _window(ts: np.ndarray, ps: np.ndarray, ta: float, tb: float) -> tuple[np.ndarray, np.ndarray]:
    """The truth of one person on ``[ta, tb]`` (inside their existence) as samples: times relative
    to ``ta`` (from 0.0), the interpolated ends and the recorded samples strictly between (a sample
    within :data:`KNOT_MERGE` of an end is that end)."""
    pa, _, lo = _point(ts, ps, ta)
    if not tb - ta > KNOT_MERGE:
        return np.zeros(1), pa[None, :].copy()
    pb, hi, _ = _point(ts, ps, tb)
    hi = max(hi, lo)
    times = np.empty(hi - lo + 2)
    times[0] = 0.0
    times[1:-1] = ts[lo:hi] - ta
    times[-1] = tb - ta
    pos = np.empty((hi - lo + 2, 2))
    pos[0] = pa
    pos[1:-1] = ps[lo:hi]
    pos[-1] = pb
    return times, pos


def _segment_velocity(ts: np.ndarray, ps: np.ndarray, t: float) -> np.ndarray:
    """The velocity of the true segment ending at (or containing) ``t``; zero for a single sample."""
    if len(ts) < 2:
        return np.zeros(2)
    j = int(np.searchsorted(ts, t - KNOT_MERGE, side="left")) - 1
    j = min(max(j, 0), len(ts) - 2)
    return (ps[j + 1] - ps[j]) / (ts[j + 1] - ts[j])


def _tracked_velocity(ts: np.ndarray, ps: np.ndarray, first: float, t: float, now: np.ndarray) -> np.ndarray:
    """The tracker's velocity at ``t``: ``(b(t) - b(t - W)) / W`` from the trajectory up to ``t`` only;
    zero for a person seen for less than ``W`` = :data:`VELOCITY_WINDOW`."""
    if t - first < VELOCITY_WINDOW - 1e-9:
        return np.zeros(2)
    past = _point(ts, ps, max(t - VELOCITY_WINDOW, first))[0]
    return (now - past) / VELOCITY_WINDOW


def _sampled(times: np.ndarray, pos: np.ndarray, radius: float, tail: np.ndarray, kw: dict) -> SampledPrediction:
    """``SampledPrediction(times, pos, radius, tail, **kw)``. Without growth keywords and inside the
    valid range it is built as ``benchmarks.scenario.world_model`` builds its models, without
    re-validation (``SampledPrediction._trusted``: ~10 us instead of ~40 us, a third of a decision on
    students03); the data are already validated (:func:`load_obsmat`: finite, coordinates and
    speeds in range; :func:`_window`: times from 0, increasing by more than :data:`KNOT_MERGE`).
    ``tests/test_crowd.py`` checks that both give the same prediction."""
    if not kw and _TRUSTED and times[-1] <= LIM.MAX_TIME and len(times) <= LIM.MAX_SAMPLES \
            and (len(times) == 1 or bool(np.all(times[1:] > times[:-1]))):
        return SampledPrediction._trusted(times, pos, float(radius), tail)
    return SampledPrediction(times, pos, radius, tail, **kw)


_TRUSTED = callable(getattr(SampledPrediction, "_trusted", None))


def _build_model(rec: Recording, t: float, t_f: float, growth: float, max_radius: float | None,
                 workspace: Workspace | None, radius: float) -> tuple[WorldModel, np.ndarray]:
    """:func:`crowd_model` and the person index of each obstacle."""
    idx = rec.present(t)
    out: list[SampledPrediction | LinearPrediction] = []
    if t_f > 0.0:
        kw = _growth_kwargs(SampledPrediction, growth, max_radius)
        for i in idx:
            ts, ps = rec.times[i], rec.positions[i]
            end = min(t + t_f, float(rec.last[i]))
            times, pos = _window(ts, ps, t, end)
            tail = _segment_velocity(ts, ps, end)
            out.append(_sampled(times, pos, radius, tail, kw))
    else:
        kw = _growth_kwargs(LinearPrediction, growth, max_radius)
        for i in idx:
            ts, ps = rec.times[i], rec.positions[i]
            now = _point(ts, ps, t)[0]                 # b(t), the present (a sample at t is that sample)
            out.append(LinearPrediction(now, _tracked_velocity(ts, ps, float(rec.first[i]), t, now), radius, **kw))
    return WorldModel(out, workspace), idx


def crowd_model(recording: Recording, t: float, t_f: float, growth: float = 0.0, max_radius: float | None = None,
                *, workspace: Workspace | None = None, radius: float = PERSON_RADIUS) -> WorldModel:
    """The world model a scheme sees at time ``t`` [s] of ``recording`` with knowledge horizon ``t_f`` [s]
    (docs/contract.md §15; module docstring for the exact rules): one disk of ``radius`` per person
    present at ``t``, in the order of ``recording.present(t)``; ``t_f > 0`` the recorded future up to
    ``t + t_f`` (cut at the person's last sample) as a :class:`safety.SampledPrediction` with the linear
    tail, ``t_f = inf`` all of it; ``t_f = 0`` a :class:`safety.LinearPrediction` from the current position
    and the velocity over the last :data:`VELOCITY_WINDOW` of the past. ``growth`` [m/s] and
    ``max_radius`` [m] make the disks grow (docs/contract.md §12.1; passed to ``safety`` only when ``growth > 0``).
    ``workspace``: ``None`` (default, the unbounded plane) or a :class:`safety.Workspace`.

    Raises :class:`safety.InvalidInputError` for a bad ``t``, ``t_f``, ``growth`` or ``max_radius``,
    and for ``growth > 0`` when the installed ``safety`` does not take it yet."""
    if not isinstance(recording, Recording):
        raise InvalidInputError("recording", recording, "a Recording (benchmarks.crowd.load_obsmat)")
    if isinstance(t, bool) or not isinstance(t, (int, float, np.integer, np.floating)) or not math.isfinite(float(t)):
        raise InvalidInputError("t", t, "a finite time [s]")
    if workspace is not None and not isinstance(workspace, Workspace):
        raise InvalidInputError("workspace", workspace, "None or a safety.Workspace")
    t_f = _check_tf(t_f)
    growth, max_radius = _check_growth(growth, max_radius, radius)
    return _build_model(recording, float(t), t_f, growth, max_radius, workspace, float(radius))[0]


# --------------------------------------------------------------------------------------------
# the task

@dataclass(frozen=True)
class Shuttle:
    """The shuttle task of a scene (:func:`shuttle_goals`): the main walking ``direction`` (unit), its
    ``normal``, the scene's ``centre``, the two ``goals`` on the normal through the centre, and
    ``dwell``: for each goal, the person-seconds per second of standing people within
    :data:`DWELL_RADIUS` of it over the recording."""

    direction: tuple[float, float]
    normal: tuple[float, float]
    centre: tuple[float, float]
    goals: tuple[tuple[float, float], tuple[float, float]]
    dwell: tuple[float, float]


def shuttle_goals(recording: Recording) -> Shuttle:
    """The two goals across the scene's main walking direction (module docstring, "Task").

    Segments (consecutive samples of one person) at :data:`WALKING_SPEED` or faster are *walking*,
    slower ones *standing*. The main direction ``e``: the principal axis of all segment velocities; the
    centre ``c``: the median of all samples in the frame ``(e, n)``. Across (along ``n``) the walking
    region is given by the quantiles of the walking segments' midpoints within :data:`GOAL_BAND` of
    the perpendicular through ``c`` (all walking midpoints if fewer than 20 are). Each goal is the point
    ``c + q n`` nearest to its target quantile (:data:`GOAL_QUANTILES`, 10% / 90%) among the candidates
    (every 0.05 m between the 1% and 50% quantiles, resp. 50% and 99%) where standing people dwell at
    most :data:`DWELL_MAX` (person-seconds per second within :data:`DWELL_RADIUS`); if none qualifies,
    the least dwelt. A goal is not placed where people stand for minutes (in zara02 people stand
    between the 1% and 35% quantiles, 0.4-1.5 person-seconds per second, and one person ~100 s at the
    10% quantile: a goal under a standing person cannot be reached without contact).

    Raises :class:`InvalidInputError` when nobody walks, or the goals would be less than
    ``4 GOAL_TOLERANCE`` apart (people spread too little across their direction for a shuttle)."""
    segs = [(p[:-1], p[1:], t[:-1], t[1:]) for t, p in zip(recording.times, recording.positions) if len(t) > 1]
    if segs:
        pa, pb, ta, tb = (np.concatenate(x) for x in zip(*segs))
    else:
        pa = pb = np.zeros((0, 2))
        ta = tb = np.zeros(0)
    dur = tb - ta
    V = (pb - pa) / dur[:, None]
    mid = 0.5 * (pa + pb)
    walking = np.hypot(*V.T) >= WALKING_SPEED
    where = f"{recording.source}: goals"
    if not walking.any():
        raise InvalidInputError(where, "nobody walks", f"a recording with people walking at >= {WALKING_SPEED:g} m/s")
    w, E = np.linalg.eigh(V.T @ V)
    e = E[:, int(np.argmax(w))]
    if e[0] < 0 or (e[0] == 0.0 and e[1] < 0):
        e = -e                            # the axis has no sign: fix one for determinism
    n = np.array([-e[1], e[0]])
    P = np.vstack(recording.positions)
    c = np.median(P @ e) * e + np.median(P @ n) * n
    W = mid[walking]
    band = np.abs((W - c) @ e) <= GOAL_BAND
    across = (W[band] if band.sum() >= 20 else W) @ n - c @ n
    S, Sd = mid[~walking], dur[~walking]
    span = max(recording.end - recording.start, 1e-9)
    goals, dwell = [], []
    for target, (lo, hi) in zip(GOAL_QUANTILES, ((0.01, 0.5), (0.5, 0.99))):
        qt, qlo, qhi = np.quantile(across, [target, lo, hi])
        q = np.concatenate([[qt], np.arange(qlo, qhi + 1e-9, 0.05)])
        cand = c[None, :] + q[:, None] * n[None, :]
        if len(S):
            near = np.hypot(cand[:, None, 0] - S[None, :, 0], cand[:, None, 1] - S[None, :, 1]) <= DWELL_RADIUS
            dw = (near * Sd[None, :]).sum(axis=1) / span
        else:
            dw = np.zeros(len(q))
        ok = np.nonzero(dw <= DWELL_MAX)[0]
        k = int(ok[np.argmin(np.abs(q[ok] - qt))]) if len(ok) else int(np.argmin(dw))
        goals.append(cand[k])
        dwell.append(float(dw[k]))
    ga, gb = goals
    if not float(np.hypot(*(gb - ga))) >= 4 * GOAL_TOLERANCE:
        raise InvalidInputError(where, [ga.tolist(), gb.tolist()],
                                f"two goals at least {4 * GOAL_TOLERANCE:g} m apart (people spread too little across "
                                "their main direction for a shuttle)")
    return Shuttle(tuple(map(float, e)), tuple(map(float, n)), tuple(map(float, c)),  # type: ignore[arg-type]
                   (tuple(map(float, ga)), tuple(map(float, gb))), (dwell[0], dwell[1]))  # type: ignore[arg-type]


# --------------------------------------------------------------------------------------------
# the route: around standing people

def standing_people(recording: Recording, t: float) -> np.ndarray:
    """Where the people who stand at ``t`` are, shape (n, 2) [m]: those present whose tracker velocity
    (:data:`VELOCITY_WINDOW` of the past, as the ``t_F = 0`` model) is below :data:`WALKING_SPEED`
    (a person seen for less than the window counts as standing). Only the past is read, whatever the
    scheme's ``t_F``: the route is what a robot's own planner could know. No validation."""
    out = []
    for i in recording.present(t):
        ts, ps = recording.times[i], recording.positions[i]
        now = _point(ts, ps, t)[0]
        v = _tracked_velocity(ts, ps, float(recording.first[i]), t, now)
        if math.hypot(float(v[0]), float(v[1])) < WALKING_SPEED:
            out.append(now)
    return np.array(out, dtype=float).reshape(-1, 2)


def _segment_blocked(standing: np.ndarray, a: np.ndarray, b: np.ndarray) -> bool:
    """Whether the segment ``a b`` passes within :data:`ROUTE_BLOCK` of a standing person (exact)."""
    if not len(standing):
        return False
    d = b - a
    dd = float(d @ d)
    w = standing - a[None, :]
    lam = np.clip(w @ d / dd, 0.0, 1.0) if dd > 0.0 else np.zeros(len(standing))
    gap = w - lam[:, None] * d[None, :]
    return bool((np.hypot(gap[:, 0], gap[:, 1]) < ROUTE_BLOCK).any())


def route(standing: np.ndarray, p: ArrayLike, goal: ArrayLike) -> np.ndarray:
    """The task's route from ``p`` to ``goal`` [m] around standing people (``standing``, shape (n, 2):
    :func:`standing_people`), as points ``[p, ..., goal]``, shape (k, 2).

    The straight segment when it keeps :data:`ROUTE_BLOCK` from everyone; else the shortest path on
    an 8-connected grid of :data:`ROUTE_CELL` cells over the box of ``p`` and ``goal`` grown by
    :data:`ROUTE_BORDER`, an edge costing its length times the mean of its two cells' factors (1, or
    :data:`ROUTE_PENALTY` for a cell within ``ROUTE_BLOCK`` of a standing person: a route exists
    even from inside that region, and leaves it by the shortest way). Dijkstra from the goal's cell
    (scipy.sparse.csgraph); the route is ``p``, the cells from ``p``'s cell's successor to the goal's,
    and ``goal``. A grid path is at most ``1 / cos(22.5 deg) = 1.082`` times the shortest path in the
    plane, plus a cell at each end. No validation."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra
    p = np.asarray(p, dtype=float)
    goal = np.asarray(goal, dtype=float)
    if not _segment_blocked(standing, p, goal):
        return np.array([p, goal])
    lo = np.minimum(p, goal) - ROUTE_BORDER
    hi = np.maximum(p, goal) + ROUTE_BORDER
    nx, ny = (int(math.ceil(float(x) / ROUTE_CELL)) + 1 for x in hi - lo)
    xs = lo[0] + ROUTE_CELL * np.arange(nx)
    ys = lo[1] + ROUTE_CELL * np.arange(ny)
    near = standing[np.all((standing >= lo - ROUTE_BLOCK) & (standing <= hi + ROUTE_BLOCK), axis=1)]
    dx = xs[None, :, None] - near[:, 0, None, None]
    dy = ys[None, None, :] - near[:, 1, None, None]
    blocked = ((dx * dx + dy * dy) < ROUTE_BLOCK ** 2).any(axis=0) if len(near) else np.zeros((nx, ny), bool)
    factor = np.where(blocked, ROUTE_PENALTY, 1.0)
    ids = np.arange(nx * ny).reshape(nx, ny)
    rows, cols, weights = [], [], []
    for ex, ey in ((1, 0), (0, 1), (1, 1), (1, -1)):
        ya, yb = (slice(0, ny - ey), slice(ey, ny)) if ey >= 0 else (slice(-ey, ny), slice(0, ny + ey))
        a, b = ids[0:nx - ex, ya], ids[ex:nx, yb]
        fa, fb = factor[0:nx - ex, ya], factor[ex:nx, yb]
        rows.append(a.ravel())
        cols.append(b.ravel())
        weights.append((ROUTE_CELL * math.hypot(ex, ey) * 0.5 * (fa + fb)).ravel())
    graph = csr_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), shape=(nx * ny,) * 2)
    cell = lambda q: int(ids[tuple(np.clip(np.rint((q - lo) / ROUTE_CELL).astype(int), 0, [nx - 1, ny - 1]))])
    start, end = cell(p), cell(goal)
    _, pred = dijkstra(graph, directed=False, indices=end, return_predecessors=True)
    out = [p]
    node = start
    while node != end:
        node = int(pred[node])
        if node < 0:                    # pragma: no cover - the grid is connected
            break
        out.append(np.array([xs[node // ny], ys[node % ny]]))
    out.append(goal)
    return np.array(out)


def route_waypoint(standing: np.ndarray, p: ArrayLike, goal: ArrayLike) -> np.ndarray:
    """The point the schemes steer to [m]: the first point of :func:`route` at least
    :data:`ROUTE_LOOKAHEAD` along it from ``p`` (the goal when the route is shorter or straight).
    No validation."""
    path = route(standing, p, goal)
    if len(path) == 2:
        return path[1]
    run = np.cumsum(np.hypot(*np.diff(path, axis=0).T))
    k = int(np.searchsorted(run, ROUTE_LOOKAHEAD))
    return path[min(k + 1, len(path) - 1)]


# --------------------------------------------------------------------------------------------
# schemes

class NoAvoidance(Scheme):
    """The no-avoidance baseline: ``u = clip((v_pref - v) / dt, a_max)``, ``v_pref = v_max unit(goal - p)``
    (the schemes' shared preferred velocity); it checks nothing, so every decision is "admissible"."""

    name = BASELINE

    def decide(self, state: ArrayLike, goal: ArrayLike, world: WorldModel) -> Decision:
        s, g = self._inputs(state, goal, world)
        robot = self.robot
        u = (preferred_velocity(robot, s, g, self.speed) - s[2:]) / robot.dt
        n = float(np.hypot(*u))
        if n > robot.a_max:
            u = u * (robot.a_max / n)
        return Decision(u, True, 1, 1, math.nan)


def _with_notion(cls: Callable, notion: str, *args: Any, **kw: Any) -> Scheme:
    """``cls(*args, **kw)``, plus ``notion=`` when it is not the default ``"ics"`` (docs/contract.md §12.2)
    - if the class takes it (a named parameter of its constructor); a clear
    :class:`InvalidInputError` if it does not (yet)."""
    if notion != "ics":
        if "notion" not in inspect.signature(cls).parameters:
            raise InvalidInputError("notion", notion, f"'ics': {getattr(cls, '__name__', cls)} takes no notion "
                                    "(passive safety, docs/contract.md §12.2, is planned)")
        kw["notion"] = notion
    return cls(*args, **kw)


def make_crowd_scheme(scheme: str | Callable, robot: PointMass, t_f: float, notion: str = "ics") -> Scheme:
    """The scheme for a crowd run: a name of :data:`schemes.SCHEMES` (built as ``benchmarks/runner.py``
    builds them: TVDW(robot), NLVO(robot, t_horizon=t_F or :data:`NLVO_HORIZON` when t_F is 0 or inf),
    ICSAvoid(robot); another registered class as ``cls(robot)``), :data:`BASELINE`, or a factory
    ``factory(robot, t_f)`` (docs/contract.md §16). ``notion`` other than ``"ics"`` is passed to the
    scheme (the baseline ignores it)."""
    if notion not in ("ics", "passive"):
        raise InvalidInputError("notion", notion, "'ics' or 'passive'")
    if callable(scheme) and not isinstance(scheme, str):
        obj = scheme(robot, t_f)
    elif is_user_spec(scheme):
        return user_scheme(scheme, robot, t_f)   # type: ignore[arg-type]
    elif scheme == BASELINE:
        return NoAvoidance(robot)
    elif scheme in SCHEMES:
        cls = SCHEMES[scheme]
        if scheme == "NLVO":
            obj = _with_notion(cls, notion, robot, t_horizon=t_f if 0.0 < t_f < math.inf else NLVO_HORIZON)
        else:
            obj = _with_notion(cls, notion, robot)
    else:
        raise InvalidInputError("scheme", scheme, "one of " + ", ".join([*SCHEMES, BASELINE]) + ", module:factory "
                                "or a factory(robot, t_f)")
    if not callable(getattr(obj, "decide", None)):
        raise InvalidInputError("scheme", obj, "an object with decide(state, goal, world)")
    return obj


# --------------------------------------------------------------------------------------------
# one run

def _arc_length(v0: np.ndarray, u: np.ndarray, T: float) -> float:
    """Exact ``int_0^T |v0 + u tau| d tau`` (closed form)."""
    a2 = float(u @ u)
    if a2 == 0.0:
        return float(np.hypot(*v0)) * T
    a = math.sqrt(a2)
    b = float(v0 @ u) / a2                                   # |v|^2 = a^2 (tau + b)^2 + c^2
    k2 = max(float(v0 @ v0) / a2 - b * b, 0.0)
    k = math.sqrt(k2)

    def F(x: float) -> float:                                # int sqrt(x^2 + k^2) dx
        if k == 0.0:
            return 0.5 * x * abs(x)
        return 0.5 * (x * math.sqrt(x * x + k2) + k2 * math.asinh(x / k))

    return a * (F(T + b) - F(b))


@dataclass
class CrowdRun:
    """The result of :func:`run_episode`: the flat record (:meth:`record`), each contact episode
    (``events``: t, person id, active, seen, admissible, violated) and, if asked, the trajectory
    ``[(t, x, y)]``."""

    fields: dict
    events: list = field(default_factory=list)
    trajectory: list | None = None

    def record(self) -> dict:
        """The run's metrics as a flat dict of JSON-ready values (keys :data:`CROWD_FIELDS`)."""
        return dict(self.fields)


def _clear_start(rec: Recording, t: float, p: np.ndarray, R: float) -> float:
    _, pos = rec.positions_at(t)
    return float(np.hypot(*(pos - p).T).min()) - R if len(pos) else math.inf


def _period(rec: Recording, s: np.ndarray, u: np.ndarray, t: float, dt: float, R: float, model: WorldModel,
            idx: np.ndarray, best: float) -> tuple[dict[int, float], set[int], float]:
    """The truth over ``[t, t + dt]``: ``(contacts {person: min distance}, violated persons, min
    clearance)`` for the robot piece from ``s`` under ``u`` (exact; module docstring). ``best``: the
    smallest clearance so far (people who cannot come closer, nor touch, are skipped)."""
    p0, v0 = s[:2], s[2:]
    reach = float(np.hypot(*v0)) * dt + 0.5 * float(np.hypot(*u)) * dt * dt
    live = np.nonzero((rec.first <= t + dt) & (rec.last >= t))[0]
    contacts: dict[int, float] = {}
    clear = math.inf
    for i in live:
        ts, ps = rec.times[i], rec.positions[i]
        ta, tb = max(float(rec.first[i]), t), min(float(rec.last[i]), t + dt)
        b0 = _interp(ts, ps, np.array([ta]))[0]
        q = p0 + v0 * (ta - t) + 0.5 * u * (ta - t) ** 2
        lower = float(np.hypot(*(q - b0))) - reach - float(rec.speed[i]) * dt
        if lower - R >= max(min(best, clear), 0.0):
            continue                         # can neither touch nor come closer than the closest so far
        times, pos = _window(ts, ps, ta, tb)
        if len(times) == 1:
            d = float(np.hypot(*(q - pos[0])))
        else:
            a = ta - t
            truth = SampledPrediction(times, pos, PERSON_RADIUS, np.zeros(2))
            d, _ = min_distance(q, v0 + u * a, u, truth, 0.0, float(times[-1]))
        clear = min(clear, d - R)
        if d < R:
            contacts[int(i)] = d
    violated: set[int] = set()
    for j, i in enumerate(idx):
        ts, ps = rec.times[i], rec.positions[i]
        tb = min(float(rec.last[i]), t + dt) - t
        if not tb > 0.0:
            continue
        o = model.obstacles[j]
        # the disk the model promised: the prediction's own growth law (docs/contract.md §12.1), if any
        g = float(getattr(o, "growth", 0.0) or 0.0)
        cap = getattr(o, "max_radius", None) if g > 0.0 else None
        knots = [0.0, tb]
        knots += list(ts[(ts > t) & (ts < t + tb)] - t)
        bp = o.breakpoints(0.0, tb)
        if bp is not None:
            knots += list(bp)
        if g > 0.0 and cap is not None:
            tc = (cap - o.radius) / g
            if 0.0 < tc < tb:
                knots.append(tc)
        tau = np.unique(np.clip(np.array(knots), 0.0, tb))
        true_b = _interp(ts, ps, t + tau)
        model_b = o.positions(tau)
        excess = np.hypot(*(true_b - model_b).T) + PERSON_RADIUS - _model_radius(tau, o.radius, g, cap)
        if float(excess.max()) > VIOLATION_TOL:
            violated.add(int(i))
    return contacts, violated, clear


def run_episode(recording: Recording, scheme: str | Callable = "ICS-AVOID", t_f: float = 0.0, seed: int = 0, *,
                duration: float = DURATION, notion: str = "ics", growth: float = 0.0,
                max_radius: float | None = None, robot: PointMass | None = None,
                goals: Any = None, route: str = "standing", record_trajectory: bool = False) -> CrowdRun:
    """One crowd run (docs/contract.md §15): the robot shuttles between :func:`shuttle_goals` for
    ``duration`` seconds from a start time drawn by ``seed`` (or until the recording ends), deciding
    each period with ``scheme`` (a name, :data:`BASELINE` or a factory; :func:`make_crowd_scheme`) on
    :func:`crowd_model` at that time; the true crowd is followed in continuous time. Returns a
    :class:`CrowdRun` whose :meth:`CrowdRun.record` holds the metrics (module docstring).

    ``notion`` is recorded and passed to the scheme when not ``"ics"``; ``growth`` / ``max_radius`` go
    to the model (and the model-violation test uses the grown disks). ``goals``: two points
    ``((x, y), (x, y))`` replacing :func:`shuttle_goals` (e.g. for a scene of your own). ``route``:
    ``"standing"`` (default) - each period the scheme steers to :func:`route_waypoint` on the route
    around the people standing then (:func:`standing_people`), as a robot's own planner would give
    it; ``"straight"`` - to the goal itself (the task before this choice). The baseline always goes straight
    (it avoids nothing). A goal is reached at the goal itself either way. Raises
    :class:`InvalidInputError` for bad arguments, or a recording shorter than one period from the
    start."""
    if not isinstance(recording, Recording):
        raise InvalidInputError("recording", recording, "a Recording (benchmarks.crowd.load_obsmat)")
    t_f = _check_tf(t_f)
    growth, max_radius = _check_growth(growth, max_radius, PERSON_RADIUS)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InvalidInputError("seed", seed, "an integer >= 0")
    if isinstance(duration, bool) or not isinstance(duration, (int, float, np.integer, np.floating)) \
            or not (0.0 < float(duration) <= LIM.MAX_TIME * 10):
        raise InvalidInputError("duration", duration, "a duration > 0 [s]")
    if route not in ROUTES:
        raise InvalidInputError("route", route, " or ".join(map(repr, ROUTES)))
    robot = crowd_robot() if robot is None else robot
    if not isinstance(robot, PointMass):
        raise InvalidInputError("robot", robot, "a PointMass")
    dt = robot.dt
    R = robot.radius + PERSON_RADIUS
    if goals is None:
        goals = np.array(shuttle_goals(recording).goals)
    else:
        try:
            goals = np.array(goals, dtype=float)
        except (TypeError, ValueError):
            raise InvalidInputError("goals", goals, "two points ((x, y), (x, y))") from None
        if goals.shape != (2, 2) or not np.all(np.abs(goals) <= LIM.MAX_COORDINATE):
            raise InvalidInputError("goals", goals.tolist(), "two points ((x, y), (x, y)) within the valid range")
    sch = make_crowd_scheme(scheme, robot, t_f, notion)
    if isinstance(sch, NoAvoidance):
        route = "straight"

    rng = np.random.default_rng([SEED_SALT, int(seed)])
    g = int(rng.integers(2))
    k_lo = math.ceil(recording.start / dt - 1e-9)
    k_hi = max(k_lo, math.floor(max(recording.start, recording.end - float(duration)) / dt + 1e-9))
    best_k, best_c = k_lo, -math.inf
    for _ in range(100):
        k = int(rng.integers(k_lo, k_hi + 1))
        c = _clear_start(recording, k * dt, goals[g], R)
        if c > best_c:
            best_k, best_c = k, c
        if c >= START_CLEARANCE:
            break
    k0 = best_k
    t0 = k0 * dt
    steps = math.floor((min(t0 + float(duration), recording.end) - t0) / dt + 1e-9)
    if steps < 1:
        raise InvalidInputError("recording", recording.source, f"a recording lasting at least one period ({dt:g} s) "
                                "after the start")

    if hasattr(sch, "reset"):
        sch.reset()
    s = np.array([goals[g][0], goals[g][1], 0.0, 0.0])
    goal_i = 1 - g
    in_contact = np.zeros(len(recording), dtype=bool)
    n = {"active_seen": 0, "active_unseen": 0, "passive_seen": 0, "passive_unseen": 0}
    bug = violations = no_adm = 0
    dist = leg_t = leg_len = 0.0
    legs: list[tuple[float, float]] = []
    times_ms: list[float] = []
    route_ms: list[float] = []
    people: list[int] = []
    min_clear = math.inf
    events: list[dict] = []
    traj = [(round(t0, 6), float(s[0]), float(s[1]))] if record_trajectory else None
    for k in range(steps):
        t = (k0 + k) * dt
        goal = goals[goal_i]
        aim = goal
        if route == "standing":
            c0 = time.perf_counter()
            aim = route_waypoint(standing_people(recording, t), s[:2], goal)
            route_ms.append((time.perf_counter() - c0) * 1e3)
        c0 = time.perf_counter()
        model, idx = _build_model(recording, t, t_f, growth, max_radius, None, PERSON_RADIUS)
        dec = sch.decide(s, aim, model)
        times_ms.append((time.perf_counter() - c0) * 1e3)
        people.append(len(idx))
        u = np.asarray(dec.control, dtype=float)
        nu = float(np.hypot(*u))
        if nu > robot.a_max:
            u = u * (robot.a_max / nu)
        admissible = bool(dec.admissible)
        no_adm += not admissible
        contacts, violated, clear = _period(recording, s, u, t, dt, R, model, idx, min_clear)
        min_clear = min(min_clear, clear)
        violations += bool(violated)
        seen = set(int(i) for i in idx)
        passive = not np.any(s[2:]) and not np.any(u)
        for i, d in sorted(contacts.items()):
            if in_contact[i]:
                continue
            is_seen = i in seen
            n[("passive_" if passive else "active_") + ("seen" if is_seen else "unseen")] += 1
            explained = not (is_seen and admissible and i not in violated)
            bug += not explained
            events.append({"t": round(t, 6), "person": recording.ids[i], "active": not passive, "seen": is_seen,
                           "admissible": admissible, "violated": i in violated, "distance": d})
        s1 = robot.step(s, u)
        # contact at the period's end, for the next period's "already in contact"
        in_contact[:] = False
        idx1, pos1 = recording.positions_at(t + dt)
        if len(idx1):
            in_contact[idx1] = np.hypot(*(pos1 - s1[:2]).T) < R
        piece = _arc_length(s[2:], u, dt)
        dist += piece
        leg_t += dt
        leg_len += piece
        s = s1
        if traj is not None:
            traj.append((round(t + dt, 6), float(s[0]), float(s[1])))
        if float(np.hypot(*(s[:2] - goal))) <= GOAL_TOLERANCE:
            legs.append((leg_t, leg_len))
            leg_t = leg_len = 0.0
            goal_i = 1 - goal_i
    ms = np.array(times_ms)
    active = n["active_seen"] + n["active_unseen"]
    passive_n = n["passive_seen"] + n["passive_unseen"]
    rec = {
        "scheme": getattr(sch, "name", str(scheme)),
        "scenario": "crowd",
        "data": recording.source,
        "t_f": "inf" if math.isinf(t_f) else t_f,
        "notion": notion,
        "growth": growth,
        "max_radius": max_radius,
        "seed": int(seed),
        "start_time": round(t0, 6),
        "duration": round(steps * dt, 6),
        "steps": steps,
        "collisions": active + passive_n,
        "active_collisions": active,
        "passive_collisions": passive_n,
        "active_collisions_seen": n["active_seen"],
        "active_collisions_unseen": n["active_unseen"],
        "passive_collisions_seen": n["passive_seen"],
        "passive_collisions_unseen": n["passive_unseen"],
        "collisions_with_unseen": n["active_unseen"] + n["passive_unseen"],
        "collisions_admissible_no_violation": bug,
        "model_violations": violations,
        "goals_reached": len(legs),
        "time_per_goal": round(statistics.fmean(x for x, _ in legs), 6) if legs else None,
        "path_per_goal": round(statistics.fmean(y for _, y in legs), 6) if legs else None,
        "distance": round(dist, 6),
        "no_admissible_steps": no_adm,
        "min_distance": round(min_clear, 6) if math.isfinite(min_clear) else None,
        "people_mean": round(float(np.mean(people)), 3),
        "people_max": int(max(people)),
        "decision_ms_median": float(np.median(ms)),
        "decision_ms_p99": float(np.percentile(ms, 99)),
        "route": route,
        "route_ms_median": float(np.median(route_ms)) if route_ms else None,
    }
    assert list(rec) == CROWD_FIELDS
    return CrowdRun(rec, events, traj)


def run_crowd(data: str | os.PathLike | Recording, scheme: str | Callable, t_f: float, seed: int, **kw: Any) -> dict:
    """:func:`run_episode` on ``data`` - a :class:`Recording`, a shipped scene name (:data:`SCENES`) or the
    path of any obsmat file (loaded once per process) - returning :meth:`CrowdRun.record`. Keywords
    as :func:`run_episode` (``duration``, ``notion``, ``growth``, ``max_radius``, ``robot``, ``goals``,
    ``route``)."""
    if isinstance(data, Recording):
        rec = data
    elif isinstance(data, str) and data in SCENES:
        rec = load_scene(data)
    else:
        rec = _load_cached(os.fspath(data))
    return run_episode(rec, scheme, t_f, seed, **kw).record()
