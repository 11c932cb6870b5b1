"""Sweeps (Hydra multirun), the command line's side: job folders, their index, failures.

These functions take plain values; Hydra is the command line's (:mod:`replicate.cli`).

- :func:`job_folder_name`: a portable folder name for a job from its overrides: readable
  ``key=value`` parts of ``[A-Za-z0-9._=-]`` joined by ``__``; a part with other characters
  (brackets, colons, backslashes, commas, spaces ...) is cleaned and given a short hash of
  the original, so names stay unique, need no shell quoting and are valid on Windows.
- :func:`run_job`: runs one job; a failure is recorded (``.jobs/<folder>.json`` in the sweep
  folder, with the job's overrides and one-line message), the job's empty folder removed, and
  the sweep goes on with the next point.
- :func:`finish_sweep`: at the end of a sweep, writes ``index.csv`` (folder, overrides,
  status, message) and returns the exit code: 0, 2 if every failure was a user error, else 1.
- :func:`watch_parent`: a worker process (joblib's loky, submitit's local jobs) ends when the
  process that launched the sweep does.
- :func:`load_sweep`: one table of a finished sweep, every job's rows with its overrides as
  columns (for a notebook or a report).
"""

from __future__ import annotations

import contextlib
import csv
import functools
import hashlib
import io
import json
import os
import re
import socket
import sys
import threading
import time
import traceback
from pathlib import Path

from replicate import outputs
from replicate._lazy import pd
from replicate.errors import ConfigError, RewardError

UNSAFE = re.compile(r"[^A-Za-z0-9._=-]+")
#: A sweep's folder name keeps the commas of its swept values.
SWEEP_UNSAFE = re.compile(r"[^A-Za-z0-9._=,-]+")
#: Longest folder name kept readable; longer names are shortened and hashed.
MAX_NAME = 120
RECORDS, INDEX = ".jobs", "index.csv"
#: Environment variable carrying the pid of the process that launched the sweep.
PARENT_PID_ENV = "REPLICATE_SWEEP_PARENT_PID"


def _hash(text: str, n: int = 8) -> str:
    return hashlib.sha256(text.encode()).hexdigest()[:n]


def job_folder_name(overrides, exclude=(), unsafe=UNSAFE) -> str:
    """A portable folder name for a job from its override strings.

    Example: ``["n_seeds=300", "+reward_params.steep=1", "rewards=[R5,my_rewards.py:r_harvest]"]``
    gives ``n_seeds=300__reward_params.steep=1__rewards=R5_my_rewards.py_r_harvest-h1a2b3c4d``
    (parts sorted by key, as Hydra's ``override_dirname``).

    Args:
        overrides: the job's override strings (``key=value``).
        exclude: keys left out of the name (they do not change the numbers).
        unsafe: the characters cleaned from a part (and hashed).
    """
    names = []
    for text in sorted(map(str, overrides), key=lambda text: text.lstrip("+").partition("=")[::2]):
        bare, _, value = text.lstrip("+").partition("=")
        if bare in exclude:
            continue
        name = f"{bare}={value}"
        if unsafe.search(name):
            name = unsafe.sub("_", bare).strip("_") + "=" + unsafe.sub("_", value).strip("_") + f"-h{_hash(text)}"
        names.append(name)
    folder = "__".join(names) or "default"
    if len(folder) > MAX_NAME or folder.endswith("."):
        folder = folder[: MAX_NAME - 10].rstrip("._-") + f"-h{_hash(folder)}"
    return folder


def sweep_folder_name(overrides, exclude=()) -> str:
    """A portable folder name for a whole sweep from its command line's overrides, as
    :func:`job_folder_name` with a swept key's values joined by commas: ``reward_params.beta=0.1,0.3
    seed=0,1`` gives ``reward_params.beta=0.1,0.3__seed=0,1``. The same command names the same
    folder, so a sweep run again resumes there; another sweep has a folder (and an index) of its own."""
    return job_folder_name(overrides, exclude, unsafe=SWEEP_UNSAFE)


# --------------------------------------------------------------------------------------------
# Jobs
# --------------------------------------------------------------------------------------------


def record_job(sweep_dir: Path, folder: str, overrides, status: str, message: str = "") -> None:
    """Write the status record of one job (atomically; the folder's modes follow the umask)."""
    path = Path(sweep_dir) / RECORDS / f"{folder}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    entry = {"folder": folder, "overrides": list(map(str, overrides)), "status": status, "message": message}
    outputs.atomic_write_bytes(path, outputs.dumps_json(entry | {"time": time.time()}).encode())


def run_job(fn, cfg, sweep_dir: Path, folder: str, overrides) -> object:
    """Run one sweep job ``fn(cfg)``, recording its outcome instead of stopping the sweep.

    A user error (:class:`ConfigError`, :class:`RewardError`) is printed as one line; another
    exception as one line too, with its traceback in the record. Either way the job's folder
    is removed if it is empty (Hydra creates it before the job starts) and None is returned,
    so the launcher goes on with the next point. ``KeyboardInterrupt`` stops the sweep.
    """
    job_dir = Path(sweep_dir) / folder
    label = " ".join(map(str, overrides)) or folder
    try:
        written = fn(cfg)
    except Exception as exc:  # noqa: BLE001 - any failure of one point must not stop the others
        user = isinstance(exc, (ConfigError, RewardError))
        said = str(exc) if user else f"{type(exc).__name__}: {exc}"
        print(f"error: job {label}: {said}", file=sys.stderr)
        with contextlib.suppress(OSError):  # not empty (an older complete result) or already gone
            job_dir.rmdir()
        status, message = ("failed", said) if user else ("error", f"{said}\n{traceback.format_exc()}")
        record_job(sweep_dir, folder, overrides, status, message)
        return None
    record_job(sweep_dir, folder, overrides, "skipped" if written == [] else "complete")
    return written


# --------------------------------------------------------------------------------------------
# The end of a sweep
# --------------------------------------------------------------------------------------------


def finish_sweep(sweep_dir: Path, since: float) -> int:
    """Write the sweep's ``index.csv`` and report the failures of the jobs run since ``since``.

    Returns:
        The exit code: 0 if every job of this sweep completed (or was already complete), 2 if
        every failure was a user error, 1 otherwise.
    """
    sweep_dir = Path(sweep_dir)
    records = []
    for path in sorted((sweep_dir / RECORDS).glob("*.json")):
        try:
            records.append(json.loads(path.read_text()))
        except (OSError, ValueError):
            continue  # a record half written by a killed job
    if not records:
        return 0
    buf = io.StringIO()
    rows = [
        [r["folder"], " ".join(r["overrides"]), r["status"], (r["message"].splitlines() or [""])[0]] for r in records
    ]
    csv.writer(buf, lineterminator="\n").writerows([["folder", "overrides", "status", "message"], *rows])
    outputs.atomic_write_bytes(sweep_dir / INDEX, buf.getvalue().encode())
    failed = [r for r in records if r.get("time", 0) >= since and r["status"] in ("failed", "error")]
    if not failed:
        return 0
    print(f"error: {len(failed)} job(s) of the sweep failed (see {sweep_dir / INDEX}):", file=sys.stderr)
    for r in failed:
        print(f"  {' '.join(r['overrides'])}: {r['message'].splitlines()[0]}", file=sys.stderr)
    return 2 if all(r["status"] == "failed" for r in failed) else 1


def load_sweep(folder, table: str) -> pd.DataFrame:
    """One tidy table of a sweep: ``<table>.csv`` of every job its ``index.csv`` lists as
    complete (or skipped: complete before), with one column per override of the job in front
    (``reward_params.beta``, ``seed`` ...; a number or boolean parsed as one, other values as
    written; a key the table has a column of already, such as ``n_seeds``, is the table's). Example::

        df = load_sweep("data/sweeps/fig3/reward_params.beta=0.1,0.5__seed=0,1", "summary")
        df.groupby(["reward_params.beta", "reward", "activity"])["consumption_norm"].mean()

    Args:
        folder: the sweep's folder, ``data/sweeps/<experiment>/<the sweep's overrides>/``.
        table: the stem of a CSV its jobs wrote (``summary``, ``consumption`` ... of fig3).
    """
    index = pd.read_csv(Path(folder) / INDEX, keep_default_na=False)
    frames = []
    for job in index[index["status"].isin(["complete", "skipped"])]["folder"]:
        overrides = json.loads((Path(folder) / job / "overrides.json").read_text())
        columns = dict(o.lstrip("+~").partition("=")[::2] for o in overrides)
        frame = pd.read_csv(Path(folder) / job / f"{table}.csv")
        own = {key: _parsed(value) for key, value in columns.items() if key not in frame}
        frames.append(pd.concat([pd.DataFrame(own, index=frame.index), frame], axis=1))
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def _parsed(value: str):
    """An override's value as a number or boolean where it is one (JSON's scalars), else the text."""
    with contextlib.suppress(ValueError):
        parsed = json.loads(value)
        if isinstance(parsed, (int, float, bool)):
            return parsed
    return value


# --------------------------------------------------------------------------------------------
# Workers end with their parent
# --------------------------------------------------------------------------------------------

_launched: list[Path] = []  # the sweep folder this process launched (mark_parent)


def mark_parent(sweep_dir: Path | None = None) -> None:
    """Called in the process that launches a sweep (in ``sweep_dir``): its workers on this
    machine will watch it."""
    os.environ[PARENT_PID_ENV] = f"{socket.gethostname()}:{os.getpid()}"
    _launched[:] = [] if sweep_dir is None else [Path(sweep_dir)]


def drop_empty_jobs() -> None:
    """Remove the empty job folders of the sweep this process launched (an interrupted job's),
    and the sweep's folder if nothing else is left in it."""
    for folder in [p for d in _launched if d.is_dir() for p in d.iterdir()] + _launched:
        with contextlib.suppress(OSError):  # not empty, or not a folder
            folder.rmdir()
    _launched.clear()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    with contextlib.suppress(OSError, IndexError):  # a killed parent not yet reaped is a zombie: dead for us
        return Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0] != "Z"
    return True


@functools.cache  # once per process
def watch_parent() -> None:
    """In a worker of a sweep on this machine, end this process when the sweep's process ends.

    The sweep's process is named by :data:`PARENT_PID_ENV` (host and pid); a job on another
    machine (SLURM) does not watch. A daemon thread polls the parent twice a second and exits at once when it
    has gone (or if it already had when the worker started). An interrupted write is recovered
    by the next start (see :mod:`replicate.outputs`).
    """
    host, _, pid = os.environ.get(PARENT_PID_ENV, "").rpartition(":")
    if not pid.isdigit() or host != socket.gethostname() or int(pid) == os.getpid():
        return
    parent = int(pid)
    direct = os.getppid() == parent

    def gone() -> bool:
        return (direct and os.getppid() != parent) or not _alive(parent)

    if gone():
        os._exit(1)

    def watch():
        while not gone():
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="replicate-watch-parent", daemon=True).start()
