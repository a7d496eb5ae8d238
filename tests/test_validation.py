"""Slow physics validation (`pytest -m slow`): LAMMPS against the independent numpy integrator in
steady state, and Bagnold scaling far below jamming. Tolerances: 3 combined standard errors."""

import numpy as np
import pytest

import bagnoldwf
from bagnoldwf import reference as R
from bagnoldwf import stats
from bagnoldwf.model import Params

pytestmark = pytest.mark.slow


def agree(a, ea, b, eb, k=3.0):
    return abs(a - b) < k * np.hypot(ea, eb)


def test_lammps_steady_state_equals_the_numpy_heun_integrator():
    """Same model, independent code and the paper's integrator (Heun prestep): p and sigma agree."""
    p = Params(N=128, phi=0.86, rate=1e-2, strain=20.0, sample_strain=0.002, seed=21)
    lmp = bagnoldwf.run(p)
    s = lmp.summary
    # the reference starts from the LAMMPS state at the end of the run (steady, decorrelated later)
    f = lmp.final
    st = R.init(
        f.pos,
        f.vel,
        f.diameters,
        f.masses,
        R.Box(f.Lx, f.Ly, f.xy),
        k_e=1.0,
        k_d=p.k_d,
        rate=p.rate,
    )
    nsteps = int(round(15.0 / (p.rate * p.dt)))
    tr = R.run(st, p.dt, nsteps, R.step_heun, every=p.sample_every)
    keep = slice(len(tr.time) // 5, None)
    pr = 0.5 * (tr.p_el[keep, 0, 0] + tr.p_el[keep, 1, 1])
    sg = -tr.p_el[keep, 0, 1]
    ep, es = stats.blocking(pr), stats.blocking(sg)
    assert agree(s["p"], s["p_err"], ep.mean, ep.err), (s["p"], s["p_err"], ep.mean, ep.err)
    assert agree(s["sigma"], s["sigma_err"], es.mean, es.err), (
        s["sigma"],
        s["sigma_err"],
        es.mean,
        es.err,
    )


def test_bagnold_scaling_far_below_jamming():
    """Hard-core limit at phi = 0.75 (9 % below phi_J): along a rate chain 1e-3 -> 3e-4 -> 1e-4,
    B_p = p/rate^2, B_sigma and mu do not depend on the rate (within 3 combined errors)."""
    prev, res = None, []
    for rate in (1e-3, 3e-4, 1e-4):
        r = bagnoldwf.run(Params(N=256, phi=0.75, rate=rate, strain=10.0, seed=1), prev)
        prev = r.final
        res.append(r.summary)
    for a, b in zip(res, res[1:], strict=False):
        for k in ("B_p", "B_sigma", "mu"):
            assert agree(a[k], a[k + "_err"], b[k], b[k + "_err"]), (k, a["rate"], a[k], b[k])
    # and the stress really scales: p falls by (1e-3/1e-4)^2 = 100 within the errors
    assert res[0]["p"] / res[2]["p"] == pytest.approx(100, rel=0.15)
