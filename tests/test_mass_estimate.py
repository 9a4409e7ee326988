"""The mass-factor estimate (`MassEstimates`, the robust controller's) through the
Python API, and `MassAdaptVecEnv`, which scales a policy's torque by it."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

import hopper_env
from hopper_env import MassEstimates, Params, Simulator
from hopper_env.sb3 import HopperVecEnv, MassAdaptVecEnv

PERIOD = 4e-3


def heavier(f: float) -> Params:
    """The paper's robot with every mass and inertia times `f`."""
    p = Params()
    return Params(m1=f * p.m1, m2=f * p.m2, i2=f * p.i2)


def sine_history(sim: Simulator, est: MassEstimates, steps: int = 100) -> None:
    """A 30 N m torque sine, each torque held for one period and fed to `est`."""
    substeps = round(PERIOD / sim.dt)
    for k in range(steps):
        tau = np.full(len(sim), 30.0 * np.sin(0.2 * k))
        sim.step(tau, substeps)
        est.update(sim.get_state(), tau, tau, PERIOD)


def test_identifies_the_mass_factor_of_each_robot() -> None:
    """On robots ×0.8, ×1 and ×1.2 the model's mass, a torque history identifies each
    factor within 1 % (as the core's unit test); a restart forgets it (1 again), and only
    where the mask says."""
    factors = np.array([0.8, 1.0, 1.2])
    sim = Simulator(3)
    for i, f in enumerate(factors):
        sim.set_params(heavier(f), [i])
    sim.set_state(np.tile(hopper_env.rest_state(0.0), (3, 1)))
    est = MassEstimates(3)
    assert len(est) == 3 and np.array_equal(est.factors(), np.ones(3))
    est.restart(sim.get_state())
    sine_history(sim, est)
    np.testing.assert_allclose(est.factors(), factors, rtol=0.01)
    identified = est.factors()
    est.restart(sim.get_state()[:, :8], np.array([True, False, False]))
    assert est.factors()[0] == 1.0 and np.array_equal(est.factors()[1:], identified[1:])


def test_snapshot_pickle_and_deepcopy_continue_bit_identically() -> None:
    """A copy (pickle, deepcopy or set_snapshot) holds the sums and the last observation:
    fed the same periods it gives the same estimates to the bit; bad bytes and a size
    mismatch are refused and change nothing."""
    sim = Simulator(2, heavier(1.2))
    sim.set_state(np.tile(hopper_env.rest_state(0.0), (2, 1)))
    est = MassEstimates(2, prior=0.02, limit=1.5)
    est.restart(sim.get_state())
    sine_history(sim, est, 30)
    copies = [pickle.loads(pickle.dumps(est)), copy.deepcopy(est), MassEstimates(2)]
    copies[2].set_snapshot(est.get_snapshot())
    state = sim.get_state()
    for c in [est, *copies]:
        sim.set_state(state)
        sine_history(sim, c, 30)
    for c in copies:
        np.testing.assert_array_equal(c.factors(), est.factors())
    before = copies[2].factors()
    for bad, message in (
        (b"nonsense", "not a hopper_env snapshot"),
        (MassEstimates(3).get_snapshot(), "holds 3 estimates, this batch has 2"),
        (sim.get_snapshot(), "another kind"),
        (est.get_snapshot()[:-3], "corrupt"),
    ):
        with pytest.raises(ValueError, match=message):
            copies[2].set_snapshot(bad)
        np.testing.assert_array_equal(copies[2].factors(), before)


def test_prior_and_limit() -> None:
    """`prior` weighs f = 1 against the data (a heavy prior barely moves); `limit`
    bounds the estimate."""
    sim = Simulator(1, heavier(1.2))
    sim.set_state(hopper_env.rest_state(0.0)[None])
    stiff, bounded = MassEstimates(1, prior=1e3), MassEstimates(1, limit=1.1)
    for est in (stiff, bounded):
        est.restart(sim.get_state())
    substeps = round(PERIOD / sim.dt)
    for k in range(100):
        tau = np.full(1, 30.0 * np.sin(0.2 * k))
        sim.step(tau, substeps)
        for est in (stiff, bounded):
            est.update(sim.get_state(), tau, tau, PERIOD)
    assert 1.0 < stiff.factors()[0] < 1.01
    assert bounded.factors()[0] == pytest.approx(1.1)


def test_bad_input_is_refused_and_changes_nothing() -> None:
    sim = Simulator(2, heavier(1.2))
    sim.set_state(np.tile(hopper_env.rest_state(0.0), (2, 1)))
    est = MassEstimates(2)
    est.restart(sim.get_state())
    sine_history(sim, est, 50)
    before = est.factors()
    s, tau = sim.get_state(), np.full(2, 10.0)
    bad_calls = [
        (
            ValueError,
            r"states: expected shape \(2, 8\) or \(2, 9\)",
            lambda: est.update(s[:1], tau, tau, PERIOD),
        ),
        (TypeError, "dtype float64", lambda: est.update(s.astype(np.float32), tau, tau, PERIOD)),
        (
            ValueError,
            "state of system 1 is not finite",
            lambda: est.update(np.where([[0], [1]], np.nan, s), tau, tau, PERIOD),
        ),
        (ValueError, r"tau: expected shape \(2,\)", lambda: est.update(s, tau[:1], tau, PERIOD)),
        (
            ValueError,
            "z of system 0 is not finite",
            lambda: est.update(s, tau, np.array([np.inf, 0.0]), PERIOD),
        ),
        (ValueError, "period must be positive", lambda: est.update(s, tau, tau, 0.0)),
        (ValueError, r"mask: expected shape \(2,\)", lambda: est.restart(s, np.ones(3, bool))),
        (TypeError, "dtype bool", lambda: est.restart(s, np.ones(2))),
    ]
    for error, message, call in bad_calls:
        with pytest.raises(error, match=message):
            call()
        assert np.array_equal(est.factors(), before)
    for kwargs, message in (
        ({"prior": 0.0}, "prior must be positive"),
        ({"prior": np.nan}, "prior must be positive"),
        ({"limit": 0.5}, "limit must be finite and at least 1"),
        ({"params": Params(), "limit": np.inf}, "limit must be finite"),
    ):
        with pytest.raises(ValueError, match=message):
            MassEstimates(2, **kwargs)
    with pytest.raises(ValueError, match="num_systems"):
        MassEstimates(0)
    with pytest.raises(MemoryError, match="mass estimates"):
        MassEstimates(2**32)  # about 200 GB: refused, not an abort


def _balance_with_analytic(venv: MassAdaptVecEnv, steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Runs the analytic controller's actions through `venv`; returns, per step, the
    actions it was given, the ones the inner env applied and the episode-start flags."""
    given, applied, starts = [], [], []
    inner_step = venv.venv.step_async

    def record(actions: np.ndarray) -> None:
        applied.append(np.array(actions))
        inner_step(actions)

    venv.venv.step_async = record  # type: ignore[method-assign]
    policy = hopper_env.AnalyticPolicy(venv.venv)
    obs, start = venv.reset(), np.ones(venv.num_envs, bool)
    for _ in range(steps):
        action, _ = policy.predict(obs, episode_start=start)
        given.append(action)
        starts.append(start)
        obs, _, start, _ = venv.step(action)
    return np.stack(given)[..., 0], np.stack(applied)[..., 0], np.stack(starts)


def test_mass_adapt_scales_the_torque_by_the_estimate_per_episode() -> None:
    """The first action of each episode passes unchanged (f = 1); on a robot 20 % heavier
    than the model the eq (13) recovery's own torques identify f ≈ 1.2 within its first
    0.4 s and the applied action is the given one times the estimate (within the torque
    limit); each env's estimate is its own (the same env alone gets the same actions)."""
    kwargs = {"mass_factor": 1.2, "episode_length": 0.6}
    venv = MassAdaptVecEnv(HopperVecEnv("hopper_env/Balance-v1", 3, **kwargs))
    venv.seed(7)
    given, applied, starts = _balance_with_analytic(venv, 200)
    assert starts[1:].any(), "a second episode began"
    np.testing.assert_array_equal(applied[starts], given[starts])
    age = np.zeros_like(applied, dtype=int)
    for k in range(1, len(age)):
        age[k] = np.where(starts[k], 0, age[k - 1] + 1)
    identified = (age >= 100) & (np.abs(given) > 0.01) & (np.abs(applied) < 1)
    assert identified.sum() > 50
    ratio = applied[identified] / given[identified]
    assert np.all(np.abs(ratio - 1.2) < 0.05), ratio
    single = MassAdaptVecEnv(HopperVecEnv("hopper_env/Balance-v1", 1, **kwargs))
    single.seed(7)
    _, alone, _ = _balance_with_analytic(single, 200)
    np.testing.assert_array_equal(alone[:, 0], applied[:, 0])


def test_mass_adapt_refuses_bad_actions_and_changes_nothing() -> None:
    """A wrong shape or a non-finite action is refused with the env's own message, before
    the wrapper's torque history changes."""
    venv = MassAdaptVecEnv(HopperVecEnv("hopper_env/Balance-v1", 2, mass_factor=1.2))
    venv.reset()
    venv.step(np.full((2, 1), 0.1, np.float32))
    before = venv.tau.copy()
    for bad, message in (
        (np.zeros((3, 1)), r"expected shape \(2, 1\)"),
        (np.array([[np.nan], [0.0]]), "not finite"),
    ):
        with pytest.raises(ValueError, match=message):
            venv.step_async(bad)
        np.testing.assert_array_equal(venv.tau, before)
