"""The plugin's kernels and integrator options side by side, interleaved in one LAMMPS process.

From one sheared state (N, phi = 0.84, rate, prepared first and not timed) the variants below run
in turn for a few thousand steps each, round after round, on the deck that `bagnoldwf run`
renders; what changes between them is only the contact kernel (`pair_style bagnold ... kernel K`,
the coefficients kept) and the integrator fix. Interleaving at this grain makes a drift of a
shared machine hit every variant alike; the table gives the median and the best round in
M atom-steps/s (wall, 1 core) and their ratios to the first variant, the previous path (pair
bagnold/ref is the scalar kernel: the same loop; fix nve is LAMMPS' own):

    previous path, skin 0.3    the plugin path before issue 14: scalar kernel, fix nve, skin 0.3
    scalar + fix nve           the same at today's skin (neighbor.skin_for)
    blocked + fix bagnold/nve  the blocked kernel (the default before the packed one)
    packed + fix bagnold/nve   the packed kernel, LAMMPS' list trigger (rebuild lammps)
    packed + rebuild affine    the packed kernel, the list rebuilt from the motion relative to
                               the box's affine deformation (fix bagnold/nve)
    + own ghost velocities     today's deck: that, with comm_modify vel no (LAMMPS sends the
                               ghosts' positions, pair bagnold their vx, vy)

all but the last with comm_modify vel yes (LAMMPS sends x, v and omega of the ghosts).

    python benchmarks/kernels.py --N 4096 --rate 1e-4 --rounds 8
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import bagnoldwf  # noqa: F401  (makes libmpi loadable)
from bagnoldwf import deck
from bagnoldwf.engine import plugin
from bagnoldwf.model import Params
from bagnoldwf.options import RunOptions

sys.path.insert(0, str(Path(__file__).resolve().parent))
import throughput  # noqa: E402  (the same prepared state as the throughput table)

VARIANTS = {  # name: (kernel, integrator, skin (None: the deck's), ghost velocities from LAMMPS)
    "previous path, skin 0.3": ("scalar", "nve", throughput.PREVIOUS_SKIN, "yes"),
    "scalar + fix nve": ("scalar", "nve", None, "yes"),
    "blocked + fix bagnold/nve": ("blocked", "bagnold/nve", None, "yes"),
    "packed + fix bagnold/nve": ("packed", "bagnold/nve", None, "yes"),
    "packed + rebuild affine": ("packed", "bagnold/nve rebuild affine", None, "yes"),
    "+ own ghost velocities": ("packed", "bagnold/nve rebuild affine", None, "no"),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--N", type=int, default=4096)
    ap.add_argument("--rate", type=float, default=1e-4)
    ap.add_argument("--rounds", type=int, default=8)
    ap.add_argument("--atom-steps", type=float, default=4e6, help="per variant and round")
    a = ap.parse_args()
    from lammps import lammps

    steps = max(100, int(a.atom_steps / a.N))
    with tempfile.TemporaryDirectory(prefix="bagnoldwf-kernels-") as tmp:
        cfg, data = throughput.prepare(a.N, Path(tmp))
        p = Params(N=a.N, phi=throughput.PHI, rate=a.rate, strain=1.0, seed=1)
        start = deck.DataStart(str(data), cfg.Lx, cfg.Ly, cfg.xy, cfg.strain)
        lib = str(plugin.library_path())
        files = deck.Files(
            samples=str(Path(tmp) / "samples.txt"),
            final=str(Path(tmp) / "final.data"),
            plugin_lib=lib,
        )
        d = deck.render(p, RunOptions(pair="plugin"), start, files)
        lmp = lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
        try:
            lmp.commands_string(d.setup)
            lmp.command("run 200 post no")
            res: dict[str, list[float]] = {k: [] for k in VARIANTS}
            for _ in range(a.rounds):
                for name, (kernel, fix, skin, vel) in VARIANTS.items():
                    lmp.command(f"neighbor {p.skin if skin is None else skin} bin")
                    lmp.command(f"comm_modify vel {vel}")
                    lmp.command(f"pair_style bagnold {p.alpha} {p.k_d} kernel {kernel}")
                    lmp.command("unfix integrate")
                    lmp.command(f"fix integrate all {fix}")
                    lmp.command("unfix shear")  # back after the integrator, as in the deck
                    lmp.command(f"fix shear all deform 1 xy erate {a.rate} remap v flip no")
                    t0 = time.perf_counter()
                    lmp.command(f"run {steps} post no")
                    res[name].append(a.N * steps / (time.perf_counter() - t0) / 1e6)
        finally:
            lmp.close()
    first = next(iter(VARIANTS))
    med0, best0 = statistics.median(res[first]), max(res[first])
    load = open("/proc/loadavg").read().split()[:3]
    print(f"N={a.N} phi={throughput.PHI} rate={a.rate:g} skin={p.skin}: {a.rounds} rounds of")
    print(f"{steps} steps per variant, 1 core; M atom-steps/s; load average at the end {load}")
    print(f"{'variant':26s} {'median':>7s} {'best':>7s} {'median/first':>13s} {'best/first':>11s}")
    for name, xs in res.items():
        med, best = statistics.median(xs), max(xs)
        print(f"{name:26s} {med:7.2f} {best:7.2f} {med / med0:13.2f} {best / best0:11.2f}")


if __name__ == "__main__":
    main()
