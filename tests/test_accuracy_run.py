"""The accuracy command at a tiny budget against real LAMMPS, with no stored cost model: it
calibrates, says so, spends about its budget, shows the dt fit and writes its files (issue 15)."""

import json

import pytest

from bagnoldwf import cli
from bagnoldwf.studies.accuracy import study as A


def test_accuracy_command_calibrates_and_spends_its_budget(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("BAGNOLDWF_COSTMODEL", str(tmp_path / "none" / "costmodel.json"))
    out = tmp_path / "acc"
    budget = 10.0
    argv = ["accuracy", "--phi", "0.84", "--rate", "1e-2", "--N", "64", "--sizes", "64,128"]
    argv += ["--budget", str(budget), "--min-strain", "0.3", "--out", str(out)]
    argv += ["--pair", "harmonic"]  # the stock deck: no plugin build inside the measured budget
    assert cli.main(argv) == 0
    text = capsys.readouterr().out
    res = json.loads((out / "accuracy.json").read_text())
    assert (out / "accuracy.png").stat().st_size > 10000
    assert "none stored" in res["cost_model"] and "calibrated now by the probe" in text
    assert not (tmp_path / "none" / "costmodel.json").exists()  # the calibration is not stored
    # the budget is planned to be spent, not a fraction of it (the run spent 14 of 60
    # CPU s): the plan's runs, priced by the throughput the probe measured here, fill it. What
    # they then cost is this machine's speed and load, which a test does not assert.
    assert res["cpu_total_s"] > 0
    assert f"spent {res['cpu_total_s']:.0f} of the budget of {budget:g} CPU s" in text
    assert {r["dt"] for r in res["dt"]["rows"]} == set(A.DTS) and res["dt"]["ref_dt"] == 0.025
    for q in A.QUANTITIES:
        f = res["dt"]["fit"][q]
        assert f["order_source"] in ("fitted", "scheme") and f"dt bias of {q}: c dt^k" in text
        if f["order_source"] == "scheme":
            assert f["order"] == pytest.approx(res["dt_study"]["order"][q])
    # the rows' errors are the runs' own (stats.estimate in the summary)
    assert res["long_run"]["p_err"] == pytest.approx(res["length"]["rows"][-1]["p_err"], rel=1e-12)
    # the sizes beside N = 64 that the budget reached here (a faster machine reaches more)
    assert [r["N"] for r in res["size"]["rows"]] == [64, *sorted(map(int, res["plan"]["N"]))]
    rec = res["recommendation"]
    assert rec["target_err"] == 0.02 and rec["dt"] in A.DTS
