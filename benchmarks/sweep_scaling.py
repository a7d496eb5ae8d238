"""Two workers on two cores against one: the same small campaign (4 independent chains), side by
side in one invocation; prints wall times and the speed-up ratio.

    python benchmarks/sweep_scaling.py [--N 1024]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from bagnoldwf.campaign import plan as P
from bagnoldwf.campaign import sweep


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--N", type=int, default=1024)
    a = ap.parse_args()
    times = {}
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as d:
            pl = P.from_dict(
                {
                    "campaign": {"out": str(Path(d) / "store"), "N": a.N, "seeds": [1]},
                    "grid": {"phi": [0.82, 0.83, 0.84, 0.85], "rates": [1e-3, 3e-4]},
                    "strain": {"1e-3": 2.0, "3e-4": 1.0},
                }
            )
            t0 = time.perf_counter()
            recs = sweep.sweep(pl, workers=workers, progress=False)
            times[workers] = time.perf_counter() - t0
            assert all(r["state"] == "done" for r in recs)
    print(f"4 chains x 2 rates, N={a.N}")
    for w, t in times.items():
        print(f"  --workers {w}: {t:7.1f} s wall")
    print(f"  speed-up 2 workers / 1 worker = {times[1] / times[2]:.2f} (ideal 2 on 2 idle cores)")


if __name__ == "__main__":
    main()
