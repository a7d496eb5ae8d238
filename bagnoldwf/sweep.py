"""The paper's protocol over a (phi, rate) grid: chains, a resumable campaign store, executors.

Store layout (one folder)::

    campaign.json          the plan, written atomically when a sweep starts
    runs/<name>.h5         finished runs (store.write_run: temp file + rename, never half-written)
    failed/<name>.json     runs that stopped with a reason (check, step, log tail): never data
    work/<name>/           a run in progress or cut off: deck, samples, log, checkpoints, lock

A run is done when its .h5 is readable; running when its lock names a live process; interrupted
when its work folder exists without one (the next sweep resumes it from its newest checkpoint);
failed; or pending. Chains at different (phi, seed) are independent and run in parallel; within a
chain each smaller rate starts from the end state of the next larger one.
"""

from __future__ import annotations

import json
import os
import socket
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from . import store
from .model import Params
from .plan import Plan, RunSpec

DEFAULT_ATOM_STEPS_PER_S = (
    7.0e6  #: one core of this machine, stock deck, N ~ 1e3 (benchmarks/overhead.py)
)


def _atomic_json(path: Path, obj) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(obj, indent=1))
    os.replace(tmp, path)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def run_status(out: Path, name: str) -> dict:
    """{'state': done|running|interrupted|failed|pending, 'cpu_seconds', 'reason'} of one run."""
    h5 = out / "runs" / f"{name}.h5"
    if h5.exists():
        try:
            a = store.read_attrs(h5)
            return {
                "state": "done",
                "cpu_seconds": a.get("cpu_seconds"),
                "wall_seconds": a.get("wall_seconds"),
            }
        except store.StoreError as e:
            return {"state": "failed", "reason": f"unreadable run file: {e}"}
    lock = out / "work" / name / "lock.json"
    if lock.exists():
        try:
            info = json.loads(lock.read_text())
        except ValueError:
            info = {}
        el = time.time() - info.get("started", time.time())
        if info.get("host") == socket.gethostname() and _alive(int(info.get("pid", -1))):
            return {"state": "running", "wall_seconds": el}
        return {"state": "interrupted", "wall_seconds": el}
    failed = out / "failed" / f"{name}.json"
    if failed.exists():
        try:
            f = json.loads(failed.read_text())
        except ValueError:
            f = {"reason": "unreadable failure record"}
        return {"state": "failed", "reason": f.get("reason"), "check": f.get("check")}
    if (out / "work" / name).exists():
        return {"state": "interrupted"}
    return {"state": "pending"}


def run_one(
    spec_params: dict,
    after: str | None,
    out: str,
    checkpoint_strain: float,
    pair: str,
    ranks: int = 1,
    retry_failed: bool = False,
) -> dict:
    """Run (or resume) one state point into the store; returns its status record. Worker side."""
    from . import runner

    outp = Path(out)
    p = Params.from_dict(spec_params)
    st = run_status(outp, p.name)
    if st["state"] == "done":
        stored = store.read_params(outp / "runs" / f"{p.name}.h5")
        if stored == p:
            return {"name": p.name, **st, "skipped": True}
        # the plan changed this state point (strain, sampling, ...): the old result is superseded
        old = outp / "runs" / f"{p.name}.h5"
        sup = outp / "superseded"
        sup.mkdir(exist_ok=True)
        os.replace(old, sup / f"{p.name}.{int(time.time())}.h5")
    if st["state"] == "running":
        return {"name": p.name, **st, "skipped": True, "reason": "running in another sweep"}
    if st["state"] == "failed" and not retry_failed:
        return {"name": p.name, **st, "skipped": True}
    start = None
    if after is not None:
        prev = outp / "runs" / f"{after}.h5"
        if not prev.exists():
            return {"name": p.name, "state": "blocked", "reason": f"previous rate {after} not done"}
        start = store.read_final(prev)
    wd = outp / "work" / p.name
    wd.mkdir(parents=True, exist_ok=True)
    if not _take_lock(wd / "lock.json"):
        return {
            "name": p.name,
            "state": "running",
            "skipped": True,
            "reason": "running in another sweep",
        }
    (outp / "failed" / f"{p.name}.json").unlink(missing_ok=True)
    try:
        res = runner.run(
            p,
            start,
            out=outp / "runs",
            workdir=wd,
            checkpoint_strain=checkpoint_strain,
            resume=True,
            pair=pair,
            ranks=ranks,
        )
    except runner.RunFailed as e:
        _atomic_json(
            outp / "failed" / f"{p.name}.json",
            {"reason": str(e), "check": e.check, "step": e.step, "log_tail": e.log_tail[-3000:]},
        )
        (wd / "lock.json").unlink(missing_ok=True)
        return {"name": p.name, "state": "failed", "reason": str(e)}
    except BaseException:  # interrupted or an unexpected error: the checkpoints stay for a resume
        (wd / "lock.json").unlink(missing_ok=True)
        raise
    return {
        "name": p.name,
        "state": "done",
        "cpu_seconds": res.meta["cpu_seconds"],
        "wall_seconds": res.meta["wall_seconds"],
        "p": res.summary["p"],
        "sigma": res.summary["sigma"],
    }


def _take_lock(path: Path) -> bool:
    """Create the run's lock atomically (O_EXCL); a stale lock of a dead process is replaced."""
    info = json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "started": time.time()})
    for _ in range(2):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                old = json.loads(path.read_text())
            except (OSError, ValueError):
                old = {}
            if old.get("host") == socket.gethostname() and _alive(int(old.get("pid", -1))):
                return False
            path.unlink(missing_ok=True)  # the process that held it is gone
            continue
        with os.fdopen(fd, "w") as f:
            f.write(info)
        return True
    return False


def run_chain(
    chain: list[tuple[dict, str | None]],
    out: str,
    checkpoint_strain: float,
    pair: str,
    ranks: int = 1,
    retry_failed: bool = False,
) -> list[dict]:
    """A whole rate chain, largest rate first; stops at the first run that fails."""
    recs = []
    for params, after in chain:
        r = run_one(params, after, out, checkpoint_strain, pair, ranks, retry_failed)
        recs.append(r)
        if r["state"] != "done":
            break
    return recs


def _chain_args(plan: Plan) -> list[list[tuple[dict, str | None]]]:
    return [[(s.params.as_dict(), s.after) for s in ch] for ch in plan.chains()]


def estimate_seconds(spec: RunSpec, atom_steps_per_s: float) -> float:
    p = spec.params
    return p.N * p.nsteps / atom_steps_per_s


def measured_throughput(out: Path) -> float | None:
    """Median atom-steps/s of the finished runs in a store (the cost model's own calibration)."""
    vals = []
    for h5 in sorted((out / "runs").glob("*.h5")):
        try:
            v = store.read_attrs(h5).get("atom_steps_per_second")
        except store.StoreError:
            continue
        if v and v == v:
            vals.append(float(v))
    return sorted(vals)[len(vals) // 2] if vals else None


def _resolve_pair(pair: str) -> str:
    """The pair path a run with this formulation name would use ("auto" -> plugin or harmonic)."""
    from . import runner

    return runner.choose_pair(pair)[0]


def pretend(
    plan: Plan,
    workers: int = 1,
    atom_steps_per_s: float | None = None,
    stream=None,
    cost_model="stored",
) -> float:
    """Print what would run, in order, with the estimated cost; returns the wall estimate (s).

    The cost model, in order of preference: ``atom_steps_per_s`` when given; the stored cost
    model of this machine (costmodel.py: per-process and per-run overheads plus atom-steps/s per
    N and pair path; ``cost_model`` may also be a CostModel, or None to skip it); the median
    throughput of the runs already in the store; the default for one core. The line at the end
    names the source used.
    """
    stream = stream or sys.stdout
    out = Path(plan.out)
    rate_src = "given"
    model, pair = None, None
    if atom_steps_per_s is None and cost_model is not None:
        from . import costmodel

        model = costmodel.load() if cost_model == "stored" else cost_model
        if model is not None:
            pair = _resolve_pair(plan.pair)
            if pair not in model.pairs:
                print(
                    f"note: the stored cost model has no entry for pair path {pair!r}; "
                    f"run `bagnoldwf costmodel --pair {pair}`",
                    file=stream,
                )
                model = None
    if atom_steps_per_s is None and model is None:
        atom_steps_per_s = measured_throughput(out) if out.exists() else None
        rate_src = "measured in this store"
        if atom_steps_per_s is None:
            atom_steps_per_s, rate_src = DEFAULT_ATOM_STEPS_PER_S, "default for one core"
    chains = plan.chains()
    per_chain = []
    for ci, ch in enumerate(chains):
        t = 0.0
        for s in ch:
            st = run_status(out, s.params.name)["state"] if out.exists() else "pending"
            if st == "done":
                est = 0.0
            elif model is not None:
                est = model.run_seconds(
                    s.params.N, s.params.nsteps, pair, random_start=s.after is None
                )
            else:
                est = estimate_seconds(s, atom_steps_per_s)
            t += est
            start = "random start" if s.after is None else f"from {s.after}"
            print(
                f"chain {ci:3d}  {st:11s}  {s.params.name}  strain {s.params.strain:g}  "
                f"{s.params.nsteps} steps  ~{est:9.1f} s  ({start})",
                file=stream,
            )
        per_chain.append(t)
    total = sum(per_chain)
    # chains are the units of parallelism: greedy longest-first onto the workers
    loads = [0.0] * max(1, workers)
    for t in sorted(per_chain, reverse=True):
        loads[loads.index(min(loads))] += t
    wall = max(loads)
    if model is not None:
        # every process (the sweep itself, or each spawned worker, in parallel) imports once
        wall += model.process_overhead_s
        e = model.entry(pair)
        desc = (
            f"stored cost model ({pair}, measured {e.measured} at N {min(e.N)}..{max(e.N)}: "
            f"{e.throughput(plan.N) / 1e6:.3g} M atom-steps/s at N={plan.N}, "
            f"{e.overhead(plan.N):.2g} s per random start, "
            f"{model.process_overhead_s:.2g} s per process)"
        )
    else:
        desc = f"{atom_steps_per_s / 1e6:.3g} M atom-steps/s per worker ({rate_src})"
    print(
        f"{sum(len(c) for c in chains)} runs in {len(chains)} chains; cost model {desc}: "
        f"{total:.1f} CPU s, ~{wall:.1f} s wall on {workers} worker(s)",
        file=stream,
    )
    return wall


class _Monitor:
    """The overall progress bar (runs done, strain done, time left) and a line per finished run,
    from the store itself: works the same for the local pool and for Dask workers."""

    def __init__(self, plan: Plan, stream=None):
        self.plan, self.stream = plan, stream or sys.stderr
        self.specs = [s for ch in plan.chains() for s in ch]
        self.out = Path(plan.out)
        # runs that are done with the plan's own parameters (a sweep skips exactly these)
        self.seen = {s.params.name for s in self.specs if self._done_as_planned(s)}
        self.t0 = time.monotonic()
        self.strain_total = sum(s.params.strain for s in self.specs)
        self.strain_done0 = sum(s.params.strain for s in self.specs if s.params.name in self.seen)

    def poll(self) -> None:
        done_strain = 0.0
        ndone = 0
        for s in self.specs:
            name = s.params.name
            if name in self.seen:  # done stays done: no need to open its run file again
                ndone += 1
                done_strain += s.params.strain
                continue
            st = run_status(self.out, name)
            if st["state"] == "done":
                ndone += 1
                done_strain += s.params.strain
                if name not in self.seen:
                    self.seen.add(name)
                    print(
                        f"\rdone    {name}  ({st.get('wall_seconds') or 0:.1f} s)" + " " * 20,
                        file=self.stream,
                    )
            elif st["state"] in ("running", "interrupted"):
                try:
                    tail = (
                        (self.out / "work" / name / "samples.txt")
                        .read_bytes()[-300:]
                        .decode(errors="replace")
                    )
                    last = tail.strip().splitlines()[-1].split()
                    done_strain += min(s.params.strain, float(last[1]) - self._strain0(s))
                except (OSError, IndexError, ValueError):
                    pass
        el = time.monotonic() - self.t0
        new = done_strain - self.strain_done0
        left_strain = self.strain_total - done_strain
        eta = left_strain * el / new if new > 0 else float("inf")
        eta_s = time.strftime("%H:%M:%S", time.gmtime(eta)) if eta != float("inf") else "--:--:--"
        self.stream.write(
            f"\r[{ndone}/{len(self.specs)} runs] strain {done_strain:.3g}/{self.strain_total:.3g}"
            f"  elapsed {el:6.0f} s  left ~{eta_s} "
        )
        self.stream.flush()

    def _done_as_planned(self, spec: RunSpec) -> bool:
        if run_status(self.out, spec.params.name)["state"] != "done":
            return False
        try:
            return store.read_params(self.out / "runs" / f"{spec.params.name}.h5") == spec.params
        except store.StoreError:
            return False

    def _strain0(self, spec: RunSpec) -> float:
        if spec.after is None:
            return 0.0
        prev = next((s for s in self.specs if s.params.name == spec.after), None)
        return self._strain0(prev) + prev.params.strain if prev else 0.0


def sweep(
    plan: Plan,
    *,
    workers: int = 1,
    scheduler: str | None = None,
    dask_local: int | None = None,
    ranks: int = 1,
    retry_failed: bool = False,
    progress: bool = True,
    stream=None,
) -> list[dict]:
    """Run every chain of the plan not yet done; returns the records of all runs attempted."""
    stream = stream or sys.stderr
    out = Path(plan.out).resolve()  # absolute: workers (mpiexec, remote Dask) see the same path
    if scheduler is not None and dask_local is not None:
        raise ValueError("give either --scheduler or --dask-local, not both")
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / "runs").mkdir(exist_ok=True)
        probe = out / f".write-probe-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as e:
        raise OSError(f"campaign folder {out} is not writable: {e}") from e
    _atomic_json(out / "campaign.json", {"plan": plan.as_dict(), "format": "bagnoldwf-campaign-1"})
    chains = _chain_args(plan)
    args = (str(out), plan.checkpoint_strain, plan.pair, ranks, retry_failed)
    mon = _Monitor(plan, stream) if progress else None
    records: list[dict] = []
    if scheduler is not None or dask_local is not None:
        from distributed import Client
        from distributed import as_completed as dask_completed

        cluster = None
        if dask_local is not None:
            cluster = local_cluster(dask_local)
            client = Client(cluster)
        else:
            client = Client(scheduler)
        try:
            futs = [client.submit(run_chain, ch, *args, pure=False) for ch in chains]
            pending = dask_completed(futs)
            for f in _poll(pending, mon):
                records += f.result()
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    elif workers <= 1:
        for ch in _poll(iter(chains), mon):
            records += run_chain(ch, *args)
    else:
        import multiprocessing as mp

        ex = ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"))
        try:
            futs = [ex.submit(run_chain, ch, *args) for ch in chains]
            for f in _poll(as_completed(futs), mon):
                records += f.result()
        except BaseException:
            # SIGINT/SIGTERM: cancel what has not started and stop the workers now (their
            # checkpoints stay; the next sweep resumes them) instead of waiting for every chain
            procs = list(getattr(ex, "_processes", {}).values())
            ex.shutdown(wait=False, cancel_futures=True)
            for pr in procs:
                pr.terminate()
            raise
        ex.shutdown(wait=True)
    if mon:
        mon.poll()
        stream.write("\n")
    return records


def local_cluster(n_workers: int):
    """A Dask LocalCluster on loopback only (scheduler and workers listen on 127.0.0.1, no
    dashboard): nothing outside this machine can reach it. One process and one thread per worker,
    so each worker runs one LAMMPS at a time."""
    from distributed import LocalCluster

    if not (isinstance(n_workers, int) and 1 <= n_workers <= 1024):
        raise ValueError(f"dask_local={n_workers!r} out of range: allowed 1..1024 workers")
    return LocalCluster(
        n_workers=n_workers,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    )


def _poll_loop(mon, stop) -> None:
    while not stop.wait(2.0):
        mon.poll()


def _poll(iterator, mon):
    """Yield finished futures while the monitor refreshes in a thread."""
    import threading

    stop = threading.Event()
    th = threading.Thread(target=_poll_loop, args=(mon, stop), daemon=True) if mon else None
    if th:
        th.start()
    try:
        yield from iterator
    finally:
        stop.set()
        if th:
            th.join()


def status(out: str | Path) -> list[dict]:
    """Per state point of the campaign in ``out``: name, phi, rate, seed, state, times, reason."""
    out = Path(out)
    try:
        info = json.loads((out / "campaign.json").read_text())
    except (OSError, ValueError) as e:
        raise store.StoreError(
            f"{out} is not a campaign store (campaign.json unreadable: {e})"
        ) from e
    from .plan import from_dict

    plan = _plan_from_record({**info["plan"], "out": str(out)}, from_dict)
    rows = []
    for ch in plan.chains():
        for s in ch:
            st = run_status(out, s.params.name)
            rows.append(
                {
                    "name": s.params.name,
                    "phi": s.params.phi,
                    "rate": s.params.rate,
                    "seed": s.params.seed,
                    **st,
                }
            )
    return rows


def _plan_from_record(d: dict, from_dict) -> Plan:
    strain = (
        {"rule": d["rule"]["rule"], "scale": d["rule"]["scale"], "phi_J": d["rule"]["phi_J"]}
        if d.get("rule")
        else {k: v for k, v in d["strains"].items()}
    )
    camp = {
        k: d[k]
        for k in (
            "out",
            "N",
            "seeds",
            "dt",
            "Q",
            "sample_strain",
            "discard",
            "checkpoint_strain",
            "skin",
            "pair",
        )
    }
    return from_dict(
        {"campaign": camp, "grid": {"phi": d["phis"], "rates": d["rates"]}, "strain": strain}
    )


TABLE_COLUMNS = [
    "phi",
    "rate",
    "p",
    "p_err",
    "sigma",
    "sigma_err",
    "N",
    "strain",
    "mu",
    "mu_err",
    "n_samples",
    "tau_p",
    "tau_sigma",
    "seed",
    "B_p",
    "B_p_err",
    "z",
    "z_err",
    "errors_converged",
]


def table(out: str | Path):
    """The analysis table (MODEL.md columns first) of every finished run, as a DataFrame."""
    import pandas as pd

    if not (Path(out) / "campaign.json").exists() and not (Path(out) / "runs").is_dir():
        raise store.StoreError(f"{out} is not a campaign store (no campaign.json, no runs/)")
    rows = []
    for h5 in sorted(Path(out, "runs").glob("*.h5")):
        s = store.read_summary(h5)
        rows.append({k: s.get(k) for k in TABLE_COLUMNS})
    df = pd.DataFrame(rows, columns=TABLE_COLUMNS)
    return df.sort_values(["phi", "rate", "seed"], ignore_index=True)
