"""The one comparison of computed floats with stored ones (issue 40): a float agrees to a
tolerance from the quantity, never bit for bit; integers, strings and booleans exactly; the numbers
in a string after parsing."""

from __future__ import annotations

import math

from bagnold_analysis import agreement
from bagnold_analysis.agreement import agree, differences


def test_floats_agree_to_the_relative_tolerance_not_bit_for_bit():
    x = 0.8429612345
    assert agree(x * (1 + 1e-12), x)  # another CPU's last bits
    assert agree(x * (1 + 5e-7), x) and not agree(x * (1 + 5e-6), x)
    assert agree(x * (1 + 5e-6), x, rel=1e-4)
    assert agree(math.nan, math.nan) and not agree(math.nan, 1.0)
    assert agree(3, 3.0) and not agree(0.0, 1e-300)  # zero agrees with zero only


def test_counts_flags_and_words_are_exact():
    assert not agree(137, 138) and not agree(True, False) and not agree(None, 0.0)
    assert not agree({"n": 1}, {"n": 1, "m": 2}) and not agree([1, 2], [1, 2, 3])
    assert not agree("converged", "not converged")


def test_numbers_in_prose_are_compared_after_parsing():
    # one unit of the last printed digit: a value at a rounding boundary may print either way
    assert agree("A = 0.00286 at 1/z = 0.772", "A = 0.00287 at 1/z = 0.772")
    assert not agree("A = 0.00286 at 1/z = 0.772", "A = 0.00289 at 1/z = 0.772")
    assert agree("rate 1.78e-05", "rate 1.79e-05") and not agree("rate 1.78e-05", "rate 1.78e-04")
    assert not agree("20 rows left out", "21 rows left out")  # a count in prose: exact
    assert not agree("0.3 held", "0.3 free")  # the words exactly


def test_a_band_is_compared_to_a_fraction_of_its_own_error():
    stored = {"value": 3.42, "err": 0.1, "lo": 3.3, "hi": 3.5, "modes": [{"x": 3.4, "weight": 0.6}]}
    moved = {**stored, "lo": 3.34, "modes": [{"x": 3.43, "weight": 0.65}]}
    assert not agree(moved, stored)
    assert agree(moved, stored, band=0.5, absolute={"weight": 0.1})
    assert differences({**moved, "value": 3.43}, stored, band=0.5, absolute={"weight": 0.1}) == [
        "/value: 3.43 != 3.42 (relative tolerance 1e-06)"
    ]
    assert agree({**stored, "message": "other"}, stored, skip=("message",))


def test_a_record_says_where_it_was_computed():
    c = agreement.computed_with()
    assert set(c["versions"]) == {"numpy", "scipy", "pandas", "lammps"}
    assert c["versions"]["numpy"] and c["cpu"]["family"] in ("AVX-512", "AVX2", "baseline SIMD")
    note = agreement.provenance_note(None)
    assert note.startswith("stored numbers computed with unrecorded; this machine: ")
    assert c["cpu"]["family"] in note
