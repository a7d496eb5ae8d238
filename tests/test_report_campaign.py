"""The campaign part of ``bagnold-analysis report`` (issue 31): its numbers are what the analysis
prints, on small synthetic tables with a known truth (fixed seeds; tolerances from the measured
errors): the realisation scatter per (N, rate) over every table, each realisation once; the
finite size over every table (A, onset, safe (N, rate), the ratios of its figure); a compared
table's fits side by side; the facts file, refused by name where it is not flat."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from bagnold_analysis.cli import _parser
from bagnold_analysis.errors import AnalysisError
from bagnold_analysis.figures.campaign import fig_size_ratio, size_ratio_points
from bagnold_analysis.figures.common import FigureSkipped
from bagnold_analysis.report import campaign as rc
from bagnold_analysis.report import markdown as report_markdown
from bagnold_analysis.report import numbers as report_numbers
from bagnold_analysis.report.campaign_numbers import campaign_numbers
from bagnold_analysis.scaling.choices import headline
from bagnold_analysis.scaling.fit import fit_scaling
from bagnold_analysis.table.finite_size import study
from bagnold_analysis.table.load import read_table
from bagnold_analysis.table.realisations import measure
from bagnold_analysis.validation.synthetic import (
    LEADING_TRUTH,
    FiniteSize,
    Sampling,
    realistic_table,
)

SMALL = Sampling(rates=(1e-3, 3e-4, 1e-4, 3e-5), phi_min=0.836, phi_max=0.848, coarse_step=0.002,
                 fine_step=0.001, fine_halfwidth=0.002, rel_err_fast=0.01, rel_err_slow=0.02)  # fmt: skip


def _cells(s_true, rng, N=4096, rate=1e-4, n_points=12, rel_err=0.01) -> pd.DataFrame:
    rows = []
    for j in range(n_points):
        for k in (1, 2):
            v = 1e-3 * (1 + s_true * rng.standard_normal() + rel_err * rng.standard_normal())
            rows.append({"N": N, "phi": 0.836 + 0.001 * j, "rate": rate, "seed": k, "p": v,
                         "p_err": 1e-3 * rel_err, "sigma": v / 10, "sigma_err": 1e-4 * rel_err,
                         "errors_converged": True})  # fmt: skip
    return pd.DataFrame(rows)


def test_union_counts_each_realisation_once():
    a = _cells(0.0, np.random.default_rng(1))
    b = a[a["seed"] == 1].assign(p=lambda d: d["p"] * 1.5)  # another run of the same seeds
    c = a[a["seed"] == 1].assign(seed=3)  # a third realisation
    u = rc.union([a, b, c])
    assert len(u) == len(a) + len(c)
    pd.testing.assert_series_equal(u["p"].iloc[: len(a)].reset_index(drop=True),
                                   a["p"].reset_index(drop=True))  # fmt: skip


def test_realisation_scatter_is_what_measure_prints_and_where_unmeasured():
    rng = np.random.default_rng(7)
    two = _cells(0.10, rng)
    one = _cells(0.0, rng, rate=3e-5).query("seed == 1")
    r = rc.realisation_numbers(rc.union([two, one]))
    want = measure(pd.concat([two, one]), "p").cells
    got = r["per_observable"]["p"]["cells"]
    assert [c.to_dict() for c in want] == got and len(got) == 1
    cell = got[0]
    # the truth within three of the measured half widths (fixed seed)
    assert abs(cell["s"] - 0.10) < 3 * 0.5 * (cell["s_hi"] - cell["s_lo"])
    assert r["per_observable"]["p"]["unmeasured"] == [{"N": 4096.0, "rates": [3e-5]}]
    assert r["n_state_points_two_seeds"] == 12
    from bagnold_analysis.report.campaign_markdown import _realisation_section

    text = "\n".join(_realisation_section(r))
    assert f"{100 * cell['s']:.0f} % [{100 * cell['s_lo']:.0f}, {100 * cell['s_hi']:.0f}]" in text
    assert "unmeasured (no state point with two seeds) at N = 4096 at 3e-5" in text


@pytest.fixture(scope="module")
def sizes():
    """N = 4096 (the reference) with N = 1024 and N = 16384 at the state points |x| <= 0.15:
    a finite-size correction p_N = p_inf (1 + 0.3 exp(-L/xi)), one seed."""
    fs = FiniteSize(amplitude=0.3, A=0.3)
    main = realistic_table(LEADING_TRUTH, SMALL, N=4096, finite_size=fs, realisations=None,
                           check_N=16384, check_x=0.15, seed=3)  # fmt: skip
    small = realistic_table(LEADING_TRUTH, SMALL, N=1024, finite_size=fs, realisations=None,
                            seed=4)  # fmt: skip
    return main, small


def test_finite_size_numbers_are_what_the_study_prints(sizes, tmp_path):
    main, small = sizes
    df = rc.union([main, small])
    res = rc.size_numbers(df, 0.35, "given", rc.ref_size(main))
    want = study(df, 0.35)
    assert res["ref_N"] == 4096.0 and res["table_N"] == [1024.0, 4096.0, 16384.0]
    for o in ("p", "sigma"):
        assert res["observables"][o]["amplitude"] == want["observables"][o]["amplitude"]
        assert len(res["observables"][o]["pairs"]) == len(want["observables"][o]["pairs"]) > 0
    assert {s["N"] for s in res["safe"]} == {1024.0, 4096.0, 16384.0, 65536.0}
    # one ratio of the figure by hand: p_1024 / p_4096 at a common state point
    pts = size_ratio_points(res["observables"]["p"]["pairs"], 4096.0)
    pt = next(p for p in pts if p["N"] == 1024.0)
    at = dict(phi=pt["phi"], rate=pt["rate"])
    a = small[np.isclose(small.phi, at["phi"]) & np.isclose(small.rate, at["rate"])].iloc[0]
    b = main[np.isclose(main.phi, at["phi"]) & np.isclose(main.rate, at["rate"])
             & (main.N == 4096)].iloc[0]  # fmt: skip
    assert pt["ratio"] == pytest.approx(a.p / b.p, rel=1e-12)
    assert pt["err"] == pytest.approx(a.p / b.p * np.hypot(a.p_err / a.p, b.p_err / b.p), rel=1e-9)
    # against the truth: at the largest L/xi of N = 1024 the ratio is 1 within its errors (3 sigma)
    far = max((p for p in pts if p["N"] == 1024.0), key=lambda p: p["l_over_xi"])
    assert abs(far["ratio"] - 1) < 3 * far["err"] + 0.3 * np.exp(-far["l_over_xi"])
    assert fig_size_ratio(res, tmp_path / rc.SIZE_FIGURE).exists()


def test_no_pairs_no_figure_and_said_why(sizes, tmp_path):
    main, _ = sizes
    res = rc.size_numbers(main[main.N == 4096], 0.35, "given", 4096.0)
    with pytest.raises(FigureSkipped, match="no state point"):
        fig_size_ratio(res, tmp_path / "x.png")
    from bagnold_analysis.report.campaign_markdown import _pairs_table

    assert _pairs_table(res) == ["No two sizes ran at equal (phi, rate)."]


def test_facts_file_flat_or_refused_by_name(tmp_path):
    good = tmp_path / "facts.json"
    good.write_text(json.dumps({"campaign_cpu_hours": 12.5, "loop_runs": 31, "extra": "x"}))
    f = rc.facts_numbers(good, "facts.json")
    assert f["given"] == {"campaign_cpu_hours": 12.5, "loop_runs": 31}
    assert f["unknown"] == {"extra": "x"}
    from bagnold_analysis.report.campaign_markdown import _facts_section

    text = "\n".join(_facts_section(f))
    assert "| CPU of the campaign, all runs (`campaign_cpu_hours`) | 12.5 CPU-hours |" in text
    assert "(`paper_campaign_cpu_years`) | not given |" in text
    assert "`extra` (not a documented key) | x |" in text
    none = "\n".join(_facts_section(rc.facts_numbers(None)))
    assert none.count("not given") == len(rc.FACTS)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"campaign_cpu_hours": {"grid": 1}}))
    with pytest.raises(AnalysisError, match="campaign_cpu_hours"):
        rc.load_facts(bad)
    bad.write_text("[1, 2]")
    with pytest.raises(AnalysisError, match="flat JSON object"):
        rc.load_facts(bad)


def test_cli_takes_compare_and_facts():
    a = _parser().parse_args(["report", "t.csv", "--out", "o", "--compare", "a.csv",
                              "--compare", "b.csv", "--facts", "f.json"])  # fmt: skip
    assert a.compare == ["a.csv", "b.csv"] and a.facts == "f.json"


def test_campaign_report_numbers_are_what_the_analysis_prints(sizes, tmp_path):
    """End to end on small tables (covariance errors, no systematics, no scan: fast): the
    compared table's fits are fit_scaling's on it, side by side as the records say, the block
    has every section and names its command."""
    main, small = sizes
    main.to_csv(tmp_path / "main.csv", index=False)
    small.to_csv(tmp_path / "small.csv", index=False)
    loaded = read_table(tmp_path / "main.csv")
    nums = report_numbers.compute_numbers(
        loaded, table_arg="main.csv", bootstrap=0, seed=1, workers=1,
        corrections=False, with_scan=False, systematics=False,
    )  # fmt: skip
    nums["campaign"] = campaign_numbers(loaded, "main.csv", nums, bootstrap=0,
                                        compare=(read_table(str(tmp_path / "small.csv")),),
                                        workers=1, systematics=False)  # fmt: skip
    json.dumps(nums, allow_nan=False)
    comp = nums["campaign"]["compare"][0]
    lo, hi = comp["phi_window"]
    for r in comp["leading"]:
        f = fit_scaling(small, r["observable"], "leading", rate_max=r["rate_max"], x_max=0.4,
                        phi_min=lo, phi_max=hi, drop_invalid=True)  # fmt: skip
        assert f.converged == r["converged"]
        if f.converged:
            assert r["phi_J"]["value"] == pytest.approx(f.value("phi_J"), rel=1e-6)
            assert r["left_out"]["finite_size"]["n"] == f.rows["finite_size"]["n"]
    for obs, row in comp["side_by_side"].items():
        a, b = headline(nums["leading"], obs), headline(comp["leading"], obs)
        for n, d in row["diff"].items():
            z = abs(a[n]["value"] - b[n]["value"]) / np.hypot(a[n]["err"], b[n]["err"])
            assert d["z"] == pytest.approx(z, rel=1e-12), (obs, n)
    block = report_markdown.render_markdown(nums)
    for head in ("### Realisation scatter per (N, rate)", "### Finite size over every table",
                 "side by side", "### Campaign facts the analysis cannot compute"):  # fmt: skip
        assert head in block, head
    assert f"--compare {tmp_path / 'small.csv'}" in block.splitlines()[0]
    assert "no facts file given" in block and "not given" in block
    assert "the paper's windows reach 2e-8" in block


def test_every_fact_key_is_documented():
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[1] / "docs" / "analysis.md").read_text()
    for k in rc.FACTS:
        assert f"| `{k}` |" in doc, k


def test_side_by_side_systematic_intervals_meet_when_they_overlap():
    """The N = 4096 report said p's phi_J bands "do not meet" for [0.84152, 0.84193] against
    [0.84071, 0.84207]: it intersected each band with its statistical interval first."""
    from bagnold_analysis.report import campaign as rc

    def record(value, stat, syst, other_syst=(0.0, 1.0)):
        cell = {"value": value, "err": 0.0005, "lo": stat[0], "hi": stat[1],
                "systematic": {"lo": syst[0], "hi": syst[1]}}  # fmt: skip
        rest = {"value": 1.0, "err": 0.1, "lo": 0.9, "hi": 1.1,
                "systematic": {"lo": other_syst[0], "hi": other_syst[1]}}  # fmt: skip
        return {"leading": [{"observable": "p", "acceptable": True, "rate_max": 3e-4,
                             "n_points": 20, "chi2_dof": 1.0, "realisation_term": "measured",
                             "left_out": {}, "phi_J": cell,
                             **{n: dict(rest) for n in rc.SIDE_PARAMS if n != "phi_J"}}]}  # fmt: skip

    a = record(0.84168, (0.84153, 0.84271), (0.84152, 0.84193))
    b = record(0.84198, (0.84194, 0.84374), (0.84071, 0.84207))
    assert rc.side_by_side(a, b)["p"]["diff"]["phi_J"]["bands_meet"] is True
    c = record(0.8450, (0.8445, 0.8455), (0.8440, 0.8460))
    assert rc.side_by_side(a, c)["p"]["diff"]["phi_J"]["bands_meet"] is False


def test_the_finite_size_check_compares_seed_means_as_its_figure_draws(tmp_path):
    """Fig. 17's table and its figure rest on one value per state point and size: the mean over
    the seeds (table.seed_means), not the first seed; the seeds are named; a row of the
    companion's own N in the main table is no finite-size check."""
    from bagnold_analysis.table.load import seed_means

    main = pd.DataFrame(
        [{"N": 4096, "phi": 0.843, "rate": 1e-5, "seed": k, "p": v, "p_err": 1e-5,
          "sigma": v / 10, "sigma_err": 1e-6} for k, v in ((1, 3.0e-4), (2, 3.3e-4), (3, 3.6e-4))]
        + [{"N": 16384, "phi": 0.843, "rate": 1e-5, "seed": 9, "p": 1.0, "p_err": 1.0,
            "sigma": 1.0, "sigma_err": 1.0}]
    )  # fmt: skip
    comp = pd.DataFrame([{"N": 16384, "phi": 0.843, "rate": 1e-5, "seed": 1, "p": 3.4e-4,
                          "p_err": 2e-5, "sigma": 3.4e-5, "sigma_err": 2e-6}])  # fmt: skip
    comp.to_csv(tmp_path / "fss.csv", index=False)
    f = report_numbers.fss_numbers(main, read_table(tmp_path / "fss.csv"))
    (row,) = f["rows"]
    d = row["p"]
    assert (row["N"], row["N_fss"], d["main_seeds"], d["fss_seeds"]) == (4096, 16384, 3, 1)
    assert d["main"] == pytest.approx(3.3e-4) and d["main_err"] == pytest.approx(1e-5 / np.sqrt(3))
    assert d["z"] == pytest.approx((3.4e-4 - 3.3e-4) / np.hypot(2e-5, 1e-5 / np.sqrt(3)))
    s = seed_means(main[main["N"] == 4096], "p")
    assert float(s["mean"].iloc[0]) == d["main"] and int(s["count"].iloc[0]) == 3
    text = "\n".join(report_markdown._fss_markdown(f))
    assert "0.00033 ± 5.8e-06 (3 seeds)" in text and "mean over the seeds" in text


def test_one_report_run_parses_each_table_once(sizes, tmp_path, monkeypatch):
    """The table is read at the edge (the report's writer), once per file, and the sha256 in
    numbers.json is of the bytes it parsed: a run with --fss and --compare parses three files
    three times (it parsed them six times, the companion three)."""
    import hashlib

    from bagnold_analysis.report import writer

    main, small = sizes
    paths = {"main": tmp_path / "main.csv", "fss": tmp_path / "fss.csv",
             "small": tmp_path / "small.csv"}  # fmt: skip
    main[main["N"] != 16384].to_csv(paths["main"], index=False)
    main[main["N"] == 16384].to_csv(paths["fss"], index=False)
    small.to_csv(paths["small"], index=False)
    parses = []
    read_csv = pd.read_csv
    monkeypatch.setattr(pd, "read_csv", lambda *a, **k: parses.append(a) or read_csv(*a, **k))
    monkeypatch.setattr(report_numbers, "with_systematics", lambda f, table: f)  # fast
    nums = writer.write_report(paths["main"], tmp_path / "out", bootstrap=0, workers=1,
                               fss=paths["fss"], compare=(paths["small"],))  # fmt: skip
    assert len(parses) == 3
    digest = {k: hashlib.sha256(p.read_bytes()).hexdigest() for k, p in paths.items()}
    assert nums["table_sha256"] == digest["main"] and nums["fss"]["table_sha256"] == digest["fss"]
    assert nums["campaign"]["compare"][0]["table_sha256"] == digest["small"]
    assert nums["campaign"]["tables"] == [str(paths[k]) for k in ("main", "small", "fss")]
