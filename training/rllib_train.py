"""Train PPO with Ray RLlib on a hopper_env task: remote env runners, each stepping one
native vector env (the Rust batch) of `--envs-per-runner` hoppers.

    python -m training.rllib_train --env hopper_env/Balance-v0 --env-runners 2 --iterations 20
    python -m training.rllib_train --address auto ...          # an existing Ray cluster
    make train-rllib ARGS="--env-runners 2 --iterations 20"   # in .venv-rllib (RLlib pins Gymnasium)

How the env reaches the workers: RLlib's env runners call `gym.make_vec(id,
vectorization_mode="vector_entry_point")`, and the module-prefixed id
`hopper_env:hopper_env/Balance-v0` makes each worker import hopper_env (which registers
the ids) before it looks the id up; the vector entry point is hopper_env's native vector
env, so a runner steps its whole batch in one call into Rust. `--env-option k=v` passes
task options (`mu=[0.2, 0.8]`) to every runner's env.

Writes `<run-dir>/<name>/`: `config.json` (arguments and RLlib config), `progress.jsonl`
(one line per iteration: return, episode length, env steps, throughput) and, at the end,
an RLlib checkpoint in `checkpoint/`. The throughput figures are env steps sampled per
second of wall time, over the iterations after the first (which includes start-up).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import yaml


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--env", default="hopper_env/Balance-v0", help="a hopper_env id (Balance-v0, -v1, Hop-v0, -v1)"
    )
    ap.add_argument("--env-runners", type=int, default=2, help="remote env runners (0: sample in the driver)")
    ap.add_argument(
        "--envs-per-runner", type=int, default=64, help="hoppers in each runner's native vector env"
    )
    ap.add_argument("--iterations", type=int, default=10, help="training iterations")
    ap.add_argument("--train-batch", type=int, default=8192, help="env steps per iteration")
    ap.add_argument("--minibatch", type=int, default=1024)
    ap.add_argument("--epochs", type=int, default=5)
    ap.add_argument("--lr", type=float, default=3e-4)
    ap.add_argument("--gamma", type=float, default=0.998)
    ap.add_argument("--hidden", type=int, nargs="+", default=[128, 128])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--env-option",
        action="append",
        default=[],
        metavar="K=V",
        help="task option for every env (YAML value), e.g. mu='[0.2, 0.8]'",
    )
    ap.add_argument("--address", default=None, help="Ray cluster address (default: start a local one)")
    ap.add_argument("--num-cpus", type=int, default=None, help="CPUs of the local cluster (default: all)")
    ap.add_argument("--run-dir", default="runs")
    ap.add_argument("--name", default=None, help="run folder name (default: <env>_rllib_ppo_<seed>)")
    ap.add_argument("--no-checkpoint", action="store_true", help="do not save a checkpoint at the end")
    return ap.parse_args(argv)


def env_options(pairs: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for kv in pairs:
        key, sep, value = kv.partition("=")
        if not sep:
            raise SystemExit(f"--env-option takes K=V, got {kv!r}")
        out[key.strip()] = yaml.safe_load(value)
    return out


def build_config(args: argparse.Namespace) -> Any:
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    if not args.env.startswith("hopper_env/"):
        raise SystemExit(f"--env must be a hopper_env id, got {args.env!r}")
    options = env_options(args.env_option)
    # Catch a bad option here, with hopper_env's own error, not in a remote worker.
    import gymnasium as gym

    import hopper_env  # noqa: F401  (registers the ids)

    gym.make_vec(args.env, num_envs=1, vectorization_mode="vector_entry_point", **options).close()
    return (
        PPOConfig()
        .environment(f"hopper_env:{args.env}", env_config=options)
        .env_runners(
            num_env_runners=args.env_runners,
            num_envs_per_env_runner=args.envs_per_runner,
            gym_env_vectorize_mode="vector_entry_point",
            # Each runner samples its share of the batch in one go.
            rollout_fragment_length=max(
                1, args.train_batch // (max(args.env_runners, 1) * args.envs_per_runner)
            ),
            num_cpus_per_env_runner=1,
        )
        .training(
            train_batch_size_per_learner=args.train_batch,
            minibatch_size=args.minibatch,
            num_epochs=args.epochs,
            lr=args.lr,
            gamma=args.gamma,
            lambda_=0.98,
        )
        .rl_module(model_config=DefaultModelConfig(fcnet_hiddens=args.hidden))
        .debugging(seed=args.seed)
    )


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args = parse_args(argv)
    import ray

    config = build_config(args)
    name = args.name or f"{args.env.split('/')[-1]}_rllib_ppo_{args.seed}"
    out = Path(args.run_dir) / name
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.json").write_text(
        json.dumps({"args": vars(args), "rllib": config.to_dict()}, indent=1, default=str) + "\n"
    )
    ray.init(address=args.address, num_cpus=args.num_cpus, include_dashboard=False, log_to_driver=False)
    try:
        algo = config.build_algo()
        rows = []
        with (out / "progress.jsonl").open("w") as log:
            for it in range(1, args.iterations + 1):
                t0 = time.perf_counter()
                result = algo.train()
                wall = time.perf_counter() - t0
                runners = result["env_runners"]
                row = {
                    "iteration": it,
                    "env_steps": int(runners["num_env_steps_sampled_lifetime"]),
                    "episode_return_mean": runners.get("episode_return_mean"),
                    "episode_len_mean": runners.get("episode_len_mean"),
                    "wall_s": wall,
                    # The driver's time waiting for the runners' samples (RLlib's timer,
                    # a running mean over iterations), and the whole iteration's.
                    "sample_s": result["timers"]["env_runner_sampling_timer"],
                    "env_steps_per_s": runners["num_env_steps_sampled"] / wall,
                }
                rows.append(row)
                log.write(json.dumps(row) + "\n")
                log.flush()
                ret = row["episode_return_mean"]
                print(
                    f"iteration {it}: {row['env_steps']} env steps, return "
                    f"{'—' if ret is None else f'{ret:.1f}'}, {row['env_steps_per_s']:,.0f} env steps/s "
                    f"(sampling {runners['num_env_steps_sampled'] / row['sample_s']:,.0f})",
                    flush=True,
                )
        if not args.no_checkpoint:
            algo.save_to_path(str((out / "checkpoint").resolve()))
        algo.stop()
    finally:
        ray.shutdown()
    # Throughput after the first iteration (its warm-up is not representative).
    steady = rows[1:] if len(rows) > 1 else rows
    first = rows[0]["env_steps"] if len(rows) > 1 else 0
    summary = {
        "env_runners": args.env_runners,
        "envs_per_runner": args.envs_per_runner,
        "iterations": len(rows),
        "env_steps": rows[-1]["env_steps"],
        "env_steps_per_s": (rows[-1]["env_steps"] - first) / sum(r["wall_s"] for r in steady),
        "sampling_env_steps_per_s": (rows[-1]["env_steps"] - first) / sum(r["sample_s"] for r in steady),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    print(json.dumps(summary))
    return summary


if __name__ == "__main__":
    main()
