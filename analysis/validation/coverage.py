"""Coverage of the bootstrap intervals on seeded synthetic replicas with a known truth (issue 13).

Each replica is a synthetic table like Fig. 1 (:mod:`.validation.synthetic`, truths not the paper's) with its
own noise seed, fitted to the corrections form with bootstrap errors; an interval covers when
X_lo <= truth <= X_hi. Honest 68 % intervals cover in ~68 % of the replicas; with n replicas the
fraction scatters by sqrt(0.68 * 0.32 / n) (0.047 for n = 100).

Two correction strengths (``STRONG``: b_0 = 8 for p, resolved to ~10 % in the broad window;
``WEAK``: b_0 = 1.5, omega/z resolved in only part of the replicas) and two windows (``WINDOWS``).

Measured with ``benchmarks/bench_analysis_coverage.py 100 30`` (100 replicas x 30 bootstrap
replicas, fraction of 68 % intervals of phi_J, q, 1/z nu, beta, omega/z containing the truth):

* strong/broad 0.62-0.73, weak/broad 0.71-0.75, strong/narrow 0.69-0.74 (omega/z resolved in
  51 %), weak/narrow 0.68-0.75 (resolved in 20 %): all four in the 60-76 % band;
* ``TWO_STAGE`` strong 0.64-0.73, weak 0.65-0.75.

What it took (before: strong/narrow 0.56-0.61, weak/narrow 0.18-0.44):

1. the prior on f2's exponent (:data:`.scaling.fit.F2_PRIOR`): without it a weak correction's fit fell
   into minima where f2 collapses onto a few points (b_0 -> 0, |b_n| ~ 10-1000), phi_J biased by
   1.5-4 of its errors, with errors shrunk to the leading form's;
2. where the bootstrap does not resolve omega/z, the intervals are joined with the omega/z
   profile's span (:mod:`.scaling.profile`) and the leading fit's interval of the same window, and
   omega/z's reaches up to :data:`.scaling.result.OMEGA_Z_OPEN` (:meth:`.scaling.result.FitResult.interval`).
   Applied to resolved fits as well, the profile's span (the same width as the bootstrap's where
   the likelihood is Gaussian) only added noise: strong/broad q went from 0.69 to 0.77;
3. every replica starting from the fit's rival minima too (:attr:`.scaling.result.FitResult.rivals`),
   so that it reruns the fit's choice between them: weak/narrow went from 0.60-0.73 (q 0.596)
   to 0.68-0.75.

Where the bootstrap resolves a weak correction on a wrong branch (omega/z ~ 0.14, truth 0.45)
``correction_needed`` is False and the fit says so; joining the leading fit's intervals there as
well over-covered (weak/narrow 0.77-0.90, weak narrow<-broad 0.80-0.91), so it is not done.

Such a fit carries :data:`.scaling.bootstrap.UNRESOLVED_WARNING` (``warned`` below counts it).

Realisations and finite size (issue 27, :func:`campaign_coverage`): campaign-like tables
(:func:`.validation.synthetic.realistic_table`, N = 1024, a realisation scatter of 2-8 % and a finite-size
correction 0.3 exp(-L/xi)) fitted with every new term, with one of them off, or with neither
(``CAMPAIGN_RULES``). Measured with ``benchmarks/bench_analysis_coverage.py --campaign 100 30``
(phi_J, q, 1/z nu, beta): both 0.73, 0.73, 0.61, 0.63; without the finite-size rule 0.00, 0.12,
0.50, 0.40 (phi_J biased by the small-L rows); without the realisation term 0.13, 0.24, 0.22,
0.17 (chi2_dof 15); with neither 0.00, 0.01, 0.15, 0.13.
"""

from __future__ import annotations

import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from ..scaling.bootstrap import UNRESOLVED_WARNING, default_workers
from ..scaling.choices import X_MAX
from ..scaling.fit import fit_scaling
from ..table.finite_size import SizeRule
from ..table.row_rules import RowRules
from .synthetic import LEADING_TRUTH, TruthParameters, realistic_table, synthetic_table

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
           "warned": UNRESOLVED_WARNING in fit.warnings}  # fmt: skip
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
    ok = _replicas(_one, [(strength, window, i, n_boot) for i in range(n)], workers)
    res = _means(ok, (*CHECKED, "failed_fraction", "resolved", "warned"))
    res.update(converged=len(ok) / n, n=n, n_boot=n_boot, seconds=time.perf_counter() - t0)
    return res


def _replicas(one, jobs: list, workers: int | None) -> list[dict]:
    """``one(job)`` of every job, on ``workers`` processes (default: all cores); the replicas
    that gave a result (``one`` returns None for a fit that did not converge)."""
    workers = default_workers() if workers is None else workers
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            rows = list(pool.map(one, jobs))
    else:
        rows = [one(j) for j in jobs]
    return [r for r in rows if r is not None]


def _means(rows: list[dict], keys) -> dict:
    """The mean of each key over the rows (NaN without rows)."""
    return {k: float(np.mean([r[k] for r in rows])) if rows else np.nan for k in keys}


# ----------------------------------------------------------------------------- realisations, N

#: the row rules a campaign-like table is fitted with: every new term, or one or none of them
CAMPAIGN_RULES = {
    "both": RowRules(),
    "no finite-size rule": RowRules(size=SizeRule(c=0.0)),
    "no realisation term": RowRules(realisation="off"),
    "neither": RowRules(size=SizeRule(c=0.0), realisation="off"),
}
CAMPAIGN_CHECKED = ("phi_J", "q", "inv_znu", "beta")


def _one_campaign(job) -> dict | None:
    rules, replica, n_boot = job
    table = realistic_table(seed=20_000 + replica)
    fit = fit_scaling(table, "p", "leading", x_max=X_MAX, bootstrap=n_boot,
                      seed=replica, workers=1, rows=CAMPAIGN_RULES[rules])  # fmt: skip
    if not fit.converged:
        return None
    out = {"n_excluded": fit.rows["finite_size"]["n"], "n_points": fit.n_points,
           "chi2_dof": fit.chi2_dof}  # fmt: skip
    for k in CAMPAIGN_CHECKED:
        lo, hi = fit.interval(k)
        out[k] = bool(lo <= _truth_value(LEADING_TRUTH, k) <= hi)
    return out


def campaign_coverage(rules: str, n: int, n_boot: int, *, workers: int | None = None) -> dict:
    """Coverage of the leading fit's 68 % bootstrap intervals on ``n`` campaign-like tables with
    a realisation scatter and a finite-size correction (:func:`.validation.synthetic.realistic_table`: N =
    1024, rates 1e-3 to 1e-6, two seeds at |x| <= 0.3), fitted at |x| <= 0.4 over all rates with
    the row rules ``CAMPAIGN_RULES[rules]``; plus the fraction converged, the mean number of rows
    the finite-size rule left out, the mean chi2_dof and the time taken (s)."""
    t0 = time.perf_counter()
    ok = _replicas(_one_campaign, [(rules, i, n_boot) for i in range(n)], workers)
    res = _means(ok, (*CAMPAIGN_CHECKED, "n_excluded", "chi2_dof"))
    res.update(converged=len(ok) / n, n=n, n_boot=n_boot, seconds=time.perf_counter() - t0)
    return res
