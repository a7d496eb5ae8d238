"""Run files in HDF5 and the one atomic writer: the only module with store/campaign.py that
imports h5py or writes a file of the package.

Every file here is written by :func:`atomic_write` (a temp file in the same folder, fsynced, then
renamed), so a reader never sees a half-written file: a kill at any moment leaves either the old
file or the new one. A run file's layout (no pickles, no object arrays, fixed dtypes, checked on
read)::

    /                 attrs: format, every Params field verbatim (param_*), versions, deck_sha256,
                      summary_* (the steady-state averages), status
    /deck             the complete LAMMPS deck (UTF-8 string)
    /series/<col>     float64 time series, one sample per row (samples.REQUIRED, plus the outputs' columns)
    /final/...        end state: ids, types, diameters, masses (N,), pos, vel (N, 2); attrs Lx Ly xy strain
    /correlation/...  the velocity correlations (correlation.record), where the run accumulated
                      them: x (nx//2 + 1,), y (ny//2 + 1,) (d_s), x_uy x_ux (as x), y_ux y_uy
                      (as y) and each one's _err; attrs: every_steps first_step block_samples nx ny
                      n_samples n_groups callback_cpu_seconds (the accumulation's cost). A run without them (an older file, a run on several
                      ranks, correlation off) has no group; its summary's xi_reason says why.

Every non-empty dataset of /series and /final is one chunk with HDF5's Fletcher32 checksum
(a file of before the checksums: contiguous, read the same), checked by HDF5 on every read: a
dataset whose bytes changed reads as :class:`DamagedError`, never as data. :func:`verify` reads
every dataset of a file; a file without the checksums is verified by its recorded
``final_sha256`` (the end state) and ``deck_sha256`` where present, and is "unverified" where
it holds neither to check against (a packed run without its end state).

A packed store may leave out the end state of a run whose chain continued at a smaller rate
(``pack --end-states chain-ends``): such a file has no /final and says why in its
``final_dropped`` attribute, and :func:`read_final` refuses it with that reason.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import secrets
import stat
from pathlib import Path

import h5py
import numpy as np

from .. import correlation as corr_
from .. import samples
from ..configuration import Config, ConfigError
from ..model import Params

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


class DamagedError(StoreError):
    """A run file whose data do not match their checksums (Fletcher32, or the recorded
    final_sha256 / deck_sha256): the run is damaged, never data."""


def atomic_write(
    path: str | Path, data: str | bytes | None = None, *, writer=None, what: str | None = None
) -> Path:
    """Write ``data`` (text or bytes), or call ``writer(tmp_path)``, into a temp file next to
    ``path``; fsync it and rename it over ``path``. A path that exists and is not a regular file
    (a device, a fifo, a directory) is refused, never replaced; a symlink stays one (its target
    is replaced). An existing file keeps its permissions; a new one gets 0o666 less the umask,
    like any Unix tool. A failure removes the temp file; its OSError names ``what`` (the option
    the path came from, e.g. "--csv") and the path."""
    path = Path(path)
    label = f"{what} {path}" if what else str(path)
    target = Path(os.path.realpath(path))
    try:
        st = os.stat(target)
    except FileNotFoundError:
        st = None
    except OSError as e:
        raise OSError(e.errno, f"{label}: cannot be examined: {e.strerror}") from e
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise OSError(f"{label} is {file_kind(st.st_mode)}, not a file: refused (only a new or a "
                      "regular file is written)")  # fmt: skip
    # created 0o666 less the umask by the kernel itself (mkstemp's 0o600 would need the umask
    # read back); an existing file's permissions are copied onto it
    tmp = target.with_name(f".{target.name}.{secrets.token_hex(4)}.tmp")
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    except OSError as e:
        raise OSError(e.errno, f"{label}: cannot write: {e.strerror}") from e
    try:
        if st is not None:
            os.fchmod(fd, stat.S_IMODE(st.st_mode))
        os.close(fd)
        if writer is not None:
            writer(tmp)
        else:
            tmp.write_bytes(data.encode() if isinstance(data, str) else data)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        if e.errno is None:
            raise
        raise OSError(e.errno, f"{label}: cannot write: {e.strerror}") from e
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def write_run(
    path: str | Path,
    params: Params,
    series: dict[str, np.ndarray],
    final: Config | None,
    deck: str,
    summary: dict,
    meta: dict,
    compress: bool = False,
    correlation: dict | None = None,
) -> Path:
    """Write one complete run file atomically (temp file, fsync, rename); ``final`` None (a
    packed store's continued run, module doc) needs ``meta["final_dropped"]``, the reason. ``compress``: the
    series and the end state gzip-compressed with the byte shuffle (lossless, read the same by
    every reader; a packed store's: its types, diameters, masses and ids compress to almost
    nothing, so an N = 4096 run file shrinks by about half), each array one chunk, in the newest
    HDF5 file format (its smaller metadata: 192 against 154 KB for an N = 4096 run).
    ``correlation``: the velocity correlations' record (correlation.record), or None."""
    z = {"compression": "gzip", "compression_opts": 4, "shuffle": True} if compress else {}
    if final is None and not meta.get("final_dropped"):
        raise StoreError(f"{path}: a run file without its end state must say why (final_dropped)")

    def write(tmp: Path) -> None:
        with h5py.File(tmp, "w", **({"libver": "latest"} if compress else {})) as f:
            f.attrs["format"] = FORMAT
            for k, v in params.as_dict().items():
                f.attrs[f"param_{k}"] = v
            for k, v in meta.items():
                f.attrs[k] = v
            for k, v in summary.items():
                f.attrs[f"summary_{k}"] = v
            f.attrs["summary_json"] = json.dumps(summary)
            f.create_dataset("deck", data=deck, dtype=h5py.string_dtype("utf-8"))
            _write_series(f.create_group("series"), series, z)
            if correlation is not None:
                _write_correlation(f.create_group("correlation"), correlation, z)
            if final is None:
                return
            fin = f.create_group("final")
            for name, (kind, _nd) in FINAL_FIELDS.items():
                dt = np.int64 if kind == "i" else np.float64
                _write_array(fin, name, np.asarray(getattr(final, name), dtype=dt), z)
            for k in ("Lx", "Ly", "xy", "strain"):
                fin.attrs[k] = float(getattr(final, k))

    return atomic_write(path, writer=write)


def _write_array(g, name: str, data: np.ndarray, z: dict) -> None:
    """One dataset in a single chunk with its Fletcher32 checksum, compressed as ``z`` says (an
    empty one: plain, it holds nothing to damage)."""
    if data.size:
        g.create_dataset(name, data=data, chunks=data.shape, fletcher32=True, **z)
    else:
        g.create_dataset(name, data=data)


def _write_correlation(g, rec: dict, z: dict) -> None:
    for name in corr_.RECORD_ARRAYS:
        _write_array(g, name, np.asarray(rec[name], dtype=np.float64), z)
    for k, v in rec["attrs"].items():
        g.attrs[k] = v


def read_correlation(path: str | Path) -> dict | None:
    """The velocity correlations of a run file (correlation.record's form), None where it has
    none (its summary's xi_reason says why; an older file has no reason either)."""
    with _open(path) as f:
        if "correlation" not in f:
            return None
        g = f["correlation"]
        missing = [n for n in corr_.RECORD_ARRAYS if n not in g]
        if missing:
            raise StoreError(f"{path}: /correlation lacks {missing}")
        out = {n: _dataset(g, n, "f", 1, None, f"{path}:/correlation") for n in corr_.RECORD_ARRAYS}
        out["attrs"] = {k: (v.item() if hasattr(v, "item") else v) for k, v in g.attrs.items()}
        return out


def _write_series(g, series: dict[str, np.ndarray], z: dict) -> None:
    for col in samples.KNOWN:
        if col in series:
            _write_array(g, col, np.asarray(series[col], dtype=np.float64), z)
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
        return _params(f.attrs, path)


def _params(attrs, path: str | Path) -> Params:
    """The Params of a run file's attributes (its ``param_*`` keys)."""
    d = {k[len("param_") :]: attrs[k] for k in attrs if k.startswith("param_")}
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
        raise DamagedError(f"{where}: dataset {name!r} damaged: {_why(d, e)}") from e


def _why(d, e: OSError) -> str:
    """What an unreadable dataset's OSError means: a checksum that does not match, or bytes
    that are not there (a truncated file)."""
    if getattr(d, "fletcher32", False):
        return f"its Fletcher32 checksum does not match its bytes ({e})"
    return f"unreadable (truncated file?): {e}"


def verify(path: str | Path) -> bool:
    """Read every dataset of a run file and check it: True when checksums vouched for it (its
    datasets' Fletcher32, or for a file of before them its recorded final_sha256), False when
    nothing could (unverified: no checksums, no end state). DamagedError names what does not
    match; StoreError what else is wrong."""
    with _open(path) as f:
        checksummed = False
        for grp in ("series", "final", "correlation"):
            for name, d in f[grp].items() if grp in f else ():
                if isinstance(d, h5py.Dataset):
                    _dataset(f[grp], name, d.dtype.kind, 1, None, f"{path}:/{grp}")
                    checksummed |= bool(d.fletcher32)
        want = f.attrs.get("deck_sha256")
        if "deck" in f and want is not None:
            try:  # a vlen string: its bytes live in the file's global heap, which can break too
                text = f["deck"][()]
            except (OSError, RuntimeError, ValueError) as e:
                raise DamagedError(f"{path}:/deck damaged: unreadable ({e})") from e
            if (
                hashlib.sha256(text if isinstance(text, bytes) else text.encode()).hexdigest()
                != want
            ):
                raise DamagedError(
                    f"{path}:/deck damaged: its sha256 is not the recorded deck_sha256"
                )
        has_final = "final" in f and "final_sha256" in f.attrs
    if has_final:
        read_final(path)  # checks the recorded final_sha256
    return checksummed or has_final


def _rate_attr(v) -> float | None:
    """The rate the end state was sheared at, if the run file holds a plain positive number (only
    the end state's typed arrays are trusted from a file: anything else is unknown, None)."""
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        return None
    return float(v) if np.isfinite(v) and v > 0 else None


def read_final(path: str | Path) -> Config:
    """The end state of a run, checked for shapes, dtypes and consistency."""
    with _open(path) as f:
        if "final" not in f and f.attrs.get("final_dropped"):
            raise StoreError(f"{path}: its end state was not kept: {f.attrs['final_dropped']}")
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
        want = f.attrs.get("final_sha256")
    try:
        config = Config(**arrs, **box, rate=rate)
    except ConfigError as e:
        raise StoreError(f"{path}: end state invalid: {e}") from e
    if want is not None and config.sha256() != want:
        raise DamagedError(f"{path}:/final damaged: its sha256 is not the recorded final_sha256")
    return config


def verify_all(paths, what: str) -> None:
    """:func:`verify` every run file of ``paths``; a StoreError naming every one that is damaged
    or unreadable (not only the first), ``what`` saying whose they are."""
    bad = []
    for path in paths:
        try:
            verify(path)
        except StoreError as e:
            bad.append(str(e))
    if bad:
        raise DamagedError(
            f"{what}: {len(bad)} run file{'s' * (len(bad) > 1)} damaged or unreadable (a sweep "
            "with --retry-failed runs a damaged one again):\n  " + "\n  ".join(bad)
        )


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
    return write_run(path, res.params, res.columns, res.final, res.deck, res.summary, res.meta,
                     correlation=getattr(res, "correlation", None))  # fmt: skip


def read_summary(path: str | Path) -> dict:
    with _open(path) as f:
        return json.loads(f.attrs["summary_json"])


def read_params_summary(path: str | Path) -> tuple[Params, dict]:
    """(read_params, read_summary) of a run file from one open: the table reads both of every
    run."""
    with _open(path) as f:
        return _params(f.attrs, path), json.loads(f.attrs["summary_json"])


def read_attrs(path: str | Path) -> dict:
    with _open(path) as f:
        return {k: (v.item() if hasattr(v, "item") else v) for k, v in f.attrs.items()}


def run_cpu_seconds(path: str | Path) -> tuple[float, float]:
    """(the whole run's CPU seconds, the CPU recorded) of a run file. The file records the CPU
    of its last leg only (``cpu_seconds``); a resumed run's whole is that leg's scaled by the
    run's steps over the leg's (``resumed_at_steps``). A missing or non-finite record is 0."""
    a = read_attrs(path)  # one open: the params are among the attributes
    p = _params(a, path)
    cpu = float(a.get("cpu_seconds") or 0.0)
    cpu = cpu if math.isfinite(cpu) else 0.0
    resumes = json.loads(a.get("resumed_at_steps") or "[]")
    leg = p.nsteps - (resumes[-1] if resumes else 0)
    return (cpu * p.nsteps / leg if leg > 0 else cpu), cpu


def read_deck(path: str | Path) -> str:
    with _open(path) as f:
        return f["deck"][()].decode()
