"""The skin rule (bagnoldwf.model) and its use: chosen from rate and N, overridable, recorded."""

import pytest

from bagnoldwf.model import SKIN_MAX, SKIN_MIN, Params, skin_for


def test_skin_grows_with_rate_and_box():
    p = Params(N=4096, phi=0.84, rate=1e-3)
    assert skin_for(1e-3, p.L, 0.1) == 0.5  # the measured optimum at N=4096, rate 1e-3
    assert skin_for(1e-5, p.L, 0.1) == SKIN_MIN
    assert skin_for(1.0, p.L, 0.1) == SKIN_MAX
    rates = [1e-6, 1e-5, 1e-4, 3e-4, 1e-3, 1e-2]
    s = [skin_for(r, p.L, 0.1) for r in rates]
    assert s == sorted(s)
    assert skin_for(1e-3, 37.6, 0.1) <= skin_for(1e-3, 75.3, 0.1) <= skin_for(1e-3, 150.0, 0.1)


def test_skin_leaves_room_in_a_small_box():
    assert 2 * (1.4 + skin_for(1.0, 4.0, 0.1)) < 4.0
    assert Params(N=16, phi=0.9, rate=1.0, dt=0.1).skin >= 0.05


def test_params_choose_the_skin_unless_given():
    p = Params(N=4096, phi=0.84, rate=1e-3)
    assert p.skin == skin_for(p.rate, p.L, p.dt, p.size_ratio)
    assert p.as_dict()["skin"] == p.skin  # what the run file records
    assert Params(N=4096, phi=0.84, rate=1e-3, skin=0.3).skin == 0.3
    assert Params.from_dict(p.as_dict()) == p
    with pytest.raises(ValueError, match="skin"):
        Params(skin=5.0)


def test_skin_rule_takes_any_finite_or_infinite_box():
    assert skin_for(1.0, 1e300, 1.0) == SKIN_MAX
    assert skin_for(1.0, float("inf"), 1.0) == SKIN_MAX
    assert skin_for(1e-300, 10.0, 1e-300) == SKIN_MIN
