"""Warm start for an SB3 policy: DAgger from the analytic controller.

The analytic controller (`hopper_env.AnalyticPolicy`) labels every state the learner
visits; the learner's mean action is regressed onto those labels (Ross et al. 2011,
DAgger). The first iteration rolls out the controller itself; later ones roll out
the learner, so the data covers the states the learner's own mistakes lead to.
Optionally (`noise`) the controller's executed actions carry Gaussian noise (DART,
Laskey et al. 2017), so that its rollouts also show how it corrects a deviation, and
(`mix`) a share of the envs keeps rolling out the noisy controller after the first
iteration, so that the data keeps reaching the phases the learner does not reach yet
(a hop's flight and landing while the learner still falls in the launch). The
value function is then fitted to the discounted returns of the learner's rollouts
so that PPO's first updates start from a critic that matches the actor.

Observation normalisation: when the env is a `VecNormalize`, its running statistics
are updated by the rollouts (as in training) and the regression uses the final
statistics, so the policy and the saved `vecnormalize.pkl` agree.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.vec_env import VecNormalize

from hopper_env import AnalyticPolicy


@dataclass
class DaggerStats:
    iteration: int
    samples: int
    loss: float
    """mean squared action error (fractions of the torque limit) after the fit"""
    success: float
    """success rate of the episodes that ended during this iteration's rollout
    (iteration 0: the controller's; later: the learner's after the previous fit)"""
    episodes: int


def _raw_obs(venv: Any, obs: np.ndarray) -> np.ndarray:
    return venv.get_original_obs() if isinstance(venv, VecNormalize) else obs


def _normalize(venv: Any, raw: np.ndarray) -> np.ndarray:
    return venv.normalize_obs(raw) if isinstance(venv, VecNormalize) else raw


def rollout(
    model: Any,
    venv: Any,
    expert: AnalyticPolicy,
    steps: int,
    use_expert: np.ndarray,
    noise: np.ndarray,
    rng: np.random.Generator,
):
    """`steps` steps of every env, env i acting by the expert (plus Gaussian noise of
    std `noise[i]`) where `use_expert[i]`, else by the learner; returns raw
    observations, expert labels, rewards, dones, time-limit truncations, and the
    success rate and number of the learner's ended episodes (all the episodes when
    every env follows the expert)."""
    n = venv.num_envs
    obs = venv.reset()
    start = np.ones(n, bool)
    scored = use_expert if use_expert.all() else ~use_expert
    raws, labels, rewards, dones, truncs, successes = [], [], [], [], [], []
    for _ in range(steps):
        raw = _raw_obs(venv, obs)
        label, _ = expert.predict(raw, episode_start=start)
        action = np.clip(label + noise[:, None] * rng.standard_normal(label.shape), -1.0, 1.0)
        if not use_expert.all():
            learner, _ = model.predict(obs, deterministic=True)
            action = np.where(use_expert[:, None], action, learner)
        raws.append(raw.copy())
        labels.append(label.copy())
        obs, reward, done, infos = venv.step(action.astype(np.float32))
        rewards.append(venv.get_original_reward() if isinstance(venv, VecNormalize) else reward)
        dones.append(done.copy())
        truncs.append(np.array([info.get("TimeLimit.truncated", False) for info in infos]))
        ended = np.flatnonzero(done & scored)
        successes += [float(infos[i]["is_success"]) for i in ended if "is_success" in infos[i]]
        start = done
    success = float(np.mean(successes)) if successes else float("nan")
    return (
        np.stack(raws),
        np.stack(labels),
        np.stack(rewards),
        np.stack(dones),
        np.stack(truncs),
        success,
        len(successes),
    )


def _regress(
    params: list,
    predict: Any,
    x: Any,
    y: Any,
    epochs: int,
    batch: int,
    lr: float,
    seed: int,
    decay: bool,
    updates: int | None = None,
) -> None:
    """Minibatch Adam on the mean squared error of `predict(x)` against `y`: `epochs`
    passes over the data, or (`updates`) that many minibatch steps whatever the data's
    size (a precise fit needs a number of steps, not of passes)."""
    opt = torch.optim.Adam(params, lr=lr)
    gen = torch.Generator().manual_seed(seed)
    horizon = updates if updates is not None else epochs  # what the cosine decays over
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, horizon, eta_min=lr / 50) if decay else None

    def minibatch(idx: Any) -> None:
        loss = torch.mean((predict(x[idx]) - y[idx]) ** 2)
        opt.zero_grad()
        loss.backward()
        opt.step()

    if updates is not None:
        for _ in range(updates):
            minibatch(torch.randint(0, len(x), (batch,), generator=gen))
            if sched is not None:
                sched.step()
        return
    for _ in range(epochs):
        for idx in torch.randperm(len(x), generator=gen).split(batch):
            minibatch(idx)
        if sched is not None:
            sched.step()


def fit_actor(
    model: Any,
    obs: np.ndarray,
    labels: np.ndarray,
    epochs: int,
    batch: int,
    lr: float,
    updates: int | None = None,
) -> float:
    policy = model.policy
    params = list(policy.mlp_extractor.policy_net.parameters()) + list(policy.action_net.parameters())
    if not policy.share_features_extractor:
        params += list(policy.pi_features_extractor.parameters())
    x = torch.as_tensor(obs, dtype=torch.float32)
    y = torch.as_tensor(labels, dtype=torch.float32)

    def mean(o: Any) -> Any:
        return policy.get_distribution(o).distribution.mean

    # Cosine decay: the balanced state needs sub-N m accuracy near equilibrium.
    _regress(params, mean, x, y, epochs, batch, lr, seed=0, decay=True, updates=updates)
    with torch.no_grad():
        return float(torch.mean((torch.cat([mean(c) for c in x.split(65536)]) - y) ** 2))


def discounted_returns(
    rewards: np.ndarray, dones: np.ndarray, truncs: np.ndarray, gamma: float
) -> np.ndarray:
    """Reward-to-go per step (time, env). Where an episode is cut (time limit, or the
    end of the rollout) the tail is bootstrapped as the last reward held for ever,
    r / (1 − γ), as PPO bootstraps time-outs with its critic; a plain truncated sum
    would tell the critic that late states are worth little."""
    out = np.zeros_like(rewards, dtype=np.float64)
    nxt = rewards[-1] / (1.0 - gamma)
    for t in range(len(rewards) - 1, -1, -1):
        r = rewards[t]
        end = np.where(truncs[t], r / (1.0 - gamma), r)
        out[t] = np.where(dones[t], end, r + gamma * nxt)
        nxt = out[t]
    return out


def fit_critic(model: Any, obs: np.ndarray, targets: np.ndarray, epochs: int, batch: int, lr: float) -> None:
    policy = model.policy
    params = list(policy.mlp_extractor.value_net.parameters()) + list(policy.value_net.parameters())
    x = torch.as_tensor(obs, dtype=torch.float32)
    y = torch.as_tensor(targets, dtype=torch.float32)
    _regress(
        params, lambda o: policy.predict_values(o).squeeze(-1), x, y, epochs, batch, lr, seed=1, decay=False
    )


def dagger(
    model: Any,
    venv: Any,
    iterations: int = 8,
    steps: int = 1250,
    epochs: int = 20,
    batch: int = 4096,
    lr: float = 1e-3,
    noise: float | list[float] = 0.0,
    mix: float = 0.0,
    updates: int | None = None,
    first_updates: int | None = None,
    seed: int = 0,
    log: Any = print,
) -> list[DaggerStats]:
    """Warm-start `model` (an SB3 PPO) on `venv` (its training env) by DAgger.

    `noise`: std of the Gaussian noise on the expert's executed actions (fractions of the
    torque limit), one value or a list cycled over the envs; `mix`: share of the envs
    that follow the noisy expert after the first iteration; `updates` /
    `first_updates`: minibatch steps of each fit (of the first fit), instead of
    `epochs` passes over the data."""
    # The expert reads raw observations (`rollout` keeps them), so it is built from the
    # env under the normalisation.
    expert = AnalyticPolicy(venv.venv if isinstance(venv, VecNormalize) else venv)
    data_obs: list[np.ndarray] = []
    data_labels: list[np.ndarray] = []
    stats = []
    last = None
    n = venv.num_envs
    sigma = np.resize(np.atleast_1d(np.asarray(noise, dtype=np.float64)), n)
    follow = np.arange(n) >= n - round(mix * n)  # the last envs keep following the expert
    rng = np.random.default_rng(seed)
    for it in range(iterations):
        use_expert = np.ones(n, bool) if it == 0 else follow
        raw, labels, rewards, dones, truncs, success, episodes = rollout(
            model, venv, expert, steps, use_expert, sigma, rng
        )
        data_obs.append(raw.reshape(-1, raw.shape[-1]))
        data_labels.append(labels.reshape(-1, labels.shape[-1]))
        all_raw = np.concatenate(data_obs)
        k = first_updates if it == 0 and first_updates is not None else updates
        loss = fit_actor(model, _normalize(venv, all_raw), np.concatenate(data_labels), epochs, batch, lr, k)
        last = (raw, rewards, dones, truncs)
        stats.append(DaggerStats(it, len(all_raw), loss, success, episodes))
        log(
            f"dagger {it}: {len(all_raw)} samples, action mse {loss:.2e}, "
            f"rollout success {success:.2f} over {episodes} episodes"
        )
    # Critic: returns of the final learner rollout, in the units PPO trains on.
    assert last is not None
    raw, rewards, dones, truncs = last
    gamma = float(model.gamma)
    if isinstance(venv, VecNormalize) and venv.norm_reward:
        # VecNormalize.normalize_reward, kept in float64 (that one casts to float32)
        rewards = rewards / np.sqrt(venv.ret_rms.var + venv.epsilon)
        rewards = np.clip(rewards, -venv.clip_reward, venv.clip_reward)
    returns = discounted_returns(rewards, dones, truncs, gamma)
    fit_critic(
        model,
        _normalize(venv, raw.reshape(-1, raw.shape[-1])),
        returns.reshape(-1),
        epochs,
        batch,
        lr,
    )
    return stats
