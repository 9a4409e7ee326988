//! The stance model: the foot pinned to the ground (eqs 5–6, rows 3–4 of eqs 1–4
//! with `ẍ = ÿ = 0`), used by the controller to build references and to reason
//! about the ground forces a motion needs.
//!
//! In stance the joint accelerations and the ground force are affine in the knee
//! torque, `q̈ = q̈₀ + q̈₁ τ` and `F = F₀ + F₁ τ` (used to unload the foot at lift-off).

use crate::dynamics::{bias_with, Trig};
use crate::math::{Mat2, Real, Vec2, Vec4};
use crate::params::Model;
use crate::state::{self, State};

/// Stance state `η = (q1, q2, q̇1, q̇2)`.
pub type StanceState = Vec4;

/// Joint accelerations and ground force as affine functions of the knee torque.
#[derive(Debug, Clone, Copy)]
pub struct StanceAffine {
    /// `q̈` at zero torque.
    pub qdd0: Vec2,
    /// `∂q̈/∂τ`.
    pub qdd1: Vec2,
    /// Ground force `(Fx, Fy)` at zero torque.
    pub f0: Vec2,
    /// `∂F/∂τ`.
    pub f1: Vec2,
}

impl StanceAffine {
    /// Joint accelerations under `tau`.
    pub fn qdd(&self, tau: Real) -> Vec2 {
        self.qdd0 + self.qdd1 * tau
    }

    /// Ground force needed to keep the foot still under `tau`.
    pub fn force(&self, tau: Real) -> Vec2 {
        self.f0 + self.f1 * tau
    }
}

/// The stance dynamics at `eta`, as affine functions of the torque.
pub fn affine(m: &Model, eta: &StanceState) -> StanceAffine {
    let t = Trig::new(eta[0], eta[1]);
    let h = bias_with(m, &t, eta[2], eta[3]);
    let k2 = t.k2;
    let d = Mat2::new(m.c1 + m.c2 + 2.0 * m.c3 * k2, m.c2 + m.c3 * k2, m.c2 + m.c3 * k2, m.c2);
    let a = Mat2::new(-(m.c4 * t.s1 + m.c5 * t.s12), -m.c5 * t.s12, m.c4 * t.k1 + m.c5 * t.k12, m.c5 * t.k12);
    let dinv = d.try_inverse().expect("the stance inertia is positive definite");
    let qdd0 = dinv * -Vec2::new(h[2], h[3]);
    let qdd1 = dinv * Vec2::new(0.0, 1.0);
    // Rows 1–2 of eqs (1)–(4) with ẍ = ÿ = 0: F = A q̈ + h_xy.
    let f0 = a * qdd0 + Vec2::new(h[0], h[1]);
    let f1 = a * qdd1;
    StanceAffine { qdd0, qdd1, f0, f1 }
}

/// Time derivative of the stance state under `tau`.
pub fn derivative(m: &Model, eta: &StanceState, tau: Real) -> StanceState {
    let qdd = affine(m, eta).qdd(tau);
    Vec4::new(eta[2], eta[3], qdd[0], qdd[1])
}

/// One RK4 step of the stance model.
pub fn rk4_step(m: &Model, eta: &StanceState, tau: Real, h: Real) -> StanceState {
    let k1 = derivative(m, eta, tau);
    let k2 = derivative(m, &(eta + k1 * (0.5 * h)), tau);
    let k3 = derivative(m, &(eta + k2 * (0.5 * h)), tau);
    let k4 = derivative(m, &(eta + k3 * h), tau);
    eta + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0)
}

/// The full 9-state of a stance state with the foot at `(x, y)` and no ground deformation.
pub fn full_state(eta: &StanceState, x: Real, y: Real) -> State {
    let mut s = State::zeros();
    s[state::X] = x;
    s[state::Y] = y;
    s[state::Q1] = eta[0];
    s[state::Q2] = eta[1];
    s[state::W1] = eta[2];
    s[state::W2] = eta[3];
    s
}

/// The stance part of a full state.
pub fn stance_part(s: &State) -> StanceState {
    Vec4::new(s[state::Q1], s[state::Q2], s[state::W1], s[state::W2])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::accelerations;

    #[test]
    fn stance_force_keeps_the_foot_still_in_the_full_model() {
        let m = Model::default();
        let eta = Vec4::new(1.9, -1.2, -2.0, 4.0);
        let aff = affine(&m, &eta);
        let tau = 37.0;
        let f = aff.force(tau);
        let s = full_state(&eta, 0.0, 0.0);
        let a = accelerations(&m, &s, tau, f[0], f[1]);
        assert!(a[0].abs() < 1e-10 && a[1].abs() < 1e-10, "foot accelerates: {a:?}");
        let qdd = aff.qdd(tau);
        assert!((a[2] - qdd[0]).abs() < 1e-10 && (a[3] - qdd[1]).abs() < 1e-10);
    }
}
