"""Residual policies: the agent's action is added to the analytic controller's torque."""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper

from hopper_env import AnalyticPolicy


class ResidualVecEnv(VecEnvWrapper):
    """Wraps a hopper SB3 VecEnv so that the action applied is
    ``clip(analytic(obs) + scale * agent_action, -1, 1)`` (both as fractions of the
    torque limit). The analytic controller keeps its phase per env and restarts it
    at each episode start, so the agent learns a correction on top of the paper's
    controller (`scale` bounds how far it can override it).
    """

    def __init__(self, venv: Any, scale: float = 0.5) -> None:
        super().__init__(venv)
        self.scale = float(scale)
        self.base = AnalyticPolicy(venv)
        self._obs: np.ndarray | None = None
        self._start = np.ones(self.num_envs, bool)

    def reset(self) -> np.ndarray:
        self._obs = self.venv.reset()
        self._start[:] = True
        return self._obs

    def step_async(self, actions: np.ndarray) -> None:
        assert self._obs is not None, "reset() first"
        base, _ = self.base.predict(self._obs, episode_start=self._start)
        self._start[:] = False
        total = np.clip(base + self.scale * np.asarray(actions).reshape(base.shape), -1.0, 1.0)
        self.venv.step_async(total.astype(np.float32))

    def step_wait(self):  # type: ignore[override]
        obs, rewards, dones, infos = self.venv.step_wait()
        self._obs = obs
        self._start = dones.copy()
        return obs, rewards, dones, infos
