"""Continuations: the runs that bring a store's rows to a target error by running them further.

A run whose error on p or sigma is above the target is not run again from its start: its state
point gets a next part (model.Params.part), which starts from the end state of the part before
it and keeps all its samples (the start is already the steady state), and the analysis table
combines the parts into one row (samples.combine_parts). Run again, the first part's discarded
20 % and its ladder of ancestors would be paid twice.

For a row with relative error e (the larger of p's and sigma's) and kept strain K (over all its
parts), the errors fall as 1/sqrt(kept strain), so the row reaches the target t with
K (e/t)^2; a row whose errors are not converged needs at least CONVERGED_MARGIN x
stats.TAU_RESOLVED autocorrelation times (propose.converged_strain) in all. The next part runs
the difference, and at least PART_MIN_FRACTION of the kept strain so far (a smaller gain is
within the error estimate's own scatter, and a start has its cost), within ``strain_max`` for
the state point's whole run. Its CPU is priced from the
state point's own parts (their CPU seconds per strain, as store.run_cpu_seconds counts them).

A row cannot be continued when its end state is not in the store (pack --end-states chain-ends
keeps only the end state of each chain's last run) or when it was run with other parameters than
the store's plan (another N, Q, dt, ...): these are listed with the reason. With a CPU budget
the rows go in order of their excess error, largest first, and the rest are listed as cut.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from .. import samples, store
from ..model import ParameterError, Params
from ..options import GRID_FIELDS
from .loop import base_plan
from .plan import Plan, RunEntry
from .propose import converged_strain
from .protocol import EXECUTION_ONLY
from .table import points

#: the fields a state point's parts may differ in: the grid's, the sampling, the discarded
#: fraction (0 in a continuation) and those that change how, not what, is computed
_PER_RUN = (*GRID_FIELDS, "sample_strain", "discard", *EXECUTION_ONLY)
PART_MIN_FRACTION = 0.2  #: the least strain of a part, as a fraction of the kept strain so far


@dataclass(frozen=True)
class Settings:
    """What the user asks of a continuation plan, validated when built: the target relative
    error of p and sigma, the rates whose rows are looked at (rate_min <= rate <= rate_max), the
    most strain of a state point's whole run, and the CPU budget (None: none)."""

    target_err: float = 0.04
    rate_max: float = 1.0
    rate_min: float = 0.0
    strain_max: float = 40.0
    budget_cpu: float | None = None

    def __post_init__(self):
        checks = (
            ("target_err", 0 < self.target_err < 1, "0 < target_err < 1"),
            ("rate_max", 0 < self.rate_max <= 1, "0 < rate_max <= 1 (1/tau_e)"),
            ("rate_min", 0 <= self.rate_min <= self.rate_max, "0 <= rate_min <= rate_max"),
            ("strain_max", 0 < self.strain_max <= 1e4, "0 < strain_max <= 1e4"),
            ("budget_cpu", self.budget_cpu is None or self.budget_cpu > 0,
             "a CPU budget > 0 (seconds), or None"),
        )  # fmt: skip
        for name, ok, allowed in checks:
            value = getattr(self, name)
            if not isinstance(value, (int, float, type(None))) or not ok:
                raise ParameterError(name, value, allowed)
            if isinstance(value, float) and not math.isfinite(value):
                raise ParameterError(name, value, allowed)


@dataclass(frozen=True)
class Part:
    """One proposed continuation: the next part of a state point's run."""

    name: str  #: the new part's run name
    start: str  #: the part it continues
    phi: float
    rate: float
    seed: int
    part: int
    strain: float  #: of this part
    sample_strain: float
    cpu_s: float  #: its price, from the state point's own CPU per strain
    err: float  #: the row's relative error now (the larger of p's and sigma's)
    err_after: float  #: the error expected after it
    converged: bool  #: whether the row's errors count as converged now


@dataclass(frozen=True)
class Extension:
    """The continuation plan of a store: the parts, the rows left as they are and why."""

    parts: tuple[Part, ...]
    skipped: tuple[tuple[str, str], ...]  #: (row's run name, why it cannot be continued)
    cut: tuple[Part, ...]  #: parts the budget left out
    settings: Settings

    @property
    def cpu_s(self) -> float:
        return float(sum(p.cpu_s for p in self.parts))


def _same_model(p: Params, plan_params: Params) -> str | None:
    """None when the run shares the plan's parameters but for _PER_RUN, else the first field
    that differs, as a reason."""
    a, b = p.as_dict(), plan_params.as_dict()
    for k in a:
        if k not in _PER_RUN and a[k] != b[k]:
            return f"run with {k} = {a[k]!r}, the store's plan has {b[k]!r}"
    return None


def propose(out, st: Settings) -> tuple[Extension, Plan]:
    """The continuations that bring the store's rows at st.rate_min <= rate <= st.rate_max to
    st.target_err, and the plan of explicit runs ([[run]] part = k) that carries them out."""
    camp = store.Campaign(out)
    pl = base_plan(out)
    plan_params = Params(**{**pl.params, "seed": pl.seeds[0]})
    parts, skipped = [], []
    for _, fps in sorted(points(camp).items()):
        files, params = [f for f, _, _ in fps], [p for _, p, _ in fps]
        last, first = params[-1], params[0]
        if not (st.rate_min <= first.rate <= st.rate_max):
            continue
        row = samples.combine_parts([(summ, p) for _, p, summ in fps])
        err = max(row["p_err"] / abs(row["p"]), row["sigma_err"] / abs(row["sigma"]))
        kept = sum(p.strain * (1.0 - p.discard) for p in params)
        converged = bool(row["errors_converged"])
        need = kept * (err / st.target_err) ** 2 if err > st.target_err else kept
        if not converged:  # kept strain for the whole: no part of it is discarded again
            need = max(need, converged_strain(max(row["tau_p"], row["tau_sigma"]), 0.0))
        if need <= kept:
            continue
        more = max(need - kept, PART_MIN_FRACTION * kept)
        more = min(more, st.strain_max - sum(p.strain for p in params))
        why = _same_model(first, plan_params)
        if why is None and store.read_attrs(files[-1]).get("final_dropped"):
            why = "its end state is not in the store (pack --end-states chain-ends)"
        if why is None and more <= 0:
            why = f"its whole run is at strain_max = {st.strain_max:g}"
        if why is not None:
            skipped.append((files[-1].stem, why))
            continue
        cpu = sum(store.run_cpu_seconds(f)[0] for f in files) / sum(p.strain for p in params)
        nxt = dataclasses.replace(last, strain=round(more, 4), part=last.part + 1, discard=0.0)
        after = err * math.sqrt(kept / (kept + nxt.strain))
        parts.append(Part(nxt.name, files[-1].stem, first.phi, first.rate, first.seed, nxt.part,
                          nxt.strain, last.sample_strain, cpu * nxt.strain, err, after,
                          converged))  # fmt: skip
    # unconverged rows first (the fits leave them out), then the largest error first
    parts.sort(key=lambda p: (p.converged, -p.err))
    kept_parts, cut, spent = [], [], 0.0
    for p in parts:
        if st.budget_cpu is not None and spent + p.cpu_s > st.budget_cpu:
            cut.append(p)
            continue
        kept_parts.append(p)
        spent += p.cpu_s
    ext = Extension(tuple(kept_parts), tuple(skipped), tuple(cut), st)
    return ext, plan_of(pl, ext)


def plan_of(pl: Plan, ext: Extension) -> Plan:
    """The plan of explicit runs that carries out the continuations on the same store."""
    entries = tuple(
        RunEntry(
            phi=p.phi,
            rate=p.rate,
            strain=p.strain,
            seed=p.seed,
            sample_strain=p.sample_strain,
            start=p.start,
            part=p.part,
        )  # fmt: skip
        for p in ext.parts
    )
    return dataclasses.replace(pl, phis=(), rates=(), strains={}, rule=None, runs=entries)


def describe(ext: Extension) -> str:
    """The continuation plan as text: the parts, the cut, the rows that cannot be continued."""
    st = ext.settings
    lines = [f"continuations to a relative error of {st.target_err:g} on p and sigma "
             f"(rates {st.rate_min:g} .. {st.rate_max:g}): {len(ext.parts)} part(s), "
             f"{ext.cpu_s:.0f} CPU s" + (f" of the budget {st.budget_cpu:g}"
                                         if st.budget_cpu is not None else ""),
             f"{'phi':>8s} {'rate':>9s} {'seed':>4s} {'part':>4s} {'strain':>8s} {'CPU s':>7s} "
             f"{'err':>6s} {'after':>6s}  converged"]  # fmt: skip
    for p in ext.parts:
        lines.append(f"{p.phi:8.5f} {p.rate:9.3g} {p.seed:4d} {p.part:4d} {p.strain:8.4g} "
                     f"{p.cpu_s:7.0f} {p.err:6.3f} {p.err_after:6.3f}  {p.converged}")  # fmt: skip
    for p in ext.cut:
        lines.append(f"cut by the budget: {p.name} ({p.cpu_s:.0f} CPU s, error {p.err:.3f})")
    for name, why in ext.skipped:
        lines.append(f"not continued: {name}: {why}")
    return "\n".join(lines)
