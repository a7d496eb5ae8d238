"""The cost model: what a run costs on this machine, its MPI scaling and its file (pure).

The model of the wall time of one run of N disks and ``nsteps`` steps (seconds)::

    t = overhead(N, start) + N * nsteps / R(N)

- R(N): atom-steps per second of the shear run, measured per pair path ("harmonic", "plugin")
  at a few N and interpolated in log N (held constant outside the measured range);
- overhead(N, start) = a + b N: LAMMPS instance, deck setup, neighbour build, writing the run
  file and, for a random start, the FIRE relaxation of the random placement (that is why it
  grows with N); a straight line fitted to the measured N, separately for random starts and for
  starts from a configuration (the later links of a rate chain);
- once per process: Python and LAMMPS imports (``process_overhead_s``).

With R MPI ranks (``mpiexec -n R`` around the wheel's ``lmp``, runner._execute_mpi), a stated
strong-scaling model (:class:`MpiScaling`), per step of N atoms::

    t_step(N, R) = N / (R * R1(N)) + [R > 1] * (lam + kappa * sqrt(N / R))

the per-atom work divided over the ranks, plus a communication term: a fixed latency ``lam``
(s per step: the ghost exchange's messages and the reductions of the thermo output) and a term
that grows with the subdomain's surface, which in 2D holds ~sqrt(N/R) atoms (``kappa``, s per
boundary atom and step: the ghost atoms sent and received). A run with R > 1 pays
``launch_s`` once more (mpiexec, a fresh lmp, reading the data file). ``lam`` and ``kappa`` are
fitted (non-negative least squares) to the 2-rank step times measured at each calibrated N; what
the model says for R > 2 is an extrapolation beyond the measured ranks, and across nodes it
knows nothing of the network.

Measured by studies/calibration.py (``bagnoldwf costmodel``); priced by pricing.py.

Stored as JSON at ``$BAGNOLDWF_COSTMODEL``, else ``$BAGNOLDWF_CACHE_DIR/costmodel.json``, else
``$XDG_CACHE_HOME/bagnoldwf/costmodel.json`` (``~/.cache``), written to a temporary file and
renamed. Entries of other pair paths in an existing file are kept. A file measured on another
host is not used (:func:`load` returns None and says why).
"""

from __future__ import annotations

import io
import json
import math
import os
import platform
import socket
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..store import atomic_write

FORMAT = "bagnoldwf-costmodel-1"
#: calibration state point: near phi_J, a rate at which short runs have many steps
CAL_PHI, CAL_RATE, CAL_SAMPLE_STRAIN = 0.84, 1e-3, 1e-3


class CostModelError(ValueError):
    """A cost-model file that cannot be used: the message says what is wrong."""


def path() -> Path:
    """Where the cost model is stored (see the module docstring)."""
    p = os.environ.get("BAGNOLDWF_COSTMODEL")
    if p:
        return Path(p)
    base = os.environ.get("BAGNOLDWF_CACHE_DIR")
    if base:
        return Path(base) / "costmodel.json"
    xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(xdg) / "bagnoldwf" / "costmodel.json"


@dataclass(frozen=True)
class MpiScaling:
    """The measured 2-rank speed-up per calibrated N and the strong-scaling model fitted to it
    (module docstring): per step ``N / (R R1(N)) + lam + kappa sqrt(N / R)`` for R > 1."""

    N: tuple[int, ...]
    speedup_2: tuple[float, ...]  #: measured t_step(N, 1) / t_step(N, 2)
    lam: float  #: s per step: latency of the ghost exchange
    kappa: float  #: s per step and boundary atom: the subdomain-surface term
    launch_s: float  #: s once per run with R > 1: mpiexec and a fresh lmp
    ranks_measured: tuple[int, ...] = (1, 2)
    load: str = ""  #: load averages and cores while measured (the numbers are only that good)
    measured: str = ""
    #: measured while other processes left fewer free cores than ranks: a speed-up that says
    #: more about the load than about MPI (a later save keeps a quieter measurement instead)
    loaded: bool = False

    def __post_init__(self):
        if len(self.N) != len(self.speedup_2) or not self.N:
            raise CostModelError("cost model mpi entry: N and speedup_2 differ in length")
        if not all(math.isfinite(x) and x > 0 for x in self.speedup_2):
            raise CostModelError(f"cost model mpi entry: speedup_2 not > 0: {self.speedup_2}")
        for k in ("lam", "kappa", "launch_s"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v >= 0):
                raise CostModelError(f"cost model mpi entry: {k} = {v!r}, must be >= 0")

    def comm_s(self, N: int, ranks: int) -> float:
        """The communication seconds per step at R ranks (0 for one rank)."""
        return 0.0 if ranks <= 1 else self.lam + self.kappa * math.sqrt(N / ranks)

    def as_dict(self) -> dict:
        return {
            "N": list(self.N),
            "speedup_2": list(self.speedup_2),
            "lam": self.lam,
            "kappa": self.kappa,
            "launch_s": self.launch_s,
            "ranks_measured": list(self.ranks_measured),
            "load": self.load,
            "measured": self.measured,
            "loaded": self.loaded,
            "model": "t_step = N/(R R1(N)) + lam + kappa sqrt(N/R) for R > 1; beyond "
            f"{max(self.ranks_measured)} ranks an extrapolation",
        }

    @classmethod
    def from_dict(cls, d: dict) -> MpiScaling:
        return cls(
            N=tuple(int(n) for n in d["N"]),
            speedup_2=tuple(float(x) for x in d["speedup_2"]),
            lam=float(d["lam"]),
            kappa=float(d["kappa"]),
            launch_s=float(d["launch_s"]),
            ranks_measured=tuple(int(r) for r in d.get("ranks_measured", (1, 2))),
            load=str(d.get("load", "")),
            measured=str(d.get("measured", "")),
            loaded=bool(d.get("loaded", False)),
        )


def fit_scaling(
    N, step_1_s, step_2_s, launch_s: float = 0.0, load: str = "", measured: str = ""
) -> MpiScaling:
    """The model's ``lam``, ``kappa`` (>= 0) from step times (s) measured with 1 and 2 ranks at
    each N: least squares of ``t2 - t1 / 2 = lam + kappa sqrt(N / 2)``, non-negative (with one N,
    or when a free fit would make one of them negative, the other alone)."""
    from scipy.optimize import nnls  # on use: scipy.optimize costs start-up time of the CLI

    N = [int(n) for n in N]
    t1, t2 = np.asarray(step_1_s, float), np.asarray(step_2_s, float)
    if len(N) != len(t1) or len(N) != len(t2) or not N:
        raise CostModelError("fit_scaling: N and the step times differ in length")
    excess = np.maximum(t2 - t1 / 2, 0.0)
    root = np.sqrt(np.asarray(N, float) / 2)
    if len(N) == 1:  # one equation: the latency alone (the cheaper assumption at large N)
        lam, kappa = float(excess[0]), 0.0
    else:
        # relative residuals: every N weighs alike, whatever its step time
        w = 1.0 / np.maximum(t2, 1e-300)
        (lam, kappa), _ = nnls(np.column_stack([w, w * root]), w * excess)
    return MpiScaling(
        N=tuple(N),
        speedup_2=tuple(float(a / b) for a, b in zip(t1, t2, strict=True)),
        lam=float(lam),
        kappa=float(kappa),
        launch_s=max(0.0, float(launch_s)),
        load=load,
        measured=measured,
    )


@dataclass(frozen=True)
class PairCost:
    """Measurements of one pair path: per calibrated N (ascending) the throughput (atom-steps/s)
    and the per-run overheads (s) for a random start and a start from a configuration."""

    N: tuple[int, ...]
    atom_steps_per_s: tuple[float, ...]
    overhead_random_s: tuple[float, ...]
    overhead_config_s: tuple[float, ...]
    measured: str = ""
    phi: float = CAL_PHI
    rate: float = CAL_RATE
    mpi: MpiScaling | None = None  #: None: never measured with ranks (runs are one rank)
    #: the plugin path: plugin.build_key() of the build measured ("" for the stock path, or a
    #: file written before the key was recorded); pricing ignores an entry of another build
    build: str = ""

    def __post_init__(self):
        n = len(self.N)
        if n == 0 or any(
            len(x) != n
            for x in (self.atom_steps_per_s, self.overhead_random_s, self.overhead_config_s)
        ):
            raise CostModelError("cost model entry: N and the measured lists differ in length")
        if list(self.N) != sorted(set(self.N)):
            raise CostModelError(f"cost model entry: N must be ascending and distinct: {self.N}")
        if not all(math.isfinite(r) and r > 0 for r in self.atom_steps_per_s):
            raise CostModelError(
                f"cost model entry: atom_steps_per_s not > 0: {self.atom_steps_per_s}"
            )

    def throughput(self, N: int) -> float:
        """R(N), atom-steps/s: piecewise linear in log N, constant outside the measured range."""
        xs = [math.log(n) for n in self.N]
        x = min(max(math.log(N), xs[0]), xs[-1])
        for k in range(len(xs) - 1):
            if x <= xs[k + 1]:
                w = (x - xs[k]) / (xs[k + 1] - xs[k])
                return math.exp(
                    (1 - w) * math.log(self.atom_steps_per_s[k])
                    + w * math.log(self.atom_steps_per_s[k + 1])
                )
        return self.atom_steps_per_s[-1]

    def overhead(self, N: int, random_start: bool = True) -> float:
        """a + b N (s), least squares over the calibrated N; never below zero."""
        y = self.overhead_random_s if random_start else self.overhead_config_s
        a, b = _line(self.N, y)
        return max(0.0, a + b * N)

    def step_seconds(self, N: int, ranks: int = 1) -> float:
        """Wall seconds of one step of N atoms on ``ranks`` MPI ranks (module docstring)."""
        self._check_ranks(ranks)
        t = N / (ranks * self.throughput(N))
        return t + (self.mpi.comm_s(N, ranks) if ranks > 1 else 0.0)

    def speedup(self, N: int, ranks: int) -> float:
        """Predicted t_step(N, 1) / t_step(N, R): measured at R = 2, extrapolated beyond."""
        return self.step_seconds(N, 1) / self.step_seconds(N, ranks)

    def _check_ranks(self, ranks: int) -> None:
        if not (isinstance(ranks, int) and ranks >= 1):
            raise ValueError(f"ranks={ranks!r}: must be an integer >= 1")
        if ranks > 1 and self.mpi is None:
            raise CostModelError(
                "the cost model has no MPI scaling for this pair path: "
                "run `bagnoldwf costmodel` (without --no-mpi) to measure the 2-rank speed-up"
            )

    def as_dict(self) -> dict:
        return {
            "N": list(self.N),
            "atom_steps_per_s": list(self.atom_steps_per_s),
            "overhead_random_s": list(self.overhead_random_s),
            "overhead_config_s": list(self.overhead_config_s),
            "measured": self.measured,
            **({"build": self.build} if self.build else {}),
            "phi": self.phi,
            "rate": self.rate,
            **({"mpi": self.mpi.as_dict()} if self.mpi is not None else {}),
        }


def _line(x, y) -> tuple[float, float]:
    if len(x) == 1:
        return float(y[0]), 0.0
    n = len(x)
    mx, my = sum(x) / n, sum(y) / n
    sxx = sum((a - mx) ** 2 for a in x)
    b = sum((a - mx) * (c - my) for a, c in zip(x, y, strict=True)) / sxx
    return my - b * mx, b


@dataclass(frozen=True)
class CostModel:
    """The stored cost model: per pair path a :class:`PairCost`, and the per-process overhead."""

    pairs: dict[str, PairCost]
    process_overhead_s: float = 0.0
    host: str = field(default_factory=socket.gethostname)
    lammps_version: str = ""

    def entry(self, pair: str) -> PairCost:
        if pair not in self.pairs:
            raise KeyError(
                f"the cost model has no entry for pair path {pair!r} (has {sorted(self.pairs)}): "
                f"run `bagnoldwf costmodel --pair {pair}`"
            )
        return self.pairs[pair]

    def run_seconds(
        self, N: int, nsteps: int, pair: str, random_start: bool = True, ranks: int = 1
    ) -> float:
        """Predicted wall seconds of one run on ``ranks`` MPI ranks (without the per-process
        overhead); the per-run overhead is not divided over the ranks (FIRE, I/O: mostly serial)."""
        e = self.entry(pair)
        launch = e.mpi.launch_s if ranks > 1 and e.mpi is not None else 0.0
        return e.overhead(N, random_start) + launch + nsteps * e.step_seconds(N, ranks)

    def has_mpi(self, pair: str) -> bool:
        return pair in self.pairs and self.pairs[pair].mpi is not None

    def as_dict(self) -> dict:
        return {
            "format": FORMAT,
            "host": self.host,
            "machine": platform.machine(),
            "lammps_version": self.lammps_version,
            "process_overhead_s": self.process_overhead_s,
            "pairs": {k: v.as_dict() for k, v in sorted(self.pairs.items())},
        }

    @classmethod
    def from_dict(cls, d: dict) -> CostModel:
        if not isinstance(d, dict) or d.get("format") != FORMAT:
            raise CostModelError(
                f"not a cost model (format {d.get('format') if isinstance(d, dict) else None!r}, want {FORMAT!r})"
            )
        try:
            pairs = {
                str(k): PairCost(
                    N=tuple(int(n) for n in v["N"]),
                    atom_steps_per_s=tuple(float(x) for x in v["atom_steps_per_s"]),
                    overhead_random_s=tuple(float(x) for x in v["overhead_random_s"]),
                    overhead_config_s=tuple(float(x) for x in v["overhead_config_s"]),
                    measured=str(v.get("measured", "")),
                    build=str(v.get("build", "")),
                    phi=float(v.get("phi", CAL_PHI)),
                    rate=float(v.get("rate", CAL_RATE)),
                    mpi=MpiScaling.from_dict(v["mpi"]) if v.get("mpi") else None,
                )
                for k, v in d["pairs"].items()
            }
            return cls(
                pairs=pairs,
                process_overhead_s=float(d.get("process_overhead_s", 0.0)),
                host=str(d.get("host", "")),
                lammps_version=str(d.get("lammps_version", "")),
            )
        except (KeyError, TypeError, ValueError, AttributeError) as e:
            if isinstance(e, CostModelError):
                raise
            raise CostModelError(f"malformed cost model: {e!r}") from e


def load(
    where: str | Path | None = None, *, any_host: bool = False, stream=None
) -> CostModel | None:
    """The stored cost model, or None (absent, unreadable or measured on another host: a note
    on ``stream``, default stderr, says which)."""
    p = Path(where) if where is not None else path()
    stream = stream if stream is not None else sys.stderr
    if not p.exists():
        return None
    try:
        m = CostModel.from_dict(json.loads(p.read_text()))
    except (OSError, ValueError) as e:
        print(f"bagnoldwf: ignoring cost model {p}: {e}", file=stream)
        return None
    if not any_host and m.host != socket.gethostname():
        print(
            f"bagnoldwf: ignoring cost model {p}: measured on host {m.host!r}, "
            f"this is {socket.gethostname()!r}",
            file=stream,
        )
        return None
    return m


def save(model: CostModel, where: str | Path | None = None) -> Path:
    """Write the model (merged over the other pair paths of an existing file), atomically."""
    p = Path(where) if where is not None else path()
    p.parent.mkdir(parents=True, exist_ok=True)
    old = load(p, any_host=True, stream=io.StringIO()) if p.exists() else None
    pairs = dict(old.pairs) if old is not None and old.host == model.host else {}
    pairs.update(model.pairs)
    merged = CostModel(pairs, model.process_overhead_s, model.host, model.lammps_version)
    return atomic_write(p, json.dumps(merged.as_dict(), indent=1))


def describe_scaling(m: MpiScaling) -> str:
    return (
        f"MPI model: t_step = N/(R R1(N)) + {m.lam:.3g} s + {m.kappa:.3g} s * sqrt(N/R) for R > 1, "
        f"+{m.launch_s:.2g} s per run to launch; fitted to ranks {list(m.ranks_measured)} at "
        f"N {list(m.N)} ({m.load}); beyond {max(m.ranks_measured)} ranks an extrapolation"
        + ("; MEASURED UNDER LOAD (fewer free cores than ranks): recalibrate on an idle machine"
           if m.loaded else "")
    )  # fmt: skip


def describe(m: CostModel) -> str:
    lines = [
        f"cost model of host {m.host} (LAMMPS {m.lammps_version}); per process {m.process_overhead_s:.3g} s"
    ]
    for name, e in sorted(m.pairs.items()):
        for k, N in enumerate(e.N):
            lines.append(
                f"  {name:8s} N={N:6d}  {e.atom_steps_per_s[k] / 1e6:7.3g} M atom-steps/s  "
                f"overhead {e.overhead_random_s[k]:6.3g} s random start, "
                f"{e.overhead_config_s[k]:6.3g} s from a configuration  ({e.measured})"
            )
        if e.mpi is not None:
            for N, s2 in zip(e.mpi.N, e.mpi.speedup_2, strict=True):
                lines.append(f"  {name:8s} N={N:6d}  2-rank speed-up {s2:.3g} (measured)")
            lines.append(f"  {name:8s} {describe_scaling(e.mpi)}")
            for N in (4096, 65536, 262144):
                sp = ", ".join(f"{R}: {e.speedup(N, R):.3g}" for R in (2, 8, 32, 128))
                lines.append(f"  {name:8s} N={N:6d}  predicted speed-up at R ranks {{{sp}}}")
        else:
            lines.append(f"  {name:8s} no MPI scaling measured: runs priced at one rank")
    return "\n".join(lines)
