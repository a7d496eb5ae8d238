"""Weighted least squares shared by the scaling fits and the hard-core laws.

Residuals are r = (model - data)/error, so chi^2 = r.r and, with the errors taken as absolute
(honest statistical errors, ``curve_fit(absolute_sigma=True)``), the covariance of the parameters
is (J^T J)^-1 with J = dr/dtheta. Neither function raises on numerical trouble: they say what
went wrong in a message, so that a caller can report it on its result.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

SINGULAR_RCOND = 1e-10  # of the column-normalised Jacobian: below this a direction is undetermined
DECREMENT_TOL = 1.0  # chi2 closer than this to its minimum (Gauss-Newton estimate): the point is
# inside the 68 % region (delta chi2 = 1), so the optimisation error is below the statistical one
RESTARTS = 2


def _lm(resid, jac, x0, tol, nfev):
    with np.errstate(all="ignore"):
        try:
            return least_squares(
                resid, x0, jac=jac, method="lm", x_scale="jac", ftol=tol, xtol=tol, gtol=tol,
                max_nfev=nfev,
            )  # fmt: skip
        except (ValueError, np.linalg.LinAlgError) as exc:
            return f"LM failed: {exc}"


def newton_decrement(J, r) -> float:
    """The chi^2 decrease a Gauss-Newton step would bring, |J dx|^2 with J dx = -r projected."""
    with np.errstate(all="ignore"):
        J, r = np.asarray(J, float), np.asarray(r, float)
        if not (np.all(np.isfinite(J)) and np.all(np.isfinite(r))):
            return np.inf
        norms = np.linalg.norm(J, axis=0)
        norms[norms == 0] = 1.0
        dx, *_ = np.linalg.lstsq(J / norms, r, rcond=None)
        return float(np.sum(((J / norms) @ dx) ** 2))


def solve(resid, jac, x0, *, max_nfev: int | None = None, tol: float = 1e-12, lenient=False):
    """Levenberg-Marquardt from ``x0``: (result or None, converged, message).

    ``result`` is scipy's OptimizeResult (None when LM raised); ``converged`` is False when LM
    stopped without meeting a tolerance or ended at non-finite residuals or parameters.
    ``lenient``: running out of evaluations counts as converged (a bootstrap replica creeping
    along the flat valley of an undetermined parameter sits on its floor; where along it is
    exactly what the replicas must sample).
    """
    x0 = np.asarray(x0, float)
    with np.errstate(all="ignore"):
        r0 = resid(x0)
    if not np.all(np.isfinite(r0)):
        return None, False, "model not finite at the starting values"
    nfev = max_nfev or 100 * (x0.size + 1)
    restart = 0
    for restart in range(RESTARTS + 1):  # noqa: B007  (a restart resets LM's damping)
        res = _lm(resid, jac, x0, tol, nfev)
        if isinstance(res, str):
            return None, False, res
        if not (np.all(np.isfinite(res.fun)) and np.all(np.isfinite(res.x))):
            return res, False, "LM ended at non-finite values"
        if res.status != 0 or lenient or newton_decrement(jac(res.x), res.fun) < DECREMENT_TOL:
            break
        x0 = res.x
    if res.status == 0:
        dec = newton_decrement(jac(res.x), res.fun)
        if dec < DECREMENT_TOL or lenient:
            return (
                res,
                True,
                (
                    f"converged (LM reached its evaluation limit {restart + 1} time(s) along a flat, "
                    f"curved valley; chi2 is within {dec:.2g} of its minimum, inside the 68 % region)"
                ),
            )
    if res.status <= 0:
        return res, False, f"LM did not converge: {res.message}"
    return res, True, "converged"


def covariance(J) -> tuple[np.ndarray | None, str]:
    """(J^T J)^-1 through the column-normalised Jacobian, or (None, why) when it is singular.

    Normalising the columns first makes the condition test independent of the parameters' units.
    """
    J = np.asarray(J, float)
    if not np.all(np.isfinite(J)):
        return None, "Jacobian not finite"
    norms = np.linalg.norm(J, axis=0)
    if np.any(norms == 0):
        return None, "singular Jacobian: a parameter does not affect the model"
    Jn = J / norms
    try:
        _, s, vt = np.linalg.svd(Jn, full_matrices=False)
    except np.linalg.LinAlgError as exc:
        return None, f"Jacobian SVD failed: {exc}"
    if s[-1] < SINGULAR_RCOND * s[0]:
        cond = s[0] / s[-1] if s[-1] > 0 else np.inf
        return None, (
            f"singular Jacobian (condition {cond:.1e}): parameters not determined by the "
            "data in this window"
        )
    # (Jn^T Jn)^-1 = V S^-2 V^T from the SVD itself: inverting Jn^T Jn, whose condition is the
    # square of Jn's, can fail (or lose every digit) where Jn is merely ill-conditioned
    return (vt.T / s**2) @ vt / np.outer(norms, norms), "ok"


def linear_fit(A, rhs, w) -> tuple[np.ndarray, float]:
    """Exact weighted linear least squares: coefficients c minimising |w (A c - rhs)|^2, and chi^2."""
    Aw = np.asarray(A, float) * np.asarray(w, float)[:, None]
    bw = np.asarray(rhs, float) * w
    c, *_ = np.linalg.lstsq(Aw, bw, rcond=None)
    return c, float(np.sum((Aw @ c - bw) ** 2))
