"""Every command of both CLIs on a table of bad values: each is refused by name or honoured.

For each command, a valid baseline command line whose options are replaced one at a time by a
bad value (zero, negative, nan, inf, huge, a wrong type, a directory, a device, a missing file,
a path with spaces). Run in-process (``main(argv)``, argparse's own exit included), each must end
with exit status 2, name the parameter (its option, its name or the value given) and write
nothing, with no traceback. A baseline that a bad value would let run is cheap and tiny, so an
accepted bad value fails the test on its exit status instead of hanging it.
"""

from __future__ import annotations

import contextlib
import io
import os
from pathlib import Path

import pytest
from bagnold_analysis import cli as acli

from bagnoldwf import cli

NUMBERS = ("0", "-1", "nan", "inf", "1e308", "abc")
#: bad-looking values that are valid and so honoured (the command succeeds): no discard; a
#: fit with no rate or |x| cut (inf, or as good as: 1e308) and one without bootstrap (0); a
#: proposal with no extra seeds (0)
HONOURED = {("run", "--discard", "0"), ("fit", "--rate-max", "inf"), ("fit", "--rate-max", "1e308"),
            ("fit", "--x-max", "inf"), ("fit", "--x-max", "1e308"), ("fit", "--bootstrap", "0"),
            ("propose", "--seed-points", "0")}  # fmt: skip
SHIPPED_TABLE = Path(__file__).resolve().parents[1] / "data" / "vot2016-n1024" / "table.csv"
PATHS = ("DIR", "/dev/null", "MISSING", "with space/x")
RUN = "--N 64 --phi 0.84 --rate 1e-2 --strain 0.3 --sample-strain 0.002".split()

#: command -> (baseline argv after the command, {option: kind}); kind "num" or "path"
TABLE = {
    "run": (RUN + ["--out", "OUT"], {"--N": "num", "--phi": "num", "--rate": "num",
            "--strain": "num", "--sample-strain": "num", "--dt": "num", "--Q": "num",
            "--seed": "num", "--discard": "num", "--skin": "num", "--size-ratio": "num",
            "--checkpoint-strain": "num", "--ranks": "num", "--from": "path"}),
    "deck": (RUN, {"--N": "num", "--rate": "num", "--dt": "num", "--from": "path"}),
    "sweep": (["--phi", "0.84", "--rates", "1e-2", "--strain", "0.3", "--N", "64", "--out",
               "OUT", "--pretend"], {"--phi": "num", "--rates": "num", "--strain": "num",
              "--N": "num", "--workers": "num", "--cores": "num", "--dask-local": "num",
              "--max-ranks": "num", "--seeds": "num"}),
    "status": (["STORE"], {"STORE": "path"}),
    "table": (["STORE", "--csv", "OUT.csv"], {"STORE": "path"}),
    "facts": (["STORE", "--json", "OUT.json", "--no-paper"], {"STORE": "path"}),
    "pack": (["STORE", "OUT", "--thin", "1"], {"STORE": "path", "--thin": "num",
             "--end-states": "num"}),
    "propose": (["STORE", "--rate", "1e-3", "--phi-J", "0.843", "--inv-znu", "0.3"],
                {"STORE": "path", "--rate": "num", "--phi-J": "num", "--inv-znu": "num",
                "--x-max": "num", "--dx": "num", "--target-err": "num",
                "--seed-points": "num"}),
    "crosscheck": (["--N", "16", "--steps", "10"], {"--N": "num", "--phi": "num",
                   "--rate": "num", "--steps": "num", "--dt": "num", "--every": "num",
                   "--from": "path"}),
    "costmodel": (["--show", "--file", "OUT.json"], {"--sizes": "num", "--atom-steps": "num"}),
    "accuracy": (["--phi", "0.84", "--rate", "1e-2", "--N", "64", "--budget", "1", "--out",
                  "OUT"], {"--phi": "num", "--rate": "num", "--N": "num", "--budget": "num",
                 "--sizes": "num", "--dts": "num", "--min-strain": "num"}),
}  # fmt: skip
ANALYSIS = {
    "fit": (["TABLE"], {"TABLE": "path", "--rate-max": "num", "--x-max": "num",
            "--bootstrap": "num"}),
    "figures": (["TABLE", "--out", "OUT"], {"TABLE": "path"}),
}  # fmt: skip


def _cases(table):
    for cmd, (base, opts) in table.items():
        for opt, kind in opts.items():
            for bad in NUMBERS if kind == "num" else PATHS:
                yield pytest.param(cmd, base, opt, bad, id=f"{cmd}-{opt}-{bad}")


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> Path:
    """A real one-point campaign store, made once."""
    out = tmp_path_factory.mktemp("store") / "s"
    assert cli.main(["run", *RUN, "--out", str(out), "--no-progress"]) == 0
    return out


def _argv(base, opt, bad, tmp: Path, fill: dict) -> list[str]:
    value = {"DIR": str(tmp / "adir"), "MISSING": str(tmp / "missing.h5"),
             "with space/x": str(tmp / "with space" / "x")}.get(bad, bad)  # fmt: skip
    out = [fill.get(a, a) for a in base]
    if opt in fill:  # a positional
        return [value if a == fill[opt] else a for a in out]
    if opt in out:
        out[out.index(opt) + 1] = value
        return out
    return [*out, opt, value]


def _call(main, argv) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            rc = main(argv)
        except SystemExit as e:  # argparse's own refusals
            rc = e.code
    return rc, err.getvalue()


def _snapshot(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def _check(main, cmd, base, opt, bad, tmp_path, fill):
    (tmp_path / "adir").mkdir()
    (tmp_path / "with space").mkdir()
    fill = {k: str(v) for k, v in fill.items()} | {"OUT": str(tmp_path / "out"),
            "OUT.csv": str(tmp_path / "o.csv"), "OUT.json": str(tmp_path / "o.json")}  # fmt: skip
    argv = [cmd, *_argv(base, opt, bad, tmp_path, fill)]
    before = _snapshot(tmp_path)
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        rc, err = _call(main, argv)
    finally:
        os.chdir(cwd)
    assert "Traceback" not in err, err
    if (cmd, opt, bad) in HONOURED:
        assert rc == 0, (argv, rc, err)
        return
    assert rc == 2, (argv, rc, err)
    named = opt.lstrip("-").replace("-", "_")
    said = err.lower().replace("-", "_")
    assert named.lower() in said or opt.lower() in err.lower() or bad.lower() in err.lower(), err
    assert _snapshot(tmp_path) == before, (argv, _snapshot(tmp_path) - before)


@pytest.mark.parametrize("cmd,base,opt,bad", list(_cases(TABLE)))
def test_bagnoldwf_refuses_by_name(cmd, base, opt, bad, tmp_path, store):
    if base == ["--show", "--file", "OUT.json"]:
        base = ["--no-mpi", "--file", "OUT.json"]  # a measurement that its options must refuse
    _check(cli.main, cmd, base, opt, bad, tmp_path, {"STORE": store})


@pytest.mark.parametrize("cmd,base,opt,bad", list(_cases(ANALYSIS)))
def test_bagnold_analysis_refuses_by_name(cmd, base, opt, bad, tmp_path):
    _check(acli.main, cmd, base, opt, bad, tmp_path, {"TABLE": SHIPPED_TABLE})
