"""Which figure comes from which fit: :func:`make_all` draws every figure of a table from the
fits it is given, and writes beside the PNGs ``figures.json``, naming for each figure the fit it
drew (observable, model, rate_max, x_max, phi_J), so that a reader of two sets of figures, the
report's and ``bagnold-analysis figures``', can see that they drew the same windows and mark the
same phi_J. The fits themselves are chosen in :mod:`.scaling.choices`."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

from ..files import write_text_atomic
from ..finite import finite as _num
from ..scaling.result import FitResult
from .common import SHIPPED_FIGURES, FigureSkipped, Marked
from .rheology import fig_collapse, fig_law, fig_mu, fig_rate_dependence, fig_raw, fig_sampling
from .scans import fig_scan

CATALOGUE = "figures.json"
#: the figures that mark the one phi_J (the others: Fig. 5 its own fits, the scans every window,
#: the laws their own fits)
MARKING = ("fig01_state_points.png", "fig02_raw_p_sigma.png", "fig03_bagnold.png",
           "fig08_O_over_rate_q.png", "fig13_mu_vs_phi.png")  # fmt: skip
LAWS = {"fig14_mu_vs_rate.png": "friction_rate", "fig15_dilatancy.png": "dilatancy",
        "fig16_friction_phi.png": "friction_phi"}  # fmt: skip


def fit_entry(f: FitResult) -> dict:
    """What ``figures.json`` says of one fit: enough to find it again."""
    return {"observable": f.observable, "model": f.model, "rate_max": _num(f.rate_max),
            "x_max": _num(f.x_max), "phi_J": _num(f.value("phi_J")),
            "acceptable": bool(f.acceptable)}  # fmt: skip


def catalogue(names: list[str], leading: dict, marked: FitResult | None, scan,
              hardcore: dict | None, laws_phi_J: float | None = None) -> dict:  # fmt: skip
    """``figures.json``: for each figure drawn, the fit(s) it drew or marks (:func:`fit_entry`);
    for the laws' figures the law and the phi_J the laws used (``laws_phi_J``), for the scans'
    the windows they drew."""
    figs: dict[str, dict] = {}
    for name in names:
        if name in MARKING:
            figs[name] = {"marks": fit_entry(marked) if marked is not None else None}
        elif name == "fig05_collapse_leading.png":
            figs[name] = {"fits": [fit_entry(f) for f in leading.values() if f is not None]}
        elif name in LAWS and hardcore:
            law = hardcore[LAWS[name]]
            figs[name] = {"law": LAWS[name], "phi_J_scaling": _num(laws_phi_J),
                          "n_points": int(law.n_points)}  # fmt: skip
        elif scan is not None and "_scan_" in name:
            model = "corrections" if "corrections" in name else "leading"
            fits = [f for f in scan.fits if f.model == model]
            figs[name] = {"scan": model, "n_fits": len(fits),
                          "observables": sorted({f.observable for f in fits}),
                          "rate_max": sorted({_num(f.rate_max) for f in fits
                                              if f.rate_max is not None}, reverse=True),
                          "x_max": sorted({_num(f.x_max) for f in fits if f.x_max is not None})}  # fmt: skip
    return {"marked": fit_entry(marked) if marked is not None else None, "figures": figs}


def _scan_figures(out, scan, bootstrap_fits) -> list:
    """(file, label, draw) of every scan figure of the forms the scan fitted."""
    names = {"leading": ("04_06", "07", None), "corrections": ("09_10", "11", "12")}
    jobs = []
    for m in ("leading", "corrections"):
        if m not in {f.model for f in scan.fits}:
            continue
        for n, which in zip(names[m], ("params", "exponents", "omega"), strict=True):
            if n is not None:
                name = f"fig{n}_scan_{m}{'' if which == 'params' else '_' + which}.png"
                jobs.append((name, lambda n=name, m=m, w=which: fig_scan(
                    scan, m, out / n, w, bootstrap_fits)))  # fmt: skip
    return jobs


def make_all(table, out: str | os.PathLike, *, leading: dict, marked: FitResult | None, scan,
             hardcore: dict | None, laws_phi_J: float | None = None, bootstrap_fits=(),
             collapse_selection: str | None = None, skipped: dict | None = None,
             also: dict | None = None) -> list[Path]:  # fmt: skip
    """Write every figure that has something to show into ``out``, and beside them
    ``figures.json`` (:func:`catalogue`: which fit each figure drew); returns the figures' paths.

    ``leading`` are the collapse's fits (Fig. 5), ``marked`` the fit whose phi_J every figure
    marks (both chosen by :mod:`.scaling.choices`, never here), ``laws_phi_J`` the phi_J the
    hard-core laws used (:func:`.scaling.choices.scaling_phi_J`), ``bootstrap_fits`` the report's
    bootstrapped fits whose intervals the scan figures draw. A figure that cannot be drawn goes
    into ``skipped`` (file name -> why); without ``skipped`` one line on stderr says which and
    why (``also``: more figures the caller could not even start, name -> why), and where the
    shipped campaign's figures are."""
    out = Path(out)
    mk = Marked.of(marked)
    jobs = [
        ("fig01_state_points.png", lambda: fig_sampling(table, out / "fig01_state_points.png", mk)),
        ("fig02_raw_p_sigma.png", lambda: fig_raw(table, out / "fig02_raw_p_sigma.png", mk)),
        ("fig03_bagnold.png", lambda: fig_raw(table, out / "fig03_bagnold.png", mk, True)),
        ("fig05_collapse_leading.png", lambda: fig_collapse(
            leading, table, out / "fig05_collapse_leading.png", collapse_selection)),
        ("fig08_O_over_rate_q.png", lambda: fig_rate_dependence(
            table, out / "fig08_O_over_rate_q.png", mk)),
        ("fig13_mu_vs_phi.png", lambda: fig_mu(table, out / "fig13_mu_vs_phi.png", mk)),
    ]  # fmt: skip
    if scan is not None:
        jobs += _scan_figures(out, scan, bootstrap_fits)
    for law, name in (("friction_rate", "fig14_mu_vs_rate.png"), ("dilatancy",
                      "fig15_dilatancy.png"), ("friction_phi", "fig16_friction_phi.png")):  # fmt: skip
        if hardcore:
            jobs.append((name, lambda law=law, name=name: fig_law(hardcore[law], out / name)))
    paths, why = [], {}
    for name, draw in jobs:
        try:
            paths.append(draw())
        except FigureSkipped as exc:
            why[name] = str(exc)
    why.update(also or {})
    record = catalogue([p.name for p in paths], leading, marked if mk is not None else None, scan,
                       hardcore, laws_phi_J)  # fmt: skip
    write_text_atomic(out / CATALOGUE, json.dumps(record, indent=1, allow_nan=False) + "\n")
    if skipped is not None:
        skipped.update(why)
    elif why:
        print(not_drawn_text(why, len(jobs) + len(also or {})), file=sys.stderr)
    return paths


_BY_RULE = "by the rule: "


def not_drawn_text(why: dict[str, str], n_figures: int) -> str:
    """What ``figures`` says of the figures it did not draw: one line per reason (the figures
    that share it together), a rule that several reasons quote stated once below them, and where
    the shipped figures are."""
    groups: dict[str, list[str]] = {}
    rules: list[str] = []
    for name, w in why.items():
        if _BY_RULE in w:  # "... by the rule: <the rule>" -> "... by the rule below"
            head, rule = w.split(_BY_RULE, 1)
            w = head + "by the rule below"
            if rule not in rules:
                rules.append(rule)
        groups.setdefault(w, []).append(name.split("_")[0])
    lines = [f"{len(why)} of {n_figures} figures not drawn, having nothing to show:"]
    lines += [f"  {', '.join(names)}: {w}" for w, names in groups.items()]
    lines += [f"  the rule: {r}" for r in rules]
    lines.append(f"  the shipped campaign's figures, whose fits converge: {SHIPPED_FIGURES}*.png")
    return "\n".join(lines)
