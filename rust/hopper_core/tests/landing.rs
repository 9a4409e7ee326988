//! A 2 m/s landing impact: bounded penetration, rebalancing, a clean lift-off
//! later, and agreement between the default step and half of it.

use std::f64::consts::FRAC_PI_2;

use hopper_core::controller::balance::{balanced_q1, BalanceGains};
use hopper_core::state::{self, at_rest, State};
use hopper_core::{Model, Real, SimConfig, System};

struct Trace {
    states: Vec<State>,
    max_penetration: Real,
    min_fy_in_contact: Real,
    touchdown: Option<Real>,
    liftoff: Option<Real>,
    airborne_after_liftoff: bool,
}

/// Drops the crouched hopper so that it lands at 2 m/s, balances it, and at 1.5 s
/// straightens the knee hard (a crude jump) so that the foot must leave the ground.
fn drop_and_jump(dt: Real) -> Trace {
    let m = Model::default();
    let q2 = -FRAC_PI_2;
    let gains = BalanceGains::for_knee_angle(&m, q2).unwrap();
    let drop = 2.0_f64.powi(2) / (2.0 * m.params.g);
    let mut sys = System::new(m);
    sys.set_state(&at_rest(0.0, drop, balanced_q1(&m, q2), q2), 0).unwrap();
    let cfg = SimConfig { dt, ..SimConfig::default() };
    let sub = (1e-3 / dt).round() as usize;
    let mut tr = Trace {
        states: vec![],
        max_penetration: 0.0,
        min_fy_in_contact: Real::INFINITY,
        touchdown: None,
        liftoff: None,
        airborne_after_liftoff: true,
    };
    for k in 0..2000 {
        let t = k as Real * 1e-3;
        let tau = if (1.5..1.62).contains(&t) { 150.0 } else { gains.torque(&m, sys.state()) };
        for j in 0..sub {
            sys.advance(&cfg, tau, 1);
            assert!(sys.diverged().is_none());
            let now = t + (j + 1) as Real * dt;
            let c = *sys.contact();
            tr.max_penetration = tr.max_penetration.max(-sys.state()[state::Y]);
            if c.in_contact {
                tr.touchdown.get_or_insert(now);
                tr.min_fy_in_contact = tr.min_fy_in_contact.min(c.fy);
                if tr.liftoff.is_some() {
                    tr.airborne_after_liftoff = false;
                }
            } else if tr.touchdown.is_some() && tr.liftoff.is_none() && now > 1.5 {
                tr.liftoff = Some(now);
            }
            assert!(c.fy >= 0.0, "the ground pulled the foot: Fy = {}", c.fy);
        }
        tr.states.push(*sys.state());
    }
    tr
}

#[test]
fn landing_is_bounded_and_lift_off_is_clean() {
    let tr = drop_and_jump(SimConfig::DEFAULT_DT);
    let td = tr.touchdown.expect("never touched down");
    assert!((0.15..0.25).contains(&td), "touchdown at {td} s");
    // Standing compresses 0.70 mm; the 2 m/s impact must stay within a few mm.
    assert!(tr.max_penetration < 5e-3, "penetrated {} m", tr.max_penetration);
    // Rebalanced before the jump: back at the crouched target, at rest.
    let s = tr.states[1490];
    assert!((s[state::Q2] + FRAC_PI_2).abs() < 0.1, "knee at {} before the jump", s[state::Q2]);
    assert!(s[state::W1].abs() < 0.1 && s[state::W2].abs() < 0.1 && s[state::VX].abs() < 1e-3);
    // The jump leaves the ground, and the ground never holds the foot back.
    let lo = tr.liftoff.expect("never lifted off");
    assert!((1.5..1.7).contains(&lo), "lift-off at {lo} s");
    assert!(tr.airborne_after_liftoff, "foot returned to the ground after lift-off");
    let end = tr.states.last().unwrap();
    assert!(end[state::Y] > 0.05, "foot only {} m up", end[state::Y]);
}

#[test]
fn default_step_and_half_step_agree() {
    let a = drop_and_jump(SimConfig::DEFAULT_DT);
    let b = drop_and_jump(0.5 * SimConfig::DEFAULT_DT);
    let worst =
        |i: usize| a.states.iter().zip(&b.states).map(|(x, y)| (x[i] - y[i]).abs()).fold(0.0, Real::max);
    // Stated tolerance: 1e-3 rad in the joint angles and 0.5 mm in the foot position
    // over the whole 2 s (landing, balance, jump and flight; measured 3.2e-4 rad and
    // 0.16 mm), 1 % on the peak penetration, 1 ms on touchdown and lift-off.
    assert!(
        worst(state::Q1) < 1e-3 && worst(state::Q2) < 1e-3,
        "angles differ by {} / {}",
        worst(2),
        worst(3)
    );
    assert!(worst(state::X) < 5e-4 && worst(state::Y) < 5e-4, "foot differs by {} / {}", worst(0), worst(1));
    assert!((a.max_penetration - b.max_penetration).abs() < 0.01 * b.max_penetration);
    assert!((a.touchdown.unwrap() - b.touchdown.unwrap()).abs() <= 1e-3);
    assert!((a.liftoff.unwrap() - b.liftoff.unwrap()).abs() <= 1e-3);
}
