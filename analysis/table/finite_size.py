"""Finite size: the box side against the correlation length, the rule that keeps a fit's rows
finite-size safe, and the comparison of N-pairs that measures where the rule must sit.

* Box: L = sqrt(N a / phi) with a = (pi/8)(1 + 1.4^2) = 1.1624 d_s^2, the mean disk area of the
  bidisperse 1:1.4 mixture of equal numbers (Eq. 7: bagnoldwf.model.box_side, which the analysis
  may not import; tests/test_analysis_finite_size.py checks that the two agree). 37.6, 75, 150,
  301, 601 d_s at N = 1024 ... 262144 and phi = 0.843.
* Correlation length: xi = A rate^(-1/z) (d_s; rate in 1/tau_e), 1/z = (1/z nu) nu with the
  fit's 1/z nu and nu = :data:`NU`.
* Rule: a row enters a fit only if L/xi >= c (:data:`MIN_L_OVER_XI`). L/xi is the measured one
  where the row has it (``L_over_xi``, from its run's velocity correlations or attached from
  another run at its state point by :func:`.table.measured_xi.attach`; a curve with no minimum
  inside L/2 counts as L/xi = :data:`CAPPED_L_OVER_XI`, an upper bound; a xi the measuring box
  bends, :data:`XI_UNBENT`, is a lower bound, and the row takes the smaller of the measured and
  the law's L/xi), else the law's: A from
  the table's own N-pairs where they determine it (:func:`estimate_amplitude`), else
  :data:`A_DEFAULT`. :func:`row_l_over_xi` says which, per row (``basis``).
* N-pairs: the rows of two system sizes at equal (phi, rate), D = O_small/O_large - 1. The model
  D ~ N(c_shift dg, e_D^2 + s^2 (g_small^2 + g_large^2)), g = exp(-L/xi), dg = g_small - g_large,
  holds both faces of finite size: a systematic shift (the form p_N = p_inf (1 + c e^(-L/xi))) and
  the excess scatter of a small system that is not self-averaging; A is profiled (maximum
  likelihood over c_shift and s at each A, 68 % where -2 ln L is within 1 of its minimum).

Measured on the shipped N = 1024 table against its N = 4096 check (``bagnold-analysis
finite-size data/vot2016-n1024/table.csv data/vot2016-n1024/fss_table.csv --inv-z 0.368``; 10
pairs with converged errors at phi 0.843 and 0.844, rates 1e-6 to 1e-3): the pairs of p agree
within their errors (chi2 p-value 0.11) at rates >= 3e-5 and disagree (p-value 0.05) at rates
<= 1e-5: with the default A that is L/xi >= 2.7 against <= 1.8 at N = 1024 (1.8 at 1e-5 whatever
1/z, as A is anchored there: :data:`RATE_REF`). sigma's cleanest split is higher, at 1e-4,
owing to one pair (phi 0.843, 1e-4: +16 %, 2.8 sigma) whose neighbour at 3e-5 agrees (z = 0.8):
a fluctuation, not an onset, which would not switch off at the lower rate. The exponential model
gives A = 0.78 [0.42, 1.5] (p) and 0.94 [0.24, 2.0] (sigma) at 1/z = 0.368, with a scatter
s ~ 0.2 and no measurable shift (c_shift 0.03-0.05): not determined to a factor 3, so the default
holds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats

from .. import paper
from ..errors import AnalysisError
from ..finite import finite as _num
from .load import load_table

AREA_PER_DISK = np.pi / 8.0 * (1.0 + 1.4**2)  #: d_s^2, the 1:1.4 mixture's mean disk area
#: nu: the value that MODEL.md's 1/z = (1/z nu) nu ~ 0.35-0.38 at the paper's 1/z nu = 0.32
#: implies; not a measurement of this project (``inv_z`` overrides it)
NU = 1.15
#: xi = A rate^(-1/z): the default A (d_s) at 1/z = INV_Z_REF, as issue 27 argues it:
#: consistent with the paper's Appendix A (N = 262144 finite-size free at 2e-8: L/xi = 2.8 there)
#: and with the onset of an N = 1024 / 4096 difference near 1e-5 in the shipped check
A_DEFAULT = 0.3
INV_Z_REF = paper.INV_ZNU * NU  #: the 1/z at which A_DEFAULT is stated (0.368)
#: the rate at which the default is anchored: at another 1/z (the fit's), the default A keeps
#: xi(RATE_REF) = A_DEFAULT RATE_REF^(-INV_Z_REF) = 20.9 d_s, where the shipped check measured the
#: onset; a fixed A would pivot xi about rate 1 instead, far outside any data (a fit's 1/z nu of
#: 0.68 from rates 1e-4 to 1e-3 alone would then call every N = 1024 row unsafe)
RATE_REF = 1e-5
#: the rule L/xi >= c. Measured (module doc): the shipped N = 1024 / 4096 pairs disagree at
#: L/xi <= 1.8 (1e-5) and agree at >= 2.7 (3e-5); c = 2.5 sits between, 40 % above the largest
#: L/xi with a disagreement, and below the paper's own N = 262144 at 2e-8 (L/xi = 2.8, finite-size
#: free by its Appendix A). N = 1024 is then safe down to 2.4e-5, 4096 to 3.7e-6, 16384 to
#: 5.6e-7, 65536 to 8.5e-8, 262144 to 1.3e-8 (A = 0.3, 1/z = 0.368, phi = 0.843)
MIN_L_OVER_XI = 2.5
#: A is taken from the N-pairs only if its 68 % interval is closed and spans at most this factor
DETERMINED_RATIO = 3.0
P_AGREE = 0.05  #: pairs agree when the chi2 p-value of their differences is at least this
_A_GRID = np.geomspace(0.01, 10.0, 61)
#: the start of bagnoldwf's xi_reason for a run whose C_x has no negative minimum inside L/2
NO_MINIMUM = "C_x has no negative minimum"
#: such a run's xi exceeds L/2: L/xi < 2, taken as 2 (an upper bound; unsafe under c = 2.5)
CAPPED_L_OVER_XI = 2.0
#: the box bends the first-minimum xi below this L/xi (of the box that measured it): measured on
#: the shipped data/xi/ runs at phi = 0.843, xi of N = 4096 stops growing at L/xi 4.8-5.8 below
#: 3.16e-5 and falls short of N = 16384's already at 1e-4 and 5.62e-5 (11.6 and 11.2 against 14.5
#: and 18.4 d_s, at N = 4096's L/xi 6.5 and 6.7), and xi of N = 16384 stops growing at L/xi
#: 5.9-6.8 in turn, while the stresses of the two boxes agree within their errors at every rate
#: (issue 42). A measured xi with L/xi below this is a lower bound on the box-free xi
XI_UNBENT = 8.0
BASES = (
    "measured",
    "measured lower bound (the box bends xi): the smaller of it and the law's",
    "measured: no minimum inside L/2",
    "law",
)  #: row_l_over_xi's bases


def default_amplitude(inv_z: float) -> float:
    """A_DEFAULT carried to another 1/z with xi(RATE_REF) held (see RATE_REF)."""
    return float(A_DEFAULT * RATE_REF ** (inv_z - INV_Z_REF))


def box_side(N, phi):
    """L = sqrt(N a / phi) (d_s), a = 1.1624 d_s^2 (Eq. 7, the bidisperse 1:1.4 mixture)."""
    return np.sqrt(np.asarray(N, float) * AREA_PER_DISK / np.asarray(phi, float))


def correlation_length(rate, A: float, inv_z: float):
    """xi = A rate^(-1/z) (d_s; rate in 1/tau_e)."""
    return A * np.asarray(rate, float) ** (-inv_z)


def l_over_xi(N, phi, rate, A: float, inv_z: float):
    """L/xi of each row (see the module doc)."""
    return box_side(N, phi) / correlation_length(rate, A, inv_z)


def safe_rate(N, phi: float, A: float, inv_z: float, c: float = MIN_L_OVER_XI) -> float:
    """The smallest rate at which L/xi >= c: rate = (c A / L)^z."""
    return float((c * A / box_side(N, phi)) ** (1.0 / inv_z))


def _weighted_seeds(df: pd.DataFrame, obs: str) -> pd.DataFrame:
    """One row per (N, phi, rate): the error-weighted mean over seeds, with its error."""
    w = 1.0 / df[f"{obs}_err"] ** 2
    g = df.assign(_w=w, _wv=w * df[obs]).groupby(["N", "phi", "rate"], as_index=False)
    out = g[["_w", "_wv"]].sum()
    out[obs] = out["_wv"] / out["_w"]
    out[f"{obs}_err"] = 1.0 / np.sqrt(out["_w"])
    return out[["N", "phi", "rate", obs, f"{obs}_err"]]


def pairs(table, observable: str = "p") -> pd.DataFrame:
    """Every pair of system sizes at equal (phi, rate): N_small, N_large, D = O_small/O_large - 1
    with its error D_err (errors of the two independent runs), z = D/D_err, L_small, L_large."""
    if len(table) == 0:
        return pd.DataFrame()
    df = load_table(table)
    if "N" not in df.columns:
        return pd.DataFrame()
    ok = np.isfinite(df[observable]) & (df[f"{observable}_err"] > 0) & (df[observable] > 0)
    m = _weighted_seeds(df[ok], observable)
    rows = []
    for (phi, rate), sub in m.groupby(["phi", "rate"]):
        sub = sub.sort_values("N")
        for i in range(len(sub)):
            for j in range(i + 1, len(sub)):
                a, b = sub.iloc[i], sub.iloc[j]
                r = a[observable] / b[observable]
                e = r * np.hypot(a[f"{observable}_err"] / a[observable],
                                 b[f"{observable}_err"] / b[observable])  # fmt: skip
                rows.append({"phi": phi, "rate": rate, "N_small": a["N"], "N_large": b["N"],
                             "D": r - 1.0, "D_err": e, "z": (r - 1.0) / e})  # fmt: skip
    out = pd.DataFrame(rows)
    if len(out):
        out["L_small"] = box_side(out["N_small"], out["phi"])
        out["L_large"] = box_side(out["N_large"], out["phi"])
    return out


@dataclass(frozen=True)
class Amplitude:
    """A of xi = A rate^(-1/z) from N-pairs (module doc), or the default where they cannot."""

    A: float
    lo: float
    hi: float
    determined: bool
    shift: float  # c_shift at the best A
    scatter: float  # s at the best A
    gain: float  # -2 ln L of "no finite size" minus the best: what the pairs see at all
    n_pairs: int
    inv_z: float
    source: str

    def to_dict(self) -> dict:
        return {k: (_num(v) if isinstance(v, float) else v) for k, v in self.__dict__.items()}


_S_GRID = np.concatenate([[0.0], np.geomspace(1e-3, 3.0, 160)])  # s, the relative scatter


def _profile_point(A, pr, inv_z):
    """min over (c_shift, s) of -2 ln L at this A: c_shift in closed form (weighted least
    squares at each s), s on a grid; returns (-2 ln L, c_shift, s)."""
    D, e = pr["D"].to_numpy(), pr["D_err"].to_numpy()
    xi = correlation_length(pr["rate"].to_numpy(), A, inv_z)
    gs, gl = np.exp(-pr["L_small"].to_numpy() / xi), np.exp(-pr["L_large"].to_numpy() / xi)
    var = e**2 + _S_GRID[:, None] ** 2 * (gs**2 + gl**2)  # (s, pairs)
    w, dg = 1.0 / var, gs - gl
    den = np.sum(w * dg**2, axis=1)
    c = np.where(den > 0, np.sum(w * D * dg, axis=1) / np.where(den > 0, den, 1.0), 0.0)
    nll = np.sum((D - c[:, None] * dg) ** 2 * w + np.log(var), axis=1)
    k = int(np.argmin(nll))
    return float(nll[k]), float(c[k]), float(_S_GRID[k])


_PROFILES: dict = {}  # (pairs' values, 1/z) -> profile: a fit asks for the same one repeatedly


def _profile(pr: pd.DataFrame, inv_z: float) -> np.ndarray:
    key = (tuple(np.round(pr[["phi", "rate", "D", "D_err"]].to_numpy().ravel(), 12)),
           round(float(inv_z), 9))  # fmt: skip
    if key not in _PROFILES:
        coarse = np.array([_profile_point(A, pr, inv_z) for A in _A_GRID])
        inside = np.flatnonzero(coarse[:, 0] <= coarse[:, 0].min() + 1.0)
        lo, hi = max(inside[0] - 1, 0), min(inside[-1] + 1, _A_GRID.size - 1)
        fine = np.geomspace(_A_GRID[lo], _A_GRID[hi], 81)  # the 68 % region, resolved
        grid = np.concatenate([_A_GRID[:lo], fine, _A_GRID[hi + 1 :]])
        rows = np.array([_profile_point(A, pr, inv_z) for A in fine])
        _PROFILES[key] = (grid, np.concatenate([coarse[:lo], rows, coarse[hi + 1 :]]))
    return _PROFILES[key]


def estimate_amplitude(pr: pd.DataFrame, inv_z: float) -> Amplitude:
    """A from N-pairs by the profile likelihood of the module doc; the default A_DEFAULT, said
    so, where there are fewer than 3 pairs or the 68 % interval is open or wider than a factor
    DETERMINED_RATIO."""
    n, A0 = len(pr), default_amplitude(inv_z)
    if n < 3:
        why = "no N-pairs at equal (phi, rate)" if n == 0 else f"only {n} N-pair(s)"
        return Amplitude(A0, np.nan, np.nan, False, np.nan, np.nan, np.nan, n, inv_z,
                         f"{_default_text(inv_z)} ({why})")  # fmt: skip
    grid, prof = _profile(pr, inv_z)
    i = int(np.argmin(prof[:, 0]))
    inside = prof[:, 0] <= prof[i, 0] + 1.0
    lo, hi = grid[inside].min(), grid[inside].max()
    null = float(np.sum(pr["z"] ** 2 + np.log(pr["D_err"] ** 2)))
    closed = inside[0] == inside[-1] == False  # noqa: E712  (both ends of the grid outside)
    determined = bool(closed and hi / lo <= DETERMINED_RATIO)
    A = float(grid[i])
    span = f"{A:.2g} [{lo:.2g}, {hi:.2g}]" + ("" if closed else " (interval open)")
    source = (f"from {n} N-pairs: A = {span}" if determined else
              f"{_default_text(inv_z)}: {n} N-pairs give A = {span}, not determined to a "
              f"factor {DETERMINED_RATIO:g}")  # fmt: skip
    return Amplitude(A if determined else A0, float(lo), float(hi), determined,
                     float(prof[i, 1]), float(prof[i, 2]), null - float(prof[i, 0]), n, inv_z,
                     source)  # fmt: skip


def _default_text(inv_z: float) -> str:
    if abs(inv_z - INV_Z_REF) < 5e-4:
        return f"default A = {A_DEFAULT:g}"
    return (
        f"default A = {A_DEFAULT:g} at 1/z = {INV_Z_REF:.3g}, i.e. {default_amplitude(inv_z):.3g} "
        f"at 1/z = {inv_z:.3g} (xi({RATE_REF:g}) = {A_DEFAULT * RATE_REF**-INV_Z_REF:.3g} held)"
    )


def agreement_threshold(pr: pd.DataFrame, A: float, inv_z: float) -> dict:
    """Where finite size sets in, from the pairs sorted by L/xi (of the smaller system): every
    split into the pairs above and below a threshold, each side pooled (chi2 of z); the onset
    is the lowest split at which the pairs above agree (p-value >= P_AGREE) and those below
    disagree (``agree_down_to``: the smallest L/xi above it, ``onset``: the largest below). None
    where no split does both (``splits`` lists them all)."""
    if len(pr) == 0:
        return {"n_pairs": 0, "agree_down_to": None, "onset": None, "splits": []}
    lx = np.asarray(l_over_xi(pr["N_small"], pr["phi"], pr["rate"], A, inv_z))
    return split_by_l_over_xi(lx, pr["z"].to_numpy(), pr["rate"].to_numpy())


def split_by_l_over_xi(lx, z, rate) -> dict:
    """:func:`agreement_threshold` on given L/xi (the law's, or measured ones): the pairs' z
    and rates beside their L/xi."""
    lx, z, rate = (np.asarray(v, float) for v in (lx, z, rate))
    if lx.size == 0:
        return {"n_pairs": 0, "agree_down_to": None, "onset": None, "splits": []}
    order = np.argsort(-lx)
    lx, z2, rate = lx[order], z[order] ** 2, rate[order]
    splits, best = [], None
    for k in range(1, len(lx)):
        if lx[k] == lx[k - 1]:
            continue
        p_hi = float(stats.chi2.sf(z2[:k].sum(), k))
        p_lo = float(stats.chi2.sf(z2[k:].sum(), len(lx) - k))
        splits.append({"agree_down_to": float(lx[k - 1]), "onset": float(lx[k]),
                       "rate_above": float(rate[k - 1]), "rate_below": float(rate[k]),
                       "p_above": p_hi, "p_below": p_lo})  # fmt: skip
        if p_hi >= P_AGREE and p_lo < P_AGREE:
            best = splits[-1]  # the lowest such split: agreement reaches furthest down
    out = {"n_pairs": int(lx.size), "p_agree": P_AGREE, "splits": splits}
    out.update(best or {"agree_down_to": None, "onset": None})
    return out


@dataclass(frozen=True)
class SizeRule:
    """The finite-size rule a fit applies: rows with L/xi >= ``c`` (0: every row). ``A`` and
    ``inv_z`` None: from the table's N-pairs (else :func:`default_amplitude`) and from the fit."""

    c: float = MIN_L_OVER_XI
    A: float | None = None
    inv_z: float | None = None

    def __post_init__(self):
        if not (np.isfinite(self.c) and self.c >= 0):
            raise AnalysisError(f"min_l_over_xi must be a finite number >= 0, got {self.c}")
        for name, v in (("xi_amplitude", self.A), ("inv_z", self.inv_z)):
            if v is not None and not (np.isfinite(v) and v > 0):
                raise AnalysisError(f"{name} must be a finite number > 0 (or None), got {v}")

    @property
    def active(self) -> bool:
        return self.c > 0

    def amplitude(self, table, observable: str, inv_z: float) -> Amplitude:
        if self.A is not None:
            return Amplitude(self.A, np.nan, np.nan, True, np.nan, np.nan, np.nan, 0, inv_z,
                             f"A = {self.A:g} given")  # fmt: skip
        return estimate_amplitude(pairs(table, observable), inv_z)

    def mask(self, table: pd.DataFrame, A: float, inv_z: float) -> np.ndarray:
        """True for the rows the rule keeps: L/xi >= c, measured where a row has it, else the
        law's (:func:`row_l_over_xi`); every row without an N column (said by the caller)."""
        if not self.active or "N" not in table.columns:
            return np.ones(len(table), bool)
        lx, _ = row_l_over_xi(table, A, inv_z)
        return np.asarray(lx >= self.c)


def reasons(table: pd.DataFrame) -> pd.Series:
    """The ``xi_reason`` column as strings ("" where empty or absent)."""
    r = table["xi_reason"] if "xi_reason" in table.columns else pd.Series("", index=table.index)
    return r.astype(object).where(r.notna(), "").astype(str)


def row_l_over_xi(table: pd.DataFrame, A: float, inv_z: float) -> tuple[np.ndarray, np.ndarray]:
    """L/xi of each row and its basis (:data:`BASES`): "measured" where the row has a finite
    ``L_over_xi`` (its run's, or attached) from a box that does not bend it (``xi_box_l_over_xi``,
    the measuring box's own L/xi, at least XI_UNBENT; the row's own run where that column is
    absent); a measurement of a bent box is a lower bound on xi, so the row gets the smaller of
    its L/xi and the law's; "measured: no minimum inside L/2" where ``xi_reason`` says C_x had
    none (L/xi = CAPPED_L_OVER_XI, scaled to the row's box by attach); else "law"
    (xi = A rate^(-1/z))."""
    law = np.asarray(l_over_xi(table["N"], table["phi"], table["rate"], A, inv_z), float)
    lx, basis = law.copy(), np.full(len(table), BASES[3], dtype=object)
    if "L_over_xi" not in table.columns:
        return lx, basis
    meas = pd.to_numeric(table["L_over_xi"], errors="coerce").to_numpy(float)
    box = (pd.to_numeric(table["xi_box_l_over_xi"], errors="coerce").to_numpy(float)
           if "xi_box_l_over_xi" in table.columns else meas)  # fmt: skip
    capped = reasons(table).str.startswith(NO_MINIMUM).to_numpy()
    xi = pd.to_numeric(table.get("xi", np.nan), errors="coerce").to_numpy(float)
    got = np.isfinite(meas) & ~capped
    clean = got & (box >= XI_UNBENT)
    bent = got & ~clean
    lx[clean], basis[clean] = meas[clean], BASES[0]
    lx[bent], basis[bent] = np.minimum(meas[bent], law[bent]), BASES[1]
    cap = np.where(np.isfinite(meas) & ~np.isfinite(xi), meas, CAPPED_L_OVER_XI)
    lx[capped], basis[capped] = cap[capped], BASES[2]
    return lx, basis


def safe_table(Ns, rates, phi: float, A: float, inv_z: float, c: float) -> list[dict]:
    """L, xi, L/xi and the verdict for each (N, rate)."""
    out = []
    for n in sorted(set(float(v) for v in Ns)):
        for r in sorted(set(float(v) for v in rates), reverse=True):
            L, xi = float(box_side(n, phi)), float(correlation_length(r, A, inv_z))
            out.append({"N": n, "rate": r, "L": L, "xi": xi, "l_over_xi": L / xi,
                        "safe": bool(L / xi >= c)})  # fmt: skip
    return out


#: the system sizes the command's verdict lists besides the table's own: N = 256 x 4^k
N_LADDER = (256, 1024, 4096, 16384, 65536, 262144)


def study(table, inv_z: float, *, observables=("p", "sigma"), rule: SizeRule | None = None,
          phi: float | None = None) -> dict:  # fmt: skip
    """``bagnold-analysis finite-size``: the N-pairs of the table, A from them, down to which
    L/xi they agree, and which (N, rate) the rule calls safe at ``phi`` (default: the median phi
    of the pairs, else of the table). ``table``: already without the rows a fit would not use."""
    rule = rule or SizeRule()
    df = load_table(table)
    out = {"inv_z": inv_z, "nu": NU, "c": rule.c, "observables": {}}
    amps = []
    for obs in observables:
        pr = pairs(df, obs)
        amp = rule.amplitude(df, obs, inv_z)
        amps.append(amp)
        thr = agreement_threshold(pr, amp.A, inv_z)
        rows = pr.assign(l_over_xi=l_over_xi(pr["N_small"], pr["phi"], pr["rate"], amp.A, inv_z)
                         ) if len(pr) else pr  # fmt: skip
        out["observables"][obs] = {"amplitude": amp.to_dict(), "agreement": thr,
                                   "pairs": rows.to_dict("records")}  # fmt: skip
    # the rule's A: one per table; the observable with the determined (or narrower) estimate
    A = min(amps, key=lambda a: (not a.determined, a.hi / a.lo if a.lo > 0 else np.inf)).A
    if phi is None:
        src = pairs(df, observables[0])
        phi = float(np.median(src["phi"] if len(src) else df["phi"]))
    Ns = sorted(set(N_LADDER) | {float(n) for n in df.get("N", pd.Series([], dtype=float))})
    out.update(A=A, phi=phi, safe=safe_table(Ns, df["rate"].unique(), phi, A, inv_z, rule.c),
               safe_rate={f"{n:g}": safe_rate(n, phi, A, inv_z, rule.c) for n in Ns},
               rows=row_verdicts(df, A, inv_z, rule.c))  # fmt: skip
    return out


def row_verdicts(table: pd.DataFrame, A: float, inv_z: float, c: float) -> dict:
    """The rule row by row: how many rows each basis judged and called safe, and every row judged
    on a measured L/xi (N, phi, rate, seed, L/xi, basis, safe, where its xi came from)."""
    if "N" not in table.columns or not len(table):
        return {"by_basis": {}, "measured": []}
    lx, basis = row_l_over_xi(table, A, inv_z)
    by = {b: {"rows": int((basis == b).sum()), "safe": int(((basis == b) & (lx >= c)).sum())}
          for b in BASES}  # fmt: skip
    src = table.get("xi_source", pd.Series("this run", index=table.index)).fillna("")
    meas = []
    for i in np.flatnonzero(basis != BASES[3]):
        r = table.iloc[i]
        meas.append({"N": float(r["N"]), "phi": float(r["phi"]), "rate": float(r["rate"]),
                     "seed": _num(r.get("seed")), "l_over_xi": float(lx[i]), "basis": basis[i],
                     "l_over_xi_law": float(l_over_xi(r["N"], r["phi"], r["rate"], A, inv_z)),
                     "safe": bool(lx[i] >= c), "source": str(src.iloc[i]) or "this run"})  # fmt: skip
    return {"by_basis": by, "measured": meas}
