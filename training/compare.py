"""Compare policies on the same seeded episodes: trained SB3 models and the analytic controller.

    python -m training.compare                       # the shipped models in training/models/
    python -m training.compare --models runs/Balance-v0_ppo_0/final_model.zip --out report/

(`python training/compare.py ...` runs the same: it imports installed packages only.)

For each task (Balance, Hop) and each condition (nominal, then robustness sweeps
over friction µ 0.2–0.8, sensor noise, pushes, ±20 % mass mismatch and lower
control rates) every policy runs the same seeded episodes. Writes a Markdown
report (`report.md`) with the tables, PNG plots, and a GIF of each policy's hop,
and prints the nominal table.

A model is an SB3 `.zip` saved by `training.train`; its run folder (the zip's
folder or its parent) supplies `config.yaml` (algorithm, task, residual scale)
and `vecnormalize.pkl` when the run normalised observations (loaded as SB3's
`VecNormalize` around the evaluation env, frozen).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from hopper_env import HOP_TOLERANCE
from hopper_env.envs.core import METRICS
from training import checkpoints

HOP_LENGTHS = [0.3, 0.4, 0.5, 0.6, 0.7]
# HopSequence's episodes: three of the Hop lengths back to back, five orders (every length
# once in each position), so that the plans are the Hop comparison's.
SEQUENCES = [[HOP_LENGTHS[(i + 2 * k) % len(HOP_LENGTHS)] for k in range(3)] for i in range(len(HOP_LENGTHS))]
# --quick: two hops of the lengths its Hop episodes plan anyway.
QUICK_SEQUENCES = [[0.3, 0.4], [0.4, 0.3]]
TASK_TITLES = {"balance": "Balance", "hop": "Hop", "hop_sequence": "HopSequence"}
MODELS_DIR = Path(__file__).resolve().parent / "models"


@dataclass
class Condition:
    """One evaluation setting: env options on top of the task's defaults."""

    sweep: str
    label: str
    options: dict[str, Any]


def conditions(quick: bool) -> list[Condition]:
    out = [Condition("nominal", "nominal", {})]
    if quick:
        return [*out, Condition("friction µ", "0.2", {"mu": 0.2})]
    out += [Condition("friction µ", f"{mu}", {"mu": mu}) for mu in (0.2, 0.3, 0.6, 0.8)]
    out += [
        Condition("sensor noise", f"{p:g} rad / {v:g} rad/s", {"noise_pos": p, "noise_vel": v})
        for p, v in ((0.002, 0.02), (0.005, 0.05), (0.01, 0.1))
    ]
    out += [Condition("mass mismatch", f"m × {s}", {"mass_factor": s}) for s in (0.8, 1.2)]
    out += [Condition("control rate", f"{r:g} Hz", {"control_rate": r}) for r in (125.0, 100.0, 50.0)]
    return out


def task_conditions(task: str, quick: bool) -> list[Condition]:
    conds = conditions(quick)
    if task == "balance" and not quick:
        conds += [Condition("pushes", f"{r:g}/s", {"push_rate": r}) for r in (0.5, 1.0)]
    if task == "hop_sequence":
        # Each control rate needs plans of its own (minutes each); the Hop sweep has them.
        conds = [c for c in conds if c.sweep != "control rate"]
    return conds


# --- policies -----------------------------------------------------------------------------------


class Policy:
    """Something that acts in a hopper SB3 VecEnv."""

    name: str
    task: str | None = None
    #: The env version the policy acts in (its observation); None: the task's latest
    #: (v1). Every version runs the same episodes for the same seeds (v1 adds
    #: observations; Hop's success is scored as v1's for every version, `evaluate`).
    env_id: str | None = None

    def bind(self, venv: Any) -> Any:
        """Called once per evaluation env; returns the env to step (`venv` or a wrapper
        of it), whose observations `act` receives."""
        return venv

    def act(self, obs: np.ndarray, episode_start: np.ndarray) -> np.ndarray:
        raise NotImplementedError


class Analytic(Policy):
    """The paper's controller, or (``robust=True``) the robust variant (docs/model.md §5.6)."""

    def __init__(self, robust: bool = False) -> None:
        self.robust = robust
        self.name = "analytic_robust" if robust else "analytic"

    def bind(self, venv: Any) -> Any:
        from hopper_env import AnalyticPolicy

        self.policy = AnalyticPolicy(venv, robust=self.robust)
        return venv

    def act(self, obs: np.ndarray, episode_start: np.ndarray) -> np.ndarray:
        return self.policy.predict(obs, episode_start=episode_start)[0]


class Trained(Policy):
    def __init__(self, path: Path) -> None:
        from stable_baselines3 import PPO, SAC

        self.path = path
        run = path.parent if (path.parent / "config.yaml").exists() else path.parent.parent
        cfg = yaml.safe_load((run / "config.yaml").read_text())
        args = cfg["args"]
        self.algo = args["algo"]
        self.residual = float(args.get("residual", 0.0))
        self.residual_robust = args.get("residual_base", "paper") == "robust"
        self.residual_gate = float(args.get("residual_gate", 0.0))
        self.residual_hold = int(args.get("residual_hold", 1))
        self.residual_phase = bool(args.get("residual_phase", False))
        self.error_integral: dict[str, float] | None = cfg["hyperparams"].get("error_integral")
        self.obs_filter: dict[str, float] | None = cfg["hyperparams"].get("obs_filter")
        self.observe: list[str] | None = cfg["hyperparams"].get("observe")
        self.mass_adapt: dict[str, float] | None = cfg["hyperparams"].get("mass_adapt")
        self.task = "balance" if "Balance" in args["env"] else "hop"
        self.env_id = args["env"]
        # The shipped checkpoint is a run's best/model.zip (highest evaluation success,
        # with its own normalisation statistics) when it has one.
        self.name = run.name if path.name in ("final_model.zip", "model.zip") else f"{run.name}/{path.stem}"
        self.model = {"ppo": PPO, "sac": SAC}[self.algo].load(path, device="cpu")
        # A checkpoint's own statistics: best/'s, or a periodic checkpoint's
        # (`checkpoints.stats_path`).
        own = path.parent / "vecnormalize.pkl"
        if checkpoints.steps(path) is not None:
            own = checkpoints.stats_path(path)
        self.norm = own if own.exists() else run / "vecnormalize.pkl"

    def bind(self, venv: Any) -> Any:
        from stable_baselines3.common.vec_env import VecNormalize

        from hopper_env import AnalyticPolicy
        from hopper_env.sb3 import agent_pipeline

        self.base = AnalyticPolicy(venv, robust=self.residual_robust) if self.residual > 0 else None
        self._held: np.ndarray | None = None
        self._age = np.zeros(venv.num_envs, int)
        self.norm_env = None
        venv = agent_pipeline(venv, self.obs_filter, self.error_integral, self.observe, self.mass_adapt)
        if self.residual_phase and self.norm.exists():
            # Its statistics would be of the phase features, which `act` builds from the raw obs.
            raise ValueError(f"{self.path}: a phase-gated residual is trained without normalisation")
        if self.norm.exists():
            # The run's statistics, frozen: the model sees normalised observations.
            self.norm_env = VecNormalize.load(str(self.norm), venv)
            self.norm_env.training = False
            self.norm_env.norm_reward = False
            return self.norm_env
        return venv

    def act(self, obs: np.ndarray, episode_start: np.ndarray) -> np.ndarray:
        from hopper_env.sb3 import phase_features, residual_action, residual_scale

        if self.base is None:
            return self.model.predict(obs.astype(np.float32), deterministic=True)[0]
        # The analytic controller reads the raw observation.
        raw = obs if self.norm_env is None else self.norm_env.get_original_obs()
        base, _ = self.base.predict(raw, episode_start=episode_start)
        # A phase-gated residual (--residual-phase) observes the controller's phase.
        phases = self.base.phases() if self.residual_phase else None
        seen = obs if phases is None else phase_features(raw, phases)
        a, _ = self.model.predict(seen.astype(np.float32), deterministic=True)
        # A held residual (trained with --residual-hold k) changes every k periods of an episode.
        self._age = np.where(episode_start, 0, self._age)
        fresh = (self._age % self.residual_hold == 0)[:, None]
        self._held = a if self._held is None else np.where(fresh, a, self._held)
        self._age += 1
        return residual_action(
            base, self._held, residual_scale(raw, self.residual, self.residual_gate, phases)
        )


def condition_rates(
    policy: Policy,
    task: str,
    episodes: int,
    seed: int,
    quick: bool = False,
    hop_lengths: Sequence[float] = HOP_LENGTHS,
) -> tuple[np.ndarray, np.ndarray]:
    """`policy`'s success and fall rates in each of the task's conditions (nominal first,
    then the sweep points of `task_conditions`), `episodes` seeded episodes each (Hop:
    of `hop_lengths`, cycled)."""
    rows = [
        evaluate(policy, task, c, episodes, seed, hop_lengths=hop_lengths)
        for c in task_conditions(task, quick)
    ]
    return np.array([np.mean(m["success"]) for m in rows]), np.array([np.mean(m["fell"]) for m in rows])


def env_of(policy: Policy, task: str) -> str:
    """The env id `policy` is evaluated in for `task`."""
    if task == "hop_sequence":
        return "hopper_env/HopSequence-v0"
    return policy.env_id or f"hopper_env/{TASK_TITLES[task]}-v1"


def load_policies(models: list[Path]) -> list[Policy]:
    return [Analytic(), Analytic(robust=True)] + [Trained(p) for p in models]


# --- evaluation ---------------------------------------------------------------------------------


def evaluate(
    policy: Policy,
    task: str,
    cond: Condition,
    episodes: int,
    seed: int,
    sequences: list[list[float]] = SEQUENCES,
    hop_lengths: Sequence[float] = HOP_LENGTHS,
) -> dict[str, np.ndarray]:
    """Runs `episodes` seeded episodes (one per env, all in one batch) and returns their
    metrics; Hop episodes hop `hop_lengths` and HopSequence episodes `sequences`, cycled."""
    from hopper_env.sb3 import HopperVecEnv

    opts = dict(cond.options)
    targets: list[float | None] = [None] * episodes
    resets: list[dict[str, Any]] = [{} for _ in range(episodes)]
    if task == "hop":
        targets = [hop_lengths[i % len(hop_lengths)] for i in range(episodes)]
        resets = [{"target": t} for t in targets]
    if task == "hop_sequence":
        hops = [sequences[i % len(sequences)] for i in range(episodes)]
        targets = [sum(ts) for ts in hops]
        resets = [{"targets": ts} for ts in hops]
    raw = HopperVecEnv(env_of(policy, task), episodes, **opts)
    venv = policy.bind(raw)
    venv.seed(seed)
    venv.set_options(resets)
    obs = venv.reset()
    start = np.ones(episodes, bool)
    metrics: list[dict[str, Any] | None] = [None] * episodes
    while any(m is None for m in metrics):
        actions = policy.act(obs, start)
        obs, _, dones, infos = venv.step(actions)
        # Only each env's first episode counts: never restart a policy on the (random)
        # episodes that follow, which would also make the analytic one plan new hops.
        start[:] = False
        for i in np.flatnonzero(dones):
            if metrics[i] is None:
                metrics[i] = infos[i]["episode_metrics"]
    # A metric that does not apply or was not reached is absent from an episode's metrics.
    out = {k: np.array([m.get(k, math.nan) for m in metrics], dtype=float) for k in METRICS}  # type: ignore[union-attr]
    if task == "hop":
        # Hop-v1's success (rebalanced within HOP_TOLERANCE of the request) for every
        # version: Hop-v0 counts a rebalanced landing wherever it is.
        out["success"] = out["success"] * (out["hop_error"] <= HOP_TOLERANCE)
    out["target"] = np.array([np.nan if t is None else t for t in targets])
    out["episode_seconds"] = out["episode_length"] / raw.config["control_rate"]
    return out


def summarise(task: str, m: dict[str, np.ndarray]) -> dict[str, float]:
    med = lambda k: float(np.nanmedian(m[k])) if np.isfinite(m[k]).any() else math.nan  # noqa: E731
    s = {
        "success": float(np.mean(m["success"])),
        "fell": float(np.mean(m["fell"])),
        "peak_torque": med("peak_torque"),
        "energy": med("energy_used"),
    }
    if task == "balance":
        s |= {"time_to_recovery": med("time_to_recovery"), "max_slip_mm": 1e3 * med("max_slip_distance")}
    elif task == "hop_sequence":
        ok = m["success"] > 0
        worst = m["hop_error"][ok]
        total = np.abs(m["hop_length"] - m["target"])[ok]
        s |= {
            "hops_done": float(np.mean(m["hops_done"])),
            "worst_median_cm": 100 * float(np.median(worst)) if ok.any() else math.nan,
            "worst_p90_cm": 100 * float(np.percentile(worst, 90)) if ok.any() else math.nan,
            "total_median_cm": 100 * float(np.median(total)) if ok.any() else math.nan,
            "duration": med("episode_seconds"),
        }
    else:
        ok = m["success"] > 0
        err = np.abs(m["hop_error"][ok])
        s |= {
            "hop_error_median_cm": 100 * float(np.median(err)) if ok.any() else math.nan,
            "hop_error_p90_cm": 100 * float(np.percentile(err, 90)) if ok.any() else math.nan,
            "slip_liftoff_mm": 1e3 * med("slip_liftoff"),
            "slip_landing_mm": 1e3 * med("slip_landing"),
            "time_to_rebalance": med("time_to_rebalance"),
        }
        for length in HOP_LENGTHS:
            sel = np.isclose(m["target"], length)
            s[f"success@{length}"] = float(np.mean(m["success"][sel])) if sel.any() else math.nan
    return s


def fmt(v: float, pct: bool = False) -> str:
    if isinstance(v, float) and math.isnan(v):
        return "—"
    return f"{100 * v:.0f} %" if pct else f"{v:.3g}"


def table(task: str, rows: list[tuple[str, dict[str, float]]]) -> str:
    if task == "balance":
        cols = [
            ("success", "recovered", True),
            ("fell", "fell", True),
            ("time_to_recovery", "time to recovery [s]", False),
            ("max_slip_mm", "max slip [mm]", False),
            ("peak_torque", "peak τ [N m]", False),
            ("energy", "energy [J]", False),
        ]
    elif task == "hop_sequence":
        cols = [
            ("success", "success (every hop)", True),
            ("fell", "fell", True),
            ("hops_done", "hops done (mean)", False),
            ("worst_median_cm", "worst hop's error median [cm]", False),
            ("worst_p90_cm", "worst hop's error p90 [cm]", False),
            ("total_median_cm", "total distance error median [cm]", False),
            ("duration", "episode [s]", False),
            ("peak_torque", "peak τ [N m]", False),
            ("energy", "energy [J]", False),
        ]
    else:
        cols = [("success", "success", True), ("fell", "fell", True)]
        cols += [(f"success@{x}", f"@{x} m", True) for x in HOP_LENGTHS]
        cols += [
            ("hop_error_median_cm", "hop error median [cm]", False),
            ("hop_error_p90_cm", "hop error p90 [cm]", False),
            ("slip_liftoff_mm", "slip lift-off [mm]", False),
            ("slip_landing_mm", "slip landing [mm]", False),
            ("time_to_rebalance", "rebalance [s]", False),
            ("peak_torque", "peak τ [N m]", False),
            ("energy", "energy [J]", False),
        ]
    head = "| policy | " + " | ".join(c[1] for c in cols) + " |"
    sep = "|---" * (len(cols) + 1) + "|"
    body = [f"| {name} | " + " | ".join(fmt(s[c[0]], c[2]) for c in cols) + " |" for name, s in rows]
    return "\n".join([head, sep, *body])


def hop_gif(policy: Policy, out: Path, length: float = 0.5, seed: int = 0) -> Path | None:
    """Renders one hop of `policy` to a GIF."""
    import imageio.v2 as imageio

    from hopper_env.sb3 import HopperVecEnv

    raw = HopperVecEnv(env_of(policy, "hop"), 1)
    raw.render_label = policy.name  # the caption says whose hop it is
    venv = policy.bind(raw)
    venv.seed(seed)
    venv.set_options([{"target": length}])
    obs = venv.reset()
    start = np.ones(1, bool)
    frames = []
    for k in range(3000):
        if k % 10 == 0:  # 25 frames per second of simulated time
            frames.append(venv.get_images()[0])
        obs, _, dones, _ = venv.step(policy.act(obs, start))
        start = dones
        if dones[0]:
            break
    path = out / f"hop_{policy.name.replace('/', '_')}.gif"
    imageio.mimsave(path, frames[::2], duration=0.08, loop=0)
    return path


def shipped_models() -> list[Path]:
    """Each shipped run's selected checkpoint: best/model.zip if present, else final_model.zip."""
    runs = sorted(p.parent for p in MODELS_DIR.glob("*/config.yaml"))
    return [
        r / "best" / "model.zip" if (r / "best" / "model.zip").exists() else r / "final_model.zip"
        for r in runs
    ]


def sweep_means(task: str, results: dict[str, list[tuple[Condition, str, dict[str, float]]]]) -> str:
    """Each policy's success and fall rates averaged over the sweep points (every
    condition but nominal, each point weighted alike): the figure the robustness
    targets are stated in."""
    rows: dict[str, list[dict[str, float]]] = {}
    for sweep, entries in results.items():
        if sweep != "nominal":
            for _, name, s in entries:
                rows.setdefault(name, []).append(s)
    word = "recovered" if task == "balance" else "success"
    n = len(next(iter(rows.values()), []))
    head = f"| policy | mean {word} over the {n} sweep point{'s' * (n != 1)} | mean fell |"
    pct = lambda ss, k: f"{100 * float(np.mean([s[k] for s in ss])):.1f} %"  # noqa: E731
    body = [f"| {name} | {pct(ss, 'success')} | {pct(ss, 'fell')} |" for name, ss in rows.items()]
    return "\n".join([head, "|---|---|---|", *body])


def main(argv: list[str] | None = None) -> str:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--models",
        type=Path,
        nargs="*",
        default=None,
        help="SB3 .zip models (default: each training/models/<run>/best/model.zip, else its final_model.zip)",
    )
    ap.add_argument("--out", type=Path, default=Path("docs/comparison"))
    ap.add_argument("--episodes", type=int, default=50, help="episodes per policy and condition")
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--quick", action="store_true", help="nominal and one sweep point only")
    ap.add_argument(
        "--tasks", nargs="+", choices=list(TASK_TITLES), default=list(TASK_TITLES), help="tasks to compare"
    )
    ap.add_argument("--no-gif", action="store_true")
    ap.add_argument(
        "--no-progress", action="store_true", help="no progress bar (it is off when stderr is not a terminal)"
    )
    args = ap.parse_args(argv)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sequences = QUICK_SEQUENCES if args.quick else SEQUENCES
    models = args.models if args.models is not None else shipped_models()
    policies = load_policies(models)
    args.out.mkdir(parents=True, exist_ok=True)
    report = [
        "# hopper_env: trained policies against the analytic controller",
        "",
        f"Command: `python -m training.compare {' '.join(argv or sys.argv[1:])}`",
        "",
        f"{args.episodes} seeded episodes per policy and condition (seeds {args.seed}…), "
        "the same episodes for every policy. Hop targets cycle through "
        f"{HOP_LENGTHS} m; a hop succeeds when it lands, rebalances and is within "
        f"{100 * HOP_TOLERANCE:g} cm of the request (Hop-v1's success, applied to every version). "
        f"HopSequence episodes hop {', '.join(str(q) for q in sequences)} m (cycled), and succeed "
        "when every hop does.",
        "",
    ]
    printed = []
    # One progress bar over every (task, condition, policy) evaluation, on stderr: the
    # comparison takes minutes and prints its tables only at the end.
    from tqdm import tqdm

    work = [
        (task, cond, p)
        for task in args.tasks
        for cond in task_conditions(task, args.quick)
        for p in policies
        if p.task in (None, task)
    ]
    bar = tqdm(total=len(work), unit="eval", disable=args.no_progress or not sys.stderr.isatty())
    for task in args.tasks:
        pols = [p for p in policies if p.task in (None, task)]
        results: dict[str, list[tuple[Condition, str, dict[str, float]]]] = {}
        for cond in task_conditions(task, args.quick):
            for p in pols:
                bar.set_description(f"{task} · {cond.sweep} {cond.label} · {p.name}")
                m = evaluate(p, task, cond, args.episodes, args.seed, sequences)
                results.setdefault(cond.sweep, []).append((cond, p.name, summarise(task, m)))
                bar.update()
        if task == args.tasks[-1]:
            bar.close()
        versions = sorted({env_of(p, task) for p in pols})
        report += [f"## {TASK_TITLES[task]}", ""]
        envs = ", ".join(f"`{v}`" for v in versions)
        report += [f"Envs: {envs}; each policy acts in the version it was trained for (same episodes).", ""]
        for sweep, rows in results.items():
            report += [f"### {sweep}", ""]
            by_label: dict[str, list[tuple[str, dict[str, float]]]] = {}
            for cond, name, s in rows:
                by_label.setdefault(cond.label, []).append((name, s))
            for label, lrows in by_label.items():
                if sweep != "nominal":
                    report += [f"**{label}**", ""]
                t = table(task, lrows)
                report += [t, ""]
                if sweep == "nominal":
                    printed.append(f"{TASK_TITLES[task]} (nominal)\n{t}")
            if sweep != "nominal":
                fig, ax = plt.subplots(figsize=(6, 3.2))
                labels = list(by_label)
                for name in [p.name for p in pols]:
                    ys = [next(s["success"] for n, s in by_label[lb] if n == name) for lb in labels]
                    ax.plot(labels, ys, "o-", label=name)
                ax.set_ylim(-0.05, 1.05)
                ax.set_ylabel("success rate")
                ax.set_title(f"{TASK_TITLES[task]}: {sweep}")
                ax.grid(alpha=0.3)
                ax.legend(fontsize=7)
                fig.tight_layout()
                png = f"{task}_{sweep.split()[0].replace('µ', 'mu')}.png"
                fig.savefig(args.out / png, dpi=100)
                plt.close(fig)
                report += [f"![{task} {sweep}]({png})", ""]
        if len(results) > 1:
            means = sweep_means(task, results)
            report += ["### Mean over the sweeps", "", means, ""]
            printed.append(f"{TASK_TITLES[task]} (mean over the sweeps)\n{means}")
    if not args.no_gif and "hop" in args.tasks:
        report += ["## One hop of each policy (0.5 m)", ""]
        for p in policies:
            if p.task in (None, "hop"):
                gif = hop_gif(p, args.out)
                if gif is not None:
                    report += [f"**{p.name}**: ![{p.name}]({gif.name})", ""]
    (args.out / "report.md").write_text("\n".join(report) + "\n")
    text = "\n\n".join(printed)
    print(text)
    print(f"\nreport written to {args.out / 'report.md'}")
    return text


if __name__ == "__main__":
    main()
