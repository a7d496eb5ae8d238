"""Default data windows that follow the paper (Sec. V A, Figs. 4, 5), each overridable.

* phi window: the paper fits only 0.838 <= phi <= 0.846 around its phi_J = 0.84335, i.e. from
  phi_J - 0.00535 to phi_J + 0.00265 (:data:`.paper.PHI_WINDOW`). For another table the same
  offsets are taken around a first estimate of phi_J: the leading fit of p over all rates with
  |x| <= 0.4 (``default_phi_window``), clipped to the table's phi range.
* collapse window (Fig. 5): the paper draws the collapse from its narrowest good window,
  rate_max = 5e-6 and x_max = 0.4; ``collapse_rate_max`` takes the smallest rate_max of the table
  that still leaves ``MIN_POINTS_PER_PARAM`` points per parameter of the leading fit in the
  window and at least ``MIN_RATES`` distinct rates.
"""

from __future__ import annotations

import numpy as np

from .. import paper
from ..errors import AnalysisError
from ..table.load import load_table, observable_data
from .fit import fit_scaling
from .selection import select

PHI_BELOW = paper.PHI_J - paper.PHI_WINDOW[0]  # 0.00535
PHI_ABOVE = paper.PHI_WINDOW[1] - paper.PHI_J  # 0.00265
COLLAPSE_X_MAX = paper.X_MAX  # Fig. 5's x_max
MIN_POINTS_PER_PARAM = 5
MIN_RATES = 4


def phi_window_around(phi_J: float, table) -> tuple[float, float]:
    """(phi_J - 0.00535, phi_J + 0.00265), the paper's window offsets, clipped to the table."""
    phi = load_table(table)["phi"].to_numpy(float)
    return max(phi.min(), phi_J - PHI_BELOW), min(phi.max(), phi_J + PHI_ABOVE)


def default_phi_window(table, observable: str = "p") -> tuple[float | None, float | None]:
    """The paper's phi window placed around a first leading-fit phi_J (see module doc);
    (None, None), i.e. all phi, if that first fit fails."""
    table = load_table(table)
    first = fit_scaling(table, observable, "leading", x_max=COLLAPSE_X_MAX, drop_invalid=True)
    if not first.converged:
        return None, None
    return phi_window_around(first.value("phi_J"), table)


def parse_phi_window(spec: str | None, table) -> tuple[float | None, float | None]:
    """'auto' (default_phi_window), 'paper' (0.838-0.846), 'all' or 'lo,hi'."""
    spec = (spec or "auto").strip().lower()
    if spec == "auto":
        return default_phi_window(table)
    if spec == "paper":
        return paper.PHI_WINDOW
    if spec in ("all", "none"):
        return None, None
    try:
        lo, hi = (float(v) for v in spec.split(","))
    except ValueError as exc:
        raise AnalysisError(
            f"--phi-window must be auto, paper, all or LO,HI; got {spec!r}"
        ) from exc
    if not lo < hi:
        raise AnalysisError(f"--phi-window needs LO < HI, got {spec!r}")
    return lo, hi


def collapse_rate_max(table, fit, observable: str = "p", x_max: float = COLLAPSE_X_MAX):
    """The smallest rate_max with enough points for the leading fit (module doc), judged with the
    phi_J and 1/z nu of ``fit``; None (all rates) if no smaller window qualifies."""
    data = observable_data(load_table(table), observable, drop_invalid=True)
    base = np.ones(len(data), bool)
    if fit.phi_min is not None:
        base &= data.phi >= fit.phi_min - 1e-12
    if fit.phi_max is not None:
        base &= data.phi <= fit.phi_max + 1e-12
    need = MIN_POINTS_PER_PARAM * (fit.n_free or len(fit.names))
    sel = select(data.phi, data.rate, base, fit.value("phi_J"), fit.value("inv_znu"), x_max)
    best = None
    for rm in np.unique(data.rate)[::-1]:
        inside = sel & (data.rate <= rm * (1 + 1e-9))
        if inside.sum() >= need and np.unique(data.rate[inside]).size >= MIN_RATES:
            best = float(rm)
    return best


def scaling_phi_J(table, x_max: float = COLLAPSE_X_MAX) -> tuple[float | None, str]:
    """The scaling fits' phi_J for the hard-core laws (Eq. 32's fallback, the phi of Eq. 38):
    the corrections fit of p over all rates in the default phi window with |x| <= x_max, as the
    paper's Table I; where that fit does not converge, the leading fit of the same window. Returns
    (phi_J or None, which fit gave it)."""
    lo, hi = parse_phi_window("auto", table)
    kw = dict(x_max=x_max, phi_min=lo, phi_max=hi, drop_invalid=True)
    lead = fit_scaling(table, "p", "leading", **kw)
    corr = fit_scaling(table, "p", "corrections", leading=lead, **kw)
    for fit, name in ((corr, "corrections"), (lead, "leading")):
        if fit.converged and np.isfinite(fit.value("phi_J")):
            return fit.value("phi_J"), f"{name} fit of p, |x| <= {x_max:g}, all rates"
    return None, "neither the corrections nor the leading fit of p converged"
