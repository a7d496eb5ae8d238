"""The campaign store: one folder, its layout, run states, locks and work folders.

A campaign store (:class:`Campaign`) is one folder::

    campaign.json          the plan's record (plan.record), written when a sweep starts
    runs/<name>.h5         finished runs, never half-written
    failed/<name>.json     runs that stopped with a reason (check, step, log tail): never data
    loop/step-NNN.json     the closed loop's steps (fit, proposal, plan), sweep --adaptive
    superseded/<name>.<t>.h5   results replaced because the plan changed their state point
    damaged/<name>.<t>.h5  run files whose checksums failed, set aside when run again
    work/<name>/           a run in progress or cut off: deck, samples, log, checkpoints, lock.json

A run's lock is the flock of its ``lock.json``, held by the process that runs it: the kernel
releases it when that process dies (a zombie holds none), so a reused pid in the record never
keeps a dead run's lock. The record (pid, host, start) says who; its mtime, touched by the
heartbeat, is what a sweep on another host (a shared file system) goes by.

``bagnoldwf run --out DIR`` is a one-point campaign in the same layout. Every file is written
through files.atomic_write.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import shutil
import socket
import stat
import threading
import time
from pathlib import Path

from .. import deck, samples
from .files import DamagedError, StoreError, atomic_write, file_kind, read_attrs, verify

#: the lock files this process holds (path -> the open descriptor that holds its flock)
_HELD: dict[str, int] = {}


class _NotOurs(Exception):
    """A lock file whose flock we got but whose record another host's live sweep holds."""


def _flocked(path: Path) -> bool:
    """Whether a process holds the flock of ``path`` (this one included): a shared flock that
    cannot be had. Absent or unreadable: not held."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except OSError:
        return False
    finally:
        os.close(fd)
    return False


def _flock_open(path: Path, tries: int, every: float) -> int | None:
    """An open descriptor of ``path`` (created if absent, with the umask) that holds its
    exclusive flock, or None when another process holds it through ``tries`` attempts. The file
    must still be the one at ``path`` once locked (a holder that released it removed it first)."""
    for _ in range(tries):
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            time.sleep(every)
            continue
        except OSError as e:  # ENOLCK: an NFS mount without a lock manager
            os.close(fd)
            raise OSError(e.errno, f"cannot lock {path}: {e.strerror} (a store's file system "
                                   "must support flock)") from e  # fmt: skip
        try:
            same = os.fstat(fd).st_ino == os.stat(path).st_ino
        except OSError:
            same = False
        if same:
            return fd
        os.close(fd)  # removed or replaced between our open and our flock: look again
    return None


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
        """{'state': done|damaged|running|interrupted|failed|pending, times, 'reason'} of one
        run: done when its run file reads whole (files.verify; 'verified' False: it had no
        checksums to check); damaged when a checksum does not match; running when its lock is
        held (_held; 'holder' names its pid and host); interrupted when its work folder exists
        without a held lock; failed when a failure record says so."""
        h5 = self.run_file(name)
        if h5.exists():
            try:
                a, verified = read_attrs(h5), verify(h5)
            except DamagedError as e:
                return {"state": "damaged", "reason": f"{e} (sweep --retry-failed runs it again)"}
            except StoreError as e:
                return {"state": "failed", "reason": f"unreadable run file: {e}"}
            return {
                "state": "done",
                "cpu_seconds": a.get("cpu_seconds"),
                "wall_seconds": a.get("wall_seconds"),
                "verified": verified,
            }
        lock = self.work(name) / "lock.json"
        if lock.exists():  # running: its flock is held (or another host's beats, _held)
            info = _read_json(lock, {})
            el = time.time() - info.get("started", time.time())
            if self._held(info, lock):
                who = f"pid {info.get('pid', '?')} on {info.get('host', '?')}"
                return {"state": "running", "wall_seconds": el, "holder": who}
            return {"state": "interrupted", "wall_seconds": el}
        if self.failure_file(name).exists():
            f = _read_json(self.failure_file(name), {"reason": "unreadable failure record"})
            return {"state": "failed", "reason": f.get("reason"), "check": f.get("check")}
        return {"state": "interrupted" if self.work(name).exists() else "pending"}

    #: a lock's holder touches it this often (s, :meth:`heartbeat`); a lock of another host is
    #: held while it was touched within LOCK_STALE_S (its flock may not reach here)
    LOCK_HEARTBEAT_S, LOCK_STALE_S = 15.0, 120.0  # > NFS attribute caching (acregmax 60 s)
    #: take_lock retries a refused flock this many times, LOCK_RETRY_S apart: a status() probe
    #: (a shared flock held for microseconds) must never make a claim fail
    LOCK_TRIES, LOCK_RETRY_S = 20, 0.01

    @classmethod
    def _held(cls, info: dict, path: Path) -> bool:
        """Whether a lock is held: its flock is held by a live process (the kernel releases it
        when its holder dies, zombie or not, so a reused pid or pid 1 in the record means
        nothing); or it is another host's and was touched within LOCK_STALE_S (a flock on a
        shared file system may not reach this host; clocks in step to well under that)."""
        return _flocked(path) or cls._beats_elsewhere(info, path)

    @classmethod
    def _beats_elsewhere(cls, info: dict, path: Path) -> bool:
        """Whether a lock is another host's and was touched within LOCK_STALE_S (this host's:
        its flock decides; empty: its writer died before writing it)."""
        if info.get("host") in (None, socket.gethostname()):
            return False
        try:
            return time.time() - path.stat().st_mtime < cls.LOCK_STALE_S
        except OSError:
            return False

    def take_lock(self, name: str) -> bool:
        """Take the run's lock: an exclusive flock on its lock file (made with its work folder),
        kept open by this process until :meth:`release_lock` or its death; then the record (pid,
        host, start) written into it. A lock of another host that still beats is left alone;
        a stale one is replaced under a takeover folder made with mkdir, so that two hosts that
        both find it stale never both replace it. False: a live process holds it (or is taking
        it over)."""
        path = self.work(name) / "lock.json"
        for _ in range(5):  # work/ itself may be removed by a sweep that finished its last run
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                break
            except FileNotFoundError:
                continue
        fd = _flock_open(path, self.LOCK_TRIES, self.LOCK_RETRY_S)
        if fd is None:
            return False
        try:
            info = _read_json(path, {})
            if self._beats_elsewhere(info, path):  # its flock is ours: ask the heartbeat only
                raise _NotOurs
            if info and not self._take_over(path):
                raise _NotOurs
            record = {"pid": os.getpid(), "host": socket.gethostname(), "started": time.time()}
            os.ftruncate(fd, 0)
            os.pwrite(fd, json.dumps(record).encode(), 0)
            os.fsync(fd)
        except (_NotOurs, OSError):
            os.close(fd)
            return False
        _HELD[str(path)] = fd
        return True

    def _take_over(self, path: Path) -> bool:
        """Whether a stale lock's record may be replaced now: under the takeover folder (made
        with mkdir: one process at a time), nobody else replaced it since we looked."""
        mutex = path.with_name("lock.takeover")
        try:
            os.mkdir(mutex)
        except FileExistsError:
            try:  # left by a process killed while taking over: old enough to be gone
                if time.time() - mutex.stat().st_mtime > self.LOCK_STALE_S:
                    os.rmdir(mutex)
            except OSError:
                pass
            return False
        try:
            return not self._beats_elsewhere(_read_json(path, {}), path)
        finally:
            os.rmdir(mutex)

    def heartbeat(self, name: str):
        """A context manager: the lock's mtime touched every LOCK_HEARTBEAT_S while inside
        (what tells another host that the lock's holder is still there)."""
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
        """Remove the run's lock file, then let its flock go (in this order: a process that
        opened the file meanwhile finds it is no longer the lock's path, _flock_open)."""
        path = self.work(name) / "lock.json"
        path.unlink(missing_ok=True)
        fd = _HELD.pop(str(path), None)
        if fd is not None:
            os.close(fd)

    def record_failure(self, name: str, reason: str, check: str, step, log_tail: str) -> None:
        """The failure record of a run (never data): reason, check, step, the log's tail."""
        self.failure_file(name).parent.mkdir(exist_ok=True)
        rec = {"reason": reason, "check": check, "step": step, "log_tail": log_tail[-3000:]}
        atomic_write(self.failure_file(name), json.dumps(rec, indent=1))

    def clear_failure(self, name: str) -> None:
        self.failure_file(name).unlink(missing_ok=True)

    def remove_work(self, name: str) -> None:
        """Remove a finished run's work folder (its lock with it), and work/ once it is empty:
        a finished store holds runs/, not an empty work/ (rmdir fails on a folder that another
        run's work still fills, and take_lock makes work/ again where it is gone)."""
        shutil.rmtree(self.work(name), ignore_errors=True)
        with contextlib.suppress(OSError):
            os.rmdir(self.root / "work")

    def clear_orphans(self, name: str) -> int:
        """Remove the temp files that a killed writer of this run's result left in runs/ (an
        atomic_write cut off between its temp file and the rename). Call with the run's lock
        held: then no other sweep is writing that file. Returns how many were removed."""
        n = 0
        for tmp in (self.root / "runs").glob(f".{name}.h5.*.tmp"):
            tmp.unlink(missing_ok=True)
            n += 1
        return n

    def set_aside_damaged(self, name: str) -> Path:
        """Move a damaged run file into damaged/ (kept for a post-mortem, never read as data)."""
        return self._move_aside(name, "damaged")

    def supersede(self, name: str) -> Path:
        """Move a finished run aside (its state point changed in the plan); returns where to."""
        return self._move_aside(name, "superseded")

    def _move_aside(self, name: str, folder: str) -> Path:
        """Move a run file into ``folder``/, named with the time it was moved; returns where to."""
        d = self.root / folder
        d.mkdir(exist_ok=True)
        dest = d / f"{name}.{int(time.time())}.h5"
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
            ("ckpt_log", "ckpt.log"),
        ):
            setattr(self, name, self.path / file)

    def deck_files(
        self, plugin_lib: str | None = None, checkpoints: bool = False, absolute: bool = False
    ) -> deck.Files:
        """The names the deck of this run writes and reads: relative to the folder (LAMMPS runs
        in it, so that its path, whatever characters it has, never enters the deck's text), or
        absolute for an engine that runs elsewhere."""
        name = (lambda f: str(f)) if absolute else (lambda f: f.name)
        return deck.Files(
            samples=name(self.samples),
            final=name(self.final),
            ckpt_prefix=name(self.ckpt_prefix),
            movie=name(self.movie),
            plugin_lib=plugin_lib,
            checkpoints=checkpoints,
        )

    def restart(self, segment: int) -> Path:
        return self.path / f"{self.ckpt_prefix.name}.{segment}.restart"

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
            lines = self.ckpt_log.read_text().splitlines()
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
