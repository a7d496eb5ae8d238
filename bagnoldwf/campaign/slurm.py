"""The dask-jobqueue recipe for SLURM: one node per job, one Dask worker per node holding the
node's cores as the ``cores`` resource (a run at R ranks holds R of them), R-rank LAMMPS inside it.
The job script is generated here and checked in the tests, never submitted.
"""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass(frozen=True)
class SlurmRecipe:
    """One SLURM job per node: ``cores`` cores and ``memory`` of it, one Dask worker with the
    node's cores as its ``cores`` resource (a run at R ranks holds R of them), ``walltime``."""

    cores: int = 64
    memory: str = "128GB"
    walltime: str = "24:00:00"
    queue: str | None = None
    account: str | None = None
    python: str = "python"
    local_directory: str = "$TMPDIR"
    prologue: tuple[str, ...] = ()  #: shell lines before the worker starts (module load, venv)

    def kwargs(self) -> dict:
        """The dask_jobqueue.SLURMCluster keyword arguments of this recipe."""
        kw = {
            "cores": self.cores,
            "processes": 1,  # one worker per node: its threads start runs, LAMMPS has the cores
            "memory": self.memory,
            "walltime": self.walltime,
            "python": self.python,
            "local_directory": self.local_directory,
            "job_script_prologue": list(self.prologue),
            "job_extra_directives": ["--nodes=1", "--exclusive"],
            "worker_extra_args": ["--resources", f"cores={self.cores}"],
        }
        if self.queue:
            kw["queue"] = self.queue
        if self.account:
            kw["account"] = self.account
        return kw


def slurm_cluster(recipe: SlurmRecipe, **scheduler_options):
    """A dask_jobqueue.SLURMCluster of the recipe (its scheduler starts here; no job is submitted
    until ``cluster.scale(jobs=n)``). Needs the ``cluster`` extra (dask-jobqueue)."""
    from dask_jobqueue import SLURMCluster

    return SLURMCluster(**recipe.kwargs(), scheduler_options=scheduler_options or None)


def job_script(recipe: SlurmRecipe, host: str = "127.0.0.1") -> str:
    """The SLURM batch script of one worker job, as dask-jobqueue would submit it (a scheduler
    on ``host`` is started and closed to render it; nothing is submitted)."""
    cluster = slurm_cluster(recipe, host=host, dashboard_address=None)
    try:
        return cluster.job_script()
    finally:
        cluster.close()
