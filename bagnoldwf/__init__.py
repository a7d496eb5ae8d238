"""bagnoldwf: sheared bidisperse soft disks at jamming in LAMMPS (Vagberg, Olsson, Teitel 2016).

``import bagnoldwf`` makes the lammps wheel's ``libmpi.so.12`` loadable (no LD_LIBRARY_PATH).
"""

from __future__ import annotations

__version__ = "0.1.0"

from ._mpiload import ensure_libmpi

ensure_libmpi()

from .model import ParameterError, Params, box_side, packing_fraction  # noqa: E402


def run(params, start=None, **kw):
    """Simulate one state point: see :func:`bagnoldwf.runner.run`."""
    from .runner import run as _run

    return _run(params, start, **kw)


__all__ = ["Params", "ParameterError", "box_side", "packing_fraction", "run", "__version__"]
