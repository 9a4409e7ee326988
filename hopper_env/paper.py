"""Regenerate the paper's figures and its numbers with this project's controller.

Run::

    python -m hopper_env.paper OUTDIR       # or: make paper  (writes docs/figures)

Every motion runs on the full contact model (compliant ground, Coulomb friction,
slip) with the analytic controller as a policy at 1 kHz (zero-order hold) and the
default 0.25 ms physics step, through the public API (`Simulator` and
`AnalyticController`). Figures written to OUTDIR:

* ``fig2_balance.png`` — balancing crouched → upright (and back), paper Fig 2;
* ``fig3_sine.png`` — tracking ``X_d = ρ sin ωt``, paper Fig 3;
* ``fig4_launch.png`` — launch to the paper's η_d = (2, −1.5, −4.4, 7.5): X vs X_d, Fig 4;
* ``fig5_forces.png`` — normal force and Fx/Fy against the ±µ cone in that launch, Fig 5;
* ``fig6_flight.png`` — flight foot trajectory vs the eq (20) reference, 0.5 m hop, Fig 6;
* ``fig7_landing.png`` — foot position and velocity through landing, Fig 7.

It also prints (and writes to ``table.md``) the paper's numbers beside ours.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import hopper_env
from hopper_env import AnalyticController, Simulator

PAPER_ETA_D = (2.0, -1.5, -4.4, 7.5)
CONTROL_PERIOD = 1e-3


@dataclass
class Trace:
    """Everything recorded every control period of a run."""

    t: list[float] = field(default_factory=list)
    state: list[np.ndarray] = field(default_factory=list)
    force: list[np.ndarray] = field(default_factory=list)
    contact: list[bool] = field(default_factory=list)
    slipping: list[bool] = field(default_factory=list)
    torque: list[float] = field(default_factory=list)
    X: list[float] = field(default_factory=list)
    phase: list[str] = field(default_factory=list)

    def arrays(self) -> dict[str, np.ndarray]:
        return {
            "t": np.array(self.t),
            "state": np.array(self.state),
            "force": np.array(self.force),
            "contact": np.array(self.contact),
            "slipping": np.array(self.slipping),
            "torque": np.array(self.torque),
            "X": np.array(self.X),
            "phase": np.array(self.phase),
        }


def rest_state(q2: float) -> np.ndarray:
    """At rest, balanced with knee angle q2, on the ground at its static penetration."""
    return hopper_env.rest_state(q2).reshape(1, 9)


def run(ctrl: AnalyticController, start: np.ndarray, seconds: float, until=None) -> Trace:
    """Runs one system under `ctrl` for `seconds` (or until `until(trace)` is true)."""
    sim = Simulator(1)
    sim.set_state(start)
    substeps = round(CONTROL_PERIOD / sim.dt)
    tr = Trace()
    for k in range(round(seconds / CONTROL_PERIOD)):
        tau = ctrl.act(sim.get_state(), sim.in_contact)
        sim.step(tau, substeps)
        tr.t.append((k + 1) * CONTROL_PERIOD)
        tr.state.append(sim.get_state()[0])
        tr.force.append(sim.contact_force[0])
        tr.contact.append(bool(sim.in_contact[0]))
        tr.slipping.append(bool(sim.slipping[0]))
        tr.torque.append(float(tau[0]))
        tr.X.append(float(sim.X[0]))
        tr.phase.append(ctrl.phases()[0])
        if sim.diverged[0] or (until is not None and until(tr)):
            break
    return tr


def slip_distance(tr: dict[str, np.ndarray], mask: np.ndarray) -> float:
    x = tr["state"][:, 0]
    dx = np.abs(np.diff(x, prepend=x[0]))
    return float(np.sum(dx[mask & tr["slipping"]]))


def hop_numbers(tr: dict[str, np.ndarray], plan: dict) -> dict[str, Any]:
    """The hop's metrics as the core measures them (`measure::HopTracker`, on every
    physics step), with the indices of the recorded trace that frame the flight.

    The planner's simulation of the plan (`plan["predicted"]`) is the run recorded in
    `tr` (same model, controller, control rate and start), so its measurement is this
    hop's. Checked: both end at the same foot x.
    """
    h = plan["predicted"]
    if not math.isclose(h["hop_length"], tr["state"][-1, 0] - h["x_start"], abs_tol=1e-9):
        raise RuntimeError("the recorded hop is not the planner's simulation of it")
    # Trace index k holds the state after the control period that started at k ms.
    td = round(h["touchdown_time"] / CONTROL_PERIOD)
    # Fig 6 is on the controller's flight clock (eq 20), which starts when its flight
    # phase first sees the foot off the ground.
    lo = td - round(h["flight_phase_time"] / CONTROL_PERIOD)
    return {**h, "lo": lo, "td": td}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description="Regenerate the paper's figures and numbers.")
    ap.add_argument("outdir", type=Path, help="folder for the PNGs and table.md")
    ap.add_argument(
        "--lengths",
        type=float,
        nargs="*",
        default=[0.3, 0.4, 0.5, 0.6, 0.7],
        help="hop lengths for the planner row of the table",
    )
    args = ap.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out: Path = args.outdir
    out.mkdir(parents=True, exist_ok=True)
    rows: list[tuple[str, str, str]] = []
    from tqdm import tqdm

    # One bar over the stages (on stderr, only on a terminal); each stage names itself.
    stages = tqdm(total=4 + len(args.lengths), unit="stage", disable=not sys.stderr.isatty())
    started = []

    def stage(name: str) -> None:
        if started:
            stages.update()  # the previous stage is done
        started.append(name)
        stages.set_description(name)

    # --- Fig 2: balancing ------------------------------------------------------------
    stage("Fig 2: balancing")
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), sharey=True)
    for ax, (q_from, q_to, title) in zip(
        axes,
        [(-math.pi / 2, 0.0, "crouched → upright"), (0.0, -math.pi / 2, "upright → crouched")],
        strict=True,
    ):
        ctrl = AnalyticController(1)
        ctrl.set_balance(q_to)
        tr = run(ctrl, rest_state(q_from), 7.0).arrays()
        s, t = tr["state"], tr["t"]
        q1d = hopper_env.balanced_q1(q_to)
        ax.plot(t, s[:, 2] - q1d, label="q1 − q1d")
        ax.plot(t, s[:, 3] - q_to, label="q2 − q2d")
        ax.plot(t, s[:, 6], label="q̇1")
        ax.plot(t, s[:, 7], label="q̇2")
        ax.set_title(title)
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3)
        err = hopper_env.balance_error(s, q_to)
        reached = t[np.argmax(err < 1e-3)] if np.any(err < 1e-3) else math.nan
        slip = slip_distance(tr, np.ones(len(t), bool))
        paper = "3.22 s, 80.0 N m, 0.10 mm" if q_to == 0.0 else "5.1 s, 49.7 N m"
        rows.append(
            (
                f"balance {title}: ‖err‖ < 1e-3 after, peak τ, slip",
                f"(indep. impl.) {paper}",
                f"{reached:.2f} s, {np.max(np.abs(tr['torque'])):.1f} N m, {slip * 1e3:.2f} mm",
            )
        )
    axes[0].legend()
    fig.suptitle("Fig 2: balancing on the full contact model (1 kHz policy)")
    fig.tight_layout()
    fig.savefig(out / "fig2_balance.png", dpi=110)
    plt.close(fig)

    # --- Fig 3: sine tracking ---------------------------------------------------------
    stage("Fig 3: sine tracking")
    rho, omega = 0.015, 2.0
    ctrl = AnalyticController(1)
    ctrl.set_sine(rho, omega)
    tr = run(ctrl, rest_state(0.0), 12.0).arrays()
    ref = hopper_env.sine_reference(tr["t"], rho, omega)
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(tr["t"], tr["X"], label="X")
    ax.plot(tr["t"], ref["X"], "--", label="X_d = ρ sin ωt (ramped in over 2 s)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("X [m]")
    ax.set_title(f"Fig 3: sine tracking, ρ = {rho} m, ω = {omega} rad/s")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "fig3_sine.png", dpi=110)
    plt.close(fig)
    rms = float(np.sqrt(np.mean((tr["X"] - ref["X"]) ** 2)))
    rows.append(
        (
            f"sine tracking ρ = {rho} m, ω = {omega} rad/s: RMS error of X",
            "tracked, 'relatively large errors'",
            f"{rms * 1e3:.1f} mm, no fall",
        )
    )

    # --- Fig 4 & 5: launch to the paper's η_d ------------------------------------------
    stage("Fig 4 & 5: launch")
    ctrl = AnalyticController(1)
    ctrl.set_hop_from(PAPER_ETA_D, 0.5, correct=True)
    plan = ctrl.hop_plan(0)
    ref = plan["launch_reference"]
    t_launch = float(ref["t"][-1])
    tr = run(ctrl, rest_state(0.0), t_launch + 0.002).arrays()
    launch = tr["phase"] == "launch"
    # The state the controller saw when the reference ended (it then switched to flight).
    end = tr["state"][np.flatnonzero(launch)[-1]][[2, 3, 6, 7]]
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(tr["t"][launch], tr["X"][launch], label="X")
    ax.plot(ref["t"], ref["X"], "--", label="X_d (time-reversed reference)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("X [m]")
    ax.set_title("Fig 4: launch to η_d = (2, −1.5, −4.4, 7.5)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "fig4_launch.png", dpi=110)
    plt.close(fig)
    rows.append(
        (
            "launch end state (q1, q2, q̇1, q̇2) for η_d = (2, −1.5, −4.4, 7.5)",
            "(2.0586, −1.4918, −4.3584, 7.499)",
            "(" + ", ".join(f"{v:.4f}" for v in end) + ")",
        )
    )

    fx, fy = tr["force"][launch, 0], tr["force"][launch, 1]
    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    axes[0].plot(tr["t"][launch], fy)
    axes[0].set_ylabel("Fy [N]")
    axes[0].set_title("Fig 5: ground force in the launch")
    ratio = np.divide(fx, fy, out=np.zeros_like(fx), where=fy > 1e-9)
    axes[1].plot(tr["t"][launch], ratio, label="Fx / Fy")
    for mu in (0.4, -0.4):
        axes[1].axhline(mu, color="k", ls="--", lw=0.8)
    axes[1].set_ylabel("Fx / Fy")
    axes[1].set_xlabel("t [s]")
    axes[1].legend()
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "fig5_forces.png", dpi=110)
    plt.close(fig)
    crouch = tr["t"][launch] < t_launch - 0.05  # before the final push-off
    x = tr["state"][:, 0]
    dx = np.diff(x, prepend=x[0])[launch] * tr["slipping"][launch]
    rows.append(
        (
            "launch: min Fy before push-off; foot slip forward / backward",
            "(indep. impl.) min Fy ≈ 17 N; forward slip in the crouch, backward before lift-off",
            f"{np.min(fy[crouch]):.1f} N; {np.sum(dx[dx > 0]) * 1e3:.1f} mm / "
            f"{-np.sum(dx[dx < 0]) * 1e3:.1f} mm",
        )
    )
    paper_plan = plan["predicted"]
    rows.append(
        (
            "hop from the paper's η_d (reached exactly), LH 0.5 m",
            "lands, rebalances",
            f"touchdown X = {paper_plan['touchdown_X']:+.3f} m: "
            + ("lands" if paper_plan["success"] else "falls (outside the landing band)"),
        )
    )

    # --- Fig 6 & 7: the 0.5 m hop (planner) and the 0.6 m hop --------------------------
    stage("Fig 6 & 7: planning and flying the 0.5 m hop")
    for length in (0.5, 0.6):
        ctrl = AnalyticController(1)
        ctrl.set_hop(length)
        plan = ctrl.hop_plan(0)
        start = rest_state(0.0)
        tr = run(
            ctrl,
            start,
            20.0,
            until=lambda tr, q=plan["landing_q2"]: (
                tr.phase[-1] == "landing" and hopper_env.balance_error(np.array(tr.state[-1:]), q)[0] < 1e-3
            ),
        ).arrays()
        h = hop_numbers(tr, plan)
        paper_flight = "0.280 s" if length == 0.5 else "—"
        rows.append((f"hop {length} m: flight time", paper_flight, f"{h['flight_time']:.3f} s"))
        rows.append(
            (
                f"hop {length} m: hop length (foot start → settled)",
                "0.5 m, small overshoot" if length == 0.5 else "0.6 m",
                f"{h['hop_length']:.4f} m",
            )
        )
        rows.append(
            (
                f"hop {length} m: slip at lift-off / after landing",
                "little / a little",
                f"{h['slip_launch'] * 1e3:.1f} mm / {h['slip_landing'] * 1e3:.1f} mm",
            )
        )
        rows.append(
            (
                f"hop {length} m: rebalanced after touchdown; peak τ flight / landing",
                "(indep. impl.) ~3 s; 149 / 353 N m" if length == 0.5 else "—",
                f"{h['rebalance_time']:.2f} s; {h['peak_tau_flight']:.0f} / {h['peak_tau_landing']:.0f} N m",
            )
        )
        rows.append(
            (
                f"hop {length} m: launch state chosen by the planner",
                "(2, −1.5, −4.4, 7.5)" if length == 0.5 else "(indep. impl.) (1.9, −1.3, −5.35, 9.20)",
                "(" + ", ".join(f"{v:.2f}" for v in plan["launch_state"]) + ")",
            )
        )
        if length != 0.5:
            continue
        lo, td = h["lo"], h["td"]
        t0 = tr["t"][lo]
        tf = tr["t"][lo:td] - t0
        xd, _ = hopper_env.foot_path(tf, float(start[0, 0]), plan["path_length"], plan["flight_duration"])
        fig, ax = plt.subplots(figsize=(8, 3.5))
        ax.plot(tf, tr["state"][lo:td, 0], label="foot x")
        ax.plot(tf, xd, "--", label="x_d, eq (20)")
        ax.set_xlabel("t since lift-off [s]")
        ax.set_ylabel("x [m]")
        ax.set_title(f"Fig 6: flight, 0.5 m hop (TH = {plan['flight_duration']:.3f} s)")
        ax.legend()
        ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(out / "fig6_flight.png", dpi=110)
        plt.close(fig)

        end = min(td + 200, len(tr["t"]))
        tw = tr["t"][lo:end] - t0
        s = tr["state"][lo:end]
        fig, axes = plt.subplots(2, 2, figsize=(10, 5), sharex=True)
        for ax, k, name in zip(
            axes.flat, (0, 1, 4, 5), ("x [m]", "y [m]", "ẋ [m/s]", "ẏ [m/s]"), strict=True
        ):
            ax.plot(tw, s[:, k])
            ax.axvline(tr["t"][td] - t0, color="k", ls="--", lw=0.8)
            ax.set_ylabel(name)
            ax.grid(alpha=0.3)
        for ax in axes[1]:
            ax.set_xlabel("t since lift-off [s] (dashed: touchdown)")
        fig.suptitle("Fig 7: foot position and velocity through landing (0.5 m hop)")
        fig.tight_layout()
        fig.savefig(out / "fig7_landing.png", dpi=110)
        plt.close(fig)

    # --- planner range ------------------------------------------------------------------
    cells = []
    for i, length in enumerate(args.lengths):  # planning takes about 2 s a length
        stage(f"planner range: planning {length} m ({i + 1}/{len(args.lengths)})")
        p = hopper_env.plan_hop(length)["predicted"]
        ok = p["success"] and abs(p["hop_length"] - length) <= hopper_env.HOP_TOLERANCE
        cells.append(f"{length}: {p['hop_length']:.3f}{'' if ok else ' (FAIL)'}")
    rows.append(
        (
            "planner: hop lengths reached (target: within 3 cm, lands, rebalances)",
            "0.5, 0.6 m",
            "; ".join(cells),
        )
    )

    stages.update()
    stages.close()
    table = ["| quantity | paper (or independent implementation) | hopper_env |", "|---|---|---|"]
    table += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    text = "\n".join(table)
    (out / "table.md").write_text(text + "\n")
    print(text)
    print(f"\nfigures written to {out}/")


if __name__ == "__main__":
    main()
