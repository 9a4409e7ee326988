//! Model parameters (docs/model.md §1 and §3) and the derived inertia constants `c, c1..c5`.

use crate::error::{Error, Result};
use crate::math::Real;
use serde::{Deserialize, Serialize};

/// The one list of the model parameters: name, the paper's default, unit, the
/// check it must pass, and its documentation. Everything else is generated from it:
/// the [`Params`] struct and its `Default`, [`Params::NAMES`], [`Params::to_array`],
/// [`Params::validate`], [`PARAM_SPECS`], and, in the bindings, the keyword arguments of
/// `hopper_env.Params` (which call this macro with their own callback).
///
/// `for_each_param!(callback)` expands to `callback! { name = default, "unit", check,
/// "doc"; ... }`, where `check` is `positive` or `non_negative`.
#[macro_export]
macro_rules! for_each_param {
    ($callback:ident) => {
        $callback! {
            m1 = 2.0, "kg", positive,
                "Mass of the lower link [kg]. With `lc1 = 0` it is a point mass at the foot.";
            m2 = 14.0, "kg", positive, "Mass of the upper link [kg].";
            l1 = 0.5, "m", positive, "Length of the lower link, foot to knee [m].";
            l2 = 0.75, "m", positive,
                "Length of the upper link [m]. Used for drawing and for the fall check only.";
            lc1 = 0.0, "m", non_negative, "Distance from the foot to the lower link's CoM [m].";
            lc2 = 0.375, "m", non_negative, "Distance from the knee to the upper link's CoM [m].";
            i1 = 0.0, "kg m²", non_negative, "Moment of inertia of the lower link about its CoM [kg m²].";
            i2 = 1.96875, "kg m²", positive,
                "Moment of inertia of the upper link about its CoM [kg m²]. The paper prints `I2 = m2 lc2²` = 1.96875; it must be positive, else `M` is singular at `q2 = 0`.";
            g = 9.81, "m/s²", non_negative, "Gravitational acceleration [m/s²].";
            kn = 8.5e6, "N/m^1.5", positive, "Normal contact stiffness [N/m^1.5] (eq 7: `Kn z^1.5`).";
            kt = 12.75e6, "N/m^1.5", positive,
                "Tangential contact stiffness [N/m^1.5] (eq 7: `Kt z^0.5 u`).";
            dn = 3.1e5, "N s/m^1.5", positive, "Normal contact damping [N s/m^1.5] (eq 7: `Dn z^0.5 ż`).";
            dt = 3.1e5, "N s/m^1.5", positive,
                "Tangential contact damping [N s/m^1.5] (eq 7: `Dt z^0.5 u̇`).";
            mu = 0.4, "-", non_negative, "Coulomb friction coefficient [-].";
        }
    };
}

/// What a parameter must satisfy besides being finite.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Constraint {
    /// Strictly greater than zero.
    Positive,
    /// Zero or more.
    NonNegative,
}

impl Constraint {
    /// Whether `v` satisfies the constraint (finiteness is checked separately).
    pub fn holds(self, v: Real) -> bool {
        match self {
            Constraint::Positive => v > 0.0,
            Constraint::NonNegative => v >= 0.0,
        }
    }
}

/// One row of the parameter table: what the docs and the bindings show of a parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamSpec {
    /// Field name, also the Python keyword.
    pub name: &'static str,
    /// The paper's value.
    pub default: Real,
    /// Unit, as printed in the docs.
    pub unit: &'static str,
    /// The check the value must pass.
    pub constraint: Constraint,
    /// One-line meaning.
    pub doc: &'static str,
}

macro_rules! constraint_of {
    (positive) => {
        Constraint::Positive
    };
    (non_negative) => {
        Constraint::NonNegative
    };
}

macro_rules! define_params {
    ($($name:ident = $default:literal, $unit:literal, $check:ident, $doc:literal;)*) => {
        /// Physical parameters of the hopper and of its ground contact.
        ///
        /// Defaults are the paper's values: the link data are those of the Acrobot the
        /// hopper was derived from, the contact data are those of eq (7). The list is
        /// declared once, in [`for_each_param!`].
        #[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
        pub struct Params {
            // The docs are also the bindings' docstrings, so their units stay plain
            // `[kg]`, `[m]` rather than escaped; rustdoc must not read them as links.
            $(#[doc = $doc] #[allow(rustdoc::broken_intra_doc_links)] pub $name: Real,)*
        }

        impl Default for Params {
            fn default() -> Self {
                Params { $($name: $default,)* }
            }
        }

        /// The parameter table, in [`Params::NAMES`] order.
        pub const PARAM_SPECS: [ParamSpec; N_PARAMS] = [$(ParamSpec {
            name: stringify!($name),
            default: $default,
            unit: $unit,
            constraint: constraint_of!($check),
            doc: $doc,
        },)*];

        impl Params {
            /// Names of the parameters, in the order of [`Params::to_array`].
            pub const NAMES: [&'static str; N_PARAMS] = [$(stringify!($name),)*];

            /// The parameters as an array, in the order of [`Params::NAMES`].
            pub fn to_array(&self) -> [Real; N_PARAMS] {
                [$(self.$name,)*]
            }

            /// Parameters from an array in [`Params::NAMES`] order (not validated).
            pub fn from_array(a: [Real; N_PARAMS]) -> Params {
                let [$($name,)*] = a;
                Params { $($name,)*  }
            }
        }
    };
}

/// Number of model parameters.
pub const N_PARAMS: usize = 14;

for_each_param!(define_params);

impl Params {
    /// These parameters with every mass and inertia (`m1`, `m2`, `I2`) scaled by `f`: a
    /// robot lighter or heavier than the model (docs/model.md §5.6: this scales the
    /// whole equations of motion).
    pub fn with_mass_factor(self, f: Real) -> Params {
        Params { m1: self.m1 * f, m2: self.m2 * f, i2: self.i2 * f, ..self }
    }

    /// Checks every parameter; the error names the first one that is wrong.
    pub fn validate(&self) -> Result<()> {
        for (spec, value) in PARAM_SPECS.iter().zip(self.to_array()) {
            let name = spec.name;
            if !value.is_finite() {
                return Err(Error::InvalidParameter { name, value, reason: "must be finite" });
            }
            if !spec.constraint.holds(value) {
                let reason = match (name, spec.constraint) {
                    ("i2", _) => "must be positive (with i2 = 0 the inertia matrix is singular at q2 = 0)",
                    (_, Constraint::Positive) => "must be positive",
                    (_, Constraint::NonNegative) => "must be non-negative",
                };
                return Err(Error::InvalidParameter { name, value, reason });
            }
        }
        Ok(())
    }
}

/// Validated parameters plus the constants of eqs (1)–(4) derived from them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Model {
    /// The validated parameters the constants below are derived from.
    pub params: Params,
    /// `c = m1 + m2`, total mass \[kg\].
    pub c: Real,
    /// `c1 = m1 lc1² + m2 l1² + I1` [kg m²].
    pub c1: Real,
    /// `c2 = m2 lc2² + I2` [kg m²].
    pub c2: Real,
    /// `c3 = m2 l1 lc2` [kg m²].
    pub c3: Real,
    /// `c4 = m1 lc1 + m2 l1` [kg m].
    pub c4: Real,
    /// `c5 = m2 lc2` [kg m].
    pub c5: Real,
}

/// The ground's parameters (eq 7) in lanes: one system's (`T = f64`) or one per lane.
#[derive(Debug, Clone, Copy)]
pub struct GroundLanes<T> {
    /// [`Params::kn`].
    pub kn: T,
    /// [`Params::dn`].
    pub dn: T,
    /// [`Params::kt`].
    pub kt: T,
    /// [`Params::dt`].
    pub dt: T,
    /// [`Params::mu`].
    pub mu: T,
}

impl GroundLanes<Real> {
    /// One system's ground.
    #[inline(always)]
    pub fn of(p: &Params) -> GroundLanes<Real> {
        GroundLanes { kn: p.kn, dn: p.dn, kt: p.kt, dt: p.dt, mu: p.mu }
    }
}

/// The constants the physics reads from a [`Model`], in lanes: one system's
/// (`T = f64`, [`ModelLanes::of`]) or one system's per lane of a group ([`ModelLanes::gather`]).
#[derive(Debug, Clone, Copy)]
pub struct ModelLanes<T> {
    /// [`Model::c`].
    pub c: T,
    /// [`Model::c1`].
    pub c1: T,
    /// [`Model::c2`].
    pub c2: T,
    /// [`Model::c3`].
    pub c3: T,
    /// [`Model::c4`].
    pub c4: T,
    /// [`Model::c5`].
    pub c5: T,
    /// Gravity [m/s²].
    pub g: T,
    /// The ground's constants (eq 7).
    pub ground: GroundLanes<T>,
    /// The lower link's mass \[kg\] and CoM offset \[m\] (the integrator's bound on the
    /// foot's effective mass).
    pub m1: T,
    /// See [`ModelLanes::m1`].
    pub lc1: T,
}

impl ModelLanes<Real> {
    /// One system's constants.
    #[inline(always)]
    pub fn of(m: &Model) -> ModelLanes<Real> {
        let p = &m.params;
        ModelLanes {
            c: m.c,
            c1: m.c1,
            c2: m.c2,
            c3: m.c3,
            c4: m.c4,
            c5: m.c5,
            g: p.g,
            ground: GroundLanes::of(p),
            m1: p.m1,
            lc1: p.lc1,
        }
    }
}

impl<T: crate::lanes::Lane> ModelLanes<T> {
    /// Lane `i` holds `model(i)`'s constants (`unit` only supplies the lane type).
    #[inline(always)]
    pub fn gather<'a>(unit: T, model: impl Fn(usize) -> &'a Model) -> ModelLanes<T> {
        let ms: [ModelLanes<Real>; crate::lanes::MAX_LANES] =
            crate::lanes::each(|i| ModelLanes::of(model(i)));
        let field = |f: fn(&ModelLanes<Real>) -> Real| unit.with_lanes_of(&crate::lanes::each(|i| f(&ms[i])));
        ModelLanes {
            c: field(|m| m.c),
            c1: field(|m| m.c1),
            c2: field(|m| m.c2),
            c3: field(|m| m.c3),
            c4: field(|m| m.c4),
            c5: field(|m| m.c5),
            g: field(|m| m.g),
            ground: GroundLanes {
                kn: field(|m| m.ground.kn),
                dn: field(|m| m.ground.dn),
                kt: field(|m| m.ground.kt),
                dt: field(|m| m.ground.dt),
                mu: field(|m| m.ground.mu),
            },
            m1: field(|m| m.m1),
            lc1: field(|m| m.lc1),
        }
    }
}

impl Model {
    /// Validates `params` and derives the inertia constants.
    pub fn new(params: Params) -> Result<Model> {
        params.validate()?;
        let p = &params;
        let m = Model {
            params,
            c: p.m1 + p.m2,
            c1: p.m1 * p.lc1 * p.lc1 + p.m2 * p.l1 * p.l1 + p.i1,
            c2: p.m2 * p.lc2 * p.lc2 + p.i2,
            c3: p.m2 * p.l1 * p.lc2,
            c4: p.m1 * p.lc1 + p.m2 * p.l1,
            c5: p.m2 * p.lc2,
        };
        // Each parameter can be valid and their products still overflow (l1 = 1e308),
        // or the inertia of the knee, c1 c2 − c3² (its minimum over q2), round to zero.
        for (name, v) in [("c", m.c), ("c1", m.c1), ("c2", m.c2), ("c3", m.c3), ("c4", m.c4), ("c5", m.c5)] {
            if !v.is_finite() {
                return Err(Error::InvalidConfig {
                    name: "params",
                    reason: format!("the derived constant {name} = {v} is not finite"),
                });
            }
        }
        let det = m.c1 * m.c2 - m.c3 * m.c3;
        if !(det.is_finite() && det > 0.0 && m.resting_penetration().is_finite()) {
            return Err(Error::InvalidConfig {
                name: "params",
                reason: format!(
                    "the model is degenerate: c1 c2 − c3² = {det}, resting penetration (c g / Kn)^(2/3) = {}",
                    m.resting_penetration()
                ),
            });
        }
        Ok(m)
    }
}

impl Model {
    /// Ground penetration at rest, `z = (c g / Kn)^(2/3)` \[m\]: where the normal force
    /// `Kn z^1.5` of eq (7) carries the weight `c g`. The foot of a hopper standing still
    /// is at `y = −z`.
    pub fn resting_penetration(&self) -> Real {
        (self.c * self.params.g / self.params.kn).powf(2.0 / 3.0)
    }
}

impl Default for Model {
    fn default() -> Self {
        Model::new(Params::default()).expect("the paper's parameters are valid")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_constants() {
        let m = Model::default();
        assert_eq!(m.c, 16.0);
        assert!((m.c1 - 3.5).abs() < 1e-12);
        assert!((m.c2 - 3.9375).abs() < 1e-12);
        assert!((m.c3 - 2.625).abs() < 1e-12);
        assert!((m.c4 - 7.0).abs() < 1e-12);
        assert!((m.c5 - 5.25).abs() < 1e-12);
    }

    #[test]
    fn rejects_bad_parameters_by_name() {
        type Edit = fn(&mut Params);
        let cases: [(Edit, &str); 7] = [
            (|p| p.m1 = -1.0, "m1"),
            (|p| p.mu = -0.1, "mu"),
            (|p| p.kn = 0.0, "kn"),
            (|p| p.kt = Real::NAN, "kt"),
            (|p| p.dt = Real::INFINITY, "dt"),
            (|p| p.i2 = 0.0, "i2"),
            (|p| p.g = -9.81, "g"),
        ];
        for (edit, name) in cases {
            let mut p = Params::default();
            edit(&mut p);
            match Model::new(p) {
                Err(Error::InvalidParameter { name: n, .. }) => assert_eq!(n, name),
                other => panic!("{name}: expected an error, got {other:?}"),
            }
            let msg = Model::new(p).unwrap_err().to_string();
            assert!(msg.contains(&format!("`{name}`")), "{msg}");
        }
    }
}
