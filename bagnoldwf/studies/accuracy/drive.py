"""The LAMMPS runs of ``bagnoldwf accuracy``: calibrate, plan, run, analyse (accuracy.py) and
recommend (accuracy_recommend.py) within a budget of CPU seconds.

The budget is CPU seconds of this process and its children. A short probe at the study's own
state point and sampling measures the throughput in CPU seconds here and now (sampling every
step, a contact-poor phi or a busy machine change it by factors): it rescales the stored cost
model, or, when none is stored for the pair path, calibrates the throughput and the random-start
overhead on the fly (not stored), and the result says which. After the long run the rest of the
budget is planned again with the throughput it showed, so that the budget is spent rather than a
fraction of it.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
import time

from ...campaign import costmodel
from ...campaign.pricing import pricer
from ...engine import runner
from ...errors import RunFailed
from ...model import Params
from . import recommend as R
from . import study as A

PROBE_SHARE = 0.03  #: of the budget for the throughput probe at the study's state point


def check(
    phi: float, rate: float, N: int, budget: float, target_err: float, sizes, dts, min_strain=1.0
) -> None:
    """Refuse a study that cannot run, before any LAMMPS starts (ValueError naming the knob)."""
    if not (isinstance(min_strain, (int, float)) and 0 < min_strain <= 1e4):
        raise ValueError(f"min_strain={min_strain!r} out of range: allowed 0 < min_strain <= 1e4")
    if not (0 < budget < math.inf):
        raise ValueError(f"budget={budget!r} out of range: allowed > 0 CPU seconds, finite")
    if not (0 < target_err < 1):
        raise ValueError(f"target_err={target_err!r} out of range: allowed 0 < eps < 1")
    if len(set(dts)) < 2:
        raise ValueError(f"dts={list(dts)!r}: at least two distinct time steps are needed")
    for n in {N, *sizes}:
        Params(N=n, phi=phi, rate=rate)  # validates phi, rate and each N
    for d in dts:
        Params(N=N, phi=phi, rate=rate, dt=d)


def cpu_seconds() -> float:
    """CPU seconds (user + system) of this process and its finished children."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def cost_entry(pair: str) -> tuple[object, str, bool]:
    """The cost model's entry for the pair path (pricing.pricer's, without a store), or one of
    its flat rate; a description; whether it was measured on this machine (a stored model)."""
    price = pricer(pair, cost_model="stored")
    if price.model is not None:
        e = price.entry
        return e, f"stored cost model ({costmodel.path()}, {pair}, measured {e.measured})", True
    e = costmodel.PairCost((1024,), (price.atom_steps_per_s,), (0.5,), (0.05,))
    return (
        e,
        (
            f"none stored for {pair} at {costmodel.path()}: throughput and random-start overhead "
            "calibrated now by the probe (not stored: `bagnoldwf costmodel` keeps one)"
        ),
        False,
    )


def rescaled(entry, N: int, row: dict, random_start: bool):
    """The cost model with every throughput scaled so that it predicts the CPU seconds of the run
    of row (N disks, row['steps'] steps, row['cpu_s']): this machine, this state point, now."""
    if row.get("steps", 0) <= 0 or not row["cpu_s"] > 0:
        return entry
    # the overheads are wall seconds of the calibration: never let them eat most of the run
    t = max(row["cpu_s"] - entry.overhead(N, random_start), 0.5 * row["cpu_s"])
    f = (N * row["steps"] / t) / entry.throughput(N)
    return dataclasses.replace(entry, atom_steps_per_s=tuple(r * f for r in entry.atom_steps_per_s))


def probe(cfg: dict, entry, budget: float, stream, stored: bool) -> tuple[object, list[dict]]:
    """Throughput at the study's state point and sampling, in CPU seconds, here and now: a short
    run from a random start, then its continuation for PROBE_SHARE of the budget by the cost
    model (at least 4 times as long). The cost model is rescaled to the continuation, whose
    fixed cost (a start from a configuration) is small beside it (:func:`rescaled`). Without a
    stored model the random-start overhead is calibrated too: the first run less its steps."""
    N, rate = cfg["N"], cfg["rate"]
    ss = max(1e-3, rate * 0.1)
    p = Params(
        N=N, phi=cfg["phi"], rate=rate, strain=60 * ss, dt=0.1, seed=cfg["seed"], sample_strain=ss
    )
    seconds = PROBE_SHARE * budget - entry.overhead(N, True)
    strain = max(R.strain_for(entry, seconds, N, rate, 0.1, random_start=False), 4 * p.strain)
    print(f"throughput probe: strain {p.strain:.3g} + {strain:.3g} at N={N}", file=stream)
    res, first = _run(p, None, cfg["pair"], stream)
    row = first
    if res is not None:
        res, row = _run(p.replace(strain=strain), res.final, cfg["pair"], stream)
    if res is None:
        raise RuntimeError(f"the throughput probe failed: {row['failed']}")
    entry = rescaled(entry, N, row, False)
    if not stored:
        o_r = max(0.0, first["cpu_s"] - N * first["steps"] / entry.throughput(N))
        entry = dataclasses.replace(
            entry, N=(N,), atom_steps_per_s=(entry.throughput(N),), overhead_random_s=(o_r,),
            overhead_config_s=(entry.overhead(N, False),), measured="now (probe)",
        )  # fmt: skip
    return entry, [first, row]


def _run(p: Params, start, pair: str, stream) -> tuple[object | None, dict]:
    """One run with its CPU and wall time; the row of the study (p, sigma and their errors from
    the run's own summary: stats.estimate after the discarded fraction)."""
    c0, t0 = cpu_seconds(), time.perf_counter()
    try:
        res = runner.run(p, start, pair=pair)
    except RunFailed as e:
        print(f"  failed: {e}", file=stream)
        return None, {"N": p.N, "dt": p.dt, "failed": str(e), "cpu_s": cpu_seconds() - c0}
    cpu, wall = cpu_seconds() - c0, time.perf_counter() - t0
    s = res.summary
    print(
        f"  N={p.N:6d} dt={p.dt:<6g} strain {p.strain:8.4g}: p {s['p']:.5g} +- {s['p_err']:.2g}, "
        f"sigma {s['sigma']:.5g} +- {s['sigma_err']:.2g}  ({cpu:.1f} CPU s, {wall:.1f} s wall)",
        file=stream,
    )
    row = {"N": p.N, "dt": p.dt, "strain": p.strain, "steps": p.nsteps, "cpu_s": cpu}
    row.update(wall_s=wall, pair=res.meta["pair"], converged=bool(s["errors_converged"]))
    for q in A.QUANTITIES:
        row[q], row[f"{q}_err"] = s[q], s[f"{q}_err"]
    return res, row


def _long_run(cfg: dict, pl: dict, entry, stream) -> tuple[object, dict, dict]:
    """Run length, sampling interval and discard fraction from one run from a random start."""
    s_long, N, rate = pl["long"], cfg["N"], cfg["rate"]
    ss = max(min(1e-3, s_long / 2000), rate * 0.1)  # at least one step between samples
    print(f"run length / sampling / discard: one run of strain {s_long:.4g}", file=stream)
    p = Params(
        N=N, phi=cfg["phi"], rate=rate, strain=s_long, dt=0.1, seed=cfg["seed"], sample_strain=ss
    )
    res, row = _run(p, None, cfg["pair"], stream)
    if res is None:
        raise RuntimeError(f"the long run failed: {row['failed']}")
    ovh = min(entry.overhead(N, True) * row["cpu_s"] / max(row["wall_s"], 1e-9), 0.5 * row["cpu_s"])
    length = A.length_scan(res.columns, s_long, row["cpu_s"], ovh)
    out = {
        "length": {"rows": length, "fit": A.length_exponents(length)},
        "sampling": A.sampling_scan(res.columns, ss, row["cpu_s"]),
        "discard": A.discard_scan(res.columns, row["cpu_s"], ovh),
        "long_run": row,
        "pair_used": row["pair"],
    }
    return res, row, out


def _dt_runs(cfg: dict, start, strain: float, study: dict, stream) -> dict:
    """Runs at each dt from the long run's end state; biases against the smallest dt and the
    dt-bias fit (accuracy.dt_bias_fit)."""
    print(f"time step: strain {strain:.4g} per dt from the long run's end state", file=stream)
    rows = []
    for d in cfg["dts"]:
        ss = max(min(1e-3, strain / 500), cfg["rate"] * d)
        p = Params(
            N=cfg["N"],
            phi=cfg["phi"],
            rate=cfg["rate"],
            strain=strain,
            dt=d,
            seed=cfg["seed"],
            sample_strain=ss,
        )
        _, row = _run(p, start, cfg["pair"], stream)
        row.update(dt=d, cpu_per_strain=row["cpu_s"] / strain)
        rows.append(row)
    ok = [r for r in rows if "failed" not in r]
    if not ok:
        return {"rows": rows, "ref_dt": None, "fit": {}}
    ref = min(ok, key=lambda r: r["dt"])
    A.relative_bias(ok, ref)
    fit = A.dt_bias_fit(ok, ref["dt"], study, dts_out=cfg["dts"])
    return {"rows": rows, "ref_dt": ref["dt"], "fit": fit}


def _size_runs(cfg: dict, strains: dict, long_row: dict, stream) -> dict:
    """Random-start runs at each N (the long run is the base N's row), biases against the largest."""
    print(f"system size: N = {sorted([cfg['N'], *strains])}", file=stream)
    rows = []
    for n in sorted(strains):
        s = strains[n]
        p = Params(
            N=n,
            phi=cfg["phi"],
            rate=cfg["rate"],
            strain=s,
            dt=0.1,
            seed=cfg["seed"],
            sample_strain=min(1e-3, s / 500),
        )
        rows.append(_run(p, None, cfg["pair"], stream)[1])
    rows = sorted([*rows, dict(long_row)], key=lambda r: r["N"])
    for r in rows:
        r["cpu_per_strain"] = r["cpu_s"] / r["strain"] if "failed" not in r else float("nan")
    ok = [r for r in rows if "failed" not in r]
    ref = max(ok, key=lambda r: r["N"])
    A.relative_bias(ok, ref)
    return {"rows": rows, "ref_N": ref["N"]}


def study(
    phi: float,
    rate: float,
    N: int = 1024,
    budget: float = 120.0,
    *,
    sizes=A.SIZES,
    dts=A.DTS,
    min_strain: float = 1.0,
    seed: int = 1,
    pair: str = "auto",
    target_err: float = 0.02,
    stream=None,
) -> dict:
    """Run the accuracy study at (phi, rate) within ``budget`` CPU seconds; the result dict."""
    check(phi, rate, N, budget, target_err, sizes, dts, min_strain)
    stream = stream if stream is not None else sys.stderr
    pair = runner.resolve_pair(pair)  # may build the plugin once: not a cost of the study
    c0 = cpu_seconds()
    cfg = {"phi": phi, "rate": rate, "N": N, "seed": seed, "pair": pair}
    cfg["dts"] = tuple(sorted(set(dts), reverse=True))
    print(
        f"accuracy at phi={phi:g} rate={rate:g}, pair {pair}, budget {budget:g} CPU s", file=stream
    )
    entry, source, stored = cost_entry(pair)
    entry, probe_rows = probe(cfg, entry, budget, stream, stored)
    source += f"; throughput {entry.throughput(N):.3g} atom-steps per CPU s measured now at N={N}"
    print(f"cost model: {source}", file=stream)
    left = lambda: budget - (cpu_seconds() - c0)  # noqa: E731
    pl = R.plan(phi, rate, N, left(), entry, sizes, min_strain, cfg["dts"])
    out = {**cfg, "dts": list(cfg["dts"]), "budget_s": budget, "cost_model": source}
    out.update(target_err=target_err, min_strain=min_strain, plan={"long": pl["long"]})
    out["probe"] = probe_rows
    res, long_row, long_out = _long_run(cfg, pl, entry, stream)
    out.update(long_out)
    # the rest with what is left and the throughput the long run showed (CPU seconds)
    entry = rescaled(entry, N, long_row, True)
    share = A.SHARES["dt"] / (A.SHARES["dt"] + A.SHARES["N"])
    s_dt = R.dt_strain(entry, share * left(), N, rate, cfg["dts"], min_strain)
    study_data = A.dt_study_at(A.measured_dt_study(), phi)
    out["dt"] = _dt_runs(cfg, res.final, s_dt, study_data, stream)
    strains = R.size_strains(entry, left(), rate, [n for n in sizes if n != N], min_strain)
    out["plan"].update(dt=s_dt, N={str(k): v for k, v in strains.items()})
    out["size"] = _size_runs(cfg, strains, long_row, stream)
    out["cpu_total_s"] = cpu_seconds() - c0
    out["dt_study"] = {k: study_data[k] for k in ("source", "state", "order", "rows")}
    out["recommendation"] = R.recommend(out, target_err, entry, rate, study_data)
    return out
