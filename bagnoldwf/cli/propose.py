"""Commands propose (the next rate's state points from the data: the closed loop's planner) and
extend (the continuations that bring a store's rows to a target error)."""

from __future__ import annotations

import json
import sys

from ..campaign import extend, loop, plan
from ..campaign.propose import SETTINGS_HELP, Settings, check_rate
from ..campaign.table import table
from ..options import defaults, field_kinds
from ..store import atomic_write
from .run import option


def add_proposal_options(ap) -> None:
    """The planner's settings (propose.Settings, one option per field of SETTINGS_HELP, its
    default the field's), shared by propose and sweep --closed-loop; Settings checks them."""
    kinds, dflt = field_kinds(Settings), defaults(Settings)
    for name, hlp in SETTINGS_HELP.items():
        d = dflt[name]
        shown = f" [{d:g}]" if d is not None else ""
        ap.add_argument(option(name), dest=name, type=kinds[name], default=d, help=hlp + shown)


def settings_from_args(a) -> Settings:
    """The Settings of the command line's options (checked by Settings itself)."""
    return Settings(**{name: getattr(a, name) for name in SETTINGS_HELP})


def register(sub) -> None:
    p = sub.add_parser(
        "propose", help="the next rate's state points and strains, from a fit of the store's data"
    )
    p.add_argument("store", help="campaign store whose table and plan the proposal starts from")
    p.add_argument("--rate", type=float, required=True, help="the new rate (1/tau_e)")
    add_proposal_options(p)
    p.add_argument("--phi-J", dest="phi_J", type=float, help="take phi_J instead of fitting")
    p.add_argument("--inv-znu", dest="inv_znu", type=float, help="and 1/(z nu)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--write", metavar="PLAN.toml", help="write the plan that runs the proposal")
    p.set_defaults(func=_main_propose)
    e = sub.add_parser(
        "extend",
        help="continue the store's runs whose error is above a target (a next part of each run, "
        "from its end state), within a CPU budget",
    )
    e.add_argument("store", help="campaign store whose rows are continued")
    d = extend.Settings()
    for name, kind, hlp in (
        ("target_err", float, "relative error on p and sigma each row is brought to"),
        ("rate_max", float, "the largest rate whose rows are looked at"),
        ("rate_min", float, "the smallest rate whose rows are looked at"),
        ("strain_max", float, "most strain of a state point's whole run, all parts"),
        ("budget_cpu", float, "CPU seconds the parts may cost (none: no limit)"),
    ):
        dflt = getattr(d, name)
        shown = f" [{dflt:g}]" if dflt is not None else ""
        e.add_argument(option(name), dest=name, type=kind, default=dflt, help=hlp + shown)
    e.add_argument("--write", metavar="PLAN.toml", help="write the plan that runs the parts")
    e.set_defaults(func=_main_extend)


def _main_propose(a) -> int:
    check_rate(a.rate)  # before the store is read or a fit is made
    settings = settings_from_args(a)
    fit = loop.fit_for(table(a.store), settings.x_max, a.phi_J, a.inv_znu, rate=a.rate)
    prop, pl = loop.propose_from_store(a.store, a.rate, settings, fit)
    if a.write:
        head = f"bagnoldwf propose {' '.join(sys.argv[2:])}\nfit: {fit.source}"
        atomic_write(a.write, plan.to_toml(pl, head), what="--write")
    if a.json:
        print(json.dumps(prop.as_dict()))
        return 0
    print(_describe(prop))
    if a.write:
        print(f"wrote {a.write}: bagnoldwf sweep {a.write}")
    return 0


def _main_extend(a) -> int:
    st = extend.Settings(**{k: getattr(a, k) for k in
                            ("target_err", "rate_max", "rate_min", "strain_max", "budget_cpu")})  # fmt: skip
    ext, pl = extend.propose(a.store, st)
    print(extend.describe(ext))
    if a.write:
        head = f"bagnoldwf extend {' '.join(sys.argv[2:])}"
        atomic_write(a.write, plan.to_toml(pl, head), what="--write")
        print(f"wrote {a.write}: bagnoldwf sweep {a.write}")
    return 0


def _describe(prop) -> str:
    f = prop.fit
    lines = [
        f"fit: phi_J = {f.phi_J:.5f} +- {f.phi_J_err:.2g}, 1/znu = {f.inv_znu:.3f} +- "
        f"{f.inv_znu_err:.2g} ({f.source})",
        *[f"  {n}" for n in prop.notes],
        f"{'phi':>9s} {'rate':>9s} {'N':>7s} {'seed':>4s} {'x':>7s} {'strain':>8s} {'sample':>8s} "
        f"{'CPU s':>9s}  start",
    ]
    for r in prop.runs:
        lines.append(
            f"{r.phi:9.5f} {r.rate:9.3g} {r.N:7d} {r.seed:4d} {r.x:7.3f} {r.strain:8.3g} "
            f"{r.sample_strain:8.2g} {r.cpu_s:9.1f}  {r.start or 'random'}"
            f"{'  (ancestor)' if r.role == 'ancestor' else ''}"
        )
    if prop.dropped:
        lines.append(f"dropped for the budget (largest |x| first): phi {list(prop.dropped)}")
    lines.append(f"{len(prop.runs)} runs, ~{prop.cpu_s:.0f} CPU s")
    return "\n".join(lines)
