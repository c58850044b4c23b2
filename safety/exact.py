"""Exact minimum distance between a robot piece and a piecewise-linear obstacle motion.

Not used by the checker (which certifies with the Lipschitz bound of docs/contract.md §5);
used to *count* collisions in the benchmark simulator and as ground truth in
tests. On ``tau in [0, T]`` the robot follows ``p(tau) = p0 + v0 tau + u tau^2/2``;
between its breakpoints an obstacle moves as ``b(tau) = b0 + w tau``. The
relative position ``A + B tau + C tau^2`` (``A = p0 - b0``, ``B = v0 - w``,
``C = u/2``) has squared norm ``f`` whose derivative is the cubic

.. math:: f'/2 = A\\cdot B + (2 A\\cdot C + |B|^2)\\tau + 3 B\\cdot C \\tau^2 + 2|C|^2 \\tau^3 ,

so the minimum is at an end point or at a real root of that cubic in the piece.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .errors import InvalidInputError
from .world import Prediction

__all__ = ["min_distance"]


def _piece_min(A: np.ndarray, B: np.ndarray, C: np.ndarray, T: float) -> tuple[float, float]:
    coeffs = [2.0 * (C @ C), 3.0 * (B @ C), 2.0 * (A @ C) + B @ B, A @ B]
    cand = [0.0, T]
    # in x = tau / T on [0, 1]; leading terms negligible against the rest only add roots far outside
    scaled = [c * T ** (3 - i) for i, c in enumerate(coeffs)]
    big = max(abs(c) for c in scaled)
    if big > 0.0:
        nz = next(i for i, c in enumerate(scaled) if abs(c) > 1e-13 * big)
        if nz < 3:
            roots = np.roots(scaled[nz:]) * T
            # extra candidates never hurt (each is a true distance at some tau), so be generous
            cand += [float(r.real) for r in roots if abs(r.imag) <= 1e-3 * T and 0.0 < r.real < T]
    best = (np.inf, 0.0)
    for tau in cand:
        rel = A + B * tau + C * tau * tau
        d = float(np.hypot(rel[0], rel[1]))
        if d < best[0]:
            best = (d, tau)
    return best


def min_distance(p0: NDArray[np.float64], v0: NDArray[np.float64], u: NDArray[np.float64], prediction: Prediction,
                 t0: float, T: float) -> tuple[float, float]:
    """``min_{tau in [0, T]} |p(tau) - b(t0 + tau)|`` [m] and the ``tau`` [s] where it occurs (exact),
    for the robot piece ``p(tau) = p0 + v0 tau + u tau^2/2`` (shapes (2,); m, m/s, m/s^2) against the
    centre ``b`` of ``prediction`` from model time ``t0``. Raises :class:`InvalidInputError` if the
    prediction is not piecewise linear (no :meth:`Prediction.breakpoints`)."""
    bps = prediction.breakpoints(t0, t0 + T)
    if bps is None:
        raise InvalidInputError("prediction", prediction, "a piecewise-linear prediction (with breakpoints)")
    cuts = np.concatenate([[t0], bps, [t0 + T]])
    best = (np.inf, 0.0)
    for ta, tb in zip(cuts[:-1], cuts[1:]):
        if tb <= ta:
            continue
        ba, bb = prediction.positions(np.array([ta, tb]))
        w = (bb - ba) / (tb - ta)            # the motion is linear on the piece
        if not np.all(np.isfinite(w)):       # a piece too short for its velocity to be computed: ends only
            w = np.zeros(2)
        s = ta - t0
        # robot state at the piece start
        ps = p0 + v0 * s + 0.5 * u * s * s
        vs = v0 + u * s
        d, tau = _piece_min(ps - ba, vs - w, 0.5 * u, tb - ta)
        if d < best[0]:
            best = (d, min(max(s + tau, 0.0), T))   # (t0 + tau) - t0 can round past T
    return best
