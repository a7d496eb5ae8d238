"""The numbers of ``bagnold-analysis report``: everything its ``numbers.json`` holds.

:func:`compute_numbers` takes a loaded state-point table (:class:`.table.load.TableFile`) and
gives:

* the leading fit, Eq. (11)/(35), of p and sigma for each rate_max of the table
  (``rate_max_grid``) at |x| <= 0.4 with parametric-bootstrap 68 % intervals and the drift verdict
  of :func:`.scaling.scan.drift_verdict` on those intervals; the corrections fit, Eq. (18)/(36), in the
  same windows against Table I; the Bagnold plateau below phi_J and the range of inertial number
  I reached; the hard-core laws of Sec. V D exactly as ``bagnold-analysis hardcore`` gives them;
  the window scan's summary (Figs. 4, 6, 7, 9-12, covariance errors); the sha256 of the table;
  and, with each number, the command that reproduces it;
* with ``fss``, the finite-size check (Fig. 17).

It writes nothing: :mod:`.report.writer` draws the figures from the fits it also returns
(:func:`numbers_and_fits`) and adds the list of the paper's figures not drawn, and why.

Deterministic: every fit is seeded (bootstrap replica i of a fit is the same for any number of
worker processes, :mod:`.scaling.bootstrap`), so the same table, ``--bootstrap`` and ``--seed`` give the
same numbers. The paper's values they are compared with are :mod:`.paper`'s.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from .. import agreement, paper
from ..errors import AnalysisError
from ..finite import finite as _num
from ..laws.hardcore import I_MAX, hardcore_analysis, hardcore_points
from ..scaling.choices import X_MAX, headline, parse_phi_window, rate_max_grid, scaling_phi_J
from ..scaling.fit import fit_scaling
from ..scaling.jackknife import with_jackknife
from ..scaling.result import MIN_RATES, P_ACCEPT, realisation_status
from ..scaling.scan import THRESHOLD_SIGMA, ScanResult, scan, verdicts
from ..scaling.stability import with_selection_probe
from ..scaling.systematics import with_systematics
from ..table.load import TableFile, load_table, seed_means

DEFAULT_BOOTSTRAP = 100
LEAD_PARAMS = ("phi_J", "q", "inv_znu", "beta", "y")
CORR_PARAMS = LEAD_PARAMS + ("omega_z", "omega_nu")
PAPER_MATCH_FACTOR = 3.0  # a window of ours is compared with the paper's within this factor
#: the paper's name of each figure file, for the list of those not drawn
FIGURE_LABELS = {"fig01_state_points.png": "Fig. 1", "fig02_raw_p_sigma.png": "Fig. 2",
                 "fig03_bagnold.png": "Fig. 3", "fig05_collapse_leading.png": "Fig. 5",
                 "fig08_O_over_rate_q.png": "Fig. 8", "fig13_mu_vs_phi.png": "Fig. 13",
                 "fig04_06_scan_leading.png": "Figs. 4, 6",
                 "fig07_scan_leading_exponents.png": "Fig. 7",
                 "fig09_10_scan_corrections.png": "Figs. 9, 10",
                 "fig11_scan_corrections_exponents.png": "Fig. 11",
                 "fig12_scan_corrections_omega.png": "Fig. 12",
                 "fig14_mu_vs_rate.png": "Fig. 14", "fig15_dilatancy.png": "Fig. 15",
                 "fig16_friction_phi.png": "Fig. 16"}  # fmt: skip
FSS_FIGURE = "fig17_finite_size.png"
#: the paper's figures the report does not draw, and why
NOT_DRAWN = {
    "Fig. 17": "finite-size comparison: needs a companion table at another N (--fss)",
    "Figs. 18-21": "logarithmic corrections (App. B): not part of the report (bagnold-analysis "
    "scan --model log draws them)",
}


# ----------------------------------------------------------------------------- helpers


def table_sha256(path) -> str:
    """The sha256 of a file, as numbers.json records its table's: for a reader checking that
    numbers.json was made from the table beside it (the report takes it from the bytes it read,
    :class:`.table.load.TableFile`)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


#: the windows the campaign reports are to reach (issue 31: 1e-4 down in quarter decades)
WANTED_RATE_MAX = (1e-4, 5.62e-5, 3.16e-5, 1.78e-5, 1e-5, 5.62e-6, 3.16e-6, 1.78e-6, 1e-6)


def windows_not_reached(table, grid, min_rates: int = MIN_RATES) -> list[float]:
    """The rate_max of :data:`WANTED_RATE_MAX` at or above the table's floor that leave fewer
    than ``min_rates`` of the table's rates at or below them: windows the data do not reach."""
    rates = np.unique(load_table(table)["rate"].to_numpy(float))
    out = []
    for w in WANTED_RATE_MAX:
        n = int(np.sum(rates <= w * (1 + 1e-9)))
        if 0 < n < min_rates:
            out.append(w)
    return out


def rate_arg(v) -> str:
    """A rate_max as a command line takes it: ``%g``, or ``none`` for all rates."""
    return "none" if v is None else f"{v:g}"


def _fit_command(table_arg, obs, model, rm, bootstrap, seed) -> str:
    boot = f" --bootstrap {bootstrap} --seed {seed}" if bootstrap else ""
    return (f"bagnold-analysis fit {table_arg} --observable {obs} --model {model} "
            f"--rate-max {rate_arg(rm)} --x-max {X_MAX:g} --drop-invalid{boot}")  # fmt: skip


def _fit_record(f, names, command) -> dict:
    rec = {
        "observable": f.observable, "model": f.model, "rate_max": _num(f.rate_max),
        "x_max": _num(f.x_max), "phi_min": _num(f.phi_min), "phi_max": _num(f.phi_max),
        "converged": bool(f.converged), "acceptable": bool(f.acceptable),
        "chi2_dof": _num(f.chi2_dof), "chi2_pvalue": _num(f.chi2_pvalue),
        "n_points": int(f.n_points), "errors": f.errors, "message": f.message,
        "selection_settled": bool(f.selection_settled), "p_accept": P_ACCEPT,
        "n_rates": int(f.n_rates) if f.converged else None, "min_rates": MIN_RATES,
        "command": command, "left_out": left_out(f.rows),
        "realisation_term": realisation_status(f.rows),
        "systematic": _systematic_summary(f.systematics),
        "jackknife": _jackknife_summary(f.jackknife),
    }  # fmt: skip
    if f.model == "corrections":
        rec["correction_resolved"] = f.correction_resolved
        rec["correction_needed"] = f.correction_needed
        rec["correction_determined"] = f.correction_determined
        rec["resolved_by_errors"] = f.resolved_by_errors
        rec["omega_z_verdict"] = f.omega_z_verdict  # the profile's (None: no profile walked)
        rec["selection_probe"] = f.probe  # .scaling.stability (None: not probed)
    mm = f.multimodal() if f.converged else {}
    for n in names:  # a fit that did not converge determines nothing: no digits (issue 30)
        rec[n] = _param_record(f, n, mm.get(n))
    return rec


def _param_record(f, n, multimodal) -> dict:
    """One parameter: value, statistical interval and error; the interval without the
    realisation term (where that term is active), the systematic interval (the spread over the
    analysis choices, :mod:`.scaling.systematics`) and, where the value lies outside its own interval,
    the modes of its replicas."""
    if not f.converged:
        return {"value": None, "lo": None, "hi": None, "err": None, "without": None,
                "systematic": None, "modes": None}  # fmt: skip
    lo, hi = f.interval(n)
    d = {"value": _num(f.value(n)), "lo": _num(lo), "hi": _num(hi), "err": _num(f.error(n))}
    w = f.without
    d["without"] = None
    if w is not None and w.converged:
        wlo, whi = w.interval(n)
        d["without"] = {"lo": _num(wlo), "hi": _num(whi)}
    sy = ((f.systematics or {}).get("params") or {}).get(n)
    d["systematic"] = None if sy is None else {"lo": _num(sy["lo"]), "hi": _num(sy["hi"]),
                                               "n": int(sy["n"])}  # fmt: skip
    jk = ((f.jackknife or {}).get("spread") or {}).get(n)
    d["seeds"] = None if jk is None else {"lo": _num(jk["lo"]), "hi": _num(jk["hi"]),
                                          "n": int(jk["n"])}  # fmt: skip
    # the quoted interval: the statistical one joined with the seeds' spread (issue 39)
    q = [v for v in (d["lo"], d["hi"]) if v is not None]
    if jk is not None and jk["n"] and len(q) == 2:
        q = [min(q[0], jk["lo"]), max(q[1], jk["hi"])]
    d["quoted"] = {"lo": _num(q[0]), "hi": _num(q[1])} if len(q) == 2 else None
    d["modes"] = None if multimodal is None else [
        {"value": _num(m["value"]), "weight": _num(m["weight"])} for m in multimodal["modes"]]  # fmt: skip
    return d


def _jackknife_summary(jk) -> dict | None:
    """The seed jackknife (:mod:`.scaling.jackknife`): its verdict, failures and replicas."""
    if not jk:
        return None
    keep = ("replica", "failed", "n_points", "state_points", "phi_J", "beta", "z")
    return {"robust": jk["robust"], "n_replicas": jk["n_replicas"], "n_failed": jk["n_failed"],
            "consistent": jk["consistent"], "max_z": jk["max_z"], "collapse": jk["collapse"],
            "replicas": [{k: r.get(k) for k in keep} for r in jk["replicas"]]}  # fmt: skip


def _systematic_summary(sy) -> dict | None:
    """How many analysis-choice variants there were and how many the data accept."""
    if not sy:
        return None
    bad = [{k: v.get(k) for k in ("x_max", "phi_scale", "order", "why")}
           for v in sy["variants"] if not v["acceptable"]]  # fmt: skip
    return {"mode": sy["mode"], "n_variants": int(sy["n_variants"]),
            "n_acceptable": int(sy["n_acceptable"]), "choices": sy["choices"], "rejected": bad}  # fmt: skip


def left_out(rows: dict) -> dict:
    """What the row rules left out of a fit's window, and why, with counts (:mod:`.table.row_rules`)."""
    if not rows:
        return {}
    u, f = rows.get("unconverged") or {}, rows.get("finite_size") or {}
    r = rows.get("realisation") or {}
    size = {k: f.get(k) for k in ("c", "active", "A_source", "inv_z_source", "note")}
    size.update(n=int(f.get("n", 0)), at=f.get("at", []), A=_num(f.get("A")),
                inv_z=_num(f.get("inv_z")), min_l_over_xi_kept=_num(f.get("min_l_over_xi_kept")))  # fmt: skip
    basis = f.get("basis") or {}
    if any(v["in_window"] for b, v in basis.items() if b != "law"):  # rows judged on a measured xi
        size["basis"] = basis
    return {"unconverged": {"n": int(u.get("n", 0)), "at": u.get("at", []),
                            "included": bool(u.get("include_unconverged"))},
            "finite_size": size,
            "realisation": {"rows": r.get("rows"), "unmeasured_at": r.get("unmeasured_at", []),
                            "cells": len(r.get("cells", []))}}  # fmt: skip


def _law_record(law) -> dict:
    """A hard-core law as ``bagnold-analysis hardcore`` gives it, without the digits of a law
    that did not converge: where the fit fails (a flat valley, a singular Jacobian) its
    parameters land anywhere along the valley, differently on another CPU, and say nothing;
    they are null and listed as ``undetermined``."""
    d = law.to_dict()
    if law.converged:
        return d
    gone = [n for n in (*law.names, *law.derived) if d.get(n) is not None]
    for n in gone:
        d[n] = d[f"{n}_err"] = None
    d["chi2_dof"] = None
    d["undetermined"] = list(law.names) + list(law.derived)
    return d


def _paper_leading(obs, rm) -> dict | None:
    """The paper's leading-fit beta for the window nearest ``rm`` within PAPER_MATCH_FACTOR."""
    if rm is None:
        return None
    best = min(paper.LEADING_BETA, key=lambda r: abs(np.log(r / rm)))
    if abs(np.log(best / rm)) > np.log(PAPER_MATCH_FACTOR):
        return None
    v, e = paper.LEADING_BETA[best][obs]
    return {"rate_max": best, "beta": v, "beta_err": e}


def _z_table_i(rec) -> dict:
    """|ours - Table I| / combined error, for an acceptable fit whose decaying correction the data
    determine only (omega/z <= 0 is no correction to scaling: its exponents are not the paper's
    kind; on a flat valley of omega/z the distance says nothing: issue 39)."""
    out = {}
    w = (rec.get("omega_z") or {}).get("value")
    usable = (
        rec["acceptable"] and bool(rec.get("correction_determined")) and w is not None and w > 0
    )
    for n, (pv, pe) in paper.TABLE_I.items():
        d = rec.get(n) or {}
        if usable and d.get("value") is not None and d.get("err"):
            out[n] = float(abs(d["value"] - pv) / np.hypot(d["err"], pe))
        else:
            out[n] = None
    return out


# ----------------------------------------------------------------------------- the numbers


def scaling_numbers(table, table_arg, *, bootstrap, seed, workers, corrections=True,
                    systematics=True):  # fmt: skip
    """Leading (and corrections) fits of p and sigma for each rate_max, each with its systematic
    interval (``systematics``); one drift verdict per form."""
    lo, hi = parse_phi_window("auto", table)
    grid = rate_max_grid(table)
    kw = dict(x_max=X_MAX, phi_min=lo, phi_max=hi, drop_invalid=True)
    lead_fits, corr_fits, lead_rows, corr_rows = [], [], [], []
    for obs in ("p", "sigma"):
        for rm in grid:
            f = fit_scaling(table, obs, "leading", rate_max=rm, bootstrap=bootstrap, seed=seed,
                            workers=workers, **kw)  # fmt: skip
            f = with_jackknife(with_systematics(f, table) if systematics else f, table)
            lead_fits.append(f)
            rec = _fit_record(f, LEAD_PARAMS, _fit_command(table_arg, obs, "leading", rm,
                                                           bootstrap, seed))  # fmt: skip
            rec["paper"] = _paper_leading(obs, rm)
            lead_rows.append(rec)
            if not corrections:
                continue
            c = fit_scaling(table, obs, "corrections", rate_max=rm, leading=f,
                            bootstrap=bootstrap, seed=seed, workers=workers, **kw)  # fmt: skip
            c = with_jackknife(with_systematics(c, table) if systematics else c, table)
            c = with_selection_probe(c, table)
            corr_fits.append(c)
            rec = _fit_record(c, CORR_PARAMS, _fit_command(table_arg, obs, "corrections", rm,
                                                           bootstrap, seed))  # fmt: skip
            rec["z_vs_table_I"] = _z_table_i(rec)
            corr_rows.append(rec)
    out = {"phi_window": [_num(lo), _num(hi)], "rate_max_grid": grid, "leading": lead_rows,
           "rate_floor": float(table["rate"].min()),
           "windows_not_reached": windows_not_reached(table, grid)}  # fmt: skip
    out["leading_verdict"] = _verdict(lead_fits)
    if corrections:
        out["corrections"] = corr_rows
        out["corrections_verdict"] = _verdict(corr_fits)
    return out, lead_fits, corr_fits


def _verdict(fits) -> dict:
    """The one drift verdict (and p/sigma agreement) of a scan over rate_max, over the
    *acceptable* windows only (the parameters of a fit the data reject, by chi2 or an unsettled
    selection, say nothing about self-consistency), with the errors it rests on named
    (:func:`.scaling.scan.verdicts`: the fits' statistical intervals, and the realisation term's status;
    the systematic intervals do not enter it)."""
    ok = [f for f in fits if f.acceptable]
    v = verdicts(ok, THRESHOLD_SIGMA)
    per = {}
    for d in v["drift"]:
        per.setdefault(d["observable"], {})[d["parameter"]] = {
            "verdict": d["verdict"],
            "max_z": _num(d.get("max_z")),
            "n_windows": d["n_windows"],
        }
    lines = [f"{len(ok)} of {len(fits)} windows are acceptable fits and enter the verdict"]
    if not ok:
        return {"threshold_sigma": THRESHOLD_SIGMA, "errors": "no acceptable window: no verdict",
                "per_parameter": {}, "summary": lines}  # fmt: skip
    return {"threshold_sigma": THRESHOLD_SIGMA, "errors": v["errors"], "per_parameter": per,
            "summary": lines + v["summary"]}  # fmt: skip


def bagnold_numbers(table, phi_J) -> dict:
    """The Bagnold plateau below phi_J (hard-core rule of :mod:`.laws.hardcore`) and the I reached."""
    df = load_table(table)
    df = df[np.isfinite(df["p"]) & (df["p"] > 0)]
    I_all = df["rate"] / np.sqrt(df["p"])
    pts = hardcore_points(df, I_max=np.inf)
    per_phi = []
    for ph, g in df[df["phi"] < phi_J].groupby("phi"):
        g = g.sort_values("rate")
        B = g["p"] / g["rate"] ** 2
        plateau = pts[np.isclose(pts["phi"], ph)]
        per_phi.append({
            "phi": float(ph), "rates": [float(r) for r in g["rate"]],
            "B_p_lowest_rate": float(B.iloc[0]),
            "B_p_err_lowest_rate": float(g["p_err"].iloc[0] / g["rate"].iloc[0] ** 2),
            "B_p_ratio_highest_to_lowest": float(B.iloc[-1] / B.iloc[0]),
            "plateau_rates": [float(r) for r in sorted(plateau["rate"])],
        })  # fmt: skip
    below = df[df["phi"] < phi_J]
    I_below = below["rate"] / np.sqrt(below["p"])
    return {
        "phi_J_used": float(phi_J), "per_phi": per_phi,
        "I_min": float(I_all.min()), "I_max": float(I_all.max()),
        "I_min_below_phi_J": _num(I_below.min()) if len(below) else None,
        "I_max_below_phi_J": _num(I_below.max()) if len(below) else None,
        "n_plateau_phi": sum(1 for r in per_phi if len(r["plateau_rates"]) >= 2),
        "I_min_plateau": _num(pts["I"].min()) if len(pts) else None,
        "I_max_plateau": _num(pts["I"].max()) if len(pts) else None,
        "n_plateau_points_I_le_hardcore_max": int((pts["I"] <= I_MAX).sum()),
        "n_plateau_phi_I_le_hardcore_max": int(pts.loc[pts["I"] <= I_MAX, "phi"].nunique()),
    }  # fmt: skip


def hardcore_numbers(table, table_arg) -> dict:
    """Sec. V D laws exactly as ``bagnold-analysis hardcore TABLE`` computes them."""
    pj, pj_source = scaling_phi_J(table, X_MAX)
    cmd = f"bagnold-analysis hardcore {table_arg} --json"
    try:
        res = hardcore_analysis(table, phi_J_scaling=pj)
    except AnalysisError as exc:
        return {"determined": False, "reason": str(exc), "command": cmd}, None
    out = {"determined": True, "command": cmd, "phi_J_scaling": _num(pj),
           "phi_J_scaling_source": pj_source, "errors": "covariance"}  # fmt: skip
    for k, v in res.items():
        out[k] = _law_record(v)
    out["phi_mu"] = float(res["friction_rate"].points["phi"].iloc[0]) if len(
        res["friction_rate"].points) else None  # fmt: skip
    return out, res


@dataclass(frozen=True)
class ReportFits:
    """The fits behind the numbers that the report's figures draw (:mod:`.report.writer` draws
    them): the bootstrapped leading and corrections fits of every window, the hard-core laws
    (None: not determined), the window scan (None: not run)."""

    lead_fits: list
    corr_fits: list
    hardcore: dict | None
    scan: ScanResult | None


def compute_numbers(table: TableFile, *, table_arg=None, bootstrap=DEFAULT_BOOTSTRAP, seed=0,
                    workers=None, corrections=True, with_scan=True, fss: TableFile | None = None,
                    systematics=True) -> dict:  # fmt: skip
    """Every number of the report (module doc) of the loaded ``table``; with ``fss`` (loaded),
    the finite-size check against that companion table (Fig. 17); ``systematics``: each fit's
    systematic interval (off: faster, for tests)."""
    return numbers_and_fits(table, table_arg=table_arg, bootstrap=bootstrap, seed=seed,
                            workers=workers, corrections=corrections, with_scan=with_scan,
                            fss=fss, systematics=systematics)[0]  # fmt: skip


def numbers_and_fits(table: TableFile, *, table_arg=None, bootstrap=DEFAULT_BOOTSTRAP, seed=0,
                     workers=None, corrections=True, with_scan=True,
                     fss: TableFile | None = None, systematics=True) -> tuple[dict, ReportFits]:  # fmt: skip
    """:func:`compute_numbers`, and the fits the figures draw (:class:`ReportFits`)."""
    table_arg = table_arg or table.arg
    sha, table = table.sha256, table.table
    sc, lead_fits, corr_fits = scaling_numbers(table, table_arg, bootstrap=bootstrap, seed=seed,
                                               workers=workers, corrections=corrections,
                                               systematics=systematics)  # fmt: skip
    ref = headline(lead_fits, "p")  # the phi_J the README's table quotes
    phi_J_ref = ref.value("phi_J") if ref is not None else float(np.median(table["phi"]))
    hc, hc_res = hardcore_numbers(table, table_arg)
    nums = {
        "table": table_arg, "table_sha256": sha,
        "n_rows": int(len(table)), "N": sorted({int(n) for n in table.get("N", [])}),
        "rates": sorted({float(r) for r in table["rate"]}, reverse=True),
        "n_phi": int(table["phi"].nunique()),
        "bootstrap": int(bootstrap), "seed": int(seed), "x_max": X_MAX, **sc,
        "bagnold": {**bagnold_numbers(table, phi_J_ref),
                    "phi_J_from": "leading fit of p at the smallest acceptable rate_max"},
        "hardcore": hc,
        # the versions and the CPU family that set these numbers' last bits (issue 40)
        "computed_with": agreement.computed_with(),
    }  # fmt: skip
    scan_res = None
    if with_scan:
        lo, hi = sc["phi_window"]
        scan_res = scan(table, phi_min=lo, phi_max=hi, drop_invalid=True)
        nums["scan"] = scan_numbers(scan_res, table_arg)
    if fss is not None:
        nums["fss"] = fss_numbers(table, fss)
    return nums, ReportFits(lead_fits, corr_fits, hc_res, scan_res)


def scan_numbers(scan_res, table_arg) -> dict:
    """What the window scan of the figures (every x_max of :data:`.scaling.scan.DEFAULT_X_MAX`,
    covariance errors) is: its fits are drawn, but it gives no second drift verdict; the one
    verdict of each form is the rate_max scan's, on bootstrap errors over acceptable windows
    (:func:`_verdict`). Its counts are kept so that the report can say what it holds."""
    fits = scan_res.fits
    return {"errors": "covariance", "n_fits": len(fits),
            "n_converged": sum(bool(f.converged) for f in fits),
            "n_acceptable": sum(bool(f.acceptable) for f in fits),
            "x_max": sorted({float(f.x_max) for f in fits if f.x_max is not None}),
            "rate_max": sorted({float(f.rate_max) for f in fits if f.rate_max is not None},
                               reverse=True),
            "command": f"bagnold-analysis scan {table_arg} --drop-invalid"}  # fmt: skip


def _at(d: pd.DataFrame, phi: float, rate: float) -> pd.DataFrame:
    """The rows of ``d`` at (phi, rate)."""
    return d[np.isclose(d["phi"], phi, rtol=0, atol=1e-9)
             & np.isclose(d["rate"], rate, rtol=1e-9, atol=0)]  # fmt: skip


def fss_numbers(table, fss: TableFile, fss_arg=None) -> dict:
    """The finite-size check (Fig. 17): every state point of the companion table ``fss`` (loaded)
    (another N) that the main table also has, each side the mean over its seeds (table.seed_means,
    as the figure draws it), with z = (O_companion - O_main) / combined error for p and sigma,
    the relative difference and the seeds of each side."""
    comp = fss.table
    N_fss = int(comp["N"].iloc[0])
    main = table[table["N"] != N_fss] if "N" in table.columns else table  # same N: no check
    N = int(main["N"].mode().iloc[0]) if "N" in main.columns and len(main) else None
    main = main[main["N"] == N] if N is not None else main  # one N a side: seeds, not sizes
    sides = {o: (seed_means(main, o), seed_means(comp, o)) for o in ("p", "sigma")}
    rows = []
    for r in sides["p"][1].sort_values(["phi", "rate"], ascending=[True, False]).itertuples():
        row = {"phi": float(r.phi), "rate": float(r.rate), "N": N, "N_fss": N_fss}
        for o, (a, b) in sides.items():
            m, c = (_at(d, r.phi, r.rate) for d in (a, b))
            if m.empty:
                break
            v, e, v0, e0 = (float(x) for x in (c["mean"].iloc[0], c["err"].iloc[0],
                                                m["mean"].iloc[0], m["err"].iloc[0]))  # fmt: skip
            row[o] = {"main": v0, "main_err": e0, "fss": v, "fss_err": e,
                      "z": (v - v0) / float(np.hypot(e, e0)), "rel": v / v0 - 1,
                      "main_seeds": int(m["count"].iloc[0]), "fss_seeds": int(c["count"].iloc[0])}  # fmt: skip
        else:
            rows.append(row)
    arg = fss_arg or fss.arg
    low = min((r["rate"] for r in rows), default=None)
    zs = [abs(r[o]["z"]) for r in rows for o in ("p", "sigma")]
    return {"table": arg, "table_sha256": fss.sha256, "rows": rows,
            "lowest_rate": low, "max_abs_z": max(zs) if zs else None,
            "n_beyond_2sigma": int(sum(z > 2 for z in zs)), "n_compared": len(zs)}  # fmt: skip
