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

``end_states="chain-ends"`` keeps the end state only of each chain's last run (the smallest rate
of each run name with its rate left out: N, phi, Q, alpha, seed), the one a closed loop or a
smaller rate continues; the others, whose chain already went on, keep their series and summary
and say in ``final_dropped`` which run continued them. An end state is 3/4 of an N = 4096 run
file, so a campaign's store shrinks about fourfold; a plan that would start from a dropped end
state (a new branch at a larger rate) is refused by name (files.read_final), and the live store
still has it.

The copy is written into a hidden sibling folder (``.DIR.packing-PID``) and renamed to DIR only
when every run is in it: an interrupted pack leaves no DIR that looks like a whole store (the
sibling is removed on an error). DIR must not exist, or be an empty folder. Only finished run
files are copied: a run still being written into a live store (its temporary file) is not, and
the next pack takes it.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
import shutil
import stat
from pathlib import Path

import numpy as np

from .. import samples
from ..errors import RunFailed
from . import files
from .campaign import Campaign

MAX_ERR_CHANGE = 0.05  #: thinning may change a run's error bars by less than this (relative)
END_STATES = ("all", "chain-ends")  #: what pack keeps of the end states (module doc)
_RATE = re.compile(r"_rate[^_]+")


def chain_ends(files_: list[Path]) -> dict[str, str | None]:
    """For each run file's name, None when it is the last (smallest-rate) run of its chain,
    else the name of that last run (the runs of a chain share their name but for its rate)."""
    chains: dict[str, list[tuple[float, str]]] = {}
    for f in files_:
        chains.setdefault(_RATE.sub("", f.stem), []).append((files.read_params(f).rate, f.stem))
    out = {}
    for runs in chains.values():
        last = min(runs)[1]
        out.update({name: (None if name == last else last) for _, name in runs})
    return out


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


def pack(src, dst, thin: float | None = None, stream=None, end_states: str = "all") -> list[dict]:
    """Copy the store ``src`` to ``dst`` (see the module docstring); one record per run."""
    a = Campaign(src)
    if not a.is_store():
        raise files.StoreError(f"{src} is not a campaign store (no campaign.json, no runs/)")
    if thin is not None and not (0 < thin <= 10):
        raise ValueError(f"thin={thin!r} out of range: allowed 0 < f <= 10 (fraction of tau)")
    if end_states not in END_STATES:
        raise ValueError(f"end_states={end_states!r}: allowed {', '.join(END_STATES)}")
    dst = Path(dst)
    if dst.resolve() == Path(src).resolve():
        raise ValueError(f"pack {src} into itself: give another folder")
    try:
        mode = os.stat(dst).st_mode
    except FileNotFoundError:
        mode = None
    if mode is not None and not stat.S_ISDIR(mode):
        raise FileExistsError(
            f"pack destination {dst} is {files.file_kind(mode)}, not a folder: pack writes a new "
            "store; name a folder that does not exist"
        )
    if mode is not None and any(dst.iterdir()):
        raise FileExistsError(
            f"pack destination {dst} exists and is not an empty folder: pack writes a new "
            "store; remove it or name another folder"
        )
    files.verify_all(a.run_files(), f"pack {src}")  # every damaged run named, nothing written
    dst.parent.mkdir(parents=True, exist_ok=True)
    for old in dst.parent.glob(f".{dst.name}.packing-*"):  # left by a killed pack
        pid = old.name.rsplit("-", 1)[-1]
        if pid.isdigit() and (int(pid) == os.getpid() or not _alive(int(pid))):
            shutil.rmtree(old, ignore_errors=True)
    tmp = dst.parent / f".{dst.name}.packing-{os.getpid()}"
    try:
        out = _copy(a, Campaign(tmp), thin, end_states)
        if dst.exists():
            dst.rmdir()
        os.replace(tmp, dst)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def _copy(a: Campaign, b: Campaign, thin: float | None, end_states: str) -> list[dict]:
    """pack's copy of the store ``a`` into the new folder of ``b``."""
    b.prepare()
    a.copy_records(b)
    out = []
    runs = a.run_files()
    later = chain_ends(runs) if end_states == "chain-ends" else dict.fromkeys(f.stem for f in runs)
    for f in runs:
        attrs = files.read_attrs(f)
        before = int(attrs.get("thinned_every", 1))
        if thin is None:
            series, summ, every = files.read_series(f), files.read_summary(f), 1
        else:
            series, summ, every = thin_run(f, thin, before)
        meta = {k: v for k, v in attrs.items() if not k.startswith(("param_", "summary_"))}
        meta = {k: v for k, v in meta.items() if k != "format"} | {"thinned_every": every * before}
        final = None
        if "final_dropped" not in meta:  # a packed store's dropped end state stays dropped
            if later[f.stem] is None:
                final = files.read_final(f)
            else:
                meta["final_dropped"] = (f"pack --end-states chain-ends kept only the end state of "
                                         f"its chain's last run, {later[f.stem]}")  # fmt: skip
        dest = files.write_run(b.run_file(f.stem), files.read_params(f), series, final,
                               files.read_deck(f), summ, meta, compress=True)  # fmt: skip
        out.append({"name": f.stem, "every": every, "bytes": dest.stat().st_size,
                    "bytes_before": f.stat().st_size})  # fmt: skip
    return out
