"""The plugin deck of this checkout against the same deck of an earlier commit, interleaved.

Two worker processes, one importing bagnoldwf from this checkout and one from `git archive` of
COMMIT (its own deck, its own plugin sources, built into the cache under their own key), each
hold one LAMMPS instance on the same sheared state (N, phi = 0.84, rate; prepared first, not
timed) and run the deck that `bagnoldwf run` renders there. The driver lets them run in turn,
`--steps` at a time, round after round, so a drift of a shared machine hits both alike; only one
runs at any moment (1 core each). Each round gives M atom-steps per CPU second of the worker
(its process CPU time: LAMMPS' loop on one core, the start-up excluded) and per wall second;
the table gives the medians, the best rounds and the ratios of the medians.

`--whole-run STRAIN` times `bagnoldwf run --N N --phi 0.84 --rate RATE --strain STRAIN` instead
(from a random start: the relaxation, the deck's start-up and the writing of the store included),
each tree's in turn, round after round: its wall time and the CPU time of the process.

    python benchmarks/versus_commit.py --commit 5b009dd --N 4096 --rate 1e-4 --rounds 8
    python benchmarks/versus_commit.py --commit 5b009dd --N 4096 --rate 1e-4 --whole-run 0.5
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import bagnoldwf  # (makes libmpi loadable; in a worker: the tree on its PYTHONPATH)

ROOT = Path(__file__).resolve().parent.parent
PHI = 0.84


def worker(a) -> None:
    """One LAMMPS on the rendered deck: `run K` on stdin, a JSON line of its times on stdout."""
    from lammps import lammps

    from bagnoldwf import deck
    from bagnoldwf.engine import plugin
    from bagnoldwf.model import Params
    from bagnoldwf.options import RunOptions

    cfg = json.loads(a.cfg)
    p = Params(N=a.N, phi=PHI, rate=a.rate, strain=1.0, seed=1)
    start = deck.DataStart(a.data, cfg["Lx"], cfg["Ly"], cfg["xy"], cfg["strain"])
    files = deck.Files(
        samples=str(Path(a.wd) / "samples.txt"),
        final=str(Path(a.wd) / "final.data"),
        plugin_lib=str(plugin.library_path()),
    )
    d = deck.render(p, RunOptions(pair="plugin"), start, files)
    lmp = lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    lmp.commands_string(d.setup)
    lmp.command("run 200 post no")
    print(json.dumps({"ready": bagnoldwf.__file__}), flush=True)
    for line in sys.stdin:
        steps = int(line.split()[1])
        c0, t0 = time.process_time(), time.perf_counter()
        lmp.command(f"run {steps} post no")
        print(
            json.dumps({"cpu": time.process_time() - c0, "wall": time.perf_counter() - t0}),
            flush=True,
        )
    lmp.close()


def start_worker(src: Path, a, wd: Path, cfg: dict, data: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(src), OMP_NUM_THREADS="1")
    cmd = [
        sys.executable,
        str(Path(__file__).resolve()),
        "--worker",
        "--N",
        str(a.N),
        "--rate",
        str(a.rate),
    ]
    cmd += ["--cfg", json.dumps(cfg), "--data", str(data), "--wd", str(wd)]
    wd.mkdir(parents=True, exist_ok=True)
    w = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)
    ready = json.loads(w.stdout.readline())
    print(f"worker {src}: {ready['ready']}", file=sys.stderr)
    return w


def ask(w: subprocess.Popen, steps: int) -> dict:
    w.stdin.write(f"run {steps}\n")
    w.stdin.flush()
    return json.loads(w.stdout.readline())


def whole_run(trees: dict[str, Path], a, tmp: Path) -> None:
    """`bagnoldwf run` of each tree in turn: M atom-steps per CPU s and per wall s, the medians."""
    from bagnoldwf.model import Params

    p = Params(N=a.N, phi=PHI, rate=a.rate, strain=a.whole_run, seed=1)
    res = {k: {"cpu": [], "wall": []} for k in trees}
    for k in range(a.rounds):
        for name, src in trees.items():
            out = tmp / f"run-{k}-{src.name}"
            cmd = [sys.executable, "-m", "bagnoldwf.cli", "run", "--N", str(a.N), "--phi", str(PHI)]
            cmd += ["--rate", str(a.rate), "--strain", str(a.whole_run), "--out", str(out)]
            cmd += ["--no-progress"]
            env = dict(os.environ, PYTHONPATH=str(src), OMP_NUM_THREADS="1")
            r0, t0 = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
            subprocess.run(cmd, env=env, check=True, capture_output=True, cwd=tmp)  # not this tree
            wall = time.perf_counter() - t0
            r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
            res[name]["cpu"].append(a.N * p.nsteps / cpu / 1e6)
            res[name]["wall"].append(a.N * p.nsteps / wall / 1e6)
    report(res, a, f"bagnoldwf run --strain {a.whole_run:g} ({p.nsteps} steps), {a.rounds} rounds")


def report(res: dict, a, what: str) -> None:
    load = open("/proc/loadavg").read().split()[:3]
    print(f"N={a.N} phi={PHI} rate={a.rate:g}: {what}, interleaved")
    print(f"M atom-steps per CPU s (per wall s); load average at the end {load}")
    base = res[a.commit]
    for name, r in res.items():
        mc, mw = statistics.median(r["cpu"]), statistics.median(r["wall"])
        ratio = mc / statistics.median(base["cpu"])
        ratio_w = mw / statistics.median(base["wall"])
        print(
            f"{name:14s} cpu median {mc:6.2f} best {max(r['cpu']):6.2f} ({1e3 / mc:5.1f} ns/atom-step)"
            f" wall median {mw:6.2f}  ratio cpu {ratio:5.2f} wall {ratio_w:5.2f}"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--commit", default="5b009dd", help="the earlier commit (git rev)")
    ap.add_argument("--N", type=int, default=4096)
    ap.add_argument("--rate", type=float, default=1e-4)
    ap.add_argument("--rounds", type=int, default=8)
    ap.add_argument("--atom-steps", type=float, default=2e7, help="per worker and round")
    ap.add_argument("--whole-run", type=float, help="time `bagnoldwf run` to this strain instead")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--cfg", help=argparse.SUPPRESS)
    ap.add_argument("--data", help=argparse.SUPPRESS)
    ap.add_argument("--wd", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        worker(a)
        return
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import throughput  # the same prepared state as the throughput table

    steps = max(100, int(a.atom_steps / a.N))
    with tempfile.TemporaryDirectory(prefix="bagnoldwf-versus-") as tmp:
        tmp = Path(tmp)
        old = tmp / "old"
        old.mkdir()
        archive = subprocess.run(
            ["git", "-C", str(ROOT), "archive", a.commit], capture_output=True, check=True
        )
        subprocess.run(["tar", "-x", "-C", str(old)], input=archive.stdout, check=True)
        if a.whole_run:
            whole_run({a.commit: old, "this checkout": ROOT}, a, tmp)
            return
        final, data = throughput.prepare(a.N, tmp)
        cfg = {"Lx": final.Lx, "Ly": final.Ly, "xy": final.xy, "strain": final.strain}
        workers = {
            a.commit: start_worker(old, a, tmp / "w-old", cfg, data),
            "this checkout": start_worker(ROOT, a, tmp / "w-new", cfg, data),
        }
        res = {k: {"cpu": [], "wall": []} for k in workers}
        try:
            for _ in range(a.rounds):
                for name, w in workers.items():
                    t = ask(w, steps)
                    res[name]["cpu"].append(a.N * steps / t["cpu"] / 1e6)
                    res[name]["wall"].append(a.N * steps / t["wall"] / 1e6)
        finally:
            for w in workers.values():
                w.stdin.close()
                w.wait()
    report(res, a, f"{a.rounds} rounds of {steps} steps each")


if __name__ == "__main__":
    main()
