"""The analysis checked against known truths, above the fits.

``synthetic`` (seeded state-point tables from a known scaling function) and ``coverage`` (how
often the bootstrap intervals cover that truth).
"""
