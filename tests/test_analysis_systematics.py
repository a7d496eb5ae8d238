"""The systematic interval and the multimodal report (issue 27, item 3)."""

import numpy as np
import pytest
from bagnold_analysis.scaling.fit import fit_scaling
from bagnold_analysis.scaling.result import modes
from bagnold_analysis.scaling.systematics import X_MAX_CHOICES, choices, with_systematics
from bagnold_analysis.table.finite_size import SizeRule
from bagnold_analysis.table.row_rules import RowRules
from bagnold_analysis.validation.synthetic import synthetic_table

ROWS = RowRules(size=SizeRule(c=0.0))


@pytest.fixture(scope="module")
def fitted():
    t = synthetic_table(seed=8)
    f = fit_scaling(t, "p", "leading", rate_max=1e-5, x_max=0.4, phi_min=0.838, phi_max=0.846,
                    rows=ROWS)  # fmt: skip
    return t, f


def test_the_choices_are_the_fixed_set(fitted):
    _, f = fitted
    one = choices(f)
    assert len(one) == 6  # x_max 0.3, 0.5; phi window x0.75, x1.5; order 4, 6
    assert {c["x_max"] for c in one} == set(X_MAX_CHOICES)
    assert {c["order"] for c in one} == {4, 5, 6} and {c["phi_scale"] for c in one} == {
        0.75,
        1,
        1.5,
    }
    assert all(sum(c[k] != v for k, v in (("x_max", 0.4), ("phi_scale", 1.0), ("order", 5))) == 1
               for c in one)  # one at a time  # fmt: skip
    assert len(choices(f, full=True)) == 26


def test_the_systematic_interval_spans_the_acceptable_variants(fitted):
    t, f = fitted
    g = with_systematics(f, t, rows=ROWS)
    sy = g.systematics
    assert sy["n_variants"] == 6 and sy["mode"] == "one at a time"
    used = [v for v in sy["variants"] if v["acceptable"]]
    for k in ("phi_J", "q", "inv_znu", "beta"):
        vals = [f.value(k)] + [v[k] for v in used]
        assert sy["params"][k]["lo"] == pytest.approx(min(vals))
        assert sy["params"][k]["hi"] == pytest.approx(max(vals))
        assert sy["params"][k]["lo"] <= f.value(k) <= sy["params"][k]["hi"]
    # the windows differ: the spread is not zero, and the JSON carries it beside the interval
    assert sy["params"]["phi_J"]["hi"] > sy["params"]["phi_J"]["lo"]
    assert g.to_dict()["systematic"]["params"]["beta"]["n"] == len(used) + 1
    # a variant the data reject does not widen the interval, and says why
    for v in sy["variants"]:
        assert v["acceptable"] or v["why"]


def test_modes_of_two_groups_are_two():
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.normal(3.4, 0.05, 60), rng.normal(5.9, 0.1, 40)])
    m = modes(x)
    assert len(m) == 2
    assert m[0]["value"] == pytest.approx(3.4, abs=0.1) and m[1]["value"] == pytest.approx(
        5.9, abs=0.2
    )
    assert m[0]["weight"] == pytest.approx(0.6, abs=0.02)
    assert len(modes(rng.normal(0, 1, 200))) == 1


def test_a_central_value_outside_its_interval_is_reported_multimodal(fitted):
    from dataclasses import replace

    from bagnold_analysis.scaling.bootstrap import Bootstrap
    from bagnold_analysis.scaling.result import DERIVED

    _, f = fitted
    rng = np.random.default_rng(1)
    names = f.names + DERIVED
    samples = np.tile(np.r_[f.params, np.zeros(len(DERIVED))], (100, 1))
    i = names.index("phi_J")
    # every replica on one side of the central value, in two groups (a rival minimum's)
    pj = f.value("phi_J")
    samples[:, i] = pj + np.where(np.arange(100) < 70, 0.002, 0.004) + 1e-5 * rng.normal(0, 1, 100)
    g = replace(f, boot=Bootstrap(100, 0, names, samples, 0))
    mm = g.multimodal()
    assert "phi_J" in mm and len(mm["phi_J"]["modes"]) == 2
    assert not mm["phi_J"]["lo"] <= f.value("phi_J") <= mm["phi_J"]["hi"]
    assert "phi_J" in g.to_dict()["multimodal"]
