//! The analytic controller as a policy for a batch: a discrete control rate with
//! zero-order hold, an actuator torque limit, and a phase kept per system. It reads
//! only what sensors give: `(x, y, q1, q2, ẋ, ẏ, q̇1, q̇2)` and a foot contact switch
//! (not the ground deformation `u`).

use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::sync::Arc;

use crate::controller::adapt::{AdaptiveBalance, AdaptiveHop, IdentifyConfig};
use crate::controller::balance::{balance_error, BalanceGains};
use crate::controller::friction;
use crate::controller::hop::{HopState, Phase};
use crate::controller::planner::{HopPlanner, HopRequest, PlannedHop, PlannerConfig};
use crate::controller::recovery::Recovery;
use crate::controller::tracking::{sine_point, tracking_torque};
use crate::error::{Error, Result};
use crate::math::Real;
use crate::measure::HOP_TOLERANCE;
use crate::params::Model;
use crate::state::State;

/// Resolution of the hop-length grid the policy plans on \[m\].
pub const HOP_GRID: Real = 0.01;

/// Balance error ([`balance_error`]) below which a hop sequence launches its next
/// hop: the Hop task's rebalanced tolerance, so the launch starts from the rest its
/// reference assumes.
pub const SEQUENCE_REST_TOL: Real = 1e-2;

/// Number of observed state components: the state without `u`.
pub const OBS_DIM: usize = 8;

/// What one system's controller is asked to do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Task {
    /// Balance in the balanced configuration with knee angle `q2` (eq 13).
    Balance {
        /// Knee angle of the balanced configuration \[rad\].
        q2: Real,
    },
    /// Hop (planned by the [`HopPlanner`]) and rebalance.
    Hop(HopRequest),
    /// Hop from a given launch state (see [`HopPlanner::plan_from_launch_state`]).
    HopFrom {
        /// Hop length and the start and landing configurations.
        request: HopRequest,
        /// Launch state `η_d = (q1, q2, q̇1, q̇2)` at lift-off [rad, rad/s].
        launch_state: [Real; 4],
        /// Correct the reference so that the launch ends at `launch_state` on the full
        /// model ([`corrected_reference`](crate::controller::launch::corrected_reference)).
        correct: bool,
    },
    /// Track `X_d = ρ sin ωt` about the balanced configuration with knee angle `q2`
    /// (eq 18, paper Fig 3).
    Sine {
        /// Knee angle of the balanced configuration \[rad\].
        q2: Real,
        /// Amplitude `ρ` of `X_d` \[m\].
        rho: Real,
        /// Angular frequency `ω` [rad/s].
        omega: Real,
    },
}

/// Settings of the policy.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PolicyConfig {
    /// Control period \[s\]; the torque is held between calls.
    pub control_period: Real,
    /// Actuator torque limit [N m].
    pub torque_limit: Real,
    /// The controllers estimate the robot's mass factor and scale their torques by it:
    /// hops identify it before they launch ([`AdaptiveHop`]), balancing as it goes
    /// ([`AdaptiveBalance`]), and balancing also runs the [`Recovery`] layer over eq
    /// (13); `None`: the paper's controller.
    pub identify: Option<IdentifyConfig>,
}

impl Default for PolicyConfig {
    fn default() -> Self {
        PolicyConfig { control_period: 1e-3, torque_limit: 400.0, identify: None }
    }
}

impl PolicyConfig {
    /// Checks that the control period and the torque limit are positive and finite.
    pub fn validate(&self) -> Result<()> {
        if !(self.control_period.is_finite() && self.control_period > 0.0) {
            return Err(Error::InvalidConfig {
                name: "control_period",
                reason: format!("must be positive and finite, got {}", self.control_period),
            });
        }
        if !(self.torque_limit.is_finite() && self.torque_limit > 0.0) {
            return Err(Error::InvalidConfig {
                name: "torque_limit",
                reason: format!("must be positive and finite, got {}", self.torque_limit),
            });
        }
        Ok(())
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
enum Mode {
    /// Eq (13) for a balanced configuration, with a mass estimate and the recovery
    /// layer when the policy adapts.
    Balance(BalanceGains, Option<Box<(AdaptiveBalance, Recovery)>>),
    /// The current hop, its phase, its mass identification, and the hops still to
    /// come after it ([`AnalyticPolicy::set_hops`]).
    Hop(Arc<PlannedHop>, HopState, Option<Box<AdaptiveHop>>, VecDeque<Arc<PlannedHop>>),
    Sine {
        gains: BalanceGains,
        rho: Real,
        omega: Real,
        t: Real,
    },
}

/// The mass estimate and recovery layer of a robust balance with `gains`, if the
/// policy adapts.
fn robust_balance(
    m: &Model,
    config: &PolicyConfig,
    gains: BalanceGains,
) -> Result<Option<Box<(AdaptiveBalance, Recovery)>>> {
    config
        .identify
        .map(|c| Ok(Box::new((AdaptiveBalance::new(c.prior), Recovery::new(m, gains)?))))
        .transpose()
}

/// Hop lengths are planned on a 1 cm grid (so that a stream of random targets costs at
/// most one search per centimetre); the nearest plan's commanded foot path is shifted
/// by the remainder, which moves the touchdown point by under 5 mm, well inside the
/// landing band.
fn plan_near(planner: &HopPlanner, req: HopRequest) -> Result<Arc<PlannedHop>> {
    let grid = (req.length / HOP_GRID).round() * HOP_GRID;
    let base = planner.plan(HopRequest { length: grid, ..req })?;
    if (req.length - grid).abs() < 1e-12 {
        return Ok(base);
    }
    let mut p = (*base).clone();
    p.plan.path_length += req.length - grid;
    p.request.length = req.length;
    Ok(Arc::new(p))
}

/// The planner for friction bracket `b` ([`friction::BRACKETS`]) of a friction-robust
/// `planner` (one with [`robust_mu`](crate::controller::planner::PlannerConfig::robust_mu)):
/// its model with the bracket's friction, its settings with the bracket's robust set.
/// `None` for the highest bracket (the planner itself) or a planner that is not robust.
fn bracket_planner(planner: &HopPlanner, b: usize) -> Option<Arc<HopPlanner>> {
    let bracket = friction::BRACKETS.get(b)?;
    if planner.config().robust_mu.is_empty() {
        return None;
    }
    let m = planner.model();
    let model = Model::new(crate::params::Params { mu: bracket.plan_mu, ..m.params }).ok()?;
    let config = PlannerConfig { robust_mu: bracket.robust_mu.to_vec(), ..planner.config().clone() };
    Some(HopPlanner::shared(model, config))
}

/// A hop's plan and its queued ones re-planned for friction bracket `b`; a request
/// whose bracket plan does not land within [`HOP_TOLERANCE`] of it on the bracket's own
/// model keeps its plan.
fn replan_for_bracket(
    planner: &HopPlanner,
    b: usize,
    plan: &mut Arc<PlannedHop>,
    queue: &mut VecDeque<Arc<PlannedHop>>,
) {
    let Some(p) = bracket_planner(planner, b) else {
        return;
    };
    for hop in std::iter::once(plan).chain(queue.iter_mut()) {
        match plan_near(&p, hop.request) {
            Ok(new) if lands(&new) => *hop = new,
            _ => {}
        }
    }
}

/// Whether a plan's own simulation landed within [`HOP_TOLERANCE`] of its request.
fn lands(p: &PlannedHop) -> bool {
    p.predicted.success() && (p.predicted.hop_length() - p.request.length).abs() <= HOP_TOLERANCE
}

/// One controller per system of a batch.
pub struct AnalyticPolicy {
    model: Model,
    config: PolicyConfig,
    planner: Arc<HopPlanner>,
    modes: Vec<Mode>,
}

impl AnalyticPolicy {
    /// Every controller's task and phase, the model, the settings and the planner's
    /// settings, as bytes (the planner's cache is not: it only saves time).
    pub fn snapshot(&self) -> Result<Vec<u8>> {
        let planner = self.planner.config();
        crate::snapshot::encode(
            crate::snapshot::Kind::Controller,
            &(&self.model, &self.config, planner, &self.modes),
        )
    }

    /// Controllers from [`snapshot`](Self::snapshot) bytes; they continue
    /// bit-identically. The planner is the shared one for that model and settings.
    pub fn from_snapshot(bytes: &[u8]) -> Result<AnalyticPolicy> {
        let (model, config, planner, modes): (Model, PolicyConfig, PlannerConfig, Vec<Mode>) =
            crate::snapshot::decode(crate::snapshot::Kind::Controller, bytes)?;
        if Model::new(model.params)? != model {
            return Err(Error::InvalidConfig {
                name: "snapshot",
                reason: "the model does not match its parameters".into(),
            });
        }
        let mut p = AnalyticPolicy::new(modes.len().max(1), HopPlanner::shared(model, planner), config)?;
        for (i, m) in modes.iter().enumerate() {
            if let Mode::Balance(gains, Some(robust)) = m {
                // A reset rebuilds the layer from the gains: they must give one.
                Recovery::new(&model, *gains).and_then(|_| robust.1.validate()).map_err(|e| {
                    Error::InvalidConfig { name: "snapshot", reason: format!("controller {i}: {e}") }
                })?;
            }
            if let Mode::Hop(_, _, Some(a), _) = m {
                if !a.validate() {
                    return Err(Error::InvalidConfig {
                        name: "snapshot",
                        reason: format!("controller {i}: bad friction probe"),
                    });
                }
            }
            if let Mode::Hop(plan, _, _, queue) = m {
                // The current hop and every queued one: a reference without points
                // would fail when its launch is reached.
                for r in std::iter::once(plan).chain(queue).map(|p| &p.plan.launch) {
                    if r.points.is_empty() || !(r.dt.is_finite() && r.dt > 0.0) {
                        return Err(Error::InvalidConfig {
                            name: "snapshot",
                            reason: format!("controller {i}: bad launch reference"),
                        });
                    }
                }
            }
        }
        if modes.is_empty() {
            return Err(Error::InvalidConfig { name: "snapshot", reason: "holds no controller".into() });
        }
        p.modes = modes;
        Ok(p)
    }

    /// `n` controllers, each balancing upright, using `planner` (and its model) for hops.
    /// The planner must plan for the same control period and torque limit.
    pub fn new(n: usize, planner: Arc<HopPlanner>, config: PolicyConfig) -> Result<AnalyticPolicy> {
        config.validate()?;
        let run = &planner.config().run;
        if run.control_period != config.control_period || run.torque_limit != config.torque_limit {
            return Err(Error::InvalidConfig {
                name: "planner",
                reason: format!(
                    "plans for a control period of {} s and a torque limit of {} N m, the policy runs at {} s and {} N m",
                    run.control_period, run.torque_limit, config.control_period, config.torque_limit
                ),
            });
        }
        let model = *planner.model();
        let up = BalanceGains::for_knee_angle(&model, 0.0)?;
        let adaptive = robust_balance(&model, &config, up)?;
        let modes = crate::batch::try_filled(n, Mode::Balance(up, adaptive), "the controllers")?;
        Ok(AnalyticPolicy { model, config, planner, modes })
    }

    /// Number of systems.
    pub fn len(&self) -> usize {
        self.modes.len()
    }

    /// Whether there are no systems.
    pub fn is_empty(&self) -> bool {
        self.modes.is_empty()
    }

    /// Control period and torque limit.
    pub fn config(&self) -> &PolicyConfig {
        &self.config
    }

    /// The planner the hops are planned with (it also holds the controller's model).
    pub fn planner(&self) -> &Arc<HopPlanner> {
        &self.planner
    }

    /// Gives system `i` a new task and resets its phase. A hop is planned here (or
    /// taken from the planner's cache); the launch starts at the next [`act`](Self::act).
    pub fn set_task(&mut self, i: usize, task: Task) -> Result<()> {
        if i >= self.modes.len() {
            return Err(Error::Index { index: i, len: self.modes.len() });
        }
        self.modes[i] = match task {
            Task::Balance { q2 } => {
                let gains = BalanceGains::for_knee_angle(&self.model, q2)?;
                Mode::Balance(gains, robust_balance(&self.model, &self.config, gains)?)
            }
            Task::Hop(req) => {
                Mode::Hop(self.plan_near(req)?, HopState::default(), self.adaptive(), VecDeque::new())
            }
            Task::HopFrom { request, launch_state, correct } => {
                let eta = crate::controller::stance::StanceState::from(launch_state);
                let plan = self.planner.plan_from_launch_state(request, eta, correct)?;
                Mode::Hop(plan, HopState::default(), self.adaptive(), VecDeque::new())
            }
            Task::Sine { q2, rho, omega } => {
                if !(rho.is_finite() && omega.is_finite() && omega > 0.0) {
                    return Err(Error::InvalidConfig {
                        name: "sine reference",
                        reason: format!(
                            "rho must be finite and omega positive, got rho = {rho}, omega = {omega}"
                        ),
                    });
                }
                Mode::Sine { gains: BalanceGains::for_knee_angle(&self.model, q2)?, rho, omega, t: 0.0 }
            }
        };
        Ok(())
    }

    fn plan_near(&self, req: HopRequest) -> Result<Arc<PlannedHop>> {
        plan_near(&self.planner, req)
    }

    /// A fresh identification for a new hop, if the policy adapts.
    fn adaptive(&self) -> Option<Box<AdaptiveHop>> {
        self.config.identify.map(|c| Box::new(AdaptiveHop::new(c)))
    }

    /// Gives system `i` a sequence of hops, `lengths` back to back: the first from the
    /// balanced configuration with knee angle `start_q2`, every one landing in
    /// `landing_q2` (and the next starting there). Each next hop launches once the
    /// landing is balanced within [`SEQUENCE_REST_TOL`]; with mass identification
    /// ([`PolicyConfig::identify`]) only the first hop identifies. All hops are
    /// planned here; a length that cannot be planned is an error and changes nothing.
    pub fn set_hops(&mut self, i: usize, lengths: &[Real], start_q2: Real, landing_q2: Real) -> Result<()> {
        if i >= self.modes.len() {
            return Err(Error::Index { index: i, len: self.modes.len() });
        }
        let mut plans = lengths
            .iter()
            .enumerate()
            .map(|(k, &length)| {
                let start_q2 = if k == 0 { start_q2 } else { landing_q2 };
                self.plan_near(HopRequest { length, start_q2, landing_q2 })
            })
            .collect::<Result<VecDeque<_>>>()?;
        let Some(first) = plans.pop_front() else {
            return Err(Error::InvalidConfig { name: "hop lengths", reason: "the sequence is empty".into() });
        };
        self.modes[i] = Mode::Hop(first, HopState::default(), self.adaptive(), plans);
        Ok(())
    }

    /// Hops still to come after system `i`'s current one (0 unless it runs a sequence).
    pub fn hops_queued(&self, i: usize) -> usize {
        match &self.modes[i] {
            Mode::Hop(.., queue) => queue.len(),
            Mode::Balance(..) | Mode::Sine { .. } => 0,
        }
    }

    /// Resets system `i`'s phase, keeping its task.
    pub fn reset(&mut self, i: usize) {
        let fresh = self.adaptive();
        let m = &self.model;
        let config = &self.config;
        match &mut self.modes[i] {
            Mode::Hop(_, hs, adaptive, _) => {
                *hs = HopState::default();
                *adaptive = fresh;
            }
            Mode::Sine { t, .. } => *t = 0.0,
            Mode::Balance(gains, adaptive) => {
                // The gains were accepted when the task was set, so this cannot fail.
                *adaptive = robust_balance(m, config, *gains).ok().flatten();
            }
        }
    }

    /// Current phase of system `i` (`Balance` for a balance task).
    pub fn phase(&self, i: usize) -> Phase {
        match &self.modes[i] {
            Mode::Balance(..) | Mode::Sine { .. } => Phase::Balance,
            Mode::Hop(_, hs, ..) => hs.phase,
        }
    }

    /// The hop plan of system `i`, if its task is a hop.
    pub fn plan(&self, i: usize) -> Option<&Arc<PlannedHop>> {
        match &self.modes[i] {
            Mode::Hop(p, ..) => Some(p),
            Mode::Balance(..) | Mode::Sine { .. } => None,
        }
    }

    /// Torque for system `i` from its observation; advances its phase by one control period.
    pub fn act_one(&mut self, i: usize, obs: &[Real; OBS_DIM], contact: bool) -> Real {
        let m = &self.model;
        let mut s = State::zeros();
        s.fixed_rows_mut::<OBS_DIM>(0).copy_from_slice(obs);
        let (period, limit) = (self.config.control_period, self.config.torque_limit);
        let tau = match &mut self.modes[i] {
            Mode::Balance(g, None) => g.torque(m, &s),
            Mode::Balance(_, Some(robust)) => {
                let (a, recovery) = &mut **robust;
                return a.act_with(m, &s, period, limit, |model_limit| {
                    recovery.torque(m, &s, period, model_limit)
                });
            }
            Mode::Hop(plan, hs, adaptive, queue) => {
                // A sequence launches its next hop once the landing has rebalanced.
                let rested = hs.phase == Phase::Landing
                    && contact
                    && balance_error(&s, plan.plan.landing.q1d, plan.plan.landing.q2d) < SEQUENCE_REST_TOL;
                if let Some(next) = if rested { queue.pop_front() } else { None } {
                    *plan = next;
                    *hs = HopState::default();
                    *adaptive = adaptive.as_ref().map(|a| Box::new(a.identified()));
                }
                return match adaptive {
                    None => hs.act(m, &plan.plan, &s, contact, period, limit),
                    Some(a) => {
                        let tau = a.act(m, &plan.plan, hs, &s, contact, period, limit);
                        // The friction tests end before the launch: from the next period
                        // on, the hop (and the rest of a sequence) runs the bracket's plans.
                        if let Some(b) = a.take_friction_bracket() {
                            replan_for_bracket(&self.planner, b, plan, queue);
                        }
                        tau
                    }
                };
            }
            Mode::Sine { gains, rho, omega, t } => {
                // Reference at the middle of the hold interval.
                let r = sine_point(m, gains, *rho, *omega, *t + 0.5 * period);
                *t += period;
                tracking_torque(m, gains, &s, &r)
            }
        };
        crate::controller::limit_torque(tau, limit)
    }

    /// [`act_one`](Self::act_one) on a full state (its `u` is not read).
    pub fn act_state(&mut self, i: usize, s: &State, contact: bool) -> Real {
        let obs: [Real; OBS_DIM] = s.as_slice()[..OBS_DIM].try_into().expect("9-state");
        self.act_one(i, &obs, contact)
    }

    /// Torques for the whole batch; `obs` holds `OBS_DIM` values per system.
    pub fn act(&mut self, obs: &[Real], contact: &[bool], out: &mut [Real]) -> Result<()> {
        let n = self.modes.len();
        if obs.len() != n * OBS_DIM {
            return Err(Error::Shape { what: "observation", expected: n * OBS_DIM, got: obs.len() });
        }
        if contact.len() != n || out.len() != n {
            return Err(Error::Shape { what: "contact", expected: n, got: contact.len().min(out.len()) });
        }
        for i in 0..n {
            let o: &[Real; OBS_DIM] = obs[i * OBS_DIM..(i + 1) * OBS_DIM].try_into().expect("chunk");
            out[i] = self.act_one(i, o, contact[i]);
        }
        Ok(())
    }
}
