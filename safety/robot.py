"""Robot A: a disk with point-mass, non-dissipative dynamics (paper §IV.1, eq. 4).

State ``s = (x, y, vx, vy)``, control ``u = (ux, uy)`` an acceleration with
``|u| <= a_max``. Controls are held over a period ``dt`` (zero-order hold), so
the exact step is (docs/contract.md §3.1)

.. math::  p' = p + v\\,dt + u\\,dt^2/2, \\qquad v' = v + u\\,dt .
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _validate as V
from . import limits as LIM
from .errors import InvalidInputError

__all__ = ["PointMass", "zoh_step"]

#: A velocity that cancels to within this share of the magnitudes that made it
#: is set to exactly zero, so that a brake lands *exactly* at rest (docs/contract.md §4)
#: whatever the rounding of ``v - (|v|/dt)(v/|v|) dt``. See docs/choices.md.
REST_SNAP = 1e-12

#: Relative slack on ``|u| <= a_max`` and ``|v| <= v_max`` that absorbs the
#: rounding of ``a_max * (cos, sin)`` and of repeated steps (documented in
#: docs/choices.md). It is far below anything physical.
BOUND_RTOL = 1e-9


def zoh_step(p: NDArray[np.float64], v: NDArray[np.float64], u: NDArray[np.float64],
             dt: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Vectorised exact step of eq. (4) of the paper: arrays of shape (n, 2) for positions ``p`` [m],
    velocities ``v`` [m/s] and controls ``u`` [m/s^2], over one period ``dt`` [s].

    ``p' = p + v dt + u dt^2/2`` and ``v' = v + u dt``, with ``v'`` set to exactly
    zero when ``|v'| <= REST_SNAP (|v| + |u| dt)`` (a stop, up to rounding).
    This one function is the dynamics for :meth:`PointMass.step` and for the
    maneuver sets, so a maneuver's tail from ``step(s, u)`` is bit-identical to
    the rest of the maneuver from ``s``. No validation (a hot path): the caller passes float arrays
    of matching shapes; returns new arrays ``(p', v')``.
    """
    p2 = p + v * dt + 0.5 * u * dt * dt
    v2 = v + u * dt
    scale = np.hypot(v[:, 0], v[:, 1]) + np.hypot(u[:, 0], u[:, 1]) * dt
    rest = np.hypot(v2[:, 0], v2[:, 1]) <= REST_SNAP * scale
    if np.any(rest):
        v2[rest] = 0.0
    return p2, v2


@dataclass(frozen=True)
class PointMass:
    """Disk robot of ``radius`` [m] with ``|u| <= a_max`` [m/s^2], period ``dt`` [s],
    and an optional speed cap ``v_max`` [m/s] (``None``: no cap): robot A of the paper (§IV.1,
    eq. 4; docs/contract.md §3.1), point mass, non-dissipative, zero-order-hold controls.

    Raises :class:`InvalidInputError` for a parameter that is not a finite real number in the
    valid range (:mod:`safety.limits`: ``radius``, ``a_max``, ``v_max`` > 0 and bounded,
    ``MIN_DT <= dt <= MAX_DT``)."""

    radius: float
    a_max: float
    dt: float
    v_max: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", V.real("robot.radius", self.radius, positive=True, maximum=LIM.MAX_RADIUS))
        object.__setattr__(self, "a_max", V.real("robot.a_max", self.a_max, minimum=LIM.MIN_ACCELERATION,
                                                 maximum=LIM.MAX_ACCELERATION))
        object.__setattr__(self, "dt", V.real("robot.dt", self.dt, minimum=LIM.MIN_DT, maximum=LIM.MAX_DT))
        if self.v_max is not None:
            object.__setattr__(self, "v_max", V.real("robot.v_max", self.v_max, positive=True, maximum=LIM.MAX_SPEED))

    # -- validation -------------------------------------------------------
    @staticmethod
    def state(state: ArrayLike, field: str = "state") -> NDArray[np.float64]:
        """``state = (x, y, vx, vy)`` [m, m/s] as a read-only float array of shape (4,), validated:
        finite real numbers, the position within ``MAX_COORDINATE`` and the speed within ``MAX_SPEED``
        (:mod:`safety.limits`). Raises :class:`InvalidInputError` naming ``field`` otherwise."""
        s = V.array(field, state, (4,))
        x, y, vx, vy = s.tolist()
        if not (abs(x) <= LIM.MAX_COORDINATE and abs(y) <= LIM.MAX_COORDINATE):
            raise InvalidInputError(field, s.tolist(), f"a position with |x|, |y| <= {LIM.MAX_COORDINATE:g} m "
                                    "(the valid range, docs/choices.md \"Limits\")")
        if not math.hypot(vx, vy) <= LIM.MAX_SPEED:
            raise InvalidInputError(field, s.tolist(), f"a speed <= {LIM.MAX_SPEED:g} m/s "
                                    "(the valid range, docs/choices.md \"Limits\")")
        return s

    @staticmethod
    def control(control: ArrayLike, field: str = "control") -> NDArray[np.float64]:
        """``control = (ux, uy)`` [m/s^2] as a read-only float array of shape (2,), validated (shape,
        finiteness; not the bound ``|u| <= a_max``, see :meth:`control_ok`). Raises
        :class:`InvalidInputError` naming ``field`` otherwise."""
        return V.array(field, control, (2,))

    def control_ok(self, control: NDArray[np.float64]) -> bool:
        """``|u| <= a_max`` [m/s^2] up to the relative slack :data:`BOUND_RTOL` (``control`` already
        validated, shape (2,)); never raises."""
        return bool(np.hypot(control[0], control[1]) <= self.a_max * (1.0 + BOUND_RTOL))

    def speed_ok(self, speed: float) -> bool:
        """``|v| <= v_max`` for a ``speed`` [m/s], up to the relative slack :data:`BOUND_RTOL` (always
        true without a cap); never raises."""
        return self.v_max is None or speed <= self.v_max * (1.0 + BOUND_RTOL)

    # -- dynamics ---------------------------------------------------------
    def step(self, state: ArrayLike, control: ArrayLike) -> NDArray[np.float64]:
        """The state (4,) one period ``dt`` after ``state`` under ``control``: the exact
        zero-order-hold step of eq. (4) of the paper (:func:`zoh_step`; docs/contract.md §3.1).

        Raises :class:`InvalidInputError` for a malformed or out-of-range state or control, or if
        ``|control| > a_max``.
        """
        s = self.state(state)
        u = self.control(control)
        if not self.control_ok(u):
            raise InvalidInputError("control", u.tolist(), f"an acceleration with |u| <= a_max = {self.a_max}")
        p, v = zoh_step(s[None, :2], s[None, 2:], u[None, :], self.dt)
        return np.concatenate([p[0], v[0]])

    def to_dict(self) -> dict:
        """``{"radius", "a_max", "dt", "v_max"}`` in m, m/s^2, s, m/s (``v_max`` None without a cap),
        JSON-ready; see :meth:`from_dict`."""
        return {"radius": self.radius, "a_max": self.a_max, "dt": self.dt, "v_max": self.v_max}

    @classmethod
    def from_dict(cls, d: object) -> "PointMass":
        """Inverse of :meth:`to_dict`: exactly those four keys (raises :class:`InvalidInputError`)."""
        keys = {"radius", "a_max", "dt", "v_max"}
        if not isinstance(d, dict) or set(d) != keys:
            raise InvalidInputError("robot", d, "a dict with exactly the keys " + ", ".join(sorted(keys)))
        return cls(d["radius"], d["a_max"], d["dt"], d["v_max"])
