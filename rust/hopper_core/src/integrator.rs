//! Fixed-step integrators for the 9-component state (fixed step keeps runs bit-reproducible).
//!
//! The stiffest mode is the contact damper `D √z` acting on the 2 kg foot
//! (λ ≈ −4·10³ s⁻¹ standing, ≈ −10⁴ s⁻¹ at a 2 m/s landing), which limits explicit
//! RK4 to h ≲ 0.4 ms at landing (MODEL.md §6). In flight nothing is stiff.
//!
//! * [`Integrator::Rk4`]: classical RK4 everywhere. The reference; accurate at 1e-4 s.
//! * [`Integrator::Hybrid`]: RK4 in flight (so energy and angular momentum stay
//!   conserved to RK4 accuracy), and in contact the two-stage L-stable Rosenbrock-W
//!   method ROS2 (Verwer et al. 1999) with the stiff contact slopes as its
//!   Jacobian. ROS2 has order 2 for any Jacobian approximation, and treating the
//!   stiff slopes implicitly removes the step limit of the contact, so it takes
//!   steps several times larger than RK4 for the same accuracy in contact.
//!   The measurements behind the default are in the README ("Integrator").

use crate::contact::{contact, contact_jacobian, Contact};
use crate::dynamics::{bias_with, solve_mass, Trig};
use crate::math::{Real, Vec4};
use crate::params::Model;
use crate::state::{State, U, VX, VY, W1, W2, Y};

/// Which integration scheme to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Integrator {
    /// Classical fourth-order Runge–Kutta.
    Rk4,
    /// RK4 in flight, ROS2 with the contact Jacobian in contact.
    Hybrid,
}

impl Integrator {
    /// Parses `"rk4"` or `"hybrid"`.
    pub fn from_name(name: &str) -> Option<Integrator> {
        match name {
            "rk4" => Some(Integrator::Rk4),
            "hybrid" => Some(Integrator::Hybrid),
            _ => None,
        }
    }

    /// The name [`Integrator::from_name`] accepts.
    pub fn name(self) -> &'static str {
        match self {
            Integrator::Rk4 => "rk4",
            Integrator::Hybrid => "hybrid",
        }
    }
}

/// Time derivative of the state under knee torque `tau`, and the contact at that state.
#[inline]
pub fn derivative(m: &Model, s: &State, tau: Real) -> (State, Contact) {
    let c = contact(&m.params, s[Y], s[VX], s[VY], s[U]);
    let t = Trig::new(s[2], s[3]);
    let h = bias_with(m, &t, s[W1], s[W2]);
    let a = solve_mass(m, &t, &Vec4::new(c.fx - h[0], c.fy - h[1], -h[2], tau - h[3]));
    let ds = State::from_column_slice(&[
        s[VX], s[VY], s[W1], s[W2], a[0], a[1], a[2], a[3], c.u_dot,
    ]);
    (ds, c)
}

/// One classical RK4 step.
#[inline]
pub fn rk4_step(m: &Model, s: &State, tau: Real, h: Real) -> State {
    let (k1, _) = derivative(m, s, tau);
    let (k2, _) = derivative(m, &(s + k1 * (0.5 * h)), tau);
    let (k3, _) = derivative(m, &(s + k2 * (0.5 * h)), tau);
    let (k4, _) = derivative(m, &(s + k3 * h), tau);
    s + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0)
}

/// `ROS2`'s `γ = 1 + 1/√2` (L-stable choice).
const GAMMA: Real = 1.0 + std::f64::consts::FRAC_1_SQRT_2;

/// `(I − a J)⁻¹` for the contact Jacobian `J` at one state, factored once and
/// applied to each stage. `J` maps `(y, ẋ, ẏ, u)` to the accelerations through
/// `M⁻¹ [Fx, Fy]`, and positions to velocities; the solve is reduced to a 4x4
/// system in `w = (k_y, k_ẋ, k_ẏ, k_u)`.
struct StageSolver {
    a: Real,
    /// `M⁻¹` columns for `Fx` and `Fy` (accelerations per unit ground force).
    g: [Vec4; 2],
    jac: crate::contact::ContactJacobian,
    lu: nalgebra::LU<Real, nalgebra::U4, nalgebra::U4>,
}

impl StageSolver {
    fn new(m: &Model, s: &State, c: &Contact, a: Real) -> StageSolver {
        let t = Trig::new(s[2], s[3]);
        let g = [
            solve_mass(m, &t, &Vec4::new(1.0, 0.0, 0.0, 0.0)),
            solve_mass(m, &t, &Vec4::new(0.0, 1.0, 0.0, 0.0)),
        ];
        let jac = contact_jacobian(&m.params, s[Y], c);
        // Rows of J restricted to w: (G C)_x, (G C)_y and ∂u̇; k_y picks up a² (G C)_y.
        let gc = |row: usize, col: usize| g[0][row] * jac.force[0][col] + g[1][row] * jac.force[1][col];
        let mut w = nalgebra::Matrix4::<Real>::identity();
        for col in 0..4 {
            w[(0, col)] -= a * a * gc(1, col);
            w[(1, col)] -= a * gc(0, col);
            w[(2, col)] -= a * gc(1, col);
            w[(3, col)] -= a * jac.u_dot[col];
        }
        StageSolver { a, g, jac, lu: w.lu() }
    }

    fn solve(&self, r: &State) -> State {
        let a = self.a;
        let b = Vec4::new(r[Y] + a * r[VY], r[VX], r[VY], r[U]);
        let w = self.lu.solve(&b).unwrap_or(b);
        let f = &self.jac.force;
        let fx = f[0][0] * w[0] + f[0][1] * w[1] + f[0][2] * w[2] + f[0][3] * w[3];
        let fy = f[1][0] * w[0] + f[1][1] * w[1] + f[1][2] * w[2] + f[1][3] * w[3];
        let kv = Vec4::new(r[4], r[5], r[6], r[7]) + (self.g[0] * fx + self.g[1] * fy) * a;
        State::from_column_slice(&[
            r[0] + a * kv[0],
            r[1] + a * kv[1],
            r[2] + a * kv[2],
            r[3] + a * kv[3],
            kv[0],
            kv[1],
            kv[2],
            kv[3],
            w[3],
        ])
    }
}

/// One ROS2 step: `W k1 = f(y)`, `W k2 = f(y + h k1) − 2 k1`, `y+ = y + h (3 k1 + k2)/2`.
#[inline]
pub fn ros2_step(m: &Model, s: &State, tau: Real, h: Real) -> State {
    let (f1, c) = derivative(m, s, tau);
    let w = StageSolver::new(m, s, &c, GAMMA * h);
    let k1 = w.solve(&f1);
    let (f2, _) = derivative(m, &(s + k1 * h), tau);
    let k2 = w.solve(&(f2 - k1 * 2.0));
    s + (k1 * 3.0 + k2) * (0.5 * h)
}

/// One step of `integrator`.
#[inline]
pub fn step(integrator: Integrator, m: &Model, s: &State, tau: Real, h: Real) -> State {
    match integrator {
        Integrator::Rk4 => rk4_step(m, s, tau, h),
        Integrator::Hybrid => {
            // Flight, and staying in flight over this step: nothing stiff, use RK4.
            if s[Y] >= 0.0 && s[Y] + h * s[VY] >= 0.0 {
                rk4_step(m, s, tau, h)
            } else {
                ros2_step(m, s, tau, h)
            }
        }
    }
}
