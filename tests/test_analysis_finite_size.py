"""Finite size in the data (issue 27, items 2 and 4): L/xi of every row, the rule that leaves
the unsafe rows out of a fit (and says which), A from N-pairs, the onset, the command; rows with
unconverged errors left out by default."""

import numpy as np
import pytest
from bagnold_analysis.scaling.fit import fit_scaling
from bagnold_analysis.table import finite_size as fs
from bagnold_analysis.table.row_rules import RowRules
from bagnold_analysis.validation.synthetic import LEADING_TRUTH, FiniteSize, realistic_table

from bagnoldwf.model import box_side

T = LEADING_TRUTH
OFF = RowRules(size=fs.SizeRule(c=0.0), realisation="off")


@pytest.mark.parametrize("N", [64, 1024, 4096, 262144])
@pytest.mark.parametrize("phi", [0.80, 0.843, 0.86])
def test_box_side_is_the_model_s(N, phi):
    """The analysis may not import bagnoldwf: its L = sqrt(N 1.1624 / phi) must be Eq. (7)'s."""
    assert fs.box_side(N, phi) == pytest.approx(box_side(N, phi), rel=1e-12)


def test_safe_rate_is_where_the_rule_turns():
    A, inv_z, c = 0.3, 0.368, fs.MIN_L_OVER_XI
    r = fs.safe_rate(1024, 0.843, A, inv_z, c)
    assert fs.l_over_xi(1024, 0.843, r, A, inv_z) == pytest.approx(c)
    assert (
        fs.l_over_xi(1024, 0.843, 2 * r, A, inv_z) > c > fs.l_over_xi(1024, 0.843, r / 2, A, inv_z)
    )
    # the shipped numbers (module doc): N = 1024 safe down to ~2.4e-5, 4096 to ~3.7e-6
    assert 2e-5 < r < 3e-5 and 3e-6 < fs.safe_rate(4096, 0.843, A, inv_z, c) < 4.5e-6


def test_the_default_A_holds_xi_at_its_anchor_rate():
    for inv_z in (0.3, 0.368, 0.5):
        xi = fs.correlation_length(fs.RATE_REF, fs.default_amplitude(inv_z), inv_z)
        assert xi == pytest.approx(fs.A_DEFAULT * fs.RATE_REF**-fs.INV_Z_REF)


@pytest.fixture(scope="module")
def biased():
    """N = 1024 at rates down to 1e-6 with a finite-size correction 0.3 exp(-L/xi) (truth A =
    0.3) and no realisation scatter: the rows below ~3e-5 are biased by 3-9 %, beyond errors."""
    return realistic_table(seed=11, realisations=None, finite_size=FiniteSize(amplitude=0.3))


def test_the_rule_removes_the_rows_that_bias_phi_J(biased):
    ruled = fit_scaling(biased, "p", "leading", x_max=0.4, rows=RowRules(realisation="off"))
    every = fit_scaling(biased, "p", "leading", x_max=0.4, rows=OFF)
    pull = lambda f: (f.value("phi_J") - T.phi_J) / f.error("phi_J")  # noqa: E731
    assert abs(pull(ruled)) < 3, ruled.value("phi_J")
    assert abs(pull(every)) > 5, every.value("phi_J")  # all rows: phi_J biased
    # and chi2 does not show it: f1 and the exponents flex to absorb the bias (chi2_dof ~ 1
    # both ways), which is why the rule is a rule and not a goodness-of-fit test
    # what was left out: exactly the rows below the rule, named by N and rate
    rec = ruled.rows["finite_size"]
    lx = fs.l_over_xi(biased["N"], biased["phi"], biased["rate"], rec["A"], rec["inv_z"])
    assert rec["n"] == int((lx < fs.MIN_L_OVER_XI).sum()) > 0
    left = {r for g in rec["at"] for r in g["rates"]}
    assert left == set(biased["rate"][lx < fs.MIN_L_OVER_XI])
    assert max(left) < min(set(biased["rate"]) - left)  # the rule cuts the smallest rates
    assert any("--min-l-over-xi 0" in w for w in ruled.warnings)
    assert every.rows["finite_size"]["n"] == 0


def test_the_rule_takes_1_over_z_from_the_fit(biased):
    f = fit_scaling(biased, "p", "leading", x_max=0.4, rows=RowRules(realisation="off"))
    rec = f.rows["finite_size"]
    assert "the fit's 1/z nu" in rec["inv_z_source"]
    assert rec["inv_z"] == pytest.approx(f.value("inv_znu") * fs.NU, rel=0.05)
    given = fit_scaling(biased, "p", "leading", x_max=0.4,
                        rows=RowRules(size=fs.SizeRule(inv_z=0.5, A=1.0), realisation="off"))  # fmt: skip
    g = given.rows["finite_size"]
    assert g["inv_z"] == 0.5 and g["A"] == 1.0 and g["inv_z_source"] == "given"


def test_A_from_N_pairs_recovers_its_truth():
    """A strong shift at two N (1024 and 4096 at |x| <= 0.3) determines A."""
    t = realistic_table(seed=5, realisations=None, check_N=4096, check_x=0.3,
                        finite_size=FiniteSize(amplitude=0.5, A=0.5))  # fmt: skip
    inv_z = T.inv_znu * FiniteSize().nu  # the truth's 1/z
    amp = fs.estimate_amplitude(fs.pairs(t, "p"), inv_z)
    assert amp.determined and amp.lo <= 0.5 <= amp.hi, amp
    assert amp.shift > 0.2  # the shift face of finite size, its sign right
    onset = fs.agreement_threshold(fs.pairs(t, "p"), amp.A, inv_z)
    assert onset["onset"] is not None and onset["onset"] < onset["agree_down_to"]


def test_without_pairs_the_default_is_used_and_said():
    amp = fs.estimate_amplitude(fs.pairs(realistic_table(seed=1), "p"), fs.INV_Z_REF)
    assert not amp.determined and amp.A == fs.A_DEFAULT and "no N-pairs" in amp.source


def test_unconverged_rows_are_left_out_by_default_and_counted(biased):
    t = biased.copy()
    bad = (t["rate"] == 1e-4) & (np.abs(t["phi"] - T.phi_J) < 0.003)
    t.loc[bad, "errors_converged"] = False
    t.loc[bad, "p"] *= 1.5  # if they entered the fit, it would notice
    f = fit_scaling(t, "p", "leading", x_max=0.4, rows=OFF)
    assert f.rows["unconverged"]["n"] == int(bad.sum()) > 0
    assert any("errors_converged = False" in w for w in f.warnings)
    kept = fit_scaling(t, "p", "leading", x_max=0.4,
                       rows=RowRules(size=fs.SizeRule(c=0.0), realisation="off",
                                     include_unconverged=True))  # fmt: skip
    assert kept.rows["unconverged"]["n"] == 0 and kept.chi2 > f.chi2 + 50


@pytest.mark.parametrize("inv_znu", [0.2, 0.45])
def test_the_second_pass_narrows_the_first_and_never_brings_rows_back(inv_znu):
    """Rule 2 of row_rules (issue 39, item 5): with the fit's own 1/z the cut is recomputed and
    the rows kept are those both passes keep. A fit's 1/z nu below the paper's (0.2) makes the
    second cut alone keep rows the first left out; they must stay out. Above it (0.45) the
    second pass cuts more, and those rows go too."""
    import pandas as pd
    from bagnold_analysis.table.row_rules import under_size_rule

    rates = np.geomspace(1e-3, 1e-7, 13)
    table = pd.DataFrame({"N": 1024.0, "phi": 0.842, "rate": rates})
    rule = fs.SizeRule(A=0.3)

    class Fit:  # the fit's own 1/z nu, determined (error below value)
        converged = True

        def value(self, name):
            return inv_znu

        def error(self, name):
            return 0.01

    first = rule.mask(table, 0.3, fs.INV_Z_REF)
    second = rule.mask(table, 0.3, inv_znu * fs.NU)
    assert 0 < first.sum() < len(table) and first.sum() != second.sum()  # the passes differ
    _, kept, rec = under_size_rule(table, rule, np.ones(len(table), bool), lambda t: Fit(), "p")
    np.testing.assert_array_equal(np.sort(kept["rate"]), np.sort(rates[first & second]))
    assert rec["n"] == len(table) - (first & second).sum()
