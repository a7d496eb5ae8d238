"""What a record (numbers.json, a --json answer, figures.json) holds of a number: the float, or
None where there is none (None, NaN, inf: JSON has no NaN)."""

from __future__ import annotations

import numpy as np


def finite(v) -> float | None:
    """``float(v)``, or None for None, NaN and inf."""
    if v is None:
        return None
    v = float(v)
    return v if np.isfinite(v) else None
