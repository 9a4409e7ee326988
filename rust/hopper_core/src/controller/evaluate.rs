//! Runs a hop plan on the full contact model, as a policy would run it (discrete
//! control rate, zero-order hold, torque limit), and measures the hop. The planner
//! uses this to choose plans; tests and the paper figures use it to report.

use crate::controller::hop::{HopPlan, HopState, Phase};
use crate::controller::stance::StanceState;
use crate::dynamics::{com_offset, head, knee};
use crate::math::Real;
use crate::params::Model;
use crate::state::{self, State};
use crate::system::{SimConfig, System};

/// How a hop is run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunConfig {
    /// Control period (zero-order hold) [s].
    pub control_period: Real,
    /// Actuator torque limit [N m].
    pub torque_limit: Real,
    /// Physics settings.
    pub sim: SimConfig,
    /// State-error norm `‖(q1 − q1d, q2 − q2d, q̇1, q̇2)‖` below which the hopper counts as balanced.
    pub balanced_tol: Real,
    /// Longest time simulated after touchdown [s].
    pub max_after_touchdown: Real,
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig {
            control_period: 1e-3,
            torque_limit: 400.0,
            sim: SimConfig::default(),
            balanced_tol: 1e-3,
            max_after_touchdown: 8.0,
        }
    }
}

/// What happened in one hop.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HopMetrics {
    /// Joint state at the end of the launch reference.
    pub launch_end: StanceState,
    /// Times from the start of the launch [s].
    pub liftoff: Option<Real>,
    pub touchdown: Option<Real>,
    /// Lift-off to touchdown [s].
    pub flight_time: Real,
    /// CoM offset X at touchdown [m].
    pub touchdown_x: Real,
    /// Foot velocity just before touchdown [m/s].
    pub touchdown_velocity: (Real, Real),
    /// Foot x at the start, at touchdown, and at the end [m].
    pub x_start: Real,
    pub x_touchdown: Real,
    pub x_end: Real,
    /// Distance the foot slid in the launch (before lift-off) and after touchdown [m].
    pub slip_launch: Real,
    pub slip_landing: Real,
    /// Time from touchdown to balanced [s].
    pub rebalance_time: Option<Real>,
    /// Knee or head touched the ground, or the simulation diverged.
    pub fell: bool,
    /// Peak |τ| in the launch, in flight, and after touchdown [N m].
    pub peak_tau_launch: Real,
    pub peak_tau_flight: Real,
    pub peak_tau_landing: Real,
}

impl HopMetrics {
    /// Foot displacement from its start to where it settled [m].
    pub fn hop_length(&self) -> Real {
        self.x_end - self.x_start
    }

    /// Landed and rebalanced without falling.
    pub fn success(&self) -> bool {
        !self.fell && self.touchdown.is_some() && self.rebalance_time.is_some()
    }
}

/// What the launch alone did: the joint state when the reference ends, and the ground
/// forces and slip on the way.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LaunchMetrics {
    pub end: StanceState,
    pub min_fy: Real,
    pub max_friction_ratio: Real,
    pub slip_forward: Real,
    pub slip_backward: Real,
    pub peak_tau: Real,
    pub fell: bool,
}

/// Runs only the launch of `plan` (the balance-to-launch-state part) on the true model.
pub fn run_launch(
    ctrl: &Model,
    truth: &Model,
    plan: &HopPlan,
    start: &State,
    cfg: &RunConfig,
) -> LaunchMetrics {
    let (mut sys, substeps) = start_system(truth, start, cfg);
    let mut runner = PlanRunner::new(ctrl, plan, cfg);
    let mut out = LaunchMetrics { min_fy: Real::INFINITY, ..LaunchMetrics::default() };
    loop {
        let obs = observe(sys.state());
        let tau = runner.act(&obs, sys.contact().in_contact);
        if runner.phase() != Phase::Launch {
            out.end = StanceState::new(obs[state::Q1], obs[state::Q2], obs[state::W1], obs[state::W2]);
            return out;
        }
        out.peak_tau = out.peak_tau.max(tau.abs());
        for _ in 0..substeps {
            let x0 = sys.state()[state::X];
            sys.advance(&cfg.sim, tau, 1);
            let c = sys.contact();
            out.min_fy = out.min_fy.min(c.fy);
            if c.fy > 0.0 {
                out.max_friction_ratio = out.max_friction_ratio.max(c.fx.abs() / c.fy);
            }
            if c.slipping {
                let dx = sys.state()[state::X] - x0;
                if dx > 0.0 {
                    out.slip_forward += dx;
                } else {
                    out.slip_backward -= dx;
                }
            }
        }
        if sys.diverged().is_some() || fallen(truth, sys.state()) {
            out.fell = true;
            return out;
        }
    }
}

/// What the controller sees of a state: everything but the ground deformation `u`.
pub fn observe(s: &State) -> State {
    let mut o = *s;
    o[state::U] = 0.0;
    o
}

/// Any point other than the foot below the ground.
pub fn fallen(m: &Model, s: &State) -> bool {
    knee(m, s)[1] < 0.0 || head(m, s)[1] < 0.0
}

/// A controller that can be run through a hop: the planner's own [`HopState`], or
/// the batched [`AnalyticPolicy`](crate::controller::policy::AnalyticPolicy).
pub trait HopController {
    /// Torque for the next control period (already limited), from an observation.
    fn act(&mut self, obs: &State, contact: bool) -> Real;
    /// The phase after the last [`act`](Self::act).
    fn phase(&self) -> Phase;
}

/// The planner's view of a policy: one [`HopState`] on one plan, torque-limited.
pub struct PlanRunner<'a> {
    pub model: &'a Model,
    pub plan: &'a HopPlan,
    pub state: HopState,
    pub control_period: Real,
    pub torque_limit: Real,
}

impl<'a> PlanRunner<'a> {
    /// A fresh runner (phase: balance) at `cfg`'s control period and torque limit.
    pub fn new(model: &'a Model, plan: &'a HopPlan, cfg: &RunConfig) -> PlanRunner<'a> {
        PlanRunner {
            model,
            plan,
            state: HopState::default(),
            control_period: cfg.control_period,
            torque_limit: cfg.torque_limit,
        }
    }
}

/// The true system at `start`, and the physics steps per control period.
fn start_system(truth: &Model, start: &State, cfg: &RunConfig) -> (System, usize) {
    let mut sys = System::new(*truth);
    sys.set_state(start, 0).expect("finite start");
    (sys, (cfg.control_period / cfg.sim.dt).round().max(1.0) as usize)
}

impl HopController for PlanRunner<'_> {
    fn act(&mut self, obs: &State, contact: bool) -> Real {
        self.state.act(self.model, self.plan, obs, contact, self.control_period, self.torque_limit)
    }

    fn phase(&self) -> Phase {
        self.state.phase
    }
}

/// Runs `plan` from `start` (at rest, balanced in the plan's start configuration)
/// with the controller's model `ctrl` on the true model `truth`.
pub fn run_hop(ctrl: &Model, truth: &Model, plan: &HopPlan, start: &State, cfg: &RunConfig) -> HopMetrics {
    let mut runner = PlanRunner::new(ctrl, plan, cfg);
    let landing = StanceState::new(plan.landing.q1d, plan.landing.q2d, 0.0, 0.0);
    run_hop_with(truth, start, cfg, &landing, plan.launch.duration() + 2.0, &mut runner)
}

/// Runs any [`HopController`] through a hop on the true model and measures it.
/// `landing` is the balanced state to rebalance to; the run gives up if no
/// touchdown happened by `t_give_up`.
pub fn run_hop_with(
    truth: &Model,
    start: &State,
    cfg: &RunConfig,
    landing: &StanceState,
    t_give_up: Real,
    ctrl: &mut impl HopController,
) -> HopMetrics {
    let (mut sys, substeps) = start_system(truth, start, cfg);
    let mut out = HopMetrics { x_start: start[state::X], ..HopMetrics::default() };
    let mut t = 0.0;
    let mut launched = false;
    loop {
        let obs = observe(sys.state());
        let tau = ctrl.act(&obs, sys.contact().in_contact);
        let phase = ctrl.phase();
        if phase == Phase::Launch {
            launched = true;
        } else if launched && out.launch_end == StanceState::zeros() {
            out.launch_end = StanceState::new(obs[state::Q1], obs[state::Q2], obs[state::W1], obs[state::W2]);
        }
        let peak = match phase {
            Phase::Launch | Phase::Balance => &mut out.peak_tau_launch,
            Phase::Flight => &mut out.peak_tau_flight,
            Phase::Landing => &mut out.peak_tau_landing,
        };
        *peak = peak.max(tau.abs());
        for _ in 0..substeps {
            let before = *sys.state();
            sys.advance(&cfg.sim, tau, 1);
            let s = sys.state();
            let dx = (s[state::X] - before[state::X]).abs();
            if sys.contact().slipping {
                if out.touchdown.is_some() {
                    out.slip_landing += dx;
                } else {
                    out.slip_launch += dx;
                }
            }
            if out.liftoff.is_none() && !sys.contact().in_contact && phase == Phase::Flight {
                out.liftoff = Some(t);
            }
            if out.liftoff.is_some() && out.touchdown.is_none() && sys.contact().in_contact {
                out.touchdown = Some(t);
                out.flight_time = t - out.liftoff.unwrap_or(t);
                out.touchdown_x = com_offset(truth, s)[0];
                out.touchdown_velocity = (before[state::VX], before[state::VY]);
                out.x_touchdown = s[state::X];
            }
        }
        t += cfg.control_period;
        let s = *sys.state();
        if sys.diverged().is_some() || fallen(truth, &s) {
            out.fell = true;
            break;
        }
        if let Some(td) = out.touchdown {
            let e =
                (StanceState::new(s[state::Q1], s[state::Q2], s[state::W1], s[state::W2]) - landing).norm();
            if out.rebalance_time.is_none() && e < cfg.balanced_tol && sys.contact().in_contact {
                out.rebalance_time = Some(t - td);
            }
            if out.rebalance_time.is_some() || t - td > cfg.max_after_touchdown {
                break;
            }
        } else if t > t_give_up {
            break;
        }
    }
    out.x_end = sys.state()[state::X];
    out
}
