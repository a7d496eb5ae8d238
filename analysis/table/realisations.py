"""The realisation scatter: how much independent realisations (seeds) of one state point differ
beyond their runs' own errors, measured where a state point has two or more seeds.

Model: the value of run k at state point j is O_jk = mu_j + r_jk + e_jk, with e_jk the run's own
error (honest within one run, docs/model.md) and r_jk ~ N(0, (s mu_j)^2) the realisation offset: the
long-lived structure of a finite system that a run's autocorrelation-time error cannot see (at
N = 1024 near phi_J one realisation is not self-averaging: docs/model.md, issue 27). ``s``, the
relative realisation scatter, depends on N and on the rate; it is measured per cell (N, rate),
pooled over the cell's state points.

Measurement. chi2(s) = sum_j sum_k (O_jk - m_j)^2 / (e_jk^2 + s^2 m_j^2) over the cell's points j
with two or more seeds, m_j their weighted mean at that s, dof = sum_j (n_j - 1). The estimate
solves chi2(s) = dof (s = 0 where chi2(0) <= dof: no excess scatter); its 68 % interval is
{s : chi2.ppf(0.16, dof) <= chi2(s) <= chi2.ppf(0.84, dof)} (chi2(s) falls as s grows), the
Neyman construction of a variance component (where chi2(0) is already below its 16 % quantile,
whose upper end would be 0, the upper end is the s that lowers chi2 by half that band's width:
what the cell could hide; where chi2(0) is below that half width, the s that halves chi2), and the bootstrap draws s* from the same
construction, s* solving chi2(s*) = chi2.ppf(u, dof) with u uniform (its confidence
distribution): the replicas carry the uncertainty of the term, not only its value.

Carrying it to single-seed rows (:data:`RULE`): a row takes the s of its own cell (N, rate) where
that is measured; else, at the same N, the larger s of the nearest measured rates above and below
(inside the measured rate range only: the scatter grows as the rate falls, so a value carried
below the range would be a guess); else the row is *unmeasured*: no term, or the ``assumed``
relative scatter where the user gives one, and every fit says which rows these are.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import pandas as pd
from scipy import stats

from ..errors import AnalysisError
from ..finite import finite as _num
from .load import ObservableData, observable_data

LEVEL = 0.6827
S_MAX = 10.0  #: the largest relative scatter the grid explores (1000 %): far beyond any cell
_GRID = np.concatenate([[0.0], np.geomspace(1e-4, S_MAX, 240)])
_RTOL = 1e-6  # rates equal to this relative tolerance share a cell
RULE = (
    "a row takes the relative realisation scatter of its own (N, rate) cell where >= 2 seeds "
    "of a state point measure it; else, at the same N, the larger of the nearest measured rates "
    "above and below; else it is unmeasured (no term, or the assumed value)"
)


@dataclass(frozen=True)
class Cell:
    """The measured relative realisation scatter of one (N, rate), with its chi2(s) curve."""

    N: float
    rate: float
    s: float
    lo: float
    hi: float
    n_points: int  # state points with >= 2 seeds
    dof: int
    chi2_0: float  # chi2 at s = 0: the runs' own errors alone
    chi2: np.ndarray = field(repr=False)  # chi2 on _GRID

    def solve(self, target: float) -> float:
        """The s at which chi2(s) = target (0 if chi2(0) <= target; S_MAX at the cap)."""
        c = self.chi2
        if c[0] <= target:
            return 0.0
        below = np.flatnonzero(c <= target)
        if below.size == 0:
            return S_MAX
        i = below[0]
        t = (c[i - 1] - target) / (c[i - 1] - c[i]) if c[i - 1] != c[i] else 1.0
        return float(_GRID[i - 1] + t * (_GRID[i] - _GRID[i - 1]))

    def draw(self, rng: np.random.Generator) -> float:
        """One draw of s from its confidence distribution (module doc)."""
        return self.solve(float(stats.chi2.ppf(rng.uniform(), self.dof)))

    def to_dict(self) -> dict:
        p = float(stats.chi2.sf(self.chi2_0, self.dof))
        return {"N": _num(self.N), "rate": self.rate, "s": self.s, "s_lo": self.lo,
                "s_hi": self.hi, "n_points": self.n_points, "dof": self.dof,
                "chi2_dof_without": self.chi2_0 / self.dof, "pvalue_without": p}  # fmt: skip


def _chi2_curve(values, errors, group) -> np.ndarray:
    """chi2(s) on _GRID for rows in groups (index array), each group's mean weighted at s."""
    n_g = group.max() + 1
    m = np.bincount(group, values) / np.bincount(group)  # start: the plain mean
    out = np.empty(_GRID.size)
    for k, s in enumerate(_GRID):
        for _ in range(3):  # the weights depend on the mean through s m: a few fixed-point steps
            w = 1.0 / (errors**2 + (s * m[group]) ** 2)
            m = np.bincount(group, w * values, n_g) / np.bincount(group, w, n_g)
        w = 1.0 / (errors**2 + (s * m[group]) ** 2)
        out[k] = float(np.sum(w * (values - m[group]) ** 2))
    return np.minimum.accumulate(out)  # monotone by construction; kills float jitter


def _cell(N, rate, sub: pd.DataFrame, obs: str) -> Cell | None:
    key = sub.groupby("phi")[obs].transform("size")
    sub = sub[key >= 2]
    if sub.empty:
        return None
    group = sub.groupby("phi").ngroup().to_numpy()
    values, errors = sub[obs].to_numpy(float), sub[f"{obs}_err"].to_numpy(float)
    dof = int(len(sub) - (group.max() + 1))
    curve = _chi2_curve(values, errors, group)
    cell = Cell(float(N), float(rate), 0.0, 0.0, 0.0, int(group.max() + 1), dof,
                float(curve[0]), curve)  # fmt: skip
    q_hi, q_lo = (float(stats.chi2.ppf(0.5 + k * LEVEL / 2, dof)) for k in (1, -1))
    lo, hi = cell.solve(q_hi), cell.solve(q_lo)
    # less scatter than the errors say: the Neyman upper end collapses to 0; quote instead what
    # the cell could hide, the s that moves chi2 by half the width of its own 68 % band, or,
    # where chi2(0) is below that half width (a target chi2 cannot reach: the cap), the s that
    # halves chi2
    half = cell.chi2_0 - 0.5 * (q_hi - q_lo)
    hi = max(hi, cell.solve(half if half > 0 else 0.5 * cell.chi2_0))
    return replace(cell, s=cell.solve(float(dof)), lo=lo, hi=hi)


@dataclass(frozen=True)
class RealisationTerm:
    """The measured cells of one observable and the rule that carries them to every row."""

    observable: str
    cells: tuple = ()
    assumed: float | None = None
    source: str = "the table"

    @property
    def measured(self) -> bool:
        return bool(self.cells)

    @property
    def active(self) -> bool:
        """Whether the term changes any error (measured somewhere, or assumed)."""
        return self.measured or bool(self.assumed)

    def lookup(self, N: float, rate: float) -> tuple[int, str]:
        """(cell index or -1, how: measured, carried, assumed or unmeasured) for one row."""
        same = [(i, c) for i, c in enumerate(self.cells) if _same_N(c.N, N)]
        for i, c in same:
            if abs(c.rate - rate) <= _RTOL * rate:
                return i, "measured"
        above = [(c.rate, i) for i, c in same if c.rate > rate]
        below = [(c.rate, i) for i, c in same if c.rate < rate]
        if above and below:
            i_a, i_b = min(above)[1], max(below)[1]
            return (i_a if self.cells[i_a].s >= self.cells[i_b].s else i_b), "carried"
        return -1, ("assumed" if self.assumed else "unmeasured")

    def apply(self, data: ObservableData) -> ObservableData:
        """``data`` with each row's realisation scatter added to its error (module doc)."""
        noise = data.noise_error
        rel, cell = np.zeros(len(data)), np.full(len(data), -1)
        for k, (n, r) in enumerate(zip(_Ns(data), data.rate, strict=True)):
            i, how = self.lookup(n, r)
            cell[k] = i
            rel[k] = self.cells[i].s if i >= 0 else (self.assumed or 0.0)
        err = np.hypot(noise, rel * np.abs(data.value))
        return replace(data, error=err, noise=noise, rel=rel, cell=cell)

    def draw(self, rng: np.random.Generator) -> np.ndarray:
        """One bootstrap draw of every cell's s (module doc)."""
        return np.array([c.draw(rng) for c in self.cells])

    def describe(self, data: ObservableData) -> dict:
        """What the term did to these rows: its cells, how many rows each way, and where it is
        unmeasured ((N, rates) listed)."""
        hows = [self.lookup(n, r)[1] for n, r in zip(_Ns(data), data.rate, strict=True)]
        counts = {k: hows.count(k) for k in ("measured", "carried", "assumed", "unmeasured")}
        where: dict = {}
        for n, r, h in zip(_Ns(data), data.rate, hows, strict=True):
            if h in ("unmeasured", "assumed"):
                where.setdefault(_num(n), set()).add(float(r))
        return {"observable": self.observable, "source": self.source, "rule": RULE,
                "assumed": self.assumed, "cells": [c.to_dict() for c in self.cells],
                "rows": counts, "unmeasured_at": [{"N": n, "rates": sorted(rs)}
                                                   for n, rs in where.items()]}  # fmt: skip


def measure(table: pd.DataFrame, observable: str, *, assumed: float | None = None,
            source: str = "the table") -> RealisationTerm:  # fmt: skip
    """The realisation term of ``observable`` from the table's state points with >= 2 seeds.

    ``assumed``: a relative scatter for the rows no measurement reaches (None: those rows get no
    term, and say so)."""
    if assumed is not None and not (np.isfinite(assumed) and 0 <= assumed < S_MAX):
        raise AnalysisError(
            f"realisation_scatter (--realisation-scatter, the assumed relative scatter) must be "
            f"in [0, {S_MAX:g}), got {assumed}"
        )
    data = observable_data(table, observable, drop_invalid=True) if len(table) else None
    if data is None or len(data) == 0:
        return RealisationTerm(observable, (), assumed, source)
    df = pd.DataFrame({"N": _Ns(data), "phi": data.phi, "rate": data.rate, observable: data.value,
                       f"{observable}_err": data.noise_error})  # fmt: skip
    df["rate_key"] = np.round(np.log(df["rate"]) / _RTOL).astype(np.int64)
    cells = []
    for (n, _), sub in df.groupby(["N", "rate_key"], dropna=False):
        c = _cell(n, float(sub["rate"].iloc[0]), sub, observable)
        if c is not None:
            cells.append(c)
    return RealisationTerm(observable, tuple(cells), assumed, source)


def _Ns(data: ObservableData) -> np.ndarray:
    return data.N if data.N is not None else np.full(len(data), np.nan)


def _same_N(a: float, b: float) -> bool:
    return (np.isnan(a) and np.isnan(b)) or a == b
