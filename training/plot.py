"""Learning curves of training runs: evaluation return and episode length against env steps.

python training/plot.py training/models/*/ --out docs/training_curves.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("runs", type=Path, nargs="+", help="run folders (with eval/evaluations.npz)")
    ap.add_argument("--out", type=Path, default=Path("docs/training_curves.png"))
    args = ap.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import yaml

    def env_of(run: Path) -> str:
        cfg = run / "config.yaml"
        return yaml.safe_load(cfg.read_text())["args"]["env"].split("/")[-1] if cfg.exists() else run.name

    envs = sorted({env_of(r) for r in args.runs})
    fig, axes = plt.subplots(len(envs), 3, figsize=(13, 3.6 * len(envs)), squeeze=False)
    for run in args.runs:
        f = run / "eval" / "evaluations.npz"
        if not f.exists():
            continue
        row = axes[envs.index(env_of(run))]
        d = np.load(f)
        t = d["timesteps"]
        row[0].plot(t, d["results"].mean(axis=1), "o-", label=run.name)
        row[1].plot(t, d["ep_lengths"].mean(axis=1), "o-", label=run.name)
        if "successes" in d and np.size(d["successes"]):
            row[2].plot(t, np.mean(d["successes"], axis=1), "o-", label=run.name)
    for env, row in zip(envs, axes, strict=True):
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
