"""``python -m replicate [overrides]``: Hydra's main and the sweep callback.

``python -m replicate +exp=fig3`` is compose (:mod:`replicate.compose`), validate
(:mod:`replicate.jobs`), run and write (:mod:`replicate.run`). Every job of the command line is
composed first (:func:`precheck`), so that a mistake, Hydra-level ones included, ends with one
line and exit code 2; a plain run then runs at once, and everything else (``--help``,
``--cfg``, multirun) is Hydra's. The main job, ``python -m replicate.all``, is
:mod:`replicate.main_job`.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from pathlib import Path

import hydra
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException
from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from replicate import sweeps
from replicate.compose import CONFIG_MODULE, compose_overrides, explain, override_section, register_configs
from replicate.errors import ConfigError, report_errors, stopping
from replicate.jobs import hydra_job
from replicate.run import run

sweeps.watch_parent()  # in a sweep's worker (loky, submitit local): end with the sweep's process
# hydra.sweep.subdir: a portable job folder name from the job's overrides (replicate.sweeps).
OmegaConf.register_new_resolver("replicate_job_folder", sweeps.job_folder_name, replace=True)
# hydra.sweep.dir: the sweep's folder from the sweep's overrides, resolved once in the launching
# process and cached, as Hydra's ${now:...} is, so that every job (which sees only its own
# overrides) gets the same folder.
OmegaConf.register_new_resolver("replicate_sweep_folder", sweeps.sweep_folder_name, replace=True, use_cache=True)


def sweep_jobs(overrides: list[str]) -> list[list[str]]:
    """The overrides of every job of a multirun: the cartesian product of its ``key=a,b``
    sweeps, in the order of Hydra's basic sweeper.

    Raises:
        ConfigError: an override that does not parse, a sweep that is not a list of values
            (``interval``, which only an optimising sweeper can sample), or a value with an
            interpolation (the sweep's folder is named by its overrides: Hydra would resolve it).
    """
    try:
        parsed = OverridesParser.create().parse_overrides(overrides)
    except HydraException as exc:
        raise explain(exc, overrides) from None
    choices = {}
    for o in parsed:
        key, value = o.get_key_element(), o.input_line.partition("=")[2]
        if o.is_sweep_override() and not o.is_discrete_sweep():
            raise ConfigError(key, value, "a list a,b,c, choice(...) or range(...) in a sweep")
        if "${" in value and override_section(o.input_line) != "hydra":
            raise ConfigError(key, value, "a value without ${...} in a sweep (its folder is named by its overrides)")
        values = o.sweep_string_iterator() if o.is_sweep_override() else [o.get_value_element_as_str()]
        choices[key] = [f"{key}={value}" for value in values]
    return [list(job) for job in itertools.product(*choices.values())]


def composable_jobs(overrides: list[str], sweep_dir: Path, exclude: list[str]) -> list[list[str]]:
    """The jobs of a multirun whose configs compose; each other job is recorded as failed in the
    sweep's folder (its one line printed), as a job whose check fails records itself
    (:func:`replicate.sweeps.run_job`). ``exclude``: the keys its folder's name leaves out."""
    good = []
    for job in sweep_jobs(overrides):
        try:
            compose_overrides(job)
        except ConfigError as exc:
            print(f"error: job {' '.join(job)}: {exc}", file=sys.stderr)
            sweeps.record_job(sweep_dir, sweeps.job_folder_name(job, exclude), job, "failed", str(exc))
        else:
            good.append(job)
    return good


def precheck(argv) -> DictConfig | None:
    """Compose every job of the command line ``argv`` before Hydra runs it, so that a Hydra-level
    failure ends in one line and exit code 2 (Hydra itself prints several lines and exits 1).

    ``--help``, ``--cfg`` and multirun (``-m``, every job of the sweep) are checked the same way,
    a sweep refused only if none of its points composes (the others fail alone, in the sweep's
    index: :func:`composable_jobs`); a run that names its own config (``--config-dir``, ``--config-name``) is left to Hydra.

    Returns the composed config of a plain run (overrides only: none of Hydra's own keys, flags
    or ``${hydra:...}`` interpolations), which :func:`main` runs without composing it again
    through Hydra (with ``hydra.run.dir: .``, no output subdirectory and no logging, Hydra adds
    nothing to such a run); None for everything else.
    """

    def refuse(message):  # argparse would print its usage over several lines
        raise ConfigError("arguments", " ".join(argv), f"Hydra's command line ({message}; see --help)")

    parser = argparse.ArgumentParser(add_help=False, allow_abbrev=False)  # Hydra's, as --hydra-help lists it
    parser.error = refuse
    parser.add_argument("overrides", nargs="*")
    for flag in "--help -h,--hydra-help,--version,--resolve,--run -r,--multirun -m,--shell-completion -sc".split(","):
        parser.add_argument(*flag.split(), action="store_true")
    for option in "--package -p,--config-path -cp,--config-name -cn,--config-dir -cd,--experimental-rerun".split(","):
        parser.add_argument(*option.split())
    parser.add_argument("--cfg", "-c", choices=["job", "hydra", "all"])
    parser.add_argument(
        "--info", "-i", nargs="?", const="all", choices="all config defaults defaults-tree plugins searchpath".split()
    )
    args = parser.parse_args(argv)
    if args.shell_completion or args.config_path or args.config_dir or args.config_name or args.experimental_rerun:
        return None
    composed, failed = [], []
    for job in sweep_jobs(args.overrides) if args.multirun else [args.overrides]:
        try:
            composed.append(compose_overrides(job))
        except ConfigError as exc:  # in a sweep, a bad point fails alone (composable_jobs) unless all do
            failed.append(exc)
    if failed and not composed:
        raise failed[0]
    hydras = any(override_section(o) == "hydra" or "${hydra:" in o for o in args.overrides)
    flags = any(value for key, value in vars(args).items() if key != "overrides")
    return composed[0] if composed and not (hydras or flags) else None


def main(argv=None) -> None:
    """``python -m replicate [overrides]``: check the overrides, then run them (:func:`precheck`)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    saved = sys.argv
    with stopping("the run was stopped; no result is half written (each is the old set or the new)"):
        plain = report_errors(precheck, argv)
        sys.argv = [saved[0] if saved else "replicate", *argv]  # as Hydra's run: the recorded command
        try:
            if plain is not None:
                report_errors(run, plain)
            else:
                register_configs()
                hydra_main()
        finally:
            sys.argv = saved
            sweeps.drop_empty_jobs()  # an interrupted sweep's (Hydra makes a job's folder before it runs)


@hydra.main(config_path="pkg://" + CONFIG_MODULE, config_name="config", version_base="1.3")
def hydra_main(cfg: DictConfig) -> None:
    """Hydra's run of ``cfg``: a plain run, or a sweep's job, whose failure is recorded while the
    sweep goes on (:mod:`replicate.sweeps`)."""
    if (job := hydra_job()) is None:
        report_errors(run, cfg)
    else:  # (sweep folder, job folder, overrides)
        sweeps.run_job(run, cfg, *job)


class SweepCallback(Callback):
    """Hydra callback (conf/config.yaml, hydra.callbacks): marks the sweep's process, so its
    workers end with it, and at the end writes the sweep's index and exits non-zero if a job
    failed (replicate.sweeps)."""

    def on_multirun_start(self, config, **kwargs) -> None:
        from replicate.preflight import check_writable

        report_errors(check_writable, "hydra.sweep.dir", str(config.hydra.sweep.dir))  # before the launcher makes it
        self.since = time.time()
        sweeps.mark_parent(Path(str(config.hydra.sweep.dir)))

    def on_multirun_end(self, config, **kwargs) -> None:
        code = sweeps.finish_sweep(Path(str(config.hydra.sweep.dir)), self.since)
        if code:
            sys.exit(code)
