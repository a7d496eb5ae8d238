"""The analysis choices, each made once here and used alike by the report, the figures and the
CLI: the windows that follow the paper (Sec. V A, Figs. 4, 5), each overridable, the headline
rule, the fits the figures draw and mark, the phi_J the laws use and the 1/z of the finite-size
study. (The closed loop's planner, ``bagnoldwf.campaign.planfit``, takes the minimum number of
rates and what is acceptable from :mod:`.scaling.result`, as these do; it places its points with
its own x_max, a setting of the loop, and fits its store's table by its own rule: the narrowest
acceptable window whose phi_J error fits the window it is to place.)

* x_max: |x| <= :data:`X_MAX` = 0.4 (the paper's working window) for every fit that does not
  say otherwise; the window grid is :func:`rate_max_grid` (every rate_max that leaves at least
  ``MIN_RATES`` rates, the number an acceptable fit needs).
* the headline (:func:`headline`): of a set of fits, the acceptable one of the narrowest window
  (smallest rate_max) that survives the seed jackknife (:func:`.scaling.jackknife.robust`: every
  replica with a seed alone or left out converges, is acceptable, keeps its selection and keeps
  phi_J and beta within 2 of its own errors; issue 39: the narrowest acceptable window alone
  broke when one realisation was swapped); for the corrections form, one whose correction is
  determined. The
  README's Results table quotes it; Fig. 5 draws the headline leading fits of p and sigma
  (:func:`figure_fits`), and every figure marks the phi_J of the headline leading fit of p.
* the phi_J the laws use (:func:`scaling_phi_J`) and the 1/z of the finite-size study
  (:func:`size_inv_z`, from the headline leading fit of p).

* phi window: the paper fits only 0.838 <= phi <= 0.846 around its phi_J = 0.84335, i.e. from
  phi_J - 0.00535 to phi_J + 0.00265 (:data:`.paper.PHI_WINDOW`). For another table the same
  offsets are taken around a first estimate of phi_J: the leading fit of p over all rates with
  |x| <= 0.4 (``default_phi_window``), clipped to the table's phi range.
* collapse window (Fig. 5): the paper draws the collapse from its narrowest good window,
  rate_max = 5e-6 and x_max = 0.4; ``collapse_rate_max`` takes the smallest rate_max of the table
  that still leaves ``MIN_POINTS_PER_PARAM`` points per parameter of the leading fit in the
  window and at least ``MIN_RATES`` distinct rates (the number an acceptable fit needs); it is
  Fig. 5's window only where no window is acceptable.
"""

from __future__ import annotations

import numpy as np

from .. import paper
from ..errors import AnalysisError
from ..table.finite_size import INV_Z_REF, NU
from ..table.load import load_table, observable_data
from .fit import fit_scaling
from .jackknife import robust, with_jackknife
from .result import MIN_RATES
from .selection import select

PHI_BELOW = paper.PHI_J - paper.PHI_WINDOW[0]  # 0.00535
PHI_ABOVE = paper.PHI_WINDOW[1] - paper.PHI_J  # 0.00265
#: the one x_max of the fits (the paper's working window, Sec. V A), Fig. 5's too
X_MAX = paper.X_MAX
MIN_POINTS_PER_PARAM = 5


def phi_window_around(phi_J: float, table) -> tuple[float, float]:
    """(phi_J - 0.00535, phi_J + 0.00265), the paper's window offsets, clipped to the table."""
    phi = load_table(table)["phi"].to_numpy(float)
    return max(phi.min(), phi_J - PHI_BELOW), min(phi.max(), phi_J + PHI_ABOVE)


def default_phi_window(table, observable: str = "p") -> tuple[float | None, float | None]:
    """The paper's phi window placed around a first leading-fit phi_J (see module doc);
    (None, None), i.e. all phi, if that first fit fails."""
    table = load_table(table)
    first = fit_scaling(table, observable, "leading", x_max=X_MAX, drop_invalid=True)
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


def collapse_rate_max(table, fit, observable: str = "p", x_max: float = X_MAX):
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


def scaling_phi_J(table, x_max: float = X_MAX) -> tuple[float | None, str]:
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


def rate_max_grid(table, min_rates: int = MIN_RATES) -> list[float]:
    """Every rate of the table, largest first, that leaves >= ``min_rates`` rates below it: the
    windows the report fits and the headline is chosen from."""
    rates = np.unique(load_table(table)["rate"].to_numpy(float))[::-1]
    return [float(r) for r in rates[: max(0, rates.size - min_rates + 1)]]


def _get(fit, name: str):
    """A field of a FitResult or of its numbers.json record."""
    return fit.get(name) if isinstance(fit, dict) else getattr(fit, name, None)


def headline(fits, observable: str, model: str = "leading"):
    """The headline rule: of ``fits`` (FitResults or their numbers.json records), the acceptable
    fit of ``observable`` and ``model`` with the smallest rate_max that survives its seed
    jackknife (module doc); for the corrections form one whose correction is determined (omega/z
    resolved, above zero, and needed). None if none."""

    def ok(f) -> bool:
        if _get(f, "observable") != observable or (_get(f, "model") or "leading") != model:
            return False
        if not _get(f, "acceptable") or _get(f, "rate_max") is None or not robust(f):
            return False
        if model != "corrections":
            return True
        w = (f.get("omega_z") or {}).get("value") if isinstance(f, dict) else f.value("omega_z")
        return bool(_get(f, "correction_determined")) and w is not None and w > 0

    good = [f for f in fits if ok(f)]
    return min(good, key=lambda f: _get(f, "rate_max")) if good else None


HEADLINE_SELECTION = (
    "the narrowest acceptable window of the report that survives the seed jackknife (the "
    "README's Results table quotes it)"
)
FALLBACK_SELECTION = "no acceptable window; the narrowest with enough points"


def figure_fits(table, fits=(), *, phi_window, x_max: float | None = X_MAX,
                drop_invalid: bool = True, rate_max: float | None = None,
                collapse_window: float | None = None) -> tuple[dict, str]:  # fmt: skip
    """The leading fits of p and sigma that Fig. 5 draws and whose p marks phi_J on every
    figure, and how they were chosen: the :func:`headline` of ``fits`` (the report's
    bootstrapped fits) or, without them, of leading fits over :func:`rate_max_grid` fitted here
    (covariance errors: the same windows, the same values); only windows up to ``rate_max``.
    Where no window is acceptable, the narrowest window with enough points
    (:func:`collapse_rate_max`); with ``collapse_window``, that rate_max, asked for (its fit of p
    is then the one the figures mark)."""
    lo, hi = phi_window
    kw = dict(x_max=x_max, phi_min=lo, phi_max=hi, drop_invalid=drop_invalid)
    grid = [r for r in rate_max_grid(table) if rate_max is None or r <= rate_max * (1 + 1e-9)]
    out, how = {}, []
    for obs in ("p", "sigma"):
        mine = [f for f in fits if f.observable == obs and f.model == "leading"]
        if not fits and collapse_window is None:  # the report's rule: with their jackknives
            mine = [with_jackknife(fit_scaling(table, obs, "leading", rate_max=rm, **kw), table)
                    for rm in grid]  # fmt: skip
        f = headline([f for f in mine if f.rate_max in grid], obs)
        if f is None or collapse_window is not None:
            broad = fit_scaling(table, obs, "leading", rate_max=rate_max, **kw)
            rm = collapse_window
            if rm is None and broad.converged:
                rm = collapse_rate_max(table, broad, obs, x_max if x_max is not None else X_MAX)
            f = broad if rm is None else fit_scaling(table, obs, "leading", rate_max=rm, **kw)
            how.append(f"{obs}: {FALLBACK_SELECTION}" if collapse_window is None else
                       f"the window rate_max <= {collapse_window:g} asked for")  # fmt: skip
        else:
            how.append(HEADLINE_SELECTION)
        out[obs] = f
    return out, "; ".join(dict.fromkeys(how))


def marked(leading: dict):
    """The one fit whose phi_J every figure marks: the headline leading fit of p (of
    :func:`figure_fits`) where it converged; None otherwise."""
    f = leading.get("p")
    return f if f is not None and f.converged else None


def size_inv_z(fit) -> tuple[float, str]:
    """1/z of the finite-size study: 1/z nu of ``fit`` (the headline leading fit of p, a
    FitResult or its numbers.json record) times nu where it determines 1/z nu (its error below
    its value), else the paper's 1/z nu times nu; with how it was chosen."""
    if isinstance(fit, dict):
        s = fit.get("inv_znu") or {}
        v, e = s.get("value"), s.get("err")
    elif fit is not None and fit.converged:
        v, e = fit.value("inv_znu"), fit.error("inv_znu")
    else:
        v = e = None
    if v is not None and e is not None and np.isfinite(e) and e < v:
        rm = _get(fit, "rate_max")
        where = "all rates" if rm is None else f"rate_max {rm:g}"
        return float(v * NU), f"the leading fit of p at {where}: 1/z nu = {v:.3g} times nu = {NU:g}"
    return float(INV_Z_REF), f"the paper's 1/z nu = {paper.INV_ZNU:g} times nu = {NU:g}"
