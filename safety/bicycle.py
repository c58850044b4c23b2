"""The kinematic single-track ("bicycle") car, docs/contract.md §13 (paper ref. [20], Parthasarathi &
Fraichard 2007): state ``(x, y, theta, v)`` of the rear-axle centre, control ``(a, delta)``,
``|a| <= a_max``, ``|delta| <= steer_max``, ``0 <= v <= v_max``,

.. math::  \\dot x = v\\cos\\theta,\\quad \\dot y = v\\sin\\theta,\\quad
           \\dot\\theta = v\\tan(\\delta)/L,\\quad \\dot v = a .

With the control held, ``v(t) = max(0, v + a t)`` and ``theta(t) = theta + kappa s(t)`` (``kappa =
tan(delta)/L``, ``s`` the arc length) are exact; the position needs ``int v cos(theta)`` (a Fresnel
integral), computed by composite Simpson quadrature with :data:`PANELS` panels per period, whose
error is bounded (:func:`safety.model.simpson_bound`, proofs/THEOREMS.md T13) and carried into the
clearance (the engine subtracts it). The CasADi integrator of the same ODE
(:func:`casadi_dynamics`) checks the quadrature in the tests.

Footprint: ``footprint`` is a tuple of offsets [m] along the body axis from the rear-axle centre,
one disk of ``radius`` at each (None: one disk at the reference point). Each disk's speed is at
most ``v + |theta'| |offset|``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _validate as V
from . import limits as LIM
from .errors import InvalidInputError
from .model import HeadingModel, simpson_bound

__all__ = ["Bicycle", "PANELS", "casadi_dynamics", "car_footprint"]

#: Simpson panels per control period (the error bound scales as PANELS^-4).
PANELS = 8
#: The most disks in a footprint.
MAX_DISKS = 16


def car_footprint(length: float, width: float, rear_overhang: float) -> tuple[tuple[float, ...], float]:
    """The common three-disk cover of a ``length x width`` rectangle [m] whose rear bumper is
    ``rear_overhang`` behind the rear axle: centres at 1/6, 1/2 and 5/6 of the length, radius
    ``hypot(length / 6, width / 2)``. Returns ``(offsets, radius)``."""
    offs = tuple(-rear_overhang + length * f for f in (1 / 6, 1 / 2, 5 / 6))
    return offs, math.hypot(length / 6, width / 2)


@dataclass(frozen=True)
class Bicycle(HeadingModel):
    """A car-like robot (kinematic bicycle, module docstring): disks of ``radius`` [m] at the
    ``footprint`` offsets, ``wheelbase`` L [m], ``|a| <= a_max`` [m/s^2], ``|delta| <= steer_max``
    [rad] (< pi/2), period ``dt`` [s], ``0 <= v <= v_max`` [m/s]. Raises :class:`InvalidInputError`
    for a parameter outside the valid range."""

    radius: float
    wheelbase: float
    a_max: float
    steer_max: float
    dt: float
    v_max: float
    footprint_offsets: tuple[float, ...] | None = None

    kind = "car"
    PARAMS = ("radius", "wheelbase", "a_max", "steer_max", "dt", "v_max", "footprint_offsets")

    def __init__(self, radius: float, wheelbase: float, a_max: float, steer_max: float, dt: float, v_max: float,
                 footprint: tuple[float, ...] | list[float] | None = None):
        for name, val in (("radius", radius), ("wheelbase", wheelbase), ("a_max", a_max),
                          ("steer_max", steer_max), ("dt", dt), ("v_max", v_max)):
            object.__setattr__(self, name, val)
        self._common()
        object.__setattr__(self, "wheelbase", V.real("car.wheelbase", wheelbase, positive=True, maximum=LIM.MAX_RADIUS))
        sm = V.real("car.steer_max", steer_max, positive=True)
        if not sm <= 1.5:
            raise InvalidInputError("car.steer_max", sm, "a steering bound in (0, 1.5] rad (below pi/2)")
        object.__setattr__(self, "steer_max", sm)
        if footprint is None:
            offs = None
        else:
            if not isinstance(footprint, (tuple, list)) or not 1 <= len(footprint) <= MAX_DISKS:
                raise InvalidInputError("car.footprint", footprint, f"a tuple of 1 to {MAX_DISKS} offsets [m] along the "
                                        "body axis, or None")
            offs = tuple(V.real(f"car.footprint[{i}]", o, maximum=LIM.MAX_RADIUS) for i, o in enumerate(footprint))
        object.__setattr__(self, "footprint_offsets", offs)

    @property
    def c_max(self) -> float:
        """``steer_max`` [rad]."""
        return self.steer_max

    @property
    def offsets(self) -> tuple[float, ...]:
        """The footprint's offsets, or one disk at the rear-axle centre."""
        return (0.0,) if self.footprint_offsets is None else self.footprint_offsets

    def curvature(self, delta: np.ndarray) -> np.ndarray:
        """``kappa = tan(delta) / L`` [1/m]."""
        return np.tan(delta) / self.wheelbase

    def advance(self, x, y, th, v, a, c, tau):  # type: ignore[no-untyped-def]
        """Exact speed and heading; the position by composite Simpson with :data:`PANELS` panels on
        the moving part ``[0, min(tau, -v/a)]`` (error: :meth:`error_per_period`)."""
        x, y, th, v, a, c, tau = np.broadcast_arrays(*(np.asarray(q, float) for q in (x, y, th, v, a, c, tau)))
        k = self.curvature(c)
        neg = a < 0.0
        with np.errstate(over="ignore"):          # a subnormal deceleration: the stop time is +inf, as it should be
            stop = np.where(neg, v / np.where(neg, -a, 1.0), np.inf)
        t = np.minimum(tau, stop)
        nodes = np.linspace(0.0, 1.0, 2 * PANELS + 1)
        wts = np.ones(2 * PANELS + 1)
        wts[1:-1:2], wts[2:-1:2] = 4.0, 2.0
        s = t[..., None] * nodes                              # (..., 2Q+1)
        vs = v[..., None] + a[..., None] * s
        ths = th[..., None] + k[..., None] * (v[..., None] * s + 0.5 * a[..., None] * s * s)
        w = t / (6.0 * PANELS)                                # h/3 with h = t / (2Q)
        fx, fy = vs * np.cos(ths), vs * np.sin(ths)
        sx = np.zeros_like(t)
        sy = np.zeros_like(t)
        for q in range(2 * PANELS + 1):                       # a fixed order: bit-identical whatever the shape
            sx = sx + wts[q] * fx[..., q]
            sy = sy + wts[q] * fy[..., q]
        x2 = x + w * sx
        y2 = y + w * sy
        th2 = th + k * (v * t + 0.5 * a * t * t)
        v2 = np.where(tau >= stop, 0.0, np.maximum(v + a * tau, 0.0))
        return x2, y2, th2, v2

    def rate_bound(self, v: np.ndarray, c: np.ndarray) -> np.ndarray:
        """``|theta'| = |v tan(delta)| / L``."""
        return np.abs(v * self.curvature(c))

    def error_per_period(self, speed: float) -> float:
        """``PANELS`` Simpson panels of width ``<= dt / PANELS`` (:func:`safety.model.simpson_bound`
        with ``|kappa| <= tan(steer_max) / L``, ``|v'| <= a_max``, ``v <= speed``)."""
        kmax = math.tan(self.steer_max) / self.wheelbase
        return PANELS * simpson_bound(max(speed, 0.0), self.a_max, kmax, self.dt / PANELS)

    def to_dict(self) -> dict:
        """``{"model": "car", radius, wheelbase, a_max, steer_max, dt, v_max, footprint}`` (footprint a
        list of offsets or None)."""
        d = super().to_dict()
        d["footprint"] = d.pop("footprint_offsets")
        return d

    @classmethod
    def from_dict(cls, d: object) -> "Bicycle":
        """Inverse of :meth:`to_dict` (exact keys; raises :class:`InvalidInputError`)."""
        keys = {"model", "radius", "wheelbase", "a_max", "steer_max", "dt", "v_max", "footprint"}
        if not isinstance(d, dict) or set(d) != keys or d.get("model") != "car":
            raise InvalidInputError("robot", d, "a dict with model = 'car' and exactly the keys " + ", ".join(sorted(keys)))
        fp = d["footprint"]
        if isinstance(fp, list):
            fp = tuple(fp)
        return cls(d["radius"], d["wheelbase"], d["a_max"], d["steer_max"], d["dt"], d["v_max"], fp)


def casadi_dynamics(wheelbase: float):  # type: ignore[no-untyped-def]
    """The car's ODE as a CasADi ``Function f(x, u) -> x'`` (x = (x, y, theta, v), u = (a, delta)),
    the model the quadrature is checked against (tests/test_models.py). Imports casadi lazily."""
    import casadi as ca
    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u", 2)
    f = ca.vertcat(x[3] * ca.cos(x[2]), x[3] * ca.sin(x[2]), x[3] * ca.tan(u[1]) / wheelbase, u[0])
    return ca.Function("car", [x, u], [f])
