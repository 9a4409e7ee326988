"""A stable-baselines3 `VecEnv` over the Rust batch, so SB3 trains on it directly."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from hopper_env._core import TaskBatch
from hopper_env.envs.core import (
    METRICS,
    REWARD_TERMS,
    Buffers,
    action_space,
    check_actions,
    metric_value,
    observation_space,
)
from hopper_env.envs.render import Renderer

_TASKS = {
    "hopper_env/Balance-v0": "balance",
    "hopper_env/Hop-v0": "hop",
    "balance": "balance",
    "hop": "hop",
}


class HopperVecEnv(VecEnv):
    """`num_envs` hopper tasks as an SB3 `VecEnv` (same-step reset, as SB3 expects).

    Each ending step returns the next episode's first observation; the final one is
    in that env's `info["terminal_observation"]`, `info["TimeLimit.truncated"]` says
    whether the episode was cut by the time limit, and the episode metrics of the
    task (see the Gymnasium env docstrings) are in `info["episode_metrics"]`, with
    `info["is_success"]` for SB3's evaluation callbacks. Options
    are those of the Gymnasium envs.
    """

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
        self.task = _TASKS[env_id]
        self._task = TaskBatch(num_envs, self.task, dict(options), num_threads=num_threads)
        self._buf = Buffers(num_envs)
        self.render_mode = render_mode
        self._renderer: Renderer | None = None
        super().__init__(num_envs, observation_space(), action_space())
        self._actions: np.ndarray | None = None

    @property
    def config(self) -> dict[str, Any]:
        return self._task.config()

    def reset(self) -> np.ndarray:
        for i in range(self.num_envs):
            seed = self._seeds[i]
            target = (self._options[i] or {}).get("target")
            self._task.reset(i, self._buf.obs, seed=seed, target=target)
        self._reset_seeds()
        self._reset_options()
        return self._buf.obs.copy()

    def step_async(self, actions: np.ndarray) -> None:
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
                metrics = {k: metric_value(k, b.metrics[i, j]) for j, k in enumerate(METRICS)}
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
        return self._renderer.draw(self._task.render_data(0), self.task)

    def get_images(self) -> Sequence[np.ndarray | None]:
        r = Renderer("rgb_array", 50)
        return [r.draw(self._task.render_data(i), self.task) for i in range(self.num_envs)]

    # The batch is one object: attributes and methods are those of this adapter.
    def _indices(self, indices: VecEnvIndices) -> Iterable[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return indices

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
