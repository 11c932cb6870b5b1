"""Checks made before any computation, so a run that cannot finish stops at once.

Each failure is one :class:`~replicate.errors.ConfigError` naming the key or path, the value
and what is needed (the command line prints it on one line and exits with code 2):

- :func:`check_writable`: the output folders (results, figures, cache) can be created and
  written, and no path component is a file;
- :func:`check_memory`: the run fits in the available memory (:func:`estimate_bytes` against
  ``psutil``'s available memory), with a smaller ``n_seeds`` or a sweep over ``seed`` suggested
  otherwise;
- :func:`check_disk`: a quick check of free disk space where results go;
- :func:`check_node_physics`: the node's step quantities are finite on its probe, and the
  rewards finite on them, blaming the node key that makes them non-finite (for example
  ``node.capacity_mah=1e308``) rather than the reward.
"""

from __future__ import annotations

import bisect
import dataclasses
import os
import shutil
import sys
from pathlib import Path

import numpy as np

from replicate.errors import ConfigError

GIB = 1024**3
#: Free disk space a run needs where it writes, at least (tables, metadata and a figure).
MIN_FREE_BYTES = 64 * 1024**2


def _nearest_existing(path: Path) -> Path:
    path = Path(os.path.abspath(path))
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def check_writable(key: str, folder, beside: bool = False) -> None:
    """``folder`` exists as a writable directory or can be created (nothing is left on disk).

    Args:
        key: the config key that sets it, e.g. ``paths.results``.
        folder: the folder the run will write into.
        beside: the run also writes beside ``folder`` (its lock and staging folders), so its parent
            must be writable too.

    Raises:
        ConfigError: a component of the path is a file, or the folder is not writable.
    """
    folder = Path(os.path.abspath(folder))
    base = _nearest_existing(folder)
    if not base.is_dir():
        raise ConfigError(key, str(folder), f"a folder, but {base} is a file")
    below = base / folder.relative_to(base).parts[0] if folder != base else base
    if below.is_symlink() and not below.exists():
        raise ConfigError(
            key, str(folder), f"a folder, but {below} is a symbolic link to nowhere (a loop or a missing target)"
        )
    for where in [base] + ([base.parent] if beside and base == folder else []):
        probe = where / f".replicate-probe-{os.getpid()}.tmp"
        try:
            os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
        except OSError as exc:
            reason = os.strerror(exc.errno) if exc.errno else str(exc)
            raise ConfigError(key, str(folder), f"a writable folder ({where}: {reason})") from None
        os.unlink(probe)


def check_disk(key: str, folder) -> None:
    """At least :data:`MIN_FREE_BYTES` free on the file system of ``folder``."""
    base = _nearest_existing(Path(folder))
    try:
        free = shutil.disk_usage(base).free
    except OSError:
        return
    if free < MIN_FREE_BYTES:
        raise ConfigError(
            key,
            str(folder),
            f"a folder with at least {MIN_FREE_BYTES / 1024**2:.0f} MiB free ({free / 1024**2:.0f} MiB free on {base})",
        )


#: The cost model of :func:`estimate_bytes`, per experiment function: (MiB of the libraries a run
#: loads after the check (pandas, scipy, matplotlib, the experiment's modules), measured on small
#: runs, where the arrays weigh nothing (per node ``optimum`` where the node changes them: the
#: buoy's check loads most of them); on how many runs it computes the reward optimum
#: (:func:`optimum_bytes`): ``"n_seeds"`` (Figure 3's oracle, on the simulation's runs),
#: ``"default"`` (:data:`replicate.diagnosis.OPTIMA`'s), None (none); what it keeps to its end:
#: None (its simulation), ``"capacities_ah"`` (the simulation of each battery), ``"tables"`` (the
#: per-seed tables alone: the simulation is freed before the analysis), ``"variations"`` (the
#: per-seed tables of each case)). tests/test_preflight.py checks every experiment.
COSTS = {
    "body:run_fig3": (125, "n_seeds", None),
    "body:run_table5": (105, None, "tables"),
    "body:run_body_sensitivity": (125, None, "variations"),
    "coursework:run_diagnose": ({"immediate": 130, "value_iteration": 15}, "default", None),
    "buoy:run_buoy_figure": (17, "default", None),
    "buoy:run_learning_time": (16, "default", "capacities_ah"),
    "buoy:run_sensitivity": (20, "default", "capacities_ah"),
    "coursework:run_buoy_rewards": (18, "default", "capacities_ah"),
    "rho_sweep:run_rho_sweep": (18, "default", "capacities_ah"),
    "reward_zoo:run_reward_zoo": (30, "default", None),
    "dqn:run_dqn": (330, "default", None),
}
#: MiB numba takes where a compiled path runs: the kernels loaded from its cache, or compiled
#: where :func:`replicate.precompile.done` says the cache is cold.
NUMBA_MIB = {"loaded": 105, "compiled": 185}
#: (N_RESAMPLES, n_seeds) arrays one bootstrap holds at once (:func:`replicate.stats.resample_counts`:
#: the resample indices, the rows of counts, the stacked counts and their float copy).
BOOTSTRAP_COPIES = 4
#: (N_RESAMPLES, n_seeds) arrays the paired bootstrap of the Kaplan-Meier median reduction holds at
#: once (:func:`replicate.censored.median_reduction`: four resampled arrays and the medians' work;
#: 7.1 traced from 20 to 400 runs), on a value-iteration node, whose learning times it compares.
KM_BOOTSTRAP_COPIES = 8
#: Bytes of a row of a per-seed table (about 13 columns of 8 bytes and the labels), one per run,
#: arm and state.
ROW_BYTES = 200


def _traced_peak(compute) -> int:
    """Bytes ``compute()`` allocates at its peak above what it starts with (tracemalloc, which
    numpy's buffers report to)."""
    import tracemalloc

    started = not tracemalloc.is_tracing()
    if started:
        tracemalloc.start()
    tracemalloc.reset_peak()
    start = tracemalloc.get_traced_memory()[0]
    compute()
    peak = tracemalloc.get_traced_memory()[1] - start
    if started:
        tracemalloc.stop()
    return peak


def optimum_bytes(node, arms, n_runs: int) -> int:
    """Bytes the node's reward optimum allocates at its peak on ``n_runs`` environments: every
    action replayed at every step of every run (``"immediate"``, runs x T x A, one arm at a time:
    the node's step, which outweighs a reward's arrays) or the planner's grid (``"value_iteration"``,
    weathers x T x charges x A, :func:`replicate.planning.estimate_models` with ``arms``, on numpy).
    Measured on one and two environments of a day; every array is per environment and decision."""
    from replicate import planning

    day = dataclasses.replace(node, days=min(node.days, 1))

    def peak(n: int) -> int:
        if day.optimum == "immediate":
            env, rows = day.sample_environment(0, np.arange(n)), np.arange(n)[:, None, None]
            charge = np.broadcast_to(day.battery.initial_charge(n)[:, None, None], (n, day.n_steps, 1))
            t, action = np.arange(day.n_steps)[None, :, None], np.arange(day.n_actions)[None, None, :]
            return _traced_peak(lambda: day.step(env, t, action, charge, rows))
        env, soc = day.sample_environment(0, np.arange(10**6, 10**6 + n)), planning.charge_grid(day)
        return _traced_peak(lambda: planning._estimate_numpy(day, arms, env, soc, n))

    one = peak(1)
    return int(one + (n_runs * node.n_steps / day.n_steps - 1) * (peak(2) - one))


def estimate_bytes(job, n_seeds: int | None = None) -> int:
    """Bytes a run of ``job`` (a :class:`~replicate.jobs.Job`; with ``n_seeds`` instead of its
    own if given) adds to this process at its peak, by :data:`COSTS`: the libraries it loads
    (numba's where a compiled path runs); the simulation's arrays
    (:func:`replicate.engine.estimate_memory_bytes`, kept through the analysis) and per-seed tables,
    for every batch it keeps (its options), with the learning time's regrets on a value-iteration
    node; the larger of the reward optimum's arrays (:func:`optimum_bytes`, with the paper's
    rewards among the job's: no user code runs before the run) and one bootstrap's
    (:data:`BOOTSTRAP_COPIES`). The most arms of one batch are :func:`batch_arms`'."""
    import importlib.util

    from replicate import diagnosis, engine, planning, precompile, stats
    from replicate.analysis.arms import make_arms
    from replicate.models import solar_cache
    from replicate.rewards import REWARDS

    spec, options = job.spec, job.options
    node, n_seeds = spec.node, spec.n_seeds if n_seeds is None else n_seeds
    n_arms = max(batch_arms(job.experiment.load(), spec.rewards, spec.reward_params, options), 1)
    libraries, optimum, kept = COSTS[job.experiment.function]
    libraries = libraries[node.optimum] if isinstance(libraries, dict) else libraries  # by node, where they differ
    batches = 1
    if kept in ("capacities_ah", "variations"):
        from replicate.experiments.body import sensitivity_cases

        batches = len(sensitivity_cases(options.variations) if kept == "variations" else getattr(options, kept))
    n_runs = {"n_seeds": n_seeds, "default": diagnosis.OPTIMA[node.optimum][1], None: 0}[optimum]
    paper = [r for r in spec.rewards if isinstance(r, str) and getattr(REWARDS.get(r.lower()), "equation", None)]
    arms = make_arms(paper, spec.reward_params) if paper else []
    # what each batch rents towards numba (compile_cost.pays): its simulation, and its planner's grid
    rent = n_arms * n_seeds * node.n_steps / engine.AUTO_MIN_DECISIONS
    if node.optimum == "value_iteration":
        grid = n_runs * node.n_steps * node.n_actions * n_arms * planning.charge_grid(node).size  # estimate_models'
        rent += grid / planning.PLANNER_MIN_WORK
    has_numba = importlib.util.find_spec("numba") is not None
    with solar_cache.read_only():  # the estimate samples environments: a stored trace is read, none written
        sim = engine.estimate_memory_bytes(node, n_arms, n_seeds, record_policy=node.optimum == "value_iteration")
        optimum = optimum_bytes(node, arms, n_runs) if n_runs else 0
    tables = batches * n_arms * n_seeds * node.n_states * ROW_BYTES
    analysis = BOOTSTRAP_COPIES * stats.N_RESAMPLES * 8 * n_seeds
    if node.optimum == "value_iteration":  # the learning time: each run's regret kept, one arm's (B, T, S)
        # losses, and the paired bootstrap of the median reduction
        tables += batches * n_arms * n_seeds * node.n_steps * 8
        analysis = max(analysis, 2 * n_seeds * node.n_steps * node.n_states * 8)
        analysis = max(analysis, KM_BOOTSTRAP_COPIES * stats.N_RESAMPLES * 8 * n_seeds)
    held = {None: 1, "capacities_ah": batches}.get(kept, 0)  # the simulations alive through the analysis

    def peak(numba: bool) -> int:  # with numba loaded (its planner then compiled) or not
        mib = libraries + (NUMBA_MIB["loaded" if precompile.done() else "compiled"] if numba else 0)
        planner = 0 if numba and node.optimum == "value_iteration" else optimum
        return int(mib * 2**20 + tables + max(sim, held * sim + max(analysis, planner)))

    if not has_numba or batches * rent < 1:
        return peak(False)
    return peak(True) if rent >= 1 else max(peak(False), peak(True))  # numba from the first batch, or a later one


def check_memory(job) -> int:
    """The run of ``job`` fits in memory (:func:`estimate_bytes` against psutil's available
    memory), or one line suggesting the most ``n_seeds`` that fits; a run of over 1 GiB says
    what it needs.

    Returns:
        The estimated bytes.

    Raises:
        ConfigError: on ``n_seeds``, e.g. "n_seeds=10000000 needs about 25 GiB, 21 GiB
            available: use n_seeds<=8000000 or sweep over seed".
    """
    import psutil

    n_seeds, need = job.spec.n_seeds, estimate_bytes(job)
    available = int(psutil.virtual_memory().available)
    if need <= available:
        if need > GIB:
            print(
                f"{job.name}: n_seeds={n_seeds} needs about {need / GIB:.1f} GiB of {available / GIB:.1f} GiB available",
                file=sys.stderr,
            )
        return need
    # the most seeds that fit (the estimate grows with the seeds)
    fit = bisect.bisect_left(range(1, n_seeds), True, key=lambda n: estimate_bytes(job, n) > available)
    hint = (
        f"use n_seeds<={fit} or sweep over seed (python -m replicate -m ... seed=0,1,2 n_seeds={fit})"
        if fit >= 1
        else "a machine with more memory or a shorter node.days"
    )
    raise ConfigError(
        "n_seeds",
        n_seeds,
        f"a batch that fits in memory: n_seeds={n_seeds} needs about "
        f"{need / GIB:.1f} GiB, {available / GIB:.1f} GiB available; {hint}",
    )


def _problem(node, rewards, reward_params) -> str | None:
    """What is non-finite on ``node``'s probe (:func:`replicate.validation.probe_quantities`)
    and in its rewards there, else None."""
    from replicate.errors import NonFiniteReward
    from replicate.rewards import get_reward
    from replicate.validation import check_reward, probe_quantities

    with np.errstate(all="ignore"):
        try:
            quantities = probe_quantities(node)
        except (FloatingPointError, OverflowError, ZeroDivisionError) as exc:
            return f"its step fails ({type(exc).__name__})"
        bad = [k for k, v in quantities.items() if not np.isfinite(np.asarray(v, dtype=float)).all()]
        if bad:
            return "its step gives non-finite " + ", ".join(bad)
        for spec in rewards:
            try:
                check_reward(spec, quantities, reward_params, allow_out_of_range=True)
            except NonFiniteReward:
                return f"reward {get_reward(spec).name} gives non-finite values on its quantities"
            except Exception:  # noqa: BLE001 - a reward's other errors are the reward check's to report
                continue
    return None


def check_node_physics(node, rewards=(), reward_params=None) -> None:
    """The node's step quantities (and the rewards on them) are finite on its probe.

    If they are not, but are with the node's default parameters, the parameter whose default
    restores finiteness is named (``node.capacity_mah``, ``node.voltage_v``, a harvest key ...);
    a reward that is non-finite with the default node too is left to the reward check
    (:func:`replicate.validation.check_reward`), which names the reward.

    Raises:
        ConfigError: on the node key to blame.
    """
    problem = _problem(node, rewards, reward_params)
    if problem is None:
        return
    defaults = {  # the probe runs one day without a cache, whatever these are
        f.name: f.default
        for f in dataclasses.fields(node)
        if f.init and f.default is not dataclasses.MISSING and f.name not in ("days", "cache_dir")
    }
    changed = [name for name, default in defaults.items() if getattr(node, name) != default]

    def finite_with(**values) -> bool:
        try:
            return _problem(dataclasses.replace(node, **values), rewards, reward_params) is None
        except (ValueError, TypeError):  # the defaults do not fit the other values: no verdict
            return False

    if not finite_with(**{name: defaults[name] for name in changed}):
        return  # not the node's parameters: the reward check names the reward
    for name in changed:
        if finite_with(**{name: defaults[name]}):
            raise ConfigError(
                f"node.{name}",
                getattr(node, name),
                f"a value for which the node's physics stays finite ({problem}; the default is {defaults[name]!r})",
            )
    raise ConfigError(
        ", ".join(f"node.{n}" for n in changed),
        [getattr(node, n) for n in changed],
        f"values for which the node's physics stays finite ({problem})",
    )


def check_run(job) -> int:
    """Every preflight check of the run of ``job`` (a :class:`~replicate.jobs.Job`), before its
    computation: its folders (results, figures, cache) writable, the disk, the node's physics
    (before the estimate, which steps the node), the memory.

    Returns:
        The bytes the run needs (:func:`estimate_bytes`).
    """
    where = ("hydra.sweep.dir",) * 2 if job.sweep is not None else ("paths.results", "paths.figures")
    check_writable(where[0], job.results_dir, beside=True)
    check_writable(where[1], job.figures_dir)
    if job.spec.node.cache_dir is not None:
        check_writable("paths.cache", job.spec.node.cache_dir)
    check_disk(where[0], job.results_dir)
    check_node_physics(job.spec.node, job.spec.rewards, job.spec.reward_params)
    return check_memory(job)


def batch_arms(experiment, rewards, reward_params, options) -> int:
    """The most arms ``experiment`` (its function) simulates in one batch: what its
    ``batch_arms(rewards, reward_params, options)`` says, else one per reward."""
    count = getattr(experiment, "batch_arms", None)
    return max(len(rewards), 1) if count is None else int(count(rewards, reward_params, options))
