"""The measured correlation length in ``bagnold-analysis report --xi`` (issue 42), as numbers: the
state points of the ``--xi`` tables (:mod:`.table.measured_xi`), the power law near the headline
phi_J beside the fit's 1/z, the plateaus below phi_J, the N-pairs of the ``--xi`` tables (their
union) against the measured L/xi, and the finite-size rule over the main table row by row
(measured against the law). The markdown is :func:`.report.campaign_markdown.render_xi`; the
figures are :mod:`.figures.campaign`'s."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from ..scaling.choices import headline, size_inv_z
from ..table.finite_size import BASES, MIN_L_OVER_XI, row_verdicts
from ..table.load import TableFile
from ..table.measured_xi import study
from .campaign import union

XI_FIGURES = ("fig23_xi_rate.png", "fig24_xi_phi.png", "fig25_pairs_measured_xi.png")


def xi_numbers(main: pd.DataFrame, xi: Sequence[TableFile], nums: dict) -> dict:
    """The record of the module doc; ``main``: the main table with the measured xi attached
    (:func:`.table.measured_xi.attach`), ``nums``: the report's numbers so far (the headline
    leading fit of p gives phi_J, 1/z and the rule's A)."""
    h = headline(nums["leading"], "p")
    phi_J = h["phi_J"]["value"] if h is not None else float(np.median(main["phi"]))
    inv_z, how = size_inv_z(h)
    res = study([t.table for t in xi], [t.arg for t in xi], [union([t.table for t in xi])],
                phi_J=phi_J, inv_z_fit=inv_z, inv_z_fit_source=how)  # fmt: skip
    res["tables"] = [{"table": t.arg, "sha256": t.sha256, "n_rows": int(len(t.table))} for t in xi]
    size = ((h or {}).get("left_out") or {}).get("finite_size") or {}
    A, c = size.get("A"), size.get("c", MIN_L_OVER_XI)
    res["rule"] = {"A": A, "inv_z": inv_z, "c": c, "inv_z_source": how}
    if A is not None:
        res["rule"].update(row_verdicts(main, A, inv_z, c))
    res["headline_basis"] = {}
    for obs in ("p", "sigma"):
        r = headline(nums["leading"], obs)
        fs = ((r or {}).get("left_out") or {}).get("finite_size") or {}
        res["headline_basis"][obs] = {"rate_max": (r or {}).get("rate_max"),
                                      "basis": fs.get("basis") or {b: None for b in BASES}}  # fmt: skip
    return res
