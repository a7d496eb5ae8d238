"""Stock deck against the plugin for the dissipation variants CDt and RD (issue 18), side by side.

Each path runs in-process (runner.engine, 1 rank) from its own relaxed random start at N = 4096,
phi = 0.84, rate 1e-4, no sampled outputs; after a warm-up the same `run STEPS` is timed, the paths
interleaved, REPEATS times, and the median wall time per atom-step is printed with the ratio
stock / plugin (above 1: the plugin is faster). The paths:

- CDt stock       : pair_harmonic_cdt.lmp (hybrid/overlay harmonic/cut + granular, fix nve);
- CDt plugin      : pair_plugin_cdt.lmp (pair_style bagnold ... dissipation cdt, fix bagnold/nve);
- RD stock        : pair_harmonic_rd.lmp + reservoir.lmp (harmonic/cut, fix addforce, fix nve);
- RD plugin+addforce: pair_plugin_rd.lmp (bagnold with k_d = 0) + the stock reservoir.lmp;
- RD plugin       : pair_plugin_rd.lmp + pair_plugin_reservoir.lmp (fix bagnold/reservoir).

Wall time on a shared machine: a loaded core shows as a slower row (run it twice, compare).

    python benchmarks/variants.py                  # N = 4096, 3000 steps, 3 repeats
    python benchmarks/variants.py --steps 1000 --repeats 1
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from bagnoldwf.engine import plugin, runner
from bagnoldwf.model import Params

PATHS = {
    "CDt stock": ("CDt", "harmonic", False),
    "CDt plugin": ("CDt", "plugin", False),
    "RD stock": ("RD", "harmonic", False),
    "RD plugin+addforce": ("RD", "plugin", False),
    "RD plugin": ("RD", "plugin", True),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--N", type=int, default=4096)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--rate", type=float, default=1e-4)
    a = ap.parse_args()
    plugin.library_path()  # build first: never time the build
    times: dict[str, list[float]] = {k: [] for k in PATHS}
    with tempfile.TemporaryDirectory() as td:
        engines = {}
        for name, (dis, pair, fix) in PATHS.items():
            p = Params(N=a.N, phi=0.84, rate=a.rate, strain=1.0, seed=1, dissipation=dis)
            wd = Path(td) / name.replace(" ", "_").replace("+", "_")
            wd.mkdir()
            cm = runner.engine(p, None, wd, ("-log", "none", "-screen", "none"), pair, ())
            lmp = cm.__enter__()
            if fix:
                lmp.command("unfix reservoir")
                lmp.command(f"fix reservoir all bagnold/reservoir {p.k_d!r} {p.rate!r}")
            lmp.command("run 200")  # warm-up: neighbour lists, caches
            engines[name] = (cm, lmp)
        for _ in range(a.repeats):
            for name, (_, lmp) in engines.items():
                t = time.perf_counter()
                lmp.command(f"run {a.steps}")
                times[name].append(time.perf_counter() - t)
        for cm, _ in engines.values():
            cm.__exit__(None, None, None)
    ns = {k: 1e9 * statistics.median(v) / (a.N * a.steps) for k, v in times.items()}
    print(
        f"N = {a.N}, {a.steps} steps x {a.repeats}, rate {a.rate:g}, 1 rank (wall, shared machine)"
    )
    for k, v in ns.items():
        print(f"  {k:20s} {v:7.1f} ns/atom-step")
    print(f"  CDt: stock / plugin = {ns['CDt stock'] / ns['CDt plugin']:.2f}")
    print(
        f"  RD : stock / plugin = {ns['RD stock'] / ns['RD plugin']:.2f}"
        f"  (stock / plugin+addforce = {ns['RD stock'] / ns['RD plugin+addforce']:.2f})"
    )


if __name__ == "__main__":
    main()
