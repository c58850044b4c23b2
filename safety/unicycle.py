"""The unicycle (differential drive), docs/contract.md §13: state ``(x, y, theta, v)``, control
``(a, omega)``, ``|a| <= a_max``, ``|omega| <= omega_max``, ``0 <= v <= v_max``.

Exact zero-order-hold flow (closed form). With ``v(t) = v + a t`` and ``theta(t) = theta + omega t``,

.. math::  p(t) = p + t\\,e^{i\\theta}\\,\\big(v\\,E_1(\\omega t) + a t\\,E_2(\\omega t)\\big),\\quad
           E_1(z) = \\int_0^1 e^{izs} ds,\\ E_2(z) = \\int_0^1 s\\,e^{izs} ds,

(complex notation ``x + i y``), with ``t`` clamped to the stop time ``-v/a`` when the speed would
turn negative (it saturates at 0; the heading keeps turning). ``E_1, E_2`` are evaluated by their
power series for ``|z| < 1/2`` (no cancellation as ``omega -> 0``) and in closed form otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _validate as V
from . import limits as LIM
from .model import HeadingModel

__all__ = ["Unicycle", "e1e2"]

_SERIES = 12        # terms of the power series of E1, E2 at |z| < 1/2: the next term is < 1e-20


def e1e2(z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(Re E1, Im E1, Re E2, Im E2)`` of ``E1(z) = int_0^1 e^{izs} ds``, ``E2(z) = int_0^1 s e^{izs} ds``
    for real ``z`` (an array): power series below ``|z| = 1/2``, closed forms above."""
    z = np.asarray(z, float)
    small = np.abs(z) < 0.5
    zs = np.where(small, z, 0.0)
    c1 = np.zeros_like(zs)
    s1 = np.zeros_like(zs)
    c2 = np.zeros_like(zs)
    s2 = np.zeros_like(zs)
    term = np.ones_like(zs)              # z^k / k!
    for k in range(2 * _SERIES):
        sign = -1.0 if (k // 2) % 2 else 1.0
        if k % 2 == 0:                   # k = 2n
            c1 += sign * term / (k + 1)
            c2 += sign * term / (k + 2)
        else:                            # k = 2n + 1
            s1 += sign * term / (k + 1)
            s2 += sign * term / (k + 2)
        term = term * zs / (k + 1)
    if not small.all():
        zb = np.where(small, 1.0, z)
        sz, cz = np.sin(zb), np.cos(zb)
        c1 = np.where(small, c1, sz / zb)
        s1 = np.where(small, s1, (1.0 - cz) / zb)
        c2 = np.where(small, c2, (cz + zb * sz - 1.0) / (zb * zb))
        s2 = np.where(small, s2, (sz - zb * cz) / (zb * zb))
    return c1, s1, c2, s2


@dataclass(frozen=True)
class Unicycle(HeadingModel):
    """A differential-drive disk robot of ``radius`` [m]: ``|a| <= a_max`` [m/s^2], ``|omega| <=
    omega_max`` [rad/s], period ``dt`` [s], ``0 <= v <= v_max`` [m/s] (docs/contract.md §13). Its one
    disk is centred on the reference point. Raises :class:`InvalidInputError` for a parameter outside
    the valid range (:mod:`safety.limits`)."""

    radius: float
    a_max: float
    omega_max: float
    dt: float
    v_max: float

    kind = "unicycle"
    PARAMS = ("radius", "a_max", "omega_max", "dt", "v_max")

    def __post_init__(self) -> None:
        self._common()
        object.__setattr__(self, "omega_max", V.real("unicycle.omega_max", self.omega_max, positive=True,
                                                     maximum=LIM.MAX_SPEED))

    @property
    def c_max(self) -> float:
        """``omega_max`` [rad/s]."""
        return self.omega_max

    @property
    def offsets(self) -> tuple[float, ...]:
        """One disk at the reference point."""
        return (0.0,)

    def advance(self, x, y, th, v, a, c, tau):  # type: ignore[no-untyped-def]
        """The exact flow (module docstring) ``tau`` after ``(x, y, th, v)`` under ``(a, omega = c)``."""
        x, y, th, v, a, c, tau = np.broadcast_arrays(*(np.asarray(q, float) for q in (x, y, th, v, a, c, tau)))
        neg = a < 0.0
        with np.errstate(over="ignore"):          # a subnormal deceleration: the stop time is +inf, as it should be
            stop = np.where(neg, v / np.where(neg, -a, 1.0), np.inf)
        t = np.minimum(tau, stop)                       # the time spent moving
        c1, s1, c2, s2 = e1e2(c * t)
        re = v * c1 + a * t * c2
        im = v * s1 + a * t * s2
        ct, st = np.cos(th), np.sin(th)
        x2 = x + t * (ct * re - st * im)
        y2 = y + t * (st * re + ct * im)
        v2 = np.where(tau >= stop, 0.0, np.maximum(v + a * tau, 0.0))
        return x2, y2, th + c * tau, v2

    def rate_bound(self, v: np.ndarray, c: np.ndarray) -> np.ndarray:
        """``|theta'| = |omega|``."""
        return np.abs(c)

    def error_per_period(self, speed: float) -> float:
        """0: the flow is in closed form (rounding is the margin's, docs/choices.md "Limits")."""
        return 0.0
