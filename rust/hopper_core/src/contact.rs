//! Nonlinear compliant ground contact with Coulomb friction and tangential
//! deformation state (eq 7; Azad & Featherstone ACRA 2010, spatial_v2 `gcontact`).
//!
//! The ground is the line `y = 0` and only the foot touches it. Stick, slip,
//! lift-off and impact all follow from these few lines; nothing is scripted.

use crate::lanes::Lane;
use crate::math::Real;
use crate::params::{GroundLanes, Params};
use serde::{Deserialize, Serialize};

/// Ground reaction on the foot and the rate of the deformation state.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Contact {
    /// Horizontal ground force on the foot \[N\].
    pub fx: Real,
    /// Vertical ground force on the foot \[N\] (never negative).
    pub fy: Real,
    /// `u̇`, rate of the tangential deformation [m/s].
    pub u_dot: Real,
    /// The normal force is positive.
    pub in_contact: bool,
    /// In contact, and the stick force would leave the friction cone.
    pub slipping: bool,
}

/// [`Contact`] in lanes.
#[derive(Clone, Copy)]
pub struct ContactLanes<T: Lane> {
    /// Horizontal ground force on the foot \[N\].
    pub fx: T,
    /// Vertical ground force on the foot \[N\] (never negative).
    pub fy: T,
    /// `u̇`, rate of the tangential deformation [m/s].
    pub u_dot: T,
    /// The normal force is positive.
    pub in_contact: T::Mask,
    /// In contact, and the stick force would leave the friction cone.
    pub slipping: T::Mask,
}

/// Energy stored in the ground's springs at foot height `y` and deformation `u` \[J\],
/// in lanes: `Kn z^2.5 / 2.5` (the potential of the normal force `Kn z^1.5`) plus
/// `Kt √z u² / 2` (the tangential spring at the current depth). Zero off the ground.
#[inline(always)]
pub fn elastic_energy_lanes<T: Lane>(p: &GroundLanes<T>, y: T, u: T) -> T {
    let z = -y;
    let sz = z.sqrt();
    let stored = p.kn * z * z * sz / 2.5 + p.kt * 0.5 * sz * u * u;
    T::select(y.lt(y.splat(0.0)), stored, y.splat(0.0))
}

/// [`elastic_energy_lanes`] for one system.
pub fn elastic_energy(p: &Params, y: Real, u: Real) -> Real {
    elastic_energy_lanes(&GroundLanes::of(p), y, u)
}

/// Eq (7) evaluated at foot height `y`, foot velocity `(vx, vy)` and deformation `u`,
/// in lanes: each lane takes the branch (off the ground, stick, slip) its state is in.
#[inline(always)]
pub fn contact_lanes<T: Lane>(p: &GroundLanes<T>, y: T, vx: T, vy: T, u: T) -> ContactLanes<T> {
    let zero = y.splat(0.0);
    let z = -y;
    let sz = z.sqrt();
    let z_dot = -vy;
    let fn_ = p.kn * z * sz + p.dn * sz * z_dot;
    // Penetrating but separating fast gives fn <= 0: not in contact (no ground suction).
    let in_contact = T::and(y.lt(zero), zero.lt(fn_));
    let ks = p.kt * sz;
    let ds = p.dt * sz;
    let fx_stick = ks * u - ds * vx; // u̇ = -ẋ while stuck
    let limit = p.mu * fn_;
    let stick = fx_stick.abs().le(limit);
    // Slip: the force sits on the cone and the deformation moves so that the
    // spring-damper carries exactly that force.
    let fx_slip = limit.copysign(fx_stick);
    let u_dot_slip = (fx_slip - ks * u) / ds;
    // Out of contact the deformation relaxes with time constant Dt/Kt (24 ms by default).
    let relax = -(p.kt / p.dt) * u;
    ContactLanes {
        fx: T::select(in_contact, T::select(stick, fx_stick, fx_slip), zero),
        fy: T::select(in_contact, fn_, zero),
        u_dot: T::select(in_contact, T::select(stick, -vx, u_dot_slip), relax),
        in_contact,
        slipping: T::and(in_contact, T::not(stick)),
    }
}

/// Eq (7) evaluated at foot height `y`, foot velocity `(vx, vy)` and deformation `u`.
#[inline]
pub fn contact(p: &Params, y: Real, vx: Real, vy: Real, u: Real) -> Contact {
    contact_lanes(&GroundLanes::of(p), y, vx, vy, u).into()
}

impl From<ContactLanes<Real>> for Contact {
    fn from(c: ContactLanes<Real>) -> Contact {
        Contact { fx: c.fx, fy: c.fy, u_dot: c.u_dot, in_contact: c.in_contact, slipping: c.slipping }
    }
}

/// Upper bound on the magnitude of the fastest contact eigenvalue [1/s] for a foot at
/// height `y` with inverse effective masses `inv_mass_x`, `inv_mass_y` (`(M⁻¹)₀₀`,
/// `(M⁻¹)₁₁`), in lanes. Each direction is a spring-damper on the foot:
/// `|λ| ≤ D √z / m + √(K √z / m)` bounds both the overdamped and the oscillatory root.
#[inline(always)]
pub fn stiff_rate_lanes<T: Lane>(p: &GroundLanes<T>, y: T, inv_mass_x: T, inv_mass_y: T) -> T {
    let sz = (-y).sqrt();
    let tangential = p.dt * sz * inv_mass_x + (p.kt * sz * inv_mass_x).sqrt();
    let normal = p.dn * sz * inv_mass_y + (p.kn * 1.5 * sz * inv_mass_y).sqrt();
    let fastest = T::select(tangential.lt(normal), normal, tangential);
    T::select(y.lt(y.splat(0.0)), fastest, y.splat(0.0))
}

/// [`stiff_rate_lanes`] for one system.
#[inline]
pub fn stiff_rate(p: &Params, y: Real, inv_mass_x: Real, inv_mass_y: Real) -> Real {
    stiff_rate_lanes(&GroundLanes::of(p), y, inv_mass_x, inv_mass_y)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_force_above_ground_and_no_suction() {
        let p = Params::default();
        let c = contact(&p, 0.01, 1.0, -1.0, 1e-4);
        assert_eq!((c.fx, c.fy, c.in_contact), (0.0, 0.0, false));
        assert!((c.u_dot + p.kt / p.dt * 1e-4).abs() < 1e-15);
        // 1 mm deep but leaving at 1 m/s: Kn z^1.5 = 269 N, Dn z^0.5 ż = -9803 N.
        let c = contact(&p, -1e-3, 0.0, 1.0, 0.0);
        assert!(!c.in_contact && c.fy == 0.0);
    }

    #[test]
    fn force_stays_in_the_friction_cone() {
        let p = Params::default();
        for i in 0..200 {
            let vx = -2.0 + 0.02 * i as Real;
            let c = contact(&p, -7e-4, vx, 0.0, 1e-5);
            assert!(c.fx.abs() <= p.mu * c.fy * (1.0 + 1e-15));
            if c.slipping {
                assert!((c.fx.abs() - p.mu * c.fy).abs() <= 1e-12 * c.fy);
                // The deformation rate reproduces the cone force through the spring-damper.
                let sz = (7e-4 as Real).sqrt();
                let carried = p.kt * sz * 1e-5 + p.dt * sz * c.u_dot;
                assert!((carried - c.fx).abs() < 1e-9 * c.fy);
            }
        }
    }
}
