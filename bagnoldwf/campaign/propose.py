"""The closed loop's planner: from a campaign's table and a fit to the next rate's state points.

Pure (pandas and numpy; the fit comes from the analysis package, the cost from a callable), so
every rule below is tested on synthetic tables. The rules follow the paper's practice (Sec. IV,
Fig. 1), where the window of phi shrinks with the rate so that the scaling variable
x = (phi - phi_J) / rate^(1/znu) stays small, and the strain per run grows near phi_J:

* **Placement.** At the new rate R the points cover |x| <= x_max + dx_J, where
  dx_J = phi_J_err / R^(1/znu) widens the window by the uncertainty of phi_J, with a spacing of
  ``dx`` in x. A phi that already has a chain at the next larger rate is reused (its run continues
  that chain); new phi values fill the gaps wider than 1.5 dx.
* **Chains.** A new phi gets the (cheap) runs at every larger rate of the store's ladder, the
  largest from a random start, so the protocol of Sec. II holds: each run starts from the end
  state of the next larger rate at the same phi. Their strains are the store's median strain at
  that rate.
* **Strain.** The relative error of a mean falls like (strain (1 - discard))^-1/2:
  err_rel^2 = C / (N strain (1 - discard)) with C = 2 tau var N / mean^2 (tau in strain). C is
  measured at the store point nearest in x at each of the two lowest rates that have one, and
  carried to R by the power law C ~ rate^s between them (s clipped to [S_MIN, S_MAX]; with one
  rate, s = 0). The larger of p and sigma sets the strain, which is then clipped to the bounds.
* **Sampling.** The sample interval is half the autocorrelation time (in strain) of the nearest
  point, scaled like C, and at most strain (1 - discard) / TARGET_SAMPLES: coarser sampling than
  tau loses no information and keeps run files small.
* **Budget.** With a CPU budget, the points of largest |x| go first (with the ancestors that only
  they needed), until the proposal fits.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..model import ParameterError, Params

if TYPE_CHECKING:  # tables are DataFrames; pandas itself costs the CLI half a second to import
    import pandas as pd

S_MIN, S_MAX = -1.0, 0.5  #: clip of the fitted exponent of C(rate) (see the module docstring)
TARGET_SAMPLES = 400  #: kept samples per run at least, for the autocorrelation estimate
PHI_DECIMALS = 5  #: proposed phi values are rounded to this many decimals
MIN_FIT_POINTS = 8  #: the narrowest rate window a fit is tried in holds at least this many rows


class ProposalError(ValueError):
    """A proposal that cannot be made: the message says what is missing."""


@dataclass(frozen=True)
class FitUsed:
    """The phi_J and 1/(z nu) the proposal rests on, and where they came from."""

    phi_J: float
    phi_J_err: float
    inv_znu: float
    inv_znu_err: float
    source: str


@dataclass(frozen=True)
class ProposedRun:
    """One run: phi at ``rate`` for ``strain``, from the end state named ``start`` (None: random)."""

    phi: float
    rate: float
    strain: float
    x: float
    start: str | None
    cpu_s: float
    sample_strain: float
    role: str  #: "window" (a point of the new rate) or "ancestor" (a larger-rate link of a chain)


@dataclass(frozen=True)
class Proposal:
    fit: FitUsed
    rate: float
    runs: tuple[ProposedRun, ...]
    dropped: tuple[float, ...] = ()  #: phi values left out for the budget, largest |x| first
    notes: tuple[str, ...] = field(default=())

    @property
    def cpu_s(self) -> float:
        return float(sum(r.cpu_s for r in self.runs))

    def as_dict(self) -> dict:
        return {
            "fit": asdict(self.fit),
            "rate": self.rate,
            "runs": [asdict(r) for r in self.runs],
            "cpu_s": self.cpu_s,
            "dropped": list(self.dropped),
            "notes": list(self.notes),
        }


def x_of(phi, rate, phi_J: float, inv_znu: float):
    """The scaling variable x = (phi - phi_J) / rate^(1/znu) of Eq. (11)."""
    return (np.asarray(phi, float) - phi_J) / np.asarray(rate, float) ** inv_znu


def window_phis(
    fit: FitUsed, rate: float, x_max: float, dx: float, existing: list[float]
) -> list[float]:
    """phi values covering |x| <= x_max + phi_J_err / rate^(1/znu) at ``rate``, spacing dx in x.

    ``existing`` are the phi values with a chain at the next larger rate; those inside the window
    are kept and new values fill every gap wider than 1.5 dx (and the edges)."""
    if not (x_max > 0 and dx > 0):
        raise ProposalError(f"x_max and dx must be > 0, got x_max={x_max}, dx={dx}")
    scale = rate**fit.inv_znu
    half = x_max + fit.phi_J_err / scale
    lo, hi = fit.phi_J - half * scale, fit.phi_J + half * scale
    inside = sorted(p for p in existing if lo - 1e-12 <= p <= hi + 1e-12)
    step = dx * scale
    marks = [lo - step, *inside, hi + step]  # virtual neighbours, so the edges get filled too
    out = list(inside)
    for a, b in zip(marks[:-1], marks[1:], strict=True):
        gap = b - a
        if gap > 1.5 * step:
            k = math.ceil(gap / step) - 1
            out += [a + (j + 1) * gap / (k + 1) for j in range(k)]
    out = [round(p, PHI_DECIMALS) for p in out if lo - 1e-12 <= p <= hi + 1e-12]
    return sorted(set(out))


def error_constant(row: pd.Series, discard: float) -> float:
    """C = err_rel^2 N strain (1 - discard), the larger of p and sigma (see the module doc)."""
    kept = float(row["strain"]) * (1.0 - discard)
    c = [
        (float(row[f"{o}_err"]) / float(row[o])) ** 2 * float(row["N"]) * kept
        for o in ("p", "sigma")
        if float(row[o]) > 0
    ]
    return max(c) if c else math.nan


def _nearest(table: pd.DataFrame, fit: FitUsed, phi: float, rate: float) -> pd.Series:
    """The row at ``rate`` nearest to phi in x."""
    sub = table[np.isclose(table["rate"], rate, rtol=1e-9)]
    xs = x_of(sub["phi"], rate, fit.phi_J, fit.inv_znu)
    return sub.iloc[int(np.argmin(np.abs(xs - x_of(phi, rate, fit.phi_J, fit.inv_znu))))]


def statistics_at(
    table: pd.DataFrame, fit: FitUsed, phi: float, rate: float, discard: float
) -> tuple[float, float, str]:
    """(C, tau in strain, how) carried from the store's nearest points to (phi, rate)."""
    rates = sorted({float(r) for r in table["rate"]})
    low = [r for r in rates if r >= rate * (1 - 1e-9)][:2] or rates[:2]
    x = float(x_of(phi, rate, fit.phi_J, fit.inv_znu))
    rows = [_nearest(table, fit, fit.phi_J + x * r**fit.inv_znu, r) for r in low]
    cs = [error_constant(r, discard) for r in rows]
    taus = [max(float(r["tau_p"]), float(r["tau_sigma"])) for r in rows]
    s = 0.0
    if len(rows) == 2 and all(np.isfinite(cs)) and min(cs) > 0:
        s = math.log(cs[0] / cs[1]) / math.log(low[0] / low[1])
        s = min(max(s, S_MIN), S_MAX)
    scale = (rate / low[0]) ** s
    how = f"from phi={float(rows[0]['phi']):g} at rate {low[0]:g}, C ~ rate^{s:.2f}"
    return cs[0] * scale, taus[0] * scale, how


def strain_for(
    C: float, N: int, target_err: float, discard: float, bounds: tuple[float, float]
) -> float:
    """The strain that gives relative error ``target_err`` when err_rel^2 = C/(N strain (1-f))."""
    if not (0 < target_err < 1):
        raise ProposalError(f"target_err must be in (0, 1), got {target_err}")
    if not np.isfinite(C) or C <= 0:
        return bounds[1]
    s = C / (N * (1.0 - discard) * target_err**2)
    return float(min(max(s, bounds[0]), bounds[1]))


def sample_interval(tau: float, strain: float, discard: float) -> float:
    """Half the autocorrelation time, and at least TARGET_SAMPLES kept samples (strain units)."""
    most = strain * (1.0 - discard) / TARGET_SAMPLES
    if not np.isfinite(tau) or tau <= 0:
        return most
    return float(min(0.5 * tau, most))


def _chain_phis(table: pd.DataFrame, rate: float) -> list[float]:
    return sorted({float(p) for p in table.loc[np.isclose(table["rate"], rate), "phi"]})


@dataclass(frozen=True)
class Settings:
    """What the user asks of a proposal, validated when built; ``bagnoldwf propose`` and
    ``sweep --closed-loop`` generate their options from these fields (SETTINGS_HELP).

    x_max: the window |x| <= x_max; dx: the spacing of the points in x; target_err: the
    relative error on p and sigma each run gets the strain for; budget_cpu: CPU seconds the
    proposal may cost (None: no limit); strain_min, strain_max: the bounds of a run's strain;
    discard: the fraction of a run discarded before averaging (the store's plan sets it)."""

    x_max: float = 0.5
    dx: float = 0.1
    target_err: float = 0.03
    budget_cpu: float | None = None
    strain_min: float = 0.5
    strain_max: float = 40.0
    discard: float = 0.2

    def __post_init__(self):
        for name in ("x_max", "dx", "strain_min", "strain_max"):
            _check_positive(name, getattr(self, name), "> 0")
        if not (_is_number(self.target_err) and 0 < self.target_err < 1):
            raise ParameterError("target_err", self.target_err, "0 < target_err < 1")
        if self.budget_cpu is not None:
            _check_positive("budget_cpu", self.budget_cpu, "> 0 CPU s")
        if self.strain_min > self.strain_max:
            raise ParameterError(
                "strain_min", self.strain_min, f"<= strain_max ({self.strain_max!r})"
            )
        if not (_is_number(self.discard) and 0 <= self.discard < 1):
            raise ParameterError("discard", self.discard, "0 <= discard < 1")

    @property
    def strain_bounds(self) -> tuple[float, float]:
        return (self.strain_min, self.strain_max)


#: one line of help per Settings field the command line offers (discard is the store's)
SETTINGS_HELP = {
    "x_max": "window |x| <= x_max",
    "dx": "spacing of the points in x",
    "target_err": "relative error on p and sigma each run is given the strain for",
    "strain_min": "least strain of a run",
    "strain_max": "most strain of a run",
    "budget_cpu": "CPU seconds the proposal may cost",
}


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _check_positive(name: str, v, allowed: str) -> None:
    if not (_is_number(v) and v > 0):
        raise ParameterError(name, v, allowed)


def propose(
    table: pd.DataFrame,
    fit: FitUsed,
    rate: float,
    base: Params,
    cost: Callable[[Params, bool], float],
    settings: Settings = Settings(),
) -> Proposal:
    """The runs of the next rate ``rate`` (and the ancestors new phi values need), see module doc.

    ``base`` carries N, seed, dt, Q and the other parameters the runs share; ``cost(params,
    random_start)`` is the estimated CPU seconds of one run."""
    if table.empty:
        raise ProposalError("the store has no finished runs to propose from")
    ladder = sorted({float(r) for r in table["rate"] if float(r) > rate * (1 + 1e-9)}, reverse=True)
    if not ladder:
        raise ProposalError(
            f"rate {rate:g} is not below the store's rates (smallest {table['rate'].min():g}): "
            "the closed loop proposes the next smaller rate"
        )
    parent_rate = ladder[-1]
    phis = window_phis(fit, rate, settings.x_max, settings.dx, _chain_phis(table, parent_rate))
    have = {
        (round(float(p), 6), float(r)) for p, r in zip(table["phi"], table["rate"], strict=True)
    }
    groups = [_runs_for(table, fit, phi, rate, ladder, have, base, cost, settings) for phi in phis]
    order = sorted(range(len(phis)), key=lambda k: -abs(groups[k][0].x))
    dropped: list[float] = []
    if settings.budget_cpu is not None:
        total = sum(r.cpu_s for g in groups for r in g)
        for k in order:
            if total <= settings.budget_cpu:
                break
            total -= sum(r.cpu_s for r in groups[k])
            dropped.append(phis[k])
    runs = [r for k, g in enumerate(groups) if phis[k] not in dropped for r in g]
    notes = (
        f"phi spacing {settings.dx * rate**fit.inv_znu:.3g} (dx = {settings.dx} in x); window "
        f"|x| <= {settings.x_max} widened by phi_J_err to "
        f"{settings.x_max + fit.phi_J_err / rate**fit.inv_znu:.3g}",
    )
    return Proposal(fit, rate, tuple(runs), tuple(dropped), notes)


def _runs_for(table, fit, phi, rate, ladder, have, base, cost, st: Settings) -> list[ProposedRun]:
    """The run at (phi, rate) first, then its missing ancestors from the largest rate down."""

    def params(r, strain, sample):
        return Params(**{**base.as_dict(), "phi": phi, "rate": r, "strain": strain,
                         "sample_strain": sample, "discard": st.discard})  # fmt: skip

    missing = [r for r in ladder if (round(phi, 6), r) not in have]
    # a chain has no gaps: once a rate is missing, every smaller rate of the ladder is run too
    if missing:
        missing = ladder[ladder.index(missing[0]) :]
    ancestors = []
    for r in missing:
        strain = float(np.median(table.loc[np.isclose(table["rate"], r), "strain"]))
        C, tau, _ = statistics_at(table, fit, phi, r, st.discard)
        p = params(r, strain, sample_interval(tau, strain, st.discard))
        random_start = r == ladder[0]
        ancestors.append((p, random_start))
    C, tau, _how = statistics_at(table, fit, phi, rate, st.discard)
    strain = strain_for(C, base.N, st.target_err, st.discard, st.strain_bounds)
    main = params(rate, strain, sample_interval(tau, strain, st.discard))
    parent = params(ladder[-1], 1.0, 1e-3).name
    out = [ProposedRun(phi, rate, strain, float(x_of(phi, rate, fit.phi_J, fit.inv_znu)), parent,
                       cost(main, False), main.sample_strain, "window")]  # fmt: skip
    for p, rs in ancestors:
        start = None if rs else params(ladder[ladder.index(p.rate) - 1], 1.0, 1e-3).name
        x = float(x_of(phi, p.rate, fit.phi_J, fit.inv_znu))
        out.append(ProposedRun(phi, p.rate, p.strain, x, start, cost(p, rs), p.sample_strain,
                               "ancestor"))  # fmt: skip
    return out


def fit_from_table(table: pd.DataFrame, x_max: float, observable: str = "p") -> FitUsed:
    """The leading fit, Eq. (11), in the narrowest rate window that holds MIN_FIT_POINTS rows and
    converges (rate_max from the smallest rate upward), with |x| <= x_max."""
    from bagnold_analysis.fit import fit_scaling  # on use: scipy, not at the CLI's start-up

    rates = sorted({float(r) for r in table["rate"]})
    tried = []
    for rmax in rates:
        n = int((table["rate"] <= rmax * (1 + 1e-9)).sum())
        if n < MIN_FIT_POINTS:
            continue
        f = fit_scaling(table, observable, "leading", rate_max=rmax, x_max=x_max, drop_invalid=True)
        tried.append(f"rate_max {rmax:g}: {f.message}")
        err = f.error("phi_J"), f.error("inv_znu")
        if f.converged and all(np.isfinite(err)):
            return FitUsed(
                f.value("phi_J"), err[0], f.value("inv_znu"), err[1],
                f"leading fit of {observable}, Eq. (11), rate_max {rmax:g}, x_max {x_max:g}, "
                f"{int(f.selected.sum())} points, chi2/dof {f.chi2_dof:.3g}",
            )  # fmt: skip
    raise ProposalError(
        "no leading fit converged on the store's table ("
        + ("; ".join(tried) or f"fewer than {MIN_FIT_POINTS} rows")
        + "): give --phi-J and --inv-znu"
    )
