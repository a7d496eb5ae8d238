"""The campaign part of ``bagnold-analysis report`` (issue 31): what a finite-size-safe campaign's
REPORT.md says beyond the fits of its own table.

With ``--compare`` (other campaigns' tables, e.g. the N = 1024 one beside the N = 4096 one),
``--fss`` (companion tables at other N) and ``--facts`` (a JSON file of what the analysis cannot
compute), :func:`campaign_numbers` gives:

* ``realisations``: the realisation scatter (:mod:`.table.realisations`) measured per (N, rate) on the
  union of every table given, each realisation counted once (rows of equal (N, phi, rate, seed)
  in two tables are the same realisation, the first table's row is kept); every (N, rate) of the
  tables without a state point of two seeds is listed as unmeasured;
* ``finite_size``: :func:`.table.finite_size.study` on the union of every table (rows with unconverged
  errors left out): A of xi with its interval and source, the onset of N-dependence, which
  (N, rate) the rule calls safe, and the N-pairs drawn in :data:`SIZE_FIGURE` (O_N / O_ref
  against L/xi of the smaller box; ref: the main table's most common N);
* ``compare``: the leading fits of each compared table on its finite-size-safe rows, in the same
  windows and with the same bootstrap, and the narrowest acceptable window of each beside the
  main table's (what changed: rows kept, rates reached, parameters in combined errors);
* ``facts``: the facts file, validated against :data:`FACTS` (a flat JSON object), or "not
  given" for each fact.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from .. import paper
from ..errors import AnalysisError
from ..scaling.choices import headline
from ..table.finite_size import N_LADDER, SizeRule, study
from ..table.load import load_table
from ..table.realisations import RULE, measure
from ..table.row_rules import RowRules

SIZE_FIGURE = "fig22_size_ratio.png"  #: O_N / O_ref against L/xi (not a figure of the paper)
#: the facts file's keys, in the order the report gives them: key -> (label, unit or "")
FACTS = {
    "campaign_cpu_hours": ("CPU of the campaign, all runs", "CPU-hours"),
    "campaign_wall_hours": ("wall time of the campaign", "hours"),
    "budget_cpu_hours": ("CPU budget", "CPU-hours"),
    "n_runs": ("runs in the store", ""),
    "grid_runs": ("runs of the uniform grid", ""),
    "grid_cpu_hours": ("CPU of the uniform grid", "CPU-hours"),
    "loop_runs": ("runs the closed loop placed", ""),
    "loop_cpu_hours": ("CPU of the closed loop", "CPU-hours"),
    "loop_steps": ("steps of the closed loop", ""),
    "loop_rate_floor": ("the closed loop's rate floor", "1/tau_e"),
    "uniform_equivalent_runs": ("runs a uniform grid to the same floor would need", ""),
    "uniform_equivalent_cpu_hours": ("CPU of that uniform grid (cost model)", "CPU-hours"),
    "loop_vs_uniform": ("the closed loop against the uniform grid", ""),
    "paper_campaign_cpu_years": ("the paper's campaign, priced (--pretend)", "CPU-years"),
    "paper_campaign_makespan_days": ("its makespan", "days"),
    "paper_campaign_cores": ("on this many cores", ""),
    "paper_campaign_command": ("the pricing command", ""),
    "cost_model": ("the cost model used", ""),
    "notes": ("notes", ""),
    "source": ("written by", ""),
}
_SCALAR = (str, int, float, bool, type(None))


def load_facts(path) -> dict:
    """The facts file: a flat JSON object whose values are numbers, strings, booleans or null;
    its keys are :data:`FACTS`'s (others are kept and listed as such). Refused, by name, if it
    is not."""
    try:
        d = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise AnalysisError(f"--facts {path}: cannot read a JSON object: {exc}") from None
    if not isinstance(d, dict):
        raise AnalysisError(f"--facts {path}: a flat JSON object is needed, got {type(d).__name__}")
    bad = [k for k, v in d.items() if not isinstance(v, _SCALAR)]
    if bad:
        raise AnalysisError(f"--facts {path}: values must be numbers, strings, booleans or null "
                            f"(a flat object); not so for {', '.join(bad)}")  # fmt: skip
    return d


def facts_numbers(path, arg=None) -> dict:
    """Each fact of :data:`FACTS` (None: not given), the file's other keys, and its source."""
    if path is None:
        return {"file": None, "given": {}, "unknown": {}}
    d = load_facts(path)
    return {"file": arg or str(path), "given": {k: d[k] for k in FACTS if k in d},
            "unknown": {k: v for k, v in d.items() if k not in FACTS}}  # fmt: skip


def union(tables: list[pd.DataFrame]) -> pd.DataFrame:
    """The rows of every table, each realisation once: a row of equal (N, phi, rate, seed) as an
    earlier table's is the same realisation (another run of it) and is dropped."""
    frames = [load_table(t) for t in tables]
    df = pd.concat(frames, ignore_index=True)
    keys = [k for k in ("N", "phi", "rate", "seed") if k in df.columns]
    if "seed" not in keys:
        return df
    rk = df.assign(_phi=df["phi"].round(9), _rate=np.log(df["rate"]).round(6))
    return df[~rk.duplicated(["N", "_phi", "_rate", "seed"] if "N" in df else ["_phi", "_rate",
                                                                              "seed"])]  # fmt: skip


def realisation_numbers(df: pd.DataFrame) -> dict:
    """The realisation scatter per (N, rate) of the union ``df`` (module doc)."""
    rows = RowRules()
    df, _ = rows.converged(df, np.ones(len(df), bool))
    out = {"rule": RULE, "per_observable": {}}
    for obs in ("p", "sigma"):
        term = measure(df, obs)
        cells = [c.to_dict() for c in term.cells]
        have = {(c["N"], round(np.log(c["rate"]), 6)) for c in cells}
        missing: dict = {}
        for (n, r), _g in df.groupby(["N", "rate"]):
            if (float(n), round(np.log(r), 6)) not in have:
                missing.setdefault(float(n), []).append(float(r))
        out["per_observable"][obs] = {
            "cells": cells,
            "unmeasured": [{"N": n, "rates": sorted(rs, reverse=True)} for n, rs in
                           sorted(missing.items())],
        }  # fmt: skip
    seeds = df.groupby(["N", "phi", "rate"])["seed"].nunique() if "seed" in df else pd.Series()
    out["n_state_points_two_seeds"] = int((seeds >= 2).sum()) if len(seeds) else 0
    return out


def size_numbers(df: pd.DataFrame, inv_z: float, how: str, ref_N: float) -> dict:
    """:func:`.table.finite_size.study` of the union (unconverged rows left out), the safe (N, rate)
    at the table's N and the next size up, and the ratios of the figure."""
    rows = RowRules()
    df, _ = rows.converged(df, np.ones(len(df), bool))
    phi = float(paper.PHI_J) if not len(df) else None
    res = study(df, inv_z, phi=phi)
    Ns = sorted({float(n) for n in df["N"]}) if "N" in df else []
    keep = set(Ns) | {min((n for n in N_LADDER if n > max(Ns)), default=max(Ns))} if Ns else set()
    res["safe"] = [s for s in res["safe"] if s["N"] in keep]
    res["safe_rate"] = {k: v for k, v in res["safe_rate"].items() if float(k) in keep}
    res.update(inv_z_source=how, ref_N=float(ref_N), table_N=Ns, n_rows=int(len(df)))
    for o, d in res["observables"].items():
        d["pairs"] = [_clean(p) for p in d["pairs"]]
        d["n_pairs_with_ref"] = sum(ref_N in (p["N_small"], p["N_large"]) for p in d["pairs"])
        res["observables"][o] = d
    return res


def _clean(d: dict) -> dict:
    return {k: (float(v) if isinstance(v, (int, float, np.floating, np.integer)) else v)
            for k, v in d.items()}  # fmt: skip


def ref_size(table: pd.DataFrame) -> float:
    """The main table's most common N (the reference of the size ratios)."""
    if "N" not in table.columns or not len(table):
        return float("nan")
    return float(table["N"].mode().iloc[0])


# ----------------------------------------------------------------------------- side by side

SIDE_PARAMS = ("phi_J", "q", "inv_znu", "beta", "y")


def lowest_safe_rate(table: pd.DataFrame, records: list[dict]) -> float | None:
    """The lowest rate of the table that the finite-size rule of its broadest fit keeps
    (unconverged rows aside); None where no fit applied the rule."""
    rec = next((r["left_out"]["finite_size"] for r in records
                if r.get("left_out") and r["left_out"]["finite_size"].get("A")), None)  # fmt: skip
    if rec is None or not rec.get("active") or "N" not in table.columns:
        return None
    keep = SizeRule(c=rec["c"]).mask(table, rec["A"], rec["inv_z"])
    return float(table["rate"][keep].min()) if keep.any() else None


def side_by_side(main: dict, other: dict) -> dict:
    """For p and sigma: the narrowest acceptable window of each table, and for each parameter
    the difference in combined statistical errors and whether the systematic intervals meet."""
    out = {}
    for obs in ("p", "sigma"):
        a, b = headline(main["leading"], obs), headline(other["leading"], obs)
        row = {"main": _brief(a), "other": _brief(b), "diff": {}}
        if a is not None and b is not None:
            for n in SIDE_PARAMS:
                x, y = a[n], b[n]
                if x["value"] is None or y["value"] is None or not (x["err"] and y["err"]):
                    continue
                sx, sy = x.get("systematic"), y.get("systematic")
                meet = None
                if sx and sy:  # the two systematic intervals overlap
                    meet = bool(sx["hi"] >= sy["lo"] and sy["hi"] >= sx["lo"])
                out_z = abs(x["value"] - y["value"]) / float(np.hypot(x["err"], y["err"]))
                row["diff"][n] = {"delta": x["value"] - y["value"], "z": float(out_z),
                                  "bands_meet": meet}  # fmt: skip
        out[obs] = row
    return out


def _brief(r: dict | None) -> dict | None:
    if r is None:
        return None
    keep = ("rate_max", "n_points", "chi2_dof", "realisation_term", "left_out")
    return {**{k: r[k] for k in keep}, **{n: r[n] for n in SIDE_PARAMS}}
