"""``bagnold-analysis``: fit, scan, finite-size, hardcore, figures and report over a state-point
table.

Exit status: 0 success; 1 the (single) fit did not converge (its JSON still says why);
2 bad input (the message goes to stderr). With ``--json`` stdout holds exactly one JSON document.
Long work (bootstrap replicas, scan windows, systematic variants) reports its progress on stderr:
a bar redrawn in place in a terminal, whole lines in a file or a pipe; ``--quiet`` silences it.

(About 520 lines: the analysis package's only argparse, one parser and one thin main per command,
fit, scan, finite-size, xi, hardcore, figures and report.)
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from .console import Progress, finite_size_text, fit_text, xi_text
from .errors import AnalysisError
from .files import write_text_atomic
from .laws.hardcore import I_MAX, hardcore_analysis
from .report.markdown import render_markdown
from .report.numbers import DEFAULT_BOOTSTRAP
from .report.writer import README_BEGIN, README_END, write_report
from .scaling.choices import (
    X_MAX,
    figure_fits,
    headline,
    marked,
    parse_phi_window,
    rate_max_grid,
    scaling_phi_J,
    size_inv_z,
)
from .scaling.exponents import exponents_from_beta_y
from .scaling.fit import F2_PRIOR, FitOptions, fit_scaling
from .scaling.jackknife import with_jackknife
from .scaling.scan import DEFAULT_X_MAX, scan
from .scaling.systematics import with_systematics
from .table.finite_size import A_DEFAULT, INV_Z_REF, MIN_L_OVER_XI, NU, SizeRule, study
from .table.load import load_table, read_table
from .table.measured_xi import attach
from .table.measured_xi import study as measured_xi_study
from .table.row_rules import REALISATION_MODES, RowRules

#: what --help says first: for a user, in plain text
DESCRIPTION = (
    "The critical-scaling analysis of a state-point table (a CSV of `bagnoldwf table`): one fit "
    "in one window (fit), fits over a grid of windows with the drift verdict (scan), the "
    "finite-size check (finite-size), the hard-core laws (hardcore), the paper's figures "
    "(figures), and a campaign's whole report: figures, numbers.json and REPORT.md (report). "
    "`bagnold-analysis COMMAND --help` describes each command."
)


def _float_or_none(s: str):
    return None if s.lower() in ("none", "inf", "all") else float(s)


def _floats(s: str):
    return [_float_or_none(v) for v in s.split(",") if v.strip()]


def _pairs(s: str | None) -> dict:
    """'q=0.4,inv_znu=0.4' or 'beta=5.7,y=1' -> {name: value}; beta and y become q, inv_znu."""
    if not s:
        return {}
    out = {}
    for item in s.split(","):
        if "=" not in item:
            raise AnalysisError(f"expected name=value in {s!r}")
        k, v = item.split("=", 1)
        out[k.strip()] = float(v)
    if "beta" in out or "y" in out:
        if not ("beta" in out and "y" in out):
            raise AnalysisError("fix beta and y together (they determine q and 1/z nu)")
        out["q"], out["inv_znu"] = exponents_from_beta_y(out.pop("beta"), out.pop("y"))
    return out


def _emit(obj, as_json: bool, text: str):
    if as_json:
        json.dump(obj, sys.stdout, allow_nan=False)
        sys.stdout.write("\n")
    else:
        print(text)


def _phi_window(a, table) -> tuple:
    """--phi-min/--phi-max if given, else --phi-window (default: the paper's, see scaling/choices.py)."""
    if a.phi_min is not None or a.phi_max is not None:
        return a.phi_min, a.phi_max
    return parse_phi_window(a.phi_window, table)


def _rows(a) -> RowRules:
    """The row rules of the command line (table/row_rules.py)."""
    size = SizeRule(c=a.min_l_over_xi, A=a.xi_amplitude, inv_z=a.inv_z)
    return RowRules(include_unconverged=a.include_unconverged, size=size,
                    realisation=a.realisation, realisation_from=a.realisation_from,
                    realisation_assumed=a.realisation_scatter)  # fmt: skip


def _options(a) -> FitOptions:
    """The options every fit of ``fit`` and ``scan`` shares, from their command line: one object."""
    return FitOptions(bootstrap=a.bootstrap, seed=a.seed, workers=a.workers, f2_prior=a.f2_prior,
                      rows=_rows(a), progress=Progress(quiet=a.quiet))  # fmt: skip


def _with_xi(table, a):
    """The table with the measured xi of every --xi table attached at its state points (the
    finite-size rule then judges those rows on the measured L/xi: table/measured_xi.py)."""
    if not getattr(a, "xi", None):
        return table
    return attach(table, [load_table(t) for t in a.xi], a.xi)


def _main_fit(a) -> int:
    table = _with_xi(load_table(a.table), a)
    lo, hi = _phi_window(a, table)
    opts = _options(a)
    kw = dict(x_max=a.x_max, phi_min=lo, phi_max=hi, order=a.order, order2=a.order2,
              drop_invalid=a.drop_invalid, options=opts)  # fmt: skip
    source = None
    if a.omega_z_from_rate_max is not None:  # omega/z from a broader window, then this one
        if a.model != "corrections":
            raise AnalysisError("--omega-z-from-rate-max applies to --model corrections")
        source = fit_scaling(table, a.observable, "corrections",
                             rate_max=a.omega_z_from_rate_max, **kw)  # fmt: skip
    r = fit_scaling(table, a.observable, a.model, rate_max=a.rate_max, start=_pairs(a.start),
                    fixed=_pairs(a.fix), omega_z_from=source, **kw)  # fmt: skip
    if a.systematics != "off":
        r = with_systematics(r, table, full=a.systematics == "all", rows=opts.rows,
                             progress=opts.progress)  # fmt: skip
    d = r.to_dict()
    _emit(d, a.json, fit_text(d))
    return 0 if r.converged else 1


def _main_scan(a) -> int:
    table = _with_xi(load_table(a.table), a)
    lo, hi = _phi_window(a, table)
    res = scan(
        table, observables=a.observable.split(","), models=a.model.split(","),
        rate_max=a.rate_max, x_max=a.x_max, phi_min=lo, phi_max=hi,
        order=a.order, order2=a.order2, drop_invalid=a.drop_invalid, threshold=a.threshold,
        fixed=_pairs(a.fix), options=_options(a),
    )  # fmt: skip
    if a.out:
        out = Path(a.out)
        out.mkdir(parents=True, exist_ok=True)
        write_text_atomic(out / "scan.csv", res.to_frame().to_csv(index=False))
        write_text_atomic(out / "verdict.json", json.dumps(res.verdict, indent=1, allow_nan=False))
        from .figures.rheology import (  # matplotlib-heavy: only where plots are asked for
            FigureSkipped,
            fig_scan,
        )

        not_drawn = []
        for m in sorted({f.model for f in res.fits}):
            for which in ("params", "exponents") + (("omega",) if m == "corrections" else ()):
                try:
                    fig_scan(res, m, out / f"scan_{m}_{which}.png", which)
                except FigureSkipped as exc:  # nothing to show: said once, not an error
                    not_drawn.append(f"scan_{m}_{which}.png: {exc}")
        if not_drawn:
            print(f"figures not drawn, having nothing to show: {'; '.join(not_drawn)}",
                  file=sys.stderr)  # fmt: skip
    verdict = "\n".join(res.verdict["summary"])
    if a.json:
        _emit(res.to_json_list(), True, "")
        print(verdict, file=sys.stderr)
    else:
        df = res.to_frame()
        cols = [c for c in ("observable", "model", "rate_max", "x_max", "converged", "chi2_dof",
                            "n_points", "phi_J", "phi_J_err", "q", "q_err", "inv_znu",
                            "inv_znu_err", "beta", "beta_err", "omega_z", "omega_z_err")
                if c in df]  # fmt: skip
        print(df[cols].to_string(index=False))
        print("\nverdict:\n" + verdict)
    return 0


def _headline_p(table, rows: RowRules | None = None):
    """The headline leading fit of p (the report's rule, :func:`.scaling.choices.headline`: its
    windows, |x| <= 0.4, the default phi window, covariance errors, each with its jackknife)."""
    lo, hi = parse_phi_window("auto", table)
    fits = [with_jackknife(fit_scaling(table, "p", "leading", rate_max=rm, x_max=X_MAX,
                                       phi_min=lo, phi_max=hi, drop_invalid=True, rows=rows),
                           table, rows) for rm in rate_max_grid(table)]  # fmt: skip
    return headline(fits, "p")


def _finite_size_inv_z(table, a) -> tuple[float, str]:
    """1/z of the finite-size study: given, else :func:`.scaling.choices.size_inv_z` of the
    headline leading fit of p (:func:`_headline_p`)."""
    if a.inv_z is not None:
        return a.inv_z, "given"
    return size_inv_z(_headline_p(table, _rows(a)))


def _main_finite_size(a) -> int:
    frames = [load_table(t) for t in a.tables]
    table = _with_xi(load_table(pd.concat(frames, ignore_index=True)), a)
    rules = _rows(a)
    table, _ = rules.converged(table, np.ones(len(table), bool))
    inv_z, how = _finite_size_inv_z(table, a)
    res = study(table, inv_z, rule=rules.size, phi=a.phi)
    res.update(inv_z_source=how, table_N=sorted({float(n) for n in table.get("N", [])}))
    _emit(res, a.json, finite_size_text(res))
    return 0


def _add_finite_size(sub) -> None:
    s = sub.add_parser("finite-size", help="N-pairs at equal (phi, rate): A of xi, where they "
                       "agree, and which (N, rate) the finite-size rule calls safe")  # fmt: skip
    s.add_argument("tables", nargs="+", metavar="TABLE",
                   help="one or more tables (joined): e.g. a campaign's and its check at another N")  # fmt: skip
    s.add_argument("--phi", type=float, help="phi at which L is taken (default: the pairs' median)")
    s.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    _row_args(s)
    s.add_argument("--quiet", action="store_true", help="no progress on stderr")
    s.set_defaults(func=_main_finite_size)


def _main_xi(a) -> int:
    frames = [load_table(t) for t in a.tables]
    main = load_table(pd.concat(frames, ignore_index=True))
    if a.phi_J is not None:
        pj, inv_z, how = a.phi_J, None, "not compared (--phi-J given)"
    else:  # the headline leading fit of p (the report's rule) of --fit-table, else the tables'
        h = _headline_p(load_table(a.fit_table) if a.fit_table else main)
        if h is None:
            raise AnalysisError(f"no acceptable leading fit of p in {a.fit_table or 'the joined tables'} "
                                "gives phi_J: give --phi-J or --fit-table")  # fmt: skip
        pj = h.value("phi_J")
        inv_z, how = size_inv_z(h)
    res = measured_xi_study(frames, a.tables, [main], phi_J=pj, inv_z_fit=inv_z,
                            inv_z_fit_source=how)  # fmt: skip
    _emit(res, a.json, xi_text(res))
    return 0


def _add_xi(sub) -> None:
    s = sub.add_parser("xi", help="the measured correlation length: xi per state point, its power "
                       "law in the rate near phi_J against the fit's 1/z, its rate-independent "
                       "values below phi_J, the N-pairs against the measured L/xi")  # fmt: skip
    s.add_argument("tables", nargs="+", help="tables whose runs measured xi (joined for the fit "
                   "of phi_J and for the N-pairs): e.g. a campaign's at two N")  # fmt: skip
    s.add_argument("--fit-table", metavar="TABLE", help="the campaign table whose headline leading "
                   "fit of p gives phi_J and the 1/z set beside xi's (default: the joined tables)")  # fmt: skip
    s.add_argument("--phi-J", type=float, help="phi_J, instead of a fit (then no 1/z comparison)")
    s.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    s.set_defaults(func=_main_xi)


def _main_hardcore(a) -> int:
    table = load_table(a.table)
    pj = None
    if a.phi_J is None:  # the scaling fit's phi_J picks phi for Eq. (38), as in the paper
        pj, _ = scaling_phi_J(table, X_MAX)
    res = hardcore_analysis(table, phi_mu=a.phi_mu, phi_J=a.phi_J, phi_J_scaling=pj,
                            tol_sigma=a.tol_sigma, I_max=a.I_max)  # fmt: skip
    d = {k: v.to_dict() for k, v in res.items()}
    text = "\n".join(
        f"{k}: " + ", ".join(f"{n}={v:.5g}" for n, v in dd.items()
                             if isinstance(v, float) and not n.endswith("_err"))
        + f" (converged={dd['converged']}, n={dd['n_points']})"
        for k, dd in d.items()
    )  # fmt: skip
    _emit(d, a.json, text + "\nrule: " + d["dilatancy"]["rule"])
    return 0


def _main_figures(a) -> int:
    from .figures.catalogue import make_all  # matplotlib-heavy: imported here for a fast start-up

    table = _with_xi(load_table(a.table), a)
    lo, hi = _phi_window(a, table)
    leading, selection = figure_fits(table, phi_window=(lo, hi), x_max=a.x_max,
                                     drop_invalid=a.drop_invalid, rate_max=a.rate_max,
                                     collapse_window=a.collapse_rate_max)  # fmt: skip
    sc = None
    if not a.no_scan:
        sc = scan(table, rate_max=a.scan_rate_max, x_max=a.scan_x_max, phi_min=lo, phi_max=hi,
                  drop_invalid=a.drop_invalid)  # fmt: skip
    pj, _ = scaling_phi_J(table, X_MAX)  # the phi_J the laws use, as the report's
    hc, also = None, {}
    try:
        hc = hardcore_analysis(table, phi_J_scaling=pj)
    except AnalysisError as exc:  # said in make_all's one line with the other figures not drawn
        also = {"fig14-16 (hard-core laws)": str(exc)}
    paths = make_all(table, a.out, leading=leading, marked=marked(leading), scan=sc, hardcore=hc,
                     laws_phi_J=pj, collapse_selection=selection, also=also)  # fmt: skip
    _emit({"figures": [str(p) for p in paths]}, a.json, "\n".join(str(p) for p in paths))
    return 0


def _phi_args(sp) -> None:
    sp.add_argument("--phi-min", type=float, help="overrides --phi-window")
    sp.add_argument("--phi-max", type=float, help="overrides --phi-window")
    sp.add_argument("--phi-window", default="auto",
                    help="auto (the paper's 0.838-0.846 offsets around a first phi_J), "
                         "paper, all, or LO,HI")  # fmt: skip


def _common(sp) -> None:
    """Arguments of fit and scan."""
    sp.add_argument("table", help="CSV with columns phi, rate, p, p_err, sigma, sigma_err")
    sp.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    sp.add_argument("--drop-invalid", action="store_true",
                    help="drop rows with NaN/non-positive values or errors instead of failing")  # fmt: skip
    _phi_args(sp)
    sp.add_argument("--bootstrap", type=int, default=0, metavar="N",
                    help="errors from N parametric bootstrap replicas (default: covariance)")  # fmt: skip
    sp.add_argument("--seed", type=int, default=0, help="seed of the bootstrap replicas")
    sp.add_argument("--workers", type=int, help="bootstrap processes (default: all cores)")
    sp.add_argument("--order", type=int, help="order of f1 (default 5; 4 with corrections)")
    sp.add_argument("--order2", type=int, help="order of f2 in Eq. (36) (default 3)")
    sp.add_argument("--fix", help="hold parameters, e.g. q=0.4,inv_znu=0.4 or beta=5.7,y=1")
    sp.add_argument("--f2-prior", type=float, default=F2_PRIOR, metavar="W",
                    help=f"width of the prior on f2's exponent, b_n x_max^n ~ N(0, W^2) (default "
                         f"{F2_PRIOR:g}; 0: none)")  # fmt: skip
    _row_args(sp)
    sp.add_argument("--quiet", action="store_true", help="no progress on stderr")


def _row_args(sp) -> None:
    """Which rows enter the fits and with which errors (table/row_rules.py)."""
    g = sp.add_argument_group("rows")
    g.add_argument("--include-unconverged", action="store_true",
                   help="keep the rows with errors_converged = False (default: left out)")  # fmt: skip
    g.add_argument("--min-l-over-xi", type=float, default=MIN_L_OVER_XI, metavar="C",
                   help=f"finite-size rule: only rows with L/xi >= C (default {MIN_L_OVER_XI:g}, "
                        "measured on the shipped N = 1024 / 4096 pairs; 0: every row)")  # fmt: skip
    g.add_argument("--xi-amplitude", type=float, metavar="A",
                   help=f"A of xi = A rate^(-1/z) (default: from the table's N-pairs where they "
                        f"determine it, else {A_DEFAULT:g} at 1/z = {INV_Z_REF:.3g})")  # fmt: skip
    g.add_argument("--inv-z", type=float, metavar="Z",
                   help=f"1/z of xi (default: the fit's 1/z nu times nu = {NU:g})")  # fmt: skip
    g.add_argument("--xi", metavar="TABLE", action="append",
                   help="a table of runs that measured their velocity correlations (repeatable): "
                        "its xi, pooled over seeds, is the measured L/xi of this table's rows at "
                        "the same (N, phi, rate); a row's own xi comes first, the law where "
                        "neither has one")  # fmt: skip
    g.add_argument("--realisation", choices=REALISATION_MODES, default="auto",
                   help="the realisation term: measured where state points have >= 2 seeds "
                        "(auto), or off")  # fmt: skip
    g.add_argument("--realisation-from", metavar="TABLE",
                   help="measure the realisation term in another table (e.g. the union of two "
                        "campaigns' seeds) and carry it to this one's rows")  # fmt: skip
    g.add_argument("--realisation-scatter", type=float, metavar="REL",
                   help="relative realisation scatter assumed where none is measured")  # fmt: skip


def _add_fit(sub) -> None:
    f = sub.add_parser("fit", help="one fit in one window")
    _common(f)
    f.add_argument("--observable", choices=("p", "sigma"), default="p",
                   help="the stress fitted: pressure p or shear stress sigma [p]")  # fmt: skip
    f.add_argument("--model", choices=("leading", "corrections", "log"), default="leading",
                   help="Eq. (11) leading form, Eq. (18) with corrections, or App. B's log form")  # fmt: skip
    f.add_argument("--rate-max", type=_float_or_none, default=None, help="default: all rates")
    f.add_argument("--x-max", type=_float_or_none, default=X_MAX,
                   help=f"|x| cut (default {X_MAX}; 'none' for no cut)")  # fmt: skip
    f.add_argument("--start", help="starting values, e.g. phi_J=0.843,inv_znu=0.3")
    f.add_argument("--systematics", choices=("one", "all", "off"), default="one",
                   help="the systematic interval: x_max, phi window and order of f1 varied one "
                        "at a time (one, 6 more fits), in every combination (all, 26) or off")  # fmt: skip
    f.add_argument("--omega-z-from-rate-max", type=float, metavar="R",
                   help="corrections form: hold omega/z at the corrections fit of the window "
                        "rate_max R (broader: same x_max and phi window), its bootstrap "
                        "distribution propagated (for a window that cannot resolve omega/z)")  # fmt: skip
    f.set_defaults(func=_main_fit)


def _add_scan(sub) -> None:
    s = sub.add_parser("scan", help="fits over a rate_max x x_max grid, with the drift verdict")
    _common(s)
    s.add_argument("--observable", default="p,sigma", help="comma list (default p,sigma)")
    s.add_argument("--model", default="leading,corrections", help="comma list")
    s.add_argument(
        "--rate-max", type=_floats, default=None, help="comma list (default: from table)"
    )
    s.add_argument("--x-max", type=_floats, default=list(DEFAULT_X_MAX), help="comma list")
    s.add_argument("--threshold", type=float, default=3.0, help="drift/agreement threshold, sigma")
    s.add_argument("--out", help="directory for scan.csv, verdict.json and the scan plots")
    s.set_defaults(func=_main_scan)


def _add_hardcore(sub) -> None:
    h = sub.add_parser("hardcore", help="dilatancy and friction laws, Sec. V D")
    h.add_argument("table", help="CSV with columns phi, rate, p, p_err, sigma, sigma_err")
    h.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    h.add_argument("--phi-mu", type=float, help="phi for mu(rate), Eq. (38)")
    h.add_argument("--phi-J", type=float, help="fix phi_J in Eq. (32) and use it to choose phi-mu")
    h.add_argument(
        "--tol-sigma",
        type=float,
        default=2.0,
        help="a plateau's B_p agrees with the lowest rate's within this many errors [2]",
    )
    h.add_argument("--I-max", type=float, default=I_MAX,
                   help=f"hard-core points have I = rate/sqrt(p) <= this [{I_MAX:g}]")  # fmt: skip
    h.set_defaults(func=_main_hardcore)


def _add_figures(sub) -> None:
    g = sub.add_parser("figures", help="write all figures")
    g.add_argument("table", help="CSV with columns phi, rate, p, p_err, sigma, sigma_err")
    g.add_argument("--out", required=True, help="folder for the figures")
    g.add_argument("--json", action="store_true", help="print the figures' paths as JSON")
    g.add_argument(
        "--drop-invalid",
        action="store_true",
        help="drop rows with non-finite or non-positive values instead of refusing",
    )
    g.add_argument(
        "--rate-max",
        type=_float_or_none,
        default=None,
        help="the largest window the headline is chosen from (default: all)",
    )
    g.add_argument("--x-max", type=_float_or_none, default=X_MAX,
                   help="the fits' |x| cut")  # fmt: skip
    _phi_args(g)
    g.add_argument("--collapse-rate-max", type=float,
                   help="rate_max of the Fig. 5 collapse (default: the report's headline, the "
                        "narrowest acceptable window that survives the seed jackknife, else the "
                        "narrowest with enough points)")  # fmt: skip
    g.add_argument(
        "--scan-rate-max",
        type=_floats,
        default=None,
        help="comma list of the scan's windows (default: from the table)",
    )
    g.add_argument("--scan-x-max", type=_floats, default=list(DEFAULT_X_MAX),
                   help="comma list of the scan's |x| cuts")  # fmt: skip
    g.add_argument("--no-scan", action="store_true", help="skip the scan (faster)")
    g.add_argument("--xi", metavar="TABLE", action="append",
                   help="a table of runs that measured xi (repeatable), as report --xi: the fits "
                        "judge the rows at its state points on the measured L/xi")  # fmt: skip
    g.set_defaults(func=_main_figures)


def _main_report(a) -> int:
    t0 = time.perf_counter()
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):  # LM probes far out
        nums = write_report(a.table, a.out, bootstrap=a.bootstrap, seed=a.seed,
                            workers=a.workers, report=a.report, readme=a.readme,
                            fss=a.fss, compare=a.compare or (), facts=a.facts,
                            xi=a.xi or ())  # fmt: skip
    print(render_markdown(nums))
    note = "refreshed" if nums["report_updated"] else "absent, not written (its prose is by hand)"
    print(f"numbers.json, numbers.md and {len(nums['figures'])} figures in {a.out}; REPORT.md "
          f"{note}; {time.perf_counter() - t0:.0f} s", file=sys.stderr)  # fmt: skip
    return 0


def _add_report(sub) -> None:
    r = sub.add_parser("report", help="a campaign's figures, numbers.json and REPORT.md's numbers")
    r.add_argument("table", help="the shipped table.csv (quoted as given in every command)")
    r.add_argument("--out", required=True, help="folder for figures, numbers.json, numbers.md")
    r.add_argument("--report", help="REPORT.md whose generated block to refresh (default: "
                   "OUT/REPORT.md, if it exists)")  # fmt: skip
    r.add_argument("--bootstrap", type=int, default=DEFAULT_BOOTSTRAP, metavar="N",
                   help=f"bootstrap replicas per fit (default {DEFAULT_BOOTSTRAP})")  # fmt: skip
    r.add_argument("--seed", type=int, default=0, help="seed of every fit's bootstrap")
    r.add_argument("--readme", help=f"also refresh the Results table between {README_BEGIN} and "
                   f"{README_END} in this file (the repository's README.md)")  # fmt: skip
    r.add_argument("--workers", type=int, help="bootstrap processes (default: all cores)")
    r.add_argument("--fss", metavar="TABLE", help="a companion table at another N on some of the "
                   "same state points: the finite-size check and Fig. 17 (with --compare or "
                   "--facts, its rows also join the campaign part's finite-size study)")  # fmt: skip
    r.add_argument("--compare", metavar="TABLE", action="append",
                   help="another campaign's table (repeatable): its leading fits on its "
                   "finite-size-safe rows side by side, and its rows in the realisation and "
                   "finite-size study over all tables (the campaign part)")  # fmt: skip
    r.add_argument("--xi", metavar="TABLE", action="append",
                   help="a table of runs that measured xi (repeatable): the fits judge the "
                   "main table's rows at its state points on the measured L/xi, and the campaign "
                   "part shows xi against the rate and phi and the N-pairs against it")  # fmt: skip
    r.add_argument("--facts", metavar="FILE",
                   help="a flat JSON object of campaign facts the analysis cannot compute (CPU, "
                   "what the closed loop placed, the paper's campaign priced; keys in "
                   "docs/analysis.md); absent: each fact 'not given'")  # fmt: skip
    r.set_defaults(func=_main_report)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="bagnold-analysis", description=DESCRIPTION)
    sub = p.add_subparsers(dest="cmd", required=True)
    for add in (
        _add_fit,
        _add_scan,
        _add_finite_size,
        _add_xi,
        _add_hardcore,
        _add_figures,
        _add_report,
    ):
        add(sub)
    return p


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        if getattr(args, "realisation_from", None) is not None:  # read once, here at the edge
            args.realisation_from = read_table(args.realisation_from)
        return args.func(args)
    except AnalysisError as exc:
        print(f"bagnold-analysis: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader of stdout left (| head): stop quietly, as a Unix tool
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


if __name__ == "__main__":
    sys.exit(main())
