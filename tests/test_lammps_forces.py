"""Forces and stress of the LAMMPS deck equal Eqs. (2), (3), (8), measured in a running step."""

import numpy as np
import pytest
from analytic import forces

from bagnoldwf.engine import runner
from bagnoldwf.model import Params

REL = 1e-12  # float64 round-off on sums of a few O(1) terms


@pytest.mark.parametrize("rate", [1e-2, 1e-4])
def test_running_step_forces_and_stress(tmp_path, boundary_config, rate):
    cfg = boundary_config
    p = Params(N=cfg.N, phi=0.5, rate=rate, strain=1.0, dt=0.1, sample_strain=0.01)
    with runner.engine(p, cfg, tmp_path) as lmp:
        lmp.command("run 3")  # a running step (never run 0: no Lees-Edwards velocity offset there)
        s = runner.snapshot(lmp)
        pel = np.array(lmp.numpy.extract_compute("pel", 0, 1))
        ncontact = lmp.extract_variable("ncontact")
    Lx, Ly, xy, xlo, ylo = s["box"]
    x = s["x"] - [xlo, ylo]
    assert np.all(s["rmass"][s["type"] == 2] == pytest.approx(1.96, rel=1e-15))
    vhalf = s["v"] - s["f"] * p.dt / (2 * s["rmass"][:, None])  # damping sees v(n+1/2)
    tilt_used = xy - rate * Ly * p.dt  # fix deform moves the tilt at the end of the step
    fel, fdis, P = forces(x, vhalf, 2 * s["radius"], Lx, Ly, tilt_used, rate)
    ftot = fel + fdis
    assert np.abs(fdis).max() > 1e-3 * np.abs(fel).max()  # the damping is really tested
    err = np.abs(ftot - s["f"]).max() / np.abs(ftot).max()
    assert err < REL
    Plmp = np.array([[pel[0], pel[3]], [pel[3], pel[1]]])
    assert np.abs(P - Plmp).max() / np.abs(P).max() < REL
    # the boundary pairs are in contact (the configuration tests what it claims)
    assert ncontact >= 4


def test_total_virial_is_not_the_elastic_stress(tmp_path, boundary_config):
    """The full LAMMPS virial includes the damping forces; pel is the elastic part only."""
    cfg = boundary_config
    p = Params(N=cfg.N, phi=0.5, rate=1e-2, strain=1.0, dt=0.1, sample_strain=0.01)
    with runner.engine(p, cfg, tmp_path) as lmp:
        lmp.command("compute pvir all pressure NULL virial")
        lmp.command("thermo_style custom step c_pel[4] c_pvir[4] ke")
        lmp.command("run 1")
        pel = lmp.numpy.extract_compute("pel", 0, 1)[3]
        pvir = lmp.numpy.extract_compute("pvir", 0, 1)[3]
    assert abs(pvir - pel) > 1e-3 * abs(pel)
