"""pair_style bagnold (the compiled plugin): Eqs. (2), (3), (8) in a running step, the same forces
and stress series as the stock formulation, the fallback without a compiler, the build cache."""

from __future__ import annotations

import os
import shutil
from contextlib import contextmanager

import numpy as np
import pytest
from analytic import forces

import bagnoldwf
from bagnoldwf import deck, store
from bagnoldwf.configuration import write_data
from bagnoldwf.engine import plugin, runner
from bagnoldwf.model import Params
from bagnoldwf.options import DEFAULT_OUTPUTS, RunOptions

REL = 1e-12  # float64 round-off on sums of a few O(1) terms (as in test_lammps_forces)
#: Stress series of the two paths over SERIES_STEPS steps from the same state: the two sum each
#: disk's pair forces in different orders, so they differ by ~1e-16 at the first step, and the
#: chaotic dynamics of the dense packing amplifies that by about a decade per 300 steps. Measured
#: (max relative difference of pxy_el so far, N=64, phi=0.84, rate=1e-2): 2e-15 after 100 steps,
#: 1e-14 after 300, 4e-13 after 900, 5e-11 after 1900, 4e-8 after 2900; N=256 grows alike. 200
#: steps (20 tau_e, a strain of 0.2, 200 samples) stay near 1e-14, so 1e-11 leaves a margin of
#: ~1000 for other compilers/CPUs, while a real difference in the model (a wrong stiffness,
#: damping or virial term) shows at 1e-3 or more from the first sample.
SERIES_STEPS, SERIES_REL = 200, 1e-11


@pytest.fixture(scope="module")
def lib():
    try:
        return plugin.library_path()
    except plugin.PluginUnavailable as e:
        pytest.skip(f"plugin unavailable here: {e}")


@contextmanager
def engine(p: Params, cfg, wd, pair: str):
    """An embedded LAMMPS after the deck's setup, with the given contact-force block."""
    from lammps import lammps

    (wd / "start.data").write_text(write_data(cfg))
    start = deck.DataStart(str(wd / "start.data"), cfg.Lx, cfg.Ly, cfg.xy, cfg.strain)
    files = deck.Files(
        samples=str(wd / "samples.txt"),
        final=str(wd / "final.data"),
        plugin_lib=runner.plugin_library(pair),
    )
    d = deck.render(p, RunOptions(pair=pair), start, files)
    lmp = lammps(cmdargs=["-log", str(wd / "log.lammps"), "-screen", "none", "-nocite"])
    try:
        lmp.commands_string(d.setup)
        yield lmp
    finally:
        lmp.close()


def pair_sums(pos, vel, diam, Lx, Ly, xy, rate, alpha, k_d=1.0):
    """Brute force over images: elastic energy (Eq. 1) and dissipative virial sum f_dis (x) r."""
    n, U, W = len(pos), 0.0, np.zeros((2, 2))
    for i in range(n):
        for j in range(n):
            for ny in (-1, 0, 1):
                for nx in (-2, -1, 0, 1, 2):
                    if i == j and nx == 0 and ny == 0:
                        continue
                    rij = pos[i] - pos[j] - [nx * Lx + ny * xy, ny * Ly]
                    r, dij = np.hypot(*rij), 0.5 * (diam[i] + diam[j])
                    if r >= dij:
                        continue
                    rhat = rij / r
                    dv = vel[i] - vel[j] - [ny * rate * Ly, 0.0]
                    U += 0.5 * (1 - r / dij) ** alpha / alpha
                    W += 0.5 * np.outer(-k_d * np.dot(dv, rhat) * rhat, rij)
    return U, W


def running_state(lmp, p: Params, rate: float):
    """Positions, half-step velocities and the tilt that the last step's forces used."""
    s = runner.snapshot(lmp)
    Lx, Ly, xy, xlo, ylo = s["box"]
    vhalf = s["v"] - s["f"] * p.dt / (2 * s["rmass"][:, None])  # damping sees v(n+1/2)
    return s, (s["x"] - [xlo, ylo], vhalf, 2 * s["radius"], Lx, Ly, xy - rate * Ly * p.dt)


@pytest.mark.parametrize("alpha,rate", [(2.0, 1e-2), (2.0, 1e-4), (2.5, 1e-2)])
def test_running_step_forces_and_stress(tmp_path, boundary_config, lib, alpha, rate):
    cfg = boundary_config
    p = Params(N=cfg.N, phi=0.5, rate=rate, strain=1.0, dt=0.1, sample_strain=0.01, alpha=alpha)
    with engine(p, cfg, tmp_path, "plugin") as lmp:
        lmp.command("run 3")  # a running step (never run 0: no Lees-Edwards velocity offset there)
        pel = np.array(lmp.numpy.extract_compute("pel", 0, 1))
        uel = lmp.numpy.extract_compute("uel", 0, 0)
        wdis = np.array(lmp.numpy.extract_compute("uel", 0, 1))
        ncontact = lmp.extract_variable("ncontact")  # compute contact/atom of the sample block
        s, state = running_state(lmp, p, rate)
    fel, fdis, P = forces(*state, rate, alpha=alpha)
    ftot = fel + fdis
    assert np.abs(fdis).max() > 1e-3 * np.abs(fel).max()  # the damping is really tested
    assert np.abs(ftot - s["f"]).max() / np.abs(ftot).max() < REL
    Plmp = np.array([[pel[0], pel[3]], [pel[3], pel[1]]])
    assert np.abs(P - Plmp).max() / np.abs(P).max() < REL  # Eq. (8): the elastic virial only
    U, W = pair_sums(*state, rate, alpha)
    assert uel == pytest.approx(U, rel=REL)
    Wlmp = np.array([[wdis[0], wdis[3]], [wdis[3], wdis[1]]])
    assert np.abs(W - Wlmp).max() / np.abs(W).max() < REL  # the dissipative virial, apart
    assert wdis[2] == wdis[4] == wdis[5] == 0.0
    assert wdis[6] == ncontact >= 4  # contacts counted in the same pass (c_uel[7])


def test_total_virial_is_elastic_plus_dissipative(tmp_path, boundary_config, lib):
    """F.r of the total force is elastic + dissipative virial; the pair's virial is the first."""
    cfg = boundary_config
    p = Params(N=cfg.N, phi=0.5, rate=1e-2, strain=1.0, dt=0.1, sample_strain=0.01)
    with engine(p, cfg, tmp_path, "plugin") as lmp:
        lmp.command("run 1")
        pel = lmp.numpy.extract_compute("pel", 0, 1)[3]
        wdis = lmp.numpy.extract_compute("uel", 0, 1)[3]
        s, state = running_state(lmp, p, 1e-2)
    fel, fdis, P = forces(*state, 1e-2)
    assert abs(wdis) > 1e-3 * abs(pel * state[3] * state[4])
    assert pel == pytest.approx(P[0, 1], rel=REL)


@pytest.fixture(scope="module")
def dense_config():
    """A sheared dense state (N=64, phi=0.84) from a short stock run: many contacts per disk."""
    p = Params(N=64, phi=0.84, rate=1e-2, strain=0.5, sample_strain=0.01, seed=3)
    return runner.run(p, pair="harmonic").final


@pytest.mark.parametrize("which", ["boundary", "dense"])
def test_same_forces_as_stock(tmp_path, boundary_config, dense_config, lib, which):
    cfg = boundary_config if which == "boundary" else dense_config
    phi = 0.5 if which == "boundary" else 0.84
    p = Params(N=cfg.N, phi=phi, rate=1e-2, strain=1.0, dt=0.1, sample_strain=0.01)
    out = {}
    for pair in ("harmonic", "plugin"):
        (tmp_path / pair).mkdir()
        with engine(p, cfg, tmp_path / pair, pair) as lmp:
            lmp.command("run 1")
            out[pair] = (
                runner.snapshot(lmp)["f"],
                np.array(lmp.numpy.extract_compute("pel", 0, 1)),
            )
    (fa, pa), (fb, pb) = out["harmonic"], out["plugin"]
    assert np.abs(fa - fb).max() / np.abs(fa).max() < REL
    assert np.abs(pa[[0, 1, 3]] - pb[[0, 1, 3]]).max() / np.abs(pa).max() < REL


def test_same_stress_series(dense_config, lib):
    cfg = dense_config
    rate = 1e-2
    p = Params(N=cfg.N, phi=0.84, rate=rate, strain=SERIES_STEPS * rate * 0.1, sample_strain=1e-3)
    outputs = ("contacts", "kinetic")
    a = runner.run(p, cfg, pair="harmonic", outputs=outputs).columns
    b = runner.run(p, cfg, pair="plugin", outputs=outputs).columns
    assert len(a["step"]) == len(b["step"]) == SERIES_STEPS // p.sample_every
    # not the lab frame's KE: it depends on when a disk past the sheared boundary is wrapped
    # (with its Lees-Edwards velocity shift), i.e. on the list build steps, which the plugin
    # deck's trigger (fix bagnold/nve rebuild affine) sets apart from LAMMPS' check; the kinetic
    # pressure, relative to the affine flow at the disk's position, does not
    for c in ("pxx_el", "pyy_el", "pxy_el", "U_el", "pxx_kin", "pyy_kin", "pxy_kin"):
        scale = np.abs(a[c]).max()
        assert np.abs(a[c] - b[c]).max() / scale < SERIES_REL, c
    assert np.array_equal(a["ncontact"], b["ncontact"])


# --- the tuned path against the previous one --------------------------------------------------


@pytest.mark.parametrize("kernel", ["blocked", "scalar", "packed"])
@pytest.mark.parametrize("alpha,rate", [(2.0, 1e-2), (2.5, 1e-2)])
def test_tuned_kernel_forces_on_a_plain_step(tmp_path, boundary_config, lib, alpha, rate, kernel):
    """The forces of a step that tallies nothing (each kernel on its plain-step path, not the
    code that tallying steps run) against Eqs. (2), (3) from numpy."""
    cfg = boundary_config
    p = Params(N=cfg.N, phi=0.5, rate=rate, strain=1.0, dt=0.1, sample_strain=0.01, alpha=alpha)
    with engine(p, cfg, tmp_path, "plugin") as lmp:
        lmp.command(f"pair_style bagnold {alpha} {p.k_d} kernel {kernel}")  # keeps the coeffs
        for fix in ("sample", "watch_nan", "watch_ke", "watch_overlap"):
            lmp.command(f"unfix {fix}")
        lmp.command("thermo_style custom step")  # nothing on the last step needs a tally
        lmp.command("run 3")
        assert lmp.extract_global("ntimestep") == 3
        s, state = running_state(lmp, p, rate)
    fel, fdis, _ = forces(*state, rate, alpha=alpha)
    ftot = fel + fdis
    assert np.abs(ftot - s["f"]).max() / np.abs(ftot).max() < REL


@pytest.mark.parametrize("alpha", [2.0, 2.5])
def test_packed_kernel_follows_changed_constants(tmp_path, boundary_config, lib, alpha):
    """The packed kernel's compact list holds each pair's constants from its last list build;
    constants changed between two builds (pair_coeff, then `run 2 pre no`: no init, no build)
    are taken at once all the same, bit for bit as the reference kernel's loop takes them
    (kernel scalar reads the tables themselves). Step 4 is a plain step (the last step of a run
    tallies for thermo): its forces show in the positions and velocities after step 5."""
    cfg = boundary_config
    rate = 1e-2
    p = Params(N=cfg.N, phi=0.5, rate=rate, strain=1.0, dt=0.1, sample_strain=0.01, alpha=alpha)
    out = {}
    for kernel in ("auto", "scalar"):
        wd = tmp_path / kernel
        wd.mkdir()
        with engine(p, cfg, wd, "plugin") as lmp:
            lmp.command(f"pair_style bagnold {alpha} {p.k_d} kernel {kernel}")  # keeps the coeffs
            for fix in ("sample", "watch_nan", "watch_ke", "watch_overlap"):
                lmp.command(f"unfix {fix}")
            lmp.command("thermo_style custom step")  # no tally: the plain-step kernels
            lmp.command("run 3")
            for (i, j), t in p.pair_table().items():  # every K_IJ doubled
                lmp.command(f"pair_coeff {i} {j} {t['d']!r} {2.0 / t['d'] ** alpha!r}")
            lmp.command("run 2 pre no")
            builds = lmp.extract_fix("integrate", 0, 0)  # the builds fix bagnold/nve asked for
            out[kernel] = runner.snapshot(lmp), builds
    (sa, ba), (sb, bb) = out["auto"], out["scalar"]
    assert ba == bb == 0
    for k in ("x", "v", "f"):
        assert np.array_equal(sa[k], sb[k]), k
    assert np.abs(sa["f"]).max() > 0.1  # contacts are there


@pytest.mark.parametrize("kernel", ["blocked", "packed", "auto"])
@pytest.mark.parametrize("alpha", [2.0, 2.5])
def test_tuned_path_is_the_previous_path_bit_for_bit(tmp_path, dense_config, lib, alpha, kernel):
    """pair bagnold + fix bagnold/nve give the trajectory of pair bagnold/ref + fix nve, to the
    last bit: the same expressions in the same order (samples, positions, velocities)."""
    cfg = dense_config
    p = Params(N=cfg.N, phi=0.84, rate=1e-2, strain=0.3, sample_strain=1e-2, alpha=alpha)
    (tmp_path / "start.data").write_text(write_data(cfg))
    start = deck.DataStart(str(tmp_path / "start.data"), cfg.Lx, cfg.Ly, cfg.xy, cfg.strain)
    (xa, va, sa), (xb, vb, sb) = _tuned_and_previous(tmp_path, lib, p, start, kernel)
    assert p.nsteps == 300 and len(sa.splitlines()) > 10
    assert np.array_equal(xa, xb) and np.array_equal(va, vb) and sa == sb


@pytest.mark.parametrize("kernel", ["packed", "scalar"])
def test_folded_kick_and_written_records_change_no_bit(
    tmp_path, dense_config, lib, monkeypatch, kernel
):
    """fix bagnold/nve (1) leaves a step's final kick to the next step's first loop where nothing
    reads v in between and (2) writes pair bagnold's packed records of the local atoms in its
    position update: the same positions, velocities, samples, and the velocities read by thermo
    output (ke every 7 steps) and by an end_of_step fix (fix print every 13 steps) as with each
    kick in its own loop and the pair packing every atom (BAGNOLDWF_NO_FOLD=1,
    BAGNOLDWF_NO_RECORDS=1); most kicks fold, and the packed kernel takes the records on most
    steps (the others build the list). Then a run cut short by the timer after a folded step
    (its post_run does the kick left over) ends in the same state."""
    from lammps import lammps

    cfg = dense_config
    p = Params(N=cfg.N, phi=0.84, rate=1e-2, strain=0.3, sample_strain=1e-2)
    (tmp_path / "start.data").write_text(write_data(cfg))
    start = deck.DataStart(str(tmp_path / "start.data"), cfg.Lx, cfg.Ly, cfg.xy, cfg.strain)
    out, cut = {}, {}
    for on in ("1", "0"):
        monkeypatch.setenv("BAGNOLDWF_NO_FOLD", "0" if on == "1" else "1")
        monkeypatch.setenv("BAGNOLDWF_NO_RECORDS", "0" if on == "1" else "1")
        text = _plugin_deck(tmp_path, lib, p, start, f"on{on}")
        old = "pair_style      bagnold ${alpha} ${k_d}\n"
        text = text.replace(old, old[:-1] + f" kernel {kernel}\n")
        reads = tmp_path / f"reads{on}.txt"
        i = text.index("\nrun ") + 1  # before the first run: the readers of v between steps
        extra = (
            "variable v2 atom vx*vx+vy*vy\ncompute kv all reduce sum v_v2\n"
            f'fix readv all print 13 "$(c_kv:%.17g)" file {reads} screen no\n'
            "thermo 7\nthermo_style custom step ke\nthermo_modify format float %.17g\n"
        )
        lmp = lammps(cmdargs=["-log", str(tmp_path / f"log{on}"), "-screen", "none", "-nocite"])
        try:
            lmp.commands_string(text[:i] + extra + text[i:])
            snap = runner.snapshot(lmp)
            counts = [lmp.extract_fix("integrate", 0, 1, k) for k in (0, 1)]
            out[on] = (snap["x"], snap["v"], (tmp_path / f"on{on}.txt").read_text(),
                       reads.read_text(), counts)  # fmt: skip
            # the timer stops the next run after its 11th step (step 311: no thermo, print or
            # sample there, so its kick was left to a step that never comes)
            lmp.commands_string("timer timeout 0.000001 every 11\nrun 100\ntimer timeout off")
            assert lmp.get_thermo("step") == p.nsteps + 11
            cut[on] = runner.snapshot(lmp), lmp.extract_fix("integrate", 0, 1, 0) - counts[0]
        finally:
            lmp.close()
        log = (tmp_path / f"log{on}").read_text().splitlines()
        out[on] += ([ln for ln in log if ln.split()[:1] and ln.split()[0].isdigit()],)
    (xa, va, sa, ra, na, la), (xb, vb, sb, rb, nb, lb) = out["1"], out["0"]
    assert np.array_equal(xa, xb) and np.array_equal(va, vb) and sa == sb
    assert ra == rb and len(ra.splitlines()) >= p.nsteps // 13
    assert la == lb and len(la) >= p.nsteps // 7
    assert nb == [0, 0] and na[0] > p.nsteps // 2, (na, nb)
    if kernel == "packed":  # the scalar kernel has no records to take
        assert na[1] > p.nsteps // 2
    else:
        assert na[1] == 0
    (ca, fa), (cb, fb) = cut["1"], cut["0"]
    steps = range(p.nsteps + 1, p.nsteps + 12)  # thermo (7), print (13), samples (10) read v
    assert fa == sum(1 for k in steps if k % 7 and k % 13 and k % 10) and fb == 0
    assert np.array_equal(ca["x"], cb["x"]) and np.array_equal(ca["v"], cb["v"])


def test_no_records_under_another_fix_that_moves_atoms(tmp_path, dense_config, lib, monkeypatch):
    """A fix that may move atoms after fix bagnold/nve's update (here fix recenter, another
    initial_integrate) turns the written records off: the pair packs every atom, and the run is
    the one without records."""
    from lammps import lammps

    cfg = dense_config
    p = Params(N=cfg.N, phi=0.84, rate=1e-2, strain=0.1, sample_strain=1e-2)
    (tmp_path / "start.data").write_text(write_data(cfg))
    start = deck.DataStart(str(tmp_path / "start.data"), cfg.Lx, cfg.Ly, cfg.xy, cfg.strain)
    out = {}
    for on in ("1", "0"):
        monkeypatch.setenv("BAGNOLDWF_NO_RECORDS", "0" if on == "1" else "1")
        text = _plugin_deck(tmp_path, lib, p, start, f"mv{on}")
        i = text.index("\nrun ") + 1
        lmp = lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
        try:
            lmp.commands_string(text[:i] + "fix rc all recenter INIT INIT NULL\n" + text[i:])
            snap = runner.snapshot(lmp)
            out[on] = snap["x"], snap["v"], lmp.extract_fix("integrate", 0, 1, 1)
        finally:
            lmp.close()
    (xa, va, na), (xb, vb, nb) = out["1"], out["0"]
    assert na == nb == 0
    assert np.array_equal(xa, xb) and np.array_equal(va, vb)


def test_tuned_path_relaxes_a_random_start_as_the_previous_path(tmp_path, lib):
    """A random start's FIRE relaxation tallies the energy at every force evaluation: the packed
    kernel's tallying variant there, and on the sampling steps after it, gives the previous
    path's end state and samples to the last bit."""
    p = Params(N=64, phi=0.84, rate=1e-2, strain=0.1, sample_strain=1e-2, seed=5)
    start = deck.RandomStart(relax_iter=300)
    (xa, va, sa), (xb, vb, sb) = _tuned_and_previous(tmp_path, lib, p, start, "auto")
    assert len(sa.splitlines()) > 5 and "pxy_dis" in sa.splitlines()[0]
    assert np.array_equal(xa, xb) and np.array_equal(va, vb) and sa == sb


def _tuned_and_previous(tmp_path, lib, p: Params, start, kernel: str):
    """(x, v, samples text) after the deck's setup and runs, on the tuned path with the given
    kernel (and LAMMPS' list trigger) and on plugin.previous_path; samples with every tally
    (virial, energy, pvector)."""
    from lammps import lammps

    out = []
    for kind in ("tuned", "previous"):
        text = _plugin_deck(tmp_path, lib, p, start, kind, outputs=("contacts", "dissipative"))
        if kind == "previous":
            text = plugin.previous_path(text)
        else:
            # LAMMPS' own list trigger: the same build steps, so the same sums in the same order
            affine = '"bagnold/nve rebuild affine"'
            assert text.count(affine) == 1
            text = text.replace(affine, '"bagnold/nve rebuild lammps"')
            old = "pair_style      bagnold ${alpha} ${k_d}\n"
            assert text.count(old) == 1
            text = text.replace(old, old[:-1] + f" kernel {kernel}\n")
        lmp = lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
        try:
            lmp.commands_string(text)
            snap = runner.snapshot(lmp)
            out.append((snap["x"], snap["v"], (tmp_path / f"{kind}.txt").read_text()))
        finally:
            lmp.close()
    return out


# --- the affine rebuild trigger of fix bagnold/nve ----------------------------------------------


def _plain_steps(lmp) -> None:
    """Nothing tallies on the steps after this (no sampling, watchdogs or thermo quantities)."""
    for fix in ("sample", "watch_nan", "watch_ke", "watch_overlap"):
        lmp.command(f"unfix {fix}")
    lmp.command("thermo_style custom step")
    lmp.command("thermo 1000000")


@pytest.mark.parametrize(
    "case",
    [
        dict(N=64, phi=0.84, rate=1e-2, skin=0.1),  # dense: builds from the non-affine motion
        dict(N=256, phi=0.6, rate=3e-2, skin=0.3),  # looser, a larger box
        dict(
            N=128,
            phi=0.88,
            rate=1e-2,
            skin=0.1,
            dissipation="RD",
            ensemble="pressure",
            pressure=2e-3,
        ),
    ],
    ids=["dense", "loose", "pressure-RD"],
)
def test_affine_rebuild_misses_no_contact(tmp_path, lib, case):
    """The deck's fix bagnold/nve rebuild affine: at every step the forces from the list it keeps
    are those of bagnold.reference from all pairs (1e-12), over several builds and long gaps
    between them; under the constant-pressure barostat the box height moves too (the general
    branch of the bound). A trigger that let a pair come into contact unlisted fails here: the
    missed contact's force is its overlap, far above 1e-12 (checked by loosening the bound)."""
    p = Params(strain=1.0, sample_strain=0.01, seed=3, **case)
    with runner.engine(p, None, tmp_path, pair="plugin", outputs=()) as lmp:
        lo, hi, *_ = lmp.extract_box()  # the random start is at rest: the mean flow instead
        v = 0.5 * p.rate * (hi[1] - lo[1])
        lmp.command(f"velocity all ramp vx {-v} {v} y {lo[1]} {hi[1]} sum no units box")
        errors, builds, ly, _ = _forces_every_step(lmp, p, 300)
    steps = np.flatnonzero(np.diff(builds)) + 1  # the steps with a build
    assert len(errors) == 301 and max(errors) < REL  # the setup and 300 steps
    assert len(steps) >= 3 and np.diff(steps).max() >= 5  # several builds, lists kept for long
    if p.ensemble == "pressure":
        assert abs(ly[-1] / ly[0] - 1) > 1e-4  # the barostat moved the box height


def test_affine_rebuild_lists_the_pairs_that_the_shear_brings_in(tmp_path, lib):
    """Two pairs of big disks out of each other's list (1.72 apart, cut + skin = 1.7) that the
    affine flow alone brings into contact: one in the bulk, one across the sheared y boundary
    (an image). Nothing else moves them, so only the bound's affine term |I - h0 h^-1| (cut + D)
    can trigger the builds that list them before they touch (without it: no build, both contacts
    missed, checked). The forces stay the reference's at every step, and both contacts form."""
    from conftest import disks

    L, rate, dy = 10.0, 1e-2, (1.0, 0.7)
    dx = [np.sqrt(1.72**2 - h**2) for h in dy]  # the x gap: 1.72 apart
    pairs = [[6.0, 4.0], [6.0 - dx[0], 4.0 + dy[0]], [3.0, 9.6], [3.0 - dx[1] + 4.5, 0.3]]
    # the fourth sits at the bottom; its image above (+ xy = -4.5, + L) is dy[1] above the third.
    # Two rows of small disks 1.67 apart (out of every list) that nothing brings closer
    rows = [[(k + 0.5) * L / 6, y] for y in (2.0, 7.2) for k in range(6)]
    pos = np.array(pairs + rows)
    vel = np.column_stack([rate * (pos[:, 1] - 0.5 * L), np.zeros(16)])
    cfg = disks([2] * 4 + [1] * 12, pos, vel, L, xy=-4.5)
    p = Params(N=16, phi=0.15, rate=rate, strain=1.0, dt=0.1, sample_strain=0.01, skin=0.3)
    with engine(p, cfg, tmp_path, "plugin") as lmp:
        errors, builds, _, contacts = _forces_every_step(lmp, p, 550)
    assert max(errors) < REL
    assert not contacts[0] and set().union(*contacts) == {(0, 1), (2, 3)}  # both came in
    assert builds[-1] >= 2


def _forces_every_step(lmp, p: Params, steps: int):
    """Run `steps` plain steps (nothing tallies), comparing at each (and at the setup) the pair
    forces with bagnold.reference from all pairs: (errors, the fix's builds so far, Ly, the pairs
    in contact as (i, j) in id order), one entry per force evaluation. The error is relative to
    the largest force, but not below 1e-12 k_e/d_s absolute (round-off of the positions)."""
    from running import ref_params

    from bagnoldwf import reference as R

    errors, builds, ly, contacts = [], [], [], []

    def check():  # at post_force (fix external): this step's x, v(n+1/2), pair forces and box
        s = runner.snapshot(lmp)
        Lx, Ly, xy, xlo, ylo = s["box"]
        box = R.Box(Lx, Ly, xy)
        f = R.compute_forces(s["x"] - [xlo, ylo], s["v"], 2 * s["radius"], box, ref_params(p))
        errors.append(np.abs(f.total - s["f"]).max() / max(np.abs(f.total).max(), 1.0))
        builds.append(int(lmp.extract_fix("integrate", 0, 0)))  # 0 unless the trigger is here
        ly.append(Ly)
        c = R.contacts(s["x"] - [xlo, ylo], 2 * s["radius"], box)
        contacts.append(set(zip(c.i.tolist(), c.j.tolist(), strict=True)))

    _plain_steps(lmp)
    lmp.command("fix check all external pf/callback 1 1")
    lmp.set_fix_external_callback("check", lambda *_: check())
    lmp.command(f"run {steps}")
    return errors, builds, ly, contacts


def test_affine_rebuild_builds_less_and_keeps_the_physics(tmp_path, lib):
    """At N = 1024, rate 1e-3, the affine trigger builds the list a fraction of the times that
    LAMMPS' check does (whose box term spends the skin on the tilt), and the two runs, whose sums
    differ only in order, keep the same stress series to the round-off that the chaotic dynamics
    amplifies (SERIES_REL over SERIES_STEPS steps)."""
    from lammps import lammps

    p = Params(
        N=1024, phi=0.84, rate=1e-3, strain=SERIES_STEPS * 1e-3 * 0.1, sample_strain=1e-4, seed=2
    )
    prep = bagnoldwf.run(p.replace(strain=0.05), out=tmp_path / "prep", pair="plugin").final
    (tmp_path / "start.data").write_text(write_data(prep))  # a sheared state
    start = deck.DataStart(str(tmp_path / "start.data"), prep.Lx, prep.Ly, prep.xy, prep.strain)
    out = {}
    for rebuild in ("affine", "lammps"):
        text = _plugin_deck(tmp_path, lib, p, start, rebuild).replace(
            '"bagnold/nve rebuild affine"', f'"bagnold/nve rebuild {rebuild}"'
        )
        log = tmp_path / f"{rebuild}.log"
        lmp = lammps(cmdargs=["-log", str(log), "-screen", "none", "-nocite"])
        try:
            lmp.commands_string(text)
        finally:
            lmp.close()
        builds = sum(
            int(ln.split("=")[1])
            for ln in log.read_text().splitlines()
            if ln.startswith("Neighbor list builds")
        )
        out[rebuild] = (builds, np.loadtxt(tmp_path / f"{rebuild}.txt"))
    (na, a), (nb, b) = out["affine"], out["lammps"]
    assert len(a) == len(b) >= SERIES_STEPS  # a sample every step
    # step strain pxx_el pyy_el pxy_el U_el KE xy ncontact: the stresses and the energy; KE is
    # the lab frame's, which depends on when a disk past the y boundary is wrapped (with its
    # Lees-Edwards velocity shift), i.e. on the build steps: it differs at 1e-3
    stress = slice(2, 6)
    assert np.abs(a[:, stress] - b[:, stress]).max() / np.abs(b[:, stress]).max() < SERIES_REL
    assert np.array_equal(a[:, 8], b[:, 8]) and np.array_equal(a[:, :2], b[:, :2])
    assert 0 < na < 0.6 * nb, (na, nb)


def test_rebuild_option_errors(tmp_path, boundary_config, lib):
    p = Params(N=boundary_config.N, phi=0.5, rate=1e-2, strain=1.0, dt=0.1, sample_strain=0.01)
    with engine(p, boundary_config, tmp_path, "plugin") as lmp:
        with pytest.raises(Exception, match="rebuild must be lammps or affine, not sometimes"):
            lmp.command("fix again all bagnold/nve rebuild sometimes")
        lmp.command("neigh_modify every 2")
        with pytest.raises(Exception, match="needs neigh_modify delay 0 every 1 check yes"):
            lmp.command("run 1")


def test_own_ghost_velocities_are_lammps_own_on_two_ranks(tmp_path, lib):
    """The plugin decks' comm_modify vel no: pair bagnold sends the ghosts' vx, vy itself. On 2
    ranks (ghosts from the other rank and across the sheared boundary, with its Lees-Edwards
    velocity shift) the run is bit for bit the one where LAMMPS sends them (vel yes): samples
    with the dissipative virial, and the end state."""
    p = Params(N=256, phi=0.85, rate=1e-2, strain=0.1, sample_strain=2e-3, seed=3)
    start = deck.RandomStart(relax_iter=200)
    out = []
    for vel in ("no", "yes"):
        outputs = ("contacts", "dissipative")
        text = _plugin_deck(tmp_path, lib, p, start, vel, outputs=outputs, final=True)
        assert text.count("comm_modify     vel no\n") == 1
        wd = tmp_path / vel
        wd.mkdir()
        wd.joinpath("deck.lmp").write_text(
            text.replace("comm_modify     vel no\n", f"comm_modify     vel {vel}\n")
        )
        runner.execute_mpi(store.WorkFolder(wd), 2)  # as bagnoldwf.run(..., ranks=2) runs a deck
        out.append(((tmp_path / f"{vel}.txt").read_text(), (tmp_path / f"{vel}.data").read_text()))
    assert len(out[0][0].splitlines()) > 40 and "pxy_dis" in out[0][0].splitlines()[0]
    assert out[0] == out[1]


def _plugin_deck(
    tmp_path, lib, p: Params, start, name: str, outputs=DEFAULT_OUTPUTS, final: bool = False
) -> str:
    """The plugin deck (setup and runs; final: and the end state's data file) of p from start,
    writing tmp_path/name.txt (samples) and with final tmp_path/name.data."""
    files = deck.Files(
        samples=str(tmp_path / f"{name}.txt"),
        final=str(tmp_path / f"{name}.data"),
        plugin_lib=str(lib),
    )
    d = deck.render(p, RunOptions(pair="plugin", outputs=outputs), start, files)
    return d.text if final else d.setup + d.runs


def test_previous_path_refuses_a_stock_deck():
    d = deck.render(Params(N=16, phi=0.5, rate=1e-2, strain=0.05), RunOptions(pair="harmonic"))
    with pytest.raises(ValueError, match="not a plugin deck"):
        plugin.previous_path(d.text)


# --- fallback and build cache ----------------------------------------------------------------


def test_fallback_when_disabled(monkeypatch, capsys):
    monkeypatch.setenv("BAGNOLDWF_NO_PLUGIN", "1")
    assert not plugin.available()
    assert runner.resolve_pair("auto") == "harmonic"
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "stock formulation" in err
    with pytest.raises(plugin.PluginUnavailable):  # an explicit request never falls back
        runner.resolve_pair("plugin")


def test_fallback_without_compiler(monkeypatch, capsys, tmp_path):
    monkeypatch.delenv("BAGNOLDWF_NO_PLUGIN", raising=False)
    monkeypatch.delenv("CXX", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))  # no g++, no c++
    monkeypatch.setenv("BAGNOLDWF_CACHE_DIR", str(tmp_path / "cache"))
    assert plugin.choose() is None
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "no C++ compiler" in err


def test_fallback_run_uses_stock(monkeypatch, tmp_path):
    monkeypatch.setenv("BAGNOLDWF_NO_PLUGIN", "1")
    p = Params(N=16, phi=0.5, rate=1e-2, strain=0.05, sample_strain=0.001)
    res = runner.run(p)
    assert res.meta["pair"] == "harmonic" and "harmonic/cut" in res.deck


def _copy_sources(dst):
    dst.mkdir()
    for name in plugin.SOURCES:
        shutil.copy(plugin.SRC_DIR / name, dst / name)
    return dst


def test_cache_reuse_and_rebuild(monkeypatch, tmp_path, lib):
    monkeypatch.delenv("BAGNOLDWF_NO_PLUGIN", raising=False)
    src, cache = _copy_sources(tmp_path / "src"), tmp_path / "cache"
    with pytest.raises(plugin.PluginUnavailable, match="no cached build"):
        plugin.library_path(src_dir=src, cache=cache, build=False)
    first = plugin.library_path(src_dir=src, cache=cache)
    assert first.is_file() and first.name == lib.name  # same sources, same key as the package's
    assert sorted(os.listdir(first.parent)) == [first.name]  # no temporary left behind

    def no_build(*a, **k):
        raise AssertionError("rebuilt although the cache holds this build")

    with monkeypatch.context() as m:
        m.setattr(plugin.subprocess, "run", no_build)
        assert plugin.library_path(src_dir=src, cache=cache) == first
    with open(src / "pair_bagnold.cpp", "a") as f:
        f.write("\n// a changed source\n")
    second = plugin.library_path(src_dir=src, cache=cache)
    assert second != first and second.is_file() and first.is_file()


def test_new_lammps_version_is_a_new_build(monkeypatch, tmp_path, lib):
    wheel, vstring, pkg = plugin._lammps()
    key = plugin.build_key()
    monkeypatch.setattr(plugin, "_lammps", lambda: (wheel + ".post1", vstring, pkg))
    assert plugin.build_key() != key
    with pytest.raises(plugin.PluginUnavailable, match="no cached build"):
        plugin.library_path(cache=tmp_path, build=False)


def test_failed_build_leaves_nothing(monkeypatch, tmp_path, lib):
    monkeypatch.delenv("BAGNOLDWF_NO_PLUGIN", raising=False)
    src, cache = _copy_sources(tmp_path / "src"), tmp_path / "cache"
    (src / "pair_bagnold.cpp").write_text("this is not C++\n")
    with pytest.raises(plugin.PluginUnavailable, match="build failed"):
        plugin.library_path(src_dir=src, cache=cache)
    assert os.listdir(cache / "plugin") == []


def test_plugin_deck_needs_every_pair_coefficient(tmp_path, boundary_config, lib):
    """pair_style bagnold refuses a type pair without coefficients (no mixing)."""
    from lammps import lammps

    lmp = lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    try:
        lmp.commands_string(
            f"""units lj
            dimension 2
            atom_style sphere
            comm_modify vel yes
            region b block 0 8 0 8 -0.5 0.5
            create_box 2 b
            create_atoms 1 single 1 1 0
            create_atoms 2 single 1.8 1 0
            plugin load {lib}
            pair_style bagnold 2.0 1.0
            pair_coeff 1 1 1.0 1.0
            pair_coeff 2 2 1.4 0.5"""
        )
        with pytest.raises(Exception, match="not set"):
            lmp.command("run 0")
    finally:
        lmp.close()
