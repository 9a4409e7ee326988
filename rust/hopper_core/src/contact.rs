//! Nonlinear compliant ground contact with Coulomb friction and tangential
//! deformation state (eq 7; Azad & Featherstone ACRA 2010, spatial_v2 `gcontact`).
//!
//! The ground is the line `y = 0` and only the foot touches it. Stick, slip,
//! lift-off and impact all follow from these few lines; nothing is scripted.

use crate::math::Real;
use crate::params::Params;

/// Ground reaction on the foot and the rate of the deformation state.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Contact {
    /// Horizontal ground force on the foot [N].
    pub fx: Real,
    /// Vertical ground force on the foot [N] (never negative).
    pub fy: Real,
    /// `u̇`, rate of the tangential deformation [m/s].
    pub u_dot: Real,
    /// The normal force is positive.
    pub in_contact: bool,
    /// In contact, and the stick force would leave the friction cone.
    pub slipping: bool,
}

/// Eq (7) evaluated at foot height `y`, foot velocity `(vx, vy)` and deformation `u`.
#[inline]
pub fn contact(p: &Params, y: Real, vx: Real, vy: Real, u: Real) -> Contact {
    if y < 0.0 {
        let z = -y;
        let sz = z.sqrt();
        let z_dot = -vy;
        let fn_ = p.kn * z * sz + p.dn * sz * z_dot;
        // Penetrating but separating fast gives fn <= 0: not in contact (no ground suction).
        if fn_ > 0.0 {
            let ks = p.kt * sz;
            let ds = p.dt * sz;
            let fx_stick = ks * u - ds * vx; // u̇ = -ẋ while stuck
            let limit = p.mu * fn_;
            if fx_stick.abs() <= limit {
                return Contact { fx: fx_stick, fy: fn_, u_dot: -vx, in_contact: true, slipping: false };
            }
            // Slip: the force sits on the cone and the deformation moves so that the
            // spring-damper carries exactly that force.
            let fx = limit.copysign(fx_stick);
            return Contact { fx, fy: fn_, u_dot: (fx - ks * u) / ds, in_contact: true, slipping: true };
        }
    }
    // Out of contact the deformation relaxes with time constant Dt/Kt (24 ms by default).
    Contact { fx: 0.0, fy: 0.0, u_dot: -(p.kt / p.dt) * u, in_contact: false, slipping: false }
}

/// Partial derivatives of `(Fx, Fy)` and of `u̇` with respect to `(y, ẋ, ẏ, u)`.
///
/// Only the stiff terms are kept: the damper and spring slopes that scale with
/// `√z`. The `∂√z/∂y` terms (which blow up as `z → 0`) are dropped; the Rosenbrock-W
/// integrator that uses this keeps its order with any Jacobian approximation, the
/// approximation only has to capture the stiff directions for stability.
#[derive(Debug, Clone, Copy, Default)]
pub struct ContactJacobian {
    /// Rows `Fx`, `Fy`; columns `y, ẋ, ẏ, u`.
    pub force: [[Real; 4]; 2],
    /// `∂u̇/∂(y, ẋ, ẏ, u)`.
    pub u_dot: [Real; 4],
}

/// The stiff part of the Jacobian of eq (7) at the same point as [`contact`].
#[inline]
pub fn contact_jacobian(p: &Params, y: Real, c: &Contact) -> ContactJacobian {
    let relax = -p.kt / p.dt;
    if !c.in_contact {
        return ContactJacobian { force: [[0.0; 4]; 2], u_dot: [0.0, 0.0, 0.0, relax] };
    }
    let sz = (-y).sqrt();
    let dfy_dy = -1.5 * p.kn * sz;
    let dfy_dvy = -p.dn * sz;
    let fy = [dfy_dy, 0.0, dfy_dvy, 0.0];
    if !c.slipping {
        ContactJacobian {
            force: [[0.0, -p.dt * sz, 0.0, p.kt * sz], fy],
            u_dot: [0.0, -1.0, 0.0, 0.0],
        }
    } else {
        let ms = p.mu.copysign(c.fx);
        ContactJacobian {
            force: [[ms * dfy_dy, 0.0, ms * dfy_dvy, 0.0], fy],
            u_dot: [ms * dfy_dy / (p.dt * sz), 0.0, ms * dfy_dvy / (p.dt * sz), relax],
        }
    }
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
