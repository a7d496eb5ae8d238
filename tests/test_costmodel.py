"""The cost model: interpolation, storage and its use by sweep --pretend (issue 7, item 3)."""

import json
import socket
import sys

import pytest

from bagnoldwf.campaign import costmodel as C
from bagnoldwf.campaign import plan as P
from bagnoldwf.campaign import pretend, pricing
from bagnoldwf.engine import plugin, runner

#: the estimate must be within this of the measured wall time (issue 7)
REL_TOL = 0.25


def _build() -> str:
    """This checkout's plugin build key: the key a plugin entry measured here records."""
    try:
        return plugin.build_key()
    except plugin.PluginUnavailable:
        return ""


def _entry():
    return C.PairCost(
        N=(256, 1024, 4096),
        atom_steps_per_s=(4e6, 8e6, 2e6),
        overhead_random_s=(0.2, 0.5, 1.7),
        overhead_config_s=(0.02, 0.03, 0.07),
        measured="now",
        build=_build(),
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


def test_a_plugin_entry_of_another_build_is_not_used(cm_file, capsys):
    """The plugin path's entry records the build it measured; after a change of the kernel (a
    new build key) pricing says so and does not use it, and `bagnoldwf costmodel` measures the
    new speed; the same entry with this build's key is used. The key survives the file."""
    if runner.resolve_pair("plugin") != "plugin":
        pytest.skip("no plugin build here")
    e = _entry()
    assert e.build == plugin.build_key()
    C.save(C.CostModel({"plugin": C.PairCost(**{**e.__dict__, "build": "0123456789abcdef"})}, 0.3))
    assert C.load().entry("plugin").build == "0123456789abcdef"
    p = pricing.pricer("plugin", None)
    err = capsys.readouterr().err
    assert (
        p.source == "default for one core"
        and "another build of the plugin (0123456789abcdef" in err
    )
    assert "bagnoldwf costmodel --pair plugin" in err
    C.save(C.CostModel({"plugin": C.PairCost(**{**e.__dict__, "build": ""})}, 0.3))
    assert pricing.pricer("plugin", None).source == "default for one core"
    assert "not recorded" in capsys.readouterr().err
    C.save(C.CostModel({"plugin": e}, 0.3))
    assert pricing.pricer("plugin", None).source.startswith("stored cost model")


def test_pretend_names_its_source(cm_file, tmp_path, capsys):
    pl = P.from_dict(
        {
            "campaign": {"out": str(tmp_path / "s"), "N": 1024, "seeds": [1], "pair": "harmonic"},
            "grid": {"phi": [0.83, 0.84], "rates": [1e-3, 1e-4]},
            "strain": {"1e-3": 1.0, "1e-4": 1.0},
        }
    )
    w0 = pretend.pretend(pl)
    assert "default for one core" in capsys.readouterr().out
    C.save(C.CostModel({"harmonic": _entry()}, 0.3, socket.gethostname()))
    w1 = pretend.pretend(pl)
    out = capsys.readouterr().out
    assert "stored cost model (harmonic" in out
    e = _entry()
    want = 0.3 + 2 * (e.overhead(1024) + e.overhead(1024, False) + 1024 * (1e4 + 1e5) / 8e6)
    assert w1 == pytest.approx(want) and w1 != w0


# The estimate against a measured sweep (within 25 %) is a wall-clock comparison: it lives in
# benchmarks/sweep_estimate.py, not here (tests never assert times).


def _mpi_entry(lam=3e-5, kappa=2e-7, launch=1.5):
    e = _entry()
    Ns = (1024, 4096, 16384)
    t1 = [N / e.throughput(N) for N in Ns]
    t2 = [t / 2 + lam + kappa * (N / 2) ** 0.5 for t, N in zip(t1, Ns, strict=True)]
    return e, C.fit_scaling(Ns, t1, t2, launch_s=launch, load="synthetic")


def test_the_scaling_fit_recovers_its_parameters_and_prices_ranks(cm_file):
    e, m = _mpi_entry()
    assert m.lam == pytest.approx(3e-5, rel=1e-6) and m.kappa == pytest.approx(2e-7, rel=1e-6)
    assert m.speedup_2[0] < m.speedup_2[-1] < 2  # the latency weighs less at larger N
    e = C.PairCost(**{**e.__dict__, "mpi": m})
    cm = C.CostModel({"plugin": e}, process_overhead_s=0.3)
    N, R, n = 262144, 64, 1000
    step = N / (R * e.throughput(N)) + 3e-5 + 2e-7 * (N / R) ** 0.5
    assert cm.run_seconds(N, n, "plugin", ranks=R) == pytest.approx(
        e.overhead(N) + 1.5 + n * step, rel=1e-9
    )
    assert cm.run_seconds(N, n, "plugin", ranks=1) == pytest.approx(e.overhead(N) + N * n / 2e6)
    assert 1 < e.speedup(N, 8) < 8 and e.speedup(N, 64) > e.speedup(N, 8)
    # stored and read back, the model and its label
    C.save(cm)
    back = C.load().entry("plugin").mpi
    assert back == m
    assert "extrapolation" in json.loads(cm_file.read_text())["pairs"]["plugin"]["mpi"]["model"]
    assert "beyond 2 ranks an extrapolation" in C.describe(C.load())


def test_negative_excess_gives_no_negative_terms_and_no_mpi_refuses_ranks():
    # a 2-rank run faster than half the one-rank time (cache effects): no negative latency
    m = C.fit_scaling((1024, 4096), (1e-4, 4e-4), (4.9e-5, 1.9e-4))
    assert m.lam == 0 and m.kappa == 0 and m.speedup_2[0] > 2
    one = C.fit_scaling((4096,), (4e-4,), (3e-4,))
    assert one.kappa == 0 and one.lam == pytest.approx(1e-4)
    cm = C.CostModel({"plugin": _entry()})
    with pytest.raises(C.CostModelError, match="no MPI scaling"):
        cm.run_seconds(1024, 10, "plugin", ranks=2)


def test_pretend_with_ranks_workers_cores_and_auto(cm_file, tmp_path, capsys):
    e, m = _mpi_entry()
    e = C.PairCost(**{**e.__dict__, "mpi": m})
    cm = C.CostModel({"harmonic": e}, 0.3, socket.gethostname())
    C.save(cm)
    pl = P.from_dict(
        {
            "campaign": {"out": str(tmp_path / "s"), "N": 16384, "seeds": [1], "pair": "harmonic"},
            "grid": {"phi": [0.83, 0.84, 0.845], "rates": [1e-3, 1e-4]},
            "strain": {"1e-3": 1.0, "1e-4": 1.0},
        }
    )

    def chain(r):  # one chain's wall seconds at r ranks
        return cm.run_seconds(16384, 10000, "harmonic", True, r) + cm.run_seconds(
            16384, 100000, "harmonic", False, r
        )

    # 3 chains, 2 workers of 4 ranks each: two chains at once, then the third
    w = pretend.pretend(pl, workers=2, ranks=4)
    out = capsys.readouterr().out
    assert w == pytest.approx(0.3 + 2 * chain(4))
    assert "schedule on 8 cores (ranks 4)" in out and "4 ranks" in out
    assert f"total CPU {3 * 4 * chain(4):.3g} s" in out
    assert f"critical path {chain(4):.3g} s" in out
    w1 = pretend.pretend(pl, cores=8)
    assert w1 == pytest.approx(0.3 + chain(1))  # the three chains at once on 8 cores
    wa = pretend.pretend(pl, ranks="auto", cores=8)
    out = capsys.readouterr().out
    assert "(ranks auto)" in out and wa < w1 and wa <= w
    with pytest.raises(ValueError, match="needs --cores"):
        pretend.pretend(pl, ranks="auto")
