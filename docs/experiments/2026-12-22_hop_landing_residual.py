"""What the landing residual's search changed, on held-out episodes of its own kind of
robot (README, "Training", "Hop-v1 landing residual"): each seed's selected agent
against the robust controller alone (its zero residual) on randomised robots (µ ∈
[0.2, 0.8], one mass factor in [0.8, 1.2]), `EPISODES` episodes seeded from
select_checkpoint's validation seed 10000 (the search draws its episodes from 1,000,000
on, the comparison from 1000), hopping VALIDATION_HOP_LENGTHS in turn.

    .venv/bin/python docs/experiments/2026-12-22_hop_landing_residual.py

Writes docs/experiments/2026-12-22_hop_landing_residual/results.json (about 5 min).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from training import compare
from training.hop_search import RANDOM
from training.select_checkpoint import VALIDATION_HOP_LENGTHS, VALIDATION_SEED

EPISODES = 200
# The selected agents as committed: seed 0 shipped, seeds 1 and 2 next to this script
# (each `make train-hop-landing SEED=n` writes runs/Hop-v1_ars_landing_n/ the same way).
HERE = Path(__file__).with_suffix("")
RUNS = [
    Path("training/models/Hop-v1_ars_landing_0/best/model.zip"),
    *(HERE / f"Hop-v1_ars_landing_{seed}" / "best" / "model.zip" for seed in (1, 2)),
]

randomised = compare.Condition("randomised", "µ [0.2, 0.8], m × [0.8, 1.2]", RANDOM)


def rates(m: dict[str, np.ndarray]) -> dict[str, float]:
    """The comparison's own Hop summary (compare.summarise), the figures reported here."""
    s = compare.summarise("hop", m)
    keys = ("success", "fell", "hop_error_median_cm", "hop_error_p90_cm")
    return {"episodes": len(m["success"]), **{k: s[k] for k in keys}}


policies = {"analytic_robust": compare.Analytic(robust=True)} | {
    str(p.parent.parent.name): compare.Trained(p) for p in RUNS
}
out: dict[str, dict[str, float]] = {}
for name, policy in policies.items():
    m = compare.evaluate(
        policy, "hop", randomised, EPISODES, VALIDATION_SEED, hop_lengths=VALIDATION_HOP_LENGTHS
    )
    out[name] = rates(m)
    print(name, out[name], flush=True)
dest = HERE / "results.json"
dest.write_text(json.dumps(out, indent=1))
print(f"wrote {dest}")
