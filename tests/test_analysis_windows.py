"""Paper-following default windows (issue 13, item 4): the phi window and the Fig. 5 collapse."""

import numpy as np
import pytest
from bagnold_analysis import fit_scaling
from bagnold_analysis.paper import PHI_WINDOW
from bagnold_analysis.scaling.choices import (
    COLLAPSE_MIN_RATES,
    MIN_POINTS_PER_PARAM,
    PHI_ABOVE,
    PHI_BELOW,
    collapse_rate_max,
    default_phi_window,
    parse_phi_window,
)
from bagnold_analysis.validation.synthetic import synthetic_table


@pytest.fixture(scope="module")
def table():
    return synthetic_table(seed=51)


def test_paper_offsets():
    assert PHI_BELOW == pytest.approx(0.00535) and PHI_ABOVE == pytest.approx(0.00265)
    assert parse_phi_window("paper", None) == PHI_WINDOW


def test_default_phi_window_sits_around_a_first_phi_J(table):
    lo, hi = default_phi_window(table)
    first = fit_scaling(table, "p", "leading", x_max=0.4)
    assert lo == pytest.approx(first.value("phi_J") - PHI_BELOW)
    assert hi == pytest.approx(first.value("phi_J") + PHI_ABOVE)
    assert parse_phi_window("all", table) == (None, None)
    assert parse_phi_window("0.84,0.845", table) == (0.84, 0.845)


def test_collapse_uses_the_narrowest_window_with_enough_points(table):
    broad = fit_scaling(table, "p", "leading", x_max=0.4)
    rm = collapse_rate_max(table, broad)
    rates = np.unique(table["rate"])
    assert rm is not None and rm < rates.max()
    x = (table["phi"] - broad.value("phi_J")) / table["rate"] ** broad.value("inv_znu")
    inside = (np.abs(x) <= 0.4) & (table["rate"] <= rm)
    assert inside.sum() >= MIN_POINTS_PER_PARAM * broad.n_free
    assert table["rate"][inside].nunique() >= COLLAPSE_MIN_RATES
    smaller = rates[rates < rm].max()  # the next narrower window does not qualify
    inner = (np.abs(x) <= 0.4) & (table["rate"] <= smaller)
    assert inner.sum() < MIN_POINTS_PER_PARAM * broad.n_free or (
        table["rate"][inner].nunique() < COLLAPSE_MIN_RATES
    )
