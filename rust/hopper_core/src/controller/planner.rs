//! Hop planner: given a hop length, choose the launch state and the flight
//! parameters by search on the model, and cache the result.
//!
//! A launch state is parameterised by the CoM velocity it gives at lift-off,
//! `(vx, vy)`, in a fixed launch configuration (the paper's `(q1, q2) = (2, −1.5)`
//! by default): the joint rates follow from the CoM Jacobian. The horizontal CoM
//! travel of the flight, and hence where the CoM is relative to the foot at
//! touchdown, is what decides whether a landing can be rebalanced (docs/model.md §5:
//! only a narrow band of touchdown X works), so this is the space to search.
//!
//! For each candidate the whole hop is simulated on the full contact model with
//! the controller running as a policy; `TH` is made self-consistent with the
//! simulated flight, and the commanded `LH` is offset to cancel the slip after
//! landing. Candidates are scored by success, then by hop error, landing slip and
//! rebalance time.

use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::f64::consts::FRAC_PI_2;
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use rayon::prelude::*;

use crate::controller::balance::{rest_state, BalanceGains};
use crate::controller::evaluate::{run_hop, run_hop_liftoff, run_launch, HopMetrics, RunConfig};
use crate::controller::hop::HopPlan;
use crate::controller::launch::{corrected_reference, launch_reference, LaunchSpec};
use crate::controller::stance::{self, StanceState};
use crate::controller::tracking::Reference;
use crate::dynamics::{com_offset_rate, Trig};
use crate::error::{Error, Result};
use crate::math::{Mat2, Real, Vec2};
use crate::measure::HOP_TOLERANCE;
use crate::params::Model;

/// Joint rates that give CoM velocity `v` (relative to a still foot) in configuration `(q1, q2)`.
pub fn joint_rates_for_com_velocity(m: &Model, q1: Real, q2: Real, v: Vec2) -> Option<Vec2> {
    let t = Trig::new(q1, q2);
    let j = Mat2::new(-(m.c4 * t.s1 + m.c5 * t.s12), -m.c5 * t.s12, m.c4 * t.k1 + m.c5 * t.k12, m.c5 * t.k12)
        / m.c;
    j.try_inverse().map(|ji| ji * v)
}

/// What is asked of a hop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HopRequest {
    /// Hop length: foot displacement from its start to where it settles \[m\].
    pub length: Real,
    /// Knee angle of the balanced configuration the hop starts from \[rad\].
    pub start_q2: Real,
    /// Knee angle of the balanced configuration to land in \[rad\].
    pub landing_q2: Real,
}

impl HopRequest {
    /// A hop from upright to upright.
    pub fn upright(length: Real) -> HopRequest {
        HopRequest { length, start_q2: 0.0, landing_q2: 0.0 }
    }
}

/// Settings of the search.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlannerConfig {
    /// How the controller runs (control rate, torque limit, physics step).
    pub run: RunConfig,
    /// Launch configurations `(q1, q2)` searched. Short hops need the CoM further
    /// back at lift-off than the paper's `(2, −1.5)` puts it.
    pub launch_qs: Vec<(Real, Real)>,
    /// Search box for the lift-off CoM velocity `(vx, vy)` [m/s]: here the range of `vx`.
    pub vx_range: (Real, Real),
    /// Range of the lift-off CoM `vy` searched [m/s].
    pub vy_range: (Real, Real),
    /// Grid points per axis of the coarse search.
    pub grid: usize,
    /// Iterations of the local refinement.
    pub refine: usize,
    /// Pole spreads tried, in order, for the backward run of the launch reference.
    pub spreads: [Real; 3],
    /// Friction coefficients the plan must also land under (the robust planner); empty:
    /// plan on the nominal model only (the paper's controller). A candidate is scored
    /// by its worst hop over the nominal model and these.
    #[serde(default)]
    pub robust_mu: Vec<Real>,
    /// Re-plan the flight's foot path from the measured lift-off
    /// ([`HopPlan::foot_path`]); false: the paper's fixed path.
    #[serde(default)]
    pub replan_flight: bool,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        PlannerConfig {
            run: RunConfig::default(),
            launch_qs: vec![(2.0, -1.5), (2.0, -1.2), (2.1, -1.5), (2.2, -1.5), (2.3, -1.8)],
            vx_range: (0.4, 2.0),
            vy_range: (1.0, 2.6),
            grid: 9,
            refine: 24,
            spreads: [2.0, 1.5, 1.0],
            robust_mu: Vec::new(),
            replan_flight: false,
        }
    }
}

impl PlannerConfig {
    /// The robust planner's settings: plans must also land at the ends of the
    /// friction range the controller is meant for ([`ROBUST_MU`]).
    pub fn robust(run: RunConfig) -> PlannerConfig {
        PlannerConfig { run, robust_mu: ROBUST_MU.to_vec(), replan_flight: true, ..PlannerConfig::default() }
    }
}

/// Friction coefficients the robust planner also scores its plans under. Measured on
/// the robustness study (`examples/robust_study.rs`, µ ∈ [0.2, 0.8]): with 0.2 in the
/// set no plan beyond 0.3 m lands at µ = 0.2 anyway, and the plans chosen land in 22
/// of its 40 cells; with {0.3, 0.8} (or {0.2, 0.3, 0.8}) in 24.
pub const ROBUST_MU: [Real; 2] = [0.3, 0.8];

/// A planned hop and what the planner's own simulation of it measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlannedHop {
    /// The request the hop was planned for.
    pub request: HopRequest,
    /// The plan the controller runs.
    pub plan: HopPlan,
    /// Launch state `η_d` the reference was built for.
    pub launch_state: StanceState,
    /// The launch configuration and lift-off CoM velocity the launch state was chosen for:
    /// here the configuration `(q1, q2)` \[rad\].
    pub launch_q: (Real, Real),
    /// CoM velocity `(vx, vy)` of the launch state, relative to the still foot [m/s].
    pub com_velocity: (Real, Real),
    /// The planner's simulation of the final plan (nominal model).
    pub predicted: HopMetrics,
    /// Its simulations under the robust friction coefficients
    /// ([`PlannerConfig::robust_mu`]), in that order (empty if the nominal hop failed).
    #[serde(default)]
    pub robust: Vec<HopMetrics>,
}

impl PlannedHop {
    /// The search's score: the mean of the nominal and robust hops' scores, so that a
    /// plan that lands under more of the models is preferred (a failure scores ≥ 100,
    /// a landing < 100); a plan that fails on the nominal model has no robust hops.
    fn score(&self, bounce_fails: bool) -> Real {
        let total: Real =
            self.robust.iter().map(|h| score(h, &self.request, true, bounce_fails)).sum::<Real>()
                + score(&self.predicted, &self.request, false, bounce_fails);
        total / (1 + self.robust.len()) as Real
    }
}

/// Shortest flight clock a plan may have [s]: the flight foot path (eq 20) runs on it,
/// so `TH` is fitted to it and kept at least this long.
const MIN_FLIGHT_PHASE: Real = 0.05;

/// Score of a simulated hop: below 100 it landed and rebalanced (lower is better);
/// a robust plan also needs each hop within [`HOP_TOLERANCE`] of the request. The
/// nominal hop's length is corrected by `LH` (each candidate is simulated after one
/// correction); one still off by more than the tolerance ranks after every landing
/// within it.
///
/// With `bounce_fails`, a hop whose foot came down before the controller's flight
/// phase began scores as a failure: a bounce in the launch, whose foot placement never
/// ran, so `LH` cannot correct its length (measured: such a plan won the 0.51 m hop at
/// 250 Hz and landed 8 cm short). See [`HopPlanner::plan`] for when that is relaxed.
fn score(h: &HopMetrics, request: &HopRequest, within: bool, bounce_fails: bool) -> Real {
    let err = (h.hop_length() - request.length).abs();
    let flew = !bounce_fails || h.flight_phase_time > 0.0;
    if h.success() && flew && (!within || err <= HOP_TOLERANCE) {
        let off = if err > HOP_TOLERANCE { 50.0 } else { 0.0 };
        off + err / 0.03 + h.slip_landing / 0.03 + 0.1 * h.rebalance_time.unwrap_or(10.0)
    } else {
        // Guide the search towards landings with the CoM behind the foot (docs/model.md §5).
        100.0 + (h.touchdown_x + 0.12).abs() * 10.0 + (h.hop_length() - request.length).abs()
    }
}

/// Plans hops for one model and caches them by request.
pub struct HopPlanner {
    model: Model,
    config: PlannerConfig,
    cache: Mutex<HashMap<[u64; 3], Arc<PlannedHop>>>,
    fixed_cache: Mutex<HashMap<[u64; 8], Arc<PlannedHop>>>,
}

/// The data behind a lock, also after a thread panicked holding it: the registry and
/// the caches are only ever pushed to or inserted into whole, so what they hold stays
/// valid, and a panic elsewhere must not turn every later plan into one.
fn locked<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

impl HopPlanner {
    /// A planner for `model` with the search settings `config` and an empty cache
    /// ([`HopPlanner::shared`] shares one per model and settings).
    pub fn new(model: Model, config: PlannerConfig) -> HopPlanner {
        HopPlanner {
            model,
            config,
            cache: Mutex::new(HashMap::new()),
            fixed_cache: Mutex::new(HashMap::new()),
        }
    }

    /// A planner shared process-wide by everything that plans for the same model and
    /// settings, so that its cache is too (environments, policies, figures).
    pub fn shared(model: Model, config: PlannerConfig) -> Arc<HopPlanner> {
        type Registry = Mutex<Vec<Arc<HopPlanner>>>;
        static SHARED: std::sync::OnceLock<Registry> = std::sync::OnceLock::new();
        let mut reg = locked(SHARED.get_or_init(|| Mutex::new(Vec::new())));
        if let Some(p) = reg.iter().find(|p| p.model == model && p.config == config) {
            return p.clone();
        }
        let p = Arc::new(HopPlanner::new(model, config));
        reg.push(p.clone());
        p
    }

    /// The model the planner plans and simulates on.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The search settings.
    pub fn config(&self) -> &PlannerConfig {
        &self.config
    }

    /// The plan for `request`, from the cache or by search.
    ///
    /// The search first ranks bounces as failures. A candidate is scored after one
    /// `TH`/`LH` correction, and at low control rates (measured: 0.7 m at 100 Hz) a
    /// candidate that bounces after one correction can fly after three; so if that
    /// search finds no plan whose nominal hop lands within [`HOP_TOLERANCE`], it is
    /// repeated with bounces allowed, and the plan whose nominal hop is the closer
    /// landing kept.
    pub fn plan(&self, request: HopRequest) -> Result<Arc<PlannedHop>> {
        let key = [request.length.to_bits(), request.start_q2.to_bits(), request.landing_q2.to_bits()];
        if let Some(p) = locked(&self.cache).get(&key) {
            return Ok(p.clone());
        }
        let hop_error = |p: &PlannedHop| (p.predicted.hop_length() - request.length).abs();
        let planned = match self.search(request, true) {
            Ok(p) if hop_error(&p) <= HOP_TOLERANCE => p,
            strict => match (strict, self.search(request, false)) {
                (Ok(a), Ok(b)) => {
                    if hop_error(&b) < hop_error(&a) {
                        b
                    } else {
                        a
                    }
                }
                (Ok(a), Err(_)) => a,
                (Err(_), b) => b?,
            },
        };
        let planned = Arc::new(planned);
        locked(&self.cache).insert(key, planned.clone());
        Ok(planned)
    }

    /// Builds the plan for the lift-off CoM velocity `v`, with `TH` and the commanded
    /// `LH` made consistent with the simulation. `None` if no launch reference exists.
    pub fn evaluate(
        &self,
        request: &HopRequest,
        launch_q: (Real, Real),
        v: (Real, Real),
        corrections: usize,
    ) -> Option<PlannedHop> {
        let m = &self.model;
        let start = BalanceGains::for_knee_angle(m, request.start_q2).ok()?;
        let (q1, q2) = launch_q;
        let w = joint_rates_for_com_velocity(m, q1, q2, Vec2::new(v.0, v.1))?;
        let eta_d = StanceState::new(q1, q2, w[0], w[1]);
        // The gentlest reference that exists (see `launch`): slow launch states fold the
        // knee too far under strongly spread poles.
        let reference = self.config.spreads.iter().find_map(|&spread| {
            let spec = LaunchSpec { eta_d, spread, ..LaunchSpec::paper() };
            launch_reference(m, &start, &spec).ok()
        })?;
        self.finish(request, eta_d, Arc::new(reference), corrections)
    }

    /// Completes a plan around a launch reference: flight and landing settings, with
    /// `TH` and the commanded `LH` made consistent with `corrections` simulations.
    fn finish(
        &self,
        request: &HopRequest,
        eta_d: StanceState,
        reference: Arc<Reference>,
        corrections: usize,
    ) -> Option<PlannedHop> {
        let m = &self.model;
        let cfg = &self.config;
        let start = BalanceGains::for_knee_angle(m, request.start_q2).ok()?;
        let landing = BalanceGains::for_knee_angle(m, request.landing_q2).ok()?;
        let v = com_offset_rate(m, &stance::full_state(&eta_d, 0.0, 0.0));
        let up = BalanceGains::new(m, FRAC_PI_2, 0.0).ok()?;
        let mut plan = HopPlan {
            start,
            launch: reference,
            flight_gains: up,
            path_length: request.length,
            flight_duration: 0.8 * 2.0 * v[1].max(0.5) / m.params.g,
            landing,
            liftoff: None,
        };
        let s0 = rest_state(m, request.start_q2);
        let (mut h, mut liftoff) = run_hop_liftoff(m, m, &plan, &s0, &cfg.run);
        for _ in 0..corrections {
            if h.touchdown.is_none() {
                break;
            }
            plan.flight_duration = h.flight_phase_time.max(MIN_FLIGHT_PHASE);
            if h.success() {
                plan.path_length += request.length - h.hop_length();
            }
            (h, liftoff) = run_hop_liftoff(m, m, &plan, &s0, &cfg.run);
        }
        if cfg.replan_flight && h.success() {
            // The re-planned path needs the planned lift-off: that of the run just
            // simulated, whose path the re-planned one reproduces up to rounding.
            plan.liftoff = liftoff;
            h = run_hop(m, m, &plan, &s0, &cfg.run);
        }
        let robust = if h.success() {
            cfg.robust_mu
                .iter()
                .map(|&mu| {
                    let truth = Model::new(crate::params::Params { mu, ..m.params }).ok()?;
                    Some(run_hop(m, &truth, &plan, &s0, &cfg.run))
                })
                .collect::<Option<Vec<_>>>()?
        } else {
            Vec::new()
        };
        Some(PlannedHop {
            request: *request,
            plan,
            launch_state: eta_d,
            launch_q: (eta_d[0], eta_d[1]),
            com_velocity: (v[0], v[1]),
            predicted: h,
            robust,
        })
    }

    /// A hop from a given launch state (the paper's η_d, say) instead of a searched
    /// one. With `correct`, the reference target is shot so that the launch ends at
    /// `eta_d` on the full model ([`corrected_reference`]). The plan is returned
    /// whether or not its hop lands (see `predicted`); cached like [`plan`](Self::plan).
    pub fn plan_from_launch_state(
        &self,
        request: HopRequest,
        eta_d: StanceState,
        correct: bool,
    ) -> Result<Arc<PlannedHop>> {
        let key = [
            request.length.to_bits(),
            request.start_q2.to_bits(),
            request.landing_q2.to_bits(),
            eta_d[0].to_bits(),
            eta_d[1].to_bits(),
            eta_d[2].to_bits(),
            eta_d[3].to_bits(),
            correct as u64,
        ];
        if let Some(p) = locked(&self.fixed_cache).get(&key) {
            return Ok(p.clone());
        }
        let m = &self.model;
        let start = BalanceGains::for_knee_angle(m, request.start_q2)?;
        let spec = LaunchSpec { eta_d, ..LaunchSpec::paper() };
        let reference = if correct {
            let s0 = rest_state(m, request.start_q2);
            let launch_end = |r: &Reference| {
                run_launch(m, m, &HopPlan::launch_only(start, r.clone()), &s0, &self.config.run).end
            };
            corrected_reference(m, &start, &spec, 8, launch_end)?.0
        } else {
            launch_reference(m, &start, &spec)?
        };
        let planned = Arc::new(self.finish(&request, eta_d, Arc::new(reference), 3).ok_or_else(|| {
            Error::InvalidConfig {
                name: "hop request",
                reason: format!("{request:?} has no balanced configuration"),
            }
        })?);
        locked(&self.fixed_cache).insert(key, planned.clone());
        Ok(planned)
    }

    fn search(&self, request: HopRequest, bounce_fails: bool) -> Result<PlannedHop> {
        let cfg = &self.config;
        let n = cfg.grid.max(2);
        let lerp = |(a, b): (Real, Real), i: usize| a + (b - a) * i as Real / (n - 1) as Real;
        let candidates: Vec<((Real, Real), (Real, Real))> = cfg
            .launch_qs
            .iter()
            .flat_map(|&q| {
                (0..n * n).map(move |k| (q, (lerp(cfg.vx_range, k / n), lerp(cfg.vy_range, k % n))))
            })
            .collect();
        // Coarse search in parallel; the minimum is taken in candidate order, so the
        // result does not depend on the thread count.
        let scored: Vec<Option<(Real, PlannedHop)>> = candidates
            .par_iter()
            .map(|&(q, v)| self.evaluate(&request, q, v, 1).map(|p| (p.score(bounce_fails), p)))
            .collect();
        let mut best: Option<(Real, PlannedHop)> = None;
        for c in scored.into_iter().flatten() {
            if best.as_ref().is_none_or(|(b, _)| c.0 < *b) {
                best = Some(c);
            }
        }
        let Some((mut best_score, mut best_plan)) = best else {
            return Err(Error::InvalidConfig {
                name: "hop length",
                reason: format!("no launch state in the search box reaches {} m", request.length),
            });
        };
        // Local refinement of the CoM velocity: compass search around the best point.
        let q = best_plan.launch_q;
        let mut step = (
            (cfg.vx_range.1 - cfg.vx_range.0) / (n - 1) as Real / 2.0,
            (cfg.vy_range.1 - cfg.vy_range.0) / (n - 1) as Real / 2.0,
        );
        for _ in 0..cfg.refine {
            let v = best_plan.com_velocity;
            let moves = [(step.0, 0.0), (-step.0, 0.0), (0.0, step.1), (0.0, -step.1)];
            let tried: Vec<Option<(Real, PlannedHop)>> = moves
                .par_iter()
                .map(|d| {
                    self.evaluate(&request, q, (v.0 + d.0, v.1 + d.1), 1).map(|p| (p.score(bounce_fails), p))
                })
                .collect();
            let mut improved = false;
            for (sc, p) in tried.into_iter().flatten() {
                if sc < best_score {
                    best_score = sc;
                    best_plan = p;
                    improved = true;
                }
            }
            if !improved {
                step = (step.0 * 0.5, step.1 * 0.5);
            }
        }
        // Final: make TH and the commanded LH consistent with the simulation; keep the
        // searched plan if the extra corrections do not help.
        let finished = self
            .evaluate(&request, q, best_plan.com_velocity, 3)
            .filter(|p| p.score(bounce_fails) <= best_score)
            .unwrap_or(best_plan);
        if !finished.predicted.success() {
            return Err(Error::InvalidConfig {
                name: "hop length",
                reason: format!(
                    "no launch state found that lands a {} m hop and rebalances (best touchdown X = {:.3} m)",
                    request.length, finished.predicted.touchdown_x
                ),
            });
        }
        Ok(finished)
    }
}
