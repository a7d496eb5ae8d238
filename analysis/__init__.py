"""Critical-scaling analysis of Bagnold rheology (Vagberg, Olsson & Teitel, PRE 93, 052902 (2016)).

Installed as the import package ``bagnold_analysis`` (the folder ``analysis/``; see pyproject.toml).
Reads the state-point table that ``bagnoldwf table`` writes (its columns: :mod:`.table.load`); never
imports lammps, h5py or bagnoldwf.

Modules: ``paper`` (the paper's published values), ``errors``, ``table`` (reading, validation),
``models`` (Eqs. 11/35, 18/36, 47), ``lsq`` (the one weighted least-squares core), ``selection``
(the iterated selection of note [39]), ``fit`` (starting values, the fit), ``result`` (FitResult
and its status fields), ``bootstrap`` (parametric bootstrap intervals), ``profile`` (the omega/z
profile), ``exponents`` (derived exponents), ``windows`` (the paper's default windows), ``scan``
(window scans and the drift verdict), ``rows`` (which rows a fit uses, with which errors),
``realisations`` (the realisation scatter), ``finite_size`` (L/xi and the finite-size rule),
``systematics`` (the spread over analysis choices), ``borrowed`` (omega/z from another fit),
``hardcore`` (Sec. V D laws), ``pressure_route`` (constant-pressure laws), ``figures``,
``figures_common``, ``figures_scan``, ``report_numbers``, ``report_markdown`` and ``report``
(``bagnold-analysis report``: its numbers, its markdown, its files), ``synthetic`` (seeded
validation tables), ``coverage`` (interval coverage study), ``console`` (the CLI's text and
progress) and ``cli`` (``bagnold-analysis``).
"""

import importlib

#: the public names and the module of each; loaded on first use (PEP 562), so that importing one
#: module, e.g. ``bagnold_analysis.paper`` from bagnoldwf's plans, costs no scipy or pandas
_PUBLIC = {
    "bootstrap_fit": "bootstrap",
    "AnalysisError": "errors",
    "derived_exponents": "exponents",
    "exponents_from_beta_y": "exponents",
    "FitResult": "fit",
    "fit_scaling": "fit",
    "fit_dilatancy": "hardcore",
    "fit_friction_phi": "hardcore",
    "fit_friction_rate": "hardcore",
    "hardcore_analysis": "hardcore",
    "ScanResult": "scan",
    "scan": "scan",
    "load_table": "table",
}


def __getattr__(name: str):
    if name in _PUBLIC:
        return getattr(importlib.import_module(f".{_PUBLIC[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "AnalysisError",
    "bootstrap_fit",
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
