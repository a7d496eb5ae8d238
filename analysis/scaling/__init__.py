"""The critical-scaling fits of p and sigma (Sec. V A, V B, App. B), above the table.

``models`` (the scaling forms, Eqs. 11/35, 18/36, 47), ``selection`` (the iterated |x| <= x_max
selection of note [39]), ``exponents`` (derived exponents and their errors), ``result``
(``FitResult`` and its status fields), ``bootstrap`` (parametric bootstrap intervals), ``profile``
(the chi2 profile along omega/z), ``borrowed_omega`` (a corrections fit that holds omega/z of
another fit), ``options`` (``FitOptions``: what the fits of a command share), ``fit`` (starting
values and ``fit_scaling``), ``scan`` (window scans and the one drift verdict), ``systematics``
(the spread over analysis choices) and ``choices`` (every analysis choice, made once: x_max, the
window grid, the headline rule, the fits the figures draw and mark, the phi_J the laws use, 1/z
of the finite-size study, the paper's default phi window, the collapse window). Never imports the laws
(:mod:`bagnold_analysis.laws`), which never import it.
"""
