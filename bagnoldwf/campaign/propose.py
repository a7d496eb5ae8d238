"""The closed loop's planner: from a campaign's table and a fit to the next rate's state points.

Pure (pandas and numpy; the fit comes from the analysis package, the cost from a callable), so
every rule below is tested on synthetic tables. The rules follow the paper's practice (Sec. IV,
Fig. 1), where the window of phi shrinks with the rate so that the scaling variable
x = (phi - phi_J) / rate^(1/znu) stays small, and the strain per run grows near phi_J:

* **Placement.** At the new rate R the points cover |x| <= x_max around every phi_J of the fit's
  band (phi_J +- its error, widened to hold its systematic interval over the analysis choices,
  ``FitUsed.phi_J_band``), with a spacing of ``dx`` in x. A phi that already has a chain at the
  next larger rate is reused (its run continues that chain); new phi values fill the gaps wider
  than 1.5 dx. A run the store already holds (a second pass at a rate it has) is not proposed
  again.
* **Chains.** A new phi gets the (cheap) runs at every larger rate of the store's ladder, the
  largest from a random start, so the protocol of Sec. II holds: each run starts from the end
  state of the next larger rate at the same phi. Their strains are the store's median strain at
  that rate.
* **Strain.** The relative error of a mean falls like (strain (1 - discard))^-1/2:
  err_rel^2 = C / (N strain (1 - discard)) with C = 2 tau var N / mean^2 (tau in strain). C is
  measured at the store point nearest in x at each of the two lowest rates that have one, and
  carried to R by the power law C ~ rate^s between them (s clipped to [S_MIN, S_MAX]; with one
  rate, s = 0). The larger of p and sigma sets the strain, which is then clipped to the bounds.
* **Converged errors.** A run's error counts as converged only when its kept series spans
  ``stats.TAU_RESOLVED`` (50) autocorrelation times (``stats.estimate``), and the fits leave the
  rest out. So every run, an ancestor too, gets at least CONVERGED_MARGIN x 50 tau / (1 - discard)
  of strain, tau (in strain) carried from the nearest point as C is: a run planned for its error
  alone (a point far above phi_J, whose relative error is small) would otherwise be too short
  for its error to be trusted, and its CPU wasted.
* **Sampling.** The sample interval is half the autocorrelation time (in strain) of the nearest
  point, scaled like C, and at most strain (1 - discard) / TARGET_SAMPLES: coarser sampling than
  tau loses no information and keeps run files small.
* **Budget.** With a CPU budget, the points of largest |x| go first (with the ancestors that only
  they needed), until the proposal fits.
* **The fit.** Only an acceptable fit, whose phi_J error fits inside the window it would place;
  on a coarse first grid a widened window or the paper's exponents, said so (:mod:`.planfit`).
* **System size.** N at the new rate is the smallest of the store's N x 4^k with L/xi >= c
  (``min_l_over_xi``; xi = A rate^(-1/z) of ``bagnold_analysis.table.finite_size``, L at phi_J): a
  chain at a new N starts at the largest rate of the ladder, as every chain does.
* **Seeds.** The ``seed_points`` points nearest phi_J (4 by default) get a second seed, an
  independent chain from its own random start, so that the realisation scatter is measured where
  it is largest; a third where the scatter measured at that N (``bagnold_analysis.table.realisations``)
  exceeds the target error, which more strain cannot reach. With ``seed_points = 0``: one seed,
  and a second at every point where the measured scatter exceeds the target error.

(About 510 lines: the rules above are one concept, how one proposal is placed, each a few small
functions; the fit it rests on is planfit.py's.)
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..model import ParameterError, Params
from ..stats import TAU_RESOLVED
from .planfit import MIN_FIT_POINTS, FitUsed, ProposalError, check_window, fit_from_table

__all__ = ["FitUsed", "MIN_FIT_POINTS", "ProposalError", "Proposal", "ProposedRun", "Settings",
           "check_given", "check_rate", "fit_from_table", "propose"]  # fmt: skip

if TYPE_CHECKING:  # tables are DataFrames; pandas itself costs the CLI half a second to import
    import pandas as pd

S_MIN, S_MAX = -1.0, 0.5  #: clip of the fitted exponent of C(rate) (see the module docstring)
TARGET_SAMPLES = 400  #: kept samples per run at least, for the autocorrelation estimate
#: a run's kept strain is at least this times TAU_RESOLVED tau (the tau carried from a neighbour
#: is itself uncertain, and a short series underestimates it)
CONVERGED_MARGIN = 1.5
PHI_DECIMALS = 5  #: proposed phi values are rounded to this many decimals
#: the widest window the planner places: the scaling forms are expansions in x (the paper fits
#: |x| <= 0.4 and shows its collapse out to |x| = 1)
X_MAX_MOST = 2.0
#: N is chosen from N_base * 4^k up to this (the paper's N)
MAX_N = 262144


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
    N: int = 0  #: the system size (0: the base Params' N)
    seed: int = 1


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
    """phi values covering |x| <= x_max around fit.phi_J_band at ``rate``, spacing dx in x.

    ``existing`` are the phi values with a chain at the next larger rate; those inside the window
    are kept and new values fill every gap wider than 1.5 dx (and the edges)."""
    if not (x_max > 0 and dx > 0):
        raise ProposalError(f"x_max and dx must be > 0, got x_max={x_max}, dx={dx}")
    scale = rate**fit.inv_znu
    band_lo, band_hi = fit.phi_J_band
    lo, hi = band_lo - x_max * scale, band_hi + x_max * scale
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


def long_enough(strain: float, tau: float, st: Settings) -> float:
    """``strain``, raised to :func:`converged_strain` of ``tau`` within ``st.strain_max``."""
    return min(max(strain, converged_strain(tau, st.discard)), st.strain_max)


def converged_strain(tau: float, discard: float) -> float:
    """The least strain whose kept part spans CONVERGED_MARGIN x TAU_RESOLVED autocorrelation
    times ``tau`` (strain units), so that the run's error counts as converged (module doc); 0
    where tau is unknown."""
    if not np.isfinite(tau) or tau <= 0:
        return 0.0
    return float(CONVERGED_MARGIN * TAU_RESOLVED * tau / (1.0 - discard))


def sample_interval(tau: float, strain: float, discard: float) -> float:
    """Half the autocorrelation time, and at least TARGET_SAMPLES kept samples (strain units)."""
    most = strain * (1.0 - discard) / TARGET_SAMPLES
    if not np.isfinite(tau) or tau <= 0:
        return most
    return float(min(0.5 * tau, most))


def _chain_phis(table: pd.DataFrame, rate: float, N: int, seed: int) -> list[float]:
    """The phi with a run at ``rate``, N and seed: the chains a new rate continues."""
    m = np.isclose(table["rate"], rate) & (_col(table, "N", N) == N)
    m &= _col(table, "seed", seed) == seed
    return sorted({float(p) for p in table.loc[m, "phi"]})


def _col(table: pd.DataFrame, name: str, default) -> np.ndarray:
    """A column of the table, or ``default`` for every row where it has none."""
    if name in table.columns:
        return table[name].fillna(default).to_numpy()
    return np.full(len(table), default)


#: the largest 1/(z nu) taken as given: the paper's is 0.32 and the fits of this project give
#: 0.3-0.6; a window at 1/z nu = 2 is already a point at any rate below 1e-2
INV_ZNU_MOST = 2.0


def check_given(phi_J, inv_znu) -> None:
    """phi_J and 1/(z nu) given instead of fitted: finite, 0 < phi_J < 1, 0 < inv_znu <=
    INV_ZNU_MOST."""
    if not (_is_number(phi_J) and 0 < phi_J < 1):
        raise ParameterError("phi_J", phi_J, "a finite number, 0 < phi_J < 1")
    if not (_is_number(inv_znu) and 0 < inv_znu <= INV_ZNU_MOST):
        raise ParameterError(
            "inv_znu", inv_znu, f"a finite number, 0 < inv_znu <= {INV_ZNU_MOST:g}"
        )


def check_rate(rate) -> None:
    """A rate the planner can place points at: a finite number with 0 < rate < 1 (1/tau_e)."""
    if not (_is_number(rate) and 0 < rate < 1):
        raise ParameterError("rate", rate, "a finite number, 0 < rate < 1 (1/tau_e)")


@dataclass(frozen=True)
class Settings:
    """What the user asks of a proposal, validated when built; ``bagnoldwf propose`` and
    ``sweep --closed-loop`` generate their options from these fields (SETTINGS_HELP).

    x_max: the window |x| <= x_max; dx: the spacing of the points in x; target_err: the
    relative error on p and sigma each run gets the strain for; budget_cpu: CPU seconds the
    proposal may cost (None: no limit); strain_min, strain_max: the bounds of a run's strain;
    discard: the fraction of a run discarded before averaging (the store's plan sets it);
    min_l_over_xi: the finite-size rule L/xi >= c by which N is chosen at the new rate (0: the
    store's N; the default is bagnold_analysis.table.finite_size.MIN_L_OVER_XI, which a test checks);
    max_N: the largest N the planner proposes; seed_points: how many points nearest phi_J get
    more seeds (0: only where the measured realisation scatter asks for them)."""

    x_max: float = 0.5
    dx: float = 0.1
    target_err: float = 0.03
    budget_cpu: float | None = None
    strain_min: float = 0.5
    strain_max: float = 40.0
    discard: float = 0.2
    min_l_over_xi: float = 2.5
    max_N: int = MAX_N
    seed_points: int = 4

    def __post_init__(self):
        for name in ("x_max", "dx", "strain_min", "strain_max"):
            _check_positive(name, getattr(self, name), "> 0")
        if self.x_max > X_MAX_MOST:
            raise ParameterError("x_max", self.x_max, f"0 < x_max <= {X_MAX_MOST:g}")
        if self.dx > self.x_max:
            raise ParameterError("dx", self.dx, f"0 < dx <= x_max ({self.x_max!r})")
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
        if not (_is_number(self.min_l_over_xi) and self.min_l_over_xi >= 0):
            raise ParameterError("min_l_over_xi", self.min_l_over_xi, ">= 0 (0: the store's N)")
        if not (isinstance(self.max_N, int) and not isinstance(self.max_N, bool)
                and self.max_N >= 2):  # fmt: skip
            raise ParameterError("max_N", self.max_N, "an integer >= 2")
        if not (isinstance(self.seed_points, int) and not isinstance(self.seed_points, bool)
                and self.seed_points >= 0):  # fmt: skip
            raise ParameterError("seed_points", self.seed_points, "an integer >= 0")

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
    "min_l_over_xi": "choose N at the new rate as the smallest with L/xi >= this (0: the store's N)",
    "max_N": "the largest N the planner proposes",
    "seed_points": "the points nearest phi_J that get a second seed (a third where the measured "
    "realisation scatter exceeds the target error; 0: a second at every point only then)",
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
    random_start)`` is the estimated CPU seconds of one run. Refused (ProposalError): a rate not
    below the store's, a fit whose phi_J error exceeds the window it would place
    (:func:`.planfit.check_window`); a rate that is not a finite number in (0, 1) is a
    ParameterError."""
    check_rate(rate)
    if table.empty:
        raise ProposalError("the store has no finished runs to propose from")
    ladder = sorted({float(r) for r in table["rate"] if float(r) > rate * (1 + 1e-9)}, reverse=True)
    if not ladder:
        raise ProposalError(
            f"rate {rate:g} is not below the store's rates (smallest {table['rate'].min():g}): "
            "the closed loop proposes the next smaller rate"
        )
    check_window(fit, rate, settings.x_max)
    N, n_note = choose_N(fit, rate, base.N, settings)
    phis = window_phis(fit, rate, settings.x_max, settings.dx,
                       _chain_phis(table, ladder[-1], N, base.seed))  # fmt: skip
    seeds, s_note = choose_seeds(table, N, rate, base.seed, settings)
    near = set(sorted(phis, key=lambda ph: abs(ph - fit.phi_J))[: settings.seed_points])
    have = set(zip(_col(table, "N", base.N), np.round(table["phi"].to_numpy(float), 6),
                   table["rate"].to_numpy(float), _col(table, "seed", base.seed), strict=True))  # fmt: skip
    groups = []
    for phi in phis:
        bases = [dataclasses.replace(base, N=N, seed=sd)
                 for sd in (seeds if phi in near or not settings.seed_points else [base.seed])]  # fmt: skip
        groups.append([r for b in bases
                       for r in _runs_for(table, fit, phi, rate, ladder, have, b, cost, settings)])  # fmt: skip
    runs, dropped = _within_budget(groups, phis, fit, rate, settings.budget_cpu)
    band = fit.phi_J_band
    notes = (
        f"phi spacing {settings.dx * rate**fit.inv_znu:.3g} (dx = {settings.dx} in x); window "
        f"|x| <= {settings.x_max} around phi_J in [{band[0]:.5f}, {band[1]:.5f}] (its error"
        + (" and systematic interval" if fit.phi_J_sys is not None else "") + ")",
        n_note, s_note,
        *([f"the fit is a fallback ({fit.fallback}): {fit.source}"] if fit.fallback else []),
        *_extrapolation(fit, rate),
    )  # fmt: skip
    return Proposal(fit, rate, tuple(runs), tuple(dropped), notes)


def _extrapolation(fit: FitUsed, rate: float) -> list[str]:
    """A note where the window is placed more than a decade below the fit's smallest rate."""
    if fit.rate_min is None or rate * 10 >= fit.rate_min:
        return []
    return [f"the fit rests on rates >= {fit.rate_min:g} (the store's rows below are outside its "
            f"window or left out by the row rules): the window at {rate:g} extrapolates "
            f"{math.log10(fit.rate_min / rate):.1f} decades in rate"]  # fmt: skip


def _within_budget(groups, phis, fit, rate, budget) -> tuple[list, list]:
    """The runs of the groups (one per phi) that fit the budget, dropping the largest |x| first."""
    order = sorted(
        range(len(phis)), key=lambda k: -abs(x_of(phis[k], rate, fit.phi_J, fit.inv_znu))
    )
    dropped: list[float] = []
    if budget is not None:
        total = sum(r.cpu_s for g in groups for r in g)
        for k in order:
            if total <= budget:
                break
            total -= sum(r.cpu_s for r in groups[k])
            dropped.append(phis[k])
    return [r for k, g in enumerate(groups) if phis[k] not in dropped for r in g], dropped


def _xi(fit: FitUsed, rate: float) -> tuple[float, float, float]:
    """(xi, A, 1/z) at ``rate`` for the fit: A and 1/z as the fit carries them, else the
    analysis' default A at 1/z = (1/z nu) nu."""
    from bagnold_analysis.table.finite_size import (  # scipy
        NU,
        correlation_length,
        default_amplitude,
    )

    inv_z = fit.inv_z if fit.inv_z is not None else fit.inv_znu * NU
    A = fit.xi_amplitude if fit.xi_amplitude is not None else default_amplitude(inv_z)
    return float(correlation_length(rate, A, inv_z)), A, inv_z


def choose_N(fit: FitUsed, rate: float, N0: int, st: Settings) -> tuple[int, str]:
    """The smallest N of N0 * 4^k (k >= 0, at most max_N) with L/xi >= min_l_over_xi at
    ``rate`` and phi_J, L = sqrt(N 1.1624 / phi) (bagnold_analysis.table.finite_size.box_side), and
    what was chosen and why."""
    if st.min_l_over_xi == 0:
        return N0, f"N = {N0} (the store's; the finite-size rule is off)"
    from bagnold_analysis.table.finite_size import box_side  # on use: scipy

    xi, A, inv_z = _xi(fit, rate)
    N = N0
    while box_side(N, fit.phi_J) / xi < st.min_l_over_xi and N * 4 <= st.max_N:
        N *= 4
    lx = float(box_side(N, fit.phi_J) / xi)
    why = (f"N = {N}: the smallest of {N0} x 4^k with L/xi >= {st.min_l_over_xi:g} at rate "
           f"{rate:g} (xi = {A:.3g} rate^-{inv_z:.3g} = {xi:.3g} d_s, L/xi = {lx:.2g})")  # fmt: skip
    if lx < st.min_l_over_xi:
        why += f"; even max_N = {N} falls short: these runs are not finite-size safe"
    if N != N0:
        why += f"; every new chain at N = {N} runs from the largest rate of the store's ladder"
    return N, why


def choose_seeds(table, N: int, rate: float, seed: int, st: Settings) -> tuple[list[int], str]:
    """The seeds of the points that get more than one (module doc, **Seeds**): with
    ``seed_points`` k > 0, those of the k points nearest phi_J, [seed, seed + 1], and seed + 2
    where the realisation scatter measured at this N exceeds the target error (the value at the
    smallest measured rate, a lower bound at a smaller one, as the scatter grows when the rate
    falls); with k = 0, those of every point, [seed] or [seed, seed + 1] by the same test.
    And what was chosen and why."""
    from bagnold_analysis.table.realisations import measure  # on use: scipy

    cells = [c for obs in ("p", "sigma") for c in measure(table, obs).cells if c.N == N]
    k, target = st.seed_points, st.target_err
    where = f"the {k} points nearest phi_J" if k else "every point"
    if not cells:
        if not k:
            return [seed], (f"realisation scatter at N = {N} unmeasured (no state point there has "
                            "two seeds): one seed per point; a second seed near phi_J would "
                            "measure it")  # fmt: skip
        return [seed, seed + 1], (f"a second seed (seed {seed + 1}) at {where}: the realisation "
                                  f"scatter at N = {N} is unmeasured (no state point there has "
                                  "two seeds yet)")  # fmt: skip
    low = min(c.rate for c in cells)
    s = max(c.s for c in cells if c.rate == low)
    measured = f"the realisation scatter at N = {N}, rate {low:g} is {s:.2g}"
    if s > target:
        extra = [seed + 1, seed + 2] if k else [seed + 1]
        what = f"seeds {seed + 1} and {seed + 2}" if k else f"a second seed (seed {seed + 1})"
        return [seed, *extra], (f"{what} at {where}: {measured}, above the target error "
                                f"{target:g} that more strain would reach")  # fmt: skip
    if k:
        return [seed, seed + 1], (f"a second seed (seed {seed + 1}) at {where}: {measured}, "
                                  f"within the target error {target:g}")  # fmt: skip
    return [seed], f"one seed: {measured}"


def _runs_for(table, fit, phi, rate, ladder, have, base, cost, st: Settings) -> list[ProposedRun]:
    """The run at (phi, rate) first, then its missing ancestors from the largest rate down."""

    def params(r, strain, sample):
        return Params(**{**base.as_dict(), "phi": phi, "rate": r, "strain": strain,
                         "sample_strain": sample, "discard": st.discard})  # fmt: skip

    missing = [r for r in ladder if (base.N, round(phi, 6), r, base.seed) not in have]
    # a chain has no gaps: once a rate is missing, every smaller rate of the ladder is run too
    if missing:
        missing = ladder[ladder.index(missing[0]) :]
    ancestors = []
    for r in missing:
        strain = float(np.median(table.loc[np.isclose(table["rate"], r), "strain"]))
        C, tau, _ = statistics_at(table, fit, phi, r, st.discard)
        strain = long_enough(strain, tau, st)
        p = params(r, strain, sample_interval(tau, strain, st.discard))
        random_start = r == ladder[0]
        ancestors.append((p, random_start))
    C, tau, _how = statistics_at(table, fit, phi, rate, st.discard)
    strain = strain_for(C, base.N, st.target_err, st.discard, st.strain_bounds)
    strain = long_enough(strain, tau, st)
    main = params(rate, strain, sample_interval(tau, strain, st.discard))
    parent = params(ladder[-1], 1.0, 1e-3).name
    x = float(x_of(phi, rate, fit.phi_J, fit.inv_znu))
    held = (base.N, round(phi, 6), rate, base.seed) in have  # a second pass at a stored rate
    out = [] if held else [ProposedRun(phi, rate, strain, x, parent, cost(main, False),
                                       main.sample_strain, "window", base.N, base.seed)]  # fmt: skip
    for p, rs in ancestors:
        start = None if rs else params(ladder[ladder.index(p.rate) - 1], 1.0, 1e-3).name
        x = float(x_of(phi, p.rate, fit.phi_J, fit.inv_znu))
        out.append(ProposedRun(phi, p.rate, p.strain, x, start, cost(p, rs), p.sample_strain,
                               "ancestor", base.N, base.seed))  # fmt: skip
    return out
