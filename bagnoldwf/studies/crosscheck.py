"""LAMMPS against the numpy reference, side by side from one state: ``bagnoldwf crosscheck``.

One configuration (random disks, overlaps damped out, then sheared a little, with the tilt put
just below a flip) is written as a LAMMPS start; the deck's own run section (its segments and
tilt flips) runs it for ``steps`` steps while a dump records positions, velocities and forces and
the deck's sample file records the elastic pressure tensor (Eq. 8) at every step. The reference
(`reference.step_lammps`) integrates the same state, re-initialised at every segment start as
LAMMPS' setup does (first force from full-step velocities and the current tilt).

What agreement means. At the first running step both sides evaluate Eqs. (2), (3), (8) on the same
positions (the reference is evaluated on LAMMPS' own step-1 positions and half-step velocities), so
forces and stress must agree to float64 round-off (1e-14..1e-13 relative to the largest force, set
by LAMMPS' ghost images at x + Lx rounded to an ulp of L; a few 1e-15 for the stress tensor).
Afterwards the two trajectories differ only by round-off (summation order; LAMMPS' wrap through
fractional coordinates; the tilt, which LAMMPS computes as xy0 + rate*Ly*t and the reference as a
running sum), amplified by the chaotic dynamics of a dense packing: roughly as exp(lambda t) with
lambda the largest Lyapunov exponent (0.02-0.3 / tau_e measured, see LAMBDA_BOUND). A wrong model term instead shows at the first step, at the relative size of that term.

Positions are compared modulo the Lees-Edwards lattice {m a + k b} with b = (xy, Ly) the tilt the
step's forces used (LAMMPS wraps atoms only when it rebuilds neighbour lists, the reference every
step); an image shift k in y comes with the velocity shift k*rate*Ly.

(About 470 lines: the start state, the two sides and the comparison with its tolerances are one
argument, read together; the report text lives in cli/crosscheck.py.)
"""

from __future__ import annotations

import math
import shutil
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .. import deck, samples
from .. import reference as R
from ..configuration import Config
from ..engine import runner
from ..model import ParameterError, Params, packing_fraction
from ..options import RunOptions

#: First-step tolerances, relative to the largest force / pressure-tensor component. The floor is
#: LAMMPS' ghost images, placed at x + Lx etc. rounded to an ulp of L: ~ulp(L) k_e/d^2 over the
#: largest force, 1e-14..1e-13 measured (the stress, a sum over all contacts, a few 1e-15). 1e-10
#: leaves three decades above that and is still ~1e6 below the smallest model term the check must
#: see (damping forces of k_d * rate * d ~ 1e-4 of the elastic ones at rate 1e-4).
FORCE_TOL = 1e-10
STRESS_TOL = 1e-10

#: Round-off growth bound for the trajectories: max |dx| <= POS_EPS0 * exp(LAMBDA_BOUND * t)
#: (d_s, t in tau_e). POS_EPS0: the step-1 difference is 1e-14 (a few ulps of coordinates of O(10-50)
#: d_s, which LAMMPS rounds through fractional coordinates when it wraps). LAMBDA_BOUND: measured
#: growth rates are 0.02-0.06 / tau_e at Q = 1 (N 64-512, phi 0.80-0.90, rate 1e-4..1e-2; 0.17 at
#: rate 0.1), 0.1 at Q = 10 and 0.3 at Q = 100; 0.5 is above all of them. Once the bound passes ~1e-3 d_s the
#: trajectory part of the check says nothing any more (chaos), only the first step does.
POS_EPS0 = 1e-13
EVERY = 10  #: steps between compared dumps, by default
LAMBDA_BOUND = 0.5

#: differences below this (d_s) are at the round-off floor of the coordinates and say nothing of
#: growth; the Lyapunov fit uses only larger ones
_FLOOR = 1e-13
#: ... and the fit stops where the difference nears the contact scale (saturation of the growth)
_SATURATED = 1e-4


@dataclass
class CrossCheck:
    """Result of one side-by-side run. Errors are relative to the largest magnitude of the quantity.

    force_rel_err, stress_rel_err: max |f_lmp - f_ref| / max |f_ref| and max |P_lmp - P_ref| /
    max |P_ref| at the first running step (step 1). steps, segments (their step counts), flips.
    max_pos_diff (d_s), max_vel_diff (d_s/tau_e): over the whole run, modulo the LE lattice.
    pos_diff_series, vel_diff_series, force_diff_series: [step, value] at each dumped step;
    stress_diff_series: [step, relative error] at every step. lyapunov: the slope (1/tau_e) of
    ln(max |dx|) against time over the points above the round-off floor (None if fewer than three);
    pos_bound: POS_EPS0 * exp(LAMBDA_BOUND * t_end). passed: all three criteria hold.
    """

    N: int
    phi: float
    rate: float
    dt: float
    Q: float
    seed: int
    steps: int
    tilt0: float
    segments: list[int]
    flips: int
    n_contacts: int
    n_boundary_contacts: int
    force_rel_err: float
    stress_rel_err: float
    max_pos_diff: float
    max_vel_diff: float
    max_stress_rel_diff: float
    pos_bound: float
    lyapunov: float | None
    passed: bool
    failures: list[str] = field(default_factory=list)
    pos_diff_series: list[list[float]] = field(default_factory=list)
    vel_diff_series: list[list[float]] = field(default_factory=list)
    force_diff_series: list[list[float]] = field(default_factory=list)
    stress_diff_series: list[list[float]] = field(default_factory=list)

    def as_dict(self) -> dict:
        return asdict(self)


# ------------------------------------------------------------------------------------------------
# the start state
# ------------------------------------------------------------------------------------------------


def start_state(
    N: int,
    phi: float,
    rate: float,
    *,
    seed: int = 3,
    tilt: float = 0.49,
    dt: float = 0.1,
    Q: float = 1.0,
    relax_steps: int = 100,
    shear_steps: int = 200,
) -> Config:
    """A dense, lightly sheared state with its tilt at ``tilt`` * Lx (in [-0.5, 0.5]).

    Random disks (reference.random_bidisperse, seeded) whose overlaps are damped out by
    ``relax_steps`` Heun steps at rate 0, then the affine flow plus a noise of 10 % of the shear
    velocity rate*L, sheared for ``shear_steps`` steps of dt (tau_e) with k_d = 1/Q. The start tilt is
    set back so that the shear ends on the requested one. Lengths d_s, velocities d_s/tau_e.
    """
    if not -0.5 <= tilt <= 0.5:
        raise ValueError(f"tilt must be in [-0.5, 0.5] (a fraction of Lx), got {tilt}")
    rng = np.random.default_rng(seed)
    L = R.box_side(N, phi)
    xy0 = (tilt - shear_steps * rate * dt) * L
    xy0 -= L * math.floor(xy0 / L + 0.5)  # the same lattice, tilt in [-L/2, L/2)
    pos, diam, mass, box = R.random_bidisperse(N, phi, rng, xy=xy0)
    k_d = 1.0 / Q
    s = R.init(pos, np.zeros((N, 2)), diam, mass, box, k_d=k_d)
    for _ in range(relax_steps):
        s = R.step_heun(s, dt)
    vel = R.affine_velocities(s.pos, box, rate) + rng.normal(0.0, 0.1 * rate * L, (N, 2))
    s = R.init(s.pos, vel, diam, mass, box, k_d=k_d, rate=rate)
    for _ in range(shear_steps):
        s = R.step_lammps(s, dt)
    s = R.init(s.pos, s.vel, diam, mass, s.box, k_d=k_d, rate=rate)  # wrapped with the final tilt
    return Config(
        ids=np.arange(1, N + 1),
        types=np.where(diam == R.D_SMALL, 1, 2),
        diameters=np.array(diam, dtype=float),
        masses=np.array(mass, dtype=float),
        pos=np.array(s.pos),
        vel=np.array(s.vel),
        Lx=box.Lx,
        Ly=box.Ly,
        xy=s.box.xy,
    )


# ------------------------------------------------------------------------------------------------
# the two sides
# ------------------------------------------------------------------------------------------------


def _dump_steps(steps: int, every: int) -> list[int]:
    """Step 1, then every multiple of ``every``, and the last step."""
    return sorted({1, *range(every, steps + 1, every), steps})


def parse_dump(text: str) -> dict[int, dict[str, np.ndarray]]:
    """A LAMMPS custom dump ``id x y vx vy fx fy`` (sorted by id) -> {step: arrays, xy: tilt}."""
    frames: dict[int, dict[str, np.ndarray]] = {}
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        if lines[i].startswith("ITEM: TIMESTEP"):
            step = int(lines[i + 1])
            n = int(lines[i + 3])
            xy = float(lines[i + 5].split()[2])
            a = np.array([ln.split() for ln in lines[i + 9 : i + 9 + n]], dtype=float)
            if a.shape != (n, 7):
                raise ValueError(f"dump frame at step {step} is truncated or malformed")
            frames[step] = {
                "id": a[:, 0].astype(np.int64),
                "x": a[:, 1:3],
                "v": a[:, 3:5],
                "f": a[:, 5:7],
                "xy": xy,
            }
            i += 9 + n
        else:
            i += 1
    return frames


def parse_stress(text: str) -> dict[int, np.ndarray]:
    """The deck's sample file -> {step: elastic pressure tensor (2, 2)} for running steps.

    samples.parse keeps the running step's row at a flip (a new ``run`` prints its setup's row for
    the same step too) and drops the setup row of step 0."""
    s = samples.parse(text)
    return {
        int(step): np.array([[xx, xy], [xy, yy]])
        for step, xx, yy, xy in zip(s["step"], s["pxx_el"], s["pyy_el"], s["pxy_el"], strict=True)
    }


def run_lammps(p: Params, cfg: Config, wd: Path, every: int):
    """Run the deck's segment schedule from ``cfg`` once; (dump frames, stress by step, deck)."""
    wd = Path(wd)
    start = deck.DataStart(str(wd / "start.data"), cfg.Lx, cfg.Ly, cfg.xy, cfg.strain)
    files = deck.Files(samples=str(wd / "samples.txt"), final=str(wd / "final.data"))
    d = deck.render(p, RunOptions(pair="harmonic"), start, files)
    with runner.engine(p, cfg, wd) as lmp:
        # next dump step after `step`: 1 first, then the multiples of every (dump_modify every v_)
        lmp.command(f"variable cc_next equal (step<1)+(step>=1)*(floor(step/{every})+1)*{every}")
        lmp.command(f"dump cc all custom 1 {wd / 'dump.txt'} id x y vx vy fx fy")
        lmp.command("dump_modify cc format float %.17g sort id every v_cc_next")
        lmp.commands_string(d.runs)
    frames = parse_dump((wd / "dump.txt").read_text())
    stress = parse_stress((wd / "samples.txt").read_text())
    return frames, stress, d


def run_reference(
    cfg: Config,
    p: Params,
    segs: tuple[int, ...] | list[int],
    flip_first: bool,
    *,
    k_d: float | None = None,
    xy_offset: float = 0.0,
) -> dict[int, dict]:
    """`reference.step_lammps` over the deck's segments, re-initialised at each segment start.

    Returns {step: pos, vel, f (total force), p_el, xy_used (the tilt the step's forces saw)} for every
    step. k_d (m_s/tau_e) and xy_offset (d_s, added to the start tilt) exist to show that the check
    fails when the reference is given a wrong model; leave them alone for a real check.
    """
    k_d = p.k_d if k_d is None else k_d
    Lx, Ly = cfg.Lx, cfg.Ly
    xy = cfg.xy + xy_offset - (Lx if flip_first else 0.0)
    kw = dict(k_d=k_d, rate=p.rate, dissipation=p.dissipation)
    state = R.init(cfg.pos, cfg.vel, cfg.diameters, cfg.masses, R.Box(Lx, Ly, xy), **kw)
    out, step = {}, 0
    for k, n in enumerate(segs):
        if k:  # LAMMPS flipped the tilt by -Lx and its setup recomputed the forces
            box = state.box
            if box.xy > 0:  # the reference had not flipped on its own (a last-bit tie)
                box = R.Box(Lx, Ly, box.xy - Lx)
            state = R.init(
                state.pos,
                state.vel,
                state.diam,
                state.mass,
                box,
                strain=state.strain,
                time=state.time,
                **kw,
            )
        for _ in range(n):
            state = R.step_lammps(state, p.dt)
            step += 1
            out[step] = {
                "pos": state.pos,
                "vel": state.vel,
                "f": state.forces.total,
                "p_el": state.forces.p_el,
                "xy_used": state.forces.xy,
            }
    return out


def first_step_forces(
    frame: dict, cfg: Config, p: Params, xy_used: float, k_d: float | None = None
) -> R.Forces:
    """Reference forces and p_el on a LAMMPS dump frame of a running step: its positions, the
    half-step velocities v - f dt/(2m) the damping saw, and the tilt of the step before."""
    v_half = frame["v"] - frame["f"] * p.dt / (2 * cfg.masses[:, None])
    rp = R.RefParams(k_d=p.k_d if k_d is None else k_d, rate=p.rate, dissipation=p.dissipation)
    return R.compute_forces(frame["x"], v_half, cfg.diameters, R.Box(cfg.Lx, cfg.Ly, xy_used), rp)


def _lattice_diff(ref: dict, lmp: dict, Lx: float, Ly: float, rate: float):
    """Max |dx| modulo the LE lattice of the step's tilt, max |dv| with the matching LE shift."""
    box = R.Box(Lx, Ly, ref["xy_used"])
    dx, k = R.minimum_image(lmp["x"] - ref["pos"], box)
    dv = lmp["v"] - ref["vel"]
    dv[:, 0] -= k * rate * Ly
    return float(np.abs(dx).max()), float(np.abs(dv).max())


def _lyapunov(t: np.ndarray, d: np.ndarray) -> float | None:
    keep = (d > _FLOOR) & (d < _SATURATED)
    if keep.sum() < 3:
        return None
    return float(np.polyfit(t[keep], np.log(d[keep]), 1)[0])


def crosscheck(*args, workdir: str | Path | None = None, **kw) -> CrossCheck:
    """Build the start (`prepare`: the arguments are its), run LAMMPS and the reference, compare
    (see module doc). workdir: keep LAMMPS' files there (start.data, samples.txt, dump.txt,
    log.lammps); default a temporary folder, removed."""
    cfg, p = prepare(*args, **kw)
    every = kw.get("every", EVERY)
    return compare(cfg, p, lammps_side(p, cfg, every, workdir), every)


def prepare(
    N: int = 256,
    phi: float = 0.85,
    rate: float = 1e-3,
    steps: int = 200,
    *,
    seed: int = 3,
    dt: float = 0.1,
    Q: float = 1.0,
    tilt: float = 0.49,
    every: int = EVERY,
    start: Config | None = None,
    dissipation: str = "CDn",
) -> tuple[Config, Params]:
    """The start configuration and the Params of a cross-check (the stress sampled every step).

    N disks at phi, sheared at rate (1/tau_e) for steps steps of dt (tau_e), damping from Q; the
    start from ``start_state`` (seed, the tilt put at ``tilt`` * Lx) or the configuration
    ``start`` (N, phi and size ratio follow from it); positions dumped every ``every`` steps;
    dissipation: the damping model of both sides (model.DISSIPATIONS; the start is CDn-relaxed)."""
    if steps < 10:
        raise ValueError(f"steps must be >= 10 (the deck samples at least 10 times), got {steps}")
    if not 1 <= every <= steps:
        raise ValueError(f"every must be in 1..steps={steps}, got {every}")
    if start is not None:  # a configuration of the user's own, e.g. a run's end state
        N = start.N
        ratio = float(start.diameters.max() / start.diameters.min())
        phi = packing_fraction(N, math.sqrt(start.Lx * start.Ly), ratio)
    else:
        ratio = 1.4
    # each parameter by its own name first (the strain below is steps * rate * dt)
    Params(
        size_ratio=ratio, N=N, phi=phi, rate=rate, dt=dt, Q=Q, seed=seed, dissipation=dissipation
    )
    if not (isinstance(tilt, (int, float)) and -0.5 <= tilt <= 0.5):
        raise ParameterError("tilt", tilt, "-0.5 <= tilt <= 0.5 (a fraction of Lx)")
    p = Params(
        size_ratio=ratio,
        N=N,
        phi=phi,
        rate=rate,
        strain=steps * rate * dt,
        dt=dt,
        Q=Q,
        seed=seed,
        sample_strain=rate * dt,  # the stress at every step
        dissipation=dissipation,
    )
    if p.nsteps != steps:
        raise ValueError(f"steps={steps} does not round-trip through strain/(rate dt)")
    # the start after every parameter is checked (Params above names the one out of range)
    cfg = (
        start if start is not None else start_state(N, phi, rate, seed=seed, tilt=tilt, dt=dt, Q=Q)
    )
    return cfg, p


@dataclass(frozen=True)
class LammpsSide:
    """What LAMMPS computed: dump frames by step, the elastic pressure tensor by step, the deck."""

    frames: dict
    stress: dict
    deck: deck.Deck


def lammps_side(p: Params, cfg: Config, every: int, workdir=None) -> LammpsSide:
    """run_lammps in ``workdir`` (kept) or in a temporary folder (removed)."""
    own = workdir is None
    wd = Path(tempfile.mkdtemp(prefix="bagnoldwf-cc-")) if own else Path(workdir)
    wd.mkdir(parents=True, exist_ok=True)
    try:
        return LammpsSide(*run_lammps(p, cfg, wd, every))
    finally:
        if own:
            shutil.rmtree(wd, ignore_errors=True)


def compare(
    cfg: Config,
    p: Params,
    lam: LammpsSide,
    every: int,
    *,
    k_d: float | None = None,
    xy_offset: float = 0.0,
) -> CrossCheck:
    """Integrate the reference over the deck's segments and compare it with LAMMPS' side.

    k_d (m_s/tau_e) and xy_offset (d_s) are the reference's damping and start-tilt offset
    (default: the model's, no offset); a wrong one shows that the check is not vacuous."""
    steps = p.nsteps
    flip_first, segs = deck.segments(cfg.xy, cfg.Lx, cfg.Ly, p.rate, p.dt, steps)
    if tuple(segs) != tuple(lam.deck.segments):
        raise RuntimeError(f"deck segments {lam.deck.segments} differ from deck.segments() {segs}")
    ref = run_reference(cfg, p, segs, flip_first, k_d=k_d, xy_offset=xy_offset)
    series = _diff_series(cfg, p, lam, ref, every)
    # The first-step check evaluates the reference on LAMMPS' own step-1 positions and half-step
    # velocities: LAMMPS rounds every coordinate through fractional (lamda) coordinates when it
    # wraps, a few ulps of L, which would otherwise enter the force error as k_e * 1e-14.
    f1 = first_step_forces(lam.frames[1], cfg, p, ref[1]["xy_used"], k_d)
    force_err = float(np.abs(lam.frames[1]["f"] - f1.total).max() / np.abs(f1.total).max())
    stress_err = float(np.abs(lam.stress[1] - f1.p_el).max() / np.abs(f1.p_el).max())
    growth = LAMBDA_BOUND * steps * p.dt
    bound = POS_EPS0 * math.exp(growth) if growth < 700 else math.inf
    dmax = np.array([v for _, v in series["pos_diff_series"]])
    failures = _failures(force_err, stress_err, float(dmax.max()), bound)
    c0 = R.contacts(cfg.pos, cfg.diameters, R.Box(cfg.Lx, cfg.Ly, cfg.xy))
    t = np.array([s for s, _ in series["pos_diff_series"]]) * p.dt
    return CrossCheck(
        **{k: getattr(p, k) for k in ("N", "phi", "rate", "dt", "Q", "seed")},
        steps=steps,
        tilt0=cfg.xy / cfg.Lx,
        segments=list(segs),
        flips=len(segs) - 1 + int(flip_first),
        n_contacts=len(c0.i),
        n_boundary_contacts=int(np.count_nonzero(c0.k)),
        force_rel_err=force_err,
        stress_rel_err=stress_err,
        max_pos_diff=float(dmax.max()),
        max_vel_diff=float(max(v for _, v in series["vel_diff_series"])),
        max_stress_rel_diff=float(max(v for _, v in series["stress_diff_series"])),
        pos_bound=bound,
        lyapunov=_lyapunov(t, dmax),
        passed=not failures,
        failures=failures,
        **series,
    )


def _diff_series(cfg: Config, p: Params, lam: LammpsSide, ref: dict, every: int) -> dict:
    """[step, difference] series of positions, velocities, forces (dumped steps) and stress."""
    pos_s, vel_s, f_s = [], [], []
    for step in _dump_steps(p.nsteps, every):
        fr, rf = lam.frames[step], ref[step]
        if not np.array_equal(fr["id"], cfg.ids):
            raise RuntimeError(f"dump at step {step} does not hold atoms 1..N in order")
        dxm, dvm = _lattice_diff(rf, fr, cfg.Lx, cfg.Ly, p.rate)
        pos_s.append([step, dxm])
        vel_s.append([step, dvm])
        f_s.append([step, float(np.abs(fr["f"] - rf["f"]).max() / np.abs(rf["f"]).max())])
    st_s = []
    for step in range(1, p.nsteps + 1):
        P, Pr = lam.stress[step], ref[step]["p_el"]
        st_s.append([step, float(np.abs(P - Pr).max() / np.abs(Pr).max())])
    return {
        "pos_diff_series": pos_s,
        "vel_diff_series": vel_s,
        "force_diff_series": f_s,
        "stress_diff_series": st_s,
    }


def _failures(force_err: float, stress_err: float, max_pos: float, bound: float) -> list[str]:
    failures = []
    if not force_err <= FORCE_TOL:
        failures.append(f"force_rel_err {force_err:.3g} > {FORCE_TOL:g}")
    if not stress_err <= STRESS_TOL:
        failures.append(f"stress_rel_err {stress_err:.3g} > {STRESS_TOL:g}")
    if not max_pos <= bound:
        failures.append(f"max_pos_diff {max_pos:.3g} d_s > round-off growth bound {bound:.3g}")
    return failures
