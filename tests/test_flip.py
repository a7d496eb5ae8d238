"""The tilt flip keeps the Lees-Edwards image (issue 15, item 3).

Between neighbour-list rebuilds LAMMPS leaves atoms where they moved, outside the box in y as
well; the flip's ``change_box`` then wraps them into the box, and their velocities must get the
Lees-Edwards shift with them. Here disks are placed so that they
cross the top and the bottom of the box in the steps before a flip, without a rebuild, and after
the flip each must be its own Lees-Edwards image: y - Ly, x - xy (mod Lx), vx - rate Ly above
the box (the reverse below), everything else unchanged. The same for the end state the final
block writes (write_data wraps positions and leaves velocities alone).

Measured with LAMMPS 2025.7.22: change_box itself applies the Lees-Edwards velocity shift when
it wraps an atom after a run (fix deform remap v, with the run's h_rate), so the deck's explicit
``velocity all set v_vxle`` that the deck had before it shifted those disks twice (2 rate Ly),
and so did the checkpoint block with ``change_box xy delta 0.0``: both now rely on change_box
alone. write_data does not shift, so the final block keeps its line.
"""

import numpy as np
import pytest

from bagnoldwf import deck
from bagnoldwf.configuration import Config, read_data
from bagnoldwf.engine import runner
from bagnoldwf.model import Params, box_side

N, PHI, RATE, DT = 16, 0.2, 1e-2, 0.1
SKIN = 0.3  #: fixed, so that the rebuild criterion below does not depend on the tool's choice
VY = 0.4  #: 2 steps move a disk 0.08 < SKIN/2 = 0.15: no neighbour-list rebuild, no wrap


def _start() -> tuple[Config, Params]:
    """Disks on a sparse grid (no contacts), four of them 0.02 inside the top or the bottom of
    the box moving out of it, at a tilt 1.5 steps short of +Lx/2 (a flip after two steps)."""
    L = box_side(N, PHI)
    p = Params(
        N=N, phi=PHI, rate=RATE, dt=DT, strain=3 * RATE * DT, sample_strain=RATE * DT, skin=SKIN
    )
    g = (np.arange(4) + 0.5) * L / 4
    pos = np.array([(x, y) for y in g for x in g])
    vel = np.zeros((N, 2))
    vel[:, 0] = 0.01 * np.arange(N)  # distinct vx, so that a wrong shift cannot cancel
    pos[12:14, 1], vel[12:14, 1] = L - 0.02, VY  # two at the top, moving up
    pos[0:2, 1], vel[0:2, 1] = 0.02, -VY  # two at the bottom, moving down
    types = np.array([1, 2] * (N // 2))
    d = np.where(types == 1, 1.0, p.size_ratio)
    xy = 0.5 * L - 1.5 * RATE * L * DT
    cfg = Config(np.arange(1, N + 1), types, d, d**2, pos, vel, L, L, xy)
    return cfg, p


def _flip_lines(p: Params, cfg: Config) -> tuple[str, list[str]]:
    """The deck's run section for three steps from cfg: its first run and the flip block after."""
    flip_first, sched = deck.schedule(cfg.xy, cfg.Lx, cfg.Ly, RATE, DT, 3)
    assert not flip_first and [(s.n, s.flip) for s in sched] == [(2, True), (1, False)]
    lines = [ln for ln in deck.render_runs(sched, flip_first).splitlines() if ln.strip()]
    runs = [k for k, ln in enumerate(lines) if ln.startswith("run ")]
    return lines[runs[0]], lines[runs[0] + 1 : runs[1]]


def _image(before: dict, rate: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Masks of the disks above and below the box, and their Lees-Edwards image velocities."""
    Lx, Ly, _, _, ylo = before["box"]
    y = before["x"][:, 1]
    up, down = y >= ylo + Ly, y < ylo
    assert up.sum() == 2 and down.sum() == 2, "the disks did not leave the box before the flip"
    shift = rate * Ly  # the Lees-Edwards velocity of the image one box up
    return up, down, before["v"][:, 0] - np.where(up, shift, 0.0) + np.where(down, shift, 0.0)


def test_flip_keeps_the_lees_edwards_image(tmp_path):
    cfg, p = _start()
    first_run, flip = _flip_lines(p, cfg)
    assert flip, "the deck has no flip block"
    with runner.engine(p, cfg, tmp_path, pair="harmonic") as lmp:
        lmp.command(first_run)
        before = runner.snapshot(lmp)
        for ln in flip:
            lmp.command(ln)
        after = runner.snapshot(lmp)
    Lx, Ly, xy_b, xlo, ylo = before["box"]
    assert after["box"][2] == pytest.approx(xy_b - Lx)  # the flip happened
    y = before["x"][:, 1]
    up, down, vx = _image(before, RATE)
    np.testing.assert_allclose(after["v"][:, 0], vx, rtol=0, atol=1e-12)
    np.testing.assert_allclose(after["v"][:, 1], before["v"][:, 1], rtol=0, atol=1e-15)
    dy = np.where(up, -Ly, 0.0) + np.where(down, Ly, 0.0)
    np.testing.assert_allclose(after["x"][:, 1], y + dy, rtol=0, atol=1e-9)
    assert np.all((after["x"][:, 1] >= ylo) & (after["x"][:, 1] < ylo + Ly))
    # x of the image: x - xy above the box (x + xy below), equal modulo the box side Lx
    dx = after["x"][:, 0] - (before["x"][:, 0] + np.sign(dy) * xy_b)
    np.testing.assert_allclose(np.remainder(dx + 0.5 * Lx, Lx) - 0.5 * Lx, 0.0, atol=1e-9)


def test_final_state_is_the_lees_edwards_image(tmp_path):
    """The end state written by the final block (the start of the next rate of a chain)."""
    cfg, p = _start()
    first_run, _ = _flip_lines(p, cfg)
    with runner.engine(p, cfg, tmp_path, pair="harmonic") as lmp:
        lmp.command(first_run)
        before = runner.snapshot(lmp)
        lmp.commands_string(deck.template("final"))
    end = read_data((tmp_path / "final.data").read_text(), {1: 1.0, 2: p.size_ratio**2})
    _, _, vx = _image(before, RATE)
    np.testing.assert_allclose(end.vel[:, 0], vx, rtol=0, atol=1e-12)
    np.testing.assert_allclose(end.vel[:, 1], before["v"][:, 1], rtol=0, atol=1e-15)
    assert np.all((end.pos[:, 1] >= 0) & (end.pos[:, 1] < end.Ly))
