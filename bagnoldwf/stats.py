"""Steady-state averages with honest error bars from correlated time series (pure numpy).

Blocking analysis (Flyvbjerg and Petersen, J. Chem. Phys. 91, 461 (1989)): the series is halved
repeatedly by averaging neighbouring pairs; the naive standard error of the mean grows with the
block length until blocks are longer than the correlation time, then stays on a plateau. The
plateau level is the first one whose estimate agrees, within its own uncertainty
err/sqrt(2(n_blocks-1)), with every later level that still has at least MIN_BLOCKS blocks.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

MIN_BLOCKS = 16  #: levels with fewer blocks are too noisy to judge the plateau


@dataclass(frozen=True)
class Estimate:
    mean: float
    err: float
    tau: float  #: integrated autocorrelation time, in samples, from (err/naive_err)^2 / 2
    n: int  #: samples used
    block: int  #: block length at the plateau (samples)
    plateau: bool  #: False when no plateau was reached: err is then a lower bound

    def as_dict(self, prefix: str) -> dict:
        return {
            f"{prefix}{k}" if k != "mean" else prefix.rstrip("_"): v
            for k, v in asdict(self).items()
        }


def _levels(x: np.ndarray):
    """(block length, block means) at every level with >= MIN_BLOCKS blocks."""
    out, b, y = [], 1, np.asarray(x, dtype=float)
    while len(y) >= MIN_BLOCKS:
        out.append((b, y))
        m = len(y) // 2
        y = 0.5 * (y[0 : 2 * m : 2] + y[1 : 2 * m : 2])
        b *= 2
    return out


def _sem(y: np.ndarray) -> float:
    return float(np.std(y, ddof=1) / np.sqrt(len(y)))


def plateau_level(x: np.ndarray) -> tuple[int, bool]:
    """Index of the blocking level at the plateau, and whether a plateau was found."""
    lv = _levels(x)
    if not lv:
        raise ValueError(f"blocking needs at least {MIN_BLOCKS} samples, got {len(x)}")
    errs = np.array([_sem(y) for _, y in lv])
    dels = errs / np.sqrt(2.0 * (np.array([len(y) for _, y in lv]) - 1))
    for k in range(len(lv)):
        later = slice(k + 1, None)
        if np.all(errs[k] + dels[k] >= errs[later] - dels[later]) and k < len(lv) - 1:
            return k, True
    return int(np.argmax(errs)), False


def blocking(x: np.ndarray, level: int | None = None) -> Estimate:
    """Mean and standard error of a stationary correlated series by blocking."""
    x = np.asarray(x, dtype=float)
    if not np.isfinite(x).all():
        raise ValueError("series has non-finite values")
    lv = _levels(x)
    k, ok = plateau_level(x) if level is None else (min(level, len(lv) - 1), True)
    b, y = lv[k]
    err = _sem(y)
    naive = _sem(x)
    tau = 0.5 * (err / naive) ** 2 if naive > 0 else 0.5
    return Estimate(mean=float(np.mean(x)), err=err, tau=tau, n=len(x), block=b, plateau=ok)


def ratio(num: np.ndarray, den: np.ndarray) -> Estimate:
    """<num>/<den> with a jackknife error over blocks at the coarser plateau of the two series."""
    num, den = np.asarray(num, float), np.asarray(den, float)
    kn, okn = plateau_level(num)
    kd, okd = plateau_level(den)
    k = max(kn, kd)
    b, yn = _levels(num)[k]
    _, yd = _levels(den)[k]
    n = len(yn)
    sn, sd = yn.sum(), yd.sum()
    jack = (sn - yn) / (sd - yd)
    r = float(num.mean() / den.mean())
    err = float(np.sqrt((n - 1) / n * np.sum((jack - jack.mean()) ** 2)))
    return Estimate(mean=r, err=err, tau=float("nan"), n=len(num), block=b, plateau=okn and okd)
