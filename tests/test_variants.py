"""The effects in LAMMPS: CDt and RD decks against the numpy reference, each deck holding only what
its effect needs, and the constant-pressure deck (short runs; the physics is in test_variants_slow)."""

import numpy as np
import pytest
from running import ref_params, running_state

import bagnoldwf
from bagnoldwf import deck
from bagnoldwf import reference as R
from bagnoldwf.campaign import table as campaign_table
from bagnoldwf.engine import runner
from bagnoldwf.model import ParameterError, Params
from bagnoldwf.options import RunOptions

#: forces and stresses of one running step: float64 round-off on sums of a few O(1) terms, relative
#: to the largest (as test_scenes.test_variant_forces_match_the_numpy_reference)
REL = 1e-12
P = Params(N=64, phi=0.85, rate=1e-2, strain=0.6, sample_strain=0.002, seed=4)


def commands(text):
    return "\n".join(ln.split("#")[0] for ln in text.splitlines())


@pytest.mark.parametrize(
    "kw", [{"dissipation": "CDt"}, {"dissipation": "RD"}, {"dissipation": "RD", "Q": 0.5}]
)
def test_running_step_forces_and_stress_match_the_reference(tmp_path, kw):
    """A running step of a dense sheared random state: LAMMPS' total force on every disk and its
    elastic pressure tensor against bagnoldwf.reference, from the positions, the half-step
    velocities v - f dt/(2m) the damping saw and the tilt of the step before."""
    p = Params(N=128, phi=0.88, rate=1e-2, strain=1.0, sample_strain=0.01, seed=11, **kw)
    with runner.engine(p, None, tmp_path, pair="auto", outputs=()) as lmp:
        lmp.command("run 30")
        s = runner.snapshot(lmp)
        pel = np.array(lmp.numpy.extract_compute("pel", 0, 1))
    x, vhalf, diam, box = running_state(s, p)
    f = R.compute_forces(x, vhalf, diam, box, ref_params(p))
    assert f.n_contacts > p.N
    # the damping is really tested: a wrong dissipation model would show at this size
    assert np.abs(f.f_dis).max() > 1e-3 * np.abs(f.f_el).max()
    assert np.abs(f.total - s["f"]).max() / np.abs(f.total).max() < REL
    P_lmp = np.array([[pel[0], pel[3]], [pel[3], pel[1]]])
    assert np.abs(f.p_el - P_lmp).max() / np.abs(f.p_el).max() < REL
    # and it is not the paper's model: CDn from the same state misses by far more than round-off
    cdn = R.compute_forces(x, vhalf, diam, box, R.RefParams(k_d=p.k_d, rate=p.rate))
    assert np.abs(cdn.total - s["f"]).max() / np.abs(f.total).max() > 1e-6


def test_cdt_dissipative_virial_is_lammps_r_x_f_y(tmp_path, boundary_config):
    """The granular sub-style's virial, LAMMPS' xy = A^-1 sum r_x f_y, is the reference's
    p_dis[1, 0] for the non-central CDt force (p_dis[0, 1], sum f_x r_y, differs): why the
    'dissipative' output is refused for CDt."""
    cfg = boundary_config
    p = Params(N=cfg.N, phi=0.5, rate=1e-2, strain=1.0, sample_strain=0.01, dissipation="CDt")
    with runner.engine(p, cfg, tmp_path, pair="harmonic", outputs=()) as lmp:
        lmp.command("compute pdis all pressure NULL pair/hybrid granular")
        lmp.command("thermo_style custom step ke c_pdis[4] c_pel[4]")
        lmp.command("run 3")
        s = runner.snapshot(lmp)
        pdis = np.array(lmp.numpy.extract_compute("pdis", 0, 1))
    f = R.compute_forces(*running_state(s, p), ref_params(p))
    scale = np.abs(f.p_dis).max()
    assert abs(pdis[3] - f.p_dis[1, 0]) < REL * scale
    assert abs(pdis[0] - f.p_dis[0, 0]) < REL * scale and abs(pdis[1] - f.p_dis[1, 1]) < REL * scale
    assert abs(f.p_dis[0, 1] - f.p_dis[1, 0]) > 1e-3 * scale


def test_each_deck_holds_only_what_its_effect_needs():
    text = {
        d: commands(
            deck.render(P.replace(dissipation=d), RunOptions(pair="harmonic", outputs=())).text
        )
        for d in ("CDn", "CDt", "RD")
    }
    assert "tangential linear_nohistory 0.0 0.0" in text["CDn"]
    assert "tangential linear_nohistory 1.0 1e300 damping velocity" in text["CDt"]
    assert "granular" not in text["RD"] and "addforce" in text["RD"]
    for d in ("CDn", "CDt"):
        assert "addforce" not in text[d] and "deform/pressure" not in text[d]
    for d, t in text.items():
        assert "fix             shear all deform 1 xy erate" in t, d
        assert "nve/sphere" not in t and "langevin" not in t and "viscous" not in t
        assert "v_phi" not in t
    pressure = commands(
        deck.render(
            P.replace(ensemble="pressure", pressure=1e-3), RunOptions(pair="harmonic", outputs=())
        ).text
    )
    assert (
        "deform/pressure 1 xy erate/rescale" in pressure
        and "fix_modify      shear press pel" in pressure
    )
    assert "fix             shear all deform 1" not in pressure and "v_phi" in pressure
    assert "addforce" not in pressure


def test_what_an_effect_cannot_do_is_refused_with_its_reason():
    for d in ("CDt", "RD"):
        with pytest.raises(deck.DeckError, match="'dissipative' is not available"):
            deck.render(
                P.replace(dissipation=d), RunOptions(pair="harmonic", outputs=("dissipative",))
            )
        # auto: the plugin where it builds (CDt, RD on it: test_variants_plugin.py), else stock
        assert runner.resolve_pair("auto", P.replace(dissipation=d)) in ("plugin", "harmonic")
    with pytest.raises(ParameterError, match="pressure"):
        Params(ensemble="pressure")
    with pytest.raises(ParameterError, match="pressure"):
        Params(pressure=1e-3)
    with pytest.raises(ParameterError, match="dissipation"):
        Params(dissipation="CD")
    assert P.name == "N64_phi0.850000_rate1.0000e-02_Q1_a2_seed4"  # the paper's model: old names
    assert P.replace(dissipation="RD", ensemble="pressure", pressure=2e-3).name.endswith(
        "_RD_P2.0000e-03_seed4"
    )


def test_pressure_deck_forces_on_the_moving_box_match_the_reference(tmp_path):
    """After the barostat has moved the box, a setup (run 0) evaluates the forces on the current
    box from full-step velocities; RD has no contact damping, so no image velocity enters."""
    p = Params(
        N=128,
        phi=0.88,
        rate=1e-2,
        strain=1.0,
        sample_strain=0.01,
        seed=11,
        dissipation="RD",
        ensemble="pressure",
        pressure=2e-3,
    )
    with runner.engine(p, None, tmp_path, pair="auto", outputs=()) as lmp:
        ly0 = lmp.extract_box()[1][1] - lmp.extract_box()[0][1]
        lmp.command("run 40")
        lmp.command("run 0")
        s = runner.snapshot(lmp)
        pel = np.array(lmp.numpy.extract_compute("pel", 0, 1))
    Lx, Ly, xy, xlo, ylo = s["box"]
    assert abs(Ly / ly0 - 1) > 1e-4  # the barostat moved the box
    f = R.compute_forces(
        s["x"] - [xlo, ylo], s["v"], 2 * s["radius"], R.Box(Lx, Ly, xy), ref_params(p)
    )
    assert np.abs(f.total - s["f"]).max() / np.abs(f.total).max() < REL
    P_lmp = np.array([[pel[0], pel[3]], [pel[3], pel[1]]])
    assert np.abs(f.p_el - P_lmp).max() / np.abs(f.p_el).max() < REL


def test_pressure_run_records_phi_and_shears_at_the_set_rate(tmp_path):
    """A short constant-pressure run: phi(t) is sampled from the moving box, the tilt advances by
    rate Ly(t) dt per step (strain rate held while Ly moves) and is flipped back into range."""
    p = Params(
        N=64,
        phi=0.80,
        rate=1e-2,
        strain=1.5,
        sample_strain=0.002,
        seed=3,
        ensemble="pressure",
        pressure=2e-3,
    )
    r = bagnoldwf.run(p, outputs=())
    c = r.columns
    Lx = r.final.Lx
    ly = p.L * p.phi / c["phi"]  # phi = phi_area / (Lx Ly) with Lx = L
    assert np.ptp(c["phi"]) > 1e-3  # the box moved
    # between samples (no flip), d(xy) = rate * integral of Ly dt: trapezoid of sampled Ly
    dxy = np.diff(c["xy"])
    noflip = np.abs(dxy) < 0.5 * Lx
    want = p.rate * 0.5 * (ly[1:] + ly[:-1]) * p.sample_strain / p.rate
    assert np.abs(dxy[noflip] / want[noflip] - 1).max() < 1e-3
    assert (~noflip).sum() >= 1  # a flip happened
    assert c["xy"].max() <= (0.5 + 2 * 0.05) * Lx and c["xy"].min() >= -0.5 * Lx - 1e-9
    s = r.summary
    assert s["phi_start"] == p.phi and s["phi_err"] > 0 and s["pressure_target"] == p.pressure
    assert s["phi"] == pytest.approx(np.mean(c["phi"][c["strain"] >= 0.2 * 1.5]), rel=1e-12)
    assert r.final.Ly == pytest.approx(ly[-1], rel=1e-6)


@pytest.mark.parametrize("dissipation", ["CDt", "RD"])
def test_crosscheck_trajectories_of_the_variants(dissipation):
    """bagnoldwf.studies.crosscheck with CDt and RD: first-step forces and stress to round-off, and the two
    trajectories (through a tilt flip) apart only by round-off growth."""
    from bagnoldwf.studies.crosscheck import FORCE_TOL, STRESS_TOL, crosscheck

    res = crosscheck(N=128, phi=0.85, rate=1e-2, steps=100, every=10, dissipation=dissipation)
    print(dissipation, res.force_rel_err, res.stress_rel_err, res.max_pos_diff, res.flips)
    assert res.passed, res.failures
    assert res.force_rel_err < FORCE_TOL and res.stress_rel_err < STRESS_TOL
    assert res.flips >= 1 and res.max_pos_diff < 1e-9


def test_pressure_run_file_and_chain(tmp_path):
    """The run file of a constant-pressure run keeps phi(t) and the measured mean phi with its
    error; the next run of a rate chain starts from its end state although that box is not the
    one Params.phi names (at constant pressure the box is the start's own)."""
    from bagnoldwf import store

    kw = dict(N=64, phi=0.80, strain=1.0, sample_strain=0.005, seed=3, ensemble="pressure")
    a = bagnoldwf.run(Params(rate=1e-2, pressure=2e-3, **kw), outputs=(), out=tmp_path / "a")
    series, summary = store.read_series(a.path), store.read_summary(a.path)
    assert "phi" in series and summary["phi_err"] > 0
    assert summary["phi"] == pytest.approx(a.summary["phi"], rel=0, abs=0)
    b = bagnoldwf.run(Params(rate=5e-3, pressure=2e-3, **kw), start=a.path, outputs=())
    assert b.columns["phi"][0] == pytest.approx(series["phi"][-1], rel=1e-3)


def test_scenes_lists_the_effects_with_their_options():
    import subprocess
    import sys
    from pathlib import Path

    out = subprocess.run(
        [str(Path(sys.executable).parent / "bagnoldwf"), "scenes"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    for k in ("--dissipation", "--ensemble", "--pressure", "--barostat-strain", "CDt", "RD"):
        assert k in out, k


def test_checked_flip_keeps_the_lees_edwards_image(tmp_path):
    """The pressure ensemble's flip: disks that crossed the top or the bottom of the moving box in
    the steps before it (no neighbour-list rebuild, so still outside) become their own
    Lees-Edwards images once: y -+ Ly, x -+ xy (mod Lx), vx -+ rate Ly to O(rate dt) (LAMMPS'
    h_rate lags the box by a step), everything else unchanged (as tests/test_flip.py for the
    scheduled flip)."""
    from bagnoldwf.configuration import Config
    from bagnoldwf.model import box_side

    n, phi, rate, dt = 16, 0.2, 1e-2, 0.1
    L = box_side(n, phi)
    p = Params(N=n, phi=phi, rate=rate, dt=dt, strain=3 * rate * dt, sample_strain=rate * dt,
               skin=0.3, ensemble="pressure", pressure=1e-3)  # fmt: skip
    g = (np.arange(4) + 0.5) * L / 4
    pos = np.array([(x, y) for y in g for x in g])
    vel = np.zeros((n, 2))
    vel[:, 0] = 0.01 * np.arange(n)
    pos[12:14, 1], vel[12:14, 1] = L - 0.02, 0.4  # leave through the top within two steps
    pos[0:2, 1], vel[0:2, 1] = 0.02, -0.4  # and through the bottom
    types = np.array([1, 2] * (n // 2))
    d = np.where(types == 1, 1.0, 1.4)
    cfg = Config(np.arange(1, n + 1), types, d, d**2, pos, vel, L, L, 0.5 * L - 1.5 * rate * L * dt)
    with runner.engine(p, cfg, tmp_path, pair="harmonic", outputs=()) as lmp:
        lmp.command("run 2")
        before = runner.snapshot(lmp)
        lmp.command(deck._CHECKED_FLIP[0])
        after = runner.snapshot(lmp)
    Lx, Ly, xy_b, xlo, ylo = before["box"]
    assert abs(Ly / L - 1) > 1e-4  # the barostat moved the box
    assert after["box"][2] == pytest.approx(xy_b - Lx)  # the flip happened
    y = before["x"][:, 1]
    up, down = y >= ylo + Ly, y < ylo
    assert up.sum() == 2 and down.sum() == 2
    k = np.where(up, -1.0, 0.0) + np.where(down, 1.0, 0.0)  # image index of each disk
    dvx = after["v"][:, 0] - before["v"][:, 0]
    np.testing.assert_allclose(
        dvx, k * rate * Ly, rtol=3 * rate * dt, atol=1e-15
    )  # once, not twice
    np.testing.assert_allclose(after["x"][:, 1], y + k * Ly, rtol=0, atol=1e-9)
    dx = after["x"][:, 0] - (before["x"][:, 0] + k * xy_b)
    np.testing.assert_allclose(np.remainder(dx + 0.5 * Lx, Lx) - 0.5 * Lx, 0.0, atol=1e-9)
    inside = k == 0
    np.testing.assert_array_equal(after["v"][inside], before["v"][inside])


def test_pressure_ensemble_on_both_formulations():
    """The barostat does not depend on the contact-force formulation: the plugin pair style (CDn)
    and the stock deck follow the same moving box (first samples equal to round-off growth)."""
    p = Params(N=64, phi=0.80, strain=0.3, sample_strain=0.005, seed=3, ensemble="pressure",
               rate=1e-2, pressure=2e-3)  # fmt: skip
    a = bagnoldwf.run(p, outputs=(), pair="harmonic")
    b = bagnoldwf.run(p, outputs=(), pair="plugin")
    assert b.meta["pair"] == "plugin"
    # the random starts are relaxed by FIRE on either pair style: they differ at round-off, which
    # the dynamics amplifies to ~1e-9 of the pressure over the first samples
    scale = np.abs(a.columns["pyy_el"][:5]).max()
    for c in ("pyy_el", "pxy_el"):
        np.testing.assert_allclose(a.columns[c][:5], b.columns[c][:5], rtol=0, atol=1e-8 * scale)
    for c in ("phi", "xy"):
        np.testing.assert_allclose(a.columns[c][:5], b.columns[c][:5], rtol=1e-9)
    assert np.ptp(a.columns["phi"]) > 1e-4


def test_a_constant_pressure_campaign_from_plan_to_the_pressure_route(tmp_path):
    """A plan sets the effect like any Params field; the rate chain runs at constant pressure (each
    rate from the end state of the one before); the table has the measured mean phi with its
    error, which the analysis' constant-pressure route reads."""
    from bagnold_analysis.laws.pressure_route import pressure_points

    from bagnoldwf.campaign import plan as P
    from bagnoldwf.campaign import sweep

    text = f"""
[campaign]
out = "{tmp_path / "store"}"
N = 64
seeds = [1]
sample_strain = 0.005
ensemble = "pressure"
pressure = 2e-3

[grid]
phi = [0.80]
rates = [1e-2, 5e-3]

[strain]
"1e-2" = 1.0
"5e-3" = 0.6
"""
    (tmp_path / "plan.toml").write_text(text)
    recs = sweep.sweep(P.load(tmp_path / "plan.toml"), progress=False)
    assert [r["state"] for r in recs] == ["done", "done"]
    t = campaign_table.table(tmp_path / "store")
    assert np.all(t["phi_err"] > 0) and np.all(t["pressure_target"] == 2e-3)
    # the measured mean, not the start: the barostat moved phi (beyond its error at the first,
    # longer rate; at the second, 0.6 strain at N = 64, the shift is within a few errors)
    assert np.all(t["phi_start"] == 0.80) and np.all(t["phi"] != 0.80)
    first = t[t["rate"] == 1e-2].iloc[0]
    assert abs(first["phi"] - 0.80) > first["phi_err"]
    pts = pressure_points(t)
    np.testing.assert_allclose(pts["I"], pts["rate"] / np.sqrt(pts["p"]))
