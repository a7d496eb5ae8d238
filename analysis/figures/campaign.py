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
