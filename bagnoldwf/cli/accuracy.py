"""Command accuracy: the error each knob leaves against its CPU cost."""

from __future__ import annotations

import sys

from ..studies.accuracy.drive import study
from ..studies.accuracy.report import publish
from ..studies.accuracy.study import DTS, SIZES


def register(sub) -> None:
    a = sub.add_parser(
        "accuracy",
        help="error left by each knob (dt, N, strain, sampling, discard) against CPU time",
    )
    a.add_argument("--phi", type=float, required=True, help="packing fraction, Eq. (7)")
    a.add_argument("--rate", type=float, required=True, help="shear strain rate (1/tau_e)")
    a.add_argument("--N", type=int, default=1024, help="disks of the base runs [1024]")
    a.add_argument("--budget", type=float, default=120.0, help="CPU seconds in all [120]")
    a.add_argument(
        "--target-err", type=float, default=0.02, help="relative error on p, sigma [0.02]"
    )
    a.add_argument("--sizes", default=",".join(map(str, SIZES)), help="comma list of N to compare")
    a.add_argument("--dts", default=",".join(map(str, DTS)), help="comma list of time steps")
    a.add_argument(
        "--min-strain", type=float, default=1.0, help="least strain of a random-start run [1]"
    )
    a.add_argument("--seed", type=int, default=1, help="seed of the random start [1]")
    a.add_argument(
        "--pair",
        default="auto",
        choices=["auto", "harmonic", "plugin"],
        help="contact-force formulation: auto = the compiled plugin if available [auto]",
    )
    a.add_argument("--out", default="accuracy", help="folder for accuracy.json and accuracy.png")
    a.add_argument("--json", action="store_true", help="print the result as one JSON object")
    a.set_defaults(func=_main_accuracy)


def _main_accuracy(a) -> int:
    sizes = [int(x) for x in a.sizes.split(",") if x.strip()]
    dts = [float(x) for x in a.dts.split(",") if x.strip()]
    kw = {k: getattr(a, k) for k in ("min_strain", "seed", "pair", "target_err")}
    res = study(a.phi, a.rate, a.N, a.budget, sizes=sizes, dts=dts, **kw)
    command = "bagnoldwf " + " ".join(sys.argv[1:]) if sys.argv[1:2] == ["accuracy"] else ""
    print(publish(res, a.out, command, a.json))
    return 0
