"""The notebooks in notebooks/: each runs end to end on a few seeds, and is committed clean.

Each notebook is executed with nbclient in this interpreter's ``python3`` kernel, from
notebooks/, with ``REPLICATE_N_SEEDS`` small, ``REPLICATE_SMALL=1`` (the sensitivity notebooks
run a one-case grid), ``REPLICATE_OVERRIDES`` for 3-day runs and ``REPLICATE_ROOT`` a temporary
folder, so nothing is written into the repository. The notebooks of one test process share a kernel, each from an empty namespace.
"""

from __future__ import annotations

import importlib.util
import io
import json
import re
import sys
from pathlib import Path

import pytest

from replicate.experiments import EXPERIMENTS

#: With ``pytest -n``, these tests share one worker: one kernel (see ``kernel``), and nbformat
#: (seconds of import, for its JSON schema) imported by that worker only, when a test runs.
pytestmark = pytest.mark.xdist_group("notebooks")

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
#: Experiments allowed to have no notebook: the optional [rl] extra.
WITHOUT_NOTEBOOK = {"dqn"}
N_SEEDS = 2  # the fewest a bootstrap CI takes: the notebooks' code paths, not their numbers
#: Every experiment a notebook runs (replicate.notebook.run_experiment), over 3 days: the
#: planner's grid and the runs scale with the days, and 3 cover a night and the learning-time
#: code (a day learnt, or censored).
SHORT = {"REPLICATE_OVERRIDES": "node.days=3"}
TIMEOUT_S = 300  # per cell

#: notebook -> (figures it writes, result folders under data/results/). With few seeds a run is not
#: the experiment's own configuration: its folder is labelled (``fig3-n_seeds=2__...``), its figure inside.
EXPECTED = {
    "fig3": (["fig3.png"], ["fig3"]),
    "table5": ([], ["table5"]),  # Table 5 is tables only
    **{f"fig{i}": ([f"fig{i}.png"], [f"fig{i}"]) for i in range(4, 9)},
    "learning_time": (["learning_time.png"], ["learning_time"]),
    # with REPLICATE_SMALL=1 the sweeps run one variation / one scenario
    "body_sensitivity": (["body_sensitivity.png"], ["body_sensitivity"]),
    "learning_time_sensitivity": (
        ["learning_time_sensitivity.png", "learning_time_fidelity.png"],
        ["learning_time_sensitivity"],
    ),
    "diagnose": (["diagnose.png"], ["diagnose"]),
    "buoy_rewards": (["buoy_rewards.png"], ["buoy_rewards"]),
    "rho_sweep": (["rho_sweep.png"], ["rho_sweep"]),
    "reward_zoo": (["reward_zoo.png"], ["reward_zoo"]),
    # the tutorial writes beside the replication's own fig3, not over it
    "new_reward": ([], ["fig3", "buoy_rewards"]),
}
#: The Python whose kernel the committed metadata is (environment.md); JupyterLab fills in its own
#: kernel's ``language_info`` on opening, so a notebook opens unmodified under it.
PYTHON = "3.11.7"
#: What no output may show: a figure matplotlib's inline backend displays on its own (shown twice
#: where the notebook shows it too), an object's repr in place of its value, a path's repr.
STRAY = re.compile(r"<Figure size|<[\w.]+ object at 0x|<function |at 0x[0-9a-f]{6}|PosixPath\(")


def stray_outputs(nb) -> list[str]:
    """The outputs of an executed notebook that show a repr (:data:`STRAY`) or a figure shown before."""
    found, images = [], set()
    for i, cell in enumerate(nb.cells):
        for output in cell.get("outputs", []):
            data = output.get("data", {})
            plain = data.get("text/plain", "")
            shown = output.get("text", "") + (plain if set(data) <= {"text/plain"} else "")
            if STRAY.search(shown) or plain.startswith("<Figure size"):
                found.append(f"cell {i}: {(shown or plain)[:120]!r}")
            if "image/png" in data and data["image/png"] in images:
                found.append(f"cell {i}: a figure shown twice")
            images.add(data.get("image/png"))
    return found


def committed_notebooks() -> list[Path]:
    return sorted(NOTEBOOKS.glob("*.ipynb"))


def test_a_notebook_per_experiment():
    names = {p.stem for p in committed_notebooks()}
    missing = [name for name in EXPERIMENTS if name not in names and name not in WITHOUT_NOTEBOOK]
    assert not missing, f"no notebooks/<name>.ipynb for experiments {missing}"


def test_every_notebook_is_executed_here():
    assert {p.stem for p in committed_notebooks()} == set(EXPECTED), "add new notebooks to EXPECTED"


@pytest.mark.parametrize("path", committed_notebooks(), ids=lambda p: p.name)
def test_committed_without_outputs_and_with_parameters(path):
    import nbformat
    from ipykernel.ipkernel import IPythonKernel
    from jupyter_client.kernelspec import KernelSpecManager

    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    # what JupyterLab fills in on opening (so that it opens unmodified), saved as it saves
    spec = KernelSpecManager().get_kernel_spec("python3")
    assert nb.metadata.kernelspec == {"display_name": spec.display_name, "language": spec.language, "name": "python3"}
    assert nb.metadata.language_info == {**IPythonKernel.language_info, "version": PYTHON}
    saved = io.StringIO()
    nbformat.write(nb, saved)
    assert saved.getvalue() == path.read_text(), "not saved as Jupyter saves it: write it with nbformat.write"
    code = [cell for cell in nb.cells if cell.cell_type == "code"]
    dirty = [i for i, cell in enumerate(code) if cell.outputs or cell.execution_count is not None]
    assert not dirty, f"code cells {dirty} have outputs or execution counts: clear them before committing"
    tagged = [cell for cell in nb.cells if "parameters" in cell.metadata.get("tags", [])]
    assert len(tagged) == 1 and tagged[0] is code[0], "the first code cell, and only it, is tagged 'parameters'"
    for name in ("n_seeds", "seed", "root", "REPLICATE_N_SEEDS", "REPLICATE_ROOT"):
        assert name in code[0].source


def test_python3_kernel_is_this_interpreter():
    from jupyter_client.manager import KernelManager

    assert KernelManager(kernel_name="python3").format_kernel_cmd()[0] == sys.executable


@pytest.fixture(scope="module")
def kernel():
    """One python3 kernel, started in notebooks/, for the notebooks this test process runs: each
    notebook starts from an empty namespace (``%reset -f``) and imports what it uses, but the
    libraries it imports are loaded once (a fresh kernel per notebook costs 3-5 s of start-up)."""
    from jupyter_client.manager import KernelManager

    manager = KernelManager(kernel_name="python3")
    manager.start_kernel(cwd=str(NOTEBOOKS))
    yield manager
    manager.shutdown_kernel(now=True)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_notebook_runs(name, tmp_path, kernel):
    if name == "new_reward" and importlib.util.find_spec("nbconvert") is not None:
        pytest.skip("run once, through the README's nbconvert command, by tests/test_coursework.py")
    import nbformat
    from nbclient import NotebookClient

    environment = {"REPLICATE_N_SEEDS": str(N_SEEDS), "REPLICATE_ROOT": str(tmp_path), "REPLICATE_SMALL": "1", **SHORT}
    nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    # what the kernel keeps from the notebook before: nothing of its namespace
    nb.cells.insert(0, nbformat.v4.new_code_cell(f"%reset -f\nimport os\nos.environ.update({environment!r})\ndel os"))
    nb.cells.append(nbformat.v4.new_code_cell("import sys\nprint(sys.prefix)"))
    client = NotebookClient(nb, km=kernel, timeout=TIMEOUT_S, kernel_name="python3")
    client.execute()

    kernel_prefix = "".join(o.get("text", "") for o in nb.cells[-1].outputs).strip()
    assert kernel_prefix == sys.prefix, "the notebook ran in another Python than the tests"
    figures, results = EXPECTED[name]
    for folder in results:
        (written,) = (tmp_path / "data/results").glob(f"{folder}[-_]*")
        assert json.loads((written / "metadata.json").read_text())["seeds"]["n_seeds"] == N_SEEDS
    for figure in figures:
        assert (written / figure).is_file(), figure
    assert not (tmp_path / "paper").exists(), "a run of few seeds wrote the replication's figures"
    assert not stray_outputs(nb), stray_outputs(nb)
    shown = [
        o for cell in nb.cells if cell.cell_type == "code" for o in cell.outputs if "image/png" in o.get("data", {})
    ]
    assert len(shown) >= len(figures), "the notebook does not display its figure"


def test_overrides_from_the_environment_reach_every_run_and_a_wrong_one_is_named(tmp_path, monkeypatch):
    from replicate.errors import ConfigError
    from replicate.notebook import OVERRIDES_ENV, run_experiment

    monkeypatch.setenv(OVERRIDES_ENV, "node.days=1 'rewards=[R1,R5]'")
    run = run_experiment("fig3", n_seeds=2, seed=0, root=tmp_path)
    assert run.metadata["config"]["node"]["days"] == 1
    assert sorted(run.table("summary")["reward"].unique()) == ["R1", "R5"]
    for value, words in (
        ("node.dayz=1", "did you mean node.days"),  # found by the composition
        ("node.days=0", "node.days"),  # found by the checks of the values
        ("node.days='1", "shell words"),
        ("paths.results=elsewhere", "without n_seeds, seed or paths"),
    ):
        monkeypatch.setenv(OVERRIDES_ENV, value)
        with pytest.raises(ConfigError, match=words) as raised:
            run_experiment("fig3", n_seeds=2, seed=0, root=tmp_path / "wrong")
        assert OVERRIDES_ENV in str(raised.value)
    # the notebook's own mistake is not blamed on the variable
    monkeypatch.setenv(OVERRIDES_ENV, "node.days=1")
    with pytest.raises(ConfigError, match="n_seeds") as raised:
        run_experiment("fig3", n_seeds=0, seed=0, root=tmp_path / "wrong")
    assert OVERRIDES_ENV not in str(raised.value)
    assert not (tmp_path / "wrong").exists()
