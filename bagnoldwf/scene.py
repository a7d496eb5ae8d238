"""The effects a scene switches beyond the paper's model (pure): dissipation and ensemble.

Which deck blocks and LAMMPS variables each effect needs, so that a deck holds only those; deck.py
composes them. Units: d_s, k_e, m_s, tau_e (model.py).

Dissipation (``Params.dissipation``; the models of Vagberg, Olsson, Teitel, PRL 112, 208303 (2014)):

- CDn, Eq. (3): the stock block pair_harmonic.lmp (granular normal damping) or the plugin.
- CDt: pair_harmonic_cdt.lmp, the granular style with tangential damping equal to the normal one
  (``damping velocity``: a constant k_d, not mass-scaled) and its Coulomb cap lifted, so
  f_dis = -k_d (v_i - v_j); no rotations (fix nve, omega = 0).
- RD: pair_harmonic_rd.lmp (elastic only) + reservoir.lmp, fix addforce with
  f_i = -k_d (v_i - rate (y_i - y_c) e_x), y_c the box centre (reference.affine_centre_velocities).

With the plugin (``pair = "plugin"``, and ``"auto"`` where it builds, else the stock blocks above):

- CDn: pair_plugin.lmp.
- CDt: pair_plugin_cdt.lmp, ``pair_style bagnold ... dissipation cdt`` (the scalar kernel).
- RD: pair_plugin_rd.lmp (``k_d`` = 0 in the pair style) + the reservoir force: pair_plugin_reservoir.lmp
  (``fix bagnold/reservoir k_d rate``, the same force in one compiled loop) when the caller passes
  ``pair`` to :func:`extra_blocks`, else the stock reservoir.lmp (the same force, fix addforce).

Ensemble (``Params.ensemble``): "volume" (shear.lmp, fix deform), or "pressure"
(shear_pressure.lmp): fix deform/pressure holds the elastic normal pressure p_yy at
``Params.pressure`` by moving the box height Ly about its centre, d ln Ly/dt = (p_yy - P)/(P tau_b)
with tau_b = barostat_strain / rate, capped at |d ln Ly/dt| <= rate, while xy erate/rescale keeps the
strain rate at ``rate`` as Ly moves. Because Ly moves, the tilt's flip times are not known in advance:
the run is cut into segments of at most FLIP_CHECK of a flip period and the tilt is flipped after any
segment that took it beyond +Lx/2 (LAMMPS ``if``), so it stays within [-Lx/2, (1/2 + FLIP_CHECK
Ly/Ly0) Lx].

The dilation under ``remap v`` moves no atom; it reaches the disks through their images, whose
velocity LAMMPS offsets by h_rate = (rate Ly, h_y) when they wrap or are ghosts. A disk wrapped in y
then gets a y kick h_y against neighbours that do not follow a dilation profile (the box breathes,
the disks do not): a perturbation at the boundary whose size is the dilation rate, ~0.1 rate in
steady state at tau_b = 1/rate (|p_yy - P| ~ 0.1 P). Measured with LAMMPS 2025.7.22, h_y is
d ln Ly/dt, not dLy/dt (fix deform/pressure stores the strain rate; later LAMMPS sources multiply
by Ly): the smaller kick. The end state (deck final block) shifts x only.
"""

from __future__ import annotations

import math

from .model import D_SMALL, Params

#: in the pressure ensemble, the tilt is checked for a flip every FLIP_CHECK of a flip period Lx/(rate Ly)
FLIP_CHECK = 0.05
#: |d ln Ly/dt| <= BARO_MAX_RATE_FACTOR * rate: from a start far from the target the box height moves
#: no faster than the shear strain (a shock-free approach), in steady state the cap never binds
BARO_MAX_RATE_FACTOR = 1.0


#: the physical effects a scene can switch, for `bagnoldwf scenes` (the outputs: options.OUTPUTS)
EFFECTS = {
    "alpha": "elastic exponent, Eq. (1): 2 harmonic (default), 2.5 Hertzian (plugin pair style)",
    "Q": "elasticity parameter Q = sqrt(m_s k_e)/(k_d d_s), Eq. (6): damping k_d = 1/Q (default 1)",
    "size_ratio": "big/small diameter ratio (default 1.4); masses stay proportional to area",
    "dissipation": "CDn (default): normal contact damping, Eq. (3), Bagnoldian; CDt: damping of "
    "the full relative velocity at contact, Bagnoldian for nearly elastic collisions (large Q), "
    "Newtonian at Q = 1; RD: reservoir damping relative to the affine flow, no contact damping, "
    "Newtonian (CDt, RD: the plugin and the stock deck)",
    "ensemble": "volume (default): fixed box at phi; pressure: the box height holds the elastic "
    "normal pressure p_yy at --pressure (phi measured, its mean and error in the table)",
    "pressure": "target elastic normal pressure p_yy of --ensemble pressure (k_e/d_s^2)",
    "barostat_strain": "coupling time tau_b = barostat_strain/rate of --ensemble pressure (default 1)",
}


def rheology(p: Params) -> str:
    """The flow law of a scene's dissipation: "Bagnold" (stress ~ rate^2, the coefficient
    p/rate^2: CDn; CDt for nearly elastic collisions, Q > 1) or "Newtonian" (stress ~ rate, the
    coefficient p/rate: RD; CDt at Q <= 1) (Vagberg, Olsson, Teitel, PRL 112, 208303 (2014))."""
    if p.dissipation == "RD" or (p.dissipation == "CDt" and p.Q <= 1):
        return "Newtonian"
    return "Bagnold"


class EffectError(ValueError):
    """An effect that the chosen formulation or output cannot give (names both)."""


def stock_only(p: Params) -> bool:
    """True when the plugin cannot run this model, so that auto takes the stock deck: never now
    (the plugin has CDn, CDt and RD; auto still falls back to the stock deck where it cannot build)."""
    return False


def pair_block(p: Params, pair: str) -> str:
    """The contact-force block of this formulation and dissipation."""
    if p.dissipation == "CDn":
        return f"pair_{pair}"
    return f"pair_{pair}_{p.dissipation.lower()}"


def extra_blocks(p: Params, pair: str = "harmonic") -> list[str]:
    """Blocks after the pair block: the RD reservoir force (the plugin fix with pair='plugin')."""
    if p.dissipation != "RD":
        return []
    return ["pair_plugin_reservoir"] if pair == "plugin" else ["reservoir"]


def shear_block(p: Params) -> str:
    return "shear_pressure" if p.ensemble == "pressure" else "shear"


def sample_tags(p: Params) -> tuple[str, ...]:
    """Sample-column tags (samples.COLUMNS ``output``) the effects add: phi in the pressure ensemble."""
    return ("ensemble=pressure",) if p.ensemble == "pressure" else ()


def check_outputs(p: Params, outputs) -> None:
    """Refuse outputs whose meaning the effect breaks."""
    if "dissipative" in outputs and p.dissipation != "CDn":
        why = {
            "RD": "RD has no contact damping, its reservoir force is one-body and has no pair virial",
            "CDt": "the CDt damping is not central and a LAMMPS virial holds sum r_x f_y, not the "
            "shear stress -sum f_x r_y that does work on the flow (reference.Forces.p_dis has both)",
        }[p.dissipation]
        raise EffectError(
            f"output 'dissipative' is not available with dissipation={p.dissipation!r}: {why}"
        )


def barostat_tau(p: Params) -> float:
    """Coupling time tau_b = barostat_strain / rate of the pressure ensemble (tau_e)."""
    return p.barostat_strain / p.rate


def values(p: Params) -> dict[str, float]:
    """The numbers the effect blocks use (deck.py writes them as LAMMPS variables)."""
    if p.ensemble != "pressure":
        return {}
    area = math.pi * p.N / 2.0 * ((D_SMALL / 2) ** 2 + (p.d_big / 2) ** 2)
    return {
        "p_target": float(p.pressure),
        "baro_gain": 1.0 / barostat_tau(p),
        "baro_max_rate": BARO_MAX_RATE_FACTOR * p.rate,
        "phi_area": area,  # phi = phi_area / (Lx Ly), Eq. (7)
    }


def check_segments(Lx: float, Ly: float, rate: float, dt: float, nsteps: int) -> list[int]:
    """Segments of the pressure ensemble: runs of at most FLIP_CHECK of a flip period Lx/(rate Ly dt)
    steps (at least one step), adding up to nsteps; the tilt is checked for a flip after each."""
    n = max(1, math.floor(FLIP_CHECK * Lx / (rate * Ly * dt)))
    return [n] * (nsteps // n) + ([nsteps % n] if nsteps % n else [])
