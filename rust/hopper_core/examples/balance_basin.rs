//! The balance law's basin: Balance-task episodes (250 Hz, ±200 N m, 5 s, targets
//! q2d ∈ [−1.2, 0.6]) with larger start rates and with pushes, for eq (13) and the
//! variants tried so far, and on robots lighter or heavier than the model. The
//! controller reads the true state (no sensor noise).
//! A fall is the task's: fallen, or the CoM below 0.25 m or over 0.4 m from the foot.
//!
//! Run: `cargo run --release -p hopper_core --example balance_basin > docs/balance_basin.txt`
use hopper_core::controller::adapt::{AdaptiveBalance, IdentifyConfig};
use hopper_core::controller::balance::BalanceGains;
use hopper_core::controller::stance::{affine, stance_part};
use hopper_core::task::episode::Env;
use hopper_core::task::termination::Termination;
use hopper_core::task::TaskConfig;
use hopper_core::{Model, Real, State};

const EPISODES: usize = 200;

/// The torque limits that keep the stance ground force inside the friction cone of
/// `mu` with at least `fmin` of normal force, if there are any.
fn cone(m: &Model, s: &State, mu: Real, fmin: Real, limit: Real) -> Option<(Real, Real)> {
    let a = affine(m, &stance_part(s));
    let (mut lo, mut hi) = (-limit, limit);
    // Each constraint reads g0 + g1 τ ≤ 0.
    for (g0, g1) in [
        (a.f0[0] - mu * a.f0[1], a.f1[0] - mu * a.f1[1]),
        (-a.f0[0] - mu * a.f0[1], -a.f1[0] - mu * a.f1[1]),
        (fmin - a.f0[1], -a.f1[1]),
    ] {
        if g1 > 1e-12 {
            hi = hi.min(-g0 / g1);
        } else if g1 < -1e-12 {
            lo = lo.max(-g0 / g1);
        }
    }
    (lo <= hi).then_some((lo, hi))
}

fn main() {
    let m = Model::default();
    // (name, start rates, pushes per second, mass factor of the robot)
    let conditions: [(&str, Real, Real, Real); 7] = [
        ("start rates ±0.15 rad/s (the task's default)", 0.15, 0.0, 1.0),
        ("start rates ±0.3 rad/s", 0.3, 0.0, 1.0),
        ("start rates ±0.5 rad/s", 0.5, 0.0, 1.0),
        ("pushes 0.5/s (2–6 N s)", 0.15, 0.5, 1.0),
        ("pushes 1/s", 0.15, 1.0, 1.0),
        ("masses ×0.8", 0.15, 0.0, 0.8),
        ("masses ×1.2", 0.15, 0.0, 1.2),
    ];
    // (name, pole spread, friction cone kept inside (None: not limited), mass-adaptive)
    let laws: [(&str, Real, Option<Real>, bool); 5] = [
        ("eq (13), the paper's poles", 1.0, None, false),
        ("eq (13), pole spread 2", 2.0, None, false),
        ("eq (13), pole spread 3", 3.0, None, false),
        ("eq (13) clamped to the friction cone of µ 0.3", 1.0, Some(0.3), false),
        ("eq (13) × running mass estimate (robust=True)", 1.0, None, true),
    ];
    println!("# Balance basin of the analytic law\n");
    println!("{EPISODES} episodes per cell (seeds 1000…). fell / recovered (within 0.01 in 5 s) / of the falls, the share in which the foot first slid over 5 mm or lifted off.\n");
    print!("| law |");
    for (name, ..) in conditions {
        print!(" {name} |");
    }
    println!("\n|---|{}", "---|".repeat(conditions.len()));
    for (law, spread, mu_cone, adaptive) in laws {
        print!("| {law} |");
        for (_, vel, push, mass) in conditions {
            let cfg = TaskConfig {
                velocity_perturbation: vel,
                push_rate: push,
                mass_factor: (mass, mass),
                ..TaskConfig::balance()
            };
            let (mut fell, mut recovered, mut lost_contact) = (0, 0, 0);
            for k in 0..EPISODES {
                let mut env = Env::new(m, k);
                env.seed(1000 + k as u64);
                env.reset(&cfg, &[]).expect("a valid episode");
                let (q1d, q2d) = env.ep.q_target;
                let gains = BalanceGains::with_spread(&m, q1d, q2d, spread).expect("balanced target");
                let mut slipped = false;
                let mut estimate = adaptive.then(|| AdaptiveBalance::new(IdentifyConfig::default().prior));
                for _ in 0..cfg.max_steps() {
                    let s = *env.sys.state();
                    let c = env.sys.contact();
                    slipped |= !c.in_contact || (s[hopper_core::state::X] - env.ep.x_start).abs() > 5e-3;
                    let mut tau = match &mut estimate {
                        Some(a) => a.act(&m, &gains, &s, cfg.control_period, cfg.torque_limit),
                        None => gains.torque(&m, &s),
                    };
                    if let Some(mu) = mu_cone {
                        if let Some((lo, hi)) = cone(&m, &s, mu, 20.0, cfg.torque_limit) {
                            tau = tau.clamp(lo, hi);
                        }
                    }
                    let out = env.step(&cfg, tau / cfg.torque_limit);
                    if out.termination.is_some() || out.truncated {
                        if out.termination == Some(Termination::Fell) {
                            fell += 1;
                            lost_contact += slipped as usize;
                        }
                        break;
                    }
                }
                recovered += env.ep.recovered_at.is_some() as usize;
            }
            let pct = |k: usize, n: usize| 100.0 * k as Real / n.max(1) as Real;
            print!(
                " {:.1} % / {:.1} % / {:.0} % |",
                pct(fell, EPISODES),
                pct(recovered, EPISODES),
                pct(lost_contact, fell)
            );
        }
        println!();
    }
}
