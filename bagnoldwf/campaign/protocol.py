"""The paper's protocol over a campaign store: one state point, a rate chain, the campaign's status.

A run is done when its .h5 reads whole (its checksums match); damaged when they do not (run
again with ``retry_failed``, its file set aside in damaged/); running when its lock is held
(its flock, by a live process); interrupted when its work folder exists without one (the next
sweep resumes it from its newest checkpoint); failed; or pending (store.Campaign.status).
Within a chain each smaller rate starts from the end state of the next larger one.
:func:`claim` is the one "done or locked" rule, for the sweep's workers (:func:`run_one`),
``bagnoldwf run --out`` and ``bagnoldwf.run(out=)`` (:func:`run_point`).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from .. import resources, store
from ..engine import runner
from ..errors import RunFailed
from ..model import Params
from ..options import RunOptions
from . import plan as plan_

#: Params fields that change how a run is computed but not its trajectory's physics: a finished
#: run that differs from the plan only in these is done as planned (the neighbour skin decides when
#: lists are rebuilt, never which forces act)
EXECUTION_ONLY = ("skin",)


def as_planned(stored: Params, planned: Params) -> bool:
    """Whether a finished run's parameters are the plan's, up to EXECUTION_ONLY fields."""
    a, b = stored.as_dict(), planned.as_dict()
    return all(a[k] == b[k] for k in a if k not in EXECUTION_ONLY)


def claim(
    camp: store.Campaign,
    p: Params,
    *,
    changed: str = "supersede",
    force: bool = False,
    ready: bool = True,
) -> str:
    """The one "done or locked" rule: "done" (finished as planned: nothing to run), "locked"
    (another process runs it), "blocked" (not ``ready``: its start is missing) or "claimed"
    (its lock is now ours: run it, then release it).

    A finished run with other parameters is superseded (kept in superseded/) when ``changed`` is
    "supersede" (a plan changed the state point), refused with a ValueError when "refuse" (the
    file name does not hold every parameter); ``force`` supersedes a finished run in any case.
    """
    st = camp.status(p.name)
    if st["state"] == "damaged":  # the caller decided to run it again (--retry-failed, --force)
        if changed == "refuse" and not force:
            raise store.DamagedError(f"{st['reason']}: use --force to run it again")
        camp.set_aside_damaged(p.name)
    if st["state"] == "done":
        if as_planned(store.read_params(camp.run_file(p.name)), p) and not force:
            return "done"
        if changed == "refuse" and not force:
            raise ValueError(
                f"{camp.run_file(p.name)} exists with other parameters (the file name does not "
                "hold strain, dt or sampling): use --force to replace it"
            )
        camp.supersede(p.name)
    if st["state"] == "running":
        return "locked"
    if not ready:
        return "blocked"
    return "claimed" if camp.take_lock(p.name) else "locked"


def run_one(
    spec_params: dict,
    after: str | None,
    out: str,
    options: dict,
    retry_failed: bool = False,
) -> dict:
    """Run (or resume) one state point into the store; returns its status record. Worker side."""
    camp = store.Campaign(out)
    p = Params.from_dict(spec_params)
    st = camp.status(p.name)
    if st["state"] in ("failed", "damaged") and not retry_failed:
        return {"name": p.name, **st, "skipped": True}
    got = claim(camp, p, ready=after is None or camp.status(after)["state"] == "done")
    if got == "done":
        return {"name": p.name, **st, "skipped": True}
    if got == "locked":
        return {"name": p.name, "state": "running", "skipped": True,
                "reason": "running in another sweep"}  # fmt: skip
    if got == "blocked":
        return {"name": p.name, "state": "blocked", "reason": f"previous rate {after} not done"}
    try:
        start = None if after is None else store.read_final(camp.run_file(after))
        if start is not None:
            runner.check_start(p, start)
    except (store.StoreError, ValueError) as e:  # a damaged or foreign end state: never a start
        camp.release_lock(p.name)
        return {"name": p.name, "state": "blocked", "reason": f"start refused: {e}"}
    except BaseException:
        camp.release_lock(p.name)  # a start that cannot be read: the lock is not kept
        raise
    try:
        res = run_in(camp, p, start, RunOptions.from_dict(options))
    except RunFailed as e:
        return {"name": p.name, "state": "failed", "reason": str(e)}
    return {
        "name": p.name,
        "state": "done",
        "cpu_seconds": res.meta["cpu_seconds"],
        "wall_seconds": res.meta["wall_seconds"],
        "p": res.summary["p"],
        "sigma": res.summary["sigma"],
    }


def run_in(camp: store.Campaign, p: Params, start, options: RunOptions, progress=False):
    """Run one state point in its work folder of a campaign (the caller holds its lock), resuming
    from its newest checkpoint; the result goes to runs/, a failure to failed/. The lock is
    released either way; an interruption keeps the checkpoints for a resume."""
    name = p.name
    camp.clear_failure(name)
    camp.clear_orphans(name)  # the lock is ours: a temp file of this run is a killed writer's
    try:
        with camp.heartbeat(name):  # another host's sweep sees the lock is held (store.py)
            res = runner.run(
                p, start, options=options, workdir=camp.work(name), resume=True, progress=progress
            )
        res.path = store.write_result(camp.run_file(name), res)
        runner.copy_movie(store.WorkFolder(camp.work(name)), res.path)
        camp.remove_work(name)
        return res
    except RunFailed as e:
        camp.record_failure(name, str(e), e.check, e.step, e.log_tail)
        raise
    finally:
        camp.release_lock(name)


def run_point(out, p: Params, start=None, options: RunOptions | None = None, *,
              force: bool = False, progress: bool = False):  # fmt: skip
    """One state point into the one-point campaign store ``out`` (``out/runs/<name>.h5``; a
    killed run leaves its checkpoints in ``out/work/<name>`` and the same call resumes it).
    Returns (Result or None, run file): None when it was done already with these parameters."""
    opts = options or RunOptions()
    camp = store.Campaign(out)
    target = camp.run_file(p.name)
    # every refusal before the store is touched: nothing is written, no folder is left
    p.check_summarizable()
    resources.check(p.N, opts.ranks, area=p.L**2, phi=p.phi)
    if isinstance(start, (str, Path)):
        if Path(start).resolve() == target.resolve():
            raise ValueError(f"--from {start} is the file this run would write: use another --out")
        start = store.read_final(start)
    if start is not None:
        runner.check_start(p, start)
    camp.prepare()
    got = claim(camp, p, changed="refuse", force=force)
    if got == "done":
        return None, target
    if got == "locked":
        raise ValueError(f"{p.name} is running in another process (lock in {camp.work(p.name)})")
    try:  # the store knows its state point: `bagnoldwf status` and `sweep` read the record
        camp.write_record(plan_.record(point_plan(out, p, opts), _record_of(camp)))
    except BaseException:
        camp.release_lock(p.name)
        raise
    return run_in(camp, p, start, opts, progress), target


def point_plan(out, p: Params, options: RunOptions) -> plan_.Plan:
    """The plan of one state point (an explicit run entry), as a one-point store records it."""
    d = p.as_dict()
    fixed = {k: d[k] for k in plan_.PLAN_PARAMS}
    entry = {k: d[k] for k in ("phi", "rate", "strain", "seed", "sample_strain")}
    campaign = {"out": str(out), "seeds": [p.seed], **fixed, **options.as_dict()}
    return plan_.from_dict({"campaign": campaign, "run": [entry]})


def _record_of(camp: store.Campaign) -> dict | None:
    return camp.read_record() if camp.has_record() else None


def stored_result(path: str | Path) -> runner.Result:
    """The Result of a finished run, read back from its run file."""
    return runner.Result(
        store.read_params(path),
        store.read_series(path),
        store.read_summary(path),
        store.read_final(path),
        store.read_deck(path),
        Path(path),
        store.read_attrs(path),
    )


def run_chain(
    chain: list[tuple[dict, str | None]],
    out: str,
    options: dict,
    retry_failed: bool = False,
) -> list[dict]:
    """A whole rate chain, largest rate first; stops at the first run that fails."""
    recs = []
    for params, after in chain:
        r = run_one(params, after, out, options, retry_failed)
        recs.append(r)
        if r["state"] != "done":
            break
    return recs


def chain_args(plan: plan_.Plan) -> list[list[tuple[dict, str | None]]]:
    """The plan's chains as the plain arguments of run_chain (they travel to other processes)."""
    return [[(s.params.as_dict(), s.after) for s in ch] for ch in plan.chains()]


def status(out: str | Path) -> list[dict]:
    """Per state point of the campaign in ``out``: name, phi, rate, seed, part, state, times,
    reason."""
    camp = store.Campaign(out)
    rows: dict[str, dict] = {}  # by name: a later plan's state point replaces an earlier one's
    for pl in plan_.plans_of(camp.read_record()):
        for ch in dataclasses.replace(pl, out=str(out)).chains():
            for s in ch:
                p = s.params
                row = {"name": p.name, "phi": p.phi, "rate": p.rate, "seed": p.seed,
                       "part": p.part}  # fmt: skip
                rows[p.name] = {**row, **camp.status(p.name)}
    return list(rows.values())
