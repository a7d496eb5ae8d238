"""Command costmodel: measure this machine's throughput and per-run overheads."""

from __future__ import annotations

import sys

from ..campaign.costmodel import CAL_PHI, CAL_RATE, describe, load, path
from ..options import PAIR_BLOCKS, PAIRS
from ..studies.calibration import DEFAULT_ATOM_STEPS, DEFAULT_SIZES, check, measure


def register(sub) -> None:
    c = sub.add_parser(
        "costmodel",
        help="measure this machine's atom-steps/s and per-run overhead (for sweep --pretend)",
    )
    c.add_argument(
        "--sizes",
        default=",".join(str(n) for n in DEFAULT_SIZES),
        help=f"comma list of N to calibrate [default {','.join(map(str, DEFAULT_SIZES))}]",
    )
    c.add_argument(
        "--pair",
        default="auto",
        choices=[*PAIRS, "all"],
        help=f"pair path to calibrate (all: {' and '.join(PAIR_BLOCKS)})",
    )
    c.add_argument(
        "--atom-steps",
        type=float,
        default=DEFAULT_ATOM_STEPS,
        help=f"atom-steps of the long calibration run per N [{DEFAULT_ATOM_STEPS:g}]",
    )
    c.add_argument(
        "--no-mpi",
        action="store_true",
        help="skip the 2-rank measurement (the MPI strong-scaling model)",
    )
    c.add_argument("--show", action="store_true", help="print the stored model, measure nothing")
    c.add_argument("--file", help=f"cost model file [default {path()}]")
    c.set_defaults(func=_main_costmodel)


def _main_costmodel(a) -> int:
    if a.show:
        m = load(a.file, any_host=True)
        if m is None:
            print(f"no cost model at {a.file or path()}: run `bagnoldwf costmodel`")
            return 1
        print(describe(m))
        return 0
    sizes = [int(x) for x in a.sizes.split(",") if x.strip()]
    check(sizes, a.atom_steps)  # before the first line is printed
    pairs = PAIR_BLOCKS if a.pair == "all" else (a.pair,)
    print(f"calibrating {', '.join(pairs)} at N = {sizes} (phi {CAL_PHI}, rate {CAL_RATE:g})")
    m, p = measure(sizes, pairs, a.atom_steps, where=a.file, stream=sys.stdout, mpi=not a.no_mpi)
    print(describe(m))
    print(f"stored in {p}")
    return 0
