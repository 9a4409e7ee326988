//! Fixed-step integration of the 9-component state (fixed steps keep runs bit-reproducible).
//!
//! Classical RK4 with a stability guard. The stiffest mode is the contact damper
//! `D √z` acting on the 2 kg foot (|λ| ≈ 4·10³ s⁻¹ standing, ≈ 10⁴ s⁻¹ in a hard
//! landing); RK4 is stable for |λ h| < 2.78. A step whose contact would break that
//! is split into equal sub-steps, decided from the state alone (so still
//! deterministic). At the default step the guard only acts during hard impacts.
//!
//! Why RK4 at 2.5e-4 s (measured by `examples/integrator_study.rs`, README
//! "Integrator"): against RK4 at 1e-5 s, a 2 m/s landing is reproduced to 2e-5 rad and
//! a 4 s crouched→upright balance to 4e-7 rad, at 40 % of the cost of RK4 at 1e-4 s.
//! A two-stage L-stable Rosenbrock-W scheme (ROS2 with the contact Jacobian) was
//! measured too: it was both slower per step and less accurate at every step size
//! that RK4 can take, so it was dropped.

use crate::contact::{contact_lanes, Contact, ContactLanes};
use crate::dynamics::{bias_lanes, foot_inverse_mass_lanes, solve_mass_lanes, Trig};
use crate::lanes::{each, Lane, MAX_LANES};
use crate::math::Real;
use crate::params::{Model, ModelLanes};
use crate::state::{self, State, Q1, Q2, U, VX, VY, W1, W2, Y};

/// `|λ h|` allowed per RK4 step (the real-axis stability limit is 2.785).
const RK4_STABLE_LAMBDA_H: Real = 2.0;
/// Most sub-steps the guard splits one step into.
pub const MAX_SPLIT: usize = 64;

/// The 9-component state in lanes: one system's (`T = f64`) or one system's per lane.
pub type StateLanes<T> = [T; state::DIM];

/// Time derivative of the state under knee torque `tau`, and the contact at that
/// state, in lanes (`t` holds the trigonometric terms of `s`).
#[inline(always)]
pub fn derivative_lanes<T: Lane>(
    m: &ModelLanes<T>,
    s: &StateLanes<T>,
    t: &Trig<T>,
    tau: T,
) -> (StateLanes<T>, ContactLanes<T>) {
    let c = contact_lanes(&m.ground, s[Y], s[VX], s[VY], s[U]);
    let h = bias_lanes(m, t, s[W1], s[W2]);
    let a = solve_mass_lanes(m, t, &[c.fx - h[0], c.fy - h[1], -h[2], tau - h[3]]);
    ([s[VX], s[VY], s[W1], s[W2], a[0], a[1], a[2], a[3], c.u_dot], c)
}

/// Time derivative of the state under knee torque `tau`, and the contact at that state.
#[inline]
pub fn derivative(m: &Model, s: &State, tau: Real) -> (State, Contact) {
    let (d, c) = derivative_lanes(&ModelLanes::of(m), &(*s).into(), &Trig::new(s[Q1], s[Q2]), tau);
    (State::from(d), c.into())
}

/// `s + k f`, component by component.
#[inline(always)]
fn along<T: Lane>(s: &StateLanes<T>, k: &StateLanes<T>, f: T) -> StateLanes<T> {
    // Loops, not closures, wherever lanes are operated on: a closure is compiled on its
    // own, without the instruction set of the function it was written in.
    let mut out = *s;
    for i in 0..state::DIM {
        out[i] = s[i] + k[i] * f;
    }
    out
}

/// [`derivative_lanes`] with its own trigonometric terms.
#[inline(always)]
fn stage<T: Lane>(m: &ModelLanes<T>, x: &StateLanes<T>, tau: T) -> StateLanes<T> {
    derivative_lanes(m, x, &Trig::new(x[Q1], x[Q2]), tau).0
}

/// One classical RK4 step of length `h` (per lane), unguarded, in lanes.
#[inline(always)]
pub fn rk4_lanes<T: Lane>(m: &ModelLanes<T>, s: &StateLanes<T>, t: &Trig<T>, tau: T, h: T) -> StateLanes<T> {
    let (k1, _) = derivative_lanes(m, s, t, tau);
    let k2 = stage(m, &along(s, &k1, h * 0.5), tau);
    let k3 = stage(m, &along(s, &k2, h * 0.5), tau);
    let k4 = stage(m, &along(s, &k3, h), tau);
    let mut out = *s;
    for i in 0..state::DIM {
        out[i] = s[i] + (k1[i] + (k2[i] + k3[i]) * 2.0 + k4[i]) * (h / 6.0);
    }
    out
}

/// One classical RK4 step, unguarded.
#[inline]
pub fn rk4_step(m: &Model, s: &State, tau: Real, h: Real) -> State {
    State::from(rk4_lanes(&ModelLanes::of(m), &(*s).into(), &Trig::new(s[Q1], s[Q2]), tau, h))
}

/// Sub-steps for a step of `|λ h|` = `lh`: more than [`MAX_SPLIT`] means the step
/// cannot be integrated stably (see [`step_checked`]).
fn splits_for(lh: Real) -> usize {
    if lh <= RK4_STABLE_LAMBDA_H {
        1
    } else if lh <= RK4_STABLE_LAMBDA_H * MAX_SPLIT as Real {
        (lh / RK4_STABLE_LAMBDA_H).ceil() as usize
    } else {
        MAX_SPLIT + 1
    }
}

/// Number of equal RK4 sub-steps that keep a step of `h` from `s` stable, per lane
/// (`t` holds the trigonometric terms of `s`).
#[inline(always)]
pub fn split_lanes<T: Lane>(
    m: &ModelLanes<T>,
    s: &StateLanes<T>,
    t: &Trig<T>,
    h: Real,
) -> [usize; MAX_LANES] {
    let zero = s[Y].splat(0.0);
    let below = s[Y].lt(zero);
    if !T::any(below) {
        return [1; MAX_LANES];
    }
    // With the lower link's mass at the foot (lc1 = 0, the paper's model) the foot's
    // effective mass is at least m1 in every direction: a cheap bound that settles
    // the question in ordinary stance without the exact inverse mass.
    let bound = zero.splat(1.0) / m.m1;
    let bounded = crate::contact::stiff_rate_lanes(&m.ground, s[Y], bound, bound) * h;
    let settled = T::or(T::not(below), T::and(m.lc1.le(zero), bounded.le(zero.splat(RK4_STABLE_LAMBDA_H))));
    if !T::any(T::not(settled)) {
        return [1; MAX_LANES];
    }
    let (inv_mx, inv_my) = foot_inverse_mass_lanes(m, t);
    let lh = (crate::contact::stiff_rate_lanes(&m.ground, s[Y], inv_mx, inv_my) * h).to_array();
    let settled = T::mask_to_array(settled);
    each(|i| if settled[i] { 1 } else { splits_for(lh[i]) })
}

/// Number of equal RK4 sub-steps that keep a step of `h` from `s` stable; more than
/// [`MAX_SPLIT`] means the step cannot be integrated stably (see [`step_checked`]).
#[inline]
pub fn split_count(m: &Model, s: &State, h: Real) -> usize {
    split_lanes(&ModelLanes::of(m), &(*s).into(), &Trig::new(s[Q1], s[Q2]), h)[0]
}

/// One physics step of length `h` per lane, in `n[i]` equal RK4 sub-steps for lane `i`
/// (`t` holds the trigonometric terms of `s`). Lanes that need fewer sub-steps than
/// others keep their result while the others go on.
#[inline(always)]
pub fn step_split_lanes<T: Lane>(
    m: &ModelLanes<T>,
    s: &StateLanes<T>,
    t: &Trig<T>,
    tau: T,
    h: Real,
    n: &[usize; MAX_LANES],
) -> StateLanes<T> {
    let most = n[..T::LANES].iter().copied().max().unwrap_or(1);
    let unit = s[0];
    if most == 1 {
        return rk4_lanes(m, s, t, tau, unit.splat(h));
    }
    let hs = unit.with_lanes_of(&each(|i| h / n[i].max(1) as Real));
    let mut x = rk4_lanes(m, s, t, tau, hs);
    for k in 1..most {
        let going = unit.with_lanes_of(&each(|i| if k < n[i] { 1.0 } else { 0.0 }));
        let going = unit.splat(0.0).lt(going);
        let next = rk4_lanes(m, &x, &Trig::new(x[Q1], x[Q2]), tau, hs);
        for i in 0..state::DIM {
            x[i] = T::select(going, next[i], x[i]);
        }
    }
    x
}

/// One physics step of length `h`: RK4, split where the contact demands it. A step
/// that would need more than [`MAX_SPLIT`] sub-steps (a ground far stiffer or more
/// damped than `h` can resolve) is taken with `MAX_SPLIT` and is not stable: use
/// [`step_checked`] to know.
#[inline]
pub fn step(m: &Model, s: &State, tau: Real, h: Real) -> State {
    step_checked(m, s, tau, h).0
}

/// [`step`], and whether the step was within the guard's reach (false: unstable).
#[inline]
pub fn step_checked(m: &Model, s: &State, tau: Real, h: Real) -> (State, bool) {
    let (ml, x): (_, StateLanes<Real>) = (ModelLanes::of(m), (*s).into());
    let t = Trig::new(s[Q1], s[Q2]);
    let wanted = split_lanes(&ml, &x, &t, h);
    let n = wanted.map(|w| w.min(MAX_SPLIT));
    (State::from(step_split_lanes(&ml, &x, &t, tau, h, &n)), wanted[0] <= MAX_SPLIT)
}
