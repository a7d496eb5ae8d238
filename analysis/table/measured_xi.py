"""The measured correlation length: xi of the runs' velocity correlations, per state point.

``bagnoldwf table`` writes, for a run that accumulated its velocity correlations, ``xi`` (d_s, the
first negative minimum of C_x(x) = <u_y(x0, y) u_y(x0 + x, y)> of the non-affine velocities, at
x >= 1.5 d_s; Olsson and Teitel, PRL 99, 178001 (2007)), its interval ``xi_lo``/``xi_hi`` (the
16th and 84th percentiles of the resampled block groups), ``L_over_xi`` (Lx/xi) and ``xi_reason``
(why xi is NaN: the run file predates the correlations, or C_x has no negative minimum inside L/2,
i.e. xi > L/2 and L/xi < 2). This module

* pools a state point's seeds (:func:`state_points`): xi the mean over the seeds that measured
  it, its error the larger of the runs' own (half their 68 % intervals, in quadrature, over n)
  and the seeds' scatter (std / sqrt(n), n >= 2); a state point with a run whose curve has no
  minimum is capped (:data:`CAPPED_L_OVER_XI`: L/xi < 2);
* gives each row of a table the xi of the largest box measured at its (phi, rate)
  (:func:`largest_box`, :func:`attach`: the estimator is bent by the box before the stresses are;
  the shipped campaign's runs predate the correlations, a companion store measured xi at some of
  its state points), saying per row where its xi comes from (``xi_source``);
* fits xi = A rate^(-1/z) near phi_J (:func:`power_law`), to be set beside the scaling fit's
  1/(z nu) times nu;
* finds the phi below phi_J where xi no longer depends on the rate (:func:`plateaus`), the xi
  that should grow as |phi - phi_J|^(-nu);
* sets the N-pairs' differences beside the measured L/xi of the smaller box (:func:`pair_points`).

The finite-size rule (:class:`.table.finite_size.SizeRule`) reads the columns this module attaches.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..errors import AnalysisError
from ..finite import finite
from .finite_size import (
    CAPPED_L_OVER_XI,
    NO_MINIMUM,
    NU,
    XI_UNBENT,
    box_side,
    pairs,
    reasons,
    split_by_l_over_xi,
)
from .load import load_table

XI_COLUMNS = ("xi", "xi_lo", "xi_hi", "L_over_xi", "xi_reason")
#: a power law near phi_J uses the state points within this of phi_J (phi is 0.001 apart on the
#: shipped grids: the nearest one or two) whose L/xi >= POWER_MIN_L_OVER_XI (xi not bent by the box)
POWER_HALF_WIDTH = 6e-4
POWER_MIN_L_OVER_XI = XI_UNBENT
#: xi is rate-independent at a phi when its two lowest rates' xi agree within this many
#: combined errors
PLATEAU_SIGMA = 2.0
#: ... at phi at least this far below phi_J: nearer, a box caps xi first (at phi = 0.843 the
#: N = 4096 xi stops growing below 3.16e-5 while N = 16384's is 40 % larger), which is no plateau
PLATEAU_MIN_DPHI = 2e-3
_KEY = ["N", "phi", "rate"]


def has_xi(df: pd.DataFrame) -> bool:
    """Whether a table carries the correlations' columns with at least one measured xi or cap."""
    if "xi" not in df.columns:
        return False
    return bool(np.isfinite(pd.to_numeric(df["xi"], errors="coerce")).any()
                or reasons(df).str.startswith(NO_MINIMUM).any())  # fmt: skip


def _rounded(df: pd.DataFrame) -> pd.DataFrame:
    return df.assign(_phi=df["phi"].round(9), _lr=np.log(df["rate"]).round(6))


def state_points(tables, source: str = "") -> pd.DataFrame:
    """One row per (N, phi, rate) with a measurement in any of ``tables`` (DataFrames): xi,
    xi_err (module doc), n_seeds (the runs that measured it), n_capped (those whose C_x had no
    minimum inside L/2), L, L_over_xi (L/xi of the mean; CAPPED_L_OVER_XI where any run was
    capped), capped, source."""
    frames = [t for t in tables if has_xi(t) and "N" in t.columns]
    cols = [*_KEY, "xi", "xi_err", "n_seeds", "n_capped", "L", "L_over_xi", "capped", "source"]
    if not frames:
        return pd.DataFrame(columns=cols)
    df = pd.concat([f[[c for c in (*_KEY, *XI_COLUMNS) if c in f.columns]] for f in frames],
                   ignore_index=True)  # fmt: skip
    for c in ("xi", "xi_lo", "xi_hi"):
        df[c] = pd.to_numeric(df.get(c, np.nan), errors="coerce")
    df["_capped"] = reasons(df).str.startswith(NO_MINIMUM)
    rows = []
    for _, g in _rounded(df).groupby(["N", "_phi", "_lr"]):
        ok = g[np.isfinite(g["xi"])]
        n, nc = len(ok), int(g["_capped"].sum())
        if n == 0 and nc == 0:
            continue
        N, phi, rate = float(g["N"].iloc[0]), float(g["phi"].iloc[0]), float(g["rate"].iloc[0])
        L = float(box_side(N, phi))
        xi = float(ok["xi"].mean()) if n else np.nan
        err = np.nan
        if n:
            half = ((ok["xi_hi"] - ok["xi_lo"]) / 2.0).to_numpy()
            own = float(np.sqrt(np.nansum(half**2)) / n) if np.isfinite(half).any() else np.nan
            spread = float(ok["xi"].std(ddof=1) / np.sqrt(n)) if n >= 2 else np.nan
            err = float(np.nanmax([own, spread])) if np.isfinite([own, spread]).any() else np.nan
        capped = nc > 0
        rows.append({"N": N, "phi": phi, "rate": rate, "xi": xi, "xi_err": err, "n_seeds": n,
                     "n_capped": nc, "L": L,
                     "L_over_xi": CAPPED_L_OVER_XI if capped else L / xi, "capped": capped,
                     "source": source})  # fmt: skip
    return pd.DataFrame(rows, columns=cols)


def largest_box(points: pd.DataFrame) -> pd.DataFrame:
    """One row per (phi, rate): the state point of the largest N that measured xi there. The
    first-minimum estimator is bent by the box before the stresses are (the mean non-affine
    velocity is removed, so C_x sums to zero over the period L): on the shipped runs at
    phi = 0.843, xi of N = 4096 is 30-40 % below N = 16384's at the same rate while p and sigma
    agree within 3 %, so a state point's xi is its largest box's."""
    if points.empty:
        return points.assign(_phi=[], _lr=[])
    rk = _rounded(points).sort_values("N")
    return rk.groupby(["_phi", "_lr"], as_index=False).last()


def attach(table: pd.DataFrame, sources=(), names=()) -> pd.DataFrame:
    """The table with every row's measured L/xi (module doc): xi of the largest box that measured
    it at the row's (phi, rate) (:func:`largest_box`: the row's own run, its seeds, or the
    ``sources``' runs; ``names`` label the sources), L of the row's own N; a largest box whose
    curve had no minimum inside L/2 gives L/xi = CAPPED_L_OVER_XI L_row / L_box. ``xi_source``
    says where each row's xi comes from ("" where none: the law judges the row). A table without
    an N column is returned unchanged."""
    df = table.copy()
    if "N" not in df.columns:
        return df
    names = list(names) + [f"table {i + 1}" for i in range(len(names), len(sources))]
    frames = [
        state_points([df], "this table"),
        *(state_points([load_table(t)], str(n)) for t, n in zip(sources, names, strict=True)),
    ]
    pts = pd.concat([f for f in frames if not f.empty] or [frames[0]], ignore_index=True)
    for c in ("xi", "xi_lo", "xi_hi", "L_over_xi"):
        df[c] = pd.to_numeric(df[c], errors="coerce") if c in df.columns else np.nan
    if "xi_reason" not in df.columns:
        df["xi_reason"] = "not measured"
    df["xi_reason"] = reasons(df)
    df["xi_source"] = ""
    df["xi_box_l_over_xi"] = np.nan
    if pts.empty:
        return df
    best = largest_box(pts).set_index(["_phi", "_lr"])
    rk = _rounded(df)
    for i in range(len(df)):
        k = (float(rk["_phi"].iloc[i]), float(rk["_lr"].iloc[i]))
        if k not in best.index:
            continue
        m, j = best.loc[k], df.index[i]
        L = float(box_side(df.loc[j, "N"], df.loc[j, "phi"]))
        df.loc[j, "xi_box_l_over_xi"] = m["L_over_xi"]  # the measuring box's own (bent?)
        if m["capped"]:
            vals = [np.nan, np.nan, np.nan, CAPPED_L_OVER_XI * L / m["L"]]
            why = f"{NO_MINIMUM} inside L/2 at N = {m['N']:g} (xi > {m['L'] / 2:.3g} d_s)"
        else:
            vals = [m["xi"], m["xi"] - m["xi_err"], m["xi"] + m["xi_err"], L / m["xi"]]
            why = ""
        df.loc[j, ["xi", "xi_lo", "xi_hi", "L_over_xi"]] = vals
        df.loc[j, "xi_reason"] = why
        n = int(m["n_seeds"] + m["n_capped"])
        df.loc[j, "xi_source"] = f"{m['source']}: N = {m['N']:g} at this (phi, rate), {n} run(s)"
    return df


def power_law(points: pd.DataFrame, phi_J: float, *, half_width: float = POWER_HALF_WIDTH,
              min_l_over_xi: float = POWER_MIN_L_OVER_XI) -> dict:  # fmt: skip
    """xi = A rate^(-1/z) by weighted least squares of log xi on log rate, in one box size: the
    largest N whose measured, uncapped state points with |phi - phi_J| <= half_width and
    L/xi >= min_l_over_xi reach 3 rates spanning a decade (boxes are never mixed: a smaller box's
    xi is bent lower). 1/z and A with covariance errors scaled by sqrt(chi2/dof) where that
    exceeds 1, the points used; ``determined`` False with the reason where no N allows it."""
    p = points[np.isfinite(points["xi"]) & ~points["capped"].astype(bool)]
    p = p[(np.abs(p["phi"] - phi_J) <= half_width + 1e-12) & (p["L_over_xi"] >= min_l_over_xi)]
    base = {"phi_J": float(phi_J), "half_width": half_width, "min_l_over_xi": min_l_over_xi}
    tried = []
    for N in sorted(set(p["N"]), reverse=True):
        q = p[p["N"] == N]
        rates = np.unique(q["rate"])
        if len(rates) >= 3 and rates.max() / rates.min() >= 10:
            return {**base, **_power_fit(q), "N": float(N), "tried": tried}
        tried.append(f"N = {N:g}: {len(rates)} rate(s)"
                     + (f" from {rates.min():.3g} to {rates.max():.3g}" if len(rates) else ""))  # fmt: skip
    why = (f"no box size has measured, uncapped xi (L/xi >= {min_l_over_xi:g}) within "
           f"{half_width:g} of phi_J = {phi_J:.5g} at 3 rates spanning a decade"
           + (f" ({'; '.join(tried)})" if tried else ""))  # fmt: skip
    return {**base, "determined": False, "reason": why, "tried": tried}


def _power_fit(p: pd.DataFrame) -> dict:
    x, y = np.log(p["rate"].to_numpy(float)), np.log(p["xi"].to_numpy(float))
    e = (p["xi_err"] / p["xi"]).to_numpy(float)
    e = np.where(np.isfinite(e) & (e > 0), e, np.nanmedian(e[e > 0]) if np.any(e > 0) else 0.05)
    X = np.column_stack([np.ones_like(x), x])
    W = 1.0 / e**2
    cov = np.linalg.inv(X.T @ (X * W[:, None]))
    b = cov @ (X.T @ (W * y))
    chi2 = float(np.sum(W * (y - X @ b) ** 2))
    dof = len(y) - 2
    scale = max(1.0, chi2 / dof) if dof > 0 else 1.0
    cov = cov * scale
    return {"determined": True, "inv_z": float(-b[1]), "inv_z_err": float(np.sqrt(cov[1, 1])),
            "A": float(np.exp(b[0])), "lnA_err": float(np.sqrt(cov[0, 0])), "chi2": chi2,
            "dof": int(dof), "errors_scaled_by": float(np.sqrt(scale)), "n": int(len(p)),
            "phi": sorted({float(v) for v in p["phi"]}),
            "rates": sorted(float(r) for r in p["rate"])}  # fmt: skip


def plateaus(points: pd.DataFrame, phi_J: float, sigma: float = PLATEAU_SIGMA) -> list[dict]:
    """For each (N, phi < phi_J) with measured xi at two or more rates: xi at its lowest rate,
    and whether it is rate-independent there (the two lowest rates' xi within ``sigma`` combined
    errors, neither capped nor bent by its box, L/xi >= XI_UNBENT: a box's cap is no plateau), for
    phi_J - phi >= PLATEAU_MIN_DPHI: the points of xi against |phi - phi_J|."""
    out = []
    below = points[points["phi"] <= phi_J - PLATEAU_MIN_DPHI]
    for (N, phi), g in below.groupby(["N", "phi"]):
        g = g.sort_values("rate")
        if len(g) < 2:
            continue
        a, b = g.iloc[0], g.iloc[1]
        comb = float(np.hypot(a["xi_err"], b["xi_err"]))
        unbent = bool(a["L_over_xi"] >= XI_UNBENT and b["L_over_xi"] >= XI_UNBENT)
        flat = bool(not a["capped"] and not b["capped"] and np.isfinite(comb) and comb > 0
                    and unbent and abs(a["xi"] - b["xi"]) <= sigma * comb)  # fmt: skip
        z = float((b["xi"] - a["xi"]) / comb) if np.isfinite(comb) and comb > 0 else None
        out.append({"N": float(N), "phi": float(phi), "dphi": float(phi_J - phi),
                    "rate": float(a["rate"]), "xi": float(a["xi"]), "xi_err": float(a["xi_err"]),
                    "next_rate": float(b["rate"]), "next_xi": float(b["xi"]), "z": z,
                    "rate_independent": flat, "capped": bool(a["capped"]),
                    "bent": not unbent})  # fmt: skip
    return out


def pair_points(table: pd.DataFrame, points: pd.DataFrame, observable: str) -> list[dict]:
    """The N-pairs of ``table`` (:func:`.table.finite_size.pairs`) at a (phi, rate) with a measured
    xi in ``points`` (that of its largest box, :func:`largest_box`): D = O_small/O_large - 1, its
    error, z, and L_small/xi (CAPPED_L_OVER_XI L_small/L_box and ``capped`` where that box's curve
    had no minimum)."""
    pr = pairs(table, observable)
    if not len(pr) or points.empty:
        return []
    best = largest_box(points).set_index(["_phi", "_lr"])
    out = []
    for _, r in pr.iterrows():
        k = (round(float(r["phi"]), 9), round(float(np.log(r["rate"])), 6))
        if k not in best.index:
            continue
        m = best.loc[k]
        lx = (CAPPED_L_OVER_XI * r["L_small"] / m["L"]) if m["capped"] else r["L_small"] / m["xi"]
        out.append({"phi": float(r["phi"]), "rate": float(r["rate"]), "N_small": float(r["N_small"]),
                    "N_large": float(r["N_large"]), "D": float(r["D"]), "D_err": float(r["D_err"]),
                    "z": float(r["z"]), "l_over_xi": float(lx), "xi_N": float(m["N"]),
                    "capped": bool(m["capped"])})  # fmt: skip
    return out


def study(tables, names=(), pair_tables=(), *, phi_J: float, inv_z_fit: float | None,
          inv_z_fit_source: str = "") -> dict:  # fmt: skip
    """What the measured xi says (module doc), as a record: the state points of ``tables``
    (loaded; ``names`` label them), the power law near phi_J beside the fit's 1/z (1/z nu times
    nu: ``nu_implied`` is the nu that would make the two agree), the plateaus, and the N-pairs of
    each of ``pair_tables`` (each a union of the tables of one campaign) against the measured
    L/xi of the smaller box, for p and sigma."""
    frames = [load_table(t) for t in tables]
    if not any(has_xi(f) for f in frames):
        raise AnalysisError("no measured xi: no table given has an xi column with a value (the "
                            "runs of bagnoldwf >= issue 42 accumulate it; --xi names such a table)")  # fmt: skip
    names = list(names) + [f"table {i + 1}" for i in range(len(names), len(frames))]
    pts = pd.concat([state_points([f], n) for f, n in zip(frames, names, strict=True)],
                    ignore_index=True)  # fmt: skip
    pooled = state_points(frames)
    law = power_law(pooled, phi_J)
    if law["determined"] and inv_z_fit:
        law["inv_z_fit"], law["inv_z_fit_source"] = float(inv_z_fit), inv_z_fit_source
        law["nu_implied"] = float(law["inv_z"] / (inv_z_fit / NU))
    pair_frames = [load_table(t) for t in pair_tables]  # each validated once, for both observables
    prs = {o: [q for t in pair_frames for q in pair_points(t, pooled, o)] for o in ("p", "sigma")}
    # where the pairs stop agreeing, on the measured L/xi (finite_size's split of the pairs)
    onset = {o: split_by_l_over_xi([q["l_over_xi"] for q in v], [q["z"] for q in v],
                                   [q["rate"] for q in v]) for o, v in prs.items()}  # fmt: skip
    return {"n_state_points": int(len(pooled)), "n_capped": int(pooled["capped"].sum()),
            "sources": names, "points": _records(pts), "power_law": law,
            "plateaus": _records(pd.DataFrame(plateaus(pooled, phi_J))), "pairs_onset": onset,
            "plateau_min_dphi": PLATEAU_MIN_DPHI, "pairs": prs, "phi_J": float(phi_J)}  # fmt: skip


def _records(df: pd.DataFrame) -> list[dict]:
    """Rows as JSON-able records: a NaN or infinite float is None (:func:`.finite.finite`)."""
    return [{k: (finite(v) if isinstance(v, float) else v.item() if isinstance(v, np.generic) else v)
             for k, v in r.items()} for r in df.to_dict("records")]  # fmt: skip
