"""Simulator throughput: the Rust batch against a NumPy peer and MuJoCo's Hopper-v5.

Run: ``make bench`` (or ``.venv/bin/python benchmarks/bench_simulator.py``).

Motion: every hopper stands balanced in the crouched configuration on the
compliant ground and holds the gravity torque tau_d, so the stiff contact is
active in every step (the expensive case). Figures:

* simulated seconds per wall-clock second, summed over the N systems;
* physics substeps per second, summed over the N systems;
* ratios against (a) the same equations in NumPy vectorised over N, at the same
  step (one thread; NumPy's elementwise ops do not thread), (b) MuJoCo's Hopper-v5
  model (gymnasium's hopper.xml, 2 ms step) stepped with mujoco.mj_step,
  single-threaded, and (c) the same model rolled out as N copies (the largest N) by
  mujoco.rollout on as many threads as the Rust batch. MuJoCo simulates a different robot; it is the
  speed RL users measure simulators against.
* at the largest N, each SIMD lane width this CPU has (hopper_env.set_lane_width: 1 =
  one system at a time, 4 = AVX2, 8 = AVX-512); the results are bit-identical at
  every width, only the speed differs.
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np
from numpy_peer import NumpyHopper

import hopper_env

DT = hopper_env.DEFAULT_DT


def crouched_start(n: int) -> tuple[np.ndarray, float]:
    q2 = -math.pi / 2
    s = np.tile(hopper_env.rest_state(q2), (n, 1))
    return s, hopper_env.balance_gains(s[0, 2], q2)["tau_d"]


def timed(fn, min_time: float) -> float:
    """Seconds per call of fn, repeated until min_time has passed (after one warm-up)."""
    fn()
    calls, start = 0, time.perf_counter()
    while True:
        fn()
        calls += 1
        elapsed = time.perf_counter() - start
        if elapsed >= min_time:
            return elapsed / calls


def bench_rust(n: int, threads: int, sim_time: float, min_time: float, lanes: int) -> float:
    hopper_env.set_lane_width(lanes)
    sim = hopper_env.Simulator(n, num_threads=threads)
    s, tau_d = crouched_start(n)
    substeps = round(sim_time / DT)
    tau = np.full(n, tau_d)

    def run() -> None:
        sim.set_state(s)
        sim.step(tau, substeps)

    try:
        return timed(run, min_time)
    finally:
        hopper_env.set_lane_width(8)


def bench_numpy(n: int, sim_time: float, min_time: float) -> float:
    peer = NumpyHopper(n)
    s, tau_d = crouched_start(n)
    substeps = round(sim_time / DT)
    tau = np.full(n, tau_d)

    def run() -> None:
        peer.state = s.T.copy()
        peer.step(tau, substeps, DT)

    return timed(run, min_time)


def check_numpy_matches_rust(n: int = 8) -> float:
    """Max |difference| of the states after 0.25 s of a perturbed balance, Rust vs NumPy."""
    s, tau_d = crouched_start(n)
    s[:, 4] = np.linspace(-0.6, 0.6, n)  # pushes: some stick, some slip
    s[:, 1] += np.linspace(0.0, 0.02, n)  # and small drops
    sim = hopper_env.Simulator(n)
    sim.set_state(s)
    peer = NumpyHopper(n)
    peer.state = s.T.copy()
    tau = np.full(n, tau_d)
    for _ in range(250):
        sim.step(tau, 4)
        peer.step(tau, 4, DT)
    return float(np.max(np.abs(sim.get_state() - peer.state.T)))


def bench_mujoco(min_time: float) -> tuple[float, float] | None:
    try:
        import gymnasium
        import mujoco
    except ImportError:
        return None
    xml = os.path.join(os.path.dirname(gymnasium.__file__), "envs/mujoco/assets/hopper.xml")
    model = mujoco.MjModel.from_xml_path(xml)
    data = mujoco.MjData(model)
    # Stand on the ground with a hold-like control, as the hopper above does.
    nstep = 500

    def run() -> None:
        mujoco.mj_resetData(model, data)
        data.ctrl[:] = 0.1
        mujoco.mj_step(model, data, nstep=nstep)

    per_call = timed(run, min_time)
    return per_call / nstep, model.opt.timestep


def bench_rollout(n: int, threads: int, min_time: float) -> float | None:
    """Simulated seconds per wall second of n copies of MuJoCo's Hopper-v5 rolled out
    by mujoco.rollout on `threads` threads (summed over the copies)."""
    try:
        import gymnasium
        import mujoco
        from mujoco import rollout
    except ImportError:
        return None
    xml = os.path.join(os.path.dirname(gymnasium.__file__), "envs/mujoco/assets/hopper.xml")
    model = mujoco.MjModel.from_xml_path(xml)
    datas = [mujoco.MjData(model) for _ in range(threads)]
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    s0 = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, datas[0], s0, spec)
    nstep = 100
    init = np.tile(s0, (n, 1))
    control = np.full((n, nstep, model.nu), 0.1)
    state = np.empty((n, nstep, s0.size))
    sensordata = np.empty((n, nstep, model.nsensordata))

    def run() -> None:
        rollout.rollout(
            model, datas, init, control, state=state, sensordata=sensordata, persistent_pool=threads > 1
        )

    return n * nstep * model.opt.timestep / timed(run, min_time)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--min-time", type=float, default=1.0, help="seconds of timing per case")
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 64, 1024])
    args = ap.parse_args()

    print(f"hopper_env {hopper_env.__version__}, physics step {DT * 1e3:.3f} ms (RK4), {os.cpu_count()} CPUs")
    print(f"NumPy peer agrees with Rust to {check_numpy_matches_rust():.1e} (max |state diff|, 0.25 s)")
    mj = bench_mujoco(args.min_time)
    if mj is None:
        print("MuJoCo not installed (make bench installs it): MuJoCo column skipped")
        mj_rate = math.nan
    else:
        per_step, mj_dt = mj
        mj_rate = mj_dt / per_step
        print(
            f"MuJoCo Hopper-v5 (mj_step, 1 thread): {1 / per_step:,.0f} steps/s x "
            f"{mj_dt * 1e3:g} ms = {mj_rate:,.0f} simulated s per wall s"
        )
    largest = max(args.sizes)
    rollouts = {t: bench_rollout(largest, t, args.min_time) for t in (1, 2)}
    for t, r in rollouts.items():
        if r is not None:
            print(
                f"MuJoCo Hopper-v5, {largest} copies by mujoco.rollout on {t} thread(s): "
                f"{r:,.0f} simulated s per wall s"
            )
    widest = hopper_env.lane_width()
    print(f"SIMD lanes on this CPU: {widest}")
    print()
    head = (
        f"{'N':>5} {'threads':>7} {'lanes':>5} {'sim-s/s':>12} {'substeps/s':>14} "
        f"{'numpy sim-s/s':>14} {'x numpy':>8} {'x mj_step':>9} {'x rollout':>9}"
    )
    print(head)
    print("-" * len(head))
    for n in args.sizes:
        # long enough per call that the call overhead is noise, short enough to repeat
        sim_time = max(0.05, min(2.0, 64 / n))
        np_per_call = bench_numpy(n, min(sim_time, 0.05), args.min_time)
        np_rate = n * min(sim_time, 0.05) / np_per_call
        cases = [(1, widest), (2, widest)]
        if n == largest:
            cases = [(1, w) for w in (1, 4, 8) if w < widest] + cases
        for threads, lanes in cases:
            per_call = bench_rust(n, threads, sim_time, args.min_time, lanes)
            rate = n * sim_time / per_call
            r = rollouts.get(threads) if n == largest else None
            x_rollout = f"{rate / r:>9.1f}" if r else f"{'':>9}"
            print(
                f"{n:>5} {threads:>7} {lanes:>5} {rate:>12,.0f} {rate / DT:>14,.0f} "
                f"{np_rate:>14,.1f} {rate / np_rate:>8.1f} {rate / mj_rate:>9.2f} {x_rollout}"
            )


if __name__ == "__main__":
    main()
