"""The analysis table of a campaign store: one row per state point run, its summary's columns.

A run continued in parts (model.Params.part, campaign/extend.py) is one row, its parts combined
by samples.combine_parts, with a ``parts`` column when any row has more than one. The velocity
correlations' columns (correlation.TABLE_COLUMNS: xi, its interval, L/xi and why xi is NaN) come
last when any run has them, a row whose run file predates them NaN with that reason; a row
continued in parts has its first part's xi.
"""

from __future__ import annotations

import re
from pathlib import Path

from .. import correlation, samples, store

_PART = re.compile(r"_part\d+$")


def points(camp: store.Campaign) -> dict[str, list[tuple[Path, object, dict]]]:
    """The finished runs of a store per state point (the run name without its part): (run file,
    Params, summary) of each part, in the order of the parts."""
    out: dict[str, list] = {}
    store.verify_all(camp.run_files(), f"the table of {camp.root}")  # names every damaged one
    for h5 in camp.run_files():
        out.setdefault(_PART.sub("", h5.stem), []).append((h5, *store.read_params_summary(h5)))
    return {k: sorted(v, key=lambda fps: fps[1].part) for k, v in out.items()}


def table(out: str | Path):
    """The analysis table (the columns bagnold_analysis.table.load reads first) of every finished run, as a DataFrame."""
    import pandas as pd  # on use: a quarter second of the CLI's start-up

    camp = store.Campaign(out)
    if not camp.is_store():
        raise store.StoreError(f"{out} is not a campaign store (no campaign.json, no runs/)")
    rows, cols = [], list(samples.TABLE_COLUMNS)
    for parts in points(camp).values():
        try:
            s = samples.combine_parts([(summ, p) for _, p, summ in parts])
        except ValueError as e:
            raise store.StoreError(f"{out}: {e}") from e
        if "phi_err" in s and "phi_err" not in cols:
            cols += samples.PRESSURE_COLUMNS
        rows.append(s)
    if any(s.get("parts", 1) > 1 for s in rows):
        cols.append("parts")
    if any("xi" in s for s in rows):
        cols += correlation.TABLE_COLUMNS
        rows = [s if "xi" in s else {**s, **correlation.absent(correlation.NOT_RECORDED)}
                for s in rows]  # fmt: skip
    df = pd.DataFrame([{k: s.get(k, 1 if k == "parts" else None) for k in cols} for s in rows],
                      columns=cols)  # fmt: skip
    return df.sort_values(["phi", "rate", "seed"], ignore_index=True)
