"""Campaigns: plans of state points, the paper's protocol over a store, and where runs execute.

``plan`` (TOML <-> Plan), ``protocol`` (one state point, a rate chain, the one "done or locked"
rule, status), ``executors`` (a pool of spawned processes, Dask, runs at assigned ranks),
``slurm`` (the dask-jobqueue recipe), ``schedule`` (the list scheduler), ``costmodel`` and
``pricing`` (the machine's price list and the one pricer), ``pretend``, ``monitor``, ``sweep``,
``table`` (the analysis table of a store), ``propose`` (the planner), ``loop`` (the closed loop
over rates) and ``paperplan`` (the paper's own campaign as a plan).
"""
