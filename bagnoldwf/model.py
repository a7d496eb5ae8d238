"""The model of Vågberg, Olsson and Teitel, PRE 93, 052902 (2016), Sec. II, as frozen parameters.

Units throughout: lengths in d_s (small-disk diameter), energies in k_e, masses in m_s, times in
tau_e = sqrt(m_s d_s^2 / k_e); strain rates in 1/tau_e. This module knows nothing of LAMMPS.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

from .stats import MIN_SAMPLES  # samples after the discarded fraction, at least

D_SMALL = 1.0  #: small-disk diameter d_s (the length unit)
K_E = 1.0  #: elastic stiffness k_e (the energy unit)
M_SMALL = 1.0  #: small-disk mass m_s (the mass unit)
N_MIN = 16  #: below this the periodic box is smaller than a few particle diameters
SEED_MAX = 2**31 - 1  #: LAMMPS seeds are positive 32-bit integers
PART_MAX = 99  #: the parts one state point's run may be continued in (Params.part)
DT_ADVISED = 0.25  #: above this the CLI warns (accuracy, numerical heating in dense packings)
#: LAMMPS takes the step count of one `run` and every N of a fix as 32-bit integers: a deck runs
#: longer runs in legs of at most this many steps, and no sampling interval may exceed it
RUN_STEPS_MAX = 2**31 - 1


class ParameterError(ValueError):
    """A parameter outside its allowed range; the message names the parameter and the range."""

    def __init__(self, name: str, value, allowed: str):
        self.name, self.value, self.allowed = name, value, allowed
        super().__init__(f"parameter {name}={value!r} is out of range: allowed {allowed}")


def box_side(N: int, phi: float, size_ratio: float = 1.4) -> float:
    """Side L of the square box at packing fraction phi, Eq. (7), in units of d_s.

    phi = (pi N / 2 L^2) [(d_s/2)^2 + (d_b/2)^2] for N/2 small and N/2 big disks.
    """
    area = math.pi * N / 2.0 * ((D_SMALL / 2) ** 2 + (size_ratio * D_SMALL / 2) ** 2)
    return math.sqrt(area / phi)


def packing_fraction(N: int, L: float, size_ratio: float = 1.4) -> float:
    """Inverse of :func:`box_side`, Eq. (7)."""
    return math.pi * N / (2.0 * L * L) * ((D_SMALL / 2) ** 2 + (size_ratio * D_SMALL / 2) ** 2)


def damping_kd(Q: float) -> float:
    """Normal damping constant k_d = sqrt(m_s k_e) / (Q d_s), Eq. (6), in m_s/tau_e."""
    return math.sqrt(M_SMALL * K_E) / (Q * D_SMALL)


@functools.lru_cache(maxsize=256)  # a function of the pair types only: every Params checks it
def pair_oscillator_dt_limit(
    Q: float, k: float = K_E / D_SMALL**2, mu: float = M_SMALL / 2
) -> float:
    """Largest dt for which one damped contact is stable under LAMMPS velocity Verlet.

    The contact is x'' = -(k/mu) x - (k_d/mu) x', integrated with half-step velocities in the
    damping force (LAMMPS convention). The linear map (x, v, f) -> (x', v', f') has spectral radius
    <= 1 iff dt <= this value (bisection). For the stiffest pair (two small disks, k = k_e/d_s^2,
    reduced mass m_s/2) and Q = 1 this is sqrt(3) - 1 = 0.732 tau_e. It is a necessary condition:
    a dense packing, whose fastest modes involve several contacts per disk, goes unstable earlier.
    """
    w2, g = k / mu, damping_kd(Q) / mu

    def radius(dt: float) -> float:
        import numpy as np

        vh = np.array([0.0, 1.0, dt / 2])
        xp = np.array([1.0, 0.0, 0.0]) + dt * vh
        fp = -w2 * xp - g * vh
        vp = vh + dt / 2 * fp
        return float(max(abs(np.linalg.eigvals(np.array([xp, vp, fp])))))

    lo, hi = 1e-6, 2.0 / math.sqrt(w2) + 1.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if radius(mid) <= 1.0 + 1e-12 else (lo, mid)
    return lo


# --- the neighbour-list skin a run gets unless Params.skin is given: a rule of rate, box and dt ---

BETA = 100.0  #: a list build in units of one step's pair work (fitted, see the docstring)
SKIN_MIN, SKIN_MAX = 0.2, 0.6  #: d_s


def skin_for(rate: float, L: float, dt: float, size_ratio: float = 1.4) -> float:
    """The skin (d_s) of a run at strain rate ``rate`` in a box of side ``L`` with time step
    ``dt``; never so large that the box side is not above twice the interaction range.

    A larger skin means fewer list builds but more pairs out of contact in every step's pass
    over the list. With LAMMPS' ``neigh_modify every 1 check yes`` a build comes when some disk has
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


def _check(cond: bool, name: str, value, allowed: str) -> None:
    if not cond:
        raise ParameterError(name, value, allowed)


def _is_int(x) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _is_num(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


#: dissipation models (effect ``dissipation``), Vagberg, Olsson, Teitel, PRL 112, 208303 (2014)
DISSIPATIONS = {
    "CDn": "contact damping of the normal relative velocity, Eq. (3): Bagnoldian",
    "CDt": "contact damping of the full relative velocity, normal and tangential: Bagnoldian "
    "for nearly elastic collisions (large Q), Newtonian at Q = 1",
    "RD": "reservoir damping -k_d (v_i - v_affine(y_i)), no contact damping: Newtonian",
}
#: ensembles (effect ``ensemble``)
ENSEMBLES = {
    "volume": "constant area at packing fraction phi (the paper's)",
    "pressure": "constant elastic normal pressure p_yy = pressure, the box height adjusts",
}


def _dt_allowed(p) -> str:
    return f"0 < dt <= {pair_oscillator_dt_limit(p.Q):.4g} (stability limit of one damped contact at Q={p.Q:g})"


#: (field, check, allowed range) of every field whose range is its own, in the order checked
_RANGES = (
    ("N", lambda p: _is_int(p.N) and p.N >= N_MIN and p.N % 2 == 0, f"an even integer >= {N_MIN}"),
    ("phi", lambda p: _is_num(p.phi) and 0.0 < p.phi < 1.0, "0 < phi < 1"),
    ("rate", lambda p: _is_num(p.rate) and 0.0 < p.rate <= 1.0, "0 < rate <= 1 (1/tau_e)"),
    ("strain", lambda p: _is_num(p.strain) and 0.0 < p.strain <= 1e4, "0 < strain <= 1e4"),
    ("Q", lambda p: _is_num(p.Q) and 0.0 < p.Q <= 1e6, "0 < Q <= 1e6"),
    ("alpha", lambda p: p.alpha in (2, 2.0, 2.5), "2 (harmonic) or 2.5 (Hertzian)"),
    ("size_ratio", lambda p: _is_num(p.size_ratio) and 1.0 <= p.size_ratio <= 3.0,
     "1 <= size_ratio <= 3"),
    ("dt", lambda p: _is_num(p.dt) and 0.0 < p.dt <= pair_oscillator_dt_limit(p.Q), _dt_allowed),
    ("seed", lambda p: _is_int(p.seed) and 1 <= p.seed <= SEED_MAX, f"an integer 1..{SEED_MAX}"),
    ("discard", lambda p: _is_num(p.discard) and 0.0 <= p.discard < 1.0, "0 <= discard < 1"),
    ("part", lambda p: _is_int(p.part) and 1 <= p.part <= PART_MAX, f"an integer 1..{PART_MAX}"),
)  # fmt: skip


@dataclass(frozen=True)
class Params:
    """All physical and run parameters of one (phi, rate) state point, validated when built.

    Physical: N disks (half d_s = 1, half d_b = size_ratio), packing fraction phi (Eq. 7), strain
    rate `rate` (1/tau_e), elastic exponent alpha (Eq. 1: 2 harmonic, 2.5 Hertzian), Q (Eq. 6).
    Run: total strain, time step dt (tau_e), seed, sampling interval in strain, discarded
    fraction, neighbour skin (d_s). ``as_dict()`` is flat and goes verbatim into HDF5 attributes.
    Effects: ``dissipation`` (DISSIPATIONS: "CDn" the paper's, "CDt", "RD"); ``ensemble``
    ("volume", or "pressure" with ``pressure`` > 0 the target elastic normal pressure p_yy in
    k_e/d_s^2, 0 otherwise, and the barostat coupling time tau_b = barostat_strain / rate;
    then phi is the packing fraction of the start box only, and the run samples phi).
    ``part``: 1 for a run from its start state; k > 1 for the continuation of part k - 1 of the
    same state point from its end state (campaign/extend.py), which keeps all its samples
    (discard 0: its start is already the steady state) and is one row with its other parts in
    the analysis table (samples.combine_parts).
    """

    N: int = 1024
    phi: float = 0.84
    rate: float = 1e-4
    strain: float = 1.0
    dt: float = 0.1
    Q: float = 1.0
    alpha: float = 2.0
    size_ratio: float = 1.4
    seed: int = 1
    sample_strain: float = 1e-3
    discard: float = 0.2
    skin: float | None = None  # None: skin_for(rate, L, dt), resolved when built
    dissipation: str = "CDn"
    ensemble: str = "volume"
    pressure: float = 0.0
    barostat_strain: float = 1.0
    part: int = 1

    def __post_init__(self):
        self._check_effects()
        for name, ok, allowed in _RANGES:  # each field's own range, in this order
            _check(
                ok(self), name, getattr(self, name), allowed(self) if callable(allowed) else allowed
            )
        if self.skin is None and _is_num(self.rate) and _is_num(self.dt):
            object.__setattr__(self, "skin", skin_for(self.rate, self.L, self.dt, self.size_ratio))
        self._check_consistency()

    def _check_effects(self) -> None:
        """dissipation, ensemble and the pressure ensemble's own parameters."""
        for name, table in (("dissipation", DISSIPATIONS), ("ensemble", ENSEMBLES)):
            allowed = " or ".join(f"{k!r} ({v})" for k, v in table.items())
            _check(getattr(self, name) in table, name, getattr(self, name), allowed)
        if self.ensemble == "pressure":
            _check(
                _is_num(self.pressure) and 0.0 < self.pressure <= 1.0,
                "pressure",
                self.pressure,
                "0 < pressure <= 1 (k_e/d_s^2), the target normal pressure p_yy of ensemble='pressure'",
            )
        _check(
            _is_num(self.barostat_strain) and 0.01 <= self.barostat_strain <= 100.0,
            "barostat_strain",
            self.barostat_strain,
            "0.01 <= barostat_strain <= 100 (barostat coupling time tau_b = barostat_strain/rate)",
        )
        if self.ensemble != "pressure":
            _check(self.pressure == 0.0, "pressure", self.pressure,
                   "0 (unset) unless ensemble='pressure'")  # fmt: skip

    def _check_consistency(self) -> None:
        """What depends on several fields: skin, sampling, the step count and the box size."""
        _check(self.part == 1 or self.discard == 0.0, "discard", self.discard,
               f"0 for part {self.part} (a continuation keeps all its samples: it starts from "
               "the steady state of the part before it)")  # fmt: skip
        _check(
            _is_num(self.skin) and 0.05 <= self.skin <= 2.0,
            "skin",
            self.skin,
            "0.05 <= skin <= 2 (d_s)",
        )
        _check(
            _is_num(self.sample_strain) and 0.0 < self.sample_strain <= self.strain,
            "sample_strain",
            self.sample_strain,
            f"0 < sample_strain <= strain = {self.strain:g}",
        )
        steps = self.strain / (self.rate * self.dt)  # inf for a dt of 1e-308: checked as a float
        _check(
            steps <= 1e13,
            "strain",
            self.strain,
            f"strain/(rate*dt) <= 1e13 steps (got {steps:.3g}, dt={self.dt:g}, rate={self.rate:g})",
        )
        every = self.sample_strain / (self.rate * self.dt)
        _check(
            every <= RUN_STEPS_MAX,
            "sample_strain",
            self.sample_strain,
            f"sample_strain <= {RUN_STEPS_MAX * self.rate * self.dt:.3g} at rate={self.rate:g}, "
            f"dt={self.dt:g} (LAMMPS counts the steps between samples as a 32-bit integer: "
            f"got {every:.3g} steps)",
        )
        _check(
            self.L > 2.0 * (self.size_ratio * D_SMALL + self.skin),
            "N",
            self.N,
            "large enough that the box side exceeds twice the interaction range",
        )

    # derived quantities -------------------------------------------------------------------------
    @property
    def L(self) -> float:
        """Box side, Eq. (7), d_s."""
        return box_side(self.N, self.phi, self.size_ratio)

    @property
    def d_big(self) -> float:
        return self.size_ratio * D_SMALL

    @property
    def m_big(self) -> float:
        """Big-disk mass: masses proportional to area, m_b/m_s = (d_b/d_s)^2."""
        return M_SMALL * self.size_ratio**2

    @property
    def k_d(self) -> float:
        return damping_kd(self.Q)

    @property
    def nsteps(self) -> int:
        """Integration steps for the requested strain: strain / (rate dt), rounded."""
        return max(1, round(self.strain / (self.rate * self.dt)))

    @property
    def sample_every(self) -> int:
        """Steps between stress samples: sample_strain / (rate dt), at least 1."""
        return max(1, round(self.sample_strain / (self.rate * self.dt)))

    def advice(self) -> list[str]:
        """Warnings for accepted but risky settings (printed by the CLI before a run)."""
        out = []
        if self.dt > DT_ADVISED:
            out.append(
                f"dt={self.dt:g} > {DT_ADVISED:g} tau_e: the stress bias grows like dt (0.6 % on sigma "
                "at dt=0.1, benchmarks/dt_accuracy.py); near the stability limit numerical heating "
                "distorts dense packings before any watchdog trips"
            )
        return out

    def check_summarizable(self) -> None:
        """A run that computes a steady-state summary needs >= MIN_SAMPLES samples after the
        discarded fraction (stats.MIN_SAMPLES): checked before LAMMPS starts."""
        kept = (self.nsteps // self.sample_every) * (1.0 - self.discard)
        smax = self.strain * (1.0 - self.discard) / MIN_SAMPLES
        _check(
            kept >= MIN_SAMPLES,
            "sample_strain",
            self.sample_strain,
            f"0 < sample_strain <= strain (1 - discard) / {MIN_SAMPLES} = {smax:g} and at least "
            f"one step per sample (this run keeps {kept:.0f} samples)",
        )

    def pair_table(self) -> dict[tuple[int, int], dict[str, float]]:
        """Per type pair (1 small, 2 big): contact distance d_ij (Eq. 2) and stiffness k_e/d_ij^alpha.

        Every pair is listed explicitly: LAMMPS mixing rules would give a wrong cross term.
        """
        d = {1: D_SMALL, 2: self.d_big}
        out = {}
        for i, j in ((1, 1), (1, 2), (2, 2)):
            dij = 0.5 * (d[i] + d[j])
            out[(i, j)] = {"d": dij, "k": K_E / dij**2}
        return out

    @property
    def name(self) -> str:
        # the effects' tags only when they differ from the paper's model: old names stay valid
        tags = "" if self.dissipation == "CDn" else f"_{self.dissipation}"
        tags += f"_P{self.pressure:.4e}" if self.ensemble == "pressure" else ""
        part = f"_part{self.part}" if self.part > 1 else ""
        return (
            f"N{self.N}_phi{self.phi:.6f}_rate{self.rate:.4e}_Q{self.Q:g}_a{self.alpha:g}"
            f"{tags}_seed{self.seed}{part}"
        )

    def as_dict(self) -> dict:
        """Flat dict of the defining fields (no derived values), JSON/HDF5-attribute safe."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @classmethod
    def from_dict(cls, d: dict) -> Params:
        """Build from a flat dict, refusing unknown keys (names the key)."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(d) - names
        if unknown:
            raise ParameterError(
                sorted(unknown)[0], d[sorted(unknown)[0]], f"one of {sorted(names)}"
            )
        kw = {}
        for k, v in d.items():
            if hasattr(v, "item"):  # numpy scalar from HDF5
                v = v.item()
            kw[k] = v
        return cls(**kw)

    def replace(self, **kw) -> Params:
        return dataclasses.replace(self, **kw)
