"""Runs never leave a half state (issue 11): a signal at any step of a write leaves the complete
old artefacts or the complete new ones; a reader never sees a mix; concurrent writers end with one
consistent result; user-fixable faults (unwritable folders, a cache path that is a file, a full
disk, too little memory, non-finite physics) stop before any computation with one line and exit
code 2; sweeps survive a bad point; modes follow the umask.

Faults are injected by the tests, never by timing: a child process patches its own file
operations (:data:`FAULTS`) and stops itself at the n-th one; production code has no hook.
"""

import contextlib
import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from conftest import Forked, warm

from replicate import outputs

SMALL = ["n_seeds=2", "node.days=1"]
#: Where ``+exp=fig3 *SMALL`` writes: not the experiment's own configuration, a folder of its own.
FIG3 = "fig3-n_seeds=2__node.days=1.0"


def sigint_as_a_terminal_gives_it() -> None:
    """Run in a child before exec: SIGINT raises KeyboardInterrupt there, whatever this process
    inherited (a shell's background job starts with SIGINT ignored, and Python keeps it so)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def snapshot(root: Path) -> dict:
    """Every file under ``root`` (lock files aside) -> its bytes."""
    return {
        p.relative_to(root).as_posix(): p.read_bytes()
        for p in sorted(root.rglob("*"))
        if p.is_file() and not p.name.endswith(".lock")
    }


def leftovers(root: Path) -> list:
    """replicate.outputs' temporaries under ``root``: staged, new or old folders, figures' temporaries."""
    return [p.relative_to(root).as_posix() for p in root.rglob("*") if p.name.endswith(".tmp")]


# --- 1. a signal at every step of a write; readers during writes --------------------------------

#: Run first in a child: ``fail_at(n, how, match)`` patches the file operations a write is made
#: of, and interrupts the process at the n-th of those whose first argument contains ``match``.
FAULTS = textwrap.dedent('''
    import os, shutil, signal, sys


    def fail_at(n, how, match=""):
        """SIGKILL (how "KILL") or SIGINT's KeyboardInterrupt (how "INT") before the n-th
        operation (a folder's creation, a rename, a deletion), or half way through a write;
        n < 0: none, each operation printed to stderr."""
        count = [0]

        def wrap(name, fn):
            def op(*args, **kwargs):
                if match not in str(args[0]):
                    return fn(*args, **kwargs)
                i, count[0] = count[0], count[0] + 1
                if n < 0:
                    print("op", name, *(a for a in args[:2] if isinstance(a, (str, os.PathLike))), file=sys.stderr)
                if i == n:
                    if name == "write":
                        fn(args[0], bytes(args[1])[: len(args[1]) // 2])
                    if how == "KILL":
                        os.kill(os.getpid(), signal.SIGKILL)
                    signal.default_int_handler(signal.SIGINT, None)
                return fn(*args, **kwargs)

            return op

        for name in ("mkdir", "write", "replace", "unlink"):
            setattr(os, name, wrap(name, getattr(os, name)))
        shutil.rmtree = wrap("rmtree", shutil.rmtree)
''')

WRITER = FAULTS + textwrap.dedent("""
    from pathlib import Path
    from replicate import outputs


    def write(root, version):
        files = {"summary.csv": f"version,{version}\\n", "metadata.json": f'{{"version": "{version}"}}\\n'}
        if version == "old":
            files["only_old.csv"] = "a file the new version does not have\\n"
        outputs.write_experiment(root / "data/results/fig3", files,
                                 {root / "paper/figures/fig3.png": f"png {version}".encode()})


    if __name__ == "__main__":
        fail_at(int(sys.argv[3]), *sys.argv[4:])
        write(Path(sys.argv[1]), sys.argv[2])
""")


def write_clean(root: Path, version: str) -> None:
    """WRITER's write of ``version``, in this process: nothing to interrupt."""
    namespace = {"__name__": "writer"}
    exec(WRITER, namespace)
    namespace["write"](root, version)


def forked(fn, *args, stderr: Path | None = None) -> int:
    """Run ``fn(*args)`` in a child forked from this process, its stderr into the file
    ``stderr`` if given, and wait for it: its exit code as :mod:`subprocess` gives it (``-N``:
    killed by signal N; 1: an exception, KeyboardInterrupt included; a SystemExit's code). The
    child is a process of its own, as one the command line starts, without the second or more
    of imports a fresh interpreter pays (the package is already imported here)."""
    return os.waitstatus_to_exitcode(os.waitpid(forked_async(fn, *args, stderr=stderr), 0)[1])


def forked_async(fn, *args, stderr: Path | None = None, **kwargs) -> int:
    """:func:`forked`'s child started, not waited for: its pid."""
    pid = os.fork()
    if pid == 0:  # the child: never back into pytest
        code = 1
        try:
            if stderr is not None:
                sys.stderr = open(stderr, "w", buffering=1)  # noqa: SIM115 -- closed by the exit
            sigint_as_a_terminal_gives_it()
            fn(*args, **kwargs)
            code = 0
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        except BaseException:  # noqa: BLE001 -- as the interpreter would: a traceback, exit 1
            import traceback

            traceback.print_exc()
        finally:
            sys.stderr.flush()
            os._exit(code)
    return pid


def faulty(n: int, how: str, match: str) -> dict:
    """A namespace of :data:`FAULTS` whose ``fail_at(n, how, match)`` has patched this process's
    file operations (call it in a forked child only)."""
    namespace = {"__name__": "faults"}
    exec(WRITER, namespace)
    namespace["fail_at"](n, how, match)
    return namespace


class Written:
    """A forked WRITER's ``returncode`` and ``stderr``, as :class:`subprocess.CompletedProcess` has them."""

    def __init__(self, returncode: int, stderr: str):
        self.returncode, self.stderr = returncode, stderr


def write_version(root: Path, version: str, n: int = -1, how: str = "KILL", match: str = "") -> Written:
    """WRITER's write of ``version`` in a forked child, interrupted at its ``n``-th operation
    (of those on a path containing ``match``)."""
    err = root.parent / f".{root.name}-{version}-{n}.stderr"
    code = forked(lambda: faulty(n, how, match)["write"](root, version), stderr=err)
    text = err.read_text()
    err.unlink()
    return Written(code, text)


def expected(root: Path, version: str) -> dict:
    """The snapshot of a clean write of ``version`` in a fresh folder."""
    fresh = root.parent / f"expected-{version}"
    if not fresh.exists():
        fresh.mkdir()
        write_clean(fresh, version)
    return snapshot(fresh)


def operations(tmp_path: Path) -> list[str]:
    """The file operations of WRITER's write of "new" over "old", in order."""
    root = tmp_path / "count"
    root.mkdir()
    write_clean(root, "old")
    proc = write_version(root, "new")
    assert proc.returncode == 0, proc.stderr
    return [line for line in proc.stderr.splitlines() if line.startswith("op ")]


@pytest.mark.parametrize("how", ["KILL", "INT"])
def test_a_signal_at_any_step_of_a_write_leaves_the_old_or_the_new_artefacts_whole(tmp_path, how):
    ops = operations(tmp_path)
    commit = next(i for i, op in enumerate(ops) if op.startswith("op replace") and ".fig3.staging.tmp" in op)
    assert [op.split()[1] for op in ops[commit + 1 : commit + 5]] == ["replace"] * 3 + ["rmtree"]  # figure, swap
    old, new = expected(tmp_path, "old"), expected(tmp_path, "new")
    for n, op in enumerate(ops):
        root = tmp_path / f"at-{n}"
        root.mkdir()
        write_clean(root, "old")  # the result there before: only the new write is interrupted
        proc = write_version(root, "new", n, how)
        assert proc.returncode != 0, op  # it was interrupted
        # The next reader recovers: exactly one whole version, no leftovers; so does the next write.
        assert outputs.verify_manifest(root / "data/results/fig3"), op
        after = snapshot(root)
        assert after == (new if n > commit else old), (op, sorted(after))  # the commit point decides
        assert leftovers(root) == [], op
        write_clean(root, "new")
        assert snapshot(root) == new, op


def test_an_interrupted_first_write_leaves_nothing(tmp_path):
    proc = write_version(tmp_path, "new", 1, match=".fig3.staging.tmp")  # at the commit: all staged
    assert proc.returncode == -signal.SIGKILL
    assert outputs.read_results(tmp_path / "data/results") == {}
    assert not (tmp_path / "data/results/fig3").exists()
    assert leftovers(tmp_path) == [] and not list((tmp_path / "paper/figures").iterdir())


#: Writes fig3's folder again and again (two tables of the same version each time) until killed.
REWRITER = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from replicate import outputs

    root = Path(sys.argv[1])
    for version in range(10**9):
        table = f"version\\n{version}\\n"
        outputs.write_experiment(root / "data/results/fig3", {"consumption.csv": table, "summary.csv": table},
                                 {root / "paper/figures/fig3.png": f"png {version}".encode()})
        time.sleep(0.02)  # the reader gets its turn at the lock
""")


def test_a_reader_never_sees_a_mix_of_two_writes(tmp_path):
    """claims.load_results (the report's reader) and verify_manifest, while another process
    rewrites the folder: every read is one whole write (issue 23 item 3)."""
    from replicate.claims import load_results

    writer = subprocess.Popen([sys.executable, "-c", REWRITER, str(tmp_path)], stderr=subprocess.PIPE, text=True)
    folder = tmp_path / "data/results/fig3"
    try:
        for _ in range(600):
            if (folder / "manifest.json").exists() or writer.poll() is not None:
                break
            time.sleep(0.05)
        seen, deadline = set(), time.monotonic() + 60.0
        while len(seen) < 10 and time.monotonic() < deadline and writer.poll() is None:
            tables = load_results(tmp_path / "data/results")["fig3"]
            versions = {int(t["version"].iloc[0]) for t in tables.values()}
            assert len(tables) == 2 and len(versions) == 1, versions
            seen |= versions
            assert outputs.verify_manifest(folder)
            time.sleep(0.02)  # the writer gets its turn
    finally:
        writer.kill()
        err = writer.communicate()[1]
    assert writer.returncode == -signal.SIGKILL, err
    assert len(seen) >= 10  # the folder really was rewritten while it was read


def test_a_killed_cli_run_is_recovered_by_the_next_reader(tmp_path, main_in_process):
    from replicate.claims import load_results

    assert main_in_process("+exp=fig3", *SMALL, cwd=tmp_path).returncode == 0  # the result there before
    # killed between the two renames of the swap: the old folder moved aside, the new not yet in place
    # skip_completed=false changes no number (the same folder) and is recorded: the new write
    code = forked(cli_in, tmp_path, ["+exp=fig3", *SMALL, "skip_completed=false"], f".{FIG3}.new.tmp")
    assert code == -signal.SIGKILL
    assert not (tmp_path / "data/results" / FIG3).exists()
    results = load_results(tmp_path / "data/results")  # a reader rolls the committed write forward
    assert set(results) == {FIG3} and leftovers(tmp_path) == []
    assert outputs.verify_manifest(tmp_path / "data/results" / FIG3)
    meta = json.loads((tmp_path / "data/results" / FIG3 / "metadata.json").read_text())
    assert meta["config"]["skip_completed"] is False


# --- 2. concurrent writers ---------------------------------------------------------------------


def cli_in(folder: Path, argv: list, kill_at: str | None = None, slow_write_s: float = 0.0) -> None:
    """``python -m replicate ARGV`` in ``folder``, in this process (call it in a :func:`forked`
    child): SIGKILLed at the first file operation on a path containing ``kill_at``, or holding
    the lock ``slow_write_s`` before it writes."""
    from replicate import cli

    os.environ.pop("HYDRA_FULL_ERROR", None)
    os.chdir(folder)
    if kill_at is not None:
        faulty(0, "KILL", kill_at)
    if slow_write_s:
        write = outputs._write
        outputs._write = lambda *args: time.sleep(slow_write_s) or write(*args)
    cli.main(argv)


def test_two_concurrent_runs_end_with_one_consistent_result(tmp_path):
    args = ["+exp=fig3", *SMALL]
    # The slow one holds the lock 2 s once it has it, so the other surely has to wait for it.
    warm()  # the command line's imports here, once, not in each child
    children = []
    for slow in (2.0, 0.0):
        err = tmp_path.parent / f".{tmp_path.name}-{slow}.stderr"
        children.append((forked_async(cli_in, tmp_path, args, slow_write_s=slow, stderr=err), err))
    for pid, err in children:
        code = os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])
        assert code == 0, err.read_text()
    folder = tmp_path / "data/results" / FIG3
    assert outputs.verify_manifest(folder)  # tables, metadata and figure of one and the same run
    manifest = json.loads((folder / "manifest.json").read_text())["files"]
    assert "fig3.png" in manifest and leftovers(tmp_path) == []


def test_a_second_writer_that_waits_too_long_stops_with_one_line(tmp_path, main_in_process):
    folder = tmp_path / "data/results" / FIG3
    folder.parent.mkdir(parents=True)
    with outputs.lock(folder):  # another lock of the same file, even in this process, has to wait
        proc = main_in_process("+exp=fig3", *SMALL, cwd=tmp_path, env={"REPLICATE_LOCK_TIMEOUT_S": "0.5"})
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "another run" in proc.stderr
    assert not folder.exists() and leftovers(tmp_path) == []


def test_a_lock_timeout_that_is_not_a_number_is_one_line(tmp_path, main_in_process):
    proc = main_in_process("+exp=fig3", *SMALL, cwd=tmp_path, env={"REPLICATE_LOCK_TIMEOUT_S": "soon"})
    assert_one_line(proc, "REPLICATE_LOCK_TIMEOUT_S")
    assert "'soon'" in proc.stderr and not (tmp_path / "data").exists()


# --- 3. unwritable folders, a cache path that is a file, a full disk ----------------------------


@contextlib.contextmanager
def read_only(path: Path):
    """Make ``path`` read-only for this user: chmod 0555, or, for root (who writes anyway), a
    read-only bind mount of the folder onto itself; skip if neither is possible."""
    if os.geteuid() != 0:
        path.chmod(0o555)
        try:
            yield
        finally:
            path.chmod(0o755)
        return
    mount = shutil.which("mount")
    ok = (
        mount
        and subprocess.run([mount, "--bind", "-o", "ro", str(path), str(path)], capture_output=True).returncode == 0
    )
    if not ok:
        pytest.skip(
            "running as root without permission to mount: a read-only folder cannot be made "
            "(root writes into a chmod 0555 folder)"
        )
    try:
        yield
    finally:
        subprocess.run([shutil.which("umount"), str(path)], check=True)


def assert_one_line(proc, key):
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and key in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr


@pytest.mark.parametrize(
    "folder, key",
    [
        ("data/results", "paths.results"),
        ("paper/figures", "paths.figures"),
        ("data/results/fig3", "paths.results"),
        (".", "paths.results"),
    ],
)
def test_an_unwritable_folder_stops_before_the_computation(tmp_path, main_in_process, folder, key):
    work = tmp_path / "work"
    (work / "data/results/fig3").mkdir(parents=True)
    (work / "paper/figures").mkdir(parents=True)
    (work / "data/results/fig3/summary.csv").write_text("old\n")
    before = snapshot(work)
    with read_only(work / folder):  # the experiment's own configuration: it writes these folders
        proc = main_in_process("+exp=fig3", cwd=work)
    assert_one_line(proc, key)
    assert "s ->" not in proc.stdout  # nothing was computed
    assert snapshot(work) == before and leftovers(work) == []


def test_a_result_in_a_read_only_folder_can_be_read(tmp_path):
    folder = tmp_path / "data/results/fig3"
    outputs.write_experiment(folder, {"summary.csv": "a\n1\n"}, {})
    (folder.parent / ".fig3.lock").unlink(missing_ok=True)  # as in a fresh read-only checkout
    with read_only(folder.parent):  # no lock can be taken there: read as it is
        assert outputs.verify_manifest(folder) and set(outputs.read_results(folder.parent)) == {"fig3"}


def test_a_cache_path_that_is_a_file_names_paths_cache(tmp_path, main_in_process):
    (tmp_path / "cachefile").write_text("not a folder\n")
    proc = main_in_process("+exp=fig4", *SMALL, "paths.cache=cachefile", cwd=tmp_path)
    assert_one_line(proc, "paths.cache")
    assert not (tmp_path / "data").exists()


def test_a_full_disk_during_the_write_keeps_the_old_results(tmp_path, main_in_process, monkeypatch):
    assert main_in_process("+exp=fig3", *SMALL, cwd=tmp_path).returncode == 0
    before = snapshot(tmp_path)
    write, count = outputs._write_file, []

    def second_file_fills_the_disk(path, data):
        count.append(path)
        if len(count) == 2:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        write(path, data)

    monkeypatch.setattr(outputs, "_write_file", second_file_fills_the_disk)
    proc = main_in_process("+exp=fig3", *SMALL, cwd=tmp_path)
    assert_one_line(proc, f"data/results/{FIG3}")
    assert "space" in proc.stderr and len(count) == 2
    assert snapshot(tmp_path) == before and leftovers(tmp_path) == []


def test_too_little_free_disk_stops_before_the_computation(tmp_path, main_in_process, monkeypatch):
    from replicate import preflight

    monkeypatch.setattr(preflight, "MIN_FREE_BYTES", 10**18)
    proc = main_in_process("+exp=fig3", *SMALL, cwd=tmp_path)
    assert_one_line(proc, "paths.results")
    assert not (tmp_path / "data").exists()


# --- 4. memory ---------------------------------------------------------------------------------


def test_too_many_seeds_for_the_memory_stop_at_once_with_a_suggestion(tmp_path, main_in_process):
    proc = main_in_process("+exp=fig3", "n_seeds=10000000000", cwd=tmp_path)
    assert_one_line(proc, "n_seeds")
    assert "GiB available" in proc.stderr and "sweep over seed" in proc.stderr and "n_seeds<=" in proc.stderr
    assert not (tmp_path / "data").exists()


def test_the_memory_estimate_grows_with_seeds_arms_and_the_recorded_policy():
    from replicate.engine import estimate_memory_bytes
    from replicate.models.body_node import BodyNode

    node = BodyNode(days=1)
    one = estimate_memory_bytes(node, 5, 100)
    assert estimate_memory_bytes(node, 5, 200) == pytest.approx(2 * one, rel=0.01)
    assert estimate_memory_bytes(node, 10, 100) > one
    assert estimate_memory_bytes(node, 5, 100, record_policy=True) > one
    # at least the four (B, T) logs the simulation keeps
    assert one >= 4 * 5 * 100 * node.n_steps * 8


def test_the_memory_check_counts_the_arms_each_experiment_simulates_in_one_batch():
    from replicate import paper, preflight
    from replicate.experiments import body, buoy, rho_sweep, spec

    five = ["R1", "R2", "R3", "R4", "R5"]
    sweep = len(paper.BETA_SWEEP)
    assert preflight.batch_arms(body.run_table5, five, {}, spec.Table5Options()) == 5 + 2 * sweep  # R1, R2 swept
    sensitivity = spec.BodySensitivityOptions(beta_sweep=[0.1, 0.9])
    assert preflight.batch_arms(body.run_body_sensitivity, five, {}, sensitivity) == 5 + 2 * 2
    assert preflight.batch_arms(body.run_fig3, five, {}, spec.NoOptions()) == 5
    assert (
        preflight.batch_arms(rho_sweep.run_rho_sweep, ["R6", "R7"], {}, spec.RhoSweepOptions()) == 9
    )  # 5 rho, 3 beta, R7
    assert preflight.batch_arms(buoy.run_learning_time, ["R6", "R7"], {}, spec.LearningTimeOptions()) == 2


# --- 5. sweeps: a bad point, a deleted file, workers end with the parent ------------------------


def test_a_sweep_with_bad_points_runs_the_others_and_exits_2(tmp_path, main_in_process):
    """One rule for every bad point: it fails alone, whatever rejects it: seed=-1 the package's
    checks, in its job; seed=abc the schema, before any job (the sweeper)."""
    proc = main_in_process("-m", "+exp=fig3", *SMALL, "seed=0,-1,abc,2", cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    folder = tmp_path / "data/sweeps/fig3"
    (sweep_dir,) = folder.iterdir()
    jobs = sorted(p.name for p in sweep_dir.iterdir() if p.is_dir() and not p.name.startswith("."))
    assert jobs == ["n_seeds=2__node.days=1__seed=0", "n_seeds=2__node.days=1__seed=2"]  # no empty folder
    import pandas as pd

    index = pd.read_csv(sweep_dir / "index.csv")
    failed = index[index["status"] == "failed"]
    assert len(failed) == 2 and set(index["status"]) == {"failed", "complete"}
    for bad in ("seed=-1", "seed=abc"):
        [message] = failed.loc[failed["overrides"].str.contains(bad, regex=False), "message"]
        assert "seed" in message and bad in proc.stderr, (bad, message, proc.stderr)
    assert "Traceback" not in proc.stderr


def test_a_sweep_whose_every_point_is_bad_is_refused_before_anything_runs(tmp_path, main_in_process):
    proc = main_in_process("-m", "+exp=fig3", *SMALL, "seed=abc,def", cwd=tmp_path)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "seed='abc'" in proc.stderr and not (tmp_path / "data").exists()


@pytest.mark.parametrize(
    "override, allowed",
    [("reward_params.beta=interval(0.1,0.5)", "range(...)"), ("seed=0,${oops}", "without ${...}")],
)
def test_a_sweep_hydra_cannot_name_or_list_is_one_line(tmp_path, main_in_process, override, allowed):
    proc = main_in_process("-m", "+exp=fig3", *SMALL, override, cwd=tmp_path)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert override.partition("=")[0] in proc.stderr and allowed in proc.stderr
    assert not (tmp_path / "data").exists()


def test_a_deleted_file_makes_a_finished_job_run_again(tmp_path, main_in_process):
    args = ["-m", "+exp=fig3", *SMALL, "seed=0,1"]
    assert main_in_process(*args, cwd=tmp_path).returncode == 0
    job = tmp_path / "data/sweeps/fig3/n_seeds=2__node.days=1__seed=0,1/n_seeds=2__node.days=1__seed=0"
    (job / "summary.csv").unlink()
    again = main_in_process(*args, cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert again.stdout.count("already complete") == 1  # seed=1 only
    assert (job / "summary.csv").exists() and outputs.verify_manifest(job)


def assert_all_end(pids, within_s: float = 30.0) -> None:
    """Every process of ``pids`` ends within ``within_s``; any survivor is killed, and fails the test."""
    import time

    deadline = time.monotonic() + within_s
    while any(alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    survivors = [p for p in pids if alive(p)]
    for p in survivors:
        os.kill(p, signal.SIGKILL)
    assert survivors == []


def descendants(pid: int) -> list[int]:
    """The processes below ``pid``: its children, theirs, and so on (from /proc)."""
    parents = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        with contextlib.suppress(OSError, ValueError, IndexError):
            parents[int(stat.parent.name)] = int(stat.read_text().rpartition(")")[2].split()[1])
    below, level = [], [pid]
    while level:
        level = [p for p, parent in parents.items() if parent in level]
        below += level
    return below


def alive(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie, killed but not yet reaped, does not)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rpartition(")")[2].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.schedule_first(10)
@pytest.mark.skipif(sys.platform != "linux", reason="reads /proc")
def test_killing_a_joblib_sweep_leaves_no_worker_running(tmp_path):
    pytest.importorskip("hydra_plugins.hydra_joblib_launcher")
    import time

    sweep = ["-m", "+exp=fig3", "n_seeds=300", "node.days=7", "seed=0,1,2,3"]
    parent = Forked("replicate", *sweep, "hydra/launcher=joblib", "hydra.launcher.n_jobs=2", cwd=tmp_path)

    def children():
        out = subprocess.run(["pgrep", "-P", str(parent.pid)], capture_output=True, text=True).stdout
        return [int(p) for p in out.split()]

    workers, sweep = [], tmp_path / "data/sweeps/fig3/n_seeds=300__node.days=7__seed=0,1,2,3"
    for _ in range(1200):  # wait (bounded) until two jobs run in loky's workers (Hydra made their folders)
        workers = [p for p in children() if "popen_loky" in Path(f"/proc/{p}/cmdline").read_text(errors="ignore")]
        started = [d for d in sweep.iterdir() if d.is_dir() and not d.name.startswith(".")] if sweep.exists() else []
        if (len(workers) >= 2 and len(started) >= 2) or parent.poll() is not None:
            break
        time.sleep(0.1)
    assert workers and parent.poll() is None, "the sweep started no worker"
    parent.kill()
    parent.wait()
    assert_all_end(workers)


# --- 6. modes ------------------------------------------------------------------------------------


def test_files_and_folders_follow_the_umask(tmp_path, main_in_process):
    mask = os.umask(0o022)  # this process's umask for the run (the writers read it as they write)
    try:
        proc = main_in_process("+exp=fig4", *SMALL, cwd=tmp_path)
    finally:
        os.umask(mask)
    assert proc.returncode == 0, proc.stderr
    folder = tmp_path / "data/results/fig4-n_seeds=2__node.days=1"  # the figure inside
    paths = [
        folder,
        tmp_path / "data/cache/solar",
        *folder.iterdir(),
        *(tmp_path / "data/cache/solar").iterdir(),
    ]
    modes = {p.relative_to(tmp_path).as_posix(): oct(p.stat().st_mode & 0o777) for p in paths}
    want = {k: oct(0o755 if (tmp_path / k).is_dir() else 0o644) for k in modes}
    assert modes == want


# --- 7. non-finite physics blames the node key --------------------------------------------------


@pytest.mark.parametrize(
    "override, key", [("node.capacity_mah=1e308", "node.capacity_mah"), ("node.voltage_v=1e-320", "node.voltage_v")]
)
def test_non_finite_physics_names_the_node_key_not_the_reward(tmp_path, main_in_process, override, key):
    proc = main_in_process("+exp=fig3", *SMALL, override, cwd=tmp_path)
    assert_one_line(proc, key)
    assert "reward R1 returned" not in proc.stderr
    assert not (tmp_path / "data").exists()


def test_a_reward_that_is_itself_non_finite_is_still_blamed(tmp_path, main_in_process):
    (tmp_path / "bad.py").write_text("def nan_reward(perf):\n    return perf * float('nan')\n")
    proc = main_in_process("+exp=fig3", *SMALL, "rewards=[bad.py:nan_reward]", cwd=tmp_path)
    assert proc.returncode == 2 and "nan_reward" in proc.stderr and "node." not in proc.stderr


# --- provenance ----------------------------------------------------------------------------------


def test_dirty_means_the_source_differs_not_the_results_written(tmp_path):
    """``git.dirty`` looks at src/ and conf/ only: the result folders a run writes do not count."""
    git = shutil.which("git")
    if git is None:
        pytest.skip("git is not installed")
    root = Path(__file__).resolve().parents[1]
    state = outputs._git_state()
    if state["commit"] is None:
        pytest.skip("not a git checkout")
    listed = subprocess.run(
        [git, "status", "--porcelain", "--untracked-files=all", "--", "src", "conf"],
        cwd=root,
        capture_output=True,
        text=True,
    ).stdout
    assert state["dirty"] == bool(listed.strip())


def cmdline(pid: int) -> str:
    """The command line of process ``pid``; empty if it has ended."""
    try:
        return Path(f"/proc/{pid}/cmdline").read_text(errors="ignore")
    except OSError:
        return ""


def start_main_job(folder: Path, preexec_fn) -> Forked:
    """``python -m replicate.all --jobs 2 n_seeds=200`` started in ``folder`` (:class:`conftest.Forked`)."""
    return Forked("replicate.all", "--jobs", "2", "n_seeds=200", cwd=folder, preexec_fn=preexec_fn)


def own_group_as_a_terminal() -> None:
    """Run in a child before exec: its own process group (as a shell's foreground job), with
    SIGINT raising KeyboardInterrupt (:func:`sigint_as_a_terminal_gives_it`)."""
    os.setpgid(0, 0)
    sigint_as_a_terminal_gives_it()


@pytest.mark.skipif(sys.platform != "linux", reason="reads /proc")
def test_ctrl_c_at_a_terminal_while_the_workers_start_gives_one_line(tmp_path):
    """A terminal's Ctrl-C goes to the whole foreground process group: the main job and its
    workers, even a worker that is still starting (importing, before its initializer). The
    parent prints its one line and exits 130; no worker prints a traceback."""
    import time

    parent = start_main_job(tmp_path, preexec_fn=own_group_as_a_terminal)
    found = []
    for _ in range(3000):  # the workers' fork server (or a spawned worker), as soon as it exists: still importing
        found = [p for p in descendants(parent.pid) if "forkserver" in cmdline(p) or "spawn_main" in cmdline(p)]
        if found or parent.poll() is not None:
            break
        time.sleep(0.01)
    assert found and parent.poll() is None, "the main job started no workers"
    os.killpg(parent.pid, signal.SIGINT)
    found = descendants(parent.pid) or found
    err = parent.communicate(timeout=60)[1]
    assert_all_end(found)
    assert parent.returncode == 130 and "Traceback" not in err and len(err.splitlines()) == 1, err
    assert err.startswith("interrupted"), err


def test_stopping_the_workers_leaves_the_interpreter_exit_nothing_to_race(tmp_path):
    """CI once printed an ``OSError`` traceback after the one line of an interrupted main job: at
    exit the interpreter wakes the pool's manager thread through a pipe that the thread closes as
    it ends. Here both sides are slowed so that they would overlap; stop_pool joins the thread
    first, so the exit finds the pipe closed and prints nothing."""
    script = tmp_path / "race.py"
    script.write_text(
        textwrap.dedent("""
        import time
        import concurrent.futures.process as cfp

        def slow_wakeup(self):
            if not self._closed:
                time.sleep(0.3)  # the exit's check has passed; the manager thread closes meanwhile
                self._writer.send_bytes(b"")

        def slow_close(self, original=cfp._ExecutorManagerThread.join_executor_internals):
            time.sleep(0.1)
            original(self)

        cfp._ThreadWakeup.wakeup = slow_wakeup
        cfp._ExecutorManagerThread.join_executor_internals = slow_close
        from replicate.main_job import start_pool, stop_pool

        if __name__ == "__main__":
            stop_pool(start_pool(1))
        """)
    )
    done = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and done.stderr == "", done.stderr


@pytest.mark.skipif(sys.platform != "linux", reason="reads /proc")
@pytest.mark.parametrize("how, after_s", [("TERM", 2), ("INT", 2), ("KILL", 2), ("INT", 0)])
def test_stopping_the_main_job_stops_its_workers_and_leaves_no_half_written_result(tmp_path, how, after_s):
    """python -m replicate.all runs experiments in worker processes: SIGTERM or Ctrl-C stops them
    and exits with one line; SIGKILL leaves them to notice that their parent has gone. Whatever was being
    written is whole or absent for the next reader. ``after_s`` 0: as soon as the workers exist,
    while the parent composes the configs (a signal there waits for the step it arrives in)."""
    import time

    from replicate.claims import load_results

    parent = start_main_job(tmp_path, preexec_fn=sigint_as_a_terminal_gives_it)

    def job_processes():  # the workers' fork server and the workers it forks
        return [p for p in descendants(parent.pid) if "multiprocessing.forkserver" in cmdline(p)]

    # while composing the configs: the fork server exists; running: the two workers too
    wanted, found = (1 if after_s == 0 else 3), []
    for _ in range(600):  # wait (bounded) until they run
        found = job_processes()
        if len(found) >= wanted or parent.poll() is not None:
            break
        time.sleep(0.1)
    assert len(found) >= wanted and parent.poll() is None, "the main job started no workers"
    time.sleep(after_s)  # into the experiments, or still composing them
    found = job_processes() or found
    parent.send_signal(getattr(signal, f"SIG{how}"))
    err = parent.communicate(timeout=60)[1]
    assert_all_end(found)
    if how != "KILL":  # Ctrl-C (SIGINT) or SIGTERM: one line, exit 130 or 143
        code = 130 if how == "INT" else 128 + signal.SIGTERM
        assert parent.returncode == code and "Traceback" not in err and len(err.splitlines()) == 1, err
        assert err.startswith("interrupted: the workers were stopped" if how == "INT" else "stopped (SIGTERM)"), err
    if (tmp_path / "data/results").exists():
        for name, tables in load_results(tmp_path / "data/results").items():
            assert tables, name  # a folder that exists is a whole result


@pytest.mark.skipif(sys.platform != "linux", reason="reads /proc")
@pytest.mark.parametrize("module", ["replicate", "replicate.all"])
@pytest.mark.parametrize("how", ["INT", "TERM"])
def test_a_signal_while_the_command_line_imports_gives_one_line(tmp_path, module, how):
    """Ctrl-C or SIGTERM while numpy and Hydra import (the first second; ``import replicate``
    itself imports nothing heavy): one line and 130 / 143. The signal is sent as soon as numpy's
    compiled code is mapped into the process, i.e. in the middle of the command line's imports."""
    import time

    proc = subprocess.Popen(
        [sys.executable, "-m", module, "+exp=fig3", "n_seeds=2"], cwd=tmp_path, stderr=subprocess.PIPE, text=True
    )
    maps = Path(f"/proc/{proc.pid}/maps")
    for _ in range(2000):
        with contextlib.suppress(OSError):
            if "numpy" in maps.read_text():
                break
        time.sleep(0.005)
    proc.send_signal(getattr(signal, f"SIG{how}"))
    err = proc.communicate(timeout=60)[1]
    assert proc.returncode == (130 if how == "INT" else 143) and len(err.splitlines()) == 1, err
    assert "Traceback" not in err and list(tmp_path.iterdir()) == [], err
