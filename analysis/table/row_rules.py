"""Which rows a fit uses and with which errors: the three rules every scaling fit applies.

1. **Unconverged errors.** Rows with ``errors_converged = False`` (the run's autocorrelation
   time was not resolved, so its error is a guess) are left out by default, and counted;
   ``include_unconverged`` keeps them.
2. **Finite size** (:mod:`.table.finite_size`). Rows with L/xi < c are left out: L/xi measured where a
   row has it (its run's velocity correlations, or another run's at its state point attached by
   :func:`.table.measured_xi.attach`), else from the law xi = A rate^(-1/z), the record counting
   the rows of each basis. The law's 1/z = (1/z nu) nu comes from the fit itself: the first pass cuts with the paper's
   1/z nu = 0.32, the fit's own 1/z nu then recomputes the cut, and where that excludes rows the
   first pass kept, the fit is repeated without them too (the union of both cuts: the rule never
   keeps a row that either pass calls unsafe). ``SizeRule(c=0)`` keeps every row.
3. **Realisation scatter** (:mod:`.table.realisations`): measured from the table's state points with
   two or more seeds (or from another table, ``realisation_from``), added to each row's error,
   drawn in the bootstrap; the fit says where it is unmeasured.

What each rule did is the fit's ``rows`` record (:meth:`.scaling.result.FitResult.to_dict`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from .. import paper
from ..errors import AnalysisError
from .finite_size import (
    A_DEFAULT,
    BASES,
    INV_Z_REF,
    NU,
    Amplitude,
    SizeRule,
    row_l_over_xi,
)
from .load import TableFile, load_table
from .realisations import RealisationTerm, measure

#: the 1/z of the finite-size rule's first pass: the paper's 1/z nu times NU
PRIOR_INV_Z = INV_Z_REF
REALISATION_MODES = ("auto", "off")


@dataclass(frozen=True)
class RowRules:
    """The three rules of the module doc. ``realisation``: "auto" (measured from
    ``realisation_from``: a table, a path or a :class:`.table.load.TableFile`, else from the
    fitted table), "off", or a ready
    :class:`.table.realisations.RealisationTerm`; ``realisation_assumed``: a relative scatter for the
    rows no measurement reaches."""

    include_unconverged: bool = False
    size: SizeRule = field(default_factory=SizeRule)
    realisation: object = "auto"
    realisation_from: object = field(default=None, compare=False, repr=False)
    realisation_assumed: float | None = None
    twin: bool = True  #: also fit without the realisation term where it is active

    def __post_init__(self):
        if not isinstance(self.realisation, RealisationTerm) and (
            self.realisation not in REALISATION_MODES
        ):
            raise AnalysisError(
                f"realisation must be one of {REALISATION_MODES} or a RealisationTerm, got "
                f"{self.realisation!r}"
            )

    @classmethod
    def fixed(cls, term: RealisationTerm | None) -> RowRules:
        """No cuts, the given term: for the fits of rows another fit already chose."""
        return cls(include_unconverged=True, size=SizeRule(c=0.0),
                   realisation=term if term is not None else "off", twin=False)  # fmt: skip

    def converged(self, table: pd.DataFrame, in_window: np.ndarray) -> tuple[pd.DataFrame, dict]:
        """The table without the rows whose errors did not converge, and what was left out of
        the fit's window (``in_window``: its rows)."""
        rec = {"include_unconverged": self.include_unconverged, "n": 0, "at": []}
        if self.include_unconverged or "errors_converged" not in table.columns:
            rec["column"] = "errors_converged" in table.columns
            return table, rec
        bad = ~table["errors_converged"].to_numpy(bool)
        rec.update(column=True, n=int((bad & in_window).sum()), at=_where(table[bad & in_window]),
                   n_table=int(bad.sum()))  # fmt: skip
        return table[~bad].reset_index(drop=True), rec

    def term(self, table: pd.DataFrame, observable: str) -> RealisationTerm:
        if isinstance(self.realisation, RealisationTerm):
            return self.realisation
        if self.realisation == "off":
            return RealisationTerm(observable, (), None, "off")
        if self.realisation_from is not None:
            src = self.realisation_from
            if isinstance(src, TableFile):  # read once at the edge (the command line)
                name, src = src.arg, src.table
            else:
                name, src = (src if isinstance(src, str) else "another table"), load_table(src)
            return measure(src, observable, assumed=self.realisation_assumed, source=str(name))
        return measure(table, observable, assumed=self.realisation_assumed)


def obs_window(table: pd.DataFrame, window: dict) -> np.ndarray:
    """The rows of the table inside a fit's window (rate_max, phi_min, phi_max; None: no cut)."""
    m = np.ones(len(table), bool)
    if window["rate_max"] is not None:
        m &= table["rate"].to_numpy(float) <= window["rate_max"] * (1 + 1e-9)
    if window["phi_min"] is not None:
        m &= table["phi"].to_numpy(float) >= window["phi_min"] - 1e-12
    if window["phi_max"] is not None:
        m &= table["phi"].to_numpy(float) <= window["phi_max"] + 1e-12
    return m


def under_size_rule(table: pd.DataFrame, rule: SizeRule, in_window, fit, observable: str):
    """``fit(rows)`` under the finite-size rule with 1/z from the fit (module doc, rule 2):
    (the fit, the rows kept, the rule's record)."""
    if not rule.active or "N" not in table.columns:
        amp = Amplitude(A_DEFAULT, np.nan, np.nan, False, np.nan, np.nan, np.nan, 0, PRIOR_INV_Z,
                        "-")  # fmt: skip
        keep = np.ones(len(table), bool)
        return fit(table), table, size_record(rule, table, keep, in_window, amp, PRIOR_INV_Z, "-")
    if rule.inv_z is not None:
        inv_z, how = rule.inv_z, "given"
    else:
        inv_z, how = PRIOR_INV_Z, f"the paper's 1/z nu = {paper.INV_ZNU:g} times nu = {NU:g}"
    amp = rule.amplitude(table, observable, inv_z)
    keep = rule.mask(table, amp.A, inv_z)
    res = fit(table[keep])
    s, e = res.value("inv_znu"), res.error("inv_znu")
    if rule.inv_z is None and res.converged and s > 0 and e < s:
        inv_z = s * NU
        amp = rule.amplitude(table, observable, inv_z)
        both = keep & rule.mask(table, amp.A, inv_z)
        how = f"the fit's 1/z nu = {s:.3g} times nu = {NU:g}"
        if np.any(in_window & keep & ~both):
            res = fit(table[both])
            how += (" (second pass: the rows the first pass, with the paper's 1/z nu, kept and "
                    "this 1/z calls unsafe left out too)")  # fmt: skip
        keep = both
    elif rule.inv_z is None:
        how += " (the fit's own 1/z nu is not determined: the first pass stands)"
    return res, table[keep], size_record(rule, table, keep, in_window, amp, inv_z, how)


def size_record(rule: SizeRule, table: pd.DataFrame, keep: np.ndarray, in_window: np.ndarray,
                amp, inv_z: float, how: str) -> dict:  # fmt: skip
    """What the finite-size rule did: its c, A (and where A came from), 1/z, and the rows inside
    the fit's window it left out, by N and rate."""
    rec = {"c": rule.c, "active": rule.active, "A": amp.A, "A_source": amp.source,
           "inv_z": float(inv_z), "inv_z_source": how, "nu": NU}  # fmt: skip
    if not rule.active:
        rec.update(n=0, at=[], note="finite-size rule off: every row enters")
        return rec
    if "N" not in table.columns:
        rec.update(n=0, at=[], note="the table has no N column: the finite-size rule cannot apply")
        return rec
    out = in_window & ~keep
    rec.update(n=int(out.sum()), at=_where(table[out]))
    if len(table):
        lx, basis = row_l_over_xi(table, amp.A, inv_z)
        kept = lx[in_window & keep]
        rec["min_l_over_xi_kept"] = float(kept.min()) if kept.size else None
        # per basis: the window's rows judged on a measured L/xi and on the law's, and left out
        rec["basis"] = {b: {"in_window": int(((basis == b) & in_window).sum()),
                            "left_out": int(((basis == b) & out).sum())} for b in BASES}  # fmt: skip
    return rec


def _where(df: pd.DataFrame) -> list[dict]:
    """Rows grouped by N: the rates (and count) of each."""
    if df.empty:
        return []
    Ns = df["N"] if "N" in df.columns else pd.Series(np.nan, index=df.index)
    out = []
    for n in sorted(set(Ns.fillna(-1.0))):
        sub = df[Ns.fillna(-1.0) == n]
        out.append({"N": None if n == -1.0 else float(n), "n": len(sub),
                    "rates": sorted({float(r) for r in sub["rate"]})})  # fmt: skip
    return out


def describe_excluded(rec: list[dict]) -> str:
    """'N = 1024 at rates 1e-06..3e-05 (12 rows)' for each group of a record's ``at``."""
    parts = []
    for g in rec:
        rates = g["rates"]
        span = f"{rates[0]:g}" if len(rates) == 1 else f"{rates[0]:g}..{rates[-1]:g}"
        n = "N = ?" if g["N"] is None else f"N = {g['N']:g}"
        parts.append(f"{n} at rate{'s' if len(rates) > 1 else ''} {span} ({g['n']} rows)")
    return "; ".join(parts)


def describe_rates(groups: list[dict]) -> str:
    """'N = 1024 at rates 1e-06..3e-05' for each group of {N, rates}."""
    return describe_excluded([{**g, "n": 0} for g in groups]).replace(" (0 rows)", "")
