"""Coverage of the bootstrap intervals on seeded synthetic replicas with a known truth (issue 13).

Each replica is a synthetic table like Fig. 1 (:mod:`.synthetic`, truths not the paper's) with its
own noise seed, fitted to the corrections form with bootstrap errors; an interval covers when
X_lo <= truth <= X_hi. Honest 68 % intervals cover in ~68 % of the replicas; with n replicas the
fraction scatters by sqrt(0.68 * 0.32 / n) (0.047 for n = 100).

Two correction strengths (``STRONG``: b_0 = 8 for p, resolved to ~10 % in the broad window;
``WEAK``: b_0 = 1.5, omega/z resolved in only part of the replicas) and two windows (``WINDOWS``).

Known limit (issue 13; measured with ``benchmarks/bench_analysis_coverage.py 100 30``): with the
WEAK correction in the NARROW window omega/z is resolved in 10 % of the replicas and the intervals
of phi_J, q, 1/z nu and beta cover the truth in only ~20-45 %. The cause is the estimator, not the
bootstrap's width: on 30 seeded replicas the point estimate of phi_J lies a median 8e-5 below the
truth (the leading fit's bias; the estimator's own scatter is 5.4e-5 robust sd, so the bias is
~1.5 of it) because the fit ends at omega/z ~ 0 or omega/z >> 1, where the correction merges with
or drops out of the leading form. Pulls (estimate - truth)/err: phi_J mean -2.5, sd 2.2.
Raising the replica's LM cap from 20 to 200 evaluations per parameter changed phi_J's coverage
from 0.27 to 0.27 (q 0.20 -> 0.23); a multistart in omega/z per replica 0.27 -> 0.30 at 3x the
cost; basic (pivot) and bias-corrected percentile intervals 0.20 and 0.17. Such a fit carries
:data:`.bootstrap.UNDERCOVER_WARNING` (``warned`` below counts it). The STRONG correction in the
narrow window, resolved in only 38 % of the replicas, sits just below the band (0.56-0.61 at
100 x 30); both broad-window cases are in it.

``TWO_STAGE`` ("narrow<-broad"): the narrow fit with omega/z held at the broad window's
corrections fit, each bootstrap replica at one of that fit's replica values (``omega_z_from``).
Measured at 100 x 30: strong 0.64-0.73 (in the band), weak 0.29-0.40 (omega/z resolved in the
broad window in 67 % of the replicas; even at a known omega/z the flexible f2 biases the narrow
fit). An envelope of the chi^2 profile over omega/z (Delta chi^2 <= 1 at each omega/z, the other
parameters refitted by continuation from the best fit) covered 0.16-0.24 in the weak/narrow case
(60 tables): a local minimum near the truth lies ~4 in chi^2 above the degenerate one.
"""

from __future__ import annotations

import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from .bootstrap import UNDERCOVER_WARNING, default_workers
from .fit import fit_scaling
from .synthetic import TruthParameters, synthetic_table

STRONG = TruthParameters()
WEAK = TruthParameters(b_p=(1.5, 1.2, -0.4, 0.0), b_sigma=(0.4, 1.0, -0.3, 0.0))
TRUTHS = {"strong": STRONG, "weak": WEAK}
WINDOWS = {"broad": (1e-4, 0.4), "narrow": (1e-5, 0.3)}  # (rate_max in 1/tau_e, x_max)
#: two-stage windows: the first window's fit, with omega/z (and its bootstrap distribution) from
#: the corrections fit of the second (fit_scaling's ``omega_z_from``)
TWO_STAGE = {"narrow<-broad": ("narrow", "broad")}
CHECKED = ("phi_J", "q", "inv_znu", "beta", "omega_z")


def _truth_value(truth: TruthParameters, name: str) -> float:
    return float(getattr(truth, name))


def _one(job) -> dict | None:
    strength, window, replica, n_boot = job
    truth = TRUTHS[strength]
    window, source = TWO_STAGE.get(window, (window, None))
    rate_max, x_max = WINDOWS[window]
    table = synthetic_table(truth, seed=10_000 + replica)
    src = None
    if source is not None:
        rm, xm = WINDOWS[source]
        src = fit_scaling(table, "p", "corrections", rate_max=rm, x_max=xm, bootstrap=n_boot,
                          seed=replica, workers=1)  # fmt: skip
        if not src.converged:
            return None
    fit = fit_scaling(table, "p", "corrections", rate_max=rate_max, x_max=x_max,
                      bootstrap=n_boot, seed=replica, workers=1, omega_z_from=src)  # fmt: skip
    if not fit.converged:
        return None
    out = {"failed_fraction": fit.boot.failed_fraction, "resolved": bool(fit.correction_resolved),
           "warned": UNDERCOVER_WARNING in fit.warnings}  # fmt: skip
    for k in CHECKED:
        lo, hi = fit.interval(k)
        out[k] = bool(lo <= _truth_value(truth, k) <= hi)
    return out


def coverage(strength: str, window: str, n: int, n_boot: int, *, workers: int | None = None):
    """Fraction of ``n`` replicas whose 68 % bootstrap interval (``n_boot`` replicas each) covers
    the truth, per parameter of ``CHECKED``; plus the fraction of fits that converged, the mean
    failed-replica fraction, the fractions with the correction resolved and with the
    under-coverage warning, and the time taken (s)."""
    t0 = time.perf_counter()
    jobs = [(strength, window, i, n_boot) for i in range(n)]
    workers = default_workers() if workers is None else workers
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            rows = list(pool.map(_one, jobs))
    else:
        rows = [_one(j) for j in jobs]
    ok = [r for r in rows if r is not None]
    res = {k: float(np.mean([r[k] for r in ok])) if ok else np.nan for k in CHECKED}
    res.update(
        converged=len(ok) / n,
        failed_fraction=float(np.mean([r["failed_fraction"] for r in ok])) if ok else np.nan,
        resolved=float(np.mean([r["resolved"] for r in ok])) if ok else np.nan,
        warned=float(np.mean([r["warned"] for r in ok])) if ok else np.nan,
        n=n,
        n_boot=n_boot,
        seconds=time.perf_counter() - t0,
    )
    return res
