"""A safety filter for other code's controllers (docs/contract.md §8; paper §II.C).

``SafetyFilter(checker).filter(state, u_nominal, world)`` returns the nominal
control with its certificate whenever it is admissible (the transition is
certified collision-free and the next state is outside ICS_E); otherwise the
closest admissible control it finds, with its certificate:

1. **Guarantee**: the first control of the current state's witness maneuver.
   By the kernel theorem (proofs/THEOREMS.md, T6) it is admissible whenever
   the state is outside ICS_E.
2. **Pool**: the Safe Control Kernel plus a polar grid of ``|u| <= a_max``
   (``rings x directions``); the ``budget`` controls nearest the nominal that
   are nearer than the best so far are checked, nearest first (one compiled scan,
   :meth:`ICSChecker.first_admissible`, where the engine takes the model).
3. **Projection** (the refinement): a convex program moves towards the nominal,

   .. math::  \\min_u |u - u_{nom}|^2 \\ \\text{s.t.}\\ |u| \\le a_{max},\\ A u \\le b ,

   where ``A u <= b`` are the clearance constraints of the best admissible
   control's path ("u for one period, then its witness maneuver"), linearised
   in ``u`` around it (sample positions and rest point, by finite differences)
   and tightened by the Lipschitz loss ``L h / 2`` and a buffer. ``|u| <= a_max``
   is a second-order cone; the 2-variable SOCP goes to Clarabel directly. The
   certifier decides: the projection is kept only if it is admissible, else the
   segment back to the best control is bisected for the admissible point
   nearest the nominal. Controls are tested without building certificates
   (the same tests as :func:`safety.certify`); only the one returned is
   certified - the nearest that certifies, back to the guarantee's control.
4. **In ICS_E** (nothing admissible): a documented best effort - the kernel
   control (for a unicycle or car: or pool control) whose first predicted collision comes latest - with ``certificate =
   None`` and a reason saying so. A certificate returned is always one that
   :func:`proofs.check_certificate` accepts.
5. **Above the speed cap** by more than one period of braking (``|v| - a_max dt > v_max``):
   every next speed exceeds ``v_max``, so no control can be certified although the state may be
   outside ICS_E; the brake control is returned with ``certificate = None`` and that reason.

**Unicycle and car** (docs/contract.md §13): the control set is the box ``|a| <= a_max``,
``|c| <= c_max``, so distances between controls are measured in the box's own scale,
``|((a - a') / a_max, (c - c') / c_max)|``; the pool is the kernel plus a box grid (``2 rings + 1``
accelerations x ``directions // 2 + 1`` values of ``c``); the projection is the quadratic program
``min |D (u - u_nom)|^2`` s.t. the box and the linearised rows (every disk of the footprint), solved
by Clarabel (nonnegative cone only); a nominal outside the box is clipped to it first.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from . import _validate as V
from . import limits as LIM
from .certify import Certificate, Refusal, _certifiable, _certify, _path_bounds, certify
from .checker import ICSChecker
from .errors import InvalidInputError
from ._kernel import filter_paths
from .robot import zoh_step
from .model import HeadingModel
from .world import WorldModel

__all__ = ["SafetyFilter", "FilterResult"]


@dataclass(frozen=True)
class FilterResult:
    """What :meth:`SafetyFilter.filter` returns: ``control`` [m/s^2] to apply; ``certificate`` (None
    only when the state is in ICS_E or too fast to certify any control, see :class:`SafetyFilter`);
    ``modified``: the nominal was replaced; ``reason`` in words; ``nominal``: why the nominal was
    refused (None when it was admissible)."""

    control: np.ndarray
    certificate: Certificate | None
    modified: bool
    reason: str
    nominal: Refusal | None = None


class SafetyFilter:
    """Minimal-change safety filter around an :class:`ICSChecker` (docs/contract.md §8; the module
    docstring gives its steps, the kernel theorem of the paper's §II.C its guarantee).

    ``rings`` x ``directions``: the polar grid of the pool; ``max_constraints``:
    rows of the linearised program (the nearest samples are kept); ``buffer`` [m]:
    extra clearance asked of the linearisation; ``bisections``: steps of the
    segment search when the projection itself is not admissible; ``budget``: at most this many
    pool controls are checked per call (None: no limit).
    Raises :class:`InvalidInputError` for a checker that is not an :class:`ICSChecker` or a
    parameter out of range.
    """

    def __init__(self, checker: ICSChecker, *, rings: int = 4, directions: int = 24, max_constraints: int = 48,
                 buffer: float = 0.05, bisections: int = 6, budget: int | None = None):
        if not isinstance(checker, ICSChecker):
            raise InvalidInputError("checker", checker, "an ICSChecker")
        self.checker = checker
        self.robot = checker.robot
        # upper limits keep a call's work bounded (the pool has 1 + rings x directions points)
        self.rings = V.integer("rings", rings, minimum=1, maximum=64)
        self.directions = V.integer("directions", directions, minimum=1, maximum=1024)
        self.max_constraints = V.integer("max_constraints", max_constraints, minimum=1, maximum=1024)
        self.buffer = V.real("buffer", buffer, nonnegative=True, maximum=LIM.MAX_RADIUS)
        self.bisections = V.integer("bisections", bisections, minimum=0, maximum=64)
        self.budget = None if budget is None else V.integer("budget", budget, minimum=0, maximum=1 << 20)
        a = self.robot.a_max
        #: a unicycle or car: box controls (module docstring)
        self.box = isinstance(self.robot, HeadingModel)
        grid = [np.zeros(2)]
        if self.box:
            rb = self.robot
            nc = self.directions // 2 + 1
            cs = np.linspace(-rb.c_max, rb.c_max, nc) if nc > 1 else np.zeros(1)  # type: ignore[union-attr]
            grid += [np.array([x, c]) for x in a * np.arange(-self.rings, self.rings + 1) / self.rings for c in cs
                     if not (x == 0.0 and c == 0.0)]
            self.scale = np.array([1.0 / a, 1.0 / rb.c_max])  # type: ignore[union-attr]
        else:
            self.scale = np.ones(2)
        for i in range(1, self.rings + 1 if not self.box else 1):
            for j in range(self.directions):
                th = 2 * np.pi * (j + 0.5 * (i % 2)) / self.directions
                grid.append(a * i / self.rings * np.array([np.cos(th), np.sin(th)]))
        self._grid = np.array(grid)
        self._qp = None

    # -- the convex program, built once ---------------------------------------
    def _program(self):
        """The fixed parts of the projection's conic form (Clarabel's ``min 1/2 u'Pu + q'u`` s.t.
        ``A u + s = b``, ``s`` in K): ``P = 2 I`` (``|u - u_nom|^2`` less a constant), and the cone
        rows ``(a_max, u) in SOC(3)`` written as ``s = (a_max, 0, 0) - [[0, 0], [-1, 0], [0, -1]] u``."""
        if self._qp is None:
            import clarabel
            from scipy import sparse
            settings = clarabel.DefaultSettings()
            settings.verbose = False
            P = sparse.triu(sparse.csc_matrix(2.0 * np.diag(self.scale ** 2))).tocsc()
            if self.box:      # lo <= u <= hi as four nonnegative rows
                cm = self.robot.c_max  # type: ignore[union-attr]
                soc_A = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
                soc_b = np.array([self.robot.a_max, self.robot.a_max, cm, cm])
            else:
                soc_A = np.array([[0.0, 0.0], [-1.0, 0.0], [0.0, -1.0]])
                soc_b = np.array([self.robot.a_max, 0.0, 0.0])
            self._qp = (clarabel, sparse, settings, P, soc_A, soc_b)
        return self._qp

    def _solve(self, target: np.ndarray, A: np.ndarray, b: np.ndarray) -> np.ndarray | None:
        """``argmin |u - target|^2`` s.t. ``|u| <= a_max`` and ``A u <= b`` (Clarabel, directly:
        a 2-variable SOCP, where a modelling layer's per-call compilation would cost ~30x the
        solve; ``tests/test_filter.py`` checks it against the same program stated in cvxpy)."""
        clarabel, sparse, settings, P, soc_A, soc_b = self._program()
        AA = sparse.csc_matrix(np.vstack([A, soc_A]))
        bb = np.concatenate([b, soc_b])
        if self.box:
            cones = [clarabel.NonnegativeConeT(len(b) + 4)]
        else:
            cones = ([clarabel.NonnegativeConeT(len(b))] if len(b) else []) + [clarabel.SecondOrderConeT(3)]
        q = -2.0 * (self.scale ** 2) * np.asarray(target, float)
        sol = clarabel.DefaultSolver(P, q, AA, bb, cones, settings).solve()
        if str(sol.status) not in ("Solved", "AlmostSolved"):
            return None
        return np.array(sol.x, float)

    # -- public -----------------------------------------------------------
    def filter(self, state: ArrayLike, u_nominal: ArrayLike, world: WorldModel) -> FilterResult:
        """The nominal control ``u_nominal`` [m/s^2] when it is admissible at ``state`` under ``world``
        (with its certificate), else the nearest certified control found (module docstring, steps
        1-5). Raises :class:`InvalidInputError` for a malformed state, control or world."""
        robot, checker = self.robot, self.checker
        s = robot.state(state)
        u_nom = robot.control(u_nominal, "u_nominal")
        _certifiable(world)
        first = _certify(checker, s, u_nom, world, None)   # validated here (certify's tests)
        if first.ok:
            return FilterResult(u_nom.copy(), first, False, "nominal control is admissible")
        refusal: Refusal = first
        speed = float(s[3]) if self.box else float(np.hypot(s[2], s[3]))
        if robot.v_max is not None and not robot.speed_ok(max(0.0, speed - robot.a_max * robot.dt)):
            u = (np.array([-robot.a_max, 0.0]) if self.box else
                 checker.maneuvers.brake_control(robot, s[2:]))  # type: ignore[union-attr, arg-type]
            return FilterResult(u, None, True, f"speed {speed:.6g} m/s is above v_max = {robot.v_max:g} by more than "
                                f"one period of braking (a_max dt = {robot.a_max * robot.dt:.6g} m/s): every next "
                                "speed exceeds the cap, so no control can be certified; braking", refusal)
        if self.box:           # clipped to the box
            cm = robot.c_max  # type: ignore[union-attr]
            target = np.clip(u_nom, [-robot.a_max, -cm], [robot.a_max, cm])
        else:
            target = u_nom if robot.control_ok(u_nom) else u_nom * (robot.a_max / float(np.hypot(*u_nom)))
        # 1. the guarantee: the first control of the current witness (kernel theorem, T6)
        here = checker.check(s, world)
        if here.is_ics:
            return self._best_effort(s, world, refusal)
        u_ref = self._first_control(s, here.witness)  # type: ignore[arg-type]
        w_ref = self._admissible(s, u_ref, world, checker.maneuvers.tail(here.witness))  # type: ignore[arg-type]
        if w_ref is None:  # pragma: no cover - T6 says this cannot happen (rounding aside)
            return self._best_effort(s, world, refusal)
        # admissible controls (with their witnesses), each nearer the target than the one before;
        # only the one returned gets a certificate (and the projection's base, for a heading model)
        chain = [(u_ref, w_ref)]
        # 2. pool controls nearer the nominal than the best so far, nearest first (bounded budget)
        found = self._nearest_in_pool(s, target, world, self._dist(u_ref, target))
        if found is not None:
            chain.append(found)
        # 3. the projection towards the nominal, linearised around the best admissible control;
        # candidate points are tested (admissibility only)
        u0, w0 = chain[-1]
        if self._dist(u0, target) > 1e-9:
            better = self._project(s, target, u0, w0, world)
            if better is not None:
                chain.append(better)
        # the nearest that certifies: each passed certify's tests but its certificate's own bound,
        # which fails only in rounding corner cases (certify); the guarantee's control then stands
        for u, w in reversed(chain):
            c = _certify(checker, s, u, world, w)
            if c.ok:
                return FilterResult(c.control.copy(), c, True, f"nominal refused ({refusal.reason}); "
                                    f"nearest certified control", refusal)
        return self._best_effort(s, world, refusal)  # pragma: no cover - T6, as above

    def _dist(self, a: np.ndarray, b: np.ndarray) -> float:
        """Distance between controls in the control set's scale (module docstring)."""
        d = (np.asarray(a, float) - np.asarray(b, float)) * self.scale
        return float(np.hypot(d[0], d[1]))

    def _first_control(self, s: np.ndarray, witness: tuple[int, int]) -> np.ndarray:
        """The first control of maneuver ``witness`` from ``s`` (bit for bit that of
        :func:`safety.maneuvers.integrate`): ``u_j`` for a swerve, the brake control otherwise."""
        j, k = witness
        fam = self.checker.maneuvers
        if self.box:
            return fam.first_control(self.robot, s, witness)  # type: ignore[union-attr, arg-type]
        return fam.swerve_control(self.robot, j) if k >= 1 else fam.brake_control(self.robot, s[2:])

    def _admissible(self, s: np.ndarray, u: np.ndarray, world: WorldModel, hint) -> tuple[int, int] | None:
        """The witness of ``u``'s next state when ``u`` is admissible (the tests of :func:`certify`,
        without building a certificate), else None."""
        checker = self.checker
        got = checker.first_admissible(s, u[None, :], world, hint=hint)
        if got is not None:
            return got[1].witness if got[0] == 0 else None  # type: ignore[union-attr]
        c = certify(checker, s, u, world, hint=hint)
        return c.witness if c.ok else None

    # -- steps -------------------------------------------------------------
    def _nearest_in_pool(self, s: np.ndarray, target: np.ndarray, world: WorldModel, within: float):
        """The admissible pool control nearest ``target`` among the ``budget`` nearest that are
        closer than ``within``, with its witness; None if none is admissible."""
        robot, checker = self.robot, self.checker
        pool = np.vstack([self._grid, checker.kernel(s)])
        dist = np.hypot(*((pool - target) * self.scale).T)
        order = np.argsort(dist, kind="stable")
        order = order[dist[order] < within - 1e-12]
        if self.budget is not None:
            order = order[: self.budget]
        if not len(order):
            return None
        pool = pool[order]
        got = checker.first_admissible(s, pool, world)     # the scan in one compiled call, nearest first
        if got is not None:
            return (pool[got[0]].copy(), got[1].witness) if got[0] >= 0 else None  # type: ignore[union-attr]
        tc = checker.transitions_clearance(s, pool, world)
        sp1 = np.maximum(s[3] + pool[:, 0] * robot.dt, 0.0) if self.box else np.hypot(*(s[2:][None, :] + pool * robot.dt).T)
        ok = (tc > checker.margin) & np.array([robot.speed_ok(float(x)) for x in sp1])
        idx = np.nonzero(ok)[0]
        pos, sizes = 0, [4, 16]
        while pos < len(idx):
            size = sizes.pop(0) if sizes else len(idx)
            group = idx[pos: pos + size]
            pos += len(group)
            if self.box:
                states = np.array([robot.step(s, pool[i]) for i in group])
            else:               # robot.step's arithmetic (zoh_step) row by row, without its validation
                p1, v1 = zoh_step(np.broadcast_to(s[:2], (len(group), 2)), np.broadcast_to(s[2:], (len(group), 2)),
                                  pool[group], robot.dt)
                states = np.concatenate([p1, v1], axis=1)
            for i, v in zip(group, checker.check_many(states, world, at_period=1)):
                if not v.is_ics:
                    return pool[i].copy(), v.witness
        return None

    def _constraints(self, s: np.ndarray, u0: np.ndarray, w0: tuple[int, int], world: WorldModel):
        """Linearised clearance rows ``A u <= b`` of the path "u, then w0" around ``u0`` (the sample
        times and the robot's speed bound those of that path's certificate)."""
        robot, checker = self.robot, self.checker
        fam = checker.maneuvers
        j, k = w0
        eps = 1e-4
        if self.box:
            cert = certify(checker, s, u0, world, hint=w0)
            if not cert.ok:     # rounding corner cases only (certify): no rows, the tests still decide
                return np.zeros((0, 2)), np.zeros(0)
            return self._box_constraints(s, u0, cert, world)  # type: ignore[arg-type]
        c_times, c_speeds = _path_bounds(checker, s, u0, w0, world)
        us = np.array([u0, u0 + [eps, 0.0], u0 + [0.0, eps]])
        ok = np.array([robot.control_ok(u) for u in us])
        # each control's path "u for a period (u0's next state if u is outside the bound), then the
        # witness", sampled at (i dt) / m in every period, then the stop; the finite differences (compiled)
        ux0, uy0 = (robot.a_max * fam._units[j]).tolist()  # type: ignore[attr-defined]
        vcap = -1.0 if robot.v_max is None else robot.v_max * (1.0 + 1e-9)
        P0, J = filter_paths(s, us, ok, ux0, uy0, k, robot.a_max, robot.dt, vcap, checker.substeps, eps)
        G = P0.shape[0]
        times = c_times[:G]
        h = robot.dt / checker.substeps
        Lmax = float(np.max(c_speeds)) if len(c_speeds) else 0.0
        B = world.centres(times)
        obs = world.obstacles
        need = (robot.radius + np.array([o.radius for o in obs], float) + checker.margin
                + 0.5 * (Lmax + np.array([o.speed_bound for o in obs], float)) * h + self.buffer)
        return self._linear_rows(P0, J, u0, B, need, world.workspace, robot.radius + checker.margin + self.buffer)

    def _linear_rows(self, P0: np.ndarray, J: np.ndarray, u0: np.ndarray, B: np.ndarray, need: np.ndarray, ws,
                     r_wall: float):
        """The rows ``A u <= b`` keeping each sample ``P0[g] + J[g] (u - u0)`` at least ``need[i]`` from
        each obstacle's centre ``B[i, g]`` (``B`` (N, G, 2), obstacle by obstacle) and ``r_wall`` inside the
        walls."""
        rows: list = []
        rhs: list = []
        slack: list = []
        if B.shape[0]:
            diff = P0[None] - B
            d = np.hypot(diff[..., 0], diff[..., 1])
            n = diff / np.maximum(d, 1e-12)[..., None]
            # d + n^T J (u - u0) >= need   <=>   -(n^T J) u <= d - need - n^T J u0
            g = np.empty_like(n)       # n^T J per sample, written out (einsum's products and sums, faster)
            g[..., 0] = n[..., 0] * J[:, 0, 0] + n[..., 1] * J[:, 1, 0]
            g[..., 1] = n[..., 0] * J[:, 0, 1] + n[..., 1] * J[:, 1, 1]
            rows.append(-g.reshape(-1, 2))
            rhs.append((d - need[:, None] - g @ u0).ravel())
            slack.append((d - need[:, None]).ravel())
        if ws is not None:
            for ax, lo, hi in ((0, ws.xmin, ws.xmax), (1, ws.ymin, ws.ymax)):
                gx = J[:, ax, :]
                # lo + r <= P0 + gx (u - u0) <= hi - r
                rows += [-gx, gx]
                rhs += [P0[:, ax] - lo - r_wall - gx @ u0, hi - r_wall - P0[:, ax] + gx @ u0]
                slack += [P0[:, ax] - lo - r_wall, hi - r_wall - P0[:, ax]]
        return self._tightest(rows, rhs, slack)

    def _box_constraints(self, s: np.ndarray, u0: np.ndarray, cert, world: WorldModel):
        """:meth:`_constraints` for a unicycle or car: every disk's centre on the path "u for one
        period, then the witness" (finite differences in ``a`` and ``c``), against every obstacle and
        the walls, tightened by the Lipschitz loss, the position error and the buffer."""
        from .turning import plan_rows
        robot, checker = self.robot, self.checker
        fam = checker.maneuvers
        j, k = cert.witness
        cm = robot.c_max  # type: ignore[union-attr]
        da, dc = 1e-4 * robot.a_max, 1e-4 * cm
        us = np.array([u0, u0 + [da if u0[0] + da <= robot.a_max else -da, 0.0],
                       u0 + [0.0, dc if u0[1] + dc <= cm else -dc]])
        steps = us - u0[None]
        rate = np.array([fam.rate(robot, j)])  # type: ignore[union-attr, arg-type]
        pts = []
        for u in us:
            plan = plan_rows(robot, s, rate, np.array([k]), first=u[None, :])  # type: ignore[arg-type]
            n = plan.n_periods
            smp = robot.samples(plan.starts, plan.controls, n, checker.substeps)  # type: ignore[union-attr]
            pts.append(smp.pos[0])                                    # (G, D, 2)
        G = min(p.shape[0] for p in pts)
        D = pts[0].shape[1]
        P0 = pts[0][:G].reshape(G * D, 2)
        J = np.stack([(pts[1][:G].reshape(G * D, 2) - P0) / steps[1, 0],
                      (pts[2][:G].reshape(G * D, 2) - P0) / steps[2, 1]], axis=2)        # (G D, 2, 2)
        h = robot.dt / checker.substeps
        grid_t = np.arange(G) * h                                      # the path's sample times (0 .. stop)
        times = np.repeat(grid_t, D)
        Lmax = float(np.max(cert.disk_speed_bounds)) if cert.disk_speed_bounds.size else 0.0
        B = np.repeat(world.centres(grid_t), D, axis=1)               # (N, G D, 2)
        obs = world.obstacles
        need = (robot.radius + np.array([o.radius_at(float(times[-1])) for o in obs], float) + checker.margin
                + 0.5 * (Lmax + np.array([o.speed_bound for o in obs], float) + np.array([o.growth for o in obs], float))
                * h + cert.position_error + self.buffer)
        return self._linear_rows(P0, J, u0, B, need, world.workspace,
                                 robot.radius + checker.margin + 0.5 * Lmax * h + cert.position_error + self.buffer)

    def _tightest(self, rows: list, rhs: list, slack: list) -> tuple[np.ndarray, np.ndarray]:
        """The program's rows ``A u <= b``: the :attr:`max_constraints` with the least slack."""
        if not rows:
            return np.zeros((0, 2)), np.zeros(0)
        A, bb, sl = np.vstack(rows), np.concatenate(rhs), np.concatenate(slack)
        keep = np.argsort(sl)[: self.max_constraints]          # the tightest rows
        return A[keep], bb[keep]

    def _project(self, s, target, u0, w0, world):
        """The admissible control nearest ``target`` found from ``u0`` (admissible, witness ``w0``),
        with its witness: the QP's solution if admissible, else the best admissible point of
        bisections from ``u0`` towards it and towards ``target``; None if none is nearer than ``u0``."""
        A, b = self._constraints(s, u0, w0, world)
        ends = []
        try:
            cand = self._solve(target, A, b)
            if cand is not None and self.box:
                cm = self.robot.c_max  # type: ignore[union-attr]
                ends.append(np.clip(cand, [-self.robot.a_max, -cm], [self.robot.a_max, cm]))
            elif cand is not None:
                na = float(np.hypot(*cand))
                ends.append(cand * (self.robot.a_max / na) if na > self.robot.a_max else cand)
        except Exception:  # a solver failure only loses the refinement (documented)
            pass
        ends.append(np.asarray(target, float))
        best, d_best = None, self._dist(u0, target)
        for end in ends:
            wit = self._admissible(s, end, world, w0)
            if wit is not None:
                d = self._dist(end, target)
                if d < d_best:
                    best, d_best = (end, wit), d
                continue
            lo, hi = 0.0, 1.0
            for _ in range(self.bisections):
                mid = 0.5 * (lo + hi)
                x = u0 + mid * (end - u0)
                wit = self._admissible(s, x, world, w0)
                if wit is not None:
                    lo = mid
                    d = self._dist(x, target)
                    if d < d_best:
                        best, d_best = (x, wit), d
                else:
                    hi = mid
        return best

    def _best_effort(self, s, world, refusal) -> FilterResult:
        kernel = self.checker.kernel(s)
        if self.box:        # a heading model's kernel at rest holds no motion: rank the pool too
            kernel = np.unique(np.vstack([kernel, self._grid]), axis=0)
        u = kernel[self.checker.latest_collision(s, kernel, world)].copy()
        return FilterResult(u, None, True, f"state is in ICS_E: best effort (latest first collision), "
                            f"nominal refused ({refusal.reason})", refusal)
