"""Pure deck rendering: what a default deck contains, the flip schedule, only numbers in decks."""

import math

import pytest

from bagnoldwf import deck
from bagnoldwf.model import Params


def test_default_deck_has_the_model_and_nothing_else():
    p = Params(N=1024, phi=0.84, rate=1e-4, strain=5.0)
    text = deck.render(p).text
    must = [
        "dimension       2",
        "atom_style      sphere",
        "comm_modify     vel yes",
        "pair_style      hybrid/overlay harmonic/cut granular",
        "damping velocity",
        "tangential linear_nohistory 0.0 0.0",
        "fix             shear all deform 1 xy erate ${rate} remap v flip no",
        "fix             integrate all ${integrate_style}",  # nve, or the plugin's bagnold/nve
        "compute         pel all pressure NULL pair/hybrid harmonic/cut",
        "variable        rate index 0.0001",
        f"variable        L index {p.L!r}",
    ]
    for m in must:
        assert m in text, m
    # every type pair set explicitly with k = k_e/(2 d_ij^2) (harmonic/cut: E = k (d - r)^2)
    for ij, d in (("11", 1.0), ("12", 1.2), ("22", 1.4)):
        assert f"pair_coeff      {ij[0]} {ij[1]} harmonic/cut ${{k{ij}}} ${{d{ij}}}" in text
        assert f"variable        k{ij} index {0.5 / d**2!r}" in text or math.isclose(
            float(text.split(f"variable        k{ij} index ")[1].split()[0]),
            0.5 / d**2,
            rel_tol=1e-15,
        )
    must_not = [
        "fix             enforce2d",
        "nve/sphere",
        "langevin",
        "nvt",
        "dump ",
        "temp/deform",
        "flip yes",
        "shell",
        "run             0\n",
        "gravity",
        "pair_modify",
        "thermostat",
    ]
    commands = "\n".join(ln.split("#")[0] for ln in text.splitlines())
    for m in must_not:
        assert m not in commands, m


def test_flip_schedule():
    # square box, rate*L*dt per step: first flip after the tilt passes L/2, then every L of tilt
    flip_first, segs = deck.segments(0.0, 10.0, 10.0, 1e-3, 0.1, 30000)
    assert not flip_first and segs == [5001, 10000, 10000, 4999] and sum(segs) == 30000
    xy = 0.0
    for n in segs[:-1]:
        xy += n * 1e-3 * 10 * 0.1
        assert 5.0 < xy <= 5.0 + 1e-3 + 1e-12
        xy -= 10.0
        assert -5.0 < xy
    flip_first, segs = deck.segments(5.0005, 10.0, 10.0, 1e-3, 0.1, 100)
    assert flip_first and segs == [100]
    with pytest.raises(deck.DeckError):
        deck.segments(20.0, 10.0, 10.0, 1e-3, 0.1, 100)


def test_paths_and_values_are_checked():
    p = Params(N=64, strain=1.0, rate=1e-2, sample_strain=0.01)
    with pytest.raises(deck.DeckError, match="characters"):
        deck.render(p, files=deck.Files(samples="x.txt\nshell touch /tmp/pwned"))
    with pytest.raises(deck.DeckError, match="characters"):
        deck.render(p, start=deck.DataStart("a b.data", 10.0, 10.0, 0.0))
    with pytest.raises(deck.DeckError, match="non-finite"):
        deck._num(float("nan"))
    with pytest.raises(deck.DeckError):
        deck._num("0.84\nshell touch /tmp/pwned")


def test_missing_template_is_named(monkeypatch, tmp_path):
    monkeypatch.setattr(deck, "TEMPLATE_DIR", tmp_path)
    with pytest.raises(deck.DeckError, match=r"template .*(header|out_contacts)"):
        deck.render(Params(N=64, strain=1.0, rate=1e-2, sample_strain=0.01))


def test_render_is_pure_and_deterministic(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    p = Params(N=64, strain=1.0, rate=1e-2, sample_strain=0.01)
    assert deck.render(p).text == deck.render(p).text
    assert list(tmp_path.iterdir()) == []
