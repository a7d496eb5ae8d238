"""Hard cases stay numerically stable or are refused before they run (`pytest -m hard`, minutes).

Each case either runs stably (no NaN, no lost atoms, finite stresses, bounded energy, stress
continuous across tilt flips) or is refused with a message that says why."""

import numpy as np
import pytest

import bagnoldwf
from bagnoldwf.model import ParameterError, Params

pytestmark = pytest.mark.hard


def stable(res, p):
    c = res.columns
    for k in ("pxx_el", "pyy_el", "pxy_el", "U_el", "KE"):
        assert np.isfinite(c[k]).all(), k
    assert res.final.N == p.N and np.isfinite(res.final.pos).all()
    # bounded energy: elastic energy per disk below the watchdog bound, KE near the affine flow's
    assert (c["U_el"] / p.N).max() < 0.5
    affine = (p.rate * p.L) ** 2 / 12 * 1.5 * p.N  # <m v_x^2/2> of the linear profile, m ~ 1.5
    assert np.median(c["KE"]) < 10 * affine + 1e-3 * p.N
    s = res.summary
    assert np.isfinite([s["p"], s["sigma"], s["mu"]]).all() and s["p"] > 0


@pytest.mark.parametrize("phi", [0.90, 0.95])
def test_random_start_with_heavy_overlaps(phi):
    p = Params(N=256, phi=phi, rate=1e-3, strain=0.5, sample_strain=0.005, seed=2)
    stable(bagnoldwf.run(p), p)


def test_large_rate_dense():
    p = Params(N=256, phi=0.90, rate=1e-2, strain=3.0, sample_strain=0.005, seed=3)
    stable(bagnoldwf.run(p), p)


@pytest.mark.parametrize("dt", [0.1, 0.2])
def test_default_and_twice_the_time_step(dt):
    p = Params(N=256, phi=0.86, rate=1e-3, strain=0.5, dt=dt, sample_strain=0.005, seed=4)
    stable(bagnoldwf.run(p), p)


def test_dt_beyond_the_contact_stability_limit_is_refused():
    with pytest.raises(ParameterError, match="stability limit"):
        Params(dt=0.8)


def test_strain_30_many_flips_stress_continuous():
    p = Params(N=128, phi=0.85, rate=1e-2, strain=30.0, sample_strain=0.001, seed=5)
    res = bagnoldwf.run(p)
    stable(res, p)
    c = res.columns
    flips = np.nonzero(np.diff(c["xy"]) < 0)[0]
    assert len(flips) >= 29
    d = np.abs(np.diff(c["pxy_el"]))
    # a flip is an exact symmetry: the stress change across it is an ordinary step's change
    assert d[flips].max() < np.quantile(d, 0.999) * 3


def test_tiny_rate_short_strain():
    p = Params(N=256, phi=0.84, rate=1e-7, strain=2e-4, sample_strain=2e-6, seed=6)
    stable(bagnoldwf.run(p), p)


def test_smallest_system():
    p = Params(N=16, phi=0.84, rate=1e-3, strain=2.0, sample_strain=0.005, seed=7)
    stable(bagnoldwf.run(p), p)


def test_largest_system_short():
    p = Params(N=65536, phi=0.84, rate=1e-3, strain=0.02, sample_strain=0.0002, seed=8)
    stable(bagnoldwf.run(p), p)


def test_too_small_a_system_is_refused():
    with pytest.raises(ParameterError, match="N"):
        Params(N=8)
