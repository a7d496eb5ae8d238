"""Velocity correlations of the non-affine flow (pure): per-sample sums, their reduction, xi.

The correlation along the flow (Olsson and Teitel, PRL 99, 178001 (2007)),

    C_x(x) = <u_y(x0, y) u_y(x0 + x, y)>,

of the non-affine velocities u = v - rate y e_x - <v - rate y e_x> (d_s/tau_e), has its first
minimum at a distance that scales as the correlation length xi (here the first negative minimum at
r >= R_MIN); the transverse one is

    C_y(y) = <u_x(x, y0) u_x(x, y0 + y)>,

where the affine subtraction matters (u_y does not see it). Both components along both directions
are kept: ``x_uy`` (C_x, the one xi comes from), ``x_ux``, ``y_ux`` (C_y) and ``y_uy``.

The estimator bins the disks onto a grid of about BIN = d_s/2 in the box's real x (wrapped with
period Lx at fixed y) and y (rows of Ly/ny), sums u and the counts n per bin, and correlates the
sums: C(r) = sum_b U(b) U(b + r) / sum_b n(b) n(b + r), the average of u_i u_j over the pairs of
disks in bins r apart (the self pairs at r = 0 included). Along x this is a periodic
autocorrelation of each row (FFT). Along y the Lees-Edwards box is periodic only with a shift: the
point (x, y + Ly) is the image of (x - xy, y), so a row past the top is the row at the bottom
moved by xy in x, linearly interpolated between bins. u is the same at a disk and at its images
(remap v shifts an image's v_x by rate Ly, its y by Ly), so the stored, not yet wrapped, position
and velocity of a disk give u directly.

In the pressure ensemble Lx is fixed and Ly moves: the rows are fractions of the current height,
and the y distances are those of the start box (C_x, and xi, are exact either way).

A run sums the per-sample numerators and denominators over blocks of samples (engine/runner.py);
:func:`reduce` gives the curves, their errors from the blocks (jackknife), and :func:`first_minimum`
xi with an interval from resampling the blocks. Distances in d_s, velocities in d_s/tau_e.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .model import D_SMALL

BIN = 0.5 * D_SMALL  #: target bin width (d_s): about half a small disk's diameter
#: xi is looked for at r >= R_MIN (d_s), past a big-big contact (1.4 d_s): the anticorrelation
#: of the flow is negative, while the packing's structure at contact makes dips of its own (seen
#: at r = d_s/2 in a 5-sample N = 128 run), which are no correlation length
R_MIN = 1.5 * D_SMALL
CURVES = ("x_uy", "x_ux", "y_ux", "y_uy")  #: direction _ component
#: steps between two correlation samples, at least. A sample costs 4-8 ms at N = 4096 (152 x 152
#: bins) against 0.07-0.1 ms for a plugin step (benchmarks/correlation_cost.py, a loaded 2-core
#: AMD EPYC): one per 5000 steps is about 2 % of the run. The error grows less than the samples
#: thin out, since the velocity field decorrelates slowly against the steps: at rate 1e-4, one
#: per 1000 against one per 100 steps over the same run left the errors of C_x the same (median
#: ratio 1.05, for 10 times fewer samples), one per 5000 against one per 1000 made them 1.5 times
#: larger (for 5 times fewer; docs/running.md)
MIN_STEPS = 5000
ROWS = 64  #: about this many block rows over a run's kept samples (the resampling's units)
GROUPS = 16  #: the jackknife and the bootstrap of xi use at most this many contiguous groups
BOOTSTRAP = 200  #: resamples of the groups for xi's interval
_SEED = 12345  #: the bootstrap's own seed: a table rebuilt from the same files is the same table


def grid(Lx: float, Ly: float) -> tuple[int, int]:
    """Bins (nx, ny) of about BIN (d_s) along x and y, at least 4 each."""
    return max(4, round(Lx / BIN)), max(4, round(Ly / BIN))


def distances(L: float, n: int) -> np.ndarray:
    """Bin distances 0, L/n, ..., out to L/2 (d_s): n//2 + 1 of them."""
    return np.arange(n // 2 + 1) * (L / n)


def non_affine(pos: np.ndarray, vel: np.ndarray, rate: float) -> np.ndarray:
    """u = v - rate y e_x, less its mean (d_s/tau_e): the velocities relative to the affine shear
    flow (Eq. 4's streaming profile) at the disks' stored positions (any image: u is periodic)."""
    u = np.array(vel[:, :2], dtype=float)
    u[:, 0] -= rate * pos[:, 1]
    return u - u.mean(axis=0)


def _bins(pos: np.ndarray, box, nx: int, ny: int) -> np.ndarray:
    """Flat bin index of each disk; box = (Lx, Ly, xy, xlo, ylo) (d_s)."""
    Lx, Ly, xy, xlo, ylo = box
    sy = (pos[:, 1] - ylo) / Ly
    ky = np.floor(sy)
    x = np.mod(pos[:, 0] - xlo - ky * xy, Lx)  # the image in the box: r - ky b
    col = np.minimum((x * (nx / Lx)).astype(np.int64), nx - 1)
    row = np.minimum(((sy - ky) * ny).astype(np.int64), ny - 1)
    return row * nx + col


def _along_x(fields: np.ndarray, m: int) -> np.ndarray:
    """fields (k, ny, nx): sum over rows and x0 of A(x0) A(x0 + r), r = 0..m bins (periodic
    along x), (k, m + 1)."""
    nx = fields.shape[2]
    power = (np.abs(np.fft.rfft(fields, axis=2)) ** 2).sum(axis=1)
    return np.fft.irfft(power, n=nx, axis=1)[:, : m + 1]


def _shifted(a: np.ndarray, s: float) -> np.ndarray:
    """a (k, nx, rows): each row's value at column i - s (periodic along axis 1, linear between
    bins)."""
    k = math.floor(s)
    g = s - k
    return (1.0 - g) * np.roll(a, k, axis=1) + g * np.roll(a, k + 1, axis=1)


def _fast_size(n: int) -> int:
    """The power of two >= n (an FFT length without large prime factors)."""
    return 1 << (n - 1).bit_length()


def _along_y(fields: np.ndarray, m: int, shift: float) -> np.ndarray:
    """fields (k, ny, nx): sum over columns and rows y0 of A(y0) A(y0 + r), r = 0..m rows, where
    the rows past the top are the bottom ones moved by the tilt (``shift`` = xy in bins),
    (k, m + 1). The FFTs run along the last axis (y, after a transpose): the contiguous one."""
    ny = fields.shape[1]
    a = np.ascontiguousarray(fields.transpose(0, 2, 1))  # (k, nx, ny)
    ext = np.concatenate([a, _shifted(a[:, :, :m], shift)], axis=2)  # (k, nx, ny + m)
    size = _fast_size(ny + m)  # no wrap: j + r <= ny - 1 + m < size
    cross = np.conj(np.fft.rfft(a, n=size, axis=2)) * np.fft.rfft(ext, n=size, axis=2)
    return np.fft.irfft(cross.sum(axis=1), n=size, axis=1)[:, : m + 1]


def sample(pos: np.ndarray, vel: np.ndarray, box, rate: float, nbins: tuple[int, int]) -> dict:
    """One sample's sums: numerators ``x_uy``, ``x_ux``, ``y_ux``, ``y_uy`` and pair counts
    ``nx``, ``ny`` per distance bin (module doc). pos, vel: (N, 2) or (N, 3) (d_s, d_s/tau_e);
    box = (Lx, Ly, xy, xlo, ylo) (d_s): the tilt the positions are wrapped with; rate (1/tau_e)."""
    nx, ny = nbins
    Lx = box[0]
    u = non_affine(pos, vel, rate)
    idx = _bins(pos, box, nx, ny)
    n = np.bincount(idx, minlength=nx * ny).astype(float)
    ux = np.bincount(idx, weights=u[:, 0], minlength=nx * ny)
    uy = np.bincount(idx, weights=u[:, 1], minlength=nx * ny)
    fields = np.stack([uy, ux, n]).reshape(3, ny, nx)
    cx_uy, cx_ux, cx_n = _along_x(fields, nx // 2)
    cy_uy, cy_ux, cy_n = _along_y(fields, ny // 2, box[2] * nx / Lx)
    return {"x_uy": cx_uy, "x_ux": cx_ux, "nx": cx_n, "y_ux": cy_ux, "y_uy": cy_uy, "ny": cy_n}


class Accumulator:
    """Per-sample sums added into block rows: ``rows`` (list of (first step, last step, samples,
    the sums of :func:`sample` concatenated)). ``block``: samples per row."""

    def __init__(self, block: int):
        self.block = max(1, int(block))
        self.rows: list[np.ndarray] = []
        self._sum: np.ndarray | None = None
        self._first, self._last, self._count = 0, 0, 0

    def add(self, step: int, sums: dict) -> np.ndarray | None:
        """Add one sample; the finished row when this sample completes one, else None."""
        flat = np.concatenate([sums[k] for k in LAYOUT])
        self._last = step
        if self._sum is None:
            self._sum, self._first, self._count = flat.copy(), step, 1
        else:
            self._sum += flat
            self._count += 1
        if self._count < self.block:
            return None
        return self.flush(step)

    def flush(self, step: int | None = None) -> np.ndarray | None:
        """The row of the samples added since the last one (None: none)."""
        if self._sum is None:
            return None
        row = np.concatenate([[self._first, self._last if step is None else step, self._count],
                              self._sum])  # fmt: skip
        self._sum = None
        self.rows.append(row)
        return row


LAYOUT = ("x_uy", "x_ux", "nx", "y_ux", "y_uy", "ny")  #: the sums of a row, in order


def split_row(row: np.ndarray, nbins: tuple[int, int]) -> dict:
    """A row's sums by name (the inverse of Accumulator's concatenation)."""
    mx, my = nbins[0] // 2 + 1, nbins[1] // 2 + 1
    sizes = {"x_uy": mx, "x_ux": mx, "nx": mx, "y_ux": my, "y_uy": my, "ny": my}
    out, k = {}, 3
    for name in LAYOUT:
        out[name] = row[k : k + sizes[name]]
        k += sizes[name]
    if k != len(row):
        raise ValueError(f"a correlation row of {len(row)} numbers, expected {k} for bins {nbins}")
    return out


@dataclass(frozen=True)
class Curves:
    """The reduced correlations: ``x``, ``y`` (bin distances, d_s), for each of CURVES its mean
    (d_s^2/tau_e^2) and ``<name>_err`` (jackknife over the block groups), the samples and blocks."""

    x: np.ndarray
    y: np.ndarray
    mean: dict
    err: dict
    n_samples: int
    n_groups: int


def _groups(rows: np.ndarray) -> np.ndarray:
    """Rows (blocks) summed into at most GROUPS contiguous groups of nearly equal size."""
    g = min(GROUPS, len(rows))
    return np.array([c.sum(axis=0) for c in np.array_split(rows, g)])


def _ratio(sums: np.ndarray, nbins) -> dict:
    d = split_row(np.concatenate([[0, 0, 0], sums]), nbins)
    with np.errstate(invalid="ignore", divide="ignore"):
        return {c: d[c] / d["n" + c[0]] for c in CURVES}


def reduce(rows: np.ndarray, nbins: tuple[int, int], Lx: float, Ly: float) -> Curves:
    """The curves of block rows (n, 3 + sums): ratio of the summed sums, errors by jackknife over
    at least 2 contiguous groups of blocks (NaN with one block)."""
    rows = np.atleast_2d(np.asarray(rows, dtype=float))
    if rows.size == 0 or len(rows) == 0:
        raise ValueError("no correlation rows to reduce")
    groups = _groups(rows[:, 3:])
    total = groups.sum(axis=0)
    mean = _ratio(total, nbins)
    g = len(groups)
    if g >= 2:
        jack = [_ratio(total - groups[k], nbins) for k in range(g)]
        err = {c: np.sqrt((g - 1) / g * np.sum([(j[c] - mean[c]) ** 2 for j in jack], axis=0))
               for c in CURVES}  # fmt: skip
    else:
        err = {c: np.full_like(mean[c], np.nan) for c in CURVES}
    return Curves(
        distances(Lx, nbins[0]), distances(Ly, nbins[1]), mean, err, int(rows[:, 2].sum()), g
    )


def _minimum(c: np.ndarray, x: np.ndarray) -> float:
    """The first local minimum of c where c < 0 at R_MIN <= r, strictly inside the range
    (refined by the parabola through it and its neighbours), or NaN when there is none."""
    for k in range(1, len(c) - 1):
        if x[k] >= R_MIN and c[k] < 0 and c[k] < c[k - 1] and c[k] <= c[k + 1]:
            den = c[k - 1] - 2 * c[k] + c[k + 1]
            off = 0.5 * (c[k - 1] - c[k + 1]) / den if den > 0 else 0.0
            return float(x[k] + off * (x[1] - x[0]))
    return math.nan


@dataclass(frozen=True)
class Xi:
    """xi (d_s), the first negative minimum of C_x, with [lo, hi] the 16th and 84th percentiles over the
    resampled block groups (those with a minimum), and why it is NaN when it is ("" otherwise)."""

    xi: float
    lo: float
    hi: float
    reason: str


def first_minimum(rows: np.ndarray, nbins: tuple[int, int], Lx: float, Ly: float) -> Xi:
    """xi from the block rows of a run (``x_uy``: C_x); NaN and a reason when the curve has no
    minimum inside L/2 (never one invented at the end of the range)."""
    rows = np.atleast_2d(np.asarray(rows, dtype=float))
    cur = reduce(rows, nbins, Lx, Ly)
    xi = _minimum(cur.mean["x_uy"], cur.x)
    if not math.isfinite(xi):
        return Xi(math.nan, math.nan, math.nan,
                  f"C_x has no negative minimum at {R_MIN:g} <= x < L/2 = {Lx / 2:.4g} d_s")  # fmt: skip
    groups = _groups(rows[:, 3:])
    if len(groups) < 2:
        return Xi(xi, math.nan, math.nan, "")
    rng = np.random.default_rng(_SEED)
    got = []
    for _ in range(BOOTSTRAP):
        pick = groups[rng.integers(0, len(groups), len(groups))].sum(axis=0)
        got.append(_minimum(_ratio(pick, nbins)["x_uy"], cur.x))
    got = np.array(got)
    got = got[np.isfinite(got)]
    if len(got) < BOOTSTRAP // 2:
        return Xi(xi, math.nan, math.nan, "")
    lo, hi = np.percentile(got, [16, 84])
    return Xi(xi, float(min(lo, xi)), float(max(hi, xi)), "")


def record(cur: Curves, attrs: dict) -> dict:
    """The run file's form of the curves (store/files.py writes it as /correlation): arrays by
    name (``x``, ``y``, each of CURVES and its ``_err``) and ``attrs`` (the plan's, the counts)."""
    out = {"x": cur.x, "y": cur.y}
    for c in CURVES:
        out[c], out[f"{c}_err"] = cur.mean[c], cur.err[c]
    out["attrs"] = {**attrs, "n_samples": cur.n_samples, "n_groups": cur.n_groups}
    return out


#: the table's columns of the correlations (campaign/table.py, at its end when a run has them)
TABLE_COLUMNS = ["xi", "xi_lo", "xi_hi", "L_over_xi", "xi_reason"]
#: the reason of a row whose run file predates the accumulation
NOT_RECORDED = "not measured: the run file has no correlations (written before them)"
RECORD_ARRAYS = ("x", "y", *CURVES, *(f"{c}_err" for c in CURVES))  #: a record's arrays


def summary(rows: np.ndarray, nbins: tuple[int, int], Lx: float, Ly: float) -> dict:
    """The table's keys of a run's correlation: xi, xi_lo, xi_hi (d_s), L_over_xi (Lx/xi) and
    xi_reason ("" when xi is measured)."""
    x = first_minimum(rows, nbins, Lx, Ly)
    return {
        "xi": x.xi,
        "xi_lo": x.lo,
        "xi_hi": x.hi,
        "L_over_xi": Lx / x.xi if math.isfinite(x.xi) else math.nan,
        "xi_reason": x.reason,
    }


def absent(reason: str) -> dict:
    """The table's keys of a run without the accumulation, and why."""
    nan = math.nan
    return {"xi": nan, "xi_lo": nan, "xi_hi": nan, "L_over_xi": nan, "xi_reason": reason}


def every_steps(sample_every: int) -> int:
    """Steps between correlation samples: a multiple of the stress samples' interval, at least
    MIN_STEPS (the cost bound of MIN_STEPS)."""
    return sample_every * max(1, math.ceil(MIN_STEPS / sample_every))


def kept_steps(nsteps: int, sample_every: int, discard: float) -> int:
    """The first step whose sample counts: the steady-state window of samples.steady (the strain
    after the discarded fraction, measured from the first to the last stress sample)."""
    first = sample_every
    last = (nsteps // sample_every) * sample_every
    return math.ceil(first + discard * (last - first) - 1e-9)


def format_row(row: np.ndarray) -> str:
    """One block row as a line of the work folder's correlation file (read by :func:`parse_rows`)."""
    return " ".join(f"{x:.17g}" for x in row) + "\n"


def parse_rows(text: str, through_step: int | None = None) -> np.ndarray:
    """The complete block rows of a correlation file (a line cut by a kill is dropped), those
    whose last sample is at or before ``through_step`` when given (a resumed run's)."""
    rows = [ln.split() for ln in text.splitlines(keepends=True) if ln.endswith("\n") and ln.strip()]
    if not rows:
        return np.zeros((0, 0))
    width = len(rows[0])
    a = np.array([r for r in rows if len(r) == width], dtype=float)
    return a if through_step is None else a[a[:, 1] <= through_step]
