"""How a run takes over the velocities of an end state sheared at another rate (runner.start_scale).

A chain continues each rate from the end state of the next larger one. With
``start_velocities="scaled"`` (the default) the velocities enter multiplied by rate / r0, the
Bagnold scaling of every velocity; with "kept" unchanged. The slow test shows why: in a dilute
flow, where only collisions shed the excess kinetic energy, kept velocities bias B_p = p/rate^2
for strains of several units.
"""

import numpy as np
import pytest

import bagnoldwf
from bagnoldwf import store
from bagnoldwf.configuration import read_data
from bagnoldwf.engine import runner
from bagnoldwf.model import M_SMALL, ParameterError, Params
from bagnoldwf.options import RunOptions


def test_scale_is_the_rate_ratio_only_for_a_start_sheared_at_another_rate(tmp_path):
    p0 = Params(N=64, phi=0.82, rate=1e-2, strain=0.5, seed=3, sample_strain=0.005)
    first = bagnoldwf.run(p0, out=tmp_path)
    start = store.read_final(first.path)
    assert start.rate == pytest.approx(1e-2)
    p1 = p0.replace(rate=2.5e-3)
    assert runner.start_scale(start, p1, RunOptions()) == pytest.approx(0.25)
    assert runner.start_scale(start, p1, RunOptions(start_velocities="kept")) == 1.0
    assert runner.start_scale(start, p0, RunOptions()) == 1.0
    assert runner.start_scale(None, p1, RunOptions()) == 1.0
    # a configuration of unknown rate (a data file of one's own) is taken as it is
    unknown = store.read_final(first.path).__class__(**{**start.__dict__, "rate": None})
    assert runner.start_scale(unknown, p1, RunOptions()) == 1.0
    with pytest.raises(ParameterError, match="start_velocities"):
        RunOptions(start_velocities="halved")
    # a run file whose rate attribute is not a plain positive number gives a start of unknown
    # rate (taken as it is), never an error or a value pasted anywhere
    import h5py

    with h5py.File(first.path, "a") as h:
        h.attrs["param_rate"] = "1e-2\nshell touch /tmp/x"
    assert store.read_final(first.path).rate is None


def test_scaled_and_kept_runs_start_from_the_scaled_and_the_stored_velocities(tmp_path):
    p0 = Params(N=64, phi=0.82, rate=1e-2, strain=0.5, seed=3, sample_strain=0.005)
    start = store.read_final(bagnoldwf.run(p0, out=tmp_path / "a").path)
    p1 = p0.replace(rate=2.5e-3, strain=0.1, sample_strain=0.002)
    for mode in ("scaled", "kept"):
        wd = tmp_path / f"work-{mode}"
        res = runner.run(p1, start, start_velocities=mode, workdir=wd)
        assert res.meta["start_sha256"] == start.sha256()  # the chain's link: the stored state
        scale = 0.25 if mode == "scaled" else 1.0
        assert res.meta["start_velocity_scale"] == pytest.approx(scale)
        # the data file LAMMPS read: the stored velocities times the scale
        read = read_data((wd / "start.data").read_text(), {1: M_SMALL, 2: p1.m_big})
        order = np.argsort(read.ids)
        np.testing.assert_allclose(read.vel[order], scale * start.vel, rtol=1e-12, atol=0)
        np.testing.assert_array_equal(read.pos[order], start.pos)


@pytest.mark.slow
def test_scaled_start_gives_the_rate_independent_bagnold_coefficient_of_a_dilute_flow(tmp_path):
    """phi = 0.78, N = 1024: B_p at 1e-4 from the end state at 1e-3 agrees with B_p at 1e-3
    (a rate-independent Bagnold coefficient) when scaled; kept, the 100x kinetic energy of the
    larger rate biases it high over the whole run (strain 4)."""
    base = Params(N=1024, phi=0.78, rate=1e-3, strain=4.0, seed=1, sample_strain=4e-3)
    hi = bagnoldwf.run(base, out=tmp_path / "hi")
    b_hi = hi.summary["p"] / base.rate**2
    e_hi = hi.summary["p_err"] / base.rate**2
    start = store.read_final(hi.path)
    p = base.replace(rate=1e-4)
    out = {}
    for mode in ("scaled", "kept"):
        s = bagnoldwf.run(p, start, start_velocities=mode, out=tmp_path / mode).summary
        out[mode] = (s["p"] / p.rate**2, s["p_err"] / p.rate**2)
    b, e = out["scaled"]
    assert abs(b - b_hi) < 3 * np.hypot(e, e_hi), (out, b_hi, e_hi)
    # kept, the run never reaches the steady state (its own error bar, from a drifting series, is
    # meaningless): measured 101 against 30, more than three times the Bagnold coefficient
    bk, _ = out["kept"]
    assert bk > 2 * b_hi, (out, b_hi, e_hi)
