"""The accuracy study's arithmetic on seeded synthetic studies with known answers (pure, no LAMMPS):
its error bars are stats.estimate's, the dt-bias order is fitted or the scheme's, an unresolved
bias never makes the recommendation dearer, and the plan spends the budget (issue 15, item 1)."""

import math

import numpy as np
import pytest

from bagnoldwf import samples, stats
from bagnoldwf.campaign import costmodel as C
from bagnoldwf.model import Params
from bagnoldwf.studies.accuracy import recommend as R
from bagnoldwf.studies.accuracy import study as A

DATA = A.measured_dt_study()
STUDY = A.dt_study_at(DATA, 0.85)  #: above jamming: the smallest bias of the shipped states


def ar1(n, tau, rng, mean=1.0, amp=0.05):
    """AR(1) series of n samples, correlation time ~tau samples, stationary from the start."""
    a = math.exp(-1.0 / tau)
    x = np.empty(n)
    x[0] = rng.normal()
    eps = rng.normal(size=n) * math.sqrt(1 - a * a)
    for k in range(1, n):
        x[k] = a * x[k - 1] + eps[k]
    return mean + amp * x


def cols_from(p, sigma, strain_total):
    n = len(p)
    return {
        "strain": np.linspace(strain_total / n, strain_total, n),
        "pxx_el": p.copy(),
        "pyy_el": p.copy(),
        "pxy_el": -sigma,
    }


# --- error bars: the run's estimator ------------------------------------------------------------
def test_error_bars_are_the_runs_estimator():
    """The whole-run row of the length scan is what a run's summary (samples.summarize) reports
    from the same samples: the same window, the same estimator (not blocking)."""
    rng = np.random.default_rng(11)
    n = 8000
    c = cols_from(ar1(n, 10.0, rng), ar1(n, 10.0, rng, mean=0.2, amp=0.01), 8.0)
    c["step"] = np.arange(1, n + 1) * 10
    p = Params(N=64, phi=0.84, rate=1e-2, strain=8.0, dt=0.1, sample_strain=1e-3)
    summary = samples.summarize(c, p)
    rows = A.length_scan(c, 8.0, cpu=4.0, overhead=1.0)
    w = A.window(c, A.DISCARD, 1.0)
    for q in A.QUANTITIES:
        assert rows[-1][q] == summary[q] and rows[-1][f"{q}_err"] == summary[f"{q}_err"]
        assert rows[-1][f"{q}_err"] != pytest.approx(stats.blocking(w[q]).err, rel=0.01)
    samp = A.sampling_scan(c, 1e-3, cpu=4.0)
    assert samp[0]["tau_p"] == pytest.approx(summary["tau_p"])


def test_error_bar_is_honest_on_ar1():
    """Over 200 seeded AR(1) series the spread of the means matches the mean error bar (stats.py
    quotes err/true = 0.9-1.0); the error of the error bar predicts the spread of the error bars."""
    rng = np.random.default_rng(2)
    es = [A.error_bar(ar1(4000, 20.0, rng)) for _ in range(200)]
    means, errs = np.array([e["mean"] for e in es]), np.array([e["err"] for e in es])
    true = means.std(ddof=1)  # the standard error of 200 means has ~5 % uncertainty
    assert 0.8 * true <= errs.mean() <= 1.15 * true
    predicted = np.mean([e["err_rel_err"] for e in es])
    assert 0.5 * predicted <= errs.std() / errs.mean() <= 2.0 * predicted


def test_length_scan_falls_like_inverse_sqrt_on_stationary_data():
    rng = np.random.default_rng(7)
    n = 64000
    c = cols_from(ar1(n, 5.0, rng), ar1(n, 3.0, rng, mean=0.2, amp=0.01), 64.0)
    rows = A.length_scan(c, 64.0, cpu=10.0, overhead=1.0)
    assert [r["fraction"] for r in rows] == list(A.LENGTH_FRACTIONS)
    assert rows[0]["cpu_s"] == pytest.approx(1 + 9 / 16)
    fit = A.length_exponents(rows)
    for q in A.QUANTITIES:
        assert abs(fit[q]["exponent"] + 0.5) <= 3 * fit[q]["exponent_err"], fit[q]


def test_power_fit_recovers_exponent():
    x = np.array([1.0, 2, 4, 8, 16])
    a, sa = A.power_fit(x, 3.0 * x**-0.5, np.full(5, 0.05))
    assert a == pytest.approx(-0.5, abs=1e-12)
    assert sa == pytest.approx(0.05 / np.std(np.log(x)) / 5**0.5)


def test_discard_scan_sees_an_injected_transient():
    rng = np.random.default_rng(5)
    n = 40000
    p = ar1(n, 3.0, rng) + 0.5 * np.exp(-np.arange(n) / 1000.0)  # a transient over ~5 %
    rows = A.discard_scan(cols_from(p, ar1(n, 3.0, rng, 0.2, 0.01), 40.0), 10.0, 1.0)
    by = {r["discard"]: r for r in rows["rows"]}
    # the transient inflates the error of a window holding it (a trend looks like a long
    # correlation), so the first windows are judged on their bias: large at f = 0, resolved at
    # f = 0.05, gone at 0.2
    assert by[0.0]["p_bias"] > 10 * abs(by[0.2]["p_bias"])
    assert by[0.05]["p_significant"] and not by[0.2]["p_significant"]
    # the first 20 % against the rest: 0.5 x 1000/8000 = 6.25 % relative, within its error
    t = rows["first_20_vs_rest"]
    assert abs(t["p_bias"] - 0.0625) <= 2 * t["p_bias_err"] and t["p_bias_err"] < 0.05
    assert by[0.2]["cpu_s"] == pytest.approx(0.2 * 9.0)


# --- the dt-bias order --------------------------------------------------------------------------
def _dt_rows(c, k, err, rng, dts=A.DTS):
    """Relative biases against the smallest dt of a bias c dt^k, with Gaussian noise err."""
    ref = min(dts)
    return [
        {"dt": d, "p_bias": c * (d**k - ref**k) + err * rng.normal(), "p_bias_err": err}
        for d in dts
        if d != ref
    ]


@pytest.mark.parametrize("k_true", [1.0, 2.0])
def test_dt_order_fitted_from_resolved_biases(k_true):
    rng = np.random.default_rng(int(k_true))
    rows = _dt_rows(0.5, k_true, 2e-4, rng)
    f = A.dt_order_fit([r["dt"] for r in rows], [r["p_bias"] for r in rows],
                       [r["p_bias_err"] for r in rows], 0.025, prior_order=1.0)  # fmt: skip
    assert f["order_source"] == "fitted" and f["resolved"]
    assert abs(f["order"] - k_true) <= max(3 * f["order_err"], 0.02), f
    assert f["c"] == pytest.approx(0.5, rel=0.1)
    # the bound covers the true bias against dt -> 0 at every dt
    for d in A.DTS:
        assert 0.5 * d**k_true <= f["bounds"][d]


def test_dt_order_from_the_scheme_when_unresolved():
    """Pure noise (the issue's dt biases of 17 +- 31 %): no order can be fitted; the scheme's
    measured first order is used and the bias is reported unresolved."""
    rng = np.random.default_rng(4)
    rows = _dt_rows(0.0, 1.0, 0.2, rng)
    f = A.dt_order_fit([r["dt"] for r in rows], [r["p_bias"] for r in rows],
                       [r["p_bias_err"] for r in rows], 0.025, prior_order=STUDY["order"]["p"])  # fmt: skip
    assert f["order_source"] == "scheme" and f["order"] == STUDY["order"]["p"]
    assert not f["resolved"] and f["bounds"][0.1] > 0.05  # the resolution the noise allowed


def test_shipped_dt_study_is_first_order():
    """The scheme is first order (reference.step_lammps): the median order over the states, and
    p's order in every state, where its bias is large enough to measure."""
    for q, k in A.scheme_order(DATA).items():
        assert 0.9 < k < 1.1, q
    for st in DATA["states"]:
        assert 0.85 < st["order"]["p"] < 1.15, st["state"]
        for q in A.QUANTITIES:
            # interpolation reproduces the measured points, extrapolation follows the order
            r = st["rows"][2]
            assert A.study_bias(st, q, r["dt"]) == pytest.approx(abs(r[f"{q}_bias"]), rel=1e-9)
            small = min(x["dt"] for x in st["rows"])
            assert A.study_bias(st, q, small / 2) < A.study_bias(st, q, small)


def test_dt_bias_is_larger_below_jamming():
    """The reason the study is read at the nearest phi: the collisional state's bias at dt = 0.1
    is many times the jammed one's."""
    low, high = A.dt_study_at(DATA, 0.80), A.dt_study_at(DATA, 0.85)
    assert A.study_bias(low, "p", 0.1) > 10 * A.study_bias(high, "p", 0.1)
    # at phi = 0.80 even dt = 0.025 leaves ~1 %: a 2 % target cannot give the dt bias 1 %
    ch = R.choose_dt(_fit_from(0.0, 1.0, 0.25, np.random.default_rng(9)), list(A.DTS), 0.02, low)
    assert ch["dt"] == 0.025 and not ch["reached"]
    ch = R.choose_dt(_fit_from(0.0, 1.0, 0.25, np.random.default_rng(9)), list(A.DTS), 0.05, low)
    assert ch["dt"] == 0.05 and ch["reached"]  # 2.5 %: sigma's 1.9 % at 0.05, 4.1 % at 0.1


def test_dt_study_at_takes_the_larger_bracketing_bias():
    phis = sorted(s["state"]["phi"] for s in DATA["states"])
    assert A.dt_study_at(DATA, phis[0] - 0.1)["state"]["phi"] == phis[0]
    assert A.dt_study_at(DATA, phis[-1] + 0.1)["state"]["phi"] == phis[-1]
    mid = 0.5 * (phis[0] + phis[1])
    got = A.dt_study_at(DATA, mid)
    pair = [s for s in DATA["states"] if s["state"]["phi"] in phis[:2]]
    want = max(max(A.study_bias(s, q, 0.1) for q in A.QUANTITIES) for s in pair)
    assert max(A.study_bias(got, q, 0.1) for q in A.QUANTITIES) == want


# --- the recommendation -------------------------------------------------------------------------
def _fit_from(c, k, err, rng):
    rows = [{**r, "sigma_bias": r["p_bias"], "sigma_bias_err": r["p_bias_err"]}
            for r in _dt_rows(c, k, err, rng)]  # fmt: skip
    return A.dt_bias_fit([*rows, {"dt": 0.025}], 0.025, STUDY)


def test_unresolved_dt_bias_falls_back_on_the_study():
    fit = _fit_from(0.0, 1.0, 0.25, np.random.default_rng(9))
    for q in A.QUANTITIES:  # unresolved: the order is the scheme's, not a guess like dt^2
        assert not fit[q]["resolved"] and fit[q]["order_source"] == "scheme"
        assert fit[q]["order"] == STUDY["order"][q] == A.scheme_order(DATA)[q]
    ch = R.choose_dt(fit, list(A.DTS), 0.02, STUDY)
    # the study: sigma's bias 0.64 % at dt = 0.1 and 1.25 % at 0.2, against 0.5 x 2 % = 1 %
    assert ch["dt"] == 0.1 and ch["reached"]
    notes = R.dt_notes(ch, fit, STUDY, 0.02)
    assert any("unresolved" in n and "time-step study" in n for n in notes)


@pytest.mark.parametrize(("c", "expect"), [(0.04, 0.2), (0.09, 0.1), (0.15, 0.05)])
def test_resolved_dt_bias_decides(c, expect):
    """A first-order bias c dt measured to 1e-4: the largest dt with c dt + 2 sigma <= 1 %."""
    fit = _fit_from(c, 1.0, 1e-4, np.random.default_rng(3))
    assert fit["p"]["resolved"]
    assert R.choose_dt(fit, list(A.DTS), 0.02, STUDY)["dt"] == expect


def _size_rows(biases, errs, sizes=(256, 1024, 4096)):
    rows = []
    for n, b, e in zip(sizes, biases, errs, strict=True):
        r = {"N": n, "strain": 4096.0 / n, "p": 1.0, "p_err": 0.01, "sigma": 1.0, "sigma_err": 0.01}
        for q in A.QUANTITIES:
            r.update(A.bias_fields(q, b, e))
        rows.append(r)
    return rows


def test_unresolved_size_bias_keeps_the_requested_N():
    rows = _size_rows([0.05, 0.04, 0.0], [0.07, 0.06, 0.0])  # noise, like the issue's N runs
    cands, notes = R.size_candidates(rows, 0.02, N_base=1024)
    assert [r["N"] for r in cands] == [1024, 4096] and any("unresolved" in n for n in notes)
    cands, _ = R.size_candidates(rows, 0.02, N_base=256)
    assert [r["N"] for r in cands] == [256, 1024, 4096]


def test_resolved_size_bias_excludes_the_smaller_N():
    rows = _size_rows([0.10, 0.002, 0.0], [0.005, 0.002, 0.0])
    cands, notes = R.size_candidates(rows, 0.02, N_base=256)
    assert [r["N"] for r in cands] == [1024, 4096] and "N <= 256" in notes[-1]


def _study(dt_fit, size_rows, N=256):
    length = {q: {"exponent": -0.5, "exponent_err": 0.1, "consistent": True} for q in A.QUANTITIES}
    return {
        "N": N,
        "min_strain": 1.0,
        "dt": {"rows": [{"dt": d} for d in A.DTS], "fit": dt_fit, "ref_dt": 0.025},
        "size": {"rows": size_rows, "ref_N": max(r["N"] for r in size_rows)},
        "length": {"fit": length},
        "discard": {"rows": [{"discard": 0.2, "p_bound": 0.001, "sigma_bound": 0.001}]},
        "sampling": [{"tau_p": 0.01, "tau_sigma": 0.02}],
    }


def test_recommendation_on_the_issues_case_is_not_the_dearest():
    """The issue's numbers: dt biases of pure noise and an unresolved N = 256 against N = 1024.
    Before: dt = 0.025 and N = 1024. With the jammed state's study (bias 0.64 % at dt = 0.1) and
    the requested N = 256: dt = 0.1 and N = 256, at the cost the cost model predicts."""
    fit = _fit_from(0.0, 1.0, 0.25, np.random.default_rng(9))
    res = _study(fit, _size_rows([-0.06, 0.0], [0.07, 0.0], sizes=(256, 1024)))
    e = C.PairCost((256,), (7e6,), (0.5,), (0.05,))
    rec = R.recommend(res, 0.02, e, 1e-4, STUDY)
    assert rec["reached"] and rec["dt"] == 0.1 and rec["N"] == 256
    # strain for 0.7 x 2 % from a 1 % error at strain 16: 16 (1/1.4)^2
    assert rec["strain"] == pytest.approx(16 / 1.4**2)
    assert rec["steps"] == round(rec["strain"] / (1e-4 * 0.1))
    assert rec["predicted_seconds"] == pytest.approx(0.5 + 256 * rec["steps"] / 7e6)


# --- the budget ---------------------------------------------------------------------------------
def test_plan_fits_budget_and_drops_large_N():
    e = C.PairCost((256, 4096), (5e6, 5e6), (0.2, 1.0), (0.05, 0.05))
    pl = R.plan(0.84, 1e-3, 1024, 60.0, e, sizes=(256, 1024, 4096, 16384), min_strain=1.0)
    assert 16384 not in pl["N"] and 256 in pl["N"]
    cost = sum(e.overhead(n) + n * s / (1e-4 * e.throughput(n)) for n, s in pl["N"].items())
    assert cost == pytest.approx(0.40 * 60.0, rel=1e-6)
    assert len({round(n * s, 6) for n, s in pl["N"].items()}) == 1  # equal atom-strain
    per = sum(1024 / (1e-3 * d * e.throughput(1024)) for d in A.DTS)
    assert pl["dt"] * per + 4 * e.overhead(1024, False) == pytest.approx(0.25 * 60.0)


def test_rescaled_cost_model_predicts_the_measured_run():
    from bagnoldwf.studies.accuracy import drive as accuracy_run

    e = C.PairCost((256, 4096), (5e6, 2.5e6), (0.2, 1.0), (0.05, 0.05))
    row = {"cpu_s": e.overhead(1024) + 1024 * 40000 / 2e7, "steps": 40000}  # 2e7 atom-steps/s
    e2 = accuracy_run.rescaled(e, 1024, row, random_start=True)
    assert e2.throughput(1024) == pytest.approx(2e7)
    assert e2.overhead(1024) + 1024 * 40000 / e2.throughput(1024) == pytest.approx(row["cpu_s"])
    assert e2.throughput(256) / e2.throughput(4096) == pytest.approx(2.0)  # the shape is kept


@pytest.mark.parametrize(
    ("kw", "word"),
    [({"budget": 0.0}, "budget"), ({"target_err": 1.5}, "target_err"), ({"dts": [0.1]}, "dts"),
     ({"sizes": [255]}, "N"), ({"phi": 1.2}, "phi")],
)  # fmt: skip
def test_study_refuses_before_running(kw, word):
    from bagnoldwf.studies.accuracy import drive as accuracy_run

    args = {"phi": 0.8, "rate": 1e-4, "N": 256, "budget": 60.0, "target_err": 0.02}
    args.update(sizes=[256, 1024], dts=list(A.DTS))
    args.update(kw)
    with pytest.raises(ValueError, match=word):
        accuracy_run.check(**args)


def test_dt_fit_counts_the_shared_reference_run():
    """Every dt bias is measured against the same reference run, so its noise is common to all
    points. With no bias at all, a bias is called resolved about as often as 2 standard errors
    allow (4.6 %); a fit that took the points as independent would call it far more often."""
    rng = np.random.default_rng(12)
    dts, own, ref = np.array([0.2, 0.1, 0.05]), 0.01, 0.05
    e = np.full(3, math.hypot(own, ref))
    hits = {ref: 0, 0.0: 0}
    for _ in range(400):
        y = own * rng.normal(size=3) - ref * rng.normal()
        for r in hits:
            hits[r] += A.dt_order_fit(dts, y, e, 0.025, prior_order=1.0, ref_err=r)["resolved"]
    assert hits[ref] / 400 < 0.09 and hits[0.0] / 400 > 2 * hits[ref] / 400, hits


def test_transient_warning_has_its_stated_false_alarm_rate_on_flat_data():
    """Flat (stationary) series: the one test at the protocol's discard fires ~5 % of the time
    (its family-wise level), the rule it replaced (any late row, each at 2 sigma) far more."""
    rng = np.random.default_rng(11)
    fired_new = fired_old = 0
    trials = 200
    for _ in range(trials):
        n = 4000
        rows = A.discard_scan(cols_from(ar1(n, 3.0, rng), ar1(n, 3.0, rng, 0.2, 0.01), 40.0), 1, 0)
        res = {"discard": rows}
        fired_new += any("remains" in s for s in R._transient_notes(res, 1e-9))
        late = [r for r in rows["rows"] if r["discard"] >= A.DISCARD]
        fired_old += any(r[f"{q}_significant"] for r in late for q in A.QUANTITIES)
    # binomial: at 5 %, 200 trials give 10 +- 3; the old rule's correlated tests gave about twice
    assert fired_new <= 20 < fired_old, (fired_new, fired_old)


def test_transient_warning_fires_on_a_transient_left_after_the_discard():
    rng = np.random.default_rng(12)
    n = 4000
    p = ar1(n, 3.0, rng) + 0.05 * np.exp(-np.arange(n) / 1500.0)  # still decaying at 20 %
    rows = A.discard_scan(cols_from(p, ar1(n, 3.0, rng, 0.2, 0.01), 40.0), 1, 0)
    notes = R._transient_notes({"discard": rows}, 1e-9)
    assert len(notes) == 1 and "remains" in notes[0]
