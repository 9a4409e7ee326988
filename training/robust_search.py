"""Fine-tune a linear Balance law by random search over the comparison's kinds of
perturbation (issue 9's robust agent).

    python -m training.robust_search training/models/Balance-v1_ppo_integral_0 \\
        --run-name Balance-v1_ars_blend_0 --blend-analytic 0.3 --updates 40
    python -m training.select_checkpoint runs/Balance-v1_ars_blend_0

PPO fine-tuning loses a precise balance law within a few updates (README, "Training"),
and it optimises the return of the conditions it trains under, not the comparison's
measure. This searches the weights of a trained linear actor on that measure:
Augmented Random Search (sb3-contrib's `ARS`: antithetic perturbations of the weights,
the best directions' return differences as the step), where a candidate's return is
Σ (success − fell) over `--episodes` episodes in every condition of `training.compare`
(nominal and the 14 Balance sweep points: friction, sensor noise, mass mismatch,
control rate, pushes). The candidates of an update run together in one batch per
condition, on the same episodes (common random numbers: their differences are the
weights'), seeded from 1,000,000 on, disjoint from the validation (10000…) and
comparison (1000…) seeds. The search changes only the weights of features that vanish
at a balanced rest and of the error integrals (`SEARCH_FEATURES`), relative to their
size. `--blend-analytic B` starts it from (1 − B) × the base law + B × a linear fit of
the analytic controller's torques (`fit_analytic`), which copes better with sensor
noise. The observation pipeline is the base run's (its wrappers and frozen
normalisation statistics, `compare.Trained.bind`), or that with a low-pass filter in
front (`--obs-filter`), the error integral's window changed (`--integral-window`) and
the torque scaled by a running mass-factor estimate (`--mass-adapt`), written into the
run's config; every `--checkpoint-every`
updates the current law is saved as a PPO checkpoint of the base's form,
`checkpoints/model_<env steps>_steps.zip`, for `training.select_checkpoint` to judge on
validation seeds; `curve.json` has, per update, the candidates' mean outcome and the
current and starting laws' on the same episodes.
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from hopper_env.sb3 import INTEGRAL_NAMES, observation_names
from training import checkpoints, compare

TRAINING_SEED = 1_000_000


# What the search may change: the weights of the features that vanish at a balanced rest
# (and the error integrals). Changing a weight of one that does not (y, q1, q2, contact,
# target, q1d) shifts the torque held at rest, and 0.3 N m there keeps a balance law
# outside the 0.01 tolerance (README, "Training"): perturbations of 0.003 on all the
# normalised weights took the mean outcome over the conditions from 0.55 to 0.18-0.33.
SEARCH_FEATURES = (
    *("xdot", "ydot", "q1dot", "q2dot", "X", "L", "q1_error", "q2_error", "Xdot"),
    *INTEGRAL_NAMES,
)
# A correction is relative to the law's weight on a feature, or to this where it is smaller.
RELATIVE_FLOOR = 0.01


class GroupedVecEnv(VecEnv):
    """What the searches' VecEnvs share: `venvs`, one batch per condition, each of
    `groups` × `episodes` envs (group-major), run as one VecEnv whose envs have no
    methods or attributes of their own."""

    venvs: list[Any]
    groups: int
    episodes: int
    episode_seed: int
    steps: int

    def seed_episodes(self) -> None:
        """Seeds the next reset of every condition: env `e` of each group of condition
        `k` gets ``episode_seed + 1000 k + e``, so that the groups run the same episodes."""
        for k, v in enumerate(self.venvs):
            seeds = [self.episode_seed + 1000 * k + e for e in range(self.episodes)]
            # HopperVecEnv reads (and checks) SB3's per-env seeds at its next reset.
            v.unwrapped._seeds = seeds * self.groups

    def step_batches(self, actions: np.ndarray) -> None:
        """Hands each condition's batch its rows of `actions` (N, 1)."""
        lo = 0
        for v in self.venvs:
            v.step_async(actions[lo : lo + v.num_envs])
            lo += v.num_envs

    def wait_batches(self, score: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """Every batch's step, joined: observations, rewards (`score(metrics)` on the step
        an episode ends, else 0), dones and infos."""
        obs, dones, infos = [], [], []
        for v in self.venvs:
            o, _, d, i = v.step_wait()
            obs.append(o)
            dones.append(d)
            infos += list(i)
        done = np.concatenate(dones)
        reward = np.zeros(self.num_envs, np.float32)
        for j in np.flatnonzero(done):
            reward[j] = score(infos[j]["episode_metrics"])
        self.steps += self.num_envs
        return np.concatenate(obs), reward, done, infos

    def group_of(self) -> np.ndarray:
        """The group of each env."""
        one = np.repeat(np.arange(self.groups), self.episodes)
        return np.concatenate([one] * len(self.venvs))

    def close(self) -> None:
        for v in self.venvs:
            v.close()

    def seed(self, seed: int | None = None) -> list[int | None]:
        return [None] * self.num_envs

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self, attr_name)] * self.num_envs

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *args: Any, indices: Any = None, **kwargs: Any) -> list[Any]:
        raise NotImplementedError(f"{type(self).__name__} has no per-env methods")

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False] * self.num_envs


class ConditionsVecEnv(GroupedVecEnv):
    """A linear law's correction as a VecEnv, over several batches of a task, one per
    condition.

    The action is a correction Δa added to the base law ``a0 = W0 o + b0`` (`o` the
    normalised observation of the base run's pipeline): the torque is
    ``clip(a0 + Δa, −1, 1)``. The observation is `features` in units of the
    normalisation's deviations but not centred (``raw / std``), each times the size of
    the base's weight on it: a linear correction ``θ · obs`` vanishes where the features
    do, is a relative change θ of the base's gains, and folds into its weights
    (`merged`). The reward is the episode's outcome, success − fell (+1, 0 or −1), on the
    step it ends. Each condition's batch holds `groups` × `episodes` envs, and `reset`
    seeds env `e` of every group with the same `episode_seed + 1000 k + e` (condition
    `k`): the groups run the same episodes."""

    def __init__(
        self, venvs: list[Any], groups: int, base: tuple[np.ndarray, float], features: tuple[str, ...]
    ) -> None:
        self.venvs = venvs
        self.groups = groups
        self.episodes = venvs[0].num_envs // groups
        if any(v.num_envs != groups * self.episodes for v in venvs) or not 0 < self.episodes < 1000:
            raise ValueError("every condition needs groups × episodes envs, 1-999 episodes")
        self.bounds = np.cumsum([0, *(v.num_envs for v in venvs)])
        self.episode_seed = TRAINING_SEED
        self.steps = 0
        self.w0, self.b0 = base
        names = observation_names(venvs[0])
        # The features the base's observation has (an `observe` list may leave some out).
        self.features = [f for f in features if f in names]
        self.columns = np.array([names.index(f) for f in self.features], dtype=int)
        rms = venvs[0].obs_rms
        std = np.sqrt(rms.var + venvs[0].epsilon)
        self.offset = (rms.mean / std)[self.columns]
        # A correction θ is relative to the base law's weight (at least RELATIVE_FLOOR):
        # the base's gains span two orders of magnitude.
        self.relative = np.maximum(np.abs(self.w0[self.columns]), RELATIVE_FLOOR)
        space = spaces.Box(-np.inf, np.inf, (len(self.features),), np.float32)
        self.render_mode = None
        super().__init__(int(self.bounds[-1]), space, venvs[0].action_space)

    def merged(self, theta: np.ndarray) -> tuple[np.ndarray, float]:
        """The base law's weights and bias with the correction ``θ · obs`` folded in."""
        change = theta * self.relative
        w = self.w0.copy()
        w[self.columns] += change
        return w, float(self.b0 + change @ self.offset)

    def _features(self, norm: np.ndarray) -> np.ndarray:
        return ((norm[:, self.columns] + self.offset) * self.relative).astype(np.float32)

    def reset(self) -> np.ndarray:
        self.seed_episodes()
        self.norm = np.concatenate([v.reset() for v in self.venvs])
        return self._features(self.norm)

    def step_async(self, actions: np.ndarray) -> None:
        a = np.clip(self.norm @ self.w0 + self.b0 + np.asarray(actions).reshape(-1), -1.0, 1.0)
        self.step_batches(a.astype(np.float32)[:, None])

    def step_wait(self):  # type: ignore[no-untyped-def]
        self.norm, reward, done, infos = self.wait_batches(lambda m: float(m["success"]) - float(m["fell"]))
        return self._features(self.norm), reward, done, infos


def conditions_env(
    base: compare.Trained,
    groups: int,
    episodes: int,
    features: tuple[str, ...] = SEARCH_FEATURES,
    law: tuple[np.ndarray, float] | None = None,
) -> ConditionsVecEnv:
    """`groups` × `episodes` envs per condition of `training.compare`, each behind the
    base run's observation pipeline (its wrappers and frozen normalisation), around
    `law` (default: the base run's linear law)."""
    from hopper_env.sb3 import HopperVecEnv

    venvs = []
    for cond in compare.task_conditions(base.task, quick=False):
        venvs.append(base.bind(HopperVecEnv(base.env_id, groups * episodes, **cond.options)))
    return ConditionsVecEnv(venvs, groups, linear_law(base) if law is None else law, features)


def linear_law(policy: compare.Trained) -> tuple[np.ndarray, float]:
    """A linear actor's weights and bias (on the normalised observation)."""
    net = policy.model.policy.action_net
    return net.weight.detach().numpy()[0].astype(np.float64), float(net.bias.detach().numpy()[0])


# The analytic controller's torque as a linear law (`fit_analytic`): on every v1 column
# but q1 and q2, which are the errors plus the targets (an exactly collinear design).
FIT_EXCLUDED = ("q1", "q2", *INTEGRAL_NAMES)
# Where the fit's states come from: the analytic controller's own Balance episodes,
# nominal, under friction and mass ranges, and under pushes (seeds 777…: disjoint from
# validation and comparison seeds).
FIT_CONDITIONS = ({}, {"mu": [0.2, 0.8], "mass_factor": [0.8, 1.2]}, {"push_rate": 0.5})
FIT_SEED = 777


def fit_analytic(base: compare.Trained, episodes: int = 64) -> tuple[np.ndarray, float]:
    """Least squares of the analytic controller's actions on the base run's normalised
    observations along its own Balance episodes (`FIT_CONDITIONS`): a linear law
    ``(W, b)`` in the base's coordinates (0 on `FIT_EXCLUDED`). Eq (13) is linear in the
    v1 observation (`training.probe_balance`); this fit is right to about 1.9 N m rms."""
    from hopper_env import AnalyticPolicy
    from hopper_env.sb3 import HopperVecEnv

    rows, labels = [], []
    for opts in FIT_CONDITIONS:
        raw = HopperVecEnv(base.env_id, episodes, **opts)
        venv = base.bind(raw)
        venv.seed(FIT_SEED)
        controller = AnalyticPolicy(raw)
        obs = venv.reset()
        start = np.ones(episodes, bool)
        d = raw.observation_space.shape[0]
        for _ in range(raw.config["max_episode_steps"]):
            # The controller reads the raw observation, the law the normalised one.
            action, _ = controller.predict(venv.get_original_obs()[:, :d], episode_start=start)
            rows.append(obs)
            labels.append(action[:, 0])
            obs, _, done, _ = venv.step(np.asarray(action, np.float32))
            start = done
    names = observation_names(base.norm_env)
    cols = [j for j, n in enumerate(names) if n not in FIT_EXCLUDED]
    x = np.concatenate(rows)[:, cols].astype(np.float64)
    sol, *_ = np.linalg.lstsq(np.c_[x, np.ones(len(x))], np.concatenate(labels), rcond=None)
    w = np.zeros(len(names))
    w[cols] = sol[:-1]
    return w, float(sol[-1])


def outcomes(env: ConditionsVecEnv, thetas: np.ndarray) -> np.ndarray:
    """Runs every env's first episode, env `j` corrected by ``θ · obs`` with θ of its
    group (``thetas[group]``); returns each env's outcome (success − fell)."""
    theta = thetas[env.group_of()]
    obs = env.reset()
    outcome = np.full(env.num_envs, np.nan)
    while np.isnan(outcome).any():
        obs, reward, done, _ = env.step(np.einsum("nd,nd->n", theta, obs)[:, None])
        first = done & np.isnan(outcome)
        outcome[first] = reward[first]
    return outcome


def condition_outcomes(policy: compare.Trained, episodes: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The recovered and fall rates of `policy`'s own law (no correction) in each
    condition, `episodes` episodes each seeded from `seed` as `ConditionsVecEnv` seeds
    them: the search's own measure, for probes of a law or its pipeline."""
    env = conditions_env(policy, 1, episodes)
    env.episode_seed = seed
    out = outcomes(env, np.zeros((1, len(env.features)))).reshape(-1, episodes)
    return (out == 1).mean(1), (out == -1).mean(1)


def batched_ars(
    env: GroupedVecEnv, curve: list[dict[str, float]], t0: float, args: argparse.Namespace
) -> Any:
    """sb3-contrib's ARS whose candidates are evaluated all at once, one group of
    `env` each, on the same episodes (common random numbers), instead of one after
    another on different ones. Its policy is a linear correction ``θ · obs`` (no bias)
    that starts at zero: the search starts from the law it corrects; `args` holds the
    search settings (n_delta, n_top, learning_rate, delta_std, seed)."""
    import torch
    from sb3_contrib import ARS

    class BatchedARS(ARS):
        def evaluate_candidates(self, candidate_weights, callback, async_eval):  # type: ignore[no-untyped-def]
            # Fresh episodes for each update (and each search seed), the same for all its
            # candidates.
            env.episode_seed = TRAINING_SEED + 100_000 * (len(curve) + 1) + 10_000_000 * (self.seed or 0)
            steps = env.steps
            # Two more groups on the same episodes: the current law and the base (θ = 0),
            # for the learning curve.
            thetas = torch.cat([candidate_weights, self.weights[None], torch.zeros_like(self.weights)[None]])
            out = outcomes(env, thetas.cpu().numpy().astype(np.float64))
            per = out.reshape(-1, env.groups, env.episodes).mean(axis=(0, 2))
            self.num_timesteps += env.steps - steps
            curve.append(
                {
                    "update": len(curve),
                    "env_steps": env.steps,
                    "candidates_mean": float(per[:-2].mean()),
                    "current": float(per[-2]),
                    "base": float(per[-1]),
                    "wall_s": time.perf_counter() - t0,
                }
            )
            return torch.as_tensor(per[:-2] * env.episodes * len(env.venvs), dtype=torch.float32)

    return BatchedARS(
        env=env,
        policy="LinearPolicy",
        zero_policy=True,
        policy_kwargs={"with_bias": False, "squash_output": False},
        device="cpu",
        n_delta=args.n_delta,
        n_top=args.n_top,
        learning_rate=args.learning_rate,
        delta_std=args.delta_std,
        seed=args.seed,
    )


def export(law: tuple[np.ndarray, float], base_path: Path, out: Path) -> None:
    """Saves the base PPO model with its actor's weights and bias set to `law` at `out`."""
    import torch
    from stable_baselines3 import PPO

    ppo = PPO.load(base_path, device="cpu")
    w, b = law
    with torch.no_grad():
        ppo.policy.action_net.weight.copy_(torch.as_tensor(w[None], dtype=torch.float32))
        ppo.policy.action_net.bias.fill_(b)
    ppo.save(out)


def main(argv: list[str] | None = None) -> Path:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("base", type=Path, help="a run (or shipped model folder) whose best/ has a linear actor")
    ap.add_argument("--run-name", required=True)
    ap.add_argument("--run-dir", type=Path, default=Path("runs"))
    ap.add_argument("--updates", type=int, default=60)
    ap.add_argument("--episodes", type=int, default=8, help="episodes per condition per candidate")
    ap.add_argument("--n-delta", type=int, default=8)
    ap.add_argument("--n-top", type=int, default=4)
    ap.add_argument("--delta-std", type=float, default=0.03, help="relative change of the base's gains")
    ap.add_argument("--learning-rate", type=float, default=0.01)
    ap.add_argument("--checkpoint-every", type=int, default=5)
    ap.add_argument(
        "--blend-analytic",
        type=float,
        default=0.0,
        help="start from (1 - B) x the base law + B x a linear fit of the analytic controller "
        "(the integral weights stay the base's)",
    )
    ap.add_argument("--fit-episodes", type=int, default=64, help="analytic episodes per fit condition")
    ap.add_argument(
        "--obs-filter",
        type=float,
        default=None,
        help="search the law behind a low-pass filter of this time constant [s] on the measured "
        "observation (hopper_env.sb3.ObservationFilterVecEnv; default: the base's pipeline)",
    )
    ap.add_argument(
        "--integral-window",
        type=float,
        default=None,
        help="integrate the errors only below this balance error (ErrorIntegralVecEnv's window; "
        "default: the base's)",
    )
    ap.add_argument(
        "--mass-adapt",
        action="store_true",
        help="search the law with its torque scaled by a running mass-factor estimate "
        "(hopper_env.sb3.MassAdaptVecEnv; default: the base's pipeline)",
    )
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args(argv)

    import torch

    torch.set_num_threads(args.threads)
    base_model = args.base / "best" / "model.zip"
    base = compare.Trained(base_model)
    if base.residual > 0 or base.algo != "ppo":
        raise SystemExit("robust_search fine-tunes a PPO policy acting alone")
    if base.model.policy.mlp_extractor.policy_net:
        raise SystemExit("robust_search searches a linear actor (policy net_arch pi=[])")
    if not base.norm.exists():
        raise SystemExit("robust_search needs the base run's normalisation statistics (vecnormalize.pkl)")
    # A changed pipeline (filter, integration window) keeps the base's frozen statistics,
    # so the base's weights mean the same gains on the (now filtered or windowed) features.
    if args.obs_filter is not None:
        if not (np.isfinite(args.obs_filter) and args.obs_filter > 0):
            raise SystemExit(f"--obs-filter must be a positive time constant, got {args.obs_filter}")
        base.obs_filter = {"time_constant": args.obs_filter}
    if args.integral_window is not None:
        if not base.error_integral:
            raise SystemExit("--integral-window needs a base with error integrals (error_integral)")
        if not args.integral_window > 0:
            raise SystemExit(f"--integral-window must be positive, got {args.integral_window}")
        base.error_integral = {**base.error_integral, "window": args.integral_window}
    if args.mass_adapt:
        base.mass_adapt = {}
    run = args.run_dir / args.run_name
    (run / checkpoints.FOLDER).mkdir(parents=True, exist_ok=True)
    (run / "best").mkdir(exist_ok=True)
    cfg = yaml.safe_load((args.base / "config.yaml").read_text())
    # The run's config is its base's (compare.Trained rebuilds the same wrappers from it)
    # plus this search's settings.
    cfg["robust_search"] = {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()}
    # ... with the pipeline the search ran behind (compare.Trained reads these).
    pipeline = {
        "obs_filter": base.obs_filter,
        "error_integral": base.error_integral,
        "mass_adapt": base.mass_adapt,
    }
    for key, value in pipeline.items():
        if value is not None:
            cfg["hyperparams"][key] = value
    (run / "config.yaml").write_text(yaml.safe_dump(cfg))
    stats = base.norm
    start = linear_law(base)
    if args.blend_analytic:
        fit = fit_analytic(base, args.fit_episodes)
        keep = np.isin(observation_names(base.norm_env), INTEGRAL_NAMES)
        blend = args.blend_analytic
        w = np.where(keep, start[0], (1 - blend) * start[0] + blend * fit[0])
        start = (w, (1 - blend) * start[1] + blend * fit[1])
    env = conditions_env(base, 2 * args.n_delta + 2, args.episodes, law=start)
    curve: list[dict[str, float]] = []
    t0 = time.perf_counter()
    # The search starts from the base law: a zero correction, no bias (see SEARCH_FEATURES).
    model = batched_ars(env, curve, t0, args)

    def save(tag: int) -> None:
        out = checkpoints.model_path(run, tag)
        export(env.merged(model.weights.numpy().astype(np.float64)), base_model, out)
        shutil.copy2(stats, checkpoints.stats_path(out))

    # best/ starts as the search's starting law: select_checkpoint keeps it unless a
    # search step beats it.
    export(start, base_model, run / "best" / "model.zip")
    shutil.copy2(stats, run / "best" / "vecnormalize.pkl")
    for update in range(1, args.updates + 1):
        # One ARS update per call: learn() runs updates until it has counted 1 more step.
        model.learn(1, reset_num_timesteps=False)
        print(f"update {update}: {curve[-1]}", flush=True)
        if update % args.checkpoint_every == 0 or update == args.updates:
            # Named by the env steps the search has taken (select_checkpoint's convention).
            save(env.steps)
    timing = {"wall_time_s": time.perf_counter() - t0, "updates": len(curve)}
    (run / "timing.json").write_text(json.dumps(timing))
    (run / "curve.json").write_text(json.dumps(curve, indent=1))
    return run


if __name__ == "__main__":
    main()
