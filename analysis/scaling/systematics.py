"""The systematic interval: how far a fit's parameters move over a small fixed set of analysis
choices, quoted beside the statistical interval (issue 27).

The choices (:data:`X_MAX_CHOICES`, :data:`PHI_SCALES`, :data:`ORDER_STEPS`): |x| <= x_max with
x_max in {0.3, 0.4, 0.5}; the phi window's offsets around the fit's phi_J scaled by 0.75, 1 and
1.5 (a fit without a phi window: all phi, and the paper's offsets, 0.00535 below and 0.00265
above, scaled by 1 and 1.5); the order of f1 one below and one above the fit's. By default each
choice is varied alone from the fit's own ("one at a time": 7 fits with the fit itself); with
``full`` every combination (27). Each variant is the same observable, form, rate_max, held
parameters and row rules, with covariance errors.

The systematic interval of a parameter is [min, max] of its value over the fit and the variants
that are *acceptable* (:attr:`.scaling.result.FitResult.acceptable`: the data reject the others); the
variants that are not are listed, with why. On the shipped N = 1024 table the phi window and the
order moved phi_J over 0.8415-0.8431 and beta over 3.2-5.1 at rate_max 3e-5 (issue 27), many
times the statistical interval: the spread is the part of the error a single fit cannot show.
"""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np

from ..finite import finite as _num
from ..table.row_rules import RowRules
from .choices import PHI_ABOVE, PHI_BELOW
from .fit import FitResult, fit_scaling
from .result import DERIVED

X_MAX_CHOICES = (0.3, 0.4, 0.5)
PHI_SCALES = (0.75, 1.0, 1.5)
ORDER_STEPS = (-1, 0, 1)
QUOTED = ("phi_J", "q", "inv_znu", "omega_z", "beta", "y", "omega_nu")
MIN_ORDER = 2  #: the lowest order of f1 a variant takes (a line and a curvature)


def _order(fit: FitResult) -> int:
    return getattr(fit.spec, "order", None) or fit.spec.order1


def _phi_window(fit: FitResult, scale: float):
    """The fit's phi window with its offsets around phi_J scaled (module doc)."""
    pj = fit.value("phi_J")
    if fit.phi_min is None and fit.phi_max is None:  # all phi; the narrower ones: the paper's
        if scale == 1.0:
            return None, None
        k = 1.0 if scale < 1.0 else 1.5
        return pj - k * PHI_BELOW, pj + k * PHI_ABOVE
    lo = fit.phi_min if fit.phi_min is not None else pj - PHI_BELOW
    hi = fit.phi_max if fit.phi_max is not None else pj + PHI_ABOVE
    c = pj if lo < pj < hi else 0.5 * (lo + hi)
    return c - scale * (c - lo), c + scale * (hi - c)


def choices(fit: FitResult, full: bool = False) -> list[dict]:
    """The variants of ``fit`` (module doc), the fit's own choice excluded."""
    own = {"x_max": fit.x_max, "phi_scale": 1.0, "order": _order(fit)}
    axes = {"x_max": X_MAX_CHOICES, "phi_scale": PHI_SCALES,
            "order": tuple(max(MIN_ORDER, own["order"] + d) for d in ORDER_STEPS)}  # fmt: skip
    if full:
        combos = [dict(zip(axes, c, strict=True)) for c in itertools.product(*axes.values())]
    else:
        combos = [{**own, k: v} for k, vals in axes.items() for v in vals]
    out = []
    for c in combos:
        if c != own and c not in out:
            out.append(c)
    return out


def _variant(fit: FitResult, table, rows: RowRules, choice: dict) -> FitResult:
    lo, hi = _phi_window(fit, choice["phi_scale"])
    prior = getattr(fit.spec, "prior_width", None)
    return fit_scaling(
        table, fit.observable, fit.model, rate_max=fit.rate_max, x_max=choice["x_max"],
        phi_min=lo, phi_max=hi, order=choice["order"], order2=getattr(fit.spec, "order2", None),
        fixed={k: fit.value(k) for k in fit.fixed},
        drop_invalid=fit.n_dropped > 0, rows=replace(rows, twin=False), f2_prior=prior,
    )  # fmt: skip


def _row(choice: dict, f: FitResult) -> dict:
    d = {**choice, "phi_min": f.phi_min, "phi_max": f.phi_max, "converged": f.converged,
         "acceptable": f.acceptable, "chi2_dof": _num(f.chi2_dof), "n_points": f.n_points}  # fmt: skip
    d.update({k: _num(f.value(k)) for k in QUOTED if k in f.names + DERIVED})
    if not f.acceptable:
        d["why"] = f.message if not f.converged else _why_not(f)
    return d


def _why_not(f: FitResult) -> str:
    if f.chi2_pvalue < 0.01:
        return f"chi2_dof {f.chi2_dof:.2f} (p-value {f.chi2_pvalue:.1e})"
    if not f.selection_settled:
        return "the selection did not settle"
    return f"1/z nu = {f.value('inv_znu'):.3g}"


def with_systematics(fit: FitResult, table, *, full: bool = False, rows: RowRules | None = None,
                     progress=None) -> FitResult:  # fmt: skip
    """``fit`` with ``systematics``: every variant's values and each parameter's systematic
    interval (module doc). ``rows``: the row rules the fit was made with (default RowRules());
    ``progress(done, total, label)`` after each variant. A fit that did not converge gets none."""
    if not fit.converged or fit.spec is None:
        return fit
    rows = RowRules() if rows is None else rows
    todo = choices(fit, full)
    variants = []
    for k, c in enumerate(todo):
        variants.append((c, _variant(fit, table, rows, c)))
        if progress is not None:
            progress(k + 1, len(todo), "systematic variants")
    used = [fit] + [f for _, f in variants if f.acceptable]
    params = {}
    for name in QUOTED:
        vals = [f.value(name) for f in used if name in f.names + DERIVED]
        vals = [v for v in vals if np.isfinite(v)]
        if vals:
            params[name] = {"lo": float(min(vals)), "hi": float(max(vals)), "n": len(vals)}
    rec = {"mode": "all combinations" if full else "one at a time",
           "choices": {"x_max": list(X_MAX_CHOICES), "phi_scale": list(PHI_SCALES),
                       "order_steps": list(ORDER_STEPS)},
           "n_variants": len(variants), "n_acceptable": len(used) - 1,
           "variants": [_row(c, f) for c, f in variants], "params": params}  # fmt: skip
    return replace(fit, systematics=rec)
