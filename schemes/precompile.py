"""Compile the numba kernels of the core and of the schemes before their first use:
``python -m schemes.precompile``.

It runs :func:`safety.precompile.run` (every compiled path of the checker, the certificates and
the filter), then decisions of ICS-AVOID (both notions), TVDW and NLVO for each robot model on
the same small worlds, so that numba caches what a first decision needs. The project's editable
install runs it in its build step (``setup.py``); for any other install, run it once after
installing. Results are discarded; a missing cache, or one numba does not match (another numba,
file or CPU), costs time only (docs/choices.md, "The first call").
"""

from __future__ import annotations

import time

import numpy as np

from safety import precompile as core

__all__ = ["run"]


def run(verbose: bool = False) -> float:
    """The core's :func:`safety.precompile.run`, then one decision of each scheme per state,
    world and robot; returns the seconds taken."""
    from . import ICSAvoid, NLVO, TVDW
    t0 = time.perf_counter()
    core.run(verbose)
    goal = np.array([12.0, 3.0])
    for robot in core.robots():
        xs = core.states(robot)
        for notion, ws in core.worlds().items():
            schemes = [ICSAvoid(robot, notion=notion)] + ([TVDW(robot), NLVO(robot)] if notion == "ics" else [])
            for world in ws:
                for scheme in schemes:
                    for s in xs:
                        scheme.decide(s, goal, world)
        if verbose:
            print(f"schemes, {type(robot).__name__}: {time.perf_counter() - t0:.1f} s", flush=True)
    return time.perf_counter() - t0


if __name__ == "__main__":      # python -m schemes.precompile
    print(f"schemes.precompile: numba kernels compiled and cached in {run(verbose=True):.1f} s")
