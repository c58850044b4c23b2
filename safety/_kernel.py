"""Compiled ICS check (numba): the meaning of :mod:`safety.checker`, one maneuver at a time,
with early exit at the first failing interval.

Same arithmetic as the vectorised engine - the dynamics of ``zoh_step`` (rest
snap, exact final brake), the sample grid ``t = p dt + i h``, the Lipschitz
interval bound of T1, the exact rest-phase trace distance of T2 (segments
clipped at the stop time, then the tail ray) and the wall extremes of T3 -
except that distances and speeds inside the bounds are :func:`norm` (an ulp or
two from ``hypot``; the margin absorbs far more), so the verdicts agree with the
reference checker (tests/test_differential.py runs every engine against it).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numba.core import cgutils, types
from numba.core.errors import TypingError
from numba.extending import intrinsic

from .static import sd_point

REST_SNAP = 1e-12
SPEED_RTOL = 1e-9


#: segments per chunk of a trace's second broad phase (:func:`chunk_boxes`): a closed path of a few hundred
#: edges is a few dozen boxes, most of them far from any resting point
CHUNK = 8


def _plain(ty) -> bool:
    """Whether numba type ``ty`` holds no references but its arrays' (arrays, numbers, booleans,
    None, and tuples of these): what :func:`borrowed` may take."""
    if isinstance(ty, types.BaseTuple):
        return all(_plain(t) for t in ty.types)  # type: ignore[attr-defined]  # every tuple type has them
    return isinstance(ty, (types.Array, types.Number, types.Boolean, types.NoneType))


def _no_meminfo(context, builder, ty, value):
    """``value`` of numba type ``ty`` with every array's meminfo and parent pointers null (tuples
    element by element, nested ones too; numbers, booleans and None as they are)."""
    if isinstance(ty, types.Array):
        ary = context.make_array(ty)(context, builder, value=value)
        ary.meminfo = cgutils.get_null_value(ary.meminfo.type)
        ary.parent = cgutils.get_null_value(ary.parent.type)
        return ary._getvalue()
    if isinstance(ty, types.BaseTuple):
        for i, t in enumerate(ty.types):
            value = builder.insert_value(value, _no_meminfo(context, builder, t, builder.extract_value(value, i)), i)
    return value


@intrinsic
def borrowed(typingctx, x):
    """``x`` (an array, or a tuple of arrays and numbers) as arrays that do not own a reference to their
    memory: the same data, shape and strides, with a null NRT meminfo (and no parent object).

    Why: every view the compiled engine takes of an array it was given (a row of the grid, a
    trace's segment, an argument passed on to a helper) adds and drops a reference to that array's
    meminfo with atomic instructions, millions of times per batch. NRT skips reference counting for
    a null meminfo, as numba's own parallel loops do with the arrays they receive. Measured: the
    batch kernel on a run's 1200 states, one thread, 16.2 -> 11.1 us per state, the same results
    bit for bit (docs/choices.md, "Borrowed arrays").

    Sound only while something else keeps the arrays alive and nothing borrowed outlives the call:
    it is used at the entry of :func:`check_kernel`, :func:`check_batch`,
    :func:`first_admissible`, :func:`rest_distances` and the unicycle's and car's
    (:func:`safety._bodies_kernel.body_check`, :func:`~safety._bodies_kernel.body_first_admissible`).
    Called from Python, numba's dispatcher holds each argument's own meminfo until the call
    returns; called from one of these kernels, the caller's locals hold them. They return numbers,
    or arrays they allocate themselves (which keep their meminfo). Anything but arrays, numbers,
    booleans, None and tuples of them is refused when compiling (a list passed through unchanged
    would be released once too often)."""
    if not _plain(x):      # a list, string, dict, optional...: passed through it would be released once too often
        raise TypingError(f"borrowed takes arrays, numbers, booleans, None and tuples of them, not {x}")

    def codegen(context, builder, sig, args):
        return _no_meminfo(context, builder, sig.args[0], args[0])
    return x(x), codegen


@njit(cache=True, fastmath=False, inline="always")
def norm(x, y):
    """``|(x, y)|`` for distances and speeds inside bounds: ``sqrt(x^2 + y^2)`` where the squares can
    neither overflow nor both underflow (within an ulp or two of ``hypot``, ~6x faster here), else
    ``math.hypot``. The dynamics (rest snap, brake control, v_max admission) keep ``math.hypot``,
    which is numpy's, so the states are bit for bit those of ``zoh_step``."""
    m = max(abs(x), abs(y))
    if 1e-150 < m < 1e150:
        return math.sqrt(x * x + y * y)
    return math.hypot(x, y)


@njit(cache=True, fastmath=False, inline="always")
def snaps(vx, vy, ux, uy, nvx, nvy, dt):
    """zoh_step's rest rule ``|v'| <= REST_SNAP (|v| + |u| dt)`` with numpy's ``hypot`` (bit for bit),
    after a screen that settles the usual case without it: ``|v|, |u| <= |x| + |y|``, so
    ``|v'|^2 > (2 REST_SNAP (|vx| + |vy| + (|ux| + |uy|) dt))^2`` means no snap. The screen is used only
    where ``T^2`` is a normal number (an underflowed ``T^2`` would make it claim too much); an
    overflowing square only sends the case to the exact test."""
    T = 2.0 * REST_SNAP * (abs(vx) + abs(vy) + (abs(ux) + abs(uy)) * dt)
    if T > 1e-140 and nvx * nvx + nvy * nvy > T * T:
        return False
    return math.hypot(nvx, nvy) <= REST_SNAP * (math.hypot(vx, vy) + math.hypot(ux, uy) * dt)


@njit(cache=True, fastmath=False)
def _interp_at(x, xp, fp, lo, hi, j):
    """``numpy.interp(x, xp[lo:hi], fp[lo:hi])`` bit for bit for finite data (numpy's own branches and
    formula: ``slope (x - xp[j]) + fp[j]``, exact at knots, clamped outside), with ``j`` (absolute index, or
    -1) a known interval ``xp[j] <= x < xp[j + 1]`` (or the one before it). The interval is the
    one with ``xp[j] <= x < xp[j + 1]``, unique for increasing knots, however it is found. Returns (value, j)."""
    if x < xp[lo]:
        return fp[lo], lo
    if not x < xp[hi - 1]:
        return fp[hi - 1], hi - 1
    if j >= lo and xp[j] <= x and not x < xp[j + 1] and j + 2 < hi and x < xp[j + 2]:
        j += 1                    # the next interval: times sweeping forwards (the grids) land there
    elif j < lo or not (xp[j] <= x and x < xp[j + 1]):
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
    return _interp_at(x, xp, fp, _int(0), xp.shape[0], _int(-1))[0]   # plain ints: one compiled _interp_at


@njit(cache=True, fastmath=False, inline="always")
def _put(out, o, src, s, n):
    """Copy ``src[s : s + n]`` to ``out[o : o + n]`` and return ``o + n`` (unsigned indices: no
    negative-index fix-up, so the copy is one vectorised loop)."""
    for q in range(np.uint64(n)):
        out[np.uint64(o) + q] = src[np.uint64(s) + q]
    return o + n


@njit(cache=True, fastmath=False, inline="always")
def _put_int(out, o, n):
    """Write the decimal digits of ``n >= 0`` (ASCII) at ``out[o]``; return the next offset."""
    d = 1
    x = n // 10
    while x > 0:
        d += 1
        x //= 10
    x = n
    for q in range(d):
        out[o + d - 1 - q] = 48 + x % 10
        x //= 10
    return o + d


@njit(cache=True, fastmath=False, inline="always")
def _put_lit(out, o, lits, at, i):
    """Copy the format's literal piece ``i`` (``lits[at[i]:at[i + 1]]``) to ``out[o]``; return the next offset."""
    return _put(out, o, lits, at[i], at[i + 1] - at[i])


@njit(cache=True, fastmath=False, inline="always")
def _put_f8(out, o, one, ob, x):
    """Copy the 8 bytes of the float ``x`` (through ``one``, a 1-float scratch viewed as ``ob``) to ``out[o]``."""
    one[0] = x
    return _put(out, o, ob, 0, 8)


@njit(cache=True, fastmath=False)
def canonical_motion(kind, first, count, xp, fx, fy, par, radii, lits, at):
    """The canonical bytes (``safety.world._raw_bytes``, the digest's form) of every obstacle of a
    model's motion arrays (``safety.world._motion``; predictions without growth), one after the
    other: the same bytes as the generic encoder, written in one pass. ``radii`` each obstacle's
    radius; ``lits`` the format's literal pieces, piece ``i`` is ``lits[at[i]:at[i + 1]]``
    (``safety.world._PIECES``); numbers are this machine's float64 bytes (little-endian: the
    caller checks). A linear prediction is ``par = (0, px, py, vx, vy)``, a sampled one knots
    ``xp`` (its times), values ``(fx, fy)`` (its samples) and tail velocity ``par[3:5]``, a periodic
    one its closed path's vertices less the last (the first again), phase ``par[0]``, speed ``par[1]``.
    The buffer holds any model: at most 160 bytes per obstacle besides its 24 per knot."""
    N = kind.shape[0]
    K = fx.shape[0]
    pos = np.empty(2 * K)              # the values as (x, y) rows, the samples' own layout
    for q in range(K):
        pos[2 * q] = fx[q]
        pos[2 * q + 1] = fy[q]
    pb = pos.view(np.uint8)
    xb = xp.view(np.uint8)
    out = np.empty(N * 160 + 24 * K + lits.shape[0], np.uint8)
    one = np.empty(1)
    ob = one.view(np.uint8)
    o = 0
    for i in range(N):
        k = kind[i]
        if k == 0:      # {kind:slinear;position:a(2,) p radius:f r velocity:a(2,) v }
            o = _put_lit(out, o, lits, at, 0)
            o = _put_f8(out, o, one, ob, par[i, 1])
            o = _put_f8(out, o, one, ob, par[i, 2])
            o = _put_lit(out, o, lits, at, 1)
            o = _put_f8(out, o, one, ob, radii[i])
            o = _put_lit(out, o, lits, at, 2)
            o = _put_f8(out, o, one, ob, par[i, 3])
            o = _put_f8(out, o, one, ob, par[i, 4])
        elif k == 1:    # {kind:ssampled;positions:a(n, 2) .. radius:f r tail_velocity:a(2,) v times:a(n,) .. }
            n = count[i]
            o = _put_lit(out, o, lits, at, 4)
            o = _put_int(out, o, n)
            o = _put_lit(out, o, lits, at, 5)
            o = _put(out, o, pb, 16 * first[i], 16 * n)
            o = _put_lit(out, o, lits, at, 1)
            o = _put_f8(out, o, one, ob, radii[i])
            o = _put_lit(out, o, lits, at, 6)
            o = _put_f8(out, o, one, ob, par[i, 3])
            o = _put_f8(out, o, one, ob, par[i, 4])
            o = _put_lit(out, o, lits, at, 7)
            o = _put_int(out, o, n)
            o = _put_lit(out, o, lits, at, 8)
            o = _put(out, o, xb, 8 * first[i], 8 * n)
        else:           # {kind:speriodic;phase:f ph radius:f r speed:f sp vertices:a(n, 2) .. }
            n = count[i] - 1
            o = _put_lit(out, o, lits, at, 9)
            o = _put_f8(out, o, one, ob, par[i, 0])
            o = _put_lit(out, o, lits, at, 1)
            o = _put_f8(out, o, one, ob, radii[i])
            o = _put_lit(out, o, lits, at, 10)
            o = _put_f8(out, o, one, ob, par[i, 1])
            o = _put_lit(out, o, lits, at, 11)
            o = _put_int(out, o, n)
            o = _put_lit(out, o, lits, at, 5)
            o = _put(out, o, pb, 16 * first[i], 16 * n)
        o = _put_lit(out, o, lits, at, 3)
    return out[:o]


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
    rising = True                  # t nondecreasing (NaN counts as not): a sweep finds each interval
    for g in range(1, G):
        if not t[g] >= t[g - 1]:
            rising = False
            break
    for i in range(N):
        a = first[i]
        b = a + count[i]
        j = -1
        if kind[i] == 1 and rising:   # _interp_at's branches and formula, the interval found by the sweep
            tf = par[i, 0]             # and each interval's two slopes computed once (the same values)
            j = a
            js = -1
            sx = sy = 0.0
            for g in range(G):
                tt = t[g]
                if tt > tf:
                    d = tt - tf
                    out[i, g, 0] = par[i, 1] + d * par[i, 3]
                    out[i, g, 1] = par[i, 2] + d * par[i, 4]
                elif tt < xp[a]:
                    out[i, g, 0] = fx[a]
                    out[i, g, 1] = fy[a]
                elif not tt < xp[b - 1]:
                    out[i, g, 0] = fx[b - 1]
                    out[i, g, 1] = fy[b - 1]
                else:
                    while not tt < xp[j + 1]:   # xp[j] <= tt: j only passes knots at or before tt
                        j += 1
                    if xp[j] == tt:
                        out[i, g, 0] = fx[j]
                        out[i, g, 1] = fy[j]
                    else:
                        if js != j:
                            sx = (fx[j + 1] - fx[j]) / (xp[j + 1] - xp[j])
                            sy = (fy[j + 1] - fy[j]) / (xp[j + 1] - xp[j])
                            js = j
                        out[i, g, 0] = sx * (tt - xp[j]) + fx[j]
                        out[i, g, 1] = sy * (tt - xp[j]) + fy[j]
            continue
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
def pack_motion(kind, first, count, xp, fx, fy, par):
    """The packed traces of the built-in predictions (``safety.checker._Pack``) from a model's
    motion arrays (:func:`grid_positions`' layout), in one pass, as their ``trace_pieces``: a sampled
    trace's segments are its consecutive knots (travelled during ``[xp[q], xp[q + 1]]``), then the
    tail ray from the last knot; a linear one is a ray from ``t = 0``; a periodic one is every edge of
    its closed path, always ahead (``-inf, inf``), and a motionless ray at the first vertex - or, not
    moving, the one point ``b(0)`` and no edge. Returns ``(ta, tb, a, b, starts, counts, owners,
    box_lo, box_hi, ray_t, ray_o, ray_v)``: the boxes are each obstacle's segment end points'
    extremes (exact: a minimum of copies)."""
    N = kind.shape[0]
    S = 0
    K = 0
    for i in range(N):
        if count[i] >= 2 and not (kind[i] == 2 and par[i, 1] == 0.0):
            S += count[i] - 1
            K += 1
    ta = np.empty(S)
    tb = np.empty(S)
    a = np.empty((S, 2))
    b = np.empty((S, 2))
    starts = np.empty(K, np.int64)
    counts = np.empty(K, np.int64)
    owners = np.empty(K, np.int64)
    lo = np.empty((K, 2))
    hi = np.empty((K, 2))
    ray_t = np.zeros(N)
    ray_o = np.empty((N, 2))
    ray_v = np.empty((N, 2))
    s = 0
    k = 0
    for i in range(N):
        n = count[i] - 1 if count[i] >= 2 else 0
        periodic = kind[i] == 2
        if periodic and par[i, 1] == 0.0:
            n = 0                   # a motionless periodic prediction: its trace is one point
        if n > 0:
            starts[k] = s
            counts[k] = n
            owners[k] = i
            lx = np.inf
            ly = np.inf
            hx = -np.inf
            hy = -np.inf
            for q in range(n):
                j = first[i] + q
                ta[s + q] = -np.inf if periodic else xp[j]
                tb[s + q] = np.inf if periodic else xp[j + 1]
                a[s + q, 0] = fx[j]
                a[s + q, 1] = fy[j]
                b[s + q, 0] = fx[j + 1]
                b[s + q, 1] = fy[j + 1]
                lx = min(lx, fx[j], fx[j + 1])
                ly = min(ly, fy[j], fy[j + 1])
                hx = max(hx, fx[j], fx[j + 1])
                hy = max(hy, fy[j], fy[j + 1])
            lo[k, 0] = lx
            lo[k, 1] = ly
            hi[k, 0] = hx
            hi[k, 1] = hy
            s += n
            k += 1
        if kind[i] == 1:
            last = first[i] + count[i] - 1
            ray_t[i] = xp[last]
            ray_o[i, 0] = fx[last]
            ray_o[i, 1] = fy[last]
        elif periodic and n > 0:
            ray_o[i, 0] = fx[first[i]]      # the first vertex, with a motionless ray
            ray_o[i, 1] = fy[first[i]]
        elif periodic:                      # the one point b(0), at arc phase mod length
            x = par[i, 0] % par[i, 2]
            ray_o[i, 0], j = _interp_at(x, xp, fx, first[i], first[i] + count[i], -1)
            ray_o[i, 1] = _interp_at(x, xp, fy, first[i], first[i] + count[i], j)[0]
        else:
            ray_o[i, 0] = par[i, 1]
            ray_o[i, 1] = par[i, 2]
        ray_v[i, 0] = par[i, 3]
        ray_v[i, 1] = par[i, 4]
    return ta, tb, a, b, starts, counts, owners, lo, hi, ray_t, ray_o, ray_v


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
    return norm(px - (ax + s * ux), py - (ay + s * uy))


@njit(cache=True, fastmath=False)
def _trace_distance(i, px, py, ts, enough, ray_t, ray_o, ray_v, ray_dir, seg_first, seg_count, box_lo, box_hi,
                    seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo, ch_hi, qR=0.0, qm=-np.inf):
    """Exact distance (T2) from ``p`` to obstacle ``i``'s trace after ``ts`` - its tail ray, and its
    segments (clipped at ``ts``) unless their bounding box is farther than ``enough``, whose box
    distance (a lower bound above ``enough``) may then stand for it."""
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
    d = norm(qx - s * ray_dir[i, 0], qy - s * ray_dir[i, 1])
    if d - qR <= qm:
        return d
    if seg_count[i] > 0:
        gx = max(box_lo[i, 0] - px, px - box_hi[i, 0], 0.0)
        gy = max(box_lo[i, 1] - py, py - box_hi[i, 1], 0.0)
        lb = norm(gx, gy)
        if lb > enough:
            if lb < d:
                d = lb
        else:
            f0 = seg_first[i]
            f1 = f0 + seg_count[i]
            nc = (seg_count[i] + CHUNK - 1) // CHUNK          # chunks of CHUNK segments
            ns = (nc + CHUNK - 1) // CHUNK                     # super chunks of CHUNK chunks
            s0 = ch_first[i]                                   # their boxes: the super chunks', then the chunks'
            c0 = s0 + ns
            low = np.inf          # the least box distance of the parts left out for being beyond ``enough``
            for sc in range(ns):
                for c in range(sc * CHUNK - 1, min((sc + 1) * CHUNK, nc)):
                    # c = sc CHUNK - 1 stands for the super chunk's own box, then its chunks
                    m = s0 + sc if c == sc * CHUNK - 1 else c0 + c
                    hx = max(ch_lo[m, 0] - px, px - ch_hi[m, 0], 0.0)
                    hy = max(ch_lo[m, 1] - py, py - ch_hi[m, 1], 0.0)
                    lc = norm(hx, hy)
                    # a box farther than the best distance so far (by more than any rounding of the
                    # distances: 1e-9 m) holds no nearer segment: leaving it out keeps d exactly as is;
                    # one farther than ``enough``: its box distance, a lower bound above enough, may stand
                    # for it (as the whole box does above) - d stays exact whenever it is <= enough
                    if lc > d + 1e-9 or lc > enough:
                        if lc <= d + 1e-9 and lc < low:
                            low = lc
                        if c == sc * CHUNK - 1:
                            break         # the whole super chunk
                        continue
                    if c == sc * CHUNK - 1:
                        continue          # the super chunk is near: look at its chunks
                    for k in range(f0 + c * CHUNK, min(f0 + (c + 1) * CHUNK, f1)):
                        ta = seg_ta[k]
                        tb = seg_tb[k]
                        if not tb > ts:
                            continue
                        ax = seg_a[k, 0]
                        ay = seg_a[k, 1]
                        bx = seg_b[k, 0]
                        by = seg_b[k, 1]
                        if ta < ts and ta > -np.inf:
                            f = (ts - ta) / (tb - ta)
                            ax = ax + f * (bx - ax)
                            ay = ay + f * (by - ay)
                        e = _seg_dist(px, py, ax, ay, bx, by)
                        if e < d:
                            d = e
                            if d - qR <= qm:
                                return d
            if low < d:
                d = low
    return d


@njit(cache=True, fastmath=False)
def chunk_boxes(seg_first, seg_count, seg_a, seg_b):
    """The rest phase's second and third broad phases (:func:`_trace_distance`): boxes of every
    obstacle's segments in chunks of :data:`CHUNK` consecutive segments, and of its chunks in super
    chunks of ``CHUNK`` chunks. ``ch_first[i]``: the first of obstacle i's boxes in ``ch_lo``,
    ``ch_hi`` (M, 2) - its super chunks' boxes, then its chunks' - each its segments' end points'
    extremes (exact: a minimum of copies)."""
    N = seg_first.shape[0]
    ch_first = np.zeros(N, np.int64)
    M = 0
    for i in range(N):
        ch_first[i] = M
        nc = (seg_count[i] + CHUNK - 1) // CHUNK
        M += nc + (nc + CHUNK - 1) // CHUNK
    lo = np.empty((M, 2))
    hi = np.empty((M, 2))
    for i in range(N):
        f0 = seg_first[i]
        f1 = f0 + seg_count[i]
        nc = (seg_count[i] + CHUNK - 1) // CHUNK
        ns = (nc + CHUNK - 1) // CHUNK
        for sc in range(ns):
            s_ = ch_first[i] + sc
            lo[s_, 0] = np.inf
            lo[s_, 1] = np.inf
            hi[s_, 0] = -np.inf
            hi[s_, 1] = -np.inf
        for c in range(nc):
            m = ch_first[i] + ns + c
            lx = np.inf
            ly = np.inf
            ux = -np.inf
            uy = -np.inf
            for k in range(f0 + c * CHUNK, min(f0 + (c + 1) * CHUNK, f1)):
                lx = min(lx, seg_a[k, 0], seg_b[k, 0])
                ly = min(ly, seg_a[k, 1], seg_b[k, 1])
                ux = max(ux, seg_a[k, 0], seg_b[k, 0])
                uy = max(uy, seg_a[k, 1], seg_b[k, 1])
            lo[m, 0] = lx
            lo[m, 1] = ly
            hi[m, 0] = ux
            hi[m, 1] = uy
            s_ = ch_first[i] + c // CHUNK
            lo[s_, 0] = min(lo[s_, 0], lx)
            lo[s_, 1] = min(lo[s_, 1], ly)
            hi[s_, 0] = max(hi[s_, 0], ux)
            hi[s_, 1] = max(hi[s_, 1], uy)
    return ch_first, lo, hi


@njit(cache=True, fastmath=False)
def _rest_clearance(px, py, ts, R, margin, ray_t, ray_o, ray_v, ray_dir, seg_first, seg_count, box_lo, box_hi,
                    seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo, ch_hi):
    """min over obstacles of (trace distance after ts) - R_i; a lower bound above the margin may replace it."""
    best = np.inf
    for i in range(R.shape[0]):
        if R[i] == -np.inf:
            continue              # the passive notion: nothing to clear at rest
        c = _trace_distance(i, px, py, ts, R[i] + margin, ray_t, ray_o, ray_v, ray_dir, seg_first, seg_count,
                            box_lo, box_hi, seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo, ch_hi) - R[i]
        if c < best:
            best = c
    return best


@njit(cache=True, fastmath=False)
def _rest_fails(px, py, ts, R, margin, hot, ray_t, ray_o, ray_v, ray_dir, seg_first, seg_count, box_lo, box_hi,
                seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo, ch_hi):
    """:func:`_rest_clearance` for a verdict: (True, -) as soon as one obstacle's rest clearance is
    ``<= margin`` - trying ``hot[0]`` (the last one that failed) first -, else (False, the clearance)."""
    N = R.shape[0]
    best = np.inf
    for jj in range(N + 1):
        if jj == 0:
            i = hot[0]
            if i < 0 or i >= N:
                continue
        else:
            i = jj - 1
            if i == hot[0]:
                continue
        if R[i] == -np.inf:
            continue              # the passive notion: nothing to clear at rest
        c = _trace_distance(i, px, py, ts, R[i] + margin, ray_t, ray_o, ray_v, ray_dir, seg_first, seg_count,
                            box_lo, box_hi, seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo, ch_hi, R[i], margin) - R[i]
        if c <= margin:
            hot[0] = i
            return True, c
        if c < best:
            best = c
    return False, best


@njit(cache=True, fastmath=False)
def rest_distances(px, py, ts, ray_t, ray_o, ray_v, ray_dir, seg_first, seg_count, box_lo, box_hi,
                   seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo, ch_hi):
    """Every obstacle's exact trace distance after ``ts`` from ``p`` (for certificates)."""
    (ray_t, ray_o, ray_v, ray_dir, seg_first, seg_count, box_lo, box_hi, seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo,
     ch_hi) = borrowed((ray_t, ray_o, ray_v, ray_dir, seg_first, seg_count, box_lo, box_hi, seg_ta, seg_tb, seg_a, seg_b,
                        ch_first, ch_lo, ch_hi))   # see borrowed
    N = ray_t.shape[0]
    out = np.empty(N)
    for i in range(N):
        out[i] = _trace_distance(i, px, py, ts, np.inf, ray_t, ray_o, ray_v, ray_dir, seg_first, seg_count,
                                 box_lo, box_hi, seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo, ch_hi)
    return out


@njit(cache=True, fastmath=False, inline="always")
def period_control(period, nfirst, fx, fy, k, sx, sy, brake, vx, vy, a, dt):
    """Control of period ``period`` of the path "``(fx, fy)`` for ``nfirst`` periods, ``(sx, sy)`` for
    ``k``, then (``brake``) brake to rest": ``(moving, ux, uy, last)``. The brake is
    ``-(c / |v|) v`` with ``c = min(a, |v| / dt)`` and numpy's ``hypot`` (``integrate``'s arithmetic);
    ``last``: this brake period lands at rest."""
    if period < nfirst:
        return True, fx, fy, False
    if period < nfirst + k:
        return True, sx, sy, False
    if brake:
        speed = math.hypot(vx, vy)
        if speed > 0.0:
            c = min(a, speed / dt)
            return True, -(c / speed) * vx, -(c / speed) * vy, speed <= a * dt
    return False, 0.0, 0.0, False


@njit(cache=True, fastmath=False, inline="always")
def period_end(px, py, vx, vy, ux, uy, dt, last):
    """The period's end state exactly as ``zoh_step`` (rest snap; the last brake lands at rest)."""
    npx = px + vx * dt + 0.5 * ux * dt * dt
    npy = py + vy * dt + 0.5 * uy * dt * dt
    nvx = vx + ux * dt
    nvy = vy + uy * dt
    if last or snaps(vx, vy, ux, uy, nvx, nvy, dt):
        nvx = 0.0
        nvy = 0.0
    return npx, npy, nvx, nvy


@njit(cache=True, fastmath=False, inline="always")
def _vertex_extremes(p, v, u, dt, lo, hi):
    """``(lo, hi)`` widened by the vertex of one axis's parabola ``p + v t + u t^2 / 2`` when it lies
    inside the period (``0 < -v/u < dt``): with the end points, the axis's exact extremes (T3)."""
    if u != 0.0:
        tv = -v / u
        if 0.0 < tv < dt:
            x = p + v * tv + 0.5 * u * tv * tv
            lo = min(lo, x)
            hi = max(hi, x)
    return lo, hi


@njit(cache=True, fastmath=False, inline="always")
def _sample(px, py, vx, vy, ux, uy, tau):
    """Position and speed ``tau`` into a period: ``p + v tau + u tau^2 / 2``, ``|v + u tau|``."""
    return (px + vx * tau + 0.5 * ux * (tau * tau), py + vy * tau + 0.5 * uy * (tau * tau),
            norm(vx + ux * tau, vy + uy * tau))


@njit(cache=True, fastmath=False)
def _cull_one(i, px, py, S, D, g0, G, B, w, R, rho, margin, h):
    """:func:`cull`'s bound for obstacle ``i`` (stopping once it is at most the margin)."""
    lb = np.inf
    e_prev = norm(B[i, g0, 0] - px, B[i, g0, 1] - py) - rho[i, g0]
    for g in range(1, G):
        e = norm(B[i, g0 + g, 0] - px, B[i, g0 + g, 1] - py) - rho[i, g0 + g] - min(S * (g * h), D)
        b = 0.5 * (e_prev + e - (S + w[i]) * h) - R[i]
        e_prev = e
        if b < lb:
            lb = b
            if lb <= margin:
                break
    return lb


@njit(cache=True, fastmath=False)
def cull(px, py, S, D, g0, G, B, w, R, rho, margin, h, act):
    """Broad phase (T8) for every path from ``p`` whose speed stays ``<= S`` and whose displacement
    stays ``<= D``: on the samples ``g = 0 .. G-1`` (grid columns ``g0 + g``),
    ``|p(t_g) - b_i(t_g)| >= e_g = |b_i(t_g) - p| - min(S g h, D)``, so every interval bound of obstacle
    ``i`` is at least ``min_g (e_g + e_{g+1} - (S + w_i) h) / 2 - R_i``. Obstacles whose bound exceeds
    the margin are left out; the others are written to ``act``. ``rho[i, col]``: the growth of
    obstacle ``i``'s radius at that column, subtracted from every distance (T10; 0 without growth). Returns (number kept, least bound of
    those left out - ``inf`` if none): the caller folds that bound into every clearance it reports."""
    N = R.shape[0]
    n = 0
    low = np.inf
    for i in range(N):
        lb = _cull_one(i, px, py, S, D, g0, G, B, w, R, rho, margin, h)
        if lb > margin:
            if lb < low:
                low = lb
        else:
            act[n] = i
            n += 1
    return n, low


@njit(cache=True, fastmath=False)
def window_boxes(B, rho, g0, G):
    """Each obstacle's box over grid columns ``g0 .. g0 + G - 1`` and its largest radius growth there:
    rows ``(x_lo, y_lo, x_hi, y_hi, rho_max)`` (exact: extremes of copies), for :func:`cull_boxed`."""
    N = B.shape[0]
    out = np.empty((N, 5))
    for i in range(N):
        xlo = np.inf
        ylo = np.inf
        xhi = -np.inf
        yhi = -np.inf
        r = 0.0
        for g in range(g0, g0 + G):
            xlo = min(xlo, B[i, g, 0])
            ylo = min(ylo, B[i, g, 1])
            xhi = max(xhi, B[i, g, 0])
            yhi = max(yhi, B[i, g, 1])
            r = max(r, rho[i, g])
        out[i, 0] = xlo
        out[i, 1] = ylo
        out[i, 2] = xhi
        out[i, 3] = yhi
        out[i, 4] = r
    return out


#: What :func:`cull_boxed`'s box bound gives away against the rounding of :func:`cull`'s own
#: bounds [m] (those round within ~1e-10 m inside the limits, T9).
BOX_SLACK = 1e-6


@njit(cache=True, fastmath=False)
def cull_boxed(px, py, S, D, g0, G, B, w, R, rho, margin, h, act, wb):
    """:func:`cull`'s result, exactly, with fewer bounds computed: with ``wb`` the obstacles' boxes over
    (at least) the columns :func:`cull` reads (:func:`window_boxes`), every one of obstacle ``i``'s
    sample bounds is at least ``LB_i = |p - box_i| - rho_max_i - D - (S + w_i) h / 2 - R_i`` (each
    ``e_g >= |p - box_i| - rho_max_i - D``), less :data:`BOX_SLACK` for rounding. An obstacle with
    ``LB_i`` above the margin and no less than the least bound kept out so far is left out without
    its bound: it is left out by :func:`cull` too, and cannot lower the least bound it reports. The
    obstacle of least ``LB_i`` above the margin is bounded first, so that most of the others can be.
    Without boxes (``wb`` of another length than the obstacles: a single check) it is :func:`cull`."""
    N = R.shape[0]
    if wb.shape[0] != N:
        return cull(px, py, S, D, g0, G, B, w, R, rho, margin, h, act)
    lbs = np.empty(N)
    seed = -1
    seed_lb = np.inf
    for i in range(N):
        gx = max(wb[i, 0] - px, px - wb[i, 2], 0.0)
        gy = max(wb[i, 1] - py, py - wb[i, 3], 0.0)
        lbs[i] = norm(gx, gy) - wb[i, 4] - D - 0.5 * (S + w[i]) * h - R[i] - BOX_SLACK
        if lbs[i] > margin and (seed < 0 or lbs[i] < lbs[seed]):
            seed = i
    low = np.inf
    if seed >= 0:
        seed_lb = _cull_one(seed, px, py, S, D, g0, G, B, w, R, rho, margin, h)
        if seed_lb > margin:
            low = seed_lb
    n = 0
    for i in range(N):
        if lbs[i] > margin and lbs[i] >= low:
            continue
        lb = seed_lb if i == seed else _cull_one(i, px, py, S, D, g0, G, B, w, R, rho, margin, h)
        if lb > margin:
            if lb < low:
                low = lb
        else:
            act[n] = i
            n += 1
    return n, low


@njit(cache=True, fastmath=False)
def _int(x):
    """The integer ``x`` as a plain int64, not a literal: numba compiles a function once per pattern of
    literal arguments, so the constant counts and flags passed to :func:`moving_phase` go through
    :func:`_int` / :func:`_flag` and its two callers share one compiled version (the first call's
    compile time, docs/choices.md)."""
    return x + 0


@njit(cache=True, fastmath=False)
def _flag(x):
    """The flag ``x`` as a plain boolean, not a literal (:func:`_int`)."""
    return x != 0


@njit(cache=True, fastmath=False)
def moving_phase(px, py, vx, vy, nfirst, fx, fy, k, sx, sy, brake, a, dt, m, margin, B, g0, G, w, R, rho,
                 act, nact, work, qbuf, info, clr, has_ws, ws, rad, st, lbs):
    """The moving phase of one path, with early exit: ``(fx, fy)`` for ``nfirst`` periods, ``(sx, sy)``
    for ``k`` periods, then (``brake``) braking to rest. Robot time ``t_g = g h`` meets grid column
    ``g0 + g``; obstacles ``act[:nact]`` only; ``clr`` the bound so far; ``work`` (3, N) and ``qbuf``
    (m + 1, 3) scratch; on an obstacle failure ``info`` receives (obstacle, interval index). Every
    distance is less ``rho[i, column]``, the growth of the obstacle's radius then (T10), and ``w``
    holds speed bound plus growth rate (the Lipschitz constant of the clearance's obstacle part).

    Period by period, each obstacle is first tested over the whole period: with ``L'`` the larger
    end-point speed (robot speed is convex on a period), every distance in the period is at least
    ``M = (d_start + d_end - (L' + w) dt) / 2``, so every one of its ``m`` interval bounds is at least
    ``M - (L' + w) h / 2 - R``. When that exceeds the margin (plus 1e-9 against rounding) it stands
    for those bounds (a lower bound of them: a reported clearance may be lower than ``c(e)``, never
    higher); otherwise the ``m`` interval bounds of T1 are computed. Verdicts and failure times are
    those of the interval bounds, checked in time order, each period's walls first (a wall failure
    dates from the period's start, as the vectorised ``failure_times`` has it).

    The static polygons of ``st`` (:class:`safety.static.StaticIndex`) count like one more obstacle
    with ``w = 0``, ``R = r_A`` and the signed distance for the distance (T15): the whole-period test,
    then the interval bounds when it does not decide; their failures are dated the same way (and
    not memorised in ``info``). The signed distances are capped at ``pad``, more than any bound
    can need to exceed the margin (a capped value never turns a passing bound into a failing one).

    ``lbs`` (empty: none): a lower bound on each obstacle's whole-period and interval bounds along
    the path, with ``act[:nact]`` in increasing order of it; after each period the obstacles whose
    bound is at least ``clr`` so far are left out: none of their later bounds could lower ``clr``
    (which only falls) or fail, so the verdict, the clearance and the failure time are the same.

    Returns ``(status, clr, fail_t, x, y, vx, vy, periods)``: status 0 = passed (``clr > margin``;
    ``x, y, vx, vy`` the end state after ``periods``), 1 = a bound ``<= margin`` (``fail_t`` the start of
    the failing interval, or of the period whose walls fail), 2 = the path needs more than ``G`` samples."""
    h = dt / m
    has_st = st[0].shape[0] > 0
    pad = np.inf
    sd_prev = np.inf
    if has_st:
        # a speed bound of the whole path: every period's control has norm <= max(a, |f|)
        top = norm(vx, vy) + (nfirst + k + 1) * max(a, norm(fx, fy)) * dt
        pad = rad + abs(margin) + 1.0 + top * (dt + h)
        sd_prev = sd_point(px, py, pad, st)
    for ii in range(nact):
        i = act[ii]
        work[0, i] = norm(px - B[i, g0, 0], py - B[i, g0, 1]) - rho[i, g0]
    g = 0
    period = 0
    xlo = px
    xhi = px
    ylo = py
    yhi = py
    sp_prev = norm(vx, vy)
    while True:
        moving, ux, uy, last = period_control(period, nfirst, fx, fy, k, sx, sy, brake, vx, vy, a, dt)
        if not moving:
            break
        if g + m >= G:
            return 2, clr, 0.0, px, py, vx, vy, period   # grid too short
        npx, npy, nvx, nvy = period_end(px, py, vx, vy, ux, uy, dt, last)
        # walls first: the extremes of the path so far (end points and each parabola's vertex); a wall
        # failure dates from the period's start, before any obstacle failure inside the period
        if has_ws:
            xlo = min(xlo, npx)
            xhi = max(xhi, npx)
            ylo = min(ylo, npy)
            yhi = max(yhi, npy)
            xlo, xhi = _vertex_extremes(px, vx, ux, dt, xlo, xhi)
            ylo, yhi = _vertex_extremes(py, vy, uy, dt, ylo, yhi)
            wc = min(xlo - rad - ws[0], ylo - rad - ws[1], ws[2] - xhi - rad, ws[3] - yhi - rad)
            if wc < clr:
                clr = wc
            if clr <= margin:
                return 1, clr, period * dt, px, py, vx, vy, period
        sp_end = norm(nvx, nvy)
        Lp = max(sp_prev, sp_end)
        col_end = g0 + g + m
        fine = False
        st_fine = False
        sd_end = np.inf
        if has_st:                   # the polygons' whole-period test (w = 0)
            sd_end = sd_point(npx, npy, pad, st)
            low = 0.5 * (sd_prev + sd_end - Lp * dt) - rad - 0.5 * Lp * h
            if low > margin + 1e-9:
                if low < clr:
                    clr = low
            else:
                st_fine = True
                fine = True
        for ii in range(nact):       # the whole-period test
            i = act[ii]
            d_end = norm(npx - B[i, col_end, 0], npy - B[i, col_end, 1]) - rho[i, col_end]
            work[1, i] = d_end
            lw = Lp + w[i]
            low = 0.5 * (work[0, i] + d_end - lw * dt) - R[i] - 0.5 * lw * h
            if low > margin + 1e-9:
                work[2, i] = 0.0
                if low < clr:
                    clr = low
            else:
                work[2, i] = 1.0
                fine = True
        if fine:                     # the interval bounds of the obstacles that need them
            qbuf[0, 0] = px
            qbuf[0, 1] = py
            qbuf[0, 2] = sp_prev
            for sub in range(1, m):
                qbuf[sub, 0], qbuf[sub, 1], qbuf[sub, 2] = _sample(px, py, vx, vy, ux, uy, sub * h)
            qbuf[m, 2] = sp_end
            first_bad = m + 1
            bad_i = -1
            for ii in range(nact):
                i = act[ii]
                if work[2, i] == 0.0:
                    continue
                d0 = work[0, i]
                for sub in range(1, min(m + 1, first_bad)):
                    if sub < m:
                        d1 = (norm(qbuf[sub, 0] - B[i, g0 + g + sub, 0], qbuf[sub, 1] - B[i, g0 + g + sub, 1])
                              - rho[i, g0 + g + sub])
                    else:
                        d1 = work[1, i]
                    bound = 0.5 * (d0 + d1 - (max(qbuf[sub - 1, 2], qbuf[sub, 2]) + w[i]) * h) - R[i]
                    d0 = d1
                    if bound <= margin:
                        first_bad = sub
                        bad_i = i
                        break
                    if bound < clr:
                        clr = bound
            if st_fine:              # the polygons' interval bounds, up to the first failure so far
                d0 = sd_prev
                for sub in range(1, min(m + 1, first_bad)):
                    d1 = sd_point(qbuf[sub, 0], qbuf[sub, 1], pad, st) if sub < m else sd_end
                    bound = 0.5 * (d0 + d1 - max(qbuf[sub - 1, 2], qbuf[sub, 2]) * h) - rad
                    d0 = d1
                    if bound <= margin:
                        first_bad = sub
                        bad_i = -1
                        break
                    if bound < clr:
                        clr = bound
            if first_bad <= m:
                info[0] = bad_i
                info[1] = g + first_bad - 1
                return 1, margin, period * dt + (first_bad - 1) * h, px, py, vx, vy, period
        for ii in range(nact):
            i = act[ii]
            work[0, i] = work[1, i]
        if lbs.shape[0] > 0:
            while nact > 0 and lbs[act[nact - 1]] >= clr:
                nact -= 1
        g += m
        sp_prev = sp_end
        sd_prev = sd_end
        px, py, vx, vy = npx, npy, nvx, nvy
        period += 1
    if has_ws and period == 0:
        wc = min(px - rad - ws[0], py - rad - ws[1], ws[2] - px - rad, ws[3] - py - rad)
        if wc < clr:
            clr = wc
        if clr <= margin:
            return 1, clr, 0.0, px, py, vx, vy, period
    if has_st and period == 0:        # at rest from the start: the disk's exact clearance
        wc = sd_prev - rad
        if wc < clr:
            clr = wc
        if clr <= margin:
            return 1, clr, 0.0, px, py, vx, vy, period
    return 0, clr, np.inf, px, py, vx, vy, period


@njit(cache=True, fastmath=False)
def _probe(px, py, vx, vy, k, sx, sy, a, dt, m, margin, B, g0, G, w, R, rho, i, gq, period0=0):
    """Is the T1 bound of some interval ``gq - 2 .. gq + 2`` of maneuver "``(sx, sy)`` for ``k`` periods,
    then brake" against obstacle ``i`` at most the margin? The arithmetic of :func:`moving_phase`
    (periods integrated up to the ones holding those intervals), so a True is a genuine failure of
    the maneuver. Used with the interval where the same maneuver failed from the previous candidate
    state (a neighbouring state: the failure moves by a sample or two, if at all)."""
    h = dt / m
    glo = max(gq - 2, 0)
    ghi = min(gq + 2, G - 2)
    period = period0
    while True:
        moving, ux, uy, last = period_control(period, 0, 0.0, 0.0, k, sx, sy, True, vx, vy, a, dt)
        if not moving:
            return False                     # at rest before those intervals
        npx, npy, nvx, nvy = period_end(px, py, vx, vy, ux, uy, dt, last)
        p0 = period * m
        if p0 + m > glo:
            for sub in range(m):             # interval p0 + sub: samples sub and sub + 1 of this period
                g = p0 + sub
                if g < glo:
                    continue
                if g > ghi:
                    return False
                if sub == 0:
                    x0, y0, s0 = px, py, norm(vx, vy)
                else:
                    x0, y0, s0 = _sample(px, py, vx, vy, ux, uy, sub * h)
                if sub + 1 < m:
                    x1, y1, s1 = _sample(px, py, vx, vy, ux, uy, (sub + 1) * h)
                else:
                    x1, y1, s1 = npx, npy, norm(nvx, nvy)
                d0 = norm(x0 - B[i, g0 + g, 0], y0 - B[i, g0 + g, 1]) - rho[i, g0 + g]
                d1 = norm(x1 - B[i, g0 + g + 1, 0], y1 - B[i, g0 + g + 1, 1]) - rho[i, g0 + g + 1]
                if 0.5 * (d0 + d1 - (max(s0, s1) + w[i]) * h) - R[i] <= margin:
                    return True
        px, py, vx, vy = npx, npy, nvx, nvy
        period += 1


@njit(cache=True, fastmath=False)
def _stop_point(px, py, vx, vy, k, sx, sy, a, dt, m, G, period0):
    """Where maneuver "``(sx, sy)`` for ``k`` periods, then brake" comes to rest, and after how many
    periods: the period arithmetic of :func:`moving_phase` (bit for bit) without its samples.
    ``ok`` False when the path needs more than ``G`` samples (then :func:`moving_phase` reports it).
    ``(px, py, vx, vy)`` is the state after ``period0`` periods (e.g. the swerve prefix)."""
    period = period0
    while True:
        moving, ux, uy, last = period_control(period, 0, 0.0, 0.0, k, sx, sy, True, vx, vy, a, dt)
        if not moving:
            return px, py, period, True
        if (period + 1) * m >= G:
            return px, py, period, False
        px, py, vx, vy = period_end(px, py, vx, vy, ux, uy, dt, last)
        period += 1


#: The radius [m] of the ball around :func:`_stop_ball`'s closed-form stop point that holds the
#: iterated one: ten times the bound on a maneuver's accumulated rounding (T9, safety.limits).
STOP_BALL = 1e-6


@njit(cache=True, fastmath=False)
def _stop_ball(px, py, vx, vy, a, dt):
    """Where braking from ``(p, v)`` (``|v| = s > 0``) comes to rest in exact arithmetic, and an upper
    bound on its periods: ``n = ceil(s / (a dt))`` periods, the first ``n - 1`` at ``a`` (speeds
    ``s - i a dt``), the last from ``s_l = s - (n - 1) a dt <= a dt`` to rest, so the path runs
    ``L = dt sum_i s_i - (n - 1) a dt^2 / 2 + s_l dt / 2`` along ``v / s``. The iterated stop point
    (:func:`_stop_point`, rest snap and rounding) lies within :data:`STOP_BALL` of it and takes at
    most ``n + 1`` periods (T9; tests/test_kernel.py checks both)."""
    s = math.hypot(vx, vy)
    n = math.ceil(s / (a * dt))
    nf = n - 1.0
    L = dt * (nf * s - a * dt * (nf * (nf - 1.0) * 0.5)) - nf * (a * dt * dt * 0.5) + (s - nf * a * dt) * (dt * 0.5)
    return px + (vx / s) * L, py + (vy / s) * L, int(n) + 1


@njit(cache=True, fastmath=False)
def _rest_probe(px, py, vx, vy, k, a, dt, m, G, t0, latest, best_t, Rr, margin, i, ray_t, ray_o, ray_v, ray_dir,
                seg_first, seg_count, box_lo, box_hi, seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo, ch_hi):
    """Does maneuver "``k`` swerve periods, then brake", at ``(p, v)`` after its swerve (the prefix
    ``pre[j, k]`` of :func:`check_kernel`), fail at rest against obstacle ``i`` - proved without
    integrating the brake? At rest already (``v = 0``): the exact rest test at ``p`` from ``t0 + k dt``.
    Else a cheaper proof of the same failure: obstacle ``i``'s trace after a time no earlier than the
    stop, ``t0 + (k + n) dt`` (a later trace is a part of an earlier one), within ``margin -
    STOP_BALL`` of the closed-form stop point (:func:`_stop_ball`), so within ``margin`` of the
    iterated one; and the path fits the grid (``(k + n) m < G``), as :func:`_stop_point` then finds.
    With ``latest``, only a stop no later than ``best_t`` counts. True is a genuine failure; False
    proves nothing."""
    if Rr[i] == -np.inf:
        return False              # the passive notion: nothing to clear at rest
    if vx == 0.0 and vy == 0.0:
        ts = t0 + k * dt
        mg = margin
    else:
        px, py, n = _stop_ball(px, py, vx, vy, a, dt)
        if not ((k + n) * m < G and (not latest or (k + n) * dt <= best_t)):
            return False
        ts = t0 + (k + n) * dt
        mg = margin - STOP_BALL
    d = _trace_distance(i, px, py, ts, Rr[i] + mg, ray_t, ray_o, ray_v, ray_dir, seg_first, seg_count, box_lo, box_hi,
                        seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo, ch_hi, Rr[i], mg)
    return d - Rr[i] <= mg


#: The slack [m] of :func:`_covered`'s refutation: ten times the bound on a maneuver's accumulated
#: rounding (T9, safety.limits), as :data:`STOP_BALL`.
COVER_SLACK = 1e-6


@njit(cache=True, fastmath=False)
def _covered(px, py, vx, vy, a, h, g0, G, B, R, rho, Rr, margin, act, nact):
    """One test that refutes every maneuver of E(s) at once (T8): at robot time ``t`` every
    maneuver's position lies within ``a t^2 / 2`` of ``p + v t`` (its acceleration is at most
    ``a_max`` throughout - swerves, brakes, the last brake's landing, rest - so its displacement from
    the straight line is at most that). So when some obstacle ``i`` of ``act[:nact]`` at a grid time
    ``t = g h`` (column ``g0 + g``, ``g < G``) has ``|p + v t - b_i(t)| + a t^2 / 2 - rho_i(t) - R_i <=
    margin - COVER_SLACK``, every maneuver's exact clearance at ``t`` is at most ``margin -
    COVER_SLACK``, and the engine's test of each - a lower bound on the clearance over an interval
    holding ``t``, or at rest the distance to a trace that holds ``b_i(t)`` against ``Rr_i >= R_i +
    rho_i(t)``, each within rounding far below the slack - fails: the state is in ICS_E, as the
    maneuver-by-maneuver scan would find. Under the passive notion (``Rr_i = -inf``: no rest test)
    only times before the earliest possible stop count (``t < |v| / a``: every maneuver still moves,
    inside its moving phase). The scan over ``g`` stops where ``a t^2 / 2 - margin`` exceeds every ``R_i +
    rho_i`` (no obstacle can cover the disk any more)."""
    if nact == 0:
        return False
    t_moving = math.hypot(vx, vy) / a * (1.0 - 1e-9)     # every maneuver still moves before it
    big = -np.inf
    for q in range(nact):
        i = act[q]
        big = max(big, R[i] + rho[i, g0 + G - 1])
    for g in range(G):
        t = g * h
        s = 0.5 * a * t * t
        if s - margin > big:
            break
        cx = px + vx * t
        cy = py + vy * t
        for q in range(nact):
            i = act[q]
            if Rr[i] == -np.inf and not t < t_moving:
                continue                    # passive: a collision at rest is not the robot's
            d = math.hypot(cx - B[i, g0 + g, 0], cy - B[i, g0 + g, 1])
            if d + s - rho[i, g0 + g] - R[i] <= margin - COVER_SLACK:
                return True
    return False


@njit(cache=True, fastmath=False)
def reach(speed, a, dt, vmax, kmax):
    """Bounds (S, D) on the speed and the displacement of every maneuver of E(s) from a state of
    ``speed``: swerve period ends are ``<= v_max`` (admission) or ``<= |v| + k a dt``; a speed is
    convex on a period, so bounded by its ends; braking from ``S`` moves at most
    ``S^2 / (2 a) + a dt^2 / 8`` (the last, partial-deceleration period adds at most ``a dt^2 / 8``
    to the continuous stopping distance). Inflated by 1e-9 against rounding."""
    S = speed + a * dt * kmax
    if vmax > 0.0:
        S = min(S, max(speed, vmax * (1.0 + SPEED_RTOL)))
    D = S * dt * kmax + S * S / (2.0 * a) + a * dt * dt / 8.0
    return S * (1.0 + 1e-9), D * (1.0 + 1e-9)


@njit(cache=True, fastmath=False)
def _fill_prefix(state, pre, bad, j, ux, uy, dt, vmax, kmax):
    """:func:`check_kernel`'s swerve prefixes of direction ``j`` (control ``(ux, uy)``): ``pre[j, i]``
    the state after ``i`` periods of it (zoh_step's arithmetic, :func:`period_end`), ``bad[j]`` the
    first ``i`` whose end speed exceeds ``v_max`` (``kmax + 1``: none)."""
    px = state[0]
    py = state[1]
    vx = state[2]
    vy = state[3]
    pre[j, 0, 0] = px
    pre[j, 0, 1] = py
    pre[j, 0, 2] = vx
    pre[j, 0, 3] = vy
    bad[j] = kmax + 1
    for i in range(1, kmax + 1):
        px, py, vx, vy = period_end(px, py, vx, vy, ux, uy, dt, False)
        pre[j, i, 0] = px
        pre[j, i, 1] = py
        pre[j, i, 2] = vx
        pre[j, i, 3] = vy
        if vmax > 0.0 and bad[j] > kmax and math.hypot(vx, vy) > vmax * (1.0 + SPEED_RTOL):
            bad[j] = i


@njit(cache=True, fastmath=False)
def check_kernel(state, a, dt, vmax, rad, m, margin, units, order, B, g0, G, t0, w, R, rho, Rr, has_ws, ws, st,
                 ray_t, ray_o, ray_v, ray_dir, seg_first, seg_count, box_lo, box_hi, seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo, ch_hi,
                 mem, wb, latest=False):
    """Return (index into order of the first certified maneuver or -1, its clearance, maneuvers evaluated,
    latest failure time) for ``state`` at model time ``t0`` (grid column ``g0``; ``G`` samples from there
    bound every maneuver). ``rho``: the radii's growth on the grid; ``Rr``: ``r_A +`` each obstacle's
    largest radius ahead, what the rest phase must clear (``-inf``: the passive notion, no rest test).

    The broad phase (:func:`cull`) runs once the first maneuver has failed (a warm-started check
    usually needs no more), and then :func:`_covered` tries to refute every maneuver at once (the
    same result as refuting them one by one). ``mem[id]`` = (obstacle, interval) where maneuver ``id = j (K + 1) + k``
    last failed (-1: none), read and written: from a neighbouring state (the next candidate of a
    scan) that interval is probed first (:func:`_probe`), which decides most failures at once. With ``latest``, when no maneuver is certified, the last value is the
    latest first-failure time over E(s) (the schemes' best-effort rule; ``inf`` when one is certified,
    ``-inf`` without ``latest``)."""
    (units, order, B, w, R, rho, Rr, ws, st, ray_t, ray_o, ray_v, ray_dir, seg_first, seg_count, box_lo, box_hi, seg_ta,
     seg_tb, seg_a, seg_b, ch_first, ch_lo, ch_hi, mem, wb) = borrowed((units, order, B, w, R, rho, Rr, ws, st, ray_t,
        ray_o, ray_v, ray_dir, seg_first, seg_count, box_lo, box_hi, seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo,
        ch_hi, mem, wb))    # no reference counting on the caller's arrays (borrowed)
    h = dt / m
    N = R.shape[0]
    G = min(G, B.shape[1] - g0)
    work = np.empty((3, N))
    qbuf = np.empty((m + 1, 3))
    info = np.full(2, -1)
    hot_rest = np.full(1, -1)
    act = np.arange(N)
    nact = N
    K1 = mem.shape[0] // units.shape[0]
    low = np.inf
    kmax = 0
    for oi in range(order.shape[0]):
        kmax = max(kmax, order[oi, 1])
    S, D = reach(math.hypot(state[2], state[3]), a, dt, vmax, kmax)
    # the swerve prefixes: the state after i periods of u_j (shared by every e(j, k >= i)), and the
    # first i whose end speed exceeds v_max (e(j, k) is in E(s) iff k < bad[j]) - zoh_step's arithmetic;
    # direction j's filled when its first maneuver is reached (most checks need one or two directions)
    nd = units.shape[0]
    pre = np.empty((nd, kmax + 1, 4))
    bad = np.full(nd, -1)
    # e(j, k) with k >= dead[j] fails: an earlier maneuver of direction j failed in a swerve period
    # p < dead[j] that every e(j, k > p) shares (T8 "Shared swerve periods"; not with ``latest``)
    dead = np.full(nd, kmax + 1)
    culled = False
    best_t = -np.inf
    rest_first = False
    # Before the broad phase (the first maneuver's moving phase): with the window's boxes, each
    # obstacle's bound ``LB_i = |p - box_i| - rho_max_i - D - (S + w_i) (dt + h) / 2 - R_i`` (less
    # BOX_SLACK) is at most every whole-period bound (its two end distances are each at least
    # ``|p - box_i| - rho_max_i - D``, its speeds at most S) and every interval bound of the path;
    # moving_phase leaves an obstacle out once ``LB_i`` reaches the clearance so far (the same result)
    no_lb = np.empty(0)
    lb0 = no_lb
    act0 = act
    if wb.shape[0] == N and N > 1:
        lb0 = np.empty(N)
        for i in range(N):
            gx = max(wb[i, 0] - state[0], state[0] - wb[i, 2], 0.0)
            gy = max(wb[i, 1] - state[1], state[1] - wb[i, 3], 0.0)
            lb0[i] = norm(gx, gy) - wb[i, 4] - D - 0.5 * (S + w[i]) * (dt + h) - R[i] - BOX_SLACK
        act0 = np.argsort(lb0)
    for oi in range(order.shape[0]):
        if not culled and oi > 0:
            nact, low = cull_boxed(state[0], state[1], S, D, g0, G, B, w, R, rho, margin, h, act, wb)
            culled = True
            # the first maneuver failed: one test may refute them all (T8; not with ``latest``, whose
            # failure times need each maneuver)
            if not latest and _covered(state[0], state[1], state[2], state[3], a, h, g0, G, B, R, rho, Rr,
                                       margin, act, nact):
                return -1, -np.inf, order.shape[0], -np.inf
        j = order[oi, 0]
        k = order[oi, 1]
        ux_sw = a * units[j, 0]
        uy_sw = a * units[j, 1]
        if bad[j] < 0:
            _fill_prefix(state, pre, bad, j, ux_sw, uy_sw, dt, vmax, kmax)
        if k > 0 and k >= bad[j]:
            continue                  # not in E(s): a swerve period ends above v_max
        if k >= dead[j]:
            continue                  # fails: the same swerve period as one that failed
        mid = j * K1 + k
        if mid >= mem.shape[0]:
            mid = 0                # (a family larger than the memory: share a slot - still sound)
        oq = mem[mid, 0]
        if 0 <= oq < N:
            gq = mem[mid, 1]
            pq = (gq + 2) // m       # the last interval the probe may find
            p_at = min(k, max(gq - 2, 0) // m)   # the swerve periods before the probed ones: their prefix
            if (not latest or pq * dt + (gq + 2 - pq * m) * h <= best_t) and _probe(
                    pre[j, p_at, 0], pre[j, p_at, 1], pre[j, p_at, 2], pre[j, p_at, 3], k, ux_sw, uy_sw, a, dt, m,
                    margin, B, g0, G, w, R, rho, oq, gq, p_at):
                if not latest and pq < k:        # the failing interval lies in a swerve period <= pq
                    dead[j] = min(dead[j], pq + 1)
                continue      # fails (with latest: first failure no later than that interval <= best_t)
        # A remembered rest failure (``mem[id] = (-2, i)``: from the previous state checked - a
        # neighbouring one in a scan - this maneuver failed only at rest, against obstacle i) is probed
        # like a remembered interval: obstacle i alone, at the maneuver's stop point (:func:`_rest_probe`).
        # So is the last obstacle that failed a rest phase in this check, where the rest phase goes first.
        hot = mem[mid, 1] if oq == -2 else -1
        if hot < 0 and ((rest_first and not latest) or (latest and k * dt <= best_t)):
            hot = hot_rest[0]
        if 0 <= hot < N and (not latest or k * dt <= best_t) and _rest_probe(
                pre[j, k, 0], pre[j, k, 1], pre[j, k, 2], pre[j, k, 3], k, a, dt, m, G, t0, latest, best_t, Rr, margin,
                hot, ray_t, ray_o, ray_v, ray_dir, seg_first, seg_count, box_lo, box_hi, seg_ta, seg_tb, seg_a, seg_b,
                ch_first, ch_lo, ch_hi):
            mem[mid, 0] = -2
            mem[mid, 1] = hot
            continue          # fails (with latest: no later than its stop, itself no later than best_t)
        # The rest phase first, when that is likely to decide sooner: after a maneuver that failed
        # only there (the stop points of neighbouring maneuvers lie on the same future paths), and,
        # with ``latest``, when the maneuver stops no later than the latest failure so far (then only
        # a certified maneuver could beat it). Same verdicts, clearances and failure times.
        if (rest_first and not latest) or (latest and k * dt <= best_t):
            qx, qy, qp, fine = _stop_point(pre[j, k, 0], pre[j, k, 1], pre[j, k, 2], pre[j, k, 3], k, ux_sw, uy_sw,
                                           a, dt, m, G, k)
            if fine and (not latest or qp * dt <= best_t):
                fails, rc = _rest_fails(qx, qy, t0 + qp * dt, Rr, margin, hot_rest, ray_t, ray_o, ray_v, ray_dir,
                                        seg_first, seg_count, box_lo, box_hi, seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo, ch_hi)
                if fails or not min(low, rc) > margin:
                    mem[mid, 0] = -2
                    mem[mid, 1] = hot_rest[0] if fails else -1
                    continue          # fails (with latest: no later than t_stop <= best_t)
                info[0] = -1
                status, clr, fail_t, px, py, vx, vy, period = moving_phase(
                    state[0], state[1], state[2], state[3], _int(0), 0.0, 0.0, k, ux_sw, uy_sw, _flag(True), a, dt, m, margin,
                    B, g0, G, w, R, rho, act, nact, work, qbuf, info, min(low, rc), has_ws, ws, rad, st, no_lb)
                if info[0] >= 0:
                    mem[mid, 0] = info[0]
                    mem[mid, 1] = info[1]
                if status == 2:
                    return -2, 0.0, oi, -np.inf
                if status == 0:
                    return oi, clr, oi + 1, np.inf if latest else -np.inf
                else:
                    rest_first = False
                    if not latest and period < k:   # failed in swerve period ``period``
                        dead[j] = min(dead[j], period + 1)
                continue
        info[0] = -1
        use_act = act if culled else act0
        use_lb = no_lb if culled else lb0
        status, clr, fail_t, px, py, vx, vy, period = moving_phase(
            state[0], state[1], state[2], state[3], _int(0), 0.0, 0.0, k, ux_sw, uy_sw, _flag(True), a, dt, m, margin,
            B, g0, G, w, R, rho, use_act, nact, work, qbuf, info, low, has_ws, ws, rad, st, use_lb)
        if info[0] >= 0:
            mem[mid, 0] = info[0]
            mem[mid, 1] = info[1]
        if status == 2:
            return -2, 0.0, oi, -np.inf   # grid too short (caller grows it)
        if status == 0:
            fails, rc = _rest_fails(px, py, t0 + period * dt, Rr, margin, hot_rest, ray_t, ray_o, ray_v, ray_dir,
                                    seg_first, seg_count, box_lo, box_hi, seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo, ch_hi)
            if rc < clr:
                clr = rc
            if clr > margin:
                return oi, clr, oi + 1, np.inf if latest else -np.inf
            fail_t = period * dt
            rest_first = True
            mem[mid, 0] = -2
            mem[mid, 1] = hot_rest[0]
        elif not latest and period < k:     # failed in swerve period ``period``
            dead[j] = min(dead[j], period + 1)
        if latest and fail_t > best_t:
            best_t = fail_t
    return -1, -np.inf, order.shape[0], best_t if latest else -np.inf


@njit(cache=True, fastmath=False, nogil=True)
def check_batch(states, Gs, a, dt, vmax, rad, m, margin, units, order, B, g0, t0, w, R, rho, Rr, has_ws, ws, st,
                ray_t, ray_o, ray_v, ray_dir, seg_first, seg_count, box_lo, box_hi, seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo, ch_hi,
                mem, first, block, out_idx, out_clr, out_n):
    """:func:`check_kernel` for every row of ``states`` ``(C, 4)`` in one call (``Gs[c]``: the samples
    that bound row c's maneuvers), in order, sharing ``mem``: ``out_idx[c]`` (an index into ``order``),
    ``out_clr[c]``, ``out_n[c]`` as check_kernel returns them (index -2: the grid is too short for that
    row). With ``block > 0``, row c is warm-started: its order puts the previous row's certified
    maneuver first (the rest in ``order``'s order), as :meth:`safety.ICSChecker.check` with that hint
    does, except at the first row of each block of ``block`` rows counted from ``first`` (the batch
    row of ``states[0]``) and after a row with no certified maneuver (or a grid too short), which
    start from ``order``. It releases the GIL, so :meth:`safety.ICSChecker.check_many` runs slices
    of a batch (starting at block boundaries) on several threads at once (each with its own ``mem``:
    the results do not depend on it)."""
    (states, Gs, units, order, B, w, R, rho, Rr, ws, st, ray_t, ray_o, ray_v, ray_dir, seg_first, seg_count, box_lo,
     box_hi, seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo, ch_hi, mem, out_idx, out_clr, out_n) = borrowed((states, Gs,
        units, order, B, w, R, rho, Rr, ws, st, ray_t, ray_o, ray_v, ray_dir, seg_first, seg_count, box_lo, box_hi,
        seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo, ch_hi, mem, out_idx, out_clr, out_n))   # see borrowed
    Gw = 0
    for c in range(states.shape[0]):
        Gw = max(Gw, min(Gs[c], B.shape[1] - g0))
    wb = window_boxes(B, rho, g0, Gw) if states.shape[0] > 1 else np.empty((0, 5))
    warm = order.copy()
    prev = -1
    for c in range(states.shape[0]):
        if block > 0 and (first + c) % block == 0:
            prev = -1
        use = order
        if prev > 0:          # the previous row's maneuver first, then order's others in order
            warm[0, 0] = order[prev, 0]
            warm[0, 1] = order[prev, 1]
            for i in range(prev):
                warm[i + 1, 0] = order[i, 0]
                warm[i + 1, 1] = order[i, 1]
            for i in range(prev + 1, order.shape[0]):
                warm[i, 0] = order[i, 0]
                warm[i, 1] = order[i, 1]
            use = warm
        idx, clr, n, late = check_kernel(states[c], a, dt, vmax, rad, m, margin, units, use, B, g0, Gs[c], t0, w,
                                         R, rho, Rr, has_ws, ws, st, ray_t, ray_o, ray_v, ray_dir, seg_first,
                                         seg_count, box_lo, box_hi, seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo, ch_hi, mem, wb,
                                         False)
        if idx >= 0 and prev > 0:     # back to an index into order
            idx = prev if idx == 0 else (idx - 1 if idx <= prev else idx)
        out_idx[c] = idx
        out_clr[c] = clr
        out_n[c] = n
        prev = idx if block > 0 and idx >= 0 else -1


@njit(cache=True, fastmath=False)
def first_admissible(state, controls, still, usable, want, score, a, dt, vmax, rad, m, margin, units, order, B,
                     G, w, w1, R, rho, Rr, has_ws, ws, st, ray_t, ray_o, ray_v, ray_dir, seg_first, seg_count, box_lo, box_hi,
                     seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo, ch_hi):
    """ICS-AVOID's admissibility test over ``controls`` in their order (docs/contract.md §7): the first ``u``
    (with ``usable[u]``) whose transition bound during ``[0, dt]`` exceeds the margin - or, for a
    resting robot staying at rest, whose exact window clearance ``still[u]`` does - and whose next
    state, at model time ``dt``, is certified by some maneuver (:func:`check_kernel`, with the speed
    bounds ``w1`` of the obstacles from ``dt`` on).

    For the controls with ``want[c]`` (the kernel), ``score[c]`` receives the best-effort rule's value
    on the way (the first failure time of the transition's bound - without the resting override -, or
    ``dt`` plus the latest first-failure time over E(s') at model time ``dt``), so that when nothing is
    admissible the fallback costs no second pass.

    Returns (control index or -1, maneuver index into ``order``, its clearance, transition clearance,
    next states checked); (-2, ...) if the grid is too short."""
    (state, controls, still, usable, want, score, units, order, B, w, w1, R, rho, Rr, ws, st, ray_t, ray_o, ray_v, ray_dir,
     seg_first, seg_count, box_lo, box_hi, seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo, ch_hi) = borrowed((state,
        controls, still, usable, want, score, units, order, B, w, w1, R, rho, Rr, ws, st, ray_t, ray_o, ray_v, ray_dir,
        seg_first, seg_count, box_lo, box_hi, seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo, ch_hi))   # see borrowed
    N = R.shape[0]
    work = np.empty((3, N))
    qbuf = np.empty((m + 1, 3))
    info = np.full(2, -1)
    kmax = 0
    for oi in range(order.shape[0]):
        kmax = max(kmax, order[oi, 1])
    mem = np.full((units.shape[0] * (kmax + 1), 2), -1)   # where each maneuver failed last (shared)
    act = np.arange(N)
    checked = 0
    wb = np.empty((0, 5))
    for c in range(controls.shape[0]):
        if not usable[c]:
            continue
        ux = controls[c, 0]
        uy = controls[c, 1]
        status, tc, ft, px, py, vx, vy, per = moving_phase(
            state[0], state[1], state[2], state[3], _int(1), ux, uy, _int(0), 0.0, 0.0, _flag(False), a, dt, m, margin,
            B, _int(0), m + 1, w, R, rho, act, N, work, qbuf, info, np.inf, has_ws, ws, rad, st, np.empty(0))
        if status == 2:
            return -2, -1, 0.0, 0.0, checked
        if want[c] and status == 1:
            score[c] = ft
        if still[c] > tc:
            tc = still[c]
        if not tc > margin:
            continue
        # the next state, exactly as zoh_step
        nx, ny, nvx, nvy = period_end(state[0], state[1], state[2], state[3], ux, uy, dt, False)
        s1 = np.array([nx, ny, nvx, nvy])
        checked += 1
        if checked == 2:         # a scan past its first next state: the boxes of the checks' window
            wb = window_boxes(B, rho, m, min(G, B.shape[1] - m))
        lat = want[c] and status == 0
        idx, clr, n, late = check_kernel(s1, a, dt, vmax, rad, m, margin, units, order, B, m, G, dt, w1, R, rho, Rr, has_ws,
                                         ws, st, ray_t, ray_o, ray_v, ray_dir, seg_first, seg_count, box_lo, box_hi,
                                         seg_ta, seg_tb, seg_a, seg_b, ch_first, ch_lo, ch_hi, mem, wb, lat)
        if idx == -2:
            return -2, -1, 0.0, 0.0, checked
        if want[c] and status == 0:
            score[c] = dt + late
        if idx >= 0:
            return c, idx, clr, tc, checked
    return -1, -1, -np.inf, -np.inf, checked


@njit(cache=True, fastmath=False)
def speeds_from(t0, kind, first, count, xp, fx, fy, base, tail_speed):
    """``SampledPrediction.speed_bound_from(t0)`` for every obstacle of a model at once (same
    arithmetic: the tail speed and ``hypot(dx, dy) / dt`` of the segments ending after ``t0``);
    ``base`` (the speed bounds) for the other kinds and when every segment is still ahead."""
    N = kind.shape[0]
    out = base.copy()
    for i in range(N):
        a = first[i]
        n = count[i]
        if kind[i] != 1 or n < 2 or t0 < xp[a + 1]:
            continue
        w = tail_speed[i]
        for k in range(a, a + n - 1):
            if xp[k + 1] > t0:
                w = max(w, np.hypot(fx[k + 1] - fx[k], fy[k + 1] - fy[k]) / (xp[k + 1] - xp[k]))
        out[i] = w
    return out


@njit(cache=True, fastmath=False)
def kernel_point_mass(state, a, dt, vcap, units, swerves):
    """``Kernel(s)`` of :class:`safety.BrakingManeuvers` (:meth:`~safety.BrakingManeuvers.kernel`) for a
    validated state: the brake control
    ``-(min(a, |v| / dt) / |v|) v`` (zero at rest), then ``a u_j`` for each direction whose one-period
    swerve keeps ``hypot(v + a u_j dt) <= vcap`` (``v_max (1 + BOUND_RTOL)``; ``vcap < 0``: no cap),
    when the family has swerves."""
    vx = state[2]
    vy = state[3]
    nd = units.shape[0] if swerves >= 1 else 0
    keep = np.empty(nd, np.bool_)
    kept = 0
    for j in range(nd):
        ux = a * units[j, 0]
        uy = a * units[j, 1]
        ok = vcap < 0.0 or math.hypot(vx + ux * dt, vy + uy * dt) <= vcap
        keep[j] = ok
        kept += ok
    out = np.zeros((1 + kept, 2))
    s = math.hypot(vx, vy)
    if s != 0.0:
        q = -(min(a, s / dt) / s)
        out[0, 0] = q * vx
        out[0, 1] = q * vy
    k = 1
    for j in range(nd):
        if keep[j]:
            out[k, 0] = a * units[j, 0]
            out[k, 1] = a * units[j, 1]
            k += 1
    return out


@njit(cache=True, fastmath=False)
def next_speeds_usable(state, controls, dt, vcap):
    """Each control's next speed ``hypot(v + u dt)`` against ``vcap``: ``(usable (C,), the fastest
    usable speed, its row)`` - the first of equal maxima, as numpy's argmax; row -1 when none is."""
    C = controls.shape[0]
    usable = np.empty(C, np.bool_)
    top = -np.inf
    at = -1
    for c in range(C):
        sp = math.hypot(state[2] + controls[c, 0] * dt, state[3] + controls[c, 1] * dt)
        ok = sp <= vcap
        usable[c] = ok
        if ok and sp > top:
            top = sp
            at = c
    return usable, top, at


@njit(cache=True, fastmath=False)
def prepare_world(P, dt, m, kind, first, count, xp, fx, fy, par, scal, t1, r_robot, passive):
    """A fresh model of built-in predictions made ready for the compiled engine in one pass
    (``ICSChecker._compiled_world``), with exactly the arithmetic of the steps it replaces: the grid
    ``t = p dt + i h`` (``h = dt / m``, P periods, then ``P dt``), the centres on it
    (:func:`grid_positions`), the speed bounds plus growth ``base_w + g``, the radii's growth
    ``rho_i = min(g_i t, lim_i)`` (zero rows without growth), the packed traces
    (:func:`pack_motion`) with each tail ray's direction ``v / |v|`` (zero rows for a static ray),
    each obstacle's first segment, count and box (zeros for one without segments), the chunk boxes
    (:func:`chunk_boxes`), the speed bounds from ``t1`` on plus growth (:func:`speeds_from`), and
    what the rest phase must clear, ``r_robot + rest radius`` (``-inf`` under the passive notion).
    ``scal`` (N, 6): each obstacle's speed bound, radius, growth, cap less radius (``lim``), tail
    speed and rest radius (``safety.world._motion``'s scalars). Returns ``(t, pos, w, rho, radii,
    growths, rest radii, (starts, counts, owners, box_lo, box_hi), trace (15 arrays), w1)``: the
    pack's other arrays are the trace's."""
    N = kind.shape[0]
    base_w = scal[:, 0].copy()
    rad = scal[:, 1].copy()
    g = scal[:, 2].copy()
    lim = scal[:, 3]
    Rr = np.empty(N)
    for i in range(N):
        Rr[i] = -np.inf if passive else r_robot + scal[i, 5]
    h = dt / m
    t = np.empty(P * m + 1)
    for q in range(P):
        for i in range(m):
            t[q * m + i] = float(q) * dt + float(i) * h
    t[P * m] = P * dt
    pos = grid_positions(t, kind, first, count, xp, fx, fy, par)
    w = base_w + g
    rho = np.zeros((N, t.shape[0]))
    grows = False
    for i in range(N):
        if g[i] != 0.0:
            grows = True
            for j in range(t.shape[0]):
                rho[i, j] = min(g[i] * t[j], lim[i])
    pk = pack_motion(kind, first, count, xp, fx, fy, par)
    ta, tb, a, b, starts, counts, owners, box_lo, box_hi, ray_t, ray_o, ray_v = pk
    ray_dir = np.empty((N, 2))
    for i in range(N):
        sp = np.hypot(ray_v[i, 0], ray_v[i, 1])
        d = sp if sp > 0 else 1.0
        ray_dir[i, 0] = ray_v[i, 0] / d
        ray_dir[i, 1] = ray_v[i, 1] / d
    sfirst = np.zeros(N, np.int64)
    scount = np.zeros(N, np.int64)
    lo = np.zeros((N, 2))
    hi = np.zeros((N, 2))
    for k in range(owners.shape[0]):
        i = owners[k]
        sfirst[i] = starts[k]
        scount[i] = counts[k]
        lo[i, 0] = box_lo[k, 0]
        lo[i, 1] = box_lo[k, 1]
        hi[i, 0] = box_hi[k, 0]
        hi[i, 1] = box_hi[k, 1]
    ch_first, ch_lo, ch_hi = chunk_boxes(sfirst, scount, a, b)
    trace = (ray_t, ray_o, ray_v, ray_dir, sfirst, scount, lo, hi, ta, tb, a, b, ch_first, ch_lo, ch_hi)
    w1 = speeds_from(t1, kind, first, count, xp, fx, fy, base_w, scal[:, 4].copy())
    if grows:
        w1 = w1 + g
    return t, pos, w, rho, rad, g, Rr, (starts, counts, owners, box_lo, box_hi), trace, w1


@njit(cache=True, fastmath=False)
def integrate_one(px, py, vx, vy, ux0, uy0, k, a, dt, vcap, cap):
    """:func:`safety.maneuvers.integrate` for one row ("``u`` for ``k`` periods, then brake to rest"),
    with exactly its arithmetic (zoh_step, the brake ``-(c / |v|) v``, the last brake landing at
    rest): (period starts (P + 1, 4), controls (P, 2), P, admitted); ``vcap <= 0``: no cap."""
    starts = np.empty((cap + 1, 4))
    controls = np.empty((cap, 2))
    starts[0, 0] = px
    starts[0, 1] = py
    starts[0, 2] = vx
    starts[0, 3] = vy
    admitted = True
    period = 0
    while period < cap:
        moving, ux, uy, last = period_control(period, k, ux0, uy0, 0, 0.0, 0.0, True, vx, vy, a, dt)
        if not moving:
            break
        px, py, vx, vy = period_end(px, py, vx, vy, ux, uy, dt, last)
        if period < k and vcap > 0.0 and not math.hypot(vx, vy) <= vcap:
            admitted = False
        controls[period, 0] = ux
        controls[period, 1] = uy
        period += 1
        starts[period, 0] = px
        starts[period, 1] = py
        starts[period, 2] = vx
        starts[period, 3] = vy
    return starts[: period + 1], controls[:period], period, admitted


@njit(cache=True, fastmath=False)
def cert_path(s, u, ux0, uy0, k, a, dt, vcap, m, has_ws, ws, rad):
    """The path of a certificate (:func:`safety.certify.build_certificate`) with exactly its
    arithmetic: the next state ``s1`` after ``u`` (``zoh_step``), the witness from it
    (:func:`integrate_one`: ``(ux0, uy0)`` for ``k`` periods, then the brake), the samples ``pos[g]``
    at ``t_g = g h`` (``p + v tau + (u / 2) tau^2`` in each period, the stop last), the robot's speed
    bound on each sample interval (the larger end speed) and the exact wall clearance of the whole
    path (end points and vertices, T3; ``inf`` without walls). A robot at rest staying at rest with
    the brake as witness has one sample. Returns (s1, end state, pos, lspeed, walls, resting)."""
    s1 = np.empty(4)
    s1[0], s1[1], s1[2], s1[3] = period_end(s[0], s[1], s[2], s[3], u[0], u[1], dt, False)
    cap = k + int(math.ceil((math.hypot(s1[2], s1[3]) + a * dt * k) / (a * dt))) + 2   # as integrate's
    starts, controls, n, adm = integrate_one(s1[0], s1[1], s1[2], s1[3], ux0, uy0, k, a, dt, vcap, cap)
    resting = n == 0 and s[2] == 0.0 and s[3] == 0.0 and u[0] == 0.0 and u[1] == 0.0
    P = 0 if resting else n + 1        # resting: no period at all, the stop is the only sample
    h = dt / m
    G = P * m + 1
    pos = np.empty((G, 2))
    speed = np.empty(G)
    lo_x = lo_y = np.inf
    hi_x = hi_y = -np.inf
    for p in range(P):
        if p == 0:
            sx, sy, svx, svy = s[0], s[1], s[2], s[3]
            cx, cy = u[0], u[1]
        else:
            sx, sy, svx, svy = starts[p - 1, 0], starts[p - 1, 1], starts[p - 1, 2], starts[p - 1, 3]
            cx, cy = controls[p - 1, 0], controls[p - 1, 1]
        hx = 0.5 * cx
        hy = 0.5 * cy
        for i in range(m):
            tau = i * h
            g = p * m + i
            pos[g, 0] = sx + svx * tau + hx * (tau * tau)
            pos[g, 1] = sy + svy * tau + hy * (tau * tau)
            speed[g] = math.hypot(svx + cx * tau, svy + cy * tau)
        lo_x = min(lo_x, sx)
        hi_x = max(hi_x, sx)
        lo_y = min(lo_y, sy)
        hi_y = max(hi_y, sy)
        lo_x, hi_x = _vertex_extremes(sx, svx, cx, dt, lo_x, hi_x)
        lo_y, hi_y = _vertex_extremes(sy, svy, cy, dt, lo_y, hi_y)
    end = starts[n].copy()
    pos[G - 1, 0] = end[0]
    pos[G - 1, 1] = end[1]
    speed[G - 1] = math.hypot(end[2], end[3])
    lo_x = min(lo_x, end[0])
    hi_x = max(hi_x, end[0])
    lo_y = min(lo_y, end[1])
    hi_y = max(hi_y, end[1])
    lspeed = np.empty(G - 1)
    for g in range(G - 1):
        lspeed[g] = max(speed[g], speed[g + 1])
    walls = np.inf
    if has_ws:
        walls = min(lo_x - rad - ws[0], lo_y - rad - ws[1], ws[2] - hi_x - rad, ws[3] - hi_y - rad)
    return s1, end, pos, lspeed, walls, resting


@njit(cache=True, fastmath=False)
def filter_paths(s, us, ok, ux0, uy0, k, a, dt, vcap, m, eps):
    """The safety filter's linearisation (``safety.filter.SafetyFilter._constraints``) with exactly
    its numpy arithmetic: for each control ``us[r]`` (u0, u0 + eps e_x, u0 + eps e_y), the next
    state ``zoh_step(s, us[r])`` (``us[0]``'s where ``ok[r]`` is False: outside the bound), the
    witness from it (:func:`integrate_one`: ``(ux0, uy0)`` for ``k`` periods, then the brake), the
    samples ``p + v tau + (c / 2) tau^2`` at ``tau = (i dt) / m`` of every period (the first from
    ``s`` with ``us[r]``), then the stop. Returns ``P0`` (G, 2), the first path's samples, and ``J``
    (G, 2, 2), ``J[g, :, c] = (path_{c+1}[g] - P0[g]) / eps``, G the shortest path's length."""
    R = us.shape[0]
    paths = []
    G = -1
    for r in range(R):
        q = r if ok[r] else 0
        nx, ny, nvx, nvy = period_end(s[0], s[1], s[2], s[3], us[q, 0], us[q, 1], dt, False)
        cap = k + int(math.ceil((math.hypot(nvx, nvy) + a * dt * k) / (a * dt))) + 2   # as integrate's
        starts, controls, n, adm = integrate_one(nx, ny, nvx, nvy, ux0, uy0, k, a, dt, vcap, cap)
        L = (n + 1) * m + 1
        path = np.empty((L, 2))
        for p in range(n + 1):
            if p == 0:
                sx, sy, svx, svy = s[0], s[1], s[2], s[3]
                hx = 0.5 * us[r, 0]
                hy = 0.5 * us[r, 1]
            else:
                sx, sy, svx, svy = starts[p - 1, 0], starts[p - 1, 1], starts[p - 1, 2], starts[p - 1, 3]
                hx = 0.5 * controls[p - 1, 0]
                hy = 0.5 * controls[p - 1, 1]
            for i in range(m):
                tau = (i * dt) / m
                path[p * m + i, 0] = sx + svx * tau + hx * (tau * tau)
                path[p * m + i, 1] = sy + svy * tau + hy * (tau * tau)
        path[L - 1, 0] = starts[n, 0]
        path[L - 1, 1] = starts[n, 1]
        paths.append(path)
        G = L if G < 0 else min(G, L)
    P0 = paths[0][:G].copy()
    J = np.empty((G, 2, 2))
    for c in range(2):
        pc = paths[1 + c]
        for g in range(G):
            J[g, 0, c] = (pc[g, 0] - P0[g, 0]) / eps
            J[g, 1, c] = (pc[g, 1] - P0[g, 1]) / eps
    return P0, J


@njit(cache=True, fastmath=False)
def cert_bounds(pos, lspeed, B, rho, R, w_first, w_rest, first, h):
    """A certificate's distances ``|p(t_g) - b_i(t_g)|`` (N, G), the obstacles' speed bounds on each
    interval (``w_first`` on the first ``first`` intervals, ``w_rest`` after) and the least
    moving-phase bound ``((d_g - rho_g) + (d_{g+1} - rho_{g+1}) - (L_g + w_g) h) / 2 - R_i`` (T1, T10;
    NaN if any is NaN, as numpy's ``min``), with the arithmetic of :func:`safety.certify.build_certificate`."""
    N = B.shape[0]
    G = pos.shape[0]
    dist = np.empty((N, G))
    W = np.empty((N, G - 1))
    best = np.inf
    nan = False
    for i in range(N):
        for g in range(G):
            dist[i, g] = math.hypot(pos[g, 0] - B[i, g, 0], pos[g, 1] - B[i, g, 1])
        for g in range(G - 1):
            wg = w_first[i] if g < first else w_rest[i]
            W[i, g] = wg
            b = 0.5 * ((dist[i, g] - rho[i, g]) + (dist[i, g + 1] - rho[i, g + 1]) - (lspeed[g] + wg) * h) - R[i]
            if b != b:
                nan = True
            elif b < best:
                best = b
    return dist, W, (np.nan if nan else best)
