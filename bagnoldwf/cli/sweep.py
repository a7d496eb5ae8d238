"""Commands sweep, status, table, facts and pack: a campaign and its store."""

from __future__ import annotations

import dataclasses
import json
import sys
from collections import Counter

from .. import resources
from ..campaign import executors, facts, loop, protocol, sweep
from ..campaign import plan as P
from ..campaign.plan import PLAN_PARAMS, PlanError
from ..campaign.pretend import pretend
from ..campaign.table import table
from ..model import Params
from ..options import OPTION_KINDS, RunOptions
from ..store import atomic_write, pack
from .propose import add_proposal_options, settings_from_args
from .run import add_fields, option

#: options a plan file does not fix: where the store is, and how many ranks this machine gives
_WITH_A_PLAN = ("out", "ranks")


def register(sub) -> None:
    """The commands sweep, status, table, facts and pack."""
    _add_sweep(sub)
    _add_store_commands(sub)


def _add_sweep(sub) -> None:
    s = sub.add_parser(
        "sweep",
        help="run the paper's protocol over a (phi, rate) grid from a plan",
        description="Run the paper's protocol over a (phi, rate) grid: at each phi the largest "
        "rate from a random start, each smaller rate from the previous end state, the first part "
        "of each run discarded. The grid comes from a plan file (TOML, see examples/) or from "
        "--phi/--rates/--strain/--out. Finished runs are kept: the same command resumes an "
        "interrupted sweep.",
    )
    s.add_argument("plan", nargs="?", help="plan file (TOML); or give --phi/--rates/--strain/--out")
    s.add_argument("--out", help="campaign store folder [default: the plan's out]")
    g = s.add_argument_group("the grid, without a plan file")
    g.add_argument("--phi", help="comma list of packing fractions")
    g.add_argument("--rates", help="comma list of rates (1/tau_e)")
    g.add_argument("--strain", help="one strain for all rates, or 'paper' (the paper's per rate)")
    g.add_argument("--seeds", help="comma list of seeds (replica chains) [default 1]")
    # every plan key of [campaign] (Params fields but the grid's, RunOptions fields), no defaults:
    # what is not given is the plan's or the dataclass's
    m = s.add_argument_group(
        "model and run parameters",
        "without a plan file (with one, these are the plan's: edit the plan)",
    )
    add_fields(m, Params, PLAN_PARAMS, use_defaults=False)
    add_fields(m, RunOptions, [k for k in OPTION_KINDS if k != "ranks"], use_defaults=False)
    w = s.add_argument_group("where the runs go")
    w.add_argument("--ranks", type=_ranks, help="MPI ranks per run, or 'auto' (with --cores) [1]")
    w.add_argument("--cores", type=int, help="cores the runs share (schedule.py; --ranks auto)")
    w.add_argument("--max-ranks", type=int, help="with --ranks auto: most ranks per run [64]")
    w.add_argument("--workers", type=int, default=1, help="local processes, one LAMMPS each [1]")
    w.add_argument("--scheduler", help="address of a running Dask scheduler (tcp://host:port)")
    w.add_argument(
        "--dask-local",
        type=int,
        metavar="K",
        help="start a loopback Dask LocalCluster of K workers",
    )
    w.add_argument("--pretend", action="store_true", help="print what would run and its cost")
    w.add_argument("--retry-failed", action="store_true", help="run failed state points again")
    w.add_argument(
        "--no-progress", action="store_true", help="no progress lines on stderr (for scripts)"
    )
    c = s.add_argument_group("closed loop: after the plan, smaller rates placed from the data")
    c.add_argument(
        "--closed-loop",
        "--adaptive",
        dest="closed_loop",
        action="store_true",
        help="propose and run one smaller rate after another (--adaptive: the same)",
    )
    c.add_argument("--rate-floor", type=float, help="the smallest rate to reach")
    c.add_argument("--target-phi-J-err", type=float, help="stop at this error of phi_J")
    add_proposal_options(c)
    c.add_argument("--phi-J", dest="phi_J", type=float, help="take phi_J instead of fitting it")
    c.add_argument("--inv-znu", dest="inv_znu", type=float, help="and 1/(z nu), not fitted")
    s.set_defaults(func=_main_sweep)


def _add_store_commands(sub) -> None:
    t = sub.add_parser(
        "status", help="done / running / interrupted / failed / pending per state point"
    )
    t.add_argument("store", help="campaign store folder (a plan's out, or run --out)")
    t.add_argument("--json", action="store_true", help="print the states as one JSON list")
    t.set_defaults(func=_main_status)
    b = sub.add_parser("table", help="the analysis table of a campaign store")
    b.add_argument("store", help="campaign store folder")
    b.add_argument("--csv", metavar="FILE", help="write CSV here (default: print)")
    b.set_defaults(func=_main_table)
    f = sub.add_parser(
        "facts", help="what a store's campaign cost and what its closed loop placed (JSON)"
    )
    f.add_argument("store", help="campaign store folder")
    f.add_argument("--json", metavar="FILE", help="write the JSON document here (default: print)")
    f.add_argument("--no-paper", action="store_true", help="leave out the priced paper's campaign")
    f.add_argument(
        "--flat",
        action="store_true",
        help="the flat keys that bagnold-analysis report --facts reads",
    )
    f.set_defaults(func=_main_facts)
    k = sub.add_parser("pack", help="copy a store without its work folders (optionally thinned)")
    k.add_argument("store", help="campaign store folder to copy")
    k.add_argument("dest", help="folder of the copy (must not exist)")
    k.add_argument(
        "--thin",
        type=float,
        metavar="F",
        help="keep one sample per F autocorrelation times (each error bar changes < 5 %%)",
    )
    k.add_argument(
        "--end-states",
        choices=pack.END_STATES,
        default="all",
        help="all, or chain-ends: only each chain's last (smallest-rate) run keeps its end state, "
        "the one a smaller rate continues; the others keep series and summary [all]",
    )
    k.set_defaults(func=_main_pack)


def _ranks(text: str) -> int | str:
    return "auto" if text == "auto" else int(text)


def _given(a) -> dict:
    """The [campaign] keys given on the command line (--ranks auto is the schedule's, not a key)."""
    keys = [*PLAN_PARAMS, *OPTION_KINDS]
    return {k: getattr(a, k) for k in keys if getattr(a, k) not in (None, "auto")}


def _plan(a):
    given = _given(a)
    if a.plan:
        fixed = [k for k in given if k not in _WITH_A_PLAN]
        fixed += [k for k in ("phi", "rates", "strain", "seeds") if getattr(a, k)]
        if fixed:
            raise PlanError(
                f"{option(fixed[0])} cannot be combined with a plan file: edit the plan instead"
            )
        pl = P.load(a.plan)
        return dataclasses.replace(pl, out=a.out) if a.out else pl
    if not (a.phi and a.rates and a.strain and a.out):
        raise PlanError("without a plan file, give --phi, --rates, --strain and --out")

    def nums(s, key, kind=float):
        try:
            return [kind(x) for x in s.split(",") if x.strip()]
        except ValueError:
            raise PlanError(
                f"option --{key}: expected a comma list of numbers, got {s!r}"
            ) from None

    rates = nums(a.rates, "rates")
    strain = (
        {"rule": "paper"}
        if a.strain == "paper"
        else {repr(r): nums(a.strain, "strain")[0] for r in rates}
    )
    given = {k: list(v) if isinstance(v, tuple) else v for k, v in given.items()}
    campaign = {"out": a.out, "seeds": nums(a.seeds or "1", "seeds", int), "N": Params.N, **given}
    return P.from_dict(
        {
            "campaign": campaign,
            "grid": {"phi": nums(a.phi, "phi"), "rates": rates},
            "strain": strain,
        }
    )


def _main_sweep(a) -> int:
    executors.check_counts(a.workers, a.dask_local, a.cores, a.ranks, a.max_ranks)
    pl = _plan(a)
    if a.pretend:
        at_once = max(a.workers, a.dask_local or 1)
        pretend(pl, workers=at_once, ranks=a.ranks, cores=a.cores, max_ranks=a.max_ranks)
        if a.closed_loop:
            print(
                "closed loop: the price above is the base plan's only; each later step's runs "
                "come from a fit of the data before it, so no step can be priced before its "
                "first fit (`bagnoldwf propose STORE --rate R` prices one step on a store)"
            )
        why = (
            None
            if a.scheduler is not None
            else resources.sweep_refusal(pl, a.workers, a.dask_local, a.cores, a.ranks)
        )  # a remote --scheduler's workers check their own memory
        if why is not None:
            print(
                f"bagnoldwf: error: a sweep on this machine would refuse this plan: {why}",
                file=sys.stderr,
            )
            return 2
        return 0
    kw = dict(workers=a.workers, scheduler=a.scheduler, dask_local=a.dask_local, ranks=a.ranks,
              cores=a.cores, max_ranks=a.max_ranks,
              retry_failed=a.retry_failed, progress=not a.no_progress)  # fmt: skip
    if a.closed_loop:
        return _closed_loop(a, pl, kw)
    if a.rate_floor is not None or a.target_phi_J_err is not None:
        raise ValueError("--rate-floor and --target-phi-J-err need --closed-loop")
    recs = sweep.sweep(pl, **kw)
    failed = [r for r in recs if r["state"] == "failed"]
    return _report(pl.out, failed)


def _report(out, failed: list[dict] | None) -> int:
    """Name every run the sweep left undone (sweep.left_undone), then the counts; 1 when the
    plan is incomplete but for runs a live sweep still holds (``failed`` None, the closed loop,
    whose last step may stop before its runs: 1 when a run failed)."""
    lines, stuck = sweep.left_undone(out)
    for line in lines:
        print(line, file=sys.stderr)
    c = Counter(r["state"] for r in protocol.status(out))
    print(", ".join(f"{k} {v}" for k, v in sorted(c.items())))
    if failed is None:
        return 1 if c.get("failed") else 0
    return 1 if failed or stuck else 0


def _closed_loop(a, pl, kw) -> int:
    if a.rate_floor is None:
        raise ValueError("--closed-loop needs --rate-floor (the smallest rate of the loop)")
    settings = settings_from_args(a)
    limits = loop.LoopLimits(a.rate_floor, a.budget_cpu, a.target_phi_J_err)
    loop.closed_loop(pl, limits, settings, (a.phi_J, a.inv_znu), **kw)
    return _report(pl.out, None)


def _seconds(t) -> str:
    """One clock's column of ``status``: seconds to 0.1, blank where the run has not recorded it."""
    return f"{t:9.1f}" if isinstance(t, (int, float)) and t == t else " " * 9


def _main_status(a) -> int:
    rows = protocol.status(a.store)
    if a.json:
        print(json.dumps(rows))
        return 0
    if rows:
        # both clocks, labelled: the CPU seconds of the run's process while LAMMPS ran (blank for
        # MPI ranks), and its wall seconds, the time sweep reports, longer where the run waited for a core
        print(f"{'state':11s} {'cpu [s]':>9s} {'wall [s]':>9s}  state point")
    for r in rows:
        tt = " ".join(_seconds(r.get(k)) for k in ("cpu_seconds", "wall_seconds"))
        why = f"  {r.get('reason')}" if r.get("reason") else ""
        why = f"  (unverified: no checksums){why}" if r.get("verified") is False else why
        part = f" part={r['part']}" if r.get("part", 1) > 1 else ""
        print(
            f"{r['state']:11s} {tt}  phi={r['phi']:.5f} rate={r['rate']:.3e} seed={r['seed']}"
            f"{part}{why}"
        )
    c = Counter(r["state"] for r in rows)
    print(", ".join(f"{k} {v}" for k, v in sorted(c.items())))
    return 0


def _main_table(a) -> int:
    df = table(a.store)
    if a.csv:
        atomic_write(a.csv, df.to_csv(index=False), what="--csv")  # aside, then renamed
        print(f"{len(df)} rows -> {a.csv}")
    else:
        print(df.to_string(index=False))
    return 0


def _main_facts(a) -> int:
    doc = facts.campaign_facts(a.store, with_paper=not a.no_paper)
    doc = json.dumps(facts.flat(doc) if a.flat else doc, indent=1)
    if a.json:
        atomic_write(a.json, doc + "\n", what="--json")
        print(f"facts of {a.store} -> {a.json}")
    else:
        print(doc)
    return 0


def _main_pack(a) -> int:
    recs = pack.pack(a.store, a.dest, thin=a.thin, end_states=a.end_states)
    before = sum(r["bytes_before"] for r in recs)
    after = sum(r["bytes"] for r in recs)
    print(
        f"packed {len(recs)} runs into {a.dest}: {after / 1e6:.3g} MB (from {before / 1e6:.3g} MB)"
    )
    return 0
