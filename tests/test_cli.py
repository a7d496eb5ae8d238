"""The console script, end to end, as a user runs it."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from bagnoldwf import store

BIN = Path(sys.executable).parent / "bagnoldwf"
OPTS = [
    "--N",
    "64",
    "--phi",
    "0.85",
    "--rate",
    "1e-2",
    "--strain",
    "1.0",
    "--sample-strain",
    "0.002",
    "--seed",
    "5",
]


def cli(*args, check=True):
    return subprocess.run([str(BIN), *args], capture_output=True, text=True, check=check)


def test_run_json_and_from_chain(tmp_path):
    r = cli("run", *OPTS, "--out", str(tmp_path), "--json")
    s = json.loads(r.stdout)
    for k in (
        "p",
        "p_err",
        "sigma",
        "sigma_err",
        "mu",
        "mu_err",
        "B_p",
        "B_p_err",
        "N",
        "phi",
        "rate",
        "strain",
    ):
        assert k in s
    assert s["N"] == 64 and s["rate"] == 1e-2
    (h5,) = (tmp_path / "runs").glob("*.h5")
    # the next (smaller) rate from the end state of this one
    out2 = tmp_path / "next"
    opts2 = [o if o != "1e-2" else "5e-3" for o in OPTS]
    r2 = cli("run", *opts2, "--from", str(h5), "--out", str(out2), "--json")
    s2 = json.loads(r2.stdout)
    assert s2["strain_start"] == pytest.approx(1.0 + 0.002)
    (h52,) = (out2 / "runs").glob("*.h5")
    assert store.read_attrs(h52)["start"] == "config"


def test_human_summary_and_progress(tmp_path):
    r = cli("run", *OPTS)
    assert "sigma" in r.stdout and "+-" in r.stdout and "B_p" in r.stdout
    assert "steps of dt=0.1" in r.stderr


@pytest.mark.parametrize(
    "args,fragment",
    [
        (["--phi", "1.5"], "phi=1.5"),
        (["--rate", "-1"], "rate=-1.0"),
        (["--N", "63"], "N=63"),
        (["--dt", "2"], "dt=2.0"),
        (["--discard", "1"], "discard=1.0"),
        (["--strain", "0"], "strain=0.0"),
    ],
)
def test_bad_input_is_refused_before_lammps(args, fragment):
    r = cli("run", *args, check=False)
    assert r.returncode == 2
    assert fragment in r.stderr and "allowed" in r.stderr
    assert "LAMMPS" not in r.stderr


def test_from_foreign_or_truncated_file(tmp_path):
    bad = tmp_path / "bad.h5"
    bad.write_bytes(b"not an hdf5 file at all")
    r = cli("run", *OPTS, "--from", str(bad), check=False)
    assert r.returncode == 2 and "not a readable HDF5 file" in r.stderr
    r = cli("run", *OPTS, "--from", str(tmp_path / "missing.h5"), check=False)
    assert r.returncode == 2 and "does not exist" in r.stderr


def test_deck_from_writes_start_data(tmp_path):
    cli("run", *OPTS, "--out", str(tmp_path), "--json")
    (h5,) = (tmp_path / "runs").glob("*.h5")
    data = tmp_path / "start.data"
    r = cli("deck", *OPTS, "--from", str(h5), "--data", str(data))
    assert f"variable        start_data index {data}" in r.stdout
    assert "read_data       ${start_data}" in r.stdout and "create_atoms" not in r.stdout
    assert data.read_text().startswith("LAMMPS data file")


def _help(parser, *words) -> str:
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return sub.choices[words[0]].format_help() if words else parser.format_help()


def test_sweep_help_is_grouped_described_and_shows_its_defaults():
    """Issue 40: about 45 options, so in groups under a description; each model option says its
    default (the plan's, else the model's) or what decides it."""
    from bagnoldwf.cli import build_parser

    text = _help(build_parser(), "sweep")
    assert "Run the paper's protocol over a (phi, rate) grid" in text
    for group in ("the grid, without a plan file:", "model and run parameters:",
                  "where the runs go:", "closed loop:"):  # fmt: skip
        assert group in text
    flat = " ".join(text.split())
    assert "--N N number of disks (even, >= 16) [default: the plan's, else 1024]" in flat
    assert "--dt DT time step (tau_e) [default: the plan's, else 0.1]" in flat


def test_run_help_says_what_part_and_skin_are():
    from bagnoldwf.cli import build_parser

    flat = " ".join(_help(build_parser(), "run").split())
    assert "Params." not in flat and "default None" not in flat
    assert "--part PART which part of a run continued in parts" in flat
    assert "not given: the rule of rate, box and dt" in flat


def test_analysis_help_is_plain_text_and_names_every_command():
    from bagnold_analysis.cli import _parser

    text = _parser().format_help()
    head = text.split("positional arguments")[0]
    assert "``" not in text
    for cmd in ("fit", "scan", "finite-size", "hardcore", "figures", "report"):
        assert f"({cmd})" in " ".join(head.split())
