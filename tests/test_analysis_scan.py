"""Window scans and the drift / agreement verdicts (Sec. V A vs V B)."""

import numpy as np
import pytest
from bagnold_analysis.scaling.scan import default_rate_max_grid, drift_verdict, scan, summarize
from bagnold_analysis.validation.synthetic import synthetic_table


@pytest.fixture(scope="module")
def result():
    t = synthetic_table(seed=21)
    return scan(t, rate_max=[1e-4, 5e-5, 2e-5], x_max=[0.3, 0.4])


def _verdicts(res, model, obs, params=("phi_J", "q", "inv_znu")):
    return {
        d["parameter"]: d["verdict"]
        for d in res.verdict["drift"]
        if d["model"] == model and d["observable"] == obs and d["parameter"] in params
    }


def test_leading_form_drifts_corrections_form_is_stable(result):
    for obs in ("p", "sigma"):
        assert set(_verdicts(result, "leading", obs).values()) == {"drifts"}, obs
        assert set(_verdicts(result, "corrections", obs).values()) == {"stable"}, obs
    summary = " ".join(result.verdict["summary"])
    assert "leading fit of p: NOT self-consistent" in summary


def test_p_and_sigma_agree_only_with_corrections(result):
    agree = {(a["model"], a["parameter"]): a["verdict"] for a in result.verdict["agreement"]}
    assert agree[("leading", "q")] == "disagree"
    assert all(agree[("corrections", k)] == "agree" for k in ("phi_J", "q", "inv_znu"))


def test_scan_table_has_every_window(result):
    df = result.to_frame()
    assert len(df) == 2 * 2 * 3 * 2
    assert set(df["rate_max"]) == {1e-4, 5e-5, 2e-5} and set(df["x_max"]) == {0.3, 0.4}
    entries = result.to_json_list()
    assert all({"rate_max", "x_max", "phi_J", "converged"} <= set(e) for e in entries)


def test_drift_verdict_on_constructed_values():
    """Two windows 1 sigma apart are stable, 5 sigma apart drift; the trend is named."""

    class F:
        def __init__(self, rm, v, e):
            self.observable, self.model, self.x_max, self.rate_max = "p", "leading", 0.4, rm
            self.converged, self.names = True, ("phi_J", "q", "inv_znu")
            self.params, self.stderr = np.array([v, 0.4, 0.3]), np.array([e, 0.01, 0.01])
            self.derived = {}

        def value(self, n):
            return float(self.params[self.names.index(n)]) if n in self.names else np.nan

        def error(self, n):
            return float(self.stderr[self.names.index(n)]) if n in self.names else np.nan

    stable = drift_verdict([F(1e-4, 0.8420, 1e-4), F(1e-5, 0.84214, 1e-4)])
    drift = drift_verdict([F(1e-4, 0.8410, 1e-4), F(1e-5, 0.8417, 1e-4)])
    pick = lambda rows: next(d for d in rows if d["parameter"] == "phi_J")  # noqa: E731
    assert pick(stable)["verdict"] == "stable"
    assert pick(drift)["verdict"] == "drifts" and pick(drift)["max_z"] > 4.9
    assert pick(drift)["trend"].startswith("increases")
    # the sentence names the pair of windows the largest z is between, not only the end points:
    # three windows whose ends agree while the middle one is 5 sigma off
    bump = drift_verdict([F(1e-4, 0.8410, 1e-4), F(3e-5, 0.8417, 1e-4), F(1e-5, 0.8411, 1e-4)])
    assert pick(bump)["verdict"] == "drifts"
    assert (
        pick(bump)["worst_pair"]
        == "0.841 +- 0.0001 at rate_max 0.0001 against 0.8417 +- 0.0001 at 3e-05"
    )
    line = next(x for x in summarize(bump, [], 3.0) if "NOT" in x)
    assert "at rate_max 0.0001 against 0.8417" in line and "(0.841 -> 0.8411)" in line


def test_default_rate_max_grid_leaves_three_rates():
    t = synthetic_table(seed=1)
    grid = default_rate_max_grid(t, n=5)
    rates = np.unique(t["rate"])
    assert len(grid) == 5 and grid[0] == rates.max()
    assert all((rates <= g).sum() >= 3 for g in grid)
