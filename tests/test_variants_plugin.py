"""The effects on the plugin: pair_style bagnold ... dissipation cdt, and RD as the pair style with
k_d = 0 plus fix bagnold/reservoir (or the stock fix addforce), against the numpy reference to
round-off (as test_variants.py for the stock decks); the default CDn path is test_plugin.py's."""

import numpy as np
import pytest
from running import ref_params, running_state

from bagnoldwf import deck, scene
from bagnoldwf import reference as R
from bagnoldwf.engine import runner
from bagnoldwf.model import Params
from bagnoldwf.options import RunOptions

plugin = pytest.importorskip("bagnoldwf.engine.plugin")
if not plugin.available():
    pytest.skip("plugin cannot be built here", allow_module_level=True)

#: forces and stresses of one running step: float64 round-off, relative to the largest
REL = 1e-12
RESERVOIR = "fix reservoir all bagnold/reservoir {k_d} {rate}"


def _step(p, tmp_path, fix=None, kernel=None):
    """30 running steps on the plugin deck; fix='plugin' swaps the stock reservoir for the plugin
    fix. Returns the reference forces, the snapshot, pel and the pair's dissipative vector."""
    with runner.engine(p, None, tmp_path, pair="plugin", outputs=()) as lmp:
        if fix == "plugin":
            lmp.command("unfix reservoir")
            lmp.command(RESERVOIR.format(k_d=repr(p.k_d), rate=repr(p.rate)))
        if kernel:
            lmp.command(f"pair_style bagnold {p.alpha} {p.k_d!r} dissipation cdt kernel {kernel}")
            for i, j in ((1, 1), (1, 2), (2, 2)):
                lmp.command(f"pair_coeff {i} {j} v_d{i}{j} v_kel{i}{j}")
        lmp.command("run 30")
        s = runner.snapshot(lmp)
        pel = np.array(lmp.numpy.extract_compute("pel", 0, 1))
        uel = np.array(lmp.numpy.extract_compute("uel", 0, 1))
    x, vhalf, diam, box = running_state(s, p)
    f = R.compute_forces(x, vhalf, diam, box, ref_params(p))
    return f, s, pel, uel, box.Lx * box.Ly


@pytest.mark.parametrize(
    "kw, fix",
    [
        ({"dissipation": "CDt"}, None),
        ({"dissipation": "CDt", "alpha": 2.5}, None),
        ({"dissipation": "RD"}, None),
        ({"dissipation": "RD"}, "plugin"),
        ({"dissipation": "RD", "Q": 0.5}, "plugin"),
    ],
)
def test_plugin_running_step_forces_and_stress_match_the_reference(tmp_path, kw, fix):
    """A running step of a dense sheared random state on the plugin: the total force on every
    disk, the elastic pressure tensor (compute pel: elastic only) and the dissipative virial
    (compute uel) against bagnoldwf.reference, from the positions, the half-step velocities the
    damping saw and the tilt of the step before."""
    p = Params(N=128, phi=0.88, rate=1e-2, strain=1.0, sample_strain=0.01, seed=11, **kw)
    f, s, pel, uel, area = _step(p, tmp_path, fix)
    assert f.n_contacts > p.N and uel[6] == f.n_contacts
    assert np.abs(f.f_dis).max() > 1e-3 * np.abs(f.f_el).max()
    err = np.abs(f.total - s["f"]).max() / np.abs(f.total).max()
    P_lmp = np.array([[pel[0], pel[3]], [pel[3], pel[1]]])
    err_el = np.abs(f.p_el - P_lmp).max() / np.abs(f.p_el).max()
    print(kw, fix, "force", err, "p_el", err_el)
    assert err < REL and err_el < REL
    pdis = np.array([uel[0], uel[3], uel[1]]) / area  # xx, xy (= sum f_x r_y), yy
    want = np.array([f.p_dis[0, 0], f.p_dis[0, 1], f.p_dis[1, 1]])
    if p.dissipation == "RD":
        assert np.all(pdis == 0.0)  # no contact damping
    else:
        err_dis = np.abs(pdis - want).max() / np.abs(want).max()
        print("p_dis", err_dis)
        assert err_dis < REL
    cdn = R.compute_forces(
        s["x"] - s["box"][3:5], s["v"], 2 * s["radius"], R.Box(*s["box"][:3]),
        R.RefParams(k_d=p.k_d, alpha=p.alpha, rate=p.rate),
    )  # fmt: skip
    assert np.abs(cdn.total - s["f"]).max() / np.abs(f.total).max() > 1e-6


def test_rd_plugin_fix_is_the_stock_addforce(tmp_path):
    """fix bagnold/reservoir and the stock fix addforce of reservoir.lmp: the same trajectory."""
    p = Params(N=128, phi=0.85, rate=1e-2, strain=1.0, sample_strain=0.01, seed=5, dissipation="RD")
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    a = _step(p, tmp_path / "a")[1]
    b = _step(p, tmp_path / "b", fix="plugin")[1]
    np.testing.assert_allclose(b["x"], a["x"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(b["v"], a["v"], rtol=0, atol=1e-12)


def test_cdt_kernel_blocked_is_refused(tmp_path):
    p = Params(N=64, phi=0.85, rate=1e-2, strain=0.5, sample_strain=0.01, seed=4, dissipation="CDt")
    with pytest.raises(Exception, match="scalar kernel only"):
        _step(p, tmp_path, kernel="blocked")


def test_plugin_decks_hold_only_what_their_effect_needs():
    p = Params(N=64, phi=0.85, rate=1e-2, strain=0.6, sample_strain=0.002, seed=4)
    files = deck.Files(plugin_lib="/x.so")

    def text(d):
        t = deck.render(
            p.replace(dissipation=d), RunOptions(pair="plugin", outputs=()), files=files
        )
        return "\n".join(ln.split("#")[0] for ln in t.text.splitlines())

    cdn, cdt, rd = text("CDn"), text("CDt"), text("RD")
    assert "dissipation cdt" in cdt and "dissipation" not in cdn and "dissipation" not in rd
    assert "pair_style      bagnold ${alpha} 0.0" in rd or "pair_style      bagnold 2 0.0" in rd
    for t in (cdn, cdt, rd):
        assert "granular" not in t and "harmonic/cut" not in t
    assert "addforce" not in cdt and "reservoir" not in cdt and "addforce" not in cdn
    assert "fix             reservoir all" in rd
    assert scene.extra_blocks(p.replace(dissipation="RD"), "plugin") == ["pair_plugin_reservoir"]
    assert scene.extra_blocks(p.replace(dissipation="RD")) == ["reservoir"]
    for d in ("CDt", "RD"):
        assert runner.resolve_pair("auto", p.replace(dissipation=d)) == "plugin"


@pytest.mark.parametrize("dissipation", ["CDt", "RD"])
def test_plugin_and_stock_runs_agree(dissipation):
    """bagnoldwf.run on the plugin and on the stock deck: the same sampled elastic stress to the
    round-off growth of the dynamics (the random starts are relaxed on either pair style)."""
    import bagnoldwf

    p = Params(N=64, phi=0.85, rate=1e-2, strain=0.3, sample_strain=0.005, seed=3,
               dissipation=dissipation)  # fmt: skip
    a = bagnoldwf.run(p, outputs=(), pair="harmonic")
    b = bagnoldwf.run(p, outputs=(), pair="auto")
    assert b.meta["pair"] == "plugin"
    scale = np.abs(a.columns["pyy_el"][:5]).max()
    for c in ("pyy_el", "pxy_el"):
        np.testing.assert_allclose(a.columns[c][:5], b.columns[c][:5], rtol=0, atol=1e-8 * scale)
