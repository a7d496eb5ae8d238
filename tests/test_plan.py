"""Plans: generated from the Params and RunOptions fields, round-trip through their dict form."""

import dataclasses
import json

import pytest

from bagnoldwf.campaign import plan as P
from bagnoldwf.model import Params
from bagnoldwf.options import RunOptions

BASE = {
    # skin given: the record of format 1 below holds every Params field it knew explicitly
    "campaign": {"out": "store", "N": 64, "seeds": [2], "sample_strain": 0.002, "skin": 0.3},
    "grid": {"phi": [0.82, 0.86], "rates": [2e-3, 1e-2]},
    "strain": {"1e-2": 1.0, "2e-3": 0.4},
}


def test_plan_round_trips_through_its_dict_form():
    pl = P.from_dict(BASE)
    assert P.from_dict(pl.as_dict()) == pl
    assert P.from_record(json.loads(json.dumps(P.record(pl)))) == pl
    rule = {**BASE, "strain": {"rule": "paper", "scale": 0.1}}
    pl = P.from_dict(rule)
    assert P.from_dict(pl.as_dict()) == pl


def test_every_params_and_options_field_is_a_plan_key():
    c = {**BASE["campaign"], "alpha": 2.5, "size_ratio": 1.3, "outputs": ["kinetic", "contacts"]}
    c |= {"pair": "harmonic", "ranks": 2, "checkpoint_strain": 0.5}
    pl = P.from_dict({**BASE, "campaign": c})
    p = pl.chains()[0][0].params
    assert (p.alpha, p.size_ratio, p.N, p.seed) == (2.5, 1.3, 64, 2)
    assert pl.options == RunOptions("harmonic", ("contacts", "kinetic"), 0.5, 2)
    for f in dataclasses.fields(Params):
        if f.name not in ("phi", "rate", "strain", "seed", "part"):
            assert f.name in P._CAMPAIGN
        else:  # a grid point's, or an explicit run's alone ([[run]] part: a continuation)
            assert f.name not in P._CAMPAIGN and f.name in P._RUN
    for f in dataclasses.fields(RunOptions):
        assert f.name in P._CAMPAIGN


def test_ranges_are_checked_by_params_and_options_with_the_key():
    bad = {**BASE, "campaign": {**BASE["campaign"], "alpha": 3.0}}
    with pytest.raises(P.PlanError, match="alpha"):
        P.from_dict(bad)
    bad = {**BASE, "campaign": {**BASE["campaign"], "outputs": ["bogus"]}}
    with pytest.raises(P.PlanError, match="campaign.outputs"):
        P.from_dict(bad)
    bad = {**BASE, "campaign": {**BASE["campaign"], "pair": "fast"}}
    with pytest.raises(P.PlanError, match="campaign.pair"):
        P.from_dict(bad)


def test_the_flat_record_of_campaign_format_1_is_read():
    old = {
        "format": "bagnoldwf-campaign-1",
        "plan": {
            "out": "store",
            "N": 64,
            "seeds": [2],
            "phis": [0.82, 0.86],
            "rates": [0.01, 0.002],
            "strains": {"0.01": 1.0, "0.002": 0.4},
            "rule": None,
            "dt": 0.1,
            "Q": 1.0,
            "sample_strain": 0.002,
            "discard": 0.2,
            "checkpoint_strain": 1.0,
            "skin": 0.3,
            "pair": "auto",
        },
    }
    # format 1 stored the skin of its time (0.3); today the default is neighbor.skin_for
    same = {**BASE, "campaign": {**BASE["campaign"], "skin": 0.3}}
    assert P.from_record(old).chains() == P.from_dict(same).chains()


def test_run_options_are_validated_when_built():
    with pytest.raises(ValueError, match="ranks"):
        RunOptions(ranks=0)
    with pytest.raises(ValueError, match="checkpoint_strain"):
        RunOptions(checkpoint_strain=0.0)
    assert RunOptions(outputs=("movie", "contacts", "movie")).outputs == ("contacts", "movie")


@pytest.mark.parametrize(
    "grid",
    [
        {"phi": [0.8400001, 0.8400002], "rates": [1e-3]},
        {"phi": [0.84], "rates": [1e-3, 1.000001e-3]},
    ],
    ids=["phi", "rate"],
)
def test_two_state_points_that_would_share_a_run_name_are_refused(tmp_path, grid):
    d = {"campaign": {"out": str(tmp_path), "N": 64}, "grid": grid, "strain": {"rule": "paper"}}
    with pytest.raises(P.PlanError, match=r"one run name N64_phi0\.840000_rate1\.0000e-03"):
        P.from_dict(d)
    grid = {**grid, "phi": [0.84, 0.841]} if len(grid["phi"]) == 2 else grid
    if len(grid["rates"]) == 1:  # phi a millionth apart or more: names of their own
        assert len(P.from_dict({**d, "grid": grid}).chains()) == 2
