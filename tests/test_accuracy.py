"""The accuracy study: its analysis functions on seeded synthetic series with known answers, the
budget planner, and the command at a tiny budget against real LAMMPS (issue 7, items 1, 2, 4)."""

import json
import math

import numpy as np
import pytest

from bagnoldwf import accuracy as A
from bagnoldwf import cli
from bagnoldwf import costmodel as C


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


def test_power_fit_recovers_exponent():
    x = np.array([1.0, 2, 4, 8, 16])
    a, sa = A.power_fit(x, 3.0 * x**-0.5, np.full(5, 0.05))
    assert a == pytest.approx(-0.5, abs=1e-12) and sa == pytest.approx(
        0.05 / np.std(np.log(x)) / 5**0.5
    )


def test_length_scan_falls_like_inverse_sqrt_on_stationary_data():
    rng = np.random.default_rng(7)
    n = 64000
    c = cols_from(ar1(n, 5.0, rng), ar1(n, 3.0, rng, mean=0.2, amp=0.01), 64.0)
    rows = A.length_scan(c, 64.0, cpu=10.0, overhead=1.0)
    assert [r["fraction"] for r in rows] == list(A.LENGTH_FRACTIONS)
    assert rows[-1]["cpu_s"] == pytest.approx(10.0) and rows[0]["cpu_s"] == pytest.approx(
        1 + 9 / 16
    )
    fit = A.length_exponents(rows)
    for q in ("p", "sigma"):
        assert abs(fit[q]["exponent"] + 0.5) <= 3 * fit[q]["exponent_err"], fit[q]
        assert fit[q]["consistent"]


def test_sampling_scan_tau_and_error():
    rng = np.random.default_rng(3)
    n = 32000
    c = cols_from(ar1(n, 20.0, rng), ar1(n, 20.0, rng, mean=0.2, amp=0.01), 32.0)
    rows = A.sampling_scan(c, 1e-3, cpu=5.0)
    # AR(1) with a = exp(-1/20): tau_int = (1 + a)/(2 (1 - a)) = 20.0 samples = 0.02 strain
    assert rows[0]["tau_p"] == pytest.approx(0.02, rel=0.3)
    # subsampling below tau loses (almost) nothing: equal within the errors of the error bars
    tol = 3 * math.hypot(rows[2]["p_rel_err_err"], rows[0]["p_rel_err_err"])
    assert abs(rows[2]["p_rel_err"] - rows[0]["p_rel_err"]) <= tol


def test_discard_scan_sees_an_injected_transient():
    rng = np.random.default_rng(5)
    n = 40000
    t = np.arange(n)
    p = ar1(n, 3.0, rng) + 0.5 * np.exp(-t / 1000.0)  # a transient over the first ~5 %
    rows = A.discard_scan(cols_from(p, ar1(n, 3.0, rng, 0.2, 0.01), 40.0), 10.0, 1.0)
    by = {r["discard"]: r for r in rows["rows"]}
    # the transient also inflates the blocking error of the window holding it (no plateau), so
    # the check is on the bias and its bound: large without a discard, gone at 20 %
    assert by[0.0]["p_bias"] > 10 * abs(by[0.2]["p_bias"])
    assert by[0.0]["p_bound"] > by[0.2]["p_bound"] and not by[0.2]["p_significant"]
    assert rows["first_20_vs_rest"]["p_significant"]
    assert by[0.2]["cpu_s"] == pytest.approx(0.2 * 9.0)


def test_relative_bias_and_dt_squared_fit():
    rows = [
        {"dt": d, "p": 1 + 0.4 * d * d, "p_err": 1e-4, "sigma": 0.2, "sigma_err": 1e-3}
        for d in A.DTS
    ]
    A.relative_bias(rows, rows[-1])
    assert rows[0]["p_significant"] and not rows[0]["sigma_significant"]
    fit = A.dt_squared_fit(rows, 0.025)
    assert fit["p"]["c"] == pytest.approx(0.4 / (1 + 0.4 * 0.025**2), rel=1e-9)


def test_plan_fits_budget_and_drops_large_N():
    e = C.PairCost((256, 4096), (5e6, 5e6), (0.2, 1.0), (0.05, 0.05))
    pl = A.plan(0.84, 1e-3, 1024, 60.0, e, sizes=(256, 1024, 4096, 16384), min_strain=1.0)
    assert 16384 not in pl["N"] and 256 in pl["N"]
    cost = sum(e.overhead(n) + n * s / (1e-4 * e.throughput(n)) for n, s in pl["N"].items())
    assert cost == pytest.approx(0.40 * 60.0, rel=1e-6)
    # atom-strain equal across N
    assert len({round(n * s, 6) for n, s in pl["N"].items()}) == 1


def test_accuracy_command_tiny_budget(tmp_path, monkeypatch, capsys):
    # a fixed cost model, so that the plan (strains, which N) does not depend on this machine
    cm = tmp_path / "cm.json"
    monkeypatch.setenv("BAGNOLDWF_COSTMODEL", str(cm))
    e = C.PairCost((64, 256), (4e6, 4e6), (0.1, 0.1), (0.03, 0.03))
    C.save(C.CostModel({"harmonic": e, "plugin": e}, 0.3))
    out = tmp_path / "acc"
    argv = ["accuracy", "--phi", "0.84", "--rate", "1e-2", "--N", "128", "--sizes", "64,128,256"]
    argv += ["--budget", "6", "--min-strain", "0.3", "--out", str(out), "--json"]
    assert cli.main(argv) == 0
    res = json.loads(capsys.readouterr().out)
    assert (out / "accuracy.png").stat().st_size > 10000
    assert json.loads((out / "accuracy.json").read_text())["phi"] == 0.84
    assert {r["dt"] for r in res["dt"]["rows"]} == set(A.DTS) and res["dt"]["ref_dt"] == 0.025
    sizes = [r["N"] for r in res["size"]["rows"]]
    assert 128 in sizes and len(sizes) >= 2 and res["size"]["ref_N"] == max(sizes)
    assert res["pair_used"] in ("harmonic", "plugin")
    for key in ("length", "sampling", "discard", "recommendation"):
        assert res[key]
    rows = res["length"]["rows"]
    assert len(rows) >= 4 and rows[-1]["strain"] > rows[0]["strain"]
    for q in ("p", "sigma"):
        f = res["length"]["fit"][q]
        # tolerance: 3 standard errors of the fitted exponent, which come from the uncertainty
        # of each blocking error (1/sqrt(2 (n_blocks - 1))), widened by the Birge ratio
        assert abs(f["exponent"] + 0.5) <= 3 * f["exponent_err"] + 0.05, f
    rec = res["recommendation"]
    assert rec["target_err"] == 0.02 and ("N" in rec or not rec["reached"])
    assert res["cpu_total_s"] < 4 * 6  # the budget is roughly respected (plus fixed overheads)
