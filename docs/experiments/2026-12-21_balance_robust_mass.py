"""Measurements of `make train-balance-robust-mass` (issue 9, item 3): the three seeds'
laws on the validation sweep, and the mass estimate's prior and the filter's time
constant as levers (output in
2026-12-21_balance_robust_mass/results.json; the seeds' runs beside it: seed 0 is
shipped as training/models/Balance-v1_ars_mass_0, seeds 1 and 2 are the folders here).

    .venv/bin/python docs/experiments/2026-12-21_balance_robust_mass.py

* ``validation``: each law over the 15 conditions of `training.compare` on validation
  seeds (10000…, 50 episodes per condition; `training.compare.condition_rates`);
* ``prior``, ``filter``: seed 0's law with the estimate's `prior`, or the observation
  filter's time constant, changed, on training seeds (5000000…, 32 episodes per
  condition; `training.robust_search.condition_outcomes`, the search's own measure).

The comparison's seeds (1000…) are for reporting only: `python -m training.compare
--tasks balance --no-gif --models training/models/Balance-v1_ars_mass_0/best/model.zip
docs/experiments/2026-12-21_balance_robust_mass/Balance-v1_ars_mass_{1,2}/best/model.zip`.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from training import compare, robust_search

HERE = Path(__file__).with_suffix("").relative_to(Path.cwd())
LAWS = [
    Path("training/models/Balance-v1_ars_mass_0/best/model.zip"),
    *(HERE / f"Balance-v1_ars_mass_{s}" / "best" / "model.zip" for s in (1, 2)),
]


def row(recovered: np.ndarray, fell: np.ndarray, t0: float, **label: Any) -> dict[str, Any]:
    """The rates per condition (nominal first) and their means over the 14 sweep points."""
    out = {
        **label,
        "sweep_recovered": round(float(recovered[1:].mean()), 4),
        "sweep_fell": round(float(fell[1:].mean()), 4),
        "recovered": [round(float(r), 3) for r in recovered],
        "fell": [round(float(f), 3) for f in fell],
        "seconds": round(time.time() - t0),
    }
    print(json.dumps(out), flush=True)
    return out


def main() -> None:
    torch.set_num_threads(2)
    conditions = compare.task_conditions("balance", False)
    validation = []
    for law in LAWS:
        t0 = time.time()
        recovered, fell = compare.condition_rates(compare.Trained(law), "balance", 50, 10000)
        validation.append(row(recovered, fell, t0, law=str(law)))

    def changed(key: str, **setting: float) -> dict[str, Any]:
        policy = compare.Trained(LAWS[0])
        setattr(policy, key, setting)
        t0 = time.time()
        return row(*robust_search.condition_outcomes(policy, 32, 5_000_000), t0, **setting)

    prior = [changed("mass_adapt", prior=p) for p in (0.001, 0.003, 0.01, 0.03, 0.1, 0.3)]
    filters = [changed("obs_filter", time_constant=t) for t in (0.006, 0.008, 0.01, 0.012, 0.015, 0.02)]
    conds = ["nominal", *(f"{c.sweep}: {c.label}" for c in conditions[1:])]
    result = {"conditions": conds, "validation": validation, "prior": prior, "filter": filters}
    (HERE / "results.json").write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
