"""Two measurements behind Balance-v1's observation (README, "Training").

    python -m training.probe_balance [--out docs/balance_probe.json]

1. **What a recovery looks like.** The analytic controller's recovery from Balance's
   nominal perturbation (angles ±0.05 rad, rates ±0.15 rad/s): the median balance error
   ‖(q1 − q1d, q2 − q2d, q̇1, q̇2)‖, knee excursion |q2 − q2d| and CoM offset |X| over the
   episode. The foot is a passive pivot, so L changes only through gravity (L̇ = −m g X);
   correcting L swings the knee far from its target first. A policy that only holds still
   keeps the error small at first, which is where PPO on v0 got stuck.
2. **Whether a linear policy can balance.** A linear least-squares fit of the analytic
   controller's torques on the Balance-v1 observation (plus a constant), from its own
   episodes on training seeds, then run alone on other seeds. The fit is a diagnostic of
   the observation, not an agent: no shipped policy is trained from it.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from hopper_env.envs.core import OBS_INDEX
from hopper_env.policy import AnalyticPolicy
from hopper_env.sb3 import HopperVecEnv

_ERR = [OBS_INDEX[k] for k in ("q1_error", "q2_error", "q1dot", "q2dot")]


def run(n: int, seed: int, policy: Any = None) -> tuple[np.ndarray, np.ndarray, list[dict[str, Any]], float]:
    """`n` Balance-v1 episodes from `seed` with `policy(obs) -> actions` (default: the
    analytic controller). Returns the observations (T, n, 16), the analytic controller's
    actions at them (T, n) and each episode's metrics."""
    env = HopperVecEnv("hopper_env/Balance-v1", n)
    env.seed(seed)
    analytic = AnalyticPolicy(env)
    obs = env.reset()
    observations, labels, metrics = [], [], [None] * n
    for _ in range(env.config["max_episode_steps"]):
        teacher = analytic.predict(obs, deterministic=True)[0][:, 0]
        action = teacher[:, None] if policy is None else policy(obs)
        observations.append(obs)
        labels.append(teacher)
        obs, _, done, infos = env.step(np.asarray(action, np.float32))
        for i in np.flatnonzero(done):
            if metrics[i] is None:
                metrics[i] = infos[i]["episode_metrics"]
        if all(m is not None for m in metrics):
            break
    limit = float(env.config["torque_limit"])
    return np.array(observations), np.array(labels), metrics, limit  # type: ignore[return-value]


def rates(metrics: list[dict[str, Any]]) -> dict[str, float]:
    return {k: float(np.mean([m[k] for m in metrics])) for k in ("success", "fell")}


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=64)
    ap.add_argument("--out", default=None, help="write the results as JSON here")
    a = ap.parse_args(argv)

    obs, labels, metrics, torque_limit = run(a.episodes, seed=100)
    steps = [0, 25, 50, 100, 200, 300, 400, 500, 750]
    err = np.linalg.norm(obs[:, :, _ERR], axis=2)
    excursion = {
        f"{t / 250:.2f} s": {
            "error": float(np.median(err[t])),
            "knee": float(np.median(np.abs(obs[t, :, OBS_INDEX["q2_error"]]))),
            "X_mm": float(1e3 * np.median(np.abs(obs[t, :, OBS_INDEX["X"]]))),
        }
        for t in steps
        if t < len(obs)
    }
    x = obs.reshape(-1, obs.shape[2])
    y = labels.reshape(-1)
    design = np.c_[x, np.ones(len(x))]
    w, *_ = np.linalg.lstsq(design, y, rcond=None)
    rms = float(torque_limit * np.sqrt(np.mean((design @ w - y) ** 2)))

    def linear(o: np.ndarray) -> np.ndarray:
        return np.c_[o, np.ones(len(o))] @ w

    _, _, fit_metrics, _ = run(a.episodes, seed=5000, policy=lambda o: linear(o)[:, None])
    result = {
        "analytic": {"episodes": rates(metrics), "median_over_time": excursion},
        "linear_fit": {"rms_torque_error_Nm": rms, "episodes": rates(fit_metrics)},
        "command": "python -m training.probe_balance" + (f" --out {a.out}" if a.out else ""),
    }
    print(json.dumps(result, indent=2))
    if a.out:
        Path(a.out).write_text(json.dumps(result, indent=2) + "\n")
    return result


if __name__ == "__main__":
    main()
