"""Workspace, obstacle predictions and the world model (docs/contract.md §3.2-3.3).

A scheme never sees the truth, only a *world model* made at decision time
``t0``: for each obstacle disk ``B_i`` (radius ``r_i``) a prediction
``b_i(t)`` of its centre for **every** ``t >= 0`` (time relative to ``t0``)
and an upper bound ``w_i`` on its speed, so that ``|b_i(t) - b_i(t')| <= w_i |t - t'|``.

A prediction's contract is small, and everything else is derived from it: four things,
:meth:`Prediction.positions`, :attr:`Prediction.speed_bound`, :meth:`Prediction.trace_distances`
(the exact distance from points to the set ``{ b(t) : t >= t_start }``, used for the rest phase
of a braking maneuver, docs/contract.md §5, item 2) and :meth:`Prediction.shifted` (the same
motion seen from ``t0 + dt``: this is what makes a model *time-consistent*).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import struct
import sys
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from collections.abc import Iterable
from typing import TYPE_CHECKING, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _validate as V
from . import limits as LIM
from .errors import InvalidInputError

__all__ = [
    "Workspace",
    "Prediction",
    "LinearPrediction",
    "SampledPrediction",
    "PeriodicPrediction",
    "WorldModel",
    "prediction_from_dict",
]


@dataclass(frozen=True)
class Workspace:
    """Closed axis-aligned rectangle ``[xmin, xmax] x [ymin, ymax]`` [m]; the robot disk must stay
    inside (walls are static obstacles; docs/contract.md §3.2, the paper's 100 m x 100 m workspace).

    Raises :class:`InvalidInputError` for a bound that is not a finite number within
    ``MAX_COORDINATE``, or unless ``xmax > xmin`` and ``ymax > ymin``."""

    xmin: float
    ymin: float
    xmax: float
    ymax: float

    def __post_init__(self) -> None:
        for name in ("xmin", "ymin", "xmax", "ymax"):
            object.__setattr__(self, name, V.real(f"workspace.{name}", getattr(self, name), maximum=LIM.MAX_COORDINATE))
        if not self.xmax > self.xmin:
            raise InvalidInputError("workspace.xmax", self.xmax, f"> workspace.xmin = {self.xmin}")
        if not self.ymax > self.ymin:
            raise InvalidInputError("workspace.ymax", self.ymax, f"> workspace.ymin = {self.ymin}")

    def to_dict(self) -> dict:
        """``{"xmin", "ymin", "xmax", "ymax"}`` in metres."""
        return {"xmin": self.xmin, "ymin": self.ymin, "xmax": self.xmax, "ymax": self.ymax}

    @classmethod
    def from_dict(cls, d: object) -> "Workspace":
        """Inverse of :meth:`to_dict`: a dict with exactly those keys (raises
        :class:`InvalidInputError` naming the field otherwise)."""
        _keys("world.workspace", d, {"xmin", "ymin", "xmax", "ymax"})
        return cls(d["xmin"], d["ymin"], d["xmax"], d["ymax"])  # type: ignore[index]


def _keys(field: str, d: object, keys: set[str]) -> None:
    """``d`` is a dict with exactly ``keys`` (a serialised record is read strictly)."""
    if not isinstance(d, dict) or set(d) != keys:
        got = sorted(map(str, d)) if isinstance(d, dict) else d
        raise InvalidInputError(field, got, "a dict with exactly the keys " + ", ".join(sorted(keys)))


def _radius(value: object) -> float:
    return V.real("prediction.radius", value, positive=True, maximum=LIM.MAX_RADIUS)


def _velocity(field: str, value: object) -> np.ndarray:
    v = V.array(field, value, (2,))
    if not math.hypot(v[0], v[1]) <= LIM.MAX_SPEED:
        raise InvalidInputError(field, v.tolist(), f"a velocity of speed <= {LIM.MAX_SPEED:g} m/s "
                                "(the valid range, docs/choices.md \"Limits\")")
    return v


def _growth(self: "Prediction", growth: object, max_radius: object) -> None:
    """Validate and set the growth law (``growth >= 0`` m/s, ``max_radius`` None or ``>= radius``)."""
    g = V.real("prediction.growth", growth, nonnegative=True, maximum=LIM.MAX_SPEED)
    cap = None if max_radius is None else V.real("prediction.max_radius", max_radius, positive=True,
                                                 maximum=LIM.MAX_RADIUS)
    if cap is not None and not cap >= self.radius:
        raise InvalidInputError("prediction.max_radius", cap, f"a cap >= the radius {self.radius}")
    object.__setattr__(self, "growth", g)
    object.__setattr__(self, "max_radius", cap)


def _growth_dict(o: "Prediction") -> dict:
    """The growth keys of a record: present only for an uncertain prediction (older records and
    digests of certain ones are unchanged)."""
    if o.growth == 0.0 and o.max_radius is None:
        return {}
    return {"growth": o.growth, "max_radius": o.max_radius}


def _regrown(new: "Prediction", old: "Prediction", dt: float) -> "Prediction":
    """``new`` (the shifted motion) with the growth law of ``old`` seen from ``dt``: radius ``r(dt)``
    (refused beyond the valid range, as a constructor would)."""
    object.__setattr__(new, "radius", _radius(old.radius_at(dt)))
    object.__setattr__(new, "growth", old.growth)
    object.__setattr__(new, "max_radius", old.max_radius)
    return new


def _prefix_sums(xs: np.ndarray) -> np.ndarray:
    """``[0, x0, x0 + x1, ...]`` by compensated (Neumaier) summation: each entry within an ulp or so of
    the exact prefix sum, however many terms (a plain running sum drifts by one rounding per term)."""
    out = np.empty(xs.shape[0] + 1)
    out[0] = 0.0
    s = c = 0.0
    for i, x in enumerate(xs.tolist()):
        t = s + x
        c += (s - t) + x if abs(s) >= abs(x) else (x - t) + s
        s = t
        out[i + 1] = s + c
    return out


def _shift(dt: object) -> float:
    """The argument of ``shifted``: a time ``0 <= dt <= MAX_TIME`` (one rule for every kind)."""
    return V.real("shifted(dt)", dt, nonnegative=True, maximum=LIM.MAX_TIME)


def _point_segment_distances(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Exact distances between points ``(n, 2)`` and segments ``a[k] b[k]`` ``(m, 2)``: ``(n, m)``."""
    ab = b - a  # (m, 2)
    ap = points[:, None, :] - a[None, :, :]  # (n, m, 2)
    den = np.einsum("mi,mi->m", ab, ab)
    num = np.einsum("nmi,mi->nm", ap, ab)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(den > 0.0, num / np.where(den > 0.0, den, 1.0), 0.0)
    s = np.clip(s, 0.0, 1.0)
    d = ap - s[..., None] * ab[None, :, :]
    return np.sqrt(np.einsum("nmi,nmi->nm", d, d))


def _point_ray_distances(points: np.ndarray, origins: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """Exact distance from ``points[k]`` to the ray ``origins[k] + velocity * s``, ``s >= 0``.

    The direction is normalised with ``hypot`` first, so a tiny but non-zero velocity
    (whose square would underflow) still gives the whole ray, as it must.
    """
    q = points - origins
    speed = float(np.hypot(velocity[0], velocity[1]))
    if speed == 0.0:
        return np.hypot(q[:, 0], q[:, 1])
    u = velocity / speed
    s = np.maximum(0.0, q @ u)
    d = q - s[:, None] * u[None, :]
    return np.hypot(d[:, 0], d[:, 1])


class Prediction(ABC):
    """A predicted obstacle disk: centre ``b(t)`` [m] for all ``t >= 0`` [s, from the model's time
    origin], ``radius`` [m], speed bound ``w`` [m/s] (docs/contract.md §3.3; the paper's world model,
    Fig. 5). Subclasses implement the contract in the module docstring; :class:`WorldModel` and the
    checker accept any subclass, certificates only the three built-in kinds."""

    radius: float
    #: ``g`` [m/s]: the disk's radius grows as ``r(t) = min(radius + g t, max_radius)`` (an uncertain
    #: prediction, docs/contract.md §12.1); 0 for a certain one.
    growth: float = 0.0
    #: the cap of the growing radius [m]; ``None``: unbounded (when ``growth > 0``).
    max_radius: float | None = None

    def radius_at(self, t: float) -> float:
        """``r(t) = min(radius + growth t, max_radius)`` [m] at model time ``t >= 0`` [s]."""
        if self.growth == 0.0:
            return self.radius
        r = self.radius + self.growth * t
        return r if self.max_radius is None else min(r, self.max_radius)

    @property
    def rest_radius(self) -> float:
        """The largest radius the disk ever reaches [m]: ``radius`` without growth, else ``max_radius``
        (``inf`` when uncapped) - what the rest phase must clear, forever."""
        if self.growth == 0.0:
            return self.radius
        return math.inf if self.max_radius is None else self.max_radius

    @property
    @abstractmethod
    def speed_bound(self) -> float:
        """``w`` [m/s]: an upper bound on ``|db/dt|`` for all ``t >= 0`` (a Lipschitz constant of ``b``,
        used by the moving-phase bound of docs/contract.md §5)."""

    @abstractmethod
    def positions(self, times: ArrayLike) -> NDArray[np.float64]:
        """Centres ``b(t)`` [m] at ``times`` [s] (shape (n,), each ``>= 0``): shape (n, 2). No
        validation (a hot path of the checker)."""

    @abstractmethod
    def trace_distances(self, points: ArrayLike, t_start: ArrayLike) -> NDArray[np.float64]:
        """Exact ``inf_{t >= t_start[k]} |points[k] - b(t)|`` [m] for each k (shapes (n, 2), (n,)): the
        rest-phase distance of docs/contract.md §5, item 2 (T2 in proofs/THEOREMS.md). No validation."""

    def trace_pieces(self) -> tuple | None:
        """The trace as data for the fast engine: ``(ta, tb, a, b, ray_t, ray_o, ray_v)`` meaning
        segments ``a[k] -> b[k]`` travelled during ``[ta[k], tb[k]]`` (``ta = -inf, tb = inf``: always in
        the future) and, for ``t >= ray_t``, the ray ``ray_o + ray_v (t - ray_t)``. ``None``: not
        available (the engine then calls :meth:`trace_distances`)."""
        return None

    @abstractmethod
    def shifted(self, dt: float) -> "Prediction":
        """The same motion with time origin moved to ``dt`` [s]: ``b'(t) = b(t + dt)`` (what makes a
        model time-consistent, docs/contract.md §6). Raises :class:`InvalidInputError` unless
        ``0 <= dt <= MAX_TIME``."""

    @abstractmethod
    def to_dict(self) -> dict:
        """JSON-ready description, with a ``kind`` key (see :func:`prediction_from_dict`)."""

    def speed_bound_from(self, t0: float) -> float:
        """A bound [m/s] on the speed for ``t >= t0`` [s] (never above :attr:`speed_bound`): what the
        model shifted to ``t0`` bounds. Default: :attr:`speed_bound`."""
        return self.speed_bound

    def position(self, t: float) -> NDArray[np.float64]:
        """The centre ``b(t)`` [m] at one time ``t >= 0`` [s], shape (2,) (:meth:`positions` at one time)."""
        return self.positions(np.array([float(t)]))[0]

    def breakpoints(self, t_a: float, t_b: float) -> NDArray[np.float64] | None:
        """Times [s] in ``(t_a, t_b)`` where the (piecewise-linear) motion changes velocity, sorted;
        ``None`` if the motion is not piecewise linear (then :mod:`safety.exact` cannot be used)."""
        return None


@dataclass(frozen=True, eq=False)
class LinearPrediction(Prediction):
    """Constant linear motion ``b(t) = position + velocity * t``; ``w = |velocity|``.

    ``position`` [m] at the model's time origin (stored as :attr:`position0`; :meth:`position`
    evaluates ``b(t)``), ``velocity`` [m/s], ``radius`` [m]. Raises :class:`InvalidInputError` for a
    malformed or out-of-range position, velocity or radius.
    """

    position0: np.ndarray
    velocity: np.ndarray
    radius: float
    growth: float = 0.0
    max_radius: float | None = None

    def __init__(self, position: ArrayLike, velocity: ArrayLike, radius: float, growth: float = 0.0,
                 max_radius: float | None = None):
        object.__setattr__(self, "position0", V.array("prediction.position", position, (2,), maximum=LIM.MAX_COORDINATE))
        object.__setattr__(self, "velocity", _velocity("prediction.velocity", velocity))
        object.__setattr__(self, "radius", _radius(radius))
        _growth(self, growth, max_radius)

    @property
    def start(self) -> NDArray[np.float64]:
        """``b(0)`` [m], the ``position`` argument (an alias of :attr:`position0`)."""
        return self.position0

    @property
    def speed_bound(self) -> float:
        """See :attr:`Prediction.speed_bound`: ``|velocity|`` [m/s], exact."""
        return float(math.hypot(self.velocity[0], self.velocity[1]))

    def positions(self, times: ArrayLike) -> NDArray[np.float64]:
        """See :meth:`Prediction.positions`: ``position + velocity * t``."""
        t = np.asarray(times, dtype=float)
        return self.position0[None, :] + t[:, None] * self.velocity[None, :]

    def trace_distances(self, points: ArrayLike, t_start: ArrayLike) -> NDArray[np.float64]:
        """See :meth:`Prediction.trace_distances`: the distance to the ray ``b(t_start) + velocity s``,
        ``s >= 0`` (closed form)."""
        return _point_ray_distances(np.asarray(points, float), self.positions(t_start), self.velocity)

    def breakpoints(self, t_a: float, t_b: float) -> NDArray[np.float64]:
        """See :meth:`Prediction.breakpoints`: none (the velocity never changes), an empty array."""
        return np.zeros(0)

    def trace_pieces(self) -> tuple:
        """See :meth:`Prediction.trace_pieces`: no segments, the ray from ``position`` at ``t = 0``."""
        e = np.zeros(0)
        return (e, e, np.zeros((0, 2)), np.zeros((0, 2)), 0.0, self.position0, self.velocity)

    def shifted(self, dt: float) -> "LinearPrediction":
        """See :meth:`Prediction.shifted`: the start moves to ``position + velocity * dt``."""
        dt = _shift(dt)
        new = LinearPrediction(self.position0 + dt * self.velocity, self.velocity, self.radius)
        return _regrown(new, self, dt)  # type: ignore[return-value]

    def to_dict(self) -> dict:
        """See :meth:`Prediction.to_dict`: ``{"kind": "linear", "position", "velocity", "radius"}``."""
        return {"kind": "linear", "position": self.position0.tolist(), "velocity": self.velocity.tolist(),
                "radius": self.radius, **_growth_dict(self)}


@dataclass(frozen=True, eq=False)
class SampledPrediction(Prediction):
    """Known samples ``(times[i], positions[i])`` joined by straight segments
    (piecewise-linear interpolation), then constant linear motion forever with
    ``tail_velocity`` from the last sample (docs/contract.md §3.3, paper Fig. 5).

    ``times`` start at 0 and strictly increase; the last one is the knowledge
    horizon ``t_F``. ``tail_velocity`` defaults to the velocity of the last
    segment (the velocity at ``t_F``); with a single sample it is required.
    ``w`` = the largest segment speed or the tail speed. Units: s, m, m/s.

    Raises :class:`InvalidInputError` for times that do not start at 0 or do not strictly
    increase, a row count that differs from the times', a missing ``tail_velocity`` with one sample,
    or any number or segment speed outside the valid range (:mod:`safety.limits`).
    """

    times: np.ndarray
    samples: np.ndarray
    radius: float
    tail_velocity: np.ndarray
    growth: float = 0.0
    max_radius: float | None = None

    def __init__(self, times: ArrayLike, positions: ArrayLike, radius: float,
                 tail_velocity: ArrayLike | None = None, growth: float = 0.0, max_radius: float | None = None):
        if hasattr(times, "__len__") and len(times) > LIM.MAX_SAMPLES:  # type: ignore[arg-type]
            raise InvalidInputError("prediction.times", f"{len(times)} samples", f"at most {LIM.MAX_SAMPLES} samples")  # type: ignore[arg-type]
        t = V.array("prediction.times", times, (None,), maximum=LIM.MAX_TIME)
        p = V.array("prediction.positions", positions, (None, 2), maximum=LIM.MAX_COORDINATE)
        if p.shape[0] != t.shape[0]:
            raise InvalidInputError("prediction.positions", p.shape, f"one row per time ({t.shape[0]} rows)")
        if t[0] != 0.0:
            raise InvalidInputError("prediction.times", t[0], "a sequence starting at 0.0 (time relative to the model's t0)")
        if np.any(np.diff(t) <= 0.0):
            i = int(np.argmax(np.diff(t) <= 0.0))
            raise InvalidInputError("prediction.times", t.tolist(), f"strictly increasing (times[{i + 1}] = {t[i + 1]} <= times[{i}] = {t[i]})")
        if tail_velocity is None:
            if t.shape[0] < 2:
                raise InvalidInputError("prediction.tail_velocity", None, "given when there is a single sample")
            tv = _velocity("prediction.tail_velocity (the last segment's velocity)", (p[-1] - p[-2]) / (t[-1] - t[-2]))
        else:
            tv = _velocity("prediction.tail_velocity", tail_velocity)
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "samples", p)
        object.__setattr__(self, "radius", _radius(radius))
        object.__setattr__(self, "tail_velocity", tv)
        seg = np.diff(p, axis=0)
        speeds = np.hypot(seg[:, 0], seg[:, 1]) / np.diff(t) if t.shape[0] > 1 else np.zeros(0)
        if speeds.size and not speeds.max() <= LIM.MAX_SPEED:
            i = int(np.argmax(speeds))
            raise InvalidInputError("prediction.positions", p[i: i + 2].tolist(),
                                    f"samples whose segment speeds are <= {LIM.MAX_SPEED:g} m/s (segment {i} "
                                    f"moves at {speeds[i]:.6g} m/s; the valid range, docs/choices.md \"Limits\")")
        w = max([float(math.hypot(tv[0], tv[1]))] + speeds.tolist())
        object.__setattr__(self, "_w", w)
        _growth(self, growth, max_radius)

    def speed_bound_from(self, t0: float) -> float:
        """See :meth:`Prediction.speed_bound_from`: the largest of the tail speed and the speeds of the
        segments still ahead at ``t0`` (ending after it) [m/s]."""
        t = self.times
        if t.shape[0] < 2 or t0 < t[1]:
            return self.speed_bound          # every segment is still ahead
        got = self.__dict__.get("_ahead")
        if got is None:                      # suffix maxima of the segment speeds, once
            seg = np.diff(self.samples, axis=0)
            speeds = np.hypot(seg[:, 0], seg[:, 1]) / np.diff(t)
            got = (np.maximum.accumulate(speeds[::-1])[::-1], float(math.hypot(self.tail_velocity[0], self.tail_velocity[1])))
            object.__setattr__(self, "_ahead", got)
        suffix, tail = got
        i = int(np.searchsorted(t[1:], t0, side="right"))   # the first segment ending after t0
        return max(tail, float(suffix[i])) if i < suffix.shape[0] else tail

    @property
    def horizon(self) -> float:
        """``t_F`` [s]: the time of the last known sample (the knowledge horizon)."""
        return float(self.times[-1])

    @property
    def speed_bound(self) -> float:
        """See :attr:`Prediction.speed_bound`: the largest segment speed or the tail speed [m/s]."""
        return self._w  # type: ignore[attr-defined]

    def positions(self, times: ArrayLike) -> NDArray[np.float64]:
        """See :meth:`Prediction.positions`: ``numpy.interp`` between the samples up to ``t_F``, then
        ``samples[-1] + tail_velocity (t - t_F)``."""
        t = np.asarray(times, dtype=float)
        tf = self.times[-1]
        out = np.empty((t.shape[0], 2))
        out[:, 0] = np.interp(t, self.times, self.samples[:, 0])
        out[:, 1] = np.interp(t, self.times, self.samples[:, 1])
        late = t > tf
        if np.any(late):
            out[late] = self.samples[-1] + (t[late] - tf)[:, None] * self.tail_velocity[None, :]
        return out

    def trace_distances(self, points: ArrayLike, t_start: ArrayLike) -> NDArray[np.float64]:
        """See :meth:`Prediction.trace_distances`: the least of the distances to the known segments
        still ahead (each clipped to start at ``t_start``) and to the tail ray."""
        pts = np.asarray(points, float)
        ts = np.asarray(t_start, float)
        tf = self.times[-1]
        # the tail ray, from b(max(t_start, t_F))
        d = _point_ray_distances(pts, self.positions(np.maximum(ts, tf)), self.tail_velocity)
        if self.times.shape[0] > 1:
            # known segments i: [times[i], times[i+1]], clipped to start at t_start (vectorised)
            t0 = self.times[:-1][None, :]
            t1 = self.times[1:][None, :]
            starts_t = np.maximum(t0, ts[:, None])                      # (n, m)
            live = t1 > ts[:, None]
            if live.any():
                a = self.positions(starts_t.ravel()).reshape(starts_t.shape + (2,))   # (n, m, 2)
                b = self.samples[1:][None, :, :]
                ab = b - a
                ap = pts[:, None, :] - a
                den = np.einsum("nmi,nmi->nm", ab, ab)
                num = np.einsum("nmi,nmi->nm", ap, ab)
                sc = np.clip(np.where(den > 0.0, num / np.where(den > 0.0, den, 1.0), 0.0), 0.0, 1.0)
                q = ap - sc[..., None] * ab
                dseg = np.where(live, np.sqrt(np.einsum("nmi,nmi->nm", q, q)), np.inf)
                d = np.minimum(d, dseg.min(axis=1))
        return d

    def breakpoints(self, t_a: float, t_b: float) -> NDArray[np.float64]:
        """See :meth:`Prediction.breakpoints`: the sample times strictly inside ``(t_a, t_b)``."""
        t = self.times
        return t[(t > t_a) & (t < t_b)].copy()

    def trace_pieces(self) -> tuple:
        """See :meth:`Prediction.trace_pieces`: the known segments, then the tail ray from ``t_F``."""
        t, p = self.times, self.samples
        return (t[:-1], t[1:], p[:-1], p[1:], float(t[-1]), p[-1], self.tail_velocity)

    def shifted(self, dt: float) -> "SampledPrediction":
        """See :meth:`Prediction.shifted`: the samples after ``dt``, re-based, with ``b(dt)`` as the
        first one (the horizon shrinks by ``dt``; knots closer than rounding are merged)."""
        dt = _shift(dt)
        keep = self.times > dt
        times = np.concatenate([[0.0], self.times[keep] - dt])
        pos = np.concatenate([self.positions(np.array([dt])), self.samples[keep]])
        if times.shape[0] > 1 and not np.all(np.diff(times) > 0.0):
            # knots closer than the rounding of ``t - dt`` collapse: keep the first of each run, so that
            # times stay strictly increasing (the motion moves by at most w * ulp(t), far below the margin)
            live = np.concatenate([[True], np.diff(times) > 0.0])
            times, pos = times[live], pos[live]
        if not np.abs(pos[0]).max() <= LIM.MAX_COORDINATE:     # the tail carried it out of range
            raise InvalidInputError("shifted(dt)", dt, "a shift that keeps the prediction within "
                                    f"{LIM.MAX_COORDINATE:g} m (the valid range)")
        return _regrown(SampledPrediction._trusted(times, pos, self.radius, self.tail_velocity), self, dt)  # type: ignore[return-value]

    @classmethod
    def _trusted(cls, times: np.ndarray, samples: np.ndarray, radius: float, tail: np.ndarray,
                 w: float | None = None) -> "SampledPrediction":
        """Build from data derived from an already validated prediction (no re-validation: hot path).
        ``shifted`` keeps times strictly increasing from 0 and every number finite. ``w``: the speed
        bound when the caller has computed it exactly as below."""
        new = object.__new__(cls)
        times.setflags(write=False)
        samples.setflags(write=False)
        object.__setattr__(new, "times", times)
        object.__setattr__(new, "samples", samples)
        object.__setattr__(new, "radius", radius)
        object.__setattr__(new, "tail_velocity", tail)
        if w is None:
            w = float(math.hypot(tail[0], tail[1]))
            if times.shape[0] > 1:
                seg = np.diff(samples, axis=0)
                w = max(w, float((np.hypot(seg[:, 0], seg[:, 1]) / np.diff(times)).max()))
        object.__setattr__(new, "_w", float(w))
        return new

    def to_dict(self) -> dict:
        """See :meth:`Prediction.to_dict`: ``{"kind": "sampled", "times", "positions", "radius",
        "tail_velocity"}``."""
        return {"kind": "sampled", "times": self.times.tolist(), "positions": self.samples.tolist(),
                "radius": self.radius, "tail_velocity": self.tail_velocity.tolist(), **_growth_dict(self)}


@dataclass(frozen=True, eq=False)
class PeriodicPrediction(Prediction):
    """A closed polyline path travelled forever at constant ``speed`` (full knowledge).

    ``vertices`` (n >= 2, the closing segment from the last vertex back to the
    first is implied); ``phase`` is the arc length along the path at ``t = 0``.
    ``b(t)`` is the point at arc length ``(phase + speed t) mod length``; ``w = speed``.
    Its trace from any time on is the whole closed path (or one point if ``speed == 0``).
    Units: m, m/s, m (``phase``, taken modulo the path length).

    Raises :class:`InvalidInputError` for fewer than 2 vertices, a path of zero length, or any
    number outside the valid range (:mod:`safety.limits`).
    """

    vertices: np.ndarray
    speed: float
    radius: float
    phase: float = 0.0
    growth: float = 0.0
    max_radius: float | None = None
    if TYPE_CHECKING:   # set in __init__ (not a dataclass field: it would change the repr)
        length: float = field(init=False)

    def __init__(self, vertices: ArrayLike, speed: float, radius: float, phase: float = 0.0, growth: float = 0.0,
                 max_radius: float | None = None):
        if hasattr(vertices, "__len__") and len(vertices) > LIM.MAX_SAMPLES:  # type: ignore[arg-type]
            raise InvalidInputError("prediction.vertices", f"{len(vertices)} vertices", f"at most {LIM.MAX_SAMPLES} vertices")  # type: ignore[arg-type]
        v = V.array("prediction.vertices", vertices, (None, 2), maximum=LIM.MAX_COORDINATE)
        if v.shape[0] < 2:
            raise InvalidInputError("prediction.vertices", v.tolist(), "a list of at least 2 vertices")
        closed = np.vstack([v, v[:1]])
        seg = np.hypot(*np.diff(closed, axis=0).T)
        cum = _prefix_sums(seg)            # compensated: each arc length within an ulp of the exact sum
        length = float(cum[-1])
        if not length > 0.0:
            raise InvalidInputError("prediction.vertices", v.tolist(), "a path of positive length")
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "speed", V.real("prediction.speed", speed, nonnegative=True, maximum=LIM.MAX_SPEED))
        object.__setattr__(self, "radius", _radius(radius))
        object.__setattr__(self, "phase", V.real("prediction.phase", phase) % length)
        if not length <= LIM.MAX_PATH_LENGTH:
            raise InvalidInputError("prediction.vertices", f"a closed path of {length:.6g} m",
                                    f"a closed path of at most {LIM.MAX_PATH_LENGTH:g} m (the valid range)")
        cum.setflags(write=False)
        closed.setflags(write=False)
        object.__setattr__(self, "_closed", closed)
        object.__setattr__(self, "_cum", cum)
        object.__setattr__(self, "length", length)
        _growth(self, growth, max_radius)
        self.trace_pieces()   # computed once, shared by every shifted copy

    @property
    def speed_bound(self) -> float:
        """See :attr:`Prediction.speed_bound`: ``speed`` [m/s], exact."""
        return self.speed

    def arc_points(self, s: ArrayLike) -> NDArray[np.float64]:
        """Points [m] at arc lengths ``s`` [m] along the closed path (any real; taken modulo the
        length), shape (n, 2). No validation."""
        arc = np.mod(np.asarray(s, float), self.length)
        cum = self._cum  # type: ignore[attr-defined]
        out = np.empty((arc.shape[0], 2))
        out[:, 0] = np.interp(arc, cum, self._closed[:, 0])  # type: ignore[attr-defined]
        out[:, 1] = np.interp(arc, cum, self._closed[:, 1])  # type: ignore[attr-defined]
        return out

    def positions(self, times: ArrayLike) -> NDArray[np.float64]:
        """See :meth:`Prediction.positions`: the points at arc length ``phase + speed t``."""
        return self.arc_points(self.phase + self.speed * np.asarray(times, float))

    def trace_distances(self, points: ArrayLike, t_start: ArrayLike) -> NDArray[np.float64]:
        """See :meth:`Prediction.trace_distances`: the distance to the whole closed path, whatever
        ``t_start`` (to the one point ``b(0)`` when ``speed == 0``)."""
        pts = np.asarray(points, float)
        if self.speed == 0.0:
            q = pts - self.positions(np.zeros(1))
            return np.hypot(q[:, 0], q[:, 1])
        c = self._closed  # type: ignore[attr-defined]
        return _point_segment_distances(pts, c[:-1], c[1:]).min(axis=1)

    def breakpoints(self, t_a: float, t_b: float) -> NDArray[np.float64]:
        """See :meth:`Prediction.breakpoints`: the times the centre passes a vertex in ``(t_a, t_b)``
        (none when ``speed == 0``)."""
        if self.speed == 0.0 or not t_b > t_a:
            return np.zeros(0)
        cum = self._cum[:-1]  # type: ignore[attr-defined]
        sa = self.phase + self.speed * t_a
        sb = self.phase + self.speed * t_b
        n0 = math.floor(sa / self.length)
        n1 = math.floor(sb / self.length)
        arcs = (np.arange(n0, n1 + 1)[:, None] * self.length + cum[None, :]).ravel()
        arcs = arcs[(arcs > sa) & (arcs < sb)]
        return np.sort((arcs - self.phase) / self.speed)

    def trace_pieces(self) -> tuple:
        """See :meth:`Prediction.trace_pieces`: every edge, always ahead (``ta = -inf``, ``tb = inf``),
        and a motionless ray; computed once and shared by shifted copies."""
        c = self._closed  # type: ignore[attr-defined]
        if self.speed == 0.0:
            e = np.zeros(0)
            return (e, e, np.zeros((0, 2)), np.zeros((0, 2)), 0.0, self.position(0.0), np.zeros(2))
        got = self.__dict__.get("_pieces")   # the same for every phase: shared by shifted copies
        if got is None:
            n = c.shape[0] - 1
            ta, tb, z = np.full(n, -np.inf), np.full(n, np.inf), np.zeros(2)
            for x in (ta, tb, z):
                x.setflags(write=False)
            got = (ta, tb, c[:-1], c[1:], 0.0, c[0], z)
            object.__setattr__(self, "_pieces", got)
        return got

    def shifted(self, dt: float) -> "PeriodicPrediction":
        """See :meth:`Prediction.shifted`: the same path, with ``phase + speed dt`` (mod the length)."""
        dt = _shift(dt)
        # the same validated path (shared read-only arrays); only the phase moves - exactly the
        # value ``PeriodicPrediction(vertices, speed, radius, phase + speed dt)`` would store
        new = object.__new__(PeriodicPrediction)
        new.__dict__.update(self.__dict__)
        phase = self.phase + self.speed * dt
        object.__setattr__(new, "phase", float(phase) % self.length)
        return _regrown(new, self, dt)  # type: ignore[return-value]

    def to_dict(self) -> dict:
        """See :meth:`Prediction.to_dict`: ``{"kind": "periodic", "vertices", "speed", "radius",
        "phase"}``."""
        return {"kind": "periodic", "vertices": self.vertices.tolist(), "speed": self.speed,
                "radius": self.radius, "phase": self.phase, **_growth_dict(self)}


#: The prediction kinds a serialised world, a certificate and the independent checker know, by
#: their ``kind`` key, with the exact keys of each record (plus ``growth`` and ``max_radius``, both or
#: neither, for an uncertain prediction). A user-defined :class:`Prediction` works
#: with the checker and the filter, but cannot be serialised or certified (it is refused up front).
BUILTIN_KINDS = {"linear": {"kind", "position", "velocity", "radius"},
                 "sampled": {"kind", "times", "positions", "radius", "tail_velocity"},
                 "periodic": {"kind", "vertices", "speed", "radius", "phase"}}


def prediction_from_dict(d: object) -> Prediction:
    """Inverse of ``Prediction.to_dict`` for the three built-in kinds: a dict with a ``kind`` of
    ``"linear"``, ``"sampled"`` or ``"periodic"`` and exactly that kind's keys. Raises
    :class:`InvalidInputError` naming the field for anything else or an invalid value."""
    kind = d.get("kind") if isinstance(d, dict) else None
    if not isinstance(kind, str) or kind not in BUILTIN_KINDS:
        raise InvalidInputError("prediction.kind", kind, "one of 'linear', 'sampled', 'periodic'")
    assert isinstance(d, dict)
    keys = BUILTIN_KINDS[kind] | ({"growth", "max_radius"} if "growth" in d or "max_radius" in d else set())
    _keys(f"prediction ({kind})", d, keys)
    g = {"growth": d["growth"], "max_radius": d["max_radius"]} if "growth" in keys else {}
    if kind == "linear":
        return LinearPrediction(d["position"], d["velocity"], d["radius"], **g)
    if kind == "sampled":
        return SampledPrediction(d["times"], d["positions"], d["radius"], d["tail_velocity"], **g)
    return PeriodicPrediction(d["vertices"], d["speed"], d["radius"], d["phase"], **g)


def is_builtin(o: object) -> bool:
    """``o`` is exactly one of the built-in prediction kinds (not a subclass, which may redefine it)."""
    return type(o) in (LinearPrediction, SampledPrediction, PeriodicPrediction)


@dataclass(frozen=True, eq=False)
class WorldModel:
    """The predicted world at decision time: obstacle predictions and a workspace (or ``None``, the
    unbounded plane); docs/contract.md §3.3, the paper's world model (§IV, Fig. 5).

    ``obstacles`` may also hold static polygons (:class:`safety.StaticPolygon`, docs/contract.md
    §14): they are kept apart, in :attr:`statics` (``obstacles`` holds the predictions only).

    Raises :class:`InvalidInputError` unless ``obstacles`` is an iterable of :class:`Prediction`
    and :class:`StaticPolygon` objects (at most ``MAX_OBSTACLES`` of each) and ``workspace`` a
    :class:`Workspace` or None."""

    obstacles: tuple[Prediction, ...]
    workspace: Workspace | None = None
    statics: tuple = ()
    _digest: list = field(default_factory=list, repr=False, compare=False)
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __init__(self, obstacles: object = (), workspace: Workspace | None = None):
        try:
            # any object is taken and checked: a non-iterable raises TypeError here, refused below
            obs = tuple(cast("Iterable[object]", obstacles))
        except TypeError:
            raise InvalidInputError("world.obstacles", obstacles, "an iterable of Prediction objects") from None
        from .static import StaticPolygon
        if any(type(o).__module__.startswith("shapely") for o in obs):   # shapely (Multi)Polygons, converted
            from .maps import polygons_from_shapely
            obs = tuple(q for o in obs for q in (polygons_from_shapely(o) if type(o).__module__.startswith("shapely")
                                                  else [o]))
        statics = tuple(o for o in obs if isinstance(o, StaticPolygon))
        obs = tuple(o for o in obs if not isinstance(o, StaticPolygon))
        if len(obs) > LIM.MAX_OBSTACLES or len(statics) > LIM.MAX_OBSTACLES:
            raise InvalidInputError("world.obstacles", f"{len(obs)} predictions and {len(statics)} polygons",
                                    f"at most {LIM.MAX_OBSTACLES} of each")
        nv = sum(p.vertices.shape[0] for p in statics)
        if nv > LIM.MAX_STATIC_VERTICES:
            raise InvalidInputError("world.statics", f"{nv} vertices", f"at most {LIM.MAX_STATIC_VERTICES} vertices in "
                                    "all (the valid range, docs/choices.md \"Limits\")")
        for i, o in enumerate(obs):
            if not isinstance(o, Prediction):
                raise InvalidInputError(f"world.obstacles[{i}]", o, "a Prediction (e.g. LinearPrediction) or a "
                                        "StaticPolygon")
        if workspace is not None and not isinstance(workspace, Workspace):
            raise InvalidInputError("world.workspace", workspace, "a Workspace or None")
        object.__setattr__(self, "obstacles", obs)
        object.__setattr__(self, "statics", statics)
        object.__setattr__(self, "workspace", workspace)
        object.__setattr__(self, "_digest", [])
        # the fast engine's per-model data, derived from the predictions (never semantic: the
        # certificate checker reads none of it, so a corrupted entry can only get a claim refused)
        object.__setattr__(self, "_cache", {})

    def centres(self, times: ArrayLike) -> NDArray[np.float64]:
        """Every obstacle's centre [m] at ``times`` [s] (shape (G,), each >= 0): shape (N, G, 2). No
        validation (a hot path). The built-in prediction kinds are evaluated in one compiled pass
        with exactly the values of their ``positions`` (bit for bit); any other kind by its own
        ``positions``."""
        t = np.ascontiguousarray(times, dtype=float).reshape(-1)
        if not t.flags.writeable:           # a certificate's frozen times: one compiled signature, not two
            t = t.copy()
        if "motion" not in self._cache:
            self._cache["motion"] = _motion(self)
        motion = self._cache["motion"]
        if motion is not None:
            from ._kernel import grid_positions
            return grid_positions(t, *motion)
        if not self.obstacles:
            return np.zeros((0, t.shape[0], 2))
        return np.stack([o.positions(t) for o in self.obstacles])

    def shifted(self, dt: float) -> "WorldModel":
        """The same predicted motion seen from ``t0 + dt`` [s] (a time-consistent next model, as the
        kernel theorem needs, docs/contract.md §6): every prediction's :meth:`Prediction.shifted`.
        Raises :class:`InvalidInputError` unless ``0 <= dt <= MAX_TIME``."""
        dt = _shift(dt)
        return WorldModel([o.shifted(dt) for o in self.obstacles] + list(self.statics), self.workspace)

    def to_dict(self) -> dict:
        """``{"obstacles": [prediction records], "workspace": record or None}`` (JSON-ready, exact:
        floats round-trip); see :meth:`from_dict`."""
        d = {"obstacles": [o.to_dict() for o in self.obstacles],
             "workspace": None if self.workspace is None else self.workspace.to_dict()}
        if self.statics:               # only then: a world without polygons keeps its Part I record
            d["statics"] = [p.to_dict() for p in self.statics]
        return d

    @classmethod
    def from_dict(cls, d: object) -> "WorldModel":
        """Inverse of :meth:`to_dict`, read strictly (raises :class:`InvalidInputError` naming the field)."""
        if not (isinstance(d, dict) and "statics" in d):
            _keys("world", d, {"obstacles", "workspace"})
        else:
            _keys("world", d, {"obstacles", "workspace", "statics"})
        assert isinstance(d, dict)
        obs, ws = d["obstacles"], d["workspace"]
        from .static import StaticPolygon
        polys = d.get("statics", [])
        if not isinstance(polys, list) or len(polys) > LIM.MAX_OBSTACLES:
            raise InvalidInputError("world.statics", type(polys).__name__, f"a list of at most {LIM.MAX_OBSTACLES} "
                                    "polygon records")
        total = sum(len(q["vertices"]) if isinstance(q, dict) and isinstance(q.get("vertices"), list) else 0
                    for q in polys)
        if total > LIM.MAX_STATIC_VERTICES:
            raise InvalidInputError("world.statics", f"{total} vertices", f"at most {LIM.MAX_STATIC_VERTICES} vertices "
                                    "in all (the valid range, docs/choices.md \"Limits\")")
        statics = []
        for i, q in enumerate(polys):
            try:
                statics.append(StaticPolygon.from_dict(q))
            except InvalidInputError as e:
                raise InvalidInputError(f"world.statics[{i}]", e.value, f"a valid polygon record ({e})") from None
        if not isinstance(obs, list):
            raise InvalidInputError("world.obstacles", obs, "a list of prediction records")
        if len(obs) > LIM.MAX_OBSTACLES:
            raise InvalidInputError("world.obstacles", f"{len(obs)} obstacles", f"at most {LIM.MAX_OBSTACLES} obstacles")
        preds = []
        for i, o in enumerate(obs):
            try:
                preds.append(prediction_from_dict(o))
            except InvalidInputError as e:
                raise InvalidInputError(f"world.obstacles[{i}]", e.value, f"a valid prediction record ({e})") from None
        return cls(preds + statics, None if ws is None else Workspace.from_dict(ws))

    def digest(self) -> str:
        """SHA-256 of a canonical binary form of :meth:`to_dict` (keys sorted, every number as
        little-endian float64): binds a certificate to this model. Equal models (also after a
        JSON round trip, which is exact) have equal digests. The bytes are those of
        :func:`_canonical` over ``{"obstacles": [...], "workspace": ...}``; the built-in kinds are
        written directly (the same bytes, ``tests/test_certificates.py`` checks it)."""
        if not self._digest:
            parts: list = [b"{obstacles:"]    # bytes, and the compiled pass's uint8 array (joined as a buffer)
            obs = self.obstacles
            if obs:
                parts.append(b"[" + str(len(obs)).encode())
                body = _motion_bytes(self)
                if body is not None:
                    parts.append(body)
                else:
                    for o in obs:
                        _raw_bytes(o, parts)
                parts.append(b"]")
            else:
                _canonical([], parts)
            if self.statics:          # keys in sorted order: obstacles, statics, workspace
                parts.append(b"statics:")
                _canonical([{"kind": "polygon", "vertices": p.vertices} for p in self.statics], parts)
            parts.append(b"workspace:")
            ws = self.workspace
            if ws is None:
                parts.append(b"n;")
            else:                     # _canonical(ws.to_dict()): keys xmax, xmin, ymax, ymin
                parts.append(b"{xmax:" + _flt(ws.xmax) + b"xmin:" + _flt(ws.xmin) + b"ymax:" + _flt(ws.ymax)
                             + b"ymin:" + _flt(ws.ymin) + b"}")
            parts.append(b"}")
            self._digest.append(hashlib.sha256(b"".join(parts)).hexdigest())
        return self._digest[0]

    def _digest_generic(self) -> str:
        """:meth:`digest` by the generic encoder alone, from the raw predictions, never cached (the
        definition: what the independent certificate checker, ``proofs``, compares - it runs none of
        the engine's code - and what the tests hold :meth:`digest` to)."""
        parts: list[bytes] = []
        d: dict = {"obstacles": [_raw(o) for o in self.obstacles],
                   "workspace": None if self.workspace is None else self.workspace.to_dict()}
        if self.statics:
            d["statics"] = [{"kind": "polygon", "vertices": p.vertices} for p in self.statics]
        _canonical(d, parts)
        return hashlib.sha256(b"".join(parts)).hexdigest()


def _motion(world: "WorldModel", scalars: list | None = None) -> tuple | None:
    """The motion of every obstacle as flat arrays for :func:`safety._kernel.grid_positions`, or
    ``None`` when some prediction is not one of the built-in kinds (exact types: a subclass may
    override ``positions``). ``scalars``: a list that gets, for each prediction,
    ``(speed_bound, radius, growth, max_radius - radius or inf, tail speed or 0, rest_radius)`` (the
    compiled engine's fresh preparation reads them in the same pass; a periodic prediction's tail
    speed is 0, its speed bound holds from any time on)."""
    obs = world.obstacles
    N = len(obs)
    kinds: list[int] = []
    counts: list[int] = []
    rows: list[tuple] = []         # each obstacle's five parameters, made one array below
    knots, vals = [], []
    inf = math.inf
    for o in obs:
        t = type(o)
        if t is SampledPrediction:
            tm, sm = o.times, o.samples  # type: ignore[attr-defined]
            tvx, tvy = o.tail_velocity.tolist()  # type: ignore[attr-defined]
            lx, ly = sm[-1].tolist()
            kinds.append(1)
            rows.append((tm[-1], lx, ly, tvx, tvy))
            knots.append(tm)
            vals.append(sm)
            counts.append(tm.shape[0])
            tail = math.hypot(tvx, tvy)
            w = o._w  # type: ignore[attr-defined]     # its speed_bound
        elif t is LinearPrediction:
            p, v = o.position0, o.velocity  # type: ignore[attr-defined]
            px, py = p.tolist()
            vx, vy = v.tolist()
            kinds.append(0)
            counts.append(0)
            rows.append((0.0, px, py, vx, vy))
            tail = 0.0
            w = o.speed_bound
        elif t is PeriodicPrediction:
            kinds.append(2)
            rows.append((o.phase, o.speed, o.length, 0.0, 0.0))  # type: ignore[attr-defined]
            knots.append(o._cum)  # type: ignore[attr-defined]
            vals.append(o._closed)  # type: ignore[attr-defined]
            counts.append(o._cum.shape[0])  # type: ignore[attr-defined]
            tail = 0.0
            w = o.speed  # type: ignore[attr-defined]     # its speed_bound
        else:
            return None
        if scalars is not None:
            r, mr = o.radius, o.max_radius
            scalars.append((w, r, float(o.growth), inf if mr is None else mr - r, tail, o.rest_radius))
    kind = np.array(kinds, np.int64)
    count = np.array(counts, np.int64)
    par = np.fromiter(itertools.chain.from_iterable(rows), float, 5 * N).reshape(N, 5)
    firsts, at = [], 0
    for n in counts:                 # each obstacle's first knot: the counts' running sum
        firsts.append(at)
        at += n
    first = np.array(firsts, np.int64)
    xp = np.concatenate(knots) if knots else np.zeros(0)
    fxy = np.concatenate(vals).T.copy() if vals else np.zeros((2, 0))   # rows x and y, each contiguous
    return kind, first, count, xp, fxy[0], fxy[1], par


def _canonical(x, out: list) -> None:
    """The canonical binary form: dicts ``{`` key ``:`` value ... ``}`` with sorted keys, strings
    ``s...;``, ``None`` ``n;``, lists of dicts ``[n ... ]``, arrays and lists of numbers ``a(shape)``
    + little-endian float64 bytes, numbers ``f`` + 8 bytes."""
    if isinstance(x, dict):
        out.append(b"{")
        for k in sorted(x):
            out.append(k.encode() + b":")
            _canonical(x[k], out)
        out.append(b"}")
    elif isinstance(x, str):
        out.append(b"s" + x.encode() + b";")
    elif x is None:
        out.append(b"n;")
    elif isinstance(x, (list, tuple)) and any(isinstance(e, dict) for e in x):
        out.append(b"[" + str(len(x)).encode())
        for e in x:
            _canonical(e, out)
        out.append(b"]")
    elif isinstance(x, (list, tuple, np.ndarray)):
        a = np.asarray(x, dtype="<f8")
        out.append(b"a" + str(a.shape).encode() + a.tobytes())
    else:
        out.append(b"f" + np.float64(x).astype("<f8").tobytes())


#: ``b"a" + str(shape).encode()`` of the shapes seen (a digest writes a few per obstacle; formatting
#: the tuple was a third of :func:`_arr`'s time). Bounded: shapes beyond it are formatted each time.
_SHAPE_TAGS: dict[tuple, bytes] = {}


def _arr(x) -> bytes:
    """``_canonical``'s bytes of one array of numbers: ``a(shape)`` then its little-endian float64s."""
    a = np.asarray(x, dtype="<f8")
    tag = _SHAPE_TAGS.get(a.shape)
    if tag is None:
        tag = b"a" + str(a.shape).encode()
        if len(_SHAPE_TAGS) < 4096:
            _SHAPE_TAGS[a.shape] = tag
    return tag + a.tobytes()


def _flt(x) -> bytes:
    return b"f" + struct.pack("<d", float(x))


#: The literal pieces of the built-in kinds' canonical bytes, in :func:`safety._kernel.canonical_motion`'s
#: order (piece ``i`` is ``_LITERALS[_LITERAL_AT[i]:_LITERAL_AT[i + 1]]``); :func:`_raw_bytes` writes the same.
_PIECES = (b"{kind:slinear;position:a(2,)", b"radius:f", b"velocity:a(2,)", b"}", b"{kind:ssampled;positions:a(",
           b", 2)", b"tail_velocity:a(2,)", b"times:a(", b",)", b"{kind:speriodic;phase:f", b"speed:f", b"vertices:a(")
_LITERALS = np.frombuffer(b"".join(_PIECES), np.uint8).copy()
_LITERAL_AT = np.cumsum([0] + [len(p) for p in _PIECES]).astype(np.int64)


def _motion_bytes(world: "WorldModel") -> "np.ndarray | None":
    """Every obstacle's :func:`_raw_bytes`, one after the other, written in one compiled pass from
    the model's motion arrays (:func:`_motion`, cached in the model as the engine caches it), or
    None - the caller then writes each prediction - when some prediction is not of an exact
    built-in kind, has growth keys, or this machine's floats are not little-endian."""
    obs = world.obstacles
    for o in obs:
        if o.growth != 0.0 or o.max_radius is not None:
            return None
    if sys.byteorder != "little":    # pragma: no cover - every platform numba supports today
        return None
    c = world._cache
    if "motion" not in c:
        c["motion"] = _motion(world)
    motion = c["motion"]
    if motion is None:
        return None
    from ._kernel import canonical_motion
    return canonical_motion(*motion, np.array([o.radius for o in obs], float), _LITERALS, _LITERAL_AT)  # type: ignore[call-arg]


def _raw_bytes(o: "Prediction", out: list) -> None:
    """``_canonical(_raw(o))`` written directly for the built-in kinds (keys in sorted order); an
    uncertain prediction (growth keys) by the generic encoder."""
    if o.growth != 0.0 or o.max_radius is not None:
        _canonical(_raw(o), out)
    elif isinstance(o, LinearPrediction):
        out += [b"{kind:slinear;position:", _arr(o.position0), b"radius:", _flt(o.radius), b"velocity:",
                _arr(o.velocity), b"}"]
    elif isinstance(o, SampledPrediction):
        out += [b"{kind:ssampled;positions:", _arr(o.samples), b"radius:", _flt(o.radius), b"tail_velocity:",
                _arr(o.tail_velocity), b"times:", _arr(o.times), b"}"]
    elif isinstance(o, PeriodicPrediction):
        out += [b"{kind:speriodic;phase:", _flt(o.phase), b"radius:", _flt(o.radius), b"speed:", _flt(o.speed),
                b"vertices:", _arr(o.vertices), b"}"]
    else:
        _canonical(_raw(o), out)


def _raw(o: Prediction) -> dict:
    """A prediction's defining data, arrays kept as arrays (for :meth:`WorldModel.digest`)."""
    if isinstance(o, LinearPrediction):
        return {"kind": "linear", "position": o.position0, "velocity": o.velocity, "radius": o.radius,
                **_growth_dict(o)}
    if isinstance(o, SampledPrediction):
        return {"kind": "sampled", "times": o.times, "positions": o.samples, "radius": o.radius,
                "tail_velocity": o.tail_velocity, **_growth_dict(o)}
    if isinstance(o, PeriodicPrediction):
        return {"kind": "periodic", "vertices": o.vertices, "speed": o.speed, "radius": o.radius, "phase": o.phase,
                **_growth_dict(o)}
    return o.to_dict()
