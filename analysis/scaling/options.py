"""What the fits of one command share beyond their window and form (:class:`FitOptions`), and
the prior on f2's exponent they default to (:data:`F2_PRIOR`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, fields

from ..table.row_rules import RowRules

#: width W of the Gaussian prior b_n x_max^n ~ N(0, W^2), n >= 1, on the exponent of f2 in
#: Eq. (36) (corrections form; x_max 1 where the window has none). Without it the exponential f2
#: admits minima with b_0 -> 0 or < 0 and |b_n| ~ 10-1000 that localise f2 on a few points.
#: Measured on synthetic tables with a weak correction (coverage.WEAK, rate_max 1e-5, x_max 0.3,
#: omega/z held at its true value, 40 tables): the pull (phi_J - truth)/error had mean -1.47 and
#: sd 2.55 without the prior, -0.01 and 1.12 with W = 1. W = 2 lets f2 vary by e^2 per term
#: across the window, more than any scaling function of the paper; the fit's chi^2, dof and
#: p-value count the data only.
F2_PRIOR = 2.0


@dataclass(frozen=True)
class FitOptions:
    """What the fits of one command share beyond their window and form, one object for
    :func:`.scaling.fit.fit_scaling` and :func:`.scaling.scan.scan` (their ``options``; the CLI builds
    one): ``bootstrap`` > 0 replaces the covariance errors by those of that many parametric
    bootstrap replicas (:mod:`.scaling.bootstrap`), drawn from ``seed`` on ``workers`` processes
    (default all cores); ``f2_prior`` (corrections form) is the width of the prior on f2's
    exponent (:data:`F2_PRIOR`; None or 0: none, the plain least squares of the paper); ``rows``
    the row rules (:mod:`.table.row_rules`; None: the defaults); ``progress(done, total,
    label)`` hears of the bootstrap and the scan's windows."""

    bootstrap: int = 0
    seed: int = 0
    workers: int | None = None
    f2_prior: float | None = F2_PRIOR
    rows: RowRules | None = None
    progress: Callable | None = field(default=None, compare=False)

    @staticmethod
    def resolve(options: FitOptions | None, *values) -> tuple:
        """``values`` (bootstrap, seed, workers, f2_prior, rows, progress, in this order), or
        those of ``options`` where it is given."""
        if options is None:
            return values
        return tuple(getattr(options, f.name) for f in fields(FitOptions))
