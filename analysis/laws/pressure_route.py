"""The constant-pressure route to the constitutive laws (Sec. III C, IV B; Eqs. 25, 26, 29, 34).

Runs at constant elastic normal pressure (``bagnoldwf`` ensemble "pressure") measure the packing
fraction phi(t); their table rows carry the steady-state mean ``phi`` with its error ``phi_err``,
and p, sigma, mu as at constant volume. With the inertial number I = rate/sqrt(p) (Eq. 24, n = 2,
units m_s = d_s = 1) the constitutive laws are fitted directly:

* dilatancy, Eq. (25): phi(I) = phi_J - C_phi I^a, fitted in phi with the effective error
  sqrt(phi_err^2 + (dphi/dI)^2 I_err^2), I_err = I p_err / (2 p);
* friction, Eq. (26): mu(I) = mu_J + C_mu I^b, with sqrt(mu_err^2 + (dmu/dI)^2 I_err^2);

giving a and b themselves, and beta = 2/a (Eq. 29), omega nu = b/a (Eq. 34). The window is
I <= I_max (1e-2, as Peyneau and Roux and the paper use); every row must be a constant-pressure
run (a ``phi_err`` column) in the hard-core limit the laws describe: that limit is the user's
claim, which this module cannot check from one rate per pressure.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .. import lsq
from ..errors import AnalysisError
from ..table.load import load_table
from .hardcore import I_MAX, LawFit

_EXPONENTS = np.linspace(0.05, 2.5, 50)  #: the grid that seeds LM for a and b
_RULE = "constant-pressure rows with I <= I_max; phi and mu fitted against I = rate/sqrt(p)"


def pressure_points(table, *, I_max: float = I_MAX) -> pd.DataFrame:
    """Rows of a constant-pressure table with I and I_err added, restricted to I <= I_max."""
    df = load_table(table)
    if "phi_err" not in df.columns:
        raise AnalysisError(
            "table has no 'phi_err' column: the constant-pressure route needs the measured mean "
            "phi and its error of constant-pressure runs (ensemble 'pressure')"
        )
    df["phi_err"] = pd.to_numeric(df["phi_err"], errors="coerce")
    ok = np.isfinite(df["p"]) & (df["p"] > 0) & (df["p_err"] > 0) & (df["phi_err"] > 0)
    df = df[ok].copy()
    df["I"] = df["rate"] / np.sqrt(df["p"])
    df["I_err"] = 0.5 * df["I"] * df["p_err"] / df["p"]
    return df[df["I"] <= I_max].sort_values("I").reset_index(drop=True)


def _power_law(x, y, ey, ex, sign: float, law: str, names: tuple, points) -> LawFit:
    """y = y0 + sign * C x^k with (y0, k, C) free, errors ey in y and ex in x (effective variance).

    Seeds: for each k on a grid the linear LS in (y0, C); then LM on all three, the effective
    error re-evaluated with the current slope (one refinement)."""
    nan = np.full(3, np.nan)
    if len(x) < 4:
        return LawFit(law, names, nan, nan, np.nan, len(x), False,
                      f"too few points ({len(x)}) for 3 parameters", points=points, rule=_RULE)  # fmt: skip

    def linear(k, e):
        return lsq.linear_fit(np.column_stack([np.ones_like(x), sign * x**k]), y, 1.0 / e)

    k0 = min(_EXPONENTS, key=lambda k: linear(k, ey)[1])
    (y00, C0), _ = linear(k0, ey)
    t = np.array([y00, k0, C0])
    msg, res = "not run", None
    for _ in range(2):  # effective errors from the slope at the current parameters
        slope = sign * t[2] * t[1] * x ** (t[1] - 1)
        e = np.sqrt(ey**2 + (slope * ex) ** 2)

        def resid(q, e=e):
            return (q[0] + sign * q[2] * x ** q[1] - y) / e

        def jac(q, e=e):
            g = x ** q[1]
            return (
                np.column_stack([np.ones_like(x), sign * q[2] * g * np.log(x), sign * g])
                / e[:, None]
            )

        res, ok, msg = lsq.solve(resid, jac, t, max_nfev=2000, tol=1e-12)
        if res is None:
            return LawFit(
                law, names, nan, nan, np.nan, len(x), False, msg, points=points, rule=_RULE
            )
        t = res.x
    cov, why = lsq.covariance(jac(t))
    ok = ok and cov is not None and t[1] > 0 and t[2] > 0
    err = np.full(3, np.nan) if cov is None else np.sqrt(np.abs(np.diag(cov)))
    return LawFit(law, names, t, err, float(res.fun @ res.fun), len(x), ok,
                  msg if cov is not None else why, points=points, rule=_RULE)  # fmt: skip


def fit_dilatancy_I(points: pd.DataFrame) -> LawFit:
    """Eq. (25): phi = phi_J - C_phi I^a; derived beta = 2/a (Eq. 29, Bagnoldian n = 2)."""
    x, ex = points["I"].to_numpy(float), points["I_err"].to_numpy(float)
    y, ey = points["phi"].to_numpy(float), points["phi_err"].to_numpy(float)
    f = _power_law(x, y, ey, ex, -1.0, "dilatancy_I", ("phi_J", "a", "C_phi"), points)
    if np.isfinite(f.params[1]) and f.params[1] > 0:
        a, ea = f.params[1], f.stderr[1]
        f.derived["beta"] = (2.0 / a, 2.0 * ea / a**2)
    return f


def fit_friction_I(points: pd.DataFrame) -> LawFit:
    """Eq. (26): mu = mu_J + C_mu I^b."""
    x, ex = points["I"].to_numpy(float), points["I_err"].to_numpy(float)
    y, ey = points["mu"].to_numpy(float), points["mu_err"].to_numpy(float)
    return _power_law(x, y, ey, ex, +1.0, "friction_I", ("mu_J", "b", "C_mu"), points)


def pressure_route(table, *, I_max: float = I_MAX) -> dict[str, LawFit]:
    """Both laws from one constant-pressure table, and omega nu = b/a (Eq. 34) on the friction fit
    (errors of a and b combined as independent: they come from different observables)."""
    pts = pressure_points(table, I_max=I_max)
    dil, fr = fit_dilatancy_I(pts), fit_friction_I(pts)
    a, ea = dil.params[1], dil.stderr[1]
    b, eb = fr.params[1], fr.stderr[1]
    if np.all(np.isfinite([a, b])) and a > 0:
        fr.derived["omega_nu"] = (b / a, abs(b / a) * np.hypot(ea / a, eb / b))
    return {"dilatancy": dil, "friction": fr}
