"""What a campaign cost and what its closed loop placed, for its report (``bagnoldwf facts``).

The analysis package reads tables, not stores; the numbers of a campaign's REPORT.md that only
the store knows come from here, as one flat JSON document (``bagnold-analysis report --facts``):

* ``runs``, ``cpu_s``, ``cpu_h``: the finished runs and the CPU they took (a run file records
  its last leg's CPU, ``cpu_s_recorded``: a resumed run's whole is that leg's scaled by the
  run's steps over the leg's), and the same per N (``by_N``) and per seed (``by_seed``), each
  ``{"N" or "seed", "runs", "cpu_s"}``;
* ``loop_steps``: one entry per recorded step of the closed loop (store.Campaign.steps):
  ``rate``, ``N``, the fit it rested on (``phi_J``, ``phi_J_err``, ``inv_znu``, ``fit``), what it
  placed (``window_runs``, ``ancestor_runs``, ``phi_min``, ``phi_max``, ``seeds``), its estimate
  and what its runs took (``cpu_s_estimated``, ``cpu_s_spent``, ``runs_done``), and the uniform
  grid it replaced: the base plan's phi values at the same rate and N, at the median strain of
  the step's window runs, with the chains a new N needs (``uniform_runs``, ``uniform_cpu_s``,
  priced like the estimate);
* ``paper_campaign``: the paper's campaign (paperplan.make: N = 262144, rates 1e-4 .. 2e-8)
  priced by this machine's pricer (pricing.pricer: the stored cost model, else the store's
  throughput): ``runs``, ``cpu_s``, ``cpu_years``, ``price``;
* ``price``: the source of the other prices (the uniform grid's): the store's measured throughput,
  so that the document is the same on every machine; ``command``: how to make the document again;
* ``grid_runs``, ``grid_cpu_s``: the runs of the base plan (:func:`base_plan`: the oldest
  plan of the record with a [grid]) and their CPU; ``continued_runs``, ``continued_cpu_s``: the
  parts > 1 of runs continued to a target error (``bagnoldwf extend``, model.Params.part);
  ``other_runs``, ``other_cpu_s``: those of none of these (a plan written by ``propose --write``,
  e.g. second seeds at a stored rate).

:func:`flat` turns the document into the flat key set that ``bagnold-analysis report --facts``
renders (``bagnoldwf facts STORE --flat --json FILE``).

Pure reading: nothing in the store changes.
"""

from __future__ import annotations

import math
import statistics
from pathlib import Path

from .. import store
from ..model import Params
from . import paperplan
from . import plan as plan_
from .loop import step_run_names
from .pricing import Pricer, pricer

SECONDS_PER_YEAR = 365.25 * 86400


def _finished(out) -> list[dict]:
    """(name, N, phi, rate, seed, cpu_s, cpu_s_recorded) of every readable run file of the store.
    A run file records the CPU of its last leg only: a resumed run's whole CPU is that leg's
    scaled by the steps of the run over the steps of the leg."""
    rows = []
    for h5 in store.Campaign(out).run_files():
        try:
            p = store.read_params(h5)
            cpu, recorded = store.run_cpu_seconds(h5)
        except store.StoreError:
            continue
        rows.append({"name": h5.stem, "N": p.N, "phi": p.phi, "rate": p.rate, "seed": p.seed,
                     "part": p.part, "cpu_s": cpu, "cpu_s_recorded": recorded})  # fmt: skip
    return rows


def _grouped(rows: list[dict], key: str) -> list[dict]:
    out = {}
    for r in rows:
        g = out.setdefault(r[key], {key: r[key], "runs": 0, "cpu_s": 0.0})
        g["runs"] += 1
        g["cpu_s"] += r["cpu_s"]
    return [out[k] for k in sorted(out)]


def uniform_grid(base: plan_.Plan, rate: float, N: int, strain: float, have: set,
                 ladder: dict[float, float], price: Pricer) -> tuple[int, float]:  # fmt: skip
    """(runs, CPU s) of the base plan's phi values at ``rate`` and N for ``strain``, each
    continuing its chain; where the store has no chain at that N (a new N), its runs at every
    rate of ``ladder`` ({rate: strain}, the larger rates) are counted too."""
    runs, cpu = 0, 0.0
    for phi in base.phis:
        todo = [(r, s) for r, s in sorted(ladder.items(), reverse=True)
                if (N, round(phi, 6), r, base.seeds[0]) not in have]  # fmt: skip
        point = base.point(phi, base.rates[0], base.seeds[0]).as_dict()
        for k, (r, s) in enumerate([*todo, (rate, strain)]):
            p = Params(**{**point, "N": N, "rate": r, "strain": s})
            cpu += price.seconds(N, p.nsteps, random_start=k == 0 and bool(todo))
            runs += 1
    return runs, cpu


def _step(st: dict, step_names: set[str], strain: float, base: plan_.Plan, rows: list[dict],
          have: set, ladder: dict, price) -> dict:  # fmt: skip
    """The facts of one recorded loop step whose plan runs ``step_names``, its window runs at
    the median ``strain`` (module doc)."""
    prop, fit = st["proposal"], st["fit"]
    window = [r for r in prop["runs"] if r["role"] == "window"]
    N = window[0]["N"] if window else base.N
    placed = {r["name"] for r in rows}
    spent = sum(r["cpu_s"] for r in rows if r["name"] in step_names)
    u_runs, u_cpu = uniform_grid(base, st["rate"], N, strain, have, ladder, price)
    return {
        "rate": st["rate"], "N": N, "phi_J": fit["phi_J"], "phi_J_err": fit["phi_J_err"],
        "inv_znu": fit["inv_znu"], "fit": fit["source"],
        "window_runs": len(window), "ancestor_runs": len(prop["runs"]) - len(window),
        "phi_min": min((r["phi"] for r in window), default=None),
        "phi_max": max((r["phi"] for r in window), default=None),
        "seeds": sorted({r["seed"] for r in window}),
        "cpu_s_estimated": prop["cpu_s"], "cpu_s_spent": spent,
        "runs_done": len(step_names & placed), "runs_planned": len(step_names),
        "uniform_runs": u_runs, "uniform_cpu_s": u_cpu,
    }  # fmt: skip


def paper_campaign(price: Pricer) -> dict:
    """The paper's campaign (paperplan.make) priced by ``price``."""
    pl = paperplan.make()
    specs = [s for ch in pl.chains() for s in ch]
    cpu = sum(price.run(s) for s in specs)
    return {"runs": len(specs), "N": pl.N, "cpu_s": cpu, "cpu_years": cpu / SECONDS_PER_YEAR,
            "price": price.describe(pl.N)}  # fmt: skip


def campaign_facts(out: str | Path, *, with_paper: bool = True) -> dict:
    """The facts document of the store ``out`` (module doc)."""
    camp = store.Campaign(out)
    base = base_plan(plan_.plans_of(camp.read_record()))
    rows = _finished(out)
    # the store's own runs and the uniform grid are priced by the store's measured throughput
    # (no stored cost model: the same on every machine); the paper's campaign by this machine's
    # pricer (today's cost model)
    price = pricer(base.options.pair, out, cost_model=None)
    have = {(r["N"], round(r["phi"], 6), r["rate"], r["seed"]) for r in rows if r["part"] == 1}
    ladder = {r: base.strain_for(base.phis[0], r) for r in base.rates}
    steps, looped = [], set()
    for st in camp.steps():
        names, strain = step_run_names(st), _median_strain(st)
        steps.append(_step(st, names, strain, base, rows, have, ladder, price))
        ladder[st["rate"]] = strain  # the next step's uniform grid continues it
        looped |= names
    cpu = sum(r["cpu_s"] for r in rows)
    grid = {s.params.name for ch in base.chains() for s in ch}
    parts = {r["name"] for r in rows if r["part"] > 1}
    facts = {
        "store": str(out), "command": f"bagnoldwf facts {out} --json FILE",
        "runs": len(rows), "cpu_s": cpu, "cpu_h": cpu / 3600.0,
        "cpu_s_recorded": sum(r["cpu_s_recorded"] for r in rows),
        "by_N": _grouped(rows, "N"), "by_seed": _grouped(rows, "seed"),
        "loop_steps": steps, "price": price.source,
        "grid_runs": sum(r["name"] in grid for r in rows),
        "grid_cpu_s": sum(r["cpu_s"] for r in rows if r["name"] in grid),
        "continued_runs": len(parts),
        "continued_cpu_s": sum(r["cpu_s"] for r in rows if r["name"] in parts),
        "other_runs": sum(r["name"] not in grid | looped | parts for r in rows),
        "other_cpu_s": sum(r["cpu_s"] for r in rows if r["name"] not in grid | looped | parts),
    }  # fmt: skip
    if with_paper:
        facts["paper_campaign"] = paper_campaign(pricer(base.options.pair, out))
    return facts


def base_plan(plans: list[plan_.Plan]) -> plan_.Plan:
    """The uniform grid: the oldest plan of the record with a [grid] (a plan of explicit runs,
    such as propose --write's second seeds, or a loop step's, is not one), else the oldest. The
    record lists plans in the order of their latest sweep, so the grid the closed loop was
    started from may come after a pass of second seeds swept before the loop."""
    return next((p for p in plans if p.phis), plans[0])


def _median_strain(st: dict) -> float:
    window = [r["strain"] for r in st["proposal"]["runs"] if r["role"] == "window"]
    return statistics.median(window) if window else math.nan


def flat(doc: dict) -> dict:
    """The facts as the flat keys of ``bagnold-analysis report --facts`` (its docs/analysis.md
    table); what the store does not know (wall time, budget, the loop's floor) is left out."""
    steps = doc["loop_steps"]
    h = 1 / 3600.0
    out = {
        "campaign_cpu_hours": doc["cpu_h"], "n_runs": doc["runs"],
        "grid_runs": doc["grid_runs"], "grid_cpu_hours": doc["grid_cpu_s"] * h,
        "loop_runs": sum(st["runs_done"] for st in steps),
        "loop_cpu_hours": sum(st["cpu_s_spent"] for st in steps) * h,
        "loop_steps": len(steps),
        "uniform_equivalent_runs": sum(st["uniform_runs"] for st in steps),
        "uniform_equivalent_cpu_hours": sum(st["uniform_cpu_s"] for st in steps) * h,
        "cost_model": doc["price"], "source": doc["command"].replace("--json", "--flat --json"),
    }  # fmt: skip
    if steps:
        out["loop_vs_uniform"] = "; ".join(
            f"rate {st['rate']:g} at N = {st['N']}: the loop placed {st['window_runs']} points "
            f"over phi {st['phi_min']:.4f}-{st['phi_max']:.4f} (seeds {st['seeds']}) with "
            f"{st['ancestor_runs']} chain runs, ~{st['cpu_s_estimated'] * h:.2g} CPU-h "
            f"estimated; the base plan's phi at that rate: {st['uniform_runs']} runs, "
            f"~{st['uniform_cpu_s'] * h:.2g} CPU-h"
            for st in steps
        )
    notes = []
    if doc.get("other_runs"):
        notes.append(f"{doc['other_runs']} runs ({doc['other_cpu_s'] * h:.2g} CPU-h) of plans "
                     "written by propose --write (second seeds at a stored rate)")  # fmt: skip
    if doc.get("continued_runs"):
        notes.append(f"{doc['continued_runs']} continuations ({doc['continued_cpu_s'] * h:.2g} "
                     "CPU-h) of rows short of their target error (bagnoldwf extend: each a next "
                     "part of its state point's run, from its end state)")  # fmt: skip
    if notes:
        out["notes"] = "; ".join(notes)
    if "paper_campaign" in doc:
        pc = doc["paper_campaign"]
        out["paper_campaign_cpu_years"] = pc["cpu_years"]
        out["paper_campaign_command"] = "bagnoldwf sweep examples/paper.toml --pretend"
        out["cost_model"] = pc["price"]
    return out
