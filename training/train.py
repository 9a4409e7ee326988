"""Train an SB3 agent (PPO or SAC) on a hopper_env task, on the Rust batch.

    python -m training.train --algo ppo --env hopper_env/Balance-v0 --total-timesteps 3000000
    python -m training.train --algo ppo --env hopper_env/Hop-v0 --residual 0.5

(from the repository root: `training` is a package, so its modules import each other
under one name).

Reads top to bottom: arguments, resolved config (YAML keyed by env id, merged with
`default`, then command-line overrides), the vectorised env (hopper_env's SB3
VecEnv over the Rust batch, optionally residual on the analytic controller and
normalised), callbacks (periodic evaluation, checkpoints, wall-time split between
the environment and the learner), then `learn`. Each run folder holds
`config.yaml` (everything needed to reproduce it), TensorBoard logs, evaluations,
checkpoints, `final_model.zip` and `timing.json`.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import yaml

from training import checkpoints

# The hyperparameters that set the agent's wrappers, in `hopper_env.sb3.agent_pipeline`'s
# order: `obs_filter: {time_constant: T}` (measurements low-pass filtered),
# `error_integral: {bound: B, window: W}` (the balance errors' integrals observed),
# `observe: [names]` (only these columns), `mass_adapt: {prior: P}` (the torque scaled by
# a mass estimate). compare.py rebuilds the same pipeline from the run's config.
PIPELINE = ("obs_filter", "error_integral", "observe", "mass_adapt")


@dataclass
class Args:
    """Command-line arguments; every field is saved in the run's config.yaml."""

    algo: str = "ppo"
    """ppo or sac"""
    env: str = "hopper_env/Balance-v0"
    """environment id (hopper_env/Balance-v0, -v1 or hopper_env/Hop-v0, -v1)"""
    total_timesteps: int | None = None
    """override the YAML budget (env steps summed over the envs)"""
    seed: int = 0
    """seeds the envs, the network initialisation and SB3"""
    residual: float = 0.0
    """> 0: residual policy on top of the analytic controller, with this action scale"""
    residual_base: str = "paper"
    """the controller a residual corrects: `paper` (AnalyticPolicy) or `robust`
    (AnalyticPolicy(robust=True))"""
    residual_gate: float = 0.0
    """> 0: the residual is scaled by min(1, (balance error / this)²) (hopper_env.sb3.residual_gate),
    so that it vanishes where the robot is balanced"""
    residual_hold: int = 1
    """> 1: the residual agent acts every this many control periods, holding its action
    (one agent step = this many env steps; the budget counts agent steps)"""
    residual_phase: bool = False
    """the residual observes the controller's phase (hopper_env.sb3.phase_features: weights
    of its own in the launch, the flight and the landing, none while balancing)"""
    resume: str | None = None
    """continue training the final model of this run folder (its algorithm, env,
    residual scale, hyperparameters and VecNormalize statistics), or its `best/`
    checkpoint when it has no final model (a shipped run in training/models/) or when
    given RUN/best; the budget is then the number of extra steps"""
    dagger: int = 0
    """> 0 (PPO only): warm-start the policy by this many DAgger iterations from the
    analytic controller (training.imitate) before PPO"""
    n_envs: int | None = None
    """override the YAML number of envs"""
    critic_warmup: int = 0
    """> 0 (PPO): the first this many PPO updates train the critic only (actor and its
    log-std frozen), so that a good starting policy (a residual at zero, a warm start)
    is not moved by the advantages of an untrained critic"""
    eval_freq: int = 50_000
    """evaluate every this many env steps (summed over envs)"""
    eval_episodes: int = 20
    checkpoint_freq: int = 500_000
    run_dir: str = "runs"
    """runs are written to RUN_DIR/<env>_<algo>[_residual]_<seed>"""
    run_name: str | None = None
    threads: int = 2
    """torch CPU threads (the machine has 2 cores)"""
    progress_bar: bool = True
    hyperparams: dict[str, Any] = field(default_factory=dict)
    """extra YAML overrides, e.g. --hp learning_rate=1e-4"""


def parse_args(argv: list[str] | None = None) -> Args:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    d = Args()
    ap.add_argument("--algo", default=d.algo, choices=["ppo", "sac"])
    ap.add_argument("--env", default=d.env)
    ap.add_argument("--total-timesteps", type=int, default=None)
    ap.add_argument("--seed", type=int, default=d.seed)
    ap.add_argument("--residual", type=float, default=d.residual)
    ap.add_argument("--residual-base", default=d.residual_base, choices=["paper", "robust"])
    ap.add_argument("--residual-gate", type=float, default=d.residual_gate)
    ap.add_argument("--residual-hold", type=int, default=d.residual_hold)
    ap.add_argument("--residual-phase", action="store_true")
    ap.add_argument(
        "--resume",
        default=None,
        metavar="RUN",
        help="a run folder, its best/, or one of its checkpoints/model_N_steps.zip",
    )
    ap.add_argument("--dagger", type=int, default=d.dagger)
    ap.add_argument("--n-envs", type=int, default=None)
    ap.add_argument("--critic-warmup", type=int, default=d.critic_warmup)
    ap.add_argument("--eval-freq", type=int, default=d.eval_freq)
    ap.add_argument("--eval-episodes", type=int, default=d.eval_episodes)
    ap.add_argument("--checkpoint-freq", type=int, default=d.checkpoint_freq)
    ap.add_argument("--run-dir", default=d.run_dir)
    ap.add_argument("--run-name", default=None)
    ap.add_argument("--threads", type=int, default=d.threads)
    ap.add_argument("--no-progress-bar", action="store_true")
    ap.add_argument(
        "--hp", action="append", default=[], metavar="KEY=VALUE", help="hyperparameter override (YAML value)"
    )
    a = ap.parse_args(argv)
    hp = {}
    for item in a.hp:
        key, _, value = item.partition("=")
        parsed = yaml.safe_load(value)
        if isinstance(parsed, str):  # YAML 1.1 reads "1e-3" as a string
            try:
                parsed = float(parsed)
            except ValueError:
                pass
        hp[key] = parsed
    return Args(
        a.algo,
        a.env,
        a.total_timesteps,
        a.seed,
        a.residual,
        a.residual_base,
        a.residual_gate,
        a.residual_hold,
        a.residual_phase,
        a.resume,
        a.dagger,
        a.n_envs,
        a.critic_warmup,
        a.eval_freq,
        a.eval_episodes,
        a.checkpoint_freq,
        a.run_dir,
        a.run_name,
        a.threads,
        not a.no_progress_bar,
        hp,
    )


def resolve_config(args: Args) -> dict[str, Any]:
    """YAML defaults for the env id, then command-line overrides. A resumed run takes
    its algorithm, env, residual scale and hyperparameters from the run it continues
    (sets them on `args`), so that it trains the same task with the same settings."""
    if args.resume:
        prev = yaml.safe_load((run_folder(Path(args.resume)) / "config.yaml").read_text())
        args.algo, args.env, args.residual = (
            prev["args"]["algo"],
            prev["args"]["env"],
            prev["args"]["residual"],
        )
        args.residual_base = prev["args"].get("residual_base", "paper")
        args.residual_gate = prev["args"].get("residual_gate", 0.0)
        args.residual_hold = prev["args"].get("residual_hold", 1)
        args.residual_phase = prev["args"].get("residual_phase", False)
        cfg = {**prev["hyperparams"], **args.hyperparams}
    else:
        table = yaml.safe_load((Path(__file__).parent / "hyperparams" / f"{args.algo}.yml").read_text())
        if args.env not in table:
            raise SystemExit(f"no hyperparameters for {args.env} in {args.algo}.yml")
        cfg = {**table["default"], **table[args.env], **args.hyperparams}
    if args.total_timesteps is not None:
        cfg["total_timesteps"] = args.total_timesteps
    if args.n_envs is not None:
        cfg["n_envs"] = args.n_envs
    return cfg


def run_folder(path: Path) -> Path:
    """The run folder of `path`: `path` itself, or the run a `best/` checkpoint folder
    or a periodic checkpoint (`checkpoints/model_N_steps.zip`) belongs to."""
    if checkpoints.steps(path) is not None and path.parent.name == checkpoints.FOLDER:
        return path.parent.parent
    if not (path / "config.yaml").exists() and path.name == "best" and (path.parent / "config.yaml").exists():
        return path.parent
    return path


def resume_files(run: Path) -> tuple[Path, Path]:
    """The model and VecNormalize statistics a resumed run continues: a periodic
    checkpoint when given one (RUN/checkpoints/model_N_steps.zip: a run stopped before
    its end), a `best/` folder's checkpoint when given one (RUN/best), else the run's
    final model, else its kept `best/` checkpoint (all a shipped run has)."""
    if checkpoints.steps(run) is not None and run.is_file():
        return run, checkpoints.stats_path(run)
    if run_folder(run) != run and (run / "model.zip").exists():
        return run / "model.zip", run / "vecnormalize.pkl"
    if (run / "final_model.zip").exists():
        return run / "final_model.zip", run / "vecnormalize.pkl"
    if (run / "best" / "model.zip").exists():
        return run / "best" / "model.zip", run / "best" / "vecnormalize.pkl"
    raise SystemExit(f"--resume {run}: neither final_model.zip nor best/model.zip")


def make_success_eval(base: type, eval_env: Any, seed: int, best_dir: Path, **kwargs: Any) -> Any:
    """SB3's EvalCallback, re-seeded so that every evaluation runs the same episodes,
    keeping the checkpoint with the highest success rate (ties: higher mean reward)
    in `best_dir/model.zip` with its `vecnormalize.pkl` and `best.json`."""
    import numpy as np
    from stable_baselines3.common.vec_env import VecNormalize

    class _SuccessEval(base):  # type: ignore[misc, valid-type]
        def __init__(self) -> None:
            super().__init__(eval_env, best_model_save_path=None, **kwargs)
            self.best = (-1.0, -float("inf"))

        def _on_training_start(self) -> None:
            super()._on_training_start()
            self._on_step()  # n_calls == 0: evaluate the initial (e.g. warm-started) policy

        def _on_step(self) -> bool:
            due = self.eval_freq > 0 and self.n_calls % self.eval_freq == 0
            if due:
                self.eval_env.seed(seed)
            keep_going = super()._on_step()
            if due:
                success = float(np.mean(self._is_success_buffer)) if self._is_success_buffer else 0.0
                key = (success, float(self.last_mean_reward))
                if key > self.best:
                    self.best = key
                    best_dir.mkdir(parents=True, exist_ok=True)
                    self.model.save(best_dir / "model.zip")
                    norm = self.model.get_vec_normalize_env()
                    if isinstance(norm, VecNormalize):
                        norm.save(str(best_dir / "vecnormalize.pkl"))
                    info = {"timesteps": self.num_timesteps, "success": success, "mean_reward": key[1]}
                    (best_dir / "best.json").write_text(json.dumps(info, indent=2))
            return keep_going

    return _SuccessEval()


def make_critic_warmup(base: type, updates: int) -> Any:
    """A callback that freezes the actor (its network, action head and log-std) for the
    first `updates` PPO updates: Adam skips parameters without gradients, so only the
    critic learns until then."""

    class _CriticWarmup(base):  # type: ignore[misc, valid-type]
        def _actor_params(self) -> list:
            p = self.model.policy
            params = [*p.mlp_extractor.policy_net.parameters(), *p.action_net.parameters(), p.log_std]
            if not p.share_features_extractor:
                params += list(p.pi_features_extractor.parameters())
            return params

        def _set(self, trainable: bool) -> None:
            for q in self._actor_params():
                q.requires_grad_(trainable)
                q.grad = None

        def _on_training_start(self) -> None:
            self.rollouts = 0
            self._set(False)

        def _on_rollout_end(self) -> None:  # before the update that follows this rollout
            self.rollouts += 1
            if self.rollouts == updates + 1:
                self._set(True)

        def _on_step(self) -> bool:
            return True

    return _CriticWarmup()


class TimingCallback:
    """Splits the learner's wall time into environment stepping and everything else."""

    def __init__(self, venv: Any) -> None:
        self.env_time = 0.0
        self.steps = 0
        inner = venv
        while hasattr(inner, "venv"):
            inner = inner.venv
        original = inner.step_wait
        n = inner.num_envs

        def timed_step_wait():
            t = time.perf_counter()
            out = original()
            self.env_time += time.perf_counter() - t
            self.steps += n
            return out

        inner.step_wait = timed_step_wait


def main(argv: list[str] | None = None) -> Path:
    args = parse_args(argv)
    cfg = resolve_config(args)
    if args.residual <= 0 and (
        args.residual_base != "paper" or args.residual_gate or args.residual_hold != 1 or args.residual_phase
    ):
        raise SystemExit(
            "--residual-base, --residual-gate, --residual-hold and --residual-phase shape a residual: "
            "add --residual SCALE"
        )
    if args.residual_phase and cfg.get("normalize"):
        # compare.py rebuilds a residual's observation from the raw one; normalisation
        # statistics of the phase features would have no env to load into.
        raise SystemExit("--residual-phase trains without observation normalisation: set normalize: false")
    for key in ("obs_filter", "observe"):
        if args.residual > 0 and cfg.get(key):
            raise SystemExit(f"{key} is for a policy acting alone: it cannot be combined with --residual")
    if args.residual > 0 and cfg.get("error_integral"):
        # compare.py's residual reads the raw observation, and a held residual's integral
        # would step per hold: the two are not combined.
        raise SystemExit("error_integral is for a policy acting alone: it cannot be combined with --residual")
    if args.residual > 0 and cfg.get("mass_adapt") is not None:
        # The estimate needs the torque held over each of its periods; a residual's base
        # action changes inside a hold, and the robust base scales its own torque already.
        raise SystemExit("mass_adapt is for a policy acting alone: it cannot be combined with --residual")
    if cfg.get("freeze_normalization") and not args.resume:
        raise SystemExit("freeze_normalization keeps a resumed run's statistics: use it with --resume")

    import torch
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    import hopper_env  # noqa: F401
    from hopper_env.sb3 import HopperVecEnv, ResidualVecEnv, agent_pipeline

    torch.set_num_threads(args.threads)
    name = args.run_name or (
        f"{run_folder(Path(args.resume)).name}_resumed"
        if args.resume
        else f"{args.env.split('/')[-1]}_{args.algo}{'_residual' if args.residual else ''}"
        f"{'_dagger' if args.dagger else ''}_{args.seed}"
    )
    run = Path(args.run_dir) / name
    run.mkdir(parents=True, exist_ok=True)
    (run / "config.yaml").write_text(yaml.safe_dump({"args": asdict(args), "hyperparams": cfg}))

    imitation = cfg.get("imitation")
    if imitation and (args.residual > 0 or args.dagger > 0):
        raise SystemExit("imitation learns from reference hops by RL alone: not with --residual or --dagger")
    motions = None
    if imitation:
        from .reference import record

        # The analytic controller's hops, recorded in the training env's configuration.
        t = time.perf_counter()
        motions = record(args.env, cfg.get("env_kwargs", {}), imitation["targets"], imitation["every"])
        print(f"reference hops recorded in {time.perf_counter() - t:.0f} s")

    def make_env(n: int, seed: int, kwargs: dict[str, Any], train: bool = False):
        venv = HopperVecEnv(args.env, n, **kwargs)
        venv.seed(seed)
        if train and motions is not None:
            # `imitation: {targets, every, weight, start_prob, terminate}`: reference-state
            # initialisation, an imitation reward and early termination (training.reference);
            # validation runs the plain env.
            from .reference import ImitationVecEnv

            opts = {k: v for k, v in imitation.items() if k not in ("targets", "every")}
            venv = ImitationVecEnv(venv, motions, seed=seed, **opts)
        elif motions is not None:
            from .reference import SameDepth

            venv = SameDepth(venv)
        if args.residual > 0:
            robust = args.residual_base == "robust"
            venv = ResidualVecEnv(
                venv,
                scale=args.residual,
                robust=robust,
                gate=args.residual_gate,
                hold=args.residual_hold,
                phase=args.residual_phase,
            )
        venv = agent_pipeline(venv, **{k: cfg.get(k) for k in PIPELINE})
        return VecMonitor(venv)

    # What a resumed run continues: its model and normalisation statistics.
    resumed = resume_files(Path(args.resume)) if args.resume else (None, None)
    train_kwargs = cfg.get("env_kwargs", {})
    # Validation (which checkpoint is kept) runs the task as evaluated: `eval_env_kwargs`
    # when a run trains under other options (Balance-v1 trains at 100 Hz, is evaluated at 250 Hz).
    eval_kwargs = cfg.get("eval_env_kwargs", train_kwargs)
    venv = make_env(int(cfg["n_envs"]), args.seed, train_kwargs, train=True)
    eval_env = make_env(min(args.eval_episodes, 64), args.seed + 10_000, eval_kwargs)
    if cfg.get("normalize"):
        if args.resume:
            venv = VecNormalize.load(str(resumed[1]), venv)
            # `freeze_normalization: true`: the continued policy's weights act on the
            # statistics it was trained with; updated under new perturbations (pushes,
            # noise: larger variances) they would soften a linear law's effective gains.
            venv.training = not cfg.get("freeze_normalization", False)
        else:
            venv = VecNormalize(venv, gamma=cfg.get("gamma", 0.99))
        # EvalCallback copies the training statistics into it before each evaluation
        # (SB3's sync_envs_normalization).
        eval_env = VecNormalize(eval_env, training=False, norm_reward=False)
    timing = TimingCallback(venv)

    algo_kwargs = {
        k: v
        for k, v in cfg.items()
        if k
        not in (
            "n_envs",
            "policy",
            "total_timesteps",
            "normalize",
            "env_kwargs",
            "eval_env_kwargs",
            "dagger",
            *PIPELINE,
            "freeze_normalization",
            "imitation",
        )
    }
    if isinstance(algo_kwargs.get("policy_kwargs"), str):
        # e.g. "dict(net_arch=[256, 256], activation_fn=nn.SiLU)"
        from .networks import ContactGatedExtractor

        names = {"dict": dict, "nn": torch.nn, "ContactGatedExtractor": ContactGatedExtractor}
        algo_kwargs["policy_kwargs"] = eval(algo_kwargs["policy_kwargs"], names)
    Algo = {"ppo": PPO, "sac": SAC}[args.algo]
    if args.resume:
        if args.dagger:
            raise SystemExit("--resume continues a trained model: it cannot be combined with --dagger")
        # The saved model keeps its own hyperparameters unless they are passed again:
        # the resolved ones (the run's, with this command's overrides) are what
        # config.yaml records. The network cannot change (policy_kwargs).
        hp = {k: v for k, v in algo_kwargs.items() if k != "policy_kwargs"}
        model = Algo.load(resumed[0], env=venv, device="cpu", tensorboard_log=str(run / "tb"), **hp)
        model.set_random_seed(args.seed)
    else:
        model = Algo(
            cfg["policy"],
            venv,
            seed=args.seed,
            device="cpu",
            verbose=0,
            tensorboard_log=str(run / "tb"),
            **algo_kwargs,
        )

    if args.residual > 0 and args.algo == "ppo":
        # Zero mean residual: the untrained agent is exactly the analytic controller
        # (SB3's small random output layer already perturbs a hop plan enough to fail it).
        with torch.no_grad():
            model.policy.action_net.weight.zero_()
            model.policy.action_net.bias.zero_()

    dagger_time = 0.0
    if args.dagger > 0:
        if args.algo != "ppo" or args.residual > 0:
            raise SystemExit("--dagger warm-starts PPO's Gaussian policy (not a residual): use --algo ppo")
        from .imitate import dagger

        t = time.perf_counter()
        stats = dagger(model, venv, iterations=args.dagger, seed=args.seed, **cfg.get("dagger", {}))
        dagger_time = time.perf_counter() - t
        (run / "dagger.json").write_text(json.dumps([asdict(s) for s in stats], indent=2))
        timing.env_time, timing.steps = 0.0, 0

    n = int(cfg["n_envs"])
    callbacks = [
        make_success_eval(
            EvalCallback,
            eval_env,
            args.seed + 10_000,
            run / "best",
            n_eval_episodes=args.eval_episodes,
            eval_freq=max(args.eval_freq // n, 1),
            log_path=str(run / "eval"),
            deterministic=True,
            verbose=0,
        ),
        CheckpointCallback(
            save_freq=max(args.checkpoint_freq // n, 1),
            save_path=str(run / checkpoints.FOLDER),
            name_prefix=checkpoints.PREFIX,
            save_vecnormalize=True,
        ),
    ]
    if args.critic_warmup > 0:
        if args.algo != "ppo":
            raise SystemExit("--critic-warmup freezes PPO's actor: use --algo ppo")
        callbacks.append(make_critic_warmup(BaseCallback, args.critic_warmup))
    start = time.perf_counter()
    model.learn(
        total_timesteps=int(cfg["total_timesteps"]),
        callback=callbacks,
        progress_bar=args.progress_bar,
        reset_num_timesteps=not args.resume,
    )
    wall = time.perf_counter() - start
    model.save(run / "final_model.zip")
    if isinstance(venv, VecNormalize):
        venv.save(str(run / "vecnormalize.pkl"))
    stats = {
        "wall_time_s": wall,
        "env_steps": timing.steps,
        "env_steps_per_s": timing.steps / wall,
        "env_time_s": timing.env_time,
        "env_share": timing.env_time / wall,
        "dagger_time_s": dagger_time,
        "threads": args.threads,
        "cpu_count": os.cpu_count(),
    }
    (run / "timing.json").write_text(json.dumps(stats, indent=2))
    print(json.dumps(stats, indent=2))
    print(f"run written to {run}")
    return run


if __name__ == "__main__":
    if not __package__:  # run by path: `.imitate` would not import
        raise SystemExit("run it as a module, from the repository root: python -m training.train ...")
    main()
