"""The memory preflight tells the truth (issue 23): the estimate of every experiment (every row of
``preflight.COSTS``; fig5-fig7 share fig4's) bounds the peak resident memory a small run adds to
its process, by at most 1.5 times; a run that does not fit is refused in one line with a size
that does fit; absurd sizes are one line naming the key."""

import json
import subprocess
import sys
import textwrap

import pytest

from replicate.experiments import EXPERIMENTS

pytestmark = pytest.mark.xdist_group("memory")

#: In a fresh process, for each (name, available, overrides, out) of the JSON list argv[1], in a child
#: forked from it (two at a time; the libraries a run loads are the child's): validate, check and run
#: the experiment as the command line does (its answer in the file ``out``); print a list of [the estimate, the peak resident memory
#: added since the check, the check's error or None] for each.
PROBE = textwrap.dedent(
    """
    import json, os, resource, sys
    import psutil
    from replicate import preflight, run
    from replicate.compose import compose_experiment
    from replicate.errors import ConfigError
    from replicate.jobs import validate

    def measure(name, available, overrides):
        if available is not None:  # the memory the check sees
            psutil.virtual_memory = lambda: type("M", (), {"available": available})
        run.use_agg()
        job = validate(compose_experiment(name, overrides))
        n_arms = preflight.batch_arms(job.experiment.load(), job.rewards, job.reward_params, job.options)
        need = preflight.estimate_bytes(name, job.node, n_arms, job.n_seeds)
        try:
            run.check_before_running(job)
        except ConfigError as exc:
            return [need, 0, str(exc)]
        before = psutil.Process().memory_info().rss
        run.write(job, *run.execute(job), {})
        return [need, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 - before, None]

    found, running = [None] * len(json.loads(sys.argv[1])), {}
    for i, (name, available, overrides, out) in enumerate(json.loads(sys.argv[1]) + [[None] * 4] * 2):
        if running and (len(running) == 2 or name is None):
            pid, status = os.wait()
            done, out_done = running.pop(pid)
            found[done] = json.loads(open(out_done).read()) if status == 0 else f"exit status {status}"
        if name is None:
            continue
        pid = os.fork()
        if pid == 0:
            code = 1
            try:
                result = measure(name, available, overrides)
                open(out, "w").write(json.dumps(result))
                code = 0
            finally:
                os._exit(code)
        running[pid] = (i, out)
    print(json.dumps(found))
    """
)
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

#: Runs where the seeds (the bootstrap) or the decisions (the simulation's arrays) weigh.
LARGER = [
    ("fig3", ["n_seeds=600", "node.days=1"]),
    ("fig3", ["n_seeds=5", "node.days=300"]),
]


def probe(tmp_path, runs) -> list:
    """PROBE's answer for ``runs``, (name, available bytes or None, overrides) each."""
    args = []
    for i, (name, available, overrides) in enumerate(runs):
        where = tmp_path / f"{i}"
        where.mkdir(parents=True)
        paths = [f"paths.results={where}/r", f"paths.figures={where}/f", f"paths.cache={where}/c"]
        args.append((name, available, [*overrides, *paths, "skip_completed=false"], str(where / "probe.json")))
    proc = subprocess.run([sys.executable, "-c", PROBE, json.dumps(args)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.splitlines()[-1])


def small(name) -> list:
    body = EXPERIMENTS[name].function.startswith("body") or name == "diagnose"
    return SMALL["body" if body else "buoy"] + FEWER.get(name, [])


@pytest.mark.schedule_first(45)  # every experiment in a fresh child, two at a time
def test_the_estimate_of_every_experiment_bounds_the_peak_memory_of_a_small_run(tmp_path):
    # fig5-fig7 are fig4's function on another battery or reward, the same arrays and cost row
    names = [name for name, e in EXPERIMENTS.items() if e.available() and name not in ("fig5", "fig6", "fig7")]
    runs = [(name, small(name)) for name in names] + LARGER
    found = probe(tmp_path, [(name, None, overrides) for name, overrides in runs])
    assert all(isinstance(f, list) for f in found), found
    wrong = {
        f"{n} {' '.join(o)}": (f[0] / 2**20, f[1] / 2**20)
        for (n, o), f in zip(runs, found)
        if not f[1] <= f[0] <= 1.5 * f[1]
    }
    assert not wrong, f"estimate, peak (MiB) outside [peak, 1.5 peak]: {wrong}"


def test_a_run_that_does_not_fit_is_refused_with_a_size_that_fits(tmp_path):
    available = 300 * 2**20  # below what 2000 seeds of fig3 need
    [[need, _, error]] = probe(tmp_path / "big", [("fig3", available, ["n_seeds=2000", "node.days=1"])])
    assert need > available and "n_seeds<=" in error and "\n" not in error, error
    fit = int(error.split("n_seeds<=")[1].split()[0])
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
