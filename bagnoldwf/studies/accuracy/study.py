"""What accuracy costs at one state point: the pure arithmetic of ``bagnoldwf accuracy``.

No LAMMPS, no plotting, no text: sample series and run rows in, numbers out. The runs are driven by
``accuracy_run``, the table and the figure come from ``accuracy_report``. Every error bar is
``stats.estimate`` (integrated autocorrelation time, Sokal's window), the same a run reports.

For each knob the error it leaves on p and sigma (Eq. 9, elastic parts):

- **run length**: one run analysed as if stopped at 1/16, ..., 1 of its strain (first DISCARD of
  each prefix discarded). The statistical error should fall like strain^(-1/2); the exponent is
  fitted with the uncertainty of each error bar, sqrt((2W + 1)/(2n)) (Madras-Sokal, window W).
- **sampling interval**: the same run subsampled every k-th sample: error bar and tau_int.
- **discard fraction** f: the transient bias left by the random start, mean over [f, 1] minus
  the mean over the last half.
- **time step**: runs at several dt; the bias against the smallest, fitted as c (dt^k - dt_ref^k)
  with the order k fitted when the biases resolve it, else the scheme's measured first order
  (the shipped time-step study, ``data/dt_study.json``; reference.step_lammps explains why).
- **system size**: finite-size bias against the largest N measured.

A bias counts as resolved when it exceeds SIGNIFICANT combined standard errors; its bound is
|bias| + SIGNIFICANT x error. Recommendation (:func:`recommend`): the cheapest (dt, N, strain)
with statistical error <= STAT_SHARE eps and each systematic part <= SYS_SHARE eps
(0.7^2 + 2 x 0.5^2 = 0.99 <= 1). An unresolved bias never pushes the choice toward the expensive
end: for dt the shipped study stands in for it, for N the requested N does.
"""

from __future__ import annotations

import json
import math
from importlib import resources

import numpy as np

from ... import samples, stats

DTS = (0.2, 0.1, 0.05, 0.025)
SIZES = (256, 1024, 4096, 16384)
LENGTH_FRACTIONS = (1 / 16, 1 / 8, 1 / 4, 1 / 2, 1.0)
DISCARDS = (0.0, 0.05, 0.1, 0.2, 0.3, 0.4)
SHARES = {"length": 0.35, "dt": 0.25, "N": 0.40}  #: of the budget left after any calibration
#: a bias counts as resolved when |bias| > SIGNIFICANT x its combined standard error (~95 %)
SIGNIFICANT = 2.0
STAT_SHARE, SYS_SHARE = 0.7, 0.5
DISCARD = 0.2  #: the protocol's discarded fraction (MODEL.md), used for every run here
MIN_WINDOW = stats.MIN_SAMPLES  #: fewest samples stats.estimate accepts
#: orders k tried in the dt-bias fit; a best k on the edge of the grid is not a measurement
ORDER_GRID = np.round(np.arange(0.25, 4.0001, 0.01), 2)
QUANTITIES = ("p", "sigma")


# --- sample series ------------------------------------------------------------------------------
def window(cols: dict, lo: float, hi: float, every: int = 1) -> dict[str, np.ndarray]:
    """p and sigma samples (Eq. 9, elastic) in the fraction [lo, hi] of the run's strain span,
    every ``every``-th sample."""
    s = np.asarray(cols["strain"])
    s0, span = s[0], s[-1] - s[0]
    # the lower edge as samples.steady draws it (the same arithmetic, no tolerance), so that a
    # window after the discard holds exactly the samples of the run's own summary
    m = (s >= s0 + lo * span) & (s <= s0 + hi * span + 1e-12)
    return {
        "p": samples.pressure(cols)[m][::every],
        "sigma": samples.shear_stress(cols)[m][::every],
    }


def error_bar(x: np.ndarray) -> dict:
    """stats.estimate of a series, with the relative uncertainty of its error bar: the variance of
    tau_int is 2 (2W + 1) tau^2 / n (Madras and Sokal 1988), err ~ sqrt(tau)."""
    e = stats.estimate(x)
    return {
        "mean": e.mean,
        "err": e.err,
        "err_rel_err": math.sqrt((2 * max(e.window, 1) + 1) / (2.0 * e.n)),
        "tau_samples": e.tau,
        "n": e.n,
        "converged": bool(e.converged),
    }


def _rel_fields(q: str, e: dict) -> dict:
    rel = abs(e["err"] / e["mean"])
    return {
        f"{q}_rel_err": rel,
        f"{q}_rel_err_err": rel * e["err_rel_err"],
        f"{q}_converged": e["converged"],
    }


def length_scan(cols: dict, strain: float, cpu: float, overhead: float, fractions=LENGTH_FRACTIONS):
    """Statistical error against run length: prefixes f of the run, each with DISCARD discarded.
    cpu (s): the run's CPU time; overhead (s): its fixed part; a prefix costs overhead +
    f (cpu - overhead). Each prefix gets the error a run of that length would report."""
    rows = []
    for f in fractions:
        w = window(cols, DISCARD * f, f)
        if len(w["p"]) < MIN_WINDOW:
            continue
        row = {"fraction": f, "strain": f * strain, "cpu_s": overhead + f * (cpu - overhead)}
        for q in QUANTITIES:
            e = error_bar(w[q])
            row.update({q: e["mean"], f"{q}_err": e["err"], **_rel_fields(q, e)})
        rows.append(row)
    return rows


def power_fit(x, y, sy_rel) -> tuple[float, float]:
    """Exponent a of y = C x^a by weighted least squares in log space (sigma of log y = sy_rel);
    returns (a, its standard error). When the points scatter more than their errors allow
    (chi^2/dof > 1) the error is scaled by sqrt(chi^2/dof) (the Birge ratio)."""
    lx, ly = np.log(np.asarray(x, float)), np.log(np.asarray(y, float))
    w = 1.0 / np.asarray(sy_rel, float) ** 2
    if len(lx) < 2:
        return float("nan"), float("nan")
    mx, my = (w * lx).sum() / w.sum(), (w * ly).sum() / w.sum()
    sxx = (w * (lx - mx) ** 2).sum()
    if not sxx > 0:
        return float("nan"), float("nan")
    a = (w * (lx - mx) * (ly - my)).sum() / sxx
    err = 1.0 / math.sqrt(sxx)
    if len(lx) > 2:
        chi2 = (w * (ly - my - a * (lx - mx)) ** 2).sum() / (len(lx) - 2)
        err *= math.sqrt(max(1.0, chi2))
    return float(a), float(err)


def length_exponents(rows: list[dict]) -> dict:
    """Fitted exponent of rel. error vs strain per quantity, and whether -1/2 is within 3 standard
    errors (nested prefixes share samples, so the fit's error is approximate). Only prefixes whose
    error converged (n >= stats.TAU_RESOLVED tau_int) enter, when at least two did."""
    out = {}
    for q in QUANTITIES:
        rows_q = [r for r in rows if r[f"{q}_converged"]]
        rows_q = rows_q if len(rows_q) >= 2 else rows
        a, sa = power_fit(
            [r["strain"] for r in rows_q],
            [r[f"{q}_rel_err"] for r in rows_q],
            [r[f"{q}_rel_err_err"] / r[f"{q}_rel_err"] for r in rows_q],
        )
        out[q] = {"exponent": a, "exponent_err": sa, "consistent": bool(abs(a + 0.5) <= 3 * sa)}
    return out


def sampling_scan(cols: dict, sample_strain: float, cpu: float) -> list[dict]:
    """Error bar and autocorrelation time (strain) when keeping every k-th sample (k = 1, 2, 4...)."""
    rows, k = [], 1
    while True:
        w = window(cols, DISCARD, 1.0, k)
        if len(w["p"]) < 2 * MIN_WINDOW:
            break
        row = {"every": k, "interval": k * sample_strain, "cpu_s": cpu, "n": len(w["p"])}
        for q in QUANTITIES:
            e = error_bar(w[q])
            row.update({f"tau_{q}": e["tau_samples"] * k * sample_strain, **_rel_fields(q, e)})
        rows.append(row)
        k *= 2
    return rows


def _diff(a: np.ndarray, b: np.ndarray) -> tuple[float, float, float]:
    """(mean a - mean b, its standard error, mean b) for two disjoint correlated windows."""
    ea, eb = stats.estimate(a), stats.estimate(b)
    return ea.mean - eb.mean, math.hypot(ea.err, eb.err), eb.mean


def discard_scan(cols: dict, cpu: float, overhead: float, discards=DISCARDS) -> dict:
    """Transient bias left by discarding the fraction f: mean over [f, 1] minus the mean over
    the last half [0.5, 1]. The kept window is (0.5 - f)/(1 - f) of [f, 0.5] and the rest of
    [0.5, 1], so the bias is w (mean[f, 0.5] - mean[0.5, 1]), from two disjoint windows."""
    rows = []
    for f in discards:
        row = {"discard": f, "cpu_s": f * (cpu - overhead)}
        w = (0.5 - f) / (1.0 - f)
        a, b = window(cols, f, 0.5), window(cols, 0.5, 1.0)
        if len(a["p"]) < MIN_WINDOW or len(b["p"]) < MIN_WINDOW:
            continue
        for q in QUANTITIES:
            d, e, ref = _diff(a[q], b[q])
            row.update(bias_fields(q, w * d / ref, w * e / abs(ref)))
        rows.append(row)
    first, rest = window(cols, 0.0, DISCARD), window(cols, DISCARD, 1.0)
    transient = {}
    if len(first["p"]) >= MIN_WINDOW and len(rest["p"]) >= MIN_WINDOW:
        for q in QUANTITIES:
            d, e, ref = _diff(first[q], rest[q])
            transient.update(bias_fields(q, d / ref, e / abs(ref)))
    return {"rows": rows, "first_20_vs_rest": transient}


def bias_fields(q: str, b: float, e: float) -> dict:
    """A relative bias b with standard error e: significance and bound |b| + SIGNIFICANT e."""
    return {
        f"{q}_bias": b,
        f"{q}_bias_err": e,
        f"{q}_significant": bool(abs(b) > SIGNIFICANT * e),
        f"{q}_bound": abs(b) + SIGNIFICANT * e,
    }


def relative_bias(rows: list[dict], ref: dict) -> None:
    """Add {q}_bias (relative to ref), its combined error, significance and bound to each row."""
    for r in rows:
        for q in QUANTITIES:
            if r is ref:
                r.update(bias_fields(q, 0.0, 0.0))
                continue
            b = (r[q] - ref[q]) / ref[q]
            e = math.hypot(r[f"{q}_err"], ref[f"{q}_err"]) / abs(ref[q])
            r.update(bias_fields(q, b, e))


# --- the time-step bias -------------------------------------------------------------------------
def measured_dt_study() -> dict:
    """The shipped time-step study (benchmarks/dt_study_data.py): per sheared state (phi) the LAMMPS
    scheme's relative stress bias against dt -> 0 and its measured order."""
    text = resources.files("bagnoldwf").joinpath("data", "dt_study.json").read_text()
    return json.loads(text)


def dt_study_at(data: dict, phi: float) -> dict:
    """The shipped study's state for phi: of the two states that bracket phi the one with the
    larger bias at dt = 0.1 (the bias changes by tens between jammed and collisional states, so
    no interpolation is trusted), outside their range the nearest; its order the scheme's
    (:func:`scheme_order`), its own fit kept as state_order. Adds the source."""
    states = sorted(data["states"], key=lambda s: s["state"]["phi"])
    below = [s for s in states if s["state"]["phi"] <= phi]
    above = [s for s in states if s["state"]["phi"] >= phi]
    pick = below[-1:] + above[:1]
    size = lambda s: max(study_bias(s, q, 0.1) for q in QUANTITIES)  # noqa: E731
    st = max(pick, key=size)
    return {**st, "state_order": st["order"], "order": scheme_order(data), "source": data["source"]}


def scheme_order(data: dict) -> dict[str, float]:
    """The scheme's measured order per quantity: the median over the shipped states (one state's
    fit is off where its bias is tiny and chaos dominates, e.g. sigma above jamming)."""
    return {q: float(np.median([s["order"][q] for s in data["states"]])) for q in QUANTITIES}


def study_bias(study: dict, q: str, dt: float) -> float:
    """|relative bias| of q at dt by the shipped study: log-log interpolation between its dts,
    extrapolated with its measured order outside them."""
    rows = sorted(study["rows"], key=lambda r: r["dt"])
    ld = np.log([r["dt"] for r in rows])
    lb = np.log([max(abs(r[f"{q}_bias"]), 1e-300) for r in rows])
    x, k = math.log(dt), study["order"][q]
    if x < ld[0]:
        return float(math.exp(lb[0] + k * (x - ld[0])))
    if x > ld[-1]:
        return float(math.exp(lb[-1] + k * (x - ld[-1])))
    return float(math.exp(np.interp(x, ld, lb)))


def _c_at(k: float, dt, y, vinv, dt_ref: float) -> tuple[float, float, float]:
    """Generalised least squares of y = c (dt^k - dt_ref^k) with inverse covariance vinv:
    (c, its error, chi^2)."""
    x = dt**k - dt_ref**k
    sxx = float(x @ vinv @ x)
    c = float(x @ vinv @ y) / sxx
    r = y - c * x
    return c, 1.0 / math.sqrt(sxx), float(r @ vinv @ r)


def dt_order_fit(dt, y, e, dt_ref: float, prior_order: float, dts_out=DTS, ref_err=0.0) -> dict:
    """Fit the relative bias against dt_ref, y(dt) = c (dt^k - dt_ref^k), so that c dt^k is the
    bias against dt -> 0. e: the combined error of each y; ref_err: the part of it that is the
    reference run's own relative error, common to every y (so the points are correlated with
    covariance ref_err^2, and the fit is generalised least squares).

    The bias counts as resolved when c is beyond SIGNIFICANT errors at prior_order (the scheme's
    measured order): one parameter, no search. Only then is the order k fitted (chi^2 profile
    over ORDER_GRID, error from Delta chi^2 = 1), if its Delta chi^2 = 1 range stays inside the
    grid; otherwise k = prior_order. ``bounds``: per dt in dts_out the largest
    (|c_k| + SIGNIFICANT sigma_c_k) dt^k over the k within Delta chi^2 <= SIGNIFICANT^2."""
    dt, y, e = (np.asarray(v, float) for v in (dt, y, e))
    nan = float("nan")
    if len(dt) == 0 or not np.all(e > 0) or not np.all(e > ref_err):
        return {"order": nan, "order_err": nan, "order_source": "none", "c": nan, "c_err": nan,
                "resolved": False, "chi2": nan, "dof": 0, "bounds": {}}  # fmt: skip
    vinv = np.linalg.inv(np.diag(e**2 - ref_err**2) + ref_err**2)
    prior = _c_at(float(prior_order), dt, y, vinv, dt_ref)
    resolved = bool(abs(prior[0]) > SIGNIFICANT * prior[1])
    fits = [_c_at(k, dt, y, vinv, dt_ref) for k in ORDER_GRID]
    chi = np.array([f[2] for f in fits])
    best = int(np.argmin(chi))
    inside = np.flatnonzero(chi <= chi[best] + 1.0)
    free = resolved and len(dt) >= 2 and 0 < inside.min() and inside.max() < len(ORDER_GRID) - 1
    if free:
        k, band = float(ORDER_GRID[best]), np.flatnonzero(chi <= chi[best] + SIGNIFICANT**2)
        k_err = 0.5 * float(ORDER_GRID[inside.max()] - ORDER_GRID[inside.min()])
        (c, c_err, chi2), dof, source = fits[best], len(dt) - 2, "fitted"
        band_fits = [(ORDER_GRID[i], fits[i]) for i in band]
    else:
        k, k_err, (c, c_err, chi2) = float(prior_order), 0.0, prior
        dof, source, band_fits = len(dt) - 1, "scheme", [(k, prior)]
    bounds = {
        float(d): max((abs(ck) + SIGNIFICANT * ce) * d**kk for kk, (ck, ce, _) in band_fits)
        for d in dts_out
    }
    return {
        "order": k,
        "order_err": k_err,
        "order_source": source,
        "c": c,
        "c_err": c_err,
        "resolved": resolved,
        "chi2": chi2,
        "dof": dof,
        "bounds": bounds,
    }


def dt_bias_fit(rows: list[dict], dt_ref: float, study: dict, dts_out=DTS) -> dict:
    """dt_order_fit per quantity from rows with {q}_bias, {q}_bias_err (relative_bias) and the
    reference row (dt == dt_ref, its {q} and {q}_err give the common error); the prior order from
    the shipped study."""
    other = [r for r in rows if r["dt"] != dt_ref]
    ref = next((r for r in rows if r["dt"] == dt_ref), {})
    out = {}
    for q in QUANTITIES:
        ref_err = abs(ref[f"{q}_err"] / ref[q]) if f"{q}_err" in ref else 0.0
        out[q] = dt_order_fit(
            [r["dt"] for r in other],
            [r[f"{q}_bias"] for r in other],
            [r[f"{q}_bias_err"] for r in other],
            dt_ref,
            study["order"][q],
            dts_out,
            ref_err,
        )
    return out
