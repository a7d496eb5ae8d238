"""The accuracy study: what time step, system size and run length cost against what they buy.

``study`` (the quantities, the bias model and the measured time-step study), ``recommend`` (a
finished study -> the cheapest settings within a target error), ``drive`` (running it within a
CPU budget) and ``report`` (accuracy.json and its figure).
"""
