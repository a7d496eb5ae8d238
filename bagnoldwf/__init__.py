"""bagnoldwf: sheared bidisperse soft disks at jamming in LAMMPS (Vagberg, Olsson, Teitel 2016).

``import bagnoldwf`` makes the lammps wheel's ``libmpi.so.12`` loadable (no LD_LIBRARY_PATH).
"""

from __future__ import annotations

__version__ = "0.1.0"

from .engine.mpi import ensure_libmpi

ensure_libmpi()

from .model import ParameterError, Params, box_side, packing_fraction  # noqa: E402
from .options import RunOptions  # noqa: E402


def run(params, start=None, *, out=None, force=False, options=None, progress=False, **kw):
    """Simulate one state point: :func:`bagnoldwf.engine.runner.run` (``kw``: its keywords or
    RunOptions fields). With ``out``, into the one-point campaign store ``out``
    (``out/runs/<name>.h5``, as ``bagnoldwf run --out``), where a killed run resumes from its
    checkpoints; a finished run with the same parameters is read back, ``force`` runs it again."""
    from .engine import runner  # on use: importing the package needs no engine

    if out is None:
        return runner.run(params, start, options=options, progress=progress, **kw)
    from .campaign import protocol  # on use, as above

    opts = options if options is not None else RunOptions(**kw)
    res, target = protocol.run_point(out, params, start, opts, force=force, progress=progress)
    return res if res is not None else protocol.stored_result(target)


__all__ = [
    "Params",
    "ParameterError",
    "RunOptions",
    "box_side",
    "packing_fraction",
    "run",
    "__version__",
]
