"""Parameters + start -> the complete LAMMPS input deck (pure: no files written, no engine).

The layout lives in ``lammps_inputs/*.lmp`` (LAMMPS syntax, ``${name}`` variables); this module
computes every number in Python and prepends it as a LAMMPS ``index`` variable, so the rendered
deck runs unchanged under a plain ``lmp -in deck.lmp``. Only numbers and checked file paths reach
the deck: no free text from a user, a plan or a store is ever pasted into it.
"""

from __future__ import annotations

import hashlib
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import samples, scene
from .model import D_SMALL, K_E, M_SMALL, RUN_STEPS_MAX, Params
from .options import OUTPUTS, PAIR_BLOCKS, RunOptions

# lammps_inputs/ at the top of the repository; bagnoldwf/lammps_inputs links to it, so a wheel
# install carries the templates as package data
TEMPLATE_DIR = Path(__file__).parent / "lammps_inputs"
SAFE_PATH = re.compile(r"^[A-Za-z0-9_./+-]+$")  #: the file paths a deck takes (no spaces, no $)

#: Watchdog bounds. A kinetic energy per disk far above the affine flow's, or an elastic energy per
#: disk that corresponds to an overlap of ~half a diameter on every contact, is a blow-up.
KE_FACTOR, KE_FLOOR = 100.0, 1.0
UEL_MAX = 0.5
MOVIE_STRAIN = 0.05  #: strain between the frames of the "movie" output


def _sample_fix(outputs) -> str:
    cols = samples.columns(outputs)
    body = " ".join(c.expr for c in cols)
    title = "# " + " ".join(c.name for c in cols)
    return (
        f'fix             sample all print ${{sample_every}} "{body}" ${{samples_mode}} '
        f'${{samples_file}} screen no title "{title}"\n'
    )


def plugin_values(p: Params) -> dict[str, str]:
    """Variables of the plugin block (pair_style bagnold): alpha and, per type pair, the stiffness
    K_ij = k_e/d_ij^alpha of Eq. (2), f_el = K_ij (d_ij - r)^(alpha-1) (units k_e/d_s^alpha)."""
    v = {"alpha": _num(float(p.alpha))}
    for (i, j), t in p.pair_table().items():
        v[f"kel{i}{j}"] = _num(K_E / t["d"] ** p.alpha)
    return v


class DeckError(ValueError):
    """A deck cannot be rendered from these inputs (bad path, missing template, bad start)."""


@dataclass(frozen=True)
class RandomStart:
    """Random placement in LAMMPS (seeded), overlaps removed by FIRE, affine velocity profile."""

    relax_ftol: float = 1e-6
    relax_iter: int = 5000


@dataclass(frozen=True)
class DataStart:
    """Start from a LAMMPS data file (an earlier run's end state) with its box, tilt and velocities.

    ``xy`` is the tilt and ``Lx``/``Ly`` the box sides stored with it; ``strain0`` the
    accumulated strain, so the strain axis continues across a rate chain.
    """

    path: str
    Lx: float
    Ly: float
    xy: float
    strain0: float = 0.0


@dataclass(frozen=True)
class Segment:
    """One ``run`` of a schedule: n steps, then a tilt flip and/or a checkpoint (or neither)."""

    n: int
    flip: bool = False
    checkpoint: bool = False


@dataclass(frozen=True)
class RestartStart:
    """Resume a run from its own checkpoint: a LAMMPS binary restart written at the end of
    segment ``segment`` of ``schedule`` (the schedule of the original run)."""

    path: str
    schedule: tuple[Segment, ...]
    segment: int
    Lx: float
    Ly: float
    strain0: float = 0.0


@dataclass(frozen=True)
class Files:
    """The files a deck names, relative to the folder LAMMPS runs in (or absolute; SAFE_PATH),
    and what the engine offers: ``plugin_lib``, the compiled pair-style library (None: the stock
    deck only); ``checkpoints``: write a checkpoint every RunOptions.checkpoint_strain."""

    samples: str = "samples.txt"
    final: str = "final.data"
    ckpt_prefix: str = "ckpt"
    movie: str = "movie.dump"
    plugin_lib: str | None = None
    checkpoints: bool = False


@dataclass(frozen=True)
class Deck:
    """A rendered deck: ``setup`` (everything before the first run), ``runs`` and ``final``."""

    setup: str
    runs: str
    final: str
    segments: tuple[int, ...]
    schedule: tuple[Segment, ...] = ()
    pair: str = "harmonic"  #: the contact-force block the deck uses (resolve_pair)

    @property
    def text(self) -> str:
        return self.setup + self.runs + self.final

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.text.encode()).hexdigest()


def _num(x: float) -> str:
    """Exact decimal form of a float (17 significant digits round-trip)."""
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        raise DeckError(f"non-numeric or non-finite value {x!r} cannot enter a deck")
    return str(int(x)) if isinstance(x, int) else repr(float(x))


def _path(p: str | Path, what: str) -> str:
    s = str(p)
    if not SAFE_PATH.match(s):
        raise DeckError(
            f"{what} path {s!r} has characters a deck cannot take safely: "
            "allowed letters, digits and _ . / + -"
        )
    return s


def template(name: str) -> str:
    path = TEMPLATE_DIR / f"{name}.lmp"
    if not path.is_file():
        raise DeckError(f"deck template {name!r} missing: expected {path}")
    return path.read_text()


def segments(
    xy0: float, Lx: float, Ly: float, rate: float, dt: float, nsteps: int
) -> tuple[bool, list[int]]:
    """Split nsteps into runs so that the tilt never exceeds +Lx/2 (units: d_s, tau_e).

    The tilt grows by rate*Ly*dt per step (fix deform erate on xy). Each segment ends at the first
    step whose tilt exceeds +Lx/2; the deck then shifts the tilt by -Lx, an exact lattice symmetry
    of the Lees-Edwards box, which brings it into (-Lx/2, -Lx/2 + rate*Ly*dt]. Returns
    (flip_first, step counts): flip_first when the start tilt is already above +Lx/2. The step
    counts add up to nsteps.
    """
    dxy = rate * Ly * dt
    if not (abs(xy0) <= Lx):  # a run's end state may sit one step past +Lx/2
        raise DeckError(f"start tilt xy={xy0!r} outside [-Lx, Lx] with Lx={Lx!r}")
    out: list[int] = []
    xy, left = xy0, nsteps
    # tolerance 1e-9 of a step: LAMMPS' tilt and this prediction may differ in the last bit
    flip_first = (0.5 * Lx - xy) / dxy < -1e-9
    if flip_first:
        xy -= Lx
    while left > 0:
        n = min(left, math.floor((0.5 * Lx - xy) / dxy + 1e-9) + 1)
        out.append(n)
        left -= n
        xy += n * dxy - Lx
    return flip_first, out


def schedule(
    xy0: float,
    Lx: float,
    Ly: float,
    rate: float,
    dt: float,
    nsteps: int,
    checkpoint_every: int | None = None,
) -> tuple[bool, list[Segment]]:
    """The run segments: tilt flips (see :func:`segments`) plus a checkpoint every
    ``checkpoint_every`` steps from the start of the run. A checkpoint is a run boundary, so the
    interval is part of the protocol: two runs with the same interval are identical, whether or
    not one of them was interrupted and resumed. Returns (flip_first, segments)."""
    flip_first, segs = segments(xy0, Lx, Ly, rate, dt, nsteps)
    flip_at = set(np.cumsum(segs)[:-1].tolist())
    ckpt_at = set(range(checkpoint_every, nsteps, checkpoint_every)) if checkpoint_every else set()
    cuts = sorted(flip_at | ckpt_at) + [nsteps]
    out, prev = [], 0
    for c in cuts:
        out += legs(Segment(c - prev, flip=c in flip_at, checkpoint=c in ckpt_at))
        prev = c
    return flip_first, out


def legs(seg: Segment) -> list[Segment]:
    """A segment as runs of at most model.RUN_STEPS_MAX steps (LAMMPS' run takes a 32-bit step
    count); the flip and the checkpoint come after the last leg. The samples are the same: fix
    print samples every sample_every steps of the run's step counter, across runs."""
    n, out = seg.n, []
    while n > RUN_STEPS_MAX:
        out.append(Segment(RUN_STEPS_MAX))
        n -= RUN_STEPS_MAX
    return [*out, Segment(n, seg.flip, seg.checkpoint)]


def _box(p: Params, start) -> tuple[float, float, float]:
    """(Lx, Ly, start tilt) of a start."""
    if isinstance(start, RandomStart):
        return p.L, p.L, 0.0
    if isinstance(start, DataStart):
        return start.Lx, start.Ly, start.xy
    return start.Lx, start.Ly, float("nan")


def values(p: Params, start, files: dict[str, str]) -> dict[str, str]:
    """Every LAMMPS variable the templates use, as exact strings."""
    L = p.L
    Lx, Ly, _ = _box(p, start)
    affine_ke = 0.5 * p.m_big * (0.5 * p.rate * Ly) ** 2
    v = {
        "skin": _num(p.skin),
        "dt": _num(p.dt),
        "d_small": _num(D_SMALL),
        "d_big": _num(p.d_big),
        "m_small": _num(M_SMALL),
        "m_big": _num(p.m_big),
        "k_d": _num(p.k_d),
        "rate": _num(p.rate),
        "Lx": _num(Lx),
        "dxy_dt": _num(p.rate * Ly),
        "strain0": _num(0.0 if isinstance(start, RandomStart) else start.strain0),
        "sample_every": _num(p.sample_every),
        "thermo_every": _num(
            p.sample_every
            * max(1, min(100, p.nsteps // (20 * p.sample_every), RUN_STEPS_MAX // p.sample_every))
        ),
        "ke_max": _num(max(KE_FLOOR, KE_FACTOR * affine_ke)),
        "uel_max": _num(UEL_MAX),
    }
    for (i, j), t in p.pair_table().items():
        v[f"d{i}{j}"] = _num(t["d"])
        v[f"k{i}{j}"] = _num(0.5 * t["k"])  # harmonic/cut: E = k (rc - r)^2
    if isinstance(start, RandomStart):
        v.update(
            L=_num(L),
            n_small=_num(p.N // 2),
            n_big=_num(p.N - p.N // 2),
            seed_small=_num(p.seed),
            seed_big=_num((p.seed * 7919 + 104729) % (2**31 - 1) or 1),
            relax_ftol=_num(start.relax_ftol),
            relax_iter=_num(start.relax_iter),
            relax_eval=_num(10 * start.relax_iter),
            vx_lo=_num(-0.5 * p.rate * L),
            vx_hi=_num(0.5 * p.rate * L),
        )
    elif isinstance(start, DataStart):
        v["start_data"] = _path(start.path, "start data")
    else:
        v["restart_file"] = _path(start.path, "restart file")
    # fix print either starts the sample file or, when a run resumes, appends to it
    v["samples_mode"] = "append" if isinstance(start, RestartStart) else "file"
    for key, path in files.items():
        v[key] = _path(path, key)
    return v


# change_box wraps the disks that left the box in y since the last rebuild, and applies their
# Lees-Edwards velocity shift itself (fix deform remap v, the run's h_rate; measured with LAMMPS
# 2025.7.22 in tests/test_flip.py): a velocity line before it would shift them twice
_FLIP = ["change_box      all xy delta -${Lx} units box"]
# at a checkpoint: the same Lees-Edwards wrap (with a flip if one is due), so that the restart
# holds every atom inside the box with its shifted velocity, then the restart and its marker
_CKPT = [
    "change_box      all xy delta {delta} units box",
    "write_restart   ${{ckpt_prefix}}.{k}.restart",
    'print           "checkpoint {k} $(step)" append ${{ckpt_log}} screen no',
]


# the pressure ensemble's flip, after every segment, when the segment took the tilt past +Lx/2.
# change_box itself wraps the disks outside the box with the Lees-Edwards velocity shift of fix
# deform/pressure remap v (h_rate, measured with LAMMPS 2025.7.22: see tests/test_flip.py), so no
# velocity line precedes it; before the first run no disk is outside the box.
_CHECKED_FLIP = [
    'if              "$(xy) > $(0.5*lx)" then "change_box all xy delta -${Lx} units box"'
]
_CHECKED_CKPT = ["change_box      all xy delta 0.0 units box", *_CKPT[1:]]


#: the first line of a deck's run section: an engine that adds to the setup splits the deck here
RUNS_MARK = "# --- run: segments between tilt flips (tilt -> tilt - Lx) and checkpoints"


def render_runs(
    sched: list[Segment] | tuple[Segment, ...],
    flip_first: bool,
    first: int = 0,
    checked: bool = False,
) -> str:
    """The run section: segments[first:] with their flips and checkpoints. checked (the pressure
    ensemble): a flip is tested after every segment instead of scheduled (scene.py)."""
    out = [RUNS_MARK]
    if checked:
        out += _CHECKED_FLIP if first == 0 else []
        for k in range(first, len(sched)):
            out += [f"run             {sched[k].n}", *_CHECKED_FLIP]
            if sched[k].checkpoint:
                out += [ln.format(k=k) for ln in _CHECKED_CKPT]
        return "\n".join(out) + "\n"
    out += _FLIP if flip_first and first == 0 else []
    for k in range(first, len(sched)):
        seg = sched[k]
        out.append(f"run             {seg.n}")
        if seg.checkpoint:
            out += [ln.format(delta="-${Lx}" if seg.flip else "0.0", k=k) for ln in _CKPT]
        elif seg.flip:
            out += _FLIP
    return "\n".join(out) + "\n"


def pressure_schedule(
    Lx: float, Ly: float, p: Params, checkpoint_every: int | None = None
) -> tuple[bool, list[Segment]]:
    """The pressure ensemble's segments (scene.check_segments) cut at the checkpoints; flips are
    tested after each segment, none is scheduled. Returns (False, segments) like :func:`schedule`."""
    segs = scene.check_segments(Lx, Ly, p.rate, p.dt, p.nsteps)
    cut = set(np.cumsum(segs)[:-1].tolist())
    ckpt = set(range(checkpoint_every, p.nsteps, checkpoint_every)) if checkpoint_every else set()
    out, prev = [], 0
    for c in sorted(cut | ckpt) + [p.nsteps]:
        out += legs(Segment(c - prev, checkpoint=c in ckpt))
        prev = c
    return False, out


def _pair_block(p: Params, pair: str, outputs: tuple[str, ...]) -> str:
    """The contact-force block a request needs; DeckError for what cannot be rendered."""
    if pair not in PAIR_BLOCKS:
        raise DeckError(f"pair={pair!r} unknown: allowed {sorted(PAIR_BLOCKS)}")
    for o in outputs:
        if o not in OUTPUTS:
            raise DeckError(f"output {o!r} unknown: allowed {sorted(OUTPUTS)}")
    if p.alpha != 2 and pair == "harmonic":
        raise DeckError("alpha=2.5 (Hertzian) needs pair='plugin'; the stock deck is harmonic only")
    try:  # the effects (dissipation, ensemble): their blocks, and what they cannot do
        scene.check_outputs(p, outputs)
        return scene.pair_block(p, pair)
    except scene.EffectError as e:
        raise DeckError(str(e)) from None


def _segments(p: Params, start, checkpoint_every) -> tuple[bool, list[Segment], int]:
    """(flip before the first run, the segments, the first segment to run)."""
    if isinstance(start, RestartStart):
        sched, first = list(start.schedule), start.segment + 1
        if not 0 < first < len(sched):
            raise DeckError(f"restart after segment {start.segment}: the schedule has {len(sched)}")
        return False, sched, first
    Lx, Ly, xy0 = _box(p, start)
    if p.ensemble == "pressure":
        return (*pressure_schedule(Lx, Ly, p, checkpoint_every), 0)
    return (*schedule(xy0, Lx, Ly, p.rate, p.dt, p.nsteps, checkpoint_every), 0)


def _blocks(p: Params, start, pair: str, pair_block: str, outputs) -> list[str]:
    """The template blocks of the setup, in order: only what the scene needs."""
    kind = {RandomStart: "start_random", DataStart: "start_data", RestartStart: "start_restart"}
    blocks = ["header", kind[type(start)], pair_block]
    if isinstance(start, RandomStart):
        blocks.append("relax")
    blocks += [*scene.extra_blocks(p, pair), scene.shear_block(p)]  # after relax: shear forces
    for o in outputs:
        name = f"out_{o}" if (TEMPLATE_DIR / f"out_{o}.lmp").is_file() else f"out_{o}_{pair}"
        if not (TEMPLATE_DIR / f"{name}.lmp").is_file():
            raise DeckError(
                f"output {o!r} is not available with pair={pair!r} (no template {name}.lmp)"
            )
        blocks.append(name)
    return [*blocks, "sample", "watch"]


def resolve_pair(pair: str, p: Params | None = None, plugin_lib: str | None = None) -> str:
    """The contact-force block of a formulation name (options.PAIRS): "auto" takes the plugin
    where the engine offers its library and the scene can use it (scene.stock_only), else the
    stock block; "plugin" needs the library."""
    if pair == "auto":
        usable = plugin_lib is not None and not (p is not None and scene.stock_only(p))
        return "plugin" if usable else "harmonic"
    if pair not in PAIR_BLOCKS:
        raise DeckError(f"pair={pair!r} unknown: allowed 'auto' or one of {sorted(PAIR_BLOCKS)}")
    if pair == "plugin" and plugin_lib is None:
        raise DeckError("pair='plugin' needs the compiled plugin library (Files.plugin_lib)")
    return pair


def checkpoint_every(p: Params, options: RunOptions) -> int:
    """Steps between checkpoints: options.checkpoint_strain as a multiple of the sampling
    interval, so that the samples of a resumed run line up."""
    k = max(1, round(options.checkpoint_strain / (p.rate * p.dt) / p.sample_every))
    return k * p.sample_every


def render(
    p: Params,
    options: RunOptions | None = None,
    start: RandomStart | DataStart | RestartStart | None = None,
    files: Files | None = None,
) -> Deck:
    """The complete deck for one state point: the one entry to a deck. Pure: reads templates,
    writes nothing.

    options: the pair formulation (resolved here, :func:`resolve_pair`) and the outputs; start:
    a random start (None), an end state's data file, or a checkpoint to resume after; files: the
    names the deck writes and reads (:class:`Files`). The pair block
    ``lammps_inputs/pair_<pair>.lmp`` defines the pair style, ``compute pel`` (the elastic
    pressure tensor, Eq. 8) and ``compute uel`` (the elastic energy). With
    ``files.checkpoints``, binary restarts ``<ckpt_prefix>.<k>.restart`` every
    :func:`checkpoint_every` steps, listed in ``<ckpt_prefix>.log`` once complete.
    """
    options = options or RunOptions(pair="harmonic")
    files = files or Files()
    start = start or RandomStart()
    pair = resolve_pair(options.pair, p, files.plugin_lib)
    outputs = options.outputs
    pair_block = _pair_block(p, pair, outputs)
    every = checkpoint_every(p, options) if files.checkpoints else None
    names = {"samples_file": files.samples, "final_data": files.final}
    if every or isinstance(start, RestartStart):
        names.update(ckpt_prefix=files.ckpt_prefix, ckpt_log=f"{files.ckpt_prefix}.log")
    if "movie" in outputs:
        names["movie_file"] = files.movie
    v = values(p, start, names)
    if "movie" in outputs:
        v["movie_every"] = _num(min(RUN_STEPS_MAX, max(1, round(MOVIE_STRAIN / (p.rate * p.dt)))))
    if pair == "plugin":
        v.update(plugin_values(p), plugin_lib=_path(files.plugin_lib, "plugin_lib"))
    v.update({k: _num(x) for k, x in scene.values(p).items()})
    flip_first, sched, first = _segments(p, start, every)
    head = [
        "# bagnoldwf deck: sheared bidisperse soft disks, Vagberg, Olsson, Teitel, PRE 93, 052902 (2016)",
        f"# state point {p.name}: {p.nsteps} steps in {len(sched)} segment(s)",
        *(f"# param {k} = {val!r}" for k, val in p.as_dict().items()),
        *(f"variable        {k} index {val}" for k, val in v.items()),
        "",
    ]
    blocks = _blocks(p, start, pair, pair_block, outputs)
    texts = [template(b) for b in blocks]
    texts.insert(blocks.index("sample") + 1, _sample_fix(outputs + scene.sample_tags(p)))
    setup = "\n".join(head) + "\n" + "\n".join(texts)
    runs = render_runs(sched, flip_first, first, checked=p.ensemble == "pressure")
    return Deck(setup, runs, template("final"), tuple(s.n for s in sched), tuple(sched), pair)
