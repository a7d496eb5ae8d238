"""Throughput of the exact model with elastic stress: plain `lmp` peer, `bagnoldwf run` stock, plugin.

One invocation runs, side by side, at N = 1024, 4096, 16384 (phi = 0.84, rate = 1e-3, the default
sampling of the elastic stress every sample_strain = 1e-3):

- peer   : a minimal hand-written stock deck (hybrid/overlay harmonic/cut + damping-only granular,
           elastic pressure sampled) under the plain `lmp` executable;
- stock  : `bagnoldwf run` with the stock formulation (BAGNOLDWF_NO_PLUGIN=1);
- plugin : `bagnoldwf run` with the compiled pair style bagnold;

each on 1 and 2 MPI ranks (mpich wheel's mpiexec). On 2 ranks `bagnoldwf run` has no MPI launcher
of its own: its rendered deck (deck.render, the same text `bagnoldwf run` executes) is run by
`mpiexec -n 2 lmp -in deck.lmp`. Every run starts from the same sheared state per N (prepared
first, not timed) and runs the same steps. Timings: `wall` is the whole process (start-up, setup,
writing results), `loop` LAMMPS' own "Loop time" of the shear runs (for `bagnoldwf run` on one
rank: the runner's wall time around the deck). `cpu/wall` near the rank count means the cores
were ours; well below it, another process shared them and the row is contaminated.

    python benchmarks/throughput.py                 # the table (about 6-8 minutes on 2 cores)
    python benchmarks/throughput.py --quick         # fewer steps, a smoke test
    python benchmarks/throughput.py --neighbor      # neighbour settings at N=4096 (plugin)
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import bagnoldwf  # noqa: F401  (makes libmpi loadable)
from bagnoldwf import deck, plugin, runner, store
from bagnoldwf._mpiload import env_for_mpiexec
from bagnoldwf.config import write_data
from bagnoldwf.model import Params

BIN = Path(sys.executable).parent
PHI, RATE = 0.84, 1e-3
#: steps per run: about 1e8 atom-steps at small N, fewer at large N (the default stays < 10 min)
STEPS = {1024: 60000, 4096: 20000, 16384: 5000}
_LOOP = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps")

PEER = """# minimal stock deck: exact model, elastic stress sampled every {every} steps
units lj
dimension 2
atom_style sphere
boundary p p p
comm_modify vel yes
neighbor {skin} bin
neigh_modify delay 0 every 1 check yes
timestep {dt}
read_data {data}
set type 1 mass 1.0
set type 2 mass {m_big}
pair_style hybrid/overlay harmonic/cut granular
pair_coeff 1 1 harmonic/cut {k11} {d11}
pair_coeff 1 2 harmonic/cut {k12} {d12}
pair_coeff 2 2 harmonic/cut {k22} {d22}
pair_coeff * * granular hooke 0.0 {kd} tangential linear_nohistory 0.0 0.0 damping velocity
compute pel all pressure NULL pair/hybrid harmonic/cut
fix integrate all nve
fix shear all deform 1 xy erate {rate} remap v flip yes
fix sample all print {every} "$(step) $(c_pel[1]:%.17g) $(c_pel[2]:%.17g) $(c_pel[4]:%.17g)" file samples.txt screen no
thermo 1000
run {steps}
"""


def peer_deck(p: Params, data: str, steps: int) -> str:
    t = p.pair_table()
    kv = {f"k{i}{j}": repr(0.5 * t[(i, j)]["k"]) for i, j in t}
    dv = {f"d{i}{j}": repr(t[(i, j)]["d"]) for i, j in t}
    return PEER.format(
        every=p.sample_every,
        skin=p.skin,
        dt=p.dt,
        data=data,
        m_big=repr(p.m_big),
        kd=repr(p.k_d),
        rate=p.rate,
        steps=steps,
        **kv,
        **dv,
    )


def timed(cmd: list, cwd: Path, env: dict | None = None) -> tuple[float, float, str]:
    """(wall s, cpu s of the children, stdout+stderr) of a command; raises on failure."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    r = subprocess.run(
        [str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True, check=False
    )
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if r.returncode != 0:
        raise RuntimeError(f"{cmd[0]} failed: {(r.stderr or r.stdout)[-2000:]}")
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return wall, cpu, r.stdout + r.stderr


def loop_time(log: Path) -> float:
    return sum(float(m.group(1)) for m in _LOOP.finditer(log.read_text(errors="replace")))


def prepare(N: int, wd: Path) -> tuple[Path, Path]:
    """A sheared state at (N, PHI, RATE): run file and data file (not timed)."""
    p = Params(N=N, phi=PHI, rate=RATE, strain=0.1, seed=1)
    res = runner.run(p, out=wd / f"prep{N}", pair="auto")
    data = wd / f"start{N}.data"
    data.write_text(write_data(res.final))
    return res.path, data


def bench_one(kind: str, ranks: int, N: int, steps: int, h5: Path, data: Path, wd: Path):
    """(wall s, loop s, cpu/wall) of one run."""
    p = Params(N=N, phi=PHI, rate=RATE, strain=steps * RATE * 0.1, seed=1)
    run_dir = Path(tempfile.mkdtemp(prefix=f"{kind}{ranks}-{N}-", dir=wd))
    mpi = [BIN / "mpiexec", "-n", str(ranks)] if ranks > 1 else []
    env = dict(env_for_mpiexec(), OMP_NUM_THREADS="1")  # without our single-process UCX setting
    if kind == "stock":
        env["BAGNOLDWF_NO_PLUGIN"] = "1"
    if kind == "peer":
        (run_dir / "in.lmp").write_text(peer_deck(p, str(data), steps))
        cmd = [*mpi, BIN / "lmp", "-in", "in.lmp", "-log", "log.lammps", "-screen", "none"]
        wall, cpu, _ = timed(cmd, run_dir, env)
        return wall, loop_time(run_dir / "log.lammps"), cpu / wall
    if ranks == 1:
        opts = ["--N", N, "--phi", PHI, "--rate", RATE, "--strain", p.strain, "--seed", 1]
        cmd = [BIN / "bagnoldwf", "run", *opts, "--from", h5, "--out", run_dir, "--json"]
        wall, cpu, _ = timed(cmd, run_dir, env)
        meta = store.read_attrs(run_dir / f"{p.name}.h5")
        return wall, float(meta["wall_seconds"]), cpu / wall
    pair, extra = ("harmonic", {}) if kind == "stock" else plugin.deck_options("plugin")
    cfg = store.read_final(h5)
    start = deck.DataStart(str(data), cfg.Lx, cfg.Ly, cfg.xy, cfg.strain)
    d = deck.render(p, start, pair=pair, extra_vars=extra)
    (run_dir / "deck.lmp").write_text(d.text)
    cmd = [*mpi, BIN / "lmp", "-in", "deck.lmp", "-log", "log.lammps", "-screen", "none"]
    wall, cpu, _ = timed(cmd, run_dir, env)
    return wall, loop_time(run_dir / "log.lammps"), cpu / wall


def main_table(a) -> None:
    sizes = a.N or list(STEPS)
    kinds = ["peer", "stock", "plugin"] if plugin.available() else ["peer", "stock"]
    if "plugin" not in kinds:
        print("note: the plugin is unavailable here; its rows are left out")
    rows: dict[tuple[str, int, int], tuple[float, float, float]] = {}
    with tempfile.TemporaryDirectory(prefix="bagnoldwf-throughput-") as tmp:
        wd = Path(tmp)
        for N in sizes:
            steps = max(500, int(STEPS.get(N, 4e7 / N) * a.scale))
            steps -= steps % 10
            h5, data = prepare(N, wd)
            for _rep in range(a.repeats):  # interleaved: a drift of the machine hits all alike
                for ranks in (1, 2):
                    for kind in kinds:
                        r = bench_one(kind, ranks, N, steps, h5, data, wd)
                        rows.setdefault((kind, ranks, N), []).append((steps, *r))
                        print(
                            f"  done {kind:6s} ranks={ranks} N={N:6d}: {r[0]:.1f} s",
                            file=sys.stderr,
                        )

    def med(key, k):
        return statistics.median(x[k] for x in rows[key])

    print(f"phi={PHI} rate={RATE}, elastic stress sampled every 10 steps; M = 1e6 atom-steps/s")
    print(f"load average now: {open('/proc/loadavg').read().split()[:3]} on {os.cpu_count()} cores")
    hdr = f"{'path':7s} {'ranks':>5s} {'N':>6s} {'steps':>6s} {'wall M':>8s} {'loop M':>8s} {'M/core':>7s} {'cpu/wall':>8s}"
    print(hdr)
    bad = []
    for kind in kinds:
        for ranks in (1, 2):
            for N in sizes:
                key = (kind, ranks, N)
                steps = rows[key][0][0]
                wall, loop, util = med(key, 1), med(key, 2), med(key, 3)
                flag = " *" if util < 0.85 * ranks else ""
                if flag:
                    bad.append(key)
                print(
                    f"{kind:7s} {ranks:5d} {N:6d} {steps:6d} {N * steps / wall / 1e6:8.2f} "
                    f"{N * steps / loop / 1e6:8.2f} {N * steps / loop / ranks / 1e6:7.2f} {util:8.2f}{flag}"
                )
    print("\nratios (of loop times; overhead of wall times)")
    print(
        f"{'N':>6s} {'plugin/stock 1r':>16s} {'plugin/peer 1r':>15s} {'2r/1r peer':>11s} "
        f"{'2r/1r stock':>12s} {'2r/1r plugin':>13s} {'stock wall/peer wall 1r':>24s}"
    )
    for N in sizes:

        def sp(kind, ranks, N=N):
            return 1.0 / med((kind, ranks, N), 2)

        cells = [
            f"{sp('plugin', 1) / sp('stock', 1):16.2f}" if "plugin" in kinds else f"{'-':>16s}",
            f"{sp('plugin', 1) / sp('peer', 1):15.2f}" if "plugin" in kinds else f"{'-':>15s}",
            f"{sp('peer', 2) / sp('peer', 1):11.2f}",
            f"{sp('stock', 2) / sp('stock', 1):12.2f}",
            f"{sp('plugin', 2) / sp('plugin', 1):13.2f}" if "plugin" in kinds else f"{'-':>13s}",
            f"{med(('stock', 1, N), 1) / med(('peer', 1, N), 1):24.3f}",
        ]
        print(f"{N:6d} " + " ".join(cells))
    if bad:
        print(
            "\n* cpu/wall below 0.85 x ranks: another process shared the cores during these rows; "
            "their timings are contaminated (rerun on an idle machine)"
        )


# --- neighbour settings ------------------------------------------------------------------------

NEIGHBOR_VARIANTS = {
    # name: (skin, extra commands after the setup)
    "skin 0.1": (0.1, ""),
    "skin 0.2": (0.2, ""),
    "skin 0.3 (default)": (0.3, ""),
    "skin 0.4": (0.4, ""),
    "skin 0.3, every 2 check yes": (0.3, "neigh_modify delay 0 every 2 check yes"),
    "skin 0.3, binsize 0.85 (cutneigh/2)": (0.3, "neigh_modify binsize 0.85"),
    "skin 0.3, binsize 1.7 (cutneigh)": (0.3, "neigh_modify binsize 1.7"),
    "skin 0.3, binsize 0.57 (cutneigh/3)": (0.3, "neigh_modify binsize 0.5666"),
    "skin 0.3, sort off": (0.3, "atom_modify sort 0 0.0"),
    "skin 0.3, sort every 100": (0.3, "atom_modify sort 100 0.0"),
    "skin 0.3, sort every 10000": (0.3, "atom_modify sort 10000 0.0"),
    "skin 0.3, sort 1000 binsize 1.7": (0.3, "atom_modify sort 1000 1.7"),
    "skin 0.5": (0.5, ""),
    "skin 0.7": (0.7, ""),
    "skin 1.0": (1.0, ""),
    "skin 0.5, binsize 1.9 (cutneigh)": (0.5, "neigh_modify binsize 1.9"),
    "skin 0.7, binsize 2.1 (cutneigh)": (0.7, "neigh_modify binsize 2.1"),
    "skin 0.5, sort every 100": (0.5, "atom_modify sort 100 0.0"),
    # not a neighbour setting: the sample block's compute contact/atom builds its own list at
    # every sample; the plugin counts contacts in its pass (c_uel[7])
    "skin 0.3, ncontact from the pair": (0.3, "variable ncontact equal c_uel[7]"),
    "skin 0.5, ncontact from the pair": (0.5, "variable ncontact equal c_uel[7]"),
}


def neighbor_child(a) -> None:
    from lammps import lammps

    skin, extra = list(NEIGHBOR_VARIANTS.values())[a.one]
    cfg = store.read_final(a.h5)
    p = Params(N=cfg.N, phi=PHI, rate=RATE, strain=a.steps * RATE * 0.1, seed=1, skin=skin)
    with tempfile.TemporaryDirectory() as wd:
        pair, vars_ = plugin.deck_options("plugin") if a.pair == "plugin" else ("harmonic", {})
        (Path(wd) / "start.data").write_text(write_data(cfg))
        start = deck.DataStart(f"{wd}/start.data", cfg.Lx, cfg.Ly, cfg.xy, cfg.strain)
        d = deck.render(
            p,
            start,
            samples_file=f"{wd}/s.txt",
            final_data=f"{wd}/f.data",
            pair=pair,
            extra_vars=vars_,
        )
        lmp = lammps(cmdargs=["-log", f"{wd}/log.lammps", "-screen", "none", "-nocite"])
        lmp.commands_string(d.setup + "\n" + extra)
        t0 = time.perf_counter()
        lmp.commands_string(d.runs)
        dt = time.perf_counter() - t0
        text = Path(f"{wd}/log.lammps").read_text()
        builds = sum(int(m) for m in re.findall(r"Neighbor list builds = (\d+)", text))
        pct = re.findall(r"^Neigh\s*\|.*\|\s*([0-9.]+)\s*$", text, re.M)
        lmp.close()
    print(dt, builds, pct[-1] if pct else "nan", flush=True)


def main_neighbor(a) -> None:
    N = 4096
    with tempfile.TemporaryDirectory(prefix="bagnoldwf-neigh-") as tmp:
        h5, _data = prepare(N, Path(tmp))
        res = {k: [] for k in NEIGHBOR_VARIANTS}
        for _ in range(a.repeats):
            for k, name in enumerate(NEIGHBOR_VARIANTS):
                cmd = [sys.executable, __file__, "--one", str(k), "--h5", str(h5)]
                cmd += ["--steps", str(a.steps), "--pair", a.pair]
                out = subprocess.run(cmd, capture_output=True, text=True, env=env_for_mpiexec())
                try:
                    t, builds, pct = out.stdout.split()[:3]
                    res[name].append((float(t), int(builds), float(pct)))
                except ValueError:
                    print(f"{name}: failed: {out.stderr.strip().splitlines()[-1:]}")
    print(
        f"neighbour settings, N={N} phi={PHI} rate={RATE}, {a.pair} path, {a.steps} steps, 1 rank"
    )
    print(f"{'variant':38s} {'M atom-steps/s':>15s} {'builds':>7s} {'neigh %':>8s}")
    for name, v in res.items():
        if not v:
            continue
        t = statistics.median(x[0] for x in v)
        print(
            f"{name:38s} {N * a.steps / t / 1e6:15.2f} {v[0][1]:7d} {statistics.median(x[2] for x in v):8.1f}"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--N", type=int, action="append", help="system size (repeatable)")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--scale", type=float, default=1.0, help="multiply the step counts")
    ap.add_argument("--quick", action="store_true", help="a tenth of the steps")
    ap.add_argument("--neighbor", action="store_true", help="the neighbour-settings table")
    ap.add_argument("--steps", type=int, default=10000, help="--neighbor: steps per variant")
    ap.add_argument("--pair", default="plugin", choices=["plugin", "harmonic"])
    ap.add_argument("--one", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--h5", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.quick:
        a.scale *= 0.1
    if a.one is not None:
        neighbor_child(a)
    elif a.neighbor:
        main_neighbor(a)
    else:
        main_table(a)


if __name__ == "__main__":
    main()
