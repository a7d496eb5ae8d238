"""Command crosscheck: LAMMPS against the numpy reference from one sheared state."""

from __future__ import annotations

import json
import math
import sys

import numpy as np

from ..store import read_final
from ..studies import crosscheck as cc
from ..studies.crosscheck import CrossCheck, crosscheck


def _from(path):
    if path is None:
        return None

    return read_final(path)


def _table_rows(res: CrossCheck) -> list[int]:
    """Dumped steps at roughly logarithmic spacing: 1, 2, 5, 10, 20, 50, ... and the last."""
    dumped = [int(s) for s, _ in res.pos_diff_series]
    want = [m * 10**e for e in range(8) for m in (1, 2, 5)]
    rows = {min(dumped, key=lambda s, w=w: abs(math.log(s / w))) for w in want if w <= res.steps}
    return sorted(rows | {dumped[-1]})


def report(res: CrossCheck) -> str:
    """The cross-check as text: the start, first-step errors, a log-spaced table, the verdict."""
    flip_steps = np.cumsum(res.segments)[:-1].tolist()
    pos = dict((int(s), v) for s, v in res.pos_diff_series)
    vel = dict((int(s), v) for s, v in res.vel_diff_series)
    frc = dict((int(s), v) for s, v in res.force_diff_series)
    st = dict((int(s), v) for s, v in res.stress_diff_series)
    lines = [
        f"crosscheck LAMMPS vs numpy reference: N={res.N} phi={res.phi} rate={res.rate:g} "
        f"dt={res.dt:g} Q={res.Q:g} seed={res.seed}",
        f"  start: tilt {res.tilt0:.4f} Lx, {res.n_contacts} contacts "
        f"({res.n_boundary_contacts} across the sheared y boundary); {res.steps} steps in "
        f"segments {res.segments} (flip after step {', '.join(map(str, flip_steps)) or '-'})",
        f"  first running step: force rel. error {res.force_rel_err:.3g} (tol {cc.FORCE_TOL:g}), "
        f"elastic stress tensor rel. error {res.stress_rel_err:.3g} (tol {cc.STRESS_TOL:g})",
        "",
        "   step   time   max|dx| (d_s)  max|dv|      force rel.  stress rel.   (trajectory vs trajectory)",
    ]
    for s in _table_rows(res):
        lines.append(
            f"  {s:5d} {s * res.dt:6.1f}   {pos[s]:10.3e}   {vel[s]:10.3e}   "
            f"{frc[s]:10.3e}  {st[s]:10.3e}"
        )
    lam = "n/a (still at the round-off floor)" if res.lyapunov is None else f"{res.lyapunov:.3g}"
    lines += [
        "",
        f"  growth: max|dx| over the run {res.max_pos_diff:.3g} d_s, bound {res.pos_bound:.3g} "
        f"(= {cc.POS_EPS0:g} exp({cc.LAMBDA_BOUND:g} t)); fitted growth rate lambda = {lam} / tau_e.",
        "  Expected: the trajectories start equal to round-off (~1e-16 relative: summation order,",
        "  the tilt computed two ways) and part roughly as exp(lambda t), lambda the largest Lyapunov",
        "  exponent of the sheared packing; a wrong force term would show at step 1 instead.",
        f"  result: {'PASS' if res.passed else 'FAIL: ' + '; '.join(res.failures)}",
    ]
    return "\n".join(lines)


def _main_crosscheck(a) -> int:
    kw = {k: getattr(a, k) for k in ("seed", "dt", "Q", "tilt", "every", "workdir")}
    res = crosscheck(a.N, a.phi, a.rate, a.steps, start=_from(a.start), **kw)
    if a.json:
        print(json.dumps(res.as_dict()))
    else:
        print(report(res))
    if not res.passed:
        print(f"bagnoldwf crosscheck: FAILED: {'; '.join(res.failures)}", file=sys.stderr)
    return 0 if res.passed else 1


def register(subparsers) -> None:
    """Add the ``crosscheck`` sub-command (called by cli.build_parser)."""
    c = subparsers.add_parser(
        "crosscheck",
        help="run LAMMPS and the numpy reference side by side from one sheared state",
        description=cc.__doc__.split("\n\n")[0],
    )
    c.add_argument("--N", type=int, default=256, help="number of disks [256]")
    c.add_argument("--phi", type=float, default=0.85, help="packing fraction, Eq. (7) [0.85]")
    c.add_argument("--rate", type=float, default=1e-3, help="shear strain rate (1/tau_e) [1e-3]")
    c.add_argument("--steps", type=int, default=200, help="steps to compare (>= 10) [200]")
    c.add_argument("--seed", type=int, default=3, help="seed of the start configuration [3]")
    c.add_argument("--dt", type=float, default=0.1, help="time step (tau_e) [0.1]")
    c.add_argument("--Q", type=float, default=1.0, help="elasticity parameter, Eq. (6) [1]")
    c.add_argument(
        "--tilt",
        type=float,
        default=0.49,
        help="start tilt as a fraction of Lx, in [-0.5, 0.5]; near 0.5 a flip comes early [0.49]",
    )
    c.add_argument("--every", type=int, default=10, help="steps between compared dumps [10]")
    c.add_argument("--workdir", help="keep the LAMMPS files (dump, samples, log) in this folder")
    c.add_argument("--json", action="store_true", help="print one JSON object")
    c.add_argument(
        "--from",
        dest="start",
        metavar="FILE.h5",
        help="compare from the end state of a run (N and phi follow from it)",
    )
    c.set_defaults(func=_main_crosscheck)
