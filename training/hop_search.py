"""Learn a correction of the robust hop controller by random search over randomised
robots (issue 10's learned Hop agent: residual RL).

    python -m training.hop_search --run-name Hop-v1_ars_residual_0 --updates 20 --seed 0
    python -m training.select_checkpoint runs/Hop-v1_ars_residual_0

The shipped Hop agent (`make train-hop-landing`) is this search with ``--phases
landing``: the residual acts in the controller's landing only, where most of its
failures on randomised robots happen after a touchdown within the tolerance, and cannot
move the nominal hops' touchdown.

PPO residuals on the hop controller lost what they started with (README, "Training"):
the hop is hypersensitive to small torques held for tens of milliseconds, and PPO's
per-step exploration and noisy updates move the torque by more than the corrections
worth learning. This searches a phase-gated linear residual (`hopper_env.sb3.
phase_features`: its own weights and bias in the launch, the flight and the landing,
none while balancing) on the comparison's kind of measure instead: Augmented Random
Search (sb3-contrib's `ARS`, through `robust_search.batched_ars`: antithetic
perturbations, the best directions' score differences as the step), where a
candidate's return is the sum of `hop_score` over its episodes in every condition of
`CONDITIONS` (robots of random friction and mass, the same with sensor noise, and the
nominal robot over the hop lengths 0.30-0.70 m every centimetre), the candidates of an
update in one batch per condition on the same episodes (common random numbers), seeded
from 1,000,000 on. Hop lengths are drawn from that 1 cm grid, so that the robust
controller plans each once per process (about 4 min). The search works in
standardised features (`FEATURES`, per phase, statistics of the controller's own
nominal hops); every `--checkpoint-every` updates the residual is saved as a PPO model
with a linear actor on the raw phase features (the form `training.train
--residual-phase` trains and `training.compare` runs), for `training.select_checkpoint`
to judge on validation episodes.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from gymnasium import spaces

from hopper_env import HOP_TOLERANCE
from hopper_env.envs.core import OBS_INDEX
from hopper_env.sb3 import RESIDUAL_PHASES, HopperVecEnv, ResidualVecEnv
from training import checkpoints
from training.robust_search import TRAINING_SEED, GroupedVecEnv, batched_ars

ENV = "hopper_env/Hop-v1"
# Hop lengths of the search's episodes: the 1 cm grid the controller plans on.
GRID = tuple(round(0.01 * k, 2) for k in range(30, 71))
# Where the search's robots come from (env options), each with len(GRID) episodes per
# candidate: randomised friction and mass (the comparison's ranges), the same under the
# comparison's smallest sensor noise, and the nominal robot (every grid length once, so
# that no correction buys robustness with the nominal hops).
RANDOM = {"mu": [0.2, 0.8], "mass_factor": [0.8, 1.2]}
CONDITIONS: tuple[dict[str, Any], ...] = (RANDOM, {**RANDOM, "noise_pos": 0.002, "noise_vel": 0.02}, {})
# What the residual's weights act on, in each phase: the measured state and the
# quantities of eq (18) (`q1_error`, `q2_error` are q1, q2 less constants of the upright
# landing configuration: the bias has them). The other columns stay at weight 0.
FEATURES = ("y", "q1", "q2", "xdot", "ydot", "q1dot", "q2dot", "X", "L", "Xdot")


def hop_score(metrics: dict[str, Any]) -> float:
    """An episode's score: −1 for a fall, 0 for a hop that is not a success, and for a
    success 1 − ½ min(1, hop error / HOP_TOLERANCE), so that a correction that makes
    hops land farther from the request costs something before they fail."""
    if metrics["fell"]:
        return -1.0
    if not metrics["success"]:
        return 0.0
    return 1.0 - 0.5 * min(1.0, float(metrics["hop_error"]) / HOP_TOLERANCE)


class HopSearchVecEnv(GroupedVecEnv):
    """The residual's search as a VecEnv over one batch per condition of `CONDITIONS`.

    Each condition's batch holds `groups` × len(lengths) envs of `ResidualVecEnv(..., robust=
    True, phase=True)`; `reset` gives env `e` of every group the same seed
    ``episode_seed + 1000 k + e`` (condition `k`) and the hop length ``lengths[e]``: the
    groups run the same episodes. The observation is the standardised phase features
    (``(obs − mean) / std`` of `FEATURES` and a 1, per phase, zero outside it); the
    action is the residual (the agent's action of the `ResidualVecEnv`); the reward is
    `hop_score` on the step an episode ends."""

    def __init__(
        self,
        groups: int,
        scale: float,
        gate: float,
        stats: np.ndarray,
        lengths: tuple[float, ...] = GRID,
        phases: tuple[str, ...] = RESIDUAL_PHASES,
    ) -> None:
        unknown = set(phases) - set(RESIDUAL_PHASES)
        if unknown or not phases:
            raise ValueError(f"phases must be a non-empty subset of {RESIDUAL_PHASES}, got {phases}")
        # The phases the residual acts in (RESIDUAL_PHASES' order); in the others it stays 0.
        self.active = np.array([k for k, p in enumerate(RESIDUAL_PHASES) if p in phases])
        self.groups = groups
        self.episodes = len(lengths)
        self.scale, self.gate = scale, gate
        self.venvs = [
            ResidualVecEnv(
                HopperVecEnv(ENV, groups * self.episodes, **opts), scale, robust=True, gate=gate, phase=True
            )
            for opts in CONDITIONS
        ]
        self.obs_dim = self.venvs[0].venv.observation_space.shape[0]
        self.columns = np.array([OBS_INDEX[f] for f in FEATURES])
        # Per phase: mean and std of each feature (stats has shape (phases, 2, features)).
        self.mean, self.std = stats[self.active, 0], stats[self.active, 1]
        self.episode_seed = TRAINING_SEED
        self.lengths = np.array(lengths)
        self.steps = 0
        width = len(self.active) * (len(FEATURES) + 1)
        self.render_mode = None
        super().__init__(
            len(CONDITIONS) * groups * self.episodes,
            spaces.Box(-np.inf, np.inf, (width,), np.float32),
            self.venvs[0].action_space,
        )

    def standardise(self, features: np.ndarray) -> np.ndarray:
        """Raw phase features (N, phases × (obs_dim + 1)) → the search's (N, active
        phases × (len(FEATURES) + 1))."""
        blocks = features.reshape(len(features), len(RESIDUAL_PHASES), self.obs_dim + 1)[:, self.active]
        on = blocks[:, :, -1:]  # 1 in the current phase's block
        z = (blocks[:, :, self.columns] - self.mean) / self.std * on
        return np.concatenate([z, on], axis=2).reshape(len(features), -1).astype(np.float32)

    def raw_weights(self, theta: np.ndarray) -> np.ndarray:
        """The linear actor on the raw phase features that acts as θ on the standardised ones."""
        t = theta.reshape(len(self.active), len(FEATURES) + 1)
        w = np.zeros((len(RESIDUAL_PHASES), self.obs_dim + 1))
        w[np.ix_(self.active, self.columns)] = t[:, :-1] / self.std
        w[self.active, -1] = t[:, -1] - np.sum(t[:, :-1] * self.mean / self.std, axis=1)
        return w.reshape(-1)

    def reset(self) -> np.ndarray:
        self.seed_episodes()
        for v in self.venvs:
            v.unwrapped.set_options([{"target": float(t)} for t in self.lengths] * self.groups)
        return self.standardise(np.concatenate([v.reset() for v in self.venvs]))

    def step_async(self, actions: np.ndarray) -> None:
        self.step_batches(np.asarray(actions, np.float32).reshape(-1, 1))

    def step_wait(self):  # type: ignore[no-untyped-def]
        obs, reward, done, infos = self.wait_batches(hop_score)
        return self.standardise(obs), reward, done, infos


def feature_stats(scale: float, gate: float, lengths: tuple[float, ...] = GRID) -> np.ndarray:
    """Per phase, the mean and std of `FEATURES` along the robust controller's own
    nominal hops of `lengths` (shape (phases, 2, features)); also plans them."""
    n = len(lengths)
    venv = ResidualVecEnv(HopperVecEnv(ENV, n), scale, robust=True, gate=gate, phase=True)
    venv.venv.set_options([{"target": t} for t in lengths])
    obs = venv.reset()
    d = venv.venv.observation_space.shape[0]
    cols = np.array([OBS_INDEX[f] for f in FEATURES])
    rows: list[np.ndarray] = []
    running = np.ones(n, bool)
    while running.any():
        rows.append(obs[running])
        obs, _, done, _ = venv.step(np.zeros((n, 1), np.float32))
        running &= ~done
    blocks = np.concatenate(rows).reshape(-1, len(RESIDUAL_PHASES), d + 1)
    out = np.zeros((len(RESIDUAL_PHASES), 2, len(FEATURES)))
    for k in range(len(RESIDUAL_PHASES)):
        x = blocks[blocks[:, k, -1] == 1][:, k, cols]
        out[k] = x.mean(0), x.std(0) + 1e-6
    return out


def export(weights: np.ndarray, scale: float, gate: float, out: Path) -> None:
    """Saves a PPO model whose linear actor, on `ResidualVecEnv(..., phase=True)`'s
    observation, has `weights` and no bias (the critic is untrained)."""
    import torch
    from stable_baselines3 import PPO

    venv = ResidualVecEnv(HopperVecEnv(ENV, 1), scale, robust=True, gate=gate, phase=True)
    model = PPO("MlpPolicy", venv, policy_kwargs={"net_arch": {"pi": [], "vf": [64, 64]}}, device="cpu")
    with torch.no_grad():
        model.policy.action_net.weight.copy_(torch.as_tensor(weights[None], dtype=torch.float32))
        model.policy.action_net.bias.zero_()
    model.save(out)


def main(argv: list[str] | None = None) -> Path:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--run-name", required=True)
    ap.add_argument("--run-dir", type=Path, default=Path("runs"))
    ap.add_argument("--updates", type=int, default=20)
    ap.add_argument("--n-delta", type=int, default=8)
    ap.add_argument("--n-top", type=int, default=4)
    ap.add_argument("--delta-std", type=float, default=0.01, help="in standardised features")
    ap.add_argument("--learning-rate", type=float, default=0.005)
    ap.add_argument("--scale", type=float, default=0.05, help="residual scale (fraction of the torque limit)")
    ap.add_argument("--gate", type=float, default=0.3, help="residual_gate width in the landing")
    ap.add_argument("--checkpoint-every", type=int, default=5)
    ap.add_argument(
        "--lengths", type=float, nargs="+", default=list(GRID), help="hop lengths of the episodes [m]"
    )
    ap.add_argument(
        "--phases",
        nargs="+",
        choices=RESIDUAL_PHASES,
        default=list(RESIDUAL_PHASES),
        help="the controller's phases the residual acts in (zero in the others)",
    )
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args(argv)
    lengths = tuple(args.lengths)
    if not all(0.3 <= t <= 0.7 for t in lengths):
        raise SystemExit(f"--lengths must lie in the Hop task's 0.3-0.7 m, got {lengths}")

    import torch

    torch.set_num_threads(args.threads)
    run = args.run_dir / args.run_name
    (run / checkpoints.FOLDER).mkdir(parents=True, exist_ok=True)
    (run / "best").mkdir(exist_ok=True)
    # The config training.train would write for this residual (compare.Trained reads it).
    cfg = {
        "args": {
            "algo": "ppo",
            "env": ENV,
            "seed": args.seed,
            "residual": args.scale,
            "residual_base": "robust",
            "residual_gate": args.gate,
            "residual_hold": 1,
            "residual_phase": True,
        },
        "hyperparams": {"normalize": False, "policy_kwargs": {"net_arch": {"pi": [], "vf": [64, 64]}}},
        "hop_search": {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()},
    }
    (run / "config.yaml").write_text(yaml.safe_dump(cfg))
    t0 = time.perf_counter()
    stats = feature_stats(args.scale, args.gate, lengths)
    print(f"feature statistics and plans: {time.perf_counter() - t0:.0f} s", flush=True)
    env = HopSearchVecEnv(2 * args.n_delta + 2, args.scale, args.gate, stats, lengths, tuple(args.phases))
    curve: list[dict[str, float]] = []
    # The search starts from the controller alone: a zero residual.
    model = batched_ars(env, curve, t0, args)
    # best/ starts as the zero residual: select_checkpoint keeps it unless a search step beats it.
    zero = np.zeros(len(RESIDUAL_PHASES) * (env.obs_dim + 1))
    export(zero, args.scale, args.gate, run / "best" / "model.zip")
    for update in range(1, args.updates + 1):
        # One ARS update per call: learn() runs updates until it has counted 1 more step.
        model.learn(1, reset_num_timesteps=False)
        print(f"update {update}: {curve[-1]}", flush=True)
        if update % args.checkpoint_every == 0 or update == args.updates:
            # Named by the env steps the search has taken (select_checkpoint's convention).
            weights = env.raw_weights(model.weights.numpy().astype(np.float64))
            export(weights, args.scale, args.gate, checkpoints.model_path(run, env.steps))
    timing = {"wall_time_s": time.perf_counter() - t0, "updates": len(curve)}
    (run / "timing.json").write_text(json.dumps(timing))
    (run / "curve.json").write_text(json.dumps(curve, indent=1))
    np.save(run / "feature_stats.npy", stats)
    return run


if __name__ == "__main__":
    main()
