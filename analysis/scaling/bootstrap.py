"""Parametric bootstrap errors of a scaling fit (issue 13).

Each replica redraws every row of the table from its value and error, O* = O + dO N(0, 1)
(the errors are honest Gaussian standard errors, docs/model.md); where a realisation term is active
(:mod:`.table.realisations`) the realisations come first: each cell's relative scatter s* is drawn from
its confidence distribution, then one realisation offset per row, s* |O| N(0, 1), then the
noise of the run's own error (the fit itself weights by both in quadrature, :mod:`.table.row_rules`). The
replica is refitted with the same model,
window and iterated selection, starting from the best fit (warm start) and from each rival
minimum its start search found (:attr:`.scaling.result.FitResult.rivals`: another omega/z of nearly equal
chi2_dof, where the correction is weak), keeping the best of these as the fit itself does
(:func:`.scaling.selection.trial_rank`): the replica reruns the estimator's choice between the minima,
which a warm start alone would not. The 68 % interval of a
parameter or derived exponent is the central 68 % of its replica values, [X_lo, X_hi] = the
15.9 and 84.1 percentiles; ``X_err`` is its half width. Replicas are independent given the seed
(one child of ``numpy.random.SeedSequence(seed)`` each), so the result does not depend on how
many worker processes share them.

Why a bootstrap rather than a profile likelihood: the selection |x| <= x_max moves with phi_J and
1/z nu, so chi^2 jumps as points enter and leave and a profile in omega/z or phi_J is ragged; the
replicas carry that selection jitter and the non-linearity of omega nu = (omega/z)/(1/z nu) into
the intervals, at the cost of N fits. Where omega/z is not resolved the replicas stay in the best
fit's part of a flat valley; :func:`bootstrap_fit` therefore also walks the omega/z profile on the
best fit's selection (:mod:`.scaling.profile`), the intervals join it
(:meth:`.scaling.result.FitResult.interval`), and its verdict decides whether omega/z is determined.
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, replace

import numpy as np

from ..errors import AnalysisError
from .profile import omega_profile, parameter_profiles
from .result import (
    DERIVED,
    FitResult,
    open_profile_message,
    unneeded_message,
    unresolved_message,
    with_derived,
)
from .selection import fit_with_selection, trial_rank, window_mask

LEVEL = 0.6827  # the 1-sigma content of a Gaussian
_MAX_SELECTION_ITER = 6  # a replica starts at the best fit: its selection settles in a few steps
_TOL = 1e-8  # LM tolerance of a replica: chi^2 to ~1e-6, far below its bootstrap spread of ~1
_MIN_PER_WORKER = 8  # below this many replicas per process, forking costs more than it saves
_CHUNKS_PER_WORKER = 4  # with a progress display: chunks per process (each reports when done)

#: what a bootstrap fit with an unresolved correction says (see FitResult.interval; measured by
#: benchmarks/bench_analysis_coverage.py, coverage.py)
UNRESOLVED_WARNING = (
    "the correction to scaling is not resolved: the corrections and leading forms describe these "
    "data alike, so the 68 % intervals of phi_J, q, 1/z nu, beta, y and a span the bootstrap "
    "replicas, the omega/z profile (Delta chi2 <= 1) and the leading fit of the same window, and "
    "omega/z's reaches up to its cap (the leading form is omega/z -> inf); on synthetic tables "
    "with a weak correction in a narrow window such intervals covered the truth in 68-75 % of "
    "replicas. Quote the interval, not the point estimate, which sits anywhere along the valley"
)

#: what a bootstrap fit with a resolved but unneeded correction says (result.correction_needed)
UNNEEDED_WARNING = (
    "omega/z is resolved, but the leading form describes this window as well: the iterated "
    "|x| <= x_max selection may have settled on one branch of the valley between the forms (a "
    "smaller 1/z nu, more points, a small omega/z), whose bootstrap intervals describe that branch "
    "only; on synthetic tables with a weak correction in a narrow window such fits (21 of 99) had "
    "q intervals that covered the truth in 2 (replicas from the best fit alone). Compare with "
    "the leading fit of the same window"
)


@dataclass(frozen=True)
class Bootstrap:
    """Replica values of every parameter and derived exponent, and their 68 % intervals."""

    n: int
    seed: int
    names: tuple
    samples: np.ndarray  # (n successful replicas, len(names))
    n_failed: int

    @property
    def failed_fraction(self) -> float:
        return self.n_failed / self.n if self.n else 0.0

    def interval(self, name: str) -> tuple[float, float]:
        if name not in self.names:
            return np.nan, np.nan
        col = self.samples[:, self.names.index(name)]
        col = col[np.isfinite(col)]
        if col.size < 2:
            return np.nan, np.nan
        lo, hi = np.quantile(col, [0.5 - LEVEL / 2, 0.5 + LEVEL / 2])
        return float(lo), float(hi)

    def error(self, name: str) -> float:
        lo, hi = self.interval(name)
        return 0.5 * (hi - lo)

    def summary(self) -> dict:
        return {"n": self.n, "seed": self.seed, "failed_fraction": self.failed_fraction,
                "n_failed": self.n_failed, "level": LEVEL}  # fmt: skip


def _replicas(job) -> np.ndarray:
    """Refit the replicas of one chunk of seeds; a failed replica is a row of NaN. ``fixed_draws``
    (name -> one value per seed, or None) holds a fixed parameter at its own value in each
    replica: a parameter taken from another fit, with that fit's bootstrap distribution."""
    spec, starts, free, data, base, x_max, seeds, fixed_draws, term = job
    ln_r = np.log(data.rate)
    out = np.full((len(seeds), starts[0].size), np.nan)
    for i, ss in enumerate(seeds):
        rng = np.random.default_rng(ss)
        drawn = replace(data, value=_draw(data, term, rng))
        trials = []
        for theta in starts:  # the best fit, then its rival minima (FitResult.rivals)
            start = theta.copy()
            for k, vals in (fixed_draws or {}).items():
                start[spec.names.index(k)] = vals[i]
            trials.append(fit_with_selection(spec, start, free, drawn, ln_r, base, x_max,
                                             _MAX_SELECTION_ITER, _TOL, need_cov=False))  # fmt: skip
        t = min(trials, key=lambda t: trial_rank(t, free))
        if t.ok and np.all(np.isfinite(t.theta)):
            out[i] = t.theta
    return out


def _draw(data, term, rng) -> np.ndarray:
    """One replica's values: realisations first (each cell's s*, then an offset per row), then
    the runs' own noise; without an active term exactly O + dO N(0, 1), as before the term."""
    if term is None or not term.active or data.rel is None:
        return data.value + data.error * rng.standard_normal(len(data))
    rel = data.rel.copy()
    if term.measured:
        s_star = term.draw(rng)
        rel[data.cell >= 0] = s_star[data.cell[data.cell >= 0]]
    value = data.value + rel * np.abs(data.value) * rng.standard_normal(len(data))
    return value + data.noise * rng.standard_normal(len(data))


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def run_replicas(jobs: list, workers: int, progress=None) -> list[np.ndarray]:
    """``_replicas`` over the jobs, in ``workers`` processes (1: in this process), in order;
    ``progress(done, total)`` after each job (replicas done of all)."""
    total = sum(len(j[6]) for j in jobs)
    out, done = [None] * len(jobs), 0
    if workers <= 1 or len(jobs) <= 1:
        for k, j in enumerate(jobs):
            out[k] = _replicas(j)
            done += len(j[6])
            if progress is not None:
                progress(done, total)
        return out
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(_replicas, j): k for k, j in enumerate(jobs)}
        for fut in as_completed(futures):
            k = futures[fut]
            out[k] = fut.result()
            done += len(jobs[k][6])
            if progress is not None:
                progress(done, total)
    return out


def bootstrap_fit(
    fit: FitResult,
    n: int,
    *,
    seed: int = 0,
    workers: int | None = None,
    fixed_samples: dict | None = None,
    profile: bool = True,
    progress=None,
) -> FitResult:
    """``fit`` with bootstrap errors from ``n`` replicas (``workers`` processes; default: all
    cores). A fit that did not converge is returned unchanged: it has no errors to give.
    ``fixed_samples`` (name -> array) gives a fixed parameter a distribution instead of a value:
    replica i holds it at the i-th value (cycled), so its uncertainty enters every interval.
    ``profile`` (a corrections fit with omega/z free): join each interval with the range along
    the omega/z profile (:mod:`.scaling.profile`), which reaches where the replicas do not.
    ``progress(done, total)``: called as the replicas finish (in chunks)."""
    if n < 2:
        raise AnalysisError(f"bootstrap needs at least 2 replicas, got {n}")
    if not fit.converged or fit.spec is None or fit.data is None:
        why = f"bootstrap of {n} replicas skipped: the fit did not converge ({fit.message})"
        return replace(fit, bootstrap_skipped=why)
    workers = default_workers() if workers is None else max(1, int(workers))
    workers = max(1, min(workers, n // _MIN_PER_WORKER))
    free = np.array([k not in fit.fixed for k in fit.names])
    base = window_mask(fit.data, fit.rate_max, fit.phi_min, fit.phi_max)
    seeds = np.random.SeedSequence(seed).spawn(n)
    # a few chunks per process, so that progress moves; a replica's result does not depend on it
    n_chunks = min(n, workers * (_CHUNKS_PER_WORKER if progress is not None else 1))
    chunks = np.array_split(np.arange(n), n_chunks)
    draws = _fixed_draws(fit, fixed_samples, n)
    starts = [np.asarray(fit.params, float), *fit.rivals]
    jobs = [(fit.spec, starts, free, fit.data, base, fit.x_max, [seeds[i] for i in c],
             {k: v[c] for k, v in draws.items()} or None, fit.term)
            for c in chunks]  # fmt: skip
    theta = np.concatenate(run_replicas(jobs, workers, progress))
    ok = np.all(np.isfinite(theta), axis=1)
    samples = np.array([with_derived(t, fit.names) for t in theta[ok]]).reshape(ok.sum(), -1)
    boot = Bootstrap(n, seed, fit.names + DERIVED, samples, int((~ok).sum()))
    warnings = list(fit.warnings)
    if boot.failed_fraction > 0.1:
        warnings.append(
            f"{boot.n_failed} of {n} bootstrap replicas failed to fit: the intervals describe "
            "only the replicas that did, and are too narrow if the failures are the outliers"
        )
    prof = omega_profile(fit) if profile else None
    more = parameter_profiles(fit, boot) if profile else {}
    out = replace(fit, boot=boot, profile=prof, param_profiles=more, warnings=tuple(warnings))
    out = replace(out, stderr=np.array([out.error(k) for k in fit.names]))
    return _with_bootstrap_message(out, fit)


def _fixed_draws(fit: FitResult, fixed_samples: dict | None, n: int) -> dict:
    """name -> n values (``fixed_samples`` cycled, non-finite ones dropped) for each fixed
    parameter that has a distribution."""
    draws = {}
    for k, vals in (fixed_samples or {}).items():
        vals = np.asarray(vals, float)
        vals = vals[np.isfinite(vals)]
        if k not in fit.fixed or vals.size == 0:
            raise AnalysisError(
                f"fixed_samples: {k!r} must be a fixed parameter with finite samples"
            )
        draws[k] = np.resize(vals, n)
    return draws


def _with_bootstrap_message(out: FitResult, fit: FitResult) -> FitResult:
    """``out`` (``fit`` with its bootstrap) with the message and warning of its correction's
    status by the bootstrap intervals."""
    v = out.omega_z_verdict
    if out.correction_resolved is False and out.resolved_by_errors:  # resolved on a flat valley
        msg = open_profile_message(out.value("omega_z"), out.boot.error("omega_z"), v["text"])
        out = replace(out, message=msg, warnings=out.warnings + (UNRESOLVED_WARNING,))
    elif out.correction_resolved is False:
        msg = unresolved_message(out.value("omega_z"), out.error("omega_z"), "bootstrap")
        if v is not None:
            msg += f"; the omega/z profile: {v['text']}"
        out = replace(out, message=msg, warnings=out.warnings + (UNRESOLVED_WARNING,))
    elif out.correction_determined is False:
        msg = unneeded_message(out.correction_gain, "bootstrap")
        out = replace(out, message=msg, warnings=out.warnings + (UNNEEDED_WARNING,))
    elif out.correction_resolved and fit.correction_resolved is False:
        out = replace(out, message="converged; the correction to scaling is resolved by the "
                      "bootstrap interval though not by the linearised covariance")  # fmt: skip
    return out
