"""The iterated data selection of note [39] around one weighted LM fit (Sec. V A).

Selection: rows with rate <= rate_max, phi_min <= phi <= phi_max and |x| <= x_max, where
x = (phi - phi_J)/rate^(1/z nu) (Eq. 17) is computed from the current phi_J and 1/z nu; after each
fit the rows are selected again with the fitted values and the fit repeated until the selection no
longer changes. Used by :mod:`.scaling.fit` for the best fit and by :mod:`.scaling.bootstrap` for every replica.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import lsq
from ..table.load import ObservableData

_LENIENT_NFEV = 20  # evaluations per parameter for a replica: ~3x what a resolved one needs


def window_mask(data: ObservableData, rate_max=None, phi_min=None, phi_max=None) -> np.ndarray:
    """Rows with rate <= rate_max and phi_min <= phi <= phi_max (None: no cut)."""
    m = np.ones(len(data), bool)
    if rate_max is not None:
        m &= data.rate <= rate_max * (1 + 1e-9)
    if phi_min is not None:
        m &= data.phi >= phi_min - 1e-12
    if phi_max is not None:
        m &= data.phi <= phi_max + 1e-12
    return m


def select(phi, rate, base, phi_J, inv_znu, x_max) -> np.ndarray:
    """base & |x| <= x_max with x = (phi - phi_J)/rate^(1/z nu) (Eq. 17); x_max None: base."""
    if x_max is None:
        return base.copy()
    with np.errstate(all="ignore"):
        x = (phi - phi_J) * rate ** (-inv_znu)
    return base & (np.abs(x) <= x_max)


@dataclass
class Trial:
    """One fit with its selection: the state of the iteration when it stopped."""

    theta: np.ndarray
    chi2: float
    cov: np.ndarray
    ok: bool
    message: str
    sel: np.ndarray
    stable: bool = False
    iterations: int = 0
    boundary: int = 0  # points that flip in and out when the selection cycles; -1: never settled
    spread: float = 0.0  # largest change of a critical parameter over the cycle, in its errors

    @property
    def settled(self) -> bool:
        """Stable, or cycling over boundary points that move the critical parameters <= 1 sigma."""
        return self.stable or (
            self.boundary >= 0 and np.isfinite(self.spread) and self.spread <= 1.0
        )


def lm_fit(
    model, theta0, free, phi, ln_r, y, err, tol=1e-12, lenient=False
) -> tuple[np.ndarray, float, np.ndarray, bool, str]:
    """One weighted LM fit of the free parameters (:mod:`.lsq`): theta, chi2, cov, ok, message."""
    theta = np.array(theta0, float)

    def full(t):
        th = theta.copy()
        th[free] = t
        return th

    all_free = bool(free.all())  # then no column selection (a copy) per Jacobian
    err_col = err[:, None]

    def data_resid(t):
        return (model.value(full(t), phi, ln_r) - y) / err

    def data_jac(t):
        J = model.jacobian(full(t), phi, ln_r)
        return (J if all_free else J[:, free]) / err_col

    prior = getattr(model, "prior", None)
    prior = prior(theta) if prior is not None else None
    if prior is None:
        resid, jac = data_resid, data_jac
    else:  # penalised: the prior's residuals join the data's (chi2 below counts the data only)
        Jp_all = prior[1]  # the prior is linear, r = Jp theta: its Jacobian is one constant
        Jp = Jp_all if all_free else Jp_all[:, free]

        def resid(t):
            th = full(t)
            return np.concatenate([(model.value(th, phi, ln_r) - y) / err, Jp_all @ th])

        def jac(t):
            return np.vstack([data_jac(t), Jp])

    nan_cov = np.full((theta.size, theta.size), np.nan)
    nfev = (_LENIENT_NFEV if lenient else 100) * (int(free.sum()) + 1)
    res, ok, msg = lsq.solve(resid, jac, theta[free], tol=tol, lenient=lenient, max_nfev=nfev)
    if res is None:
        return theta, np.inf, nan_cov, False, msg
    th = full(res.x)
    with np.errstate(over="ignore"):
        r = res.fun[: phi.size]
        chi2 = float(r @ r)
    if not np.isfinite(chi2):
        return th, np.inf, nan_cov, False, msg
    with np.errstate(all="ignore"):
        c, why = lsq.covariance(jac(res.x))
    if c is None:  # a minimum, but not every direction is determined: no covariance
        return th, chi2, nan_cov, ok, why if ok else msg
    cov = np.zeros_like(nan_cov)
    cov[np.ix_(free, free)] = c
    return th, chi2, cov, ok, msg


def _fit_on(model, th0, free, data, ln_r, mask, it, tol=1e-12, need_cov=True) -> Trial:
    n_free = int(free.sum())
    if mask.sum() <= n_free:
        msg = f"too few points: {int(mask.sum())} selected for {n_free} free parameters"
        return Trial(th0, np.inf, np.full((th0.size,) * 2, np.nan), False, msg, mask, False, it)
    th, chi2, cov, ok, msg = lm_fit(
        model,
        th0,
        free,
        data.phi[mask],
        ln_r[mask],
        data.value[mask],
        data.error[mask],
        tol,
        lenient=not need_cov,
    )
    ok = ok and (not need_cov or bool(np.all(np.isfinite(cov))))
    return Trial(th, chi2, cov, ok, msg, mask, False, it)


def _settle_cycle(model, free, data, ln_r, cycle, members, last: Trial, it, opts) -> Trial:
    """Refit on the points common to every selection of a cycle; record how much they matter."""
    inter = np.logical_and.reduce(cycle)
    trial = _fit_on(model, last.theta, free, data, ln_r, inter, it, *opts)
    trial.boundary = int(np.logical_or.reduce(cycle).sum() - inter.sum())
    if trial.ok:
        core = slice(0, 4 if "omega_z" in model.names else 3)
        vals = np.array([m.theta[core] for m in members] + [trial.theta[core]])
        err = np.sqrt(np.abs(np.diag(trial.cov)[core]))
        use = free[core] & (err > 0)
        trial.spread = float(np.max(np.ptp(vals, axis=0)[use] / err[use])) if use.any() else 0.0
        trial.message = (
            f"selection cycles over {trial.boundary} point(s) at |x| ~ x_max (critical "
            f"parameters move by up to {trial.spread:.2g} sigma over the cycle); fitted "
            f"on the {int(inter.sum())} points common to the cycle"
        )
    return trial


def trial_rank(t: Trial, free) -> tuple:
    """The order in which a start search prefers its trials: converged, then settled, then the
    smallest chi2_dof (the fit's start search and each bootstrap replica choose alike)."""
    dof = int(t.sel.sum()) - int(np.sum(free))
    return (not t.ok, not t.settled, t.chi2 / dof if dof > 0 and np.isfinite(t.chi2) else np.inf)


def fit_with_selection(
    model, theta0, free, data, ln_r, base, x_max, max_iter, tol=1e-12, need_cov=True
) -> Trial:
    """Alternate fit and selection (note [39]) until the selection reproduces itself.

    Points right at |x| = x_max can flip in and out so that the selections cycle; the fit is then
    repeated on the points common to every selection of the cycle and the number of flipping
    points is recorded in ``boundary``. ``tol`` is LM's ftol = xtol = gtol; with ``need_cov``
    False (a bootstrap replica: it needs the parameters, not their covariance) a minimum counts
    as a fit even where the Jacobian is singular, and so does LM's evaluation limit.
    """
    theta = np.array(theta0, float)
    sel = select(data.phi, data.rate, base, theta[0], theta[2], x_max)
    seen: list[np.ndarray] = []
    fits: list[Trial] = []
    for it in range(1, max_iter + 1):
        seen.append(sel)
        trial = _fit_on(model, theta, free, data, ln_r, sel, it, tol, need_cov)
        fits.append(trial)
        if not trial.ok:
            return trial
        new = select(data.phi, data.rate, base, trial.theta[0], trial.theta[2], x_max)
        if np.array_equal(new, sel):
            trial.stable = True
            return trial
        k = next((i for i, m in enumerate(seen) if np.array_equal(m, new)), None)
        if k is not None:
            opts = (tol, need_cov)
            return _settle_cycle(model, free, data, ln_r, seen[k:], fits[k:], trial, it + 1, opts)
        theta, sel = trial.theta, new
    trial.message = f"selection not stable after {max_iter} iterations"
    trial.boundary = -1
    return trial
