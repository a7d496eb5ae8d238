"""LAMMPS and the numpy reference side by side (bagnoldwf crosscheck) on a small sheared packing."""

import json

import numpy as np
import pytest

from bagnoldwf import cli
from bagnoldwf.studies import crosscheck as C

# Float64 round-off: the forces of one step agree to ~ulp(L) k_e / d^2 over the largest force (a few
# 1e-14 here); 1e-12 leaves a margin of ~30.
REL = 1e-12
# 100 steps of dt = 0.1: differences start at ~1e-14 d_s and grow at most as exp(0.2 t) measured
# (0.06 / tau_e at Q = 1): 1e-12 d_s is a bound with a margin of ~10 over t = 10.
POS = 1e-12
SMALL = dict(N=64, phi=0.85, rate=1e-2, steps=100, seed=3, tilt=0.495, every=5)


@pytest.fixture(scope="module")
def small():
    return C.crosscheck(**SMALL)


def test_first_step_forces_and_stress_agree(small):
    r = small
    assert r.force_rel_err < REL and r.stress_rel_err < REL
    # the configuration tests what it claims: contacts across the sheared boundary, a flip early
    assert r.n_boundary_contacts >= 2 and r.n_contacts > r.N
    assert r.flips >= 1 and r.segments[0] < r.steps // 2


def test_trajectories_agree_to_round_off_growth(small):
    r = small
    assert r.passed, r.failures
    assert r.max_pos_diff < POS and r.max_vel_diff < POS
    assert r.max_stress_rel_diff < 1e-10
    # step by step, across the flip (where both sides re-initialise), not just at the end
    steps = [s for s, _ in r.pos_diff_series]
    assert steps[0] == 1 and steps[-1] == r.steps and len(steps) == 21
    assert len(r.stress_diff_series) == r.steps
    assert all(v < POS for _, v in r.pos_diff_series)


@pytest.mark.parametrize(
    "wrong, what",
    [(dict(k_d=1.001), "force"), (dict(xy_offset=1e-6), "stress")],
)
def test_a_wrong_reference_fails(wrong, what):
    """0.1 % too much damping, or a tilt off by 1e-6 d_s, is seen at once: the check is not vacuous."""
    cfg, p = C.prepare(**SMALL)
    r = C.compare(cfg, p, C.lammps_side(p, cfg, SMALL["every"]), SMALL["every"], **wrong)
    assert not r.passed
    assert r.force_rel_err > 1e-6
    if what == "stress":  # the damping does not enter p_el; a wrong tilt does
        assert r.stress_rel_err > 1e-8
    assert r.max_pos_diff > 1e3 * POS


def _cli(argv, capsys):
    rc = cli.main(["crosscheck", *argv])
    return rc, capsys.readouterr()


def test_cli_json(capsys):
    rc, out = _cli(
        ["--N", "64", "--rate", "1e-2", "--steps", "50", "--tilt", "0.495", "--json"], capsys
    )
    assert rc == 0
    d = json.loads(out.out)
    for k in ("force_rel_err", "stress_rel_err", "steps", "max_pos_diff", "pos_diff_series"):
        assert k in d
    assert d["steps"] == 50 and d["passed"] is True and "lyapunov" in d
    assert d["force_rel_err"] < REL and np.isfinite(d["max_pos_diff"])


def test_cli_table_and_exit_code_on_failure(capsys, monkeypatch):
    argv = ["--N", "64", "--rate", "1e-2", "--steps", "20", "--every", "2"]
    rc, out = _cli(argv, capsys)
    assert rc == 0 and "PASS" in out.out and "Lyapunov" in out.out
    monkeypatch.setattr(C, "FORCE_TOL", 0.0)  # no round-off allowed: must fail, exit 1
    rc, out = _cli(argv, capsys)
    assert rc == 1 and "FAIL" in out.out and "force_rel_err" in out.err


def test_parse_stress_keeps_the_running_step_at_a_flip():
    text = (
        "# step strain pxx_el pyy_el pxy_el U_el ncontact KE xy\n"
        "0 0 1 1 1 0 0 0 0\n"
        "1 0.1 2 3 -0.5 0 0 0 4.9\n"
        "1 0.1 2 3 -0.6 0 0 0 -5.1\n"  # the setup row of the next run, after the flip
        "2 0.2 2 3 -0.7 0 0 0 -5.0\n"
    )
    s = C.parse_stress(text)
    assert sorted(s) == [1, 2]
    np.testing.assert_array_equal(s[1], [[2, -0.5], [-0.5, 3]])


def test_bad_arguments():
    with pytest.raises(ValueError, match="steps"):
        C.crosscheck(N=64, steps=5)
    with pytest.raises(ValueError, match="tilt"):
        C.start_state(64, 0.85, 1e-2, tilt=0.7)


def test_crosscheck_from_a_run_end_state(tmp_path):
    import bagnoldwf
    from bagnoldwf.model import Params
    from bagnoldwf.store import read_final

    r = bagnoldwf.run(
        Params(N=64, phi=0.86, rate=1e-2, strain=0.5, sample_strain=0.005), out=tmp_path
    )
    res = C.crosscheck(rate=1e-2, steps=40, every=5, start=read_final(r.path))
    assert res.passed and res.force_rel_err < 1e-12 and res.stress_rel_err < 1e-12
