"""The sample file of a run (pure): its columns, its one parser, the steady-state reductions.

Every column a deck can sample is declared once in :data:`COLUMNS`: its name, the LAMMPS
immediate expression the deck prints, its unit, and the optional output that adds it (None: always
there). The deck renders its ``fix print`` from this registry, the store writes and checks
``/series`` against it, and every reader finds a column by name through :func:`parse` (or, for
the growing file of a running run, :func:`last_strain`); no other module knows a column's position.

The reductions are those of Eq. (9): p = (p_xx + p_yy)/2 and sigma = -p_xy of the elastic pressure
tensor (Eq. 8), their steady-state averages after the discarded fraction, mu = sigma/p and the
Bagnold coefficients B_p = p/rate^2, B_sigma = sigma/rate^2, errors from stats.py.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import stats
from .errors import RunFailed
from .model import Params

_PRESSURE = "k_e/d_s^2"  #: a 2D pressure: energy per area (units k_e = d_s = 1)


@dataclass(frozen=True)
class Column:
    """One sample column: name, the LAMMPS expression printed, unit, the output that adds it."""

    name: str
    expr: str
    unit: str
    output: str | None = None


def _tensor(part: str, source: str, output: str | None) -> tuple[Column, ...]:
    """The xx, yy, xy components of a pressure tensor part; ``source`` names the LAMMPS quantity
    by component {c} or by its index {i} in a pressure compute (1, 2, 4)."""
    return tuple(
        Column(f"p{c}_{part}", f"$({source.format(c=c, i=i)}:%.17g)", _PRESSURE, output)
        for c, i in (("xx", 1), ("yy", 2), ("xy", 4))
    )


COLUMNS: tuple[Column, ...] = (
    Column("step", "$(step)", "steps"),
    Column("strain", "$(v_strain:%.17g)", "1 (accumulated shear strain)"),
    *_tensor("el", "c_pel[{i}]", None),
    Column("U_el", "$(c_uel:%.17g)", "k_e (elastic energy, Eq. 1, total)"),
    # the lab frame's: a disk past the sheared y boundary counts with the velocity of the image
    # it is stored as until the next list build wraps it (Lees-Edwards shift), so KE depends on
    # the build steps at the 1e-3 level; the kinetic pressure (output "kinetic") does not
    Column("KE", "$(ke:%.17g)", "k_e (kinetic energy, lab frame, total)"),
    Column("xy", "$(xy:%.17g)", "d_s (box tilt after the step)"),
    Column("ncontact", "$(v_ncontact)", "contacts", "contacts"),
    *_tensor("dis", "v_p{c}_dis", "dissipative"),
    *_tensor("kin", "c_pkin[{i}]", "kinetic"),
    # the pressure ensemble's box (effects.sample_tags): phi(t) of the current box, Eq. (7)
    Column("phi", "$(v_phi:%.17g)", "1 (packing fraction of the box, Eq. 7)", "ensemble=pressure"),
)
BY_NAME = {c.name: c for c in COLUMNS}
REQUIRED = tuple(c.name for c in COLUMNS if c.output is None)  #: in every sample file
KNOWN = tuple(c.name for c in COLUMNS)  #: every column a sample file may have, in file order
#: the columns that must be finite in every sample: a blow-up shows there first
WATCHED = ("pxx_el", "pyy_el", "pxy_el", "U_el", "KE")


def columns(outputs) -> tuple[Column, ...]:
    """The columns of a scene with these optional outputs, in the order the deck prints them."""
    return tuple(c for c in COLUMNS if c.output is None or c.output in set(outputs))


def names(text: str) -> list[str]:
    """Column names from the title line of a sample file (checked against the registry)."""
    for ln in text.splitlines():
        if ln.startswith("# step "):
            found = ln[2:].split()
            unknown = [n for n in found if n not in BY_NAME]
            missing = [n for n in REQUIRED if n not in found]
            if unknown or missing:
                raise RunFailed(
                    "samples", None, f"sample file columns unknown {unknown} / missing {missing}"
                )
            return found
    raise RunFailed(
        "samples", None, "sample file has no title line (empty: the run wrote nothing?)"
    )


def parse(text: str) -> dict[str, np.ndarray]:
    """The deck's sample file -> columns named by its title line; refuses malformed rows.

    One row per sample_every running steps. The setup row of step 0 is dropped (its forces use the
    current tilt, those of every running step the tilt of the step before: fix deform moves it at
    the end of the step); a step printed twice (the setup of a new ``run`` after a flip, or a
    resumed run's setup at its checkpoint) keeps its first row, the running step's.
    """
    cols = names(text)
    rows = [ln.split() for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
    ncol = len(cols)
    bad = [i for i, r in enumerate(rows) if len(r) != ncol]
    if bad and bad != [len(rows) - 1]:
        raise RunFailed("samples", None, f"sample file has malformed rows {bad[:5]}")
    if bad:  # a last line cut by a kill
        rows = rows[:-1]
    a = np.array(rows, dtype=float).reshape(-1, ncol)
    a = a[a[:, 0] > 0]
    _, first = np.unique(a[:, 0], return_index=True)
    a = a[np.sort(first)]
    return {c: a[:, k] for k, c in enumerate(cols)}


def _complete_rows(text: str) -> list[list[str]]:
    """The data rows of (a piece of) a sample file that were written out whole."""
    return [
        ln.split()
        for ln in text.splitlines(keepends=True)
        if ln.endswith("\n") and not ln.startswith("#") and len(ln.split()) >= len(REQUIRED)
    ]


def last_strain(path) -> float | None:
    """The strain of the last complete row of a growing sample file (None: none yet)."""
    try:
        with open(path, "rb") as f:
            f.seek(max(0, f.seek(0, 2) - 4096))
            rows = _complete_rows(f.read().decode(errors="replace"))
        return float(rows[-1][REQUIRED.index("strain")]) if rows else None
    except (OSError, ValueError):
        return None


def through_step(text: str, step: int) -> str:
    """A sample file cut after the rows of ``step`` (a resumed run appends the rest)."""
    keep = [
        ln
        for ln in text.splitlines(keepends=True)
        if ln.startswith("#")
        or (
            ln.endswith("\n")
            and len(ln.split()) >= len(REQUIRED)
            and float(ln.split()[REQUIRED.index("step")]) <= step
        )
    ]
    return "".join(keep)


def pressure(series: dict[str, np.ndarray], part: str = "el") -> np.ndarray:
    """p = (p_xx + p_yy)/2 of one part of the pressure tensor (Eq. 9), per sample (k_e/d_s^2)."""
    return 0.5 * (np.asarray(series[f"pxx_{part}"]) + np.asarray(series[f"pyy_{part}"]))


def shear_stress(series: dict[str, np.ndarray], part: str = "el") -> np.ndarray:
    """sigma = -p_xy of one part of the pressure tensor (Eq. 9), per sample (k_e/d_s^2)."""
    return -np.asarray(series[f"pxy_{part}"])


def check_finite(series: dict[str, np.ndarray]) -> None:
    """RunFailed("non-finite") at the first sample where a watched column is not finite."""
    for c in WATCHED:
        bad = ~np.isfinite(series[c])
        if bad.any():
            k = int(np.argmax(bad))
            raise RunFailed(
                "non-finite",
                int(series["step"][k]),
                f"{c} is {series[c][k]} at strain {series['strain'][k]:.6g}",
            )


def check_complete(series: dict[str, np.ndarray], p: Params, strain0: float) -> None:
    """All samples there: a full disk or a file-size limit truncates the sample file silently."""
    want = strain0 + p.nsteps * p.rate * p.dt
    have = series["strain"][-1] if len(series["strain"]) else strain0
    if want - have > 1.5 * p.sample_every * p.rate * p.dt:
        raise RunFailed(
            "samples-incomplete",
            None,
            f"samples end at strain {have:.6g}, the run at "
            f"{want:.6g}: the sample file was cut short (disk full or a file-size limit?)",
        )


#: the summary keys that make the analysis table (campaign/table.py): MODEL.md's columns first
TABLE_COLUMNS = """
phi rate p p_err sigma sigma_err N strain mu mu_err
n_samples tau_p tau_sigma seed B_p B_p_err z z_err errors_converged
""".split()
#: the constant-pressure ensemble's columns (_ensemble), in a table only when a run has them:
#: phi is then the measured mean, phi_err its error (analysis.pressure_route reads them)
PRESSURE_COLUMNS = ["phi_err", "phi_start", "pressure_target", "p_yy", "p_yy_err"]


def steady(series: dict[str, np.ndarray], discard: float) -> np.ndarray:
    """The mask of the samples after the discarded fraction of the strain window."""
    strain = series["strain"]
    return strain >= strain[0] + discard * (strain[-1] - strain[0])


def summarize(series: dict[str, np.ndarray], p: Params) -> dict:
    """Steady-state p, sigma, mu and Bagnold coefficients (Eq. 9) after the discarded fraction.

    Elastic parts only; errors from the integrated autocorrelation time (stats.estimate), mu by
    the delta method; tau_p, tau_sigma in strain; z = 2 ncontact / N when contacts are sampled.
    """
    keep = steady(series, p.discard)
    pr, sg = pressure(series)[keep], shear_stress(series)[keep]
    if len(pr) < stats.MIN_SAMPLES:
        raise RunFailed(
            "samples",
            None,
            f"only {len(pr)} samples after the discarded {p.discard:.0%}; "
            f"need >= {stats.MIN_SAMPLES}: lower sample_strain or raise strain",
        )
    ep, es, em = stats.estimate(pr), stats.estimate(sg), stats.ratio(sg, pr)
    ez = stats.estimate(2.0 * series["ncontact"][keep] / p.N) if "ncontact" in series else None
    r2 = p.rate**2
    return {
        **{k: getattr(p, k) for k in ("N", "phi", "rate", "strain", "Q", "seed")},
        **_pair("p", ep),
        **_pair("sigma", es),
        **_pair("mu", em),
        "B_p": ep.mean / r2,
        "B_p_err": ep.err / r2,
        "B_sigma": es.mean / r2,
        "B_sigma_err": es.err / r2,
        "z": ez.mean if ez else float("nan"),
        "z_err": ez.err if ez else float("nan"),
        **_parts(series, keep),
        **_ensemble(series, keep, p),
        "tau_p": ep.tau * p.sample_strain,
        "tau_sigma": es.tau * p.sample_strain,
        "n_samples": ep.n,
        "errors_converged": bool(ep.converged and es.converged),
        "strain_start": float(series["strain"][0]),
        "strain_end": float(series["strain"][-1]),
    }


def combine_parts(parts: list[tuple[dict, Params]]) -> dict:
    """The summary of one state point's run continued in parts (model.Params.part), from each
    part's summary and Params, parts in order: one row of the analysis table.

    Each part's kept strain w_i = strain_i (1 - discard_i) weighs its means: X = sum w_i X_i / W
    for every X with an X_err. The parts are one trajectory, so they share one autocorrelation
    time, estimated best from all of them: tau = sum w_i tau_i / W (in strain). Each part's error
    of p and sigma is rescaled to it (err_i^2 is proportional to tau_i: a short part's tau, and so
    its error, is the less certain), mu's by the larger of the two ratios, and the parts count as
    independent (they are correlated only over a few tau across each boundary):
    err^2 = sum (w_i err_i)^2 tau / tau_i / W^2. The whole's errors count as converged when its
    kept strain spans stats.TAU_RESOLVED tau of p and of sigma. ``strain`` and ``n_samples`` are
    the sums, ``strain_end`` the last part's, ``parts`` the number of parts; the rest is part 1's."""
    if [p.part for _, p in parts] != list(range(1, len(parts) + 1)):
        raise ValueError(f"parts {[p.part for _, p in parts]} of {parts[0][1].name}: "
                         "expected 1, 2, ... without a gap")  # fmt: skip
    if len(parts) == 1:
        return parts[0][0]
    w = np.array([p.strain * (1.0 - p.discard) for _, p in parts])
    W = float(w.sum())
    summ = [s for s, _ in parts]
    tau = {k: float(np.dot(w, [s[k] for s in summ]) / W) for k in ("tau_p", "tau_sigma")}
    ratio = {
        "p": np.array([tau["tau_p"] / s["tau_p"] for s in summ]),
        "sigma": np.array([tau["tau_sigma"] / s["tau_sigma"] for s in summ]),
    }
    ratio["mu"] = np.maximum(ratio["p"], ratio["sigma"])
    out = dict(summ[0])
    for k in summ[0]:
        if f"{k}_err" not in summ[0]:
            continue
        x = np.array([s[k] for s in summ], float)
        e = np.array([s[f"{k}_err"] for s in summ], float)
        r = ratio.get(k, np.ones(len(summ)))
        out[k] = float(np.dot(w, x) / W)
        out[f"{k}_err"] = float(np.sqrt(np.sum((w * e) ** 2 * r)) / W)
    r2 = parts[0][1].rate ** 2
    for b, k in (("B_p", "p"), ("B_sigma", "sigma")):
        out[b], out[f"{b}_err"] = out[k] / r2, out[f"{k}_err"] / r2
    out.update(tau)
    out["strain"] = float(sum(p.strain for _, p in parts))
    out["n_samples"] = int(sum(s["n_samples"] for s in summ))
    out["strain_end"] = summ[-1]["strain_end"]  # accumulated strain: the last part's end
    out["errors_converged"] = bool(W >= stats.TAU_RESOLVED * max(tau.values()))
    out["parts"] = len(parts)
    return out


def _pair(name: str, e: stats.Estimate) -> dict:
    return {name: e.mean, f"{name}_err": e.err}


def _parts(series: dict[str, np.ndarray], keep: np.ndarray) -> dict:
    """Steady-state p and sigma of the dissipative and kinetic parts, when the scene samples them
    (labelled; never mixed into p and sigma, which are the elastic parts)."""
    out = {}
    for part in ("dis", "kin"):
        if f"pxx_{part}" in series:
            out.update(_pair(f"p_{part}", stats.estimate(pressure(series, part)[keep])))
            out.update(_pair(f"sigma_{part}", stats.estimate(shear_stress(series, part)[keep])))
    return out


def _ensemble(series: dict[str, np.ndarray], keep: np.ndarray, p: Params) -> dict:
    """The pressure ensemble: phi is measured, its steady-state mean and error replace the start
    box's phi; p_yy (the controlled elastic normal pressure) beside its target."""
    if "phi" not in series:
        return {}
    ephi = stats.estimate(np.asarray(series["phi"])[keep])
    eyy = stats.estimate(np.asarray(series["pyy_el"])[keep])
    return {
        "phi": ephi.mean,
        "phi_err": ephi.err,
        "phi_start": p.phi,
        "pressure_target": p.pressure,
        **_pair("p_yy", eyy),
    }
