"""The cost model: interpolation, storage and its use by sweep --pretend (issue 7, item 3)."""

import json
import socket
import sys

import pytest

from bagnoldwf import costmodel as C
from bagnoldwf import plan as P
from bagnoldwf import sweep

#: the estimate must be within this of the measured wall time (issue 7)
REL_TOL = 0.25


def _entry():
    return C.PairCost(
        N=(256, 1024, 4096),
        atom_steps_per_s=(4e6, 8e6, 2e6),
        overhead_random_s=(0.2, 0.5, 1.7),
        overhead_config_s=(0.02, 0.03, 0.07),
        measured="now",
    )


@pytest.fixture
def cm_file(tmp_path, monkeypatch):
    f = tmp_path / "cm" / "costmodel.json"
    monkeypatch.setenv("BAGNOLDWF_COSTMODEL", str(f))
    return f


def test_interpolation_and_overhead():
    e = _entry()
    assert e.throughput(256) == pytest.approx(4e6)
    assert e.throughput(512) == pytest.approx((4e6 * 8e6) ** 0.5)  # linear in log N: geometric
    assert e.throughput(64) == pytest.approx(4e6) and e.throughput(1 << 16) == pytest.approx(2e6)
    # overhead a + b N: the three points lie on 0.1 + 3.9e-4 N
    assert e.overhead(2048) == pytest.approx(0.1 + 3.90625e-4 * 2048, rel=0.05)
    m = C.CostModel({"plugin": e}, process_overhead_s=0.3)
    assert m.run_seconds(1024, 1000, "plugin") == pytest.approx(e.overhead(1024) + 1024e3 / 8e6)
    with pytest.raises(KeyError, match="harmonic"):
        m.run_seconds(1024, 1000, "harmonic")


def test_store_roundtrip_merge_and_host(cm_file):
    C.save(C.CostModel({"plugin": _entry()}, 0.3))
    C.save(C.CostModel({"harmonic": _entry()}, 0.4))
    m = C.load()
    assert set(m.pairs) == {"plugin", "harmonic"} and m.process_overhead_s == 0.4
    assert not list(cm_file.parent.glob("*.tmp"))  # written through a temp file and renamed
    d = json.loads(cm_file.read_text())
    d["host"] = "elsewhere"
    cm_file.write_text(json.dumps(d))
    assert C.load(stream=sys.stderr) is None and C.load(any_host=True) is not None
    cm_file.write_text('{"format": "nope"}')
    assert C.load() is None
    with pytest.raises(C.CostModelError):
        C.CostModel.from_dict({"format": C.FORMAT, "pairs": {"x": {"N": [2, 1]}}})


def test_pretend_names_its_source(cm_file, tmp_path, capsys):
    pl = P.from_dict(
        {
            "campaign": {"out": str(tmp_path / "s"), "N": 1024, "seeds": [1], "pair": "harmonic"},
            "grid": {"phi": [0.83, 0.84], "rates": [1e-3, 1e-4]},
            "strain": {"1e-3": 1.0, "1e-4": 1.0},
        }
    )
    w0 = sweep.pretend(pl)
    assert "default for one core" in capsys.readouterr().out
    C.save(C.CostModel({"harmonic": _entry()}, 0.3, socket.gethostname()))
    w1 = sweep.pretend(pl)
    out = capsys.readouterr().out
    assert "stored cost model (harmonic" in out
    e = _entry()
    want = 0.3 + 2 * (e.overhead(1024) + e.overhead(1024, False) + 1024 * (1e4 + 1e5) / 8e6)
    assert w1 == pytest.approx(want) and w1 != w0


# The estimate against a measured sweep (within 25 %) is a wall-clock comparison: it lives in
# benchmarks/sweep_estimate.py, not here (tests never assert times).
