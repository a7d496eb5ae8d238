"""The window-scan figures, Figs. 4/6, 7 (leading form) and 9/10, 11, 12 (corrections form): each
parameter against rate_max, one curve per x_max, p left and sigma right.

What a reader needs without the text: acceptable fits are coloured, with their covariance errors;
rejected fits (chi2 p-value, an unsettled |x| selection, 1/z nu <= 0) are grey and do not set the
axes; fits that did not converge are omitted and counted in each column's title; where the report
quotes bootstrap intervals (x_max = 0.4, :mod:`.report.numbers`) they are drawn beside, in black;
Table I's value is a red band on every panel that has one, the paper's leading-fit beta a red star
at its rate_max; and a corrections scan none of whose windows determines omega/z says so on the
figure."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")  # before pyplot: files only, never a window
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from .. import paper  # noqa: E402
from ..scaling.choices import X_MAX  # noqa: E402
from ..scaling.scan import ScanResult  # noqa: E402
from .common import GREY, FigureSkipped, band, note, plain_log_ticks, rate_axis, save  # noqa: E402

PANELS = {
    "params": (("chi2_dof", r"$\chi^2_{dof}$"), ("phi_J", r"$\phi_J$"), ("q", "q"),
               ("inv_znu", r"$1/z\nu$")),
    "exponents": (("beta", r"$\beta$"), ("y", "y")),
    "omega": (("omega_z", r"$\omega/z$"), ("omega_nu", r"$\omega\nu$")),
}  # fmt: skip
FIGURE_NAMES = {("leading", "params"): "Figs. 4, 6", ("leading", "exponents"): "Fig. 7",
                ("corrections", "params"): "Figs. 9, 10",
                ("corrections", "exponents"): "Fig. 11",
                ("corrections", "omega"): "Fig. 12"}  # fmt: skip
REJECTED = (
    "rejected fit (chi2 p < 0.01, |x| selection unsettled or 1/znu <= 0): grey, not used "
    "to scale the axes"
)


def _value(f, col) -> tuple[float, float]:
    if col == "chi2_dof":
        return f.chi2_dof, np.nan
    return f.value(col), f.error(col)


def _spread(k: int, n: int) -> float:
    """A small factor in rate_max that sets the x_max curves apart."""
    return 1 + 0.05 * (k - (n - 1) / 2)


def _limits(core: list, errs: list) -> tuple[float, float] | None:
    """y limits over the trusted values, with the errors that do not dwarf their spread."""
    core = [v for v in core if np.isfinite(v)]
    if not core:
        return None
    lo, hi = min(core), max(core)
    span = hi - lo or max(abs(hi) * 0.05, 1e-6)
    for v, e in errs:
        if np.isfinite(v) and np.isfinite(e) and e < 2 * span:
            lo, hi = min(lo, v - e), max(hi, v + e)
    pad = 0.08 * (hi - lo or span)
    return lo - pad, hi + pad


def _paper(ax, obs, col, model, core) -> None:
    """Table I's band; for the leading form's beta also the paper's leading-fit values."""
    if col in paper.TABLE_I:
        v, e = paper.TABLE_I[col]
        band(ax, v, e, "paper, Table I")
        core += [v - e, v + e]
    if model == "leading" and col == "beta":
        for rm, by_obs in paper.LEADING_BETA.items():
            v, e = by_obs[obs]
            ax.errorbar([rm], [v], None if e is None else [e], fmt="*", ms=9, color="tab:red",
                        zorder=5)  # fmt: skip
            core.append(v)


def _panel(ax, fits, boot, obs, col, model, xms) -> None:
    """One panel: the acceptable fits per x_max, the rejected ones grey, the bootstrap intervals."""
    core, errs, grey = [], [], []
    for k, xm in enumerate(xms):
        g = sorted((f for f in fits if f.x_max == xm and f.converged), key=lambda f: f.rate_max)
        off = _spread(k, len(xms))
        acc = [f for f in g if f.acceptable]
        vals = [_value(f, col) for f in acc]
        ax.errorbar([f.rate_max * off for f in acc], [v for v, _ in vals],
                    [e if np.isfinite(e) else 0 for _, e in vals], fmt="o-", ms=4, lw=1,
                    color=f"C{k}")  # fmt: skip
        core += [v for v, _ in vals]
        errs += vals
        grey += [(f.rate_max * off, _value(f, col)[0]) for f in g if not f.acceptable]
    for f in boot if col != "chi2_dof" else ():  # chi2 is the scan's x_max = 0.4 fit's own
        v, (lo, hi) = f.value(col), f.interval(col)
        if not (f.acceptable and np.all(np.isfinite([v, lo, hi]))):
            ax.plot([f.rate_max * 1.16], [v], "D", ms=4, color=GREY, mfc="none")
            grey.append((f.rate_max * 1.16, v))
            continue
        ax.errorbar([f.rate_max * 1.16], [v], [[max(v - lo, 0)], [max(hi - v, 0)]], fmt="D",
                    ms=4, color="k", lw=1.2)  # fmt: skip
        core.append(v)
        errs.append((v, 0.5 * (hi - lo)))
    _paper(ax, obs, col, model, core)
    if grey:
        ax.plot(*zip(*grey, strict=True), "o", mfc="none", color=GREY, ms=4)
    _scale(ax, col, core, errs, grey)


def _scale(ax, col, core, errs, grey) -> None:
    """Axes from the acceptable fits; the rejected ones that fall outside are counted."""
    if col == "chi2_dof":
        ax.set_yscale("log")
        ax.axhline(1, color="k", lw=0.6)
        vals = [v for v in core + [g[1] for g in grey] if np.isfinite(v) and 0 < v < 1e6] + [1.0]
        ax.set_ylim(min(vals) / 1.6, max(vals) * 1.6)
        plain_log_ticks(ax)
        return
    lim = _limits(core, errs) or _limits([g[1] for g in grey], [])
    if lim is None:
        return
    ax.set_ylim(*lim)
    out = sum(1 for _, v in grey if not (np.isfinite(v) and lim[0] <= v <= lim[1]))
    if out:
        note(ax, f"{out} rejected off scale", GREY, "lower right", 6)


def _legend_handles(xms, star: bool, has_boot) -> list:
    h = [Line2D([], [], marker="o", color=f"C{k}", ms=4, lw=1,
                label=f"$x_{{max}}$ = {xm:g}: acceptable fit, covariance error")
         for k, xm in enumerate(xms)]  # fmt: skip
    h.append(Line2D([], [], marker="o", ls="none", mfc="none", color=GREY, ms=4, label=REJECTED))
    if has_boot:
        h.append(Line2D([], [], marker="D", color="k", ms=4, lw=1.2,
                        label=f"$x_{{max}}$ = {X_MAX:g}: 68 % bootstrap interval, as REPORT.md's tables "
                              "(open grey: a rejected fit's value)"))  # fmt: skip
    h.append(Patch(color="tab:red", alpha=0.3, label="paper, Table I (corrections fit), +- error"))
    if star:
        h.append(Line2D([], [], marker="*", ls="none", color="tab:red", ms=9,
                        label="paper, leading-fit beta at its rate_max (Sec. V A)"))  # fmt: skip
    return h


def _column_title(fits, obs, model) -> str:
    acc = sum(f.acceptable for f in fits)
    conv = sum(f.converged for f in fits)
    return (f"{obs}, {model} form:\n{acc} acceptable, {conv - acc} rejected (grey), "
            f"{len(fits) - conv} not converged (omitted) of {len(fits)} windows")  # fmt: skip


def fig_scan(scan: ScanResult, model: str, path, which: str = "params", bootstrap_fits=()):
    """Figs. 4/6 (leading) and 9/10 (corrections): chi2_dof and phi_J, q, 1/z nu against rate_max;
    ``which='exponents'``: Figs. 7/11 (beta, y); ``'omega'``: Fig. 12 (omega/z, omega nu). See
    the module doc for what is drawn; ``bootstrap_fits`` are the report's bootstrapped fits (their
    68 % intervals are drawn beside the scan's). Raises :class:`FigureSkipped` when no fit of the
    form converged in any window."""
    fits = [f for f in scan.fits if f.model == model]
    cols = [o for o in ("p", "sigma") if any(f.converged for f in fits if f.observable == o)]
    if not cols:
        raise FigureSkipped(f"no {model} fit converged in any of the scan's {len(fits)} windows")
    panels = PANELS[which]
    boot = [f for f in bootstrap_fits if f.model == model and f.boot is not None and f.converged]
    xms = sorted({f.x_max for f in fits if f.x_max is not None})
    rates = {f.rate_max for f in fits if f.rate_max is not None}
    fig, axes = plt.subplots(len(panels), len(cols), figsize=(5.2 * len(cols), 2.3 * len(panels)),
                             squeeze=False)  # fmt: skip
    for j, obs in enumerate(cols):
        mine = [f for f in fits if f.observable == obs]
        for i, (col, lab) in enumerate(panels):
            ax = axes[i, j]
            _panel(ax, mine, [b for b in boot if b.observable == obs], obs, col, model, xms)
            extra = set(paper.LEADING_BETA) if (model, col) == ("leading", "beta") else set()
            rate_axis(ax, rates | {b.rate_max for b in boot} | extra)
            ax.set_ylabel(lab)
        axes[0, j].set_title(_column_title(mine, obs, model), fontsize=8)
        axes[-1, j].set_xlabel(r"$\dot\gamma_{max}$ (the window's largest rate)")
    fig.tight_layout()
    box = _undetermined(fig, fits + boot, model, len(cols))  # its height, inches
    gone = "".join(f"\n({o}: no {model} fit converged in any window, so no column)"
                   for o in ("p", "sigma") if o not in cols)  # fmt: skip
    fig.suptitle(f"{FIGURE_NAMES[model, which]}: {model} fits as the window shrinks{gone}",
                 va="bottom", y=1 + (box + 0.1) / fig.get_figheight())  # fmt: skip
    star = (model, which) == ("leading", "exponents")  # the paper's leading-fit beta
    fig.legend(handles=_legend_handles(xms, star, bool(boot)), loc="upper center",
               bbox_to_anchor=(0.5, 0.0), ncol=2, fontsize=7, frameon=False)  # fmt: skip
    return save(fig, path)


def _undetermined(fig, fits, model, ncols: int) -> float:
    """The statement, under the title, that no window determines the correction to scaling;
    returns the height it takes (inches; 0 where there is none)."""
    if model != "corrections" or any(f.correction_determined for f in fits if f.acceptable):
        return 0.0
    sep = "\n" if ncols == 1 else " "  # one column: two lines
    fig.text(0.5, 1.0, f"no determined corrections fit:{sep}in no acceptable window is omega/z "
             "both resolved (> 2 errors from 0) and needed beside the leading form",
             ha="center", va="bottom", fontsize=9, color="tab:red",
             bbox=dict(boxstyle="round,pad=0.3", fc="white", ec="tab:red"))  # fmt: skip
    return 0.55 if ncols == 1 else 0.35
