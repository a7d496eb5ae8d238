"""The cells of the report's tables (:mod:`.report.markdown`, :mod:`.report.campaign_markdown`):
a parameter with its statistical, without-realisation and systematic intervals or its modes
(:func:`fmt_bands`), a fit's status, the rows it left out, the realisation term, a fit table."""

from __future__ import annotations

import numpy as np

from .. import paper
from ..table.row_rules import describe_excluded, describe_rates
from .numbers import rate_arg

LABELS = {"phi_J": "phi_J", "q": "q", "inv_znu": "1/znu", "beta": "beta", "y": "y",
          "omega_z": "omega/z", "omega_nu": "omega nu"}  # fmt: skip


#: an interval end beyond this (in the units of any scaling parameter) is shown as unbounded
UNBOUNDED = 1e3


def fmt_interval(d: dict | None) -> str:
    """'v [lo, hi]' rounded to two significant digits of the half width."""
    if not d or d.get("value") is None:
        return "-"
    v, e = d["value"], d.get("err")
    if e is None or not np.isfinite(e) or e <= 0:
        return f"{v:.4g}"
    dec = max(0, 1 - int(np.floor(np.log10(e))))
    if d.get("lo") is None:
        return f"{v:.{dec}f} ± {e:.{dec}f}"
    if not abs(d["hi"]) < UNBOUNDED:  # the bootstrap ran off to where the data say nothing
        return f"{v:.{dec}f} [{d['lo']:.{dec}f}, unbounded]"
    return f"{v:.{dec}f} [{d['lo']:.{dec}f}, {d['hi']:.{dec}f}]"


def status(r) -> str:
    if not r["converged"]:
        return "not converged: " + r["message"].split(":")[0]
    if r["acceptable"]:
        s = "acceptable"
    elif r["chi2_pvalue"] is not None and r["chi2_pvalue"] < r["p_accept"]:
        s = f"rejected: chi2 p-value {r['chi2_pvalue']:.1e} < {r['p_accept']:g}"
    elif not r["selection_settled"]:
        s = "rejected: the |x| selection did not settle"
    elif r.get("n_rates") is not None and r["n_rates"] < r.get("min_rates", 0):
        s = f"rejected: {r['n_rates']} rates with q and 1/znu free (needs {r['min_rates']})"
    else:
        s = "rejected: 1/znu <= 0"
    if r.get("omega_z") and r["omega_z"]["value"] is not None and r["omega_z"]["value"] <= 0:
        s += "; omega/z <= 0 (no decaying correction)"
    elif r.get("correction_resolved") is False and r.get("resolved_by_errors"):
        s += f"; omega/z {r['omega_z_verdict']['verdict']} by its chi2 profile"
    elif r.get("correction_resolved") is False:
        s += "; omega/z not resolved"
    elif r.get("correction_needed") is False:
        s += "; omega/z resolved but not needed (the leading form fits as well)"
    probe = r.get("selection_probe") or {}
    if probe.get("multimodal"):
        s += (f"; multimodal selection (omega/z held at {probe['omega_z']:.3g}: "
              f"{probe['n_points']} rows, not {probe['n_points_free']})")  # fmt: skip
    return s + jackknife_text(r)


def jackknife_text(r) -> str:
    """The seed jackknife of a fit record in a few words ("" where it has none)."""
    jk = r.get("jackknife")
    if not jk:
        return ""
    if jk["robust"]:
        return f"; seed jackknife: {jk['n_replicas']} replicas, none failed"
    moved = [k for k, ok in jk["consistent"].items() if not ok]
    parts = []
    if jk["n_failed"]:
        first = next(x for x in jk["replicas"] if x["failed"])
        parts.append(f"{jk['n_failed']} of {jk['n_replicas']} replicas failed ({first['replica']}: "
                     f"{first['failed']})")  # fmt: skip
    if moved:
        parts.append(f"{', '.join(LABELS.get(k, k) for k in moved)} moved beyond "
                     f"{jk['max_z']:g} errors in a replica")  # fmt: skip
    return "; seed jackknife: " + "; ".join(parts)


def chi(r) -> str:
    return "-" if r["chi2_dof"] is None else f"{r['chi2_dof']:.2f}"


def pv(v, e) -> str:
    return f"{v:g}" if e is None else f"{v:g} ± {e:g}"


def sci(v: float) -> str:
    """A rate as the paper writes it: 1e-4, 5e-6."""
    mantissa, exponent = f"{v:e}".split("e")
    return f"{float(mantissa):g}e{int(exponent)}"


def _decimals(d: dict) -> int:
    e = d.get("err")
    return (
        4 if e is None or not np.isfinite(e) or e <= 0 else max(0, 1 - int(np.floor(np.log10(e))))
    )


def _span(lo, hi, dec) -> str:
    if lo is None or hi is None:
        return "-"
    top = "unbounded" if not abs(hi) < UNBOUNDED else f"{hi:.{dec}f}"
    bottom = "unbounded" if not abs(lo) < UNBOUNDED else f"{lo:.{dec}f}"
    return f"[{bottom}, {top}]"


def quoted(d: dict) -> dict:
    """The quoted interval of a parameter record: its statistical interval joined with the seed
    jackknife's spread (the realisation systematic, issue 39), where it has one."""
    sd, lo, hi = d.get("seeds"), d.get("lo"), d.get("hi")
    if lo is None or hi is None or not sd or not sd["n"]:
        return {"lo": lo, "hi": hi}
    return {"lo": min(lo, sd["lo"]), "hi": max(hi, sd["hi"])}


def fmt_bands(d: dict | None) -> str:
    """A parameter with its intervals: the quoted one (:func:`quoted`: the statistical one joined
    with the seed jackknife's spread; with both named where the seeds widen it), or,
    where the value lies outside it, "multimodal" with the modes of its replicas; the interval
    without the realisation term where that term is active ("w/o real."); the systematic
    interval over the analysis choices ("syst"; "syst -" where no other choice is acceptable);
    the seed jackknife's spread ("seeds": the fit with each seed alone and left out, its
    replicas that did not fail, the fit's own value included)."""
    if not d or d.get("value") is None:
        return "-"
    dec = _decimals(d)
    if d.get("modes"):
        modes = ", ".join(f"{m['value']:.{dec}f} ({100 * m['weight']:.0f} %)" for m in d["modes"])
        out = (f"multimodal: {d['value']:.{dec}f} outside its 68 % {_span(d['lo'], d['hi'], dec)}; "
               f"modes {modes}")  # fmt: skip
    else:
        out = fmt_interval(d)
    sd = d.get("seeds")
    if sd and sd["n"] and not d.get("modes") and d.get("lo") is not None:
        q = quoted(d)
        if (q["lo"], q["hi"]) != (d["lo"], d["hi"]):  # the seeds widen it: say how
            out = (f"{d['value']:.{dec}f} {_span(q['lo'], q['hi'], dec)} (stat "
                   f"{_span(d['lo'], d['hi'], dec)}, seeds {_span(sd['lo'], sd['hi'], dec)})")  # fmt: skip
        else:
            out += f"; seeds {_span(sd['lo'], sd['hi'], dec)}"
    w = d.get("without")
    if w:
        out += f"; w/o real. {_span(w['lo'], w['hi'], dec)}"
    sy = d.get("systematic")
    if sy:
        out += f"; syst {_span(sy['lo'], sy['hi'], dec)}" if sy["n"] > 1 else "; syst -"
    return out


def left_out_text(r: dict) -> str:
    """Which rows of its window a fit left out and why, with counts; where the realisation
    term is unmeasured."""
    lo = r.get("left_out") or {}
    if not lo:
        return "-"
    u, f = lo["unconverged"], lo["finite_size"]
    parts = []
    if f.get("note"):
        parts.append(f["note"])
    elif f["n"]:
        parts.append(f"L/xi < {f['c']:g}: {describe_excluded(f['at'])}")
    if u["n"]:
        parts.append(f"unconverged errors: {describe_excluded(u['at'])}")
    return "; ".join(parts) if parts else "none"


def realisation_text(r: dict) -> str:
    """The realisation term's status in a fit, and where it is unmeasured."""
    st = r.get("realisation_term", "off")
    where = ((r.get("left_out") or {}).get("realisation") or {}).get("unmeasured_at") or []
    if st in ("unmeasured", "partly measured", "assumed") and where:
        return f"{st} ({describe_rates(where)})"
    return st


def fit_table(rows, names, paper_col) -> list[str]:
    head = ["obs", "rate_max"] + [LABELS[n] for n in names]
    head += ["chi2/dof", "n", "status", "left out (why, rows)", "realisation term"]
    lines = ["| " + " | ".join(head + [paper_col]) + " |", "|" + "---|" * (len(head) + 1)]
    for r in rows:
        cells = [r["observable"], rate_arg(r["rate_max"])] + [fmt_bands(r[n]) for n in names]
        cells += [chi(r), str(r["n_points"]), status(r), left_out_text(r), realisation_text(r)]
        if "paper" in r:
            p = r["paper"]
            cells.append("-" if p is None else f"beta {pv(p['beta'], p['beta_err'])} at "
                                               f"{p['rate_max']:g}")  # fmt: skip
        else:
            z = r.get("z_vs_table_I") or {}
            zs = [f"{LABELS[k]} {v:.1f}" for k, v in z.items() if v is not None]
            cells.append(", ".join(zs) if zs else "-")
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return lines


def floor_sentence(n: dict) -> str:
    """Where our windows end, against the paper's, and the windows the data do not reach."""
    if "rate_floor" not in n:
        return ""
    out = (f"Every window holds the table's rates from its rate_max down to the table's floor, "
           f"{sci(n['rate_floor'])}, of which the finite-size rule keeps those it calls safe; "
           f"the paper's windows reach {sci(paper.RATE_MIN)} (N = {paper.N}), so a window of "
           "ours and the paper's of the same rate_max are not the same window.")  # fmt: skip
    miss = n.get("windows_not_reached") or []
    if miss:
        out += (f" Not reached: rate_max {', '.join(sci(w) for w in miss)} (fewer than "
                f"{n['leading'][0]['min_rates']} of the table's rates at or below them).")  # fmt: skip
    return out
