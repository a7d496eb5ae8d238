"""``bagnold-analysis report``: a shipped campaign's figures and every number its REPORT.md quotes.

One call (:func:`write_report`) reads a state-point table and writes, into ``out``:

* ``numbers.json``: every number of the report (:func:`.report.numbers.compute_numbers`), each
  with the command that reproduces it;
* ``numbers.md``: the same numbers as a markdown block (:func:`.report.markdown.render_markdown`),
  which also replaces the text between :data:`BEGIN` and :data:`END` in ``REPORT.md`` if that
  file exists, and, with ``readme``, the README's Results table between :data:`README_BEGIN` and
  :data:`README_END` (:func:`.report.markdown.render_summary`);
* the figures of :func:`.figures.rheology.make_all` and a list of the paper's figures not drawn, and why;
* with ``compare`` (other campaigns' tables) or ``facts`` (a JSON file of the campaign's facts),
  the campaign part (:mod:`.report.campaign`) and its figure.

Every text file is written whole or not at all (:func:`.files.write_text_atomic`). The command line
(its options) is :mod:`.cli`'s.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from ..errors import AnalysisError
from ..files import write_text_atomic
from .campaign_numbers import campaign_numbers
from .markdown import render_markdown, render_summary
from .numbers import DEFAULT_BOOTSTRAP, compute_numbers

BEGIN = "<!-- numbers:begin -->"
END = "<!-- numbers:end -->"
README_BEGIN = "<!-- results:begin -->"  # the README's Results table (render_summary)
README_END = "<!-- results:end -->"


def replace_block(text: str, block: str, begin: str = BEGIN, end: str = END) -> str:
    """``text`` with everything between ``begin`` and ``end`` replaced by ``block``."""
    i, j = text.find(begin), text.find(end)
    if i < 0 or j < i:
        raise AnalysisError(f"the file needs the markers {begin} and {end}, in that order")
    return text[: i + len(begin)] + "\n" + block + text[j:]


def extract_block(text: str, begin: str = BEGIN, end: str = END) -> str:
    """What :func:`replace_block` put between ``begin`` and ``end``."""
    i, j = text.find(begin), text.find(end)
    if i < 0 or j < i:
        raise AnalysisError(f"no {begin} ... {end} block")
    return text[i + len(begin) + 1 : j]


def _replace_block_in(path: Path, block: str, begin: str = BEGIN, end: str = END) -> None:
    """Replace the block of the file ``path``, read just before the write (others edit it too)."""
    write_text_atomic(path, replace_block(path.read_text(encoding="utf-8"), block, begin, end))


def write_report(table_path, out, *, bootstrap=DEFAULT_BOOTSTRAP, seed=0, workers=None,
                 report: str | os.PathLike | None = None, table_arg=None,
                 readme: str | os.PathLike | None = None, fss=None, compare=(),
                 facts=None) -> dict:  # fmt: skip
    """Write figures, numbers.json, numbers.md and refresh REPORT.md's block (module doc);
    ``report`` is that REPORT.md (default: ``out/REPORT.md``, if it exists); the numbers are
    returned, with ``report_updated``."""
    if bootstrap and bootstrap < 2:
        raise AnalysisError(f"--bootstrap needs at least 2 replicas, got {bootstrap}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    nums = compute_numbers(table_path, table_arg=table_arg, bootstrap=bootstrap, seed=seed,
                           workers=workers, out=out, fss=fss)  # fmt: skip
    if compare or facts is not None:
        nums["campaign"] = campaign_numbers(table_path, nums["table"], nums, compare=compare,
                                            fss=fss, facts=facts, bootstrap=bootstrap, seed=seed,
                                            workers=workers, out=out)  # fmt: skip
        if nums["campaign"].get("figure"):
            nums["figures"].append(nums["campaign"]["figure"])
    for stale in set(out.glob("fig*.png")) - {out / f for f in nums["figures"]}:
        stale.unlink()  # a figure an earlier table drew and this one does not must not linger
    nums["readme"] = None if readme is None else Path(readme).name  # the header's command line
    write_text_atomic(out / "numbers.json", json.dumps(nums, indent=1, allow_nan=False) + "\n")
    block = render_markdown(nums)
    write_text_atomic(out / "numbers.md", block)
    rep = Path(report) if report is not None else out / "REPORT.md"
    nums["report_updated"] = False
    if rep.exists():
        _replace_block_in(rep, block)
        nums["report_updated"] = True
    if readme is not None:
        _replace_block_in(Path(readme), render_summary(nums), README_BEGIN, README_END)
    return nums
