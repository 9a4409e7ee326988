//! The balance gains of eq (17) and balanced configurations.

use hopper_core::controller::balance::BalanceGains;
use hopper_core::{Model, Params, Real};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::common::to_py_err;
use crate::params::PyParams;

/// Balance-controller gains of eq (17) for the balanced configuration `(q1d, q2d)`.
///
/// Returns a dict with `q1d, q2d, p, kp, kd, kdd, kv, kx, tau_d`. Raises ValueError
/// for a configuration that is not balanced, violates eq (16) or has K = 0.
#[pyfunction]
#[pyo3(signature = (q1d, q2d, params=None))]
pub fn balance_gains<'py>(
    py: Python<'py>,
    q1d: Real,
    q2d: Real,
    params: Option<PyParams>,
) -> PyResult<Bound<'py, PyDict>> {
    let model = Model::new(params.map_or_else(Params::default, |p| p.inner)).map_err(to_py_err)?;
    let g = BalanceGains::new(&model, q1d, q2d).map_err(to_py_err)?;
    let d = PyDict::new(py);
    for (k, v) in [
        ("q1d", g.q1d),
        ("q2d", g.q2d),
        ("p", g.p),
        ("kp", g.kp),
        ("kd", g.kd),
        ("kdd", g.kdd),
        ("kv", g.kv),
        ("kx", g.kx),
        ("tau_d", g.tau_d),
    ] {
        d.set_item(k, v)?;
    }
    Ok(d)
}

/// The `q1` that balances knee angle `q2` (X = 0, eq 8), with the CoM above the foot.
#[pyfunction]
#[pyo3(signature = (q2, params=None))]
pub fn balanced_q1(q2: Real, params: Option<PyParams>) -> PyResult<Real> {
    let model = Model::new(params.map_or_else(Params::default, |p| p.inner)).map_err(to_py_err)?;
    Ok(hopper_core::controller::balance::balanced_q1(&model, q2))
}
