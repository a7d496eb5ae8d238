"""Reading and validating the state-point table of ``shared/MODEL.md``.

One row per state point (phi, rate) with columns ``phi, rate, p, p_err, sigma, sigma_err`` and
optionally ``N, strain, mu, mu_err``. Units: d_s = 1, k_e = 1, m_s = 1, so rates are in 1/tau_e and
stresses in k_e/d_s^2. ``p`` and ``sigma`` are the elastic pressure and shear stress of Eq. (9).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import pandas as pd

from .errors import AnalysisError

REQUIRED = ("phi", "rate", "p", "p_err", "sigma", "sigma_err")
OPTIONAL = ("N", "strain", "mu", "mu_err")
OBSERVABLES = ("p", "sigma", "mu")


def load_table(source: str | os.PathLike | pd.DataFrame) -> pd.DataFrame:
    """Read a CSV file (or take a DataFrame) and validate the control parameters.

    Checks that the required columns exist and are numeric, that every ``rate`` is finite and
    positive and every ``phi`` finite and in (0, 1). Observables are validated later, per
    observable, by :func:`observable_data`, so that a bad sigma column does not block a fit of p.
    If ``mu`` is absent it is computed as sigma/p with an error propagated as if p and sigma were
    uncorrelated (an over-estimate: they are positively correlated in a real run).

    Returns a new DataFrame sorted by (phi, rate); the input is never modified.
    """
    if isinstance(source, pd.DataFrame):
        df = source.copy()
    else:
        try:
            df = pd.read_csv(source)
        except FileNotFoundError as exc:
            raise AnalysisError(f"table file not found: {source}") from exc
        except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
            raise AnalysisError(f"cannot parse table {source} as CSV: {exc}") from exc
    df.columns = [str(c).strip() for c in df.columns]
    missing = [c for c in REQUIRED if c not in df.columns]
    if missing:
        raise AnalysisError(
            f"table lacks required column(s) {missing}; required are {list(REQUIRED)}, "
            f"optional {list(OPTIONAL)}"
        )
    if len(df) == 0:
        raise AnalysisError("table has no rows")
    for col in REQUIRED + tuple(c for c in OPTIONAL if c in df.columns):
        try:
            df[col] = pd.to_numeric(df[col], errors="raise").astype(float)
        except (ValueError, TypeError) as exc:
            raise AnalysisError(f"column {col!r} is not numeric: {exc}") from exc
    bad_rate = ~(np.isfinite(df["rate"]) & (df["rate"] > 0))
    if bad_rate.any():
        rows = list(df.index[bad_rate][:5])
        raise AnalysisError(f"rate must be finite and > 0; bad rows {rows} (first 5 shown)")
    bad_phi = ~(np.isfinite(df["phi"]) & (df["phi"] > 0) & (df["phi"] < 1))
    if bad_phi.any():
        rows = list(df.index[bad_phi][:5])
        raise AnalysisError(f"phi must be finite and in (0, 1); bad rows {rows} (first 5 shown)")
    if "mu" not in df.columns:
        df["mu"] = df["sigma"] / df["p"]
        df["mu_err"] = np.abs(df["mu"]) * np.hypot(
            df["sigma_err"] / df["sigma"], df["p_err"] / df["p"]
        )
    elif "mu_err" not in df.columns:
        raise AnalysisError("table has a 'mu' column but no 'mu_err'")
    return df.sort_values(["phi", "rate"], kind="stable").reset_index(drop=True)


@dataclass(frozen=True)
class ObservableData:
    """The rows of one observable that a fit may use, as float arrays of equal length."""

    observable: str
    phi: np.ndarray
    rate: np.ndarray
    value: np.ndarray
    error: np.ndarray
    n_dropped: int

    def __len__(self) -> int:
        return self.phi.size


def observable_data(
    table: pd.DataFrame, observable: str, *, drop_invalid: bool = False
) -> ObservableData:
    """Arrays (phi, rate, O, dO) for ``observable`` in ``{'p', 'sigma', 'mu'}``.

    A row is invalid if O or dO is NaN/inf, if dO <= 0 (a zero error would give it infinite
    weight), or, for p and sigma, if O <= 0 (the scaling forms are positive). By default any invalid
    row raises :class:`AnalysisError` naming the rows; with ``drop_invalid=True`` they are dropped
    and counted in ``n_dropped``.
    """
    if observable not in OBSERVABLES:
        raise AnalysisError(f"observable must be one of {OBSERVABLES}, got {observable!r}")
    err_col = f"{observable}_err"
    if observable not in table.columns or err_col not in table.columns:
        raise AnalysisError(f"table lacks columns {observable!r} and {err_col!r}")
    value = table[observable].to_numpy(float)
    error = table[err_col].to_numpy(float)
    ok = np.isfinite(value) & np.isfinite(error) & (error > 0)
    if observable != "mu":
        ok &= value > 0
    n_bad = int((~ok).sum())
    if n_bad and not drop_invalid:
        rows = list(np.flatnonzero(~ok)[:5])
        raise AnalysisError(
            f"{n_bad} row(s) have NaN/inf or non-positive {observable!r} or {err_col!r} "
            f"(rows {rows}, first 5 shown, after sorting by phi, rate); fix the table or pass "
            f"drop_invalid=True (CLI: --drop-invalid) to leave them out"
        )
    if ok.sum() == 0:
        raise AnalysisError(f"no valid rows for observable {observable!r}")
    return ObservableData(
        observable=observable,
        phi=table["phi"].to_numpy(float)[ok],
        rate=table["rate"].to_numpy(float)[ok],
        value=value[ok],
        error=error[ok],
        n_dropped=n_bad,
    )
