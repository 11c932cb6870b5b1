"""The command line: the only module that knows Hydra.

``python -m replicate +exp=fig3`` composes ``conf/config.yaml`` with ``conf/exp/fig3.yaml``,
builds the node and agent from plain keyword arguments, calls the experiment's function and
writes ``data/results/fig3/`` and ``paper/figures/fig3.png``. ``python -m replicate.all``
runs every experiment in turn. A user mistake ends with a one-line message and exit code 2.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from replicate import outputs
from replicate.agent import QLearning
from replicate.errors import ConfigError, RewardError, check_int
from replicate.models.body_node import BodyNode
from replicate.models.buoy import Buoy

CONFIG_PATH = "pkg://replicate.conf"
NODES = {"body": BodyNode, "buoy": Buoy}


def _experiments() -> dict:
    from functools import partial

    from replicate.experiments import body, buoy

    figures = {name: partial(buoy.run_buoy_figure, figure=name) for name in ("fig4", "fig5", "fig6", "fig7", "fig8")}
    return {"fig3": body.run_fig3, "table5": body.run_table5, "body_sensitivity": body.run_body_sensitivity, **figures,
            "learning_time": buoy.run_learning_time, "learning_time_sensitivity": buoy.run_sensitivity}


#: Experiments in the order ``python -m replicate.all`` runs them.
ORDER = ("fig3", "table5", "body_sensitivity", "fig4", "fig5", "fig6", "fig7", "fig8", "learning_time", "learning_time_sensitivity")


def build(cls, section, key: str, **extra):
    """``cls(**section)`` with the section's keys checked against the dataclass's fields."""
    values = OmegaConf.to_container(section, resolve=True) if isinstance(section, DictConfig) else dict(section)
    values.update(extra)
    names = {f.name for f in dataclasses.fields(cls) if f.init}
    for name in values:
        if name not in names:
            raise ConfigError(f"{key}.{name}", values[name], f"a key of {key}: {', '.join(sorted(names))}")
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}
    try:
        return cls(**values)
    except TypeError as exc:  # a value of the wrong type deep inside
        raise ConfigError(key, values, f"valid {cls.__name__} arguments ({exc})") from None


def build_node(cfg):
    section = OmegaConf.to_container(cfg.node, resolve=True)
    kind = section.pop("kind", None)
    if kind not in NODES:
        raise ConfigError("node.kind", kind, "one of " + ", ".join(NODES))
    return build(NODES[kind], section, "node")


def run(cfg: DictConfig) -> list[Path]:
    """Run the experiment named by ``cfg.experiment`` and write its artefacts."""
    import matplotlib

    if not _interactive():
        matplotlib.use("Agg")  # figures are written to files, never shown
    experiments = _experiments()
    name = cfg.get("experiment")
    if name not in experiments:
        raise ConfigError("experiment", name, "one of " + ", ".join(experiments) + " (choose with +exp=NAME)")
    seed = check_int("seed", cfg.seed, minimum=0)
    n_seeds = check_int("n_seeds", cfg.n_seeds, minimum=1)
    node = build_node(cfg)
    agent = build(QLearning, cfg.agent, "agent")
    rewards = OmegaConf.to_container(cfg.rewards, resolve=True) if cfg.get("rewards") is not None else []
    if not isinstance(rewards, list):
        rewards = [rewards]
    reward_params = OmegaConf.to_container(cfg.reward_params, resolve=True)
    options = cfg.get("options")
    options = OmegaConf.to_container(options, resolve=True) if options is not None else {}
    fix_environment = cfg.get("fix_environment", False)
    if not isinstance(fix_environment, bool):
        raise ConfigError("fix_environment", fix_environment, "true or false")

    start = time.perf_counter()
    try:
        result = experiments[name](node, agent, rewards, reward_params, seed, n_seeds,
                                   fix_environment=fix_environment, **options)
    except TypeError as exc:
        if "unexpected keyword" in str(exc):
            raise ConfigError("options", options, f"the options of {name} ({exc})") from None
        raise
    elapsed = time.perf_counter() - start

    results_dir = Path(cfg.paths.results) / name
    files = {f"{stem}.csv": table.to_csv(index=False, float_format="%.6g") for stem, table in result.tables.items()}
    files.update(result.texts)
    resolved = OmegaConf.to_container(cfg, resolve=True)
    files["metadata.json"] = outputs.dumps_json({
        "experiment": name,
        "config": resolved,
        "seeds": {"seed": seed, "n_seeds": n_seeds, "fix_environment": fix_environment,
                  "scheme": "run i, stream k (0 environment, 1 exploration): SeedSequence(seed, spawn_key=(i, k))"},
        "command": outputs.argv(),
        "compute_seconds": round(elapsed, 3),
        "environment": outputs.environment_metadata(),
        "summary": result.summary,
    })
    figures = {Path(cfg.paths.figures) / f"{fig_name}.png": outputs.figure_png(fig) for fig_name, fig in result.figures.items()}
    written = outputs.write_experiment(results_dir, files, figures)
    print(f"{name}: {n_seeds} seeds in {elapsed:.1f} s -> {results_dir}/" +
          "".join(f", {p}" for p in figures))
    return written


def _interactive() -> bool:
    return "ipykernel" in sys.modules


def report_errors(fn, *args):
    """Call ``fn``; turn a user mistake into one line on stderr and exit code 2."""
    try:
        return fn(*args)
    except (ConfigError, RewardError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)


def main() -> None:
    import hydra

    @hydra.main(config_path=CONFIG_PATH, config_name="config", version_base="1.3")
    def _main(cfg: DictConfig) -> None:
        report_errors(run, cfg)
    from replicate import report

    if Path("paper/README.md").exists() and Path(str(cfg.paths.results)).resolve() == Path("data/results").resolve():
        report.main(["paper/README.md", "data/results"])

    _main()


def compose_experiment(name: str, overrides=()) -> DictConfig:
    """The composed config of ``+exp=name`` with ``overrides``, as the command line builds it.

    For notebooks and scripts: ``run(compose_experiment("fig3", ["n_seeds=30"]))`` does what
    ``python -m replicate +exp=fig3 n_seeds=30`` does.
    """
    from hydra import compose, initialize_config_module

    with initialize_config_module("replicate.conf", version_base="1.3"):
        return compose("config", overrides=[f"+exp={name}", *overrides])


def main_all(argv=None) -> None:
    """Run every experiment (``python -m replicate.all [overrides ...]``)."""
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    overrides = list(sys.argv[1:] if argv is None else argv)
    for name in ORDER:
        try:
            cfg = compose_experiment(name, overrides)
        except (HydraException, OmegaConfBaseException) as exc:
            print(f"error: {exc}", file=sys.stderr)
            sys.exit(2)
        report_errors(run, cfg)
    from replicate import report

    if Path("paper/README.md").exists() and Path(str(cfg.paths.results)).resolve() == Path("data/results").resolve():
        report.main(["paper/README.md", "data/results"])
