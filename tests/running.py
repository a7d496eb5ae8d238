"""A LAMMPS snapshot after a running step, in the form bagnoldwf.reference takes (shared by the
tests that compare LAMMPS' forces and stresses with the reference)."""

from __future__ import annotations

from bagnoldwf import reference as R


def running_state(s: dict, p) -> tuple:
    """Positions from the box corner, the half-step velocities v - f dt/(2m) the damping saw, the
    diameters, and the box with the tilt of the step the forces were computed at (fix deform
    moves the tilt at the end of the step)."""
    Lx, Ly, xy, xlo, ylo = s["box"]
    vhalf = s["v"] - s["f"] * p.dt / (2 * s["rmass"][:, None])
    return s["x"] - [xlo, ylo], vhalf, 2 * s["radius"], R.Box(Lx, Ly, xy - p.rate * Ly * p.dt)


def ref_params(p) -> R.RefParams:
    """The reference's parameters of a run's Params (k_e = 1, its k_d, alpha, rate, dissipation)."""
    return R.RefParams(k_e=1.0, k_d=p.k_d, alpha=p.alpha, rate=p.rate, dissipation=p.dissipation)
