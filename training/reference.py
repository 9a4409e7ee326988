"""Learning a hop from the analytic controller's hops as reference motions, the way
DeepMimic (Peng et al. 2018) learns motion skills: reference-state initialisation
(episodes start from states along a reference hop, so the late phases, flight, landing
and rebalancing, are practised before the policy can launch), an imitation reward
(closeness to the reference at the same time), and early termination once the motion
has left the reference.

The env's own reward and success are unchanged (Hop-v1's): the imitation term is
added in training only, and validation runs the plain env.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnvWrapper

from hopper_env.envs.core import OBS_INDEX
from hopper_env.policy import AnalyticPolicy
from hopper_env.sb3 import HopperVecEnv

# Observation components the imitation reward compares, with the scale of each group:
# the joint angles [rad], their rates [rad/s] and the foot's position [m].
_POSE = [OBS_INDEX["q1"], OBS_INDEX["q2"]]
_RATES = [OBS_INDEX["q1dot"], OBS_INDEX["q2dot"]]
_FOOT = [OBS_INDEX["x"], OBS_INDEX["y"]]


@dataclass
class ReferenceMotions:
    """The analytic controller's hops, one per target, as the env observed them."""

    #: Hop lengths [m], one reference each.
    targets: list[float]
    #: Per reference, its observation at every control step (raw, shape (T, obs_dim)).
    obs: list[np.ndarray]
    #: Per reference, the controller's action at every control step (shape (T, 1)).
    actions: list[np.ndarray]
    #: Per reference, `HopperVecEnv.get_env_snapshot` bytes of every `every`-th step.
    snapshots: list[list[bytes]]
    #: The step each snapshot was taken at.
    every: int


def record(env_id: str, env_kwargs: dict[str, Any], targets: list[float], every: int) -> ReferenceMotions:
    """One successful hop of the analytic controller per target, in the env `env_id`
    configured as the training env is (snapshots restore only into that configuration).
    Raises RuntimeError if a reference hop does not succeed."""
    n = len(targets)
    env = HopperVecEnv(env_id, n, **env_kwargs)
    env.set_options([{"target": float(t)} for t in targets])
    obs = env.reset()
    policy = AnalyticPolicy(env)
    start = np.ones(n, bool)
    running = np.ones(n, bool)
    trace: list[list[np.ndarray]] = [[] for _ in range(n)]
    acts: list[list[np.ndarray]] = [[] for _ in range(n)]
    snaps: list[list[bytes]] = [[] for _ in range(n)]
    step = 0
    while running.any():
        for i in np.flatnonzero(running):
            trace[i].append(obs[i].copy())
            if step % every == 0:
                snaps[i].append(env.get_env_snapshot(int(i)))
        actions, _ = policy.predict(obs, episode_start=start)
        for i in np.flatnonzero(running):
            acts[i].append(actions[i].copy())
        obs, _, dones, infos = env.step(actions)
        start = dones
        for i in np.flatnonzero(dones & running):
            if not infos[i]["episode_metrics"]["success"]:
                raise RuntimeError(f"the analytic controller's reference hop of {targets[i]} m failed")
            running[i] = False
        step += 1
    return ReferenceMotions(
        [float(t) for t in targets], [np.array(t) for t in trace], [np.array(a) for a in acts], snaps, every
    )


def imitation_reward(obs: np.ndarray, ref: np.ndarray, scales: tuple[float, float, float]) -> np.ndarray:
    """DeepMimic's kind of imitation reward in [0, 1] per row: Gaussian kernels on the
    pose, the joint rates and the foot's position against the reference rows `ref`, of
    widths `scales` (rad, rad/s, m), weighted 0.5, 0.2 and 0.3."""
    pose = np.exp(-np.sum(((obs[:, _POSE] - ref[:, _POSE]) / scales[0]) ** 2, axis=1))
    rates = np.exp(-np.sum(((obs[:, _RATES] - ref[:, _RATES]) / scales[1]) ** 2, axis=1))
    foot = np.exp(-np.sum(((obs[:, _FOOT] - ref[:, _FOOT]) / scales[2]) ** 2, axis=1))
    return 0.5 * pose + 0.2 * rates + 0.3 * foot


class ImitationVecEnv(VecEnvWrapper):
    """A `HopperVecEnv` whose episodes start from the reference hops' states (one of the
    references at its start with probability `start_prob`, otherwise at a drawn recorded
    step), whose reward gains `weight` × `imitation_reward` (kernel widths `scales`)
    against the reference the episode started on, at the same time, and whose episodes
    end early (a termination) when a joint angle is more than `terminate` rad from it.
    After a reference ends its last state stays the target. `launch_boost` > 0 draws the steps
    from 0.5 s before the lift-off to the touchdown 1 + `launch_boost` times as often."""

    def __init__(
        self,
        venv: HopperVecEnv,
        motions: ReferenceMotions,
        *,
        weight: float,
        start_prob: float,
        terminate: float,
        seed: int,
        scales: tuple[float, float, float] = (0.3, 3.0, 0.1),
        launch_boost: float = 0.0,
    ) -> None:
        if not isinstance(venv, HopperVecEnv):
            raise TypeError("ImitationVecEnv wraps a HopperVecEnv directly (it restores its envs' states)")
        if not 0.0 <= start_prob <= 1.0:
            raise ValueError(f"start_prob must be in [0, 1], got {start_prob}")
        super().__init__(venv)
        self.hopper = venv
        self.motions = motions
        self.weight = float(weight)
        self.start_prob = float(start_prob)
        self.terminate = float(terminate)
        if len(scales) != 3 or not all(v > 0 for v in scales):
            raise ValueError(f"scales must be three positive widths (rad, rad/s, m), got {scales}")
        self.scales = (float(scales[0]), float(scales[1]), float(scales[2]))
        if not launch_boost >= 0:
            raise ValueError(f"launch_boost must be non-negative, got {launch_boost}")
        self.launch_boost = float(launch_boost)
        # Per reference, the chance of each recorded step as a start: 1 + launch_boost
        # from 0.5 s before the lift-off to the touchdown (the push-off and the flight).
        self._start_p = []
        period = venv.config["control_rate"] ** -1
        for o in motions.obs:
            steps = np.arange(0, len(o), motions.every)
            air = np.flatnonzero(o[:, OBS_INDEX["contact"]] < 0.5)
            w = np.ones(len(steps))
            if len(air):
                w[(steps >= air[0] - 0.5 / period) & (steps <= air[-1])] += launch_boost
            self._start_p.append(w / w.sum())
        # The references as one array, each padded with its last row (the rebalanced
        # state stays the target), so the step looks every env's row up at once.
        longest = max(len(o) for o in motions.obs)
        self._padded = np.stack([np.pad(o, ((0, longest - len(o)), (0, 0)), "edge") for o in motions.obs])
        self.rng = np.random.default_rng(seed)
        self._ref = np.zeros(venv.num_envs, int)
        self._t = np.zeros(venv.num_envs, int)

    def _restart(self, i: int) -> np.ndarray:
        m = self.motions
        k = int(self.rng.integers(len(m.targets)))
        if self.rng.random() < self.start_prob:
            j = 0
        elif self.launch_boost > 0:
            j = int(self.rng.choice(len(m.snapshots[k]), p=self._start_p[k]))
        else:  # uniform (the stream the recipe's runs drew)
            j = int(self.rng.integers(len(m.snapshots[k])))
        self._ref[i], self._t[i] = k, j * m.every
        return self.hopper.set_env_snapshot(i, m.snapshots[k][j])

    def reset(self) -> np.ndarray:
        obs = self.venv.reset()
        for i in range(self.num_envs):
            obs[i] = self._restart(i)
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self.venv.step_async(actions)

    def step_wait(self):  # type: ignore[override]
        obs, rewards, dones, infos = self.venv.step_wait()
        self._t += 1
        reached = obs.copy()
        for i in np.flatnonzero(dones):
            reached[i] = infos[i]["terminal_observation"]
        ref = self._padded[self._ref, np.minimum(self._t, self._padded.shape[1] - 1)]
        rewards = rewards + self.weight * imitation_reward(reached, ref, self.scales).astype(np.float32)
        off = np.abs(reached[:, _POSE] - ref[:, _POSE]).max(axis=1) > self.terminate
        for i in np.flatnonzero(off & ~dones):
            infos[i] = {**infos[i], "terminal_observation": reached[i], "TimeLimit.truncated": False}
        dones = dones | off
        for i in np.flatnonzero(dones):
            obs[i] = self._restart(int(i))
        return obs, rewards, dones, infos


class SameDepth(VecEnvWrapper):
    """Changes nothing: it stands in for `ImitationVecEnv` around the validation env, whose
    wrappers SB3's `sync_envs_normalization` walks in step with the training env's."""

    def reset(self) -> np.ndarray:
        return self.venv.reset()

    def step_wait(self):  # type: ignore[override]
        return self.venv.step_wait()
