"""The analysis table of a campaign store: one row per finished run, its summary's columns."""

from __future__ import annotations

from pathlib import Path

from .. import samples, store


def table(out: str | Path):
    """The analysis table (MODEL.md columns first) of every finished run, as a DataFrame."""
    import pandas as pd  # on use: a quarter second of the CLI's start-up

    camp = store.Campaign(out)
    if not camp.is_store():
        raise store.StoreError(f"{out} is not a campaign store (no campaign.json, no runs/)")
    rows, cols = [], list(samples.TABLE_COLUMNS)
    for h5 in camp.run_files():
        s = store.read_summary(h5)
        if "phi_err" in s and cols == samples.TABLE_COLUMNS:
            cols += samples.PRESSURE_COLUMNS
        rows.append(s)
    df = pd.DataFrame([{k: s.get(k) for k in cols} for s in rows], columns=cols)
    return df.sort_values(["phi", "rate", "seed"], ignore_index=True)
