"""Native vector environments over the Rust batch (no subprocesses)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from hopper_env._core import TaskBatch
from hopper_env.envs.core import (
    BOOL_METRICS,
    I64_MAX,
    METRICS,
    REWARD_TERMS,
    U64_MAX,
    Buffers,
    Snapshots,
    action_space,
    check_actions,
    check_hop_lengths,
    check_int,
    check_option_names,
    check_options,
    check_reset_mask,
    check_seed,
    check_states,
    check_targets,
    observation_space,
    reject_masked,
)
from hopper_env.envs.render import Renderer
from hopper_env.envs.single import BalanceEnv, BalanceV1Env, HopEnv, HopSequenceEnv, HopV1Env


class HopperVectorEnv(Snapshots, VectorEnv):
    """`num_envs` hopper tasks stepped together in Rust.

    Same spaces, rewards, episode ends and options as the single environment of the
    task (see its docstring). Env `i` reset with `seed=s` draws exactly what a single
    env reset with `seed=s + i` draws (Gymnasium's convention), so the batch equals
    single envs stepped one by one. Truncation is handled inside (`max_episode_steps`).

    `autoreset_mode` is `AutoresetMode.NEXT_STEP` (Gymnasium's default: the step after
    an episode ends resets that env, ignores its action and returns reward 0) or
    `AutoresetMode.SAME_STEP` (the ending step returns the next episode's first
    observation; the final one is in `info["final_obs"]`, its info in
    `info["final_info"]`) or `AutoresetMode.DISABLED` (nothing resets by itself: reset
    ended envs with `reset(options={"reset_mask": mask})`; stepping one before that
    raises `ResetNeeded`); the mode is also the attribute `autoreset_mode`. `info` is a
    dict of arrays with `_key` masks: the reward terms and `diverged` every step, the
    episode metrics where an episode ended and the metric applies and was reached (no
    NaN anywhere: elsewhere the value is 0 and its mask False).

    `reset` takes `seed` (an int, or one int or None per env; every derived seed must be
    in [0, 2**64 − 1]) and the options of the single env, `target` (a number or one per
    env; HopSequence: `targets`, a list of hop lengths for every env or shape
    (num_envs, k)) and `state` (shape (num_envs, 9)), plus `reset_mask` (bool, shape (num_envs,)):
    reset only those envs. Everything is checked before any env is reset, so a bad seed,
    option or target raises TypeError or ValueError naming it and changes nothing. `step`
    raises `gymnasium.error.ResetNeeded` until every env has been reset once.

    Pickling, `copy.deepcopy` and `get_snapshot()` / `set_snapshot(bytes)` copy every
    env's episode exactly: the copy continues bit-identically.
    """

    _snapshot_attrs = ("_reset_once", "_was_reset", "_ended", "_np_random", "_np_random_seed")
    #: First part of the caption on rendered frames (e.g. the policy's name).
    render_label: str | None = None
    # A class default, so that `close()` (which Gymnasium < 1.4 calls from `__del__`)
    # works on an instance whose `__init__` raised before setting it.
    _renderer: Renderer | None = None

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["rgb_array", "human"],
        "render_fps": 50,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }
    task: ClassVar[str] = ""
    #: The env version (the `-vN` of its id): which observation it has.
    version: ClassVar[int] = 0
    #: The single env's `reset(options=...)` keys (`reset_mask` comes on top).
    reset_options: ClassVar[tuple[str, ...]] = ("target", "state")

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
        check_option_names(type(self), options)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}"
            )
        self.num_envs = check_int(num_envs, "num_envs", 1, I64_MAX)
        num_threads = check_int(num_threads, "num_threads", 0, I64_MAX)
        self._init_args = {
            "num_envs": self.num_envs,
            "render_mode": render_mode,
            "autoreset_mode": mode,
            "num_threads": num_threads,
            **options,
        }
        self._task = TaskBatch(
            self.num_envs, self.task, dict(options), num_threads=num_threads, version=self.version
        )
        self._buf = Buffers(self.num_envs, self._task.obs_dim)

        self.metadata = {**self.metadata, "autoreset_mode": mode}
        # Gymnasium's own vector envs have the attribute as well as the metadata key.
        self.autoreset_mode = mode
        self.render_mode = render_mode
        self.single_observation_space = observation_space(self.task, self.version)
        self.single_action_space = action_space()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._reset_once = False
        self._was_reset = np.zeros(self.num_envs, bool)  # step() needs every env reset once
        self._same_step = mode == AutoresetMode.SAME_STEP
        # DISABLED: nothing resets by itself; an ended env must be reset (reset_mask)
        # before it is stepped again.
        self._ended = np.zeros(self.num_envs, bool)

    @property
    def config(self) -> dict[str, Any]:
        return self._task.config()

    def reset(
        self,
        *,
        seed: int | list[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        # Everything is checked before anything changes (the random streams included):
        # a bad seed, option or target raises and leaves every env as it was.
        n = self.num_envs
        base_seed, seeds = self._check_seeds(seed)
        options = check_options(options, (*self.reset_options, "reset_mask"))
        target, targets, reset_mask, states = (
            options.get(k) for k in ("target", "targets", "reset_mask", "state")
        )
        if states is not None:
            states = check_states(states, (n, 9))
        if target is not None:
            target = check_targets(target, n, self.task, self._task.params)
        if targets is not None:
            targets = check_hop_lengths(targets, n, self._task.params)
        mask = np.ones(n, bool) if reset_mask is None else check_reset_mask(reset_mask, n)
        super().reset(seed=base_seed)
        if seeds is None:
            seeds = [None] * n
            if not self._reset_once:
                base = int(self.np_random.integers(2**63 - n))
                seeds = [base + i for i in range(n)]
        for i in np.flatnonzero(mask):
            t = None if target is None else float(target[i])
            ts = None if targets is None else [float(v) for v in targets[i]]
            s0 = None if states is None else [float(v) for v in states[i]]
            self._task.reset(int(i), self._buf.obs, seed=seeds[i], target=t, state=s0, targets=ts)
        self._reset_once = True
        self._was_reset |= mask
        self._ended &= ~mask
        return self._buf.obs.copy(), {}

    def _check_seeds(self, seed: Any) -> tuple[int | None, list[int | None] | None]:
        """The base seed (for `np_random`) and the per-env seeds, all in [0, 2**64 - 1]."""
        n = self.num_envs
        if seed is None:
            return None, None
        if isinstance(seed, np.ndarray) and seed.ndim == 0 and not isinstance(seed, np.ma.MaskedArray):
            seed = seed.item()
        if isinstance(seed, (int, np.integer, bool, np.bool_)):
            s = check_seed(seed)
            if s + n - 1 > U64_MAX:
                raise ValueError(
                    f"seed must be in [0, 2**64 - {n}] for {n} envs (env i is seeded with seed + i), got {s}"
                )
            return s, [s + i for i in range(n)]
        reject_masked(seed, "seed")
        if isinstance(seed, (str, bytes, Mapping)) or not isinstance(seed, (Sequence, np.ndarray)):
            raise TypeError(f"seed must be an int, a sequence of {n} ints or Nones, or None; got {seed!r}")
        seeds = list(seed)
        if len(seeds) != n:
            raise ValueError(f"seed: expected {n} seeds, got {len(seeds)}")
        return None, [None if v is None else check_seed(v, f"seed[{i}]") for i, v in enumerate(seeds)]

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if not self._was_reset.all():
            never = np.flatnonzero(~self._was_reset).tolist()
            raise gym.error.ResetNeeded(f"call reset() before step() (envs never reset: {never})")
        if self.autoreset_mode == AutoresetMode.DISABLED and self._ended.any():
            raise gym.error.ResetNeeded(
                f"autoreset is disabled and envs {np.flatnonzero(self._ended).tolist()} ended: reset them "
                "with reset(options={'reset_mask': mask}) before stepping"
            )
        b = self._buf
        b.actions[:] = check_actions(actions, self.num_envs)
        b.step(self._task, self._same_step)
        self._ended |= b.ended
        # One copy per buffer, the info entries views into it (a copy per column cost more
        # than the Python side of a step at N = 256).
        terms = b.terms.T.copy()
        every = np.ones(self.num_envs, bool)
        infos: dict[str, Any] = {k: terms[j] for j, k in enumerate(REWARD_TERMS)}
        infos.update({f"_{k}": every for k in REWARD_TERMS})
        infos["diverged"], infos["_diverged"] = b.diverged.copy(), every
        if b.ended.any():
            ended = b.ended.copy()
            cols = b.metrics.T.copy()
            # Where a metric does not apply or was not reached: 0, masked out (no NaN).
            reached = ended & ~np.isnan(cols)
            cols[~reached] = 0.0
            episode: dict[str, Any] = {}
            for j, k in enumerate(METRICS):
                episode[k] = cols[j].astype(bool) if k in BOOL_METRICS else cols[j]
                episode[f"_{k}"] = reached[j]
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
            self._renderer.draw(self._task.render_data(0), self.task, self.render_label)
            return None
        return [
            self._renderer.draw(self._task.render_data(i), self.task, self.render_label)
            for i in range(self.num_envs)
        ]

    def close_extras(self, **kwargs: Any) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class BalanceVectorEnv(HopperVectorEnv):
    __doc__ = (HopperVectorEnv.__doc__ or "") + "\n    Task: " + (BalanceEnv.__doc__ or "").split("\n")[0]
    task = "balance"


class BalanceV1VectorEnv(BalanceVectorEnv):
    __doc__ = (HopperVectorEnv.__doc__ or "") + "\n    Task: " + (BalanceV1Env.__doc__ or "").split("\n")[0]
    version = 1


class HopVectorEnv(HopperVectorEnv):
    __doc__ = (HopperVectorEnv.__doc__ or "") + "\n    Task: " + (HopEnv.__doc__ or "").split("\n")[0]
    task = "hop"


class HopV1VectorEnv(HopVectorEnv):
    __doc__ = (HopperVectorEnv.__doc__ or "") + "\n    Task: " + (HopV1Env.__doc__ or "").split("\n")[0]
    version = 1


class HopSequenceVectorEnv(HopperVectorEnv):
    __doc__ = (HopperVectorEnv.__doc__ or "") + "\n    Task: " + (HopSequenceEnv.__doc__ or "").split("\n")[0]
    task = "hop_sequence"
    version = 0
    reset_options = HopSequenceEnv.reset_options
