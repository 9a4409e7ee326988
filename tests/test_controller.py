"""The analytic controller through the Python API: contracts, bad input, and the paper's motions."""

from __future__ import annotations

import math

import numpy as np
import pytest

import hopper_env
from hopper_env import AnalyticController, Simulator


def rest(n: int, q2: float) -> np.ndarray:
    return np.tile(hopper_env.rest_state(q2), (n, 1))


def run(ctrl: AnalyticController, sim: Simulator, seconds: float) -> list[np.ndarray]:
    states = []
    substeps = round(ctrl.control_period / sim.dt)
    for _ in range(round(seconds / ctrl.control_period)):
        sim.step(ctrl.act(sim.get_state(), sim.in_contact), substeps)
        states.append(sim.get_state())
    return states


def test_act_contract_and_bad_input() -> None:
    ctrl = AnalyticController(3)
    assert len(ctrl) == 3 and ctrl.phases() == ["balance"] * 3
    tau = ctrl.act(rest(3, 0.0), np.ones(3, dtype=bool))
    assert tau.shape == (3,) and tau.dtype == np.float64
    out = np.empty(3)
    assert ctrl.act(rest(3, 0.0)[:, :8], np.ones(3, dtype=bool), out=out) is out
    with pytest.raises(ValueError, match=r"state: expected shape \(3, 8\) or \(3, 9\)"):
        ctrl.act(np.zeros((2, 9)), np.ones(2, dtype=bool))
    with pytest.raises(TypeError, match="dtype float64"):
        ctrl.act(rest(3, 0.0).astype(np.float32), np.ones(3, dtype=bool))
    with pytest.raises(TypeError, match="dtype bool"):
        ctrl.act(rest(3, 0.0), np.ones(3))
    bad = rest(3, 0.0)
    bad[2, 6] = math.nan
    with pytest.raises(ValueError, match=r"state of system 2 is not finite \(component 6\)"):
        ctrl.act(bad, np.ones(3, dtype=bool))
    with pytest.raises(ValueError, match=r"eq \(16\)"):
        ctrl.set_balance(3.5)
    with pytest.raises(IndexError):
        ctrl.set_balance(0.0, indices=[3])
    with pytest.raises(ValueError, match="control_period"):
        AnalyticController(1, control_period=0.0)
    with pytest.raises(ValueError, match="multiple of the physics step"):
        AnalyticController(1, control_period=1.1e-3)


def test_balance_crouched_to_upright_through_the_api() -> None:
    ctrl = AnalyticController(1)
    ctrl.set_balance(0.0)
    sim = Simulator(1)
    sim.set_state(rest(1, -math.pi / 2))
    states = run(ctrl, sim, 4.0)
    err = [hopper_env.balance_error(s[0], 0.0) for s in states]
    assert min(err) < 1e-3 and err[-1] < 1e-3
    assert not sim.diverged[0]


def test_hop_half_metre_through_the_api_matches_the_plan() -> None:
    ctrl = AnalyticController(2)
    ctrl.set_hop(0.5, indices=[0])
    ctrl.set_balance(0.0, indices=[1])  # a neighbour that just balances
    plan = ctrl.hop_plan(0)
    assert plan is not None and ctrl.hop_plan(1) is None
    predicted = plan["predicted"]
    assert predicted["success"]
    assert len(plan["launch_reference"]["t"]) == len(plan["launch_reference"]["X"])
    sim = Simulator(2)
    sim.set_state(rest(2, 0.0))
    seen = set()
    for _ in range(round((plan["launch_reference"]["t"][-1] + 4.0) / 1e-3)):
        sim.step(ctrl.act(sim.get_state(), sim.in_contact), 4)
        seen.add(ctrl.phases()[0])
    assert seen == {"launch", "flight", "landing"}
    assert ctrl.phases()[1] == "balance"
    hop = sim.foot_position[0, 0]
    assert abs(hop - 0.5) <= 0.03
    assert hop == pytest.approx(predicted["x_end"], abs=1e-6)
    assert abs(sim.foot_position[1, 0]) < 1e-6  # the neighbour did not move
    assert 0.28 * 0.85 <= predicted["flight_time"] <= 0.28 * 1.15


def test_hop_sequence_through_the_api() -> None:
    """`set_hops([0.5, 0.3, 0.7])` at the Hop task's 250 Hz / ±200 N m: each hop launches
    once the previous landing is balanced and settles within 3 cm of its length."""
    ctrl = AnalyticController(1, control_period=0.004, torque_limit=200.0)
    with pytest.raises(ValueError, match="empty"):
        ctrl.set_hops([])
    with pytest.raises(ValueError, match="finite"):
        ctrl.set_hops([0.5, float("nan")])
    assert ctrl.phases() == ["balance"] and ctrl.hops_queued() == [0]  # unchanged
    lengths = [0.5, 0.3, 0.7]
    ctrl.set_hops(lengths)
    assert ctrl.hops_queued() == [2]
    sim = Simulator(1)
    sim.set_state(rest(1, 0.0))
    starts, queued = [0.0], 2
    for _ in range(round(40.0 / ctrl.control_period)):
        s = sim.get_state()
        tau = ctrl.act(s, sim.in_contact)
        if ctrl.hops_queued()[0] < queued:
            queued = ctrl.hops_queued()[0]
            starts.append(float(s[0, 0]))
        sim.step(tau, round(ctrl.control_period / sim.dt))
        s = sim.get_state()
        rebalanced = hopper_env.balance_error(s[0], 0.0) < 0.01 and sim.in_contact[0]
        if queued == 0 and ctrl.phases() == ["landing"] and rebalanced:
            starts.append(float(s[0, 0]))
            break
    hops = np.diff(starts)
    assert len(hops) == 3, starts
    np.testing.assert_allclose(hops, lengths, atol=0.03)


def test_plan_hop_and_helpers() -> None:
    p = hopper_env.plan_hop(0.6)
    assert p["predicted"]["success"] and abs(p["predicted"]["hop_length"] - 0.6) <= 0.03
    assert len(p["launch_state"]) == 4
    with pytest.raises(ValueError, match="length must be finite"):
        hopper_env.plan_hop(math.nan)
    x, v = hopper_env.foot_path(np.array([0.0, 0.14, 0.28]), 0.0, 0.5, 0.28)
    # eq (20): x_d = LH / (1 + exp(-(12 t / TH - 6)))
    np.testing.assert_allclose(x, 0.5 / (1 + np.exp(-(12 * np.array([0, 0.5, 1.0]) - 6))))
    assert v[1] == pytest.approx(0.5 * (12 / 0.28) / 4)
    ref = hopper_env.sine_reference(np.array([3.0]), 0.02, 2.0)
    assert ref["X"][0] == pytest.approx(0.02 * math.sin(6.0))
