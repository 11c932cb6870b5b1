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

from replicate import outputs, preflight, progress, sweeps
from replicate.agent import QLearning
from replicate.errors import ConfigError, RewardError, check_int
from replicate.models.body_node import BodyNode
from replicate.models.buoy import Buoy

CONFIG_PATH = "pkg://replicate.conf"
sweeps.watch_parent()  # in a sweep's worker (loky, submitit local): end with the sweep's process
# hydra.sweep.subdir: a portable job folder name from the job's overrides (replicate.sweeps).
if not OmegaConf.has_resolver("replicate_job_folder"):
    OmegaConf.register_new_resolver("replicate_job_folder",
                                    lambda overrides, exclude=(): sweeps.job_folder_name(overrides, exclude))
NODES = {"body": BodyNode, "buoy": Buoy}


def _experiments() -> dict:
    from functools import partial

    from replicate.experiments import body, buoy, dqn

    figures = {name: partial(buoy.run_buoy_figure, figure=name) for name in ("fig4", "fig5", "fig6", "fig7", "fig8")}
    return {"fig3": body.run_fig3, "table5": body.run_table5, "body_sensitivity": body.run_body_sensitivity, **figures,
            "learning_time": buoy.run_learning_time, "learning_time_sensitivity": buoy.run_sensitivity,
            "dqn": dqn.run_dqn}


#: Experiments in the order ``python -m replicate.all`` runs them.
ORDER = ("fig3", "table5", "body_sensitivity", "fig4", "fig5", "fig6", "fig7", "fig8", "learning_time",
         "learning_time_sensitivity", "dqn")
#: Experiments that need an optional extra: name -> (module it needs, extra).
NEEDS = {"dqn": ("stable_baselines3", "rl")}


def _container(value, default):
    """A config value as plain Python (lists and dicts), ``default`` for null."""
    if value is None:
        return default
    return OmegaConf.to_container(value, resolve=True) if OmegaConf.is_config(value) else value


def check_rewards_fit_node(rewards, kind) -> None:
    """A paper reward made for one case study is refused on the other (R6 on the body node)."""
    from replicate.rewards import get_reward

    for spec in rewards:
        reward = get_reward(spec)
        if reward.node is not None and reward.node != kind:
            raise ConfigError("rewards", spec, f"rewards for the {kind} node: the paper's "
                              + ("R1-R5" if kind == "body" else "R6, R7") + " or your own")


def build(cls, section, key: str, **extra):
    """``cls(**section)`` with the section's keys checked against the dataclass's fields."""
    if section is None or (not OmegaConf.is_config(section) and not isinstance(section, dict)):
        raise ConfigError(key, section, f"a mapping of {cls.__name__} parameters")
    values = OmegaConf.to_container(section, resolve=True) if isinstance(section, DictConfig) else dict(section)
    values.update(extra)
    names = {f.name for f in dataclasses.fields(cls) if f.init}
    for name in values:
        if name not in names:
            raise ConfigError(f"{key}.{name}", values[name], f"a key of {key}: {', '.join(sorted(names))}")
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}
    try:
        return cls(**values)
    except (TypeError, ValueError, IndexError) as exc:  # a value of the wrong type or length deep inside
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(key, "...", f"valid {cls.__name__} arguments: {type(exc).__name__}: {exc}") from None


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
    rewards = _container(cfg.get("rewards"), [])
    if not isinstance(rewards, list):
        rewards = [rewards]
    check_rewards_fit_node(rewards, cfg.node.kind)
    reward_params = _container(cfg.get("reward_params"), {})
    options = _container(cfg.get("options"), {})
    if not isinstance(reward_params, dict) or not isinstance(options, dict):
        raise ConfigError("reward_params" if not isinstance(reward_params, dict) else "options",
                          reward_params if not isinstance(reward_params, dict) else options, "a mapping of keys to values")
    fix_environment = _flag(cfg, "fix_environment", False)
    show_progress = _flag(cfg, "progress", sys.stderr.isatty())
    results_dir, figures_dir, sweep = output_dirs(cfg, name)
    resolved = OmegaConf.to_container(cfg, resolve=True)
    comparable = {k: v for k, v in resolved.items() if k not in VOLATILE_KEYS}
    environment = outputs.environment_metadata()
    if _flag(cfg, "skip_completed", sweep) and is_complete(results_dir, comparable, environment):
        print(f"{name}: already complete in {results_dir}/ (same config and code), skipped; rerun with skip_completed=false")
        return []
    # --- preflight (replicate.preflight): fail before any computation -----------------------
    folders = [("hydra.sweep.dir" if sweep else "paths.results", results_dir, True),
               ("hydra.sweep.dir" if sweep else "paths.figures", figures_dir, False)]
    if getattr(node, "cache_dir", None) is not None:
        folders.append(("paths.cache", Path(node.cache_dir), False))
    preflight.check_run(name, node, rewards, reward_params, options, n_seeds, folders)

    start = time.perf_counter()
    try:
        with progress.enabled(show_progress):
            result = experiments[name](node, agent, rewards, reward_params, seed, n_seeds,
                                       fix_environment=fix_environment, **options)
    except TypeError as exc:
        if "unexpected keyword" in str(exc):
            raise ConfigError("options", options, f"the options of {name} ({exc})") from None
        raise
    elapsed = time.perf_counter() - start

    files = {f"{stem}.csv": table.to_csv(index=False, float_format="%.6g") for stem, table in result.tables.items()}
    files.update(result.texts)
    files["metadata.json"] = outputs.dumps_json({
        "experiment": name,
        "config": resolved,
        "seeds": {"seed": seed, "n_seeds": n_seeds, "fix_environment": fix_environment,
                  "scheme": "run i, stream k (0 environment, 1 exploration): SeedSequence(seed, spawn_key=(i, k))"},
        "command": outputs.argv(),
        "compute_seconds": round(elapsed, 3),
        "environment": environment,
        "comparable_config": comparable,
        "summary": result.summary,
    })
    if sweep:  # a job keeps the overrides it was run with (replicate.sweeps)
        files.update(sweeps.job_files(_hydra_job()[2]))
    figures = {figures_dir / f"{fig_name}.png": outputs.figure_png(fig) for fig_name, fig in result.figures.items()}
    written = outputs.write_experiment(results_dir, files, figures)
    print(f"{name}: {n_seeds} seeds in {elapsed:.1f} s -> {results_dir}/" +
          "".join(f", {p}" for p in figures))
    return written


#: Keys that do not change an experiment's numbers, ignored when recognising a completed run.
VOLATILE_KEYS = ("progress", "skip_completed", "paths")


def _flag(cfg, key: str, default: bool) -> bool:
    value = cfg.get(key)
    if value is None:
        return default
    if not isinstance(value, bool):
        raise ConfigError(key, value, "true, false or null (automatic)")
    return value


def output_dirs(cfg, name: str) -> tuple[Path, Path, bool]:
    """Where an experiment writes: ``data/results/<name>/`` and ``paper/figures/`` for a single
    run; in a Hydra multirun, every job writes both into its own sweep folder
    (``data/sweeps/<name>/<overrides>/``), so parallel jobs never share a file."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    if HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN:
        hc = HydraConfig.get()
        job_dir = Path(hc.sweep.dir) / str(hc.sweep.subdir)
        return job_dir, job_dir, True
    return Path(cfg.paths.results) / name, Path(cfg.paths.figures), False


def is_complete(results_dir: Path, comparable: dict, environment: dict) -> bool:
    """Whether ``results_dir`` holds a finished run of the same config by the same code.

    A run is finished once its folder exists (it is moved into place whole, so an interrupted
    run leaves none); "same code" means the same package versions and the same source and
    config files (:func:`replicate.outputs.code_fingerprint`).
    """
    import json

    if not outputs.verify_manifest(results_dir):  # every file listed, with its SHA-256
        return False
    path = Path(results_dir) / "metadata.json"
    if not path.exists():
        return False
    try:
        meta = json.loads(path.read_text())
    except (OSError, ValueError):
        return False
    before = meta.get("environment", {})
    same_code = (before.get("packages") == environment.get("packages")
                 and before.get("code_sha256") == environment.get("code_sha256"))
    return same_code and meta.get("comparable_config") == json.loads(outputs.dumps_json(comparable))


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
        job = _hydra_job()
        if job is None:
            report_errors(run, cfg)
        else:  # a sweep job: a failure is recorded and the sweep goes on (replicate.sweeps)
            sweep_dir, folder, overrides = job
            sweeps.run_job(run, cfg, sweep_dir=sweep_dir, folder=folder, overrides=overrides)

    _main()


def _hydra_job():
    """(sweep folder, job folder name, overrides) of the running multirun job, else None."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    if not (HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN):
        return None
    hc = HydraConfig.get()
    return Path(hc.sweep.dir), str(hc.sweep.subdir), list(hc.overrides.task)


class SweepCallback:
    """Hydra callback (conf/config.yaml, hydra.callbacks): marks the sweep's process, so its
    workers end with it, and at the end writes the sweep's index and exits non-zero if a job
    failed (replicate.sweeps)."""

    def __init__(self):
        self.since = time.time()

    def on_multirun_start(self, config, **kwargs) -> None:
        self.since = time.time()
        sweeps.mark_parent()

    def on_multirun_end(self, config, **kwargs) -> None:
        code = sweeps.finish_sweep(Path(str(config.hydra.sweep.dir)), self.since)
        if code:
            sys.exit(code)

    def __getattr__(self, name):  # every other hook of hydra.experimental.callback.Callback: nothing
        if name.startswith("on_"):
            return lambda *args, **kwargs: None
        raise AttributeError(name)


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

    import importlib.util

    overrides = list(sys.argv[1:] if argv is None else argv)
    for name in ORDER:
        if name in NEEDS and importlib.util.find_spec(NEEDS[name][0]) is None:
            print(f"{name}: skipped, it needs the optional extra [{NEEDS[name][1]}] (see README)")
            continue
        try:
            cfg = compose_experiment(name, overrides)
        except (HydraException, OmegaConfBaseException) as exc:
            print(f"error: {exc}", file=sys.stderr)
            sys.exit(2)
        report_errors(run, cfg)
    from replicate import report

    if Path("paper/README.md").exists() and Path(str(cfg.paths.results)).resolve() == Path("data/results").resolve():
        report.main(["paper/README.md", "data/results"])
