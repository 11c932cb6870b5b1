"""Writing an experiment's artefacts: all or nothing, one writer at a time.

An experiment's artefacts are its folder of tables and metadata (``data/results/<exp>/``, or a
sweep job's folder) and its figures (``paper/figures/<exp>.png``, or inside the job's folder).
They stay plain files, tracked by git, and are replaced as one transaction:

1. **Lock.** Writers of the same folder are serialised by a ``filelock`` on
   ``<parent>/.<name>.lock`` (an OS lock: it dies with its process, so it is never stale). A
   second run waits up to ``lock_timeout_s`` and then stops with a one-line message.
2. **Stage.** The journal ``<parent>/.<name>.journal.json`` is written in state ``staging``,
   listing every temporary the write will create; then every new file is written complete and
   fsynced as a temporary *beside its destination* (``.<file>.<token>.tmp``, same folder, so
   the rename below stays on one file system).
3. **Commit.** The journal is rewritten (atomically, via its own temporary and ``os.replace``)
   in state ``commit``: the renames to perform and the old files the new version no longer
   has. This single rename is the commit point.
4. **Apply.** Each temporary is ``os.replace``-d onto its destination, the old files are
   deleted, and the journal is removed.

Recovery (:func:`recover`) runs at the start of every write and of every reader
(:func:`replicate.claims.load_results`, :func:`verify_manifest`): a journal in state
``commit`` is rolled forward (the renames and deletions not done yet are done), a journal in
state ``staging`` is rolled back (its temporaries are removed), and stray temporaries of the
folder without a journal are removed. So whatever signal arrives whenever, the next start sees
the complete old version or the complete new one, never a mix and no leftovers.

Each folder gets a ``manifest.json``: the SHA-256 of every file written in the same
transaction (figures outside the folder by their path relative to it). A run is complete only
if every listed file exists with its checksum (:func:`verify_manifest`).

Files and folders are created with the modes the umask gives (0666 / 0777 & ~umask), never the
0600 / 0700 of ``mkstemp`` / ``mkdtemp``.

Test hook: ``REPLICATE_FAULT_AT=<phase>[:<SIGNAL>]`` makes the writer send itself the signal
(``KILL`` by default, ``INT``, ``ENOSPC`` to simulate a full disk, or ``SLEEP`` to hold the
lock 2 s) at that phase of :data:`PHASES`; ``REPLICATE_LOCK_TIMEOUT_S`` sets how long a second
writer waits (default :data:`LOCK_TIMEOUT_S`).
"""

from __future__ import annotations

import errno
import hashlib
import io
import json
import os
import platform
import secrets
import signal
import subprocess
import sys
from importlib import metadata as importlib_metadata
from pathlib import Path

from replicate.errors import ConfigError

PACKAGES = (
    "numpy",
    "pandas",
    "scipy",
    "matplotlib",
    "hydra-core",
    "omegaconf",
    "pvlib",
    "gymnasium",
    "torch",
    "stable-baselines3",
)

#: Write phases, in order, at which :envvar:`REPLICATE_FAULT_AT` can inject a fault.
PHASES = ("locked", "journal_staging", "staging", "staged", "committed", "renaming", "renamed", "deleted")
MANIFEST = "manifest.json"
TMP_SUFFIX = ".tmp"
#: Seconds a second writer of the same experiment waits for the first before giving up.
LOCK_TIMEOUT_S = 600.0


class OutputError(ConfigError):
    """A result could not be written (full disk, lock held too long): one line for the user,
    shown and exited with code 2 like any :class:`~replicate.errors.ConfigError`.

    Args:
        key: the config key or path concerned, e.g. ``data/results/fig3``.
        message: what happened and what is needed.
    """

    def __init__(self, key: str, message: str):
        self.key, self.value, self.allowed = key, None, message
        ValueError.__init__(self, f"{key}: {message}")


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
    return {
        "python": platform.python_version(),
        "packages": versions,
        "git": _git_state(),
        "code_sha256": code_fingerprint(),
    }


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
    here = Path(__file__).resolve().parent
    try:
        top = subprocess.run(
            ["git", "rev-parse", "--show-toplevel"], cwd=here, capture_output=True, text=True, timeout=5
        )
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5)
        if top.returncode or commit.returncode:
            return {"commit": None, "dirty": None}
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=all", "--", *SOURCE_PATHS],
            cwd=top.stdout.strip(),
            capture_output=True,
            text=True,
            timeout=5,
        )
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}
    if dirty.returncode:
        return {"commit": commit.stdout.strip(), "dirty": None}
    return {"commit": commit.stdout.strip(), "dirty": bool(dirty.stdout.strip())}


def figure_png(fig, dpi: int = 150) -> bytes:
    """Render a matplotlib figure to PNG bytes and close it."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


# --------------------------------------------------------------------------------------------
# Modes, temporaries, fault hook
# --------------------------------------------------------------------------------------------


def file_mode() -> int:
    """0666 & ~umask: the mode a plain ``open()`` would give a new file."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def _fault(phase: str) -> None:
    """Test hook: act on ``REPLICATE_FAULT_AT=<phase>[:KILL|INT|ENOSPC]`` at ``phase``."""
    spec = os.environ.get("REPLICATE_FAULT_AT")
    if not spec:
        return
    where, _, what = spec.partition(":")
    if where != phase:
        return
    what = what or "KILL"
    if what == "SLEEP":  # hold the lock a while, so a second writer surely overlaps
        import time

        time.sleep(2.0)
        return
    if what == "ENOSPC":
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    os.kill(os.getpid(), getattr(signal, f"SIG{what}"))  # SIGINT: KeyboardInterrupt at the next bytecode


def _tmp_name(dest: Path, token: str) -> Path:
    return dest.with_name(f".{dest.name}.{token}{TMP_SUFFIX}")


def _is_tmp_of(path: Path, names) -> bool:
    """Whether ``path`` is a temporary ``.<name>.<token>.tmp`` of one of ``names``."""
    n = path.name
    if not (n.startswith(".") and n.endswith(TMP_SUFFIX)):
        return False
    stem = n[1 : -len(TMP_SUFFIX)].rpartition(".")[0]
    return stem in names


def _write_file(path: Path, data: bytes) -> None:
    """Create ``path`` (it must not exist) with ``data``, fsynced, mode 0666 & ~umask."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view) :]
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Replace one file atomically (temporary beside it, fsync, ``os.replace``)."""
    path = Path(path)
    tmp = _tmp_name(path, secrets.token_hex(4))
    try:
        _write_file(tmp, data)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def sha256_file(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


# --------------------------------------------------------------------------------------------
# Journal, lock and recovery
# --------------------------------------------------------------------------------------------


def journal_path(results_dir: Path) -> Path:
    results_dir = Path(results_dir)
    return results_dir.parent / f".{results_dir.name}.journal.json"


def lock_path(results_dir: Path) -> Path:
    results_dir = Path(results_dir)
    return results_dir.parent / f".{results_dir.name}.lock"


def lock(results_dir: Path, timeout_s: float = LOCK_TIMEOUT_S):
    """The lock serialising writers (and readers) of ``results_dir``, as a context manager.

    Raises:
        OutputError: another run held it for ``timeout_s`` (on entering the context).
    """
    from filelock import FileLock, Timeout

    results_dir = Path(results_dir)
    path = lock_path(results_dir)

    class _Lock:
        def __enter__(self):
            self._lock = FileLock(str(path), mode=file_mode())
            try:
                self._lock.acquire(timeout=timeout_s)
            except Timeout:
                raise OutputError(
                    str(results_dir),
                    f"another run has been writing it for {timeout_s:.0f} s (lock {path}); wait for it to finish",
                ) from None
            return self

        def __exit__(self, *exc):
            self._lock.release()
            return False

    return _Lock()


def _rel(path: Path, base: Path) -> str:
    return os.path.relpath(os.path.abspath(path), os.path.abspath(base))


def recover(results_dir: Path, extra_dirs=()) -> str | None:
    """Finish or undo an interrupted write of ``results_dir`` (call with its lock held).

    A journal in state ``commit`` is rolled forward, one in state ``staging`` rolled back;
    stray temporaries in ``results_dir`` (and of the folder's files in ``extra_dirs``) are
    removed. Returns ``"rolled forward"``, ``"rolled back"``, ``"cleaned"`` or None (nothing
    to do).
    """
    results_dir = Path(results_dir)
    journal = journal_path(results_dir)
    base = journal.parent
    outcome = None
    entry = None
    if journal.exists():
        try:
            entry = json.loads(journal.read_text())
        except (OSError, ValueError):
            entry = None  # a journal is written whole via os.replace; unreadable means corrupt: undo
        if entry and entry.get("state") == "commit":
            for tmp, dest in entry["renames"]:
                tmp, dest = base / tmp, base / dest
                if tmp.exists():
                    os.replace(tmp, dest)
            for old in entry["deletes"]:
                (base / old).unlink(missing_ok=True)
            outcome = "rolled forward"
        else:
            for tmp, _ in (entry or {}).get("renames", []):
                (base / tmp).unlink(missing_ok=True)
            outcome = "rolled back"
        dirs = {(base / d) for d in (entry or {}).get("dirs", [])}
        for d in dirs:
            _fsync_dir(d)
        journal.unlink(missing_ok=True)
        _fsync_dir(base)
        if outcome == "rolled back":
            _remove_if_empty(results_dir)  # an interrupted first write leaves no empty folder
    # Temporaries without a journal: staged before the journal was (re)written, or the
    # journal's own temporary.
    names = None if entry is None else {Path(d).name for _, d in entry.get("renames", [])}
    stray = [p for p in base.glob(f".{journal.name}.*{TMP_SUFFIX}")]
    if results_dir.is_dir():
        stray += [p for p in results_dir.iterdir() if p.name.startswith(".") and p.name.endswith(TMP_SUFFIX)]
    for d in extra_dirs:
        d = Path(d)
        if d.resolve() != results_dir.resolve() and d.is_dir():
            stray += [p for p in d.glob(f".*{TMP_SUFFIX}") if _is_tmp_of(p, names or _figure_names(results_dir, d))]
    for p in stray:
        p.unlink(missing_ok=True)
        outcome = outcome or "cleaned"
    return outcome


def _remove_if_empty(folder: Path) -> None:
    try:
        folder.rmdir()
    except OSError:
        pass


def _figure_names(results_dir: Path, figures_dir: Path) -> set:
    """Names of figures of ``results_dir`` in ``figures_dir``: ``<name>.png`` and those its
    manifest lists."""
    names = {f"{results_dir.name}.png"}
    try:
        manifest = json.loads((results_dir / MANIFEST).read_text())
        names |= {Path(p).name for p in manifest.get("files", {})}
    except (OSError, ValueError):
        pass
    return names


def recover_quietly(results_dir: Path) -> None:
    """:func:`recover` for readers: under the lock if it can be taken; a read-only checkout
    without a journal is left alone."""
    results_dir = Path(results_dir)
    if not journal_path(results_dir).exists() and not _has_tmp(results_dir):
        return
    try:
        with lock(results_dir, timeout_s=LOCK_TIMEOUT_S):
            recover(results_dir)
    except OSError:
        pass  # read-only: nothing can be repaired; the manifest check still rejects a mix


def _has_tmp(results_dir: Path) -> bool:
    return results_dir.is_dir() and any(
        p.name.startswith(".") and p.name.endswith(TMP_SUFFIX) for p in results_dir.iterdir()
    )


# --------------------------------------------------------------------------------------------
# The transaction
# --------------------------------------------------------------------------------------------


def write_experiment(
    results_dir: Path, files: dict[str, bytes | str], figures: dict[Path, bytes], lock_timeout_s: float | None = None
) -> list[Path]:
    """Replace ``results_dir`` with ``files`` and write each figure, as one transaction.

    Args:
        results_dir: e.g. ``data/results/fig3``; its old files not in ``files`` are removed.
        files: file name -> content (str is written as UTF-8).
        figures: destination path -> PNG bytes (in ``results_dir`` for a sweep job).
        lock_timeout_s: how long to wait for another writer of the same folder (default
            ``REPLICATE_LOCK_TIMEOUT_S`` or :data:`LOCK_TIMEOUT_S`).

    Returns:
        The paths written (``manifest.json`` included).

    Raises:
        OutputError: the lock was held too long, or the disk is full (old results intact).
    """
    results_dir = Path(results_dir)
    if lock_timeout_s is None:
        lock_timeout_s = float(os.environ.get("REPLICATE_LOCK_TIMEOUT_S", LOCK_TIMEOUT_S))
    try:
        results_dir.parent.mkdir(parents=True, exist_ok=True)
        with lock(results_dir, lock_timeout_s):
            _fault("locked")
            return _transaction(results_dir, files, figures)
    except OSError as exc:
        if exc.errno in (errno.ENOSPC, errno.EDQUOT):
            raise OutputError(
                str(results_dir),
                "no space left on the device; the previous results are kept (free some space and run again)",
            ) from None
        raise


def _transaction(results_dir: Path, files: dict, figures: dict) -> list[Path]:
    figures = {Path(dest): png for dest, png in figures.items()}
    recover(results_dir, extra_dirs={d.parent for d in figures})
    results_dir.mkdir(exist_ok=True)
    for dest in figures:
        dest.parent.mkdir(parents=True, exist_ok=True)

    contents: dict[Path, bytes] = {
        results_dir / name: (c.encode() if isinstance(c, str) else c) for name, c in files.items()
    }
    contents.update(figures)
    manifest = {
        "files": {
            _rel(dest, results_dir).replace(os.sep, "/"): sha256_bytes(data)
            for dest, data in sorted(contents.items(), key=lambda kv: str(kv[0]))
        }
    }
    contents[results_dir / MANIFEST] = dumps_json(manifest).encode()

    journal = journal_path(results_dir)
    base = journal.parent
    token = secrets.token_hex(4)
    plan = [(_tmp_name(dest, token), dest) for dest in contents]
    here = results_dir.resolve()
    keep = {dest.name for dest in contents if dest.parent.resolve() == here}
    old = [p for p in results_dir.iterdir() if p.is_file() and not p.name.startswith(".") and p.name not in keep]
    dirs = sorted({_rel(d.parent, base) for _, d in plan} | {"."})
    entry = {
        "renames": [[_rel(t, base), _rel(d, base)] for t, d in plan],
        "deletes": [_rel(p, base) for p in old],
        "dirs": dirs,
    }

    atomic_write_bytes(journal, json.dumps({"state": "staging", **entry}).encode())
    _fault("journal_staging")
    committed = False
    try:
        for i, (tmp, dest) in enumerate(plan):
            _write_file(tmp, contents[dest])
            if i == 0:
                _fault("staging")
        for d in dirs:
            _fsync_dir(base / d)
        _fault("staged")
        atomic_write_bytes(journal, json.dumps({"state": "commit", **entry}).encode())
        _fsync_dir(base)
        committed = True
        _fault("committed")
        for i, (tmp, dest) in enumerate(plan):
            os.replace(tmp, dest)
            if i == 0:
                _fault("renaming")
        _fault("renamed")
        for p in old:
            p.unlink(missing_ok=True)
        _fault("deleted")
    except BaseException:
        # Before the commit point: undo; after it: finish. Either way the folder is whole.
        if not committed:
            for tmp, _ in plan:
                tmp.unlink(missing_ok=True)
            journal.unlink(missing_ok=True)
        else:
            try:
                recover(results_dir)
            except OSError:
                pass  # left for the next start, which rolls the journal forward
        raise
    for d in dirs:
        _fsync_dir(base / d)
    journal.unlink(missing_ok=True)
    _fsync_dir(base)
    return [dest for _, dest in plan]


def verify_manifest(results_dir: Path) -> bool:
    """Whether ``results_dir`` holds a complete result: after recovery, its manifest exists and
    every file it lists exists with the recorded SHA-256."""
    results_dir = Path(results_dir)
    recover_quietly(results_dir)
    try:
        manifest = json.loads((results_dir / MANIFEST).read_text())
        listed = manifest["files"]
        return bool(listed) and all(sha256_file(results_dir / rel) == digest for rel, digest in listed.items())
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return False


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
