"""`sweep --pretend` against what the sweep then really takes (issue 7, item 3).

    .venv/bin/python benchmarks/sweep_estimate.py [--N 1024] [--calibrate] [--workers 1]

Uses the stored cost model (`bagnoldwf costmodel`; with --calibrate it measures one first, at
N = 256, 1024, 4096, into a temporary file). Then, for a small sweep (N disks, phi 0.83 and 0.85,
rates 2e-3 and 1e-3, strains 2 and 1: a random start and a continuation per chain), prints the
estimate of `bagnoldwf sweep PLAN --pretend`, runs `bagnoldwf sweep PLAN` as a fresh process and
prints its wall time and the ratio. Wall clock: on a shared machine another process inflates it
(the cpu/wall column of benchmarks/throughput.py tells); rerun on an idle one.
"""

from __future__ import annotations

import argparse
import io
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bagnoldwf.campaign import (
    costmodel,  # noqa: E402
    pretend,
)
from bagnoldwf.campaign import plan as P  # noqa: E402
from bagnoldwf.studies import calibration

PLAN = """[campaign]
out = "{out}"
N = {N}
seeds = [1]
[grid]
phi = [0.83, 0.85]
rates = [2e-3, 1e-3]
[strain]
"2e-3" = 2.0
"1e-3" = 1.0
"""


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--N", type=int, default=1024)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--calibrate", action="store_true", help="measure a fresh cost model first")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="sweep-estimate-") as tmp:
        if a.calibrate:
            os.environ["BAGNOLDWF_COSTMODEL"] = str(Path(tmp) / "costmodel.json")
            calibration.measure(pairs=("auto",))
        m = costmodel.load()
        if m is None:
            print("no stored cost model: run `bagnoldwf costmodel` or pass --calibrate")
            return 1
        plan = Path(tmp) / "plan.toml"
        plan.write_text(PLAN.format(out=Path(tmp) / "store", N=a.N))
        buf = io.StringIO()
        est = pretend.pretend(P.load(plan), workers=a.workers, stream=buf)
        print(buf.getvalue().rstrip())
        t0 = time.perf_counter()
        cmd = [sys.executable, "-m", "bagnoldwf.cli", "sweep", str(plan), "--no-progress"]
        cmd += ["--workers", str(a.workers)]
        subprocess.run(cmd, check=True, capture_output=True)
        wall = time.perf_counter() - t0
        print(
            f"N={a.N}, {a.workers} worker(s): estimated {est:.2f} s, measured {wall:.2f} s wall, "
            f"estimate/measured = {est / wall:.3f} ({'within' if abs(est / wall - 1) <= 0.25 else 'outside'} 25 %)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
