"""Shared fixtures: the paper's experiments run once per test session, over many seeds."""

from __future__ import annotations

import functools
import multiprocessing.forkserver
import os
import runpy
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from replicate import paper
from replicate.agent import QLearning
from replicate.all import ONE_THREAD
from replicate.experiments.body import body_results
from replicate.experiments.buoy import run_buoy_figure, run_learning_time
from replicate.experiments.rho_sweep import run_rho_sweep
from replicate.experiments.spec import RunSpec
from replicate.models.body_node import BodyNode
from replicate.models.buoy import Buoy

sys.modules.pop("replicate.all")  # read, not run: python -m replicate.all in a forked child runs it afresh


def n_seeds(experiment: str) -> int:
    """The experiment's own runs (``n_seeds`` of conf/exp/<experiment>.yaml): the claims' tests
    judge the pooled runs of its seed blocks, as the report does."""
    import yaml

    return yaml.safe_load((Path(__file__).parents[1] / "conf" / "exp" / f"{experiment}.yaml").read_text())["n_seeds"]


#: Seeds of the body-node claims: Figure 3's and Table 5's own (one simulation serves both).
BODY_SEEDS = n_seeds("fig3")
PAPER_REWARDS = ["R1", "R2", "R3", "R4", "R5"]
RHO = {"rho": list(paper.RHO)}
BUOY_FIGURES = {
    "fig4": ("R6", 5.2, 21),
    "fig5": ("R6", 3.2, 21),
    "fig6": ("R7", 5.2, 21),
    "fig7": ("R7", 3.2, 21),
    "fig8": ("R7", 3.2, 24),
}


def pytest_configure(config):
    # One thread per numerical library in the workers of pytest -n (one per core) and the tests'
    # children, unless set: threads of processes sharing the cores waiting on one another cost
    # more than they save (replicate.all.ONE_THREAD). Set before xdist starts its workers.
    for key, value in ONE_THREAD.items():
        os.environ.setdefault(key, value)
    config.addinivalue_line(
        "markers",
        "schedule_first(seconds): a long test (about SECONDS on a 2-core machine), started before the others "
        "(longest first) so that the workers of pytest -n end together; it leaves no test out",
    )


@pytest.hookimpl(tryfirst=True)  # before pytest-xdist's, which starts the workers
def pytest_sessionstart(session):
    """With ``pytest -n``, numba's cache is filled once before the workers start
    (:mod:`replicate.precompile`, two processes, about 20 s on 2 cores) when it holds nothing
    for the kernels as they are (a fresh clone, CI, an edited ``compiled.py``). Otherwise each
    worker, and each main-job worker the tests start, compiles the kernels it calls, the same
    ones at the same time: the suite took 254 s instead of 157 s from a cold cache. A failure
    here only leaves the kernels to be compiled where they are called, as without it."""
    import subprocess
    import warnings

    from replicate import precompile

    config = session.config
    if hasattr(config, "workerinput") or not getattr(config.option, "numprocesses", None):
        return  # a worker, or a run without workers: each kernel compiles once where it is called
    nowhere = any(precompile.stamp(part) is None for part in precompile.PARTS)  # nothing can be recorded
    if config.option.collectonly or nowhere or precompile.done():
        return
    reporter = config.pluginmanager.get_plugin("terminalreporter")
    if reporter is not None:
        reporter.write_line("compiling numba's kernels into its cache once (python -m replicate.precompile)")
    ran = subprocess.run([sys.executable, "-m", "replicate.precompile"], capture_output=True, text=True)
    if ran.returncode:
        warnings.warn(f"python -m replicate.precompile failed ({ran.returncode}): {ran.stderr[-2000:]}")


def pytest_collection_modifyitems(items):
    """The ``schedule_first`` tests first, longest first, the others after them in their order.

    With ``pytest -n auto --dist loadgroup`` a worker takes the next test (or group) as it
    finishes one, in this order, after the groups of many tests (xdist puts those first): a
    long test started last would leave the other worker idle."""

    def seconds(item):
        mark = item.get_closest_marker("schedule_first")
        return mark.args[0] if mark else 0

    items.sort(key=lambda item: -seconds(item))  # stable: ties keep their order


@pytest.fixture(scope="session")
def body():
    """Figure 3's and Table 5's tables, ``{"fig3": {...}, "table5": {...}}``, from ONE simulation
    of R1-R5 and the beta sweep over the experiments' own seeds (both experiments simulate R1-R5;
    :func:`~replicate.experiments.body.body_results` runs each arm once, as body_sensitivity
    does). That run_fig3 and run_table5 write these same tables is a test of test_claims."""
    assert n_seeds("table5") == BODY_SEEDS, "Table 5 and Figure 3 run the same seeds"
    return body_results(
        RunSpec(BodyNode(), QLearning(), PAPER_REWARDS, {"beta": paper.BETA}, seed=0, n_seeds=BODY_SEEDS)
    )


@pytest.fixture(scope="session")
def solar_cache(tmp_path_factory):
    return str(tmp_path_factory.mktemp("solar"))


@pytest.fixture(scope="session")
def buoy_figures(solar_cache):
    return {
        name: run_buoy_figure(
            RunSpec(
                Buoy(capacity_ah=cap, days=days, cache_dir=solar_cache), QLearning(), [reward], RHO, 0, n_seeds(name)
            ),
            figure=name,
        )
        for name, (reward, cap, days) in BUOY_FIGURES.items()
    }


@pytest.fixture(scope="session")
def learning(solar_cache):
    spec = RunSpec(Buoy(cache_dir=solar_cache), QLearning(), ["R6", "R7"], RHO, 0, n_seeds("learning_time"))
    return run_learning_time(spec)


@pytest.fixture(scope="session")
def rho_sweep(solar_cache):
    return run_rho_sweep(RunSpec(Buoy(cache_dir=solar_cache), QLearning(), ["R6", "R7"], RHO, 0, n_seeds("rho_sweep")))


@pytest.fixture(scope="session")
def results(body, buoy_figures, learning, rho_sweep):
    """Every experiment's tables, as replicate.claims reads them from data/results."""
    out = {"fig3": body["fig3"], "table5": body["table5"], "learning_time": learning.tables}
    out["rho_sweep"] = rho_sweep.tables
    out.update({name: result.tables for name, result in buoy_figures.items()})
    return out


class Ran:
    """What ``python -m replicate ARGS`` gave: ``returncode``, ``stdout``, ``stderr`` (as
    :class:`subprocess.CompletedProcess` has them)."""

    def __init__(self, returncode, stdout, stderr):
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


@pytest.fixture
def main_in_process(monkeypatch):
    """``python -m replicate ARGS`` run in this process, in folder ``cwd``, with ``env`` added to
    the environment: the same ``replicate.cli.main``, without a second of imports per run (a
    subprocess adds nothing to a test of what the command line answers). An exception escaping it is printed as its traceback
    with exit code 1, as the interpreter would."""
    return in_process_runner(monkeypatch)


def in_process_runner(monkeypatch):
    """:func:`main_in_process`'s runner, its environment changes undone by ``monkeypatch`` (for
    a fixture of a wider scope: ``with pytest.MonkeyPatch.context() as mp``)."""
    import contextlib
    import io
    import os
    import traceback

    from replicate import cli, sweeps

    def run(*args, cwd, env=None):
        # a multirun names its process in sweeps.PARENT_PID_ENV for its workers: not past this test
        for name in ("HYDRA_FULL_ERROR", sweeps.PARENT_PID_ENV):
            monkeypatch.delenv(name, raising=False)
        for name, value in (env or {}).items():
            monkeypatch.setenv(name, value)
        out, err = io.StringIO(), io.StringIO()
        code, before = 0, os.getcwd()
        os.chdir(cwd)  # and back at once: the folder may be unmounted next
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                cli.main(list(args))
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
            except Exception:  # noqa: BLE001 -- what the interpreter would print
                traceback.print_exc()
                code = 1
            finally:
                os.chdir(before)
                os.environ.pop(sweeps.PARENT_PID_ENV, None)  # set by this run's multirun, if any
        return Ran(code, out.getvalue(), err.getvalue())

    return run


@functools.cache
def warm() -> None:
    """Run ``python -m replicate +exp=fig3 n_seeds=2 node.days=1`` once in this process, in a
    temporary folder: what the command line imports, and numba's kernels loaded from its cache,
    are then already here for every child :func:`python_m` forks."""
    import tempfile

    with tempfile.TemporaryDirectory() as where, pytest.MonkeyPatch.context() as mp:
        ran = in_process_runner(mp)("+exp=fig3", "n_seeds=2", "node.days=1", cwd=where)
    assert ran.returncode == 0, ran.stderr


def python_m(module: str, *args, cwd, env=None) -> Ran:
    """``python -m MODULE ARGS`` in folder ``cwd`` (with ``env`` added to the environment, Hydra's
    full errors off), run to its end in a child forked from this process (:class:`Forked`)."""
    child = Forked(module, *args, cwd=cwd, env=env)
    out, err = child.communicate()
    return Ran(child.returncode, out, err)


class Forked:
    """``python -m MODULE ARGS`` started in a child forked from this process, with the methods of
    :class:`subprocess.Popen` the tests use: a process of its own with the command line's own
    entry (``runpy``, ``sys.argv``, the folder first on ``sys.path``, its exit code, its file
    descriptors 1 and 2 into files read by :meth:`communicate`), without the second or more of
    imports a fresh interpreter pays for numpy, Hydra and numba (imported here once, :func:`warm`).
    ``preexec_fn`` runs in the child first, as Popen's does."""

    def __init__(self, module: str, *args, cwd, env=None, preexec_fn=None):
        warm()
        self._where = tempfile.mkdtemp(prefix="forked-")
        self._out, self._err = (os.path.join(self._where, name) for name in ("stdout", "stderr"))
        self.returncode = None
        self.pid = os.fork()
        if self.pid:
            return
        code = 1  # the child: never back into pytest
        try:
            for fd, path in ((1, self._out), (2, self._err)):
                os.dup2(os.open(path, os.O_WRONLY | os.O_CREAT, 0o644), fd)
            sys.stdout, sys.stderr = open(1, "w", closefd=False), open(2, "w", closefd=False)  # noqa: SIM115
            if preexec_fn is not None:
                preexec_fn()
            multiprocessing.forkserver._forkserver.__init__()  # this process's fork server, if any, is not the child's
            os.environ.pop("HYDRA_FULL_ERROR", None)
            os.environ.update(env or {})
            os.chdir(cwd)
            sys.path.insert(0, str(cwd))  # as python -m puts the folder first
            sys.argv = [module, *args]
            runpy.run_module(module, run_name="__main__", alter_sys=True)
            code = 0
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
            if not isinstance(exc.code, int | None):
                print(exc.code, file=sys.stderr)
        except BaseException:  # noqa: BLE001 -- what the interpreter would print
            import traceback

            traceback.print_exc()
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(code)

    def poll(self):
        if self.returncode is None:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
            if pid:
                with open(self._out) as out, open(self._err) as err:
                    self._found = out.read(), err.read()
                shutil.rmtree(self._where, ignore_errors=True)
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def wait(self, timeout=None):
        deadline = None if timeout is None else time.monotonic() + timeout
        while self.poll() is None:
            if deadline is not None and time.monotonic() > deadline:
                raise subprocess.TimeoutExpired(f"python -m ({self.pid})", timeout)
            time.sleep(0.01)
        return self.returncode

    def send_signal(self, signum) -> None:
        if self.poll() is None:
            os.kill(self.pid, signum)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)

    def communicate(self, timeout=None) -> tuple[str, str]:
        """Wait for the end; (stdout, stderr) as text."""
        self.wait(timeout)
        return self._found
