"""The phase-gated residual on the robust hop controller and its random search
(`hopper_env.sb3.phase_features`, `ResidualVecEnv(phase=True)`, `training.hop_search`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

import hopper_env

pytest.importorskip("stable_baselines3")


def test_phase_features_fill_the_block_of_the_current_phase() -> None:
    from hopper_env.sb3 import RESIDUAL_PHASES, phase_features, residual_scale

    obs = np.arange(8, dtype=np.float32).reshape(4, 2) + 1
    f = phase_features(obs, ["balance", "launch", "flight", "landing"])
    assert f.shape == (4, len(RESIDUAL_PHASES) * 3) and f.dtype == np.float32
    blocks = f.reshape(4, 3, 3)
    np.testing.assert_array_equal(blocks[0], 0.0)  # no residual while balancing
    for row, k in ((1, 0), (2, 1), (3, 2)):
        np.testing.assert_array_equal(blocks[row, k], [*obs[row], 1.0])
        np.testing.assert_array_equal(np.delete(blocks[row], k, axis=0), 0.0)
    # The gate closes only in the landing: at a balanced rest (zero balance error) the
    # launch starts there too and must not be gated off.
    rest = np.zeros((2, 17), np.float32)
    np.testing.assert_array_equal(
        residual_scale(rest, 0.1, 0.3, ["launch", "landing"])[:, 0], np.float32([0.1, 0.0])
    )
    np.testing.assert_array_equal(residual_scale(rest, 0.1, 0.3)[:, 0], [0.0, 0.0])


def test_phase_residual_at_zero_is_the_robust_controller() -> None:
    """A zero residual with phase features hops exactly as AnalyticPolicy(robust=True)
    alone, the agent sees only its phase's block, and a final observation comes in the
    agent's form."""
    from hopper_env.sb3 import HopperVecEnv, ResidualVecEnv

    venv = ResidualVecEnv(HopperVecEnv("hopper_env/Hop-v1", 2), 0.05, robust=True, gate=0.3, phase=True)
    plain = HopperVecEnv("hopper_env/Hop-v1", 2)
    base = hopper_env.AnalyticPolicy(plain, robust=True)
    assert venv.observation_space.shape == (3 * 18,)
    for v in (venv, plain):
        v.seed(5)
        v.set_options([{"target": 0.3}, {"target": 0.3}])
    o, p = venv.reset(), plain.reset()
    start = np.ones(2, bool)
    seen = set()
    for _ in range(3000):
        blocks = o.reshape(2, 3, 18)
        filled = blocks[:, :, -1].sum(axis=1)
        assert set(filled) <= {0.0, 1.0}
        for i in np.flatnonzero(filled):
            k = int(np.argmax(blocks[i, :, -1]))
            np.testing.assert_array_equal(blocks[i, k, :17], p[i])
            seen.add(k)
        a, _ = base.predict(p, episode_start=start)
        o, _, d, info = venv.step(np.zeros((2, 1), np.float32))
        p, _, dp, info_p = plain.step(a)
        start = dp
        np.testing.assert_array_equal(d, dp)
        if d.any():
            i = int(np.flatnonzero(d)[0])
            assert info[i]["terminal_observation"].shape == (54,)
            assert info[i]["episode_metrics"] == info_p[i]["episode_metrics"]
            assert info[i]["episode_metrics"]["success"]
            break
    assert d.any() and seen == {0, 1, 2}  # launch, flight and landing all came


def test_hop_score_orders_falls_failures_and_precise_hops() -> None:
    from training.hop_search import hop_score

    assert hop_score({"fell": True, "success": False, "hop_error": 0.5}) == -1.0
    assert hop_score({"fell": False, "success": False, "hop_error": 0.01}) == 0.0
    assert hop_score({"fell": False, "success": True, "hop_error": 0.0}) == 1.0
    assert hop_score({"fell": False, "success": True, "hop_error": 0.015}) == pytest.approx(0.75)


def test_hop_search_runs_and_its_checkpoints_act_as_searched(tmp_path: Path) -> None:
    """One tiny update end to end; the exported linear actor on the raw phase features
    equals θ on the standardised ones; compare.Trained runs a checkpoint as a phase
    residual on the robust controller, and the zero residual (best/ before selection)
    scores exactly as that controller."""
    import torch

    from training import checkpoints, compare, hop_search

    run = hop_search.main(
        [
            *("--run-name", "tiny", "--run-dir", str(tmp_path), "--updates", "1"),
            *("--n-delta", "1", "--n-top", "1", "--lengths", "0.3", "--threads", "1"),
            *("--phases", "landing"),  # the shipped recipe's (make train-hop-landing)
        ]
    )
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    assert cfg["args"]["residual_phase"] and cfg["args"]["residual_base"] == "robust"
    curve = __import__("json").loads((run / "curve.json").read_text())
    assert len(curve) == 1 and {"candidates_mean", "current", "base"} <= set(curve[0])
    [ckpt] = checkpoints.in_run(run)
    trained = compare.Trained(ckpt)
    assert trained.residual_phase and trained.residual_robust and not trained.norm.exists()

    # The export's arithmetic: θ · standardise(F) == raw_weights(θ) · F.
    stats = np.load(run / "feature_stats.npy")
    env = hop_search.HopSearchVecEnv(1, 0.05, 0.3, stats, (0.3,))
    rng = np.random.default_rng(0)
    theta = rng.standard_normal(env.observation_space.shape[0])
    from hopper_env.sb3 import phase_features

    raw = phase_features(
        rng.standard_normal((6, 17)), ["launch", "flight", "landing", "balance", "launch", "flight"]
    )
    np.testing.assert_allclose(
        env.standardise(raw) @ theta, raw @ env.raw_weights(theta), rtol=1e-5, atol=1e-5
    )
    # A residual searched in the landing only: θ has that phase's block alone, and the
    # exported weights are zero in the launch and the flight.
    landing = hop_search.HopSearchVecEnv(1, 0.05, 0.3, stats, (0.3,), ("landing",))
    theta = rng.standard_normal(landing.observation_space.shape[0])
    assert theta.shape == (len(hop_search.FEATURES) + 1,)
    np.testing.assert_allclose(
        landing.standardise(raw) @ theta, raw @ landing.raw_weights(theta), rtol=1e-5, atol=1e-5
    )
    np.testing.assert_array_equal((landing.standardise(raw) @ theta)[[0, 1, 3, 4, 5]], 0.0)
    assert np.all(landing.raw_weights(theta).reshape(3, 18)[:2] == 0)
    with pytest.raises(ValueError, match="phases"):
        hop_search.HopSearchVecEnv(1, 0.05, 0.3, stats, (0.3,), ("stance",))
    w = trained.model.policy.action_net.weight.detach().numpy()[0]
    assert w.shape == (54,) and np.abs(w[36:]).sum() > 0 and np.all(w[:36] == 0)
    assert torch.all(trained.model.policy.action_net.bias == 0)

    cond = compare.Condition("nominal", "nominal", {})
    zero = compare.evaluate(
        compare.Trained(run / "best" / "model.zip"), "hop", cond, 2, 1000, hop_lengths=[0.3]
    )
    robust = compare.evaluate(compare.Analytic(robust=True), "hop", cond, 2, 1000, hop_lengths=[0.3])
    for k in ("success", "hop_error", "energy_used"):
        np.testing.assert_array_equal(zero[k], robust[k])
    assert zero["success"].all()


def test_train_runs_a_phase_residual_and_compare_rebuilds_it(tmp_path: Path) -> None:
    """`training.train --residual-phase`: PPO trains the phase-gated residual (without
    normalisation, refused otherwise) and compare.Trained runs it the same way."""
    from training import compare, train

    common = [
        *("--algo", "ppo", "--env", "hopper_env/Hop-v1", "--run-dir", str(tmp_path)),
        *("--residual", "0.05", "--residual-base", "robust", "--residual-phase"),
        *("--total-timesteps", "256", "--n-envs", "2", "--eval-freq", "128", "--eval-episodes", "1"),
        *("--no-progress-bar", "--threads", "1", "--hp", "n_steps=128", "--hp", "batch_size=64"),
        *("--hp", "n_epochs=1", "--hp", "env_kwargs={hop_range: 0.3}", "--hp", "dagger=null"),
        *("--hp", "policy_kwargs=dict(net_arch=dict(pi=[], vf=[16]))"),
    ]
    with pytest.raises(SystemExit, match="trains without observation normalisation"):
        train.main(common)
    run = train.main([*common, "--hp", "normalize=false"])
    trained = compare.Trained(run / "final_model.zip")
    assert trained.residual_phase and trained.model.observation_space.shape == (54,)
    cond = compare.Condition("nominal", "nominal", {})
    m = compare.evaluate(trained, "hop", cond, 1, 1000, hop_lengths=[0.3])
    assert np.isfinite(m["episode_length"]).all()


def test_compare_refuses_a_phase_residual_with_normalisation(tmp_path: Path) -> None:
    """compare.Trained builds a phase residual's features from the raw observation, so
    statistics beside such a model (of features it never sees) are an error, not ignored."""
    from hopper_env.sb3 import HopperVecEnv
    from training import compare, hop_search

    hop_search.export(np.zeros(54), 0.05, 0.3, tmp_path / "best" / "model.zip")
    cfg = {
        "args": {"algo": "ppo", "env": "hopper_env/Hop-v1", "residual": 0.05, "residual_phase": True},
        "hyperparams": {},
    }
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(cfg))
    (tmp_path / "best" / "vecnormalize.pkl").write_bytes(b"")
    trained = compare.Trained(tmp_path / "best" / "model.zip")
    with pytest.raises(ValueError, match="trained without normalisation"):
        trained.bind(HopperVecEnv("hopper_env/Hop-v1", 1))
