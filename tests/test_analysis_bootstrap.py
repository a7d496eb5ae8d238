"""Bootstrap errors and the status fields of issue 13: every parameter has an interval, a converged
fit always has errors, a degenerate correction gives wide finite errors, seeds reproduce."""

import numpy as np
import pytest
from bagnold_analysis import fit_scaling
from bagnold_analysis.scaling.bootstrap import bootstrap_fit
from bagnold_analysis.scaling.result import DERIVED, OMEGA_Z_OPEN, P_ACCEPT, RESOLVED_SIGMA
from bagnold_analysis.validation.synthetic import TruthParameters, synthetic_table

CORE = ("phi_J", "q", "inv_znu", "omega_z")
N_BOOT = 30  # enough for a 68 % interval good to ~15 % in width, cheap in the default suite


@pytest.fixture(scope="module")
def strong():
    t = synthetic_table(seed=41)
    return fit_scaling(t, "p", "corrections", rate_max=1e-4, x_max=0.4)


@pytest.fixture(scope="module")
def boot(strong):
    return bootstrap_fit(strong, N_BOOT, seed=3, workers=1)


def test_every_parameter_and_exponent_has_an_interval(boot):
    d = boot.to_dict()
    assert d["errors"] == "bootstrap" and d["bootstrap"]["n"] == N_BOOT
    assert d["bootstrap"]["failed_fraction"] == 0.0
    for k in CORE + DERIVED:
        lo, hi, e = d[f"{k}_lo"], d[f"{k}_hi"], d[f"{k}_err"]
        assert None not in (lo, hi, e), k
        assert lo < hi and e == pytest.approx((hi - lo) / 2), k
    for k, v in d["coefficients"].items():
        assert v is not None, k


def test_bootstrap_matches_covariance_in_the_linear_regime(strong, boot):
    """A strongly resolved correction in a broad window is nearly linear: both error kinds agree
    within the ~15 % sampling error of a 30-replica interval (tolerance 40 %)."""
    for k in CORE + ("beta",):
        assert boot.error(k) == pytest.approx(strong.error(k), rel=0.4), k
    assert strong.to_dict()["errors"] == "covariance"


def test_seeded_and_independent_of_the_number_of_processes(strong, boot):
    again = bootstrap_fit(strong, N_BOOT, seed=3, workers=2)
    np.testing.assert_array_equal(again.boot.samples, boot.boot.samples)
    other = bootstrap_fit(strong, N_BOOT, seed=4, workers=1)
    assert not np.array_equal(other.boot.samples, boot.boot.samples)


def test_status_fields_mean_one_thing_each(strong):
    d = strong.to_dict()
    assert d["converged"] is True and d["correction_resolved"] is True
    assert d["acceptable"] is (d["chi2_pvalue"] >= P_ACCEPT)
    assert strong.value("omega_z") > RESOLVED_SIGMA * strong.error("omega_z")
    lead = fit_scaling(synthetic_table(seed=41), "p", "leading", rate_max=1e-4, x_max=0.4)
    assert lead.converged and not lead.acceptable  # the leading form fails there (p-value)
    assert lead.to_dict()["correction_resolved"] is None and lead.to_dict()["q_err"] is not None


def test_degenerate_correction_reports_wide_finite_errors():
    """No correction in the data (b = 0): omega/z is undetermined. The fit must still converge
    and carry errors, finite for every parameter, wide for omega/z, and not excluding the truth.

    With the f2 prior the covariance fit of this table settles at omega/z ~ 0.07, where the
    correction mimics a shift of q and 1/z nu, and its linearised error calls that resolved; the
    bootstrap does not, and its intervals then span the leading fit's (``spans_leading``)."""
    truth = TruthParameters(b_p=(0.0, 0.0, 0.0, 0.0))
    t = synthetic_table(truth, seed=43)
    lead = fit_scaling(t, "p", "leading", rate_max=1e-4, x_max=0.4)
    r = fit_scaling(t, "p", "corrections", rate_max=1e-4, x_max=0.4, leading=lead)
    assert r.converged, r.message
    d = r.to_dict()
    assert all(d[f"{k}_err"] is not None and np.isfinite(d[f"{k}_err"]) for k in CORE)
    b = bootstrap_fit(r, N_BOOT, seed=1, workers=1)
    db = b.to_dict()
    assert db["bootstrap"]["failed_fraction"] < 0.1  # a replica needs a minimum, not a covariance
    assert all(db[f"{k}_err"] is not None and np.isfinite(db[f"{k}_err"]) for k in CORE)
    assert b.correction_resolved is False and "not resolved" in b.message and b.spans_leading
    lo, hi = b.interval("omega_z")
    assert hi - lo > 0.5 and hi == OMEGA_Z_OPEN  # undetermined: open towards the leading form
    for k in ("phi_J", "q", "inv_znu"):
        lo, hi = b.interval(k)
        assert lo - 2 * b.error(k) <= getattr(truth, k) <= hi + 2 * b.error(k), k
        assert b.error(k) >= 0.9 * lead.error(k), k  # never narrower than without omega/z


def test_not_converged_fit_is_returned_unchanged_and_has_no_errors():
    t = synthetic_table(seed=41)
    r = fit_scaling(t, "p", "corrections", rate_max=2e-8, bootstrap=10)
    assert not r.converged and r.boot is None
    # no errors at all, and the skipped bootstrap says so and why (issue 30 item 12)
    assert r.to_dict()["phi_J_err"] is None and r.to_dict()["errors"] == "none"
    assert "bootstrap of 10 replicas skipped: the fit did not converge" in r.bootstrap_skipped


def test_omega_z_from_a_broader_window_carries_its_distribution(boot):
    """A narrow window holds omega/z at the broad window's corrections fit (fit_scaling's
    omega_z_from): omega/z has the broad interval, and its spread widens phi_J's interval over
    that of the same fit with omega/z held at one value."""
    t = synthetic_table(seed=41)
    kw = dict(rate_max=1e-5, x_max=0.3, bootstrap=N_BOOT, seed=3, workers=1)
    two = fit_scaling(t, "p", "corrections", omega_z_from=boot, **kw)
    point = fit_scaling(t, "p", "corrections", fixed={"omega_z": boot.value("omega_z")}, **kw)
    assert two.converged and two.fixed == ("omega_z",)
    assert two.value("omega_z") == boot.value("omega_z")
    # its replicas drew the source's bootstrap values (the source's interval also joins its profile)
    assert two.interval("omega_z") == pytest.approx(boot.boot.interval("omega_z"))
    assert any("omega/z held at" in w for w in two.warnings)
    lo2, hi2 = two.interval("phi_J")
    lo1, hi1 = point.interval("phi_J")
    assert hi2 - lo2 > hi1 - lo1
    # without a bootstrap the covariance error of omega/z is the source's, not zero
    cov = fit_scaling(t, "p", "corrections", rate_max=1e-5, x_max=0.3, omega_z_from=boot)
    assert cov.error("omega_z") == pytest.approx(boot.error("omega_z"))


def test_omega_z_from_refuses_what_it_cannot_mean(boot):
    from bagnold_analysis import AnalysisError

    t = synthetic_table(seed=41)
    with pytest.raises(AnalysisError, match="corrections form only"):
        fit_scaling(t, "p", "leading", omega_z_from=boot)
    with pytest.raises(AnalysisError, match="both fixed"):
        fit_scaling(t, "p", "corrections", fixed={"omega_z": 0.3}, omega_z_from=boot)
    lead = fit_scaling(t, "p", "leading", rate_max=1e-4)
    with pytest.raises(AnalysisError, match="converged corrections fit"):
        fit_scaling(t, "p", "corrections", omega_z_from=lead)


def test_each_replica_redraws_the_realisation_scatter_from_its_confidence_distribution():
    """Known truth (issue 39, item 5): a replica draws each cell's relative scatter s* from the
    cell's confidence distribution before the offsets, so over the replicas the scatter each one
    carries has the cell's own 68 % interval [s_lo, s_hi]. A replica that kept the fitted s would
    carry s in every replica (a spread of a few % from the offsets' sampling alone)."""
    import pandas as pd
    from bagnold_analysis.scaling.bootstrap import _draw
    from bagnold_analysis.table.load import ObservableData
    from bagnold_analysis.table.realisations import measure

    rng = np.random.default_rng(7)  # one cell: 5 state points x 2 seeds, 8 % scatter, dof 5
    mu = np.repeat(np.linspace(1.0, 2.0, 5), 2)
    cells = pd.DataFrame({"N": 1024.0, "phi": np.repeat(np.linspace(0.84, 0.844, 5), 2),
                          "rate": 1e-5, "p": mu * (1 + 0.08 * rng.standard_normal(10)),
                          "p_err": 1e-4 * mu})  # fmt: skip
    term = measure(cells, "p")
    (cell,) = term.cells
    assert cell.dof == 5 and 0 < cell.lo < cell.s < cell.hi
    n = 800  # rows of that cell in one replica: its s* is read off them to ~2.5 %
    ones = np.ones(n)
    data = ObservableData("p", 0.842 * ones, 1e-5 * ones, ones, np.hypot(1e-4, cell.s) * ones,
                          0, N=1024.0 * ones, noise=1e-4 * ones, rel=cell.s * ones,
                          cell=np.zeros(n, int))  # fmt: skip
    draws = np.random.default_rng(11)
    carried = [np.sqrt(max(np.mean((_draw(data, term, draws) - 1.0) ** 2) - 1e-8, 0.0))
               for _ in range(600)]  # fmt: skip
    lo, hi = np.quantile(carried, [0.1587, 0.8413])
    assert lo == pytest.approx(cell.lo, rel=0.2) and hi == pytest.approx(cell.hi, rel=0.2)
