//! Accuracy and cost of the integrators on the motions this project simulates.
//!
//! Run: `cargo run --release -p hopper_core --example integrator_study`
//!
//! Each scenario runs a balance controller (eq 13) at 1 kHz with zero-order hold,
//! and is compared, sample by sample every 1 ms, with RK4 at h = 1e-5 s:
//! * `landing`: upright, dropped from 0.204 m (lands at 2 m/s), rebalanced, 2 s;
//! * `hard-landing`: the same from 0.555 m (3.3 m/s, a 0.5 m hop's touchdown speed);
//! * `crouch-to-upright`: balanced crouched, balance controller for upright, 4 s.
//!
//! Reported: max |q1|, |q2| error [rad] and max foot-x error [m] over the run, and
//! wall time per physics step.

use std::f64::consts::FRAC_PI_2;
use std::time::Instant;

use hopper_core::controller::balance::{balanced_q1, BalanceGains};
use hopper_core::integrator::{rk4_step, step};
use hopper_core::state::{at_rest, State};
use hopper_core::{Model, Real};

fn run(m: &Model, s0: State, gains: &BalanceGains, secs: Real, guarded: bool, h: Real) -> (Vec<State>, f64) {
    let control = 1e-3;
    let sub = (control / h).round() as usize;
    let mut s = s0;
    let mut out = vec![s];
    let t0 = Instant::now();
    let n = (secs / control).round() as usize;
    for _ in 0..n {
        let tau = gains.torque(m, &s);
        for _ in 0..sub {
            s = if guarded { step(m, &s, tau, h) } else { rk4_step(m, &s, tau, h) };
        }
        out.push(s);
    }
    let per_step = t0.elapsed().as_secs_f64() / (n * sub) as f64;
    (out, per_step)
}

fn main() {
    let m = Model::default();
    let up = BalanceGains::new(&m, FRAC_PI_2, 0.0).unwrap();
    let q2c = -FRAC_PI_2;
    let crouched = at_rest(0.0, -6.98629e-4, balanced_q1(&m, q2c), q2c);
    let scenarios: [(&str, State, Real); 3] = [
        ("landing", at_rest(0.0, 0.204, FRAC_PI_2 - 0.02, 0.0), 2.0),
        ("hard-landing", at_rest(0.0, 0.555, FRAC_PI_2 - 0.02, 0.0), 2.0),
        ("crouch-to-upright", crouched, 4.0),
    ];
    // (guarded, h): plain RK4 and RK4 with the stability guard of `integrator::step`.
    let candidates: [(bool, Real); 8] = [
        (false, 1e-4),
        (false, 2.5e-4),
        (false, 5e-4),
        (false, 1e-3),
        (true, 1e-4),
        (true, 2.5e-4),
        (true, 5e-4),
        (true, 1e-3),
    ];
    for (name, s0, secs) in scenarios {
        let (reference, _) = run(&m, s0, &up, secs, false, 1e-5);
        println!("\n{name} ({secs} s), error against RK4 h=1e-5:");
        println!(
            "{:<8} {:>8} {:>12} {:>12} {:>12} {:>10} {:>14}",
            "method", "h [s]", "max|dq1|", "max|dq2|", "max|dx|", "ns/step", "ns/sim-ms"
        );
        for (guarded, h) in candidates {
            let name = if guarded { "guarded" } else { "rk4" };
            let (traj, per_step) = run(&m, s0, &up, secs, guarded, h);
            let finite = traj.iter().all(|s| s.iter().all(|v| v.is_finite()));
            let err =
                |i: usize| traj.iter().zip(&reference).map(|(a, b)| (a[i] - b[i]).abs()).fold(0.0, Real::max);
            if !finite || err(2) > 1.0 {
                println!("{:<8} {:>8.1e} {:>12}", name, h, "unstable");
                continue;
            }
            println!(
                "{:<8} {:>8.1e} {:>12.2e} {:>12.2e} {:>12.2e} {:>10.0} {:>14.0}",
                name,
                h,
                err(2),
                err(3),
                err(0),
                per_step * 1e9,
                per_step * 1e9 * 1e-3 / h
            );
        }
    }
}
