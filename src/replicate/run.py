"""Run one experiment and write it: the resume check, the checks before computing, the
experiment's call (:func:`execute`, the one place an experiment function is called) and its
files (``data/results/<name>/``, ``paper/figures/<name>.png``), each folder replaced whole.

``run(cfg)`` is validate, resume check, checks, execute, write; each step is callable alone.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from omegaconf import DictConfig

from replicate import outputs, preflight, progress
from replicate.jobs import Job, validate

#: How every run's random streams are drawn (recorded in ``metadata.json``).
SEEDS = "run i, stream k (0 environment, 1 exploration): SeedSequence(seed, spawn_key=(i, k))"


def run(cfg: DictConfig) -> list[Path]:
    """Run the experiment named by ``cfg.experiment`` and write its artefacts; returns the files
    written ([] for a run skipped as complete)."""
    use_agg()
    job = validate(cfg)
    environment = outputs.environment_metadata()
    if already_done(job, environment):
        print(
            f"{job.name}: already complete in {job.results_dir}/ (same config and code), skipped; "
            "rerun with skip_completed=false"
        )
        return []
    check_before_running(job)
    if job.sweep is not None or labelled(job):  # not the experiment's own configuration
        said = "; ".join(
            f"{name}({', '.join(f'{k}={v!r}' for k, v in p.items())})" for name, p in received(job).items()
        )
        print(f"{job.name}: the rewards receive {said}")
    result, elapsed = execute(job)
    return write(job, result, elapsed, environment)


def labelled(job: Job) -> bool:
    """Whether the job writes a labelled folder (:func:`replicate.jobs.own_label`): its
    configuration is not the experiment's own."""
    return job.results_dir.name != job.name


def received(job: Job) -> dict:
    """``{reward: {parameter: value}}``: what each reward of the job takes, given for it or its own
    default (:meth:`replicate.rewards.Reward.parameter_values`); printed once before a run of
    another configuration than the experiment's own (a student's, a sweep's job) and recorded in
    every ``metadata.json``."""
    from replicate.rewards import get_reward

    quantities, params = job.spec.node.step_quantities, job.spec.reward_params
    return {r.name: r.parameter_values(quantities, params) for r in map(get_reward, job.spec.rewards)}


def use_agg() -> None:
    """Figures are written to files, never shown (outside a notebook's kernel)."""
    if "ipykernel" not in sys.modules:
        import matplotlib

        matplotlib.use("Agg")


def already_done(job: Job, environment: dict) -> bool:
    """Whether the job may be skipped: asked to skip completed runs, and its folder holds one."""
    return job.skip_completed and is_complete(job.results_dir, job.comparable, environment)


def is_complete(results_dir: Path, comparable: dict, environment: dict) -> bool:
    """Whether ``results_dir`` holds a finished run of the same config by the same code: every
    file of its manifest intact, the same package versions and source and config files
    (:func:`replicate.outputs.code_fingerprint`), the same comparable config."""
    if not outputs.verify_manifest(results_dir):
        return False
    try:
        meta = json.loads((Path(results_dir) / "metadata.json").read_text())
    except (OSError, ValueError):
        return False
    before = meta.get("environment", {})
    same_code = all(before.get(k) == environment.get(k) for k in ("packages", "code_sha256"))
    return same_code and meta.get("comparable_config") == json.loads(outputs.dumps_json(comparable))


def check_before_running(job: Job) -> None:
    """Fail before any computation (:mod:`replicate.preflight`): folders writable, the cache
    usable, the disk not full, the arrays within the available memory, the physics finite;
    then every reward tried on the node's states (:func:`replicate.validation.validate_rewards`)."""
    from replicate.validation import validate_rewards

    outputs.lock_timeout_s()  # a bad REPLICATE_LOCK_TIMEOUT_S is one line now, not after the compute
    need = preflight.check_run(job)  # first: non-finite physics is the node's key, not the reward's fault
    if need > preflight.GIB and job.resolved.get("progress") is None:
        job.show_progress = True  # a run of over 1 GiB is long: its progress shows unless progress=false
    spec = job.spec
    validate_rewards(spec.node, spec.rewards, spec.reward_params, allow_out_of_range=job.clip_rewards)


def execute(job: Job, **extra):
    """Run the job's experiment (with ``extra`` keyword arguments: ``part`` or ``parts``);
    returns (its ExperimentResult, compute seconds)."""
    from replicate.rewards import clipping

    start = time.perf_counter()
    experiment = job.experiment.load()
    with progress.enabled(job.show_progress), clipping(job.clip_rewards):
        result = experiment(job.spec, job.options, **job.experiment.keywords, **extra)
    return result, time.perf_counter() - start


def write(job: Job, result, elapsed: float, environment: dict) -> list[Path]:
    """Write the job's tables, texts, metadata and figures, each folder replaced whole."""
    files = {f"{stem}.csv": table.to_csv(index=False, float_format="%.6g") for stem, table in result.tables.items()}
    files.update(result.texts)
    spec = job.spec
    seeds = {"seed": spec.seed, "n_seeds": spec.n_seeds, "fix_environment": spec.fix_environment, "scheme": SEEDS}
    files["metadata.json"] = outputs.dumps_json(
        {
            "experiment": job.name,
            "config": job.resolved,
            "seeds": seeds,
            "command": list(sys.argv),
            "compute_seconds": round(elapsed, 3),
            "environment": environment,
            "comparable_config": job.comparable,
            "reward_params_received": received(job),
            "summary": result.summary,
        }
    )
    if job.sweep is not None:  # a job keeps the overrides it was run with (replicate.sweeps)
        files["overrides.json"] = outputs.dumps_json(list(map(str, job.sweep)))
    figures = {job.figures_dir / f"{fig_name}.png": outputs.figure_png(fig) for fig_name, fig in result.figures.items()}
    written = outputs.write_experiment(job.results_dir, files, figures)
    where = f"{job.results_dir}/" + "".join(f", {p}" for p in figures)
    if job.sweep is None and labelled(job):
        where += f" (not {job.name}'s own configuration: {job.results_dir.parent / job.name}/ untouched)"
    print(f"{job.name}: {job.spec.n_seeds} seeds in {elapsed:.1f} s -> {where}")
    return written
