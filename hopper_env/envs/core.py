"""What the single and the vector environments share: spaces, buffers, info."""

from __future__ import annotations

import copy
import numbers
import operator
import pickle
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from hopper_env._core import STATE_BOUNDS, STATE_NAMES, Params, TaskBatch, balance_gains, balanced_q1

REWARD_TERMS: list[str] = list(TaskBatch.reward_terms)
METRICS: list[str] = list(TaskBatch.metric_names)
BOOL_METRICS = {"recovered", "fell", "diverged", "success"}

# The observation layout and bounds are the core's (`task::observation`), never re-typed.
# An env observes the first components of the layout, as many as its task and
# version have (`observation_space`).
OBS_NAMES: list[str] = list(TaskBatch.obs_names)
OBS_INDEX: dict[str, int] = {name: i for i, name in enumerate(OBS_NAMES)}
OBS_LOW = np.array(TaskBatch.obs_low, dtype=np.float32)
OBS_HIGH = np.array(TaskBatch.obs_high, dtype=np.float32)


def arguments_table() -> str:
    """The Arguments table of the env docstrings, made from the core's option table."""

    def fmt(v: Any) -> str:
        if isinstance(v, tuple):
            return "(" + ", ".join(f"{x:g}" for x in v) + ")"
        if isinstance(v, float):
            return f"{v:g}"
        return "paper values"

    kinds = {"number": "float", "range": "float or (low, high)", "params": "`hopper_env.Params`"}
    rows = [
        "| Parameter | Type | Default | Unit | Description |",
        "|-----------|------|---------|------|-------------|",
        '| `render_mode` | str | None | — | "rgb_array" or "human" |',
    ]
    names = {"balance": "Balance", "hop": "Hop", "hop_sequence": "HopSequence"}
    for o in TaskBatch.options():
        defaults = {name: fmt(o[f"default_{task}"]) for task, name in names.items()}
        if len(set(defaults.values())) == 1:
            default = defaults["Balance"]
        else:
            default = "; ".join(f"{name} {d}" for name, d in defaults.items())
        # A Hop option applies to both hop tasks.
        scopes = {
            None: "",
            "balance": "Balance: ",
            "hop": "Hop, HopSequence: ",
            "hop_sequence": "HopSequence: ",
        }
        where = scopes[o["task"]]
        unit = "—" if o["unit"] == "-" else o["unit"]
        rows.append(f"| `{o['name']}` | {kinds[o['kind']]} | {default} | {unit} | {where}{o['doc']} |")
    return "\n".join("    " + r for r in rows)


def observation_space(task: str, version: int = 0) -> spaces.Box:
    """The observation space of `task`'s env version `version`: the first components of
    the core's layout."""
    d = TaskBatch.observation_dim(task, version)
    return spaces.Box(OBS_LOW[:d], OBS_HIGH[:d], shape=(d,), dtype=np.float32)


def action_space() -> spaces.Box:
    return spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)


class Buffers:
    """Arrays the Rust batch fills in place every step (allocated once)."""

    def __init__(self, n: int, obs_dim: int) -> None:
        self.obs = np.zeros((n, obs_dim), dtype=np.float32)
        self.reward = np.zeros(n, dtype=np.float64)
        self.terminated = np.zeros(n, dtype=bool)
        self.truncated = np.zeros(n, dtype=bool)
        self.terms = np.zeros((n, len(REWARD_TERMS)), dtype=np.float64)
        self.ended = np.zeros(n, dtype=bool)
        self.metrics = np.zeros((n, len(METRICS)), dtype=np.float64)
        self.final_obs = np.zeros((n, obs_dim), dtype=np.float32)
        self.diverged = np.zeros(n, dtype=bool)
        self.actions = np.zeros(n, dtype=np.float64)

    def step(self, task: TaskBatch, same_step: bool) -> None:
        task.step(
            self.actions,
            same_step,
            self.obs,
            self.reward,
            self.terminated,
            self.truncated,
            self.terms,
            self.ended,
            self.metrics,
            self.final_obs,
            self.diverged,
        )


def metric_value(name: str, v: float) -> Any:
    return bool(v) if name in BOOL_METRICS else float(v)


def episode_metrics(row: np.ndarray) -> dict[str, Any]:
    """The metrics of one ended episode that apply to its task and were reached: a
    metric that does not apply (`hop_length` in Balance) or was not reached
    (`time_to_recovery` without a recovery) is absent, never NaN (replay buffers such
    as Tianshou's refuse NaN)."""
    return {k: metric_value(k, v) for k, v in zip(METRICS, row, strict=True) if not np.isnan(v)}


def check_option_names(cls: type, options: Mapping[str, Any]) -> None:
    """TypeError in Python's own wording for a keyword that is not an option (libraries
    such as TorchRL retry without a keyword when they see that wording)."""
    known = {o["name"] for o in TaskBatch.options()}
    for key in options:
        if key not in known:
            raise TypeError(f"{cls.__name__}.__init__() got an unexpected keyword argument {key!r}")


def check_actions(actions: Any, n: int) -> np.ndarray:
    """Actions as float64 of shape (n,), or a clear error."""
    reject_masked(actions, "actions")
    a = np.asarray(actions)
    if a.dtype.kind not in "fiu":
        raise TypeError(f"actions must be numeric, got dtype {a.dtype}")
    if a.size != n or a.shape not in (
        (n,),
        (n, 1),
        (1,) if n == 1 else (n,),
        () if n == 1 else (n,),
    ):
        raise ValueError(f"actions: expected shape ({n}, 1), got {a.shape}")
    a = a.reshape(n).astype(np.float64)
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        raise ValueError(f"action of env {bad[0]} is not finite ({a[bad[0]]})")
    return a


# --- argument checks: everything is validated before anything changes ----------------------------

U64_MAX = 2**64 - 1
I64_MAX = 2**63 - 1
HOP_MAX: float = TaskBatch.max_hop_length  # the core's `task::episode::check_target` bounds
Q2_MAX: float = TaskBatch.max_target_q2
MAX_HOPS: int = TaskBatch.max_hops


def reject_masked(value: Any, name: str) -> None:
    """TypeError for a `numpy.ma.MaskedArray`: the Rust core would read the masked values."""
    if isinstance(value, np.ma.MaskedArray):
        raise TypeError(
            f"{name} must not be a numpy.ma.MaskedArray (its mask would be ignored); "
            "pass a plain array, e.g. `value.filled(...)`"
        )


def check_int(value: Any, name: str, low: int, high: int) -> int:
    """`value` as a Python int in [low, high]: TypeError when it is not an integer (a bool
    included), ValueError naming `name` when it is out of range (however large)."""
    if isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be an int, got a bool ({value})")
    try:
        v = operator.index(value)
    except TypeError:
        raise TypeError(f"{name} must be an int, got {type(value).__name__}") from None
    if not low <= v <= high:
        raise ValueError(f"{name} must be in [{low}, {high}], got {v}")
    return v


def check_seed(value: Any, name: str = "seed") -> int:
    """A seed of the Rust random streams: an int in [0, 2**64 - 1]."""
    return check_int(value, name, 0, U64_MAX)


def check_options(options: Any, allowed: tuple[str, ...]) -> dict[str, Any]:
    """The reset options as a new dict; TypeError for a non-mapping or an unknown key."""
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise TypeError(f"options must be a dict or None, got {type(options).__name__}")
    unknown = sorted(str(k) for k in options if k not in allowed)
    if unknown:
        raise TypeError(f"unknown reset options: {unknown} (known: {list(allowed)})")
    return dict(options)


def _real_array(value: Any, name: str) -> np.ndarray:
    """`value` as a float64 array, or TypeError for masked arrays and non-real values."""
    reject_masked(value, name)
    a = np.asarray(value)
    if a.dtype.kind == "O" and all(
        isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_)) for v in a.flat
    ):
        return a.astype(np.float64)
    if a.dtype.kind not in "fiu":
        raise TypeError(f"{name} must be real numbers, got dtype {a.dtype}")
    return a.astype(np.float64)


def check_target_value(t: float, task: str, params: Params, name: str) -> None:
    """ValueError naming `name` unless `t` is a valid target of `task`: a hop length in
    (0, 2] m (hop), or a knee angle |q2d| <= 2.5 rad with a valid balanced configuration
    (balance) — the checks the Rust reset makes, made here before any env is reset."""
    if not np.isfinite(t):
        raise ValueError(f"{name} = {t} is not a valid target for this task: not finite")
    if task in ("hop", "hop_sequence"):
        if not 0.0 < t <= HOP_MAX:
            raise ValueError(
                f"{name} = {t} is not a valid target for this task: "
                f"the hop length must be in (0, {HOP_MAX:g}] m"
            )
        return
    if abs(t) > Q2_MAX:
        raise ValueError(f"{name} = {t} is not a valid target for this task: |q2d| must be <= {Q2_MAX:g} rad")
    try:
        balance_gains(balanced_q1(t, params), t, params)
    except ValueError as e:
        raise ValueError(
            f"{name} = {t} is not a valid target for this task: no valid balanced configuration ({e})"
        ) from None


def check_targets(
    value: Any, n: int, task: str, params: Params, name: str = "options['target']"
) -> np.ndarray:
    """Reset targets as float64 of shape (n,) (a number is used for every env), each checked."""
    a = _real_array(value, name)
    if a.ndim == 0:
        check_target_value(float(a), task, params, name)
        return np.full(n, float(a))
    if a.shape not in ((n,), (1,)):
        raise ValueError(f"{name}: expected a number or shape ({n},), got shape {a.shape}")
    for i, t in enumerate(a):
        check_target_value(float(t), task, params, f"{name}[{i}]")
    return np.broadcast_to(a, (n,))


def check_hop_lengths(value: Any, n: int, params: Params, name: str = "options['targets']") -> np.ndarray:
    """HopSequence reset targets as float64 of shape (n, k): a sequence of k hop lengths
    (the same for every env) or one row per env, 1 <= k <= MAX_HOPS, each checked."""
    a = _real_array(value, name)
    if a.ndim == 1:
        a = np.broadcast_to(a, (n, a.shape[0]))
    if a.ndim != 2 or a.shape[0] != n or not 1 <= a.shape[1] <= MAX_HOPS:
        raise ValueError(
            f"{name}: expected 1 to {MAX_HOPS} hop lengths, or shape ({n}, k) with k in that range; "
            f"got shape {np.shape(value)}"
        )
    for i, row in enumerate(a):
        for k, t in enumerate(row):
            where = f"{name}[{k}]" if n == 1 else f"{name}[{i}][{k}]"
            check_target_value(float(t), "hop_sequence", params, where)
    return a


def check_states(value: Any, shape: tuple[int, ...], name: str = "options['state']") -> np.ndarray:
    """Start states as float64 of `shape` ((9,) or (n, 9)), all finite."""
    a = _real_array(value, name)
    if a.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {a.shape}")
    bad = np.argwhere(~np.isfinite(a))
    if bad.size:
        where = tuple(int(j) for j in bad[0])
        env = f" of env {where[0]}" if len(where) == 2 else ""
        raise ValueError(f"{name}: component {STATE_NAMES[where[-1]]!r}{env} is not finite ({a[where]})")
    # The core's physical bounds, checked here too so that a batch is refused whole.
    far = np.argwhere(np.abs(a) > np.asarray(STATE_BOUNDS))
    if far.size:
        where = tuple(int(j) for j in far[0])
        env = f" of env {where[0]}" if len(where) == 2 else ""
        raise ValueError(
            f"{name}: component {STATE_NAMES[where[-1]]!r}{env} is {float(a[where])!r}, beyond its physical "
            f"bound ±{STATE_BOUNDS[where[-1]]:g}"
        )
    return a


def check_reset_mask(value: Any, n: int) -> np.ndarray:
    """A partial-reset mask (Gymnasium's `options["reset_mask"]`): bool of shape (n,) with at
    least one True; ValueError for a wrong shape or dtype."""
    name = "options['reset_mask']"
    reject_masked(value, name)
    m = np.asarray(value)
    if m.dtype != np.bool_:
        raise ValueError(f"{name} must have dtype bool, got {m.dtype}")
    if m.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {m.shape}")
    if not m.any():
        raise ValueError(f"{name} must have at least one True value")
    return m.copy()


class Snapshots:
    """Exact snapshots of a hopper env: the Rust batch (every robot, episode and random
    stream, `TaskBatch.get_snapshot`), the step buffers, and the Python attributes named
    in `_snapshot_attrs` (reset bookkeeping, Gymnasium's `np_random`). Pickling and
    `copy.deepcopy` go through it, so a copy continues bit-identically; `get_snapshot()`
    / `set_snapshot()` are the cheap form for search methods. A snapshot is a pickle:
    restore only snapshots you made. The renderer is not part of it."""

    _snapshot_attrs: ClassVar[tuple[str, ...]] = ()
    _task: TaskBatch
    _buf: Buffers
    _init_args: dict[str, Any]

    def get_snapshot(self) -> bytes:
        """The env's exact state, as bytes (see the class docstring)."""
        attrs = {k: getattr(self, k) for k in self._snapshot_attrs if hasattr(self, k)}
        return pickle.dumps({"task": self._task.get_snapshot(), "buffers": vars(self._buf), "attrs": attrs})

    def set_snapshot(self, snapshot: bytes) -> None:
        """Restores `get_snapshot()` bytes of an env of the same kind and size; all or
        nothing (ValueError for anything else)."""
        try:
            state = pickle.loads(snapshot)
            task, buffers, attrs = state["task"], state["buffers"], state["attrs"]
            ours = vars(self._buf)
            if set(buffers) != set(ours) or any(np.shape(buffers[k]) != ours[k].shape for k in ours):
                raise ValueError("its buffers are of another size")
        except Exception as e:
            raise ValueError(f"snapshot: not a snapshot of this env ({e})") from e
        self._task.set_snapshot(task)  # checks the Rust part fully before changing it
        for k, v in buffers.items():
            ours[k][...] = v
        for k, v in attrs.items():
            setattr(self, k, copy.deepcopy(v))

    def __getstate__(self) -> dict[str, Any]:
        return {"init": self._init_args, "snapshot": self.get_snapshot()}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(**state["init"])  # type: ignore[misc]
        self.set_snapshot(state["snapshot"])
