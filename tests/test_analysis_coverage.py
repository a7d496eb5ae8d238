"""Coverage of the 68 % bootstrap intervals on seeded synthetic replicas (issue 13, item 3).

The full study (slow) fits 100 replicas per (correction strength, window) and requires every
checked parameter to be covered in 60-76 % of them: that band is +-1.7 binomial sigma around 68 %
for n = 100. The weak correction in the narrow window is a measured, documented limit of the
estimator (see :mod:`bagnold_analysis.coverage`): there the test asserts that the output says so
(the under-coverage warning) and that the limit is still there, so that a fix shows up as a
failure asking for the warning and this test to be updated.

The default suite runs a small version (strong correction, broad window: the case that must be
in the band) whose lower bound is the 0.1 % binomial quantile for its n at the coverage that a
percentile interval of only ``BOOT_SMALL`` replicas has: the 15.9/84.1 % quantiles of m draws
enclose on average 0.683 (m - 1)/(m + 1) of the distribution (0.60 for m = 16), not 0.68.
It fails on a broken interval (e.g. the covariance of a degenerate fit, or a bootstrap that forgot
the noise: coverage ~0), not by chance (P(k < 2 of 12) = 3e-4 per parameter, <= 1.5e-3 for all five).
"""

import pytest
from bagnold_analysis.coverage import CHECKED, TRUTHS, TWO_STAGE, WINDOWS, coverage
from scipy.stats import binom

N_SMALL, BOOT_SMALL = 12, 16
P_SMALL = 0.683 * (BOOT_SMALL - 1) / (BOOT_SMALL + 1)
SMALL_LOW = binom.ppf(1e-3, N_SMALL, P_SMALL) / N_SMALL  # 2 of 12 for p = 0.60
N_FULL, BOOT_FULL = 100, 50
FULL_LOW, FULL_HIGH = 0.60, 0.76
# Windows where omega/z is unresolved in most replicas and the estimator is biased along its
# degeneracy (coverage.py docstring; measured at 100 x 30: weak/narrow 0.18-0.44 with 10 % resolved,
# strong/narrow 0.56-0.61 with 38 % resolved). Value: whether phi_J's coverage must still be
# below the band (the weak/narrow limit is far from it; strong/narrow sits at its edge).
# With omega/z from the broad window (TWO_STAGE, measured at 100 x 30): strong/narrow 0.64-0.73,
# in the band; weak/narrow 0.29-0.40 (omega/z resolved in the broad window in 67 % of replicas).
KNOWN_UNDERCOVER = {
    ("weak", "narrow"): True,
    ("strong", "narrow"): False,
    ("weak", "narrow<-broad"): True,
}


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
    if (strength, window) in KNOWN_UNDERCOVER:
        # the user is told: every fit with an unresolved correction carries UNDERCOVER_WARNING,
        # and most single-window fits here are such fits (a two-stage fit says its measured
        # coverage in its omega/z note: fit.omega_z_note) ...
        assert r["warned"] == pytest.approx(1 - r["resolved"]), r
        assert window in TWO_STAGE or r["warned"] >= 0.5, r
        # ... and the weak/narrow limit is real: if phi_J reaches the band, the estimator has been
        # fixed and the warning, the coverage docstring and this branch must go
        if KNOWN_UNDERCOVER[(strength, window)]:
            assert r["phi_J"] < FULL_LOW, r
        return
    for k in CHECKED:
        assert FULL_LOW <= r[k] <= FULL_HIGH, (k, r)
