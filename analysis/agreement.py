"""Whether numbers made on one machine agree with numbers made on another: where a record was
computed (the library versions and the CPU family, which set the last bits of every float), and
the one comparison of a fresh record with a stored one, to the precision each quantity carries.

Two machines of the same kind round transcendental functions differently (numpy's AVX-512 loops
against its AVX2 ones), and a fit amplifies a last-bit difference of its input to 1e-9 or so of
its result. So no float is compared bit for bit: a float agrees to a relative tolerance (about
1e-6 for fitted values), or to a fraction of its own error where the record carries one; integers,
strings and booleans are compared exactly, and the numbers written into a string after parsing,
each to one unit of its last printed digit.
"""

from __future__ import annotations

import math
import platform
import re
from importlib import metadata

#: the relative tolerance of a fitted value: the same code on the same table, another CPU's last
#: bits (1e-13 in the input, up to 1e-8 after a fit's iterations)
REL = 1e-6

#: the libraries whose versions set a record's numbers (lammps: the runs of its table)
LIBRARIES = ("numpy", "scipy", "pandas", "lammps")

_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def computed_with() -> dict:
    """This process's library versions and CPU family: the ``computed_with`` record of a
    ``numbers.json``. The family is the widest SIMD extension numpy dispatches to here
    (``X86_V4``/``AVX512_*`` for AVX-512, ``X86_V3`` for AVX2), less any that
    ``NPY_DISABLE_CPU_FEATURES`` turned off."""
    versions = {}
    for lib in LIBRARIES:
        try:
            versions[lib] = metadata.version(lib)
        except metadata.PackageNotFoundError:
            versions[lib] = None
    return {"versions": versions, "cpu": cpu_family()}


def cpu_family() -> dict:
    """The machine, its CPU model and the SIMD extensions numpy's loops use here."""
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    used = [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]
    avx512 = any(f == "X86_V4" or f.startswith("AVX512") for f in used)
    family = "AVX-512" if avx512 else ("AVX2" if "X86_V3" in used else "baseline SIMD")
    return {"machine": platform.machine(), "model": _cpu_model(), "family": family,
            "numpy_simd": used}  # fmt: skip


def _cpu_model() -> str | None:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or None


def provenance_note(stored: dict | None) -> str:
    """One line for a failing comparison: where the stored numbers were made, and where these."""

    def line(c):
        if not c:
            return "unrecorded"
        v = ", ".join(f"{k} {x}" for k, x in c["versions"].items())
        return f"{c['cpu']['family']} ({c['cpu']['model']}; numpy SIMD {' '.join(c['cpu']['numpy_simd']) or '-'}), {v}"

    return f"stored numbers computed with {line(stored)}; this machine: {line(computed_with())}"


def differences(fresh, stored, *, rel: float = REL, band: float | None = None,
                absolute: dict[str, float] | None = None, skip: tuple[str, ...] = (),
                path: str = "") -> list[str]:  # fmt: skip
    """Where ``fresh`` differs from ``stored`` (nested dicts, lists, floats, ints, strings,
    booleans, None), one line per difference; empty when they agree.

    - a float agrees within ``rel`` of the larger magnitude (NaN agrees with NaN);
    - ``band``: where a dict carries its own ``err`` beside a ``value`` (a parameter's interval),
      its other numbers (interval ends, errors, the nested ``without``/``modes``/``systematic``)
      agree within ``band`` times that error: a bootstrap percentile moves by a fraction of the
      interval when a replica lands elsewhere on a flat valley;
    - ``absolute``: keys (anywhere along the path) whose floats agree within an absolute amount;
    - ``skip``: keys not compared (prose that quotes numbers compared elsewhere);
    - int, bool, None and the words of a string exactly; the numbers in a string after parsing.
    """
    absolute = absolute or {}
    return _diff(fresh, stored, rel, band, absolute, skip, path, None)


def agree(fresh, stored, **kw) -> bool:
    """Whether :func:`differences` finds none."""
    return not differences(fresh, stored, **kw)


def _diff(a, b, rel, band, absolute, skip, path, tol):
    if isinstance(b, dict):
        if not isinstance(a, dict):
            return [f"{path}: a {type(a).__name__}, not a record"]
        if set(a) - set(skip) != set(b) - set(skip):
            return [f"{path}: keys differ ({sorted(set(a) ^ set(b))})"]
        err = b.get("err") if band is not None and "value" in b and "err" in b else None
        out = []
        for k, v in b.items():
            if k in skip:
                continue
            sub_tol = tol
            if k in absolute:
                sub_tol = ("abs", absolute[k])
            elif err is not None and k != "value":
                sub_tol = ("abs", band * err) if err else tol
            out += _diff(a[k], v, rel, band, absolute, skip, f"{path}/{k}", sub_tol)
        return out
    if isinstance(b, list | tuple):
        if not isinstance(a, list | tuple) or len(a) != len(b):
            return [f"{path}: lengths differ"]
        return [d for i, (x, y) in enumerate(zip(a, b, strict=True))
                for d in _diff(x, y, rel, band, absolute, skip, f"{path}[{i}]", tol)]  # fmt: skip
    if isinstance(b, str):
        if not isinstance(a, str):
            return [f"{path}: {a!r} != {b!r}"]
        return [] if _same_text(a, b, rel) else [f"{path}: {a!r} != {b!r}"]
    if isinstance(b, bool) or isinstance(a, bool) or b is None or a is None:
        return [] if a is b or a == b and type(a) is type(b) else [f"{path}: {a!r} != {b!r}"]
    if isinstance(b, int) and isinstance(a, int):
        return [] if a == b else [f"{path}: {a} != {b}"]
    if isinstance(b, int | float) and isinstance(a, int | float):
        return (
            []
            if _close(float(a), float(b), rel, tol)
            else [f"{path}: {a!r} != {b!r}{_tol_text(rel, tol)}"]
        )
    return [] if a == b else [f"{path}: {a!r} != {b!r}"]


def _close(a: float, b: float, rel: float, tol) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    if math.isinf(a) or math.isinf(b):
        return a == b
    allowed = rel * max(abs(a), abs(b))
    if tol is not None:
        allowed += tol[1]
    return abs(a - b) <= allowed


def _tol_text(rel, tol) -> str:
    return (
        f" (tolerance {tol[1]:.2g} + {rel:g} relative)" if tol else f" (relative tolerance {rel:g})"
    )


def _same_text(a: str, b: str, rel: float) -> bool:
    """The same words, and the same numbers to one unit of their last printed digit."""
    if a == b:
        return True
    if _NUMBER.split(a) != _NUMBER.split(b):
        return False
    for x, y in zip(_NUMBER.findall(a), _NUMBER.findall(b), strict=True):
        if x == y:
            continue
        if not any(c in y for c in ".eE") or not any(c in x for c in ".eE"):
            return False  # an integer (a count) in prose: exact
        unit = max(_last_digit(x), _last_digit(y))
        fx, fy = float(x), float(y)
        if abs(fx - fy) > unit * (1 + 1e-9) + rel * max(abs(fx), abs(fy)):
            return False
    return True


def _last_digit(token: str) -> float:
    """The value of one unit in the last printed digit of a number: 0.00286 -> 1e-5."""
    mant, _, exp = token.lower().partition("e")
    decimals = len(mant.split(".", 1)[1]) if "." in mant else 0
    return 10.0 ** (int(exp or 0) - decimals)
