//! # hopper_core
//!
//! Physics of the planar one-joint knee-leg hopper of Azad & Featherstone
//! ("Balancing and hopping motion of a planar hopper with one actuator"):
//! floating-base two-link dynamics (eqs 1–4), the nonlinear compliant ground
//! contact with Coulomb friction and tangential deformation state (eq 7), fixed-step
//! integrators for that stiff contact, and a batch of independent systems.
//!
//! No Python here: the bindings live in `hopper_py`. The model is documented in
//! `docs/model.md`.

#![warn(missing_docs)]

pub mod batch;
pub mod contact;
pub mod controller;
pub mod dynamics;
pub mod error;
pub mod integrator;
pub mod lanes;
pub mod math;
pub mod measure;
pub mod params;
pub mod snapshot;
pub mod state;
pub mod system;
pub mod task;

pub use batch::Batch;
pub use contact::Contact;
pub use error::{Error, Result};
pub use math::Real;
pub use params::{Model, Params};
pub use state::State;
pub use system::{Divergence, SimConfig, System};
