"""Derived exponents (Eqs. 12, 16, 29, 34) and their propagated errors."""

import numpy as np
import pytest
from bagnold_analysis.scaling.exponents import (
    derived_exponents,
    derived_with_gradients,
    exponents_from_beta_y,
)


def test_values_follow_the_definitions():
    q, s, w = 0.38, 0.32, 0.35
    d = derived_exponents(q, s, np.zeros((3, 3)), omega_z=w)
    assert d["beta"][0] == pytest.approx((2 - q) / s)
    assert d["y"][0] == pytest.approx(q / s)
    assert d["omega_nu"][0] == pytest.approx(w / s)
    assert d["a"][0] == pytest.approx(2 / d["beta"][0])
    assert d["b"][0] == pytest.approx(d["omega_nu"][0] * d["a"][0])


def test_gradients_match_finite_differences():
    x0 = np.array([0.4, 0.3, 0.45])
    grads = derived_with_gradients(*x0)
    h = 1e-7
    for name, (_, g) in grads.items():
        fd = []
        for k in range(3):
            xp, xm = x0.copy(), x0.copy()
            xp[k] += h
            xm[k] -= h
            fd.append(
                (derived_with_gradients(*xp)[name][0] - derived_with_gradients(*xm)[name][0])
                / (2 * h)
            )
        np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-9)


def test_errors_match_monte_carlo():
    """Linear propagation agrees with sampling when the errors are small (here ~3%)."""
    mean = np.array([0.4, 0.3, 0.45])
    cov = np.array([[1e-4, 4e-5, 1e-5], [4e-5, 4e-5, 0.0], [1e-5, 0.0, 2e-4]])
    d = derived_exponents(*mean[:2], cov, omega_z=mean[2])
    rng = np.random.default_rng(1)
    q, s, w = rng.multivariate_normal(mean, cov, 200_000).T
    mc = {
        "beta": (2 - q) / s,
        "y": q / s,
        "omega_nu": w / s,
        "a": 2 * s / (2 - q),
        "b": 2 * w / (2 - q),
    }
    for name, samples in mc.items():
        # 200k samples: the MC standard deviation is known to ~0.2%; nonlinearity adds ~1-2%
        assert d[name][1] == pytest.approx(samples.std(), rel=0.04), name


def test_beta_y_round_trip():
    q, s = exponents_from_beta_y(5.7, 1.0)
    assert (2 - q) / s == pytest.approx(5.7)
    assert q / s == pytest.approx(1.0)
    assert exponents_from_beta_y(4.0, 1.0) == pytest.approx((0.4, 0.4))
