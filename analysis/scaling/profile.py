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
(data plus prior) is ``STOP`` above the best fit or omega/z leaves [0, ``OMEGA_Z_MAX``]. The
intervals of a bootstrap fit are then the union of the bootstrap interval and the range every
parameter and exponent takes along the profile where Delta chi^2 <= 1 (:meth:`Profile.span`,
which interpolates to the crossing of that level between two points).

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

    def summary(self) -> dict:
        lo, hi = self.omega_z_interval()
        return {"points": int(self.omega_z.size), "omega_z_lo": _num(lo), "omega_z_hi": _num(hi),
                "level": LEVEL, "open_ends": self.open_ends()}  # fmt: skip


def penalised_chi2(spec, theta, chi2: float) -> float:
    """The objective the fit minimises: data chi^2 plus the f2 prior's (:mod:`.scaling.models`)."""
    prior = getattr(spec, "prior", None)
    p = prior(theta) if prior is not None else None
    return float(chi2 + (0.0 if p is None else p[0] @ p[0]))


def _next(w: float, direction: int) -> float:
    if w < OMEGA_Z_LINEAR or (direction < 0 and w * np.exp(-STEP) < OMEGA_Z_LINEAR):
        return w + direction * OMEGA_Z_LINEAR * np.exp(-STEP)
    return w * np.exp(direction * STEP)


def omega_profile(fit) -> Profile | None:
    """The profile of ``fit`` (a converged corrections fit with omega/z free), or None."""
    if (fit.model != "corrections" or not fit.converged or "omega_z" in fit.fixed
            or fit.spec is None or fit.data is None):  # fmt: skip
        return None
    spec, data = fit.spec, fit.data
    ln_r = np.log(data.rate)
    iw = spec.names.index("omega_z")
    free = np.array([k not in fit.fixed for k in spec.names])
    free[iw] = False
    best = penalised_chi2(spec, fit.params, fit.chi2)
    rows = [(fit.params[iw], best, fit.params.copy())]
    for direction in (1, -1):
        theta, w = fit.params.copy(), float(fit.params[iw])
        for _ in range(MAX_STEPS):
            w = _next(w, direction)
            if not 0.0 <= w <= OMEGA_Z_MAX:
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
    omega = np.array([r[0] for r in rows])
    chi2 = np.array([r[1] for r in rows])
    delta = chi2 - chi2.min()  # the walk may find a lower valley than the best fit's
    samples = np.array([with_derived(r[2], fit.names) for r in rows])  # as the replicas'
    return Profile(fit.names + DERIVED, omega, delta, samples)
