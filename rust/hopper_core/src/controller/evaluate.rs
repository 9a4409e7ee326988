//! Runs a hop plan on the full contact model, as a policy would run it (discrete
//! control rate, zero-order hold, torque limit), and measures the hop. The planner
//! uses this to choose plans; tests and the paper figures use it to report.

use crate::controller::balance::balance_error;
use crate::controller::flight::Ballistic;
use crate::controller::hop::{HopPlan, HopState, Phase};
use crate::controller::stance::StanceState;
use crate::math::Real;
use crate::measure::{fallen, HopTracker};
use crate::params::Model;
use crate::state::{self, State};
use crate::system::{SimConfig, System};
use serde::{Deserialize, Serialize};

/// How a hop is run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RunConfig {
    /// Control period (zero-order hold) \[s\].
    pub control_period: Real,
    /// Actuator torque limit [N m].
    pub torque_limit: Real,
    /// Physics settings.
    pub sim: SimConfig,
    /// State-error norm `‖(q1 − q1d, q2 − q2d, q̇1, q̇2)‖` below which the hopper counts as balanced.
    pub balanced_tol: Real,
    /// Longest time simulated after touchdown \[s\].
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

impl RunConfig {
    /// How a task runs its controller: its control period, torque limit and balanced
    /// tolerance (the physics step is the default, as in the tasks).
    pub fn for_task(task: &crate::task::TaskConfig) -> RunConfig {
        RunConfig {
            control_period: task.control_period,
            torque_limit: task.torque_limit,
            balanced_tol: task.balanced_tol,
            ..RunConfig::default()
        }
    }
}

/// What happened in one hop.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct HopMetrics {
    /// Joint state at the end of the launch reference.
    pub launch_end: StanceState,
    /// Times from the start of the launch \[s\]: lift-off, the start of the first flight
    /// (`None` if there was none).
    pub liftoff: Option<Real>,
    /// Touchdown, the end of the first flight, from the start of the launch \[s\]
    /// (`None` if the hopper did not land).
    pub touchdown: Option<Real>,
    /// Lift-off to touchdown \[s\].
    pub flight_time: Real,
    /// The controller's flight clock: from the first step of its flight phase with the
    /// foot off the ground to touchdown \[s\]. Shorter than `flight_time` when the foot
    /// leaves before the launch reference ends; the flight foot path (eq 20) runs on
    /// this clock, so the planner fits `TH` to it.
    pub flight_phase_time: Real,
    /// CoM offset X at touchdown \[m\].
    pub touchdown_x: Real,
    /// Foot velocity just before touchdown [m/s].
    pub touchdown_velocity: (Real, Real),
    /// Foot x at the start, at touchdown, and at the end \[m\]: here at the start.
    pub x_start: Real,
    /// Foot x just after touchdown \[m\].
    pub x_touchdown: Real,
    /// Foot x when the run ended (rebalanced, fallen or given up) \[m\].
    pub x_end: Real,
    /// Distance the foot slid in the launch (before lift-off) and after touchdown \[m\]:
    /// here in the launch.
    pub slip_launch: Real,
    /// Distance the foot slid after touchdown \[m\].
    pub slip_landing: Real,
    /// Time from touchdown to balanced \[s\].
    pub rebalance_time: Option<Real>,
    /// Knee or head touched the ground, or the simulation diverged.
    pub fell: bool,
    /// Peak |τ| in the launch, in flight, and after touchdown [N m]: here in the launch
    /// (and any balance before it).
    pub peak_tau_launch: Real,
    /// Peak |τ| in the flight phase [N m].
    pub peak_tau_flight: Real,
    /// Peak |τ| after touchdown [N m].
    pub peak_tau_landing: Real,
}

impl HopMetrics {
    /// Foot displacement from its start to where it settled \[m\].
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
    /// Joint state `η = (q1, q2, q̇1, q̇2)` when the launch reference ended [rad, rad/s]
    /// (zero if the hopper fell first).
    pub end: StanceState,
    /// Smallest vertical ground force `Fy` after any physics step of the launch \[N\].
    pub min_fy: Real,
    /// Largest friction ratio `|Fx| / Fy` while the foot was loaded (compare `μ`) [-].
    pub max_friction_ratio: Real,
    /// Distance the foot slipped towards +x \[m\].
    pub slip_forward: Real,
    /// Distance the foot slipped towards −x \[m\].
    pub slip_backward: Real,
    /// Peak |τ| commanded in the launch [N m].
    pub peak_tau: Real,
    /// Knee or head touched the ground, or the simulation diverged, before the launch ended.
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
    let mut out = LaunchMetrics { min_fy: Real::INFINITY, ..LaunchMetrics::default() };
    let Some((mut sys, substeps)) = start_system(truth, start, cfg) else {
        return LaunchMetrics { fell: true, ..out };
    };
    let mut runner = PlanRunner::new(ctrl, plan, cfg);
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

/// A controller that can be run through a hop: the planner's own [`HopState`], or
/// the batched [`AnalyticPolicy`](crate::controller::policy::AnalyticPolicy).
pub trait HopController {
    /// Torque for the next control period (already limited), from an observation.
    fn act(&mut self, obs: &State, contact: bool) -> Real;
    /// The phase after the last [`act`](Self::act).
    fn phase(&self) -> Phase;
}

/// One system of a batched [`AnalyticPolicy`](crate::controller::policy::AnalyticPolicy)
/// as a [`HopController`]: `PolicySystem(&mut policy, i)`.
pub struct PolicySystem<'a>(pub &'a mut crate::controller::policy::AnalyticPolicy, pub usize);

impl HopController for PolicySystem<'_> {
    fn act(&mut self, obs: &State, contact: bool) -> Real {
        self.0.act_state(self.1, obs, contact)
    }

    fn phase(&self) -> Phase {
        self.0.phase(self.1)
    }
}

/// The planner's view of a policy: one [`HopState`] on one plan, torque-limited.
pub struct PlanRunner<'a> {
    /// The controller's model (what it believes, not necessarily the true model).
    pub model: &'a Model,
    /// The plan being run.
    pub plan: &'a HopPlan,
    /// The controller's phase and clocks.
    pub state: HopState,
    /// Control period (zero-order hold) \[s\].
    pub control_period: Real,
    /// Actuator torque limit [N m].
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
/// `None` for a start that is not a physical state (the run then counts as a fall).
fn start_system(truth: &Model, start: &State, cfg: &RunConfig) -> Option<(System, usize)> {
    let mut sys = System::new(*truth);
    sys.set_state(start, 0).ok()?;
    Some((sys, (cfg.control_period / cfg.sim.dt).round().max(1.0) as usize))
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
    run_hop_liftoff(ctrl, truth, plan, start, cfg).0
}

/// [`run_hop`], and the lift-off the controller measured (its CoM x relative to the
/// hop's start), if the hopper lifted off.
pub fn run_hop_liftoff(
    ctrl: &Model,
    truth: &Model,
    plan: &HopPlan,
    start: &State,
    cfg: &RunConfig,
) -> (HopMetrics, Option<Ballistic>) {
    let mut runner = PlanRunner::new(ctrl, plan, cfg);
    let landing = StanceState::new(plan.landing.q1d, plan.landing.q2d, 0.0, 0.0);
    let h = run_hop_with(truth, start, cfg, &landing, plan.launch.duration() + 2.0, &mut runner);
    let liftoff =
        runner.state.ballistic.map(|b| Ballistic { com: (b.com.0 - runner.state.x_start, b.com.1), ..b });
    (h, liftoff)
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
    let mut out = HopMetrics { x_start: start[state::X], ..HopMetrics::default() };
    let Some((mut sys, substeps)) = start_system(truth, start, cfg) else {
        return HopMetrics { fell: true, ..out };
    };
    let mut hop = HopTracker::default();
    let mut t = 0.0;
    let mut launched = false;
    let mut flight_phase_start = None;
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
            let was_contact = sys.contact().in_contact;
            sys.advance(&cfg.sim, tau, 1);
            hop.substep(truth, t, &before, was_contact, sys.state(), sys.contact());
            if phase == Phase::Flight && !sys.contact().in_contact && flight_phase_start.is_none() {
                flight_phase_start = Some(t);
            }
        }
        t += cfg.control_period;
        let s = *sys.state();
        if sys.diverged().is_some() || fallen(truth, &s) {
            out.fell = true;
            break;
        }
        if let Some(td) = hop.touchdown {
            let e = balance_error(&s, landing[0], landing[1]);
            hop.check_rebalanced(t, e, sys.contact().in_contact, cfg.balanced_tol);
            if hop.rebalanced.is_some() || t - td > cfg.max_after_touchdown {
                break;
            }
        } else if t > t_give_up {
            break;
        }
    }
    out.liftoff = hop.liftoff;
    out.touchdown = hop.touchdown;
    out.flight_time = hop.flight_time().unwrap_or(0.0);
    out.flight_phase_time = match (flight_phase_start, hop.touchdown) {
        (Some(a), Some(b)) => b - a,
        _ => 0.0,
    };
    out.touchdown_x = hop.touchdown_x;
    out.touchdown_velocity = hop.touchdown_velocity;
    out.x_touchdown = hop.x_touchdown;
    out.slip_launch = hop.slip_launch;
    out.slip_landing = hop.slip_landing;
    out.rebalance_time = hop.time_to_rebalance();
    out.x_end = sys.state()[state::X];
    out
}
