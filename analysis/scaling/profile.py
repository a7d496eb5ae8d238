"""The chi^2 profile of a corrections fit along omega/z, which widens its bootstrap intervals.

Where the correction to scaling is weak, chi^2 has a long, flat valley in omega/z: towards
omega/z -> 0 the correction merges with the leading form, towards omega/z >> 1 it drops out, and
phi_J, q and 1/z nu move with omega/z along the valley. Bootstrap replicas started at the best fit
stay in its part of the valley, so their intervals are narrow where the data do not decide
(coverage 0.4-0.55 on synthetic tables with a weak correction in a narrow window).

:func:`omega_profile` walks the valley: from the best fit, omega/z steps up and down by a factor
``exp(STEP)`` and at each value the other free parameters are refitted (same model, window,
f2 prior and the best fit's selection of points, held fixed so that every Delta chi^2 compares
the same points), by continuation from the neighbour, until the penalised chi^2
(data plus prior) is ``STOP`` above the best fit or omega/z leaves [0, ``OMEGA_Z_MAX``]; then
each point is refitted from its neighbours' parameters, upwards and downwards, keeping the lower
chi^2 (continuation from one side can stay on a branch of higher chi^2). The
intervals of a bootstrap fit are then the union of the bootstrap interval and the range every
parameter and exponent takes along the profile where Delta chi^2 <= 1 (:meth:`Profile.span`,
which interpolates to the crossing of that level between two points), for every corrections
fit with a profile, resolved or not (issue 39: a bootstrap interval of beta that missed half of
a valley along which chi^2 moved by less than 1).

A walk that finds chi2 below the fit's (the start search missed part of the valley) starts the
fit again there (:mod:`.scaling.fit`); where that restart does not converge and the fit stays
more than ``LEVEL`` above the profile's minimum, omega/z is *not determined* by this fit.

The verdict on omega/z (:meth:`Profile.verdict`, issue 39) is this module's: omega/z is
*determined* only where the profile rises by at least 1 (``LEVEL``) on both sides of its minimum
inside the physical range [``OMEGA_Z_LINEAR``, ``OMEGA_Z_MAX``] (towards omega/z -> 0 the
correction merges with the leading amplitude through diverging f2 coefficients: what raises
chi^2 there is the f2 prior, not the data; on synthetic tables without any correction 5 of 12
profiles "closed" there); where it rises on one side only it is *bounded below* (or *above*)
by the end of its Delta chi^2 <= 1 interval, where it rises on neither side *not determined*.
A correction the bootstrap resolves but whose profile is open is not resolved
(:attr:`.scaling.result.FitResult.correction_resolved`), so the headline rule, the report and the
CLI all take their "determined" from here.

Why the union is honest in both regimes: for a Gaussian likelihood the profile in omega/z moves
a parameter X by at most rho sigma_X within Delta chi^2 <= 1 (rho its correlation with omega/z),
so the union is the bootstrap interval itself where the correction is resolved; where it is not,
the walk reaches the part of the valley the replicas miss. Measured by
``benchmarks/bench_analysis_coverage.py`` (see :mod:`.validation.coverage`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..finite import finite as _num
from .result import DERIVED, OMEGA_Z_OPEN, with_derived
from .selection import fit_with_selection

STEP = 0.15  # ln omega/z per profile step (below OMEGA_Z_LINEAR: steps of that size, linear)
OMEGA_Z_LINEAR = 0.02
OMEGA_Z_MAX = OMEGA_Z_OPEN  # a correction rate^(omega/z) beyond this is gone within a decade
STOP = 4.0  # Delta chi^2 at which a direction of the walk ends (the 2-sigma profile level)
LEVEL = 1.0  # Delta chi^2 of the 68 % profile region
MAX_STEPS = 40  # per direction
_TOL = 1e-10


@dataclass(frozen=True)
class Profile:
    """Points of the omega/z profile: omega/z, Delta chi^2 and every parameter and exponent."""

    names: tuple  # parameter names followed by DERIVED
    omega_z: np.ndarray
    delta_chi2: np.ndarray
    samples: np.ndarray  # (points, len(names))
    #: how far the fit's own chi2 lies above the profile's minimum (0: the fit is its minimum;
    #: more: the walk found a lower valley, and :mod:`.scaling.fit` starts the fit again there)
    fit_excess: float = 0.0

    def span(self, name: str, level: float = LEVEL) -> tuple[float, float]:
        """Smallest and largest value of ``name`` over the profile where Delta chi^2 <= level:
        the points inside, and the crossings of the level between a point inside and its
        neighbour outside (sqrt(Delta chi^2) interpolated linearly in omega/z, exact for a
        parabolic profile, and the parameters linearly)."""
        if name not in self.names:
            return np.nan, np.nan
        o = np.argsort(self.omega_z)
        d = self.delta_chi2[o]
        col = self.samples[o, self.names.index(name)]
        inside = d <= level
        vals = list(col[inside])
        for i in np.flatnonzero(inside[:-1] != inside[1:]):
            r1, r2 = np.sqrt(d[i]), np.sqrt(d[i + 1])
            t = (np.sqrt(level) - r1) / (r2 - r1)
            vals.append(col[i] + t * (col[i + 1] - col[i]))
        vals = np.array(vals)
        vals = vals[np.isfinite(vals)]
        return (float(vals.min()), float(vals.max())) if vals.size else (np.nan, np.nan)

    def omega_z_interval(self, level: float = LEVEL) -> tuple[float, float]:
        """The profile-likelihood interval of omega/z, {omega/z : Delta chi^2 <= level}."""
        return self.span("omega_z", level)

    def open_ends(self, level: float = LEVEL) -> list[str]:
        """The ends of the walk that stopped still inside the 68 % region (omega/z at 0 or
        OMEGA_Z_MAX, or a refit that failed): there the interval is a bound, not an estimate."""
        order = np.argsort(self.omega_z)
        d = self.delta_chi2[order]
        out = []
        if d[0] <= level:
            out.append("low")
        if d[-1] <= level:
            out.append("high")
        return out

    def verdict(self, level: float = LEVEL) -> dict:
        """What the profile says of omega/z (the rule of the module doc, its one owner):
        ``determined`` where Delta chi^2 has risen by at least ``level`` at both ends of the walk
        inside [OMEGA_Z_LINEAR, OMEGA_Z_MAX] (below OMEGA_Z_LINEAR only the f2 prior can raise
        it: the low end is then the last point at or above OMEGA_Z_LINEAR); ``bounded below`` (by
        the low end of the Delta chi^2 <= level interval) where it has risen at the low end only,
        ``bounded above`` at the high end only, ``not determined`` at neither. ``text`` says it
        in words, with the bound."""
        if self.fit_excess > level:  # the fit is not its profile's minimum (fit.py tried it)
            w0 = float(self.omega_z[int(np.argmin(self.delta_chi2))])
            return {"verdict": "not determined", "bound": None,
                    "text": f"not determined: the fit lies {self.fit_excess:.2g} in chi2 above its "
                            f"profile's minimum at omega/z = {w0:.3g}, from which a free fit does "
                            "not converge"}  # fmt: skip
        o = np.argsort(self.omega_z)
        w, d = self.omega_z[o], self.delta_chi2[o]
        i0 = int(np.argmin(d))
        # below OMEGA_Z_LINEAR the correction merges with the leading amplitude only through
        # diverging f2 coefficients, which the f2 prior penalises: a rise there is the prior's
        phys = np.flatnonzero(w[:i0] >= OMEGA_Z_LINEAR)
        ends = [side for side, closed in (("low", phys.size > 0 and d[phys[0]] >= level),
                                          ("high", i0 < d.size - 1 and d[-1] >= level))
                if not closed]  # fmt: skip
        lo, hi = self.omega_z_interval(level)
        if not ends:
            kind, bound, text = "determined", None, f"determined: [{lo:.3g}, {hi:.3g}]"
        elif ends == ["high"]:
            kind, bound = "bounded below", lo
            text = (f"bounded below by {lo:.3g} (Delta chi2 stays below {level:g} up to "
                    f"{hi:.3g}, where the walk ended)")  # fmt: skip
        elif ends == ["low"]:
            kind, bound = "bounded above", hi
            text = (f"bounded above by {hi:.3g} (Delta chi2 stays below {level:g} down to "
                    f"{lo:.3g}, where the walk ended)")  # fmt: skip
        elif self.omega_z.size == 1:
            kind, bound = "not determined", None
            text = (f"not determined (no profile beyond the best fit's omega/z = {lo:.3g}: the "
                    f"walk stays inside [0, {OMEGA_Z_MAX:g}])")  # fmt: skip
        else:
            kind, bound = "not determined", None
            text = (f"not determined (Delta chi2 stays below {level:g} over the whole walk, "
                    f"{lo:.3g} to {hi:.3g})")  # fmt: skip
        return {"verdict": kind, "bound": _num(bound), "text": text}

    def summary(self) -> dict:
        lo, hi = self.omega_z_interval()
        v = self.verdict()
        return {"points": int(self.omega_z.size), "omega_z_lo": _num(lo), "omega_z_hi": _num(hi),
                "level": LEVEL, "open_ends": self.open_ends(), "verdict": v["verdict"],
                "bound": v["bound"], "text": v["text"]}  # fmt: skip


def penalised_chi2(spec, theta, chi2: float) -> float:
    """The objective the fit minimises: data chi^2 plus the f2 prior's (:mod:`.scaling.models`)."""
    prior = getattr(spec, "prior", None)
    p = prior(theta) if prior is not None else None
    return float(chi2 + (0.0 if p is None else p[0] @ p[0]))


def _next(w: float, direction: int) -> float:
    if w < OMEGA_Z_LINEAR or (direction < 0 and w * np.exp(-STEP) < OMEGA_Z_LINEAR):
        return w + direction * OMEGA_Z_LINEAR * np.exp(-STEP)
    return w * np.exp(direction * STEP)


def _sweep(rows: list, spec, free, data, ln_r, selected, iw: int) -> list:
    """The lower envelope of the walk's branches: each point (ordered by omega/z) refitted from
    its neighbour's parameters, upwards then downwards, keeping the lower chi^2. Continuation
    from the best fit alone can stay on a branch of higher chi^2 while the walk the other way
    finds a lower one (a profile on no correction at all jumped by 5 between two branches)."""
    rows = list(rows)
    for order in (range(1, len(rows)), range(len(rows) - 2, -1, -1)):
        for i in order:
            j = i - 1 if order.step == 1 else i + 1
            theta = rows[j][2].copy()
            theta[iw] = rows[i][0]
            t = fit_with_selection(spec, theta, free, data, ln_r, selected, None, 1, _TOL,
                                   need_cov=False)  # fmt: skip
            if t.ok and np.all(np.isfinite(t.theta)):
                chi2 = penalised_chi2(spec, t.theta, t.chi2)
                if chi2 < rows[i][1] - 1e-9:
                    rows[i] = (rows[i][0], chi2, t.theta)
    return rows


def _walk(fit, name: str, step_of, inside) -> Profile:
    """The profile of ``fit`` along its parameter ``name`` (the other free parameters refitted on
    the fit's selection): from the best fit, values ``step_of(w, +-1)`` while ``inside(w)``, each
    direction until Delta chi^2 > STOP or MAX_STEPS, then the two-way sweep (:func:`_sweep`)."""
    spec, data = fit.spec, fit.data
    ln_r = np.log(data.rate)
    iw = spec.names.index(name)
    free = np.array([k not in fit.fixed for k in spec.names])
    free[iw] = False
    best = penalised_chi2(spec, fit.params, fit.chi2)
    rows = [(fit.params[iw], best, fit.params.copy())]
    for direction in (1, -1):
        theta, w = fit.params.copy(), float(fit.params[iw])
        for _ in range(MAX_STEPS):
            w = step_of(w, direction)
            if not inside(w):
                break
            theta = theta.copy()
            theta[iw] = w
            t = fit_with_selection(
                spec, theta, free, data, ln_r, fit.selected, None, 1, _TOL, need_cov=False
            )
            if not (t.ok and np.all(np.isfinite(t.theta))):
                break
            theta = t.theta
            chi2 = penalised_chi2(spec, theta, t.chi2)
            rows.append((w, chi2, theta))
            if chi2 - best > STOP:
                break
    rows = _sweep(sorted(rows, key=lambda r: r[0]), spec, free, data, ln_r, fit.selected, iw)
    omega = np.array([r[0] for r in rows])
    chi2 = np.array([r[1] for r in rows])
    delta = chi2 - chi2.min()  # the walk may find a lower valley than the best fit's
    samples = np.array([with_derived(r[2], fit.names) for r in rows])  # as the replicas'
    return Profile(fit.names + DERIVED, omega, delta, samples, float(best - chi2.min()))


def omega_profile(fit) -> Profile | None:
    """The profile of ``fit`` (a converged corrections fit with omega/z free), or None."""
    if (fit.model != "corrections" or not fit.converged or "omega_z" in fit.fixed
            or fit.spec is None or fit.data is None):  # fmt: skip
        return None
    return _walk(fit, "omega_z", _next, lambda w: 0.0 <= w <= OMEGA_Z_MAX)


#: a free parameter's bootstrap distribution is far from Gaussian beyond these (its replicas'
#: skewness and excess kurtosis): on the shipped N = 4096 fits most narrow windows' phi_J, q or
#: 1/znu have a skewness of 2-9 and a kurtosis of 10-80 (single replicas run off along a valley)
NON_GAUSSIAN_SKEW, NON_GAUSSIAN_KURTOSIS = 1.0, 4.0
PROFILED = ("phi_J", "q", "inv_znu")  #: the free parameters a non-Gaussian bootstrap profiles
STEP_SIGMA = 0.25  #: the step of such a profile, in the parameter's covariance error


def non_gaussian(samples: np.ndarray) -> bool:
    """Whether replicas are far from Gaussian (module constants; at least 10 finite ones)."""
    from scipy import stats  # only where a bootstrap asks

    x = np.asarray(samples, float)
    x = x[np.isfinite(x)]
    if x.size < 10 or np.ptp(x) == 0:
        return False
    return bool(abs(stats.skew(x)) > NON_GAUSSIAN_SKEW or stats.kurtosis(x) > NON_GAUSSIAN_KURTOSIS)


def parameter_profiles(fit, boot) -> dict:
    """name -> the chi2 profile along each free parameter of :data:`PROFILED` whose bootstrap
    distribution is far from Gaussian (issue 39), in steps of STEP_SIGMA of its covariance
    error; the intervals join each one's Delta chi^2 <= 1 span as they join the omega/z one's."""
    if not fit.converged or fit.spec is None or fit.data is None or boot is None:
        return {}
    out = {}
    for name in PROFILED:
        if name in fit.fixed or name not in fit.names or name not in boot.names:
            continue
        e = float(fit.stderr[fit.names.index(name)])
        if not (np.isfinite(e) and e > 0) or not non_gaussian(
            boot.samples[:, boot.names.index(name)]
        ):
            continue
        out[name] = _walk(fit, name, lambda w, d, e=e: w + d * STEP_SIGMA * e, lambda w: True)
    return out


def lower_minimum(prof: Profile | None, tol: float) -> np.ndarray | None:
    """The parameters at the profile's minimum where it lies more than ``tol`` below the fit's
    chi2 (the start search missed that valley), else None."""
    if prof is None or not prof.fit_excess > tol:
        return None
    k = int(np.argmin(prof.delta_chi2))
    n = len(prof.names) - len(DERIVED)
    return np.array(prof.samples[k, :n], float)
