"""The robot-model interface (docs/contract.md §13): what every model offers the engine.

The engine's clearance bound (§5) needs, for each maneuver, only the centres of the robot's disks
at the sample times ``t_g = g h`` (``h = dt / substeps``), a bound on each disk's speed on each
sample interval, where the robot comes to rest, and a bound ``eps`` on the error of the computed
centres; it never sees a model's dynamics. A model is therefore a room of its own: its state and
control (validation, the zero-order-hold :meth:`step`), its disks (:attr:`offsets`), and the
sampling of a path (:meth:`HeadingModel.samples`). Adding a model means one module that subclasses
:class:`HeadingModel` (or offers the same methods) and registers its name in :data:`MODELS`.

Three models: :class:`safety.PointMass` (Part I; the engine keeps its specialised compiled path),
:class:`safety.Unicycle` and :class:`safety.Bicycle`, both *heading models*: state
``(x, y, theta, v)`` [m, m, rad, m/s] with ``0 <= v``, control ``(a, c)`` with ``|a| <= a_max``,
``|c| <= c_max`` (``omega`` for the unicycle, the steering angle ``delta`` for the car). The speed
saturates at zero inside a period (``v(t) = max(0, v + a t)``: a brake stops the vehicle, it does
not reverse it), so every control of the box is a valid zero-order-hold input.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _validate as V
from . import limits as LIM
from .errors import InvalidInputError

__all__ = ["HeadingModel", "BodySamples", "robot_from_dict", "MODELS", "model_name"]

#: A speed that lands within this share of the magnitudes that made it is exactly zero (as
#: :data:`safety.robot.REST_SNAP`): the last brake period lands *exactly* at rest.
REST_SNAP = 1e-12
#: Relative slack on the control and speed bounds (as :data:`safety.robot.BOUND_RTOL`).
BOUND_RTOL = 1e-9
TWO_PI = 2.0 * math.pi


def wrap_angle(th: Any) -> Any:
    """``th`` reduced to ``[-pi, pi]`` without rounding: ``fmod`` by the double ``2 pi`` is exact, and so
    is the one correction by ``2 pi`` (Sterbenz). Headings are kept small so that their rounding, times
    a path's length, stays inside the margin's budget (T9: a heading of 1e4 rad carries ~1e-12 rad of
    rounding per step)."""
    r = np.fmod(th, TWO_PI)
    r = np.where(r > math.pi, r - TWO_PI, r)
    r = np.where(r < -math.pi, r + TWO_PI, r)
    return r if np.ndim(r) else float(r)


@dataclass(frozen=True)
class BodySamples:
    """A batch of ``C`` paths sampled on the grid ``t_g = g h``, ``g = 0 .. G-1``, for the engine.

    ``pos[c, g, d]``: the centre of disk ``d`` at ``t_g`` (after the stop: the resting centre);
    ``lspeed[c, g, d]``: a bound on disk ``d``'s speed on ``[t_g, t_g+1]``; ``live[c, g]``: that
    interval is in the moving phase; ``stops[c, d]``: the resting centres; ``eps[c]``: a bound on
    the error of every computed centre of path ``c`` (0 for a closed form). Units m, m/s.
    """

    pos: np.ndarray          # (C, G, D, 2)
    lspeed: np.ndarray       # (C, G-1, D)
    live: np.ndarray         # (C, G-1) bool
    stops: np.ndarray        # (C, D, 2)
    eps: np.ndarray          # (C,)


class HeadingModel(ABC):
    """Shared validation, stepping and sampling of the models with state ``(x, y, theta, v)`` and
    control ``(a, c)`` (module docstring). A subclass gives :attr:`kind`, :meth:`c_max`,
    :meth:`advance` (its exact or numerical flow with :meth:`error_per_period`), :meth:`rate_bound`
    and :attr:`offsets`. Attributes every model has: ``radius``, ``a_max``, ``dt``, ``v_max``."""

    kind: ClassVar[str]
    radius: float
    a_max: float
    dt: float
    v_max: float
    #: names of the constructor's parameters, in order (``to_dict`` / ``from_dict``)
    PARAMS: ClassVar[tuple[str, ...]]

    # -- what a model defines ------------------------------------------------
    @property
    @abstractmethod
    def c_max(self) -> float:
        """The bound on the second control (``omega_max`` or ``steer_max``)."""

    @property
    @abstractmethod
    def offsets(self) -> tuple[float, ...]:
        """Offsets [m] of the robot's disks along its body axis from the reference point ``(x, y)``;
        every disk has radius :attr:`radius`."""

    @abstractmethod
    def advance(self, x: np.ndarray, y: np.ndarray, th: np.ndarray, v: np.ndarray, a: np.ndarray,
                c: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The state ``tau`` in ``[0, dt]`` after ``(x, y, th, v)`` under the held control ``(a, c)``
        (arrays that broadcast), with ``v(t) = max(0, v + a t)``; within :meth:`error_per_period`
        of the exact flow in position, exact (to rounding) in heading and speed. No validation."""

    @abstractmethod
    def rate_bound(self, v: np.ndarray, c: np.ndarray) -> np.ndarray:
        """``|theta'|`` [rad/s] at speed ``v`` under the second control ``c`` (arrays)."""

    @abstractmethod
    def error_per_period(self, speed: float) -> float:
        """A proven bound [m] on the position error :meth:`advance` adds over one period (or part of
        one) along any path whose speed stays ``<= speed``; 0 for a closed form."""

    # -- validation -------------------------------------------------------
    def _common(self) -> None:
        object.__setattr__(self, "radius", V.real(f"{self.kind}.radius", self.radius, positive=True,
                                                  maximum=LIM.MAX_RADIUS))
        object.__setattr__(self, "a_max", V.real(f"{self.kind}.a_max", self.a_max, minimum=LIM.MIN_ACCELERATION,
                                                 maximum=LIM.MAX_ACCELERATION))
        object.__setattr__(self, "dt", V.real(f"{self.kind}.dt", self.dt, minimum=LIM.MIN_DT, maximum=LIM.MAX_DT))
        object.__setattr__(self, "v_max", V.real(f"{self.kind}.v_max", self.v_max, positive=True,
                                                 maximum=LIM.MAX_SPEED))

    def state(self, state: ArrayLike, field: str = "state") -> NDArray[np.float64]:
        """``state = (x, y, theta, v)`` [m, m, rad, m/s] as a read-only float array (4,), validated:
        finite, ``|x|, |y| <= MAX_COORDINATE``, ``|theta| <= MAX_COORDINATE``, ``0 <= v <= MAX_SPEED``
        (:mod:`safety.limits`), the heading reduced to ``[-pi, pi]`` (:func:`wrap_angle`; every step's
        heading is reduced the same way). Raises :class:`InvalidInputError` naming ``field`` otherwise."""
        s = V.array(field, state, (4,))
        x, y, th, v = s.tolist()
        if not (abs(x) <= LIM.MAX_COORDINATE and abs(y) <= LIM.MAX_COORDINATE and abs(th) <= LIM.MAX_COORDINATE):
            raise InvalidInputError(field, s.tolist(), f"a state (x, y, theta, v) with |x|, |y|, |theta| <= "
                                    f"{LIM.MAX_COORDINATE:g} (the valid range, docs/choices.md \"Limits\")")
        if not 0.0 <= v <= LIM.MAX_SPEED:
            raise InvalidInputError(field, s.tolist(), f"a forward speed 0 <= v <= {LIM.MAX_SPEED:g} m/s "
                                    f"(the {self.kind} drives forward only)")
        if not -math.pi <= th <= math.pi:             # the same heading, reduced exactly (see wrap_angle)
            s = np.array([x, y, wrap_angle(th), v])
            s.setflags(write=False)
        return s

    def control(self, control: ArrayLike, field: str = "control") -> NDArray[np.float64]:
        """``control = (a, c)`` as a read-only float array (2,), validated for shape and finiteness
        (the bounds are :meth:`control_ok`). Raises :class:`InvalidInputError`."""
        return V.array(field, control, (2,))

    def control_ok(self, control: NDArray[np.float64]) -> bool:
        """``|a| <= a_max`` and ``|c| <= c_max`` up to :data:`BOUND_RTOL`; never raises."""
        return bool(abs(control[0]) <= self.a_max * (1 + BOUND_RTOL) and abs(control[1]) <= self.c_max * (1 + BOUND_RTOL))

    def speed_ok(self, speed: float) -> bool:
        """``v <= v_max`` up to :data:`BOUND_RTOL`; never raises."""
        return speed <= self.v_max * (1.0 + BOUND_RTOL)

    @staticmethod
    def speed(state: NDArray[np.float64]) -> float:
        """The forward speed ``v`` [m/s] of a validated state."""
        return float(state[3])

    # -- dynamics ---------------------------------------------------------
    def step(self, state: ArrayLike, control: ArrayLike) -> NDArray[np.float64]:
        """The state (4,) one period after ``state`` under ``control`` held for ``dt`` (the
        zero-order-hold step, docs/contract.md §13; the speed saturates at 0). Raises
        :class:`InvalidInputError` for a malformed or out-of-range state or control, or a control
        outside the box ``|a| <= a_max``, ``|c| <= c_max``."""
        s = self.state(state)
        u = self.control(control)
        if not self.control_ok(u):
            raise InvalidInputError("control", u.tolist(), f"a control (a, c) with |a| <= a_max = {self.a_max} and "
                                    f"|c| <= {self.c_max}")
        return self.step_rows(s[None, :], u[None, :])[0]

    def step_rows(self, s: np.ndarray, u: np.ndarray) -> np.ndarray:
        """:meth:`step` for rows ``(C, 4)``, ``(C, 2)`` (no validation): the one arithmetic the
        maneuvers use, so a maneuver's tail from ``step(s, u)`` is bit-identical to its rest."""
        x, y, th, v = self.advance(s[:, 0], s[:, 1], s[:, 2], s[:, 3], u[:, 0], u[:, 1],
                                   np.full(s.shape[0], self.dt))
        v = np.where(v <= REST_SNAP * (s[:, 3] + np.abs(u[:, 0]) * self.dt), 0.0, v)
        return np.stack([x, y, wrap_angle(th), v], axis=1)

    def footprint(self, x: np.ndarray, y: np.ndarray, th: np.ndarray) -> np.ndarray:
        """Centres ``(..., D, 2)`` of the robot's disks for reference points and headings (arrays)."""
        o = np.asarray(self.offsets, float)
        c, s = np.cos(th)[..., None], np.sin(th)[..., None]
        return np.stack([x[..., None] + o * c, y[..., None] + o * s], axis=-1)

    def samples(self, starts: np.ndarray, controls: np.ndarray, n: np.ndarray, substeps: int) -> BodySamples:
        """Sample ``C`` paths for the engine: path ``c`` starts each period ``p < n[c]`` at
        ``starts[p, c]`` (``(P+1, C, 4)``) under ``controls[p, c]`` (``(P, C, 2)``) and rests at
        ``starts[n[c], c]`` afterwards. Speed bound of disk ``d`` on an interval:
        ``max(v_g, v_g+1) + max |theta'| |offset_d|`` (``v`` is monotone on a period)."""
        P, C = controls.shape[0], starts.shape[1]
        m = substeps
        h = self.dt / m
        o = np.abs(np.asarray(self.offsets, float))
        if P == 0:
            st = starts[0]
            fp = self.footprint(st[:, 0], st[:, 1], st[:, 2])       # (C, D, 2)
            return BodySamples(fp[:, None], np.zeros((C, 0, len(o))), np.zeros((C, 0), bool), fp,
                               np.zeros(C))
        tau = np.arange(m) * h
        st = starts[:P]                                              # (P, C, 4)
        u = controls                                                 # (P, C, 2)
        X, Y, TH, VV = self.advance(st[:, :, None, 0], st[:, :, None, 1], st[:, :, None, 2], st[:, :, None, 3],
                                    u[:, :, None, 0], u[:, :, None, 1], tau[None, None, :])   # (P, C, m)
        ends = starts[np.minimum(n, P), np.arange(C)]                # (C, 4): the stop states
        X = np.concatenate([X.transpose(1, 0, 2).reshape(C, P * m), ends[:, None, 0]], axis=1)
        Y = np.concatenate([Y.transpose(1, 0, 2).reshape(C, P * m), ends[:, None, 1]], axis=1)
        TH = np.concatenate([TH.transpose(1, 0, 2).reshape(C, P * m), ends[:, None, 2]], axis=1)
        VV = np.concatenate([VV.transpose(1, 0, 2).reshape(C, P * m), ends[:, None, 3]], axis=1)
        G = P * m + 1
        live = np.arange(G - 1)[None, :] < (n * m)[:, None]
        after = ~np.concatenate([live, np.zeros((C, 1), bool)], axis=1)     # samples from the stop on
        for A, e in ((X, ends[:, 0]), (Y, ends[:, 1]), (TH, ends[:, 2]), (VV, ends[:, 3])):
            A[after] = np.broadcast_to(e[:, None], A.shape)[after]
        pos = self.footprint(X, Y, TH)                               # (C, G, D, 2)
        cc = np.repeat(u[:, :, 1].T, m, axis=1)                      # (C, P m): the held c per interval
        vhi = np.maximum(VV[:, :-1], VV[:, 1:])
        lspeed = vhi[..., None] + self.rate_bound(vhi, cc)[..., None] * o[None, None, :]
        lspeed = np.where(live[..., None], lspeed, 0.0)
        vtop = float(max(starts[..., 3].max(), 0.0))
        eps = (n + 1) * self.error_per_period(vtop)
        return BodySamples(pos, lspeed, live, pos[:, -1].copy(), eps.astype(float))

    # -- records ----------------------------------------------------------
    def to_dict(self) -> dict:
        """``{"model": kind, <parameters>}``, JSON-ready; see :func:`robot_from_dict`."""
        d: dict[str, Any] = {"model": self.kind}
        for p in self.PARAMS:
            val = getattr(self, p)
            d[p] = list(val) if isinstance(val, tuple) else val
        return d

    @classmethod
    def from_dict(cls, d: object) -> Any:
        """Inverse of :meth:`to_dict`: exactly ``"model"`` and the parameters (raises
        :class:`InvalidInputError`)."""
        keys = {"model", *cls.PARAMS}
        if not isinstance(d, dict) or set(d) != keys or d.get("model") != cls.kind:
            raise InvalidInputError("robot", d, f"a dict with model = {cls.kind!r} and exactly the keys "
                                    + ", ".join(sorted(keys)))
        args = [tuple(d[p]) if isinstance(d[p], list) else d[p] for p in cls.PARAMS]
        return cls(*args)


def _robot_models() -> dict[str, Any]:
    from .bicycle import Bicycle
    from .robot import PointMass
    from .unicycle import Unicycle
    return {"point": PointMass, "unicycle": Unicycle, "car": Bicycle}


#: the registry of model names (``--robot``, ``to_dict()["model"]``); filled lazily
MODELS: dict[str, Any] = {}


def model_name(robot: object) -> str:
    """``"point"``, ``"unicycle"`` or ``"car"`` for a robot model instance (raises
    :class:`InvalidInputError` for anything else)."""
    if not MODELS:
        MODELS.update(_robot_models())
    for name, cls in MODELS.items():
        if type(robot) is cls:
            return name
    raise InvalidInputError("robot", robot, "a PointMass, Unicycle or Bicycle")


def robot_from_dict(d: object) -> Any:
    """A robot model from its ``to_dict()``: a dict with ``"model"`` names the model; a dict without
    it is a :class:`~safety.PointMass` (the Part I record). Raises :class:`InvalidInputError`."""
    if not MODELS:
        MODELS.update(_robot_models())
    if isinstance(d, dict) and "model" in d:
        name = d["model"]
        if not (isinstance(name, str) and name in MODELS and name != "point"):
            raise InvalidInputError("robot.model", name, "'unicycle' or 'car'")
        return MODELS[name].from_dict(d)
    return MODELS["point"].from_dict(d)


def simpson_bound(V: float, A: float, kappa: float, width: float) -> float:
    """A proven bound [m] on the error of one Simpson panel of ``width`` for
    ``integral v(t) (cos theta(t), sin theta(t)) dt`` with ``|v| <= V``, ``|v'| <= A``, ``v'' = 0``,
    ``theta' = kappa v``: ``sqrt(2) width^5 / 2880 * M4``, ``M4 = V H4 + 4 A H3`` with
    ``H_n = sum_k n! / (k! (n-2k)!) W^(n-2k) (alpha/2)^k``, ``W = |kappa| V``, ``alpha = |kappa| A``
    (proofs/THEOREMS.md, T13: the Taylor coefficients of ``exp(i theta)`` are majorised by those of
    ``exp(W s + alpha s^2 / 2)``)."""
    W, al = abs(kappa) * V, abs(kappa) * A
    H3 = W ** 3 + 3 * W * al
    H4 = W ** 4 + 6 * W * W * al + 3 * al * al
    return math.sqrt(2.0) * width ** 5 / 2880.0 * (V * H4 + 4 * A * H3)
