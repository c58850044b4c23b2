"""Certificates: checkable proof objects that a control is safe (SPEC §8).

``certify(checker, s, u, world)`` asserts: applying ``u`` for one period and
then the witness maneuver ``e(j, k)`` from ``s' = step(s, u)`` keeps the robot
disk clear of every predicted obstacle and inside the workspace for **all**
``t >= 0``. Hence ``s'`` is not an ICS and the transition is collision-free.
The certificate carries everything that claim rests on: robot and maneuver
parameters, the sample times, the centre distances there, the Lipschitz
constants (robot speed bounds per interval and obstacle speed bounds), the
rest-phase trace distances, the wall clearance, the margin and the resulting
clearance lower bound. ``proofs.check_certificate`` re-derives all of it.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np

from .checker import ICSChecker
from .errors import InvalidInputError
from .maneuvers import integrate
from .robot import PointMass, zoh_step
from .world import WorldModel

__all__ = ["Certificate", "Refusal", "certify"]

FORMAT = "ics-certificate/1"


def _enc(x: float) -> float | str:
    return x if math.isfinite(x) else repr(float(x))


@dataclass(frozen=True, eq=False)
class Certificate:
    """A proof that ``control`` is safe from ``state`` under the world model with ``world_digest``."""

    robot: PointMass
    directions: int
    swerve_steps: int
    substeps: int
    margin: float
    state: np.ndarray                  # (4,)
    control: np.ndarray                # (2,)
    next_state: np.ndarray             # (4,)
    witness: tuple[int, int]           # maneuver from next_state
    world_digest: str
    times: np.ndarray                  # (G,) model times of the samples, 0 .. t_stop
    robot_speed_bounds: np.ndarray     # (G-1,) max robot speed on each sample interval
    obstacle_speed_bounds: np.ndarray  # (N,) w_i
    distances: np.ndarray              # (N, G) |p(t_g) - b_i(t_g)|
    rest_point: np.ndarray             # (2,) where the robot comes to rest
    rest_distances: np.ndarray         # (N,) exact distance from rest_point to the trace of b_i after t_stop
    wall_clearance: float              # exact; inf without a workspace
    clearance: float                   # claimed lower bound on the clearance, > margin

    ok = True

    @property
    def t_stop(self) -> float:
        return float(self.times[-1])

    def to_dict(self) -> dict:
        return {
            "format": FORMAT, "robot": self.robot.to_dict(), "directions": self.directions,
            "swerve_steps": self.swerve_steps, "substeps": self.substeps, "margin": self.margin,
            "state": self.state.tolist(), "control": self.control.tolist(), "next_state": self.next_state.tolist(),
            "witness": list(self.witness), "world_digest": self.world_digest, "times": self.times.tolist(),
            "robot_speed_bounds": self.robot_speed_bounds.tolist(),
            "obstacle_speed_bounds": self.obstacle_speed_bounds.tolist(),
            "distances": self.distances.tolist(), "rest_point": self.rest_point.tolist(),
            "rest_distances": self.rest_distances.tolist(), "wall_clearance": _enc(self.wall_clearance),
            "clearance": _enc(self.clearance),
        }

    def to_json(self) -> str:
        """Lossless JSON (floats are written with ``repr``, so they read back bit for bit)."""
        return json.dumps(self.to_dict(), allow_nan=False)

    @classmethod
    def from_dict(cls, d: dict) -> "Certificate":
        if not isinstance(d, dict) or d.get("format") != FORMAT:
            raise InvalidInputError("certificate.format", d.get("format") if isinstance(d, dict) else d, repr(FORMAT))
        try:
            n_obs = len(d["obstacle_speed_bounds"])
            return cls(
                robot=PointMass.from_dict(d["robot"]), directions=int(d["directions"]),
                swerve_steps=int(d["swerve_steps"]), substeps=int(d["substeps"]), margin=float(d["margin"]),
                state=np.array(d["state"], float), control=np.array(d["control"], float),
                next_state=np.array(d["next_state"], float), witness=(int(d["witness"][0]), int(d["witness"][1])),
                world_digest=str(d["world_digest"]), times=np.array(d["times"], float),
                robot_speed_bounds=np.array(d["robot_speed_bounds"], float),
                obstacle_speed_bounds=np.array(d["obstacle_speed_bounds"], float),
                distances=np.array(d["distances"], float).reshape(n_obs, -1) if n_obs else np.zeros((0, len(d["times"]))),
                rest_point=np.array(d["rest_point"], float), rest_distances=np.array(d["rest_distances"], float),
                wall_clearance=float(d["wall_clearance"]), clearance=float(d["clearance"]),
            )
        except (KeyError, TypeError, ValueError, IndexError) as e:
            raise InvalidInputError("certificate", type(e).__name__ + ": " + str(e), "a complete certificate record") from None

    @classmethod
    def from_json(cls, text: str) -> "Certificate":
        try:
            d = json.loads(text)
        except (TypeError, ValueError) as e:
            raise InvalidInputError("certificate JSON", str(e), "valid JSON") from None
        return cls.from_dict(d)

    def check(self, world: WorldModel, robot: PointMass | None = None) -> None:
        """Re-verify with the independent checker (raises ``proofs.CertificateRejected``)."""
        from proofs import check_certificate  # the checker lives apart from the engine
        check_certificate(self, world, robot=robot)


@dataclass(frozen=True)
class Refusal:
    """``control`` could not be certified. ``reason`` is one of
    ``control_bound`` (|u| > a_max), ``speed_bound`` (next speed > v_max),
    ``transition_collides`` (no certified clearance during the period),
    ``next_state_ics`` (the next state is in ICS_E)."""

    reason: str
    message: str
    transition_clearance: float | None = None
    ok = False


def certify(checker: ICSChecker, state: object, control: object, world: WorldModel,
            hint: tuple[int, int] | None = None) -> Certificate | Refusal:
    """Certify ``control`` at ``state`` under ``world`` (SPEC §8); ``hint`` a maneuver to try first."""
    if not isinstance(checker, ICSChecker):
        raise InvalidInputError("checker", checker, "an ICSChecker")
    robot = checker.robot
    s = robot.state(state)
    u = robot.control(control)
    if not isinstance(world, WorldModel):
        raise InvalidInputError("world", world, "a WorldModel")
    if not robot.control_ok(u):
        return Refusal("control_bound", f"|u| = {float(np.hypot(*u))} exceeds a_max = {robot.a_max}")
    if checker.compiled:   # the admissible case in one compiled call (the same tests as below)
        got = checker.first_admissible(s, u[None, :], world, hint=hint)
        if got is not None and got[0] == 0:
            cert = build_certificate(checker, s, u, got[1].witness, world)  # type: ignore[union-attr]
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
        # only when a resting robot's exact transition window passed but the certificate's
        # Lipschitz intervals for that period do not: refuse rather than issue an unprovable claim
        return Refusal("transition_collides", "the transition at rest cannot be proven by the certificate's "
                       "sample intervals", cert.clearance)
    return cert


def build_certificate(checker: ICSChecker, s: np.ndarray, u: np.ndarray, witness: tuple[int, int],
                      world: WorldModel) -> Certificate:
    """Assemble the certificate of ``u`` then ``witness`` (all numbers computed afresh, no culling)."""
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
    w = frame.w
    clearance = np.inf
    if N:
        B = frame.obs_pos
        dist = np.hypot(pos[None, :, 0] - B[..., 0], pos[None, :, 1] - B[..., 1])              # (N, G)
        bound = 0.5 * (dist[:, :-1] + dist[:, 1:] - (lspeed[None, :] + w[:, None]) * h) - frame.R[:, None]
        cw = checker._compiled_world(world, P) if checker.compiled else None
        if cw is not None:           # exact distances (no lower-bound shortcut: enough = inf), compiled
            from ._kernel import rest_distances
            rest = rest_distances(float(end[0]), float(end[1]), float(times[-1]), *cw[5])
        elif frame.pack is not None:
            rest = frame.pack.rest_distances(end[None, :2], np.array([times[-1]]), np.full(N, np.inf))[0]
        else:
            rest = np.array([float(o.trace_distances(end[None, :2], np.array([times[-1]]))[0]) for o in obs])
        clearance = min(float(bound.min()) if bound.size else np.inf, float((rest - frame.R).min()))
    else:
        dist, rest = np.zeros((0, len(times))), np.zeros(0)
    walls = float(checker._walls(_path_plan(starts if P else end[None, :], ctrls, end), np.array([0]), world)[0])
    clearance = min(clearance, walls)
    return Certificate(robot=robot, directions=fam.directions, swerve_steps=fam.swerve_steps, substeps=m,
                       margin=checker.margin, state=s.copy(), control=u.copy(), next_state=s1, witness=witness,
                       world_digest=world.digest(), times=times, robot_speed_bounds=lspeed, obstacle_speed_bounds=w,
                       distances=dist, rest_point=end[:2].copy(), rest_distances=rest, wall_clearance=walls,
                       clearance=float(clearance))


def _path_plan(starts: np.ndarray, ctrls: np.ndarray, end: np.ndarray):
    from .maneuvers import ManeuverPlan
    st = np.vstack([starts, end[None, :]])[:, None, :]
    return ManeuverPlan(ids=np.zeros((1, 2), int), starts=st, controls=ctrls[:, None, :],
                        n_periods=np.array([ctrls.shape[0]]), admitted=np.ones(1, bool), stops=end[None, :2])
