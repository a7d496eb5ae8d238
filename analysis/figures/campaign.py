"""The campaign report's own figure (issue 31): O_N / O_ref at equal (phi, rate) against L/xi,
from the N-pairs of :func:`.report.campaign.size_numbers` (not a figure of the paper)."""

from __future__ import annotations

from pathlib import Path

import matplotlib.ticker as mticker
import numpy as np

from .common import FigureSkipped, caption, plt, save

_MARKERS = {256.0: "v", 1024.0: "o", 4096.0: "s", 16384.0: "D", 65536.0: "^", 262144.0: "P"}


def size_ratio_points(pairs: list[dict], ref_N: float) -> list[dict]:
    """The pairs with the reference size: O_N / O_ref with its error and L/xi of the smaller box
    of the pair (where finite size would show first)."""
    out = []
    for p in pairs:
        if ref_N not in (p["N_small"], p["N_large"]):
            continue
        r, e = 1.0 + p["D"], p["D_err"]  # O_small / O_large
        if p["N_small"] == ref_N:  # O_N / O_ref = O_large / O_small
            r, e = 1.0 / r, e / r**2
        N = p["N_large"] if p["N_small"] == ref_N else p["N_small"]
        out.append({"N": N, "phi": p["phi"], "rate": p["rate"], "ratio": r, "err": e,
                    "l_over_xi": p["l_over_xi"]})  # fmt: skip
    return out


def fig_size_ratio(size: dict, path) -> Path:
    """p_N / p_ref and sigma_N / sigma_ref against L/xi of the smaller box, one marker per N,
    the rule's L/xi = c as a vertical line. Raises :class:`FigureSkipped` without pairs."""
    ref = size["ref_N"]
    pts = {o: size_ratio_points(d["pairs"], ref) for o, d in size["observables"].items()}
    if not any(pts.values()):
        raise FigureSkipped(f"no state point of the tables has N = {ref:g} and another N at "
                            "equal (phi, rate)")  # fmt: skip
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), sharey=True)
    for ax, (o, ps) in zip(axes, pts.items(), strict=True):
        for N in sorted({p["N"] for p in ps}):
            sub = [p for p in ps if p["N"] == N]
            ax.errorbar([p["l_over_xi"] for p in sub], [p["ratio"] for p in sub],
                        yerr=[p["err"] for p in sub], ls="none", marker=_MARKERS.get(N, "o"),
                        ms=4, capsize=2, label=f"N = {N:g} (n = {len(sub)})")  # fmt: skip
        ax.axhline(1.0, color="k", lw=0.7)
        ax.axvline(size["c"], color="tab:red", lw=0.8, ls="--",
                   label=f"rule L/xi = {size['c']:g}")  # fmt: skip
        ax.set_xscale("log")
        # plain labels at a few round values: the log axis' own minor labels overlap here
        ax.xaxis.set_major_locator(mticker.FixedLocator([1, 2, 2.5, 5, 10, 20, 50, 100]))
        ax.xaxis.set_major_formatter(mticker.FormatStrFormatter("%g"))
        ax.xaxis.set_minor_formatter(mticker.NullFormatter())
        name = "p" if o == "p" else r"\sigma"
        ax.set_ylabel(f"${name}_N / {name}_{{{ref:g}}}$")
        ax.set_xlabel("L/xi of the smaller box of the pair")
        amp = size["observables"][o]["amplitude"]
        ax.set_title(f"{o}: xi = {amp['A']:.3g} rate^(-{size['inv_z']:.3g})", fontsize=9)
        ax.legend(fontsize=7)
    fig.suptitle(f"finite size: O_N / O_{ref:g} at equal (phi, rate)")
    fig.tight_layout()
    lx = np.array([p["l_over_xi"] for ps in pts.values() for p in ps])
    caption(fig, f"Each point: one (phi, rate) at which N and N = {ref:g} both ran, O_N / O_ref "
            f"with its error (the two runs' own errors); L/xi from {lx.min():.2g} to "
            f"{lx.max():.2g}. A: {size['observables']['p']['amplitude']['source']}; 1/z: "
            f"{size['inv_z_source']}.")  # fmt: skip
    return save(fig, path)


def _phi_colors(phis) -> dict:
    cmap = plt.get_cmap("viridis")
    ph = sorted(set(phis))
    return {p: cmap(i / max(1, len(ph) - 1)) for i, p in enumerate(ph)}


def fig_xi_rate(xi: dict, path) -> Path:
    """xi against the rate at each phi (colour) and N (marker), log axes; a curve with no
    minimum inside L/2 as a triangle at L/2 (a lower bound); the power law near phi_J with its
    1/z, and the scaling fit's 1/z through the same middle point. Right: the measured L/xi of
    the main table's rows against the law's, the rule's c on both axes."""
    if not xi["points"]:
        raise FigureSkipped("no state point with a measured xi")
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10.5, 4.3))
    _xi_rate_panel(ax, xi)
    _rule_panel(bx, xi)
    fig.tight_layout()
    law = xi["power_law"]
    note = law.get("reason") or (f"1/z = {law['inv_z']:.3f} ± {law['inv_z_err']:.3f} from "
                                 f"{law['n']} points of N = {law['N']:g} at phi "
                                 f"{', '.join(f'{v:g}' for v in law['phi'])}")  # fmt: skip
    caption(
        fig, f"xi: the first negative minimum of the velocity correlation along the flow. {note}."
    )
    return save(fig, path)


def _xi_rate_panel(ax, xi: dict) -> None:
    pts = xi["points"]
    col = _phi_colors(p["phi"] for p in pts)
    seen = set()
    for p in pts:
        if p["capped"]:
            ax.plot(p["rate"], p["L"] / 2, "^", mfc="none", color=col[p["phi"]], ms=6)
            continue
        lab = f"phi {p['phi']:.4g}, N {p['N']:g}"
        ax.errorbar(p["rate"], p["xi"], yerr=p["xi_err"], ls="none", ms=4, capsize=2,
                    marker=_MARKERS.get(p["N"], "o"), color=col[p["phi"]],
                    mfc=col[p["phi"]] if p["N"] >= 16384 else "none",
                    label=None if lab in seen else lab)  # fmt: skip
        seen.add(lab)
    law = xi["power_law"]
    if law["determined"]:
        r = np.geomspace(min(law["rates"]), max(law["rates"]), 20)
        ax.plot(r, law["A"] * r ** (-law["inv_z"]), "k-", lw=1,
                label=f"fit at N {law['N']:g}: 1/z = {law['inv_z']:.2f} ± {law['inv_z_err']:.2f}")  # fmt: skip
        if law.get("inv_z_fit"):
            mid = np.sqrt(min(law["rates"]) * max(law["rates"]))
            x0 = law["A"] * mid ** (-law["inv_z"])
            ax.plot(r, x0 * (r / mid) ** (-law["inv_z_fit"]), "k--", lw=0.8,
                    label=f"scaling fit's 1/z = {law['inv_z_fit']:.2f}")  # fmt: skip
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("rate [1/tau_e]")
    ax.set_ylabel("xi [d_s] (first minimum of C_x)")
    ax.set_title("measured xi; filled: N >= 16384, open: smaller boxes", fontsize=9)
    ax.legend(fontsize=6, ncol=2)


def _rule_panel(bx, xi: dict) -> None:
    rows = (xi.get("rule") or {}).get("measured") or []
    if not rows:
        bx.set_axis_off()
        bx.text(0.5, 0.5, "no row of the main table has a measured xi", ha="center")
        return
    c = xi["rule"]["c"]
    bx.plot([r["l_over_xi_law"] for r in rows], [r["l_over_xi"] for r in rows], "o", ms=4,
            mfc="none", label=f"{len(rows)} rows of the main table")  # fmt: skip
    lim = [1, max(60, max(r["l_over_xi_law"] for r in rows) * 1.2)]
    bx.plot(lim, lim, "k-", lw=0.6, label="measured = law")
    bx.axhline(c, color="tab:red", ls="--", lw=0.8, label=f"rule L/xi = {c:g}")
    bx.axvline(c, color="tab:red", ls=":", lw=0.8)
    bx.set_xscale("log")
    bx.set_yscale("log")
    bx.set_xlabel(f"L/xi by the law (A = {xi['rule']['A']:.3g}, 1/z = {xi['rule']['inv_z']:.3g})")
    bx.set_ylabel("L/xi measured (largest box at the row's phi, rate)")
    bx.legend(fontsize=7)


def fig_xi_phi(xi: dict, path, nu: float) -> Path:
    """xi at each phi below phi_J (by at least the plateau rule's distance) at its lowest rate
    against phi_J - phi, log axes: filled where xi no longer depends on the rate, open (a lower
    bound) where it still grows; a guide of slope -nu."""
    q = xi["plateaus"]
    if not q:
        raise FigureSkipped(f"no phi at least {xi['plateau_min_dphi']:g} below phi_J = "
                            f"{xi['phi_J']:.5g} has a measured xi at two rates")  # fmt: skip
    fig, ax = plt.subplots(figsize=(5.6, 4.3))
    for p in q:
        ax.errorbar(p["dphi"], p["xi"], yerr=p["xi_err"], marker=_MARKERS.get(p["N"], "o"),
                    ls="none", capsize=2, color="tab:blue",
                    mfc="tab:blue" if p["rate_independent"] else "none")  # fmt: skip
        ax.annotate(f"{p['rate']:.2g}", (p["dphi"], p["xi"]), fontsize=6, xytext=(3, 3),
                    textcoords="offset points")  # fmt: skip
    flat = [p for p in q if p["rate_independent"]] or q
    d0 = np.exp(np.mean(np.log([p["dphi"] for p in flat])))
    x0 = np.exp(np.mean(np.log([p["xi"] for p in flat])))
    d = np.geomspace(min(p["dphi"] for p in q) / 1.3, max(p["dphi"] for p in q) * 1.3, 10)
    ax.plot(d, x0 * (d / d0) ** (-nu), "k--", lw=0.8, label=f"slope -nu = -{nu:g} (a guide)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(f"phi_J - phi (phi_J = {xi['phi_J']:.5g})")
    ax.set_ylabel("xi [d_s] at the lowest rate (labelled)")
    n_flat = sum(p["rate_independent"] for p in q)
    ax.set_title(f"xi below phi_J: {n_flat} of {len(q)} phi rate-independent (filled)", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    caption(fig, "Filled: xi at the two lowest rates agrees within 2 combined errors, in a box "
            "that does not bend it (L/xi >= 8); open: xi still grows as the rate falls, or the box "
            "bends it (a lower bound on the quasistatic xi either way).")  # fmt: skip
    return save(fig, path)


def fig_pairs_measured_xi(xi: dict, path) -> Path:
    """The N-pairs' O_small/O_large - 1 of p and sigma against the measured L/xi of the smaller
    box, the rule's c as a vertical line."""
    prs = xi["pairs"]
    if not any(prs.values()):
        raise FigureSkipped("no N-pair of the --xi tables has a measured xi in its smaller box")
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.0), sharey=True)
    c = (xi.get("rule") or {}).get("c", 2.5)
    for ax, (o, ps) in zip(axes, prs.items(), strict=True):
        for key in sorted({(p["N_small"], p["N_large"]) for p in ps}):
            sub = [p for p in ps if (p["N_small"], p["N_large"]) == key]
            ax.errorbar([p["l_over_xi"] for p in sub], [p["D"] for p in sub],
                        yerr=[p["D_err"] for p in sub], ls="none", marker="o", ms=4, capsize=2,
                        label=f"N {key[0]:g} / {key[1]:g} (n = {len(sub)})")  # fmt: skip
        ax.axhline(0.0, color="k", lw=0.7)
        ax.axvline(c, color="tab:red", lw=0.8, ls="--", label=f"rule L/xi = {c:g}")
        ax.set_xlabel("measured L/xi of the smaller box (xi of the larger)")
        ax.set_title(o, fontsize=9)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("O_small / O_large - 1")
    fig.tight_layout()
    caption(fig, "Each point: one (phi, rate) run at both N in the --xi tables, with the two "
            "runs' own errors.")  # fmt: skip
    return save(fig, path)
