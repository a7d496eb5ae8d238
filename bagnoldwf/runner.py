"""Run one state point through the ``lammps`` Python module: the only module that imports lammps.

``run(params)`` renders the deck (deck.py), runs it in an embedded LAMMPS, watches it (the deck's
fix halt watchdogs plus a check of every sample here), computes the steady-state summary from the
samples after the discarded fraction, and writes the run file (store.py) when asked to.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import sys
import tempfile
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import __version__, deck, stats, store
from ._mpiload import ensure_libmpi, env_for_mpiexec, mpich_bin
from .config import Config, read_data, write_data
from .model import M_SMALL, Params, packing_fraction

_HALT = re.compile(r"Fix halt condition for fix-id (\w+) met on step (\d+)")
_LOST = re.compile(r"Lost atoms: original (\d+) current (\d+)")


class RunFailed(RuntimeError):
    """A run that stopped without a valid result: the check that tripped, the step, the log tail."""

    def __init__(self, check: str, step: int | None, message: str, log_tail: str = ""):
        self.check, self.step, self.log_tail = check, step, log_tail
        where = f" at step {step}" if step is not None else ""
        super().__init__(f"run failed ({check}){where}: {message}")


@dataclass
class Result:
    """One finished run: parameters, samples (``columns``; ``series`` as a DataFrame), the
    steady-state ``summary``, the end state ``final``, the deck, the run file and metadata."""

    params: Params
    columns: dict
    summary: dict
    final: Config
    deck: str
    path: Path | None = None
    meta: dict = field(default_factory=dict)

    @property
    def series(self):
        import pandas as pd  # imported on use: it costs a quarter second at start-up

        return pd.DataFrame(self.columns)


def lammps_version() -> str:
    ensure_libmpi()
    import lammps

    return str(getattr(lammps, "__version__", "")) or "unknown"


def parse_samples(text: str) -> dict[str, np.ndarray]:
    """The deck's sample file -> columns named by its title line; refuses malformed rows.

    One row per sample_every running steps: step, strain, the elastic pressure tensor pxx_el,
    pyy_el, pxy_el (Eq. 8), elastic energy U_el (Eq. 1, total), kinetic energy KE (lab frame,
    total), the tilt xy after the step, then the columns of the scene's outputs (deck.OUTPUTS).
    """
    names = sample_names(text)
    rows = [ln.split() for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
    ncol = len(names)
    bad = [i for i, r in enumerate(rows) if len(r) != ncol]
    if bad and bad != [len(rows) - 1]:
        raise RunFailed("samples", None, f"sample file has malformed rows {bad[:5]}")
    if bad:  # a last line cut by a kill
        rows = rows[:-1]
    a = np.array(rows, dtype=float).reshape(-1, ncol)
    # The setup sample (step 0) is dropped: its forces use the current tilt, while those of every
    # running step use the tilt of the step before (fix deform moves it at the end of the step).
    a = a[a[:, 0] > 0]
    # a resumed run may print the checkpoint step again at its setup: keep the first occurrence
    _, first = np.unique(a[:, 0], return_index=True)
    a = a[np.sort(first)]
    return {c: a[:, k] for k, c in enumerate(names)}


def sample_names(text: str) -> list[str]:
    """Column names from the title line of a sample file (checked against the known columns)."""
    for ln in text.splitlines():
        if ln.startswith("# step "):
            names = ln[2:].split()
            unknown = [n for n in names if n not in store.KNOWN_COLUMNS]
            missing = [n for n in store.REQUIRED_COLUMNS if n not in names]
            if unknown or missing:
                raise RunFailed(
                    "samples", None, f"sample file columns unknown {unknown} / missing {missing}"
                )
            return names
    raise RunFailed(
        "samples", None, "sample file has no title line (empty: the run wrote nothing?)"
    )


def summarize(series: dict[str, np.ndarray], p: Params) -> dict:
    """Steady-state p, sigma, mu and Bagnold coefficients (Eq. 9) after the discarded fraction.

    p = (pxx + pyy)/2, sigma = -pxy (elastic parts only), mu = sigma/p, B_p = p/rate^2,
    B_sigma = sigma/rate^2; errors from the integrated autocorrelation time (stats.estimate), mu by the delta method.
    """
    strain = series["strain"]
    s0 = strain[0] + p.discard * (strain[-1] - strain[0])
    keep = strain >= s0
    pr = 0.5 * (series["pxx_el"][keep] + series["pyy_el"][keep])
    sg = -series["pxy_el"][keep]
    if len(pr) < 2 * stats.MIN_BLOCKS:
        raise RunFailed(
            "samples",
            None,
            f"only {len(pr)} samples after the discarded {p.discard:.0%}; "
            f"need >= {2 * stats.MIN_BLOCKS}: lower sample_strain or raise strain",
        )
    ep, es = stats.estimate(pr), stats.estimate(sg)
    em = stats.ratio(sg, pr)
    nan = stats.Estimate(float("nan"), float("nan"), float("nan"), 0, 0, False)
    ez = stats.estimate(2.0 * series["ncontact"][keep] / p.N) if "ncontact" in series else nan
    r2 = p.rate**2
    return {
        "N": p.N,
        "phi": p.phi,
        "rate": p.rate,
        "strain": p.strain,
        "Q": p.Q,
        "seed": p.seed,
        "p": ep.mean,
        "p_err": ep.err,
        "sigma": es.mean,
        "sigma_err": es.err,
        "mu": em.mean,
        "mu_err": em.err,
        "B_p": ep.mean / r2,
        "B_p_err": ep.err / r2,
        "B_sigma": es.mean / r2,
        "B_sigma_err": es.err / r2,
        "z": ez.mean,
        "z_err": ez.err,
        **_parts(series, keep),
        "tau_p": ep.tau * p.sample_strain,
        "tau_sigma": es.tau * p.sample_strain,
        "n_samples": ep.n,
        "errors_converged": bool(ep.plateau and es.plateau),
        "strain_start": float(strain[0]),
        "strain_end": float(strain[-1]),
    }


def _parts(series: dict[str, np.ndarray], keep: np.ndarray) -> dict:
    """Steady-state p and sigma of the dissipative and kinetic parts, when the scene samples them
    (labelled; never mixed into p and sigma, which are the elastic parts)."""
    out = {}
    for part in ("dis", "kin"):
        if f"pxx_{part}" in series:
            pp = stats.estimate(0.5 * (series[f"pxx_{part}"][keep] + series[f"pyy_{part}"][keep]))
            ss = stats.estimate(-series[f"pxy_{part}"][keep])
            out.update(
                {
                    f"p_{part}": pp.mean,
                    f"p_{part}_err": pp.err,
                    f"sigma_{part}": ss.mean,
                    f"sigma_{part}_err": ss.err,
                }
            )
    return out


def _check_samples(series: dict[str, np.ndarray]) -> None:
    for c in ("pxx_el", "pyy_el", "pxy_el", "U_el", "KE"):
        bad = ~np.isfinite(series[c])
        if bad.any():
            k = int(np.argmax(bad))
            raise RunFailed(
                "non-finite",
                int(series["step"][k]),
                f"{c} is {series[c][k]} at strain {series['strain'][k]:.6g}",
            )


def _check_complete(series: dict[str, np.ndarray], p: Params, strain0: float) -> None:
    """All samples there: a full disk or a file-size limit truncates the sample file silently."""
    want = strain0 + p.nsteps * p.rate * p.dt
    have = series["strain"][-1] if len(series["strain"]) else strain0
    if want - have > 1.5 * p.sample_every * p.rate * p.dt:
        raise RunFailed(
            "samples-incomplete",
            None,
            f"samples end at strain {have:.6g}, the run at "
            f"{want:.6g}: the sample file was cut short (disk full or a file-size limit?)",
        )


class _Progress(threading.Thread):
    """Reads the growing sample file and prints strain done, speed and time left to stderr."""

    def __init__(self, path: Path, p: Params, strain0: float, stream=sys.stderr):
        super().__init__(daemon=True)
        self.path, self.p, self.strain0, self.stream = path, p, strain0, stream
        self.stop = threading.Event()
        self.t0 = time.monotonic()

    def _last_strain(self) -> float | None:
        try:
            with open(self.path, "rb") as f:
                f.seek(max(0, f.seek(0, 2) - 4096))
                lines = f.read().decode(errors="replace").splitlines()
            for ln in reversed(lines[:-1] if len(lines) > 1 else lines):
                parts = ln.split()
                if len(parts) >= len(store.REQUIRED_COLUMNS) and not ln.startswith("#"):
                    return float(parts[1]) - self.strain0
        except (OSError, ValueError):
            return None
        return None

    def run(self):
        tty = getattr(self.stream, "isatty", lambda: False)()
        last = 0.0
        while not self.stop.wait(1.0):
            done = self._last_strain()
            if done is None:
                continue
            el = time.monotonic() - self.t0
            frac = min(1.0, done / self.p.strain)
            speed = done / el if el > 0 else 0.0
            left = (self.p.strain - done) / speed if speed > 0 else float("inf")
            eta = (
                time.strftime("%H:%M:%S", time.gmtime(left)) if math.isfinite(left) else "--:--:--"
            )
            if not tty and time.monotonic() - last < 30.0:
                continue  # a log file gets a line every 30 s, a terminal one updating line
            last = time.monotonic()
            line = f"  strain {done:9.4f}/{self.p.strain:g} ({frac:6.1%})  {speed:.3g} strain/s  left {eta} "
            self.stream.write("\r" + line if tty else line + "\n")
            self.stream.flush()
        if tty:
            self.stream.write("\n")
            self.stream.flush()


def _workdir(out: Path | None) -> Path:
    base = out if out is not None else None
    d = Path(tempfile.mkdtemp(prefix="bagnoldwf-", dir=base))
    if not deck._SAFE_PATH.match(str(d)):  # e.g. an out folder with spaces: use the system temp dir
        shutil.rmtree(d, ignore_errors=True)
        d = Path(tempfile.mkdtemp(prefix="bagnoldwf-"))
    return d


def start_from(path: str | Path) -> Config:
    """The end state stored in an earlier run file (for --from)."""
    return store.read_final(path)


def run(
    p: Params,
    start: Config | str | Path | None = None,
    *,
    out: str | Path | None = None,
    progress: bool = False,
    keep_workdir: bool = False,
    cmdargs: tuple[str, ...] = (),
    pair: str = "auto",
    workdir: str | Path | None = None,
    checkpoint_strain: float | None = None,
    resume: bool = False,
    ranks: int = 1,
    outputs: tuple[str, ...] = deck.DEFAULT_OUTPUTS,
) -> Result:
    """Simulate one state point; write ``out/<name>.h5`` if ``out`` is given.

    start: None (random start) or the end state of an earlier run (a Config or its run file).
    pair: the contact-force formulation (deck.PAIR_BLOCKS); "auto" takes the compiled plugin
    pair style where it is available and the stock exact formulation otherwise.
    workdir: a persistent folder for the deck, samples, log and checkpoints (default: a temporary
    one, removed afterwards); checkpoint_strain: strain between checkpoints (binary restarts);
    resume: continue from the newest complete checkpoint in workdir, if there is one, else start.
    ranks: MPI ranks (> 1 runs the same deck under the mpich wheel's mpiexec and lmp).
    outputs: the optional outputs of the scene (deck.OUTPUTS); they change what is recorded,
    never the trajectory. A "movie" dump is copied to ``out/<name>.movie.dump``.
    """
    p.check_summarizable()
    pair, extra = choose_pair(pair)
    if isinstance(start, (str, Path)):
        start = start_from(start)
    if start is not None:
        _check_start(p, start)
    outdir = Path(out) if out is not None else None
    if outdir is not None:
        outdir.mkdir(parents=True, exist_ok=True)
        if not _writable(outdir):
            raise OSError(f"output folder {outdir} is not writable")
    if not (isinstance(ranks, int) and 1 <= ranks <= 4096):
        raise ValueError(f"ranks={ranks!r} out of range: allowed an integer 1..4096")
    persistent = workdir is not None
    wd = Path(workdir).resolve() if persistent else _workdir(outdir)  # absolute: mpiexec runs in wd
    wd.mkdir(parents=True, exist_ok=True)
    every = None
    if checkpoint_strain is not None:
        if not (checkpoint_strain > 0):
            raise ValueError(f"checkpoint_strain={checkpoint_strain!r} out of range: allowed > 0")
        # a multiple of the sampling interval, so that the samples of a resumed run line up
        k = max(1, round(checkpoint_strain / (p.rate * p.dt) / p.sample_every))
        every = k * p.sample_every
    files = dict(
        samples_file=str(wd / "samples.txt"),
        final_data=str(wd / "final.data"),
        pair=pair,
        extra_vars=extra,
        checkpoint_every=every,
        ckpt_prefix=str(wd / "ckpt"),
        outputs=tuple(outputs),
        movie_file=str(wd / "movie.dump"),
    )
    scene = {"pair": pair, "outputs": sorted(outputs)}
    ok = False
    try:
        resumed = _resume_point(wd, p, scene) if resume else None
        if resumed is not None and resumed[2].get("start_sha256", "") != (
            "" if start is None else start.sha256()
        ):
            resumed = None  # the checkpoints belong to a run from another start state: start afresh
        if resumed is None:
            for f in wd.glob("ckpt*"):
                f.unlink()
            dstart = deck_start(start, wd / "start.data")
            d = deck.render(p, dstart, **files)
            _atomic_text(
                wd / "state.json",
                json.dumps(
                    {
                        "params": p.as_dict(),
                        "schedule": [[s.n, s.flip, s.checkpoint] for s in d.schedule],
                        "Lx": dstart.Lx if start is not None else p.L,
                        "Ly": dstart.Ly if start is not None else p.L,
                        "strain0": 0.0 if start is None else start.strain,
                        "deck_sha256": d.sha256,
                        "start": "random" if start is None else "config",
                        "start_sha256": "" if start is None else start.sha256(),
                        "resumes": [],
                        "scene": scene,
                    }
                ),
            )
            strain0 = 0.0 if start is None else start.strain
            state = json.loads((wd / "state.json").read_text())
            (wd / "deck.orig.lmp").write_text(d.text)
        else:
            seg, step, state = resumed
            _truncate_samples(wd / "samples.txt", step)
            sched = tuple(deck.Segment(*x) for x in state["schedule"])
            rs = deck.RestartStart(
                str(wd / f"ckpt.{seg}.restart"),
                sched,
                seg,
                state["Lx"],
                state["Ly"],
                state["strain0"],
            )
            d = deck.render(p, rs, **files)
            state["resumes"].append(step)
            _atomic_text(wd / "state.json", json.dumps(state))
            strain0 = state["strain0"]
        (wd / "deck.lmp").write_text(d.text)
        t0, c0 = time.time(), time.process_time()
        _execute(wd, p, strain0, progress, cmdargs, ranks)
        wall, cpu = time.time() - t0, time.process_time() - c0
        series = parse_samples((wd / "samples.txt").read_text())
        _check_samples(series)
        _check_complete(series, p, strain0)
        final = read_data((wd / "final.data").read_text(), {1: M_SMALL, 2: p.m_big})
        # the end of the run, not of the last sample (they differ when nsteps % sample_every != 0)
        final = Config(**{**final.__dict__, "strain": strain0 + p.nsteps * p.rate * p.dt})
        summary = summarize(series, p)
        record = (wd / "deck.orig.lmp").read_text()  # the deck of the run as planned
        meta = {
            "package_version": __version__,
            "lammps_version": lammps_version(),
            "deck_sha256": state["deck_sha256"],
            "wall_seconds": wall,
            "cpu_seconds": cpu if ranks == 1 else float("nan"),
            # this leg only: a resumed run ran the steps after its checkpoint
            "atom_steps_per_second": p.N
            * (p.nsteps - (state["resumes"][-1] if state["resumes"] else 0))
            / wall
            if wall > 0
            else float("nan"),
            "start": state["start"],
            "pair": pair,
            "ranks": ranks,
            "resumed_at_steps": json.dumps(state["resumes"]),
            "start_sha256": state.get("start_sha256", ""),
            "final_sha256": final.sha256(),
            "status": "done",
        }
        res = Result(p, series, summary, final, record, None, meta)
        if outdir is not None:
            res.path = store.write_run(
                outdir / f"{p.name}.h5", p, series, final, record, summary, meta
            )
        if "movie" in outputs and outdir is not None and (wd / "movie.dump").exists():
            shutil.copyfile(wd / "movie.dump", outdir / f"{p.name}.movie.dump")
        ok = True
        return res
    finally:
        if not keep_workdir and (ok or not persistent):
            shutil.rmtree(wd, ignore_errors=True)


def deck_start(start: Config | None, data_path: Path) -> deck.RandomStart | deck.DataStart:
    """The deck's start for a configuration: a random start for None, else the configuration
    written as a LAMMPS data file at data_path (with its box, tilt and accumulated strain)."""
    if start is None:
        return deck.RandomStart()
    Path(data_path).write_text(write_data(start))
    return deck.DataStart(str(data_path), start.Lx, start.Ly, start.xy, start.strain)


def _check_start(p: Params, start: Config) -> None:
    if start.N != p.N:
        raise ValueError(f"start state has N={start.N}, parameters say N={p.N}")
    phi = packing_fraction(p.N, (start.Lx * start.Ly) ** 0.5, p.size_ratio)
    if abs(phi / p.phi - 1) > 1e-9:
        raise ValueError(
            f"start state has phi={phi:.9g} (from its box), parameters say phi={p.phi!r}"
        )


def _atomic_text(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _resume_point(wd: Path, p: Params, scene: dict):
    """(segment, step, state) of the newest complete checkpoint of this run in wd, or None."""
    try:
        state = json.loads((wd / "state.json").read_text())
    except (OSError, ValueError):
        return None
    if state.get("params") != p.as_dict() or state.get("scene") != scene:
        return None  # another state point or another scene (pair, outputs): start afresh
    try:
        lines = (wd / "ckpt.log").read_text().splitlines()
    except OSError:
        return None
    for ln in reversed(lines):
        parts = ln.split()
        if (
            len(parts) == 3
            and parts[0] == "checkpoint"
            and (wd / f"ckpt.{parts[1]}.restart").is_file()
        ):
            return int(parts[1]), int(parts[2]), state
    return None


def _truncate_samples(path: Path, step: int) -> None:
    """Keep the sample rows up to and including ``step`` (a resumed run appends the rest)."""
    keep = []
    for ln in path.read_text().splitlines(keepends=True):
        if ln.startswith("#"):
            keep.append(ln)
            continue
        parts = ln.split()
        if (
            len(parts) >= len(store.REQUIRED_COLUMNS)
            and ln.endswith("\n")
            and float(parts[0]) <= step
        ):
            keep.append(ln)
    _atomic_text(path, "".join(keep))


def _writable(d: Path) -> bool:
    try:
        with tempfile.NamedTemporaryFile(dir=d):
            return True
    except OSError:
        return False


def _embedded_lammps(log: Path, cmdargs=()):
    """An in-process LAMMPS (one rank) logging to ``log``, quiet on screen."""
    ensure_libmpi()
    from lammps import lammps

    return lammps(cmdargs=["-log", str(log), "-screen", "none", "-nocite", *cmdargs])


def _execute(wd: Path, p: Params, strain0: float, progress: bool, cmdargs, ranks: int = 1) -> None:
    """Run wd/deck.lmp: embedded (one rank) or under mpiexec with the wheel's lmp (ranks > 1)."""
    log = wd / "log.lammps"
    bar = _Progress(wd / "samples.txt", p, strain0) if progress else None
    if bar:
        bar.start()
    try:
        if ranks == 1:
            lmp = _embedded_lammps(log, cmdargs)
            err: list[BaseException] = []

            def work():
                try:
                    lmp.file(str(wd / "deck.lmp"))
                except Exception as e:  # LAMMPS errors arrive as plain Exceptions
                    err.append(e)

            # LAMMPS runs in a thread so that this (main) thread still takes SIGINT/SIGTERM: a
            # signal interrupts the wait; the checkpoints already written stay for a resume
            th = threading.Thread(target=work, daemon=True)
            th.start()
            while th.is_alive():
                th.join(0.2)
            lmp.close()
            if err:
                tail = log.read_text(errors="replace")[-4000:] if log.exists() else ""
                raise _classify(str(err[0]), tail) from err[0]
        else:
            _execute_mpi(wd, ranks, cmdargs)
    finally:
        if bar:
            bar.stop.set()
            bar.join()


def _execute_mpi(wd: Path, ranks: int, cmdargs) -> None:
    import subprocess

    b = mpich_bin()
    lmp = Path(sys.executable).parent / "lmp"
    if b is None or not lmp.exists():
        raise RunFailed(
            "mpi", None, "ranks > 1 needs the mpich wheel's mpiexec and the lammps wheel's lmp"
        )
    log = wd / "log.lammps"
    cmd = [
        str(b / "mpiexec"),
        "-n",
        str(ranks),
        str(lmp),
        "-in",
        "deck.lmp",
        "-log",
        str(log),
        "-screen",
        "none",
        "-nocite",
        *cmdargs,
    ]
    r = subprocess.run(cmd, cwd=wd, capture_output=True, text=True, env=env_for_mpiexec())
    tail = log.read_text(errors="replace")[-4000:] if log.exists() else ""
    if r.returncode != 0 or "ERROR" in tail:
        msg = next(
            (ln for ln in (tail + r.stdout + r.stderr).splitlines() if "ERROR" in ln),
            r.stderr[-500:],
        )
        raise _classify(msg, tail)


def choose_pair(pair: str = "auto") -> tuple[str, dict]:
    """(deck pair block, extra deck variables) for a formulation name; see run()."""
    if pair == "auto":
        try:
            from . import plugin
        except ImportError:
            return "harmonic", {}
        choose = getattr(plugin, "choose", None)
        return choose() if choose is not None else ("harmonic", {})
    if pair not in deck.PAIR_BLOCKS:
        raise ValueError(
            f"pair={pair!r} unknown: allowed 'auto' or one of {sorted(deck.PAIR_BLOCKS)}"
        )
    if pair == "harmonic":
        return "harmonic", {}
    from . import plugin

    return plugin.deck_options(pair)


@contextmanager
def engine(
    p: Params,
    start: Config | None,
    wd: str | Path,
    cmdargs: tuple[str, ...] = (),
    pair: str = "harmonic",
    outputs: tuple[str, ...] = deck.DEFAULT_OUTPUTS,
):
    """An embedded LAMMPS with the deck's setup done (model, box, start, sampling, watchdogs) and
    no step run yet; for tests and cross-checks that drive steps themselves. Closed on exit."""
    wd = Path(wd)
    dstart = deck_start(start, wd / "start.data")
    pair, extra = choose_pair(pair)
    d = deck.render(
        p,
        dstart,
        samples_file=str(wd / "samples.txt"),
        final_data=str(wd / "final.data"),
        pair=pair,
        extra_vars=extra,
        outputs=outputs,
    )
    lmp = _embedded_lammps(wd / "log.lammps", cmdargs)
    try:
        lmp.commands_string(d.setup)
        yield lmp
    finally:
        lmp.close()


def snapshot(lmp) -> dict[str, np.ndarray]:
    """Per-atom arrays of a running engine, sorted by atom id: id, type, radius, mass, x, v, f (2D)."""
    n = int(lmp.extract_global("nlocal"))
    ids = np.array(lmp.numpy.extract_atom("id", nelem=n), dtype=np.int64).copy()
    order = np.argsort(ids)
    out = {"id": ids[order]}
    for name in ("type", "radius", "rmass"):
        out[name] = np.array(lmp.numpy.extract_atom(name, nelem=n)).copy()[order]
    for name in ("x", "v", "f"):
        out[name] = np.array(lmp.numpy.extract_atom(name, nelem=n, dim=3))[:, :2].copy()[order]
    lo, hi, xy, _yz, _xz, _per, _chg = lmp.extract_box()
    out["box"] = np.array([hi[0] - lo[0], hi[1] - lo[1], xy, lo[0], lo[1]])
    return out


def _classify(msg: str, tail: str) -> RunFailed:
    text = msg + "\n" + tail
    m = _HALT.search(text)
    if m:
        check = {
            "watch_nan": "non-finite",
            "watch_ke": "kinetic-energy",
            "watch_overlap": "overlap",
        }
        return RunFailed(check.get(m.group(1), m.group(1)), int(m.group(2)), msg.strip(), tail)
    m = _LOST.search(text)
    if m:
        return RunFailed("lost-atoms", None, msg.strip(), tail)
    return RunFailed("lammps-error", None, msg.strip(), tail)
