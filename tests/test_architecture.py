"""The package's shape: its import graph has no cycle, the library knows nothing of Hydra, and
the paper's numbers are typed once (in replicate.paper).

The graph is read from the source with ``ast``, function-local imports included, so a cycle
hidden inside a function (``def f(): from replicate.x import y``) counts as a cycle.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from replicate import paper

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "replicate"

#: The command line (compose, validate a job, run and write it, Hydra's main, the main job), its
#: entry points and its config schemas: the only modules that may import Hydra (or OmegaConf).
CLI_SIDE = {
    "replicate.cli",
    "replicate.compose",
    "replicate.jobs",
    "replicate.run",
    "replicate.main_job",
    "replicate.all",
    "replicate.__main__",
    "replicate.schema",
}
HYDRA = ("hydra", "hydra_plugins", "omegaconf")
#: Libraries that take a noticeable part of a second to import: only the functions that use them do.
HEAVY = ("scipy", "pandas", "matplotlib", "pvlib", "numba")


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def imported_names(path: Path, known=()) -> list[str]:
    """Every module an ``import`` anywhere in the file names, relative imports resolved.

    ``from a import b`` names ``a.b`` when that is one of the ``known`` modules, else ``a`` (b is
    a name defined in a); importing a submodule also runs its packages' ``__init__``, which is
    not counted (every submodule would otherwise form a cycle with its package).
    """
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([node.module] if node.module else []))
            else:
                base = node.module
            out += [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names]
    return out


def import_graph() -> dict[str, set[str]]:
    """Module -> the package's modules it imports."""
    known = modules()
    return {name: {t for t in imported_names(path, known) if t in known} - {name} for name, path in known.items()}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan's algorithm)."""
    index, low, on_stack, stack, found = {}, {}, set(), [], []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_the_graph_is_read_from_the_source():
    graph = import_graph()
    assert "replicate.analysis.body" in graph["replicate.claims.body"]
    assert "replicate.paper" in graph["replicate.rewards"]
    # a function-local import is an edge too
    assert "replicate.plots" in graph["replicate.experiments.body"]


def test_the_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle():
    found = cycles(import_graph())
    assert not found, "import cycles (modules that import each other, directly or not): " + "; ".join(
        " <-> ".join(c) for c in found
    )


def test_claims_and_experiments_share_analysis_not_each_other():
    graph = import_graph()
    claims = set().union(*(graph[m] for m in graph if m.startswith("replicate.claims")))
    assert not {m for m in claims if m.startswith("replicate.experiments")}
    assert not {
        m
        for m in graph
        if m.startswith("replicate.analysis")
        and any(t.startswith(("replicate.experiments", "replicate.claims")) for t in graph[m])
    }


@pytest.mark.parametrize("name", sorted(modules()))
def test_only_the_command_line_imports_hydra(name):
    if name in CLI_SIDE:
        return
    hydra = sorted({t for t in imported_names(modules()[name]) if t.split(".")[0] in HYDRA})
    assert not hydra, f"{name} imports {hydra}: the library must know nothing of Hydra (only {sorted(CLI_SIDE)})"


@pytest.mark.parametrize("name", sorted(CLI_SIDE))
def test_the_command_line_uses_only_hydras_public_api(name):
    internal = sorted({t for t in imported_names(modules()[name]) if t.startswith("hydra._internal")})
    assert not internal, f"{name} imports {internal}: private to Hydra, it may change in any release"


def _constants(tree):
    """Number constants and tuples of number constants in a module, docstrings aside."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, float):
            yield node.value
        elif (
            isinstance(node, ast.Tuple)
            and node.elts
            and all(isinstance(e, ast.Constant) and isinstance(e.value, (int, float)) for e in node.elts)
        ):
            yield tuple(float(e.value) for e in node.elts)


@pytest.mark.parametrize("name", sorted(set(modules()) - {"replicate.paper"}))
def test_the_papers_numbers_are_typed_once(name):
    """The 81 %, rho, R6's bands, the batteries and the beta sweep come from replicate.paper, never typed again."""
    typed_once = {
        paper.REDUCTION: "paper.REDUCTION",
        tuple(paper.RHO): "paper.RHO",
        tuple(paper.R6_BANDS): "paper.R6_BANDS",
        tuple(paper.BETA_SWEEP): "paper.BETA_SWEEP",
        tuple(paper.CAPACITIES_AH): "paper.CAPACITIES_AH",
    }
    tree = ast.parse(modules()[name].read_text())
    copies = sorted({typed_once[c] for c in _constants(tree) if c in typed_once})
    assert not copies, f"{name} types {copies} again: import it from replicate.paper"


def test_a_mistake_on_the_command_line_exits_before_any_heavy_library_is_imported():
    """The error path (compose, check, one line, exit 2) never imports scipy, pandas,
    matplotlib, pvlib or numba: a mistake is answered in about a second. A small simulation
    after it runs on numpy and does not import numba either (replicate.compile_cost)."""
    code = (
        "import sys\nfrom replicate.cli import main\n"
        "try:\n    main(['+exp=fig3', 'n_seed=5'])\nexcept SystemExit as exc:\n    assert exc.code == 2, exc.code\n"
        f"print(' '.join(m for m in {HEAVY!r} if m in sys.modules))\n"
        "from replicate.agent import QLearning\nfrom replicate.engine import estimate_memory_bytes, simulate\n"
        "from replicate.models.body_node import BodyNode\n"
        "estimate_memory_bytes(BodyNode(days=1), 1, 3)\n"
        "simulate(BodyNode(days=1), ['R1', 'R5'], QLearning(), seed=0, n_seeds=3)\n"
        "print('numba' in sys.modules)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "n_seed" in done.stderr
    heavy, small_run_numba = done.stdout.splitlines()
    assert heavy.split() == []
    assert small_run_numba == "False"


def test_docs_architecture_names_every_module():
    """docs/architecture.md stays true: every module and subpackage of the library is in its table."""
    text = (PACKAGE.parents[1] / "docs" / "architecture.md").read_text()
    missing = sorted(
        name
        for name in {n.split(".")[1] for n in modules() if n.count(".") >= 1}
        if not name.startswith("_") and f"`{name}.py`" not in text and f"`{name}/`" not in text
    )
    assert not missing, f"docs/architecture.md does not describe: {', '.join(missing)}"


def test_every_package_under_src_is_in_the_distribution():
    """pyproject.toml lists the packages by name: one left out (replicate.claims, say) is missing
    from a non-editable install while every test of an editable one passes."""
    import tomllib

    src = PACKAGE.parent
    listed = set(tomllib.loads((src.parent / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(init.parent.relative_to(src).parts) for init in src.rglob("__init__.py")}
    assert found - listed == set()
