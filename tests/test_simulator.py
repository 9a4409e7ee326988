"""The Python simulator API: contracts, bad input, determinism, and physics through the bindings."""

from __future__ import annotations

import math
import pickle
import threading
import time

import numpy as np
import pytest

import hopper_env
from hopper_env import Params, Simulator

UPRIGHT = (math.pi / 2, 0.0)


def standing_state(n: int, q2: float = 0.0) -> np.ndarray:
    """n hoppers at rest in the balanced configuration with knee angle q2, on the ground."""
    s = np.zeros((n, 9))
    s[:, 1] = -0.698629e-3
    s[:, 2] = hopper_env.balanced_q1(q2)
    s[:, 3] = q2
    return s


def balance_torque(sim: Simulator, gains: dict[str, float]) -> np.ndarray:
    """Eq (13) for every system."""
    return -gains["kv"] * sim.X_dot - gains["kx"] * sim.X + gains["kp"] * sim.L + gains["tau_d"]


# --- parameters ---------------------------------------------------------------------------


def test_params_default_to_the_paper() -> None:
    p = Params()
    assert (p.m1, p.m2, p.l1, p.lc2, p.i2) == (2.0, 14.0, 0.5, 0.375, 1.96875)
    assert (p.kn, p.kt, p.dn, p.dt, p.mu) == (8.5e6, 12.75e6, 3.1e5, 3.1e5, 0.4)
    assert set(p.to_dict()) == set(Params.names)


@pytest.mark.parametrize(
    ("name", "value"),
    [("m1", -1.0), ("mu", -0.2), ("kn", 0.0), ("kt", math.nan), ("dt", math.inf), ("i2", 0.0)],
)
def test_bad_parameter_is_rejected_by_name(name: str, value: float) -> None:
    with pytest.raises(ValueError, match=f"`{name}`"):
        Params(**{name: value})
    with pytest.raises(ValueError, match=f"`{name}`"):
        Params().replace(**{name: value})


def test_params_replace_pickle_and_equality() -> None:
    p = Params().replace(mu=0.8, m2=12.0)
    assert (p.mu, p.m2, p.m1) == (0.8, 12.0, 2.0)
    assert pickle.loads(pickle.dumps(p)) == p
    assert p != Params()
    with pytest.raises(TypeError, match="unknown parameter `nope`"):
        Params().replace(nope=1.0)
    assert "mu=0.8" in repr(p)


# --- construction and state ---------------------------------------------------------------


def test_construction_errors() -> None:
    with pytest.raises(ValueError, match="num_systems"):
        Simulator(0)
    with pytest.raises(ValueError, match="`dt`"):
        Simulator(1, dt=-1e-4)
    with pytest.raises(ValueError, match="max_penetration"):
        Simulator(1, max_penetration=math.nan)
    with pytest.raises(ValueError, match="expected 3 Params"):
        Simulator(3, [Params(), Params()])
    with pytest.raises(TypeError, match="params must be"):
        Simulator(2, params="paper")  # type: ignore[arg-type]


def test_state_roundtrip_indices_and_out_buffer() -> None:
    sim = Simulator(3)
    s = np.arange(27, dtype=np.float64).reshape(3, 9) * 0.01
    sim.set_state(s)
    np.testing.assert_array_equal(sim.get_state(), s)
    sim.set_state(np.full((1, 9), 0.5), indices=[1])
    assert np.all(sim.get_state()[1] == 0.5)
    assert np.all(sim.get_state()[0] == s[0])
    out = np.empty((3, 9))
    assert sim.get_state(out=out) is out
    np.testing.assert_array_equal(out, sim.get_state())
    # what comes back is a copy: writing to it does not touch the simulator
    got = sim.get_state()
    got[:] = 7.0
    assert not np.any(sim.get_state() == 7.0)
    with pytest.raises(ValueError, match=r"out: expected shape \(3, 9\)"):
        sim.get_state(out=np.empty((2, 9)))
    with pytest.raises(IndexError, match="out of range"):
        sim.set_state(np.zeros((1, 9)), indices=[3])


def test_per_system_params() -> None:
    sim = Simulator(2, [Params(mu=0.2), Params(mu=0.7)])
    assert sim.get_params(0).mu == 0.2 and sim.get_params(1).mu == 0.7
    sim.set_params(Params(m2=10.0), indices=[0])
    assert sim.get_params(0).m2 == 10.0 and sim.get_params(1).m2 == 14.0


# --- bad input ----------------------------------------------------------------------------


def test_bad_torque_is_rejected_and_nothing_moves() -> None:
    sim = Simulator(4)
    sim.set_state(standing_state(4))
    before = sim.get_state()
    with pytest.raises(TypeError, match="dtype float64, got an array of dtype float32"):
        sim.step(np.zeros(4, dtype=np.float32))
    with pytest.raises(TypeError, match=r"numpy\.ndarray of dtype float64, got list"):
        sim.step([0.0, 0.0, 0.0, 0.0])  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"torque: expected shape \(4,\), got \[3\]"):
        sim.step(np.zeros(3))
    with pytest.raises(ValueError, match=r"expected shape \(4,\), got \[4, 1\]"):
        sim.step(np.zeros((4, 1)))
    for bad in (math.nan, math.inf, -math.inf):
        tau = np.zeros(4)
        tau[2] = bad
        with pytest.raises(ValueError, match="torque of system 2 is not finite"):
            sim.step(tau, 4)
    with pytest.raises(ValueError, match="substeps"):
        sim.step(np.zeros(4), 0)
    np.testing.assert_array_equal(sim.get_state(), before)


def test_bad_state_is_rejected_whole() -> None:
    sim = Simulator(3)
    before = sim.get_state()
    s = standing_state(3)
    s[1, 6] = math.nan
    with pytest.raises(ValueError, match=r"state of system 1 is not finite \(component 6\)"):
        sim.set_state(s)
    with pytest.raises(ValueError, match=r"state: expected shape \(3, 9\)"):
        sim.set_state(np.zeros((3, 8)))
    with pytest.raises(TypeError, match="float64"):
        sim.set_state(np.zeros((3, 9), dtype=np.int64))
    np.testing.assert_array_equal(sim.get_state(), before)


def test_diverging_system_is_flagged_and_others_are_untouched() -> None:
    n = 16
    ref = Simulator(n)
    ref.set_state(standing_state(n))
    ref.step(np.full(n, 3.0), 200)

    sim = Simulator(n)
    s = standing_state(n)
    s[5, 1], s[5, 5] = 0.0, -500.0  # 500 m/s into the ground
    sim.set_state(s)
    last_good = sim.get_state()[5].copy()
    sim.step(np.full(n, 3.0), 200)
    assert sim.diverged.tolist() == [i == 5 for i in range(n)]
    assert sim.divergence(5) == "penetration" and sim.divergence(0) is None
    np.testing.assert_array_equal(sim.get_state()[5], last_good)
    others = [i for i in range(n) if i != 5]
    np.testing.assert_array_equal(sim.get_state()[others], ref.get_state()[others])
    sim.set_state(standing_state(1), indices=[5])
    assert not sim.diverged[5]


# --- physics through the bindings ----------------------------------------------------------


def test_static_standing_reference_numbers() -> None:
    sim = Simulator(1)
    sim.set_state(standing_state(1) + np.array([0, 0.0007, 0, 0, 0, 0, 0, 0, 0]))
    gains = hopper_env.balance_gains(*UPRIGHT)
    for _ in range(3000):
        sim.step(balance_torque(sim, gains), 4)
    z = -sim.foot_position[0, 1]
    assert z == pytest.approx(0.698629e-3, rel=1e-6)
    assert sim.contact_force[0, 1] == pytest.approx(156.96, rel=1e-6)
    assert sim.in_contact[0] and not sim.slipping[0]
    assert sim.energy[0] == pytest.approx(16 * 9.81 * sim.com_position[0, 1], rel=1e-9)


def test_flight_conserves_angular_momentum_about_the_com() -> None:
    sim = Simulator(1)
    s = np.array([[0.0, 3.0, 1.0, -0.5, 0.3, 1.0, 2.0, -3.0, 0.0]])
    sim.set_state(s)
    l0, e0, v0 = sim.L_com[0], sim.energy[0], sim.com_velocity[0].copy()
    sim.step(np.zeros(1), 2000)  # 0.5 s
    assert not sim.in_contact[0]
    assert sim.L_com[0] == pytest.approx(l0, rel=1e-9)
    assert sim.energy[0] == pytest.approx(e0, rel=1e-9)
    np.testing.assert_allclose(sim.com_velocity[0], v0 - [0.0, 9.81 * 0.5], atol=1e-9)


def test_balance_gains_match_the_paper_and_reject_bad_configurations() -> None:
    g = hopper_env.balance_gains(*UPRIGHT)
    assert g["p"] == pytest.approx(4.759750, rel=1e-6)
    assert g["kp"] == pytest.approx(21.98435, rel=1e-6)
    with pytest.raises(ValueError, match="not balanced"):
        hopper_env.balance_gains(1.0, 0.0)
    with pytest.raises(ValueError, match=r"eq \(16\)"):
        hopper_env.balance_gains(-math.pi / 2, 0.0)


# --- determinism and the GIL ---------------------------------------------------------------


def varied_run(n: int, threads: int, steps: int = 100) -> np.ndarray:
    sim = Simulator(n, [Params(mu=0.2 + 0.6 * i / n) for i in range(n)], num_threads=threads)
    s = standing_state(n, q2=-0.8)
    s[:, 4] = np.linspace(-0.8, 0.8, n)  # pushes from stick to slip
    s[:, 1] += np.linspace(0.0, 0.1, n)  # and drops
    sim.set_state(s)
    gains = hopper_env.balance_gains(hopper_env.balanced_q1(-0.8), -0.8)
    for k in range(steps):
        tau = np.clip(balance_torque(sim, gains), -150, 150) + 5 * np.sin(k + np.arange(n))
        sim.step(tau, 40)
    return sim.get_state()


def test_batch_is_bit_identical_to_singles_and_across_threads() -> None:
    n = 256
    one = varied_run(n, 1)
    assert np.array_equal(one, varied_run(n, 2))
    assert np.array_equal(one, varied_run(n, 3))
    # batch size 1: system 17 of the batch, stepped on its own
    sim = Simulator(1, Params(mu=0.2 + 0.6 * 17 / n))
    s = standing_state(1, q2=-0.8)
    s[0, 4] = np.linspace(-0.8, 0.8, n)[17]
    s[0, 1] += np.linspace(0.0, 0.1, n)[17]
    sim.set_state(s)
    gains = hopper_env.balance_gains(hopper_env.balanced_q1(-0.8), -0.8)
    for k in range(100):
        tau = np.clip(balance_torque(sim, gains), -150, 150) + 5 * np.sin(k + np.array([17]))
        sim.step(tau, 40)
    assert np.array_equal(sim.get_state()[0], one[17])


def test_the_gil_is_released_while_stepping() -> None:
    sim = Simulator(64, num_threads=1)
    sim.set_state(standing_state(64))
    ticks = 0
    done = threading.Event()

    def work() -> None:
        sim.step(np.zeros(64), 20_000)  # about 0.3 s of Rust
        done.set()

    t = threading.Thread(target=work)
    start = time.perf_counter()
    t.start()
    while not done.is_set():
        ticks += 1
    t.join()
    elapsed = time.perf_counter() - start
    assert elapsed > 0.05
    # With the GIL held the main thread would not run until the step ended.
    assert ticks > 1000, f"main thread ran only {ticks} iterations in {elapsed:.2f} s"


def test_every_lane_width_gives_the_same_bits() -> None:
    """The batch steps systems in SIMD lanes; every width gives the same results, bit
    for bit (hard drops for the stability guard's splits, a partial last group)."""
    n = 37
    s = np.tile(hopper_env.rest_state(-1.0), (n, 1))
    s[::5, 1], s[::5, 5] = 0.05, -3.5  # drops
    s[:, 6] = np.linspace(-1.0, 1.0, n)
    tau = np.linspace(-80.0, 80.0, n)
    states = []
    try:
        for width in (1, 4, 8):
            hopper_env.set_lane_width(width)
            sim = Simulator(n, num_threads=2)
            sim.set_state(s)
            for k in range(60):
                sim.step(tau * math.cos(0.1 * k), 25)
            states.append(sim.get_state())
    finally:
        hopper_env.set_lane_width(8)
    for other in states[1:]:
        assert np.array_equal(states[0].view(np.uint64), other.view(np.uint64))


@pytest.mark.parametrize("width", [0, 2, 3, 16, -1])
def test_set_lane_width_rejects_other_widths(width: int) -> None:
    before = hopper_env.lane_width()
    with pytest.raises(ValueError, match="width must be"):
        hopper_env.set_lane_width(width)
    assert hopper_env.lane_width() == before
