"""The velocity correlations accumulated in a real LAMMPS run (engine/correlate.py) against the
numpy reference integrator on the same start, and what the accumulation leaves alone."""

import numpy as np
import pytest

from bagnoldwf import correlation as K
from bagnoldwf import deck, store
from bagnoldwf import reference as R
from bagnoldwf.engine import correlate, runner
from bagnoldwf.model import Params
from bagnoldwf.options import RunOptions
from bagnoldwf.studies import crosscheck as C

#: the trajectories agree to ~1e-12 d_s over these 600 steps (tests/test_crosscheck.py): a curve
#: of sums over ~N^2/bins pairs agrees to ~1e-11 of its scale, unless a disk sits within 1e-12
#: of a bin edge (probability ~1e-10 here); 1e-8 of the curve's largest value leaves a margin
REL = 1e-8
CASE = dict(N=128, phi=0.85, rate=1e-2, steps=600, seed=3, tilt=0.45, every=100)


@pytest.fixture(scope="module")
def both():
    with pytest.MonkeyPatch.context() as mp:  # a sample per 100 steps: 5 in a 600-step run
        mp.setattr(K, "MIN_STEPS", 100)
        return _both()


def _both():
    cfg, p = C.prepare(**CASE)
    res = runner.run(p, cfg, pair="harmonic", correlation="on")
    flip_first, segs = deck.segments(cfg.xy, cfg.Lx, cfg.Ly, p.rate, p.dt, p.nsteps)
    ref = C.run_reference(cfg, p, segs, flip_first)
    pl, why = correlate.plan(p, RunOptions(pair="harmonic"), cfg.Lx, cfg.Ly)
    assert why == "" and pl.every == 100
    acc = K.Accumulator(pl.block)
    for step in range(pl.first, p.nsteps + 1, pl.every):
        s = ref[step]
        box = (cfg.Lx, cfg.Ly, s["xy_used"], 0.0, 0.0)  # the tilt the step's positions live in
        acc.add(step, K.sample(s["pos"], s["vel"], box, p.rate, pl.nbins))
    acc.flush()
    return res, K.reduce(np.array(acc.rows), pl.nbins, cfg.Lx, cfg.Ly), cfg, p


def test_lammps_and_the_reference_give_the_same_curves(both):
    res, ref, _cfg, _p = both
    rec = res.correlation
    assert rec["attrs"]["n_samples"] == ref.n_samples == 5  # steps 200, 300, ..., 600
    assert np.array_equal(rec["x"], ref.x) and np.array_equal(rec["y"], ref.y)
    for c in K.CURVES:
        scale = np.abs(ref.mean[c]).max()
        assert scale > 0
        assert np.abs(rec[c] - ref.mean[c]).max() < REL * scale, c


def test_run_boundaries_on_sampled_steps_add_no_sample(both, tmp_path, monkeypatch):
    """Checkpoints every 200 steps: the runs of the deck start on sampled steps, where fix
    external's setup calls back again (with full-step velocities); those calls are no samples.
    (The run itself is another trajectory: a run boundary recomputes the damping from v(n).)"""
    _res, _ref, cfg, p = both
    monkeypatch.setattr(K, "MIN_STEPS", 100)
    wd = tmp_path / "w"
    ck = runner.run(p, cfg, pair="harmonic", correlation="on", workdir=wd, checkpoint_strain=0.2)
    assert wd.joinpath("ckpt.log").read_text().count("checkpoint") == 2  # at steps 200, 400
    assert ck.correlation["attrs"]["n_samples"] == 5  # 200, 300, ..., 600: none twice
    rows = K.parse_rows(wd.joinpath("correlation.txt").read_text())
    assert rows[:, 0].tolist() == rows[:, 1].tolist() == [200, 300, 400, 500, 600]


def test_the_accumulation_leaves_the_trajectory_alone(both, monkeypatch):
    res, _ref, cfg, p = both
    monkeypatch.setattr(K, "MIN_STEPS", 100)
    off = runner.run(p, cfg, pair="harmonic", correlation="off")
    assert off.correlation is None and "correlation = off" in off.summary["xi_reason"]
    for col in ("pxy_el", "pxx_el", "KE"):
        assert np.array_equal(off.columns[col], res.columns[col])
    assert np.array_equal(off.final.pos, res.final.pos)
    assert np.array_equal(off.final.vel, res.final.vel)


def test_the_run_file_keeps_the_curves_and_the_summary_xi(both, tmp_path):
    res, _ref, _cfg, _p = both
    path = store.write_result(tmp_path / "run.h5", res)
    assert store.verify(path)
    back = store.read_correlation(path)
    for name in K.RECORD_ARRAYS:
        assert np.array_equal(back[name], res.correlation[name])
    assert back["attrs"] == res.correlation["attrs"]
    summ = store.read_summary(path)
    assert set(K.TABLE_COLUMNS) <= set(summ)
    assert (summ["xi_reason"] == "") == np.isfinite(summ["xi"])


def test_which_runs_accumulate_and_why_the_others_do_not():
    p = Params(N=256, rate=1e-3)
    on = correlate.plan(p, RunOptions(), 19.0, 19.0)
    assert on[0] is not None and on[1] == ""
    why = {
        "off": correlate.plan(p, RunOptions(correlation="off"), 19.0, 19.0)[1],
        "ranks": correlate.plan(p, RunOptions(ranks=2, correlation="on"), 19.0, 19.0)[1],
        "newtonian": correlate.plan(Params(N=256, dissipation="RD"), RunOptions(), 19.0, 19.0)[1],
    }
    assert (
        "off" in why["off"] and "several ranks" in why["ranks"] and "Newtonian" in why["newtonian"]
    )
    short = correlate.plan(Params(N=256, rate=1e-3, strain=0.4), RunOptions(), 19.0, 19.0)
    assert short[0] is None and "no sample in the steady window" in short[1]
    # "on" takes a Newtonian scene too
    assert correlate.plan(
        Params(N=256, dissipation="RD"), RunOptions(correlation="on"), 19.0, 19.0
    )[0]


def test_a_resumed_run_keeps_its_rows_through_the_checkpoint(tmp_path):
    wf = store.WorkFolder(tmp_path)
    rows = np.array([[100, 200, 2, 1.0], [300, 400, 2, 2.0], [500, 600, 2, 3.0]])
    wf.correlation.write_text("".join(K.format_row(r) for r in rows))
    wf.cut_correlation(450)
    assert np.array_equal(K.parse_rows(wf.correlation.read_text()), rows[:2])


def test_a_reference_state_bins_as_its_images():
    """A disk and its image r + b (velocity + rate Ly) fall in one bin with one u."""
    rng = np.random.default_rng(0)
    box = R.Box(10.0, 10.0, 3.0)
    pos = rng.random((200, 2)) * 10
    vel = rng.normal(size=(200, 2))
    nb = K.grid(10.0, 10.0)
    a = K.sample(pos, vel, (10.0, 10.0, box.xy, 0.0, 0.0), 0.1, nb)
    b = K.sample(
        pos + [box.xy, box.Ly], vel + [0.1 * box.Ly, 0], (10.0, 10.0, box.xy, 0, 0), 0.1, nb
    )
    for k in a:
        np.testing.assert_allclose(a[k], b[k], rtol=1e-12, atol=1e-12)


def test_the_table_gains_xi_at_its_end_and_old_rows_say_why(both, tmp_path):
    """Shipped run files (before the correlations) read as before: alone, the table's columns are
    unchanged; beside a run with xi, they get NaN and the reason, the new columns last."""
    import shutil
    from pathlib import Path

    from bagnoldwf.campaign import table

    old = sorted((Path(__file__).parents[1] / "data/vot2016-n1024/store/runs").glob("*.h5"))[:2]
    (tmp_path / "runs").mkdir()
    for f in old:
        shutil.copy(f, tmp_path / "runs" / f.name)
    before = table.table(tmp_path)
    assert not set(K.TABLE_COLUMNS) & set(before.columns)
    res, *_ = both
    res.path = store.write_result(tmp_path / "runs" / f"{res.params.name}.h5", res)
    after = table.table(tmp_path)
    assert list(after.columns) == [*before.columns, *K.TABLE_COLUMNS]
    new = after[after["N"] == res.params.N].iloc[0]
    olds = after[after["N"] != res.params.N]
    assert (olds["xi_reason"] == K.NOT_RECORDED).all() and olds["xi"].isna().all()
    assert new["xi"] == res.summary["xi"] or (np.isnan(new["xi"]) and new["xi_reason"])


def test_a_failed_sample_drops_the_curve_and_says_why(monkeypatch):
    """An exception in the callback cannot cross LAMMPS: the run goes on, its curve is absent."""
    monkeypatch.setattr(K, "MIN_STEPS", 100)

    def broken(*a, **k):
        raise FloatingPointError("a test's broken sample")

    monkeypatch.setattr(K, "sample", broken)
    cfg, p = C.prepare(**CASE)
    res = runner.run(p, cfg, pair="harmonic", correlation="on")
    assert res.correlation is None and np.isnan(res.summary["xi"])
    assert "FloatingPointError: a test's broken sample" in res.summary["xi_reason"]
    assert np.isfinite(res.summary["p"])
