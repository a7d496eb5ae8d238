"""Run files in HDF5 and the campaign store around them: the only package that imports h5py.

``files`` owns the run file's format and the one atomic writer, ``campaign`` a store's layout,
locks and work folders, ``pack`` a store that travels; no other module knows a path or a format.
The names below are the package's public face.

Layouts: a run file's in files.py, a store's in campaign.py.
"""

from .campaign import Campaign, WorkFolder
from .files import (
    FORMAT,
    DamagedError,
    StoreError,
    atomic_write,
    file_kind,
    not_a_file,
    read_attrs,
    read_deck,
    read_final,
    read_params,
    read_params_summary,
    read_series,
    read_summary,
    run_cpu_seconds,
    verify,
    verify_all,
    write_result,
    write_run,
)

__all__ = [
    "FORMAT",
    "Campaign",
    "DamagedError",
    "StoreError",
    "WorkFolder",
    "atomic_write",
    "file_kind",
    "not_a_file",
    "read_attrs",
    "read_deck",
    "read_final",
    "read_params",
    "read_params_summary",
    "read_series",
    "read_summary",
    "run_cpu_seconds",
    "write_result",
    "verify",
    "verify_all",
    "write_run",
]
