"""Compiled admissibility scans of TVDW and NLVO (numba): the arithmetic of their vectorised
definitions (``schemes/tvdw.py``, ``schemes/nlvo.py``; distances by :func:`safety._kernel.norm`,
an ulp or two from ``hypot``), candidate after candidate in objective order, stopping at the
first admissible one. A scheme falls back to the vectorised code when no
candidate is admissible (its best-effort rule needs every candidate's failure time) or when the
compiled engine cannot take the world; ``tests/test_schemes.py`` checks both give the same decision.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from safety.static import sd_point

from safety._kernel import cull, moving_phase, norm, reach


@njit(cache=True, fastmath=False)
def tvdw_scan(state, controls, a, dt, rad, m, margin, B, G, w, R, rho, has_ws, ws, st):
    """TVDW (docs/contract.md §7): the first control whose path "``u`` for one period, then brake to rest" has a
    clearance bound above the margin over the moving phase only (look-ahead ``t_B``). Returns
    (index or -1, its clearance, controls evaluated); (-2, ...) if the grid is too short. The broad
    phase (:func:`safety._kernel.cull`, every path's speed ``<= |v| + a dt``) runs after a failure.
    ``st``: the static polygons' index (:attr:`safety.static.StaticIndex.arrays`)."""
    N = R.shape[0]
    h = dt / m
    work = np.empty((3, N))
    qbuf = np.empty((m + 1, 3))
    info = np.full(2, -1)
    act = np.arange(N)
    nact = N
    low = np.inf
    S, D = reach(math.hypot(state[2], state[3]), a, dt, -1.0, 1)
    no_lb = np.empty(0)
    for c in range(controls.shape[0]):
        if c == 1:
            nact, low = cull(state[0], state[1], S, D, 0, G, B, w, R, rho, margin, h, act)
        status, clr, ft, px, py, vx, vy, per = moving_phase(
            state[0], state[1], state[2], state[3], 1, controls[c, 0], controls[c, 1], 0, 0.0, 0.0, True,
            a, dt, m, margin, B, 0, G, w, R, rho, act, nact, work, qbuf, info, low, has_ws, ws, rad, st, no_lb)
        if status == 2:
            return -2, 0.0, c + 1
        if status == 0:
            return c, clr, c + 1
    return -1, -np.inf, controls.shape[0]


@njit(cache=True, fastmath=False)
def nlvo_scan(p, velocities, t, Bt, w, R, has_ws, ws, rad, margin, st):
    """NLVO (paper eq. 3): the first velocity whose straight line ``p + v t`` on the samples ``t``
    keeps every interval bound ``(d_g + d_{g+1} - (|v| + w_i) h_g) / 2 - R_i``, the static polygons'
    ``(sd_g + sd_{g+1} - |v| h_g) / 2 - r_A`` (T15; ``st`` their index, signed distances capped where
    no bound can need them) and the end point's wall clearance above the margin (obstacle centres
    ``Bt`` (N, G, 2) on ``t``). Returns (index or -1, its clearance)."""
    N = R.shape[0]
    G = t.shape[0]
    has_st = st[0].shape[0] > 0
    hmax = 0.0
    for g in range(1, G):
        hmax = max(hmax, t[g] - t[g - 1])
    for c in range(velocities.shape[0]):
        vx = velocities[c, 0]
        vy = velocities[c, 1]
        speed = norm(vx, vy)
        clr = np.inf
        ok = True
        for i in range(N):
            L = speed + w[i]
            d0 = norm(p[0] + vx * t[0] - Bt[i, 0, 0], p[1] + vy * t[0] - Bt[i, 0, 1])
            for g in range(1, G):
                d1 = norm(p[0] + vx * t[g] - Bt[i, g, 0], p[1] + vy * t[g] - Bt[i, g, 1])
                b = 0.5 * (d0 + d1 - L * (t[g] - t[g - 1])) - R[i]
                d0 = d1
                if b < clr:
                    clr = b
                    if clr <= margin:
                        ok = False
                        break
            if not ok:
                break
        if ok and has_st:
            pad = rad + abs(margin) + 1.0 + 2.0 * speed * hmax
            d0 = sd_point(p[0] + vx * t[0], p[1] + vy * t[0], pad, st)
            for g in range(1, G):
                d1 = sd_point(p[0] + vx * t[g], p[1] + vy * t[g], pad, st)
                b = 0.5 * (d0 + d1 - speed * (t[g] - t[g - 1])) - rad
                d0 = d1
                if b < clr:
                    clr = b
                    if clr <= margin:
                        ok = False
                        break
        if ok and has_ws:
            ex = p[0] + vx * t[G - 1]
            ey = p[1] + vy * t[G - 1]
            wc = min(min(p[0], ex) - rad - ws[0], min(p[1], ey) - rad - ws[1],
                     ws[2] - max(p[0], ex) - rad, ws[3] - max(p[1], ey) - rad)
            if wc < clr:
                clr = wc
            ok = clr > margin
        if ok:
            return c, clr
    return -1, -np.inf


@njit(cache=True, fastmath=False)
def order_point_mass(state, goal, speed, dt, vcap, base, extra):
    """:meth:`schemes.base.Scheme.ordered_with_source` for the point mass, bit for bit: the shared
    candidates ``base`` whose next speed ``hypot(v + u dt)`` is at most ``vcap`` (``v_max (1 + 1e-9)``;
    ``vcap < 0``: no cap), then ``extra``, in the stable order of ``|v + u dt - v_pref|`` with
    ``v_pref = speed (g - p) / |g - p|`` (zero at the goal). Returns ``(controls, source)`` -
    ``source[i]`` the row of ``extra`` (-1: a shared one) - or ``(empty, empty)`` when no shared
    candidate is under the cap (the caller's rule then keeps the one that slows down most)."""
    vx = state[2]
    vy = state[3]
    nb = base.shape[0]
    keep = np.empty(nb, np.bool_)
    kept = 0
    for i in range(nb):
        ok = vcap < 0.0 or math.hypot(vx + base[i, 0] * dt, vy + base[i, 1] * dt) <= vcap
        keep[i] = ok
        kept += ok
    if kept == 0:
        return np.empty((0, 2)), np.empty(0, np.int64)
    n = kept + extra.shape[0]
    c = np.empty((n, 2))
    k = 0
    for i in range(nb):
        if keep[i]:
            c[k, 0] = base[i, 0]
            c[k, 1] = base[i, 1]
            k += 1
    for i in range(extra.shape[0]):
        c[kept + i, 0] = extra[i, 0]
        c[kept + i, 1] = extra[i, 1]
    dx = goal[0] - state[0]
    dy = goal[1] - state[1]
    nrm = math.hypot(dx, dy)
    px = 0.0
    py = 0.0
    if nrm != 0.0:
        px = speed * dx / nrm
        py = speed * dy / nrm
    cost = np.empty(n)
    for i in range(n):
        cost[i] = math.hypot((vx + c[i, 0] * dt) - px, (vy + c[i, 1] * dt) - py)
    # a stable sort (numpy's kind="stable" order: ties keep their rows' order), by insertion: a few
    # dozen rows, and it compiles in a fraction of the time numba's merge sort takes (first call)
    perm = np.arange(n)
    for i in range(1, n):
        p = perm[i]
        x = cost[p]
        j = i - 1
        while j >= 0 and cost[perm[j]] > x:
            perm[j + 1] = perm[j]
            j -= 1
        perm[j + 1] = p
    out = np.empty((n, 2))
    src = np.empty(n, np.int64)
    for i in range(n):
        p = perm[i]
        out[i, 0] = c[p, 0]
        out[i, 1] = c[p, 1]
        src[i] = p - kept if p >= kept else -1
    return out, src

