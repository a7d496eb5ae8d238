"""Scenes: a deck holds only what its setup needs; outputs change the record, never the trajectory."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import bagnoldwf
from bagnoldwf import deck
from bagnoldwf.engine import runner
from bagnoldwf.model import ParameterError, Params
from bagnoldwf.options import RunOptions

P = Params(N=64, phi=0.85, rate=1e-2, strain=0.6, sample_strain=0.002, seed=4)


def commands(text):
    return "\n".join(ln.split("#")[0] for ln in text.splitlines())


@pytest.mark.parametrize("pair", ["harmonic", "plugin"])
def test_default_scene_has_nothing_it_does_not_need(pair):
    files = deck.Files(plugin_lib=runner.plugin_library(pair))
    cmd = commands(deck.render(P, RunOptions(pair=pair, outputs=()), files=files).text)
    for m in (
        "fix             integrate all ${integrate_style}",  # nve, or the plugin's bagnold/nve
        "deform 1 xy erate",
        "comm_modify     vel yes",
        "compute         pel all pressure NULL",
    ):
        assert m in cmd, m
    for m in (
        "linear_history",
        "mindlin",
        "nve/sphere",
        "rigid",
        "langevin",
        "nvt",
        "temp/berendsen",
        "thermostat",
        "dump ",
        "/atom ",
        "temp/deform",
        "enforce2d",
        "gravity",
        "contact/atom",
        "shell",
        "python",
    ):
        assert m not in cmd, m


def test_outputs_add_only_their_blocks():
    base = commands(deck.render(P, RunOptions(pair="harmonic", outputs=())).text)
    full = commands(
        deck.render(
            P, RunOptions(pair="harmonic", outputs=("contacts", "dissipative", "kinetic", "movie"))
        ).text
    )
    added = set(full.splitlines()) - set(base.splitlines())
    assert any("contact/atom" in a for a in added) and any("temp/deform" in a for a in added)
    assert any(a.startswith("dump            movie") for a in added)
    assert set(base.splitlines()) - set(full.splitlines()) <= {
        ln for ln in base.splitlines() if "sample all print" in ln
    }
    with pytest.raises(ParameterError, match="outputs"):  # refused before any deck
        deck.render(P, RunOptions(pair="harmonic", outputs=("bogus",)))


@pytest.mark.parametrize("pair", ["harmonic", "plugin"])
def test_switching_outputs_on_leaves_the_trajectory_alone(tmp_path, pair):
    a = bagnoldwf.run(P, pair=pair, outputs=())
    b = bagnoldwf.run(
        P, pair=pair, outputs=("contacts", "dissipative", "kinetic", "movie"), out=tmp_path
    )
    for c in ("pxx_el", "pyy_el", "pxy_el", "U_el", "KE", "xy"):
        np.testing.assert_array_equal(a.columns[c], b.columns[c])
    np.testing.assert_array_equal(a.final.pos, b.final.pos)
    assert "ncontact" not in a.columns and "pxy_dis" in b.columns and "pxy_kin" in b.columns
    assert (tmp_path / "runs" / f"{P.name}.movie.dump").stat().st_size > 0
    s = b.summary
    # damping resists the shear: its shear stress has the same sign as the elastic one
    assert s["sigma_dis"] > 0 and s["p_kin"] > 0


def test_dissipative_output_is_the_damping_virial(tmp_path):
    """p_el + p_dis = the full pair virial, on both formulations; and the two agree."""
    out = {}
    for pair in ("harmonic", "plugin"):
        wd = tmp_path / pair
        wd.mkdir()
        with runner.engine(P, None, wd, pair=pair, outputs=("dissipative",)) as lmp:
            if pair == "harmonic":
                lmp.command("compute pvir all pressure NULL virial")
                lmp.command("thermo_style custom step ke c_pvir[4] v_pxy_dis c_pel[4]")
            else:
                lmp.command("thermo_style custom step ke v_pxy_dis c_pel[4]")
            lmp.command("run 50")
            pel = lmp.numpy.extract_compute("pel", 0, 1)[3]
            pdis = lmp.extract_variable("pxy_dis")
            if pair == "harmonic":
                pvir = lmp.numpy.extract_compute("pvir", 0, 1)[3]
                assert pel + pdis == pytest.approx(pvir, rel=1e-12)
            out[pair] = (pel, pdis)
    assert out["plugin"][0] == pytest.approx(out["harmonic"][0], rel=1e-9)
    assert out["plugin"][1] == pytest.approx(out["harmonic"][1], rel=1e-9)


def test_scenes_command_lists_effects_and_outputs():
    r = subprocess.run(
        [str(Path(sys.executable).parent / "bagnoldwf"), "scenes"],
        capture_output=True,
        text=True,
        check=True,
    )
    for k in ("--alpha", "--Q", "--size-ratio", "contacts", "dissipative", "kinetic", "movie"):
        assert k in r.stdout


@pytest.mark.parametrize(
    "pair,kw",
    [
        ("harmonic", {}),
        ("plugin", {}),
        ("plugin", {"alpha": 2.5}),
        ("harmonic", {"Q": 0.5}),
        ("plugin", {"Q": 10.0}),
        ("harmonic", {"size_ratio": 1.2}),
        ("plugin", {"alpha": 2.5, "size_ratio": 1.25, "Q": 2.0}),
    ],
)
def test_variant_forces_match_the_numpy_reference(tmp_path, pair, kw):
    """Every model variant, in a running step of a dense sheared random state, against
    bagnoldwf.reference (which computes Eqs. 2, 3, 8 from diameters, k_e and k_d itself)."""
    from running import ref_params, running_state

    from bagnoldwf import reference as R

    p = Params(N=128, phi=0.88, rate=1e-2, strain=1.0, sample_strain=0.01, seed=11, **kw)
    with runner.engine(p, None, tmp_path, pair=pair, outputs=()) as lmp:
        lmp.command("run 30")
        s = runner.snapshot(lmp)
        pel = np.array(lmp.numpy.extract_compute("pel", 0, 1))
    f = R.compute_forces(*running_state(s, p), ref_params(p))
    assert f.n_contacts > p.N  # dense: the check covers many contacts
    assert np.abs(f.total - s["f"]).max() / np.abs(f.total).max() < 1e-12
    P_lmp = np.array([[pel[0], pel[3]], [pel[3], pel[1]]])
    assert np.abs(f.p_el - P_lmp).max() / np.abs(f.p_el).max() < 1e-12
    # the masses follow the area for any size ratio
    big = s["radius"] > 0.5 + 1e-9
    np.testing.assert_allclose(s["rmass"][big], p.size_ratio**2, rtol=1e-15)
