//! What no input may do: integrate unstably without a flag, accept a state or model
//! that is not physical, build an absurd batch, or lose state in a snapshot.

use hopper_core::batch::{try_filled, MAX_THREADS};
use hopper_core::controller::balance::rest_state;
use hopper_core::state::{self, State};
use hopper_core::task::{Autoreset, EnvBatch, OwnedStepBuffers, TaskConfig};
use hopper_core::{Batch, Divergence, Error, Model, Params, Real, SimConfig};

/// Dropped from 5 cm with zero torque for 1 s: the final energy and divergence.
fn drop(p: Params, dt: Real) -> (Real, Real, Option<Divergence>) {
    let m = Model::new(p).unwrap();
    let mut b = Batch::new(vec![m], SimConfig { dt, ..SimConfig::default() }, 1).unwrap();
    let mut s = rest_state(&m, 0.0);
    s[state::Y] = 0.05;
    b.set_state(0, &s).unwrap();
    let e0 = hopper_core::dynamics::energy(&m, &s);
    let sub = ((1e-3 / dt).round() as usize).max(1);
    for _ in 0..(1.0 / (sub as Real * dt)) as usize {
        b.step(&[0.0], sub).unwrap();
    }
    let sys = b.system(0).unwrap();
    (e0, hopper_core::dynamics::energy(&m, sys.state()), sys.diverged())
}

#[test]
fn a_ground_too_stiff_or_damped_for_the_step_is_flagged_unstable() {
    let (e0, e, d) = drop(Params::default(), SimConfig::DEFAULT_DT);
    assert_eq!(d, None, "the paper's model at the default step is stable");
    assert!(e < e0, "the drop dissipates: {e0} -> {e}");
    for (p, dt) in [
        (Params { kn: 1e14, ..Params::default() }, SimConfig::DEFAULT_DT),
        (Params { dn: 1e9, ..Params::default() }, SimConfig::DEFAULT_DT),
        (Params::default(), 0.01),
    ] {
        let (_, _, d) = drop(p, dt);
        assert_eq!(d, Some(Divergence::Unstable), "{p:?} at dt = {dt}");
    }
    let (_, _, d) = drop(Params { kn: 1e20, ..Params::default() }, SimConfig::DEFAULT_DT);
    assert!(matches!(d, Some(Divergence::Unstable | Divergence::OutOfBounds)), "{d:?}");
}

#[test]
fn unphysical_states_models_and_sizes_are_refused() {
    let m = Model::default();
    let mut b = Batch::new(vec![m; 3], SimConfig::default(), 1).unwrap();
    let before: Vec<State> = b.systems().iter().map(|s| *s.state()).collect();
    let mut far = rest_state(&m, 0.0);
    far[state::Y] = 1e308;
    let deep = state::at_rest(0.0, -0.2, 1.5, 0.0);
    let ok = rest_state(&m, 0.0);
    for (idx, states, what) in [
        (vec![0, 1], vec![ok, far], "state"),
        (vec![0, 1], vec![ok, deep], "state"),
        (vec![1, 1], vec![ok, ok], "indices"),
    ] {
        match b.set_states(&idx, &states) {
            Err(Error::InvalidConfig { name, .. }) => assert_eq!(name, what),
            other => panic!("{what}: {other:?}"),
        }
    }
    let after: Vec<State> = b.systems().iter().map(|s| *s.state()).collect();
    assert_eq!(before, after, "nothing changed");
    assert!(matches!(
        Model::new(Params { l1: 1e308, ..Params::default() }),
        Err(Error::InvalidConfig { name: "params", .. })
    ));
    assert!(matches!(
        Model::new(Params { kn: 5e-324, ..Params::default() }),
        Err(Error::InvalidConfig { name: "params", .. })
    ));
    assert!(matches!(try_filled(usize::MAX / 8, 0u64, "x"), Err(Error::Memory { .. })));
    assert!(matches!(
        Batch::new(vec![m], SimConfig::default(), MAX_THREADS + 1),
        Err(Error::InvalidConfig { name: "num_threads", .. })
    ));
    let c = TaskConfig {
        mass_factor: (0.4, 0.4),
        params: Params { m1: 5e-324, ..Params::default() },
        ..TaskConfig::balance()
    };
    assert!(EnvBatch::new(1, c, 1).is_err(), "a randomised model that rounds to zero mass");
}

fn step(b: &mut EnvBatch, out: &mut OwnedStepBuffers, a: &[Real]) {
    b.step(a, Autoreset::SameStep, &mut out.view()).unwrap();
}

#[test]
fn snapshots_continue_bit_identically() {
    // Noise, pushes and randomised masses: the random streams are part of the state.
    let cfg = TaskConfig {
        noise_pos: 0.002,
        noise_vel: 0.02,
        push_rate: 2.0,
        mass_scale: 0.2,
        mu_range: (0.3, 0.8),
        ..TaskConfig::balance()
    };
    let n = 4;
    let mut a = EnvBatch::new(n, cfg, 1).unwrap();
    let d = cfg.obs_dim();
    let mut ba = OwnedStepBuffers::new(n, d).unwrap();
    for i in 0..n {
        a.reset(i, Some(100 + i as u64), None, None, &mut ba.obs[i * d..(i + 1) * d]).unwrap();
    }
    let actions: Vec<Real> = (0..n).map(|i| 0.1 * i as Real - 0.15).collect();
    for _ in 0..300 {
        step(&mut a, &mut ba, &actions);
    }
    let snap = a.snapshot().unwrap();
    let mut b = EnvBatch::from_snapshot(&snap, 2).unwrap();
    let mut bb = OwnedStepBuffers::new(n, d).unwrap();
    for _ in 0..2000 {
        step(&mut a, &mut ba, &actions);
        step(&mut b, &mut bb, &actions);
        assert_eq!(ba.obs, bb.obs);
        assert_eq!(ba.reward, bb.reward);
    }
    // The simulator batch, and refusals.
    let m = Model::default();
    let mut s = Batch::new(vec![m; 2], SimConfig::default(), 1).unwrap();
    s.set_state(0, &rest_state(&m, -1.0)).unwrap();
    s.step(&[3.0, -3.0], 400).unwrap();
    let mut t = Batch::from_snapshot(&s.snapshot().unwrap(), 1).unwrap();
    s.step(&[5.0, 1.0], 4000).unwrap();
    t.step(&[5.0, 1.0], 4000).unwrap();
    assert_eq!(s.system(0).unwrap().state(), t.system(0).unwrap().state());
    assert!(Batch::from_snapshot(b"HOPSNAP1\x01garbage", 1).is_err());
    assert!(Batch::from_snapshot(&snap, 1).is_err(), "a task snapshot is not a simulator's");
    let mut one = Batch::new(vec![m], SimConfig::default(), 1).unwrap();
    assert!(one.restore(&s.snapshot().unwrap()).is_err(), "size mismatch");
}
