//! The robust controller's mass-factor estimate (`controller::adapt::MassEstimate`),
//! one per system, for wrappers that scale another policy's torques by it.

use hopper_core::controller::adapt::MassEstimate;
use hopper_core::snapshot::{self, Kind};
use hopper_core::state::DIM;
use hopper_core::{Error, Model, Params, Real, State};
use numpy::{PyArray1, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyTuple};

use crate::common::{bool_array, f64_array, to_py_err, Int, MAX_BATCH};
use crate::params::PyParams;

/// The joint-state columns an observation starts with (`x` … `q̇2`; `u` is not observed
/// and the estimate does not use it).
const OBSERVED: usize = DIM - 1;

/// Online estimates of how much heavier each robot is than the model `params`, from its
/// observed motion and the knee torques applied (the knee row of the equations of
/// motion, an instrumental-variable least-squares fit; docs/model.md §5.6).
#[pyclass(name = "MassEstimates", module = "hopper_env._core")]
pub struct PyMassEstimates {
    model: Model,
    estimates: Vec<MassEstimate>,
}

/// `obj` as one state per system: float64 of shape `(n, 8)` or `(n, 9)`, finite.
fn states(obj: &Bound<'_, PyAny>, n: usize) -> PyResult<Vec<State>> {
    let a = f64_array(obj, "states")?;
    let shape = a.shape().to_vec();
    if !(shape.len() == 2 && shape[0] == n && (shape[1] == OBSERVED || shape[1] == DIM)) {
        return Err(PyValueError::new_err(format!(
            "states: expected shape ({n}, {OBSERVED}) or ({n}, {DIM}), got {shape:?}"
        )));
    }
    let view = a.as_array();
    let mut out = Vec::with_capacity(n);
    for (row, r) in view.rows().into_iter().enumerate() {
        if let Some(k) = r.iter().position(|v| !v.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "state of system {row} is not finite (component {k})"
            )));
        }
        let mut s = State::zeros();
        for (k, v) in r.iter().enumerate() {
            s[k] = *v;
        }
        out.push(s);
    }
    Ok(out)
}

/// `obj` as one finite float64 per system.
fn per_system(obj: &Bound<'_, PyAny>, n: usize, what: &str) -> PyResult<Vec<Real>> {
    let a = f64_array(obj, what)?;
    if a.shape() != [n] {
        return Err(PyValueError::new_err(format!("{what}: expected shape ({n},), got {:?}", a.shape())));
    }
    let v: Vec<Real> = a.as_array().iter().copied().collect();
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!("{what} of system {i} is not finite: {}", v[i])));
    }
    Ok(v)
}

/// A prior must be positive and finite, a limit finite and at least 1.
fn settings_valid(prior: Real, limit: Real) -> bool {
    prior.is_finite() && prior > 0.0 && limit.is_finite() && limit >= 1.0
}

impl PyMassEstimates {
    /// Estimates from `get_snapshot()` bytes: the model's parameters are validated again
    /// and an empty batch is refused.
    fn from_snapshot(bytes: &[u8]) -> PyResult<Self> {
        let (params, estimates): (Params, Vec<MassEstimate>) =
            snapshot::decode(Kind::MassEstimates, bytes).map_err(to_py_err)?;
        let bad = |reason: String| to_py_err(Error::InvalidConfig { name: "snapshot", reason });
        if estimates.is_empty() {
            return Err(bad("holds no estimate".into()));
        }
        if let Some(i) = estimates.iter().position(|e| !settings_valid(e.prior, e.limit)) {
            return Err(bad(format!("estimate {i} has an invalid prior or limit")));
        }
        Ok(PyMassEstimates { model: Model::new(params).map_err(to_py_err)?, estimates })
    }
}

/// `MassEstimates` from `get_snapshot()` bytes (what unpickling calls).
#[pyfunction]
pub fn _mass_estimates_from_snapshot(snapshot: &[u8]) -> PyResult<PyMassEstimates> {
    PyMassEstimates::from_snapshot(snapshot)
}

#[pymethods]
impl PyMassEstimates {
    /// `num_systems` estimates on the model `params` (default: the paper's), each 1
    /// until data outweighs `prior` [(N m s)²]; estimates stay within `[1/limit, limit]`.
    #[new]
    #[pyo3(signature = (num_systems, params=None, prior=0.01, limit=2.0))]
    fn new(num_systems: Int, params: Option<PyParams>, prior: Real, limit: Real) -> PyResult<Self> {
        let n = num_systems.usize("num_systems", 1, MAX_BATCH)?;
        let model = Model::new(params.map_or_else(Params::default, |p| p.inner)).map_err(to_py_err)?;
        if !(prior.is_finite() && prior > 0.0) {
            return Err(PyValueError::new_err(format!("prior must be positive and finite, got {prior}")));
        }
        if !(limit.is_finite() && limit >= 1.0) {
            return Err(PyValueError::new_err(format!("limit must be finite and at least 1, got {limit}")));
        }
        let mut one = MassEstimate::new(prior);
        one.limit = limit;
        // Fallible: a batch too large for the memory is a MemoryError, not an abort.
        let estimates = hopper_core::batch::try_filled(n, one, "mass estimates").map_err(to_py_err)?;
        Ok(PyMassEstimates { model, estimates })
    }

    fn __len__(&self) -> usize {
        self.estimates.len()
    }

    /// Every estimate's exact state (its sums and last observation) and the model, as bytes
    /// (`set_snapshot`; pickling and `copy.deepcopy` use it): a copy continues bit-identically.
    fn get_snapshot<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let bytes = snapshot::encode(Kind::MassEstimates, &(self.model.params, &self.estimates))
            .map_err(to_py_err)?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// Restores `get_snapshot()` bytes of as many estimates; all or nothing (ValueError
    /// for bytes that are not such a snapshot or hold another number).
    fn set_snapshot(&mut self, snapshot: &[u8]) -> PyResult<()> {
        let other = PyMassEstimates::from_snapshot(snapshot)?;
        if other.estimates.len() != self.estimates.len() {
            return Err(PyValueError::new_err(format!(
                "snapshot: holds {} estimates, this batch has {}",
                other.estimates.len(),
                self.estimates.len()
            )));
        }
        *self = other;
        Ok(())
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let restore = py.import("hopper_env._core")?.getattr("_mass_estimates_from_snapshot")?;
        let bytes = self.get_snapshot(py)?;
        Ok((restore, PyTuple::new(py, [bytes])?))
    }

    /// The current estimate of each system's mass factor (true / model).
    fn factors<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<Real>> {
        PyArray1::from_iter(py, self.estimates.iter().map(MassEstimate::factor))
    }

    /// Adds the control period that ends at observation `states` (float64 `(n, 8)` or
    /// `(n, 9)`, the observation's first columns): torque `tau` [N m] (as applied, after
    /// the limit) was held over it for `period` [s], and `z` [N m] is the instrument, a
    /// torque computed from an earlier observation than the period's start (the torque of
    /// the period before, while balancing). The first period after a restart only
    /// records its observation. ValueError (nothing changed) for a wrong shape, a
    /// non-finite value or a period that is not positive.
    fn update(
        &mut self,
        states: &Bound<'_, PyAny>,
        tau: &Bound<'_, PyAny>,
        z: &Bound<'_, PyAny>,
        period: Real,
    ) -> PyResult<()> {
        let n = self.estimates.len();
        let s = self::states(states, n)?;
        let tau = per_system(tau, n, "tau")?;
        let z = per_system(z, n, "z")?;
        if !(period.is_finite() && period > 0.0) {
            return Err(PyValueError::new_err(format!("period must be positive and finite, got {period}")));
        }
        for (((e, s), tau), z) in self.estimates.iter_mut().zip(&s).zip(tau).zip(z) {
            e.update(&self.model, s, tau, z, period);
        }
        Ok(())
    }

    /// Starts the estimates of the systems where `mask` (bool `(n,)`; default: all) is
    /// True again (estimate 1) from observation `states`: a new episode's first.
    #[pyo3(signature = (states, mask=None))]
    fn restart(&mut self, states: &Bound<'_, PyAny>, mask: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        let n = self.estimates.len();
        let s = self::states(states, n)?;
        let mask: Vec<bool> = match mask {
            None => vec![true; n],
            Some(m) => {
                let m = bool_array(m, "mask")?;
                if m.shape() != [n] {
                    return Err(PyValueError::new_err(format!(
                        "mask: expected shape ({n},), got {:?}",
                        m.shape()
                    )));
                }
                m.as_array().iter().copied().collect()
            }
        };
        for ((e, s), _) in self.estimates.iter_mut().zip(&s).zip(&mask).filter(|(_, &m)| m) {
            e.restart(&self.model, s);
        }
        Ok(())
    }
}
