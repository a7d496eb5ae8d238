"""``bagnold-analysis report``: a shipped campaign's figures and every number its REPORT.md quotes.

One call (:func:`run_report`) reads a state-point table and writes, into ``out``:

* ``numbers.json``: the leading fit, Eq. (11)/(35), of p and sigma for each rate_max of the table
  (``rate_max_grid``) at |x| <= 0.4 with parametric-bootstrap 68 % intervals and the drift verdict
  of :func:`.scan.drift_verdict` on those intervals; the corrections fit, Eq. (18)/(36), in the
  same windows against Table I; the Bagnold plateau below phi_J and the range of inertial number
  I reached; the hard-core laws of Sec. V D exactly as ``bagnold-analysis hardcore`` gives them;
  the window scan's summary (Figs. 4, 6, 7, 9-12, covariance errors); the sha256 of the table;
  and, with each number, the command that reproduces it;
* ``numbers.md``: the same numbers as a markdown block (:func:`render_markdown`), which also
  replaces the text between :data:`BEGIN` and :data:`END` in ``REPORT.md`` if that file exists;
* the figures of :func:`.figures.make_all` and a list of the paper's figures not drawn, and why.

Deterministic: every fit is seeded (bootstrap replica i of a fit is the same for any number of
worker processes, :mod:`.bootstrap`), so the same table, ``--bootstrap`` and ``--seed`` give the
same numbers. The markdown rounds each value to two significant digits of its error, so it does
not depend on the last bits of a platform's linear algebra.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

from .errors import AnalysisError
from .fit import fit_scaling
from .hardcore import I_MAX, hardcore_analysis, hardcore_points
from .result import P_ACCEPT
from .scan import THRESHOLD_SIGMA, agreement_verdict, drift_verdict, scan, summarize
from .table import load_table
from .windows import COLLAPSE_X_MAX, collapse_rate_max, parse_phi_window, scaling_phi_J

BEGIN = "<!-- numbers:begin -->"
END = "<!-- numbers:end -->"
README_BEGIN = "<!-- results:begin -->"  # the README's Results table (render_summary)
README_END = "<!-- results:end -->"
X_MAX = 0.4  # the paper's working window (Sec. V A)
MIN_RATES = 3  # a window needs three rates to separate q from the scaling function
DEFAULT_BOOTSTRAP = 100
LEAD_PARAMS = ("phi_J", "q", "inv_znu", "beta", "y")
CORR_PARAMS = LEAD_PARAMS + ("omega_z", "omega_nu")
LABELS = {"phi_J": "phi_J", "q": "q", "inv_znu": "1/znu", "beta": "beta", "y": "y",
          "omega_z": "omega/z", "omega_nu": "omega nu"}  # fmt: skip

#: Table I (Bagnoldian, harmonic; corrections fits of p and sigma together)
PAPER_TABLE_I = {"phi_J": (0.84335, 0.0001), "q": (0.38, 0.05), "inv_znu": (0.32, 0.02),
                 "beta": (5.0, 0.4), "y": (1.15, 0.05), "omega_z": (0.35, 0.07),
                 "omega_nu": (1.1, 0.3)}  # fmt: skip
#: the paper's leading-fit beta by window (Sec. V A, Fig. 7): rate_max -> {observable: (v, err)}
PAPER_LEADING_BETA = {1e-4: {"p": (3.8, None), "sigma": (3.8, None)},
                      5e-6: {"p": (4.35, 0.04), "sigma": (4.05, 0.04)}}  # fmt: skip
PAPER_MATCH_FACTOR = 3.0  # a window of ours is compared with the paper's within this factor
#: Sec. V D: the hard-core fits (Figs. 14, 15)
PAPER_HARDCORE = {"dilatancy_phi_J": (0.84314, None), "a": (0.526, 0.006),
                  "omega_z_mu": (0.41, 0.01), "phi_mu": 0.8434}  # fmt: skip
HARDCORE_FIGURES = (("friction_rate", "Fig. 14", "fig14_mu_vs_rate.png"),
                    ("dilatancy", "Fig. 15", "fig15_dilatancy.png"),
                    ("friction_phi", "Fig. 16", "fig16_friction_phi.png"))  # fmt: skip
FSS_FIGURE = "fig17_finite_size.png"
PAPER_I_RANGE = (5e-5, 6e-3)  # Sec. V: the inertial numbers of the paper's hard-core data
#: the paper's figures the report does not draw, and why
NOT_DRAWN = {
    "Fig. 17": "finite-size comparison: needs a companion table at another N (--fss)",
    "Figs. 18-21": "logarithmic corrections (App. B): not part of the report (bagnold-analysis "
    "scan --model log draws them)",
}


# ----------------------------------------------------------------------------- helpers


def _num(v):
    if v is None:
        return None
    v = float(v)
    return v if np.isfinite(v) else None


def table_sha256(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def rate_max_grid(table, min_rates: int = MIN_RATES) -> list[float]:
    """Every rate of the table, largest first, that leaves >= ``min_rates`` rates below it."""
    rates = np.unique(load_table(table)["rate"].to_numpy(float))[::-1]
    return [float(r) for r in rates[: max(0, rates.size - min_rates + 1)]]


def _g(v) -> str:
    return "none" if v is None else f"{v:g}"


def _fit_command(table_arg, obs, model, rm, bootstrap, seed) -> str:
    boot = f" --bootstrap {bootstrap} --seed {seed}" if bootstrap else ""
    return (f"bagnold-analysis fit {table_arg} --observable {obs} --model {model} "
            f"--rate-max {_g(rm)} --x-max {X_MAX:g} --drop-invalid{boot}")  # fmt: skip


def _fit_record(f, names, command) -> dict:
    rec = {
        "observable": f.observable, "model": f.model, "rate_max": _num(f.rate_max),
        "x_max": _num(f.x_max), "phi_min": _num(f.phi_min), "phi_max": _num(f.phi_max),
        "converged": bool(f.converged), "acceptable": bool(f.acceptable),
        "chi2_dof": _num(f.chi2_dof), "chi2_pvalue": _num(f.chi2_pvalue),
        "n_points": int(f.n_points), "errors": f.errors, "message": f.message,
        "selection_settled": bool(f.selection_settled), "p_accept": P_ACCEPT,
        "command": command,
    }  # fmt: skip
    if f.model == "corrections":
        rec["correction_resolved"] = f.correction_resolved
        rec["correction_needed"] = f.correction_needed
        rec["correction_determined"] = f.correction_determined
    for n in names:
        v = f.value(n)
        lo, hi = f.interval(n) if f.converged else (np.nan, np.nan)
        rec[n] = {"value": _num(v), "lo": _num(lo), "hi": _num(hi),
                  "err": _num(f.error(n)) if f.converged else None}  # fmt: skip
    return rec


def _paper_leading(obs, rm) -> dict | None:
    """The paper's leading-fit beta for the window nearest ``rm`` within PAPER_MATCH_FACTOR."""
    if rm is None:
        return None
    best = min(PAPER_LEADING_BETA, key=lambda r: abs(np.log(r / rm)))
    if abs(np.log(best / rm)) > np.log(PAPER_MATCH_FACTOR):
        return None
    v, e = PAPER_LEADING_BETA[best][obs]
    return {"rate_max": best, "beta": v, "beta_err": e}


def _z_table_i(rec) -> dict:
    """|ours - Table I| / combined error, for an acceptable fit with a decaying correction only
    (omega/z <= 0 is no correction to scaling: its exponents are not the paper's kind)."""
    out = {}
    w = (rec.get("omega_z") or {}).get("value")
    usable = rec["acceptable"] and w is not None and w > 0
    for n, (pv, pe) in PAPER_TABLE_I.items():
        d = rec.get(n) or {}
        if usable and d.get("value") is not None and d.get("err"):
            out[n] = float(abs(d["value"] - pv) / np.hypot(d["err"], pe))
        else:
            out[n] = None
    return out


# ----------------------------------------------------------------------------- the numbers


def scaling_numbers(table, table_arg, *, bootstrap, seed, workers, corrections=True):
    """Leading (and corrections) fits of p and sigma for each rate_max; the drift verdicts."""
    lo, hi = parse_phi_window("auto", table)
    grid = rate_max_grid(table)
    kw = dict(x_max=X_MAX, phi_min=lo, phi_max=hi, drop_invalid=True)
    lead_fits, corr_fits, lead_rows, corr_rows = [], [], [], []
    for obs in ("p", "sigma"):
        for rm in grid:
            f = fit_scaling(table, obs, "leading", rate_max=rm, bootstrap=bootstrap, seed=seed,
                            workers=workers, **kw)  # fmt: skip
            lead_fits.append(f)
            rec = _fit_record(f, LEAD_PARAMS, _fit_command(table_arg, obs, "leading", rm,
                                                           bootstrap, seed))  # fmt: skip
            rec["paper"] = _paper_leading(obs, rm)
            lead_rows.append(rec)
            if not corrections:
                continue
            c = fit_scaling(table, obs, "corrections", rate_max=rm, leading=f,
                            bootstrap=bootstrap, seed=seed, workers=workers, **kw)  # fmt: skip
            corr_fits.append(c)
            rec = _fit_record(c, CORR_PARAMS, _fit_command(table_arg, obs, "corrections", rm,
                                                           bootstrap, seed))  # fmt: skip
            rec["z_vs_table_I"] = _z_table_i(rec)
            corr_rows.append(rec)
    out = {"phi_window": [_num(lo), _num(hi)], "rate_max_grid": grid, "leading": lead_rows}
    out["leading_verdict"] = _verdict(lead_fits)
    if corrections:
        out["corrections"] = corr_rows
        out["corrections_verdict"] = _verdict(corr_fits)
    return out, lead_fits, corr_fits


def _verdict(fits) -> dict:
    """Drift and p/sigma agreement over the *acceptable* windows only: the parameters of a fit
    the data reject (chi2, an unsettled selection) say nothing about self-consistency."""
    ok = [f for f in fits if f.acceptable]
    drift = drift_verdict(ok, THRESHOLD_SIGMA)
    agree = agreement_verdict(ok, THRESHOLD_SIGMA)
    per = {}
    for d in drift:
        per.setdefault(d["observable"], {})[d["parameter"]] = {
            "verdict": d["verdict"],
            "max_z": _num(d.get("max_z")),
            "n_windows": d["n_windows"],
        }
    lines = [f"{len(ok)} of {len(fits)} windows are acceptable fits and enter the verdicts"]
    return {"threshold_sigma": THRESHOLD_SIGMA, "per_parameter": per,
            "summary": lines + summarize(drift, agree, THRESHOLD_SIGMA)}  # fmt: skip


def bagnold_numbers(table, phi_J) -> dict:
    """The Bagnold plateau below phi_J (hard-core rule of :mod:`.hardcore`) and the I reached."""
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


def _mu_phi_reason(h: dict) -> str:
    """Why Eq. (38) is evaluated at that phi: the scaling fit whose phi_J it is nearest."""
    pj = h.get("phi_J_scaling")
    if pj is None:
        return " (no scaling fit converged: nearest the dilatancy fit's phi_J)"
    return f" (the table's phi nearest phi_J = {pj:.5f} of the {h.get('phi_J_scaling_source')})"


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
        out[k] = v.to_dict()
    out["phi_mu"] = float(res["friction_rate"].points["phi"].iloc[0]) if len(
        res["friction_rate"].points) else None  # fmt: skip
    return out, res


def figures(table, out, lead_kw, hc, scan_res) -> tuple[list[str], dict]:
    """make_all with the collapse of the narrowest window with enough points (as the paper's
    Fig. 5 and ``bagnold-analysis figures``)."""
    from .figures import fig_law, make_all

    leading, corr = {}, {}
    for obs in ("p", "sigma"):
        broad = fit_scaling(table, obs, "leading", **lead_kw)
        corr[obs] = fit_scaling(table, obs, "corrections", leading=broad, **lead_kw)
        rm = collapse_rate_max(table, broad, obs) if broad.converged else None
        leading[obs] = broad if rm is None else fit_scaling(
            table, obs, "leading", rate_max=rm, **{**lead_kw, "x_max": COLLAPSE_X_MAX})  # fmt: skip
    paths = make_all(table, out, leading=leading, corrections=corr, scan=scan_res, hardcore=None)
    not_drawn = dict(NOT_DRAWN)
    if hc is None:
        not_drawn["Figs. 14-16"] = "no point of the table is in the hard-core limit"
        return [Path(p).name for p in paths], not_drawn
    for law, fig, name in HARDCORE_FIGURES:
        f = hc[law]
        if f.converged:  # a law the data cannot fit is not drawn: its points alone are in the text
            paths.append(fig_law(f, Path(out) / name))
        else:
            phis = f.points["phi"].nunique() if f.points is not None and len(f.points) else 0
            not_drawn[fig] = (f"{law} law not determined by the data ({f.n_points} hard-core "
                              f"points at {phis} phi): {f.message.split(';')[0]}")  # fmt: skip
    return [Path(p).name for p in paths], not_drawn


def compute_numbers(table_path, *, table_arg=None, bootstrap=DEFAULT_BOOTSTRAP, seed=0,
                    workers=None, corrections=True, with_scan=True, out=None,
                    fss=None) -> dict:  # fmt: skip
    """Every number of the report (module doc); with ``out``, the figures too; with ``fss``, the
    finite-size check against that companion table (Fig. 17)."""
    table = load_table(table_path)
    table_arg = table_arg or str(table_path)
    sc, lead_fits, _ = scaling_numbers(table, table_arg, bootstrap=bootstrap, seed=seed,
                                       workers=workers, corrections=corrections)  # fmt: skip
    ref = next((f for f in reversed(lead_fits[: len(sc["rate_max_grid"])]) if f.converged), None)
    phi_J_ref = ref.value("phi_J") if ref is not None else float(np.median(table["phi"]))
    hc, hc_res = hardcore_numbers(table, table_arg)
    nums = {
        "table": table_arg, "table_sha256": table_sha256(table_path),
        "n_rows": int(len(table)), "N": sorted({int(n) for n in table.get("N", [])}),
        "rates": sorted({float(r) for r in table["rate"]}, reverse=True),
        "n_phi": int(table["phi"].nunique()),
        "bootstrap": int(bootstrap), "seed": int(seed), "x_max": X_MAX, **sc,
        "bagnold": {**bagnold_numbers(table, phi_J_ref),
                    "phi_J_from": "leading fit of p at the smallest converged rate_max"},
        "hardcore": hc,
    }  # fmt: skip
    if with_scan:
        lo, hi = sc["phi_window"]
        scan_res = scan(table, phi_min=lo, phi_max=hi, drop_invalid=True)
        nums["scan"] = {"summary": scan_res.verdict["summary"], "errors": "covariance",
                        "command": f"bagnold-analysis scan {table_arg} --drop-invalid"}  # fmt: skip
    if fss is not None:
        nums["fss"] = fss_numbers(table, fss)
    if out is not None:
        lead_kw = dict(x_max=X_MAX, phi_min=sc["phi_window"][0], phi_max=sc["phi_window"][1],
                       drop_invalid=True)  # fmt: skip
        names, not_drawn = figures(table, out, lead_kw, hc_res, scan_res if with_scan else None)
        if fss is not None:
            from .figures import fig_finite_size

            names.append(fig_finite_size(table, load_table(fss), Path(out) / FSS_FIGURE).name)
            not_drawn.pop("Fig. 17", None)
        nums["figures"] = names
        nums["not_drawn"] = not_drawn
    return nums


def fss_numbers(table, fss_path, fss_arg=None) -> dict:
    """The finite-size check (Fig. 17): every state point of the companion table ``fss_path``
    (another N) that the main table also has, with z = (O_companion - O_main) / combined error
    for p and sigma, and the relative difference."""
    comp = load_table(fss_path)
    rows = []
    for r in comp.sort_values(["phi", "rate"], ascending=[True, False]).itertuples():
        m = table[np.isclose(table["phi"], r.phi, rtol=0, atol=1e-9)
                  & np.isclose(table["rate"], r.rate, rtol=1e-9, atol=0)]  # fmt: skip
        if m.empty:
            continue
        a = m.iloc[0]
        row = {"phi": float(r.phi), "rate": float(r.rate), "N": int(a["N"]), "N_fss": int(r.N)}
        for o in ("p", "sigma"):
            v, e = float(getattr(r, o)), float(getattr(r, f"{o}_err"))
            v0, e0 = float(a[o]), float(a[f"{o}_err"])
            row[o] = {"main": v0, "main_err": e0, "fss": v, "fss_err": e,
                      "z": (v - v0) / float(np.hypot(e, e0)), "rel": v / v0 - 1}  # fmt: skip
        rows.append(row)
    arg = fss_arg or str(fss_path)
    low = min((r["rate"] for r in rows), default=None)
    zs = [abs(r[o]["z"]) for r in rows for o in ("p", "sigma")]
    return {"table": arg, "table_sha256": table_sha256(fss_path), "rows": rows,
            "lowest_rate": low, "max_abs_z": max(zs) if zs else None,
            "n_beyond_2sigma": int(sum(z > 2 for z in zs)), "n_compared": len(zs)}  # fmt: skip


# ----------------------------------------------------------------------------- markdown


def _fmt(d: dict | None) -> str:
    """'v [lo, hi]' rounded to two significant digits of the half width."""
    if not d or d.get("value") is None:
        return "-"
    v, e = d["value"], d.get("err")
    if e is None or not np.isfinite(e) or e <= 0:
        return f"{v:.4g}"
    dec = max(0, 1 - int(np.floor(np.log10(e))))
    if d.get("lo") is None:
        return f"{v:.{dec}f} ± {e:.{dec}f}"
    return f"{v:.{dec}f} [{d['lo']:.{dec}f}, {d['hi']:.{dec}f}]"


def _status(r) -> str:
    if not r["converged"]:
        return "not converged: " + r["message"].split(":")[0]
    if r["acceptable"]:
        s = "acceptable"
    elif r["chi2_pvalue"] is not None and r["chi2_pvalue"] < r["p_accept"]:
        s = f"rejected: chi2 p-value {r['chi2_pvalue']:.1e} < {r['p_accept']:g}"
    elif not r["selection_settled"]:
        s = "rejected: the |x| selection did not settle"
    else:
        s = "rejected: 1/znu <= 0"
    if r.get("omega_z") and r["omega_z"]["value"] is not None and r["omega_z"]["value"] <= 0:
        s += "; omega/z <= 0 (no decaying correction)"
    elif r.get("correction_resolved") is False:
        s += "; omega/z not resolved"
    elif r.get("correction_needed") is False:
        s += "; omega/z resolved but not needed (the leading form fits as well)"
    return s


def _e(v) -> str:
    return "-" if v is None else f"{v:.3g}"


def _phi(v) -> str:
    """A packing fraction as the table has it (0.8425, not _e's 0.843)."""
    return "-" if v is None else f"{v:.6g}"


def _chi(r) -> str:
    return "-" if r["chi2_dof"] is None else f"{r['chi2_dof']:.2f}"


def _pv(v, e) -> str:
    return f"{v:g}" if e is None else f"{v:g} ± {e:g}"


def _fit_table(rows, names, paper_col) -> list[str]:
    head = ["obs", "rate_max"] + [LABELS[n] for n in names] + ["chi2/dof", "n", "status"]
    lines = ["| " + " | ".join(head + [paper_col]) + " |", "|" + "---|" * (len(head) + 1)]
    for r in rows:
        cells = [r["observable"], _g(r["rate_max"])] + [_fmt(r[n]) for n in names]
        cells += [_chi(r), str(r["n_points"]), _status(r)]
        if "paper" in r:
            p = r["paper"]
            cells.append("-" if p is None else f"beta {_pv(p['beta'], p['beta_err'])} at "
                                               f"{p['rate_max']:g}")  # fmt: skip
        else:
            z = r.get("z_vs_table_I") or {}
            zs = [f"{LABELS[k]} {v:.1f}" for k, v in z.items() if v is not None]
            cells.append(", ".join(zs) if zs else "-")
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _commands(rows) -> list[str]:
    return ["```bash"] + [r["command"] for r in rows] + ["```"]


def _vd(d, n) -> dict:
    return {"value": d.get(n), "err": d.get(f"{n}_err")}


def _law(d, names) -> str:
    parts = []
    for n in names:
        v, e = d.get(n), d.get(f"{n}_err")
        if v is None:
            continue
        parts.append(f"{LABELS.get(n, n)} = {_fmt({'value': v, 'err': e})}")
    conv = "converged" if d.get("converged") else "NOT converged"
    chi = d.get("chi2_dof")
    return ", ".join(parts) + f" ({conv}, n = {d['n_points']}" + (
        f", chi2/dof = {chi:.2f})" if chi is not None else ")")  # fmt: skip


def render_markdown(n: dict) -> str:
    """The generated block of REPORT.md (between BEGIN and END) from ``numbers.json``."""
    cmd = (f"bagnold-analysis report {n['table']} --out {Path(n['table']).parent} "
           f"--bootstrap {n['bootstrap']} --seed {n['seed']}"
           + (f" --fss {n['fss']['table']}" if "fss" in n else "") + " --readme README.md")  # fmt: skip
    L = [f"_Generated by `{cmd}` from `{n['table']}` (sha256 {n['table_sha256'][:12]}...): "
         f"{n['n_rows']} state points, N = {', '.join(map(str, n['N']))}, {n['n_phi']} phi, "
         f"rates {max(n['rates']):g} to {min(n['rates']):g}. Do not edit by hand._", ""]  # fmt: skip
    lo, hi = n["phi_window"]
    L += [f"### Leading fit, Eq. (11)/(35), as rate_max shrinks (|x| <= {n['x_max']:g}, "
          f"{lo:.5f} <= phi <= {hi:.5f})", "",
          f"Values with the central 68 % of {n['bootstrap']} parametric bootstrap replicas "
          f"(seed {n['seed']}). Last column: the paper's leading-fit beta for the nearest window "
          f"(within a factor {PAPER_MATCH_FACTOR:g} in rate_max; '-': the paper has no window "
          "there, its rates stop at 1e-4).", ""]  # fmt: skip
    L += _fit_table(n["leading"], LEAD_PARAMS, "paper")
    L += ["", "Drift verdict (bootstrap errors, max pairwise z over the windows, threshold "
          f"{n['leading_verdict']['threshold_sigma']:g} sigma):", ""]  # fmt: skip
    L += [f"- {s}" for s in n["leading_verdict"]["summary"]] + [""] + _commands(n["leading"])
    if "corrections" in n:
        L += ["", f"### Corrections fit, Eq. (18)/(36), against Table I (|x| <= {n['x_max']:g})",
              "", "Table I: " + ", ".join(f"{LABELS[k]} = {_pv(*v)}" for k, v in
                                          PAPER_TABLE_I.items()) + ". Last column: |ours - "
              "Table I| / combined error, per parameter.", ""]  # fmt: skip
        L += _fit_table(n["corrections"], CORR_PARAMS, "z vs Table I")
        L += ["", "Do its parameters stay put as the window shrinks:", ""]
        L += [f"- {s}" for s in n["corrections_verdict"]["summary"]] + [""]
        L += _commands(n["corrections"])
    b = n["bagnold"]
    L += ["", f"### Bagnold scaling below phi_J (phi_J = {b['phi_J_used']:.5f}, "
          f"{b['phi_J_from']})", "",
          "| phi | rates | B_p = p/rate^2 at the lowest rate | B_p(highest)/B_p(lowest) | "
          "rate-independent plateau (hard-core rule) |", "|---|---|---|---|---|"]  # fmt: skip
    for r in b["per_phi"]:
        pl = r["plateau_rates"]
        L.append(f"| {r['phi']:g} | {len(r['rates'])} ({max(r['rates']):g}..{min(r['rates']):g})"
                 f" | {_fmt({'value': r['B_p_lowest_rate'], 'err': r['B_p_err_lowest_rate']})}"
                 f" | {r['B_p_ratio_highest_to_lowest']:.3g} | "
                 + (f"{len(pl)} rates, {min(pl):g}..{max(pl):g}" if len(pl) >= 2 else "none")
                 + " |")  # fmt: skip
    L += ["", f"Inertial number I = rate/sqrt(p): {b['I_min']:.3g} to {b['I_max']:.3g} over the "
          f"table; {_e(b['I_min_below_phi_J'])} to {_e(b['I_max_below_phi_J'])} below phi_J; "
          f"{b['n_plateau_phi']} phi reach a rate-independent B_p over >= 2 rates, with I from "
          f"{_e(b['I_min_plateau'])} to {_e(b['I_max_plateau'])} on that plateau; "
          f"{b['n_plateau_points_I_le_hardcore_max']} plateau points at "
          f"{b['n_plateau_phi_I_le_hardcore_max']} phi have I <= {I_MAX:g}, the range the "
          f"hard-core laws use. Paper: {PAPER_I_RANGE[0]:g} < I < {PAPER_I_RANGE[1]:g} in the "
          "hard-core limit (N = 262144, rates down to 2e-8)."]  # fmt: skip
    h = n["hardcore"]
    L += ["", "### Hard-core laws, Sec. V D (covariance errors)", ""]
    if not h["determined"]:
        L += [f"Not determined: {h['reason']}", ""]
    else:
        P = PAPER_HARDCORE
        L += [f"- dilatancy, I = C (phi_J - phi)^(1/a) (Fig. 15): "
              f"{_law(h['dilatancy'], ('phi_J', 'a'))}"
              + (f"; beta = 2/a = {_fmt(_vd(h['dilatancy'], 'beta'))}" if h["dilatancy"][
                  "converged"] else "")
              + f". Paper: phi_J = {P['dilatancy_phi_J'][0]}, a = {_pv(*P['a'])}.",
              f"- friction, mu = mu_J + C (phi_J - phi)^(omega nu) (Fig. 16): "
              f"{_law(h['friction_phi'], ('phi_J', 'omega_nu', 'mu_J'))}.",
              f"- mu(rate) at phi = {_phi(h['phi_mu'])}{_mu_phi_reason(h)}, Eq. (38) (Fig. 14): "
              f"{_law(h['friction_rate'], ('h1', 'h2', 'omega_z'))}. Paper: omega/z = "
              f"{_pv(*P['omega_z_mu'])} at phi = {P['phi_mu']}.",
              f"- points: {h['dilatancy']['rule']}."]  # fmt: skip
        L += ["", "```bash", h["command"], "```"]
    if "scan" in n:
        L += ["", f"### Window scan, Figs. 4, 6, 7, 9-12 ({n['scan']['errors']} errors)", ""]
        L += [f"- {s}" for s in n["scan"]["summary"]] + ["", "```bash", n["scan"]["command"],
                                                          "```"]  # fmt: skip
    if "fss" in n:
        L += ["", *_fss_markdown(n["fss"])]
    if "figures" in n:
        L += ["", "### Figures", "", "Drawn: " + ", ".join(f"`{f}`" for f in n["figures"]) + ".",
              "", "Not drawn:", ""] + [f"- {k}: {v}" for k, v in n["not_drawn"].items()]  # fmt: skip
    return "\n".join(L) + "\n"


def _fss_markdown(f: dict) -> list[str]:
    rows = f["rows"]
    if not rows:
        return ["### Finite-size check, Fig. 17", "", f"`{f['table']}` shares no state point "
                "with the table."]  # fmt: skip
    n0, n1 = rows[0]["N"], rows[0]["N_fss"]
    L = [f"### Finite-size check, Fig. 17 (N = {n0} against N = {n1}, `{f['table']}`)", "",
         f"z = (O(N = {n1}) - O(N = {n0})) / combined error; rel = O(N = {n1}) / O(N = {n0}) - 1.",
         "", f"| phi | rate | p (N={n0}) | p (N={n1}) | z_p | rel_p | sigma (N={n0}) | "
         f"sigma (N={n1}) | z_sigma | rel_sigma |", "|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in rows:
        cells = [f"{r['phi']:.5g}", f"{r['rate']:.3g}"]
        for o in ("p", "sigma"):
            d = r[o]
            cells += [f"{d['main']:.4g} ± {d['main_err']:.2g}", f"{d['fss']:.4g} ± {d['fss_err']:.2g}",
                      f"{d['z']:+.1f}", f"{100 * d['rel']:+.0f} %"]  # fmt: skip
        L.append("| " + " | ".join(cells) + " |")
    low = [r for r in rows if r["rate"] == f["lowest_rate"]]
    rel = [100 * abs(r[o]["rel"]) for r in low for o in ("p", "sigma")]
    L += ["", f"- {f['n_beyond_2sigma']} of {f['n_compared']} differences exceed 2 combined "
          f"errors (largest |z| = {f['max_abs_z']:.1f}); at the lowest common rate "
          f"{f['lowest_rate']:.3g} the two sizes differ by {min(rel):.0f}-{max(rel):.0f} %."]  # fmt: skip
    return L


def _narrowest(rows, obs):
    """The acceptable fit of the smallest rate_max; for the corrections form, one whose correction
    is determined: omega/z resolved and the form needed (a correction indistinguishable from zero,
    or negative, or one the leading form does without, is the leading fit again)."""
    ok = [
        r
        for r in rows
        if r["observable"] == obs
        and r["acceptable"]
        and r.get("correction_determined", True)
        and (r.get("omega_z") or {"value": 1})["value"] > 0
    ]
    return min(ok, key=lambda r: r["rate_max"]) if ok else None


def render_summary(n: dict) -> str:
    """The README's Results table: the narrowest acceptable windows against the paper."""
    names = CORR_PARAMS
    L = ["| fit | " + " | ".join(LABELS[k] for k in names) + " |", "|---|" + "---|" * len(names)]
    for model, rows in (("leading", n["leading"]), ("corrections", n.get("corrections", []))):
        for obs in ("p", "sigma"):
            r = _narrowest(rows, obs)
            if r is None:
                why = "no acceptable window" + (
                    " determines omega/z (resolved > 0 and needed beside the leading form)"
                    if model == "corrections"
                    else ""
                )
                L.append(f"| ours, {model}, {obs}: {why} | " + " | ".join(
                    "-" for _ in names) + " |")  # fmt: skip
                continue
            cells = [_fmt(r.get(k)) for k in names]
            L.append(f"| ours, {model}, {obs}, rate_max {r['rate_max']:g} | " + " | ".join(cells)
                     + " |")  # fmt: skip
        if model == "leading":
            b = PAPER_LEADING_BETA
            L.append("| paper, leading, rate_max 1e-4 / 5e-6 | - | - | - | "
                     f"~{b[1e-4]['p'][0]:g} / {_pv(*b[5e-6]['p'])} (p), {_pv(*b[5e-6]['sigma'])}"
                     " (sigma) | - | - | - |")  # fmt: skip
    L.append("| paper, Table I | " + " | ".join(_pv(*PAPER_TABLE_I[k]) for k in names) + " |")
    return (f"_Generated by `bagnold-analysis report` from `{n['table']}` "
            f"(68 % bootstrap intervals, {n['bootstrap']} replicas); details in "
            f"[REPORT.md]({Path(n['table']).parent.as_posix()}/REPORT.md)._\n\n"
            + "\n".join(L) + "\n")  # fmt: skip


def replace_block(text: str, block: str, begin: str = BEGIN, end: str = END) -> str:
    """``text`` with everything between ``begin`` and ``end`` replaced by ``block``."""
    i, j = text.find(begin), text.find(end)
    if i < 0 or j < i:
        raise AnalysisError(f"the file needs the markers {begin} and {end}, in that order")
    return text[: i + len(begin)] + "\n" + block + text[j:]


def extract_block(text: str, begin: str = BEGIN, end: str = END) -> str:
    i, j = text.find(begin), text.find(end)
    if i < 0 or j < i:
        raise AnalysisError(f"no {begin} ... {end} block")
    return text[i + len(begin) + 1 : j]


def run_report(table_path, out, *, bootstrap=DEFAULT_BOOTSTRAP, seed=0, workers=None,
               report: str | os.PathLike | None = None, table_arg=None,
               readme: str | os.PathLike | None = None, fss=None) -> dict:  # fmt: skip
    """Write figures, numbers.json, numbers.md and refresh REPORT.md's block (module doc)."""
    if bootstrap and bootstrap < 2:
        raise AnalysisError(f"--bootstrap needs at least 2 replicas, got {bootstrap}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    nums = compute_numbers(table_path, table_arg=table_arg, bootstrap=bootstrap, seed=seed,
                           workers=workers, out=out, fss=fss)  # fmt: skip
    for stale in set(out.glob("fig*.png")) - {out / f for f in nums["figures"]}:
        stale.unlink()  # a figure an earlier table drew and this one does not must not linger
    (out / "numbers.json").write_text(json.dumps(nums, indent=1, allow_nan=False) + "\n")
    block = render_markdown(nums)
    (out / "numbers.md").write_text(block)
    rep = Path(report) if report is not None else out / "REPORT.md"
    nums["report_updated"] = False
    if rep.exists():
        rep.write_text(replace_block(rep.read_text(), block))
        nums["report_updated"] = True
    if readme is not None:  # re-read just before the write: others edit the README too
        r = Path(readme)
        r.write_text(replace_block(r.read_text(), render_summary(nums), README_BEGIN, README_END))
    return nums


# ----------------------------------------------------------------------------- command line


def _main(a) -> int:
    import sys
    import time

    t0 = time.perf_counter()
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):  # LM probes far out
        nums = run_report(a.table, a.out, bootstrap=a.bootstrap, seed=a.seed,
                          workers=a.workers, report=a.report, readme=a.readme,
                          fss=a.fss)  # fmt: skip
    print(render_markdown(nums))
    note = "refreshed" if nums["report_updated"] else "absent, not written (its prose is by hand)"
    print(f"numbers.json, numbers.md and {len(nums['figures'])} figures in {a.out}; REPORT.md "
          f"{note}; {time.perf_counter() - t0:.0f} s", file=sys.stderr)  # fmt: skip
    return 0


def add_parser(sub) -> None:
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
                   "same state points: the finite-size check and Fig. 17")  # fmt: skip
    r.set_defaults(func=_main)
