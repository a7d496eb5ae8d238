"""The campaign part of ``bagnold-analysis report`` (issue 31) as numbers: :mod:`.report.campaign`
over the main table, the ``--compare`` tables and ``--fss``, added to the report's numbers by
:func:`.report.writer.write_report` (``nums["campaign"]``)."""

from __future__ import annotations

from pathlib import Path

from ..scaling.choices import headline, size_inv_z
from ..table.load import load_table
from . import campaign as rc
from .numbers import DEFAULT_BOOTSTRAP, scaling_numbers, table_sha256


def campaign_numbers(table, table_arg, nums, *, compare=(), fss=None, facts=None,
                     bootstrap=DEFAULT_BOOTSTRAP, seed=0, workers=None, out=None,
                     systematics=True) -> dict:  # fmt: skip
    """The campaign part of the report (:mod:`.report.campaign`): the realisation scatter and
    the finite size over the union of ``table``, the ``compare`` tables and ``fss``; the leading
    fits of each ``compare`` table side by side (same windows' rule, bootstrap and seed); the
    ``facts`` file; with ``out``, :data:`.report.campaign.SIZE_FIGURE`."""
    table = load_table(table)
    others = [str(c) for c in compare] + ([str(fss)] if fss is not None else [])
    loaded = {t: load_table(t) for t in others}  # each file read once
    df = rc.union([table, *loaded.values()])
    inv_z, how = size_inv_z(headline(nums["leading"], "p"))
    c = {"tables": [table_arg, *others], "realisations": rc.realisation_numbers(df),
         "finite_size": rc.size_numbers(df, inv_z, how, rc.ref_size(table)),
         "facts": rc.facts_numbers(facts),
         "lowest_safe_rate": rc.lowest_safe_rate(table, nums["leading"]), "compare": []}  # fmt: skip
    for path in compare:
        t = loaded[str(path)]
        sc, _, _ = scaling_numbers(t, str(path), bootstrap=bootstrap, seed=seed, workers=workers,
                                   corrections=False, systematics=systematics)  # fmt: skip
        c["compare"].append({
            "table": str(path), "table_sha256": table_sha256(path), "n_rows": int(len(t)),
            "N": sorted({int(n) for n in t.get("N", [])}), "n_phi": int(t["phi"].nunique()),
            "rates": sorted({float(r) for r in t["rate"]}, reverse=True), **sc,
            "lowest_safe_rate": rc.lowest_safe_rate(t, sc["leading"]),
            "side_by_side": rc.side_by_side(nums, sc),
        })  # fmt: skip
    if out is not None:
        from ..figures.campaign import fig_size_ratio  # matplotlib-heavy (see draw_figures)
        from ..figures.common import FigureSkipped  # matplotlib too

        try:
            c["figure"] = fig_size_ratio(c["finite_size"], Path(out) / rc.SIZE_FIGURE).name
        except FigureSkipped as exc:
            c["figure"], c["figure_skipped"] = None, str(exc)
    return c
