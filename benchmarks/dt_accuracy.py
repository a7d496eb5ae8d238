"""Accuracy against cost of the time step dt, and the stability limit of dt (issue 3, item 4).

    .venv/bin/python benchmarks/dt_accuracy.py [--out DIR] [--quick]

1. Trajectory accuracy. From one sheared dense state (N = 256, phi = 0.85, sheared to strain 0.2 at
   rate 1e-3 with the reference), integrate a fixed short horizon T (default 20 tau_e, strain 0.02)
   with dt = 0.4 ... 0.025 and both reference integrators (`step_lammps`, what LAMMPS runs, and
   `step_heun`, the paper's scheme), against a converged Heun solution at dt = 0.025/8 (itself
   checked against dt = 0.025/16). Errors: positions at T (max over disks, modulo the LE lattice);
   p and sigma (Eq. 9, elastic) sampled every 0.4 tau_e: the largest instantaneous difference and the
   difference of their horizon averages, both relative to the converged horizon average. The horizon
   is short on purpose: chaos (Lyapunov rate ~0.05 / tau_e here, see `bagnoldwf crosscheck`)
   amplifies any difference by exp(lambda T) ~ 3, so the errors are still the integrators' local
   errors and their order is measurable; over long times trajectory errors say nothing.
   Cost: CPU seconds per unit strain, measured, for the two numpy integrators and for LAMMPS
   (the deck; its trajectory is `step_lammps`'s to round-off, see the crosscheck).
2. Steady-state bias (LAMMPS, the production deck): <p>, <sigma> over strain S at rate 1e-3 for each
   dt, with blocking errors, against the smallest dt.
3. Stability limit of dt for harmonic contacts in dense packings (phi 0.85, 0.90; Q = 0.5, 1, 2, 10):
   bisection on blow-up (total energy growing by 100x within a fixed number of steps), both
   integrators, next to model.pair_oscillator_dt_limit (one damped contact; sqrt(3)-1 at Q = 1).
Prints three tables, writes DIR/dt_accuracy.png and DIR/dt_accuracy.json (default DIR /tmp).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bagnoldwf import reference as R  # noqa: E402
from bagnoldwf.engine import runner
from bagnoldwf.model import Params, pair_oscillator_dt_limit  # noqa: E402
from bagnoldwf.studies import crosscheck  # noqa: E402

DTS = (0.4, 0.2, 0.1, 0.05, 0.025)
SAMPLE_DT = 0.4  # tau_e between stress samples: a multiple of every dt
STEPPERS = {"lammps": R.step_lammps, "heun": R.step_heun}


def sheared_state(N: int, phi: float, rate: float, strain: float, seed: int, Q: float = 1.0):
    """crosscheck.start_state, then sheared for ``strain`` with step_lammps at dt = 0.1."""
    cfg = crosscheck.start_state(N, phi, rate, seed=seed, Q=Q)
    box = R.Box(cfg.Lx, cfg.Ly, cfg.xy)
    s = R.init(cfg.pos, cfg.vel, cfg.diameters, cfg.masses, box, k_d=1 / Q, rate=rate)
    for _ in range(round(strain / (rate * 0.1))):
        s = R.step_lammps(s, 0.1)
    return R.init(s.pos, s.vel, s.diam, s.mass, s.box, k_d=1 / Q, rate=rate)


def integrate(s0: R.State, stepper, dt: float, T: float) -> dict:
    """Integrate to time T; p, sigma every SAMPLE_DT; the end state; CPU seconds."""
    n, every = round(T / dt), round(SAMPLE_DT / dt)
    p, sig = [], []
    s = s0
    c0 = time.process_time()
    for k in range(1, n + 1):
        s = stepper(s, dt)
        if k % every == 0:
            pr, sg = R.pressure_and_shear(s.forces.p_el)
            p.append(pr)
            sig.append(sg)
    return {"end": s, "p": np.array(p), "sigma": np.array(sig), "cpu": time.process_time() - c0}


def pos_error(a: R.State, b: R.State) -> float:
    d, _ = R.minimum_image(a.pos - b.pos, b.box)
    return float(np.abs(d).max())


def errors(run: dict, conv: dict) -> dict:
    pm, sm = conv["p"].mean(), conv["sigma"].mean()
    return {
        "pos": pos_error(run["end"], conv["end"]),
        "p_inst": float(np.abs(run["p"] - conv["p"]).max() / pm),
        "sigma_inst": float(np.abs(run["sigma"] - conv["sigma"]).max() / sm),
        "p_mean": float((run["p"].mean() - pm) / pm),
        "sigma_mean": float((run["sigma"].mean() - sm) / sm),
    }


def order(dts, errs) -> float:
    """Least-squares slope of log(err) against log(dt) (the order of convergence)."""
    return float(np.polyfit(np.log(dts), np.log(np.abs(errs)), 1)[0])


def lammps_cost(s0: R.State, dt: float, rate: float, steps: int = 4000) -> float:
    """CPU seconds per unit strain of the production deck (harmonic pair block) at this dt."""
    import tempfile

    cfg = crosscheck.Config(
        ids=np.arange(1, len(s0.pos) + 1),
        types=np.where(s0.diam == R.D_SMALL, 1, 2),
        diameters=np.array(s0.diam),
        masses=np.array(s0.mass),
        pos=np.array(s0.pos),
        vel=np.array(s0.vel),
        Lx=s0.box.Lx,
        Ly=s0.box.Ly,
        xy=s0.box.xy,
    )
    N = len(s0.pos)
    phi = math.pi * N / 2 * (0.25 + 0.49) / s0.box.area
    p = Params(
        N=N, phi=phi, rate=rate, strain=steps * rate * dt, dt=dt, sample_strain=100 * rate * dt
    )
    with (
        tempfile.TemporaryDirectory(prefix="bagnoldwf-dt-") as wd,
        runner.engine(p, cfg, wd) as lmp,
    ):
        c0 = time.process_time()
        lmp.command(f"run {steps}")
        return (time.process_time() - c0) / (steps * rate * dt)


def steady_state(s0: R.State, dts, rate: float, strain: float) -> list[dict]:
    """LAMMPS production runs (bagnoldwf.engine.runner.run, harmonic deck) from s0 for each dt."""
    N = len(s0.pos)
    phi = math.pi * N / 2 * (0.25 + 0.49) / s0.box.area
    cfg = crosscheck.Config(
        ids=np.arange(1, N + 1),
        types=np.where(s0.diam == R.D_SMALL, 1, 2),
        diameters=np.array(s0.diam),
        masses=np.array(s0.mass),
        pos=np.array(s0.pos),
        vel=np.array(s0.vel),
        Lx=s0.box.Lx,
        Ly=s0.box.Ly,
        xy=s0.box.xy,
    )
    out = []
    for dt in dts:
        p = Params(N=N, phi=phi, rate=rate, strain=strain, dt=dt, sample_strain=1e-3, seed=3)
        res = runner.run(p, cfg, pair="harmonic")
        s = res.summary
        out.append(
            {
                "dt": dt,
                **{k: s[k] for k in ("p", "p_err", "sigma", "sigma_err", "errors_converged")},
                "cpu_per_strain": res.meta["cpu_seconds"] / strain,
            }
        )
    return out


def blows_up(s0: R.State, stepper, dt: float, nsteps: int, factor: float = 100.0) -> bool:
    """True if the total energy grows by ``factor`` (or turns non-finite) within nsteps of dt."""
    e0 = R.total_energy(s0)
    s = s0
    try:
        for _ in range(nsteps):
            s = stepper(s, dt)
            e = R.total_energy(s)
            if not (math.isfinite(e) and e < factor * e0):
                return True
    except (ValueError, FloatingPointError):
        return True
    return False


def stability_limit(s0: R.State, stepper, Q: float, nsteps: int, rel_tol: float = 0.01) -> float:
    """Largest stable dt (tau_e) by bisection on blow-up, from s0 with k_d = 1/Q."""
    s = R.init(s0.pos, s0.vel, s0.diam, s0.mass, s0.box, k_d=1 / Q, rate=s0.params.rate)
    lo, hi = 0.05, 1.5 * pair_oscillator_dt_limit(Q)
    if blows_up(s, stepper, lo, nsteps) or not blows_up(s, stepper, hi, nsteps):
        return float("nan")
    while hi - lo > rel_tol * lo:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if blows_up(s, stepper, mid, nsteps) else (mid, hi)
    return lo


def plot(acc: dict, ss: list[dict], lmp_cost: dict, dts, path: Path, rate: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    fig, axes = plt.subplots(2, 2, figsize=(11, 8.5))
    d = np.array(dts)
    styles = {
        "lammps": ("o-", "C0", "step_lammps (= LAMMPS)"),
        "heun": ("s-", "C1", "step_heun (paper)"),
    }

    def dt_axis(ax):
        ax.set_xscale("log")
        ax.set_xticks(d)
        ax.set_xticklabels([f"{x:g}" for x in d])
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(r"time step $dt\ (\tau_e)$")

    ax = axes[0, 0]
    for name, (mk, col, lab) in styles.items():
        ax.plot(d, [e["pos"] for e in acc[name]], mk, color=col, label=lab)
    ax.plot(d, acc["lammps"][2]["pos"] * (d / 0.1), "k:", lw=1, label=r"$\propto dt$")
    ax.plot(d, acc["heun"][2]["pos"] * (d / 0.1) ** 2, "k--", lw=1, label=r"$\propto dt^2$")
    ax.set_yscale("log")
    dt_axis(ax)
    ax.set(ylabel=r"max $|\Delta x|$ at $T$ $(d_s)$", title="(a) positions after the horizon")
    ax.legend(fontsize=8)

    ax = axes[0, 1]
    for name, (mk, col, lab) in styles.items():
        ax.plot(d, [abs(e["p_mean"]) for e in acc[name]], mk, color=col, label=f"p, {lab}")
        ax.plot(
            d,
            [abs(e["sigma_mean"]) for e in acc[name]],
            mk.replace("-", "--"),
            color=col,
            mfc="none",
            label=rf"$\sigma$, {lab}",
        )
    ax.axhline(0.05, color="gray", lw=1)
    ax.axhline(0.04, color="gray", lw=1, ls="--")
    ax.text(d[-1], 0.06, r"stat. error, N=1024, strain 5: p 5 %, $\sigma$ 4 %", fontsize=8)
    ax.set_yscale("log")
    dt_axis(ax)
    ax.set(ylabel="|relative error| of the horizon mean", title="(b) stress over the horizon")
    ax.legend(fontsize=7, loc="lower right")

    ax = axes[1, 0]
    for name, (mk, col, lab) in styles.items():
        cost = [e["cpu_per_strain"] for e in acc[name]]
        ax.loglog(cost, [abs(e["p_mean"]) for e in acc[name]], mk, color=col, label=f"{lab}, numpy")
        for c, e in zip(cost, acc[name], strict=True):
            ax.annotate(
                f"{e['dt']:g}",
                (c, abs(e["p_mean"])),
                fontsize=7,
                xytext=(4, 4),
                textcoords="offset points",
            )
    lc = [lmp_cost[e["dt"]] for e in acc["lammps"]]
    ax.loglog(lc, [abs(e["p_mean"]) for e in acc["lammps"]], "^-", color="C2", label="LAMMPS deck")
    ax.set(
        xlabel="CPU seconds per unit strain (N=256, one core)",
        ylabel="|relative error of the horizon mean of p|",
        title=f"(c) accuracy against cost (rate {rate:g}; labels: dt)",
    )
    ax.legend(fontsize=8)

    ax = axes[1, 1]
    sd = np.array([r["dt"] for r in ss])
    for key, col, lab, off in (
        ("dp_rel", "C3", "p", 0.97),
        ("dsigma_rel", "C4", r"$\sigma$", 1.03),
    ):
        ax.errorbar(
            sd * off,
            [100 * r[key] for r in ss],
            yerr=[100 * r[key + "_err"] for r in ss],
            fmt="o-",
            color=col,
            capsize=3,
            label=lab,
        )
    ax.axhspan(-5, 5, color="C3", alpha=0.08)
    ax.axhspan(-4, 4, color="C4", alpha=0.08)
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xscale("log")
    ax.set_xticks(sd)
    ax.set_xticklabels([f"{x:g}" for x in sd])
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set(
        xlabel=r"time step $dt\ (\tau_e)$",
        ylabel=f"steady-state bias vs dt={sd[-1]:g} (%)",
        title="(d) LAMMPS steady state (bands: typical stat. errors)",
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="/tmp", help="folder for dt_accuracy.png/.json [/tmp]")
    ap.add_argument("--N", type=int, default=256)
    ap.add_argument("--rate", type=float, default=1e-3)
    ap.add_argument("--T", type=float, default=20.0, help="horizon (tau_e) [20]")
    ap.add_argument("--ss-strain", type=float, default=20.0, help="steady-state strain per dt [20]")
    ap.add_argument("--stab-steps", type=int, default=400, help="steps per blow-up test [400]")
    ap.add_argument("--quick", action="store_true", help="smaller everything (a smoke test)")
    a = ap.parse_args(argv)
    if a.quick:
        a.N, a.T, a.ss_strain, a.stab_steps = 64, 4.0, 1.0, 100
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.time()
    result: dict = {"N": a.N, "rate": a.rate, "T": a.T}

    # 1 -- trajectory accuracy ------------------------------------------------------------------
    s0 = sheared_state(a.N, 0.85, a.rate, 0.2, seed=3)
    print(
        f"state: N={a.N} phi=0.85 sheared to strain 0.2 at rate {a.rate:g}; "
        f"{s0.forces.n_contacts} contacts, p = {R.pressure_and_shear(s0.forces.p_el)[0]:.4g}"
    )
    dt_c = DTS[-1] / 8
    conv = integrate(s0, R.step_heun, dt_c, a.T)
    conv2 = integrate(s0, R.step_heun, dt_c / 2, a.T)
    check = errors(conv, conv2)
    print(
        f"converged solution: Heun dt={dt_c:g}; against dt={dt_c / 2:g}: pos {check['pos']:.2e} d_s, "
        f"p {check['p_inst']:.1e}, sigma {check['sigma_inst']:.1e} (relative)"
    )
    acc = {}
    for name, stepper in STEPPERS.items():
        acc[name] = []
        for dt in DTS:
            r = integrate(s0, stepper, dt, a.T)
            e = errors(r, conv)
            e["dt"] = dt
            e["cpu_per_strain"] = r["cpu"] / (a.rate * a.T)
            acc[name].append(e)
    lmp_cost = {dt: lammps_cost(s0, dt, a.rate) for dt in DTS}
    print(
        f"\nTrajectory errors over T = {a.T:g} tau_e (strain {a.rate * a.T:g}) against the converged "
        "solution;\np, sigma relative to their horizon mean; 'inst' = largest instantaneous "
        "difference, 'mean' = difference of the horizon means (signed)"
    )
    hdr = f"{'integrator':>10} {'dt':>6} {'max|dx|':>9} {'p inst':>9} {'sig inst':>9} {'p mean':>10} {'sig mean':>10} {'CPU s/strain':>12} {'LAMMPS':>8}"
    print(hdr)
    for name in STEPPERS:
        for e in acc[name]:
            print(
                f"{name:>10} {e['dt']:6.3f} {e['pos']:9.2e} {e['p_inst']:9.2e} {e['sigma_inst']:9.2e} "
                f"{e['p_mean']:10.2e} {e['sigma_mean']:10.2e} {e['cpu_per_strain']:12.3g} "
                f"{lmp_cost[e['dt']]:8.3g}"
            )
    print("measured order (fit over dt = 0.1 ... 0.025):")
    orders = {}
    for name in STEPPERS:
        sel = [e for e in acc[name] if e["dt"] <= 0.1]
        dd = [e["dt"] for e in sel]
        orders[name] = {k: order(dd, [e[k] for e in sel]) for k in ("pos", "p_inst", "sigma_inst")}
        print(
            f"  {name:>7}: positions {orders[name]['pos']:.2f}, p {orders[name]['p_inst']:.2f}, "
            f"sigma {orders[name]['sigma_inst']:.2f}"
        )
    result.update(
        accuracy=acc, orders=orders, converged_check=check, lammps_cpu_per_strain=lmp_cost
    )

    # 2 -- steady-state bias (LAMMPS) ------------------------------------------------------------
    ss_dts = (0.2, 0.1, 0.05, 0.025) if not a.quick else (0.2, 0.1)
    ss = steady_state(s0, ss_dts, a.rate, a.ss_strain)
    base = ss[-1]
    print(
        f"\nSteady state, LAMMPS deck, N={a.N} phi=0.85 rate {a.rate:g}, strain {a.ss_strain:g} per dt "
        f"(first 20 % discarded); bias relative to dt={base['dt']:g}"
    )
    print(f"{'dt':>6} {'p':>10} {'+-':>9} {'sigma':>10} {'+-':>9} {'dp/p':>14} {'dsig/sig':>14}")
    for r in ss:
        dp = (r["p"] - base["p"]) / base["p"]
        ep = math.hypot(r["p_err"], base["p_err"]) / base["p"] if r is not base else 0.0
        dsg = (r["sigma"] - base["sigma"]) / base["sigma"]
        es = math.hypot(r["sigma_err"], base["sigma_err"]) / base["sigma"] if r is not base else 0.0
        r.update(dp_rel=dp, dp_rel_err=ep, dsigma_rel=dsg, dsigma_rel_err=es)
        print(
            f"{r['dt']:6.3f} {r['p']:10.4e} {r['p_err']:9.2e} {r['sigma']:10.4e} {r['sigma_err']:9.2e} "
            f"{dp:+7.2%}+-{ep:5.2%} {dsg:+7.2%}+-{es:5.2%}"
        )
    result["steady_state"] = ss

    # 3 -- stability limit ----------------------------------------------------------------------
    Qs = (0.5, 1.0, 2.0, 10.0)
    print(
        f"\nStability limit of dt (tau_e), harmonic contacts, N={a.N}: blow-up (energy x100) within "
        f"{a.stab_steps} steps, bisection to 1 %"
    )
    print(f"{'phi':>5} {'Q':>5} {'pair limit':>11} {'step_lammps':>12} {'step_heun':>10}")
    stab = []
    for phi in (0.85, 0.90):
        sp = sheared_state(a.N, phi, a.rate, 0.02, seed=3)
        for Q in Qs:
            row = {"phi": phi, "Q": Q, "pair": pair_oscillator_dt_limit(Q)}
            for name, stepper in STEPPERS.items():
                row[name] = stability_limit(sp, stepper, Q, a.stab_steps)
            stab.append(row)
            print(
                f"{phi:5.2f} {Q:5.1f} {row['pair']:11.4f} {row['lammps']:12.4f} {row['heun']:10.4f}"
            )
    result["stability"] = stab

    png = out / "dt_accuracy.png"
    plot(acc, ss, lmp_cost, DTS, png, a.rate)
    (out / "dt_accuracy.json").write_text(json.dumps(result, default=float, indent=1))
    print(f"\nwrote {png} and {out / 'dt_accuracy.json'}; {time.time() - t_start:.0f} s wall")
    return 0


if __name__ == "__main__":
    sys.exit(main())
