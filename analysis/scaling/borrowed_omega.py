"""omega/z borrowed from a broader window: a corrections fit that holds the omega/z of another
corrections fit, with that fit's distribution (``fit_scaling(..., omega_z_from=...)``)."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import AnalysisError
from .result import FitResult, unresolved_message


def with_borrowed_errors(res: FitResult, mdl, src: FitResult) -> FitResult:
    """``res`` with omega/z held at ``src``'s: the covariance errors of omega/z (and of what is
    derived from it) are the source fit's, and a note says so."""
    iw, ew = mdl.names.index("omega_z"), src.error("omega_z")
    stderr, cov = res.stderr.copy(), res.cov.copy()
    stderr[iw], cov[iw, iw] = ew, ew**2
    res = dataclasses.replace(
        res, stderr=stderr, cov=cov, warnings=res.warnings + (omega_z_note(src),)
    )
    if res.converged and res.correction_resolved is False:
        res = dataclasses.replace(
            res, message=unresolved_message(res.value("omega_z"), ew, "covariance")
        )
    return res


def borrowed_omega_z(mdl, src: FitResult, fixed: dict) -> float:
    if mdl.key != "corrections":
        raise AnalysisError("omega_z_from applies to the corrections form only")
    if "omega_z" in fixed:
        raise AnalysisError("omega_z is both fixed and taken from another fit")
    if src.model != "corrections" or not src.converged or not np.isfinite(src.value("omega_z")):
        raise AnalysisError(f"omega_z_from needs a converged corrections fit ({src.message})")
    return src.value("omega_z")


def omega_z_samples(src: FitResult, n: int, seed: int) -> np.ndarray:
    """The source fit's bootstrap values of omega/z, else n Gaussian draws from its error."""
    if src.boot is not None:
        col = src.boot.samples[:, src.boot.names.index("omega_z")]
        col = col[np.isfinite(col)]
        if col.size >= 2:
            return col
    rng = np.random.default_rng(np.random.SeedSequence([seed, 13]))
    return src.value("omega_z") + src.error("omega_z") * rng.standard_normal(n)


def omega_z_note(src: FitResult) -> str:
    """What a fit with omega/z taken from ``src`` says about it."""
    lo, hi = src.interval("omega_z")
    return (
        f"omega/z held at {src.value('omega_z'):.3g} [{lo:.3g}, {hi:.3g}] ({src.errors}) from the "
        f"corrections fit of {src.observable} at rate_max {src.rate_max}, x_max {src.x_max}; its "
        "distribution enters the bootstrap intervals (with --bootstrap), not the covariance ones. "
        "Measured on synthetic tables (narrow window rate_max 1e-5, omega/z from rate_max 1e-4): "
        "the 68 % intervals covered the truth in 64-73 % of replicas with a strong correction and "
        "in 65-75 % with a weak one (benchmarks/bench_analysis_coverage.py)"
    )
