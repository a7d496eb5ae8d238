"""The constant-pressure route (Eqs. 25, 26): the laws' parameters recovered from seeded synthetic
constant-pressure tables, with honest errors, and what the route refuses."""

import numpy as np
import pandas as pd
import pytest
from bagnold_analysis.errors import AnalysisError
from bagnold_analysis.laws.pressure_route import pressure_points, pressure_route

TRUE = {"phi_J": 0.8433, "a": 0.40, "C_phi": 0.5, "mu_J": 0.10, "b": 0.39, "C_mu": 1.2}


def _table(seed, n=14, rel_phi=2e-4, rel_mu=0.01, rel_p=0.005):
    """Constant-pressure rows along I = 1e-5..1e-2: phi and mu from the laws with seeded noise of
    the stated relative size (the errors quoted are those sizes: honest), and rate, p consistent."""
    rng = np.random.default_rng(seed)
    I = np.geomspace(1e-5, 1e-2, n)
    rate = np.full(n, 1e-4)
    p = (rate / I) ** 2 * (1 + rel_p * rng.standard_normal(n))
    I_meas = rate / np.sqrt(p)  # what the rows say; the laws hold at the true I
    phi = TRUE["phi_J"] - TRUE["C_phi"] * I ** TRUE["a"]
    mu = TRUE["mu_J"] + TRUE["C_mu"] * I ** TRUE["b"]
    phi_err, mu_err = rel_phi * phi, rel_mu * mu
    return pd.DataFrame({
        "phi": phi + phi_err * rng.standard_normal(n), "phi_err": phi_err, "rate": rate,
        "p": p, "p_err": rel_p * p, "sigma": mu * p, "sigma_err": mu * p * rel_mu,
        "mu": mu + mu_err * rng.standard_normal(n), "mu_err": mu_err, "I_true": I, "I": I_meas,
    })  # fmt: skip


def test_recovers_a_and_b_and_their_errors_are_honest():
    pulls = {k: [] for k in ("phi_J", "a", "mu_J", "b")}
    for seed in range(20):
        r = pressure_route(_table(seed))
        dil, fr = r["dilatancy"], r["friction"]
        assert dil.converged and fr.converged, (dil.message, fr.message)
        for f, names in ((dil, ("phi_J", "a")), (fr, ("mu_J", "b"))):
            for k in names:
                i = f.names.index(k)
                pulls[k].append((f.params[i] - TRUE[k]) / f.stderr[i])
    for k, v in pulls.items():
        v = np.array(v)
        assert abs(v.mean()) < 1.0, (k, v)  # unbiased within the spread of 20 seeds
        assert 0.5 < v.std() < 1.6, (k, v)  # the quoted errors are the real scatter
    beta, ebeta = dil.derived["beta"]
    assert beta == pytest.approx(2 / dil.params[1]) and ebeta > 0
    wn, ewn = fr.derived["omega_nu"]
    assert wn == pytest.approx(fr.params[1] / dil.params[1]) and ewn > 0


def test_a_wrong_exponent_is_seen():
    """phi generated with a = 0.55 gives a fitted a many errors away from 0.40."""
    t = _table(1)
    t["phi"] = TRUE["phi_J"] - TRUE["C_phi"] * t["I_true"] ** 0.55
    a = pressure_route(t)["dilatancy"]
    i = a.names.index("a")
    assert abs(a.params[i] - 0.55) < 3 * a.stderr[i]
    assert abs(a.params[i] - 0.40) > 10 * a.stderr[i]


def test_window_and_refusals():
    t = _table(2)
    pts = pressure_points(t, I_max=1e-3)
    assert pts["I"].max() <= 1e-3 and len(pts) < len(t)
    np.testing.assert_allclose(pts["I"], pts["rate"] / np.sqrt(pts["p"]))
    few = pressure_route(t, I_max=2e-5)["dilatancy"]
    assert not few.converged and "too few" in few.message
    with pytest.raises(AnalysisError, match="phi_err"):
        pressure_route(t.drop(columns="phi_err"))
