"""Writing an experiment's artefacts: the old set or the new set, one writer at a time.

An experiment's artefacts are its folder ``<parent>/<name>/`` (``data/results/<exp>/`` or a
sweep job's folder: tables, ``metadata.json``, ``manifest.json``, and a sweep job's figures)
and, for a canonical run, its figures outside it (``paper/figures/<exp>.png``). They stay plain
files, tracked by git, and a write replaces them all by renames on one file system:

1. **Lock** ``<parent>/.<name>.lock`` (``filelock``: an OS lock, released when its process
   dies, so never stale; a second writer waits :func:`lock_timeout_s`, then stops with one
   line), and recover (below).
2. **Stage** the complete new folder as ``<parent>/.<name>.staging.tmp/``, every file fsynced,
   ``manifest.json`` last (the SHA-256 of every file, figures outside the folder by their path
   relative to it), then each outside figure beside its destination as ``.<figure>.new.tmp``.
3. **Commit**: rename the staging folder to ``<parent>/.<name>.new.tmp``.
4. **Apply**: each figure's temporary onto the figure; ``<name>`` to ``.<name>.old.tmp``; the
   new folder to ``<name>``; delete the old one.

Recovery (:func:`recover`, under the lock, at the start of every write and every read) needs
no journal: it reads the state from which siblings exist. A staging folder is an uncommitted
write: it is deleted with the figure temporaries its manifest names (a manifest cut short means
none was written yet). A ``.new.tmp`` folder is a committed write: step 4 is finished, each
step done at most once. A left ``.old.tmp`` folder is deleted. Readers (:func:`read_experiment`,
:func:`verify_manifest`) read under the same lock, so they see one whole write, never a mix
(a read-only folder, which no run can be writing, is read as it is).

Files and folders get the modes the umask gives (0666 / 0777 & ~umask), never ``mkstemp``'s
0600. A full disk stops the write with one line, the old artefacts kept.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import io
import json
import os
import platform
import re
import secrets
import shutil
import subprocess
from importlib import metadata as importlib_metadata
from pathlib import Path

from replicate.errors import ConfigError

#: The distributions whose versions ``metadata.json`` records (this package's own last).
PACKAGES = ("numpy", "pandas", "scipy", "matplotlib", "hydra-core", "omegaconf", "pvlib", "gymnasium", "torch")
PACKAGES += ("stable-baselines3", "rioual2021-replication")

MANIFEST = "manifest.json"
#: Seconds a second writer (or a reader) of the same experiment waits for the first before
#: giving up; ``REPLICATE_LOCK_TIMEOUT_S`` overrides it.
LOCK_TIMEOUT_S = 600.0
#: The staging, new and old folders of a write of ``<name>`` (:func:`_siblings`).
_SIBLING = re.compile(r"\.(.+)\.(?:staging|new|old)\.tmp")


def output_error(key: str, message: str) -> ConfigError:
    """A result that could not be written (full disk, lock held too long): one line,
    ``KEY: MESSAGE``, shown and exited with code 2 like any other ConfigError."""
    return ConfigError(key, None, message, f"{key}: {message}")


def environment_metadata() -> dict:
    """Python and package versions, and the git commit of the working tree if there is one."""
    return {
        "python": platform.python_version(),
        "packages": {name: _version(name) for name in PACKAGES},
        "git": _git_state(),
        "code_sha256": code_fingerprint(),
    }


def _version(name: str) -> str | None:
    try:
        return importlib_metadata.version(name)
    except importlib_metadata.PackageNotFoundError:
        return None


def code_fingerprint() -> str:
    """SHA-256 of the package's own source and config files: equal only for the same code,
    whether installed, edited in place or committed."""
    root = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    from importlib import resources

    conf = Path(str(resources.files("replicate.conf")))
    for base in (root, conf):
        for path in sorted(p for p in base.rglob("*") if p.suffix in (".py", ".yaml") and "__pycache__" not in p.parts):
            digest.update(str(path.relative_to(base)).encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


#: The repository paths whose difference from the commit makes a run "dirty": the source and
#: the configs, not the result folders and figures the run itself writes.
SOURCE_PATHS = ("src", "conf")


def _git_state() -> dict:
    """``commit``: HEAD of the repository holding this package (None if not in one);
    ``dirty``: whether :data:`SOURCE_PATHS` differ from that commit (tracked changes or new,
    not ignored files)."""

    def git(*args, cwd=None):
        cwd = cwd or Path(__file__).resolve().parent
        return subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, timeout=5)

    try:
        top, commit = git("rev-parse", "--show-toplevel"), git("rev-parse", "HEAD")
        if top.returncode or commit.returncode:
            return {"commit": None, "dirty": None}
        dirty = git("status", "--porcelain", "--untracked-files=all", "--", *SOURCE_PATHS, cwd=top.stdout.strip())
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}
    return {"commit": commit.stdout.strip(), "dirty": None if dirty.returncode else bool(dirty.stdout.strip())}


def figure_png(fig, dpi: int = 150) -> bytes:
    """Render a matplotlib figure to PNG bytes and close it."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


# --------------------------------------------------------------------------------------------
# Lock, files
# --------------------------------------------------------------------------------------------


def lock_timeout_s() -> float:
    """``REPLICATE_LOCK_TIMEOUT_S`` (seconds, >= 0), or :data:`LOCK_TIMEOUT_S`.

    Raises:
        ConfigError: the variable is not a number >= 0.
    """
    text = os.environ.get("REPLICATE_LOCK_TIMEOUT_S")
    if text is None:
        return LOCK_TIMEOUT_S
    with contextlib.suppress(ValueError):
        if float(text) >= 0:  # not NaN
            return float(text)
    raise ConfigError("REPLICATE_LOCK_TIMEOUT_S", text, "a number of seconds >= 0")


@contextlib.contextmanager
def lock(results_dir: Path):
    """Hold the lock serialising the writers and readers of ``results_dir``.

    Raises:
        ConfigError: another run held it for :func:`lock_timeout_s`, or that is not a number >= 0.
    """
    from filelock import FileLock, Timeout

    results_dir, timeout_s = Path(results_dir), lock_timeout_s()
    path = results_dir.parent / f".{results_dir.name}.lock"
    file_lock = FileLock(str(path), mode=0o666 & ~_umask())
    try:
        held = file_lock.acquire(timeout=timeout_s)
    except Timeout:
        raise output_error(
            str(results_dir),
            f"another run has been writing it for {timeout_s:.0f} s (lock {path}); wait for it to finish",
        ) from None
    with held:  # released on the way out
        yield


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _write_file(path: Path, data: bytes) -> None:
    """Write ``path`` whole and fsync it; a new file gets mode 0666 & ~umask (``open``'s)."""
    with open(path, "wb") as file:
        file.write(data)
        file.flush()
        os.fsync(file.fileno())


def _fsync_dir(path: Path) -> None:
    """Make the renames in folder ``path`` durable (where the system allows it)."""
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Replace one file atomically: a temporary beside it, fsynced, then ``os.replace``."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")
    try:
        _write_file(tmp, data)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


# --------------------------------------------------------------------------------------------
# Write, recover, read
# --------------------------------------------------------------------------------------------


def _siblings(results_dir: Path) -> tuple[Path, Path, Path]:
    """The staging, new and old folders of ``results_dir``, beside it (one file system)."""
    parent, name = results_dir.parent, results_dir.name
    return parent / f".{name}.staging.tmp", parent / f".{name}.new.tmp", parent / f".{name}.old.tmp"


def _figure_tmp(figure: Path) -> Path:
    return figure.with_name(f".{figure.name}.new.tmp")


def _listed(folder: Path, results_dir: Path) -> dict[Path, str]:
    """``folder``'s manifest as {path the file has once ``folder`` is ``results_dir``: SHA-256};
    empty if the manifest is missing or cut short."""
    try:
        files = json.loads((folder / MANIFEST).read_text())["files"]
        return {Path(os.path.normpath(results_dir / rel)): digest for rel, digest in files.items()}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return {}


def _outside(folder: Path, results_dir: Path) -> list[Path]:
    """The figures outside ``results_dir`` that ``folder``'s manifest lists."""
    return [p for p in _listed(folder, results_dir) if p.parent != Path(os.path.normpath(results_dir))]


def recover(results_dir: Path) -> None:
    """Finish or undo an interrupted write of ``results_dir`` (call with its lock held)."""
    results_dir = Path(results_dir)
    staging, new, old = _siblings(results_dir)
    if staging.exists():  # not committed: undo
        for figure in _outside(staging, results_dir):
            _figure_tmp(figure).unlink(missing_ok=True)
        shutil.rmtree(staging)
    if new.exists():  # committed: finish
        for figure in _outside(new, results_dir):
            if _figure_tmp(figure).exists():
                os.replace(_figure_tmp(figure), figure)
                _fsync_dir(figure.parent)
        if results_dir.exists():
            os.replace(results_dir, old)
        os.replace(new, results_dir)
        _fsync_dir(results_dir.parent)
    if old.exists():
        shutil.rmtree(old)


def write_experiment(results_dir: Path, files: dict[str, bytes | str], figures: dict[Path, bytes]) -> list[Path]:
    """Replace ``results_dir`` with ``files`` and write each figure, all or nothing.

    Args:
        results_dir: e.g. ``data/results/fig3``; its old files not in ``files`` go.
        files: file name -> content (str is written as UTF-8).
        figures: destination path -> PNG bytes (in ``results_dir`` for a sweep job).

    Returns:
        The paths written (``manifest.json`` included).

    Raises:
        ConfigError: the lock was held too long (or ``REPLICATE_LOCK_TIMEOUT_S`` is not a number
            >= 0), or the disk is full (old artefacts kept).
    """
    results_dir = Path(results_dir)
    try:
        results_dir.parent.mkdir(parents=True, exist_ok=True)
        with lock(results_dir):
            recover(results_dir)
            try:
                return _write(results_dir, files, figures)
            except BaseException:
                with contextlib.suppress(OSError):
                    recover(results_dir)  # undo before the commit, finish after it
                raise
    except OSError as exc:
        if exc.errno in (errno.ENOSPC, errno.EDQUOT):
            raise output_error(
                str(results_dir),
                "no space left on the device; the previous results are kept (free some space and run again)",
            ) from None
        raise


def _write(results_dir: Path, files: dict, figures: dict) -> list[Path]:
    """Steps 2-4 of the module's scheme (lock held, nothing to recover)."""
    here = Path(os.path.abspath(results_dir))
    outside = {Path(dest): png for dest, png in figures.items() if Path(os.path.abspath(dest)).parent != here}
    contents = {name: (c.encode() if isinstance(c, str) else c) for name, c in files.items()}
    contents |= {Path(dest).name: png for dest, png in figures.items() if Path(dest) not in outside}
    relative = {os.path.relpath(os.path.abspath(dest), here).replace(os.sep, "/"): png for dest, png in outside.items()}
    digests = {name: hashlib.sha256(data).hexdigest() for name, data in (contents | relative).items()}
    staging, new, _ = _siblings(results_dir)
    os.mkdir(staging)
    for name, data in contents.items():
        _write_file(staging / name, data)
    _write_file(staging / MANIFEST, dumps_json({"files": digests}).encode())
    _fsync_dir(staging)
    for dest, png in outside.items():
        dest.parent.mkdir(parents=True, exist_ok=True)
        _write_file(_figure_tmp(dest), png)
        _fsync_dir(dest.parent)
    os.replace(staging, new)  # the commit point
    _fsync_dir(results_dir.parent)
    recover(results_dir)  # step 4
    return [results_dir / name for name in [*contents, MANIFEST]] + list(outside)


@contextlib.contextmanager
def _settled(results_dir: Path):
    """Hold ``results_dir``'s lock, any interrupted write recovered; a folder that cannot be
    locked (a read-only checkout: no writer there) is read as it is; nothing is created for a
    folder that does not exist."""
    with contextlib.ExitStack() as stack:
        with contextlib.suppress(OSError):  # not lockable, or not recoverable: read as it is
            if any(p.exists() for p in (results_dir, *_siblings(results_dir))):
                stack.enter_context(lock(results_dir))
                recover(results_dir)
        yield


def read_experiment(results_dir: Path) -> dict[str, bytes]:
    """The files of ``results_dir`` (name -> bytes, ``{}`` if there is none), all of one write."""
    results_dir = Path(results_dir)
    with _settled(results_dir):
        if not results_dir.is_dir():
            return {}
        return {p.name: p.read_bytes() for p in sorted(results_dir.iterdir()) if p.is_file() and p.name[0] != "."}


def read_results(root: Path, names=None) -> dict[str, dict[str, bytes]]:
    """Every experiment folder under ``root`` (those of ``names`` if given), even one in the
    middle of its swap, -> its files (:func:`read_experiment`); interrupted writes recovered."""
    found = set()
    for path in Path(root).iterdir():
        match = _SIBLING.fullmatch(path.name)
        if path.is_dir() and (path.name[0] != "." or match):
            found.add(match[1] if match else path.name)
    out = {name: read_experiment(Path(root) / name) for name in sorted(found) if names is None or name in names}
    return {name: files for name, files in out.items() if files}


def verify_manifest(results_dir: Path) -> bool:
    """Whether ``results_dir`` holds a complete result: its manifest exists and every file it
    lists exists with the recorded SHA-256."""
    results_dir = Path(results_dir)
    with _settled(results_dir):
        listed = _listed(results_dir, results_dir)
        try:
            return bool(listed) and all(hashlib.sha256(p.read_bytes()).hexdigest() == d for p, d in listed.items())
        except OSError:
            return False


def dumps_json(obj) -> str:
    return json.dumps(obj, indent=2, sort_keys=True, default=_json_default) + "\n"


def _json_default(obj):
    import numpy as np

    if isinstance(obj, (np.generic, np.ndarray)):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")
