"""Run files in HDF5 and the campaign store around them: the only module that imports h5py.

(About 540 lines: the run file's strict reader and writer, atomic_write and the store's layout,
locks and work folders share one owner, so that no other module knows a path or a format.)

Every file here is written by :func:`atomic_write` (a temp file in the same folder, fsynced, then
renamed), so a reader never sees a half-written file: a kill at any moment leaves either the old
file or the new one. A campaign store (:class:`Campaign`) is one folder::

    campaign.json          the plan's record (plan.record), written when a sweep starts
    runs/<name>.h5         finished runs, never half-written
    failed/<name>.json     runs that stopped with a reason (check, step, log tail): never data
    loop/step-NNN.json     the closed loop's steps (fit, proposal, plan), sweep --adaptive
    superseded/<name>.<t>.h5   results replaced because the plan changed their state point
    work/<name>/           a run in progress or cut off: deck, samples, log, checkpoints, lock.json

``bagnoldwf run --out DIR`` is a one-point campaign in the same layout. A run file's layout (no
pickles, no object arrays, fixed dtypes, checked on read)::

    /                 attrs: format, every Params field verbatim (param_*), versions, deck_sha256,
                      summary_* (the steady-state averages), status
    /deck             the complete LAMMPS deck (UTF-8 string)
    /series/<col>     float64 time series, one sample per row (samples.REQUIRED, plus the outputs' columns)
    /final/...        end state: ids, types, diameters, masses (N,), pos, vel (N, 2); attrs Lx Ly xy strain
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import stat
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

from . import samples
from .config import Config, ConfigError
from .model import Params

FORMAT = "bagnoldwf-run-1"
FINAL_FIELDS = {
    "ids": ("i", 1),
    "types": ("i", 1),
    "diameters": ("f", 1),
    "masses": ("f", 1),
    "pos": ("f", 2),
    "vel": ("f", 2),
}


class StoreError(ValueError):
    """A run file that is missing, truncated, foreign or malformed; the message says what."""


def atomic_write(path: str | Path, data: str | bytes | None = None, *, writer=None) -> Path:
    """Write ``data`` (text or bytes), or call ``writer(tmp_path)``, into a temp file next to
    ``path``; fsync it and rename it over ``path``. A failure removes the temp file."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp = Path(tmp)
    try:
        if writer is not None:
            writer(tmp)
        else:
            tmp.write_bytes(data.encode() if isinstance(data, str) else data)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def write_run(
    path: str | Path,
    params: Params,
    series: dict[str, np.ndarray],
    final: Config,
    deck: str,
    summary: dict,
    meta: dict,
) -> Path:
    """Write one complete run file atomically (temp file, fsync, rename)."""

    def write(tmp: Path) -> None:
        with h5py.File(tmp, "w") as f:
            f.attrs["format"] = FORMAT
            for k, v in params.as_dict().items():
                f.attrs[f"param_{k}"] = v
            for k, v in meta.items():
                f.attrs[k] = v
            for k, v in summary.items():
                f.attrs[f"summary_{k}"] = v
            f.attrs["summary_json"] = json.dumps(summary)
            f.create_dataset("deck", data=deck, dtype=h5py.string_dtype("utf-8"))
            _write_series(f.create_group("series"), series)
            fin = f.create_group("final")
            for name, (kind, _nd) in FINAL_FIELDS.items():
                dt = np.int64 if kind == "i" else np.float64
                fin.create_dataset(name, data=np.asarray(getattr(final, name), dtype=dt))
            for k in ("Lx", "Ly", "xy", "strain"):
                fin.attrs[k] = float(getattr(final, k))

    return atomic_write(path, writer=write)


def _write_series(g, series: dict[str, np.ndarray]) -> None:
    for col in samples.KNOWN:
        if col in series:
            g.create_dataset(col, data=np.asarray(series[col], dtype=np.float64))
        elif col in samples.REQUIRED:
            raise StoreError(f"series column {col!r} missing")


def file_kind(mode: int) -> str:
    """What a stat mode is, in words: "a directory", "a character device", "a fifo", ..."""
    kinds = (
        (stat.S_ISREG, "a file"),
        (stat.S_ISDIR, "a directory"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISFIFO, "a fifo (named pipe)"),
        (stat.S_ISSOCK, "a socket"),
    )
    return next((kind for test, kind in kinds if test(mode)), "not a regular file")


def not_a_file(path: str | Path, what: str = "run file") -> str | None:
    """Why ``path`` cannot be read as a regular file (what it is instead), or None if it can:
    missing, a dangling link, a directory, a character or block device, a fifo, a socket, or
    unreadable (permissions). Checked before opening, so a fifo never blocks the reader."""
    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        if os.path.islink(path):
            return f"{what} {path} is a link to {os.readlink(path)}, which does not exist"
        return f"{what} {path} does not exist"
    except NotADirectoryError:
        return f"{what} {path} does not exist (a part of the path is a file, not a folder)"
    except OSError as e:
        return f"{what} {path} cannot be examined: {e.strerror or e}"
    if not stat.S_ISREG(st.st_mode):
        return f"{what} {path} is {file_kind(st.st_mode)}, not a file"
    if not os.access(path, os.R_OK):
        return f"{what} {path} is not readable (permission denied)"
    return None


def _open(path: str | Path) -> h5py.File:
    path = Path(path)
    why = not_a_file(path)
    if why is not None:
        raise StoreError(why)
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise StoreError(f"{path} is not a readable HDF5 file (truncated or foreign): {e}") from e
    if f.attrs.get("format") != FORMAT:
        f.close()
        raise StoreError(f"{path} is not a bagnoldwf run file (no format={FORMAT!r} attribute)")
    return f


def read_params(path: str | Path) -> Params:
    with _open(path) as f:
        d = {k[len("param_") :]: f.attrs[k] for k in f.attrs if k.startswith("param_")}
    try:
        return Params.from_dict(d)
    except (TypeError, ValueError) as e:
        raise StoreError(f"{path}: stored parameters invalid: {e}") from e


def _dataset(g, name: str, kind: str, ndim2: int, n: int | None, where: str) -> np.ndarray:
    if name not in g:
        raise StoreError(f"{where}: dataset {name!r} missing")
    d = g[name]
    if not isinstance(d, h5py.Dataset) or d.dtype.kind not in ("f" if kind == "f" else "iu"):
        raise StoreError(
            f"{where}: dataset {name!r} has dtype {getattr(d, 'dtype', '?')}, "
            f"expected {'float' if kind == 'f' else 'integer'}"
        )
    shape = (n,) if ndim2 == 1 else (n, 2)
    if n is not None and d.shape != shape:
        raise StoreError(f"{where}: dataset {name!r} has shape {d.shape}, expected {shape}")
    try:
        return d[()]
    except OSError as e:
        raise StoreError(f"{where}: dataset {name!r} unreadable (truncated file?): {e}") from e


def _rate_attr(v) -> float | None:
    """The rate the end state was sheared at, if the run file holds a plain positive number (only
    the end state's typed arrays are trusted from a file: anything else is unknown, None)."""
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        return None
    return float(v) if np.isfinite(v) and v > 0 else None


def read_final(path: str | Path) -> Config:
    """The end state of a run, checked for shapes, dtypes and consistency."""
    with _open(path) as f:
        if "final" not in f:
            raise StoreError(f"{path}: group 'final' missing")
        g = f["final"]
        extra = set(g) - set(FINAL_FIELDS)
        if extra:
            raise StoreError(f"{path}: unexpected datasets in /final: {sorted(extra)}")
        n = g["ids"].shape[0] if "ids" in g and len(g["ids"].shape) == 1 else None
        if n is None:
            raise StoreError(f"{path}: /final/ids missing or not one-dimensional")
        arrs = {
            k: _dataset(g, k, kind, nd, n, f"{path}:/final")
            for k, (kind, nd) in FINAL_FIELDS.items()
        }
        try:
            box = {k: float(g.attrs[k]) for k in ("Lx", "Ly", "xy", "strain")}
        except KeyError as e:
            raise StoreError(f"{path}: /final attribute {e} missing") from e
        rate = _rate_attr(f.attrs.get("param_rate"))
    try:
        return Config(**arrs, **box, rate=rate)
    except ConfigError as e:
        raise StoreError(f"{path}: end state invalid: {e}") from e


def read_series(path: str | Path) -> dict[str, np.ndarray]:
    with _open(path) as f:
        if "series" not in f:
            raise StoreError(f"{path}: group 'series' missing")
        g = f["series"]
        n = g["step"].shape[0] if "step" in g else None
        extra = set(g) - set(samples.KNOWN)
        if extra:
            raise StoreError(f"{path}: unexpected datasets in /series: {sorted(extra)}")
        cols = [c for c in samples.KNOWN if c in samples.REQUIRED or c in g]
        return {c: _dataset(g, c, "f", 1, n, f"{path}:/series") for c in cols}


def write_result(path: str | Path, res) -> Path:
    """Write a runner.Result as a run file (see write_run)."""
    return write_run(path, res.params, res.columns, res.final, res.deck, res.summary, res.meta)


def read_summary(path: str | Path) -> dict:
    with _open(path) as f:
        return json.loads(f.attrs["summary_json"])


def read_attrs(path: str | Path) -> dict:
    with _open(path) as f:
        return {k: (v.item() if hasattr(v, "item") else v) for k, v in f.attrs.items()}


def read_deck(path: str | Path) -> str:
    with _open(path) as f:
        return f["deck"][()].decode()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _read_json(path: Path, default: dict) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return default


class Campaign:
    """A campaign store (the layout in this module's docstring): the one owner of its paths,
    run states, locks, failure records, superseded results and work folders."""

    RECORD = "campaign.json"

    def __init__(self, root: str | Path):
        self.root = Path(root)

    # paths --------------------------------------------------------------------------------------
    def run_file(self, name: str) -> Path:
        return self.root / "runs" / f"{name}.h5"

    def work(self, name: str) -> Path:
        """The work folder of a run (deck, samples, log, checkpoints, lock)."""
        return self.root / "work" / name

    def failure_file(self, name: str) -> Path:
        return self.root / "failed" / f"{name}.json"

    def run_files(self) -> list[Path]:
        return sorted((self.root / "runs").glob("*.h5"))

    def is_store(self) -> bool:
        return (self.root / self.RECORD).exists() or (self.root / "runs").is_dir()

    # the store as a whole -----------------------------------------------------------------------
    def prepare(self) -> None:
        """Create the store (runs/ at least) and check that it is writable (OSError if not)."""
        try:
            mode = os.stat(self.root).st_mode
        except OSError:
            mode = None  # absent (created below) or unreachable (mkdir says why)
        if mode is not None and not stat.S_ISDIR(mode):
            raise OSError(f"campaign folder {self.root} is {file_kind(mode)}, not a folder")
        try:
            (self.root / "runs").mkdir(parents=True, exist_ok=True)
            probe = self.root / f".write-probe-{os.getpid()}"
            probe.write_text("")
            probe.unlink()
        except OSError as e:
            raise OSError(f"campaign folder {self.root} is not writable: {e}") from e

    def write_record(self, record: dict) -> None:
        atomic_write(self.root / self.RECORD, json.dumps(record, indent=1))

    def copy_records(self, dst: Campaign) -> None:
        """Copy the plan record and the closed loop's steps into another store (pack)."""
        atomic_write(dst.root / self.RECORD, (self.root / self.RECORD).read_bytes())
        for f in sorted((self.root / "loop").glob("step-*.json")):
            (dst.root / "loop").mkdir(parents=True, exist_ok=True)
            atomic_write(dst.root / "loop" / f.name, f.read_bytes())

    def write_step(self, step: dict) -> Path:
        """Record one step of the closed loop (its fit, proposal and plan) as loop/step-NNN.json."""
        (self.root / "loop").mkdir(parents=True, exist_ok=True)
        path = self.root / "loop" / f"step-{len(self.steps()):03d}.json"
        atomic_write(path, json.dumps(step, indent=1))
        return path

    def steps(self) -> list[dict]:
        """The closed loop's recorded steps, in order."""
        return [json.loads(f.read_text()) for f in sorted((self.root / "loop").glob("step-*.json"))]

    def has_record(self) -> bool:
        return (self.root / self.RECORD).exists()

    def read_record(self) -> dict:
        try:
            return json.loads((self.root / self.RECORD).read_text())
        except (OSError, ValueError) as e:
            raise StoreError(
                f"{self.root} is not a campaign store ({self.RECORD} unreadable: {e})"
            ) from e

    # one run ------------------------------------------------------------------------------------
    def status(self, name: str) -> dict:
        """{'state': done|running|interrupted|failed|pending, times, 'reason'} of one run: done
        when its run file is readable; running when its lock names a live process; interrupted
        when its work folder exists without one; failed when a failure record says so."""
        h5 = self.run_file(name)
        if h5.exists():
            try:
                a = read_attrs(h5)
            except StoreError as e:
                return {"state": "failed", "reason": f"unreadable run file: {e}"}
            return {
                "state": "done",
                "cpu_seconds": a.get("cpu_seconds"),
                "wall_seconds": a.get("wall_seconds"),
            }
        lock = self.work(name) / "lock.json"
        if lock.exists():
            info = _read_json(lock, {})
            el = time.time() - info.get("started", time.time())
            held = self._held(info, lock)
            return {"state": "running" if held else "interrupted", "wall_seconds": el}
        if self.failure_file(name).exists():
            f = _read_json(self.failure_file(name), {"reason": "unreadable failure record"})
            return {"state": "failed", "reason": f.get("reason"), "check": f.get("check")}
        return {"state": "interrupted" if self.work(name).exists() else "pending"}

    #: a lock's holder touches it this often (s, :meth:`heartbeat`); a lock of another host is
    #: held while it was touched within LOCK_STALE_S (its pid cannot be asked from here)
    LOCK_HEARTBEAT_S, LOCK_STALE_S = 15.0, 120.0  # > NFS attribute caching (acregmax 60 s)

    @classmethod
    def _held(cls, info: dict, path: Path | None = None) -> bool:
        """Whether a lock is held: on this host, its process is alive; on another (a shared file
        system), it was touched within LOCK_STALE_S (clocks in step to well under that)."""
        if info and info.get("host") == socket.gethostname():
            return _alive(int(info.get("pid", -1)))
        # another host's, or empty (being written, or its writer died at once): by its age
        try:
            return time.time() - path.stat().st_mtime < cls.LOCK_STALE_S
        except (OSError, AttributeError):
            return False

    def take_lock(self, name: str) -> bool:
        """Create the run's lock atomically (O_EXCL), with its work folder; a stale lock (a dead
        process here, or no heartbeat from another host) is replaced under a takeover folder
        made with mkdir, so that two processes that both find it stale never both replace it.
        False: a live process holds it (or is taking it over)."""
        path = self.work(name) / "lock.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        info = json.dumps(
            {"pid": os.getpid(), "host": socket.gethostname(), "started": time.time()}
        )
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            if self._held(_read_json(path, {}), path):
                return False
            fd = self._take_over(path)
            if fd is None:
                return False
        with os.fdopen(fd, "w") as f:
            f.write(info)
            f.flush()
            os.fsync(f.fileno())
        return True

    def _take_over(self, path: Path) -> int | None:
        """Replace a stale lock: under the takeover folder, look again, remove it, create ours."""
        mutex = path.with_name("lock.takeover")
        try:
            os.mkdir(mutex)
        except FileExistsError:
            try:  # left by a process killed while taking over: old enough to be gone
                if time.time() - mutex.stat().st_mtime > self.LOCK_STALE_S:
                    os.rmdir(mutex)
            except OSError:
                pass
            return None
        try:
            if self._held(_read_json(path, {}), path):
                return None  # taken over by another process between our two looks
            path.unlink(missing_ok=True)
            try:
                return os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                return None
        finally:
            os.rmdir(mutex)

    def heartbeat(self, name: str):
        """A context manager: the lock's mtime touched every LOCK_HEARTBEAT_S while inside
        (what tells another host that the lock's holder is still there)."""
        import contextlib
        import threading

        lock = self.work(name) / "lock.json"
        stop = threading.Event()

        def beat():
            while not stop.wait(self.LOCK_HEARTBEAT_S):
                with contextlib.suppress(OSError):
                    os.utime(lock)

        @contextlib.contextmanager
        def cm():
            th = threading.Thread(target=beat, daemon=True)
            th.start()
            try:
                yield
            finally:
                stop.set()
                th.join()

        return cm()

    def release_lock(self, name: str) -> None:
        (self.work(name) / "lock.json").unlink(missing_ok=True)

    def record_failure(self, name: str, reason: str, check: str, step, log_tail: str) -> None:
        """The failure record of a run (never data): reason, check, step, the log's tail."""
        self.failure_file(name).parent.mkdir(exist_ok=True)
        rec = {"reason": reason, "check": check, "step": step, "log_tail": log_tail[-3000:]}
        atomic_write(self.failure_file(name), json.dumps(rec, indent=1))

    def clear_failure(self, name: str) -> None:
        self.failure_file(name).unlink(missing_ok=True)

    def remove_work(self, name: str) -> None:
        """Remove a finished run's work folder (its lock with it)."""
        shutil.rmtree(self.work(name), ignore_errors=True)

    def clear_orphans(self, name: str) -> int:
        """Remove the temp files that a killed writer of this run's result left in runs/ (an
        atomic_write cut off between its temp file and the rename). Call with the run's lock
        held: then no other sweep is writing that file. Returns how many were removed."""
        n = 0
        for tmp in (self.root / "runs").glob(f".{name}.h5.*.tmp"):
            tmp.unlink(missing_ok=True)
            n += 1
        return n

    def supersede(self, name: str) -> Path:
        """Move a finished run aside (its state point changed in the plan); returns where to."""
        sup = self.root / "superseded"
        sup.mkdir(exist_ok=True)
        dest = sup / f"{name}.{int(time.time())}.h5"
        os.replace(self.run_file(name), dest)
        return dest


class WorkFolder:
    """The files of one run being computed: deck, samples, log, end state, and its checkpoints
    with ``state.json`` (the schedule, start and resumes of the run), so that a run cut off at any
    moment resumes from its newest complete checkpoint. The path is absolute: mpiexec runs in it."""

    def __init__(self, path: str | Path):
        self.path = Path(path).resolve()
        for name, file in (
            ("deck", "deck.lmp"),
            ("deck_orig", "deck.orig.lmp"),  # the deck of the run as planned (not of a resume)
            ("samples", "samples.txt"),
            ("final", "final.data"),
            ("start_data", "start.data"),
            ("log", "log.lammps"),
            ("movie", "movie.dump"),
            ("state_file", "state.json"),
            ("ckpt_prefix", "ckpt"),
        ):
            setattr(self, name, self.path / file)

    def restart(self, segment: int) -> Path:
        return self.path / f"ckpt.{segment}.restart"

    def clear_checkpoints(self) -> None:
        for f in self.path.glob("ckpt*"):
            f.unlink()

    def write_state(self, state: dict) -> dict:
        atomic_write(self.state_file, json.dumps(state))
        return json.loads(self.state_file.read_text())

    def resume_point(self, params: dict, scene: dict, start_sha256: str):
        """(segment, step, state) of the newest complete checkpoint of this run, or None when
        there is none or it belongs to other parameters, another scene or another start state."""
        state = _read_json(self.state_file, {})
        if state.get("params") != params or state.get("scene") != scene:
            return None
        if state.get("start_sha256", "") != start_sha256:
            return None
        try:
            lines = (self.path / "ckpt.log").read_text().splitlines()
        except OSError:
            return None
        for ln in reversed(lines):
            parts = ln.split()
            if len(parts) == 3 and parts[0] == "checkpoint" and self.restart(parts[1]).is_file():
                return int(parts[1]), int(parts[2]), state
        return None

    def cut_samples(self, step: int) -> None:
        """Keep the sample rows through ``step`` (a resumed run appends the rest)."""
        atomic_write(self.samples, samples.through_step(self.samples.read_text(), step))
