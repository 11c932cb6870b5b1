"""The engine's compiled path: whole runs in one numba call, with the reward compiled from its
own numpy function.

:func:`compiled_reward` turns a reward (the paper's R1-R7 or a student's, a plain numpy
function of named step quantities and parameters) into a numba ``cfunc`` of the node's step
quantities, in ``STEP_QUANTITIES`` order, and :data:`N_SLOTS` parameter values: float
parameters go in slots (so a sweep of beta compiles once), strings, booleans and integers are
written into the source. The ``cfunc`` is generated as a small source file whose name is a hash
of the reward's code (its function and the helpers it calls, with the globals they read), the
arguments it takes, the parameters' layout, this module and numba's version, so numba keeps it
on disk like any file, and an edited reward is a new file: a stale cache never gives old
numbers. The reward is compiled with ``numpy`` seen through :func:`_scalar_numpy`, which gives
``np.asarray``, ``np.where`` and ``np.digitize`` their meaning on scalars (the kernels pass floats, not
arrays). Where numba cannot compile a reward, :func:`compiled_reward` warns, naming it, and the
engine runs its numpy path.

The engine runs the batch with these rewards on :func:`replicate.compiled.body_runs` or
:func:`replicate.compiled.buoy_runs` (the node's ``prepare_runs``), :data:`CHUNK_RUNS` runs a
call; :func:`needs_reference` tells from a kernel's checks when a reward value is not finite or
leaves [-1, 1] beyond rounding (unless clipping is on): the engine then runs the numpy path,
which stops with its one-line error naming the reward and the decision.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import marshal
import os
import sys
import tempfile
import types
import warnings
from pathlib import Path

import numpy as np

from replicate import rewards
from replicate.errors import RewardError
from replicate.models.node import numbers

#: Runs per kernel call: the sub-step logs of one call are buffered densely ((runs, T, k)
#: floats each) before the engine keeps only what it keeps (sparse logs where they differ).
CHUNK_RUNS = 1024
#: Float parameter values a compiled reward takes (R6's rho takes four).
N_SLOTS = 8
#: Compiled rewards of this process by key: (cfunc, None) or (None, why numba failed).
_COMPILED: dict = {}


def _scalar_asarray(a, dtype=None):
    return a


def _scalar_where(condition, x, y):
    return x if condition else y


def _scalar_digitize(x, bins, right=False):
    """np.digitize of a scalar ``x``: the number of ``bins`` below it (increasing bins) or above."""
    n = 0
    up = bins[0] <= bins[len(bins) - 1]
    for b in bins:
        n += (b < x if right else b <= x) if up else (b >= x if right else b > x)
    return n


@functools.cache
def _scalar_numpy():
    """numpy as a reward compiled on scalars sees it: asarray, where and digitize of scalars."""
    from numba import njit

    module = types.ModuleType("numpy")
    module.__dict__.update(np.__dict__)
    module.asarray = njit(_scalar_asarray)
    module.digitize = njit(_scalar_digitize)
    module.where = njit(_scalar_where)
    return module


def _reached(fn, found=None) -> list:
    """``fn`` and the functions it calls through its globals (numba's too), recursively."""
    found = [] if found is None else found
    if fn not in found:
        found.append(fn)
        for name in fn.__code__.co_names:
            value = fn.__globals__.get(name)
            value = getattr(value, "py_func", value)  # a numba dispatcher's own function
            if isinstance(value, types.FunctionType):
                _reached(value, found)
    return found


def _fingerprint(fn) -> bytes:
    """What the compiled reward's numbers depend on: the code of ``fn`` and of its helpers, and
    the simple values (numbers, strings, tuples) they read from their globals or modules."""
    parts = []
    for f in _reached(fn):
        parts.append(marshal.dumps(f.__code__))
        for name in f.__code__.co_names:
            value = f.__globals__.get(name)
            if isinstance(value, types.ModuleType):
                value = {k: getattr(value, k) for k in f.__code__.co_names if hasattr(value, k)}
                value = {k: v for k, v in value.items() if isinstance(v, (int, float, str, tuple))}
            if isinstance(value, (int, float, str, tuple, dict)):
                parts.append(repr((name, value)).encode())
        if f.__closure__:
            parts.append(repr([c.cell_contents for c in f.__closure__]).encode())
    return b"\0".join(parts)


def _jittable(fn, done, module: str):
    """A copy of ``fn`` numba compiles on scalars: numpy as :func:`_scalar_numpy`, and the
    functions it calls compiled the same way; their module is ``module`` (the generated one,
    which numba imports when it loads them from its cache: a student's file has no stable name)."""
    from numba import njit

    if fn in done:
        return done[fn]
    names = dict(fn.__globals__, __name__=module)
    copy = types.FunctionType(fn.__code__, names, fn.__name__, fn.__defaults__, fn.__closure__)
    copy.__kwdefaults__ = fn.__kwdefaults__
    done[fn] = jitted = njit(error_model="numpy")(copy)
    for name in fn.__code__.co_names:
        value = names.get(name)
        if value is np:
            names[name] = _scalar_numpy()
        elif value is np.asarray or value is np.digitize or value is np.where:
            names[name] = getattr(_scalar_numpy(), value.__name__)
        elif isinstance(value, types.FunctionType):
            names[name] = _jittable(value, done, module)
    return jitted


def _layout(values: dict) -> tuple[list[str], list[float]]:
    """Each parameter as the generated source passes it (``name=expression``) and the slots' values.

    Raises:
        TypeError: a value the compiled path cannot pass (it then runs on numpy).
    """
    passed, slots = [], []
    for name, value in values.items():
        if isinstance(value, float):
            passed.append(f"{name}=_p{len(slots)}")
            slots.append(value)
        elif numbers(value):
            items = [f"_p{len(slots) + i}" for i in range(len(value))]
            passed.append(f"{name}=({', '.join(items)},)")
            slots.extend(float(v) for v in value)
        elif value is None or isinstance(value, (bool, int, str)):
            passed.append(f"{name}={value!r}")
        else:
            raise TypeError(f"parameter {name} is a {type(value).__name__}")
    if len(slots) > N_SLOTS:
        raise TypeError(f"more than {N_SLOTS} numbers in its parameters")
    return passed, slots + [0.0] * (N_SLOTS - len(slots))


def _source_folder() -> Path:
    """Where the generated rewards live (numba caches each beside its file): under
    ``NUMBA_CACHE_DIR`` if set, else the user's cache folder, else the temporary folder."""
    from numba.core import config

    if config.CACHE_DIR:
        return Path(config.CACHE_DIR) / "replicate_rewards"
    home = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    if os.access(home if home.exists() else home.parent, os.W_OK):
        return home / "replicate" / "rewards"
    return Path(tempfile.gettempdir()) / f"replicate_rewards_{os.getuid()}"


_TEMPLATE = '''"""Generated by replicate.fused for one reward; its name is the hash of what that depends on."""

from numba import cfunc, types


@cfunc(types.float64(*[types.float64] * {n_args}), cache=True, error_model="numpy")
def reward({arguments}):
    return _reward({passed})
'''


def compiled_reward(node, arm) -> tuple | None:
    """(cfunc, parameter slots (N_SLOTS,)) of ``arm``'s reward on ``node``, or None where the
    numpy path must run: the reward cannot be bound to the node's quantities (the numpy path
    says why) or numba cannot compile it (a warning names it)."""
    fn = arm.reward.fn
    try:
        values = arm.reward.parameter_values(node.step_quantities, arm.params)
    except RewardError:
        return None
    taken = arm.reward.bind(node.step_quantities, arm.params)[0]
    quantities = list(node.step_quantities.names)
    try:
        if not isinstance(fn, types.FunctionType):
            raise TypeError("it is not a Python function")
        passed, slots = _layout(values)
        arguments = ", ".join(quantities + [f"_p{i}" for i in range(N_SLOTS)])
        source = _TEMPLATE.format(
            n_args=len(quantities) + N_SLOTS,
            arguments=arguments,
            passed=", ".join([f"{q}={q}" for q in taken] + passed),
        )
    except TypeError as exc:
        why = str(exc)
    else:
        import numba

        this = Path(__file__).read_bytes()  # how this module compiles: its shim, its template
        key = hashlib.sha256(b"\0".join([_fingerprint(fn), this, source.encode(), numba.__version__.encode()]))
        key = key.hexdigest()[:24]
        if key not in _COMPILED:
            _COMPILED[key] = _compile(fn, source, key)
        cfunc, why = _COMPILED[key]
        if cfunc is not None:
            return cfunc, np.array(slots)
    why = " ".join(str(why).split())[:300]  # numba's errors span many lines: one line here
    warnings.warn(
        f"reward {arm.reward.name}: numba cannot compile it ({why}); it runs on the numpy engine", stacklevel=3
    )
    return None


def _compile(fn, source: str, key: str) -> tuple:
    """(cfunc, None) from the generated ``source``, written once as ``reward_<key>.py``, or
    (None, why numba failed)."""
    path = _source_folder() / f"reward_{key}.py"
    if not path.exists():  # never rewritten: numba's cache of it is checked against its time stamp
        path.parent.mkdir(parents=True, exist_ok=True)
        partial = path.with_suffix(f".{os.getpid()}.tmp")
        partial.write_text(source)
        os.replace(partial, path)
    spec = importlib.util.spec_from_file_location(f"replicate_reward_{key}", path)
    module = importlib.util.module_from_spec(spec)
    module._reward = _jittable(fn, {}, spec.name)
    sys.modules[spec.name] = module  # numba's cache finds the module of what it loads there
    try:
        spec.loader.exec_module(module)
    except Exception as exc:  # numba's typing or lowering error: its first line
        del sys.modules[spec.name]
        return None, f"{type(exc).__name__}: {str(exc).strip().splitlines()[0]}"
    return module.reward, None


def needs_reference(checks) -> bool:
    """Whether the raw reward values a kernel saw, ``checks`` = (min, max, non-finite count),
    hold one the numpy path stops on (not finite, or outside [-1, 1] beyond rounding while
    clipping is off): it must then run instead, to say what went wrong."""
    low, high, bad = checks
    return bad > 0 or rewards.leaves_range(low, high)
