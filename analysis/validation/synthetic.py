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

:func:`realistic_table` adds what a real campaign has and the scaling forms do not: realisations
as an axis (a realisation scatter, two seeds near phi_J) and a finite-size correction
O_N = O_inf (1 + c exp(-L/xi)), on a grid like the shipped N = 1024 campaign (issue 27).

The default parameters are deliberately *not* the paper's Table I.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from .. import paper
from ..scaling.models import corrections_form, log_form, scaling_variable
from ..table.finite_size import AREA_PER_DISK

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


# ----------------------------------------------------------------------------- realisations, N


#: truth without a correction to scaling (f2 = 0): the leading form contains it exactly
LEADING_TRUTH = TruthParameters(b_p=(0.0, 0.0, 0.0, 0.0), b_sigma=(0.0, 0.0, 0.0, 0.0))
#: a campaign like the shipped one: N = 1024, rates 1e-3 .. 1e-6, the phi window narrowing
CAMPAIGN_RATES = (1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6)
CAMPAIGN = Sampling(rates=CAMPAIGN_RATES, phi_min=0.826, phi_max=0.858, coarse_step=0.002,
                    fine_step=0.001, fine_halfwidth=0.004, rel_err_fast=0.005,
                    rel_err_slow=0.02)  # fmt: skip


@dataclass(frozen=True)
class FiniteSize:
    """O_N = O_inf (1 + amplitude exp(-L/xi)), xi = A rate^(-1/z), 1/z = (1/z nu) nu_true: the
    finite-size form issue 27 names (L of :func:`.table.finite_size.box_side`; lengths in d_s)."""

    amplitude: float = 0.3
    A: float = 0.3
    nu: float = 1.15


@dataclass(frozen=True)
class Realisations:
    """Relative realisation scatter s(rate) = s_ref (rate/rate_ref)^(-slope), at most s_max; the
    state points with |x_true| <= x_multi get ``n_seeds`` seeds, the others one."""

    s_ref: float = 0.03
    rate_ref: float = 1e-4
    slope: float = 0.2
    s_max: float = 0.3
    n_seeds: int = 2
    x_multi: float = 0.3

    def scatter(self, rate) -> np.ndarray:
        return np.minimum(self.s_ref * (np.asarray(rate, float) / self.rate_ref) ** -self.slope,
                          self.s_max)  # fmt: skip


def realistic_table(
    truth: TruthParameters = LEADING_TRUTH,
    sampling: Sampling = CAMPAIGN,
    *,
    N: int = 1024,
    finite_size: FiniteSize | None = FiniteSize(),
    realisations: Realisations | None = Realisations(),
    check_N: int | None = None,
    check_x: float = 0.1,
    x_sample_max: float = 1.0,
    seed: int = 0,
) -> pd.DataFrame:
    """A table with realisations as an axis and a finite-size correction (issue 27): one row
    per (N, phi, rate, seed), the truth (kind "polynomial": Eq. 18, f2 = 0 in LEADING_TRUTH)
    times the finite-size factor, plus a realisation offset s(rate) O N(0, 1) per row, plus
    the noise of its quoted error (rel_err as :func:`synthetic_table`); the quoted errors are the
    runs' own, without the realisation term, as a real run's. ``check_N``: the points with
    |x_true| <= check_x are run at that N as well (N-pairs for the finite-size study)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 27]))
    phis = _phi_grid(sampling, truth.phi_J)
    phi, rate = (g.ravel() for g in np.meshgrid(phis, np.asarray(sampling.rates, float)))
    x = scaling_variable(phi, rate, truth.phi_J, truth.inv_znu)
    keep = np.abs(x) <= x_sample_max
    phi, rate, x = phi[keep], rate[keep], x[keep]
    rows = [(N, p, r, 1) for p, r in zip(phi, rate, strict=True)]
    if realisations is not None:
        rows += [(N, p, r, k) for p, r, xx in zip(phi, rate, x, strict=True)
                 for k in range(2, realisations.n_seeds + 1) if abs(xx) <= realisations.x_multi]  # fmt: skip
    if check_N is not None:
        rows += [(check_N, p, r, 1) for p, r, xx in zip(phi, rate, x, strict=True)
                 if abs(xx) <= check_x]  # fmt: skip
    df = pd.DataFrame(rows, columns=["N", "phi", "rate", "seed"])
    lr = np.log(df["rate"].to_numpy())
    lo, hi = np.log(min(sampling.rates)), np.log(max(sampling.rates))
    t = (hi - lr) / (hi - lo) if hi > lo else np.zeros_like(lr)
    rel = sampling.rel_err_fast * (sampling.rel_err_slow / sampling.rel_err_fast) ** t
    for obs in ("p", "sigma"):
        true = _true_values("polynomial", truth, df["phi"], df["rate"], obs)
        if finite_size is not None:
            true = true * (1.0 + finite_size.amplitude * _finite_size_g(df, truth, finite_size))
        s = realisations.scatter(df["rate"]) if realisations is not None else 0.0
        value = true * (1.0 + s * rng.standard_normal(len(df)))
        df[f"{obs}_err"] = rel * np.abs(true)
        df[obs] = value + df[f"{obs}_err"] * rng.standard_normal(len(df))
    df["mu"] = df["sigma"] / df["p"]
    df["mu_err"] = np.abs(df["mu"]) * np.hypot(rel, rel)
    df["strain"] = 10.0
    df["errors_converged"] = True
    return df.sort_values(["phi", "rate", "N", "seed"]).reset_index(drop=True)


def _finite_size_g(df: pd.DataFrame, truth: TruthParameters, fs: FiniteSize) -> np.ndarray:
    """exp(-L/xi) of each row (see FiniteSize)."""
    L = np.sqrt(df["N"].to_numpy(float) * AREA_PER_DISK / df["phi"].to_numpy(float))
    xi = fs.A * df["rate"].to_numpy(float) ** (-truth.inv_znu * fs.nu)
    return np.exp(-L / xi)
