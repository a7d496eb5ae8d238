"""Coverage of the 68 % bootstrap intervals on seeded synthetic replicas (issue 13, item 3).

The full study (slow) fits 100 replicas per (correction strength, window) and requires every
checked parameter to be covered in 60-76 % of them: that band is +-1.7 binomial sigma around 68 %
for n = 100. Every case must be in it, the weak correction in the narrow window too (measured
at 100 x 30: 0.68-0.75; see :mod:`bagnold_analysis.validation.coverage` for what it took), and the fits
whose correction the bootstrap does not resolve must say what that means (the warning).

The default suite runs a small version (strong correction, broad window: the case that must be
in the band) whose lower bound is the 0.1 % binomial quantile for its n at the coverage that a
percentile interval of only ``BOOT_SMALL`` replicas has: the 15.9/84.1 % quantiles of m draws
enclose on average 0.683 (m - 1)/(m + 1) of the distribution (0.60 for m = 16), not 0.68.
It fails on a broken interval (e.g. the covariance of a degenerate fit, or a bootstrap that forgot
the noise: coverage ~0), not by chance (P(k < 2 of 12) = 3e-4 per parameter, <= 1.5e-3 for all five).
"""

import pytest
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
from scipy.stats import binom

N_SMALL, BOOT_SMALL = 12, 16
P_SMALL = 0.683 * (BOOT_SMALL - 1) / (BOOT_SMALL + 1)
SMALL_LOW = binom.ppf(1e-3, N_SMALL, P_SMALL) / N_SMALL  # 2 of 12 for p = 0.60
N_FULL, BOOT_FULL = 100, 30  # as benchmarks/bench_analysis_coverage.py 100 30 measured
FULL_LOW, FULL_HIGH = 0.60, 0.76


def test_small_coverage_strong_broad():
    r = coverage("strong", "broad", N_SMALL, BOOT_SMALL)
    assert r["converged"] >= 0.9, r
    for k in CHECKED:
        assert SMALL_LOW <= r[k] <= 1.0, (k, SMALL_LOW, r)


@pytest.mark.slow
@pytest.mark.parametrize("window", [*WINDOWS, *TWO_STAGE])
@pytest.mark.parametrize("strength", list(TRUTHS))
def test_full_coverage(strength, window):
    r = coverage(strength, window, N_FULL, BOOT_FULL)
    assert r["converged"] >= 0.9, r
    # the user is told: every fit with an unresolved correction carries the warning
    assert r["warned"] == pytest.approx(1 - r["resolved"]), r
    for k in CHECKED:
        assert FULL_LOW <= r[k] <= FULL_HIGH, (k, r)


# ----------------------------------------------------------------------------- issue 27

N_CAMPAIGN, BOOT_CAMPAIGN = 16, 16
P_CAMPAIGN = 0.683 * (BOOT_CAMPAIGN - 1) / (BOOT_CAMPAIGN + 1)
CAMPAIGN_LOW = binom.ppf(1e-3, N_CAMPAIGN, P_CAMPAIGN) / N_CAMPAIGN  # 4 of 16


def test_small_campaign_coverage_with_and_without_the_new_terms():
    """Tables with a realisation scatter and a finite-size correction: with both terms the
    intervals cover (each parameter above the 0.1 % binomial quantile of the nominal level);
    without them phi_J's intervals cover far less: measured at 100 x 30, 0.73 with both, 0.00
    with neither (the second assertion allows 4 of 16)."""
    both = campaign_coverage("both", N_CAMPAIGN, BOOT_CAMPAIGN, workers=1)
    neither = campaign_coverage("neither", N_CAMPAIGN, BOOT_CAMPAIGN, workers=1)
    assert both["converged"] == neither["converged"] == 1.0
    for k in CAMPAIGN_CHECKED:
        assert CAMPAIGN_LOW <= both[k] <= 1.0, (k, both)
    assert neither["phi_J"] <= 0.25, (neither, both)
    assert both["n_excluded"] > 0 == neither["n_excluded"]


@pytest.mark.slow
@pytest.mark.parametrize("rules", list(CAMPAIGN_RULES))
def test_full_campaign_coverage(rules):
    """100 tables (benchmarks/bench_analysis_coverage.py --campaign 100 30): both terms in the
    band for every parameter; each term off visibly below it for phi_J or beta."""
    r = campaign_coverage(rules, N_FULL, BOOT_FULL)
    if rules == "both":
        for k in CAMPAIGN_CHECKED:
            assert FULL_LOW <= r[k] <= FULL_HIGH, (k, r)
    else:
        assert min(r["phi_J"], r["beta"]) < 0.45, r
