"""Campaign plans: a TOML file (or the same options on the command line) -> a validated Plan.

A plan is data, never code: every value is typed and range-checked here, unknown keys are refused,
and each error names the key and, for a file, its line.

    [campaign]
    out = "campaign"            # the store folder
    N = 128
    seeds = [1]                 # one independent rate chain per (phi, seed)
    dt = 0.1
    Q = 1.0
    sample_strain = 1e-3
    discard = 0.2
    checkpoint_strain = 1.0     # strain between checkpoints of a run

    [grid]
    phi = [0.83, 0.84]          # or { start = 0.83, stop = 0.85, num = 5 }
    rates = [1e-2, 1e-3]        # run in descending order: each from the end of the larger

    [strain]                    # total strain per rate: a table ...
    "1e-2" = 2.0
    "1e-3" = 1.0
    # ... or a rule: rule = "paper", scale = 1.0, phi_J = 0.8434
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import tomllib

from .model import MIN_SAMPLES_KEPT, ParameterError, Params


class PlanError(ValueError):
    """A plan that cannot run: the message names the key (and the line of the file)."""


_CAMPAIGN = {
    "out": str,
    "N": int,
    "seeds": list,
    "dt": float,
    "Q": float,
    "sample_strain": float,
    "discard": float,
    "checkpoint_strain": float,
    "skin": float,
    "pair": str,
}
_GRID = {"phi": (list, dict), "rates": list}
_SECTIONS = {"campaign", "grid", "strain"}
_PAIRS = ("auto", "harmonic", "plugin")


@dataclass(frozen=True)
class RunSpec:
    """One state point of a chain: its parameters and the run it starts from (None: random)."""

    params: Params
    after: str | None


@dataclass(frozen=True)
class Plan:
    out: str
    N: int
    seeds: tuple[int, ...]
    phis: tuple[float, ...]
    rates: tuple[float, ...]  # descending
    strains: dict = field(hash=False)  # rate -> strain, or the rule below
    rule: dict | None = field(default=None, hash=False)
    dt: float = 0.1
    Q: float = 1.0
    sample_strain: float = 1e-3
    discard: float = 0.2
    checkpoint_strain: float = 1.0
    skin: float = 0.3
    pair: str = "auto"

    def strain_for(self, phi: float, rate: float) -> float:
        if self.rule is None:
            return self.strains[rate]
        return paper_strain(phi, rate, self.rule.get("phi_J", 0.8434), self.rule.get("scale", 1.0))

    def chains(self) -> list[list[RunSpec]]:
        """Independent chains, one per (phi, seed); within a chain rates descend."""
        out = []
        for seed in self.seeds:
            for phi in self.phis:
                chain, prev = [], None
                for rate in self.rates:
                    strain = self.strain_for(phi, rate)
                    p = Params(
                        N=self.N,
                        phi=phi,
                        rate=rate,
                        strain=strain,
                        dt=self.dt,
                        Q=self.Q,
                        seed=seed,
                        sample_strain=min(
                            self.sample_strain, strain * (1 - self.discard) / MIN_SAMPLES_KEPT
                        ),
                        discard=self.discard,
                        skin=self.skin,
                    )
                    chain.append(RunSpec(p, prev))
                    prev = p.name
                out.append(chain)
        return out

    def as_dict(self) -> dict:
        return {
            "out": self.out,
            "N": self.N,
            "seeds": list(self.seeds),
            "phis": list(self.phis),
            "rates": list(self.rates),
            "strains": {repr(k): v for k, v in self.strains.items()},
            "rule": self.rule,
            "dt": self.dt,
            "Q": self.Q,
            "sample_strain": self.sample_strain,
            "discard": self.discard,
            "checkpoint_strain": self.checkpoint_strain,
            "skin": self.skin,
            "pair": self.pair,
        }


def paper_strain(phi: float, rate: float, phi_J: float = 0.8434, scale: float = 1.0) -> float:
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


def from_dict(d: dict, text: str | None = None, base: Path | None = None) -> Plan:
    """Validate a parsed plan. ``text`` (the file) is used to point at lines in errors."""
    if not isinstance(d, dict):
        raise PlanError("plan must be a table of sections [campaign], [grid], [strain]")
    for sec in d:
        if sec not in _SECTIONS:
            raise PlanError(
                f"plan has unknown section or key {sec!r}{_line(text, sec)}: allowed {sorted(_SECTIONS)}"
            )
    for sec in ("campaign", "grid", "strain"):
        if sec not in d:
            raise PlanError(f"plan is missing the section [{sec}]")
        if not isinstance(d[sec], dict):
            raise PlanError(f"plan section {sec!r}{_line(text, sec)} must be a table")
    c, g, s = d["campaign"], d["grid"], d["strain"]
    for k in c:
        if k not in _CAMPAIGN:
            raise PlanError(
                f"plan key 'campaign.{k}'{_line(text, k)} is unknown: allowed {sorted(_CAMPAIGN)}"
            )
    for k in g:
        if k not in _GRID:
            raise PlanError(
                f"plan key 'grid.{k}'{_line(text, k)} is unknown: allowed {sorted(_GRID)}"
            )
    for k in ("out", "N"):
        if k not in c:
            raise PlanError(f"plan key 'campaign.{k}' is missing")
    for k in ("phi", "rates"):
        if k not in g:
            raise PlanError(f"plan key 'grid.{k}' is missing")
    out = c["out"]
    if not isinstance(out, str) or not out or "\n" in out or "\x00" in out:
        raise PlanError(
            f"plan key 'campaign.out'{_line(text, 'out')}: expected a folder name, got {out!r}"
        )
    if not re.match(r"^[A-Za-z0-9_./+-]+$", out):
        raise PlanError(
            f"plan key 'campaign.out'{_line(text, 'out')}: {out!r} has characters a deck "
            "path cannot take (allowed letters, digits and _ . / + -)"
        )
    if base is not None and not Path(out).is_absolute():
        out = str(base / out)
    N = _num(c["N"], "campaign.N", text, int)
    seeds = c.get("seeds", [1])
    if not isinstance(seeds, list) or not seeds:
        raise PlanError(
            f"plan key 'campaign.seeds'{_line(text, 'seeds')}: expected a non-empty list of integers"
        )
    seeds = tuple(_num(x, "campaign.seeds", text, int) for x in seeds)
    if len(set(seeds)) != len(seeds):
        raise PlanError(
            f"plan key 'campaign.seeds'{_line(text, 'seeds')}: duplicated seeds {list(seeds)}"
        )
    phi = g["phi"]
    if isinstance(phi, dict):
        extra = set(phi) - {"start", "stop", "num"}
        if extra or len(phi) != 3:
            raise PlanError(
                f"plan key 'grid.phi'{_line(text, 'phi')}: a range needs exactly start, stop, num"
            )
        a, b = _num(phi["start"], "grid.phi.start", text), _num(phi["stop"], "grid.phi.stop", text)
        n = _num(phi["num"], "grid.phi.num", text, int)
        if not 1 <= n <= 10000:
            raise PlanError(
                f"plan key 'grid.phi.num'{_line(text, 'num')}: allowed 1..10000, got {n}"
            )
        phis = tuple(a + (b - a) * k / (n - 1) if n > 1 else a for k in range(n))
    elif isinstance(phi, list) and phi:
        phis = tuple(_num(x, "grid.phi", text) for x in phi)
    else:
        raise PlanError(
            f"plan key 'grid.phi'{_line(text, 'phi')}: expected a non-empty list or a range table"
        )
    rates = g["rates"]
    if not isinstance(rates, list) or not rates:
        raise PlanError(
            f"plan key 'grid.rates'{_line(text, 'rates')}: expected a non-empty list of rates"
        )
    rates = tuple(_num(x, "grid.rates", text) for x in rates)
    for name, vals, lo, hi in (("grid.phi", phis, 0.0, 1.0), ("grid.rates", rates, 0.0, 1.0)):
        for x in vals:
            if not lo < x <= hi or (name == "grid.phi" and x >= 1.0):
                sym = "phi" if name == "grid.phi" else "rate"
                rng = "0 < phi < 1" if sym == "phi" else "0 < rate <= 1"
                raise PlanError(
                    f"plan key {name!r}{_line(text, name.split('.')[-1])}: {sym}={x!r} out of range: allowed {rng}"
                )
    for name, vals in (("grid.phi", phis), ("grid.rates", rates)):
        if len(set(vals)) != len(vals):
            raise PlanError(
                f"plan key {name!r}{_line(text, name.split('.')[-1])}: duplicated state points {list(vals)}"
            )
    rates = tuple(sorted(rates, reverse=True))
    rule, strains = None, {}
    if "rule" in s:
        extra = set(s) - {"rule", "scale", "phi_J"}
        if s["rule"] != "paper" or extra:
            raise PlanError(
                f"plan section 'strain'{_line(text, 'rule')}: rule must be \"paper\" with optional scale, phi_J"
            )
        rule = {
            "rule": "paper",
            "scale": _num(s.get("scale", 1.0), "strain.scale", text),
            "phi_J": _num(s.get("phi_J", 0.8434), "strain.phi_J", text),
        }
    else:
        for k, v in s.items():
            try:
                r = float(k)
            except ValueError:
                raise PlanError(
                    f"plan key 'strain.{k}'{_line(text, k)}: keys are rates like \"1e-3\""
                ) from None
            strains[r] = _num(v, f"strain.{k}", text)
        extra = [k for k, r in zip(s, strains, strict=True) if r not in rates]
        if extra:
            raise PlanError(
                f"plan key 'strain.{extra[0]}'{_line(text, extra[0])}: no such rate in grid.rates"
            )
        missing = [r for r in rates if r not in strains]
        if missing:
            raise PlanError(f"plan section 'strain' has no strain for rates {missing}")
    kw = {}
    for k in ("dt", "Q", "sample_strain", "discard", "checkpoint_strain", "skin"):
        if k in c:
            kw[k] = _num(c[k], f"campaign.{k}", text)
    if "pair" in c and c["pair"] not in _PAIRS:
        raise PlanError(
            f"plan key 'campaign.pair'{_line(text, 'pair')}: allowed {list(_PAIRS)}, got {c['pair']!r}"
        )
    if kw.get("checkpoint_strain", 1.0) <= 0:
        raise PlanError(
            f"plan key 'campaign.checkpoint_strain'{_line(text, 'checkpoint_strain')}: allowed > 0"
        )
    plan = Plan(
        out=out,
        N=N,
        seeds=seeds,
        phis=phis,
        rates=rates,
        strains=strains,
        rule=rule,
        pair=c.get("pair", "auto"),
        **kw,
    )
    try:  # every state point must validate now, before anything runs
        for ch in plan.chains():
            for spec in ch:
                spec.params.check_summarizable()
    except ParameterError as e:
        raise PlanError(f"plan gives an invalid state point: {e}{_line(text, e.name)}") from e
    return plan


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
