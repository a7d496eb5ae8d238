"""The shipped campaign cannot go stale (issue 19): its table is its store's, its REPORT.md numbers
are what the current analysis prints.

Fast (default suite): the shipped table equals ``bagnoldwf table`` of the shipped store; numbers.json
was made from this very table (sha256); REPORT.md's generated block is
``report_markdown.render_markdown`` of numbers.json; and the deterministic part of numbers.json
that needs no bootstrap (every fit's central value, chi2 and point count, the Bagnold plateau and
I range, the hard-core laws) is recomputed from the table and compared. Slow (``pytest -m slow``):
the whole command, bootstrap and scan included, regenerates the block exactly.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from bagnold_analysis import AnalysisError, report, report_markdown, report_numbers
from bagnold_analysis.table import load_table

ROOT = Path(__file__).resolve().parents[1]
CAMPAIGN = ROOT / "data" / "vot2016-n1024"
TABLE = CAMPAIGN / "table.csv"
TABLE_ARG = "data/vot2016-n1024/table.csv"  # as the report quotes it, from the repository root
FSS_TABLE = CAMPAIGN / "fss_table.csv"
FSS_ARG = "data/vot2016-n1024/fss_table.csv"
REL = 1e-6  # central values: same code, same table; only summation order may differ


@pytest.fixture(scope="module")
def numbers() -> dict:
    return json.loads((CAMPAIGN / "numbers.json").read_text())


def test_shipped_table_is_the_stores_table():
    from bagnoldwf.campaign.table import table

    fresh = table(CAMPAIGN / "store")
    shipped = pd.read_csv(TABLE)
    assert list(fresh.columns) == list(shipped.columns)
    fresh = pd.read_csv(pd.io.common.StringIO(fresh.to_csv(index=False)))  # same dtypes as read
    pd.testing.assert_frame_equal(fresh, shipped, check_exact=False, rtol=1e-12)


def test_shipped_finite_size_table_is_its_stores_table():
    from bagnoldwf.campaign.table import table

    fresh = table(CAMPAIGN / "fss")
    fresh = pd.read_csv(pd.io.common.StringIO(fresh.to_csv(index=False)))
    pd.testing.assert_frame_equal(fresh, pd.read_csv(FSS_TABLE), check_exact=False, rtol=1e-12)


def test_finite_size_numbers_are_what_the_analysis_prints(numbers):
    assert numbers["fss"]["table"] == FSS_ARG
    assert numbers["fss"]["table_sha256"] == report_numbers.table_sha256(FSS_TABLE)
    fresh = report_numbers.fss_numbers(load_table(TABLE), FSS_TABLE, FSS_ARG)
    assert fresh["n_compared"] == numbers["fss"]["n_compared"]
    assert fresh["n_beyond_2sigma"] == numbers["fss"]["n_beyond_2sigma"]
    assert len(fresh["rows"]) == len(numbers["fss"]["rows"]) > 0
    for new, old in zip(fresh["rows"], numbers["fss"]["rows"], strict=True):
        assert (new["phi"], new["rate"]) == (old["phi"], old["rate"])
        for o in ("p", "sigma"):
            for k, v in old[o].items():
                assert _close(new[o][k], v, REL), (new["phi"], new["rate"], o, k)


def test_numbers_were_made_from_the_shipped_table(numbers):
    assert numbers["table_sha256"] == report_numbers.table_sha256(TABLE), (
        "table.csv changed since numbers.json was written: rerun "
        f"bagnold-analysis report {TABLE_ARG} --out data/vot2016-n1024 --bootstrap "
        f"{numbers['bootstrap']} --seed {numbers['seed']}"
    )
    assert numbers["table"] == TABLE_ARG
    assert numbers["bootstrap"] >= 100


def test_report_block_is_the_rendered_numbers(numbers):
    text = (CAMPAIGN / "REPORT.md").read_text()
    assert report.extract_block(text) == report_markdown.render_markdown(numbers)
    assert (CAMPAIGN / "numbers.md").read_text() == report_markdown.render_markdown(numbers)
    assert sorted(p.name for p in CAMPAIGN.glob("fig*.png")) == sorted(numbers["figures"])


def test_the_1024_report_no_longer_writes_the_readme(numbers):
    """Since issue 31 the README's Results quote the N = 4096 campaign (below)."""
    assert numbers["readme"] is None
    assert "--readme" not in report_markdown.render_markdown(numbers).splitlines()[0]


def _close(a, b, rel=REL):
    if a is None or b is None:
        return a is None and b is None
    return bool(np.isclose(a, b, rtol=rel, atol=0))


def test_central_values_are_what_the_analysis_prints(numbers):
    table = load_table(TABLE)
    fresh, _, _ = report_numbers.scaling_numbers(table, TABLE_ARG, bootstrap=0, seed=0,
                                                 workers=1, corrections=False,
                                                 systematics=False)  # fmt: skip
    assert fresh["phi_window"] == pytest.approx(numbers["phi_window"], rel=REL)
    assert fresh["rate_max_grid"] == numbers["rate_max_grid"]
    assert len(fresh["leading"]) == len(numbers["leading"])
    for new, old in zip(fresh["leading"], numbers["leading"], strict=True):
        key = (old["observable"], old["rate_max"])
        assert (new["observable"], new["rate_max"]) == key
        assert new["converged"] == old["converged"], key
        assert new["n_points"] == old["n_points"], key
        assert _close(new["chi2_dof"], old["chi2_dof"], 1e-4), key
        for n in report_numbers.LEAD_PARAMS:
            assert _close(new[n]["value"], old[n]["value"], 1e-4), (key, n)
        # which rows the window left out, and why: what the fit's row rules did
        assert new["left_out"] == old["left_out"], key
        assert new["realisation_term"] == old["realisation_term"], key


def test_systematic_intervals_are_what_the_analysis_prints(numbers):
    """The systematic interval of every acceptable leading window (covariance fits of the
    analysis choices: deterministic) is what with_systematics gives from the table."""
    from bagnold_analysis.fit import fit_scaling
    from bagnold_analysis.systematics import with_systematics

    table = load_table(TABLE)
    lo, hi = numbers["phi_window"]
    done = 0
    for old in numbers["leading"]:
        if not old["acceptable"]:
            continue
        f = fit_scaling(table, old["observable"], "leading", rate_max=old["rate_max"],
                        x_max=numbers["x_max"], phi_min=lo, phi_max=hi, drop_invalid=True)  # fmt: skip
        sy = with_systematics(f, table).systematics
        assert sy["n_acceptable"] == old["systematic"]["n_acceptable"]
        for n in report_numbers.LEAD_PARAMS:
            want = old[n]["systematic"]
            assert _close(sy["params"][n]["lo"], want["lo"], 1e-4), (old["rate_max"], n)
            assert _close(sy["params"][n]["hi"], want["hi"], 1e-4), (old["rate_max"], n)
        done += 1
    assert done >= 2


def test_one_drift_verdict_per_scan_naming_its_errors(numbers):
    """Issue 27: one verdict per form, on the acceptable windows' bootstrap errors, saying so;
    the window scan of the figures gives none of its own."""
    for key in ("leading_verdict", "corrections_verdict"):
        assert "bootstrap" in numbers[key]["errors"] or "no acceptable" in numbers[key]["errors"]
    assert "summary" not in numbers["scan"]
    block = report_markdown.render_markdown(numbers)
    assert block.count("The drift verdict (") == 1
    assert "NOT self-consistent" not in block.split("### Window scan")[1]


def test_bagnold_and_hardcore_are_what_the_analysis_prints(numbers):
    table = load_table(TABLE)
    b = report_numbers.bagnold_numbers(table, numbers["bagnold"]["phi_J_used"])
    old = numbers["bagnold"]
    assert b["per_phi"] == [
        {k: (pytest.approx(v, rel=REL) if isinstance(v, float) else v) for k, v in r.items()}
        for r in old["per_phi"]
    ]
    for k in ("I_min", "I_max", "I_min_below_phi_J", "I_max_below_phi_J"):
        assert _close(b[k], old[k]), k
    hc, _ = report_numbers.hardcore_numbers(table, TABLE_ARG)
    assert hc["determined"] == numbers["hardcore"]["determined"]
    if hc["determined"]:
        for law in ("dilatancy", "friction_phi", "friction_rate"):
            new, was = hc[law], numbers["hardcore"][law]
            assert new["n_points"] == was["n_points"], law
            assert new["converged"] == was["converged"], law
            if not was["converged"]:  # undetermined: no digits to compare (issue 30)
                assert new["undetermined"] == was["undetermined"], law
                continue
            for k, v in was.items():
                if isinstance(v, float) and not k.endswith("_err"):
                    assert _close(new[k], v, 1e-4), (law, k)


def _unconverged(numbers):
    """Every fit and law of numbers.json that did not converge."""
    fits = [r for k in ("leading", "corrections") for r in numbers.get(k, []) if not r["converged"]]
    hc = numbers["hardcore"]
    laws = [hc[k] for k in ("dilatancy", "friction_phi", "friction_rate")
            if hc.get("determined") and not hc[k]["converged"]]  # fmt: skip
    return fits, laws


def test_nothing_undetermined_carries_digits(numbers):
    """A fit that did not converge lands anywhere on its flat valley, differently on another CPU
    (issue 30): numbers.json holds no value for it and the report prints none."""
    fits, laws = _unconverged(numbers)
    for r in fits:
        names = (
            report_numbers.CORR_PARAMS
            if r["model"] == "corrections"
            else report_numbers.LEAD_PARAMS
        )
        assert all(set(r[n].values()) == {None} for n in names), r
    for d in laws:
        assert d["chi2_dof"] is None and d["undetermined"], d["law"]
        assert all(d[n] is None and d[f"{n}_err"] is None for n in d["undetermined"]), d["law"]
    block = report_markdown.render_markdown(numbers)
    for d in laws:
        line = next(x for x in block.splitlines() if f"(Fig. {_FIG[d['law']]})" in x)
        assert "undetermined" in line, line
        law = line.split(f"(Fig. {_FIG[d['law']]}):", 1)[1].split("Paper:")[0]
        assert not re.search(r"= -?\d", re.sub(r"\bn = \d+", "", law)), line  # n: a count


_FIG = {"dilatancy": 15, "friction_phi": 16, "friction_rate": 14}


def test_render_and_replace_block_round_trip(numbers):
    block = report_markdown.render_markdown(numbers)
    text = f"# title\n\nprose\n{report.BEGIN}\nold numbers\n{report.END}\nmore prose\n"
    new = report.replace_block(text, block)
    assert new.startswith("# title\n\nprose\n") and new.endswith(f"{report.END}\nmore prose\n")
    assert report.extract_block(new) == block
    with pytest.raises(AnalysisError):
        report.replace_block("no markers", block)


def test_rate_max_grid_leaves_three_rates():
    t = pd.DataFrame({"rate": [1e-3, 1e-4, 1e-5, 1e-6] * 2, "phi": [0.84] * 4 + [0.85] * 4})
    assert report_numbers.rate_max_grid(t.assign(p=1.0, p_err=0.1, sigma=1.0,
                                                  sigma_err=0.1)) == [1e-3, 1e-4]  # fmt: skip


def differences(fresh, shipped, path="") -> list[str]:
    """Where two numbers.json differ beyond the bootstrap's own reproducibility: central values to
    REL; interval ends and errors to half the shipped error (a degenerate fit's replicas can land
    elsewhere on a flat valley after a last-bit difference in floating point, moving a percentile
    by a fraction of the interval); z against Table I to 0.5; a fit's message (prose quoting those
    errors) not at all; everything else exactly."""
    out = []
    if isinstance(shipped, dict):
        if not isinstance(fresh, dict) or set(fresh) != set(shipped):
            return [f"{path}: keys differ"]
        for k, v in shipped.items():
            band = {"value", "lo", "hi", "err"} <= set(shipped)
            if band and k in ("without", "modes", "systematic"):
                out += _band_differences(fresh[k], v, shipped["err"], f"{path}/{k}")
            elif band and k != "value":
                e = shipped["err"]
                tol = 0.5 * e if e else 0.0
                a = fresh[k]
                if (a is None) != (v is None) or (
                    v is not None and abs(a - v) > tol + REL * abs(v)
                ):
                    out.append(f"{path}/{k}: {a} != {v} (tolerance {tol:.2g})")
            elif k == "message":  # prose that quotes the errors compared above
                continue
            elif path.endswith("z_vs_table_I") and v is not None:
                if fresh[k] is None or abs(fresh[k] - v) > 0.5:
                    out.append(f"{path}/{k}: {fresh[k]} != {v}")
            else:
                out += differences(fresh[k], v, f"{path}/{k}")
        return out
    if isinstance(shipped, list):
        if not isinstance(fresh, list) or len(fresh) != len(shipped):
            return [f"{path}: lengths differ"]
        for i, (a, b) in enumerate(zip(fresh, shipped, strict=True)):
            out += differences(a, b, f"{path}[{i}]")
        return out
    if isinstance(shipped, float) and isinstance(fresh, float):
        return (
            []
            if np.isclose(fresh, shipped, rtol=1e-4, atol=0)
            else [f"{path}: {fresh} != {shipped}"]
        )
    return [] if fresh == shipped else [f"{path}: {fresh!r} != {shipped!r}"]


def _band_differences(fresh, shipped, err, path) -> list[str]:
    """The interval without the realisation term, the modes and the systematic interval of a
    parameter: numbers to half the shipped error (bootstrap replicas and the fits of the
    analysis choices sit on the same flat valleys), mode weights to 0.1, counts exactly."""
    if (fresh is None) != (shipped is None):
        return [f"{path}: {fresh!r} != {shipped!r}"]
    if shipped is None:
        return []
    if isinstance(shipped, list):
        if len(fresh) != len(shipped):
            return [f"{path}: {len(fresh)} modes != {len(shipped)}"]
        return [d for i, (a, b) in enumerate(zip(fresh, shipped, strict=True))
                for d in _band_differences(a, b, err, f"{path}[{i}]")]  # fmt: skip
    out = []
    for k, v in shipped.items():
        a = fresh.get(k)
        tol = 0.1 if k == "weight" else (0.5 * err if err else 0.0)
        if k == "n" or v is None or a is None:
            if a != v:
                out.append(f"{path}/{k}: {a} != {v}")
        elif abs(a - v) > tol + REL * abs(v):
            out.append(f"{path}/{k}: {a} != {v} (tolerance {tol:.2g})")
    return out


def test_differences_sees_a_moved_value(numbers):
    import copy

    moved = copy.deepcopy(numbers)
    assert differences(moved, numbers) == []
    moved["leading"][0]["beta"]["value"] *= 1.01
    moved["bagnold"]["n_plateau_phi"] += 1
    assert len(differences(moved, numbers)) == 2


@pytest.mark.slow
def test_full_regeneration_reproduces_the_report(numbers, tmp_path, monkeypatch):
    """The whole command (bootstrap, scan, figures): 2-3 minutes on 2 cores."""
    monkeypatch.chdir(ROOT)
    fresh = report.write_report(TABLE_ARG, tmp_path, bootstrap=numbers["bootstrap"],
                                seed=numbers["seed"], report=tmp_path / "none.md",
                                fss=FSS_ARG)  # fmt: skip
    fresh = json.loads((tmp_path / "numbers.json").read_text())
    assert differences(fresh, numbers) == []


# ----------------------------------------------------------------------------- the N = 4096 campaign

N4096 = ROOT / "data" / "vot2016-n4096"
N4096_ARG = "data/vot2016-n4096/table.csv"
N4096_FSS = N4096 / "fss16384_table.csv"  #: the N = 16384 chain at phi 0.843
N4096_FSS_ARG = "data/vot2016-n4096/fss16384_table.csv"
N4096_FACTS_ARG = (
    "data/vot2016-n4096/facts.json"  #: bagnoldwf facts data/vot2016-n4096/store --flat
)
N4096_COMMAND = (f"bagnold-analysis report {N4096_ARG} --out data/vot2016-n4096 --bootstrap 100 "
                 f"--seed 1 --fss {N4096_FSS_ARG} --compare {TABLE_ARG} --facts {N4096_FACTS_ARG} "
                 "--readme README.md")  # fmt: skip


@pytest.fixture(scope="module")
def numbers_4096() -> dict:
    return json.loads((N4096 / "numbers.json").read_text())


def test_4096_numbers_were_made_from_the_shipped_tables(numbers_4096):
    n = numbers_4096
    assert n["table"] == N4096_ARG
    assert n["table_sha256"] == report_numbers.table_sha256(N4096 / "table.csv"), (
        f"data/vot2016-n4096/table.csv changed since its numbers.json was written: rerun {N4096_COMMAND}"
    )
    assert n["fss"]["table"] == N4096_FSS_ARG
    assert n["fss"]["table_sha256"] == report_numbers.table_sha256(N4096_FSS)
    comp = n["campaign"]["compare"][0]
    assert comp["table"] == TABLE_ARG and comp["table_sha256"] == report_numbers.table_sha256(TABLE)
    assert n["bootstrap"] >= 100 and n["readme"] == "README.md"  # the README's Results


def test_readme_results_table_is_the_rendered_4096_numbers(numbers_4096):
    """The README's Results table and headline figure are the N = 4096 campaign's (issue 31)."""
    text = (ROOT / "README.md").read_text()
    block = report.extract_block(text, report.README_BEGIN, report.README_END)
    assert block == report_markdown.render_summary(numbers_4096)
    assert "data/vot2016-n4096/table.csv" in block.splitlines()[0]
    assert "data/vot2016-n4096/fig05_collapse_leading.png" in text
    assert "fig05_collapse_leading.png" in numbers_4096["figures"]


def test_4096_report_block_is_the_rendered_numbers(numbers_4096):
    text = (N4096 / "REPORT.md").read_text()
    block = report_markdown.render_markdown(numbers_4096)
    assert report.extract_block(text) == block
    assert block.splitlines()[0].startswith(f"_Generated by `{N4096_COMMAND}`")
    assert (N4096 / "numbers.md").read_text() == block
    assert sorted(p.name for p in N4096.glob("fig*.png")) == sorted(numbers_4096["figures"])


def test_4096_central_values_are_what_the_analysis_prints(numbers_4096):
    table = load_table(N4096 / "table.csv")
    fresh, _, _ = report_numbers.scaling_numbers(table, N4096_ARG, bootstrap=0, seed=0, workers=1,
                                                 corrections=False, systematics=False)  # fmt: skip
    assert fresh["rate_max_grid"] == numbers_4096["rate_max_grid"]
    for new, old in zip(fresh["leading"], numbers_4096["leading"], strict=True):
        key = (old["observable"], old["rate_max"])
        assert new["converged"] == old["converged"] and new["n_points"] == old["n_points"], key
        assert _same(new["left_out"], old["left_out"]), key
        for n in report_numbers.LEAD_PARAMS:
            assert _close(new[n]["value"], old[n]["value"], 1e-4), (key, n)


def _same(a, b) -> bool:
    """Nested records equal, their floats to 1e-9 (a fit's last bits move with its path)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, float) and isinstance(b, float):
        return a == pytest.approx(b, rel=1e-9, nan_ok=True)
    return a == b


def test_4096_realisations_and_finite_size_are_what_the_analysis_prints(numbers_4096):
    from bagnold_analysis import report_campaign as rc

    c = numbers_4096["campaign"]
    main = load_table(N4096 / "table.csv")
    df = rc.union([main, load_table(TABLE), load_table(N4096_FSS)])
    assert json.loads(json.dumps(rc.realisation_numbers(df))) == c["realisations"]
    inv_z, how = rc.size_inv_z(rc.narrowest(numbers_4096["leading"], "p"))
    fs = rc.size_numbers(df, inv_z, how, rc.ref_size(main))
    old = c["finite_size"]
    assert fs["inv_z"] == pytest.approx(old["inv_z"], rel=REL) and fs["A"] == pytest.approx(
        old["A"]
    )
    for o in ("p", "sigma"):
        new, was = fs["observables"][o], old["observables"][o]
        assert new["amplitude"]["source"] == was["amplitude"]["source"]
        assert len(new["pairs"]) == len(was["pairs"]) == new["n_pairs_with_ref"]
        onset, was_onset = new["agreement"]["onset"], was["agreement"]["onset"]
        assert (onset is None and was_onset is None) or onset == pytest.approx(was_onset, rel=REL)
    assert fs["safe_rate"] == pytest.approx(old["safe_rate"], rel=REL)


def test_4096_facts_are_what_the_shipped_store_says():
    """The facts the N = 4096 report quotes are `bagnoldwf facts data/vot2016-n4096/store --flat`
    of the shipped store (the priced paper's campaign aside: it follows this machine's cost
    model)."""
    from bagnoldwf.campaign import facts

    shipped = json.loads((ROOT / N4096_FACTS_ARG).read_text())
    fresh = facts.flat(facts.campaign_facts(N4096 / "store", with_paper=False))
    for key in ("campaign_cpu_hours", "n_runs", "grid_runs", "grid_cpu_hours", "loop_runs",
                "loop_cpu_hours", "loop_steps", "uniform_equivalent_runs",
                "uniform_equivalent_cpu_hours", "loop_vs_uniform", "notes"):  # fmt: skip
        want, got = shipped.get(key), fresh.get(key)
        if isinstance(want, float):
            assert got == pytest.approx(want), key
        else:
            assert got == want, key


@pytest.mark.slow
def test_4096_full_regeneration_reproduces_the_report(numbers_4096, tmp_path, monkeypatch):
    """The whole N = 4096 command (both campaigns' fits with their bootstraps and systematic
    variants, the scan, the figures): 10-20 minutes on 2 cores."""
    monkeypatch.chdir(ROOT)
    report.write_report(N4096_ARG, tmp_path, bootstrap=numbers_4096["bootstrap"],
                        seed=numbers_4096["seed"], report=tmp_path / "none.md", fss=N4096_FSS_ARG,
                        compare=(TABLE_ARG,), facts=N4096_FACTS_ARG)  # fmt: skip
    fresh = json.loads((tmp_path / "numbers.json").read_text())
    fresh["readme"] = numbers_4096["readme"]  # the shipped run also rewrote the README's table
    assert differences(fresh, numbers_4096) == []
