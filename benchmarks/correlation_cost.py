"""Cost of the in-run velocity correlations (issue 42): the same run with and without them.

Both runs start from one steady state (a short run first), have the same parameters and the
discarded fraction 0 (every correlation sample of the run counts: the worst case), and alternate,
REPEATS times each, in one invocation; prints the execution wall times (the LAMMPS part, from
the Result's meta) and the whole runs' (with the reduction, the bootstrap of xi), their medians,
the ratio of the medians with the spread of the pairwise ratios, the cost of one sample in
isolation, and the CPU. A loaded machine shows in the spread: report it with the numbers.

    python benchmarks/correlation_cost.py [--N 4096] [--rate 1e-4] [--strain 0.05] [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import numpy as np

from bagnoldwf import correlation
from bagnoldwf.engine import runner
from bagnoldwf.model import Params


def cpu_name() -> str:
    try:
        for ln in open("/proc/cpuinfo"):
            if ln.startswith("model name"):
                return ln.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def sample_ms(p: Params, start, repeats: int = 20) -> float:
    """One correlation sample on the start state's disks (ms), in isolation."""
    nb = correlation.grid(start.Lx, start.Ly)
    box = (start.Lx, start.Ly, start.xy, 0.0, 0.0)
    correlation.sample(start.pos, start.vel, box, p.rate, nb)
    t0 = time.perf_counter()
    for _ in range(repeats):
        correlation.sample(start.pos, start.vel, box, p.rate, nb)
    return (time.perf_counter() - t0) / repeats * 1e3


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--N", type=int, default=4096)
    ap.add_argument("--phi", type=float, default=0.84)
    ap.add_argument("--rate", type=float, default=1e-4)
    ap.add_argument("--strain", type=float, default=0.05)
    ap.add_argument("--pair", default="auto")
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    warm = Params(N=a.N, phi=a.phi, rate=a.rate, strain=0.01, sample_strain=2e-4, seed=1)
    start = runner.run(warm, pair=a.pair, correlation="off").final
    p = Params(N=a.N, phi=a.phi, rate=a.rate, strain=a.strain, seed=1, discard=0.0)
    every = correlation.every_steps(p.sample_every)
    print(f"CPU: {cpu_name()} ({os.cpu_count()} cores), load average "
          f"{os.getloadavg()[0]:.2f} at the start")  # fmt: skip
    print(f"N = {a.N}, phi = {a.phi}, rate = {a.rate:g}, {p.nsteps} steps, a correlation "
          f"sample every {every} steps ({p.nsteps // every} samples), pair {a.pair}")  # fmt: skip
    ex = {"off": [], "on": []}
    tot = {"off": [], "on": []}
    for _ in range(a.repeats):
        for mode in ("off", "on"):  # interleaved: a change of load hits both alike
            t0 = time.perf_counter()
            r = runner.run(p, start, pair=a.pair, correlation=mode)
            tot[mode].append(time.perf_counter() - t0)
            ex[mode].append(r.meta["wall_seconds"])
        print(f"  off {ex['off'][-1]:7.2f} s   on {ex['on'][-1]:7.2f} s   "
              f"(whole runs {tot['off'][-1]:.2f}, {tot['on'][-1]:.2f} s)", flush=True)  # fmt: skip
    pair_ratios = np.array(ex["on"]) / np.array(ex["off"])
    med = {k: statistics.median(v) for k, v in ex.items()}
    step_ms = med["off"] / p.nsteps * 1e3
    one = sample_ms(p, start)
    print(f"median execution: off {med['off']:.2f} s ({step_ms:.3f} ms/step), on {med['on']:.2f} s")
    print(f"ratio on/off of the medians: {med['on'] / med['off']:.4f}; pairwise ratios "
          f"{', '.join(f'{x:.4f}' for x in pair_ratios)} (min {pair_ratios.min():.4f}, "
          f"max {pair_ratios.max():.4f})")  # fmt: skip
    print(f"whole runs, medians: off {statistics.median(tot['off']):.2f} s, "
          f"on {statistics.median(tot['on']):.2f} s")  # fmt: skip
    print(f"one sample alone: {one:.2f} ms = {one / step_ms:.2f} steps; at one per {every} steps "
          f"the expected cost is {one / (every * step_ms):.2%} of the step")  # fmt: skip


if __name__ == "__main__":
    main()
