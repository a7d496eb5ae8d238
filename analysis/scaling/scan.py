"""Window-stability scans (Sec. V A, V B; Figs. 4, 6, 7, 9-12) and the drift verdict.

The paper's criterion: a fit is self-consistent only if its parameters stay put, within their
errors, as the window shrinks toward the critical point (rate_max decreasing), and if p and sigma
give the same critical parameters. This module fits every (observable, model, rate_max, x_max) of a
grid and states both verdicts.

Drift test: for each (observable, model, x_max) and parameter, over the converged windows,
z = max_{i<j} |theta_i - theta_j| / sqrt(s_i^2 + s_j^2). The windows are nested, so their estimates
are positively correlated and the true error of a difference is *smaller* than the one used:
the test is conservative, and z > threshold is a genuine drift.
Agreement test: z = |theta_p - theta_sigma| / sqrt(s_p^2 + s_sigma^2) in each window.

The threshold (default 3 sigma) applies to the *largest* z over many windows and parameters; at
2 sigma a stable, correct fit would be called drifting or disagreeing by chance about one time in
four.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from ..errors import AnalysisError
from ..table.load import load_table
from ..table.row_rules import RowRules
from .bootstrap import bootstrap_fit
from .fit import F2_PRIOR, FitOptions, FitResult, fit_scaling
from .result import realisation_status

DEFAULT_X_MAX = (0.15, 0.2, 0.3, 0.4)
DRIFT_PARAMS = ("phi_J", "q", "inv_znu", "beta", "y", "omega_z", "omega_nu")
THRESHOLD_SIGMA = 3.0


def default_rate_max_grid(table: pd.DataFrame, n: int = 5, min_rates: int = 3) -> list[float]:
    """Up to ``n`` rate_max values from the table's rates, largest first, each leaving at least
    ``min_rates`` distinct rates in the window, spaced evenly in log among the candidates."""
    rates = np.unique(table["rate"].to_numpy(float))[::-1]
    cand = rates[: max(1, rates.size - min_rates + 1)]
    if cand.size <= n:
        return [float(r) for r in cand]
    idx = np.unique(np.round(np.linspace(0, cand.size - 1, n)).astype(int))
    return [float(cand[i]) for i in idx]


@dataclass(frozen=True)
class ScanResult:
    """All fits of a scan and the verdicts drawn from them."""

    fits: tuple
    verdict: dict

    def to_frame(self) -> pd.DataFrame:
        """One row per fit: window, chi2_dof, converged and every parameter with its error."""
        rows = []
        for f in self.fits:
            d = f.to_dict()
            d.pop("coefficients")
            rec = d.pop("rows") or {}
            d["left_out_finite_size"] = (rec.get("finite_size") or {}).get("n")
            d["left_out_unconverged"] = (rec.get("unconverged") or {}).get("n")
            for k in ("without_realisation", "systematic", "multimodal"):
                d[k] = json.dumps(d[k], allow_nan=False) if d[k] else ""
            d["warnings"] = "; ".join(d["warnings"])
            d["fixed"] = ",".join(d["fixed"])
            rows.append(d)
        return pd.DataFrame(rows)

    def to_json_list(self) -> list[dict]:
        return [f.to_dict() for f in self.fits]


def _value_err(f: FitResult, name: str):
    """Value and reported error (bootstrap half width if the fit was bootstrapped)."""
    return f.value(name), f.error(name)


def _errors_kind(fits) -> str:
    kinds = sorted({getattr(f, "errors", "covariance") for f in fits})
    return "+".join(kinds) if kinds else "none"


def errors_statement(fits) -> str:
    """Which errors a verdict rests on: their kind and the realisation term's status."""
    fits = [f for f in fits if f.converged]
    terms = sorted({realisation_status(f.rows) for f in fits})
    return f"{_errors_kind(fits)} errors, realisation term {'/'.join(terms) or 'off'}"


def drift_verdict(fits, threshold: float = THRESHOLD_SIGMA) -> list[dict]:
    """Per (observable, model, x_max, parameter): 'stable', 'drifts' or 'undetermined'."""
    out = []
    groups: dict = {}
    for f in fits:
        groups.setdefault((f.observable, f.model, f.x_max), []).append(f)
    for (obs, model, xm), fs in groups.items():
        fs = sorted((f for f in fs if f.converged), key=lambda f: -(f.rate_max or np.inf))
        for name in DRIFT_PARAMS:
            ve = [(f.rate_max, *_value_err(f, name)) for f in fs]
            ve = [t for t in ve if np.isfinite(t[1]) and np.isfinite(t[2]) and t[2] > 0]
            entry = {"observable": obs, "model": model, "x_max": xm, "parameter": name,
                     "n_windows": len(ve), "error_kind": _errors_kind(fs)}  # fmt: skip
            if name.startswith("omega") and model != "corrections":
                continue
            if len(ve) < 2:
                entry.update(verdict="undetermined", max_z=None, trend=None)
                out.append(entry)
                continue
            v = np.array([t[1] for t in ve])
            e = np.array([t[2] for t in ve])
            z = np.abs(v[:, None] - v[None, :]) / np.hypot(e[:, None], e[None, :])
            i, j = sorted(np.unravel_index(int(np.argmax(z)), z.shape))
            zmax = float(z[i, j])
            delta = v[-1] - v[0]  # smallest rate_max minus largest
            trend = "increases" if delta > 0 else "decreases"
            entry.update(
                verdict="drifts" if zmax > threshold else "stable",
                max_z=zmax,
                trend=f"{trend} as rate_max decreases ({v[0]:.5g} -> {v[-1]:.5g})",
                worst_pair=(
                    f"{v[i]:.4g} +- {e[i]:.2g} at rate_max {ve[i][0]:g} against "
                    f"{v[j]:.4g} +- {e[j]:.2g} at {ve[j][0]:g}"
                ),  # fmt: skip
                values=[float(x) for x in v],
                errors=[float(x) for x in e],
                rate_max=[t[0] for t in ve],
            )
            out.append(entry)
    return out


def agreement_verdict(fits, threshold: float = THRESHOLD_SIGMA) -> list[dict]:
    """Per (model, parameter): do p and sigma agree within ``threshold`` sigma in every window?"""
    by = {(f.observable, f.model, f.rate_max, f.x_max): f for f in fits if f.converged}
    models = sorted({f.model for f in fits})
    out = []
    for model in models:
        for name in ("phi_J", "q", "inv_znu", "beta", "y", "omega_z"):
            zs, bad = [], []
            for (obs, m, rm, xm), fp in by.items():
                if obs != "p" or m != model or ("sigma", m, rm, xm) not in by:
                    continue
                vp, ep = _value_err(fp, name)
                vs, es = _value_err(by[("sigma", m, rm, xm)], name)
                if not all(np.isfinite([vp, ep, vs, es])):
                    continue
                z = abs(vp - vs) / np.hypot(ep, es)
                zs.append(z)
                if z > threshold:
                    bad.append({"rate_max": rm, "x_max": xm, "z": float(z)})
            if not zs:
                continue
            out.append({
                "model": model, "parameter": name, "n_windows": len(zs),
                "verdict": "agree" if not bad else "disagree", "max_z": float(max(zs)),
                "disagreeing_windows": bad,
            })  # fmt: skip
    return out


def summarize(
    drift: list[dict], agree: list[dict], threshold: float, errors: str = ""
) -> list[str]:
    """Plain sentences: per model and observable, which parameters drift; p vs sigma.
    ``errors``: :func:`errors_statement` of the fits, quoted in the first line."""
    lines = []
    used = [d for d in drift if d.get("rate_max")]
    if used:
        rms = sorted({r for d in used for r in d["rate_max"]}, reverse=True)
        xms = sorted({d["x_max"] for d in used if d["x_max"] is not None})
        lines.append(
            f"verdicts rest on the converged windows rate_max = {', '.join(f'{r:g}' for r in rms)}"
            f" and x_max = {', '.join(f'{x:g}' for x in xms)}, with "
            + (errors or f"{'/'.join(sorted({d['error_kind'] for d in used}))} errors")
        )
    keyset = sorted({(d["model"], d["observable"]) for d in drift})
    for model, obs in keyset:
        rows = [d for d in drift if d["model"] == model and d["observable"] == obs]
        drifting = sorted({d["parameter"] for d in rows if d["verdict"] == "drifts"})
        core = [p for p in ("phi_J", "q", "inv_znu") if p in drifting]
        if drifting:
            worst = max((d for d in rows if d["verdict"] == "drifts"), key=lambda d: d["max_z"])
            lines.append(
                f"{model} fit of {obs}: NOT self-consistent: {', '.join(drifting)} drift beyond "
                f"{threshold:g} sigma as the window shrinks (worst: {worst['parameter']} at "
                f"x_max={worst['x_max']}, {worst['max_z']:.1f} sigma: {worst['worst_pair']}; "
                f"it {worst['trend']})"
                + ("" if core else "; phi_J, q, 1/z nu themselves are stable")
            )
        elif any(d["verdict"] == "stable" for d in rows):
            lines.append(
                f"{model} fit of {obs}: stable: no parameter moves beyond {threshold:g} sigma "
                "as the window shrinks"
            )
        else:
            lines.append(f"{model} fit of {obs}: undetermined (fewer than two converged windows)")
    for model in sorted({a["model"] for a in agree}):
        rows = [a for a in agree if a["model"] == model]
        dis = [a["parameter"] for a in rows if a["verdict"] == "disagree"]
        lines.append(
            f"{model}: p and sigma "
            + (f"disagree on {', '.join(dis)} in some windows" if dis else
               f"agree within {threshold:g} sigma on every compared parameter and window")
        )  # fmt: skip
    return lines


def _window_fits(table, obs, models, kw, order, order2, fixed, f2_prior) -> list[FitResult]:
    """The fits of one window: the leading fit once, the others started from it."""
    single = len(models) == 1
    lead_order = order if single and models[0] in ("leading", "log") else None
    lead = fit_scaling(table, obs, "leading", order=lead_order, **kw)
    lead_fixed = {k: v for k, v in (fixed or {}).items() if k in ("q", "inv_znu")}
    lead_log = (
        fit_scaling(table, obs, "leading", order=lead_order, fixed=lead_fixed, **kw)
        if lead_fixed and "log" in models else lead
    )  # fmt: skip
    out = []
    for m in models:
        if m == "leading":
            out.append(lead)
            continue
        out.append(
            fit_scaling(
                table, obs, m, leading=lead_log if m == "log" else lead,
                fixed=fixed if m == "log" else None, order=order if single else None,
                order2=order2 if single else None, f2_prior=f2_prior, **kw,
            )
        )  # fmt: skip
    return out


def scan(
    table,
    *,
    observables=("p", "sigma"),
    models=("leading", "corrections"),
    rate_max=None,
    x_max=DEFAULT_X_MAX,
    phi_min=None,
    phi_max=None,
    order=None,
    order2=None,
    drop_invalid=False,
    threshold: float = THRESHOLD_SIGMA,
    fixed: dict | None = None,
    bootstrap: int = 0,
    seed: int = 0,
    workers: int | None = None,
    f2_prior: float | None = F2_PRIOR,
    rows: RowRules | None = None,
    progress=None,
    options: FitOptions | None = None,
) -> ScanResult:
    """Fit every (observable, model, rate_max, x_max) and state drift and agreement verdicts.

    ``rate_max`` defaults to :func:`default_rate_max_grid`. The corrections and log fits of a window
    start from the leading fit of the same window (Sec. V B, App. B), computed once and shared.
    ``order``/``order2`` apply to the model they name only when a single model is scanned.
    ``bootstrap`` > 0 gives every fit bootstrap errors (seed ``seed`` + the fit's index), so the
    drift and agreement verdicts rest on them (and say which errors they used, with the
    realisation term's status). ``f2_prior``, ``rows``: as for :func:`.scaling.fit.fit_scaling`.
    ``progress(done, total, label)``: after each window's fits and each fit's bootstrap. These and
    ``bootstrap``, ``seed``, ``workers`` are :class:`.scaling.fit.FitOptions`, also given as one
    object (``options``, which then replaces them).
    """
    bootstrap, seed, workers, f2_prior, rows, progress = FitOptions.resolve(
        options, bootstrap, seed, workers, f2_prior, rows, progress)  # fmt: skip
    table = load_table(table)
    for m in models:
        if m not in ("leading", "corrections", "log"):
            raise AnalysisError(f"unknown model {m!r}")
    rms = default_rate_max_grid(table) if rate_max is None else [float(r) for r in rate_max]
    xms = [None if x is None else float(x) for x in x_max]
    if not rms or not xms:
        raise AnalysisError("scan needs at least one rate_max and one x_max")
    windows = [(obs, xm, rm) for obs in observables for xm in xms
               for rm in sorted(rms, reverse=True)]  # fmt: skip
    fits = []
    for k, (obs, xm, rm) in enumerate(windows):
        kw = dict(rate_max=rm, x_max=xm, phi_min=phi_min, phi_max=phi_max,
                  drop_invalid=drop_invalid, rows=rows)  # fmt: skip
        fits += _window_fits(table, obs, models, kw, order, order2, fixed, f2_prior)
        if progress is not None:
            progress(k + 1, len(windows), "scan windows")
    if bootstrap:
        fits = [_bootstrapped(f, bootstrap, seed + i, workers, progress, i, len(fits))
                for i, f in enumerate(fits)]  # fmt: skip
    return ScanResult(tuple(fits), verdicts(fits, threshold))


def verdicts(fits, threshold: float = THRESHOLD_SIGMA) -> dict:
    """The one drift verdict and the p/sigma agreement of a set of fits, with the errors they
    rest on named (:func:`errors_statement`)."""
    drift = drift_verdict(fits, threshold)
    agree = agreement_verdict(fits, threshold)
    errors = errors_statement(fits)
    return {"threshold_sigma": threshold, "errors": errors,
            "summary": summarize(drift, agree, threshold, errors), "drift": drift,
            "agreement": agree}  # fmt: skip


def _bootstrapped(f: FitResult, n, seed, workers, progress, i, total) -> FitResult:
    """A scan fit (and its twin without the realisation term) with bootstrap errors."""
    out = bootstrap_fit(f, n, seed=seed, workers=workers)
    if f.without is not None:
        out = replace(out, without=bootstrap_fit(f.without, n, seed=seed, workers=workers))
    if progress is not None:
        progress(i + 1, total, "scan bootstraps")
    return out
