"""The engine: the only module that imports lammps (with the plugin's build, engine/plugin).

``engine()`` is an embedded LAMMPS with a deck's setup done; ``run(params)`` composes one run:
prepare the deck in a work folder (store.WorkFolder: fresh, or resumed from a checkpoint), execute
it (embedded, or under mpiexec for several ranks) while the deck's fix halt watchdogs watch it,
and collect the raw samples, checked and reduced by samples.py, and the end state. Engine errors
become RunFailed (errors.py). Every file of a run is named by its store.WorkFolder. Storing the
result is the caller's: campaign.protocol for the sweep, the CLI and ``bagnoldwf.run(out=)``.

(About 510 lines: the embedded and the mpiexec paths, the progress thread and the LAMMPS error
classification all touch the engine, which no other module may import.)
"""

from __future__ import annotations

import importlib.metadata as _md
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import deck, resources, samples, scene, store
from ..configuration import Config, read_data, write_data
from ..errors import RunFailed
from ..model import M_SMALL, Params, packing_fraction
from ..options import DEFAULT_OUTPUTS, RunOptions
from . import plugin
from .mpi import ensure_libmpi, env_for_mpiexec, mpich_bin

#: how far (a fraction of the box's side) a start state's disk may lie outside its box before it
#: is refused (check_start): the round-off of a wrap is ~1e-16 of it
START_BOX_TOL = 1e-6
_HALT = re.compile(r"Fix halt condition for fix-id (\w+) met on step (\d+)")
_LOST = re.compile(r"Lost atoms: original (\d+) current (\d+)")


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


class _Progress(threading.Thread):
    """Reads the growing sample file and prints strain done, speed and time left to stderr."""

    #: seconds between the lines written to a file or a pipe (a terminal gets one live line)
    LOG_EVERY = 30.0

    def __init__(
        self, path: Path, p: Params, strain0: float, stream=None, every: float | None = None
    ):
        super().__init__(daemon=True)
        self.path, self.p, self.strain0 = path, p, strain0
        self.stream = stream if stream is not None else sys.stderr
        self.every = self.LOG_EVERY if every is None else every
        self.poll_s = min(1.0, self.every) if self.every > 0 else 0.05
        self.stop = threading.Event()
        self.t0 = time.monotonic()

    def _last_strain(self) -> float | None:
        s = samples.last_strain(self.path)
        return None if s is None else s - self.strain0

    def _line(self, done: float) -> str:
        el = time.monotonic() - self.t0
        frac = min(1.0, done / self.p.strain)
        speed = done / el if el > 0 else 0.0
        left = (self.p.strain - done) / speed if speed > 0 else float("inf")
        eta = time.strftime("%H:%M:%S", time.gmtime(left)) if math.isfinite(left) else "--:--:--"
        return f"  strain {done:9.4f}/{self.p.strain:g} ({frac:6.1%})  {speed:.3g} strain/s  left {eta}"

    def run(self):
        # a terminal gets one line rewritten in place (\r); a file or a pipe gets whole lines,
        # one per `every` seconds and a last one at the end, never a carriage return
        tty = is_terminal(self.stream)
        last_t, last_done, width = -math.inf, None, 0
        while True:
            stopping = self.stop.wait(self.poll_s)
            done = self._last_strain()
            if done is not None and done != last_done:
                now = time.monotonic()
                if tty:
                    line = self._line(done)
                    self.stream.write("\r" + line.ljust(width))
                    width = len(line)
                    self.stream.flush()
                elif stopping or now - last_t >= self.every:
                    self.stream.write(self._line(done) + "\n")
                    self.stream.flush()
                    last_t, last_done = now, done
                if tty:
                    last_done = done
            if stopping:
                break
        if tty and width:
            self.stream.write("\n")
            self.stream.flush()


def is_terminal(stream) -> bool:
    """Whether a progress stream is a terminal (a live line) rather than a file or a pipe."""
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):  # no isatty, or a closed stream
        return False


def _tempdir(near: Path | None) -> Path:
    """A temporary work folder, next to ``near`` if given (any path: a deck never holds it)."""
    return Path(tempfile.mkdtemp(prefix="bagnoldwf-", dir=near))


def start_from(path: str | Path) -> Config:
    """The end state stored in an earlier run file (for --from)."""
    return store.read_final(path)


def run(
    p: Params,
    start: Config | str | Path | None = None,
    *,
    options: RunOptions | None = None,
    workdir: str | Path | None = None,
    resume: bool = False,
    progress: bool = False,
    keep_workdir: bool = False,
    cmdargs: tuple[str, ...] = (),
    **option_fields,
) -> Result:
    """Simulate one state point: prepare the deck, execute it, collect the samples and end state.

    start: None (random start) or the end state of an earlier run (a Config or its run file).
    options: the RunOptions (pair formulation, outputs, checkpoint strain, ranks), or its fields
    as keywords (``pair="harmonic"``). "auto" pair takes the compiled plugin pair style where it
    is available and the stock exact formulation otherwise; outputs change what is recorded,
    never the trajectory.
    workdir: a persistent work folder (store.WorkFolder), checkpointed every
    options.checkpoint_strain and left for the caller (store.Campaign removes it once the result
    is stored); without one, a temporary folder and no checkpoints. resume: continue from the
    newest complete checkpoint of the same run in workdir, if there is one. The result is not
    stored: campaign.protocol.run_point stores it in a campaign store.
    """
    opts = options if options is not None else RunOptions(**option_fields)
    p.check_summarizable()
    resources.check(p.N, opts.ranks, area=p.L**2, phi=p.phi)  # before LAMMPS allocates it
    if isinstance(start, (str, Path)):
        start = start_from(start)
    if start is not None:
        check_start(p, start)
    wf = store.WorkFolder(workdir if workdir is not None else _tempdir(None))
    wf.path.mkdir(parents=True, exist_ok=True)
    try:
        leg = _prepare(wf, p, start, opts, resume, checkpoints=workdir is not None)
        t0, c0 = time.time(), time.process_time()
        _execute(wf, p, leg.strain0, progress, cmdargs, opts.ranks)
        wall, cpu = time.time() - t0, time.process_time() - c0
        return _collect(wf, p, leg, opts, wall, cpu)
    finally:
        if workdir is None and not keep_workdir:
            shutil.rmtree(wf.path, ignore_errors=True)


def copy_movie(wf: store.WorkFolder, run_file: Path) -> None:
    """A "movie" output's dump, copied beside the run file as <name>.movie.dump."""
    if wf.movie.exists():
        shutil.copyfile(wf.movie, run_file.with_suffix(".movie.dump"))


@dataclass(frozen=True)
class _Leg:
    """One execution of a run's deck in its work folder: from the start or from a checkpoint."""

    state: dict  #: the run's state.json (schedule, box, start, resumes, scene)
    strain0: float  #: accumulated strain at the start of the run (not of the leg)


def _prepare(wf, p: Params, start, opts: RunOptions, resume: bool, checkpoints: bool) -> _Leg:
    """Write the deck of this leg into the work folder: the run from its start, or from its
    newest checkpoint when resuming one of the same run (parameters, scene and start state)."""
    # the deck names its files relative to the work folder, where LAMMPS runs (_execute): the
    # folder's path, whatever characters it has, never enters the deck's text
    files = wf.deck_files(plugin_library(opts.pair, p), checkpoints)
    pair = deck.resolve_pair(opts.pair, p, files.plugin_lib)
    setup = {"pair": pair, "outputs": sorted(opts.outputs)}  # state.json's "scene"
    scale = start_scale(start, p, opts)
    if scale != 1.0:  # part of what a checkpoint must match to be resumed
        setup["start_velocity_scale"] = scale
    # the stored end state the run starts from: a chain's links are checked by this hash
    sha = "" if start is None else start.sha256()
    resumed = wf.resume_point(p.as_dict(), setup, sha) if resume else None
    if resumed is None:
        wf.clear_checkpoints()
        if scale != 1.0:
            start = start.with_velocities_scaled(scale)
        dstart = deck_start(start, wf.start_data, wf.start_data.name)
        d = deck.render(p, opts, dstart, files)
        state = wf.write_state(
            {
                "params": p.as_dict(),
                "schedule": [[s.n, s.flip, s.checkpoint] for s in d.schedule],
                "Lx": dstart.Lx if start is not None else p.L,
                "Ly": dstart.Ly if start is not None else p.L,
                "strain0": 0.0 if start is None else start.strain,
                "deck_sha256": d.sha256,
                "start": "random" if start is None else "config",
                "start_sha256": sha,
                "resumes": [],
                "scene": setup,
            }
        )
        store.atomic_write(wf.deck_orig, d.text)
    else:
        seg, step, state = resumed
        wf.cut_samples(step)
        sched = tuple(deck.Segment(*x) for x in state["schedule"])
        rs = deck.RestartStart(
            wf.restart(seg).name, sched, seg, state["Lx"], state["Ly"], state["strain0"]
        )
        d = deck.render(p, opts, rs, files)
        state = wf.write_state({**state, "resumes": [*state["resumes"], step]})
    store.atomic_write(wf.deck, d.text)
    return _Leg(state, state["strain0"])


def _collect(wf, p: Params, leg: _Leg, opts: RunOptions, wall: float, cpu: float) -> Result:
    """The Result of an executed leg: checked samples, the summary, the end state, metadata."""
    series = samples.parse(wf.samples.read_text())
    samples.check_finite(series)
    samples.check_complete(series, p, leg.strain0)
    final = read_data(wf.final.read_text(), {1: M_SMALL, 2: p.m_big})
    # the end of the run, not of the last sample (they differ when nsteps % sample_every != 0)
    final = Config(**{**final.__dict__, "strain": leg.strain0 + p.nsteps * p.rate * p.dt})
    state = leg.state
    # this leg only: a resumed run ran the steps after its checkpoint
    steps = p.nsteps - (state["resumes"][-1] if state["resumes"] else 0)
    meta = {
        "package_version": _md.version("bagnoldwf"),
        "lammps_version": lammps_version(),
        "deck_sha256": state["deck_sha256"],
        "wall_seconds": wall,
        "cpu_seconds": cpu if opts.ranks == 1 else float("nan"),
        "atom_steps_per_second": p.N * steps / wall if wall > 0 else float("nan"),
        "start": state["start"],
        "pair": state["scene"]["pair"],
        "ranks": opts.ranks,
        "resumed_at_steps": json.dumps(state["resumes"]),
        "start_sha256": state.get("start_sha256", ""),
        "start_velocity_scale": float(state["scene"].get("start_velocity_scale", 1.0)),
        "final_sha256": final.sha256(),
        "status": "done",
    }
    record = wf.deck_orig.read_text()  # the deck of the run as planned
    return Result(p, series, samples.summarize(series, p), final, record, None, meta)


def start_scale(start: Config | None, p: Params, opts: RunOptions) -> float:
    """The factor a run multiplies its start's velocities by: rate / r0 for an end state sheared
    at r0 != rate with ``start_velocities="scaled"``, else 1.

    A state sheared at r0 carries the streaming profile r0 y and velocity fluctuations of order
    r0 d; sheared at a smaller rate it must shed that kinetic energy first. Near and above phi_J
    the contacts do so within a small strain; in a dilute flow only the collisions do, slowly:
    at N = 1024, phi = 0.78, from the end state at 3e-4, B_p = p/rate^2 at 1e-4 was 70 +- 17 over
    strain 4 with the velocities kept, 29.9 +- 0.8 scaled, against 29 from a random start and
    30 at 1e-3 (a rate-independent Bagnold coefficient). In the Bagnold regime every velocity
    scales with the rate, so the scaled state is the new rate's steady state to leading order.
    """
    if start is None or opts.start_velocities == "kept" or start.rate is None:
        return 1.0
    return 1.0 if start.rate == p.rate else float(p.rate / start.rate)


def deck_start(
    start: Config | None, data_path: Path, name: str | None = None
) -> deck.RandomStart | deck.DataStart:
    """The deck's start for a configuration: a random start for None, else the configuration
    written as a LAMMPS data file at data_path (with its box, tilt and accumulated strain); the
    deck reads it as ``name`` (default: data_path), e.g. relative to the folder LAMMPS runs in."""
    if start is None:
        return deck.RandomStart()
    store.atomic_write(data_path, write_data(start))
    deck_name = str(data_path) if name is None else name
    return deck.DataStart(deck_name, start.Lx, start.Ly, start.xy, start.strain)


def check_start(p: Params, start: Config) -> None:
    """Refuse (ValueError) a start state whose N or box does not fit the parameters, or with a
    disk outside its box (a stored end state is wrapped into it: anything else is garbage that
    LAMMPS would spin on)."""
    if start.N != p.N:
        raise ValueError(f"start state has N={start.N}, parameters say N={p.N}")
    x, y = start.pos[:, 0], start.pos[:, 1]
    tol = START_BOX_TOL * max(start.Lx, start.Ly)
    lo, hi = min(0.0, start.xy) - tol, start.Lx + max(0.0, start.xy) + tol
    out = ~((y >= -tol) & (y <= start.Ly + tol) & (x >= lo) & (x <= hi))
    if out.any():
        i = int(np.argmax(out))
        raise ValueError(
            f"start state has {int(out.sum())} disks outside its box (Lx={start.Lx:.6g}, "
            f"Ly={start.Ly:.6g}, xy={start.xy:.6g}), e.g. id {int(start.ids[i])} at "
            f"({x[i]:.6g}, {y[i]:.6g})"
        )
    phi = packing_fraction(p.N, (start.Lx * start.Ly) ** 0.5, p.size_ratio)
    # at constant pressure the box is the start's own (phi is measured, Params.phi names the start)
    if p.ensemble == "volume" and abs(phi / p.phi - 1) > 1e-9:
        raise ValueError(
            f"start state has phi={phi:.9g} (from its box), parameters say phi={p.phi!r}"
        )


def _embedded_lammps(log: Path, cmdargs=()):
    """An in-process LAMMPS (one rank) logging to ``log``, quiet on screen."""
    ensure_libmpi()
    from lammps import lammps

    return lammps(cmdargs=["-log", str(log), "-screen", "none", "-nocite", *cmdargs])


def _execute(
    wf: store.WorkFolder, p: Params, strain0: float, progress: bool, cmdargs, ranks: int = 1
) -> None:
    """Run the work folder's deck: embedded (one rank) or under mpiexec with the wheel's lmp."""
    bar = _Progress(wf.samples, p, strain0) if progress else None
    if bar:
        bar.start()
    try:
        if ranks == 1:
            _execute_embedded(wf, cmdargs)
        else:
            execute_mpi(wf, ranks, cmdargs)
    finally:
        if bar:
            bar.stop.set()
            bar.join()


def _execute_embedded(wf: store.WorkFolder, cmdargs) -> None:
    lmp = _embedded_lammps(wf.log, cmdargs)
    err: list[BaseException] = []

    done = threading.Event()

    def work():
        try:
            lmp.file(wf.deck.name)
        except Exception as e:  # LAMMPS errors arrive as plain Exceptions
            err.append(e)
        finally:
            done.set()

    # LAMMPS runs in a thread so that this (main) thread still takes SIGINT/SIGTERM: a signal
    # interrupts the wait; the checkpoints already written stay for a resume
    th = threading.Thread(target=work, daemon=True, name=LAMMPS_THREAD)
    with _in_folder(wf.path, done) as launch:
        launch(th)
        while th.is_alive():
            th.join(0.2)
    lmp.close()
    if err:
        tail = wf.log.read_text(errors="replace")[-4000:] if wf.log.exists() else ""
        raise _classify(str(err[0]), tail) from err[0]


#: the name of the thread an embedded LAMMPS runs in (the test suite waits for one left running)
LAMMPS_THREAD = "bagnoldwf-lammps"
#: an embedded LAMMPS opens the deck's files relative to the process's working directory, which
#: is one per process: embedded runs in threads of one process take turns
_CWD_LOCK = threading.Lock()


@contextmanager
def _in_folder(wd: Path, done: threading.Event):
    """The process's working directory is ``wd`` while the embedded LAMMPS runs: the body starts
    its thread with the ``launch`` it is given, and the thread sets ``done`` when LAMMPS has
    returned. The directory is restored when no thread was launched or ``done`` is set; a run
    left behind by an interruption (SIGINT, SIGTERM) keeps it, so that LAMMPS never writes its
    files into the caller's folder. ``is_alive`` cannot decide it: a signal that interrupts
    ``Thread.join`` makes CPython mark the thread stopped while it runs on (threading's
    ``_wait_for_tstate_lock``, the bpo-45274 branch), and one inside ``Thread.start`` comes before
    the thread reports itself started; so a launch counts from before ``start``, and the end is
    the thread's own ``done``."""
    launched: list[threading.Thread] = []

    def launch(th: threading.Thread) -> None:
        launched.append(th)
        th.start()

    with _CWD_LOCK:
        old = os.getcwd()
        os.chdir(wd)
        try:
            yield launch
        finally:
            if not launched or done.is_set():
                os.chdir(old)


def execute_mpi(wf: store.WorkFolder, ranks: int, cmdargs=()) -> None:
    """Run the work folder's deck under the mpich wheel's mpiexec with ``ranks`` ranks of the
    lammps wheel's lmp; RunFailed for a failed launch or a LAMMPS error in the log."""
    b = mpich_bin()
    lmp = Path(sys.executable).parent / "lmp"
    if b is None or not lmp.exists():
        raise RunFailed(
            "mpi", None, "ranks > 1 needs the mpich wheel's mpiexec and the lammps wheel's lmp"
        )
    cmd = [
        str(b / "mpiexec"),
        "-n",
        str(ranks),
        str(lmp),
        "-in",
        wf.deck.name,
        "-log",
        wf.log.name,
        "-screen",
        "none",
        "-nocite",
        *cmdargs,
    ]
    r = subprocess.run(cmd, cwd=wf.path, capture_output=True, text=True, env=env_for_mpiexec())
    tail = wf.log.read_text(errors="replace")[-4000:] if wf.log.exists() else ""
    if r.returncode != 0 or "ERROR" in tail:
        msg = next(
            (ln for ln in (tail + r.stdout + r.stderr).splitlines() if "ERROR" in ln),
            r.stderr[-500:],
        )
        raise _classify(msg, tail)


def plugin_library(pair: str = "auto", p: Params | None = None) -> str | None:
    """The compiled plugin library a run with this formulation name gets (building it once),
    or None for the stock deck. "auto" falls back to the stock deck, after a one-line notice,
    where the plugin cannot be built or the scene cannot use it (scene.stock_only); an explicit
    "plugin" never falls back (plugin.PluginUnavailable)."""
    if pair == "harmonic" or (pair == "auto" and p is not None and scene.stock_only(p)):
        return None
    if pair == "auto":
        return plugin.choose()
    if pair != "plugin":
        deck.resolve_pair(pair)  # a name that is no formulation: DeckError, naming the allowed ones
    return str(plugin.library_path())


def resolve_pair(pair: str = "auto", p: Params | None = None) -> str:
    """The contact-force block a run with this formulation name uses here ("auto": the plugin
    where it builds, else "harmonic")."""
    return deck.resolve_pair(pair, p, plugin_library(pair, p))


@contextmanager
def engine(
    p: Params,
    start: Config | None,
    wd: str | Path,
    cmdargs: tuple[str, ...] = (),
    pair: str = "harmonic",
    outputs: tuple[str, ...] = DEFAULT_OUTPUTS,
):
    """An embedded LAMMPS with the deck's setup done (model, box, start, sampling, watchdogs) and
    no step run yet, its files in the work folder ``wd``; for tests and cross-checks that drive
    steps themselves. Closed on exit."""
    wf = store.WorkFolder(wd)
    opts = RunOptions(pair=pair, outputs=outputs)
    dstart = deck_start(start, wf.start_data)
    files = wf.deck_files(plugin_library(pair, p), absolute=True)
    d = deck.render(p, opts, dstart, files)
    lmp = _embedded_lammps(wf.log, cmdargs)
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
