"""The velocity correlations (correlation.py): known fields give their curves and lengths back,
the affine subtraction and the Lees-Edwards shift are the right way round, the rows round-trip."""

import math

import numpy as np
import pytest

from bagnoldwf import correlation as K

L, TILT, RATE = 40.0, 13.7, 0.01  # a tilt that is no multiple of a bin: the shift interpolates
N = 20000
#: bin averaging over b = d_s/2 damps cos(k r) by ~(k b)^2/12 (< 1e-3 at k <= 2 pi/10), the
#: random positions add pair noise ~ A^2/sqrt(pairs per bin ~ 3e3); 0.02 A^2 is a wide bound
TOL = 0.02


def _images(rng, pos, vel, frac=0.3):
    """Move a fraction of the disks to the image r + b, with the image's velocity (remap v)."""
    sel = rng.random(len(pos)) < frac
    pos, vel = pos.copy(), vel.copy()
    pos[sel] += [TILT, L]
    vel[sel, 0] += RATE * L
    return pos, vel


def _plane_wave(rng, n=2, m=1, amp=1.0):
    """Random disks in the tilted box with u_x = amp cos(k.r), u_y = amp cos(k_x x): k fits the
    Lees-Edwards lattice (k.a = 2 pi n, k.b = 2 pi m), so u is periodic under both edges."""
    s = rng.random((N, 2))
    pos = np.c_[s[:, 0] * L + s[:, 1] * TILT, s[:, 1] * L]
    kx = 2 * np.pi * n / L
    ky = (2 * np.pi * m - kx * TILT) / L
    u = np.c_[amp * np.cos(kx * pos[:, 0] + ky * pos[:, 1]), amp * np.cos(kx * pos[:, 0])]
    vel = u.copy()
    vel[:, 0] += RATE * pos[:, 1]  # the affine shear flow on top
    return (*_images(rng, pos, vel), kx, ky)


def _curves(pos, vel):
    nb = K.grid(L, L)
    s = K.sample(pos, vel, (L, L, TILT, 0.0, 0.0), RATE, nb)
    x, y = K.distances(L, nb[0]), K.distances(L, nb[1])
    return x, y, s["x_uy"] / s["nx"], s["y_ux"] / s["ny"]


def test_a_plane_wave_gives_its_cosines_along_and_across_the_flow():
    """C_x of u_y = cos(k_x x) is cos(k_x r)/2; C_y of u_x at fixed x is cos(k_y r)/2, k_y set by
    the tilt (the rows past the top are the bottom ones moved by xy): both ways round checked."""
    pos, vel, kx, ky = _plane_wave(np.random.default_rng(1))
    x, y, cx, cy = _curves(pos, vel)
    assert np.abs(cx[1:] - 0.5 * np.cos(kx * x[1:])).max() < TOL
    assert np.abs(cy[1:] - 0.5 * np.cos(ky * y[1:])).max() < TOL
    # the curve at y is not the untilted one: the shift is seen (cos(2 pi m r/L) differs by >> TOL)
    assert np.abs(cy[1:] - 0.5 * np.cos(2 * np.pi * y[1:] / L)).max() > 10 * TOL


def test_the_affine_flow_is_subtracted_with_its_sign():
    """u = v - rate y e_x: the flow rate y e_x itself leaves nothing; with the sign wrong it would
    leave a profile 2 rate y of amplitude rate L >> u, which C_y of u_x shows at once."""
    rng = np.random.default_rng(2)
    pos, vel, _kx, ky = _plane_wave(rng, amp=0.1 * RATE * L)
    _x, y, _cx, cy = _curves(pos, vel)
    amp2 = (0.1 * RATE * L) ** 2
    assert np.abs(cy[1:] - 0.5 * amp2 * np.cos(ky * y[1:])).max() < TOL * amp2
    # the pure flow: u = 0 for every disk, at every image
    s = rng.random((500, 2)) * L
    flow = np.c_[RATE * s[:, 1], np.zeros(500)]
    assert np.abs(K.non_affine(*_images(rng, s, flow), RATE)).max() < 1e-12


def _rows(rng, lam, samples=64, block=4, noise=0.3):
    """Block rows of samples of u_y = cos(2 pi x/lam + phase) + white noise, random phase each."""
    acc = K.Accumulator(block)
    nb = K.grid(L, L)
    for k in range(samples):
        pos = rng.random((4000, 2)) * L
        ph = rng.uniform(0, 2 * np.pi)
        uy = np.cos(2 * np.pi * pos[:, 0] / lam + ph) + noise * rng.normal(size=len(pos))
        vel = np.c_[RATE * pos[:, 1] + noise * rng.normal(size=len(pos)), uy]
        acc.add(100 * (k + 1), K.sample(pos, vel, (L, L, 0.0, 0.0, 0.0), RATE, nb))
    assert acc.flush() is None  # samples a multiple of the block: nothing left over
    return np.array(acc.rows), nb


@pytest.mark.parametrize("lam", [8.0, 13.333333333333334])
def test_a_known_correlation_length_is_found_with_an_interval_around_it(lam):
    """cos(2 pi x/lam) has its first minimum at lam/2: xi within a tenth of a bin, inside its
    bootstrap interval, L/xi = L/(lam/2)."""
    rows, nb = _rows(np.random.default_rng(3), lam)
    s = K.summary(rows, nb, L, L)
    assert s["xi_reason"] == ""
    assert abs(s["xi"] - lam / 2) < 0.1 * K.BIN
    assert s["xi_lo"] <= s["xi"] <= s["xi_hi"] and s["xi_hi"] - s["xi_lo"] < K.BIN
    assert s["L_over_xi"] == pytest.approx(L / s["xi"])
    cur = K.reduce(rows, nb, L, L)
    assert cur.n_samples == 64 and cur.n_groups == K.GROUPS
    # the jackknife error is the scatter of the curve: the noise is ~1/sqrt(pairs) of each bin
    assert np.all(np.isfinite(cur.err["x_uy"])) and 0 < np.median(cur.err["x_uy"][1:]) < 0.05


def test_no_minimum_inside_half_the_box_is_said_not_invented():
    """u_y depending on y only: C_x is flat, no minimum; xi NaN, the reason names L/2."""
    rng = np.random.default_rng(4)
    acc, nb = K.Accumulator(1), K.grid(L, L)
    for k in range(8):
        pos = rng.random((4000, 2)) * L
        vel = np.c_[RATE * pos[:, 1], np.cos(2 * np.pi * pos[:, 1] / L + k)]
        acc.add(k + 1, K.sample(pos, vel, (L, L, 0.0, 0.0, 0.0), RATE, nb))
    s = K.summary(np.array(acc.rows), nb, L, L)
    assert math.isnan(s["xi"]) and math.isnan(s["L_over_xi"]) and math.isnan(s["xi_lo"])
    assert "no negative minimum" in s["xi_reason"] and "L/2" in s["xi_reason"]


def test_rows_round_trip_and_a_cut_line_is_dropped():
    rows, nb = _rows(np.random.default_rng(5), 8.0, samples=8, block=2)
    text = "".join(K.format_row(r) for r in rows)
    back = K.parse_rows(text + text[: len(text) // 9])  # a last line cut by a kill
    assert np.array_equal(back, rows)
    assert np.array_equal(K.parse_rows(text, through_step=400), rows[:2])
    assert K.split_row(rows[0], nb)["x_uy"].shape == (nb[0] // 2 + 1,)
    with pytest.raises(ValueError, match="expected"):
        K.split_row(rows[0][:-1], nb)


def test_the_cadence_keeps_the_cost_bound_and_the_steady_window():
    assert K.every_steps(100) == K.every_steps(10) == K.MIN_STEPS == 5000
    assert K.every_steps(3000) == 6000 and K.every_steps(7000) == 7000
    # samples.steady: strain >= first + discard (last - first), the first sample at sample_every
    assert K.kept_steps(10000, 100, 0.2) == 100 + 0.2 * 9900
