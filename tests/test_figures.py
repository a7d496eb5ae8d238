"""The figures draw what they can and say what they cannot (issue 29): no empty axes, rates as the
table has them, one line naming the shipped figures when a table's own fits do not converge."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from bagnold_analysis import fit_scaling
from bagnold_analysis.figures.catalogue import make_all, not_drawn_text
from bagnold_analysis.figures.common import SHIPPED_FIGURES, rate_label
from bagnold_analysis.figures.rheology import (
    FigureSkipped,
    _bagnold_title,
    fig_law,
    fig_rate_dependence,
)
from bagnold_analysis.laws.hardcore import LawFit
from bagnold_analysis.scaling.choices import headline
from bagnold_analysis.scaling.scan import ScanResult


def _quick_table() -> pd.DataFrame:
    """Four phi x three rates, as examples/quick.toml: too few points for any scaling fit."""
    phi, rate = np.meshgrid([0.80, 0.83, 0.84, 0.85], [1e-3, 3e-4, 1e-4])
    phi, rate = phi.ravel(), rate.ravel()
    p = 50 * rate**2 * np.exp(60 * (phi - 0.8)) + rate**0.4 * 1e-3
    sigma = 0.2 * p
    return pd.DataFrame({"phi": phi, "rate": rate, "p": p, "p_err": 0.03 * p, "sigma": sigma,
                         "sigma_err": 0.03 * sigma, "mu": sigma / p, "mu_err": 0.004,
                         "N": 1024})  # fmt: skip


@pytest.mark.parametrize(("rate", "label"), [(1e-3, "1e-3"), (3.16e-6, "3.16e-6"),
                                             (3e-05, "3e-5"), (1e-6, "1e-6")])  # fmt: skip
def test_rates_are_labelled_as_the_table_has_them(rate, label):
    assert rate_label(rate) == label


def test_a_table_without_converged_fits_gets_the_figures_that_need_none(tmp_path, capsys):
    table = _quick_table()
    fits = {o: fit_scaling(table, o, "leading", x_max=0.4, rate_max=1e-4) for o in ("p", "sigma")}
    assert not any(f.converged for f in fits.values())
    scan = ScanResult(fits=tuple(fits.values()), verdict={})
    paths = make_all(table, tmp_path, leading=fits, marked=fits["p"], scan=scan, hardcore=None)
    names = sorted(p.name for p in paths)
    assert names == ["fig01_state_points.png", "fig02_raw_p_sigma.png", "fig03_bagnold.png",
                     "fig08_O_over_rate_q.png", "fig13_mu_vs_phi.png"]  # fmt: skip
    # nothing else, no empty figure; the catalogue says what each marks (no fit converged)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([*names, "figures.json"])
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0] == "3 of 8 figures not drawn, having nothing to show:"
    assert any(x.strip().startswith("fig05:") for x in err[1:])
    assert any(x.strip().startswith("fig04") for x in err[1:]) and SHIPPED_FIGURES in err[-1]
    assert max(len(x) for x in err) < 200  # one reason a line, not one 650-character line


def test_a_rule_several_reasons_quote_is_stated_once():
    rule = "hard-core plateau: at each phi, rates from the lowest up ..., I <= 0.01"
    why = {f"fig1{k}_x.png": f"law {k} not determined: no point is in the hard-core limit by the "
           f"rule: {rule}" for k in (5, 6)}  # fmt: skip
    text = not_drawn_text(why, 9)
    assert text.count(rule) == 1 and text.count("by the rule below") == 2
    assert text.splitlines()[0] == "2 of 9 figures not drawn, having nothing to show:"


def test_fig3_says_where_the_rates_coincide():
    t = _quick_table()
    assert "no phi where the rates' B_p coincide" in _bagnold_title(t)
    # Bagnold rheology at phi 0.80: B_p = p / rate^2 the same at every rate
    bag = t["phi"] == 0.80
    t.loc[bag, "p"] = 50 * t.loc[bag, "rate"] ** 2
    t.loc[bag, "p_err"] = 0.03 * t.loc[bag, "p"]
    assert "coincide (within 2 errors) at 1 of 4 phi (0.8)" in _bagnold_title(t)


def test_fig8_names_as_many_phi_as_it_draws(tmp_path, monkeypatch):
    from bagnold_analysis.figures import rheology as figures

    said = []
    monkeypatch.setattr(figures, "caption", lambda fig, text: said.append(text))
    fig_rate_dependence(_quick_table(), tmp_path / "f8.png")
    assert "all 4 phi of the table" in said[0] and "12" not in said[0]


def test_skipped_figures_are_reported_to_the_caller_instead(tmp_path, capsys):
    table = _quick_table()
    fits = {o: fit_scaling(table, o, "leading", x_max=0.4, rate_max=1e-4) for o in ("p", "sigma")}
    skipped = {}
    make_all(table, tmp_path, leading=fits, marked=fits["p"], scan=None, hardcore=None,
             skipped=skipped)  # fmt: skip
    assert set(skipped) == {"fig05_collapse_leading.png"}
    assert "no leading fit converged" in skipped["fig05_collapse_leading.png"]
    assert capsys.readouterr().err == ""


def test_an_undetermined_law_is_not_drawn(tmp_path):
    nan = np.full(4, np.nan)
    law = LawFit("friction_phi", ("phi_J", "omega_nu", "mu_J", "C"), nan, nan, np.nan, 3, False,
                 "singular Jacobian", points=pd.DataFrame({"phi": [0.8, 0.81, 0.82]}))  # fmt: skip
    with pytest.raises(FigureSkipped, match="not determined"):
        fig_law(law, tmp_path / "fig16.png")
    assert not list(tmp_path.iterdir())


def test_figures_and_the_report_draw_the_same_collapse_and_mark_the_same_phi_J(tmp_path):
    """One owner of each choice (scaling.choices): ``bagnold-analysis figures`` on the shipped
    table draws Fig. 5 from the report's headline windows, marks the report's phi_J (the
    README's headline, the leading fit of p at rate_max 1e-4, the narrowest acceptable window
    whose seed jackknife holds) and gives the laws the
    report's phi_J; both say so in figures.json, naming for each figure the fit it drew. (The
    command drew p at 3.16e-5 and marked its phi_J 0.84296, the report the corrections fit's.)"""
    from bagnold_analysis.cli import main
    from bagnold_analysis.report.numbers import numbers_and_fits
    from bagnold_analysis.report.writer import draw_figures
    from bagnold_analysis.table.load import read_table

    table = str(Path(__file__).resolve().parents[1] / "data" / "vot2016-n4096" / "table.csv")
    loaded = read_table(table)
    nums, fits = numbers_and_fits(loaded, bootstrap=0, with_scan=False, systematics=False,
                                  corrections=False)  # fmt: skip
    draw_figures(loaded.table, tmp_path / "report", nums, fits)
    assert main(["figures", table, "--out", str(tmp_path / "figures"), "--no-scan"]) == 0
    rep, fig = (
        json.loads((tmp_path / d / "figures.json").read_text()) for d in ("report", "figures")
    )
    assert fig == rep
    shipped = json.loads((Path(table).parent / "numbers.json").read_text())
    p = headline(shipped["leading"], "p")  # the one rule (scaling.choices), its jackknife too
    want = {"observable": "p", "model": "leading", "rate_max": p["rate_max"], "x_max": 0.4,
            "phi_J": pytest.approx(p["phi_J"]["value"], rel=1e-9), "acceptable": True}  # fmt: skip
    assert rep["marked"] == want and p["rate_max"] == 1e-4  # the README's headline
    for name in ("fig01_state_points.png", "fig02_raw_p_sigma.png", "fig03_bagnold.png",
                 "fig08_O_over_rate_q.png", "fig13_mu_vs_phi.png"):  # fmt: skip
        assert rep["figures"][name] == {"marks": want}, name
    collapse = rep["figures"]["fig05_collapse_leading.png"]["fits"]
    assert [f["observable"] for f in collapse] == ["p", "sigma"] and collapse[0] == want
    for f in collapse:
        assert set(f) >= {"observable", "model", "rate_max", "x_max", "phi_J"}
    laws = [v for k, v in rep["figures"].items() if "law" in v]
    pj = pytest.approx(shipped["hardcore"]["phi_J_scaling"], rel=1e-9)
    assert laws and all(v["phi_J_scaling"] == pj for v in laws)
