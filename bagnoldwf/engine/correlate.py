"""The in-run accumulation of the velocity correlations (correlation.py) in an embedded LAMMPS.

LAMMPS offers no compute of a velocity correlation, and the wheel's LAMMPS has no PYTHON package
(no fix python/invoke), so the embedded engine adds ``fix external pf/callback`` after the deck's
setup (a post_force fix, defined last: the forces are complete when it is called) and sums each
sample in numpy (an FFT on a grid of d_s/2 bins). At post_force of step n LAMMPS holds x(n) and
v(n - 1/2); the callback takes the step's end velocity v(n) = v(n - 1/2) + dt f(n) / (2 m), the
update fix nve's (and the plugin's bagnold/nve's) final_integrate makes next, so a sample is that
of the fix print's row at step n. The fix adds no force (its array stays zero: f + 0.0 is f), no
energy and no virial, so the trajectory is bit for bit the one without it. Its setup calls back
too, at the first step of every ``run`` (a segment after a flip or a checkpoint, a resumed leg),
with the step's full-step velocities: such a call, at a step already seen, is no sample.

The samples of the steady window (samples.steady's, after the discarded fraction) are summed into
about correlation.ROWS block rows, each appended to the work folder's correlation file as it
completes; a resumed run keeps the rows through its checkpoint (a block cut by the kill is lost,
and the row count says so). Under mpiexec (ranks > 1) no callback can reach the lmp executable:
such a run has no curve and its summary says why.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

from .. import correlation, scene
from ..model import Params
from ..options import RunOptions

FIX_ID = "bagnoldwf_corr"


@dataclass(frozen=True)
class Plan:
    """What a run accumulates: a sample every ``every`` steps from step ``first`` (the steady
    window), ``block`` samples per row, on ``nbins`` = (nx, ny) bins; rate (1/tau_e), dt (tau_e);
    ``step0``: the step the leg starts at (its setup's call is no sample)."""

    every: int
    first: int
    block: int
    nbins: tuple[int, int]
    rate: float
    dt: float
    step0: int = 0

    def as_attrs(self) -> dict:
        return {"every_steps": self.every, "first_step": self.first, "block_samples": self.block,
                "nx": self.nbins[0], "ny": self.nbins[1]}  # fmt: skip


def plan(
    p: Params, opts: RunOptions, Lx: float, Ly: float, step0: int = 0
) -> tuple[Plan | None, str]:
    """(the Plan, "") of a run (its leg from ``step0``) that accumulates, or (None, why not)."""
    if opts.correlation == "off":
        return None, "not accumulated: correlation = off"
    if opts.correlation == "auto" and scene.rheology(p) != "Bagnold":
        return None, f"not accumulated: correlation = auto in a {scene.rheology(p)} scene"
    if opts.ranks > 1:
        return None, "not accumulated: a run on several ranks (mpiexec lmp) has no callback"
    every = correlation.every_steps(p.sample_every)
    first = correlation.kept_steps(p.nsteps, p.sample_every, p.discard)
    first = every * math.ceil(max(first, every) / every)
    if first > p.nsteps:  # no fix, no callback: the run is as it was before the correlations
        return None, (f"not accumulated: no sample in the steady window (one per {every} steps "
                      f"from step {first}, the run has {p.nsteps})")  # fmt: skip
    n = max(1, (p.nsteps - first) // every + 1)
    block = max(1, round(n / correlation.ROWS))
    return Plan(every, first, block, correlation.grid(Lx, Ly), p.rate, p.dt, step0), ""


class Sampler:
    """The callback of one embedded LAMMPS: sums samples into block rows appended to the work
    folder's ``correlation`` file; ``error`` holds the first exception a sample raised (the run
    goes on, its curve is dropped: the folder's ``correlation_failed`` says why). At the end of
    the leg the callback's CPU seconds go to ``correlation_cost`` (one line per leg: the run
    file's callback_cpu_seconds, the accumulation's cost measured in the run)."""

    def __init__(self, lmp, pl: Plan, wf):
        self.lmp, self.plan, self.wf = lmp, pl, wf
        self.path = Path(wf.correlation)
        self.acc = correlation.Accumulator(pl.block)
        self.error: BaseException | None = None
        self.seconds = 0.0  #: CPU time of the LAMMPS thread spent in the callback
        self.last = pl.step0  #: the step of the last call

    def attach(self) -> None:
        """Define the fix (after the deck's setup: the last post_force fix) and its callback."""
        # Napply = Ncall: the zero forces are added on the sampled steps only (N additions a step
        # would be ~2 % of a plugin step)
        every = self.plan.every
        self.lmp.command(f"fix {FIX_ID} all external pf/callback {every} {every}")
        self.lmp.command(f"fix_modify {FIX_ID} energy no virial no")
        self.lmp.set_fix_external_callback(FIX_ID, self._callback)

    def _callback(self, _caller, step, nlocal, _tag, x, _fext) -> None:
        # fix external's setup calls it too, at the first step of every run command: at a
        # segment's start (a flip, a checkpoint) a step sampled at the end of the one before,
        # and at a resumed leg's checkpoint step, with the full-step velocities: never a sample
        if step <= self.last:
            return
        self.last = step
        if step < self.plan.first or self.error is not None:
            return
        t0 = time.thread_time()
        try:
            self._sample(int(step), int(nlocal), x)
        except Exception as e:  # noqa: BLE001 - an exception cannot cross the C callback
            self.error = e
        self.seconds += time.thread_time() - t0

    def _sample(self, step: int, n: int, x) -> None:
        lmp = self.lmp
        v = lmp.numpy.extract_atom("v", nelem=n, dim=3)[:, :2]
        f = lmp.numpy.extract_atom("f", nelem=n, dim=3)[:, :2]
        m = lmp.numpy.extract_atom("rmass", nelem=n)
        v_end = v + (0.5 * self.plan.dt) * f / m[:, None]
        lo, hi, xy, _yz, _xz, _per, _chg = lmp.extract_box()
        box = (hi[0] - lo[0], hi[1] - lo[1], xy, lo[0], lo[1])
        sums = correlation.sample(x[:n, :2], v_end, box, self.plan.rate, self.plan.nbins)
        self._append(self.acc.add(step, sums))

    def _append(self, row) -> None:
        """Append a completed block row (None: no row completed) to the work folder's file."""
        if row is not None:
            with open(self.path, "a") as fh:
                fh.write(correlation.format_row(row))

    def close(self) -> None:
        """Record the leg's callback CPU seconds, then append the last, partial block (a run's end
        is not a multiple of the block), or say why the curve is dropped."""
        with open(self.wf.correlation_cost, "a") as fh:
            fh.write(f"{self.seconds!r}\n")
        if self.error is not None:
            msg = f"the sample at a step failed: {type(self.error).__name__}: {self.error}"
            Path(self.wf.correlation_failed).write_text(msg + "\n")
            return
        self._append(self.acc.flush())
