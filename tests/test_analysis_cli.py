"""bagnold-analysis: JSON contracts and exit codes."""

import json

import pytest
from bagnold_analysis.cli import main
from bagnold_analysis.validation.synthetic import synthetic_table

KEYS = "phi_J phi_J_err q q_err inv_znu inv_znu_err beta beta_err y y_err chi2_dof n_points converged".split()


@pytest.fixture(scope="module")
def csv(tmp_path_factory):
    path = tmp_path_factory.mktemp("t") / "table.csv"
    synthetic_table(seed=31).drop(columns=["mu", "mu_err"]).to_csv(path, index=False)
    return str(path)


def test_fit_json(csv, capsys):
    rc = main(["fit", csv, "--observable", "p", "--model", "corrections", "--rate-max", "1e-4",
               "--x-max", "0.4", "--json"])  # fmt: skip
    d = json.loads(capsys.readouterr().out)
    assert rc == 0 and d["converged"] is True
    assert set(KEYS + ["omega_z", "omega_z_err"]) <= set(d)


def test_scan_json_is_a_list_with_windows(csv, capsys):
    rc = main(["scan", csv, "--observable", "p", "--model", "leading", "--rate-max",
               "1e-4,1e-5,1e-6", "--x-max", "0.2,0.4", "--json"])  # fmt: skip
    cap = capsys.readouterr()
    entries = json.loads(cap.out)
    assert rc == 0 and isinstance(entries, list) and len(entries) == 6
    assert {(e["rate_max"], e["x_max"]) for e in entries} == {
        (r, x) for r in (1e-4, 1e-5, 1e-6) for x in (0.2, 0.4)
    }
    assert all(set(KEYS) <= set(e) for e in entries)
    assert "NOT self-consistent" in cap.err  # the verdict goes to stderr


def test_hardcore_json(tmp_path, capsys):
    path = tmp_path / "c.csv"
    synthetic_table(kind="crossover", x_sample_max=None, seed=3).to_csv(path, index=False)
    assert main(["hardcore", str(path), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert {"dilatancy", "friction_phi", "friction_rate"} == set(d)
    assert "a" in d["dilatancy"] and d["dilatancy"]["rule"]


def test_bad_input_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("phi,rate,p\n0.84,1e-5,0.1\n")
    assert main(["fit", str(bad), "--json"]) == 2
    assert "sigma_err" in capsys.readouterr().err
    assert main(["fit", str(tmp_path / "missing.csv")]) == 2


def test_not_converged_exits_1_with_json(csv, capsys):
    rc = main(["fit", csv, "--model", "corrections", "--rate-max", "2e-8", "--json"])
    d = json.loads(capsys.readouterr().out)
    assert rc == 1 and d["converged"] is False and d["phi_J_err"] is None


def test_figures_written(tmp_path, csv, capsys):
    out = tmp_path / "figs"
    assert main(["figures", csv, "--out", str(out), "--no-scan", "--json"]) == 0
    paths = json.loads(capsys.readouterr().out)["figures"]
    assert len(paths) >= 6 and all((out / p.split("/")[-1]).stat().st_size > 5000 for p in paths)


def test_fit_bootstrap_json_has_intervals_for_everything(csv, capsys):
    rc = main(["fit", csv, "--model", "corrections", "--rate-max", "1e-4", "--bootstrap", "16",
               "--seed", "2", "--workers", "1", "--json"])  # fmt: skip
    d = json.loads(capsys.readouterr().out)
    assert rc == 0 and d["errors"] == "bootstrap" and d["bootstrap"]["n"] == 16
    for k in ("phi_J", "q", "inv_znu", "omega_z", "beta", "y", "omega_nu", "a", "b"):
        assert None not in (d[k], d[f"{k}_err"], d[f"{k}_lo"], d[f"{k}_hi"]), k
    assert {"converged", "acceptable", "correction_resolved", "p_accept"} <= set(d)
    assert d["phi_min"] is not None and d["phi_max"] is not None  # the paper-like phi window


# ----------------------------------------------------------------------------- issues 27, 29, 30


def test_fit_of_a_directory_is_refused_by_name(tmp_path, capsys):
    """issue 30 item 8: an IsADirectoryError traceback before."""
    assert main(["fit", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "is a directory" in err and str(tmp_path) in err and "Traceback" not in err


def test_a_skipped_bootstrap_says_so_and_why(csv, capsys):
    """issue 30 item 12: a fit that does not converge printed "errors: covariance"."""
    rc = main(["fit", csv, "--model", "corrections", "--rate-max", "2e-8", "--bootstrap", "8",
               "--quiet"])  # fmt: skip
    out = capsys.readouterr().out
    assert rc == 1
    assert "errors: none (bootstrap of 8 replicas skipped: the fit did not converge" in out
    assert main(["fit", csv, "--rate-max", "2e-8", "--bootstrap", "8", "--json", "--quiet"]) == 1
    d = json.loads(capsys.readouterr().out)
    assert d["errors"] == "none" and "skipped" in d["bootstrap_skipped"]


def test_progress_goes_to_stderr_in_lines_and_quiet_silences_it(csv, capsys):
    """issue 29 item 4: whole lines in a file or pipe (a bar in a terminal), nothing with
    --quiet; stdout keeps exactly its one JSON document."""
    args = ["fit", csv, "--rate-max", "1e-5", "--x-max", "0.3", "--bootstrap", "16", "--workers",
            "1", "--systematics", "off", "--json"]  # fmt: skip
    assert main(args) == 0
    cap = capsys.readouterr()
    json.loads(cap.out)
    lines = [ln for ln in cap.err.splitlines() if ln.startswith("bootstrap")]
    assert lines and lines[-1] == "bootstrap: 16/16" and "\r" not in cap.err
    assert main([*args, "--quiet"]) == 0
    assert "bootstrap" not in capsys.readouterr().err


def test_progress_draws_a_bar_in_a_terminal():
    import io

    from bagnold_analysis.cli import Progress

    class Tty(io.StringIO):
        def isatty(self):
            return True

    s = Tty()
    bar = Progress(s)
    for k in range(1, 5):
        bar(k, 4, "scan windows")
    assert s.getvalue().count("\r") == 4 and s.getvalue().endswith("4/4\n")


def test_fit_text_quotes_the_systematic_interval_and_the_rows(csv, capsys):
    assert main(["fit", csv, "--rate-max", "1e-5", "--x-max", "0.3", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "systematic [" in out and "systematic: one at a time" in out
    assert "rows: 0 with unconverged errors left out" in out and "realisation term" in out


def test_finite_size_command(tmp_path, capsys):
    from bagnold_analysis.validation.synthetic import FiniteSize, realistic_table

    t = realistic_table(seed=2, realisations=None, check_N=4096, check_x=0.3,
                        finite_size=FiniteSize(amplitude=0.5, A=0.5))  # fmt: skip
    path = tmp_path / "t.csv"
    t.to_csv(path, index=False)
    assert main(["finite-size", str(path), "--json", "--inv-z", "0.3335"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["observables"]["p"]["amplitude"]["determined"]
    assert {s["N"] for s in d["safe"]} >= {1024.0, 4096.0}
    assert set(d["safe_rate"]) >= {"1024", "4096", "262144"}
    assert main(["finite-size", str(path), "--inv-z", "0.3335"]) == 0
    assert "the rule is met at rates >=" in capsys.readouterr().out


def test_scan_verdict_names_its_errors(csv, capsys):
    main(["scan", csv, "--observable", "p", "--model", "leading", "--rate-max", "1e-4,1e-5",
          "--x-max", "0.4", "--quiet"])  # fmt: skip
    out = capsys.readouterr().out
    assert "with covariance errors, realisation term unmeasured" in out


def test_fit_text_is_read_by_a_person(csv, capsys):
    """Issue 40: the window in 5 digits, not 15; the verdicts in words, one a line."""
    import re

    assert main(["fit", csv, "--observable", "p", "--model", "corrections", "--rate-max", "1e-4",
                 "--x-max", "0.4", "--quiet"]) == 0  # fmt: skip
    out = capsys.readouterr().out
    head = out.splitlines()[0]
    assert not re.search(r"\d\.\d{7,}", head), head
    assert "rate_max = 0.0001" in head
    assert re.search(r"^  correction resolved: (yes|no) \(", out, re.M)
    assert re.search(r"^  correction needed: (yes|no|n/a) \(", out, re.M)
    assert "None" not in out
    assert main(["fit", csv, "--observable", "p", "--rate-max", "1e-4", "--quiet"]) == 0
    assert "correction to scaling: not part of this model" in capsys.readouterr().out


@pytest.mark.parametrize("col,value", [("p", 1e308), ("sigma", 1e200), ("p_err", 1e300)])
def test_a_value_that_would_overflow_the_fit_is_refused_by_name(tmp_path, capsys, col, value):
    t = synthetic_table(seed=31).drop(columns=["mu", "mu_err"])
    t.loc[3, col] = value
    path = tmp_path / "t.csv"
    t.to_csv(path, index=False)
    observable = col.removesuffix("_err")
    rc = main(["fit", str(path), "--observable", observable, "--rate-max", "1e-4", "--json"])
    err = capsys.readouterr().err
    assert rc == 2 and "beyond what a fit takes" in err and observable in err, err
    assert "Traceback" not in err and "SVD" not in err
    # --drop-invalid leaves the row out and fits the rest
    rc = main(["fit", str(path), "--observable", observable, "--rate-max", "1e-4", "--json",
               "--drop-invalid"])  # fmt: skip
    assert rc in (0, 1) and json.loads(capsys.readouterr().out)["n_points"] > 0


def test_scan_reads_its_tables_once(csv, tmp_path, capsys, monkeypatch):
    """--realisation-from is read once, at the edge, not by every window's fit (it was 40 times
    on the shipped tables): two files, two parses, the source named by its path."""
    import pandas as pd

    other = tmp_path / "other.csv"
    synthetic_table(seed=32).drop(columns=["mu", "mu_err"]).to_csv(other, index=False)
    parses = []
    read_csv = pd.read_csv
    monkeypatch.setattr(pd, "read_csv", lambda *a, **k: parses.append(a) or read_csv(*a, **k))
    rc = main(["scan", csv, "--observable", "p", "--model", "leading", "--rate-max", "1e-4,1e-5",
               "--x-max", "0.2,0.4", "--realisation-from", str(other), "--json"])  # fmt: skip
    assert rc == 0 and len(parses) == 2
    assert all(e["rows"]["realisation"]["source"] == str(other)
               for e in json.loads(capsys.readouterr().out))  # fmt: skip
