"""Native vector environments over the Rust batch (no subprocesses)."""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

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
from hopper_env.envs.single import BalanceEnv, HopEnv


class HopperVectorEnv(VectorEnv):
    """`num_envs` hopper tasks stepped together in Rust.

    Same spaces, rewards, episode ends and options as the single environment of the
    task (see its docstring). Env `i` reset with `seed=s` draws exactly what a single
    env reset with `seed=s + i` draws (Gymnasium's convention), so the batch equals
    single envs stepped one by one. Truncation is handled inside (`max_episode_steps`).

    `autoreset_mode` is `AutoresetMode.NEXT_STEP` (Gymnasium's default: the step after
    an episode ends resets that env, ignores its action and returns reward 0) or
    `AutoresetMode.SAME_STEP` (the ending step returns the next episode's first
    observation; the final one is in `info["final_obs"]`, its info in
    `info["final_info"]`). `info` is a dict of arrays with `_key` masks: the reward
    terms and `diverged` every step, the episode metrics where an episode ended.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["rgb_array", "human"],
        "render_fps": 50,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }
    task: ClassVar[str] = ""

    def __init__(
        self,
        num_envs: int = 1,
        *,
        render_mode: str | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        num_threads: int = 0,
        **options: Any,
    ) -> None:
        mode = AutoresetMode(autoreset_mode)
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode must be NEXT_STEP or SAME_STEP, got {mode}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}"
            )
        self.num_envs = int(num_envs)
        self._task = TaskBatch(self.num_envs, self.task, dict(options), num_threads=num_threads)
        self._buf = Buffers(self.num_envs)
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self.render_mode = render_mode
        self._renderer: Renderer | None = None
        self.single_observation_space = observation_space()
        self.single_action_space = action_space()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._reset_once = False
        self._same_step = mode == AutoresetMode.SAME_STEP

    @property
    def config(self) -> dict[str, Any]:
        return self._task.config()

    def reset(
        self,
        *,
        seed: int | list[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed if isinstance(seed, int) else None)
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
            if not self._reset_once:
                base = int(self.np_random.integers(2**63 - n))
                seeds = [base + i for i in range(n)]
        elif isinstance(seed, int):
            seeds = [seed + i for i in range(n)]
        else:
            if len(seed) != n:
                raise ValueError(f"seed: expected {n} seeds, got {len(seed)}")
            seeds = list(seed)
        options = dict(options or {})
        target = options.pop("target", None)
        reset_mask = options.pop("reset_mask", None)
        states = options.pop("state", None)
        if states is not None:
            states = np.asarray(states, dtype=np.float64)
            if states.shape != (n, 9):
                raise ValueError(f"options['state']: expected shape ({n}, 9), got {states.shape}")
        if options:
            raise TypeError(f"unknown reset options: {sorted(options)}")
        targets = np.broadcast_to(np.asarray(target, dtype=float), (n,)) if target is not None else None
        mask = np.ones(n, bool) if reset_mask is None else np.asarray(reset_mask, bool)
        for i in np.flatnonzero(mask):
            t = None if targets is None else float(targets[i])
            s0 = None if states is None else [float(v) for v in states[i]]
            self._task.reset(int(i), self._buf.obs, seed=seeds[i], target=t, state=s0)
        self._reset_once = True
        return self._buf.obs.copy(), {}

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if not self._reset_once:
            raise gym.error.ResetNeeded("call reset() before step()")
        b = self._buf
        b.actions[:] = check_actions(actions, self.num_envs)
        b.step(self._task, self._same_step)
        infos: dict[str, Any] = {}
        every = np.ones(self.num_envs, bool)
        for j, k in enumerate(REWARD_TERMS):
            infos[k], infos[f"_{k}"] = b.terms[:, j].copy(), every
        infos["diverged"], infos["_diverged"] = b.diverged.copy(), every
        if b.ended.any():
            ended = b.ended.copy()
            episode: dict[str, Any] = {}
            for j, k in enumerate(METRICS):
                col = b.metrics[:, j].copy()
                episode[k] = col.astype(bool) if isinstance(metric_value(k, 0.0), bool) else col
                episode[f"_{k}"] = ended
            if self._same_step:
                infos["final_obs"] = np.where(ended[:, None], b.final_obs, 0.0).astype(np.float32)
                infos["_final_obs"] = ended
                infos["final_info"] = episode
                infos["_final_info"] = ended
            else:
                # `diverged` is already there for every env, every step.
                infos.update({k: v for k, v in episode.items() if k not in ("diverged", "_diverged")})
        if self.render_mode == "human":
            self.render()
        return b.obs.copy(), b.reward.copy(), b.terminated.copy(), b.truncated.copy(), infos

    def render(self) -> list[np.ndarray] | None:  # type: ignore[override]
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode")
            return None
        if self._renderer is None:
            self._renderer = Renderer(self.render_mode, self.metadata["render_fps"])
        if self.render_mode == "human":
            self._renderer.draw(self._task.render_data(0), self.task)
            return None
        return [self._renderer.draw(self._task.render_data(i), self.task) for i in range(self.num_envs)]

    def close_extras(self, **kwargs: Any) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class BalanceVectorEnv(HopperVectorEnv):
    __doc__ = (HopperVectorEnv.__doc__ or "") + "\n    Task: " + (BalanceEnv.__doc__ or "").split("\n")[0]
    task = "balance"


class HopVectorEnv(HopperVectorEnv):
    __doc__ = (HopperVectorEnv.__doc__ or "") + "\n    Task: " + (HopEnv.__doc__ or "").split("\n")[0]
    task = "hop"
