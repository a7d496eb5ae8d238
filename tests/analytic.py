"""Brute-force Eqs. (2), (3), (8) for tests: every pair, every periodic image, written from the
paper's formulas (independent of the decks' pair tables and of bagnoldwf.reference)."""

from __future__ import annotations

import numpy as np


def forces(pos, vel, diam, Lx, Ly, xy, rate, k_e=1.0, k_d=1.0, alpha=2.0):
    """Elastic and dissipative forces (N, 2) and the elastic pressure tensor (2, 2).

    The image of particle j shifted by (nx, ny) periods sits at x_j + nx Lx + ny xy, y_j + ny Ly
    and moves with vx_j + ny rate Ly (Lees-Edwards)."""
    n = len(pos)
    fel, fdis = np.zeros((n, 2)), np.zeros((n, 2))
    pel = np.zeros((2, 2))
    for i in range(n):
        for j in range(n):
            for ny in (-1, 0, 1):
                for nx in (-2, -1, 0, 1, 2):
                    if i == j and nx == 0 and ny == 0:
                        continue
                    rj = pos[j] + np.array([nx * Lx + ny * xy, ny * Ly])
                    vj = vel[j] + np.array([ny * rate * Ly, 0.0])
                    rij = pos[i] - rj
                    r = np.hypot(*rij)
                    dij = 0.5 * (diam[i] + diam[j])
                    if r >= dij:
                        continue
                    rhat = rij / r
                    f = (k_e / dij) * (1 - r / dij) ** (alpha - 1) * rhat
                    fel[i] += f
                    fdis[i] += -k_d * np.dot(vel[i] - vj, rhat) * rhat
                    pel += 0.5 * np.outer(f, rij)  # each pair visited twice
    return fel, fdis, pel / (Lx * Ly)
