"""The one exception type of the analysis package."""

from __future__ import annotations


class AnalysisError(ValueError):
    """Invalid input to an analysis step: a bad table, an unknown option or an impossible window.

    Numerical trouble inside a fit (no convergence, a singular Jacobian, a selection that never
    settles) is *not* raised: it is reported on the result as ``converged=False`` with a message, so
    that a window scan can go on and show where the trouble is.
    """
