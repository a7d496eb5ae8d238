"""The selection probe of a corrections fit: does the fit's |x| <= x_max selection have one
self-consistent state, or several (issue 39)?

The corrections fit of a window with omega/z free is repeated with omega/z held at its own fitted
value, from the start search of a fit with that constraint (same window, rows, orders and
prior). A fit with one self-consistent selection comes back to itself; where the iterated
selection has two states, the held fit lands in the other: on the shipped N = 4096 table the
corrections fit of sigma at rate_max 1e-3 (omega/z 0.470, 143 rows, beta 4.57 +- 0.50) held at
omega/z = 0.470 selects 137 rows and gives beta 3.98, a chi2 of 126.5 on its rows against
129.1. Such a fit is **multimodal**: its point estimate and its intervals describe one of the
states, and the record says so (its warnings, the report's status, the headline rule).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..finite import finite as _num
from ..table.row_rules import RowRules
from .fit import FitResult, fit_scaling
from .jackknife import held_rules

#: a parameter of the held fit beyond this many of the free fit's errors: another state
MOVE_SIGMA = 1.0
PROBED = ("phi_J", "beta", "inv_znu")


def selection_probe(fit: FitResult, table, rows: RowRules | None = None) -> dict | None:
    """The probe of the module doc for a converged corrections fit with omega/z free (None
    otherwise): the held fit's rows, chi2 and parameters, and ``multimodal``."""
    if (
        fit.model != "corrections"
        or not fit.converged
        or "omega_z" in fit.fixed
        or fit.spec is None
    ):
        return None
    spec = fit.spec
    w = fit.value("omega_z")
    r = held_rules(fit, rows)
    held = fit_scaling(
        table, fit.observable, "corrections", rate_max=fit.rate_max, x_max=fit.x_max,
        phi_min=fit.phi_min, phi_max=fit.phi_max, order=getattr(spec, "order1", None),
        order2=getattr(spec, "order2", None), fixed={**{k: fit.value(k) for k in fit.fixed},
                                                      "omega_z": w},
        drop_invalid=fit.n_dropped > 0, rows=r, f2_prior=getattr(spec, "prior_width", None),
    )  # fmt: skip
    rec = {"omega_z": float(w), "converged": bool(held.converged), "n_points": int(held.n_points),
           "n_points_free": int(fit.n_points), "chi2": _num(held.chi2),
           "chi2_free": _num(fit.chi2)}  # fmt: skip
    moved = {}
    if held.converged:
        for n in PROBED:
            e = fit.error(n)
            if np.isfinite(e) and e > 0:
                moved[n] = {"free": float(fit.value(n)), "held": float(held.value(n)),
                            "z": float((held.value(n) - fit.value(n)) / e)}  # fmt: skip
    rec["moved"] = moved
    rec["multimodal"] = bool(held.converged and (held.n_points != fit.n_points or any(
        abs(m["z"]) > MOVE_SIGMA for m in moved.values())))  # fmt: skip
    if rec["multimodal"]:
        b = moved.get("beta")
        rec["text"] = (f"multimodal: with omega/z held at its own value {w:.3g} the fit selects "
                       f"{held.n_points} rows instead of {fit.n_points}"
                       + (f" and gives beta {b['held']:.3g} instead of {b['free']:.3g}" if b else "")
                       + f" (chi2 {held.chi2:.4g} against {fit.chi2:.4g}): the |x| selection has "
                       "two self-consistent states, and this fit describes one")  # fmt: skip
    return rec


def with_selection_probe(fit: FitResult, table, rows: RowRules | None = None) -> FitResult:
    """``fit`` with its ``probe`` record (None where none applies), its text a warning where the
    fit is multimodal."""
    rec = selection_probe(fit, table, rows)
    out = replace(fit, probe=rec)
    if rec and rec["multimodal"]:
        out = replace(out, warnings=out.warnings + (rec["text"],))
    return out
