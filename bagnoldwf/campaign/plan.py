"""Campaign plans: a TOML file (or the same options on the command line) -> a validated Plan.

A plan is data, never code: every value is typed here and range-checked by Params and RunOptions
(every state point is built before anything runs), unknown keys are refused, and each error names
the key and, for a file, its line. The [campaign] keys are generated from the dataclass fields.
``from_dict(plan.as_dict()) == plan``.

(About 480 lines: the file format, its checks with the file's line numbers, the explicit runs, the
TOML writer and the campaign record are one concept, the plan on disk.)

    [campaign]
    out = "campaign"            # the store folder
    N = 128
    seeds = [1]                 # one independent rate chain per (phi, seed)
    dt = 0.1
    Q = 1.0
    sample_strain = 1e-3
    discard = 0.2
    checkpoint_strain = 1.0     # strain between checkpoints of a run
    # ... and every other field of model.Params (alpha, size_ratio, skin, ...) but phi, rate,
    # strain, seed, and of options.RunOptions (pair, outputs, ranks)

    [grid]
    phi = [0.83, 0.84]          # or { start = 0.83, stop = 0.85, num = 5 }
    rates = [1e-2, 1e-3]        # run in descending order: each from the end of the larger

    [strain]                    # total strain per rate: a table ...
    "1e-2" = 2.0
    "1e-3" = 1.0
    # ... or a rule: rule = "paper", scale = 1.0, phi_J = 0.8434

    [[run]]                     # explicit runs (what `bagnoldwf propose --write` writes), with or
    phi = 0.8431                # instead of [grid] and [strain]: each continues the named run's
    rate = 3e-6                 # end state (start, in the same store), or the run before it at the
    strain = 4.0                # same (phi, seed), or starts at random; seed and sample_strain
    start = "N1024_phi0.843100_rate1.0000e-05_Q1_a2_seed1"   # are optional
    # part = 2                  # a continuation of the state point's run (`bagnoldwf extend`):
                                # its start is the part before it, and it discards nothing
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from bagnold_analysis import paper

from ..model import ParameterError, Params
from ..options import GRID_FIELDS, OPTION_KINDS, PARAM_KINDS, RunOptions, defaults
from ..stats import MIN_SAMPLES


class PlanError(ValueError):
    """A plan that cannot run: the message names the key (and the line of the file)."""


#: [campaign] keys: the store, the seeds, every Params field a grid point does not fix, every option
PLAN_PARAMS = {k: v for k, v in PARAM_KINDS.items() if k not in GRID_FIELDS}
_CAMPAIGN = {"out": str, "seeds": list, **PLAN_PARAMS, **OPTION_KINDS}
_GRID = {"phi": (list, dict), "rates": list}
_SECTIONS = ("campaign", "grid", "strain", "run")
_RUN = {"phi": float, "rate": float, "strain": float, "seed": int, "sample_strain": float,
        "start": str, "part": int}  # fmt: skip
_NAME = re.compile(r"^[A-Za-z0-9_.+-]{1,200}$")  #: a run name, as Params.name writes it
#: the most runs one plan may hold: the paper's campaign (examples/paper.toml) is ~1,000;
#: `sweep --pretend` prices 10,000 in about 3 s here
MAX_RUNS = 100_000
RECORD_FORMAT = "bagnoldwf-campaign-2"  #: campaign.json; "-1" (flat, before issue 12) is read too


@dataclass(frozen=True)
class RunSpec:
    """One state point of a chain: its parameters and the run it starts from (None: random)."""

    params: Params
    after: str | None


@dataclass(frozen=True)
class RunEntry:
    """One explicit run of a plan ([[run]]): what differs from the plan's [campaign] Params."""

    phi: float
    rate: float
    strain: float
    seed: int = 1
    sample_strain: float | None = None
    start: str | None = None
    part: int = 1  #: > 1: a continuation (model.Params.part), which discards nothing

    def as_dict(self) -> dict:
        d = {k: v for k, v in dataclasses.asdict(self).items() if v is not None}
        return d if self.part != 1 else {k: v for k, v in d.items() if k != "part"}


@dataclass(frozen=True)
class Plan:
    """A campaign: store folder, seeds, grid, strain per rate (a table or the paper's rule), the
    Params fields the plan sets (``params``; the rest take Params' defaults) and the RunOptions."""

    out: str
    seeds: tuple[int, ...]
    phis: tuple[float, ...]
    rates: tuple[float, ...]  # descending
    strains: dict = field(hash=False)  # rate -> strain, or the rule below
    rule: dict | None = field(default=None, hash=False)
    params: dict = field(default_factory=dict, hash=False)
    options: RunOptions = RunOptions()
    runs: tuple[RunEntry, ...] = ()  #: explicit runs, beside (or instead of) the grid

    @property
    def N(self) -> int:
        return self.params.get("N", Params.N)

    def entry_point(self, e: RunEntry) -> Params:
        """The Params of an explicit run."""
        kw = {**defaults(Params), **self.params}
        if e.part > 1:
            kw["discard"] = 0.0  # a continuation starts in the steady state of the part before
        sample = e.sample_strain if e.sample_strain is not None else kw["sample_strain"]
        sample = min(sample, e.strain * (1 - kw["discard"]) / MIN_SAMPLES)
        return Params(**{**kw, "phi": e.phi, "rate": e.rate, "strain": e.strain, "seed": e.seed,
                         "sample_strain": sample, "part": e.part})  # fmt: skip

    def entry_chains(self) -> list[list[RunSpec]]:
        """The explicit runs as chains per (phi, seed, part), rates descending: each starts from
        its ``start``, or the entry before it in its chain, or at random. An entry whose start is
        another run than the entry before it begins a chain of its own (the continuations of
        one phi at several rates wait for no one)."""
        groups: dict[tuple, list[RunEntry]] = {}
        for e in self.runs:
            groups.setdefault((e.phi, e.seed, e.part), []).append(e)
        out = []
        for entries in groups.values():
            chain, prev = [], None
            for e in sorted(entries, key=lambda e: -e.rate):
                p = self.entry_point(e)
                if chain and e.start is not None and e.start != prev:
                    out.append(chain)
                    chain = []
                chain.append(RunSpec(p, e.start if e.start is not None else prev))
                prev = p.name
            out.append(chain)
        return out

    def strain_for(self, phi: float, rate: float) -> float:
        if self.rule is None:
            return self.strains[rate]
        return paper_strain(
            phi, rate, self.rule.get("phi_J", paper.STRAIN_RULE_PHI_J), self.rule.get("scale", 1.0)
        )

    def point(self, phi: float, rate: float, seed: int) -> Params:
        """The Params of one state point; sampling is made fine enough for MIN_SAMPLES samples."""
        strain = self.strain_for(phi, rate)
        kw = {**defaults(Params), **self.params}
        sample = min(kw["sample_strain"], strain * (1 - kw["discard"]) / MIN_SAMPLES)
        grid = {"phi": phi, "rate": rate, "strain": strain, "seed": seed, "sample_strain": sample}
        return Params(**{**kw, **grid})

    def chains(self) -> list[list[RunSpec]]:
        """Independent chains, one per (phi, seed); within a chain rates descend. Built once per
        plan (every state point's Params is validated): later calls copy the lists."""
        if "_chains" not in self.__dict__:
            object.__setattr__(self, "_chains", self._build_chains())
        return [list(ch) for ch in self.__dict__["_chains"]]

    def _build_chains(self) -> list[list[RunSpec]]:
        out = []
        for seed in self.seeds:
            for phi in self.phis:
                chain, prev = [], None
                for rate in self.rates:
                    p = self.point(phi, rate, seed)
                    chain.append(RunSpec(p, prev))
                    prev = p.name
                out.append(chain)
        return out + self.entry_chains()

    def as_dict(self) -> dict:
        """The plan in the form of its TOML file (from_dict reads it back to an equal Plan)."""
        strain = dict(self.rule) if self.rule else {repr(k): v for k, v in self.strains.items()}
        d = {
            "campaign": {
                "out": self.out,
                "seeds": list(self.seeds),
                **self.params,
                **self.options.as_dict(),
            }
        }
        if self.phis:
            d |= {"grid": {"phi": list(self.phis), "rates": list(self.rates)}, "strain": strain}
        if self.runs:
            d["run"] = [e.as_dict() for e in self.runs]
        return d


def paper_strain(
    phi: float, rate: float, phi_J: float = paper.STRAIN_RULE_PHI_J, scale: float = 1.0
) -> float:
    """Total strain following Sec. II: 10-30 for rate >= 1e-5, 2-10 at 1e-6, 0.5-2 at 1e-7,
    0.5-0.8 at 2e-8, longer close to phi_J. The base is interpolated in log(rate); the factor
    1 + 2 exp(-|phi - phi_J| / 0.003) triples it at phi_J."""
    pts = [(2e-8, 0.5), (1e-7, 0.5), (1e-6, 2.0), (1e-5, 10.0)]
    lr = math.log10(rate)
    if rate >= 1e-5:
        base = 10.0
    elif rate <= 2e-8:
        base = 0.5
    else:
        for (r0, s0), (r1, s1) in zip(pts, pts[1:], strict=False):
            if r0 <= rate <= r1:
                t = (lr - math.log10(r0)) / (math.log10(r1) - math.log10(r0))
                base = s0 + t * (s1 - s0)
                break
    return scale * base * (1.0 + 2.0 * math.exp(-abs(phi - phi_J) / 0.003))


def _line(text: str | None, key: str) -> str:
    if not text:
        return ""
    pat = re.compile(rf"^\s*\"?{re.escape(key)}\"?\s*=", re.M)
    m = pat.search(text)
    return f" (line {text[: m.start()].count(chr(10)) + 1})" if m else ""


def _value(v, kind, key: str, text):
    """A plan value of the type its field takes (int, float, str, a list of names)."""
    k = key.split(".")[-1]
    if kind in (int, float):
        return _num(v, key, text, kind)
    if kind is tuple and isinstance(v, list) and all(isinstance(x, str) for x in v):
        return tuple(v)
    if kind is not tuple and isinstance(v, kind) and not (kind is not bool and isinstance(v, bool)):
        return v
    want = "a list of names" if kind is tuple else f"a {kind.__name__}"
    raise PlanError(f"plan key {key!r}{_line(text, k)}: expected {want}, got {v!r}")


def _num(v, key: str, text, kind=float) -> float:
    ok = (
        (isinstance(v, (int, float)) and not isinstance(v, bool))
        if kind is float
        else (isinstance(v, int) and not isinstance(v, bool))
    )
    try:
        finite = math.isfinite(v) if ok else False
    except OverflowError:  # an integer beyond float range
        finite = False
    if not ok or (kind is float and not finite) or (kind is int and abs(v) > 2**62):
        raise PlanError(
            f"plan key {key!r}{_line(text, key.split('.')[-1])}: expected "
            f"{'a number' if kind is float else 'an integer'}, got {v!r}"
        )
    return kind(v)


def _sections(d, text) -> tuple[dict, dict, dict]:
    if not isinstance(d, dict):
        raise PlanError("plan must be a table of sections [campaign], [grid], [strain]")
    for sec in d:
        if sec not in _SECTIONS:
            raise PlanError(
                f"plan has unknown section or key {sec!r}{_line(text, sec)}: allowed {sorted(_SECTIONS)}"
            )
    if "run" in d and "grid" not in d and "strain" not in d:  # explicit runs only
        d = {**d, "grid": {"phi": [], "rates": []}, "strain": {}}
    for sec in _SECTIONS[:3]:
        if sec not in d:
            raise PlanError(f"plan is missing the section [{sec}]")
        if not isinstance(d[sec], dict):
            raise PlanError(f"plan section {sec!r}{_line(text, sec)} must be a table")
    for sec, known, required in (
        ("campaign", _CAMPAIGN, ("out", "N")),
        ("grid", _GRID, ("phi", "rates")),
    ):
        for k in d[sec]:
            if k not in known:
                raise PlanError(
                    f"plan key '{sec}.{k}'{_line(text, k)} is unknown: allowed {sorted(known)}"
                )
        for k in required:
            if k not in d[sec]:
                raise PlanError(f"plan key '{sec}.{k}' is missing")
    return d["campaign"], d["grid"], d["strain"]


def _out(out, text, base: Path | None) -> str:
    # any printable name (spaces, quotes, $, {}, #, non-ASCII) is a folder a store can live in: a
    # deck names its files relative to the run's work folder and never holds this path
    if not isinstance(out, str) or not out or any(ord(c) < 32 or ord(c) == 127 for c in out):
        raise PlanError(
            f"plan key 'campaign.out'{_line(text, 'out')}: expected a folder name without "
            f"control characters (newline, tab, NUL), got {out!r}"
        )
    return str(base / out) if base is not None and not Path(out).is_absolute() else out


def _list(v, key: str, text, kind=float, what="numbers") -> tuple:
    """A non-empty list of distinct numbers."""
    k = key.split(".")[-1]
    if not isinstance(v, list) or not v:
        raise PlanError(f"plan key {key!r}{_line(text, k)}: expected a non-empty list of {what}")
    vals = tuple(_num(x, key, text, kind) for x in v)
    if len(set(vals)) != len(vals):
        raise PlanError(f"plan key {key!r}{_line(text, k)}: duplicated entries {list(vals)}")
    return vals


def _phis(phi, text) -> tuple[float, ...]:
    if not isinstance(phi, dict):
        return _list(phi, "grid.phi", text, what="packing fractions or a range table")
    if set(phi) != {"start", "stop", "num"}:
        raise PlanError(
            f"plan key 'grid.phi'{_line(text, 'phi')}: a range needs exactly start, stop, num"
        )
    a, b = _num(phi["start"], "grid.phi.start", text), _num(phi["stop"], "grid.phi.stop", text)
    n = _num(phi["num"], "grid.phi.num", text, int)
    if not 1 <= n <= 10000:
        raise PlanError(f"plan key 'grid.phi.num'{_line(text, 'num')}: allowed 1..10000, got {n}")
    return tuple(a + (b - a) * k / (n - 1) if n > 1 else a for k in range(n))


def _strains(s: dict, rates, text) -> tuple[dict | None, dict]:
    """(rule, {rate: strain}) from the [strain] section."""
    if "rule" in s:
        if s["rule"] != "paper" or set(s) - {"rule", "scale", "phi_J"}:
            raise PlanError(
                f"plan section 'strain'{_line(text, 'rule')}: rule must be \"paper\" with optional scale, phi_J"
            )
        return {
            "rule": "paper",
            "scale": _num(s.get("scale", 1.0), "strain.scale", text),
            "phi_J": _num(s.get("phi_J", paper.STRAIN_RULE_PHI_J), "strain.phi_J", text),
        }, {}
    strains = {}
    for k, v in s.items():
        try:
            r = float(k)
        except ValueError:
            raise PlanError(
                f"plan key 'strain.{k}'{_line(text, k)}: keys are rates like \"1e-3\""
            ) from None
        if r not in rates:
            raise PlanError(f"plan key 'strain.{k}'{_line(text, k)}: no such rate in grid.rates")
        strains[r] = _num(v, f"strain.{k}", text)
    missing = [r for r in rates if r not in strains]
    if missing:
        raise PlanError(f"plan section 'strain' has no strain for rates {missing}")
    return None, strains


def _in_range(phis, rates, text) -> None:
    """The grid's values in the ranges Params allows (checked by Params, named by grid key)."""
    for key, field_, vals in (("grid.phi", "phi", phis), ("grid.rates", "rate", rates)):
        for x in vals:
            try:
                Params(**{field_: x})
            except ParameterError as e:
                raise PlanError(f"plan key {key!r}{_line(text, key[5:])}: {e}") from e


def _entries(runs, text) -> tuple[RunEntry, ...]:
    """The [[run]] entries: typed, named keys only, distinct state points."""
    if not isinstance(runs, list) or not all(isinstance(r, dict) for r in runs):
        raise PlanError(f"plan key 'run'{_line(text, 'run')}: expected [[run]] tables")
    out = []
    for k, r in enumerate(runs):
        where = f"run[{k}]"
        for key in r:
            if key not in _RUN:
                raise PlanError(f"plan key '{where}.{key}' is unknown: allowed {sorted(_RUN)}")
        for key in ("phi", "rate", "strain"):
            if key not in r:
                raise PlanError(f"plan key '{where}.{key}' is missing")
        v = {key: _value(val, _RUN[key], f"{where}.{key}", text) for key, val in r.items()}
        if "start" in v and not _NAME.match(v["start"]):
            raise PlanError(f"plan key '{where}.start': {v['start']!r} is not a run name")
        if v.get("part", 1) > 1 and "start" not in v:
            raise PlanError(f"plan key '{where}.start' is missing: part {v['part']} continues "
                            "the end state of the part before it, named by start")  # fmt: skip
        out.append(RunEntry(**v))
    if len({(e.phi, e.rate, e.seed, e.part) for e in out}) != len(out):
        raise PlanError("plan key 'run': the same (phi, rate, seed, part) appears twice")
    return tuple(out)


def from_dict(d: dict, text: str | None = None, base: Path | None = None) -> Plan:
    """Validate a parsed plan. ``text`` (the file) is used to point at lines in errors."""
    c, g, s = _sections(d, text)
    entries = _entries(d["run"], text) if "run" in d else ()
    seeds = _list(c.get("seeds", [1]), "campaign.seeds", text, int, "integers")
    grid = bool(g.get("phi") or g.get("rates")) or not entries
    rates = (
        tuple(sorted(_list(g["rates"], "grid.rates", text, what="rates"), reverse=True))
        if grid
        else ()
    )
    phis = _phis(g["phi"], text) if grid else ()
    _in_range(phis, rates, text)
    rule, strains = _strains(s, rates, text) if grid else (None, {})
    given = {k: _value(v, _CAMPAIGN[k], f"campaign.{k}", text) for k, v in c.items()}
    try:
        opts = RunOptions(**{k: v for k, v in given.items() if k in OPTION_KINDS})
    except ParameterError as e:
        raise PlanError(f"plan key 'campaign.{e.name}'{_line(text, e.name)}: {e}") from e
    size = len(seeds) * len(phis) * len(rates) + len(entries)
    if size > MAX_RUNS:  # before a single state point is built
        raise PlanError(
            f"plan of {size} runs ({len(seeds)} seeds x {len(phis)} phi x {len(rates)} rates + "
            f"{len(entries)} [[run]] entries): allowed at most {MAX_RUNS} runs per plan; split "
            "it into plans of one store each, or coarsen grid.phi and grid.rates"
        )
    plan = Plan(
        out=_out(c["out"], text, base),
        seeds=seeds,
        phis=phis,
        rates=rates,
        strains=strains,
        rule=rule,
        params={k: v for k, v in given.items() if k in PLAN_PARAMS},
        options=opts,
        runs=entries,
    )
    try:  # every state point must validate now, before anything runs
        for ch in plan.chains():
            for spec in ch:
                spec.params.check_summarizable()
    except ParameterError as e:
        key = {"phi": "grid.phi", "rate": "grid.rates"}.get(e.name, e.name)
        raise PlanError(
            f"plan gives an invalid state point ({key}): {e}{_line(text, key.split('.')[-1])}"
        ) from e
    _distinct_names(plan)
    return plan


def _distinct_names(plan: Plan) -> None:
    """Refuse two state points that would share a run name (model.Params.name: phi to six
    decimals, the rate to five digits) but differ: each would supersede the other's result."""
    seen: dict[str, Params] = {}
    for ch in plan.chains():
        for spec in ch:
            p = spec.params
            q = seen.setdefault(p.name, p)
            if q.as_dict() != p.as_dict():
                diff = [k for k, v in p.as_dict().items() if q.as_dict()[k] != v]
                what = ", ".join(f"{k} {q.as_dict()[k]!r} and {p.as_dict()[k]!r}" for k in diff)
                raise PlanError(
                    f"plan gives two state points the one run name {p.name} ({what}): a run "
                    "name tells phi apart to 1e-6 and the rate to five digits; space them "
                    "further apart"
                )


def from_record(record: dict) -> Plan:
    """The plan of a campaign.json record: this format (the dict form) or the flat one of
    bagnoldwf-campaign-1 (out, N, seeds, phis, rates, strains or rule, Params keys, pair, ...)."""
    d = record["plan"]
    if record.get("format") == RECORD_FORMAT:
        return from_dict(d)
    strain = (
        {k: d["rule"][k] for k in ("rule", "scale", "phi_J")}
        if d.get("rule")
        else dict(d["strains"])
    )
    skip = {"phis", "rates", "strains", "rule"}
    return from_dict(
        {
            "campaign": {k: v for k, v in d.items() if k not in skip},
            "grid": {"phi": d["phis"], "rates": d["rates"]},
            "strain": strain,
        }
    )


def record(plan: Plan, previous: dict | None = None) -> dict:
    """The campaign.json record of a plan; the plans of ``previous`` (the store's record before
    this sweep) are kept in its history when they differ, so the store knows every state point
    any sweep of it planned (the closed loop runs one plan per rate on the same store)."""
    history = []
    if previous is not None:
        history = [p.as_dict() for p in plans_of(previous)]
    now = _same_runs(plan.as_dict())
    history = [h for h in history if _same_runs(h) != now]
    return {"plan": plan.as_dict(), "format": RECORD_FORMAT, "history": history}


def _same_runs(d: dict) -> dict:
    """A plan's dict with its explicit runs in one canonical order: two plans that differ only
    in the order of their runs (loop.nearest_first) are the same plan to the record."""
    if "run" not in d:
        return d
    return {**d, "run": sorted(d["run"], key=lambda e: json.dumps(e, sort_keys=True))}


def plans_of(rec: dict) -> list[Plan]:
    """Every plan of a campaign.json record, oldest first, the current one last."""
    old = [from_dict(h) for h in rec.get("history", [])]
    return [*old, from_record(rec)]


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise PlanError(f"cannot write {v!r} to a plan file")


def to_toml(plan: Plan, header: str = "") -> str:
    """The plan as a TOML file that :func:`load` reads back to an equal Plan."""
    d = plan.as_dict()
    lines = [f"# {x}" for x in header.splitlines()]
    for sec in ("campaign", "grid", "strain"):
        if sec in d:
            lines += [f"[{sec}]"] + [
                f"{k if sec != 'strain' or k in ('rule', 'scale', 'phi_J') else repr(k)} = "
                f"{_toml_value(v)}"
                for k, v in d[sec].items()
                if v is not None
            ]
            lines.append("")
    for e in d.get("run", []):
        lines += ["[[run]]"] + [f"{k} = {_toml_value(v)}" for k, v in e.items()] + [""]
    return "\n".join(lines)


def load(path: str | Path) -> Plan:
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise PlanError(f"plan file {path} unreadable: {e}") from e
    try:
        d = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise PlanError(f"plan file {path} is not valid TOML: {e}") from e
    return from_dict(d, text)
