"""Compiled engine of the heading models (numba): the meaning of :mod:`safety._bodies`, one maneuver
at a time, with early exit at the first failing interval (docs/contract.md §13).

Each model brings its compiled flow, selected by the model's number (:data:`MODEL_IDS`):
:func:`adv_unicycle` (the closed form of :mod:`safety.unicycle`), and for the car :func:`adv_car`
(exact heading and speed) with :func:`car_piece` (its positions, by the Simpson panels of
:mod:`safety.bicycle`, accumulated substep by substep). Everything
else - maneuvers, samples, bounds, broad phase, rest phase, walls - sees only centres and speed
bounds. The states agree with the vectorised step to an ulp or two (``sin``/``cos`` of two libraries);
the verdicts are tested against the reference checker (tests/test_models_reference.py).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._kernel import COVER_SLACK, _rest_clearance, _rest_fails, borrowed, norm
from .static import sd_point

#: model numbers of the compiled flows
MODEL_IDS = {"unicycle": 0, "car": 1}
REST_SNAP = 1e-12
PANELS = 8
_SERIES = 12


@njit(cache=True, fastmath=False, inline="always")
def wrap(th):
    """:func:`safety.model.wrap_angle` (exact: ``fmod`` by the double 2 pi, one exact correction)."""
    two_pi = 2.0 * math.pi
    r = np.fmod(th, two_pi)
    if r > math.pi:
        r -= two_pi
    elif r < -math.pi:
        r += two_pi
    return r


@njit(cache=True, fastmath=False)
def e1e2(z):
    """(Re E1, Im E1, Re E2, Im E2) as :func:`safety.unicycle.e1e2`."""
    if abs(z) < 0.5:
        c1 = 0.0
        s1 = 0.0
        c2 = 0.0
        s2 = 0.0
        term = 1.0
        for k in range(2 * _SERIES):
            sign = -1.0 if (k // 2) % 2 else 1.0
            if k % 2 == 0:
                c1 += sign * term / (k + 1)
                c2 += sign * term / (k + 2)
            else:
                s1 += sign * term / (k + 1)
                s2 += sign * term / (k + 2)
            term = term * z / (k + 1)
            if abs(term) < 1e-17 * abs(c1):     # the rest of the series is below an ulp
                break
        return c1, s1, c2, s2
    sz = math.sin(z)
    cz = math.cos(z)
    return sz / z, (1.0 - cz) / z, (cz + z * sz - 1.0) / (z * z), (sz - z * cz) / (z * z)


@njit(cache=True, fastmath=False)
def adv_unicycle(x, y, th, v, a, c, tau):
    stop = v / -a if a < 0.0 else np.inf
    t = min(tau, stop)
    c1, s1, c2, s2 = e1e2(c * t)
    re = v * c1 + a * t * c2
    im = v * s1 + a * t * s2
    ct = math.cos(th)
    st = math.sin(th)
    v2 = 0.0 if tau >= stop else max(v + a * tau, 0.0)
    return x + t * (ct * re - st * im), y + t * (st * re + ct * im), th + c * tau, v2


@njit(cache=True, fastmath=False)
def car_piece(v, a, c, L, th, ta, tb, q):
    """``int_ta^tb v(t) (cos, sin) theta(t) dt`` by composite Simpson with ``q`` panels, the car's flow
    from a period start ``(th, v)`` under ``(a, c)``, the speed saturating at 0 (the integrand is 0
    after the stop, so the interval is clipped there)."""
    k = math.tan(c) / L
    stop = v / -a if a < 0.0 else np.inf
    tb = min(tb, stop)
    if not tb > ta:
        return 0.0, 0.0
    n = 2 * q
    sx = 0.0
    sy = 0.0
    span = tb - ta
    for j in range(n + 1):
        s = ta + span * (j / n)
        wq = 1.0 if (j == 0 or j == n) else (4.0 if j % 2 == 1 else 2.0)
        vs = v + a * s
        ths = th + k * (v * s + 0.5 * a * s * s)
        sx = sx + wq * (vs * math.cos(ths))
        sy = sy + wq * (vs * math.sin(ths))
    w = span / (3.0 * n)
    return w * sx, w * sy


@njit(cache=True, fastmath=False)
def adv_car(th, v, a, c, tau, L):
    """The car's heading and speed ``tau`` into a period (exact, :meth:`safety.Bicycle.advance`); its
    position is :func:`car_piece`'s."""
    k = math.tan(c) / L
    stop = v / -a if a < 0.0 else np.inf
    t = min(tau, stop)
    v2 = 0.0 if tau >= stop else max(v + a * tau, 0.0)
    return th + k * (v * t + 0.5 * a * t * t), v2


@njit(cache=True, fastmath=False, inline="always")
def rate(model, L, v, c):
    if model == 0:
        return abs(c)
    return abs(v * (math.tan(c) / L))


@njit(cache=True, fastmath=False)
def path(model, L, amax, dt, m, offs, x, y, th, v, first_a, first_c, has_first, c, k, X, SP, live_n, max_periods=-1):
    """Integrate one path - ``(first_a, first_c)`` for a period if ``has_first``, then ``k`` cruise
    periods ``(0, c)``, then the brake ``(-min(amax, v/dt), c)`` to rest - and sample it: ``X[g, d]``
    the centre of disk ``d`` at ``t_g = g h``, ``SP[g, d]`` its speed bound on ``[t_g, t_g+1]``.
    Returns (number of moving periods P, the stop state)."""
    h = dt / m
    D = offs.shape[0]
    q = max(1, -(-PANELS // m))          # Simpson panels per substep: at least PANELS per period
    P = 0
    g = 0
    while True:
        if P == max_periods:
            break
        if has_first and P == 0:
            a = first_a
            cc = first_c
            last = False
        else:
            kk = k + (1 if has_first else 0)
            if P < kk:
                a = 0.0
                cc = c
                last = False
            elif v > 0.0:
                a = -min(amax, v / dt)
                cc = c
                last = v <= amax * dt
            else:
                break
        if g + m + 1 > X.shape[0]:
            return -1, x, y, th, v          # the caller sized X too small (never with its bound)
        vs_prev = v
        cx, cy = x, y               # the car: positions accumulated substep by substep (same panels)
        for i in range(m):
            tau = i * h
            if i == 0:
                xs, ys, ts_, vv = x, y, th, v
            elif model == 1:
                dx, dy = car_piece(v, a, cc, L, th, (i - 1) * h, tau, q)
                cx += dx
                cy += dy
                ts_, vv = adv_car(th, v, a, cc, tau, L)
                xs, ys = cx, cy
            else:
                xs, ys, ts_, vv = adv_unicycle(x, y, th, v, a, cc, tau)
            for d in range(D):
                X[g, d, 0] = xs + offs[d] * math.cos(ts_)
                X[g, d, 1] = ys + offs[d] * math.sin(ts_)
            if i > 0:
                vhi = max(vs_prev, vv)
                r = rate(model, L, vhi, cc)
                for d in range(D):
                    SP[g - 1, d] = vhi + r * abs(offs[d])
            vs_prev = vv
            g += 1
        if model == 1:
            dx, dy = car_piece(v, a, cc, L, th, (m - 1) * h, dt, q)
            th2, v2 = adv_car(th, v, a, cc, dt, L)
            x2, y2 = cx + dx, cy + dy
        else:
            x2, y2, th2, v2 = adv_unicycle(x, y, th, v, a, cc, dt)
        if v2 <= REST_SNAP * (v + abs(a) * dt):
            v2 = 0.0
        if last:
            v2 = 0.0
        vhi = max(vs_prev, v2)
        r = rate(model, L, vhi, cc)
        for d in range(D):
            SP[g - 1, d] = vhi + r * abs(offs[d])
        x, y, th, v = x2, y2, wrap(th2), v2
        P += 1
    for d in range(D):
        X[g, d, 0] = x + offs[d] * math.cos(th)
        X[g, d, 1] = y + offs[d] * math.sin(th)
    live_n[0] = g
    return P, x, y, th, v


@njit(cache=True, fastmath=False)
def _bounds(X, SP, G, h, B, g0, w, R, rho, act, nact, margin, stop_early, fails):
    """Least moving-phase bound over the live intervals ``0 .. G-2`` and the active obstacles; with
    ``stop_early`` it returns as soon as one is ``<= margin``. ``fails[0]`` gets the first failing
    interval (in time order) or -1."""
    D = X.shape[1]
    best = np.inf
    fails[0] = -1
    for g in range(G - 1):
        for jj in range(nact):
            i = act[jj]
            for d in range(D):
                d0 = norm(X[g, d, 0] - B[i, g0 + g, 0], X[g, d, 1] - B[i, g0 + g, 1]) - rho[i, g0 + g]
                d1 = norm(X[g + 1, d, 0] - B[i, g0 + g + 1, 0], X[g + 1, d, 1] - B[i, g0 + g + 1, 1]) - rho[i, g0 + g + 1]
                b = 0.5 * (d0 + d1 - (SP[g, d] + w[i]) * h) - R[i]
                if not (b >= best):             # fail closed: a NaN bound becomes the least
                    best = b
                if not (b > margin):
                    if fails[0] < 0:
                        fails[0] = g
                    if stop_early:
                        return best
    return best


@njit(cache=True, fastmath=False)
def _walls(X, SP, G, h, rad, ws, stop_early, margin, fails):
    D = X.shape[1]
    best = np.inf
    fails[0] = -1
    for g in range(G - 1):
        for d in range(D):
            lx = 0.5 * (X[g, d, 0] + X[g + 1, d, 0] - SP[g, d] * h)
            ly = 0.5 * (X[g, d, 1] + X[g + 1, d, 1] - SP[g, d] * h)
            hx = 0.5 * (X[g, d, 0] + X[g + 1, d, 0] + SP[g, d] * h)
            hy = 0.5 * (X[g, d, 1] + X[g + 1, d, 1] + SP[g, d] * h)
            b = min(lx - rad - ws[0], ly - rad - ws[1], ws[2] - hx - rad, ws[3] - hy - rad)
            if not (b >= best):
                best = b
            if not (b > margin):
                if fails[0] < 0:
                    fails[0] = g
                if stop_early:
                    return best
    for d in range(D):        # the resting centres, exactly
        px = X[G - 1, d, 0]
        py = X[G - 1, d, 1]
        b = min(px - rad - ws[0], py - rad - ws[1], ws[2] - px - rad, ws[3] - py - rad)
        if b < best:
            best = b
    return best


@njit(cache=True, fastmath=False)
def _statics(X, SP, G, h, rad, st, stop_early, margin, fails):
    """The static polygons' bound (T15) like :func:`_walls`: per live interval and disk
    ``(sd_g + sd_{g+1} - SP h) / 2 - r_A`` with ``sd`` the signed distance (index ``st``, capped where no
    bound can need it, T15 (b)), then the resting centres exactly. ``fails[0]``: the first failing
    interval or -1."""
    D = X.shape[1]
    best = np.inf
    fails[0] = -1
    smax = 0.0
    for g in range(G - 1):
        for d in range(D):
            smax = max(smax, SP[g, d])
    pad = rad + abs(margin) + 1.0 + 2.0 * smax * h
    for d in range(D):
        d0 = sd_point(X[0, d, 0], X[0, d, 1], pad, st)
        for g in range(G - 1):
            d1 = sd_point(X[g + 1, d, 0], X[g + 1, d, 1], pad, st)
            b = 0.5 * (d0 + d1 - SP[g, d] * h) - rad
            d0 = d1
            if not (b >= best):
                best = b
            if not (b > margin):
                if fails[0] < 0 or g < fails[0]:
                    fails[0] = g
                if stop_early:
                    return best
        rest = d0 - rad                 # the last sample: the resting centre, exactly
        if not (rest >= best):
            best = rest
    return best


@njit(cache=True, fastmath=False)
def cruise(model, L, dt, m, offs, x, y, th, v, c, K, Xc, SPc, poses):
    """``K`` cruise periods ``(0, c)`` from ``(x, y, th, v)``: samples ``Xc[g, d]`` (``g < K m``), speed
    bounds ``SPc[g, d]`` and the pose ``(x, y, theta)`` at each period start ``poses[i]``, ``i <= K``."""
    h = dt / m
    D = offs.shape[0]
    r = rate(model, L, v, c)
    g = 0
    for i in range(K + 1):
        poses[i, 0] = x
        poses[i, 1] = y
        poses[i, 2] = th
        if i == K:
            break
        cx, cy = x, y
        for s in range(m):
            tau = s * h
            if s == 0:
                xs, ys, ts_ = x, y, th
            elif model == 1:
                dx, dy = car_piece(v, 0.0, c, L, th, (s - 1) * h, tau, max(1, -(-PANELS // m)))
                cx += dx
                cy += dy
                ts_, _ = adv_car(th, v, 0.0, c, tau, L)
                xs, ys = cx, cy
            else:
                xs, ys, ts_, _ = adv_unicycle(x, y, th, v, 0.0, c, tau)
            for d in range(D):
                Xc[g, d, 0] = xs + offs[d] * math.cos(ts_)
                Xc[g, d, 1] = ys + offs[d] * math.sin(ts_)
                SPc[g, d] = v + r * abs(offs[d])
            g += 1
        if model == 1:
            dx, dy = car_piece(v, 0.0, c, L, th, (m - 1) * h, dt, max(1, -(-PANELS // m)))
            th, _ = adv_car(th, v, 0.0, c, dt, L)
            x, y = cx + dx, cy + dy
        else:
            x, y, th, _ = adv_unicycle(x, y, th, v, 0.0, c, dt)
        th = wrap(th)
    return g


@njit(cache=True, fastmath=False)
def _rest_phase(X, G, D, t_stop, Rr, margin, hot, latest, ray_t, ray_o, ray_v, ray_dir, seg_first, seg_count,
                box_lo, box_hi, seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo, ch_hi):
    """Least rest clearance of the resting centres ``X[G-1, d]`` (T2); for a verdict (not ``latest``) it
    stops at the first obstacle at or below ``margin``, the last one that failed tried first."""
    rest = np.inf
    for d in range(D):
        if latest:
            c = _rest_clearance(X[G - 1, d, 0], X[G - 1, d, 1], t_stop, Rr, margin, ray_t, ray_o, ray_v,
                                ray_dir, seg_first, seg_count, box_lo, box_hi, seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo, ch_hi)
        else:
            bad, c = _rest_fails(X[G - 1, d, 0], X[G - 1, d, 1], t_stop, Rr, margin, hot, ray_t, ray_o, ray_v,
                                 ray_dir, seg_first, seg_count, box_lo, box_hi, seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo, ch_hi)
        rest = min(rest, c)
        if not rest > margin and not latest:
            break
    return rest


@njit(cache=True, fastmath=False)
def _body_covered(x0, y0, th0, v0, a, om, offs, h, g0, G, B, R, rho, Rr, margin, act, nact):
    """One test that refutes every maneuver of the heading family at once (T8, T14): each maneuver
    accelerates at most ``a`` (cruise 0, brake ``min(a, v / dt)``, rest) at speeds ``<= v0`` and
    turns at most ``om = rate(v0, max |c_j|)``, so ``|v e^{i th} - v0 e^{i th0}| <= (a + v0 om) s`` at
    time ``s`` and the reference point stays within ``(a + v0 om) t^2 / 2`` of ``p0 + v0 e0 t``, and a
    disk at offset ``o`` within ``r_d(t) = (a + v0 om) t^2 / 2 + |o| min(om t, 2)`` of ``q_d(t) = p0 +
    v0 e0 t + o e0``. When some obstacle ``i`` of ``act[:nact]`` at a grid time ``t = g h`` (``g < G``)
    has ``|q_d(t) - b_i(t)| + r_d(t) - rho_i(t) - R_i <= margin - COVER_SLACK`` for some disk, every
    maneuver's exact clearance at ``t`` is below the margin, and its test there - an interval bound
    (T14 (a): computed within ``eps`` of the exact one, itself at most the clearance at ``t``) against
    ``margin + eps``, or at rest the stop point's distance to the trace after the stop against
    ``Rr_i + margin + eps`` (T14 (c)) - fails: the state is in ICS_E. Under the passive notion
    (``Rr_i = -inf``) only ``t < v0 / a`` counts (no maneuver is at rest before)."""
    if nact == 0:
        return False
    D = offs.shape[0]
    t_moving = v0 / a * (1.0 - 1e-9)
    c0 = math.cos(th0)
    s0 = math.sin(th0)
    k2 = 0.5 * (a + v0 * om)
    big = -np.inf
    for q in range(nact):
        i = act[q]
        big = max(big, R[i] + rho[i, g0 + G - 1])
    for g in range(G):
        t = g * h
        s = k2 * t * t
        if s - margin > big:
            break
        turn = min(om * t, 2.0)
        for d in range(D):
            cx = x0 + (v0 * t + offs[d]) * c0
            cy = y0 + (v0 * t + offs[d]) * s0
            r = s + abs(offs[d]) * turn
            for q in range(nact):
                i = act[q]
                if Rr[i] == -np.inf and not t < t_moving:
                    continue                # passive: a collision at rest is not the robot's
                dd = math.hypot(cx - B[i, g0 + g, 0], cy - B[i, g0 + g, 1])
                if dd + r - rho[i, g0 + g] - R[i] <= margin - COVER_SLACK:
                    return True
    return False


@njit(cache=True, fastmath=False)
def body_check(model, L, offs, rad, amax, dt, m, margin, state, js, turn_rates, ks, B, g0, Gcap, t0, w, R, rho, Rr,
               has_ws, ws, st, eps_pp, latest, ray_t, ray_o, ray_v, ray_dir, seg_first, seg_count, box_lo, box_hi,
               seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo, ch_hi):
    """Return (index of the first certified maneuver in the given order or -1, its clearance, maneuvers
    evaluated, latest first-failure time over them with ``latest``) for ``state`` at model time ``t0``
    (grid column ``g0``). Maneuver ``n`` turns at ``turn_rates[js[n]]`` after ``ks[n]`` cruise periods.
    ``eps_pp``: the model's position error per period at this state's speed (0: closed form).

    The maneuvers of one turn rate share their cruise (a prefix) and their brake, which starts at the
    state's speed whatever ``k``: each is integrated once per check, the brake in the body frame and
    moved to the end of the cruise by a rigid motion (the dynamics are invariant under rotations and
    translations of the plane), so the family costs ``turns`` integrations, not one per maneuver.
    ``st``: the static polygons' index (:attr:`safety.static.StaticIndex.arrays`), bounded after the
    walls (:func:`_statics`)."""
    (offs, state, js, turn_rates, ks, B, w, R, rho, Rr, ws, st, ray_t, ray_o, ray_v, ray_dir, seg_first, seg_count, box_lo,
     box_hi, seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo, ch_hi) = borrowed((offs, state, js, turn_rates, ks, B, w, R,
        rho, Rr, ws, st, ray_t, ray_o, ray_v, ray_dir, seg_first, seg_count, box_lo, box_hi, seg_ta, seg_tb, seg_a, seg_b,
        ch_first, ch_lo, ch_hi))   # no reference counting on the caller's arrays (safety._kernel.borrowed)
    h = dt / m
    N = R.shape[0]
    has_st = st[0].shape[0] > 0
    D = offs.shape[0]
    x0, y0, th0, v0 = state[0], state[1], state[2], state[3]
    kmax = 0
    cmax = 0.0
    for n in range(ks.shape[0]):
        kmax = max(kmax, ks[n])
        cmax = max(cmax, abs(turn_rates[js[n]]))
    Pmax = kmax + int(math.ceil(v0 / (amax * dt))) + 2
    T = turn_rates.shape[0]
    Pb_max = int(math.ceil(v0 / (amax * dt))) + 2
    Xc = np.empty((T, kmax * m + 1, D, 2))
    SPc = np.zeros((T, kmax * m + 1, D))
    poses = np.empty((T, kmax + 1, 3))
    Xb = np.empty((T, Pb_max * m + m + 1, D, 2))
    SPb = np.zeros((T, Pb_max * m + m + 1, D))
    Pb = np.full(T, -1, np.int64)           # -1: this turn rate's paths are not integrated yet
    Gmax = min(Pmax * m + 1, Gcap)
    X = np.empty((Pmax * m + m + 1, D, 2))
    SP = np.zeros((Pmax * m + m + 1, D))
    live_n = np.zeros(1, np.int64)
    fails = np.full(1, -1)
    # broad phase (T8 for bodies): every disk stays within omax + v0 t of the reference point p0
    omax = 0.0
    for d in range(D):
        omax = max(omax, abs(offs[d]))
    S = v0 + rate(model, L, v0, cmax) * omax
    Dmax = omax + v0 * (kmax * dt) + v0 * v0 / (2.0 * amax) + v0 * dt
    act = np.empty(N, np.int64)
    nact = 0
    low = np.inf
    eps_max = (Pmax + 1) * eps_pp
    for i in range(N):
        lb = np.inf
        e_prev = norm(B[i, g0, 0] - x0, B[i, g0, 1] - y0) - rho[i, g0] - omax
        for g in range(1, Gmax):
            e = norm(B[i, g0 + g, 0] - x0, B[i, g0 + g, 1] - y0) - rho[i, g0 + g] - min(omax + v0 * (g * h), Dmax)
            b = 0.5 * (e_prev + e - (S + w[i]) * h) - R[i]
            e_prev = e
            if not (b >= lb):               # fail closed: a NaN keeps the obstacle in play
                lb = b
                if not (lb > margin + eps_max):
                    break
        if Gmax <= 1:
            lb = -np.inf
        if lb > margin + eps_max:
            low = min(low, lb)
        else:
            act[nact] = i
            nact += 1
    late = -np.inf
    hot = np.full(1, -1)
    prev = np.full((D, 2), np.nan)
    prevP = -1
    prev_rest = np.inf
    for n in range(ks.shape[0]):
        if n == 1 and not latest and _body_covered(x0, y0, th0, v0, amax, rate(model, L, v0, cmax), offs, h, g0,
                                                   Gmax, B, R, rho, Rr, margin, act, nact):
            # the first maneuver failed: one test may refute them all (T8; not with ``latest``, whose
            # failure times need each maneuver); what the scan returns for ICS_E
            return -1, -np.inf, ks.shape[0], late
        j = js[n]
        k = ks[n]
        if Pb[j] < 0:
            cruise(model, L, dt, m, offs, x0, y0, th0, v0, turn_rates[j], kmax, Xc[j], SPc[j], poses[j])
            pb, _, _, _, _ = path(model, L, amax, dt, m, offs, 0.0, 0.0, 0.0, v0, 0.0, 0.0, False, turn_rates[j], 0,
                                  Xb[j], SPb[j], live_n)
            if pb < 0:
                return -2, 0.0, n, late
            Pb[j] = pb
        P = k + Pb[j]
        G = P * m + 1
        km = k * m
        px, py, pth = poses[j, k, 0], poses[j, k, 1], poses[j, k, 2]
        cth = math.cos(pth)
        sth = math.sin(pth)
        gb = Pb[j] * m                       # the brake's last sample: where the robot rests
        for d in range(D):
            lx = Xb[j, gb, d, 0]
            ly = Xb[j, gb, d, 1]
            X[km + gb, d, 0] = px + (cth * lx - sth * ly)
            X[km + gb, d, 1] = py + (sth * lx + cth * ly)
        eps = (P + 1) * eps_pp
        t_stop = t0 + P * dt
        # the rest phase first (exact trace distances, every disk), before the path is assembled;
        # maneuvers resting at the very same place at the same time (every maneuver of a robot at
        # rest) share one evaluation
        same = n > 0 and P == prevP
        for d in range(D):
            if not (X[G - 1, d, 0] == prev[d, 0] and X[G - 1, d, 1] == prev[d, 1]):
                same = False
        if same:
            rest = prev_rest
        else:
            rest = _rest_phase(X, G, D, t_stop, Rr, margin + eps, hot, latest, ray_t, ray_o, ray_v, ray_dir,
                               seg_first, seg_count, box_lo, box_hi, seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo, ch_hi)
            for d in range(D):
                prev[d, 0] = X[G - 1, d, 0]
                prev[d, 1] = X[G - 1, d, 1]
            prevP = P
            prev_rest = rest
        if not latest and not min(rest, low) - eps > margin:
            continue
        for g in range(km):
            for d in range(D):
                X[g, d, 0] = Xc[j, g, d, 0]
                X[g, d, 1] = Xc[j, g, d, 1]
                SP[g, d] = SPc[j, g, d]
        for g in range(gb + 1):
            for d in range(D):
                lx = Xb[j, g, d, 0]
                ly = Xb[j, g, d, 1]
                X[km + g, d, 0] = px + (cth * lx - sth * ly)
                X[km + g, d, 1] = py + (sth * lx + cth * ly)
                SP[km + g, d] = SPb[j, g, d]
        clr = min(rest, low) - eps
        t_fail = np.inf
        if not latest and not clr > margin:
            continue
        mb = _bounds(X, SP, G, h, B, g0, w, R, rho, act, nact, margin + eps, not latest, fails)
        if fails[0] >= 0:
            t_fail = t0 + fails[0] * h
        clr = min(clr, mb - eps)
        if has_ws and (latest or clr > margin):
            wb = _walls(X, SP, G, h, rad, ws, not latest, margin + eps, fails)
            if fails[0] >= 0:
                t_fail = min(t_fail, t0 + fails[0] * h)
            elif wb - eps <= margin:
                t_fail = min(t_fail, t_stop)
            clr = min(clr, wb - eps)
        if has_st and (latest or clr > margin):
            sb = _statics(X, SP, G, h, rad, st, not latest, margin + eps, fails)
            if fails[0] >= 0:
                t_fail = min(t_fail, t0 + fails[0] * h)
            elif sb - eps <= margin:
                t_fail = min(t_fail, t_stop)
            clr = min(clr, sb - eps)
        if t_fail == np.inf and not clr > margin:
            t_fail = t_stop          # only the rest phase fails
        if clr > margin:
            return n, clr, n + 1, np.inf
        if t_fail > late:
            late = t_fail
    return -1, -np.inf, ks.shape[0], late


@njit(cache=True, fastmath=False)
def body_first_admissible(model, L, offs, rad, amax, dt, vcap, m, margin, state, controls, still, js, turn_rates, ks, B, Gcap,
                          w, w1, R, rho, Rr, has_ws, ws, st, eps_pp, ray_t, ray_o, ray_v, ray_dir, seg_first, seg_count,
                          box_lo, box_hi, seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo, ch_hi):
    """ICS-AVOID's scan for a unicycle or car: the first control (in order) whose next speed is within
    ``vcap``, whose transition is certified (one period, every disk, the obstacles' speed bounds from
    0; ``still[c]`` a larger exact value for a robot staying at rest) and whose next state passes
    :func:`body_check` at model time ``dt``. Returns (index or -1, index of the witness in the order,
    its clearance, the transition's clearance, next states checked)."""
    (offs, state, controls, still, js, turn_rates, ks, B, w, w1, R, rho, Rr, ws, st, ray_t, ray_o, ray_v, ray_dir, seg_first,
     seg_count, box_lo, box_hi, seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo, ch_hi) = borrowed((offs, state, controls,
        still, js, turn_rates, ks, B, w, w1, R, rho, Rr, ws, st, ray_t, ray_o, ray_v, ray_dir, seg_first, seg_count,
        box_lo, box_hi, seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo, ch_hi))   # see safety._kernel.borrowed
    h = dt / m
    D = offs.shape[0]
    N = R.shape[0]
    has_st = st[0].shape[0] > 0
    X = np.empty((m + 2, D, 2))
    SP = np.zeros((m + 2, D))
    live_n = np.zeros(1, np.int64)
    fails = np.full(1, -1)
    act = np.arange(N)
    x0, y0, th0, v0 = state[0], state[1], state[2], state[3]
    nxt = np.empty(4)
    checked = 0
    for ci in range(controls.shape[0]):
        a = controls[ci, 0]
        c = controls[ci, 1]
        v_end = v0 + a * dt
        if v_end > vcap:
            continue
        P, x1, y1, th1, v1 = path(model, L, amax, dt, m, offs, x0, y0, th0, v0, a, c, True, c, 0, X, SP, live_n, 1)
        G = m + 1
        eps = 2.0 * eps_pp
        tc = _bounds(X, SP, G, h, B, 0, w, R, rho, act, N, margin + eps, True, fails) - eps
        if has_ws and tc > margin:
            tc = min(tc, _walls(X, SP, G, h, rad, ws, True, margin + eps, fails) - eps)
        if has_st and tc > margin:
            tc = min(tc, _statics(X, SP, G, h, rad, st, True, margin + eps, fails) - eps)
        if still[ci] > tc:
            tc = still[ci]
        if not tc > margin:
            continue
        nxt[0] = x1
        nxt[1] = y1
        nxt[2] = th1
        nxt[3] = v1
        checked += 1
        idx, clr, n, late = body_check(model, L, offs, rad, amax, dt, m, margin, nxt, js, turn_rates, ks, B, m, Gcap - m, dt,
                                       w1, R, rho, Rr, has_ws, ws, st, eps_pp, False, ray_t, ray_o, ray_v, ray_dir,
                                       seg_first, seg_count, box_lo, box_hi, seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo, ch_hi)
        if idx == -2:
            return -2, -1, 0.0, 0.0, checked
        if idx >= 0:
            return ci, idx, clr, tc, checked
    return -1, -1, -np.inf, -np.inf, checked
