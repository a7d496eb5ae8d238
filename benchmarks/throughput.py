"""Throughput of the exact model with elastic stress: the stock deck, the previous and the tuned plugin.

One invocation runs, side by side and interleaved, at N = 1024, 4096, 16384 and rates 1e-3, 1e-4,
1e-5 (phi = 0.84, the default sampling of the elastic stress every sample_strain = 1e-3):

- stock    : a minimal hand-written stock deck (hybrid/overlay harmonic/cut + damping-only
             granular, fix nve, elastic pressure sampled), skin 0.3;
- previous : the plugin path before issue 14: the deck `bagnoldwf run` renders for the plugin, with
             the first scalar kernel (pair bagnold/ref), LAMMPS' fix nve and skin 0.3
             (plugin.previous_path);
- tuned    : the deck `bagnoldwf run` renders today: pair bagnold (kernel auto: the packed
             kernel, two neighbours at a time), fix bagnold/nve rebuild affine (the list
             rebuilt from the motion relative to the box's affine deformation), the skin of
             neighbor.skin_for(rate, L, dt);

all three under the plain `lmp` executable of the lammps wheel, on 1 MPI rank, and at N = 16384
also on 2 ranks (mpich wheel's mpiexec). Every run of one N starts from the same sheared state
(prepared first at rate 1e-4, not timed) and runs the same steps, about 2e7 atom-steps. The rate
is LAMMPS' own "Loop time" (the time steps, without start-up): M = 1e6 atom-steps/s, per core.
`cpu/wall` near the rank count means the cores were ours; well below it another process shared
them and the row is contaminated (flagged *).

    python benchmarks/throughput.py                 # the table (about 10 minutes on 2 cores)
    python benchmarks/throughput.py --quick         # a tenth of the steps, a smoke test
    python benchmarks/throughput.py --check         # the issue's check: bagnoldwf run against stock
    python benchmarks/throughput.py --neighbor      # tuned path at N=4096: skins at each rate
"""

from __future__ import annotations

import argparse
import json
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
from bagnoldwf import deck, store
from bagnoldwf.configuration import Config, write_data
from bagnoldwf.engine import plugin
from bagnoldwf.engine.mpi import env_for_mpiexec
from bagnoldwf.model import Params, skin_for
from bagnoldwf.options import RunOptions

BIN = Path(sys.executable).parent
PHI = 0.84
PLUGIN = RunOptions(pair="plugin")
SIZES = (1024, 4096, 16384)
RATES = (1e-3, 1e-4, 1e-5)
PATHS = ("stock", "previous", "tuned")
ATOM_STEPS = 2e7  #: per run
PREVIOUS_SKIN = 0.3  #: the fixed skin before issue 14 (and of the hand-written stock deck)
_LOOP = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps")
_CPU = re.compile(r"^([0-9.]+)% CPU use with", re.M)
_SECTION = re.compile(r"^(Pair|Neigh|Comm|Output|Modify|Other)\s*\|.*?([0-9.]+)\s*$", re.M)

STOCK = """# minimal stock deck: exact model, elastic stress sampled every {every} steps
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
thermo {thermo}
run {steps}
"""


def stock_deck(p: Params, data: str, steps: int) -> str:
    t = p.pair_table()
    kv = {f"k{i}{j}": repr(0.5 * t[(i, j)]["k"]) for i, j in t}
    dv = {f"d{i}{j}": repr(t[(i, j)]["d"]) for i, j in t}
    return STOCK.format(
        every=p.sample_every,
        thermo=max(p.sample_every, steps // 10),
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


def loop_and_sections(log: Path) -> tuple[float, float, dict[str, float]]:
    """LAMMPS' loop time of all runs in a log, the CPU seconds of a rank in them (loop time x
    LAMMPS' "% CPU use", the average over the ranks) and the %total of each section of the last
    run. On a loaded machine the CPU seconds are the measure: they leave out the time the
    process waited for a core."""
    text = log.read_text(errors="replace")
    loops = [float(m.group(1)) for m in _LOOP.finditer(text)]
    cpus = [float(c) / 100.0 for c in _CPU.findall(text)]
    if len(cpus) != len(loops):
        raise RuntimeError(f"{log}: {len(loops)} loop times but {len(cpus)} CPU-use lines")
    cpu = sum(t * c for t, c in zip(loops, cpus, strict=True))
    return sum(loops), cpu, {k: float(v) for k, v in _SECTION.findall(text)}


def prepare(N: int, wd: Path) -> tuple[Config, Path]:
    """A sheared state at (N, PHI, rate 1e-4): its end configuration and data file (not timed)."""
    p = Params(N=N, phi=PHI, rate=1e-4, strain=0.05, seed=1)
    res = bagnoldwf.run(p, out=wd / f"prep{N}", pair="auto")
    data = wd / f"start{N}.data"
    data.write_text(write_data(res.final))
    return res.final, data


def params(N: int, rate: float, steps: int, path: str) -> Params:
    """The run's parameters; the stock and the previous path keep the fixed skin of their time."""
    skin = None if path == "tuned" else PREVIOUS_SKIN
    return Params(N=N, phi=PHI, rate=rate, strain=steps * rate * 0.1, seed=1, skin=skin)


def deck_text(path: str, p: Params, cfg, data: Path, steps: int) -> str:
    if path == "stock":
        return stock_deck(p, str(data), steps)
    start = deck.DataStart(str(data), cfg.Lx, cfg.Ly, cfg.xy, cfg.strain)
    d = deck.render(p, PLUGIN, start, deck.Files(plugin_lib=str(plugin.library_path())))
    return plugin.previous_path(d.text) if path == "previous" else d.text


def bench_one(path: str, ranks: int, N: int, rate: float, steps: int, cfg, data: Path, wd: Path):
    """(loop s, loop CPU s per rank, cpu/wall of the process, sections %, skin) of one run."""
    p = params(N, rate, steps, path)
    run_dir = Path(tempfile.mkdtemp(prefix=f"{path}{ranks}-{N}-{rate:g}-", dir=wd))
    (run_dir / "in.lmp").write_text(deck_text(path, p, cfg, data, steps))
    mpi = [BIN / "mpiexec", "-n", str(ranks)] if ranks > 1 else []
    env = dict(env_for_mpiexec(), OMP_NUM_THREADS="1")
    cmd = [*mpi, BIN / "lmp", "-in", "in.lmp", "-log", "log.lammps", "-screen", "none", "-nocite"]
    wall, cpu, _ = timed(cmd, run_dir, env)
    loop, loop_cpu, sections = loop_and_sections(run_dir / "log.lammps")
    return loop, loop_cpu, cpu / wall, sections, p.skin


def main_table(a) -> None:
    sizes = a.N or list(SIZES)
    rates = a.rate or list(RATES)
    if not plugin.available():
        sys.exit("the plugin is unavailable here: nothing to compare")
    rows: dict[tuple, list] = {}
    steps_of = {}
    with tempfile.TemporaryDirectory(prefix="bagnoldwf-throughput-") as tmp:
        wd = Path(tmp)
        for N in sizes:
            cfg, data = prepare(N, wd)
            steps = max(1000, int(ATOM_STEPS * a.scale / N))
            steps -= steps % 10
            steps_of[N] = steps
            rank_list = (1, 2) if N >= 16384 and not a.one_rank else (1,)
            for _rep in range(a.repeats):  # interleaved: a drift of the machine hits all alike
                for rate in rates:
                    for ranks in rank_list:
                        for path in PATHS:
                            r = bench_one(path, ranks, N, rate, steps, cfg, data, wd)
                            rows.setdefault((path, ranks, N, rate), []).append(r)
                            print(
                                f"  done {path:8s} ranks={ranks} N={N:6d} rate={rate:g}: "
                                f"{N * steps / r[0] / 1e6:.2f} M/s",
                                file=sys.stderr,
                            )

    def speed(key):  # wall: M atom-steps/s of all ranks together, median over the repeats
        N = key[2]
        return N * steps_of[N] / statistics.median(x[0] for x in rows[key]) / 1e6

    def per_core(key):  # M atom-steps per CPU second of one core (loop CPU x ranks), median
        N, ranks = key[2], key[1]
        return N * steps_of[N] / statistics.median(x[1] * ranks for x in rows[key]) / 1e6

    load = open("/proc/loadavg").read().split()[:3]
    print(f"phi={PHI}, elastic stress sampled every sample_strain=1e-3; M = 1e6 atom-steps/s")
    print(f"load average at the end: {load} on {os.cpu_count()} cores; repeats={a.repeats}")
    print(
        f"\n{'path':9s} {'ranks':>5s} {'N':>6s} {'rate':>6s} {'steps':>6s} {'skin':>5s} "
        f"{'wall M/s':>8s} {'M/cpu-s':>7s} {'cpu/wall':>8s}  Pair Neigh Comm Modify Other %"
    )
    bad = False
    for N in sizes:
        for rate in rates:
            for ranks in (1, 2):
                for path in PATHS:
                    key = (path, ranks, N, rate)
                    if key not in rows:
                        continue
                    util = statistics.median(x[2] for x in rows[key])
                    flag = " *" if util < 0.85 * ranks else "  "
                    bad |= flag != "  "
                    sec = rows[key][-1][3]
                    pct = " ".join(
                        f"{sec.get(k, float('nan')):4.0f}"
                        for k in ("Pair", "Neigh", "Comm", "Modify", "Other")
                    )
                    print(
                        f"{path:9s} {ranks:5d} {N:6d} {rate:6.0e} {steps_of[N]:6d} "
                        f"{rows[key][0][4]:5.2f} {speed(key):8.2f} {per_core(key):7.2f} "
                        f"{util:8.2f}{flag} {pct}"
                    )
    print(
        "\nratios of M/cpu-s (1 rank), and the 2-rank efficiency: M/cpu-s on 2 ranks over 1 rank"
        " (CPU) and wall speed on 2 ranks over twice 1 rank's (wall)"
    )
    print(
        f"{'N':>6s} {'rate':>6s} {'tuned/previous':>15s} {'tuned/stock':>12s} "
        f"{'previous/stock':>15s} {'tuned/prev wall':>16s}   2-rank efficiency CPU (wall): "
        "stock previous tuned"
    )
    for N in sizes:
        for rate in rates:

            def c(path, ranks=1, N=N, rate=rate):
                return per_core((path, ranks, N, rate))

            def w(path, ranks=1, N=N, rate=rate):
                return speed((path, ranks, N, rate))

            eff = [
                f"{c(k, 2) / c(k):.2f} ({w(k, 2) / (2 * w(k)):.2f})"
                if (k, 2, N, rate) in rows
                else "-"
                for k in PATHS
            ]
            print(
                f"{N:6d} {rate:6.0e} {c('tuned') / c('previous'):15.2f} "
                f"{c('tuned') / c('stock'):12.2f} {c('previous') / c('stock'):15.2f} "
                f"{w('tuned') / w('previous'):16.2f}   " + " ".join(eff)
            )
    if bad:
        print(
            "\n* cpu/wall below 0.85 x ranks: another process shared the cores during these rows; "
            "their timings are contaminated (rerun on an idle machine)"
        )


def main_check(a) -> None:
    """The issue's check: `bagnoldwf run` (its run file's atom_steps_per_second, the whole run
    including its start) against the stock deck under plain lmp (its loop), one after the other."""
    N, rate, strain = 4096, 1e-4, a.strain
    with tempfile.TemporaryDirectory(prefix="bagnoldwf-check-") as tmp:
        wd = Path(tmp)
        env = dict(env_for_mpiexec(), OMP_NUM_THREADS="1")
        opts = ["--N", N, "--phi", PHI, "--rate", rate, "--strain", strain, "--out", wd / "run"]
        timed([BIN / "bagnoldwf", "run", *opts], wd, env)
        h5 = next((wd / "run").rglob("*.h5"))
        meta = store.read_attrs(h5)
        tuned = float(meta["atom_steps_per_second"])
        cfg = store.read_final(h5)
        data = wd / "start.data"
        data.write_text(write_data(cfg))
        steps = round(strain / (rate * 0.1))
        p = Params(N=N, phi=PHI, rate=rate, strain=strain, seed=1, skin=PREVIOUS_SKIN)
        (wd / "stock").mkdir()
        (wd / "stock" / "in.lmp").write_text(stock_deck(p, str(data), steps))
        cmd = [BIN / "lmp", "-in", "in.lmp", "-log", "log.lammps", "-screen", "none", "-nocite"]
        timed(cmd, wd / "stock", env)
        loop, loop_cpu, _ = loop_and_sections(wd / "stock" / "log.lammps")
        stock = N * steps / loop
    out = {
        "bagnoldwf_run_atom_steps_per_second": tuned,
        "skin": float(meta["param_skin"]),  # chosen by neighbor.skin_for, recorded in the run file
        "stock_lmp_loop_atom_steps_per_second": stock,
        "ratio": tuned / stock,
        "load": open("/proc/loadavg").read().split()[:3],
    }
    print(json.dumps(out, indent=1, default=str))


def main_neighbor(a) -> None:
    """The tuned path at N=4096 with the skin forced to each value, at each rate, interleaved."""
    N = 4096
    skins = (0.15, 0.2, 0.3, 0.4, 0.5, 0.7)
    rates = a.rate or list(RATES)
    steps = max(1000, int(ATOM_STEPS * a.scale / N))
    res: dict[tuple, list] = {}
    with tempfile.TemporaryDirectory(prefix="bagnoldwf-neigh-") as tmp:
        wd = Path(tmp)
        cfg, data = prepare(N, wd)
        for _ in range(a.repeats):
            for rate in rates:
                for skin in skins:
                    p = Params(
                        N=N, phi=PHI, rate=rate, strain=steps * rate * 0.1, seed=1, skin=skin
                    )
                    start = deck.DataStart(str(data), cfg.Lx, cfg.Ly, cfg.xy, cfg.strain)
                    lib = str(plugin.library_path())
                    d = deck.render(p, PLUGIN, start, deck.Files(plugin_lib=lib))
                    run_dir = Path(tempfile.mkdtemp(dir=wd))
                    (run_dir / "in.lmp").write_text(d.text)
                    cmd = [BIN / "lmp", "-in", "in.lmp", "-log", "log.lammps", "-screen", "none"]
                    timed(cmd, run_dir, dict(env_for_mpiexec(), OMP_NUM_THREADS="1"))
                    _, loop_cpu, _ = loop_and_sections(run_dir / "log.lammps")
                    res.setdefault((rate, skin), []).append(N * steps / loop_cpu / 1e6)
    print(f"tuned path, N={N} phi={PHI}, {steps} steps, 1 rank, M atom-steps per CPU s (median)")
    print(f"load average at the end: {open('/proc/loadavg').read().split()[:3]}")
    print(f"{'rate':>6s} " + " ".join(f"{'s=' + str(s):>7s}" for s in skins) + "  skin_for")
    L = Params(N=N, phi=PHI).L
    for rate in rates:
        cells = " ".join(f"{statistics.median(res[(rate, s)]):7.2f}" for s in skins)
        print(f"{rate:6.0e} {cells}  {skin_for(rate, L, 0.1):.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--N", type=int, action="append", help="system size (repeatable)")
    ap.add_argument("--rate", type=float, action="append", help="strain rate (repeatable)")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--scale", type=float, default=1.0, help="multiply the step counts")
    ap.add_argument("--quick", action="store_true", help="a tenth of the steps")
    ap.add_argument("--one-rank", action="store_true", help="leave out the 2-rank runs")
    ap.add_argument("--check", action="store_true", help="the issue's check (bagnoldwf run)")
    ap.add_argument("--strain", type=float, default=0.5, help="--check: the run's strain")
    ap.add_argument("--neighbor", action="store_true", help="the skin table at N=4096")
    a = ap.parse_args()
    if a.quick:
        a.scale *= 0.1
    if a.check:
        main_check(a)
    elif a.neighbor:
        main_neighbor(a)
    else:
        main_table(a)


if __name__ == "__main__":
    main()
