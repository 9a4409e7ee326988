"""Per-condition validation rates of the Hop residual search (README, "Training",
"Hop-v1 residual by random search"): the zero residual (the robust controller alone) and
two of the search's checkpoints, on select_checkpoint's validation episodes (seeds
10000…, hop lengths VALIDATION_HOP_LENGTHS, 20 episodes per condition).

    make train-hop-residual-ars SEED=0
    .venv/bin/python docs/experiments/2026-12-21_hop_residual_ars.py [runs/Hop-v1_ars_residual_0]

Writes docs/experiments/2026-12-21_hop_residual_ars/results.json (about 3 min).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from training import compare
from training.select_checkpoint import VALIDATION_HOP_LENGTHS, VALIDATION_SEED

RUN = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/Hop-v1_ars_residual_0")
MODELS = ("best/model.zip", "checkpoints/model_66420000_steps.zip", "checkpoints/model_132840000_steps.zip")

conds = [f"{c.sweep}: {c.label}" for c in compare.task_conditions("hop", False)]
out: dict[str, object] = {"conditions": conds}
for name in MODELS:
    success, fell = compare.condition_rates(
        compare.Trained(RUN / name), "hop", 20, VALIDATION_SEED, hop_lengths=VALIDATION_HOP_LENGTHS
    )
    out[name] = {"success": success.tolist(), "fell": fell.tolist()}
    print(name, flush=True)
    for c, s, f in zip(conds, success, fell, strict=True):
        print(f"  {c}: {s:.2f} / {f:.2f}")
dest = Path(__file__).with_suffix("") / "results.json"
dest.write_text(json.dumps(out, indent=1))
print(f"wrote {dest}")
