"""Kept against scaled start velocities (issue 19): the broad grid's chains at phi <= 0.84 as first
run (each rate took over the end state of the next larger rate with its velocities unchanged,
table_kept_velocities.csv) against their rerun with the velocities scaled by the rate ratio
(bagnoldwf e62c930, rerun.toml; those runs are the shipped store's). Prints B_p = p/rate^2 of both
and z = difference over the combined error. Run from the repository root."""

import numpy as np
import pandas as pd

kept = pd.read_csv("data/vot2016-n1024/table_kept_velocities.csv")
scaled = pd.read_csv("data/vot2016-n1024/table.csv")
m = kept.merge(scaled, on=["phi", "rate"], suffixes=("_kept", "_scaled"))
rates = sorted(m.rate.unique(), reverse=True)
print("| phi | " + " | ".join(f"B_p at {r:g}: kept → scaled (z)" for r in rates) + " |")
print("|---|" + "---|" * len(rates))
for phi, g in m.groupby("phi"):
    cells = []
    for r in rates:
        row = g[np.isclose(g.rate, r)].iloc[0]
        z = (row.p_scaled - row.p_kept) / np.hypot(row.p_err_scaled, row.p_err_kept)
        k, s, e = row.p_kept / r**2, row.p_scaled / r**2, row.p_err_scaled / r**2
        cells.append(f"{k:.3g} → {s:.3g} ± {e:.2g} ({z:+.1f})")
    print(f"| {phi:.3f} | " + " | ".join(cells) + " |")
zs = (m.sigma_scaled - m.sigma_kept) / np.hypot(m.sigma_err_scaled, m.sigma_err_kept)
zp = (m.p_scaled - m.p_kept) / np.hypot(m.p_err_scaled, m.p_err_kept)
for lo, hi in ((0.0, 0.8005), (0.8005, 0.8405)):
    sel = (m.phi > lo) & (m.phi < hi)
    print(
        f"phi in ({lo}, {hi}): {int(sel.sum())} points, |z_p| > 2 at {int((zp[sel].abs() > 2).sum())}, "
        f"|z_sigma| > 2 at {int((zs[sel].abs() > 2).sum())}"
    )
