"""Hard-core limit (Sec. V D): point selection rule and the three constituent-law fits."""

import numpy as np
import pandas as pd
import pytest
from bagnold_analysis import AnalysisError
from bagnold_analysis.laws.hardcore import (
    fit_dilatancy,
    fit_friction_phi,
    fit_friction_rate,
    hardcore_analysis,
    hardcore_points,
)
from bagnold_analysis.validation.synthetic import synthetic_table


def _table(phi, rate, p, sigma, rel=0.01, seed=0):
    rng = np.random.default_rng(seed)
    p = p * (1 + rel * rng.standard_normal(p.size))
    sigma = sigma * (1 + rel * rng.standard_normal(p.size))
    return pd.DataFrame({"phi": phi, "rate": rate, "p": p, "p_err": rel * np.abs(p),
                         "sigma": sigma, "sigma_err": rel * np.abs(sigma)})  # fmt: skip


def test_hardcore_rule_keeps_rate_independent_bagnold_coefficients():
    rates = np.array([1e-7, 1e-6, 1e-5, 1e-4])
    phi = np.repeat([0.80, 0.84], 4)
    rate = np.tile(rates, 2)
    B = np.where(phi == 0.80, 1e6, 1e6 * (rate / 1e-7) ** -0.5)  # 0.84: B depends on rate
    B = np.where((phi == 0.80) & (rate == 1e-4), 0.5e6, B)  # 0.80: leaves the plateau at 1e-4
    t = pd.DataFrame({"phi": phi, "rate": rate, "p": B * rate**2, "p_err": 1e-3 * B * rate**2,
                      "sigma": 0.1 * B * rate**2, "sigma_err": 1e-4 * B * rate**2})  # fmt: skip
    pts = hardcore_points(t)
    assert set(pts["phi"]) == {0.80}
    assert sorted(pts["rate"]) == [1e-7, 1e-6, 1e-5]
    np.testing.assert_allclose(pts["I"], pts["rate"] / np.sqrt(pts["p"]))


def test_two_seeds_of_one_rate_are_not_a_plateau():
    """Near phi_J B_p grows as the rate falls; two realisations (seeds) at the lowest rate agree
    within their errors, which must not count as a rate-independent plateau (each chain alone:
    none has one). Far below phi_J both chains have theirs."""
    rates = np.array([3e-5, 1e-4, 3e-4])
    rows = []
    for phi in (0.80, 0.842):
        for seed in (1, 2):
            for r in rates:
                B = 1e6 if phi == 0.80 else 1e6 * (r / 3e-5) ** -1.5
                rows.append({"phi": phi, "rate": r, "seed": seed, "N": 4096, "p": B * r**2,
                             "p_err": 0.02 * B * r**2, "sigma": 0.1 * B * r**2,
                             "sigma_err": 2e-3 * B * r**2})  # fmt: skip
    pts = hardcore_points(pd.DataFrame(rows))
    assert set(pts["phi"]) == {0.80}
    assert sorted(pts["seed"]) == [1, 1, 1, 2, 2, 2]


def test_friction_law_whose_phi_J_ends_at_the_largest_phi_is_not_determined():
    """Data whose singular point is their own largest phi (as near phi_J, where the hard-core
    rule must not reach): phi_J free runs to its bound, the largest phi, and the law is not
    determined, saying why; with the singular point beyond the data it is found."""
    rng = np.random.default_rng(0)
    phi = np.repeat(np.linspace(0.841, 0.844, 4), 2)
    e = np.full(phi.size, 1e-3)
    mu = 0.108 + 0.2 * (0.844 - phi) ** 0.8 + e * rng.standard_normal(phi.size)
    straight = pd.DataFrame({"phi": phi, "mu": mu, "mu_err": e})
    r = fit_friction_phi(straight)
    assert not r.converged and "phi_J at its bound" in r.message
    for seed in (0, 1, 2):
        rng = np.random.default_rng(seed)
        phi = np.linspace(0.80, 0.841, 18)
        e = np.full(phi.size, 1e-4)
        mu = 0.095 + 1.5 * (0.842 - phi) ** 0.6 + e * rng.standard_normal(phi.size)
        r = fit_friction_phi(pd.DataFrame({"phi": phi, "mu": mu, "mu_err": e}))
        assert r.converged and abs(r.value("phi_J") - 0.842) < 3 * r.stderr[0]


def test_without_hard_core_points_the_rate_law_is_still_fitted():
    """No plateau anywhere (every B_p grows as the rate falls): Eqs. (29) and (32) are
    undetermined and say why; Eq. (38), mu(rate) at the phi nearest the scaling phi_J, needs no
    hard-core point and is fitted; with no phi for it either, the analysis refuses."""
    rng = np.random.default_rng(4)
    rates = np.geomspace(3e-5, 1e-3, 7)
    rows = [{"phi": phi, "rate": r, "p": r**0.5, "p_err": 0.01 * r**0.5,
             "sigma": (0.1 + 0.8 * r**0.4 + 2e-4 * rng.standard_normal()) * r**0.5,
             "sigma_err": 2e-4 * r**0.5} for phi in (0.841, 0.842, 0.843) for r in rates]  # fmt: skip
    t = pd.DataFrame(rows)
    t["mu"], t["mu_err"] = t["sigma"] / t["p"], 2e-4
    res = hardcore_analysis(t, phi_J_scaling=0.8421)
    for law in ("dilatancy", "friction_phi"):
        assert not res[law].converged and res[law].n_points == 0
        assert "no point of the table is in the hard-core limit" in res[law].message
    fr = res["friction_rate"]
    assert fr.converged and fr.points["phi"].iloc[0] == 0.842
    assert abs(fr.value("omega_z") - 0.4) < 3 * fr.stderr[2]
    with pytest.raises(AnalysisError, match="hard-core limit"):
        hardcore_analysis(t)


def test_dilatancy_fit_recovers_power_law():
    phi = np.linspace(0.80, 0.838, 15)
    I = 2.0 * (0.8420 - phi) ** (1 / 0.40)
    rate = np.full(phi.size, 1e-7)
    p = (rate / I) ** 2
    pts = _table(phi, rate, p, 0.1 * p, rel=0.004, seed=3)
    pts["I"] = pts["rate"] / np.sqrt(pts["p"])
    pts["I_err"] = 0.5 * pts["I"] * pts["p_err"] / pts["p"]
    r = fit_dilatancy(pts)
    assert r.converged
    for name, true in (("phi_J", 0.8420), ("a", 0.40), ("C", 2.0)):
        assert abs(r.value(name) - true) < 3 * r.stderr[r.names.index(name)], name
    assert r.derived["beta"][0] == pytest.approx(2 / r.value("a"))


def test_friction_laws_recover_parameters():
    rng = np.random.default_rng(5)
    phi = np.linspace(0.825, 0.8415, 18)
    mu = 0.095 + 1.5 * (0.8420 - phi) ** 1.0
    e = np.full(phi.size, 2e-4)
    pts = pd.DataFrame({"phi": phi, "mu": mu + e * rng.standard_normal(phi.size), "mu_err": e})
    r = fit_friction_phi(pts, phi_J=0.8420)
    assert r.converged
    assert abs(r.value("omega_nu") - 1.0) < 3 * r.stderr[1]
    assert abs(r.value("mu_J") - 0.095) < 3 * r.stderr[2]

    rate = np.geomspace(2e-8, 1e-4, 12)
    mu_r = 0.1 + 0.8 * rate**0.4
    t = _table(np.full(12, 0.8420), rate, np.ones(12), mu_r, rel=1e-9)
    t["mu"] = mu_r + 2e-4 * rng.standard_normal(12)
    t["mu_err"] = 2e-4
    fr = fit_friction_rate(t, 0.8420)
    assert fr.converged
    assert abs(fr.value("omega_z") - 0.4) < 3 * fr.stderr[2]


def test_hardcore_analysis_on_crossover_table():
    t = synthetic_table(kind="crossover", x_sample_max=None, seed=3)
    res = hardcore_analysis(t)
    dil = res["dilatancy"]
    assert dil.converged and dil.n_points >= 10
    assert dil.value("phi_J") > dil.points["phi"].max()
    assert 0.2 < dil.value("a") < 0.7
    assert "B_p" in dil.rule and res["friction_rate"].n_points >= 4


@pytest.fixture(scope="module")
def crossover():
    return synthetic_table(kind="crossover", x_sample_max=None, seed=3)


def test_dilatancy_bias_is_stated_and_real(crossover):
    """Sec. V D: without corrections to scaling the hard-core dilatancy fit overestimates a and
    so underestimates beta = 2/a and phi_J. On a crossover table with a correction (truth known)
    the bias is many of its own errors, in the stated direction, and the output says so."""
    from bagnold_analysis.validation.synthetic import TruthParameters

    truth = TruthParameters()
    dil = hardcore_analysis(crossover, phi_J_scaling=truth.phi_J)["dilatancy"]
    assert dil.converged
    a, a_err = dil.value("a"), dil.stderr[1]
    assert a - 2 / truth.beta > 5 * a_err
    assert dil.derived["beta"][0] < truth.beta
    assert dil.value("phi_J") < truth.phi_J
    assert "known bias" in dil.to_dict()["message"] and "too small beta" in dil.message


def test_friction_law_falls_back_to_the_scaling_phi_J(crossover):
    pts = hardcore_points(crossover)
    free = fit_friction_phi(pts)
    res = hardcore_analysis(crossover, phi_J_scaling=0.8420)["friction_phi"]
    if free.converged:  # nothing to fall back from: the free fit is the result
        assert res.value("phi_J") == pytest.approx(free.value("phi_J"))
    else:
        assert res.converged and res.value("phi_J") == 0.8420
        assert "fixed at 0.842 from the scaling fit" in res.message


def test_friction_rate_at_the_phi_nearest_the_scaling_phi_J(crossover):
    """Eq. (38) at the table's phi nearest the corrections-fit phi_J (paper: 0.8434 beside
    0.84335), not nearest the (biased) hard-core phi_J."""
    phis = np.unique(crossover["phi"])
    target = 0.84213
    res = hardcore_analysis(crossover, phi_J_scaling=target)
    nearest = phis[np.argmin(np.abs(phis - target))]
    assert res["friction_rate"].rule == f"rows at phi = {nearest}"
    dil_phi = phis[np.argmin(np.abs(phis - res["dilatancy"].value("phi_J")))]
    assert nearest != dil_phi  # the choice matters on this table
