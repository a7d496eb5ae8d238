"""Commands run, deck and scenes, and the Params options that run-like commands share."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from .. import deck, resources, store
from ..campaign import protocol
from ..engine import runner
from ..model import Params
from ..options import (
    DEFAULT_OUTPUTS,
    OPTION_KINDS,
    OUTPUTS,
    PAIRS,
    RunOptions,
    defaults,
    field_kinds,
)
from ..scene import EFFECTS, rheology
from ..store import read_final

#: one line of help per field; a field not listed here (a new one) still gets its option, with
#: the help of scene.EFFECTS when it is an effect
HELP = {
    "N": "number of disks (even, >= 16)",
    "phi": "packing fraction, Eq. (7)",
    "rate": "shear strain rate (1/tau_e)",
    "strain": "total strain of this run",
    "dt": "time step (tau_e)",
    "Q": "elasticity parameter Q = sqrt(m_s k_e)/(k_d d_s), Eq. (6)",
    "seed": "random seed of the start configuration",
    "sample_strain": "strain between stress samples",
    "discard": "fraction of the run discarded before averaging",
    "skin": "neighbour-list skin (d_s); not given: the rule of rate, box and dt (model.skin_for)",
    "part": "which part of a run continued in parts: 1 the run itself, k > 1 continues part "
    "k-1's end state (see `bagnoldwf extend`)",
    "alpha": "elastic exponent, Eq. (1): 2 harmonic, 2.5 Hertzian (plugin pair style)",
    "size_ratio": "big/small diameter ratio",
    "dissipation": "CDn (Eq. 3, the paper's), CDt (normal + tangential contact damping) or RD "
    "(reservoir damping relative to the affine flow): see `bagnoldwf scenes`",
    "ensemble": "volume (fixed box at --phi) or pressure (the box height holds --pressure)",
    "pressure": "target elastic normal pressure p_yy of --ensemble pressure (k_e/d_s^2)",
    "barostat_strain": "barostat coupling time tau_b = barostat_strain/rate (--ensemble pressure)",
    "pair": "contact-force formulation: auto = the compiled plugin if available, else stock",
    "outputs": "comma list of optional outputs (see `bagnoldwf scenes`), or 'none'",
    "checkpoint_strain": "strain between checkpoints (with --out: a killed run resumes from the last)",
    "ranks": "MPI ranks per run (the mpich wheel's mpiexec)",
    "start_velocities": "scaled (velocities of a start sheared at rate r0 times rate/r0, the "
    "Bagnold scaling) or kept (as stored)",
    "correlation": "velocity correlations and xi in the run (docs/running.md): auto (a Bagnold "
    "scene on one rank), on (any scene on one rank) or off",
}


def option(name: str) -> str:
    return "--" + name.replace("_", "-")


def add_fields(ap: argparse.ArgumentParser, cls, names, use_defaults: bool = True) -> None:
    """One option per dataclass field (Params or RunOptions), typed from the field; its default
    the field's (use_defaults) or None, so that a caller can tell which were given."""
    kinds, dflt = field_kinds(cls), defaults(cls)
    for name in names:
        kind = kinds[name]
        shown = _shown(dflt[name])
        kw = {"choices": PAIRS} if name == "pair" else {}
        if shown is None:  # no fixed default: the help says what decides
            tail = "" if use_defaults else " [default: the plan's]"
        else:
            tail = (
                f" [default {shown}]" if use_defaults else f" [default: the plan's, else {shown}]"
            )
        ap.add_argument(
            option(name),
            dest=name,
            type=_names if kind is tuple else kind,
            default=dflt[name] if use_defaults else None,
            help=f"{HELP.get(name) or EFFECTS.get(name) or f'{cls.__name__}.{name}'}{tail}",
            **kw,
        )


def _shown(d) -> str | None:
    """A field's default as the help shows it; None where the field has none of its own."""
    if d is None or d is dataclasses.MISSING:
        return None
    if isinstance(d, tuple):
        return ",".join(d) or "none"
    return f"{d:g}" if isinstance(d, float) else str(d)


def add_params(ap: argparse.ArgumentParser) -> None:
    """The Params and RunOptions options (--N, --phi, ..., --pair, --outputs) and --from."""
    add_fields(ap, Params, field_kinds(Params))
    add_fields(ap, RunOptions, OPTION_KINDS)
    ap.add_argument(
        "--from",
        dest="start",
        metavar="FILE.h5",
        help="start from the end state of an earlier run (the rate chain)",
    )


def _names(text: str) -> tuple[str, ...]:
    """A comma list of names ('none': the empty list); RunOptions checks them."""
    if text.strip() == "none":
        return ()
    return tuple(x.strip() for x in text.split(",") if x.strip())


def from_args(cls, a: argparse.Namespace, names=None):
    """The dataclass (Params or RunOptions) built from the options of its fields."""
    return cls(**{n: getattr(a, n) for n in (names or field_kinds(cls))})


def _main_scenes(a) -> int:
    print("effects (parameters of the model; the default scene is the paper's):")
    for k, v in EFFECTS.items():
        print(f"  {option(k):18s} {v}")
    print("outputs (--outputs a,b; they change what is recorded, never the trajectory):")
    for k, hlp in OUTPUTS.items():
        print(f"  {k:14s} {hlp}{'  [default]' if k in DEFAULT_OUTPUTS else ''}")
    return 0


def _start(a):
    if a.start is None:
        return None
    if not a.start.strip():
        raise ValueError("--from needs the name of a run file (got an empty name)")

    return read_final(a.start)


def _print_summary(s: dict, p: Params, path, meta: dict, as_json: bool) -> None:
    """The steady-state summary of a run, as one JSON object or as text."""
    if as_json:
        print(json.dumps(s))
        return
    print(f"run file: {path}" if path else "run file: (none, no --out)")
    s0 = s["strain_start"] + p.discard * (s["strain_end"] - s["strain_start"])
    print(
        f"steady state over strain {s0:.4g}..{s['strain_end']:.4g} ({s['n_samples']} samples, "
        "elastic parts only):"
    )
    for k, lab in (("p", "p"), ("sigma", "sigma"), ("mu", "mu")):
        print(f"  {lab:16s} {s[k]:.6g} +- {s[k + '_err']:.2g}")
    for lab, v, e in _coefficients(s, p):
        print(f"  {lab:16s} {v:.6g} +- {e:.2g}")
    print(f"  {'contacts/disk':16s} {s['z']:.6g} +- {s['z_err']:.2g}")
    if "p_yy" in s:  # the pressure ensemble: phi is measured, p_yy held at its target
        print(
            f"  {'phi (measured)':16s} {s['phi']:.6g} +- {s['phi_err']:.2g}  (from {s['phi_start']:g})"
        )
        print(
            f"  {'p_yy':16s} {s['p_yy']:.6g} +- {s['p_yy_err']:.2g}  (target {s['pressure_target']:g})"
        )
    if not s["errors_converged"]:
        print(
            "  note: the run spans fewer than 50 autocorrelation times: the error bars are not "
            "reliable; run longer"
        )
    print(
        f"  {meta['atom_steps_per_second'] / 1e6:.3g} M atom-steps/s, {meta['wall_seconds']:.3g} s wall"
    )


def _coefficients(s: dict, p: Params) -> list[tuple[str, float, float]]:
    """The rheology's coefficients of p and sigma: p/rate^2 for a Bagnold scene, p/rate for a
    Newtonian one (scene.rheology)."""
    if rheology(p) == "Bagnold":
        return [("B_p = p/rate^2", s["B_p"], s["B_p_err"]),
                ("B_sigma", s["B_sigma"], s["B_sigma_err"])]  # fmt: skip
    r = p.rate
    return [("eta_p = p/rate", s["p"] / r, s["p_err"] / r),
            ("eta = sigma/rate", s["sigma"] / r, s["sigma_err"] / r)]  # fmt: skip


def _main_run(a) -> int:
    p, opts = from_args(Params, a), from_args(RunOptions, a)
    # memory, before anything is read, written or allocated
    resources.check(p.N, opts.ranks, area=p.L**2, phi=p.phi)
    start = _start(a)
    if not a.json:
        print(
            f"bagnoldwf run {p.name}: {p.nsteps} steps of dt={p.dt}, L={p.L:.6g}", file=sys.stderr
        )
    for line in p.advice():
        print(f"bagnoldwf: warning: {line}", file=sys.stderr)
    progress = not a.no_progress and not a.json
    if not a.out:
        res = runner.run(p, start, options=opts, progress=progress)
        _print_summary(res.summary, p, None, res.meta, a.json)
        return 0
    res, target = protocol.run_point(a.out, p, a.start, opts, force=a.force, progress=progress)
    if res is None:
        print(f"already done: {target} (same parameters); --force runs it again", file=sys.stderr)
        _print_summary(store.read_summary(target), p, target, store.read_attrs(target), a.json)
        return 0
    _print_summary(res.summary, p, res.path, res.meta, a.json)
    return 0


def _main_deck(a) -> int:
    p, opts = from_args(Params, a), from_args(RunOptions, a)
    start = runner.deck_start(_start(a), Path(a.data))
    files = deck.Files(
        samples=a.samples, final=a.final, plugin_lib=runner.plugin_library(opts.pair, p)
    )
    sys.stdout.write(deck.render(p, opts, start, files).text)
    return 0


def register(sub) -> None:
    """The commands run, deck and scenes."""
    r = sub.add_parser("run", help="simulate one (phi, rate) state point")
    add_params(r)
    r.add_argument(
        "--out", metavar="DIR", help="a one-point campaign store: write DIR/runs/<name>.h5"
    )
    r.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    r.add_argument(
        "--no-progress", action="store_true", help="no progress line on stderr (for scripts)"
    )
    r.add_argument("--force", action="store_true", help="with --out: replace an existing run file")
    r.set_defaults(func=_main_run)
    d = sub.add_parser("deck", help="print the complete LAMMPS deck (runs under a plain lmp)")
    add_params(d)
    d.add_argument("--samples", default="samples.txt", help="sample file the deck writes")
    d.add_argument("--final", default="final.data", help="end-state data file the deck writes")
    d.add_argument(
        "--data", default="start.data", help="with --from: where to write the start data"
    )
    d.set_defaults(func=_main_deck)
    sc = sub.add_parser(
        "scenes", help="the effects and outputs a scene can switch on, one line each"
    )
    sc.set_defaults(func=_main_scenes)
