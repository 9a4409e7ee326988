//! `AnalyticController`: the paper's controller as a batched policy, and the hop
//! planner's results as Python data.

use std::sync::Arc;

use hopper_core::controller::adapt::IdentifyConfig;
use hopper_core::controller::balance::BalanceGains;
use hopper_core::controller::evaluate::{HopMetrics, RunConfig};
use hopper_core::controller::flight::FootPath;
use hopper_core::controller::hop::Phase;
use hopper_core::controller::planner::{HopPlanner, HopRequest, PlannedHop, PlannerConfig};
use hopper_core::controller::policy::{AnalyticPolicy, PolicyConfig, Task, OBS_DIM};
use hopper_core::controller::tracking::sine_point;
use hopper_core::state::DIM;
use hopper_core::{Model, Params, Real, SimConfig};
use numpy::{PyArray1, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use pyo3::types::{PyBytes, PyTuple};

use crate::common::{bool_array, f64_array, resolve_indices, to_py_err, Int, MAX_BATCH};
use crate::params::PyParams;

fn phase_name(p: Phase) -> &'static str {
    match p {
        Phase::Balance => "balance",
        Phase::Launch => "launch",
        Phase::Flight => "flight",
        Phase::Landing => "landing",
    }
}

fn planner_for(
    params: Option<PyParams>,
    control_period: Real,
    torque_limit: Real,
    robust: bool,
) -> PyResult<Arc<HopPlanner>> {
    let model = Model::new(params.map_or_else(Params::default, |p| p.inner)).map_err(to_py_err)?;
    let cfg = PolicyConfig { control_period, torque_limit, identify: None };
    cfg.validate().map_err(to_py_err)?;
    let run = RunConfig { control_period, torque_limit, ..RunConfig::default() };
    let sub = control_period / SimConfig::DEFAULT_DT;
    if (sub - sub.round()).abs() > 1e-9 {
        return Err(PyValueError::new_err(format!(
            "control_period must be a multiple of the physics step {} s, got {control_period}",
            SimConfig::DEFAULT_DT
        )));
    }
    let config =
        if robust { PlannerConfig::robust(run) } else { PlannerConfig { run, ..PlannerConfig::default() } };
    Ok(HopPlanner::shared(model, config))
}

fn metrics_dict<'py>(py: Python<'py>, h: &HopMetrics) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("success", h.success())?;
    d.set_item("fell", h.fell)?;
    d.set_item("hop_length", h.hop_length())?;
    d.set_item("launch_end", h.launch_end.as_slice().to_vec())?;
    d.set_item("liftoff_time", h.liftoff)?;
    d.set_item("touchdown_time", h.touchdown)?;
    d.set_item("flight_time", h.flight_time)?;
    d.set_item("flight_phase_time", h.flight_phase_time)?;
    d.set_item("touchdown_X", h.touchdown_x)?;
    d.set_item("touchdown_velocity", h.touchdown_velocity)?;
    d.set_item("x_start", h.x_start)?;
    d.set_item("x_touchdown", h.x_touchdown)?;
    d.set_item("x_end", h.x_end)?;
    d.set_item("slip_launch", h.slip_launch)?;
    d.set_item("slip_landing", h.slip_landing)?;
    d.set_item("rebalance_time", h.rebalance_time)?;
    d.set_item("peak_tau_launch", h.peak_tau_launch)?;
    d.set_item("peak_tau_flight", h.peak_tau_flight)?;
    d.set_item("peak_tau_landing", h.peak_tau_landing)?;
    Ok(d)
}

fn plan_dict<'py>(py: Python<'py>, p: &PlannedHop) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("length", p.request.length)?;
    d.set_item("start_q2", p.request.start_q2)?;
    d.set_item("landing_q2", p.request.landing_q2)?;
    d.set_item("launch_state", p.launch_state.as_slice().to_vec())?;
    d.set_item("launch_configuration", p.launch_q)?;
    d.set_item("launch_com_velocity", p.com_velocity)?;
    d.set_item("path_length", p.plan.path_length)?;
    d.set_item("flight_duration", p.plan.flight_duration)?;
    let r = &p.plan.launch;
    let col = |f: &dyn Fn(&hopper_core::controller::tracking::RefPoint) -> Real| -> Vec<Real> {
        r.points.iter().map(f).collect()
    };
    let rd = PyDict::new(py);
    rd.set_item("t", PyArray1::from_vec(py, (0..r.points.len()).map(|i| i as Real * r.dt).collect()))?;
    rd.set_item("X", PyArray1::from_vec(py, col(&|q| q.x)))?;
    rd.set_item("X_dot", PyArray1::from_vec(py, col(&|q| q.x_dot)))?;
    rd.set_item("L", PyArray1::from_vec(py, col(&|q| q.l)))?;
    rd.set_item("tau", PyArray1::from_vec(py, col(&|q| q.tau)))?;
    for (k, name) in ["q1", "q2", "q1dot", "q2dot"].iter().enumerate() {
        rd.set_item(*name, PyArray1::from_vec(py, col(&|q| q.eta[k])))?;
    }
    d.set_item("launch_reference", rd)?;
    d.set_item("predicted", metrics_dict(py, &p.predicted)?)?;
    Ok(d)
}

/// The paper's analytic controller for a batch of hoppers (see `hopper_env.AnalyticController`).
#[pyclass(module = "hopper_env._core", name = "AnalyticController")]
pub struct PyAnalyticController {
    policy: AnalyticPolicy,
}

#[pymethods]
impl PyAnalyticController {
    #[new]
    #[pyo3(signature = (num_systems, params=None, *, control_period=1e-3, torque_limit=400.0, robust=false))]
    fn new(
        num_systems: Int,
        params: Option<PyParams>,
        control_period: Real,
        torque_limit: Real,
        robust: bool,
    ) -> PyResult<Self> {
        let num_systems = num_systems.usize("num_systems", 1, MAX_BATCH)?;
        let planner = planner_for(params, control_period, torque_limit, robust)?;
        let identify = robust.then(IdentifyConfig::robust);
        let cfg = PolicyConfig { control_period, torque_limit, identify };
        let policy = AnalyticPolicy::new(num_systems, planner, cfg).map_err(to_py_err)?;
        Ok(PyAnalyticController { policy })
    }

    /// The exact state of every controller (task, phase, plan), as bytes (see `set_snapshot`; pickling and
    /// `copy.deepcopy` use it): a copy continues bit-identically.
    fn get_snapshot<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        Ok(PyBytes::new(py, &self.policy.snapshot().map_err(to_py_err)?))
    }

    /// Restores `get_snapshot()` bytes of every controller (task, phase, plan) of the same size; all or nothing
    /// (ValueError for bytes that are not such a snapshot).
    fn set_snapshot(&mut self, snapshot: &[u8]) -> PyResult<()> {
        let other = AnalyticPolicy::from_snapshot(snapshot).map_err(to_py_err)?;
        if other.len() != self.policy.len() {
            return Err(PyValueError::new_err(format!(
                "snapshot: holds {} controllers, this batch has {}",
                other.len(),
                self.policy.len()
            )));
        }
        self.policy = other;
        Ok(())
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let restore = py.import("hopper_env._core")?.getattr("_controller_from_snapshot")?;
        let bytes = self.get_snapshot(py)?;
        Ok((restore, PyTuple::new(py, [bytes.into_any(), py.None().into_bound(py)])?))
    }

    #[getter]
    fn num_systems(&self) -> usize {
        self.policy.len()
    }

    fn __len__(&self) -> usize {
        self.policy.len()
    }

    #[getter]
    fn control_period(&self) -> Real {
        self.policy.config().control_period
    }

    #[getter]
    fn torque_limit(&self) -> Real {
        self.policy.config().torque_limit
    }

    /// Whether hops are planned to land over the friction range and identify the mass
    /// factor before the launch (`robust=True`), or are the paper's controller.
    #[getter]
    fn robust(&self) -> bool {
        self.policy.config().identify.is_some()
    }

    /// Balance in the balanced configuration with knee angle `q2` (eq 13).
    #[pyo3(signature = (q2=0.0, indices=None))]
    fn set_balance(&mut self, q2: Real, indices: Option<Vec<Int>>) -> PyResult<()> {
        for i in resolve_indices(indices, self.policy.len())? {
            self.policy.set_task(i, Task::Balance { q2 }).map_err(to_py_err)?;
        }
        Ok(())
    }

    /// Hop `length` metres and rebalance; the planner chooses the launch state
    /// (seconds for a new length, then cached). The GIL is released while planning.
    #[pyo3(signature = (length, start_q2=0.0, landing_q2=0.0, indices=None))]
    fn set_hop(
        &mut self,
        py: Python<'_>,
        length: Real,
        start_q2: Real,
        landing_q2: Real,
        indices: Option<Vec<Int>>,
    ) -> PyResult<()> {
        if !length.is_finite() {
            return Err(PyValueError::new_err(format!("length must be finite, got {length}")));
        }
        let idx = resolve_indices(indices, self.policy.len())?;
        let task = Task::Hop(HopRequest { length, start_q2, landing_q2 });
        let policy = &mut self.policy;
        py.allow_threads(|| idx.iter().try_for_each(|&i| policy.set_task(i, task))).map_err(to_py_err)
    }

    /// Hop the `lengths` back to back and rebalance after each; the next hop launches
    /// once the landing is balanced. All hops are planned here (GIL released).
    #[pyo3(signature = (lengths, start_q2=0.0, landing_q2=0.0, indices=None))]
    fn set_hops(
        &mut self,
        py: Python<'_>,
        lengths: Vec<Real>,
        start_q2: Real,
        landing_q2: Real,
        indices: Option<Vec<Int>>,
    ) -> PyResult<()> {
        if let Some(bad) = lengths.iter().find(|l| !l.is_finite()) {
            return Err(PyValueError::new_err(format!("lengths must be finite, got {bad}")));
        }
        let idx = resolve_indices(indices, self.policy.len())?;
        let policy = &mut self.policy;
        py.allow_threads(|| idx.iter().try_for_each(|&i| policy.set_hops(i, &lengths, start_q2, landing_q2)))
            .map_err(to_py_err)
    }

    /// Hops still to come after each system's current one (0 unless it runs a sequence).
    fn hops_queued(&self) -> Vec<usize> {
        (0..self.policy.len()).map(|i| self.policy.hops_queued(i)).collect()
    }

    /// Hop from a given launch state `(q1, q2, q1dot, q2dot)` (the paper's η_d, say);
    /// with `correct`, the launch reference is shot to end exactly there.
    #[pyo3(signature = (launch_state, length, start_q2=0.0, landing_q2=0.0, correct=true, indices=None))]
    #[allow(clippy::too_many_arguments)]
    fn set_hop_from(
        &mut self,
        py: Python<'_>,
        launch_state: [Real; 4],
        length: Real,
        start_q2: Real,
        landing_q2: Real,
        correct: bool,
        indices: Option<Vec<Int>>,
    ) -> PyResult<()> {
        if !(length.is_finite() && launch_state.iter().all(|v| v.is_finite())) {
            return Err(PyValueError::new_err("launch_state and length must be finite"));
        }
        let idx = resolve_indices(indices, self.policy.len())?;
        let task =
            Task::HopFrom { request: HopRequest { length, start_q2, landing_q2 }, launch_state, correct };
        let policy = &mut self.policy;
        py.allow_threads(|| idx.iter().try_for_each(|&i| policy.set_task(i, task))).map_err(to_py_err)
    }

    /// Track `X_d = rho sin(omega t)` about the balanced configuration with knee angle `q2` (eq 18).
    #[pyo3(signature = (rho, omega, q2=0.0, indices=None))]
    fn set_sine(&mut self, rho: Real, omega: Real, q2: Real, indices: Option<Vec<Int>>) -> PyResult<()> {
        for i in resolve_indices(indices, self.policy.len())? {
            self.policy.set_task(i, Task::Sine { q2, rho, omega }).map_err(to_py_err)?;
        }
        Ok(())
    }

    /// Restarts the phase of the systems in `indices` (all when None), keeping their tasks.
    #[pyo3(signature = (indices=None))]
    fn reset(&mut self, indices: Option<Vec<Int>>) -> PyResult<()> {
        for i in resolve_indices(indices, self.policy.len())? {
            self.policy.reset(i);
        }
        Ok(())
    }

    /// Phase of each system: "balance", "launch", "flight" or "landing".
    fn phases(&self) -> Vec<&'static str> {
        (0..self.policy.len()).map(|i| phase_name(self.policy.phase(i))).collect()
    }

    /// The hop plan of system `index` as a dict, or None when its task is not a hop.
    fn hop_plan<'py>(&self, py: Python<'py>, index: Int) -> PyResult<Option<Bound<'py, PyDict>>> {
        let i = index.index(self.policy.len())?;
        self.policy.plan(i).map(|p| plan_dict(py, p)).transpose()
    }

    /// Knee torques for one control period from observations: `state` of shape
    /// `(N, 8)` or `(N, 9)` float64 (`u`, if present, is not read) and the foot
    /// contact switches `contact` of shape `(N,)` bool. Each call advances the
    /// controllers' clocks by one control period. The GIL is released.
    #[pyo3(signature = (state, contact, out=None))]
    fn act<'py>(
        &mut self,
        py: Python<'py>,
        state: &Bound<'py, PyAny>,
        contact: &Bound<'py, PyAny>,
        out: Option<Bound<'py, PyArray1<Real>>>,
    ) -> PyResult<Bound<'py, PyArray1<Real>>> {
        let n = self.policy.len();
        let s = f64_array(state, "state")?;
        let shape = s.shape().to_vec();
        if !(shape.len() == 2 && shape[0] == n && (shape[1] == OBS_DIM || shape[1] == DIM)) {
            return Err(PyValueError::new_err(format!(
                "state: expected shape ({n}, {OBS_DIM}) or ({n}, {DIM}), got {shape:?}"
            )));
        }
        let c = bool_array(contact, "contact")?;
        if c.shape() != [n] {
            return Err(PyValueError::new_err(format!(
                "contact: expected shape ({n},), got {:?}",
                c.shape()
            )));
        }
        let view = s.as_array();
        let width = shape[1];
        let mut obs = Vec::with_capacity(n * OBS_DIM);
        for (row, r) in view.rows().into_iter().enumerate() {
            if let Some(k) = r.iter().take(OBS_DIM).position(|v| !v.is_finite()) {
                return Err(PyValueError::new_err(format!(
                    "state of system {row} is not finite (component {k})"
                )));
            }
            obs.extend(r.iter().take(OBS_DIM.min(width)));
        }
        let contact: Vec<bool> = c.as_array().iter().copied().collect();
        let out = match out {
            Some(o) => {
                if o.len() != n {
                    return Err(PyValueError::new_err(format!(
                        "out: expected shape ({n},), got ({},)",
                        o.len()
                    )));
                }
                o
            }
            None => PyArray1::zeros(py, n, false),
        };
        // `out` must be usable before anything acts (the controllers' clocks advance).
        {
            let w = out.try_readwrite().map_err(|e| PyValueError::new_err(format!("out: {e}")))?;
            if !w.is_contiguous() {
                return Err(PyTypeError::new_err("out must be contiguous"));
            }
        }
        // Computed into memory of our own with the GIL released, then copied into `out`
        // with it held: another thread cannot resize or free `out` in between.
        let mut tau = vec![0.0; n];
        let policy = &mut self.policy;
        py.allow_threads(|| policy.act(&obs, &contact, &mut tau)).map_err(to_py_err)?;
        let mut w = out.try_readwrite().map_err(|e| PyValueError::new_err(format!("out: {e}")))?;
        let dst = w.as_slice_mut().map_err(|_| PyTypeError::new_err("out must be contiguous"))?;
        dst.copy_from_slice(&tau);
        drop(w);
        Ok(out)
    }

    fn __repr__(&self) -> String {
        format!(
            "AnalyticController(num_systems={}, control_period={:?}, torque_limit={:?})",
            self.policy.len(),
            self.control_period(),
            self.torque_limit()
        )
    }
}

/// Plans a hop (cached process-wide) and returns the plan and the planner's own
/// simulation of it as a dict. The GIL is released while planning.
#[pyfunction]
#[pyo3(signature = (length, start_q2=0.0, landing_q2=0.0, params=None, *, control_period=1e-3, torque_limit=400.0))]
pub fn plan_hop<'py>(
    py: Python<'py>,
    length: Real,
    start_q2: Real,
    landing_q2: Real,
    params: Option<PyParams>,
    control_period: Real,
    torque_limit: Real,
) -> PyResult<Bound<'py, PyDict>> {
    if !length.is_finite() {
        return Err(PyValueError::new_err(format!("length must be finite, got {length}")));
    }
    let planner = planner_for(params, control_period, torque_limit, false)?;
    let planned =
        py.allow_threads(|| planner.plan(HopRequest { length, start_q2, landing_q2 })).map_err(to_py_err)?;
    plan_dict(py, &planned)
}

type ArrayPair<'py> = (Bound<'py, PyArray1<Real>>, Bound<'py, PyArray1<Real>>);

/// Eq (20): the flight foot path `x_d(t)` and its rate, `t` from lift-off.
#[pyfunction]
pub fn foot_path<'py>(
    py: Python<'py>,
    t: &Bound<'py, PyAny>,
    x_start: Real,
    length: Real,
    duration: Real,
) -> PyResult<ArrayPair<'py>> {
    if !(duration > 0.0 && duration.is_finite()) {
        return Err(PyValueError::new_err(format!("duration must be positive, got {duration}")));
    }
    let t = f64_array(t, "t")?;
    let path = FootPath { x_start, length, duration };
    let (x, v): (Vec<Real>, Vec<Real>) = t.as_array().iter().map(|&ti| path.at(ti)).unzip();
    Ok((PyArray1::from_vec(py, x), PyArray1::from_vec(py, v)))
}

/// The sine reference `X_d, Ẋ_d, L_d` of eq (18) (amplitude ramped in over 2 s) at times `t`.
#[pyfunction]
#[pyo3(signature = (t, rho, omega, q2=0.0, params=None))]
pub fn sine_reference<'py>(
    py: Python<'py>,
    t: &Bound<'py, PyAny>,
    rho: Real,
    omega: Real,
    q2: Real,
    params: Option<PyParams>,
) -> PyResult<Bound<'py, PyDict>> {
    let model = Model::new(params.map_or_else(Params::default, |p| p.inner)).map_err(to_py_err)?;
    let gains = BalanceGains::for_knee_angle(&model, q2).map_err(to_py_err)?;
    let t = f64_array(t, "t")?;
    let pts: Vec<_> = t.as_array().iter().map(|&ti| sine_point(&model, &gains, rho, omega, ti)).collect();
    let d = PyDict::new(py);
    d.set_item("X", PyArray1::from_vec(py, pts.iter().map(|p| p.x).collect()))?;
    d.set_item("X_dot", PyArray1::from_vec(py, pts.iter().map(|p| p.x_dot).collect()))?;
    d.set_item("L", PyArray1::from_vec(py, pts.iter().map(|p| p.l).collect()))?;
    Ok(d)
}

/// An `AnalyticController` from `get_snapshot()` bytes (what unpickling calls).
#[pyfunction]
#[pyo3(signature = (snapshot, _unused=None))]
pub fn _controller_from_snapshot(
    snapshot: &[u8],
    _unused: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyAnalyticController> {
    Ok(PyAnalyticController { policy: AnalyticPolicy::from_snapshot(snapshot).map_err(to_py_err)? })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(_controller_from_snapshot, m)?)?;
    m.add_class::<PyAnalyticController>()?;
    m.add_function(wrap_pyfunction!(plan_hop, m)?)?;
    m.add_function(wrap_pyfunction!(foot_path, m)?)?;
    m.add_function(wrap_pyfunction!(sine_reference, m)?)?;
    Ok(())
}
