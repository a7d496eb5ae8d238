"""The single-state-point runner with real LAMMPS on tiny systems."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import bagnoldwf
from bagnoldwf import deck, errors, samples, store
from bagnoldwf.model import Params

SMALL = dict(N=64, phi=0.85, rate=1e-2, sample_strain=0.002, seed=3)


@pytest.fixture(scope="module")
def run64(tmp_path_factory):
    out = tmp_path_factory.mktemp("run64")
    res = bagnoldwf.run(Params(**SMALL, strain=2.0))  # one leg, no checkpoints: as `deck` renders
    res.path = store.write_result(out / f"{res.params.name}.h5", res)
    return res


def test_shear_gives_positive_stress_and_summary(run64):
    s = run64.summary
    assert s["sigma"] > 5 * s["sigma_err"] > 0
    assert s["p"] > 0 and s["mu"] == pytest.approx(s["sigma"] / s["p"])
    assert s["B_p"] == pytest.approx(s["p"] / 1e-4)
    for k in (
        "p",
        "p_err",
        "sigma",
        "sigma_err",
        "mu",
        "mu_err",
        "B_p",
        "B_p_err",
        "N",
        "phi",
        "rate",
        "strain",
    ):
        assert k in s and np.isfinite(s[k])
    # the samples cover the whole run, one per sample_strain, none at the setup step
    ser = run64.series
    assert ser.strain.iloc[0] == pytest.approx(0.002) and ser.strain.iloc[-1] == pytest.approx(2.0)
    assert len(ser) == 1000


def test_hdf5_round_trip(run64):
    path = run64.path
    assert path.name == f"{run64.params.name}.h5" and not Path(str(path) + ".tmp").exists()
    assert store.read_params(path) == run64.params
    ser = store.read_series(path)
    for c in samples.REQUIRED:
        np.testing.assert_array_equal(ser[c], run64.series[c].to_numpy())
    fin = store.read_final(path)
    np.testing.assert_array_equal(fin.pos, run64.final.pos)
    np.testing.assert_array_equal(fin.vel, run64.final.vel)
    assert fin.xy == run64.final.xy and fin.strain == pytest.approx(2.0)
    attrs = store.read_attrs(path)
    assert attrs["lammps_version"] and attrs["package_version"] == bagnoldwf.__version__
    assert attrs["deck_sha256"] == deck.Deck(run64.deck, "", "", ()).sha256
    assert store.read_deck(path) == run64.deck
    back = store.read_summary(path)  # NaN (xi where C_x has no minimum) reads back as NaN
    assert back.keys() == run64.summary.keys()
    for k, v in back.items():
        assert v == run64.summary[k] or (np.isnan(v) and np.isnan(run64.summary[k])), k
    # positions wrapped into the tilted box
    L, xy = fin.Lx, fin.xy
    assert np.all((fin.pos[:, 1] >= 0) & (fin.pos[:, 1] < L))
    s = fin.pos[:, 0] - fin.pos[:, 1] * xy / L
    assert np.all((s >= -1e-12) & (s < L + 1e-12))


def test_split_at_a_flip_continues_the_unsplit_run():
    p = Params(**{**SMALL, "sample_strain": 0.001}, strain=1.2)  # a sample every step
    full = bagnoldwf.run(p)
    n1 = deck.render(p).segments[0]  # the unsplit run starts a new segment (a flip) here
    a = bagnoldwf.run(p.replace(strain=n1 * p.rate * p.dt))
    c = bagnoldwf.run(p.replace(strain=p.strain - n1 * p.rate * p.dt), a.final)
    f = full.series.set_index("step")
    cs = c.series.assign(step=c.series.step + n1).set_index("step")
    common = f.index.intersection(cs.index)
    assert len(common) == len(cs)
    np.testing.assert_allclose(cs.strain, f.loc[common, "strain"], rtol=1e-12)
    # same operations in the same order; only round-off of the data-file round trip and atom order
    scale = np.abs(f.pxy_el).mean()
    assert np.abs(cs.pxy_el - f.loc[common, "pxy_el"]).max() / scale < 1e-9
    assert np.abs(c.final.pos - full.final.pos).max() < 1e-9


def test_split_anywhere_is_a_small_one_off_perturbation():
    """A new run's first force uses full-step velocities and the current tilt: one half-kick off."""
    p = Params(**SMALL, strain=0.8)
    full = bagnoldwf.run(p)
    a = bagnoldwf.run(p.replace(strain=0.3))
    c = bagnoldwf.run(p.replace(strain=0.5), a.final)
    n = round(0.3 / (p.rate * p.dt))
    f = full.series.set_index("step")
    cs = c.series.assign(step=c.series.step + n).set_index("step")
    first = cs.index[:5]
    dev = np.abs(cs.loc[first, "pxy_el"] - f.loc[first, "pxy_el"])
    # a perturbation that exists, but far below the stress fluctuations the run averages over
    assert 0 < dev.max() < 0.05 * f.pxy_el.std()


def test_plain_lmp_deck_gives_the_same_series(tmp_path, run64):
    """`bagnoldwf deck` run under the plain lmp executable == the API run, number for number."""
    argv = [
        "deck",
        "--N",
        "64",
        "--phi",
        "0.85",
        "--rate",
        "1e-2",
        "--strain",
        "2.0",
        "--sample-strain",
        "0.002",
        "--seed",
        "3",
    ]
    text = subprocess.run(
        [sys.executable, "-m", "bagnoldwf.cli", *argv], capture_output=True, text=True, check=True
    ).stdout
    (tmp_path / "deck.lmp").write_text(text)
    lmp = Path(sys.executable).parent / "lmp"
    subprocess.run(
        [str(lmp), "-in", "deck.lmp", "-log", "none", "-screen", "none"], cwd=tmp_path, check=True
    )
    ser = samples.parse((tmp_path / "samples.txt").read_text())
    for c in samples.REQUIRED:
        np.testing.assert_array_equal(ser[c], run64.series[c].to_numpy())
    assert text == run64.deck.replace(
        str(Path(run64.deck.split("samples_file index ")[1].split()[0])), "samples.txt"
    ).replace(run64.deck.split("final_data index ")[1].split()[0], "final.data")


def test_blow_up_is_reported_not_recorded(tmp_path):
    # dt at the pair stability limit in a dense random packing: the fastest modes are unstable
    p = Params(N=64, phi=0.95, rate=1e-3, strain=1.0, dt=0.73, sample_strain=0.001)
    with pytest.raises(errors.RunFailed) as e:
        bagnoldwf.run(p, out=tmp_path)
    assert e.value.check in ("non-finite", "kinetic-energy", "overlap", "lost-atoms")
    assert list(tmp_path.rglob("*.h5")) == [] and list(tmp_path.rglob("*.tmp")) == []
    assert (tmp_path / "failed" / f"{p.name}.json").is_file()  # the failure, with its reason


def test_start_state_must_match(run64):
    with pytest.raises(ValueError, match="N="):
        bagnoldwf.run(Params(**{**SMALL, "N": 128}, strain=0.1), run64.final)


def test_same_seed_same_numbers():
    p = Params(**SMALL, strain=0.5)
    a, b = bagnoldwf.run(p), bagnoldwf.run(p)
    assert a.summary == b.summary
    c = bagnoldwf.run(p.replace(seed=4))
    assert c.summary["p"] != a.summary["p"]


def test_two_mpi_ranks_run_the_same_deck(tmp_path):
    p = Params(N=256, phi=0.85, rate=1e-2, strain=0.3, sample_strain=0.003, seed=3)
    one = bagnoldwf.run(p)
    two = bagnoldwf.run(p, ranks=2, out=tmp_path)
    assert two.meta["ranks"] == 2 and store.read_attrs(two.path)["ranks"] == 2
    # a different summation order: the same trajectory to round-off growth over this short run
    np.testing.assert_allclose(two.columns["pxy_el"][:20], one.columns["pxy_el"][:20], rtol=1e-6)
    assert np.isfinite(two.summary["sigma"])
    # the velocity correlations need the embedded engine's callback: absent, and the data say why
    # (one rank: its 300 steps are shorter than correlation.MIN_STEPS, so it has none either, for
    # that reason)
    assert "no sample" in one.summary["xi_reason"]
    assert two.correlation is None and store.read_correlation(two.path) is None
    assert "several ranks" in two.summary["xi_reason"] and np.isnan(two.summary["xi"])


class _StartInterrupted:
    """A thread whose start() is interrupted by a signal after the OS thread was created but
    before Thread.start returned (so is_alive() would still say False): the LAMMPS run goes on."""

    def start(self):
        raise KeyboardInterrupt

    def is_alive(self):
        return False


def test_a_run_interrupted_while_its_thread_starts_keeps_its_folder(tmp_path, monkeypatch):
    """runner._in_folder: the working directory goes back to the caller's only when no thread
    was launched or the LAMMPS thread said it is done, never on the word of is_alive(), which a
    signal during join() or start() makes False while LAMMPS runs on; a signalled run then
    wrote its next checkpoint into the caller's folder (ckpt.1.restart in the repository root
    after the random-order suite)."""
    import threading

    from bagnoldwf.engine.runner import _in_folder

    wd, home = tmp_path / "work", tmp_path / "home"
    wd.mkdir(), home.mkdir()
    monkeypatch.chdir(home)
    with pytest.raises(KeyboardInterrupt), _in_folder(wd, threading.Event()) as launch:
        launch(_StartInterrupted())
    assert Path.cwd() == wd.resolve()  # the run may be going on: its folder stays
    monkeypatch.chdir(home)
    done = threading.Event()
    with pytest.raises(KeyboardInterrupt), _in_folder(wd, done) as launch:
        done.set()  # LAMMPS returned: the folder is the caller's again
        launch(_StartInterrupted())
    assert Path.cwd() == home.resolve()
    with pytest.raises(KeyboardInterrupt), _in_folder(wd, threading.Event()):
        raise KeyboardInterrupt  # before any launch
    assert Path.cwd() == home.resolve()
