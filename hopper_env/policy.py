"""`AnalyticPolicy`: the paper's controller behind stable-baselines3's `predict()`."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from hopper_env._core import AnalyticController, Params, TaskBatch
from hopper_env.envs.core import OBS_INDEX

# What the controller reads of an observation: the joint state (x … q̇2, the first
# eight components, as in the simulator's state), the contact switch and the target.
_STATE = slice(OBS_INDEX["x"], OBS_INDEX["q2dot"] + 1)
_CONTACT = OBS_INDEX["contact"]
_TARGET = OBS_INDEX["target"]
_TIME = OBS_INDEX["time"]


def _hopper_env(env: Any) -> Any:
    """The hopper env under `env`: itself, a Gymnasium wrapper's `unwrapped`, the first
    env of an SB3 `DummyVecEnv`, or what an SB3 wrapper wraps. Wrappers that change the
    observation are refused: the controller must read the env's own observations."""
    from gymnasium import spaces

    from hopper_env.envs.core import observation_space

    # The instance's own attribute: SB3 wrappers forward attribute lookups to what they wrap.
    if "_task" in getattr(env, "__dict__", {}):
        return env
    inner = getattr(env, "venv", None)  # an SB3 VecEnvWrapper
    if inner is not None:
        name = type(env).__name__
        if name == "VecNormalize":
            raise TypeError(
                "AnalyticPolicy reads the env's own observations, and VecNormalize normalises them: "
                "build it from the env under VecNormalize (vec_normalize.venv) and feed it "
                "vec_normalize.get_original_obs()"
            )
        space = getattr(env, "observation_space", None)
        h = _hopper_env(inner)
        if isinstance(space, spaces.Box) and space != observation_space(h.task, h._task.version):
            raise TypeError(
                f"AnalyticPolicy cannot read the observations of {name} (its observation space differs)"
            )
        return h
    envs = getattr(env, "envs", None)  # SB3 DummyVecEnv (of Monitor-wrapped hopper envs)
    if isinstance(envs, list) and envs:
        return _hopper_env(envs[0])
    # A Gymnasium wrapper (SB3's VecEnvWrapper also has `unwrapped`, so it comes first).
    unwrapped = getattr(env, "unwrapped", None)
    if unwrapped is not None and unwrapped is not env and "_task" in getattr(unwrapped, "__dict__", {}):
        return unwrapped
    raise TypeError(f"not a hopper_env environment: {type(env).__name__}")


def _task_config(env: Any) -> tuple[str, int, dict[str, Any], Params]:
    """(task, env version, resolved options, nominal params) of a hopper env, vector env
    or SB3 VecEnv."""
    h = _hopper_env(env)
    kind = getattr(h, "task", None) or getattr(type(h), "task", None)
    return kind, h._task.version, h._task.config(), h._task.params


class AnalyticPolicy:
    """The analytic controller as a policy with SB3's signature.

    ``predict(observation, state=None, episode_start=None, deterministic=True)``
    returns ``(actions, state)`` for one observation of the env's shape (``(12,)`` for
    the v0 envs, ``(16,)`` for Balance-v1, ``(17,)`` for Hop-v1, ``(18,)`` for
    HopSequence-v0; action ``(1,)``) or a
    batch ``(N, d)`` (actions ``(N, 1)``), exactly as a trained SB3 model does, so evaluation
    code treats both alike. It reads the observation the environment gives (noise and
    all): joint state and contact (indices 0–8) and the target (11), which every
    version has. Its phase per env (balance / launch / flight / landing) restarts
    where ``episode_start`` is True; without ``episode_start`` it restarts on the
    first call and wherever the target changes (call ``reset()`` between episodes
    that share a target). In HopSequence each hop is planned and launched when it
    begins (the observed time of the hop restarts), from the rebalanced landing of the
    one before.

    Built from the environment it will act in (its task, control rate, torque limit
    and nominal parameters): ``AnalyticPolicy(env)``. Hop lengths are planned once per
    centimetre (about 4 s each, cached for the process). ``robust=True`` acts as
    ``AnalyticController(robust=True)``: it estimates the robot's mass factor (balancing:
    from its own torques as it goes; hops: with a 0.3 s dither before each launch) and
    scales its torques by it, balances with the recovery layer over eq (13) (gentler
    poles, or a searched torque sequence, while eq (13) would fall; docs/model.md §5.6),
    and hops are planned to land over friction µ 0.3–0.8 with the flight re-planned at
    lift-off (about 6 s per plan), re-planned for a lower friction bracket when the
    friction test before the launch finds one.
    """

    def __init__(self, env: Any, *, landing_q2: float = 0.0, robust: bool = False) -> None:
        self.task, version, cfg, self.params = _task_config(env)
        self.obs_dim = TaskBatch.observation_dim(self.task, version)
        if self.task not in ("balance", "hop", "hop_sequence"):
            raise TypeError(f"unknown hopper task {self.task!r}")
        self.control_period = 1.0 / float(cfg["control_rate"])
        self.torque_limit = float(cfg["torque_limit"])
        self.landing_q2 = landing_q2
        self.robust = robust
        self._ctrl: AnalyticController | None = None
        self._targets = np.zeros(0)
        self._times = np.zeros(0)
        self.unplannable: set[float] = set()

    def reset(self) -> None:
        """Forget every env's phase: the next call starts new episodes."""
        self._ctrl = None

    def _start(self, i: int, target: float) -> None:
        assert self._ctrl is not None
        if self.task == "balance":
            self._ctrl.set_balance(float(target), indices=[i])
        else:
            try:
                self._ctrl.set_hop(float(target), landing_q2=self.landing_q2, indices=[i])
            except ValueError as e:
                # No plan lands this hop at this control rate / torque limit: stay
                # balanced (the episode then fails), and say so once per target.
                if float(target) not in self.unplannable:
                    warnings.warn(f"AnalyticPolicy: {e}; balancing instead", stacklevel=3)
                    self.unplannable.add(float(target))
                self._ctrl.set_balance(0.0, indices=[i])
        self._targets[i] = target

    def phases(self) -> list[str]:
        """Each env's phase after the last `predict`: "balance", "launch", "flight" or
        "landing" (empty before the first)."""
        if self._ctrl is None:
            return []
        return self._ctrl.phases()

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        obs = np.asarray(observation)
        single = obs.ndim == 1
        obs2 = obs.reshape(-1, obs.shape[-1]).astype(np.float64)
        if obs2.shape[1] != self.obs_dim:
            d = self.obs_dim
            raise ValueError(f"observation: expected shape ({d},) or (N, {d}), got {obs.shape}")
        n = obs2.shape[0]
        targets = obs2[:, _TARGET]
        if self._ctrl is None or len(self._ctrl) != n:
            self._ctrl = AnalyticController(
                n,
                self.params,
                control_period=self.control_period,
                torque_limit=self.torque_limit,
                robust=self.robust,
            )
            self._targets = np.full(n, np.nan)
            self._times = np.full(n, np.inf)
            starts = np.ones(n, bool)
        elif episode_start is not None:
            starts = np.asarray(episode_start, bool).reshape(n)
        else:
            starts = targets != self._targets
        if self.task == "hop_sequence":
            # Each hop of a sequence is planned when it begins: its clock (observed) restarts.
            times = obs2[:, _TIME]
            starts = starts | (times < self._times)
            self._times = times.copy()
        for i in np.flatnonzero(starts):
            self._start(int(i), targets[i])
        tau = self._ctrl.act(np.ascontiguousarray(obs2[:, _STATE]), obs2[:, _CONTACT] > 0.5)
        actions = np.clip(tau / self.torque_limit, -1.0, 1.0).astype(np.float32).reshape(n, 1)
        return (actions[0] if single else actions), state
