//! Model parameters (MODEL.md §1 and §3) and the derived inertia constants `c, c1..c5`.

use crate::error::{Error, Result};
use crate::math::Real;

/// Physical parameters of the hopper and of its ground contact.
///
/// Defaults are the paper's values: the link data are those of the Acrobot the
/// hopper was derived from, the contact data are those of eq (7).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    /// Mass of the lower link [kg]. With `lc1 = 0` it is a point mass at the foot.
    pub m1: Real,
    /// Mass of the upper link [kg].
    pub m2: Real,
    /// Length of the lower link, foot to knee [m].
    pub l1: Real,
    /// Length of the upper link [m]. Used for drawing and for the fall check only.
    pub l2: Real,
    /// Distance from the foot to the lower link's CoM [m].
    pub lc1: Real,
    /// Distance from the knee to the upper link's CoM [m].
    pub lc2: Real,
    /// Moment of inertia of the lower link about its CoM [kg m²].
    pub i1: Real,
    /// Moment of inertia of the upper link about its CoM [kg m²]. The paper prints
    /// `I2 = m2 lc2²` = 1.96875; it must be positive, else `M` is singular at `q2 = 0`.
    pub i2: Real,
    /// Gravitational acceleration [m/s²].
    pub g: Real,
    /// Normal contact stiffness [N/m^1.5] (eq 7: `Kn z^1.5`).
    pub kn: Real,
    /// Tangential contact stiffness [N/m^1.5] (eq 7: `Kt z^0.5 u`).
    pub kt: Real,
    /// Normal contact damping [N s/m^1.5] (eq 7: `Dn z^0.5 ż`).
    pub dn: Real,
    /// Tangential contact damping [N s/m^1.5] (eq 7: `Dt z^0.5 u̇`).
    pub dt: Real,
    /// Coulomb friction coefficient [-].
    pub mu: Real,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            m1: 2.0,
            m2: 14.0,
            l1: 0.5,
            l2: 0.75,
            lc1: 0.0,
            lc2: 0.375,
            i1: 0.0,
            i2: 14.0 * 0.375 * 0.375,
            g: 9.81,
            kn: 8.5e6,
            kt: 12.75e6,
            dn: 3.1e5,
            dt: 3.1e5,
            mu: 0.4,
        }
    }
}

impl Params {
    /// Names of the parameters, in the order of [`Params::to_array`].
    pub const NAMES: [&'static str; 14] =
        ["m1", "m2", "l1", "l2", "lc1", "lc2", "i1", "i2", "g", "kn", "kt", "dn", "dt", "mu"];

    /// The parameters as an array, in the order of [`Params::NAMES`].
    pub fn to_array(&self) -> [Real; 14] {
        [
            self.m1, self.m2, self.l1, self.l2, self.lc1, self.lc2, self.i1, self.i2, self.g, self.kn,
            self.kt, self.dn, self.dt, self.mu,
        ]
    }

    /// Checks every parameter; the error names the first one that is wrong.
    pub fn validate(&self) -> Result<()> {
        let positive = "must be positive";
        let nonneg = "must be non-negative";
        let checks: [(&'static str, Real, bool, &'static str); 14] = [
            ("m1", self.m1, self.m1 > 0.0, positive),
            ("m2", self.m2, self.m2 > 0.0, positive),
            ("l1", self.l1, self.l1 > 0.0, positive),
            ("l2", self.l2, self.l2 > 0.0, positive),
            ("lc1", self.lc1, self.lc1 >= 0.0, nonneg),
            ("lc2", self.lc2, self.lc2 >= 0.0, nonneg),
            ("i1", self.i1, self.i1 >= 0.0, nonneg),
            (
                "i2",
                self.i2,
                self.i2 > 0.0,
                "must be positive (with i2 = 0 the inertia matrix is singular at q2 = 0)",
            ),
            ("g", self.g, self.g >= 0.0, nonneg),
            ("kn", self.kn, self.kn > 0.0, positive),
            ("kt", self.kt, self.kt > 0.0, positive),
            ("dn", self.dn, self.dn > 0.0, positive),
            ("dt", self.dt, self.dt > 0.0, positive),
            ("mu", self.mu, self.mu >= 0.0, nonneg),
        ];
        for (name, value, ok, reason) in checks {
            if !value.is_finite() {
                return Err(Error::InvalidParameter { name, value, reason: "must be finite" });
            }
            if !ok {
                return Err(Error::InvalidParameter { name, value, reason });
            }
        }
        Ok(())
    }
}

/// Validated parameters plus the constants of eqs (1)–(4) derived from them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Model {
    pub params: Params,
    /// `c = m1 + m2`, total mass [kg].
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

impl Model {
    /// Validates `params` and derives the inertia constants.
    pub fn new(params: Params) -> Result<Model> {
        params.validate()?;
        let p = &params;
        Ok(Model {
            params,
            c: p.m1 + p.m2,
            c1: p.m1 * p.lc1 * p.lc1 + p.m2 * p.l1 * p.l1 + p.i1,
            c2: p.m2 * p.lc2 * p.lc2 + p.i2,
            c3: p.m2 * p.l1 * p.lc2,
            c4: p.m1 * p.lc1 + p.m2 * p.l1,
            c5: p.m2 * p.lc2,
        })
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
