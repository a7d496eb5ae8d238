"""The campaign part of ``bagnold-analysis report`` (issue 31) as numbers: :mod:`.report.campaign`
over the main table, the ``--compare`` tables and ``--fss``, added to the report's numbers by
:func:`.report.writer.write_report` (``nums["campaign"]``)."""

from __future__ import annotations

from collections.abc import Sequence

from ..scaling.choices import headline, size_inv_z
from ..table.load import TableFile
from . import campaign as rc
from .numbers import DEFAULT_BOOTSTRAP, scaling_numbers


def campaign_numbers(table: TableFile, table_arg, nums, *, compare: Sequence[TableFile] = (),
                     fss: TableFile | None = None, facts=None, bootstrap=DEFAULT_BOOTSTRAP, seed=0,
                     workers=None, systematics=True) -> dict:  # fmt: skip
    """The campaign part of the report (:mod:`.report.campaign`): the realisation scatter and
    the finite size over the union of ``table``, the ``compare`` tables and ``fss`` (all loaded,
    :class:`.table.load.TableFile`); the leading fits of each ``compare`` table side by side
    (same windows' rule, bootstrap and seed); the ``facts`` file. Its figure
    (:data:`.report.campaign.SIZE_FIGURE`) is the writer's."""
    others = [*compare, *([fss] if fss is not None else [])]
    df = rc.union([table.table, *(t.table for t in others)])
    inv_z, how = size_inv_z(headline(nums["leading"], "p"))
    c = {"tables": [table_arg, *(t.arg for t in others)],
         "realisations": rc.realisation_numbers(df),
         "finite_size": rc.size_numbers(df, inv_z, how, rc.ref_size(table.table)),
         "facts": rc.facts_numbers(facts),
         "lowest_safe_rate": rc.lowest_safe_rate(table.table, nums["leading"]), "compare": []}  # fmt: skip
    for other in compare:
        t = other.table
        sc, _, _ = scaling_numbers(t, other.arg, bootstrap=bootstrap, seed=seed, workers=workers,
                                   corrections=False, systematics=systematics)  # fmt: skip
        c["compare"].append({
            "table": other.arg, "table_sha256": other.sha256, "n_rows": int(len(t)),
            "N": sorted({int(n) for n in t.get("N", [])}), "n_phi": int(t["phi"].nunique()),
            "rates": sorted({float(r) for r in t["rate"]}, reverse=True), **sc,
            "lowest_safe_rate": rc.lowest_safe_rate(t, sc["leading"]),
            "side_by_side": rc.side_by_side(nums, sc),
        })  # fmt: skip
    return c
