//! `TaskBatch`: the Rust side of the Gymnasium environments. Python owns the
//! buffers (allocated once); each call fills them in place with the GIL released.

use hopper_core::task::{
    metrics, observation, option, reward, Autoreset, EnvBatch, OptionKind, OptionValue, OwnedStepBuffers,
    TaskConfig, TaskKind, N_METRICS, N_TERMS, OPTIONS,
};
use hopper_core::Real;
use numpy::{PyArray1, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyTuple};

use crate::common::{f64_array, reject_masked, to_py_err, Int, MAX_BATCH};
use crate::params::PyParams;
use hopper_core::batch::{try_filled, MAX_THREADS};

fn range_of(v: &Bound<'_, PyAny>, name: &str) -> PyResult<(Real, Real)> {
    if let Ok(x) = v.extract::<Real>() {
        return Ok((x, x));
    }
    // A tuple, or a two-element list (as YAML and JSON configs give).
    v.extract::<(Real, Real)>()
        .or_else(|_| match v.extract::<Vec<Real>>() {
            Ok(xs) if xs.len() == 2 => Ok((xs[0], xs[1])),
            _ => Err(()),
        })
        .map_err(|_| PyTypeError::new_err(format!("{name} must be a number or a (low, high) pair")))
}

/// Builds a task configuration from keyword options, by the core's option table;
/// unknown keys are an error.
fn config_from(kind: TaskKind, version: u32, options: Option<&Bound<'_, PyDict>>) -> PyResult<TaskConfig> {
    let mut c = TaskConfig::for_version(kind, version).map_err(to_py_err)?;
    let Some(opts) = options else { return Ok(c) };
    for (k, v) in opts.iter() {
        let key: String = k.extract()?;
        let Some(opt) = option(&key) else {
            return Err(PyTypeError::new_err(format!("unknown option `{key}`")));
        };
        let value = match opt.kind {
            OptionKind::Number => OptionValue::Number(
                v.extract::<Real>().map_err(|_| PyTypeError::new_err(format!("{key} must be a number")))?,
            ),
            OptionKind::Range => {
                let (a, b) = range_of(&v, &key)?;
                OptionValue::Range(a, b)
            }
            OptionKind::Params => OptionValue::Params(v.extract::<PyParams>()?.inner),
        };
        (opt.set)(&mut c, value);
    }
    c.validate().map_err(to_py_err)?;
    Ok(c)
}

/// A task name from Python: `"balance"`, `"hop"` or `"hop_sequence"`.
fn task_arg(task: &str) -> PyResult<TaskKind> {
    TaskKind::from_name(task).ok_or_else(|| {
        PyValueError::new_err(format!("task must be 'balance', 'hop' or 'hop_sequence', got {task:?}"))
    })
}

/// An env version from Python: a non-negative int that fits `u32`.
fn version_arg(version: Int) -> PyResult<u32> {
    Ok(version.usize("version", 0, u32::MAX as usize)? as u32)
}

fn check<'py, T: numpy::Element>(
    a: &Bound<'py, PyAny>,
    name: &str,
    shape: &[usize],
) -> PyResult<Bound<'py, PyArrayDyn<T>>> {
    let arr = a
        .downcast::<PyArrayDyn<T>>()
        .map_err(|_| PyTypeError::new_err(format!("{name}: wrong array type")))?
        .clone();
    if arr.shape() != shape || !arr.is_c_contiguous() {
        return Err(PyValueError::new_err(format!("{name}: expected a contiguous array of shape {shape:?}")));
    }
    Ok(arr)
}

/// The step's outputs in memory of our own: the batch writes them with the GIL
/// released, then they are copied into the caller's arrays with the GIL held, so no
/// other thread can resize, free or alias those arrays while Rust writes.
struct Scratch {
    actions: Vec<Real>,
    out: OwnedStepBuffers,
}

impl Scratch {
    fn new(batch: &EnvBatch) -> hopper_core::Result<Scratch> {
        let n = batch.len();
        Ok(Scratch {
            actions: try_filled(n, 0.0, "the step buffers")?,
            out: OwnedStepBuffers::new(n, batch.config().obs_dim())?,
        })
    }
}

/// `a` as an output array: a numpy array (TypeError otherwise, masked arrays too) of
/// element type `T` and C-contiguous shape `shape`, that can be written (ValueError
/// for a read-only or borrowed one).
fn writable_out<'py, T: numpy::Element>(
    a: &Bound<'py, PyAny>,
    name: &str,
    shape: &[usize],
) -> PyResult<Bound<'py, PyArrayDyn<T>>> {
    if !a.is_instance_of::<numpy::PyUntypedArray>() {
        return Err(PyTypeError::new_err(format!("{name}: must be a numpy.ndarray")));
    }
    reject_masked(a, name)?;
    let arr = check::<T>(a, name, shape)?;
    arr.try_readwrite().map_err(|e| match e {
        numpy::BorrowError::NotWriteable => PyValueError::new_err(format!("{name}: must be writable")),
        other => PyValueError::new_err(format!("{name}: {other}")),
    })?;
    Ok(arr)
}

/// Copies `src` into the output array `dst` (checked by [`writable_out`]).
fn copy_out<T: numpy::Element + Copy>(dst: &Bound<'_, PyArrayDyn<T>>, name: &str, src: &[T]) -> PyResult<()> {
    let mut w = dst.try_readwrite().map_err(|e| PyValueError::new_err(format!("{name}: {e}")))?;
    w.as_slice_mut()
        .map_err(|_| PyValueError::new_err(format!("{name}: must be contiguous")))?
        .copy_from_slice(src);
    Ok(())
}

/// A batch of task environments (see `hopper_env.envs`).
#[pyclass(module = "hopper_env._core", name = "TaskBatch")]
pub struct PyTaskBatch {
    batch: EnvBatch,
    scratch: Scratch,
}

#[pymethods]
impl PyTaskBatch {
    #[new]
    #[pyo3(
        signature = (num_envs, task, options=None, *, num_threads=Int::from(1), version=Int::from(0)),
        text_signature = "(num_envs, task, options=None, *, num_threads=1, version=0)"
    )]
    fn new(
        num_envs: Int,
        task: &str,
        options: Option<&Bound<'_, PyDict>>,
        num_threads: Int,
        version: Int,
    ) -> PyResult<Self> {
        let kind = task_arg(task)?;
        let n = num_envs.usize("num_envs", 1, MAX_BATCH)?;
        let num_threads = num_threads.usize("num_threads", 0, MAX_THREADS)?;
        let cfg = config_from(kind, version_arg(version)?, options)?;
        let batch = EnvBatch::new(n, cfg, num_threads).map_err(to_py_err)?;
        let scratch = Scratch::new(&batch).map_err(to_py_err)?;
        Ok(PyTaskBatch { batch, scratch })
    }

    /// Length of this batch's observations: the first `obs_dim` of `obs_names`.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.batch.config().obs_dim()
    }

    /// The env version the batch was made for (see the env docstrings).
    #[getter]
    fn version(&self) -> u32 {
        self.batch.config().version
    }

    /// Observation length of `task`'s env version `version` (an unknown task or
    /// version raises ValueError).
    #[staticmethod]
    fn observation_dim(task: &str, version: Int) -> PyResult<usize> {
        let cfg = TaskConfig::for_version(task_arg(task)?, version_arg(version)?).map_err(to_py_err)?;
        Ok(cfg.obs_dim())
    }

    #[classattr]
    fn reward_terms() -> Vec<&'static str> {
        reward::NAMES.to_vec()
    }

    #[classattr]
    fn metric_names() -> Vec<&'static str> {
        metrics::NAMES.to_vec()
    }

    /// Longest hop length a Hop target may ask for [m].
    #[classattr]
    fn max_hop_length() -> Real {
        hopper_core::task::episode::MAX_HOP_LENGTH
    }

    /// Most hops a HopSequence episode may ask for.
    #[classattr]
    fn max_hops() -> usize {
        hopper_core::task::MAX_HOPS
    }

    /// Largest |q2d| a Balance target may ask for [rad].
    #[classattr]
    fn max_target_q2() -> Real {
        hopper_core::task::episode::MAX_TARGET_Q2
    }

    /// Names of the observation's components, in index order.
    #[classattr]
    fn obs_names() -> Vec<&'static str> {
        observation::NAMES.to_vec()
    }

    /// Lower bounds of the observation space.
    #[classattr]
    fn obs_low() -> Vec<f32> {
        observation::LOW.to_vec()
    }

    /// Upper bounds of the observation space.
    #[classattr]
    fn obs_high() -> Vec<f32> {
        observation::HIGH.to_vec()
    }

    /// The exact state of every environment (robot, episode, random stream), as bytes (see `set_snapshot`; pickling and
    /// `copy.deepcopy` use it): a copy continues bit-identically.
    fn get_snapshot<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        Ok(PyBytes::new(py, &self.batch.snapshot().map_err(to_py_err)?))
    }

    /// Restores `get_snapshot()` bytes of every environment (robot, episode, random stream) of the same size; all or nothing
    /// (ValueError for bytes that are not such a snapshot).
    fn set_snapshot(&mut self, snapshot: &[u8]) -> PyResult<()> {
        self.batch.restore(snapshot).map_err(to_py_err)
    }

    /// Env `index` alone (robot, episode, random stream) with row `index` of `obs`, the
    /// observation it last gave, as bytes: `set_env_snapshot` puts it into any env of a
    /// batch of the same configuration, which then continues as this env would have.
    fn get_env_snapshot<'py>(
        &self,
        py: Python<'py>,
        index: Int,
        obs: &Bound<'_, PyAny>,
    ) -> PyResult<Bound<'py, PyBytes>> {
        let n = self.batch.len();
        let i = index.index(n)?;
        let d = self.batch.config().obs_dim();
        let obs = check::<f32>(obs, "obs", &[n, d])?;
        let r = obs.try_readonly().map_err(|e| PyValueError::new_err(format!("obs: {e}")))?;
        let slice = r.as_slice().map_err(|_| PyValueError::new_err("obs: must be contiguous"))?;
        let bytes = self.batch.env_snapshot(i, &slice[i * d..(i + 1) * d]).map_err(to_py_err)?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// Replaces env `index` by `get_env_snapshot()` bytes of an env of a batch of the same
    /// configuration and writes its observation into row `index` of `obs`; all or nothing
    /// (ValueError for bytes that are not such a snapshot).
    fn set_env_snapshot(&mut self, index: Int, snapshot: &[u8], obs: &Bound<'_, PyAny>) -> PyResult<()> {
        let n = self.batch.len();
        let i = index.index(n)?;
        let d = self.batch.config().obs_dim();
        let obs = check::<f32>(obs, "obs", &[n, d])?;
        let mut w = obs.try_readwrite().map_err(|e| PyValueError::new_err(format!("obs: {e}")))?;
        let slice = w.as_slice_mut().map_err(|_| PyValueError::new_err("obs: must be contiguous"))?;
        self.batch.restore_env(i, snapshot, &mut slice[i * d..(i + 1) * d]).map_err(to_py_err)
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let restore = py.import("hopper_env._core")?.getattr("_task_batch_from_snapshot")?;
        let bytes = self.get_snapshot(py)?;
        Ok((
            restore,
            PyTuple::new(py, [bytes.into_any(), self.batch.threads().into_pyobject(py)?.into_any()])?,
        ))
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.batch.len()
    }

    #[getter]
    fn control_period(&self) -> Real {
        self.batch.config().control_period
    }

    #[getter]
    fn torque_limit(&self) -> Real {
        self.batch.config().torque_limit
    }

    #[getter]
    fn max_episode_steps(&self) -> usize {
        self.batch.config().max_steps()
    }

    #[getter]
    fn dt(&self) -> Real {
        self.batch.config().dt
    }

    /// The nominal parameters (what the task was configured with).
    #[getter]
    fn params(&self) -> PyParams {
        PyParams { inner: self.batch.config().params }
    }

    /// The resolved configuration as a dict: every option of the table but `params`
    /// (see the `params` property), and `max_episode_steps`.
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let c = self.batch.config();
        let d = PyDict::new(py);
        for opt in OPTIONS {
            match (opt.get)(c) {
                OptionValue::Number(v) => d.set_item(opt.name, v)?,
                OptionValue::Range(a, b) => d.set_item(opt.name, (a, b))?,
                OptionValue::Params(_) => continue,
            }
            if opt.name == "episode_length" {
                d.set_item("max_episode_steps", c.max_steps())?;
            }
        }
        Ok(d)
    }

    /// The option table: one dict per option (`name`, `kind`, `unit`, `task`, `doc`,
    /// and the defaults of each task, `default_balance`, `default_hop` and
    /// `default_hop_sequence`), from which the env docstrings' Arguments tables are made.
    #[staticmethod]
    fn options<'py>(py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let defaults = TaskKind::ALL.map(TaskConfig::defaults);
        OPTIONS
            .iter()
            .map(|opt| {
                let d = PyDict::new(py);
                d.set_item("name", opt.name)?;
                let kind = match opt.kind {
                    OptionKind::Number => "number",
                    OptionKind::Range => "range",
                    OptionKind::Params => "params",
                };
                d.set_item("kind", kind)?;
                d.set_item("unit", opt.unit)?;
                d.set_item("task", opt.task.map(|t| t.name()))?;
                d.set_item("doc", opt.doc)?;
                for (kind, cfg) in TaskKind::ALL.iter().zip(&defaults) {
                    let key = format!("default_{}", kind.name());
                    match (opt.get)(cfg) {
                        OptionValue::Number(v) => d.set_item(&key, v)?,
                        OptionValue::Range(a, b) => d.set_item(&key, (a, b))?,
                        OptionValue::Params(p) => d.set_item(&key, PyParams { inner: p })?,
                    }
                }
                Ok(d)
            })
            .collect()
    }

    /// Resets env `index` (seed re-seeds its stream; target fixes the hop length or the
    /// target knee angle; targets, HopSequence only, the hop lengths, and so how many
    /// hops) and writes its first observation into row `index` of `obs`.
    #[pyo3(signature = (index, obs, seed=None, target=None, state=None, targets=None))]
    fn reset(
        &mut self,
        index: Int,
        obs: &Bound<'_, PyAny>,
        seed: Option<Int>,
        target: Option<Real>,
        state: Option<[Real; 9]>,
        targets: Option<Vec<Real>>,
    ) -> PyResult<()> {
        let targets = match (target, targets) {
            (Some(_), Some(_)) => return Err(PyValueError::new_err("give target or targets, not both")),
            (Some(t), None) => vec![t],
            (None, Some(ts)) if ts.is_empty() => return Err(PyValueError::new_err("targets: is empty")),
            (None, ts) => ts.unwrap_or_default(),
        };
        let n = self.batch.len();
        let i = index.index(n)?;
        let seed = seed.map(|s| s.seed("seed")).transpose()?;
        let d = self.batch.config().obs_dim();
        let obs = check::<f32>(obs, "obs", &[n, d])?;
        let mut w = obs.try_readwrite().map_err(|e| PyValueError::new_err(format!("obs: {e}")))?;
        let slice = w.as_slice_mut().map_err(|_| PyValueError::new_err("obs: must be contiguous"))?;
        let start = state.map(|s| hopper_core::State::from_column_slice(&s));
        self.batch
            .reset_with(i, seed, &targets, start.as_ref(), &mut slice[i * d..(i + 1) * d])
            .map_err(to_py_err)
    }

    /// One control period for all envs; every buffer is written in place. Nothing is
    /// written (and nothing moves) if any argument is bad.
    #[pyo3(signature = (actions, same_step, obs, reward, terminated, truncated, terms, ended, metrics, final_obs, diverged))]
    #[allow(clippy::too_many_arguments)]
    fn step(
        &mut self,
        py: Python<'_>,
        actions: &Bound<'_, PyAny>,
        same_step: bool,
        obs: &Bound<'_, PyAny>,
        reward: &Bound<'_, PyAny>,
        terminated: &Bound<'_, PyAny>,
        truncated: &Bound<'_, PyAny>,
        terms: &Bound<'_, PyAny>,
        ended: &Bound<'_, PyAny>,
        metrics: &Bound<'_, PyAny>,
        final_obs: &Bound<'_, PyAny>,
        diverged: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let n = self.batch.len();
        let a = f64_array(actions, "actions")?;
        if a.shape() != [n] {
            return Err(PyValueError::new_err(format!(
                "actions: expected shape ({n},), got {:?}",
                a.shape()
            )));
        }
        // Every output must be a writable array of the right type and shape before
        // anything moves; the checks are rust-numpy's, no Python attribute lookups.
        let d = self.batch.config().obs_dim();
        let outs = (
            writable_out::<f32>(obs, "obs", &[n, d])?,
            writable_out::<f64>(reward, "reward", &[n])?,
            writable_out::<bool>(terminated, "terminated", &[n])?,
            writable_out::<bool>(truncated, "truncated", &[n])?,
            writable_out::<f64>(terms, "terms", &[n, N_TERMS])?,
            writable_out::<bool>(ended, "ended", &[n])?,
            writable_out::<f64>(metrics, "metrics", &[n, N_METRICS])?,
            writable_out::<f32>(final_obs, "final_obs", &[n, d])?,
            writable_out::<bool>(diverged, "diverged", &[n])?,
        );
        let sc = &mut self.scratch;
        sc.actions.iter_mut().zip(a.as_array().iter()).for_each(|(d, s)| *d = *s);
        drop(a);
        let mode = if same_step { Autoreset::SameStep } else { Autoreset::NextStep };
        let batch = &mut self.batch;
        py.allow_threads(|| batch.step(&sc.actions, mode, &mut sc.out.view())).map_err(to_py_err)?;
        let o = &sc.out;
        copy_out(&outs.0, "obs", &o.obs)?;
        copy_out(&outs.1, "reward", &o.reward)?;
        copy_out(&outs.2, "terminated", &o.terminated)?;
        copy_out(&outs.3, "truncated", &o.truncated)?;
        copy_out(&outs.4, "terms", &o.terms)?;
        copy_out(&outs.5, "ended", &o.ended)?;
        copy_out(&outs.6, "metrics", &o.metrics)?;
        copy_out(&outs.7, "final_obs", &o.final_obs)?;
        copy_out(&outs.8, "diverged", &o.diverged)?;
        Ok(())
    }

    /// True state `(x, y, q1, q2, ẋ, ẏ, q̇1, q̇2, u)` of env `index`.
    fn state<'py>(&self, py: Python<'py>, index: Int) -> PyResult<Bound<'py, PyArray1<Real>>> {
        let i = index.index(self.batch.len())?;
        Ok(PyArray1::from_slice(py, self.batch.state(i).as_slice()))
    }

    /// Everything the renderer needs of env `index`: state, contact force, target, foot start,
    /// episode time, link lengths, friction.
    fn render_data<'py>(&self, py: Python<'py>, index: Int) -> PyResult<Bound<'py, PyDict>> {
        let i = index.index(self.batch.len())?;
        let d = PyDict::new(py);
        d.set_item("state", PyArray1::from_slice(py, self.batch.state(i).as_slice()))?;
        d.set_item("contact_force", self.batch.contact_force(i))?;
        d.set_item("target", self.batch.target(i))?;
        d.set_item("x_start", self.batch.x_start(i))?;
        d.set_item("time", self.batch.episode_time(i))?;
        let p = &self.batch.model(i).params;
        d.set_item("l1", p.l1)?;
        d.set_item("l2", p.l2)?;
        d.set_item("mu", p.mu)?;
        Ok(d)
    }

    /// Hop tasks: `(requested, landed)` of env `index`'s episode, the requested hop
    /// lengths and the lengths of the hops that have rebalanced so far, in order [m].
    fn hops(&self, index: Int) -> PyResult<(Vec<Real>, Vec<Real>)> {
        let i = index.index(self.batch.len())?;
        let (requested, landed) = self.batch.hops(i);
        Ok((requested.to_vec(), landed.to_vec()))
    }

    /// Parameters env `index` runs this episode (after randomisation).
    fn episode_params(&self, index: Int) -> PyResult<PyParams> {
        let i = index.index(self.batch.len())?;
        Ok(PyParams { inner: self.batch.model(i).params })
    }

    fn __repr__(&self) -> String {
        format!("TaskBatch(num_envs={}, version={})", self.batch.len(), self.batch.config().version)
    }
}

/// A `TaskBatch` from `get_snapshot()` bytes (what unpickling calls).
#[pyfunction]
pub fn _task_batch_from_snapshot(snapshot: &[u8], num_threads: Int) -> PyResult<PyTaskBatch> {
    let threads = num_threads.usize("num_threads", 0, MAX_THREADS)?;
    let batch = EnvBatch::from_snapshot(snapshot, threads).map_err(to_py_err)?;
    let scratch = Scratch::new(&batch).map_err(to_py_err)?;
    Ok(PyTaskBatch { batch, scratch })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyTaskBatch>()?;
    m.add_function(wrap_pyfunction!(_task_batch_from_snapshot, m)?)?;
    Ok(())
}
