"""Are the kept samples of a store's runs stationary, and are their error bars honest?

For every first part of a run (a continuation's later parts have no discarded window) and each of
p and sigma, two z-scores from the run file's own series (samples.steady, stats.estimate):

- ``z12``: the first against the second half of the kept samples, (m1 - m2) / sqrt(e1^2 + e2^2).
  A drift inside the kept window, or errors too small, make its spread exceed the null's.
- ``zd``: the discarded first 20 % against the kept rest. A transient that outlasts the discard
  after the step down from the larger rate (stresses relaxing downward) makes it positive.

The null is measured, not assumed: each run's halves are replayed as AR(1) series with the run's
own autocorrelation time and sample count (``--null`` replicas each), through the same estimator,
so that the noise of estimated errors on short halves is in it. Printed per observable and rate:
the runs, rms z12 of the data and of the null, mean and rms of zd.

    python benchmarks/stationarity.py [data/vot2016-n4096/store] [--rate-max 1e-3] [--null 20]

Issue 39 (item 4) asked whether a transient outlasts the discard near phi_J at low rates, or the
errors there are too small. On the shipped N = 4096 store (2026-12-24, ``--null 10``, 4 s):
- no transient: mean zd is -0.6 to +0.5 at every rate, and at the low rates (<= 1.78e-5) it is
  negative (the discarded window lower than the rest), the opposite of stresses still relaxing
  from the larger rate;
- errors a little small, at all rates alike: rms z12 1.33 over 408 halves against the null's 1.18
  (single-run errors about 13 % too small); at 1.78e-5 0.86 (p) and 1.08 (sigma) against 1.11 and
  1.07, honest there. So neither explains an independent chain 13-15 % above the seeds' mean at
  1.78e-5: that is realisation scatter beyond what two or three seeds measure.
"""

from __future__ import annotations

import argparse
import collections
from pathlib import Path

import numpy as np

from bagnoldwf import samples, stats, store


def _estimate(x):
    try:
        return stats.estimate(x)
    except ValueError:  # too few samples for an error
        return None


def _z(a, b) -> float:
    return (a.mean - b.mean) / np.hypot(a.err, b.err) if a and b else np.nan


def _ar1(n: int, tau: float, rng) -> np.ndarray:
    """An AR(1) series of n samples whose integrated autocorrelation time is tau (in samples)."""
    rho = (2 * tau - 1) / (2 * tau + 1) if tau > 0.5 else 0.0
    x = np.empty(n)
    x[0] = rng.standard_normal()
    noise = rng.standard_normal(n) * np.sqrt(1 - rho**2)
    for i in range(1, n):
        x[i] = rho * x[i - 1] + noise[i]
    return x


def scores(root: Path, rate_max: float, n_null: int, seed: int = 1):
    """(observable, rate) -> list of (z12, zd, null z12 values) over the store's first parts."""
    rng = np.random.default_rng(seed)
    out = collections.defaultdict(list)
    for f in sorted((root / "runs").glob("*.h5")):
        a = store.read_attrs(f)
        if a["param_part"] != 1 or a["param_rate"] > rate_max:
            continue
        s = store.read_series(f)
        keep = samples.steady(s, a["param_discard"])
        kept = np.flatnonzero(keep)
        half = len(kept) // 2
        for name, x in (("p", samples.pressure(s)), ("sigma", samples.shear_stress(s))):
            e1, e2 = _estimate(x[kept[:half]]), _estimate(x[kept[half:]])
            ek, ed = _estimate(x[keep]), _estimate(x[~keep])
            if not (e1 and e2 and ek):
                continue
            null = []
            for _ in range(n_null):
                y = _ar1(len(kept), ek.tau, rng)
                null.append(_z(_estimate(y[:half]), _estimate(y[half:])))
            out[(name, float(a["param_rate"]))].append((_z(e1, e2), _z(ed, ek), null))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("store", nargs="?", default="data/vot2016-n4096/store")
    ap.add_argument("--rate-max", type=float, default=1e-3)
    ap.add_argument("--null", type=int, default=20, help="AR(1) replicas per run for the null")
    a = ap.parse_args()
    by = scores(Path(a.store), a.rate_max, a.null)
    print(f"{a.store}: first parts, kept samples' halves and the discarded 20 %")
    print(
        f"{'obs':5s} {'rate':>8s} {'runs':>4s} {'rms z12':>8s} {'null':>5s} {'mean zd':>8s} {'rms zd':>7s}"
    )
    for (name, rate), rows in sorted(by.items()):
        z12 = np.array([r[0] for r in rows])
        zd = np.array([r[1] for r in rows])
        zd = zd[np.isfinite(zd)]
        null = np.array([v for r in rows for v in r[2]])
        null = null[np.isfinite(null)]
        print(
            f"{name:5s} {rate:8.2e} {len(rows):4d} {np.sqrt(np.mean(z12**2)):8.2f} "
            f"{np.sqrt(np.mean(null**2)):5.2f} {np.mean(zd) if zd.size else np.nan:+8.2f} "
            f"{np.sqrt(np.mean(zd**2)) if zd.size else np.nan:7.2f}"
        )
    z12 = np.array([r[0] for rows in by.values() for r in rows])
    null = np.array([v for rows in by.values() for r in rows for v in r[2]])
    null = null[np.isfinite(null)]
    print(f"all: rms z12 {np.sqrt(np.mean(z12**2)):.2f} against the null's "
          f"{np.sqrt(np.mean(null**2)):.2f} ({z12.size} halves, {null.size} null pairs)")  # fmt: skip


if __name__ == "__main__":
    main()
