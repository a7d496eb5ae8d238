"""Which LAMMPS formulation of the model is fastest, and which of them give Eq. (8) exactly.

Side by side, in one process, at one state point (default N=4096, phi=0.84, rate=1e-3): each
variant starts from the same relaxed random configuration, runs STEPS steps of shear with the
default sampling, and is timed over the running steps only. Prints atom-steps/s and the ratio to
the default formulation, and whether the variant's stress is the elastic part (Eq. 8) exactly.

    python benchmarks/formulations.py [--N 4096] [--steps 3000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

import bagnoldwf  # noqa: F401  (makes libmpi loadable)
from bagnoldwf import deck
from bagnoldwf.model import Params

GRAN = "tangential linear_nohistory 0.0 0.0 damping velocity"


def pair_blocks(p: Params) -> dict[str, tuple[str, bool]]:
    t = p.pair_table()
    k = {ij: t[ij]["k"] for ij in t}
    d = {ij: t[ij]["d"] for ij in t}
    kd = p.k_d
    pairs = [(1, 1), (1, 2), (2, 2)]
    hyb = "\n".join(
        f"pair_coeff {i} {j} harmonic/cut {0.5 * k[(i, j)]!r} {d[(i, j)]!r}" for i, j in pairs
    )
    out = {
        "harmonic/cut + granular damping (default)": (
            f"pair_style hybrid/overlay harmonic/cut granular\n{hyb}\n"
            f"pair_coeff * * granular hooke 0.0 {kd!r} {GRAN}\n"
            "compute pel all pressure NULL pair/hybrid harmonic/cut\ncompute uel all pair harmonic/cut\n",
            True,
        ),
        "granular alone (virial mixes in damping)": (
            "pair_style granular\n"
            + "\n".join(f"pair_coeff {i} {j} hooke {k[(i, j)]!r} {kd!r} {GRAN}" for i, j in pairs)
            + "\ncompute pel all pressure NULL virial\nvariable uelv equal 0.0\ncompute uel all pair granular\n",
            False,
        ),
        "granular elastic + granular damping": (
            "pair_style hybrid/overlay granular granular\n"
            + "\n".join(
                f"pair_coeff {i} {j} granular 1 hooke {k[(i, j)]!r} 0.0 {GRAN}" for i, j in pairs
            )
            + f"\npair_coeff * * granular 2 hooke 0.0 {kd!r} {GRAN}\n"
            "compute pel all pressure NULL pair/hybrid granular 1\ncompute uel all pair granular 1\n",
            True,
        ),
        "harmonic/cut + dpd/ext/tstat (T=0, s=0)": (
            f"pair_style hybrid/overlay harmonic/cut dpd/ext/tstat 0.0 0.0 1.4 12345\n{hyb}\n"
            + "\n".join(
                f"pair_coeff {i} {j} dpd/ext/tstat {kd!r} 0.0 0.0 0.0 {d[(i, j)]!r}"
                for i, j in pairs
            )
            + "\ncompute pel all pressure NULL pair/hybrid harmonic/cut\ncompute uel all pair harmonic/cut\n",
            True,
        ),
    }
    return out


def variant_setup(p: Params, wd: str, block: str) -> str:
    d = deck.render(p, files=deck.Files(samples=f"{wd}/samples.txt", final=f"{wd}/final.data"))
    s = d.setup
    a = s.index("pair_style      hybrid/overlay")
    b = s.index("compute         uel all pair harmonic/cut") + len(
        "compute         uel all pair harmonic/cut\n"
    )
    return s[:a] + block + s[b:]


def time_variant(p: Params, block: str, steps: int) -> float:
    from lammps import lammps

    with tempfile.TemporaryDirectory() as wd:
        lmp = lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
        try:
            lmp.commands_string(variant_setup(p, wd, block))
            lmp.command("run 100")  # warm up: neighbour lists, sorting
            t0 = time.perf_counter()
            lmp.command(f"run {steps}")
            return time.perf_counter() - t0
        finally:
            pass  # the child exits without closing (see main)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--N", type=int, default=4096)
    ap.add_argument("--phi", type=float, default=0.84)
    ap.add_argument("--rate", type=float, default=1e-3)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--one", type=int, help=argparse.SUPPRESS)
    a = ap.parse_args()
    p = Params(N=a.N, phi=a.phi, rate=a.rate, strain=10.0)
    blocks = pair_blocks(p)
    if a.one is not None:  # child: one variant in a fresh process (a LAMMPS abort stays here)
        print(time_variant(p, list(blocks.values())[a.one][0], a.steps), flush=True)
        os._exit(0)  # skip LAMMPS teardown: some granular hybrids abort in their destructor
    times = {name: [] for name in blocks}
    for _ in range(a.repeats):  # interleaved, so drifts of the machine hit all variants alike
        for k, name in enumerate(blocks):
            cmd = [
                sys.executable,
                __file__,
                "--one",
                str(k),
                "--N",
                str(a.N),
                "--phi",
                str(a.phi),
                "--rate",
                str(a.rate),
                "--steps",
                str(a.steps),
            ]
            r = subprocess.run(cmd, capture_output=True, text=True)
            try:
                times[name].append(float(r.stdout.split()[0]))
            except (IndexError, ValueError):
                print(f"{name}: failed: {(r.stderr or r.stdout).strip().splitlines()[-1:]}")
                times[name].append(float("nan"))
    base = statistics.median(times[next(iter(blocks))])
    print(
        f"N={a.N} phi={a.phi} rate={a.rate}: {a.steps} steps x {a.repeats}, sampling every {p.sample_every} steps"
    )
    print(f"{'formulation':46s} {'M atom-steps/s':>15s} {'speed vs default':>17s}  Eq. (8) exact")
    for name, (_block, exact) in blocks.items():
        t = statistics.median(times[name])
        print(
            f"{name:46s} {a.N * a.steps / t / 1e6:15.2f} {base / t:17.3f}  {'yes' if exact else 'no'}"
        )


if __name__ == "__main__":
    main()
