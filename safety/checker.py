"""The fast ICS checker and Safe Control Kernel (docs/contract.md §4-6).

Meaning (the reference checker, :mod:`proofs.reference`, states it plainly):
a maneuver ``e`` from ``s`` is *certified* when its clearance lower bound
``c(e) > margin``, where ``c(e)`` is the least of

* **moving phase** ``[0, t_stop]`` sampled at ``h = dt / substeps``: on each
  sample interval ``[t_g, t_g+1]`` the centre distance ``d(t) = |p(t) - b_i(t)|`` is
  Lipschitz with ``L = max(|v(t_g)|, |v(t_g+1)|) + w_i`` (robot speed is convex on a
  constant-acceleration piece, so its endpoint maximum bounds it), hence

  .. math::  \\min_{[t_g, t_{g+1}]} d \\ge (d_g + d_{g+1} - L h) / 2 ,

  minus ``r_A + r_i``;
* **rest phase** ``[t_stop, inf)``: the exact distance from ``p_stop`` to the
  obstacle's trace ``{ b_i(t) : t >= t_stop }`` minus ``r_A + r_i``;
* **walls**: the exact extreme coordinates of the piecewise-quadratic path
  (period endpoints and the vertex of each parabola) against the workspace
  shrunk by ``r_A``.

``s`` is in ``ICS_E`` when no maneuver of E(s) is certified (docs/contract.md §4). The fast
engine integrates all maneuvers at once, culls obstacles that provably pass
every interval, and stops at the first chunk of maneuvers holding a certified
one (the hint, e.g. last period's witness tail, is tried first). It must agree
with the reference on every input (``tests/test_differential.py``).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any, Sequence, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _kernel
from . import _validate as V
from . import limits as LIM
from .errors import InvalidInputError
from .maneuvers import BrakingManeuvers, ManeuverPlan
from . import _bodies
from .model import HeadingModel
from .robot import PointMass
from .turning import TurningBrakes
from .world import Prediction, SampledPrediction, WorldModel, _motion, is_builtin

__all__ = ["ICSChecker", "Verdict", "DEFAULT_MARGIN", "DEFAULT_SUBSTEPS"]

#: Clearance a certificate must exceed, in metres: absorbs floating-point
#: rounding (~1e-13 m at 100 m coordinates; < 1e-7 m anywhere in the valid range,
#: :mod:`safety.limits`). It is also the least margin accepted (``limits.MIN_MARGIN``).
DEFAULT_MARGIN = LIM.MIN_MARGIN
#: Samples per control period for the Lipschitz bound (h = dt / substeps).
DEFAULT_SUBSTEPS = 4
#: No window boxes: a single compiled check culls with every sample (safety._kernel.cull_boxed pays
#: off only across the many checks of a scan or a batch, which build their own).
_NO_BOXES = np.empty((0, 5))


@dataclass(frozen=True)
class Verdict:
    """Result of an ICS check (:meth:`ICSChecker.check`; docs/contract.md §4-5).

    ``is_ics``: no maneuver of E(s) is certified (``s`` in ICS_E; an ICS or not,
    but never a false "safe"). ``witness``: a certified maneuver ``(j, k)`` when
    ``is_ics`` is False. ``clearance``: a certified lower bound, in metres, on
    the witness's clearance for all ``t >= 0`` (``-inf`` when ``is_ics``).
    ``evaluated``: how many maneuvers were examined.
    """

    is_ics: bool
    witness: tuple[int, int] | None
    clearance: float
    evaluated: int = 0


def _verdict(is_ics: bool, witness: tuple[int, int] | None, clearance: float, evaluated: int,
             _new=object.__new__) -> Verdict:
    """``Verdict(is_ics, witness, clearance, evaluated)``, the same object (fields, equality, hash),
    made without the frozen dataclass's ``__init__`` (four ``object.__setattr__`` calls, a third of
    a large batch's work after its compiled call)."""
    v = _new(Verdict)
    d = v.__dict__
    d["is_ics"] = is_ics
    d["witness"] = witness
    d["clearance"] = clearance
    d["evaluated"] = evaluated
    return v


@dataclass(frozen=True)
class _Frame:
    """Per-check data shared by all chunks: the sample grid and obstacle positions on it."""

    times: np.ndarray        # (G,) sample times of a path, from its start
    obs_pos: np.ndarray      # (N, G, 2) obstacle centres at model times t0 + times
    w: np.ndarray            # (N,) speed bounds plus growth: the Lipschitz constant of b_i and of r_i
    R: np.ndarray            # (N,) r_A + r_i
    pack: "_Pack | None"     # packed traces, or None to call each prediction
    t0: float                # model time of the path's start (a whole number of periods)
    rho: np.ndarray          # (N, G) growth of each radius at t0 + times: r_i(t) - r_i(0)
    R_rest: np.ndarray       # (N,) r_A + the largest radius ahead; -inf: the rest is not checked


def _boxes(a: np.ndarray, b: np.ndarray, offs: np.ndarray, has: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounding box of each obstacle's segments ``a[k] -> b[k]`` (its end points' extremes), for the
    obstacles ``has`` whose segments start at ``offs``."""
    if not has.any():
        return np.zeros((0, 2)), np.zeros((0, 2))
    o = offs[has]
    lo = np.minimum(np.minimum.reduceat(a, o, axis=0), np.minimum.reduceat(b, o, axis=0))
    hi = np.maximum(np.maximum.reduceat(a, o, axis=0), np.maximum.reduceat(b, o, axis=0))
    return lo, hi


@dataclass(frozen=True)
class _Pack:
    """Every obstacle's trace (segments and tail ray) in flat arrays, for vectorised rest distances."""

    ta: np.ndarray           # (S,) segment k is travelled during [ta, tb] (-inf, inf: always ahead)
    tb: np.ndarray
    a: np.ndarray            # (S, 2)
    b: np.ndarray
    starts: np.ndarray       # (K,) first segment of each obstacle that has segments
    counts: np.ndarray       # (K,) its number of segments
    owners: np.ndarray       # (K,) those obstacles
    box_lo: np.ndarray       # (K, 2) bounding box of its segments
    box_hi: np.ndarray
    ray_t: np.ndarray        # (N,)
    ray_o: np.ndarray        # (N, 2)
    ray_v: np.ndarray        # (N, 2)

    @staticmethod
    def build(world: WorldModel) -> "_Pack | None":
        motion = world._cache.get("motion")
        if motion is not None and len(motion[0]) and np.all(motion[0] <= 1):
            return _Pack._from_motion(motion)
        got = [o.trace_pieces() for o in world.obstacles]
        if not got or any(p is None for p in got):
            return None
        pieces = cast("list[tuple]", got)      # none is None (just checked)
        counts = np.array([len(p[0]) for p in pieces], dtype=int)
        offs = np.concatenate([[0], np.cumsum(counts)[:-1]])
        has = counts > 0
        a = np.concatenate([np.reshape(p[2], (-1, 2)) for p in pieces])
        b = np.concatenate([np.reshape(p[3], (-1, 2)) for p in pieces])
        lo, hi = _boxes(a, b, offs, has)
        return _Pack(np.concatenate([p[0] for p in pieces]).astype(float), np.concatenate([p[1] for p in pieces]).astype(float),
                     a, b, offs[has], counts[has], np.nonzero(has)[0], lo, hi,
                     np.array([p[4] for p in pieces], float), np.array([p[5] for p in pieces], float).reshape(-1, 2),
                     np.array([p[6] for p in pieces], float).reshape(-1, 2))

    @staticmethod
    def _from_motion(motion: tuple) -> "_Pack":
        """The same pack, for linear and sampled predictions only, from the model's flat motion
        arrays (:func:`safety.world._motion`), in one compiled pass (:func:`safety._kernel.pack_motion`):
        a sampled trace's segments are its consecutive knots, then the tail ray from the last knot; a
        linear one is a ray from ``t = 0``."""
        kind, first, count, xp, fx, fy, par = motion
        return _Pack(*_kernel.pack_motion(kind, first, count, xp, fx, fy, par))

    def rest_distances(self, points: np.ndarray, ts: np.ndarray, enough: np.ndarray) -> np.ndarray:
        """Distances (C, N) from ``points[c]`` to every trace after ``ts[c]`` (T2): exact, except
        that a value may be replaced by a lower bound that already exceeds ``enough[n]``."""
        o = self.ray_o[None] + self.ray_v[None] * np.maximum(0.0, ts[:, None] - self.ray_t[None])[..., None]
        q = points[:, None, :] - o
        sp = np.hypot(self.ray_v[:, 0], self.ray_v[:, 1])              # hypot: no underflow of |v|^2
        dirs = self.ray_v / np.where(sp > 0, sp, 1.0)[:, None]          # zero rows stay zero (static)
        sc = np.maximum(0.0, np.einsum("cni,ni->cn", q, dirs))
        q = q - sc[..., None] * dirs[None]
        d = np.hypot(q[..., 0], q[..., 1])
        if not len(self.owners):
            return d
        # broad phase: distance to each obstacle's segment bounding box
        gap = np.maximum(np.maximum(self.box_lo[None] - points[:, None, :], points[:, None, :] - self.box_hi[None]), 0.0)
        lb = np.hypot(gap[..., 0], gap[..., 1])                                     # (C, K)
        own = self.owners
        d[:, own] = np.minimum(d[:, own], np.where(lb > enough[own][None], lb, np.inf))
        pc, pk = np.nonzero(lb <= enough[own][None])
        if not len(pc):
            return d
        cnt = self.counts[pk]
        first = np.cumsum(cnt) - cnt
        seg = np.arange(int(cnt.sum())) - np.repeat(first, cnt) + np.repeat(self.starts[pk], cnt)
        row = np.repeat(pc, cnt)
        t = ts[row]
        ta, tb = self.ta[seg], self.tb[seg]
        live = tb > t
        clip = live & (ta < t) & np.isfinite(ta)
        span = np.where(clip, tb - ta, 1.0)
        f = np.where(clip, (t - np.where(clip, ta, 0.0)) / span, 0.0)
        a0, b0 = self.a[seg], self.b[seg]
        a = a0 + f[:, None] * (b0 - a0)
        ab = b0 - a
        ap = points[row] - a
        den = np.einsum("si,si->s", ab, ab)
        num = np.einsum("si,si->s", ap, ab)
        tt = np.clip(np.where(den > 0, num / np.where(den > 0, den, 1.0), 0.0), 0.0, 1.0)
        r = ap - tt[:, None] * ab
        ds = np.where(live, np.hypot(r[:, 0], r[:, 1]), np.inf)
        pair_min = np.minimum.reduceat(ds, first)
        np.minimum.at(d, (pc, own[pk]), pair_min)
        return d


class ICSChecker:
    """Fast ICS checker over the maneuver family ``maneuvers`` (docs/contract.md §4-6).

    ``substeps`` samples per period for the Lipschitz bound; ``margin`` [m] the
    clearance a certified maneuver must exceed (at least ``limits.MIN_MARGIN``, the rounding
    bound of the valid range times ten); ``chunk`` maneuvers per vectorised batch of the numpy
    engine; ``compiled`` (a bool) selects the compiled engine when the world packs.
    A state is in ICS_E when no maneuver of E(s) has a clearance bound ``c(e) > margin`` (module
    docstring; the paper's §II.C, ICS checking with braking maneuvers).

    ``notion``: ``"ics"`` (default) - a maneuver must be collision-free for all ``t >= 0``, rest
    forever included; ``"passive"`` - only while the robot moves, ``[0, t_stop]`` (Fraichard's
    passive motion safety, docs/contract.md §12.2: a collision can then only happen with the robot
    at rest). p-ICS_E ⊆ ICS_E: the passive notion certifies more states and promises less.
    Raises :class:`InvalidInputError` for any out-of-range parameter.
    """

    NOTIONS = ("ics", "passive")

    def __init__(self, robot: "PointMass | HeadingModel", maneuvers: "BrakingManeuvers | TurningBrakes | None" = None, *,
                 substeps: int = DEFAULT_SUBSTEPS, margin: float = DEFAULT_MARGIN, chunk: int = 16,
                 compiled: bool = True, notion: str = "ics"):
        if isinstance(robot, PointMass):
            maneuvers = BrakingManeuvers() if maneuvers is None else maneuvers
            if not isinstance(maneuvers, BrakingManeuvers):
                raise InvalidInputError("maneuvers", maneuvers, "a BrakingManeuvers (the point mass's family)")
        elif isinstance(robot, HeadingModel):
            maneuvers = TurningBrakes() if maneuvers is None else maneuvers
            if not isinstance(maneuvers, TurningBrakes):
                raise InvalidInputError("maneuvers", maneuvers, f"a TurningBrakes (the {robot.kind}'s family)")
        else:
            raise InvalidInputError("robot", robot, "a PointMass, Unicycle or Bicycle")
        #: True for a heading model (unicycle, car): the sampled engine of :mod:`safety._bodies`
        self.body = isinstance(robot, HeadingModel)
        #: the robot model (a PointMass, Unicycle or Bicycle) and its maneuver family (typed loosely: the
        #: engine dispatches on :attr:`body`)
        self.robot: Any = robot
        self.maneuvers: Any = maneuvers
        self.substeps = V.integer("substeps", substeps, minimum=1, maximum=LIM.MAX_SUBSTEPS)
        self.margin = V.real("margin", margin, minimum=LIM.MIN_MARGIN, maximum=LIM.MAX_RADIUS)
        self.chunk = V.integer("chunk", chunk, minimum=1, maximum=1 << 20)
        #: use the compiled engine (:mod:`safety._kernel`) in :meth:`check` when the world packs
        self.compiled = V.boolean("compiled", compiled)
        if not (isinstance(notion, str) and notion in self.NOTIONS):
            raise InvalidInputError("notion", notion, "'ics' or 'passive'")
        #: the safety notion: "ics" (collision-free forever) or "passive" (while moving)
        self.notion = notion
        self._max_at = int(LIM.MAX_TIME / robot.dt)
        self._orders: dict = {}
        #: where each maneuver last failed (obstacle, interval), read and written by the compiled
        #: engine as a probe hint; any content is sound (a probe only reports genuine failures)
        self._mem = np.full((len(maneuvers.maneuvers) if self.body else
                             maneuvers.directions * (maneuvers.swerve_steps + 1), 2), -1, dtype=np.int64)  # type: ignore[union-attr]

    # -- public ----------------------------------------------------------
    def check(self, state: ArrayLike, world: WorldModel, hint: tuple[int, int] | None = None, *,
              at_period: int = 0) -> Verdict:
        """Is ``state`` (``(x, y, vx, vy)``, m and m/s) in ICS_E under ``world``? A witness maneuver and
        its certified clearance [m] if not (docs/contract.md §4-5). ``hint``: a maneuver ``(j, k)``
        tried first (e.g. the tail of the last witness); it never changes the verdict.

        ``at_period``: ``state`` is reached ``at_period`` control periods after the model's time
        origin, i.e. at model time ``t0 = at_period dt``; the obstacles are taken from there on. This is
        ``check(state, world.shifted(at_period * dt))`` without re-basing the predictions (the next
        state of a decision is checked with ``at_period=1`` on the same model and its caches).

        Raises :class:`InvalidInputError` for a malformed or out-of-range state (also one whose
        maneuvers leave the valid range), a world that is not a :class:`WorldModel`, a hint outside
        the family, or a bad ``at_period``."""
        s = self.robot.state(state)
        _check_world(world)
        at = at_period if type(at_period) is int and 0 <= at_period <= self._max_at else \
            V.integer("at_period", at_period, minimum=0, maximum=self._max_at)
        if hint is not None:
            hint = self.maneuvers.validate(hint)
        self._in_range(s)
        self._needs_rest(world)
        if self.body:
            return self._check_body(s, world, hint, at)
        if self.compiled:
            v = self._check_compiled(s, world, hint, at=at)
            if v is not None:
                return v
        plan = self.maneuvers.plan(self.robot, s)
        order: list[int] = np.nonzero(plan.admitted)[0].tolist()
        if hint is not None:
            h = self.maneuvers.index(hint)
            if plan.admitted[h]:
                order.remove(h)
                order.insert(0, h)
        frame = self._frame(world, int(plan.n_periods.max()), at)
        # the rest phase first, for every maneuver at once (cheap, and decisive for many):
        # a maneuver whose rest clearance is <= margin cannot be certified
        idx_all = np.array(order, dtype=int)
        rest = self._rest(plan, idx_all, world, frame)
        return self._first_certified(plan, idx_all, rest, lambda idx: self._clearances(plan, idx, world, frame,
                                                                                       rest=False))

    def _first_certified(self, plan: ManeuverPlan, idx_all: np.ndarray, rest: np.ndarray, moving) -> Verdict:
        """The vectorised engines' search: the maneuvers ``idx_all`` (in order) whose rest clearance
        ``rest`` exceeds the margin, their moving-phase clearances ``moving(idx)`` a chunk at a time (one
        maneuver, then :attr:`chunk`, then the rest), the best of the first chunk holding a certified one."""
        keep = rest > self.margin
        survivors, rest_of = idx_all[keep], rest[keep]
        done = 0
        sizes = [1, self.chunk]
        while done < len(survivors):
            size = sizes.pop(0) if sizes else len(survivors)
            idx = survivors[done: done + size]
            clr = np.minimum(moving(idx), rest_of[done: done + size])
            done += len(idx)
            best = int(np.argmax(clr))
            if clr[best] > self.margin:
                return Verdict(False, (int(plan.ids[idx[best], 0]), int(plan.ids[idx[best], 1])), float(clr[best]),
                               done)
        return Verdict(True, None, float("-inf"), len(idx_all))

    def check_many(self, states: ArrayLike, world: WorldModel, batch: int = 1024,
                   at_period: int = 0, threads: int | None = None, warm: bool = True) -> list[Verdict]:
        """:meth:`check` for many states ``(C, 4)`` at once (the same verdicts; the witness may be
        another certified maneuver). Validated as :meth:`check` validates one state: every row finite
        and in range, an ``(C, 4)`` array of real numbers (``C = 0`` gives ``[]``); raises
        :class:`InvalidInputError` naming the bad row or argument. ``threads``: how many threads the
        compiled engine may use for a large batch (None: one per core this process may use; 1: the
        calling thread only); the results do not depend on it.

        The compiled engine (point mass) gives row ``c`` exactly what ``check(states[c], world,
        hint)`` gives, with ``hint`` the previous row's witness when ``warm`` (a log's consecutive
        states are neighbours: their witnesses mostly agree) - none for a row in ICS_E before it, for
        the first row of each block of :data:`WARM_BLOCK` rows (so threads can start there), for
        the row after one whose grid turned out too short (re-checked alone with its own hint; the
        period bound makes this unreachable in practice) and without ``warm``, whose rows are each
        checked as ``check(states[c], world)``."""
        from .maneuvers import integrate
        if isinstance(states, (list, tuple)) and len(states) == 0:
            return []
        if isinstance(states, np.ndarray) and states.ndim == 2 and states.shape[0] == 0 and states.shape[1] == 4:
            return []
        states = V.array("states", states, (None, 4))
        _check_world(world)
        batch = V.integer("batch", batch, minimum=1, maximum=1 << 20)
        at_period = V.integer("at_period", at_period, minimum=0, maximum=self._max_at)
        threads = _cores() if threads is None else V.integer("threads", threads, minimum=1, maximum=1024)
        if not self._rows_well_inside(states):   # some row near or past a limit: row by row, naming it
            for c in range(states.shape[0]):
                self._in_range(self.robot.state(states[c], f"states[{c}]"), f"states[{c}]")
        self._needs_rest(world)
        C = states.shape[0]
        if self.body:
            return [self._check_body(st, world, None, at_period) for st in states]
        if self.compiled:   # one compiled call for the batch (per thread), each state with early exit
            got = self._check_batch_compiled(states, world, at_period, threads, warm)
            if got is not None:
                return got
        fam = self.maneuvers
        ids = np.array(fam.maneuvers, dtype=int)
        K = ids.shape[0]
        u_sw = self.robot.a_max * fam._units[ids[:, 0]]  # type: ignore[attr-defined]
        plan = integrate(self.robot, np.repeat(states, K, axis=0), np.tile(u_sw, (C, 1)), np.tile(ids[:, 1], C),
                         np.tile(ids, (C, 1)))
        plan.admitted[np.tile(ids[:, 1] == 0, C)] = True
        frame = self._frame(world, int(plan.n_periods.max()), at_period)
        idx = np.nonzero(plan.admitted)[0]
        rest = self._rest(plan, idx, world, frame)
        keep = rest > self.margin
        surv, clr = idx[keep], rest[keep]
        for b0 in range(0, len(surv), batch):
            sl = slice(b0, b0 + batch)
            clr[sl] = np.minimum(clr[sl], self._clearances(plan, surv[sl], world, frame, rest=False))
        out = []
        owner = surv // K
        for c in range(C):
            mine = np.nonzero((owner == c) & (clr > self.margin))[0]
            if len(mine):
                j = mine[int(np.argmax(clr[mine]))]
                out.append(Verdict(False, (int(ids[surv[j] % K, 0]), int(ids[surv[j] % K, 1])), float(clr[j]), K))
            else:
                out.append(Verdict(True, None, float("-inf"), K))
        return out

    def _rows_well_inside(self, states: np.ndarray) -> bool:
        """True when every row of ``states`` (finite, validated) is inside the valid range with room
        to spare - positions and speeds (:meth:`PointMass.state`) and the maneuvers' periods and
        horizon (:meth:`_in_range`) below their limits by a relative 1e-9, far more than the rounding
        of the vectorised forms - so that the row-by-row validation would pass each; False sends
        the batch through it (which names the first bad row)."""
        robot, fam = self.robot, self.maneuvers
        tight = 1.0 - 1e-9
        if states.size and not float(np.abs(states[:, :2]).max()) <= LIM.MAX_COORDINATE * tight:
            return False
        if self.body:       # the heading models' own state rules (checked one state at a time anyway)
            return False
        speed = np.hypot(states[:, 2], states[:, 3])
        top = speed + fam.swerve_steps * robot.a_max * robot.dt  # type: ignore[union-attr]
        k = fam.swerve_steps  # type: ignore[union-attr]
        if not float(speed.max(initial=0.0)) <= LIM.MAX_SPEED * tight:
            return False
        if robot.v_max is None and not float(top.max(initial=0.0)) <= LIM.MAX_SPEED * tight:
            return False
        # _periods: k + ceil(top / (a dt)) + 2 (k the swerve steps), bounded from above
        P = k + float(top.max(initial=0.0)) / (robot.a_max * robot.dt) * (1.0 + 1e-9) + 3.0
        return P <= LIM.MAX_PERIODS * tight and P * robot.dt <= LIM.MAX_HORIZON * tight

    def _check_batch_compiled(self, states: np.ndarray, world: WorldModel, at: int,
                              threads: int = 1, warm: bool = True) -> list[Verdict] | None:
        """:meth:`_check_compiled` for every row of ``states`` in one compiled call - with the
        previous row's witness as the hint when ``warm`` (:meth:`check_many`'s rule), with none
        otherwise - (:func:`safety._kernel.check_batch`; with ``threads > 1`` and a large batch,
        slices of it starting at block boundaries on that many threads, each with its own copy of
        the probe memory - a hint only, so the results are those of one call): None when the world
        cannot be packed. A row whose grid turned out too short is checked alone, with its hint."""
        if states.shape[0] == 0:
            return []
        fam, robot = self.maneuvers, self.robot
        order = self._order(None)
        periods = self._periods_many(states)
        cw = self._compiled_world(world, int(periods.max()) + at, at)
        if cw is None:
            return None
        B, w, R, rho, Rr, has_ws, wsa, sti, trace = cw
        m = self.substeps
        vmax = -1.0 if robot.v_max is None else robot.v_max
        C = states.shape[0]
        idx = np.empty(C, np.int64)
        clr = np.empty(C)
        n = np.empty(C, np.int64)
        X = np.ascontiguousarray(states, float)
        Gs = periods * m + 1

        def run(lo: int, hi: int, mem: np.ndarray) -> None:
            _kernel.check_batch(X[lo:hi], Gs[lo:hi], robot.a_max, robot.dt, vmax,  # type: ignore[call-arg]
                                robot.radius, m, self.margin, fam._units, order, B, at * m, at * robot.dt, w, R, rho,  # type: ignore[attr-defined]
                                Rr, has_ws, wsa, sti, *trace, mem, lo, block, idx[lo:hi], clr[lo:hi], n[lo:hi])
        block = WARM_BLOCK if warm else 0
        _run_sliced(run, C, threads, self._mem, WARM_BLOCK)
        out: list[Verdict] = []
        ids = [(0, 0) if k == 0 else (j, k) for j, k in order.tolist()]
        for c, (i, cl, nc) in enumerate(zip(idx.tolist(), clr.tolist(), n.tolist())):
            if i == -2:     # pragma: no cover - the period bound is generous
                hint = out[-1].witness if block and c % block and out and not out[-1].is_ics else None
                v = self._check_compiled(states[c], world, hint, at=at)
                if v is None:
                    return None
                out.append(v)
            elif i < 0:
                out.append(_verdict(True, None, -math.inf, nc))
            else:
                out.append(_verdict(False, ids[i], cl, nc))
        return out

    def _periods_many(self, states: np.ndarray) -> np.ndarray:
        """:meth:`_periods` of each row's speed (point mass), as one array: vectorised, and row by
        row (``math.hypot``, exactly :meth:`_periods`) where the quotient under the ceiling is within
        1e-6 of an integer, where ``np.hypot``'s last bit could change it."""
        fam, a, dt = self.maneuvers, self.robot.a_max, self.robot.dt
        k = fam.swerve_steps  # type: ignore[union-attr]
        q = (np.hypot(states[:, 2], states[:, 3]) + a * dt * k) / (a * dt)
        P = k + np.ceil(q).astype(np.int64) + 2
        for c in np.nonzero(np.abs(q - np.round(q)) < 1e-6)[0].tolist():
            P[c] = self._periods(math.hypot(float(states[c, 2]), float(states[c, 3])))
        return P

    def _compiled_world(self, world: WorldModel, periods: int, at: int = 0) -> tuple | None:
        """What the compiled engine needs of ``world`` with a grid of at least ``periods`` periods:
        ``(B, w, R, rho, R_rest, has_ws, ws, st, trace data)`` (cached per model; ``w`` the speed bounds
        plus growth rates from model time ``at dt`` on, ``rho`` the radii's growth on the grid, ``R_rest``
        what the rest phase must clear, ``st`` the static polygons' index,
        :attr:`safety.static.StaticIndex.arrays`), or None when it cannot be packed."""
        key = ("compiled", self.robot.dt, self.substeps, self.robot.radius, at, self.notion)
        got = world._cache.get(key)
        if got is not None and got[0] >= periods:       # the hot path: nothing to prepare
            return got[1]
        self._prepare_fresh(world, periods)
        c = world._cache
        grid = c.get(("grid", self.robot.dt, self.substeps))
        kd = c.get("kernel")
        if kd is not None and grid is not None and grid[0] >= periods:
            # prepared (by _prepare_fresh, or before): the frame's w, R and R_rest from the cache
            return self._compiled_out(world, key, at, grid, grid[3], self.robot.radius + grid[4],
                                      self._rest_radii(world), kd)
        frame = self._frame(world, periods)
        pack = frame.pack
        if pack is None and world.obstacles:
            return None
        if kd is None:
            N = len(world.obstacles)
            if N:
                assert pack is not None                  # obstacles and no pack returned above
                sp = np.hypot(pack.ray_v[:, 0], pack.ray_v[:, 1])
                ray_dir = pack.ray_v / np.where(sp > 0, sp, 1.0)[:, None]
                first = np.zeros(N, np.int64)
                count = np.zeros(N, np.int64)
                lo = np.zeros((N, 2))
                hi = np.zeros((N, 2))
                first[pack.owners], count[pack.owners] = pack.starts, pack.counts
                lo[pack.owners], hi[pack.owners] = pack.box_lo, pack.box_hi
                trace = (pack.ray_t, pack.ray_o, pack.ray_v, ray_dir, first, count, lo, hi,
                         pack.ta, pack.tb, pack.a, pack.b, *_kernel.chunk_boxes(first, count, pack.a, pack.b))
            else:
                z2 = np.zeros((0, 2))
                zi = np.zeros(0, np.int64)
                trace = (np.zeros(0), z2, z2, z2, zi, zi, z2, z2, np.zeros(0), np.zeros(0), z2, z2, zi, z2, z2)
            kd = self._kernel_data(world, trace)
            world._cache["kernel"] = kd
        grid = world._cache[("grid", self.robot.dt, self.substeps)]
        return self._compiled_out(world, key, at, grid, frame.w, frame.R, frame.R_rest, kd)

    def _compiled_out(self, world: WorldModel, key: tuple, at: int, grid: tuple, w: np.ndarray, R: np.ndarray,
                      R_rest: np.ndarray, kd: tuple) -> tuple:
        """:meth:`_compiled_world`'s tuple from the model's grid, its speed bounds ``w`` from 0 (those
        from ``at dt`` on when ``at``), radii ``R`` and rest radii, and the kernel data; cached as ``key``."""
        out = (grid[2], _speeds_from(world, at * self.robot.dt) if at else w, R, grid[5], R_rest) + kd
        world._cache[key] = (grid[0], out)
        return out

    def _prepare_fresh(self, world: WorldModel, periods: int) -> None:
        """A fresh model of built-in predictions (linear, sampled, periodic): what :meth:`_frame` and
        :meth:`_compiled_world` would compute for it - the grid of at least ``periods`` periods, the
        packed traces, the growth rates, the kernel's trace data and the speed bounds from ``dt`` on -
        in one compiled pass (:func:`safety._kernel.prepare_world`, the same arithmetic, bit for bit)
        and put in the model's cache, where they then find it. Any other model (a user-defined kind,
        or something cached already) is left to them."""
        c = world._cache
        dt, m = self.robot.dt, self.substeps
        if ("grid", dt, m) in c or "pack" in c or "kernel" in c or not world.obstacles:
            return
        rows: list[tuple] = []
        if "motion" not in c:
            c["motion"] = _motion(world, rows)
        motion = c["motion"]
        if motion is None:
            return
        if not rows:                         # the motion was cached already: the scalars alone
            _motion(world, rows)
        assert len(rows) == len(world.obstacles)   # the built-in kinds, each with its scalars
        # as _frame makes a fresh grid: two periods to spare, so that what a check prepares also serves
        # the admissibility tests that follow (their next states, one period on and up to a_max dt
        # faster, need at most two more) instead of growing the grid at once
        P = max(periods + 2, 32)
        # ignore: mypy cannot match ``*motion`` followed by more arguments (as in _check_compiled)
        t, pos, w, rho, rad, g, Rr, pk, trace, w1 = _kernel.prepare_world(  # type: ignore[call-arg]
            P, dt, m, *motion, np.fromiter(itertools.chain.from_iterable(rows), float, 6 * len(rows)).reshape(-1, 6),
            1 * dt, self.robot.radius, self.notion == "passive")
        c.setdefault(("rest radii", self.robot.radius, self.notion), Rr)   # as _rest_radii
        c[("grid", dt, m)] = (P, t, pos, w, rad, rho)
        ray_t, ray_o, ray_v, _, _, _, _, _, ta, tb, a, b = trace[:12]
        c["pack"] = _Pack(ta, tb, a, b, *pk, ray_t, ray_o, ray_v)  # type: ignore[call-arg]  # (mypy cannot count *pk)
        c.setdefault("growth", g)
        c.setdefault(("w", 1 * dt), w1)
        c["kernel"] = self._kernel_data(world, trace)

    @staticmethod
    def _kernel_data(world: WorldModel, trace: tuple) -> tuple:
        """``(has_ws, ws, static index arrays, trace)``: the model's part of the compiled engine's
        arguments beside the grid."""
        ws = world.workspace
        wsa = np.array([ws.xmin, ws.ymin, ws.xmax, ws.ymax]) if ws is not None else np.zeros(4)
        from .static import EMPTY_INDEX, static_index
        sti = static_index(world.statics, world._cache) if world.statics else EMPTY_INDEX
        return (ws is not None, wsa, sti.arrays, trace)

    def _in_range(self, s: np.ndarray, field: str = "state") -> None:
        """Refuse a state whose maneuvers leave the valid range (:mod:`safety.limits`): more than
        ``MAX_PERIODS`` periods or ``MAX_HORIZON`` seconds, or (uncapped) faster than ``MAX_SPEED``."""
        robot, fam = self.robot, self.maneuvers
        if self.body:
            P = self._periods(float(s[3]))
            if not (P <= LIM.MAX_PERIODS and P * robot.dt <= LIM.MAX_HORIZON):
                raise InvalidInputError(field, s.tolist(), f"a state whose maneuvers take at most {LIM.MAX_PERIODS} "
                                        f"periods and {LIM.MAX_HORIZON:g} s (they may take {P} periods of {robot.dt:g} "
                                        "s: v / (a_max dt) too large; the valid range, docs/choices.md \"Limits\")")
            return
        speed = math.hypot(float(s[2]), float(s[3]))
        top = speed + fam.swerve_steps * robot.a_max * robot.dt
        if robot.v_max is None and not top <= LIM.MAX_SPEED:
            raise InvalidInputError(field, s.tolist(), f"a state whose swerves stay below {LIM.MAX_SPEED:g} m/s "
                                    f"(they reach {top:.6g} m/s: the valid range, docs/choices.md \"Limits\")")
        P = self._periods(speed)
        if not (P <= LIM.MAX_PERIODS and P * robot.dt <= LIM.MAX_HORIZON):
            raise InvalidInputError(field, s.tolist(), f"a state whose maneuvers take at most {LIM.MAX_PERIODS} periods "
                                    f"and {LIM.MAX_HORIZON:g} s (they may take {P} periods of {robot.dt:g} s: speed "
                                    "/ (a_max dt) too large; the valid range, docs/choices.md \"Limits\")")

    def _periods(self, speed: float) -> int:
        """Periods any maneuver of E(s) may need from a state of ``speed``: k swerves, then the
        brake from at most ``speed + k a dt`` (+2 for rounding)."""
        fam, a, dt = self.maneuvers, self.robot.a_max, self.robot.dt
        if self.body:       # k cruise periods at constant speed, then the brake
            return fam.cruise_steps + math.ceil(speed / (a * dt)) + 2  # type: ignore[union-attr]
        return fam.swerve_steps + math.ceil((speed + a * dt * fam.swerve_steps) / (a * dt)) + 2

    def _order(self, hint) -> np.ndarray:
        got = self._orders.get(hint) if hint is None or type(hint) is tuple else None
        if got is not None:
            return got
        fam = self.maneuvers
        h = None if hint is None else fam.validate(hint)
        order = self._orders.get(h)
        if order is None:
            ids = fam.maneuvers
            order = np.array(ids if h is None else [h] + [m for m in ids if m != h], dtype=np.int64)
            self._orders[h] = order
        return order

    def _check_compiled(self, s: np.ndarray, world: WorldModel, hint, latest: bool = False, at: int = 0):
        """The compiled engine (:mod:`safety._kernel`); None when the world cannot be packed.
        With ``latest``: the latest first-failure time over E(s) (``inf`` if certified) instead of a Verdict."""
        fam, robot = self.maneuvers, self.robot
        order = self._order(hint)
        periods = self._periods(math.hypot(float(s[2]), float(s[3])))
        cw = self._compiled_world(world, periods + at, at)
        if cw is None:
            return None
        B, w, R, rho, Rr, has_ws, wsa, sti, trace = cw
        m = self.substeps
        vmax = -1.0 if robot.v_max is None else robot.v_max
        # ignores: ``_units`` is set in __post_init__; mypy cannot match ``*trace`` (15 arrays) followed
        # by more positional arguments against the compiled function's signature
        # a writable copy: the same array type as the next states first_admissible checks, so the
        # kernel is compiled once, not once per type (first call: docs/choices.md)
        idx, clr, n, late = _kernel.check_kernel(np.array(s), robot.a_max, robot.dt, vmax, robot.radius, m, self.margin, fam._units,  # type: ignore[attr-defined, call-arg]
                                         order, B, at * m, periods * m + 1, at * robot.dt, w, R, rho, Rr, has_ws, wsa, sti, *trace,
                                         self._mem, _NO_BOXES, latest)
        if idx == -2:  # pragma: no cover - the period bound above is generous
            return None
        if latest:
            return float(late)
        if idx < 0:
            return Verdict(True, None, float("-inf"), int(n))
        j, k = int(order[idx, 0]), int(order[idx, 1])
        return Verdict(False, (0, 0) if k == 0 else (j, k), float(clr), int(n))

    def first_admissible(self, state: NDArray[np.float64], controls: NDArray[np.float64], world: WorldModel,
                         hint: tuple[int, int] | None = None, scores: NDArray[np.float64] | None = None,
                         ) -> tuple[int, Verdict | None, float, int] | None:
        """The first of ``controls`` ``(C, 2)`` [m/s^2] (in order) that is admissible from ``state``
        (ICS-AVOID's test, docs/contract.md §7; paper §II.C): next speed
        ``<= v_max``, transition certified (:meth:`transition_clearance`), next state outside ICS_E
        at model time ``dt`` (:meth:`check` with ``at_period=1``; ``hint`` tried first). One compiled
        call for the whole scan. Returns ``(index, verdict of the next state, transition clearance,
        next states checked)`` - index -1 when none is admissible (the verdict then None) -, or None
        when the compiled engine cannot take ``world`` or is off. No validation (a hot path of the
        schemes): ``state`` a validated (4,) float array, ``controls`` within ``a_max``.

        ``scores``: NaN where wanted; when none is admissible those entries hold the value
        :meth:`latest_collision` ranks by (computed during the scan, no second pass)."""
        if not self.compiled:
            return None
        if self.body:
            return self._body_first_admissible(state, controls, world, hint)
        self._in_range(state)
        robot = self.robot
        controls = np.ascontiguousarray(controls, float)
        # next speeds hypot(v + u dt) against v_max (1 + 1e-9), the fastest usable one (compiled)
        usable, top, fastest = _kernel.next_speeds_usable(state, controls, robot.dt,
                                                          np.inf if robot.v_max is None else robot.v_max * (1 + 1e-9))
        if fastest < 0:
            self._needs_rest(world)
            return -1, None, float("-inf"), 0
        periods = self._periods(top)
        if not (periods <= LIM.MAX_PERIODS and periods * robot.dt <= LIM.MAX_HORIZON):
            self._in_range(state + np.array([0.0, 0.0, *(controls[fastest] * robot.dt)]))
        cw = self._compiled_world(world, periods + 1)
        self._needs_rest(world)            # after the preparation, which reads the rest radii in its pass
        if cw is None:
            return None
        B, w, R, rho, Rr, has_ws, wsa, sti, trace = cw
        still = np.full(controls.shape[0], -np.inf)
        if state[2] == 0.0 and state[3] == 0.0:
            rest = np.all(controls == 0.0, axis=1)
            if rest.any():      # the grid's first column is every centre at t = 0 (a broad phase)
                still[rest] = self._still(state, world, (B[:, 0], w, Rr) if self.notion == "ics" else None)
        w1 = _speeds_from(world, robot.dt)
        order = self._order(hint)
        m = self.substeps
        vmax = -1.0 if robot.v_max is None else robot.v_max
        want = np.zeros(controls.shape[0], bool) if scores is None else np.isnan(scores)
        out = np.full(controls.shape[0], np.nan) if scores is None else scores
        c, oi, clr, tc, n = _kernel.first_admissible(np.asarray(state, float), controls, still, usable,
                                             want, out, robot.a_max, robot.dt, vmax, robot.radius, m, self.margin,
                                             self.maneuvers._units, order, B, periods * m + 1, w, w1, R, rho, Rr,  # type: ignore[attr-defined]
                                             has_ws, wsa, sti, *trace)
        if c == -2:  # pragma: no cover - the period bound is generous
            return None
        if c < 0:
            return -1, None, float("-inf"), int(n)
        j, k = int(order[oi, 0]), int(order[oi, 1])
        return int(c), Verdict(False, (0, 0) if k == 0 else (j, k), float(clr), int(oi) + 1), float(tc), int(n)

    def maneuver_clearance(self, state: ArrayLike, maneuver: tuple[int, int], world: WorldModel) -> float:
        """The clearance lower bound ``c(e)`` [m] of one maneuver ``e(j, k)`` from ``state`` over all
        ``t >= 0`` (module docstring; ``-inf`` if ``e`` is not in E(s)). Raises
        :class:`InvalidInputError` for a bad state, maneuver or world."""
        s = self.robot.state(state)
        _check_world(world)
        self._in_range(s)
        self._needs_rest(world)
        i = self.maneuvers.index(maneuver)
        plan = self.maneuvers.plan(self.robot, s)
        if not plan.admitted[i]:
            return float("-inf")
        frame = self._frame(world, int(plan.n_periods[i]))
        if self.body:
            return float(_bodies.clearances(self, plan, np.array([i]), world, frame)[0])
        return float(self._clearances(plan, np.array([i]), world, frame)[0])

    def transition_clearance(self, state: ArrayLike, control: ArrayLike, world: WorldModel) -> float:
        """Clearance lower bound [m] of one period under ``control`` [m/s^2] (the moving-phase bound on
        ``[0, dt]``; for a robot at rest that stays at rest, at least the exact clearance of the window).
        Raises :class:`InvalidInputError` for a bad state, control or world, or ``|control| > a_max``."""
        s = self.robot.state(state)
        u = self.robot.control(control)
        _check_world(world)
        if not self.robot.control_ok(u):
            raise InvalidInputError("control", u.tolist(), "a control within the robot's bounds (a_max"
                                    + ("" if not self.body else ", and c_max for the second control") + ")")
        return float(self.transitions_clearance(s, u[None, :], world)[0])

    def transitions_clearance(self, state: NDArray[np.float64], controls: NDArray[np.float64],
                              world: WorldModel) -> NDArray[np.float64]:
        """:meth:`transition_clearance` [m] for many controls ``(C, 2)`` at once, shape (C,) (no
        validation)."""
        from .robot import zoh_step
        C = controls.shape[0]
        if self.body:
            return self._body_transitions(state, controls, world)
        p0 = np.tile(state[:2], (C, 1))
        v0 = np.tile(state[2:], (C, 1))
        p1, v1 = zoh_step(p0, v0, controls, self.robot.dt)
        starts = np.stack([np.hstack([p0, v0]), np.hstack([p1, v1])])
        frame = self._frame(world, 1)
        plan = ManeuverPlan(ids=np.zeros((C, 2), int), starts=starts, controls=controls[None], n_periods=np.ones(C, int),
                            admitted=np.ones(C, bool), stops=p1)
        clr = self._clearances(plan, np.arange(C), world, frame, rest=False)
        still = (state[2] == 0.0 and state[3] == 0.0) & np.all(controls == 0.0, axis=1)
        if still.any():
            # a robot at rest that stays at rest: the exact distance to each obstacle's path during
            # [0, dt] (T2 on a window), which is never below the rest clearance of the brake (T6)
            clr = np.where(still, np.maximum(clr, self._still(state, world)), clr)
        return clr

    def _still(self, state: NDArray[np.float64], world: WorldModel, near: tuple | None = None) -> float:
        """The transition clearance of a robot at rest that stays at rest for a period: the exact
        window clearance (:func:`stationary_clearance`, with the broad phase ``near`` when given); under
        the passive notion only the walls' (the robot does not move, so no collision with an obstacle
        during it is the robot's, but it must be inside the workspace, docs/contract.md §12.2)."""
        if self.notion == "passive":
            return wall_clearance(self.robot.radius, state[:2], world)
        return stationary_clearance(self.robot, state[:2], world, self.robot.dt, near)

    def plan_clearances(self, plan: ManeuverPlan, world: WorldModel, rest: bool = True) -> NDArray[np.float64]:
        """Clearance lower bounds [m] of every row of ``plan`` (no early exit), shape (M,); ``rest=False``
        drops the rest phase, i.e. truncates the look-ahead at each row's stop (TVDW's ``t_B``,
        docs/contract.md §7). Raises :class:`InvalidInputError` if ``world`` is not a WorldModel."""
        _check_world(world)
        n = plan.n_periods.shape[0]
        frame = self._frame(world, int(plan.n_periods.max()) if n else 0)
        if self.body:
            return _bodies.clearances(self, plan, np.arange(n), world, frame, rest_phase=rest)
        return self._clearances(plan, np.arange(n), world, frame, rest=rest)

    def failure_times(self, plan: ManeuverPlan, world: WorldModel, rest: bool = True,
                      chunk: int = 256) -> NDArray[np.float64]:
        """For each row of ``plan``, the earliest model time [s] at which its certified bound fails
        (``<= margin``): the start of the first failing sample interval or wall period, or the stop
        time if only the rest phase fails; ``inf`` if the row is certified. Used by the schemes'
        best-effort fallbacks ("the candidate whose first collision comes latest", docs/contract.md §7);
        not a hot path. Raises :class:`InvalidInputError` if ``world`` is not a WorldModel."""
        _check_world(world)
        M = plan.n_periods.shape[0]
        if self.body:
            return _bodies.failure_times(self, plan, world, self._frame(world, int(plan.n_periods.max()) if M else 0),
                                         rest_phase=rest)
        out = np.full(M, np.inf)
        m, dt = self.substeps, self.robot.dt
        h = dt / m
        frame = self._frame(world, int(plan.n_periods.max()) if M else 0)
        for c0 in range(0, M, chunk):
            idx = np.arange(c0, min(M, c0 + chunk))
            n = plan.n_periods[idx]
            P = int(n.max())
            t_fail = np.full(len(idx), np.inf)
            if P > 0:
                G = P * m + 1
                st, u = plan.starts[:P, idx], plan.controls[:P, idx]
                tau = np.arange(m) * h
                pos = (st[:, :, None, :2] + st[:, :, None, 2:] * tau[None, None, :, None]
                       + 0.5 * u[:, :, None, :] * (tau * tau)[None, None, :, None])
                vel = st[:, :, None, 2:] + u[:, :, None, :] * tau[None, None, :, None]
                C = len(idx)
                pos = np.concatenate([pos.transpose(1, 0, 2, 3).reshape(C, P * m, 2), plan.starts[P, idx][:, None, :2]], 1)
                vel = np.concatenate([vel.transpose(1, 0, 2, 3).reshape(C, P * m, 2), plan.starts[P, idx][:, None, 2:]], 1)
                speed = np.hypot(vel[..., 0], vel[..., 1])
                live = np.arange(G - 1)[None, :] < (n * m)[:, None]
                lspeed = np.maximum(speed[:, :-1], speed[:, 1:])
                times = frame.times[:G]
                for i in range(frame.obs_pos.shape[0]):
                    B = frame.obs_pos[i, :G]
                    d = np.hypot(pos[..., 0] - B[None, :, 0], pos[..., 1] - B[None, :, 1]) - frame.rho[i, :G]
                    bound = 0.5 * (d[:, :-1] + d[:, 1:] - (lspeed + frame.w[i]) * h) - frame.R[i]
                    bad = live & (bound <= self.margin)
                    first = np.where(bad.any(axis=1), times[np.argmax(bad, axis=1)], np.inf)
                    t_fail = np.minimum(t_fail, first)
                if world.statics:                               # static polygons, interval by interval
                    b = static_bounds(world.statics, pos, lspeed, live, h, self.robot.radius, world._cache, self.margin)
                    bad = live & (b <= self.margin)
                    t_fail = np.minimum(t_fail, np.where(bad.any(axis=1), times[np.argmax(bad, axis=1)], np.inf))
                # walls, period by period
                if world.workspace is not None:
                    for p in range(P):
                        sub = ManeuverPlan(plan.ids[idx], plan.starts[p: p + 2, idx], plan.controls[p: p + 1, idx],
                                           np.ones(len(idx), int), plan.admitted[idx], plan.starts[p + 1, idx, :2])
                        bad = (self._walls(sub, np.arange(len(idx)), world) <= self.margin) & (n > p)
                        t_fail = np.where(bad, np.minimum(t_fail, p * dt), t_fail)
            else:
                bad = np.zeros(len(idx), bool)
                if world.workspace is not None:
                    bad |= self._walls(plan, idx, world) <= self.margin
                if world.statics:
                    bad |= static_rest(world.statics, plan.stops[idx], self.robot.radius, world._cache,
                                       self.margin) <= self.margin
                t_fail = np.where(bad, 0.0, t_fail)
            if rest:
                r = self._rest(plan, idx, world, frame)
                t_fail = np.where(np.isinf(t_fail) & (r <= self.margin), n * dt, t_fail)
            out[idx] = t_fail
        return out

    def latest_collision(self, state: NDArray[np.float64], controls: NDArray[np.float64], world: WorldModel,
                         scores: NDArray[np.float64] | None = None) -> int:
        """Index of the control whose first predicted collision comes latest (a best effort when
        nothing is admissible): the first failing time of its transition if that fails, else ``dt``
        plus the latest first-failure time over the maneuvers of E(s'); ties go to the larger
        transition clearance, then to the earlier control. ``scores``: those values, when a scan
        (:meth:`first_admissible`) has already computed them. The schemes' fallback
        (docs/contract.md §7); no validation."""
        from .maneuvers import integrate
        robot, fam = self.robot, self.maneuvers
        if self.body:
            return self._body_latest(state, controls, world)
        if scores is not None and not np.isnan(scores).any():
            clr = self.transitions_clearance(state, controls, world)
            return int(np.lexsort((np.arange(controls.shape[0]), -clr, -scores))[0])
        ids = np.array(fam.maneuvers, dtype=int)
        u_sw = robot.a_max * fam._units[ids[:, 0]]  # type: ignore[attr-defined]
        C = controls.shape[0]
        one = integrate(robot, state, controls, np.ones(C, dtype=int))
        first = ManeuverPlan(one.ids, one.starts[:2], one.controls[:1], np.minimum(one.n_periods, 1),
                             one.admitted, one.starts[1, :, :2].copy())
        t_tr = self.failure_times(first, world, rest=False)
        states1 = np.array([robot.step(state, u) for u in controls])
        late = None
        if self.compiled:
            got = [self._check_compiled(st, world, None, latest=True, at=1) for st in states1]
            if all(g is not None for g in got):
                late = np.array(got, float)
        if late is None:
            w1 = world.shifted(robot.dt)
            rows = integrate(robot, np.repeat(states1, len(ids), axis=0), np.tile(u_sw, (C, 1)), np.tile(ids[:, 1], C))
            ok = rows.admitted | np.tile(ids[:, 1] == 0, C)
            late = np.where(ok, self.failure_times(rows, w1), -np.inf).reshape(C, -1).max(axis=1)
        score = np.where(np.isinf(t_tr), robot.dt + late, t_tr)
        clr = self.transitions_clearance(state, controls, world)
        return int(np.lexsort((np.arange(C), -clr, -score))[0])

    def kernel(self, state: ArrayLike) -> NDArray[np.float64]:
        """``Kernel(s)``: first controls [m/s^2] of all maneuvers in E(s), shape (n, 2) (docs/contract.md §6;
        :meth:`BrakingManeuvers.kernel`). Raises :class:`InvalidInputError` for a bad state."""
        return self.maneuvers.kernel(self.robot, state)

    # -- the engine of the heading models (unicycle, car): safety/_bodies.py ------------------
    def _check_body(self, s: np.ndarray, world: WorldModel, hint, at: int) -> Verdict:
        """:meth:`check` for a heading model: every maneuver integrated by the model's step, the rest
        phase first for all, then the moving phase chunk by chunk (hint first), early exit."""
        fam = self.maneuvers
        if self.compiled:
            got = self._check_body_compiled(s, world, hint, at)
            if got is not None:
                return got
        plan = fam.plan(self.robot, s)
        order = list(range(len(fam.maneuvers)))
        if hint is not None:
            h = fam.index(hint)
            order.remove(h)
            order.insert(0, h)
        frame = self._frame(world, int(plan.n_periods.max()), at)
        idx_all = np.array(order, dtype=int)
        eps = np.array([(int(plan.n_periods[i]) + 1) * self.robot.error_per_period(float(plan.starts[:, i, 3].max()))  # type: ignore[union-attr]
                        for i in idx_all]) if self.robot.error_per_period(1.0) else np.zeros(len(idx_all))  # type: ignore[union-attr]
        rest = _bodies.rest(self, plan, idx_all, _bodies.stops(self, plan, idx_all), world, frame,
                            float(eps.max(initial=0.0))) - eps
        return self._first_certified(plan, idx_all, rest, lambda idx: _bodies.clearances(
            self, plan, idx, world, frame, rest_phase=False))

    def _body_order(self, hint) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(maneuvers, their turn indices j, their cruise steps k, the turn rates c_j) in the family's
        order, ``hint`` first (cached)."""
        got = self._orders.get(("body", hint))
        if got is None:
            fam = self.maneuvers
            ids = list(fam.maneuvers)
            if hint is not None:
                ids.remove(hint)
                ids.insert(0, hint)
            arr = np.array(ids, dtype=np.int64)
            got = (arr, np.ascontiguousarray(arr[:, 0]), np.ascontiguousarray(arr[:, 1]),
                   np.ascontiguousarray(fam.rates(self.robot), dtype=float))
            self._orders[("body", hint)] = got
        return got

    def _check_body_compiled(self, s: np.ndarray, world: WorldModel, hint, at: int, latest: bool = False):
        """The compiled engine of the heading models (:mod:`safety._bodies_kernel`); None when the world
        cannot be packed. With ``latest``: the latest first-failure time over E(s) (``inf`` if certified)."""
        from . import _bodies_kernel as BK
        robot = self.robot
        periods = self._periods(float(s[3]))
        cw = self._compiled_world(world, periods + at, at)
        if cw is None:
            return None
        B, w, R, rho, Rr, has_ws, wsa, sti, trace = cw
        ids, js, ks, turn_rates = self._body_order(hint)
        m = self.substeps
        L = float(getattr(robot, "wheelbase", 1.0))
        offs = np.asarray(robot.offsets, float)  # type: ignore[union-attr]
        eps_pp = robot.error_per_period(float(s[3]))  # type: ignore[union-attr]
        idx, clr, n, late = BK.body_check(BK.MODEL_IDS[robot.kind], L, offs, robot.radius, robot.a_max, robot.dt, m,  # type: ignore[union-attr]
                                          self.margin, np.asarray(s, float), js, turn_rates, ks, B, at * m, B.shape[1] - at * m,
                                          at * robot.dt, w, R, rho, Rr, has_ws, wsa, sti, eps_pp, latest, *trace)
        if idx == -2:  # pragma: no cover - the buffers are sized by the same period bound
            return None
        if latest:
            return float(late)
        if idx < 0:
            return Verdict(True, None, float("-inf"), int(n))
        return Verdict(False, (int(ids[idx, 0]), int(ids[idx, 1])), float(clr), int(n))

    def _body_first_admissible(self, state: np.ndarray, controls: np.ndarray, world: WorldModel, hint):
        """:meth:`first_admissible` for a unicycle or car, compiled (:func:`safety._bodies_kernel.body_first_admissible`)."""
        from . import _bodies_kernel as BK
        self._needs_rest(world)
        self._in_range(state)
        robot = self.robot
        v1 = np.maximum(state[3] + controls[:, 0] * robot.dt, 0.0)
        periods = self._periods(float(max(state[3], v1.max())))
        if not (periods <= LIM.MAX_PERIODS and periods * robot.dt <= LIM.MAX_HORIZON):
            self._in_range(np.array([state[0], state[1], state[2], float(v1.max())]))
        cw = self._compiled_world(world, periods + 1)
        if cw is None:
            return None
        B, w, R, rho, Rr, has_ws, wsa, sti, trace = cw
        still = np.full(controls.shape[0], -np.inf)
        if float(state[3]) == 0.0:
            rest = controls[:, 0] <= 0.0
            if rest.any():
                still[rest] = self._body_transitions(state, controls[rest][:1], world)[0]
        ids, js, ks, turn_rates = self._body_order(hint)
        vcap = robot.v_max * (1.0 + 1e-9)
        eps_pp = robot.error_per_period(float(max(state[3], v1.max())))
        c, oi, clr, tc, n = BK.body_first_admissible(
            BK.MODEL_IDS[robot.kind], float(getattr(robot, "wheelbase", 1.0)), np.asarray(robot.offsets, float),
            robot.radius, robot.a_max, robot.dt, vcap, self.substeps, self.margin, np.asarray(state, float),
            np.ascontiguousarray(controls, float), still, js, turn_rates, ks, B, B.shape[1], w, _speeds_from(world, robot.dt),
            R, rho, Rr, has_ws, wsa, sti, eps_pp, *trace)
        if c == -2:  # pragma: no cover - buffers sized by the same bound
            return None
        if c < 0:
            return -1, None, float("-inf"), int(n)
        return int(c), Verdict(False, (int(ids[oi, 0]), int(ids[oi, 1])), float(clr), int(oi) + 1), float(tc), int(n)

    def _body_transitions(self, state: np.ndarray, controls: np.ndarray, world: WorldModel) -> np.ndarray:
        """Transition clearances of a heading model: one period of each control (the moving-phase
        bound); a robot at rest that stays at rest (``v = 0``, ``a <= 0``: no disk moves) gets at
        least the exact window clearance of each disk."""
        C = controls.shape[0]
        robot = self.robot
        st = np.broadcast_to(np.asarray(state, float), (C, 4))
        nxt = robot.step_rows(np.ascontiguousarray(st), controls)  # type: ignore[union-attr]
        plan = ManeuverPlan(ids=np.zeros((C, 2), int), starts=np.stack([st, nxt]), controls=controls[None],
                            n_periods=np.ones(C, int), admitted=np.ones(C, bool), stops=nxt[:, :2])
        frame = self._frame(world, 1)
        clr = _bodies.clearances(self, plan, np.arange(C), world, frame, rest_phase=False)
        still = (float(state[3]) == 0.0) & (controls[:, 0] <= 0.0)
        if still.any():
            fp = robot.footprint(np.array([state[0]]), np.array([state[1]]), np.array([state[2]]))[0]
            if self.notion == "passive":       # the walls only (as _still)
                ex = min(wall_clearance(robot.radius, p, world) for p in fp)
            else:
                ex = min(stationary_clearance(robot, p, world, robot.dt) for p in fp)
            clr = np.where(still, np.maximum(clr, ex), clr)
        return clr

    def _body_latest(self, state: np.ndarray, controls: np.ndarray, world: WorldModel) -> int:
        """:meth:`latest_collision` for a heading model (same ranking)."""
        from .turning import plan_rows
        robot, fam = self.robot, self.maneuvers
        C = controls.shape[0]
        st = np.broadcast_to(np.asarray(state, float), (C, 4))
        nxt = robot.step_rows(np.ascontiguousarray(st), controls)  # type: ignore[union-attr]
        one = ManeuverPlan(ids=np.zeros((C, 2), int), starts=np.stack([st, nxt]), controls=controls[None],
                           n_periods=np.ones(C, int), admitted=np.ones(C, bool), stops=nxt[:, :2])
        t_tr = self.failure_times(one, world, rest=False)
        late = None
        if self.compiled:
            got = [self._check_body_compiled(st, world, None, 1, latest=True) for st in nxt]
            if all(g is not None for g in got):
                late = np.array(got, float)
        if late is None:
            ids = np.array(fam.maneuvers, dtype=int)
            K = len(ids)
            rates = fam.rates(robot)[ids[:, 0]]
            rows = plan_rows(robot, np.repeat(nxt, K, axis=0), np.tile(rates, C), np.tile(ids[:, 1], C))
            frame = self._frame(world, int(rows.n_periods.max()) + 1, 1)
            late = _bodies.failure_times(self, rows, world, frame).reshape(C, K).max(axis=1)
        score = np.where(np.isinf(t_tr), robot.dt + late, t_tr)
        clr = self.transitions_clearance(state, controls, world)
        return int(np.lexsort((np.arange(C), -clr, -score))[0])

    # -- engine -----------------------------------------------------------
    def _frame(self, world: WorldModel, periods: int, at: int = 0) -> _Frame:
        """Obstacle positions on the grid ``t = p dt + i h`` (cached per model, grown as needed), for
        paths of ``periods`` periods starting at model time ``at dt`` (grid column ``at m``)."""
        m, dt = self.substeps, self.robot.dt
        key = ("grid", dt, m)
        cached = world._cache.get(key)
        if cached is None or cached[0] < periods + at:
            # a fresh grid: two periods to spare (the tests of next states that follow a check), at least 32
            P = max(periods + at, 2 * cached[0]) if cached else max(periods + at + 2, 32)
            h = dt / m
            t = np.append((np.arange(P)[:, None] * dt + np.arange(m)[None, :] * h).ravel(), P * dt)
            obs = world.obstacles
            pos = world.centres(t)
            g = _growths(world)
            w = np.array([o.speed_bound for o in obs], dtype=float) + g
            rad = np.array([o.radius for o in obs], dtype=float)
            if "pack" not in world._cache:
                world._cache["pack"] = _Pack.build(world)
            rho = np.zeros((len(obs), t.shape[0]))
            for i in np.nonzero(g)[0]:        # r_i(t) - r_i(0) = min(g t, cap - r) (docs/contract.md §12.1)
                o = obs[i]
                rho[i] = np.minimum(g[i] * t, np.inf if o.max_radius is None else o.max_radius - o.radius)
            cached = (P, t, pos, w, rad, rho)
            world._cache[key] = cached
        P, t, pos, w, rad, rho = cached
        G = periods * m + 1
        if at:
            w = _speeds_from(world, at * dt)
        return _Frame(t[:G], pos[:, at * m: at * m + G], w, self.robot.radius + rad, world._cache["pack"], at * dt,
                      rho[:, at * m: at * m + G], self._rest_radii(world))

    def _rest_radii(self, world: WorldModel) -> np.ndarray:
        """``r_A +`` each obstacle's largest radius from now on (the rest phase must clear it forever;
        ``inf`` for an uncapped growing disk: no rest clears it), or ``-inf`` everywhere under the
        passive notion (a collision at rest is not the robot's)."""
        key = ("rest radii", self.robot.radius, self.notion)
        got = world._cache.get(key)
        if got is None:
            if self.notion == "passive":
                got = np.full(len(world.obstacles), -np.inf)
            else:
                got = self.robot.radius + np.array([o.rest_radius for o in world.obstacles], dtype=float)
            world._cache[key] = got
        return got

    def _needs_rest(self, world: WorldModel) -> None:
        """Under the ICS notion a check rests forever: refuse a model with an uncapped growing disk
        (it would swallow every resting point, so "ICS" everywhere would say nothing)."""
        if self.notion == "ics":
            got = self._rest_radii(world)
            if got.size and np.isinf(got).any():
                i = int(np.argmax(np.isinf(got)))
                raise InvalidInputError(f"world.obstacles[{i}].max_radius", None, "a cap on the radius of a "
                                        "growing prediction under notion='ics': a disk that grows without bound "
                                        "swallows every resting point, so no state could be certified (give "
                                        "max_radius, or use notion='passive')")

    def _clearances(self, plan: ManeuverPlan, idx: np.ndarray, world: WorldModel, frame: _Frame,
                    rest: bool = True) -> np.ndarray:
        """``c(e)`` for maneuvers ``idx`` of ``plan`` (the meaning in the module docstring).

        The result may be *lower* than ``c(e)`` (never higher) where culling replaced an
        obstacle's exact interval bounds by a cheaper lower bound that already exceeds the margin.
        """
        m, dt = self.substeps, self.robot.dt
        h = dt / m
        n = plan.n_periods[idx]                       # (C,)
        P = int(n.max()) if len(idx) else 0
        C = len(idx)
        clr = np.full(C, np.inf)
        G = P * m + 1
        if P > 0:
            st = plan.starts[:P, idx]                 # (P, C, 4)
            u = plan.controls[:P, idx]                # (P, C, 2)
            tau = np.arange(m) * h                    # (m,)
            pos = (st[:, :, None, :2] + st[:, :, None, 2:] * tau[None, None, :, None]
                   + 0.5 * u[:, :, None, :] * (tau * tau)[None, None, :, None])   # (P, C, m, 2)
            vel = st[:, :, None, 2:] + u[:, :, None, :] * tau[None, None, :, None]
            pos = np.concatenate([pos.transpose(1, 0, 2, 3).reshape(C, P * m, 2),
                                  plan.starts[P, idx][:, None, :2]], axis=1)
            vel = np.concatenate([vel.transpose(1, 0, 2, 3).reshape(C, P * m, 2),
                                  plan.starts[P, idx][:, None, 2:]], axis=1)
            speed = np.hypot(vel[..., 0], vel[..., 1])
            live = np.arange(G - 1)[None, :] < (n * m)[:, None]          # (C, G-1) intervals in the moving phase
            lspeed = np.where(live, np.maximum(speed[:, :-1], speed[:, 1:]), 0.0)
            N = frame.obs_pos.shape[0]
            if N:
                B = frame.obs_pos[:, :G]                                  # (N, G, 2)
                # broad phase (T8): |p(t_g) - b(t_g)| >= |b(t_g) - p0| - rho_c on every sample
                p0 = plan.starts[0, idx[0], :2]
                rho = np.hypot(pos[..., 0] - p0[0], pos[..., 1] - p0[1]).max(axis=1)          # (C,)
                # (with growth, the distances less each radius's growth rho_i(t_g): T10)
                dB = (np.hypot(B[..., 0] - p0[0], B[..., 1] - p0[1]) - frame.rho[:, :G]).min(axis=1)  # (N,)
                lower = (dB[None, :] - rho[:, None] - 0.5 * (lspeed.max(axis=1)[:, None] + frame.w[None, :]) * h
                         - frame.R[None, :])                                                   # (C, N)
                near = lower <= self.margin
                far = np.where(near, np.inf, lower).min(axis=1)
                clr = np.minimum(clr, far)
                ci, oi = np.nonzero(near)
                if len(ci):
                    diff = pos[ci] - B[oi]                                                      # (K, G, 2)
                    d = np.hypot(diff[..., 0], diff[..., 1]) - frame.rho[oi, :G]
                    L = lspeed[ci] + frame.w[oi, None]
                    bound = 0.5 * (d[:, :-1] + d[:, 1:] - L * h) - frame.R[oi, None]
                    bound = np.where(live[ci], bound, np.inf).min(axis=1)                       # (K,)
                    np.minimum.at(clr, ci, bound)
            clr = np.minimum(clr, self._walls(plan, idx, world))
            if world.statics:                                   # static polygons (T15): like walls
                b = static_bounds(world.statics, pos, lspeed, live, h, self.robot.radius, world._cache, self.margin)
                clr = np.minimum(clr, np.minimum(b.min(axis=1), static_rest(world.statics, plan.stops[idx],
                                                                          self.robot.radius, world._cache,
                                                                          self.margin)))
        else:
            if world.workspace is not None:
                clr = np.minimum(clr, self._walls(plan, idx, world))
            if world.statics:
                clr = np.minimum(clr, static_rest(world.statics, plan.stops[idx], self.robot.radius, world._cache,
                                                  self.margin))
        if rest:
            clr = np.minimum(clr, self._rest(plan, idx, world, frame))
        return clr

    def _rest(self, plan: ManeuverPlan, idx: np.ndarray, world: WorldModel, frame: _Frame) -> np.ndarray:
        """Rest-phase clearance (T2) of maneuvers ``idx``: exact, or a lower bound above the margin."""
        if not world.obstacles or not len(idx):
            return np.full(len(idx), np.inf)
        stops = plan.stops[idx]
        t_stop = frame.t0 + (plan.n_periods[idx] * self.robot.dt).astype(float)
        if self.notion == "passive":                      # nothing to clear once at rest
            return np.full(len(idx), np.inf)
        R = frame.R_rest                                  # the largest radius ahead
        if frame.pack is not None:
            d = frame.pack.rest_distances(stops, t_stop, R + self.margin)
        else:
            d = np.stack([o.trace_distances(stops, t_stop) for o in world.obstacles], axis=1)
        return (d - R[None, :]).min(axis=1)

    def _walls(self, plan: ManeuverPlan, idx: np.ndarray, world: WorldModel) -> np.ndarray:
        ws = world.workspace
        if ws is None:
            return np.full(len(idx), np.inf)
        dt, r = self.robot.dt, self.robot.radius
        st = plan.starts[:, idx]                              # (P+1, C, 4)
        lo = st[:, :, :2].min(axis=0)                         # endpoints (incl. the stop)
        hi = st[:, :, :2].max(axis=0)
        P = plan.controls.shape[0]
        if P:
            u = plan.controls[:, idx]                         # (P, C, 2)
            p, v = st[:-1, :, :2], st[:-1, :, 2:]
            # a vertex time -v/u may overflow (u subnormal) and then make inf * 0: such times are
            # outside (0, dt) and masked out, so the warnings say nothing
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                tv = np.where(u != 0.0, -v / np.where(u != 0.0, u, 1.0), -1.0)
                inside = (tv > 0.0) & (tv < dt)
                x = np.where(inside, p + v * tv + 0.5 * u * tv * tv, p)
            lo = np.minimum(lo, x.min(axis=0))
            hi = np.maximum(hi, x.max(axis=0))
        return np.minimum.reduce([lo[:, 0] - r - ws.xmin, lo[:, 1] - r - ws.ymin,
                                  ws.xmax - hi[:, 0] - r, ws.ymax - hi[:, 1] - r])


#: a batch shorter than this runs on the calling thread (starting threads costs ~0.1 ms)
PARALLEL_MIN = 256

#: :meth:`ICSChecker.check_many` warm-starts each row from the previous row's witness within blocks
#: of this many rows (a block's first row starts cold, so a batch's slices can run on threads from
#: block boundaries with the results of one call).
WARM_BLOCK = 16


def _cores() -> int:
    """The cores this process may run on (its CPU affinity where the system reports it)."""
    import os
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _run_sliced(run, C: int, threads: int, mem: np.ndarray, align: int = 1) -> None:
    """``run(lo, hi, mem)`` over ``0 .. C`` in contiguous slices: on the calling thread with ``mem``
    itself when ``threads == 1`` or the batch is short, else on ``threads`` threads taking slices in
    turn (the calling thread with ``mem``, the others each with a copy of it). Each slice is
    ``1 / (2 threads)`` of the rows left (a run's states cost unevenly, so the last slices are
    short: no thread waits long for another), none shorter than ``C / 64`` or ``align``, and every
    one starts at a multiple of ``align``. The first exception of any thread is raised here, after
    all have stopped."""
    threads = min(threads, C // (PARALLEL_MIN // 2)) if C >= PARALLEL_MIN else 1
    if threads <= 1:
        run(0, C, mem)
        return
    import itertools
    import threading
    bounds = [0]                        # guided: each slice a share of what is left, down to ~C / 64
    least = max(align, -(-C // 64) // align * align)
    while bounds[-1] < C:
        size = -(-(C - bounds[-1]) // (2 * threads))
        bounds.append(min(C, bounds[-1] + max(least, -(-size // align) * align)))
    parts = len(bounds) - 1
    take = itertools.count()            # next() on a count is atomic under the GIL
    errors: list[BaseException] = []

    def worker(own: np.ndarray) -> None:
        try:
            while True:
                q = next(take)
                if q >= parts or errors:
                    return
                run(bounds[q], bounds[q + 1], own)
        except BaseException as e:  # pragma: no cover - re-raised below
            errors.append(e)
    owns = [mem.copy() for _ in range(threads - 1)]
    pool = [threading.Thread(target=worker, args=(own,), daemon=True) for own in owns]
    for t in pool:
        t.start()
    worker(mem)                         # the calling thread is one of them (its hints are kept)
    for t in pool:
        t.join()
    if errors:  # pragma: no cover - the compiled call does not raise on validated input
        raise errors[0]


def _growths(world: WorldModel) -> np.ndarray:
    """Each obstacle's growth rate ``g_i`` [m/s] (0 for a certain prediction), cached per model."""
    got = world._cache.get("growth")
    if got is None:
        got = np.array([float(o.growth) for o in world.obstacles], dtype=float)
        world._cache["growth"] = got
    return got


def _speeds_from(world: WorldModel, t0: float) -> np.ndarray:
    """The obstacles' speed bounds for ``t >= t0`` plus their growth rates (cached per model): the
    Lipschitz constants the model shifted to ``t0`` would use, so a check at ``t0`` is as tight as
    one on the shifted model."""
    key = ("w", t0)
    got = world._cache.get(key)
    if got is None:
        motion = world._cache.get("motion")
        if motion is not None:   # every prediction a built-in kind: one compiled pass
            obs = world.obstacles
            base = np.array([o.speed_bound for o in obs], dtype=float)
            tail = np.array([math.hypot(o.tail_velocity[0], o.tail_velocity[1]) if type(o) is SampledPrediction else 0.0
                             for o in obs])
            # ignore: mypy cannot match ``*motion[:6]`` followed by more arguments (as in _check_compiled)
            got = _kernel.speeds_from(t0, *motion[:6], base, tail)  # type: ignore[call-arg]
        else:
            got = np.array([o.speed_bound_from(t0) for o in world.obstacles], dtype=float)
        g = _growths(world)
        if g.any():
            got = got + g
        world._cache[key] = got
    return got


def wall_clearance(radius: float, point: NDArray[np.float64], world: WorldModel) -> float:
    """Exact clearance [m] of a disk of ``radius`` resting at ``point`` from the walls and the static
    polygons of ``world`` (``inf`` without either)."""
    ws = world.workspace
    out = float("inf")
    if world.statics:
        out = float(static_rest(world.statics, np.asarray(point, float)[None, :2], radius, exact=True)[0])
    if ws is None:
        return out
    x, y = float(point[0]), float(point[1])
    return min(out, x - radius - ws.xmin, y - radius - ws.ymin, ws.xmax - x - radius, ws.ymax - y - radius)


def static_bounds(statics: tuple, pos: np.ndarray, lspeed: np.ndarray, live: np.ndarray, h: float,
                  radius: float, cache: dict | None = None, margin: float = 0.0) -> np.ndarray:
    """The static polygons' bound (T15) on each sample interval (C, G-1) of paths sampled at ``pos``
    (C, G, 2) with speed bounds ``lspeed`` (C, G-1): ``(sd_g + sd_{g+1} - L h) / 2 - r`` with ``sd`` the
    least signed distance to the polygons (1-Lipschitz); ``inf`` where not ``live``. The distances are
    capped where no bound above ``margin`` can need them (T15 (b))."""
    from .static import statics_clearance
    C, G = pos.shape[0], pos.shape[1]
    pad = radius + abs(margin) + 1.0 + 2.0 * float(lspeed.max(initial=0.0)) * h   # T15 (b)
    sd = statics_clearance(statics, pos.reshape(C * G, 2), pad, cache).reshape(C, G)
    b = 0.5 * (sd[:, :-1] + sd[:, 1:] - lspeed * h) - radius
    return np.where(live, b, np.inf)


def static_rest(statics: tuple, points: np.ndarray, radius: float, cache: dict | None = None, margin: float = 0.0,
                exact: bool = False) -> np.ndarray:
    """Clearance (P,) of disks of ``radius`` resting at ``points`` (P, 2) from the polygons: exact below
    ``|margin| + 1`` m, that value (a lower bound) above (the broad phase); exact everywhere with ``exact``."""
    from .static import statics_clearance
    pad = None if exact else radius + abs(margin) + 1.0
    return statics_clearance(statics, np.asarray(points, float).reshape(-1, 2), pad, cache) - radius


#: What :func:`stationary_clearance`'s broad phase gives away against rounding [m] (the exact distances
#: round within ~1e-10 m inside the limits, T9).
_NEAR_SLACK = 1e-6


def stationary_clearance(robot: PointMass, point: NDArray[np.float64], world: WorldModel, T: float,
                         near: tuple | None = None) -> float:
    """Clearance of a robot resting at ``point`` during ``[0, T]``: each obstacle's path over the window
    is a polyline (between its breakpoints), so point-segment distances are exact; a growing disk is
    taken at its radius at ``T`` (its largest on the window: exact without growth, a lower bound with
    it); ``-inf`` if a prediction gives no breakpoints (the caller keeps its Lipschitz bound).

    ``near = (b0, w, rr)``: each obstacle's centre at ``t = 0``, a bound on its speed plus growth rate
    and ``r_A +`` its largest radius ever (the compiled engine's grid column 0, ``w`` and rest radii).
    Obstacle ``i``'s term is then at least ``|p - b0_i| - w_i T - rr_i``; the obstacles are taken in
    the order of that bound, and those whose bound, less :data:`_NEAR_SLACK`, exceeds the least term
    so far are left out: they cannot lower it, so the value is the same, bit for bit."""
    best = np.inf
    obs: "Sequence[Prediction]" = world.obstacles
    lbs = None
    if near is not None and obs and all(map(is_builtin, obs)):   # (each gives its breakpoints)
        c0, w, rr = near
        lb = np.hypot(point[0] - c0[:, 0], point[1] - c0[:, 1]) - w * T - rr - _NEAR_SLACK
        order = np.argsort(lb, kind="stable")
        obs = [obs[i] for i in order]
        lbs = lb[order].tolist()
    for n, o in enumerate(obs):
        if lbs is not None and lbs[n] > best:
            break                          # this one and every later one: no lower term
        bps = o.breakpoints(0.0, T)
        if bps is None:
            return -np.inf
        ts = np.concatenate([[0.0], bps, [T]])
        b = o.positions(ts)
        a0, b0 = b[:-1], b[1:]
        grown = o.radius_at(T)             # the largest radius on the window (growth is monotone)
        ab = b0 - a0
        ap = point[None, :] - a0
        den = np.einsum("ki,ki->k", ab, ab)
        t = np.clip(np.where(den > 0, np.einsum("ki,ki->k", ap, ab) / np.where(den > 0, den, 1.0), 0.0), 0.0, 1.0)
        r = ap - t[:, None] * ab
        best = min(best, float(np.hypot(r[:, 0], r[:, 1]).min()) - robot.radius - grown)
    ws = world.workspace
    if ws is not None:
        x, y, rad = float(point[0]), float(point[1]), robot.radius
        best = min(best, x - rad - ws.xmin, y - rad - ws.ymin, ws.xmax - x - rad, ws.ymax - y - rad)
    if world.statics:
        best = min(best, float(static_rest(world.statics, np.asarray(point, float)[None, :2], robot.radius,
                                           exact=True)[0]))
    return best


def _check_world(world: object) -> None:
    if not isinstance(world, WorldModel):
        raise InvalidInputError("world", world, "a WorldModel")
