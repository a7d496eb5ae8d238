"""The prior on f2's exponent (fit.F2_PRIOR): it keeps a weakly resolved correction away from the
minima where f2 collapses onto a few points, and it leaves chi^2 and its p-value to the data."""

import numpy as np
import pytest
from bagnold_analysis import fit_scaling
from bagnold_analysis.errors import AnalysisError
from bagnold_analysis.scaling.models import corrections_form, scaling_variable
from bagnold_analysis.validation.coverage import WEAK
from bagnold_analysis.validation.synthetic import synthetic_table


@pytest.fixture(scope="module")
def weak_narrow():
    """A weak-correction table cut to the true window (rate <= 1e-5, |x_true| <= 0.3): seed
    10003 is one whose plain fit, with omega/z held at the truth, ends at b_0 ~ 1e-14."""
    t = synthetic_table(WEAK, seed=10_003)
    x = scaling_variable(t.phi.values, t.rate.values, WEAK.phi_J, WEAK.inv_znu)
    return t[(np.abs(x) <= 0.3) & (t.rate <= 1e-5 * (1 + 1e-9))].reset_index(drop=True)


def _fit(table, prior):
    return fit_scaling(table, "p", "corrections", fixed={"omega_z": WEAK.omega_z}, f2_prior=prior)


def test_prior_keeps_f2_a_smooth_scaling_function(weak_narrow):
    plain, pen = _fit(weak_narrow, 0), _fit(weak_narrow, 1.0)
    assert plain.converged and pen.converged
    # without the prior f2 collapses: b_0 vanishes and its exponent runs to hundreds
    assert abs(plain.value("b0")) < 1e-3 and max(abs(plain.value(f"b{n}")) for n in (1, 2, 3)) > 50
    # with it f2 stays O(1) across the window and phi_J comes back within its error of the truth
    assert pen.value("b0") > 0.3 and all(abs(pen.value(f"b{n}")) < 5 for n in (1, 2, 3))
    assert abs(pen.value("phi_J") - WEAK.phi_J) < pen.error("phi_J")
    # ... while the collapsed fit is the leading one in disguise: its phi_J error has shrunk to
    # the leading form's and the truth lies outside it
    assert plain.error("phi_J") < 0.7 * pen.error("phi_J")
    assert abs(plain.value("phi_J") - WEAK.phi_J) > 1.5 * plain.error("phi_J")


def test_chi2_counts_the_data_only(weak_narrow):
    f = _fit(weak_narrow, 1.0)
    d = f.as_dict()
    a = [d[f"a{n}"] for n in range(5)]
    b = [d[f"b{n}"] for n in range(4)]
    model = corrections_form(weak_narrow.phi, weak_narrow.rate, d["phi_J"], d["q"], d["inv_znu"],
                             d["omega_z"], a, b)  # fmt: skip
    chi2 = float(np.sum(((model - weak_narrow.p) / weak_narrow.p_err) ** 2))
    assert f.chi2 == pytest.approx(chi2, rel=1e-9)
    assert f.dof == f.n_points - f.n_free


def test_prior_zero_is_the_plain_fit_and_bad_widths_are_refused(weak_narrow):
    assert _fit(weak_narrow, 0).chi2 == _fit(weak_narrow, None).chi2
    for bad in (-1.0, np.inf, np.nan):
        with pytest.raises(AnalysisError, match="f2_prior"):
            _fit(weak_narrow, bad)
