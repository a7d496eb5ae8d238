"""Inputs a new user tried (issue 30): each refused by name before anything is written, or
honoured; each test fails without its fix."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import math
import sys
from pathlib import Path

import pytest

import bagnoldwf
from bagnoldwf import cli, deck, scene
from bagnoldwf.campaign import costmodel as C
from bagnoldwf.campaign import plan as P
from bagnoldwf.campaign import protocol
from bagnoldwf.campaign.plan import PlanError
from bagnoldwf.model import RUN_STEPS_MAX, ParameterError, Params, pair_oscillator_dt_limit
from bagnoldwf.options import RunOptions
from bagnoldwf.studies import calibration

ROOT = Path(__file__).resolve().parents[1]
TINY = "--N 64 --phi 0.84 --rate 1e-2 --strain 0.3 --sample-strain 0.002".split()


def test_a_run_beyond_lammps_step_limit_runs_in_legs():
    """rate 1e-9 at strain 3: 3e10 steps, each `run` of the deck below LAMMPS' 32-bit limit."""
    p = Params(N=64, phi=0.84, rate=1e-9, strain=3.0, sample_strain=0.01)
    d = deck.render(p)
    assert sum(d.segments) == p.nsteps > RUN_STEPS_MAX
    assert max(d.segments) <= RUN_STEPS_MAX
    runs = [int(ln.split()[1]) for ln in d.runs.splitlines() if ln.startswith("run ")]
    assert sum(runs) == p.nsteps and max(runs) <= RUN_STEPS_MAX


def test_legs_keep_the_samples(tmp_path, monkeypatch):
    """The same run cut into legs of 37 steps: the same samples at the same steps. Each leg is
    a run boundary, as a flip or a checkpoint is: LAMMPS' setup evaluates the damping forces
    with the full-step velocities there, a perturbation of ~1e-4 of the stress that the chaotic
    flow then carries (so the values agree closely, not bit for bit)."""
    p = Params(N=64, phi=0.84, rate=1e-2, strain=0.12, sample_strain=0.001, seed=2)
    whole = bagnoldwf.run(p, pair="harmonic")
    monkeypatch.setattr(deck, "RUN_STEPS_MAX", 37)
    cut = bagnoldwf.run(p, pair="harmonic")
    assert cut.deck.count("\nrun ") > whole.deck.count("\nrun ") + 2
    assert list(cut.columns["step"]) == list(whole.columns["step"])
    for c in ("pxx_el", "pxy_el"):
        assert cut.columns[c] == pytest.approx(whole.columns[c], rel=2e-3, abs=1e-9)


def test_a_sampling_interval_beyond_lammps_integers_is_refused_by_name():
    with pytest.raises(ParameterError, match="sample_strain") as e:
        Params(N=64, phi=0.84, rate=1e-12, strain=0.1)
    assert "32-bit" in str(e.value)


def test_the_stability_limit_is_computed_once_per_pair_type():
    pair_oscillator_dt_limit.cache_clear()
    for k in range(200):
        Params(N=64, phi=0.84, rate=1e-3 * (1 + k / 1000))
    info = pair_oscillator_dt_limit.cache_info()
    assert info.misses == 1 and info.hits >= 199


def test_a_plan_builds_each_state_point_once(tmp_path, monkeypatch):
    pl = P.from_dict({"campaign": {"out": str(tmp_path / "s"), "N": 64},
                      "grid": {"phi": [0.83, 0.84], "rates": [1e-2, 1e-3]},
                      "strain": {"1e-2": 0.5, "1e-3": 0.5}})  # fmt: skip
    built = []
    monkeypatch.setattr(P, "Params", lambda **kw: built.append(kw) or Params(**kw))
    for _ in range(3):
        assert len([s for ch in pl.chains() for s in ch]) == 4
    assert len(built) == 0  # from_dict built them already, and the plan keeps them


def test_a_plan_beyond_the_stated_size_is_refused_before_any_point_is_built(tmp_path):
    d = {"campaign": {"out": str(tmp_path / "s"), "N": 64, "seeds": list(range(1, 11))},
         "grid": {"phi": {"start": 0.80, "stop": 0.86, "num": 10000}, "rates": [1e-3, 1e-4]},
         "strain": {"rule": "paper"}}  # fmt: skip
    with pytest.raises(PlanError, match=f"at most {P.MAX_RUNS} runs"):
        P.from_dict(d)


def test_closed_loop_pretend_says_what_it_cannot_price(tmp_path, capsys):
    argv = ["sweep", "--phi", "0.84", "--rates", "1e-2", "--strain", "0.3", "--N", "64",
            "--out", str(tmp_path / "s"), "--pretend", "--closed-loop", "--rate-floor", "1e-3"]  # fmt: skip
    assert cli.main(argv) == 0
    assert "no step can be priced before its first fit" in capsys.readouterr().out
    assert not (tmp_path / "s").exists()


def test_a_one_point_store_is_a_campaign_store(tmp_path, capsys):
    out = tmp_path / "pt"
    assert cli.main(["run", *TINY, "--out", str(out), "--no-progress"]) == 0
    assert cli.main(["status", str(out), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert [r["state"] for r in rows] == ["done"] and rows[0]["phi"] == 0.84
    pl = P.from_record(json.loads((out / "campaign.json").read_text()))
    p = Params(N=64, phi=0.84, rate=1e-2, strain=0.3, sample_strain=0.002)
    assert [s.params.name for ch in pl.chains() for s in ch] == [p.name]


def test_a_refused_run_leaves_no_folder(tmp_path):
    out = tmp_path / "X"
    argv = ["run", "--N", "64", "--phi", "0.84", "--rate", "1e-2", "--strain", "0.01"]
    assert cli.main([*argv, "--out", str(out)]) == 2
    assert not out.exists()
    with pytest.raises(ParameterError):
        protocol.run_point(out, Params(N=64, phi=0.84, rate=1e-2, strain=0.01), None)
    assert not out.exists()


def test_scenes_says_which_decks_run_each_dissipation(capsys):
    assert cli.main(["scenes"]) == 0
    text = capsys.readouterr().out
    assert "(CDt, RD: stock deck)" not in text and "the plugin and the stock deck" in text
    for d in ("CDt", "RD"):  # what the text says is what the deck does
        p = Params(N=64, phi=0.84, rate=1e-2, strain=0.5, dissipation=d)
        files = deck.Files(plugin_lib="/x.so")
        assert deck.render(p, RunOptions(pair="auto"), files=files).pair == "plugin"
    assert "plugin" in scene.EFFECTS["dissipation"]


def _mutations():
    spec = importlib.util.spec_from_file_location("mutations", ROOT / "benchmarks" / "mutations.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["mutations"] = mod
    spec.loader.exec_module(mod)
    return mod


def test_a_mutation_that_no_longer_applies_fails_the_check(tmp_path):
    m = _mutations()
    (tmp_path / "bagnoldwf").mkdir()
    (tmp_path / "bagnoldwf" / "deck.py").write_text("nothing to mutate\n")
    stale = m.Mutation("stale", "bagnoldwf/deck.py", "velocity", "", ("tests/x.py",), "why")
    gone = dataclasses.replace(stale, path="bagnoldwf/gone.py")
    assert m.check(stale, tmp_path, tmp_path, 1.0)[0] == "NOT APPLICABLE"
    assert m.check(gone, tmp_path, tmp_path, 1.0)[0] == "NOT APPLICABLE"
    for mu in m.MUTATIONS:  # every shipped mutation applies to the code as it is
        assert (ROOT / mu.path).read_text().count(mu.old) == 1, mu.name


def _pair(measured: str, loaded: bool) -> C.PairCost:
    mpi = C.MpiScaling((1024,), (1.8,), 1e-5, 1e-8, 0.3, load=f"load {measured}", measured=measured,
                       loaded=loaded)  # fmt: skip
    return C.PairCost((1024,), (3e7,), (0.5,), (0.05,), measured=measured, mpi=mpi)


def test_a_speedup_measured_under_load_does_not_replace_a_quieter_one(monkeypatch):
    quiet, loaded = _pair("quiet", False), _pair("busy", True)
    kept, note = calibration.keep_quieter(loaded, quiet)
    assert kept.mpi == quiet.mpi and kept.N == loaded.N and "under load" in note
    assert calibration.keep_quieter(quiet, loaded) == (quiet, None)
    assert calibration.keep_quieter(loaded, None) == (loaded, None)
    monkeypatch.setattr(calibration.os, "getloadavg", lambda: (2.9, 2.0, 1.5))
    monkeypatch.setattr(calibration.os, "cpu_count", lambda: 2)
    assert calibration.busy(2)
    monkeypatch.setattr(calibration.os, "getloadavg", lambda: (0.1, 0.1, 0.1))
    assert not calibration.busy(2)
    # 40 s of its own 2 ranks just now add 1.0 to the load average of an idle 2-core machine:
    # that is the measurement's own load, not another process's; 0.9 beyond it would be. A
    # 1-rank run that ended a minute ago adds exp(-1) - exp(-2) of a process.
    monkeypatch.setattr(calibration.os, "getloadavg", lambda: (1.1, 0.5, 0.2))
    own = calibration.own_load(100.0, [(60.0, 100.0, 2)])
    assert own == pytest.approx(2 * (1 - math.exp(-40 / 60))) and calibration.busy(2)
    assert not calibration.busy(2, own=own)
    monkeypatch.setattr(calibration.os, "getloadavg", lambda: (2.0, 0.5, 0.2))
    assert calibration.busy(2, own=own)
    runs = [(0.0, 30.0, 1), (30.0, 70.0, 2)]
    assert calibration.own_load(130.0, runs) == pytest.approx(
        math.exp(-100 / 60) - math.exp(-130 / 60) + 2 * (math.exp(-1) - math.exp(-100 / 60))
    )
    # a loaded scaling keeps an earlier quiet one only of the same build
    other = C.PairCost(**{**quiet.__dict__, "build": "another"})
    assert calibration.keep_quieter(loaded, other) == (loaded, None)
    assert "UNDER LOAD" in C.describe_scaling(loaded.mpi)
    assert C.MpiScaling.from_dict(loaded.mpi.as_dict()).loaded


def test_calibration_refuses_bad_sizes_and_atom_steps_before_measuring():
    for sizes, steps, name in (([], 2e7, "sizes"), ([7], 2e7, "N"), ([256], 0, "atom_steps"),
                               ([256], float("inf"), "atom_steps")):  # fmt: skip
        with pytest.raises(ParameterError, match=name):
            calibration.check(sizes, steps)


def test_summaries_name_the_coefficient_of_the_models_rheology(capsys):
    from bagnoldwf.cli.run import _print_summary

    s = {"p": 2e-4, "p_err": 1e-5, "sigma": 8e-5, "sigma_err": 4e-6, "mu": 0.4, "mu_err": 0.01,
         "B_p": 2.0, "B_p_err": 0.1, "B_sigma": 0.8, "B_sigma_err": 0.04, "z": 3.9, "z_err": 0.01,
         "strain_start": 0.0, "strain_end": 1.0, "n_samples": 400, "errors_converged": True}  # fmt: skip
    meta = {"atom_steps_per_second": 1e7, "wall_seconds": 1.0}
    base = Params(N=64, phi=0.84, rate=1e-2, strain=1.0)
    _print_summary(s, base, None, meta, False)
    assert "B_p = p/rate^2" in capsys.readouterr().out
    _print_summary(s, base.replace(dissipation="RD"), None, meta, False)
    out = capsys.readouterr().out
    assert "eta_p = p/rate   0.02 +- 0.001" in out and "B_p" not in out
    pres = {**s, "phi": 0.83, "phi_err": 0.001, "phi_start": 0.84, "pressure_target": 2e-3,
            "p_yy": 2.1e-3, "p_yy_err": 1e-4}  # fmt: skip
    _print_summary(pres, base.replace(ensemble="pressure", pressure=2e-3), None, meta, False)
    out = capsys.readouterr().out
    assert "phi (measured)   0.83" in out and "p_yy" in out and "target 0.002" in out


def test_help_speaks_to_users(capsys):
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    text = " ".join(capsys.readouterr().out.split())  # as wrapped to any terminal width
    assert "_main_" not in text and "one state point (run)" in text


def test_every_option_of_both_clis_has_a_sentence_of_help():
    import argparse

    from bagnold_analysis import cli as acli

    missing = []
    for name, ap in (("bagnoldwf", cli.build_parser()), ("bagnold-analysis", acli._parser())):
        sub = next(a for a in ap._actions if isinstance(a, argparse._SubParsersAction))
        for cmd, p in sub.choices.items():
            missing += [f"{name} {cmd} {a.option_strings[0] if a.option_strings else a.dest}"
                        for a in p._actions if not a.help]  # fmt: skip
    assert not missing, missing
