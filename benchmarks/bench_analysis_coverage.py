"""Coverage of the 68 % bootstrap intervals (issue 13): strong and weak correction, broad and narrow
window, and the narrow window with omega/z from the broad one (``narrow<-broad``), on seeded
synthetic replicas with a known truth. Target: 0.60-0.76 for every parameter.

Run: .venv/bin/python benchmarks/bench_analysis_coverage.py [N_REPLICAS [N_BOOT]]
(default 100 replicas x 50 bootstrap replicas; about 10 min on 2 idle cores).
"""

import sys

from bagnold_analysis.coverage import CHECKED, TRUTHS, TWO_STAGE, WINDOWS, coverage

LOW, HIGH = 0.60, 0.76


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 100
    n_boot = int(sys.argv[2]) if len(sys.argv) > 2 else 50
    bad = 0
    for strength in TRUTHS:
        for window in [*WINDOWS, *TWO_STAGE]:
            r = coverage(strength, window, n, n_boot)
            cells = "  ".join(f"{k}={r[k]:.2f}" for k in CHECKED)
            bad += sum(not LOW <= r[k] <= HIGH for k in CHECKED)
            print(
                f"{strength:6s} {window:6s} n={n} boot={n_boot}  {cells}  converged={r['converged']:.2f} "
                f"resolved={r['resolved']:.2f} warned={r['warned']:.2f} failed_replicas={r['failed_fraction']:.3f} "
                f"({r['seconds']:.0f} s)",
                flush=True,
            )
    cells = len(TRUTHS) * (len(WINDOWS) + len(TWO_STAGE)) * len(CHECKED)
    print(f"outside [{LOW}, {HIGH}]: {bad} of {cells}")


if __name__ == "__main__":
    main()
