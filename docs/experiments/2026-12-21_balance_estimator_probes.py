"""Probes around the shipped robust Balance law (issue 9, item 3): two state estimators
and longer filters in front of it, and a mass-adaptive scale behind it (results in
2026-12-21_balance_estimator_probes.json).

    .venv/bin/python docs/experiments/2026-12-21_balance_estimator_probes.py --seed 5000000 --episodes 32
    .venv/bin/python docs/experiments/2026-12-21_balance_estimator_probes.py --seed 6000000 --episodes 64
    .venv/bin/python docs/experiments/2026-12-21_balance_estimator_probes.py --observer-grid
    .venv/bin/python docs/experiments/2026-12-21_balance_estimator_probes.py --low-pass
    .venv/bin/python docs/experiments/2026-12-21_balance_estimator_probes.py --validate \\
        --seed 10000 --episodes 50
    .venv/bin/python docs/experiments/2026-12-21_balance_estimator_probes.py --mass-scaled
    .venv/bin/python docs/experiments/2026-12-21_balance_estimator_probes.py --mass-scaled --validate \\
        --seed 10000 --episodes 50
    .venv/bin/python docs/experiments/2026-12-21_balance_estimator_probes.py --mass-scaled --validate \\
        --seed 1000 --episodes 50   # the comparison's seeds, for reporting only
    .venv/bin/python docs/experiments/2026-12-21_balance_estimator_probes.py --mass-scaled --validate \\
        --seed 1000 --episodes 50 --law runs/Balance-v1_ars_filter_1/best/model.zip   # and _2

Each probe runs `Balance-v1_ars_filter_0`'s law, unchanged, over the 15 conditions of
`training.compare` on training seeds (`training.robust_search.condition_outcomes`, the search's
own measure), with its 10 ms first-order filter replaced by:

* ``alpha_beta``: the same low-pass, but each angle (and x, y, X, the errors) is
  predicted one period ahead with its filtered rate before the correction, so filtering
  it lags less (time constants ``tp`` on those, ``tr`` on the rates);
* ``observer``: the nominal model (`hopper_env.Simulator`, the paper's parameters) run
  beside the robot with the applied torque, corrected toward each measurement by gains
  ``k`` (``x``, ``q`` angles, ``v`` foot rate, ``w`` joint rates; the foot height, whose
  contact spring is far too stiff for a noisy correction, only from the model), with an
  optional estimate of a constant generalised-acceleration bias (``d``, the mismatch of
  mass or friction) and a correction of the rates by the angles' innovation (``c``);
  X, L, Ẋ and the errors are recomputed from the estimate with the model.

``--low-pass`` keeps the shipped filter's form and lengthens it (20, 40, 80 ms), to see
whether the noise cells want more filtering than the law's lag allows.
``--mass-scaled`` keeps the shipped pipeline and scales the law's torque by a running
estimate of the robot's mass factor, as the analytic controller's ``robust=True``
balance does (`hopper_core::controller::adapt`: the knee row of the equations of
motion, integrated over each period, against the applied torque, with the torque of
the period before as the instrument). The probe first ran a NumPy port of that
estimate; it now runs the kept version, `hopper_env.sb3.MassAdaptVecEnv` (the Rust
estimate through the bindings), which reproduces the port's rows exactly, and
`make train-balance-robust-mass` searches the law behind it.
``--validate`` judges the alpha-beta filters that did best there against the shipped
one as `training.select_checkpoint` judges checkpoints: `training.compare.evaluate` on
validation seeds (10000…, disjoint from training and comparison seeds).

These are experiments, not part of the package; a kept estimator would move into
`hopper_env.sb3` beside `ObservationFilterVecEnv`, with tests.
"""

from __future__ import annotations

import argparse
import functools
import itertools
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.vec_env import VecEnvWrapper

import hopper_env
from hopper_env.sb3 import OBS_INDEX, OBS_NAMES, MassAdaptVecEnv, ObservationFilterVecEnv, agent_period
from training import compare, robust_search

LAW = Path("training/models/Balance-v1_ars_filter_0/best/model.zip")
# Each measured position-like column and the rate that predicts it.
PREDICTED_BY = {"x": "xdot", "y": "ydot", "q1": "q1dot", "q2": "q2dot", "X": "Xdot"}
PREDICTED_BY |= {"q1_error": "q1dot", "q2_error": "q2dot"}
RATES = ("xdot", "ydot", "q1dot", "q2dot", "Xdot", "L")


class AlphaBetaVecEnv(ObservationFilterVecEnv):
    def __init__(self, venv: Any, tp: float, tr: float) -> None:
        super().__init__(venv, time_constant=tp)
        h = agent_period(venv)
        names = OBS_NAMES[: len(self.filtered)]
        self.h = h
        self.alpha = np.where([n in RATES for n in names], -np.expm1(-h / tr), -np.expm1(-h / tp)).astype(
            np.float32
        )
        pairs = [(OBS_INDEX[p], OBS_INDEX[r]) for p, r in PREDICTED_BY.items() if p in names]
        self.pos, self.rate = (list(c) for c in zip(*pairs, strict=True))

    def _filter(self, state: np.ndarray, obs: np.ndarray) -> np.ndarray:
        y = np.asarray(obs, np.float32).copy()
        pred = state.copy()
        pred[..., self.pos] += self.h * state[..., self.rate]
        y[..., self.filtered] = (pred + self.alpha * (y - pred))[..., self.filtered]
        return y


class ObserverVecEnv(VecEnvWrapper):
    BIASED = (4, 6, 7)  # ẋ, q̇1, q̇2: the rates a constant acceleration bias moves

    def __init__(self, venv: Any, k: dict[str, float]) -> None:
        super().__init__(venv)
        cfg = venv.get_attr("config")[0]
        self.period = agent_period(venv)
        self.limit = cfg["torque_limit"]
        self.sim = hopper_env.Simulator(self.num_envs, num_threads=1)
        self.substeps = round(self.period / self.sim.dt)
        self.gain = np.zeros(8)
        self.gain[0], self.gain[2:4], self.gain[4], self.gain[6:8] = k["x"], k["q"], k["v"], k["w"]
        self.c, self.d_gain = k.get("c", 0.0), k.get("d", 0.0)
        self.tau = np.zeros(self.num_envs)
        self.bias = np.zeros((self.num_envs, 3))
        self.y_rest = hopper_env.rest_state(0.0)[1]

    def _start(self, obs: np.ndarray, idx: np.ndarray) -> None:
        s = np.zeros((len(idx), 9))
        s[:, :8] = obs[idx, :8]
        s[:, 0], s[:, 1], s[:, 4:6] = 0.0, self.y_rest, 0.0  # foot at rest where it starts
        self.sim.set_state(s, [int(i) for i in idx])
        self.bias[idx] = 0.0

    def _observation(self, obs: np.ndarray) -> np.ndarray:
        s = self.sim.get_state()
        y = np.asarray(obs, np.float32).copy()
        y[:, :8] = s[:, :8]
        y[:, OBS_INDEX["X"]], y[:, OBS_INDEX["L"]] = self.sim.X, self.sim.L
        if y.shape[1] > OBS_INDEX["Xdot"]:
            y[:, OBS_INDEX["Xdot"]] = self.sim.X_dot
            y[:, OBS_INDEX["q1_error"]] = s[:, 2] - obs[:, OBS_INDEX["q1d"]]
            y[:, OBS_INDEX["q2_error"]] = s[:, 3] - obs[:, OBS_INDEX["target"]]
        return y

    def reset(self) -> np.ndarray:
        obs = np.asarray(self.venv.reset())
        self._start(obs, np.arange(self.num_envs))
        return self._observation(obs)

    def step_async(self, actions: np.ndarray) -> None:
        self.tau = np.clip(np.asarray(actions, np.float64).reshape(-1), -1, 1) * self.limit
        self.venv.step_async(actions)

    def step_wait(self):  # type: ignore[override]
        obs, rewards, dones, infos = self.venv.step_wait()
        obs = np.asarray(obs)
        self.sim.step(self.tau, self.substeps)
        s = self.sim.get_state()
        s[:, list(self.BIASED)] += self.bias * self.period
        innovation = obs[:, :8] - s[:, :8]
        s[:, :8] += self.gain * innovation
        from_angles = self.c * innovation[:, [0, 2, 3]] / self.period
        s[:, list(self.BIASED)] += from_angles
        self.bias += self.d_gain * (innovation[:, list(self.BIASED)] + from_angles) / self.period
        diverged = self.sim.diverged
        self.sim.set_state(s)
        restart = np.flatnonzero(dones | diverged)
        if len(restart):
            self._start(obs, restart)
        return self._observation(obs), rewards, dones, infos


class Estimated(compare.Trained):
    """The law with `estimator` where its pipeline has the low-pass filter."""

    def __init__(self, path: Path, estimator: Any) -> None:
        super().__init__(path)
        self.estimator = estimator
        self.obs_filter = None

    def bind(self, venv: Any) -> Any:
        return super().bind(self.estimator(venv))


class MassScaled(compare.Trained):
    """The shipped law with its pipeline, its torque scaled by `MassAdaptVecEnv`."""

    def __init__(self, path: Path) -> None:
        super().__init__(path)
        if self.mass_adapt is not None:
            raise SystemExit(f"{path}: its pipeline scales the torque already (mass_adapt)")

    def bind(self, venv: Any) -> Any:
        return super().bind(MassAdaptVecEnv(venv))


def report(label: str, recovered: np.ndarray, fell: np.ndarray, t0: float, digits: int) -> dict[str, Any]:
    """Prints and returns one probe's row: the rates per condition (nominal first) and
    their means over the 14 sweep points."""
    row = {
        "estimator": label,
        "sweep_recovered": round(float(recovered[1:].mean()), digits),
        "sweep_fell": round(float(fell[1:].mean()), digits),
        "recovered": [round(float(r), 2) for r in recovered],
        "fell": [round(float(f), 2) for f in fell],
        "seconds": round(time.time() - t0),
    }
    print(json.dumps(row), flush=True)
    return row


def law(estimator: Any, path: Path) -> compare.Trained:
    """The law at `path`: as shipped, behind `estimator` instead of its filter, or (a
    `compare.Trained` subclass) with that policy's change."""
    if isinstance(estimator, type):
        return estimator(path)
    return Estimated(path, estimator) if estimator else compare.Trained(path)


def probe(estimator: Any, label: str, episodes: int, seed: int, path: Path = LAW) -> dict[str, Any]:
    policy = law(estimator, path)
    t0 = time.time()
    recovered, fell = robust_search.condition_outcomes(policy, episodes, seed)
    return report(label, recovered, fell, t0, digits=3)


def validate(estimator: Any, label: str, episodes: int, seed: int, path: Path = LAW) -> dict[str, Any]:
    policy = law(estimator, path)
    t0 = time.time()
    recovered, fell = compare.condition_rates(policy, "balance", episodes, seed)
    return report(label, recovered, fell, t0, digits=4)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=5_000_000, help="first training episode seed")
    ap.add_argument("--episodes", type=int, default=32, help="episodes per condition")
    ap.add_argument("--observer-grid", action="store_true", help="only the observer's gain grid")
    ap.add_argument("--validate", action="store_true", help="the best alpha-beta filters on validation seeds")
    ap.add_argument("--low-pass", action="store_true", help="only longer first-order filters")
    ap.add_argument("--mass-scaled", action="store_true", help="the law's torque x a mass-factor estimate")
    ap.add_argument("--law", type=Path, default=LAW, help="with --mass-scaled: a run's best/model.zip")
    args = ap.parse_args()
    torch.set_num_threads(2)

    def alpha_beta(tp: float, tr: float) -> Any:
        return lambda v: AlphaBetaVecEnv(v, tp, tr)

    def observer(**k: float) -> Any:
        return lambda v: ObserverVecEnv(v, k)

    if args.mass_scaled:
        run = validate if args.validate else probe
        run(None, "shipped: 10 ms low-pass", args.episodes, args.seed, args.law)
        run(MassScaled, "shipped, torque x mass-factor estimate", args.episodes, args.seed, args.law)
        return
    if args.validate:
        validate(None, "shipped: 10 ms low-pass", args.episodes, args.seed)
        for tp in (0.01, 0.02):
            validate(alpha_beta(tp, 0.01), f"alpha_beta tp={tp} tr=0.01", args.episodes, args.seed)
        return
    if args.low_pass:
        for t in (0.02, 0.04, 0.08):
            longer = functools.partial(ObservationFilterVecEnv, time_constant=t)
            probe(longer, f"low-pass {t * 1e3:g} ms", args.episodes, args.seed)
        return
    if args.observer_grid:
        for q, w, c, d in itertools.product((0.1, 0.3), (0.05, 0.1), (0.0, 0.005), (0.001, 0.003)):
            k = dict(x=0.1, q=q, v=0.1, w=w, c=c, d=d)
            probe(observer(**k), f"observer {k}", args.episodes, args.seed)
        return
    probes = [("shipped: 10 ms low-pass", None)]
    probes += [(f"alpha_beta tp={tp} tr=0.01", alpha_beta(tp, 0.01)) for tp in (0.01, 0.02, 0.04)]
    for k in (
        dict(x=1, q=1, v=1, w=1),
        dict(x=0.1, q=0.1, v=0.1, w=0.1),
        dict(x=0.1, q=0.1, v=0.1, w=0.1, d=0.01),
        dict(x=0.1, q=0.1, v=0.1, w=0.1, c=0.01, d=0.01),
    ):
        probes.append((f"observer {k}", observer(**k)))
    for label, estimator in probes:
        probe(estimator, label, args.episodes, args.seed)


if __name__ == "__main__":
    main()
