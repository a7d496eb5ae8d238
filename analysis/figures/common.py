"""What every figure of :mod:`.figures.rheology` and :mod:`.figures.scans` shares: the Agg backend, how a
rate is written, which fit a figure's phi_J comes from, the paper's values as bands, and the one
exception of a figure that has nothing to show (:class:`FigureSkipped`)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import FixedLocator, FuncFormatter, LogLocator, NullLocator  # noqa: E402

from ..errors import AnalysisError  # noqa: E402
from ..scaling.result import FitResult  # noqa: E402

#: where the shipped headline campaign's figures are, from the repository root (named when a
#: table's own figures cannot all be drawn): the README's Results campaign since issue 31
SHIPPED_FIGURES = "data/vot2016-n4096/"
#: the colour of what a figure shows but does not trust (rejected fits, points outside |x| <= x_max)
GREY = "0.62"
CAPTION_SIZE = 7.5


class FigureSkipped(AnalysisError):
    """A figure with nothing to show: it is not drawn, and the message says why (an
    :class:`.errors.AnalysisError`, so that a command that draws one figure reports it as such)."""


def rate_label(rate: float) -> str:
    """A rate as the table has it, in the paper's notation: 1e-3, 3.16e-6 (never 3e-06)."""
    mantissa, exponent = f"{float(rate):.6e}".split("e")
    return f"{float(mantissa):.6g}e{int(exponent)}"


def rate_colors(rates) -> dict:
    """One viridis colour per distinct rate, the largest rate darkest."""
    rates = np.unique(rates)[::-1]
    cmap = plt.get_cmap("viridis")
    return {r: cmap(0.9 * i / max(1, rates.size - 1)) for i, r in enumerate(rates)}


def rate_axis(ax, rates, axis: str = "x") -> None:
    """A log rate axis ticked at exactly the given rates, each labelled as :func:`rate_label`."""
    rates = sorted({float(r) for r in rates})
    a = ax.xaxis if axis == "x" else ax.yaxis
    (ax.set_xscale if axis == "x" else ax.set_yscale)("log")
    a.set_major_locator(FixedLocator(rates))
    a.set_major_formatter(FuncFormatter(lambda v, _: rate_label(v)))
    a.set_minor_locator(NullLocator())
    (ax.set_xlim if axis == "x" else ax.set_ylim)(rates[0] / 1.6, rates[-1] * 1.6)
    ax.tick_params(axis=axis, labelsize=7, labelrotation=30 if axis == "x" else 0)


def plain_log_ticks(ax, axis: str = "y") -> None:
    """Log-axis tick labels as plain numbers at 1, 2, 5 per decade, so that a narrow range still
    carries several labelled ticks."""
    a = ax.yaxis if axis == "y" else ax.xaxis
    a.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
    a.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    a.set_minor_locator(NullLocator())


def save(fig, path) -> Path:
    """Write ``fig`` as a PNG at ``path`` (folders made) and close it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def caption(fig, text: str) -> None:
    """A caption under the axes, as a paper's figure has: what is drawn, from which fit."""
    fig.text(0.01, -0.005, text, ha="left", va="top", fontsize=CAPTION_SIZE, wrap=True)


def describe(f: FitResult) -> str:
    """Which fit this is, in words: 'leading fit of p, rate_max 3e-5, |x| <= 0.4'."""
    rm = "all rates" if f.rate_max is None else f"rate_max {rate_label(f.rate_max)}"
    xm = "" if f.x_max is None else f", |x| <= {f.x_max:g}"
    return f"{f.model} fit of {f.observable}, {rm}{xm}"


@dataclass(frozen=True)
class Marked:
    """The phi_J (and q, 1/z nu) a figure marks, and the fit it comes from."""

    phi_J: float
    q: float
    inv_znu: float
    source: str

    @classmethod
    def of(cls, f: FitResult | None) -> Marked | None:
        if f is None or not f.converged or not np.all(np.isfinite(f.params[:3])):
            return None
        verdict = "" if f.acceptable else " (rejected: chi2, selection or 1/znu)"
        return cls(f.value("phi_J"), f.value("q"), f.value("inv_znu"), describe(f) + verdict)

    def label(self) -> str:
        return rf"$\phi_J$ = {self.phi_J:.5f}: {self.source}"


def phi_J_line(ax, marked: Marked | None) -> None:
    """The marked phi_J as a dashed vertical line, its legend entry naming its fit."""
    if marked is not None:
        ax.axvline(marked.phi_J, ls="--", color="k", lw=0.8, label=marked.label())


def band(ax, value: float, err: float | None, label: str, color: str = "tab:red") -> None:
    """A paper's value as a horizontal band value +- err (a line if it has no error)."""
    ax.axhline(value, color=color, lw=0.8, ls=":", label=label)
    if err:
        ax.axhspan(value - err, value + err, color=color, alpha=0.13, lw=0)


def note(ax, text: str, color: str = "tab:red", loc: str = "upper left", size: float = 7) -> None:
    """A short statement written on the axes (what is missing, or what a fit failed at)."""
    x, ha = (0.02, "left") if "left" in loc else (0.98, "right")
    y, va = (0.96, "top") if "upper" in loc else (0.04, "bottom")
    ax.text(x, y, text, transform=ax.transAxes, ha=ha, va=va, fontsize=size, color=color,
            bbox=dict(boxstyle="round,pad=0.25", fc="white", ec=color, lw=0.6, alpha=0.9))  # fmt: skip


def fit_window(table, f: FitResult):
    """The rows of ``table`` in the rate and phi window of ``f`` (before its |x| selection)."""
    keep = np.ones(len(table), bool)
    if f.rate_max is not None:
        keep &= table["rate"].to_numpy() <= f.rate_max * (1 + 1e-9)
    if f.phi_min is not None:
        keep &= table["phi"].to_numpy() >= f.phi_min - 1e-12
    if f.phi_max is not None:
        keep &= table["phi"].to_numpy() <= f.phi_max + 1e-12
    return table[keep]
