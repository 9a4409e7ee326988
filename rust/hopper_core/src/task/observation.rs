//! The observation vector: named indices, names and bounds (exported to Python, so
//! no layout is typed twice), and its encoding from a state. Version 0 of the tasks
//! observes the first [`DIM_V0`] components; version 1 adds the goal-relative ones
//! (errors from the balanced configuration and Ẋ), with which the balance law of eq
//! (13) is a linear function of the observation; Hop-v1 also observes the time since
//! the episode began ([`TIME`]), the index of the launch reference the analytic
//! controller tracks; HopSequence-v0 (whose first version starts there) also the length
//! of the next hop ([`NEXT_TARGET`]).

use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::dynamics::{angular_momentum, com_offset, com_offset_rate};
use crate::math::Real;
use crate::params::Model;
use crate::state;
use crate::system::System;

use super::config::TaskKind;

// The first eight components are the state's (x … q̇2), x taken relative to the foot's
// position at reset; see `crate::state` for each one's meaning and unit.
pub use crate::state::{Q1, Q2, VX, VY, W1, W2, X, Y};
/// Foot contact switch (normal force > 0): 0 or 1.
pub const CONTACT: usize = 8;
/// X, CoM offset from the foot (eq 8) \[m\].
pub const COM_OFFSET: usize = 9;
/// L, angular momentum about the foot (eq 9) [kg m²/s].
pub const ANGULAR_MOMENTUM: usize = 10;
/// The episode's target: knee angle q2d \[rad\] (Balance) or hop length LH \[m\] (Hop).
pub const TARGET: usize = 11;
/// v1: q1 − q1d, lower-link angle from the balanced configuration to recover (Balance)
/// or to land in (Hop) \[rad\].
pub const Q1_ERROR: usize = 12;
/// v1: q2 − q2d \[rad\].
pub const Q2_ERROR: usize = 13;
/// v1: q1d, the balanced configuration's lower-link angle (eq 8 with X = 0) \[rad\].
pub const Q1_TARGET: usize = 14;
/// v1: Ẋ, rate of the CoM offset from the foot [m/s] (eq 13's feedback term).
pub const COM_OFFSET_RATE: usize = 15;
/// Hop-v1: time since the episode began (HopSequence: since the current hop began,
/// i.e. since the previous one rebalanced) \[s\]. A hop is a timed motion (the launch
/// tracks a reference indexed by time, eq 18), which the state alone does not tell.
pub const TIME: usize = 16;
/// HopSequence: the length of the hop after the current one, 0 if the current one is
/// the last \[m\] (with it a policy may plan one hop ahead).
pub const NEXT_TARGET: usize = 17;

/// Size of the full observation (the largest version's: HopSequence-v0's).
pub const DIM: usize = 18;
/// Size of Hop-v1's observation: Balance-v1's and the time.
pub const DIM_HOP_V1: usize = 17;
/// Size of version 0's observation: the first components.
pub const DIM_V0: usize = 12;
/// Size of Balance-v1's observation: v0's and the goal-relative components.
pub const DIM_V1: usize = 16;

/// Observation size of `kind`'s env version `version`: the first components of [`NAMES`].
pub fn dim(kind: TaskKind, version: u32) -> usize {
    match (kind, version) {
        // HopSequence starts at Hop-v1's observation (its v0 is the first version).
        (TaskKind::HopSequence, _) => DIM,
        (_, 0) => DIM_V0,
        (TaskKind::Balance, _) => DIM_V1,
        (TaskKind::Hop, _) => DIM_HOP_V1,
    }
}

/// Names of the components, in index order.
pub const NAMES: [&str; DIM] = [
    "x",
    "y",
    "q1",
    "q2",
    "xdot",
    "ydot",
    "q1dot",
    "q2dot",
    "contact",
    "X",
    "L",
    "target",
    "q1_error",
    "q2_error",
    "q1d",
    "Xdot",
    "time",
    "next_target",
];

/// Upper bounds of the observation space (the lower bounds are their negatives, but 0
/// for the contact switch and the time).
pub const HIGH: [f32; DIM] = [
    5.0,
    3.0,
    2.0 * std::f32::consts::PI,
    2.0 * std::f32::consts::PI,
    20.0,
    20.0,
    60.0,
    120.0,
    1.0,
    1.5,
    60.0,
    3.0,
    2.0 * std::f32::consts::PI,
    2.0 * std::f32::consts::PI,
    std::f32::consts::PI,
    30.0,
    // Past this a Hop episode has long been truncated (12 s by default).
    1000.0,
    3.0,
];

/// Lower bounds of the observation space.
pub const LOW: [f32; DIM] = {
    let mut low = [0.0; DIM];
    let mut i = 0;
    while i < DIM {
        low[i] = -HIGH[i];
        i += 1;
    }
    low[CONTACT] = 0.0;
    low[TIME] = 0.0;
    low
};

/// Sensor noise on the measured state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorNoise {
    /// Std on x, y, q1, q2 [m, rad].
    pub pos: Real,
    /// Std on ẋ, ẏ, q̇1, q̇2 [m/s, rad/s].
    pub vel: Real,
}

/// What the episode defines that the observation reports.
#[derive(Debug, Clone, Copy)]
pub struct Goal {
    /// Foot x at the start: the origin of the observed x \[m\].
    pub x_start: Real,
    /// The target (index [`TARGET`]).
    pub target: Real,
    /// The balanced configuration `(q1d, q2d)` the errors are taken from.
    pub q_target: (Real, Real),
    /// The length of the hop after this one, if there is one (index [`NEXT_TARGET`]) \[m\].
    pub next_target: Option<Real>,
    /// Time since the episode (HopSequence: the current hop) began (index [`TIME`]) \[s\].
    pub time: Real,
}

/// Writes the observation of `sys` into `obs` (the first `obs.len()` components of
/// [`NAMES`]): its state relative to the foot start, with noise drawn from `rng`, then
/// X, L and Ẋ computed from the noisy values with the nominal model, as a controller on
/// the robot would. The noise draws do not depend on the version.
pub fn encode(
    nominal: &Model,
    sys: &System,
    goal: Goal,
    noise: SensorNoise,
    rng: &mut ChaCha8Rng,
    obs: &mut [f32],
) {
    let in_contact = sys.contact().in_contact;
    let mut o = *sys.state();
    o[state::X] -= goal.x_start;
    if noise.pos > 0.0 || noise.vel > 0.0 {
        // `0 + std z`, exactly what `Normal::new(0, std).sample` computes, without its
        // fallible constructor; a zero std draws nothing, so the stream is unchanged.
        for k in 0..4 {
            if noise.pos > 0.0 {
                let z: Real = StandardNormal.sample(rng);
                o[k] += 0.0 + noise.pos * z;
            }
            if noise.vel > 0.0 {
                let z: Real = StandardNormal.sample(rng);
                o[4 + k] += 0.0 + noise.vel * z;
            }
        }
    }
    let mut full = [0.0f32; DIM];
    for k in 0..8 {
        full[k] = o[k] as f32;
    }
    full[CONTACT] = if in_contact { 1.0 } else { 0.0 };
    full[COM_OFFSET] = com_offset(nominal, &o)[0] as f32;
    full[ANGULAR_MOMENTUM] = angular_momentum(nominal, &o) as f32;
    full[TARGET] = goal.target as f32;
    if obs.len() > DIM_V0 {
        let (q1d, q2d) = goal.q_target;
        full[Q1_ERROR] = (o[state::Q1] - q1d) as f32;
        full[Q2_ERROR] = (o[state::Q2] - q2d) as f32;
        full[Q1_TARGET] = q1d as f32;
        full[COM_OFFSET_RATE] = com_offset_rate(nominal, &o)[0] as f32;
    }
    full[TIME] = goal.time as f32;
    full[NEXT_TARGET] = goal.next_target.unwrap_or(0.0) as f32;
    // Inside the declared space always: a hopper that is falling or spinning in
    // flight can exceed the bounds (|L| up to 170 in random play); saturating there
    // keeps the observation a member of the space, and such states end episodes.
    for (k, v) in obs.iter_mut().enumerate() {
        *v = full[k].clamp(LOW[k], HIGH[k]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn state_indices_match_the_state_layout() {
        // The first eight observations are the state's first eight components.
        assert_eq!(NAMES[..8], state::NAMES[..8]);
        let m = Model::default();
        let s = state::at_rest(0.3, -1e-3, 1.6, 0.1);
        let mut sys = System::new(m);
        sys.set_state(&s, 0).unwrap();
        let mut obs = [0.0f32; DIM];
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let goal =
            Goal { x_start: 0.1, target: 0.5, next_target: Some(0.4), q_target: (1.5, 0.2), time: 0.25 };
        let quiet = SensorNoise { pos: 0.0, vel: 0.0 };
        encode(&m, &sys, goal, quiet, &mut rng, &mut obs);
        assert!((obs[X] - 0.2).abs() < 1e-7);
        assert_eq!(obs[CONTACT], 1.0);
        assert_eq!(obs[TARGET], 0.5);
        assert_eq!(obs[COM_OFFSET], com_offset(&m, &s)[0] as f32);
        assert_eq!(obs[Q1_ERROR], (1.6 - 1.5) as f32);
        assert_eq!(obs[Q2_ERROR], (0.1 - 0.2) as f32);
        assert_eq!(obs[Q1_TARGET], 1.5);
        assert_eq!(obs[COM_OFFSET_RATE], com_offset_rate(&m, &s)[0] as f32);
        assert_eq!(obs[TIME], 0.25);
        assert_eq!(obs[NEXT_TARGET], 0.4);
        assert_eq!((LOW[CONTACT], LOW[TIME]), (0.0, 0.0));
        assert_eq!(LOW[X], -HIGH[X]);
        // Version 0 is the first DIM_V0 components of the same observation.
        let mut v0 = [0.0f32; DIM_V0];
        encode(&m, &sys, goal, quiet, &mut ChaCha8Rng::seed_from_u64(0), &mut v0);
        assert_eq!(v0[..], obs[..DIM_V0]);
        let dims = [
            (TaskKind::Balance, 0),
            (TaskKind::Hop, 0),
            (TaskKind::Balance, 1),
            (TaskKind::Hop, 1),
            (TaskKind::HopSequence, 0),
        ]
        .map(|(k, v)| dim(k, v));
        assert_eq!(dims, [DIM_V0, DIM_V0, DIM_V1, DIM_HOP_V1, DIM]);
    }
}
