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
        # and the spans of the profiles along a non-Gaussian phi_J, q or 1/znu, if any
        more = [p.span(k) for p in b.param_profiles.values()]
        lo, hi = b.interval(k)
        assert lo == min([blo, plo, llo] + [m[0] for m in more]), k
        assert hi == max([bhi, phi, lhi] + [m[1] for m in more]), k
        assert d[f"{k}_err"] == pytest.approx(0.5 * (hi - lo)), k
    plain = bootstrap_fit(weak, N_BOOT, seed=2, workers=1, profile=False)
    assert plain.profile is None
    np.testing.assert_array_equal(plain.boot.samples, b.boot.samples)
    assert weak.leading is not None and not weak.spans_leading  # covariance errors: untouched


def test_a_resolved_correction_joins_its_profile_but_not_the_leading_fit(strong):
    b = bootstrap_fit(strong, N_BOOT, seed=2, workers=1)
    assert b.correction_resolved and not b.spans_leading
    assert b.omega_z_verdict["verdict"] == "determined"
    # resolved: the bootstrap's interval joined with the profile's span (issue 39), no more
    for k in ("phi_J", "q", "omega_z", "beta"):
        (blo, bhi), (plo, phi) = b.boot.interval(k), b.profile.span(k)
        assert b.interval(k) == (min(blo, plo), max(bhi, phi)), k
    plo, phi = b.profile.span("phi_J")
    blo, bhi = b.boot.interval("phi_J")
    assert (phi - plo) < 1.5 * (bhi - blo)  # near-Gaussian: the walk moves phi_J by <= rho sigma


def test_no_profile_where_omega_z_is_not_free():
    held = fit_scaling(synthetic_table(WEAK, seed=10_001), "p", "corrections", rate_max=1e-5,
                       x_max=0.3, fixed={"omega_z": 0.45})  # fmt: skip
    assert omega_profile(held) is None
    lead = fit_scaling(synthetic_table(seed=41), "p", "leading", rate_max=1e-4, x_max=0.4)
    assert omega_profile(lead) is None


# ----------------------------------------------------------------------------- issue 39: the verdict


def _profile(omega, delta):
    from bagnold_analysis.scaling.profile import Profile

    omega = np.asarray(omega, float)
    return Profile(("omega_z",), omega, np.asarray(delta, float), omega[:, None])


@pytest.mark.parametrize(
    ("delta", "verdict", "bound"),
    [
        ([1.5, 0.4, 0.0, 0.5, 2.0], "determined", None),
        (
            [1.5, 0.4, 0.0, 0.5, 0.8],
            "bounded below",
            0.1 + (0.2 - 0.1) * (1 - 1.5**0.5) / (0.4**0.5 - 1.5**0.5),
        ),
        (
            [0.9, 0.4, 0.0, 0.5, 2.0],
            "bounded above",
            0.4 + 0.3 * (1 - 0.5**0.5) / (2**0.5 - 0.5**0.5),
        ),
        ([0.9, 0.4, 0.0, 0.5, 0.8], "not determined", None),
        ([3.0, 0.4, 0.0, 0.5, 2.0], "determined", None),
    ],
)
def test_the_verdict_asks_for_a_rise_of_one_on_both_sides(delta, verdict, bound):
    v = _profile([0.1, 0.2, 0.3, 0.4, 0.7], delta).verdict()
    assert v["verdict"] == verdict and v["text"].startswith(verdict)
    assert v["bound"] == (None if bound is None else pytest.approx(bound))


def test_a_rise_below_the_physical_range_is_the_prior_s_not_the_data_s():
    """Below OMEGA_Z_LINEAR only the f2 prior raises chi^2 (the correction merges with the
    leading amplitude through diverging coefficients): the low end is the last point above it."""
    from bagnold_analysis.scaling.profile import OMEGA_Z_LINEAR

    w = [0.5 * OMEGA_Z_LINEAR, 0.03, 0.1, 0.3, 1.0]
    assert _profile(w, [2.0, 0.6, 0.3, 0.0, 1.5]).verdict()["verdict"] == "bounded above"
    assert _profile(w, [2.0, 1.2, 0.3, 0.0, 1.5]).verdict()["verdict"] == "determined"


def test_no_correction_and_few_rates_is_not_called_determined():
    """Known truth: a table without any correction to scaling (f2 = 0) over 4 rates in one
    decade, where omega/z has nothing to be: the profile stays flat towards omega/z -> 0 and the
    verdict is not "determined" (measured over seeds 4-11: 6 of 8 "bounded above", 2
    "determined": the Delta chi^2 = 1 rule is a 68 % statement on each side). A bootstrap
    fit with such a profile is not resolved, whatever its replicas say."""
    from bagnold_analysis.validation.synthetic import LEADING_TRUTH, Sampling

    sampling = Sampling(rates=(1e-4, 5e-5, 2e-5, 1e-5))
    verdicts = []
    for seed in range(4, 12):
        f = fit_scaling(synthetic_table(LEADING_TRUTH, sampling, seed=seed), "p", "corrections",
                        x_max=0.4)  # fmt: skip
        assert f.converged, seed
        verdicts.append(omega_profile(f).verdict()["verdict"])
    assert verdicts.count("determined") <= 2, verdicts
    assert set(verdicts) <= {"determined", "bounded above", "bounded below", "not determined"}


@pytest.mark.parametrize("seed", [41, 42, 43])
def test_a_strong_correction_over_many_rates_is_determined(seed):
    """Known truth: omega/z = 0.45 with a strong f2 over rates 1e-4 ... 2e-8: determined, the
    interval about the fit's own omega/z."""
    f = fit_scaling(synthetic_table(seed=seed), "p", "corrections", rate_max=1e-4, x_max=0.4)
    v = omega_profile(f).verdict()
    lo, hi = omega_profile(f).omega_z_interval()
    assert v["verdict"] == "determined" and v["bound"] is None
    assert lo < f.value("omega_z") < hi and 0.3 < lo < hi < 0.7


def test_a_flat_valley_unresolves_a_bootstrap_fit():
    """Where the bootstrap resolves omega/z but the profile does not close, the fit is not
    resolved, not determined, says why, and its intervals span the profile and the leading fit."""
    import dataclasses

    from bagnold_analysis.scaling.bootstrap import _with_bootstrap_message

    f = fit_scaling(synthetic_table(seed=41), "p", "corrections", rate_max=1e-4, x_max=0.4)
    b = bootstrap_fit(f, N_BOOT, seed=2, workers=1)
    assert b.resolved_by_errors and b.correction_resolved and b.correction_determined
    o = np.argsort(b.profile.omega_z)
    flat = b.profile.delta_chi2.copy()
    flat[o[-1]] = min(flat[o[-1]], 0.5)  # the high end no longer rises by 1
    prof = dataclasses.replace(b.profile, delta_chi2=flat)
    open_ = _with_bootstrap_message(dataclasses.replace(b, profile=prof, warnings=()), f)
    assert open_.resolved_by_errors and open_.correction_resolved is False
    assert open_.correction_determined is False and open_.spans_leading
    assert open_.omega_z_verdict["verdict"] == "bounded below"
    assert "bounded below by" in open_.message and "not determined in this window" in open_.message
    d = open_.to_dict()
    assert d["omega_z_verdict"] == "bounded below" and d["profile"]["verdict"] == "bounded below"
    for k in ("phi_J", "beta"):
        lo, hi = open_.interval(k)
        assert lo <= min(open_.leading.interval(k)[0], prof.span(k)[0]), k
        assert hi >= max(open_.leading.interval(k)[1], prof.span(k)[1]), k


def test_a_fit_above_its_profile_s_minimum_is_started_again_or_not_determined():
    """Issue 39: the shipped N = 1024 corrections fit of p at rate_max 1e-3 quoted omega/z 4.65
    while its profile, 1.3 lower in chi2 near 0.27, was "determined" in [0.004, 0.42]. The fit
    now tries again from the profile's minimum (a free fit from there runs off: singular) and,
    still 1.3 above it, calls omega/z not determined and the correction unresolved."""
    from pathlib import Path

    from bagnold_analysis.scaling.choices import parse_phi_window
    from bagnold_analysis.scaling.profile import Profile, lower_minimum
    from bagnold_analysis.table.load import load_table

    table = load_table(Path(__file__).resolve().parents[1] / "data" / "vot2016-n1024" / "table.csv")
    lo, hi = parse_phi_window("auto", table)
    f = fit_scaling(table, "p", "corrections", rate_max=1e-3, x_max=0.4, phi_min=lo, phi_max=hi,
                    drop_invalid=True, bootstrap=4, seed=1, workers=1)  # fmt: skip
    assert f.profile.fit_excess > LEVEL
    v = f.omega_z_verdict
    assert v["verdict"] == "not determined" and "above its profile's minimum" in v["text"]
    assert f.correction_resolved is False and f.correction_determined is False
    # lower_minimum: the minimum's parameters only beyond the tolerance
    names = ("a", "omega_z")
    p = Profile(names + ("beta", "y", "a2", "omega_nu", "b"), np.array([0.3, 1.0]),
                np.array([0.0, 0.5]), np.array([[1.0, 0.3, 0, 0, 0, 0, 0], [2.0, 1.0, 0, 0, 0, 0, 0]]),
                fit_excess=0.5)  # fmt: skip
    assert list(lower_minimum(p, 0.01)) == [1.0, 0.3]
    assert lower_minimum(p, 1.0) is None


def test_a_non_gaussian_bootstrap_parameter_gets_its_own_profile():
    """Issue 39: a free parameter whose replicas are far from Gaussian (one run off along a valley,
    a skewed tail) gets the chi2 profile along itself, and every interval joins its span. The
    replicas are built here (which replicas run off depends on the CPU's last bits: on the
    shipped N = 4096 table the leading fit of p at 3.16e-5 had phi_J's skewed ~7 at 100 replicas
    on one CPU family and nothing beyond the limits at 40 on another); a bootstrap fit profiles
    exactly the parameters its own replicas make non-Gaussian."""
    from dataclasses import replace

    from bagnold_analysis.scaling.bootstrap import Bootstrap
    from bagnold_analysis.scaling.profile import PROFILED, non_gaussian, parameter_profiles
    from bagnold_analysis.scaling.result import DERIVED, with_derived

    rng = np.random.default_rng(0)
    assert not non_gaussian(rng.normal(size=200))
    assert non_gaussian(np.concatenate([rng.normal(size=199), [30.0]]))  # one replica run off
    fit = fit_scaling(synthetic_table(seed=3), "p", "leading", rate_max=1e-4, x_max=0.4)
    assert fit.converged
    theta = fit.params + rng.normal(size=(60, fit.params.size)) * fit.stderr
    i = fit.names.index("phi_J")
    theta[0, i] += 40 * fit.stderr[i]  # a replica off along the valley: phi_J alone non-Gaussian
    boot = Bootstrap(
        60, 0, fit.names + DERIVED, np.array([with_derived(t, fit.names) for t in theta]), 0
    )
    profs = parameter_profiles(fit, boot)
    assert "phi_J" in profs and set(profs) <= set(PROFILED)
    f = replace(fit, boot=boot, param_profiles=profs)
    prof = profs["phi_J"]
    assert prof.delta_chi2.max() > LEVEL  # the walk left the 68 % region
    for n in ("phi_J", "q", "beta"):
        plo, phi = prof.span(n)
        lo, hi = f.interval(n)
        assert lo <= plo + 1e-12 and phi - 1e-12 <= hi, n
    assert f.to_dict()["parameter_profiles"]["phi_J"]["points"] > 3
    b = bootstrap_fit(fit, 30, seed=1, workers=1)  # the same rule on the fit's own replicas
    want = {n for n in PROFILED if non_gaussian(b.boot.samples[:, b.boot.names.index(n)])}
    assert set(b.param_profiles) == want
