"""RunOptions: how a state point is run, beside model.Params (what is run), validated when built.

Options change how a run is computed or what it records, never the model of its trajectory:
the contact-force formulation (every one reproduces Eqs. 2, 3), the optional outputs, the strain
between checkpoints (a run boundary, so part of the protocol of a resumable run), the MPI ranks,
and how a run takes over the velocities of an end state sheared at another rate (the protocol of
a rate chain, :func:`bagnoldwf.runner.start_scale`). Plans (plan.py) and the command line (cli/) are generated from the fields of Params and
RunOptions (:func:`field_kinds`), so a new field is settable from a plan, the CLI and the API at
once.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from dataclasses import dataclass

from .model import ParameterError, Params

#: optional outputs a scene switches on by name: name -> one line of help (the sample columns
#: each adds are declared in samples.COLUMNS)
OUTPUTS: dict[str, str] = {
    "contacts": "number of contacts per sample (contact-number statistics)",
    "dissipative": "damping part of the pressure tensor, Eq. (3) forces (pxx_dis, pyy_dis, pxy_dis)",
    "kinetic": "kinetic pressure tensor relative to the affine flow (pxx_kin, pyy_kin, pxy_kin)",
    "movie": "configuration dumps (id type x y) every movie_strain, for a movie",
}
DEFAULT_OUTPUTS = ("contacts",)
#: the deck's contact-force blocks (lammps_inputs/pair_<name>.lmp), each known to reproduce
#: Eqs. (2), (3) exactly
PAIR_BLOCKS = ("harmonic", "plugin")
PAIRS = ("auto", *PAIR_BLOCKS)  #: "auto": the compiled plugin if available, else stock
RANKS_MAX = 4096
#: the velocity correlations (correlation.py, engine/correlate.py): "auto" accumulates them in a
#: Bagnold scene (scene.rheology) on one rank, "on" in any scene on one rank, "off" never; a run
#: that does not accumulate them says why in its summary (xi_reason)
CORRELATIONS = ("auto", "on", "off")
#: "scaled": a run that starts from an end state sheared at rate r0 multiplies its velocities by
#: rate / r0 (the Bagnold scaling of every velocity); "kept": takes them over unchanged
START_VELOCITIES = ("scaled", "kept")


@dataclass(frozen=True)
class RunOptions:
    """pair: contact-force formulation (PAIRS); outputs: optional outputs (OUTPUTS), sorted;
    checkpoint_strain: strain between checkpoints of a resumable run; ranks: MPI ranks per run;
    start_velocities: START_VELOCITIES, for a start sheared at another rate; correlation:
    CORRELATIONS, the in-run velocity correlations (never changes the trajectory)."""

    pair: str = "auto"
    outputs: tuple[str, ...] = DEFAULT_OUTPUTS
    checkpoint_strain: float = 1.0
    ranks: int = 1
    start_velocities: str = "scaled"
    correlation: str = "auto"

    def __post_init__(self):
        if self.pair not in PAIRS:
            raise ParameterError("pair", self.pair, f"one of {list(PAIRS)}")
        if isinstance(self.outputs, str) or not all(o in OUTPUTS for o in self.outputs):
            raise ParameterError("outputs", self.outputs, f"a list of names from {sorted(OUTPUTS)}")
        object.__setattr__(self, "outputs", tuple(sorted(set(self.outputs))))
        cs = self.checkpoint_strain
        if isinstance(cs, bool) or not isinstance(cs, (int, float)) or not 0 < cs <= 1e4:
            raise ParameterError("checkpoint_strain", cs, "0 < checkpoint_strain <= 1e4")
        r = self.ranks
        if isinstance(r, bool) or not isinstance(r, int) or not 1 <= r <= RANKS_MAX:
            raise ParameterError("ranks", r, f"an integer 1..{RANKS_MAX}")
        if self.start_velocities not in START_VELOCITIES:
            raise ParameterError(
                "start_velocities", self.start_velocities, f"one of {list(START_VELOCITIES)}"
            )
        if self.correlation not in CORRELATIONS:
            raise ParameterError("correlation", self.correlation, f"one of {list(CORRELATIONS)}")

    def as_dict(self) -> dict:
        return {**dataclasses.asdict(self), "outputs": list(self.outputs)}

    @classmethod
    def from_dict(cls, d: dict) -> RunOptions:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ParameterError(unknown[0], d[unknown[0]], f"one of {sorted(names)}")
        return cls(**{k: tuple(v) if k == "outputs" else v for k, v in d.items()})


def field_kinds(cls) -> dict[str, type]:
    """Field name -> the type a plan or a command line gives it: int, float, str, bool or tuple
    (a list of names); ``X | None`` counts as X (None stays the default)."""
    out = {}
    for name, hint in typing.get_type_hints(cls).items():
        if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
            hint = next(a for a in typing.get_args(hint) if a is not type(None))
        out[name] = typing.get_origin(hint) or hint
    return out


def defaults(cls) -> dict:
    """Field name -> its default value."""
    return {f.name: f.default for f in dataclasses.fields(cls)}


#: the Params fields that a grid point fixes (phi, rate, strain), the plan's seeds list, or an
#: explicit run alone ([[run]] part: a continuation, campaign/extend.py)
GRID_FIELDS = ("phi", "rate", "strain", "seed", "part")
PARAM_KINDS = field_kinds(Params)
OPTION_KINDS = field_kinds(RunOptions)
