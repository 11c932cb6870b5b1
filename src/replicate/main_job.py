"""The main job, ``python -m replicate.all [--jobs N] [overrides ...]``: every experiment of
:data:`replicate.experiments.EXPERIMENTS`, in a pool of worker processes, then the report.

Every config is composed and validated first, so that a mistake stops the command before
anything runs. The experiments then run in ``--jobs`` spawned workers (default: the cores this
process may use), the longest first; an experiment that can share its work (``split``) is cut
into one part per worker and written here from its parts. Each experiment draws from its own
seeds and writes its own folder, so the numbers depend neither on the number of workers nor on
the order. Ctrl-C and SIGTERM stop the workers with one line; an interrupted write is finished
or undone at the next start (:mod:`replicate.outputs`).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import sys
import time
from pathlib import Path

from replicate import outputs, sweeps
from replicate.compose import compose_experiment, override_section
from replicate.errors import ConfigError, RewardError, report_errors, stopping
from replicate.experiments import EXPERIMENTS
from replicate.jobs import VOLATILE_KEYS, comparable_config, own_config, validate
from replicate.run import already_done, check_before_running, execute, run, use_agg, write

STOPPED = "the workers were stopped; an interrupted write is undone at the next start"


def parse_jobs(argv: list[str]) -> tuple[int | None, list[str]]:
    """``--jobs N`` (or ``--jobs=N``) taken out of ``argv``: (N or None, the other arguments)."""
    parser = argparse.ArgumentParser(
        prog="python -m replicate.all",
        usage="%(prog)s [--jobs N] [override ...]",
        description="Run every experiment (conf/exp/), then regenerate paper/README.md from data/results/. "
        "Overrides (key=value, as for python -m replicate) apply to every experiment.",
        allow_abbrev=False,
    )
    parser.add_argument(
        "--jobs", nargs="?", const="", help="worker processes (default: the cores this process may use)"
    )
    args, rest = parser.parse_known_args(argv)
    if args.jobs is not None and not (args.jobs.strip().isdigit() and int(args.jobs) >= 1):
        raise ConfigError("--jobs", args.jobs, "a positive integer (the worker processes; default: the cores)")
    return None if args.jobs is None else int(args.jobs), rest


def main_all(argv=None) -> None:
    """``python -m replicate.all``: compose and check every experiment, run them, then the report."""
    argv = list(sys.argv[1:] if argv is None else argv)
    jobs, overrides = report_errors(parse_jobs, argv)
    if jobs is None:  # the cores this process may use
        jobs = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    started = time.perf_counter()
    wanted = [name for name, experiment in EXPERIMENTS.items() if experiment.available()]

    # While the workers start and the configs are composed, Ctrl-C and SIGTERM wait for the end
    # of the step they arrive in (a fraction of a second): a signal inside Hydra's composition or
    # a worker's start-up would leave either half done (a wrong one-line error, a worker's
    # traceback) instead of the interrupted run's one line.
    pending = []
    workers = min(jobs, len(wanted))
    pool, configs = None, {}
    with stopping(STOPPED) as stop:
        signal.signal(signal.SIGTERM, lambda signum, frame: pending.append(signum))
        previous_int = signal.signal(signal.SIGINT, lambda signum, frame: pending.append(signum))

        def deliver():
            if pending and pending[0] == signal.SIGINT:
                raise KeyboardInterrupt
            if pending:
                stop(pending[0], None)

        try:
            pool = start_pool(workers) if workers > 1 else None  # the workers import while the configs compose
            for name in wanted:
                deliver()
                # one line per experiment: no progress bars from the workers, unless asked (progress=true)
                configs[name] = report_errors(compose_experiment, name, ["progress=false", *overrides])
                if all(override_section(o) in VOLATILE_KEYS for o in overrides):  # the experiment's own
                    own_config(name, comparable_config(configs[name]))  # configuration: not composed again
                report_errors(validate, configs[name])
            signal.signal(signal.SIGTERM, stop)
            signal.signal(signal.SIGINT, signal.default_int_handler)  # Ctrl-C: KeyboardInterrupt, below
            deliver()  # one that arrived in the last step
            for name, experiment in EXPERIMENTS.items():  # after the checks: a mistake is the first line
                if not experiment.available():
                    print(f"{name}: skipped, it needs the optional extra [{experiment.needs[1]}] (see README)")
            if not configs:
                return
            results = Path(str(next(iter(configs.values())).paths.results))
            wants_report = Path("paper/README.md").exists() and results.resolve() == Path("data/results").resolve()
            blocks = []  # the report's seed-block statuses, made in the workers while the parent makes the rest
            if pool is None:
                from replicate import compile_cost

                compile_cost.warm_up()  # every experiment: the compiled paths pay from the first
                for cfg in configs.values():
                    report_errors(run, cfg)
            else:
                run_parallel(pool, longest_first(list(configs), results), configs, workers)
                blocks = [pool.submit(block_statuses_of, str(results), k) for k in range(2)] if wants_report else []
                pool.shutdown(wait=False)  # the workers end once these are done, while the report is made
            print(f"all {len(configs)} experiments in {time.perf_counter() - started:.0f} s ({jobs} worker(s))")
            if wants_report:
                from replicate import report

                def by_block() -> dict:
                    return {claim: [b.result()[claim][0] for b in blocks] for claim in blocks[0].result()}

                report.main(["paper/README.md", "data/results"], by_block if blocks else None)
            if pool is not None:
                pool.shutdown(wait=True)
                pool = None
        finally:
            if pool is not None:  # a mistake, Ctrl-C, SIGTERM or a worker that died: stop the others now
                stop_pool(pool)
            signal.signal(signal.SIGINT, previous_int)


def longest_first(names: list[str], results: Path) -> list[str]:
    """``names`` ordered by the compute time their last run recorded (``metadata.json`` under
    ``results``, else the committed one under ``data/results``), the longest first, so that the
    workers end together; unknown ones keep their place after."""

    def last_seconds(name: str) -> float:
        for folder in (results, Path("data/results")):
            with contextlib.suppress(OSError, ValueError, KeyError, TypeError):
                return float(json.loads((folder / name / "metadata.json").read_text())["compute_seconds"])
        return -1.0

    return sorted(names, key=lambda name: (-last_seconds(name), names.index(name)))


def block_statuses_of(results: str, k: int) -> dict:
    """The claims' statuses on seed block ``k`` of 2 of the results under ``results``
    (:func:`replicate.claims.registry.block_statuses`), in a worker while the parent writes the
    rest of the report."""
    from replicate.claims import load_results
    from replicate.claims.registry import block_statuses
    from replicate.experiments import from_runs

    return block_statuses(load_results(Path(results), list(EXPERIMENTS)), from_runs(), blocks=[k])


def _worker_init() -> None:
    """A worker's start: Ctrl-C left to the parent, and the libraries every experiment uses
    imported (a forked worker has all but pyplot from the fork server); it ends when the parent
    does (even killed)."""
    sweeps.watch_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle: it stops the workers
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})  # started blocked (start_pool); one pending is dropped
    use_agg()
    import matplotlib.pyplot  # noqa: F401
    import pandas  # noqa: F401
    import scipy.stats  # noqa: F401

    from replicate import compile_cost, compiled, experiments  # noqa: F401

    compile_cost.warm_up()  # a worker runs whole experiments: the compiled paths pay from the first


#: What the workers' fork server imports once, for all of them (:func:`start_pool`).
PRELOAD = ("replicate.main_job", "matplotlib", "pandas", "scipy.stats", "replicate.compiled", "replicate.experiments")


def start_pool(jobs: int):
    """A pool of ``jobs`` worker processes that end with this process even if it is killed
    (:func:`replicate.sweeps.watch_parent`); a worker that dies makes the pending results raise
    ``BrokenProcessPool`` instead of never arriving.

    The workers are forked from a fork server: a fresh interpreter (none of this one's threads,
    numba's or BLAS's) that imports the libraries (:data:`PRELOAD`) once for all of them, while
    the caller composes the configs; they fork at the first tasks. Where there is no fork server
    (Windows) they are spawned, started at once, and each imports the libraries itself."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import forkserver, resource_tracker

    sweeps.mark_parent()
    forks = "forkserver" in multiprocessing.get_all_start_methods()
    context = multiprocessing.get_context("forkserver" if forks else "spawn")
    if forks:
        context.set_forkserver_preload(list(PRELOAD))
    pool = ProcessPoolExecutor(jobs, mp_context=context, initializer=_worker_init)
    # A terminal's Ctrl-C reaches the whole process group: a process still starting (the
    # interpreter, its imports) would die of it with a traceback. The fork server (or each
    # spawned worker) starts with SIGINT blocked, which the workers inherit; the server ignores
    # it, and each worker ignores it, then unblocks it (_worker_init). Here a Ctrl-C arriving
    # meanwhile waits (a fraction of a second), then reaches main_all's handler, which defers it
    # to the end of the step. multiprocessing's resource tracker unblocks SIGINT when it starts,
    # so it is started first.
    resource_tracker.ensure_running()
    before = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        if forks:
            forkserver.ensure_running()  # it imports while the caller composes the configs
        else:
            for _ in range(jobs):
                pool.submit(int)  # one task each: every worker starts (and runs its initializer) now
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, before)
    return pool


def stop_pool(pool) -> None:
    """Stop the workers now, whatever they do: queued experiments are dropped, running ones
    terminated (an interrupted write is undone at the next start). The pool's manager thread is
    joined before returning: as it ends it closes a pipe that the interpreter's exit writes to, and
    the two racing printed an ``OSError`` traceback at exit (CPython 3.11's concurrent.futures)."""
    processes = list((getattr(pool, "_processes", None) or {}).values())  # None once the pool is shut down
    manager = getattr(pool, "_executor_manager_thread", None)
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.terminate()
    for process in processes:  # one that ignores SIGTERM for 10 s is killed
        process.join(timeout=10)
        process.kill()
        process.join()
    if manager is not None:  # its workers have ended: it notices, closes its pipes and ends
        manager.join(timeout=10)


def _in_worker(cfg, part: tuple[int, int] | None, own: dict):
    """Run an experiment from its config (composed and checked by the parent, which gives its
    :func:`replicate.jobs.own_config` as ``own``) in a worker: the whole of it (returns None), or
    its part ``(k, m)`` (returns (the part's rows, compute seconds)); a user mistake comes back
    as its one line (a str)."""
    own_config(cfg.experiment, own)
    try:
        if part is None:
            run(cfg)
            return None
        job = validate(cfg)
        check_before_running(job)
        return execute(job, part=part)
    except (ConfigError, RewardError) as exc:
        return str(exc)


def run_parallel(pool, names: list[str], configs: dict, workers: int) -> None:
    """Run ``names`` (their ``configs``) in the ``pool``'s ``workers``, an experiment that can
    share its work (``split``) cut into one part per worker and written here when its parts
    are back; the first user mistake stops them all (the caller stops the workers, as on
    SIGTERM or Ctrl-C)."""
    from concurrent.futures.process import BrokenProcessPool

    environment = outputs.environment_metadata()
    whole, parts_of = [], []  # (name, part or None)
    for name in names:
        # an experiment that would be skipped as complete runs whole (run says so)
        if EXPERIMENTS[name].split and not already_done(validate(configs[name]), environment):
            parts_of += [(name, (k, workers)) for k in range(workers)]
        else:
            whole.append((name, None))
    # the parts alternate with the longest other experiments: the workers start on different
    # experiments, so that on a fresh clone they do not compile the same kernels side by side
    tasks = [task for pair in zip(parts_of, whole) for task in pair]
    tasks += parts_of[len(tasks) // 2 :] + whole[len(tasks) // 2 :]
    pending = [pool.submit(_in_worker, configs[name], part, own_config(name)) for name, part in tasks]
    parts: dict = {}
    for (name, part), result in zip(tasks, pending):
        try:
            got = result.result()
        except BrokenProcessPool:
            sys.exit(f"error: {name}: a worker process of the main job ended abruptly (killed?); rerun it")
        if isinstance(got, str):
            print(f"error: {name}: {got}", file=sys.stderr)
            sys.exit(2)
        if part is not None:
            parts.setdefault(name, []).append(got)
            if len(parts[name]) == part[1]:  # every part back: written here, its seconds the parts' added
                done = parts.pop(name)
                use_agg()
                job = validate(configs[name])
                result, elapsed = execute(job, parts=[partial for partial, _ in done])
                write(job, result, elapsed + sum(seconds for _, seconds in done), environment)
