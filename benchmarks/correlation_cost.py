"""Cost of the in-run velocity correlations (issue 42): the same run with and without them.

Both runs start from one steady state (a short run first), have the same parameters and the
discarded fraction 0 (every correlation sample of the run counts: the worst case), and alternate,
REPEATS times each, in one invocation; prints the execution CPU and wall times (the LAMMPS
part, from the Result's meta: the process's CPU time, all its threads) and the whole runs' wall
(with the reduction, the bootstrap of xi), the ratios of the medians with the spread of the
pairwise ratios, the cost of one sample in isolation, and the CPU. On a machine loaded by other
work the CPU time is the steadier measure (the wall time waits for the other processes too); the
spread of the pairwise ratios shows the load: report it with the numbers.

With ``--dense K`` it runs once more with a sample every K steps (correlation.MIN_STEPS = K)
and prints the jackknife errors of C_x of both, bin by bin: what sampling less often costs.

    python benchmarks/correlation_cost.py [--N 4096] [--rate 1e-4] [--strain 0.5] [--repeats 5]
                                          [--dense 100]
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
    ap.add_argument("--strain", type=float, default=0.5)
    ap.add_argument("--pair", default="auto")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--dense", type=int, default=0, help="also a run with a sample every K steps")
    a = ap.parse_args()
    warm = Params(N=a.N, phi=a.phi, rate=a.rate, strain=0.01, sample_strain=2e-4, seed=1)
    start = runner.run(warm, pair=a.pair, correlation="off").final
    p = Params(N=a.N, phi=a.phi, rate=a.rate, strain=a.strain, seed=1, discard=0.0)
    every = correlation.every_steps(p.sample_every)
    print(f"CPU: {cpu_name()} ({os.cpu_count()} cores), load average "
          f"{os.getloadavg()[0]:.2f} at the start")  # fmt: skip
    print(f"N = {a.N}, phi = {a.phi}, rate = {a.rate:g}, {p.nsteps} steps, a correlation "
          f"sample every {every} steps ({p.nsteps // every} samples), pair {a.pair}")  # fmt: skip
    ex: dict = {"off": [], "on": []}
    cpu: dict = {"off": [], "on": []}
    inside: list[float] = []  # the callback's CPU time over the run's, measured in each run
    tot = {"off": [], "on": []}
    for _ in range(a.repeats):
        for mode in ("off", "on"):  # interleaved: a change of load hits both alike
            t0 = time.perf_counter()
            r = runner.run(p, start, pair=a.pair, correlation=mode)
            tot[mode].append(time.perf_counter() - t0)
            ex[mode].append(r.meta["wall_seconds"])
            cpu[mode].append(r.meta["cpu_seconds"])
            if mode == "on":
                inside.append(
                    r.correlation["attrs"]["callback_cpu_seconds"] / r.meta["cpu_seconds"]
                )
            if mode == "on":
                sparse = r
        print(f"  cpu: off {cpu['off'][-1]:7.2f} s  on {cpu['on'][-1]:7.2f} s   wall: off "
              f"{ex['off'][-1]:7.2f} s  on {ex['on'][-1]:7.2f} s   (whole runs "
              f"{tot['off'][-1]:.2f}, {tot['on'][-1]:.2f} s)", flush=True)  # fmt: skip
    for name, t in (("cpu", cpu), ("wall", ex)):
        pair_ratios = np.array(t["on"]) / np.array(t["off"])
        med = {k: statistics.median(v) for k, v in t.items()}
        print(f"{name}: median off {med['off']:.2f} s ({med['off'] / p.nsteps * 1e3:.4f} ms/step), "
              f"on {med['on']:.2f} s; ratio on/off of the medians {med['on'] / med['off']:.4f}; "
              f"pairwise {', '.join(f'{x:.3f}' for x in pair_ratios)} (min "
              f"{pair_ratios.min():.4f}, max {pair_ratios.max():.4f})")  # fmt: skip
    print(f"the callback's own CPU time, measured inside each run: {statistics.median(inside):.2%} "
          f"of the run (min {min(inside):.2%}, max {max(inside):.2%})")  # fmt: skip
    step_ms = statistics.median(cpu["off"]) / p.nsteps * 1e3
    one = sample_ms(p, start)
    print(f"whole runs, medians: off {statistics.median(tot['off']):.2f} s, "
          f"on {statistics.median(tot['on']):.2f} s")  # fmt: skip
    print(f"one sample alone: {one:.2f} ms = {one / step_ms:.2f} steps; at one per {every} steps "
          f"the expected cost is {one / (every * step_ms):.2%} of the step")  # fmt: skip
    if a.dense:
        errors(p, start, a.pair, sparse, a.dense)


def errors(p: Params, start, pair: str, sparse, dense_every: int) -> None:
    """The jackknife errors of C_x with a sample every MIN_STEPS and every ``dense_every`` steps."""
    default = correlation.MIN_STEPS
    correlation.MIN_STEPS = dense_every
    try:
        dense = runner.run(p, start, pair=pair, correlation="on")
    finally:
        correlation.MIN_STEPS = default
    s, d = sparse.correlation, dense.correlation
    ratio = s["x_uy_err"][1:] / d["x_uy_err"][1:]
    print(f"C_x errors: {s['attrs']['n_samples']} samples (one per {s['attrs']['every_steps']} "
          f"steps) against {d['attrs']['n_samples']} (one per {d['attrs']['every_steps']}): "
          f"error ratio median {np.median(ratio):.3f} (quartiles {np.percentile(ratio, 25):.3f}, "
          f"{np.percentile(ratio, 75):.3f}); 1/sqrt of the sample ratio would be "
          f"{(d['attrs']['n_samples'] / s['attrs']['n_samples']) ** 0.5:.3f}")  # fmt: skip
    print(f"xi: {sparse.summary['xi']:.3f} [{sparse.summary['xi_lo']:.3f}, "
          f"{sparse.summary['xi_hi']:.3f}] against {dense.summary['xi']:.3f} "
          f"[{dense.summary['xi_lo']:.3f}, {dense.summary['xi_hi']:.3f}] d_s "
          f"{sparse.summary['xi_reason'] or ''}")  # fmt: skip


if __name__ == "__main__":
    main()
