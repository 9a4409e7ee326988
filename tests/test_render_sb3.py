"""Rendering (rgb_array, RecordVideo, vector frames) and the stable-baselines3 VecEnv adapter."""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import hopper_env
from hopper_env.envs import HopEnv


def test_rgb_array_frames_show_the_hopper() -> None:
    env = HopEnv(render_mode="rgb_array")
    env.reset(seed=0, options={"target": 0.5})
    frame = env.render()
    assert frame is not None and frame.shape == (400, 640, 3) and frame.dtype == np.uint8
    # the links are drawn in blue, the target marker in red, the contact force in orange
    blue = (frame[..., 2] > 150) & (frame[..., 0] < 80)
    red = (frame[..., 0] > 180) & (frame[..., 1] < 60) & (frame[..., 2] < 60)
    orange = (frame[..., 0] > 200) & (frame[..., 1] > 90) & (frame[..., 1] < 150) & (frame[..., 2] < 30)
    assert blue.sum() > 500 and red.sum() > 10 and orange.sum() > 10
    # the picture changes when the hopper moves
    for _ in range(60):
        env.step(np.array([1.0], np.float32))
    assert not np.array_equal(frame, env.render())


def test_record_video(tmp_path: Path) -> None:
    pytest.importorskip("moviepy")
    env = gym.wrappers.RecordVideo(
        gym.make("hopper_env/Balance-v0", render_mode="rgb_array", episode_length=0.2),
        str(tmp_path / "videos"),
        episode_trigger=lambda e: True,
    )
    env.reset(seed=0)
    done = False
    while not done:
        _, _, te, tr, _ = env.step(np.zeros(1, np.float32))
        done = te or tr
    env.close()
    assert list((tmp_path / "videos").glob("*.mp4")), "no video written"


def test_vector_render_returns_a_list_of_frames() -> None:
    venv = gym.make_vec(
        "hopper_env/Balance-v0",
        num_envs=3,
        vectorization_mode="vector_entry_point",
        render_mode="rgb_array",
    )
    venv.reset(seed=0)
    frames = venv.render()
    assert isinstance(frames, list) and len(frames) == 3
    assert all(f.shape == (400, 640, 3) for f in frames)


def test_sb3_vecenv_same_step_reset_and_infos() -> None:
    from hopper_env.sb3 import HopperVecEnv

    venv = HopperVecEnv("hopper_env/Balance-v0", 4, episode_length=0.1)
    venv.seed(11)
    obs = venv.reset()
    assert obs.shape == (4, 12)
    # same seeds as the Gymnasium vector env
    g = gym.make_vec(
        "hopper_env/Balance-v0",
        num_envs=4,
        vectorization_mode="vector_entry_point",
        episode_length=0.1,
    )
    g_obs, _ = g.reset(seed=11)
    np.testing.assert_array_equal(obs, g_obs)
    for _k in range(25):
        obs, rewards, dones, infos = venv.step(np.zeros((4, 1), np.float32))
        assert rewards.dtype == np.float32 and dones.dtype == bool and len(infos) == 4
    assert dones.all()
    for i in range(4):
        assert infos[i]["TimeLimit.truncated"] is True
        assert infos[i]["terminal_observation"].shape == (12,)
        assert "recovered" in infos[i]["episode_metrics"]
    # same-step reset: the returned obs start new episodes (foot back at the origin)
    assert np.allclose(obs[:, 0], 0.0)
    assert not np.array_equal(obs, np.stack([inf["terminal_observation"] for inf in infos]))


def test_sb3_trains_on_the_rust_batch() -> None:
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    from hopper_env.sb3 import HopperVecEnv

    venv = VecMonitor(HopperVecEnv("hopper_env/Balance-v0", 4, episode_length=0.2))
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=256)
    pol = hopper_env.AnalyticPolicy(venv)
    obs = venv.reset()
    a_model, _ = model.predict(obs, deterministic=True)
    a_analytic, _ = pol.predict(obs)
    assert a_model.shape == a_analytic.shape == (4, 1)


def test_residual_gate_vanishes_at_the_balanced_configuration() -> None:
    """The gate is (‖err‖ / W)² up to 1, ‖err‖ the balance error in a v1 observation:
    a gated residual barely moves the analytic controller's balance at rest."""
    pytest.importorskip("stable_baselines3")
    from hopper_env.envs.core import OBS_INDEX
    from hopper_env.sb3 import HopperVecEnv, ResidualVecEnv, residual_gate

    obs = np.zeros((3, 17), np.float32)
    obs[1, OBS_INDEX["q2_error"]] = 0.03
    obs[1, OBS_INDEX["q1dot"]] = 0.04  # ‖err‖ = 0.05
    obs[2, OBS_INDEX["q2dot"]] = 2.0
    np.testing.assert_allclose(residual_gate(obs, 0.1)[:, 0], [0.0, 0.25, 1.0], rtol=1e-6)
    np.testing.assert_array_equal(residual_gate(obs, 0.0), np.ones((3, 1)))

    def run(gate: float) -> float:
        """Largest departure from the plain controller over the 100 steps before the
        launch (balanced: the gate nearly closed) with the agent asking for 1 N m."""
        venv = ResidualVecEnv(HopperVecEnv("hopper_env/Hop-v1", 2), scale=0.1, gate=gate)
        plain = HopperVecEnv("hopper_env/Hop-v1", 2)
        base = hopper_env.AnalyticPolicy(plain)
        venv.seed(4)
        plain.seed(4)
        o, p = venv.reset(), plain.reset()
        worst = 0.0
        for _ in range(100):
            a, _ = base.predict(p)
            o, *_ = venv.step(np.full((2, 1), 0.05, np.float32))
            p, *_ = plain.step(a)
            worst = max(worst, float(np.abs(o - p)[:, :8].max()))
        return worst

    # Measured: 8e-5 gated, 0.066 ungated.
    assert run(0.3) < 1e-3 and run(0.0) > 1e-2
    with pytest.raises(ValueError, match="v1 observation"):
        ResidualVecEnv(HopperVecEnv("hopper_env/Hop-v0", 1), gate=0.3)
    for bad in (-0.1, float("nan")):
        with pytest.raises(ValueError, match="gate must be non-negative"):
            ResidualVecEnv(HopperVecEnv("hopper_env/Hop-v1", 1), gate=bad)


def test_residual_hold_steps_the_controller_k_periods_per_agent_step() -> None:
    """hold=4: one agent step is four control periods of the controller (a zero residual:
    exactly the controller), its reward their sum."""
    pytest.importorskip("stable_baselines3")
    from hopper_env.sb3 import HopperVecEnv, ResidualVecEnv

    held = ResidualVecEnv(HopperVecEnv("hopper_env/Balance-v1", 3), scale=0.1, hold=4)
    plain = HopperVecEnv("hopper_env/Balance-v1", 3)
    base = hopper_env.AnalyticPolicy(plain)
    held.seed(7)
    plain.seed(7)
    o, p = held.reset(), plain.reset()
    for _ in range(5):
        o, r, d, _ = held.step(np.zeros((3, 1), np.float32))
        total = np.zeros(3, np.float32)
        for _ in range(4):
            a, _ = base.predict(p)
            p, rp, _, _ = plain.step(a)
            total += rp
        np.testing.assert_array_equal(o, p)
        np.testing.assert_allclose(r, total, rtol=1e-6)
        assert not d.any()
    with pytest.raises(ValueError, match="hold must be at least 1"):
        ResidualVecEnv(HopperVecEnv("hopper_env/Balance-v1", 1), hold=0)


@pytest.mark.parametrize("window", [math.inf, 0.3])
def test_error_integral_sums_the_observed_balance_errors_per_episode(window: float) -> None:
    """ErrorIntegralVecEnv appends h Σ (q1_error, q2_error) over the episode so far
    (h the control period; with a window, only the steps whose balance error is below
    it), clipped to ±bound, restarting at zero with each episode; a finished episode's
    terminal observation carries its own final integral."""
    pytest.importorskip("stable_baselines3")
    from hopper_env.envs.core import OBS_INDEX
    from hopper_env.sb3 import ErrorIntegralVecEnv, HopperVecEnv

    cols = [OBS_INDEX["q1_error"], OBS_INDEX["q2_error"]]
    err = [OBS_INDEX[k] for k in ("q1_error", "q2_error", "q1dot", "q2dot")]
    wrapped = ErrorIntegralVecEnv(
        HopperVecEnv("hopper_env/Balance-v1", 3, control_rate=100), bound=0.05, window=window
    )

    def add(total: np.ndarray, obs: np.ndarray) -> np.ndarray:
        near = np.linalg.norm(obs[:, err], axis=1) < window
        return np.clip(total + 0.01 * obs[:, cols] * near[:, None], -0.05, 0.05)

    plain = HopperVecEnv("hopper_env/Balance-v1", 3, control_rate=100)
    assert wrapped.observation_space.shape == (18,)
    np.testing.assert_allclose(wrapped.observation_space.high[-2:], [0.05, 0.05])
    wrapped.seed(3)
    plain.seed(3)
    o, p = wrapped.reset(), plain.reset()
    np.testing.assert_array_equal(o[:, :16], p)
    np.testing.assert_array_equal(o[:, 16:], 0.0)
    total = np.zeros((3, 2))
    ended = clipped = skipped = 0
    for _ in range(300):  # zero torque: episodes fall and restart
        o, _, d, infos = wrapped.step(np.zeros((3, 1), np.float32))
        p, _, dp, pinfos = plain.step(np.zeros((3, 1), np.float32))
        np.testing.assert_array_equal(o[:, :16], p)
        np.testing.assert_array_equal(d, dp)
        for i in np.flatnonzero(d):
            final = infos[i]["terminal_observation"]
            expected = add(total[i : i + 1], pinfos[i]["terminal_observation"][None])[0]
            np.testing.assert_allclose(final[16:], expected, atol=1e-6)
            ended += 1
        skipped += int((np.linalg.norm(p[:, err], axis=1) >= window).sum())
        total = add(total, p)
        total[d] = 0.0
        clipped += int((np.abs(total) == 0.05).any())
        np.testing.assert_allclose(o[:, 16:], total, atol=1e-6)
    # Falling under zero torque winds an unconditional integral up to its bound; the
    # window leaves out the steps far from balance.
    assert ended > 0 and (clipped > 0 if window == math.inf else skipped > 0)
    with pytest.raises(ValueError, match="v1 observation"):
        ErrorIntegralVecEnv(HopperVecEnv("hopper_env/Balance-v0", 1))
    for bad in (0.0, -1.0, float("inf"), float("nan")):
        with pytest.raises(ValueError, match="bound must be positive"):
            ErrorIntegralVecEnv(HopperVecEnv("hopper_env/Balance-v1", 1), bound=bad)
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="window must be positive"):
            ErrorIntegralVecEnv(HopperVecEnv("hopper_env/Balance-v1", 1), window=bad)


def test_observation_filter_low_passes_the_measurements_per_episode() -> None:
    """ObservationFilterVecEnv: y ← y + α (o − y), α = 1 − exp(−h / T), on every measured
    component; contact, target, q1d and time pass unchanged; each episode's filter starts at
    its first observation; a finished episode's terminal observation is filtered too."""
    pytest.importorskip("stable_baselines3")
    from hopper_env.envs.core import OBS_INDEX
    from hopper_env.sb3 import HopperVecEnv, ObservationFilterVecEnv

    wrapped = ObservationFilterVecEnv(HopperVecEnv("hopper_env/Balance-v1", 3, control_rate=100), 0.02)
    plain = HopperVecEnv("hopper_env/Balance-v1", 3, control_rate=100)
    alpha = 1 - math.exp(-0.01 / 0.02)
    assert wrapped.alpha == pytest.approx(alpha, rel=1e-12)
    passed = [OBS_INDEX[k] for k in ("contact", "target", "q1d")]
    measured = [j for j in range(16) if j not in passed]
    wrapped.seed(5)
    plain.seed(5)
    y, p = wrapped.reset(), plain.reset()
    np.testing.assert_array_equal(y, p)
    ended = 0
    for _ in range(300):  # zero torque: episodes fall and restart
        o, _, d, infos = wrapped.step(np.zeros((3, 1), np.float32))
        p, _, dp, pinfos = plain.step(np.zeros((3, 1), np.float32))
        np.testing.assert_array_equal(d, dp)
        for i in np.flatnonzero(d):
            raw = pinfos[i]["terminal_observation"]
            final = infos[i]["terminal_observation"]
            np.testing.assert_allclose(final[measured], (y + alpha * (raw - y))[i, measured], atol=1e-6)
            ended += 1
        expected = (y + alpha * (p - y)).astype(np.float32)
        expected[:, passed] = p[:, passed]
        expected[d] = p[d]
        np.testing.assert_allclose(o, expected, atol=1e-6)
        y = o
    assert ended > 0
    for bad in (0.0, -1.0, float("inf"), float("nan")):
        with pytest.raises(ValueError, match="time_constant must be positive"):
            ObservationFilterVecEnv(HopperVecEnv("hopper_env/Balance-v1", 1), bad)


def test_observation_select_passes_only_the_named_columns() -> None:
    """ObservationSelectVecEnv: the named columns, in the order named (the error
    integrals by their names too), with the space's bounds and the terminal observations
    selected alike; names that are not columns, repeated or none are refused."""
    pytest.importorskip("stable_baselines3")
    from hopper_env.envs.core import OBS_INDEX
    from hopper_env.sb3 import INTEGRAL_NAMES, ErrorIntegralVecEnv, HopperVecEnv, ObservationSelectVecEnv

    def integral() -> ErrorIntegralVecEnv:
        return ErrorIntegralVecEnv(HopperVecEnv("hopper_env/Balance-v1", 3, control_rate=100))

    keep = ["q2_error", "X", "q2_error_integral", "q1dot"]
    cols = [OBS_INDEX["q2_error"], OBS_INDEX["X"], 17, OBS_INDEX["q1dot"]]
    full = integral()
    wrapped = ObservationSelectVecEnv(integral(), keep)
    assert full.obs_names[16:] == list(INTEGRAL_NAMES) and wrapped.obs_names == keep
    assert wrapped.observation_space.shape == (4,)
    np.testing.assert_array_equal(wrapped.observation_space.low, full.observation_space.low[cols])
    np.testing.assert_array_equal(wrapped.observation_space.high, full.observation_space.high[cols])
    wrapped.seed(7)
    full.seed(7)
    np.testing.assert_array_equal(wrapped.reset(), full.reset()[:, cols])
    ended = 0
    for _ in range(300):  # zero torque: episodes fall and restart
        o, r, d, infos = wrapped.step(np.zeros((3, 1), np.float32))
        p, rp, dp, pinfos = full.step(np.zeros((3, 1), np.float32))
        np.testing.assert_array_equal(o, p[:, cols])
        np.testing.assert_array_equal(r, rp)
        np.testing.assert_array_equal(d, dp)
        for i in np.flatnonzero(d):
            np.testing.assert_array_equal(
                infos[i]["terminal_observation"], pinfos[i]["terminal_observation"][cols]
            )
            ended += 1
    assert ended > 0
    for bad in (["q1_error_integral"], ["X", "X"], [], ["speed"]):
        env = HopperVecEnv("hopper_env/Balance-v1", 1) if bad == ["q1_error_integral"] else integral()
        with pytest.raises(ValueError, match="keep must name distinct columns"):
            ObservationSelectVecEnv(env, bad)
