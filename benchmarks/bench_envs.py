"""Environment throughput: `gymnasium.make_vec` over the Rust batch against MuJoCo Hopper-v5.

Run: ``make bench`` (or ``.venv/bin/python benchmarks/bench_envs.py``).

Env steps per second (summed over the N envs) with random actions, autoreset on,
for hopper_env/Balance-v0 through `gymnasium.make_vec(..., vectorization_mode=
"vector_entry_point")` at N = 1, 16, 256 and 1024, and, in the same run, Gymnasium's MuJoCo
`Hopper-v5` as a single env (`gymnasium.make`) and as `make_vec` with the sync
vectoriser and N = 8. Simulated seconds per wall second too: one hopper_env step is
1/control_rate (4 ms by default), one Hopper-v5 step 8 ms (4 frames of 2 ms).
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import hopper_env  # noqa: F401  (registers the envs)


def steps_per_second(env, n: int, min_time: float, vector: bool) -> float:
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    space = env.action_space
    actions = [rng.uniform(space.low, space.high).astype(space.dtype) for _ in range(64)]
    steps, k = 0, 0
    start = time.perf_counter()
    while time.perf_counter() - start < min_time:
        for _ in range(16):
            out = env.step(actions[k % 64])
            k += 1
            if not vector and (out[2] or out[3]):
                env.reset()
        steps += 16
    return steps * n / (time.perf_counter() - start)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--min-time", type=float, default=2.0)
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 16, 256, 1024])
    args = ap.parse_args()

    rows = []
    try:
        single = gym.make("Hopper-v5")
        mj1 = steps_per_second(single, 1, args.min_time, vector=False)
        sync = gym.make_vec("Hopper-v5", num_envs=8, vectorization_mode="sync")
        mj8 = steps_per_second(sync, 8, args.min_time, vector=True)
        rows += [
            ("MuJoCo Hopper-v5, gym.make", 1, mj1, mj1 * 0.008),
            ("MuJoCo Hopper-v5, make_vec sync", 8, mj8, mj8 * 0.008),
        ]
    except Exception as e:  # MuJoCo missing: report ours only
        print(f"MuJoCo Hopper-v5 unavailable ({e}); `make bench` installs it")
        mj1 = float("nan")
    for n in args.sizes:
        venv = gym.make_vec("hopper_env/Balance-v0", num_envs=n, vectorization_mode="vector_entry_point")
        period = 1.0 / venv.unwrapped.config["control_rate"] if hasattr(venv, "unwrapped") else 0.004
        sps = steps_per_second(venv, n, args.min_time, vector=True)
        rows.append((f"hopper_env Balance-v0, make_vec native (N={n})", n, sps, sps * period))
    print(f"{'environment':<46} {'N':>4} {'env steps/s':>14} {'sim-s/s':>10} {'x Hopper-v5 1-env':>18}")
    for name, n, sps, sim in rows:
        print(f"{name:<46} {n:>4} {sps:>14,.0f} {sim:>10,.1f} {sps / mj1:>18.1f}")


if __name__ == "__main__":
    main()
