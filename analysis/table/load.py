"""Reading and validating the state-point table, as ``bagnoldwf table`` writes it.

One row per run, (N, phi, rate, seed), with columns ``phi, rate, p, p_err, sigma, sigma_err`` and
optionally ``N, strain, mu, mu_err, seed, errors_converged``: a state point run with several seeds
(independent realisations) keeps one row per seed, so that the fits see the realisation scatter
(:mod:`.table.realisations`). Units: d_s = 1, k_e = 1, m_s = 1, so rates are in 1/tau_e and stresses in
k_e/d_s^2. ``p`` and ``sigma`` are the elastic pressure and shear stress of Eq. (9).
"""

from __future__ import annotations

import hashlib
import io
import os
from dataclasses import dataclass, field, replace

import numpy as np
import pandas as pd

from ..errors import AnalysisError

REQUIRED = ("phi", "rate", "p", "p_err", "sigma", "sigma_err")
OPTIONAL = ("N", "strain", "mu", "mu_err", "seed")
#: the rows of one run: a second row with the same key is a duplicate, not a realisation
KEY = ("N", "phi", "rate", "seed")
OBSERVABLES = ("p", "sigma", "mu")
#: the largest |O| and error, and the smallest error, a fit takes (k_e/d_s^2 for p and sigma):
#: the fits square O/dO and products of them, which past these overflow a float (a p of 1e308
#: ended the fit in "SVD did not converge"); a stress of a soft-disk run is below k_e/d_s^2 ~ 1
VALUE_MAX, ERROR_MIN = 1e100, 1e-100


def load_table(source: str | os.PathLike | pd.DataFrame) -> pd.DataFrame:
    """Read a CSV file (or take a DataFrame) and validate the control parameters.

    Checks that the required columns exist and are numeric, that every ``rate`` is finite and
    positive and every ``phi`` finite and in (0, 1). Observables are validated later, per
    observable, by :func:`observable_data`, so that a bad sigma column does not block a fit of p.
    If ``mu`` is absent it is computed as sigma/p with an error propagated as if p and sigma were
    uncorrelated (an over-estimate: they are positively correlated in a real run).

    ``errors_converged`` (optional) is read as a boolean (True/False, 1/0); :mod:`.table.row_rules` leaves
    the rows whose errors did not converge out of the fits by default. Two rows with the same
    (N, phi, rate, seed) are refused: one run, two results.

    Returns a new DataFrame sorted by (phi, rate, N, seed); the input is never modified.
    """
    df = source.copy() if isinstance(source, pd.DataFrame) else _read_csv(source)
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
    if "errors_converged" in df.columns:
        df["errors_converged"] = _booleans(df["errors_converged"])
    _check_duplicates(df)
    if "mu" not in df.columns:
        df["mu"] = df["sigma"] / df["p"]
        df["mu_err"] = np.abs(df["mu"]) * np.hypot(
            df["sigma_err"] / df["sigma"], df["p_err"] / df["p"]
        )
    elif "mu_err" not in df.columns:
        raise AnalysisError("table has a 'mu' column but no 'mu_err'")
    order = [c for c in ("phi", "rate", "N", "seed") if c in df.columns]
    return df.sort_values(order, kind="stable").reset_index(drop=True)


@dataclass(frozen=True)
class TableFile:
    """A table file read once, at the edge (the command line, the report's writer): the path as
    given (``arg``, quoted in every command), the table parsed and validated from its bytes
    (:func:`load_table`) and the sha256 of those same bytes. Below the edge every function takes
    the loaded table."""

    arg: str
    table: pd.DataFrame = field(repr=False)
    sha256: str


def read_table(path: str | os.PathLike) -> TableFile:
    """The table file ``path`` read once: its bytes hashed and parsed (:class:`TableFile`)."""
    data = _read_bytes(path)
    return TableFile(os.fspath(path), load_table(_parse_csv(data, path)),
                     hashlib.sha256(data).hexdigest())  # fmt: skip


def _read_csv(source) -> pd.DataFrame:
    """The CSV file ``source``; a missing file, a directory or an unreadable file refused by name."""
    return _parse_csv(_read_bytes(source), source)


def _read_bytes(source) -> bytes:
    path = os.fspath(source)
    if os.path.isdir(path):
        raise AnalysisError(f"table {path!r} is a directory, not a CSV file: give its table.csv")
    try:
        with open(path, "rb") as fh:
            return fh.read()
    except FileNotFoundError as exc:
        raise AnalysisError(f"table file not found: {source}") from exc
    except OSError as exc:  # a device, a permission, a FIFO
        raise AnalysisError(f"cannot read table {source}: {exc}") from exc


def _parse_csv(data: bytes, source) -> pd.DataFrame:
    try:
        return pd.read_csv(io.BytesIO(data))
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise AnalysisError(f"cannot parse table {source} as CSV: {exc}") from exc


def _booleans(col: pd.Series) -> pd.Series:
    """A column of True/False (or 1/0, yes/no) as booleans; anything else refused by name."""
    words = {"true": True, "false": False, "1": True, "0": False, "1.0": True, "0.0": False,
             "yes": True, "no": False}  # fmt: skip
    out = col.map(
        lambda v: bool(v) if isinstance(v, (bool, np.bool_)) else words.get(str(v).lower())
    )
    bad = out.isna()
    if bad.any():
        raise AnalysisError(
            f"column 'errors_converged' must be True or False; bad rows {list(col.index[bad][:5])} "
            "(first 5 shown)"
        )
    return out.astype(bool)


def _check_duplicates(df: pd.DataFrame) -> None:
    key = [c for c in KEY if c in df.columns]
    dup = df.duplicated(key, keep=False)
    if dup.any():
        rows = list(df.index[dup][:5])
        raise AnalysisError(
            f"{int(dup.sum())} rows repeat a run's key {key} (rows {rows}, first 5 shown): a "
            "state point run with several seeds needs a seed column that tells them apart"
        )


def realisation_counts(table: pd.DataFrame) -> pd.Series:
    """Seeds per state point (N, phi, rate): how many independent realisations each has."""
    key = [c for c in ("N", "phi", "rate") if c in table.columns]
    return table.groupby(key).size()


def seed_means(df: pd.DataFrame, obs: str) -> pd.DataFrame:
    """One row per (phi, rate) of ``df`` (one N): the mean of ``obs`` over its seeds, the error
    of that mean from the runs' own errors (sqrt(sum err^2) / n: independent realisations), the
    realisations' range (``min``, ``max``) and their number (``count``). What Fig. 17 draws and
    the report's finite-size table quotes."""
    g = df.groupby(["phi", "rate"])
    out = g[obs].agg(["mean", "min", "max", "count"]).reset_index()
    out["err"] = (g[f"{obs}_err"].apply(lambda e: float(np.sqrt((e**2).sum())) / len(e))).to_numpy()
    return out


@dataclass(frozen=True)
class ObservableData:
    """The rows of one observable that a fit may use, as float arrays of equal length.

    ``error`` is what the fit weights by: the run's own error ``noise`` and, where a realisation
    term is measured (:mod:`.table.realisations`), the realisation scatter ``rel * |value|`` added in
    quadrature. ``cell`` is the index of the term's cell that gave ``rel`` (-1: none), through
    which the bootstrap draws that cell's scatter from its uncertainty."""

    observable: str
    phi: np.ndarray
    rate: np.ndarray
    value: np.ndarray
    error: np.ndarray
    n_dropped: int
    N: np.ndarray | None = None
    noise: np.ndarray | None = None
    rel: np.ndarray | None = None
    cell: np.ndarray | None = None

    def __len__(self) -> int:
        return self.phi.size

    @property
    def noise_error(self) -> np.ndarray:
        """The runs' own errors, without any realisation term."""
        return self.error if self.noise is None else self.noise

    def take(self, mask: np.ndarray) -> ObservableData:
        """The rows where ``mask`` is True."""
        arrays = {k: (None if getattr(self, k) is None else getattr(self, k)[mask])
                  for k in ("phi", "rate", "value", "error", "N", "noise", "rel", "cell")}  # fmt: skip
        return replace(self, **arrays)


def observable_data(
    table: pd.DataFrame, observable: str, *, drop_invalid: bool = False
) -> ObservableData:
    """Arrays (phi, rate, O, dO) for ``observable`` in ``{'p', 'sigma', 'mu'}``.

    A row is invalid if O or dO is NaN/inf, if dO <= 0 (a zero error would give it infinite
    weight), or, for p and sigma, if O <= 0 (the scaling forms are positive). By default any invalid
    row raises :class:`AnalysisError` naming the rows, as does a row beyond VALUE_MAX or below
    ERROR_MIN (the fits would overflow); with ``drop_invalid=True`` they are dropped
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
    huge = ok & ((np.abs(value) > VALUE_MAX) | (error > VALUE_MAX) | (error < ERROR_MIN))
    if huge.any() and not drop_invalid:
        rows = list(np.flatnonzero(huge)[:5])
        raise AnalysisError(
            f"{int(huge.sum())} row(s) have |{observable}| or {err_col} beyond what a fit takes "
            f"(|{observable}| and {err_col} <= {VALUE_MAX:g}, {err_col} >= {ERROR_MIN:g}; rows "
            f"{rows}, first 5 shown, after sorting by phi, rate): fix the table or pass "
            "drop_invalid=True (CLI: --drop-invalid) to leave them out"
        )
    ok &= ~huge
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
    N = table["N"].to_numpy(float)[ok] if "N" in table.columns else None
    return ObservableData(
        observable=observable,
        phi=table["phi"].to_numpy(float)[ok],
        rate=table["rate"].to_numpy(float)[ok],
        value=value[ok],
        error=error[ok],
        n_dropped=n_bad,
        N=N,
    )
