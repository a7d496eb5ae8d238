"""Time the full window scan of issue 5: p and sigma, leading and corrections forms,
5 rate_max x 4 x_max (80 fits) on a seeded synthetic table like Fig. 1. Target: < 60 s.

Run: .venv/bin/python benchmarks/bench_analysis_scan.py
"""

import time

from bagnold_analysis.scaling.scan import scan
from bagnold_analysis.validation.synthetic import synthetic_table

RATE_MAX = (1e-4, 3e-5, 1e-5, 3e-6, 1e-6)
X_MAX = (0.15, 0.2, 0.3, 0.4)
BUDGET_S = 60.0


def main() -> None:
    table = synthetic_table(seed=1)
    t0 = time.perf_counter()
    res = scan(table, rate_max=RATE_MAX, x_max=X_MAX)
    dt = time.perf_counter() - t0
    n_conv = sum(f.converged for f in res.fits)
    print(f"rows={len(table)} fits={len(res.fits)} converged={n_conv}")
    print(f"full scan: {dt:.1f} s (budget {BUDGET_S:.0f} s, ratio {dt / BUDGET_S:.2f})")
    for line in res.verdict["summary"]:
        print("  " + line)


if __name__ == "__main__":
    main()
