"""Seeded synthetic state-point tables for validating the analysis.

Two kinds of scaling function are offered:

* ``"polynomial"``: exactly Eq. (18) with f1, f2 of Eq. (36), so a corrections fit contains the
  truth and must recover it within its quoted errors. The exponential polynomials are only
  physical at small |x|, so points are kept only where |x_true| <= ``x_sample_max``.
* ``"crossover"``: a smooth function with the limits the paper requires, f1 ~ x^y for x -> +inf
  (yield stress, Eq. 13) and f1 ~ |x|^-beta for x -> -inf (Bagnold hard-core limit, Eq. 15), and
  f2 with the exponents that give Eq. (23). Used for the hard-core analysis and realistic figures.
* ``"log"``: exactly the logarithmic form of App. B, Eq. (47), with f of Eq. (35) (coefficients
  ``a_p``/``a_sigma``) and the exponents ``c1``, ``c2`` of ``TruthParameters``; no omega/z term.

The default parameters are deliberately *not* the paper's Table I.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from . import paper
from .models import corrections_form, log_form, scaling_variable

RATES = (1e-4, 5e-5, 2e-5, 1e-5, 5e-6, 2e-6, 1e-6, 5e-7, 2e-7, 1e-7, 5e-8, 2e-8)


@dataclass(frozen=True)
class TruthParameters:
    """Critical parameters and Eq. (36) coefficients of a synthetic data set (rate in 1/tau_e)."""

    phi_J: float = 0.8420
    q: float = 0.42
    inv_znu: float = 0.29
    omega_z: float = 0.45
    c1: float = 0.35  # App. B, Eq. (47): |ln rate|^c1 multiplies the stress (kind="log" only)
    c2: float = -0.25  # App. B, Eq. (47): |ln rate|^c2 divides the scaling variable
    # Eq. (36) coefficients: Taylor coefficients of the crossover form with x0 = 1 (see module doc)
    a_p: tuple = (-0.9, 3.45, -1.0, -0.575, 0.5)
    b_p: tuple = (8.0, 1.2, -0.4, 0.0)
    a_sigma: tuple = (-3.2, 3.45, -1.0, -0.575, 0.5)
    b_sigma: tuple = (2.0, 1.0, -0.3, 0.0)

    @property
    def beta(self) -> float:
        """beta = (2 - q) z nu, Eq. (16) with n = 2."""
        return (2.0 - self.q) / self.inv_znu

    @property
    def y(self) -> float:
        """y = q z nu, Eq. (12)."""
        return self.q / self.inv_znu

    @property
    def omega_nu(self) -> float:
        return self.omega_z / self.inv_znu


@dataclass(frozen=True)
class Sampling:
    """Where state points lie, like Fig. 1: log-spaced rates, a phi grid refined near phi_J."""

    rates: tuple = RATES
    phi_min: float = 0.830
    phi_max: float = 0.850
    coarse_step: float = 0.001
    fine_step: float = 0.00025
    fine_halfwidth: float = 0.003
    rel_err_fast: float = 0.005  # relative error at the largest rate
    rel_err_slow: float = 0.02  # relative error at the smallest rate (shorter runs in strain)
    extra: dict = field(default_factory=dict)


def _phi_grid(s: Sampling, phi_J: float) -> np.ndarray:
    coarse = np.arange(s.phi_min, s.phi_max + 1e-12, s.coarse_step)
    fine = np.arange(phi_J - s.fine_halfwidth, phi_J + s.fine_halfwidth + 1e-12, s.fine_step)
    grid = np.unique(np.round(np.concatenate([coarse, fine]), 6))
    return grid[(grid >= s.phi_min - 1e-12) & (grid <= s.phi_max + 1e-12)]


def _crossover(x, amplitude, e_plus, e_minus, x0=1.0):
    """A exp(alpha asinh(u) + gamma ln sqrt(1 + u^2)), u = x/x0: ~u^e_plus, ~|u|^-e_minus."""
    u = np.asarray(x, float) / x0
    alpha = 0.5 * (e_plus + e_minus)
    gamma = 0.5 * (e_plus - e_minus)
    return amplitude * np.exp(alpha * np.arcsinh(u) + gamma * 0.5 * np.log1p(u * u))


def _true_values(kind, truth: TruthParameters, phi, rate, obs, x0=0.1):
    a = np.asarray(truth.a_p if obs == "p" else truth.a_sigma, float)
    b = np.asarray(truth.b_p if obs == "p" else truth.b_sigma, float)
    if kind == "polynomial":
        return corrections_form(phi, rate, truth.phi_J, truth.q, truth.inv_znu, truth.omega_z, a, b)
    if kind == "log":
        return log_form(phi, rate, truth.phi_J, truth.q, truth.inv_znu, truth.c1, truth.c2, a)
    x = scaling_variable(phi, rate, truth.phi_J, truth.inv_znu)
    f1 = _crossover(x, np.exp(a[0]), truth.y, truth.beta, x0)
    f2 = _crossover(x, b[0], truth.y + truth.omega_nu, truth.beta - truth.omega_nu, x0)
    return rate**truth.q * (f1 + rate**truth.omega_z * f2)


def synthetic_table(
    truth: TruthParameters | None = None,
    sampling: Sampling | None = None,
    *,
    kind: str = "polynomial",
    x_sample_max: float | None = 1.0,
    seed: int = 0,
    crossover_x0: float = 0.1,
) -> pd.DataFrame:
    """A table with columns phi, rate, p, p_err, sigma, sigma_err, mu, mu_err, N, strain.

    Each observable gets Gaussian noise of relative size rising log-linearly from
    ``rel_err_fast`` at the largest rate to ``rel_err_slow`` at the smallest; the quoted errors are
    the true standard deviations (honest errors). ``x_sample_max`` drops points with
    |x_true| > x_sample_max (None keeps all; use None only with ``kind="crossover"``).
    ``crossover_x0`` is the |x| scale of the crossover to the hard-core and yield-stress limits.
    """
    truth = truth or TruthParameters()
    sampling = sampling or Sampling()
    if kind not in ("polynomial", "crossover", "log"):
        raise ValueError(f"kind must be 'polynomial', 'crossover' or 'log', got {kind!r}")
    rng = np.random.default_rng(seed)
    phis = _phi_grid(sampling, truth.phi_J)
    phi, rate = (g.ravel() for g in np.meshgrid(phis, np.asarray(sampling.rates, float)))
    if x_sample_max is not None:
        keep = np.abs(scaling_variable(phi, rate, truth.phi_J, truth.inv_znu)) <= x_sample_max
        phi, rate = phi[keep], rate[keep]
    lr = np.log(rate)
    lo, hi = np.log(min(sampling.rates)), np.log(max(sampling.rates))
    t = (hi - lr) / (hi - lo) if hi > lo else np.zeros_like(lr)
    rel = np.exp(
        np.log(sampling.rel_err_fast) + t * np.log(sampling.rel_err_slow / sampling.rel_err_fast)
    )
    cols = {"phi": phi, "rate": rate}
    for obs in ("p", "sigma"):
        true = _true_values(kind, truth, phi, rate, obs, crossover_x0)
        err = rel * np.abs(true)
        cols[obs] = true + err * rng.standard_normal(true.size)
        cols[f"{obs}_err"] = err
    df = pd.DataFrame(cols)
    df["mu"] = df["sigma"] / df["p"]
    df["mu_err"] = np.abs(df["mu"]) * np.hypot(rel, rel)
    df["N"] = paper.N
    df["strain"] = np.clip(10.0 * (rate / 1e-5) ** 0.3, 0.5, 30.0)
    return df.sort_values(["phi", "rate"]).reset_index(drop=True)
