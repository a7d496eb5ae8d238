"""Scaling fits: recovery from seeded synthetic tables, the Sec. V A drift, selection, robustness."""

import numpy as np
import pytest
from bagnold_analysis import AnalysisError, fit_scaling
from bagnold_analysis.scaling.fit import select, window_mask
from bagnold_analysis.table.load import observable_data
from bagnold_analysis.validation.synthetic import TruthParameters, synthetic_table

TRUTH = TruthParameters()
CRITICAL = {"phi_J": TRUTH.phi_J, "q": TRUTH.q, "inv_znu": TRUTH.inv_znu, "omega_z": TRUTH.omega_z}
N_SIGMA = 3.0  # |fit - true| < 3 quoted standard errors: fails by chance ~0.3% per parameter


@pytest.fixture(scope="module")
def table():
    return synthetic_table(seed=11)


@pytest.mark.parametrize("seed", [11, 12])
@pytest.mark.parametrize("observable", ["p", "sigma"])
def test_corrections_fit_recovers_truth_within_quoted_errors(seed, observable):
    t = synthetic_table(seed=seed)
    r = fit_scaling(t, observable, "corrections", rate_max=1e-4, x_max=0.4)
    assert r.converged, r.message
    assert 0.5 < r.chi2_dof < 1.5
    for name, true in CRITICAL.items():
        assert abs(r.value(name) - true) < N_SIGMA * r.error(name), (
            name,
            r.value(name),
            r.error(name),
        )
    beta, beta_err = r.derived["beta"]
    assert abs(beta - TRUTH.beta) < N_SIGMA * beta_err


def test_leading_fit_drifts_with_rate_max(table):
    """Sec. V A: without the correction, phi_J rises and q, 1/z nu fall as rate_max shrinks,
    each by many standard errors, while chi2_dof becomes ~1 (a good-looking but biased fit)."""
    fits = [fit_scaling(table, "p", "leading", rate_max=rm, x_max=0.4) for rm in (1e-4, 1e-5, 1e-6)]
    assert all(f.converged for f in fits)
    v = {k: np.array([f.value(k) for f in fits]) for k in ("phi_J", "q", "inv_znu")}
    e = {k: np.array([f.error(k) for f in fits]) for k in ("phi_J", "q", "inv_znu")}
    assert np.all(np.diff(v["phi_J"]) > 0)
    assert np.all(np.diff(v["q"]) < 0)
    assert np.all(np.diff(v["inv_znu"]) < 0)
    for k in v:
        z = abs(v[k][-1] - v[k][0]) / np.hypot(e[k][-1], e[k][0])
        assert z > 5, (k, z)
    assert fits[0].chi2_dof > 2 and not fits[0].acceptable  # broad window: visibly bad
    assert fits[-1].chi2_dof < 1.5  # narrow window: looks good, still biased:
    assert abs(fits[-1].value("phi_J") - TRUTH.phi_J) > 1.5 * fits[-1].error("phi_J")


def test_selection_is_self_consistent(table):
    r = fit_scaling(table, "p", "leading", rate_max=1e-5, x_max=0.3)
    assert r.converged
    data = observable_data(table, "p")
    base = window_mask(data, rate_max=1e-5)
    again = select(data.phi, data.rate, base, r.value("phi_J"), r.value("inv_znu"), 0.3)
    if r.selection_stable:
        np.testing.assert_array_equal(again, r.selected)
    else:  # cycling over boundary points: the fit used exactly the points common to the cycle
        assert np.all(again | ~r.selected) or (again ^ r.selected).sum() <= 5
    assert r.n_points == r.selected.sum()
    x = (data.phi - r.value("phi_J")) / data.rate ** r.value("inv_znu")
    assert np.all(np.abs(x[r.selected]) <= 0.3 + 1e-9) or not r.selection_stable
    assert np.all(data.rate[r.selected] <= 1e-5 * (1 + 1e-9))


def test_window_mask_and_select_units():
    t = synthetic_table(seed=1)
    d = observable_data(t, "p")
    m = window_mask(d, rate_max=1e-6, phi_min=0.84, phi_max=0.844)
    assert m.any()
    assert np.all(d.rate[m] <= 1e-6) and np.all((d.phi[m] >= 0.84) & (d.phi[m] <= 0.844))
    assert not np.any(m & (d.rate > 1e-6))
    s = select(d.phi, d.rate, m, 0.842, 0.3, 0.2)
    x = (d.phi - 0.842) / d.rate**0.3
    np.testing.assert_array_equal(s, m & (np.abs(x) <= 0.2))
    np.testing.assert_array_equal(select(d.phi, d.rate, m, 0.842, 0.3, None), m)


def test_too_few_points_is_not_converged(table):
    small = table[table["rate"] >= 5e-5].iloc[::8]  # 10 rows for 13 parameters
    r = fit_scaling(small, "p", "corrections", x_max=None)
    assert not r.converged
    assert "too few" in r.message
    assert r.to_dict()["phi_J_err"] is None


def test_single_rate_gives_singular_fit_not_a_number():
    """With one rate, q and a0 are the same direction: the Jacobian is singular."""
    t = synthetic_table(seed=2)
    t = t[t["rate"] == 1e-5]
    r = fit_scaling(t, "p", "leading", x_max=None, start={"phi_J": 0.842, "inv_znu": 0.3})
    assert not r.converged
    assert "singular" in r.message
    d = r.to_dict()
    assert d["q_err"] is None and d["beta_err"] is None


def test_far_start_never_gives_a_confident_wrong_number(table):
    ref = fit_scaling(table, "p", "leading", rate_max=1e-5, x_max=0.4)
    for start in ({"phi_J": 0.90, "inv_znu": 2.0}, {"phi_J": 0.80, "inv_znu": 0.05, "q": 3.0}):
        r = fit_scaling(table, "p", "leading", rate_max=1e-5, x_max=0.4, start=start)
        if r.acceptable:  # allowed only if it found the same optimum
            assert abs(r.value("phi_J") - ref.value("phi_J")) < 3 * ref.error("phi_J")
        else:
            assert r.warnings


@pytest.mark.parametrize(
    "mutate, match",
    [
        (lambda t: t.assign(p=np.where(t.index == 3, np.nan, t["p"])), "NaN"),
        (lambda t: t.assign(p=np.where(t.index == 3, -1.0, t["p"])), "non-positive"),
        (lambda t: t.assign(p_err=np.where(t.index == 5, 0.0, t["p_err"])), "non-positive"),
        (lambda t: t.drop(columns=["p_err"]), "p_err"),
        (lambda t: t.assign(rate=np.where(t.index == 0, 0.0, t["rate"])), "rate"),
    ],
)
def test_bad_tables_raise_clear_errors(table, mutate, match):
    with pytest.raises(AnalysisError, match=match):
        fit_scaling(mutate(table.copy()), "p", "leading", x_max=0.4)


def test_drop_invalid_leaves_bad_rows_out_and_says_so(table):
    bad = table.copy()
    bad.loc[[3, 10], "p"] = np.nan
    r = fit_scaling(bad, "p", "leading", rate_max=1e-5, x_max=0.4, drop_invalid=True)
    assert r.converged
    assert r.n_dropped == 2 and any("dropped" in w for w in r.warnings)


def test_bad_arguments_raise(table):
    with pytest.raises(AnalysisError):
        fit_scaling(table, "mu", "leading")
    with pytest.raises(AnalysisError):
        fit_scaling(table, "p", "quadratic")
    with pytest.raises(AnalysisError):
        fit_scaling(table, "p", "leading", x_max=-1)
    with pytest.raises(AnalysisError):
        fit_scaling(table, "p", "leading", start={"nonsense": 1.0})


def test_log_model_with_fixed_theory_exponents(table):
    """App. B: q = 1/z nu = 0.4 (Otsuki-Hayakawa) held fixed; only phi_J, c1, c2, a_n vary."""
    r = fit_scaling(table, "p", "log", rate_max=1e-5, x_max=0.4, fixed={"q": 0.4, "inv_znu": 0.4})
    assert r.value("q") == 0.4 and r.value("inv_znu") == 0.4
    assert r.error("q") == 0.0 and set(r.fixed) == {"q", "inv_znu"}
    assert r.converged and np.isfinite(r.error("c1"))
    assert r.derived["beta"][0] == pytest.approx(4.0)


def test_to_dict_has_the_issue_keys(table):
    d = fit_scaling(table, "sigma", "corrections", rate_max=1e-4, x_max=0.4).to_dict()
    keys = "phi_J phi_J_err q q_err inv_znu inv_znu_err beta beta_err y y_err chi2_dof n_points converged omega_z omega_z_err"
    assert set(keys.split()) <= set(d)


def test_a_corrections_start_whose_linear_refit_fails_is_a_failed_fit_not_a_crash(
    table, monkeypatch
):
    """The N = 4096 report crashed on one window of its corrections scan: the linear refit of
    f1 that starts the corrections form raised LinAlgError (SVD did not converge). Such a
    window is now a fit that did not converge, saying why."""
    from bagnold_analysis.scaling import fit as F

    lead = fit_scaling(table, "p", "leading", rate_max=1e-4)
    assert lead.converged

    def broken(*a, **k):
        raise np.linalg.LinAlgError("SVD did not converge in Linear Least Squares")

    monkeypatch.setattr(F, "_linear_log_fit", broken)
    res = fit_scaling(table, "p", "corrections", rate_max=1e-4, leading=lead)
    assert not res.converged and "linear refit" in res.message


def test_the_shared_options_are_one_object_for_fit_and_scan():
    """FitOptions: the bootstrap, its seed and workers, the f2 prior, the row rules and the
    progress, one object that fit_scaling and scan take alike (the command line builds one)."""
    from bagnold_analysis import FitOptions, scan
    from bagnold_analysis.table.row_rules import RowRules

    table = synthetic_table(seed=7)
    opts = FitOptions(
        bootstrap=4, seed=3, workers=1, f2_prior=1.0, rows=RowRules(realisation="off")
    )
    kw = dict(bootstrap=4, seed=3, workers=1, f2_prior=1.0, rows=RowRules(realisation="off"))
    a = fit_scaling(table, "p", "corrections", rate_max=1e-4, x_max=0.4, options=opts)
    b = fit_scaling(table, "p", "corrections", rate_max=1e-4, x_max=0.4, **kw)
    assert a.to_dict() == b.to_dict() and a.errors == "bootstrap"
    s = scan(table, observables=("p",), models=("leading",), rate_max=(1e-4,), x_max=(0.4,),
             options=opts)  # fmt: skip
    t = scan(table, observables=("p",), models=("leading",), rate_max=(1e-4,), x_max=(0.4,), **kw)
    assert [f.to_dict() for f in s.fits] == [f.to_dict() for f in t.fits]
    assert s.fits[0].errors == "bootstrap"
