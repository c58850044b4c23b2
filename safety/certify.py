"""Certificates: checkable proof objects that a control is safe (docs/contract.md §8).

``certify(checker, s, u, world)`` asserts: applying ``u`` for one period and
then the witness maneuver ``e(j, k)`` from ``s' = step(s, u)`` keeps the robot
disk clear of every predicted obstacle and inside the workspace for **all**
``t >= 0``. Hence ``s'`` is not an ICS and the transition is collision-free.
The certificate carries everything that claim rests on: robot and maneuver
parameters, the sample times, the centre distances there, the Lipschitz
constants (robot speed bounds per interval and obstacle speed bounds per
interval), the rest-phase trace distances, the wall clearance, the margin and
the resulting clearance lower bound. ``proofs.check_certificate`` re-derives all
of it.

Reading a certificate (:meth:`Certificate.from_dict`, :meth:`Certificate.from_json`) is
strict: exactly the format's keys, exact integers, finite floats (``"inf"`` only where a
clearance is unbounded), exact shapes, sizes bounded before any array is built.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .checker import ICSChecker, _speeds_from
from . import _validate as V
from . import limits as LIM
from .errors import InvalidInputError
from .maneuvers import integrate
from .robot import PointMass, zoh_step
from .world import WorldModel, is_builtin

__all__ = ["Certificate", "Refusal", "certify"]

FORMAT = "ics-certificate/2"
#: The most a certificate's JSON text may weigh before it is parsed (bytes).
MAX_JSON_BYTES = 64 << 20
_KEYS = {"format", "robot", "directions", "swerve_steps", "substeps", "margin", "state", "control", "next_state",
         "witness", "world_digest", "times", "notion", "robot_speed_bounds", "obstacle_speed_bounds", "distances",
         "rest_point", "rest_distances", "wall_clearance", "clearance"}


def _enc(x: float) -> float | str:
    return x if math.isfinite(x) else repr(float(x))


def _notion(x: object) -> str:
    if not (isinstance(x, str) and x in ("ics", "passive")):
        raise InvalidInputError("certificate.notion", x, "'ics' or 'passive'")
    return x


def _unbounded(field: str, x: object) -> float:
    """A clearance: a finite float, or the string ``"inf"`` (nothing bounds it); nothing else."""
    if x == "inf" and isinstance(x, str):
        return math.inf
    return V.real(field, x)


def _list(field: str, x: object, n: int | None, limit: int) -> list:
    """``x`` is a list (of length ``n`` when given, at most ``limit``)."""
    if isinstance(x, np.ndarray):
        if not (x.ndim in (1, 2) and x.size <= limit and (n is None or x.shape[0] == n)):   # before any copy
            raise InvalidInputError(field, f"an array of shape {x.shape}",
                                    f"a list of {n if n is not None else f'at most {limit}'} entries")
        x = x.tolist()
    if not isinstance(x, list) or (n is not None and len(x) != n) or len(x) > limit:
        want = f"a list of {n} entries" if n is not None else f"a list of at most {limit} entries"
        raise InvalidInputError(field, x if not isinstance(x, list) else f"a list of {len(x)}", want)
    return x


def _floats(field: str, x: object, n: int | None, limit: int = LIM.MAX_CHECK_WORK) -> np.ndarray:
    lst = _list(field, x, n, limit)
    if not lst:
        return np.zeros(0)
    return V.array(field, lst, (None,)).copy()


def _matrix(field: str, x: object, rows: int, cols: int) -> np.ndarray:
    lst = _list(field, x, rows, LIM.MAX_OBSTACLES)
    out = np.zeros((rows, cols))
    for i, r in enumerate(lst):
        out[i] = _floats(f"{field}[{i}]", r, cols)        # also for cols = 0: an empty list, nothing else
    return out


@dataclass(frozen=True, eq=False)
class Certificate:
    """A proof that ``control`` is safe from ``state`` under the world model with ``world_digest``
    (docs/contract.md §8): one period of ``control``, then the witness maneuver from ``next_state``,
    is clear of every obstacle and wall for all ``t >= 0`` by more than ``margin`` [m].

    Made by :func:`certify`; read back by :meth:`from_dict` / :meth:`from_json`; verified
    independently by :meth:`check` (:func:`proofs.check_certificate`). Units: m, m/s, m/s^2, s.
    ``ok`` is True (a :class:`Refusal`'s is False)."""

    robot: PointMass
    directions: int
    swerve_steps: int
    substeps: int
    notion: str                        # "ics" (clear forever) or "passive" (clear while moving)
    margin: float
    state: np.ndarray                  # (4,)
    control: np.ndarray                # (2,)
    next_state: np.ndarray             # (4,)
    witness: tuple[int, int]           # maneuver from next_state
    world_digest: str
    times: np.ndarray                  # (G,) model times of the samples, 0 .. t_stop
    robot_speed_bounds: np.ndarray     # (G-1,) max robot speed on each sample interval
    obstacle_speed_bounds: np.ndarray  # (N, G-1) w_i + g_i: b_i's speed bound plus its radius's growth
    #                                     rate on each sample interval (the Lipschitz part of obstacle i)
    distances: np.ndarray              # (N, G) |p(t_g) - b_i(t_g)|
    rest_point: np.ndarray             # (2,) where the robot comes to rest
    rest_distances: np.ndarray         # (N,) exact distance from rest_point to the trace of b_i after t_stop
    wall_clearance: float              # exact; inf without a workspace
    clearance: float                   # claimed lower bound on the clearance, > margin
    static_distances: np.ndarray | None = None   # (G,) signed distance of the centre to the static
    #                                     polygons at each sample (only when the world has polygons)

    ok: ClassVar[Literal[True]] = True

    def __post_init__(self) -> None:
        for f in ("state", "control", "next_state", "times", "robot_speed_bounds", "obstacle_speed_bounds",
                  "distances", "rest_point", "rest_distances", "static_distances"):
            x = getattr(self, f)
            if type(x) is np.ndarray and x.flags.writeable:   # a certificate cannot change afterwards
                x = x.copy()
                x.setflags(write=False)
                object.__setattr__(self, f, x)

    @property
    def t_stop(self) -> float:
        """When the witness is at rest [s] (model time from the start of ``state``'s period: the last
        sample time)."""
        return float(self.times[-1])

    def to_dict(self) -> dict:
        """JSON-ready record of every field (``format`` ``ics-certificate/2``); see :meth:`from_dict`."""
        return {
            "format": FORMAT, "robot": self.robot.to_dict(), "directions": self.directions,
            "swerve_steps": self.swerve_steps, "substeps": self.substeps, "notion": self.notion, "margin": self.margin,
            "state": self.state.tolist(), "control": self.control.tolist(), "next_state": self.next_state.tolist(),
            "witness": list(self.witness), "world_digest": self.world_digest, "times": self.times.tolist(),
            "robot_speed_bounds": self.robot_speed_bounds.tolist(),
            "obstacle_speed_bounds": self.obstacle_speed_bounds.tolist(),
            "distances": self.distances.tolist(), "rest_point": self.rest_point.tolist(),
            "rest_distances": self.rest_distances.tolist(), "wall_clearance": _enc(self.wall_clearance),
            "clearance": _enc(self.clearance),
            **({} if self.static_distances is None else {"static_distances": self.static_distances.tolist()}),
        }

    def to_json(self) -> str:
        """Lossless JSON (floats are written with ``repr``, so they read back bit for bit)."""
        return json.dumps(self.to_dict(), allow_nan=False)

    @classmethod
    def from_dict(cls, d: object) -> "Certificate":
        """Read a record of :meth:`to_dict` strictly; raises :class:`InvalidInputError` naming the field.

        Exactly the format's keys; ``directions``, ``swerve_steps``, ``substeps`` and the witness
        exact integers in range; every number finite (``"inf"`` allowed only for ``clearance`` and
        ``wall_clearance``); ``state``/``next_state`` 4 numbers, ``control``/``rest_point`` 2,
        ``times`` G, ``robot_speed_bounds`` G-1, ``distances`` N x G, ``obstacle_speed_bounds``
        N x (G-1), ``rest_distances`` N, with N x G at most ``limits.MAX_CHECK_WORK``."""
        if not isinstance(d, dict):
            raise InvalidInputError("certificate", type(d).__name__, "a dict (a certificate record)")
        if d.get("format") != FORMAT:
            raise InvalidInputError("certificate.format", d.get("format"), repr(FORMAT))
        keys = _KEYS | {"static_distances"} if "static_distances" in d else _KEYS
        if set(d) != keys:
            extra, missing = sorted(map(str, set(d) - keys)), sorted(keys - set(d))
            raise InvalidInputError("certificate", f"missing {missing}, unknown {extra}", "exactly the format's keys")
        wit = _list("certificate.witness", d["witness"], 2, 2)
        times = _floats("certificate.times", d["times"], None)
        G = times.shape[0]
        if G < 1:
            raise InvalidInputError("certificate.times", [], "at least one sample time")
        dist = _list("certificate.distances", d["distances"], None, LIM.MAX_OBSTACLES)
        N = len(dist)
        if N * G > LIM.MAX_CHECK_WORK:
            raise InvalidInputError("certificate", f"{N} obstacles x {G} samples", f"at most {LIM.MAX_CHECK_WORK}")
        digest = d["world_digest"]
        if not (isinstance(digest, str) and len(digest) == 64 and all(c in "0123456789abcdef" for c in digest)):
            raise InvalidInputError("certificate.world_digest", digest, "a SHA-256 digest (64 lowercase hex digits)")
        return cls(
            robot=PointMass.from_dict(d["robot"]),
            directions=V.integer("certificate.directions", d["directions"], minimum=1, maximum=LIM.MAX_DIRECTIONS),
            swerve_steps=V.integer("certificate.swerve_steps", d["swerve_steps"], minimum=0,
                                   maximum=LIM.MAX_SWERVE_STEPS),
            substeps=V.integer("certificate.substeps", d["substeps"], minimum=1, maximum=LIM.MAX_SUBSTEPS),
            notion=_notion(d["notion"]),
            margin=V.real("certificate.margin", d["margin"]),
            state=_floats("certificate.state", d["state"], 4), control=_floats("certificate.control", d["control"], 2),
            next_state=_floats("certificate.next_state", d["next_state"], 4),
            witness=(V.integer("certificate.witness[0]", wit[0], minimum=0, maximum=LIM.MAX_DIRECTIONS),
                     V.integer("certificate.witness[1]", wit[1], minimum=0, maximum=LIM.MAX_SWERVE_STEPS)),
            world_digest=digest, times=times,
            robot_speed_bounds=_floats("certificate.robot_speed_bounds", d["robot_speed_bounds"], G - 1),
            obstacle_speed_bounds=_matrix("certificate.obstacle_speed_bounds", d["obstacle_speed_bounds"], N, G - 1),
            distances=_matrix("certificate.distances", dist, N, G),
            rest_point=_floats("certificate.rest_point", d["rest_point"], 2),
            rest_distances=_floats("certificate.rest_distances", d["rest_distances"], N),
            wall_clearance=_unbounded("certificate.wall_clearance", d["wall_clearance"]),
            clearance=_unbounded("certificate.clearance", d["clearance"]),
            static_distances=_floats("certificate.static_distances", d["static_distances"], G)
            if "static_distances" in d else None,
        )

    @classmethod
    def from_json(cls, text: str | bytes) -> "Certificate":
        """Parse JSON text strictly (no ``NaN``/``Infinity`` literals, no huge integers, bounded size
        and nesting), then :meth:`from_dict`; raises :class:`InvalidInputError` for anything else."""
        d = strict_json("certificate JSON", text)
        return cls.from_dict(d)

    def check(self, world: WorldModel, robot: PointMass | None = None, *, notion: str = "ics",
              trust_certificate_robot: bool = False) -> "Certificate":
        """Re-verify with the independent checker against ``world`` (returns the verified certificate, or raises
        ``proofs.CertificateRejected`` with the reason); see :func:`proofs.check_certificate` for
        ``robot`` and ``trust_certificate_robot`` (without either it raises :class:`InvalidInputError`)."""
        from proofs import check_certificate  # the checker lives apart from the engine
        return check_certificate(self, world, robot=robot, notion=notion, trust_certificate_robot=trust_certificate_robot)


def _no_constant(name: str) -> None:
    raise ValueError(f"the literal {name} is not a JSON number")


def _unique_keys(pairs: list) -> dict:
    d = dict(pairs)
    if len(d) != len(pairs):
        seen: set = set()
        dup = next(k for k, _ in pairs if k in seen or seen.add(k))     # type: ignore[func-returns-value]
        raise ValueError(f"the key {dup!r} appears twice in one object")
    return d


def _small_int(text: str) -> int:
    if len(text) > 20:
        raise ValueError(f"an integer of {len(text)} digits")
    return int(text)


def strict_json(field: str, text: object, limit: int = MAX_JSON_BYTES) -> object:
    """``json.loads`` that refuses ``NaN``/``Infinity``, integers over 20 digits, a key repeated in one
    object (which value a reader sees would depend on the reader), more than ``limit`` bytes and deep
    nesting, raising :class:`InvalidInputError` naming ``field``."""
    if not isinstance(text, (str, bytes, bytearray)):
        raise InvalidInputError(field, type(text).__name__, "JSON text (str or bytes)")
    if len(text) > limit:
        raise InvalidInputError(field, f"{len(text)} bytes", f"at most {limit} bytes")
    try:
        return json.loads(text, parse_constant=_no_constant, parse_int=_small_int, object_pairs_hook=_unique_keys)
    except RecursionError:
        raise InvalidInputError(field, "deeply nested JSON", "JSON nested at most a few hundred levels") from None
    except (TypeError, ValueError) as e:
        raise InvalidInputError(field, str(e)[:200], "valid JSON") from None


@dataclass(frozen=True)
class Refusal:
    """``control`` could not be certified. ``reason`` is one of
    ``control_bound`` (|u| > a_max), ``speed_bound`` (next speed > v_max),
    ``transition_collides`` (no certified clearance during the period),
    ``next_state_ics`` (the next state is in ICS_E). ``message`` says it in words;
    ``transition_clearance`` [m] is the certified clearance of the period when it was computed.
    ``ok`` is False (a :class:`Certificate`'s is True)."""

    reason: str
    message: str
    transition_clearance: float | None = None
    ok: ClassVar[Literal[False]] = False


def certify(checker: ICSChecker, state: ArrayLike, control: ArrayLike, world: WorldModel,
            hint: tuple[int, int] | None = None) -> Certificate | Refusal:
    """Certify ``control`` [m/s^2] at ``state`` (``(x, y, vx, vy)``, m and m/s) under ``world``
    (docs/contract.md §8): a :class:`Certificate` when ``|u| <= a_max``, the next speed is within
    ``v_max``, the transition is certified collision-free and the next state is outside ICS_E (ICS-AVOID's
    admissibility, paper §II.C); else a :class:`Refusal` saying which test failed. ``hint``: a
    maneuver to try first for the next state.

    Raises :class:`InvalidInputError` for a malformed or out-of-range state or control, a checker
    that is not an :class:`ICSChecker`, a world that is not a :class:`WorldModel` or holds a
    prediction of a user-defined kind (only the built-in kinds can be checked independently), or a
    hint outside the family."""
    if not isinstance(checker, ICSChecker):
        raise InvalidInputError("checker", checker, "an ICSChecker")
    robot = checker.robot
    s = robot.state(state)
    u = robot.control(control)
    _certifiable(world)
    if hint is not None:
        hint = checker.maneuvers.validate(hint)
    return _certify(checker, s, u, world, hint)


def _certifiable(world: object) -> None:
    """Raise :class:`InvalidInputError` unless ``world`` is a :class:`WorldModel` of the built-in
    prediction kinds (what :func:`certify` can certify)."""
    if not isinstance(world, WorldModel):
        raise InvalidInputError("world", world, "a WorldModel")
    for i, o in enumerate(world.obstacles):
        if not is_builtin(o):
            raise InvalidInputError(f"world.obstacles[{i}]", type(o).__name__, "a LinearPrediction, SampledPrediction "
                                    "or PeriodicPrediction: a certificate is checked independently from the raw data "
                                    "of these kinds only (a user-defined prediction can be checked, not certified)")


def _certify(checker: ICSChecker, s: NDArray[np.float64], u: NDArray[np.float64], world: WorldModel,
             hint: tuple[int, int] | None) -> Certificate | Refusal:
    """:func:`certify` for arguments it has validated (``s`` and ``u`` the robot's validated arrays,
    ``world`` :func:`_certifiable`, ``hint`` None or in the family): the safety filter's calls."""
    robot = checker.robot
    checker._in_range(s)
    if checker.body:
        return _certify_body(checker, s, u, world, hint)
    if not robot.control_ok(u):
        return Refusal("control_bound", f"|u| = {float(np.hypot(*u))} exceeds a_max = {robot.a_max}")
    if checker.compiled:   # the admissible case in one compiled call (the same tests as below)
        got = checker.first_admissible(s, u[None, :], world, hint=hint)
        if got is not None and got[0] == 0:
            nxt = got[1]
            assert nxt is not None and nxt.witness is not None   # admissible: the next state is certified
            cert = build_certificate(checker, s, u, nxt.witness, world)
            if cert.clearance > checker.margin:
                return cert
    s1 = robot.step(s, u)
    if not robot.speed_ok(float(np.hypot(s1[2], s1[3]))):
        return Refusal("speed_bound", f"next speed {float(np.hypot(s1[2], s1[3]))} exceeds v_max = {robot.v_max}")
    tc = checker.transition_clearance(s, u, world)
    if not tc > checker.margin:
        return Refusal("transition_collides", f"certified clearance during the period is {tc} <= margin {checker.margin}", tc)
    verdict = checker.check(s1, world, hint=hint, at_period=1)   # the model from time dt on
    if verdict.is_ics:
        return Refusal("next_state_ics", "the next state is in ICS_E: every braking maneuver from it collides", tc)
    cert = build_certificate(checker, s, u, verdict.witness, world)  # type: ignore[arg-type]
    if not cert.clearance > checker.margin:
        # the certificate's per-interval bounds are never looser than the engine's, so this happens
        # only when a resting robot's exact transition window passed but the certificate's Lipschitz
        # intervals for that period do not: refuse rather than issue an unprovable claim
        resting = float(s[2]) == 0.0 and float(s[3]) == 0.0
        why = ("the robot at rest passed the exact window test of the period, but" if resting else "")
        return Refusal("transition_collides", f"{why} the certificate's sample intervals prove only a clearance of "
                       f"{cert.clearance} <= margin {checker.margin}".strip(), cert.clearance)
    return cert


def _certify_body(checker: ICSChecker, s: NDArray[np.float64], u: NDArray[np.float64], world: WorldModel,
                  hint: tuple[int, int] | None) -> "Certificate | Refusal":
    """:func:`certify` for a unicycle or car: the same four tests, a :class:`BodyCertificate`."""
    from .body_certificate import build_body_certificate
    robot = checker.robot
    if not robot.control_ok(u):
        return Refusal("control_bound", f"control {u.tolist()} is outside the box |a| <= a_max = {robot.a_max}, "
                       f"|c| <= {robot.c_max}")  # type: ignore[union-attr]
    s1 = robot.step(s, u)
    if not robot.speed_ok(float(s1[3])):
        return Refusal("speed_bound", f"next speed {float(s1[3])} exceeds v_max = {robot.v_max}")
    tc = checker.transition_clearance(s, u, world)
    if not tc > checker.margin:
        return Refusal("transition_collides", f"certified clearance during the period is {tc} <= margin {checker.margin}", tc)
    verdict = checker.check(s1, world, hint=hint, at_period=1)
    if verdict.is_ics:
        return Refusal("next_state_ics", "the next state is in ICS_E: every turning brake from it collides", tc)
    cert = build_body_certificate(checker, s, u, verdict.witness, world)  # type: ignore[arg-type]
    if not cert.clearance > checker.margin:
        return Refusal("transition_collides", f"the certificate's sample intervals prove only a clearance of "
                       f"{cert.clearance} <= margin {checker.margin}", cert.clearance)
    return cert  # type: ignore[return-value]


def build_certificate(checker: ICSChecker, s: NDArray[np.float64], u: NDArray[np.float64], witness: tuple[int, int],
                      world: WorldModel) -> Certificate:
    """Assemble the certificate of ``u`` then ``witness`` (all numbers computed afresh, no culling):
    compiled (:func:`safety._kernel.cert_path`, :func:`safety._kernel.cert_bounds`, the same
    arithmetic bit for bit) when the checker is, else in numpy (:func:`_build_certificate_numpy`)."""
    got = _compiled_path(checker, s, u, witness, world)
    if got is None:
        return _build_certificate_numpy(checker, s, u, witness, world)
    from ._kernel import cert_bounds, rest_distances
    robot, m = checker.robot, checker.substeps
    dt = robot.dt
    h = dt / m
    s1, end, pos, lspeed, walls, resting, frame = got
    P = (pos.shape[0] - 1) // m
    times = frame.times
    N = len(world.obstacles)
    first = min(m, len(times) - 1) if not resting else 0
    clearance = np.inf
    if N:
        dist, w, low = cert_bounds(pos, lspeed, frame.obs_pos, frame.rho, frame.R, frame.w, _speeds_from(world, dt),
                                   first, h)
        cwP = checker._compiled_world(world, P)
        rest = rest_distances(float(end[0]), float(end[1]), float(times[-1]), *cwP[8])  # type: ignore[index]
        clearance = min(low, float((rest - frame.R_rest).min()))
    else:
        dist, rest, w = np.zeros((0, len(times))), np.zeros(0), np.empty((0, len(times) - 1))
    clearance = min(clearance, walls)
    return _finish(checker, s, u, s1, witness, world, times, lspeed, w, dist, end, rest, walls, clearance, pos)


def _compiled_path(checker: ICSChecker, s: NDArray[np.float64], u: NDArray[np.float64], witness: tuple[int, int],
                   world: WorldModel) -> tuple | None:
    """The compiled builder's path of ``u`` then ``witness`` (:func:`safety._kernel.cert_path`:
    ``s1, end, pos, lspeed, walls, resting``) and the model's frame on its grid, or None when the
    checker is not compiled or the engine cannot take ``world`` (the numpy builder's case)."""
    cw = checker._compiled_world(world, 1) if checker.compiled else None
    if cw is None:
        return None
    from ._kernel import cert_path
    robot, fam, m = checker.robot, checker.maneuvers, checker.substeps
    j, k = fam.validate(witness)
    ux0, uy0 = (robot.a_max * fam._units[j]).tolist()  # type: ignore[attr-defined]
    vcap = -1.0 if robot.v_max is None else robot.v_max * (1.0 + 1e-9)
    got = cert_path(s, u, ux0, uy0, k, robot.a_max, robot.dt, vcap, m, cw[5], cw[6], robot.radius)
    P = (got[2].shape[0] - 1) // m
    return got + (checker._frame(world, P),)    # obstacle positions on this very grid (cached per model)


def _path_bounds(checker: ICSChecker, s: NDArray[np.float64], u: NDArray[np.float64], witness: tuple[int, int],
                world: WorldModel) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The ``times`` and ``robot_speed_bounds`` that the point mass's certificate of ``u`` then
    ``witness`` would hold (the same values, read-only), without building it where the builder is
    compiled (the safety filter's projection reads only these)."""
    got = _compiled_path(checker, s, u, witness, world)
    if got is None:
        c = _build_certificate_numpy(checker, s, u, witness, world)
        return c.times, c.robot_speed_bounds
    times = got[6].times.view()           # the model's cached grid: read-only here
    times.setflags(write=False)
    got[3].setflags(write=False)
    return times, got[3]


def _finish(checker: ICSChecker, s, u, s1, witness, world, times, lspeed, w, dist, end, rest, walls, clearance,
            pos) -> Certificate:
    """The static polygons' part (T15) and the :class:`Certificate` itself (both builders)."""
    robot, fam, m = checker.robot, checker.maneuvers, checker.substeps
    sd = None
    if world.statics:      # the polygons (T15): exact signed distances at every sample, the rest exactly
        from .static import statics_clearance
        sd = statics_clearance(world.statics, pos)
        h = robot.dt / m
        r = robot.radius
        if len(sd) > 1:
            clearance = min(clearance, float((0.5 * (sd[:-1] + sd[1:] - lspeed * h) - r).min()))
        clearance = min(clearance, float(sd[-1]) - r)
    # every array is this certificate's own (a fresh result, or a copy), so it is frozen here rather
    # than copied again by Certificate.__post_init__
    own = [_frozen(a) for a in (s.copy(), u.copy(), s1, times.copy(), lspeed, w, dist, end[:2].copy(), rest)]
    return Certificate(robot=robot, directions=fam.directions, swerve_steps=fam.swerve_steps, substeps=m,
                       notion=checker.notion, margin=checker.margin, state=own[0], control=own[1], next_state=own[2],
                       witness=witness, world_digest=world.digest(), times=own[3], robot_speed_bounds=own[4],
                       obstacle_speed_bounds=own[5], distances=own[6], rest_point=own[7], rest_distances=own[8],
                       wall_clearance=float(walls), clearance=float(clearance), static_distances=sd)


def _frozen(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def _build_certificate_numpy(checker: ICSChecker, s: NDArray[np.float64], u: NDArray[np.float64],
                             witness: tuple[int, int], world: WorldModel) -> Certificate:
    """:func:`build_certificate` in numpy (the vectorised engine's; the reference of the compiled one)."""
    robot, fam, m = checker.robot, checker.maneuvers, checker.substeps
    dt = robot.dt
    h = dt / m
    p1, v1 = zoh_step(s[None, :2], s[None, 2:], u[None, :], dt)
    s1 = np.concatenate([p1[0], v1[0]])
    j, k = fam.validate(witness)
    plan = integrate(robot, s1, robot.a_max * fam._units[[j]], np.array([k]))  # type: ignore[attr-defined]
    n = int(plan.n_periods[0])
    # at rest, staying at rest, with the brake (no period) as witness: the whole path rests at p from
    # t = 0, and its rest phase (exact trace from 0) is the proof - no Lipschitz intervals at all
    resting = n == 0 and s[2] == 0.0 and s[3] == 0.0 and u[0] == 0.0 and u[1] == 0.0
    starts = np.vstack([s[None, :], plan.starts[:n, 0]])[(1 if resting else 0):]   # period starts
    ctrls = np.vstack([u[None, :], plan.controls[:n, 0]])[(1 if resting else 0):]
    end = plan.starts[n, 0]
    tau = np.arange(m) * h
    pos = starts[:, None, :2] + starts[:, None, 2:] * tau[None, :, None] + 0.5 * ctrls[:, None, :] * (tau * tau)[None, :, None]
    vel = starts[:, None, 2:] + ctrls[:, None, :] * tau[None, :, None]
    pos = np.vstack([pos.reshape(-1, 2), end[None, :2]])
    vel = np.vstack([vel.reshape(-1, 2), end[None, 2:]])
    P = starts.shape[0]
    if resting:
        pos, vel = end[None, :2], end[None, 2:]
    frame = checker._frame(world, P)          # obstacle positions on this very grid (cached per model)
    times = frame.times
    speed = np.hypot(vel[:, 0], vel[:, 1])
    lspeed = np.maximum(speed[:-1], speed[1:])
    obs = world.obstacles
    N = len(obs)
    # each obstacle's speed bound on each interval, exactly the engine's: the bound from t = 0 on for
    # the transition's intervals, from dt on for the witness's (the model's cached speed bounds; each
    # bounds the speed on every later interval)
    w = np.empty((N, len(times) - 1))
    first = min(m, w.shape[1]) if not resting else 0
    w[:, :first] = frame.w[:, None]
    if w.shape[1] > first:
        w[:, first:] = _speeds_from(world, dt)[:, None]
    clearance = np.inf
    if N:
        B = frame.obs_pos
        dist = np.hypot(pos[None, :, 0] - B[..., 0], pos[None, :, 1] - B[..., 1])              # (N, G)
        grown = dist - frame.rho                       # distances less each radius's growth (T10)
        bound = 0.5 * (grown[:, :-1] + grown[:, 1:] - (lspeed[None, :] + w) * h) - frame.R[:, None]
        cw = checker._compiled_world(world, P) if checker.compiled else None
        if cw is not None:           # exact distances (no lower-bound shortcut: enough = inf), compiled
            from ._kernel import rest_distances
            rest = rest_distances(float(end[0]), float(end[1]), float(times[-1]), *cw[8])
        elif frame.pack is not None:
            rest = frame.pack.rest_distances(end[None, :2], np.array([times[-1]]), np.full(N, np.inf))[0]
        else:
            rest = np.array([float(o.trace_distances(end[None, :2], np.array([times[-1]]))[0]) for o in obs])
        # the rest phase clears the largest radius ahead; under the passive notion it is not part of
        # the claim (R_rest = -inf), though its exact distances are still reported
        clearance = min(float(bound.min()) if bound.size else np.inf, float((rest - frame.R_rest).min()))
    else:
        dist, rest = np.zeros((0, len(times))), np.zeros(0)
    walls = float(checker._walls(_path_plan(starts if P else end[None, :], ctrls, end), np.array([0]), world)[0])
    clearance = min(clearance, walls)
    return _finish(checker, s, u, s1, witness, world, times, lspeed, w, dist, end, rest, walls, clearance, pos)


def _path_plan(starts: np.ndarray, ctrls: np.ndarray, end: np.ndarray):
    from .maneuvers import ManeuverPlan
    st = np.vstack([starts, end[None, :]])[:, None, :]
    return ManeuverPlan(ids=np.zeros((1, 2), int), starts=st, controls=ctrls[:, None, :],
                        n_periods=np.array([ctrls.shape[0]]), admitted=np.ones(1, bool), stops=end[None, :2])
