"""``correction_needed``: a resolved omega/z that the leading form does without (scaling.result).

With a weak correction in a narrow window the iterated |x| selection can settle on a branch with a
small 1/z nu, more points and a small omega/z that the bootstrap resolves (coverage.WEAK,
table 10_000: omega/z 0.14 +- 0.03, q 0.37, truth 0.45 and 0.42), while the leading fit of the
same window describes the data as well. Such a fit must say so (its intervals stay the
bootstrap's: joining the leading fit's made the weak/narrow intervals over-cover); a strong
correction in the same window stays needed.
"""

import numpy as np
import pytest
from bagnold_analysis import fit_scaling
from bagnold_analysis.scaling.bootstrap import UNNEEDED_WARNING, UNRESOLVED_WARNING, bootstrap_fit
from bagnold_analysis.scaling.result import NEEDED_GAIN, RESOLVED_SIGMA
from bagnold_analysis.validation.coverage import STRONG, WEAK, WINDOWS
from bagnold_analysis.validation.synthetic import synthetic_table

RATE_MAX, X_MAX = WINDOWS["narrow"]


def _fit(truth, seed):
    t = synthetic_table(truth, seed=seed)
    return fit_scaling(t, "p", "corrections", rate_max=RATE_MAX, x_max=X_MAX)


@pytest.fixture(scope="module")
def weak():
    return _fit(WEAK, 10_000)


def test_gain_is_the_chi2_dof_difference_in_its_scatter(weak):
    lead = weak.leading
    assert lead is not None and lead.converged and lead.model == "leading"
    want = (lead.chi2_dof - weak.chi2_dof) / np.sqrt(2.0 / weak.dof)
    assert weak.correction_gain == pytest.approx(want)


def test_weak_branch_is_resolved_but_not_needed(weak):
    w, e = weak.value("omega_z"), weak.error("omega_z")
    assert weak.converged and w > RESOLVED_SIGMA * e  # the covariance resolves it ...
    assert weak.correction_resolved is True
    assert weak.correction_gain < NEEDED_GAIN  # ... the leading form fits as well
    assert weak.correction_needed is False and weak.correction_determined is False
    assert "leading form describes this window as well" in weak.message
    d = weak.to_dict()
    assert d["correction_needed"] is False and d["correction_determined"] is False
    assert d["needed_gain"] == NEEDED_GAIN and d["correction_gain"] == pytest.approx(
        weak.correction_gain
    )


def test_unneeded_bootstrap_fit_warns_and_does_not_join_the_leading_fit(weak):
    b = bootstrap_fit(weak, 30, seed=0, workers=1)  # as coverage.py fits table 0
    assert b.correction_resolved and b.correction_determined is False
    assert UNNEEDED_WARNING in b.warnings and UNRESOLVED_WARNING not in b.warnings
    assert "quote the leading fit" in b.message
    # joining the leading fit for unneeded fits over-covered (0.77-0.91): the bootstrap's own,
    # joined with the omega/z profile's span only (issue 39)
    assert not b.spans_leading
    for k in ("phi_J", "q", "inv_znu", "beta", "omega_z"):
        (blo, bhi), (plo, phi) = b.boot.interval(k), b.profile.span(k)
        more = [p.span(k) for p in b.param_profiles.values()]  # a non-Gaussian phi_J, q, 1/znu's
        assert b.interval(k) == (min([blo, plo] + [m[0] for m in more]),
                                 max([bhi, phi] + [m[1] for m in more])), k  # fmt: skip


def test_strong_correction_is_needed():
    f = _fit(STRONG, 10_000)
    assert f.correction_resolved and f.correction_needed and f.correction_determined
    assert f.correction_gain > NEEDED_GAIN


def test_leading_form_has_no_such_status():
    t = synthetic_table(WEAK, seed=10_000)
    f = fit_scaling(t, "p", "leading", rate_max=RATE_MAX, x_max=X_MAX)
    assert f.correction_gain is None and f.correction_needed is None
    assert f.correction_determined is None and not f.spans_leading


@pytest.mark.parametrize("gain", [0.6, 0.9, 1.1, 1.5])
def test_needed_means_a_gain_above_one_scatter_of_chi2_dof(gain):
    """The threshold itself (issue 39, item 5): the suite's real fits have gains of -0.05 and 3.58,
    far from it on both sides, so a threshold of 0.5 or 2 would pass them. The measured weak
    branches that resolve a wrong omega/z reach gains of 0.9 (NEEDED_GAIN's comment): a gain of
    0.6 or 0.9 is not needed, 1.1 or 1.5 is."""
    from bagnold_analysis.scaling.result import FitResult

    def fit(model, names, chi2, n_free, leading=None):
        k = len(names)
        return FitResult("p", model, names, np.full(k, 0.5), np.zeros(k), np.zeros((k, k)),
                         chi2, 100, n_free, True, "converged", leading=leading)  # fmt: skip

    names = ("phi_J", "q", "inv_znu")
    lead = fit("leading", names, 1.2 * 95, 5)
    dof = 100 - 7
    chi2 = (lead.chi2_dof - gain * np.sqrt(2.0 / dof)) * dof
    corr = fit("corrections", names + ("omega_z",), chi2, 7, leading=lead)
    assert corr.correction_gain == pytest.approx(gain)
    assert corr.correction_needed is (gain > 1.0)
