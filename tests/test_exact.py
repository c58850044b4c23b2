"""safety.exact.min_distance: the exact minimum used to count collisions (and as ground truth)."""

import numpy as np
from hypothesis import given, strategies as st

from safety import strategies as sst
from safety.exact import min_distance

fl = st.floats(-5, 5, allow_nan=False)


@given(sst.predictions(kinds=("linear", "sampled", "periodic")), st.tuples(fl, fl), st.tuples(fl, fl),
       st.tuples(fl, fl), st.floats(0, 5), st.floats(0.01, 1.0))
def test_min_distance_is_the_minimum(pred, p0, v0, u, t0, T):
    p0, v0, u = (np.array(x) + np.array([10.0, 10.0]) * (i == 0) for i, x in enumerate((p0, v0, u)))
    d, tau = min_distance(p0, v0, u, pred, t0, T)
    ts = np.linspace(0.0, T, 20001)
    robot = p0[None] + v0[None] * ts[:, None] + 0.5 * u[None] * (ts ** 2)[:, None]
    dense = np.hypot(*(robot - pred.positions(t0 + ts)).T)
    assert d <= dense.min() + 1e-9                       # never above any sample
    # and attained: the distance at tau is d
    at = p0 + v0 * tau + 0.5 * u * tau ** 2 - pred.position(t0 + tau)
    assert abs(float(np.hypot(*at)) - d) <= 1e-9
    assert 0.0 <= tau <= T
