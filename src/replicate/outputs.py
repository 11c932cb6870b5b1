"""Writing an experiment's artefacts: all or nothing.

Everything an experiment produces is rendered in memory first, then written to a temporary
folder beside its destination and moved into place, so a failure leaves the previous results
untouched and never a half-written folder.
"""

from __future__ import annotations

import io
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from importlib import metadata as importlib_metadata
from pathlib import Path

PACKAGES = ("numpy", "pandas", "scipy", "matplotlib", "hydra-core", "omegaconf", "pvlib", "gymnasium", "torch",
            "stable-baselines3")


def environment_metadata() -> dict:
    """Python and package versions, and the git commit of the working tree if there is one."""
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = importlib_metadata.version(name)
        except importlib_metadata.PackageNotFoundError:
            versions[name] = None
    try:
        versions["rioual2021-replication"] = importlib_metadata.version("rioual2021-replication")
    except importlib_metadata.PackageNotFoundError:
        versions["rioual2021-replication"] = None
    return {"python": platform.python_version(), "packages": versions, "git": _git_state(),
            "code_sha256": code_fingerprint()}


def code_fingerprint() -> str:
    """SHA-256 of the package's own source and config files: equal only for the same code,
    whether installed, edited in place or committed."""
    import hashlib

    root = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    from importlib import resources

    conf = Path(str(resources.files("replicate.conf")))
    for base in (root, conf):
        for path in sorted(p for p in base.rglob("*") if p.suffix in (".py", ".yaml") and "__pycache__" not in p.parts):
            digest.update(str(path.relative_to(base)).encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()



def _git_state() -> dict:
    here = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                               capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}
    if commit.returncode:
        return {"commit": None, "dirty": None}
    return {"commit": commit.stdout.strip(), "dirty": bool(dirty.stdout.strip())}


def figure_png(fig, dpi: int = 150) -> bytes:
    """Render a matplotlib figure to PNG bytes and close it."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def write_experiment(results_dir: Path, files: dict[str, bytes | str], figures: dict[Path, bytes]) -> list[Path]:
    """Replace ``results_dir`` with ``files`` and write each figure, atomically.

    Args:
        results_dir: e.g. ``data/results/fig3``; replaced as a whole.
        files: file name -> content (str is written as UTF-8).
        figures: destination path -> PNG bytes.

    Returns:
        The paths written.
    """
    results_dir = Path(results_dir)
    results_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{results_dir.name}-", dir=results_dir.parent))
    written, staged = [], []
    try:
        for name, content in files.items():
            path = tmp / name
            path.write_bytes(content.encode() if isinstance(content, str) else content)
        for dest, png in figures.items():
            dest = Path(dest)
            if dest.parent.resolve() == results_dir.resolve():  # a sweep job keeps its figure with its tables
                (tmp / dest.name).write_bytes(png)
                written.append(dest)
                continue
            dest.parent.mkdir(parents=True, exist_ok=True)
            fd, part = tempfile.mkstemp(prefix=f".{dest.stem}-", suffix=".png", dir=dest.parent)
            with os.fdopen(fd, "wb") as fh:
                fh.write(png)
            staged.append((Path(part), dest))
        old = None
        if results_dir.exists():
            old = results_dir.with_name(f".{results_dir.name}-old-{os.getpid()}")
            results_dir.rename(old)
        tmp.rename(results_dir)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        written += [results_dir / name for name in files]
        for part, dest in staged:
            os.replace(part, dest)
            written.append(dest)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        for part, _ in staged:
            part.unlink(missing_ok=True)
        raise
    return written


def dumps_json(obj) -> str:
    return json.dumps(obj, indent=2, sort_keys=True, default=_json_default) + "\n"


def _json_default(obj):
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def argv() -> list[str]:
    return list(sys.argv)
