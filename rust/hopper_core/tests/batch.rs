//! Batch contracts: a batch equals single systems bit for bit whatever the thread
//! count, bad input advances nothing, and a diverging system is isolated.

use hopper_core::controller::balance::BalanceGains;
use hopper_core::state::{self, at_rest, State};
use hopper_core::{Batch, Divergence, Error, Model, Params, Real, SimConfig, System};

/// A varied set of starts: drops, crouches, pushes and tilts; varied µ.
fn starts(n: usize) -> (Vec<Model>, Vec<State>) {
    let mut models = Vec::new();
    let mut states = Vec::new();
    for i in 0..n {
        let f = i as Real / n as Real;
        let q2 = -1.5 * f;
        let q1 =
            hopper_core::controller::balance::balanced_q1(&Model::default(), q2) + 0.05 * (7.0 * f).sin();
        let mut s = at_rest(0.0, 0.2 * f - 6.9e-4, q1, q2);
        s[state::VX] = 0.5 * (13.0 * f).cos();
        s[state::W1] = (5.0 * f).sin();
        states.push(s);
        models.push(Model::new(Params { mu: 0.2 + 0.6 * f, ..Params::default() }).unwrap());
    }
    (models, states)
}

fn torques(batch: &Batch, k: usize) -> Vec<Real> {
    batch
        .systems()
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let g = BalanceGains::new(&s.model, std::f64::consts::FRAC_PI_2, 0.0).unwrap();
            g.torque(&s.model, s.state()).clamp(-150.0, 150.0) + 5.0 * ((i + k) as Real).sin()
        })
        .collect()
}

/// Final states, and how many system-steps ended slipping and airborne.
fn run_batch(n: usize, threads: usize, steps: usize, substeps: usize) -> (Vec<State>, usize, usize) {
    let (models, states) = starts(n);
    let mut b = Batch::new(models, SimConfig::default(), threads).unwrap();
    b.set_states(&(0..n).collect::<Vec<_>>(), &states).unwrap();
    let (mut slipping, mut airborne) = (0, 0);
    for k in 0..steps {
        let tau = torques(&b, k);
        b.step(&tau, substeps).unwrap();
        slipping += b.systems().iter().filter(|s| s.contact().slipping).count();
        airborne += b.systems().iter().filter(|s| !s.contact().in_contact).count();
    }
    (b.systems().iter().map(|s| *s.state()).collect(), slipping, airborne)
}

#[test]
fn batch_equals_singles_bit_for_bit_for_any_thread_count() {
    let (n, steps, sub) = (300, 200, 40);
    let (one, slipping, airborne) = run_batch(n, 1, steps, sub);
    // The run exercises stick, slip and flight.
    assert!(slipping > 0 && airborne > 0, "slipping {slipping}, airborne {airborne}");
    for threads in [2, 3] {
        let (many, _, _) = run_batch(n, threads, steps, sub);
        assert!(one
            .iter()
            .zip(&many)
            .all(|(a, b)| a.iter().zip(b.iter()).all(|(x, y)| x.to_bits() == y.to_bits())));
    }
    // The same systems stepped alone, one by one.
    let (models, states) = starts(n);
    let cfg = SimConfig::default();
    for (i, (m, s0)) in models.into_iter().zip(states).enumerate() {
        let mut sys = System::new(m);
        sys.set_state(&s0, 0).unwrap();
        for k in 0..steps {
            // the same torque law the batch gave this system
            let g = BalanceGains::new(&m, std::f64::consts::FRAC_PI_2, 0.0).unwrap();
            let tau = g.torque(&m, sys.state()).clamp(-150.0, 150.0) + 5.0 * ((i + k) as Real).sin();
            sys.advance(&cfg, tau, sub);
        }
        let a = one[i];
        assert!(
            a.iter().zip(sys.state().iter()).all(|(x, y)| x.to_bits() == y.to_bits()),
            "system {i} differs"
        );
    }
}

#[test]
fn bad_torque_advances_nothing() {
    let (models, states) = starts(8);
    let mut b = Batch::new(models, SimConfig::default(), 1).unwrap();
    b.set_states(&(0..8).collect::<Vec<_>>(), &states).unwrap();
    let before: Vec<State> = b.systems().iter().map(|s| *s.state()).collect();
    let mut tau = vec![0.0; 8];
    tau[5] = Real::NAN;
    assert_eq!(b.step(&tau, 4), Err(Error::NonFinite { what: "torque", index: 5, component: None }));
    tau[5] = Real::INFINITY;
    assert!(b.step(&tau, 4).unwrap_err().to_string().contains("system 5"));
    assert!(matches!(b.step(&[0.0; 7], 4), Err(Error::Shape { expected: 8, got: 7, .. })));
    let after: Vec<State> = b.systems().iter().map(|s| *s.state()).collect();
    assert_eq!(before, after);
}

#[test]
fn bad_state_is_rejected_whole() {
    let (models, states) = starts(4);
    let mut b = Batch::new(models, SimConfig::default(), 1).unwrap();
    let before: Vec<State> = b.systems().iter().map(|s| *s.state()).collect();
    let mut bad = states.clone();
    bad[2][state::W2] = Real::NAN;
    let e = b.set_states(&[0, 1, 2, 3], &bad).unwrap_err();
    assert_eq!(e, Error::NonFinite { what: "state", index: 2, component: Some(state::W2) });
    assert!(matches!(b.set_state(9, &states[0]), Err(Error::Index { index: 9, len: 4 })));
    assert_eq!(before, b.systems().iter().map(|s| *s.state()).collect::<Vec<_>>());
}

#[test]
fn diverging_system_is_flagged_and_isolated() {
    let (models, states) = starts(64);
    let cfg = SimConfig::default();
    let reference = {
        let mut b = Batch::new(models.clone(), cfg, 2).unwrap();
        b.set_states(&(0..64).collect::<Vec<_>>(), &states).unwrap();
        b.step(&[10.0; 64], 100).unwrap();
        b.systems().iter().map(|s| *s.state()).collect::<Vec<_>>()
    };
    let mut b = Batch::new(models, cfg, 2).unwrap();
    let mut bad = states.clone();
    // System 7 hits the ground at 500 m/s: it goes through the divergence bound at once.
    bad[7][state::Y] = 0.0;
    bad[7][state::VY] = -500.0;
    b.set_states(&(0..64).collect::<Vec<_>>(), &bad).unwrap();
    let last_good = *b.systems()[7].state();
    b.step(&[10.0; 64], 100).unwrap();
    assert_eq!(b.systems()[7].diverged(), Some(Divergence::Penetration));
    assert_eq!(*b.systems()[7].state(), last_good, "a diverged system keeps its last good state");
    for (i, s) in b.systems().iter().enumerate().filter(|(i, _)| *i != 7) {
        assert!(s.diverged().is_none());
        assert_eq!(*s.state(), reference[i], "system {i} was disturbed");
    }
    // Resetting the state clears the flag.
    b.set_state(7, &states[7]).unwrap();
    assert!(b.systems()[7].diverged().is_none());
}

#[test]
fn invalid_configs_are_rejected() {
    let m = vec![Model::default()];
    for (cfg, name) in [
        (SimConfig { dt: 0.0, ..SimConfig::default() }, "dt"),
        (SimConfig { dt: Real::NAN, ..SimConfig::default() }, "dt"),
        (SimConfig { max_penetration: -1.0, ..SimConfig::default() }, "max_penetration"),
    ] {
        let e = Batch::new(m.clone(), cfg, 1).err().unwrap();
        assert!(e.to_string().contains(&format!("`{name}`")), "{e}");
    }
    assert!(Batch::new(vec![], SimConfig::default(), 1).is_err());
}

/// A system's state, contact forces (as bits) and divergence.
type Outcome = (State, [u64; 3], Option<Divergence>);

/// Every system's outcome after 120 calls, with lanes at most `width` wide: drops hard
/// enough for the stability guard to split steps, one system that diverges, a batch
/// size that leaves a partial group; and how many system-steps needed a split.
fn run_at_width(width: usize, threads: usize) -> (Vec<Outcome>, usize) {
    hopper_core::lanes::limit_width(width);
    let n = 37;
    let (models, mut states) = starts(n);
    for (i, s) in states.iter_mut().enumerate().filter(|(i, _)| i % 5 == 0) {
        s[state::Y] = 0.05;
        s[state::VY] = -3.0 - 0.1 * i as Real;
    }
    states[11][state::Y] = 0.0;
    states[11][state::VY] = -500.0;
    let mut b = Batch::new(models, SimConfig::default(), threads).unwrap();
    b.set_states(&(0..n).collect::<Vec<_>>(), &states).unwrap();
    let mut split = 0;
    for k in 0..120 {
        let tau = torques(&b, k);
        // Some calls with enough work for the threads to split them (37 × 460 substeps).
        b.step(&tau, if k % 10 == 0 { 460 } else { 1 + k % 9 }).unwrap();
        split += b
            .systems()
            .iter()
            .filter(|s| s.diverged().is_none())
            .filter(|s| hopper_core::integrator::split_count(&s.model, s.state(), 2.5e-4) > 1)
            .count();
    }
    hopper_core::lanes::limit_width(hopper_core::lanes::MAX_LANES);
    let out = b
        .systems()
        .iter()
        .map(|s| {
            let c = s.contact();
            (*s.state(), [c.fx.to_bits(), c.fy.to_bits(), c.u_dot.to_bits()], s.diverged())
        })
        .collect();
    (out, split)
}

#[test]
fn every_lane_width_gives_the_same_bits() {
    let (one, split) = run_at_width(1, 1);
    assert!(split > 0, "no step needed the stability guard's split");
    assert_eq!(one[11].2, Some(Divergence::Penetration));
    for (width, threads) in [(4, 1), (8, 1), (8, 2)] {
        let (other, _) = run_at_width(width, threads);
        for (i, (a, b)) in one.iter().zip(&other).enumerate() {
            let same = a.0.iter().zip(b.0.iter()).all(|(x, y)| x.to_bits() == y.to_bits());
            assert!(
                same && a.1 == b.1 && a.2 == b.2,
                "system {i} differs at {width} lanes, {threads} threads"
            );
        }
    }
}
