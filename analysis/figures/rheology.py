"""The paper's figures as files (matplotlib, Agg backend): Figs. 1-3, 5, 8, 13-17 here, the window
scans (Figs. 4, 6, 7, 9-12) in :mod:`.figures.scans`. Each function takes data or results and a
path, writes one PNG and returns its path; a figure with nothing to show raises
:class:`.figures.common.FigureSkipped` instead of drawing empty axes.

Each figure says what it marks and from which fit: the phi_J line's legend entry names its fit
(:class:`.figures.common.Marked`), rates are written as the table has them (3.16e-6), and the
collapse's caption gives its window and how that window was chosen. :func:`.figures.catalogue.make_all`
draws them all, with one phi_J for the whole set."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # before pyplot: files only, never a window
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from .. import paper  # noqa: E402
from ..laws.hardcore import LawFit  # noqa: E402
from ..scaling.choices import X_MAX  # noqa: E402
from ..scaling.result import FitResult  # noqa: E402
from ..table.load import seed_means  # noqa: E402
from .common import (  # noqa: E402
    GREY,
    FigureSkipped,
    Marked,
    caption,
    describe,
    fit_window,
    note,
    phi_J_line,
    rate_axis,
    rate_colors,
    rate_label,
    save,
)
from .scans import fig_scan  # noqa: E402

__all__ = ["FigureSkipped", "Marked", "fig_collapse", "fig_finite_size", "fig_law", "fig_mu",
           "fig_raw", "fig_rate_dependence", "fig_sampling", "fig_scan"]  # fmt: skip
#: the collapse window's rule when the caller does not say
COLLAPSE_SELECTION = "a window the caller did not name"


def fig_sampling(table, path, marked: Marked | None = None) -> Path:
    """Fig. 1: the (phi, rate) state points, with the |x| = 0.2, 0.4 contours of ``marked``."""
    fig, ax = plt.subplots(figsize=(6, 4.2))
    ax.scatter(table["phi"], table["rate"], s=10, c="C0", label="state point")
    if marked is not None:
        r = np.geomspace(table["rate"].min(), table["rate"].max(), 100)
        for xm, ls in ((0.2, ":"), (0.4, "-.")):
            for sgn in (-1, 1):
                ax.plot(marked.phi_J + sgn * xm * r**marked.inv_znu, r, "k", ls=ls, lw=0.8,
                        label=f"|x| = {xm}" if sgn > 0 else None)  # fmt: skip
        phi_J_line(ax, marked)
    rate_axis(ax, table["rate"].unique(), "y")
    ax.set(xlabel=r"$\phi$", ylabel=r"$\dot\gamma$", title="state points (Fig. 1)")
    title = None if marked is None else (rf"x = $(\phi - \phi_J)/\dot\gamma^{{1/z\nu}}$, "
                                         f"1/z$\\nu$ = {marked.inv_znu:.3f} of the same fit")  # fmt: skip
    ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.02, 1), title=title,
              title_fontsize=6)  # fmt: skip
    return save(fig, path)


def fig_raw(table, path, marked: Marked | None = None, bagnold: bool = False) -> Path:
    """Fig. 2 (p, sigma vs phi per rate) or, with ``bagnold``, Fig. 3 (B = O/rate^2 vs phi)."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    colors = rate_colors(table["rate"])
    for ax, obs, lab in zip(axes, ("p", "sigma"), ("p", r"\sigma"), strict=True):
        for r, g in table.groupby("rate"):
            scale = r**2 if bagnold else 1.0
            ax.errorbar(g["phi"], g[obs] / scale, g[f"{obs}_err"] / scale, fmt="o-", ms=3, lw=0.8,
                        color=colors[r], label=rate_label(r))  # fmt: skip
        phi_J_line(ax, marked)
        ylab = rf"$B_{{{lab}}} = {lab}/\dot\gamma^2$" if bagnold else rf"${lab}$"
        ax.set(yscale="log", xlabel=r"$\phi$", ylabel=ylab)
    axes[1].legend(title=r"$\dot\gamma$", fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1))
    fig.suptitle(_bagnold_title(table) if bagnold else "raw elastic stresses (Fig. 2)")
    fig.tight_layout()
    return save(fig, path)


def _bagnold_title(table) -> str:
    """Fig. 3's title: where the rates' B_p coincide (Bagnold rheology), from the data: the phi at
    which every pair of rates agrees within 2 combined errors."""
    together, measured = [], 0
    for ph, g in table.groupby("phi"):
        if len(g) < 2:
            continue
        measured += 1
        b, e = (g["p"] / g["rate"] ** 2).to_numpy(), (g["p_err"] / g["rate"] ** 2).to_numpy()
        z = np.abs(b[:, None] - b[None, :]) / np.hypot(e[:, None], e[None, :])
        if np.nanmax(z) <= 2.0:
            together.append(ph)
    head = "Bagnold coefficients B = O/rate^2 (Fig. 3)"
    if not measured:
        return f"{head}: one rate per phi, nothing to compare"
    if not together:
        return f"{head}: no phi where the rates' B_p coincide (within 2 errors): no Bagnold regime here"
    where = ", ".join(f"{p:.4g}" for p in together[:6]) + (", ..." if len(together) > 6 else "")
    return (f"{head}: the rates' B_p coincide (within 2 errors) at {len(together)} of {measured} "
            f"phi ({where}): Bagnold rheology there")  # fmt: skip


def _used(f: FitResult, rows) -> np.ndarray:
    """Which of ``rows`` the fit used: its own selection where it carries one (the |x| <= x_max
    selection and any row rule of the fit), else |x| <= x_max."""
    if f.data is not None and f.selected.size == len(f.data) and f.selected.any():
        key = {(round(float(p), 9), float(r)) for p, r in
               zip(f.data.phi[f.selected], f.data.rate[f.selected], strict=True)}  # fmt: skip
        return np.array([(round(float(p), 9), float(r)) in key
                         for p, r in zip(rows["phi"], rows["rate"], strict=True)], bool)  # fmt: skip
    x = (rows["phi"] - f.value("phi_J")) / rows["rate"] ** f.value("inv_znu")
    return (np.abs(x) <= (f.x_max or np.inf)).to_numpy()


def _collapse_points(ax, f, table, obs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The window's points against x, filled where the fit used them, open elsewhere; returns
    every point's x and y and whether the fit used it."""
    pj, q, s = f.params[:3]
    g = fit_window(table, f)
    colors = rate_colors(g["rate"])
    xs, ys, us = [], [], []
    for r, gg in sorted(g.groupby("rate"), key=lambda t: -t[0]):
        x = ((gg["phi"] - pj) / r**s).to_numpy()
        y, e = (gg[obs] / r**q).to_numpy(), (gg[f"{obs}_err"] / r**q).to_numpy()
        used = _used(f, gg)
        lab = rate_label(r)  # on the filled points, or on the open ones where none is filled
        ax.errorbar(x[used], y[used], e[used], fmt="o", ms=3.5, color=colors[r],
                    label=lab if used.any() else None)  # fmt: skip
        ax.errorbar(x[~used], y[~used], e[~used], fmt="o", ms=3.5, mfc="none",
                    color=colors[r], alpha=0.5, label=None if used.any() else lab)  # fmt: skip
        xs += list(x)
        ys += list(y)
        us += list(used)
    return np.asarray(xs), np.asarray(ys), np.asarray(us, bool)


def _collapse_panel(ax, f: FitResult, table, obs: str, span: float) -> None:
    xs, ys, used = _collapse_points(ax, f, table, obs)
    good = bool(f.converged and f.acceptable)
    if f.model == "leading" and used.any():  # f1 only where it was fitted, never extrapolated
        x = np.linspace(xs[used].min(), xs[used].max(), 200)
        ax.plot(x, np.exp(np.polynomial.polynomial.polyval(x, f.params[3:])),
                "k-" if good else "r--", lw=1,
                label="fitted $f_1$" if good else "fitted $f_1$ (REJECTED fit)")  # fmt: skip
    if f.x_max:
        ax.axvspan(-span, -f.x_max, color="0.93", lw=0, zorder=0)
        ax.axvspan(f.x_max, span, color="0.93", lw=0, zorder=0)
    b = f.derived.get("beta", (np.nan, np.nan))
    verdict = "" if good else ("NOT CONVERGED: " if not f.converged else "REJECTED: ")
    ax.set_title(f"{verdict}{obs}: $\\phi_J$ = {f.value('phi_J'):.5f}, q = {f.value('q'):.3f}, "
                 f"1/z$\\nu$ = {f.value('inv_znu'):.3f}, $\\beta$ = {b[0]:.2f}\n"
                 f"$\\chi^2_{{dof}}$ = {f.chi2_dof:.2f}, {f.n_points} points",
                 fontsize=8, color="k" if good else "r")  # fmt: skip
    ax.set(yscale="log", xlabel=r"$x = (\phi-\phi_J)/\dot\gamma^{1/z\nu}$",
           ylabel=rf"${obs if obs == 'p' else chr(92) + 'sigma'}/\dot\gamma^q$")  # fmt: skip
    ax.set_xlim(-span, span)
    shown = (np.abs(xs) <= span) & np.isfinite(ys) & (ys > 0)
    if shown.any():
        ax.set_ylim(ys[shown].min() / 2, ys[shown].max() * 2)
    if (~shown).sum():
        note(ax, f"{int((~shown).sum())} points beyond |x| = {span:.2g} not shown", GREY,
             "lower right", 6)  # fmt: skip
    handles, _ = ax.get_legend_handles_labels()
    handles.append(Line2D([], [], marker="o", ls="none", mfc="none", color="k", ms=4,
                          label="open: not in the fit's selection"))  # fmt: skip
    ax.legend(handles=handles, fontsize=6, ncol=2, title=r"$\dot\gamma$ (filled: fitted)",
              title_fontsize=6)  # fmt: skip


def _collapse_span(f: FitResult, table) -> float:
    """Half the x range of a panel: its window's points and x_max, at most 3 x_max (beyond
    that the points are counted, not drawn); one range for both panels."""
    xm = f.x_max or X_MAX
    g = fit_window(table, f)
    x = np.abs((g["phi"] - f.value("phi_J")) / g["rate"] ** f.value("inv_znu")).to_numpy()
    return float(min(3 * xm, max(1.15 * xm, 1.1 * (x.max() if x.size else 0))))


def fig_collapse(fits: dict[str, FitResult], table, path, selection: str | None = None) -> Path:
    """Fig. 5: O/rate^q against x with each panel's leading fit (phi_J, q, 1/z nu, f1) over the
    data of its window; ``selection`` says how the window was chosen (the caption names it, the
    window and each panel's phi_J)."""
    ok = {o: f for o, f in fits.items()
          if f is not None and f.converged and np.all(np.isfinite(f.params[:3]))}  # fmt: skip
    if not ok:
        why = "; ".join(f"{o}: {f.message.split(';')[0]}" for o, f in fits.items() if f is not None)
        raise FigureSkipped(f"no leading fit converged ({why or 'no fit'})")
    span = max(_collapse_span(f, table) for f in ok.values())
    fig, axes = plt.subplots(1, len(ok), figsize=(5.4 * len(ok), 4.3), squeeze=False)
    for ax, (obs, f) in zip(axes[0], ok.items(), strict=True):
        _collapse_panel(ax, f, table, obs, span)
    fig.suptitle("scaling collapse, leading form Eq. (11) (Fig. 5)")
    fig.tight_layout()
    windows = "\n".join(f"{o}: {describe(f)}, {f.phi_min or -np.inf:.5f} <= phi <= "
                        f"{f.phi_max or np.inf:.5f}: phi_J = {f.value('phi_J'):.5f}"
                        for o, f in ok.items())  # fmt: skip
    missing = "".join(f"\nNo {o} panel: {fits[o].message.split(';')[0]}."
                      for o in ("p", "sigma") if o not in ok and fits.get(o) is not None)  # fmt: skip
    caption(fig, f"Each panel is its own fit, in {selection or COLLAPSE_SELECTION}:\n{windows}"
                 f"{missing}\nFilled: the points the fit used (its |x| selection and row rules); open: the "
                 f"rest of its window; grey ground: |x| > x_max, where the leading form is not "
                 f"claimed to collapse the data.")  # fmt: skip
    return save(fig, path)


def fig_rate_dependence(table, path, marked: Marked | None = None) -> Path:
    """Fig. 8: O/rate^q against rate at the 12 phi nearest phi_J (log-log), q of ``marked``
    (Table I's without a fit)."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    phis = np.unique(table["phi"])
    centre = marked.phi_J if marked is not None else np.median(phis)
    q = marked.q if marked is not None else paper.TABLE_I["q"][0]
    n = min(12, len(phis))  # the 12 phi nearest phi_J, as in Fig. 8, where the table has them
    near = f"its phi_J = {centre:.5f}" if marked is not None else "the median phi"
    which = f"the {n} phi nearest {near}" if n < len(phis) else f"all {n} phi of the table"
    qsrc = (
        f"q of the {marked.source}; {which}"
        if marked is not None
        else f"q of Table I: no fit of this table converged; {which}"
    )
    phis = phis[np.argsort(np.abs(phis - centre))[:n]]
    cmap = plt.get_cmap("coolwarm")
    for ax, obs in zip(axes, ("p", "sigma"), strict=True):
        for i, ph in enumerate(np.sort(phis)):
            g = table[np.isclose(table["phi"], ph)].sort_values("rate")
            ax.errorbar(g["rate"], g[obs] / g["rate"] ** q, g[f"{obs}_err"] / g["rate"] ** q,
                        fmt="o-", ms=3, lw=0.8, color=cmap(i / max(1, len(phis) - 1)),
                        label=f"{ph:.5g}")  # fmt: skip
        rate_axis(ax, table["rate"].unique())
        ax.set(yscale="log", xlabel=r"$\dot\gamma$", ylabel=f"{obs} / rate^q")
    axes[1].legend(title=r"$\phi$", fontsize=6, ncol=2)
    fig.suptitle(f"Fig. 8: correction to scaling seen at fixed phi (q = {q:.3f})")
    fig.tight_layout()
    caption(fig, f"q = {q:.3f}, {qsrc}.")
    return save(fig, path)


def fig_mu(table, path, marked: Marked | None = None) -> Path:
    """Fig. 13: mu = sigma/p against phi per rate."""
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    colors = rate_colors(table["rate"])
    for r, g in table.groupby("rate"):
        ax.errorbar(g["phi"], g["mu"], g["mu_err"], fmt="o-", ms=3, lw=0.8, color=colors[r],
                    label=rate_label(r))  # fmt: skip
    phi_J_line(ax, marked)
    ax.set(xlabel=r"$\phi$", ylabel=r"$\mu = \sigma/p$", title="macroscopic friction (Fig. 13)")
    # beside the axes, not on them: the curves of the largest rates run along the top
    ax.legend(fontsize=6, title=r"$\dot\gamma$", title_fontsize=6, loc="upper left",
              bbox_to_anchor=(1.02, 1))  # fmt: skip
    fig.tight_layout()
    return save(fig, path)


def _law_dilatancy(ax, fit, pts) -> None:
    ax.errorbar(pts["phi"], pts["I"], pts["I_err"], fmt="o", ms=4, label="hard-core points")
    pj, a, C = fit.params
    ph_end = pj - (0.1 * pts["I"].min() / C) ** a  # a decade below the smallest I, not I = 0
    ph = np.linspace(pts["phi"].min(), max(ph_end, pts["phi"].max()), 200)
    ax.plot(ph, C * (pj - ph) ** (1 / a), "k-",
            label=f"fit: $\\phi_J$ = {pj:.5f}, a = {a:.3f} $\\pm$ {fit.stderr[1]:.3f}")  # fmt: skip
    ax.plot([], [], " ", label=f"paper: a = {paper.HARDCORE['a'][0]} $\\pm$ "
                               f"{paper.HARDCORE['a'][1]} (N = {paper.N})")  # fmt: skip
    ax.set(yscale="log", xlabel=r"$\phi$", ylabel=r"$I = \dot\gamma/\sqrt{p}$",
           title="dilatancy law (Fig. 15): a biased high (Sec. V D)")  # fmt: skip


def _law_friction_phi(ax, fit, pts) -> None:
    ax.errorbar(pts["phi"], pts["mu"], pts["mu_err"], fmt="o", ms=4, label="hard-core points")
    pj, wn, mj, C = fit.params
    ph = np.linspace(pts["phi"].min(), pj, 200)
    fixed = " (fixed: scaling fit)" if "fixed at" in fit.message else ""
    ax.plot(ph, mj + C * (pj - ph) ** wn, "k-",
            label=f"fit: $\\phi_J$ = {pj:.5f}{fixed}, $\\omega\\nu$ = {wn:.2f} $\\pm$ "
                  f"{fit.stderr[1]:.2f}")  # fmt: skip
    ax.set(xlabel=r"$\phi$", ylabel=r"$\mu$", title="friction law, Eq. (32) (Fig. 16)")


def _law_friction_rate(ax, fit, pts) -> None:
    ax.errorbar(pts["rate"], pts["mu"], pts["mu_err"], fmt="o", ms=4, label=fit.rule)
    h1, h2, w = fit.params
    r = np.geomspace(pts["rate"].min(), pts["rate"].max(), 200)
    ax.plot(r, h1 + h2 * r**w, "k-", label=f"fit: $\\omega/z$ = {w:.3f} $\\pm$ {fit.stderr[2]:.3f}")
    v, e = paper.HARDCORE["omega_z_mu"]
    ax.plot([], [], " ", label=f"paper: $\\omega/z$ = {v} $\\pm$ {e} at $\\phi$ = "
                               f"{paper.HARDCORE['phi_mu']}")  # fmt: skip
    rate_axis(ax, pts["rate"].unique())
    phi = pts["phi"].iloc[0] if len(pts) else np.nan
    ax.set(xlabel=r"$\dot\gamma$", ylabel=r"$\mu$",
           title=rf"$\mu$ against rate at $\phi$ = {phi:.5g}, Eq. (38) (Fig. 14)")  # fmt: skip


def fig_law(fit: LawFit, path) -> Path:
    """Fig. 15 (I vs phi), Fig. 16 (mu vs phi, hard-core points) or Fig. 14 (mu vs rate); a law
    the data do not determine raises :class:`FigureSkipped` (its points are in the report)."""
    if not (fit.converged and np.all(np.isfinite(fit.params))):
        phis = fit.points["phi"].nunique() if fit.points is not None and len(fit.points) else 0
        raise FigureSkipped(f"{fit.law} law not determined by the data ({fit.n_points} hard-core "
                            f"points at {phis} phi): {fit.message.split(';')[0]}")  # fmt: skip
    fig, ax = plt.subplots(figsize=(6, 4.2))
    draw = {"dilatancy": _law_dilatancy, "friction_phi": _law_friction_phi}
    draw.get(fit.law, _law_friction_rate)(ax, fit, fit.points)
    ax.legend(fontsize=7)
    return save(fig, path)


def _fss_panels(axes, table, companion, o, phis) -> int:
    """One observable: both sizes against rate (top), their ratio (bottom); returns the largest
    number of realisations at one state point."""
    colors = plt.get_cmap("tab10")
    most = 1
    for i, phi in enumerate(phis):
        a, b = (seed_means(d[np.isclose(d["phi"], phi, rtol=0, atol=1e-9)], o)
                for d in (table, companion))  # fmt: skip
        for d, mk, ls in ((a, "o", "-"), (b, "s", "--")):
            axes[0].errorbar(d["rate"], d["mean"], d["err"], marker=mk, ls=ls, ms=4, color=colors(i),
                             mfc="none" if mk == "s" else colors(i))  # fmt: skip
            many = d["count"] > 1
            if many.any():  # the spread of the realisations, where there are several
                axes[0].vlines(d["rate"][many], d["min"][many], d["max"][many], color=colors(i),
                               lw=4, alpha=0.25)  # fmt: skip
            most = max(most, int(d["count"].max()) if len(d) else 1)
        m = a.merge(b, on="rate", suffixes=("_n", "_4n"))
        ratio = m["mean_4n"] / m["mean_n"]
        err = ratio * np.hypot(m["err_4n"] / m["mean_4n"], m["err_n"] / m["mean_n"])
        axes[1].errorbar(m["rate"], ratio, err, fmt="s-", ms=4, color=colors(i), mfc="none",
                         label=f"$\\phi$ = {phi:g}")  # fmt: skip
    return most


def fig_finite_size(table, companion, path) -> Path:
    """Fig. 17: p and sigma against rate at the companion table's phi for both N (top) and the
    ratio O(larger N) / O(smaller N) with its error (bottom), on a linear scale that shows a 20 %
    difference."""
    phis = sorted(companion["phi"].unique())
    n0, n1 = int(table["N"].iloc[0]), int(companion["N"].iloc[0])
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.6), sharex="col",
                             gridspec_kw={"height_ratios": (3, 2)})  # fmt: skip
    most = 1
    for j, o in enumerate(("p", "sigma")):
        most = max(most, _fss_panels(axes[:, j], table, companion, o, phis))
        axes[0, j].set(yscale="log", ylabel=o if o == "p" else r"$\sigma$")
        axes[1, j].axhline(1, color="k", lw=0.7)
        axes[1, j].set_ylabel(f"{o}(N = {n1}) / {o}(N = {n0})")
        rate_axis(axes[1, j], companion["rate"].unique())
        axes[1, j].set_xlabel(r"$\dot\gamma$")
    kinds = [Line2D([], [], marker="o", color="k", ms=4, label=f"N = {n0} (filled, solid)"),
             Line2D([], [], marker="s", ls="--", mfc="none", color="k", ms=4,
                    label=f"N = {n1} (open, dashed)")]  # fmt: skip
    axes[0, 0].legend(handles=kinds, fontsize=7)
    axes[1, 1].legend(fontsize=7, ncol=2)
    fig.suptitle(f"finite-size check (Fig. 17): N = {n1} against N = {n0}")
    fig.tight_layout()
    spread = ("one realisation per state point: no realisation spread to draw" if most == 1
              else "bars: the range of the realisations at a state point")  # fmt: skip
    caption(fig, f"Error bars: one standard error (Sokal's windowing); {spread}.")
    return save(fig, path)
