"""Compiled ICS check (numba): the meaning of :mod:`safety.checker`, one maneuver at a time,
with early exit at the first failing interval.

Same arithmetic as the vectorised engine - the dynamics of ``zoh_step`` (rest
snap, exact final brake), the sample grid ``t = p dt + i h``, the Lipschitz
interval bound of T1, the exact rest-phase trace distance of T2 (segments
clipped at the stop time, then the tail ray) and the wall extremes of T3 -
so the verdicts agree with the reference checker (tests/test_differential.py
runs every engine against it).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

REST_SNAP = 1e-12
SPEED_RTOL = 1e-9


@njit(cache=True, fastmath=False)
def _interp_at(x, xp, fp, lo, hi, j):
    """``numpy.interp(x, xp[lo:hi], fp[lo:hi])`` bit for bit for finite data (numpy's own branches and
    formula: ``slope (x - xp[j]) + fp[j]``, exact at knots, clamped outside), with ``j`` (absolute index, or
    -1) a known interval ``xp[j] <= x < xp[j + 1]``. Returns (value, j)."""
    if x < xp[lo]:
        return fp[lo], lo
    if not x < xp[hi - 1]:
        return fp[hi - 1], hi - 1
    if j < lo or not (xp[j] <= x and x < xp[j + 1]):
        a = lo
        b = hi - 1
        while b - a > 1:          # xp[a] <= x < xp[b]
            mid = (a + b) >> 1
            if xp[mid] <= x:
                a = mid
            else:
                b = mid
        j = a
    if xp[j] == x:
        return fp[j], j
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    # numpy retries from the right end when this is NaN; with finite data and xp[j] < xp[j + 1]
    # (the search never lands on an empty interval) it cannot be
    return slope * (x - xp[j]) + fp[j], j


@njit(cache=True, fastmath=False)
def interp1(x, xp, fp):
    """``numpy.interp(x, xp, fp)`` for one ``x``, bit for bit."""
    return _interp_at(x, xp, fp, 0, xp.shape[0], -1)[0]


@njit(cache=True, fastmath=False)
def grid_positions(t, kind, first, count, xp, fx, fy, par):
    """Obstacle centres (N, G, 2) at times ``t`` (G,) for the built-in predictions, with exactly
    the arithmetic of their ``positions`` methods. Obstacle ``i``'s knots are
    ``xp/fx/fy[first[i]: first[i] + count[i]]``; ``par[i]`` holds
    kind 0 (linear): ``(0, ox, oy, vx, vy)`` - ``o + t v``;
    kind 1 (sampled): ``(t_F, ox, oy, vx, vy)`` - interpolation of the knots, then ``o + (t - t_F) v``;
    kind 2 (periodic): ``(phase, speed, length, 0, 0)`` - interpolation at arc ``(phase + speed t) mod length``."""
    N = kind.shape[0]
    G = t.shape[0]
    out = np.empty((N, G, 2))
    for i in range(N):
        a = first[i]
        b = a + count[i]
        j = -1
        for g in range(G):
            tt = t[g]
            if kind[i] == 0:
                out[i, g, 0] = par[i, 1] + tt * par[i, 3]
                out[i, g, 1] = par[i, 2] + tt * par[i, 4]
            elif kind[i] == 1 and tt > par[i, 0]:
                d = tt - par[i, 0]
                out[i, g, 0] = par[i, 1] + d * par[i, 3]
                out[i, g, 1] = par[i, 2] + d * par[i, 4]
            else:
                x = tt if kind[i] == 1 else (par[i, 0] + par[i, 1] * tt) % par[i, 2]
                out[i, g, 0], j = _interp_at(x, xp, fx, a, b, j)
                out[i, g, 1] = _interp_at(x, xp, fy, a, b, j)[0]
    return out


@njit(cache=True, fastmath=False)
def _seg_dist(px, py, ax, ay, bx, by):
    ux = bx - ax
    uy = by - ay
    den = ux * ux + uy * uy
    s = 0.0
    if den > 0.0:
        s = ((px - ax) * ux + (py - ay) * uy) / den
        if s < 0.0:
            s = 0.0
        elif s > 1.0:
            s = 1.0
    return math.hypot(px - (ax + s * ux), py - (ay + s * uy))


@njit(cache=True, fastmath=False)
def _rest_clearance(px, py, ts, R, margin, ray_t, ray_o, ray_v, ray_dir, seg_first, seg_count, box_lo, box_hi,
                    seg_ta, seg_tb, seg_a, seg_b):
    """min over obstacles of (trace distance after ts) - R_i; a lower bound above the margin may replace it."""
    best = np.inf
    for i in range(R.shape[0]):
        dt_ = ts - ray_t[i]
        if dt_ < 0.0:
            dt_ = 0.0
        ox = ray_o[i, 0] + ray_v[i, 0] * dt_
        oy = ray_o[i, 1] + ray_v[i, 1] * dt_
        qx = px - ox
        qy = py - oy
        s = qx * ray_dir[i, 0] + qy * ray_dir[i, 1]
        if s < 0.0:
            s = 0.0
        d = math.hypot(qx - s * ray_dir[i, 0], qy - s * ray_dir[i, 1])
        if seg_count[i] > 0:
            gx = max(box_lo[i, 0] - px, px - box_hi[i, 0], 0.0)
            gy = max(box_lo[i, 1] - py, py - box_hi[i, 1], 0.0)
            lb = math.hypot(gx, gy)
            if lb > R[i] + margin:
                if lb < d:
                    d = lb
            else:
                for k in range(seg_first[i], seg_first[i] + seg_count[i]):
                    ta = seg_ta[k]
                    tb = seg_tb[k]
                    if not tb > ts:
                        continue
                    ax = seg_a[k, 0]
                    ay = seg_a[k, 1]
                    bx = seg_b[k, 0]
                    by = seg_b[k, 1]
                    if ta < ts and math.isfinite(ta):
                        f = (ts - ta) / (tb - ta)
                        ax = ax + f * (bx - ax)
                        ay = ay + f * (by - ay)
                    e = _seg_dist(px, py, ax, ay, bx, by)
                    if e < d:
                        d = e
        c = d - R[i]
        if c < best:
            best = c
    return best


@njit(cache=True, fastmath=False)
def check_kernel(state, a, dt, vmax, rad, m, margin, units, order, B, w, R, has_ws, ws,
                 ray_t, ray_o, ray_v, ray_dir, seg_first, seg_count, box_lo, box_hi, seg_ta, seg_tb, seg_a, seg_b,
                 latest=False):
    """Return (index into order of the first certified maneuver or -1, its clearance, maneuvers evaluated).

    With ``latest``: evaluate every maneuver and return (index of the one whose bound fails
    latest, that time - ``inf`` if certified -, count): the schemes' best-effort rule."""
    h = dt / m
    N = R.shape[0]
    G = B.shape[1]
    prev = np.empty(N)
    best_i = -1
    best_t = -np.inf
    for oi in range(order.shape[0]):
        fail_t = np.inf
        j = order[oi, 0]
        k = order[oi, 1]
        ux_sw = a * units[j, 0]
        uy_sw = a * units[j, 1]
        if k > 0 and vmax > 0.0:   # in E(s)? every swerve period-end speed <= v_max (same arithmetic)
            wx = state[2]
            wy = state[3]
            admitted = True
            for _ in range(k):
                nx = wx + ux_sw * dt
                ny = wy + uy_sw * dt
                if math.hypot(nx, ny) <= REST_SNAP * (math.hypot(wx, wy) + math.hypot(ux_sw, uy_sw) * dt):
                    nx = 0.0
                    ny = 0.0
                wx = nx
                wy = ny
                if math.hypot(wx, wy) > vmax * (1.0 + SPEED_RTOL):
                    admitted = False
                    break
            if not admitted:
                if latest and -np.inf > best_t:
                    best_i = oi
                continue
        px = state[0]
        py = state[1]
        vx = state[2]
        vy = state[3]
        clr = np.inf
        ok = True
        g = 0
        sp_prev = math.hypot(vx, vy)
        for i in range(N):
            prev[i] = math.hypot(px - B[i, 0, 0], py - B[i, 0, 1])
        period = 0
        xlo = px
        xhi = px
        ylo = py
        yhi = py
        while ok:
            speed = math.hypot(vx, vy)
            if period < k:
                ux = ux_sw
                uy = uy_sw
                last = False
            elif speed > 0.0:
                c = min(a, speed / dt)
                ux = -(c / speed) * vx
                uy = -(c / speed) * vy
                last = speed <= a * dt
            else:
                break
            # the period's end state, exactly as zoh_step (rest snap; the last brake lands at rest)
            npx = px + vx * dt + 0.5 * ux * dt * dt
            npy = py + vy * dt + 0.5 * uy * dt * dt
            nvx = vx + ux * dt
            nvy = vy + uy * dt
            if math.hypot(nvx, nvy) <= REST_SNAP * (math.hypot(vx, vy) + math.hypot(ux, uy) * dt) or last:
                nvx = 0.0
                nvy = 0.0
            # samples inside the period, then its end
            for sub in range(1, m + 1):
                if sub < m:
                    tau = sub * h
                    qx = px + vx * tau + 0.5 * ux * (tau * tau)
                    qy = py + vy * tau + 0.5 * uy * (tau * tau)
                    sp = math.hypot(vx + ux * tau, vy + uy * tau)
                else:
                    qx = npx
                    qy = npy
                    sp = math.hypot(nvx, nvy)
                g += 1
                if g >= G:
                    return -2, 0.0, oi   # grid too short (caller grows it)
                L = max(sp_prev, sp)
                for i in range(N):
                    d = math.hypot(qx - B[i, g, 0], qy - B[i, g, 1])
                    bound = 0.5 * (prev[i] + d - (L + w[i]) * h) - R[i]
                    prev[i] = d
                    if bound < clr:
                        clr = bound
                if clr <= margin:
                    ok = False
                    fail_t = period * dt + (sub - 1) * h   # the failing interval's start, as t = p dt + i h
                    break
                sp_prev = sp
            if not ok:
                break
            # walls: extremes of this period (end points and the parabola's vertex)
            if has_ws:
                xlo = min(xlo, npx)
                xhi = max(xhi, npx)
                ylo = min(ylo, npy)
                yhi = max(yhi, npy)
                if ux != 0.0:
                    tv = -vx / ux
                    if 0.0 < tv < dt:
                        x = px + vx * tv + 0.5 * ux * tv * tv
                        xlo = min(xlo, x)
                        xhi = max(xhi, x)
                if uy != 0.0:
                    tv = -vy / uy
                    if 0.0 < tv < dt:
                        y = py + vy * tv + 0.5 * uy * tv * tv
                        ylo = min(ylo, y)
                        yhi = max(yhi, y)
                wc = min(xlo - rad - ws[0], ylo - rad - ws[1], ws[2] - xhi - rad, ws[3] - yhi - rad)
                if wc < clr:
                    clr = wc
                if clr <= margin:
                    ok = False
                    fail_t = period * dt
                    break
            px, py, vx, vy = npx, npy, nvx, nvy
            period += 1
        if ok and has_ws and period == 0:
            wc = min(px - rad - ws[0], py - rad - ws[1], ws[2] - px - rad, ws[3] - py - rad)
            if wc < clr:
                clr = wc
            if clr <= margin:
                ok = False
                fail_t = 0.0
        if ok:
            rc = _rest_clearance(px, py, period * dt, R, margin, ray_t, ray_o, ray_v, ray_dir, seg_first, seg_count,
                                 box_lo, box_hi, seg_ta, seg_tb, seg_a, seg_b)
            if rc < clr:
                clr = rc
            if clr > margin:
                if not latest:
                    return oi, clr, oi + 1
            else:
                fail_t = period * dt
        if latest and fail_t > best_t:
            best_i = oi
            best_t = fail_t
    if latest:
        return best_i, best_t, order.shape[0]
    return -1, -np.inf, order.shape[0]
