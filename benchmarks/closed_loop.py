"""Does the closed loop pay? Simulated campaigns on a synthetic truth, without LAMMPS.

Two designs over the same rates (1e-3 ... 1e-6, factors of about 3) measure a synthetic truth
(the analysis package's crossover scaling function, truth parameters of its own, not Table I):

* **uniform**: the broad grid of the shipped campaign, phi = 0.830 ... 0.855 in steps of 0.0025,
  at every rate, every run with the strain that gives the target relative error;
* **closed loop**: the same grid at the two largest rates, then at each smaller rate the points
  that ``bagnoldwf.campaign.propose`` places from a leading fit of the data so far (|x| <= 0.5, dx = 0.1,
  the same target error), with the ancestors that new phi values need.

A "run" of N disks over strain s at rate r returns the truth with Gaussian noise of relative size
A / sqrt(N s) (the statistical error falls like 1/sqrt(N strain); A = 1 gives 3 % at N = 1024,
s = 1) and costs N s / (r dt) atom-steps at 30 M atom-steps/s. Each design is run at several
overall strain multipliers (the effort); the final leading fit of p (all rates, |x| <= 0.5)
gives err(phi_J) and err(beta) as a function of CPU, averaged over seeds, and the CPU each
design needs to reach the same error (the uniform grid's middle one) is read off a straight line
fitted to log error against log CPU. Prints the ratio. The errors are the fits' quoted errors.

    python benchmarks/closed_loop.py            # about 30 s

Measured (5 seeds): uniform/loop CPU ratio 5.4 for err(phi_J) and 7.3 for err(beta).
"""

from __future__ import annotations

import argparse
import math

import numpy as np
import pandas as pd
from bagnold_analysis.scaling.fit import fit_scaling
from bagnold_analysis.validation.synthetic import TruthParameters, _true_values

from bagnoldwf.campaign import propose as P
from bagnoldwf.model import Params

RATES = [1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6]
GRID = list(np.round(np.arange(0.830, 0.8551, 0.0025), 4))
N, A, DT, SPEED = 1024, 1.0, 0.1, 3e7
TARGET = 0.03
TRUTH = TruthParameters(phi_J=0.8431, q=0.40, inv_znu=0.30)
X_MAX = 0.5


def measure(phi, rate, strain, rng) -> dict:
    """One synthetic run: the truth with noise A / sqrt(N strain), and its cost."""
    rel = A / math.sqrt(N * strain)
    row = {"phi": phi, "rate": rate, "N": N, "strain": strain, "tau_p": 0.05, "tau_sigma": 0.05}
    for obs in ("p", "sigma"):
        true = float(_true_values("crossover", TRUTH, np.array([phi]), np.array([rate]), obs)[0])
        row[obs] = true * (1 + rel * rng.standard_normal())
        row[f"{obs}_err"] = rel * true
    row["cpu_s"] = N * strain / (rate * DT) / SPEED
    return row


def uniform_strain(effort: float) -> float:
    return effort * (A / TARGET) ** 2 / N


def uniform(effort: float, rng) -> pd.DataFrame:
    s = uniform_strain(effort)
    return pd.DataFrame([measure(phi, r, s, rng) for r in RATES for phi in GRID])


def closed_loop(effort: float, rng) -> pd.DataFrame:
    s = uniform_strain(effort)
    rows = [measure(phi, r, s, rng) for r in RATES[:2] for phi in GRID]
    base = Params(N=N)
    settings = P.Settings(x_max=X_MAX, dx=0.1, target_err=TARGET / math.sqrt(effort), min_l_over_xi=0,
                          strain_min=1e-3, strain_max=1e3)  # fmt: skip
    for rate in RATES[2:]:
        table = pd.DataFrame(rows)
        fit = P.fit_from_table(table, X_MAX)
        prop = P.propose(table, fit, rate, base, lambda p, _rs: 0.0, settings)
        rows += [measure(r.phi, r.rate, r.strain, rng) for r in prop.runs]
    return pd.DataFrame(rows)


def errors(table: pd.DataFrame) -> tuple[float, float, float]:
    """(err phi_J, err beta, CPU s) of the final leading fit of p over the whole campaign."""
    f = fit_scaling(table, "p", "leading", x_max=X_MAX)
    beta = f.derived.get("beta", (math.nan, math.nan))
    return f.error("phi_J"), beta[1], float(table["cpu_s"].sum())


def curve(design, efforts, seeds) -> np.ndarray:
    out = []
    for e in efforts:
        res = np.array([errors(design(e, np.random.default_rng(s))) for s in seeds])
        out.append(np.nanmean(res, axis=0))
    return np.array(out)


def cpu_at(curve_: np.ndarray, col: int, target: float) -> tuple[float, float]:
    """CPU where the error column reaches ``target``, from a straight line fitted to log error
    against log CPU (errors fall like CPU^-1/2 in both designs), and the fitted slope."""
    slope, icpt = np.polyfit(np.log(curve_[:, 2]), np.log(curve_[:, col]), 1)
    return float(np.exp((math.log(target) - icpt) / slope)), float(slope)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=5)
    a = ap.parse_args()
    efforts, seeds = [0.25, 0.5, 1.0, 2.0, 4.0], range(a.seeds)
    u, c = curve(uniform, efforts, seeds), curve(closed_loop, efforts, seeds)
    print(f"truth phi_J={TRUTH.phi_J} 1/znu={TRUTH.inv_znu} beta={TRUTH.beta:.3f}; rates {RATES}")
    print(f"{'effort':>7s} {'uniform CPU s':>14s} {'err phi_J':>10s} {'err beta':>9s}"
          f" {'loop CPU s':>11s} {'err phi_J':>10s} {'err beta':>9s}")  # fmt: skip
    for k, e in enumerate(efforts):
        print(f"{e:7.2f} {u[k, 2]:14.4g} {u[k, 0]:10.3g} {u[k, 1]:9.3g}"
              f" {c[k, 2]:11.4g} {c[k, 0]:10.3g} {c[k, 1]:9.3g}")  # fmt: skip
    for col, name in ((0, "phi_J"), (1, "beta")):
        target = float(np.exp(np.mean(np.log(u[:, col]))))  # the uniform grid's middle error
        (cu, su), (cl, sl) = cpu_at(u, col, target), cpu_at(c, col, target)
        print(f"CPU to reach err({name}) = {target:.3g}: uniform {cu:.4g} s, closed loop {cl:.4g}"
              f" s, ratio uniform/loop = {cu / cl:.2f}  (log-log slopes {su:.2f}, {sl:.2f})")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
