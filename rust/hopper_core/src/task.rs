//! Reinforcement-learning tasks on the hopper: balance recovery and hop-and-rebalance.
//! Episodes, observations, rewards, termination and metrics live here, in Rust, so
//! that a whole batch of environments steps in one call.
//!
//! Each environment owns its random stream (ChaCha8, seeded from the episode seed),
//! so a batch equals single environments stepped one by one, for any thread count.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;

use crate::controller::balance::balanced_q1;
use crate::controller::evaluate::fallen;
use crate::dynamics::{angular_momentum, com_offset};
use crate::error::{Error, Result};
use crate::math::Real;
use crate::params::{Model, Params};
use crate::state::{self, State};
use crate::system::{SimConfig, System};

/// Shortest airborne interval that counts as a flight [s].
pub const MIN_FLIGHT: Real = 0.05;

/// Which task.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TaskKind {
    Balance,
    Hop,
}

/// Observation size.
pub const OBS_DIM: usize = 12;
/// Reward terms, in [`REWARD_TERMS`] order.
pub const N_TERMS: usize = 4;
pub const REWARD_TERMS: [&str; N_TERMS] =
    ["reward_alive", "reward_error", "reward_torque", "reward_terminal"];
/// Episode metrics, in [`METRICS`] order (NaN where not applicable).
pub const N_METRICS: usize = 16;
pub const METRICS: [&str; N_METRICS] = [
    "recovered",
    "time_to_recovery",
    "max_slip_distance",
    "peak_torque",
    "energy_used",
    "hop_length",
    "hop_error",
    "flight_time",
    "slip_liftoff",
    "slip_landing",
    "time_to_rebalance",
    "fell",
    "diverged",
    "success",
    "episode_return",
    "episode_length",
];

/// Everything that defines a task; see the Python env docstrings for the meaning
/// and defaults of each field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskConfig {
    pub kind: TaskKind,
    pub params: Params,
    pub dt: Real,
    pub control_period: Real,
    pub torque_limit: Real,
    pub max_steps: usize,
    /// Friction coefficient drawn per episode from this range.
    pub mu_range: (Real, Real),
    /// Masses m1, m2 (and I2 with m2) scaled per episode by a factor from 1 ± this.
    pub mass_scale: Real,
    /// Fixed factor on the true masses (m1, m2, I2): the robot is heavier or lighter
    /// than the nominal model that observations and controllers use.
    pub mass_factor: Real,
    /// Gaussian sensor noise std on positions/angles [m, rad] and on rates [m/s, rad/s].
    pub noise_pos: Real,
    pub noise_vel: Real,
    /// Balance: knee angle of the target balanced configuration drawn from this range.
    pub q2_range: (Real, Real),
    /// Balance: start offsets from the target, uniform in ±these [rad, rad/s].
    pub angle_perturbation: Real,
    pub velocity_perturbation: Real,
    /// Balance: pushes per second (Poisson) and impulse magnitude range [N s].
    pub push_rate: Real,
    pub push_impulse: (Real, Real),
    /// Hop: target length drawn from this range [m].
    pub hop_range: (Real, Real),
    /// State-error norm ‖(q1 − q1d, q2 − q2d, q̇1, q̇2)‖ that counts as balanced.
    pub balanced_tol: Real,
    /// Reward weights. Hop has no survival bonus: success ends its episodes, and a
    /// bonus per step would make standing still worth more than landing (a first
    /// residual agent learned exactly that).
    pub w_alive: Real,
    /// Balance: the error term is a bonus w_error exp(−‖err‖ / error_scale), not a
    /// quadratic penalty: recovering from a perturbation takes joint rates of several
    /// rad/s (‖err‖ ≈ 3), and −‖err‖² made the analytic controller's own recoveries
    /// score below a slow fall (PPO learned to fall slowly). The exponential of the
    /// norm (not of its square) keeps a slope both far away (a wrong posture, ‖err‖ ≈
    /// 0.4) and inside the 0.01 recovery tolerance; a Gaussian of width 0.1 was flat
    /// at 0.4, and PPO balanced in one posture whatever the target.
    pub w_error: Real,
    pub error_scale: Real,
    pub w_torque: Real,
    pub fall_penalty: Real,
    pub success_bonus: Real,
}

impl TaskConfig {
    pub fn balance() -> TaskConfig {
        TaskConfig {
            kind: TaskKind::Balance,
            params: Params::default(),
            dt: SimConfig::DEFAULT_DT,
            control_period: 4e-3,
            torque_limit: 200.0,
            max_steps: 1250,
            mu_range: (0.4, 0.4),
            mass_scale: 0.0,
            mass_factor: 1.0,
            noise_pos: 0.0,
            noise_vel: 0.0,
            q2_range: (-1.2, 0.6),
            angle_perturbation: 0.05,
            velocity_perturbation: 0.15,
            push_rate: 0.0,
            push_impulse: (2.0, 6.0),
            hop_range: (0.3, 0.7),
            balanced_tol: 1e-2,
            w_alive: 1.0,
            w_error: 1.0,
            error_scale: 0.2,
            w_torque: 1e-2,
            fall_penalty: 100.0,
            success_bonus: 100.0,
        }
    }

    pub fn hop() -> TaskConfig {
        // Standing still for a whole episode costs about 15 (w_error |x − LH| per step),
        // less than a fall (100); a landing earns up to 100.
        TaskConfig {
            kind: TaskKind::Hop,
            max_steps: 3000,
            w_alive: 0.0,
            w_error: 0.01,
            ..TaskConfig::balance()
        }
    }

    /// Physics steps per control period.
    pub fn substeps(&self) -> usize {
        (self.control_period / self.dt).round() as usize
    }

    pub fn validate(&self) -> Result<()> {
        let bad = |name: &'static str, reason: String| Err(Error::InvalidConfig { name, reason });
        self.params.validate()?;
        SimConfig { dt: self.dt, ..SimConfig::default() }.validate()?;
        let sub = self.control_period / self.dt;
        if !(self.control_period.is_finite()
            && self.control_period > 0.0
            && (sub - sub.round()).abs() < 1e-9
            && sub >= 1.0)
        {
            return bad(
                "control_rate",
                format!(
                    "the control period {} s must be a positive multiple of the physics step {} s",
                    self.control_period, self.dt
                ),
            );
        }
        if !(self.torque_limit.is_finite() && self.torque_limit > 0.0) {
            return bad("torque_limit", format!("must be positive, got {}", self.torque_limit));
        }
        if self.max_steps == 0 {
            return bad("max_episode_steps", "must be at least 1".into());
        }
        let range = |name: &'static str, (a, b): (Real, Real), lo: Real, hi: Real| {
            if !(a.is_finite() && b.is_finite() && a <= b && a >= lo && b <= hi) {
                return bad(
                    name,
                    format!("must be a range (low <= high) within [{lo}, {hi}], got ({a}, {b})"),
                );
            }
            Ok(())
        };
        range("mu", self.mu_range, 0.0, 10.0)?;
        range("q2_range", self.q2_range, -2.5, 2.5)?;
        range("push_impulse", self.push_impulse, 0.0, 1e3)?;
        range("hop_range", self.hop_range, 0.0, 2.0)?;
        for (name, v) in [
            ("mass_scale", self.mass_scale),
            ("noise_pos", self.noise_pos),
            ("noise_vel", self.noise_vel),
            ("angle_perturbation", self.angle_perturbation),
            ("velocity_perturbation", self.velocity_perturbation),
            ("push_rate", self.push_rate),
            ("w_alive", self.w_alive),
            ("w_error", self.w_error),
            ("w_torque", self.w_torque),
            ("fall_penalty", self.fall_penalty),
            ("success_bonus", self.success_bonus),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(name, format!("must be finite and non-negative, got {v}"));
            }
        }
        if !(self.mass_factor.is_finite() && self.mass_factor > 0.0) {
            return bad("mass_factor", format!("must be positive, got {}", self.mass_factor));
        }
        if self.mass_scale >= 1.0 {
            return bad("mass_scale", format!("must be below 1, got {}", self.mass_scale));
        }
        if !(self.balanced_tol.is_finite() && self.balanced_tol > 0.0) {
            return bad("balanced_tol", format!("must be positive, got {}", self.balanced_tol));
        }
        if !(self.error_scale.is_finite() && self.error_scale > 0.0) {
            return bad("error_scale", format!("must be positive, got {}", self.error_scale));
        }
        Ok(())
    }
}

/// How a finished environment is reset inside `step` (Gymnasium's autoreset modes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Autoreset {
    /// The step after the last one resets (Gymnasium's default): its action is
    /// ignored, it returns the first observation with zero reward.
    NextStep,
    /// The last step resets at once and returns the first observation of the next
    /// episode; the final observation and metrics go to the `final_*` buffers.
    SameStep,
}

/// Per-episode accumulators.
#[derive(Debug, Clone, Copy, Default)]
struct Episode {
    steps: usize,
    ret: Real,
    x_start: Real,
    target: Real,
    q_target: (Real, Real),
    recovered_at: Option<Real>,
    max_slip: Real,
    peak_torque: Real,
    energy: Real,
    /// Start of the current airborne interval, and the flight once it has lasted
    /// [`MIN_FLIGHT`] (brief unloadings in the launch are not flights).
    airborne_since: Option<Real>,
    liftoff: Option<Real>,
    touchdown: Option<Real>,
    slip_liftoff: Real,
    slip_landing: Real,
    rebalanced_at: Option<Real>,
    fell: bool,
    diverged: bool,
    next_push: Real,
}

/// One environment.
#[derive(Debug, Clone)]
struct Env {
    /// The nominal model: what observations' X and L are computed with.
    nominal: Model,
    sys: System,
    rng: ChaCha8Rng,
    ep: Episode,
    done: bool,
}

/// Buffers a step writes, all of length N (times the row width).
pub struct StepBuffers<'a> {
    pub obs: &'a mut [f32],
    pub reward: &'a mut [f64],
    pub terminated: &'a mut [bool],
    pub truncated: &'a mut [bool],
    pub terms: &'a mut [f64],
    /// Set for environments whose episode ended in this step (whatever the autoreset mode).
    pub ended: &'a mut [bool],
    pub metrics: &'a mut [f64],
    /// SameStep only: the final observation of environments that ended.
    pub final_obs: &'a mut [f32],
    pub diverged: &'a mut [bool],
}

/// N environments of one task.
pub struct EnvBatch {
    cfg: TaskConfig,
    envs: Vec<Env>,
    pool: Option<rayon::ThreadPool>,
}

fn seed_rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

impl EnvBatch {
    pub fn new(n: usize, cfg: TaskConfig, threads: usize) -> Result<EnvBatch> {
        cfg.validate()?;
        if n == 0 {
            return Err(Error::InvalidConfig { name: "num_envs", reason: "must be at least 1".into() });
        }
        let model = Model::new(cfg.params)?;
        let pool = crate::batch::thread_pool(threads)?;
        let envs = (0..n)
            .map(|i| Env {
                nominal: model,
                sys: System::new(model),
                rng: seed_rng(i as u64),
                ep: Episode::default(),
                done: true,
            })
            .collect();
        Ok(EnvBatch { cfg, envs, pool })
    }

    pub fn len(&self) -> usize {
        self.envs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    pub fn config(&self) -> &TaskConfig {
        &self.cfg
    }

    /// The true state of env `i` (for rendering and tests).
    pub fn state(&self, i: usize) -> &State {
        self.envs[i].sys.state()
    }

    /// Contact force `(Fx, Fy)` on env `i`'s foot.
    pub fn contact_force(&self, i: usize) -> (Real, Real) {
        let c = self.envs[i].sys.contact();
        (c.fx, c.fy)
    }

    /// The model env `i` runs this episode (after randomisation).
    pub fn model(&self, i: usize) -> &Model {
        &self.envs[i].sys.model
    }

    /// The target of env `i`: hop length (Hop) or target knee angle (Balance).
    pub fn target(&self, i: usize) -> Real {
        self.envs[i].ep.target
    }

    /// Foot x at the start of env `i`'s episode.
    pub fn x_start(&self, i: usize) -> Real {
        self.envs[i].ep.x_start
    }

    /// Starts a new episode in env `i`. `seed` re-seeds its random stream; `target`
    /// fixes the hop length (Hop) or the target knee angle (Balance); `start`
    /// replaces the drawn start state (the foot's x is the episode's origin).
    pub fn reset(
        &mut self,
        i: usize,
        seed: Option<u64>,
        target: Option<Real>,
        start: Option<&State>,
        obs: &mut [f32],
    ) -> Result<()> {
        if i >= self.envs.len() {
            return Err(Error::Index { index: i, len: self.envs.len() });
        }
        if let Some(t) = target {
            let ok = match self.cfg.kind {
                TaskKind::Hop => t.is_finite() && t > 0.0 && t <= 2.0,
                TaskKind::Balance => {
                    t.is_finite()
                        && t.abs() <= 2.5
                        && crate::controller::balance::BalanceGains::for_knee_angle(&self.envs[i].nominal, t)
                            .is_ok()
                }
            };
            if !ok {
                return Err(Error::InvalidConfig {
                    name: "target",
                    reason: format!("{t} is not a valid target for this task"),
                });
            }
        }
        if let Some(s0) = start {
            if let Some(c) = s0.iter().position(|v| !v.is_finite()) {
                return Err(Error::NonFinite { what: "start state", index: i, component: Some(c) });
            }
        }
        let env = &mut self.envs[i];
        if let Some(s) = seed {
            env.rng = seed_rng(s);
        }
        reset_env(&self.cfg, env, target);
        if let Some(s0) = start {
            env.sys.set_state(s0, i)?;
            env.ep.x_start = s0[state::X];
        }
        write_obs(&self.cfg, env, &mut obs[..OBS_DIM]);
        Ok(())
    }

    /// One control period for every environment. Actions are in [-1, 1] (clipped),
    /// scaled to the torque limit. Non-finite actions are rejected before anything moves.
    pub fn step(&mut self, actions: &[Real], mode: Autoreset, out: &mut StepBuffers<'_>) -> Result<()> {
        let n = self.envs.len();
        if actions.len() != n {
            return Err(Error::Shape { what: "actions", expected: n, got: actions.len() });
        }
        if let Some(i) = actions.iter().position(|a| !a.is_finite()) {
            return Err(Error::NonFinite { what: "action", index: i, component: None });
        }
        let cfg = self.cfg;
        let work = n * cfg.substeps();
        let chunks = out
            .obs
            .chunks_mut(OBS_DIM)
            .zip(out.reward.iter_mut())
            .zip(out.terminated.iter_mut())
            .zip(out.truncated.iter_mut())
            .zip(out.terms.chunks_mut(N_TERMS))
            .zip(out.ended.iter_mut())
            .zip(out.metrics.chunks_mut(N_METRICS))
            .zip(out.final_obs.chunks_mut(OBS_DIM))
            .zip(out.diverged.iter_mut());
        let jobs: Vec<_> = self.envs.iter_mut().zip(actions.iter()).zip(chunks).collect();
        let run = |((env, &a), ((((((((obs, rew), term), trunc), terms), ended), metrics), fobs), div)): (
            (&mut Env, &Real),
            _,
        )| {
            step_env(&cfg, env, a, mode, obs, rew, term, trunc, terms, ended, metrics, fobs, div);
        };
        match &self.pool {
            Some(pool) if work >= 4096 => {
                pool.install(|| jobs.into_par_iter().with_min_len(16).for_each(run))
            }
            _ => jobs.into_iter().for_each(run),
        }
        Ok(())
    }
}

fn uniform(rng: &mut ChaCha8Rng, (a, b): (Real, Real)) -> Real {
    if b > a {
        rng.random_range(a..b)
    } else {
        a
    }
}

fn reset_env(cfg: &TaskConfig, env: &mut Env, target: Option<Real>) {
    let rng = &mut env.rng;
    // Per-episode physical parameters.
    let mut p = cfg.params;
    p.m1 *= cfg.mass_factor;
    p.m2 *= cfg.mass_factor;
    p.i2 *= cfg.mass_factor;
    if cfg.mass_scale > 0.0 {
        let s1 = uniform(rng, (1.0 - cfg.mass_scale, 1.0 + cfg.mass_scale));
        let s2 = uniform(rng, (1.0 - cfg.mass_scale, 1.0 + cfg.mass_scale));
        p.m1 *= s1;
        p.m2 *= s2;
        p.i2 *= s2;
    }
    p.mu = uniform(rng, cfg.mu_range);
    let model = Model::new(p).expect("randomised parameters stay valid");
    let nominal = env.nominal;
    let mut ep = Episode::default();
    let z = (model.c * p.g / p.kn).powf(2.0 / 3.0);
    let s = match cfg.kind {
        TaskKind::Balance => {
            let q2d = target.unwrap_or_else(|| uniform(rng, cfg.q2_range));
            let q1d = balanced_q1(&nominal, q2d);
            let da = cfg.angle_perturbation;
            let dv = cfg.velocity_perturbation;
            let mut s = state::at_rest(0.0, -z, q1d + uniform(rng, (-da, da)), q2d + uniform(rng, (-da, da)));
            s[state::W1] = uniform(rng, (-dv, dv));
            s[state::W2] = uniform(rng, (-dv, dv));
            ep.target = q2d;
            ep.q_target = (q1d, q2d);
            s
        }
        TaskKind::Hop => {
            ep.target = target.unwrap_or_else(|| uniform(rng, cfg.hop_range));
            ep.q_target = (balanced_q1(&nominal, 0.0), 0.0);
            state::at_rest(0.0, -z, ep.q_target.0, 0.0)
        }
    };
    ep.next_push = next_push_time(cfg, rng, 0.0);
    env.sys = System::new(model);
    env.sys.set_state(&s, 0).expect("finite start");
    ep.x_start = s[state::X];
    env.ep = ep;
    env.done = false;
}

fn next_push_time(cfg: &TaskConfig, rng: &mut ChaCha8Rng, now: Real) -> Real {
    if cfg.push_rate > 0.0 {
        let u: Real = rng.random_range(Real::EPSILON..1.0);
        now - u.ln() / cfg.push_rate
    } else {
        Real::INFINITY
    }
}

fn write_obs(cfg: &TaskConfig, env: &mut Env, obs: &mut [f32]) {
    let s = *env.sys.state();
    let mut o = s;
    o[state::X] -= env.ep.x_start;
    if cfg.noise_pos > 0.0 || cfg.noise_vel > 0.0 {
        let np = Normal::new(0.0, cfg.noise_pos.max(1e-300)).expect("std");
        let nv = Normal::new(0.0, cfg.noise_vel.max(1e-300)).expect("std");
        for k in 0..4 {
            if cfg.noise_pos > 0.0 {
                o[k] += np.sample(&mut env.rng);
            }
            if cfg.noise_vel > 0.0 {
                o[4 + k] += nv.sample(&mut env.rng);
            }
        }
    }
    // X and L from the (noisy) measurements, as a controller would compute them.
    let x = com_offset(&env.nominal, &o)[0];
    let l = angular_momentum(&env.nominal, &o);
    for k in 0..8 {
        obs[k] = o[k] as f32;
    }
    obs[8] = if env.sys.contact().in_contact { 1.0 } else { 0.0 };
    obs[9] = x as f32;
    obs[10] = l as f32;
    obs[11] = env.ep.target as f32;
}

fn balance_error(s: &State, q: (Real, Real)) -> Real {
    ((s[state::Q1] - q.0).powi(2)
        + (s[state::Q2] - q.1).powi(2)
        + s[state::W1].powi(2)
        + s[state::W2].powi(2))
    .sqrt()
}

/// Unrecoverable for balancing: fallen, or the CoM collapsed below 0.25 m, or more
/// than 0.4 m from the foot horizontally.
fn balance_lost(m: &Model, s: &State) -> bool {
    let r = com_offset(m, s);
    fallen(m, s) || r[1] < 0.25 || r[0].abs() > 0.4
}

#[allow(clippy::too_many_arguments)]
fn step_env(
    cfg: &TaskConfig,
    env: &mut Env,
    action: Real,
    mode: Autoreset,
    obs: &mut [f32],
    reward: &mut f64,
    terminated: &mut bool,
    truncated: &mut bool,
    terms: &mut [f64],
    ended: &mut bool,
    metrics: &mut [f64],
    final_obs: &mut [f32],
    diverged: &mut bool,
) {
    *ended = false;
    terms.fill(0.0);
    if env.done && mode == Autoreset::NextStep {
        reset_env(cfg, env, None);
        write_obs(cfg, env, obs);
        *reward = 0.0;
        *terminated = false;
        *truncated = false;
        *diverged = false;
        return;
    }
    let a = action.clamp(-1.0, 1.0);
    let tau = a * cfg.torque_limit;
    let sub = cfg.substeps();
    let h = cfg.control_period;
    let t0 = env.ep.steps as Real * h;
    let sim = SimConfig { dt: cfg.dt, ..SimConfig::default() };
    let q2_before = env.sys.state()[state::Q2];
    // A push lands at the first control step at or after its time.
    if t0 >= env.ep.next_push {
        let mag = uniform(&mut env.rng, cfg.push_impulse);
        let sign = if env.rng.random_bool(0.5) { 1.0 } else { -1.0 };
        env.sys.apply_push(sign * mag);
        env.ep.next_push = next_push_time(cfg, &mut env.rng, t0);
    }
    for j in 0..sub {
        let now = t0 + (j + 1) as Real * cfg.dt;
        let x0 = env.sys.state()[state::X];
        let was_contact = env.sys.contact().in_contact;
        env.sys.advance(&sim, tau, 1);
        if env.sys.diverged().is_some() {
            break;
        }
        let c = *env.sys.contact();
        let x = env.sys.state()[state::X];
        let ep = &mut env.ep;
        if c.slipping {
            if ep.touchdown.is_some() {
                ep.slip_landing += (x - x0).abs();
            } else if ep.liftoff.is_none() {
                ep.slip_liftoff += (x - x0).abs();
            }
        }
        if cfg.kind == TaskKind::Hop && ep.touchdown.is_none() {
            if was_contact && !c.in_contact {
                ep.airborne_since = Some(now);
            }
            if !was_contact && c.in_contact {
                if let Some(a) = ep.airborne_since.take() {
                    if now - a >= MIN_FLIGHT {
                        ep.liftoff = Some(a);
                        ep.touchdown = Some(now);
                    }
                }
            }
        }
    }
    let ep = &mut env.ep;
    ep.steps += 1;
    let t = ep.steps as Real * h;
    let s = *env.sys.state();
    let m = env.sys.model;
    ep.peak_torque = ep.peak_torque.max(tau.abs());
    ep.energy += (tau * (s[state::Q2] - q2_before)).abs();
    let err = balance_error(&s, ep.q_target);
    let in_contact = env.sys.contact().in_contact;
    *diverged = env.sys.diverged().is_some();
    ep.diverged = *diverged;
    let mut term = *diverged;
    let mut terminal_reward = 0.0;
    match cfg.kind {
        TaskKind::Balance => {
            ep.max_slip = ep.max_slip.max((s[state::X] - ep.x_start).abs());
            if ep.recovered_at.is_none() && in_contact && err < cfg.balanced_tol {
                ep.recovered_at = Some(t);
                terminal_reward += cfg.success_bonus;
            }
            if !term && balance_lost(&m, &s) {
                ep.fell = true;
                term = true;
            }
        }
        TaskKind::Hop => {
            if !term && fallen(&m, &s) {
                ep.fell = true;
                term = true;
            }
            if !term
                && ep.touchdown.is_some()
                && ep.rebalanced_at.is_none()
                && in_contact
                && err < cfg.balanced_tol
            {
                ep.rebalanced_at = Some(t);
                term = true;
                let hop_error = (s[state::X] - ep.x_start - ep.target).abs();
                terminal_reward += cfg.success_bonus * (1.0 - (hop_error / 0.1).min(1.0));
            }
        }
    }
    if ep.fell || ep.diverged {
        terminal_reward -= cfg.fall_penalty;
    }
    let alive = if term && (ep.fell || ep.diverged) { 0.0 } else { cfg.w_alive };
    let error_term = match cfg.kind {
        TaskKind::Balance => cfg.w_error * (-err / cfg.error_scale).exp(),
        // Hop: distance still to go, from the foot to its target.
        TaskKind::Hop => -cfg.w_error * (s[state::X] - ep.x_start - ep.target).abs(),
    };
    let torque_term = -cfg.w_torque * a * a;
    let r = alive + error_term + torque_term + terminal_reward;
    terms.copy_from_slice(&[alive, error_term, torque_term, terminal_reward]);
    *reward = r;
    ep.ret += r;
    let trunc = !term && ep.steps >= cfg.max_steps;
    *terminated = term;
    *truncated = trunc;
    if term || trunc {
        *ended = true;
        write_metrics(cfg, env, metrics);
        env.done = true;
        match mode {
            Autoreset::NextStep => write_obs(cfg, env, obs),
            Autoreset::SameStep => {
                write_obs(cfg, env, final_obs);
                reset_env(cfg, env, None);
                write_obs(cfg, env, obs);
            }
        }
    } else {
        write_obs(cfg, env, obs);
    }
}

fn write_metrics(cfg: &TaskConfig, env: &Env, out: &mut [f64]) {
    let ep = &env.ep;
    let s = env.sys.state();
    let nan = Real::NAN;
    let b = |v: bool| if v { 1.0 } else { 0.0 };
    let hop = cfg.kind == TaskKind::Hop;
    let hop_length = s[state::X] - ep.x_start;
    let vals = [
        if hop { nan } else { b(ep.recovered_at.is_some()) },
        if hop { nan } else { ep.recovered_at.unwrap_or(nan) },
        if hop { nan } else { ep.max_slip },
        ep.peak_torque,
        ep.energy,
        if hop { hop_length } else { nan },
        if hop { (hop_length - ep.target).abs() } else { nan },
        match (ep.liftoff, ep.touchdown) {
            (Some(a), Some(b)) if hop => b - a,
            _ => nan,
        },
        if hop { ep.slip_liftoff } else { nan },
        if hop { ep.slip_landing } else { nan },
        match (ep.touchdown, ep.rebalanced_at) {
            (Some(a), Some(b)) if hop => b - a,
            _ => nan,
        },
        b(ep.fell),
        b(ep.diverged),
        b(if hop {
            ep.rebalanced_at.is_some()
        } else {
            ep.recovered_at.is_some() && !ep.fell && !ep.diverged
        }),
        ep.ret,
        ep.steps as Real,
    ];
    out.copy_from_slice(&vals);
}
