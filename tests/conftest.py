import os
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from bagnoldwf.configuration import Config, wrap  # noqa: E402


@pytest.fixture(autouse=True)
def _no_lammps_left_running():
    """An embedded LAMMPS whose run a test interrupted goes on in its thread, in its work
    folder as the process's working directory (runner._in_folder): a later test that changes
    the directory (monkeypatch.chdir) would have it write its checkpoints there, e.g. into the
    repository. Each test ends when such a thread has, and leaves the directory it found."""
    from bagnoldwf.engine.runner import LAMMPS_THREAD

    cwd = os.getcwd()
    yield
    for th in threading.enumerate():
        if th.name == LAMMPS_THREAD:
            th.join(timeout=600)
    os.chdir(cwd)


@pytest.fixture(autouse=True)
def _isolated_cost_model(tmp_path_factory, monkeypatch):
    """Tests never read or write the user's stored cost model (~/.cache/bagnoldwf)."""
    monkeypatch.setenv(
        "BAGNOLDWF_COSTMODEL", str(tmp_path_factory.getbasetemp() / "costmodel.json")
    )


@pytest.fixture
def boundary_config():
    """16 hand-placed disks in a box of side 8 tilted near a flip (xy = 0.45 L): a small-small pair
    in the bulk, a small-big pair across the sheared y boundary, a big-big pair across x, a pair
    across the corner, and isolated disks; random velocities."""
    L, xy = 8.0, 0.45 * 8.0
    pos = np.array(
        [
            [2.0, 2.0],
            [2.0 + 0.9 * np.cos(0.5), 2.0 + 0.9 * np.sin(0.5)],
            [1.0, 0.3],
            [1.0 + xy + 0.35, L - 0.45],
            [0.25, 5.0],
            [L - 0.6, 5.2],
            [L - 0.2, L - 0.3],
            [0.3 + xy, 0.25],
            [4.5, 4.0],
            [5.5, 6.8],
            [6.5, 2.0],
            [4.0, 6.5],
            [5.0, 1.2],
            [6.8, 4.2],
            [3.0, 3.8],
            [2.8, 6.5],
        ]
    )
    pos[:, 0] %= L
    types = np.array([1, 1, 2, 1, 2, 2, 1, 2] + [1, 2] * 4)
    rng = np.random.default_rng(1)
    vel = rng.normal(scale=0.05, size=(16, 2))
    pos, vel = wrap(pos, vel, L, L, xy, 0.0)
    return disks(types, pos, vel, L, xy)


def disks(types, pos, vel, L: float, xy: float) -> Config:
    """Hand-placed disks of the model's two kinds (1 small: d 1, m 1; 2 big: d 1.4, m 1.96) in an
    L x L box with tilt xy."""
    types = np.asarray(types)
    return Config(
        ids=np.arange(1, len(types) + 1),
        types=types,
        diameters=np.where(types == 1, 1.0, 1.4),
        masses=np.where(types == 1, 1.0, 1.96),
        pos=np.asarray(pos, dtype=float),
        vel=np.asarray(vel, dtype=float),
        Lx=L,
        Ly=L,
        xy=xy,
    )
