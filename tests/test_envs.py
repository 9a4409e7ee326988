"""Gymnasium and stable-baselines3 conformance, determinism, autoreset, and the baseline policy."""

from __future__ import annotations

import copy
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import hopper_env
from hopper_env import AnalyticController, AnalyticPolicy
from hopper_env.envs import BalanceEnv, HopEnv

IDS = [
    "hopper_env/Balance-v0",
    "hopper_env/Balance-v1",
    "hopper_env/Hop-v0",
    "hopper_env/Hop-v1",
    "hopper_env/HopSequence-v0",
]
OBS_DIMS = {
    "hopper_env/Balance-v0": 12,
    "hopper_env/Balance-v1": 16,
    "hopper_env/Hop-v0": 12,
    "hopper_env/Hop-v1": 17,
    "hopper_env/HopSequence-v0": 18,
}


def make_vec(env_id: str, n: int, **kw):
    return gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kw)


# --- conformance ------------------------------------------------------------------------


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_check_env_without_warnings(env_id: str) -> None:
    env = gym.make(env_id).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=True)


@pytest.mark.parametrize("env_id", IDS)
def test_sb3_check_env(env_id: str) -> None:
    pytest.importorskip("stable_baselines3")  # not in the oldest-Gymnasium and RLlib venvs
    from stable_baselines3.common.env_checker import check_env as sb3_check

    env = gym.make(env_id).unwrapped  # an old version's id warns "out of date" (Gymnasium's convention)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check(env, warn=True)


@pytest.mark.parametrize("env_id", IDS)
def test_registration_and_native_vector_env(env_id: str) -> None:
    spec = gym.spec(env_id)
    assert spec.entry_point and spec.vector_entry_point
    venv = make_vec(env_id, 3)
    assert isinstance(venv, hopper_env.envs.HopperVectorEnv)  # no wrappers, no subprocesses
    assert venv.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    assert venv.single_action_space == gym.spaces.Box(-1, 1, (1,), np.float32)
    obs, _info = venv.reset(seed=0)
    assert obs.shape == (3, OBS_DIMS[env_id]) and obs.dtype == np.float32
    assert venv.observation_space.contains(obs)


# --- determinism ----------------------------------------------------------------------------


def rollout_vec(env_id: str, n: int, seed, steps: int, **kw) -> list[tuple]:
    venv = make_vec(env_id, n, **kw)
    obs, _ = venv.reset(seed=seed)
    rng = np.random.default_rng(1)
    out = [(obs,)]
    for _ in range(steps):
        a = rng.uniform(-0.3, 0.3, (n, 1)).astype(np.float32)
        obs, r, te, tr, _info = venv.step(a)
        out.append((obs, r, te, tr))
    return out


def test_vector_env_equals_single_envs_stepped_one_by_one() -> None:
    n, steps = 4, 400  # long enough for episodes to end (falls) and autoreset
    vec = rollout_vec("hopper_env/Balance-v0", n, 10, steps, velocity_perturbation=1.0)
    rng = np.random.default_rng(1)
    actions = [rng.uniform(-0.3, 0.3, (n, 1)).astype(np.float32) for _ in range(steps)]
    ended_any = False
    for i in range(n):
        env = BalanceEnv(velocity_perturbation=1.0)
        obs, _ = env.reset(seed=10 + i)
        assert np.array_equal(obs, vec[0][0][i])
        needs_reset = False
        for k in range(steps):
            if needs_reset:  # the vector env resets on this step (next-step autoreset)
                obs, _ = env.reset()
                r, te, tr = 0.0, False, False
                needs_reset = False
            else:
                obs, r, te, tr, _ = env.step(actions[k][i])
                needs_reset = te or tr
                ended_any |= needs_reset
            v_obs, v_r, v_te, v_tr = vec[k + 1]
            assert np.array_equal(obs, v_obs[i]), f"env {i} step {k}"
            assert (r, te, tr) == (v_r[i], v_te[i], v_tr[i])
    assert ended_any, "the rollout must cover an episode end and its autoreset"


def test_seeding_determinism() -> None:
    a = rollout_vec("hopper_env/Hop-v0", 3, 7, 50)
    b = rollout_vec("hopper_env/Hop-v0", 3, 7, 50)
    c = rollout_vec("hopper_env/Hop-v0", 3, 8, 50)
    assert all(np.array_equal(x[0], y[0]) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[0][0], c[0][0])  # different seeds draw different targets
    # per-env seeds
    venv = make_vec("hopper_env/Balance-v0", 3)
    obs, _ = venv.reset(seed=[5, None, 9])
    single = BalanceEnv()
    assert np.array_equal(obs[0], single.reset(seed=5)[0])
    assert np.array_equal(obs[2], single.reset(seed=9)[0])
    with pytest.raises(ValueError, match="expected 3 seeds"):
        venv.reset(seed=[1, 2])
    # batch size and thread count do not matter
    one = rollout_vec("hopper_env/Balance-v0", 8, 3, 60, num_threads=1)
    two = rollout_vec("hopper_env/Balance-v0", 8, 3, 60, num_threads=2)
    assert all(np.array_equal(x[0], y[0]) for x, y in zip(one, two, strict=True))


def test_autoreset_modes() -> None:
    kw = dict(episode_length=0.2)  # 50 steps at 250 Hz
    nxt = make_vec("hopper_env/Balance-v0", 2, **kw)
    same = make_vec("hopper_env/Balance-v0", 2, autoreset_mode=AutoresetMode.SAME_STEP, **kw)
    assert same.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    _o1, _ = nxt.reset(seed=0)
    _o2, _ = same.reset(seed=0)
    zero = np.zeros((2, 1), np.float32)
    for _ in range(49):
        nxt.step(zero)
        same.step(zero)
    last_n = nxt.step(zero)
    last_s = same.step(zero)
    assert last_n[3].all() and last_s[3].all(), "both truncate at 50 steps"
    # same-step: the next episode's first obs now, the final one in info
    assert last_s[4]["_final_obs"].all()
    np.testing.assert_array_equal(last_s[4]["final_obs"], last_n[0])
    assert last_s[4]["final_info"]["_episode_length"].all()
    assert "recovered" in last_n[4] and last_n[4]["_recovered"].all()
    # next-step: the following step resets with zero reward and no flags
    obs, r, te, tr, _ = nxt.step(np.ones((2, 1), np.float32))
    np.testing.assert_array_equal(obs, last_s[0])
    assert (r == 0).all() and not te.any() and not tr.any()


def test_pickle_and_deepcopy_of_single_env() -> None:
    env = HopEnv(hop_range=(0.4, 0.45), mu=(0.3, 0.5))
    env.reset(seed=3)
    for clone in (pickle.loads(pickle.dumps(env)), copy.deepcopy(env)):
        assert clone.config == env.config
        a, _ = clone.reset(seed=3)
        b, _ = HopEnv(hop_range=(0.4, 0.45), mu=(0.3, 0.5)).reset(seed=3)
        assert np.array_equal(a, b)


# --- rewards and episode ends ------------------------------------------------------------------


def test_reward_terms_sum_to_the_reward() -> None:
    for env_id in IDS:
        env = gym.make(env_id)
        env.reset(seed=1)
        for _ in range(100):
            _, r, te, tr, info = env.step(env.action_space.sample())
            terms = [info[k] for k in ("reward_alive", "reward_error", "reward_torque", "reward_terminal")]
            assert r == pytest.approx(sum(terms), rel=1e-12, abs=1e-12)
            if te or tr:
                break


def test_balance_reward_ranks_recoveries_above_falls() -> None:
    # The reward must agree with the success criterion: on the same 32 seeded starts the
    # analytic controller (which recovers) must out-score zero torque (which falls) in
    # every episode, and the recovery bonus must be paid exactly once, on the step where
    # `recovered` becomes true.
    returns = {}
    for name in ("analytic", "zero"):
        venv = make_vec("hopper_env/Balance-v0", 32)
        pol = AnalyticPolicy(venv)
        obs, _ = venv.reset(seed=7)
        ret, bonus, done = np.zeros(32), np.zeros(32), np.zeros(32, bool)
        start = np.ones(32, bool)
        while not done.all():
            a, _ = pol.predict(obs, episode_start=start)
            if name == "zero":
                a = np.zeros_like(a)
            obs, r, te, tr, info = venv.step(a)
            live = ~done
            ret[live] += r[live]
            bonus[live] += np.where(info["reward_terminal"] > 0, info["reward_terminal"], 0.0)[live]
            start = te | tr
            if "success" in info:
                ended = info["_success"] & live
                if name == "analytic":
                    ok = ended & info["success"]
                    assert np.all(bonus[ok] == 100.0), bonus[ok]
                done |= ended
        returns[name] = ret
    assert np.all(returns["analytic"] > returns["zero"]), (returns["analytic"], returns["zero"])


def test_each_termination_condition_fires() -> None:
    # Balance: pushing the knee flat out topples it.
    env = BalanceEnv()
    env.reset(seed=0)
    for _ in range(1000):
        _, _, te, tr, info = env.step(np.array([1.0], np.float32))
        if te or tr:
            break
    assert te and info["fell"] and not info["diverged"] and info["reward_terminal"] == -100.0
    # Hop: the analytic policy lands and rebalances: terminated with success.
    env = HopEnv()
    pol = AnalyticPolicy(env)
    obs, _ = env.reset(seed=0, options={"target": 0.5})
    while True:
        a, _ = pol.predict(obs)
        obs, _, te, tr, info = env.step(a)
        if te or tr:
            break
    assert te and info["success"] and not info["fell"] and info["reward_terminal"] > 90
    assert abs(info["hop_error"]) <= 0.03
    # Truncation at the time limit.
    env = BalanceEnv(episode_length=0.1, velocity_perturbation=0.0, angle_perturbation=0.0)
    env.reset(seed=0)
    steps = 0
    while True:
        steps += 1
        _, _, te, tr, info = env.step(np.zeros(1, np.float32))
        if te or tr:
            break
    assert tr and not te and steps == 25
    # Diverged: a start state driving the foot 500 m/s into the ground.
    start = np.array([0, 0, np.pi / 2, 0, 0, -500.0, 0, 0, 0])
    obs, _ = env.reset(seed=0, options={"state": start})
    _, _r, te, tr, info = env.step(np.zeros(1, np.float32))
    assert te and info["diverged"] and info["reward_terminal"] == -100.0


# --- Balance-v1 -----------------------------------------------------------------------------------


def noisy_observations(env_id: str, steps: int, options: dict) -> np.ndarray:
    """Observations (steps + 1, 3 envs, d) of 3 envs under seeded small random actions:
    the same episodes and noise draws for every version of a task."""
    venv = make_vec(env_id, 3, **options)
    rng = np.random.default_rng(4)
    obs, _ = venv.reset(seed=11)
    seq = [obs]
    for _ in range(steps):
        obs, *_ = venv.step(rng.uniform(-0.2, 0.2, (3, 1)).astype(np.float32))
        seq.append(obs)
    return np.array(seq)


def test_balance_v1_extends_v0_and_its_goal_components_are_exact() -> None:
    """v1's first 12 components are v0's, bit for bit, noise and all (the noise draws do
    not depend on the version); 12–15 are q1 − q1d, q2 − q2d, q1d and Ẋ of the true state
    when there is no noise."""
    noisy = dict(noise_pos=0.003, noise_vel=0.03, push_rate=1.0)
    v0, v1 = (
        noisy_observations(env_id, 300, noisy)
        for env_id in ("hopper_env/Balance-v0", "hopper_env/Balance-v1")
    )
    np.testing.assert_array_equal(v1[..., :12], v0)

    env = gym.make("hopper_env/Balance-v1").unwrapped
    obs, _ = env.reset(seed=3)
    for _ in range(40):
        obs, *_ = env.step(np.array([0.05], np.float32))
    s = env._task.state(0)  # true state (x, y, q1, q2, ẋ, ẏ, q̇1, q̇2, u)
    q2d = float(obs[11])
    q1d = hopper_env.balanced_q1(q2d)
    p = env._task.params
    c4, c5, c = p.m1 * p.lc1 + p.m2 * p.l1, p.m2 * p.lc2, p.m1 + p.m2
    xdot = -(c4 * np.sin(s[2]) * s[6] + c5 * np.sin(s[2] + s[3]) * (s[6] + s[7])) / c  # d/dt of eq 8
    expected = np.array([s[2] - q1d, s[3] - q2d, q1d, xdot], np.float32)
    np.testing.assert_allclose(obs[12:], expected, rtol=1e-6, atol=1e-6)


def test_analytic_policy_acts_identically_through_balance_v0_and_v1() -> None:
    """The controller reads components 0–8 and 11, which both versions share."""
    metrics = {}
    for env_id in ("hopper_env/Balance-v0", "hopper_env/Balance-v1"):
        venv = make_vec(env_id, 16)
        pol = AnalyticPolicy(venv)
        obs, _ = venv.reset(seed=77)
        returns = np.zeros(16)
        for _ in range(1250):  # one 5 s episode at 250 Hz
            a, _ = pol.predict(obs)
            obs, r, *_ = venv.step(a)
            returns += r
        metrics[env_id] = returns
    np.testing.assert_array_equal(metrics["hopper_env/Balance-v0"], metrics["hopper_env/Balance-v1"])
    with pytest.raises(ValueError, match=r"expected shape \(16,\)"):
        AnalyticPolicy(gym.make("hopper_env/Balance-v1")).predict(np.zeros(12, np.float32))


def test_versions_are_checked() -> None:
    from hopper_env._core import TaskBatch

    dims = [TaskBatch.observation_dim(t, v) for t in ("balance", "hop") for v in (0, 1)]
    assert dims == [12, 16, 12, 17]
    assert TaskBatch(2, "balance", version=1).obs_dim == 16
    assert TaskBatch(2, "hop", version=1).obs_dim == 17
    with pytest.raises(ValueError, match="hop has versions 0 to 1, got 2"):
        TaskBatch(1, "hop", version=2)
    with pytest.raises(ValueError, match="balance has versions 0 to 1, got 7"):
        TaskBatch.observation_dim("balance", 7)
    with pytest.raises(ValueError, match="task must be"):
        TaskBatch.observation_dim("jump", 0)
    with pytest.raises(ValueError, match="version"):
        TaskBatch(1, "balance", version=-1)


# --- Hop-v1 ---------------------------------------------------------------------------------------


def test_hop_v1_extends_v0_with_the_landing_errors_and_the_time() -> None:
    """v1's first 12 components are v0's bit for bit (noise and all); 12–15 are taken from
    the landing configuration (upright), 16 is the time since the episode began, and it
    restarts at 0 with each episode."""
    noisy = dict(noise_pos=0.003, noise_vel=0.03)
    v0, v1 = (noisy_observations(env_id, 200, noisy) for env_id in ("hopper_env/Hop-v0", "hopper_env/Hop-v1"))
    np.testing.assert_array_equal(v1[..., :12], v0)
    period = 1 / 250
    np.testing.assert_allclose(v1[:, 0, 16], np.arange(201) * period, rtol=1e-6)
    q1d = hopper_env.balanced_q1(0.0)
    np.testing.assert_allclose(v1[0, :, 14], q1d, rtol=1e-6)
    np.testing.assert_allclose(v1[..., 13], v1[..., 3], atol=1e-6)  # q2 − 0
    env = gym.make("hopper_env/Hop-v1").unwrapped
    env.reset(seed=0)
    for _ in range(5):
        obs, *_ = env.step(np.array([0.0], np.float32))
    assert obs[16] == pytest.approx(5 * period)
    obs, _ = env.reset()
    assert obs[16] == 0.0


def test_hop_v1_success_is_the_requested_hop() -> None:
    """The same hop (planned for 0.5 m) asked to land at 0.5 m and at 0.6 m: v0 counts
    both (rebalanced), v1 only the one within HOP_TOLERANCE of the request."""
    results = {}
    for env_id in ("hopper_env/Hop-v0", "hopper_env/Hop-v1"):
        venv = make_vec(env_id, 2)
        ctrl = AnalyticController(2, control_period=1 / 250, torque_limit=200.0)  # the task's
        ctrl.set_hop(0.5)
        obs, _ = venv.reset(seed=0, options={"target": np.array([0.5, 0.6])})
        out: list = [None, None]
        for _ in range(3000):
            tau = ctrl.act(obs[:, :8].astype(np.float64), obs[:, 8] > 0.5)
            obs, _, term, trunc, info = venv.step((tau / 200.0).reshape(2, 1).astype(np.float32))
            for i in np.flatnonzero(term | trunc):
                if out[i] is None:
                    out[i] = (bool(info["success"][i]), float(info["hop_error"][i]))
            if all(o is not None for o in out):
                break
        results[env_id] = out
    (ok0, e0), (ok1, e1) = results["hopper_env/Hop-v0"]
    assert ok0 and ok1 and e0 < 0.01 and e1 == pytest.approx(0.1, abs=0.01)
    assert [ok for ok, _ in results["hopper_env/Hop-v1"]] == [True, False]
    assert hopper_env.HOP_TOLERANCE == 0.03


# --- the analytic baseline ----------------------------------------------------------------------


def recovery_rate(venv, pol, seed: int) -> float:
    """Share of one batch of episodes (one per env, seeded from `seed`) that `pol` recovers."""
    n = venv.num_envs
    obs, _ = venv.reset(seed=seed)
    recovered = np.full(n, np.nan)
    start = np.ones(n, bool)
    while np.isnan(recovered).any():
        a, _ = pol.predict(obs, episode_start=start)
        obs, _, te, tr, info = venv.step(a)
        start = te | tr
        if "recovered" in info:
            fresh = info["_recovered"] & np.isnan(recovered)
            recovered[fresh] = info["recovered"][fresh]
    return float(recovered.mean())


def test_analytic_policy_recovers_balance_in_95_percent_of_200_episodes() -> None:
    venv = make_vec("hopper_env/Balance-v0", 200)
    rate = recovery_rate(venv, AnalyticPolicy(venv), seed=2026)
    assert rate >= 0.95, f"recovered {rate:.1%}"


def test_robust_analytic_policy_recovers_balance_on_a_heavier_robot() -> None:
    """Balance-v1 on a robot 20 % heavier than the model, 40 episodes: the paper's law
    settles off target (its gravity feed-forward is the model's), the mass-adaptive one
    recovers as at nominal (docs/balance_basin.txt)."""

    def recovered(robust: bool) -> float:
        venv = make_vec("hopper_env/Balance-v1", 40, mass_factor=1.2)
        return recovery_rate(venv, AnalyticPolicy(venv, robust=robust), seed=1000)

    assert recovered(False) <= 0.2
    assert recovered(True) >= 0.9


def test_robust_analytic_policy_recovers_from_larger_start_rates() -> None:
    """Balance-v1 with start rates of ±0.5 rad/s, 60 episodes: eq (13) folds the knee in
    about half of them (52 % recover); the robust controller's recovery layer, which
    takes gentler poles or searches for torques while eq (13)'s prediction would fall,
    recovers in 98 % (200 episodes in docs/balance_basin.txt: 54 and 99 %)."""

    def recovered(robust: bool) -> float:
        venv = make_vec("hopper_env/Balance-v1", 60, velocity_perturbation=0.5)
        return recovery_rate(venv, AnalyticPolicy(venv, robust=robust), seed=1000)

    paper, robust = recovered(False), recovered(True)
    assert paper <= 0.65, paper
    assert robust >= 0.9 and robust - paper >= 0.3, (paper, robust)


def test_mass_factor_range_draws_one_factor_for_every_link_per_episode() -> None:
    """`mass_factor=(lo, hi)` scales m1, m2 and I2 by one factor per episode; a fixed
    factor draws nothing, so its episodes start where the default's do (but for the
    heavier robot's deeper resting penetration, y)."""
    from hopper_env._core import Params, TaskBatch

    nominal = Params()
    tb = TaskBatch(1, "hop", {"mass_factor": [0.8, 1.2]}, version=1)
    obs = np.zeros((1, tb.obs_dim), np.float32)
    factors = []
    for seed in range(20):
        tb.reset(0, obs, seed=seed)
        p = tb.episode_params(0)
        f = p.m1 / nominal.m1
        assert p.m2 / nominal.m2 == pytest.approx(f, rel=1e-12)
        assert p.i2 / nominal.i2 == pytest.approx(f, rel=1e-12)
        factors.append(f)
    assert 0.8 <= min(factors) < 0.9 and 1.1 < max(factors) < 1.2
    assert tb.config()["mass_factor"] == (0.8, 1.2)

    fixed = TaskBatch(1, "balance", {"mass_factor": 1.2}, version=1)
    default = TaskBatch(1, "balance", version=1)
    a, b = np.zeros((1, 16), np.float32), np.zeros((1, 16), np.float32)
    fixed.reset(0, a, seed=3)
    default.reset(0, b, seed=3)
    assert a[0, 1] < b[0, 1] < 0
    a[0, 1] = b[0, 1]
    np.testing.assert_array_equal(a, b)
    assert fixed.episode_params(0).m1 == pytest.approx(1.2 * nominal.m1, rel=1e-12)


def test_robust_analytic_policy_hops_on_a_heavier_robot() -> None:
    """Hop-v0 on a robot 20 % heavier than the model: the paper's controller falls, the
    robust one (mass identified before the launch, friction-robust plan, flight
    re-planned at lift-off) lands and rebalances within 3 cm. Whole grid:
    docs/robust_study.txt."""

    def hop(robust: bool) -> dict:
        env = gym.make("hopper_env/Hop-v0", mass_factor=1.2)
        pol = AnalyticPolicy(env, robust=robust)
        obs, _ = env.reset(seed=0, options={"target": 0.5})
        while True:
            a, _ = pol.predict(obs)
            obs, _, te, tr, info = env.step(a)
            if te or tr:
                return info

    paper = hop(False)
    assert paper["fell"] and not paper["success"]
    robust = hop(True)
    assert robust["success"] and not robust["fell"]
    assert abs(robust["hop_error"]) <= 0.03, robust["hop_error"]
    assert AnalyticController(1, robust=True).robust and not AnalyticController(1).robust


def test_robust_analytic_policy_probes_friction_and_lands_on_low_friction() -> None:
    """Hop-v0 at µ = 0.2 (half the model's) with a robot 20 % heavier: the robust plan,
    made for µ 0.3-0.8, falls after landing unless the controller probes the friction
    before the launch and re-plans for the lowest bracket (docs/model.md §5.6); with the
    probe the 0.3 m hop lands within 3 cm. Whole grid: docs/robust_study.txt."""
    from hopper_env import AnalyticController

    env = gym.make("hopper_env/Hop-v0", mu=0.2, mass_factor=1.2)
    pol = AnalyticPolicy(env, robust=True)
    obs, _ = env.reset(seed=0, options={"target": 0.3})
    while True:
        a, _ = pol.predict(obs)
        obs, _, te, tr, info = env.step(a)
        if te or tr:
            break
    assert info["success"] and not info["fell"], info
    assert abs(info["hop_error"]) <= 0.03, info["hop_error"]
    assert isinstance(AnalyticController(1, robust=True), AnalyticController)


def test_analytic_policy_predict_signature() -> None:
    env = gym.make("hopper_env/Balance-v0")
    pol = AnalyticPolicy(env)
    obs, _ = env.reset(seed=0)
    a, state = pol.predict(obs)
    assert a.shape == (1,) and a.dtype == np.float32 and state is None
    batch, _ = pol.predict(np.stack([obs, obs]), episode_start=np.array([True, True]))
    assert batch.shape == (2, 1)
    with pytest.raises(ValueError, match="expected shape"):
        pol.predict(np.zeros(5))
    with pytest.raises(TypeError, match="not a hopper_env environment"):
        AnalyticPolicy(gym.make("CartPole-v1"))


# --- bad input ------------------------------------------------------------------------------------


def test_bad_input_gets_clear_errors() -> None:
    env = BalanceEnv()
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros(1, np.float32))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"expected shape \(1, 1\)"):
        env.step(np.zeros(3, np.float32))
    with pytest.raises(ValueError, match="action of env 0 is not finite"):
        env.step(np.array([np.nan], np.float32))
    with pytest.raises(ValueError, match="not finite"):
        env.step(np.array([np.inf], np.float32))
    with pytest.raises(
        TypeError, match=r"BalanceEnv.__init__\(\) got an unexpected keyword argument 'frobnicate'"
    ):
        BalanceEnv(frobnicate=1)
    with pytest.raises(ValueError, match="`torque_limit`"):
        BalanceEnv(torque_limit=-5.0)
    with pytest.raises(ValueError, match="`mu`"):
        BalanceEnv(mu=(0.8, 0.2))
    with pytest.raises(TypeError, match=r"mu must be a number or a \(low, high\) pair"):
        BalanceEnv(mu=[0.2, 0.5, 0.8])
    # A two-element list (as a YAML or JSON config gives) is the same range as a tuple.
    assert BalanceEnv(mu=[0.2, 0.5]).unwrapped.config["mu"] == (0.2, 0.5)
    with pytest.raises(ValueError, match="control_rate"):
        BalanceEnv(control_rate=333.0)
    with pytest.raises(ValueError, match="not a valid target"):
        BalanceEnv().reset(options={"target": 99.0})
    with pytest.raises(TypeError, match="unknown reset options"):
        env.reset(options={"bogus": 1})
    venv = make_vec("hopper_env/Hop-v0", 3)
    with pytest.raises(gym.error.ResetNeeded):
        venv.step(np.zeros((3, 1), np.float32))
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=r"expected shape \(3, 1\)"):
        venv.step(np.zeros((2, 1), np.float32))
    bad = np.zeros((3, 1), np.float32)
    bad[1] = np.nan
    with pytest.raises(ValueError, match="action of env 1 is not finite"):
        venv.step(bad)


def test_a_diverging_env_does_not_corrupt_the_others() -> None:
    n = 4
    start = np.tile([0, -6.98629e-4, np.pi / 2, 0, 0, 0, 0, 0, 0], (n, 1))
    start[2, 5] = -500.0  # env 2 hits the ground at 500 m/s
    venv = make_vec("hopper_env/Balance-v0", n)
    ref = make_vec("hopper_env/Balance-v0", n)
    obs, _ = venv.reset(seed=4, options={"state": start})
    clean = start.copy()
    clean[2, 5] = 0.0
    ref.reset(seed=4, options={"state": clean})
    a = np.full((n, 1), 0.05, np.float32)
    obs, _r, te, _tr, info = venv.step(a)
    ref_obs, *_ = ref.step(a)
    assert info["diverged"].tolist() == [False, False, True, False]
    assert te[2] and info["_diverged"].all()
    for i in (0, 1, 3):
        assert np.array_equal(obs[i], ref_obs[i])
        assert np.isfinite(obs[i]).all()


# --- HopSequence-v0 --------------------------------------------------------------------------------


def run_episode(env, policy, options: dict, seed: int = 0) -> tuple[np.ndarray, np.ndarray, dict]:
    """Observations and rewards of one episode of `policy`, and the last step's info."""
    obs, _ = env.reset(seed=seed, options=options)
    policy.reset()
    seen, rewards = [obs], []
    while True:
        action, _ = policy.predict(obs)
        obs, r, term, trunc, info = env.step(action)
        seen.append(obs)
        rewards.append(r)
        if term or trunc:
            return np.array(seen), np.array(rewards), info


def test_hop_sequence_of_one_hop_is_hop_v1() -> None:
    """A sequence of one hop is Hop-v1's episode bit for bit (observation 0–16, rewards,
    metrics), component 17 (the next hop) being 0: a Hop-v1 policy runs in HopSequence
    unchanged."""
    hop = gym.make("hopper_env/Hop-v1").unwrapped
    seq = gym.make("hopper_env/HopSequence-v0").unwrapped
    obs1, r1, info1 = run_episode(hop, AnalyticPolicy(hop), {"target": 0.5})
    obs2, r2, info2 = run_episode(seq, AnalyticPolicy(seq), {"targets": [0.5]})
    np.testing.assert_array_equal(obs2[:, :17], obs1)
    assert (obs2[:, 17] == 0).all()
    np.testing.assert_array_equal(r2, r1)
    assert info2.pop("hops_done") == 1.0 and info1 == info2 and info1["success"]


def test_hop_sequence_through_the_env_with_the_analytic_policy() -> None:
    """Three hops back to back: each lands within 3 cm of its length, the whole distance is
    their sum, and the observation restarts x, target and time at each hop (the policy
    plans each hop as it begins). A snapshot taken where the second hop begins continues
    to the same end."""
    env = gym.make("hopper_env/HopSequence-v0").unwrapped
    policy = AnalyticPolicy(env)
    obs, _ = env.reset(seed=0, options={"targets": [0.5, 0.3, 0.7]})
    seen, snapshot = [obs], None
    while True:
        obs, _r, term, trunc, info = env.step(policy.predict(obs)[0])
        seen.append(obs)
        if snapshot is None and obs[16] == 0.0:
            snapshot, at = env.get_snapshot(), obs
        if term or trunc:
            break
    obs = np.array(seen)
    requested, landed = env.hop_results()
    assert requested == [0.5, 0.3, 0.7] and len(landed) == 3
    errors = np.abs(np.array(landed) - requested)
    assert (errors < hopper_env.HOP_TOLERANCE).all(), landed
    assert info["success"] and info["hops_done"] == 3.0 and not info["fell"]
    assert info["hop_length"] == pytest.approx(sum(landed), abs=1e-12)
    assert info["hop_error"] == pytest.approx(errors.max(), abs=1e-12)
    # Where a hop begins: its target, x from its start, time 0, and the next hop's length.
    starts = np.flatnonzero(obs[:, 16] == 0.0)
    assert len(starts) == 3
    np.testing.assert_array_equal(obs[starts, 11], np.float32([0.5, 0.3, 0.7]))
    np.testing.assert_array_equal(obs[starts, 17], np.float32([0.3, 0.7, 0.0]))
    assert (obs[starts, 0] == 0.0).all()
    env.set_snapshot(snapshot)
    fresh = AnalyticPolicy(env)
    o, again = at, None
    while again is None:
        o, _r, term, trunc, last = env.step(fresh.predict(o)[0])
        again = last if term or trunc else None
    assert again == info and env.hop_results() == (requested, landed)


def test_hop_sequence_reset_options_are_checked() -> None:
    env = gym.make("hopper_env/HopSequence-v0").unwrapped
    env.reset(seed=2, options={"targets": [0.4, 0.5]})
    before = env.get_snapshot()
    for options, exc, match in (
        ({"targets": []}, ValueError, r"expected 1 to 16 hop lengths"),
        ({"targets": [0.5] * 17}, ValueError, r"expected 1 to 16 hop lengths"),
        ({"targets": [0.5, 2.5]}, ValueError, r"options\['targets'\]\[1\] = 2.5 is not a valid target"),
        ({"target": 0.5}, TypeError, r"unknown reset options: \['target'\]"),
    ):
        with pytest.raises(exc, match=match):
            env.reset(seed=3, options=options)
    assert env.get_snapshot() == before  # nothing changed
    with pytest.raises(ValueError, match="hops"):
        gym.make("hopper_env/Hop-v1", hops=2)
    with pytest.raises(ValueError, match="hops"):
        gym.make("hopper_env/HopSequence-v0", hops=2.5)
    venv = make_vec("hopper_env/HopSequence-v0", 2, hops=4)
    obs, _ = venv.reset(seed=1, options={"targets": [[0.3, 0.4], [0.5, 0.6]]})
    np.testing.assert_array_equal(obs[:, 11], np.float32([0.3, 0.5]))
    np.testing.assert_array_equal(obs[:, 17], np.float32([0.4, 0.6]))
