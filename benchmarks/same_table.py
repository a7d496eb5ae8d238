"""Behaviour unchanged: a tiny fixed-seed sweep gives the same table, number for number.

    python benchmarks/same_table.py            # compare with benchmarks/same_table_reference.csv
    python benchmarks/same_table.py --write    # (re)write the reference from the current code

Two phi, a three-rate chain, N=64, the harmonic (stock) pair style so that the result does not
depend on whether the plugin is compiled; the skin pinned to the value the reference was made with;
one worker. Every number of the table must agree
exactly (floats compared by their repr): the orchestration layer moves data, it computes nothing.
Prints the number of cells compared and the first differences; exit status 1 on any difference.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import pandas as pd

from bagnoldwf.campaign import plan as P
from bagnoldwf.campaign import sweep
from bagnoldwf.campaign import table as campaign_table

REFERENCE = Path(__file__).with_name("same_table_reference.csv")
PLAN = """
[campaign]
out = "{out}"
N = 64
seeds = [3]
sample_strain = 0.002
checkpoint_strain = 0.25
pair = "harmonic"
skin = 0.3                  # pinned: a default that changes is a change of the physics, not of this layer

[grid]
phi = [0.82, 0.86]
rates = [1e-2, 5e-3, 2e-3]

[strain]
"1e-2" = 0.6
"5e-3" = 0.4
"2e-3" = 0.3
"""


def fresh_table() -> pd.DataFrame:
    with tempfile.TemporaryDirectory(prefix="same-table-") as d:
        f = Path(d) / "plan.toml"
        f.write_text(PLAN.format(out=Path(d) / "store"))
        recs = sweep.sweep(P.load(f), workers=1, progress=False)
        bad = [r for r in recs if r["state"] != "done"]
        if bad:
            raise SystemExit(f"sweep did not finish: {bad}")
        return campaign_table.table(Path(d) / "store")


def _cells(df: pd.DataFrame) -> list[list[str]]:
    return [[repr(v) for v in row] for row in df.astype(object).itertuples(index=False)]


def compare(new: pd.DataFrame, ref: pd.DataFrame) -> list[str]:
    """The differences between two tables, one line each (empty: identical)."""
    if list(new.columns) != list(ref.columns):
        return [f"columns differ: {list(new.columns)} vs {list(ref.columns)}"]
    if len(new) != len(ref):
        return [f"row count differs: {len(new)} vs {len(ref)}"]
    diffs = []
    for i, (a, b) in enumerate(zip(_cells(new), _cells(ref), strict=True)):
        for col, x, y in zip(new.columns, a, b, strict=True):
            if x != y:
                diffs.append(f"row {i} {col}: {x} != reference {y}")
    return diffs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--write", action="store_true", help="write the reference from this code")
    a = ap.parse_args(argv)
    new = fresh_table()
    # through CSV both ways, so that the comparison sees what a reader of the table sees
    with tempfile.NamedTemporaryFile(suffix=".csv") as t:
        new.to_csv(t.name, index=False, float_format="%.17g")
        new = pd.read_csv(t.name)
    if a.write:
        new.to_csv(REFERENCE, index=False, float_format="%.17g")
        print(f"{len(new)} rows -> {REFERENCE}")
        return 0
    ref = pd.read_csv(REFERENCE)
    diffs = compare(new, ref)
    n = new.size
    if diffs:
        print(f"DIFFERENT: {len(diffs)} of {n} cells", *diffs[:20], sep="\n")
        return 1
    print(f"same table: {len(new)} rows x {len(new.columns)} columns, {n} cells identical")
    return 0


if __name__ == "__main__":
    sys.exit(main())
