"""Derived exponents and their propagated errors (Sec. III, Eqs. 12, 16, 29, 34).

With n = 2 for Bagnoldian rheology (n = 1 Newtonian):

* beta = (n - q) z nu           (Eq. 16)       * y = q z nu                (Eq. 12)
* omega nu = (omega/z)/(1/z nu)  (Sec. V C)     * a = n / beta              (Eq. 29)
* b = omega nu a                 (Eq. 34)

Errors are propagated linearly, var f = g^T C g, with the gradient g of f with respect to
(q, 1/z nu, omega/z) and their covariance C from the fit.
"""

from __future__ import annotations

import numpy as np

from ..errors import AnalysisError


def derived_with_gradients(q: float, inv_znu: float, omega_z: float | None = None, n: float = 2.0):
    """{name: (value, gradient wrt (q, inv_znu, omega_z))}; omega quantities only if omega_z given."""
    s = inv_znu
    out = {
        "beta": ((n - q) / s, np.array([-1.0 / s, -(n - q) / s**2, 0.0])),
        "y": (q / s, np.array([1.0 / s, -q / s**2, 0.0])),
        "a": (n * s / (n - q), np.array([n * s / (n - q) ** 2, n / (n - q), 0.0])),
    }
    if omega_z is not None:
        w = omega_z
        out["omega_nu"] = (w / s, np.array([0.0, -w / s**2, 1.0 / s]))
        out["b"] = (n * w / (n - q), np.array([n * w / (n - q) ** 2, 0.0, n / (n - q)]))
    return out


def derived_exponents(
    q: float, inv_znu: float, cov: np.ndarray, omega_z: float | None = None, n: float = 2.0
) -> dict[str, tuple[float, float]]:
    """{name: (value, standard error)} for beta, y, a and, with omega_z, omega_nu and b.

    ``cov`` is the covariance of (q, inv_znu) (2x2) or of (q, inv_znu, omega_z) (3x3).
    A non-finite covariance gives NaN errors.
    """
    cov = np.asarray(cov, float)
    if cov.shape == (2, 2):
        c = np.zeros((3, 3))
        c[:2, :2] = cov
        cov = c
    if cov.shape != (3, 3):
        raise AnalysisError(f"cov must be 2x2 or 3x3, got shape {cov.shape}")
    if inv_znu == 0 or q == n:
        raise AnalysisError("derived exponents need inv_znu != 0 and q != n")
    out = {}
    for name, (val, g) in derived_with_gradients(q, inv_znu, omega_z, n).items():
        var = float(g @ cov @ g)
        out[name] = (float(val), float(np.sqrt(var)) if np.isfinite(var) and var >= 0 else np.nan)
    return out


def exponents_from_beta_y(beta: float, y: float, n: float = 2.0) -> tuple[float, float]:
    """(q, 1/z nu) from (beta, y): 1/z nu = n/(beta + y), q = n y/(beta + y) (Sec. IV A)."""
    if beta + y <= 0:
        raise AnalysisError(f"beta + y must be > 0, got beta={beta}, y={y}")
    return n * y / (beta + y), n / (beta + y)
