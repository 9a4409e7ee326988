//! One hop as a sequence of phases: balance → launch → flight → landing (rebalance).
//!
//! The controller keeps its own phase and reads only what a sensor gives: the
//! generalised coordinates and velocities and a foot contact switch.

use serde::{Deserialize, Serialize};
use std::sync::Arc;

use crate::controller::balance::BalanceGains;
use crate::controller::flight::{flight_torque, Ballistic, FootPath};
use crate::controller::stance::{self, stance_part};
use crate::controller::tracking::{tracking_torque, Reference};
use crate::math::Real;
use crate::measure::HOP_TOLERANCE;
use crate::params::Model;
use crate::state::{self, State};

/// Everything a hop needs, computed once (by the planner) and shared.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HopPlan {
    /// Balanced configuration the hop starts from; its gains drive launch tracking.
    pub start: BalanceGains,
    /// The launch reference, from rest in `start` to the launch state.
    pub launch: Arc<Reference>,
    /// Gains used in flight (eq 18).
    pub flight_gains: BalanceGains,
    /// `LH` commanded to eq (20) \[m\] (the planner may offset it from the requested
    /// length to cancel the slip after landing).
    pub path_length: Real,
    /// `TH` of eq (20) \[s\].
    pub flight_duration: Real,
    /// Balanced configuration to rebalance to after landing.
    pub landing: BalanceGains,
    /// The planned flight's lift-off, CoM x relative to the hop's start: with it the
    /// foot path is re-planned from the measured lift-off ([`HopPlan::foot_path`]);
    /// `None`: the paper's fixed path.
    pub liftoff: Option<Ballistic>,
}

impl HopPlan {
    /// A plan for running a launch reference on its own (what comes after the
    /// reference is a placeholder: flight and landing use the start's gains).
    pub fn launch_only(start: BalanceGains, launch: Reference) -> HopPlan {
        HopPlan {
            start,
            launch: Arc::new(launch),
            flight_gains: start,
            path_length: 0.5,
            flight_duration: 0.28,
            landing: start,
            liftoff: None,
        }
    }

    /// The foot path of eq (20) for a hop that started at `x_start` and lifted off as
    /// `measured`. With a planned lift-off ([`HopPlan::liftoff`]) the path is re-planned
    /// so that the foot lands where the plan put it relative to the CoM, when the CoM
    /// is as high as the plan's touchdown: a launch that went faster, slower or higher
    /// than planned (another friction, another mass) still lands in the posture the
    /// landing was planned for, as far as that moves the foot by at most
    /// [`HOP_TOLERANCE`]. Without a planned lift-off, or before lift-off, the planned path.
    pub fn foot_path(&self, x_start: Real, measured: Option<&Ballistic>) -> FootPath {
        let planned = FootPath { x_start, length: self.path_length, duration: self.flight_duration };
        let (Some(r), Some(b)) = (&self.liftoff, measured) else {
            return planned;
        };
        let th = self.flight_duration;
        let y_td = r.com_y(th);
        let x_td = r.com_x(th).0 - self.path_length;
        // The later root of y(t) = y_td on the measured parabola.
        let disc = b.com_vel.1 * b.com_vel.1 - 2.0 * b.g * (y_td - b.com.1);
        let t = (b.com_vel.1 + disc.max(0.0).sqrt()) / b.g;
        if !(disc >= 0.0 && t > 0.5 * th && t < 2.0 * th) {
            return planned;
        }
        // Moving the foot further than the hop tolerance from the planned path would
        // fail the hop's length anyway: past that, land off the planned posture instead.
        let shift = (b.com_x(t).0 - x_td - x_start - self.path_length).clamp(-HOP_TOLERANCE, HOP_TOLERANCE);
        FootPath { x_start, length: self.path_length + shift, duration: t }
    }
}

/// Phase of the hop controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Phase {
    /// Balancing in the start configuration (eq 13), waiting for a hop.
    Balance,
    /// Tracking the launch reference (eq 18 plus feed-forward).
    Launch,
    /// Steering the foot (eqs 19–20).
    Flight,
    /// Back on the ground: balancing to the landing configuration.
    Landing,
}

/// What the controller has observed of one hop so far.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HopState {
    /// The current phase.
    pub phase: Phase,
    /// Time in the current phase \[s\]; in flight, time since lift-off.
    pub t: Real,
    /// Foot x when the launch began \[m\].
    pub x_start: Real,
    /// Taken at lift-off.
    pub ballistic: Option<Ballistic>,
}

impl Default for HopState {
    fn default() -> Self {
        HopState { phase: Phase::Balance, t: 0.0, x_start: 0.0, ballistic: None }
    }
}

impl HopState {
    /// Starts the launch from the current observation.
    pub fn begin(&mut self, obs: &State) {
        *self = HopState { phase: Phase::Launch, t: 0.0, x_start: obs[state::X], ballistic: None };
    }

    /// What a policy does each control period: start the launch if still balancing,
    /// compute the torque, and limit it to `±limit` (a non-finite torque becomes 0).
    pub fn act(
        &mut self,
        m: &Model,
        plan: &HopPlan,
        obs: &State,
        contact: bool,
        period: Real,
        limit: Real,
    ) -> Real {
        if self.phase == Phase::Balance {
            self.begin(obs);
        }
        let tau = self.torque(m, plan, obs, contact, period);
        crate::controller::limit_torque(tau, limit)
    }

    /// Torque for the next control period of length `period`, and the phase update.
    pub fn torque(&mut self, m: &Model, plan: &HopPlan, obs: &State, contact: bool, period: Real) -> Real {
        match self.phase {
            Phase::Balance => plan.start.torque(m, obs),
            Phase::Launch => {
                if self.t < plan.launch.duration() {
                    // The torque is held over [t, t + period]: use the reference at its middle.
                    let mut r = plan.launch.at(self.t);
                    r.tau = plan.launch.at(self.t + 0.5 * period).tau;
                    self.t += period;
                    tracking_torque(m, &plan.start, obs, &r)
                } else {
                    self.phase = Phase::Flight;
                    self.t = 0.0;
                    self.flight(m, plan, obs, contact, period)
                }
            }
            Phase::Flight => self.flight(m, plan, obs, contact, period),
            Phase::Landing => {
                self.t += period;
                plan.landing.torque(m, obs)
            }
        }
    }

    fn flight(&mut self, m: &Model, plan: &HopPlan, obs: &State, contact: bool, period: Real) -> Real {
        match (contact, self.ballistic) {
            // Touchdown: rebalance (paper §III-E).
            (true, Some(_)) => {
                self.phase = Phase::Landing;
                self.t = period;
                plan.landing.torque(m, obs)
            }
            // Launch reference done, foot not yet off: unload the foot. The knee torque
            // that makes the stance normal force zero lets the CoM's upward momentum
            // carry the foot off the ground.
            (true, None) => {
                let aff = stance::affine(m, &stance_part(obs));
                if aff.f1[1].abs() > 1e-9 {
                    -aff.f0[1] / aff.f1[1]
                } else {
                    let b = Ballistic::at_liftoff(m, obs);
                    let path = plan.foot_path(self.x_start, None);
                    flight_torque(m, &plan.flight_gains, obs, &path, &b, 0.0)
                }
            }
            (false, _) => {
                let b = *self.ballistic.get_or_insert_with(|| Ballistic::at_liftoff(m, obs));
                let path = plan.foot_path(self.x_start, Some(&b));
                let tau = flight_torque(m, &plan.flight_gains, obs, &path, &b, self.t);
                self.t += period;
                tau
            }
        }
    }
}
