"""Command line: one thin ``_main_<command>`` per command over one library call.

This package is the only place argparse lives. Each module adds its commands through
``register(subparsers)``; COMMANDS below is the whole command set. The options of the model's
parameters and of the run options are generated from the dataclass fields (cli/run.py).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys

from ..errors import RunFailed
from . import accuracy, costmodel, crosscheck, propose, run, sweep

COMMANDS = (run, sweep, propose, crosscheck, costmodel, accuracy)
#: what --help says first: for a user, not a developer
DESCRIPTION = (
    "Shear bidisperse soft disks at the jamming transition in LAMMPS and measure their Bagnold "
    "rheology (Vagberg, Olsson, Teitel, PRE 93, 052902 (2016)): one state point (run), a "
    "campaign over a (phi, rate) grid in the paper's protocol (sweep, status, table, pack), "
    "the next rates placed from the data (propose, sweep --closed-loop), and what accuracy "
    "costs on this machine (accuracy, costmodel, crosscheck). `bagnoldwf COMMAND --help` "
    "describes each command."
)


class Terminated(KeyboardInterrupt):
    """SIGTERM, turned into an exception in the main thread."""


def _terminated(signum, frame):
    # once: `timeout` (and a batch system) signal the process and then its group, and a second
    # SIGTERM raised inside the handler of the first would end the shutdown with a traceback
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    raise Terminated()


def _reader_gone() -> int:
    """The reader of stdout left (``| head``): stop quietly, as a Unix tool does, with the
    status of a SIGPIPE; stdout pointed at /dev/null so that its flush at exit cannot fail."""
    os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 141


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="bagnoldwf", description=DESCRIPTION)
    sub = ap.add_subparsers(dest="command", required=True)
    for module in COMMANDS:
        module.register(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    # a file-size limit or a full disk is an error to report, not a signal that kills us
    if hasattr(signal, "SIGXFSZ"):
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _terminated)
    try:
        return a.func(a)
    except BrokenPipeError:
        return _reader_gone()
    except (ValueError, OSError) as e:  # ParameterError, PlanError, StoreError among them
        print(f"bagnoldwf: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as e:
        how = "terminated (SIGTERM)" if isinstance(e, Terminated) else "interrupted (SIGINT)"
        print(
            f"bagnoldwf: {how}: finished runs are untouched; the unfinished run wrote no result "
            "(with --out, its checkpoints stay and the same command resumes it)",
            file=sys.stderr,
        )
        sys.stderr.flush()
        os._exit(
            143 if isinstance(e, Terminated) else 130
        )  # LAMMPS may still be running in a thread
    except RunFailed as e:
        print(f"bagnoldwf: {e}", file=sys.stderr)
        return 1
