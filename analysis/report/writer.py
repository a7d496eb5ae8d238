"""``bagnold-analysis report``: a shipped campaign's figures and every number its REPORT.md quotes.

One call (:func:`write_report`) reads each table file once (:func:`.table.load.read_table`: the
table and the sha256 of the same bytes; every function below it takes the loaded table) and
writes, into ``out``; it is the report's one module that writes:

* ``numbers.json``: every number of the report (:func:`.report.numbers.compute_numbers`), each
  with the command that reproduces it;
* ``numbers.md``: the same numbers as a markdown block (:func:`.report.markdown.render_markdown`),
  which also replaces the text between :data:`BEGIN` and :data:`END` in ``REPORT.md`` if that
  file exists, and, with ``readme``, the README's Results table between :data:`README_BEGIN` and
  :data:`README_END` (:func:`.report.markdown.render_summary`);
* the figures (:func:`draw_figures`: :func:`.figures.catalogue.make_all` with the fits that
  :mod:`.scaling.choices` picks, and ``figures.json`` beside them) and a list of the paper's
  figures not drawn, and why;
* with ``compare`` (other campaigns' tables) or ``facts`` (a JSON file of the campaign's facts),
  the campaign part (:mod:`.report.campaign`) and its figure.

Every text file is written whole or not at all (:func:`.files.write_text_atomic`). The command line
(its options) is :mod:`.cli`'s.
"""

from __future__ import annotations

import json
import os
from dataclasses import replace
from pathlib import Path

from ..errors import AnalysisError
from ..files import write_text_atomic
from ..scaling.choices import X_MAX, figure_fits, marked
from ..table.finite_size import NU
from ..table.load import TableFile, read_table
from ..table.measured_xi import attach
from .campaign import SIZE_FIGURE
from .campaign_numbers import campaign_numbers
from .markdown import render_markdown, render_summary
from .numbers import (
    DEFAULT_BOOTSTRAP,
    FIGURE_LABELS,
    FSS_FIGURE,
    NOT_DRAWN,
    ReportFits,
    numbers_and_fits,
)
from .xi import XI_FIGURES, xi_numbers

BEGIN = "<!-- numbers:begin -->"
END = "<!-- numbers:end -->"
README_BEGIN = "<!-- results:begin -->"  # the README's Results table (render_summary)
README_END = "<!-- results:end -->"


def replace_block(text: str, block: str, begin: str = BEGIN, end: str = END) -> str:
    """``text`` with everything between ``begin`` and ``end`` replaced by ``block``."""
    i, j = text.find(begin), text.find(end)
    if i < 0 or j < i:
        raise AnalysisError(f"the file needs the markers {begin} and {end}, in that order")
    return text[: i + len(begin)] + "\n" + block + text[j:]


def extract_block(text: str, begin: str = BEGIN, end: str = END) -> str:
    """What :func:`replace_block` put between ``begin`` and ``end``."""
    i, j = text.find(begin), text.find(end)
    if i < 0 or j < i:
        raise AnalysisError(f"no {begin} ... {end} block")
    return text[i + len(begin) + 1 : j]


def _replace_block_in(path: Path, block: str, begin: str = BEGIN, end: str = END) -> None:
    """Replace the block of the file ``path``, read just before the write (others edit it too)."""
    write_text_atomic(path, replace_block(path.read_text(encoding="utf-8"), block, begin, end))


def write_report(table_path, out, *, bootstrap=DEFAULT_BOOTSTRAP, seed=0, workers=None,
                 report: str | os.PathLike | None = None, table_arg=None,
                 readme: str | os.PathLike | None = None, fss=None, compare=(),
                 facts=None, xi=()) -> dict:  # fmt: skip
    """Write figures, numbers.json, numbers.md and refresh REPORT.md's block (module doc);
    ``report`` is that REPORT.md (default: ``out/REPORT.md``, if it exists); the numbers are
    returned, with ``report_updated``. Each table file (``table_path``, ``fss``, every
    ``compare``, every ``xi``) is read once, here (:func:`.table.load.read_table`). With ``xi``
    (tables of runs that measured their velocity correlations), the main table's rows get the
    measured xi at their state points before any fit (:func:`.table.measured_xi.attach`), and
    ``nums["xi"]`` (:func:`.report.xi.xi_numbers`) with its figures."""
    if bootstrap and bootstrap < 2:
        raise AnalysisError(f"--bootstrap needs at least 2 replicas, got {bootstrap}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    main = read_table(table_path)
    xi_t = [read_table(x) for x in xi]
    if xi_t:  # the fits judge the rows at the measured state points on the measured L/xi
        main = replace(main, table=attach(main.table, [t.table for t in xi_t],
                                          [t.arg for t in xi_t]))  # fmt: skip
    fss_t = read_table(fss) if fss is not None else None
    compared = [read_table(c) for c in compare]
    nums, fits = numbers_and_fits(main, table_arg=table_arg, bootstrap=bootstrap, seed=seed,
                                  workers=workers, fss=fss_t)  # fmt: skip
    nums["figures"], nums["not_drawn"] = draw_figures(main.table, out, nums, fits, fss_t)
    if compare or facts is not None:
        nums["campaign"] = campaign_numbers(main, nums["table"], nums, compare=compared,
                                            fss=fss_t, facts=facts, bootstrap=bootstrap,
                                            seed=seed, workers=workers)  # fmt: skip
        _campaign_figure(nums["campaign"], out)
        if nums["campaign"].get("figure"):
            nums["figures"].append(nums["campaign"]["figure"])
    if xi_t:
        nums["xi"] = xi_numbers(main.table, xi_t, nums)
        nums["figures"] += _xi_figures(nums["xi"], out)
    for stale in set(out.glob("fig*.png")) - {out / f for f in nums["figures"]}:
        stale.unlink()  # a figure an earlier table drew and this one does not must not linger
    nums["readme"] = None if readme is None else Path(readme).name  # the header's command line
    write_text_atomic(out / "numbers.json", json.dumps(nums, indent=1, allow_nan=False) + "\n")
    block = render_markdown(nums)
    write_text_atomic(out / "numbers.md", block)
    rep = Path(report) if report is not None else out / "REPORT.md"
    nums["report_updated"] = False
    if rep.exists():
        _replace_block_in(rep, block)
        nums["report_updated"] = True
    if readme is not None:
        _replace_block_in(Path(readme), render_summary(nums), README_BEGIN, README_END)
    return nums


def draw_figures(table, out, nums: dict, fits: ReportFits, fss: TableFile | None = None):
    """The report's figures, into ``out``, by :func:`.figures.catalogue.make_all` (with its
    figures.json) from the fits :mod:`.scaling.choices` picks (:func:`figure_fits`): Fig. 5 from
    the headline leading fit of each observable (the one the README's Results table quotes;
    where none is acceptable, the narrowest window with enough points, as
    ``bagnold-analysis figures``), the headline leading fit of p marked on every figure, the
    bootstrap intervals of the report's fits on the scan figures; with ``fss`` and rows in
    common, Fig. 17. Returns the file names drawn and the paper's figures not drawn, with why."""
    from ..figures.catalogue import make_all  # matplotlib-heavy: only where figures are drawn

    leading, selection = figure_fits(table, fits.lead_fits, phi_window=tuple(nums["phi_window"]),
                                     x_max=X_MAX)  # fmt: skip
    skipped: dict = {}
    paths = make_all(table, out, leading=leading, marked=marked(leading), scan=fits.scan,
                     hardcore=fits.hardcore, laws_phi_J=nums["hardcore"].get("phi_J_scaling"),
                     bootstrap_fits=tuple(fits.lead_fits) + tuple(fits.corr_fits),
                     collapse_selection=selection, skipped=skipped)  # fmt: skip
    not_drawn = dict(NOT_DRAWN)
    if fits.hardcore is None:
        not_drawn["Figs. 14-16"] = "no point of the table is in the hard-core limit"
    for name, why in skipped.items():
        not_drawn[FIGURE_LABELS.get(name, name)] = why
    names = [Path(p).name for p in paths]
    if fss is not None and nums["fss"]["rows"]:
        from ..figures.rheology import fig_finite_size  # matplotlib-heavy (see above)

        names.append(fig_finite_size(table, fss.table, Path(out) / FSS_FIGURE).name)
        not_drawn.pop("Fig. 17", None)
    elif fss is not None:
        not_drawn["Fig. 17"] = (f"{fss.arg} shares no state point with the table at another N "
                                "(the campaign part's finite-size study joins its rows)")  # fmt: skip
    return names, not_drawn


def _xi_figures(xi: dict, out: Path) -> list[str]:
    """The measured xi's figures (:data:`.report.xi.XI_FIGURES`); why one is not drawn goes to
    ``xi["not_drawn"]``."""
    from ..figures.campaign import fig_pairs_measured_xi, fig_xi_phi, fig_xi_rate  # matplotlib
    from ..figures.common import FigureSkipped  # matplotlib too

    draw = (lambda p: fig_xi_rate(xi, p), lambda p: fig_xi_phi(xi, p, NU),
            lambda p: fig_pairs_measured_xi(xi, p))  # fmt: skip
    names, xi["not_drawn"] = [], {}
    for name, f in zip(XI_FIGURES, draw, strict=True):
        try:
            names.append(f(out / name).name)
        except FigureSkipped as exc:
            xi["not_drawn"][name] = str(exc)
    return names


def _campaign_figure(c: dict, out: Path) -> None:
    """The campaign part's figure (:data:`.report.campaign.SIZE_FIGURE`), its name (or why not)
    recorded in ``c``."""
    from ..figures.campaign import fig_size_ratio  # matplotlib-heavy (see draw_figures)
    from ..figures.common import FigureSkipped  # matplotlib too

    try:
        c["figure"] = fig_size_ratio(c["finite_size"], out / SIZE_FIGURE).name
    except FigureSkipped as exc:
        c["figure"], c["figure_skipped"] = None, str(exc)
