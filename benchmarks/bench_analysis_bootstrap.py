"""Speed of issue 13 in one script, so that a loaded machine slows both sides alike:

1. a corrections fit of p with ``--bootstrap 200`` (rate_max 1e-4, x_max 0.4), through the CLI
   entry point; target < 20 s on 2 cores;
2. the full scan without bootstrap (p and sigma, leading and corrections, 5 rate_max x 4 x_max)
   with this tree's analysis and with the analysis/ folder of a baseline revision (default
   a373234, before issue 13), imported from ``git archive`` under another name, timed in CPU
   seconds of this process (the scan is serial); target: ratio new/baseline <~ 1.

Run: .venv/bin/python benchmarks/bench_analysis_bootstrap.py [BASELINE_REV]
"""

import importlib
import io
import subprocess
import sys
import tarfile
import tempfile
import time
from contextlib import redirect_stdout
from pathlib import Path

from bagnold_analysis.cli import main as cli_main
from bagnold_analysis.scaling.scan import scan
from bagnold_analysis.validation.synthetic import synthetic_table

ROOT = Path(__file__).resolve().parents[1]
RATE_MAX = (1e-4, 3e-5, 1e-5, 3e-6, 1e-6)
X_MAX = (0.15, 0.2, 0.3, 0.4)
BOOT_BUDGET_S = 20.0


def baseline_package(rev: str, where: Path):
    """analysis/ at ``rev`` as the importable package ``baseline_analysis``."""
    blob = subprocess.run(["git", "archive", rev, "analysis"], cwd=ROOT, check=True,
                          capture_output=True).stdout  # fmt: skip
    with tarfile.open(fileobj=io.BytesIO(blob)) as tar:
        tar.extractall(where, filter="data")
    (where / "analysis").rename(where / "baseline_analysis")
    sys.path.insert(0, str(where))
    return importlib.import_module("baseline_analysis.scan")


def timed(fn, clock=time.perf_counter):
    t0 = clock()
    out = fn()
    return clock() - t0, out


def main() -> None:
    rev = sys.argv[1] if len(sys.argv) > 1 else "a373234"
    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / "table.csv"
        table = synthetic_table(seed=1)
        table.to_csv(csv, index=False)
        argv = ["fit", str(csv), "--model", "corrections", "--rate-max", "1e-4", "--x-max",
                "0.4", "--phi-window", "all", "--bootstrap", "200", "--json"]  # fmt: skip
        with redirect_stdout(io.StringIO()) as out:
            dt_boot, rc = timed(lambda: cli_main(argv))
        print(f"corrections fit --bootstrap 200: {dt_boot:.1f} s (budget {BOOT_BUDGET_S:.0f} s), "
              f"exit {rc}, {out.getvalue().count('_lo')} intervals")  # fmt: skip
        old = baseline_package(rev, Path(tmp))
        # the scan runs in this process: its CPU time is what the code costs, whatever the load
        cpu = time.process_time
        dt_old, res_old = timed(lambda: old.scan(table, rate_max=RATE_MAX, x_max=X_MAX), cpu)
        dt_new, res_new = timed(lambda: scan(table, rate_max=RATE_MAX, x_max=X_MAX), cpu)
    conv = (sum(f.converged for f in res_old.fits), sum(f.converged for f in res_new.fits))
    print(
        f"full scan, {len(res_new.fits)} fits: baseline {rev} {dt_old:.1f} s, "
        f"now {dt_new:.1f} s, ratio {dt_new / dt_old:.2f}; converged {conv[0]} -> {conv[1]}"
    )


if __name__ == "__main__":
    main()
