"""A stable-baselines3 `VecEnv` over the Rust batch, so SB3 trains on it directly, the
residual wrapper that adds an agent's action to the analytic controller's, and the
wrappers of the learned balancers (a mass-adaptive torque scale; error integrals, a
low-pass filter, a choice of columns in the observation)."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvWrapper

from hopper_env._core import MassEstimates, TaskBatch
from hopper_env.envs.core import (
    I64_MAX,
    OBS_INDEX,
    OBS_NAMES,
    REWARD_TERMS,
    U64_MAX,
    Buffers,
    Snapshots,
    action_space,
    check_actions,
    check_hop_lengths,
    check_int,
    check_options,
    check_seed,
    check_states,
    check_targets,
    episode_metrics,
    observation_space,
)
from hopper_env.envs.render import Renderer
from hopper_env.policy import AnalyticPolicy, _task_config

# Env id -> (core task, env version).
_TASKS = {
    "hopper_env/Balance-v0": ("balance", 0),
    "hopper_env/Balance-v1": ("balance", 1),
    "hopper_env/Hop-v0": ("hop", 0),
    "hopper_env/Hop-v1": ("hop", 1),
    "hopper_env/HopSequence-v0": ("hop_sequence", 0),
    "balance": ("balance", 0),
    "hop": ("hop", 0),
}


class HopperVecEnv(Snapshots, VecEnv):
    """`num_envs` hopper tasks as an SB3 `VecEnv` (same-step reset, as SB3 expects).

    Each ending step returns the next episode's first observation; the final one is
    in that env's `info["terminal_observation"]`, `info["TimeLimit.truncated"]` says
    whether the episode was cut by the time limit, and the episode metrics of the
    task (see the Gymnasium env docstrings) are in `info["episode_metrics"]`, with
    `info["is_success"]` for SB3's evaluation callbacks. Options
    are those of the Gymnasium envs.
    """

    # Pickling, deepcopy and get_snapshot()/set_snapshot() copy every env exactly.
    _snapshot_attrs = ("_needs_reset", "_actions", "_seeds", "_options", "reset_infos")
    #: First part of the caption on rendered frames (e.g. the policy's name).
    render_label: str | None = None

    def __init__(
        self,
        env_id: str,
        num_envs: int = 1,
        *,
        num_threads: int = 0,
        render_mode: str | None = None,
        **options: Any,
    ) -> None:
        if env_id not in _TASKS:
            raise ValueError(f"env_id must be one of {sorted(_TASKS)}, got {env_id!r}")
        self.task, self.version = _TASKS[env_id]
        num_envs = check_int(num_envs, "num_envs", 1, I64_MAX)
        num_threads = check_int(num_threads, "num_threads", 0, I64_MAX)
        self._init_args = {
            "env_id": env_id,
            "num_envs": num_envs,
            "num_threads": num_threads,
            "render_mode": render_mode,
            **options,
        }
        self._task = TaskBatch(
            num_envs, self.task, dict(options), num_threads=num_threads, version=self.version
        )
        self._buf = Buffers(num_envs, self._task.obs_dim)
        self.render_mode = render_mode
        self._renderer: Renderer | None = None
        super().__init__(num_envs, observation_space(self.task, self.version), action_space())
        self._actions: np.ndarray | None = None
        self._needs_reset = True

    @property
    def config(self) -> dict[str, Any]:
        return self._task.config()

    def reset(self) -> np.ndarray:
        # The seeds (`seed()`) and options (`set_options()`) of every env are checked
        # before any env is reset: a bad one raises and leaves every env as it was.
        n = self.num_envs
        if len(self._seeds) != n or len(self._options) != n:
            raise ValueError(
                f"expected {n} seeds and {n} options, got {len(self._seeds)} and {len(self._options)}"
            )
        seeds = [None if s is None else check_seed(s, f"seed of env {i}") for i, s in enumerate(self._seeds)]
        targets: list[float | None] = []
        sequences: list[list[float] | None] = []
        states: list[list[float] | None] = []
        keys = ("targets", "state") if self.task == "hop_sequence" else ("target", "state")
        for i, opts in enumerate(self._options):
            opts = check_options(opts, keys)
            t, ts, s0 = opts.get("target"), opts.get("targets"), opts.get("state")
            name = f"options[{i}]"
            if t is not None:
                t = float(check_targets(t, 1, self.task, self._task.params, f"{name}['target']")[0])
            if ts is not None:
                ts = [float(v) for v in check_hop_lengths(ts, 1, self._task.params, f"{name}['targets']")[0]]
            if s0 is not None:
                s0 = [float(v) for v in check_states(s0, (9,), f"{name}['state']")]
            targets.append(t)
            sequences.append(ts)
            states.append(s0)
        for i in range(n):
            self._task.reset(
                i, self._buf.obs, seed=seeds[i], target=targets[i], state=states[i], targets=sequences[i]
            )
        self._needs_reset = False
        self._reset_seeds()
        self._reset_options()
        return self._buf.obs.copy()

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seeds the next reset: env i gets `seed + i` (SB3's convention), each in [0, 2**64 - 1]."""
        if seed is not None:
            seed = check_seed(seed)
            if seed + self.num_envs - 1 > U64_MAX:
                raise ValueError(
                    f"seed must be in [0, 2**64 - {self.num_envs}] for {self.num_envs} envs "
                    f"(env i is seeded with seed + i), got {seed}"
                )
        return super().seed(seed)

    def get_env_snapshot(self, index: int) -> bytes:
        """Env `index` alone, exactly: its robot, episode, random stream and the observation
        it last gave. `set_env_snapshot` puts it into any env of a `HopperVecEnv` of the same
        configuration (reference-state initialisation: start episodes from states of a
        reference motion)."""
        return self._task.get_env_snapshot(check_int(index, "index", 0, self.num_envs - 1), self._buf.obs)

    def set_env_snapshot(self, index: int, snapshot: bytes) -> np.ndarray:
        """Replaces env `index` by a `get_env_snapshot()` of an env of the same configuration
        (ValueError otherwise; nothing changes) and returns its observation: the env
        continues from there as the one it was taken from would have. The other envs are
        untouched, so `reset()` must still come first."""
        i = check_int(index, "index", 0, self.num_envs - 1)
        self._task.set_env_snapshot(i, snapshot, self._buf.obs)
        return self._buf.obs[i].copy()

    def step_async(self, actions: np.ndarray) -> None:
        if self._needs_reset:
            raise ResetNeeded("call reset() before step()")
        self._actions = check_actions(actions, self.num_envs)

    def step_wait(self):  # type: ignore[override]
        if self._actions is None:
            raise RuntimeError("step_async() must come before step_wait()")
        b = self._buf
        b.actions[:] = self._actions
        self._actions = None
        b.step(self._task, same_step=True)
        infos: list[dict[str, Any]] = []
        for i in range(self.num_envs):
            info: dict[str, Any] = {k: float(b.terms[i, j]) for j, k in enumerate(REWARD_TERMS)}
            info["diverged"] = bool(b.diverged[i])
            if b.ended[i]:
                info["terminal_observation"] = b.final_obs[i].copy()
                info["TimeLimit.truncated"] = bool(b.truncated[i] and not b.terminated[i])
                metrics = episode_metrics(b.metrics[i])
                info["episode_metrics"] = metrics
                info["is_success"] = metrics["success"]  # SB3's EvalCallback logs success rates
            infos.append(info)
        dones = b.terminated | b.truncated
        return b.obs.copy(), b.reward.astype(np.float32), dones.copy(), infos

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def render(self, mode: str | None = None) -> np.ndarray | None:
        mode = mode or self.render_mode or "rgb_array"
        if self._renderer is None or self._renderer.mode != mode:
            self._renderer = Renderer(mode, 50)
        return self._renderer.draw(self._task.render_data(0), self.task, self.render_label)

    def get_images(self) -> Sequence[np.ndarray | None]:
        r = Renderer("rgb_array", 50)
        return [r.draw(self._task.render_data(i), self.task, self.render_label) for i in range(self.num_envs)]

    # The batch is one object: attributes and methods are those of this adapter.
    def _indices(self, indices: VecEnvIndices) -> Iterable[int]:
        n = self.num_envs
        if indices is None:
            return range(n)
        idx = [indices] if isinstance(indices, (int, np.integer)) else list(indices)
        for i in idx:
            try:
                check_int(i, "indices", -n, n - 1)
            except ValueError:
                raise IndexError(f"indices: env index {i} is out of range for {n} envs") from None
        return idx

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        value = getattr(self, attr_name)
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError(f"cannot set {attr_name!r} on individual envs of a Rust batch")

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        method = getattr(self, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._indices(indices)]


# The balance error's components in a v1 observation (controller/balance.rs: the norm of
# (q1 − q1d, q2 − q2d, q̇1, q̇2) is what "balanced within a tolerance" means).
_BALANCE_ERROR = [OBS_INDEX[k] for k in ("q1_error", "q2_error", "q1dot", "q2dot")]


def balance_error_norm(obs: np.ndarray) -> np.ndarray:
    """‖(q1 − q1d, q2 − q2d, q̇1, q̇2)‖ per row of v1 observations `obs` (N, d), float64."""
    return np.linalg.norm(np.asarray(obs, np.float64)[:, _BALANCE_ERROR], axis=1)


def residual_gate(obs: np.ndarray, width: float) -> np.ndarray:
    """``min(1, (‖err‖ / width)²)`` per row of v1 observations `obs` (N, d), ``‖err‖``
    the balance error to the target configuration; all ones for ``width == 0``.

    A residual scaled by it vanishes where the robot is balanced. Ungated, a correction
    of 0.5 N m held at rest keeps the analytic controller's balance law (static
    stiffness about 27 N m per unit of error) outside the 0.01 tolerance, so no hop of
    Hop-v1 counts as rebalanced, and it biases the robust controller's mass
    identification, which reads the controller's own torques (README, "Training")."""
    if width <= 0:
        return np.ones((len(obs), 1), np.float32)
    return np.minimum(1.0, (balance_error_norm(obs) / width) ** 2).astype(np.float32).reshape(-1, 1)


def residual_action(base: np.ndarray, action: np.ndarray, scale: float | np.ndarray) -> np.ndarray:
    """The action a residual policy applies: ``clip(base + scale * action, -1, 1)`` as
    float32, `base` being the analytic controller's action (both as fractions of the
    torque limit, `action` reshaped to `base`'s shape; `scale` a number or one per row,
    e.g. `residual_scale`)."""
    total = np.clip(base + scale * np.asarray(action).reshape(base.shape), -1.0, 1.0)
    return total.astype(np.float32)


# The analytic controller's phases a phase-gated residual acts in (none while it balances
# before a hop: there the robust controller identifies the mass from its own torques).
RESIDUAL_PHASES = ("launch", "flight", "landing")


def phase_features(obs: np.ndarray, phases: Sequence[str]) -> np.ndarray:
    """A phase-gated residual's observation: per row of `obs` (N, d), one block
    ``[obs, 1]`` per phase of `RESIDUAL_PHASES`, the one of the controller's current
    phase filled and the others zero, float32 (N, 3 (d + 1)). A linear policy on it has
    weights and a bias of its own in each phase, and is zero while balancing."""
    obs = np.asarray(obs, np.float32)
    n, d = obs.shape
    out = np.zeros((n, len(RESIDUAL_PHASES), d + 1), np.float32)
    for k, name in enumerate(RESIDUAL_PHASES):
        rows = np.array([p == name for p in phases], bool)
        out[rows, k, :d] = obs[rows]
        out[rows, k, d] = 1.0
    return out.reshape(n, -1)


def residual_scale(
    obs: np.ndarray, scale: float, gate: float, phases: Sequence[str] | None = None
) -> np.ndarray:
    """Per row, the factor on a residual's action: ``scale * residual_gate(obs, gate)``,
    or for a phase-gated residual (`phases` given) `scale`, times the gate only in the
    landing (the phases before it are far from any balanced rest but start there)."""
    g = residual_gate(obs, gate)
    if phases is not None:
        g = np.where(np.array([p == "landing" for p in phases])[:, None], g, np.float32(1.0))
    return (scale * g).astype(np.float32)


class ResidualVecEnv(VecEnvWrapper):
    """Wraps a hopper SB3 VecEnv so that the action applied is
    ``residual_action(analytic(obs), agent_action, residual_scale(obs, ...))``. The
    analytic controller keeps its phase per env and restarts it at each episode start,
    so the agent learns a correction on top of the paper's controller, or of the robust
    one with ``robust=True`` (`scale` bounds how far it can override it; ``gate > 0``
    scales the correction by ``residual_gate(obs, gate)``, v1 observations only).

    ``phase=True``: the agent observes `phase_features` of the observation and the
    controller's phase for it (the controller acts on each observation as it arrives, so
    its phase is known before the agent's action), and the gate applies in the landing
    only (`residual_scale`).

    ``hold=k`` holds each agent action for k control periods of the controller (one
    agent step is k env steps; its reward is their sum). An env whose episode ends
    inside a hold reports it at the end of the hold, with that episode's last info;
    for the rest of the hold its next episode runs the controller alone.
    """

    def __init__(
        self,
        venv: Any,
        scale: float = 0.5,
        *,
        robust: bool = False,
        gate: float = 0.0,
        hold: int = 1,
        phase: bool = False,
    ) -> None:
        self.phase = bool(phase)
        space = venv.observation_space
        if self.phase:
            width = len(RESIDUAL_PHASES) * (space.shape[0] + 1)
            space = spaces.Box(-np.inf, np.inf, (width,), np.float32)
        super().__init__(venv, observation_space=space)
        self.scale = float(scale)
        self.gate = float(gate)
        self.hold = int(hold)
        if self.gate > 0 and venv.observation_space.shape[0] <= max(_BALANCE_ERROR):
            raise ValueError("gate needs a v1 observation (the balance errors q1_error, q2_error)")
        if self.hold < 1:
            raise ValueError(f"hold must be at least 1, got {hold}")
        if not self.gate >= 0:
            raise ValueError(f"gate must be non-negative (0: no gate), got {gate}")
        self.base = AnalyticPolicy(venv, robust=robust)
        self._obs: np.ndarray | None = None
        self._base: np.ndarray | None = None
        self._phases: list[str] | None = None
        self._actions: np.ndarray | None = None

    def _observe(self, obs: np.ndarray, start: np.ndarray) -> np.ndarray:
        """The controller acts on `obs` (its action is applied at the next step); returns
        what the agent observes."""
        self._obs = obs
        self._base, _ = self.base.predict(obs, episode_start=start)
        self._phases = self.base.phases() if self.phase else None
        return phase_features(obs, self._phases) if self._phases is not None else obs

    def reset(self) -> np.ndarray:
        return self._observe(self.venv.reset(), np.ones(self.num_envs, bool))

    def step_async(self, actions: np.ndarray) -> None:
        assert self._obs is not None, "reset() first"
        self._actions = np.asarray(actions)

    def step_wait(self):  # type: ignore[override]
        assert self._base is not None and self._actions is not None, "step_async() first"
        total = np.zeros(self.num_envs, np.float32)
        ended = np.zeros(self.num_envs, bool)
        final: list[dict[str, Any] | None] = [None] * self.num_envs
        last_phase = ["balance"] * self.num_envs
        obs, dones = self._obs, np.zeros(self.num_envs, bool)
        for k in range(self.hold):
            if k > 0:
                self._observe(obs, dones.copy())
            # After its episode ended inside the hold, an env runs the controller alone.
            scale = np.where(
                ended[:, None], 0.0, residual_scale(self._obs, self.scale, self.gate, self._phases)
            )
            obs, rewards, dones, infos = self.venv.step(residual_action(self._base, self._actions, scale))
            total += np.where(ended, 0.0, rewards).astype(np.float32)
            for i in np.flatnonzero(dones & ~ended):
                final[i] = infos[i]
                if self._phases is not None:
                    last_phase[i] = self._phases[i]
            ended |= dones
        infos = [f if f is not None else info for f, info in zip(final, infos, strict=True)]
        if self.phase:
            # The final observation in the phase of the controller's last action.
            _rewrite_terminal_observations(
                infos, ended, lambda i, o: phase_features(o[None], [last_phase[i]])[0]
            )
        return self._observe(obs, dones.copy()), total, ended, infos


def _rewrite_terminal_observations(infos: list[dict[str, Any]], dones: np.ndarray, rewrite: Any) -> None:
    """Replaces the `terminal_observation` of each env that ended by `rewrite(i, final)`:
    what an observation wrapper must do to the final observations SB3 bootstraps from."""
    for i in np.flatnonzero(dones):
        final = infos[i].get("terminal_observation")
        if final is not None:
            infos[i]["terminal_observation"] = rewrite(int(i), np.asarray(final))


# What an `ObservationFilterVecEnv` passes through unfiltered: the contact switch, and
# what the task defines rather than a sensor measures.
_UNFILTERED = ("contact", "target", "q1d", "time", "next_target")


def agent_period(venv: Any) -> float:
    """The time between two of the agent's actions in `venv` (a `HopperVecEnv` or a
    wrapper of one) [s]: the control period, times the hold of a wrapper that repeats
    each action (``hold``)."""
    return getattr(venv, "hold", 1) / float(venv.get_attr("config")[0]["control_rate"])


class ObservationFilterVecEnv(VecEnvWrapper):
    """A first-order low-pass filter on the measured components of the observation:
    ``y ← y + α (o − y)`` each agent step, ``α = 1 − exp(−h / time_constant)`` with ``h``
    the agent's period (so the filter is the same at every control rate), starting at
    each episode's first observation. The contact switch, the target, q1d, the time and
    the next hop's length pass unchanged.

    Against sensor noise: a policy trained behind the filter learns a law that copes with
    its lag, and white noise on its input reaches it attenuated by ``sqrt(α / (2 − α))``
    (0.49 for a 20 ms time constant at 100 Hz). A finished episode's
    ``terminal_observation`` is filtered too.
    """

    def __init__(self, venv: Any, time_constant: float) -> None:
        if not (np.isfinite(time_constant) and time_constant > 0):
            raise ValueError(f"time_constant must be positive and finite, got {time_constant}")
        self.time_constant = float(time_constant)
        self.alpha = float(-np.expm1(-agent_period(venv) / self.time_constant))
        d = venv.observation_space.shape[0]
        names = OBS_NAMES[:d] + [""] * max(0, d - len(OBS_NAMES))
        self.filtered = np.array([name not in _UNFILTERED for name in names])
        super().__init__(venv)
        self.state = np.zeros((self.num_envs, d), np.float32)

    def _filter(self, state: np.ndarray, obs: np.ndarray) -> np.ndarray:
        y = np.asarray(obs, np.float32).copy()
        y[..., self.filtered] = (state + self.alpha * (y - state))[..., self.filtered]
        return y

    def reset(self) -> np.ndarray:
        self.state = np.asarray(self.venv.reset(), np.float32).copy()
        return self.state.copy()

    def step_wait(self):  # type: ignore[override]
        obs, rewards, dones, infos = self.venv.step_wait()
        _rewrite_terminal_observations(infos, dones, lambda i, final: self._filter(self.state[i], final))
        y = self._filter(self.state, obs)
        # An ended env's obs is its next episode's first: its filter restarts there.
        y[dones] = np.asarray(obs, np.float32)[dones]
        self.state = y
        return y.copy(), rewards, dones, infos


# The errors an `ErrorIntegralVecEnv` integrates: those from the balanced configuration,
# and the names of the columns it appends.
_INTEGRATED = [OBS_INDEX[k] for k in ("q1_error", "q2_error")]
INTEGRAL_NAMES = ("q1_error_integral", "q2_error_integral")


def observation_names(venv: Any) -> list[str]:
    """The name of each observation column of `venv` (a `HopperVecEnv` or a wrapper of
    one): the task's `OBS_NAMES`, then what wrappers append (`INTEGRAL_NAMES`)."""
    names = getattr(venv, "obs_names", None)
    if names is None:
        names = OBS_NAMES[: venv.observation_space.shape[0]]
    return list(names)


class ErrorIntegralVecEnv(VecEnvWrapper):
    """Appends the time integrals of the observed errors from the balanced configuration,
    ``∫ (q1 − q1d) dt`` and ``∫ (q2 − q2d) dt`` [rad s] since the episode began, to a v1
    observation (columns ``d`` and ``d + 1``), each clipped to ``±bound`` (anti-windup).

    A memoryless law answers a model error (the robot 20 % heavier than the model: its
    holding torque 20 % off) with a steady offset, outside the 0.01 recovery tolerance;
    with the integral in its observation a policy can act on it as a PI law does. The
    integral is a rectangle sum over the agent's steps: ``I ← clip(I + h e, ±bound)``
    with ``e`` the error just observed and ``h`` the agent's period (the control period
    times a residual's hold), so its value does not depend on the control rate. With
    ``window`` it integrates only while the balance error (`balance_error_norm`) is
    below it (conditional integration: the recovery's transient, the knee half a radian
    off for a fraction of a second, does not wind it up). Each episode starts at zero; a
    finished episode's ``terminal_observation`` carries its final integral.
    """

    def __init__(self, venv: Any, bound: float = 1.0, window: float = math.inf) -> None:
        d = venv.observation_space.shape[0]
        if d <= max(_INTEGRATED):
            raise ValueError("ErrorIntegralVecEnv needs a v1 observation (q1_error, q2_error)")
        if not (np.isfinite(bound) and bound > 0):
            raise ValueError(f"bound must be positive and finite, got {bound}")
        if not window > 0:
            raise ValueError(f"window must be positive (inf: integrate everywhere), got {window}")
        self.bound = float(bound)
        self.window = float(window)
        self.period = agent_period(venv)
        lim = np.full(len(_INTEGRATED), self.bound, np.float32)
        space = spaces.Box(
            np.concatenate([venv.observation_space.low, -lim]),
            np.concatenate([venv.observation_space.high, lim]),
            dtype=np.float32,
        )
        super().__init__(venv, observation_space=space)
        self.integral = np.zeros((self.num_envs, len(_INTEGRATED)), np.float32)
        self.obs_names = [*observation_names(venv), *INTEGRAL_NAMES]

    def _with_integral(self, obs: np.ndarray) -> np.ndarray:
        return np.concatenate([obs, self.integral], axis=1, dtype=np.float32)

    def _add(self, integral: np.ndarray, obs: np.ndarray) -> np.ndarray:
        """``integral`` (n, 2) after observing ``obs`` (n, d)."""
        near = balance_error_norm(obs) < self.window
        step = np.where(near[:, None], self.period * np.asarray(obs, np.float64)[:, _INTEGRATED], 0.0)
        return np.clip(integral + step, -self.bound, self.bound)

    def reset(self) -> np.ndarray:
        obs = self.venv.reset()
        self.integral[:] = 0.0
        return self._with_integral(obs)

    def _final(self, i: int, final: np.ndarray) -> np.ndarray:
        """Env `i`'s terminal observation with the integral its last step completes."""
        total = self._add(self.integral[i : i + 1], final[None])[0]
        return np.concatenate([final, total]).astype(np.float32)

    def step_wait(self):  # type: ignore[override]
        obs, rewards, dones, infos = self.venv.step_wait()
        _rewrite_terminal_observations(infos, dones, self._final)
        self.integral[:] = self._add(self.integral, obs)
        # An ended env's obs is its next episode's first: its integral restarts at zero.
        self.integral[dones] = 0.0
        return self._with_integral(obs), rewards, dones, infos


class ObservationSelectVecEnv(VecEnvWrapper):
    """Passes the policy only the observation columns named in `keep`, in that order
    (names from `observation_names`: the task's `OBS_NAMES` and the error integrals).

    For a policy that should not act on some measurements: a linear balance law given the
    foot's position and rates as well learns large gains on them (README, "Training"),
    which pass sensor noise to the torque; given only the goal-relative features it can
    express eq (13) and little else (PPO did not learn the recovery that way: README,
    "Random search on the comparison's measure"). A finished episode's
    ``terminal_observation`` is selected too.
    """

    def __init__(self, venv: Any, keep: Sequence[str]) -> None:
        names = observation_names(venv)
        keep = list(keep)
        unknown = [k for k in keep if k not in names]
        if unknown or not keep or len(set(keep)) != len(keep):
            raise ValueError(f"keep must name distinct columns of {names}, got {keep}")
        self.columns = np.array([names.index(k) for k in keep])
        space = venv.observation_space
        super().__init__(
            venv,
            observation_space=spaces.Box(space.low[self.columns], space.high[self.columns], dtype=np.float32),
        )
        self.obs_names = keep

    def reset(self) -> np.ndarray:
        return np.asarray(self.venv.reset(), np.float32)[:, self.columns]

    def step_wait(self):  # type: ignore[override]
        obs, rewards, dones, infos = self.venv.step_wait()
        _rewrite_terminal_observations(infos, dones, lambda i, final: final[self.columns])
        return np.asarray(obs, np.float32)[:, self.columns], rewards, dones, infos


# The joint state `(x, y, q1, q2, ẋ, ẏ, q̇1, q̇2)` an observation starts with, as measured.
_JOINT_STATE = slice(0, OBS_INDEX["q2dot"] + 1)


def _joint_state(obs: np.ndarray) -> np.ndarray:
    """The measured joint state of each row of `obs` (N, d), float64 (N, 8)."""
    return np.array(np.asarray(obs)[..., _JOINT_STATE], np.float64)


class MassAdaptVecEnv(VecEnvWrapper):
    """Scales the agent's torque by a running estimate `f` of how much heavier the robot
    is than its model: the action applied is ``clip(f a, −1, 1)``.

    The robust controller's balancing (`AnalyticController(robust=True)`) does this to
    eq (13): scaling every mass by `f` scales the equations of motion by `f`, so a law
    tuned on the model behaves on the heavier robot as on the model, up to the torque
    limit. `f` is `MassEstimates`' (the knee row of the equations of motion on the env's
    nominal parameters, fitted to the measured joint state and the torques applied, with
    the torque of the period before as the instrument against sensor noise; `prior` and
    `limit` are its settings); it starts at 1 in each episode. It reads the observation's
    joint state as measured, so it wraps the env itself, inside any observation wrapper
    (`agent_pipeline` puts it there).
    """

    def __init__(self, venv: Any, prior: float = 0.01, limit: float = 2.0) -> None:
        super().__init__(venv)
        _, _, cfg, params = _task_config(venv)
        self.period = agent_period(venv)
        self.torque_limit = float(cfg["torque_limit"])
        self.estimates = MassEstimates(self.num_envs, params, prior, limit)
        # The torque applied over the last agent period and the one before [N m]: the
        # period's data and its instrument.
        self.tau = np.zeros(self.num_envs)
        self.tau_before = np.zeros(self.num_envs)

    def reset(self) -> np.ndarray:
        obs = self.venv.reset()
        self.estimates.restart(_joint_state(obs))
        self.tau[:], self.tau_before[:] = 0.0, 0.0
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        a = check_actions(actions, self.num_envs)
        scaled = np.clip(a * self.estimates.factors(), -1.0, 1.0).astype(np.float32)[:, None]
        self.venv.step_async(scaled)
        # The torque as the env applies it (the float32 action times the limit); kept only
        # once the env has taken the action.
        self.tau_before, self.tau = self.tau, scaled[:, 0].astype(np.float64) * self.torque_limit

    def step_wait(self):  # type: ignore[override]
        obs, rewards, dones, infos = self.venv.step_wait()
        # The period that just ended ends at the final observation of an env that ended.
        state = _joint_state(obs)
        for i in np.flatnonzero(dones):
            state[i] = _joint_state(infos[i]["terminal_observation"])
        self.estimates.update(state, self.tau, self.tau_before, self.period)
        if dones.any():
            # An ended env's obs is its next episode's first: its estimate starts again there.
            self.estimates.restart(_joint_state(obs), np.asarray(dones, bool))
            self.tau[dones], self.tau_before[dones] = 0.0, 0.0
        return obs, rewards, dones, infos


def agent_pipeline(
    venv: Any,
    obs_filter: dict[str, float] | None = None,
    error_integral: dict[str, float] | None = None,
    observe: Sequence[str] | None = None,
    mass_adapt: dict[str, float] | None = None,
) -> Any:
    """`venv` behind a learned balancer's wrappers, in the one order training and
    evaluation both use: the mass-adaptive torque scale (`MassAdaptVecEnv`, on the
    measured observation), the low-pass filter (`ObservationFilterVecEnv`), the error
    integrals (`ErrorIntegralVecEnv`), the choice of columns (`ObservationSelectVecEnv`);
    each only where its settings are given (the run's `mass_adapt`, `obs_filter`,
    `error_integral` and `observe` hyperparameters; ``{}`` for `mass_adapt` is its
    defaults)."""
    if mass_adapt is not None:
        venv = MassAdaptVecEnv(venv, **mass_adapt)
    if obs_filter:
        venv = ObservationFilterVecEnv(venv, **obs_filter)
    if error_integral:
        venv = ErrorIntegralVecEnv(venv, **error_integral)
    if observe:
        venv = ObservationSelectVecEnv(venv, observe)
    return venv
