"""The engine: the only package that imports lammps.

``runner`` executes a deck in a store.WorkFolder (embedded, or under mpiexec) and collects a
Result; ``plugin`` builds and caches the compiled pair style and integrator; ``mpi`` makes the
lammps wheel's libmpi.so.12 loadable and finds the mpich wheel's mpiexec.
"""
