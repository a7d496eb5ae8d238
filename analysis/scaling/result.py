"""The result of one scaling fit: parameters, errors, status and how the data were selected.

Status fields, each meaning one thing:

* ``converged``: the optimiser found a minimum with a finite, non-singular Jacobian (and the
  iterated selection of note [39] ended, stable or cycling); a converged fit always has errors.
* ``acceptable``: converged, the chi^2 p-value is at least ``P_ACCEPT``, the selection settled,
  1/z nu > 0 and, with free exponents, at least ``MIN_RATES`` rates among the points: the form
  describes the data in this window within their errors, and the exponents are its own.
* ``correction_resolved`` (corrections form only): omega/z > ``RESOLVED_SIGMA`` times its error
  (``resolved_by_errors``) and, where the omega/z profile was walked (a bootstrap fit), the
  profile's verdict is "determined" (``omega_z_verdict``, owned by
  :meth:`.scaling.profile.Profile.verdict`: Delta chi^2 rises by >= 1 on both sides inside
  [0, OMEGA_Z_OPEN]; else "bounded below", "bounded above" or "not determined"). A bootstrap
  that resolves omega/z on a flat valley (issue 39: p at rate_max 1e-3 of the N = 4096 campaign,
  omega/z 0.65 with chi^2 within 1.5 of its minimum from 0.35 to 1.3) is not enough.
* ``correction_needed`` (corrections form with the leading fit of the same window): the
  corrections form describes the window's data better than the leading form, its chi2_dof lower
  by more than ``NEEDED_GAIN`` times the scatter of a chi2_dof, sqrt(2/dof)
  (``correction_gain`` is that difference in those units). A correction can be resolved without
  being needed: with a weak correction the iterated |x| <= x_max selection lets the fit settle on
  a branch with a smaller 1/z nu, more points and a small omega/z that its bootstrap resolves
  (omega/z ~ 0.14 +- 0.03 against a truth of 0.45, q 0.37 against 0.42), while the leading fit
  describes the same window as well (chi2_dof 1.011 against 1.015).
* ``correction_determined``: resolved and not shown unneeded. The intervals span the leading
  fit's too (:meth:`FitResult.interval`) only where the correction is not resolved:
  joining the leading fit's intervals for every unneeded fit too made them cover the truth in
  77-91 % of the weak/narrow tables (0.68 wanted; ``benchmarks/bench_analysis_coverage.py``),
  so an unneeded fit keeps its bootstrap intervals and says what they may miss
  (:data:`.scaling.bootstrap.UNNEEDED_WARNING`).

Errors are ``"covariance"`` ((J^T J)^-1 of the best fit, linear propagation to the exponents) or,
after :func:`.scaling.bootstrap.bootstrap_fit`, ``"bootstrap"``: the central 68 % of the parametric
bootstrap replicas as ``X_lo``, ``X_hi`` and the half width ``X_err``; ``"none"`` for a fit that
did not converge (a bootstrap asked of it is skipped, and ``bootstrap_skipped`` says why).

Beside the statistical interval a fit carries what its rows were (``rows``: the rows left out
for unconverged errors and for finite size, and the realisation term, :mod:`.table.row_rules`), the same fit
without the realisation term where that term is active (``without``), the spread over analysis
choices where :func:`.scaling.systematics.with_systematics` measured it (``systematics``), and, where a
central value lies outside its own 68 % interval, the modes of its replicas
(:meth:`FitResult.multimodal`): such a parameter has no single interval to quote.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from ..finite import finite as _num
from ..table.load import ObservableData
from ..table.row_rules import describe_excluded, describe_rates
from .exponents import derived_exponents, derived_with_gradients

P_ACCEPT = 0.01  # chi2 p-value below this: the form (or the errors) fail in this window
#: with free exponents a fit needs this many distinct rates: with two, f1 absorbs what q and
#: 1/z nu should say (a synthetic N = 256 grid at 1e-3 and 3e-4: phi_J = 0.857 +- 0.005, truth
#: 0.842, at chi2/dof 0.24; the shipped table's rate_max 1e-4 under the finite-size rule)
MIN_RATES = 3
RESOLVED_SIGMA = 2.0  # omega/z this many errors above 0: the correction to scaling is resolved
#: the corrections form is needed where its chi2_dof is below the leading fit's by more than this
#: many sqrt(2/dof). Measured on coverage.py's tables, narrow window: strong correction 1.7-3.6
#: (the first 8 tables), weak -0.3 ... 0.9 in all 21 of 99 where the bootstrap resolved a wrong
#: omega/z (~0.14, truth 0.45)
NEEDED_GAIN = 1.0
DERIVED = ("beta", "y", "a", "omega_nu", "b")
_SHARED = ("phi_J", "q", "inv_znu", "beta", "y", "a")  # what both forms mean the same by
#: the top of the omega/z range the analysis explores (the profile's walk ends there): the upper
#: end of the interval of an unresolved correction, whose leading-form limit is omega/z -> inf
OMEGA_Z_OPEN = 5.0


@dataclass(frozen=True)
class FitResult:
    """One fit: parameters, errors, goodness of fit and how the data were selected."""

    observable: str
    model: str
    names: tuple
    params: np.ndarray
    stderr: np.ndarray
    cov: np.ndarray
    chi2: float
    n_points: int
    n_free: int
    converged: bool
    message: str
    warnings: tuple = ()
    fixed: tuple = ()
    rate_max: float | None = None
    x_max: float | None = None
    phi_min: float | None = None
    phi_max: float | None = None
    selection_stable: bool = False
    selection_settled: bool = False
    selection_iterations: int = 0
    n_dropped: int = 0
    selected: np.ndarray = field(default_factory=lambda: np.zeros(0, bool), repr=False)
    data: ObservableData | None = field(default=None, repr=False)
    spec: object = field(default=None, repr=False)  # the model object of :mod:`.scaling.models`
    boot: object = field(default=None, repr=False)  # a :class:`.scaling.bootstrap.Bootstrap`
    profile: object = field(
        default=None, repr=False
    )  # a :class:`.scaling.profile.Profile` (with boot)
    #: name -> :class:`.scaling.profile.Profile` along phi_J, q or 1/znu where its bootstrap
    #: distribution is far from Gaussian (issue 39); the intervals join their spans
    param_profiles: dict = field(default_factory=dict, repr=False)
    leading: object = field(default=None, repr=False)  # the leading fit of the same window
    #: end points of the start search other than the best: distinct minima (corrections form,
    #: another omega/z) from which every bootstrap replica starts too (:mod:`.scaling.bootstrap`)
    rivals: tuple = field(default=(), repr=False)
    term: object = field(
        default=None, repr=False
    )  # the :class:`.table.realisations.RealisationTerm`
    rows: dict = field(default_factory=dict, repr=False)  # what the row rules did (.rows)
    without: object = field(default=None, repr=False)  # the same fit without the realisation term
    systematics: dict | None = field(default=None, repr=False)  # .systematics.with_systematics
    jackknife: dict | None = field(default=None, repr=False)  # .jackknife.with_jackknife
    probe: dict | None = field(default=None, repr=False)  # .stability.with_selection_probe
    bootstrap_skipped: str | None = None  # why a bootstrap asked for was not run

    @property
    def dof(self) -> int:
        return self.n_points - self.n_free

    @property
    def chi2_dof(self) -> float:
        return self.chi2 / self.dof if self.dof > 0 else np.nan

    @property
    def chi2_pvalue(self) -> float:
        return float(stats.chi2.sf(self.chi2, self.dof)) if self.dof > 0 else np.nan

    @property
    def n_rates(self) -> int:
        """Distinct rates among the fitted points."""
        if self.data is None or not self.selected.any():
            return 0
        return int(np.unique(self.data.rate[self.selected]).size)

    @property
    def acceptable(self) -> bool:
        """Converged, p-value >= P_ACCEPT, selection settled, 1/z nu > 0 and, with q or 1/z nu
        free, at least MIN_RATES distinct rates among the points."""
        return bool(
            self.converged
            and self.selection_settled
            and self.chi2_pvalue >= P_ACCEPT
            and self.value("inv_znu") > 0
            and (self.n_rates >= MIN_RATES or {"q", "inv_znu"} <= set(self.fixed))
        )

    @property
    def resolved_by_errors(self) -> bool | None:
        """omega/z > RESOLVED_SIGMA errors above zero (None for forms without omega/z)."""
        if "omega_z" not in self.names:
            return None
        w = self.value("omega_z")  # with a bootstrap: its own interval (interval() asks this)
        e = self.boot.error("omega_z") if self.boot is not None else self.error("omega_z")
        return bool(self.converged and np.isfinite(e) and w > RESOLVED_SIGMA * e)

    @property
    def omega_z_verdict(self) -> dict | None:
        """The omega/z profile's verdict (:meth:`.scaling.profile.Profile.verdict`: verdict,
        bound, text), None where no profile was walked."""
        return None if self.profile is None else self.profile.verdict()

    @property
    def correction_resolved(self) -> bool | None:
        """Resolved by its errors and, where a profile was walked, determined by it (module doc;
        None for forms without omega/z)."""
        r = self.resolved_by_errors
        v = self.omega_z_verdict
        if r is None or v is None:
            return r
        return bool(r and v["verdict"] == "determined")

    @property
    def correction_gain(self) -> float | None:
        """(chi2_dof of the leading fit - this fit's) / sqrt(2 / dof): how much better the
        corrections form describes the window (None without a converged leading fit)."""
        lead = self.leading
        if "omega_z" not in self.names or lead is None or not lead.converged or self.dof <= 0:
            return None
        g = (lead.chi2_dof - self.chi2_dof) / np.sqrt(2.0 / self.dof)
        return float(g) if np.isfinite(g) else None

    @property
    def correction_needed(self) -> bool | None:
        """The corrections form beats the leading one by more than NEEDED_GAIN (None: no
        comparison; see the module docstring)."""
        g = self.correction_gain
        return None if g is None else bool(g > NEEDED_GAIN)

    @property
    def correction_determined(self) -> bool | None:
        """Resolved, and not shown unneeded by the leading fit (None for forms without
        omega/z): False means the fit may sit anywhere along the valley between the forms."""
        r = self.correction_resolved
        if r is None:
            return None
        return bool(r and self.correction_needed is not False)

    @property
    def spans_leading(self) -> bool:
        """Whether the intervals span the leading fit's too (see :meth:`interval`)."""
        return bool(
            self.boot is not None
            and self.leading is not None
            and self.leading.converged
            and self.correction_resolved is False
        )

    @property
    def errors(self) -> str:
        if self.boot is not None:
            return "bootstrap"
        return "covariance" if self.converged else "none"

    def multimodal(self) -> dict:
        """name -> its modes, for each parameter or exponent whose central value lies outside
        its own 68 % interval (bootstrap fits only): the replicas then fall into separate groups
        (:func:`modes`) and the quotable result is those groups, not an interval."""
        if self.boot is None or not self.converged:
            return {}
        out = {}
        for name in self.names + DERIVED:
            v, (lo, hi) = self.value(name), self.interval(name)
            if not (np.isfinite(v) and np.isfinite(lo) and np.isfinite(hi)) or lo <= v <= hi:
                continue
            col = self.boot.samples[:, self.boot.names.index(name)]
            out[name] = {"value": float(v), "lo": float(lo), "hi": float(hi), "modes": modes(col)}
        return out

    def value(self, name: str) -> float:
        if name in self.names:
            return float(self.params[self.names.index(name)])
        return self.derived.get(name, (np.nan, np.nan))[0]

    def error(self, name: str) -> float:
        """The symmetric error of a parameter or derived exponent (the half width of the
        bootstrap interval, widened by the omega/z profile, if any)."""
        if self.boot is not None:
            lo, hi = self.interval(name)
            return 0.5 * (hi - lo)
        if name in self.names:
            return float(self.stderr[self.names.index(name)])
        return self.derived.get(name, (np.nan, np.nan))[1]

    def interval(self, name: str) -> tuple[float, float]:
        """The 68 % interval: value +- covariance error, or the bootstrap percentiles joined
        with the range along the omega/z profile where Delta chi^2 <= 1 (:mod:`.scaling.profile`;
        every corrections fit with a profile, issue 39: the replicas, started at the best fit,
        need not explore a flat valley).

        Where the correction to scaling is not resolved (omega/z within ``RESOLVED_SIGMA`` of its
        errors of 0, or a profile that does not close), the data do not tell the corrections form
        from the leading one: the interval of phi_J, q, 1/z nu, beta, y and a is also joined with
        the leading fit's interval of the same window, and omega/z's reaches up to
        ``OMEGA_Z_OPEN`` (the leading form is omega/z -> inf; the coverage of these intervals was
        measured so, :mod:`.validation.coverage`)."""
        if self.boot is not None:
            lo, hi = self.boot.interval(name)
            for prof in (self.profile, *self.param_profiles.values()):
                if prof is not None:  # the valley the replicas may not reach
                    plo, phi = prof.span(name)
                    lo, hi = _finite(min, lo, plo), _finite(max, hi, phi)
            if self.correction_resolved is False:
                if self.spans_leading and name in _SHARED:
                    llo, lhi = self.leading.interval(name)
                    lo, hi = _finite(min, lo, llo), _finite(max, hi, lhi)
                elif name == "omega_z":  # towards the leading form, omega/z -> inf
                    hi = _finite(max, hi, OMEGA_Z_OPEN)
            return float(lo), float(hi)
        v, e = self.value(name), self.error(name)
        return v - e, v + e

    def as_dict(self) -> dict[str, float]:
        return dict(zip(self.names, map(float, self.params), strict=True))

    @property
    def derived(self) -> dict[str, tuple[float, float]]:
        """beta, y, a (and omega_nu, b for the corrections form) with their errors."""
        if not np.all(np.isfinite(self.params[:3])) or self.params[2] == 0 or self.params[1] == 2:
            return {}
        keys = ["q", "inv_znu"] + (["omega_z"] if "omega_z" in self.names else [])
        idx = [self.names.index(k) for k in keys]
        cov = self.cov[np.ix_(idx, idx)] if self.cov.size else np.full((3, 3), np.nan)
        w = self.params[3] if "omega_z" in self.names else None
        out = derived_exponents(self.params[1], self.params[2], cov, omega_z=w)
        if self.boot is not None:
            out = {k: (v, self.boot.error(k)) for k, (v, _) in out.items()}
        return out

    def to_dict(self) -> dict:
        """Flat JSON-ready dict: each parameter and exponent ``k`` with ``k_err``, ``k_lo``,
        ``k_hi`` (None where not determined: a fit that did not converge has no errors)."""
        out = {"observable": self.observable, "model": self.model, "errors": self.errors}
        coeffs: dict = {}
        for n in self.names + tuple(self.derived):
            target = coeffs if n[0] in "ab" and n[1:].isdigit() else out
            lo, hi = self.interval(n) if self.converged else (None, None)
            target[n] = _num(self.value(n))
            target[f"{n}_err"] = _num(self.error(n)) if self.converged else None
            target[f"{n}_lo"], target[f"{n}_hi"] = _num(lo), _num(hi)
        out.update(self._status_dict())
        out["coefficients"] = coeffs
        out.update(self._rows_dict())
        return out

    def _rows_dict(self) -> dict:
        """The rows record, the intervals without the realisation term, the systematic spread
        and the multimodal parameters (module doc)."""
        w = self.without
        without = None
        if w is not None:
            without = {"errors": w.errors, "converged": w.converged}
            for n in _SHARED + ("omega_z", "omega_nu"):
                if n in self.names + DERIVED and w.converged:
                    lo, hi = w.interval(n)
                    without[n] = {"value": _num(w.value(n)), "lo": _num(lo), "hi": _num(hi)}
        return {
            "rows": self.rows,
            "realisation_term": realisation_status(self.rows),
            "without_realisation": without,
            "systematic": self.systematics,
            "multimodal": self.multimodal(),
            "bootstrap_skipped": self.bootstrap_skipped,
        }

    def _status_dict(self) -> dict:
        b = self.boot
        return dict(n_rates=self.n_rates, min_rates=MIN_RATES,
            chi2=_num(self.chi2), dof=self.dof, chi2_dof=_num(self.chi2_dof),
            chi2_pvalue=_num(self.chi2_pvalue), p_accept=P_ACCEPT, n_points=self.n_points,
            converged=self.converged, acceptable=self.acceptable,
            correction_resolved=self.correction_resolved, resolved_sigma=RESOLVED_SIGMA,
            resolved_by_errors=self.resolved_by_errors,
            omega_z_verdict=None if self.profile is None else self.omega_z_verdict["verdict"],
            correction_needed=self.correction_needed, correction_gain=_num(self.correction_gain),
            needed_gain=NEEDED_GAIN, correction_determined=self.correction_determined,
            message=self.message, warnings=list(self.warnings), fixed=list(self.fixed),
            rate_max=_num(self.rate_max), x_max=_num(self.x_max), phi_min=_num(self.phi_min),
            phi_max=_num(self.phi_max), selection_stable=self.selection_stable,
            selection_settled=self.selection_settled,
            selection_iterations=self.selection_iterations, n_dropped=self.n_dropped,
            bootstrap=None if b is None else b.summary(),
            profile=None if self.profile is None else self.profile.summary(),
            parameter_profiles={k: {"points": int(p.omega_z.size), "lo": _num(p.span(k)[0]),
                                    "hi": _num(p.span(k)[1])}
                                for k, p in self.param_profiles.items()},  # fmt: skip
            spans_leading=self.spans_leading,
        )  # fmt: skip


MODE_MIN_WEIGHT = 0.15  #: a mode holds at least this fraction of the replicas


def modes(samples) -> list[dict]:
    """The modes of replica values: peaks of a Gaussian kernel density (0.7 of Silverman's
    bandwidth, which over-smooths two separate groups) holding at least MODE_MIN_WEIGHT of the
    replicas each, as value, weight and the range of their replicas."""
    x = np.asarray(samples, float)
    x = x[np.isfinite(x)]
    if x.size < 10 or np.ptp(x) == 0:
        return [{"value": float(np.median(x)), "weight": 1.0}] if x.size else []
    kde = stats.gaussian_kde(x, bw_method=lambda k: 0.7 * k.silverman_factor())
    grid = np.linspace(x.min(), x.max(), 512)
    d = kde(grid)
    peaks = [i for i in range(len(d)) if (i == 0 or d[i] > d[i - 1]) and
             (i == len(d) - 1 or d[i] >= d[i + 1])]  # fmt: skip
    cuts = [grid[0] - 1] + [grid[a + int(np.argmin(d[a:b + 1]))]
                            for a, b in zip(peaks[:-1], peaks[1:], strict=True)] + [grid[-1] + 1]  # fmt: skip
    out = []
    for i, p in enumerate(peaks):
        inside = (x > cuts[i]) & (x <= cuts[i + 1])
        w = float(inside.mean())
        if w >= MODE_MIN_WEIGHT:
            out.append({"value": float(grid[p]), "weight": w,
                        "range": [float(x[inside].min()), float(x[inside].max())]})  # fmt: skip
    return out


def realisation_status(rows: dict) -> str:
    """'measured', 'partly measured', 'assumed', 'unmeasured' or 'off' (from a rows record)."""
    r = rows.get("realisation") if rows else None
    if not r or r.get("source") == "off":
        return "off"
    n = r["rows"]
    if n["unmeasured"] == 0 and n["assumed"] == 0:
        return "measured" if n["measured"] + n["carried"] else "unmeasured"
    if n["measured"] + n["carried"] == 0:
        return "assumed" if n["assumed"] else "unmeasured"
    return "partly measured"


def rows_warnings(rows: dict, fit: FitResult) -> tuple:
    """What the row rules left out or could not measure, as warnings (see :mod:`.table.row_rules`)."""
    out = []
    u = rows["unconverged"]
    if u["n"]:
        out.append(f"{u['n']} row(s) with errors_converged = False left out "
                   f"({describe_excluded(u['at'])}); --include-unconverged keeps them")  # fmt: skip
    f = rows["finite_size"]
    if f.get("note"):
        out.append(f["note"])
    elif f["n"]:
        out.append(
            f"the finite-size rule L/xi >= {f['c']:g} (xi = A rate^(-1/z), {f['A_source']}; "
            f"1/z = {f['inv_z']:.3g} from {f['inv_z_source']}) left out {f['n']} row(s) of this "
            f"window: {describe_excluded(f['at'])}; --min-l-over-xi 0 keeps them"
        )
    r = rows["realisation"]
    n = r["rows"]
    if n["unmeasured"]:
        out.append(
            f"realisation term unmeasured for {n['unmeasured']} of {sum(n.values())} fitted rows "
            f"({describe_rates(r['unmeasured_at'])}): no state point of that N and rate range "
            "has two seeds, so the intervals there count the runs' own errors only (four N = 1024 "
            "realisations spread by 15-39 % near phi_J at 1e-5, docs/model.md); give "
            "--realisation-from TABLE or --realisation-scatter REL"
        )
    return tuple(out)


def with_derived(theta: np.ndarray, names: tuple) -> np.ndarray:
    """theta followed by the DERIVED exponents beta, y, a, omega_nu, b (NaN where undefined):
    one row of a bootstrap replica's or an omega/z profile point's samples."""
    q, s = theta[1], theta[2]
    w = theta[names.index("omega_z")] if "omega_z" in names else None
    extra = np.full(len(DERIVED), np.nan)
    if np.isfinite(q) and np.isfinite(s) and s != 0 and q != 2:
        d = derived_with_gradients(q, s, w)
        extra = np.array([d[k][0] if k in d else np.nan for k in DERIVED])
    return np.concatenate([theta, extra])


def unneeded_message(gain: float, errors: str) -> str:
    """What a resolved but unneeded correction to scaling means for the user."""
    return (
        f"converged; omega/z is resolved ({errors}) but the leading form describes this window "
        f"as well (chi2_dof lower by only {gain:.2g} sqrt(2/dof), needed: > {NEEDED_GAIN:g}), so "
        "the fit may sit on one branch of the valley between the forms, and its intervals, which "
        "describe that branch, may miss the truth: quote the leading fit of the window beside it"
    )


def open_profile_message(omega_z: float, err: float, verdict: str) -> str:
    """What a correction resolved by its bootstrap errors but not by its profile means."""
    return (
        f"converged, but the correction to scaling is not determined in this window: omega/z = "
        f"{omega_z:.3g} +- {err:.2g} (bootstrap) is beyond {RESOLVED_SIGMA:g} errors of 0, yet "
        f"the chi2 profile along omega/z does not rise by 1 on both sides: omega/z is {verdict}; "
        "the intervals of phi_J, q, 1/z nu and the exponents therefore span the omega/z profile "
        "and the leading fit too (FitResult.interval)"
    )


def unresolved_message(omega_z: float, err: float, errors: str) -> str:
    """What an unresolved correction to scaling means for the user."""
    tail = (
        "the intervals of phi_J, q, 1/z nu and the exponents therefore span the omega/z profile "
        "and the leading fit too, and omega/z's is open upwards (FitResult.interval)"
        if errors == "bootstrap"
        else "the covariance errors of phi_J, q and 1/z nu are then lower bounds (on synthetic "
        "tables such fits covered the truth in 20-45 % of cases, not 68 %); --bootstrap gives "
        "intervals that span the valley (68-75 % there)"
    )
    return (
        f"converged, but the correction to scaling is not resolved in this window: omega/z = "
        f"{omega_z:.3g} +- {err:.2g} ({errors}) is within {RESOLVED_SIGMA:g} errors of 0, so the "
        "corrections form is nearly degenerate with the leading one here and the fit may sit "
        f"anywhere along the valley between them; {tail}"
    )


def _finite(f, *vals) -> float:
    """f (min or max) over the finite ones of vals, NaN if none is."""
    vals = [v for v in vals if np.isfinite(v)]
    return f(vals) if vals else np.nan
