"""Inputs are data, never code: hostile or broken plans, CLI values and stores are refused."""

import subprocess
import sys
import tomllib
from pathlib import Path

import h5py
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bagnoldwf
from bagnoldwf import store
from bagnoldwf.campaign import plan as P
from bagnoldwf.model import Params

BIN = Path(sys.executable).parent / "bagnoldwf"
EVIL = "0.84\nshell touch /tmp/bagnoldwf-pwned"
PWNED = Path("/tmp/bagnoldwf-pwned")

GOOD = {
    "campaign": {"out": "store", "N": 64, "seeds": [1], "sample_strain": 0.002},
    "grid": {"phi": [0.82, 0.86], "rates": [1e-2, 5e-3]},
    "strain": {"1e-2": 1.0, "5e-3": 0.6},
}


@pytest.fixture(autouse=True)
def no_pwned():
    PWNED.unlink(missing_ok=True)
    yield
    assert not PWNED.exists(), "a value was executed as a LAMMPS command"


def test_cli_value_with_a_command_is_refused():
    r = subprocess.run(
        [str(BIN), "run", "--phi", EVIL, "--N", "64"], capture_output=True, text=True
    )
    assert r.returncode == 2 and "--phi" in r.stderr


def test_plan_value_with_a_command_is_refused(tmp_path):
    d = {**GOOD, "grid": {**GOOD["grid"], "phi": [EVIL]}}
    with pytest.raises(P.PlanError, match="grid.phi"):
        P.from_dict(d)
    f = tmp_path / "p.toml"
    f.write_text(
        f'[campaign]\nout = "{tmp_path}/s"\nN = 64\n[grid]\nphi = ["""{EVIL}"""]\nrates = [1e-2]\n'
        '[strain]\n"1e-2" = 1.0\n'
    )
    r = subprocess.run([str(BIN), "sweep", str(f)], capture_output=True, text=True)
    assert r.returncode == 2 and "grid.phi" in r.stderr
    d = {**GOOD, "campaign": {**GOOD["campaign"], "out": "a\nshell touch /tmp/bagnoldwf-pwned"}}
    with pytest.raises(P.PlanError, match="campaign.out"):
        P.from_dict(d)


@pytest.fixture(scope="module")
def good_run(tmp_path_factory):
    return bagnoldwf.run(
        Params(N=64, phi=0.85, rate=1e-2, strain=0.5, sample_strain=0.005),
        out=tmp_path_factory.mktemp("good"),
    )


def _copy(src: Path, dst: Path) -> Path:
    dst.write_bytes(src.read_bytes())
    return dst


def test_store_attribute_with_a_command_is_refused(tmp_path, good_run):
    f = _copy(good_run.path, tmp_path / "evil.h5")
    with h5py.File(f, "a") as h:
        h.attrs["param_phi"] = EVIL
    with pytest.raises(store.StoreError, match="phi"):
        store.read_params(f)
    # --from takes only the end state (typed numeric arrays) from a store: the run goes ahead
    args = [
        "--N",
        "64",
        "--phi",
        "0.85",
        "--rate",
        "1e-2",
        "--strain",
        "0.1",
        "--sample-strain",
        "0.001",
    ]
    r = subprocess.run(
        [str(BIN), "run", *args, "--from", str(f), "--json"], capture_output=True, text=True
    )
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize(
    "mangle,fragment",
    [
        (lambda h: h["final"].create_dataset("extra", data=[1.0]), "unexpected datasets"),
        (
            lambda h: (
                h["final"].__delitem__("pos"),
                h["final"].create_dataset("pos", data=np.zeros((3, 2))),
            ),
            "shape",
        ),
        (
            lambda h: (
                h["final"].__delitem__("vel"),
                h["final"].create_dataset(
                    "vel", data=np.array([b"x"] * 64, dtype=object), dtype=h5py.string_dtype()
                ),
            ),
            "dtype",
        ),
        (lambda h: h.attrs.__setitem__("format", "something-else"), "not a bagnoldwf run file"),
        (lambda h: h["final"].attrs.__delitem__("xy"), "xy"),
        (lambda h: h.__delitem__("final"), "final"),
    ],
)
def test_mangled_store_is_refused_with_what_is_wrong(tmp_path, good_run, mangle, fragment):
    f = _copy(good_run.path, tmp_path / "m.h5")
    with h5py.File(f, "a") as h:
        mangle(h)
    with pytest.raises(store.StoreError, match=fragment):
        store.read_final(f)
    r = subprocess.run(
        [str(BIN), "run", "--N", "64", "--phi", "0.85", "--from", str(f)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and fragment.split()[0] in r.stderr


def test_truncated_store_is_refused(tmp_path, good_run):
    data = good_run.path.read_bytes()
    f = tmp_path / "t.h5"
    f.write_bytes(data[: len(data) // 2])
    with pytest.raises(store.StoreError, match="truncated|unreadable|not a readable"):
        store.read_final(f)


def test_local_cluster_listens_on_loopback_only():
    pytest.importorskip("distributed")
    from bagnoldwf.campaign.executors import local_cluster

    with local_cluster(1) as c:
        assert c.scheduler_address.startswith("tcp://127.0.0.1:")
        for w in c.workers.values():
            assert "127.0.0.1" in w.address


# --- fuzzing: the plan parser either accepts a plan that validates or raises PlanError ----------

scalars = st.one_of(
    st.integers(-(10**30), 10**30),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.booleans(),
    st.none(),
)
values = st.recursive(
    scalars,
    lambda ch: st.one_of(
        st.lists(ch, max_size=4), st.dictionaries(st.text(max_size=8), ch, max_size=4)
    ),
    max_leaves=12,
)


def _check(d):
    try:
        pl = P.from_dict(d)
    except P.PlanError:
        return
    for ch in pl.chains():  # an accepted plan validates, state point by state point
        for s in ch:
            assert isinstance(s.params, Params)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(values)
def test_fuzz_random_plans(d):
    _check(d)


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.sampled_from(
        [("campaign", k) for k in GOOD["campaign"]]
        + [
            ("grid", "phi"),
            ("grid", "rates"),
            ("strain", "1e-2"),
            ("campaign", "dt"),
            ("campaign", "Q"),
            ("campaign", "bogus"),
        ]
    ),
    values,
)
def test_fuzz_mutated_plans(where, v):
    sec, key = where
    d = {k: dict(x) for k, x in GOOD.items()}
    d[sec][key] = v
    _check(d)


@settings(max_examples=200, deadline=None)
@given(text=st.text(max_size=200))
def test_fuzz_toml_text(text, tmp_path_factory):
    f = tmp_path_factory.mktemp("fz") / "p.toml"
    f.write_text(text)
    try:
        P.load(f)
    except P.PlanError:
        pass


def test_good_plan_is_accepted():
    pl = P.from_dict(GOOD)
    assert len(pl.chains()) == 2 and tomllib  # noqa: B015
