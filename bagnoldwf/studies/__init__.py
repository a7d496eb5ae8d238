"""Studies that run LAMMPS above the engine: the accuracy study (``accuracy``), the cross-check
against the numpy reference (``crosscheck``) and the cost model's calibration (``calibration``)."""
