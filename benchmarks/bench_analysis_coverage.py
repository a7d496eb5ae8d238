"""Coverage of the 68 % bootstrap intervals (issue 13): strong and weak correction, broad and narrow
window, and the narrow window with omega/z from the broad one (``narrow<-broad``), on seeded
synthetic replicas with a known truth. Target: 0.60-0.76 for every parameter.

With ``--campaign`` (issue 27): campaign-like tables with a realisation scatter and a finite-size
correction (bagnold_analysis.validation.coverage.campaign_coverage), fitted with both new terms, with one
of them off, and with neither. Measured (100 tables x 30 bootstrap replicas, 2 shared cores):

  both                 phi_J 0.73  q 0.73  inv_znu 0.61  beta 0.63   (148 s)
  no finite-size rule  phi_J 0.00  q 0.12  inv_znu 0.50  beta 0.40
  no realisation term  phi_J 0.13  q 0.24  inv_znu 0.22  beta 0.17   (chi2_dof 15)
  neither              phi_J 0.00  q 0.01  inv_znu 0.15  beta 0.13

(the finite-size rule left out 98 rows per table: N = 1024 below ~3e-5; with 30 replicas a
percentile interval holds 0.683 x 29/31 = 0.64 of its distribution, not 0.68)

Run: .venv/bin/python benchmarks/bench_analysis_coverage.py [--campaign] [N_REPLICAS [N_BOOT]]
(default 100 replicas x 50 bootstrap replicas; about 10 min on 2 idle cores; --campaign with
100 x 30: about 6 min).
"""

import sys

from bagnold_analysis.validation.coverage import (
    CAMPAIGN_CHECKED,
    CAMPAIGN_RULES,
    CHECKED,
    TRUTHS,
    TWO_STAGE,
    WINDOWS,
    campaign_coverage,
    coverage,
)

LOW, HIGH = 0.60, 0.76


def campaign(n: int, n_boot: int) -> None:
    """Every rule set of CAMPAIGN_RULES; only "both" must be in the band."""
    for rules in CAMPAIGN_RULES:
        r = campaign_coverage(rules, n, n_boot)
        cells = "  ".join(f"{k}={r[k]:.2f}" for k in CAMPAIGN_CHECKED)
        band = all(LOW <= r[k] <= HIGH for k in CAMPAIGN_CHECKED)
        print(f"{rules:20s} n={n} boot={n_boot}  {cells}  converged={r['converged']:.2f} "
              f"excluded={r['n_excluded']:.0f} chi2_dof={r['chi2_dof']:.2f} ({r['seconds']:.0f} s)"
              f"{'' if rules != 'both' else ('  in band' if band else '  OUTSIDE the band')}",
              flush=True)  # fmt: skip


def main() -> None:
    args = [a for a in sys.argv[1:] if a != "--campaign"]
    n = int(args[0]) if args else 100
    n_boot = int(args[1]) if len(args) > 1 else (30 if "--campaign" in sys.argv else 50)
    if "--campaign" in sys.argv:
        campaign(n, n_boot)
        return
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
