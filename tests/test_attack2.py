"""A second independent review of ``proofs.check_certificate`` (after the first one's fixes): each
reproducer failed before its fix. G1 a forgery (accepted, truly colliding) from a valid periodic
prediction whose arc lengths were accumulated by a running sum over ~2e8 m; G2 crashes / absurd
memory from zero-stride numpy arrays; G3 the returned "verified" certificate carried claimed
numbers rather than the checked ones."""

import dataclasses
import math
from fractions import Fraction as F

import numpy as np
import pytest

import safety as S
from proofs import CertificateRejected, check_certificate
from proofs.reference import RawObstacle

OK_ERRORS = (CertificateRejected, S.InvalidInputError)


# ------------------------------------------------------------------ G1: periodic arc-length rounding
def test_G1_long_periodic_paths_are_refused_and_arc_lengths_are_compensated():
    """A second review: a valid 10,000-vertex periodic path of ~2e8 m whose edges are all exactly
    L = 19999.00000000745 m; a running sum of arc lengths (checker and engine alike) drifted 4.9e-5 m,
    and a certificate for a truly overlapping resting robot was issued and accepted. Paths are now at
    most 1e6 m long (limits.MAX_PATH_LENGTH), and arc lengths are compensated prefix sums in both the
    engine and the reference: checked against exact rational sums on the same kind of path, in range."""
    L = 19999.00000000745
    xb = L - 1e4
    verts = [(-1e4, 0.0) if n % 2 == 0 else (xb, 0.0) for n in range(10000)]
    with pytest.raises(S.InvalidInputError, match="prediction.vertices"):
        S.PeriodicPrediction(verts, 0.0, 0.5)
    # within range: 50 edges of an awkward length, exact prefix sums by Fractions
    L2 = 19999.00000000745
    v2 = [(-1e4, 0.0) if n % 2 == 0 else (L2 - 1e4, 0.0) for n in range(50)]
    o = S.PeriodicPrediction(v2, 0.0, 0.5)
    exact = [F(0)]
    for a, b in zip(v2 + v2[:1], (v2 + v2[:1])[1:]):
        exact.append(exact[-1] + abs(F(b[0]) - F(a[0])))
    for mine in (o._cum, RawObstacle(o).cum):
        assert max(abs(F(float(c)) - e) for c, e in zip(mine, exact)) <= F(1, 10 ** 9)


# ------------------------------------------------------------------ G2: zero-stride arrays
def _honest():
    rb = S.PointMass(0.5, 3.0, 0.1, 5.0)
    w = S.WorldModel([S.LinearPrediction([8, 0], [0, 0], 1.0)])
    return rb, w, S.certify(S.ICSChecker(rb), (0, 0, 1, 0), (0, 0), w)


def test_G2a_check_certificate_materialises_a_broadcast_field():
    """``_seq`` checks only ``shape[0]`` of a multi-dimensional array, then ``x.astype(np.float64)``
    materialises it: a read-only zero-stride view of shape (4, 2**40) (a few bytes) as ``state``
    asks for 32 TiB and raises MemoryError (a smaller one silently allocates gigabytes)."""
    rb, w, c = _honest()
    big = np.broadcast_to(np.float64(0.0), (4, 2 ** 40))
    try:
        check_certificate(dataclasses.replace(c, state=big), w, rb)
    except OK_ERRORS:
        pass


def test_G2b_from_dict_lists_an_array_before_bounding_its_length():
    """``_list`` calls ``x.tolist()`` on an ndarray before comparing its length with the limit: a
    zero-stride 'times' of 2**40 entries raises MemoryError (smaller ones allocate ~40 bytes/entry)."""
    _, _, c = _honest()
    d = c.to_dict()
    d["times"] = np.broadcast_to(np.float64(0.0), (2 ** 40,))
    with pytest.raises(S.InvalidInputError):
        S.Certificate.from_dict(d)


# ------------------------------------------------------------------ G3: returned != checked
def test_G3_returned_certificate_keeps_claims_that_are_not_the_checked_numbers():
    """The checker returns "the certificate as verified", but copies the *claimed* distances, obstacle
    speed bounds, wall clearance and clearance, which only agree with the checked ones to TOL relative:
    an obstacle 9e3 m away may be reported 8e-6 m farther, its speed bound below its true speed."""
    rb = S.PointMass(0.5, 3.0, 0.1, 5.0)
    w = S.WorldModel([S.LinearPrediction([8, 0], [0, 0], 1.0), S.LinearPrediction([9000, 0], [-1.0, 0], 1.0)])
    c = S.certify(S.ICSChecker(rb), (0, 0, 1, 0), (0, 0), w)
    dist = c.distances.copy()
    dist[1] += 0.9e-9 * dist[1]                                      # +8.1e-6 m
    wob = c.obstacle_speed_bounds.copy()
    wob[1] -= 0.9e-9                                                 # below |v| = 1 m/s
    got = check_certificate(dataclasses.replace(c, distances=dist, obstacle_speed_bounds=wob), w, rb)
    assert not np.array_equal(got.distances[1], dist[1]), "returned distances are the (false) claims"
    assert got.obstacle_speed_bounds[1].min() >= 1.0, "returned speed bound below the obstacle's speed (1 m/s)"
