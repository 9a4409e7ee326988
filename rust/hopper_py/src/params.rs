//! `Params`: the model parameters, validated on construction.

use hopper_core::{Params, Real};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::common::to_py_err;

/// Model parameters (MODEL.md §1 and §3). Defaults are the paper's values.
///
/// Every value is checked at construction: a non-finite or non-physical value
/// raises ValueError naming the parameter.
#[pyclass(name = "Params", module = "hopper_env._core", frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct PyParams {
    pub inner: Params,
}

#[pymethods]
impl PyParams {
    #[new]
    #[pyo3(signature = (*, m1=2.0, m2=14.0, l1=0.5, l2=0.75, lc1=0.0, lc2=0.375, i1=0.0, i2=1.96875, g=9.81, kn=8.5e6, kt=12.75e6, dn=3.1e5, dt=3.1e5, mu=0.4))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        m1: Real,
        m2: Real,
        l1: Real,
        l2: Real,
        lc1: Real,
        lc2: Real,
        i1: Real,
        i2: Real,
        g: Real,
        kn: Real,
        kt: Real,
        dn: Real,
        dt: Real,
        mu: Real,
    ) -> PyResult<Self> {
        let inner = Params { m1, m2, l1, l2, lc1, lc2, i1, i2, g, kn, kt, dn, dt, mu };
        inner.validate().map_err(to_py_err)?;
        Ok(PyParams { inner })
    }

    /// Names of all parameters, in constructor order.
    #[classattr]
    fn names() -> Vec<&'static str> {
        Params::NAMES.to_vec()
    }

    /// The parameters as a dict.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (k, v) in Params::NAMES.iter().zip(self.inner.to_array()) {
            d.set_item(k, v)?;
        }
        Ok(d)
    }

    /// A copy with some parameters changed (validated like the constructor).
    #[pyo3(signature = (**changes))]
    fn replace(&self, py: Python<'_>, changes: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let d = self.to_dict(py)?;
        if let Some(c) = changes {
            for (k, v) in c.iter() {
                let key: String = k.extract()?;
                if !Params::NAMES.contains(&key.as_str()) {
                    return Err(PyTypeError::new_err(format!("unknown parameter `{key}`")));
                }
                d.set_item(key, v)?;
            }
        }
        let cls = py.get_type::<PyParams>();
        cls.call((), Some(&d))?.extract()
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        // Rebuild through `replace` on a default instance, since the constructor is keyword-only.
        let restore = py.import("hopper_env._core")?.getattr("_params_from_dict")?;
        Ok((restore, PyTuple::new(py, [self.to_dict(py)?])?))
    }

    fn __repr__(&self) -> String {
        let body: Vec<String> =
            Params::NAMES.iter().zip(self.inner.to_array()).map(|(k, v)| format!("{k}={v:?}")).collect();
        format!("Params({})", body.join(", "))
    }
}

#[pyfunction]
pub fn _params_from_dict(py: Python<'_>, d: &Bound<'_, PyDict>) -> PyResult<PyParams> {
    py.get_type::<PyParams>().call((), Some(d))?.extract()
}

macro_rules! param_getters {
    ($($name:ident),*) => {
        #[pymethods]
        impl PyParams {
            $(
                #[getter]
                fn $name(&self) -> Real { self.inner.$name }
            )*
        }
    };
}
param_getters!(m1, m2, l1, l2, lc1, lc2, i1, i2, g, kn, kt, dn, dt, mu);
