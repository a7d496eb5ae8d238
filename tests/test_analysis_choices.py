"""scaling.choices: the paper-following default windows (issue 13, item 4), the phi window and the
Fig. 5 collapse, and the headline rule (issue 38), one rule for records and fits alike."""

import numpy as np
import pytest
from bagnold_analysis import fit_scaling
from bagnold_analysis.paper import PHI_WINDOW
from bagnold_analysis.scaling.choices import (
    MIN_POINTS_PER_PARAM,
    MIN_RATES,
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
    assert table["rate"][inside].nunique() >= MIN_RATES
    smaller = rates[rates < rm].max()  # the next narrower window does not qualify
    inner = (np.abs(x) <= 0.4) & (table["rate"] <= smaller)
    assert inner.sum() < MIN_POINTS_PER_PARAM * broad.n_free or (
        table["rate"][inner].nunique() < MIN_RATES
    )


def test_the_headline_is_one_rule_for_records_and_fits():
    """The narrowest acceptable window that survives its seed jackknife, for the corrections
    form one whose correction is determined: on the shipped N = 4096 records the README's rows
    (p at 1e-4, sigma at 1.78e-4: the narrower acceptable windows 1.78e-5 and 3.16e-5 fail their
    jackknives; corrections p at 1e-3, none for sigma: its determined window 5.62e-4 fails its
    jackknife), and on FitResults the same choice."""
    import json
    from pathlib import Path

    from bagnold_analysis.scaling.choices import headline, rate_max_grid

    shipped = Path(__file__).resolve().parents[1] / "data" / "vot2016-n4096"
    nums = json.loads((shipped / "numbers.json").read_text())
    got = {(m, o): (headline(nums[m], o, m) or {}).get("rate_max")
           for m in ("leading", "corrections") for o in ("p", "sigma")}  # fmt: skip
    assert got == {("leading", "p"): 1e-4, ("leading", "sigma"): 1.78e-4,
                   ("corrections", "p"): 1e-3, ("corrections", "sigma"): None}  # fmt: skip
    narrow = [r for r in nums["leading"] if r["acceptable"] and r["rate_max"] < 1e-4
              and r["observable"] == "p"]  # fmt: skip
    assert narrow and not any(r["jackknife"]["robust"] for r in narrow)
    table = synthetic_table(seed=5)
    fits = [
        fit_scaling(table, "p", "leading", rate_max=rm, x_max=0.4) for rm in rate_max_grid(table)
    ]
    ok = [f for f in fits if f.acceptable]
    assert ok and headline(fits, "p") is min(ok, key=lambda f: f.rate_max)
    assert headline(fits, "sigma") is None and headline(fits, "p", "corrections") is None
