"""The closed loop over rates: run, fit, propose the next rate, run it (``sweep --closed-loop``).

This module composes: the store's table (table.table) and plan record, a fit
(planfit.fit_from_table: acceptable fits only, or the values given), the planner
(propose.propose, which chooses N and seeds), a plan of explicit runs (plan.Plan.runs, at the
chosen N) and the sweep itself. Each step's fit and proposal are recorded in the store (store.Campaign.write_step)
before it runs, so a killed loop resumes: it first sweeps every recorded step again (finished runs
are skipped, the interrupted one resumes from its checkpoint) and only then proposes a new rate.
A step's chains are swept nearest its fit's phi_J first (nearest_first), so a step cut short by
a chunk's end has its most informative points done (on a pool, serially or on Dask, which start
chains in plan order; with ``--cores`` or ``--ranks auto`` the list scheduler starts the longest
remaining chain first instead).

The next rate is the smallest rate in the store divided by the rate ladder's factor (the geometric
mean ratio of the base plan's rates; sqrt(10) with one rate), rounded to 3 significant digits; a
rate less than a factor sqrt(factor) below the floor becomes the floor.
A step whose runs are not all done after its sweep (running in another sweep on the same store,
failed, or blocked) stops the loop, saying which: the next rate is proposed only from a finished
step. The loop stops at the first of: that, the next rate below the floor, the CPU budget spent (the CPU of
every run in the store, so a resumed loop counts what it spent before), phi_J's error at or below
the target, or a proposal with no runs. A new step's proposal is cut to the budget left by the
planner; a recorded step resumed is cut to it by within_budget (its chains farthest from phi_J
left out first), and a step so cut ends the loop.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections import Counter
from dataclasses import dataclass

from .. import store
from ..model import Params
from . import plan as plan_
from . import propose as P
from .plan import Plan, RunEntry
from .pricing import pricer
from .sweep import sweep
from .table import table


@dataclass(frozen=True)
class LoopLimits:
    """When the closed loop stops: rate floor (1/tau_e), CPU budget (s), target err of phi_J."""

    rate_floor: float
    budget_cpu: float | None = None
    target_phi_J_err: float | None = None

    def __post_init__(self):
        if not (isinstance(self.rate_floor, (int, float)) and 0 < self.rate_floor < 1):
            raise ValueError(f"rate_floor={self.rate_floor!r} out of range: allowed 0 < R < 1")
        if self.budget_cpu is not None and not self.budget_cpu > 0:
            raise ValueError(f"budget_cpu={self.budget_cpu!r} out of range: allowed > 0 s")
        if self.target_phi_J_err is not None and not self.target_phi_J_err > 0:
            raise ValueError(f"target_phi_J_err={self.target_phi_J_err!r}: allowed > 0")


def base_plan(out) -> Plan:
    """The store's current plan (its record), with ``out`` the store's own folder."""
    camp = store.Campaign(out)
    return dataclasses.replace(plan_.from_record(camp.read_record()), out=str(out))


def base_params(pl: Plan) -> Params:
    """The Params the plan's runs share (phi, rate, strain are placeholders the planner sets)."""
    seed = pl.seeds[0]
    return Params(**{**pl.params, "seed": seed})


def cost_function(pl: Plan, out):
    """cost(params, random_start) -> CPU s of the plan's runs (pricing.pricer), and its source."""
    price = pricer(pl.options.pair, out)
    src = price.source
    if price.model is None:
        src = f"{price.atom_steps_per_s / 1e6:.3g} M atom-steps/s ({price.source})"
    return (lambda p, rs: price.seconds(p.N, p.nsteps, rs)), src


def proposal_plan(pl: Plan, prop: P.Proposal) -> Plan:
    """The plan of explicit runs that carries out a proposal on the same store (at the N the
    planner chose: one N per proposal, as one rate has one N)."""
    entries = tuple(
        RunEntry(
            phi=r.phi,
            rate=r.rate,
            strain=round(r.strain, 4),
            seed=r.seed,
            sample_strain=float(f"{r.sample_strain:.3g}"),
            start=r.start,
        )  # fmt: skip
        for r in prop.runs
    )
    Ns = {r.N for r in prop.runs if r.N}
    params = {**pl.params, "N": Ns.pop()} if len(Ns) == 1 else pl.params
    return dataclasses.replace(pl, phis=(), rates=(), strains={}, rule=None, runs=entries,
                               params=params)  # fmt: skip


def fit_for(tab, x_max: float, phi_J=None, inv_znu=None, rate: float | None = None) -> P.FitUsed:
    """The values given (both or neither), else the first acceptable fit of the table
    (:func:`.planfit.fit_from_table`; with ``rate``, one whose phi_J error fits the window)."""
    if (phi_J is None) != (inv_znu is None):
        raise P.ProposalError("give both --phi-J and --inv-znu, or neither")
    if phi_J is not None:
        P.check_given(phi_J, inv_znu)
        return P.FitUsed(phi_J, 0.0, inv_znu, 0.0, "given on the command line")
    return P.fit_from_table(tab, x_max, rate=rate)


def propose_from_store(
    out, rate: float, settings: P.Settings, fit: P.FitUsed | None = None
) -> tuple[P.Proposal, Plan]:
    """``bagnoldwf propose``: the proposal for ``rate`` from the store's table and ``fit`` (the
    leading fit of the table when None), and the plan of explicit runs that carries it out."""
    P.check_rate(rate)
    pl = base_plan(out)
    tab = table(out)
    fit = fit or P.fit_from_table(tab, settings.x_max, rate=rate)
    cost, src = cost_function(pl, out)
    settings = dataclasses.replace(settings, discard=Params(**pl.params).discard)
    prop = P.propose(tab, fit, rate, base_params(pl), cost, settings)
    prop = dataclasses.replace(prop, notes=(*prop.notes, f"cost: {src}"))
    return prop, proposal_plan(pl, prop)


def next_rate(pl_rates, store_rates, floor: float | None = None) -> float:
    """The smallest stored rate over the ladder's factor, to 3 significant digits; a rate within
    a factor sqrt(factor) below the floor becomes the floor (so the floor itself is reached)."""
    r = sorted(pl_rates, reverse=True)
    factor = math.sqrt(10.0)
    if len(r) > 1:
        factor = (r[0] / r[-1]) ** (1.0 / (len(r) - 1))  # the geometric mean ratio
    nxt = float(f"{min(store_rates) / factor:.3g}")
    if floor is not None and floor / math.sqrt(factor) < nxt < floor * (1 - 1e-9):
        return float(floor)
    return nxt


def _spent(out) -> float:
    """The CPU seconds of every finished run of the store (store.run_cpu_seconds: a resumed
    run's whole, as ``bagnoldwf facts`` counts it)."""
    total = 0.0
    for h5 in store.Campaign(out).run_files():
        try:
            total += store.run_cpu_seconds(h5)[0]
        except store.StoreError:
            continue
    return total


def closed_loop(
    pl: Plan, limits: LoopLimits, settings: P.Settings, given=(None, None), stream=None, **sweep_kw
):
    """Run the base plan, then one proposed rate after another (see the module docstring).
    ``given``: (phi_J, inv_znu) to use instead of fitting. Returns the step records."""
    stream = stream or sys.stderr
    camp = store.Campaign(pl.out)
    sweep(pl, **sweep_kw)
    steps = camp.steps()
    cut = _resume(steps, pl, limits, camp, stream, sweep_kw)  # every recorded step first
    if cut is not None:
        print(f"closed loop: stop: {cut}", file=stream)
        return [*steps, {"stop": cut}]
    ladder = pl.rates or tuple(sorted({e.rate for e in pl.runs}, reverse=True))
    while True:
        open_ = _not_done(camp, steps[-1]) if steps else []
        if open_:  # run elsewhere (two sweeps on one store), failed or blocked: wait for them
            states = ", ".join(f"{n} {k}" for k, n in sorted(Counter(open_).items()))
            why = (f"the step at rate {steps[-1]['rate']:g} has runs not done ({states}): the "
                   "next rate is proposed only from a finished step; rerun to continue")  # fmt: skip
            print(f"closed loop: stop: {why}", file=stream)
            return [*steps, {"stop": why}]
        tab = table(pl.out)
        rate = next_rate(ladder, tab["rate"], limits.rate_floor)
        why = _stop(limits, rate, _spent(pl.out))
        fit = None
        if why is None:
            fit = fit_for(tab, settings.x_max, *given, rate=rate)
            if limits.target_phi_J_err is not None and fit.phi_J_err <= limits.target_phi_J_err:
                why = f"phi_J error {fit.phi_J_err:.2g} <= target {limits.target_phi_J_err:g}"
        if why is None:
            left = None if limits.budget_cpu is None else limits.budget_cpu - _spent(pl.out)
            prop, step_plan = propose_from_store(
                pl.out, rate, dataclasses.replace(settings, budget_cpu=left), fit
            )
            if not prop.runs:
                why = f"no run at rate {rate:g} fits the budget left ({left:.0f} CPU s)"
        if why is not None:
            print(f"closed loop: stop: {why}", file=stream)
            return [*steps, {"stop": why}]
        rec = {"rate": rate, "fit": dataclasses.asdict(fit), "proposal": prop.as_dict(),
               "plan": step_plan.as_dict()}  # fmt: skip
        camp.write_step(rec)
        steps.append(rec)
        print(
            f"closed loop: rate {rate:g}: {len(prop.runs)} runs, ~{prop.cpu_s:.0f} CPU s, from "
            f"{fit.source}: phi_J = {fit.phi_J:.5f} +- {fit.phi_J_err:.1g}",
            file=stream,
        )
        sweep(nearest_first(step_plan, fit.phi_J), **sweep_kw)


def _resume(steps, pl: Plan, limits: LoopLimits, camp, stream, sweep_kw) -> str | None:
    """Sweep every recorded step again (nearest phi_J first; with a budget, cut to what is left:
    within_budget). Returns why a step was cut, or None."""
    cut = None
    for st in steps:
        recorded = dataclasses.replace(plan_.from_dict(st["plan"]), out=pl.out)
        recorded = nearest_first(recorded, st["fit"]["phi_J"])
        if limits.budget_cpu is not None:
            left = limits.budget_cpu - _spent(pl.out)
            recorded, dropped = within_budget(recorded, camp, left, pricer(pl.options.pair, pl.out))
            if dropped:
                phis = ", ".join(f"{phi:g}/{seed}" for phi, seed in dropped)
                cut = (f"CPU budget: the step at rate {st['rate']:g} was cut to the {left:.0f} "
                       f"CPU s left ({len(dropped)} chains not run, phi/seed {phis})")  # fmt: skip
                print(f"closed loop: {cut}", file=stream)
        sweep(recorded, **sweep_kw)
    return cut


def nearest_first(step_plan: Plan, phi_J: float) -> Plan:
    """The step's plan with its chains nearest phi_J first (by |phi - phi_J|, then phi and
    seed; plan.entry_chains puts each chain's runs in descending rate). A sweep on a pool starts
    its chains in plan order, so a step cut short (a chunk's end, the budget, the session) has
    done first the points that weigh most in the fits and in the finite-size check; the
    recorded plan keeps its own order."""
    runs = sorted(step_plan.runs, key=lambda e: (abs(e.phi - phi_J), e.phi, e.seed))
    return dataclasses.replace(step_plan, runs=tuple(runs))


def within_budget(step_plan: Plan, camp: store.Campaign, left: float, price) -> tuple[Plan, list]:
    """A recorded step's plan cut to the CPU seconds ``left``: its chains in plan order (nearest
    phi_J first, nearest_first) while the price of their runs not yet done (``price``, a
    pricing.Pricer) fits; from the first chain that does not fit, every chain with a run not done
    is left out. Returns (the plan, the (phi, seed) of the chains left out). A new step's
    proposal is cut by the planner (propose.Settings.budget_cpu); this cuts a step recorded
    before, resumed by a loop whose budget has been spent on it since."""
    kept, dropped, total = set(), [], 0.0
    for ch in step_plan.chains():
        key = (ch[0].params.phi, ch[0].params.seed)
        cost = sum(price.run(s) for s in ch if camp.status(s.params.name)["state"] != "done")
        if cost > 0 and (dropped or total + cost > left):
            dropped.append(key)
            continue
        total += cost
        kept.add(key)
    runs = tuple(e for e in step_plan.runs if (e.phi, e.seed) in kept)
    return dataclasses.replace(step_plan, runs=runs), dropped


def step_run_names(st: dict) -> set[str]:
    """The run names of one recorded loop step's plan."""
    step_plan = plan_.from_dict(st["plan"])
    return {step_plan.entry_point(e).name for e in step_plan.runs}


def _not_done(camp: store.Campaign, st: dict) -> list[str]:
    """The states (running, failed, pending, ...) of the recorded step's runs not done."""
    states = (camp.status(name)["state"] for name in step_run_names(st))
    return [x for x in states if x != "done"]


def _stop(limits: LoopLimits, rate: float, spent: float) -> str | None:
    if rate < limits.rate_floor * (1 - 1e-6):
        return f"next rate {rate:g} is below the floor {limits.rate_floor:g}"
    if limits.budget_cpu is not None and spent >= limits.budget_cpu:
        return f"CPU budget spent ({spent:.0f} of {limits.budget_cpu:.0f} s)"
    return None
