import math

import pytest

from bagnoldwf.model import (
    ParameterError,
    Params,
    box_side,
    damping_kd,
    packing_fraction,
    pair_oscillator_dt_limit,
)


def test_box_side_eq7():
    # Eq. (7): phi = (pi N / 2 L^2) [(1/2)^2 + (1.4/2)^2]
    N, phi = 1024, 0.84
    L = box_side(N, phi)
    assert math.isclose(math.pi * N / (2 * L * L) * (0.25 + 0.49), phi, rel_tol=1e-14)
    assert math.isclose(packing_fraction(N, L), phi, rel_tol=1e-14)


def test_defaults_follow_the_paper():
    p = Params()
    assert p.dt == 0.1 and p.Q == 1.0 and p.discard == 0.2 and p.size_ratio == 1.4
    assert p.m_big == pytest.approx(1.96, rel=1e-15)
    assert p.k_d == 1.0 == damping_kd(1.0)
    t = p.pair_table()
    assert t[(1, 1)] == {"d": 1.0, "k": 1.0}
    assert t[(1, 2)]["d"] == pytest.approx(1.2) and t[(1, 2)]["k"] == pytest.approx(1 / 1.44)
    assert t[(2, 2)]["d"] == pytest.approx(1.4) and t[(2, 2)]["k"] == pytest.approx(1 / 1.96)


@pytest.mark.parametrize(
    "field,value,fragment",
    [
        ("phi", 0.0, "0 < phi < 1"),
        ("phi", 1.0, "0 < phi < 1"),
        ("phi", float("nan"), "0 < phi < 1"),
        ("rate", 0.0, "0 < rate"),
        ("rate", -1e-4, "0 < rate"),
        ("N", 1023, "even integer >= 16"),
        ("N", 8, "even integer >= 16"),
        ("N", 64.0, "even integer"),
        ("strain", 0.0, "0 < strain"),
        ("dt", 0.0, "0 < dt <="),
        ("dt", 0.8, "stability limit"),
        ("discard", 1.0, "0 <= discard < 1"),
        ("discard", -0.1, "0 <= discard < 1"),
        ("seed", 0, "integer 1.."),
        ("Q", -1.0, "0 < Q"),
        ("alpha", 3.0, "2 (harmonic) or 2.5"),
        ("sample_strain", 1.5, "0 < sample_strain <= strain"),
    ],
)
def test_bad_values_name_parameter_and_range(field, value, fragment):
    with pytest.raises(ParameterError) as e:
        Params(**{field: value})
    assert e.value.name == field and fragment in str(e.value) and field in str(e.value)


def test_pair_stability_limit():
    # one damped contact, Q = 1: the bound of the LAMMPS Verlet map is sqrt(3) - 1
    assert pair_oscillator_dt_limit(1.0) == pytest.approx(math.sqrt(3) - 1, rel=1e-6)
    # less damping (larger Q) lets dt approach the undamped 2/omega = sqrt(2)
    assert pair_oscillator_dt_limit(1e6) == pytest.approx(math.sqrt(2), rel=1e-3)
    assert (
        pair_oscillator_dt_limit(0.5)
        < pair_oscillator_dt_limit(1.0)
        < pair_oscillator_dt_limit(10.0)
    )


def test_round_trip_dict_and_unknown_key():
    p = Params(N=64, phi=0.85, rate=1e-3, strain=2.0, seed=7)
    assert Params.from_dict(p.as_dict()) == p
    with pytest.raises(ParameterError, match="bogus"):
        Params.from_dict({**p.as_dict(), "bogus": 1})


def test_step_arithmetic():
    p = Params(rate=1e-4, strain=5.0, dt=0.1, sample_strain=1e-3)
    assert p.nsteps == 500000 and p.sample_every == 100


def test_a_run_must_keep_enough_samples():
    Params(strain=1.0, sample_strain=0.02).check_summarizable()  # 40 kept after 20 %
    with pytest.raises(ParameterError, match="sample_strain") as e:
        Params(strain=1.0, sample_strain=0.05).check_summarizable()
    assert "keeps 16 samples" in str(e.value)
    # rate so large that there are fewer steps than samples asked for
    with pytest.raises(ParameterError, match="at least one step per sample"):
        Params(
            N=64, phi=0.95, rate=0.5, strain=1.0, dt=0.7, sample_strain=0.01
        ).check_summarizable()
