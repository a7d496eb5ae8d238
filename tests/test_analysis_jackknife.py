"""The seed jackknife and the headline rule built on it (issue 39, items 2 and 3), and the
selection probe: replicas as the module doc defines them, a spread that sees injected
realisation scatter (a known truth), failures counted, and a headline that passes over a window
whose replicas fail."""

from __future__ import annotations

import numpy as np
import pandas as pd
from bagnold_analysis.scaling import choices, jackknife
from bagnold_analysis.scaling.fit import fit_scaling
from bagnold_analysis.table.load import load_table
from bagnold_analysis.validation.synthetic import (
    LEADING_TRUTH,
    Realisations,
    Sampling,
    realistic_table,
)

SMALL = Sampling(rates=(1e-3, 3e-4, 1e-4, 3e-5, 1e-5), phi_min=0.836, phi_max=0.850,
                 coarse_step=0.001, fine_step=0.0005, fine_halfwidth=0.002, rel_err_fast=0.01,
                 rel_err_slow=0.02)  # fmt: skip
KW = dict(x_max=0.4, drop_invalid=True)


def _table(scatter: float, seed: int, n_seeds: int = 4) -> pd.DataFrame:
    """Every state point with ``n_seeds`` seeds, a relative realisation scatter ``scatter``."""
    real = Realisations(s_ref=scatter, slope=0.0, n_seeds=n_seeds, x_multi=10.0)
    return realistic_table(LEADING_TRUTH, SMALL, N=4096, finite_size=None, realisations=real,
                           seed=seed)  # fmt: skip


def test_replicas_keep_one_seed_or_leave_one_out():
    t = load_table(_table(0.03, 1, n_seeds=3))
    t = t[~((t["seed"] == 3) & (t["phi"] < 0.84))]  # some points without seed 3
    reps = dict(jackknife.replicas(t))
    assert set(reps) == {f"seed {s} {k}" for s in (1, 2, 3) for k in ("alone", "left out")}
    n_points = t.groupby(["N", "phi", "rate"]).ngroups
    for s in (1, 2, 3):
        alone = reps[f"seed {s} alone"]
        assert alone.groupby(["N", "phi", "rate"]).ngroups == n_points  # every point, once
        assert alone.groupby(["N", "phi", "rate"]).size().max() == 1
        assert not (reps[f"seed {s} left out"]["seed"] == s).any()
    # a point without seed 3 enters "seed 3 alone" with its lowest seed
    low = reps["seed 3 alone"][reps["seed 3 alone"]["phi"] < 0.84]
    assert (low["seed"] == 1).all()
    assert jackknife.replicas(t[t["seed"] == 1]) == []  # no multi-seed point: no jackknife


def _alone_spread(scatter: float, seeds) -> tuple[float, list]:
    """The scatter of phi_J over the "alone" replicas about their table's fit, pooled."""
    dev, records = [], []
    for sd in seeds:
        t = _table(scatter, sd)
        f = fit_scaling(t, "p", "leading", rate_max=1e-3, **KW)
        jk = jackknife.jackknife(f, t)
        records.append(jk)
        vals = [r["phi_J"] for r in jk["replicas"] if r["replica"].endswith("alone")
                and r["phi_J"] is not None]  # fmt: skip
        dev += list(np.asarray(vals) - np.mean(vals))
    return float(np.sqrt(np.sum(np.square(dev)) / (len(dev) - len(seeds)))), records


def test_the_jackknife_spread_sees_the_injected_realisation_scatter():
    """An "alone" replica is a one-seed table: its phi_J scatters as independent one-seed
    tables' do. Injected 3 % scatter (three times the rows' own errors at 1e-3): the pooled
    spread of 16 replicas is that of 16 independent one-seed tables within the sampling error of
    so few (a factor 1.6: measured 1.23 here, and 1.20 without scatter); without scatter it is
    more than twice smaller (measured 2.6)."""
    tables = (11, 12, 13, 14)
    s_inj, s_none = _alone_spread(0.03, tables)[0], _alone_spread(0.0, tables)[0]
    ref = [fit_scaling(_table(0.03, 100 + k, n_seeds=1), "p", "leading", rate_max=1e-3,
                       **KW).value("phi_J") for k in range(16)]  # fmt: skip
    s_ref = float(np.std(ref, ddof=1))
    assert 1 / 1.6 < s_inj / s_ref < 1.6, (s_inj, s_ref)
    assert s_inj > 2.0 * s_none, (s_inj, s_none)


def test_a_fit_with_replicas_that_fail_is_not_robust_and_loses_the_headline():
    good = {"observable": "p", "model": "leading", "acceptable": True, "rate_max": 1e-4,
            "jackknife": {"robust": True}}  # fmt: skip
    narrow = {**good, "rate_max": 1e-5, "jackknife": {"robust": False}}
    assert choices.headline([good, narrow], "p") is good
    assert choices.headline([good, {**narrow, "jackknife": None}], "p")["rate_max"] == 1e-5
    multimodal = {**narrow, "jackknife": {"robust": True}, "selection_probe": {"multimodal": True}}
    assert not jackknife.robust(multimodal)
    assert choices.headline([good, multimodal], "p") is good


def test_replica_failures_are_counted_and_named():
    """A window with too few rates for a replica: with one seed's rows removed from the two
    lowest rates the selection collapses, or the fit is no longer acceptable; the record says
    which, per replica, and the fit is not robust."""
    t = load_table(_table(0.02, 5, n_seeds=2))
    # seed 2 only at the lowest rates, and there far off: its rows move phi_J
    lowest = t["rate"] <= 3e-5
    t = t[~(t["seed"] == 2) | lowest].copy()
    t.loc[(t["seed"] == 2), "p"] *= 1.5
    f = fit_scaling(t, "p", "leading", rate_max=1e-4, **KW)
    jk = jackknife.jackknife(f, t)
    assert jk["n_replicas"] == 4
    bad = [r for r in jk["replicas"] if r["failed"] or max(abs(v) for v in r["z"].values()) > 2]
    assert bad, jk["replicas"]
    assert not jk["robust"]


def test_the_selection_probe_comes_back_to_a_settled_fit_and_catches_a_flat_valley():
    """With a correction to scaling in the data (TruthParameters()) the fit held at its own
    omega/z comes back to itself; without one (LEADING_TRUTH: the corrections form sits on a flat
    valley, omega/z 0.02) holding omega/z selects other rows: multimodal."""
    from bagnold_analysis.scaling.stability import selection_probe
    from bagnold_analysis.validation.synthetic import TruthParameters

    for truth, seed, multimodal in ((TruthParameters(), 0, False), (LEADING_TRUTH, 3, True)):
        t = realistic_table(truth, SMALL, N=4096, finite_size=None, realisations=None, seed=seed)
        lead = fit_scaling(t, "p", "leading", rate_max=1e-3, **KW)
        c = fit_scaling(t, "p", "corrections", rate_max=1e-3, leading=lead, **KW)
        rec = selection_probe(c, t)
        assert rec["multimodal"] is multimodal, rec
        assert (rec["n_points"] != rec["n_points_free"]) is multimodal
        assert selection_probe(lead, t) is None  # leading form: nothing to probe
