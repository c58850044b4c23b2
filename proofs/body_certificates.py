"""The independent checker of the heading models' certificates (docs/contract.md §8, §13).

:func:`check_body_certificate` accepts a :class:`safety.body_certificate.BodyCertificate` only if
every claim follows from the robot, state, control and world alone, recomputed with the reference
flows of :mod:`proofs.models` (the unicycle's closed form written again, the car's Gauss-Legendre
quadrature with its own Cauchy error bound) and the raw predictions of :mod:`proofs.reference` -
never the fast engine. The rules are those of :mod:`proofs.certificates` for the point mass:

1. every field re-read from the object by exact type (finite numbers, exact shapes, sizes bounded
   before any work); the robot is the caller's (same model, same parameters);
2. the parameters in range, the control in the box ``|a| <= a_max``, ``|c| <= c_max``,
   ``next_state`` = the reference step, its speed within ``v_max``;
3. the witness ``(j, k)`` in the family;
4. the sample times the grid of "control, then witness", from 0 to the stop;
5. each claimed disk-obstacle distance equal to the recomputed one, each claimed speed bound (disk,
   obstacle) at least the recomputed one;
6. the rest distances and the wall clearance equal to the exact ones;
7. **the verdict on this checker's numbers only**: every interval's bound (recomputed distances,
   the larger of the claimed and the recomputed speeds), every rest clearance (notion ``"ics"``)
   and the walls, less this checker's own position-error bound, above the margin (at least
   ``limits.MIN_MARGIN``); the claimed clearance confirmed to :data:`proofs.certificates.TOL`;
8. the world is the one certified (SHA-256 digest).

Fails closed: each comparison is written ``if not (good): reject``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from safety import limits as LIM
from safety.bicycle import MAX_DISKS, Bicycle
from safety.body_certificate import BodyCertificate
from safety.errors import InvalidInputError
from safety.turning import MAX_TURNS, TurningBrakes
from safety.unicycle import Unicycle
from safety.world import WorldModel

from .certificates import TOL, _agrees, _common_fields, _world_ok, _int, _mat, _num, _reject, _seq, _str, _vec
from .models import BodyPath, HeadingReference, _footprint
from .reference import RawObstacle, _dist, polygons_signed_distance

__all__ = ["check_body_certificate", "MAX_POSITION_ERROR"]

#: The largest position-error bound a certificate may report [m]: far above the car's quadrature bound
#: (below 1e-8 m in the benchmark's settings) and far below anything physical.
MAX_POSITION_ERROR = 1e-3


def _near(claim: float, true: float, extra: float) -> bool:
    """A claimed position-derived number agrees with the recomputed one: to :data:`TOL` relative, plus
    ``extra`` (the two computations' position-error bounds: the engine's quadrature is not this one)."""
    return abs(claim - true) <= TOL * max(1.0, abs(true)) + extra


def _robot(name: str, rb: object) -> Any:
    """A fresh Unicycle or Bicycle from the plain numbers read off ``rb`` (exact types)."""
    if type(rb) is Unicycle:
        vals = [_num(f"{name}.{f}", getattr(rb, f)) for f in ("radius", "a_max", "omega_max", "dt", "v_max")]
        try:
            return Unicycle(*vals)
        except InvalidInputError as e:
            _reject(f"{name}: {e}")
    if type(rb) is Bicycle:
        vals = [_num(f"{name}.{f}", getattr(rb, f)) for f in ("radius", "wheelbase", "a_max", "steer_max", "dt", "v_max")]
        offs = getattr(rb, "footprint_offsets")
        if offs is None:
            fp = None
        else:
            if type(offs) is not tuple or not 1 <= len(offs) <= MAX_DISKS:
                _reject(f"{name}.footprint is not a tuple of 1 to {MAX_DISKS} offsets")
            fp = tuple(_num(f"{name}.footprint[{i}]", o) for i, o in enumerate(offs))
        try:
            return Bicycle(vals[0], vals[1], vals[2], vals[3], vals[4], vals[5], footprint=fp)
        except InvalidInputError as e:
            _reject(f"{name}: {e}")
    _reject(f"{name} is a {type(rb).__name__}, not a Unicycle or Bicycle")


def _engine_eps(rb: Any, n: int, V: float) -> float:
    """The position-error bound the fast engine must have claimed for a path of ``n`` moving periods whose
    speed stays ``<= V``: 0 for the unicycle (closed form); for the car ``(n + 1)`` times the bound of 8
    Simpson panels per period (T13, written again here: ``sqrt(2) w^5 / 2880 (V H4 + 4 A H3)``)."""
    if type(rb) is Unicycle:
        return 0.0
    k = math.tan(rb.steer_max) / rb.wheelbase
    W, al, A = k * V, k * rb.a_max, rb.a_max
    H3 = W ** 3 + 3 * W * al
    H4 = W ** 4 + 6 * W * W * al + 3 * al * al
    w = rb.dt / 8
    return (n + 1) * 8 * (math.sqrt(2.0) * w ** 5 / 2880.0 * (V * H4 + 4 * A * H3))


def _same(a: Any, b: Any) -> bool:
    return type(a) is type(b) and a.to_dict() == b.to_dict()      # fresh robots of plain floats


def check_body_certificate(cert: object, world: WorldModel, robot: Any, *, notion: str,
                           trust_certificate_robot: bool) -> BodyCertificate:
    """Accept ``cert`` (return the certificate as verified, rebuilt from the checked numbers) or raise
    ``proofs.CertificateRejected`` with the reason (module docstring). Called by
    :func:`proofs.check_certificate`, which validates ``notion`` and the robot arguments."""
    if type(cert) is not BodyCertificate:
        _reject(f"not a BodyCertificate: {type(cert).__name__}")
    assert isinstance(cert, BodyCertificate)
    _world_ok(world)
    rb = _robot("certificate.robot", cert.robot)
    if robot is not None:
        mine = _robot("robot", robot)
        if not _same(rb, mine):
            _reject(f"certificate is for robot {rb}, not {robot}")
    # 1. the fields
    turns = _int("turns", cert.turns, 1, MAX_TURNS)
    if turns % 2 != 1:
        _reject(f"turns = {turns} is not odd")
    cruise_steps = _int("cruise_steps", cert.cruise_steps, 0, LIM.MAX_SWERVE_STEPS)
    m, cert_notion, margin, claim = _common_fields(cert, notion)
    s = _vec("state", cert.state, 4)
    u = _vec("control", cert.control, 2)
    claimed_next = _vec("next_state", cert.next_state, 4)
    wit = _seq("witness", cert.witness, 2)
    j = _int("witness[0]", wit[0], 0, turns - 1)
    k = _int("witness[1]", wit[1], 0, cruise_steps)
    digest = _str("world_digest", cert.world_digest)
    claimed_eps = _num("position_error", cert.position_error)   # the engine's bound; this checker uses its own
    if not 0.0 <= claimed_eps <= MAX_POSITION_ERROR:
        _reject(f"position_error = {claimed_eps} is not in [0, {MAX_POSITION_ERROR:g}] m")
    N = len(world.obstacles)
    D = len(rb.offsets)
    G_max = (LIM.MAX_PERIODS + 2) * m + 1
    times_raw = cert.times
    n_times = len(times_raw) if type(times_raw) in (list, tuple) or (    # type: ignore[arg-type]
        type(times_raw) is np.ndarray and times_raw.ndim == 1) else -1   # type: ignore[union-attr]
    knots = sum(len(getattr(o, "times", getattr(o, "vertices", ()))) for o in world.obstacles)
    edges = sum(p.vertices.shape[0] for p in world.statics)      # each disk sample's distance to every edge
    if not (1 <= n_times <= G_max and n_times * (N + edges) * D + knots <= LIM.MAX_CHECK_WORK):
        _reject(f"the certificate has {n_times} sample times for {N} obstacles, {edges} polygon edges and {D} disks: "
                f"at most {G_max} samples and {LIM.MAX_CHECK_WORK} disk-obstacle- and disk-edge-samples are checked")
    # 8. the world
    if not (digest == world._digest_generic()):   # the definition, from the raw predictions: no engine code
        _reject("world model digest differs: the certificate was made for another world model")
    # 2. the transition
    ref = HeadingReference(rb, TurningBrakes(turns, cruise_steps), m, margin, notion)
    try:
        s_t = ref.state(s)
    except InvalidInputError as e:
        _reject(f"state: {e}")
    fl = ref.flow
    if not (abs(u[0]) <= rb.a_max * (1 + 1e-9) and abs(u[1]) <= rb.c_max * (1 + 1e-9)):
        _reject(f"control {u} is outside the box |a| <= {rb.a_max}, |c| <= {rb.c_max}")
    first = BodyPath(s_t, end=s_t)
    samples: list = []
    ref._push(first, u[0], u[1], samples)
    nxt = first.end
    if not nxt[3] <= rb.v_max * (1 + 1e-9):
        _reject("the control drives the speed above v_max")
    # 3. the witness from the recomputed next state (range checked as for any state)
    try:
        ref.state(nxt)
    except InvalidInputError as e:
        _reject(f"next state: {e}")
    c = ref.rate(j)
    path = BodyPath(s_t, periods=list(first.periods), end=nxt, eps=first.eps)
    for _ in range(k):
        ref._push(path, 0.0, c, samples)
    while path.end[3] > 0.0:
        v = path.end[3]
        ref._push(path, -min(fl.a_max, v / fl.dt), c, samples)
        if v <= fl.a_max * fl.dt:
            path.end = (path.end[0], path.end[1], path.end[2], 0.0)
    resting = s_t[3] == 0.0 and u[0] <= 0.0 and k == 0 and path.n == 1
    if resting:                 # at rest, staying at rest, resting forever: no moving period at all
        path = BodyPath(s_t, periods=[], end=nxt, eps=0.0)
        samples = []
    # 4. the grid
    dt = fl.dt
    h = dt / m
    grid = []
    for g, (st, _) in enumerate(samples):
        p, i = divmod(g, m)
        grid.append((p * dt + i * h, _footprint(fl, st[0], st[1], st[2]), st[3]))
    t_stop = path.n * dt
    ex, ey, eth, ev = path.end
    rest_disks = _footprint(fl, ex, ey, eth)
    grid.append((t_stop, rest_disks, ev))
    held = [cc for _, cc in samples]
    G = len(grid)
    if not n_times == G:
        _reject(f"sample times are not the grid of control + witness {(j, k)} ({G} samples from 0 to {t_stop})")
    times = _vec("times", times_raw, G)
    if not all(_agrees(a, b[0]) for a, b in zip(times, grid)):
        _reject(f"sample times are not the grid of control + witness {(j, k)}")
    raw_d = cert.distances
    if type(raw_d) is np.ndarray:           # (D, N, G): read disk by disk, sizes first
        if not (raw_d.ndim == 3 and raw_d.dtype.kind in "iuf" and raw_d.shape == (D, N, G)):  # type: ignore[union-attr]
            _reject(f"distances is not a ({D}, {N}, {G}) array of real numbers")
        per_disk = [raw_d[d] for d in range(D)]    # type: ignore[index]
    else:
        per_disk = _seq("distances", raw_d, D)
    dist_claims = [_mat(f"distances[{d}]", x, N, G) for d, x in enumerate(per_disk)]
    wob = _mat("obstacle_speed_bounds", cert.obstacle_speed_bounds, N, G - 1)
    lr = _mat("disk_speed_bounds", cert.disk_speed_bounds, D, G - 1)
    rest_claims = _mat("rest_distances", cert.rest_distances, D, N)
    rp = _mat("rest_points", cert.rest_points, D, 2)
    wall_claim = _num("wall_clearance", cert.wall_clearance, unbounded=True)
    eps = path.eps                           # this checker's own bound on its positions' error
    # the engine's bound is recomputed, not taken from the certificate: the claim must be it
    V = max([s_t[3], path.end[3]] + [p[3] for p in path.periods])
    engine_eps = _engine_eps(rb, path.n, V)
    if not abs(claimed_eps - engine_eps) <= TOL * engine_eps:
        _reject(f"position_error {claimed_eps} is not the engine's bound for this path ({engine_eps})")
    ptol = engine_eps + eps                  # claims derived from positions agree to within both bounds
    tol1 = engine_eps + first.eps
    if not (_near(claimed_next[0], nxt[0], tol1) and _near(claimed_next[1], nxt[1], tol1)
            and _agrees(claimed_next[2], nxt[2]) and _agrees(claimed_next[3], nxt[3])):
        _reject(f"next_state {claimed_next} is not the step of state under control = {list(nxt)}")
    # 5. the disks' speed bounds: never below the recomputed ones; the larger is used
    L = []
    for g in range(G - 1):
        vhi = max(grid[g][2], grid[g + 1][2])
        wr = fl.rate(vhi, held[g])
        row = []
        for d, off in enumerate(fl.offsets):
            true = vhi + wr * abs(off)
            if not lr[d][g] >= true - TOL * max(1.0, true):
                _reject(f"disk {d}: speed bound {lr[d][g]} on interval {g} is below its speed there ({true})")
            row.append(max(lr[d][g], true))
        L.append(row)
    for d, (px, py) in enumerate(rest_disks):
        if not (_near(rp[d][0], px, ptol) and _near(rp[d][1], py, ptol)):
            _reject(f"rest point of disk {d} {rp[d]} is not where it stops ({px}, {py})")
    r = rb.radius
    best = math.inf
    out_d = [[[0.0] * G for _ in range(N)] for _ in range(D)]
    out_w: list[list[float]] = []
    out_rest = [[0.0] * N for _ in range(D)]
    for i, o in enumerate(world.obstacles):
        ob = RawObstacle(o)
        R = r + ob.radius
        at = [ob.at(t) for (t, _, _) in grid]
        grow = [ob.radius_at(t) - ob.radius for (t, _, _) in grid]
        row_w = []
        for g in range(G - 1):
            true_w = ob.w_on(grid[g][0], grid[g + 1][0]) + ob.g
            if not wob[i][g] >= true_w - TOL * max(1.0, true_w):
                _reject(f"obstacle {i}: claimed speed bound {wob[i][g]} on interval {g} is below its speed there "
                        f"({true_w})")
            row_w.append(max(wob[i][g], true_w))
        out_w.append(row_w)
        for d in range(D):
            dd = [_dist(grid[g][1][d][0], grid[g][1][d][1], at[g][0], at[g][1]) for g in range(G)]
            for g in range(G):
                if not _near(dist_claims[d][i][g], dd[g], ptol):
                    _reject(f"disk {d}, obstacle {i}: distance at t = {grid[g][0]} claimed {dist_claims[d][i][g]}, "
                            f"recomputed {dd[g]}")
                out_d[d][i][g] = dd[g]
            for g in range(G - 1):
                bound = 0.5 * ((dd[g] - grow[g]) + (dd[g + 1] - grow[g + 1]) - (L[g][d] + row_w[g]) * h) - R - eps
                if not bound > margin:
                    _reject(f"disk {d}, obstacle {i}: Lipschitz bound {bound} on [{grid[g][0]}, {grid[g + 1][0]}] "
                            f"is not above the margin {margin}")
                best = min(best, bound)
            true = ob.trace_distance(rest_disks[d][0], rest_disks[d][1], t_stop)
            out_rest[d][i] = true
            if not _near(rest_claims[d][i], true, ptol):
                _reject(f"disk {d}, obstacle {i}: rest distance claimed {rest_claims[d][i]}, exact {true}")
            if notion == "ics":
                c_rest = true - r - ob.rest_radius() - eps
                if not c_rest > margin:
                    _reject(f"disk {d}, obstacle {i}: rest clearance {c_rest} is not above the margin {margin}")
                best = min(best, c_rest)
    ws = world.workspace
    if ws is not None:
        walls = math.inf
        for px, py in rest_disks:
            walls = min(walls, px - r - ws.xmin, py - r - ws.ymin, ws.xmax - px - r, ws.ymax - py - r)
        for g in range(G - 1):
            for d in range(D):
                (ax, ay), (bx, by) = grid[g][1][d], grid[g + 1][1][d]
                sl = L[g][d] * h
                walls = min(walls, 0.5 * (ax + bx - sl) - r - ws.xmin, 0.5 * (ay + by - sl) - r - ws.ymin,
                            ws.xmax - 0.5 * (ax + bx + sl) - r, ws.ymax - 0.5 * (ay + by + sl) - r)
        if not _near(wall_claim, walls, ptol):
            _reject(f"wall clearance claimed {wall_claim}, recomputed {walls}")
        if not walls - eps > margin:
            _reject(f"wall clearance {walls - eps} is not above the margin {margin}")
        best = min(best, walls - eps)
        wall_claim = walls
    elif not wall_claim == math.inf:
        _reject(f"wall clearance claimed {wall_claim} in a world without walls (inf)")
    # the static polygons (T15): this checker's own signed distances of every disk at every sample
    sd_raw = cert.static_distances
    out_sd: list | None = None
    if world.statics:
        if sd_raw is None:
            _reject("the world holds static polygons but the certificate records no static distances")
        if type(sd_raw) is np.ndarray:
            if not (sd_raw.ndim == 2 and sd_raw.dtype.kind in "iuf" and sd_raw.shape == (D, G)):
                _reject(f"static_distances is not a ({D}, {G}) array of real numbers")
        sd_claims = _mat("static_distances", sd_raw, D, G)
        out_sd = [[polygons_signed_distance(world.statics, grid[g][1][d][0], grid[g][1][d][1]) for g in range(G)]
                  for d in range(D)]
        for d in range(D):
            for g in range(G):
                if not _near(sd_claims[d][g], out_sd[d][g], ptol):
                    _reject(f"disk {d}: static distance at t = {grid[g][0]} claimed {sd_claims[d][g]}, "
                            f"recomputed {out_sd[d][g]}")
            for g in range(G - 1):
                bound = 0.5 * (out_sd[d][g] + out_sd[d][g + 1] - L[g][d] * h) - r - eps
                if not bound > margin:
                    _reject(f"disk {d}, static polygons: Lipschitz bound {bound} on [{grid[g][0]}, {grid[g + 1][0]}] "
                            f"is not above the margin {margin}")
                best = min(best, bound)
            c_rest = out_sd[d][G - 1] - r - eps          # the last sample: the resting disk, exactly
            if not c_rest > margin:
                _reject(f"disk {d}, static polygons: the resting clearance {c_rest} is not above the margin {margin}")
            best = min(best, c_rest)
    elif sd_raw is not None:
        _reject("static distances claimed in a world without static polygons")
    if not best > margin:
        _reject(f"the recomputed clearance {best} is not above the margin {margin}")
    if not (best >= claim - TOL * max(1.0, abs(best)) if math.isfinite(claim) else best == math.inf):
        _reject(f"claimed clearance {claim} exceeds the recomputed bound {best}")

    def ro(x: object, shape: tuple) -> np.ndarray:
        a = np.array(x, dtype=np.float64).reshape(shape)
        a.setflags(write=False)
        return a

    return BodyCertificate(robot=rb, turns=turns, cruise_steps=cruise_steps, substeps=m, notion=cert_notion,
                           margin=margin, state=ro(s, (4,)), control=ro(u, (2,)), next_state=ro(list(nxt), (4,)),
                           witness=(j, k), world_digest=digest, times=ro([t for (t, _, _) in grid], (G,)),
                           position_error=eps, disk_speed_bounds=ro(L, (G - 1, D)).T.copy(),
                           obstacle_speed_bounds=ro(out_w, (N, G - 1)), distances=ro(out_d, (D, N, G)),
                           rest_points=ro(rest_disks, (D, 2)), rest_distances=ro(out_rest, (D, N)),
                           wall_clearance=wall_claim, clearance=min(claim, best),
                           static_distances=None if out_sd is None else ro(out_sd, (D, G)))

