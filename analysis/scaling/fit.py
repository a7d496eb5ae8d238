"""Weighted Levenberg-Marquardt fits of p or sigma to the scaling forms (Sec. V A, V B, App. B).

The residuals are (O_model - O)/dO over the selected rows (:mod:`.lsq`), with the iterated
selection of note [39] (:mod:`.scaling.selection`); the result and its status fields are described in
:mod:`.scaling.result`, resampling errors in :mod:`.scaling.bootstrap`.

Rows: every fit applies the row rules of :mod:`.table.row_rules`; where the realisation term is active the
result also carries the same fit without it (``FitResult.without``), both intervals quotable.

Starting values: for the leading form a grid over (phi_J, 1/z nu) on which ln O = q ln rate + P(x)
is *linear* in (q, a_n) and solved exactly; the best few distinct grid points start LM fits
(multistart). The corrections form starts from the leading fit of the same window, with several
omega/z; the log form starts from the leading fit with c1 = c2 = 0, as App. B does.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .. import lsq
from ..errors import AnalysisError
from ..table.load import ObservableData, load_table, observable_data
from ..table.realisations import RealisationTerm
from ..table.row_rules import RowRules, obs_window, under_size_rule
from .bootstrap import bootstrap_fit
from .borrowed_omega import borrowed_omega_z, omega_z_samples, with_borrowed_errors
from .models import make_model
from .options import F2_PRIOR, FitOptions
from .profile import lower_minimum, omega_profile
from .result import (
    MIN_RATES,
    P_ACCEPT,
    RESOLVED_SIGMA,
    FitResult,
    rows_warnings,
    unneeded_message,
    unresolved_message,
)
from .selection import Trial, fit_with_selection, select, trial_rank, window_mask

__all__ = ["FitOptions", "FitResult", "fit_scaling", "grid_starts", "select", "window_mask"]

_OMEGA_STARTS = (0.25, 0.5, 1.0)
RIVAL_LN_OMEGA = 0.2  #: minima further apart than this in ln omega/z are distinct (see _rivals)
_CORE = ("phi_J", "q", "inv_znu")


# ----------------------------------------------------------------------------- starting values


def _linear_log_fit(phi, ln_r, lnO, w, phi_J, s, order, q_fixed=None):
    """Exact weighted LS of ln O - q ln r = sum a_n x^n for (q, a) at fixed phi_J, 1/z nu."""
    x = (phi - phi_J) * np.exp(-s * ln_r)
    cols = [x**k for k in range(order + 1)]
    rhs = lnO.copy()
    if q_fixed is None:
        cols = [ln_r] + cols
    else:
        rhs = rhs - q_fixed * ln_r
    coef, chi2 = lsq.linear_fit(np.column_stack(cols), rhs, w)
    q = coef[0] if q_fixed is None else q_fixed
    a = coef[1:] if q_fixed is None else coef
    return q, a, chi2


def grid_starts(data, ln_r, base, x_max, order, n_starts, fixed) -> list[np.ndarray]:
    """Best distinct grid points (phi_J, 1/z nu) with (q, a) solved linearly, Eq. (11)/(35)."""
    if base.sum() < order + 5:
        return []
    phi_b = data.phi[base]
    pj_grid = (
        np.array([fixed["phi_J"]]) if "phi_J" in fixed
        else np.linspace(phi_b.min(), phi_b.max(), 41)
    )  # fmt: skip
    s_grid = np.array([fixed["inv_znu"]]) if "inv_znu" in fixed else np.linspace(0.15, 0.8, 14)
    lnO, w = np.log(data.value), data.value / data.error
    n_par = order + 4 - sum(k in fixed for k in ("phi_J", "q", "inv_znu"))
    rows = []
    for i, pj in enumerate(pj_grid):
        for j, s in enumerate(s_grid):
            sel = select(data.phi, data.rate, base, pj, s, x_max)
            n = int(sel.sum())
            if n < n_par + 2:
                continue
            q, a, chi2 = _linear_log_fit(
                data.phi[sel], ln_r[sel], lnO[sel], w[sel], pj, s, order, fixed.get("q")
            )
            rows.append((chi2 / (n - n_par), n, i, j, np.concatenate([[pj, q, s], a])))
    if not rows:
        return []
    n_best = max(r[1] for r in rows)
    rows = sorted((r for r in rows if r[1] >= 0.5 * n_best), key=lambda r: r[0])
    chosen: list = []
    for r in rows:
        if all(abs(r[2] - c[2]) > 2 or abs(r[3] - c[3]) > 1 for c in chosen):
            chosen.append(r)
        if len(chosen) >= n_starts:
            break
    return [c[4] for c in chosen]


def _corrections_starts(model, lead: FitResult, data, ln_r, start) -> list[np.ndarray]:
    """From the leading fit: a_n refitted linearly at order1, b_0 by linear LS, b_n = 0."""
    phi_J, q, s = lead.value("phi_J"), lead.value("q"), lead.value("inv_znu")
    same = lead.selected.size == len(data)  # a leading fit of other rows: start from all
    sel = (
        lead.selected
        if same and lead.selected.sum() > model.order1 + 2
        else np.ones(len(data), bool)
    )
    phi, lr, O, err = data.phi[sel], ln_r[sel], data.value[sel], data.error[sel]
    _, a, _ = _linear_log_fit(phi, lr, np.log(O), O / err, phi_J, s, model.order1, q_fixed=q)
    x = (phi - phi_J) * np.exp(-s * lr)
    F1 = np.exp(q * lr + np.polynomial.polynomial.polyval(x, a))
    out = []
    omegas = (start["omega_z"],) if "omega_z" in start else _OMEGA_STARTS
    for w0 in omegas:
        g = np.exp((q + w0) * lr) / err
        b0 = float(np.sum(g * (O - F1) / err) / np.sum(g * g))
        if abs(b0) < 1e-3 * np.exp(a[0]):
            b0 = 1e-3 * np.exp(a[0])
        theta = np.concatenate([[phi_J, q, s, w0], a, [b0], np.zeros(model.order2)])
        out.append(theta)
    return out


# ----------------------------------------------------------------------------- public


def _check_args(observable, rate_max, x_max, phi_min, phi_max, n_starts, bootstrap):
    if observable not in ("p", "sigma"):
        raise AnalysisError(f"scaling fits take observable 'p' or 'sigma', got {observable!r}")
    for name, v in (("rate_max", rate_max), ("x_max", x_max)):
        if v is not None and not (np.isfinite(v) and v > 0):
            raise AnalysisError(f"{name} must be a finite number > 0 (or None), got {v}")
    if phi_min is not None and phi_max is not None and phi_min >= phi_max:
        raise AnalysisError(f"phi_min ({phi_min}) must be < phi_max ({phi_max})")
    if n_starts < 1:
        raise AnalysisError(f"n_starts must be >= 1, got {n_starts}")
    if bootstrap and bootstrap < 2:
        raise AnalysisError(f"bootstrap must be 0 (off) or >= 2 replicas, got {bootstrap}")


def _known(mdl, values: dict | None) -> dict:
    for k in values or {}:
        if k not in mdl.names:
            raise AnalysisError(f"unknown parameter {k!r} for model {mdl.key}; known: {mdl.names}")
    return dict(values or {})


def fit_scaling(
    table,
    observable: str = "p",
    model: str = "leading",
    *,
    rate_max: float | None = None,
    x_max: float | None = None,
    phi_min: float | None = None,
    phi_max: float | None = None,
    order: int | None = None,
    order2: int | None = None,
    start: dict | None = None,
    fixed: dict | None = None,
    n_starts: int = 3,
    drop_invalid: bool = False,
    max_selection_iter: int = 20,
    leading: FitResult | None = None,
    bootstrap: int = 0,
    seed: int = 0,
    workers: int | None = None,
    omega_z_from: FitResult | None = None,
    f2_prior: float | None = F2_PRIOR,
    rows: RowRules | None = None,
    progress=None,
    options: FitOptions | None = None,
) -> FitResult:
    """Fit ``observable`` (p or sigma) to Eq. (11)/(35), (18)/(36) or (47) in one data window.

    ``rate_max`` (1/tau_e), ``x_max`` and ``phi_min/phi_max`` define the window; ``start`` gives
    starting values by parameter name (partial allowed: phi_J, q, inv_znu, omega_z, ...) and
    ``fixed`` holds parameters at given values (e.g. q and inv_znu of a theory, App. B).
    ``leading`` may pass an existing leading fit of the same window to start the corrections fit.
    ``bootstrap``, ``seed``, ``workers``, ``f2_prior``, ``rows``, ``progress``: :class:`FitOptions`,
    also given as one object (``options``, which then replaces them).
    ``omega_z_from`` (corrections form): a converged corrections fit of a broader window whose
    omega/z this fit holds, with its distribution: each bootstrap replica takes one of that fit's
    bootstrap values of omega/z (or a Gaussian draw from its covariance error), so that the
    uncertainty of omega/z enters every interval (:func:`omega_z_note` says so on the result).
    Invalid input raises :class:`AnalysisError`; numerical failure gives ``converged=False``.
    """
    bootstrap, seed, workers, f2_prior, rows, progress = FitOptions.resolve(
        options, bootstrap, seed, workers, f2_prior, rows, progress)  # fmt: skip
    table = load_table(table)
    _check_args(observable, rate_max, x_max, phi_min, phi_max, n_starts, bootstrap)
    rules = _same_rows_as(leading, RowRules() if rows is None else rows)
    window = dict(rate_max=rate_max, x_max=x_max, phi_min=phi_min, phi_max=phi_max)
    spec = _spec(model, order, order2, f2_prior, start, fixed, omega_z_from, observable=observable,
                 window=window, leading=leading, n_starts=n_starts, drop_invalid=drop_invalid,
                 max_iter=max_selection_iter)  # fmt: skip
    table, unconverged = rules.converged(table, obs_window(table, window))
    term = rules.term(table, observable)
    res, kept, size = under_size_rule(table, rules.size, obs_window(table, window),
                                      lambda rows: _point_fit(rows, term, spec), observable)  # fmt: skip
    boot = dict(n=bootstrap, seed=seed, workers=workers, progress=progress)
    out = _finish(res, boot, omega_z_from, "bootstrap")
    if term.active and res.converged and rules.twin:  # the same rows, the runs' own errors alone
        twin = _point_fit(kept, RealisationTerm(observable, (), None, "off"), spec)
        out = replace(out, without=_finish(twin, boot, omega_z_from, "bootstrap without the "
                                           "realisation term"))  # fmt: skip
    return _with_rows(out, {"unconverged": unconverged, "finite_size": size}, term)


def _same_rows_as(leading: FitResult | None, rules: RowRules) -> RowRules:
    """The rules with the finite-size cut of ``leading`` (its A and 1/z), so that a corrections
    or log fit started from a leading fit compares with it on the same rows."""
    size = (leading.rows or {}).get("finite_size") if leading is not None else None
    if not size or not size.get("active") or rules.size.inv_z is not None:
        return rules
    return replace(rules, size=replace(rules.size, inv_z=size["inv_z"], A=size["A"]))


def _spec(model, order, order2, f2_prior, start, fixed, omega_z_from, **kw) -> dict:
    """What every fit of fit_scaling's rows shares: the model, starts, held parameters (omega/z
    taken from ``omega_z_from``), window and options."""
    mdl = _model(model, order, order2, f2_prior, kw["window"]["x_max"])
    start, fixed = _known(mdl, start), _known(mdl, fixed)
    if omega_z_from is not None:
        fixed = {**fixed, "omega_z": borrowed_omega_z(mdl, omega_z_from, fixed)}
    return dict(mdl=mdl, start=start, fixed=fixed, order=order, omega_z_from=omega_z_from, **kw)


def _with_rows(out: FitResult, record: dict, term) -> FitResult:
    """``out`` with its rows record (the realisation term over the rows it selected) and the
    warnings the record calls for."""
    used = out.data.take(out.selected) if out.selected.any() else out.data
    record = {**record, "realisation": term.describe(used)}
    return replace(out, rows=record, warnings=out.warnings + rows_warnings(record, out))


def _point_fit(table, term, spec) -> FitResult:
    """The fit of these rows with the realisation term ``term`` (no bootstrap)."""
    mdl, obs = spec["mdl"], spec["observable"]
    data = _observable_data(table, obs, mdl, spec["drop_invalid"])
    if term.active:
        data = term.apply(data)
    free = np.array([n not in spec["fixed"] for n in mdl.names])
    ctx = dict(mdl=mdl, observable=obs, free=free, fixed=spec["fixed"], window=spec["window"],
               data=data)  # fmt: skip
    lead_kw = dict(table=table, n_starts=spec["n_starts"], drop_invalid=spec["drop_invalid"],
                   order=spec["order"], rows=RowRules.fixed(term))  # fmt: skip
    res = _best_fit(ctx, spec["start"], spec["leading"], lead_kw, spec["max_iter"])
    if isinstance(res, str):
        return replace(_failed(res, **ctx), term=term)
    if spec["omega_z_from"] is not None:
        res = with_borrowed_errors(res, mdl, spec["omega_z_from"])
    return replace(res, term=term)


def _finish(res: FitResult, boot: dict, omega_z_from, label: str) -> FitResult:
    """``res`` with its bootstrap, if one is asked for (a fit that did not converge says it was
    skipped and why)."""
    n = boot["n"]
    if not n:
        return res
    prog = None if boot["progress"] is None else (lambda d, t: boot["progress"](d, t, label))
    fixed = None
    if omega_z_from is not None and res.converged:
        fixed = {"omega_z": omega_z_samples(omega_z_from, n, boot["seed"])}
    return bootstrap_fit(res, n, seed=boot["seed"], workers=boot["workers"],
                         fixed_samples=fixed, progress=prog)  # fmt: skip


def _model(model: str, order, order2, f2_prior, x_max):
    """The model object of ``model``, with the f2 prior (corrections form) if ``f2_prior``."""
    if f2_prior is not None and not (np.isfinite(f2_prior) and f2_prior >= 0):
        raise AnalysisError(
            f"f2_prior must be a finite width >= 0 (0 or None: off), got {f2_prior}"
        )
    mdl = make_model(model, order=order, order2=order2)
    if f2_prior and mdl.key == "corrections":
        mdl = replace(mdl, prior_width=float(f2_prior), prior_x=float(x_max or 1.0))
    return mdl


def _observable_data(table, observable: str, mdl, drop_invalid: bool):
    if len(table) == 0:  # every row left out by the row rules: a fit with no points, not a crash
        empty = np.zeros(0)
        return ObservableData(observable, empty, empty, empty, empty, 0, empty)
    data = observable_data(table, observable, drop_invalid=drop_invalid)
    if mdl.key == "log" and np.any(data.rate >= 1):
        raise AnalysisError("the log form Eq. (47) needs rate < 1 (|ln rate| > 0)")
    return data


def _best_fit(ctx: dict, start, leading, lead_kw, max_iter) -> FitResult | str:
    """The best fit of the window (``ctx``: what :func:`_result` takes) with its rivals and, for
    the corrections form, the leading fit of the same window; or a string saying why none."""
    mdl, data, free, fixed, window = (ctx[k] for k in ("mdl", "data", "free", "fixed", "window"))
    ln_r = np.log(data.rate)
    base = window_mask(data, window["rate_max"], window["phi_min"], window["phi_max"])
    if base.sum() <= free.sum():
        return (
            f"too few points in the window: {int(base.sum())} for {int(free.sum())} free parameters"
        )
    if mdl.key != "leading" and leading is None:
        leading = _leading_of(mdl, data, start, fixed, window, lead_kw)
    starts = _starts(mdl, data, ln_r, base, start, fixed, lead_kw["n_starts"], leading, window)
    if isinstance(starts, str):
        return starts
    best, trials = _best_trial(starts, mdl, fixed, free, data, ln_r, base, window["x_max"],
                               max_iter)  # fmt: skip
    res = replace(_result(best, **ctx), rivals=_rivals(mdl, best, trials))
    if mdl.key == "corrections" and res.converged and "omega_z" not in fixed:
        res = _at_profile_minimum(res, best, ctx, trials, base, max_iter)
    if mdl.key == "corrections" and leading.converged:
        res = replace(res, leading=leading)  # joined into bootstrap intervals where unresolved
        if res.converged and res.correction_resolved and res.correction_needed is False:
            res = replace(res, message=unneeded_message(res.correction_gain, "covariance"))
    return res


#: a profile minimum this far (chi2) below the start search's best starts the fit again there
PROFILE_RESTART = 0.01


def _at_profile_minimum(res: FitResult, best, ctx: dict, trials, base, max_iter) -> FitResult:
    """The fit started again from the minimum of its own omega/z profile where the walk found
    chi2 lower than the start search did (issue 39: the N = 1024 corrections fit of p at 1e-3
    quoted omega/z 4.65 while its profile, 0.7 lower in chi2, was determined in [0.004, 0.42]);
    the fit unchanged where it is its profile's minimum or the restart does no better."""
    theta = lower_minimum(omega_profile(res), PROFILE_RESTART)
    if theta is None:
        return res
    mdl, data, free = ctx["mdl"], ctx["data"], ctx["free"]
    t = fit_with_selection(mdl, theta, free, data, np.log(data.rate), base, ctx["window"]["x_max"],
                           max_iter)  # fmt: skip
    if trial_rank(t, free) >= trial_rank(best, free):
        return res
    note = (f"started again from its omega/z profile's minimum (omega/z {best.theta[mdl.names.index('omega_z')]:.3g} -> "
            f"{t.theta[mdl.names.index('omega_z')]:.3g}, chi2 {best.chi2:.4g} -> {t.chi2:.4g}): the "
            "start search had missed that part of the valley")  # fmt: skip
    out = replace(_result(t, **ctx), rivals=_rivals(mdl, t, [*trials, best]))
    return replace(out, warnings=out.warnings + (note,))


def _best_trial(starts, mdl, fixed, free, data, ln_r, base, x_max, max_iter):
    """The iterated fit from every start: the best (:func:`trial_rank`) and all of them."""
    trials = []
    for th in starts:
        th = np.array(th, float)
        for k, v in fixed.items():
            th[mdl.names.index(k)] = v
        trials.append(fit_with_selection(mdl, th, free, data, ln_r, base, x_max, max_iter))
    return min(trials, key=lambda t: trial_rank(t, free)), trials


def _rivals(mdl, best: Trial, trials) -> tuple:
    """End points of the converged, settled trials at another minimum than ``best``: an omega/z
    more than ``RIVAL_LN_OMEGA`` away in ln omega/z (corrections form with omega/z free).

    Where the correction is weak the start search ends in separate minima along omega/z (the
    selection |x| <= x_max moves with 1/z nu, so each has its own points), of nearly equal
    chi2_dof, and noise decides which wins. Replicas warm-started at the winner alone stay in its
    valley. 19 of 100 synthetic weak/narrow tables (coverage.py) have rivals (e.g. table 16:
    omega/z 0.46 with q = -0.06 and a rival at omega/z ~ 0, whose replicas now span q [-0.06,
    0.43], truth 0.42); with them the weak/narrow coverage went from 0.60-0.73 (q 0.596) to
    0.68-0.75. A replica starts from each rival as well and keeps its best, as the whole
    estimator would. Where LM slides from every start into one minimum there are no rivals
    (starts first fitted with omega/z held, then released, slid back to it as well): the
    wrong-branch fits that :attr:`.scaling.result.FitResult.correction_needed` flags."""
    if mdl.key != "corrections" or not best.ok:
        return ()
    iw = mdl.names.index("omega_z")
    kept = [best.theta]
    for t in trials:
        if not (t.ok and t.settled and np.all(np.isfinite(t.theta)) and t.theta[iw] > 0):
            continue
        if all(abs(np.log(t.theta[iw] / k[iw])) > RIVAL_LN_OMEGA for k in kept if k[iw] > 0):
            kept.append(t.theta.copy())
    return tuple(kept[1:])


def _failed(msg, *, mdl, observable, free, fixed, window, data) -> FitResult:
    nan = np.full(len(mdl.names), np.nan)
    return FitResult(
        observable, mdl.key, mdl.names, nan, nan, np.full((nan.size,) * 2, np.nan), np.nan,
        0, int(free.sum()), False, msg, (msg,), tuple(fixed), **window,
        n_dropped=data.n_dropped, selected=np.zeros(len(data), bool), data=data, spec=mdl,
    )  # fmt: skip


def _leading_starts(mdl, data, ln_r, base, start, fixed, n_starts, x_max):
    names = mdl.names
    if set(names) <= set(start) | set(fixed):
        return [np.array([start.get(n, fixed.get(n)) for n in names], float)]
    hints = {k: v for k, v in {**start, **fixed}.items() if k in _CORE}
    if {"phi_J", "inv_znu"} <= set(hints):
        q, a, _ = _linear_log_fit(
            data.phi[base], ln_r[base], np.log(data.value[base]),
            data.value[base] / data.error[base], hints["phi_J"], hints["inv_znu"],
            mdl.order, hints.get("q"),
        )  # fmt: skip
        th = np.concatenate([[hints["phi_J"], q, hints["inv_znu"]], a])
        for k, v in start.items():
            th[names.index(k)] = v
        return [th]
    out = grid_starts(data, ln_r, base, x_max, mdl.order, n_starts, hints)
    return out or "no grid point has enough data for a start"


def _leading_of(mdl, data, start, fixed, window, lead_kw) -> FitResult:
    """The leading fit of the same window (and rows) that starts a corrections or log fit."""
    return fit_scaling(
        lead_kw["table"], data.observable, "leading", **window,
        start={k: v for k, v in start.items() if k in _CORE},
        fixed={k: v for k, v in fixed.items() if k in _CORE},
        n_starts=lead_kw["n_starts"], drop_invalid=lead_kw["drop_invalid"],
        order=(lead_kw["order"] if mdl.key == "log" else None), rows=lead_kw["rows"],
    )  # fmt: skip


def _starts(mdl, data, ln_r, base, start, fixed, n_starts, leading, window):
    """Starting vectors, or a string saying why there are none."""
    if mdl.key == "leading":
        return _leading_starts(mdl, data, ln_r, base, start, fixed, n_starts, window["x_max"])
    if not np.all(np.isfinite(leading.params)):
        return f"the leading fit used as a start failed: {leading.message}"
    if mdl.key == "corrections":
        try:
            out = _corrections_starts(mdl, leading, data, ln_r, start)
        except (
            np.linalg.LinAlgError
        ) as e:  # the linear refit of f1 (a window of the N = 4096 table)
            return f"no start for the corrections form from the leading fit (its linear refit: {e})"
    else:
        lp = leading.as_dict()
        a = [lp.get(f"a{k}", 0.0) for k in range(mdl.order + 1)]
        out = [np.concatenate([[lp["phi_J"], lp["q"], lp["inv_znu"], 0.0, 0.0], a])]
    for th in out:
        for k, v in start.items():
            th[mdl.names.index(k)] = v
    return out


def _status(t: Trial, names, free) -> tuple[bool, str, list[str]]:
    """converged, the message and the warnings of the best trial (see :mod:`.scaling.result`)."""
    th, ok, msg, warnings = t.theta, t.ok, t.message, []
    if ok and t.boundary < 0:
        ok = False  # the iteration never reproduced a selection: no minimum of one data set
    elif ok and not t.stable:
        warnings.append(t.message)
        msg = "converged" + (" (selection stable up to boundary points)" if t.settled else "")
        if not t.settled:
            warnings.append(
                "the selection cycles and moves the critical parameters by more than 1 sigma: "
                "the fit is not acceptable in this window"
            )
    if ok and not np.all(np.isfinite(np.diag(t.cov)[free])):
        ok, msg = False, "covariance not finite"
    if ok and th[2] <= 0:
        warnings.append(f"unphysical 1/z nu = {th[2]:.3g} <= 0: the fit is not acceptable")
    if ok and "omega_z" in names:
        w, e = th[3], float(np.sqrt(abs(t.cov[3, 3])))
        if not (w > RESOLVED_SIGMA * e):
            msg = unresolved_message(w, e, "covariance")
    return ok, msg, warnings


def _result(t: Trial, *, mdl, observable, free, fixed, window, data) -> FitResult:
    ok, msg, warnings = _status(t, mdl.names, free)
    th = t.theta
    res = FitResult(
        observable, mdl.key, mdl.names, th, np.sqrt(np.abs(np.diag(t.cov))), t.cov, t.chi2,
        int(t.sel.sum()), int(free.sum()), ok, msg, (), tuple(fixed), **window,
        selection_stable=t.stable, selection_settled=t.settled, selection_iterations=t.iterations,
        n_dropped=data.n_dropped, selected=t.sel, data=data, spec=mdl,
    )  # fmt: skip
    if ok and res.chi2_pvalue < P_ACCEPT:
        warnings.append(
            f"chi2_dof = {res.chi2_dof:.2f} (p-value {res.chi2_pvalue:.1e}): the form does not "
            "describe the data in this window (or the errors are underestimated)"
        )
    if ok and res.n_rates < MIN_RATES and not {"q", "inv_znu"} <= set(fixed):
        warnings.append(
            f"the fitted points hold {res.n_rates} rate(s): with q and 1/z nu free a fit needs "
            f">= {MIN_RATES} (f1 absorbs what the exponents should say); not acceptable"
        )
    if ok and not (data.phi.min() <= th[0] <= data.phi.max()):
        warnings.append(f"phi_J = {th[0]:.5f} lies outside the phi range of the data")
    if data.n_dropped:
        warnings.append(f"{data.n_dropped} invalid row(s) dropped from the table")
    if not ok and msg not in warnings:
        warnings.append(msg)
    object.__setattr__(res, "warnings", tuple(warnings))
    return res
