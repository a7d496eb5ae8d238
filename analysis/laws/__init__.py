"""The constitutive laws beside the scaling fits, above the table (Sec. III C, V C, V D).

``hardcore`` (the hard-core dilatancy and friction laws, Figs. 14-16) and ``pressure_route``
(the same laws from constant-pressure runs, Eqs. 25, 26). Never imports the scaling fits
(:mod:`bagnold_analysis.scaling`), which never import it: the phi_J a law uses is given to it.
"""
