"""The weighted least-squares helpers shared by the fits (analysis/lsq.py)."""

import numpy as np
from bagnold_analysis import lsq


def test_covariance_of_an_ill_conditioned_but_regular_jacobian_is_finite_and_right():
    # two nearly parallel columns: condition ~1.6e9 in J (inside SINGULAR_RCOND), ~2e18 in J^T J,
    # where inverting the normal matrix fails or loses every digit (it was off by ~100 %)
    t = np.linspace(-1.0, 1.0, 40)
    J = np.column_stack([1.0 + t, 1.0 + t + 5e-9 * t**2, 1e3 * t**3])
    cov, why = lsq.covariance(J)
    assert why == "ok" and np.all(np.isfinite(cov))
    pinv = np.linalg.pinv(J, rcond=1e-14)
    np.testing.assert_allclose(cov, pinv @ pinv.T, rtol=1e-3)


def test_covariance_of_a_singular_jacobian_says_so():
    t = np.linspace(0.0, 1.0, 10)
    cov, why = lsq.covariance(np.column_stack([t, 2 * t]))
    assert cov is None and "singular" in why
