"""The one pricer: what a run costs, from the first source that has a price.

Every cost estimate of the package (``sweep --pretend``, the schedule of ``--ranks auto``, the
closed loop's planner, the accuracy study's plan) asks :func:`pricer` for one. The sources, in
order of preference:

1. an atom-steps/s rate given by the caller (``sweep --pretend`` of a script);
2. the stored cost model of this machine (costmodel.py) where it has an entry for the pair path
   the runs use: per-run and per-process overheads, throughput per N, the MPI scaling;
3. the median throughput of the runs already in the store (their ``atom_steps_per_second``);
4. DEFAULT_ATOM_STEPS_PER_S of the pair path, one core of this machine.

Sources 1, 3 and 4 price a run as N * nsteps / rate, at one rank only.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from .. import store
from ..engine import plugin, runner
from . import costmodel

#: atom-steps per second of one core of this machine per pair path: the stock deck and the
#: plugin's tuned deck at phi = 0.84, N = 1024-16384, rates 1e-4 and 1e-5 (benchmarks/
#: throughput.py, 2026-12-22, the 2-core AMD EPYC of docs/formulations.md: 3.0-3.6 M and
#: 26.7-34.5 M); "auto" is priced as the plugin (the default where a compiler is), without
#: building it, so the default is the same on every machine
DEFAULT_ATOM_STEPS_PER_S = {"harmonic": 3.2e6, "plugin": 3.0e7, "auto": 3.0e7}


@dataclass(frozen=True)
class Pricer:
    """The price of a run (wall s, without the per-process overhead) from one source: the cost
    model's entry for ``pair`` (``model`` set) or a flat ``atom_steps_per_s``."""

    #: the pair path the cost model prices (runner.resolve_pair); a flat rate keeps the name given
    pair: str
    source: str  #: where the price comes from, in words
    model: costmodel.CostModel | None = None
    atom_steps_per_s: float | None = None

    @property
    def entry(self) -> costmodel.PairCost | None:
        """The cost model's measurements for the pair path (None: a flat rate)."""
        return self.model.entry(self.pair) if self.model is not None else None

    @property
    def process_overhead_s(self) -> float:
        """What every process (a sweep, each spawned worker) pays once: imports, LAMMPS."""
        return self.model.process_overhead_s if self.model is not None else 0.0

    def seconds(self, N: int, nsteps: int, random_start: bool = True, ranks: int = 1) -> float:
        """Wall seconds of one run of N disks and ``nsteps`` steps on ``ranks`` MPI ranks."""
        if self.model is not None:
            return self.model.run_seconds(N, nsteps, self.pair, random_start, ranks=ranks)
        if ranks > 1:
            raise ValueError(
                f"pricing runs at {ranks} ranks needs the stored cost model with its MPI scaling "
                f"(this one: {self.source}): run `bagnoldwf costmodel`"
            )
        return N * nsteps / self.atom_steps_per_s

    def run(self, spec, ranks: int = 1) -> float:
        """The price of a plan.RunSpec (a random start when it continues no other run)."""
        p = spec.params
        return self.seconds(p.N, p.nsteps, spec.after is None, ranks)

    def describe(self, N: int) -> str:
        """One line: the source and what it says at N disks."""
        if self.model is None:
            return f"{self.atom_steps_per_s / 1e6:.3g} M atom-steps/s per worker ({self.source})"
        e = self.entry
        return (
            f"stored cost model ({self.pair}, measured {e.measured} at N {min(e.N)}..{max(e.N)}: "
            f"{e.throughput(N) / 1e6:.3g} M atom-steps/s at N={N}, "
            f"{e.overhead(N):.2g} s per random start, "
            f"{self.model.process_overhead_s:.2g} s per process)"
        )


def measured_throughput(out: str | Path) -> float | None:
    """Median atom-steps/s of the finished runs in a store (the cost model's own calibration)."""
    vals = []
    for h5 in store.Campaign(out).run_files():
        try:
            v = store.read_attrs(h5).get("atom_steps_per_second")
        except store.StoreError:
            continue
        if v and v == v:
            vals.append(float(v))
    return sorted(vals)[len(vals) // 2] if vals else None


def pricer(
    pair: str,
    out: str | Path | None = None,
    *,
    atom_steps_per_s: float | None = None,
    cost_model: costmodel.CostModel | str | None = "stored",
    stream=None,
) -> Pricer:
    """The pricer of runs with the formulation ``pair`` (options.PAIRS, resolved here) whose
    store is ``out``: the first source of the module docstring that has a price.

    cost_model: "stored" (costmodel.load()), a CostModel, or None to skip source 2; a model
    without an entry for the pair path says so on ``stream`` (default stderr), and so does a
    stored plugin entry measured with another build of the plugin (its ``build`` key is not
    plugin.build_key(): a changed kernel), which is not used."""
    stream = stream if stream is not None else sys.stderr
    if atom_steps_per_s is not None:
        return Pricer(pair, "given", atom_steps_per_s=float(atom_steps_per_s))
    model, path = _stored(cost_model, pair, stream)
    if model is not None:
        return Pricer(path, f"stored cost model ({path})", model=model)
    rate = measured_throughput(out) if out is not None and Path(out).exists() else None
    if rate is not None:
        return Pricer(pair, "measured in this store", atom_steps_per_s=rate)
    return Pricer(pair, "default for one core", atom_steps_per_s=DEFAULT_ATOM_STEPS_PER_S[pair])


def _stored(cost_model, pair: str, stream) -> tuple[costmodel.CostModel | None, str]:
    """(the cost model with an entry for the pair path, that path), or (None, pair); the pair
    is resolved (which may build the plugin) only where a model is there to price it."""
    if cost_model is None:
        return None, pair
    model = costmodel.load(stream=stream) if cost_model == "stored" else cost_model
    if model is None:
        return None, pair
    path = runner.resolve_pair(pair)
    if path not in model.pairs:
        print(
            f"note: the stored cost model has no entry for pair path {path!r}; "
            f"run `bagnoldwf costmodel --pair {path}`",
            file=stream,
        )
        return None, pair
    stale = cost_model == "stored" and path == "plugin"  # a model given is the caller's choice
    if stale and model.pairs[path].build != (key := plugin.build_key()):
        was = model.pairs[path].build or "not recorded"
        print(
            f"note: the stored cost model's plugin entry was measured with another build of the "
            f"plugin ({was}; this one is {key}), so its speed is not this kernel's: it is not "
            "used; run `bagnoldwf costmodel --pair plugin`",
            file=stream,
        )
        return None, pair
    return model, path
