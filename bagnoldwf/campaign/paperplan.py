"""The paper's campaign as a plan (Vagberg, Olsson & Teitel 2016, Sec. II and Fig. 1).

``python -m bagnoldwf.paperplan > examples/paper.toml`` writes the shipped plan; a test checks
that the file is what this module makes. The rules, each from the paper:

- N = 262144, dt = 0.1, Q = 1, the first 20 % of each run discarded (Sec. II);
- rates from 1e-4 down to 2e-8 (Sec. II), 12 of them, about three per decade;
- the window of phi shrinks with the rate so that the scaling variable
  x = (phi - phi_J) / rate^(1/znu) stays within Fig. 1's outer contour |x| <= 0.4 (phi_J =
  0.84335, 1/znu = 0.32, the values of Fig. 1), and never wider than 1 % of phi_J on either side
  (Sec. II); phi on a grid of 0.001, with 0.8433 and 0.8434 beside phi_J (Figs. 8, 14, 17);
- each phi is one chain: its largest rate from a random start, every smaller rate from the end
  state of the one before (Sec. II), down to the smallest rate whose window still holds it;
- strains of Sec. II: 10-30 for rates >= 1e-5, 2-10 at 1e-6, 0.5-2 at 1e-7, 0.5-0.8 at 2e-8,
  the range's bounds interpolated in log(rate) between these, and within a range "longer the
  closer phi is to phi_J": lo + (hi - lo) (1 - |x| / 0.4).
"""

from __future__ import annotations

import math

from bagnold_analysis import paper

from . import plan as plan_

PHI_J, INV_ZNU = paper.PHI_J, paper.INV_ZNU  #: Fig. 1's phi_J and 1/(z nu), which define its x
X_MAX = paper.X_MAX  #: Fig. 1's outer contour of |x|
WINDOW_MAX = 0.01 * PHI_J  #: Sec. II: a window of phi no more than 1 % above and below phi_J
RATES = (1e-4, 5e-5, 2e-5, 1e-5, 5e-6, 2e-6, 1e-6, 5e-7, 2e-7, 1e-7, 5e-8, 2e-8)
PHI_STEP = 0.001
PHI_NEAR_J = (0.8433, 0.8434)
#: Sec. II's strain ranges (lo, hi) at the rates it names; 1e-5 and above: (10, 30)
STRAIN_RANGES = ((2e-8, (0.5, 0.8)), (1e-7, (0.5, 2.0)), (1e-6, (2.0, 10.0)), (1e-5, (10.0, 30.0)))
N = 262144
CHECKPOINT_STRAIN = 0.02  #: at 2e-8 a checkpoint every 1e7 steps (hours on a node, not days)


def x_of(phi: float, rate: float) -> float:
    """The scaling variable x = (phi - phi_J) / rate^(1/znu) (Fig. 1)."""
    return (phi - PHI_J) / rate**INV_ZNU


def half_window(rate: float) -> float:
    """The largest |phi - phi_J| run at ``rate``."""
    return min(X_MAX * rate**INV_ZNU, WINDOW_MAX)


def strain_range(rate: float) -> tuple[float, float]:
    """Sec. II's (lo, hi) strain at ``rate``, interpolated in log(rate) between the named ones."""
    pts = STRAIN_RANGES
    if rate >= pts[-1][0]:
        return pts[-1][1]
    if rate <= pts[0][0]:
        return pts[0][1]
    for (r0, a), (r1, b) in zip(pts, pts[1:], strict=False):
        if r0 <= rate <= r1:
            t = (math.log(rate) - math.log(r0)) / (math.log(r1) - math.log(r0))
            return a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])
    raise AssertionError(rate)


def strain(phi: float, rate: float) -> float:
    """Longer the closer phi is to phi_J: lo + (hi - lo) (1 - |x| / X_MAX), 3 digits."""
    lo, hi = strain_range(rate)
    w = max(0.0, 1.0 - abs(x_of(phi, rate)) / X_MAX)
    return float(f"{lo + (hi - lo) * w:.3g}")


def phis() -> list[float]:
    """The grid of phi: every PHI_STEP within the widest window, and PHI_NEAR_J."""
    base = math.floor(PHI_J / PHI_STEP) * PHI_STEP  # the grid point below phi_J
    k = math.ceil(half_window(RATES[0]) / PHI_STEP) + 1
    grid = {round(base + j * PHI_STEP, 4) for j in range(-k, k + 1)}
    grid = {p for p in grid if abs(p - PHI_J) <= half_window(RATES[0])}
    return sorted(grid | set(PHI_NEAR_J))


def runs() -> list[dict]:
    """The [[run]] entries: per phi, its chain from 1e-4 down while the window holds it."""
    out = []
    for phi in phis():
        for rate in RATES:  # descending: the window only shrinks, so a chain is a prefix
            if abs(phi - PHI_J) > half_window(rate) + 1e-12:
                break
            out.append({"phi": phi, "rate": rate, "strain": strain(phi, rate)})
    return out


def make(out: str = "paper") -> plan_.Plan:
    return plan_.from_dict(
        {
            "campaign": {
                "out": out,
                "N": N,
                "seeds": [1],
                "dt": 0.1,
                "Q": 1.0,
                "discard": 0.2,
                "checkpoint_strain": CHECKPOINT_STRAIN,
            },
            "run": runs(),
        }
    )


HEADER = """\
The paper's campaign (Vagberg, Olsson & Teitel 2016, Sec. II and Fig. 1): N = 262144, rates
1e-4 .. 2e-8, the window of phi shrinking with the rate (|x| <= 0.4 at phi_J = 0.84335,
1/znu = 0.32; at most 1 % of phi_J), a chain per phi, strains of Sec. II.
Made by `python -m bagnoldwf.paperplan` (bagnoldwf/paperplan.py says why each number).
  bagnoldwf sweep examples/paper.toml --pretend --ranks auto --cores 1000
  bagnoldwf sweep examples/paper.toml --pretend --ranks 64 --workers 15"""


def main() -> None:
    print(plan_.to_toml(make(), HEADER), end="")


if __name__ == "__main__":
    main()
