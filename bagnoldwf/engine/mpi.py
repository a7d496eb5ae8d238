"""Make the ``lammps`` wheel importable without ``LD_LIBRARY_PATH``.

The PyPI ``lammps`` wheel links ``libmpi.so.12``, which the ``mpich`` wheel installs into
``<prefix>/lib``, outside the dynamic loader's search path. Loading that library once with
``RTLD_GLOBAL`` before ``liblammps.so`` is opened satisfies the dependency for the whole process.
"""

from __future__ import annotations

import ctypes
import importlib.metadata as _md
import os
import sys
from pathlib import Path

_SONAME = "libmpi.so.12"
_loaded: str | None = None
_set_ucx = False
_UCX_MARK = "BAGNOLDWF_SET_UCX_TLS"  #: the UCX_TLS value this module set (children inherit both)


def env_for_mpiexec() -> dict[str, str]:
    """The environment for an mpiexec child: without the single-process UCX setting made here."""
    env = dict(os.environ)
    # set here, or inherited from a parent that set it (a spawned sweep worker): the marker says
    if _set_ucx or env.pop(_UCX_MARK, None) == env.get("UCX_TLS"):
        env.pop("UCX_TLS", None)
    env.pop(_UCX_MARK, None)
    return env


def _candidates() -> list[Path]:
    out: list[Path] = []
    try:
        dist = _md.distribution("mpich")
        for f in dist.files or []:
            if f.name == _SONAME:
                out.append(Path(dist.locate_file(f)).resolve())
    except _md.PackageNotFoundError:
        pass
    for prefix in {sys.prefix, sys.base_prefix, os.environ.get("VIRTUAL_ENV", sys.prefix)}:
        out.append(Path(prefix) / "lib" / _SONAME)
    return out


def ensure_libmpi() -> str | None:
    """Preload ``libmpi.so.12`` globally; return its path (None if the system loader finds it)."""
    global _loaded
    if _loaded is not None:
        return _loaded
    # One embedded LAMMPS is a single MPI process: it needs no shared-memory transport, and UCX's
    # shared-memory set-up fails under a file-size limit (seen with RLIMIT_FSIZE). Runs on several
    # ranks go through mpiexec with the user's own environment (see ucx_env_for_mpiexec).
    global _set_ucx
    # One thread per LAMMPS: with OMP_NUM_THREADS unset the OpenMP runtime keeps a second thread
    # spinning (measured: CPU time twice the wall time, no speed-up), which also starves a
    # second worker on the other core.
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    if "UCX_TLS" not in os.environ:
        os.environ["UCX_TLS"] = os.environ[_UCX_MARK] = "self"
        _set_ucx = True
    for path in _candidates():
        if path.is_file():
            ctypes.CDLL(str(path), mode=ctypes.RTLD_GLOBAL)
            _loaded = str(path)
            return _loaded
    return None


def mpich_bin() -> Path | None:
    """Folder holding the mpich wheel's ``mpiexec`` (for ``--ranks``)."""
    lib = ensure_libmpi()
    if lib is None:
        return None
    b = Path(lib).parent.parent / "bin"
    return b if (b / "mpiexec").exists() else None
