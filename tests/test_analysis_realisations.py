"""Realisations as an axis (issue 27, item 1): the realisation scatter measured where state points
have two or more seeds, carried to the single-seed rows by the stated rule, in every fit's
errors and its bootstrap, and the interval without it beside."""

import numpy as np
import pandas as pd
import pytest
from bagnold_analysis.errors import AnalysisError
from bagnold_analysis.scaling.fit import fit_scaling
from bagnold_analysis.table.finite_size import SizeRule
from bagnold_analysis.table.load import load_table
from bagnold_analysis.table.realisations import measure
from bagnold_analysis.table.row_rules import RowRules
from bagnold_analysis.validation.synthetic import Realisations, realistic_table
from scipy.stats import binom

NO_SIZE = RowRules(size=SizeRule(c=0.0))  # these tests are about the realisation term alone


def _cell_table(s_true: float, n_points: int, rng, rel_err=0.01, seeds=2) -> pd.DataFrame:
    """n_points state points at one (N, rate), each with ``seeds`` seeds: value = 1 + realisation
    offset s_true N(0,1) + noise rel_err N(0,1)."""
    rows = []
    for j in range(n_points):
        for k in range(seeds):
            v = 1.0 + s_true * rng.standard_normal() + rel_err * rng.standard_normal()
            rows.append({"phi": 0.83 + 0.001 * j, "rate": 1e-5, "N": 1024, "seed": k + 1,
                         "p": v, "p_err": rel_err, "sigma": v, "sigma_err": rel_err})  # fmt: skip
    return pd.DataFrame(rows)


def test_the_scatter_interval_covers_its_truth_at_its_level():
    """The Neyman interval of s (68 %) covers s_true in 68 % of independent tables: 60 tables,
    the band is the binomial 0.1 %-99.9 % range (each draw is cheap: no fit)."""
    rng = np.random.default_rng(4)
    n, hits = 60, 0
    for _ in range(n):
        c = measure(_cell_table(0.05, 12, rng), "p").cells[0]
        hits += c.lo <= 0.05 <= c.hi
    lo, hi = binom.ppf([1e-3, 1 - 1e-3], n, 0.6827) / n
    assert lo <= hits / n <= hi


def test_no_excess_gives_zero_with_an_upper_bound():
    rng = np.random.default_rng(1)
    c = measure(_cell_table(0.0, 30, rng), "p").cells[0]
    assert c.lo == 0.0 and c.s < 0.01 and 0 < c.hi < 0.02
    assert c.dof == 30 and c.n_points == 30


def test_a_small_cell_without_excess_gets_a_finite_upper_bound():
    """Two points with three seeds each (dof 4), chi2(0) about half its dof, as at the N = 4096
    floor: half the width of the chi2 band is more than chi2(0), a target chi2 cannot reach; the
    upper end is then where chi2 halves, a few times the runs' errors, not the grid's cap."""
    from bagnold_analysis.table.realisations import S_MAX

    for seed in range(20):
        t = _cell_table(0.0, 2, np.random.default_rng(seed), rel_err=0.03, seeds=3)
        c = measure(t, "p").cells[0]
        if c.chi2_0 < 0.5 * (6.6 - 1.6):  # chi2.ppf(0.84, 4) - chi2.ppf(0.16, 4)
            break
    else:
        pytest.fail("no draw with a small chi2(0)")
    assert c.dof == 4 and c.s == 0.0 and c.lo == 0.0
    assert 0 < c.hi < 0.1 < S_MAX  # the errors are 3 %: a scatter of 10 % would show
    assert c.hi == pytest.approx(c.solve(0.5 * c.chi2_0))


def test_the_rule_carries_a_cell_to_its_rate_range_at_the_same_N_only():
    t = pd.concat(
        [_cell_table(0.02, 8, np.random.default_rng(2)),
         _cell_table(0.10, 8, np.random.default_rng(3)).assign(rate=1e-6)],
        ignore_index=True,
    )  # fmt: skip
    term = measure(t, "p")
    assert len(term.cells) == 2
    i, how = term.lookup(1024, 1e-5)
    assert how == "measured" and term.cells[i].rate == 1e-5
    i, how = term.lookup(1024, 3e-6)  # between the two: the larger of the neighbours
    assert how == "carried" and term.cells[i].s == max(c.s for c in term.cells)
    assert term.lookup(1024, 1e-7)[1] == "unmeasured"  # below the measured range: no guess
    assert term.lookup(1024, 1e-4)[1] == "unmeasured"
    assert term.lookup(4096, 1e-5)[1] == "unmeasured"  # another N
    assumed = measure(t, "p", assumed=0.05)
    assert assumed.lookup(4096, 1e-5) == (-1, "assumed")


def test_a_repeated_run_key_is_refused_but_seeds_are_realisations():
    t = _cell_table(0.02, 3, np.random.default_rng(0))
    with pytest.raises(AnalysisError, match="seed"):
        load_table(t.drop(columns="seed"))
    assert len(load_table(t)) == 6


@pytest.fixture(scope="module")
def campaign():
    return realistic_table(seed=7, finite_size=None)


def test_every_fit_reports_both_intervals_and_where_the_term_is_unmeasured(campaign):
    """Two seeds at |x| <= 0.3 measure the term at every rate; the single-seed rows of the same
    N and rates carry it; the rows of another N do not."""
    other = campaign[campaign["seed"] == 1].assign(N=4096, seed=1)
    other = other[other["rate"] >= 1e-4]
    t = pd.concat([campaign, other], ignore_index=True)
    f = fit_scaling(t, "p", "leading", x_max=0.4, rows=NO_SIZE)
    assert f.converged and f.without is not None and f.without.converged
    rec = f.rows["realisation"]
    assert rec["rows"]["measured"] > 0 and rec["rows"]["unmeasured"] > 0
    assert {g["N"] for g in rec["unmeasured_at"]} == {4096.0}
    assert any("realisation term unmeasured" in w and "N = 4096" in w for w in f.warnings)
    d = f.to_dict()
    assert d["realisation_term"] == "partly measured"
    w = d["without_realisation"]["phi_J"]
    lo, hi = f.interval("phi_J")
    assert w["hi"] - w["lo"] < hi - lo  # the runs' own errors alone: narrower


def test_the_term_is_in_the_fit_and_in_its_bootstrap(campaign):
    f = fit_scaling(campaign, "p", "leading", x_max=0.4, rows=NO_SIZE, bootstrap=24, workers=1)
    g = f.without
    assert g.errors == "bootstrap" == f.errors
    # the term's chi2: with it the form describes the data, without it it does not
    assert 0.7 < f.chi2_dof < 1.4 and g.chi2_dof > 3
    assert f.error("phi_J") > 1.5 * g.error("phi_J")
    # realisations first, then noise: without the term a replica's spread is the noise's
    assert f.boot.samples[:, 0].std() > 1.5 * g.boot.samples[:, 0].std()


def test_the_term_measured_in_another_table_reaches_a_single_seed_table(campaign, tmp_path):
    single = campaign[campaign["seed"] == 1]
    path = tmp_path / "seeds.csv"
    campaign.to_csv(path, index=False)
    alone = fit_scaling(single, "p", "leading", x_max=0.4, rows=NO_SIZE)
    lent = fit_scaling(single, "p", "leading", x_max=0.4,
                       rows=RowRules(size=SizeRule(c=0.0), realisation_from=str(path)))  # fmt: skip
    assert alone.rows["realisation"]["rows"]["measured"] == 0 and alone.without is None
    assert lent.rows["realisation"]["rows"]["measured"] == lent.n_points
    assert lent.error("phi_J") > 1.5 * alone.error("phi_J")


def test_off_means_off(campaign):
    f = fit_scaling(campaign, "p", "leading", x_max=0.4,
                    rows=RowRules(size=SizeRule(c=0.0), realisation="off"))  # fmt: skip
    assert f.without is None and f.to_dict()["realisation_term"] == "off"
    assert np.array_equal(f.data.error, f.data.noise_error)


def test_a_larger_truth_scatter_is_measured_larger():
    lo = measure(realistic_table(seed=3, realisations=Realisations(s_ref=0.01)), "p")
    hi = measure(realistic_table(seed=3, realisations=Realisations(s_ref=0.06)), "p")
    by = {c.rate: c.s for c in lo.cells}
    assert all(c.s > by[c.rate] for c in hi.cells)
