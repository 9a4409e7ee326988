"""The binding layer's contract under bad or hostile input: a clean, specific Python
exception before anything changes, or a correct `diverged` flag with its reason; no
panic, abort or hang; exact snapshots. Each case is a finding of the fuzzing campaign."""

from __future__ import annotations

import copy
import pickle
import threading
import time

import numpy as np
import pytest

import hopper_env
import hopper_env.envs
from hopper_env import AnalyticController, Params, Simulator
from hopper_env._core import TaskBatch
from hopper_env.envs.core import Buffers


def rest(n: int = 1, q2: float = 0.0) -> np.ndarray:
    return np.tile(hopper_env.rest_state(q2), (n, 1))


@pytest.mark.parametrize(
    ("call", "exc", "match"),
    [
        (lambda: Simulator(10**9), MemoryError, "not enough memory"),
        (lambda: TaskBatch(10**9, "balance"), MemoryError, "not enough memory"),
        (lambda: Simulator(3 * 10**17), ValueError, "num_systems must be in"),
        (lambda: Simulator(2**200), OverflowError, "num_systems is out of range"),
        (lambda: Simulator(2, num_threads=10**6), ValueError, "num_threads must be in"),
        (lambda: Simulator(1).step(np.zeros(1), substeps=10**9), ValueError, "substeps must be in"),
        (lambda: TaskBatch(1, "balance", {"control_rate": 1e-3}), ValueError, "control_rate"),
        (lambda: TaskBatch(1, "balance", {"mass_factor": 1e308}), ValueError, "mass_factor"),
        (lambda: TaskBatch(1, "hop", {"mass_factor": (0.0, 1.2)}), ValueError, "mass_factor"),
        (lambda: TaskBatch(1, "hop", {"mass_factor": (1.2, 0.8)}), ValueError, "mass_factor"),
        (lambda: TaskBatch(1, "balance", {"params": Params(kn=5e-324)}), ValueError, "resting penetration"),
        (
            lambda: TaskBatch(1, "balance", {"params": Params(m1=5e-324), "mass_factor": 0.4}),
            ValueError,
            "m1",
        ),
        (lambda: TaskBatch(1, "balance", {"noise_pos": 1e308}), ValueError, "noise_pos"),
        (lambda: Simulator(1, Params(l1=1e308)), ValueError, "derived constant c1"),
    ],
)
def test_absurd_sizes_and_options_raise_before_anything_is_built(call, exc, match) -> None:
    with pytest.raises(exc, match=match):
        call()


def _drop(params: Params | None = None, dt: float = hopper_env.DEFAULT_DT) -> Simulator:
    sim = Simulator(1, params, dt=dt)
    s = rest()
    s[0, 1] = 0.05
    sim.set_state(s)
    sub = max(1, round(1e-3 / dt))
    for _ in range(round(1.0 / (sub * dt))):
        sim.step(np.zeros(1), sub)
    return sim


@pytest.mark.parametrize(
    ("params", "dt"),
    [(Params(kn=1e14), hopper_env.DEFAULT_DT), (Params(dn=1e9), hopper_env.DEFAULT_DT), (None, 0.01)],
)
def test_ground_too_stiff_or_damped_for_the_step_is_flagged_unstable(params, dt) -> None:
    sim = _drop(params, dt)
    assert sim.diverged[0] and sim.divergence(0) == "unstable"


def test_the_paper_model_drop_is_not_flagged_and_loses_energy() -> None:
    sim = _drop()
    assert not sim.diverged[0]
    assert sim.energy[0] < 128.0


def test_unphysical_states_and_duplicate_indices_change_nothing() -> None:
    sim = Simulator(3)
    sim.set_state(rest(3))
    before = sim.get_state()
    far = rest(2)
    far[1, 1] = 1e308
    deep = rest(2)
    deep[1, 1] = -0.2
    for bad, match in [(far, "beyond its physical bound"), (deep, "max_penetration")]:
        with pytest.raises(ValueError, match=match):
            sim.set_state(bad, indices=[0, 1])
    with pytest.raises(ValueError, match="given twice"):
        sim.set_state(rest(2), indices=[1, 1])
    with pytest.raises(IndexError):
        sim.set_state(rest(1), indices=[2**70])
    np.testing.assert_array_equal(sim.get_state(), before)


def test_masked_arrays_are_refused() -> None:
    sim = Simulator(2)
    with pytest.raises(TypeError, match="masked array"):
        sim.step(np.ma.masked_array(np.zeros(2), mask=[True, False]))


def test_task_batch_refuses_read_only_buffers_and_survives_aliased_ones() -> None:
    tb = TaskBatch(2, "balance")
    b = Buffers(2, tb.obs_dim)
    for i in range(2):
        tb.reset(i, b.obs, seed=i)
    state = tb.state(0)
    b.obs.flags.writeable = False
    with pytest.raises(ValueError, match="obs: must be writable"):
        b.step(tb, same_step=False)
    np.testing.assert_array_equal(tb.state(0), state)  # nothing moved
    b.obs.flags.writeable = True
    b.final_obs = b.obs  # aliased: defined (written in turn), no crash
    b.step(tb, same_step=False)


def test_another_thread_writing_the_torque_does_not_change_a_step_in_flight() -> None:
    n = 100_000
    sim = Simulator(n, num_threads=2)
    sim.set_state(rest(n))
    tau = np.zeros(n)

    def vandal() -> None:
        time.sleep(0.002)
        tau[:] = np.nan

    before = sim.get_state()
    t = threading.Thread(target=vandal)
    t.start()
    try:
        sim.step(tau, 40)
    except ValueError:
        # The NaN arrived before the copy: the step is refused whole.
        np.testing.assert_array_equal(sim.get_state(), before)
    t.join()
    assert not sim.diverged.any()


def test_simulator_controller_and_task_batch_snapshots_continue_bit_identically() -> None:
    sim = Simulator(2)
    sim.set_state(rest(2))
    ctrl = AnalyticController(2, control_period=4e-3, torque_limit=200.0)
    ctrl.set_hop(0.5, indices=[0])
    for _ in range(600):
        sim.step(ctrl.act(sim.get_state(), sim.in_contact), 16)
    copies = [(pickle.loads(pickle.dumps(sim)), pickle.loads(pickle.dumps(ctrl))), copy.deepcopy((sim, ctrl))]
    restored = (Simulator(2), AnalyticController(2, control_period=4e-3, torque_limit=200.0))
    restored[0].set_snapshot(sim.get_snapshot())
    restored[1].set_snapshot(ctrl.get_snapshot())
    copies.append(restored)
    for _ in range(900):
        sim.step(ctrl.act(sim.get_state(), sim.in_contact), 16)
        for s, c in copies:
            s.step(c.act(s.get_state(), s.in_contact), 16)
    for s, c in copies:
        np.testing.assert_array_equal(s.get_state(), sim.get_state())
        assert c.phases() == ctrl.phases()
    assert ctrl.phases()[0] == "landing"

    # Balance-v1's batch: the version (its observation size) travels with the snapshot.
    tb = TaskBatch(3, "balance", {"noise_pos": 0.002, "push_rate": 2.0, "mass_scale": 0.2}, version=1)
    b = Buffers(3, tb.obs_dim)
    for i in range(3):
        tb.reset(i, b.obs, seed=10 + i)
    b.actions[:] = [0.1, -0.2, 0.0]
    for _ in range(200):
        b.step(tb, same_step=True)
    tb2 = pickle.loads(pickle.dumps(tb))
    assert (tb2.version, tb2.obs_dim) == (1, 16)
    b2 = Buffers(3, tb2.obs_dim)
    b2.actions[:] = b.actions
    for _ in range(1500):
        b.step(tb, same_step=True)
        b2.step(tb2, same_step=True)
        np.testing.assert_array_equal(b.obs, b2.obs)
        np.testing.assert_array_equal(b.reward, b2.reward)


def run_twins(
    sim: Simulator, ctrl: AnalyticController, before: int, after: int
) -> tuple[Simulator, AnalyticController]:
    """Runs `ctrl` on `sim` for `before` control periods (4 ms, 16 physics steps), pickles
    both, runs original and copy side by side for `after` more, and checks that they
    ended bit-identically; returns the copy (simulator, controller)."""
    for _ in range(before):
        sim.step(ctrl.act(sim.get_state(), sim.in_contact), 16)
    twin_sim, twin = pickle.loads(pickle.dumps(sim)), pickle.loads(pickle.dumps(ctrl))
    for _ in range(after):
        sim.step(ctrl.act(sim.get_state(), sim.in_contact), 16)
        twin_sim.step(twin.act(twin_sim.get_state(), twin_sim.in_contact), 16)
    np.testing.assert_array_equal(twin_sim.get_state(), sim.get_state())
    return twin_sim, twin


def test_robust_sequence_snapshot_mid_identification_continues_bit_identically() -> None:
    # Taken 0.2 s in, inside the mass-identification dither: the estimate, the dither's
    # clock and the queued hops travel with the snapshot.
    sim = Simulator(1)
    sim.set_state(rest(1))
    ctrl = AnalyticController(1, control_period=4e-3, torque_limit=200.0, robust=True)
    ctrl.set_hops([0.4, 0.3])
    for _ in range(50):
        sim.step(ctrl.act(sim.get_state(), sim.in_contact), 16)
    twin = pickle.loads(pickle.dumps(ctrl))
    assert twin.robust and twin.hops_queued() == [1]
    _, twin = run_twins(sim, ctrl, 0, 1500)
    assert twin.phases() == ctrl.phases() and twin.hops_queued() == ctrl.hops_queued()


def test_robust_hop_snapshot_mid_friction_probe_continues_bit_identically() -> None:
    # Taken 0.7 s in, inside the first friction test on a µ = 0.2 robot: the probe's
    # windows travel with the snapshot, and both controllers re-plan for the same bracket.
    sim = Simulator(1, Params(mu=0.2))
    sim.set_state(rest(1))
    ctrl = AnalyticController(1, control_period=4e-3, torque_limit=200.0, robust=True)
    ctrl.set_hop(0.3)
    _, twin = run_twins(sim, ctrl, 175, 1500)
    assert twin.phases() == ctrl.phases()


def test_robust_balance_snapshot_mid_recovery_continues_bit_identically() -> None:
    # A start that eq (13) folds from (docs/model.md §5.6): the recovery layer's choice,
    # its searched torques and the mass estimate travel with the snapshot, taken 0.1 s in.
    from hopper_env import rest_state

    s0 = rest_state(0.571)
    s0[[2, 3, 6, 7]] = [1.373, 0.599, -0.03, 0.46]
    sim = Simulator(1, Params(mu=0.4))
    sim.set_state(s0[None])
    ctrl = AnalyticController(1, control_period=4e-3, torque_limit=200.0, robust=True)
    ctrl.set_balance(0.571)
    run_twins(sim, ctrl, 25, 1000)
    # It recovered (eq 13 alone lets the CoM fall below 0.25 m within 0.5 s).
    q = sim.get_state()[0]
    assert abs(q[3] - 0.571) < 0.02 and abs(q[6]) + abs(q[7]) < 0.05, q


def test_one_env_snapshot_continues_in_another_sb3_env_as_the_original() -> None:
    from hopper_env.sb3 import HopperVecEnv

    opts = {"noise_pos": 0.002, "noise_vel": 0.02, "mu": (0.3, 0.8)}
    a = HopperVecEnv("hopper_env/Hop-v1", 2, **opts)
    a.seed(3)
    a.reset()
    rng = np.random.default_rng(0)
    for _ in range(80):
        a.step(rng.uniform(-0.2, 0.2, (2, 1)))
    snap = a.get_env_snapshot(1)
    b = HopperVecEnv("hopper_env/Hop-v1", 3, **opts)
    b.reset()
    others = b._buf.obs[1:].copy()
    np.testing.assert_array_equal(b.set_env_snapshot(0, snap), a._buf.obs[1])
    np.testing.assert_array_equal(b._buf.obs[1:], others)
    for _ in range(300):
        act = rng.uniform(-0.2, 0.2, (2, 1))
        oa, ra, da, _ = a.step(act)
        ob, rb, db, _ = b.step(np.array([act[1], [0.0], [0.0]]))
        np.testing.assert_array_equal(ob[0], oa[1])
        assert (rb[0], db[0]) == (ra[1], da[1])
    # Another configuration, another kind of snapshot, a bad index: refused, nothing changes.
    before = b._buf.obs.copy(), b._task.state(2)
    for bad in (HopperVecEnv("hopper_env/Hop-v1", 1).get_env_snapshot(0), a.get_snapshot(), b"garbage"):
        with pytest.raises(ValueError, match="snapshot"):
            b.set_env_snapshot(2, bad)
    with pytest.raises(ValueError, match="index"):
        b.set_env_snapshot(3, snap)
    np.testing.assert_array_equal(b._buf.obs, before[0])
    np.testing.assert_array_equal(b._task.state(2), before[1])


@pytest.mark.parametrize("bad", [b"", b"garbage", b"HOPSNAP7\x01\xff\xff", Simulator(2).get_snapshot()])
def test_bad_snapshots_are_refused_and_change_nothing(bad: bytes) -> None:
    sim = Simulator(3)
    before = sim.get_state()
    with pytest.raises(ValueError, match="snapshot"):
        sim.set_snapshot(bad)
    np.testing.assert_array_equal(sim.get_state(), before)
    with pytest.raises(ValueError, match="snapshot"):
        TaskBatch(3, "hop").set_snapshot(sim.get_snapshot())


def _run(envs, steps: int, rng_seed: int = 0) -> None:
    """Steps every env in `envs` with the same actions, asserting identical results."""
    rng = np.random.default_rng(rng_seed)
    for _ in range(steps):
        a = rng.uniform(-0.3, 0.3, size=(1,)).astype(np.float32)
        out = [e.step(a) for e in envs]
        for o in out[1:]:
            np.testing.assert_array_equal(o[0], out[0][0])
            assert o[1:4] == out[0][1:4]
        if out[0][2] or out[0][3]:
            for e in envs:
                e.reset()


def test_single_env_pickle_deepcopy_and_snapshot_continue_bit_identically() -> None:
    import gymnasium as gym

    env = gym.make("hopper_env/Balance-v0", noise_pos=0.002, noise_vel=0.02, push_rate=1.0)
    env.reset(seed=3)
    _run([env], 150)
    # The bare env (Gymnasium's OrderEnforcing wrapper keeps its own "was reset" flag).
    twin = hopper_env.envs.BalanceEnv(noise_pos=0.002, noise_vel=0.02, push_rate=1.0)
    twin.set_snapshot(env.unwrapped.get_snapshot())
    _run([env, copy.deepcopy(env), pickle.loads(pickle.dumps(env)), twin], 1200)
    # Unseeded resets draw from np_random, which is part of the snapshot too.
    a, b = env, copy.deepcopy(env)
    np.testing.assert_array_equal(a.reset()[0], b.reset()[0])
    with pytest.raises(ValueError, match="snapshot"):
        env.unwrapped.set_snapshot(b"not a pickle")


def test_vector_and_sb3_envs_pickle_and_continue_bit_identically() -> None:
    import gymnasium as gym

    from hopper_env.sb3 import HopperVecEnv

    v = gym.make_vec("hopper_env/Hop-v0", num_envs=4, vectorization_mode="vector_entry_point", mu=(0.3, 0.8))
    v.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(50):
        v.step(rng.uniform(-1, 1, (4, 1)).astype(np.float32))
    v2 = pickle.loads(pickle.dumps(v))
    for _ in range(600):
        a = rng.uniform(-1, 1, (4, 1)).astype(np.float32)
        r1, r2 = v.step(a), v2.step(a)
        np.testing.assert_array_equal(r1[0], r2[0])
        np.testing.assert_array_equal(r1[1], r2[1])
    s = HopperVecEnv("hopper_env/Balance-v0", 3)
    s.seed(5)
    s.reset()
    s.step(np.zeros((3, 1)))
    s2 = copy.deepcopy(s)
    for _ in range(600):
        a = rng.uniform(-1, 1, (3, 1))
        np.testing.assert_array_equal(s.step(a)[0], s2.step(a)[0])


def test_same_step_refuses_an_env_with_no_episode_running() -> None:
    """Same-step autoreset never steps an ended episode on: a batch stepped that way
    before an env's first reset, or after an env was given a next-step batch's snapshot
    taken after its episode ended, raises (nothing moves) until that env is reset."""
    tb = TaskBatch(2, "balance")
    b = Buffers(2, tb.obs_dim)
    tb.reset(0, b.obs, seed=0)
    before = tb.state(0)
    with pytest.raises(ValueError, match="env 1 has no episode running"):
        b.step(tb, same_step=True)
    np.testing.assert_array_equal(tb.state(0), before)
    tb.reset(1, b.obs, seed=1)
    b.step(tb, same_step=True)
    # A next-step batch whose env ended (the zero torque falls): its snapshot, taken
    # before the step that would reset it, holds no running episode.
    nxt = TaskBatch(1, "balance")
    nb = Buffers(1, nxt.obs_dim)
    nxt.reset(0, nb.obs, seed=2)
    while not nb.ended[0]:
        nb.step(nxt, same_step=False)
    tb.set_env_snapshot(0, nxt.get_env_snapshot(0, nb.obs), b.obs)
    with pytest.raises(ValueError, match="env 0 has no episode running"):
        b.step(tb, same_step=True)
    nb.step(nxt, same_step=False)  # ... where next-step autoreset resets it
    assert not nb.ended[0] and nb.reward[0] == 0.0
    tb.reset(0, b.obs, seed=0)
    b.step(tb, same_step=True)
