"""Overhead of `bagnoldwf run` over the same deck under the plain `lmp` executable.

Both run the identical deck (from `bagnoldwf deck`), alternating, REPEATS times each, in one
invocation; prints the wall times, atom-steps per second and the ratio of the medians.

    python benchmarks/overhead.py [--N 1024] [--strain 1.0] [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--N", type=int, default=1024)
    ap.add_argument("--phi", type=float, default=0.84)
    ap.add_argument("--rate", type=float, default=1e-4)
    ap.add_argument("--strain", type=float, default=1.0)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    opts = [
        "--N",
        str(a.N),
        "--phi",
        str(a.phi),
        "--rate",
        str(a.rate),
        "--strain",
        str(a.strain),
        "--seed",
        "1",
    ]
    bindir = Path(sys.executable).parent
    steps = round(a.strain / (a.rate * 0.1))
    t_api, t_lmp = [], []
    with tempfile.TemporaryDirectory() as wd:
        deck = subprocess.run(
            [bindir / "bagnoldwf", "deck", *opts], capture_output=True, text=True, check=True
        ).stdout
        Path(wd, "deck.lmp").write_text(deck)
        for _ in range(a.repeats):
            t0 = time.perf_counter()
            subprocess.run(
                [bindir / "lmp", "-in", "deck.lmp", "-log", "none", "-screen", "none"],
                cwd=wd,
                check=True,
            )
            t_lmp.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            subprocess.run(
                [bindir / "bagnoldwf", "run", *opts, "--out", wd, "--json"],
                check=True,
                capture_output=True,
            )
            t_api.append(time.perf_counter() - t0)
    ml, ma = statistics.median(t_lmp), statistics.median(t_api)
    print(
        f"N={a.N} phi={a.phi} rate={a.rate} strain={a.strain}: {steps} steps, {a.repeats} runs each"
    )
    print(
        f"  plain lmp      : median {ml:7.2f} s  {a.N * steps / ml / 1e6:6.2f} M atom-steps/s  {t_lmp}"
    )
    print(
        f"  bagnoldwf run  : median {ma:7.2f} s  {a.N * steps / ma / 1e6:6.2f} M atom-steps/s  {t_api}"
    )
    print(f"  ratio bagnoldwf/lmp = {ma / ml:.4f}  (overhead {100 * (ma / ml - 1):+.2f} %)")


if __name__ == "__main__":
    main()
