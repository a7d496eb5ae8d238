"""The paper's figures as files (matplotlib, Agg backend): Figs. 1-3, 5, 8, 13-16 and the scans
(Figs. 4, 6, 7, 9-12). Each function takes data or results and a path, writes one PNG, returns it."""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .fit import FitResult  # noqa: E402
from .hardcore import LawFit  # noqa: E402
from .scan import ScanResult  # noqa: E402


def _rate_colors(rates):
    rates = np.unique(rates)[::-1]
    cmap = plt.get_cmap("viridis")
    return {r: cmap(i / max(1, rates.size - 1)) for i, r in enumerate(rates)}


def _save(fig, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _phi_J_line(ax, phi_J):
    if phi_J is not None and np.isfinite(phi_J):
        ax.axvline(phi_J, ls="--", color="k", lw=0.8, label=r"$\phi_J$")


def fig_sampling(table, path, phi_J=None, inv_znu=None) -> Path:
    """Fig. 1: the (phi, rate) state points, with |x| = 0.2, 0.4 contours if phi_J, 1/z nu given."""
    fig, ax = plt.subplots(figsize=(5, 4))
    ax.scatter(table["phi"], table["rate"], s=8, c="C0")
    if phi_J is not None and inv_znu is not None:
        r = np.geomspace(table["rate"].min(), table["rate"].max(), 100)
        for xm, ls in ((0.2, ":"), (0.4, "-.")):
            for sgn in (-1, 1):
                ax.plot(phi_J + sgn * xm * r**inv_znu, r, "k", ls=ls, lw=0.8,
                        label=f"|x| = {xm}" if sgn > 0 else None)  # fmt: skip
        _phi_J_line(ax, phi_J)
        ax.legend(fontsize=7)
    ax.set(yscale="log", xlabel=r"$\phi$", ylabel=r"$\dot\gamma$", title="state points (Fig. 1)")
    return _save(fig, path)


def fig_raw(table, path, phi_J=None, bagnold=False) -> Path:
    """Fig. 2 (p, sigma vs phi per rate) or, with ``bagnold``, Fig. 3 (B = O/rate^2 vs phi)."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    colors = _rate_colors(table["rate"])
    for ax, obs, lab in zip(axes, ("p", "sigma"), ("p", r"\sigma"), strict=True):
        for r, g in table.groupby("rate"):
            scale = r**2 if bagnold else 1.0
            ax.errorbar(g["phi"], g[obs] / scale, g[f"{obs}_err"] / scale, fmt="o-", ms=3, lw=0.8,
                        color=colors[r], label=f"{r:.0e}")  # fmt: skip
        _phi_J_line(ax, phi_J)
        ylab = rf"$B_{{{lab}}} = {lab}/\dot\gamma^2$" if bagnold else rf"${lab}$"
        ax.set(yscale="log", xlabel=r"$\phi$", ylabel=ylab)
    axes[1].legend(title=r"$\dot\gamma$", fontsize=6, ncol=2)
    fig.suptitle("Bagnold coefficients (Fig. 3)" if bagnold else "raw stresses (Fig. 2)")
    return _save(fig, path)


def _fit_window(table, f: FitResult):
    keep = np.ones(len(table), bool)
    if f.rate_max is not None:
        keep &= table["rate"].to_numpy() <= f.rate_max * (1 + 1e-9)
    if f.phi_min is not None:
        keep &= table["phi"].to_numpy() >= f.phi_min - 1e-12
    if f.phi_max is not None:
        keep &= table["phi"].to_numpy() <= f.phi_max + 1e-12
    return table[keep]


def fig_collapse(fits: dict[str, FitResult], table, path) -> Path:
    """Fig. 5: O/rate^q vs x with the leading fit's phi_J, q, 1/z nu and the fitted f1."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, obs in zip(axes, ("p", "sigma"), strict=True):
        f = fits.get(obs)
        if f is None or not np.all(np.isfinite(f.params[:3])):
            ax.set_title(f"{obs}: no fit")
            continue
        pj, q, s = f.params[:3]
        g = _fit_window(table, f)  # as Fig. 5: only the data of the fit's rate and phi window
        colors = _rate_colors(g["rate"])
        xs_all, ys_all = [], []
        for r, gg in g.groupby("rate"):
            x = (gg["phi"] - pj) / r**s
            y = gg[obs] / r**q
            ax.errorbar(x, y, gg[f"{obs}_err"] / r**q, fmt="o", ms=3,
                        color=colors[r], label=f"{r:.0e}")  # fmt: skip
            xs_all += list(x)
            ys_all += list(y)
        xs_all, ys_all = np.asarray(xs_all), np.asarray(ys_all)
        good = bool(f.converged and getattr(f, "acceptable", True))
        inwin = np.abs(xs_all) <= (f.x_max or np.inf)
        if f.model == "leading" and inwin.any():
            # the fitted f1 only where it was fitted: over the selected data, never extrapolated
            xs = np.linspace(xs_all[inwin].min(), xs_all[inwin].max(), 200)
            ax.plot(
                xs,
                np.exp(np.polynomial.polynomial.polyval(xs, f.params[3:])),
                "k-" if good else "r--",
                lw=1,
                label="fit $f_1$" if good else "fit $f_1$ (rejected)",
            )
        if f.x_max:
            for sgn in (-1, 1):
                ax.axvline(sgn * f.x_max, ls="--", color="gray", lw=0.8)
        b = f.derived.get("beta", (np.nan, np.nan))
        verdict = "" if good else ("NOT CONVERGED: " if not f.converged else "POOR FIT: ")
        ax.set_title(
            f"{verdict}{obs}: $\\phi_J$={pj:.5f} q={q:.3f} 1/z$\\nu$={s:.3f} $\\beta$={b[0]:.2f}"
            f" ($\\chi^2_{{dof}}$={f.chi2_dof:.2f})", fontsize=8, color="k" if good else "r",
        )  # fmt: skip
        ax.set(yscale="log", xlabel=r"$x = (\phi-\phi_J)/\dot\gamma^{1/z\nu}$",
               ylabel=rf"${obs if obs == 'p' else chr(92) + 'sigma'}/\dot\gamma^q$")  # fmt: skip
        fin = np.isfinite(ys_all) & (ys_all > 0)
        if fin.any():  # limits from the data, not from a fitted curve
            ax.set_ylim(ys_all[fin].min() / 3, ys_all[fin].max() * 3)
            span = max(np.abs(xs_all).max(), f.x_max or 0) * 1.05
            ax.set_xlim(-span, span)
        ax.legend(fontsize=6, ncol=2)
    f = next((f for f in fits.values() if f is not None), None)
    window = (
        ""
        if f is None
        else (f": rate <= {f.rate_max:g}, |x| <= {f.x_max:g}" if f.rate_max and f.x_max else "")
    )
    fig.suptitle(f"scaling collapse, leading form Eq. (11) (Fig. 5){window}")
    return _save(fig, path)


def fig_rate_dependence(table, path, q: float, phi_J=None) -> Path:
    """Fig. 8: O/rate^q vs rate for each phi near phi_J (log-log)."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    phis = np.unique(table["phi"])
    centre = phi_J if phi_J is not None else np.median(phis)
    phis = phis[np.argsort(np.abs(phis - centre))[:12]]  # the 12 phi nearest phi_J, as in Fig. 8
    cmap = plt.get_cmap("coolwarm")
    for ax, obs in zip(axes, ("p", "sigma"), strict=True):
        for i, ph in enumerate(np.sort(phis)):
            g = table[np.isclose(table["phi"], ph)].sort_values("rate")
            ax.errorbar(g["rate"], g[obs] / g["rate"] ** q, g[f"{obs}_err"] / g["rate"] ** q,
                        fmt="o-", ms=3, lw=0.8, color=cmap(i / max(1, len(phis) - 1)),
                        label=f"{ph:.5f}")  # fmt: skip
        ax.set(xscale="log", yscale="log", xlabel=r"$\dot\gamma$",
               ylabel=f"{obs}/rate^q (q = {q:.3f})")  # fmt: skip
    axes[1].legend(title=r"$\phi$", fontsize=6, ncol=2)
    fig.suptitle("Fig. 8: correction to scaling seen at fixed phi")
    return _save(fig, path)


def fig_mu(table, path, phi_J=None) -> Path:
    """Fig. 13: mu = sigma/p vs phi per rate."""
    fig, ax = plt.subplots(figsize=(5.5, 4))
    colors = _rate_colors(table["rate"])
    for r, g in table.groupby("rate"):
        ax.errorbar(g["phi"], g["mu"], g["mu_err"], fmt="o-", ms=3, lw=0.8, color=colors[r],
                    label=f"{r:.0e}")  # fmt: skip
    _phi_J_line(ax, phi_J)
    ax.set(xlabel=r"$\phi$", ylabel=r"$\mu = \sigma/p$", title="macroscopic friction (Fig. 13)")
    ax.legend(fontsize=6, ncol=2)
    return _save(fig, path)


_SCAN_PANELS = {
    "params": (("chi2_dof", r"$\chi^2_{dof}$"), ("phi_J", r"$\phi_J$"), ("q", "q"),
               ("inv_znu", r"$1/z\nu$")),
    "exponents": (("beta", r"$\beta$"), ("y", "y")),
    "omega": (("omega_z", r"$\omega/z$"), ("omega_nu", r"$\omega\nu$")),
}  # fmt: skip


def fig_scan(scan: ScanResult, model: str, path, which: str = "params") -> Path:
    """Figs. 4/6 (leading) and 9/10 (corrections): chi2_dof and phi_J, q, 1/z nu vs rate_max,
    one curve per x_max, p left, sigma right; ``which='exponents'``: Figs. 7/11; 'omega': Fig. 12.
    Open symbols: fits flagged not converged."""
    panels = _SCAN_PANELS[which]
    df = scan.to_frame()
    df = df[df["model"] == model]
    fig, axes = plt.subplots(len(panels), 2, figsize=(9, 2.3 * len(panels)), squeeze=False)
    xms = sorted(df["x_max"].dropna().unique())
    for j, obs in enumerate(("p", "sigma")):
        d = df[df["observable"] == obs]
        for i, (col, lab) in enumerate(panels):
            ax = axes[i, j]
            for k, xm in enumerate(xms):
                g = d[d["x_max"] == xm].sort_values("rate_max")
                if col not in g:
                    continue
                v = g[col].astype(float)
                fin = np.isfinite(v)  # inf/NaN (failed fits) cannot go on a log axis
                if col == "chi2_dof":
                    fin &= (v > 0) & (v < 1e12)
                g = g[fin]
                ok = g["converged"].astype(bool)
                err = g.get(f"{col}_err")
                if err is not None:  # no error bar where it is undefined or dwarfs the value
                    e = err.astype(float)
                    err = e.where(np.isfinite(e) & (e < 10 * np.abs(g[col].astype(float))), np.nan)
                off = 1 + 0.04 * (k - len(xms) / 2)  # spread the x_max curves apart a little
                ax.errorbar(g["rate_max"][ok] * off, g[col][ok],
                            None if err is None else err[ok].astype(float), fmt="o-", ms=4,
                            color=f"C{k}", label=f"$x_{{max}}$={xm:g}")  # fmt: skip
                ax.plot(g["rate_max"][~ok] * off, g[col][~ok], "o", mfc="none", color=f"C{k}")
            ax.set_xscale("log")
            if col == "chi2_dof":
                ax.set_yscale("log")
                ax.axhline(1, color="k", lw=0.6)
            ax.set_ylabel(lab)
            if i == len(panels) - 1:
                ax.set_xlabel(r"$\dot\gamma_{max}$")
        axes[0, j].set_title(f"{obs}, {model} form")
    axes[0, 1].legend(fontsize=7)
    return _save(fig, path)


def fig_law(fit: LawFit, path) -> Path:
    """Fig. 15 (I vs phi), Fig. 16 (mu vs phi, hard-core points) or Fig. 14 (mu vs rate)."""
    fig, ax = plt.subplots(figsize=(5.5, 4))
    pts = fit.points
    ok = fit.converged and np.all(np.isfinite(fit.params))
    if fit.law == "dilatancy":
        ax.errorbar(pts["phi"], pts["I"], pts["I_err"], fmt="o", ms=4, label="hard-core points")
        if ok:
            pj, a, C = fit.params
            # stop the curve a decade below the smallest measured I, not at I = 0
            ph_end = pj - (0.1 * pts["I"].min() / C) ** a
            ph = np.linspace(pts["phi"].min(), max(ph_end, pts["phi"].max()), 200)
            ax.plot(ph, C * (pj - ph) ** (1 / a), "k-",
                    label=f"$\\phi_J$={pj:.5f}, a={a:.3f}$\\pm${fit.stderr[1]:.3f}")  # fmt: skip
        ax.set(yscale="log", xlabel=r"$\phi$", ylabel=r"$I = \dot\gamma/\sqrt{p}$",
               title="dilatancy law (Fig. 15): a biased high (Sec. V D)")  # fmt: skip
    elif fit.law == "friction_phi":
        ax.errorbar(pts["phi"], pts["mu"], pts["mu_err"], fmt="o", ms=4, label="hard-core points")
        if ok:
            pj, wn, mj, C = fit.params
            ph = np.linspace(pts["phi"].min(), pj, 200)
            ax.plot(ph, mj + C * (pj - ph) ** wn, "k-",
                    label=f"$\\phi_J$={pj:.5f}" + (" (fixed, scaling fit)" if "fixed at" in fit.message else "")
                    + f", $\\omega\\nu$={wn:.2f}$\\pm${fit.stderr[1]:.2f}")  # fmt: skip
        ax.set(xlabel=r"$\phi$", ylabel=r"$\mu$", title="friction law, Eq. (32) (Fig. 16)")
    else:
        ax.errorbar(pts["rate"], pts["mu"], pts["mu_err"], fmt="o", ms=4, label=fit.rule)
        if ok:
            h1, h2, w = fit.params
            r = np.geomspace(pts["rate"].min(), pts["rate"].max(), 200)
            ax.plot(r, h1 + h2 * r**w, "k-",
                    label=f"$\\omega/z$={w:.3f}$\\pm${fit.stderr[2]:.3f}")  # fmt: skip
        ax.set(xscale="log", xlabel=r"$\dot\gamma$", ylabel=r"$\mu$",
               title=r"$\mu$ vs rate, Eq. (38) (Fig. 14)")  # fmt: skip
    if not ok:
        ax.text(0.05, 0.9, f"fit failed: {fit.message[:60]}", transform=ax.transAxes, fontsize=7,
                color="red")  # fmt: skip
    ax.legend(fontsize=7)
    return _save(fig, path)


def fig_finite_size(table, companion, path) -> Path:
    """Fig. 17: p and sigma against rate at the companion table's phi, for both N."""
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.8))
    phis = sorted(companion["phi"].unique())
    colors = plt.get_cmap("tab10")
    for ax, o in zip(axes, ("p", "sigma"), strict=True):
        for i, phi in enumerate(phis):
            for df, marker, ls in ((table, "o", "-"), (companion, "s", "--")):
                d = df[np.isclose(df["phi"], phi, rtol=0, atol=1e-9)].sort_values("rate")
                if d.empty:
                    continue
                n = int(d["N"].iloc[0])
                ax.errorbar(d["rate"], d[o], yerr=d[f"{o}_err"], marker=marker, ls=ls, ms=4,
                            color=colors(i), mfc="none" if marker == "s" else colors(i),
                            label=f"phi={phi:g}, N={n}")  # fmt: skip
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("rate")
        ax.set_ylabel(o)
    axes[0].legend(fontsize=7)
    fig.suptitle("finite-size check (Fig. 17)")
    return _save(fig, path)


def make_all(table, out: str | os.PathLike, *, leading: dict, corrections: dict, scan,
             hardcore: dict | None) -> list[Path]:  # fmt: skip
    """Write every figure into ``out``; returns the paths."""
    out = Path(out)
    cands = [f for f in (corrections.get("p"), leading.get("p")) if f is not None and f.converged]
    best = cands[0] if cands else None
    pj = best.value("phi_J") if best is not None else None
    s = best.value("inv_znu") if best is not None else None
    q = best.value("q") if best is not None else 0.4
    paths = [
        fig_sampling(table, out / "fig01_state_points.png", pj, s),
        fig_raw(table, out / "fig02_raw_p_sigma.png", pj),
        fig_raw(table, out / "fig03_bagnold.png", pj, bagnold=True),
        fig_collapse(leading, table, out / "fig05_collapse_leading.png"),
        fig_rate_dependence(table, out / "fig08_O_over_rate_q.png", q, pj),
        fig_mu(table, out / "fig13_mu_vs_phi.png", pj),
    ]
    if scan is not None:
        models = {f.model for f in scan.fits}
        names = {"leading": ("04_06", "07", None), "corrections": ("09_10", "11", "12")}
        for m in ("leading", "corrections"):
            if m not in models:
                continue
            a, b, c = names[m]
            paths.append(fig_scan(scan, m, out / f"fig{a}_scan_{m}.png", "params"))
            paths.append(fig_scan(scan, m, out / f"fig{b}_scan_{m}_exponents.png", "exponents"))
            if c:
                paths.append(fig_scan(scan, m, out / f"fig{c}_scan_{m}_omega.png", "omega"))
    if hardcore:
        paths.append(fig_law(hardcore["friction_rate"], out / "fig14_mu_vs_rate.png"))
        paths.append(fig_law(hardcore["dilatancy"], out / "fig15_dilatancy.png"))
        paths.append(fig_law(hardcore["friction_phi"], out / "fig16_friction_phi.png"))
    return paths
