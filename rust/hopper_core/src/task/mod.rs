//! Reinforcement-learning tasks on the hopper: balance recovery, hop-and-rebalance,
//! and hops in sequence.
//! A whole batch of environments steps in one call, in Rust.
//!
//! - [`config`]: what defines a task, and the one table of its options;
//! - [`episode`]: one environment: start distribution, randomisation, a control step;
//! - [`observation`]: the observation's named indices, bounds and encoding;
//! - [`reward`], [`termination`], [`metrics`]: what a step and an episode report.
//!
//! Each environment owns its random stream (ChaCha8, seeded from the episode seed),
//! so a batch equals single environments stepped one by one, for any thread count.

pub mod config;
pub mod episode;
pub mod metrics;
pub mod observation;
pub mod reward;
pub mod termination;

pub use config::{option, OptionKind, OptionValue, TaskConfig, TaskKind, TaskOption, MAX_HOPS, OPTIONS};
pub use metrics::N_METRICS;
pub use reward::N_TERMS;

use crate::batch::{try_filled, Workers};

use crate::error::{Error, Result};
use crate::lanes::MAX_LANES;
use crate::math::Real;
use crate::params::Model;
use crate::state::State;
use episode::{check_target, physics_lanes, Begun, Env};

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

/// Buffers a step writes, all of length N (times the row width).
pub struct StepBuffers<'a> {
    /// Observations, N × the task's [`obs_dim`](TaskConfig::obs_dim).
    pub obs: &'a mut [f32],
    /// Rewards.
    pub reward: &'a mut [f64],
    /// Terminated flags.
    pub terminated: &'a mut [bool],
    /// Truncated flags.
    pub truncated: &'a mut [bool],
    /// Reward terms, N × [`N_TERMS`].
    pub terms: &'a mut [f64],
    /// Set for environments whose episode ended in this step (whatever the autoreset mode).
    pub ended: &'a mut [bool],
    /// Episode metrics of environments that ended, N × [`N_METRICS`].
    pub metrics: &'a mut [f64],
    /// SameStep only: the final observation of environments that ended.
    pub final_obs: &'a mut [f32],
    /// Diverged flags.
    pub diverged: &'a mut [bool],
}

/// Step buffers that own their memory, sized for `n` environments of a task whose
/// observation has `obs_dim` components; [`OwnedStepBuffers::view`] lends them to
/// [`EnvBatch::step`].
#[derive(Debug, Clone)]
pub struct OwnedStepBuffers {
    /// See [`StepBuffers::obs`].
    pub obs: Vec<f32>,
    /// See [`StepBuffers::reward`].
    pub reward: Vec<f64>,
    /// See [`StepBuffers::terminated`].
    pub terminated: Vec<bool>,
    /// See [`StepBuffers::truncated`].
    pub truncated: Vec<bool>,
    /// See [`StepBuffers::terms`].
    pub terms: Vec<f64>,
    /// See [`StepBuffers::ended`].
    pub ended: Vec<bool>,
    /// See [`StepBuffers::metrics`].
    pub metrics: Vec<f64>,
    /// See [`StepBuffers::final_obs`].
    pub final_obs: Vec<f32>,
    /// See [`StepBuffers::diverged`].
    pub diverged: Vec<bool>,
}

impl OwnedStepBuffers {
    /// Zeroed buffers; an allocation failure is an error, not an abort.
    pub fn new(n: usize, obs_dim: usize) -> Result<OwnedStepBuffers> {
        let what = "the step buffers";
        let f32s = |k: usize| try_filled(n * k, 0.0f32, what);
        let f64s = |k: usize| try_filled(n * k, 0.0f64, what);
        let flags = || try_filled(n, false, what);
        Ok(OwnedStepBuffers {
            obs: f32s(obs_dim)?,
            reward: f64s(1)?,
            terminated: flags()?,
            truncated: flags()?,
            terms: f64s(N_TERMS)?,
            ended: flags()?,
            metrics: f64s(N_METRICS)?,
            final_obs: f32s(obs_dim)?,
            diverged: flags()?,
        })
    }

    /// The buffers as [`StepBuffers`].
    pub fn view(&mut self) -> StepBuffers<'_> {
        StepBuffers {
            obs: &mut self.obs,
            reward: &mut self.reward,
            terminated: &mut self.terminated,
            truncated: &mut self.truncated,
            terms: &mut self.terms,
            ended: &mut self.ended,
            metrics: &mut self.metrics,
            final_obs: &mut self.final_obs,
            diverged: &mut self.diverged,
        }
    }
}

/// One environment's rows of the [`StepBuffers`].
struct Rows<'a> {
    obs: &'a mut [f32],
    reward: &'a mut f64,
    terminated: &'a mut bool,
    truncated: &'a mut bool,
    terms: &'a mut [f64],
    ended: &'a mut bool,
    metrics: &'a mut [f64],
    final_obs: &'a mut [f32],
    diverged: &'a mut bool,
}

impl StepBuffers<'_> {
    fn check(&self, n: usize, obs_dim: usize) -> Result<()> {
        let sizes = [
            ("obs", self.obs.len(), n * obs_dim),
            ("reward", self.reward.len(), n),
            ("terminated", self.terminated.len(), n),
            ("truncated", self.truncated.len(), n),
            ("terms", self.terms.len(), n * N_TERMS),
            ("ended", self.ended.len(), n),
            ("metrics", self.metrics.len(), n * N_METRICS),
            ("final_obs", self.final_obs.len(), n * obs_dim),
            ("diverged", self.diverged.len(), n),
        ];
        for (what, got, expected) in sizes {
            if got != expected {
                return Err(Error::Shape { what, expected, got });
            }
        }
        Ok(())
    }

    fn rows(&mut self, obs_dim: usize) -> impl Iterator<Item = Rows<'_>> {
        self.obs
            .chunks_mut(obs_dim)
            .zip(self.reward.iter_mut())
            .zip(self.terminated.iter_mut())
            .zip(self.truncated.iter_mut())
            .zip(self.terms.chunks_mut(N_TERMS))
            .zip(self.ended.iter_mut())
            .zip(self.metrics.chunks_mut(N_METRICS))
            .zip(self.final_obs.chunks_mut(obs_dim))
            .zip(self.diverged.iter_mut())
            .map(
                |(
                    (((((((obs, reward), terminated), truncated), terms), ended), metrics), final_obs),
                    diverged,
                )| {
                    Rows { obs, reward, terminated, truncated, terms, ended, metrics, final_obs, diverged }
                },
            )
    }
}

/// N environments of one task.
pub struct EnvBatch {
    cfg: TaskConfig,
    envs: Vec<Env>,
    workers: Workers,
}

/// Checks that every model the randomisation can draw is valid and can stand at rest:
/// the corners of the mass and friction ranges bound all draws.
fn check_randomisation(cfg: &TaskConfig) -> Result<()> {
    let (f, s, mu) = (cfg.mass_factor, cfg.mass_scale, cfg.mu_range);
    for f in [f.0, f.1] {
        for (s1, s2) in [(1.0 - s, 1.0 - s), (1.0 - s, 1.0 + s), (1.0 + s, 1.0 - s), (1.0 + s, 1.0 + s)] {
            for mu in [mu.0, mu.1] {
                let mut p = cfg.params;
                p.m1 *= f * s1;
                p.m2 *= f * s2;
                p.i2 *= f * s2;
                p.mu = mu;
                let m = Model::new(p).map_err(|e| Error::InvalidConfig {
                    name: "mass_factor",
                    reason: format!("the randomised model is invalid ({e})"),
                })?;
                if !m.resting_penetration().is_finite() {
                    return Err(Error::InvalidConfig {
                        name: "params",
                        reason: "the resting penetration (c g / Kn)^(2/3) is not finite".into(),
                    });
                }
            }
        }
    }
    Ok(())
}

/// What a decoded snapshot must satisfy beyond its types: a valid robot, the nominal
/// model of the configuration's parameters (what `EnvBatch::new` gives every env), a
/// consistent hop sequence.
fn check_env(i: usize, env: &Env, cfg: &TaskConfig) -> Result<()> {
    env.sys.check(i)?;
    if Model::new(cfg.params)? != env.nominal {
        return Err(Error::InvalidConfig { name: "snapshot", reason: format!("env {i}: bad nominal model") });
    }
    let ep = &env.ep;
    if ep.n_hops > MAX_HOPS || ep.hops_done > ep.n_hops || ep.hop_start_step > ep.steps {
        return Err(Error::InvalidConfig {
            name: "snapshot",
            reason: format!("env {i}: inconsistent hop sequence"),
        });
    }
    Ok(())
}

impl EnvBatch {
    /// `n` environments of the task `cfg` (validated), stepped on `threads` threads
    /// (`0`: all cores, `1`: serially).
    pub fn new(n: usize, cfg: TaskConfig, threads: usize) -> Result<EnvBatch> {
        cfg.validate()?;
        if n == 0 {
            return Err(Error::InvalidConfig { name: "num_envs", reason: "must be at least 1".into() });
        }
        let model = Model::new(cfg.params)?;
        check_randomisation(&cfg)?;
        let workers = Workers::new(threads)?;
        let mut envs = crate::batch::try_filled(n, Env::new(model, 0), "the environments")?;
        for (i, env) in envs.iter_mut().enumerate().skip(1) {
            env.seed(i as u64);
        }
        // Python's step buffers take about 400 bytes an env more; refuse here rather than there.
        crate::batch::check_memory(n as u128 * 400, "the environments' buffers")?;
        Ok(EnvBatch { cfg, envs, workers })
    }

    /// Number of environments.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Everything the batch holds but its thread pool (configuration, every env's
    /// robot, episode and random stream), as bytes.
    pub fn snapshot(&self) -> Result<Vec<u8>> {
        crate::snapshot::encode(crate::snapshot::Kind::Tasks, &(&self.cfg, &self.envs))
    }

    /// A batch from [`snapshot`](Self::snapshot) bytes on `threads` threads; it
    /// continues bit-identically. The bytes are checked first.
    pub fn from_snapshot(bytes: &[u8], threads: usize) -> Result<EnvBatch> {
        let (cfg, envs): (TaskConfig, Vec<Env>) =
            crate::snapshot::decode(crate::snapshot::Kind::Tasks, bytes)?;
        cfg.validate()?;
        check_randomisation(&cfg)?;
        if envs.is_empty() {
            return Err(Error::InvalidConfig { name: "snapshot", reason: "holds no environment".into() });
        }
        for (i, env) in envs.iter().enumerate() {
            check_env(i, env, &cfg)?;
        }
        Ok(EnvBatch { cfg, envs, workers: Workers::new(threads)? })
    }

    /// Env `i` alone (robot, episode, random stream) with `obs`, the observation it
    /// last gave, as bytes: [`restore_env`](Self::restore_env) puts it into any env of a
    /// batch of the same configuration, which then continues as env `i` would have
    /// (reference-state initialisation, search from a stored state).
    pub fn env_snapshot(&self, i: usize, obs: &[f32]) -> Result<Vec<u8>> {
        let env = self.envs.get(i).ok_or(Error::Index { index: i, len: self.envs.len() })?;
        if obs.len() != self.cfg.obs_dim() {
            return Err(Error::Shape { what: "obs", expected: self.cfg.obs_dim(), got: obs.len() });
        }
        crate::snapshot::encode(crate::snapshot::Kind::TaskEnv, &(&self.cfg, env, obs))
    }

    /// Replaces env `i` by an [`env_snapshot`](Self::env_snapshot) of an env of a batch
    /// of the same configuration and writes its observation into `obs`; all or nothing.
    pub fn restore_env(&mut self, i: usize, bytes: &[u8], obs: &mut [f32]) -> Result<()> {
        if i >= self.envs.len() {
            return Err(Error::Index { index: i, len: self.envs.len() });
        }
        if obs.len() != self.cfg.obs_dim() {
            return Err(Error::Shape { what: "obs", expected: self.cfg.obs_dim(), got: obs.len() });
        }
        let (cfg, env, saved): (TaskConfig, Env, Vec<f32>) =
            crate::snapshot::decode(crate::snapshot::Kind::TaskEnv, bytes)?;
        let bad = |reason: &str| Error::InvalidConfig { name: "snapshot", reason: reason.into() };
        if cfg != self.cfg {
            return Err(bad("taken in a batch of another configuration"));
        }
        if saved.len() != cfg.obs_dim() {
            return Err(bad("its observation is of another size"));
        }
        check_env(i, &env, &cfg)?;
        obs.copy_from_slice(&saved);
        self.envs[i] = env;
        Ok(())
    }

    /// Restores [`snapshot`](Self::snapshot) bytes of a batch of the same size and
    /// task; all or nothing.
    pub fn restore(&mut self, bytes: &[u8]) -> Result<()> {
        let other = EnvBatch::from_snapshot(bytes, 1)?;
        if other.len() != self.len() || other.cfg.kind != self.cfg.kind {
            return Err(Error::InvalidConfig {
                name: "snapshot",
                reason: format!(
                    "holds {} {} envs, this batch has {} {} envs",
                    other.len(),
                    other.cfg.kind.name(),
                    self.len(),
                    self.cfg.kind.name()
                ),
            });
        }
        self.cfg = other.cfg;
        self.envs = other.envs;
        Ok(())
    }

    /// Number of worker threads used for large batches.
    pub fn threads(&self) -> usize {
        self.workers.threads()
    }

    /// Always false: a batch has at least one environment.
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// The task's configuration.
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

    /// The target of env `i`: hop length (Hop; HopSequence: the current hop's) or
    /// target knee angle (Balance).
    pub fn target(&self, i: usize) -> Real {
        self.envs[i].ep.target
    }

    /// Foot x at the start of env `i`'s episode (HopSequence: of its current hop).
    pub fn x_start(&self, i: usize) -> Real {
        self.envs[i].ep.x_start
    }

    /// Hop tasks: the requested lengths of env `i`'s episode, and the lengths of its hops
    /// that have rebalanced so far (the first of them, in order).
    pub fn hops(&self, i: usize) -> (&[Real], &[Real]) {
        let ep = &self.envs[i].ep;
        (&ep.targets[..ep.n_hops], &ep.hop_lengths[..ep.hops_done])
    }

    /// Time since the start of env `i`'s episode \[s\].
    pub fn episode_time(&self, i: usize) -> Real {
        self.envs[i].ep.steps as Real * self.cfg.control_period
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
        self.reset_with(i, seed, target.as_slice(), start, obs)
    }

    /// [`reset`](Self::reset) with any number of targets: none (drawn), one, or for
    /// HopSequence the hop lengths of the episode, 1 to [`MAX_HOPS`] of them (which
    /// also sets how many hops it has).
    pub fn reset_with(
        &mut self,
        i: usize,
        seed: Option<u64>,
        targets: &[Real],
        start: Option<&State>,
        obs: &mut [f32],
    ) -> Result<()> {
        if i >= self.envs.len() {
            return Err(Error::Index { index: i, len: self.envs.len() });
        }
        if obs.len() != self.cfg.obs_dim() {
            return Err(Error::Shape { what: "obs", expected: self.cfg.obs_dim(), got: obs.len() });
        }
        let most = if self.cfg.kind == TaskKind::HopSequence { MAX_HOPS } else { 1 };
        if targets.len() > most {
            return Err(Error::InvalidConfig {
                name: "target",
                reason: format!(
                    "{} takes at most {most} targets, got {}",
                    self.cfg.kind.name(),
                    targets.len()
                ),
            });
        }
        for &t in targets {
            check_target(self.cfg.kind, &self.envs[i].nominal, t)?;
        }
        if let Some(s0) = start {
            if let Some(c) = s0.iter().position(|v| !v.is_finite()) {
                return Err(Error::NonFinite { what: "start state", index: i, component: Some(c) });
            }
        }
        // On a copy, so that an error leaves the env (and its random stream) as it was.
        let cfg = self.cfg;
        let mut env = self.envs[i].clone();
        if let Some(s) = seed {
            env.seed(s);
        }
        env.reset(&cfg, targets)?;
        if let Some(s0) = start {
            env.set_start(s0, i)?;
        }
        env.observe(&cfg, obs);
        self.envs[i] = env;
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
        // Same-step autoreset resets an episode in the step that ends it, so every env it
        // steps has one running; one that has none (never reset, or put there from a
        // next-step batch's snapshot taken after its last step) would step a finished
        // episode on.
        if mode == Autoreset::SameStep {
            if let Some(i) = self.envs.iter().position(|e| e.done) {
                let reason = format!("env {i} has no episode running: reset it first (same-step autoreset)");
                return Err(Error::InvalidConfig { name: "step", reason });
            }
        }
        let cfg = self.cfg;
        out.check(n, cfg.obs_dim())?;
        // Groups of one environment per SIMD lane; the grouping changes no environment's
        // arithmetic, so results do not depend on the batch size or the thread count.
        let width = crate::lanes::lane_width();
        let mut rows = out.rows(cfg.obs_dim());
        let jobs: Vec<_> = self
            .envs
            .chunks_mut(width)
            .zip(actions.chunks(width))
            .map(|(envs, a)| (envs, a, rows.by_ref().take(a.len()).collect::<Vec<_>>()))
            .collect();
        self.workers.for_each(jobs, cfg.substeps() * width, |(envs, a, rows)| {
            crate::lanes::dispatch(StepGroup { cfg: &cfg, envs, actions: a, rows, mode })
        });
        Ok(())
    }
}

/// One group of environments stepped with their physics in the lanes of the instruction
/// set [`crate::lanes::dispatch`] picked.
struct StepGroup<'a, 'b> {
    cfg: &'a TaskConfig,
    envs: &'a mut [Env],
    actions: &'a [Real],
    rows: Vec<Rows<'b>>,
    mode: Autoreset,
}

impl crate::lanes::WithLanes for StepGroup<'_, '_> {
    type Output = ();
    #[inline(always)]
    fn with_lanes<S: pulp::Simd>(self, simd: S) {
        let StepGroup { cfg, envs, actions, rows, mode } = self;
        let mut rows: Vec<Rows<'_>> = rows;
        // Before the physics: an environment that ended resets instead (NextStep mode).
        let mut begun = [None; MAX_LANES];
        for (i, (env, row)) in envs.iter_mut().zip(rows.iter_mut()).enumerate() {
            *row.ended = false;
            row.terms.fill(0.0);
            if env.done && mode == Autoreset::NextStep {
                let ok = autoreset(cfg, env, row.obs);
                *row.reward = 0.0;
                *row.terminated = false;
                *row.truncated = false;
                *row.diverged = !ok;
            } else {
                begun[i] = Some(env.begin_step(cfg, actions[i]));
            }
        }
        let stepping: Vec<(usize, Begun)> =
            begun.iter().enumerate().filter_map(|(i, b)| b.map(|b| (i, b))).collect();
        if stepping.is_empty() {
            return;
        }
        // A group this small is cheaper one environment at a time (same results).
        let width = S::F64_LANES;
        if width == 1 || stepping.len() * 4 <= width {
            for one in stepping.chunks(1) {
                physics_lanes(0.0, cfg, envs, one);
            }
        } else {
            // The group was cut for the widest lanes; narrower ones take it in parts.
            for part in stepping.chunks(width) {
                physics_lanes(crate::lanes::V::splat_with(simd, 0.0), cfg, envs, part);
            }
        }
        for &(i, b) in &stepping {
            let step = envs[i].finish_step(cfg, &b);
            finish_row(cfg, &mut envs[i], step, mode, &mut rows[i]);
        }
    }
}

/// Resets `env` inside a step (autoreset). The randomisation was checked at
/// construction, so this cannot fail; if it did, the env is reported diverged.
fn autoreset(cfg: &TaskConfig, env: &mut Env, obs: &mut [f32]) -> bool {
    let ok = env.reset(cfg, &[]).is_ok();
    env.observe(cfg, obs);
    ok
}

/// Writes a finished step of `env` into its rows, resetting it if the episode ended (SameStep).
fn finish_row(
    cfg: &TaskConfig,
    env: &mut Env,
    step: episode::StepOutcome,
    mode: Autoreset,
    out: &mut Rows<'_>,
) {
    out.terms.copy_from_slice(&step.terms.to_array());
    *out.reward = step.terms.total();
    *out.diverged = env.ep.diverged;
    *out.terminated = step.termination.is_some();
    *out.truncated = step.truncated;
    if step.termination.is_some() || step.truncated {
        *out.ended = true;
        metrics::write(cfg, &env.ep, env.sys.state()[crate::state::X], out.metrics);
        env.done = true;
        match mode {
            Autoreset::NextStep => env.observe(cfg, out.obs),
            Autoreset::SameStep => {
                env.observe(cfg, out.final_obs);
                if !autoreset(cfg, env, out.obs) {
                    *out.diverged = true;
                }
            }
        }
    } else {
        env.observe(cfg, out.obs);
    }
}
