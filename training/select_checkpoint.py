"""Keep the checkpoint of a run that does best over the comparison's conditions, judged
on validation episodes.

    python -m training.select_checkpoint runs/Balance-v1_ppo_integral_0 [--episodes 20]

A run's `best/` is chosen by its EvalCallback on one validation condition. A policy
meant to be robust is judged over all of them: every periodic checkpoint
(`checkpoints/model_<steps>_steps.zip`, with its normalisation statistics) and the
current `best/` run the task's nominal episodes and every sweep point of
`training.compare` on the validation seeds (10000…, disjoint from the comparison's
1000…; Hop episodes hop `VALIDATION_HOP_LENGTHS`, not the comparison's lengths: a hop
from rest on a given robot is the same episode whatever its seed); the one with the
highest mean of (success rate − fall rate) over those conditions replaces `best/`.
`best/selection.json` records every candidate's score.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

from training import checkpoints, compare

VALIDATION_SEED = 10_000
# Hop lengths of the validation episodes, between the comparison's (compare.HOP_LENGTHS).
VALIDATION_HOP_LENGTHS = (0.33, 0.42, 0.51, 0.58, 0.67)


def score(path: Path, task: str, episodes: int, seed: int, quick: bool = False) -> dict[str, float]:
    """Mean success and fall rates of the model at `path` over the task's conditions."""
    success, fell = compare.condition_rates(
        compare.Trained(path), task, episodes, seed, quick, hop_lengths=VALIDATION_HOP_LENGTHS
    )
    return {
        "success": float(success.mean()),
        "fell": float(fell.mean()),
        "score": float(success.mean() - fell.mean()),
    }


def main(argv: list[str] | None = None) -> Path:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--episodes", type=int, default=20, help="validation episodes per condition")
    ap.add_argument("--seed", type=int, default=VALIDATION_SEED)
    ap.add_argument("--quick", action="store_true", help="nominal and one sweep point only")
    args = ap.parse_args(argv)
    run: Path = args.run
    best = run / "best"
    task = compare.Trained(best / "model.zip").task
    candidates = checkpoints.in_run(run)
    results = {}
    for path in [best / "model.zip", *candidates]:
        results[str(path.relative_to(run))] = s = score(path, task, args.episodes, args.seed, args.quick)
        print(f"{path.relative_to(run)}: success {s['success']:.3f} fell {s['fell']:.3f}", flush=True)
    chosen = max(results, key=lambda k: results[k]["score"])
    src = run / chosen
    if src.parent != best:
        steps = checkpoints.steps(src)
        shutil.copy2(src, best / "model.zip")
        stats = checkpoints.stats_path(src)
        if stats.exists():
            shutil.copy2(stats, best / "vecnormalize.pkl")
        else:  # a model without normalisation (training.hop_search's)
            (best / "vecnormalize.pkl").unlink(missing_ok=True)
        (best / "best.json").write_text(json.dumps({"timesteps": steps, **results[chosen]}, indent=2))
    (best / "selection.json").write_text(
        json.dumps(
            {
                "criterion": "mean over the conditions of (success - fell)",
                "episodes": args.episodes,
                "quick": args.quick,
                "seed": args.seed,
                **({"hop_lengths": list(VALIDATION_HOP_LENGTHS)} if task == "hop" else {}),
                "chosen": chosen,
                "candidates": results,
            },
            indent=2,
        )
    )
    print(f"kept {chosen} in {best}")
    return best / "model.zip"


if __name__ == "__main__":
    main()
