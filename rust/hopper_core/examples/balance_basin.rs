//! The balance law's basin: Balance-task episodes (250 Hz, ±200 N m, 5 s, targets
//! q2d ∈ [−1.2, 0.6]) with larger start rates and with pushes, for eq (13), the
//! variants tried, and the recovery layer (`controller::recovery`), on robots lighter
//! or heavier than the model, and under the comparison's sensor noise levels. The
//! controller reads the true state, or in the noise columns the true state plus
//! Gaussian noise on the angles and positions / the rates (seeded per episode);
//! `robust=True` is the mass estimate with the recovery layer.
//! A fall is the task's: fallen, or the CoM below 0.25 m or over 0.4 m from the foot.
//!
//! Run: `cargo run --release -p hopper_core --example balance_basin > docs/balance_basin.txt`
use hopper_core::controller::adapt::{AdaptiveBalance, IdentifyConfig};
use hopper_core::controller::balance::BalanceGains;
use hopper_core::controller::recovery::Recovery;
use hopper_core::controller::stance::{affine, stance_part};
use hopper_core::measure::fallen;
use hopper_core::task::episode::Env;
use hopper_core::task::termination::{Termination, MAX_COM_OFFSET, MIN_COM_HEIGHT};
use hopper_core::task::TaskConfig;
use hopper_core::{Model, Real, State};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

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

/// A column: name, start rates, pushes per second, mass factor of the robot, first
/// seed, sensor noise on angles and positions / on rates.
type Condition = (&'static str, Real, Real, Real, u64, (Real, Real));

fn main() {
    let m = Model::default();
    // The recovery layer's settings were chosen on seeds 1000…, the columns on seeds
    // 5000… check them on episodes they were not chosen on.
    let conditions: [Condition; 12] = [
        ("start rates ±0.15 rad/s (the task's default)", 0.15, 0.0, 1.0, 1000, (0.0, 0.0)),
        ("start rates ±0.3 rad/s", 0.3, 0.0, 1.0, 1000, (0.0, 0.0)),
        ("start rates ±0.5 rad/s", 0.5, 0.0, 1.0, 1000, (0.0, 0.0)),
        ("start rates ±0.5 rad/s, seeds 5000…", 0.5, 0.0, 1.0, 5000, (0.0, 0.0)),
        ("pushes 0.5/s (2–6 N s)", 0.15, 0.5, 1.0, 1000, (0.0, 0.0)),
        ("pushes 0.5/s, seeds 5000…", 0.15, 0.5, 1.0, 5000, (0.0, 0.0)),
        ("pushes 1/s", 0.15, 1.0, 1.0, 1000, (0.0, 0.0)),
        ("masses ×0.8", 0.15, 0.0, 0.8, 1000, (0.0, 0.0)),
        ("masses ×1.2", 0.15, 0.0, 1.2, 1000, (0.0, 0.0)),
        ("sensor noise 0.002 / 0.02", 0.15, 0.0, 1.0, 1000, (0.002, 0.02)),
        ("sensor noise 0.005 / 0.05", 0.15, 0.0, 1.0, 1000, (0.005, 0.05)),
        ("sensor noise 0.01 / 0.1", 0.15, 0.0, 1.0, 1000, (0.01, 0.1)),
    ];
    // (name, pole spread, friction cone kept inside (None: not limited), mass-adaptive,
    // recovery layer: none, without its search, with it)
    let laws: [(&str, Real, Option<Real>, bool, u8); 8] = [
        ("eq (13), the paper's poles", 1.0, None, false, 0),
        ("eq (13), pole spread 2", 2.0, None, false, 0),
        ("eq (13), pole spread 3", 3.0, None, false, 0),
        ("eq (13) clamped to the friction cone of µ 0.3", 1.0, Some(0.3), false, 0),
        ("eq (13) × running mass estimate (robust=True before the recovery layer)", 1.0, None, true, 0),
        ("recovery layer, pole spreads only (no search)", 1.0, None, false, 1),
        ("recovery layer with its search", 1.0, None, false, 2),
        ("recovery layer with its search, × running mass estimate (robust=True)", 1.0, None, true, 2),
    ];
    let t0 = std::time::Instant::now();
    println!("# Balance basin of the analytic law\n");
    println!("{EPISODES} episodes per cell (seeds 1000… unless the column says otherwise; the recovery layer's settings were chosen on seeds 1000…). fell / recovered (within 0.01 in 5 s) / of the falls, the share in which the foot first slid over 5 mm or lifted off.\n");
    print!("| law |");
    for (name, ..) in conditions {
        print!(" {name} |");
    }
    println!("\n|---|{}", "---|".repeat(conditions.len()));
    for (law, spread, mu_cone, adaptive, layered) in laws {
        print!("| {law} |");
        for (_, vel, push, mass, seed0, (noise_pos, noise_vel)) in conditions {
            let cfg = TaskConfig {
                velocity_perturbation: vel,
                push_rate: push,
                mass_factor: (mass, mass),
                ..TaskConfig::balance()
            };
            // (fell, recovered, lost contact first) per episode; episodes run in parallel.
            let episodes: Vec<(bool, bool, bool)> = (0..EPISODES)
                .into_par_iter()
                .map(|k| {
                    let mut env = Env::new(m, k);
                    env.seed(seed0 + k as u64);
                    env.reset(&cfg, &[]).expect("a valid episode");
                    let (q1d, q2d) = env.ep.q_target;
                    let gains = BalanceGains::with_spread(&m, q1d, q2d, spread).expect("balanced target");
                    let mut slipped = false;
                    let mut estimate =
                        adaptive.then(|| AdaptiveBalance::new(IdentifyConfig::default().prior));
                    let mut recovery = (layered > 0).then(|| {
                        let mut r = Recovery::new(&m, gains).expect("balanced target");
                        r.search = r.search.filter(|_| layered == 2);
                        r
                    });
                    let mut rng = ChaCha8Rng::seed_from_u64(seed0 + k as u64);
                    for _ in 0..cfg.max_steps() {
                        let truth = *env.sys.state();
                        let c = env.sys.contact();
                        slipped |=
                            !c.in_contact || (truth[hopper_core::state::X] - env.ep.x_start).abs() > 5e-3;
                        let mut s = truth;
                        if noise_pos > 0.0 {
                            for i in 0..8 {
                                let z: Real = StandardNormal.sample(&mut rng);
                                s[i] += if i < 4 { noise_pos } else { noise_vel } * z;
                            }
                        }
                        let period = cfg.control_period;
                        let mut law = |limit| match &mut recovery {
                            Some(r) => r.torque(&m, &s, period, limit),
                            None => gains.torque(&m, &s),
                        };
                        let mut tau = match &mut estimate {
                            Some(a) => a.act_with(&m, &s, period, cfg.torque_limit, law),
                            None => law(cfg.torque_limit),
                        };
                        if let Some(mu) = mu_cone {
                            if let Some((lo, hi)) = cone(&m, &s, mu, 20.0, cfg.torque_limit) {
                                tau = tau.clamp(lo, hi);
                            }
                        }
                        let out = env.step(&cfg, tau / cfg.torque_limit);
                        if out.termination.is_some() || out.truncated {
                            let fell = out.termination == Some(Termination::Fell);
                            return (fell, env.ep.recovered_at.is_some(), fell && slipped);
                        }
                    }
                    (false, env.ep.recovered_at.is_some(), false)
                })
                .collect();
            let count = |f: fn(&(bool, bool, bool)) -> bool| episodes.iter().filter(|e| f(e)).count();
            let (fell, recovered, lost_contact) = (count(|e| e.0), count(|e| e.1), count(|e| e.2));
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
    causes(&m);
    println!("\n[{:.0} s]", t0.elapsed().as_secs_f64());
}

/// What ends eq (13)'s falls from start rates of ±0.5 rad/s: the task's three fall
/// conditions counted apart, on the Balance robot and on one with unlimited friction
/// and torque (so that neither contact nor the actuator is what limits the law).
fn causes(m: &Model) {
    println!("\n## What ends eq (13)'s falls from start rates ±0.5 rad/s\n");
    println!("{EPISODES} episodes (seeds 1000…): falls, and of them: knee or head on the ground / CoM below {MIN_COM_HEIGHT} m / CoM over {MAX_COM_OFFSET} m from the foot.\n");
    println!("| robot | falls | knee or head down | CoM low | CoM far |\n|---|---|---|---|---|");
    for (name, mu, limit) in [("µ 0.4, ±200 N m (the task's)", 0.4, 200.0), ("µ 3, ±2000 N m", 3.0, 2000.0)]
    {
        let cfg = TaskConfig {
            velocity_perturbation: 0.5,
            torque_limit: limit,
            mu_range: (mu, mu),
            ..TaskConfig::balance()
        };
        let why: Vec<Option<usize>> = (0..EPISODES)
            .into_par_iter()
            .map(|k| {
                let mut env = Env::new(*m, k);
                env.seed(1000 + k as u64);
                env.reset(&cfg, &[]).expect("a valid episode");
                let (q1d, q2d) = env.ep.q_target;
                let gains = BalanceGains::new(m, q1d, q2d).expect("balanced target");
                for _ in 0..cfg.max_steps() {
                    let tau = gains.torque(m, env.sys.state());
                    let out = env.step(&cfg, (tau / cfg.torque_limit).clamp(-1.0, 1.0));
                    if out.termination == Some(Termination::Fell) {
                        let s = env.sys.state();
                        let r = hopper_core::dynamics::com_offset(m, s);
                        return Some(if fallen(m, s) {
                            0
                        } else if r[1] < MIN_COM_HEIGHT {
                            1
                        } else {
                            2
                        });
                    }
                    if out.termination.is_some() || out.truncated {
                        break;
                    }
                }
                None
            })
            .collect();
        let n = |c: usize| why.iter().filter(|w| **w == Some(c)).count();
        println!("| {name} | {} | {} | {} | {} |", why.iter().flatten().count(), n(0), n(1), n(2));
    }
}
