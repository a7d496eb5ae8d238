"""Hard-core limit and macroscopic friction (Sec. III C, V C, V D; Figs. 14, 15, 16).

* Dilatancy law, Eq. (25) inverted: I = C (phi_J - phi)^(1/a), I = rate/sqrt(p) (Fig. 15).
* Friction law, Eq. (32): mu = mu_J + C_mu |phi - phi_J|^(omega nu) below phi_J (Fig. 16).
* mu at fixed phi ~ phi_J against rate, Eq. (38): mu = h1 + h2 rate^(omega/z) (Fig. 14).

Which points are in the hard-core limit (the rule, stated once): at each phi, for each chain of it
(N and seed: two realisations of one state point are not two rates), the rates are taken from the
lowest upward; the Bagnold coefficient B_p = p/rate^2 of each is compared with that of the
lowest rate, and the run of rates whose B_p agrees with it within ``tol_sigma`` combined standard
errors is the hard-core plateau. A phi is in the hard-core limit if its plateau holds at least two
rates (rate independence is then shown, not assumed); its plateau points are used, restricted to
I <= I_max = 1e-2 as Peyneau and Roux and the paper do.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import pandas as pd

from .. import lsq, paper
from ..errors import AnalysisError
from ..finite import finite as _num
from ..table.load import load_table

TOL_SIGMA = 2.0
I_MAX = paper.HARDCORE_I_MAX


@dataclass(frozen=True)
class LawFit:
    """A fit of one constituent law: parameters with errors, chi2 and the points used."""

    law: str
    names: tuple
    params: np.ndarray
    stderr: np.ndarray
    chi2: float
    n_points: int
    converged: bool
    message: str
    derived: dict = field(default_factory=dict)
    points: pd.DataFrame | None = field(default=None, repr=False)
    rule: str = ""

    @property
    def chi2_dof(self) -> float:
        dof = self.n_points - len(self.names)
        return self.chi2 / dof if dof > 0 else np.nan

    def value(self, name):
        return float(self.params[self.names.index(name)])

    def to_dict(self) -> dict:
        out = {"law": self.law}
        for n, v, e in zip(self.names, self.params, self.stderr, strict=True):
            out[n] = _num(v)
            out[f"{n}_err"] = _num(e) if self.converged else None
        for n, (v, e) in self.derived.items():
            out[n] = _num(v)
            out[f"{n}_err"] = _num(e) if self.converged else None
        out.update(chi2_dof=_num(self.chi2_dof), n_points=self.n_points,
                   converged=bool(self.converged), message=self.message, rule=self.rule)  # fmt: skip
        return out


def hardcore_points(
    table, *, tol_sigma: float = TOL_SIGMA, I_max: float = I_MAX, phi_J: float | None = None
) -> pd.DataFrame:
    """Rows in the hard-core limit by the module's rule, with I, I_err, B_p columns added.

    ``phi_J`` (optional) additionally keeps only phi < phi_J.
    """
    df = load_table(table)
    df = df[np.isfinite(df["p"]) & (df["p"] > 0) & (df["p_err"] > 0)].copy()
    df["B_p"] = df["p"] / df["rate"] ** 2
    df["B_p_err"] = df["p_err"] / df["rate"] ** 2
    df["I"] = df["rate"] / np.sqrt(df["p"])
    df["I_err"] = 0.5 * df["I"] * df["p_err"] / df["p"]
    keep = []
    # one chain at a time: a plateau is a run of rates of one (N, seed), not two realisations of
    # one state point (which agree within their errors at any phi)
    chain = [c for c in ("N", "phi", "seed") if c in df.columns]
    for _, g in df.groupby(chain, dropna=False):
        g = g.sort_values("rate")
        B, E = g["B_p"].to_numpy(), g["B_p_err"].to_numpy()
        run = 1
        while run < len(g) and abs(B[run] - B[0]) <= tol_sigma * np.hypot(E[run], E[0]):
            run += 1
        if run >= 2:
            keep.extend(g.index[:run])
    out = df.loc[sorted(keep)]
    out = out[out["I"] <= I_max]
    if phi_J is not None:
        out = out[out["phi"] < phi_J]
    return out.reset_index(drop=True)


def _lm(resid, jac, x0):
    """LM of a law (:func:`.lsq.solve`): (result or None, message)."""
    res, _, msg = lsq.solve(resid, jac, x0, max_nfev=2000, tol=1e-10)
    return res, msg


def _cov(J):
    """(J^T J)^-1 or None if singular (:func:`.lsq.covariance`)."""
    return lsq.covariance(J)[0]


def _linear(cols, rhs, e):
    """Weighted linear LS of a law with its nonlinear parameters held: (coefficients, chi^2)."""
    return lsq.linear_fit(np.column_stack(cols), rhs, 1.0 / e)


def fit_dilatancy(points: pd.DataFrame) -> LawFit:
    """I = C (phi_J - phi)^(1/a), fitted in ln I weighted by dI/I; derived beta = 2/a (Eq. 29)."""
    names = ("phi_J", "a", "C")
    nan = np.full(3, np.nan)
    if len(points) < 4:
        return LawFit("dilatancy", names, nan, nan, np.nan, len(points), False,
                      f"too few hard-core points ({len(points)}) for 3 parameters", points=points)  # fmt: skip
    phi = points["phi"].to_numpy(float)
    lnI = np.log(points["I"].to_numpy(float))
    e = (points["I_err"] / points["I"]).to_numpy(float)
    top = phi.max()

    def linear(pj):  # ln I = ln C + k ln(phi_J - phi) is linear in (k, ln C)
        return _linear([np.log(pj - phi), np.ones_like(phi)], lnI, e)

    gaps = np.geomspace(1e-6, 0.05, 80)
    best = min(gaps, key=lambda g: linear(top + g)[1])
    (k0, lnC0), _ = linear(top + best)

    def resid(t):  # t = (ln(phi_J - top), k, ln C): phi_J stays above the data
        return (t[2] + t[1] * np.log(top + np.exp(t[0]) - phi) - lnI) / e

    def jac_nat(pj, k):
        d = pj - phi
        return np.column_stack([k / d, np.log(d), np.ones_like(d)]) / e[:, None]

    def jac(t):
        J = jac_nat(top + np.exp(t[0]), t[1])
        J[:, 0] *= np.exp(t[0])
        return J

    res, msg = _lm(resid, jac, np.array([np.log(best), k0, lnC0]))
    if res is None:
        return LawFit("dilatancy", names, nan, nan, np.nan, len(points), False, msg, points=points)
    pj, k, lnC = top + np.exp(res.x[0]), res.x[1], res.x[2]
    cov = _cov(jac_nat(pj, k))
    ok = msg == "converged" and cov is not None and k > 0
    if cov is None:
        cov, msg = np.full((3, 3), np.nan), "singular Jacobian"
    a, C = 1.0 / k, np.exp(lnC)
    err = np.sqrt(np.abs(np.diag(cov)))
    params = np.array([pj, a, C])
    stderr = np.array([err[0], err[1] / k**2, C * err[2]])
    derived = {"beta": (2.0 * k, 2.0 * err[1])}
    return LawFit("dilatancy", names, params, stderr, float(res.fun @ res.fun), len(points), ok,
                  msg, derived, points)  # fmt: skip


#: a free phi_J of Eq. (32) closer to the largest phi of its points than this fraction of its own
#: error ran to its bound: not determined
BOUND_FRACTION = 0.1


def fit_friction_phi(points: pd.DataFrame, phi_J: float | None = None) -> LawFit:
    """mu = mu_J + C |phi - phi_J|^(omega nu), Eq. (32), on hard-core points (phi < phi_J).

    ``phi_J`` given: held fixed; otherwise fitted (as in Fig. 16 of the paper).
    """
    names = ("phi_J", "omega_nu", "mu_J", "C")
    nan = np.full(4, np.nan)
    nfree = 3 if phi_J is not None else 4
    if len(points) < nfree + 1:
        return LawFit("friction_phi", names, nan, nan, np.nan, len(points), False,
                      f"too few hard-core points ({len(points)})", points=points)  # fmt: skip
    phi = points["phi"].to_numpy(float)
    mu, e = points["mu"].to_numpy(float), points["mu_err"].to_numpy(float)
    top = phi.max()

    def linear(pj, wn):
        return _linear([np.ones_like(phi), (pj - phi) ** wn], mu, e)

    pjs = [phi_J] if phi_J is not None else list(top + np.geomspace(1e-6, 0.02, 40))
    grid = [(linear(pj, wn)[1], pj, wn) for pj in pjs for wn in np.linspace(0.2, 2.5, 24)]
    _, pj0, wn0 = min(grid)
    (m0, c0), _ = linear(pj0, wn0)

    def nat(t):
        pj = phi_J if phi_J is not None else top + np.exp(t[-1])
        return pj, t[0], t[1], t[2]

    def resid(t):
        pj, wn, mj, C = nat(t)
        return (mj + C * (pj - phi) ** wn - mu) / e

    def jac_nat(pj, wn, mj, C):
        d = pj - phi
        g = d**wn
        return np.column_stack([C * wn * g / d, C * g * np.log(d), np.ones_like(d), g]) / e[:, None]

    def jac(t):
        J = jac_nat(*nat(t))
        if phi_J is not None:
            return J[:, 1:]
        J[:, 0] *= np.exp(t[-1])
        return J[:, [1, 2, 3, 0]]

    t0 = [wn0, m0, c0] + ([] if phi_J is not None else [np.log(pj0 - top)])
    res, msg = _lm(resid, jac, np.array(t0))
    if res is None:
        return LawFit(
            "friction_phi", names, nan, nan, np.nan, len(points), False, msg, points=points
        )
    p = np.array(nat(res.x))
    J = jac_nat(*p)
    ok, err, msg = _friction_verdict(p, _cov(J if phi_J is None else J[:, 1:]), msg, top,
                                     phi_J is None)  # fmt: skip
    return LawFit("friction_phi", names, p, err, float(res.fun @ res.fun), len(points), ok, msg,
                  points=points)  # fmt: skip


def _friction_verdict(p, cov, msg: str, top: float, free: bool) -> tuple[bool, np.ndarray, str]:
    """(converged, errors of the four parameters, message) of a fit of Eq. (32) at ``p``."""
    ok = msg == "converged" and cov is not None and p[1] > 0
    err = np.full(4, np.nan) if cov is None else np.sqrt(np.abs(np.diag(cov)))
    if not free and cov is not None:
        err = np.concatenate([[0.0], err])
    if cov is None:
        msg = "singular Jacobian"
    elif free and ok and not p[0] - top > BOUND_FRACTION * err[0]:
        # phi_J is bounded by the largest phi of the points; a fit that ran to that bound (its
        # log-distance parameter off to -inf) has found no phi_J: the law's singular point is not
        # in the data
        ok = False
        msg = (f"phi_J at its bound, the largest phi of the points ({top:g}; phi_J - that = "
               f"{p[0] - top:.2g}, its error {err[0]:.2g}): not determined")  # fmt: skip
    return ok, err, msg


def fit_friction_rate(table, phi: float, *, rate_max: float | None = None) -> LawFit:
    """mu(phi, rate) = h1 + h2 rate^(omega/z), Eq. (38), on the rows at packing fraction ``phi``."""
    df = load_table(table)
    rows = df[np.isclose(df["phi"], phi, atol=1e-9, rtol=0)]
    rows = rows[np.isfinite(rows["mu"]) & (rows["mu_err"] > 0)]
    if rate_max is not None:
        rows = rows[rows["rate"] <= rate_max]
    names = ("h1", "h2", "omega_z")
    nan = np.full(3, np.nan)
    if len(rows) < 4:
        return LawFit("friction_rate", names, nan, nan, np.nan, len(rows), False,
                      f"too few rates ({len(rows)}) at phi = {phi}", points=rows)  # fmt: skip
    r, mu, e = (rows[c].to_numpy(float) for c in ("rate", "mu", "mu_err"))

    def linear(w):
        return _linear([np.ones_like(r), r**w], mu, e)

    w0 = min(np.linspace(0.05, 1.5, 59), key=lambda w: linear(w)[1])
    (h1, h2), _ = linear(w0)

    def resid(t):
        return (t[0] + t[1] * r ** t[2] - mu) / e

    def jac(t):
        g = r ** t[2]
        return np.column_stack([np.ones_like(r), g, t[1] * g * np.log(r)]) / e[:, None]

    res, msg = _lm(resid, jac, np.array([h1, h2, w0]))
    if res is None:
        return LawFit("friction_rate", names, nan, nan, np.nan, len(rows), False, msg, points=rows)
    cov = _cov(jac(res.x))
    ok = msg == "converged" and cov is not None and res.x[2] > 0
    err = np.full(3, np.nan) if cov is None else np.sqrt(np.abs(np.diag(cov)))
    return LawFit("friction_rate", names, res.x.copy(), err, float(res.fun @ res.fun), len(rows),
                  ok, msg if cov is not None else "singular Jacobian", points=rows,
                  rule=f"rows at phi = {phi}")  # fmt: skip


_A, _BETA = paper.HARDCORE["a"][0], paper.TABLE_I["beta"]
DILATANCY_BIAS = (
    "known bias (Sec. V D): the hard-core points are not close enough to phi_J to do without the "
    "correction to scaling, so this fit gives a too large a and a too small beta = 2/a (the paper: "
    f"a = {_A:g}, beta = {2 / _A:.1f} against {_BETA[0]:.1f} +- {_BETA[1]:g} from the scaling fit) "
    "and a phi_J slightly below the scaling one "
    f"({paper.HARDCORE['dilatancy_phi_J'][0]:g} against {paper.TABLE_I['phi_J'][0]:g}); quote beta "
    "and phi_J from the corrections fit"
)


def _friction_with_fallback(pts, phi_J, phi_J_scaling) -> LawFit:
    """Eq. (32) with phi_J free (or fixed if given); if the free fit fails, phi_J fixed from the
    scaling fit, saying so in the message."""
    fri = fit_friction_phi(pts, phi_J=phi_J)
    if fri.converged or phi_J is not None or phi_J_scaling is None:
        return fri
    fixed = fit_friction_phi(pts[pts["phi"] < phi_J_scaling], phi_J=phi_J_scaling)
    note = (f"with phi_J free the fit failed ({fri.message}); phi_J fixed at "
            f"{phi_J_scaling:.6g} from the scaling fit")  # fmt: skip
    return replace(fixed, message=f"{fixed.message}; {note}")


def nearest_phi(table, target: float) -> float:
    """The table's packing fraction nearest ``target``."""
    phis = np.unique(load_table(table)["phi"].to_numpy(float))
    return float(phis[np.argmin(np.abs(phis - target))])


def hardcore_analysis(
    table, *, phi_mu: float | None = None, phi_J: float | None = None,
    phi_J_scaling: float | None = None, tol_sigma: float = TOL_SIGMA, I_max: float = I_MAX,
) -> dict[str, LawFit]:  # fmt: skip
    """All three laws (Sec. V D). Where no point is in the hard-core limit, Eqs. (29) and (32)
    are returned undetermined, saying so, and Eq. (38) is still fitted (it needs none); without
    a phi for it either, AnalysisError.

    ``phi_J`` fixes phi_J in Eq. (32); ``phi_J_scaling``, the phi_J of the corrections fit, is
    the fallback of Eq. (32) when phi_J free fails and, as in the paper (phi = 0.8434 beside
    phi_J = 0.84335), picks the phi of Eq. (38): mu(rate) is fitted at ``phi_mu``, else at the
    table's phi nearest phi_J, phi_J_scaling or (last resort) the converged dilatancy fit's phi_J.
    """
    df = load_table(table)
    pts = hardcore_points(df, tol_sigma=tol_sigma, I_max=I_max, phi_J=phi_J)
    rule = (f"hard-core plateau: at each phi, rates from the lowest up whose B_p = p/rate^2 agrees "
            f"with the lowest-rate B_p within {tol_sigma:g} sigma, >= 2 rates, I <= {I_max:g}")  # fmt: skip
    none = f"no point of the table is in the hard-core limit by the rule: {rule}"
    if len(pts) == 0:  # Eqs. (29), (32) have nothing to fit; Eq. (38) needs no hard-core point
        dil = replace(fit_dilatancy(pts), message=none, rule=rule)
        fri = replace(fit_friction_phi(pts), message=none, rule=rule)
    else:
        dil = fit_dilatancy(pts)
        dil = replace(dil, rule=rule, message=f"{dil.message}; {DILATANCY_BIAS}")
        fri = replace(_friction_with_fallback(pts, phi_J, phi_J_scaling), rule=rule)
    if phi_mu is None:
        last = dil.value("phi_J") if dil.converged else None  # never an unconverged fit's
        target = next((v for v in (phi_J, phi_J_scaling, last)
                       if v is not None and np.isfinite(v)), None)  # fmt: skip
        if target is None:
            raise AnalysisError(none if len(pts) == 0 else
                                "cannot choose phi for mu(rate): give phi_mu or phi_J")  # fmt: skip
        phi_mu = nearest_phi(df, target)
    rate = fit_friction_rate(df, phi_mu)
    return {"dilatancy": dil, "friction_phi": fri, "friction_rate": rate}
