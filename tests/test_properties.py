"""Property-based tests (issue 14): no input crashes, hangs or silently corrupts hopper_env.

Random shapes, dtypes, memory layouts, extreme values, index lists, env options and call
sequences against the Simulator, the TaskBatch, the analytic controller, the free functions
and the single and native vector Gymnasium envs. The properties:

1. Only documented exception types are raised (`ALLOWED`); never pyo3's PanicException
   (a BaseException), never a crash.
2. No state change on error: what a failing call could have touched (states, flags,
   buffers) is bit-identical afterwards, and a twin that never saw the failing calls
   stays bit-identical to it (so hidden state such as random streams is untouched too).
3. Determinism: the same seed and actions give bit-identical results, for one env twice
   and for a vector env of N against N single envs.
4. Energy: with zero torque from a physically sensible start, `sim.energy` never rises
   above the start energy (contact is dissipative) unless the system is flagged diverged.
5. Observations are always inside `observation_space`, falls included.

Example counts are relative to the hypothesis profile (tests/conftest.py): ``ci`` by
default, ``long`` (20x) with ``HYPOTHESIS_PROFILE=long`` or ``pytest -m long``.
"""

from __future__ import annotations

import math
import pickle
import struct
import warnings
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from hypothesis import event, example, given, note, settings
from hypothesis import strategies as st

import hopper_env
from hopper_env import AnalyticController, Params, Simulator
from hopper_env._core import TaskBatch
from hopper_env.envs import BalanceEnv, HopEnv, HopSequenceEnv

# The env of each task that the suite drives (the oldest version: every later one shares its code).
ENV_IDS = {
    "balance": "hopper_env/Balance-v0",
    "hop": "hopper_env/Hop-v0",
    "hop_sequence": "hopper_env/HopSequence-v0",
}
SINGLE_ENVS = {"balance": BalanceEnv, "hop": HopEnv, "hop_sequence": HopSequenceEnv}
TASKS = st.sampled_from(list(ENV_IDS))

pytestmark = pytest.mark.long  # `pytest -m long` runs this file with the long profile

CI_EXAMPLES = 100  # tests/conftest.py: max_examples of the ci profile


def examples(ci: int) -> int:
    """`ci` examples under the ci profile, scaled with the loaded profile's max_examples."""
    return max(1, round(ci * settings.default.max_examples / CI_EXAMPLES))


# --- the harness -------------------------------------------------------------------------------

ALLOWED: tuple[type[BaseException], ...] = (
    TypeError,
    ValueError,
    IndexError,
    MemoryError,
    OverflowError,
    gym.error.ResetNeeded,
)


def attempt(fn: Callable[..., Any], *args: Any, **kwargs: Any) -> tuple[Any, BaseException | None]:
    """`(result, None)`, or `(None, error)` for a documented error; anything else fails the test.

    BaseException is caught on purpose: pyo3's PanicException derives from it, not from
    Exception, and a Rust panic is never a documented outcome.
    """
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # numpy casts of nan/inf in the arguments warn
            result = fn(*args, **kwargs)
        event(f"{getattr(fn, '__name__', fn)}: ok")
        return result, None
    except ALLOWED as e:
        event(f"{getattr(fn, '__name__', fn)}: {type(e).__name__}")
        return None, e
    except (KeyboardInterrupt, SystemExit):
        raise
    except BaseException as e:
        name = getattr(fn, "__qualname__", repr(fn))
        raise AssertionError(
            f"{name} raised {type(e).__module__}.{type(e).__qualname__} (not a documented error): {e}"
        ) from e


def bits(x: Any) -> Any:
    """A value as a comparable, bit-exact structure (NaN == NaN, -0.0 != 0.0)."""
    if isinstance(x, np.ndarray):
        return ("nd", x.dtype.str, x.shape, np.ascontiguousarray(x).tobytes())
    if isinstance(x, (float, np.floating)):
        return ("f", struct.pack("<d", float(x)))
    if isinstance(x, (bool, np.bool_)):
        return ("b", bool(x))
    if isinstance(x, dict):
        return ("d", tuple((k, bits(v)) for k, v in sorted(x.items(), key=lambda kv: str(kv[0]))))
    if isinstance(x, (list, tuple)):
        return ("l", tuple(bits(v) for v in x))
    return ("o", x)


def assert_same(a: Any, b: Any, what: str) -> None:
    assert bits(a) == bits(b), f"{what} differs"


# --- value strategies --------------------------------------------------------------------------

EXTREME_FLOATS = [
    math.nan,
    -math.nan,
    math.inf,
    -math.inf,
    1e308,
    -1e308,
    1.7976931348623157e308,
    -0.0,
    5e-324,
    1e-300,
    1e30,
    -1e30,
]
HUGE_INTS = [2**31, 2**32, 2**53 + 1, 2**63 - 1, 2**63, 2**64 - 1, 2**64, 2**100, 2**1000, -(2**63) - 1]
WRONG_TYPES = [None, "1.0", b"x", 1j, [], {}, object(), (1.0,), [[1.0]], {"a": 1.0}, ..., Params()]

# dtypes of the fuzzed arrays (float64, the right one, drawn most often)
DTYPES = [np.float64] * 4 + [
    np.float32,
    np.float16,
    np.int64,
    np.int32,
    np.uint8,
    np.uint64,
    np.bool_,
    np.complex128,
    np.object_,
]
LAYOUTS = ["C"] * 3 + ["F", "strided", "reversed", "readonly", "broadcast", "masked", "list", "tuple"]


def sane(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


def wild_floats() -> st.SearchStrategy[Any]:
    return st.one_of(
        st.sampled_from(EXTREME_FLOATS),
        st.floats(allow_nan=True, allow_infinity=True),
        st.sampled_from(HUGE_INTS),
    )


def with_layout(a: np.ndarray, layout: str) -> Any:
    """`a`'s values in another memory layout or container (same logical content)."""
    if layout == "F":
        return np.asfortranarray(a)
    if layout == "strided" and a.ndim >= 1:
        big = np.zeros((*a.shape[:-1], 2 * a.shape[-1] + 1), dtype=a.dtype)
        big[..., 1::2] = a
        return big[..., 1::2]
    if layout == "reversed" and a.ndim >= 1:
        return np.ascontiguousarray(a[::-1])[::-1]
    if layout == "readonly":
        a = a.copy()
        a.flags.writeable = False
        return a
    if layout == "broadcast" and a.ndim >= 1 and a.shape[0] > 0:
        return np.broadcast_to(a[:1], a.shape)  # zero strides, read-only
    if layout == "masked":
        return np.ma.masked_array(a, mask=np.zeros(a.shape, bool))
    if layout == "list":
        return a.tolist()
    if layout == "tuple":
        return tuple(a.tolist()) if a.ndim else a.item()
    return np.ascontiguousarray(a)


@st.composite
def fuzz_arrays(draw: st.DrawFn, shape: tuple[int, ...], lo: float = -1.0, hi: float = 1.0) -> Any:
    """An argument meant to be a float64 array of `shape` with values in [lo, hi]: mostly right,
    often wrong in one way: dtype, shape, layout, container, values (nan, ±inf, 1e308, -0.0,
    huge ints), zero size, or not an array at all."""
    if draw(st.integers(0, 2)) == 0:  # right: float64, this shape, sane values, any strides
        a = np.array(draw(st.lists(sane(lo, hi), min_size=math.prod(shape), max_size=math.prod(shape))))
        return with_layout(
            a.reshape(shape), draw(st.sampled_from(["C", "F", "strided", "reversed", "readonly"]))
        )
    if draw(st.integers(0, 29)) == 0:
        return draw(st.sampled_from(WRONG_TYPES))
    if draw(st.integers(0, 3)) == 0:  # another shape
        shape = draw(
            st.one_of(
                st.just(()),
                st.lists(st.integers(0, 4), min_size=1, max_size=3).map(tuple),
                st.just((*shape, 1)),
                st.just(tuple(reversed(shape))),
                st.just(tuple(0 for _ in shape)),
            )
        )
    size = math.prod(shape)
    values = draw(st.lists(sane(lo, hi), min_size=size, max_size=size))
    if size and draw(st.integers(0, 3)) == 0:  # one or a few wild values
        for _ in range(draw(st.integers(1, 3))):
            values[draw(st.integers(0, size - 1))] = draw(wild_floats())
    dtype = draw(st.sampled_from(DTYPES))
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        try:
            a = np.array(values, dtype=dtype).reshape(shape)
        except (OverflowError, ValueError, TypeError):
            a = np.array(values, dtype=object).reshape(shape)  # huge ints
    return with_layout(a, draw(st.sampled_from(LAYOUTS)))


def as_float64(x: Any) -> np.ndarray | None:
    """What a float64 argument `x` means, or None when it has no exact float64 meaning."""
    if isinstance(x, np.ma.MaskedArray):
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            a = np.asarray(x)
            if a.dtype.kind not in "biuf":
                return None
            return a.astype(np.float64)
    except (TypeError, ValueError, OverflowError):
        return None


def index_lists(n: int) -> st.SearchStrategy[Any]:
    """`indices` arguments for a batch of `n`: valid, negative, out of range, duplicated, huge,
    of the wrong type."""
    good = st.lists(st.integers(0, n - 1), unique=True, max_size=n)
    anyint = st.one_of(st.integers(-n - 2, n + 2), st.sampled_from([*HUGE_INTS, -(2**64)]))
    bad = st.lists(anyint, max_size=n + 2)
    dup = st.lists(st.integers(0, n - 1), min_size=2, max_size=n + 2).filter(lambda v: len(set(v)) < len(v))
    return st.one_of(
        st.none(),
        good,
        good.map(tuple),
        good.map(lambda v: np.array(v, dtype=np.int64)),
        good.map(lambda v: np.array(v, dtype=np.int32)),
        good.map(lambda v: [np.int64(i) for i in v]),
        bad,
        dup,
        st.sampled_from(
            [0, -1, 1.0, "0", [0.5], [True], [None], [[0]], np.zeros((1, 1), np.int64), range(n)]
        ),
    )


def int_args(lo: int, hi: int) -> st.SearchStrategy[Any]:
    """An int argument: mostly in [lo, hi], else out of range, huge, a float, a bool, a string."""
    return st.one_of(
        st.integers(lo, hi),
        st.integers(lo, hi),
        st.integers(lo, hi).map(np.int64),
        st.sampled_from([*HUGE_INTS, -1, -(2**64), 0, True, 1.0, 2.5, math.nan, "1", None, np.uint64(3)]),
    )


def seeds(n: int = 1) -> st.SearchStrategy[Any]:
    """A `seed` for reset: valid ints, None, huge, negative, floats, numpy ints, lists."""
    valid = st.integers(0, 2**64 - n)
    return st.one_of(
        st.none(),
        valid,
        valid.map(np.uint64),
        st.integers(0, 2**62).map(np.int64),
        st.sampled_from([-1, 2**64, 2**64 - 1, 2**100, 1.0, math.nan, "0", True, np.array(3), b"x"]),
        st.lists(st.one_of(st.none(), valid, st.sampled_from([-1, 2**64, 0.5])), min_size=0, max_size=n + 1),
        st.lists(valid, min_size=n, max_size=n).map(np.array),
    )


# --- 1 and 2: the Simulator under random call sequences ----------------------------------------


def physical_rows(k: int) -> st.SearchStrategy[np.ndarray]:
    """`k` physically sensible states (foot near the ground, moderate velocities)."""
    lo = [-1.0, -0.002, 0.3, -2.0, -2.0, -2.0, -3.0, -3.0, -1e-3]
    hi = [1.0, 0.3, 2.8, 2.0, 2.0, 2.0, 3.0, 3.0, 1e-3]
    row = st.tuples(*(sane(a, b) for a, b in zip(lo, hi, strict=True)))
    return st.lists(row, min_size=k, max_size=k).map(lambda r: np.array(r, dtype=np.float64).reshape(k, 9))


@st.composite
def state_args(draw: st.DrawFn, n: int) -> tuple[Any, Any]:
    """`(states, indices)` for `set_state`: the array's shape follows the indices drawn."""
    indices = draw(index_lists(n))
    try:
        k = n if indices is None else len(indices)
    except TypeError:
        k = 1
    shape: tuple[int, ...] = (9,) if k == 1 and draw(st.booleans()) else (k, 9)
    if draw(st.booleans()):
        states = with_layout(
            draw(physical_rows(k)).reshape(shape) if k else np.zeros(shape), draw(st.sampled_from(LAYOUTS))
        )
    else:
        states = draw(fuzz_arrays(shape, -2.0, 2.0))
    return states, indices


def param_args() -> st.SearchStrategy[Any]:
    return st.one_of(
        st.builds(Params),
        sane(0.0, 1.5).map(lambda mu: Params(mu=mu)),
        sane(5.0, 30.0).map(lambda m2: Params(m2=m2)),
        st.sampled_from(WRONG_TYPES),
        st.just([Params()]),
    )


def sim_ops(n: int) -> st.SearchStrategy[list[tuple[str, tuple, dict]]]:
    op = st.one_of(
        state_args(n).map(lambda a: ("set_state", a, {})),
        st.tuples(fuzz_arrays((n,), -50.0, 50.0), st.one_of(st.integers(1, 8), int_args(-3, 8))).map(
            lambda a: ("step", a, {})
        ),
        st.one_of(st.none(), fuzz_arrays((n, 9))).map(lambda out: ("get_state", (), {"out": out})),
        st.tuples(param_args(), index_lists(n)).map(lambda a: ("set_params", a, {})),
        st.tuples(st.sampled_from(["get_params", "divergence"]), int_args(-1, n)).map(
            lambda a: (a[0], (a[1],), {})
        ),
    )
    return st.lists(op, min_size=1, max_size=10)


def exact_snapshot(obj: Any) -> bytes | None:
    """`obj.get_snapshot()`: every bit of its state (random streams, clocks, episode counters)."""
    get = getattr(obj, "get_snapshot", None)  # (absent from builds before issue 14)
    return None if get is None else get()


def sim_snapshot(sim: Simulator) -> Any:
    n = sim.num_systems
    return bits(
        [
            exact_snapshot(sim),
            sim.get_state(),
            sim.diverged,
            sim.in_contact,
            sim.slipping,
            sim.contact_force,
            sim.energy,
            [sim.divergence(i) for i in range(n)],
            [sim.get_params(i).to_dict() for i in range(n)],
        ]
    )


def check_sim_success(sim: Simulator, name: str, args: tuple, kwargs: dict, before: np.ndarray, result: Any):
    """What a successful call must have done (nothing silently wrong)."""
    n = sim.num_systems
    state = sim.get_state()
    if name == "set_state":
        values, indices = args
        idx = list(range(n)) if indices is None else [int(i) for i in indices]
        want = as_float64(values)
        assert want is not None, f"set_state accepted {type(values).__name__} {getattr(values, 'dtype', '')}"
        want = want.reshape(len(idx), 9)
        assert_same(state[idx], want, "set_state: the rows written")
        others = [i for i in range(n) if i not in idx]
        assert_same(state[others], before[others], "set_state: the rows not written")
        assert not sim.diverged[idx].any(), "set_state clears the diverged flag"
    elif name == "step":
        assert np.isfinite(state).all(), "a state became non-finite without an error"
        assert np.isfinite(sim.energy[~sim.diverged]).all()
    elif name == "get_state":
        assert_same(result, state, "get_state()")
        out = kwargs["out"]
        if out is not None:
            assert isinstance(out, np.ndarray) and out.dtype == np.float64 and out.shape == (n, 9)
            assert_same(np.array(out), state, "get_state(out=...) contents")
    elif name == "set_params":
        params, indices = args
        idx = range(n) if indices is None else [int(i) for i in indices]
        assert all(sim.get_params(i) == params for i in idx)
        assert_same(state, before, "set_params keeps the states")


@settings(max_examples=examples(300))
@given(
    n=st.integers(1, 5),
    threads=st.sampled_from([0, 1, 2]),
    data=st.data(),
)
def test_simulator_call_sequences(n: int, threads: int, data: st.DataObject) -> None:
    rows = data.draw(physical_rows(n), label="start")
    # mostly drawn for this batch size, sometimes for another one (more index and shape errors)
    ops = data.draw(st.one_of(sim_ops(n), sim_ops(n), st.integers(1, 5).flatmap(sim_ops)), label="ops")
    sim, twin = Simulator(n, num_threads=threads), Simulator(n, num_threads=1)
    sim.set_state(rows)
    twin.set_state(rows)
    for k, (name, args, kwargs) in enumerate(ops):
        note(f"op {k}: {name}{args!r} {kwargs!r}")
        before_state = sim.get_state()
        before = sim_snapshot(sim)
        was_diverged = sim.diverged.copy()
        result, err = attempt(getattr(sim, name), *args, **kwargs)
        if err is not None:
            assert sim_snapshot(sim) == before, f"{name} raised {err!r} but changed the simulator"
            continue
        check_sim_success(sim, name, args, kwargs, before_state, result)
        if name == "step":
            frozen = sim.get_state()[was_diverged]
            assert_same(frozen, before_state[was_diverged], "a diverged system stays frozen")
        # The twin sees only the calls that succeeded: it must stay bit-identical (a failing
        # call left no trace) and get bit-identical results (same inputs, any thread count).
        twin_result, twin_err = attempt(getattr(twin, name), *args, **kwargs)
        assert twin_err is None, f"{name} succeeded on the simulator but not on its twin: {twin_err!r}"
        assert_same(twin_result, result, f"{name}'s result on the twin")
        assert sim_snapshot(twin) == sim_snapshot(sim), f"the twin differs after {name}"


@settings(max_examples=examples(200))
@given(
    num_systems=int_args(1, 4),
    params=st.one_of(st.none(), param_args(), st.lists(param_args(), max_size=4)),
    dt=st.one_of(
        *[st.sampled_from([2.5e-4, 1e-4, 1e-3, 0.01])] * 3, wild_floats(), st.sampled_from(WRONG_TYPES)
    ),
    max_pen=st.one_of(*[st.sampled_from([0.05, 0.1, 1e-3])] * 3, wild_floats(), st.sampled_from(WRONG_TYPES)),
    threads=int_args(0, 3),
)
def test_simulator_construction(num_systems: Any, params: Any, dt: Any, max_pen: Any, threads: Any) -> None:
    sim, err = attempt(Simulator, num_systems, params, dt=dt, max_penetration=max_pen, num_threads=threads)
    if err is not None:
        return
    n = sim.num_systems
    assert n == len(sim) == int(num_systems) and sim.num_threads >= 0
    assert sim.dt == float(dt) and 0 < sim.dt <= 0.01 and sim.max_penetration == float(max_pen) > 0
    sim.step(np.zeros(n), 2)  # (a tiny max_penetration flags the standing start diverged)
    assert np.isfinite(sim.get_state()).all()


@settings(max_examples=examples(20))
@given(
    n=st.sampled_from([300, 700]),
    substeps=st.sampled_from([4, 8, 16]),
    data=st.data(),
    bad=st.lists(st.integers(0, 699), min_size=1, max_size=5, unique=True),
    kick=st.sampled_from([-900.0, -500.0, 500.0, 900.0]),  # inside set_state's bound of ±1000 m/s
    torque_seed=st.integers(0, 2**32),
)
def test_large_batch_threads_and_divergence(
    n: int, substeps: int, data: st.DataObject, bad: list, kick: float, torque_seed: int
) -> None:
    # Big enough batches to be split over the rayon pool: any thread count gives bit-identical
    # results, and systems driven to diverge are flagged, frozen and touch no other system.
    rows = np.resize(data.draw(physical_rows(8), label="start"), (n, 9))
    rows[:, 1] = np.abs(rows[:, 1])
    bad = [i % n for i in bad]
    wild = rows.copy()
    wild[bad, 5] = kick  # vertical velocity: into the ground or far up
    torque = np.random.default_rng(torque_seed).uniform(-100, 100, (5, n))
    sims = [Simulator(n, num_threads=t) for t in (1, 2, 0)]
    clean = Simulator(n, num_threads=2)
    for sim in sims:
        sim.set_state(wild)
    clean.set_state(rows)
    for tau in torque:
        for sim in (*sims, clean):
            sim.step(tau, substeps)
    for sim in sims[1:]:
        assert sim_snapshot(sim) == sim_snapshot(sims[0]), f"num_threads={sim.num_threads} differs"
    out, ref = sims[0].get_state(), clean.get_state()
    good = np.setdiff1d(np.arange(n), bad)
    assert_same(out[good], ref[good], "the systems that were not kicked")
    assert_same(sims[0].diverged[good], clean.diverged[good], "the diverged flags of the others")
    div = sims[0].diverged
    event(f"kicked systems that diverged: {int(div[bad].sum())} of {len(bad)}")
    assert np.isfinite(out).all()
    for i in np.flatnonzero(div):
        reason = sims[0].divergence(i)
        assert isinstance(reason, str) and reason, reason  # "non-finite", "penetration", ...
        assert np.isfinite(out[i]).all()


# --- 1 and 2: the TaskBatch's buffers ----------------------------------------------------------

STEP_BUFFERS = [  # (name, dtype, shape for N envs)
    ("actions", np.float64, lambda n: (n,)),
    ("obs", np.float32, lambda n: (n, TaskBatch.observation_dim("balance", 0))),
    ("reward", np.float64, lambda n: (n,)),
    ("terminated", np.bool_, lambda n: (n,)),
    ("truncated", np.bool_, lambda n: (n,)),
    ("terms", np.float64, lambda n: (n, len(TaskBatch.reward_terms))),
    ("ended", np.bool_, lambda n: (n,)),
    ("metrics", np.float64, lambda n: (n, len(TaskBatch.metric_names))),
    ("final_obs", np.float32, lambda n: (n, TaskBatch.observation_dim("balance", 0))),
    ("diverged", np.bool_, lambda n: (n,)),
]


def step_buffers(n: int) -> list[np.ndarray]:
    return [np.zeros(shape(n), dtype) for _, dtype, shape in STEP_BUFFERS]


def task_snapshot(task: TaskBatch) -> Any:
    return bits([exact_snapshot(task), *(task.state(i) for i in range(task.num_envs))])


@st.composite
def buffer_replacement(draw: st.DrawFn, n: int) -> tuple[int, Any]:
    """One step buffer swapped for a fuzzed one (same dtype or not, same shape or not, an
    array or not)."""
    j = draw(st.integers(0, len(STEP_BUFFERS) - 1))
    _, dtype, shape = STEP_BUFFERS[j]
    if draw(st.booleans()):  # the right dtype and shape in a random layout
        r = with_layout(np.zeros(shape(n), dtype), draw(st.sampled_from(LAYOUTS)))
    else:
        r = draw(fuzz_arrays(shape(n)))
    return j, r


def run_task_batch_steps(task_name: str, n: int, seed: int, steps: list, reset: tuple) -> None:
    """Steps a TaskBatch with one fuzzed buffer per step, against a twin with plain buffers."""
    task, twin = TaskBatch(n, task_name), TaskBatch(n, task_name)
    bufs, twin_bufs = step_buffers(n), step_buffers(n)
    for i in range(n):
        task.reset(i, bufs[1], seed=seed + i)
        twin.reset(i, twin_bufs[1], seed=seed + i)
    actions = np.random.default_rng(seed).uniform(-1, 1, (len(steps), n))
    # A reset with a random index, seed, target and obs buffer: it fails cleanly, or the
    # twin does the same.
    index, rseed, target, obs_arg = reset
    obs_arg = bufs[1] if obs_arg is None else obs_arg
    note(f"reset({index!r}, {obs_arg!r}, seed={rseed!r}, target={target!r})")
    before, obs_before = task_snapshot(task), bufs[1].copy()
    _, err = attempt(task.reset, index, obs_arg, seed=rseed, target=target)
    if err is not None:
        assert task_snapshot(task) == before and bits(bufs[1]) == bits(obs_before), f"reset raised {err!r}"
    else:
        _, twin_err = attempt(twin.reset, index, twin_bufs[1], seed=rseed, target=target)
        assert twin_err is None, f"reset succeeded on the batch but not on its twin: {twin_err!r}"
        if obs_arg is not bufs[1]:
            assert isinstance(obs_arg, np.ndarray), f"reset accepted obs={obs_arg!r}"
            assert_same(np.array(obs_arg)[index], twin_bufs[1][index], "reset's obs row")
            bufs[1][:] = twin_bufs[1]
    for k, ((j, replacement), same_step) in enumerate(steps):
        bufs[0][:], twin_bufs[0][:] = actions[k], actions[k]
        args = list(bufs)
        args[j] = replacement  # the fuzzed buffer (the actions' included)
        want = as_float64(replacement) if j == 0 else None
        note(f"step {k}: buffer {STEP_BUFFERS[j][0]} <- {replacement!r}")
        before = task_snapshot(task)
        kept = [b.copy() for b in bufs]
        _, err = attempt(task.step, args[0], same_step, *args[1:])
        if err is not None:
            assert task_snapshot(task) == before, f"step raised {err!r} but moved the envs"
            assert bits(bufs) == bits(kept), f"step raised {err!r} but wrote the buffers"
            continue
        # Accepted: it must have done exactly what the twin does with plain buffers.
        if j == 0:
            assert want is not None and want.shape == (n,), f"step accepted actions {replacement!r}"
            twin_bufs[0][:] = want
        twin.step(twin_bufs[0], same_step, *twin_bufs[1:])
        assert task_snapshot(task) == task_snapshot(twin), "the batch differs from its twin"
        written = [replacement if i == j else bufs[i] for i in range(1, len(bufs))]
        for (name, _, _), got, ref in zip(STEP_BUFFERS[1:], written, twin_bufs[1:], strict=True):
            assert isinstance(got, np.ndarray), f"step accepted {name}={got!r}"
            assert_same(np.array(got), ref, f"step's {name} written through a {type(got).__name__}")
        if j:  # the twin and the batch share the plain buffers from here on
            bufs[j] = np.array(twin_bufs[j])
    for i in range(n):
        assert np.isfinite(task.state(i)).all()


def reset_args(n: int) -> st.SearchStrategy[tuple]:
    obs = st.one_of(st.none(), st.none(), fuzz_arrays((n, TaskBatch.observation_dim("balance", 0))))
    return st.tuples(int_args(-1, n), seeds(), st.one_of(st.none(), wild_floats(), sane(0.2, 0.8)), obs)


@settings(max_examples=examples(200))
@given(
    task_name=st.sampled_from(["balance", "hop"]),
    n=st.integers(1, 4),
    seed=st.integers(0, 2**32),
    data=st.data(),
)
def test_task_batch_buffers(task_name: str, n: int, seed: int, data: st.DataObject) -> None:
    steps = data.draw(
        st.lists(st.tuples(buffer_replacement(n), st.booleans()), min_size=1, max_size=6), label="steps"
    )
    run_task_batch_steps(task_name, n, seed, steps, data.draw(reset_args(n), label="reset"))


NOT_ARRAYS = ["list", "tuple", "None", "float", "str", "memoryview"]


# Found by test_task_batch_buffers on an earlier build of this issue: an output buffer that
# is not a numpy array raised AttributeError ('list' object has no attribute 'flags').
@settings(max_examples=examples(30))
@example(task_name="balance", n=1, seed=0, j=1, kind="list")  # the minimal input that failed
@given(
    task_name=st.sampled_from(["balance", "hop"]),
    n=st.integers(1, 3),
    seed=st.integers(0, 2**32),
    j=st.integers(1, len(STEP_BUFFERS) - 1),
    kind=st.sampled_from(NOT_ARRAYS),
)
def test_task_batch_rejects_output_buffers_that_are_not_arrays(
    task_name: str, n: int, seed: int, j: int, kind: str
) -> None:
    _, dtype, shape = STEP_BUFFERS[j]
    plain = np.zeros(shape(n), dtype)
    other = {
        "list": plain.tolist(),
        "tuple": tuple(plain.tolist()),
        "None": None,
        "float": 0.0,
        "str": "obs",
        "memoryview": memoryview(plain),
    }[kind]
    run_task_batch_steps(task_name, n, seed, [((j, other), False)], (0, None, None, None))


# --- 1 and 2: the analytic controller and the free functions -----------------------------------


@settings(max_examples=examples(200))
@given(
    n=st.integers(1, 4),
    calls=st.lists(
        st.tuples(
            st.one_of(fuzz_arrays((4, 9), -0.5, 0.5), fuzz_arrays((4, 8), -0.5, 0.5)),
            st.one_of(
                st.lists(st.booleans(), min_size=4, max_size=4).map(lambda v: np.array(v)),
                fuzz_arrays((4,)),
            ),
            st.one_of(st.none(), fuzz_arrays((4,))),
        ),
        min_size=1,
        max_size=5,
    ),
    setup=st.sampled_from(["balance", "sine", "bad"]),
)
def test_controller_act(n: int, calls: list, setup: str) -> None:
    ctrl, twin = AnalyticController(n), AnalyticController(n)
    for c in (ctrl, twin):
        if setup == "sine":
            c.set_sine(0.01, 2.0)
        elif setup == "bad":
            assert attempt(c.set_balance, 3.0)[1] is not None  # violates eq (16)
            assert attempt(c.set_sine, math.nan, 2.0)[1] is not None
            assert attempt(c.set_balance, 0.0, indices=[n])[1] is not None
    q1 = hopper_env.balanced_q1(0.0)
    for k, (state, contact, out) in enumerate(calls):
        if (
            isinstance(state, np.ndarray)
            and state.dtype == np.float64
            and state.ndim == 2
            and state.shape[1] > 2
        ):
            state = state.copy()
            state[:, 2] += q1  # near upright
        state = state[:n] if isinstance(state, np.ndarray) and state.ndim == 2 else state
        contact = contact[:n] if isinstance(contact, np.ndarray) and contact.ndim == 1 else contact
        out = out[:n] if isinstance(out, np.ndarray) and out.ndim == 1 else out
        note(f"act {k}: {state!r}, {contact!r}, out={out!r}")
        before = exact_snapshot(ctrl)
        tau, err = attempt(ctrl.act, state, contact, out)
        if err is not None:
            assert exact_snapshot(ctrl) == before, f"act raised {err!r} but changed the controller"
            continue
        assert isinstance(tau, np.ndarray) and tau.dtype == np.float64 and tau.shape == (n,)
        assert np.isfinite(tau).all() and (np.abs(tau) <= ctrl.torque_limit).all()
        if out is not None:
            assert_same(np.array(out), tau, "act(out=...) contents")
        want_state, want_contact = as_float64(state), np.asarray(contact)
        assert want_state is not None and want_contact.dtype == np.bool_, "act accepted the wrong dtype"
        twin_tau, twin_err = attempt(
            twin.act, np.ascontiguousarray(want_state), np.ascontiguousarray(want_contact)
        )
        assert twin_err is None, f"act succeeded on the controller but not on its twin: {twin_err!r}"
        assert_same(tau, twin_tau, "act on the twin (who saw no failing calls)")
    assert ctrl.phases() == twin.phases()


def unusable_out(out: Any, n: int) -> bool:
    """A float64 `out` of the right shape that cannot be written: read-only or non-contiguous."""
    return (
        isinstance(out, np.ndarray)
        and out.dtype == np.float64
        and out.shape == (n,)
        and not (out.flags.writeable and out.flags.c_contiguous)
    )


# Found by test_controller_act on an earlier build of this issue: a read-only or
# non-contiguous `out` raised only after the controllers had acted (their clocks advanced).
@settings(max_examples=examples(30))
@example(n=1, setup="sine", kind="readonly", calls_before=0)  # the minimal input that failed
@given(
    n=st.integers(1, 4),
    setup=st.sampled_from(["balance", "sine"]),
    kind=st.sampled_from(["readonly", "strided", "broadcast", "reversed"]),
    calls_before=st.integers(0, 3),
)
def test_controller_act_with_an_unusable_out_changes_nothing(
    n: int, setup: str, kind: str, calls_before: int
) -> None:
    ctrl, twin = AnalyticController(n), AnalyticController(n)
    state = np.zeros((n, 9))
    state[:, 2] = hopper_env.balanced_q1(0.0) + 0.01 * np.arange(n)
    contact = np.ones(n, bool)
    for c in (ctrl, twin):
        if setup == "sine":
            c.set_sine(0.01, 2.0)
        for _ in range(calls_before):
            c.act(state, contact)
    out = with_layout(np.zeros(n), kind)
    if not unusable_out(out, n):  # n = 1: any stride is contiguous
        return
    _, err = attempt(ctrl.act, state, contact, out)
    assert err is not None, f"act wrote into an unusable out ({kind})"
    for k in range(3):
        assert_same(ctrl.act(state, contact), twin.act(state, contact), f"act {k} after the failed call")


def float_args() -> st.SearchStrategy[Any]:
    return st.one_of(sane(-3.0, 3.0), wild_floats(), st.sampled_from(WRONG_TYPES), st.just(np.float32(0.1)))


@settings(max_examples=examples(400))
@given(
    fn=st.sampled_from(
        [
            "balance_error",
            "rest_state",
            "balanced_q1",
            "balance_gains",
            "foot_path",
            "sine_reference",
            "Params",
            "replace",
            "plan_hop",
        ]
    ),
    arr=st.one_of(fuzz_arrays((3, 9)), fuzz_arrays((9,)), fuzz_arrays((5,)), fuzz_arrays((2, 8))),
    x=float_args(),
    y=float_args(),
    params=st.one_of(st.none(), param_args()),
    names=st.lists(st.sampled_from([*Params.names, "bogus"]), min_size=1, max_size=3),
)
def test_free_functions(fn: str, arr: Any, x: Any, y: Any, params: Any, names: list) -> None:
    h = hopper_env
    if fn == "balance_error":
        r, err = attempt(h.balance_error, arr, x, params)
    elif fn == "rest_state":
        r, err = attempt(h.rest_state, x, params)
        if err is None and math.isfinite(float(x)):
            assert r.shape == (9,) and np.isfinite(r).all()
    elif fn == "balanced_q1":
        r, err = attempt(h.balanced_q1, x, params)
    elif fn == "balance_gains":
        r, err = attempt(h.balance_gains, x, y, params)
        if err is None:
            assert all(math.isfinite(v) for v in r.values()), r
    elif fn == "foot_path":
        r, err = attempt(h.foot_path, arr, x, y, 0.3)
        if err is None:
            assert all(v.shape == (np.asarray(arr).size,) for v in r)
    elif fn == "sine_reference":
        r, err = attempt(h.sine_reference, arr, x, y)
    elif fn == "Params":
        kwargs = {k: v for k, v in zip(names, (x, y, 1.0), strict=False)}
        r, err = attempt(Params, **kwargs)
        if err is None:
            assert r == pickle.loads(pickle.dumps(r))
            assert all(getattr(r, k) == float(v) and math.isfinite(getattr(r, k)) for k, v in kwargs.items())
    elif fn == "replace":
        p = Params()
        r, err = attempt(p.replace, **{names[0]: x})
        assert p == Params(), "replace must not change the original"
    else:  # only lengths that fail fast: a valid one plans for seconds
        try:
            finite = not isinstance(x, (str, bytes)) and math.isfinite(float(x))
        except (TypeError, ValueError, OverflowError):
            finite = False
        if finite:
            x = math.nan
        r, err = attempt(h.plan_hop, x, params=params)
        assert err is not None, f"plan_hop({x!r}) did not fail"


# --- random env options -----------------------------------------------------------------------

OPTIONS = TaskBatch.options()
GOOD_RATES = [50.0, 100.0, 125.0, 200.0, 250.0, 400.0, 500.0, 1000.0, 4000.0]


def option_value(opt: dict[str, Any], broken: bool) -> st.SearchStrategy[Any]:
    """Values of one option: in range (around its default) or, when `broken`, mostly out of
    range or of the wrong type."""
    d = opt["default_balance"]
    if opt["kind"] == "params":
        return (
            param_args()
            if broken
            else st.one_of(st.builds(Params), sane(0.1, 1.0).map(lambda m: Params(mu=m)))
        )
    if opt["kind"] == "range":
        lo, hi = d
        span = max(hi - lo, 0.1)
        ok = st.tuples(sane(lo, hi), sane(0.0, span)).map(lambda p: (p[0], min(p[0] + p[1], hi)))
        if not broken:
            return st.one_of(ok, ok.map(list), ok.map(np.array), sane(lo, hi))
        return st.one_of(
            ok,
            st.tuples(sane(lo - span, hi + span), sane(lo - span, hi + span)),  # out of range, low > high
            st.tuples(wild_floats(), st.one_of(sane(lo, hi), wild_floats())),
            st.sampled_from([(lo,), (lo, hi, hi), [[lo, hi]], (str(lo), hi), (None, hi), "0.1,0.2"]),
            st.sampled_from(WRONG_TYPES),
        )
    d = float(d)
    if opt["name"] == "control_rate":
        ok = st.sampled_from(GOOD_RATES)
    elif opt["name"] == "dt":
        ok = st.sampled_from([2.5e-4, 1e-4, 5e-4, 1e-3])
    elif opt["name"] == "episode_length":
        ok = sane(0.004, 2.0)
    else:
        ok = sane(0.0, 2.0 * d if d > 0 else 1.0)
    if not broken:
        return st.one_of(ok, ok.map(np.float32), ok.map(np.array))
    return st.one_of(
        ok,
        st.integers(-3, 3),
        wild_floats(),
        sane(-1e3, 1e3),
        st.sampled_from(WRONG_TYPES),
        st.sampled_from([True, np.array([d]), np.int64(1)]),
    )


@st.composite
def env_options(draw: st.DrawFn, task: str) -> dict[str, Any]:
    chosen = draw(st.lists(st.sampled_from(OPTIONS), max_size=4, unique_by=lambda o: o["name"]))
    broken = draw(st.sampled_from([None, None, *range(len(chosen))]))  # which one is broken, if any
    out = {o["name"]: draw(option_value(o, i == broken)) for i, o in enumerate(chosen)}
    if draw(st.integers(0, 9)) == 0:
        out[draw(st.sampled_from(["frobnicate", "seed", "render", "options", "MU", ""]))] = 1.0
    return out


def check_config(task: TaskBatch, options: dict[str, Any]) -> None:
    """An accepted option is what the env runs with (not silently replaced)."""
    config = task.config()
    for name, v in options.items():
        got = task.params if name == "params" else config.get(name)
        if isinstance(v, Params):
            assert got == v, name
        elif isinstance(got, tuple):
            want = as_float64(v)
            assert want is not None, f"{name}={v!r} accepted"
            want = np.broadcast_to(want, (2,))
            assert got == tuple(float(w) for w in want), f"{name}: {got} for {v!r}"
        elif isinstance(got, float):
            want = as_float64(v)
            assert want is not None and want.size == 1, f"{name}={v!r} accepted"
            # The control period snaps to a multiple of `dt` when it is one up to 1e-6 of a
            # step (a float32 `dt`, say), which moves the rate by as little.
            tol = 1e-6 if name == "control_rate" else 1e-9
            assert math.isclose(got, float(want.reshape(())), rel_tol=tol), f"{name}: {got} for {v!r}"


@settings(max_examples=examples(400))
@given(
    data=st.data(),
    task=TASKS,
    vector=st.sampled_from([0, 1, 3]),
    seed=st.integers(0, 2**32),
)
def test_env_options(data: st.DataObject, task: str, vector: int, seed: int) -> None:
    options = data.draw(env_options(task), label="options")
    single = SINGLE_ENVS[task]
    if vector:
        env_id = ENV_IDS[task]
        env, err = attempt(
            gym.make_vec, env_id, num_envs=vector, vectorization_mode="vector_entry_point", **options
        )
    else:
        env, err = attempt(single, **options)
    if err is not None:
        return
    check_config(env.unwrapped._task, options)
    obs, _ = env.reset(seed=seed)
    n = max(vector, 1)
    rng = np.random.default_rng(seed)
    for _ in range(5):
        a = rng.uniform(-1, 1, (n, 1) if vector else (1,)).astype(np.float32)
        obs, r, te, tr, _info = env.step(a)
        d = TaskBatch.observation_dim(task, 0)
        assert obs.dtype == np.float32 and obs.shape == ((n, d) if vector else (d,))
        assert np.isfinite(obs).all() and np.isfinite(r).all()
        if not vector and (te or tr):
            obs, _ = env.reset()
    env.close()


# --- 1 and 2: random call sequences on the envs ------------------------------------------------


def env_snapshot(env: Any) -> Any:
    u = env.unwrapped
    return bits(
        [
            exact_snapshot(u._task),
            [u._task.state(i) for i in range(u._task.num_envs)],
            u._buf.obs,
            getattr(u, "_needs_reset", None),
            getattr(u, "_was_reset", None),
            getattr(u, "_reset_once", None),
        ]
    )


@st.composite
def reset_options(draw: st.DrawFn, n: int, vector: bool) -> Any:
    shape = (n, 9) if vector else (9,)
    entries = {
        "target": st.one_of(sane(0.3, 0.6), sane(-0.5, 0.5), wild_floats(), fuzz_arrays((n,), 0.3, 0.6)),
        "state": st.one_of(
            physical_rows(n).map(lambda s: s.reshape(shape)),
            fuzz_arrays(shape, -1.0, 1.0),
        ),
        "reset_mask": st.one_of(
            st.lists(st.booleans(), min_size=n, max_size=n).map(np.array),
            fuzz_arrays((n,)),
        ),
        "bogus": st.just(1),
    }
    keys = draw(st.lists(st.sampled_from(sorted(entries)), max_size=2, unique=True))
    if draw(st.integers(0, 14)) == 0:
        return draw(st.sampled_from(["target", 1, [("target", 0.5)]]))
    return {k: draw(entries[k]) for k in keys} if keys or draw(st.booleans()) else None


def env_ops(n: int, vector: bool) -> st.SearchStrategy[list]:
    shape = (n, 1) if vector else (1,)
    step = st.one_of(fuzz_arrays(shape, -1.5, 1.5), st.sampled_from([0.5, [0.5], np.float32(2.0), 1e308]))
    op = st.one_of(
        step.map(lambda a: ("step", (a,), {})),
        step.map(lambda a: ("step", (a,), {})),
        st.tuples(seeds(n), reset_options(n, vector)).map(
            lambda a: ("reset", (), {"seed": a[0], "options": a[1]})
        ),
    )
    return st.lists(op, min_size=1, max_size=12)


# Physical bounds of the state components (`hopper_core::state::BOUNDS`, README "Simulator API"):
# 10 km, 1e4 rad, 1 km/s, 1e4 rad/s, 1 m of ground deformation.
STATE_BOUNDS = np.array(hopper_env._core.STATE_BOUNDS)


@settings(max_examples=examples(20))
@example(task="balance", n=2, row=1, component=0, factor=1.0001, seed=0)  # the minimal input that failed
@given(
    task=TASKS,
    n=st.integers(2, 4),
    row=st.integers(1, 3),
    component=st.integers(0, 8),
    factor=st.sampled_from([1.0001, 2.0, 1e10]),
    seed=st.integers(0, 2**32),
)
def test_vector_reset_with_a_state_row_out_of_bounds_changes_nothing(
    task: str, n: int, row: int, component: int, factor: float, seed: int
) -> None:
    env = make_env(task, n, True, AutoresetMode.NEXT_STEP)
    env.reset(seed=seed)
    env.step(np.zeros((n, 1), np.float32))
    states = np.tile(hopper_env.rest_state(0.0), (n, 1))
    states[row % n, component] = factor * STATE_BOUNDS[component]
    before = env_snapshot(env)
    _, err = attempt(env.reset, options={"state": states})
    assert err is not None, "a start state beyond the physical bounds was accepted"
    assert env_snapshot(env) == before, f"reset raised {err!r} but reset some of the envs"


def make_env(task: str, n: int, vector: bool, mode: AutoresetMode) -> Any:
    if not vector:
        return SINGLE_ENVS[task](episode_length=0.1)
    env_id = ENV_IDS[task]
    return gym.make_vec(
        env_id, num_envs=n, vectorization_mode="vector_entry_point", autoreset_mode=mode, episode_length=0.1
    )


@settings(max_examples=examples(250))
@given(
    task=TASKS,
    shape=st.sampled_from([(1, False), (1, True), (2, True), (3, True)]),
    mode=st.sampled_from([AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP]),
    first_seed=st.one_of(st.integers(0, 2**32), st.integers(0, 2**32), st.none()),
    data=st.data(),
)
def test_env_call_sequences(task: str, shape: tuple, mode: AutoresetMode, first_seed: Any, data: Any) -> None:
    n, vector = shape
    env, twin = make_env(task, n, vector, mode), make_env(task, n, vector, mode)
    ops = data.draw(env_ops(n, vector), label="ops")
    if first_seed is not None:  # a seeded reset first (else the twins draw different seeds)
        ops = [("reset", (), {"seed": first_seed, "options": None}), *ops]
    else:  # step before any reset must raise ResetNeeded
        assert isinstance(attempt(env.step, np.zeros((n, 1) if vector else (1,)))[1], gym.error.ResetNeeded)
    space = env.observation_space
    for k, (name, args, kwargs) in enumerate(ops):
        note(f"op {k}: {name}{args!r} {kwargs!r}")
        seed = kwargs.get("seed")
        if name == "reset" and first_seed is None and seed is None:
            continue  # an unseeded first reset draws from the OS: the twins would differ
        before = env_snapshot(env)
        result, err = attempt(getattr(env, name), *args, **kwargs)
        if err is not None:
            assert env_snapshot(env) == before, f"{name} raised {err!r} but changed the env"
            continue
        if name == "reset":
            first_seed = first_seed if first_seed is not None else 0
        twin_result, twin_err = attempt(getattr(twin, name), *args, **kwargs)
        assert twin_err is None, f"{name} succeeded on the env but not on its twin: {twin_err!r}"
        assert_same(twin_result, result, f"{name}'s result on the twin (who saw no failing calls)")
        assert env_snapshot(twin) == env_snapshot(env)
        obs = result[0]
        assert obs.dtype == np.float32 and np.isfinite(obs).all()
        assert obs.shape == space.shape


# --- 3: determinism -----------------------------------------------------------------------------


@st.composite
def valid_options(draw: st.DrawFn, task: str) -> dict[str, Any]:
    """Options that are valid for `task` and use the random streams (or make episodes end)."""
    o: dict[str, Any] = {}
    if draw(st.booleans()):
        lo = draw(st.floats(0.1, 0.8))
        o["mu"] = (lo, lo + draw(st.floats(0.0, 0.5)))
    if draw(st.booleans()):
        o["mass_scale"] = draw(st.floats(0.0, 0.3))
    if draw(st.booleans()):
        o["noise_pos"] = draw(st.floats(0.0, 0.01))
        o["noise_vel"] = draw(st.floats(0.0, 0.1))
    if draw(st.booleans()):
        o["control_rate"] = draw(st.sampled_from([100.0, 250.0, 500.0]))
    o["episode_length"] = draw(st.sampled_from([0.2, 0.5, 1.0]))
    if task == "balance":
        o["velocity_perturbation"] = draw(st.floats(0.0, 3.0))
        o["angle_perturbation"] = draw(st.floats(0.0, 0.2))
        if draw(st.booleans()):
            o["push_rate"] = draw(st.floats(0.0, 5.0))
    elif draw(st.booleans()):
        lo = draw(st.floats(0.3, 0.6))
        o["hop_range"] = (lo, lo + draw(st.floats(0.0, 0.1)))
    if task == "hop_sequence" and draw(st.booleans()):
        o["hops"] = draw(st.integers(1, 16))
    return o


def single_rollout(env: Any, seed: int, actions: np.ndarray) -> list:
    out: list = [env.reset(seed=seed)]
    for a in actions:
        step = env.step(a)
        out.append(step)
        if step[2] or step[3]:
            out.append(env.reset())  # unseeded: continues the env's own stream
    return out


@settings(max_examples=examples(40))
@given(
    task=TASKS,
    data=st.data(),
    seed=st.integers(0, 2**63),
    action_seed=st.integers(0, 2**32),
    scale=st.sampled_from([0.1, 0.5, 1.0, 3.0]),
    steps=st.integers(20, 250),
)
def test_single_env_is_deterministic(
    task: str, data: Any, seed: int, action_seed: int, scale: float, steps: int
):
    options = data.draw(valid_options(task), label="options")
    actions = np.random.default_rng(action_seed).uniform(-scale, scale, (steps, 1)).astype(np.float32)
    cls = SINGLE_ENVS[task]
    a = single_rollout(cls(**options), seed, actions)
    b = single_rollout(cls(**options), seed, actions)
    assert_same(a, b, "two rollouts with the same seed and actions")


@settings(max_examples=examples(40))
@given(
    task=TASKS,
    n=st.integers(1, 7),
    data=st.data(),
    seed=st.one_of(st.integers(0, 2**63), st.none()),
    threads=st.sampled_from([0, 1, 2]),
    mode=st.sampled_from([AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP]),
    action_seed=st.integers(0, 2**32),
    steps=st.integers(20, 200),
)
def test_vector_env_equals_single_envs(
    task: str, n: int, data: Any, seed: Any, threads: int, mode: AutoresetMode, action_seed: int, steps: int
) -> None:
    options = data.draw(valid_options(task), label="options")
    per_env = (
        data.draw(st.lists(st.integers(0, 2**64 - 1), min_size=n, max_size=n), label="per-env seeds")
        if seed is None
        else [seed + i for i in range(n)]
    )
    env_id = ENV_IDS[task]
    venv = gym.make_vec(
        env_id, num_envs=n, vectorization_mode="vector_entry_point", autoreset_mode=mode,
        num_threads=threads, **options,
    )  # fmt: skip
    cls = SINGLE_ENVS[task]
    singles = [cls(**options) for _ in range(n)]
    actions = np.random.default_rng(action_seed).uniform(-1, 1, (steps, n, 1)).astype(np.float32)
    obs, _ = venv.reset(seed=seed if seed is not None else per_env)
    for i, env in enumerate(singles):
        assert_same(env.reset(seed=per_env[i])[0], obs[i], f"env {i}'s first observation")
    pending = np.zeros(n, bool)  # NEXT_STEP: the env resets on its next step
    for k in range(steps):
        obs, r, te, tr, info = venv.step(actions[k])
        for i, env in enumerate(singles):
            where = f"env {i} step {k}"
            if pending[i]:
                o, _ = env.reset()
                sr, ste, str_ = 0.0, False, False
                pending[i] = False
            else:
                o, sr, ste, str_, _ = env.step(actions[k, i])
                if ste or str_:
                    event("an episode ended")
                    if mode == AutoresetMode.SAME_STEP:
                        assert info["_final_obs"][i], where
                        assert_same(o, info["final_obs"][i], f"{where}: final observation")
                        o, _ = env.reset()
                    else:
                        pending[i] = True
            assert_same(o, obs[i], f"{where}: observation")
            assert_same((sr, ste, str_), (r[i], te[i], tr[i]), f"{where}: reward and flags")


# --- 4: energy ----------------------------------------------------------------------------------


@st.composite
def free_starts(draw: st.DrawFn, k: int) -> np.ndarray:
    """Foot on or above the ground, no ground deformation, moderate velocities."""
    rows = []
    for _ in range(k):
        q1 = draw(sane(0.2, math.pi - 0.2))
        rows.append(
            [
                draw(sane(-0.5, 0.5)),  # x
                draw(st.one_of(st.just(0.0), sane(0.0, 0.3))),  # foot height y >= 0
                q1,
                draw(sane(-2.0, 2.0)),  # q2
                draw(sane(-1.5, 1.5)),  # xdot
                draw(sane(-2.0, 1.0)),  # ydot
                draw(sane(-3.0, 3.0)),  # q1dot
                draw(sane(-3.0, 3.0)),  # q2dot
                0.0,  # u: no tangential deformation
            ]
        )
    return np.array(rows, dtype=np.float64)


@settings(max_examples=examples(60))
@given(
    start=free_starts(8),
    mu=st.lists(sane(0.0, 1.2), min_size=8, max_size=8),
    dt=st.sampled_from([2.5e-4, 1e-4]),
    duration=st.sampled_from([0.3, 0.6]),
)
def test_energy_never_rises_without_torque(start: np.ndarray, mu: list, dt: float, duration: float) -> None:
    n = len(start)
    sim = Simulator(n, [Params(mu=m) for m in mu], dt=dt, num_threads=1)
    sim.set_state(start)
    e0 = sim.energy.copy()
    tol = 1e-6 * np.abs(e0) + 1e-6  # [J]; the integrator's own error is far below this
    peak = e0.copy()
    zero = np.zeros(n)
    touched = np.zeros(n, bool)
    for _ in range(round(duration / dt / 4)):
        sim.step(zero, 4)
        live = ~sim.diverged
        peak[live] = np.maximum(peak[live], sim.energy[live])
        touched |= sim.in_contact
    rise = peak - e0
    event(f"diverged systems: {int(sim.diverged.sum())}")
    event(f"systems that touched the ground: {int(touched.sum())} of {n}")
    bad = np.flatnonzero(rise > tol)
    assert bad.size == 0, (
        f"energy rose by {rise[bad]} J above the start {e0[bad]} J from {start[bad].tolist()} (mu {mu})"
    )


# --- 5: observations stay in the observation space ----------------------------------------------


@st.composite
def hard_options(draw: st.DrawFn, task: str) -> dict[str, Any]:
    """Valid options that make falls likely."""
    o = draw(valid_options(task))
    o["episode_length"] = 2.0
    if task == "balance":
        o["velocity_perturbation"] = draw(st.sampled_from([0.15, 3.0, 10.0]))
        o["angle_perturbation"] = draw(st.sampled_from([0.05, 0.5, 1.0]))
        if draw(st.booleans()):
            o["push_rate"] = draw(st.floats(1.0, 20.0))
            lo = draw(st.floats(0.0, 200.0))
            o["push_impulse"] = (lo, lo + draw(st.floats(0.0, 100.0)))
    if draw(st.booleans()):
        o["noise_pos"] = draw(st.sampled_from([0.01, 0.5, 1.0]))
        o["noise_vel"] = draw(st.sampled_from([0.1, 5.0, 10.0]))
    return o


@settings(max_examples=examples(60))
@given(
    task=TASKS,
    data=st.data(),
    n=st.sampled_from([1, 8]),
    seed=st.integers(0, 2**32),
    policy=st.sampled_from(["uniform", "bang", "huge", "zero"]),
    start=st.one_of(st.none(), physical_rows(8)),
    mode=st.sampled_from([AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP]),
    steps=st.integers(50, 300),
)
def test_observations_stay_in_the_space(
    task: str, data: Any, n: int, seed: int, policy: str, start: Any, mode: AutoresetMode, steps: int
) -> None:
    options = data.draw(hard_options(task), label="options")
    env_id = ENV_IDS[task]
    venv = gym.make_vec(
        env_id, num_envs=n, vectorization_mode="vector_entry_point", autoreset_mode=mode, **options
    )
    single = venv.single_observation_space
    rng = np.random.default_rng(seed)
    reset_opts = None if start is None else {"state": start[:n]}
    obs, _ = venv.reset(seed=seed, options=reset_opts)

    def check(o: np.ndarray, where: str) -> None:
        for i, row in enumerate(o):
            assert single.contains(row), f"{where}, env {i}: observation outside the space: " + ", ".join(
                f"[{j}] {row[j]!r} not in [{single.low[j]}, {single.high[j]}]"
                for j in range(len(row))
                if not single.low[j] <= row[j] <= single.high[j]
            )

    bounds = np.r_[0:8, 9:12]  # (index 8, the contact switch, is 0 or 1 by design)

    check(obs, "reset")
    for k in range(steps):
        if policy == "uniform":
            a = rng.uniform(-1, 1, (n, 1))
        elif policy == "bang":
            a = np.sign(rng.uniform(-1, 1, (n, 1))) * np.ones((n, 1))
        elif policy == "huge":
            a = rng.uniform(-1e6, 1e6, (n, 1))  # clipped to ±1
        else:
            a = np.zeros((n, 1))
        obs, _r, te, _tr, info = venv.step(a.astype(np.float32))
        check(obs, f"step {k} (terminated {te.tolist()}, diverged {info['diverged'].tolist()})")
        if "final_obs" in info:
            check(info["final_obs"][info["_final_obs"]], f"step {k}, final_obs")
        if te.any():
            event("an episode terminated")
        if ((obs[:, bounds] == single.low[bounds]) | (obs[:, bounds] == single.high[bounds])).any():
            event("an observation saturated at a bound")
