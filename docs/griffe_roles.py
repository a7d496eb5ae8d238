"""A griffe extension for the API reference: the docstrings are written for a reader of the
source, in Sphinx's roles and Python's notation, which Markdown misreads. Two rewrites, outside
inline code only:

* a role, :func:`.fit.fit_scaling` or :mod:`.cli`, becomes inline code with its target's name
  (``fit.fit_scaling``), not the role printed verbatim;
* a subscript, ``fit[q]['bounds']``, becomes inline code, not a Markdown reference link to a
  page named 'bounds' (which the build, warnings as errors, would refuse).
"""

from __future__ import annotations

import re

import griffe

ROLE = re.compile(r":(?:func|meth|mod|class|data|attr|exc|obj):`~?\.?([^`]+)`")
SUBSCRIPT = re.compile(r"\b([A-Za-z_][\w.]*(?:\[[^\]\s]+\])+)")
CODE = re.compile(r"(`+[^`]*`+)")  # inline code spans, left as they are


def markdown(text: str) -> str:
    """``text`` with the two rewrites of the module doc."""
    text = ROLE.sub(r"`\1`", text)
    parts = CODE.split(text)
    return "".join(p if i % 2 else SUBSCRIPT.sub(r"`\1`", p) for i, p in enumerate(parts))


class SphinxRoles(griffe.Extension):
    """Rewrite every docstring as :func:`markdown` says, as it is loaded."""

    def on_instance(self, *, obj, **kwargs) -> None:
        if obj.docstring is not None:
            obj.docstring.value = markdown(obj.docstring.value)
