"""Compile the numba kernels once, into numba's cache, before their first use.

The compiled engine (:mod:`safety._kernel`, :mod:`safety._bodies_kernel`, :mod:`safety.static`,
and the schemes' scans) is cached by numba (``cache=True``): each kernel is
compiled on its first call and loaded from the cache afterwards. Compiling everything a first
check and a first decision need takes 12-16 s on a 2-core machine; loading it takes well under a
second. So the project's install compiles it (``setup.py``: an editable install, the README's
set-up, runs ``python -m schemes.precompile``, which runs this module's :func:`run` and then the
schemes' decisions, in its build step); ``python -m schemes.precompile`` does the same for any
other install (docs/choices.md, "The first call").

Where the cache goes is numba's choice: ``__pycache__`` beside each source file, or
``NUMBA_CACHE_DIR`` when set. Numba keys each entry by the source file (its content in numba 0.68,
its modification time and size before), numba's version, the function's bytecode and the CPU, and
compiles afresh on any mismatch:
a cache from another numba, file or machine costs time, not correctness. (Numba's one blind spot,
a later edit to a kernel of another file that a cached kernel calls, is why the install step
clears the tree's cache first: docs/choices.md, "numba's cache and edited kernels".)

:func:`run` only exercises the public calls on small worlds, one for each compiled path (each
prediction kind, growth and caps, polygons and workspaces, both notions, the point mass, the
unicycle and the car, single checks, batches, scans with and without scores, certificates, the
safety filter with an admissible nominal control, a correction's linearised rows); the result of
every call is discarded. It needs numpy and numba only, so it runs in a bare build environment;
the filter's correction (Clarabel) runs no kernel that these calls leave uncompiled
(tests/test_precompile.py).
"""

from __future__ import annotations

import time

import numpy as np

__all__ = ["run"]


def worlds() -> dict:
    """Small worlds, by notion, that reach every compiled path of the point mass's and the heading
    models' engines (also used by :mod:`schemes.precompile`)."""
    from .static import StaticPolygon
    from .world import LinearPrediction, PeriodicPrediction, SampledPrediction, WorldModel, Workspace
    ws = Workspace(-30.0, -30.0, 30.0, 30.0)
    moving = [LinearPrediction([6.0, 0.5], [-1.0, 0.0], 0.5),
              LinearPrediction([4.0, -3.0], [0.0, 0.8], 0.4, growth=0.2, max_radius=0.9),
              PeriodicPrediction([[-4.0, 4.0], [4.0, 4.0], [0.0, 8.0]], speed=1.5, radius=0.5),
              PeriodicPrediction([[-6.0, -6.0], [-2.0, -6.0]], speed=1.0, radius=0.4, growth=0.1, max_radius=0.8),
              SampledPrediction([0.0, 1.0, 2.0, 3.0], [[8.0, 8.0], [7.0, 7.5], [6.0, 7.0], [5.0, 6.5]], 0.5),
              LinearPrediction([-8.0, 2.0], [0.0, 0.0], 0.6)]
    shelf = StaticPolygon([[10.0, -1.0], [11.0, -1.0], [11.0, 1.0], [10.0, 1.0]])
    growing = [LinearPrediction([3.0, 0.5], [-1.2, 0.0], 0.3, growth=0.5),
               LinearPrediction([-2.0, 3.0], [0.5, -0.5], 0.3, growth=0.5)]
    return {"ics": [WorldModel(moving, ws), WorldModel(moving + [shelf], ws), WorldModel(moving[:1])],
            "passive": [WorldModel(growing), WorldModel(growing + [shelf], ws), WorldModel(moving, ws)]}


def robots() -> list:
    """Two point masses, a unicycle and a car."""
    from .bicycle import Bicycle, car_footprint
    from .robot import PointMass
    from .unicycle import Unicycle
    offsets, radius = car_footprint(4.0, 1.8, 0.75)
    return [PointMass(0.5, 3.0, 0.1, 5.0), PointMass(0.3, 2.0, 0.1, 1.5),
            Unicycle(radius=0.3, a_max=2.0, omega_max=1.5, dt=0.1, v_max=1.5),
            Bicycle(radius, 2.5, 2.0, 0.5, 0.1, 3.0, footprint=offsets)]


def states(robot) -> np.ndarray:
    """Four states of ``robot`` (its own state layout)."""
    from .robot import PointMass
    if isinstance(robot, PointMass):
        return np.array([[0.0, 0.0, 1.0, 0.0], [1.0, -1.0, 0.0, 0.5], [-3.0, 2.0, 0.0, 0.0], [2.0, 3.0, -0.5, -0.5]])
    return np.array([[0.0, 0.0, 0.0, 1.0], [1.0, -1.0, 1.5, 0.5], [-3.0, 2.0, 3.0, 0.0], [2.0, 3.0, -2.0, 1.0]])


def run(verbose: bool = False) -> float:
    """Exercise every compiled path of the core once (see the module's docstring); returns the
    seconds taken. With numba's cache writable, every kernel compiled here is cached for later
    processes."""
    from .certify import certify
    from .checker import ICSChecker
    from .filter import SafetyFilter
    from .robot import PointMass

    t0 = time.perf_counter()
    controls = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, -1.0]])
    for robot in robots():
        xs = states(robot)
        for notion, ws in worlds().items():
            checker = ICSChecker(robot, notion=notion)
            for world in ws:
                for world_t in (world, world.shifted(robot.dt)):
                    for s in xs:
                        checker.check(s, world_t)
                        checker.check(s, world_t, at_period=1)
                        checker.first_admissible(s, controls, world_t)
                        checker.first_admissible(s, controls, world_t, scores=np.array([0.0, 1.0, 2.0]))
                    checker.check_many(xs, world_t)
                    certify(checker, xs[0], [0.0, 0.0], world_t)
                if isinstance(robot, PointMass):
                    checker.kernel(xs[0])
                    filt = SafetyFilter(checker)
                    filt.filter(xs[0], [0.0, 0.0], world)     # admissible: no solver
                    filt._constraints(xs[0], np.zeros(2), (0, 0), world)   # a correction's rows (no solver)
        if verbose:
            print(f"{type(robot).__name__}: {time.perf_counter() - t0:.1f} s", flush=True)
    return time.perf_counter() - t0


if __name__ == "__main__":      # python -m safety.precompile (the core only; schemes.precompile runs both)
    print(f"safety.precompile: the core's numba kernels compiled and cached in {run(verbose=True):.1f} s")
