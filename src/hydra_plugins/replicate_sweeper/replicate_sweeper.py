"""The sweeper of ``python -m replicate -m``: Hydra's basic sweep (every combination of the swept
values, launched as one batch), where each bad point fails alone.

Hydra's basic sweeper composes every point before it launches any, so one point that cannot be
composed (``n_seeds=5,abc``) stops the whole sweep, while a point whose value the package
rejects later (``seed=0,-1,2``) fails its job alone. Here a point that cannot be composed is
recorded as failed too (:func:`replicate.cli.composable_jobs`) and the others run: one rule for
every bad point. Hydra finds this class as a plugin (the ``hydra_plugins`` package);
``conf/config.yaml`` selects it (``hydra/sweeper: replicate``).
"""

from dataclasses import dataclass
from pathlib import Path

from hydra.core.config_store import ConfigStore
from hydra.core.plugins import Plugins
from hydra.plugins.sweeper import Sweeper
from omegaconf import OmegaConf


@dataclass
class ReplicateSweeperConf:
    _target_: str = "hydra_plugins.replicate_sweeper.replicate_sweeper.ReplicateSweeper"


ConfigStore.instance().store(group="hydra/sweeper", name="replicate", node=ReplicateSweeperConf, provider="replicate")


class ReplicateSweeper(Sweeper):
    """Every combination of the discrete sweeps, the points that compose launched in one batch."""

    def setup(self, *, hydra_context, task_function, config) -> None:
        self.hydra_context, self.config = hydra_context, config
        self.launcher = Plugins.instance().instantiate_launcher(
            hydra_context=hydra_context, task_function=task_function, config=config
        )

    def sweep(self, arguments: list[str]) -> list:
        from replicate.cli import composable_jobs

        sweep_dir = Path(str(self.config.hydra.sweep.dir))
        sweep_dir.mkdir(parents=True, exist_ok=True)
        OmegaConf.save(self.config, sweep_dir / "multirun.yaml")  # as Hydra's basic sweeper keeps it
        exclude = list(self.config.hydra.job.config.override_dirname.exclude_keys)
        jobs = composable_jobs(arguments, sweep_dir, exclude)
        results = self.launcher.launch(jobs, initial_job_idx=0) if jobs else []
        for result in results:
            _ = result.return_value  # a job that raised raises here, as in Hydra's basic sweeper
        return [results]
