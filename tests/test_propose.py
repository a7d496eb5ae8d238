"""The closed loop's planner on synthetic tables with known answers (pure, no LAMMPS)."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bagnoldwf.campaign import propose as P
from bagnoldwf.model import ParameterError, Params

BIN = Path(sys.executable).with_name("bagnoldwf")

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


def ST(**kw) -> P.Settings:
    """Settings that keep the store's N and one seed (the rules of placement, strain and chains
    alone)."""
    return P.Settings(**{"min_l_over_xi": 0.0, "seed_points": 0, **kw})


def test_points_cover_the_window_and_stay_inside_it():
    rate = 3e-5
    prop = P.propose(table(), FIT, rate, Params(N=256), cost, ST(x_max=0.5, dx=0.1))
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
    prop = P.propose(table(), FIT, rate, Params(N=256), cost, ST())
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
                     ST(target_err=0.05, strain_min=0.01, strain_max=1e4))  # fmt: skip
    want = C_TRUE / (256 * 0.8 * 0.05**2)
    for r in prop.runs:
        if r.role == "window":
            assert r.strain == pytest.approx(want, rel=1e-9)


def test_strain_follows_the_measured_rate_dependence():
    """C ~ rate^-0.5 between the two lowest rates is carried on to the new rate."""
    t = table()
    t.loc[np.isclose(t["rate"], 1e-4), ["p_err", "sigma_err"]] *= math.sqrt((1e-4 / 3e-4) ** -0.5)
    prop = P.propose(t, FIT, 1e-5, Params(N=256), cost,
                     ST(target_err=0.05, strain_min=0.01, strain_max=1e4))  # fmt: skip
    c_new = C_TRUE * (1e-4 / 3e-4) ** -0.5 * (1e-5 / 1e-4) ** -0.5
    main = [r for r in prop.runs if r.role == "window"]
    assert main[0].strain == pytest.approx(c_new / (256 * 0.8 * 0.05**2), rel=1e-6)


def test_strain_is_bounded():
    prop = P.propose(table(C=1e6), FIT, 3e-5, Params(N=256), cost,
                     P.Settings(strain_min=0.5, strain_max=7.0))  # fmt: skip
    assert max(r.strain for r in prop.runs if r.role == "window") == 7.0


def test_every_run_is_long_enough_for_its_error_to_converge():
    """A point whose error alone asks for little strain (C small) still gets the strain whose
    kept series spans CONVERGED_MARGIN x TAU_RESOLVED tau, ancestors too; and a series of that
    length at the proposed sampling, with that autocorrelation time, has errors that
    stats.estimate calls converged (the rule the fits' row rule applies)."""
    from bagnoldwf import stats

    tau = 0.1
    prop = P.propose(table(C=1e-3, tau=tau), FIT, 3e-5, Params(N=256), cost,
                     ST(target_err=0.05, strain_min=0.01, strain_max=1e4))  # fmt: skip
    least = P.CONVERGED_MARGIN * stats.TAU_RESOLVED * tau / 0.8
    assert {r.role for r in prop.runs} == {"window", "ancestor"}
    assert all(r.strain >= least * (1 - 1e-9) for r in prop.runs)
    r = next(r for r in prop.runs if r.role == "window")
    n = int(r.strain * 0.8 / r.sample_strain)
    t_int = tau / r.sample_strain  # tau_int in samples; AR(1): (1 + a) / (2 (1 - a))
    a = (2 * t_int - 1) / (2 * t_int + 1)
    rng = np.random.default_rng(3)
    kept = []
    for _ in range(40):
        x = np.empty(n)
        x[0] = rng.normal()
        for i in range(1, n):
            x[i] = a * x[i - 1] + math.sqrt(1 - a * a) * rng.normal()
        kept.append(stats.estimate(x).converged)
    # the margin covers most of the scatter of the estimated tau: 90 % of such series converge
    # (200 of them measured), so 40 give 36 +- 1.9; at the bare 50 tau 79 % do
    assert sum(kept) >= 32
    # and without the margin's rule the strain of the error alone is far too short
    assert P.strain_for(1e-3, 256, 0.05, 0.2, (0.01, 1e4)) < 0.1 * least
    assert P.converged_strain(math.nan, 0.2) == 0.0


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
    from bagnold_analysis.validation.synthetic import Sampling, TruthParameters, synthetic_table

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


# ----------------------------------------------------------------------------- issue 27, 30


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf, 1.0, 2.5])
def test_a_rate_outside_0_1_is_refused_by_name(bad):
    """issue 30 item 1: 0 gave a ZeroDivisionError, -1 a TypeError, nan a misleading message."""
    with pytest.raises(ParameterError, match=r"rate=.*0 < rate < 1"):
        P.propose(table(), FIT, bad, Params(N=256), cost, ST())


@pytest.mark.parametrize("bad", ["0", "-1", "nan", "inf"])
def test_propose_command_refuses_a_bad_rate_before_reading_the_store(bad, tmp_path):
    """exit 2, the parameter, its value and the range named; no traceback, nothing written
    (the store need not even exist: the rate is checked first)."""
    out = tmp_path / "plan.toml"
    r = subprocess.run([str(BIN), "propose", str(tmp_path / "no-store"), "--rate", bad,
                        "--write", str(out)], capture_output=True, text=True)  # fmt: skip
    assert r.returncode == 2, r.stderr
    assert "rate=" in r.stderr and "0 < rate < 1" in r.stderr and "Traceback" not in r.stderr
    assert not out.exists() and sorted(tmp_path.iterdir()) == []


def test_a_fit_whose_phi_J_error_exceeds_the_window_is_refused_by_name():
    """The store of issue 27: phi_J = 0.8629 +- 0.028 placed 109 runs at 3.16e-7."""
    wide = P.FitUsed(0.8629, 0.028, 0.133, 0.34, "leading fit of p, rate_max 1e-06")
    with pytest.raises(P.ProposalError, match=r"leading fit of p, rate_max 1e-06.*--phi-J"):
        P.propose(table(), wide, 3.16e-7, Params(N=256), cost, ST())
    # a phi_J error inside the narrowest window (1/znu at its upper end) is accepted
    sharp = P.FitUsed(0.8430, 1e-4, 0.30, 0.02, "sharp")
    assert 1e-4 < 2 * 0.5 * (3.16e-7) ** 0.30  # the central window would hold even more
    assert P.propose(table(), sharp, 3.16e-7, Params(N=256), cost, ST()).runs
    blunt = P.FitUsed(0.8430, 0.01, 0.30, 0.02, "blunt")  # 0.01 > 2 x 0.5 x 3.16e-7^0.32 = 0.0083
    with pytest.raises(P.ProposalError, match="blunt"):
        P.propose(table(), blunt, 3.16e-7, Params(N=256), cost, ST())


def test_N_is_the_smallest_with_L_over_xi_at_the_new_rate():
    from bagnold_analysis.table.finite_size import box_side, correlation_length, default_amplitude

    st, rate = P.Settings(seed_points=0), 1e-5
    prop = P.propose(table(), FIT, rate, Params(N=256), cost, st)
    Ns = {r.N for r in prop.runs}
    assert len(Ns) == 1
    (N,) = Ns
    inv_z = FIT.inv_znu * 1.15
    xi = correlation_length(rate, default_amplitude(inv_z), inv_z)
    assert box_side(N, FIT.phi_J) / xi >= st.min_l_over_xi  # safe
    assert box_side(N // 4, FIT.phi_J) / xi < st.min_l_over_xi  # and the smallest such
    assert N > 256
    # a new N has no chain in the store: every phi runs its whole chain at that N
    for phi in {r.phi for r in prop.runs}:
        assert sorted(r.rate for r in prop.runs if r.phi == phi) == sorted([rate, *RATES])
    assert any(f"N = {N}" in n for n in prop.notes)


def test_the_loop_plan_runs_the_chosen_N(tmp_path):
    from bagnoldwf.campaign import loop
    from bagnoldwf.campaign.plan import Plan

    prop = P.propose(table(), FIT, 1e-5, Params(N=256), cost, P.Settings(seed_points=0))
    pl = Plan(out=str(tmp_path), seeds=(1,), phis=(), rates=(1e-3,), strains={1e-3: 1.0},
              params={"N": 256})  # fmt: skip
    step = loop.proposal_plan(pl, prop)
    assert step.params["N"] == prop.runs[0].N != 256
    assert len(step.runs) == len(prop.runs)


def test_settings_default_rule_is_the_analysis_rule():
    from bagnold_analysis.table.finite_size import MIN_L_OVER_XI

    assert P.Settings().min_l_over_xi == MIN_L_OVER_XI


def _seeded(scatter: float) -> pd.DataFrame:
    """The planner's table with a second seed at every point of the smallest rate, off by a
    relative ``scatter`` (alternating sign) beyond the runs' own errors."""
    t = table(C=0.04)  # relative errors of 1 %
    low = t[np.isclose(t["rate"], min(RATES))].copy()
    low["seed"] = 2
    sign = np.where(np.arange(len(low)) % 2 == 0, 1.0, -1.0)
    low["p"] *= 1 + sign * scatter
    low["sigma"] *= 1 + sign * scatter
    return pd.concat([t, low], ignore_index=True)


def test_a_second_seed_where_the_realisation_scatter_exceeds_the_target():
    """More strain cannot reduce the scatter between realisations: a second seed can."""
    st = ST(target_err=0.03)
    prop = P.propose(_seeded(0.10), FIT, 3e-5, Params(N=256, seed=1), cost, st)
    assert {r.seed for r in prop.runs if r.role == "window"} == {1, 2}
    # the second seed's chain is its own: its runs start from seed-2 states (or at random)
    for r in prop.runs:
        if r.seed == 2 and r.start is not None:
            assert r.start.endswith("_seed2")
    assert any("second seed" in n for n in prop.notes)
    one = P.propose(_seeded(0.0), FIT, 3e-5, Params(N=256, seed=1), cost, st)
    assert {r.seed for r in one.runs} == {1}


def test_unmeasured_scatter_is_said():
    prop = P.propose(table(), FIT, 3e-5, Params(N=256), cost, ST())
    assert any("unmeasured" in n for n in prop.notes)


def _window_seeds(prop) -> dict[float, set[int]]:
    out: dict[float, set[int]] = {}
    for r in prop.runs:
        if r.role == "window":
            out.setdefault(r.phi, set()).add(r.seed)
    return out


def _nearest(prop, k: int) -> set[float]:
    return set(sorted({r.phi for r in prop.runs}, key=lambda ph: abs(ph - FIT.phi_J))[:k])


def test_the_points_nearest_phi_J_get_a_second_seed_to_measure_the_scatter():
    """seed_points = 4 (the default): a second, independent chain at the four points nearest
    phi_J, where the scatter is unmeasured; the others keep one seed."""
    prop = P.propose(table(), FIT, 3e-5, Params(N=256, seed=1), cost, ST(seed_points=4))
    seeds = _window_seeds(prop)
    near = _nearest(prop, 4)
    assert len(seeds) > 4
    assert {ph for ph, s in seeds.items() if s == {1, 2}} == near
    assert all(s == {1} for ph, s in seeds.items() if ph not in near)
    # the second seed's chain runs from its own random start at the largest rate
    for ph in near:
        chain = sorted((r for r in prop.runs if r.phi == ph and r.seed == 2), key=lambda r: -r.rate)
        assert chain[0].start is None and chain[0].rate == max(RATES)
        assert [r.rate for r in chain] == [*sorted(RATES, reverse=True), 3e-5]
    assert any("second seed" in n and "unmeasured" in n for n in prop.notes)


def test_a_third_seed_near_phi_J_where_the_measured_scatter_exceeds_the_target():
    st = ST(seed_points=4, target_err=0.03)
    prop = P.propose(_seeded(0.10), FIT, 3e-5, Params(N=256, seed=1), cost, st)
    seeds = _window_seeds(prop)
    near = _nearest(prop, 4)
    assert {ph for ph, s in seeds.items() if s == {1, 2, 3}} == near
    assert all(s == {1} for ph, s in seeds.items() if ph not in near)
    low = P.propose(_seeded(0.0), FIT, 3e-5, Params(N=256, seed=1), cost, st)
    assert {ph for ph, s in _window_seeds(low).items() if s == {1, 2}} == _nearest(low, 4)


def test_a_rate_the_store_holds_proposes_only_what_it_lacks():
    """A second pass at a stored rate (the seeds of issue 31 at the grid's last rate): the runs
    the store has are not proposed again, the second seeds near phi_J are."""
    t = table()
    rate = min(RATES)
    prop = P.propose(t[t["rate"] > rate * 1.5], FIT, rate, Params(N=256), cost, ST(seed_points=4))
    again = P.propose(t, FIT, rate, Params(N=256), cost, ST(seed_points=4))
    stored = {round(p, 6) for p in t.loc[np.isclose(t["rate"], rate), "phi"]}
    for r in again.runs:
        assert not (r.seed == 1 and r.rate == rate and round(r.phi, 6) in stored)
    assert {r.seed for r in again.runs if r.role == "window" and round(r.phi, 6) in stored} == {2}
    assert again.cpu_s < prop.cpu_s


def test_the_window_holds_the_systematic_interval_of_phi_J():
    """A systematic interval wider than the statistical error widens the window to hold it."""
    rate = 3e-5
    wide = dataclasses.replace(FIT, phi_J_sys=(FIT.phi_J - 0.004, FIT.phi_J + 0.001))
    base = P.window_phis(FIT, rate, 0.5, 0.1, [])
    more = P.window_phis(wide, rate, 0.5, 0.1, [])
    scale, step = rate**FIT.inv_znu, 0.1 * rate**FIT.inv_znu
    lo, hi = FIT.phi_J - 0.004 - 0.5 * scale, FIT.phi_J + 0.001 + 0.5 * scale
    assert lo - 1e-9 <= min(more) <= lo + step and hi - step <= max(more) <= hi + 1e-9
    assert min(more) < min(base) - 0.003 and max(more) > max(base)
    assert wide.phi_J_band == (FIT.phi_J - 0.004, FIT.phi_J + 0.001)


def _grid(rates, N=256, seed=1):
    """A coarse first grid, 7 phi (0.830 to 0.855 and phi_J) x len(rates), from the
    leading-form truth (no correction to scaling)."""
    from bagnold_analysis.validation.synthetic import LEADING_TRUTH, Sampling, realistic_table

    s = Sampling(rates=rates, phi_min=0.83, phi_max=0.855, coarse_step=0.005, fine_step=0.005,
                 fine_halfwidth=0.0, rel_err_fast=0.01, rel_err_slow=0.02)  # fmt: skip
    t = realistic_table(LEADING_TRUTH, s, N=N, finite_size=None, realisations=None,
                        x_sample_max=10.0, seed=seed)  # fmt: skip
    t["tau_p"] = t["tau_sigma"] = 0.05
    return t


def test_a_coarse_first_grid_gets_a_first_step_and_says_how():
    """N = 256, 7 phi x 3 rates (issue 27: "no leading fit converged ... give --phi-J"): the
    rows at 1e-4 are finite-size unsafe at N = 256, so two rates are left, too few for free
    exponents; the planner holds them at the paper's values and says so."""
    t = _grid((1e-3, 3e-4, 1e-4))
    assert len(t) == 21
    rate = 3.16e-5
    fit = P.fit_from_table(t, 0.5, rate=rate)
    assert fit.fallback in ("widened", "prior")
    assert "Table I" in fit.source or "widened" in fit.source
    prop = P.propose(t, fit, rate, Params(N=256), cost, P.Settings())
    assert prop.runs and any("fallback" in n for n in prop.notes)
    # the window it places holds the truth's phi_J within the fit's error and the window
    assert abs(fit.phi_J - 0.842) < max(3 * fit.phi_J_err, 0.5 * 2 * 0.5 * rate**fit.inv_znu)


def test_fits_on_two_rates_with_free_exponents_are_refused():
    """With two rates f1 absorbs the exponents: "acceptable" at chi2/dof 0.24, phi_J 3 sigma
    off (module doc of planfit)."""
    t = _grid((1e-3, 3e-4))
    fit = P.fit_from_table(t, 0.5, rate=1e-4)
    assert fit.fallback == "prior"


def test_no_acceptable_fit_is_refused_naming_every_fit_tried():
    t = _grid((1e-3, 3e-4, 1e-4, 3e-5), N=16384)
    rng = np.random.default_rng(5)
    t["p"] *= np.exp(rng.normal(0, 0.5, len(t)))  # far beyond the quoted errors: no form fits
    t["sigma"] *= np.exp(rng.normal(0, 0.5, len(t)))
    with pytest.raises(P.ProposalError) as exc:
        P.fit_from_table(t, 0.5, rate=1e-5)
    msg = str(exc.value)
    assert "not acceptable" in msg and "widened" in msg and "prior" in msg and "--phi-J" in msg
