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


def statics_clearance(statics: tuple, points: np.ndarray, pad: float | None = None, cache: dict | None = None
                      ) -> np.ndarray:
    """Least signed distance (P,) of ``points`` (P, 2) over the polygons (``inf`` without any).

    With ``pad`` (the broad phase, T15): polygons whose bounding box is farther than ``pad`` from the
    points' bounding box are not evaluated; every point's value is then capped at the least such box
    distance, a lower bound of their signed distances (so the result is a lower bound, exact for every
    value below ``pad``). ``cache``: a dict to keep the polygons' boxes in (the world model's)."""
    out = np.full(points.shape[0], math.inf)
    if not statics or not points.shape[0]:
        return out
    if pad is None:
        for poly in statics:
            out = np.minimum(out, poly.signed_distances(points))
        return out
    boxes = None if cache is None else cache.get("static boxes")
    if boxes is None:
        boxes = (np.array([p.box_lo for p in statics]), np.array([p.box_hi for p in statics]))
        if cache is not None:
            cache["static boxes"] = boxes
    lo, hi = boxes
    plo, phi = points.min(axis=0), points.max(axis=0)
    gap = np.maximum(np.maximum(lo - phi[None], plo[None] - hi), 0.0)          # box-to-box gaps (K, 2)
    dist = np.hypot(gap[:, 0], gap[:, 1])
    near = dist <= pad
    for k in np.nonzero(near)[0]:
        out = np.minimum(out, statics[k].signed_distances(points))
    if not near.all():
        out = np.minimum(out, float(dist[~near].min()))
    return out
