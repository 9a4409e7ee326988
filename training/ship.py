"""Copy what a run needs for the comparison into training/models/<run>/ (small files only).

A run with a best/ checkpoint (highest evaluation success, what compare.py uses)
ships that one instead of its final model.

python training/ship.py runs/Balance-v0_ppo_0
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

KEEP = [
    "final_model.zip",
    "config.yaml",
    "vecnormalize.pkl",
    "timing.json",
    "dagger.json",
    "eval/evaluations.npz",
    # the checkpoint with the highest evaluation success rate (what compare.py uses)
    "best/model.zip",
    "best/vecnormalize.pkl",
    "best/best.json",
    "best/selection.json",  # training.select_checkpoint: the candidates and the one kept
    "curve.json",  # training.robust_search: the outcome per update
]


def main(argv: list[str] | None = None) -> None:
    for run in map(Path, argv if argv is not None else sys.argv[1:]):
        dest = Path(__file__).resolve().parent / "models" / run.name
        dest.mkdir(parents=True, exist_ok=True)
        has_best = (run / "best" / "model.zip").exists()
        for name in KEEP:
            if has_best and name in ("final_model.zip", "vecnormalize.pkl"):
                continue
            src = run / name
            if src.exists():
                (dest / name).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(src, dest / name)
        print(f"shipped {run} -> {dest}")


if __name__ == "__main__":
    main()
