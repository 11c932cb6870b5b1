"""Committed results come from the committed code: every data/results/*/metadata.json names a
commit whose src/ and conf/ equal today's, produced from a clean source tree, and carries the
fingerprint of today's source. Regenerate with `python -m replicate.all` from a clean commit
after any change to src/ or conf/, then commit data/results/ and the report."""

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from replicate.outputs import code_fingerprint

ROOT = Path(__file__).resolve().parents[1]
METADATA = sorted((ROOT / "data/results").glob("*/metadata.json"))


def _git(*args):
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, timeout=30)


def test_there_are_committed_results():
    assert len(METADATA) >= 10


@pytest.mark.parametrize("path", METADATA, ids=lambda p: p.parent.name)
def test_committed_results_come_from_todays_source(path):
    meta = json.loads(path.read_text())
    env = meta["environment"]
    assert env["code_sha256"] == code_fingerprint(), (
        f"{path.parent.name}: produced by other source code; rerun python -m replicate.all from a clean commit"
    )
    git = env["git"]
    assert git["dirty"] is False, f"{path.parent.name}: produced from a source tree with uncommitted changes"
    if shutil.which("git") is None or _git("rev-parse", "HEAD").returncode:
        pytest.skip("not a git checkout: the source fingerprint above is the check")
    commit = git["commit"]
    if _git("cat-file", "-e", f"{commit}^{{commit}}").returncode:
        pytest.skip(f"commit {commit[:8]} is not in this clone (shallow?); the source fingerprint is the check")
    diff = _git("diff", "--stat", commit, "--", "src", "conf")
    assert diff.returncode == 0 and diff.stdout == "", (
        f"{path.parent.name}: src/ or conf/ changed since commit {commit[:8]}:\n{diff.stdout}"
    )
