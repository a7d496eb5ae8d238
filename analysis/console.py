"""What ``bagnold-analysis`` writes for a reader: a fit and the finite-size study as text, and
the progress of long work on stderr (the JSON forms are the results' own ``to_dict``)."""

from __future__ import annotations

import sys

from .scaling.profile import OMEGA_Z_LINEAR, OMEGA_Z_MAX


class Progress:
    """Progress of long work on ``stream``: a bar redrawn in place where it is a terminal, whole
    lines (at each tenth of the work, and at its end) where it is a file or a pipe."""

    WIDTH = 30

    def __init__(self, stream=None, quiet: bool = False):
        self.stream = sys.stderr if stream is None else stream
        self.quiet = quiet
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last: dict = {}

    def __call__(self, done: int, total: int, label: str) -> None:
        if self.quiet or total <= 0:
            return
        if self.tty:
            k = int(self.WIDTH * done / total)
            end = "\n" if done >= total else ""
            self.stream.write(f"\r{label}: [{'#' * k}{'.' * (self.WIDTH - k)}] {done}/{total}{end}")
        else:
            tenth = 10 * done // total
            if self._last.get(label) == tenth and done < total:
                return
            self._last[label] = tenth
            self.stream.write(f"{label}: {done}/{total}\n")
        self.stream.flush()


def _band(d: dict, k: str) -> str:
    """The statistical interval of ``k`` (or its modes, where it is multimodal), and beside it
    the interval without the realisation term and the systematic interval, where there are."""
    e, mm = d[k + "_err"], (d.get("multimodal") or {}).get(k)
    if e is None:
        return "+- n/a"
    if mm:
        modes = ", ".join(f"{m['value']:.6g} ({m['weight']:.0%})" for m in mm["modes"])
        out = f"multimodal (outside its 68 % [{mm['lo']:.6g}, {mm['hi']:.6g}]): modes {modes}"
    else:
        out = f"+- {e:.3g}  [{d[k + '_lo']:.6g}, {d[k + '_hi']:.6g}]"
    w = (d.get("without_realisation") or {}).get(k)
    if w and w["lo"] is not None:
        out += f"  without realisation term [{w['lo']:.6g}, {w['hi']:.6g}]"
    sy = ((d.get("systematic") or {}).get("params") or {}).get(k)
    if sy:
        out += f"  systematic [{sy['lo']:.6g}, {sy['hi']:.6g}]"
    return out


def _rows_line(d: dict) -> str | None:
    r = d.get("rows")
    if not r:
        return None
    u, f = r["unconverged"], r["finite_size"]
    size = ("finite-size rule off" if not f["active"] else
            f"{f['n']} left out by L/xi >= {f['c']:g} (A = {f['A']:.3g}, 1/z = {f['inv_z']:.3g})")  # fmt: skip
    return (f"  rows: {u['n']} with unconverged errors left out; {size}; realisation term "
            f"{d['realisation_term']}")  # fmt: skip


def fit_text(d: dict) -> str:
    keys = ["phi_J", "q", "inv_znu", "omega_z", "c1", "c2", "beta", "y", "omega_nu", "a", "b"]
    rate_max = "all rates" if d["rate_max"] is None else f"{d['rate_max']:g}"
    x_max = "no cut" if d["x_max"] is None else f"{d['x_max']:g}"  # inf, None in the JSON
    lines = [
        f"{d['observable']} / {d['model']}  rate_max = {rate_max}  x_max = {x_max}  "
        f"phi in [{_g(d['phi_min'], 5)}, {_g(d['phi_max'], 5)}]  errors: {d['errors']}"
    ]
    if d.get("bootstrap_skipped"):
        lines[0] += f" ({d['bootstrap_skipped']})"
    for k in keys:
        if k in d and d[k] is not None:
            lines.append(f"  {k:9s} = {d[k]:.6g} {_band(d, k)}")
    if d.get("systematic"):
        sy = d["systematic"]
        lines.append(f"  systematic: {sy['mode']}, {sy['n_acceptable']} of {sy['n_variants']} "
                     "variants acceptable (x_max, phi window, order of f1; see --json)")  # fmt: skip
    if _rows_line(d):
        lines.append(_rows_line(d))
    lines.append(
        f"  chi2_dof = {_g(d['chi2_dof'], 4)}  p-value = {_g(d['chi2_pvalue'], 3)}  "
        f"n_points = {d['n_points']}"
    )
    lines.append(
        f"  converged: {_yes(d['converged'])}; acceptable: {_yes(d['acceptable'])} (p-value >= "
        f"{d['p_accept']:g})"
    )
    lines += _correction_lines(d)
    if d["bootstrap"]:
        bs = d["bootstrap"]
        lines.append(f"  bootstrap: {bs['n']} replicas, seed {bs['seed']}, "
                     f"{bs['failed_fraction']:.1%} failed")  # fmt: skip
    lines.append(f"  {d['message']}")
    lines += [f"  warning: {w}" for w in d["warnings"]]
    return "\n".join(lines)


def _g(v, digits: int) -> str:
    return "n/a" if v is None else f"{v:.{digits}g}"


def _f2(v) -> str:
    return "n/a" if v is None else f"{v:.2f}"


def _yes(v) -> str:
    return "n/a" if v is None else ("yes" if v else "no")


def _correction_lines(d: dict) -> list[str]:
    """Whether the correction to scaling is resolved and needed, in words; a leading fit has
    neither question to answer."""
    if d["correction_resolved"] is None and d["correction_needed"] is None:
        return ["  correction to scaling: not part of this model (fit --model corrections asks "
                "whether it is resolved and needed)"]  # fmt: skip
    gain = d["correction_gain"]
    gain_text = ("the leading fit to compare with did not converge" if gain is None else
                 f"chi2_dof {gain:.2f} sqrt(2/dof) below the leading fit's, threshold "
                 f"{d['needed_gain']:g}")  # fmt: skip
    prof = d.get("profile")
    by = ("" if prof is None else
          f": {_yes(d.get('resolved_by_errors'))}; its chi2 profile rises by {prof['level']:g} "
          f"on both sides inside [{OMEGA_Z_LINEAR:g}, {OMEGA_Z_MAX:g}]: "
          f"{_yes(prof['verdict'] == 'determined')}")  # fmt: skip
    lines = [f"  correction resolved: {_yes(d['correction_resolved'])} (omega/z beyond "
             f"{d['resolved_sigma']:g} errors of 0{by})"]  # fmt: skip
    if prof is not None:
        lines.append(f"  omega/z by its profile: {prof['text']}")
    return lines + [f"  correction needed: {_yes(d['correction_needed'])} ({gain_text})"]


def finite_size_text(res: dict) -> str:
    lines = [f"1/z = {res['inv_z']:.3g} ({res['inv_z_source']}); rule L/xi >= {res['c']:g}"]
    for obs, o in res["observables"].items():
        amp, thr = o["amplitude"], o["agreement"]
        lines.append(f"{obs}: {amp['n_pairs']} N-pairs; {amp['source']}")
        for r in o["pairs"]:
            lines.append(f"  phi {r['phi']:.5g} rate {r['rate']:8.3g} N {r['N_small']:g}/"
                         f"{r['N_large']:g}: D = {r['D']:+.3f} +- {r['D_err']:.3f} "
                         f"(z {r['z']:+.2f}), L/xi {r['l_over_xi']:.2f}")  # fmt: skip
        if thr["n_pairs"]:
            lines.append(f"  the pairs agree (chi2 p >= {thr['p_agree']:g}) down to L/xi = "
                         f"{_f2(thr['agree_down_to'])}; first disagreement at L/xi = "
                         f"{_f2(thr['onset'])}")  # fmt: skip
    lines.append(f"A = {res['A']:.3g}; at phi = {res['phi']:.5g} the rule is met at rates >=:")
    lines += [f"  N = {n:>7s}: {r:.3g}" for n, r in res["safe_rate"].items()]
    rv = res.get("rows") or {}
    if rv.get("by_basis"):
        lines.append("the rule row by row: " + "; ".join(
            f"{b}: {v['safe']} of {v['rows']} rows safe" for b, v in rv["by_basis"].items()
            if v["rows"]))  # fmt: skip
        for r in rv["measured"]:
            lines.append(f"  N {r['N']:g} phi {r['phi']:.5g} rate {r['rate']:8.3g} seed "
                         f"{_g(r['seed'], 6)}: L/xi {r['l_over_xi']:.2f} ({r['basis']}; the law "
                         f"{r['l_over_xi_law']:.2f}) {'safe' if r['safe'] else 'UNSAFE'} "
                         f"[{r['source']}]")  # fmt: skip
    lines.append("the table's (N, rate) by the law: " + ", ".join(
        f"{s['N']:g}@{s['rate']:.3g} {'safe' if s['safe'] else 'UNSAFE'} ({s['l_over_xi']:.2f})"
        for s in res["safe"] if s["N"] in res["table_N"]))  # fmt: skip
    return "\n".join(lines)


def xi_text(res: dict) -> str:
    """``bagnold-analysis xi``: the measured state points, the power law, the plateaus, the pairs."""
    lines = [f"{res['n_state_points']} state points with a measured xi ({res['n_capped']} with a "
             f"curve that has no minimum inside L/2: L/xi < 2); phi_J = {res['phi_J']:.5g}"]  # fmt: skip
    for p in res["points"]:
        xi = (
            "> L/2"
            if p["capped"]
            else (f"{p['xi']:.3g}" + (f" +- {p['xi_err']:.2g}" if p["xi_err"] is not None else ""))
        )
        lines.append(f"  N {p['N']:g} phi {p['phi']:.5g} rate {p['rate']:8.3g}: xi {xi} d_s "
                     f"({p['n_seeds']} runs), L/xi {p['L_over_xi']:.2f} [{p['source']}]")  # fmt: skip
    law = res["power_law"]
    if law["determined"]:
        lines.append(f"xi = A rate^(-1/z) within {law['half_width']:g} of phi_J (phi "
                     f"{', '.join(f'{v:g}' for v in law['phi'])}; {law['n']} points of N = {law['N']:g}, L/xi >= "
                     f"{law['min_l_over_xi']:g}): 1/z = {law['inv_z']:.3f} +- {law['inv_z_err']:.3f}, "
                     f"A = {law['A']:.3g}, chi2 {law['chi2']:.3g} / {law['dof']} dof")  # fmt: skip
        if law.get("inv_z_fit") is not None:
            lines.append(f"  the scaling fit's 1/z = {law['inv_z_fit']:.3f} ({law['inv_z_fit_source']}); "
                         f"the nu that would make them agree: {law['nu_implied']:.3g}")  # fmt: skip
    else:
        lines.append(f"no power law: {law['reason']}")
    for q in res["plateaus"]:
        state = ("rate-independent" if q["rate_independent"] else
                 "not judged: the box bends xi (L/xi < 8)" if q.get("bent") else
                 "still rate-dependent")  # fmt: skip
        lines.append(f"  N {q['N']:g} phi {q['phi']:.5g} (phi_J - phi = {q['dphi']:.4f}): xi "
                     f"{q['xi']:.3g} at {q['rate']:.3g}, {q['next_xi']:.3g} at {q['next_rate']:.3g}: "
                     f"{state}")  # fmt: skip
    for obs, prs in res["pairs"].items():
        for r in prs:
            lines.append(f"  {obs} N {r['N_small']:g}/{r['N_large']:g} phi {r['phi']:.5g} rate "
                         f"{r['rate']:8.3g}: D = {r['D']:+.3f} +- {r['D_err']:.3f} (z {r['z']:+.2f}) "
                         f"at measured L/xi {r['l_over_xi']:.2f}")  # fmt: skip
    return "\n".join(lines)
