"""A sweep's progress, read from the store itself: the same for the local pool and Dask workers."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from .. import samples, store
from ..engine.runner import is_terminal
from .plan import Plan, RunSpec
from .protocol import as_planned


class Monitor:
    """The overall progress bar (runs done, strain done, time left) and a line per finished run,
    from the store itself: works the same for the local pool and for Dask workers."""

    #: seconds between the status lines written to a file or a pipe (a terminal: a live line)
    LOG_EVERY = 30.0

    def __init__(self, plan: Plan, stream=None, every: float | None = None):
        self.plan, self.stream = plan, stream or sys.stderr
        self.tty = is_terminal(self.stream)
        self.every = self.LOG_EVERY if every is None else every
        self.last_line, self.width = -float("inf"), 0
        self.specs = [s for ch in plan.chains() for s in ch]
        # absolute: an embedded LAMMPS runs in its work folder (runner._in_folder)
        self.camp = store.Campaign(Path(plan.out).resolve())
        # runs that are done with the plan's own parameters (a sweep skips exactly these)
        self.seen = {s.params.name for s in self.specs if self._done_as_planned(s)}
        self.t0 = time.monotonic()
        self.strain_total = sum(s.params.strain for s in self.specs)
        self.strain_done0 = sum(s.params.strain for s in self.specs if s.params.name in self.seen)

    def _write(self, line: str, status: bool) -> None:
        """A terminal: finished-run lines above one live status line (\\r); a file or a pipe:
        whole lines only, the status at most every ``every`` seconds."""
        if self.tty:
            text = "\r" + line.ljust(self.width)
            self.width = len(line) if status else 0
            self.stream.write(text if status else text + "\n")
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def poll(self, final: bool = False) -> None:
        """Write the status line: runs done (and finishing: their samples at the full strain,
        their run file not yet written, which for a large run takes a while), strain done."""
        done_strain = 0.0
        ndone = nfinishing = 0
        for s in self.specs:
            name = s.params.name
            if name in self.seen:  # done stays done: no need to open its run file again
                ndone += 1
                done_strain += s.params.strain
                continue
            st = self.camp.status(name)
            if st["state"] == "done":
                ndone += 1
                done_strain += s.params.strain
                if name not in self.seen:
                    self.seen.add(name)
                    self._write(f"done    {name}  ({st.get('wall_seconds') or 0:.1f} s)", False)
            elif st["state"] in ("running", "interrupted"):
                last = samples.last_strain(store.WorkFolder(self.camp.work(name)).samples)
                if last is not None:
                    ran = last - self._strain0(s)
                    done_strain += min(s.params.strain, ran)
                    nfinishing += ran >= s.params.strain * (1 - 1e-9)
        el = time.monotonic() - self.t0
        new = done_strain - self.strain_done0
        left_strain = self.strain_total - done_strain
        eta = left_strain * el / new if new > 0 else float("inf")
        eta_s = time.strftime("%H:%M:%S", time.gmtime(eta)) if eta != float("inf") else "--:--:--"
        now = time.monotonic()
        if self.tty or final or now - self.last_line >= self.every:
            self.last_line = now
            self._write(
                f"[{ndone}/{len(self.specs)} runs"
                + (f", {nfinishing} finishing" if nfinishing else "")
                + f"] strain {done_strain:.3g}/{self.strain_total:.3g}"
                f"  elapsed {el:6.0f} s  left ~{eta_s}",
                True,
            )

    def close(self) -> None:
        """The last status line (and the end of a terminal's live line)."""
        self.poll(final=True)
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()

    def _done_as_planned(self, spec: RunSpec) -> bool:
        if self.camp.status(spec.params.name)["state"] != "done":
            return False
        try:
            return as_planned(store.read_params(self.camp.run_file(spec.params.name)), spec.params)
        except store.StoreError:
            return False

    def _strain0(self, spec: RunSpec) -> float:
        if spec.after is None:
            return 0.0
        prev = next((s for s in self.specs if s.params.name == spec.after), None)
        return self._strain0(prev) + prev.params.strain if prev else 0.0
