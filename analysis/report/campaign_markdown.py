"""The markdown of the campaign part of ``bagnold-analysis report`` (:mod:`.report.campaign`):
the realisation scatter per (N, rate), the finite size over every table, the compared
campaigns side by side and the campaign's facts, from ``numbers.json``'s ``campaign``."""

from __future__ import annotations

from .campaign import FACTS, SIDE_PARAMS, SIZE_FIGURE
from .cells import (
    LABELS,
    fit_table,
    floor_sentence,
    fmt_bands,
    left_out_text,
    realisation_text,
    sci,
)
from .numbers import LEAD_PARAMS
from .xi import XI_FIGURES


def render_campaign(n: dict) -> list[str]:
    """The campaign sections of REPORT.md's block."""
    c = n["campaign"]
    L = _realisation_section(c["realisations"])
    L += _size_section(c)
    for comp in c["compare"]:
        L += _compare_section(n, comp)
    return L + _facts_section(c["facts"])


def _s(d: dict) -> str:
    return f"{100 * d['s']:.0f} % [{100 * d['s_lo']:.0f}, {100 * d['s_hi']:.0f}] ({d['n_points']} points, chi2/dof {d['chi2_dof_without']:.2f} without)"


def _realisation_section(r: dict) -> list[str]:
    L = ["", "### Realisation scatter per (N, rate), over every table given", "",
         "The relative scatter s of independent realisations (seeds) of a state point beyond "
         "the runs' own errors, measured where a state point has two or more seeds (each "
         f"realisation counted once over the tables); {r['n_state_points_two_seeds']} state "
         f"points have two. Rule for the other rows: {r['rule']}.", ""]  # fmt: skip
    cells = {
        o: {(c["N"], c["rate"]): c for c in d["cells"]} for o, d in r["per_observable"].items()
    }
    keys = sorted(set(cells["p"]) | set(cells["sigma"]), key=lambda k: (k[0], -k[1]))
    if keys:
        L += ["| N | rate | s (p) | s (sigma) |", "|---|---|---|---|"]
        for k in keys:
            L.append(f"| {k[0]:g} | {sci(k[1])} | " + " | ".join(
                _s(cells[o][k]) if k in cells[o] else "unmeasured" for o in ("p", "sigma")) + " |")  # fmt: skip
        L.append("")
    for o in ("p", "sigma"):
        miss = r["per_observable"][o]["unmeasured"]
        if miss:
            where = "; ".join(f"N = {m['N']:g} at {', '.join(sci(x) for x in m['rates'])}"
                              for m in miss)  # fmt: skip
            L.append(f"- {o}: unmeasured (no state point with two seeds) at {where}.")
    return L


def _size_section(c: dict) -> list[str]:
    f = c["finite_size"]
    L = ["", "### Finite size over every table given", "",
         f"Tables joined: {', '.join(f'`{t}`' for t in c['tables'])} ({f['n_rows']} rows with "
         f"converged errors, N = {', '.join(f'{x:g}' for x in f['table_N'])}). xi = A rate^(-1/z), "
         f"1/z = {f['inv_z']:.3g} ({f['inv_z_source']}); the rule keeps L/xi >= {f['c']:g}.", ""]  # fmt: skip
    for o, d in f["observables"].items():
        a, g = d["amplitude"], d["agreement"]
        onset = ("no split of the pairs by L/xi has those above agreeing and those below "
                 "disagreeing (no onset seen)" if g.get("onset") is None else
                 f"the pairs agree (chi2 p-value >= {g['p_agree']:g}) down to L/xi = "
                 f"{g['agree_down_to']:.2g} (rate {sci(g['rate_above'])}) and disagree from "
                 f"{g['onset']:.2g} (rate {sci(g['rate_below'])}) down")  # fmt: skip
        L.append(f"- {o}: {a['n_pairs']} N-pairs at equal (phi, rate), {d['n_pairs_with_ref']} "
                 f"with N = {f['ref_N']:g}; A: {a['source']}; onset: {onset}.")  # fmt: skip
    L += ["", f"Which (N, rate) the rule calls safe (A = {f['A']:.3g}, phi = {f['phi']:.5g}):", "",
          "| N | L | lowest safe rate | the tables' rates: safe / not |", "|---|---|---|---|"]  # fmt: skip
    for N, r in f["safe_rate"].items():
        rows = [s for s in f["safe"] if f"{s['N']:g}" == N]
        ok = [sci(s["rate"]) for s in rows if s["safe"]]
        bad = [sci(s["rate"]) for s in rows if not s["safe"]]
        L.append(f"| {N} | {rows[0]['L']:.1f} | {sci(float(f'{r:.3g}'))} | "
                 f"{', '.join(ok) or '-'} / {', '.join(bad) or '-'} |")  # fmt: skip
    L += ["", *_pairs_table(f)]
    if c.get("figure"):
        L += ["", f"Figure: `{SIZE_FIGURE}`, O_N / O_{f['ref_N']:g} against L/xi."]
    else:
        L += [
            "",
            f"Figure `{SIZE_FIGURE}` not drawn: {c.get('figure_skipped', 'no output folder')}.",
        ]
    return L


def _pairs_table(f: dict) -> list[str]:
    P = {
        (p["phi"], p["rate"], p["N_small"], p["N_large"]): p for p in f["observables"]["p"]["pairs"]
    }
    S = {(p["phi"], p["rate"], p["N_small"], p["N_large"]): p
         for p in f["observables"]["sigma"]["pairs"]}  # fmt: skip
    if not P:
        return ["No two sizes ran at equal (phi, rate)."]
    L = ["| N pair | phi | rate | L/xi (smaller) | p_small/p_large - 1 (z) | sigma ditto (z) |",
         "|---|---|---|---|---|---|"]  # fmt: skip
    for k in sorted(P, key=lambda k: (k[2], k[3], k[0], -k[1])):
        p, s = P[k], S.get(k)
        cell = "-" if s is None else f"{100 * s['D']:+.0f} % ({s['z']:+.1f})"
        L.append(f"| {k[2]:g}/{k[3]:g} | {k[0]:.5g} | {sci(k[1])} | {p['l_over_xi']:.2g} | "
                 f"{100 * p['D']:+.0f} % ({p['z']:+.1f}) | {cell} |")  # fmt: skip
    return L


def _compare_section(n: dict, comp: dict) -> list[str]:
    L = ["", f"### The same analysis on `{comp['table']}`, side by side", "",
         f"`{comp['table']}`: {comp['n_rows']} state points, N = "
         f"{', '.join(map(str, comp['N']))}, rates {max(comp['rates']):g} to "
         f"{min(comp['rates']):g}; the finite-size rule keeps its rates down to "
         f"{_rate(comp['lowest_safe_rate'], comp['rate_floor'])}, this table's down to "
         f"{_rate(n['campaign']['lowest_safe_rate'], n['rate_floor'])}. The narrowest acceptable "
         "leading window "
         "of each, with the same cells as above:", "",
         "| obs | table | rate_max | " + " | ".join(LABELS[k] for k in SIDE_PARAMS)
         + " | chi2/dof | n | left out | realisation term |",
         "|" + "---|" * (len(SIDE_PARAMS) + 7)]  # fmt: skip
    notes = []
    for obs, row in comp["side_by_side"].items():
        for which, name in (("main", n["table"]), ("other", comp["table"])):
            r = row[which]
            if r is None:
                L.append(
                    f"| {obs} | `{name}` | no acceptable window |" + " - |" * (len(SIDE_PARAMS) + 4)
                )
                continue
            cells = [fmt_bands(r[k]) for k in SIDE_PARAMS]
            L.append(f"| {obs} | `{name}` | {r['rate_max']:g} | " + " | ".join(cells)
                     + f" | {r['chi2_dof']:.2f} | {r['n_points']} | {left_out_text(r)} | "
                     f"{realisation_text(r)} |")  # fmt: skip
        if row["diff"]:
            parts = [f"{LABELS[k]} {d['delta']:+.3g} ({d['z']:.1f} combined statistical errors"
                     + ("" if d["bands_meet"] is None else
                        "; the systematic bands meet" if d["bands_meet"] else
                        "; the systematic bands do not meet") + ")"
                     for k, d in row["diff"].items()]  # fmt: skip
            notes.append(f"- {obs}, this table minus `{comp['table']}`: " + ", ".join(parts) + ".")
    L += ["", *notes, "", f"The leading fits of `{comp['table']}` as rate_max shrinks "
          f"(|x| <= {n['x_max']:g}, {comp['phi_window'][0]:.5f} <= phi <= "
          f"{comp['phi_window'][1]:.5f}):", ""]  # fmt: skip
    L += fit_table(comp["leading"], LEAD_PARAMS, "paper")
    L += [
        "",
        floor_sentence(comp),
        "",
        f"Its drift verdict ({comp['leading_verdict']['errors']}):",
        "",
    ]
    return L + [f"- {s}" for s in comp["leading_verdict"]["summary"]]


def _rate(v, floor=None) -> str:
    if v is None:
        return "none"
    return sci(v) + (" (the table's floor: every rate is safe)" if v == floor else "")


def _facts_section(f: dict) -> list[str]:
    src = f"from `{f['file']}`" if f["file"] else "no facts file given (--facts)"
    L = ["", f"### Campaign facts the analysis cannot compute ({src})", "",
         "| fact | value |", "|---|---|"]  # fmt: skip
    for k, (label, unit) in FACTS.items():
        v = f["given"].get(k)
        shown = "not given" if k not in f["given"] or v is None else _fact(v, unit)
        L.append(f"| {label} (`{k}`) | {shown} |")
    for k, v in f["unknown"].items():
        L.append(f"| `{k}` (not a documented key) | {_fact(v, '')} |")
    return L


def _fact(v, unit: str) -> str:
    text = f"{v:.4g}" if isinstance(v, float) else str(v)
    return (text + (f" {unit}" if unit else "")).replace("|", "\\|")


def render_xi(x: dict) -> list[str]:
    """The measured correlation length's section (:mod:`.report.xi`)."""
    tables = ", ".join(f"`{t['table']}`" for t in x["tables"])
    L = ["", "### The measured correlation length (`--xi`)", "",
         f"xi is the first negative minimum of the velocity correlation along the flow, "
         f"C_x(x) = <u_y(x0, y) u_y(x0 + x, y)>, of the non-affine velocities, accumulated in "
         f"every run of the `--xi` tables ({tables}); a state point's xi is the mean over its "
         f"runs, that of its largest box where several N measured it (the estimator is bent by "
         f"the box before the stresses are). {x['n_state_points']} state points, "
         f"{x['n_capped']} with a curve that has no minimum inside L/2.", ""]  # fmt: skip
    L += _xi_points(x["points"]) + ["", _xi_law(x["power_law"])]
    L += ["", _xi_below(x)] + _xi_pairs(x["pairs"], x.get("pairs_onset") or {}) + _xi_rule(x)
    nd = x.get("not_drawn") or {}
    L += ["", "Figures: " + ", ".join(f"`{f}`" for f in XI_FIGURES if f not in nd)
          + "".join(f"; `{k}` not drawn: {v}" for k, v in nd.items()) + "."]  # fmt: skip
    return L


def _xi_points(points: list[dict]) -> list[str]:
    L = ["| N | phi | rate | xi [d_s] | runs | L/xi |", "|---|---|---|---|---|---|"]
    for p in sorted(points, key=lambda p: (p["phi"], p["N"], -p["rate"])):
        v = "> L/2" if p["capped"] else (f"{p['xi']:.3g}" + (f" ± {p['xi_err']:.2g}"
                                                            if p["xi_err"] is not None else ""))  # fmt: skip
        L.append(f"| {p['N']:g} | {p['phi']:.5g} | {sci(p['rate'])} | {v} | "
                 f"{p['n_seeds'] + p['n_capped']} | {p['L_over_xi']:.2f} |")  # fmt: skip
    return L


def _xi_law(law: dict) -> str:
    if not law["determined"]:
        return f"**Power law near phi_J**: not determined: {law['reason']}."
    fit = ""
    if law.get("inv_z_fit") is not None:
        fit = (f" The scaling fit's 1/z is {law['inv_z_fit']:.3f} ({law['inv_z_fit_source']}); "
               f"the two agree for nu = {law['nu_implied']:.3g}.")  # fmt: skip
    return (f"**Power law near phi_J** ({law['n']} state points of N = {law['N']:g}, the largest "
            f"box reaching a decade of rates, within {law['half_width']:g} of phi_J = "
            f"{law['phi_J']:.5g}, L/xi >= {law['min_l_over_xi']:g}, rates "
            f"{sci(min(law['rates']))} to {sci(max(law['rates']))}): xi = {law['A']:.3g} "
            f"rate^(-1/z) with 1/z = {law['inv_z']:.3f} ± {law['inv_z_err']:.3f} (chi2 "
            f"{law['chi2']:.3g} for {law['dof']} dof).{fit}")  # fmt: skip


def _xi_below(x: dict) -> str:
    q = x["plateaus"]
    if not q:
        return "**Below phi_J**: no phi far enough below phi_J has xi at two rates."
    flat = [p for p in q if p["rate_independent"]]
    return (f"**Below phi_J** (phi at least {x['plateau_min_dphi']:g} below): "
            + "; ".join(f"phi {p['phi']:.4g} (N {p['N']:g}): xi {p['xi']:.3g} at "
                        f"{sci(p['rate'])}, {p['next_xi']:.3g} at {sci(p['next_rate'])} "
                        f"({_plateau_state(p)})"
                        for p in q)
            + f". {len(flat)} of {len(q)} reach rate-independence.")  # fmt: skip


def _plateau_state(p: dict) -> str:
    if p["rate_independent"]:
        return "rate-independent"
    return "not judged: the box bends xi, L/xi < 8" if p.get("bent") else "still growing"


def _xi_pairs(pairs: dict, onset: dict) -> list[str]:
    prs = [(o, p) for o, ps in pairs.items() for p in ps]
    if not prs:
        return []
    L = ["", "**N-pairs against the measured L/xi** (smaller box's L over the larger box's "
         "xi): " + "; ".join(f"{o} {p['N_small']:g}/{p['N_large']:g} at {sci(p['rate'])}: "
                             f"{100 * p['D']:+.1f} ± {100 * p['D_err']:.1f} % (L/xi "
                             f"{p['l_over_xi']:.2f})" for o, p in prs) + "."]  # fmt: skip
    for o, g in onset.items():
        if not g.get("n_pairs"):
            continue
        if g.get("onset") is None:
            lo = min(p["l_over_xi"] for p in pairs[o])
            L.append(f"- {o}: no split of its {g['n_pairs']} pairs has those above agreeing and "
                     f"those below not: no onset of N-dependence down to measured L/xi = {lo:.2f}")  # fmt: skip
        else:
            L.append(f"- {o}: the pairs agree (chi2 p-value >= {g['p_agree']:g}) down to measured "
                     f"L/xi = {g['agree_down_to']:.2f} and disagree from {g['onset']:.2f} down")  # fmt: skip
    return L


def _xi_rule(x: dict) -> list[str]:
    rule = x["rule"]
    by = rule.get("by_basis") or {}
    if not by:
        return []
    meas = rule.get("measured") or []
    ratio = [r["l_over_xi"] / r["l_over_xi_law"] for r in meas if r["basis"] == "measured"]
    L = ["", f"**The finite-size rule row by row** (L/xi >= {rule['c']:g}; the law xi = "
         f"{rule['A']:.3g} rate^(-{rule['inv_z']:.3g})): "
         + "; ".join(f"{b}: {v['safe']} of {v['rows']} rows safe" for b, v in by.items()
                     if v["rows"])
         + (f". Measured over law's L/xi at the measured rows: {min(ratio):.2f} to "
            f"{max(ratio):.2f}." if ratio else ".")]  # fmt: skip
    for obs, h in x["headline_basis"].items():
        b = h["basis"]
        if b and all(v is not None for v in b.values()):
            L.append(f"- headline {obs} (rate_max {sci(h['rate_max'])}): "
                     + ", ".join(f"{k}: {v['in_window']} rows in the window, {v['left_out']} "
                                 "left out" for k, v in b.items() if v["in_window"]))  # fmt: skip
    return L
