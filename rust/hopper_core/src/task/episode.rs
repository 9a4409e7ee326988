//! One environment and its episode: the start distribution and per-episode
//! randomisation, what happens each physics step and each control step.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::controller::balance::{balance_error, balanced_q1};
use crate::dynamics::com_offset;
use crate::error::{Error, Result};
use crate::lanes::{each, Lane, MAX_LANES};
use crate::math::Real;
use crate::measure::{fallen, HopTracker, StepEnds, HOP_TOLERANCE};
use crate::params::Model;
use crate::state::{self, State};
use crate::system::{Group, System};

use super::config::{TaskConfig, TaskKind, MAX_HOPS};
use super::observation::{self, SensorNoise};
use super::reward::{hop_success_bonus, RewardTerms};
use super::termination::{balance_lost, Termination};

/// What an episode has accumulated so far.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct Episode {
    /// Control steps taken.
    pub steps: usize,
    /// Sum of rewards.
    pub ret: Real,
    /// Foot x at the start (HopSequence: of the current hop): the origin of the
    /// observation's x and of the hop length \[m\].
    pub x_start: Real,
    /// Hop length LH \[m\] (the current hop's) or target knee angle q2d \[rad\] (Balance).
    pub target: Real,
    /// The balanced configuration `(q1d, q2d)` to recover or to land in.
    pub q_target: (Real, Real),
    /// Balance: when the hopper first counted as balanced \[s\].
    pub recovered_at: Option<Real>,
    /// Balance: largest foot displacement from the start \[m\].
    pub max_slip: Real,
    /// Largest |τ| applied [N m].
    pub peak_torque: Real,
    /// ∑ |τ Δq2| \[J\].
    pub energy: Real,
    /// The hop measured from the physics steps.
    pub hop: HopTracker,
    /// Terminated by a fall.
    pub fell: bool,
    /// Terminated by a diverged simulation.
    pub diverged: bool,
    /// Time of the next push \[s\].
    pub next_push: Real,
    /// Hops: the requested lengths, in order (the first `n_hops`; Hop: one, `target`).
    pub targets: [Real; MAX_HOPS],
    /// Hops: how many this episode asks for.
    pub n_hops: usize,
    /// Hops: the lengths of the hops that have rebalanced, in order (the first `hops_done`).
    pub hop_lengths: [Real; MAX_HOPS],
    /// Hops: how many have landed and rebalanced; the current hop is `targets[hops_done]`.
    pub hops_done: usize,
    /// Hops: the largest |hop length − LH| of the hops that have rebalanced \[m\].
    pub worst_error: Real,
    /// Foot x at the start of the episode (`x_start` is the current hop's) \[m\].
    pub x_origin: Real,
    /// Control step at which the current hop began: the origin of the observed time.
    pub hop_start_step: usize,
}

impl Episode {
    /// Whether the episode counts as a success so far. Hop-v0: rebalanced after a
    /// flight, wherever it landed; Hop-v1: rebalanced within [`HOP_TOLERANCE`] of the
    /// requested length (the hop the task asks for); HopSequence: every hop so.
    pub fn success(&self, cfg: &TaskConfig) -> bool {
        match cfg.kind {
            TaskKind::Hop if cfg.version == 0 => self.hop.rebalanced.is_some(),
            TaskKind::Hop | TaskKind::HopSequence => {
                self.hops_done == self.n_hops && self.worst_error <= HOP_TOLERANCE
            }
            TaskKind::Balance => self.recovered_at.is_some() && !self.fell && !self.diverged,
        }
    }

    /// Hops: the length the current hop has covered so far \[m\].
    pub fn hop_length_so_far(&self, x: Real) -> Real {
        x - self.x_start
    }
}

/// What one control step produced.
#[derive(Debug, Clone, Copy)]
pub struct StepOutcome {
    /// The reward's terms.
    pub terms: RewardTerms,
    /// Why the episode terminated, if it did.
    pub termination: Option<Termination>,
    /// The episode reached its length without terminating.
    pub truncated: bool,
}

/// One environment.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Env {
    /// The nominal model: what observations' X and L are computed with.
    pub nominal: Model,
    /// The simulated robot (this episode's randomised model).
    pub sys: System,
    /// This environment's random stream.
    pub rng: ChaCha8Rng,
    /// The current episode.
    pub ep: Episode,
    /// The episode has ended (and not been reset yet).
    pub done: bool,
}

fn uniform(rng: &mut ChaCha8Rng, (a, b): (Real, Real)) -> Real {
    if b > a {
        rng.random_range(a..b)
    } else {
        a
    }
}

fn next_push_time(cfg: &TaskConfig, rng: &mut ChaCha8Rng, now: Real) -> Real {
    if cfg.push_rate > 0.0 {
        let u: Real = rng.random_range(Real::EPSILON..1.0);
        now - u.ln() / cfg.push_rate
    } else {
        Real::INFINITY
    }
}

impl Env {
    /// Environment `index` of a batch, not yet reset; its stream is seeded with the index.
    pub fn new(nominal: Model, index: usize) -> Env {
        Env {
            nominal,
            sys: System::new(nominal),
            rng: ChaCha8Rng::seed_from_u64(index as u64),
            ep: Episode::default(),
            done: true,
        }
    }

    /// Re-seeds the random stream.
    pub fn seed(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
    }

    /// Starts a new episode: draws this episode's model (mass and friction
    /// randomisation), its target(s) and its start state. Non-empty `targets` fix the
    /// target (HopSequence: the hop lengths, and so how many hops; checked by the caller).
    pub fn reset(&mut self, cfg: &TaskConfig, targets: &[Real]) -> Result<()> {
        let rng = &mut self.rng;
        // A fixed factor (the default) draws nothing: streams stay as they were.
        let mut p = cfg.params.with_mass_factor(uniform(rng, cfg.mass_factor));
        if cfg.mass_scale > 0.0 {
            let s1 = uniform(rng, (1.0 - cfg.mass_scale, 1.0 + cfg.mass_scale));
            let s2 = uniform(rng, (1.0 - cfg.mass_scale, 1.0 + cfg.mass_scale));
            p.m1 *= s1;
            p.m2 *= s2;
            p.i2 *= s2;
        }
        p.mu = uniform(rng, cfg.mu_range);
        let model = Model::new(p)?;
        let nominal = self.nominal;
        let mut ep = Episode::default();
        let z = model.resting_penetration();
        let s = match cfg.kind {
            TaskKind::Balance => {
                let q2d = targets.first().copied().unwrap_or_else(|| uniform(rng, cfg.q2_range));
                let q1d = balanced_q1(&nominal, q2d);
                let da = cfg.angle_perturbation;
                let dv = cfg.velocity_perturbation;
                let mut s =
                    state::at_rest(0.0, -z, q1d + uniform(rng, (-da, da)), q2d + uniform(rng, (-da, da)));
                s[state::W1] = uniform(rng, (-dv, dv));
                s[state::W2] = uniform(rng, (-dv, dv));
                ep.target = q2d;
                ep.q_target = (q1d, q2d);
                s
            }
            TaskKind::Hop | TaskKind::HopSequence => {
                ep.n_hops = if targets.is_empty() { cfg.n_hops() } else { targets.len() };
                for k in 0..ep.n_hops {
                    ep.targets[k] = targets.get(k).copied().unwrap_or_else(|| uniform(rng, cfg.hop_range));
                }
                ep.target = ep.targets[0];
                ep.q_target = (balanced_q1(&nominal, 0.0), 0.0);
                state::at_rest(0.0, -z, ep.q_target.0, 0.0)
            }
        };
        ep.next_push = next_push_time(cfg, rng, 0.0);
        let mut sys = System::new(model);
        sys.set_state(&s, 0)?;
        ep.x_start = s[state::X];
        ep.x_origin = ep.x_start;
        self.sys = sys;
        self.ep = ep;
        self.done = false;
        Ok(())
    }

    /// Replaces the drawn start state (its foot x becomes the episode's origin).
    pub fn set_start(&mut self, s: &State, index: usize) -> Result<()> {
        self.sys.set_state(s, index)?;
        self.ep.x_start = s[state::X];
        self.ep.x_origin = self.ep.x_start;
        Ok(())
    }

    /// Writes the observation of the current state into `obs` (its first `cfg.obs_dim()` components).
    pub fn observe(&mut self, cfg: &TaskConfig, obs: &mut [f32]) {
        let noise = SensorNoise { pos: cfg.noise_pos, vel: cfg.noise_vel };
        let goal = observation::Goal {
            x_start: self.ep.x_start,
            target: self.ep.target,
            next_target: (cfg.kind == TaskKind::HopSequence && self.ep.hops_done + 1 < self.ep.n_hops)
                .then(|| self.ep.targets[self.ep.hops_done + 1]),
            q_target: self.ep.q_target,
            time: (self.ep.steps - self.ep.hop_start_step) as Real * cfg.control_period,
        };
        observation::encode(&self.nominal, &self.sys, goal, noise, &mut self.rng, &mut obs[..cfg.obs_dim()]);
    }

    /// One control period with action `action` (clipped to [−1, 1], scaled to the
    /// torque limit): a push if one is due, the physics steps, then the episode's
    /// bookkeeping, reward and termination.
    pub fn step(&mut self, cfg: &TaskConfig, action: Real) -> StepOutcome {
        let begun = self.begin_step(cfg, action);
        self.physics(cfg, begun.tau, begun.t0);
        self.finish_step(cfg, &begun)
    }

    /// The part of [`Env::step`] before the physics: the action clipped and scaled, and
    /// a push if one is due.
    pub fn begin_step(&mut self, cfg: &TaskConfig, action: Real) -> Begun {
        let a = action.clamp(-1.0, 1.0);
        let tau = a * cfg.torque_limit;
        let t0 = self.ep.steps as Real * cfg.control_period;
        let q2_before = self.sys.state()[state::Q2];
        // A push lands at the first control step at or after its time.
        if t0 >= self.ep.next_push {
            let mag = uniform(&mut self.rng, cfg.push_impulse);
            let sign = if self.rng.random_bool(0.5) { 1.0 } else { -1.0 };
            self.sys.apply_push(sign * mag);
            self.ep.next_push = next_push_time(cfg, &mut self.rng, t0);
        }
        Begun { a, tau, t0, q2_before }
    }

    /// The part of [`Env::step`] after the physics: the episode's bookkeeping, reward
    /// and termination.
    pub fn finish_step(&mut self, cfg: &TaskConfig, begun: &Begun) -> StepOutcome {
        let Begun { a, tau, q2_before, .. } = *begun;
        let h = cfg.control_period;
        let ep = &mut self.ep;
        ep.steps += 1;
        let t = ep.steps as Real * h;
        let s = *self.sys.state();
        let m = self.sys.model;
        ep.peak_torque = ep.peak_torque.max(tau.abs());
        ep.energy += (tau * (s[state::Q2] - q2_before)).abs();
        let err = balance_error(&s, ep.q_target.0, ep.q_target.1);
        let in_contact = self.sys.contact().in_contact;
        ep.diverged = self.sys.diverged().is_some();
        let mut termination = ep.diverged.then_some(Termination::Diverged);
        let mut terminal = 0.0;
        match cfg.kind {
            TaskKind::Balance => {
                ep.max_slip = ep.max_slip.max((s[state::X] - ep.x_start).abs());
                if ep.recovered_at.is_none() && in_contact && err < cfg.balanced_tol {
                    ep.recovered_at = Some(t);
                    terminal += cfg.success_bonus;
                }
                if termination.is_none() && balance_lost(&m, &s) {
                    termination = Some(Termination::Fell);
                }
            }
            TaskKind::Hop | TaskKind::HopSequence => {
                if termination.is_none() && fallen(&m, &s) {
                    termination = Some(Termination::Fell);
                }
                if termination.is_none() && ep.hop.check_rebalanced(t, err, in_contact, cfg.balanced_tol) {
                    let length = ep.hop_length_so_far(s[state::X]);
                    let e = (length - ep.target).abs();
                    ep.hop_lengths[ep.hops_done] = length;
                    ep.hops_done += 1;
                    ep.worst_error = ep.worst_error.max(e);
                    terminal += hop_success_bonus(cfg, e);
                    if ep.hops_done == ep.n_hops {
                        termination = Some(Termination::Rebalanced);
                    } else {
                        // The next hop starts here: its length, time and x from now.
                        ep.target = ep.targets[ep.hops_done];
                        ep.x_start = s[state::X];
                        ep.hop_start_step = ep.steps;
                        ep.hop = HopTracker::default();
                    }
                }
            }
        }
        ep.fell = termination == Some(Termination::Fell);
        let failed = ep.fell || ep.diverged;
        if failed {
            terminal -= cfg.fall_penalty;
        }
        let to_go = ep.hop_length_so_far(s[state::X]) - ep.target;
        let terms = RewardTerms::new(cfg, err, to_go, a, failed, terminal);
        ep.ret += terms.total();
        let truncated = termination.is_none() && ep.steps >= cfg.max_steps();
        StepOutcome { terms, termination, truncated }
    }

    /// The physics steps of one control period from time `t0`, each recorded by the
    /// hop tracker; stops at a divergence.
    fn physics(&mut self, cfg: &TaskConfig, tau: Real, t0: Real) {
        let sim = cfg.sim();
        for j in 0..cfg.substeps() {
            let now = t0 + (j + 1) as Real * cfg.dt;
            let before = *self.sys.state();
            let was_contact = self.sys.contact().in_contact;
            self.sys.advance(&sim, tau, 1);
            if self.sys.diverged().is_some() {
                break;
            }
            let m = self.sys.model;
            self.ep.hop.substep(&m, now, &before, was_contact, self.sys.state(), self.sys.contact());
        }
    }
}

/// What [`Env::begin_step`] decided, for the physics and [`Env::finish_step`].
#[derive(Debug, Clone, Copy)]
pub struct Begun {
    /// The action, clipped to [−1, 1].
    pub a: Real,
    /// The knee torque \[N m\].
    pub tau: Real,
    /// The time at the start of the control period \[s\].
    pub t0: Real,
    /// `q2` at the start of the control period (after a push) \[rad\].
    pub q2_before: Real,
}

/// The physics of [`Env::step`] for up to [`Lane::LANES`] environments at once, one per lane:
/// each environment's states, contacts and hop tracking exactly as stepped alone.
#[inline(always)]
pub fn physics_lanes<T: Lane>(unit: T, cfg: &TaskConfig, envs: &mut [Env], stepping: &[(usize, Begun)]) {
    let n = stepping.len();
    let sim = cfg.sim();
    let tau: [Real; MAX_LANES] = each(|i| stepping[i.min(n - 1)].1.tau);
    let mut g = Group::load(unit, n, |i| &envs[stepping[i].0].sys);
    // What the hop tracker reads: foot x and velocity before each step, x after it.
    let foot = |g: &Group<T>| (g.component(state::X), g.component(state::VX), g.component(state::VY));
    let mut before = foot(&g);
    let mut was_contact = g.contacts().map(|c| c.in_contact);
    for j in 0..cfg.substeps() {
        g.advance(&sim, &tau, 1);
        let after = foot(&g);
        let contacts = g.contacts();
        let mut going = false;
        for (i, &(e, begun)) in stepping.iter().enumerate() {
            if g.diverged(i) {
                continue;
            }
            going = true;
            if !HopTracker::step_matters(was_contact[i], &contacts[i]) {
                continue;
            }
            let now = begun.t0 + (j + 1) as Real * cfg.dt;
            let ends =
                StepEnds { before_x: before.0[i], before_v: (before.1[i], before.2[i]), after_x: after.0[i] };
            let env = &mut envs[e];
            let m = env.sys.model;
            env.ep.hop.record(now, &ends, was_contact[i], &contacts[i], || com_offset(&m, &g.state(i))[0]);
        }
        if !going {
            break;
        }
        before = after;
        was_contact = contacts.map(|c| c.in_contact);
    }
    for (i, &(e, _)) in stepping.iter().enumerate() {
        g.store_lane(i, &mut envs[e].sys);
    }
}

/// Longest hop length a Hop target may ask for \[m\].
pub const MAX_HOP_LENGTH: Real = 2.0;
/// Largest |q2d| a Balance target may ask for \[rad\].
pub const MAX_TARGET_Q2: Real = 2.5;

/// Checks a target given to `reset`: a hop length in (0, [`MAX_HOP_LENGTH`]] m, or a
/// knee angle with |q2d| <= [`MAX_TARGET_Q2`] whose balanced configuration has balance
/// gains (eq 16).
pub fn check_target(kind: TaskKind, nominal: &Model, t: Real) -> Result<()> {
    let ok = match kind {
        TaskKind::Hop | TaskKind::HopSequence => t.is_finite() && t > 0.0 && t <= MAX_HOP_LENGTH,
        TaskKind::Balance => {
            t.is_finite()
                && t.abs() <= MAX_TARGET_Q2
                && crate::controller::balance::BalanceGains::for_knee_angle(nominal, t).is_ok()
        }
    };
    if ok {
        Ok(())
    } else {
        Err(Error::InvalidConfig {
            name: "target",
            reason: format!("{t} is not a valid target for this task"),
        })
    }
}
