"""Peak memory of a run against N: the measurement behind bagnoldwf/resources.py.

Runs ``bagnoldwf run`` (a short sheared run from a random start, phi = 0.84) at a few N, pair
styles and rank counts, samples the resident memory of the whole process tree (the Python
process, and under mpiexec every lmp rank) every 20 ms, fits peak = base + per_disk N per
(pair, ranks), and prints the fit beside resources.run_bytes: the estimate must not be below
any measurement (ratio estimate/measured >= 1), or the refusal of a too-large N would be lax.

    python benchmarks/memory.py                 # N = 256 .. 32768, stock and plugin, 1 and 2 ranks
    python benchmarks/memory.py --N 256 4096    # quicker
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from bagnoldwf import resources

BIN = Path(sys.executable).parent / "bagnoldwf"


def _tree_rss(pid: int) -> int:
    """Resident bytes of a process and all its descendants (from /proc)."""
    kids: dict[int, list[int]] = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                ppid = int(Path(f"/proc/{d}/stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            kids.setdefault(ppid, []).append(int(d))
    total, todo = 0, [pid]
    while todo:
        p = todo.pop()
        todo += kids.get(p, [])
        try:
            for line in Path(f"/proc/{p}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    total += int(line.split()[1]) * 1024
        except OSError:
            pass
    return total


def peak(N: int, pair: str, ranks: int) -> tuple[float, float]:
    """(peak tree RSS in bytes, seconds) of one short run."""
    args = [str(BIN), "run", "--N", str(N), "--phi", "0.84", "--rate", "1e-2", "--strain", "0.05"]
    args += ["--sample-strain", "1e-3", "--pair", pair, "--ranks", str(ranks), "--json"]
    t0 = time.monotonic()
    pr = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    top = 0
    while pr.poll() is None:
        top = max(top, _tree_rss(pr.pid))
        time.sleep(0.02)
    if pr.returncode != 0:
        print(f"  run failed at N={N} pair={pair} ranks={ranks}: {pr.stderr.read()[-300:]}")
        return float("nan"), time.monotonic() - t0
    return float(top), time.monotonic() - t0


def python_side(N: int) -> float:
    """Peak bytes per disk of the Python side of a run's end state (write_data, read_data), in a
    fresh process: synthetic N disks, no LAMMPS, so N can be large."""
    code = f"""
import resource, numpy as np
from bagnoldwf.configuration import Config, read_data, write_data
N = {N}; L = (1.5 * N) ** 0.5; rng = np.random.default_rng(1)
cfg = Config(ids=np.arange(1, N + 1), types=np.repeat([1, 2], N // 2),
             diameters=np.repeat([1.0, 1.4], N // 2), masses=np.repeat([1.0, 1.96], N // 2),
             pos=rng.uniform(0, L, (N, 2)), vel=rng.normal(0, 1e-3, (N, 2)),
             Lx=L, Ly=L, xy=0.1, strain=0.5)
r0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
read_data(write_data(cfg), {{1: 1.0, 2: 1.96}})
print((resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - r0) * 1024 / N)
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(r.stdout)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--N", type=int, nargs="+", default=[256, 4096, 16384, 32768])
    ap.add_argument("--pairs", nargs="+", default=["harmonic", "auto"])
    ap.add_argument("--ranks", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--python-N", type=int, nargs="+", default=[100_000, 1_000_000])
    a = ap.parse_args()
    for N in a.python_N:
        print(f"python side (end state written and read) at N={N}: {python_side(N):.0f} B/disk")
    worst = np.inf
    print(f"{'pair':9s} {'ranks':>5s} {'N':>7s} {'peak MB':>9s} {'estimate MB':>12s} {'ratio':>6s}")
    for pair in a.pairs:
        for r in a.ranks:
            ns, ps = [], []
            for N in a.N:
                b, s = peak(N, pair, r)
                if b != b:
                    continue
                est = resources.run_bytes(N, r)
                worst = min(worst, est / b)
                ns.append(N)
                ps.append(b)
                print(
                    f"{pair:9s} {r:5d} {N:7d} {b / 1e6:9.1f} {est / 1e6:12.1f} {est / b:6.2f}"
                    f"   ({s:.0f} s)"
                )
            if len(ns) > 1 and len(ns) == len(a.N):
                slope, base = np.polyfit(ns, ps, 1)
                print(f"  fit: {base / 1e6:.0f} MB + {slope / 1e3:.2f} kB per disk")
    print(f"smallest estimate/measured: {worst:.2f} (must be >= 1)")
    return 0 if worst >= 1 else 1


if __name__ == "__main__":
    sys.exit(main())
