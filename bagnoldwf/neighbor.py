"""The neighbour-list skin for a state point (pure; d_s, tau_e): a rule of rate, box and time step.

A larger skin means fewer list builds but more pairs out of contact in every step's pass over
the list. With LAMMPS' ``neigh_modify every 1 check yes`` a build comes when some disk has
moved half the skin since the last one. Under the shear the fastest disks move with the affine
flow, about ``g = rate * L * dt`` per step across the box (and the tilted box's corners move as
much), so builds come every ~ ``skin / g`` steps. Per step the cost is then about

    (d + s)^2 * (1 + beta * g / s)

(pairs in the list ~ the area within d + s of a disk, d the mean contact distance; a build costs
beta steps' worth of pair work), smallest at ``s = (-beta g + sqrt((beta g)^2 + 8 beta g d)) / 4``.
``beta`` is fitted to the measured optimum (benchmarks/throughput.py --neighbor: 0.5 at
rate 1e-3, N = 4096; flat between 0.15 and 0.3 at 1e-5). The result is clipped to
[SKIN_MIN, SKIN_MAX] (below SKIN_MIN the non-affine motion of a dense packing, which this
estimate leaves out, makes the builds frequent) and rounded to 0.05.

The plugin deck's ``fix bagnold/nve rebuild affine`` builds from the motion relative to the
box's affine deformation instead, where the tilt costs ``cut / L`` of what it costs above, so
its builds come mostly from the non-affine motion; measured at N = 4096, rate 1e-4
(``benchmarks/kernels.py`` variants), skins 0.12-0.3 are within +-2 % there, so the rule stays.
"""

from __future__ import annotations

import math

BETA = 100.0  #: a list build in units of one step's pair work (fitted, see the docstring)
SKIN_MIN, SKIN_MAX = 0.2, 0.6  #: d_s


def skin_for(rate: float, L: float, dt: float, size_ratio: float = 1.4) -> float:
    """The skin (d_s) of a run at strain rate ``rate`` in a box of side ``L`` with time step
    ``dt``; never so large that the box side is not above twice the interaction range."""
    a = BETA * rate * L * dt
    d = 0.5 * (1.0 + size_ratio)
    # (-a + sqrt(a^2 + 8 a d)) / 4 in a form that neither overflows nor cancels
    s = 2.0 * d / (1.0 + math.sqrt(1.0 + 8.0 * d / a)) if a > 0.0 else SKIN_MIN
    s = min(max(s, SKIN_MIN), SKIN_MAX)
    s = round(s / 0.05) * 0.05
    room = 0.5 * L - size_ratio - 0.05  # Params needs L > 2 (d_big + skin)
    if room < s:
        s = math.floor(room / 0.05) * 0.05 if math.isfinite(room) else s
    return round(max(0.05, s), 2)
