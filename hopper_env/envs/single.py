"""The single environments: `hopper_env/Balance-v0`, `-v1`, `hopper_env/Hop-v0`, `-v1` and
`hopper_env/HopSequence-v0`."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium.envs.registration import EnvSpec

from hopper_env._core import TaskBatch
from hopper_env.envs.core import (
    REWARD_TERMS,
    Buffers,
    Snapshots,
    action_space,
    arguments_table,
    check_actions,
    check_hop_lengths,
    check_option_names,
    check_options,
    check_seed,
    check_states,
    check_targets,
    episode_metrics,
    observation_space,
)
from hopper_env.envs.render import Renderer

_COMMON_DOC = """
    ## Action Space

    | Num | Action | Min | Max | Unit |
    |-----|--------|-----|-----|------|
    | 0 | knee torque τ as a fraction of `torque_limit` (clipped to [−1, 1]) | −1 | 1 | — |

    The torque is held for one control period (zero-order hold) over
    `round(1 / (control_rate · dt))` physics steps.

    ## Observation Space

    `Box(12,)` of float32; indices 0–7 carry Gaussian sensor noise when `noise_pos` /
    `noise_vel` are set, and 9–10 are computed from the noisy values with the nominal
    parameters, as a controller on the robot would. Every component saturates at the
    bounds below, so an observation is always in `observation_space`.

    | Num | Observation | Min | Max | Unit |
    |-----|-------------|-----|-----|------|
    | 0 | foot x relative to its position at reset | −5 | 5 | m |
    | 1 | foot height y (ground at 0; negative = compression) | −3 | 3 | m |
    | 2 | q1, lower-link angle from +x | −2π | 2π | rad |
    | 3 | q2, knee angle relative to the lower link | −2π | 2π | rad |
    | 4 | ẋ | −20 | 20 | m/s |
    | 5 | ẏ | −20 | 20 | m/s |
    | 6 | q̇1 | −60 | 60 | rad/s |
    | 7 | q̇2 | −120 | 120 | rad/s |
    | 8 | foot contact switch (normal force > 0) | 0 | 1 | — |
    | 9 | X, CoM offset from the foot (eq 8) | −1.5 | 1.5 | m |
    | 10 | L, angular momentum about the foot (eq 9) | −60 | 60 | kg m²/s |
    | 11 | target: {target} | −3 | 3 | {target_unit} |

    Everything the analytic controller needs (`hopper_env.AnalyticPolicy` reads 0–8 and 11).

    ## Reset options

    `reset(seed=..., options={{"target": value, "state": s}})`: `target` fixes this
    episode's target (index 11); `state`, a 9-vector `(x, y, q1, q2, ẋ, ẏ, q̇1, q̇2, u)`,
    replaces the drawn start state (its foot x becomes the episode's origin). The seed
    (an int in [0, 2**64 − 1]), the options and the target (Hop: a hop length in (0, 2] m;
    Balance: |q2d| ≤ 2.5 rad with a valid balanced configuration) are all checked before
    anything is reset: a bad one raises TypeError or ValueError naming it and changes nothing.
"""

_ARGS_DOC = (
    """
    ## Arguments

"""
    + arguments_table()
    + """

    Invalid values raise `ValueError` naming the option; unknown options raise `TypeError`.
"""
)


class HopperEnv(Snapshots, gym.Env[np.ndarray, np.ndarray]):
    """Base of the single environments; see `BalanceEnv` and `HopEnv`.

    Pickling and `copy.deepcopy` copy the whole episode (robot, random streams,
    `np_random`): the copy continues bit-identically. `get_snapshot()` and
    `set_snapshot(bytes)` do the same cheaply, for search and planning methods.
    """

    _snapshot_attrs = ("_needs_reset", "_seeded", "_np_random", "_np_random_seed", "_spec")
    #: First part of the caption on rendered frames (e.g. the policy's name).
    render_label: str | None = None

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["human", "rgb_array"], "render_fps": 50}
    task: ClassVar[str] = ""
    #: The env version (the `-vN` of its id): which observation it has.
    version: ClassVar[int] = 0
    #: The keys `reset(options=...)` takes.
    reset_options: ClassVar[tuple[str, ...]] = ("target", "state")

    def __init__(
        self, config: Mapping[str, Any] | str | None = None, *, render_mode: str | None = None, **options: Any
    ) -> None:
        # RLlib passes its EnvContext (a dict of the options) positionally; a string is
        # the render mode given positionally, as Gymnasium's own envs take it.
        if isinstance(config, str):
            render_mode = config
        elif isinstance(config, Mapping):
            options = {**config, **options}
            render_mode = options.pop("render_mode", render_mode)
        elif config is not None:
            raise TypeError(f"config must be a dict of options or a render mode, got {type(config).__name__}")
        check_option_names(type(self), options)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}"
            )
        self._options = dict(options)
        self._init_args = {"render_mode": render_mode, **self._options}
        self._task = TaskBatch(1, self.task, self._options, version=self.version)
        self._buf = Buffers(1, self._task.obs_dim)
        self.render_mode = render_mode
        self._renderer: Renderer | None = None
        self.observation_space = observation_space(self.task, self.version)
        self.action_space = action_space()
        self._needs_reset = True
        self._seeded = False

    @property
    def spec(self) -> EnvSpec | None:  # type: ignore[override]
        """The registration spec, with `max_episode_steps` the episode's length in steps
        (the episode length is an option, so the registry leaves it open; wrappers that
        need it, such as `TimeAwareObservation`, read it here, and `gym.make` adds no
        `TimeLimit` that could disagree with the env's own truncation)."""
        return self.__dict__.get("_spec")

    @spec.setter
    def spec(self, value: EnvSpec | None) -> None:
        steps = self._task.max_episode_steps
        if value is not None and value.max_episode_steps != steps:
            value = dataclasses.replace(value, max_episode_steps=steps)
        self.__dict__["_spec"] = value

    @property
    def config(self) -> dict[str, Any]:
        """The resolved options."""
        return self._task.config()

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        # Everything is checked before anything changes (the random stream included).
        if seed is not None:
            seed = check_seed(seed)
        options = check_options(options, self.reset_options)
        target, targets, start = options.get("target"), options.get("targets"), options.get("state")
        if target is not None:
            target = float(check_targets(target, 1, self.task, self._task.params)[0])
        if targets is not None:
            targets = [float(t) for t in check_hop_lengths(targets, 1, self._task.params)[0]]
        if start is not None:
            start = [float(v) for v in check_states(start, (9,))]
        super().reset(seed=seed)
        if seed is None and not self._seeded:
            seed = int(self.np_random.integers(2**63))
        self._task.reset(0, self._buf.obs, seed=seed, target=target, state=start, targets=targets)
        self._seeded = True
        self._needs_reset = False
        return self._buf.obs[0].copy(), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise gym.error.ResetNeeded("call reset() before step() (and after an episode ends)")
        self._buf.actions[:] = check_actions(action, 1)
        self._buf.step(self._task, same_step=False)
        b = self._buf
        info: dict[str, Any] = {k: float(b.terms[0, j]) for j, k in enumerate(REWARD_TERMS)}
        info["diverged"] = bool(b.diverged[0])
        terminated, truncated = bool(b.terminated[0]), bool(b.truncated[0])
        if b.ended[0]:
            info.update(episode_metrics(b.metrics[0]))
            info["is_success"] = info["success"]  # what SB3's Monitor and EvalCallback log
            self._needs_reset = True
        if self.render_mode == "human":
            self.render()
        return b.obs[0].copy(), float(b.reward[0]), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode= to the constructor")
            return None
        if self._renderer is None:
            self._renderer = Renderer(self.render_mode, self.metadata["render_fps"])
        return self._renderer.draw(self._task.render_data(0), self.task, self.render_label)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class BalanceEnv(HopperEnv):
    __doc__ = (
        """Balance recovery of the one-joint knee-leg hopper (`hopper_env/Balance-v0`).

    ## Description

    The planar hopper of Azad & Featherstone (two links, one knee actuator, a foot on
    a compliant ground with Coulomb friction and slip) starts near a random balanced
    configuration (eq 16: both links sloping upward, CoM above the foot) with random
    joint rates, and must come to rest in that configuration. Optional pushes (random
    horizontal impulses on the upper link) and randomised friction, masses and sensor
    noise make it a robustness benchmark; `hopper_env.AnalyticPolicy` (the paper's
    balance controller, eqs 8–17) is the baseline.
"""
        + _COMMON_DOC.format(target="knee angle q2d of the target configuration", target_unit="rad")
        + """
    ## Rewards

    `reward = reward_alive + reward_error + reward_torque + reward_terminal`, each term
    also in `info`: `reward_alive` = w_alive (1) per step (0 on the falling step);
    `reward_error` = w_error exp(−‖err‖ / error_scale) with
    err = (q1 − q1d, q2 − q2d, q̇1, q̇2) (a bonus of up to 1 per step near the target,
    not a penalty: a recovery takes joint rates of several rad/s, which a quadratic
    penalty scores as worse than a slow fall); `reward_torque` = −w_torque a²;
    `reward_terminal` = +success_bonus (100) on the step the hopper first counts as
    recovered, −fall_penalty (100) when the episode terminates by a fall or a
    diverged simulation.

    ## Starting State

    Target `q2d ~ U(q2_range)` (or `reset(options={"target": q2d})`), `q1d` balances it;
    angles offset by U(±angle_perturbation), joint rates U(±velocity_perturbation),
    foot at rest on the ground at its static compression.

    ## Episode End

    ### Termination
    1. Fall: the knee or the head touches the ground, or the CoM is below 0.25 m or
       more than 0.4 m from the foot horizontally (unrecoverable).
    2. Diverged simulation (`info["diverged"]` is True).

    ### Truncation
    After `episode_length` seconds (default 5 s = 1250 steps at 250 Hz).

    At the end of an episode `info` holds: `recovered` (balanced to within
    `balanced_tol` at some time), `time_to_recovery` [s], `max_slip_distance` (largest
    foot displacement from the start) [m], `peak_torque` [N m], `energy_used`
    (∑|τ Δq2|) [J], `fell`, `diverged`, `success` (recovered and did not fall),
    `episode_return`, `episode_length`.
"""
        + _ARGS_DOC
        + """
    ## Version History

    * v0: initial version (before the first release its error term was −w_error ‖err‖²
      and it had no recovery bonus; that reward was replaced because the analytic
      controller's recoveries scored worse than falling, see `reward_error`).
    * v0 fixes (spaces, rewards, termination and success unchanged): observations
      saturate at the bounds of `observation_space` (in falls and spins they exceeded
      them, |L| up to 170 against ±60); options are checked against the ranges in the
      Arguments table; a simulation that integrates unstably (a ground too stiff or
      damped for `dt`) or leaves the physical bounds ends the episode as diverged.
    """
    )
    task = "balance"


_V1_ROWS = """    | 12 | q1 − q1d, lower-link angle from the target configuration | −2π | 2π | rad |
    | 13 | q2 − q2d, knee angle from the target configuration | −2π | 2π | rad |
    | 14 | q1d, the target configuration's lower-link angle (X = 0, eq 8) | −π | π | rad |
    | 15 | Ẋ, rate of the CoM offset from the foot (eq 13's feedback term) | −30 | 30 | m/s |
"""

_V1_HISTORY = """    * v1: the observation gains the goal-relative components 12–15 (q1 − q1d, q2 − q2d,
      q1d, Ẋ; `Box(16,)`; 0–11 unchanged). With them the balance law of eq (13),
      τ = −kv Ẋ − kx X + kp L + τd, is a linear function of the observation (a linear
      least-squares fit of the analytic controller's torques on it: 0.8 N m rms, and
      97 % of nominal episodes recovered with the fit), where v0 hid Ẋ in a nonlinear
      function of the joint angles and rates. Rewards, termination and success are v0's.
"""


def _v1_doc(doc: str, env_id: str, rows: str, dim: int, history: str) -> str:
    """A v0 docstring turned into v1's: id, observation size and table, history."""
    last_row = "    | 11 | target:"
    i = doc.index("\n", doc.index(last_row)) + 1
    doc = doc[:i] + rows + doc[i:]
    doc = doc.replace(f"`hopper_env/{env_id}-v0`", f"`hopper_env/{env_id}-v1`", 1).replace(
        "`Box(12,)`", f"`Box({dim},)`", 1
    )
    return doc.rstrip() + "\n" + history + "    "


class BalanceV1Env(BalanceEnv):
    __doc__ = _v1_doc(BalanceEnv.__doc__ or "", "Balance", _V1_ROWS, 16, _V1_HISTORY)
    version = 1


class HopEnv(HopperEnv):
    __doc__ = (
        """Hop and rebalance with the one-joint knee-leg hopper (`hopper_env/Hop-v0`).

    ## Description

    The hopper of Azad & Featherstone starts balanced upright, must hop a target
    distance (part of the observation) and come to rest balanced upright where it
    lands. Launch, flight and landing are all on the compliant ground with friction,
    so slip at lift-off and at the landing impact is real. `hopper_env.AnalyticPolicy`
    (the paper's controller: launch by time reversal, flight foot placement eqs 19–20,
    landing and rebalancing, with a hop planner) is the baseline.
"""
        + _COMMON_DOC.format(target="hop length LH", target_unit="m")
        + """
    ## Rewards

    `reward = reward_alive + reward_error + reward_torque + reward_terminal`, each term
    also in `info`: `reward_alive` = w_alive per step (default 0: success ends the
    episode, so a survival bonus would pay for not hopping); `reward_error` =
    −w_error |x − LH| (foot distance still to go; standing still for a whole
    episode costs about 15); `reward_torque` = −w_torque a²; `reward_terminal` =
    success_bonus (1 − min(1, |hop error| / 0.1 m)) on success, −fall_penalty on a
    fall or a diverged simulation.

    ## Starting State

    At rest balanced upright on the ground; `LH ~ U(hop_range)` (or
    `reset(options={"target": LH})`).

    ## Episode End

    ### Termination
    1. Success: after a flight, back on the ground and balanced upright to within
       `balanced_tol` (`info["success"]`).
    2. Fall: the knee or the head touches the ground.
    3. Diverged simulation (`info["diverged"]`).

    ### Truncation
    After `episode_length` seconds (default 12 s = 3000 steps at 250 Hz).

    At the end of an episode `info` holds: `hop_length` (foot displacement from the
    start) [m], `hop_error` |hop_length − LH| [m], `flight_time` [s], `slip_liftoff`
    and `slip_landing` (foot sliding before lift-off / after touchdown) [m],
    `time_to_rebalance` after touchdown [s], `fell`, `diverged`, `success`,
    `peak_torque`, `energy_used`, `episode_return`, `episode_length`.
"""
        + _ARGS_DOC
        + """
    ## Version History

    * v0: initial version.
    * v0 fixes (spaces, rewards, termination and success unchanged): observations
      saturate at the bounds of `observation_space` (in falls and spins they exceeded
      them, |L| up to 170 against ±60); options are checked against the ranges in the
      Arguments table; a simulation that integrates unstably (a ground too stiff or
      damped for `dt`) or leaves the physical bounds ends the episode as diverged.
    """
    )
    task = "hop"


_HOP_V1_ROWS = """    | 12 | q1 − q1d, lower-link angle from the landing configuration (upright) | −2π | 2π | rad |
    | 13 | q2 − q2d, knee angle from the landing configuration | −2π | 2π | rad |
    | 14 | q1d, the landing configuration's lower-link angle (X = 0, eq 8) | −π | π | rad |
    | 15 | Ẋ, rate of the CoM offset from the foot (eq 13's feedback term) | −30 | 30 | m/s |
    | 16 | time since the episode began | 0 | 1000 | s |
"""

_HOP_V1_HISTORY = """    * v1: the observation gains the landing configuration's goal-relative components
      12–15 (as Balance-v1's) and the time since the episode began (16; `Box(17,)`;
      0–11 unchanged): a hop is a timed motion, and the analytic controller's launch
      tracks a reference indexed by time (eq 18), so without the time its action was not
      a function of the observation and imitating it failed (DAgger on v0: every
      episode fell). Success is now the hop the task asks for: rebalanced within 3 cm
      (`hopper_env.HOP_TOLERANCE`) of the requested length; v0 counted any rebalanced
      landing, wherever it was. Rewards and termination are v0's.
"""


class HopV1Env(HopEnv):
    __doc__ = _v1_doc(HopEnv.__doc__ or "", "Hop", _HOP_V1_ROWS, 17, _HOP_V1_HISTORY)
    version = 1


_HOP_SEQUENCE_ROWS = """    | 17 | the next hop's length (0 while the current hop is the last) | −3 | 3 | m |
"""


class HopSequenceEnv(HopV1Env):
    __doc__ = (
        """Hops of requested lengths back to back (`hopper_env/HopSequence-v0`).

    ## Description

    Hop-v1's hop, several times in one episode: the hopper starts balanced upright,
    hops the first requested length, lands and rebalances upright, then hops the next
    from where it stands, and so on; the episode succeeds when every hop has landed,
    rebalanced and come within 3 cm (`hopper_env.HOP_TOLERANCE`) of its length. Each
    hop is Hop-v1's task from the state the previous one left: the observation's foot
    x, target and time are the current hop's, so a Hop-v1 policy can run a sequence
    unchanged. `hopper_env.AnalyticPolicy` (the paper's controller, one planned hop
    after another, as `AnalyticController.set_hops` does) is the baseline.

    ## Action Space

    As Hop-v1's: the knee torque as a fraction of `torque_limit`, in [−1, 1].

    ## Observation Space

    `Box(18,)` of float32: Hop-v1's 17 components, taken per hop, and one more.

    | Num | Observation | Min | Max | Unit |
    |-----|-------------|-----|-----|------|
    | 0–10 | Hop-v1's (foot x relative to the current hop's start, y, q1, q2, rates, contact, X, L) | | | |
    | 11 | target: the current hop's length LH | −3 | 3 | m |
    | 12–15 | Hop-v1's landing-configuration errors, q1d and Ẋ | | | |
    | 16 | time since the current hop began (the episode start, then each rebalance) | 0 | 1000 | s |
"""
        + _HOP_SEQUENCE_ROWS
        + """
    Sensor noise, saturation and bounds as in Hop-v1 (`help(hopper_env.envs.HopV1Env)`).

    ## Reset options

    `reset(seed=..., options={"targets": [0.5, 0.3, 0.7], "state": s})`: `targets` fixes
    the hop lengths of this episode, 1 to `TaskBatch.max_hops` (16) of them (and so how
    many hops it has; without it `hops` lengths are drawn from `hop_range`); `state` as in
    Hop-v1. Everything is checked before anything is reset.

    ## Rewards

    Hop-v1's terms, per hop: `reward_error` = −w_error |x − LH| of the current hop;
    `reward_terminal` = success_bonus (1 − min(1, |hop error| / 0.1 m)) each time a hop
    rebalances, −fall_penalty on a fall or a diverged simulation.

    ## Starting State

    At rest balanced upright on the ground; hop lengths `LH ~ U(hop_range)`, `hops` of
    them (or `options["targets"]`).

    ## Episode End

    ### Termination
    1. The last hop has landed and rebalanced upright to within `balanced_tol`; a hop
       that rebalances off target does not end the episode (the next one starts), but
       the episode then fails.
    2. Fall: the knee or the head touches the ground.
    3. Diverged simulation (`info["diverged"]`).

    ### Truncation
    After `episode_length` seconds (default 36 s = 12 s per hop of the default 3; raise
    it with `hops` or longer `targets`).

    At the end of an episode `info` holds: `hops_done` (hops landed and rebalanced),
    `hop_length` (the whole distance from the episode's start) [m], `hop_error` (the
    largest |hop length − LH| over the hops, the unfinished one included) [m],
    `flight_time`, `slip_liftoff`, `slip_landing`, `time_to_rebalance` (the last hop's),
    `fell`, `diverged`, `success` (every hop within 3 cm), `peak_torque`, `energy_used`,
    `episode_return`, `episode_length`. The single env's `hop_results()` gives each
    hop's requested and measured length.
"""
        + _ARGS_DOC
        + """
    ## Version History

    * v0: initial version.
    """
    )
    task = "hop_sequence"
    version = 0
    reset_options = ("targets", "state")

    def hop_results(self) -> tuple[list[float], list[float]]:
        """`(requested, landed)`: this episode's hop lengths, and the measured lengths of the
        hops that have rebalanced so far, in order [m]."""
        return self._task.hops(0)
