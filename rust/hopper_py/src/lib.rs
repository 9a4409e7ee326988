//! PyO3 bindings of `hopper_core`, built by maturin as `hopper_env._core`.
//!
//! A thin layer: it converts and validates arrays once, releases the GIL around
//! the stepping and planning loops and calls into the core. No physics here.

mod adapt;
mod balance;
mod common;
mod controller;
mod params;
mod simulator;
mod task;

use hopper_core::state;
use hopper_core::SimConfig;
use pyo3::prelude::*;

/// Lanes the core steps systems in: the widest this CPU has (8 with AVX-512, 4 with
/// AVX2, else 1), at most the width set by `set_lane_width`.
#[pyfunction]
fn lane_width() -> usize {
    hopper_core::lanes::lane_width()
}

/// Steps systems in at most `width` lanes (1, 4 or 8) from now on, in the whole process.
/// Results are bit-identical at every width: this is for benchmarks and tests that
/// compare the widths on one machine. Raises ValueError for any other width.
#[pyfunction]
fn set_lane_width(width: common::Int) -> PyResult<()> {
    let w = width.usize("width", 1, hopper_core::lanes::MAX_LANES)?;
    if ![1, 4, 8].contains(&w) {
        return Err(pyo3::exceptions::PyValueError::new_err(format!("width must be 1, 4 or 8, got {w}")));
    }
    hopper_core::lanes::limit_width(w);
    Ok(())
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<params::PyParams>()?;
    m.add_class::<simulator::Simulator>()?;
    m.add_class::<adapt::PyMassEstimates>()?;
    m.add_function(wrap_pyfunction!(adapt::_mass_estimates_from_snapshot, m)?)?;
    m.add_function(wrap_pyfunction!(simulator::_simulator_from_snapshot, m)?)?;
    controller::register(m)?;
    task::register(m)?;
    m.add_function(wrap_pyfunction!(balance::balance_gains, m)?)?;
    m.add_function(wrap_pyfunction!(balance::balanced_q1, m)?)?;
    m.add_function(wrap_pyfunction!(balance::rest_state, m)?)?;
    m.add_function(wrap_pyfunction!(balance::balance_error, m)?)?;
    m.add_function(wrap_pyfunction!(params::_params_from_dict, m)?)?;
    m.add_function(wrap_pyfunction!(lane_width, m)?)?;
    m.add_function(wrap_pyfunction!(set_lane_width, m)?)?;
    m.add("STATE_NAMES", state::NAMES.to_vec())?;
    m.add("STATE_BOUNDS", state::BOUNDS.to_vec())?;
    m.add("DEFAULT_DT", SimConfig::DEFAULT_DT)?;
    m.add("DEFAULT_MAX_PENETRATION", SimConfig::DEFAULT_MAX_PENETRATION)?;
    m.add("HOP_TOLERANCE", hopper_core::measure::HOP_TOLERANCE)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
