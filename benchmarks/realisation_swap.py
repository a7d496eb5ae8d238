"""The referee's swap test of issue 39, with the independent realisations this repository holds: the
N = 4096 campaign's rows at phi 0.843 replaced, at every state point where their errors converged,
by the data/xi chains there (issue 42: three more seeds, each from its own random start), then the
README's headline fits (and the narrowest acceptable windows of before) refitted on the shipped
and on the swapped table, each set beside its quoted interval from numbers.json.

    python benchmarks/realisation_swap.py        # a few seconds

Measured 2026-12-25: p at 1e-4 -> phi_J 0.84276, beta 3.62 (quoted [0.84267, 0.84340],
[3.56, 4.03]); sigma at 1.78e-4 -> 0.84247, 3.09 (quoted [0.842458, 0.842770], [3.080, 3.204]);
p at 1.78e-5 and sigma at 3.16e-5 do not converge on the swapped table.
"""

import json
from pathlib import Path

import numpy as np
import pandas as pd
from bagnold_analysis.scaling.choices import headline, parse_phi_window
from bagnold_analysis.scaling.fit import fit_scaling
from bagnold_analysis.table.load import load_table

ROOT = Path(__file__).resolve().parents[1]
PHI = 0.843


def swapped(main: pd.DataFrame, other: pd.DataFrame) -> tuple[pd.DataFrame, list]:
    x = other[np.isclose(other["phi"], PHI) & (other["N"] == 4096) & other["errors_converged"]]
    rates = sorted({round(float(r), 12) for r in x["rate"]})
    keep = ~(np.isclose(main["phi"], PHI) & main["rate"].round(12).isin(rates))
    cols = [c for c in main.columns if c in x.columns]
    return pd.concat([main[keep], x[cols]], ignore_index=True), rates


def main() -> None:
    table = load_table(ROOT / "data/vot2016-n4096/table.csv")
    nums = json.loads((ROOT / "data/vot2016-n4096/numbers.json").read_text())
    swap, rates = swapped(table, load_table(ROOT / "data/xi/table-n4096.csv"))
    print(f"phi {PHI}: the campaign's rows at {len(rates)} rates replaced by data/xi's")
    lo, hi = parse_phi_window("auto", table)
    for obs, rm in (("p", None), ("sigma", None), ("p", 1.78e-5), ("sigma", 3.16e-5)):
        rec = (
            headline(nums["leading"], obs)
            if rm is None
            else next(r for r in nums["leading"] if r["observable"] == obs and r["rate_max"] == rm)
        )
        rm = rec["rate_max"]
        q = {n: rec[n].get("quoted") or {} for n in ("phi_J", "beta")}
        for name, t in (("shipped", table), ("swapped", swap)):
            f = fit_scaling(t, obs, "leading", rate_max=rm, x_max=0.4, phi_min=lo, phi_max=hi,
                            drop_invalid=True)  # fmt: skip
            inside = {n: (q[n].get("lo") is not None and f.converged
                          and q[n]["lo"] <= f.value(n) <= q[n]["hi"]) for n in q}  # fmt: skip
            print(f"{obs:5s} rate_max {rm:g} {name}: converged {f.converged}, acceptable "
                  f"{f.acceptable}, n {f.n_points}, phi_J {f.value('phi_J'):.5f}, beta "
                  f"{f.value('beta'):.3f}; inside the quoted interval: {inside}")  # fmt: skip


if __name__ == "__main__":
    main()
