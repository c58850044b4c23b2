"""Hypothesis strategies for worlds, robots, states and controls (docs/contract.md §1, item 2).

The project's own property tests use exactly these; users import them to test
their own controllers, e.g.::

    from hypothesis import given
    from safety import strategies as sst

    @given(sst.worlds(), sst.data())
    def test_my_controller(world, data): ...

Every strategy validates its arguments eagerly and raises
:class:`safety.InvalidInputError` naming the bad one. Worlds live in a
``region`` (default 20 m x 20 m) so that random states are often near
obstacles and walls; obstacle speeds are at most ``max_speed``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray
try:
    from hypothesis import strategies as st
except ModuleNotFoundError as _e:   # pragma: no cover - depends on the environment
    raise ModuleNotFoundError("safety.strategies needs Hypothesis: pip install 'ics-safety[strategies]' "
                              "(or pip install hypothesis)") from _e

from . import _validate as V
from .checker import ICSChecker
from .errors import InvalidInputError
from .bicycle import Bicycle
from .model import HeadingModel
from .robot import PointMass
from .static import StaticPolygon
from .unicycle import Unicycle
from .world import prediction_from_dict, LinearPrediction, PeriodicPrediction, Prediction, SampledPrediction, WorldModel, Workspace

__all__ = ["robots", "unicycles", "bicycles", "any_robots", "static_polygons", "workspaces", "linear_predictions", "sampled_predictions", "periodic_predictions",
           "predictions", "uncertain", "worlds", "states", "non_ics_states", "controls", "data"]

data = st.data
Region = tuple[float, float, float, float]
DEFAULT_REGION: Region = (0.0, 0.0, 20.0, 20.0)
KINDS = ("linear", "sampled", "periodic")


def _range(name: str, lo: float, hi: float, *, positive: bool = False) -> tuple[float, float]:
    lo = V.real(f"{name}[0]", lo, positive=positive, nonnegative=not positive)
    hi = V.real(f"{name}[1]", hi, positive=positive, nonnegative=not positive)
    if hi < lo:
        raise InvalidInputError(name, (lo, hi), "a (low, high) pair with low <= high")
    return lo, hi


def _region(region: Any) -> Region:
    try:
        x0, y0, x1, y1 = (V.real("region", v) for v in region)
    except (TypeError, ValueError):
        raise InvalidInputError("region", region, "(xmin, ymin, xmax, ymax)") from None
    if not (x1 > x0 and y1 > y0):
        raise InvalidInputError("region", region, "(xmin, ymin, xmax, ymax) with xmax > xmin, ymax > ymin")
    return (x0, y0, x1, y1)


def _fl(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


def robots(radius: tuple[float, float] = (0.2, 1.0), a_max: tuple[float, float] = (0.5, 5.0),
           dt: tuple[float, float] = (0.05, 0.25), v_max: tuple[float, float] | None = (1.0, 8.0),
           allow_no_cap: bool = True) -> st.SearchStrategy[PointMass]:
    """Point-mass robots with parameters drawn from the given ``(low, high)`` ranges (radius [m],
    ``a_max`` [m/s^2], ``dt`` [s], ``v_max`` [m/s]; ``v_max=None``: never capped, ``allow_no_cap``:
    sometimes uncapped). Raises :class:`InvalidInputError` for a range that is not two positive
    finite numbers with ``low <= high``."""
    r = _range("radius", *radius, positive=True)
    a = _range("a_max", *a_max, positive=True)
    d = _range("dt", *dt, positive=True)
    if v_max is None:
        cap: st.SearchStrategy[float | None] = st.none()
    else:
        vm = _range("v_max", *v_max, positive=True)
        cap = (st.none() | _fl(*vm)) if allow_no_cap else _fl(*vm)
    return st.builds(PointMass, _fl(*r), _fl(*a), _fl(*d), cap)


def unicycles(radius: tuple[float, float] = (0.2, 1.0), a_max: tuple[float, float] = (0.5, 5.0),
              omega_max: tuple[float, float] = (0.3, 3.0), dt: tuple[float, float] = (0.05, 0.25),
              v_max: tuple[float, float] = (0.5, 4.0)) -> st.SearchStrategy[Unicycle]:
    """Unicycles with parameters drawn from the ``(low, high)`` ranges (m, m/s^2, rad/s, s, m/s).
    Raises :class:`InvalidInputError` for a malformed range."""
    ranges = [_range(n, *r, positive=True) for n, r in (("radius", radius), ("a_max", a_max),
                                                        ("omega_max", omega_max), ("dt", dt), ("v_max", v_max))]
    return st.builds(Unicycle, *(_fl(*r) for r in ranges))


def bicycles(radius: tuple[float, float] = (0.3, 1.2), wheelbase: tuple[float, float] = (0.5, 3.0),
             a_max: tuple[float, float] = (0.5, 5.0), steer_max: tuple[float, float] = (0.1, 0.8),
             dt: tuple[float, float] = (0.05, 0.25), v_max: tuple[float, float] = (0.5, 4.0),
             footprints: bool = True) -> st.SearchStrategy[Bicycle]:
    """Car-like robots (kinematic bicycles); with ``footprints``, half carry 2-3 disks along the
    body axis (offsets in ``[-1, 4]`` m). Raises :class:`InvalidInputError` for a malformed range."""
    ranges = [_range(n, *r, positive=True) for n, r in (("radius", radius), ("wheelbase", wheelbase),
                                                        ("a_max", a_max), ("steer_max", steer_max), ("dt", dt),
                                                        ("v_max", v_max))]
    fp: st.SearchStrategy[Any] = st.none()
    if footprints:
        fp = st.none() | st.lists(_fl(-1.0, 4.0), min_size=2, max_size=3).map(tuple)
    return st.builds(Bicycle, *(_fl(*r) for r in ranges), fp)


def any_robots() -> st.SearchStrategy[Any]:
    """Robots of every model: point masses, unicycles and cars."""
    return robots() | unicycles() | bicycles()


def workspaces(region: object = DEFAULT_REGION, allow_none: bool = True) -> st.SearchStrategy[Workspace | None]:
    """The region ``(xmin, ymin, xmax, ymax)`` [m] itself as a closed workspace, or (``allow_none``)
    the unbounded plane. Raises :class:`InvalidInputError` for a malformed region."""
    x0, y0, x1, y1 = _region(region)
    ws = st.just(Workspace(x0, y0, x1, y1))
    return (st.none() | ws) if allow_none else ws


def _points(region: Region, pad: float = 0.0) -> st.SearchStrategy[tuple[float, float]]:
    x0, y0, x1, y1 = region
    return st.tuples(_fl(x0 - pad, x1 + pad), _fl(y0 - pad, y1 + pad))


def _velocities(max_speed: float) -> st.SearchStrategy[tuple[float, float]]:
    return st.builds(lambda s, a: (s * math.cos(a), s * math.sin(a)), _fl(0.0, max_speed), _fl(0.0, 2 * math.pi))


def _radii(radius: tuple[float, float]) -> st.SearchStrategy[float]:
    return _fl(*_range("radius", *radius, positive=True))


def linear_predictions(region: object = DEFAULT_REGION, max_speed: float = 5.0,
                       radius: tuple[float, float] = (0.3, 2.0)) -> st.SearchStrategy[LinearPrediction]:
    """Obstacles in constant linear motion starting inside ``region`` [m], at speeds up to
    ``max_speed`` [m/s], radii in ``radius`` [m]. Raises :class:`InvalidInputError` for a bad argument."""
    reg = _region(region)
    vmax = V.real("max_speed", max_speed, nonnegative=True)
    return st.builds(LinearPrediction, _points(reg), _velocities(vmax), _radii(radius))


def sampled_predictions(region: object = DEFAULT_REGION, max_speed: float = 5.0,
                        radius: tuple[float, float] = (0.3, 2.0), max_samples: int = 8,
                        horizon: tuple[float, float] = (0.2, 5.0)) -> st.SearchStrategy[SampledPrediction]:
    """Piecewise-linear known motion up to a horizon ``t_F``, then a linear tail.

    Each segment's speed is at most ``max_speed`` [m/s]; sample times are random, up to
    ``max_samples`` of them, with ``t_F`` [s] drawn from ``horizon``. Raises
    :class:`InvalidInputError` for a bad argument.
    """
    reg = _region(region)
    vmax = V.real("max_speed", max_speed, nonnegative=True)
    ns = V.integer("max_samples", max_samples, minimum=2)
    hz = _range("horizon", *horizon, positive=True)

    @st.composite
    def build(draw: st.DrawFn) -> SampledPrediction:
        n = draw(st.integers(2, ns))
        tf = draw(_fl(*hz))
        cuts = sorted(set(draw(st.lists(_fl(0.0, 1.0), min_size=n - 2, max_size=n - 2))))
        times = [0.0] + [tf * c for c in cuts if 0.0 < tf * c < tf] + [tf]
        times = [t for i, t in enumerate(times) if i == 0 or t > times[i - 1]]
        p = list(draw(_points(reg)))
        pos = [tuple(p)]
        for a, b in zip(times, times[1:]):
            vx, vy = draw(_velocities(vmax))
            p = [p[0] + vx * (b - a), p[1] + vy * (b - a)]
            pos.append(tuple(p))
        tail = draw(st.none() | _velocities(vmax))
        return SampledPrediction(times, pos, draw(_radii(radius)), tail)

    return build()


def periodic_predictions(region: object = DEFAULT_REGION, max_speed: float = 5.0,
                         radius: tuple[float, float] = (0.3, 2.0),
                         max_vertices: int = 6) -> st.SearchStrategy[PeriodicPrediction]:
    """Closed polyline paths (2 to ``max_vertices`` vertices) inside ``region`` [m] travelled at a
    constant speed up to ``max_speed`` [m/s] (full knowledge). Raises :class:`InvalidInputError` for
    a bad argument."""
    reg = _region(region)
    vmax = V.real("max_speed", max_speed, nonnegative=True)
    nv = V.integer("max_vertices", max_vertices, minimum=2)
    verts = st.lists(_points(reg), min_size=2, max_size=nv).filter(
        lambda vs: sum(math.dist(vs[i], vs[(i + 1) % len(vs)]) for i in range(len(vs))) > 1e-3)
    return st.builds(PeriodicPrediction, verts, _fl(0.0, vmax), _radii(radius), _fl(0.0, 100.0))


def predictions(region: object = DEFAULT_REGION, max_speed: float = 5.0, kinds: tuple[str, ...] = KINDS,
                radius: tuple[float, float] = (0.3, 2.0)) -> st.SearchStrategy[Prediction]:
    """Any of the prediction kinds named in ``kinds`` (``"linear"``, ``"sampled"``, ``"periodic"``).
    Raises :class:`InvalidInputError` for an unknown or empty ``kinds`` or another bad argument."""
    for k in kinds:
        if k not in KINDS:
            raise InvalidInputError("kinds", kinds, f"a tuple drawn from {KINDS}")
    if not kinds:
        raise InvalidInputError("kinds", kinds, "at least one kind")
    table: dict[str, Callable[..., st.SearchStrategy[Prediction]]] = {
        "linear": linear_predictions, "sampled": sampled_predictions, "periodic": periodic_predictions}
    return st.one_of([table[k](region, max_speed, radius) for k in kinds])


def uncertain(prediction: Prediction, growth: float, max_radius: float | None) -> Prediction:
    """``prediction`` (a built-in kind) with the growth law ``r(t) = min(r + growth t, max_radius)``."""
    d = prediction.to_dict()
    d["growth"], d["max_radius"] = growth, max_radius
    return prediction_from_dict(d)


def static_polygons(region: object = DEFAULT_REGION, max_vertices: int = 8,
                    size: tuple[float, float] = (0.3, 4.0)) -> st.SearchStrategy[StaticPolygon]:
    """Simple polygons inside ``region`` [m], convex or not: star-shaped around a centre, 3 to
    ``max_vertices`` vertices at increasing angles and radii in ``size`` (docs/contract.md §14).
    Raises :class:`InvalidInputError` for a bad argument."""
    x0, y0, x1, y1 = _region(region)
    nv = V.integer("max_vertices", max_vertices, minimum=3)
    lo, hi = _range("size", *size, positive=True)

    @st.composite
    def build(draw: st.DrawFn) -> StaticPolygon:
        n = draw(st.integers(3, nv))
        cx, cy = draw(_fl(x0, x1)), draw(_fl(y0, y1))
        gaps = [draw(_fl(0.2, 1.0)) for _ in range(n)]
        tot = sum(gaps)
        ang, a = [], draw(_fl(0.0, 2 * math.pi))
        for g in gaps:
            ang.append(a)
            a += 2 * math.pi * g / tot
        rad = [draw(_fl(lo, hi)) for _ in range(n)]
        return StaticPolygon([[cx + r * math.cos(t), cy + r * math.sin(t)] for r, t in zip(rad, ang)])
    return build()


def worlds(region: object = DEFAULT_REGION, max_obstacles: int = 4, max_speed: float = 5.0,
           kinds: tuple[str, ...] = KINDS, walls: bool | None = None,
           radius: tuple[float, float] = (0.3, 2.0), growth: tuple[float, float] | None = None,
           uncapped: bool = False, max_polygons: int = 0) -> st.SearchStrategy[WorldModel]:
    """World models of up to ``max_obstacles`` predictions; ``walls`` True/False forces the
    workspace on/off (``None``: either). ``growth`` (low, high) [m/s]: uncertain predictions whose
    radius grows at a rate drawn from it (0 allowed), capped at 0 to 3 m more than the radius (or,
    with ``uncapped``, sometimes not capped at all); docs/contract.md §12.1. ``max_polygons``: up to
    that many static polygons beside them (:func:`static_polygons`, §14). Raises
    :class:`InvalidInputError` for a bad argument."""
    reg = _region(region)
    n = V.integer("max_obstacles", max_obstacles, minimum=0)
    base = predictions(reg, max_speed, kinds, radius)
    if growth is not None:
        lo, hi = _range("growth", *growth)
        caps = (st.none() | _fl(0.0, 3.0)) if uncapped else _fl(0.0, 3.0)
        base = st.builds(lambda o, g, c: uncertain(o, g, None if c is None else o.radius + c),
                         base, st.just(0.0) | _fl(lo, hi), caps)
    obs = st.lists(base, max_size=n)
    npoly = V.integer("max_polygons", max_polygons, minimum=0)
    if npoly:
        obs = st.builds(lambda a, b: a + b, obs, st.lists(static_polygons(reg), max_size=npoly))
    if walls is None:
        ws = workspaces(reg)
    elif walls:
        ws = workspaces(reg, allow_none=False)
    else:
        ws = st.none()
    return st.builds(WorldModel, obs, ws)


def states(robot: PointMass, world: WorldModel, region: object | None = None,
           near_obstacles: bool = True) -> st.SearchStrategy[NDArray[np.float64]]:
    """States ``(x, y, vx, vy)`` [m, m/s] with ``|v| <= v_max`` (or <= 8 m/s uncapped).

    Positions are inside the workspace (or ``region``); with ``near_obstacles``
    half of them are drawn within a few metres of an obstacle's current centre. Raises
    :class:`InvalidInputError` for a robot or world of the wrong type or a malformed region.
    """
    if not isinstance(robot, (PointMass, HeadingModel)):
        raise InvalidInputError("robot", robot, "a PointMass, Unicycle or Bicycle")
    if not isinstance(world, WorldModel):
        raise InvalidInputError("world", world, "a WorldModel")
    if region is None:
        ws = world.workspace
        reg = (ws.xmin, ws.ymin, ws.xmax, ws.ymax) if ws is not None else DEFAULT_REGION
    else:
        reg = _region(region)
    vcap = robot.v_max if robot.v_max is not None else 8.0
    free = _points(reg)
    heading = isinstance(robot, HeadingModel)
    pos = free
    if near_obstacles and world.obstacles:
        centres = [tuple(o.position(0.0)) for o in world.obstacles]
        near = st.builds(lambda c, r, a: (c[0] + r * math.cos(a), c[1] + r * math.sin(a)),
                         st.sampled_from(centres), _fl(0.0, 6.0), _fl(0.0, 2 * math.pi))
        pos = free | near
    if heading:        # (x, y, theta, v): any heading, a forward speed in [0, v_max] (the ends included)
        return st.builds(lambda p, th, v: np.array([p[0], p[1], th, v]), pos, _fl(-math.pi, math.pi),
                         _fl(0.0, vcap) | st.sampled_from([0.0, vcap]))
    return st.builds(lambda p, v: np.array([p[0], p[1], v[0], v[1]]), pos, _velocities(vcap))


def non_ics_states(checker: ICSChecker, world: WorldModel, **kw: Any) -> st.SearchStrategy[NDArray[np.float64]]:
    """:func:`states` outside ICS_E under ``world`` (filtered with :meth:`ICSChecker.check`; ``kw`` as
    for :func:`states`). Raises :class:`InvalidInputError` for a checker of the wrong type."""
    if not isinstance(checker, ICSChecker):
        raise InvalidInputError("checker", checker, "an ICSChecker")
    return states(checker.robot, world, **kw).filter(lambda s: not checker.check(s, world).is_ics)


def controls(robot: Any) -> st.SearchStrategy[NDArray[np.float64]]:
    """Controls within the robot's bounds, the boundary included: ``(ux, uy)`` [m/s^2] with
    ``|u| <= a_max`` for a point mass; ``(a, c)`` in the box ``|a| <= a_max``, ``|c| <= c_max`` for a
    unicycle or car. Raises :class:`InvalidInputError` for anything else."""
    if isinstance(robot, HeadingModel):
        am, cm = robot.a_max, robot.c_max
        edge_a = _fl(-am, am) | st.sampled_from([-am, 0.0, am])
        edge_c = _fl(-cm, cm) | st.sampled_from([-cm, 0.0, cm])
        return st.builds(lambda a, c: np.array([a, c]), edge_a, edge_c)
    if not isinstance(robot, PointMass):
        raise InvalidInputError("robot", robot, "a PointMass, Unicycle or Bicycle")
    return st.builds(lambda r, a: np.array([r * math.cos(a), r * math.sin(a)]),
                     _fl(0.0, robot.a_max) | st.just(robot.a_max), _fl(0.0, 2 * math.pi))
