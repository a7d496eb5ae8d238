"""The compiled LAMMPS styles of this model: pair ``bagnold`` (Eqs. 2, 3 in one pass, elastic
virial only; the tuned kernel), pair ``bagnold/ref`` (the first scalar kernel, for comparison)
and fix ``bagnold/nve`` (fix nve for 2D disks in one loop per half step).

The C++ sources next to this file are compiled at first use with the system C++ compiler against
the installed lammps wheel's headers and cached as

    <cache>/plugin/bagnoldplugin-<lammps version>-<key>.so

where <cache> is ``$BAGNOLDWF_CACHE_DIR``, else ``$XDG_CACHE_HOME/bagnoldwf``, else
``~/.cache/bagnoldwf``, and <key> hashes the sources, the compiler command and flags, the lammps
wheel's version and the size of its library: a changed source, compiler or LAMMPS gives a new
file, an unchanged one reuses the cached build. The build writes a temporary file in the cache
folder and renames it into place, so concurrent first uses never see a half-written library.

``BAGNOLDWF_NO_PLUGIN=1`` (or no compiler on PATH, or a failed build) makes the plugin
unavailable; :func:`choose` then picks the stock formulation with a one-line notice on stderr.
``$CXX`` names the compiler (default ``g++``, then ``c++``).
"""

from __future__ import annotations

import hashlib
import importlib.metadata as _md
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from ... import deck
from ..mpi import ensure_libmpi

SRC_DIR = Path(__file__).resolve().parent
SOURCES = (
    "lammpsplugin.h",
    "pair_bagnold_ref.h",
    "pair_bagnold_ref.cpp",
    "pair_bagnold.h",
    "pair_bagnold.cpp",
    "pair_bagnold_rows.cpp",
    "fix_bagnold_nve.h",
    "fix_bagnold_nve.cpp",
    "fix_bagnold_reservoir.h",
    "fix_bagnold_reservoir.cpp",
    "bagnoldplugin.cpp",
)
COMPILE_UNITS = (
    "pair_bagnold_ref.cpp",
    "pair_bagnold.cpp",
    "pair_bagnold_rows.cpp",
    "fix_bagnold_nve.cpp",
    "fix_bagnold_reservoir.cpp",
    "bagnoldplugin.cpp",
)
STYLE = "pair_style bagnold"
_MONTHS = "Jan Feb Mar Apr May Jun Jul Aug Sep Oct Nov Dec".split()


class PluginUnavailable(RuntimeError):
    """The plugin cannot be used here; the message says why (disabled, no compiler, build error)."""


def _lammps() -> tuple[str, str, Path]:
    """(wheel version, LAMMPS_VERSION string such as '22 Jul 2025', the lammps package folder)."""
    ensure_libmpi()
    try:
        import lammps
    except ImportError as e:  # pragma: no cover - lammps is a dependency
        raise PluginUnavailable(f"the lammps Python package is not importable: {e}") from e
    pkg = Path(lammps.__file__).resolve().parent
    try:
        wheel = _md.version("lammps")
    except _md.PackageNotFoundError:  # pragma: no cover - a source build of lammps
        wheel = str(getattr(lammps, "__version__", "unknown"))
    date = int(getattr(lammps, "__version__", 0) or 0)  # YYYYMMDD of the LAMMPS release
    if not 19000101 <= date <= 29991231:
        raise PluginUnavailable(f"cannot tell the LAMMPS release date from {date!r}")
    y, m, d = date // 10000, date // 100 % 100, date % 100
    return wheel, f"{d} {_MONTHS[m - 1]} {y}", pkg


def _compiler() -> str:
    cxx = os.environ.get("CXX") or next((c for c in ("g++", "c++") if shutil.which(c)), None)
    if not cxx or not shutil.which(cxx):
        raise PluginUnavailable("no C++ compiler found (g++, c++ or $CXX)")
    return shutil.which(cxx)


def _flags() -> list[str]:
    # -march=x86-64-v2 (SSE4.2, 2009+ CPUs) keeps a build in a shared home folder runnable on every
    # node of a mixed cluster (the kernels carry AVX2 and AVX-512 clones picked at load time);
    # -fno-math-errno lets sqrt inline and vectorise; no -ffast-math (exact forces) and no
    # contraction into FMA, so every clone and the reference kernel give the same bits
    arch = ["-march=x86-64-v2"] if platform.machine() in ("x86_64", "AMD64") else []
    return [
        "-std=c++17",
        "-O3",
        *arch,
        "-fno-math-errno",
        "-ffp-contract=off",
        "-fPIC",
        "-shared",
        "-DLAMMPS_SMALLBIG",
    ]


def cache_dir() -> Path:
    """Folder of the cached builds (see the module docstring)."""
    base = os.environ.get("BAGNOLDWF_CACHE_DIR")
    if base:
        return Path(base) / "plugin"
    xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(xdg) / "bagnoldwf" / "plugin"


def _liblammps(pkg: Path) -> Path:
    for name in ("liblammps.so.0", "liblammps.so"):
        if (pkg / name).is_file():
            return pkg / name
    raise PluginUnavailable(f"no liblammps.so in {pkg}")


def _command(cxx: str, src: Path, out: Path, vstring: str, pkg: Path) -> list[str]:
    lib = _liblammps(pkg)
    mpi_inc = Path(sys.prefix) / "include"
    inc = [f"-I{src}", f"-I{pkg / 'include' / 'lammps'}"]
    if (mpi_inc / "mpi.h").is_file():  # the mpich wheel's headers (LAMMPS' pointers.h needs mpi.h)
        inc.append(f"-I{mpi_inc}")
    return [
        cxx,
        *_flags(),
        f'-DBAGNOLDWF_LAMMPS_VERSION="{vstring}"',
        *inc,
        *(str(src / u) for u in COMPILE_UNITS),
        "-o",
        str(out),
        f"-L{lib.parent}",
        f"-l:{lib.name}",
        f"-Wl,-rpath,{lib.parent}",
    ]


def build_key(src_dir: Path | None = None) -> str:
    """Hash of the sources, compiler, flags and LAMMPS build: the cache key of a build."""
    src = Path(src_dir) if src_dir is not None else SRC_DIR
    wheel, vstring, pkg = _lammps()
    h = hashlib.sha256()
    for name in SOURCES:
        try:
            h.update(name.encode() + b"\0" + (src / name).read_bytes() + b"\0")
        except OSError as e:
            raise PluginUnavailable(f"plugin source {src / name} unreadable: {e}") from e
    cmd = _command(_compiler(), Path("SRC"), Path("OUT"), vstring, pkg)
    h.update("\0".join([wheel, str(_liblammps(pkg).stat().st_size), *cmd]).encode())
    return h.hexdigest()[:16]


def library_path(
    *, src_dir: str | Path | None = None, cache: str | Path | None = None, build: bool = True
) -> Path:
    """Path of the compiled plugin, building it first if the cache has no build for this key.

    Raises PluginUnavailable (disabled by BAGNOLDWF_NO_PLUGIN=1, no compiler, a failed build, or
    a cache path a deck cannot hold); ``build=False`` raises instead of building.
    """
    if os.environ.get("BAGNOLDWF_NO_PLUGIN", "") not in ("", "0"):
        raise PluginUnavailable("disabled by BAGNOLDWF_NO_PLUGIN")
    src = Path(src_dir) if src_dir is not None else SRC_DIR
    wheel, vstring, pkg = _lammps()
    folder = Path(cache) / "plugin" if cache is not None else cache_dir()
    lib = folder / f"bagnoldplugin-{wheel}-{build_key(src)}.so"
    if not deck.SAFE_PATH.match(str(lib)):
        raise PluginUnavailable(f"cache path {lib} has characters a deck cannot take")
    if lib.is_file():
        return lib
    if not build:
        raise PluginUnavailable(f"no cached build {lib}")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=lib.name + ".", suffix=".tmp", dir=folder)
        os.close(fd)
    except OSError as e:
        raise PluginUnavailable(f"cache folder {folder} not writable: {e}") from e
    try:
        cmd = _command(_compiler(), src, Path(tmp), vstring, pkg)
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            last = (r.stderr or r.stdout).strip().splitlines()[-3:]
            raise PluginUnavailable(f"plugin build failed: {' | '.join(last)}")
        os.replace(tmp, lib)  # atomic: readers see no file or the whole library
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return lib


def available() -> bool:
    """True when the plugin is (or can be) built here; builds it at the first call."""
    try:
        library_path()
    except PluginUnavailable:
        return False
    return True


def choose() -> str | None:
    """The library for pair="auto": the plugin's where it is available, else None (the stock
    formulation, ``hybrid/overlay harmonic/cut`` + damping-only ``granular``) after a one-line
    notice."""
    try:
        return str(library_path())
    except PluginUnavailable as e:
        print(
            f"bagnoldwf: plugin pair style unavailable ({e}); "
            "using the stock formulation (harmonic/cut + granular damping)",
            file=sys.stderr,
        )
        return None


#: deck lines of the tuned plugin path and their counterparts on the previous one
_PREVIOUS = (
    ("comm_modify     vel no\n", "comm_modify     vel yes\n"),
    ("pair_style      bagnold ", "pair_style      bagnold/ref "),
    ("compute         uel all pair bagnold\n", "compute         uel all pair bagnold/ref\n"),
    (
        'variable        integrate_style index "bagnold/nve rebuild affine"\n',
        "variable        integrate_style index nve\n",
    ),
)


def previous_path(deck_text: str) -> str:
    """A rendered plugin deck turned into the previous plugin path (before issue 14): the first
    scalar kernel ``pair_style bagnold/ref`` and LAMMPS' own ``fix nve``, for comparisons (the
    benchmark, the bit-for-bit test). Raises ValueError on a deck that is not a plugin deck."""
    for new, old in _PREVIOUS:
        if deck_text.count(new) != 1:
            raise ValueError(f"not a plugin deck: expected one line {new.strip()!r}")
        deck_text = deck_text.replace(new, old)
    return deck_text
