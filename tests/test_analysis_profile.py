"""The omega/z profile (analysis.profile) that widens the bootstrap intervals of a corrections fit."""

import numpy as np
import pytest
from bagnold_analysis import fit_scaling
from bagnold_analysis.scaling.bootstrap import bootstrap_fit
from bagnold_analysis.scaling.profile import LEVEL, omega_profile, penalised_chi2
from bagnold_analysis.scaling.result import OMEGA_Z_OPEN
from bagnold_analysis.validation.coverage import WEAK
from bagnold_analysis.validation.synthetic import synthetic_table

N_BOOT = 20


@pytest.fixture(scope="module")
def strong():
    return fit_scaling(synthetic_table(seed=41), "p", "corrections", rate_max=1e-4, x_max=0.4)


@pytest.fixture(scope="module")
def weak():
    t = synthetic_table(WEAK, seed=10_001)
    return fit_scaling(t, "p", "corrections", rate_max=1e-5, x_max=0.3)


def test_profile_walks_both_ways_from_the_best_fit(strong):
    p = omega_profile(strong)
    w = strong.value("omega_z")
    assert p.omega_z.min() < w < p.omega_z.max()
    assert p.delta_chi2.min() == 0.0 and np.all(p.delta_chi2 >= 0)
    # each point is a refit at its omega/z: the best fit's own point has Delta chi^2 ~ 0
    assert p.delta_chi2[int(np.argmin(np.abs(p.omega_z - w)))] < 1e-6
    lo, hi = p.omega_z_interval()
    assert lo < w < hi and p.open_ends() == []
    # a resolved correction: the profile interval agrees with the covariance error (Gaussian)
    assert 0.5 * (hi - lo) == pytest.approx(strong.error("omega_z"), rel=0.35)
    assert penalised_chi2(strong.spec, strong.params, strong.chi2) >= strong.chi2


def test_bootstrap_interval_is_joined_with_the_profile(weak):
    b = bootstrap_fit(weak, N_BOOT, seed=2, workers=1)
    assert b.profile is not None
    d = b.to_dict()
    assert d["profile"]["points"] == b.profile.omega_z.size and d["profile"]["level"] == LEVEL
    # unresolved here: the intervals also span the leading fit's (not omega/z's: it has none)
    assert b.correction_resolved is False and b.spans_leading and d["spans_leading"] is True
    for k in ("phi_J", "q", "inv_znu", "omega_z", "beta"):
        blo, bhi = b.boot.interval(k)
        plo, phi = b.profile.span(k)
        llo, lhi = b.leading.interval(k) if k != "omega_z" else (blo, OMEGA_Z_OPEN)
        lo, hi = b.interval(k)
        assert lo == min(blo, plo, llo) and hi == max(bhi, phi, lhi), k
        assert d[f"{k}_err"] == pytest.approx(0.5 * (hi - lo)), k
    plain = bootstrap_fit(weak, N_BOOT, seed=2, workers=1, profile=False)
    assert plain.profile is None
    np.testing.assert_array_equal(plain.boot.samples, b.boot.samples)
    assert weak.leading is not None and not weak.spans_leading  # covariance errors: untouched


def test_a_resolved_correction_keeps_its_own_intervals(strong):
    b = bootstrap_fit(strong, N_BOOT, seed=2, workers=1)
    assert b.correction_resolved and not b.spans_leading
    # resolved: the intervals are the bootstrap's own, the profile only describes omega/z
    for k in ("phi_J", "q", "omega_z", "beta"):
        assert b.interval(k) == b.boot.interval(k), k
    plo, phi = b.profile.span("phi_J")
    blo, bhi = b.boot.interval("phi_J")
    assert (phi - plo) < 1.5 * (bhi - blo)  # near-Gaussian: the walk moves phi_J by <= rho sigma


def test_no_profile_where_omega_z_is_not_free():
    held = fit_scaling(synthetic_table(WEAK, seed=10_001), "p", "corrections", rate_max=1e-5,
                       x_max=0.3, fixed={"omega_z": 0.45})  # fmt: skip
    assert omega_profile(held) is None
    lead = fit_scaling(synthetic_table(seed=41), "p", "leading", rate_max=1e-4, x_max=0.4)
    assert omega_profile(lead) is None
