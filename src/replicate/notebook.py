"""What the notebooks share: run an experiment as the command line does, read back what it wrote,
and show it. Every notebook in ``notebooks/`` calls these, so a fix lands in one place.

    run = run_experiment("fig3", n_seeds=30, seed=0, root=Path(".."))
    run.table("summary")          # data/results/fig3/summary.csv
    run.figure()                  # paper/figures/fig3.png, displayed

:func:`show_buoy_figure` is the whole of a buoy figure's notebook (Figures 4-8). IPython is
imported only to display, so the rest works in any Python.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from replicate import paper


@dataclass
class Run:
    """An experiment's outputs under ``root``, as the command line wrote them.

    Attributes:
        name: the experiment (``fig3``, ...).
        root: the folder holding ``data/results/`` and ``paper/figures/``.
        metadata: ``metadata.json`` of the run (config, seeds, summary, environment).
    """

    name: str
    root: Path
    metadata: dict = field(repr=False)
    folder: str | None = None

    @property
    def results(self) -> Path:
        """``root/data/results/<name>``, or the run's own folder (``<name>-<label>``, its figure
        inside) where its configuration is not the experiment's own."""
        return self.root / "data" / "results" / (self.folder or self.name)

    @property
    def files(self) -> list[str]:
        """The names of the files the run wrote in :attr:`results`."""
        return sorted(p.name for p in self.results.iterdir())

    def table(self, stem: str) -> pd.DataFrame:
        """``<stem>.csv`` of the run, as a DataFrame."""
        return pd.read_csv(self.results / f"{stem}.csv")

    def text(self, name: str) -> str:
        """A text file of the run (``table5.md``)."""
        return (self.results / name).read_text()

    def figure(self, name: str | None = None):
        """``paper/figures/<name>.png`` (default: the experiment's own) as an IPython Image."""
        from IPython.display import Image

        folder = self.results if self.folder else self.root / "paper" / "figures"  # a run of its own: beside its tables
        return Image(filename=str(folder / f"{name or self.name}.png"))


#: Environment variable of overrides added to every :func:`run_experiment` of a process, as
#: shell words after the notebook's own: ``REPLICATE_OVERRIDES='node.days=3'`` runs a notebook's
#: experiments quickly (the tests run every notebook so), without editing it. The runs' seeds and
#: folders stay the notebook's (``REPLICATE_N_SEEDS``, ``REPLICATE_ROOT``): it may not set them.
OVERRIDES_ENV = "REPLICATE_OVERRIDES"
#: Top-level keys :data:`OVERRIDES_ENV` may not set.
_SET_BY_THE_NOTEBOOK = ("n_seeds", "seed", "paths")
#: Where a run's outputs go under its root.
PATHS = {"results": "data/results", "figures": "paper/figures", "cache": "data/cache"}


def run_experiment(name: str, n_seeds: int, seed: int, root, overrides=()) -> Run:
    """Exactly what ``python -m replicate +exp=<name> n_seeds=... seed=... [overrides]`` does,
    with every output (results, figures, cache) under ``root``.

    Args:
        name: the experiment, ``conf/exp/<name>.yaml``.
        n_seeds: runs per reward.
        seed: the experiment's seed.
        root: where ``data/results/``, ``paper/figures/`` and ``data/cache/`` are (the
            repository root for the replication's own results).
        overrides: further command-line overrides (``"options.tolerance=0.2"``); those of
            :data:`OVERRIDES_ENV` come after them.

    Raises:
        ConfigError: a wrong override, named; one from :data:`OVERRIDES_ENV` says so (and the
            variable may not set ``n_seeds``, ``seed`` or ``paths``).
    """
    import os
    import shlex

    from replicate.compose import compose_experiment, override_section, override_value
    from replicate.errors import ConfigError
    from replicate.run import run

    from_env = os.environ.get(OVERRIDES_ENV, "")
    try:
        extra = shlex.split(from_env)
    except ValueError as exc:
        raise ConfigError(OVERRIDES_ENV, from_env, f"overrides as shell words ({exc})") from None
    if any(override_section(word) in _SET_BY_THE_NOTEBOOK for word in extra):
        why = "(the notebook sets them: REPLICATE_N_SEEDS, its parameters cell, REPLICATE_ROOT)"
        raise ConfigError(OVERRIDES_ENV, from_env, "overrides of the experiment, without n_seeds, seed or paths " + why)
    root = Path(root)
    paths = [f"paths.{key}={root}/{where}" for key, where in PATHS.items()]
    try:  # a wrong value from the variable is named with it (run validates before anything runs)
        written = run(compose_experiment(name, [f"n_seeds={n_seeds}", f"seed={seed}", *paths, *overrides, *extra]))
    except ConfigError as exc:
        if override_value(extra, exc.key) is not None:
            exc.args = (f"{exc} (from {OVERRIDES_ENV}={from_env!r})",)
        raise
    folder = next(Path(p).parent for p in written if Path(p).name == "metadata.json")
    metadata = json.loads((folder / "metadata.json").read_text())
    return Run(name, root, metadata, folder=None if folder.name == name else folder.name)


#: Columns of the buoy figures' per-seed table, as shown.
BUOY_PER_SEED = (
    "run learning_time_days learned final_regret min_soc final_soc fraction_below_25 reached_critical_band mean_fs "
    "fs_battery_spearman alive"
).split()


def show_buoy_figure(name: str, n_seeds: int, seed: int, root, overrides=()) -> Run:
    """Run one of Figures 4-8 (:func:`run_experiment`) and show what it wrote: the per-seed
    table, the means over seeds with the headline numbers, the learned frequency per battery
    bin and the figure. Returns the :class:`Run`, for a closer look."""
    from IPython.display import Markdown, display

    run = run_experiment(name, n_seeds, seed, root, overrides)
    per_seed, summary = run.table("per_seed"), run.metadata["summary"]
    tolerance = (run.metadata["config"].get("options") or {}).get("tolerance", paper.LEARNING_TOLERANCE)
    critical = f"{paper.CRITICAL_SOC * 100:g} %"
    lt, low, high = summary["learning_time_days"]
    overview = [c for c in BUOY_PER_SEED if c not in ("run", "final_regret", "final_soc")]
    frequency = ["visits", "executed_fs", "final_greedy_fs", "optimal_fs"]
    shown = [
        "## Per seed: learning time, minimum battery level, critical band\n\n`learning_time_days` is when the greedy "
        f"policy comes within {tolerance * 100:g} % regret of value iteration for good (the deployment length if "
        f"never); `reached_critical_band` is whether the battery ever went below {critical}.",
        per_seed[BUOY_PER_SEED],
        "Over all seeds (means, and the headline numbers the run stored in `metadata.json`):",
        per_seed[overview].astype(float).agg(["mean", "median", "min", "max"]).T,
        f"Learning time {lt:.1f} days, 95 % CI [{low:.1f}, {high:.1f}], over {len(per_seed)} seeds; critical band "
        f"(< {critical}) reached by {summary['reached_critical_band_fraction']:.0%} of seeds.",
        "## Learned frequency per battery bin\n\nThe mean over seeds of the final greedy frequency Fs in each "
        "state-of-charge bin the seeds visited, beside the optimal policy's (value iteration on the model). A "
        "reward that preserves the battery should show Fs rising with the bin.",
        run.table("frequency_by_battery").groupby(["soc_low", "soc_high"])[frequency].mean(),
        f"## The saved figure (`{f'data/results/{run.folder}' if run.folder else 'paper/figures'}/{name}.png`)",
        run.figure(),
    ]
    with pd.option_context("display.precision", 3):
        for item in shown:
            display(Markdown(item) if isinstance(item, str) else item)
    return run
