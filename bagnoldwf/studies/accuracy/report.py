"""Text, figure and JSON of a finished accuracy study (accuracy_run.study): no runs, no arithmetic
beyond formatting."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ...store import atomic_write
from .study import QUANTITIES, SIGNIFICANT, SYS_SHARE

_HEAD = f"{'knob':9s} {'setting':>10s} {'strain':>8s} {'CPU s':>8s}  {'p: error':>17s}  {'sigma: error':>17s}  what"


def _pct(x, e=None) -> str:
    if x is None or not (isinstance(x, (int, float)) and math.isfinite(x)):
        return "-"
    return f"{100 * x:+.2f}%" if e is None else f"{100 * x:+.2f}+-{100 * e:.2f}%"


def _bias_cols(r: dict) -> str:
    flag = {q: "*" if r.get(f"{q}_significant") else " " for q in QUANTITIES}
    return (
        f"{_pct(r['p_bias'], r['p_bias_err']):>16s}{flag['p']} "
        f"{_pct(r['sigma_bias'], r['sigma_bias_err']):>16s}{flag['sigma']}"
    )


def _length_lines(res: dict) -> list[str]:
    L = []
    for r in res["length"]["rows"]:
        L.append(
            f"{'length':9s} {r['strain']:10.4g} {r['strain']:8.4g} {r['cpu_s']:8.2f}  "
            f"{100 * r['p_rel_err']:16.2f}%  {100 * r['sigma_rel_err']:16.2f}%  stat. error"
            + ("" if r["p_converged"] and r["sigma_converged"] else " (< 50 tau: not converged)")
        )
    f = res["length"]["fit"]
    L.append(
        f"{'':9s} error ~ strain^a: a_p = {f['p']['exponent']:.2f} +- {f['p']['exponent_err']:.2f}, "
        f"a_sigma = {f['sigma']['exponent']:.2f} +- {f['sigma']['exponent_err']:.2f} (expected -0.5)"
    )
    S = res["long_run"]["strain"]
    for r in res["sampling"]:
        L.append(
            f"{'sampling':9s} {r['interval']:10.3g} {S:8.4g} {r['cpu_s']:8.2f}  "
            f"{100 * r['p_rel_err']:16.2f}%  {100 * r['sigma_rel_err']:16.2f}%  stat. error; "
            f"tau_p {r['tau_p']:.3g}, tau_sigma {r['tau_sigma']:.3g} (strain)"
        )
    for r in res["discard"]["rows"]:
        L.append(
            f"{'discard':9s} {r['discard']:10.2f} {S:8.4g} {r['cpu_s']:8.2f}  {_bias_cols(r)}  "
            "bias vs last half"
        )
    t = res["discard"]["first_20_vs_rest"]
    if t:
        L.append(
            f"{'':9s} first 20 % vs rest: p {_pct(t['p_bias'], t['p_bias_err'])}, "
            f"sigma {_pct(t['sigma_bias'], t['sigma_bias_err'])}"
        )
    return L


def format_dt_fit(res: dict) -> list[str]:
    """The dt-bias fit per quantity: order (fitted or the scheme's), coefficient, chi^2."""
    L, fit = [], res["dt"].get("fit") or {}
    st = res.get("dt_study", {})
    for q in QUANTITIES:
        f = fit.get(q)
        if not f or not math.isfinite(f.get("c", math.nan)):
            continue
        if f["order_source"] == "fitted":
            k = f"k = {f['order']:.2f} +- {f['order_err']:.2f} (fitted)"
        else:
            k = f"k = {f['order']:.2f} (the scheme's measured order, {st.get('source', '?')})"
        state = "resolved" if f["resolved"] else "unresolved"
        L.append(
            f"{'':9s} dt bias of {q}: c dt^k, {k}, c = {f['c']:+.3g} +- {f['c_err']:.2g} "
            f"({state}), chi2 = {f['chi2']:.2g} for {f['dof']} dof"
        )
    return L


def _dt_size_lines(res: dict) -> list[str]:
    L = [_study_row(res, "dt", r, f"{r['dt']:10g}") for r in res["dt"]["rows"]]
    L += format_dt_fit(res)
    L += [_study_row(res, "N", r, f"{r.get('N', '?'):>10}") for r in res["size"]["rows"]]
    return L


def _study_row(res: dict, kind: str, r: dict, value: str) -> str:
    """One row of the time-step ("dt") or system-size ("N") study."""
    if "failed" in r:  # a failed dt run still says what it cost
        cost = f" {'':8s} {r['cpu_s']:8.2f} " if kind == "dt" else ""
        return f"{kind:9s} {value}{cost} failed: {r['failed']}"
    ref = f"dt={res['dt']['ref_dt']:g}" if kind == "dt" else f"N={res['size']['ref_N']}"
    return (
        f"{kind:9s} {value} {r['strain']:8.4g} {r['cpu_s']:8.2f}  {_bias_cols(r)}  "
        f"bias vs {ref}; {r['cpu_per_strain']:.3g} CPU s/strain"
    )


def format_table(res: dict) -> str:
    """The study as a plain-text table (rows: knob settings), the dt fit and the recommendation."""
    L = [
        f"accuracy at phi={res['phi']:g}, rate={res['rate']:g} (pair {res['pair_used']}); "
        f"spent {res['cpu_total_s']:.0f} of the budget of {res['budget_s']:g} CPU s",
        f"cost model: {res['cost_model']}",
        _HEAD,
    ]
    L += _length_lines(res) + _dt_size_lines(res)
    L.append(f"(* = bias larger than {SIGNIFICANT:g} combined standard errors)")
    L.append(format_recommendation(res["recommendation"]))
    return "\n".join(L)


def format_recommendation(r: dict) -> str:
    eps = r["target_err"]
    if "N" not in r:
        return f"recommendation for {eps:.1%} on p and sigma: none." + "".join(
            f"\n  note: {n}" for n in r["notes"]
        )
    s = (
        f"recommendation for {eps:.1%} on p and sigma: dt = {r['dt']:g}, N = {r['N']}, "
        f"strain = {r['strain']:.3g} ({r['steps']} steps), predicted {r['predicted_seconds']:.3g} s "
        "on this machine"
    )
    if not r["reached"]:
        s += f" (the dt bias is not within {SYS_SHARE:g} x target: see the notes)"
    if r.get("discard") is not None:
        s += f"; discard {r['discard']:g} suffices"
    if math.isfinite(r.get("sample_strain_max", float("nan"))):
        s += f"; sampling interval <= tau = {r['sample_strain_max']:.2g} strain loses nothing"
    return s + "".join(f"\n  note: {n}" for n in r["notes"])


# --- the figure ---------------------------------------------------------------------------------
def _curves(res: dict, q: str) -> list[tuple]:
    """(label, style, colour, rows, x key, y key, error key, point label) per knob."""
    ref_dt, ref_N = res["dt"]["ref_dt"], res["size"]["ref_N"]
    dt_rows = [r for r in res["dt"]["rows"] if "failed" not in r and r["dt"] != ref_dt]
    n_rows = [r for r in res["size"]["rows"] if "failed" not in r and r["N"] != ref_N]
    rel, bias = (f"{q}_rel_err", f"{q}_rel_err_err"), (f"{q}_bias", f"{q}_bias_err")
    return [
        ("run length: stat. error (x: CPU of the run)", "o-", "C0", res["length"]["rows"],
         "cpu_s", *rel, lambda r: f"{r['strain']:.2g}"),
        ("sampling interval: stat. error (x: CPU of the run)", "^:", "C1", res["sampling"],
         "cpu_s", *rel, lambda r: f"{r['interval']:.1g}"),
        ("discard fraction: transient bias (x: CPU discarded)", "s--", "C2",
         [r for r in res["discard"]["rows"] if r["discard"] > 0], "cpu_s", *bias,
         lambda r: f"{r['discard']:g}"),
        (f"dt: bias vs dt={ref_dt} (x: CPU per unit strain; dashed: fit)", "D-", "C3", dt_rows,
         "cpu_per_strain", *bias, lambda r: f"dt {r['dt']:g}"),
        (f"N: finite-size bias vs N={ref_N} (x: CPU per unit strain)", "v-", "C4", n_rows,
         "cpu_per_strain", *bias, lambda r: f"N {r['N']}"),
    ]  # fmt: skip


def _draw(ax, curve: tuple, q: str) -> None:
    label, style, color, rows, xk, yk, ek, lab = curve
    rows = [r for r in rows if r[xk] > 0]
    if not rows:
        return
    x = np.array([r[xk] for r in rows])
    shown = np.maximum(np.abs([r[yk] for r in rows]), 1e-5)
    e = np.array([r[ek] for r in rows])
    is_bias = "bias" in yk
    ax.errorbar(x, shown, yerr=np.minimum(e, 0.9 * shown), fmt=style, color=color, label=label,
                capsize=2, ms=5, mfc="white" if is_bias else color)  # fmt: skip
    if is_bias:  # filled markers: significant bias; open: not significant
        sig = [k for k, r in enumerate(rows) if r[f"{q}_significant"]]
        ax.plot(x[sig], shown[sig], style[0], color=color, ms=5)
    for k, (xi, yi, r) in enumerate(zip(x, shown, rows, strict=True)):
        if "sampling" in label and 0 < k < len(rows) - 1:
            continue  # one x for all intervals: label the ends only
        ax.annotate(lab(r), (xi, yi), textcoords="offset points", xytext=(4, 3), fontsize=7,
                    color=color)  # fmt: skip


def _draw_dt_fit(ax, res: dict, q: str) -> None:
    """The fitted c (dt^k - dt_ref^k) at the measured dts, dashed, on the dt curve's x."""
    f, ref = (res["dt"].get("fit") or {}).get(q), res["dt"]["ref_dt"]
    rows = [r for r in res["dt"]["rows"] if "failed" not in r and r["dt"] != ref]
    if not f or not rows or not math.isfinite(f["c"]):
        return
    x = [r["cpu_per_strain"] for r in rows]
    y = [max(abs(f["c"] * (r["dt"] ** f["order"] - ref ** f["order"])), 1e-5) for r in rows]
    ax.plot(x, y, "--", color="C3", lw=1)


def plot(res: dict, path: Path) -> Path:
    """Error against CPU seconds, one curve per knob, for p and for sigma (log axes)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(13, 5.5), sharey=True)
    for ax, q in zip(axes, QUANTITIES, strict=True):
        for c in _curves(res, q):
            _draw(ax, c, q)
        _draw_dt_fit(ax, res, q)
        ax.axhline(res["target_err"], color="k", lw=0.8, ls=":")
        ax.text(0.01, res["target_err"], " target error", transform=ax.get_yaxis_transform(),
                va="bottom", fontsize=8)  # fmt: skip
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("CPU seconds")
        ax.set_title(f"{q}: relative error left by each knob")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("relative error |bias| or statistical error")
    handles, labels = axes[1].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=8, loc="lower center", ncol=3, frameon=False)
    fig.suptitle(
        f"phi = {res['phi']:g}, rate = {res['rate']:g}, N = {res['N']} ({res['pair_used']}); "
        "open markers: bias not significant",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0.1, 1, 1))  # room for the legend below the panels
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def jsonable(o):
    """The result with non-finite floats as null, numpy scalars as Python, keys as strings."""
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        o = o.item()
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, dict):
        return {str(k): jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [jsonable(v) for v in o]
    return o


def publish(res: dict, out: Path, command: str = "", as_json: bool = False) -> str:
    """Write out/accuracy.png and out/accuracy.json; the text to print (table or JSON)."""
    out = Path(out)
    res = {**res, "plot": str(plot(res, out / "accuracy.png")), "command": command}
    atomic_write(out / "accuracy.json", json.dumps(jsonable(res), indent=1))
    if as_json:
        return json.dumps(jsonable(res))
    return format_table(res) + f"\nwrote {out / 'accuracy.json'} and {res['plot']}"
