"""The measured correlation length in the analysis (issue 42, item 3): xi per state point, the
largest box's per (phi, rate), the finite-size rule on the measured L/xi row by row (measured,
capped, or the law, and says which), the power law near phi_J against a known truth, the
plateaus below phi_J, the N-pairs against the measured L/xi, the CLI and the report's part."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from bagnold_analysis.cli import main as cli_main
from bagnold_analysis.errors import AnalysisError
from bagnold_analysis.table import measured_xi as mx
from bagnold_analysis.table.finite_size import (
    BASES,
    CAPPED_L_OVER_XI,
    NO_MINIMUM,
    SizeRule,
    box_side,
    l_over_xi,
    row_l_over_xi,
)
from bagnold_analysis.table.row_rules import size_record

A_TRUE, INV_Z_TRUE, PHI_J = 0.2, 0.4, 0.8433


def _row(N, phi, rate, seed, xi, err=0.3, p=1e-3, reason=""):
    L = float(box_side(N, phi))
    return {"N": N, "phi": phi, "rate": rate, "seed": seed, "p": p, "p_err": 0.02 * p,
            "sigma": p / 10, "sigma_err": 0.002 * p, "errors_converged": True, "xi": xi,
            "xi_lo": xi - err, "xi_hi": xi + err, "L_over_xi": L / xi if np.isfinite(xi) else np.nan,
            "xi_reason": reason}  # fmt: skip


def _xi_table(seed=0, rel=0.03) -> pd.DataFrame:
    """phi = 0.843: N = 16384 on the truth xi = 0.2 rate^(-0.4) (3 % noise; L/xi 47 down to 7.5 at
    1e-5, where the box starts to bend it), N = 4096 bent by its box (xi at most L/6); phi = 0.835: xi 8 at 1e-4 and 1e-5 (rate-independent); phi = 0.838:
    growing (6, then 9); a curve without a minimum at N = 1024, 1e-6."""
    rng = np.random.default_rng(seed)
    rows = []
    for r in np.geomspace(1e-3, 1e-5, 5):
        xi = A_TRUE * r**-INV_Z_TRUE * (1 + rel * rng.standard_normal())
        rows.append(_row(16384, 0.843, r, 1, xi, err=rel * xi))
        bent = min(xi, box_side(4096, 0.843) / 6)
        rows += [_row(4096, 0.843, r, s, bent, err=rel * bent) for s in (1, 2)]
    rows += [_row(4096, 0.835, 1e-4, 1, 8.0), _row(4096, 0.835, 1e-5, 1, 8.2)]
    rows += [_row(4096, 0.838, 1e-4, 1, 6.0), _row(4096, 0.838, 1e-5, 1, 9.0)]
    rows.append(_row(1024, 0.843, 1e-6, 1, np.nan, reason=f"{NO_MINIMUM} at 1.5 <= x < L/2"))
    return pd.DataFrame(rows)


def _main_table() -> pd.DataFrame:
    """A campaign's rows without correlations (N = 4096, two seeds), some at measured (phi, rate)."""
    rows = []
    for phi in (0.835, 0.838, 0.843, 0.845):
        for r in (1e-3, 1e-4, 1e-5):
            for s in (1, 2):
                d = _row(4096, phi, r, s, np.nan)
                d.update(xi_reason="not measured: the run file has no correlations")
                rows.append(d)
    return pd.DataFrame(rows)


def test_a_state_point_takes_the_largest_box_s_xi():
    pts = mx.state_points([_xi_table()])
    best = mx.largest_box(pts)
    at = best[np.isclose(best["phi"], 0.843) & np.isclose(best["rate"], 1e-5)].iloc[0]
    assert at["N"] == 16384  # not the bent N = 4096 value
    four = pts[(pts["N"] == 4096) & np.isclose(pts["phi"], 0.843) & np.isclose(pts["rate"], 1e-5)]
    assert four["n_seeds"].iloc[0] == 2 and four["xi"].iloc[0] < at["xi"]
    capped = pts[pts["N"] == 1024].iloc[0]
    assert capped["capped"] and capped["L_over_xi"] == CAPPED_L_OVER_XI


def test_attach_carries_the_measurement_to_another_table_and_says_from_where():
    out = mx.attach(_main_table(), [_xi_table()], ["xi.csv"])
    pts = mx.state_points([_xi_table()])
    big = pts[(pts["N"] == 16384) & np.isclose(pts["phi"], 0.843) & np.isclose(pts["rate"], 1e-5)]
    row = out[np.isclose(out["phi"], 0.843) & np.isclose(out["rate"], 1e-5)]
    assert len(row) == 2  # both seeds of the state point
    expect = float(box_side(4096, 0.843)) / float(big["xi"].iloc[0])  # own L, the big box's xi
    assert np.allclose(row["L_over_xi"], expect, rtol=1e-12)
    assert np.allclose(row["xi_box_l_over_xi"], box_side(16384, 0.843) / big["xi"].iloc[0])
    assert row["xi_source"].str.contains("xi.csv: N = 16384").all()
    none = out[np.isclose(out["phi"], 0.845)]
    assert (none["xi_source"] == "").all() and none["L_over_xi"].isna().all()


def test_the_rule_judges_each_row_on_its_measured_l_over_xi_and_says_which():
    df = _main_table().iloc[:3].copy()
    df = pd.concat([df, df.iloc[[2]]], ignore_index=True)
    df.loc[3, "seed"] = 9
    df["xi_box_l_over_xi"] = [10.0, np.nan, np.nan, 5.0]
    df.loc[0, ["L_over_xi", "xi"]] = [1.5, 50.0]  # measured in an unbent box: unsafe
    df.loc[1, "xi_reason"] = f"{NO_MINIMUM} at 1.5 <= x < L/2 = 37 d_s"  # capped
    df.loc[3, ["L_over_xi", "xi"]] = [30.0, 2.5]  # a bent box's xi: a lower bound
    lx, basis = row_l_over_xi(df, A=0.3, inv_z=0.368)
    law = np.asarray(l_over_xi(df["N"], df["phi"], df["rate"], 0.3, 0.368))
    assert list(basis) == ["measured", "measured: no minimum inside L/2", "law", BASES[1]]
    assert lx[0] == 1.5 and lx[1] == CAPPED_L_OVER_XI and lx[2] == pytest.approx(law[2])
    assert lx[3] == pytest.approx(min(30.0, law[3]))  # the bound cannot make a row safer
    assert np.all(law[:2] > 2.5)  # the law would have kept both
    assert list(SizeRule(c=2.5).mask(df, 0.3, 0.368)) == [False, False, True, True]
    rec = size_record(SizeRule(c=2.5), df, SizeRule(c=2.5).mask(df, 0.3, 0.368),
                      np.ones(4, bool), _Amp(), 0.368, "given")  # fmt: skip
    assert rec["n"] == 2 and rec["basis"]["measured"] == {"in_window": 1, "left_out": 1}
    assert rec["basis"]["law"] == {"in_window": 1, "left_out": 0}
    assert rec["basis"][BASES[1]] == {"in_window": 1, "left_out": 0}


class _Amp:
    A, source = 0.3, "given"


def test_the_power_law_recovers_a_known_exponent_and_refuses_too_few_rates():
    pts = mx.state_points([_xi_table(seed=5)])
    law = mx.power_law(pts, PHI_J)
    assert law["determined"] and law["N"] == 16384.0  # the bent N = 4096 never enters
    assert abs(law["inv_z"] - INV_Z_TRUE) < 3 * law["inv_z_err"]
    assert law["inv_z_err"] < 0.05
    few = mx.power_law(pts[pts["rate"] >= 3e-4], PHI_J)
    assert not few["determined"] and "3 rates spanning a decade" in few["reason"]


def test_plateaus_below_phi_j_only_far_from_it():
    q = {p["phi"]: p for p in mx.plateaus(mx.state_points([_xi_table()]), PHI_J)}
    assert set(q) == {0.835, 0.838}  # 0.843 is within PLATEAU_MIN_DPHI: a box's cap, no plateau
    assert q[0.835]["rate_independent"] and not q[0.838]["rate_independent"]


def test_pairs_against_the_measured_l_over_xi_of_the_smaller_box():
    t = _xi_table()
    pts = mx.state_points([t])
    prs = mx.pair_points(t, pts, "p")
    assert {(p["N_small"], p["N_large"]) for p in prs} == {(4096.0, 16384.0)}
    for p in prs:
        xi_big = pts[(pts["N"] == 16384) & np.isclose(pts["rate"], p["rate"])]["xi"].iloc[0]
        assert p["l_over_xi"] == pytest.approx(box_side(4096, 0.843) / xi_big, rel=1e-12)


def test_study_without_any_measurement_is_refused_by_name():
    with pytest.raises(AnalysisError, match="no measured xi"):
        mx.study([_main_table()], phi_J=PHI_J, inv_z_fit=None)


def test_cli_xi_and_finite_size_name_measured_rows(tmp_path, capsys):
    xi, main = tmp_path / "xi.csv", tmp_path / "main.csv"
    _xi_table(seed=5).to_csv(xi, index=False)
    _main_table().to_csv(main, index=False)
    assert cli_main(["xi", str(xi), "--phi-J", str(PHI_J), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["power_law"]["determined"] and abs(res["power_law"]["inv_z"] - INV_Z_TRUE) < 0.1
    assert cli_main(["finite-size", str(main), "--xi", str(xi), "--inv-z", "0.368"]) == 0
    text = capsys.readouterr().out
    assert "the rule row by row: measured:" in text and f"{xi}: N = 16384" in text


def test_the_report_judges_rows_on_the_measured_xi_and_draws_its_figures(tmp_path, monkeypatch):
    """The fits of a report with --xi leave out a row the law keeps but the measured xi calls
    unsafe, and count it; numbers.json's xi part and its figures are there."""
    from bagnold_analysis.report import numbers as report_numbers
    from bagnold_analysis.report import writer
    from bagnold_analysis.validation.synthetic import LEADING_TRUTH, Sampling, realistic_table

    small = Sampling(rates=(1e-3, 3e-4, 1e-4, 3e-5), phi_min=0.836, phi_max=0.848,
                     coarse_step=0.002, fine_step=0.001, fine_halfwidth=0.002,
                     rel_err_fast=0.01, rel_err_slow=0.02)  # fmt: skip
    main = realistic_table(LEADING_TRUTH, small, N=4096, realisations=None, seed=3)
    near = main.iloc[(main["phi"] - 0.843).abs().argsort()[:1]]
    phi0 = float(near["phi"].iloc[0])
    xi = _xi_table(seed=5)
    xi = xi[xi["N"] != 1024]
    xi.loc[:, "phi"] = np.where(np.isclose(xi["phi"], 0.843), phi0, xi["phi"])
    # at (phi0, 3e-5) a measured xi of 40 d_s: L/xi = 1.9 < 2.5, where the law says > 2.5
    xi = pd.concat([xi, pd.DataFrame([_row(16384, phi0, 3e-5, 1, 40.0)])], ignore_index=True)
    paths = {"main": tmp_path / "main.csv", "xi": tmp_path / "xi.csv"}
    main.to_csv(paths["main"], index=False)
    xi.to_csv(paths["xi"], index=False)
    monkeypatch.setattr(report_numbers, "with_systematics", lambda f, table: f)  # fast
    nums = writer.write_report(paths["main"], tmp_path / "out", bootstrap=0, workers=1,
                               xi=(paths["xi"],))  # fmt: skip
    x = nums["xi"]
    assert x["tables"][0]["table"] == str(paths["xi"]) and x["n_state_points"] > 0
    by = x["rule"]["by_basis"]
    judged = [v for b, v in by.items() if b != "law"]
    assert sum(v["rows"] for v in judged) >= 1
    assert sum(v["safe"] for v in judged) < sum(v["rows"] for v in judged)
    fits = [
        r
        for r in nums["leading"]
        if r["observable"] == "p"
        and r["rate_max"] is None
        or (r["observable"] == "p" and r["rate_max"] and r["rate_max"] >= 3e-5)
    ]
    assert any(v["left_out"] for r in fits
               for b, v in (r["left_out"]["finite_size"].get("basis") or {}).items() if b != "law")  # fmt: skip
    for f in ("fig23_xi_rate.png", "fig24_xi_phi.png", "fig25_pairs_measured_xi.png"):
        assert (tmp_path / "out" / f).stat().st_size > 0, x.get("not_drawn")
    md = (tmp_path / "out" / "numbers.md").read_text()
    assert "### The measured correlation length" in md and f"--xi {paths['xi']}" in md
