//! The float type and the small fixed-size linear-algebra aliases used throughout.
//!
//! Everything is `f64`: the contact is stiff (Kn = 8.5e6) and the tests compare
//! against the paper's numbers to 1e-6 relative and conservation to 1e-8.

/// The scalar type of the simulation.
pub type Real = f64;
/// 2-vector (planar point, force, velocity).
pub type Vec2 = nalgebra::Vector2<Real>;
/// 4-vector of generalised coordinates, velocities or forces `(x, y, q1, q2)`.
pub type Vec4 = nalgebra::Vector4<Real>;
/// 2x2 matrix.
pub type Mat2 = nalgebra::Matrix2<Real>;
/// 4x4 matrix (the joint-space inertia `M`).
pub type Mat4 = nalgebra::Matrix4<Real>;
