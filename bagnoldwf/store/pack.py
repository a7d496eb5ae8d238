"""A store that travels: ``bagnoldwf pack STORE DIR`` copies a campaign without its work folders.

The copy holds the plan record, the closed loop's steps and every finished run file, its series
and end state gzip-compressed (lossless: files.write_run's ``compress``). With
``thin`` (a fraction f of the autocorrelation time), each run's series keeps one sample every
k = floor(f tau / sample_strain) samples, tau = min(tau_p, tau_sigma) in strain: samples closer
than tau carry little independent information. The summary is computed again from the kept
samples (samples.summarize, with the coarser interval), and k is halved until p_err and
sigma_err each change by less than MAX_ERR_CHANGE; the run file records ``thinned_every`` = k.
The parameters stay those the run was made with, so a sweep of the same plan on the packed store
sees every run as done and continues its chains from their end states.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from .. import samples
from ..errors import RunFailed
from . import files
from .campaign import Campaign

MAX_ERR_CHANGE = 0.05  #: thinning may change a run's error bars by less than this (relative)


def thinned(series: dict, params, interval: float, every: int) -> tuple[dict, dict]:
    """(series, summary) keeping one sample in ``every`` of a series sampled every ``interval``."""
    cut = {k: np.asarray(v)[::every] for k, v in series.items()}
    p = dataclasses.replace(params, sample_strain=interval * every)
    return cut, samples.summarize(cut, p)


def thin_run(src: Path, thin: float, before: int = 1) -> tuple[dict, dict, int]:
    """The thinned (series, summary, k) of one run file, within MAX_ERR_CHANGE of its errors;
    ``before``: the thinning its series already had."""
    params, series = files.read_params(src), files.read_series(src)
    summ = files.read_summary(src)
    interval = params.sample_strain * before
    tau = min(float(summ["tau_p"]), float(summ["tau_sigma"]))
    every = max(1, math.floor(thin * tau / interval)) if tau > 0 else 1
    while every > 1:
        try:
            cut, new = thinned(series, params, interval, every)
        except RunFailed:  # too few samples left
            every //= 2
            continue
        change = max(abs(new[f"{o}_err"] / summ[f"{o}_err"] - 1) for o in ("p", "sigma"))
        if change < MAX_ERR_CHANGE:
            return cut, new, every
        every //= 2
    return series, summ, 1


def pack(src, dst, thin: float | None = None, stream=None) -> list[dict]:
    """Copy the store ``src`` to ``dst`` (see the module docstring); one record per run."""
    a, b = Campaign(src), Campaign(dst)
    if not a.is_store():
        raise files.StoreError(f"{src} is not a campaign store (no campaign.json, no runs/)")
    if thin is not None and not (0 < thin <= 10):
        raise ValueError(f"thin={thin!r} out of range: allowed 0 < f <= 10 (fraction of tau)")
    if Path(dst).resolve() == Path(src).resolve():
        raise ValueError(f"pack {src} into itself: give another folder")
    b.prepare()
    a.copy_records(b)
    out = []
    for f in a.run_files():
        attrs = files.read_attrs(f)
        before = int(attrs.get("thinned_every", 1))
        if thin is None:
            series, summ, every = files.read_series(f), files.read_summary(f), 1
        else:
            series, summ, every = thin_run(f, thin, before)
        meta = {k: v for k, v in attrs.items() if not k.startswith(("param_", "summary_"))}
        meta = {k: v for k, v in meta.items() if k != "format"} | {"thinned_every": every * before}
        dest = files.write_run(b.run_file(f.stem), files.read_params(f), series,
                               files.read_final(f), files.read_deck(f), summ, meta,
                               compress=True)  # fmt: skip
        out.append({"name": f.stem, "every": every, "bytes": dest.stat().st_size,
                    "bytes_before": f.stat().st_size})  # fmt: skip
    return out
