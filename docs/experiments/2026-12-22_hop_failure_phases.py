"""Where the robust hop controller fails on randomised robots (README, "Training",
"Hop-v1 landing residual": why the residual acts in the landing only). Each episode is
classed by its outcome: a success; no touchdown (it fell in the launch or the flight);
touched down more than HOP_TOLERANCE from the request; or touched down within it and
then failed (fell, did not rebalance, or slid off the tolerance).

    .venv/bin/python docs/experiments/2026-12-22_hop_failure_phases.py

200 Hop-v1 episodes (µ ∈ [0.2, 0.8], one mass factor in [0.8, 1.2]; seeds 5000…, hop
lengths 0.3-0.7 m in turn); writes docs/experiments/2026-12-22_hop_failure_phases.json
(about 1 min).
"""

from __future__ import annotations

import collections
import json
from pathlib import Path

import numpy as np

from hopper_env import HOP_TOLERANCE, AnalyticPolicy
from hopper_env.envs.core import OBS_INDEX
from hopper_env.sb3 import HopperVecEnv
from training.hop_search import RANDOM

EPISODES, SEED = 200, 5000
LENGTHS = (0.3, 0.4, 0.5, 0.6, 0.7)

venv = HopperVecEnv("hopper_env/Hop-v1", EPISODES, **RANDOM)
venv.seed(SEED)
targets = [LENGTHS[i % len(LENGTHS)] for i in range(EPISODES)]
venv.set_options([{"target": t} for t in targets])
policy = AnalyticPolicy(venv, robust=True)
obs = venv.reset()
start = np.ones(EPISODES, bool)
touchdown = np.full(EPISODES, np.nan)  # foot x when the controller's landing began
metrics: list[dict | None] = [None] * EPISODES
while any(m is None for m in metrics):
    actions, _ = policy.predict(obs, episode_start=start)
    start[:] = False
    landing = np.array([p == "landing" for p in policy.phases()])
    # Only each env's first episode counts (the policy is never restarted on the next).
    running = np.array([m is None for m in metrics])
    first = landing & np.isnan(touchdown) & running
    touchdown[first] = obs[first, OBS_INDEX["x"]]
    obs, _, dones, infos = venv.step(actions)
    for i in np.flatnonzero(dones):
        if metrics[i] is None:
            metrics[i] = infos[i]["episode_metrics"]

classes: collections.Counter[str] = collections.Counter()
for i, m in enumerate(metrics):
    assert m is not None
    if m["success"] and m["hop_error"] <= HOP_TOLERANCE:
        classes["success"] += 1
    elif np.isnan(touchdown[i]):
        classes["no touchdown (fell in the launch or the flight)"] += 1
    elif abs(touchdown[i] - targets[i]) > HOP_TOLERANCE:
        classes["touched down off the tolerance"] += 1
    else:
        classes["touched down within the tolerance, then " + ("fell" if m["fell"] else "missed")] += 1
out = {"episodes": EPISODES, "seed": SEED, "classes": dict(classes.most_common())}
print(json.dumps(out, indent=1))
Path(__file__).with_suffix(".json").write_text(json.dumps(out, indent=1))
