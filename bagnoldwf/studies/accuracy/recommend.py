"""The budget plan and the recommendation of ``bagnoldwf accuracy`` (pure arithmetic).

The plan splits a budget of CPU seconds between the knobs (accuracy.SHARES) with a cost model
(costmodel.PairCost: t = overhead(N) + N steps / R(N)). The recommendation turns a finished study
(accuracy_run.study) into the cheapest (dt, N, strain) for a target relative error eps; see the
accuracy module for the shares and the rule that an unresolved bias never makes a setting dearer.
"""

from __future__ import annotations

import math

from .study import DISCARD, DTS, QUANTITIES, SHARES, SIZES, STAT_SHARE, SYS_SHARE, study_bias


def strain_for(entry, seconds: float, N: int, rate: float, dt: float, random_start=True) -> float:
    """Strain a run of N at (rate, dt) covers in ``seconds`` by the cost model."""
    left = seconds - entry.overhead(N, random_start)
    return max(0.0, left) * entry.throughput(N) * rate * dt / N


def dt_strain(entry, seconds: float, N: int, rate: float, dts, min_strain: float) -> float:
    """One strain for every dt run (from a configuration) that fits ``seconds`` in all."""
    per_strain = sum(N / (rate * d * entry.throughput(N)) for d in dts)
    fixed = sum(entry.overhead(N, False) for _ in dts)
    return max(min_strain / 2, (seconds - fixed) / per_strain)


def size_strains(entry, seconds: float, rate: float, sizes, min_strain: float) -> dict[int, float]:
    """Strains of the random-start runs at each N in ``sizes`` with equal atom-strain A
    (sum_N [overhead(N) + A/(rate 0.1 R(N))] = seconds); the largest N that cannot reach
    min_strain are dropped."""
    chosen = sorted(set(sizes))
    while chosen:
        fixed = sum(entry.overhead(n) for n in chosen)
        A = max(0.0, seconds - fixed) / sum(1 / (rate * 0.1 * entry.throughput(n)) for n in chosen)
        if A / max(chosen) >= min_strain:
            return {n: A / n for n in chosen}
        chosen.pop()
    return {}


def plan(phi, rate, N, budget, entry, sizes=SIZES, min_strain=1.0, dts=DTS) -> dict:
    """Strains of the long run, the dt runs and the N runs (and which N fit) for the budget."""
    b = {k: v * budget for k, v in SHARES.items()}
    return {
        "long": max(min_strain, strain_for(entry, b["length"], N, rate, 0.1)),
        "dt": dt_strain(entry, b["dt"], N, rate, dts, min_strain),
        "N": size_strains(entry, b["N"], rate, [n for n in sizes if n != N], min_strain),
        "budget": b,
    }


# --- the recommendation -------------------------------------------------------------------------
def choose_dt(fit: dict, dts, eps: float, study: dict) -> dict:
    """The largest dt whose bias is within SYS_SHARE eps for p and sigma.

    Per quantity: allowed where the bound measured here (``fit[q]['bounds']``) is within, or, when the
    bias here is unresolved, where the shipped study's bias is within; an unresolved bias is
    reported with the bound its runs reached, never used to force a smaller dt."""
    lim = SYS_SHARE * eps
    per_q, allowed = {}, set(dts)
    for q in QUANTITIES:
        f = fit.get(q) or {}
        bounds = f.get("bounds") or {}
        resolved = bool(f.get("resolved"))
        ok = {d for d in dts if bounds.get(d, math.inf) <= lim}
        if not resolved:
            ok |= {d for d in dts if study_bias(study, q, d) <= lim}
        allowed &= ok
        per_q[q] = {"resolved": resolved, "allowed": sorted(ok)}
    if allowed:
        dt = max(allowed)
        return {"dt": dt, "reached": True, "per_q": per_q, **_dt_bias_at(fit, study, dt)}
    dt = min(dts)
    return {"dt": dt, "reached": False, "per_q": per_q, **_dt_bias_at(fit, study, dt)}


def _dt_bias_at(fit: dict, study: dict, dt: float) -> dict:
    """What is known of the dt bias at the chosen dt: the bound measured here, the study's value."""
    return {
        "bound_here": {
            q: (fit.get(q) or {}).get("bounds", {}).get(dt, math.nan) for q in QUANTITIES
        },
        "study_bias": {q: study_bias(study, q, dt) for q in QUANTITIES},
    }


def dt_notes(choice: dict, fit: dict, study: dict, eps: float) -> list[str]:
    """Plain sentences on how dt was chosen (unresolved biases, the fallback used)."""
    notes, st = [], study["state"]
    for q in QUANTITIES:
        pq = choice["per_q"][q]
        b = choice["bound_here"][q]
        if not pq["resolved"]:
            notes.append(
                f"dt bias of {q} unresolved here: |bias| at dt={choice['dt']:g} < {b:.1%} is all "
                f"the budget resolved; the measured time-step study (N={st['N']}, "
                f"phi={st['phi']:g}, rate={st['rate']:g}) gives {choice['study_bias'][q]:.2%}"
            )
    if not choice["reached"]:
        notes.append(
            f"no dt measured keeps the dt bias within {SYS_SHARE:g} x {eps:.1%}: the smallest, "
            f"dt={choice['dt']:g}, is used and is not enough"
        )
    return notes


def _size_status(r: dict, lim: float) -> str:
    """'ok' (bound within lim), 'biased' (resolved and beyond) or 'unresolved', over p and sigma."""
    if all(r[f"{q}_bound"] <= lim for q in QUANTITIES):
        return "ok"
    if any(r[f"{q}_significant"] and r[f"{q}_bound"] > lim for q in QUANTITIES):
        return "biased"
    return "unresolved"


def size_candidates(rows: list[dict], eps: float, N_base: int) -> tuple[list[dict], list[str]]:
    """The N rows a recommendation may use, and notes. Excluded: every N at or below the largest
    N with a resolved finite-size bias beyond SYS_SHARE eps; an unresolved N only when it is at
    least the requested N_base (the request stands where the budget cannot tell)."""
    lim = SYS_SHARE * eps
    ok_rows = [r for r in rows if "failed" not in r]
    status = {r["N"]: _size_status(r, lim) for r in ok_rows}
    biased = [n for n, s in status.items() if s == "biased"]
    floor = max(biased, default=0)
    cands = [
        r
        for r in ok_rows
        if r["N"] > floor
        and (status[r["N"]] == "ok" or (status[r["N"]] == "unresolved" and r["N"] >= N_base))
    ]
    notes = [
        f"finite-size bias at N={n} unresolved: |bias| < "
        f"{max(r[f'{q}_bound'] for q in QUANTITIES):.1%} is all the budget resolved"
        for n, r in ((r["N"], r) for r in ok_rows)
        if status[n] == "unresolved" and n > floor
    ]
    if biased:
        notes.append(f"finite-size bias resolved beyond {SYS_SHARE:g} x target at N <= {floor}")
    return cands, notes


def strain_needed(r: dict, fits: dict, eps: float, min_strain: float) -> float:
    """Strain at which the run of row r reaches STAT_SHARE eps, scaled with the measured
    error-vs-strain exponent where it differs from -1/2 beyond its error, else with -1/2."""
    strain = 0.0
    for q in QUANTITIES:
        a = fits[q]["exponent"]
        a = a if (math.isfinite(a) and not fits[q]["consistent"] and a < -0.05) else -0.5
        rel = abs(r[f"{q}_err"] / r[q])
        strain = max(strain, r["strain"] * (rel / (STAT_SHARE * eps)) ** (-1.0 / a))
    return max(strain, min_strain)


def recommend(res: dict, eps: float, entry, rate: float, study: dict) -> dict:
    """The cheapest (dt, N, strain) reaching relative error eps on p and sigma (module doc)."""
    fit = res["dt"].get("fit") or {}
    dts = sorted({r["dt"] for r in res["dt"]["rows"]}) or list(DTS)
    dtc = choose_dt(fit, dts, eps, study)
    notes = dt_notes(dtc, fit, study, eps)
    cands, size_notes = size_candidates(res["size"]["rows"], eps, res["N"])
    notes += size_notes
    out = {"target_err": eps, "dt": dtc["dt"], "dt_choice": dtc, "notes": notes}
    if not cands:
        notes.append(f"no measured N has a finite-size bias within {SYS_SHARE:g} x target")
        return {**out, "reached": False}
    rows = []
    for r in cands:
        strain = strain_needed(r, res["length"]["fit"], eps, res.get("min_strain", 1.0))
        steps = max(1, round(strain / (rate * dtc["dt"])))
        cost = entry.overhead(r["N"]) + r["N"] * steps / entry.throughput(r["N"])
        rows.append({"N": r["N"], "strain": strain, "predicted_seconds": cost, "steps": steps})
    best = min(rows, key=lambda c: c["predicted_seconds"])
    if best["N"] == res["size"]["ref_N"]:
        notes.append(f"N={best['N']} is the largest N measured: its own finite-size bias is not")
    notes += _transient_notes(res, eps)
    return {
        **out,
        "reached": dtc["reached"],
        "N": best["N"],
        "strain": best["strain"],
        "steps": best["steps"],
        "predicted_seconds": best["predicted_seconds"],
        "discard": _discard_choice(res, eps),
        "sample_strain_max": _tau(res),
        "candidates": rows,
    }


def _discard_choice(res: dict, eps: float) -> float | None:
    rows = res["discard"]["rows"]
    ok = [r["discard"] for r in rows if all(r[f"{q}_bound"] <= SYS_SHARE * eps for q in QUANTITIES)]
    return min(ok) if ok else None


#: the one test of a transient left after the protocol's discard: the row f = DISCARD of the
#: discard scan (mean over [f, 0.5] against the mean over [0.5, 1], two disjoint windows), p and
#: sigma together at a family-wise 5 % two-sided (Bonferroni over the two: |z| > 2.24). The
#: rows at larger f overlap it and each other: testing each at 2 sigma fired on flat data.
TRANSIENT_Z = 2.24


def _transient_notes(res: dict, eps: float) -> list[str]:
    """A transient still resolved after the protocol's discard says the run was too short; one
    that no discard fraction resolves or bounds says only what the budget could tell."""
    if _discard_choice(res, eps) is not None:
        return []
    rows = [r for r in res["discard"]["rows"] if math.isclose(r["discard"], DISCARD)]
    if not rows:
        return []
    row = rows[0]
    z = max(_z(row[f"{q}_bias"], row[f"{q}_bias_err"]) for q in QUANTITIES)
    if z > TRANSIENT_Z:
        return [
            f"a transient bias remains after discarding {DISCARD:g} of the long run ({z:.2g} "
            f"standard errors, beyond {TRANSIENT_Z:g} for p and sigma together): it had not "
            "reached the steady state; a run from a random start must be longer than it"
        ]
    bound = max(row[f"{q}_bound"] for q in QUANTITIES)
    return [
        f"transient bias unresolved: no discard fraction shows one, |bias| < {bound:.1%} after "
        f"discarding {DISCARD:g} is all the budget resolved"
    ]


def _z(bias: float, err: float) -> float:
    if err > 0:
        return abs(bias) / err
    return math.inf if bias else 0.0


def _tau(res: dict) -> float:
    first = res["sampling"][:1]
    taus = [r[f"tau_{q}"] for r in first for q in QUANTITIES if math.isfinite(r[f"tau_{q}"])]
    return min(taus) if taus else float("nan")
