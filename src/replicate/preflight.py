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

import dataclasses
import os
import shutil
import sys
from pathlib import Path

import numpy as np

from replicate.errors import ConfigError, env_number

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
    """At least :data:`MIN_FREE_BYTES` (or ``REPLICATE_MIN_FREE_MB``) free on the file system of
    ``folder``."""
    need_bytes = int(env_number("REPLICATE_MIN_FREE_MB", MIN_FREE_BYTES / 1024**2, "a number of MB >= 0") * 1024**2)
    base = _nearest_existing(Path(folder))
    try:
        free = shutil.disk_usage(base).free
    except OSError:
        return
    if free < need_bytes:
        raise ConfigError(
            key,
            str(folder),
            f"a folder with at least {need_bytes / 1024**2:.0f} MiB free ({free / 1024**2:.0f} MiB free on {base})",
        )


#: The cost model of :func:`estimate_bytes`, per experiment function: (MiB of the libraries a run
#: loads after the check, its tables and figures; times the simulation's arrays
#: (:func:`replicate.engine.estimate_memory_bytes`: environment, exploration draws, logs, policies),
#: for them and the analysis's copies of them; times one bootstrap matrix, N_RESAMPLES x n_seeds
#: float64 (:func:`replicate.stats.resample_counts`: the one being built, the cached ones, scipy's
#: BCa); KiB per decision, what does not grow with the seeds (a figure over the deployment)).
#: Fitted to the peak resident memory of runs, on the safe side where runs grow (many seeds or
#: decisions); tests/test_preflight.py checks every experiment against it.
COSTS = {
    "body:run_fig3": (130, 6.5, 3.6, 0),
    "body:run_table5": (105, 5, 1.5, 0),
    "body:run_body_sensitivity": (130, 13, 1.5, 0),
    "coursework:run_diagnose": (135, 2, 2.7, 56),
    "buoy:run_buoy_figure": (16, 2, 3.75, 230),
    "buoy:run_learning_time": (40, 2, 8.6, 24),
    "buoy:run_sensitivity": (44, 2, 8.6, 24),
    "coursework:run_buoy_rewards": (42, 2, 3.5, 25),
    "rho_sweep:run_rho_sweep": (42, 2, 12, 27),
    "reward_zoo:run_reward_zoo": (56, 2, 4, 20),
    "dqn:run_dqn": (330, 1, 4, 24),
}
#: MiB numba's compiler takes where the compiled engine runs (from AUTO_MIN_DECISIONS decisions x runs).
NUMBA_MIB = 160
#: Seeds at which the heap has grown to twice the bootstrap's arrays (glibc keeps the freed rows).
HEAP_SEEDS = 10_000


def estimate_bytes(experiment: str, node, n_arms: int, n_seeds: int) -> int:
    """Bytes a run of ``experiment`` (a name of :data:`~replicate.experiments.EXPERIMENTS`) on
    ``n_arms`` x ``n_seeds`` runs of ``node`` adds to this process at its peak (:data:`COSTS`)."""
    from replicate import engine, stats
    from replicate.experiments import EXPERIMENTS
    from replicate.models import solar_cache

    libraries, arrays, resamples, per_decision = COSTS[EXPERIMENTS[experiment].function]
    with solar_cache.read_only():  # the estimate samples an environment: a stored trace is read, none written
        sim = engine.estimate_memory_bytes(node, n_arms, n_seeds, record_policy=experiment.startswith("learning_time"))
    compiled = n_arms * n_seeds * node.n_steps >= engine.AUTO_MIN_DECISIONS
    fixed = (libraries + NUMBA_MIB * compiled) * 2**20 + per_decision * 1024 * node.n_steps
    return int(fixed + arrays * sim + resamples * stats.N_RESAMPLES * 8 * n_seeds * (1 + n_seeds / HEAP_SEEDS))


def check_memory(experiment: str, node, n_arms: int, n_seeds: int, available: int | None = None) -> int:
    """The run fits in memory (:func:`estimate_bytes` against ``available``, default psutil's), or
    one line suggesting the most ``n_seeds`` that fits; a run of over 1 GiB says what it needs.

    Returns:
        The estimated bytes.

    Raises:
        ConfigError: on ``n_seeds``, e.g. "n_seeds=10000000 needs about 25 GiB, 21 GiB
            available: use n_seeds<=8000000 or sweep over seed".
    """
    import psutil

    need = estimate_bytes(experiment, node, n_arms, n_seeds)
    available = int(psutil.virtual_memory().available) if available is None else available
    if need <= available:
        if need > GIB:
            print(
                f"{experiment}: n_seeds={n_seeds} needs about {need / GIB:.1f} GiB of {available / GIB:.1f} GiB available",
                file=sys.stderr,
            )
        return need
    fit, above = 0, n_seeds  # the most seeds that fit, by bisection: fit fits (0 trivially), above does not
    while above - fit > 1:
        mid = (fit + above) // 2
        fit, above = (mid, above) if estimate_bytes(experiment, node, n_arms, mid) <= available else (fit, mid)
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


def check_node_physics(node, rewards=(), reward_params=None, key: str = "node") -> None:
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
                f"{key}.{name}",
                getattr(node, name),
                f"a value for which the node's physics stays finite ({problem}; the default is {defaults[name]!r})",
            )
    names = ", ".join(f"{key}.{n}" for n in changed)
    raise ConfigError(
        names or key,
        [getattr(node, n) for n in changed],
        f"values for which the node's physics stays finite ({problem})",
    )


def check_run(experiment: str, node, rewards, reward_params, n_arms: int, n_seeds: int, folders) -> int:
    """Every preflight check of one run, before its computation.

    Args:
        experiment: the experiment's name (``learning_time*`` record the greedy policy).
        node, rewards, reward_params, n_seeds: as the experiment receives them.
        n_arms: the most arms the experiment simulates in one batch (:func:`batch_arms`).
        folders: ``(key, path, beside)`` of every output folder: results, figures, cache.

    Returns:
        The bytes the run needs (:func:`estimate_bytes`).
    """
    for key, folder, beside in folders:
        check_writable(key, folder, beside=beside)
    check_disk(*folders[0][:2])  # results first
    need = check_memory(experiment, node, max(int(n_arms), 1), n_seeds)
    check_node_physics(node, rewards, reward_params)
    return need


def batch_arms(experiment, rewards, reward_params, options) -> int:
    """The most arms ``experiment`` (its function) simulates in one batch: what its
    ``batch_arms(rewards, reward_params, options)`` says, else one per reward."""
    count = getattr(experiment, "batch_arms", None)
    return max(len(rewards), 1) if count is None else int(count(rewards, reward_params, options))
