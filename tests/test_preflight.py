"""The memory preflight tells the truth (issue 23): the estimate of every experiment (every row of
``preflight.COSTS``; fig5-fig7 share fig4's) bounds the peak resident memory a small run adds to
its process, by at most 1.5 times (measured by ``benchmarks/bench_experiments.py``'s probe, which
gives environment.md's table at the defaults); a run that does not fit is refused in one line
with a size that does fit; absurd sizes are one line naming the key."""

import importlib.util
from pathlib import Path

import pytest

from replicate.experiments import EXPERIMENTS

_spec = importlib.util.spec_from_file_location("bench", Path(__file__).parents[1] / "benchmarks/bench_experiments.py")
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)

pytestmark = pytest.mark.xdist_group("memory")

#: Small runs of each experiment: two seeds, a day or two, the sensitivities' fewest cases.
SMALL = {"body": ["n_seeds=2", "node.days=1"], "buoy": ["n_seeds=2", "node.days=2"]}
FEWER = {
    "body_sensitivity": ["options.variations=[[agent,gamma,[0.5]]]"],
    "learning_time_sensitivity": [
        "options.start_dates=[2021-06-01]",
        "options.mountings=[horizontal]",
        "options.state_spaces=[]",
        "options.loads=[]",
    ],
}

#: Runs where the seeds (the bootstrap) or the decisions (the simulation's arrays, the oracle's
#: replay) weigh, and the diagnosis on the buoy (its own libraries' row); the buoy's many-seed runs
#: are the benchmark's (``bench_experiments.py --memory``, environment.md).
LARGER = [
    ("fig3", ["n_seeds=600", "node.days=1"]),
    ("fig3", ["n_seeds=5", "node.days=300"]),
    ("diagnose", ["node=buoy", "rewards=[R6,R7]", *SMALL["buoy"]]),
]


def probe(tmp_path, runs) -> list:
    """The benchmark's probe (``bench_experiments.py --memory``) of ``runs``, (name, available
    bytes or None, overrides) each, two at a time."""
    return bench.measure_memory(tmp_path, runs, at_once=2, timeout=300)


def small(name) -> list:
    body = EXPERIMENTS[name].function.startswith("body") or name == "diagnose"
    return SMALL["body" if body else "buoy"] + FEWER.get(name, [])


@pytest.mark.schedule_first(45)  # every experiment in a fresh child, two at a time
def test_the_estimate_of_every_experiment_bounds_the_peak_memory_of_a_small_run(tmp_path):
    # fig5-fig8 are fig4's function on another battery, reward or window, the same arrays and cost row
    names = [name for name, e in EXPERIMENTS.items() if e.available() and name not in ("fig5", "fig6", "fig7", "fig8")]
    runs = [(name, small(name)) for name in names] + LARGER
    found = probe(tmp_path, [(name, None, overrides) for name, overrides in runs])
    assert all(isinstance(f, list) for f in found), found
    wrong = {
        f"{n} {' '.join(o)}": (f[0] / 2**20, f[1] / 2**20)
        for (n, o), f in zip(runs, found)
        if not f[1] <= f[0] <= 1.5 * f[1]
    }
    assert not wrong, f"estimate, peak (MiB) outside [peak, 1.5 peak]: {wrong}"


def test_a_run_that_does_not_fit_is_refused_with_a_size_that_fits(tmp_path, main_in_process, monkeypatch):
    import psutil

    available = 300 * 2**20  # below what 2000 seeds of fig3 need
    # refused by the check, before any computation: the command line in this process
    monkeypatch.setattr(psutil, "virtual_memory", lambda: type("M", (), {"available": available}))
    refused = main_in_process("+exp=fig3", "n_seeds=2000", "node.days=1", cwd=tmp_path)
    error = refused.stderr
    assert refused.returncode == 2 and "n_seeds<=" in error and error.count("\n") == 1, error
    assert not (tmp_path / "data").exists()
    fit = int(error.split("n_seeds<=")[1].split()[0])
    # the size it suggests fits: the probe's fresh process measures its peak
    [[need, peak, error]] = probe(tmp_path / "fit", [("fig3", available, [f"n_seeds={fit}", "node.days=1"])])
    assert error is None and peak <= need <= available


@pytest.mark.parametrize("name", ["fig3", "fig4"])
def test_an_absurd_deployment_length_is_one_line_naming_node_days(tmp_path, main_in_process, name):
    proc = main_in_process(f"+exp={name}", "node.days=1000000000", cwd=tmp_path)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "node.days=" in proc.stderr, proc.stderr


def test_a_run_of_over_a_gib_says_what_it_needs_and_shows_its_progress(tmp_path, main_in_process, monkeypatch):
    from replicate import preflight, run

    shown, execute = [], run.execute
    monkeypatch.setattr(preflight, "estimate_bytes", lambda *args: 2 * preflight.GIB)
    monkeypatch.setattr(run, "execute", lambda job: shown.append(job.show_progress) or execute(job))
    monkeypatch.setattr(preflight.psutil if hasattr(preflight, "psutil") else __import__("psutil"), "virtual_memory",
                        lambda: type("M", (), {"available": 3 * preflight.GIB}))  # fmt: skip
    proc = main_in_process("+exp=fig3", "n_seeds=2", "node.days=1", "progress=null", cwd=tmp_path)
    assert "fig3: n_seeds=2 needs about 2.0 GiB of 3.0 GiB available" in proc.stderr, proc.stderr
    assert proc.returncode == 0 and shown == [True]
