"""Learning curves of training runs: evaluation return and episode length against env steps.

python training/plot.py training/models/*/ --out docs/training_curves.png

A run of `training.robust_search` (a `curve.json`, no evaluations) gets a row of its own:
the current law's mean outcome (success − fell) over the comparison's conditions on each
update's training episodes, and its difference from the starting law's on the same ones.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", type=Path, nargs="+", help="run folders (eval/evaluations.npz or curve.json)")
    ap.add_argument("--out", type=Path, default=Path("docs/training_curves.png"))
    args = ap.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import yaml

    def env_of(run: Path) -> str:
        cfg = run / "config.yaml"
        return yaml.safe_load(cfg.read_text())["args"]["env"].split("/")[-1] if cfg.exists() else run.name

    trained = [r for r in args.runs if (r / "eval" / "evaluations.npz").exists()]
    searched = [r for r in args.runs if r not in trained and (r / "curve.json").exists()]
    if not trained and not searched:
        raise SystemExit("no run with eval/evaluations.npz or curve.json")
    envs = sorted({env_of(r) for r in trained})
    rows = len(envs) + bool(searched)
    fig, axes = plt.subplots(rows, 3, figsize=(13, 3.6 * rows), squeeze=False)
    if searched:
        # Each update runs fresh episodes, the current and the starting law on the same
        # ones: their difference is the search's gain, free of the episodes' spread.
        gain, raw = axes[-1][0], axes[-1][1]
        for run in searched:
            curve = json.loads((run / "curve.json").read_text())
            steps = [c["env_steps"] for c in curve]
            gain.plot(steps, [c["current"] - c["base"] for c in curve], "-", label=run.name)
            raw.plot(steps, [c["current"] for c in curve], "-", label=run.name)
        gain.axhline(0.0, color="k", lw=0.8)
        gain.set_title("random search: current − starting law")
        raw.set_title("random search: current law")
        for ax in (gain, raw):
            ax.set_xlabel("env steps of the search")
            ax.set_ylabel("mean success − fell")
            ax.grid(alpha=0.3)
        gain.legend(fontsize=7)
        axes[-1][2].set_visible(False)
    for run in trained:
        row = axes[envs.index(env_of(run))]
        d = np.load(run / "eval" / "evaluations.npz")
        t = d["timesteps"]
        row[0].plot(t, d["results"].mean(axis=1), "o-", label=run.name)
        row[1].plot(t, d["ep_lengths"].mean(axis=1), "o-", label=run.name)
        if "successes" in d and np.size(d["successes"]):
            row[2].plot(t, np.mean(d["successes"], axis=1), "o-", label=run.name)
    for env, row in zip(envs, axes[: len(envs)], strict=True):
        for ax, title in zip(
            row, ("mean evaluation return", "mean episode length [steps]", "success rate"), strict=True
        ):
            ax.set_title(f"{env}: {title}")
            ax.set_xlabel("env steps")
            ax.grid(alpha=0.3)
        row[0].legend(fontsize=7)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=100)
    print(f"written {args.out}")


if __name__ == "__main__":
    main()
