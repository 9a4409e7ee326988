//! Floating-base dynamics of the two-link hopper, eqs (1)–(4):
//! `M(q) q̈ + h(q, q̇) = B τ + (Fx, Fy, 0, 0)`, with `B = (0, 0, 0, 1)`,
//! and the kinematic quantities the controller is written in (X, L, CoM).

use crate::lanes::Lane;
use crate::math::{Mat2, Mat4, Real, Vec2, Vec4};
use crate::params::{Model, ModelLanes};
use crate::state::{self, State};

/// Sines and cosines of `q1`, `q2` and `q1 + q2`, computed once per evaluation, for one
/// system (`T = f64`) or for a group of systems in lanes.
#[derive(Debug, Clone, Copy)]
pub struct Trig<T = Real> {
    /// `sin q1`.
    pub s1: T,
    /// `cos q1`.
    pub k1: T,
    /// `sin q2`.
    pub s2: T,
    /// `cos q2`.
    pub k2: T,
    /// `sin(q1 + q2)`.
    pub s12: T,
    /// `cos(q1 + q2)`.
    pub k12: T,
}

impl<T: Lane> Trig<T> {
    /// The sines and cosines at the link angles `q1`, `q2` \[rad\] (docs/model.md §1.4).
    #[inline(always)]
    pub fn new(q1: T, q2: T) -> Trig<T> {
        let (s1, k1) = q1.sincos();
        let (s2, k2) = q2.sincos();
        // Angle addition instead of a third sin_cos: cheaper, and exact to rounding.
        Trig { s1, k1, s2, k2, s12: s1 * k2 + k1 * s2, k12: k1 * k2 - s1 * s2 }
    }
}

/// The columns of `A` in `M = [[c I, A], [Aᵀ, D]]` (`A` couples foot translation and
/// joint rates): `a0 = ∂(c X_G)/∂q1`, `a1 = ∂(c X_G)/∂q2`, as `(a00, a10, a01, a11)`.
#[inline(always)]
fn coupling<T: Lane>(m: &ModelLanes<T>, t: &Trig<T>) -> (T, T, T, T) {
    (-(m.c4 * t.s1 + m.c5 * t.s12), m.c4 * t.k1 + m.c5 * t.k12, -m.c5 * t.s12, m.c5 * t.k12)
}

/// `D`, the joint block of `M`, as `(d11, d12)` (`d22 = c2`).
#[inline(always)]
fn joint_block<T: Lane>(m: &ModelLanes<T>, t: &Trig<T>) -> (T, T) {
    (m.c1 + m.c2 + m.c3 * 2.0 * t.k2, m.c2 + m.c3 * t.k2)
}

/// Joint-space inertia matrix `M(q)` of eqs (1)–(4).
pub fn mass_matrix(m: &Model, q1: Real, q2: Real) -> Mat4 {
    let (ml, t) = (ModelLanes::of(m), Trig::new(q1, q2));
    let (a00, a10, a01, a11) = coupling(&ml, &t);
    let (d11, d12) = joint_block(&ml, &t);
    let mut out = Mat4::zeros();
    out[(0, 0)] = m.c;
    out[(1, 1)] = m.c;
    out.fixed_view_mut::<2, 2>(0, 2).copy_from(&Mat2::new(a00, a01, a10, a11));
    out.fixed_view_mut::<2, 2>(2, 0).copy_from(&Mat2::new(a00, a10, a01, a11));
    out.fixed_view_mut::<2, 2>(2, 2).copy_from(&Mat2::new(d11, d12, d12, m.c2));
    out
}

/// Velocity-product and gravity terms `h(q, q̇)` of eqs (1)–(4), in lanes.
#[inline(always)]
pub fn bias_lanes<T: Lane>(m: &ModelLanes<T>, t: &Trig<T>, w1: T, w2: T) -> [T; 4] {
    let g = m.g;
    let w12 = w1 + w2;
    [
        -m.c4 * t.k1 * w1 * w1 - m.c5 * t.k12 * w12 * w12,
        -m.c4 * t.s1 * w1 * w1 - m.c5 * t.s12 * w12 * w12 + m.c * g,
        -(m.c3 * 2.0) * t.s2 * w1 * w2 - m.c3 * t.s2 * w2 * w2 + m.c4 * g * t.k1 + m.c5 * g * t.k12,
        m.c3 * t.s2 * w1 * w1 + m.c5 * g * t.k12,
    ]
}

/// Velocity-product and gravity terms `h(q, q̇)` of eqs (1)–(4).
#[inline]
pub fn bias_with(m: &Model, t: &Trig, w1: Real, w2: Real) -> Vec4 {
    Vec4::from(bias_lanes(&ModelLanes::of(m), t, w1, w2))
}

/// `h(q, q̇)` at a full state.
pub fn bias(m: &Model, s: &State) -> Vec4 {
    let t = Trig::new(s[state::Q1], s[state::Q2]);
    bias_with(m, &t, s[state::W1], s[state::W2])
}

/// Solves `M q̈ = f` by the Schur complement of the `c I` block: two 2x2 solves
/// instead of a 4x4 factorisation (checked against nalgebra's LU in the tests), in lanes.
/// The complement `S = D − AᵀA/c` depends on `q2` only, since the columns of `A`
/// have lengths and inner product fixed by the link geometry.
#[inline(always)]
pub fn solve_mass_lanes<T: Lane>(m: &ModelLanes<T>, t: &Trig<T>, f: &[T; 4]) -> [T; 4] {
    let inv_c = m.c.splat(1.0) / m.c;
    let (a00, a10, a01, a11) = coupling(m, t);
    let s11 =
        m.c1 + m.c2 + m.c3 * 2.0 * t.k2 - (m.c4 * m.c4 + m.c5 * m.c5 + m.c4 * 2.0 * m.c5 * t.k2) * inv_c;
    let s12 = m.c2 + m.c3 * t.k2 - m.c5 * (m.c4 * t.k2 + m.c5) * inv_c;
    let s22 = m.c2 - m.c5 * m.c5 * inv_c;
    let r0 = f[2] - (a00 * f[0] + a10 * f[1]) * inv_c;
    let r1 = f[3] - (a01 * f[0] + a11 * f[1]) * inv_c;
    // 2x2 SPD: Cramer's rule is exact enough and branch-free.
    let inv_det = m.c.splat(1.0) / (s11 * s22 - s12 * s12);
    let qdd0 = (s22 * r0 - s12 * r1) * inv_det;
    let qdd1 = (s11 * r1 - s12 * r0) * inv_det;
    [(f[0] - a00 * qdd0 - a01 * qdd1) * inv_c, (f[1] - a10 * qdd0 - a11 * qdd1) * inv_c, qdd0, qdd1]
}

/// Solves `M q̈ = f` ([`solve_mass_lanes`] for one system).
#[inline]
pub fn solve_mass(m: &Model, t: &Trig, f: &Vec4) -> Vec4 {
    Vec4::from(solve_mass_lanes(&ModelLanes::of(m), t, &[f[0], f[1], f[2], f[3]]))
}

/// `(M⁻¹)₀₀` and `(M⁻¹)₁₁`: the inverse effective masses of the foot in x and y, in lanes.
/// From the block inverse, the foot block of `M⁻¹` is `I/c + A S⁻¹ Aᵀ / c²`.
#[inline(always)]
pub fn foot_inverse_mass_lanes<T: Lane>(m: &ModelLanes<T>, t: &Trig<T>) -> (T, T) {
    let (a00, a10, a01, a11) = coupling(m, t);
    let (d11, d12) = joint_block(m, t);
    let inv_c = m.c.splat(1.0) / m.c;
    // S = D − AᵀA/c, symmetric.
    let s00 = d11 - (a00 * a00 + a10 * a10) * inv_c;
    let s01 = d12 - (a00 * a01 + a10 * a11) * inv_c;
    let s11 = m.c2 - (a01 * a01 + a11 * a11) * inv_c;
    let det = s00 * s11 - s01 * s01;
    // rᵀ S⁻¹ r for a row r of A, with S⁻¹ = adj(S)/det.
    let quad_x = (s11 * a00 * a00 - s01 * 2.0 * a00 * a01 + s00 * a01 * a01) / det;
    let quad_y = (s11 * a10 * a10 - s01 * 2.0 * a10 * a11 + s00 * a11 * a11) / det;
    let ic2 = inv_c * inv_c;
    (inv_c + ic2 * quad_x, inv_c + ic2 * quad_y)
}

/// `(M⁻¹)₀₀` and `(M⁻¹)₁₁` ([`foot_inverse_mass_lanes`] for one system).
#[inline]
pub fn foot_inverse_mass(m: &Model, t: &Trig) -> (Real, Real) {
    foot_inverse_mass_lanes(&ModelLanes::of(m), t)
}

/// Generalised accelerations under knee torque `tau` and ground force `(fx, fy)`.
#[inline]
pub fn accelerations(m: &Model, s: &State, tau: Real, fx: Real, fy: Real) -> Vec4 {
    let t = Trig::new(s[state::Q1], s[state::Q2]);
    let h = bias_with(m, &t, s[state::W1], s[state::W2]);
    solve_mass(m, &t, &Vec4::new(fx - h[0], fy - h[1], -h[2], tau - h[3]))
}

/// Position of the knee \[m\].
pub fn knee(m: &Model, s: &State) -> Vec2 {
    let (s1, k1) = s[state::Q1].sin_cos();
    Vec2::new(s[state::X] + m.params.l1 * k1, s[state::Y] + m.params.l1 * s1)
}

/// Position of the tip of the upper link (`l2` from the knee) \[m\].
pub fn head(m: &Model, s: &State) -> Vec2 {
    let q12 = s[state::Q1] + s[state::Q2];
    knee(m, s) + m.params.l2 * Vec2::new(q12.cos(), q12.sin())
}

/// CoM position relative to the foot, `(X, Y)` \[m\]; `X` is eq (8).
pub fn com_offset(m: &Model, s: &State) -> Vec2 {
    let t = Trig::new(s[state::Q1], s[state::Q2]);
    Vec2::new(m.c4 * t.k1 + m.c5 * t.k12, m.c4 * t.s1 + m.c5 * t.s12) / m.c
}

/// Rate of [`com_offset`] [m/s] (the foot's own velocity excluded).
pub fn com_offset_rate(m: &Model, s: &State) -> Vec2 {
    let t = Trig::new(s[state::Q1], s[state::Q2]);
    let (w1, w2) = (s[state::W1], s[state::W2]);
    let w12 = w1 + w2;
    Vec2::new(-m.c4 * t.s1 * w1 - m.c5 * t.s12 * w12, m.c4 * t.k1 * w1 + m.c5 * t.k12 * w12) / m.c
}

/// CoM position in the world \[m\].
pub fn com_position(m: &Model, s: &State) -> Vec2 {
    Vec2::new(s[state::X], s[state::Y]) + com_offset(m, s)
}

/// CoM velocity in the world [m/s].
pub fn com_velocity(m: &Model, s: &State) -> Vec2 {
    Vec2::new(s[state::VX], s[state::VY]) + com_offset_rate(m, s)
}

/// `L`, angular momentum about the foot, eq (9) [kg m²/s] (counter-clockwise positive).
/// In stance without slip `L̇ = −c g X` (eq 10).
pub fn angular_momentum(m: &Model, s: &State) -> Real {
    let k2 = s[state::Q2].cos();
    (m.c1 + m.c2 + 2.0 * m.c3 * k2) * s[state::W1] + (m.c2 + m.c3 * k2) * s[state::W2]
}

/// Angular momentum about the CoM [kg m²/s]: `L` minus the moment of the CoM's
/// motion relative to the foot, `H = L − c (X Ẏ − Y Ẋ)`. Conserved in flight.
pub fn angular_momentum_com(m: &Model, s: &State) -> Real {
    let r = com_offset(m, s);
    let v = com_offset_rate(m, s);
    angular_momentum(m, s) - m.c * (r[0] * v[1] - r[1] * v[0])
}

/// Kinetic energy `½ q̇ᵀ M q̇` \[J\], in lanes, with `M`'s blocks written out.
#[inline(always)]
pub fn kinetic_energy_lanes<T: Lane>(m: &ModelLanes<T>, t: &Trig<T>, s: &[T; state::DIM]) -> T {
    let (a00, a10, a01, a11) = coupling(m, t);
    let (d11, d12) = joint_block(m, t);
    let (vx, vy, w1, w2) = (s[state::VX], s[state::VY], s[state::W1], s[state::W2]);
    let translation = m.c * (vx * vx + vy * vy);
    let coupled = (vx * (a00 * w1 + a01 * w2) + vy * (a10 * w1 + a11 * w2)) * 2.0;
    let joints = d11 * w1 * w1 + d12 * 2.0 * w1 * w2 + m.c2 * w2 * w2;
    (translation + coupled + joints) * 0.5
}

/// Gravitational potential energy, zero with the CoM at `y = 0` \[J\], in lanes.
#[inline(always)]
pub fn potential_energy_lanes<T: Lane>(m: &ModelLanes<T>, t: &Trig<T>, y: T) -> T {
    m.c * m.g * (y + (m.c4 * t.s1 + m.c5 * t.s12) / m.c)
}

/// Kinetic energy `½ q̇ᵀ M q̇` \[J\].
pub fn kinetic_energy(m: &Model, s: &State) -> Real {
    let t = Trig::new(s[state::Q1], s[state::Q2]);
    kinetic_energy_lanes(&ModelLanes::of(m), &t, &(*s).into())
}

/// Gravitational potential energy, zero with the CoM at `y = 0` \[J\].
pub fn potential_energy(m: &Model, s: &State) -> Real {
    let t = Trig::new(s[state::Q1], s[state::Q2]);
    potential_energy_lanes(&ModelLanes::of(m), &t, s[state::Y])
}

/// Mechanical energy, kinetic plus gravitational \[J\] (the ground's elastic energy excluded).
pub fn energy(m: &Model, s: &State) -> Real {
    kinetic_energy(m, s) + potential_energy(m, s)
}
