"""The closed loop's planner on synthetic tables with known answers (pure, no LAMMPS)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from bagnoldwf.campaign import propose as P
from bagnoldwf.model import Params

FIT = P.FitUsed(phi_J=0.8430, phi_J_err=2e-4, inv_znu=0.30, inv_znu_err=0.01, source="given")
RATES = [1e-3, 3e-4, 1e-4]
PHIS = [0.830, 0.835, 0.840, 0.843, 0.846, 0.850, 0.855]
C_TRUE = 4.0  #: err_rel^2 N strain (1 - discard) of every synthetic row


def table(C=C_TRUE, phis=PHIS, rates=RATES, tau=0.05, N=256, strain=2.0) -> pd.DataFrame:
    rel = math.sqrt(C / (N * strain * 0.8))
    rows = [
        {"phi": phi, "rate": r, "p": 1.0, "p_err": rel, "sigma": 0.1, "sigma_err": 0.1 * rel,
         "N": N, "strain": strain, "tau_p": tau, "tau_sigma": tau / 2, "seed": 1}
        for r in rates for phi in phis
    ]  # fmt: skip
    return pd.DataFrame(rows)


def cost(p: Params, random_start: bool) -> float:
    return p.N * p.nsteps / 1e7 + (5.0 if random_start else 0.0)


def test_points_cover_the_window_and_stay_inside_it():
    rate = 3e-5
    prop = P.propose(table(), FIT, rate, Params(N=256), cost, P.Settings(x_max=0.5, dx=0.1))
    window = [r for r in prop.runs if r.role == "window"]
    half = 0.5 + FIT.phi_J_err / rate**FIT.inv_znu
    xs = np.array([r.x for r in window])
    assert np.all(np.abs(xs) <= half + 1e-6)
    # covered: no gap wider than 1.5 dx, and the edges within 1.5 dx of the window's ends
    xs.sort()
    assert np.all(np.diff(xs) <= 1.5 * 0.1 + 1e-6)
    assert xs[0] <= -half + 0.15 and xs[-1] >= half - 0.15
    # x is what the fit says it is
    for r in window:
        assert r.x == pytest.approx((r.phi - FIT.phi_J) / rate**FIT.inv_znu)


def test_new_phi_gets_its_whole_chain_and_existing_phi_continues():
    rate = 3e-5
    prop = P.propose(table(), FIT, rate, Params(N=256), cost)
    by_phi: dict[float, list] = {}
    for r in prop.runs:
        by_phi.setdefault(r.phi, []).append(r)
    for phi, runs in by_phi.items():
        rates = sorted(r.rate for r in runs)
        if round(phi, 6) in {round(p, 6) for p in PHIS}:
            assert rates == [rate]  # continues the stored chain
        else:
            assert rates == sorted([rate, *RATES])  # the ancestors at every larger rate
        # every link names the end state of the next larger rate at the same phi; the largest
        # rate starts from a random configuration
        for r in runs:
            larger = [q for q in RATES if q > r.rate]
            want = Params(N=256, phi=phi, rate=min(larger), seed=1).name if larger else None
            assert r.start == want


def test_strain_reaches_the_target_error():
    """err_rel^2 = C/(N strain (1 - f)): with C known, the strain is C / (N (1-f) eps^2)."""
    rate = 3e-5
    prop = P.propose(table(), FIT, rate, Params(N=256), cost,
                     P.Settings(target_err=0.05, strain_min=0.01, strain_max=1e4))  # fmt: skip
    want = C_TRUE / (256 * 0.8 * 0.05**2)
    for r in prop.runs:
        if r.role == "window":
            assert r.strain == pytest.approx(want, rel=1e-9)


def test_strain_follows_the_measured_rate_dependence():
    """C ~ rate^-0.5 between the two lowest rates is carried on to the new rate."""
    t = table()
    t.loc[np.isclose(t["rate"], 1e-4), ["p_err", "sigma_err"]] *= math.sqrt((1e-4 / 3e-4) ** -0.5)
    prop = P.propose(t, FIT, 1e-5, Params(N=256), cost,
                     P.Settings(target_err=0.05, strain_min=0.01, strain_max=1e4))  # fmt: skip
    c_new = C_TRUE * (1e-4 / 3e-4) ** -0.5 * (1e-5 / 1e-4) ** -0.5
    main = [r for r in prop.runs if r.role == "window"]
    assert main[0].strain == pytest.approx(c_new / (256 * 0.8 * 0.05**2), rel=1e-6)


def test_strain_is_bounded():
    prop = P.propose(table(C=1e6), FIT, 3e-5, Params(N=256), cost,
                     P.Settings(strain_min=0.5, strain_max=7.0))  # fmt: skip
    assert max(r.strain for r in prop.runs if r.role == "window") == 7.0


def test_sampling_interval_from_tau():
    prop = P.propose(table(tau=0.02), FIT, 3e-5, Params(N=256), cost)
    for r in prop.runs:
        assert r.sample_strain <= 0.5 * 0.02 + 1e-12
        assert r.sample_strain <= r.strain * 0.8 / P.TARGET_SAMPLES + 1e-12


def test_budget_drops_the_largest_x_first():
    full = P.propose(table(), FIT, 3e-5, Params(N=256), cost)
    budget = 0.6 * full.cpu_s
    cut = P.propose(table(), FIT, 3e-5, Params(N=256), cost, P.Settings(budget_cpu=budget))
    assert cut.cpu_s <= budget
    assert cut.dropped
    kept = max(abs(r.x) for r in cut.runs if r.role == "window")
    dropped_x = [abs(P.x_of(p, 3e-5, FIT.phi_J, FIT.inv_znu)) for p in cut.dropped]
    assert min(dropped_x) >= kept - 1e-9


def test_refuses_a_rate_not_below_the_store():
    with pytest.raises(P.ProposalError, match="not below"):
        P.propose(table(), FIT, 1e-3, Params(N=256), cost)


def test_fit_from_table_recovers_a_synthetic_truth():
    from bagnold_analysis.synthetic import Sampling, TruthParameters, synthetic_table

    truth = TruthParameters()
    t = synthetic_table(truth, Sampling(), seed=3)
    t["tau_p"] = t["tau_sigma"] = 0.05
    fit = P.fit_from_table(t, 0.5)
    assert abs(fit.phi_J - truth.phi_J) < 5 * fit.phi_J_err + 1e-4
    assert "leading fit" in fit.source


def test_next_rate_follows_the_ladder_and_reaches_the_floor():
    from bagnoldwf.campaign.loop import next_rate

    ladder = [1e-3, 3e-4, 1e-4, 3e-5, 1e-5]  # factor 10^(1/2)
    assert next_rate(ladder, [1e-5, 1e-4]) == 3.16e-6
    # 3.16e-6 / 3.162 = 9.99e-7 is within sqrt(factor) of the floor 1e-6: the floor itself
    assert next_rate(ladder, [3.16e-6], floor=1e-6) == 1e-6
    assert next_rate(ladder, [1e-6], floor=1e-6) < 1e-6  # below the floor: the loop stops
