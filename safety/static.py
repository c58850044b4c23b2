"""Static obstacles: simple polygons (docs/contract.md §14).

``StaticPolygon(vertices)``: a simple polygon (convex or not: no two non-adjacent edges meet), never
moving. A robot disk of radius ``r`` collides with it when its centre's **signed distance**
``sd(p)`` - the distance to the nearest edge, negative inside - is ``< r`` (inside or touching
is a collision). ``sd`` is 1-Lipschitz in ``p``, so on a sample interval on which the centre moves
at most at speed ``L``, ``min sd >= (sd_g + sd_{g+1} - L h) / 2`` (T1 with ``w = 0``), and at rest
the clearance is ``sd(p_stop) - r`` exactly: the engines bound polygons exactly as they bound the
walls of the workspace, whatever the safety notion (a polygon is part of the room).

A world model takes polygons beside the predictions (``WorldModel([...predictions, polygon])``);
they are kept apart in ``world.statics``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from . import _validate as V
from . import limits as LIM
from .errors import InvalidInputError

__all__ = ["StaticPolygon", "MAX_POLYGON_VERTICES", "signed_distances"]

#: The most vertices of one polygon (a map is many small polygons; the simplicity test is quadratic).
MAX_POLYGON_VERTICES = 1000


def _simple(v: np.ndarray) -> bool:
    """No two non-adjacent edges of the closed polygon ``v`` (n, 2) intersect or touch, and no two
    adjacent edges overlap (orientation tests in floating point: a polygon simple or not only to
    rounding may be judged either way; the signed distance stays 1-Lipschitz under the even-odd rule
    even for a pinched polygon, so verdicts stay sound)."""
    n = v.shape[0]
    a = v
    b = np.roll(v, -1, axis=0)
    if np.any(np.all(a == b, axis=1)):
        return False                                       # a repeated vertex: a zero-length edge

    def orient(p, q, r):
        return np.sign((q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0]))

    i, j = np.triu_indices(n, 1)
    adjacent = (j == i + 1) | ((i == 0) & (j == n - 1))
    A, B, C, D = a[i], b[i], a[j], b[j]
    o1, o2, o3, o4 = orient(A, B, C), orient(A, B, D), orient(C, D, A), orient(C, D, B)
    cross = (o1 * o2 <= 0) & (o3 * o4 <= 0)
    # collinear touching configurations count too (o = 0 with the point within the segment's box)
    def on(p, q, r):
        return (np.minimum(p[..., 0], q[..., 0]) <= r[..., 0]) & (r[..., 0] <= np.maximum(p[..., 0], q[..., 0])) & \
               (np.minimum(p[..., 1], q[..., 1]) <= r[..., 1]) & (r[..., 1] <= np.maximum(p[..., 1], q[..., 1]))
    collinear = ((o1 == 0) & on(A, B, C)) | ((o2 == 0) & on(A, B, D)) | ((o3 == 0) & on(C, D, A)) | ((o4 == 0) & on(C, D, B))
    proper = cross & ~((o1 == 0) | (o2 == 0) | (o3 == 0) | (o4 == 0))
    bad_far = (proper | collinear) & ~adjacent
    # adjacent edges share exactly one vertex: they may not fold back onto each other
    k = np.arange(n)
    p, q, r = a[k], b[k], b[(k + 1) % n]
    fold = (orient(p, q, r) == 0) & ((q - p) * (r - q)).sum(axis=1).__lt__(0)
    return not (bad_far.any() or fold.any())


def signed_distances(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Signed distances (P,) of ``points`` (P, 2) to the closed polygon with edges ``a[k] -> b[k]``
    (K, 2): the distance to the nearest edge, negative inside (even-odd rule)."""
    p = points[:, None, :]
    ab = (b - a)[None]
    ap = p - a[None]
    den = (ab * ab).sum(axis=2)
    t = np.clip((ap * ab).sum(axis=2) / den, 0.0, 1.0)
    r = ap - t[..., None] * ab
    d = np.hypot(r[..., 0], r[..., 1]).min(axis=1)
    # inside: a ray to +x crosses an odd number of edges (half-open in y: each vertex counted once)
    ay, by = a[None, :, 1], b[None, :, 1]
    py, px = p[..., 1], p[..., 0]
    straddle = (ay > py) != (by > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        xcross = a[None, :, 0] + (py - ay) * (b[None, :, 0] - a[None, :, 0]) / (by - ay)
    inside = (straddle & (px < xcross)).sum(axis=1) % 2 == 1
    return np.where(inside, -d, d)


class StaticPolygon:
    """A static simple polygon of ``vertices`` (n, 2) [m], 3 <= n <= :data:`MAX_POLYGON_VERTICES`,
    in either orientation, coordinates within ``MAX_COORDINATE`` (module docstring). Raises
    :class:`InvalidInputError` for anything else (too few vertices, a repeated vertex, crossing or
    touching edges, zero area)."""

    vertices: NDArray[np.float64]
    _a: NDArray[np.float64]
    _b: NDArray[np.float64]
    box_lo: NDArray[np.float64]
    box_hi: NDArray[np.float64]

    def __init__(self, vertices: ArrayLike):
        v = V.array("polygon.vertices", vertices, (None, 2), maximum=LIM.MAX_COORDINATE)
        n = v.shape[0]
        if not 3 <= n <= MAX_POLYGON_VERTICES:
            raise InvalidInputError("polygon.vertices", f"{n} vertices", f"3 to {MAX_POLYGON_VERTICES} vertices")
        area = 0.5 * float(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))
        if not abs(area) > 0.0:
            raise InvalidInputError("polygon.vertices", v.tolist(), "a polygon of positive area")
        if not _simple(v):
            raise InvalidInputError("polygon.vertices", v.tolist() if n <= 8 else f"{n} vertices",
                                    "a simple polygon (no repeated vertex, no two edges crossing or touching)")
        b = np.roll(v, -1, axis=0)
        b.setflags(write=False)
        lo, hi = v.min(axis=0), v.max(axis=0)
        lo.setflags(write=False)
        hi.setflags(write=False)
        for name, val in (("vertices", v), ("_a", v), ("_b", b), ("box_lo", lo), ("box_hi", hi)):
            object.__setattr__(self, name, val)

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError(f"a StaticPolygon cannot change after it is checked (tried to set {name!r})")

    @property
    def edges(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The edges ``a[k] -> b[k]``, arrays (n, 2)."""
        return self._a, self._b

    def signed_distances(self, points: ArrayLike) -> NDArray[np.float64]:
        """Signed distances [m] of ``points`` (P, 2) to the polygon: negative inside (no validation)."""
        return signed_distances(np.asarray(points, float).reshape(-1, 2), self._a, self._b)

    def to_dict(self) -> dict:
        """``{"kind": "polygon", "vertices": [[x, y], ...]}``."""
        return {"kind": "polygon", "vertices": self.vertices.tolist()}

    @classmethod
    def from_dict(cls, d: object) -> "StaticPolygon":
        """Inverse of :meth:`to_dict` (exact keys; raises :class:`InvalidInputError`)."""
        if not (isinstance(d, dict) and set(d) == {"kind", "vertices"} and d.get("kind") == "polygon"):
            raise InvalidInputError("polygon", d, "a dict {'kind': 'polygon', 'vertices': [[x, y], ...]}")
        return cls(d["vertices"])

    def __repr__(self) -> str:
        n = self.vertices.shape[0]
        return f"StaticPolygon({self.vertices.tolist() if n <= 6 else f'<{n} vertices>'})"

    def __eq__(self, other: object) -> bool:
        return type(other) is StaticPolygon and np.array_equal(self.vertices, other.vertices)

    def __hash__(self) -> int:
        return hash(self.vertices.tobytes())


@njit(cache=True, fastmath=False)
def _polygon_sd(px, py, a, b, f, n):
    """Signed distance of ``(px, py)`` to the polygon of edges ``a[f:f+n] -> b[f:f+n]``: the arithmetic
    of :func:`signed_distances` (bit for bit), one point and one polygon."""
    d = np.inf
    inside = False
    for k in range(f, f + n):
        ax, ay, bx, by = a[k, 0], a[k, 1], b[k, 0], b[k, 1]
        abx, aby = bx - ax, by - ay
        apx, apy = px - ax, py - ay
        t = (apx * abx + apy * aby) / (abx * abx + aby * aby)
        t = min(max(t, 0.0), 1.0)
        rx, ry = apx - t * abx, apy - t * aby
        e = math.hypot(rx, ry)
        if e < d:
            d = e
        if (ay > py) != (by > py):
            xc = ax + (py - ay) * (bx - ax) / (by - ay)
            if px < xc:
                inside = not inside
    return -d if inside else d


@njit(cache=True, fastmath=False)
def _box_gap(px, py, lo, hi, i):
    gx = max(lo[i, 0] - px, px - hi[i, 0], 0.0)
    gy = max(lo[i, 1] - py, py - hi[i, 1], 0.0)
    return math.hypot(gx, gy)


@njit(cache=True, fastmath=False, inline="always")
def _consider(px, py, best, i, lo, hi, a, b, first, count):
    """``best`` lowered to polygon ``i``'s signed distance when that can be lower: skipped when the
    point is outside its box and the box is no nearer than ``best`` (the signed distance outside the
    box is at least the box distance; inside it may be negative - overlapping polygons)."""
    gap = _box_gap(px, py, lo, hi, i)
    if gap < best or gap == 0.0:
        sd = _polygon_sd(px, py, a, b, first[i], count[i])
        if sd < best:
            return sd
    return best


@njit(cache=True, fastmath=False)
def sd_point(px, py, pad, st):
    """``min(sd(p), pad)`` at ``p = (px, py)``, ``sd`` the least signed distance to the polygons of the
    index ``st`` (:attr:`StaticIndex.arrays`: boxes ``lo``/``hi``, ``first``/``count`` into the edge
    arrays ``a -> b``, the grid's origin ``g0``, side ``cs``, ``nx`` x ``ny`` cells in CSR form
    ``cell_start``/``cell_items``, and ``cmin``, each polygon's first cell, column and row).

    Broad phase: with a finite ``pad`` only the polygons listed in the cells that meet the square
    ``p +- pad`` are looked at - every other polygon's box, hence the polygon, is farther than
    ``pad``; with ``pad = inf`` all of them. A polygon listed in several of those cells is looked at
    in the first of them in the scan's order (rows, then columns): the cell of column
    ``max(its first column, the square's)`` and row ``max(its first row, the square's)``, where its
    box's cells and the square's first meet. Nothing is written, so threads may share the index.
    Either way a polygon whose box does not hold ``p`` and is no nearer than the best value so far is
    skipped (outside its box, its signed distance is at least its box distance; inside, it may be
    negative - overlapping polygons - so it is evaluated), so every value below ``pad`` is exact."""
    lo, hi, first, count, a, b, g0, cs, nx, ny, cell_start, cell_items, cmin = st
    P = lo.shape[0]
    best = pad
    if not pad < np.inf or nx == 0:
        for i in range(P):
            best = _consider(px, py, best, i, lo, hi, a, b, first, count)
        return best
    c0 = max(int(math.floor((px - pad - g0[0]) / cs)), 0)
    c1 = min(int(math.floor((px + pad - g0[0]) / cs)), nx - 1)
    r0 = max(int(math.floor((py - pad - g0[1]) / cs)), 0)
    r1 = min(int(math.floor((py + pad - g0[1]) / cs)), ny - 1)
    for r in range(r0, r1 + 1):
        for c in range(c0, c1 + 1):
            cell = r * nx + c
            for e in range(cell_start[cell], cell_start[cell + 1]):
                i = cell_items[e]
                if c != max(cmin[i, 0], c0) or r != max(cmin[i, 1], r0):
                    continue          # looked at in an earlier cell of the square
                best = _consider(px, py, best, i, lo, hi, a, b, first, count)
    return best


@njit(cache=True, fastmath=False)
def sd_query(points, pad, st):
    """:func:`sd_point` at each of ``points`` (n, 2)."""
    out = np.empty(points.shape[0])
    for j in range(points.shape[0]):
        out[j] = sd_point(points[j, 0], points[j, 1], pad, st)
    return out


class StaticIndex:
    """The compiled engines' view of a tuple of polygons: edges, boxes and a uniform grid of cells
    (side about the square root of the area per polygon, at most 1024 x 1024 cells) listing the
    polygons whose boxes meet each cell."""

    def __init__(self, statics: tuple):
        self.statics = statics
        P = len(statics)
        self.lo = np.array([p.box_lo for p in statics], float).reshape(P, 2)
        self.hi = np.array([p.box_hi for p in statics], float).reshape(P, 2)
        self.count = np.array([p.vertices.shape[0] for p in statics], np.int64)
        self.first = np.concatenate([[0], np.cumsum(self.count)[:-1]]).astype(np.int64) if P else np.zeros(0, np.int64)
        self.a = np.vstack([p.edges[0] for p in statics]) if P else np.zeros((0, 2))
        self.b = np.vstack([p.edges[1] for p in statics]) if P else np.zeros((0, 2))
        if P:
            g0, g1 = self.lo.min(axis=0), self.hi.max(axis=0)
            ext = np.maximum(g1 - g0, 1e-9)
            cs = max(math.sqrt(float(ext[0] * ext[1]) / P), float(ext.max()) / 1024.0, 1e-6)
            nx, ny = int(ext[0] // cs) + 1, int(ext[1] // cs) + 1
            # the cells each box meets, within the grid (a first cell past the last, by rounding, is the last)
            c0 = np.minimum(np.floor((self.lo - g0) / cs).astype(np.int64), [nx - 1, ny - 1])
            c1 = np.minimum(np.floor((self.hi - g0) / cs).astype(np.int64), [nx - 1, ny - 1])
            cells, items = [], []
            for i in range(P):
                cc, rr = np.meshgrid(np.arange(c0[i, 0], c1[i, 0] + 1), np.arange(c0[i, 1], c1[i, 1] + 1))
                cells.append((rr * nx + cc).ravel())
                items.append(np.full(cells[-1].size, i, np.int64))
            cell, item = np.concatenate(cells), np.concatenate(items)
            order = np.argsort(cell, kind="stable")
            self.cell_items = item[order]
            self.cell_start = np.searchsorted(cell[order], np.arange(nx * ny + 1)).astype(np.int64)
            self.g0, self.cs, self.nx, self.ny = g0.astype(float), float(cs), nx, ny
            self.cmin = c0
        else:
            self.cell_items, self.cell_start = np.zeros(0, np.int64), np.zeros(1, np.int64)
            self.g0, self.cs, self.nx, self.ny = np.zeros(2), 1.0, 0, 0
            self.cmin = np.zeros((0, 2), np.int64)
        for x in (self.lo, self.hi, self.count, self.first, self.a, self.b, self.g0, self.cell_items, self.cell_start,
                  self.cmin):
            x.setflags(write=False)     # shared by world models and threads: no kernel may write it

    @property
    def arrays(self) -> tuple:
        """The tuple the kernels take (:func:`sd_point`)."""
        return (self.lo, self.hi, self.first, self.count, self.a, self.b, self.g0, self.cs, self.nx, self.ny,
                self.cell_start, self.cell_items, self.cmin)

    def query(self, points: np.ndarray, pad: float = math.inf) -> np.ndarray:
        return sd_query(np.ascontiguousarray(points, float).reshape(-1, 2), float(pad), self.arrays)


#: the index of no polygons (the compiled engines' argument for a world without any)
EMPTY_INDEX = StaticIndex(())

_INDEXES: dict = {}   # id-tuple of the polygons -> StaticIndex (the same map across world models)


def static_index(statics: tuple, cache: dict | None = None) -> StaticIndex:
    """The :class:`StaticIndex` of ``statics``: kept in ``cache`` (a world model's) and in a small
    process-wide table keyed by the polygons' identities (a map shared by successive world models
    is indexed once; the table holds the polygons, so an identity is never reused while listed)."""
    got = None if cache is None else cache.get("static index")
    if got is not None:
        return got
    key = tuple(id(p) for p in statics)
    got = _INDEXES.get(key)
    if got is None or len(got.statics) != len(statics) or any(x is not y for x, y in zip(got.statics, statics)):
        got = StaticIndex(tuple(statics))
        if len(_INDEXES) >= 8:
            _INDEXES.pop(next(iter(_INDEXES)))
        _INDEXES[key] = got
    if cache is not None:
        cache["static index"] = got
    return got


def statics_clearance(statics: tuple, points: np.ndarray, pad: float | None = None, cache: dict | None = None
                      ) -> np.ndarray:
    """Least signed distance (P,) of ``points`` (P, 2) over the polygons (``inf`` without any), compiled
    (:func:`sd_point`, the arithmetic of :func:`signed_distances`).

    With ``pad`` (the broad phase, T15): ``min(sd, pad)`` - exact below ``pad``, ``pad`` (a lower bound)
    elsewhere; only the polygons near each point are looked at. ``cache``: a dict to keep the index in
    (the world model's)."""
    points = np.asarray(points, float).reshape(-1, 2)
    if not statics or not points.shape[0]:
        return np.full(points.shape[0], math.inf)
    return static_index(tuple(statics), cache).query(points, math.inf if pad is None else pad)
