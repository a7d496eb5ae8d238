"""Run files in HDF5: the only module that imports h5py.

One file per run, ``<name>.h5``, written to ``<name>.h5.tmp`` in the same folder, flushed, fsynced
and renamed, so a reader never sees a half-written run: a kill at any moment leaves either the old
file or the new one. Layout (no pickles, no object arrays, fixed dtypes, checked on read)::

    /                 attrs: format, every Params field verbatim (param_*), versions, deck_sha256,
                      summary_* (the steady-state averages), status
    /deck             the complete LAMMPS deck (UTF-8 string)
    /series/<col>     float64 time series, one sample per row (REQUIRED_COLUMNS, plus the outputs' OPTIONAL_COLUMNS)
    /final/...        end state: ids, types, diameters, masses (N,), pos, vel (N, 2); attrs Lx Ly xy strain
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import h5py
import numpy as np

from .config import Config, ConfigError
from .model import Params

FORMAT = "bagnoldwf-run-1"
REQUIRED_COLUMNS = ("step", "strain", "pxx_el", "pyy_el", "pxy_el", "U_el", "KE", "xy")
OPTIONAL_COLUMNS = ("ncontact", "pxx_dis", "pyy_dis", "pxy_dis", "pxx_kin", "pyy_kin", "pxy_kin")
KNOWN_COLUMNS = REQUIRED_COLUMNS + OPTIONAL_COLUMNS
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
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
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
            g = f.create_group("series")
            for col in KNOWN_COLUMNS:
                if col in series:
                    g.create_dataset(col, data=np.asarray(series[col], dtype=np.float64))
                elif col in REQUIRED_COLUMNS:
                    raise StoreError(f"series column {col!r} missing")
            fin = f.create_group("final")
            for name in FINAL_FIELDS:
                arr = getattr(final, name)
                dt = np.int64 if FINAL_FIELDS[name][0] == "i" else np.float64
                fin.create_dataset(name, data=np.asarray(arr, dtype=dt))
            for k in ("Lx", "Ly", "xy", "strain"):
                fin.attrs[k] = float(getattr(final, k))
            f.flush()
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def _open(path: str | Path) -> h5py.File:
    path = Path(path)
    if not path.is_file():
        raise StoreError(f"run file {path} does not exist")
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
    try:
        return Config(**arrs, **box)
    except ConfigError as e:
        raise StoreError(f"{path}: end state invalid: {e}") from e


def read_series(path: str | Path) -> dict[str, np.ndarray]:
    with _open(path) as f:
        if "series" not in f:
            raise StoreError(f"{path}: group 'series' missing")
        g = f["series"]
        n = g["step"].shape[0] if "step" in g else None
        extra = set(g) - set(KNOWN_COLUMNS)
        if extra:
            raise StoreError(f"{path}: unexpected datasets in /series: {sorted(extra)}")
        cols = [c for c in KNOWN_COLUMNS if c in REQUIRED_COLUMNS or c in g]
        return {c: _dataset(g, c, "f", 1, n, f"{path}:/series") for c in cols}


def read_summary(path: str | Path) -> dict:
    with _open(path) as f:
        return json.loads(f.attrs["summary_json"])


def read_attrs(path: str | Path) -> dict:
    with _open(path) as f:
        return {k: (v.item() if hasattr(v, "item") else v) for k, v in f.attrs.items()}


def read_deck(path: str | Path) -> str:
    with _open(path) as f:
        return f["deck"][()].decode()
