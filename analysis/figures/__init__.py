"""The paper's figures as PNG files: results in, pictures out; the only part that imports
matplotlib, and it never fits.

``common`` (what every figure shares: rate labels, the marked phi_J, the paper's bands,
``FigureSkipped``), ``rheology`` (Figs. 1-3, 5, 8, 13-17), ``scans`` (the window-scan figures,
Figs. 4, 6, 7, 9-12), ``campaign`` (the campaign report's O_N/O_ref figure) and ``catalogue``
(``make_all``, and ``figures.json``: which fit each figure drew). The fits are chosen in
:mod:`bagnold_analysis.scaling.choices` and given to it.
"""
