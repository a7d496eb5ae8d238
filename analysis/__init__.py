"""Critical-scaling analysis of Bagnold rheology (Vagberg, Olsson & Teitel, PRE 93, 052902 (2016)).

Installed as the import package ``bagnold_analysis`` (the folder ``analysis/``; see pyproject.toml).
Reads the state-point table that ``bagnoldwf table`` writes (its columns: :mod:`.table.load`); never
imports lammps, h5py or bagnoldwf.

Subpackages, lowest first, each importing only those before it (tests/test_architecture.py):
the ground (``paper``: the paper's published values; ``errors``; ``lsq``: the one weighted
least-squares core; ``files``: the one atomic writer; ``agreement``: the one comparison of floats made on two machines), ``table``
(loading, realisations, finite size, the row rules), ``scaling`` (the scaling fits, their
intervals, scans and the analysis choices) beside ``laws`` (hard-core laws, the constant-pressure
route), ``validation`` (synthetic truths, coverage) beside ``figures`` (the only matplotlib),
``report`` (its numbers, its markdown, its one writer), then ``console`` (the CLI's text and
progress) and ``cli`` (``bagnold-analysis``).
"""

import importlib

#: the public names and the module of each; loaded on first use (PEP 562), so that importing one
#: module, e.g. ``bagnold_analysis.paper`` from bagnoldwf's plans, costs no scipy or pandas
_PUBLIC = {
    "bootstrap_fit": "scaling.bootstrap",
    "AnalysisError": "errors",
    "derived_exponents": "scaling.exponents",
    "exponents_from_beta_y": "scaling.exponents",
    "FitOptions": "scaling.options",
    "FitResult": "scaling.result",
    "fit_scaling": "scaling.fit",
    "fit_dilatancy": "laws.hardcore",
    "fit_friction_phi": "laws.hardcore",
    "fit_friction_rate": "laws.hardcore",
    "hardcore_analysis": "laws.hardcore",
    "ScanResult": "scaling.scan",
    "scan": "scaling.scan",
    "load_table": "table.load",
}


def __getattr__(name: str):
    if name in _PUBLIC:
        return getattr(importlib.import_module(f".{_PUBLIC[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "AnalysisError",
    "bootstrap_fit",
    "FitOptions",
    "FitResult",
    "ScanResult",
    "derived_exponents",
    "exponents_from_beta_y",
    "fit_dilatancy",
    "fit_friction_phi",
    "fit_friction_rate",
    "fit_scaling",
    "hardcore_analysis",
    "load_table",
    "scan",
]
