"""The fit a proposal rests on: acceptable fits only, the coarse-grid fallbacks, and the refusals.

A proposal places its points by phi_J and 1/(z nu), so a fit the data reject places them by
accident. :func:`fit_from_table` therefore takes only an *acceptable* fit
(``bagnold_analysis.scaling.result.FitResult.acceptable``: converged, chi2 p-value >= P_ACCEPT, the
iterated selection settled, 1/z nu > 0), and :func:`check_window` refuses one whose phi_J error
exceeds the width 2 x_max R^(1/z nu) of the window it would place at the new rate R: such a
window would be a guess (the store of issue 27: phi_J = 0.8629 +- 0.028 at 3.16e-7 placed 109
runs over phi 0.778-0.947). Each refusal names the fit and what to give instead.

Acceptable includes, with free exponents, at least ``result.MIN_RATES`` (3) distinct rates among the points
(with two, f1 absorbs what the exponents should say: an N = 256 grid at 1e-3 and 3e-4 gave
phi_J = 0.857 +- 0.005 against a truth of 0.842 at chi2/dof 0.24). The fits tried, in order, each
with the analysis' row rules (unconverged rows out, the
finite-size rule L/xi >= c: ``bagnold_analysis.table.row_rules``):

1. the leading fit, Eq. (11), |x| <= x_max, in the narrowest rate window (rate_max from the
   smallest rate upward) that holds MIN_FIT_POINTS rows;
2. *widened*: every rate and every x (no |x| cut), f1 of order 5, 4, then 3: a coarse first
   grid (a few rates, points far from phi_J) has too few points inside |x| <= x_max for the
   leading form's nine parameters;
3. *prior*: q and 1/z nu held at the paper's Table I values (0.38 and 0.32, their errors 0.05
   and 0.02 quoted, not fitted), phi_J and f1 free, |x| <= x_max and then every x.

The fit used says which it is (``FitUsed.source``; a fallback also in ``FitUsed.fallback``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from bagnold_analysis import paper

if TYPE_CHECKING:  # tables are DataFrames; pandas itself costs the CLI half a second to import
    import pandas as pd

MIN_FIT_POINTS = 8  #: the narrowest rate window a fit is tried in holds at least this many rows
WIDE_ORDERS = (5, 4, 3)  #: the orders of f1 the widened fit tries
#: the exponents the prior fit holds (the paper's Table I, with the errors it quotes)
PRIOR = {"q": paper.TABLE_I["q"], "inv_znu": paper.TABLE_I["inv_znu"]}


class ProposalError(ValueError):
    """A proposal that cannot be made: the message says what is missing."""


@dataclass(frozen=True)
class FitUsed:
    """The phi_J and 1/(z nu) the proposal rests on, and where they came from. ``xi_amplitude``
    and ``inv_z``: the correlation length xi = A rate^(-1/z) by which the planner chooses N
    (None: the analysis' default A, 1/z = (1/z nu) nu); ``fallback``: "" for the leading fit of
    the narrowest window, else "widened" or "prior" (module doc)."""

    phi_J: float
    phi_J_err: float
    inv_znu: float
    inv_znu_err: float
    source: str
    xi_amplitude: float | None = None
    inv_z: float | None = None
    fallback: str = ""
    rate_min: float | None = None  #: the smallest rate among the fit's points
    #: phi_J's systematic interval (bagnold_analysis.scaling.systematics: the spread over x_max, the phi
    #: window and the order of f1); None where it was not measured (a fallback, given values)
    phi_J_sys: tuple[float, float] | None = None

    @property
    def phi_J_band(self) -> tuple[float, float]:
        """Where phi_J may lie: phi_J +- its error, widened to hold its systematic interval
        (the window a proposal places covers |x| <= x_max around every phi_J in it)."""
        lo, hi = self.phi_J - self.phi_J_err, self.phi_J + self.phi_J_err
        if self.phi_J_sys is not None:
            lo, hi = min(lo, self.phi_J_sys[0]), max(hi, self.phi_J_sys[1])
        return lo, hi


def window_width(fit: FitUsed, rate: float, x_max: float) -> float:
    """The width in phi of the window |x| <= x_max at ``rate``, 2 x_max rate^(1/z nu), at the
    upper end of 1/z nu's interval: the narrowest window the fit allows (a 1/z nu of
    0.133 +- 0.34, issue 27, leaves the width open by two orders of magnitude at 3e-7)."""
    return 2.0 * x_max * rate ** (fit.inv_znu + fit.inv_znu_err)


def check_window(fit: FitUsed, rate: float, x_max: float) -> None:
    """Refuse a fit whose phi_J error exceeds the window it would place at ``rate`` (module
    doc), naming the fit, the rate at which its error would fit, and what to give instead."""
    width = window_width(fit, rate, x_max)
    if fit.phi_J_err <= width:
        return
    s = fit.inv_znu + fit.inv_znu_err
    ok_rate = (fit.phi_J_err / (2.0 * x_max)) ** (1.0 / s) if s > 0 else math.inf
    raise ProposalError(
        f"refused: the fit ({fit.source}) gives phi_J = {fit.phi_J:.5f} +- {fit.phi_J_err:.2g} "
        f"and 1/znu = {fit.inv_znu:.3g} +- {fit.inv_znu_err:.2g}: its phi_J error is wider than "
        f"the window |x| <= {x_max:g} it would place at rate {rate:g} (width {width:.2g} in phi "
        "at the upper end of 1/znu), so the points would sit by chance. Give --phi-J and "
        f"--inv-znu (e.g. the paper's {paper.PHI_J} and {paper.INV_ZNU}), or a rate >= "
        f"{ok_rate:.3g} (where the window holds that error), or more points at the store's rates"
    )


def _used(f, label: str, fallback: str, table, rate) -> FitUsed:
    from bagnold_analysis.table.finite_size import (  # on use: scipy (see fit_from_table)
        NU,
        SizeRule,
    )

    inv_z = f.value("inv_znu") * NU
    amp = SizeRule().amplitude(table, f.observable, inv_z)
    err = f.error("inv_znu") if "inv_znu" not in f.fixed else PRIOR["inv_znu"][1]
    excl = f.rows.get("finite_size", {}).get("n", 0) + f.rows.get("unconverged", {}).get("n", 0)
    source = (f"{label}, {int(f.selected.sum())} points, chi2/dof {f.chi2_dof:.3g} (p-value "
              f"{f.chi2_pvalue:.2g})" + (f", {excl} rows left out by the row rules" if excl else ""))  # fmt: skip
    rate_min = float(f.data.rate[f.selected].min())
    return FitUsed(f.value("phi_J"), f.error("phi_J"), f.value("inv_znu"), err, source,
                   amp.A, inv_z, fallback, rate_min, _systematic_phi_J(f, table, fallback))  # fmt: skip


def _systematic_phi_J(f, table, fallback: str) -> tuple[float, float] | None:
    """phi_J's systematic interval of the leading fit ``f`` (None for a fallback: a widened or
    held-exponent fit is already the coarse first step). On the N = 4096 grid of issue 31 the
    leading fit at rate_max 1.78e-4 gave phi_J = 0.84209 +- 0.00045 with a systematic interval
    [0.84124, 0.84230]: twice the statistical error below it, so a window placed by the
    statistical error alone could miss the phi_J that another analysis choice finds."""
    if fallback:
        return None
    from bagnold_analysis.scaling.systematics import with_systematics  # on use: scipy

    band = (with_systematics(f, table).systematics or {}).get("params", {}).get("phi_J")
    return (band["lo"], band["hi"]) if band else None


def _with_prior_spread(f, table, kw: dict):
    """A fit with held exponents whose phi_J error also holds theirs: the fit repeated with each
    held exponent one quoted error up and down, the largest shift of phi_J per exponent added in
    quadrature to its own error (the covariance of a fit at held values knows nothing of them:
    on a coarse grid from a truth of q = 0.42, 1/z nu = 0.29 it gave phi_J = 0.8458 +- 0.0006,
    truth 0.842)."""
    from dataclasses import replace

    from bagnold_analysis.scaling.fit import fit_scaling  # on use: scipy (see fit_from_table)

    var = f.error("phi_J") ** 2
    for name, (value, err) in PRIOR.items():
        shifts = []
        for sign in (1, -1):
            g = fit_scaling(table, f.observable, "leading", drop_invalid=True,
                            **{**kw, "fixed": {**kw["fixed"], name: value + sign * err}})  # fmt: skip
            if g.converged:
                shifts.append(abs(g.value("phi_J") - f.value("phi_J")))
        var += max(shifts, default=np.inf) ** 2
    i = f.names.index("phi_J")
    stderr, cov = f.stderr.copy(), f.cov.copy()
    stderr[i], cov[i, i] = np.sqrt(var), var
    return replace(f, stderr=stderr, cov=cov)


def _why_not(f) -> str:
    from bagnold_analysis.scaling.result import (  # on use: scipy (fit_from_table)
        MIN_RATES,
        P_ACCEPT,
    )

    if not f.converged:
        return f.message
    if f.chi2_pvalue < P_ACCEPT:
        return f"chi2/dof {f.chi2_dof:.3g}, p-value {f.chi2_pvalue:.2g} < {P_ACCEPT:g}"
    if not f.selection_settled:
        return "the iterated selection did not settle"
    if f.value("inv_znu") <= 0:
        return f"1/znu = {f.value('inv_znu'):.3g} <= 0"
    return (f"its points hold {f.n_rates} rate(s); free q and 1/znu need >= {MIN_RATES} (with "
            "two, f1 absorbs what the exponents should say)")  # fmt: skip


def _verdict(f, label: str, rate, x_max) -> str | None:
    """Why this fit is refused (None: it is not)."""
    if not f.acceptable:
        return f"{label}: not acceptable ({_why_not(f)})"
    if rate is not None:
        fake = FitUsed(f.value("phi_J"), f.error("phi_J"), f.value("inv_znu"),
                       f.error("inv_znu") if "inv_znu" not in f.fixed else 0.0, label)  # fmt: skip
        if fake.phi_J_err > window_width(fake, rate, x_max):
            return (f"{label}: phi_J error {fake.phi_J_err:.2g} exceeds the window it would "
                    f"place at {rate:g} ({window_width(fake, rate, x_max):.2g})")  # fmt: skip
    return None


def _candidates(table, x_max: float, observable: str):
    """(label, fallback, fit kwargs) of every fit tried, in order (module doc)."""
    rates = sorted({float(r) for r in table["rate"]})
    for rmax in rates:
        if int((table["rate"] <= rmax * (1 + 1e-9)).sum()) >= MIN_FIT_POINTS:
            yield (f"leading fit of {observable}, Eq. (11), rate_max {rmax:g}, x_max {x_max:g}",
                   "", {"rate_max": rmax, "x_max": x_max})  # fmt: skip
    for order in WIDE_ORDERS:
        yield (f"widened: leading fit of {observable}, every rate and x, f1 of order {order}",
               "widened", {"x_max": None, "order": order})  # fmt: skip
    held = {k: v[0] for k, v in PRIOR.items()}
    for xm in (x_max, None):
        span = f"x_max {xm:g}" if xm is not None else "every x"
        yield (f"prior: leading fit of {observable} with q = {held['q']} and 1/znu = "
               f"{held['inv_znu']} held at the paper's Table I values, every rate, {span}",
               "prior", {"x_max": xm, "fixed": held, "order": 3})  # fmt: skip


def fit_from_table(
    table: pd.DataFrame, x_max: float, observable: str = "p", rate: float | None = None
) -> FitUsed:
    """The first acceptable fit of the module doc (with ``rate``: whose phi_J error also fits
    the window it would place there), or a ProposalError naming every fit tried and why."""
    from bagnold_analysis.scaling.fit import fit_scaling  # on use: scipy, not at the CLI's start-up

    tried = []
    for label, fallback, kw in _candidates(table, x_max, observable):
        f = fit_scaling(table, observable, "leading", drop_invalid=True, **kw)
        if fallback == "prior" and f.converged:
            f = _with_prior_spread(f, table, kw)
        why = _verdict(f, label, rate, x_max)
        if why is None and np.isfinite(f.error("phi_J")):
            return _used(f, label, fallback, table, rate)
        tried.append(why or f"{label}: no finite error of phi_J")
    raise ProposalError(
        "no acceptable fit of the store's table ("
        + ("; ".join(tried) or f"fewer than {MIN_FIT_POINTS} rows")
        + f"): give --phi-J and --inv-znu (e.g. the paper's {paper.PHI_J} and {paper.INV_ZNU})"
    )
