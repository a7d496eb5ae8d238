"""The seed jackknife: how far a fit moves when its realisations are swapped (issue 39).

Where state points of the table have two or more seeds (independent realisations), the fit is
repeated on replicas of the table, one per seed s of those state points:

* **s alone**: each multi-seed state point keeps only its row of seed s (a state point without
  seed s keeps its lowest seed: it enters with one realisation, as every single-seed row does);
* **s left out**: each multi-seed state point loses its row of seed s (it keeps the others).

Every replica is the same fit (observable, form, window, orders, held parameters) under the same
row rules, with the finite-size cut and the realisation term of the full fit held (the term is a
property of the model, measured on the full table: a replica without multi-seed points could not
measure it), and covariance errors. A replica **fails** when it does not converge, is not
acceptable (:attr:`.scaling.result.FitResult.acceptable`), or its selection collapses (fewer
than :data:`COLLAPSE` of the full fit's selected state points). The record gives each replica,
the realisation systematic of each parameter, value +- the largest move of a replica that did
not fail (symmetric: the replicas' signs are those of a handful of draws, and another
realisation moves the fit as far either way; on the shipped N = 4096 table every replica of p
at 1e-4 moved phi_J up, while swapping phi 0.843's seeds for the independent data/xi chains
moved it down by as much), joined to the quoted interval by the report, with the replicas'
[min, max], the failures,
and whether every replica's phi_J and beta stay within MAX_Z of its own errors of the fit's
(the headline rule's test, :func:`.scaling.choices.headline`).

Measured on the shipped N = 4096 table (issue 39): the narrowest acceptable windows of the
README before this module broke when two phi came from another realisation; the jackknife sees
the same fragility from the campaign's own seeds.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd

from ..finite import finite as _num
from ..table.load import load_table
from ..table.row_rules import RowRules
from .fit import FitResult, fit_scaling
from .result import DERIVED

#: a replica whose selected state points fall below this fraction of the full fit's collapsed
COLLAPSE = 0.8
#: the parameters whose replicas the headline rule asks to stay inside the quoted interval
ROBUST_PARAMS = ("phi_J", "beta")
#: ... each within this many of the replica's own covariance errors of the full fit's value
MAX_Z = 2.0
QUOTED = ("phi_J", "q", "inv_znu", "omega_z", "beta", "y", "omega_nu")


def _points(df: pd.DataFrame) -> pd.Series:
    keys = [k for k in ("N", "phi", "rate") if k in df.columns]
    return df[keys].round({"phi": 9}).astype(str).agg("|".join, axis=1)


def replicas(table) -> list[tuple[str, pd.DataFrame]]:
    """The replica tables of the module doc, labelled "seed s alone" / "seed s left out"; none
    where no state point has two seeds (or the table has no seed column)."""
    df = load_table(table)
    if "seed" not in df.columns:
        return []
    key = _points(df)
    n = key.map(key.value_counts())
    multi = n >= 2
    seeds = sorted({int(s) for s in df.loc[multi, "seed"]})
    if not seeds:
        return []
    lowest = df[multi].assign(_k=key[multi]).groupby("_k")["seed"].min()
    has = {(k, int(s)) for k, s in zip(key[multi], df.loc[multi, "seed"], strict=True)}
    out = []
    for s in seeds:
        own = df["seed"].astype(int) == s
        fallback = key.map(lambda k, s=s: (k, s) not in has) & (
            df["seed"] == key.map(lowest).fillna(-1)
        )
        alone = ~multi | (multi & (own | fallback))
        out.append((f"seed {s} alone", df[alone].reset_index(drop=True)))
        out.append((f"seed {s} left out", df[~(multi & own)].reset_index(drop=True)))
    return out


def _state_points(fit: FitResult) -> int:
    if fit.data is None or not fit.selected.any():
        return 0
    d = fit.data
    return len({(round(float(p), 9), float(r)) for p, r in
                zip(d.phi[fit.selected], d.rate[fit.selected], strict=True)})  # fmt: skip


def held_rules(fit: FitResult, rows: RowRules | None = None) -> RowRules:
    """The row rules of ``fit`` (default RowRules()) with its realisation term and finite-size
    cut held, no twin fit: for refits of the same fit on other rows or constraints."""
    size = (fit.rows or {}).get("finite_size") or {}
    r = replace(RowRules() if rows is None else rows, twin=False)
    if fit.term is not None:
        r = replace(r, realisation=fit.term)
    if size.get("active") and size.get("A") is not None:
        r = replace(r, size=replace(r.size, A=size["A"], inv_z=size["inv_z"]))
    return r


def _replica_fit(fit: FitResult, table: pd.DataFrame, rows: RowRules) -> FitResult:
    spec = fit.spec
    return fit_scaling(
        table, fit.observable, fit.model, rate_max=fit.rate_max, x_max=fit.x_max,
        phi_min=fit.phi_min, phi_max=fit.phi_max, order=getattr(spec, "order", None)
        or getattr(spec, "order1", None), order2=getattr(spec, "order2", None),
        fixed={k: fit.value(k) for k in fit.fixed}, drop_invalid=fit.n_dropped > 0,
        rows=held_rules(fit, rows), f2_prior=getattr(spec, "prior_width", None),
    )  # fmt: skip


def _why(f: FitResult, full_points: int) -> str | None:
    if not f.converged:
        return f"no convergence ({f.message})"
    if _state_points(f) < COLLAPSE * full_points:
        return f"selection collapsed ({_state_points(f)} of {full_points} state points)"
    if not f.acceptable:
        return "not acceptable" + (f" (chi2/dof {f.chi2_dof:.2f}, p-value {f.chi2_pvalue:.1e})"
                                   if f.chi2_pvalue < 0.01 else "")  # fmt: skip
    return None


def jackknife(fit: FitResult, table, rows: RowRules | None = None) -> dict | None:
    """The seed jackknife of ``fit`` (module doc) on the table it was fitted to; None where the
    table has no state point with two seeds or the fit did not converge."""
    if not fit.converged or fit.spec is None:
        return None
    reps = replicas(table)
    if not reps:
        return None
    rows = RowRules() if rows is None else rows
    full_points = _state_points(fit)
    names = [n for n in QUOTED if n in fit.names + DERIVED and np.isfinite(fit.value(n))]
    out, good = [], []
    for label, t in reps:
        f = _replica_fit(fit, t, rows)
        why = _why(f, full_points)
        rec = {"replica": label, "converged": bool(f.converged), "acceptable": bool(f.acceptable),
               "n_points": int(f.n_points), "state_points": _state_points(f),
               "chi2_dof": _num(f.chi2_dof), "failed": why}  # fmt: skip
        rec.update({n: (_num(f.value(n)) if f.converged else None) for n in names})
        # the move against the replica's own error: a subset's value moves by less than its
        # error from the full fit's in a stable window (nested data: by sqrt(e_rep^2 - e_full^2))
        rec["z"] = {n: _num((f.value(n) - fit.value(n)) / f.error(n)) if f.converged and
                    f.error(n) > 0 else None for n in ROBUST_PARAMS if n in names}  # fmt: skip
        out.append(rec)
        if why is None:
            good.append(f)
    spread = {}
    for n in names:
        v0 = fit.value(n)
        vals = [f.value(n) for f in good if np.isfinite(f.value(n))]
        if np.isfinite(v0):  # symmetric: another realisation moves the fit either way
            m = float(max((abs(v - v0) for v in vals), default=0.0))
            spread[n] = {"lo": float(v0 - m), "hi": float(v0 + m), "n": len(vals),
                         "min": float(min(vals + [v0])), "max": float(max(vals + [v0]))}  # fmt: skip
    consistent = {}
    for n in ROBUST_PARAMS:
        if n in names:
            zs = [r["z"].get(n) for r in out if r["failed"] is None]  # a failure is counted apart
            consistent[n] = bool(all(z is not None and abs(z) <= MAX_Z for z in zs))
    n_failed = sum(r["failed"] is not None for r in out)
    return {"n_replicas": len(out), "n_failed": n_failed, "replicas": out, "spread": spread,
            "consistent": consistent, "max_z": MAX_Z, "collapse": COLLAPSE,
            "robust": bool(n_failed == 0 and all(consistent.values()))}  # fmt: skip


def with_jackknife(fit: FitResult, table, rows: RowRules | None = None) -> FitResult:
    """``fit`` with its ``jackknife`` record (:func:`jackknife`; None where there is none)."""
    return replace(fit, jackknife=jackknife(fit, table, rows))


def robust(fit) -> bool:
    """The headline rule's test (:func:`.scaling.choices.headline`): a fit (FitResult or its
    numbers.json record) without a jackknife (no state point has two seeds) passes, said so by
    the record; one with a jackknife passes when every replica converged, is acceptable, kept its
    selection and kept phi_J and beta within MAX_Z of its own errors; a corrections fit whose
    selection probe (:mod:`.scaling.stability`) found it multimodal never passes."""
    get = fit.get if isinstance(fit, dict) else (lambda k: getattr(fit, k, None))
    jk, probe = get("jackknife"), get("probe") or get("selection_probe")
    if probe and probe.get("multimodal"):  # two self-consistent selections (.stability)
        return False
    return jk is None or bool(jk["robust"])
