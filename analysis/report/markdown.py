"""The markdown of ``bagnold-analysis report``, from its ``numbers.json`` (:mod:`.report.numbers`).

:func:`render_markdown` gives REPORT.md's generated block (also written as ``numbers.md``),
:func:`render_summary` the README's Results table, each beside the paper's values
(:mod:`.paper`). Each value is rounded to two significant digits of its error
(:func:`fmt_interval`), so the text does not depend on the last bits of a platform's linear
algebra; a fit that did not converge, whose parameters are undetermined, is printed without
digits (``-`` in a table, "undetermined" for a hard-core law).
"""

from __future__ import annotations

from pathlib import Path

from .. import paper
from ..laws.hardcore import I_MAX
from ..scaling.choices import headline
from .campaign_markdown import render_campaign, render_xi
from .cells import (
    LABELS,
    fit_table,
    floor_sentence,
    fmt_bands,
    fmt_interval,
    jackknife_text,
    left_out_text,
    pv,
    realisation_text,
    sci,
)
from .numbers import CORR_PARAMS, LEAD_PARAMS, PAPER_MATCH_FACTOR, rate_arg

# ----------------------------------------------------------------------------- cells


def _e(v) -> str:
    return "-" if v is None else f"{v:.3g}"


def _phi(v) -> str:
    """A packing fraction as the table has it (0.8425, not _e's 0.843)."""
    return "-" if v is None else f"{v:.6g}"


def bands_legend(n: dict) -> str:
    """The sentence that says what each cell of a fit table holds."""
    return (f"Each cell: the value and its quoted interval: the statistical one (stat), the central 68 % of "
            f"{n['bootstrap']} parametric bootstrap replicas (seed {n['seed']}), which resample the "
            "realisation term where it is measured; 'w/o real.': the same "
            "fit's interval with the runs' own errors alone (shown only where the realisation "
            "term is measured for some rows; where it is unmeasured the two are the same); "
            "joined, where they widen it, with 'seeds': the value +- the largest move of the seed jackknife's replicas (the fit repeated with each "
            "seed alone and each left out at the state points of two or more seeds, covariance "
            "fits, the realisation term and finite-size cut held; the replicas that failed left "
            "out of the range and counted in the jackknife table); "
            "'syst': the range of the value over the acceptable variants of the analysis choices "
            "(x_max 0.3/0.4/0.5, the phi window's offsets x0.75/x1.5, the order of f1 -1/+1, one "
            "at a time, covariance fits; 'syst -': no variant acceptable); 'multimodal': the "
            "value lies outside its own interval and its replicas fall into the modes given. "
            "'left out': the rows of the window the finite-size rule (L/xi below it) and the "
            "unconverged errors removed.")  # fmt: skip


def _commands(rows) -> list[str]:
    return ["```bash"] + [r["command"] for r in rows] + ["```"]


def _vd(d, n) -> dict:
    return {"value": d.get(n), "err": d.get(f"{n}_err")}


def _law(d, names) -> str:
    if not d.get("converged"):  # its parameters are nowhere in particular: no digits (issue 30)
        why = (d.get("message") or "").split(";")[0]
        if d["n_points"] == 0:  # nothing to fit: the rule (the "points" line) found no point
            return (f"{', '.join(LABELS.get(n, n) for n in names)} undetermined: no point of the "
                    "table is in the hard-core limit by the rule (below)")  # fmt: skip
        return (f"{', '.join(LABELS.get(n, n) for n in names)} undetermined: the fit does not "
                f"converge ({why}; n = {d['n_points']})")  # fmt: skip
    parts = []
    for n in names:
        v, e = d.get(n), d.get(f"{n}_err")
        if v is None:
            continue
        parts.append(f"{LABELS.get(n, n)} = {fmt_interval({'value': v, 'err': e})}")
    conv = "converged" if d.get("converged") else "NOT converged"
    chi = d.get("chi2_dof")
    return ", ".join(parts) + f" ({conv}, n = {d['n_points']}" + (
        f", chi2/dof = {chi:.2f})" if chi is not None else ")")  # fmt: skip


def _mu_phi_reason(h: dict) -> str:
    """Why Eq. (38) is evaluated at that phi: the scaling fit whose phi_J it is nearest."""
    pj = h.get("phi_J_scaling")
    if pj is None:
        return " (no scaling fit converged: nearest the dilatancy fit's phi_J)"
    return f" (the table's phi nearest phi_J = {pj:.5f} of the {h.get('phi_J_scaling_source')})"


# ----------------------------------------------------------------------------- REPORT.md's block


def render_markdown(n: dict) -> str:
    """The generated block of REPORT.md (between :data:`.report.writer.BEGIN` and
    :data:`.report.writer.END`) from ``numbers.json``."""
    L = _header(n) + _leading_section(n)
    if "corrections" in n:
        L += _corrections_section(n)
    L += _bagnold_section(n["bagnold"]) + _hardcore_section(n["hardcore"])
    if "scan" in n:
        L += _scan_section(n["scan"])
    if "fss" in n:
        L += ["", *_fss_markdown(n["fss"])]
    if "campaign" in n:
        L += render_campaign(n)
    if "xi" in n:
        L += render_xi(n["xi"])
    if "figures" in n:
        L += ["", "### Figures", "", "Drawn: " + ", ".join(f"`{f}`" for f in n["figures"]) + ".",
              "", "Not drawn:", ""] + [f"- {k}: {v}" for k, v in n["not_drawn"].items()]  # fmt: skip
    return "\n".join(L) + "\n"


def headline_note(rows: list[dict], model: str) -> str:
    """Which window the headline rule picked for p and sigma, and the narrower acceptable
    windows it passed over because their seed jackknife failed."""
    out = []
    for obs in ("p", "sigma"):
        h = headline(rows, obs, model)
        hr = h["rate_max"] if h is not None else 0.0
        passed = [r for r in rows if r["observable"] == obs and r["acceptable"]
                  and r["rate_max"] is not None and r["rate_max"] < hr * (1 - 1e-9) or
                  (h is None and r["observable"] == obs and r["acceptable"])]  # fmt: skip
        passed = [r for r in passed if r.get("jackknife") and not r["jackknife"]["robust"]]
        pick = "none" if h is None else f"rate_max {sci(h['rate_max'])}"
        skip = "; ".join(f"{sci(r['rate_max'])}{jackknife_text(r).replace('; seed jackknife', '')}"
                         for r in sorted(passed, key=lambda r: r["rate_max"]))  # fmt: skip
        out.append(f"{obs}: {pick}" + (f" (narrower acceptable windows passed over: {skip})"
                                       if skip else ""))  # fmt: skip
    return (
        f"**Headline ({model})**, the narrowest acceptable window that survives the seed "
        "jackknife (every replica with one seed alone or left out converges, is acceptable, "
        "keeps its selection and keeps phi_J and beta within 2 of its own errors): "
        + "; ".join(out)
        + "."
    )


def _scan_section(sc: dict) -> list[str]:
    """The window scan of the figures: what it holds, and that it gives no second verdict."""
    if "n_fits" not in sc:  # a numbers.json of before issue 27
        return ["", "### Window scan, Figs. 4, 6, 7, 9-12", ""] + [f"- {x}" for x in sc["summary"]]
    return ["", f"### Window scan, Figs. 4, 6, 7, 9-12 ({sc['errors']} errors)", "",
            f"{sc['n_fits']} fits (leading and corrections, p and sigma, rate_max "
            f"{', '.join(f'{r:g}' for r in sc['rate_max'])} x x_max "
            f"{', '.join(f'{x:g}' for x in sc['x_max'])}; {sc['n_converged']} converged, "
            f"{sc['n_acceptable']} acceptable), drawn with their covariance errors (and the "
            "bootstrap intervals of the fits above where a window is the same). The scan gives "
            "no drift verdict of its own: the one verdict of each form is the one above, on the "
            "bootstrap errors of the acceptable windows (a covariance verdict over every "
            "converged window would rest on fits the data reject). `bagnold-analysis scan` "
            "prints the scan's fits and its verdict, stating its errors.", "", "```bash",
            sc["command"], "```"]  # fmt: skip


def _campaign_args(n: dict) -> str:
    c = n.get("campaign")
    if not c:
        return ""
    out = "".join(f" --compare {t['table']}" for t in c["compare"])
    return out + (f" --facts {c['facts']['file']}" if c["facts"]["file"] else "")


def _header(n: dict) -> list[str]:
    """The line that says which command made the block, from which table."""
    cmd = (f"bagnold-analysis report {n['table']} --out {Path(n['table']).parent} "
           f"--bootstrap {n['bootstrap']} --seed {n['seed']}"
           + (f" --fss {n['fss']['table']}" if "fss" in n else "") + _campaign_args(n)
           + "".join(f" --xi {t['table']}" for t in (n.get("xi") or {}).get("tables", []))
           + (f" --readme {n.get('readme', 'README.md')}" if n.get("readme", True) else ""))  # fmt: skip
    return [f"_Generated by `{cmd}` from `{n['table']}` (sha256 {n['table_sha256'][:12]}...): "
            f"{n['n_rows']} state points, N = {', '.join(map(str, n['N']))}, {n['n_phi']} phi, "
            f"rates {max(n['rates']):g} to {min(n['rates']):g}. Do not edit by hand._",
            *_computed_with(n.get("computed_with")), ""]  # fmt: skip


def _computed_with(c: dict | None) -> list[str]:
    """Where the numbers were made: another CPU family or library moves their last bits."""
    if not c:
        return []
    v = ", ".join(f"{k} {x}" for k, x in c["versions"].items() if x)
    cpu = c["cpu"]
    return ["", f"_Computed with {v} on a CPU of the {cpu['family']} family ({cpu['model']}, {cpu['machine']}; "
            f"numpy's SIMD loops {' '.join(cpu['numpy_simd']) or 'baseline only'})._"]  # fmt: skip


def _leading_section(n: dict) -> list[str]:
    lo, hi = n["phi_window"]
    L = [f"### Leading fit, Eq. (11)/(35), as rate_max shrinks (|x| <= {n['x_max']:g}, "
         f"{lo:.5f} <= phi <= {hi:.5f})", "",
         bands_legend(n) + " Last column: the paper's leading-fit beta for the nearest window "
         f"(within a factor {PAPER_MATCH_FACTOR:g} in rate_max; '-': the paper has no window "
         f"there, its rates stop at {sci(paper.RATE_MAX)}).", ""]  # fmt: skip
    L += fit_table(n["leading"], LEAD_PARAMS, "paper")
    L += ["", floor_sentence(n), "", headline_note(n["leading"], "leading")]
    v = n["leading_verdict"]
    L += ["", f"The drift verdict ({v.get('errors', 'bootstrap errors')}; the systematic "
          "intervals do not enter it; max pairwise z over the acceptable windows, threshold "
          f"{v['threshold_sigma']:g} sigma):", ""]  # fmt: skip
    return L + [f"- {s}" for s in n["leading_verdict"]["summary"]] + [""] + _commands(n["leading"])


def corrections_summary(rows: list[dict]) -> str:
    """Where the data determine the correction to scaling (acceptable, omega/z resolved > 0 by
    its errors and by its chi2 profile, and needed beside the leading form), with what the
    profile says of omega/z, else why not, counted over the windows."""
    det = [r for r in rows if r["acceptable"] and r.get("correction_determined")
           and (r.get("omega_z") or {}).get("value") is not None and r["omega_z"]["value"] > 0]  # fmt: skip
    if det:
        return ("The data determine omega/z in: "
                + ", ".join(f"{r['observable']} at rate_max {rate_arg(r['rate_max'])}"
                            + _profile_note(r) for r in det)
                + "." + _open_profiles(rows))  # fmt: skip
    why = {"not converged (too few points or no minimum)": 0, "rejected by chi2 or the selection": 0,
           "acceptable, omega/z not resolved": 0, "acceptable, omega/z <= 0": 0,
           "acceptable, resolved by its errors but its chi2 profile does not close": 0,
           "acceptable, resolved but not needed beside the leading form": 0}  # fmt: skip
    for r in rows:
        w = (r.get("omega_z") or {}).get("value")
        if not r["converged"]:
            why["not converged (too few points or no minimum)"] += 1
        elif not r["acceptable"]:
            why["rejected by chi2 or the selection"] += 1
        elif w is not None and w <= 0:
            why["acceptable, omega/z <= 0"] += 1
        elif not r.get("correction_resolved") and r.get("resolved_by_errors"):
            why["acceptable, resolved by its errors but its chi2 profile does not close"] += 1
        elif not r.get("correction_resolved"):
            why["acceptable, omega/z not resolved"] += 1
        else:
            why["acceptable, resolved but not needed beside the leading form"] += 1
    parts = [f"{k}: {v}" for k, v in why.items() if v]
    return (f"The data determine omega/z in no window of the {len(rows)}, so nothing here is to "
            "be set against Table I beyond the leading-form parameters; why, per window: "
            + "; ".join(parts) + ".")  # fmt: skip


def _profile_note(r: dict) -> str:
    """' (omega/z profile: determined: [lo, hi])' where the record has the profile's verdict."""
    v = r.get("omega_z_verdict")
    return "" if not v else f" (omega/z by its chi2 profile: {v['text']})"


def _open_profiles(rows: list[dict]) -> str:
    """The acceptable windows whose bootstrap resolves omega/z but whose chi2 profile does not
    close (issue 39): what the profile says of omega/z there."""
    flat = [r for r in rows if r["acceptable"] and r.get("resolved_by_errors")
            and r.get("omega_z_verdict") and r["omega_z_verdict"]["verdict"] != "determined"]  # fmt: skip
    if not flat:
        return ""
    return (" Resolved by their bootstrap errors, but not determined by their chi2 profile "
            "(Delta chi2 does not rise by 1 on both sides of its minimum): "
            + "; ".join(f"{r['observable']} at rate_max {rate_arg(r['rate_max'])}, omega/z "
                        f"{r['omega_z_verdict']['text']}" for r in flat) + ".")  # fmt: skip


def _corrections_section(n: dict) -> list[str]:
    L = ["", f"### Corrections fit, Eq. (18)/(36), against Table I (|x| <= {n['x_max']:g})",
         "", "Table I: " + ", ".join(f"{LABELS[k]} = {pv(*v)}" for k, v in
                                     paper.TABLE_I.items()) + ". Last column: |ours - "
         "Table I| / combined error, per parameter, only for the acceptable fits whose omega/z "
         "the data determine (its chi2 profile closed on both sides, resolved and needed; "
         "'-' elsewhere: on a flat valley a parameter's distance from Table I says nothing).",
         ""]  # fmt: skip
    L += fit_table(n["corrections"], CORR_PARAMS, "z vs Table I")
    L += ["", headline_note(n["corrections"], "corrections")]
    v = n["corrections_verdict"]
    L += ["", corrections_summary(n["corrections"])]
    L += ["", f"Do its parameters stay put as the window shrinks (the drift verdict, "
          f"{v.get('errors', 'bootstrap errors')}):", ""]  # fmt: skip
    L += [f"- {s}" for s in n["corrections_verdict"]["summary"]] + [""]
    return L + _commands(n["corrections"])


def _bagnold_section(b: dict) -> list[str]:
    L = ["", f"### Bagnold scaling below phi_J (phi_J = {b['phi_J_used']:.5f}, "
         f"{b['phi_J_from']})", "",
         "| phi | rates | B_p = p/rate^2 at the lowest rate | B_p(highest)/B_p(lowest) | "
         "rate-independent plateau (hard-core rule) |", "|---|---|---|---|---|"]  # fmt: skip
    for r in b["per_phi"]:
        pl = r["plateau_rates"]
        L.append(f"| {r['phi']:g} | {len(r['rates'])} ({max(r['rates']):g}..{min(r['rates']):g})"
                 f" | {fmt_interval({'value': r['B_p_lowest_rate'], 'err': r['B_p_err_lowest_rate']})}"
                 f" | {r['B_p_ratio_highest_to_lowest']:.3g} | "
                 + (f"{len(pl)} rates, {min(pl):g}..{max(pl):g}" if len(pl) >= 2 else "none")
                 + " |")  # fmt: skip
    lo, hi = paper.I_RANGE
    return L + ["", f"Inertial number I = rate/sqrt(p): {b['I_min']:.3g} to {b['I_max']:.3g} over "
                f"the table; {_e(b['I_min_below_phi_J'])} to {_e(b['I_max_below_phi_J'])} below "
                f"phi_J; {b['n_plateau_phi']} phi reach a rate-independent B_p over >= 2 rates, "
                f"with I from {_e(b['I_min_plateau'])} to {_e(b['I_max_plateau'])} on that "
                f"plateau; {b['n_plateau_points_I_le_hardcore_max']} plateau points at "
                f"{b['n_plateau_phi_I_le_hardcore_max']} phi have I <= {I_MAX:g}, the range the "
                f"hard-core laws use. Paper: {lo:g} < I < {hi:g} in the hard-core limit (N = "
                f"{paper.N}, rates down to {sci(paper.RATE_MIN)})."]  # fmt: skip


def _hardcore_section(h: dict) -> list[str]:
    L = ["", "### Hard-core laws, Sec. V D (covariance errors)", ""]
    if not h["determined"]:
        return L + [f"Not determined: {h['reason']}", ""]
    P = paper.HARDCORE
    L += [f"- dilatancy, I = C (phi_J - phi)^(1/a) (Fig. 15): "
          f"{_law(h['dilatancy'], ('phi_J', 'a'))}"
          + (f"; beta = 2/a = {fmt_interval(_vd(h['dilatancy'], 'beta'))}" if h["dilatancy"][
              "converged"] else "")
          + f". Paper: phi_J = {P['dilatancy_phi_J'][0]}, a = {pv(*P['a'])}.",
          f"- friction, mu = mu_J + C (phi_J - phi)^(omega nu) (Fig. 16): "
          f"{_law(h['friction_phi'], ('phi_J', 'omega_nu', 'mu_J'))}.",
          f"- mu(rate) at phi = {_phi(h['phi_mu'])}{_mu_phi_reason(h)}, Eq. (38) (Fig. 14): "
          f"{_law(h['friction_rate'], ('h1', 'h2', 'omega_z'))}. Paper: omega/z = "
          f"{pv(*P['omega_z_mu'])} at phi = {P['phi_mu']}.",
          f"- points: {h['dilatancy']['rule']}."]  # fmt: skip
    return L + ["", "```bash", h["command"], "```"]


def _fss_markdown(f: dict) -> list[str]:
    rows = f["rows"]
    if not rows:
        return ["### Finite-size check, Fig. 17", "", f"`{f['table']}` shares no state point "
                "with the table at another N (a run at the same N is no finite-size check)."]  # fmt: skip
    n0, n1 = rows[0]["N"], rows[0]["N_fss"]
    L = [f"### Finite-size check, Fig. 17 (N = {n0} against N = {n1}, `{f['table']}`)", "",
         f"Each O is the mean over the seeds of its state point, its error from theirs (as Fig. 17 "
         f"draws it; the seeds in parentheses where more than one); z = (O(N = {n1}) - "
         f"O(N = {n0})) / combined error; rel = O(N = {n1}) / O(N = {n0}) - 1.",
         "", f"| phi | rate | p (N={n0}) | p (N={n1}) | z_p | rel_p | sigma (N={n0}) | "
         f"sigma (N={n1}) | z_sigma | rel_sigma |", "|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in rows:
        cells = [f"{r['phi']:.5g}", f"{r['rate']:.3g}"]
        for o in ("p", "sigma"):
            d = r[o]
            seeds = lambda k: f" ({k} seeds)" if k > 1 else ""  # noqa: E731
            cells += [f"{d['main']:.4g} ± {d['main_err']:.2g}{seeds(d.get('main_seeds', 1))}",
                      f"{d['fss']:.4g} ± {d['fss_err']:.2g}{seeds(d.get('fss_seeds', 1))}",
                      f"{d['z']:+.1f}", f"{100 * d['rel']:+.0f} %"]  # fmt: skip
        L.append("| " + " | ".join(cells) + " |")
    low = [r for r in rows if r["rate"] == f["lowest_rate"]]
    rel = [100 * abs(r[o]["rel"]) for r in low for o in ("p", "sigma")]
    by = (
        f"{min(rel):.0f}-{max(rel):.0f}"
        if round(min(rel)) != round(max(rel))
        else f"{min(rel):.0f}"
    )
    L += ["", f"- {f['n_beyond_2sigma']} of {f['n_compared']} differences exceed 2 combined "
          f"errors (largest |z| = {f['max_abs_z']:.1f}); at the lowest common rate "
          f"{f['lowest_rate']:.3g} the two sizes differ by {by} %."]  # fmt: skip
    return L


# ----------------------------------------------------------------------------- the README's table


def render_summary(n: dict) -> str:
    """The README's Results table: the narrowest acceptable windows against the paper."""
    names = CORR_PARAMS
    L = [
        "| fit | " + " | ".join(LABELS[k] for k in names) + " | left out; realisation term |",
        "|---|" + "---|" * (len(names) + 1),
    ]
    for model, rows in (("leading", n["leading"]), ("corrections", n.get("corrections", []))):
        for obs in ("p", "sigma"):
            r = headline(rows, obs, model)
            if r is None:
                why = "no acceptable window that survives the seed jackknife" + (
                    " determines omega/z (its chi2 profile closed on both sides, resolved > 0 "
                    "and needed beside the leading form)"
                    if model == "corrections"
                    else ""
                )
                L.append(f"| ours, {model}, {obs}: {why} | " + " | ".join(
                    "-" for _ in names) + " | - |")  # fmt: skip
                continue
            cells = [fmt_bands(r.get(k)) for k in names]
            cells.append(
                f"{left_out_text(r)}; realisation term {realisation_text(r)}".replace("|", "\\|")
            )
            L.append(f"| ours, {model}, {obs}, rate_max {r['rate_max']:g} | " + " | ".join(cells)
                     + " |")  # fmt: skip
        if model == "leading":
            L.append(_paper_leading_row())
    L.append("| paper, Table I | " + " | ".join(pv(*paper.TABLE_I[k]) for k in names) + " | - |")
    return (f"_Generated by `bagnold-analysis report` from `{n['table']}`: value [68 % bootstrap "
            f"interval, {n['bootstrap']} replicas, joined with seeds where they widen it: then "
            "(stat [the bootstrap's], seeds [...])]; w/o real.: without the realisation term; "
            "seeds: the value +- the largest move of the fit with each seed alone or left out at the "
            "state points of two or more seeds (the realisation systematic); "
            "syst: the spread over the analysis choices (x_max, phi window, order of f1); each "
            "row is the narrowest acceptable window whose every seed-jackknife replica converges, "
            "is acceptable, keeps its selection and keeps phi_J and beta within 2 of its own errors; details in "
            f"[REPORT.md]({Path(n['table']).parent.as_posix()}/REPORT.md)._\n\n"
            + "\n".join(L) + "\n")  # fmt: skip


def _paper_leading_row() -> str:
    """The paper's leading-fit beta in its broad and its narrow window (Sec. V A, Fig. 7)."""
    b = paper.LEADING_BETA
    broad, narrow = sorted(b, reverse=True)
    return (f"| paper, leading, rate_max {sci(broad)} / {sci(narrow)} | - | - | - | "
            f"~{b[broad]['p'][0]:g} / {pv(*b[narrow]['p'])} (p), {pv(*b[narrow]['sigma'])}"
            f" (sigma) | - | - | - | windows to {sci(paper.RATE_MIN)}, N = {paper.N} |")  # fmt: skip
