"""The state-point table and what every fit takes from it, below the scaling fits and the laws.

``load`` reads and validates a table (once, at the edge: the CLI and the report's writer);
``realisations`` measures the realisation scatter from state points with two or more seeds;
``finite_size`` holds L, xi = A rate^(-1/z) and the rule L/xi >= c; ``row_rules`` says which rows
a fit uses and with which errors (unconverged errors out, the finite-size rule, the realisation
term). Imports only the ground (``paper``, ``errors``).
"""
