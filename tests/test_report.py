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
from bagnold_analysis import AnalysisError, agreement
from bagnold_analysis.report import markdown as report_markdown
from bagnold_analysis.report import numbers as report_numbers
from bagnold_analysis.report import writer as report
from bagnold_analysis.scaling.choices import headline, size_inv_z
from bagnold_analysis.table.load import load_table, read_table

ROOT = Path(__file__).resolve().parents[1]
CAMPAIGN = ROOT / "data" / "vot2016-n1024"
TABLE = CAMPAIGN / "table.csv"
TABLE_ARG = "data/vot2016-n1024/table.csv"  # as the report quotes it, from the repository root
FSS_TABLE = CAMPAIGN / "fss_table.csv"
FSS_ARG = "data/vot2016-n1024/fss_table.csv"
REL = agreement.REL  # central values: same code, same table; another CPU's last bits

#: the regression tests run on the shipped table as it is, and perturbed by a relative 1e-12 as
#: another CPU's last bits would perturb it (issue 40): a comparison that holds on one CPU family
#: only fails here, on any machine
VARIANTS = ("as shipped", "perturbed 1e-12")
#: the measured columns of a table (not the state point, its counts or flags)
MEASURED = ("p", "p_err", "sigma", "sigma_err", "mu", "mu_err", "tau_p", "tau_sigma", "B_p",
            "B_p_err", "z", "z_err")  # fmt: skip


def shipped_table(path: Path, variant: str) -> pd.DataFrame:
    """The table at ``path``, as shipped or with its measured columns multiplied by
    1 + 1e-12 * (a fixed normal draw)."""
    table = load_table(path)
    if variant == "as shipped":
        return table
    rng = np.random.default_rng(20261224)
    table = table.copy()
    for c in MEASURED:
        if c in table:
            table[c] = table[c] * (1.0 + 1e-12 * rng.standard_normal(len(table)))
    return table


@pytest.fixture(params=VARIANTS)
def variant(request) -> str:
    return request.param


def _agree(fresh, stored, numbers, what, **kw):
    """Assert that a fresh record agrees with the stored one (:func:`agreement.differences`),
    saying where the stored numbers were made when it does not."""
    diff = agreement.differences(fresh, stored, **kw)
    assert not diff, (f"{what}: " + "; ".join(diff[:5]) + " -- "
                      + agreement.provenance_note(numbers.get("computed_with")))  # fmt: skip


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


def test_finite_size_numbers_are_what_the_analysis_prints(numbers, variant):
    assert numbers["fss"]["table"] == FSS_ARG
    assert numbers["fss"]["table_sha256"] == report_numbers.table_sha256(FSS_TABLE)
    fresh = report_numbers.fss_numbers(shipped_table(TABLE, variant), read_table(FSS_TABLE),
                                       FSS_ARG)  # fmt: skip
    assert fresh["n_compared"] == numbers["fss"]["n_compared"]
    assert fresh["n_beyond_2sigma"] == numbers["fss"]["n_beyond_2sigma"]
    assert len(fresh["rows"]) == len(numbers["fss"]["rows"]) > 0
    _agree(fresh["rows"], numbers["fss"]["rows"], numbers, "fss rows")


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


def test_central_values_are_what_the_analysis_prints(numbers, variant):
    table = shipped_table(TABLE, variant)
    fresh, _, _ = report_numbers.scaling_numbers(table, TABLE_ARG, bootstrap=0, seed=0,
                                                 workers=1, corrections=False,
                                                 systematics=False)  # fmt: skip
    _agree(fresh["phi_window"], numbers["phi_window"], numbers, "phi_window")
    assert fresh["rate_max_grid"] == numbers["rate_max_grid"]
    assert len(fresh["leading"]) == len(numbers["leading"])
    for new, old in zip(fresh["leading"], numbers["leading"], strict=True):
        key = (old["observable"], old["rate_max"])
        assert (new["observable"], new["rate_max"]) == key
        assert new["converged"] == old["converged"], key
        assert new["n_points"] == old["n_points"], key
        _agree(new["chi2_dof"], old["chi2_dof"], numbers, f"{key} chi2_dof")
        for n in report_numbers.LEAD_PARAMS:
            _agree(new[n]["value"], old[n]["value"], numbers, f"{key} {n}")
        # which rows the window left out, and why: what the fit's row rules did
        _agree(new["left_out"], old["left_out"], numbers, f"{key} left_out")
        _agree(new["realisation_term"], old["realisation_term"], numbers, f"{key} realisation")


def test_systematic_intervals_are_what_the_analysis_prints(numbers, variant):
    """The systematic interval of every acceptable leading window (covariance fits of the
    analysis choices: deterministic) is what with_systematics gives from the table."""
    from bagnold_analysis.scaling.fit import fit_scaling
    from bagnold_analysis.scaling.systematics import with_systematics

    table = shipped_table(TABLE, variant)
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
            got = {k: sy["params"][n][k] for k in ("lo", "hi")}
            _agree(got, {k: want[k] for k in ("lo", "hi")}, numbers, f"{old['rate_max']} {n}")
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


def test_bagnold_and_hardcore_are_what_the_analysis_prints(numbers, variant):
    table = shipped_table(TABLE, variant)
    b = report_numbers.bagnold_numbers(table, numbers["bagnold"]["phi_J_used"])
    old = numbers["bagnold"]
    _agree(b["per_phi"], old["per_phi"], numbers, "bagnold per_phi")
    for k in ("I_min", "I_max", "I_min_below_phi_J", "I_max_below_phi_J"):
        _agree(b[k], old[k], numbers, k)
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
                    _agree(new[k], v, numbers, f"{law} {k}")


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


def differences(fresh, shipped) -> list[str]:
    """Where two numbers.json differ beyond the bootstrap's own reproducibility: floats to 1e-4
    relative (a whole regeneration: bootstrap replicas and the fits of the analysis choices);
    interval ends, errors, modes and systematic intervals to half the shipped error (a degenerate
    fit's replicas can land elsewhere on a flat valley after a last-bit difference in floating
    point, moving a percentile by a fraction of the interval); mode weights to 0.1; z against
    Table I to 0.5; a fit's message and a rejected variant's why (prose quoting those errors, or
    the condition number of a singular Jacobian, which is noise) not at all; everything else
    exactly (:func:`agreement.differences`).

    Numbers made on a CPU of another family (``computed_with``) differ more where the surface is
    flat, and only there: measured between an AVX2 and an AVX-512 machine on the N = 4096 report,
    the bootstrap intervals of corrections fits whose omega/z is not resolved moved by up to an
    error, the z's built from bootstrap errors by up to 0.3, and one of the scan's 48 covariance
    fits converged on one CPU only. Across families those intervals are not compared (their
    central values are) and a scan count agrees to one window.

    A z built from bootstrap errors (a verdict's max_z, a side-by-side comparison's z) agrees to
    0.5 on any CPU: two regenerations of the N = 4096 report on one machine gave 17 of them apart
    by up to 0.16 (the corrections fits of sigma, whose replicas spread along a flat valley),
    with every central value within 1e-4."""
    same_family = _same_family(shipped.get("computed_with"))
    if not same_family:
        fresh, shipped = _cross_family(fresh), _cross_family(shipped)
    absolute = {"weight": 0.1, "z_vs_table_I": 0.5, "z": 0.5, "max_z": 0.5}
    if not same_family:
        absolute |= {"n_converged": 1, "n_acceptable": 1}
    return agreement.differences(fresh, shipped, rel=1e-4, band=0.5, absolute=absolute,
                                 skip=("message", "why", "computed_with"))  # fmt: skip


def _same_family(stored: dict | None) -> bool:
    here = agreement.computed_with()["cpu"]
    return bool(stored) and stored["cpu"]["numpy_simd"] == here["numpy_simd"]


def _cross_family(numbers: dict) -> dict:
    """numbers.json without the interval ends of the corrections fits whose omega/z is not
    resolved (their central values stay), and its scan's counts as floats (compared to one)."""
    import copy

    n = copy.deepcopy(numbers)
    for r in n.get("corrections", []):
        if r.get("correction_resolved") is False:
            for name in report_numbers.CORR_PARAMS:
                if isinstance(r.get(name), dict):
                    r[name] = {"value": r[name].get("value")}
            r.pop("z_vs_table_I", None)
    for k in ("n_converged", "n_acceptable"):
        if k in n.get("scan", {}):
            n["scan"][k] = float(n["scan"][k])
    return n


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
#: the measured correlation lengths (issue 42): data/xi's tables, attached to the campaign's rows
N4096_XI_ARGS = ("data/xi/table-n4096.csv", "data/xi/table-n16384.csv")
N4096_COMMAND = (f"bagnold-analysis report {N4096_ARG} --out data/vot2016-n4096 --bootstrap 100 "
                 f"--seed 1 --fss {N4096_FSS_ARG} --compare {TABLE_ARG} --facts {N4096_FACTS_ARG} "
                 + "".join(f"--xi {x} " for x in N4096_XI_ARGS) + "--readme README.md")  # fmt: skip


def _with_xi(table):
    """The campaign's table as the report fits it: the measured xi attached at its state points."""
    from bagnold_analysis.table.load import load_table
    from bagnold_analysis.table.measured_xi import attach

    return attach(table, [load_table(ROOT / x) for x in N4096_XI_ARGS], N4096_XI_ARGS)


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
    assert [t["table"] for t in n["xi"]["tables"]] == list(N4096_XI_ARGS)
    for t in n["xi"]["tables"]:
        assert t["sha256"] == report_numbers.table_sha256(ROOT / t["table"]), t["table"]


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


def test_4096_central_values_are_what_the_analysis_prints(numbers_4096, variant):
    table = _with_xi(shipped_table(N4096 / "table.csv", variant))
    fresh, _, _ = report_numbers.scaling_numbers(table, N4096_ARG, bootstrap=0, seed=0, workers=1,
                                                 corrections=False, systematics=False)  # fmt: skip
    assert fresh["rate_max_grid"] == numbers_4096["rate_max_grid"]
    for new, old in zip(fresh["leading"], numbers_4096["leading"], strict=True):
        key = (old["observable"], old["rate_max"])
        assert new["converged"] == old["converged"] and new["n_points"] == old["n_points"], key
        _agree(new["left_out"], old["left_out"], numbers_4096, f"{key} left_out")
        for n in report_numbers.LEAD_PARAMS:
            _agree(new[n]["value"], old[n]["value"], numbers_4096, f"{key} {n}")


def test_4096_realisations_and_finite_size_are_what_the_analysis_prints(numbers_4096, variant):
    from bagnold_analysis.report import campaign as rc

    c = numbers_4096["campaign"]
    main = _with_xi(shipped_table(N4096 / "table.csv", variant))
    df = rc.union([main, shipped_table(TABLE, variant), shipped_table(N4096_FSS, variant)])
    real = json.loads(json.dumps(rc.realisation_numbers(df)))
    _agree(real, c["realisations"], numbers_4096, "realisations")
    inv_z, how = size_inv_z(headline(numbers_4096["leading"], "p"))
    fs = json.loads(json.dumps(rc.size_numbers(df, inv_z, how, rc.ref_size(main))))
    _agree(fs, c["finite_size"], numbers_4096, "finite_size")


def test_4096_measured_xi_is_what_the_analysis_prints(numbers_4096, variant):
    """The report's measured-xi part (issue 42) is :func:`.report.xi.xi_numbers` of the shipped
    tables: the state points, the power law near phi_J, the plateaus, the pairs, the rule row by
    row."""
    from bagnold_analysis.report.xi import xi_numbers
    from bagnold_analysis.table.load import TableFile

    xi = [TableFile(x, shipped_table(ROOT / x, variant), "") for x in N4096_XI_ARGS]
    main = _with_xi(shipped_table(N4096 / "table.csv", variant))
    fresh = json.loads(json.dumps(xi_numbers(main, xi, numbers_4096), allow_nan=False))
    old = {k: v for k, v in numbers_4096["xi"].items() if k not in ("tables", "not_drawn")}
    _agree({k: v for k, v in fresh.items() if k != "tables"}, old, numbers_4096, "xi")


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
        _agree(got, want, shipped, key)


@pytest.mark.slow
def test_4096_full_regeneration_reproduces_the_report(numbers_4096, tmp_path, monkeypatch):
    """The whole N = 4096 command (both campaigns' fits with their bootstraps and systematic
    variants, the scan, the figures): 10-20 minutes on 2 cores."""
    monkeypatch.chdir(ROOT)
    report.write_report(N4096_ARG, tmp_path, bootstrap=numbers_4096["bootstrap"],
                        seed=numbers_4096["seed"], report=tmp_path / "none.md", fss=N4096_FSS_ARG,
                        compare=(TABLE_ARG,), facts=N4096_FACTS_ARG, xi=N4096_XI_ARGS)  # fmt: skip
    fresh = json.loads((tmp_path / "numbers.json").read_text())
    fresh["readme"] = numbers_4096["readme"]  # the shipped run also rewrote the README's table
    assert differences(fresh, numbers_4096) == []
